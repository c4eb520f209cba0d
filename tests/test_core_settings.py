"""The plain-data side of the material (core/): defaults, presets, validation and staleness hashes.

Plain Python, no Blender (tests/test_core_isolation.py imports core/ with bpy blocked).
"""
import numpy as np
import pytest

from core import medium, presets, state
from core import settings as validation


def test_defaults_are_valid():
    assert validation.validate(validation.DEFAULTS) == []


@pytest.mark.parametrize("key", sorted(presets.ARTIST))
def test_artist_presets_are_valid_in_any_unit(key):
    for metres_per_unit in (1.0, 0.01, 0.001):
        settings = presets.scale_lengths(presets.ARTIST[key]["settings"], metres_per_unit)
        assert validation.validate(validation.merged(validation.DEFAULTS, settings)) == [], key


def test_scale_lengths_converts_mm_to_scene_units():
    measured = {"x": {"sigma_a": (1.0, 2.0, 3.0), "sigma_s_prime": (10.0, 20.0, 30.0), "eta": 1.3, "unit": "mm"}}
    preset = presets.measured_presets(measured)["measured_x"]["settings"]
    in_metres = presets.scale_lengths(preset, 1.0)
    assert in_metres["sss1"]["sigma_a"] == pytest.approx((1000.0, 2000.0, 3000.0))
    skin = presets.scale_lengths(presets.ARTIST["skin"]["settings"], 1.0)
    assert skin["sss1"]["radius_scale"] == pytest.approx(0.5e-3)


def test_measured_presets_refuse_other_units():
    with pytest.raises(ValueError, match="unit"):
        presets.measured_presets({"x": {"sigma_a": (1, 1, 1), "sigma_s_prime": (1, 1, 1), "eta": 1.3, "unit": "cm"}})


def test_merged_rejects_unknown_and_misshapen_keys():
    with pytest.raises(ValueError, match="unknown setting 'nope'"):
        validation.merged(validation.DEFAULTS, {"sss1": {"nope": 1}})
    with pytest.raises(ValueError, match="must be a dict"):
        validation.merged(validation.DEFAULTS, {"sss1": 3})


def test_validation_messages_name_the_setting():
    settings = validation.merged(validation.DEFAULTS, {
        "sss2": {"enabled": True, "scatter_radius": (1.0, float("nan"), 1.0)},
        "specular2": {"glossiness": 1.5}, "sss3": {"enabled": True, "input_mode": "PHYSICAL",
                                                   "sigma_a": (0, 0, 0), "sigma_s_prime": (0, 1, 1)}})
    errors = " | ".join(validation.validate(settings))
    assert "sss2.scatter_radius" in errors and "specular2.glossiness" in errors
    assert "sss3: sigma_a + sigma_s_prime must be > 0" in errors


def test_disabled_layers_are_not_checked():
    settings = validation.merged(validation.DEFAULTS, {"sss2": {"enabled": False, "scatter_radius": (0, 0, 0)}})
    assert validation.validate(settings) == []


def test_only_profile_inputs_change_the_hash():
    base = validation.DEFAULTS
    digest = state.layer_hash(base, "sss1")
    for harmless in ({"sss1": {"weight": 0.3}}, {"specular1": {"glossiness": 0.1}}, {"diffuse_weight": 0.5},
                     {"sss1": {"sigma_a": (5.0, 5.0, 5.0)}}):  # physical values while in artist mode
        assert state.layer_hash(validation.merged(base, harmless), "sss1") == digest, harmless
    for relevant in ({"ior": 1.4}, {"lut_tolerance": 1e-4}, {"sss1": {"model": "DIPOLE"}},
                     {"sss1": {"scatter_color": (0.5, 0.8, 0.8)}}, {"sss1": {"radius_scale": 0.002}},
                     {"sss1": {"single_weight": 0.1}}, {"auto_tolerance": 0.2}):
        assert state.layer_hash(validation.merged(base, relevant), "sss1") != digest, relevant


def test_an_objects_prepass_hash_follows_its_materials_and_their_slots():
    skin = validation.DEFAULTS
    lips = validation.merged(skin, {"sss1": {"scatter_color": (0.8, 0.2, 0.2)}})
    off = validation.merged(skin, {"sss1": {"enabled": False}, "sss2": {"enabled": False},
                                   "sss3": {"enabled": False}})
    # one material: that material's own hash (the key objects had before several were allowed)
    assert state.object_prepass_hash([([0], skin)]) == state.prepass_hash(skin)
    both = state.object_prepass_hash([([0], skin), ([1], lips)])
    assert both not in (state.prepass_hash(skin), state.prepass_hash(lips))
    # the materials swapped between the slots: other faces hold other results
    assert state.object_prepass_hash([([0], lips), ([1], skin)]) != both
    assert state.object_prepass_hash([([0], skin), ([1, 2], lips)]) != both
    # a material with its SSS switched off is not computed: it does not count
    assert state.object_prepass_hash([([0], skin), ([1], off)]) == state.prepass_hash(skin)


def test_see_through_is_a_flag_of_the_group_and_the_prepass():
    """See-Through adds to the node group's structure (only with an SSS layer) and to the prepass's
    key (its results hold the transmittance), and refuses what is not a bool, naming the field."""
    on = validation.DEFAULTS                                       # on by default
    off = validation.merged(validation.DEFAULTS, {"see_through": False})
    assert on["see_through"] is True and validation.validate(on) == []
    assert validation.group_structure(on) == validation.components(on) + ("see_through",)
    assert validation.group_structure(off) == validation.components(off)
    no_sss = validation.merged(on, {"sss1": {"enabled": False}, "diffuse_weight": 0.5})
    assert "see_through" not in validation.group_structure(no_sss)
    assert state.prepass_hash(on) != state.prepass_hash(off)
    errors = validation.validate(validation.merged(validation.DEFAULTS, {"see_through": 1}))
    assert any("see_through must be True or False" in e for e in errors)


def test_densest_extinction_is_the_densest_layer_s_sigma_t():
    """sigma_t = sigma_a + sigma_s' / (1 - g) of physical input; per channel the densest of the needed
    layers; artist input through its own inversion (g = 0)."""
    physical = validation.merged(validation.DEFAULTS, {"sss1": {
        "input_mode": "PHYSICAL", "sigma_a": (20.0, 40.0, 80.0), "sigma_s_prime": (180.0, 360.0, 72.0),
        "g": (0.0, 0.5, 0.8)}})
    np.testing.assert_allclose(medium.densest_extinction(physical), (200.0, 760.0, 440.0))
    denser = validation.merged(physical, {"sss2": {
        "enabled": True, "input_mode": "PHYSICAL", "sigma_a": (1.0, 1.0, 1.0), "sigma_s_prime": (999.0, 99.0, 9.0)}})
    np.testing.assert_allclose(medium.densest_extinction(denser), (1000.0, 760.0, 440.0))
    artist = validation.DEFAULTS
    _model, sigma_a, sigma_s_prime = medium.layer_medium(artist, "sss1")[:3]
    np.testing.assert_allclose(medium.densest_extinction(artist), sigma_a + sigma_s_prime)


def test_a_prepass_made_with_another_methods_version_is_stale(monkeypatch):
    """The prepass key carries the version of each gather option's method that is on, and the
    gather's own: results made by an earlier Oblique Light, Thin Parts or gather method do not
    match a current prepass's key."""
    on = validation.merged(validation.DEFAULTS, {"oblique_light": True, "thin_parts": True})
    digest = state.prepass_hash(on)
    off = validation.merged(on, {"oblique_light": False})
    off_digest = state.prepass_hash(off)
    monkeypatch.setattr(state, "OBLIQUE_LIGHT_VERSION", state.OBLIQUE_LIGHT_VERSION - 1)
    assert state.prepass_hash(on) != digest
    assert state.prepass_hash(off) == off_digest        # an option that is off: its method does not count
    monkeypatch.undo()
    assert state.prepass_hash(on) == digest
    monkeypatch.setattr(state, "THIN_PARTS_VERSION", state.THIN_PARTS_VERSION - 1)
    assert state.prepass_hash(on) != digest
    monkeypatch.undo()
    monkeypatch.setattr(state, "GATHER_VERSION", state.GATHER_VERSION - 1)     # the gather's own: always counts
    assert state.prepass_hash(on) != digest and state.prepass_hash(off) != off_digest
