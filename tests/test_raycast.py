"""profiles.raycast: the local thickness rays (a BVH in numba, a brute force without), on meshes
whose answers are known: a box, a cube through its vertices, a symmetric sphere through its
antipodal vertices, an open plane, and a random triangle soup against the brute force."""
import numpy as np
import pytest

from profiles import raycast


def box(size):
    sx, sy, sz = (0.5 * s for s in size)
    v = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(tris)


def uv_sphere(nu=64, nv=32, radius=1.0):
    th = np.linspace(0.0, np.pi, nv)
    ph = np.linspace(0.0, 2.0 * np.pi, nu, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = radius * np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    tris = []
    for i in range(nv - 1):
        for j in range(nu):
            a, b, c, d = i * nu + j, i * nu + (j + 1) % nu, (i + 1) * nu + j, (i + 1) * nu + (j + 1) % nu
            tris += [(a, c, b), (b, c, d)]
    return v, np.array(tris)


def test_a_box_is_as_thick_as_it_is_along_each_axis():
    v, tris = box((2.0, 1.0, 3.0))
    points = np.array([[1.0, 0.1, 0.2], [-1.0, -0.2, 0.3], [0.3, 0.5, -0.4], [0.2, 0.1, 1.5], [0.1, -0.3, -1.5]])
    normals = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]], float)
    d = raycast.inward_thickness(points, normals, v, tris, 10.0, 1e-6)
    assert np.allclose(d, [2.0, 2.0, 1.0, 3.0, 3.0], atol=1e-9)


def test_a_ray_through_a_shared_vertex_hits():
    """From a cube's corner along its averaged normal the ray meets the opposite corner, which six
    triangles share: a ray through a shared vertex or edge must not slip between them."""
    v, tris = box((2.0, 2.0, 2.0))
    corner = v[7:8]
    normal = corner / np.linalg.norm(corner)
    d = raycast.inward_thickness(corner, normal, v, tris, 10.0, 1e-6)
    assert abs(d[0] - 2.0 * np.sqrt(3.0)) < 1e-6


def test_a_symmetric_sphere_is_its_diameter_through_every_vertex():
    v, tris = uv_sphere()
    normals = v / np.linalg.norm(v, axis=1, keepdims=True)
    d = raycast.inward_thickness(v, normals, v, tris, 5.0, 1e-7)
    assert np.all(np.abs(d - 2.0) < 1e-6), (np.min(d), np.max(d))


def test_open_meshes_and_reach_give_no_thickness():
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    d = raycast.inward_thickness(np.array([[0.2, 0.1, 0.0]]), np.array([[0.0, 0.0, 1.0]]), v, tris, 10.0, 1e-6)
    assert np.isinf(d[0])
    bv, btris = box((2.0, 1.0, 3.0))
    d = raycast.inward_thickness(np.array([[0.2, 0.1, 1.5]]), np.array([[0.0, 0.0, 1.0]]), bv, btris, 2.5, 1e-6)
    assert np.isinf(d[0])                        # 3 > reach
    assert raycast.first_hits(np.zeros((0, 3)), np.zeros((0, 3)), bv, btris, 1.0).shape == (0,)


def test_the_bvh_equals_the_brute_force(monkeypatch):
    rng = np.random.default_rng(3)
    centres = rng.uniform(-1, 1, (300, 3))
    v = (centres[:, None, :] + rng.normal(0, 0.15, (300, 3, 3))).reshape(-1, 3)
    tris = np.arange(len(v)).reshape(-1, 3)
    origins = rng.uniform(-1.2, 1.2, (500, 3))
    directions = rng.normal(size=(500, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    fast = raycast.first_hits(origins, directions, v, tris, 3.0)
    monkeypatch.setattr(raycast, "HAVE_NUMBA", False)
    slow = raycast.first_hits(origins, directions, v, tris, 3.0)
    assert np.array_equal(np.isinf(fast), np.isinf(slow))
    hit = np.isfinite(fast)
    assert hit.sum() > 100 and np.allclose(fast[hit], slow[hit], rtol=1e-12, atol=1e-12)


def test_bad_rays_are_refused():
    v, tris = box((1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="directions"):
        raycast.first_hits(np.zeros((2, 3)), np.zeros((3, 3)), v, tris, 1.0)


def _blobs(seed, count=300):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1, 1, (count, 3))
    v = (centres[:, None, :] + rng.normal(0, 0.15, (count, 3, 3))).reshape(-1, 3)
    return rng, v, np.arange(len(v)).reshape(-1, 3)


@pytest.mark.skipif(not raycast.HAVE_NUMBA, reason="the hierarchy is numba's (without it every cast is the brute force)")
def test_a_refit_hierarchy_finds_what_a_new_one_finds():
    # a deforming mesh's next frame: the same triangles moved; the refit tree's first hits are the
    # exact ones (the brute force's), and a move that loosens the boxes too much builds anew
    rng, v, tris = _blobs(5)
    built = raycast.Hierarchy(v, tris)
    assert not built.refitted and built.split is not None
    moved = v + 0.05 * np.sin(3.0 * v[:, [1, 2, 0]])                # a smooth deformation
    refit = raycast.Hierarchy(moved, tris, split=built.split)
    assert refit.refitted and refit.split is built.split
    origins = rng.uniform(-1.2, 1.2, (500, 3))
    directions = rng.normal(size=(500, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    fast = refit.first_hits(origins, directions, 3.0)
    slow = raycast._cast_numpy(origins, directions, 3.0, 0.0, moved, tris)
    assert np.array_equal(np.isinf(fast), np.isinf(slow))
    hit = np.isfinite(fast)
    assert hit.sum() > 100 and np.allclose(fast[hit], slow[hit], rtol=1e-12, atol=1e-12)
    assert np.array_equal(fast, raycast.Hierarchy(moved, tris).first_hits(origins, directions, 3.0))
    # every triangle swapped with a far one: the old split's boxes would span the mesh
    shuffled = moved.reshape(-1, 3, 3)[rng.permutation(len(tris))].reshape(-1, 3)
    again = raycast.Hierarchy(shuffled, tris, split=built.split)
    assert not again.refitted and again.split is not built.split
    slow = raycast._cast_numpy(origins, directions, 3.0, 0.0, shuffled, tris)
    fast = again.first_hits(origins, directions, 3.0)
    assert np.array_equal(np.isinf(fast), np.isinf(slow)) and np.allclose(fast[np.isfinite(fast)], slow[np.isfinite(slow)])


@pytest.mark.skipif(not raycast.HAVE_NUMBA, reason="the hierarchy is numba's (without it every cast is the brute force)")
def test_a_refit_needs_the_same_triangles():
    _rng, v, tris = _blobs(6, 20)
    built = raycast.Hierarchy(v, tris)
    with pytest.raises(ValueError, match="split: made for 20 triangles, the mesh has 19"):
        raycast.Hierarchy(v[:-3], tris[:-1], split=built.split)
