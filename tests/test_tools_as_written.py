"""Every tools/ script the docs name runs as written (`tools/demo.py --help`, not only
`.venv/bpy53/bin/python tools/demo.py`): it has a shebang and the exec bit, and started by the
system's Python (the shebang's `python3`, without bpy or numpy) it re-runs itself with the
project's environment (tools/_env.py)."""
import glob
import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = [os.path.join(ROOT, "README.md")] + glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True)
HELP = ("bench_bake", "bench_fingerprint", "bench_gather", "bench_instances", "bench_production", "bench_specular", "bench_light_groups", "bench_preview", "gen_truth_scenes", "bench_accuracy", "compare_principled", "bench_prepass", "bench_temporal", "bench_profiles", "compare_cycles", "demo", "gen_parameter_docs",
        "gen_reference_data", "gen_near_source_fit", "bench_frame", "swiss_regrade", "swiss_render", "swiss_verify", "build_extension")


def documented_scripts():
    text = "\n".join(open(path, encoding="utf-8").read() for path in DOCS)
    return sorted(set(re.findall(r"tools/([A-Za-z_]+)\.py", text)))


@pytest.mark.parametrize("name", documented_scripts())
def test_every_documented_script_has_a_shebang_and_the_exec_bit(name):
    path = os.path.join(ROOT, "tools", name + ".py")
    assert os.path.isfile(path), "the docs name tools/{}.py, which does not exist".format(name)
    with open(path, encoding="utf-8") as handle:
        assert handle.readline().startswith("#!/usr/bin/env python3"), path
    assert os.access(path, os.X_OK), path


@pytest.mark.parametrize("name", [n for n in HELP if n in documented_scripts()])
def test_a_script_started_as_written_runs_under_the_projects_python(name):
    result = subprocess.run([os.path.join("tools", name + ".py"), "--help"], cwd=ROOT, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "usage:" in result.stdout


def test_the_extension_helper_run_as_written_enables_this_checkout():
    result = subprocess.run([os.path.join("tools", "_extension.py")], cwd=ROOT, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "enabled bl_ext.swiss_check.swiss_sss from " + ROOT in result.stdout
