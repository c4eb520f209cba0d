#!/usr/bin/env python3
"""Write docs/parameters.md, the complete parameter reference, from the code itself.

Runs under the real ``bpy`` (``.venv/bpy53/bin/python tools/gen_parameter_docs.py``; 4.5 gives
the same file): it enables the extension from the working tree, as the tests do, and reads

* every setting of ``material.swiss_sss`` from the registered PropertyGroups
  (``bpy.types.Material.bl_rna.properties['swiss_sss']`` and its pointers): UI name, type, subtype,
  unit, default, hard and soft UI range, enum items, tooltip;
* the defaults that ``setup_material`` writes and the validated ranges from the bpy-free
  ``core/settings.py``: each documented range (``VALIDATED`` below) is checked against
  ``core.settings.validate`` itself (accepted at its bounds, refused just beyond them) before anything
  is written, so a changed limit fails here instead of leaving the page wrong;
* the presets (``core/presets.py`` through ``api.preset_catalogue``, and
  ``profiles.presets.MEASURED``), the compositor template (``core/recombine.py``)
  and the registered ``bpy.ops.swiss_sss.*`` operators with their properties.

Units (``UNITS``) and validated ranges (``VALIDATED``) are the only hand-written parts; a setting
without an entry in either stops the generator with a message naming it.
``tests/blender/test_parameter_docs.py`` regenerates the text in memory (``markdown``) and fails
when the committed file differs.

Usage: python tools/gen_parameter_docs.py [--out docs/parameters.md] [--check]
"""
import argparse
import importlib
import math
import os
import sys
import tempfile

if __name__ == "__main__":  # started as written (tools/gen_parameter_docs.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import _extension  # noqa: E402  (tools/_extension.py: the working tree as an extension)

DOC_PATH = os.path.join(ROOT, "docs", "parameters.md")
COMMAND = ".venv/bpy53/bin/python tools/gen_parameter_docs.py"
FLOAT_LIMIT = 1e30          # |hard/soft limit| beyond this is Blender's "unbounded" (±FLT_MAX)
INT_LIMIT = 2 ** 31 - 1     # the same for int properties (±INT_MAX)

# -- hand-written: units and validated ranges ----------------------------------------------------
# Keys: "<group>.<identifier>" with group "settings", "layer" (sss1/2/3) or "specular" (specular1/2).
REFLECTANCE = "total diffuse reflectance, 0–1 per channel (albedo inversion target)"
UNITS = {
    "settings.enabled": "—",
    "settings.ior": "unitless (relative index of refraction η)",
    "settings.illumination_source": "—",
    "settings.illumination_density": "samples per mean free path (the smallest 1/σt′ of the needed layers)",
    "settings.live_preview": "—",
    "settings.lut_tolerance": "unitless (fraction of the profile's energy)",
    "settings.auto_tolerance": "unitless (relative shape error against Monte Carlo)",
    "settings.near_source": "—",
    "settings.thin_parts": "—",
    "settings.slab_shapes": "—",
    "settings.thin_auto": "—",
    "settings.oblique_light": "—",
    "settings.see_through": "—",
    "settings.diffuse_color": "reflectance, 0–1 per channel (Lambert albedo)",
    "settings.diffuse_weight": "unitless weight",
    "settings.lut_sss1": "— (Image datablock)",
    "settings.lut_sss1_single": "— (Image datablock)",
    "settings.lut_sss2": "— (Image datablock)",
    "settings.lut_sss3": "— (Image datablock)",
    "layer.enabled": "—",
    "layer.model": "—",
    "layer.input_mode": "—",
    "layer.scatter_color": REFLECTANCE,
    "layer.scatter_radius": "relative (× Radius Scale gives the mean free path 1/σt′ per channel)",
    "layer.radius_scale": "length, scene units (mean free path of a channel whose Scatter Radius is 1)",
    "layer.weight": "unitless weight",
    "layer.back_weight": "unitless weight",
    "layer.single_weight": "unitless weight",
    "layer.pre_scatter": "unitless share (of the Scatter Map's ratio to the layer's colour, in the exponent)",
    "layer.sigma_a": "1 / scene unit, per channel",
    "layer.sigma_s_prime": "1 / scene unit, per channel",
    "layer.g": "unitless (mean cosine), per channel",
    "specular.color": "colour, 0–1 per channel (tint of the glossy lobe)",
    "specular.weight": "unitless weight",
    "specular.glossiness": "unitless 0–1, mapped to Cycles roughness (table below)",
    "specular.ior": "unitless (index of refraction of the Fresnel layering)",
}


def _validated(validation):
    """{key: (kind, low, high, note)}: what validation.validate accepts (checked by _verify_ranges).

    kind "closed": low <= v <= high (per channel for vectors); "positive": v > 0 per channel (no upper
    bound); "nonneg": v >= 0 per channel; "choice": one of ``low`` (a tuple); "bool": True/False;
    "none": not checked by validate (any value the property holds).
    """
    ior, spec_ior, g = validation.IOR_RANGE, validation.SPECULAR_IOR_RANGE, validation.G_LIMIT
    return {
        "settings.enabled": ("none", None, None, ""),
        "settings.ior": ("closed", ior[0], ior[1], ""),
        "settings.illumination_source": ("choice", validation.ILLUMINATION_SOURCES, None, ""),
        "settings.illumination_density": ("closed", 1e-6, 1e6, ""),
        "settings.live_preview": ("none", None, None, ""),
        "settings.lut_tolerance": ("closed", 1e-6, 0.1, ""),
        "settings.auto_tolerance": ("closed", 1e-3, 1.0, ""),
        "settings.near_source": ("bool", None, None, ""),
        "settings.thin_parts": ("bool", None, None, ""),
        "settings.slab_shapes": ("bool", None, None, "used with thin_parts"),
        "settings.thin_auto": ("bool", None, None, "used with thin_parts"),
        "settings.oblique_light": ("bool", None, None, ""),
        "settings.see_through": ("bool", None, None, ""),
        "settings.lut_sss1": ("none", None, None, "written by Bake Profiles"),
        "settings.lut_sss1_single": ("none", None, None, "written by Bake Profiles"),
        "settings.lut_sss2": ("none", None, None, "written by Bake Profiles"),
        "settings.lut_sss3": ("none", None, None, "written by Bake Profiles"),
        "settings.diffuse_color": ("closed", 0.0, 1.0, ""),
        "settings.diffuse_weight": ("closed", 0.0, 1.0, ""),
        "layer.enabled": ("none", None, None, ""),
        "layer.model": ("choice", validation.MODELS, None, ""),
        "layer.input_mode": ("choice", validation.INPUT_MODES, None, ""),
        "layer.scatter_color": ("closed", 0.0, 1.0, "Artist input, enabled layers"),
        "layer.scatter_radius": ("positive", None, None, "Artist input, enabled layers"),
        "layer.radius_scale": ("positive", None, None, "Artist input, enabled layers"),
        "layer.weight": ("closed", 0.0, 1.0, ""),
        "layer.back_weight": ("closed", 0.0, 1.0, ""),
        "layer.single_weight": ("closed", 0.0, 1.0, ""),
        "layer.pre_scatter": ("closed", 0.0, 1.0, "acts where a texture feeds the group's Scatter Map input"),
        "layer.sigma_a": ("nonneg", None, None, "Physical input, enabled layers; σa + σs′ > 0"),
        "layer.sigma_s_prime": ("nonneg", None, None, "Physical input, enabled layers; σa + σs′ > 0"),
        "layer.g": ("closed", -g, g, "Physical input, enabled layers"),
        "specular.color": ("closed", 0.0, 1.0, ""),
        "specular.weight": ("closed", 0.0, 1.0, ""),
        "specular.glossiness": ("closed", 0.0, 1.0, ""),
        "specular.ior": ("closed", spec_ior[0], spec_ior[1], ""),
    }


# -- formatting ----------------------------------------------------------------------------------

def num(x, digits=6, limit=FLOAT_LIMIT):
    """A number as the docs write it: 6 significant digits (float32 noise removed), no trailing zeros;
    beyond ``limit`` (Blender's unbounded FLT_MAX, INT_MAX) it is infinite."""
    x = float(x)
    if math.isinf(x) or abs(x) >= limit:
        return "∞" if x > 0 else "-∞"
    text = "{:.{}g}".format(x, digits)
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = "{}e{}".format(mantissa, int(exponent))
    return text


def value(v):
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, str):
        return "`{}`".format(v)
    if isinstance(v, (tuple, list)):
        items = [num(x) for x in v]
        return "({})".format(", ".join(items)) if len(set(items)) > 1 else "{} (all)".format(items[0])
    return num(v)


def cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return out


# -- introspection -------------------------------------------------------------------------------

def _prop_info(prop):
    """Plain data of one bpy RNA property (the same on Blender 4.5 and 5.3 after rounding)."""
    info = {"identifier": prop.identifier, "name": prop.name, "description": prop.description,
            "type": prop.type, "unit": getattr(prop, "unit", "NONE"),
            "length": getattr(prop, "array_length", 0)}
    # A unit is stored in the subtype's flags: reading the subtype of such a property only warns
    # ("matches no enum") and gives ''; a property with a unit has no other subtype here.
    info["subtype"] = getattr(prop, "subtype", "NONE") if info["unit"] in ("NONE", "") else "NONE"
    if prop.type in ("FLOAT", "INT"):
        info["default"] = tuple(prop.default_array) if info["length"] else prop.default
        info["hard"] = (prop.hard_min, prop.hard_max)
        info["soft"] = (prop.soft_min, prop.soft_max)
    elif prop.type == "BOOLEAN":
        info["default"] = tuple(prop.default_array) if info["length"] else bool(prop.default)
    elif prop.type == "ENUM":
        info["items"] = [(i.identifier, i.name, i.description) for i in prop.enum_items]
        info["dynamic"] = not info["items"]            # items from a callback: no static default to read
        info["default"] = None if info["dynamic"] else prop.default
    elif prop.type == "STRING":
        info["default"] = prop.default
    elif prop.type == "POINTER":
        info["fixed_type"] = prop.fixed_type.identifier
        info["fixed_rna"] = prop.fixed_type
    return info


def _group_props(rna, inherited=()):
    """The properties a group defines itself (not rna_type, nor ``inherited``: e.g. PropertyGroup's name)."""
    return [_prop_info(p) for p in rna.properties if p.identifier != "rna_type" and p.identifier not in inherited]


def _type_text(info):
    kind = {"FLOAT": "float", "INT": "int", "BOOLEAN": "bool", "ENUM": "enum", "STRING": "string",
            "POINTER": "pointer"}[info["type"]]
    if info["type"] == "POINTER":
        return info["fixed_type"]
    if info["length"]:
        kind += "[{}]".format(info["length"])
    extra = [s for s in (info["subtype"], info["unit"]) if s and s != "NONE"]
    return kind + (" ({})".format(", ".join(extra)) if extra else "")


def _ui_range(info):
    if info["type"] not in ("FLOAT", "INT"):
        return "—"
    limit = INT_LIMIT if info["type"] == "INT" else FLOAT_LIMIT
    hard = "[{}, {}]".format(num(info["hard"][0], limit=limit), num(info["hard"][1], limit=limit))
    soft = tuple(num(x, limit=limit) for x in info["soft"])
    if soft != tuple(num(x, limit=limit) for x in info["hard"]):
        return "{}; slider {} to {}".format(hard, *soft)
    return hard


def _validated_text(spec):
    kind, low, high, note = spec
    text = {"closed": lambda: "[{}, {}]".format(num(low), num(high)),
            "positive": lambda: "> 0",
            "nonneg": lambda: "≥ 0",
            "choice": lambda: "one of " + ", ".join("`{}`".format(c) for c in low),
            "bool": lambda: "on / off",
            "none": lambda: "not checked"}[kind]()
    return text + (" ({})".format(note) if note else "")


# -- the validated ranges, checked against validation.validate --------------------------------------

def _verify_ranges(validation, specs, groups):
    """Probe validation.validate at and beyond every documented bound; raise on any mismatch."""
    def base():
        settings = validation.merged(validation.DEFAULTS, {k: {"enabled": True} for k in validation.LAYERS})
        return settings

    def probe(key, identifier, v, input_mode=None):
        settings = base()
        if key in ("settings",):
            settings[identifier] = v
            return validation.validate(settings)
        targets = validation.LAYERS if key == "layer" else validation.SPECULARS
        for target in targets:
            if input_mode:
                settings[target]["input_mode"] = input_mode
            settings[target][identifier] = v
        return validation.validate(settings)

    problems = []
    assert not validation.validate(base()), "the probe's base settings do not validate"
    for full, spec in specs.items():
        key, identifier = full.split(".", 1)
        if identifier.startswith("lut_"):
            continue
        kind, low, high, note = spec
        default = validation.DEFAULTS[identifier] if key == "settings" else \
            validation.DEFAULTS["sss1" if key == "layer" else "specular1"][identifier]
        vector = isinstance(default, tuple)
        mode = "PHYSICAL" if "Physical" in note else ("ARTIST" if "Artist" in note else None)

        def v(x):
            return (x, x, x) if vector else x
        accept, refuse = [], []
        if kind == "closed":
            step = lambda b: max(abs(b) * 1e-6, 1e-9)      # noqa: E731
            accept += [v(low), v(high)]
            refuse += [v(low - step(low)), v(high + step(high))]
        elif kind == "positive":
            accept += [v(1e-12), v(1e12)]
            refuse += [v(0.0), v(-1.0)]
        elif kind == "nonneg":
            accept += [v(0.5), v(1e12)]            # 0 alone is legal when the other coefficient is > 0
            refuse += [v(-1e-9)]
        elif kind == "choice":
            accept += list(low)
            refuse += ["NOT_A_CHOICE"]
        elif kind == "bool":
            accept += [True, False]
            refuse += [1]
        elif kind == "none":
            continue
        for x in accept:
            if probe(key, identifier, x, mode):
                problems.append("{} = {!r} is refused by validation.validate".format(full, x))
        for x in refuse:
            if not probe(key, identifier, x, mode):
                problems.append("{} = {!r} is accepted by validation.validate".format(full, x))
    known = {"{}.{}".format(g, p["identifier"]) for g, props in groups.items() for p in props
             if p["type"] != "POINTER" or p["fixed_type"] == "Image"}
    for name in sorted(known - set(specs)):
        problems.append("{}: no entry in VALIDATED (tools/gen_parameter_docs.py)".format(name))
    for name in sorted(known - set(UNITS)):
        problems.append("{}: no entry in UNITS (tools/gen_parameter_docs.py)".format(name))
    if problems:
        raise RuntimeError("the parameter reference is out of step with the code:\n  " + "\n  ".join(problems))


# -- the page ------------------------------------------------------------------------------------

def _setting_rows(infos, group, path, defaults, specs, per_layer=None):
    rows, enums = [], []
    for info in infos:
        ident = info["identifier"]
        key = "{}.{}".format(group, ident)
        if info["type"] == "POINTER" and info["fixed_type"] != "Image":
            continue
        if info["type"] == "POINTER":
            default = "none (set by Bake Profiles)"
        elif per_layer:
            values = [value(d[ident]) for d in per_layer]
            default = values[0] if len(set(values)) == 1 else " / ".join(values)
        else:
            default = value(defaults[ident])
        if info["type"] != "POINTER":
            rna_default = value(info["default"]) if info["type"] != "ENUM" else value(info["default"])
            shown = [value(d[ident]) for d in per_layer] if per_layer else [value(defaults[ident])]
            if any(s != rna_default for s in shown):
                default += " (property default: {})".format(rna_default)
        rows.append([info["name"], "`{}.{}`".format(path, ident), _type_text(info), UNITS[key], default,
                     _validated_text(specs[key]), _ui_range(info), info["description"]])
        if info["type"] == "ENUM" and info["items"]:
            enums.append((info["name"], info["items"]))
    out = table(["UI name", "Python path", "type", "unit", "default", "validated range", "UI range", "description"],
                rows)
    for name, items in enums:
        out += ["", "*{}*: ".format(name) + "; ".join("`{}` {} — {}".format(i, n, d) for i, n, d in items) + "."]
    return out


def _component_table(validation, state, by_id):
    """Each layer weight against the SSS components it makes present (core.settings.components)."""
    layer_rna = by_id["sss1"]["fixed_rna"]
    weights = [i for i in ("weight", "back_weight", "single_weight") if i in layer_rna.properties]
    rows = []
    for key in validation.LAYERS:
        cells = []
        for field in weights:
            settings = validation.merged(validation.DEFAULTS, {
                k: {"enabled": True, **{f: 0.0 for f in weights}} for k in validation.LAYERS})
            settings["diffuse_weight"] = 0.0
            for sk in validation.SPECULARS:
                settings[sk]["weight"] = 0.0
            settings[key][field] = 1.0
            present = state.components(settings)
            cells.append(", ".join("`{}`".format(c) for c in present) if present else "not rendered")
        rows.append(["`{}` {}".format(key, by_id[key]["name"])] + cells)
    return table(["layer"] + [layer_rna.properties[f].name for f in weights], rows)


def _glossiness_table(nodes):
    gs = (0.0, 0.25, 0.5, 0.55, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0)
    return table(["glossiness"] + [num(g) for g in gs],
                 [["Cycles roughness"] + ["{:.3f}".format(nodes.glossiness_to_roughness(g)) for g in gs]])


def _presets_section(api, presets_module, profiles_presets, validation):
    out = []
    catalogue = api.preset_catalogue()
    doc = " ".join(presets_module.__doc__.split())
    start = doc.find("Artist radii")
    origin = doc[start:] if start >= 0 else doc
    out += ["### Artist presets", "",
            "`material.swiss_sss` after `api.setup_material(obj, preset=KEY)` or **Apply S(wi)SS Preset**; keys a",
            "preset leaves out keep the defaults above. Lengths are stored in millimetres in `presets.py` and",
            "converted to scene units when a preset is applied (`presets.scale_lengths`); the radius column is",
            "Scatter Radius × Radius Scale, i.e. the mean free path 1/σt′ per channel in mm.",
            "",
            "**Where the numbers come from:** not from measurements. `presets.py` says: *{}*".format(origin),
            ""]
    rows = []
    for key, preset in presets_module.ARTIST.items():
        s = validation.merged(validation.DEFAULTS, preset["settings"])
        layers = []
        for lk, label in (("sss1", "1"), ("sss2", "2"), ("sss3", "3")):
            layer = s[lk]
            if not layer["enabled"]:
                continue
            radius = tuple(r * layer["radius_scale"] for r in layer["scatter_radius"])
            extra = "".join(", {} {}".format(n, num(layer[f])) for f, n in (("back_weight", "back"),
                                                                            ("single_weight", "single"))
                            if layer[f])
            layers.append("**{}**: colour {}, radius {} mm, {}, weight {}{}".format(
                label, value(layer["scatter_color"]), value(radius), layer["model"].lower(), num(layer["weight"]),
                extra))
        spec = "; ".join("{} weight {}, gloss {} (roughness {:.2f}), IOR {}".format(
            sk[-1], num(s[sk]["weight"]), num(s[sk]["glossiness"]), _ROUGHNESS(s[sk]["glossiness"]),
            num(s[sk]["ior"])) for sk in validation.SPECULARS if s[sk]["weight"] > 0)
        diffuse = "diffuse {} × {}".format(num(s["diffuse_weight"]), value(s["diffuse_color"])) \
            if s["diffuse_weight"] > 0 else "no diffuse"
        rows.append(["`{}`".format(key), preset["label"], preset["description"], num(s["ior"]),
                     "<br>".join(layers), "{}; {}".format(spec or "no specular", diffuse),
                     "artist choice (Jensen 2001 as the guide for scale)"])
    out += table(["key", "label", "description", "IOR", "layers used (colour = total diffuse reflectance)",
                  "specular, diffuse", "where the numbers come from"], rows)
    measured = profiles_presets.MEASURED
    # What every measured preset shares (read from the catalogue, not assumed).
    shared = set()
    for name in measured:
        m = validation.merged(validation.DEFAULTS, catalogue["measured_" + name]["settings"])
        layers_on = tuple(k for k in validation.LAYERS if m[k]["enabled"])
        shared.add((layers_on, m["sss1"]["input_mode"], m["sss1"]["model"], value(m["sss1"]["g"]),
                    num(m["sss1"]["weight"]), num(m["specular1"]["weight"]), num(m["specular1"]["glossiness"]),
                    num(m["specular2"]["weight"]), m["specular1"]["ior"] == m["ior"]))
    if len(shared) == 1:
        layers_on, mode, model, g, weight, s1w, s1g, s2w, same_ior = shared.pop()
        common = ("Every measured preset: layer{} {} only, {} input, model `{}`, g = {}, weight {}; specular 1 "
                  "weight {} at glossiness {}{}, specular 2 weight {}.").format(
            "s" if len(layers_on) > 1 else "", ", ".join("`{}`".format(k) for k in layers_on), mode.capitalize(),
            model, g, weight, s1w, s1g, " and IOR = η" if same_ior else "", s2w)
    else:
        common = "The measured presets differ in more than their coefficients (see `presets.measured_presets`)."
    out += ["", "### Measured presets", "", common,
            "Coefficients per mm as in `profiles/presets.py` (converted to 1/scene unit when applied). Source of",
            "every row: *{}*, as transcribed in pbrt-v3's `SubsurfaceParameterTable`.".format(profiles_presets.SOURCE),
            "mfp = 1/σt′ = 1/(σa + σs′) is derived here, not part of the data.", ""]
    rows = []
    for name in sorted(measured):
        data = measured[name]
        key = "measured_" + name
        preset = catalogue[key]
        mfp = "({})".format(", ".join(num(1.0 / (a + s), 3) for a, s in zip(data["sigma_a"], data["sigma_s_prime"])))
        rows.append(["`{}`".format(key), preset["label"], value(tuple(data["sigma_a"])),
                     value(tuple(data["sigma_s_prime"])), num(data["eta"]), mfp,
                     "Jensen et al. 2001, Figure 5 (measured)"])
    out += table(["key", "label", "σa (1/mm)", "σs′ (1/mm)", "η", "mfp (mm)", "where the numbers come from"], rows)
    return out


_ROUGHNESS = None


def _compositor_section(template):
    out = ["Group **{}** (template version {}), built by **Build S(wi)SS Compositor**; the EXR regrade tool".format(
        template.GROUP_NAME, template.TEMPLATE_VERSION),
        "`tools/swiss_regrade.py` applies the same formula (`--weight NAME=W`, `--tint NAME=R,G,B`). Per",
        "component two group inputs: `<component> Weight` (float, default 1, range [0, {}]) and".format(
            num(template.WEIGHT_MAX)),
        "`<component> Tint` (RGBA colour, default white); the image is Σ weight × tint × component.", ""]
    grade = template.default_grade()
    rows = []
    for panel, components in template.PANELS:
        for c in components:
            weight, tint = grade[c]
            rows.append([panel, "`{}`".format(c), "`{}`".format(template.weight_socket(c)), num(weight),
                         "`{}`".format(template.tint_socket(c)), "({})".format(", ".join(num(t) for t in tint))])
    out += table(["panel", "component", "weight input", "default", "tint input", "default"], rows)
    out += ["", "Outputs: " + ", ".join("`{}`".format(o) for o in template.OUTPUTS) + ".",
            "", "Multilayer EXR layers (File Output): " + ", ".join("`{}`".format(o)
                                                                    for o in template.FILE_OUTPUT_LAYERS) + "."]
    return out


def _source_file(module_name, package):
    """Path of a module of the extension relative to its root (``ops/__init__.py``)."""
    module = sys.modules.get(module_name)
    root = os.path.dirname(os.path.realpath(sys.modules[package].__file__))
    path = getattr(module, "__file__", None)
    return os.path.relpath(os.path.realpath(path), root).replace(os.sep, "/") if path else "?"


def _dynamic_items(bpy, cls, identifier):
    """Items of a dynamic enum property of an operator class, from its items callback."""
    deferred = getattr(cls, "__annotations__", {}).get(identifier)
    items = getattr(deferred, "keywords", {}).get("items")
    return list(items(None, bpy.context)) if callable(items) else []


def _operator_section(bpy, package):
    out = []
    rows = []
    details = []
    for name in sorted(dir(bpy.ops.swiss_sss)):
        op = getattr(bpy.ops.swiss_sss, name)
        rna = op.get_rna_type()
        cls = getattr(bpy.types, rna.identifier, None)
        source = _source_file(getattr(cls, "__module__", ""), package)
        rows.append(["`bpy.ops.swiss_sss.{}`".format(name), rna.name, "`{}`".format(source), rna.description])
        props = _group_props(rna)
        if props:
            prow = []
            for info in props:
                if info["type"] == "ENUM" and info["dynamic"]:
                    items = _dynamic_items(bpy, cls, info["identifier"])
                    keys = [i[0] for i in items]
                    presets = [k for k in keys if k != "NONE"]
                    rng = ("`NONE` ({}) or one of the {} preset keys of §2".format(items[0][1], len(presets))
                           if keys and keys[0] == "NONE" else ", ".join("`{}`".format(k) for k in keys))
                    default = "`{}` (the first item)".format(keys[0]) if keys else "—"
                elif info["type"] == "ENUM":
                    rng = ", ".join("`{}` {}".format(i, n) for i, n, _d in info["items"])
                    default = value(info["default"])
                elif info["type"] == "STRING":
                    rng = "text" + (" ({})".format(info["subtype"]) if info["subtype"] != "NONE" else "")
                    default = "`{}`".format(info["default"]) if info["default"] else "empty"
                else:
                    rng = _ui_range(info)
                    default = value(info["default"])
                prow.append([info["name"], "`{}`".format(info["identifier"]), _type_text(info), default, rng,
                             info["description"] or "—"])
            details += ["", "`swiss_sss.{}` ({}):".format(name, rna.name), ""]
            details += table(["UI name", "property", "type", "default", "values", "description"], prow)
    out += table(["operator", "label", "source", "description"], rows)
    out += details
    return out


def markdown(package):
    """The whole page as text; ``package`` is the enabled extension's module name (bl_ext.<repo>.swiss_sss)."""
    global _ROUGHNESS
    import bpy
    validation = importlib.import_module(package + ".core.settings")
    api = importlib.import_module(package + ".swiss_sss_addon.api")
    nodes = importlib.import_module(package + ".swiss_sss_addon.nodes")
    presets_module = importlib.import_module(package + ".core.presets")
    profiles_presets = importlib.import_module(package + ".profiles.presets")
    template = importlib.import_module(package + ".core.recombine")
    state = importlib.import_module(package + ".core.settings")
    _ROUGHNESS = nodes.glossiness_to_roughness

    pointer = bpy.types.Material.bl_rna.properties["swiss_sss"]
    settings_rna = pointer.fixed_type
    base = {p.identifier for p in bpy.types.PropertyGroup.bl_rna.properties}     # rna_type, name
    settings = _group_props(settings_rna, base)
    by_id = {p["identifier"]: p for p in settings}
    layer_rna = by_id["sss1"]["fixed_rna"]
    spec_rna = by_id["specular1"]["fixed_rna"]
    layers = _group_props(layer_rna, base)
    speculars = _group_props(spec_rna, base)
    groups = {"settings": settings, "layer": layers, "specular": speculars}
    specs = _validated(validation)
    _verify_ranges(validation, specs, groups)
    d = validation.DEFAULTS

    out = ["# Parameter reference", "",
           "<!-- Generated by tools/gen_parameter_docs.py from the code; do not edit by hand. -->",
           "Generated from the code by `tools/gen_parameter_docs.py` — do not edit by hand. After changing a",
           "setting, preset, template or operator, regenerate it with", "", "```", COMMAND, "```", "",
           "(Blender 4.5 gives the same file); `tests/blender/test_parameter_docs.py` fails while it is out of date.",
           "The material settings are read from the registered PropertyGroups (`{}`), the defaults".format(
               settings_rna.identifier),
           "and validated ranges from `core/settings.py` (each range below was checked against",
           "`core.settings.validate` when this page was generated).", "",
           "## Conventions", "",
           "* **Default** is what `api.setup_material` (the panel's set-up button, without a preset) writes:",
           "  `core.settings.DEFAULTS`. Where the bare property's own default differs (a material that never had",
           "  S(wi)SS set up) it follows as \"(property default: …)\".",
           "* **Validated range** is what `api.configure`, `setup_material`, presets and the operators accept",
           "  (`core.settings.validate`; a rejected edit changes nothing). **UI range** is the property's hard",
           "  limit and, where set, its slider (soft) range: a direct edit (the panel, or",
           "  `material.swiss_sss.… = v` in Python) is clamped to the hard limit only; a value outside the",
           "  validated range is then reported by the panel's warnings and refused by Bake Profiles.",
           "* **Lengths are in scene units** (`scene.unit_settings.scale_length` metres each): Radius Scale is a",
           "  length; σa and σs′ are in 1 / scene unit. Presets are stored in millimetres and converted.",
           "* **Colours** of the SSS layers are *total diffuse reflectance* per channel in [0, 1] (the albedo",
           "  inversion's target), not a base colour; **weights** are unitless factors; **glossiness** is",
           "  V-Ray-style and mapped to Cycles roughness by `nodes.glossiness_to_roughness` (table in §1.4).",
           "* Vectors are RGB, one value per channel; \"(all)\" means the same value in every channel.", "",
           "## 1. Material settings: `material.swiss_sss`", "",
           "Panel: **Properties > Material > S(wi)SS** (Cycles).", "",
           "### 1.1 General, diffuse and profile tables", ""]
    out += _setting_rows(settings, "settings", "material.swiss_sss", d, specs)
    layer_names = ", ".join("`{}` {}".format(k, by_id[k]["name"]) for k in validation.LAYERS)
    out += ["", "### 1.2 SSS layers: `sss1`, `sss2`, `sss3`", "",
            "Three pointers to the same group ({}): {}. Defaults that differ by layer read".format(
                layer_rna.identifier, layer_names),
            "sss1 / sss2 / sss3. Artist input uses Scatter Color, Scatter Radius and Radius Scale (inverted to σa,",
            "σs′ per channel, `profiles.invert`); Physical input uses σa, σs′ and g.", ""]
    out += _setting_rows(layers, "layer", "material.swiss_sss.sssN", d["sss1"], specs,
                         per_layer=[d[k] for k in validation.LAYERS])
    out += ["", "Which weight renders which component (render pass / AOV and prepass attribute; from",
            "`core.settings.components`, the node group's and the prepass's list):", ""]
    out += _component_table(validation, state, by_id)
    spec_names = ", ".join("`{}` {}".format(k, by_id[k]["name"]) for k in validation.SPECULARS)
    out += ["", "### 1.3 Specular layers: `specular1`, `specular2`", "",
            "Two pointers to the same group ({}): {}; GGX lobes layered over the SSS and".format(
                spec_rna.identifier, spec_names),
            "diffuse by Fresnel(IOR) × weight, specular 2 first, specular 1 on top. Defaults read specular1 /",
            "specular2 where they differ.", ""]
    out += _setting_rows(speculars, "specular", "material.swiss_sss.specularN", d["specular1"], specs,
                         per_layer=[d[k] for k in validation.SPECULARS])
    out += ["", "### 1.4 Glossiness → roughness", "",
            "roughness = (2 / ((1 − g)^−3.5 + 1))^¼ (V-Ray Phong exponent → Beckmann/GGX width → Cycles",
            "roughness; `nodes.glossiness_to_roughness`, 1 − g clamped at {}):".format(num(nodes.GLOSSINESS_FLOOR)),
            ""]
    out += _glossiness_table(nodes)
    out += ["", "## 2. Presets", ""]
    out += _presets_section(api, presets_module, profiles_presets, validation)
    out += ["", "## 3. Compositor template: weights and tints", ""]
    out += _compositor_section(template)
    out += ["", "## 4. Operators", "",
            "Every registered `bpy.ops.swiss_sss.*` operator (label, tooltip = the class docstring, and its",
            "properties). The prepass's Python API has more options than the operator: docs/prepass.md §1.", ""]
    out += _operator_section(bpy, package)
    return "\n".join(out) + "\n"


# -- running it ------------------------------------------------------------------------------------

def enable_extension():
    """Enable the working tree as an extension (a development repository, as the tests do)."""
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_params_user_"))
    import bpy  # after BLENDER_USER_RESOURCES: bpy reads it when it is first imported
    return _extension.enable(bpy, "swiss_params")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=DOC_PATH)
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 when the file differs")
    args = ap.parse_args(argv)
    enabled = enable_extension()
    import bpy  # already imported by enable_extension
    try:
        text = markdown(enabled.package)
    finally:
        _extension.disable(bpy, enabled)
    if args.check:
        try:
            with open(args.out, encoding="utf-8") as f:
                same = f.read() == text
        except FileNotFoundError:
            same = False
        print("{} is {}".format(args.out, "up to date" if same else "out of date: run " + COMMAND))
        return 0 if same else 1
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)
    print("wrote " + args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
