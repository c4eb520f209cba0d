"""Thin Parts (issue 15): each sample's local thickness by a ray inward, and a thin part that lets
through the light entering its far side, measured against the stored volumetric truth.

* The prepass measures the thickness of the ear-like plate (3 mm) and of a thick sphere (none
  within reach), and the setting is part of the results' key (switching it makes them stale).
* On the stored truth of the plate in the skin-like medium (tests/data/truth, Cycles volumetric
  path tracing of the same medium, tools/gen_truth_scenes.py) S(wi)SS with Thin Parts is within
  the issue's target for skin on thin parts (relative RMSE <= 17 %, the truth's own noise taken
  out) and in every channel within 15 % of the truth's mean; with the setting off it is not
  (the light that crosses the plate is missing: too dark).
The scene is rebuilt as tools/bench_accuracy.py does (its meshes split to 1 mm edges, its light
paths with diffuse bounces for the prepass's bake).
"""
import os

import bpy
import numpy as np
import pytest

import bench_accuracy as bench            # tools/ is on the path (conftest)
import gen_truth_scenes as truth

from .helpers import module

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "tests", "data", "truth")


def plate_scene(swiss_sss, medium, thin_parts):
    meta, mean, diff, alpha, _labels = bench.load_truth(os.path.join(DATA, "plate_{}.npz".format(medium)))
    scene = bench.swiss_scene(bpy, "plate", medium, meta)
    plate = next(o for o in scene.objects if o.type == 'MESH')
    bench.densify(bpy, plate, 1e-3)
    plate.data.materials.clear()
    material = module("api").setup_material(plate, settings=bench.swiss_settings(medium, "QD", thin_parts))
    return scene, plate, material, (mean, diff, alpha)


def test_the_prepass_measures_the_thickness_of_a_thin_part(swiss_sss):
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", True)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1, location=(0.0, 0.0, 0.3), segments=32, ring_count=16)
    sphere = bpy.context.active_object
    sphere.data.materials.append(material)
    module("api").bake_profiles(material)
    job = module("prepass").PrepassJob(bpy.context, samples=4, write_cache_files=False)
    job.run()
    items = {item.obj.name: item for item in job.items}
    flat = np.abs(items[plate.name].normals[:, 1]) > 0.99          # the two big faces, not the rims
    assert np.median(items[plate.name].thickness[flat]) == pytest.approx(3e-3, rel=1e-3)
    # 20 cm across: beyond the reach of skin's transmission (27 mm in red): thick everywhere
    assert np.all(np.isinf(items[sphere.name].thickness))
    assert items[plate.name].info["thin_fraction"]["sss1"] > 0.9
    assert "thin_fraction" not in items[sphere.name].info or not items[sphere.name].info["thin_fraction"]


def test_the_setting_is_part_of_the_results_key(swiss_sss):
    state = module("scene_state")
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", True)
    module("api").bake_profiles(material)
    module("api").bake_prepass(samples=4, write_cache_files=False)
    assert not state.results_not_current(bpy.context.scene)
    module("api").configure(material, {"thin_parts": False})
    assert plate.name in [name for name, _why in state.results_not_current(bpy.context.scene)]


def test_slab_shapes_reach_the_gather_and_the_results_key(swiss_sss):
    """Slab Shapes on: the prepass gathers the plate's thin samples in thickness classes (the plate
    is 3 mm everywhere but its rims); switching it off makes the results stale, and with Thin Parts
    off the setting does not count (nothing is thin)."""
    state = module("scene_state")
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", "slab")
    module("api").bake_profiles(material)
    job = module("prepass").PrepassJob(bpy.context, samples=4, write_cache_files=False)
    job.run()
    info = {item.obj.name: item for item in job.items}[plate.name].info
    assert 1 <= info["shape_classes"]["sss1"] <= 4 and info["thin_fraction"]["sss1"] > 0.9
    module("api").bake_prepass(samples=4, write_cache_files=False)
    assert not state.results_not_current(bpy.context.scene)
    module("api").configure(material, {"slab_shapes": False})
    assert plate.name in [name for name, _why in state.results_not_current(bpy.context.scene)]
    module("api").bake_prepass(samples=4, write_cache_files=False)
    module("api").configure(material, {"thin_parts": False})
    module("api").bake_prepass(samples=4, write_cache_files=False)
    module("api").configure(material, {"slab_shapes": True})
    assert not state.results_not_current(bpy.context.scene)


@pytest.mark.parametrize("thin_parts", [True, False])
def test_a_thin_skin_plate_against_the_volumetric_truth(swiss_sss, thin_parts):
    scene, plate, material, (mean, diff, alpha) = plate_scene(swiss_sss, "skin", thin_parts)
    module("api").bake_profiles(material)
    module("api").bake_prepass(samples=16, write_cache_files=False)
    image = truth.render_rgba(bpy, scene, seed=1)[..., :3].astype(np.float64)
    _rmse, clean, ratio = bench.errors(image, mean, diff, alpha > 0.5)
    if thin_parts:
        assert clean <= 0.17, (clean, ratio)
        assert np.all(np.abs(ratio - 1.0) <= 0.15), ratio
    else:
        assert clean > 0.17 and np.all(ratio[:2] < 0.85), (clean, ratio)


def test_auto_thin_parts_chooses_per_object(swiss_sss):
    """Auto Thin Parts on one material shared by the 3 mm plate and a 24 mm skin ball (thin for
    skin's red by reach, 27 mm, but transmitting ~1e-3 of it: predicted within the tolerance as
    thick): the plate gets Slab Shapes, the ball the semi-infinite gather, each recorded in the
    report; each object's results are those of its option set by hand (the same gather); the
    setting is part of the results' key."""
    state = module("scene_state")
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", "auto")
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.012, location=(0.0, 0.0, 0.3), segments=32, ring_count=16)
    ball = bpy.context.active_object
    ball.data.materials.append(material)
    module("api").bake_profiles(material)

    def results():
        job = module("prepass").PrepassJob(bpy.context, samples=4, write_cache_files=False)
        job.run()
        return {item.obj.name: item for item in job.items}

    auto = results()
    chosen = {name: item.info["thin_option"][material.name] for name, item in auto.items()}
    assert chosen[plate.name]["option"] == "slab_shapes" and chosen[plate.name]["thin_share"] > 0.9
    assert chosen[ball.name]["option"] == "off" and chosen[ball.name]["thin_share"] > 0.5, chosen
    assert np.isfinite(auto[ball.name].thickness).mean() > 0.9          # measured, thin by reach
    module("api").configure(material, {"thin_auto": False})
    slab_shapes = results()
    module("api").configure(material, {"thin_parts": False})
    thick = results()
    for name, by_hand in ((plate.name, slab_shapes), (ball.name, thick)):
        for component in auto[name].components:
            assert np.array_equal(auto[name].results[component], by_hand[name].results[component]), (name, component)
    # the ball's option differs from the material's by hand (Thin Parts with Slab Shapes)
    assert any(not np.array_equal(auto[ball.name].results[c], slab_shapes[ball.name].results[c])
               for c in auto[ball.name].components)
    # the part attributes (Thin Parts on): the plate transmits, the ball (18 mean free paths in red) not at all
    transmittance = module("prepass").PART_ATTRIBUTES[0]
    assert np.all(auto[ball.name].results[transmittance] == 0.0)
    assert np.median(auto[plate.name].results[transmittance][:, 0]) > 0.03
    module("api").configure(material, {"thin_parts": True, "thin_auto": True})
    module("api").bake_prepass(samples=4, write_cache_files=False)
    assert not state.results_not_current(bpy.context.scene)
    module("api").configure(material, {"thin_auto": False})
    assert plate.name in [name for name, _why in state.results_not_current(bpy.context.scene)]
