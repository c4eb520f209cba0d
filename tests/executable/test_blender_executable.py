"""The batch command line through a real ``blender`` executable: exit status a farm can trust,
frames and the recombine template built by that Blender, and the same frames as the bpy module.

The scene is made by the executable itself (a .blend from a newer Blender may not open in 4.3).
Each ``blender`` call is a subprocess through the wrapper (arguments and exit status passed through).
"""
import os
import subprocess
import sys

import numpy as np
import pytest

from core import exr

from .conftest import BLENDER, ROOT, blender

SCRIPT = os.path.join(ROOT, "tools", "swiss_render.py")


def test_the_executable_is_a_real_blender_below_4_5():
    result = subprocess.run([BLENDER, "--version"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.startswith("Blender 4."), result.stdout[:200]


def test_exit_status_a_farm_can_trust(shot, tmp_path):
    """Blender itself exits 0 on an uncaught exception unless --python-exit-code is given (measured
    here); the documented commands pass it, and the script's own statuses (2 bad arguments, 1 a
    failed frame) come through."""
    raised = "raise RuntimeError('on purpose')"
    assert blender("--python-expr", raised).returncode == 0                       # Blender's default
    assert blender("--python-exit-code", "1", "--python-expr", raised).returncode == 1
    bad = blender(shot, "--python-exit-code", "1", "-P", SCRIPT, "--", "--out", str(tmp_path), "--frames", "3-1")
    assert bad.returncode == 2 and "swiss_render: error: bad frame range" in bad.stderr, bad.stderr[-2000:]
    failed = blender(shot, "--python-exit-code", "1", "-P", SCRIPT, "--", "--out", str(tmp_path / "f"),
                     "--frames", "1", "--from-prepass", str(tmp_path))
    assert failed.returncode == 1, failed.stdout[-2000:]
    assert "frame 1 [1/1] FAILED" in failed.stdout and "has no valid prepass cache" in failed.stdout


def test_frames_and_recombine_template_match_the_bpy_module(shot, tmp_path):
    """blender -b shot.blend -P tools/swiss_render.py renders both frames with the prepass; the
    recombine group (Mix nodes below 4.5) gives Combined back at unit weights; the bpy module renders
    the same file to the same SSS within Cycles' noise (16 spp, means over 32×32 px)."""
    out = str(tmp_path / "exe")
    run = blender(shot, "--python-exit-code", "1", "-P", SCRIPT, "--", "--out", out, "--frames", "1-2",
                  "--prepass-samples", "2", "--max-samples", "2000")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "2 rendered, 0 skipped, 0 failed" in run.stdout
    module_out = str(tmp_path / "module")
    module = subprocess.run([sys.executable, "-m", "tools.swiss_render", shot, "--out", module_out, "--frames", "1-2",
                             "--prepass-samples", "2", "--max-samples", "2000"], cwd=ROOT, capture_output=True,
                            text=True, timeout=600)
    assert module.returncode == 0, module.stdout[-3000:] + module.stderr[-3000:]
    means = {}
    for frame in (1, 2):
        for label, folder in (("exe", out), ("module", module_out)):
            _, passes = exr.read_passes(os.path.join(folder, "shot_{:04d}.exr".format(frame)))
            means[label, frame] = {k: float(passes[k][..., :3].mean()) for k in ("sss1_front", "sss_combined")}
            components = exr.read_channels(os.path.join(folder, "shot_{:04d}_components.exr".format(frame)))
            check = np.stack([components["Check." + c] for c in "RGB"], -1)
            image = np.stack([components["Image." + c] for c in "RGB"], -1)
            assert np.all(np.isfinite(image)) and image.max() > 0
            assert np.abs(check).max() <= 1e-6 * image.max(), (label, frame, float(np.abs(check).max()))
        for key in ("sss1_front", "sss_combined"):
            exe, mod = means["exe", frame][key], means["module", frame][key]
            assert exe > 0 and abs(exe - mod) <= 0.05 * mod, (frame, key, exe, mod)   # noise of 16 spp
    assert means["exe", 2]["sss1_front"] > 2 * means["exe", 1]["sss1_front"]          # the light triples


def test_the_openjd_job_runs_with_the_executable(shot, tmp_path):
    """farm/openjd with Launcher=blender: every task is `blender -b FILE --python-exit-code 1 -P
    tools/swiss_render.py -- …` on the real executable; Verify reads every frame back."""
    openjd = os.path.join(os.path.dirname(sys.executable), "openjd")
    out = str(tmp_path / "job")
    values = ["BlendFile=" + shot, "OutputDir=" + out, "SwissSSSDir=" + ROOT, "FrameStart=1", "FrameEnd=2",
              "ChunkSize=1", "Launcher=blender", "Executable=" + BLENDER, "CheckPython=" + sys.executable,
              "PrepassSamples=2", "MaxSamples=2000"]
    job = subprocess.run([openjd, "run", os.path.join(ROOT, "farm", "openjd", "template.yaml"), "--step", "Verify",
                          "--run-dependencies"] + [a for v in values for a in ("-p", v)], cwd=ROOT,
                         capture_output=True, text=True, timeout=900)
    assert job.returncode == 0, job.stdout[-4000:] + job.stderr[-2000:]
    assert "swiss_verify: 2 of 2 frames complete" in job.stdout
    assert "Blender 4." in job.stdout                  # the tasks ran the executable, not the bpy module


def test_the_platform_zip_installs_from_the_command_line_and_renders(shot, tmp_path):
    """The linux-x64 zip (bundled numba, llvmlite, OpenEXR wheels) installed with `blender --command
    extension install-file` into a fresh user folder, then the documented --python-expr command of
    the installed extension: frames rendered, the bundled numba loaded, a clean exit."""
    zips = tmp_path / "zips"
    built = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"), "--out", str(zips),
                            "--platform", "linux-x64"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    (archive,) = [str(p) for p in zips.glob("swiss_sss-*-linux_x64.zip")]
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    install = subprocess.run([BLENDER, "--command", "extension", "install-file", "-r", "user_default", "-e", archive],
                             cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert install.returncode == 0 and 'Installed "swiss_sss"' in install.stdout, install.stdout + install.stderr
    out = str(tmp_path / "frames")
    expr = "import bl_ext.user_default.swiss_sss.swiss_sss_addon.cli as c, sys; sys.exit(c.main())"
    run = subprocess.run([BLENDER, "-b", shot, "--python-exit-code", "1", "--python-expr", expr, "--", "--out", out,
                          "--frames", "1-2", "--prepass-samples", "1", "--max-samples", "2000"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "2 rendered, 0 skipped, 0 failed" in run.stdout
    assert "numba is not available" not in run.stdout + run.stderr                    # the bundled wheel loads
    for frame in (1, 2):
        exr.verify(os.path.join(out, "shot_{:04d}.exr".format(frame)), ("Combined",))

    # What a stock farm plug-in runs (Deadline's Blender plug-in: -a): the installed extension's
    # render guard runs the prepass per frame, so the frames equal swiss_render's within noise.
    plain = str(tmp_path / "plain")           # docs/batch.md §6, as written there
    animation = subprocess.run([BLENDER, "-b", shot, "--python-exit-code", "1", "-o", plain + "/plain_####",
                                "-F", "OPEN_EXR_MULTILAYER", "-a"], cwd=ROOT, env=env, capture_output=True,
                               text=True, timeout=600)
    assert animation.returncode == 0, animation.stdout[-3000:] + animation.stderr[-3000:]
    assert animation.stdout.count("prepass for a plain render") == 2, animation.stdout[-3000:]
    for frame in (1, 2):
        _, guarded = exr.read_passes(os.path.join(plain, "plain_{:04d}.exr".format(frame)))
        _, own = exr.read_passes(os.path.join(out, "shot_{:04d}.exr".format(frame)))
        mine, theirs = (float(p["Combined"][..., :3].mean()) for p in (guarded, own))
        assert abs(mine - theirs) <= 0.05 * theirs, (frame, mine, theirs)          # noise of 16 spp
    # Fail the Frame (a farm whose prepass is a task of its own): exit status 1, no frame written.
    refused = str(tmp_path / "refused")
    failing = subprocess.run([BLENDER, "-b", shot, "--python-exit-code", "1", "--python-expr",
                              "import bpy; bpy.context.scene.swiss_sss.plain_renders = 'FAIL'",
                              "-o", refused + "/f_####", "-a"],
                             cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert failing.returncode == 1, failing.stdout[-3000:] + failing.stderr[-3000:]
    assert "swiss_sss: frame 1 FAILED: the S(wi)SS prepass results are not current (Cube: no prepass results)" \
        in failing.stderr and "tools/swiss_render.py" in failing.stderr, failing.stderr[-3000:]
    assert not os.path.exists(refused) or os.listdir(refused) == []
