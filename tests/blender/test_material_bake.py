"""bake_profiles: packed float LUT images, only stale layers rebaked, save/reload/render."""
import importlib

import bpy
import numpy as np
import pytest

from .conftest import ADDON_MODULE
from .helpers import core, fresh_object, group_node, input_values, module, render_tiny


@pytest.fixture
def api(swiss_sss):
    return module("api")


def _lut_pixels(image):
    pixels = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(image.size[1], image.size[0], 4)


def _lit_scene():
    """The factory cube replaced by a sphere with our material, a sun and the default camera."""
    scene = bpy.context.scene
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    obj = fresh_object()
    obj.scale = (10.0, 10.0, 10.0)
    bpy.ops.object.light_add(type='SUN', location=(2.0, -2.0, 4.0))
    bpy.context.active_object.data.energy = 3.0
    return scene, obj


def test_bake_writes_packed_float_tables(api):
    material = api.setup_material(fresh_object(), preset="skin")
    result = api.bake_profiles(material)
    assert result == {"sss1": "baked", "sss1_single": "baked", "sss2": "baked", "sss3": "baked"}
    profiles = importlib.import_module(ADDON_MODULE + ".profiles")
    for key, prop in api.LUT_IMAGE_PROPERTY.items():
        image = getattr(material.swiss_sss, prop)
        assert image.name == "SwissSSS LUT {} {}".format(material.name, key)
        assert image.is_float and image.packed_file is not None
        assert image.colorspace_settings.name == 'Non-Color'
        assert image.size[1] == core("lut_codec").LUT_ROWS and image["r_max"] > 0
        pixels = _lut_pixels(image)
        assert np.all(np.isfinite(pixels)) and np.all(pixels >= 0)
        # Row 1 is the cumulative energy: non-decreasing, ending at the energy within r_max.
        assert np.all(np.diff(pixels[1, :, :3], axis=0) >= -1e-6)
        np.testing.assert_allclose(pixels[1, -1, :3], np.array(image["total"]) - np.array(image["energy_left_out"]),
                                   rtol=1e-3, atol=1e-6)
    assert profiles.MODELS  # the physics package the tables came from


def test_only_what_changed_is_rebaked(api):
    material = api.setup_material(fresh_object(), preset="skin")
    api.bake_profiles(material)
    assert set(api.bake_profiles(material).values()) == {"up to date"}
    material.swiss_sss.sss2.weight = 0.2       # a weight changes node values, not tables
    material.swiss_sss.specular1.glossiness = 0.1
    assert set(api.bake_profiles(material).values()) == {"up to date"}
    material.swiss_sss.sss2.scatter_color = (0.7, 0.3, 0.2)
    assert api.layer_state(material, "sss2") == "STALE"
    assert api.layer_state(material, "sss1") == "BAKED"
    assert api.bake_profiles(material) == {"sss1": "up to date", "sss1_single": "up to date",
                                           "sss2": "baked", "sss3": "up to date"}
    assert api.layer_state(material, "sss2") == "BAKED"
    assert set(api.bake_profiles(material, force=True).values()) == {"baked"}


def test_bake_sets_the_fitted_live_preview(api):
    compat = module("compat")
    material = api.setup_material(fresh_object(), preset="marble")
    assert api.preview_parameters(material, api.read_settings(material), "sss1")[2] == "fallback"
    api.bake_profiles(material)
    albedo, mfp, source = api.preview_parameters(material, api.read_settings(material), "sss1")
    assert source == "fit"
    image = material.swiss_sss.lut_sss1
    preview_fit = importlib.import_module(ADDON_MODULE + ".profiles.preview_fit")
    table = preview_fit.CYCLES_RW_REFLECTANCE[compat.RANDOM_WALK_TABLE]
    rendered = preview_fit.rendered_reflectance(albedo, material.swiss_sss.ior, table)
    np.testing.assert_allclose(rendered, np.minimum(image["total"], 0.89), atol=2e-3)
    values = input_values(group_node(material))
    np.testing.assert_allclose(values["SSS1 Preview Radius"], mfp * compat.RANDOM_WALK_RADIUS_PER_MFP, rtol=1e-4)  # input_values rounds to 7 digits
    assert max(image["preview_cdf_error"]) < 0.25


def test_bake_refuses_invalid_settings_and_changes_nothing(api):
    material = api.setup_material(fresh_object(), preset="marble")
    # Bypass the checked API the way a driver or a careless script could: RNA only clamps at 0.
    material.swiss_sss.sss1.radius_scale = 0.0
    with pytest.raises(api.SwissSSSError, match="radius_scale must be a length > 0"):
        api.bake_profiles(material)
    assert material.swiss_sss.lut_sss1 is None
    with bpy.context.temp_override(material=material, object=bpy.context.active_object):
        with pytest.raises(RuntimeError, match="radius_scale"):
            bpy.ops.swiss_sss.bake_profiles()


def test_operator_bakes(api):
    obj = fresh_object()
    material = api.setup_material(obj, preset="ketchup")
    with bpy.context.temp_override(material=material, object=obj):
        assert bpy.ops.swiss_sss.bake_profiles() == {'FINISHED'}
    assert material.swiss_sss.lut_sss1 is not None


def test_save_reload_and_render(api, tmp_path):
    scene, obj = _lit_scene()
    material = api.setup_material(obj, preset="skin")
    api.bake_profiles(material)
    before = {key: _lut_pixels(getattr(material.swiss_sss, prop)).copy()
              for key, prop in api.LUT_IMAGE_PROPERTY.items()}
    name = material.name
    path = str(tmp_path / "swiss.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    material = bpy.data.materials[name]
    for key, prop in api.LUT_IMAGE_PROPERTY.items():
        image = getattr(material.swiss_sss, prop)
        assert image is not None and image.packed_file is not None, key
        np.testing.assert_allclose(_lut_pixels(image), before[key], rtol=1e-6, err_msg=key)
        assert api.layer_state(material, key if key != "sss1_single" else "sss1") == "BAKED"
    assert set(api.bake_profiles(material).values()) == {"up to date"}
    bpy.context.scene.swiss_sss.plain_renders = 'OFF'    # no prepass: the live preview renders
    pixels = render_tiny(bpy.context.scene)
    assert np.all(np.isfinite(pixels)) and np.all(pixels >= 0)
    assert pixels[..., :3].max() > 0.01  # the live preview (no prepass yet) renders the lit sphere


def test_render_without_prepass_and_with_prepass_flag_is_finite(api):
    """Black SSS rather than failure: a prepass flag without results gives finite, dark SSS."""
    scene, obj = _lit_scene()
    material = api.setup_material(obj, preset="marble")
    api.configure(material, {"specular1": {"weight": 0.0}})
    scene.swiss_sss.plain_renders = 'OFF'                # rendered as they are, no prepass run
    preview = render_tiny(scene)
    flag = obj.data.attributes.new(module("nodes").PREPASS_FLAG, 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(len(flag.data), np.float32))
    exact = render_tiny(scene)
    for pixels in (preview, exact):
        assert np.all(np.isfinite(pixels)) and np.all(pixels >= 0)
    centre = slice(12, 20)
    assert preview[centre, centre, :3].mean() > 4 * exact[centre, centre, :3].mean()


def test_single_scattering_uses_the_physical_anisotropy(api):
    obj = fresh_object()
    material = api.setup_material(obj, preset="measured_skin1", settings={"sss1": {"single_weight": 0.2}})
    api.bake_profiles(material)
    isotropic = np.array(material.swiss_sss.lut_sss1_single["total"])
    material.swiss_sss.sss1.g = (0.8, 0.8, 0.8)
    assert api.layer_state(material, "sss1") == "STALE"
    assert api.bake_profiles(material)["sss1_single"] == "baked"
    forward = np.array(material.swiss_sss.lut_sss1_single["total"])
    assert np.all(forward < isotropic)  # forward scattering sends less light straight back


def test_auto_model_is_chosen_at_bake_time(api):
    profiles = importlib.import_module(ADDON_MODULE + ".profiles")
    material = api.setup_material(fresh_object(), preset="measured_marble")
    assert material.swiss_sss.sss1.model == 'AUTO'
    api.bake_profiles(material)
    skin = api.read_settings(material)["sss1"]
    expected = profiles.choose_model(np.array(skin["sigma_a"]), np.array(skin["sigma_s_prime"]),
                                     material.swiss_sss.ior, tolerance=material.swiss_sss.auto_tolerance)[0]
    assert material.swiss_sss.lut_sss1["model"] == expected
    material.swiss_sss.auto_tolerance = 0.001  # nothing is that good: the most accurate model
    assert api.layer_state(material, "sss1") == "STALE"
    api.bake_profiles(material)
    assert material.swiss_sss.lut_sss1["model"] == "qd"


def test_auto_with_artist_input_reproduces_the_colour(api):
    material = api.setup_material(fresh_object(), preset="marble")
    api.bake_profiles(material)
    np.testing.assert_allclose(material.swiss_sss.lut_sss1["total"], material.swiss_sss.sss1.scatter_color,
                               rtol=2e-3)


def test_rebake_with_another_table_size_replaces_the_image(api):
    material = api.setup_material(fresh_object(), preset="marble")
    api.bake_profiles(material)
    width = material.swiss_sss.lut_sss1.size[0]
    material.swiss_sss.lut_tolerance = 1e-5  # a tighter tolerance needs a longer table
    api.bake_profiles(material)
    image = material.swiss_sss.lut_sss1
    assert image.size[0] != width and image.name == api.lut_image_name(material, "sss1")
    assert sum(i.name.startswith("SwissSSS LUT") for i in bpy.data.images) == 1
    assert np.all(np.isfinite(_lut_pixels(image)))


def test_opening_a_file_brings_old_groups_and_values_up_to_date(api, tmp_path):
    nodes = module("nodes")
    material = api.setup_material(fresh_object(), preset="marble")
    api.bake_profiles(material)
    name = material.name
    wanted = input_values(group_node(material))["SSS1 Preview Radius"]
    group = group_node(material).node_tree
    group[nodes.VERSION_KEY] = 0                          # as if saved by an older extension
    next(s for s in group_node(material).inputs if s.name == "SSS1 Preview Radius").default_value = (9, 9, 9)
    path = str(tmp_path / "old.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    material = bpy.data.materials[name]
    assert group_node(material).node_tree[nodes.VERSION_KEY] == nodes.GROUP_VERSION
    assert input_values(group_node(material))["SSS1 Preview Radius"] == pytest.approx(wanted)
