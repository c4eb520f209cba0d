"""The settings PropertyGroups at ``material.swiss_sss`` (DESIGN.md §1) and ``scene.swiss_sss``
(what plain renders do: swiss_sss_addon.render_guard).

Defaults and limits come from ``core.settings`` so the UI, the Python API and the checks agree.
Every edit calls ``material.settings_changed``: node values update live and what the edit affects is
marked stale (the LUT hash no longer matches).
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty

from . import load_api, look_dev
from ..core import settings as plain_settings
from ..core.contract import DEFAULT_BAKE_SAMPLES, MAX_BAKE_SAMPLES

_LAYER = plain_settings.DEFAULTS["sss1"]
_SPEC = plain_settings.DEFAULTS["specular1"]


def _changed(self, context):
    load_api().settings_changed(self.id_data)


MODEL_ITEMS = (
    ('AUTO', "Auto", "The cheapest model whose predicted profile error is under the Auto Tolerance "
                     "(profiles.choose_model; quantized diffusion when none is)"),
    ('DIPOLE', "Classical Dipole", "Jensen et al. 2001"),
    ('BETTER_DIPOLE', "Better Dipole", "d'Eon 2012"),
    ('QD', "Quantized Diffusion", "d'Eon & Irving 2011"),
)


class SWISS_SSS_PG_layer(bpy.types.PropertyGroup):
    """One SSS layer: artist colour + radius, or physical coefficients."""

    enabled: BoolProperty(name="Enabled", default=True, update=_changed,
                          description="Render this layer; a disabled layer produces no nodes")
    model: EnumProperty(name="Model", items=MODEL_ITEMS, default=_LAYER["model"], update=_changed,
                        description="Diffusion profile model of this layer")
    input_mode: EnumProperty(
        name="Input", default=_LAYER["input_mode"], update=_changed,
        items=(('ARTIST', "Artist", "Scatter colour (total reflectance) and scatter radius (mean free path)"),
               ('PHYSICAL', "Physical", "Absorption and reduced scattering coefficients per RGB channel")),
        description="How the layer's medium is specified")
    scatter_color: FloatVectorProperty(
        name="Scatter Color", subtype='COLOR', size=3, min=0.0, max=1.0, default=_LAYER["scatter_color"],
        update=_changed, description="Total diffuse reflectance of the layer per channel (albedo inversion target)")
    scatter_radius: FloatVectorProperty(
        name="Scatter Radius", subtype='XYZ', size=3, min=0.0, soft_min=1e-4, soft_max=10.0,
        default=_LAYER["scatter_radius"], update=_changed,
        description="Mean free path per RGB channel, relative; multiplied by Radius Scale")
    radius_scale: FloatProperty(
        name="Radius Scale", unit='LENGTH', min=0.0, soft_min=1e-6, soft_max=1.0, precision=5,
        default=_LAYER["radius_scale"], update=_changed,
        description="Length that Scatter Radius is multiplied by, in scene units (mean free path 1/σt′)")
    weight: FloatProperty(name="Weight", min=0.0, max=1.0, default=_LAYER["weight"], update=_changed,
                          subtype='FACTOR', description="Weight of the layer's (front) scattering")
    back_weight: FloatProperty(name="Back Weight", min=0.0, max=1.0, default=_LAYER["back_weight"],
                               subtype='FACTOR', update=_changed,
                               description="Weight of light scattered through from the back (camera-relative)")
    single_weight: FloatProperty(name="Single Scatter Weight", min=0.0, max=1.0, subtype='FACTOR',
                                 default=_LAYER["single_weight"], update=_changed,
                                 description="Weight of the single-scattering term")
    pre_scatter: FloatProperty(
        name="Pre-Scatter", min=0.0, max=1.0, default=_LAYER["pre_scatter"], subtype='FACTOR', update=_changed,
        description="Where a texture linked to the group's Scatter Map input acts: 1 scales the light entering "
                    "(colour bleeds along the profile), 0 tints the light leaving (crisp texture), 0.5 splits "
                    "it (the square root each)")
    sigma_a: FloatVectorProperty(
        name="Absorption σa", size=3, min=0.0, soft_max=1e4, precision=4, default=_LAYER["sigma_a"],
        update=_changed, description="Absorption coefficient per RGB channel, 1/scene unit")
    sigma_s_prime: FloatVectorProperty(
        name="Reduced Scattering σs′", size=3, min=0.0, soft_max=1e5, precision=3,
        default=_LAYER["sigma_s_prime"], update=_changed,
        description="Reduced scattering coefficient σs′ = σs (1 − g) per RGB channel, 1/scene unit")
    g: FloatVectorProperty(
        name="Anisotropy g", size=3, min=-plain_settings.G_LIMIT, max=plain_settings.G_LIMIT, default=_LAYER["g"],
        update=_changed, description="Henyey–Greenstein mean cosine per channel (single scattering)")


class SWISS_SSS_PG_specular(bpy.types.PropertyGroup):
    """One glossy layer, layered over the SSS and diffuse by Fresnel."""

    color: FloatVectorProperty(name="Color", subtype='COLOR', size=3, min=0.0, max=1.0,
                               default=_SPEC["color"], update=_changed, description="Specular colour")
    weight: FloatProperty(name="Weight", min=0.0, max=1.0, subtype='FACTOR', default=_SPEC["weight"],
                          update=_changed, description="Specular weight; 0 produces no nodes")
    glossiness: FloatProperty(
        name="Glossiness", min=0.0, max=1.0, subtype='FACTOR', default=_SPEC["glossiness"], update=_changed,
        description="V-Ray-style Phong glossiness; roughness = (2 / ((1 − glossiness)^−3.5 + 1))^¼")
    ior: FloatProperty(name="IOR", min=plain_settings.SPECULAR_IOR_RANGE[0], max=plain_settings.SPECULAR_IOR_RANGE[1],
                       default=_SPEC["ior"], update=_changed, description="Index of refraction of the Fresnel layering")


class SWISS_SSS_PG_settings(bpy.types.PropertyGroup):
    """S(wi)SS settings of one material."""

    enabled: BoolProperty(name="S(wi)SS", default=False, update=_changed,
                          description="Use S(wi)SS on this material")
    ior: FloatProperty(name="IOR", min=plain_settings.IOR_RANGE[0], max=plain_settings.IOR_RANGE[1],
                       default=plain_settings.DEFAULTS["ior"], update=_changed,
                       description="Index of refraction of the scattering medium (η)")
    illumination_source: EnumProperty(
        name="Illumination Map", default=plain_settings.DEFAULTS["illumination_source"], update=_changed,
        items=(('AUTO', "Auto", "Sample density from the scatter radii and the camera's pixel footprint"),
               ('MANUAL', "Manual", "Sample density set by hand")),
        description="How the prepass chooses its surface sample density")
    illumination_density: FloatProperty(
        name="Density", min=1e-6, soft_max=100.0, default=plain_settings.DEFAULTS["illumination_density"],
        update=_changed, description="Manual illumination-map density: samples per mean free path")
    live_preview: BoolProperty(
        name="Live Preview", default=plain_settings.DEFAULTS["live_preview"], update=_changed,
        description="Render each layer through Cycles' Random Walk subsurface fitted to its profile, even where a "
                    "prepass result exists: instant, but not the final's look (brighter on thin parts, no single or "
                    "back scattering, in the diffuse passes); the preview that matches is Update Preview")
    lut_tolerance: FloatProperty(
        name="Profile Tolerance", min=1e-6, max=0.1, default=plain_settings.DEFAULTS["lut_tolerance"],
        precision=6, update=_changed, description="Energy fraction the profile tables may leave out")
    auto_tolerance: FloatProperty(
        name="Auto Tolerance", min=1e-3, max=1.0, default=plain_settings.DEFAULTS["auto_tolerance"], subtype='FACTOR',
        update=_changed, description="Largest predicted profile shape error (against Monte Carlo) "
                                     "that the Auto model accepts for its cheapest model, and the largest "
                                     "predicted thin-region error at which Auto Thin Parts gathers an object as thick")
    near_source: BoolProperty(
        name="Near-Source Correction", default=plain_settings.DEFAULTS["near_source"], update=_changed,
        description="For quantized diffusion on the basic layer with single scattering: apply photon beam "
                    "diffusion's near-source correction (kappa), its strength and reach measured per colour "
                    "channel (albedo, IOR, anisotropy) against Monte Carlo, which more than halves the "
                    "profile error (docs/physics.md)")
    thin_parts: BoolProperty(
        name="Thin Parts", default=plain_settings.DEFAULTS["thin_parts"], update=_changed,
        description="Measure each sample's thickness (a ray inward) and let thin parts (ears, nostrils, fingers) "
                    "transmit the light that enters their far side, as a finite slab does, instead of a "
                    "semi-infinite medium's reflection (docs/accuracy.md)")
    slab_shapes: BoolProperty(
        name="Slab Shapes", default=plain_settings.DEFAULTS["slab_shapes"], update=_changed,
        description="With Thin Parts: hand a thin part's light out with a finite slab's own radial shapes "
                    "(narrower on the lit side, the transmitted light spread from the point opposite) instead of "
                    "the semi-infinite profile's; on by default: more accurate on ears and other thin parts, "
                    "a slower prepass where much of an object is thin (docs/accuracy.md)")
    thin_auto: BoolProperty(
        name="Auto Thin Parts", default=plain_settings.DEFAULTS["thin_auto"], update=_changed,
        description="With Thin Parts: per object, no Thin Parts where its predicted error on the object's thin "
                    "region is within Auto Tolerance (a thick object skips the thin gathers), else what these "
                    "two boxes set; the choice is in the prepass's report (docs/accuracy.md)")
    oblique_light: BoolProperty(
        name="Oblique Light", default=plain_settings.DEFAULTS["oblique_light"], update=_changed,
        description="Bake the incident light's mean angle too (a second, cheaper bake: a sixteenth of the samples, or a quarter on the unrefined mesh of a refined object) and raise each "
                    "sample's light by what a medium reflects more under oblique than under normal "
                    "incidence (single scattering most: up to 1.5x at 60 degrees), as measured against Monte "
                    "Carlo; and let each component leave with its own angular shape (single scattering brighter "
                    "at grazing views, high-albedo multiple scattering a little darker) instead of a Lambertian "
                    "one (docs/accuracy.md)")
    see_through: BoolProperty(
        name="See-Through", default=plain_settings.DEFAULTS["see_through"], update=_changed,
        description="Let the light that crosses a thin part without scattering through it: what is behind an "
                    "optically thin ear or plate shows through it, dimmed by the densest layer's extinction along "
                    "the view; thick parts and open meshes stay opaque (docs/material.md)")
    sss1: PointerProperty(type=SWISS_SSS_PG_layer, name="Basic Layer")
    sss2: PointerProperty(type=SWISS_SSS_PG_layer, name="Second Layer")
    sss3: PointerProperty(type=SWISS_SSS_PG_layer, name="Back-Scatter Layer")
    diffuse_color: FloatVectorProperty(name="Diffuse Color", subtype='COLOR', size=3, min=0.0, max=1.0,
                                       default=plain_settings.DEFAULTS["diffuse_color"], update=_changed,
                                       description="Lambert diffuse colour")
    diffuse_weight: FloatProperty(name="Diffuse Weight", min=0.0, max=1.0, subtype='FACTOR',
                                  default=plain_settings.DEFAULTS["diffuse_weight"], update=_changed,
                                  description="Lambert diffuse weight, added to the SSS; 0 produces no nodes")
    specular1: PointerProperty(type=SWISS_SSS_PG_specular, name="Specular 1")
    specular2: PointerProperty(type=SWISS_SSS_PG_specular, name="Specular 2")
    lut_sss1: PointerProperty(type=bpy.types.Image, name="Basic Layer Profile",
                              description="Baked profile table of the basic layer")
    lut_sss1_single: PointerProperty(type=bpy.types.Image, name="Single Scattering Profile",
                                     description="Baked single-scattering table of the basic layer")
    lut_sss2: PointerProperty(type=bpy.types.Image, name="Second Layer Profile",
                              description="Baked profile table of the second layer")
    lut_sss3: PointerProperty(type=bpy.types.Image, name="Back-Scatter Layer Profile",
                              description="Baked profile table of the back-scatter layer")


PLAIN_RENDER_ITEMS = (
    ('PREPASS', "Run the Prepass", "Headless renders (blender -b -a / -f, farm plug-ins, scripts) run the "
                                   "prepass for each frame whose results are not current; a prepass that fails "
                                   "fails the render (exit status 1). In the UI, where it cannot run inside the "
                                   "render job, a warning names Render > S(wi)SS Prepass + Render Image"),
    ('FAIL', "Fail the Frame", "Headless renders of a frame whose results are not current stop with exit status "
                               "1 before the frame is written (a farm whose prepass is a task of its own). "
                               "In the UI: a warning"),
    ('OFF', "Render As Is", "Render the results the objects hold, current or not (scripts that write them)"),
)


class SWISS_SSS_PG_scene(bpy.types.PropertyGroup):
    """What renders that are not S(wi)SS's own (F12, Render Animation, blender -b -a) do."""

    plain_renders: EnumProperty(
        name="Plain Renders", items=PLAIN_RENDER_ITEMS, default='PREPASS',
        description="What a render outside the S(wi)SS render commands does when a frame's prepass results "
                    "are missing or stale (made at another frame, with other lights, camera or tables)")
    prepass_samples: IntProperty(
        name="Prepass Samples", default=DEFAULT_BAKE_SAMPLES, min=1, soft_max=256, max=MAX_BAKE_SAMPLES,
        description="Cycles samples of the irradiance bake when a plain render runs the prepass")
    light_group_passes: BoolProperty(
        name="Light Group SSS Passes", default=True,
        description="When the view layer has Light Groups, the prepass bakes and gathers each group's light "
                    "apart (one more bake and gather per group) and writes <component>_<group> passes, which the "
                    "compositor regrades per group")
    auto_preview: BoolProperty(
        name="Auto Update Preview", default=True,
        description="While a 3D viewport shows Rendered shading, run the preview prepass (fewer samples, the same "
                    "passes as the final) when S(wi)SS results go stale, once edits pause; it switches itself off "
                    "when one update takes over {:.0f} s (then use Update Preview)".format(look_dev.AUTO_SLOW_S))
    exact_specular: BoolProperty(
        name="Exact Specular Passes", default=False,
        description="Separate the two specular layers' light exactly for any roughness: each view layer is "
                    "rendered a second time (a companion view layer with specular 2 muted), about twice the "
                    "render time. Off: specular1/specular2 split the glossy pass by closure weight")


CLASSES = (SWISS_SSS_PG_layer, SWISS_SSS_PG_specular, SWISS_SSS_PG_settings, SWISS_SSS_PG_scene)
