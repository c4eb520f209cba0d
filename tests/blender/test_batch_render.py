"""Batch rendering: the per-frame loop, reruns that skip, the operator and both command lines.

The SSS is written by a stand-in prepass (the contract attributes scaled by the light's evaluated
energy), so the test needs no particular prepass and checks the loop's contract: frame_set, then
the prepass on the evaluated frame, then the render. The ``blender -b file -P script -- args``
path is run in-process (no Blender binary here); ``python -m tools.swiss_render`` in a subprocess.
"""
import importlib.util
import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from .conftest import REPO_ROOT
from .helpers import KNOWN_SSS, core, module, three_layer_scene, write_sss_attributes

pytest.importorskip("OpenEXR")
ENERGIES = {1: 200.0, 2: 600.0, 3: 1000.0}


def animated_light_scene():
    scene, cube = three_layer_scene()
    light = bpy.data.objects["Light"]
    for frame in (1, 3):
        light.data.energy = ENERGIES[frame]
        light.data.keyframe_insert("energy", frame=frame)
    for fcurve in light.data.animation_data.action.fcurves if hasattr(light.data.animation_data.action,
                                                                       "fcurves") else ():
        for point in fcurve.keyframe_points:
            point.interpolation = 'LINEAR'
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(1)
    return scene, cube, light


def stand_in_prepass(cube, light, seen):
    def prepass(scene, frame):
        depsgraph = bpy.context.evaluated_depsgraph_get()
        energy = light.evaluated_get(depsgraph).data.energy
        seen.append((frame, round(energy, 3)))
        write_sss_attributes(cube, scale=energy / 1000.0)
    return prepass


def aov_mean(path, name="sss1_front"):
    _, passes = core("exr").read_passes(path)
    return float(passes[name][..., :3].mean())


def test_three_frames_follow_the_light_and_a_rerun_skips(swiss_sss, tmp_path):
    batch = module("batch")
    scene, cube, light = animated_light_scene()
    seen, lines = [], []
    out = str(tmp_path / "frames")
    report = batch.render_frames(scene, [1, 2, 3], out, name="shot", prepass=stand_in_prepass(cube, light, seen),
                                 log=lines.append)
    assert report["rendered"] == [1, 2, 3] and not report["failed"]
    assert [f for f, _ in seen] == [1, 2, 3]
    energies = [e for _, e in seen]
    assert energies[0] == pytest.approx(200.0) and energies[2] == pytest.approx(1000.0)
    assert 200.0 < energies[1] < 1000.0
    means = [aov_mean(report["files"][f]["passes"]) for f in (1, 2, 3)]
    assert means[0] < means[1] < means[2]
    assert means[2] == pytest.approx(means[0] * 5.0, rel=1e-4)  # the AOV is the attribute: linear in energy
    for frame in (1, 2, 3):
        for kind, path in report["files"][frame].items():
            assert os.path.isfile(path), (kind, path)
        assert "sss1_back" in core("exr").layers_of(core("exr").read_channels(
            report["files"][frame]["components"]))[""]
    # The composited beauty is the recombination of the frame's passes (unit weights): the regrade
    # tool on the multilayer EXR gives it back.
    _, frame_passes = core("exr").read_passes(report["files"][2]["passes"])
    beauty = core("exr").read_channels(report["files"][2]["beauty"])
    regraded = core("regrade").regrade(frame_passes)["Image"]
    np.testing.assert_allclose(np.stack([beauty[c] for c in "RGBA"], -1), regraded, atol=1e-4)
    assert sum("frame" in line and "render" in line for line in lines) == 3
    assert not [n for n in os.listdir(out) if "partial" in n or n.startswith(".swiss_sss_tmp")]
    print("batch seconds (prepass, render) per frame:", report["seconds"])

    mtimes = {f: os.path.getmtime(report["files"][f]["passes"]) for f in (1, 2, 3)}
    again = batch.render_frames(scene, [1, 2, 3], out, name="shot", prepass=stand_in_prepass(cube, light, seen),
                                log=lines.append)
    assert again["skipped"] == [1, 2, 3] and again["rendered"] == []
    assert {f: os.path.getmtime(report["files"][f]["passes"]) for f in (1, 2, 3)} == mtimes
    os.remove(report["files"][2]["beauty"])  # an interrupted frame is rendered again
    resumed = batch.render_frames(scene, [1, 2, 3], out, name="shot", prepass=False, log=lines.append)
    assert resumed["rendered"] == [2] and resumed["skipped"] == [1, 3]
    assert scene.frame_current == 1


def test_operator_renders_one_frame_and_refuses_a_bad_range(swiss_sss, tmp_path):
    scene, _, _ = animated_light_scene()
    out = str(tmp_path / "op")
    assert bpy.ops.swiss_sss.render(output_dir=out, frame_start=2, use_prepass=False) == {'FINISHED'}
    assert sorted(os.listdir(out)) == ["Scene_0002.exr", "Scene_0002_beauty.exr",
                                       "Scene_0002_components.exr"]
    with pytest.raises(RuntimeError, match="bad frame range"):
        bpy.ops.swiss_sss.render(output_dir=out, frame_start=3, frame_end=1)
    # Headless there is no dialog: INVOKE_DEFAULT (the button) runs execute with what it was given.
    with pytest.raises(RuntimeError, match="bad frame range"):
        bpy.ops.swiss_sss.render('INVOKE_DEFAULT', output_dir=out, frame_start=3, frame_end=1)


def test_operator_refuses_a_relative_folder_in_an_unsaved_file(swiss_sss, tmp_path, monkeypatch):
    animated_light_scene()
    monkeypatch.chdir(tmp_path)  # where bpy.path.abspath would have put '//swiss_sss_render'
    assert not bpy.data.filepath
    for call in (lambda: bpy.ops.swiss_sss.render(frame_start=2, use_prepass=False),
                 lambda: bpy.ops.swiss_sss.render('INVOKE_DEFAULT', frame_start=2, use_prepass=False),
                 lambda: bpy.ops.swiss_sss.render(output_dir="frames", frame_start=2, use_prepass=False)):
        with pytest.raises(RuntimeError, match="is relative.*save the file first or choose an absolute"):
            call()
    with pytest.raises(RuntimeError, match="not saved"):
        bpy.ops.swiss_sss.render(frame_start=2, use_prepass=False)
    with pytest.raises(RuntimeError, match="no output folder"):
        bpy.ops.swiss_sss.render(output_dir="", frame_start=2, use_prepass=False)
    assert os.listdir(str(tmp_path)) == []


def test_operator_default_folder_is_next_to_the_saved_file(swiss_sss, tmp_path):
    animated_light_scene()
    blend = tmp_path / "shot" / "shot.blend"
    blend.parent.mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    assert bpy.ops.swiss_sss.render('INVOKE_DEFAULT', frame_start=2, use_prepass=False) == {'FINISHED'}
    assert "shot_0002.exr" in os.listdir(str(blend.parent / "swiss_sss_render"))  # named after the file


def _load_script():
    spec = importlib.util.spec_from_file_location("swiss_render_script", os.path.join(REPO_ROOT, "tools",
                                                                                       "swiss_render.py"))
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_blender_dash_p_path_in_process(swiss_sss, tmp_path, capsys):
    """What `blender -b shot.blend -P tools/swiss_render.py -- --out DIR --frames 2` runs: the file
    is loaded, the extension enabled; the script takes the arguments after `--`."""
    cli = module("cli")
    animated_light_scene()
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    out = str(tmp_path / "dash_p")
    argv = ["blender", "-b", blend, "-P", "tools/swiss_render.py", "--", "--out", out, "--frames", "2",
            "--no-prepass"]
    assert cli.argv_from(argv, real_blender=True) == ["--out", out, "--frames", "2", "--no-prepass"]
    assert cli.argv_from(["blender", "-b", blend, "-P", "x.py"], real_blender=True) == []
    assert cli.argv_from(["swiss_render.py", blend, "--out", out]) == [blend, "--out", out]
    script = _load_script()
    assert script.main(cli.argv_from(argv, real_blender=True)) == 0
    assert os.path.isfile(os.path.join(out, "shot_0002.exr"))
    assert script.main(["--out", out, "--frames", "3-1"]) == 2
    assert "bad frame range" in capsys.readouterr().err
    with pytest.raises(cli.UsageError, match="bad frame range"):
        core("cli_args").parse_frames("a-b")
    assert core("cli_args").parse_frames("1-3,8, 5") == [1, 2, 3, 5, 8]


def _python_m(*args, timeout=240):
    env = dict(os.environ, BLENDER_USER_RESOURCES=os.environ.get("BLENDER_USER_RESOURCES", ""))
    return subprocess.run([sys.executable, "-m", "tools.swiss_render"] + list(args), cwd=REPO_ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_python_m_command_line(swiss_sss, tmp_path):
    animated_light_scene()
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    out = str(tmp_path / "cli")
    first = _python_m(blend, "--out", out, "--frames", "1-3", "--no-prepass")
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    assert first.stdout.count("swiss_sss: frame") == 3 and "3 rendered" in first.stdout
    assert len([n for n in os.listdir(out) if n.endswith(".exr")]) == 9
    second = _python_m(blend, "--out", out, "--frames", "1-3", "--no-prepass")
    assert second.returncode == 0 and second.stdout.count("already written, skipped") == 3, second.stdout[-2000:]

    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    for args, message in (([blend, "--out", out, "--frames", "5-2"], "bad frame range"),
                          ([str(tmp_path / "missing.blend"), "--out", out], "no such .blend file"),
                          ([blend, "--out", str(blocker / "sub")], "not writable")):
        result = _python_m(*args)
        assert result.returncode == 2, (args, result.stdout[-1000:], result.stderr[-1000:])
        error_lines = [line for line in result.stderr.splitlines() if line.startswith("swiss_render: error: ")]
        assert len(error_lines) == 1 and message in error_lines[0], result.stderr[-1000:]
        assert "Traceback" not in result.stderr


def test_real_prepass_runs_per_frame(swiss_sss, tmp_path):
    """The extension's own prepass writes the SSS per frame, so the SSS follows the animated light."""
    scene, cube, _ = animated_light_scene()
    for name in list(KNOWN_SSS) + ["sss_prepass"]:  # nothing known in advance: the prepass writes them
        attribute = cube.data.attributes.get(name)
        if attribute is not None:
            cube.data.attributes.remove(attribute)
    lines = []
    report = module("batch").render_frames(scene, [1, 3], str(tmp_path), name="real", log=lines.append,
                                           prepass_options={"samples": 1, "max_samples": 3000})
    assert report["rendered"] == [1, 3] and not report["failed"], (report["failed"], lines[-5:])
    assert not any("no prepass available" in line for line in lines)
    low, high = (aov_mean(report["files"][f]["passes"]) for f in (1, 3))
    assert 0 < low < high, (low, high)
    print("real prepass: sss1_front mean {:.4g} -> {:.4g}; seconds {}".format(low, high, report["seconds"]))


def test_a_failing_frame_is_reported_and_the_others_render(swiss_sss, tmp_path):
    batch = module("batch")
    scene, cube, light = animated_light_scene()
    seen = []
    good = stand_in_prepass(cube, light, seen)

    def flaky(scene, frame):
        if frame == 2:
            raise RuntimeError("prepass exploded on purpose")
        good(scene, frame)

    lines = []
    report = batch.render_frames(scene, [1, 2, 3], str(tmp_path), name="f", prepass=flaky, log=lines.append)
    assert report["rendered"] == [1, 3] and list(report["failed"]) == [2]
    assert "prepass exploded on purpose" in report["failed"][2]
    assert any("frame 2 [2/3] FAILED" in line for line in lines)
    assert not os.path.exists(report["files"][2]["passes"])
    assert not [n for n in os.listdir(str(tmp_path)) if "partial" in n or n.startswith(".swiss_sss_tmp")]
    before = os.path.getmtime(report["files"][1]["passes"])
    again = batch.render_frames(scene, [1, 2, 3], str(tmp_path), name="f", prepass=good, overwrite=True,
                                log=lines.append)
    assert again["rendered"] == [1, 2, 3] and os.path.getmtime(report["files"][1]["passes"]) >= before
    with pytest.raises(batch.BatchError, match="no frames"):
        batch.render_frames(scene, [], str(tmp_path))


def test_command_line_exit_status_is_1_when_a_frame_fails(swiss_sss, tmp_path, monkeypatch):
    cli, batch = module("cli"), module("batch")
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    monkeypatch.setattr(batch, "render_frames", lambda *a, **k: {"failed": {2: "boom"}, "rendered": [1]})
    assert cli.main([blend, "--out", str(tmp_path / "o"), "--frames", "1-2"]) == cli.EXIT_FRAME_FAILED


def test_batch_gives_the_compositor_device_back(swiss_sss, tmp_path):
    """Headless the compositor runs on the CPU for the batch (P6), but the scene keeps the artist's
    device choice afterwards: a batch changes no setting it does not own."""
    scene, cube, light = animated_light_scene()
    if not hasattr(scene.render, "compositor_device"):
        pytest.skip("no compositor device setting in this Blender")
    scene.render.compositor_device = 'GPU'
    seen = []
    report = module("batch").render_frames(scene, [1], str(tmp_path / "device"), name="shot",
                                           prepass=stand_in_prepass(cube, light, seen), log=lambda line: None)
    assert report["rendered"] == [1] and not report["failed"]
    assert scene.render.compositor_device == 'GPU'


def _sss_passes(path):
    _, passes = core("exr").read_passes(path)
    return {name: passes[name][..., :3] for name in ("sss1_front", "sss2_front", "sss3_back", "sss_combined")}


def test_prepass_and_render_as_separate_tasks(swiss_sss, tmp_path):
    """A farm's two steps, each its own process: --prepass-only writes each frame's caches and
    renders nothing; --from-prepass renders from them what the one-process path renders; a frame
    whose cache is missing, or stale after the scene changed, fails with exit 1 naming the object
    and the command that writes it."""
    scene, cube, light = animated_light_scene()
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    cache, frames, one = (str(tmp_path / n) for n in ("cache", "frames", "one"))
    common = ["--frames", "1-2", "--prepass-samples", "1", "--max-samples", "3000"]
    prepass = _python_m(blend, "--out", cache, "--prepass-only", *common)
    assert prepass.returncode == 0, prepass.stdout[-3000:] + prepass.stderr[-3000:]
    assert "2 computed, 0 skipped, 0 failed" in prepass.stdout
    written = sorted(os.path.relpath(os.path.join(d, f), cache) for d, _, fs in os.walk(cache) for f in fs)
    assert written == ["Cube/000001.exr", "Cube/000002.exr"], written       # caches only, no frame
    again = _python_m(blend, "--out", cache, "--prepass-only", *common)
    assert again.returncode == 0 and "0 computed, 2 skipped" in again.stdout, again.stdout[-2000:]

    render = _python_m(blend, "--out", frames, "--from-prepass", cache, "--frames", "1-2")
    assert render.returncode == 0, render.stdout[-3000:] + render.stderr[-3000:]
    both = _python_m(blend, "--out", one, *common)
    assert both.returncode == 0, both.stdout[-3000:] + both.stderr[-3000:]
    for frame in (1, 2):
        split = _sss_passes(os.path.join(frames, "shot_{:04d}.exr".format(frame)))
        whole = _sss_passes(os.path.join(one, "shot_{:04d}.exr".format(frame)))
        for name in split:
            assert split[name].max() > 0, (frame, name)
            # same prepass inputs, same Cycles seed: equal up to the gather's float summation order
            np.testing.assert_allclose(split[name], whole[name], rtol=1e-4, atol=1e-6, err_msg=name)

    missing = _python_m(blend, "--out", frames, "--from-prepass", cache, "--frames", "3")
    assert missing.returncode == 1
    assert "frame 3 [1/1] FAILED" in missing.stdout and "object 'Cube' has no valid prepass cache" in missing.stdout
    assert "Cube/000003.exr: no such file" in missing.stdout and "--prepass-only --out " + cache in missing.stdout
    light.data.animation_data_clear()
    light.data.energy = 50.0                                           # the lighting changed after the prepass
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    stale = _python_m(blend, "--out", frames, "--from-prepass", cache, "--frames", "1", "--overwrite")
    assert stale.returncode == 1 and "made with other inputs" in stale.stdout, stale.stdout[-2000:]
    assert _python_m(blend, "--out", frames, "--from-prepass", str(tmp_path / "nowhere")).returncode == 2


def test_an_unexpected_exception_still_exits_nonzero(swiss_sss, tmp_path, monkeypatch, capsys):
    """Under `blender -b -P` an uncaught exception exits 0 without --python-exit-code: the command
    line turns every exception into exit 1 itself, with the traceback and one error line."""
    cli, batch = module("cli"), module("batch")
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)

    def broken(*args, **kwargs):
        raise KeyError("something nobody expected")

    monkeypatch.setattr(batch, "render_frames", broken)
    assert cli.main([blend, "--out", str(tmp_path / "o")]) == cli.EXIT_FRAME_FAILED
    err = capsys.readouterr().err
    assert "Traceback" in err and "swiss_render: error: KeyError: 'something nobody expected'" in err
