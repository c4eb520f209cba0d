"""The public names of S(wi)SS, defined once (DESIGN.md §4 "AOV names", docs/material.md).

The same names are used for the shader AOVs, the prepass point attributes, the EXR layers and the
compositor group's sockets, so they are part of the contract with artists' files and pipelines.
"""
LAYERS = ("sss1", "sss2", "sss3")              # basic layer, second layer, back-scatter layer
SPECULARS = ("specular1", "specular2")

# SSS components in contract order: layer 1 front / back / single, layer 2 front, layer 3 back.
SSS_COMPONENTS = ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back")
# The node group's structure beyond its components: See-Through is built in where a material with
# an SSS layer has it on (the settings key).
SEE_THROUGH = "see_through"
# What the prepass writes per vertex of a part beside the components (colours, with Thin Parts or
# See-Through; core.prepass_math.thin_exit): the part's transmittance at normal incidence
# T0 = exp(-sigma_t d), 0 where no far side is near, and 1/N(tau) - 1, N the normalisation of a thin
# part's exit shape (1 - T0^(1/mu)) / N. Both read 0 where missing: an opaque part, a Lambertian exit.
TRANSMITTANCE_ATTRIBUTE = "sss_transmittance"
THIN_EXIT_ATTRIBUTE = "sss_thin_exit"
PART_ATTRIBUTES = (TRANSMITTANCE_ATTRIBUTE, THIN_EXIT_ATTRIBUTE)
# Every component a material can have (what its node group is built with), in contract order.
MATERIAL_COMPONENTS = SSS_COMPONENTS + ("diffuse",) + SPECULARS
# AOV names: the components plus sss_combined, the sum of the SSS components.
AOV_NAMES = SSS_COMPONENTS + ("sss_combined", "diffuse") + SPECULARS

COMPONENT_LAYER = {"sss1_front": "sss1", "sss1_back": "sss1", "sss1_single": "sss1",
                   "sss2_front": "sss2", "sss3_back": "sss3"}
# The settings field (layer, field) that weights each SSS component.
COMPONENT_WEIGHT_SETTING = {"sss1_front": ("sss1", "weight"), "sss1_back": ("sss1", "back_weight"),
                            "sss1_single": ("sss1", "single_weight"), "sss2_front": ("sss2", "weight"),
                            "sss3_back": ("sss3", "weight")}

# Exact specular layers (docs/compositing.md §3a): Cycles has one glossy pass for both layers, so a
# companion view layer renders the view layer again with specular 2's light muted (its glossy BSDF
# black, its Fresnel × weight mix kept, so everything else is the same light): its glossy pass is
# specular 1's light exactly, and specular 2's is the beauty's glossy minus it. The material's node
# group reads the View Layer attribute below (0, i.e. not muted, where a view layer does not set it).
SPECULAR_MUTE_ATTRIBUTE = "swiss_sss_mute_specular2"
SPECULAR_VIEW_LAYER_KEY = "swiss_sss_specular_of"        # view-layer property: the view layer it serves
SPECULAR_VIEW_LAYER_SUFFIX = "_swiss_specular1"          # no dots or spaces: one EXR/Nuke layer name


def specular_view_layer_name(view_layer_name):
    """Name of the companion view layer of ``view_layer_name`` (within Blender's 63 bytes)."""
    keep = NAME_LIMIT_BYTES - len(SPECULAR_VIEW_LAYER_SUFFIX)
    return view_layer_name.encode("utf-8")[:keep].decode("utf-8", errors="ignore") + SPECULAR_VIEW_LAYER_SUFFIX


# Per-light-group SSS passes (docs/compositing.md §3b): for every Cycles light group of a view layer,
# each SSS component's share of that group's light, named like Cycles' own "Combined_<group>" (light
# group names are letters, digits and "_" in Blender, up to 63 characters). The same name is the
# prepass attribute, the shader AOV and the EXR layer; "sss_combined_<group>" is the group's sum.
LIGHT_GROUP_NAME_MAX = 63 - len("sss_combined_")   # so every name stays within Blender's 63 bytes
UNGROUPED = "ungrouped"      # the light in no group: sss_combined_ungrouped (a light group of this name is refused)


def light_group_name(component, group):
    """The attribute / AOV name of ``component``'s share of light group ``group``."""
    return "{}_{}".format(component, group)


# Profile tables: one per layer, plus layer 1's single scattering.
SINGLE_TABLE = "sss1_single"
TABLE_KEYS = ("sss1", SINGLE_TABLE, "sss2", "sss3")
FRONT, BACK, ALL_SIDES = "front", "back", "all"
# Which table each SSS component gathers, and from which samples (camera-relative side).
COMPONENT_SOURCE = {"sss1_front": ("sss1", FRONT), "sss1_back": ("sss1", BACK),
                    "sss1_single": (SINGLE_TABLE, ALL_SIDES), "sss2_front": ("sss2", FRONT),
                    "sss3_back": ("sss3", BACK)}
# Components whose light leaves on the side it entered: what the surface reflects (bake albedo).
REFLECTED_COMPONENTS = ("sss1_front", "sss1_single", "sss2_front")

# Mesh attributes and object properties the prepass writes.
PREPASS_FLAG = "sss_prepass"           # FLOAT point attribute = 1 where the prepass wrote its results
UV_ROUTE_FLAG = "sss_prepass_uv"       # FLOAT point attribute = 1 where the results come from images
PREPASS_HASH_PROPERTY = "swiss_sss_prepass_hash"     # object: state.prepass_hash of the results
PREPASS_SCENE_PROPERTY = "swiss_sss_prepass_scene"   # object: the scene fingerprint of the results
PREPASS_QUALITY_PROPERTY = "swiss_sss_prepass_quality"  # object: PREVIEW_QUALITY or FINAL_QUALITY
PREVIEW_QUALITY, FINAL_QUALITY = "preview", "final"

# The render engine S(wi)SS renders with: its node group (Attribute, AOV Output, subsurface
# preview) and the passes the compositor reads are Cycles'. EEVEE and Workbench render without them.
RENDER_ENGINE = "CYCLES"
MAX_BAKE_SAMPLES = 4096       # Cycles samples of the prepass's irradiance bake (its time grows linearly)
DEFAULT_BAKE_SAMPLES = 16     # ... and the default of every command that runs the prepass
# The look-dev preview (Update Preview, Auto Update in a Rendered viewport) is the prepass itself with
# fewer bake samples and surface samples: on the demo head and the skin, marble and ketchup presets its
# beauty is within 1.5 % of the final's mean per channel and region, its prepass 3.7-6.0x faster
# (tools/bench_preview.py). Its results are marked PREVIEW_QUALITY; plain headless renders recompute them.
PREVIEW_BAKE_SAMPLES = 4
PREVIEW_MAX_SAMPLES = 8000

# Blender stores datablock and node names in 64-byte buffers (63 bytes and the terminator).
NAME_LIMIT_BYTES = 63


def datablock_name(text):
    """``text`` cut to what Blender keeps of a datablock name (63 UTF-8 bytes, whole characters)."""
    data = text.encode("utf-8")
    if len(data) <= NAME_LIMIT_BYTES:
        return text
    return data[:NAME_LIMIT_BYTES].decode("utf-8", errors="ignore")
