"""The auto model: its error table is the MC measurement, and it picks the cheapest adequate model."""
import os
import sys

import numpy as np
import pytest

import profiles
from profiles import auto

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))


def test_table_is_what_the_monte_carlo_says():
    import gen_auto_table
    albedos, etas, measured = gen_auto_table.table()
    assert tuple(albedos) == auto.ALBEDOS and tuple(etas) == auto.ETAS
    for model in profiles.MODELS + ("qd_near_source",):
        np.testing.assert_allclose(np.array(measured[model]), np.array(auto.SHAPE_ERROR[model]), atol=1.5e-3)


def test_choice_is_cheapest_within_tolerance():
    # index-matched, very high albedo: even the classical dipole is within 12 %
    assert auto.choose_model(0.001, 0.999, 1.0, tolerance=0.12)[:2] == ("dipole", False)
    # marble-like (eta 1.5, alpha' ~ 0.998): the better dipole is within 10 %, the dipole is not
    m = profiles.MEASURED["marble"]
    assert auto.choose_model(m["sigma_a"], m["sigma_s_prime"], 1.5, tolerance=0.10)[:2] == ("better_dipole", False)
    # ... and only QD with the near-source correction is within 3 %
    assert auto.choose_model(m["sigma_a"], m["sigma_s_prime"], 1.5, tolerance=0.03)[:2] == ("qd", True)
    # skin: only QD is within 10 %
    s = profiles.MEASURED["skin1"]
    model, near, err = auto.choose_model(s["sigma_a"], s["sigma_s_prime"], 1.3, tolerance=0.10)
    assert (model, near) == ("qd", False) and err < 0.10
    # nothing reaches 1 %: the most accurate one
    assert auto.choose_model(s["sigma_a"], s["sigma_s_prime"], 1.3, tolerance=0.01)[0] == "qd"


def test_predicted_error_interpolates_and_is_finite():
    e = auto.predicted_error("qd", [0.0, 0.1, 0.7, 1.0], [1.0, 0.9, 0.3, 0.0], 2.5)
    assert e.shape == (4,) and np.all(np.isfinite(e)) and np.all(e > 0)


@pytest.mark.parametrize("tol", [0.0, -1.0, float("nan")])
def test_bad_tolerance(tol):
    with pytest.raises(ValueError, match="tolerance"):
        auto.choose_model(0.1, 0.9, 1.3, tolerance=tol)
