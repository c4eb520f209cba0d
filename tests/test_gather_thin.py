"""core.prepass_gather with Thin Parts: a sample in a part of thickness d hands its own side the
slab's reflectance f_R(d) x the table's total and the far side its transmittance f_T(d) x total
(profiles.slab), told apart by the normals. Checked on two parallel sampled planes (a slab of
thickness d) lit from one side, where the exitance far from the rims must be exactly those totals
times the light; thick samples (no far side within reach) keep the semi-infinite gather."""
import numpy as np
import pytest

import profiles
from core.prepass_gather import ComponentGather
from profiles import slab

SKIN = (np.array([0.032, 0.17, 0.48]), np.array([0.74, 0.88, 1.01]))       # 1/mm
MARBLE = (np.array([0.0021, 0.0041, 0.0071]), np.array([2.19, 2.62, 3.00]))


def two_planes(d, spacing, half):
    xs = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(xs, xs)
    n = x.size
    front = np.stack([x.ravel(), y.ravel(), np.zeros(n)], 1)
    back = np.stack([x.ravel(), y.ravel(), np.full(n, -d)], 1)
    positions = np.concatenate([front, back])
    normals = np.concatenate([np.tile([0.0, 0.0, 1.0], (n, 1)), np.tile([0.0, 0.0, -1.0], (n, 1))])
    sides = np.concatenate([np.zeros(n, np.int8), np.ones(n, np.int8)])
    return positions, normals, np.full(2 * n, spacing * spacing), sides, n


def exitance(medium, d, lit, thickness_on=True, method="auto", spacing=0.4, half=24.0):
    lut = profiles.bake_lut("qd", medium[0], medium[1], 1.0)
    positions, normals, areas, sides, n = two_planes(d, spacing, half)
    light = np.zeros((2 * n, 3))
    if lit == "back":
        light[n:] = 1.0
    else:
        light[:n] = 1.0
    thickness = np.full(2 * n, d) if thickness_on else None
    gather = ComponentGather(positions, areas, light, sides, np.array([[0.0, 0.0, 0.0]]), {"sss1": lut},
                             ["sss1_front", "sss1_back"], method=method, normals=normals,
                             query_normals=np.array([[0.0, 0.0, 1.0]]), thickness=thickness,
                             media={"sss1": (medium[0], medium[1], 1.0)})
    for _ in gather.steps():
        pass
    return lut, gather


@pytest.mark.parametrize("medium, d", [(SKIN, 3.0), (MARBLE, 3.0), (SKIN, 1.0)])
def test_a_slab_transmits_and_reflects_its_totals(medium, d):
    f_R, f_T = slab.slab_factors(medium[0], medium[1], 1.0, np.array([d]))
    lut, back = exitance(medium, d, "back")
    expected_t = f_T[0] * lut.total
    assert np.allclose(back.results["sss1_back"][0], expected_t, rtol=0.02, atol=1e-4), \
        (back.results["sss1_back"][0], expected_t)
    lut, front = exitance(medium, d, "front")
    expected_r = f_R[0] * lut.total
    assert np.allclose(front.results["sss1_front"][0], expected_r, rtol=0.02), (front.results["sss1_front"][0], expected_r)
    assert front.info["thin_fraction"]["sss1"] == 1.0


def test_a_tilted_slab_gives_the_same_totals():
    """The normal factor in every axis: the slab turned about x and z, its query normal too."""
    lut = profiles.bake_lut("qd", SKIN[0], SKIN[1], 1.0)
    positions, normals, areas, sides, n = two_planes(2.0, 0.4, 24.0)
    a, c = 0.7, 0.4
    rot = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]]) @ \
        np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    light = np.zeros((2 * n, 3))
    light[n:] = 1.0
    results = []
    for r in (np.eye(3), rot):
        gather = ComponentGather(positions @ r.T, areas, light, sides, np.array([[0.0, 0.0, 0.0]]), {"sss1": lut},
                                 ["sss1_back"], normals=normals @ r.T, query_normals=np.array([[0.0, 0.0, 1.0]]) @ r.T,
                                 thickness=np.full(2 * n, 2.0), media={"sss1": (SKIN[0], SKIN[1], 1.0)})
        for _ in gather.steps():
            pass
        results.append(gather.results["sss1_back"][0])
    f_T = slab.slab_factors(SKIN[0], SKIN[1], 1.0, np.array([2.0]))[1][0]
    # the tree's decisions change with the orientation (1 %); the totals stay
    assert np.allclose(results[1], results[0], rtol=1e-2), results
    assert np.allclose(results[1], f_T * lut.total, rtol=0.02), (results[1], f_T * lut.total)


def test_the_semi_infinite_gather_loses_the_transmitted_light():
    """The reason for the setting: without it a 3 mm skin plate lit from behind passes on less than
    half of what the slab transmits (the cap halves a sample whose profile reaches both faces)."""
    f_R, f_T = slab.slab_factors(SKIN[0], SKIN[1], 1.0, np.array([3.0]))
    lut, off = exitance(SKIN, 3.0, "back", thickness_on=False)
    assert np.all(off.results["sss1_back"][0] < 0.5 * f_T[0] * lut.total)


def test_tree_and_brute_force_agree_with_thin_parts():
    _, tree = exitance(MARBLE, 2.0, "back", method="tree", spacing=1.5, half=15.0)
    _, brute = exitance(MARBLE, 2.0, "back", method="brute", spacing=1.5, half=15.0)
    # the tree's default error bound: within 1 % of the exact sum (tests/test_gather.py)
    assert np.allclose(tree.results["sss1_back"], brute.results["sss1_back"], rtol=1e-2)


def test_thick_samples_keep_the_semi_infinite_gather():
    """A part far thicker than light goes through (or no far side: inf) is not touched, to the bit."""
    lut = profiles.bake_lut("qd", SKIN[0], SKIN[1], 1.0)
    positions, normals, areas, sides, n = two_planes(3.0, 0.5, 10.0)
    light = np.random.default_rng(1).uniform(0.0, 1.0, (2 * n, 3))
    queries, qn = positions[::7], normals[::7]
    results = []
    for thickness in (None, np.full(2 * n, np.inf), np.full(2 * n, 1000.0)):
        gather = ComponentGather(positions, areas, light, sides, queries, {"sss1": lut}, ["sss1_front", "sss1_back"],
                                 normals=None if thickness is None else normals,
                                 query_normals=None if thickness is None else qn, thickness=thickness,
                                 media={"sss1": (SKIN[0], SKIN[1], 1.0)})
        for _ in gather.steps():
            pass
        results.append(gather.results)
    for other in results[1:]:
        for c in results[0]:
            assert np.array_equal(results[0][c], other[c])


def test_thickness_needs_normals_and_the_energy_pass():
    lut = profiles.bake_lut("qd", SKIN[0], SKIN[1], 1.0)
    p = np.zeros((4, 3))
    p[:, 0] = np.arange(4)
    args = (p, np.ones(4), np.ones((4, 3)), np.zeros(4, np.int8), p, {"sss1": lut}, ["sss1_front"])
    with pytest.raises(ValueError, match="normals"):
        ComponentGather(*args, thickness=np.ones(4))
    with pytest.raises(ValueError, match="conserve_energy"):
        ComponentGather(*args, thickness=np.ones(4), normals=np.ones((4, 3)), query_normals=np.ones((4, 3)),
                        conserve_energy=False)
    with pytest.raises(ValueError, match="query_normals"):
        ComponentGather(*args, thickness=np.ones(4), normals=np.ones((4, 3)), query_normals=np.ones((3, 3)))


def _ellipsoid(n, semi=(30.0, 20.0, 3.0), seed=1):
    """A flat closed ellipsoid (6 mm thick at its centre): thin nearly everywhere, with the
    thickness along -N of every sample in closed form."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    ax = np.array(semi)
    positions = u * ax
    normals = u / ax
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    a, b, c = ax
    area = 4 * np.pi * (((a * b) ** 1.6 + (a * c) ** 1.6 + (b * c) ** 1.6) / 3) ** (1 / 1.6)   # Thomsen's formula
    d = -normals
    qa = (d * d / ax ** 2).sum(1)
    qb = 2 * (positions * d / ax ** 2).sum(1)
    qc = (positions * positions / ax ** 2).sum(1) - 1
    t = (-qb + np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
    return positions, normals, np.full(n, area / n), np.where(t > 1e-6, t, np.inf)


def test_the_far_side_weight_is_one_traversal_consistent_with_the_kernel_sum(monkeypatch):
    """The far-side weight is the difference of the kernel's plain and normal-weighted sums; each
    alone is a tree approximation good to ~0.2 %, but where the far side takes a few hundredths of
    the kernel (single scattering through a 2-6 mm part) two separate traversals made b_i noise: the
    single-scattering exitance in red was 19 % RMS off the exact sums on this ellipsoid. Gathered in
    one traversal (both the merged pass and the separate one) it is 1.1 % (red), within 2 %. The
    same with a table's thin and thick samples gathered in one traversal (merged) or two."""
    from profiles import gather as G
    import core.prepass_gather as PG
    positions, normals, areas, thickness = _ellipsoid(20000)
    light = np.maximum(normals @ np.array([0.3, 0.2, 0.93]), 0.0)[:, None] * np.array([1.0, 0.9, 0.8])
    sides = (normals[:, 2] < 0).astype(np.int8)
    luts = {"sss1": profiles.bake_lut("qd", SKIN[0], SKIN[1], 1.0),
            "sss1_single": profiles.bake_lut("single", SKIN[0], SKIN[1], 1.0)}
    media = {"sss1": (SKIN[0], SKIN[1], 1.0), "sss1_single": (SKIN[0], SKIN[1], 1.0, 0.0)}

    def run():
        gather = ComponentGather(positions, areas, light, sides, positions[::5], luts,
                                 ["sss1_front", "sss1_back", "sss1_single"], normals=normals,
                                 query_normals=normals[::5], thickness=thickness, media=media)
        for _ in gather.steps():
            pass
        return gather

    runs = {"merged": run()}
    assert runs["merged"].info.get("weights_merged")
    # most samples thin: each table's thin and thick samples gathered in one traversal too
    assert set(runs["merged"].info.get("thin_merged", ())) == {"sss1", "sss1_single"} & set(runs["merged"].thin)
    assert runs["merged"].info["thin_merged"]
    monkeypatch.setattr(PG, "MERGE_THIN", 2.0)
    runs["separate"] = run()
    assert not runs["separate"].info.get("weights_merged")
    assert not runs["separate"].info.get("thin_merged")
    monkeypatch.setattr(G, "ERROR_BOUND", 0.0)
    exact = run().results
    for name, gather in runs.items():
        for component in exact:
            ref = exact[component].astype(float)
            rms = np.sqrt(np.mean((gather.results[component] - ref) ** 2, axis=0)) / ref.mean(axis=0)
            assert np.all(rms < 0.02), (name, component, rms)


# -- Slab Shapes: the thin samples' light with the slab's own radial shapes -------------------------

def shaped_exitance(medium, d, lit, slab_shapes, spacing=0.4, half=24.0, patch=None, queries=None):
    lut = profiles.bake_lut("qd", medium[0], medium[1], 1.0)
    positions, normals, areas, sides, n = two_planes(d, spacing, half)
    light = np.zeros((2 * n, 3))
    face = slice(n, None) if lit == "back" else slice(0, n)
    light[face] = 1.0
    if patch is not None:            # only a disk of that radius about the origin is lit
        light[np.hypot(positions[:, 0], positions[:, 1]) > patch] = 0.0
    if queries is None:
        queries, query_normals = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    else:
        queries, query_normals = queries
    gather = ComponentGather(positions, areas, light, sides, queries, {"sss1": lut}, ["sss1_front", "sss1_back"],
                             normals=normals, query_normals=query_normals, thickness=np.full(2 * n, d),
                             media={"sss1": (medium[0], medium[1], 1.0)}, slab_shapes=slab_shapes)
    for _ in gather.steps():
        pass
    return lut, gather


@pytest.mark.parametrize("medium, d", [(SKIN, 3.0), (MARBLE, 3.0), (SKIN, 1.0)])
def test_slab_shapes_keep_the_slabs_totals(medium, d):
    """The same totals as the semi-infinite shape's (f_R, f_T x the table's total on each face).
    Tolerance 4 %: the far table peaks opposite the entry point (over a quarter of the thickness),
    which the tree's expansions at their default bound resolve to 2-4 % (at error bound 0.05
    within 0.9 %, at 0 exact; the semi-infinite shape's test above holds 2 %)."""
    f_R, f_T = slab.slab_factors(medium[0], medium[1], 1.0, np.array([d]))
    lut, back = shaped_exitance(medium, d, "back", True)
    assert back.info["shape_classes"]["sss1"] == 1 and back.info["thin_fraction"]["sss1"] == 1.0
    assert np.allclose(back.results["sss1_back"][0], f_T[0] * lut.total, rtol=0.04, atol=1e-4), \
        (back.results["sss1_back"][0], f_T[0] * lut.total)
    lut, front = shaped_exitance(medium, d, "front", True)
    assert np.allclose(front.results["sss1_front"][0], f_R[0] * lut.total, rtol=0.04), \
        (front.results["sss1_front"][0], f_R[0] * lut.total)


def test_slab_shapes_spread_the_transmitted_light_as_the_monte_carlo():
    """One sample lit on the front of a 4 mm marble slab (10.5 mean free paths in green): the light
    coming out of the back spreads as in the finite-slab Monte Carlo (a pencil beam, multiple
    scattering: energy-weighted mean radius 2.98 mm), within 30 %: the tables are those of the
    thickness class's centre (4.76 mm for 4-5.66 mm: a slab that much thicker spreads its light
    wider) and the far table's peak is averaged over a quarter of that (docs/accuracy.md §6); the
    semi-infinite shape read at the 3D distance from the entry spreads it much wider (+77 %)."""
    from tests.reference.slab_mc import simulate_slab
    d = 4.0
    sigma_t = MARBLE[0][1] + MARBLE[1][1]
    edges = np.concatenate([[0.0], np.geomspace(0.02, 200.0, 60)])
    mc = simulate_slab(MARBLE[1][1] / sigma_t, d * sigma_t, n_photons=200_000, seed=3, edges=edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    energy = mc["td_multiple"] * np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    expected = float((energy * mid).sum() / energy.sum()) / sigma_t
    xs = np.linspace(0.0, 24.0, 97)
    queries = np.stack([xs, np.zeros_like(xs), np.full_like(xs, -d)], 1)
    query_normals = np.tile([0.0, 0.0, -1.0], (xs.size, 1))
    means = {}
    for shapes in (False, True):
        _lut, g = shaped_exitance(MARBLE, d, "front", shapes, spacing=0.25, half=30.0, patch=0.1,
                                  queries=(queries, query_normals))
        back = g.results["sss1_front"][:, 1].astype(np.float64)     # the front sample's light, out of the back
        means[shapes] = float(np.sum(xs * xs * back) / np.sum(xs * back))
    assert abs(means[True] / expected - 1.0) <= 0.30, (means, expected)
    assert abs(means[True] - expected) < 0.5 * abs(means[False] - expected), (means, expected)


def test_slab_shapes_weights_shared_in_a_cell_match_each_samples_own(monkeypatch):
    """Slab Shapes read the kernels' weights at one sample per cell (half the thickness class's lower
    edge, the same facing, normal and thickness bins: core.prepass_gather._representatives) and
    share them there. Against every sample's own weights: on plates so small that every sample is
    near a rim, lit from behind, within 3 % RMS and 1 % in total, from a tenth of the queries or
    fewer; on the flat ellipsoid (curved everywhere, 1.5-58 mm thick, its tips where the points
    opposite neighbours fan out), lit from above, within 1.5 % RMS on either side (measured 0.2-0.8 %;
    the tree's own error there 0.3-0.5 %, and 4 % before the normal and thickness bins)."""
    import core.prepass_gather as prepass_gather
    cell = prepass_gather.SHAPE_CELL

    def run(positions, normals, areas, thickness, light, sides, medium, size, components):
        monkeypatch.setattr(prepass_gather, "SHAPE_CELL", size)
        luts = {"sss1": profiles.bake_lut("qd", medium[0], medium[1], 1.0)}
        gather = ComponentGather(positions, areas, light, sides, positions, luts, components, normals=normals,
                                 query_normals=normals, thickness=thickness,
                                 media={"sss1": (medium[0], medium[1], 1.0)}, slab_shapes=True)
        for _ in gather.steps():
            pass
        return {c: gather.results[c].astype(np.float64) for c in components}, gather.info["shape_weight_queries"]

    for medium, d, half in ((SKIN, 2.0, 4.0), (MARBLE, 3.0, 6.0)):
        positions, normals, areas, sides, n = two_planes(d, 0.25, half)
        light = np.zeros((2 * n, 3))
        light[n:] = 1.0
        scene = (positions, normals, areas, np.full(2 * n, d), light, sides, medium)
        own, every = run(*scene, 1e-9, ["sss1_back"])
        shared, fewer = run(*scene, cell, ["sss1_back"])
        assert every == 2 * n and fewer * 10 <= every, (fewer, every)
        own, shared = own["sss1_back"], shared["sss1_back"]
        rms = np.sqrt(np.mean((shared - own) ** 2, axis=0)) / np.mean(own, axis=0)
        assert np.all(rms < 0.03), (d, rms)
        assert np.allclose(shared.sum(axis=0), own.sum(axis=0), rtol=0.01), (shared.sum(axis=0), own.sum(axis=0))
    positions, normals, areas, thickness = _ellipsoid(20000)
    light = np.maximum(normals @ np.array([0.3, 0.2, 0.93]), 0.0)[:, None] * np.array([1.0, 0.9, 0.8])
    sides = (normals[:, 2] < 0).astype(np.int8)
    for medium in (SKIN, MARBLE):
        scene = (positions, normals, areas, thickness, light, sides, medium)
        own, every = run(*scene, 1e-9, ["sss1_front", "sss1_back"])
        shared, fewer = run(*scene, cell, ["sss1_front", "sss1_back"])
        assert fewer * 2 < every, (fewer, every)
        for component in own:
            rms = np.sqrt(np.mean((shared[component] - own[component]) ** 2, axis=0)) / np.mean(own[component], axis=0)
            assert np.all(rms < 0.015), (component, rms)


def test_slab_shapes_ask_only_the_queries_within_reach(monkeypatch):
    """Each thickness class's gathers are asked only at the queries within its tables' reach of its
    points (ComponentGather._in_reach): the same exitance as asking every query, exactly, and a
    query beyond every table's reach gets 0 without being asked."""
    xs = np.linspace(-20.0, 20.0, 41)
    far_away = [[300.0, 0.0, 0.0], [0.0, -250.0, -1.0]]
    queries = np.concatenate([np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], 1), far_away])
    query_normals = np.tile([0.0, 0.0, 1.0], (len(queries), 1))
    asked = []
    original = ComponentGather._in_reach

    def spy(self, points, reach):
        mask = original(self, points, reach)
        asked.append(mask)
        return mask

    monkeypatch.setattr(ComponentGather, "_in_reach", spy)
    _lut, masked = shaped_exitance(SKIN, 2.0, "back", True, spacing=0.5, half=30.0, queries=(queries, query_normals))
    assert asked and all(not m[-2:].any() for m in asked) and all(m[:len(xs)].all() for m in asked)
    monkeypatch.setattr(ComponentGather, "_in_reach", lambda self, points, reach: np.ones(len(self.queries), bool))
    _lut, every = shaped_exitance(SKIN, 2.0, "back", True, spacing=0.5, half=30.0, queries=(queries, query_normals))
    for component in ("sss1_front", "sss1_back"):
        assert np.array_equal(masked.results[component], every.results[component])
        assert np.all(masked.results[component][-2:] == 0.0)
    assert np.all(masked.results["sss1_back"][:len(xs)] > 0)


@pytest.mark.parametrize("lit", ["front", "back"])
@pytest.mark.parametrize("table, slab_shapes", [("sss1_single", False), ("sss1", False), ("sss1", True)])
def test_a_thin_parts_transmitted_light_leaves_without_the_reflections_exit_shape(lit, table, slab_shapes):
    """Oblique Light's exit shapes (profiles.oblique.exit_shape, multiple_exit_shape) are a
    reflection's: the node group multiplies each table's result by its shape at render time, so the
    gather divides the share a thin part transmits by it at the camera's view (the render gives that
    share back as gathered) and leaves the reflected share as it is. A 1 mm skin slab lit from one
    side, the query on the front face seen at view cosine 0.5: lit from the front, the result is
    unchanged; from behind, divided — for single scattering (its own thin gather), for a diffusion
    table whose samples are all thin (the merged traversal) and with Slab Shapes (the far table's
    gather)."""
    lut = profiles.bake_lut("single" if table == "sss1_single" else "qd", SKIN[0], SKIN[1], 1.0)
    positions, normals, areas, sides, n = two_planes(1.0, 0.25, 10.0)
    light = np.zeros((2 * n, 3))
    light[(slice(None, n) if lit == "front" else slice(n, None))] = 1.0
    coefficients = np.array([[1.3, 1.2, 1.1], [-0.4, -0.3, -0.2], [0.0] * 3, [0.0] * 3, [0.0] * 3])
    component = "sss1_single" if table == "sss1_single" else "sss1_" + lit      # the lit side's samples
    results = []
    for shape in (None, ({table: coefficients}, np.array([0.5]))):
        gather = ComponentGather(positions, areas, light, sides, np.array([[0.0, 0.0, 0.0]]), {table: lut},
                                 [component], normals=normals, query_normals=np.array([[0.0, 0.0, 1.0]]),
                                 thickness=np.full(2 * n, 1.0), media={table: (SKIN[0], SKIN[1], 1.0, 0.0)},
                                 exit_shape=shape, slab_shapes=slab_shapes)
        for _ in gather.steps():
            pass
        results.append(gather.results[component][0])
    assert np.all(results[0] > 0)
    expected = results[0] if lit == "front" else results[0] / (coefficients[0] + 0.5 * coefficients[1])
    assert np.allclose(results[1], expected, rtol=1e-6, atol=1e-12), (results, expected)


def test_small_thickness_classes_join_their_neighbours():
    """Slab Shapes' classes: one with at least SHAPE_MIN_SHARE of the thin samples keeps its own
    tables; a smaller one takes those of the nearest such class within SHAPE_JOIN classes, the
    rest go in runs of neighbours of at most SHAPE_SPAN classes (the most populous one's tables);
    every group's class is one of its own, and the grouping never mixes two big classes."""
    from core.prepass_gather import SHAPE_JOIN, SHAPE_MIN_SHARE, SHAPE_SPAN, _grouped_classes
    rng = np.random.default_rng(5)
    for _ in range(50):
        classes = np.sort(rng.choice(np.arange(-10, 30), size=rng.integers(1, 20), replace=False))
        counts = rng.integers(1, 300, size=classes.size) ** rng.integers(1, 3)      # some classes far above the rest
        number = rng.permutation(np.repeat(classes, counts))
        group = _grouped_classes(number)
        big = set(classes[counts >= SHAPE_MIN_SHARE * counts.sum()])
        for k in classes:
            g = set(group[number == k])
            assert len(g) == 1, g            # a class is never split
            g = g.pop()
            if k in big:
                assert g == k
            elif any(abs(b - k) <= SHAPE_JOIN for b in big):       # joins the nearest big class
                assert g in big and abs(g - k) == min(abs(b - k) for b in big)
            else:                                                   # a run of small neighbours
                members = classes[[group[number == c][0] == g for c in classes]]
                assert g not in big and g in members
                assert members.max() - members.min() < SHAPE_SPAN
                assert not any(members.min() < b < members.max() for b in big)
