"""Auto Thin Parts (issue 15 item 5): per object, the cheapest thickness option whose predicted
error on that object's geometry is within the material's tolerance (profiles.auto.choose_thin_option,
profiles.slab.thin_option_errors).

* The errors predicted at one thickness against the finite-slab Monte Carlo (tests/reference/slab_mc):
  "off" (the semi-infinite medium: too much reflected, nothing transmitted) from its totals, Thin
  Parts without Slab Shapes (the slab's totals with the semi-infinite radial shape) from its radial
  tallies, both relative to the semi-infinite reflectance.
* The choice on an object: thick everywhere -> off; a thin plate -> Slab Shapes (Thin Parts where
  the material has Slab Shapes off), also where Thin Parts alone is predicted within the
  tolerance; the error is the thin region's, however small that region is against the rest (an
  ear on a head); a larger tolerance never picks a dearer option.
* Bad input names the field.
"""
import numpy as np
import pytest

from profiles import auto, slab
from tests.reference.metrics import SHAPE_EDGES as edges, misplaced
from tests.reference.slab_mc import simulate_slab

MID = np.sqrt(np.maximum(edges[:-1], 0.01) * edges[1:])
AREA = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)


def medium(albedo):
    """A one-channel medium of reduced albedo ``albedo`` in optical units (sigma_t' = 1)."""
    return [1.0 - albedo], [albedo], 1.0


# Tolerances: "off" is diffusion's totals against the Monte Carlo's (slab_factors within 0.05 of
# its ratios, test_profiles_slab). "thin_parts" compares two diffusion shapes where the reference
# compares two Monte Carlo ones: by the triangle inequality on the L1 distance the two differ by at
# most f_R x (the semi-infinite shape's error + the lit face's) + f_T x (the semi-infinite shape's +
# the far face's): 0.03 + 0.03 and 0.03 + 0.09 at tau < 4 (0.05 beyond; measured in
# test_profiles_slab), plus 0.02 for the tallies' binning and noise (200 k photons, 32 annuli).
# At a single mean free path diffusion over-predicts (0.34 against 0.26 at albedo 0.9 and 0.99):
# Auto then picks Slab Shapes sooner, the safe side.
@pytest.mark.parametrize("albedo, tau", [(0.99, 2.0), (0.99, 8.0), (0.9, 2.0), (0.9, 4.0), (0.999, 3.0)])
def test_predicted_errors_at_one_thickness_match_the_monte_carlo(albedo, tau):
    semi = simulate_slab(albedo, 300.0, n_photons=200_000, seed=41, edges=edges)["rd_multiple"]
    mc = simulate_slab(albedo, tau, n_photons=200_000, seed=42, edges=edges)
    rd, td = mc["rd_multiple"], mc["td_multiple"]
    semi_total = float(semi @ AREA)
    f_R, f_T = float(rd @ AREA) / semi_total, float(td @ AREA) / semi_total
    expect_off = max(1.0 - f_R, 0.0) + f_T
    # the far face gets the far-side samples' semi-infinite kernel read across the part: Rd(sqrt(r^2 + d^2))
    across = np.exp(np.interp(np.log(np.sqrt(MID ** 2 + tau ** 2)), np.log(MID), np.log(np.maximum(semi, 1e-30))))
    expect_thin = f_R * misplaced(semi, rd, AREA) + f_T * misplaced(across, td, AREA)
    predicted, share = slab.thin_option_errors(*medium(albedo), np.array([tau]), np.array([1.0]))
    assert share[0] == 1.0
    assert predicted["off"][0] == pytest.approx(expect_off, abs=0.05)
    bound = 0.02 + 0.06 * f_R + (0.12 if tau < 4 else 0.08) * f_T
    assert predicted["thin_parts"][0] == pytest.approx(expect_thin, abs=bound)


def test_a_thick_object_needs_no_thin_parts():
    """No far side within reach (inf) or a thousand mean free paths away: nothing is thin, off."""
    thickness = np.array([np.inf] * 50 + [2e3] * 50)
    option, errors, share = auto.choose_thin_option([medium(0.99)], thickness, np.ones(100))
    assert option == "off" and errors == {"off": 0.0, "thin_parts": 0.0} and share == 0.0


def test_a_thin_plate_gets_slab_shapes_or_what_the_material_allows():
    """A plate one to two mean free paths thick: the semi-infinite answer is wrong by most of the
    light (off ~ 1) and the semi-infinite shape by a quarter of it or more (test above)."""
    thickness = np.linspace(1.0, 2.0, 40)
    option, errors, share = auto.choose_thin_option([medium(0.99)], thickness, np.ones(40))
    assert option == "slab_shapes" and errors["off"] > 0.5 and errors["thin_parts"] > 0.15 and share == 1.0
    assert auto.choose_thin_option([medium(0.99)], thickness, np.ones(40), slab_shapes=False)[0] == "thin_parts"


def test_the_thin_regions_error_counts_however_small_the_region():
    """An ear on a head: 2 % of the area thin, the rest thick. The predicted errors are the thin
    region's (an ear looks as wrong as it is, whatever the head around it), its share reported."""
    thickness = np.concatenate([np.full(98, np.inf), np.full(2, 1.5)])
    alone = auto.choose_thin_option([medium(0.99)], thickness[-2:], np.ones(2))
    on_head = auto.choose_thin_option([medium(0.99)], thickness, np.ones(100))
    assert on_head[0] == alone[0] == "slab_shapes"
    assert on_head[1] == pytest.approx(alone[1], rel=1e-12) and on_head[2] == pytest.approx(0.02)


def test_a_part_thick_for_the_medium_but_thin_for_a_longer_one():
    """At 30 mean free paths a medium of albedo 0.9 is thick (its light dies within a few), one of
    albedo 0.999 still lets some through: the worst table decides."""
    thickness = np.full(10, 30.0)
    assert auto.choose_thin_option([medium(0.9)], thickness, np.ones(10))[0] == "off"
    deep = auto.choose_thin_option([medium(0.9), medium(0.999)], thickness, np.ones(10))
    assert deep[1]["off"] > 0.0 and deep[2] == 1.0


def test_a_larger_tolerance_never_picks_a_dearer_option():
    order = [name for name, _, _ in auto.THIN_OPTIONS]
    rng = np.random.default_rng(3)
    thickness = np.where(rng.random(200) < 0.3, rng.uniform(0.5, 40.0, 200), np.inf)
    picks = [order.index(auto.choose_thin_option([medium(0.99)], thickness, np.ones(200), tolerance)[0])
             for tolerance in (0.01, 0.05, 0.1, 0.2, 0.4, 0.8, 1.0)]
    assert picks == sorted(picks, reverse=True) and picks[-1] < picks[0]


def test_thin_parts_alone_is_not_chosen_in_between():
    """Where the semi-infinite gather is predicted outside the tolerance and Thin Parts alone
    within it (a part 8 mean free paths thick: 0.25 and 0.06), Auto still takes the most the
    material allows (the flat-slab prediction of Thin Parts alone measured optimistic on curved
    parts, docs/accuracy.md §7)."""
    thickness = np.full(10, 8.0)
    option, errors, _share = auto.choose_thin_option([medium(0.99)], thickness, np.ones(10), 0.1)
    assert errors["off"] > 0.1 >= errors["thin_parts"] and option == "slab_shapes"
    assert auto.choose_thin_option([medium(0.99)], thickness, np.ones(10), 0.1, slab_shapes=False)[0] == "thin_parts"


@pytest.mark.parametrize("call, field", [
    (lambda: auto.choose_thin_option([medium(0.9)], np.ones(3), np.ones(3), tolerance=0.0), "tolerance"),
    (lambda: auto.choose_thin_option([medium(0.9)], np.ones(3), np.ones(3), tolerance="x"), "tolerance"),
    (lambda: auto.choose_thin_option([medium(0.9)], np.ones(3), np.ones(2)), "areas"),
    (lambda: auto.choose_thin_option([medium(0.9)], np.ones(3), [1.0, np.nan, 1.0]), "areas"),
    (lambda: auto.choose_thin_option([medium(0.9)], [1.0, -1.0, 1.0], np.ones(3)), "thickness"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()
