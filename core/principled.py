"""A Principled BSDF's values as S(wi)SS settings (no bpy): the mapping behind "Convert from Principled".

The aim is the same look, so every Cycles convention is undone (docs/comparison.md §2, read from
Cycles' source and checked by rendering):

* **Radius.** The mean free path ℓ = 1/σt′ per channel, from Radius × Scale:
  Random Walk (and Random Walk Skin): ℓ = Radius × Scale / ``random_walk_radius_per_mfp`` (4π up to
  Blender 5.2, 1 on 5.3: ``compat.RANDOM_WALK_RADIUS_PER_MFP``); Christensen–Burley: Cycles uses
  Radius × Scale / 4π as Burley's shape parameter d, and Burley's fit gives ℓ = d × s(A), s(A) =
  1.9 − A + 3.5 (A − 0.8)² (Burley 2015 eq. 6).
* **Colour.** The layer's scatter colour is the total diffuse reflectance a flat region renders:
  Burley's profile integrates to its colour exactly; Cycles' Random Walk renders a little less than
  its Base Color (``preview_fit.rendered_reflectance``, measured per Blender version and IOR).
* **Weights.** Subsurface Weight w blends Principled's diffuse and subsurface lobes: the basic layer
  gets w for its front *and* its back scattering (Cycles' walk carries light entering anywhere, also
  through thin parts lit from behind: the back component is that light), the Lambert diffuse 1 − w
  with the Base Color.
* **Speculars.** Specular 1 is S(wi)SS's top layer: Principled's coat when it has one (weight, IOR,
  tint, roughness), then the base specular as Specular 2; without a coat the base specular is
  Specular 1. Weight = 2 × Specular IOR Level (0.5 leaves the IOR's own Fresnel), capped at 1;
  glossiness from roughness by the inverse of the group's mapping (``roughness_to_glossiness``).
* **IOR.** Random Walk Skin uses Subsurface IOR, the others the IOR input (clamped to S(wi)SS's
  range, with a note). **Anisotropy** acts on single scattering only in S(wi)SS, whose weight a
  converted material leaves at 0 (Principled has none): it is reported, not used.
"""
import math

import numpy as np

from ._physics import preview_fit
from .settings import IOR_RANGE, SPECULAR_IOR_RANGE

METHODS = ("BURLEY", "RANDOM_WALK", "RANDOM_WALK_SKIN")
MIN_COLOR, MAX_COLOR = 1e-3, 0.995     # the albedo inversion's working range (a black channel stays dark)
MIN_RELATIVE_RADIUS = 1e-3             # a zero radius channel: a thousandth of the widest one


def roughness_to_glossiness(roughness):
    """Inverse of ``nodes.glossiness_to_roughness`` (roughness = (2 / ((1 − g)^−3.5 + 1))^¼):
    g = 1 − (2 / r⁴ − 1)^(−2/7); roughness 1 gives glossiness 0, roughness 0 gives 1."""
    r = min(max(float(roughness), 0.0), 1.0)
    if r <= 0.0:
        return 1.0
    return float(min(max(1.0 - (2.0 / r ** 4 - 1.0) ** (-2.0 / 7.0), 0.0), 1.0))


def mean_free_path(method, radius, scale, base_color, random_walk_radius_per_mfp):
    """ℓ (3,) in scene units from the Principled Subsurface Radius × Scale (see the module notes)."""
    if method not in METHODS:
        raise ValueError("subsurface method must be one of {} (got {!r})".format(", ".join(METHODS), method))
    length = np.maximum(np.asarray(radius, float)[:3] * float(scale), 0.0)
    if method == "BURLEY":
        return length / (4.0 * math.pi) * preview_fit.burley_shape_factor(np.asarray(base_color, float)[:3])
    return length / float(random_walk_radius_per_mfp)


def settings_from_principled(values, random_walk_radius_per_mfp, random_walk_table):
    """(settings changes for ``settings.merged(DEFAULTS, ...)``, notes) from a Principled BSDF's
    input values: base_color, subsurface_weight, subsurface_radius, subsurface_scale,
    subsurface_ior, subsurface_anisotropy, subsurface_method, roughness, ior, specular_ior_level,
    specular_tint, coat_weight, coat_roughness, coat_ior, coat_tint (colours RGB)."""
    notes = []
    base = np.clip(np.asarray(values["base_color"], float)[:3], 0.0, 1.0)
    method = values["subsurface_method"]
    weight = float(np.clip(values["subsurface_weight"], 0.0, 1.0))
    ior_in = float(values["subsurface_ior"] if method == "RANDOM_WALK_SKIN" else values["ior"])
    ior = float(np.clip(ior_in, IOR_RANGE[0], IOR_RANGE[1]))
    if ior != ior_in:
        notes.append("IOR {:g} is outside S(wi)SS's {:g}–{:g}: {:g} is used".format(ior_in, IOR_RANGE[0],
                                                                                 IOR_RANGE[1], ior))
    mfp = mean_free_path(method, values["subsurface_radius"], values["subsurface_scale"], base,
                         random_walk_radius_per_mfp)
    widest = float(mfp.max())
    if not widest > 0.0:
        notes.append("Subsurface Radius × Scale is 0: the layer gets a 1 µm mean free path (no visible blur)")
        mfp, widest = np.full(3, 1e-6), 1e-6
    relative = np.maximum(mfp / widest, MIN_RELATIVE_RADIUS)
    colour = base if method == "BURLEY" else np.asarray(
        preview_fit.rendered_reflectance(base, ior, preview_fit.CYCLES_RW_REFLECTANCE[random_walk_table]), float)
    colour = np.clip(colour, MIN_COLOR, MAX_COLOR)
    anisotropy = float(values.get("subsurface_anisotropy", 0.0))
    if abs(anisotropy) > 1e-6:
        notes.append("Subsurface Anisotropy {:g}: S(wi)SS's diffusion layers use the mean free path directly; "
                     "anisotropy would act on single scattering, which stays off (switch to Physical input to "
                     "set g)".format(anisotropy))
    changes = {
        "ior": ior,
        "sss1": {"enabled": True, "model": "AUTO", "input_mode": "ARTIST",
                 "scatter_color": tuple(float(v) for v in colour),
                 "scatter_radius": tuple(float(v) for v in relative), "radius_scale": widest,
                 "weight": weight, "back_weight": weight, "single_weight": 0.0, "pre_scatter": 0.0},
        "sss2": {"enabled": False}, "sss3": {"enabled": False},
        "diffuse_color": tuple(float(v) for v in base), "diffuse_weight": 1.0 - weight,
    }
    level = float(values["specular_ior_level"])
    spec_weight = float(np.clip(2.0 * level, 0.0, 1.0))
    if 2.0 * level > 1.0 + 1e-6:
        notes.append("Specular IOR Level {:g} brightens the Fresnel beyond the IOR's: capped at the IOR's own "
                     "(weight 1)".format(level))
    base_specular = {"color": tuple(float(v) for v in np.clip(np.asarray(values["specular_tint"], float)[:3], 0, 1)),
                     "weight": spec_weight, "glossiness": roughness_to_glossiness(values["roughness"]),
                     "ior": float(np.clip(values["ior"], *SPECULAR_IOR_RANGE))}
    coat_weight = float(np.clip(values.get("coat_weight", 0.0), 0.0, 1.0))
    if coat_weight > 0.0:
        coat = {"color": tuple(float(v) for v in np.clip(np.asarray(values["coat_tint"], float)[:3], 0, 1)),
                "weight": coat_weight, "glossiness": roughness_to_glossiness(values["coat_roughness"]),
                "ior": float(np.clip(values["coat_ior"], *SPECULAR_IOR_RANGE))}
        changes["specular1"], changes["specular2"] = coat, base_specular
    else:
        changes["specular1"], changes["specular2"] = base_specular, dict(base_specular, weight=0.0)
    return changes, notes
