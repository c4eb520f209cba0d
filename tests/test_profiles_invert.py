"""Albedo inversion: exact, monotone, and clear errors (issue 2, item 4)."""
import numpy as np
import pytest

import profiles

ALBEDOS = np.concatenate([np.linspace(0, 0.99, 100), [0.995, 0.999]])


@pytest.mark.parametrize("model", profiles.MODELS)
@pytest.mark.parametrize("eta", [1.0, 1.3, 1.5, 2.5])
@pytest.mark.parametrize("include_single", [False, True])
def test_round_trip_exact(model, eta, include_single):
    radius = 0.37
    sa, ssp = profiles.invert(model, ALBEDOS, radius, eta, include_single=include_single)
    total = profiles.rd_total(model, sa, ssp, eta)
    if include_single:
        total = total + profiles.rd_single_total(sa, ssp, 0.0, eta)
    np.testing.assert_allclose(total, ALBEDOS, atol=1e-4)
    np.testing.assert_allclose(sa + ssp, 1 / radius, rtol=1e-12)     # radius is the mean free path
    assert np.all(sa >= 0) and np.all(ssp >= 0)


@pytest.mark.parametrize("model", profiles.MODELS)
@pytest.mark.parametrize("include_single", [False, True])
def test_forward_map_monotone(model, include_single):
    alpha = np.unique(np.concatenate([np.linspace(0, 0.99, 400), 1 - np.geomspace(1e-3, 1e-9, 50), [1.0]]))
    f = profiles.albedo_from_alpha(model, alpha, 1.3, include_single=include_single)
    assert np.all(np.diff(f) > 0)
    # and so the inverse is monotone in albedo
    sa, ssp = profiles.invert(model, ALBEDOS, 1.0, 1.3, include_single=include_single)
    assert np.all(np.diff(ssp) >= 0)


def test_per_channel_and_units():
    sa, ssp = profiles.invert("qd", [0.8, 0.5, 0.2], [4.0, 2.0, 1.0], 1.3)
    assert sa.shape == (3,)
    np.testing.assert_allclose(sa + ssp, [0.25, 0.5, 1.0])


def test_models_need_different_coefficients_for_the_same_colour():
    """The inversion is per model: the same colour maps to different albedos (dipole overshoots)."""
    a = {m: profiles.invert(m, 0.5, 1.0, 1.3)[1] for m in profiles.MODELS}
    assert a["dipole"] < a["qd"] < a["better_dipole"]


@pytest.mark.parametrize("kwargs, name", [
    (dict(albedo=-0.1), "albedo"), (dict(albedo=1.2), "albedo"), (dict(albedo=float("nan")), "albedo"),
    (dict(radius=0.0), "radius"), (dict(radius=-1.0), "radius"), (dict(radius=float("inf")), "radius"),
    (dict(eta=0.0), "eta"), (dict(eta=-1.3), "eta"), (dict(model="burley"), "model"),
])
def test_bad_input(kwargs, name):
    args = dict(model="qd", albedo=0.5, radius=1.0, eta=1.3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        profiles.invert(args["model"], args["albedo"], args["radius"], args["eta"])
