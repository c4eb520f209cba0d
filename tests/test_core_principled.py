"""core.principled: a Principled BSDF's values as S(wi)SS settings, without Blender."""
import math

import numpy as np
import pytest

from core import principled
from core import settings as validation
from profiles import preview_fit

VALUES = {"base_color": (0.8, 0.45, 0.35), "subsurface_weight": 0.8, "subsurface_radius": (1.0, 0.35, 0.2),
          "subsurface_scale": 0.005, "subsurface_ior": 1.4, "subsurface_anisotropy": 0.0,
          "subsurface_method": "RANDOM_WALK", "roughness": 0.45, "ior": 1.4, "specular_ior_level": 0.5,
          "specular_tint": (1.0, 1.0, 1.0), "coat_weight": 0.0, "coat_roughness": 0.03, "coat_ior": 1.5,
          "coat_tint": (1.0, 1.0, 1.0)}


def glossiness_to_roughness(g):          # the node group's mapping (swiss_sss_addon/nodes.py), written out
    return (2.0 / (max(1.0 - g, 1e-4) ** -3.5 + 1.0)) ** 0.25


@pytest.mark.parametrize("roughness", [0.0, 0.05, 0.2, 0.45, 0.7, 1.0])
def test_roughness_to_glossiness_inverts_the_groups_mapping(roughness):
    g = principled.roughness_to_glossiness(roughness)
    assert 0.0 <= g <= 1.0
    assert glossiness_to_roughness(g) == pytest.approx(roughness, abs=2e-3 if roughness < 0.1 else 1e-9)


def test_the_radius_conventions_of_each_method():
    radius, scale, base = (1.0, 0.5, 0.25), 0.004, np.array((0.8, 0.5, 0.05))
    length = np.array(radius) * scale
    # Random Walk: Radius x Scale is 4 pi x the mean free path before 5.3, the mean free path on 5.3
    for per_mfp in (4 * math.pi, 1.0):
        assert np.allclose(principled.mean_free_path("RANDOM_WALK", radius, scale, base, per_mfp), length / per_mfp)
        assert np.allclose(principled.mean_free_path("RANDOM_WALK_SKIN", radius, scale, base, per_mfp),
                           length / per_mfp)
    # Christensen-Burley: 4 pi x d on every version; l = d x s(A), s(A) = 1.9 - A + 3.5 (A - 0.8)^2
    s = 1.9 - base + 3.5 * (base - 0.8) ** 2
    assert np.allclose(principled.mean_free_path("BURLEY", radius, scale, base, 1.0), length / (4 * math.pi) * s)
    with pytest.raises(ValueError, match="subsurface method"):
        principled.mean_free_path("CUBIC", radius, scale, base, 1.0)


def test_the_settings_are_valid_and_carry_weights_colour_and_speculars():
    changes, notes = principled.settings_from_principled(VALUES, 1.0, "5.3")
    settings = validation.merged(validation.DEFAULTS, changes)
    assert validation.validate(settings) == [] and notes == []
    layer = settings["sss1"]
    assert layer["weight"] == layer["back_weight"] == pytest.approx(0.8)
    assert settings["diffuse_weight"] == pytest.approx(0.2) and settings["diffuse_color"] == pytest.approx(VALUES["base_color"])
    assert np.allclose(np.array(layer["scatter_radius"]) * layer["radius_scale"], np.array((1.0, 0.35, 0.2)) * 0.005)
    # Random Walk renders less than its Base Color: the layer's colour is what it renders
    rendered = preview_fit.rendered_reflectance(np.array(VALUES["base_color"]), 1.4, preview_fit.CYCLES_RW_REFLECTANCE["5.3"])
    assert np.allclose(layer["scatter_color"], rendered) and np.all(np.array(layer["scatter_color"]) < VALUES["base_color"])
    assert settings["specular1"]["weight"] == pytest.approx(1.0) and settings["specular2"]["weight"] == 0.0
    coated, _ = principled.settings_from_principled(dict(VALUES, coat_weight=0.3), 1.0, "5.3")
    assert coated["specular1"]["weight"] == pytest.approx(0.3) and coated["specular1"]["ior"] == pytest.approx(1.5)
    assert coated["specular2"]["weight"] == pytest.approx(1.0)


def test_what_cannot_be_kept_is_said():
    _changes, notes = principled.settings_from_principled(
        dict(VALUES, ior=3.0, specular_ior_level=0.9, subsurface_anisotropy=0.6), 1.0, "5.3")
    text = " ".join(notes)
    assert "IOR 3 is outside" in text and "Specular IOR Level 0.9" in text and "Anisotropy 0.6" in text
    changes, notes = principled.settings_from_principled(dict(VALUES, subsurface_scale=0.0), 1.0, "5.3")
    assert any("Radius × Scale is 0" in n for n in notes)
    assert validation.validate(validation.merged(validation.DEFAULTS, changes)) == []
