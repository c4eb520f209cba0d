"""The prepass results know when the light they saw changed: each change below turns a fresh
prepass stale (panel state, plain renders, the EXR cache key), and undoing it makes the results
current again; a scene that did not change never reads as stale (the prepass's temporary copies,
material swaps and hidden originals leave no trace in the fingerprint)."""
import bpy
import pytest

from .helpers import add_camera, add_slab, add_sun, empty_scene, module, swiss


def lit_scene():
    """A slab with S(wi)SS under a sun, a cube above it that shadows it, a camera; nodes for the
    sun and the world (their shaders are part of the light)."""
    scene = empty_scene(world=True)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.use_nodes = True
    add_camera(location=(0.0, 0.0, 2.0))
    sun = add_sun()
    sun.data.use_nodes = True
    slab = add_slab(0.3, 8)
    slab.shape_key_add(name="Basis")
    bump = slab.shape_key_add(name="Bump")
    bump.data[0].co.z += 0.02
    bump.value = 0.0                            # a new key starts at 1.0 (measured on 5.3.1)
    slab.modifiers.new("Displace", 'DISPLACE').strength = 0.0
    swiss(slab, "DIPOLE")
    bpy.ops.mesh.primitive_cube_add(size=0.05, location=(0.0, 0.0, 0.2))
    caster = bpy.context.active_object
    caster.name = "Caster"
    caster.shape_key_add(name="Basis")
    squash = caster.shape_key_add(name="Squash")
    squash.data[0].co.x += 0.01
    squash.value = 0.0
    bpy.context.view_layer.update()
    return scene, slab, caster, sun


def _set(path_owner, name, value):
    old = getattr(path_owner, name)
    old = old.copy() if hasattr(old, "copy") else old           # a Vector is a live view: keep its value
    setattr(path_owner, name, value)
    return lambda: setattr(path_owner, name, old)


def _input(node, name, value):
    socket = node.inputs[name]
    old = socket.default_value
    socket.default_value = value
    return lambda: setattr(socket, "default_value", old)


CHANGES = {
    "shape key of the object (same vertex count)":
        lambda s, slab, caster, sun: _set(slab.data.shape_keys.key_blocks["Bump"], "value", 1.0),
    "modifier setting of the object (same vertex count)":
        lambda s, slab, caster, sun: _set(slab.modifiers["Displace"], "strength", 0.05),
    "shadow caster moved": lambda s, slab, caster, sun: _set(caster, "location", (0.05, 0.0, 0.2)),
    "shadow caster deformed": lambda s, slab, caster, sun: _set(caster.data.shape_keys.key_blocks["Squash"],
                                                                "value", 1.0),
    "shadow caster hidden from rendering": lambda s, slab, caster, sun: _set(caster, "hide_render", True),
    "light's node tree": lambda s, slab, caster, sun: _input(sun.data.node_tree.nodes["Emission"], "Strength", 3.0),
    "world's node tree": lambda s, slab, caster, sun: _input(s.world.node_tree.nodes["Background"], "Strength", 0.2),
    "collection of the light excluded": None,          # set up in the test (needs a collection)
}


@pytest.mark.parametrize("change", sorted(CHANGES))
def test_a_change_of_the_light_makes_the_results_stale_and_undoing_it_current(swiss_sss, change):
    api = module("api")
    scene, slab, caster, sun = lit_scene()
    if change == "collection of the light excluded":
        collection = bpy.data.collections.new("Lights")
        scene.collection.children.link(collection)
        for owner in list(sun.users_collection):
            owner.objects.unlink(sun)
        collection.objects.link(sun)
        layer = bpy.context.view_layer.layer_collection.children[collection.name]
        undo_factory = lambda: _set(layer, "exclude", True)   # noqa: E731
    else:
        undo_factory = lambda: CHANGES[change](scene, slab, caster, sun)   # noqa: E731
    bpy.context.view_layer.update()
    api.bake_prepass(samples=1, write_cache_files=False)
    material = slab.material_slots[0].material
    assert api.results_not_current(scene) == [] and api.prepass_state(material, scene=scene) == "DONE"
    undo = undo_factory()
    bpy.context.view_layer.update()
    stale = api.results_not_current(scene)
    assert [name for name, _ in stale] == [slab.name], (change, stale)
    assert api.prepass_state(material, scene=scene) == "STALE"
    undo()
    bpy.context.view_layer.update()
    assert api.results_not_current(scene) == [], change


def test_the_cache_is_not_reused_after_a_shadow_caster_moved(swiss_sss, tmp_path):
    api = module("api")
    scene, slab, caster, sun = lit_scene()
    api.bake_prepass(samples=1, cache_dir=str(tmp_path))
    again = api.bake_prepass(samples=1, cache_dir=str(tmp_path), use_cache=True)
    assert again["objects"][slab.name].get("from_cache")                       # nothing changed: reused
    caster.location.x += 0.05
    bpy.context.view_layer.update()
    moved = api.bake_prepass(samples=1, cache_dir=str(tmp_path), use_cache=True)
    assert not moved["objects"][slab.name].get("from_cache")


def test_the_panel_computes_the_scene_part_again_only_after_a_change(swiss_sss, monkeypatch):
    """The panel draws often; a large scene's digest takes tens of milliseconds
    (tools/bench_fingerprint.py). Its state comes from a digest computed again after a depsgraph
    update, and still turns stale when the light changes."""
    api, scene_state = module("api"), module("scene_state")
    scene, slab, caster, sun = lit_scene()
    api.bake_prepass(samples=1, write_cache_files=False)
    material = slab.material_slots[0].material
    calls = []
    real = scene_state.scene_digest
    monkeypatch.setattr(scene_state, "scene_digest", lambda *a, **k: calls.append(1) or real(*a, **k))
    bpy.context.view_layer.update()
    assert api.prepass_details(material, scene=scene, panel=True)[0] == "DONE"
    for _ in range(5):                                                  # redraws without a change
        assert api.prepass_details(material, scene=scene, panel=True)[0] == "DONE"
    assert len(calls) == 1
    sun.data.energy *= 2.0
    bpy.context.view_layer.update()                                     # depsgraph_update_post
    assert api.prepass_details(material, scene=scene, panel=True)[0] == "STALE"
    assert len(calls) == 2


def test_an_object_whose_modifiers_change_its_topology_is_current_after_its_prepass(swiss_sss):
    """The prepass adds its transfer modifier to such an object; the results are still current
    (the fingerprint is taken before, and the modifier moves no vertex)."""
    api = module("api")
    scene, slab, caster, sun = lit_scene()
    slab.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    bpy.context.view_layer.update()
    report = api.bake_prepass(samples=1, write_cache_files=False)
    assert report["objects"][slab.name]["route"] != "vertex"
    assert slab.modifiers[-1].name == module("prepass_transfer").MODIFIER_NAME
    bpy.context.view_layer.update()
    assert api.results_not_current(scene) == []
