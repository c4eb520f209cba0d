"""bpy-free tests of the live-preview fit (profiles/preview_fit.py)."""
import importlib.util

import numpy as np
import pytest

from profiles import preview_fit


def burley_lut(albedo, d, n=257, r_max_in_d=40.0):
    """A table of Burley's normalized diffusion, r_k = r_max (k/(n-1))²."""
    albedo = np.asarray(albedo, float)
    d = np.asarray(d, float)
    r = r_max_in_d * d.max() * (np.arange(n) / (n - 1)) ** 2
    cumulative = albedo * preview_fit.burley_cumulative(r, d)
    return r, cumulative


def test_recovers_burley_parameters_exactly():
    albedo = np.array([0.8, 0.5, 0.2])
    mfp = np.array([3.0, 1.0, 0.4])
    d = mfp / preview_fit.burley_shape_factor(albedo)
    r, cumulative = burley_lut(albedo, d)
    fit = preview_fit.fit_random_walk(r, cumulative=cumulative, total=albedo)
    np.testing.assert_allclose(fit.albedo, albedo, rtol=1e-12)
    # Truncation at 40 d_max leaves e^{-40/3} of the slow lobe for the longest channel only.
    np.testing.assert_allclose(fit.mfp, mfp, rtol=2e-3)
    assert np.all(fit.cdf_error < 2e-3)


def test_values_and_cumulative_paths_agree():
    albedo = np.array([0.9, 0.6, 0.3])
    d = np.array([1.0, 0.5, 0.25])
    r = 40.0 * (np.arange(2049) / 2048) ** 2
    rd = albedo * (np.exp(-r[:, None] / d) + np.exp(-r[:, None] / (3 * d))) / (8 * np.pi * d * np.maximum(r[:, None], 1e-300))
    rd[0] = np.inf  # the 1/r divergence at r = 0 must not poison the integral
    from_values = preview_fit.fit_random_walk(r, values=rd)
    np.testing.assert_allclose(from_values.total, albedo, rtol=5e-3)
    np.testing.assert_allclose(from_values.mean_distance, 2.5 * d, rtol=5e-3)


def test_black_channel_and_clamp_are_finite():
    r = np.linspace(0.0, 1.0, 11)
    cumulative = np.zeros((11, 3))
    cumulative[:, 0] = 1.3 * r  # more than unit reflectance: clamped to albedo 1
    fit = preview_fit.fit_random_walk(r, cumulative=cumulative)
    assert np.all(np.isfinite(fit.mfp)) and np.all(fit.mfp > 0)
    assert fit.albedo[0] == 1.0 and fit.albedo[1] == 0.0
    assert fit.cdf_error[1] == 0.0


@pytest.mark.parametrize("bad", [dict(r=[0.0]), dict(r=[1.0, 0.5]), dict(r=[-1.0, 1.0])])
def test_bad_radii_raise(bad):
    with pytest.raises(ValueError, match="r must"):
        preview_fit.fit_random_walk(np.array(bad["r"]), cumulative=np.zeros((len(bad["r"]), 3)))


def _physics_available():
    try:
        import profiles
        return hasattr(profiles, "bake_lut") and hasattr(profiles, "presets")
    except ImportError:
        return False


@pytest.mark.skipif(not _physics_available(), reason="profiles.bake_lut / profiles.presets not landed yet")
@pytest.mark.parametrize("model", ["dipole", "better_dipole", "qd"])
def test_fit_to_measured_skin_profiles(model):
    """The documented preview error: the Burley shape fitted to each model's skin1 profile."""
    import profiles
    skin = profiles.presets.MEASURED["skin1"]
    lut = profiles.bake_lut(model, np.array(skin["sigma_a"]), np.array(skin["sigma_s_prime"]), skin["eta"])
    fit = preview_fit.fit_lut(lut)
    np.testing.assert_allclose(fit.albedo, np.clip(lut.total, 0, 1))
    assert np.all(np.isfinite(fit.mfp)) and np.all(fit.mfp > 0)
    print(model, "cdf_error", fit.cdf_error, "mfp mm", fit.mfp, "albedo", fit.albedo)
    assert np.all(fit.cdf_error < 0.25)


@pytest.mark.parametrize("version", sorted(preview_fit.CYCLES_RW_REFLECTANCE))
@pytest.mark.parametrize("ior", [1.0, 1.3, 1.7, 2.5])
def test_calibration_inverts_the_measured_curve(version, ior):
    table = preview_fit.CYCLES_RW_REFLECTANCE[version]
    wanted = np.array([0.05, 0.45, 0.85])
    albedo = preview_fit.calibrated_albedo(wanted, ior, table)
    np.testing.assert_allclose(preview_fit.rendered_reflectance(albedo, ior, table), wanted, atol=1e-3)
    assert np.all(albedo >= wanted)  # Cycles reflects less than its Color: the fit asks for more
    ceiling = preview_fit.calibrated_albedo(np.array([0.99, 0.99, 0.99]), ior, table)
    assert np.all(ceiling <= 1.0)
    _, _, error = preview_fit.fit_moments(np.array([0.99, 0.5, 0.1]), np.ones(3), ior, table)
    assert -0.11 < error[0] < -0.08 and abs(error[1]) < 1e-3 and abs(error[2]) < 1e-3
