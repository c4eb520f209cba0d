"""View-layer passes for S(wi)SS: the contract AOVs and the Cycles passes that rebuild the beauty.

``setup_passes(scene)`` looks at the S(wi)SS materials the scene's objects actually use, and for
their components (``nodes.signature``) adds the view-layer AOVs with the contract names and turns
on the Cycles passes the recombination reads (core.recombine.passes_needed):

* any SSS component: Emission, the component AOVs and ``sss_combined`` (Emission / sss_combined
  is the fraction of the SSS the specular layers let through), and the diffuse passes (the live
  preview renders SSS through Cycles' subsurface, which lands in the diffuse passes);
* diffuse: Diffuse Direct / Indirect / Color and the ``diffuse`` AOV;
* specular1/2: Glossy Direct / Indirect / Color and the ``specular1``/``specular2`` AOVs;
* per light group g of the view layer (light_groups.groups): ``<component>_<g>`` for each SSS
  component and ``sss_combined_<g>``.

Idempotent, additive: it never turns a pass off and never removes or retypes a user's AOV.

Exact specular passes (scene option ``swiss_sss.exact_specular``, docs/compositing.md §3a): when
the scene's materials have both specular layers, each view layer gets a companion view layer
(``<name>_swiss_specular1``, marked ``swiss_sss_specular_of``) that renders the same collections
with specular 2 muted (the View Layer attribute ``swiss_sss_mute_specular2`` = 1) and only the
glossy passes; its settings follow its view layer at every call. With the option off (or one
specular layer) our companions are removed; nothing else is.
"""
from . import light_groups, material as materials
from .view_layers import is_specular_companion, main_view_layers
from ..core.errors import SwissSSSError
from ..core import recombine, settings as plain_settings
from ..core.contract import (MATERIAL_COMPONENTS, SPECULAR_MUTE_ATTRIBUTE, SPECULAR_VIEW_LAYER_KEY, SPECULARS,
                             SSS_COMPONENTS, light_group_name, specular_view_layer_name)

VIEW_LAYER_PASS = {
    "Emit": "use_pass_emit", "DiffDir": "use_pass_diffuse_direct", "DiffInd": "use_pass_diffuse_indirect",
    "DiffCol": "use_pass_diffuse_color", "GlossDir": "use_pass_glossy_direct",
    "GlossInd": "use_pass_glossy_indirect", "GlossCol": "use_pass_glossy_color",
}


def scene_components(scene):
    """Material components present in the scene (core.settings.components), in contract order."""
    present = set()
    for material in materials.scene_materials(scene):
        present.update(plain_settings.components(materials.read_settings(material)))
    return tuple(c for c in MATERIAL_COMPONENTS if c in present)


def needed(scene):
    """(Cycles passes by 4.x short name, AOV names) the scene's S(wi)SS materials need."""
    components = scene_components(scene)
    passes, aovs = recombine.passes_needed(components)
    if any(c in SSS_COMPONENTS for c in components):
        for name in ("DiffDir", "DiffInd", "DiffCol"):
            if name not in passes:
                passes.append(name)
    return passes, aovs


# What a companion view layer copies from its view layer (those its Blender version has).
COPIED_SETTINGS = ("use", "samples", "use_sky", "use_solid", "use_strand", "use_volumes", "use_motion_blur",
                   "pass_alpha_threshold", "material_override", "world_override")
COPIED_COLLECTION_FLAGS = ("exclude", "holdout", "indirect_only")
GLOSSY_PASSES = ("GlossDir", "GlossInd", "GlossCol")


def specular_companion(scene, view_layer):
    """The companion view layer of ``view_layer`` (None when exact specular passes are off)."""
    return next((v for v in scene.view_layers if v.get(SPECULAR_VIEW_LAYER_KEY) == view_layer.name), None)


def exact_specular_wanted(scene, components=None):
    """The scene asks for exact specular passes and its materials have both specular layers."""
    options = getattr(scene, "swiss_sss", None)
    components = scene_components(scene) if components is None else components
    return bool(getattr(options, "exact_specular", False)) and all(k in components for k in SPECULARS)


def _copy_collection_flags(source, target):
    for name in COPIED_COLLECTION_FLAGS:
        if getattr(target, name) != getattr(source, name):
            setattr(target, name, getattr(source, name))
    children = {child.name: child for child in target.children}
    for child in source.children:
        if child.name in children:
            _copy_collection_flags(child, children[child.name])


def _sync_companion(view_layer, companion):
    for name in COPIED_SETTINGS:
        if hasattr(view_layer, name) and getattr(companion, name) != getattr(view_layer, name):
            setattr(companion, name, getattr(view_layer, name))
    cycles = getattr(companion, "cycles", None)
    if cycles is not None and getattr(cycles, "use_denoising", False):
        cycles.use_denoising = False          # only its glossy passes are read; denoising touches Combined
    if getattr(companion, "use_freestyle", False):
        companion.use_freestyle = False       # lines land in Combined only
    _copy_collection_flags(view_layer.layer_collection, companion.layer_collection)
    for name in GLOSSY_PASSES:
        setattr(companion, VIEW_LAYER_PASS[name], True)
    companion[SPECULAR_MUTE_ATTRIBUTE] = 1.0
    companion[SPECULAR_VIEW_LAYER_KEY] = view_layer.name


def sync_specular_companions(scene, components=None):
    """Create, update or remove the companion view layers of exact specular passes; returns
    (names made or kept, names removed)."""
    wanted = exact_specular_wanted(scene, components)
    mains = {v.name: v for v in main_view_layers(scene)}
    if wanted:                                 # checked before anything changes
        for view_layer in mains.values():
            other = scene.view_layers.get(specular_view_layer_name(view_layer.name))
            if other is not None and other.get(SPECULAR_VIEW_LAYER_KEY) != view_layer.name:
                raise SwissSSSError("exact specular passes: the view layer {!r} exists and is not S(wi)SS's "
                                    "companion of {!r}: rename it".format(other.name, view_layer.name))
    kept, removed = [], []
    for view_layer in [v for v in scene.view_layers if is_specular_companion(v)]:
        served = mains.get(view_layer.get(SPECULAR_VIEW_LAYER_KEY))
        if not wanted or served is None or view_layer.name != specular_view_layer_name(served.name):
            removed.append(view_layer.name)
            scene.view_layers.remove(view_layer)
    if wanted:
        for view_layer in mains.values():
            companion = specular_companion(scene, view_layer)
            if companion is None:
                companion = scene.view_layers.new(specular_view_layer_name(view_layer.name))
            _sync_companion(view_layer, companion)
            kept.append(companion.name)
    return kept, removed


def setup_passes(scene, view_layers=None):
    """Enable what the scene's S(wi)SS materials need on its view layers (all by default; our
    companion view layers get only what exact specular passes read), and create, update or remove
    the companions (sync_specular_companions).

    Returns {"components", "passes_enabled", "aovs_added", "specular_layers",
    "specular_layers_removed"} of what this call changed."""
    passes, aovs = needed(scene)
    components = scene_components(scene)
    layers = [v for v in (view_layers or main_view_layers(scene)) if not is_specular_companion(v)]
    groups = {v.name: light_groups.groups(scene, v) for v in layers}     # refuses a bad name first
    enabled, added = [], []
    kept, removed = sync_specular_companions(scene, components)        # checks its names before it changes
    for view_layer in layers:
        for name in passes:
            attribute = VIEW_LAYER_PASS[name]
            if not getattr(view_layer, attribute):
                setattr(view_layer, attribute, True)
                enabled.append((view_layer.name, name))
        existing = {aov.name for aov in view_layer.aovs}
        sss = [c for c in components if c in SSS_COMPONENTS]
        for name in aovs + [light_group_name(c, g) for g in groups[view_layer.name]
                            for c in sss + ["sss_combined"]]:
            if name not in existing:
                aov = view_layer.aovs.add()
                aov.name, aov.type = name, 'COLOR'
                added.append((view_layer.name, name))
    return {"components": components, "passes_enabled": enabled, "aovs_added": added, "specular_layers": kept,
            "specular_layers_removed": removed}
