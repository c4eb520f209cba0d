"""Hierarchical gather: a Morton-ordered octree over the samples and its traversal (bpy-free).

The tree is built once in numpy (the same arrays for the numba and the numpy traversal). Each node
keeps, per side (front 0 / back 1), the sum of B*A per channel, the B*A-weighted centroid
(weight = sum over channels of |B*A|) and a bounding radius about that centroid that includes the
samples' footprint radii rho_i.

Traversal of one query x, per node and per side still active:

* skip the side if it holds no energy, or if  |x - c| - R > r_far  (r_far = the largest r_max of
  the LUTs reading that side): every sample is then beyond every LUT's range and outside its own
  footprint, so the skipped contribution is exactly zero;
* at an inner node approximate the side by its centroid,  Rd(|x - c|) * sum(B*A),  when
  R^2 <= bound * |x - c|^2  (bound < 1, so x is outside every footprint of the node);
* otherwise open it (inner node) or sum its samples exactly as the brute force does (leaf):
  B*C(rho) inside a footprint, Rd(d)*B*A outside.

All outputs (LUT, side) are evaluated in the one traversal: each output reads its side's sums.
The samples may carry several fields of RGB values at once (irradiance (N, 3F), field f in columns
3f..3f+2: the Thin Parts gathers of core.prepass_gather): the tree's geometry is shared, each node
keeps every field's sums and dipoles, and a LUT value read at a node or sample serves every field.
The numba kernels (serial and parallel) and the numpy frontier traversal take the same decisions
with the same floating-point expressions, so they differ only by summation order (~1e-15).
"""
import math

import numpy as np

from ._jit import HAVE_NUMBA, njit, prange

MAX_LEVEL = 21          # Morton code: 21 bits per axis
LEAF_SIZE = 8
# A leaf far enough for the expansion is approximated like an inner node when it holds at least
# this many samples (one expansion costs about one sample's exact term).
LEAF_APPROX_MIN = 2
STACK = 512
# per node and side, a row of rows[]: centroid (3), radius, covariance about the centroid per unit
# weight (xx yy zz xy xz yz), the weighted mean of rho^2 / 8 (the sample disks' own spread, see
# NEAR_K), then per channel (C = 3 x fields) the sum of B*A (C) and the dipole sum B*A (y - c) (C x 3)
NODE_C, NODE_R, NODE_S, NODE_Q, NODE_W = 0, 3, 4, 10, 11


def node_dipole(channels):
    """Column of the first dipole in a row of ``channels`` channels (after the C sums)."""
    return NODE_W + channels


def node_width(channels):
    return NODE_W + 4 * channels

# near field (near_field="disk"): a sample is the disk of its area; within NEAR_K footprint radii the
# disk integral of Rd by GAUSS_N-point Gauss-Legendre in t, r = max(d, rho) - min(d, rho) cos t (the
# substitution removes the square-root ends of the arc angle); beyond, its expansion to second
# order, A [Rd(d) + rho^2/8 (Rd''(d) + Rd'(d)/d)] (a uniform disk's in-plane spread is rho^2/4 per axis)
NEAR_K = 2.0
GAUSS_N = 8
_gx, _gw = np.polynomial.legendre.leggauss(GAUSS_N)
GAUSS_T = np.ascontiguousarray((_gx + 1.0) * (np.pi / 2))
GAUSS_W = np.ascontiguousarray(_gw * (np.pi / 2))
GAUSS_COS = np.cos(GAUSS_T)
GAUSS_SIN = np.sin(GAUSS_T)


# ------------------------------------------------------------------------------------------ build

def _spread(v):
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton(points, lo, size):
    """63-bit Morton codes of points in the cube [lo, lo + size]^3 (clipped)."""
    cells = float(1 << MAX_LEVEL)
    q = np.floor((points - lo) * (cells / size))
    q = np.clip(q, 0, cells - 1).astype(np.int64)
    return _spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1)) | (_spread(q[:, 2]) << np.uint64(2))


def bounding_cube(points):
    lo = points.min(axis=0)
    size = float(np.max(points.max(axis=0) - lo))
    size = size * (1.0 + 1e-9) + 1e-300 if size > 0 else 1.0
    return lo, size


def _gather_ranges(starts, lengths):
    """Concatenation of arange(s, s + l) for every (s, l)."""
    total = int(lengths.sum())
    offsets = np.cumsum(lengths) - lengths
    return np.arange(total, dtype=np.int64) + np.repeat(starts - offsets, lengths)


class Octree:
    """Samples sorted by Morton code and per-node, per-side moments (see module docstring).

    nodei (n_nodes, 6) int32: start, count (sample range in sorted order), first child, number of
    children (children are contiguous; 0 for a leaf), and the row in ``rows`` of the front and of
    the back side (-1 where that side holds no energy). rows (n_rows, node_width(C)) float64: see NODE_*.
    Sample arrays in sorted order: pos, irr (B), area, rho, side.
    """

    def __init__(self, positions, areas, irradiance, sides, leaf_size=LEAF_SIZE):
        n = positions.shape[0]
        if n >= 2 ** 31 - 1:
            raise ValueError("positions: too many samples for one octree (2^31)")
        lo, size = bounding_cube(positions) if n else (np.zeros(3), 1.0)
        self.lo, self.size = lo, size
        codes = morton(positions, lo, size) if n else np.zeros(0, np.uint64)
        order = np.argsort(codes, kind="stable")
        codes = codes[order]
        self.pos = np.ascontiguousarray(positions[order])
        self.irr = np.ascontiguousarray(irradiance[order])
        self.area = np.ascontiguousarray(areas[order])
        self.rho = np.sqrt(self.area / np.pi)                 # as the brute force
        self.side = np.ascontiguousarray(sides[order], dtype=np.int8)
        del order
        self._build(codes, int(leaf_size))

    def _build(self, codes, leaf_size):
        """Level by level: the children of an inner node are the runs of equal 3-bit-longer prefixes."""
        n = codes.shape[0]
        starts, counts = [np.zeros(1, np.int64)], [np.full(1, n, np.int64)]
        firsts, nchilds = [], []
        internal = counts[0] > leaf_size
        owner = np.zeros(n, np.int64) if internal[0] else None   # sample -> inner node id at this level
        base, next_id = 0, 1
        for level in range(1, MAX_LEVEL + 1):
            if owner is None:
                break
            prefix = codes >> np.uint64(3 * (MAX_LEVEL - level))
            change = np.empty(n, bool)
            change[0] = True
            change[1:] = prefix[1:] != prefix[:-1]
            del prefix
            seg = np.flatnonzero(change)
            del change
            seg_len = np.diff(np.append(seg, n))
            par = owner[seg]
            keep = par >= 0
            s, ln, par = seg[keep], seg_len[keep], par[keep]
            del seg, seg_len
            nch = np.bincount(par - base, minlength=internal.shape[0])
            firsts.append(np.where(nch > 0, next_id + np.cumsum(nch) - nch, 0))
            nchilds.append(nch)
            ids = next_id + np.arange(s.shape[0], dtype=np.int64)
            starts.append(s)
            counts.append(ln)
            base, next_id = next_id, next_id + s.shape[0]
            internal = (ln > leaf_size) if level < MAX_LEVEL else np.zeros(s.shape[0], bool)
            if internal.any():
                owner[:] = -1
                owner[_gather_ranges(s, ln)] = np.repeat(np.where(internal, ids, -1), ln)
            else:
                owner = None
        while len(firsts) < len(starts):
            firsts.append(np.zeros(starts[len(firsts)].shape[0], np.int64))
            nchilds.append(np.zeros(starts[len(nchilds)].shape[0], np.int64))
        nn = next_id
        nodei = np.empty((nn, 6), np.int32)
        nodei[:, 0] = np.concatenate(starts)
        nodei[:, 1] = np.concatenate(counts)
        nodei[:, 2] = np.concatenate(firsts)
        nodei[:, 3] = np.concatenate(nchilds)
        self.nodei = nodei
        self._moments(starts, counts)

    def _moments(self, starts, counts, chunk=1 << 13):
        """Per node and side: centroid, radius, sums of B*A, covariance and per-channel dipole (NODE_*).

        A side of a node is live (gets a row) when it has a sample with B*A != 0 (exact integer
        prefix counts). Moments are summed level by level over chunks of ``chunk`` samples, so the
        temporary memory is bounded whatever the size of the top nodes."""
        nn = self.nodei.shape[0]
        nz = np.abs(self.irr * self.area[:, None]).sum(axis=1) > 0
        live = np.zeros((nn, 2), bool)
        st, ct = self.nodei[:, 0].astype(np.int64), self.nodei[:, 1].astype(np.int64)
        pre = np.zeros(self.pos.shape[0] + 1, np.int64)
        for sd in (0, 1):
            np.cumsum(nz & (self.side == sd), out=pre[1:])
            live[:, sd] = pre[st + ct] > pre[st]
        del pre, nz, st, ct
        slot = np.full((nn, 2), -1, np.int64)
        slot[live] = np.arange(int(live.sum()))
        self.nodei[:, 4:6] = slot
        self.channels = self.irr.shape[1]
        self.rows = np.zeros((int(live.sum()), node_width(self.channels)))
        if HAVE_NUMBA:                  # the same sums in one compiled pass (10 s -> 0.3 s at 1M samples)
            _moments_kernel(self.nodei, self.pos, self.irr, self.area, self.rho, self.side, self.rows)
            return
        base = 0
        for s_lev, ln_lev in zip(starts, counts):
            for lo in range(0, s_lev.shape[0], chunk // 4):           # bounded accumulators too
                hi = min(s_lev.shape[0], lo + chunk // 4)
                self._moments_level(s_lev[lo:hi], ln_lev[lo:hi], slot[base + lo:base + hi], chunk)
            base += s_lev.shape[0]

    def _chunks(self, s, ln, chunk):
        """Pieces of the level's samples (node by node, in order) of at most ``chunk`` samples:
        (local node ids, sample indices, local node id per sample, reduceat cuts)."""
        off = np.cumsum(ln) - ln
        total = int(ln.sum())
        for a in range(0, total, chunk):
            b = min(total, a + chunk)
            k0 = int(np.searchsorted(off, a, side="right")) - 1
            k1 = int(np.searchsorted(off, b, side="left"))
            nodes = np.arange(k0, k1)
            cs = np.maximum(off[nodes], a)
            ce = np.minimum(off[nodes] + ln[nodes], b)
            lens = ce - cs
            idx = _gather_ranges(s[nodes] + (cs - off[nodes]), lens)
            yield nodes, idx, np.repeat(nodes, lens), np.cumsum(lens) - lens

    def _moments_level(self, s, ln, slot, chunk):
        k = s.shape[0]
        nc = self.channels
        acc1 = np.zeros((k, 2, nc + 5))      # sum B*A (C), weight, weight * position (3), weight * rho^2/8
        for nodes, idx, _, cut in self._chunks(s, ln, chunk):
            ba = self.irr[idx] * self.area[idx, None]          # B_i A_i, as the brute force
            w = np.abs(ba).sum(axis=1)
            for sd in (0, 1):
                m = self.side[idx] == sd
                wv = np.where(m, w, 0.0)
                vals = np.concatenate([np.where(m[:, None], ba, 0.0), wv[:, None], self.pos[idx] * wv[:, None],
                                       (wv * (self.rho[idx] * self.rho[idx] * 0.125))[:, None]], axis=1)
                acc1[nodes, sd] += np.add.reduceat(vals, cut, axis=0)
        wt = acc1[:, :, nc]
        cen = acc1[:, :, nc + 1:nc + 4] / np.where(wt > 0, wt, 1.0)[:, :, None]
        acc2 = np.zeros((k, 2, 6 + 3 * nc))              # weight * covariance (6), dipole (C x 3)
        rad = np.full((k, 2), -1.0)
        for nodes, idx, rep, cut in self._chunks(s, ln, chunk):
            ba = self.irr[idx] * self.area[idx, None]
            w = np.abs(ba).sum(axis=1)
            pos, rho = self.pos[idx], self.rho[idx]
            for sd in (0, 1):
                m = self.side[idx] == sd
                wv = np.where(m, w, 0.0)
                bam = np.where(m[:, None], ba, 0.0)
                d = pos - cen[rep, sd]
                r = np.where(m, np.sqrt((d * d).sum(axis=1)) + rho, -1.0)
                rad[nodes, sd] = np.maximum(rad[nodes, sd], np.maximum.reduceat(r, cut))
                vals = np.concatenate([
                    (d[:, [0, 1, 2, 0, 0, 1]] * d[:, [0, 1, 2, 1, 2, 2]]) * wv[:, None],
                    (bam[:, :, None] * d[:, None, :]).reshape(-1, 3 * nc)], axis=1)
                acc2[nodes, sd] += np.add.reduceat(vals, cut, axis=0)
        for sd in (0, 1):
            has = slot[:, sd] >= 0
            if not np.any(has):
                continue
            per = np.where(wt[:, sd] > 0, wt[:, sd], 1.0)[:, None]
            out = np.concatenate([cen[:, sd], rad[:, sd, None], acc2[:, sd, 0:6] / per,
                                  acc1[:, sd, nc + 4:nc + 5] / per, acc1[:, sd, 0:nc],
                                  acc2[:, sd, 6:6 + 3 * nc]], axis=1)
            self.rows[slot[has, sd]] = out[has]

    @property
    def n_nodes(self):
        return self.nodei.shape[0]

    def nbytes(self):
        arrays = (self.pos, self.irr, self.area, self.rho, self.side, self.nodei, self.rows)
        return int(sum(a.nbytes for a in arrays))


@njit
def _moments_kernel(nodei, pos, irr, area, rho, side, rows):
    """Octree._moments_level for every node at once (numba): the same quantities, summed in sample
    order. Serial on purpose: it is 0.16 s of a 0.78 s build at 1M samples, and a parallel version
    (blocks of nodes under prange) measured 0.14 s in a development run."""
    nc = irr.shape[1]
    wsum = np.zeros(nc)
    dip = np.zeros(3 * nc)
    ba = np.zeros(nc)
    for k in range(nodei.shape[0]):
        s0 = nodei[k, 0]
        s1 = s0 + nodei[k, 1]
        for sd in range(2):
            row = nodei[k, 4 + sd]
            if row < 0:
                continue
            wsum[:] = 0.0
            wt = 0.0
            px = 0.0
            py = 0.0
            pz = 0.0
            wq = 0.0
            for j in range(s0, s1):
                if side[j] != sd:
                    continue
                w = 0.0
                for c in range(nc):
                    b = irr[j, c] * area[j]
                    wsum[c] += b
                    w += abs(b)
                wt += w
                px += pos[j, 0] * w
                py += pos[j, 1] * w
                pz += pos[j, 2] * w
                wq += w * (rho[j] * rho[j] * 0.125)
            wt1 = wt if wt > 0 else 1.0
            cx = px / wt1
            cy = py / wt1
            cz = pz / wt1
            rad = -1.0
            sxx = 0.0
            syy = 0.0
            szz = 0.0
            sxy = 0.0
            sxz = 0.0
            syz = 0.0
            dip[:] = 0.0
            for j in range(s0, s1):
                if side[j] != sd:
                    continue
                w = 0.0
                for c in range(nc):
                    ba[c] = irr[j, c] * area[j]
                    w += abs(ba[c])
                dx = pos[j, 0] - cx
                dy = pos[j, 1] - cy
                dz = pos[j, 2] - cz
                r = math.sqrt(dx * dx + dy * dy + dz * dz) + rho[j]
                if r > rad:
                    rad = r
                sxx += dx * dx * w
                syy += dy * dy * w
                szz += dz * dz * w
                sxy += dx * dy * w
                sxz += dx * dz * w
                syz += dy * dz * w
                for c in range(nc):
                    dip[3 * c] += ba[c] * dx
                    dip[3 * c + 1] += ba[c] * dy
                    dip[3 * c + 2] += ba[c] * dz
            out = rows[row]
            out[0] = cx
            out[1] = cy
            out[2] = cz
            out[3] = rad
            out[4] = sxx / wt1
            out[5] = syy / wt1
            out[6] = szz / wt1
            out[7] = sxy / wt1
            out[8] = sxz / wt1
            out[9] = syz / wt1
            out[10] = wq / wt1
            for c in range(nc):
                out[NODE_W + c] = wsum[c]
            for c in range(3 * nc):
                out[NODE_W + nc + c] = dip[c]


def lut_tables(luts):
    """Per LUT, zero-padded to the longest: tab (L, 4, n_max, 3) = values, dRd/dr, d2Rd/dr2 (central
    differences in the grid index, then the chain rule; r_k = r_max (k/n1)^2) and the cumulative
    energy; lut (L, 5) = n1, scale = n1/sqrt(r_max), r_max, and tot (L, 3) the totals."""
    n_max = max(l.n for l in luts)
    tab = np.zeros((len(luts), 4, n_max, 3))
    n1s = np.zeros(len(luts), np.int64)
    scales = np.zeros(len(luts))
    rmaxs = np.zeros(len(luts))
    tots = np.zeros((len(luts), 3))
    for li, lut in enumerate(luts):
        v = lut.values
        n1 = lut.n - 1
        k = np.arange(1, n1, dtype=np.float64)[:, None]
        ru = 2.0 * lut.r_max * k / (n1 * n1)
        ruu = 2.0 * lut.r_max / (n1 * n1)
        d1 = 0.5 * (v[2:] - v[:-2]) / ru
        d2 = (v[2:] - 2.0 * v[1:-1] + v[:-2] - d1 * ruu) / (ru * ru)
        tab[li, 0, :lut.n] = v
        tab[li, 1, 1:n1] = d1
        tab[li, 2, 1:n1] = d2
        tab[li, 1:, 0] = tab[li, 1:, 1]
        tab[li, 1:, n1] = tab[li, 1:, n1 - 1]
        tab[li, 3, :lut.n] = lut.cumulative
        n1s[li] = n1
        scales[li] = n1 / math.sqrt(lut.r_max)            # as profiles.lut_eval_into
        rmaxs[li] = lut.r_max
        tots[li] = lut.total
    return tab, n1s, scales, rmaxs, tots


# -------------------------------------------------------------------------------------- numba path

@njit(inline="always")
def _energy_within(tab, n1, rmax, tots, li, r, c):
    """LUT.energy_within(r)[c] (cubic Hermite in sqrt(r), exact slopes; the total beyond r_max)."""
    if r > rmax:
        return tots[li, c]
    rr = min(max(r, 0.0), rmax)
    u = math.sqrt(rr / rmax) * n1
    i = min(int(u), n1 - 1)
    t = u - i
    k0 = i / n1
    k1 = (i + 1) / n1
    g0 = rmax * k0 * k0
    g1 = rmax * k1 * k1
    m0 = 2.0 * math.pi * g0 * tab[li, 0, i, c] * (2.0 * math.sqrt(g0 * rmax) / n1)
    m1 = 2.0 * math.pi * g1 * tab[li, 0, i + 1, c] * (2.0 * math.sqrt(g1 * rmax) / n1)
    c0 = tab[li, 3, i, c]
    c1 = tab[li, 3, i + 1, c]
    t2 = t * t
    t3 = t2 * t
    val = ((2 * t3 - 3 * t2 + 1) * c0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * c1
           + (t3 - t2) * m1)
    lo = min(c0, c1)
    hi = max(c0, c1)
    return min(max(val, lo), hi)


@njit(inline="always")
def _lookup_add(tab, n1, scale, li, r, b, a, acc, o, co):
    """acc[o, :] += Rd_li(r) * (b[co:co + 3] * a) (the arithmetic of profiles.lut_lookup)."""
    u = math.sqrt(r) * scale
    if u >= n1:
        return
    i = int(u)
    f = u - i
    for c in range(3):
        v = tab[li, 0, i, c] + (tab[li, 0, i + 1, c] - tab[li, 0, i, c]) * f
        acc[o, c] += v * (b[co + c] * a)


@njit(inline="always")
def _far_add(tab, n1, scale, li, r, rho, b, a, acc, o, co):
    """acc[o, :] += A [Rd(r) + rho^2/8 (Rd''(r) + Rd'(r)/r)] * B: a sample disk seen from afar.
    A zero-area sample contributes exactly nothing (also at r = 0)."""
    u = math.sqrt(r) * scale
    if u >= n1 or a == 0.0:
        return
    i = int(u)
    f = u - i
    q = rho * rho * 0.125
    for c in range(3):
        v = tab[li, 0, i, c] + (tab[li, 0, i + 1, c] - tab[li, 0, i, c]) * f
        g1 = tab[li, 1, i, c] + (tab[li, 1, i + 1, c] - tab[li, 1, i, c]) * f
        g2 = tab[li, 2, i, c] + (tab[li, 2, i + 1, c] - tab[li, 2, i, c]) * f
        acc[o, c] += (v + q * (g2 + g1 / r)) * (b[co + c] * a)


@njit(inline="always")
def _disk_nodes(d, rho, gc, gs, gw, gbuf):
    """The disk quadrature's radii and weights for a sample at distance d (shared by every LUT):
    gbuf[0, k] = r_k, gbuf[1, k] = w_k 2 r_k theta(r_k) h sin t_k; returns the number of nodes (0 at d = 0)."""
    m = max(d, rho)
    h = min(d, rho)
    if h <= 0.0:
        return 0
    for k in range(gc.shape[0]):
        r = m - h * gc[k]
        cth = (r * r + d * d - rho * rho) / (2.0 * r * d)
        cth = min(max(cth, -1.0), 1.0)
        gbuf[0, k] = r
        gbuf[1, k] = gw[k] * (2.0 * r * math.acos(cth) * h * gs[k])
    return gc.shape[0]


@njit(inline="always")
def _disk_add(tab, n1, scale, rmax, tots, li, d, rho, b, acc, o, nq, gbuf, co):
    """acc[o, :] += B * the integral of Rd(|x - y|) over the sample's disk (centre at distance d)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    if d < rho:
        s0 = _energy_within(tab, n1, rmax, tots, li, rho - d, 0)
        s1 = _energy_within(tab, n1, rmax, tots, li, rho - d, 1)
        s2 = _energy_within(tab, n1, rmax, tots, li, rho - d, 2)
    for k in range(nq):
        r = gbuf[0, k]
        u = math.sqrt(r) * scale
        if u >= n1:
            continue
        wk = gbuf[1, k]
        i = int(u)
        f = u - i
        s0 += wk * (tab[li, 0, i, 0] + (tab[li, 0, i + 1, 0] - tab[li, 0, i, 0]) * f)
        s1 += wk * (tab[li, 0, i, 1] + (tab[li, 0, i + 1, 1] - tab[li, 0, i, 1]) * f)
        s2 += wk * (tab[li, 0, i, 2] + (tab[li, 0, i + 1, 2] - tab[li, 0, i, 2]) * f)
    acc[o, 0] += s0 * b[co]
    acc[o, 1] += s1 * b[co + 1]
    acc[o, 2] += s2 * b[co + 2]


@njit(inline="always")
def _node_add(tab, n1, scale, li, d, ux, uy, uz, nd, qn, acc, o, nc, co):
    """acc[o, :] += the node's sum by its expansion about the centroid to second order:
    W Rd(d) - Rd'(d) u.D + W/2 [Rd''(d) u.S.u + Rd'(d)/d (tr S - u.S.u)] + W qn (Rd'' + Rd'/d),
    qn the weighted mean of rho^2/8 (near_field="disk") or 0 (near_field="point"); the row holds nc
    sample columns, the output reads three from column co."""
    u = math.sqrt(d) * scale
    if u >= n1:
        return
    i = int(u)
    f = u - i
    suu = (nd[NODE_S] * ux * ux + nd[NODE_S + 1] * uy * uy + nd[NODE_S + 2] * uz * uz
           + 2.0 * (nd[NODE_S + 3] * ux * uy + nd[NODE_S + 4] * ux * uz + nd[NODE_S + 5] * uy * uz))
    trs = nd[NODE_S] + nd[NODE_S + 1] + nd[NODE_S + 2]
    for c in range(3):
        v = tab[li, 0, i, c] + (tab[li, 0, i + 1, c] - tab[li, 0, i, c]) * f
        g1 = tab[li, 1, i, c] + (tab[li, 1, i + 1, c] - tab[li, 1, i, c]) * f
        g2 = tab[li, 2, i, c] + (tab[li, 2, i + 1, c] - tab[li, 2, i, c]) * f
        k = co + c
        udc = nd[NODE_W + nc + 3 * k] * ux + nd[NODE_W + nc + 1 + 3 * k] * uy + nd[NODE_W + nc + 2 + 3 * k] * uz
        val = nd[NODE_W + k] * (v + 0.5 * (g2 * suu + g1 / d * (trs - suu)) + qn * (g2 + g1 / d)) - g1 * udc
        acc[o, c] += val


# The same for several fields (C = 3F channels, channel c reading the LUT's colour c % 3): kept
# apart from the one-field kernels above, whose unrolled loops are 30 % faster on their own
# (measured with tools/bench_gather.py: generic loops in the same inlined functions cost that).

@njit(inline="always")
def _lookup_add_f(tab, n1, scale, li, r, b, a, acc, o, co):
    """acc[o, c] += Rd_li(r) * (b[co + c] * a) (the arithmetic of profiles.lut_lookup); channel c
    reads the LUT's colour c % 3."""
    u = math.sqrt(r) * scale
    if u >= n1:
        return
    i = int(u)
    f = u - i
    nc = acc.shape[1]
    for k in range(3):
        v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * f
        for c in range(k, nc, 3):
            acc[o, c] += v * (b[co + c] * a)


@njit(inline="always")
def _far_add_f(tab, n1, scale, li, r, rho, b, a, acc, o, co):
    """acc[o, :] += A [Rd(r) + rho^2/8 (Rd''(r) + Rd'(r)/r)] * B: a sample disk seen from afar.
    A zero-area sample contributes exactly nothing (also at r = 0)."""
    u = math.sqrt(r) * scale
    if u >= n1 or a == 0.0:
        return
    i = int(u)
    f = u - i
    q = rho * rho * 0.125
    nc = acc.shape[1]
    for k in range(3):
        v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * f
        g1 = tab[li, 1, i, k] + (tab[li, 1, i + 1, k] - tab[li, 1, i, k]) * f
        g2 = tab[li, 2, i, k] + (tab[li, 2, i + 1, k] - tab[li, 2, i, k]) * f
        e = v + q * (g2 + g1 / r)
        for c in range(k, nc, 3):
            acc[o, c] += e * (b[co + c] * a)


@njit(inline="always")
def _disk_add_f(tab, n1, scale, rmax, tots, li, d, rho, b, acc, o, nq, gbuf, co):
    """acc[o, :] += B * the integral of Rd(|x - y|) over the sample's disk (centre at distance d)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    if d < rho:
        s0 = _energy_within(tab, n1, rmax, tots, li, rho - d, 0)
        s1 = _energy_within(tab, n1, rmax, tots, li, rho - d, 1)
        s2 = _energy_within(tab, n1, rmax, tots, li, rho - d, 2)
    for k in range(nq):
        r = gbuf[0, k]
        u = math.sqrt(r) * scale
        if u >= n1:
            continue
        wk = gbuf[1, k]
        i = int(u)
        f = u - i
        s0 += wk * (tab[li, 0, i, 0] + (tab[li, 0, i + 1, 0] - tab[li, 0, i, 0]) * f)
        s1 += wk * (tab[li, 0, i, 1] + (tab[li, 0, i + 1, 1] - tab[li, 0, i, 1]) * f)
        s2 += wk * (tab[li, 0, i, 2] + (tab[li, 0, i + 1, 2] - tab[li, 0, i, 2]) * f)
    for c in range(0, acc.shape[1], 3):
        acc[o, c] += s0 * b[co + c]
        acc[o, c + 1] += s1 * b[co + c + 1]
        acc[o, c + 2] += s2 * b[co + c + 2]


@njit(inline="always")
def _node_add_f(tab, n1, scale, li, d, ux, uy, uz, nd, qn, acc, o, nc, co):
    """acc[o, :] += the node's sum by its expansion about the centroid to second order:
    W Rd(d) - Rd'(d) u.D + W/2 [Rd''(d) u.S.u + Rd'(d)/d (tr S - u.S.u)] + W qn (Rd'' + Rd'/d),
    qn the weighted mean of rho^2/8 (near_field="disk") or 0 (near_field="point"); the row holds nc
    sample columns, channel c reads column co + c and the LUT's colour c % 3."""
    u = math.sqrt(d) * scale
    if u >= n1:
        return
    i = int(u)
    f = u - i
    suu = (nd[NODE_S] * ux * ux + nd[NODE_S + 1] * uy * uy + nd[NODE_S + 2] * uz * uz
           + 2.0 * (nd[NODE_S + 3] * ux * uy + nd[NODE_S + 4] * ux * uz + nd[NODE_S + 5] * uy * uz))
    trs = nd[NODE_S] + nd[NODE_S + 1] + nd[NODE_S + 2]
    nd_d = NODE_W + nc
    for k in range(3):
        v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * f
        g1 = tab[li, 1, i, k] + (tab[li, 1, i + 1, k] - tab[li, 1, i, k]) * f
        g2 = tab[li, 2, i, k] + (tab[li, 2, i + 1, k] - tab[li, 2, i, k]) * f
        e = v + 0.5 * (g2 * suu + g1 / d * (trs - suu)) + qn * (g2 + g1 / d)
        for c in range(k, acc.shape[1], 3):
            j = co + c
            udc = nd[nd_d + 3 * j] * ux + nd[nd_d + 1 + 3 * j] * uy + nd[nd_d + 2 + 3 * j] * uz
            acc[o, c] += nd[NODE_W + j] * e - g1 * udc


@njit
def _traverse(x, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots, out_lut, out_mask,
              rfar, bound, nf, gc, gs, gw, acc, stack, smask, gbuf, stats, col0):
    n_out = out_lut.shape[0]
    nc = irr.shape[1]
    stack[0] = 0
    smask[0] = 3
    top = 1
    while top > 0:
        top -= 1
        nid = stack[top]
        mask = smask[top]
        leaf = nodei[nid, 3] == 0
        stats[0] += 1
        open_mask = 0
        leaf_mask = 0
        for sd in range(2):
            if (mask >> sd) & 1 == 0:
                continue
            row = nodei[nid, 4 + sd]
            if row < 0:
                continue
            nd = rows[row]
            rs = nd[NODE_R]
            dx = x[0] - nd[NODE_C]
            dy = x[1] - nd[NODE_C + 1]
            dz = x[2] - nd[NODE_C + 2]
            d2 = dx * dx + dy * dy + dz * dz
            d = math.sqrt(d2)
            if d - rs > rfar[sd]:
                continue
            if leaf and (nodei[nid, 1] < LEAF_APPROX_MIN or rs * rs > bound * d2 or d2 == 0.0):
                leaf_mask |= 1 << sd
            elif rs * rs <= bound * d2 and d2 > 0.0:
                stats[1] += 1
                ux = dx / d
                uy = dy / d
                uz = dz / d
                qn = nd[NODE_Q] if nf == 1 else 0.0
                for o in range(n_out):
                    if (out_mask[o] >> sd) & 1:
                        li = out_lut[o]
                        _node_add(tab, n1s[li], scales[li], li, d, ux, uy, uz, nd, qn, acc, o, nc, col0[o])
            else:
                open_mask |= 1 << sd
        if leaf_mask:
            for j in range(nodei[nid, 0], nodei[nid, 0] + nodei[nid, 1]):
                sd = side[j]
                if (leaf_mask >> sd) & 1 == 0:
                    continue
                stats[2] += 1
                dx = x[0] - pos[j, 0]
                dy = x[1] - pos[j, 1]
                dz = x[2] - pos[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz)
                if nf == 1:
                    if d < NEAR_K * rho[j]:
                        nq = _disk_nodes(d, rho[j], gc, gs, gw, gbuf)
                        for o in range(n_out):
                            if (out_mask[o] >> sd) & 1:
                                li = out_lut[o]
                                _disk_add(tab, n1s[li], scales[li], rmaxs[li], tots, li, d, rho[j], irr[j], acc, o,
                                          nq, gbuf, col0[o])
                    else:
                        for o in range(n_out):
                            if (out_mask[o] >> sd) & 1:
                                li = out_lut[o]
                                _far_add(tab, n1s[li], scales[li], li, d, rho[j], irr[j], area[j], acc, o, col0[o])
                elif d < rho[j]:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            for c in range(3):
                                acc[o, c] += (_energy_within(tab, n1s[li], rmaxs[li], tots, li, rho[j], c)
                                              * irr[j, col0[o] + c])
                else:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            _lookup_add(tab, n1s[li], scales[li], li, d, irr[j], area[j], acc, o, col0[o])
        if open_mask:
            for k in range(nodei[nid, 2], nodei[nid, 2] + nodei[nid, 3]):
                stack[top] = k
                smask[top] = open_mask
                top += 1


# the traversal of several fields: _traverse's decisions with the *_f helpers
@njit
def _traverse_f(x, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots, out_lut, out_mask,
              rfar, bound, nf, gc, gs, gw, acc, stack, smask, gbuf, stats, col0):
    n_out = out_lut.shape[0]
    nc = irr.shape[1]
    stack[0] = 0
    smask[0] = 3
    top = 1
    while top > 0:
        top -= 1
        nid = stack[top]
        mask = smask[top]
        leaf = nodei[nid, 3] == 0
        stats[0] += 1
        open_mask = 0
        leaf_mask = 0
        for sd in range(2):
            if (mask >> sd) & 1 == 0:
                continue
            row = nodei[nid, 4 + sd]
            if row < 0:
                continue
            nd = rows[row]
            rs = nd[NODE_R]
            dx = x[0] - nd[NODE_C]
            dy = x[1] - nd[NODE_C + 1]
            dz = x[2] - nd[NODE_C + 2]
            d2 = dx * dx + dy * dy + dz * dz
            d = math.sqrt(d2)
            if d - rs > rfar[sd]:
                continue
            if leaf and (nodei[nid, 1] < LEAF_APPROX_MIN or rs * rs > bound * d2 or d2 == 0.0):
                leaf_mask |= 1 << sd
            elif rs * rs <= bound * d2 and d2 > 0.0:
                stats[1] += 1
                ux = dx / d
                uy = dy / d
                uz = dz / d
                qn = nd[NODE_Q] if nf == 1 else 0.0
                for o in range(n_out):
                    if (out_mask[o] >> sd) & 1:
                        li = out_lut[o]
                        _node_add_f(tab, n1s[li], scales[li], li, d, ux, uy, uz, nd, qn, acc, o, nc, col0[o])
            else:
                open_mask |= 1 << sd
        if leaf_mask:
            for j in range(nodei[nid, 0], nodei[nid, 0] + nodei[nid, 1]):
                sd = side[j]
                if (leaf_mask >> sd) & 1 == 0:
                    continue
                stats[2] += 1
                dx = x[0] - pos[j, 0]
                dy = x[1] - pos[j, 1]
                dz = x[2] - pos[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz)
                if nf == 1:
                    if d < NEAR_K * rho[j]:
                        nq = _disk_nodes(d, rho[j], gc, gs, gw, gbuf)
                        for o in range(n_out):
                            if (out_mask[o] >> sd) & 1:
                                li = out_lut[o]
                                _disk_add_f(tab, n1s[li], scales[li], rmaxs[li], tots, li, d, rho[j], irr[j], acc, o,
                                            nq, gbuf, col0[o])
                    else:
                        for o in range(n_out):
                            if (out_mask[o] >> sd) & 1:
                                li = out_lut[o]
                                _far_add_f(tab, n1s[li], scales[li], li, d, rho[j], irr[j], area[j], acc, o, col0[o])
                elif d < rho[j]:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            for c in range(acc.shape[1]):
                                acc[o, c] += (_energy_within(tab, n1s[li], rmaxs[li], tots, li, rho[j], c % 3)
                                              * irr[j, col0[o] + c])
                else:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            _lookup_add_f(tab, n1s[li], scales[li], li, d, irr[j], area[j], acc, o, col0[o])
        if open_mask:
            for k in range(nodei[nid, 2], nodei[nid, 2] + nodei[nid, 3]):
                stack[top] = k
                smask[top] = open_mask
                top += 1


@njit
def _gather_serial(queries, qidx, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots,
                   out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out, stats, col0):
    stack = np.empty(STACK, np.int64)
    smask = np.empty(STACK, np.int64)
    gbuf = np.empty((2, gc.shape[0]))
    st = np.zeros(3, np.int64)
    fields = out.shape[2] != 3          # several fields per output (else three columns from col0)
    for k in range(qidx.shape[0]):
        q = qidx[k]
        if fields:
            _traverse_f(queries[q], nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots, out_lut,
                        out_mask, rfar, bound, nf, gc, gs, gw, out[q], stack, smask, gbuf, st, col0)
        else:
            _traverse(queries[q], nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots, out_lut,
                      out_mask, rfar, bound, nf, gc, gs, gw, out[q], stack, smask, gbuf, st, col0)
    for k in range(3):
        stats[k] += st[k]


@njit(parallel=True)
def _gather_parallel(queries, qidx, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots,
                     out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out, stats, col0, block):
    nq = qidx.shape[0]
    fields = out.shape[2] != 3          # several fields per output (else three columns from col0)
    nblocks = (nq + block - 1) // block
    st_all = np.zeros((nblocks, 3), np.int64)
    for b in prange(nblocks):
        stack = np.empty(STACK, np.int64)
        smask = np.empty(STACK, np.int64)
        gbuf = np.empty((2, gc.shape[0]))
        st = np.zeros(3, np.int64)
        for k in range(b * block, min(nq, (b + 1) * block)):
            q = qidx[k]
            if fields:
                _traverse_f(queries[q], nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots,
                            out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out[q], stack, smask, gbuf, st, col0)
            else:
                _traverse(queries[q], nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots,
                          out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out[q], stack, smask, gbuf, st, col0)
        for k in range(3):
            st_all[b, k] = st[k]
    for k in range(3):
        stats[k] += st_all[:, k].sum()


# The weighted traversal (Gatherer(..., weighted=True)): F grey fields per sample (one value for
# every colour: the kernel weights' 1 and n_x, n_y, n_z) and per query P combinations of them
# (w (P, F)), each read in the three colours of the LUT: output channel 3p + k is
# sum_f w[p, f] sum_j Rd_k(|x - x_j|) A_j field_f,j. A node's sums and dipoles are combined once per
# node (not per output and colour), so the cost is about that of one field per combination: the
# own-side weight (1 + n_i . n_j) / 2 of Thin Parts and Slab Shapes is one combination where the
# coloured fields were four (docs/gather.md §6).

@njit(inline="always")
def _combine_node(nd, w, nf, ux, uy, uz, wp, up):
    """wp[p] = sum_f w[p, f] W_f, up[p] = sum_f w[p, f] u . D_f of a node's row (nf grey fields)."""
    for p in range(w.shape[0]):
        s = 0.0
        t = 0.0
        for f in range(nf):
            s += w[p, f] * nd[NODE_W + f]
            j = NODE_W + nf + 3 * f
            t += w[p, f] * (nd[j] * ux + nd[j + 1] * uy + nd[j + 2] * uz)
        wp[p] = s
        up[p] = t


@njit
def _traverse_w(x, w, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs, tots, out_lut, out_mask,
                rfar, bound, nf, gc, gs, gw, acc, stack, smask, gbuf, stats, wp, up, sp):
    n_out = out_lut.shape[0]
    n_fields = irr.shape[1]
    n_comb = w.shape[0]
    stack[0] = 0
    smask[0] = 3
    top = 1
    while top > 0:
        top -= 1
        nid = stack[top]
        mask = smask[top]
        leaf = nodei[nid, 3] == 0
        stats[0] += 1
        open_mask = 0
        leaf_mask = 0
        for sd in range(2):
            if (mask >> sd) & 1 == 0:
                continue
            row = nodei[nid, 4 + sd]
            if row < 0:
                continue
            nd = rows[row]
            rs = nd[NODE_R]
            dx = x[0] - nd[NODE_C]
            dy = x[1] - nd[NODE_C + 1]
            dz = x[2] - nd[NODE_C + 2]
            d2 = dx * dx + dy * dy + dz * dz
            d = math.sqrt(d2)
            if d - rs > rfar[sd]:
                continue
            if leaf and (nodei[nid, 1] < LEAF_APPROX_MIN or rs * rs > bound * d2 or d2 == 0.0):
                leaf_mask |= 1 << sd
            elif rs * rs <= bound * d2 and d2 > 0.0:
                stats[1] += 1
                ux = dx / d
                uy = dy / d
                uz = dz / d
                qn = nd[NODE_Q] if nf == 1 else 0.0
                _combine_node(nd, w, n_fields, ux, uy, uz, wp, up)
                suu = (nd[NODE_S] * ux * ux + nd[NODE_S + 1] * uy * uy + nd[NODE_S + 2] * uz * uz
                       + 2.0 * (nd[NODE_S + 3] * ux * uy + nd[NODE_S + 4] * ux * uz + nd[NODE_S + 5] * uy * uz))
                trs = nd[NODE_S] + nd[NODE_S + 1] + nd[NODE_S + 2]
                for o in range(n_out):
                    if (out_mask[o] >> sd) & 1 == 0:
                        continue
                    li = out_lut[o]
                    u = math.sqrt(d) * scales[li]
                    if u >= n1s[li]:
                        continue
                    i = int(u)
                    fr = u - i
                    for k in range(3):
                        v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * fr
                        g1 = tab[li, 1, i, k] + (tab[li, 1, i + 1, k] - tab[li, 1, i, k]) * fr
                        g2 = tab[li, 2, i, k] + (tab[li, 2, i + 1, k] - tab[li, 2, i, k]) * fr
                        e = v + 0.5 * (g2 * suu + g1 / d * (trs - suu)) + qn * (g2 + g1 / d)
                        for p in range(n_comb):
                            acc[o, 3 * p + k] += wp[p] * e - g1 * up[p]
            else:
                open_mask |= 1 << sd
        if leaf_mask:
            for j in range(nodei[nid, 0], nodei[nid, 0] + nodei[nid, 1]):
                sd = side[j]
                if (leaf_mask >> sd) & 1 == 0:
                    continue
                stats[2] += 1
                for p in range(n_comb):
                    s = 0.0
                    for f in range(n_fields):
                        s += w[p, f] * irr[j, f]
                    sp[p] = s
                dx = x[0] - pos[j, 0]
                dy = x[1] - pos[j, 1]
                dz = x[2] - pos[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz)
                if nf == 1 and d < NEAR_K * rho[j]:
                    nq = _disk_nodes(d, rho[j], gc, gs, gw, gbuf)
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1 == 0:
                            continue
                        li = out_lut[o]
                        for k in range(3):
                            s = 0.0
                            if d < rho[j]:
                                s = _energy_within(tab, n1s[li], rmaxs[li], tots, li, rho[j] - d, k)
                            for q in range(nq):
                                r = gbuf[0, q]
                                u = math.sqrt(r) * scales[li]
                                if u >= n1s[li]:
                                    continue
                                i = int(u)
                                fr = u - i
                                s += gbuf[1, q] * (tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * fr)
                            for p in range(n_comb):
                                acc[o, 3 * p + k] += s * sp[p]
                elif nf == 1:
                    a = area[j]
                    if a == 0.0:
                        continue
                    q8 = rho[j] * rho[j] * 0.125
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1 == 0:
                            continue
                        li = out_lut[o]
                        u = math.sqrt(d) * scales[li]
                        if u >= n1s[li]:
                            continue
                        i = int(u)
                        fr = u - i
                        for k in range(3):
                            v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * fr
                            g1 = tab[li, 1, i, k] + (tab[li, 1, i + 1, k] - tab[li, 1, i, k]) * fr
                            g2 = tab[li, 2, i, k] + (tab[li, 2, i + 1, k] - tab[li, 2, i, k]) * fr
                            e = v + q8 * (g2 + g1 / d)
                            for p in range(n_comb):
                                acc[o, 3 * p + k] += e * (sp[p] * a)
                elif d < rho[j]:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1 == 0:
                            continue
                        li = out_lut[o]
                        for k in range(3):
                            e = _energy_within(tab, n1s[li], rmaxs[li], tots, li, rho[j], k)
                            for p in range(n_comb):
                                acc[o, 3 * p + k] += e * sp[p]
                else:
                    a = area[j]
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1 == 0:
                            continue
                        li = out_lut[o]
                        u = math.sqrt(d) * scales[li]
                        if u >= n1s[li]:
                            continue
                        i = int(u)
                        fr = u - i
                        for k in range(3):
                            v = tab[li, 0, i, k] + (tab[li, 0, i + 1, k] - tab[li, 0, i, k]) * fr
                            for p in range(n_comb):
                                acc[o, 3 * p + k] += v * (sp[p] * a)
        if open_mask:
            for k in range(nodei[nid, 2], nodei[nid, 2] + nodei[nid, 3]):
                stack[top] = k
                smask[top] = open_mask
                top += 1


@njit(parallel=True)
def _gather_weighted(queries, weights, qidx, nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs,
                     tots, out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out, stats, block):
    """The weighted traversal of every query (qidx: their order), in blocks of ``block`` queries
    (one block: serial); out (M, n_out, 3P)."""
    nq = qidx.shape[0]
    nblocks = (nq + block - 1) // block
    n_comb = weights.shape[1]
    st_all = np.zeros((nblocks, 3), np.int64)
    for b in prange(nblocks):
        stack = np.empty(STACK, np.int64)
        smask = np.empty(STACK, np.int64)
        gbuf = np.empty((2, gc.shape[0]))
        wp = np.empty(n_comb)
        up = np.empty(n_comb)
        sp = np.empty(n_comb)
        st = np.zeros(3, np.int64)
        for k in range(b * block, min(nq, (b + 1) * block)):
            q = qidx[k]
            _traverse_w(queries[q], weights[q], nodei, rows, pos, irr, area, rho, side, tab, n1s, scales, rmaxs,
                        tots, out_lut, out_mask, rfar, bound, nf, gc, gs, gw, out[q], stack, smask, gbuf, st, wp, up,
                        sp)
        for k in range(3):
            st_all[b, k] = st[k]
    for k in range(3):
        stats[k] += st_all[:, k].sum()


# -------------------------------------------------------------------------------------- numpy path

def _lookup_np(tab, n1, scale, r, nrows=1):
    """Rows of tab (values, d1, d2) at r, each (k, 3), with the arithmetic of profiles.lut_lookup."""
    u = np.sqrt(r) * scale
    ok = u < n1
    i = np.where(ok, u, 0.0).astype(np.int64)
    f = (u - i)[:, None]
    res = []
    for t in range(nrows):
        v = tab[t, i] + (tab[t, i + 1] - tab[t, i]) * f
        v[~ok] = 0.0
        res.append(v)
    return res


def colours(channels):
    """The LUT colour each of ``channels`` channels reads (channel c: colour c % 3)."""
    return np.arange(channels) % 3


def pair_np(tab, n1, scale, lut, d, rho, b, a, near_field):
    """(k, C) contributions of samples (rho, B (k, C), A) at distances d: the pair term of the
    gather, with the arithmetic of the numba kernels (used by the numpy traversal and the brute force)."""
    pick = colours(b.shape[1])
    out = np.empty((d.shape[0], b.shape[1]))
    if near_field == "point":
        inside = d < rho
        out[inside] = lut.energy_within(rho[inside])[:, pick] * b[inside]
        v, = _lookup_np(tab, n1, scale, d[~inside])
        out[~inside] = v[:, pick] * (b[~inside] * a[~inside, None])
        return out
    near = d < NEAR_K * rho
    far = ~near
    df, rf, af = d[far], rho[far], a[far]
    v, g1, g2 = _lookup_np(tab, n1, scale, df, nrows=3)
    q = (rf * rf * 0.125)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        val = (v + q * (g2 + g1 / df[:, None]))[:, pick] * (b[far] * af[:, None])
    out[far] = np.where((af > 0.0)[:, None], val, 0.0)          # zero area: nothing, also at d = 0
    dn, rn = d[near], rho[near]
    m, h = np.maximum(dn, rn), np.minimum(dn, rn)
    acc = np.where((dn < rn)[:, None], lut.energy_within(np.maximum(rn - dn, 0.0)), 0.0)[:, pick]
    with np.errstate(divide="ignore", invalid="ignore"):
        for gc, gs, gw in zip(GAUSS_COS, GAUSS_SIN, GAUSS_W):
            r = m - h * gc
            u = np.sqrt(r) * scale
            valid = (u < n1) & (h > 0.0)
            cth = np.clip((r * r + dn * dn - rn * rn) / (2.0 * r * dn), -1.0, 1.0)
            wk = gw * (2.0 * r * np.arccos(cth) * h * gs)
            v, = _lookup_np(tab, n1, scale, np.where(valid, r, 0.0))
            acc = acc + np.where(valid[:, None], wk[:, None] * v, 0.0)[:, pick]
    out[near] = acc * b[near]
    return out


def _accumulate(acc, q, values):
    """acc[q] += values, one bincount per channel."""
    nq = acc.shape[0]
    for c in range(values.shape[1]):
        acc[:, c] += np.bincount(q, weights=values[:, c], minlength=nq)


def _gather_numpy(queries, qidx, tree, luts, tab, n1s, scales, out_lut, out_mask, rfar, bound, near_field, out,
                  stats, col0, chunk=1024):
    n_out = out_lut.shape[0]
    nodei = tree.nodei
    nc = out.shape[2]                   # output channels: sample columns col0[o] ... col0[o] + nc - 1
    pick = colours(nc)
    nd_d = node_dipole(tree.channels)
    for q0 in range(0, qidx.shape[0], chunk):
        rows = qidx[q0:q0 + chunk]
        xq = queries[rows]
        nq = xq.shape[0]
        acc = np.zeros((nq, n_out, nc))
        qi = np.arange(nq, dtype=np.int64)
        nid = np.zeros(nq, np.int64)
        mask = np.full(nq, 3, np.int64)
        while qi.shape[0]:
            stats[0] += qi.shape[0]
            leaf = nodei[nid, 3] == 0
            open_mask = np.zeros(qi.shape[0], np.int64)
            leaf_mask = np.zeros(qi.shape[0], np.int64)
            x = xq[qi]
            for sd in (0, 1):
                row = nodei[nid, 4 + sd]
                nd = tree.rows[np.maximum(row, 0)]
                rs = nd[:, NODE_R]
                dx = x[:, 0] - nd[:, NODE_C]
                dy = x[:, 1] - nd[:, NODE_C + 1]
                dz = x[:, 2] - nd[:, NODE_C + 2]
                d2 = dx * dx + dy * dy + dz * dz
                d = np.sqrt(d2)
                live = (((mask >> sd) & 1) == 1) & (row >= 0) & ~(d - rs > rfar[sd])
                accept = (rs * rs <= bound * d2) & (d2 > 0.0)
                exact = leaf & ((nodei[nid, 1] < LEAF_APPROX_MIN) | ~accept)
                leaf_mask |= np.where(live & exact, 1 << sd, 0)
                approx = live & ~exact & accept
                open_mask |= np.where(live & ~leaf & ~approx, 1 << sd, 0)
                if np.any(approx):
                    stats[1] += int(approx.sum())
                    qa, da, na = qi[approx], d[approx], nd[approx]
                    ux, uy, uz = dx[approx] / da, dy[approx] / da, dz[approx] / da
                    suu = (na[:, NODE_S] * ux * ux + na[:, NODE_S + 1] * uy * uy + na[:, NODE_S + 2] * uz * uz
                           + 2.0 * (na[:, NODE_S + 3] * ux * uy + na[:, NODE_S + 4] * ux * uz
                                    + na[:, NODE_S + 5] * uy * uz))
                    trs = na[:, NODE_S] + na[:, NODE_S + 1] + na[:, NODE_S + 2]
                    qn = na[:, NODE_Q] if near_field == "disk" else np.zeros(na.shape[0])
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            v, g1, g2 = _lookup_np(tab[li], n1s[li], scales[li], da, nrows=3)
                            val = np.empty((v.shape[0], nc))
                            for c in range(nc):
                                k, j = pick[c], col0[o] + c
                                udc = (na[:, nd_d + 3 * j] * ux + na[:, nd_d + 1 + 3 * j] * uy
                                       + na[:, nd_d + 2 + 3 * j] * uz)
                                e = v[:, k] + 0.5 * (g2[:, k] * suu + g1[:, k] / da * (trs - suu)) + qn * (g2[:, k] + g1[:, k] / da)
                                val[:, c] = na[:, NODE_W + j] * e - g1[:, k] * udc
                            _accumulate(acc[:, o], qa, val)
            lm = leaf_mask != 0
            if np.any(lm):
                lq, ln, lmask = qi[lm], nid[lm], leaf_mask[lm]
                cnt = nodei[ln, 1]
                j = _gather_ranges(nodei[ln, 0], cnt)
                pq = np.repeat(lq, cnt)
                pmask = np.repeat(lmask, cnt)
                sd = tree.side[j].astype(np.int64)
                keep = ((pmask >> sd) & 1) == 1
                j, pq, sd = j[keep], pq[keep], sd[keep]
                stats[2] += j.shape[0]
                p = tree.pos[j]
                xp = xq[pq]
                dx = xp[:, 0] - p[:, 0]
                dy = xp[:, 1] - p[:, 1]
                dz = xp[:, 2] - p[:, 2]
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                for o in range(n_out):
                    use = ((out_mask[o] >> sd) & 1) == 1
                    if not np.any(use):
                        continue
                    li = out_lut[o]
                    ju = j[use]
                    _accumulate(acc[:, o], pq[use], pair_np(tab[li], n1s[li], scales[li], luts[li], d[use],
                                                            tree.rho[ju], tree.irr[ju, col0[o]:col0[o] + nc],
                                                            tree.area[ju], near_field))
            om = open_mask != 0
            if not np.any(om):
                break
            oq, on, omask = qi[om], nid[om], open_mask[om]
            nch = nodei[on, 3]
            nid = _gather_ranges(nodei[on, 2], nch)
            qi = np.repeat(oq, nch)
            mask = np.repeat(omask, nch)
        out[rows] = acc
