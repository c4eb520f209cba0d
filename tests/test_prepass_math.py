"""The prepass's bpy-free geometry: areas, front/back, density choice, energy scaling, edge response."""
import math

import numpy as np
import pytest

from core import prepass_math as pm
from core import uv_route
from reference import slab_exit_mc
from reference.metrics import trapezoid


def _grid(n, size=1.0):
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    positions = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    triangles = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            triangles += [(a, b, d), (a, d, c)]
    return positions, np.array(triangles)


def test_vertex_areas_sum_to_the_surface_and_degenerate_faces_carry_nothing():
    positions, triangles = _grid(5, 2.0)
    areas = pm.vertex_areas(positions, triangles)
    assert areas.sum() == pytest.approx(4.0)
    assert areas[0] < areas[6]                         # a corner has fewer triangles than the interior
    degenerate = np.array([[0, 0, 1], [0, 1, 2]])      # repeated index; collinear (a row of the grid)
    assert np.all(pm.vertex_areas(positions, degenerate) == 0)
    loose = np.vstack([positions, [[9.0, 9.0, 9.0]]])
    assert pm.vertex_areas(loose, triangles)[-1] == 0
    assert pm.vertex_areas(positions, np.zeros((0, 3), int)).sum() == 0
    assert pm.mean_edge_length(positions, np.zeros((0, 3), int)) == 0
    assert pm.sample_spacing(pm.vertex_areas(*_grid(11))) == pytest.approx(0.1, rel=0.1)
    assert pm.sample_spacing(np.zeros(3)) == 0


def test_areas_follow_scale_and_negative_scale_keeps_normals_outward():
    positions, triangles = _grid(3)
    matrix = np.diag([-2.0, 3.0, 1.0, 1.0])
    world = pm.transform_points(matrix, positions)
    assert pm.vertex_areas(world, triangles).sum() == pytest.approx(6.0)
    sphere_point = np.array([[1.0, 0.0, 0.0]])
    outward = pm.transform_normals(matrix, sphere_point)
    assert outward[0, 0] == pytest.approx(-1.0)        # mirrored point (-2, 0, 0), normal still outward
    assert np.all(pm.transform_normals(matrix, np.zeros((1, 3))) == 0)


def test_front_back_for_perspective_orthographic_and_no_camera():
    positions = np.array([[0.0, 0, 0], [0, 0, 0], [5.0, 0, 0]])
    normals = np.array([[0.0, 0, 1], [0, 0, -1], [-1.0, 0, 0]])
    persp = {"type": "PERSP", "location": (0, 0, 10), "forward": (0, 0, -1)}
    assert pm.classify_sides(positions, normals, persp).tolist() == [0, 1, 0]  # third faces the camera's x
    ortho = {"type": "ORTHO", "location": (0, 0, 10), "forward": (0, 0, -1)}
    assert pm.classify_sides(positions, normals, ortho).tolist() == [0, 1, 0]  # edge-on counts as front
    tilted = {"type": "ORTHO", "location": (0, 0, 10), "forward": (0.6, 0, -0.8)}
    assert pm.classify_sides(positions, normals, tilted).tolist() == [0, 1, 0]
    assert pm.classify_sides(positions, normals, None).tolist() == [0, 0, 0]


def test_density_is_fine_enough_for_the_mean_free_path_but_not_finer_than_a_pixel():
    assert pm.choose_spacing(1e-3, 0.0) == pytest.approx(1e-3 / pm.DEFAULT_SAMPLES_PER_MFP)
    assert pm.choose_spacing(1e-3, 3e-4) == pytest.approx(3e-4)          # camera cannot see finer
    assert pm.choose_spacing(1e-3, 1e-5) == pytest.approx(2.5e-4)        # mfp/4 is fine enough
    assert pm.choose_spacing(1e-3, 5e-3, "MANUAL", 10.0) == pytest.approx(1e-4)  # override wins
    with pytest.raises(ValueError, match="mfp_min"):
        pm.choose_spacing(0.0, 1.0)
    cam = {"type": "PERSP", "fov": math.radians(90), "resolution": 100}
    assert pm.pixel_footprint(cam, 5.0) == pytest.approx(0.1)
    assert pm.pixel_footprint({"type": "ORTHO", "ortho_scale": 2.0, "resolution": 200}, 99) == pytest.approx(0.01)
    assert pm.pixel_footprint(None, 5.0) == 0.0
    assert pm.nearest_distance_to_box((0, 0, 5), [(-1, -1, -1), (1, 1, 1)]) == pytest.approx(4.0)


def test_subdivision_steps_reach_the_spacing_within_the_budget():
    assert pm.subdivision_steps(1.0, 0.3, 100) == (2, False)           # 1 -> 0.5 -> 0.25
    assert pm.subdivision_steps(0.1, 0.3, 100) == (0, False)
    steps, capped = pm.subdivision_steps(1.0, 1e-3, 100, max_samples=10_000)
    assert steps == 3 and capped                                        # 100 * 4^3 = 6400 <= 10^4
    assert pm.subdivision_steps(0.0, 0.1, 100) == (0, False)


def test_energy_scale_never_lets_a_sample_give_out_more_than_the_total():
    weights = np.array([[0.5, 1.2, 0.0], [np.inf, 0.1, 0.3]])
    scale = pm.energy_scale(weights, [0.6, 0.6, 0.6])
    np.testing.assert_allclose(scale, [[1.0, 0.5, 1.0], [0.0, 1.0, 1.0]])
    assert np.all(np.isfinite(scale))
    lattice = np.full((2, 3), 0.9)            # quadrature: a flat interior gets 1/0.9, no more
    scale = pm.energy_scale(np.array([[0.54, 0.7, 0.1], [0.3, 0.6, 0.6]]), [0.6, 0.6, 0.6], lattice)
    np.testing.assert_allclose(scale, [[1 / 0.9, 0.6 / 0.7, 1 / 0.9], [1 / 0.9, 1.0, 1.0]])


class _ExpLUT:
    """A profile with total 1 and an exponential falloff, shaped like profiles.LUT."""

    def __init__(self, sigma):
        self.sigma, self.total, self.r_max = sigma, np.ones(1), 40.0 / sigma

    def __call__(self, r):
        return (self.sigma ** 2 / (2 * math.pi) * np.exp(-self.sigma * np.asarray(r)))[:, None]

    def energy_within(self, r):
        x = self.sigma * np.asarray(r)
        return (1 - (1 + x) * np.exp(-x))[:, None]


def test_lattice_factor_is_one_for_fine_and_coarse_samples_and_below_in_between():
    lut = _ExpLUT(1.0)
    assert pm.lattice_factor(lut, 0.01)[0] == pytest.approx(1.0, abs=1e-3)
    assert pm.lattice_factor(lut, 50.0)[0] == pytest.approx(1.0, abs=1e-3)
    assert pm.lattice_factor(lut, 2.0)[0] < 0.97
    f = pm.lattice_factors(lut, np.array([0.0, 0.5, 2.0, 2.0]))
    assert f[0, 0] == 1.0 and f[2, 0] == pytest.approx(pm.lattice_factor(lut, 2.0)[0], rel=1e-9)


def test_lattice_factor_through_the_gather_equals_the_point_rule():
    """The quarter lattice with multiplicities, through the brute-force gather (point near field),
    gives the same factor as the direct sum (what the prepass relies on to follow the gather)."""
    import inspect
    import profiles
    from profiles import gather as G
    lut = profiles.bake_lut("dipole", [2.0, 10.0, 40.0], [198.0, 190.0, 160.0], 1.3)
    kwargs = {"near_field": "point"} if "near_field" in inspect.signature(G.gather).parameters else {}
    through = lambda *args: G.gather(*args, method="brute", **kwargs)
    for h in (0.005, 0.02):
        np.testing.assert_allclose(pm.lattice_factor(lut, h, gather=through), pm.lattice_factor(lut, h), rtol=1e-9)


def test_sanitize_and_edge_response():
    out = pm.sanitize([np.nan, -1.0, np.inf, 0.5])
    assert out.dtype == np.float32 and np.all(np.isfinite(out)) and out[0] == 0 and out[1] == 0 and out[3] == 0.5
    sigma = 2.0
    rd = lambda r: (sigma ** 2 / (2 * math.pi) * np.exp(-sigma * r))[:, None]   # total 1, exponential

    values = pm.edge_response(rd, 40.0, [-100.0, 0.0, 100.0]).ravel()
    np.testing.assert_allclose(values, [0.0, 0.5, 1.0], atol=2e-3)
    left, right = pm.edge_response(rd, 40.0, [-0.3, 0.3]).ravel()
    assert left + right == pytest.approx(1.0, abs=2e-3)                 # symmetric about the edge


def test_uv_texels_cover_a_mapped_quad_once_at_the_texel_centres():
    uv = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], float)
    world = np.array([[[0, 0, 0], [2, 0, 0], [2, 2, 0]], [[0, 0, 0], [2, 2, 0], [0, 2, 0]]], float)
    assert uv_route.uv_image_size(uv, world, 0.25) == 16                    # 2 texels per sample spacing
    texels, points = uv_route.uv_texels(uv, world, 8)
    assert sorted(texels) == list(range(64))                            # every texel once
    row, column = np.divmod(texels, 8)
    np.testing.assert_allclose(points[:, 0], 2 * (column + 0.5) / 8)
    np.testing.assert_allclose(points[:, 1], 2 * (row + 0.5) / 8)      # row 0 = v near 0
    half = texels[column < 4]                                           # only the left half filled
    image = uv_route.uv_image(8, half, np.ones((len(half), 3)), dilate=2)
    assert image.shape == (8, 8, 4) and np.all(image[:, :6, :3] == 1) and np.all(image[:, 6:, :3] == 0)
    assert uv_route.uv_image_size(np.zeros((1, 3, 2)), world[:1], 0.25) is None


def test_signed_volume_tells_inward_normals_of_a_closed_mesh():
    corners = np.array([[x, y, z] for x in (0, 2) for y in (0, 3) for z in (0, 4)], float)
    # a box of 2 x 3 x 4 (corner index 4x + 2y + z) with every face wound counter-clockwise seen from
    # outside, e.g. the face x = 0 as 0 -> 1 -> 3 -> 2: (+z) x (+y) = -x
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    outward = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    assert pm.signed_volume(corners, outward) == pytest.approx(24.0)
    inward = outward[:, ::-1]
    assert pm.signed_volume(corners, inward) == pytest.approx(-24.0)
    assert pm.normals_point_inward(corners, inward) and not pm.normals_point_inward(corners, outward)
    sheet = outward[:2]                                   # one open face: never "inward"
    assert not pm.normals_point_inward(corners, sheet[:, ::-1])


def test_thin_exit_shape_keeps_the_exitance_and_is_lambertian_where_thick():
    """A thin part's exit (1 - T0^(1/mu)) / N(tau): N = 1 - 2 E3(tau) (E3 by its series,
    E3(x) = (e^-x (1 - x) + x^2 E1(x)) / 2, E1 = -gamma - ln x - sum (-x)^k / (k k!)); its
    cosine-weighted mean is 1 at every thickness (the gathered exitance is kept); 1/(2 mu) in the thin
    limit, 1 (Lambertian) where thick; 0 and 0 (a Lambertian exit) below the floor or with no far side."""
    def e1(x):
        return -np.euler_gamma - np.log(x) - sum((-x) ** k / (k * math.factorial(k)) for k in range(1, 60))

    for tau in (0.01, 0.3, 0.6, 1.0, 2.5):
        e3 = 0.5 * (np.exp(-tau) * (1.0 - tau) + tau * tau * e1(tau))
        assert pm.thin_exit_norm(tau) == pytest.approx(1.0 - 2.0 * e3, rel=1e-5)
        mu = np.linspace(0.0, 1.0, 400001)[1:]
        shape = -np.expm1(-tau / mu) / pm.thin_exit_norm(tau)
        assert 2.0 * trapezoid(shape * mu, mu) == pytest.approx(1.0, abs=1e-5)
    assert pm.thin_exit_norm(1e-5) == pytest.approx(2e-5, rel=1e-4)
    t0, norm = pm.thin_exit((200.0, 400.0, 5000.0), np.array([2e-3, 0.1, np.inf]))
    np.testing.assert_allclose(t0[0, :2], np.exp(-np.array([0.4, 0.8])))
    assert t0[0, 2] == 0.0 and norm[0, 2] == 0.0          # exp(-10): below the floor, opaque
    np.testing.assert_allclose((1.0 - t0[0, :2]) * (1.0 + norm[0, :2]),
                               -np.expm1(-np.array([0.4, 0.8])) / pm.thin_exit_norm(np.array([0.4, 0.8])))
    assert np.all(t0[1:] == 0.0) and np.all(norm[1:] == 0.0)   # 20 mean free paths and more, no far side


def _bin_average(shape, tau, edges):
    """A shape's radiance averaged over each bin of mu (weighted by mu dmu), as the Monte Carlo tallies it."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        mu = np.linspace(lo, hi, 2001)[1:]
        out.append(trapezoid(shape(tau, mu) * mu, mu) / (0.5 * (mu[-1] ** 2 - lo ** 2)))
    return np.array(out)


@pytest.mark.parametrize("tau", [0.6, 1.0, 2.3])
def test_the_thin_exit_against_a_slab_monte_carlo(tau):
    """The light a thin slab's multiple scattering sends back leaves as uniform emission through its
    depth does (the node group's thin exit, uniform_exit): against an independent Monte Carlo of the
    exit angles (tests/reference/slab_exit_mc.py, albedo 0.99, 1 M photons, bins of 0.1 in mu), for
    views from mu = 0.3 (70 degrees) to 1, within 4 % (the MC's own noise is under 1 %). (Where
    thick the reflected light leaves as from a half-space, the layer's own exit shape, which the
    node group multiplies it by; uniform emission's shape tends to 1 there.)"""
    edges, reflected, _transmitted = slab_exit_mc.exit_radiance(0.99, tau, n_photons=1_000_000, seed=3)
    views = edges[:-1] >= 0.3
    np.testing.assert_allclose(_bin_average(pm.uniform_exit, tau, edges)[views], reflected[views], rtol=0.04)
    mu = np.linspace(0.0, 1.0, 200001)[1:]
    assert 2.0 * trapezoid(pm.uniform_exit(tau, mu) * mu, mu) == pytest.approx(1.0, abs=1e-4)


def test_unique_by_a_sort_is_numpys_unique():
    rng = np.random.default_rng(11)
    for values in (rng.integers(0, 10 ** 12, 5000), rng.integers(0, 7, 300), np.array([], np.int64),
                   np.array([5]), rng.integers(-50, 50, (40, 3))):
        np.testing.assert_array_equal(pm.unique(values), np.unique(values))


def test_row_groups_are_numpys_unique_rows_inverse():
    """The same numbering as np.unique(axis=0)'s inverse: Slab Shapes' cells keep their representatives."""
    rng = np.random.default_rng(12)
    for keys in (rng.integers(-3, 3, (5000, 7)), rng.integers(-10 ** 12, 10 ** 12, (300, 2)),
                 np.repeat(rng.integers(0, 4, (50, 3)), 4, axis=0), np.zeros((1, 5), np.int64), np.zeros((0, 4), np.int64)):
        expected = np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)
        np.testing.assert_array_equal(pm.row_groups(keys), expected)


def test_the_lattice_grid_is_fixed_nodes_bracketing_the_spacings():
    """Mixed spacings: powers of 2^(1/8) around [lo, hi] (a slightly deformed mesh asks the same
    nodes); one spacing: that spacing exactly (a regular lattice keeps its exact factor)."""
    grid = pm.lattice_grid(0.3e-3, 1.7e-3)
    steps = np.log2(grid) * pm.LATTICE_NODES_PER_OCTAVE
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    np.testing.assert_allclose(np.diff(steps), 1.0, atol=1e-9)
    assert grid[0] <= 0.3e-3 < grid[1] and grid[-2] < 1.7e-3 <= grid[-1]
    np.testing.assert_array_equal(pm.lattice_grid(0.31e-3, 1.69e-3), grid)
    np.testing.assert_array_equal(pm.lattice_grid(0.5e-3, 0.5e-3), [0.5e-3])
