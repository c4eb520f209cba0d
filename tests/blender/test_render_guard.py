"""Plain renders (what stock farm plug-ins and F12 run) never render stale S(wi)SS results headless:
the render_pre guard runs the prepass per frame, or fails the frame with exit status 1.

The SSS the frames show is checked against physics, not against the code: light transport is
linear in the light's power, so with a fixed seed every frame's ``sss1_front`` divided by that
frame's light energy is the same number (an animated light 200 -> 1000 W over frames 1-3). Results
left from another frame break that (the control below shows the check can fail).
"""
import os
import subprocess
import sys
import textwrap

import bpy
import numpy as np
import pytest

from .conftest import REPO_ROOT
from .helpers import KNOWN_SSS, core, module, three_layer_scene, write_sss_attributes

pytest.importorskip("OpenEXR")
ENERGIES = {1: 200.0, 2: 600.0, 3: 1000.0}


def guarded_scene():
    """three_layer_scene without results or world, Plain Renders at its default, a light 200 -> 1000 W
    (linear) over frames 1-3, the S(wi)SS passes, multilayer EXR; the current frame is 3."""
    scene, cube = three_layer_scene()
    for name in list(KNOWN_SSS) + ["sss_prepass"]:
        attribute = cube.data.attributes.get(name)
        if attribute is not None:
            cube.data.attributes.remove(attribute)
    scene.swiss_sss.plain_renders = 'PREPASS'
    scene.swiss_sss.prepass_samples = 16       # bake noise ~0.5 % (4.2.23: frame 2's pattern differs)
    scene.world = None                  # the light is the only source: the SSS is proportional to it
    light = bpy.data.objects["Light"]
    for frame in (1, 3):
        light.data.energy = ENERGIES[frame]
        light.data.keyframe_insert("energy", frame=frame)
    action = light.data.animation_data.action
    for fcurve in getattr(action, "fcurves", ()):
        for point in fcurve.keyframe_points:
            point.interpolation = 'LINEAR'
    module("api").setup_passes(scene)
    module("compat").set_multilayer_exr(scene.render.image_settings)
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(3)          # the render starts elsewhere: frame 1 must not see frame 3's light
    return scene, cube


def render_animation(scene, folder):
    scene.render.filepath = os.path.join(folder, "f_")
    bpy.ops.render.render(animation=True)
    means = {}
    for frame in ENERGIES:
        _, passes = core("exr").read_passes(os.path.join(folder, "f_{:04d}.exr".format(frame)))
        means[frame] = float(passes["sss1_front"][..., :3].mean())
    return means


def per_watt(means):
    return np.array([means[f] / ENERGIES[f] for f in sorted(ENERGIES)])


def test_an_animation_render_runs_the_prepass_per_frame(swiss_sss, tmp_path):
    guard = module("render_guard")
    scene, cube = guarded_scene()
    start = len(guard.history)
    means = render_animation(scene, str(tmp_path / "guarded"))
    seen = guard.history[start:]
    assert [(f, a) for f, a, _ in seen] == [(1, "prepass"), (2, "prepass"), (3, "prepass")], seen
    ratio = per_watt(means)
    assert ratio.min() > 0 and ratio.max() / ratio.min() - 1 < 0.02, (means, ratio)   # linear in the light
    # Control: the same render with the results as they are (frame 3's, left by the last prepass) is
    # what a plain render gave before the guard; its SSS does not follow the light.
    scene.swiss_sss.plain_renders = 'OFF'
    stale = per_watt(render_animation(scene, str(tmp_path / "as_is")))
    assert stale.max() / stale.min() > 3, stale


def test_a_still_render_with_current_results_runs_no_prepass(swiss_sss, tmp_path):
    guard, api = module("render_guard"), module("api")
    scene, cube = guarded_scene()
    scene.frame_set(2)
    api.bake_prepass(samples=4)
    assert api.results_not_current(scene) == []
    start = len(guard.history)
    scene.render.filepath = str(tmp_path / "still.exr")
    bpy.ops.render.render(write_still=True)
    assert [(f, a) for f, a, _ in guard.history[start:]] == [(2, "current")]
    bpy.data.objects["Light"].location.x += 0.5           # the light moved since: stale, computed again
    bpy.context.view_layer.update()
    assert api.results_not_current(scene)[0][0] == cube.name
    bpy.ops.render.render(write_still=True)
    assert [(f, a) for f, a, _ in guard.history[start + 1:]] == [(2, "prepass")]
    assert api.results_not_current(scene) == []


def test_live_preview_and_render_as_is_leave_the_results_alone(swiss_sss, tmp_path):
    """Live Preview renders Cycles' subsurface, not the results: nothing to compute. Render As Is
    renders what the objects hold."""
    guard, api = module("render_guard"), module("api")
    scene, cube = guarded_scene()
    material = cube.material_slots[0].material
    api.configure(material, {"live_preview": True})
    assert api.results_not_current(scene) == []
    api.configure(material, {"live_preview": False})
    assert api.results_not_current(scene) == [(cube.name, "no prepass results")]
    scene.swiss_sss.plain_renders = 'OFF'
    start = len(guard.history)
    scene.render.filepath = str(tmp_path / "as_is.exr")
    bpy.ops.render.render(write_still=True)
    assert [(f, a) for f, a, _ in guard.history[start:]] == [(3, "as is")]
    assert api.results_not_current(scene) == [(cube.name, "no prepass results")]


def test_the_render_commands_run_their_own_prepass_without_the_guard(swiss_sss, tmp_path):
    """render_frames with prepass=False renders the results the objects hold (the user chose
    that), even with Plain Renders at Run the Prepass: the same SSS as a plain render of them as
    they are."""
    guard, batch = module("render_guard"), module("batch")
    scene, cube = guarded_scene()
    write_sss_attributes(cube)                                  # hand-written, not this frame's prepass
    scene.swiss_sss.plain_renders = 'PREPASS'
    start = len(guard.history)
    report = batch.render_frames(scene, [1], str(tmp_path / "own"), name="own", prepass=False)
    assert report["rendered"] == [1] and guard.history[start:] == []
    _, own = core("exr").read_passes(report["files"][1]["passes"])
    scene.swiss_sss.plain_renders = 'OFF'
    scene.render.use_compositing = False     # the compositor's File Output would write beside an unsaved file
    scene.frame_set(1)
    scene.render.filepath = str(tmp_path / "as_is.exr")
    bpy.ops.render.render(write_still=True)
    _, as_is = core("exr").read_passes(str(tmp_path / "as_is.exr"))
    assert own["sss1_front"].max() > 0
    assert np.allclose(own["sss1_front"], as_is["sss1_front"], rtol=0, atol=1e-6)


SUBPROCESS = textwrap.dedent("""
    import os, sys
    sys.path.insert(0, os.path.join({root!r}, "tools"))
    import bpy, _extension
    handle = _extension.enable(bpy, "swiss_guard", _extension.stable_repo_dir("swiss_sss_guard"))
    api = __import__(handle.package + ".swiss_sss_addon.api", fromlist=["api"])
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'; scene.cycles.samples = 1; scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.frame_start, scene.frame_end = 1, 2
    cube = bpy.data.objects["Cube"]
    api.setup_material(cube, preset="skin")
    scene.swiss_sss.plain_renders = {mode!r}
    scene.swiss_sss.prepass_samples = 1
    if {share!r}:                     # a prepass that must refuse: a contract name taken by a user attribute
        cube.data.attributes.new("sss1_front", 'FLOAT', 'EDGE')
    scene.render.filepath = os.path.join({out!r}, "f_")
    bpy.ops.render.render(animation=True)
    print("RENDER RETURNED")
    _extension.disable(bpy, handle)
""")


@pytest.mark.parametrize("mode, share, reason", [
    ('FAIL', False, "Plain Renders is set to Fail the Frame"),
    ('PREPASS', True, "the prepass failed: SwissSSSError: mesh 'Cube' already has an attribute 'sss1_front'"),
])
def test_a_frame_without_current_results_fails_the_process(tmp_path, mode, share, reason):
    """Fail the Frame, or a prepass that refuses: the process ends with status 1 before frame 1 is
    written, naming the object, the reason, and the S(wi)SS render command and farm templates."""
    out = str(tmp_path / "frames")
    os.makedirs(out)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    script = SUBPROCESS.format(root=REPO_ROOT, mode=mode, share=share, out=out)
    result = subprocess.run([sys.executable, "-c", script], cwd=str(tmp_path), env=env, capture_output=True,
                            text=True, timeout=600)
    text = result.stdout + result.stderr
    assert result.returncode == 1, text[-3000:]
    assert "swiss_sss: frame 1 FAILED: the S(wi)SS prepass results are not current (Cube" in result.stderr, text[-3000:]
    assert reason in result.stderr and "tools/swiss_render.py" in result.stderr and "farm/openjd" in result.stderr
    assert "RENDER RETURNED" not in result.stdout and os.listdir(out) == []
