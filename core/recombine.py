"""The recombination template "S(wi)SS Recombine", declared as plain data (bpy-free).

The builder (``swiss_sss_addon.compositor``) and the EXR regrade tool (``core.regrade``) both follow this module,
so the compositor and the tool compute the same thing (docs/compositing.md):

    T          = Emission / sss_combined            per channel, 0 where sss_combined = 0
    c_sss_k    = AOV_k × T                          k in sss1_front … sss3_back
    c_diffuse  = (Diffuse Direct + Diffuse Indirect) × Diffuse Color
    c_specular = (Glossy Direct + Glossy Indirect) × Glossy Color   (graded per layer: below)
    c_rest     = Combined − Σ c_sss_k − c_diffuse − c_specular
    Image      = Σ weight_i × tint_i × c_i          over every component, rest included
    Check      = Image − Combined                   (0 at unit weights, up to float rounding)

Image carries Combined's alpha; the components and Check have alpha 1.

The glossy light L = (Glossy Direct + Glossy Indirect) × Glossy Color holds both specular layers
(and other objects' glossy). Their shares by closure weight: the glossy colour pass G is the sum
of the two layers' closure weights and the AOVs hold s1 = colour1·F1·w1 and s2 = colour2·F2·w2,
of which the beauty sees s2·(1 − F1·w1), so

    share1 = min(s1 / G, 1)      share2 = min(s2 / G, 1 − share1)     (0 where G = 0)

Each layer's light L1, L2, by one of two routes:

    exact (Exact Specular = 1; the companion view layer renders specular 2 muted, its glossy
           passes GD', GI', GC'):   L1 = (share1 + share2) × (GD' + GI') × GC'
                                    L2 = (share1 + share2) × L − L1
    split (Exact Specular = 0):     L1 = share1 × L        L2 = share2 × L

The exact route is exact for any roughness (up to the two renders' noise); the split is exact in
weight, in light only when both layers receive the same light per unit weight (same roughness).
(share1 + share2 is 1 on S(wi)SS pixels and 0 elsewhere: other objects' glossy stays out of
both.) The graded glossy, exact at unit weights by construction (the terms vanish):

    c_specular = (L + (W1·tint1 − 1) × L1 + (W2·tint2 − 1) × L2) × W × tint
    specular1  = L1 × W1 × tint1 × W × tint          specular2 likewise

Why T: the SSS is emission in the beauty, seen through the specular layers (the material mixes the
glossy layers over it by Fresnel × weight), so Cycles' Emission pass holds Σ AOV_k scaled by the
transmitted fraction T; the AOVs hold the components before that scaling. T × AOV_k is therefore
each component's share of the beauty, and Σ_k T × AOV_k = Emission exactly. "rest" is everything
the components do not separate (world, transmission, volume, other emitters, float rounding), so
unit weights give Combined back by construction.
"""

from .contract import COMPONENT_LAYER, LAYERS, SPECULARS, SSS_COMPONENTS

GROUP_NAME = "S(wi)SS Recombine"
TEMPLATE_VERSION = 5  # 2: Image carries Combined's alpha; 3: specular1/specular2 outputs; 4: exact
#                       specular route, specular1/specular2 weights; 5: light group change inputs

# The components the compositor separates: the SSS components, then diffuse, the glossy light of
# both specular layers together, and the rest of the beauty.
COMPONENTS = SSS_COMPONENTS + ("diffuse", "specular", "rest")

# Group inputs carrying passes: (socket name, Cycles pass by its 4.x short name or AOV name, is_aov).
PASS_INPUTS = (
    ("Combined", "Combined", False),
    ("Emission", "Emit", False),
    ("sss_combined", "sss_combined", True),
) + tuple((name, name, True) for name in SSS_COMPONENTS) + (
    ("Diffuse Direct", "DiffDir", False),
    ("Diffuse Indirect", "DiffInd", False),
    ("Diffuse Color", "DiffCol", False),
    ("Glossy Direct", "GlossDir", False),
    ("Glossy Indirect", "GlossInd", False),
    ("Glossy Color", "GlossCol", False),
    ("specular1", "specular1", True),
    ("specular2", "specular2", True),
)

# Inputs from the companion view layer of exact specular passes (socket name, Cycles pass), and
# the switch between the exact and the split route.
SPECULAR1_INPUTS = (("Specular 1 Glossy Direct", "GlossDir"), ("Specular 1 Glossy Indirect", "GlossInd"),
                    ("Specular 1 Glossy Color", "GlossCol"))
EXACT_SPECULAR_INPUT = "Exact Specular"

# Per-light-group SSS (docs/compositing.md §3b): the view layer's "S(wi)SS Light Groups" group
# computes, per SSS component k, the change its group weights make, in AOV units,
#     Δ_k = Σ_g (weight_g · tint_g − 1) × AOV_{k,g}          (AOV_{k,g}: the pass <k>_<g>)
# and the Recombine group grades (AOV_k + Δ_k) × T instead of AOV_k × T, while "rest" is still
# Combined minus the unchanged components: unit group weights give the beauty back exactly, and the
# light in no group (AOV_k − Σ_g AOV_{k,g}) keeps the component's own weight.
LIGHT_GROUP_PREFIX = "@"            # grade keys of light groups: "@key" (the regrade tool, grade JSON)


def light_group_change_socket(component):
    return component + " Light Group Change"


def light_group_key(group):
    return LIGHT_GROUP_PREFIX + group


# What an artist weights and tints: the components, and within specular each layer's share.
GRADED = COMPONENTS + SPECULARS

# Panels of weights and tints, in interface order.
PANELS = tuple(("SSS Layer {}".format(number), tuple(c for c in SSS_COMPONENTS if COMPONENT_LAYER[c] == layer))
               for number, layer in enumerate(LAYERS, 1)) + (
    ("Diffuse", ("diffuse",)),
    ("Specular", ("specular",) + SPECULARS),
    ("Rest of the Beauty", ("rest",)),
)

# Group outputs: the recombined image, the check, then every component (weighted and tinted)
# under its contract name, and sss_combined = the sum of the weighted SSS components.
OUTPUTS = ("Image", "Check") + SSS_COMPONENTS + ("sss_combined", "diffuse", "specular", "specular1", "specular2",
                                                  "rest")

# Layers of the File Output's multilayer EXR (the group's outputs plus the raw Combined).
FILE_OUTPUT_LAYERS = ("Image", "Combined") + SSS_COMPONENTS + ("sss_combined", "diffuse", "specular", "specular1",
                                                                "specular2", "rest", "Check")

WEIGHT_MAX = 100.0


def weight_socket(component):
    return component + " Weight"


def tint_socket(component):
    return component + " Tint"


def default_grade():
    """{component: (weight, (r, g, b) tint)} at unit weights and white tints (every GRADED name)."""
    return {c: (1.0, (1.0, 1.0, 1.0)) for c in GRADED}


def passes_needed(components):
    """Cycles passes (4.x short names) and AOV names the recombination reads for the material
    components present in a scene (core.settings.components names: sss*, diffuse, specular1/2)."""
    passes, aovs = [], []
    components = set(components)
    sss = [c for c in SSS_COMPONENTS if c in components]
    if sss:
        passes.append("Emit")
        aovs.extend(sss + ["sss_combined"])
    if "diffuse" in components:
        passes.extend(["DiffDir", "DiffInd", "DiffCol"])
        aovs.append("diffuse")
    for key in SPECULARS:
        if key in components:
            if "GlossDir" not in passes:
                passes.extend(["GlossDir", "GlossInd", "GlossCol"])
            aovs.append(key)
    return passes, aovs
