"""View-layer passes for S(wi)SS: the contract AOVs and the Cycles passes that rebuild the beauty.

``setup_passes(scene)`` looks at the S(wi)SS materials the scene's objects actually use, and for
their components (``nodes.signature``) adds the view-layer AOVs with the contract names and turns
on the Cycles passes the recombination reads (core.recombine.passes_needed):

* any SSS component: Emission, the component AOVs and ``sss_combined`` (Emission / sss_combined
  is the fraction of the SSS the specular layers let through), and the diffuse passes (the live
  preview renders SSS through Cycles' subsurface, which lands in the diffuse passes);
* diffuse: Diffuse Direct / Indirect / Color and the ``diffuse`` AOV;
* specular1/2: Glossy Direct / Indirect / Color and the ``specular1``/``specular2`` AOVs.

Idempotent, additive: it never turns a pass off and never removes or retypes a user's AOV.
"""
from . import material as materials
from ..core import recombine, settings as plain_settings
from ..core.contract import MATERIAL_COMPONENTS, SSS_COMPONENTS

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


def setup_passes(scene, view_layers=None):
    """Enable what the scene's S(wi)SS materials need on its view layers (all by default).

    Returns {"components", "passes_enabled", "aovs_added"} of what this call changed."""
    passes, aovs = needed(scene)
    enabled, added = [], []
    for view_layer in (view_layers or list(scene.view_layers)):
        for name in passes:
            attribute = VIEW_LAYER_PASS[name]
            if not getattr(view_layer, attribute):
                setattr(view_layer, attribute, True)
                enabled.append((view_layer.name, name))
        existing = {aov.name for aov in view_layer.aovs}
        for name in aovs:
            if name not in existing:
                aov = view_layer.aovs.add()
                aov.name, aov.type = name, 'COLOR'
                added.append((view_layer.name, name))
    return {"components": scene_components(scene), "passes_enabled": enabled, "aovs_added": added}
