"""Illumination-map gather: exitance at shading points from irradiated surface samples (bpy-free).

For every query point x and every requested output o = (LUT, side):

    M_o(x) = sum over samples i on that side of  Rd_o(|x - x_i|) * B_i * A_i        (per RGB channel)

(the illumination-map integration of Jensen & Buhler 2002, "A Rapid Hierarchical Rendering Technique
for Translucent Materials"; S(wi)SS §3.1 splits the map into front and back samples; the octree
method is their hierarchy)

with B_i the sample's irradiance-like value (the prepass passes Cycles' baked E/pi, see
docs/prepass.md for why the Fresnel factors cancel) and A_i its area. A sample whose own footprint
(a disk of area A_i, radius rho_i = sqrt(A_i / pi)) contains x contributes B_i * C(rho_i), the
profile's energy within that disk (``LUT.energy_within``), not Rd at the distance: near r = 0 the
profiles diverge like 1/r and a point evaluation would be wrong by orders of magnitude.

This module is the contract the prepass codes against. ``method="brute"`` is the exact O(N M)
reference (numpy, chunked); faster methods share the signature and must agree with it.
"""
import numpy as np

from . import octree as T
from ._jit import HAVE_NUMBA

ERROR_BOUND = 0.2          # (node radius / distance)^2 below which a node is its centroid (docs/gather.md)
AUTO_BRUTE_PAIRS = 4_000_000
NEAR_FIELDS = ("disk", "point")
# Calls of at least this many queries run numba's parallel kernel (blocks of 64 queries): two blocks
# keep both cores busy. It was 4096, which left the prepass's final gathers (chunks of 2048) and
# Slab Shapes' per-class weight queries on one core (docs/gather.md §3; the same bits either way).
PARALLEL_MIN = 128

SIDES = {"front": (0,), "back": (1,), "all": (0, 1)}
FRONT, BACK = 0, 1


def gather(positions, areas, irradiance, sides, queries, luts, outputs, method="brute", chunk=256,
           near_field="disk", field_of=None, span=1, weights=None, **options):
    """Exitance (M, len(outputs), 3) at ``queries`` for each output (lut_key, side).

    positions (N, 3), areas (N,), irradiance (N, 3), sides (N,) 0 = front / 1 = back,
    queries (M, 3), luts {key: profiles.LUT}, outputs [(lut_key, "front" | "back" | "all"), ...].
    irradiance may also be (N, F, 3): F fields of RGB values gathered in the one traversal (each
    LUT value read once for all of them); the result is then (M, len(outputs), F, 3). With
    ``field_of`` (one field index per output) output o reads only the ``span`` fields from
    field_of[o] (the gathers of several tables, each its own irradiance, in one traversal: the
    tree's geometry and the traversal shared): the result is (M, len(outputs), 3) for span 1, else
    (M, len(outputs), span, 3). With ``weights`` (M, P, F) the irradiance is (N, F) grey fields
    (one value for every colour) and each query combines them with its own P weight rows: the
    result is (M, len(outputs), P, 3), [m, o, p] = sum_f weights[m, p, f] x field f's sum (the
    Thin Parts kernel weights, whose fields 1 and n_j are read with the query's normal).

    method: "brute" (exact O(N M) reference), "tree" (octree, profiles/octree.py) or "auto" (brute
    while N * M <= AUTO_BRUTE_PAIRS, else tree).
    near_field: "disk" (each sample the disk of its area: exact disk integral within NEAR_K
    footprint radii, its second-order expansion beyond) or "point" (the first contract: own disk
    exact, every other sample at its centre); docs/gather.md.
    Options of the tree:
      error_bound  (default ERROR_BOUND): a node is replaced by its second-order expansion about
                   its centroid when (node radius / distance to its centroid)^2 <= error_bound;
                   0 gives the exact sum
      leaf_size    (default octree.LEAF_SIZE) samples per leaf
      parallel     None (auto: parallel numba for M >= PARALLEL_MIN), True or False
      use_numba    None (auto: when numba is available), False forces the numpy traversal
      stats        a dict to receive counts (nodes visited, approximations, sample pairs, tree bytes)

    To query the same samples in several chunks, build a :class:`Gatherer` once instead (the tree
    is built once); ``gather(...)`` is ``Gatherer(...)(queries)``.
    """
    queries = _check_queries(queries)
    stats = options.pop("stats", None)
    g = Gatherer(positions, areas, irradiance, sides, luts, outputs, method=method, chunk=chunk,
                 near_field=near_field, n_queries=queries.shape[0], field_of=field_of, span=span,
                 weighted=weights is not None, **options)
    return g(queries, stats=stats, weights=weights)


class Gatherer:
    """The gather prepared for one set of samples, LUTs and outputs; call it on queries (M, 3).

    Same arguments and options as :func:`gather` (without the queries; ``stats`` goes to the call).
    method="auto" picks the brute force while N * n_queries <= AUTO_BRUTE_PAIRS (n_queries
    defaults to N). The octree, the LUT tables and the sorted samples are built here once, so
    chunked queries (for progress reports) cost no rebuild.
    """

    def __init__(self, positions, areas, irradiance, sides, luts, outputs, method="auto", chunk=256,
                 near_field="disk", n_queries=None, field_of=None, span=1, weighted=False, **options):
        # weighted: irradiance (N, F) grey fields (one value for every colour), each query combining
        # them with its own weights (__call__'s ``weights``); the numba tree has a kernel for it
        # (octree._traverse_w), every other method gathers the F fields in three colours and
        # combines them afterwards (the same sums up to rounding).
        self.weighted = None
        if weighted:
            grey = np.asarray(irradiance, dtype=np.float64)
            if grey.ndim != 2 or grey.shape[0] != np.asarray(positions).reshape(-1, 3).shape[0] or grey.shape[1] < 1:
                raise ValueError("irradiance: weighted=True expects (N, F) grey fields")
            if field_of is not None:
                raise ValueError("field_of: does not apply with weighted=True")
            self.weighted = grey.shape[1]
            irradiance = np.repeat(grey[:, :, None], 3, axis=2)
        positions, areas, irradiance, sides = _check_samples(positions, areas, irradiance, sides)
        outputs = [tuple(o) for o in outputs]
        for key, side in outputs:
            if key not in luts:
                raise ValueError(f"outputs: no LUT named {key!r}")
            if side not in SIDES:
                raise ValueError(f"outputs: side must be front, back or all (got {side!r})")
        if method not in ("brute", "tree", "auto"):
            raise ValueError(f"method: unknown gather method {method!r}")
        if near_field not in NEAR_FIELDS:
            raise ValueError(f"near_field: expected one of {NEAR_FIELDS} (got {near_field!r})")
        n = positions.shape[0]
        m = n if n_queries is None else int(n_queries)
        requested = method
        if method == "auto":
            method = "brute" if n * m <= AUTO_BRUTE_PAIRS else "tree"
        if method == "brute" and requested == "brute" and options:
            raise ValueError(f"options: {sorted(options)} apply to method='tree' only")
        self.method, self.near_field, self.outputs = method, near_field, outputs
        # F fields: one array of 3F channels (channel c reads the LUT's colour c % 3)
        self.fields = irradiance.shape[1] if irradiance.ndim == 3 else None
        self.col0 = _first_columns(field_of, span, self.fields, len(outputs))
        if field_of is not None:
            self.fields = None if span == 1 else span
        width = 3 * span if field_of is not None else None
        irradiance = irradiance.reshape(n, int(np.prod(irradiance.shape[1:])))
        self._samples = (positions, areas, irradiance, sides)
        self._luts, self._chunk, self._width = luts, chunk, width
        self._grey_tree = None
        if self.weighted and method == "tree" and options.get("use_numba", True) is not False and HAVE_NUMBA:
            # the grey fields' own tree (F channels), queried by the weighted kernel
            grey = np.ascontiguousarray(irradiance[:, 0::3])
            self._grey_tree = _Tree(positions, areas, grey, sides, luts, outputs, near_field,
                                    np.zeros(len(outputs), np.int64), None, **options)
            self._tree = None
        else:
            self._tree = _Tree(positions, areas, irradiance, sides, luts, outputs, near_field, self.col0, width,
                               **options) if method == "tree" else None

    def __call__(self, queries, stats=None, select=None, weights=None):
        """(M, outputs, ...) at ``queries``; ``select`` (output indices) evaluates only those
        outputs, in that order (the others cost nothing). A weighted Gatherer takes ``weights``
        (M, P, F), P combinations of its F grey fields per query, and gives (M, outputs, P, 3):
        [m, o, p, c] = sum_f weights[m, p, f] x the output's sum of field f in colour c."""
        queries = _check_queries(queries)
        if self.weighted is not None:
            weights = np.ascontiguousarray(weights, dtype=np.float64) if weights is not None else None
            if weights is None or weights.ndim != 3 or weights.shape[0] != queries.shape[0] \
                    or weights.shape[2] != self.weighted or weights.shape[1] < 1:
                raise ValueError("weights: expected (M, P, {}) for {} queries".format(self.weighted, queries.shape[0]))
            if not np.all(np.isfinite(weights)):
                raise ValueError("weights: must be finite")
            if self._grey_tree is not None:
                chosen = self._chosen(select)
                return self._grey_tree.query_weighted(queries, weights, stats, None if select is None else chosen)
            fields = self._call(queries, stats, select)          # (M, O, F, 3)
            return np.einsum("mpf,mofc->mopc", weights, fields)
        elif weights is not None:
            raise ValueError("weights: only a Gatherer made with weighted=True takes them")
        return self._call(queries, stats, select)

    def _chosen(self, select):
        """(k,) int64 the output indices ``select`` names (None: all), checked."""
        chosen = np.arange(len(self.outputs)) if select is None else np.asarray(select, np.int64).reshape(-1)
        if chosen.size and (chosen.min() < 0 or chosen.max() >= len(self.outputs)):
            raise ValueError("select: output indices out of range")
        return chosen

    def _call(self, queries, stats, select):
        chosen = self._chosen(select)
        if self._tree is None:
            positions, areas, irradiance, sides = self._samples
            width = irradiance.shape[1] if self._width is None else self._width
            out = np.zeros((queries.shape[0], chosen.size, width))
            col0 = self.col0[chosen]
            for c0 in np.unique(col0):          # the outputs reading the same columns together
                pick = np.flatnonzero(col0 == c0)
                out[:, pick] = _brute(positions, areas, irradiance[:, c0:c0 + width], sides, queries, self._luts,
                                      [self.outputs[o] for o in chosen[pick]], self._chunk, self.near_field)
        else:
            out = self._tree.query(queries, stats, None if select is None else chosen)
        return out if self.fields is None else out.reshape(out.shape[0], out.shape[1], self.fields, 3)


def _first_columns(field_of, span, fields, n_outputs):
    """(n_outputs,) int64: the first sample column each output reads (0 without field_of)."""
    if field_of is None:
        if span != 1:
            raise ValueError("span: applies with field_of only")
        return np.zeros(n_outputs, np.int64)
    if fields is None:
        raise ValueError("field_of: needs an (N, F, 3) irradiance (fields to pick from)")
    first = np.asarray(field_of, np.int64).reshape(-1)
    if first.shape != (n_outputs,):
        raise ValueError("field_of: expected one field index per output")
    span = int(span)
    if span < 1 or np.any(first < 0) or np.any(first + span > fields):
        raise ValueError(f"field_of: each output's fields [f, f + {span}) must lie within the {fields} fields")
    return 3 * first


def _check_samples(positions, areas, irradiance, sides):
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError("positions: expected an (N, 3) array")
    n = positions.shape[0]
    areas = np.ascontiguousarray(areas, dtype=np.float64).reshape(-1)
    irradiance = np.ascontiguousarray(irradiance, dtype=np.float64)
    sides = np.ascontiguousarray(sides, dtype=np.int8).reshape(-1)
    if areas.shape != (n,):
        raise ValueError("areas: expected one area per sample")
    if irradiance.shape != (n, 3) and not (irradiance.ndim == 3 and irradiance.shape[0] == n
                                           and irradiance.shape[1] >= 1 and irradiance.shape[2] == 3):
        raise ValueError("irradiance: expected an (N, 3) or an (N, F, 3) array")
    if sides.shape != (n,) or np.any((sides != FRONT) & (sides != BACK)):
        raise ValueError("sides: expected one 0 (front) or 1 (back) per sample")
    for name, arr in (("positions", positions), ("areas", areas), ("irradiance", irradiance)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: must be finite")
    if np.any(areas < 0):
        raise ValueError("areas: must be >= 0")
    return positions, areas, irradiance, sides


def _check_queries(queries):
    queries = np.ascontiguousarray(queries, dtype=np.float64)
    if queries.ndim != 2 or queries.shape[1] != 3:
        raise ValueError("queries: expected an (M, 3) array")
    if not np.all(np.isfinite(queries)):
        raise ValueError("queries: must be finite")
    return queries


class _Tree:
    """The octree side of a Gatherer: tree, LUT tables and output descriptors, built once."""

    def __init__(self, positions, areas, irradiance, sides, luts, outputs, near_field, col0, width=None,
                 error_bound=None, leaf_size=None, parallel=None, use_numba=None):

        bound = ERROR_BOUND if error_bound is None else float(error_bound)
        if not (0.0 <= bound < 1.0):
            raise ValueError("error_bound: expected 0 <= error_bound < 1")
        leaf_size = T.LEAF_SIZE if leaf_size is None else int(leaf_size)
        if leaf_size < 1:
            raise ValueError("leaf_size: expected >= 1")
        self.n_out = len(outputs)
        self.channels = irradiance.shape[1] if width is None else width      # output channels
        self.col0 = col0
        self.empty = positions.shape[0] == 0 or not outputs
        self.bound, self.parallel, self.near_field = bound, parallel, near_field
        self.numba = HAVE_NUMBA if use_numba is None else (bool(use_numba) and HAVE_NUMBA)
        if self.empty:
            return
        keys = list(dict.fromkeys(k for k, _ in outputs))
        for key in keys:
            if luts[key].channels != 3:
                raise ValueError(f"luts: {key!r} has {luts[key].channels} channels, expected 3 (RGB)")
        self.keys_luts = [luts[k] for k in keys]
        self.tree = T.Octree(positions, areas, irradiance, sides, leaf_size)
        self.tab, self.n1s, self.scales, self.rmaxs, self.tots = T.lut_tables(self.keys_luts)
        self.out_lut = np.array([keys.index(k) for k, _ in outputs], np.int64)
        self.out_mask = np.array([sum(1 << s for s in SIDES[side]) for _, side in outputs], np.int64)
        self.rfar = np.full(2, -np.inf)
        for (key, side) in outputs:
            for sd in SIDES[side]:
                self.rfar[sd] = max(self.rfar[sd], luts[key].r_max)

    def query(self, queries, stats=None, select=None):
        m = queries.shape[0]
        if self.empty:
            return np.zeros((m, self.n_out if select is None else len(select), self.channels))
        out_lut, out_mask, rfar = self._selected(select)
        col0 = self.col0 if select is None else np.ascontiguousarray(self.col0[select])
        out = np.zeros((m, self.n_out if select is None else len(select), self.channels))
        if m == 0 or out.shape[1] == 0:
            return out
        tree = self.tree
        qorder = np.argsort(T.morton(queries, tree.lo, tree.size), kind="stable")   # locality
        counts = np.zeros(3, np.int64)
        args = (tree.nodei, tree.rows, tree.pos, tree.irr, tree.area, tree.rho, tree.side, self.tab, self.n1s,
                self.scales, self.rmaxs, self.tots, out_lut, out_mask, rfar, self.bound,
                1 if self.near_field == "disk" else 0, T.GAUSS_COS, T.GAUSS_SIN, T.GAUSS_W)
        if self.numba:
            par = (m >= PARALLEL_MIN) if self.parallel is None else bool(self.parallel)
            if par:
                import numba as _nb
                previous = _nb.set_parallel_chunksize(4)     # dynamic hand-out of 4 x 64 queries: shared cores
                try:
                    T._gather_parallel(queries, qorder, *args, out, counts, col0, 64)
                finally:
                    _nb.set_parallel_chunksize(previous)
            else:
                T._gather_serial(queries, qorder, *args, out, counts, col0)
        else:
            T._gather_numpy(queries, qorder, tree, self.keys_luts, self.tab, self.n1s, self.scales, out_lut,
                            out_mask, rfar, self.bound, self.near_field, out, counts, col0)
        if stats is not None:
            stats.update(nodes_visited=int(counts[0]), approximations=int(counts[1]),
                         sample_pairs=int(counts[2]), n_nodes=tree.n_nodes,
                         tree_bytes=tree.nbytes() + self.tab.nbytes, numba=self.numba, error_bound=self.bound)
        return out

    def _selected(self, select):
        """(out_lut, out_mask, rfar) of the outputs ``select`` (None: all)."""
        if select is None:
            return self.out_lut, self.out_mask, self.rfar
        out_lut, out_mask = (np.ascontiguousarray(a[select]) for a in (self.out_lut, self.out_mask))
        rfar = np.full(2, -np.inf)
        for o in select:
            for sd in range(2):
                if (self.out_mask[o] >> sd) & 1:
                    rfar[sd] = max(rfar[sd], self.keys_luts[self.out_lut[o]].r_max)
        return out_lut, out_mask, rfar

    def query_weighted(self, queries, weights, stats=None, select=None):
        """(M, outputs, P, 3): the grey fields combined per query (octree._traverse_w, numba)."""
        m, combos = queries.shape[0], weights.shape[1]
        n_out = self.n_out if select is None else len(select)
        out = np.zeros((m, n_out, 3 * combos))
        if not self.empty and m and n_out:
            out_lut, out_mask, rfar = self._selected(select)
            tree = self.tree
            qorder = np.argsort(T.morton(queries, tree.lo, tree.size), kind="stable")   # locality
            counts = np.zeros(3, np.int64)
            par = (m >= PARALLEL_MIN) if self.parallel is None else bool(self.parallel)
            import numba as _nb
            previous = _nb.set_parallel_chunksize(4 if par else 0)
            try:
                T._gather_weighted(queries, weights, qorder, tree.nodei, tree.rows, tree.pos, tree.irr, tree.area,
                                   tree.rho, tree.side, self.tab, self.n1s, self.scales, self.rmaxs, self.tots,
                                   out_lut, out_mask, rfar, self.bound, 1 if self.near_field == "disk" else 0,
                                   T.GAUSS_COS, T.GAUSS_SIN, T.GAUSS_W, out, counts, 64 if par else max(1, m))
            finally:
                _nb.set_parallel_chunksize(previous)
            if stats is not None:
                stats.update(nodes_visited=int(counts[0]), approximations=int(counts[1]),
                             sample_pairs=int(counts[2]), n_nodes=tree.n_nodes,
                             tree_bytes=tree.nbytes() + self.tab.nbytes, numba=True, error_bound=self.bound)
        return out.reshape(m, n_out, combos, 3)


def _brute(positions, areas, irradiance, sides, queries, luts, outputs, chunk, near_field="point"):
    if near_field == "disk":
        return _brute_disk(positions, areas, irradiance, sides, queries, luts, outputs, chunk)
    out = np.zeros((queries.shape[0], len(outputs), irradiance.shape[1]))
    pick = T.colours(irradiance.shape[1])
    rho = np.sqrt(areas / np.pi)
    power = irradiance * areas[:, None]                         # B_i A_i
    disk = {key: luts[key].energy_within(rho)[:, pick] for key in {k for k, _ in outputs}}   # (N, C)
    for start in range(0, queries.shape[0], chunk):
        q = queries[start:start + chunk]
        d = np.sqrt(((q[:, None, :] - positions[None, :, :]) ** 2).sum(-1))       # (m, N)
        inside = d < rho[None, :]
        for o, (key, side) in enumerate(outputs):
            lut = luts[key]
            mask = np.isin(sides, SIDES[side])
            rd = lut(d[:, mask].ravel()).reshape(d.shape[0], -1, 3)[:, :, pick]   # (m, n_side, C)
            contrib = rd * power[mask][None]
            own = inside[:, mask]
            if np.any(own):
                contrib = np.where(own[..., None], (disk[key][mask] * irradiance[mask])[None], contrib)
            out[start:start + chunk, o] = contrib.sum(axis=1)
    return out


def _brute_disk(positions, areas, irradiance, sides, queries, luts, outputs, chunk):
    """The O(N M) reference with near_field="disk" (each sample the disk of its area, octree.pair_np)."""
    nc = irradiance.shape[1]
    out = np.zeros((queries.shape[0], len(outputs), nc))
    rho = np.sqrt(areas / np.pi)
    tables = {key: T.lut_tables([luts[key]]) for key in {k for k, _ in outputs}}
    for start in range(0, queries.shape[0], chunk):
        q = queries[start:start + chunk]
        d = np.sqrt(((q[:, None, :] - positions[None, :, :]) ** 2).sum(-1))       # (m, N)
        for o, (key, side) in enumerate(outputs):
            tab, n1s, scales = tables[key][:3]
            mask = np.isin(sides, SIDES[side])
            m, k = d.shape[0], int(mask.sum())
            contrib = T.pair_np(tab[0], n1s[0], scales[0], luts[key], d[:, mask].ravel(), np.tile(rho[mask], m),
                                np.tile(irradiance[mask], (m, 1)), np.tile(areas[mask], m), "disk")
            out[start:start + chunk, o] = contrib.reshape(m, k, nc).sum(axis=1)
    return out
