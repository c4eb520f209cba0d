"""Ray casting against a triangle mesh: the first surface along each ray (bpy-free).

The prepass asks, for every surface sample, how far the medium goes inward along -N (its part's
local thickness, ``core.prepass_gather``). That is one ray per sample, up to a million per object,
so the rays are cast in parallel numba against a bounding-volume hierarchy over the triangles:

* build: the triangles' centroids are split at the median of the widest axis until at most
  ``LEAF`` remain (an explicit stack, no recursion); each node keeps the box of its triangles;
* traversal: per ray, a stack of nodes; a node whose box the ray misses, or meets beyond the best
  hit so far, is skipped; leaves test their triangles with Moller-Trumbore (both faces: any
  surface ends the medium, whichever way it faces);
* refit (``Hierarchy(vertices, tris, split=)``): the same triangles moved (a deforming object's next frame) keep the
  tree's split into nodes and get their boxes again, bottom-up (a tenth of a build); the first hit
  is the same whatever the boxes, as long as each box holds its triangles, so only the cost of a
  cast depends on it: when the boxes' summed surface area has grown by REFIT_GROWTH against the
  root box's since the build, the tree is built again.

Without numba the same answer comes from a vectorised brute force (every ray against every
triangle, in blocks): exact, slow on large meshes.
"""
import numpy as np

from ._jit import HAVE_NUMBA, njit, prange

LEAF = 4
STACK = 128
NO_HIT = np.inf
GRAZING = 1e-9         # |det| below this x |e1| |e2|: the ray runs in the triangle's plane (no hit)
EDGE = 1e-9             # barycentric slack: a ray through a shared edge or vertex hits (symmetric meshes)
REFIT_GROWTH = 1.5      # a refit tree whose boxes grew this much (relative to the root's) is built again


@njit
def _build(centroids, lo_tri, hi_tri):
    n = centroids.shape[0]
    order = np.arange(n)
    capacity = max(1, 2 * n)
    lo = np.empty((capacity, 3))
    hi = np.empty((capacity, 3))
    left = np.full(capacity, -1, np.int64)
    start = np.zeros(capacity, np.int64)
    count = np.zeros(capacity, np.int64)
    stack_node = np.empty(256, np.int64)
    stack_node[0] = 0
    start[0], count[0] = 0, n
    top, used = 1, 1
    while top > 0:
        top -= 1
        node = stack_node[top]
        s, c = start[node], count[node]
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for i in range(s, s + c):
            t = order[i]
            for k in range(3):
                lo[node, k] = min(lo[node, k], lo_tri[t, k])
                hi[node, k] = max(hi[node, k], hi_tri[t, k])
                clo[k] = min(clo[k], centroids[t, k])
                chi[k] = max(chi[k], centroids[t, k])
        if c <= LEAF:
            continue
        axis = 0
        for k in range(1, 3):
            if chi[k] - clo[k] > chi[axis] - clo[axis]:
                axis = k
        if not chi[axis] - clo[axis] > 0.0:
            continue              # all centroids at one point: a leaf of more than LEAF triangles
        keys = np.empty(c)
        for i in range(c):
            keys[i] = centroids[order[s + i], axis]
        sorted_part = order[s:s + c][np.argsort(keys, kind="mergesort")]
        order[s:s + c] = sorted_part
        half = c // 2
        a, b = used, used + 1
        used += 2
        left[node] = a
        start[a], count[a] = s, half
        start[b], count[b] = s + half, c - half
        if top + 2 > stack_node.shape[0]:
            raise ValueError("raycast: the hierarchy is deeper than its build stack")
        stack_node[top] = a
        stack_node[top + 1] = b
        top += 2
    return lo[:used].copy(), hi[:used].copy(), left[:used].copy(), start[:used].copy(), count[:used].copy(), order


@njit
def _hit_triangle(ox, oy, oz, dx, dy, dz, v0, v1, v2, best, t_min):
    e1x, e1y, e1z = v1[0] - v0[0], v1[1] - v0[1], v1[2] - v0[2]
    e2x, e2y, e2z = v2[0] - v0[0], v2[1] - v0[1], v2[2] - v0[2]
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    # a ray in (or grazing) the triangle's plane, or a sliver: no hit
    if abs(det) <= GRAZING * np.sqrt((e1x * e1x + e1y * e1y + e1z * e1z) * (e2x * e2x + e2y * e2y + e2z * e2z)):
        return best
    inv = 1.0 / det
    tx, ty, tz = ox - v0[0], oy - v0[1], oz - v0[2]
    u = (tx * px + ty * py + tz * pz) * inv
    if u < -EDGE or u > 1.0 + EDGE:
        return best
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < -EDGE or u + v > 1.0 + EDGE:
        return best
    t = (e2x * qx + e2y * qy + e2z * qz) * inv
    if t > t_min and t < best:
        return t
    return best


@njit
def _cast_one(ox, oy, oz, dx, dy, dz, reach, t_min, vertices, tris, lo, hi, left, start, count, order):
    best = reach
    ix = 1.0 / dx if dx != 0.0 else np.inf
    iy = 1.0 / dy if dy != 0.0 else np.inf
    iz = 1.0 / dz if dz != 0.0 else np.inf
    stack = np.empty(STACK, np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        # slab test (NaN-safe: a zero direction component gives +-inf bounds)
        t0, t1 = 0.0, best
        for k in range(3):
            o = ox if k == 0 else (oy if k == 1 else oz)
            inv = ix if k == 0 else (iy if k == 1 else iz)
            a = (lo[node, k] - o) * inv
            b = (hi[node, k] - o) * inv
            if np.isnan(a) or np.isnan(b):       # the ray runs in the box's plane: inside when o is
                if o < lo[node, k] or o > hi[node, k]:
                    t0, t1 = 1.0, 0.0
                continue
            if a > b:
                a, b = b, a
            t0 = max(t0, a)
            t1 = min(t1, b)
        if t0 > t1:
            continue
        if left[node] < 0:
            for i in range(start[node], start[node] + count[node]):
                t = order[i]
                best = _hit_triangle(ox, oy, oz, dx, dy, dz, vertices[tris[t, 0]], vertices[tris[t, 1]],
                                     vertices[tris[t, 2]], best, t_min)
        else:
            if top + 2 > STACK:
                raise ValueError("raycast: the hierarchy is deeper than the traversal stack")
            stack[top] = left[node]
            stack[top + 1] = left[node] + 1
            top += 2
    return best


@njit(parallel=True)
def _cast_all(origins, directions, reach, t_min, vertices, tris, lo, hi, left, start, count, order, out):
    for r in prange(origins.shape[0]):
        t = _cast_one(origins[r, 0], origins[r, 1], origins[r, 2], directions[r, 0], directions[r, 1],
                      directions[r, 2], reach, t_min, vertices, tris, lo, hi, left, start, count, order)
        out[r] = t if t < reach else NO_HIT


def _cast_numpy(origins, directions, reach, t_min, vertices, tris, block=256, tri_block=4096):
    out = np.full(len(origins), np.inf)
    v0, v1, v2 = vertices[tris[:, 0]], vertices[tris[:, 1]], vertices[tris[:, 2]]
    e1, e2 = v1 - v0, v2 - v0
    for first in range(0, len(origins), block):
        o, d = origins[first:first + block, None, :], directions[first:first + block, None, :]
        best = np.full(o.shape[0], float(reach))
        for tf in range(0, len(tris), tri_block):
            a, b, c = v0[None, tf:tf + tri_block], e1[None, tf:tf + tri_block], e2[None, tf:tf + tri_block]
            p = np.cross(d, c)
            det = np.sum(b * p, axis=-1)
            det = np.where(np.abs(det) > GRAZING * np.linalg.norm(b, axis=-1) * np.linalg.norm(c, axis=-1), det, 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                s = o - a
                u = np.sum(s * p, axis=-1) * inv
                q = np.cross(s, b)
                v = np.sum(d * q, axis=-1) * inv
                t = np.sum(c * q, axis=-1) * inv
            ok = (det != 0.0) & (u >= -EDGE) & (u <= 1.0 + EDGE) & (v >= -EDGE) & (u + v <= 1.0 + EDGE) & (t > t_min)
            t = np.where(ok, t, np.inf)
            best = np.minimum(best, t.min(axis=1))
        out[first:first + len(best)] = np.where(best < reach, best, np.inf)
    return out


@njit
def _refit(lo_tri, hi_tri, left, start, count, order):
    """The boxes of a built tree (``left``, ``start``, ``count``, ``order`` of _build) around
    triangles with the boxes lo_tri / hi_tri: children are numbered after their parent, so one pass
    from the last node up gives every leaf its triangles' box and every inner node its children's."""
    nodes = left.shape[0]
    lo = np.empty((nodes, 3))
    hi = np.empty((nodes, 3))
    for node in range(nodes - 1, -1, -1):
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        if left[node] < 0:
            for i in range(start[node], start[node] + count[node]):
                t = order[i]
                for k in range(3):
                    lo[node, k] = min(lo[node, k], lo_tri[t, k])
                    hi[node, k] = max(hi[node, k], hi_tri[t, k])
        else:
            for child in (left[node], left[node] + 1):
                for k in range(3):
                    lo[node, k] = min(lo[node, k], lo[child, k])
                    hi[node, k] = max(hi[node, k], hi[child, k])
    return lo, hi


def _box_areas(lo, hi):
    """The summed surface area of the boxes over the root box's (a tree's looseness)."""
    e = np.maximum(hi - lo, 0.0)
    area = e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 0] * e[:, 2]
    return float(area.sum() / max(area[0], 1e-300))


class Hierarchy:
    """The bounding-volume hierarchy of one triangle mesh (vertices (V, 3), tris (T, 3) int),
    cast against by ``first_hits``. Built (numba), or with ``split`` (another Hierarchy's
    ``split``, made for the same triangles at other vertex positions) refit: that tree's nodes
    with new boxes, built anew instead where the refit boxes would be REFIT_GROWTH looser than the
    tree was when it was built (``refitted`` says which). The arrays of ``split`` are only read, so
    a kept split serves any number of later meshes."""

    def __init__(self, vertices, tris, split=None):
        self.vertices = np.ascontiguousarray(vertices, np.float64).reshape(-1, 3)
        self.tris = np.ascontiguousarray(tris, np.int64).reshape(-1, 3)
        self.tree, self.split, self.refitted = None, None, False
        if not len(self.tris) or not HAVE_NUMBA:
            return
        corners = self.vertices[self.tris]                         # (T, 3, 3)
        lo_tri, hi_tri = corners.min(axis=1), corners.max(axis=1)
        lo = None
        if split is not None:
            left, start, count, order, built = split
            if len(order) != len(self.tris):
                raise ValueError("split: made for {} triangles, the mesh has {}".format(len(order), len(self.tris)))
            lo, hi = _refit(lo_tri, hi_tri, left, start, count, order)
            if _box_areas(lo, hi) > REFIT_GROWTH * built:
                lo = None                                          # too loose: built again
            else:
                self.refitted, self.split = True, split
        if lo is None:
            lo, hi, left, start, count, order = _build(corners.mean(axis=1), lo_tri, hi_tri)
            self.split = (left, start, count, order, _box_areas(lo, hi))
        # the boxes grown by the barycentric slack, so that a ray the triangle test accepts is never
        # culled by a box it touches (a ray through a pole vertex of a symmetric mesh)
        pad = EDGE * (float(np.max(np.abs(self.vertices))) + float(np.max(hi - lo)) + 1e-300)
        self.tree = (lo - pad, hi + pad, left, start, count, order)

    def first_hits(self, origins, directions, reach, t_min=0.0):
        """As the module's ``first_hits`` on this mesh."""
        origins = np.ascontiguousarray(origins, np.float64).reshape(-1, 3)
        directions = np.ascontiguousarray(directions, np.float64).reshape(-1, 3)
        if origins.shape != directions.shape:
            raise ValueError("directions: expected one per origin")
        reach = float(reach)
        out = np.full(len(origins), np.inf)
        if not len(origins) or not len(self.tris) or not reach > 0:
            return out
        if self.tree is None:
            return _cast_numpy(origins, directions, reach, float(t_min), self.vertices, self.tris)
        _cast_all(origins, directions, reach, float(t_min), self.vertices, self.tris, *self.tree, out)
        return out


def first_hits(origins, directions, vertices, tris, reach, t_min=0.0, hierarchy=None):
    """Distance along each ray (origins (R, 3), unit directions (R, 3)) to the first triangle of
    the mesh (vertices (V, 3), tris (T, 3) int) hit at t > t_min, np.inf where none is within
    ``reach``. A ray through an edge or a vertex shared by triangles hits them (EDGE).
    ``hierarchy``: that mesh's Hierarchy, already built (else one is built for this call)."""
    if hierarchy is None:
        hierarchy = Hierarchy(vertices, tris)
    return hierarchy.first_hits(origins, directions, reach, t_min)


def inward_thickness(positions, normals, vertices, tris, reach, offset, hierarchy=None):
    """Each surface point's distance to the first surface along -N (the local thickness of its
    part), np.inf where none is within ``reach``: the ray starts ``offset`` inside and a face met
    within another ``offset`` is the point's own neighbourhood (a crease), not the far side.
    ``hierarchy``: the mesh's Hierarchy, already built."""
    positions = np.asarray(positions, np.float64).reshape(-1, 3)
    normals = np.asarray(normals, np.float64).reshape(-1, 3)
    hits = first_hits(positions - offset * normals, -normals, vertices, tris, reach, t_min=offset,
                      hierarchy=hierarchy)
    return hits + offset
