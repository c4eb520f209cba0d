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
The numba kernels (serial and parallel) and the numpy frontier traversal take the same decisions
with the same floating-point expressions, so they differ only by summation order (~1e-15).
"""
import math

import numpy as np

from ._jit import HAVE_NUMBA, njit, prange

MAX_LEVEL = 21          # Morton code: 21 bits per axis
LEAF_SIZE = 8
STACK = 512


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

    Node arrays (n_nodes = len(start)): start, count (sample range in sorted order), first, nchild
    (children are contiguous, nchild == 0 for a leaf), cen (n, 2, 3), rad (n, 2; -1 where the side
    holds no energy), wsum (n, 2, 3). Sample arrays in sorted order: pos, ba (B*A), rho, side,
    and order (sorted index -> input index).
    """

    def __init__(self, positions, areas, irradiance, sides, leaf_size=LEAF_SIZE):
        n = positions.shape[0]
        lo, size = bounding_cube(positions) if n else (np.zeros(3), 1.0)
        self.lo, self.size = lo, size
        codes = morton(positions, lo, size) if n else np.zeros(0, np.uint64)
        order = np.argsort(codes, kind="stable")
        self.order = order
        codes = codes[order]
        self.pos = np.ascontiguousarray(positions[order])
        self.ba = np.ascontiguousarray(irradiance[order] * areas[order, None])      # B_i A_i
        self.rho = np.sqrt(areas[order] / np.pi)
        self.side = np.ascontiguousarray(sides[order], dtype=np.int8)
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
            seg = np.flatnonzero(change)
            seg_len = np.diff(np.append(seg, n))
            par = owner[seg]
            keep = par >= 0
            s, ln, par = seg[keep], seg_len[keep], par[keep]
            nch = np.bincount(par - base, minlength=internal.shape[0])
            firsts.append(np.where(nch > 0, next_id + np.cumsum(nch) - nch, 0))
            nchilds.append(nch)
            ids = next_id + np.arange(s.shape[0], dtype=np.int64)
            starts.append(s)
            counts.append(ln)
            base, next_id = next_id, next_id + s.shape[0]
            internal = (ln > leaf_size) if level < MAX_LEVEL else np.zeros(s.shape[0], bool)
            if internal.any():
                owner = np.full(n, -1, np.int64)
                owner[_gather_ranges(s, ln)] = np.repeat(np.where(internal, ids, -1), ln)
            else:
                owner = None
        while len(firsts) < len(starts):
            firsts.append(np.zeros(starts[len(firsts)].shape[0], np.int64))
            nchilds.append(np.zeros(starts[len(nchilds)].shape[0], np.int64))
        self.start = np.concatenate(starts)
        self.count = np.concatenate(counts)
        self.first = np.concatenate(firsts)
        self.nchild = np.concatenate(nchilds)
        self._moments(starts, counts)

    def _moments(self, starts, counts):
        nn = self.start.shape[0]
        self.cen = np.zeros((nn, 2, 3))
        self.rad = np.full((nn, 2), -1.0)
        self.wsum = np.zeros((nn, 2, 3))
        w_all = np.abs(self.ba).sum(axis=1)
        base = 0
        for s, ln in zip(starts, counts):
            k = s.shape[0]
            if k == 0:
                continue
            idx = _gather_ranges(s, ln)
            cut = np.cumsum(ln) - ln
            pos, side, rho = self.pos[idx], self.side[idx], self.rho[idx]
            node_of = np.repeat(np.arange(k), ln)
            for sd in (0, 1):
                m = side == sd
                w = np.where(m, w_all[idx], 0.0)
                wsum = np.add.reduceat(np.where(m[:, None], self.ba[idx], 0.0), cut, axis=0)
                wt = np.add.reduceat(w, cut)
                wp = np.add.reduceat(pos * w[:, None], cut, axis=0)
                has = wt > 0
                cen = wp / np.where(has, wt, 1.0)[:, None]
                d = pos - cen[node_of]
                r = np.where(m, np.sqrt((d * d).sum(axis=1)) + rho, -1.0)
                rad = np.maximum.reduceat(r, cut)
                self.cen[base:base + k, sd] = cen
                self.wsum[base:base + k, sd] = wsum
                self.rad[base:base + k, sd] = np.where(has, rad, -1.0)
            base += k

    @property
    def n_nodes(self):
        return self.start.shape[0]

    def nbytes(self):
        arrays = (self.order, self.pos, self.ba, self.rho, self.side, self.start, self.count, self.first,
                  self.nchild, self.cen, self.rad, self.wsum)
        return int(sum(a.nbytes for a in arrays))


# -------------------------------------------------------------------------------------- numba path

@njit(inline="always")
def _lookup_add(vals, n1, scale, li, r, weight, acc, o):
    """acc[o, :] += Rd_li(r) * weight[:] (same arithmetic as profiles.lut_lookup)."""
    u = math.sqrt(r) * scale
    if u >= n1:
        return
    i = int(u)
    f = u - i
    for c in range(3):
        v = vals[li, i, c] + (vals[li, i + 1, c] - vals[li, i, c]) * f
        acc[o, c] += v * weight[c]


@njit
def _traverse(x, first, nchild, start, count, cen, rad, wsum, pos, ba, rho, side, disk,
              vals, n1s, scales, out_lut, out_mask, rfar, bound, acc, stack, smask, stats):
    n_out = out_lut.shape[0]
    top = 0
    stack[0] = 0
    smask[0] = 3
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        mask = smask[top]
        leaf = nchild[node] == 0
        stats[0] += 1
        open_mask = 0
        leaf_mask = 0
        for sd in range(2):
            if (mask >> sd) & 1 == 0:
                continue
            rs = rad[node, sd]
            if rs < 0.0:
                continue
            dx = x[0] - cen[node, sd, 0]
            dy = x[1] - cen[node, sd, 1]
            dz = x[2] - cen[node, sd, 2]
            d2 = dx * dx + dy * dy + dz * dz
            d = math.sqrt(d2)
            if d - rs > rfar[sd]:
                continue
            if leaf:
                leaf_mask |= 1 << sd
            elif rs * rs <= bound * d2:
                stats[1] += 1
                for o in range(n_out):
                    if (out_mask[o] >> sd) & 1:
                        li = out_lut[o]
                        _lookup_add(vals, n1s[li], scales[li], li, d, wsum[node, sd], acc, o)
            else:
                open_mask |= 1 << sd
        if leaf_mask:
            for j in range(start[node], start[node] + count[node]):
                sd = side[j]
                if (leaf_mask >> sd) & 1 == 0:
                    continue
                stats[2] += 1
                dx = x[0] - pos[j, 0]
                dy = x[1] - pos[j, 1]
                dz = x[2] - pos[j, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz)
                if d < rho[j]:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            for c in range(3):
                                acc[o, c] += disk[li, j, c]
                else:
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            _lookup_add(vals, n1s[li], scales[li], li, d, ba[j], acc, o)
        if open_mask:
            for k in range(first[node], first[node] + nchild[node]):
                stack[top] = k
                smask[top] = open_mask
                top += 1


@njit
def _gather_serial(queries, qidx, first, nchild, start, count, cen, rad, wsum, pos, ba, rho, side, disk,
                   vals, n1s, scales, out_lut, out_mask, rfar, bound, out, stats):
    stack = np.empty(STACK, np.int64)
    smask = np.empty(STACK, np.int64)
    st = np.zeros(3, np.int64)
    for k in range(qidx.shape[0]):
        q = qidx[k]
        _traverse(queries[q], first, nchild, start, count, cen, rad, wsum, pos, ba, rho, side, disk,
                  vals, n1s, scales, out_lut, out_mask, rfar, bound, out[q], stack, smask, st)
    for k in range(3):
        stats[k] += st[k]


@njit(parallel=True)
def _gather_parallel(queries, qidx, first, nchild, start, count, cen, rad, wsum, pos, ba, rho, side, disk,
                     vals, n1s, scales, out_lut, out_mask, rfar, bound, out, stats, block):
    nq = qidx.shape[0]
    nblocks = (nq + block - 1) // block
    st_all = np.zeros((nblocks, 3), np.int64)
    for b in prange(nblocks):
        stack = np.empty(STACK, np.int64)
        smask = np.empty(STACK, np.int64)
        st = np.zeros(3, np.int64)
        for k in range(b * block, min(nq, (b + 1) * block)):
            q = qidx[k]
            _traverse(queries[q], first, nchild, start, count, cen, rad, wsum, pos, ba, rho, side, disk,
                      vals, n1s, scales, out_lut, out_mask, rfar, bound, out[q], stack, smask, st)
        for k in range(3):
            st_all[b, k] = st[k]
    for k in range(3):
        stats[k] += st_all[:, k].sum()


# -------------------------------------------------------------------------------------- numpy path

def _lookup_np(vals, n1, scale, r):
    """Rd(r) (k, 3) with the arithmetic of profiles.lut_lookup (zero for u >= n1)."""
    u = np.sqrt(r) * scale
    ok = u < n1
    i = np.where(ok, u, 0.0).astype(np.int64)
    f = (u - i)[:, None]
    v = vals[i] + (vals[i + 1] - vals[i]) * f
    v[~ok] = 0.0
    return v


def _accumulate(acc, q, values):
    """acc[q] += values (bincount per column: deterministic order within numpy)."""
    nq = acc.shape[0]
    for c in range(values.shape[1]):
        acc[:, c] += np.bincount(q, weights=values[:, c], minlength=nq)


def _gather_numpy(queries, qidx, tree, disk, vals, n1s, scales, out_lut, out_mask, rfar, bound, out, stats,
                  chunk=1024):
    n_out = out_lut.shape[0]
    for q0 in range(0, qidx.shape[0], chunk):
        rows = qidx[q0:q0 + chunk]
        xq = queries[rows]
        nq = xq.shape[0]
        acc = np.zeros((nq, n_out, 3))
        qi = np.arange(nq, dtype=np.int64)
        node = np.zeros(nq, np.int64)
        mask = np.full(nq, 3, np.int64)
        while qi.shape[0]:
            stats[0] += qi.shape[0]
            leaf = tree.nchild[node] == 0
            open_mask = np.zeros(qi.shape[0], np.int64)
            leaf_mask = np.zeros(qi.shape[0], np.int64)
            x = xq[qi]
            for sd in (0, 1):
                rs = tree.rad[node, sd]
                c = tree.cen[node, sd]
                dx = x[:, 0] - c[:, 0]
                dy = x[:, 1] - c[:, 1]
                dz = x[:, 2] - c[:, 2]
                d2 = dx * dx + dy * dy + dz * dz
                d = np.sqrt(d2)
                live = (((mask >> sd) & 1) == 1) & (rs >= 0.0) & ~(d - rs > rfar[sd])
                leaf_mask |= np.where(live & leaf, 1 << sd, 0)
                approx = live & ~leaf & (rs * rs <= bound * d2)
                open_mask |= np.where(live & ~leaf & ~approx, 1 << sd, 0)
                if np.any(approx):
                    stats[1] += int(approx.sum())
                    qa, da, wa = qi[approx], d[approx], tree.wsum[node[approx], sd]
                    for o in range(n_out):
                        if (out_mask[o] >> sd) & 1:
                            li = out_lut[o]
                            _accumulate(acc[:, o], qa, _lookup_np(vals[li], n1s[li], scales[li], da) * wa)
            lm = leaf_mask != 0
            if np.any(lm):
                lq, ln, lmask = qi[lm], node[lm], leaf_mask[lm]
                cnt = tree.count[ln]
                j = _gather_ranges(tree.start[ln], cnt)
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
                inside = d < tree.rho[j]
                for o in range(n_out):
                    use = ((out_mask[o] >> sd) & 1) == 1
                    if not np.any(use):
                        continue
                    li = out_lut[o]
                    inn = use & inside
                    outs = use & ~inside
                    if np.any(inn):
                        _accumulate(acc[:, o], pq[inn], disk[li, j[inn]])
                    if np.any(outs):
                        _accumulate(acc[:, o], pq[outs],
                                    _lookup_np(vals[li], n1s[li], scales[li], d[outs]) * tree.ba[j[outs]])
            om = open_mask != 0
            if not np.any(om):
                break
            oq, on, omask = qi[om], node[om], open_mask[om]
            nch = tree.nchild[on]
            node = _gather_ranges(tree.first[on], nch)
            qi = np.repeat(oq, nch)
            mask = np.repeat(omask, nch)
        out[rows] = acc
