"""The EXR regrade tool without Blender: both EXR styles, the template formula, grades, bad files.

Real renders of 4.5 and 5.3 are regraded against the compositor in
tests/blender/test_compositor_recombine.py; here the EXRs are synthetic, written in Blender's two
styles (4.x: one part, short names; 5.x: one part per pass, long names).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

OpenEXR = pytest.importorskip("OpenEXR")

from core import exr, regrade  # noqa: E402
from core import recombine as template  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
H, W = 6, 5


def synthetic_passes(seed=3):
    rng = np.random.default_rng(seed)
    passes = {}
    for name in ("DiffDir", "DiffInd", "DiffCol", "GlossDir", "GlossInd", "GlossCol", "Env"):
        passes[name] = rng.uniform(0, 1, (H, W, 3)).astype(np.float32)
    transmitted = rng.uniform(0.8, 1.0, (H, W, 3)).astype(np.float32)
    total = np.zeros((H, W, 3), np.float32)
    for name in template.SSS_COMPONENTS:
        passes[name] = np.concatenate([rng.uniform(0, 0.5, (H, W, 3)), np.ones((H, W, 1))], -1).astype(np.float32)
        total += passes[name][..., :3]
    total[0, 0] = 0.0
    for name in template.SSS_COMPONENTS:
        passes[name][0, 0, :3] = 0.0
    passes["sss_combined"] = np.concatenate([total, np.ones((H, W, 1), np.float32)], -1)
    passes["Emit"] = total * transmitted
    combined = passes["Emit"] + passes["Env"] + (passes["DiffDir"] + passes["DiffInd"]) * passes["DiffCol"] + (
        passes["GlossDir"] + passes["GlossInd"]) * passes["GlossCol"]
    passes["Combined"] = np.concatenate([combined, np.ones((H, W, 1), np.float32)], -1)
    return passes


def write_blender_exr(path, passes, style):
    """4.x: one part 'ViewLayer.DiffDir.R'; 5.x: one part per pass 'ViewLayer.Diffuse Direct.R'."""
    def channels(name, pixels):
        label = exr.PASS_LONG_NAMES.get(name, name) if style == "5x" else name
        return {"ViewLayer.{}.{}".format(label, c): np.ascontiguousarray(pixels[..., i])
                for i, c in enumerate("RGBA"[:pixels.shape[-1]])}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if style == "4x":
        merged = {}
        for name, pixels in passes.items():
            merged.update(channels(name, pixels))
        with OpenEXR.File(header, merged) as handle:
            handle.write(path)
    else:
        parts = [OpenEXR.Part(dict(header), channels(name, pixels), name="ViewLayer." + exr.PASS_LONG_NAMES.get(name, name))
                 for name, pixels in passes.items()]
        with OpenEXR.File(parts) as handle:
            handle.write(path)


def test_formula_unit_weights_give_combined_and_weights_add_components():
    passes = synthetic_passes()
    unit = regrade.regrade(passes)
    np.testing.assert_allclose(unit["Image"], passes["Combined"], atol=1e-6)
    np.testing.assert_allclose(unit["Check"], 0.0, atol=1e-6)
    np.testing.assert_allclose(sum(unit[c] for c in template.SSS_COMPONENTS), passes["Emit"], atol=1e-6)
    np.testing.assert_allclose(unit["rest"], passes["Env"], atol=1e-5)
    assert np.all(unit["sss1_front"][0, 0] == 0)  # sss_combined = 0: no division, component 0
    doubled = regrade.regrade(passes, {"sss1_back": (2.0, (1, 1, 1, 1)), "specular": (1.0, (0.5, 1, 1, 1))})
    expected = unit["Image"][..., :3] + unit["sss1_back"] - unit["specular"] * np.array([0.5, 0, 0], np.float32)
    np.testing.assert_allclose(doubled["Image"][..., :3], expected, atol=1e-5)


@pytest.mark.parametrize("style", ["4x", "5x"])
def test_both_blender_styles_read_the_same(tmp_path, style):
    passes = synthetic_passes()
    path = str(tmp_path / "render_{}.exr".format(style))
    write_blender_exr(path, passes, style)
    layer, read = exr.read_passes(path)
    assert layer == "ViewLayer"
    for name, pixels in passes.items():
        np.testing.assert_array_equal(read[name], pixels)
    out = str(tmp_path / "graded.exr")
    assert regrade.main([path, "-o", out, "--weight", "sss2_front=3", "--tint", "diffuse=1,0.5,0.25", "-q"]) == 0
    written = exr.layers_of(exr.read_channels(out))[""]
    assert set(template.FILE_OUTPUT_LAYERS) <= set(written)
    expected = regrade.regrade(passes, regrade.parse_grade(None, ["sss2_front=3"], ["diffuse=1,0.5,0.25"]))
    np.testing.assert_array_equal(np.stack([written["Image"][c] for c in "RGBA"], -1), expected["Image"])


def test_grade_json_and_command_line_override(tmp_path):
    grade_file = tmp_path / "grade.json"
    grade_file.write_text(json.dumps({"sss1_back": {"weight": 2, "tint": [1, 0.9, 0.8]}, "rest": 0.5}))
    grade = regrade.parse_grade(json.loads(grade_file.read_text()), ["sss1_back=3"], [])
    assert grade["sss1_back"] == (3.0, (1.0, 0.9, 0.8, 1.0)) and grade["rest"][0] == 0.5
    for bad in ({"nope": 1}, {"sss1_back": {"weight": -1}}, {"sss1_back": {"tint": [1, 2]}}, [1, 2]):
        with pytest.raises(regrade.GradeError):
            regrade.parse_grade(bad)
    with pytest.raises(regrade.GradeError, match="unknown component"):
        regrade.parse_grade(None, ["sss9=1"])
    with pytest.raises(regrade.GradeError, match="not a number"):
        regrade.parse_grade(None, ["rest=abc"])


def test_input_is_never_overwritten_unless_asked(tmp_path, capsys):
    path = str(tmp_path / "render.exr")
    write_blender_exr(path, synthetic_passes(), "4x")
    before = open(path, "rb").read()
    assert regrade.main([path, "-o", path]) == 2
    assert "is the input" in capsys.readouterr().err
    assert open(path, "rb").read() == before
    assert regrade.main([path, "-o", path, "--overwrite-input", "-q"]) == 0
    assert "Image" in exr.layers_of(exr.read_channels(path))[""]


def _run_cli(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "tools", "swiss_regrade.py")] + list(args),
                          capture_output=True, text=True, timeout=120)


def test_corrupt_and_truncated_exr_give_a_clear_error(tmp_path):
    good = str(tmp_path / "good.exr")
    write_blender_exr(good, synthetic_passes(), "5x")
    data = open(good, "rb").read()
    # Cut late, most parts stay readable: OpenEXR's reader then silently drops the broken ones.
    cases = {"truncated.exr": data[:len(data) // 2], "truncated_tail.exr": data[:len(data) * 9 // 10], "corrupt.exr": b"\x76\x2f\x31\x01" + bytes(range(256)) * 4,
             "text.exr": b"not an exr at all\n", "empty.exr": b""}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    (tmp_path / "no_combined.exr").write_bytes(b"")
    exr.write_layers(str(tmp_path / "no_combined.exr"), {"foo": np.zeros((2, 2, 3), np.float32)})
    for name in list(cases) + ["no_combined.exr", "missing.exr"]:
        result = _run_cli(str(tmp_path / name), "-o", str(tmp_path / "out.exr"))
        assert result.returncode == 2, (name, result.stdout, result.stderr)
        assert "swiss_regrade: error:" in result.stderr and name in result.stderr, (name, result.stderr)
        assert "Traceback" not in result.stderr, (name, result.stderr)
    assert not (tmp_path / "out.exr").exists()


def test_the_documented_module_command_runs_as_written(tmp_path):
    """docs/compositing.md §4: ``python -m core.regrade render_0001.exr -o graded_0001.exr --weight
    sss1_back=2 --tint sss2_front=1,0.8,0.8 --grade grade.json``, from the repository root."""
    write_blender_exr(str(tmp_path / "render_0001.exr"), synthetic_passes(), "5x")
    (tmp_path / "grade.json").write_text(json.dumps({"rest": {"weight": 1}}))
    result = subprocess.run([sys.executable, "-m", "core.regrade", str(tmp_path / "render_0001.exr"), "-o",
                             str(tmp_path / "graded_0001.exr"), "--weight", "sss1_back=2", "--tint",
                             "sss2_front=1,0.8,0.8", "--grade", str(tmp_path / "grade.json")],
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    graded = exr.layers_of(exr.read_channels(str(tmp_path / "graded_0001.exr")))[""]
    _, passes = exr.read_passes(str(tmp_path / "render_0001.exr"))
    expected = regrade.regrade(passes, regrade.parse_grade({"rest": {"weight": 1}}, ["sss1_back=2"],
                                                           ["sss2_front=1,0.8,0.8"]))
    np.testing.assert_array_equal(np.stack([graded["Image"][c] for c in "RGB"], -1), expected["Image"][..., :3])


def test_pass_names_of_a_view_layer_with_a_dot():
    """Blender names a second view layer "ViewLayer.001": its passes are still found."""
    assert exr.split_name("ViewLayer.001.Combined.R") == ("ViewLayer.001", "Combined", "R")
    assert exr.split_name("ViewLayer.Diffuse Direct.R") == ("ViewLayer", "Diffuse Direct", "R")
    assert exr.split_name("Image.R") == ("", "Image", "R")
    assert exr.split_name("R") == ("", "", "R")
