"""The README's demo command runs end to end at a tiny size and writes finite outputs."""
import csv
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

pytestmark = pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs the bpy module")


def test_demo_writes_every_output(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "demo.py"), "--out", str(out),
                           "--size", "24", "--samples", "2", "--prepass-samples", "1", "--max-samples", "3000"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for name in ("beauty.png", "beauty_preview.png", "profiles_skin.png", "profiles_skin.csv", "summary.md",
                 "demo.blend"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "profiles_skin.csv") as f:
        rows = list(csv.reader(f))
    values = np.array(rows[1:], dtype=float)
    assert values.shape[1] == 1 + 3 * 4 and np.all(np.isfinite(values)) and np.all(values >= 0)
    assert (out / "beauty.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = (out / "summary.md").read_text()
    assert "bake_profiles" in summary and "SwissSSS LUT" in summary and "bake_prepass report" in summary


def test_demo_rejects_bad_arguments(tmp_path):
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "demo.py"), "--out", str(tmp_path),
                           "--size", "2"], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "--size" in proc.stderr
