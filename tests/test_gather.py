"""profiles.gather: the octree gather against the brute force, the numpy fallback, physical checks.

Synthetic geometry only (planes, spheres, a thin slab, random and shadowed irradiance), small sizes.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import profiles
from profiles import gather as G
from profiles import octree as O

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def luts():
    m = profiles.MEASURED["skin1"]                       # mm
    sa2, ssp2 = profiles.invert("qd", (0.85, 0.6, 0.5), (0.5, 0.3, 0.2), 1.3)
    sa3, ssp3 = profiles.invert("qd", (0.6, 0.3, 0.2), (3.0, 2.0, 1.0), 1.3)
    return {"sss1": profiles.bake_lut("qd", m["sigma_a"], m["sigma_s_prime"], 1.3),
            "sss1_single": profiles.bake_lut("single", m["sigma_a"], m["sigma_s_prime"], 1.3),
            "sss2": profiles.bake_lut("qd", sa2, ssp2, 1.3),
            "sss3": profiles.bake_lut("qd", sa3, ssp3, 1.3)}


OUTPUTS = [("sss1", "front"), ("sss1", "back"), ("sss1_single", "front"), ("sss2", "front"), ("sss3", "back"),
           ("sss1", "all")]


def sphere(n, radius=30.0, seed=0):
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5 ** 0.5) * k
    s = np.sqrt(1.0 - z * z)
    nrm = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    rng = np.random.default_rng(seed)
    irr = (np.maximum(nrm @ np.array([0.6, 0.0, 0.8]), 0.0)[:, None] * np.array([1.0, 0.8, 0.6])
           * (nrm[:, 1] < 0.3)[:, None] + 0.05 + 0.2 * rng.random((n, 3)))          # shadow edge + noise
    sides = (nrm[:, 2] < 0).astype(np.int8)
    return radius * nrm, np.full(n, 4 * np.pi * radius ** 2 / n), irr, sides


def slab(n_side, width=40.0, thickness=2.0, seed=1):
    """Two faces of a thin slab: top = front (z = +t/2), bottom = back; random irradiance."""
    g = (np.arange(n_side) + 0.5) / n_side * width - width / 2
    x, y = np.meshgrid(g, g, indexing="ij")
    top = np.stack([x.ravel(), y.ravel(), np.full(x.size, thickness / 2)], axis=1)
    bot = top * np.array([1.0, 1.0, -1.0])
    pos = np.concatenate([top, bot])
    rng = np.random.default_rng(seed)
    irr = rng.random((pos.shape[0], 3)) * (1.0 + (pos[:, :1] > 0))          # random with a step at x = 0
    sides = np.concatenate([np.zeros(x.size, np.int8), np.ones(x.size, np.int8)])
    return pos, np.full(pos.shape[0], (width / n_side) ** 2), irr, sides


def energy_error(a, ref):
    """Worst over outputs and channels of sum |a - ref| / sum ref."""
    den = ref.sum(axis=0)
    return float(np.max(np.abs(a - ref).sum(axis=0) / np.where(den > 0, den, 1.0)))


def test_bound_zero_is_the_brute_force(luts):
    pos, areas, irr, sides = sphere(1500)
    q = pos[::5] * 1.001
    ref = G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="brute")
    for numba in (True, False):
        tree = G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="tree", error_bound=0.0, use_numba=numba)
        np.testing.assert_allclose(tree, ref, rtol=1e-11, atol=1e-15 * ref.max())


def test_queries_on_samples_use_the_own_disk(luts):
    """Queries exactly on samples (d = 0 < rho): the footprint term, the same in tree and brute force."""
    pos, areas, irr, sides = sphere(800)
    ref = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="brute")
    tree = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", error_bound=0.0)
    np.testing.assert_allclose(tree, ref, rtol=1e-11, atol=1e-15 * ref.max())


@pytest.mark.parametrize("scene", ["sphere", "slab"])
def test_default_bound_within_one_percent(luts, scene):
    pos, areas, irr, sides = sphere(6000) if scene == "sphere" else slab(60)
    rng = np.random.default_rng(3)
    qi = rng.choice(pos.shape[0], 400, replace=False)
    ref = G.gather(pos, areas, irr, sides, pos[qi], luts, OUTPUTS, method="brute")
    tree = G.gather(pos, areas, irr, sides, pos[qi], luts, OUTPUTS, method="tree")
    assert energy_error(tree, ref) <= 0.01
    loose = G.gather(pos, areas, irr, sides, pos[qi], luts, OUTPUTS, method="tree", error_bound=0.5)
    assert energy_error(loose, ref) >= energy_error(tree, ref)          # the bound is what controls it


def test_numpy_traversal_same_numbers(luts):
    pos, areas, irr, sides = slab(30)
    q = pos[::3] + np.array([0.1, -0.2, 0.0])
    a = G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="tree", use_numba=True)
    b = G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="tree", use_numba=False)
    np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-14 * a.max())
    s1, s2 = {}, {}
    G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="tree", use_numba=True, stats=s1)
    G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, method="tree", use_numba=False, stats=s2)
    for key in ("nodes_visited", "approximations", "sample_pairs"):     # same tree, same decisions
        assert s1[key] == s2[key]


CODE = """
import json, numpy as np, profiles
from profiles import gather as G
rng = np.random.default_rng(5)
n = 1200
pos = rng.normal(size=(n, 3)); pos = 20 * pos / np.linalg.norm(pos, axis=1)[:, None]
irr = rng.random((n, 3)); sides = (pos[:, 2] < 0).astype(np.int8); areas = np.full(n, 4 * np.pi * 400 / n)
m = profiles.MEASURED['skin1']
luts = {'a': profiles.bake_lut('qd', m['sigma_a'], m['sigma_s_prime'], 1.3),
        's': profiles.bake_lut('single', m['sigma_a'], m['sigma_s_prime'], 1.3)}
out = G.gather(pos, areas, irr, sides, pos[::4], luts, [('a', 'front'), ('a', 'back'), ('s', 'all')], method='tree')
print(json.dumps({'numba': profiles.HAVE_NUMBA, 'out': out.tolist()}))
"""


def _run(**env):
    proc = subprocess.run([sys.executable, "-c", CODE], env=dict(os.environ, PYTHONPATH=ROOT, **env),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_without_numba_same_numbers():
    off = _run(SWISS_SSS_NO_NUMBA="1")
    on = _run()
    assert off["numba"] is False
    a, b = np.array(on["out"]), np.array(off["out"])
    np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-14 * a.max())


def test_parallel_equals_serial(luts):
    pos, areas, irr, sides = sphere(3000)
    a = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", parallel=False)
    b = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", parallel=True)
    np.testing.assert_array_equal(a, b)


def _plane(spacing, half):
    k = int(np.ceil(half / spacing))
    g = np.arange(-k, k + 1) * spacing                   # a sample at the origin
    x, y = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    return pos, np.full(pos.shape[0], spacing ** 2)


def test_uniform_plane_gives_the_lut_total():
    """A uniformly irradiated plane wider than the profile: M = B (total - energy left out).

    Sample disks do not tile the plane, so points between samples differ from sample points. At a
    spacing of 1/4 mean free path the point near field (own disk, neighbours at their centres)
    measured -0.3 to -0.6 % at a sample, +1.7 to +3.1 % half-way between two samples (inside both
    footprints) and -1.4 to -2.6 % at a cell corner (in none); the disk near field +0.03 to +0.06 %,
    +0.5 to +0.9 % and -0.7 to -1.2 %. Both errors halve with the spacing (docs/gather.md)."""
    sa, ssp = profiles.invert("qd", (0.8, 0.6, 0.4), (1.0, 1.0, 1.0), 1.3)
    lut = profiles.bake_lut("qd", sa, ssp, 1.3)
    spacing = 0.25
    pos, areas = _plane(spacing, lut.r_max + 1.0)
    irr = np.ones((pos.shape[0], 3))
    sides = np.zeros(pos.shape[0], np.int8)
    q = np.array([[0.0, 0.0, 0.0], [spacing / 2, 0.0, 0.0], [spacing / 2, spacing / 2, 0.0]])
    expected = lut.total - lut.energy_left_out
    for near_field, tol_sample, tol_between in (("disk", 0.002, 0.015), ("point", 0.008, 0.035)):
        for method in ("brute", "tree"):
            m = G.gather(pos, areas, irr, sides, q, {"a": lut}, [("a", "front")], method=method,
                         near_field=near_field)[:, 0] / expected
            slack = 0.005 if method == "tree" else 0.0          # the tree's own error at the default bound
            assert np.all(np.abs(m[0] - 1.0) <= tol_sample + slack), (near_field, method, m)
            assert np.all(np.abs(m[1:] - 1.0) <= tol_between + slack), (near_field, method, m)
            assert np.all(m[1] > 1.0) and np.all(m[2] < 1.0)


def test_point_near_field_is_the_original_contract(luts):
    """near_field="point" keeps the first brute force: own disk exact, every other sample at its centre."""
    pos, areas, irr, sides = sphere(400)
    q = np.concatenate([pos[:50], pos[:50] * 1.0005])
    rho = np.sqrt(areas / np.pi)
    d = np.sqrt(((q[:, None, :] - pos[None]) ** 2).sum(-1))
    for key, side in OUTPUTS:
        lut = luts[key]
        mask = np.isin(sides, G.SIDES[side])
        own = lut.energy_within(rho) * irr
        far = lut(d.ravel()).reshape(d.shape + (3,)) * (irr * areas[:, None])[None]
        ref = np.where((d < rho)[..., None], own[None], far)[:, mask].sum(axis=1)
        for method in ("brute", "tree"):
            opts = {"error_bound": 0.0} if method == "tree" else {}
            got = G.gather(pos, areas, irr, sides, q, luts, [(key, side)], method=method, near_field="point",
                           **opts)[:, 0]
            np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-15 * ref.max())


def test_sharp_shadow_edge_halves_the_exitance(luts):
    """Half-lit plane: on the edge the exitance is half the fully lit value (by symmetry)."""
    pos, areas = _plane(0.5, 30.0)
    lit = (pos[:, 0] > 0.25).astype(float)                 # the edge half-way between two sample columns
    irr = np.stack([lit] * 3, axis=1)
    sides = np.zeros(pos.shape[0], np.int8)
    q = np.array([[0.25, 0.25, 0.0], [15.25, 0.25, 0.0]])
    out = [("sss1", "front"), ("sss1_single", "front")]
    edge = G.gather(pos, areas, irr, sides, q, luts, out, method="tree")
    full = G.gather(pos, areas, np.ones_like(irr), sides, q, luts, out, method="tree")
    np.testing.assert_allclose(edge[0] / full[0], 0.5, atol=0.005)
    np.testing.assert_allclose(edge[1] / full[1], 1.0, atol=0.005)       # deep in the light: as if fully lit


def test_slab_front_back_symmetry(luts):
    """A slab lit the same on both faces: front output on top = back output at the mirror point."""
    pos, areas, irr, sides = slab(50, seed=2)
    irr[sides == 1] = irr[sides == 0]                                      # same light on both faces
    q = pos[sides == 0][::37]
    qm = q * np.array([1.0, 1.0, -1.0])
    out = [("sss1", "front"), ("sss1", "back")]
    a = G.gather(pos, areas, irr, sides, q, luts, out, method="tree")
    b = G.gather(pos, areas, irr, sides, qm, luts, out, method="tree")
    np.testing.assert_allclose(a[:, 0], b[:, 1], rtol=0.01)
    np.testing.assert_allclose(a[:, 1], b[:, 0], rtol=0.01)


def test_sides_are_separate(luts):
    pos, areas, irr, sides = slab(30)
    out = [("sss1", "front"), ("sss3", "back")]
    a = G.gather(pos, areas, irr, sides, pos[::7], luts, out, method="tree")
    irr2 = irr.copy()
    irr2[sides == 1] *= 100.0
    b = G.gather(pos, areas, irr2, sides, pos[::7], luts, out, method="tree")
    np.testing.assert_array_equal(a[:, 0], b[:, 0])                         # front ignores the back samples
    np.testing.assert_allclose(b[:, 1], 100.0 * a[:, 1], rtol=1e-9)         # back is linear in its light
    both = G.gather(pos, areas, irr, sides, pos[::7], luts, [("sss1", "all"), ("sss1", "back")], method="tree")
    np.testing.assert_allclose(both[:, 0], a[:, 0] + both[:, 1], rtol=1e-9)


def test_energy_on_a_closed_sphere(luts):
    """sum M A <= sum total B A per channel: the profile cannot create energy.

    Exactly so for the continuous integral; the sum over shading points is a point quadrature of it,
    which the disk near field overshoots by its sample-point error (+0.1 % at a spacing of one mean
    free path on the plane; this sphere has 2.2 blue mean free paths per spacing), the point near
    field undershoots."""
    pos, areas, irr, sides = sphere(5000)
    for near_field, slack in (("disk", 0.01), ("point", 1e-4)):
        for key in ("sss1", "sss1_single", "sss3"):
            m = G.gather(pos, areas, irr, sides, pos, luts, [(key, "all")], method="tree", near_field=near_field)[:, 0]
            out = (m * areas[:, None]).sum(axis=0)
            inp = luts[key].total * (irr * areas[:, None]).sum(axis=0)
            assert np.all(out <= inp * (1.0 + slack)), (near_field, key, out / inp)
            assert np.all(out >= 0.8 * inp)          # a 30 mm sphere is flat on the profile's scale


def test_auto_and_options(luts):
    pos, areas, irr, sides = sphere(300)
    ref = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="brute")
    np.testing.assert_array_equal(G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="auto"), ref)
    np.testing.assert_array_equal(G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="auto",
                                           error_bound=0.1), ref)
    st = {}
    G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", stats=st)
    assert st["n_nodes"] >= 1 and st["tree_bytes"] > 0
    with pytest.raises(ValueError, match="error_bound"):
        G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", error_bound=1.0)
    with pytest.raises(ValueError, match="method"):
        G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="octree")
    with pytest.raises(ValueError, match="options"):
        G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="brute", error_bound=0.1)
    with pytest.raises(ValueError, match="near_field"):
        G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", near_field="gauss")
    with pytest.raises(TypeError):
        G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree", bogus=1)


def test_degenerate_inputs(luts):
    out = [("sss1", "front"), ("sss1", "back")]
    e = np.zeros((0, 3))
    assert G.gather(e, np.zeros(0), e, np.zeros(0, np.int8), np.ones((4, 3)), luts, out, method="tree").shape == (4, 2, 3)
    # many samples at one point (deeper than the Morton resolution), zero-area and unlit samples
    n = 100
    pos = np.concatenate([np.zeros((60, 3)), np.random.default_rng(0).random((40, 3))])
    areas = np.concatenate([np.full(60, 0.01), np.zeros(10), np.full(30, 0.02)])
    irr = np.ones((n, 3))
    irr[-5:] = 0.0
    sides = (np.arange(n) % 2).astype(np.int8)
    q = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.5, 0.5, 0.5], pos[65]])     # pos[65]: zero area
    ref = G.gather(pos, areas, irr, sides, q, luts, out, method="brute")
    assert np.all(np.isfinite(ref))
    for numba in (True, False):
        tree = G.gather(pos, areas, irr, sides, q, luts, out, method="tree", error_bound=0.0, use_numba=numba)
        np.testing.assert_allclose(tree, ref, rtol=1e-11)
    for near_field in ("point", "disk"):
        ref = G.gather(pos, areas, irr, sides, q, luts, out, method="brute", near_field=near_field)
        tree = G.gather(pos, areas, irr, sides, q, luts, out, method="tree", error_bound=0.0, near_field=near_field,
                        use_numba=False)
        np.testing.assert_allclose(tree, ref, rtol=1e-11)


def test_gatherer_builds_once_and_queries_in_chunks(luts):
    pos, areas, irr, sides = sphere(3000)
    whole = G.gather(pos, areas, irr, sides, pos, luts, OUTPUTS, method="tree")
    g = G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS, method="tree")
    parts = np.concatenate([g(pos[i:i + 700]) for i in range(0, len(pos), 700)])
    np.testing.assert_array_equal(parts, whole)
    b = G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS, method="brute")
    np.testing.assert_array_equal(b(pos[:50]), G.gather(pos, areas, irr, sides, pos[:50], luts, OUTPUTS))
    assert G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS).method == "tree"          # auto, N x N pairs
    assert G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS, n_queries=10).method == "brute"


def test_numba_and_numpy_build_the_same_tree(monkeypatch):
    from profiles import octree as T
    pos, areas, irr, sides = slab(40, seed=4)
    a = T.Octree(pos, areas, irr, sides)
    monkeypatch.setattr(T, "HAVE_NUMBA", False)
    b = T.Octree(pos, areas, irr, sides)
    np.testing.assert_array_equal(a.nodei, b.nodei)
    scale = np.abs(b.rows).max(axis=0)                       # dipoles cancel to ~0: compare on the column scale
    np.testing.assert_allclose(a.rows, b.rows, rtol=1e-12, atol=1e-12 * scale.max())
    np.testing.assert_allclose(a.rows[:, :7], b.rows[:, :7], rtol=1e-12)


def test_the_tree_gather_gives_the_same_bits_whatever_the_thread_count():
    """Each query's sum runs on one thread in a fixed order and each node's moments are summed in
    sample order, so neither the tree nor the parallel gather depends on how many threads share
    the work (issue 13: same results to the last bit)."""
    numba = pytest.importorskip("numba")
    assert profiles.HAVE_NUMBA, profiles.NUMBA_ERROR
    rng = np.random.default_rng(3)
    n = 20000
    positions = rng.uniform(0.0, 0.3, (n, 3))
    positions[:, 2] = 0.0
    lut = profiles.bake_lut("qd", np.array([1.0, 2.0, 4.0]), np.full(3, 150.0), 1.3)
    areas = np.full(n, 0.3 ** 2 / n)
    irradiance = rng.uniform(0.5, 1.5, (n, 3))
    sides = (rng.uniform(size=n) < 0.3).astype(np.int8)
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread on this machine: no thread counts to compare")
    previous = numba.get_num_threads()
    out, trees = {}, {}
    try:
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS), numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(threads)
            out[threads] = G.gather(positions, areas, irradiance, sides, positions, {"a": lut},
                                    [("a", "front"), ("a", "back")], method="tree", parallel=True)
            out[threads, "weighted"] = G.gather(positions, areas, irradiance, sides, positions, {"a": lut},
                                                [("a", "front"), ("a", "back")], method="tree", parallel=True,
                                                weights=np.broadcast_to(irradiance[:, None, :] - 1.0, (n, 2, 3)))
            trees[threads] = O.Octree(positions, areas, irradiance, sides).rows
    finally:
        numba.set_num_threads(previous)
    for threads, values in out.items():
        assert np.array_equal(values, out[1] if isinstance(threads, int) else out[1, "weighted"]), threads
    for threads, rows in trees.items():
        assert np.array_equal(rows, trees[1]), threads


def test_several_fields_in_one_traversal_are_the_separate_gathers(luts):
    """irradiance (N, F, 3): each field gathers as if alone (exactly for the brute force and bound
    0; within the tree's error otherwise), one traversal reading each LUT value once for all of
    them; signed fields too (the Thin Parts fields (a - b)/2 n_k are)."""
    pos, areas, irr, sides = sphere(2500)
    rng = np.random.default_rng(8)
    fields = np.stack([irr, rng.uniform(-1.0, 1.0, irr.shape), 0.0 * irr, irr * pos[:, 2:3] / 30.0], axis=1)
    q = pos[::5] * 1.001
    alone = np.stack([G.gather(pos, areas, fields[:, f], sides, q, luts, OUTPUTS) for f in range(4)], axis=2)
    scale = np.abs(alone).max()
    together = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS)
    assert together.shape == (len(q), len(OUTPUTS), 4, 3)
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-13 * scale)
    exact = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", error_bound=0.0)
    np.testing.assert_allclose(exact, alone, rtol=1e-10, atol=1e-12 * scale)
    tree = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree")
    assert np.abs(tree - alone).max() < 0.01 * scale
    assert np.all(tree[:, :, 2] == 0.0)                       # a field of zeros stays exactly zero
    numpy_tree = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", use_numba=False)
    np.testing.assert_allclose(numpy_tree, tree, rtol=1e-10, atol=1e-14 * scale)
    serial = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", parallel=False)
    parallel = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", parallel=True)
    np.testing.assert_array_equal(serial, parallel)
    point = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", near_field="point", error_bound=0.0)
    alone_point = np.stack([G.gather(pos, areas, fields[:, f], sides, q, luts, OUTPUTS, near_field="point")
                            for f in range(4)], axis=2)
    np.testing.assert_allclose(point, alone_point, rtol=1e-10, atol=1e-12 * scale)
    with pytest.raises(ValueError, match="irradiance"):
        G.gather(pos, areas, fields[:, :, :2], sides, q, luts, OUTPUTS)


def test_each_output_reading_its_own_field_is_its_own_gather(luts):
    """field_of: output o reads only field field_of[o] (span 1) or the span fields from it: the
    tables of one object, each with its own (energy-scaled) irradiance, gathered in one traversal.
    Exactly the separate gathers for the brute force and bound 0, within the tree's error otherwise
    (the tree's centroids weigh every field); the numpy tree, serial and parallel agree."""
    pos, areas, irr, sides = sphere(2500)
    rng = np.random.default_rng(9)
    keys = list(dict.fromkeys(k for k, _ in OUTPUTS))
    fields = np.stack([irr * rng.uniform(0.2, 2.0, irr.shape) for _ in keys], axis=1)      # one per table
    field_of = [keys.index(k) for k, _ in OUTPUTS]
    q = pos[::5] * 1.001
    alone = np.stack([G.gather(pos, areas, fields[:, field_of[o]], sides, q, luts, [OUTPUTS[o]])[:, 0]
                      for o in range(len(OUTPUTS))], axis=1)
    scale = np.abs(alone).max()
    brute = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, field_of=field_of)
    assert brute.shape == (len(q), len(OUTPUTS), 3)
    np.testing.assert_allclose(brute, alone, rtol=1e-12, atol=1e-13 * scale)
    exact = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", error_bound=0.0, field_of=field_of)
    np.testing.assert_allclose(exact, alone, rtol=1e-10, atol=1e-12 * scale)
    tree = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", field_of=field_of)
    assert np.abs(tree - alone).max() < 0.01 * scale
    numpy_tree = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", use_numba=False, field_of=field_of)
    np.testing.assert_allclose(numpy_tree, tree, rtol=1e-10, atol=1e-14 * scale)
    serial = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", parallel=False, field_of=field_of)
    parallel = G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, method="tree", parallel=True, field_of=field_of)
    np.testing.assert_array_equal(serial, parallel)
    # span 2: each output its two fields (the Thin Parts tables' groups of fields)
    pairs = np.concatenate([fields, -0.5 * fields], axis=1)            # field f + len(keys): -f / 2
    order = np.stack([pairs[:, i // 2 + (len(keys) if i % 2 else 0)] for i in range(2 * len(keys))], axis=1)
    both = G.gather(pos, areas, order, sides, q, luts, OUTPUTS, method="tree", error_bound=0.0,
                    field_of=[2 * f for f in field_of], span=2)
    assert both.shape == (len(q), len(OUTPUTS), 2, 3)
    np.testing.assert_allclose(both[:, :, 0], alone, rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(both[:, :, 1], -0.5 * alone, rtol=1e-10, atol=1e-12 * scale)
    for bad, kwargs in (("one field index per output", dict(field_of=field_of[:-1])),
                        ("must lie within", dict(field_of=[len(keys)] * len(OUTPUTS))),
                        ("must lie within", dict(field_of=field_of, span=len(keys) + 1)),
                        ("applies with field_of only", dict(span=2))):
        with pytest.raises(ValueError, match=bad):
            G.gather(pos, areas, fields, sides, q, luts, OUTPUTS, **kwargs)
    with pytest.raises(ValueError, match="needs an"):
        G.gather(pos, areas, irr, sides, q, luts, OUTPUTS, field_of=[0] * len(OUTPUTS))


def test_select_evaluates_only_the_chosen_outputs(luts):
    """Gatherer(...)(queries, select=[...]): those outputs in that order, the full call's columns
    (the traversal reaches only as far as the chosen tables do: what lies beyond adds nothing to
    them), for the tree, the numpy tree and the brute force."""
    pos, areas, irr, sides = sphere(2000)
    q = pos[::7] * 1.001
    for options in ({"method": "tree"}, {"method": "tree", "use_numba": False}, {"method": "brute"}):
        g = G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS, **options)
        full = g(q)
        pick = [4, 0, 2]
        part = g(q, select=pick)
        assert part.shape == (len(q), 3, 3)
        np.testing.assert_allclose(part, full[:, pick], rtol=1e-12, atol=1e-14 * np.abs(full).max())
        assert g(q, select=[]).shape == (len(q), 0, 3)
        with pytest.raises(ValueError, match="select"):
            g(q, select=[len(OUTPUTS)])


def test_weighted_grey_fields_are_the_fields_combined_per_query(luts):
    """weights (M, P, F) with (N, F) grey fields: each query's P combinations of the fields, the
    same sums as the F fields gathered in three colours and combined afterwards (the Thin Parts
    kernel weights: 1 and n_j read with the query's normal). Exactly so for the brute force and
    bound 0, within rounding of the same tree for the numba kernel (which combines each node's
    sums once), the numpy tree and the brute force; serial = parallel to the bit; select works;
    bad weights name the argument."""
    pos, areas, irr, sides = sphere(2500)
    normals = pos / np.linalg.norm(pos, axis=1, keepdims=True)
    rng = np.random.default_rng(10)
    grey = np.concatenate([np.ones((len(pos), 1)), normals, rng.uniform(-1.0, 1.0, (len(pos), 1))], axis=1)
    coloured = np.repeat(grey[:, :, None], 3, axis=2)
    q = pos[::5] * 1.001
    weights = rng.uniform(-1.0, 1.0, (len(q), 3, grey.shape[1]))
    weights[:, 0] = [1.0, 0.0, 0.0, 0.0, 0.0]                    # the plain sum
    weights[:, 1, 0], weights[:, 1, 1:4], weights[:, 1, 4] = 0.5, 0.5 * normals[::5], 0.0     # the own side

    def combined(fields):
        return np.einsum("mpf,mofc->mopc", weights, fields)

    scale = np.abs(combined(G.gather(pos, areas, coloured, sides, q, luts, OUTPUTS))).max()
    for options in ({}, {"method": "tree", "error_bound": 0.0}, {"method": "tree"},
                    {"method": "tree", "use_numba": False}):
        expected = combined(G.gather(pos, areas, coloured, sides, q, luts, OUTPUTS, **options))
        got = G.gather(pos, areas, grey, sides, q, luts, OUTPUTS, weights=weights, **options)
        assert got.shape == (len(q), len(OUTPUTS), 3, 3)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-13 * scale)
    # the first combination is the plain kernel sum (within the tree's error: its centroids weigh
    # every field)
    plain = G.gather(pos, areas, np.ones((len(pos), 3)), sides, q, luts, OUTPUTS)
    tree = G.gather(pos, areas, grey, sides, q, luts, OUTPUTS, weights=weights, method="tree")
    assert np.abs(tree[:, :, 0] - plain).max() < 0.01 * np.abs(plain).max()
    serial = G.gather(pos, areas, grey, sides, q, luts, OUTPUTS, weights=weights, method="tree", parallel=False)
    parallel = G.gather(pos, areas, grey, sides, q, luts, OUTPUTS, weights=weights, method="tree", parallel=True)
    np.testing.assert_array_equal(serial, parallel)
    g = G.Gatherer(pos, areas, grey, sides, luts, OUTPUTS, method="tree", weighted=True)
    np.testing.assert_allclose(g(q, weights=weights, select=[4, 1]), tree[:, [4, 1]], rtol=1e-12,
                               atol=1e-14 * scale)
    for bad in (weights[:, :, :3], weights[:-1], np.full_like(weights, np.nan), None):
        with pytest.raises(ValueError, match="weights"):
            g(q, weights=bad)
    with pytest.raises(ValueError, match="weights"):
        G.Gatherer(pos, areas, irr, sides, luts, OUTPUTS)(q, weights=weights[:, :, :3])
    with pytest.raises(ValueError, match="grey fields"):
        G.Gatherer(pos, areas, coloured, sides, luts, OUTPUTS, weighted=True)


def test_the_weights_benchmark_runs_as_written():
    """tools/bench_gather.py --weights N (docs/gather.md §6) as written, on a small sphere: both
    ways give the same sums (its own check, printed as the largest difference)."""
    result = subprocess.run([os.path.join("tools", "bench_gather.py"), "--weights", "4000", "--repeat", "1"], cwd=ROOT,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    assert figures["bench"] == "gather_weights" and figures["n"] == 4000
    assert figures["max_rel_diff"] < 1e-10 and figures["weighted_s"] > 0 and figures["coloured_fields_s"] > 0


def test_the_gather_cache_keeps_the_most_recent_within_its_bytes_and_shares_read_only_arrays():
    from core.prepass_gather import GatherCache
    cache = GatherCache(max_bytes=3 * 800)
    for name in "abc":
        cache[name] = (name, np.zeros(100))          # 800 bytes each
    assert len(cache) == 3 and cache.bytes == 2400
    assert cache.get("a")[0] == "a"                   # now the most recent: "b" is the oldest
    cache["d"] = {"x": np.zeros(100)}
    assert cache.get("b") is None and cache.get("a") is not None and cache.get("d") is not None
    assert cache.bytes == 2400
    with pytest.raises(ValueError):                   # kept arrays are shared: read-only
        cache.get("d")["x"][0] = 1.0
    cache["huge"] = np.zeros(1000)                    # larger than the whole cache: not kept
    assert cache.get("huge") is None and len(cache) == 3
    cache["a"] = np.zeros(10)                         # replaced: its bytes counted once
    assert cache.bytes == 800 + 800 + 80
    cache.clear()
    assert len(cache) == 0 and cache.bytes == 0
