"""Cycles as volumetric ground truth (tools/gen_truth_scenes.py, issue 15): its medium, its slabs
against the finite-slab Monte Carlo (tests/reference/slab_mc.py), and the stored truth scenes.

* The medium: a pure absorber of density σa seen against an emitter of radiance 1: exp(-σa L).
* Slabs at η = 1 (no surface shader): under a uniform white world with a black backing the pixel
  at normal view is, by reciprocity, the slab's total reflectance for a normal beam; with an
  emitter behind, its total transmittance (diffuse + unscattered). Both against the Monte Carlo
  of the same albedo, optical thickness and g (isotropic and g = 0.8: the phase function's sign).
* The stored truth (tests/data/truth/*.npz) is complete and finite, and one scene rendered again
  here gives the stored mean within the two renders' noise; the stored slabs (slabs.npz: each
  medium's channels at 0.25-30 mean free paths) agree with the slab Monte Carlo.
Tolerances: 4 standard errors (the renders' from their seed pairs, the Monte Carlo's from its
photons); the absorber is deterministic up to float rounding (1e-4).
"""
import glob
import json
import math
import os

import bpy
import numpy as np
import pytest

import gen_truth_scenes as truth          # tools/ is on the path (conftest)
from tests.reference.slab_mc import simulate_slab

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "tests", "data", "truth")
SIGMA_T = 100.0        # 1/m: 1 cm mean free path


def test_the_medium_has_the_density_given_per_metre():
    for sigma_a, length in ((50.0, 0.02), (200.0, 0.005)):
        scene = truth.slab_scene(bpy, "absorber", length, 0.0, sigma_a, 0.0, size=8, samples=4)
        value = float(truth.render_rgba(bpy, scene)[..., 0].mean())
        assert abs(value - math.exp(-sigma_a * length)) <= 1e-4, (sigma_a, length, value)


@pytest.mark.parametrize("albedo, tau, g", [(0.9, 2.0, 0.0), (0.95, 2.0, 0.8)])
def test_cycles_slabs_match_the_slab_monte_carlo(albedo, tau, g):
    mc = simulate_slab(albedo, tau, g=g, n_photons=200_000)
    for kind, key, seeds in (("R", "R", (1, 2)), ("T", "T", (3, 4))):   # other seeds: independent checks
        scene = truth.slab_scene(bpy, kind, tau / SIGMA_T, albedo * SIGMA_T, (1.0 - albedo) * SIGMA_T, g,
                                 size=16, samples=128)
        value, se = truth.pair_mean(bpy, scene, seeds)
        tolerance = 4.0 * math.hypot(se, mc["se_" + key])
        assert abs(value - mc[key]) <= tolerance, (kind, value, se, mc[key], mc["se_" + key])


def test_the_stored_truth_is_complete_and_reproducible():
    paths = sorted(glob.glob(os.path.join(DATA, "*.npz")))
    expected = {"{}_{}.npz".format(s, m) for s in truth.SCENES for m in truth.MEDIA} | {"slabs.npz"}
    assert {os.path.basename(p) for p in paths} == expected
    for path in [p for p in paths if not p.endswith("slabs.npz")]:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            mask = data["alpha"] > 0.5
            assert mask.sum() > 20, path
            assert [list(v) if isinstance(v, (list, tuple)) else v for v in meta["media"]] == \
                [list(v) if isinstance(v, (list, tuple)) else v for v in truth.MEDIA[meta["medium"]]], path
            for c in "RGB":
                mean, diff = data["mean_" + c], data["diff_" + c]
                assert np.all(np.isfinite(mean)) and np.all(np.isfinite(diff)) and mean[mask].mean() > 0, (path, c)
    # One scene and channel rendered again (one seed) gives the stored mean over the object.
    with np.load(os.path.join(DATA, "plate_skin.npz")) as data:
        meta = json.loads(str(data["meta"]))
        mask = data["alpha"] > 0.5
        stored, diff = float(data["mean_R"][mask].mean()), data["diff_R"][mask]
    sigma_s, sigma_a, g = truth.MEDIA["skin"]
    scene = truth.geometry_scene(bpy, "plate", sigma_s[0], sigma_a[0], g, meta["size"], meta["samples"])
    fresh = truth.render_rgba(bpy, scene, seed=5)[..., 0][mask]
    one_render = float(np.std(diff)) / math.sqrt(2.0) / math.sqrt(mask.sum())   # σ of one render's mean
    tolerance = 4.0 * one_render * math.sqrt(1.0 + 0.5)                          # fresh (1) and stored (1/2)
    assert abs(float(fresh.mean()) - stored) <= tolerance, (fresh.mean(), stored, tolerance)


@pytest.mark.parametrize("medium, channel, tau", [("skin", 0, 1.0), ("translucent", 2, 0.5), ("marble", 1, 4.0)])
def test_the_stored_slabs_match_the_slab_monte_carlo(medium, channel, tau):
    with np.load(os.path.join(DATA, "slabs.npz")) as data:
        meta = json.loads(str(data["meta"]))
        index = meta["taus"].index(tau)
        stored = {k: float(data["{}_{}".format(medium, k)][channel, index]) for k in ("R", "se_R", "T", "se_T")}
    sigma_s, sigma_a, g = truth.MEDIA[medium]
    mc = simulate_slab(sigma_s[channel] / (sigma_s[channel] + sigma_a[channel]), tau, g=g, n_photons=100_000)
    for key in ("R", "T"):
        assert abs(stored[key] - mc[key]) <= 4.0 * math.hypot(stored["se_" + key], mc["se_" + key]), (key, stored, mc[key])


def test_the_head_is_one_closed_surface_with_thin_ears_and_its_stored_parts():
    """The head-like hold-out scene: a medium is only a medium inside a closed surface (every edge
    of the remeshed head between exactly two faces); its ears are thin plates (a ray along an
    ear's normal crosses 4 ± 1.5 mm of it: the ellipsoid's 4 mm, within the 1 mm voxels); the
    stored labels (which pixel sees the ears, the face) are what the scene gives again; and a
    face point, an ear point and a crown point get those labels."""
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree
    sigma_s, sigma_a, g = truth.MEDIA["skin"]
    with np.load(os.path.join(DATA, "head_skin.npz")) as data:
        meta, stored = json.loads(str(data["meta"])), data["labels"]
    scene = truth.geometry_scene(bpy, "head", sigma_s[0], sigma_a[0], g, meta["size"], meta["samples"])
    head = scene.objects["Head"]
    mesh = head.data
    loop_edges = np.empty(len(mesh.loops), np.int64)          # one face corner per face and edge
    mesh.loops.foreach_get("edge_index", loop_edges)
    faces_per_edge = np.bincount(loop_edges, minlength=len(mesh.edges))
    assert len(mesh.polygons) > 50_000 and np.all(faces_per_edge == 2), np.bincount(faces_per_edge)
    tree = BVHTree.FromObject(head, bpy.context.evaluated_depsgraph_get())
    centre, axes, yaw = truth.HEAD_PARTS["ear_l"]
    normal = Vector((math.cos(math.radians(yaw)), math.sin(math.radians(yaw)), 0.0))
    outside = Vector(centre) - 0.02 * normal            # the left ear's outer side is -x
    near = tree.ray_cast(outside, normal)[0]
    far = tree.ray_cast(near + 1e-5 * normal, normal)[0]
    assert near is not None and far is not None
    assert abs((far - near).length - 2 * axes[0]) <= 1.5 * truth.MM, (far - near).length
    assert np.array_equal(truth.head_labels(bpy, scene), stored)
    labels = dict(zip(("face", "ears", "rest"), truth.head_part([(0.0, -0.09, -0.03), tuple(near),
                                                                  (0.0, 0.0, 0.115)])))
    assert labels == {name: truth.HEAD_LABELS[name] for name in labels}, labels
