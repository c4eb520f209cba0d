"""The gather of every SSS component at the query points from the prepass samples (no bpy).

Exitance per component, DESIGN.md §2 (after Jensen & Buhler 2002, eq. 5: the illumination map
integrated with the diffusion profile):

    V(x) = Σ_i Rd(|x − x_i|) · B_i · s_i · A_i        over the samples i of the component's side

with B_i = E_i/π the baked irradiance, A_i the sample's area and s_i its power correction
(``prepass_math.energy_scale``): the quadrature correction 1/lattice_factor on a flat lattice, and
a cap so that no sample gives out more than the profile's total (thin and concave parts). The
tables are those of ``core.contract.COMPONENT_SOURCE``; all components of one table share one tree
(``profiles.gather.Gatherer``), queried in chunks so that a caller can show progress.

Thin parts (``thickness`` given: each sample's distance to the far side of its part along -N,
inf where there is none within reach). A sample in a part thin enough to let light through
(multipole T(d) / R(inf) above THIN_FRACTION in a channel, ``profiles.slab``) hands its own
side a_i Rd and the far side b_i Rd, told apart by the normals:

    V(x) += Rd(|x - x_i|) B_i A_i [ a_i (1 + n_i . n_x) / 2 + b_i (1 - n_i . n_x) / 2 ]

a_i = f_R(d_i) x the energy scale of the kernel's weight on its own side, b_i = f_T(d_i) x total /
the kernel's weight on the far side (the light the part transmits instead of a semi-infinite
reflectance from the far side); what a far side smaller than the profile cannot take goes to a_i. The normal factor is linear in n_x, so it is four fields of the
thin samples (Rd B A (a + b)/2 and Rd B A (a - b)/2 n_i,k, k = x, y, z) in one traversal, the query
normal applied afterwards; thick samples keep the one gather and the cap. docs/accuracy.md §6.

Slab Shapes (``slab_shapes``): the thin samples' light goes out with the slab's own radial shapes
instead of Rd's, per class of thickness (profiles.slab.slab_tables): a_i with the lit table from
x_i, b_i with the far table from the point opposite, x_i - d_i n_i; a_i and b_i from the kernel
weights of those two tables (``_shape_weights``), read at one sample per cell of half the
thickness and shared in it (``_representatives``); classes with few samples take a neighbour's
tables (``_grouped_classes``: each class costs two traversals per query).

Exit shapes (``exit_shape``, Oblique Light): the node group multiplies each table's result by the
table's exit shape at the view cosine, a reflection's (profiles.oblique.exit_shape,
multiple_exit_shape); the light a thin part transmits is divided by it at each query (the render
gives it back Lambertian): Thin Parts' thin gathers carry the reflected and the transmitted light
apart (four more fields), Slab Shapes' far tables are transmitted light. docs/accuracy.md §8.2.
"""
import hashlib
import time

import numpy as np

from . import prepass_math as pm
from ._physics import gather as profile_gather, oblique, slab
from .contract import COMPONENT_SOURCE, SINGLE_TABLE

QUERY_CHUNK = 2048      # queries per Gatherer call: chunked results equal one call; progress per chunk
THIN_FRACTION = 1e-3    # T(d) / R(inf) above which a sample is in a thin part (any channel)
# The far side's kernel weight is expected to be lattice x (the profile's energy beyond d); where
# the mesh shows less (the far side sampled coarser, or not all there), b_i is raised at most
# 1 / FAR_FLOOR times the expectation, never without bound.
FAR_FLOOR = 0.5
# The energy weights and the normal weights in one traversal when at least this share of the
# samples is thin (below, the normal weights' three fields at every sample cost more than a second
# traversal at the thin ones); the same for the gather of a table's thin and thick samples (four
# fields at every sample against the thick samples' one and the thin samples' four).
MERGE_THIN = 0.5
# The exit shape a thin part's transmitted light is divided by is taken as at least this (the node
# group floors it at 0: a grazing view of a high-index medium).
EXIT_FLOOR = 0.05
# Slab shapes: a thin sample hands its light out with the slab's own radial shapes (profiles.slab.
# slab_tables), one pair of tables per class of thickness, classes SHAPE_CLASSES per octave of d.
SHAPE_CLASSES = 2
# The far table peaks opposite the entry point (over a quarter of the thickness), which the tree's
# expansions resolve less well than the semi-infinite shape: the two-plane slab's totals within
# 3.4 % at the default bound, 0.9 % at 0.05, exact at 0 (tests/test_gather_thin.py); the tighter
# bounds cost the traversal several times over.
SHAPE_ERROR_BOUND = 0.2
# The energy cap's kernel sums (every sample's own, over the surface) with a looser bound than the
# gathers' ERROR_BOUND: they set a factor min(total / sum, 1 / lattice) per sample, not the light
# itself. On the deforming demo head (a development run, the same bake for both) 0.3 moves the
# results by 0.14 / 0.02 / 0.08 / 0.01 % RMS (sss1_front, single, sss2_front, sss3_back), a quarter
# of the bake's own noise there (0.59 / 1.71 / 0.33 / 0.37 %), and takes a third less time
# (0.4: 0.31 % and half the time). None: the gathers' bound.
ENERGY_ERROR_BOUND = 0.3
# Slab Shapes' weights are read at one representative sample per cell of SHAPE_CELL x the lower edge
# of its thickness class (and per facing: the normal's dominant axis and sign; per bin of
# SHAPE_NORMAL_BIN in each normal component and of 1/SHAPE_THICKNESS_BINS octave of thickness, so
# that the points opposite a cell's samples stay together on a curved part) and shared by the
# cell's other samples: they are the kernels' coverage of the surface around the sample and around
# the point opposite, which changes over the kernels' scale (the thickness), not from one sample to
# the next; what does (the quadrature of the sample's spacing, its near field) is carried over by
# the ratio of the two samples' own plain kernel sums. Only samples at least SHAPE_POOL times finer
# than the cell are pooled (a coarse sample is its own representative). (Thin Parts' far-side
# weight cannot be shared so: it collects the semi-infinite kernel's energy beyond the thickness,
# which changes by e^(-sigma_tr dd) between two samples of one class.)
SHAPE_CELL = 0.5
# Each class costs two traversals per query in its reach, however few samples it holds (a long
# table's reach is the whole object: the translucent head's 17 classes, most of them rims and
# creases of a few hundred samples or fewer, cost 4x the Thin Parts gather). So a class with under
# SHAPE_MIN_SHARE of the thin samples joins the nearest class that has that many, if it is at most
# SHAPE_JOIN classes away (its samples then take that class's tables, a thickness off by at most
# SHAPE_JOIN / SHAPE_CLASSES octaves); the others join their neighbours, SHAPE_SPAN classes at
# most together, taking the most populous one's tables (_grouped_classes).
SHAPE_MIN_SHARE = 0.05
SHAPE_JOIN = 2
SHAPE_SPAN = 4
SHAPE_POOL = 2.0
SHAPE_NORMAL_BIN = 0.1
SHAPE_THICKNESS_BINS = 8
SHAPE_CACHE_SIZE = 128      # slab shape tables kept between gathers ({(table content, class, ...): tables}; a skin
#                             material: 4 tables x about 12 classes; each entry up to ~0.4 MB)
_SHAPE_CACHE = {}


def _side_factors(f_R, f_T, total, own, far, expected, lattice):
    """(a, b), each (n, 3): the factors on a thin sample's power for its own side and the far side
    from the kernel's weights there (own, far), so that its own side gets f_R x total and the far
    side f_T x total; ``expected`` is what a flat far side would weigh (the far weight is taken as
    at least FAR_FLOOR of it, where the far side is sampled sparsely)."""
    lit = total > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        b = np.where(lit, f_T * total / np.where(lit, np.maximum(far, FAR_FLOOR * expected), 1.0), 0.0)
    # What the far side cannot take (it is smaller than the profile: a small object, a rim)
    # leaves on the sample's own side: the light the slab does not absorb still comes out.
    kept = np.where(lit, np.maximum(f_T * total - b * far, 0.0) / np.where(lit, total, 1.0), 0.0)
    return (f_R + kept) * pm.energy_scale(own, total, lattice), b


def _grouped_classes(number):
    """Each sample's class ``number`` replaced by its group's: the class whose tables its samples
    take (SHAPE_MIN_SHARE ff.)."""
    classes, counts = np.unique(number, return_counts=True)
    big = classes[counts >= SHAPE_MIN_SHARE * len(number)]
    to = {}
    for k in classes:
        if len(big):
            nearest = big[np.argmin(np.abs(big - k))]
            if abs(nearest - k) <= SHAPE_JOIN:
                to[k] = nearest
    rest = [(k, c) for k, c in zip(classes, counts) if k not in to]
    while rest:                      # the others in runs of neighbours, SHAPE_SPAN classes at most
        run = [rest.pop(0)]
        while rest and rest[0][0] - run[0][0] < SHAPE_SPAN and all(
                not run[0][0] < b < rest[0][0] for b in big):
            run.append(rest.pop(0))
        head = max(run, key=lambda kc: kc[1])[0]
        for k, _count in run:
            to[k] = head
    lookup = np.array([to[k] for k in classes], np.int64)
    return lookup[np.searchsorted(classes, number)]


def _freeze(value):
    """The numpy arrays in ``value`` made read-only (a cached value is shared by later gathers)."""
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, dict):
        for v in value.values():
            _freeze(v)
    elif isinstance(value, (tuple, list)):
        for v in value:
            _freeze(v)


def _nbytes(value):
    """The bytes of the numpy arrays in ``value`` (nested tuples, lists and dicts)."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, dict):
        return sum(_nbytes(v) for v in value.values())
    if isinstance(value, (tuple, list)):
        return sum(_nbytes(v) for v in value)
    return 0


class GatherCache:
    """What ComponentGather computes from the geometry and the tables alone (the energy cap's and
    Thin Parts' kernel weights, Slab Shapes' weights, the quadrature factors), by a key that holds a
    digest of every input it depends on: an object's light groups reuse it within a prepass, and a
    later prepass of the same geometry and tables (lights, camera or weights changed) reuses it too.
    At most ``max_bytes`` of arrays are kept, the least recently used dropped first; an entry larger
    than that is not kept. The arrays of a kept value are made read-only (later gathers share them)."""

    def __init__(self, max_bytes):
        self.max_bytes = int(max_bytes)
        self._entries = {}           # key -> (value, bytes), oldest first (dicts keep insertion order)
        self.bytes = 0

    def get(self, key, default=None):
        hit = self._entries.pop(key, None)
        if hit is None:
            return default
        self._entries[key] = hit     # now the most recently used
        return hit[0]

    def __setitem__(self, key, value):
        old = self._entries.pop(key, None)
        if old is not None:
            self.bytes -= old[1]
        size = _nbytes(value)
        if size > self.max_bytes:
            return
        _freeze(value)
        while self._entries and self.bytes + size > self.max_bytes:
            self.bytes -= self._entries.pop(next(iter(self._entries)))[1]
        self._entries[key] = (value, size)
        self.bytes += size

    def __len__(self):
        return len(self._entries)

    def clear(self):
        self._entries.clear()
        self.bytes = 0


class ComponentGather:
    """The gather of ``components`` for one object: ``steps()`` yields the fraction done; then
    ``results`` holds {component: (Q, 3) float32} and ``info`` the timings and energy figures."""

    def __init__(self, positions, areas, irradiance, sides, queries, luts, components, conserve_energy=True,
                 quadrature=True, method="auto", cache=None, entry_scale=None, normals=None,
                 query_normals=None, thickness=None, media=None, incidence=None, incidence_diffuse=(),
                 slab_shapes=False, exit_shape=None):
        # Only samples that carry area take part (degenerate faces and loose vertices carry none; a
        # zero-area sample at a query point would be a 0 x infinity in the gather's point rule).
        keep = np.asarray(areas) > 0
        self.positions, self.areas = np.asarray(positions)[keep], np.asarray(areas)[keep]
        self.power, self.sides = np.asarray(irradiance)[keep], np.asarray(sides)[keep]
        self.queries = np.asarray(queries)
        # Thin parts: the samples' outward normals and thickness, the queries' normals.
        self.thickness = None
        if thickness is not None:
            if normals is None or query_normals is None:
                raise ValueError("thickness: needs the samples' normals and the queries' normals")
            if not conserve_energy:
                raise ValueError("thickness: needs conserve_energy (the kernel's weight on each side)")
            self.thickness = np.asarray(thickness, np.float64)[keep]
            self.normals = np.asarray(normals, np.float64)[keep]
            self.query_normals = np.asarray(query_normals, np.float64)
            if self.query_normals.shape != self.queries.shape:
                raise ValueError("query_normals: expected one normal per query")
        # {table key: (sigma_a, sigma_s', eta[, g])} of the tables' media (default: the LUT's own params)
        self.media = dict(media or {})
        self.thin = {}          # {table key: (sample rows, (a + b)/2 power, (a - b)/2 power)}
        # with slab shapes: {table key: [(sample rows, a power, b power, lit table, far table)] per class}
        self.slab_shapes = bool(slab_shapes)
        self.shaped = {}
        # {table key: (N, 3)} a factor on the light entering that table's gather (a pre-scatter
        # texture); the energy cap and the quadrature factors stay those of the geometry.
        self.entry_scale = {key: np.asarray(value, np.float64)[keep] for key, value in (entry_scale or {}).items()}
        # Oblique Light: (N, 3) each sample's mean incident cosine (outside); its light is raised by
        # what the table's medium reflects more at that incidence than under the normal beam. Or a
        # list of (share, cosine) pairs, (N, 3) each, the shares of the light summing to 1: the light
        # of several sources (light groups) each at its own incidence, so that the whole light's
        # result is the sum of the sources' results (the factor is not linear in the cosine).
        if incidence is None:
            self.incidence = None
        elif isinstance(incidence, (list, tuple)):
            self.incidence = [(np.asarray(share, np.float64)[keep], np.asarray(mu, np.float64)[keep])
                              for share, mu in incidence]
        else:
            self.incidence = [(np.ones_like(np.asarray(incidence, np.float64)[keep]),
                               np.asarray(incidence, np.float64)[keep])]
        # the tables whose factor is divided by its average over directions (artist input: its colour
        # holds on average over a lit convex part)
        self.incidence_diffuse = set(incidence_diffuse)
        # The exit shapes (profiles.oblique.exit_shape and multiple_exit_shape; the node group
        # multiplies each table's result by its table's shape at render time): a reflection's. The
        # light a thin part transmits leaves another way, so its share at each query is divided by
        # the shape at the camera's view, where the render multiplies it back (it stays Lambertian):
        # ({table key: coefficients (K + 1, 3) of sum_k c_k mu^k}, (Q,) the queries' view cosines)
        # or None. (Coefficients alone, not a dict: the single-scattering table's.)
        self.exit_shape = None
        if exit_shape is not None:
            coefficients, view = exit_shape
            if not isinstance(coefficients, dict):
                coefficients = {SINGLE_TABLE: coefficients}
            self.exit_shape = ({k: np.asarray(c, np.float64) for k, c in coefficients.items()},
                               np.clip(np.asarray(view, np.float64), 0.0, 1.0))
            if self.exit_shape[1].shape != (len(self.queries),):
                raise ValueError("exit_shape: expected one view cosine per query")
        self.luts, self.components = luts, list(components)
        self.conserve_energy, self.quadrature, self.method = conserve_energy, quadrature, method
        self.results = {}
        self.info = {}
        # {(id(lut), digest of the sample spacings): (lut, factors)}, shared by the gathers of one
        # prepass: linked duplicates and instances made real have the same samples, the factors
        # (a deterministic function of the table and the spacings) are computed once for all.
        self.cache = {} if cache is None else cache

    def _by_table(self):
        """{table key: [(component, side)]} in the order the components come."""
        by_table = {}
        for component in self.components:
            table, side = COMPONENT_SOURCE[component]
            by_table.setdefault(table, []).append((component, side))
        return by_table

    def _lattice(self, lut):
        # The quadrature factor from the gather itself (exact sums): it follows its near-field rule.
        spacings = np.sqrt(self.areas)
        key = (id(lut), hashlib.sha1(np.ascontiguousarray(spacings, np.float64).tobytes()).hexdigest())
        hit = self.cache.get(key)
        if hit is not None and hit[0] is lut:
            return hit[1]
        start = time.perf_counter()

        def factor(h):               # each node's factor kept too: a deformed mesh asks mostly the same nodes
            node = ("lattice node", id(lut), h)
            hit = self.cache.get(node)
            if hit is not None and hit[0] is lut:
                return hit[1]
            value = pm.lattice_factor(lut, h, gather=lambda *args: profile_gather.gather(*args, method="brute"))
            self.cache[node] = (lut, value)
            return value
        factors = pm.lattice_factors(lut, spacings, factor=factor)
        self.cache[key] = (lut, factors)
        self.info["lattice_s"] = self.info.get("lattice_s", 0.0) + time.perf_counter() - start
        return factors

    def corrected_irradiance(self, by_table):
        """{table key: (N, 3) irradiance × energy scale}; records the capped fraction per table."""
        start = time.perf_counter()
        out, capped = {}, {}
        weights = None
        if self.conserve_energy and len(self.positions):
            # How much of each sample's power its profile hands to the surface (the samples' own
            # dense quadrature); more than the profile's total happens in thin and concave parts.
            # One traversal for every table.
            keys = list(by_table)
            # A function of the geometry and tables only: the gathers of one object's light groups
            # (the same samples, another irradiance) share it through the lattice cache.
            digest = hashlib.sha1(np.ascontiguousarray(self.positions, np.float64).tobytes() +
                                  np.ascontiguousarray(self.areas, np.float64).tobytes()).hexdigest()
            cache_key = ("energy", digest, tuple((k, id(self.luts[k])) for k in keys), self.method)
            hit = self.cache.get(cache_key)
            factors = self._slab_factors(by_table)
            toward = None
            if hit is not None and all(a is b for a, b in zip(hit[0], (self.luts[k] for k in keys))):
                weights = hit[1]
            else:
                weights_start = time.perf_counter()
                merged = None if self.slab_shapes else self._merged_weights(factors, by_table)
                if merged is not None:
                    weights, toward = merged
                else:
                    weights = profile_gather.gather(self.positions, self.areas, np.ones((len(self.positions), 3)),
                                                     np.zeros(len(self.positions), np.int8), self.positions,
                                                     {k: self.luts[k] for k in keys}, [(k, "all") for k in keys],
                                                     **self._energy_method())
                self.cache[cache_key] = ([self.luts[k] for k in keys], weights)
                self.info["energy_weights_s"] = time.perf_counter() - weights_start
        else:
            factors, toward = {}, None
        shapes = {}
        if self.slab_shapes and factors and weights is not None:
            shapes_start = time.perf_counter()
            shapes = self._shape_weights(factors, {key: weights[:, number] for number, key in enumerate(by_table)})
            self.info["shape_weights_s"] = time.perf_counter() - shapes_start
        if toward is None and not self.slab_shapes:     # not already from the merged traversal
            normals_start = time.perf_counter()
            toward = self._normal_weights(factors, by_table)
            if toward is not None:
                self.info["normal_weights_s"] = time.perf_counter() - normals_start
        for number, key in enumerate(by_table):
            power = self.power * self.entry_scale[key] if key in self.entry_scale else self.power
            if self.incidence is not None:
                power = power * self._oblique(key)
            if weights is not None:
                lattice = self._lattice(self.luts[key]) if self.quadrature else None
                scale = pm.energy_scale(weights[:, number], self.luts[key].total, lattice)
                capped[key] = float(np.mean(scale < 0.999))
                out[key] = power * scale
                if key in factors and self.slab_shapes:
                    out[key] = self._split_shaped(key, factors[key], shapes, lattice, power, out[key])
                elif key in factors:
                    out[key] = self._split_thin(key, factors[key], toward, lattice, power, out[key])
            elif self.quadrature:
                out[key] = power / np.clip(self._lattice(self.luts[key]), pm.LATTICE_FLOOR, 1.0)
            else:
                out[key] = power
        self.info["energy_capped_fraction"] = capped
        if self.incidence is not None and len(self.positions):
            weight = self.power * self.areas[:, None]        # the light's mean incident cosine
            mean = sum(share * mu for share, mu in self.incidence)
            self.info["incidence_mean"] = [float(v) for v in (mean * weight).sum(axis=0) /
                                           np.maximum(weight.sum(axis=0), 1e-300)]
        if self.thickness is not None:
            self.info["thin_fraction"] = {k: float(len(v[0]) / max(1, len(self.positions))) for k, v in self.thin.items()}
            self.info["thin_fraction"].update({k: float(sum(len(c[0]) for c in v) / max(1, len(self.positions)))
                                               for k, v in self.shaped.items()})
        self.info["energy_s"] = time.perf_counter() - start
        return out

    def _oblique(self, key):
        """(N, 3) the table's oblique-incidence factor at each sample's incidence (profiles.oblique):
        single scattering's for the single-scattering table (its g), diffusion's for the others."""
        medium = self.medium(key)
        sigma_a, sigma_s_prime = np.asarray(medium[0], np.float64), np.asarray(medium[1], np.float64)
        single = key == SINGLE_TABLE or self.luts[key].model == "single"
        diffuse = key in self.incidence_diffuse
        out = np.zeros((len(self.positions), 3))
        for share, mu in self.incidence:
            for c in range(3):
                if single:
                    f = oblique.factors("single", mu[:, c], medium[2], diffuse=diffuse,
                                        g=np.broadcast_to(medium[3] if len(medium) > 3 else 0.0, (3,))[c])
                else:
                    total = sigma_a[c] + sigma_s_prime[c]
                    f = oblique.factors("multiple", mu[:, c], medium[2], diffuse=diffuse,
                                        alpha_prime=[sigma_s_prime[c] / total if total > 0 else 0.0])
                out[:, c] += share[:, c] * f[:, 0]
        # never more than the light entering: the table's total times its factor stays <= 1
        total = np.asarray(self.luts[key].total, np.float64)
        out = np.minimum(out, np.where(total > 0, 1.0 / np.where(total > 0, total, 1.0), np.inf))
        weight = self.power * self.areas[:, None]
        self.info.setdefault("oblique_factor", {})[key] = [float(v) for v in (
            (out * weight).sum(axis=0) / np.maximum(weight.sum(axis=0), 1e-300))]
        return out

    def _slab_factors(self, by_table):
        """{table key: (rows, f_R (n, 3), f_T (n, 3))} of the samples in thin parts, per table."""
        if self.thickness is None:
            return {}
        out = {}
        for key in by_table:
            lut = self.luts[key]
            finite = np.flatnonzero(np.isfinite(self.thickness))
            medium = self.medium(key)
            if key == SINGLE_TABLE or lut.model == "single":
                # single scattering: its own slab ratios (closed form, the layer's g)
                f_R, f_T = slab.single_slab_factors(medium[0], medium[1], medium[3] if len(medium) > 3 else 0.0,
                                                    self.thickness[finite])
            else:
                f_R, f_T = slab.slab_factors(medium[0], medium[1], medium[2], self.thickness[finite])
            thin = np.any(f_T > THIN_FRACTION, axis=1)
            if np.any(thin):
                out[key] = (finite[thin], f_R[thin], f_T[thin])
        return out

    def medium(self, key):
        """(sigma_a, sigma_s', eta[, g]) of a table's medium (g: the single-scattering table's)."""
        if key in self.media:
            return self.media[key]
        params = self.luts[key].params
        if "sigma_a" not in params:
            raise ValueError("media: no coefficients for table {!r} (pass media=)".format(key))
        return params["sigma_a"], params["sigma_s_prime"], params["eta"], params.get("g", 0.0)

    def _normals_key(self, factors, by_table):
        """(thin rows, their tables, the normal weights' cache key, its hit or None)."""
        rows = pm.unique(np.concatenate([f[0] for f in factors.values()]))
        keys = [k for k in by_table if k in factors]
        # A function of the geometry and the tables only: the gathers of one object's light groups
        # and later prepasses share it, as they share the energy weights (GatherCache).
        digest = hashlib.sha1(b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in
                                       (self.positions, self.areas, self.normals, rows))).hexdigest()
        cache_key = ("normals", digest, tuple((k, id(self.luts[k])) for k in keys), self.method)
        hit = self.cache.get(cache_key)
        if hit is not None and all(a is b for a, b in zip(hit[0], (self.luts[k] for k in keys))):
            return rows, keys, cache_key, hit[1]
        return rows, keys, cache_key, None

    def _normal_weights(self, factors, by_table):
        """(rows, {table key: (n, 3)} the normal-weighted sums sum_j Rd(|x_i - x_j|) A_j n_i . n_j,
        {table key: (n, 3)} the plain sums sum_j Rd A_j) at the thin samples i, both from one
        traversal: the far-side weight is their difference, and two separate tree approximations
        of nearly the same size made it noisy (tens of per cent where the far side takes little)."""
        if not factors:
            return None
        rows, keys, cache_key, hit = self._normals_key(factors, by_table)
        if hit is not None:
            return hit
        # One traversal of four grey fields, 1 and the normals' axes (x, y, z), combined at each
        # query i into the plain sum and n_i . sum_j Rd A_j n_j (profiles.gather's weights).
        sides = np.zeros(len(self.positions), np.int8)
        part = profile_gather.gather(self.positions, self.areas, self._weight_fields(), sides, self.positions[rows],
                                     {k: self.luts[k] for k in keys}, [(k, "all") for k in keys], method=self.method,
                                     weights=self._normal_combinations(rows))
        return self._store_normals(rows, keys, cache_key, part)

    def _weight_fields(self):
        """(N, 4) the kernel weights' grey fields: 1 and the sample's normal."""
        return np.concatenate([np.ones((len(self.positions), 1)), self.normals], axis=1)

    def _normal_combinations(self, rows):
        """(len(rows), 2, 4) the plain sum (1, 0, 0, 0) and the normal-weighted one (0, n_i)."""
        weights = np.zeros((len(rows), 2, 4))
        weights[:, 0, 0] = 1.0
        weights[:, 1, 1:] = self.normals[rows]
        return weights

    def _store_normals(self, rows, keys, cache_key, part):
        """part (len(rows), len(keys), 2, 3): the plain and the normal-weighted sums per table."""
        along = {k: np.ascontiguousarray(part[:, number, 1]) for number, k in enumerate(keys)}
        both = {k: np.ascontiguousarray(part[:, number, 0]) for number, k in enumerate(keys)}
        self.cache[cache_key] = ([self.luts[k] for k in keys], (rows, along, both))
        return rows, along, both

    def _merged_weights(self, factors, by_table):
        """(the energy weights (N, tables, 3), the normal weights as _normal_weights gives them, also
        cached) from one traversal when most samples are thin: four fields (1, n_x, n_y, n_z) queried at
        every sample cost less than two traversals. None: gathered apart (few thin samples, or the
        normal weights already cached)."""
        if not factors:
            return None
        rows, keys, cache_key, hit = self._normals_key(factors, by_table)
        if hit is not None or len(rows) < MERGE_THIN * len(self.positions):
            return None
        tables = list(by_table)
        n = len(self.positions)
        every = profile_gather.gather(self.positions, self.areas, self._weight_fields(), np.zeros(n, np.int8),
                                      self.positions, {k: self.luts[k] for k in tables}, [(k, "all") for k in tables],
                                      method=self.method, weights=self._normal_combinations(np.arange(n)))
        toward = self._store_normals(rows, keys, cache_key, every[rows][:, [tables.index(k) for k in keys]])
        self.info["weights_merged"] = True
        return np.ascontiguousarray(every[:, :, 0]), toward

    def _shape_content(self, key):
        """A digest of table ``key``'s values and medium: the shape tables' cache key (each prepass
        reads its tables anew, so the table objects differ between prepasses)."""
        lut, medium = self.luts[key], self.medium(key)
        return hashlib.sha1(np.ascontiguousarray(lut.values).tobytes() + np.float64(lut.r_max).tobytes() +
                            np.asarray(medium[:2], np.float64).tobytes() + np.float64(medium[2]).tobytes()).hexdigest()

    def _shape_tables(self, key, number, content):
        """(lit, far) tables of ``key`` for thickness class ``number`` (profiles.slab.slab_tables at
        the class's geometric centre), kept for the session's later gathers of the same table
        (_SHAPE_CACHE, keyed by ``content``, the table's _shape_content)."""
        lut = self.luts[key]
        medium = self.medium(key)
        cache_key = (content, int(number), SHAPE_CLASSES)
        hit = _SHAPE_CACHE.get(cache_key)
        if hit is not None:
            return hit
        tables = slab.slab_tables(lut, medium[0], medium[1], medium[2], 2.0 ** ((number + 0.5) / SHAPE_CLASSES))
        if len(_SHAPE_CACHE) >= SHAPE_CACHE_SIZE:
            _SHAPE_CACHE.clear()
        _SHAPE_CACHE[cache_key] = tables
        return tables

    def opposite(self, rows):
        """(len(rows), 3) the points one thickness along -N from samples ``rows``: where the light a
        thin sample transmits comes out (the far table is read from there)."""
        return self.positions[rows] - self.thickness[rows, None] * self.normals[rows]

    def _bounded(self, bound, method=None):
        """A gather's method at its own error bound: the tree (``method``, else the caller's) with
        ``bound`` where the caller's method is the tree and numba is there, else the caller's method."""
        if self.method in ("auto", "tree") and profile_gather.HAVE_NUMBA and bound is not None:
            return {"method": method or self.method, "error_bound": bound}
        return {"method": self.method}

    def _energy_method(self):
        """The energy weights' gather: ENERGY_ERROR_BOUND."""
        return self._bounded(ENERGY_ERROR_BOUND)

    def _shape_method(self):
        """The slab shapes' gathers: the tree with SHAPE_ERROR_BOUND."""
        return self._bounded(SHAPE_ERROR_BOUND, "tree")

    def _shape_weights(self, factors, plain):
        """{table key: {class: (rows, own weight, far weight, lit table, far table)}}: the kernel's
        weights of the slab shapes (profiles.slab.slab_tables) on each side of every thin sample,
        the lit table's read from the sample, the far table's from the point opposite it. Classes of
        thickness, SHAPE_CLASSES per octave and the same for every table (everything under a quarter
        of the shortest mean free path in the lowest), so that one traversal at a sample reads every
        table's weights of its class: one tree, two queries per representative (_representatives:
        one per cell; the cell's other samples take its weights, the own weight times the ratio of
        their plain kernel sums, ``plain``: {table key: (N, 3)} from the energy pass). A function
        of the geometry and the tables: cached for the object's other gathers (light groups)."""
        keys = list(factors)
        if not keys:
            return {}
        rows = pm.unique(np.concatenate([factors[k][0] for k in keys]))
        digest = hashlib.sha1(b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in
                                       (self.positions, self.areas, self.normals, self.thickness[rows]))).hexdigest()
        cache_key = ("shapes", digest, tuple((k, id(self.luts[k])) for k in keys), SHAPE_CLASSES, self.method)
        hit = self.cache.get(cache_key)
        if hit is not None and all(a is b for a, b in zip(hit[0], (self.luts[k] for k in keys))):
            return hit[1]
        # the lowest class: under a quarter of the shortest mean free path of any table's medium
        sigma_t = max(float(np.max(np.add(self.medium(k)[0], self.medium(k)[1]))) for k in keys)
        floor = 0.25 / max(sigma_t, 1e-300)
        number = np.floor(np.log2(np.maximum(self.thickness[rows], floor)) * SHAPE_CLASSES).astype(np.int64)
        own_class, number = number, _grouped_classes(number)
        tables, outputs = {}, []
        for key in keys:
            content = self._shape_content(key)          # once per table, not per class
            for k in np.unique(number[np.isin(rows, factors[key][0])]):
                tables[key, k, "lit"], tables[key, k, "far"] = self._shape_tables(key, k, content)
                outputs += [(key, k, "lit"), (key, k, "far")]
        gatherer = profile_gather.Gatherer(self.positions, self.areas, self._weight_fields(),
                                           np.zeros(len(self.positions), np.int8), tables,
                                           [(o, "all") for o in outputs], n_queries=2 * len(rows), weighted=True,
                                           **self._shape_method())
        out = {key: {} for key in keys}
        queried = 0
        for k in np.unique(number):
            here = rows[number == k]
            # cells sized by each sample's own class (a joined class keeps its cells)
            first, share = self._representatives(here, 2.0 ** (own_class[number == k] / SHAPE_CLASSES))
            ask = here[first]
            queried += len(ask)
            lit = [o for o, (_key, kk, name) in enumerate(outputs) if kk == k and name == "lit"]
            far = [o for o, (_key, kk, name) in enumerate(outputs) if kk == k and name == "far"]
            # the sample's own side weighs (1 + n_i . n_j) / 2, the far side (1 - n_i . n_j) / 2
            half = np.concatenate([np.full((len(ask), 1, 1), 0.5), 0.5 * self.normals[ask][:, None, :]], axis=2)
            own_part = gatherer(self.positions[ask], select=lit, weights=half)
            far_part = gatherer(self.opposite(ask), select=far, weights=half * np.array([1.0, -1.0, -1.0, -1.0]))
            for column, o in enumerate(lit):
                key = outputs[o][0]
                own = own_part[:, column, 0]
                far_weight = np.maximum(far_part[:, column, 0], 0.0)
                take = np.isin(here, factors[key][0])
                # the own weight carried over with the ratio of the two samples' plain sums
                mine, theirs = plain[key][here[take]], plain[key][ask[share[take]]]
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(theirs > 0, mine / np.where(theirs > 0, theirs, 1.0), 1.0)
                out[key][k] = (here[take], own[share[take]] * ratio, far_weight[share[take]],
                               tables[key, k, "lit"], tables[key, k, "far"])
        self.info["shape_weight_queries"] = int(queried)
        self.cache[cache_key] = ([self.luts[k] for k in keys], out)
        return out

    def _representatives(self, rows, thickness):
        """(first, share): ``rows[first]`` are the samples whose shape weights are gathered and
        ``rows[first[share[j]]]`` the one whose weights sample ``rows[j]`` takes: one per cell of
        SHAPE_CELL x ``thickness`` (the class's lower edge; one per sample, or one for all), facing (the normal's dominant axis and
        its sign), normal bin and thickness bin, the cell's sample nearest its centroid; samples coarser than the cell / SHAPE_POOL
        are their own."""
        cell = SHAPE_CELL * np.broadcast_to(np.asarray(thickness, np.float64), (len(rows),))
        positions, normals = self.positions[rows], self.normals[rows]
        axis = np.argmax(np.abs(normals), axis=1)
        facing = 2 * axis + (normals[np.arange(len(rows)), axis] < 0)
        coarse = np.sqrt(self.areas[rows]) * SHAPE_POOL > cell
        keys = np.column_stack([np.floor(positions / cell[:, None]).astype(np.int64), facing,
                                np.floor(normals / SHAPE_NORMAL_BIN).astype(np.int64),
                                np.floor(np.log2(np.maximum(self.thickness[rows], 1e-30)) *
                                         SHAPE_THICKNESS_BINS).astype(np.int64),
                                np.where(coarse, np.arange(len(rows)), -1)])
        group = pm.row_groups(keys)
        count = np.bincount(group)
        centre = np.stack([np.bincount(group, positions[:, a]) for a in range(3)], axis=1) / count[:, None]
        distance = np.einsum("ra,ra->r", positions - centre[group], positions - centre[group])
        order = np.lexsort((distance, group))         # by cell, nearest the centroid first
        first = order[np.r_[0, np.flatnonzero(np.diff(group[order])) + 1]]     # group[first] = 0, 1, ...
        return first, group

    def _in_reach(self, points, reach):
        """(Q,) bool: the queries within ``reach`` of any of ``points`` (conservatively: in a cell of
        side ``reach`` next to one holding a point; all of them where the cells would not fit)."""
        queries = self.queries
        if not len(points) or not np.isfinite(reach) or reach <= 0:
            return np.ones(len(queries), bool)
        low = np.minimum(points.min(axis=0), queries.min(axis=0))
        span = np.ceil((np.maximum(points.max(axis=0), queries.max(axis=0)) - low) / reach).astype(np.int64) + 3
        if np.prod(span.astype(np.float64)) > 2.0 ** 62:
            return np.ones(len(queries), bool)

        def cell(p):
            index = np.floor((p - low) / reach).astype(np.int64) + 1
            return (index[:, 0] * span[1] + index[:, 1]) * span[2] + index[:, 2]

        occupied = pm.unique(cell(points))
        offsets = np.array([(i * span[1] + j) * span[2] + k for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
        near = pm.unique((occupied[:, None] + offsets[None, :]).ravel())
        return np.isin(cell(queries), near)

    def _split_shaped(self, key, factor, shapes, lattice, power, thick_power):
        """The thin samples of ``key`` with the slab's own shapes (self.shaped), per class of
        thickness (_shape_weights): a_i for the lit table and b_i for the far one, as _split_thin
        makes them from the semi-infinite table; their rows of the one-gather power set to 0."""
        rows_all, f_R_all, f_T_all = factor
        total = np.asarray(self.luts[key].total, np.float64)
        classes = []
        for k, (rows, own, far, lit_table, far_table) in sorted(shapes[key].items()):
            at = np.searchsorted(rows_all, rows)
            f_R, f_T = f_R_all[at], f_T_all[at]
            lat = lattice[rows] if lattice is not None else np.ones_like(own)
            # a flat far side would collect the far table's whole total (times the lattice's share)
            a, b = _side_factors(f_R, f_T, total, own, far, np.clip(lat, pm.LATTICE_FLOOR, 1.0) * total, lat)
            classes.append((rows, power[rows] * a, power[rows] * b, lit_table, far_table))
        self.shaped[key] = classes
        self.info.setdefault("shape_classes", {})[key] = len(classes)
        thick_power = np.array(thick_power, np.float64)
        thick_power[rows_all] = 0.0
        return thick_power

    def _split_thin(self, key, factor, toward, lattice, power, thick_power):
        """The thin samples' (a + b)/2 and (a - b)/2 powers of ``key`` (self.thin); their rows of the
        one-gather power set to 0."""
        rows, f_R, f_T = factor
        lut = self.luts[key]
        total = np.asarray(lut.total, np.float64)
        at = np.searchsorted(toward[0], rows)
        along, both = toward[1][key][at], toward[2][key][at]     # one traversal: a consistent difference
        own, far = 0.5 * (both + along), 0.5 * (both - along)
        lat = lattice[rows] if lattice is not None else np.ones_like(own)
        # the kernel's energy beyond the thickness: what a flat far side would collect
        beyond = np.clip(1.0 - lut.energy_within(self.thickness[rows]) / np.where(total > 0, total, 1.0), 1e-6, 1.0)
        a, b = _side_factors(f_R, f_T, total, own, far, np.clip(lat, pm.LATTICE_FLOOR, 1.0) * total * beyond, lat)
        self.thin[key] = (rows, power[rows] * (0.5 * (a + b)), power[rows] * (0.5 * (a - b)))
        thick_power = np.array(thick_power, np.float64)
        thick_power[rows] = 0.0
        return thick_power

    def _exits(self, key):
        """Whether table ``key`` has an exit shape (its transmitted light is divided by it)."""
        return self.exit_shape is not None and key in self.exit_shape[0]

    def _splits(self, key):
        """Whether the thin samples of ``key`` are gathered as reflected and transmitted apart."""
        return key in self.thin and self._exits(key)

    def _exit_at(self, rows, key):
        """(n, 3) table ``key``'s exit shape at the queries' view cosines, floored at EXIT_FLOOR."""
        coefficients, view = self.exit_shape[0][key], self.exit_shape[1]
        mu = view[rows]
        value = sum(c[None, :] * mu[:, None] ** k for k, c in enumerate(coefficients))
        return np.maximum(value, EXIT_FLOOR)

    def _exit_columns(self, ask, outputs):
        """(n, outputs, 3) the exit shape of each output's table at queries ``ask`` (1: none)."""
        out = np.ones((len(ask), len(outputs), 3))
        for column, (key, _side) in enumerate(outputs):
            if self._exits(key):
                out[:, column] = self._exit_at(ask, key)
        return out

    def steps(self):
        start = time.perf_counter()
        by_table = self._by_table()
        count = len(self.queries)
        results = {c: np.zeros((count, 3)) for c in self.components}
        irradiance = self.corrected_irradiance(by_table)
        # Σ B A: the power entering the object over π c, in the units of Σ V A over its surface.
        self.info["entering"] = [float(v) for v in (self.power * self.areas[:, None]).sum(axis=0)]
        # The trees are built once and queried chunk by chunk (chunked results are identical to one
        # call; rebuilding per chunk dominated the gather at 400k samples).
        gatherers = []
        if len(self.positions) and count:
            # the tables' (thick) gathers in one traversal: each table's irradiance a field, each output
            # reading its own table's (the tree and the traversal shared: four tables at 126 k samples
            # 3.25 -> 1.63 s, tools/bench_gather.py --tables 126000)
            plain = [key for key in by_table
                     if not (key in self.thin and len(self.thin[key][0]) >= MERGE_THIN * len(self.positions))]
            if plain:
                wanted = [pair for key in plain for pair in by_table[key]]
                outputs = [(key, side) for key in plain for _component, side in by_table[key]]
                gatherers.append((wanted, None, None, profile_gather.Gatherer(
                    self.positions, self.areas, np.stack([irradiance[key] for key in plain], axis=1), self.sides,
                    {key: self.luts[key] for key in plain}, outputs, method=self.method, n_queries=count,
                    field_of=[plain.index(key) for key, _side in outputs]), False, outputs))
            # the thin samples of a table in one traversal of four fields: (a + b)/2, then (a - b)/2 n_i,k
            # read with the query normal's k. A table whose samples are mostly thin gathers every
            # sample so (the thick ones ride in the first field: their (a + b)/2 is their power, their
            # (a - b)/2 is 0), and all such tables share that traversal (four fields each).
            merged = [key for key in by_table if key not in plain]
            if merged:
                # with exit shapes, four more fields per table: (a - b)/2 and (a + b)/2 n_i,k, the
                # reflected less the transmitted light (the thick samples: all reflected)
                span = 8 if any(self._exits(key) for key in merged) else 4
                every = np.zeros((len(self.positions), span * len(merged), 3))
                for number, key in enumerate(merged):
                    rows, even, odd = self.thin[key]
                    first = span * number
                    every[:, first] = irradiance[key]          # the thin rows are 0 there
                    every[rows, first] += even
                    every[rows, first + 1:first + 4] = odd[:, None, :] * self.normals[rows, :, None]
                    if span == 8:
                        every[:, first + 4] = irradiance[key]
                        every[rows, first + 4] += odd
                        every[rows, first + 5:first + 8] = even[:, None, :] * self.normals[rows, :, None]
                wanted = [pair for key in merged for pair in by_table[key]]
                outputs = [(key, side) for key in merged for _component, side in by_table[key]]
                gatherers.append((wanted, "split" if span == 8 else "normal", None, profile_gather.Gatherer(
                    self.positions, self.areas, every, self.sides, {key: self.luts[key] for key in merged},
                    outputs, method=self.method, n_queries=count,
                    field_of=[span * merged.index(key) for key, _ in outputs], span=span), True, outputs))
                self.info["thin_merged"] = merged
            for key, classes in self.shaped.items():
                # each class its own two trees over its samples (compact: a class's part of the mesh)
                for rows, a_power, b_power, lit_table, far_table in classes:
                    for part_power, table, sign, where in ((a_power, lit_table, 1.0, self.positions[rows]),
                                                           (b_power, far_table, -1.0, self.opposite(rows))):
                        fields = np.stack([0.5 * part_power] + [sign * 0.5 * part_power * self.normals[rows, k:k + 1]
                                                              for k in range(3)], axis=1)
                        # only the queries within the table's reach (r_max and a sample's size) of the
                        # class's points are asked (the others get exactly 0); each query costs a
                        # traversal of every class's tree otherwise (the head's 172 k vertices)
                        reach = self._in_reach(where, table.r_max + np.sqrt(self.areas[rows].max()))
                        # the transmitted light leaves as transmitted (not with the reflection's exit
                        # shape the node group applies: divided by it here)
                        axis = "transmitted" if sign < 0 and self._exits(key) else "normal"
                        gatherers.append((by_table[key], axis, reach, profile_gather.Gatherer(
                            where, self.areas[rows], fields, self.sides[rows], {key: table},
                            [(key, side) for _component, side in by_table[key]], n_queries=count,
                            **self._shape_method()), True, [(key, side) for _component, side in by_table[key]]))
            for key in plain:
                if key in self.thin:
                    rows, even, odd = self.thin[key]
                    fields = [even] + [odd * self.normals[rows, k:k + 1] for k in range(3)]
                    if self._splits(key):       # and (a - b)/2 + (a + b)/2 n_i . n_j: reflected less transmitted
                        fields += [odd] + [even * self.normals[rows, k:k + 1] for k in range(3)]
                    gatherers.append((by_table[key], "split" if self._splits(key) else "normal", None,
                                      profile_gather.Gatherer(
                                          self.positions[rows], self.areas[rows], np.stack(fields, axis=1),
                                          self.sides[rows], {key: self.luts[key]},
                                          [(key, side) for _component, side in by_table[key]], method=self.method,
                                          n_queries=count), True, [(key, side) for _component, side in by_table[key]]))
        thin_s = 0.0
        for first in list(range(0, count, QUERY_CHUNK)) or [0]:
            part = self.queries[first:first + QUERY_CHUNK]
            if len(part):
                for wanted, axis, reach, gatherer, thin, tables in gatherers:
                    chunk_start = time.perf_counter()
                    ask = np.arange(first, first + len(part)) if reach is None else \
                        first + np.flatnonzero(reach[first:first + len(part)])
                    if len(ask):
                        out = gatherer(self.queries[ask])
                        normal = self.query_normals[ask] if axis else None
                        if axis == "split":         # reflected + transmitted / the exit shape at the view
                            both = out[:, :, 0] + np.einsum("qokc,qk->qoc", out[:, :, 1:4], normal)
                            less = out[:, :, 4] + np.einsum("qokc,qk->qoc", out[:, :, 5:8], normal)
                            out = 0.5 * (both + less) + 0.5 * (both - less) / self._exit_columns(ask, tables)
                        elif axis in ("normal", "transmitted"):      # (even) + sum_k (odd n_i,k) n_x,k
                            out = out[:, :, 0] + np.einsum("qokc,qk->qoc", out[:, :, 1:], normal)
                            if axis == "transmitted":               # leaves as transmitted light
                                out = out / self._exit_columns(ask, tables)
                        for column, (component, _side) in enumerate(wanted):
                            results[component][ask] += out[:, column]
                    if thin:
                        thin_s += time.perf_counter() - chunk_start
            yield min(1.0, (first + QUERY_CHUNK) / max(1, count))
        self.results = {c: pm.sanitize(v) for c, v in results.items()}
        if self.thin or self.shaped:
            self.info["thin_gather_s"] = thin_s        # the thin samples' gather (queries only)
        self.info["gather_s"] = time.perf_counter() - start
