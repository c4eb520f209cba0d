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

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BLENDER = os.environ.get("SWISS_SSS_BLENDER", "")
SCRIPT = os.path.join(ROOT, "tools", "swiss_render.py")

MAKE_SCENE = """
import importlib, sys, bpy
sys.path.insert(0, {tools!r})
import swiss_render
package = swiss_render._worktree_package()
package.register()
api = importlib.import_module(package.__name__ + ".swiss_sss_addon.api")
scene = bpy.context.scene
scene.render.engine = 'CYCLES'
scene.cycles.device = 'CPU'
scene.cycles.samples = 16
scene.cycles.seed = 3
scene.cycles.use_denoising = False         # Debian's build has no OpenImageDenoise
scene.render.resolution_x = scene.render.resolution_y = 32
scene.frame_start, scene.frame_end = 1, 2
light = bpy.data.objects["Light"]
for frame, energy in ((1, 300.0), (2, 900.0)):
    light.data.energy = energy
    light.data.keyframe_insert("energy", frame=frame)
api.setup_material(bpy.data.objects["Cube"], preset="skin")
bpy.ops.wm.save_as_mainfile(filepath={blend!r})
package.unregister()
"""


def blender(*args, cwd=None, timeout=600):
    return subprocess.run([BLENDER, "-b"] + list(args), cwd=cwd or ROOT, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exe")
    blend = str(folder / "shot.blend")
    made = blender("--python-exit-code", "1", "--python-expr",
                   MAKE_SCENE.format(tools=os.path.join(ROOT, "tools"), blend=blend))
    assert made.returncode == 0 and os.path.isfile(blend), made.stdout[-3000:] + made.stderr[-3000:]
    return blend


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
