"""Geometry of the illumination-map prepass that needs no Blender (plain numpy; docs/prepass.md).

* sample areas: a vertex carries one third of the area of every triangle around it (degenerate
  triangles carry 0; loose vertices get 0 and so never contribute);
* front/back: a sample is *front* when its normal faces the camera (perspective: towards the camera
  position; orthographic: against the view direction); without a camera everything is front;
* density: the sample spacing is fine enough for the smallest mean free path of the needed layers
  (``DEFAULT_SAMPLES_PER_MFP`` per mean free path, or the material's manual density) but no finer
  than the camera's pixel footprint on the object; the number of subdivision steps of the temporary
  sample mesh follows from the spacing, capped by a sample budget;
* quadrature: on a flat lattice of samples h apart the gather returns lattice_factor(h) < 1 of the
  profile's total (point values at the neighbours); each sample's power is divided by it;
* energy: a sample whose profile weights over the surface exceed the profile's total (thin or
  concave parts) is scaled down so that it never gives out more than the profile allows.

The UV route (results as images on coarse meshes) is ``core.uv_route``.
"""
import math

import numpy as np

from ._physics import gather
from .contract import COMPONENT_SOURCE, REFLECTED_COMPONENTS
from .settings import component_weight, components

DEFAULT_SAMPLES_PER_MFP = 4.0       # Auto density: samples per smallest mean free path
MAX_SAMPLES = 400_000               # per object: the temporary sample mesh is not refined beyond this
MAX_SUBDIVISION_STEPS = 6           # each step halves the edges (x4 samples)
FRONT, BACK = gather.FRONT, gather.BACK   # a sample's side code (int8), as profiles.gather reads it
# The quadrature correction 1/lattice_factor is capped at 5x: a lattice far coarser than the
# profile (factor -> 0) must not blow a sample's power up; at that coarseness the mesh is refined.
LATTICE_FLOOR = 0.2


def triangle_areas(positions, triangles):
    """Area of each triangle (T,) from (V, 3) positions and (T, 3) vertex indices; finite, >= 0."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if triangles.size == 0:
        return np.zeros(0)
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return np.where(np.isfinite(area), area, 0.0)


def vertex_areas(positions, triangles, weights=None):
    """Area per vertex: a third of each adjacent triangle (``weights`` (T,) masks triangles)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    out = np.zeros(positions.shape[0])
    if triangles.size == 0:
        return out
    area = triangle_areas(positions, triangles)
    if weights is not None:
        area = area * np.asarray(weights, dtype=np.float64)
    for k in range(3):
        np.add.at(out, triangles[:, k], area / 3.0)
    return out


def signed_volume(positions, triangles):
    """Volume enclosed by the triangles, signed by their orientation (divergence theorem:
    Σ a · (b × c) / 6): > 0 when the normals point outward, < 0 when they point inward. Meaningful
    for closed meshes; an open mesh gives the volume of the cone to the origin."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if triangles.size == 0:
        return 0.0
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    value = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
    return value if math.isfinite(value) else 0.0


def normals_point_inward(positions, triangles):
    """True for a closed mesh whose triangles wind inward (flipped normals): its signed volume is
    negative and large against the bounding box (so an open sheet or a tiny sliver never counts)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if positions.shape[0] < 4:
        return False
    extent = positions.max(axis=0) - positions.min(axis=0)
    box = float(np.prod(extent))
    return box > 0 and signed_volume(positions, triangles) < -0.01 * box


def mean_edge_length(positions, triangles):
    """Mean edge length of the triangles (each triangle's three edges; 0 without triangles)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if triangles.size == 0:
        return 0.0
    total = 0.0
    for i, j in ((0, 1), (1, 2), (2, 0)):
        total += np.linalg.norm(positions[triangles[:, i]] - positions[triangles[:, j]], axis=1).sum()
    value = total / (3 * triangles.shape[0])
    return float(value) if math.isfinite(value) else 0.0


def sample_spacing(areas):
    """Typical distance between samples: sqrt(mean area of the samples that carry area)."""
    areas = np.asarray(areas, dtype=np.float64).ravel()
    carrying = areas[areas > 0]
    return float(math.sqrt(carrying.mean())) if carrying.size else 0.0


def transform_points(matrix, points):
    matrix = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def transform_normals(matrix, normals):
    """Normals to world space with the inverse transpose (keeps outward normals outward under
    negative scale), renormalised; zero normals stay zero."""
    matrix = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
    linear = matrix[:3, :3]
    try:
        normal_matrix = np.linalg.inv(linear).T
    except np.linalg.LinAlgError:
        normal_matrix = linear
    out = np.asarray(normals, dtype=np.float64).reshape(-1, 3) @ normal_matrix.T
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 0, out / np.where(length > 0, length, 1.0), 0.0)


def classify_sides(positions, normals, camera):
    """(N,) int8, 0 = front / 1 = back relative to ``camera`` (S(wi)SS §3.1: the illumination map's
    samples split into the object's front and back side with respect to the camera view).

    camera: None (all front) or a dict with "type" ("PERSP"/"PANO" or "ORTHO"), "location" (3,)
    and "forward" (3,) (the view direction, world space). A sample exactly edge-on is front.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if camera is None:
        return np.zeros(positions.shape[0], np.int8)
    if camera["type"] == "ORTHO":
        towards = -np.asarray(camera["forward"], dtype=np.float64)[None, :]
    else:
        towards = np.asarray(camera["location"], dtype=np.float64)[None, :] - positions
    facing = np.einsum("ij,ij->i", normals, np.broadcast_to(towards, normals.shape))
    return np.where(facing >= 0.0, FRONT, BACK).astype(np.int8)


def view_cosines(positions, normals, camera):
    """(N,) |n · v| in [0, 1]: the cosine between each normal and the direction to the camera (the
    orthographic camera's reverse view direction); 1 without a camera (a normal view)."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if camera is None:
        return np.ones(positions.shape[0])
    if camera["type"] == "ORTHO":
        towards = np.broadcast_to(-np.asarray(camera["forward"], dtype=np.float64)[None, :], positions.shape)
    else:
        towards = np.asarray(camera["location"], dtype=np.float64)[None, :] - positions
    length = np.linalg.norm(towards, axis=1) * np.linalg.norm(normals, axis=1)
    facing = np.abs(np.einsum("ij,ij->i", normals, towards)) / np.maximum(length, 1e-300)
    return np.clip(facing, 0.0, 1.0)


def pixel_footprint(camera, distance):
    """World-space width of one pixel at ``distance`` from the camera (the finest detail it sees).

    camera: dict with "type", "fov" (radians, the larger of the two), "ortho_scale" and
    "resolution" (pixels along the larger side). None: 0 (no lower bound).
    """
    if camera is None:
        return 0.0
    resolution = max(float(camera.get("resolution", 1.0)), 1.0)
    if camera["type"] == "ORTHO":
        return float(camera["ortho_scale"]) / resolution
    fov = float(camera.get("fov", math.radians(40.0)))
    return 2.0 * max(float(distance), 0.0) * math.tan(0.5 * min(fov, math.radians(179.0))) / resolution


def nearest_distance_to_box(point, corners):
    """Distance from a point to the axis-aligned box around ``corners`` (0 inside)."""
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 3)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    point = np.asarray(point, dtype=np.float64)
    gap = np.maximum(np.maximum(lo - point, point - hi), 0.0)
    return float(np.linalg.norm(gap))


def choose_spacing(mfp_min, footprint, mode="AUTO", density=DEFAULT_SAMPLES_PER_MFP):
    """Target sample spacing.

    AUTO: mfp_min / DEFAULT_SAMPLES_PER_MFP, but never finer than the pixel footprint (detail the
    camera cannot resolve). Coarse samples would bias the exitance itself (point values of a
    convex profile underestimate each neighbour's cell: -2 % at 1 mfp, up to -10 % at 2-8 mfp on
    a flat slab); the prepass removes that with ``lattice_factor``. MANUAL: mfp_min / density
    exactly (the override).
    """
    mfp_min = float(mfp_min) if mfp_min is not None else math.nan
    if not (mfp_min > 0 and math.isfinite(mfp_min)):
        raise ValueError("mfp_min: the smallest mean free path must be positive and finite")
    if mode == "MANUAL":
        if not density > 0:
            raise ValueError("density: must be > 0 samples per mean free path")
        return mfp_min / float(density)
    footprint = float(footprint) if math.isfinite(footprint) else 0.0
    return max(mfp_min / DEFAULT_SAMPLES_PER_MFP, footprint)


def subdivision_steps(edge_length, spacing, samples, max_samples=MAX_SAMPLES, max_steps=MAX_SUBDIVISION_STEPS):
    """Edge-halving steps that bring the sample spacing nearest ``spacing``, within the sample budget.

    Returns (steps, capped): capped is True when the budget (or max_steps) stopped refinement early.
    """
    if edge_length <= 0 or spacing <= 0 or samples <= 0:
        return 0, False
    # Nearest power of two: the spacing reached is within a factor sqrt(2) of the target (ceil would
    # overshoot up to 2x in spacing, 4x in samples).
    wanted = max(0, int(round(math.log2(edge_length / spacing)))) if edge_length > spacing else 0
    steps = 0
    while steps < min(wanted, max_steps) and samples * 4 ** (steps + 1) <= max_samples:
        steps += 1
    return steps, steps < wanted


def energy_scale(weights, total, lattice=None):
    """Per-sample power factor: min(total / weights, 1 / lattice).

    weights (N, C): the sum of a sample's profile weights over the surface (the gather's own
    quadrature); total (C,); lattice (N, C) or None: lattice_factor at the sample's spacing.
    Without ``lattice``: min(1, total / weights) (the cap only). With it, a flat interior sample
    (weights = lattice x total) gets 1 / lattice, the quadrature correction, and a sample in a thin
    part (weights > total) is capped so that it never gives out more than ``total``; a sample at an
    open border or on a small object is corrected for the quadrature only, never raised beyond.
    """
    weights = np.asarray(weights, dtype=np.float64)
    total = np.broadcast_to(np.asarray(total, dtype=np.float64), weights.shape)
    limit = np.ones_like(weights) if lattice is None else 1.0 / np.clip(np.asarray(lattice, float), LATTICE_FLOOR, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.where(weights > 0, total / np.where(weights > 0, weights, 1.0), np.inf)
    scale = np.minimum(cap, limit)
    return np.where(np.isfinite(scale), scale, 1.0)


LATTICE_NODES_PER_OCTAVE = 8


def lattice_grid(lo, hi):
    """The spacings lattice_factors evaluates at for samples lo..hi apart: ``lo`` alone where they
    are all one (a regular lattice: exact), else the powers 2^(k / LATTICE_NODES_PER_OCTAVE) that
    bracket [lo, hi] — fixed nodes, so that a deformed mesh's next prepass asks mostly the same ones."""
    if not hi > lo * 1.0001:
        return np.array([float(lo)])
    first = math.floor(math.log2(lo) * LATTICE_NODES_PER_OCTAVE)
    last = math.ceil(math.log2(hi) * LATTICE_NODES_PER_OCTAVE)
    return 2.0 ** (np.arange(first, last + 1) / LATTICE_NODES_PER_OCTAVE)


def lattice_factors(lut, spacings, gather=None, factor=None):
    """lattice_factor at every sample spacing (N,) -> (N, C), interpolated in log h between the
    nodes of ``lattice_grid``. ``factor``: a callable h -> lattice_factor(lut, h, gather=gather)
    (a memo of it); by default that call."""
    spacings = np.asarray(spacings, dtype=np.float64).ravel()
    channels = np.asarray(lut.total).shape[-1]
    out = np.ones((spacings.size, channels))
    positive = spacings > 0
    if not np.any(positive):
        return out
    grid = lattice_grid(spacings[positive].min(), spacings[positive].max())
    factor = factor or (lambda h: lattice_factor(lut, h, gather=gather))
    table = np.array([factor(float(h)) for h in grid])
    if grid.size == 1:
        out[positive] = table[0]
        return out
    x = np.log(spacings[positive])
    for c in range(channels):
        out[positive, c] = np.interp(x, np.log(grid), table[:, c])
    return out


def bake_albedo(settings, totals):
    """Lambert colour standing in for the material during the irradiance bake: what its surface
    reflects back, the reflected components' weight × the table's total reflectance plus the
    diffuse, capped at 1 (DESIGN.md §7: white overstated inter-reflections by 2.5-6 %).

    totals: {table key: total reflectance (3,)} of the material's baked tables."""
    albedo = np.array(settings["diffuse_color"], float) * settings["diffuse_weight"]
    for component in components(settings):
        if component in REFLECTED_COMPONENTS:
            albedo = albedo + component_weight(settings, component) * np.asarray(totals[COMPONENT_SOURCE[component][0]])
    return tuple(float(v) for v in np.clip(albedo, 0.0, 1.0))


def sanitize(values):
    """Finite, non-negative float32 (NaN -> 0, +inf -> float32 max)."""
    big = float(np.finfo(np.float32).max)
    return np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=big, neginf=0.0),
                   0.0, big).astype(np.float32)


def edge_response(rd_of_r, r_max, s, n=4000):
    """Exitance of a lit half-plane (unit B) at signed distance ``s`` from its edge (s > 0 lit):
    ∫ 2πr Rd(r) f(r, s) dr with f the fraction of the circle of radius r in the lit half-plane.

    rd_of_r: callable (N,) -> (N, C). The reference of the shadow-edge test.
    """
    u = (np.arange(n) + 0.5) / n
    r = r_max * u * u                                   # dense near the source, like the LUTs
    dr = 2.0 * r_max * u / n
    values = rd_of_r(r)
    out = []
    for distance in np.atleast_1d(s):
        ratio = np.clip(abs(distance) / np.maximum(r, 1e-300), 0.0, 1.0)
        inside = np.arccos(ratio) / math.pi                 # fraction on the far side of the edge
        frac = 1.0 - inside if distance >= 0 else inside
        frac = np.where(r <= abs(distance), 1.0 if distance >= 0 else 0.0, frac)
        out.append(np.sum(2.0 * math.pi * (r * frac * dr)[:, None] * values, axis=0))
    return np.array(out)


def lattice_factor(lut, spacing, max_cells=300, gather=None):
    """f(h) (C,): what a flat square lattice of samples h apart gives back of the profile's total,
    seen from a lattice point, over R_tot. < 1 where h is comparable to the profile's width when
    the neighbours count with their point values (a convex profile's point value underestimates
    each neighbour's cell); -> 1 for h -> 0 and for h >> the width. The prepass divides each
    sample's power by it (docs/prepass.md, "quadrature correction").

    gather: None evaluates the point rule here (own disk C(h/sqrt(pi)) + Rd(|k| h) h^2 elsewhere);
    a callable with profiles.gather's signature (positions, areas, irradiance, sides, queries,
    luts, outputs) asks the gather itself, so the factor follows whatever near-field rule it uses
    (a quarter lattice, its multiplicities passed as the irradiance).
    """
    h = float(spacing)
    total = np.asarray(lut.total, dtype=np.float64)
    if not (h > 0 and math.isfinite(h)):
        return np.ones_like(total)
    cells = int(math.ceil(lut.r_max / h))
    if cells > max_cells:
        return np.ones_like(total)          # h < r_max / 300: the discretisation error is negligible
    if gather is not None:
        k = np.arange(0, cells + 1, dtype=np.float64)
        gx, gy = np.meshgrid(k, k)
        gx, gy = gx.ravel(), gy.ravel()
        multiplicity = np.where((gx > 0) & (gy > 0), 4.0, np.where((gx > 0) | (gy > 0), 2.0, 1.0))
        positions = np.stack([gx * h, gy * h, np.zeros_like(gx)], axis=1)
        out = gather(positions, np.full(gx.size, h * h), np.repeat(multiplicity[:, None], total.size, axis=1),
                     np.zeros(gx.size, np.int8), np.zeros((1, 3)), {"lut": lut}, [("lut", "all")])
        value = np.asarray(out, dtype=np.float64).reshape(-1)[:total.size]
    else:
        k = np.arange(-cells, cells + 1, dtype=np.float64)
        gx, gy = np.meshgrid(k, k)
        r = h * np.sqrt(gx ** 2 + gy ** 2).ravel()
        r = r[r > 0]
        own = np.asarray(lut.energy_within(np.array([h / math.sqrt(math.pi)])), dtype=np.float64).reshape(-1)
        value = own + np.asarray(lut(r), dtype=np.float64).sum(axis=0) * h * h
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(total > 0, value / np.where(total > 0, total, 1.0), 1.0)
    return np.where(np.isfinite(f) & (f > 0), f, 1.0)


def unique(values):
    """The sorted distinct values of an integer array (``np.unique`` by a sort: numpy 2's plain
    ``np.unique`` takes a hash path that is about 100x slower on a million distinct integers)."""
    v = np.sort(np.asarray(values).ravel())
    if not len(v):
        return v
    keep = np.empty(len(v), bool)
    keep[0] = True
    np.not_equal(v[1:], v[:-1], out=keep[1:])
    return v[keep]


def row_groups(keys):
    """(N,) the group of each row of an (N, K) integer array: rows equal in every column share one,
    numbered in the rows' lexicographic order (``np.unique(keys, axis=0, return_inverse=True)``'s
    inverse, by one lexsort: 8x faster on the demo head's 126 k rows)."""
    keys = np.asarray(keys)
    if not len(keys):
        return np.zeros(0, np.int64)
    keys = keys.reshape(len(keys), -1)
    order = np.lexsort(keys.T[::-1])
    ordered = keys[order]
    new = np.empty(len(keys), bool)
    new[0] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=new[1:])
    group = np.empty(len(keys), np.int64)
    group[order] = np.cumsum(new) - 1
    return group


def mesh_edges(triangles):
    """(E, 2) the distinct edges of a triangle list (vertex indices, each pair once, smaller first)."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    if not len(t):
        return np.empty((0, 2), np.int64)
    low = np.minimum(t, np.roll(t, -1, axis=1)).ravel()
    high = np.maximum(t, np.roll(t, -1, axis=1)).ravel()
    base = int(t.max()) + 1
    key = unique(low * base + high)          # one integer per edge
    return np.stack([key // base, key % base], axis=1)


PROLONG_ITERATIONS = 4


def smooth_over_mesh(values, edges, iterations):
    """(N, C) ``values`` with each vertex averaged with its neighbours along ``edges`` (E, 2),
    ``iterations`` times (each a one-ring mean, the vertex included): a low-pass over the surface,
    which never mixes vertices that no chain of edges joins."""
    v = np.asarray(values, np.float64)
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    if iterations <= 0 or not len(edges):
        return v.copy()
    n = len(v)
    count = 1.0 + np.bincount(edges[:, 0], minlength=n) + np.bincount(edges[:, 1], minlength=n)
    flat = v.reshape(n, -1)
    for _ in range(iterations):
        flat = _neighbour_sums(flat, edges, start=flat) / count[:, None]
    return flat.reshape(v.shape)


def _neighbour_sums(flat, edges, weights=None, start=None):
    """(N, C) each vertex's sum of ``flat`` (N, C) over its neighbours along ``edges`` (E, 2),
    each neighbour times its ``weights`` (N,) if given, added to ``start`` (N, C) if given."""
    n, a, b = len(flat), edges[:, 0], edges[:, 1]
    w = flat if weights is None else flat * weights[:, None]
    return np.stack([(np.zeros(n) if start is None else start[:, c]) + np.bincount(a, weights=w[b, c], minlength=n) +
                     np.bincount(b, weights=w[a, c], minlength=n) for c in range(flat.shape[1])], axis=1)


def prolong(values, count, edges, iterations=PROLONG_ITERATIONS):
    """(count, C) ``values`` (K, C), given at the first K vertices of a mesh of ``count`` vertices
    joined by ``edges`` (E, 2), carried to the others: outward first (each vertex not yet reached
    takes the mean of its reached neighbours: the nearest given values), then ``iterations`` passes in
    which each vertex not given takes the mean of all its neighbours (on a refinement of the K-vertex
    mesh, nearer the linear interpolation inside it; not exact at a border, where a vertex's
    neighbourhood is one-sided: tests/test_oblique.py). 0 where no chain of edges reaches a given vertex."""
    given = np.asarray(values, np.float64)
    k = len(given)
    flat = np.zeros((count, given[0].size if k else 1))
    flat[:k] = given.reshape(k, -1)
    edges = np.asarray(edges, np.int64).reshape(-1, 2)

    def neighbour_sums(weights):
        return _neighbour_sums(flat, edges, weights), _neighbour_sums(weights[:, None], edges)[:, 0]

    reached = np.arange(count) < k
    while not reached.all():
        sums, counts = neighbour_sums(reached.astype(np.float64))
        new = ~reached & (counts > 0)
        if not new.any():
            break
        flat[new] = sums[new] / counts[new, None]
        reached |= new
    free = np.flatnonzero((np.arange(count) >= k) & reached)
    for _ in range(iterations if len(free) else 0):
        sums, counts = neighbour_sums(reached.astype(np.float64))
        flat[free] = sums[free] / counts[free, None]
    return flat.reshape((count,) + given.shape[1:]) if k else flat[:, :0]


def incidence_shares(irradiance, incidence, groups, smooth=None):
    """Oblique Light with light groups: [(share, cosine)] of the whole light, one pair per group
    (its bakes B_g, T_g from ``groups`` = [(B_g, T_g)]) and one for the light in no group (B - Σ B_g,
    T - Σ T_g), each share its part of the light (summing to 1): the whole light's factor is then the
    groups' factors and the rest's, so its result is their results' sum (core.prepass_gather).
    ``smooth``: applied to each B and T before their cosine (``incidence_cosine``), not to the shares."""
    b, t = np.asarray(irradiance, np.float64), np.asarray(incidence, np.float64)
    parts = [(np.asarray(bg, np.float64), np.asarray(tg, np.float64)) for bg, tg in groups]
    parts.append((np.maximum(b - sum(p[0] for p in parts), 0.0), np.maximum(t - sum(p[1] for p in parts), 0.0)))
    whole = sum(p[0] for p in parts)
    lit = whole > 0
    return [(np.where(lit, bg / np.where(lit, whole, 1.0), 1.0 / len(parts)), incidence_cosine(bg, tg, smooth))
            for bg, tg in parts]


def incidence_cosine(irradiance, incidence, smooth=None):
    """(samples, 3) the mean incident cosine per sample and colour: B / 2T of the irradiance bake
    B and the incidence bake T (swiss_sss_addon.prepass_bake._bake_incidence); 1 (the normal beam,
    no correction) where either bake saw no light. ``smooth`` (a function of an (N, 3) array, e.g.
    ``smooth_over_mesh`` over the sample mesh): B and T each averaged over a neighbourhood first, so
    that the cosine is the ratio of the neighbourhood's sums (a few noisy bake paths per sample give
    an unbiased T; their ratio alone would not be: the mean of 1/T is above 1/mean T)."""
    b, t = np.asarray(irradiance, np.float64), np.asarray(incidence, np.float64)
    if smooth is not None:
        b, t = smooth(b), smooth(t)
    lit = (b > 1e-12) & (t > 1e-12)
    return np.clip(np.where(lit, b / np.where(lit, 2.0 * t, 1.0), 1.0), 0.0, 1.0)


TRANSMITTANCE_FLOOR = 1e-3     # below it a part counts as opaque (T0 = 0: a Lambertian exit, nothing through)
_MU, _MU_W = np.polynomial.legendre.leggauss(48)
_MU, _MU_W = 0.5 * (_MU + 1.0), 0.5 * _MU_W        # on (0, 1)


def thin_exit_norm(tau):
    """N(tau) = 2 int_0^1 (1 - exp(-tau/mu)) mu dmu = 1 - 2 E3(tau): the exitance of a slab of optical
    thickness tau whose light is emitted uniformly in depth, per unit radiance at normal incidence
    over its Lambertian equivalent; 2 tau for tau -> 0, 1 for tau -> inf (48-point Gauss-Legendre in
    mu: the integrand is smooth, exp(-tau/mu) -> 0 as mu -> 0)."""
    tau = np.asarray(tau, np.float64)
    out = np.zeros(tau.shape)
    flat = tau.reshape(-1)
    body = out.reshape(-1)
    for mu, w in zip(_MU, _MU_W):
        body += 2.0 * w * mu * -np.expm1(-flat / mu)
    return out


def thin_exit(sigma_t, thickness):
    """(T0, 1/N - 1), each (n, 3), of a part of extinction ``sigma_t`` (3,) at surface points of
    ``thickness`` (n,) (np.inf: no far side): T0 = exp(-sigma_t d), its transmittance at normal
    incidence, and the exit shape's normalisation, so that a thin part's light leaves with radiance
    (1 - T0^(1/mu)) (1 + value) x its Lambertian equivalent: the light a slab of optical thickness
    tau = sigma_t d emits uniformly in depth (its cosine-weighted mean is 1; tau -> inf: 1, Lambertian).
    Both 0 where T0 < TRANSMITTANCE_FLOOR (a thick part, an open mesh)."""
    d = np.asarray(thickness, np.float64).reshape(-1, 1)
    finite = np.isfinite(d)
    tau = np.where(finite, np.asarray(sigma_t, np.float64).reshape(1, 3) * np.where(finite, d, 0.0), np.inf)
    t0 = np.exp(-tau)
    thin = t0 >= TRANSMITTANCE_FLOOR
    norm = thin_exit_norm(np.where(thin, np.maximum(tau, 1e-6), 1.0))
    return np.where(thin, t0, 0.0), np.where(thin, 1.0 / norm - 1.0, 0.0)


def uniform_exit(tau, mu):
    """A thin part's exit shape (the node group's, thin_exit): (1 - exp(-tau/mu)) / N(tau), the radiance
    of light emitted uniformly through a slab of optical thickness ``tau`` at view cosine ``mu``,
    over its Lambertian equivalent (broadcast arrays)."""
    tau, mu = np.broadcast_arrays(np.asarray(tau, np.float64), np.maximum(np.asarray(mu, np.float64), 1e-6))
    return -np.expm1(-tau / mu) / thin_exit_norm(tau)
