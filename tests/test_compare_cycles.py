"""tools/compare_cycles.py runs end to end at a tiny size: every output, sane numbers, and Monte
Carlo noise that falls with samples."""
import csv
import importlib.util
import math
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOOL = os.path.join(ROOT, "tools", "compare_cycles.py")

pytestmark = pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs the bpy module")


def test_compare_cycles_writes_every_output(tmp_path):
    out = tmp_path / "compare"
    proc = subprocess.run([sys.executable, TOOL, "--out", str(out), "--size", "16", "--ref-samples", "64",
                           "--calibration", "2,8", "--budget", "0.2", "--prepass-samples", "1",
                           "--ref-prepass-samples", "2", "--repeat", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for name in ("comparison.csv", "comparison.md", "compare_side_by_side.png", "compare_noise_vs_time.png"):
        assert (out / name).stat().st_size > 0, name
    for name in ("compare_side_by_side.png", "compare_noise_vs_time.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    with open(out / "comparison.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["method"] for r in rows} == {"swiss", "random_walk", "burley"}
    for method in ("swiss", "random_walk", "burley"):
        kinds = {r["kind"] for r in rows if r["method"] == method}
        assert {"reference", "calibration", "equal_time"} <= kinds, (method, kinds)
    for r in rows:
        assert (out / r["exr"]).read_bytes()[:4] == b"\x76\x2f\x31\x01", r["exr"]      # OpenEXR magic
        seconds = float(r["render_s"])
        assert math.isfinite(seconds) and seconds > 0, r
        assert math.isfinite(float(r["prepass_s"])) and float(r["prepass_s"]) >= 0, r
        assert math.isfinite(float(r["mean"])) and float(r["mean"]) > 0, r
        if r["method"] == "swiss":
            assert float(r["prepass_s"]) > 0, r
        if r["kind"] == "reference":
            assert r["rmse"] == "", r
        else:
            assert math.isfinite(float(r["rmse"])) and float(r["rmse"]) >= 0, r
            assert math.isfinite(float(r["rel_rmse"])) and float(r["rel_rmse"]) >= 0, r
    # Random Walk: 4x the samples (independent of the reference's seed) must give less noise
    # (expected ratio ~2; 2 vs 8 spp against a 64 spp reference).
    rw = {int(r["samples"]): float(r["rmse"]) for r in rows if r["method"] == "random_walk" and r["kind"] == "calibration"}
    assert rw[8] < rw[2], rw
    table = (out / "comparison.md").read_text()
    assert "Random Walk" in table and "Christensen–Burley" in table and "S(wi)SS" in table


@pytest.mark.parametrize("flags, flag", [(["--size", "2"], "--size"), (["--budget", "0"], "--budget"),
                                         (["--ref-samples", "4"], "--ref-samples"),
                                         (["--calibration", "8,2"], "--calibration")])
def test_compare_cycles_rejects_bad_arguments(tmp_path, flags, flag):
    proc = subprocess.run([sys.executable, TOOL, "--out", str(tmp_path)] + flags,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and flag in proc.stderr, proc.stderr
