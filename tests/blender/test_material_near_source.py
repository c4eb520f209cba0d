"""The near-source correction setting: used for QD on the basic layer with single scattering only."""
import importlib

import numpy as np
import pytest

from .conftest import ADDON_MODULE
from .helpers import fresh_object, module

LAYER = {"model": "QD", "input_mode": "PHYSICAL", "sigma_a": (0.03, 0.17, 0.48),
         "sigma_s_prime": (0.74, 0.88, 1.01), "g": (0.0, 0.0, 0.0)}


@pytest.fixture
def api(swiss_sss):
    return module("api")


def _material(api, single_weight, near_source=True):
    return api.setup_material(fresh_object(), settings={
        "near_source": near_source, "sss1": dict(LAYER, single_weight=single_weight),
        "sss2": dict(LAYER, enabled=True), "sss3": {"enabled": False}})


def test_basic_layer_with_single_scattering_uses_the_correction(api):
    profiles = importlib.import_module(ADDON_MODULE + ".profiles")
    material = _material(api, single_weight=1.0)
    api.bake_profiles(material)
    lut1, lut2 = material.swiss_sss.lut_sss1, material.swiss_sss.lut_sss2
    assert lut1["near_source"] is True or lut1["near_source"] == 1
    assert not lut2["near_source"]                    # no single scattering to pair with on layer 2
    assert lut1["near_source_fit"] == "total"          # physical input: the fit that gets the total right
    expected = profiles.rd_total("qd", np.array(LAYER["sigma_a"]), np.array(LAYER["sigma_s_prime"]), 1.3,
                                 near_source="total")
    np.testing.assert_allclose(lut1["total"], expected, rtol=1e-6)
    plain = profiles.rd_total("qd", np.array(LAYER["sigma_a"]), np.array(LAYER["sigma_s_prime"]), 1.3)
    np.testing.assert_allclose(lut2["total"], plain, rtol=1e-6)


def test_switching_it_off_makes_only_the_basic_layer_stale(api):
    material = _material(api, single_weight=1.0)
    api.bake_profiles(material)
    material.swiss_sss.near_source = False
    assert api.layer_state(material, "sss1") == "STALE"
    assert api.layer_state(material, "sss2") == "BAKED"
    assert api.bake_profiles(material)["sss2"] == "up to date"
    assert not material.swiss_sss.lut_sss1["near_source"]


def test_without_single_scattering_no_correction(api):
    material = _material(api, single_weight=0.0)
    api.bake_profiles(material)
    assert not material.swiss_sss.lut_sss1["near_source"]


def test_artist_colour_is_reproduced_with_the_correction(api):
    profiles = importlib.import_module(ADDON_MODULE + ".profiles")
    material = api.setup_material(fresh_object(), settings={
        "near_source": True, "sss1": {"model": "QD", "scatter_color": (0.8, 0.5, 0.3), "single_weight": 1.0}})
    api.bake_profiles(material)
    lut, single = material.swiss_sss.lut_sss1, material.swiss_sss.lut_sss1_single
    assert lut["near_source"] and lut["near_source_fit"] == "shape"    # the inversion sets the total
    np.testing.assert_allclose(np.array(lut["total"]) + np.array(single["total"]), (0.8, 0.5, 0.3), atol=1e-3)
