"""Regrade a S(wi)SS render without Blender: the "S(wi)SS Recombine" group applied to an EXR.

    python -m core.regrade render_0001.exr -o graded_0001.exr \\
        --weight sss1_back=2 --tint sss2_front=1,0.8,0.8 [--grade grade.json] [--view-layer NAME]

(or ``python tools/swiss_regrade.py ...``). Reads a multilayer EXR rendered by Blender 4.x (one
part, short pass names) or 5.x (multi-part, long names), computes every component exactly as the
compositor group does (``core.recombine``: same formula, same float32 operation order) and writes the
regraded beauty ``Image``, ``Combined``, ``Check`` and every weighted component under its contract
name into a new EXR. The input is never overwritten unless ``--overwrite-input`` is given.

Grade JSON: ``{"sss1_back": {"weight": 2, "tint": [1, 0.9, 0.9]}, "rest": {"weight": 1}}``;
command-line ``--weight``/``--tint`` override the file. Exit status 0 on success, 2 with one
``swiss_regrade: error: ...`` line on any bad input (no traceback).
"""
import argparse
import json
import os
import sys

import numpy as np

from . import exr
from . import recombine
from .contract import SPECULARS, SSS_COMPONENTS, UNGROUPED, light_group_name, specular_view_layer_name
from .errors import ExrError, GradeError

PROG = "swiss_regrade"


def _safe_divide(a, b):
    out = np.zeros_like(a)
    np.divide(a, b, out=out, where=b != 0)
    return out


def components(passes):
    """{component: (H, W, 3) float32} of the beauty, as the compositor group computes them."""
    if "Combined" not in passes:
        raise ExrError("no Combined pass")
    shape = passes["Combined"].shape
    get = lambda name: exr.rgb(passes, name, shape)  # noqa: E731
    transmitted = _safe_divide(get("Emit"), get("sss_combined"))
    raw = {name: get(name) * transmitted for name in SSS_COMPONENTS}
    raw["diffuse"] = (get("DiffDir") + get("DiffInd")) * get("DiffCol")
    raw["specular"] = (get("GlossDir") + get("GlossInd")) * get("GlossCol")
    separated = None
    for name in recombine.COMPONENTS:
        if name != "rest":
            separated = raw[name] if separated is None else separated + raw[name]
    raw["rest"] = get("Combined") - separated
    return raw


def missing_inputs(passes):
    """Pass inputs of the template absent from an EXR (they count as black, like the compositor)."""
    return [name for name, source, _ in recombine.PASS_INPUTS if source not in passes]


def specular_lights(passes, specular_passes=None):
    """(L1, L2): each specular layer's light, exact from the companion view layer's passes when
    given, else split by closure weight (core.recombine docstring; the compositor's operations)."""
    shape = passes["Combined"].shape
    light = (exr.rgb(passes, "GlossDir", shape) + exr.rgb(passes, "GlossInd", shape)) * exr.rgb(passes, "GlossCol",
                                                                                                  shape)
    gloss_colour = exr.rgb(passes, "GlossCol", shape)
    share1 = np.minimum(_safe_divide(exr.rgb(passes, "specular1", shape), gloss_colour), np.float32(1.0))
    share2 = np.minimum(_safe_divide(exr.rgb(passes, "specular2", shape), gloss_colour), np.float32(1.0) - share1)
    split1, split2 = light * share1, light * share2
    if specular_passes is None:
        return split1, split2
    ours = share1 + share2
    light1 = (exr.rgb(specular_passes, "GlossDir", shape) + exr.rgb(specular_passes, "GlossInd", shape)) * exr.rgb(
        specular_passes, "GlossCol", shape)
    exact1 = ours * light1
    exact2 = ours * light - exact1
    one = np.float32(1.0)
    return split1 + (exact1 - split1) * one, split2 + (exact2 - split2) * one


def light_groups(passes):
    """The light groups whose SSS passes an EXR holds (its sss_combined_<group> AOVs), sorted."""
    prefix = "sss_combined_"
    return sorted(name[len(prefix):] for name in passes if name.startswith(prefix) and len(name) > len(prefix)
                  and name[len(prefix):] != UNGROUPED)


def regrade(passes, grade=None, specular_passes=None):
    """{layer: (H, W, 3) float32}: Image (H, W, 4, with Combined's alpha), Combined, Check and the
    weighted, tinted components. ``specular_passes``: the companion view layer's passes (exact
    specular layers), None for the split by closure weight."""
    grade = dict(recombine.default_grade(), **(grade or {}))
    raw = components(passes)
    shape = passes["Combined"].shape
    groups = light_groups(passes)
    transmitted = _safe_divide(exr.rgb(passes, "Emit", shape), exr.rgb(passes, "sss_combined", shape))
    sets = groups + [UNGROUPED] if groups else []
    shares = {g: {k: exr.rgb(passes, light_group_name(k, g), shape) for k in SSS_COMPONENTS} for g in groups}
    if groups:                                 # the light in no group: the total minus the groups
        shares[UNGROUPED] = {}
        for name in SSS_COMPONENTS:
            grouped = None
            for group in groups:
                grouped = shares[group][name] if grouped is None else grouped + shares[group][name]
            shares[UNGROUPED][name] = exr.rgb(passes, name, shape) - grouped
    group_gain = {}
    for group in sets:
        weight, tint = grade.get(recombine.light_group_key(group), (1.0, (1.0, 1.0, 1.0, 1.0)))
        group_gain[group] = np.asarray(tint[:3], np.float32) * np.float32(weight)
    change = {}                                # Δ_k of core.recombine, in the compositor's order
    for name in SSS_COMPONENTS:
        for group in sets:
            term = (group_gain[group] - np.float32(1.0)) * shares[group][name]
            change[name] = term if name not in change else change[name] + term
    layer_light = dict(zip(SPECULARS, specular_lights(passes, specular_passes)))
    gains = {key: np.float32(grade[key][0]) * np.asarray(grade[key][1][:3], np.float32) for key in SPECULARS}
    out = {}
    image = None
    for name in recombine.COMPONENTS:
        weight, tint = grade[name]
        light = raw[name]
        if name in change:
            light = (exr.rgb(passes, name, shape) + change[name]) * transmitted
        if name == "specular":
            for key in SPECULARS:
                light = light + (gains[key] - np.float32(1.0)) * layer_light[key]
        graded = (light * np.float32(weight)) * np.asarray(tint[:3], np.float32)
        out[name] = graded
        image = graded if image is None else image + graded
    weight, tint = grade["specular"]
    for key in SPECULARS:
        value = (layer_light[key] * np.float32(grade[key][0])) * np.asarray(grade[key][1][:3], np.float32)
        out[key] = (value * np.float32(weight)) * np.asarray(tint[:3], np.float32)
    combined = exr.rgb(passes, "Combined")
    sss = None
    for name in SSS_COMPONENTS:
        sss = out[name] if sss is None else sss + out[name]
    out["sss_combined"] = sss
    for group in sets:
        total = None
        for name in SSS_COMPONENTS:
            total = shares[group][name] if total is None else total + shares[group][name]
        out[light_group_name("sss_combined", group)] = (total * transmitted) * group_gain[group]
    alpha = passes["Combined"][..., 3:4] if passes["Combined"].shape[-1] >= 4 else np.ones_like(image[..., :1])
    out["Image"] = np.concatenate([image, alpha.astype(np.float32)], axis=-1)
    out["Combined"] = combined
    out["Check"] = image - combined
    return out


def _number(text, what):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise GradeError("{}: {!r} is not a number".format(what, text))
    if not np.isfinite(value) or value < 0:
        raise GradeError("{}: {} must be finite and >= 0".format(what, text))
    return value


def _component(name):
    if name.startswith(recombine.LIGHT_GROUP_PREFIX) and len(name) > 1:
        return name                           # a light group: checked against the EXR (regrade_file)
    if name not in recombine.GRADED:
        raise GradeError("unknown component {!r} (components: {}; a light group: @<name>)".format(
            name, ", ".join(recombine.GRADED)))
    return name


def _tint(values, what):
    if isinstance(values, str):
        values = values.split(",")
    if isinstance(values, (int, float)):
        values = [values] * 3
    values = list(values)
    if len(values) == 1:
        values = values * 3
    if len(values) not in (3, 4):
        raise GradeError("{}: a tint is 1, 3 or 4 numbers, got {}".format(what, len(values)))
    return tuple(_number(v, what) for v in values[:3]) + (1.0,)


def parse_grade(grade_json=None, weights=(), tints=()):
    """{component: (weight, tint)} from a JSON dict and NAME=VALUE strings (these win)."""
    grade = {}
    current = lambda name: grade.get(name, (1.0, (1.0, 1.0, 1.0, 1.0)))  # noqa: E731
    if grade_json is not None:
        if not isinstance(grade_json, dict):
            raise GradeError("the grade JSON must be an object {component: {weight, tint}}")
        for name, entry in grade_json.items():
            _component(name)
            if isinstance(entry, (int, float)):
                entry = {"weight": entry}
            if not isinstance(entry, dict) or set(entry) - {"weight", "tint"}:
                raise GradeError("{}: expected {{\"weight\": w, \"tint\": [r, g, b]}}, got {!r}".format(name, entry))
            weight = _number(entry.get("weight", 1.0), name + " weight")
            tint = _tint(entry.get("tint", (1.0, 1.0, 1.0)), name + " tint")
            grade[name] = (weight, tint)
    for text in weights:
        name, sep, value = text.partition("=")
        if not sep:
            raise GradeError("--weight {!r}: expected COMPONENT=VALUE".format(text))
        grade[_component(name)] = (_number(value, name + " weight"), current(name)[1])
    for text in tints:
        name, sep, value = text.partition("=")
        if not sep:
            raise GradeError("--tint {!r}: expected COMPONENT=R,G,B".format(text))
        grade[_component(name)] = (current(name)[0], _tint(value, name + " tint"))
    return grade


def read_render(path, view_layer=None):
    """(view layer, its passes, its companion's passes or None) of a multilayer render (one read):
    what ``regrade`` takes. The companion (exact specular passes) counts only with its glossy
    passes, as in the compositor; without them the split by closure weight is used."""
    layers = exr.layers_of(exr.read_channels(path))
    layer, passes = exr.read_passes(path, view_layer, layers)
    companion = specular_view_layer_name(layer)
    specular_passes = exr.read_passes(path, companion, layers)[1] if companion in layers else None
    if specular_passes is not None and not all(p in specular_passes for p in ("GlossDir", "GlossInd", "GlossCol")):
        specular_passes = None
    return layer, passes, specular_passes


def regrade_file(input_path, output_path, grade=None, view_layer=None, overwrite_input=False):
    """Read, regrade, write; returns {"view_layer", "missing", "layers"}."""
    same = os.path.abspath(input_path) == os.path.abspath(output_path) or (
        os.path.exists(output_path) and os.path.exists(input_path) and os.path.samefile(input_path, output_path))
    if same and not overwrite_input:
        raise GradeError("the output {} is the input: choose another file (or --overwrite-input)".format(
            output_path))
    directory = os.path.dirname(os.path.abspath(output_path))
    if not os.path.isdir(directory):
        raise GradeError("the output folder {} does not exist".format(directory))
    layer, passes, specular_passes = read_render(input_path, view_layer)
    groups = light_groups(passes)
    unknown = sorted(k[1:] for k in (grade or {}) if k.startswith(recombine.LIGHT_GROUP_PREFIX)
                     and k[1:] not in (groups + [UNGROUPED] if groups else []))
    if unknown:
        raise GradeError("{}: no light group {} in view layer {!r} (its light groups: {})".format(
            input_path, ", ".join(repr(g) for g in unknown), layer, ", ".join(groups) or "none"))
    out = regrade(passes, grade, specular_passes)
    ordered = {name: out[name] for name in list(recombine.FILE_OUTPUT_LAYERS) + [
        light_group_name("sss_combined", g) for g in (groups + [UNGROUPED] if groups else [])]}
    exr.write_layers(output_path, ordered)
    return {"view_layer": layer, "missing": missing_inputs(passes), "layers": list(ordered),
            "exact_specular": specular_passes is not None, "light_groups": groups}


def build_parser():
    parser = argparse.ArgumentParser(prog=PROG, description="Regrade a S(wi)SS multilayer EXR render "
                                     "(the compositor's \"S(wi)SS Recombine\" without Blender).")
    parser.add_argument("input", help="multilayer EXR rendered by Blender 4.x or 5.x")
    parser.add_argument("-o", "--output", required=True, help="the regraded EXR to write")
    parser.add_argument("--grade", help="JSON file {component: {\"weight\": w, \"tint\": [r, g, b]}}")
    parser.add_argument("--weight", action="append", default=[], metavar="COMPONENT=W",
                        help="weight of a component (repeatable); components: " + ", ".join(recombine.GRADED) +
                             "; a light group's SSS: @<group>")
    parser.add_argument("--tint", action="append", default=[], metavar="COMPONENT=R,G,B",
                        help="tint of a component (repeatable)")
    parser.add_argument("--view-layer", help="view layer to read (default: the first with a Combined pass)")
    parser.add_argument("--overwrite-input", action="store_true", help="allow the output to be the input")
    parser.add_argument("-q", "--quiet", action="store_true")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        grade_json = None
        if args.grade:
            try:
                with open(args.grade, encoding="utf-8") as handle:
                    grade_json = json.load(handle)
            except (OSError, json.JSONDecodeError) as error:
                raise GradeError("grade file {}: {}".format(args.grade, error))
        grade = parse_grade(grade_json, args.weight, args.tint)
        report = regrade_file(args.input, args.output, grade, args.view_layer, args.overwrite_input)
    except (GradeError, ExrError) as error:
        print("{}: error: {}".format(PROG, error), file=sys.stderr)
        return 2
    if not args.quiet:
        if report["missing"]:
            print("{}: not in the EXR, counted as black: {}".format(PROG, ", ".join(report["missing"])))
        print("{}: wrote {} ({} layers, view layer {!r}, specular layers {})".format(
            PROG, args.output, len(report["layers"]), report["view_layer"],
            "exact" if report["exact_specular"] else "split by closure weight"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
