"""What a prepass computes from the geometry and the tables alone (the energy cap's and Slab
Shapes' kernel weights, the quadrature factors, Thin Parts' thickness) is kept for the next
prepass (core.prepass_gather.GatherCache), by a digest of its inputs: a static object's next
frame gives the same bits without that work; a changed table or a deformed mesh computes it
again and gives what a prepass without anything kept gives (a deformed mesh's thickness rays cast
against the kept hierarchy refit, profiles.raycast.Hierarchy).
"""
import bpy
import numpy as np

from .helpers import module
from .test_thin_parts import plate_scene


def _run(samples=4):
    job = module("prepass").PrepassJob(bpy.context, samples=samples, write_cache_files=False)
    job.run()
    item = job.items[0]
    return {name: np.array(values) for name, values in item.results.items()}, dict(item.info)


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_a_static_objects_next_prepass_reuses_the_geometry_work_bit_for_bit(swiss_sss):
    prepass, api = module("prepass"), module("api")
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", "slab")
    api.bake_profiles(material)
    prepass.clear_caches()
    first, info = _run()
    assert "energy_weights_s" in info and info["thin_fraction"]["sss1"] > 0.5
    again, info = _run()
    assert "energy_weights_s" not in info            # the kernel weights came from the cache
    _assert_same(first, again)
    # the light changed: the geometry's work is reused, the results are a fresh prepass's
    light = next(o for o in scene.objects if o.type == 'LIGHT')
    light.data.energy *= 2.0
    brighter, info = _run()
    assert "energy_weights_s" not in info
    assert np.mean(brighter["sss1_front"]) > 1.5 * np.mean(first["sss1_front"])
    prepass.clear_caches()
    _assert_same(brighter, _run()[0])


def test_a_changed_table_or_a_deformed_mesh_computes_again_and_matches_a_fresh_prepass(swiss_sss):
    prepass, api = module("prepass"), module("api")
    scene, plate, material, _truth = plate_scene(swiss_sss, "skin", "slab")
    api.bake_profiles(material)
    prepass.clear_caches()
    _run()
    sigma_s_prime = api.read_settings(material)["sss1"]["sigma_s_prime"]
    api.configure(material, {"sss1": {"sigma_s_prime": tuple(0.5 * v for v in sigma_s_prime)}})
    api.bake_profiles(material)
    changed, info = _run()
    assert "energy_weights_s" in info
    prepass.clear_caches()
    fresh, _info = _run()
    _assert_same(changed, fresh)
    # a deformed mesh (one vertex moved 0.1 mm): its geometry is new
    plate.data.vertices[0].co.z += 1e-4
    plate.data.update()
    deformed, info = _run()
    assert "energy_weights_s" in info
    assert info["ray_hierarchy_refit"] is True       # Thin Parts' rays: the kept hierarchy refit
    prepass.clear_caches()
    fresh, info = _run()
    assert info["ray_hierarchy_refit"] is False
    _assert_same(deformed, fresh)
