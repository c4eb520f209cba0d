"""The Open Job Description job (farm/openjd, what AWS Deadline Cloud runs) run for real with
``openjd-cli``: the template validates, ``openjd run`` computes the prepass per chunk, renders
every frame from those caches and verifies them; a frame that fails fails the job.

The job's tasks run ``tools/swiss_render.py`` with this environment's Python (the bpy module:
Launcher=python); tests/executable runs the same job with the real executable.
"""
import json
import os
import subprocess
import sys

import bpy
import pytest

from .conftest import REPO_ROOT
from .helpers import three_layer_scene

pytest.importorskip("OpenEXR")
TEMPLATE = os.path.join(REPO_ROOT, "farm", "openjd", "template.yaml")
OPENJD = os.path.join(os.path.dirname(sys.executable), "openjd")


def openjd(*args, timeout=900):
    return subprocess.run([OPENJD] + list(args), cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout)


def bundle_values():
    """The bundle's parameter_values.yaml (Deadline's list form) as -p arguments for openjd-cli."""
    import yaml
    with open(os.path.join(os.path.dirname(TEMPLATE), "parameter_values.yaml"), encoding="utf-8") as handle:
        values = yaml.safe_load(handle)["parameterValues"]
    return [a for item in values for a in ("-p", "{}={}".format(item["name"], item["value"]))]


def run_job(blend, out, frame_end=3, chunk=2):
    return openjd("run", TEMPLATE, "--step", "Verify", "--run-dependencies", *bundle_values(),
                  "-p", "BlendFile=" + blend, "-p", "OutputDir=" + out, "-p", "SwissSSSDir=" + REPO_ROOT,
                  "-p", "FrameEnd={}".format(frame_end), "-p", "ChunkSize={}".format(chunk),
                  "-p", "Launcher=python", "-p", "Executable=" + sys.executable, "-p", "CheckPython=" + sys.executable,
                  "-p", "PrepassSamples=1", "-p", "MaxSamples=3000")


def saved_shot(folder):
    scene, cube = three_layer_scene()
    scene.frame_start, scene.frame_end = 1, 3
    blend = str(folder / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    return blend, cube


def test_the_job_bundle_passes_openjd_check():
    result = openjd("check", TEMPLATE)
    assert result.returncode == 0 and "passes validation checks" in result.stdout, result.stdout + result.stderr
    folder = os.path.dirname(TEMPLATE)
    assert sorted(os.listdir(folder)) == ["asset_references.yaml", "parameter_values.yaml", "template.yaml"]


def test_openjd_runs_prepass_render_and_verify_for_every_frame(swiss_sss, tmp_path):
    blend, _cube = saved_shot(tmp_path)
    out = str(tmp_path / "job")
    job = run_job(blend, out)
    assert job.returncode == 0, job.stdout[-4000:] + job.stderr[-2000:]
    # 3 frames in chunks of 2: two Prepass tasks, two Render tasks, one Verify task
    assert job.stdout.count("prepass cached already") == 0
    assert job.stdout.count("swiss_sss: done: 2 computed") == 1 and job.stdout.count("swiss_sss: done: 1 computed") == 1
    assert job.stdout.count("swiss_sss: done: 2 rendered") == 1 and job.stdout.count("swiss_sss: done: 1 rendered") == 1
    caches = sorted(os.listdir(os.path.join(out, "prepass", "Cube")))
    assert caches == ["000001.exr", "000002.exr", "000003.exr"]
    manifest = json.load(open(os.path.join(out, "frames", "regrade_inputs.json")))
    assert sorted(manifest["frames"]) == ["1", "2", "3"] and manifest["broken"] == {}
    for paths in manifest["frames"].values():
        assert os.path.isfile(paths["passes"]) and os.path.isfile(paths["components"])
    assert "swiss_verify: 3 of 3 frames complete" in job.stdout


def test_a_failing_frame_fails_the_job(swiss_sss, tmp_path):
    """Frame 3's only S(wi)SS object is hidden from rendering (keyframed): its prepass is refused,
    the Prepass task of chunk 3-3 exits 1, and the job fails before anything renders from it."""
    blend, cube = saved_shot(tmp_path)
    for frame, hidden in ((2, False), (3, True)):
        cube.hide_render = hidden
        cube.keyframe_insert("hide_render", frame=frame)
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    out = str(tmp_path / "job")
    job = run_job(blend, out)
    assert job.returncode != 0, job.stdout[-3000:]
    assert "frame 3 [1/1] FAILED" in job.stdout, job.stdout[-3000:]
    assert not os.path.exists(os.path.join(out, "frames", "regrade_inputs.json"))
