"""The README's demo command runs end to end at a tiny size and writes every output, finite."""
import csv
import glob
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

pytestmark = pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs the bpy module")

FIGURES = ("beauty.png", "beauty_preview.png", "profiles_skin.png", "fig01_regrade.png", "fig04_components.png",
           "fig07_materials.png", "fig08_models.png", "fig09_details.png", "fig10_front_back.png",
           "fig11_layers.png", "fig12_sss_models.png", "panel_radius.png", "panel_specular.png",
           "panel_back_single.png", "orbit_strip.png")
OTHER = ("passes.exr", "components.exr", "regraded.exr", "regrade.json", "table1_timings.md", "table1_timings.csv",
         "profiles_skin.csv", "summary.md", "demo.blend")


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "demo.py"), "--out", str(out),
                           "--size", "24", "--samples", "2", "--prepass-samples", "1", "--max-samples", "3000"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


def test_demo_writes_every_output(demo_out):
    for name in FIGURES + OTHER:
        assert (demo_out / name).stat().st_size > 0, name
    for name in FIGURES:
        assert (demo_out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    with open(demo_out / "profiles_skin.csv") as f:
        values = np.array(list(csv.reader(f))[1:], dtype=float)
    assert values.shape[1] == 1 + 3 * 4 and np.all(np.isfinite(values)) and np.all(values >= 0)
    summary = (demo_out / "summary.md").read_text()
    assert "SwissSSS LUT" in summary and "bake_prepass report" in summary


def test_every_exr_is_finite_and_has_every_pass(demo_out):
    from core import exr
    from core import recombine as template
    files = [demo_out / "passes.exr"] + sorted(map(str, glob.glob(str(demo_out / "renders" / "*" / "*.exr"))))
    assert len(files) > 15
    for path in files:
        for name, pixels in exr.read_channels(str(path)).items():
            assert np.all(np.isfinite(pixels)), "{}: {}".format(path, name)
    _, passes = exr.read_passes(str(demo_out / "passes.exr"))
    missing = [source for _, source, _ in template.PASS_INPUTS if source not in passes]
    assert not missing, missing                     # the skin head uses every component
    layers = exr.layers_of(exr.read_channels(str(demo_out / "components.exr")))
    names = set().union(*(set(p) for p in layers.values()))
    assert set(template.FILE_OUTPUT_LAYERS) <= names, set(template.FILE_OUTPUT_LAYERS) - names


def test_the_demo_shows_what_each_figure_claims(demo_out):
    """Non-zero where a figure shows something: back scattering from the rim light, every material
    of Figure 7 with its SSS (a black SSS is a bug, not a look), front/back of layer 1."""
    from core import exr

    def passes(config):
        return exr.read_passes(str(demo_out / "renders" / config / "{}_0001.exr".format(config)))[1]
    skin = passes("skin")
    for component in ("sss1_front", "sss1_back", "sss1_single", "sss2_front", "sss3_back", "specular1", "specular2",
                      "diffuse"):
        assert skin[component][..., :3].max() > 0, component
    for config in ("marble", "ketchup", "dipole", "better_dipole", "qd", "layers1", "layers2", "layers3"):
        p = passes(config)
        assert p["sss_combined"][..., :3].max() > 0 and p["Emit"][..., :3].max() > 0, config
    assert passes("qd")["sss1_back"][..., :3].max() > 0
    assert passes("qd_back_off")["sss1_back"][..., :3].max() == 0
    # Figure 7: ketchup is red (absorbs green and blue), marble near-white
    ketchup = passes("ketchup")["sss_combined"][..., :3].reshape(-1, 3).sum(axis=0)
    marble = passes("marble")["sss_combined"][..., :3].reshape(-1, 3).sum(axis=0)
    assert ketchup[0] > 5 * ketchup[1] and ketchup[0] > 5 * ketchup[2]
    assert marble.min() > 0.7 * marble.max()


def test_table1_has_every_model_with_finite_times(demo_out):
    with open(demo_out / "table1_timings.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["model"] for r in rows] == ["classical dipole", "better dipole", "quantized diffusion"]
    for row in rows:
        for key in ("profiles_s", "prepass_s", "render_s", "frame_s"):
            value = float(row[key])
            assert np.isfinite(value) and value > 0, (row["model"], key)
        assert float(row["frame_s"]) == pytest.approx(float(row["profiles_s"]) + float(row["prepass_s"])
                                                      + float(row["render_s"]), rel=1e-4)
    assert "| quantized diffusion |" in (demo_out / "table1_timings.md").read_text()


def test_demo_rejects_bad_arguments(tmp_path):
    for bad, flag in ((["--size", "2"], "--size"), (["--max-samples", "5"], "--max-samples")):
        proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "demo.py"), "--out", str(tmp_path)] + bad,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode != 0 and flag in proc.stderr


def test_the_regrade_tool_reproduces_figure_1_from_the_demo_files(demo_out, tmp_path):
    """What the README promises: tools/swiss_regrade.py with the demo's regrade.json gives regraded.exr."""
    from core import exr
    out = tmp_path / "graded.exr"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "swiss_regrade.py"), str(demo_out / "passes.exr"),
                           "-o", str(out), "--grade", str(demo_out / "regrade.json")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    mine, demo = exr.read_channels(str(out)), exr.read_channels(str(demo_out / "regraded.exr"))
    for name, pixels in demo.items():
        np.testing.assert_allclose(mine[name], pixels, rtol=1e-6, atol=1e-7, err_msg=name)


def test_the_readme_regrade_command_runs_exactly_as_written(demo_out, tmp_path):
    """The README's row for regraded.exr shows a command; run that text with bash from a folder laid
    out like the repository after tools/demo.sh (out/demo, tools, .venv)."""
    import re
    from core import exr
    readme = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    command = next(c for c in re.findall(r"`([^`]*swiss_regrade\.py[^`]*)`", readme) if "out/demo/regrade.json" in c)
    os.makedirs(tmp_path / "out")
    os.symlink(str(demo_out), str(tmp_path / "out" / "demo"))
    for name in ("tools", "core", "profiles", ".venv"):
        os.symlink(os.path.join(ROOT, name), str(tmp_path / name))
    proc = subprocess.run(["bash", "-c", command], cwd=str(tmp_path), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (command, proc.stderr)
    mine, demo = exr.read_channels(str(tmp_path / "graded.exr")), exr.read_channels(str(demo_out / "regraded.exr"))
    for name, pixels in demo.items():
        np.testing.assert_allclose(mine[name], pixels, rtol=1e-6, atol=1e-7, err_msg=name)
