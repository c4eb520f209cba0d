"""The settings PropertyGroup at ``material.swiss_sss`` (DESIGN.md §1).

Defaults and limits come from ``core.settings`` so the UI, the Python API and the checks agree.
Every edit calls ``material.settings_changed``: node values update live and what the edit affects is
marked stale (the LUT hash no longer matches).
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, PointerProperty

from . import load_api
from ..core import settings as plain_settings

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
        description="Render each layer through Cycles' Random Walk subsurface fitted to its profile, "
                    "even where a prepass result exists")
    lut_tolerance: FloatProperty(
        name="Profile Tolerance", min=1e-6, max=0.1, default=plain_settings.DEFAULTS["lut_tolerance"],
        precision=6, update=_changed, description="Energy fraction the profile tables may leave out")
    auto_tolerance: FloatProperty(
        name="Auto Tolerance", min=1e-3, max=1.0, default=plain_settings.DEFAULTS["auto_tolerance"], subtype='FACTOR',
        update=_changed, description="Largest predicted profile shape error (against Monte Carlo) "
                                     "that the Auto model accepts for its cheapest model")
    near_source: BoolProperty(
        name="Near-Source Correction", default=plain_settings.DEFAULTS["near_source"], update=_changed,
        description="For quantized diffusion on the basic layer with single scattering: apply photon beam "
                    "diffusion's near-source correction (kappa), which halves the profile error against "
                    "Monte Carlo (docs/physics.md)")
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


CLASSES = (SWISS_SSS_PG_layer, SWISS_SSS_PG_specular, SWISS_SSS_PG_settings)
