"""F12 in a real Blender window (Xvfb, Mesa's software OpenGL; ``SWISS_SSS_XVFB=1`` for the wrapper).

In the UI the render handlers run in the render job's thread, where a prepass crashes Blender
(measured, BLENDER_NOTES P15): F12 on stale results must render, warn in the console and with a
popup, and change nothing; Render > S(wi)SS Prepass + Render Image runs the prepass on the main
thread first and renders current results. The session itself is tests/executable/ui_session.py.
In a Rendered viewport Auto Update Preview runs the preview prepass by itself, from its own timer,
after the shot opens and again after the light changes (tests/executable/ui_auto_preview.py).
"""
import json
import os
import subprocess

from .conftest import BLENDER, ROOT


def _session(script, shot, tmp_path):
    """Run tests/executable/<script> in a real window on the shot; (its JSON report, the process)."""
    out = str(tmp_path / (os.path.splitext(script)[0] + ".json"))
    env = dict(os.environ, SWISS_SSS_XVFB="1", BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    run = subprocess.run([BLENDER, shot, "--python-exit-code", "1", "-P",
                          os.path.join(ROOT, "tests", "executable", script), "--", out],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and os.path.isfile(out), run.stdout[-3000:] + run.stderr[-3000:]
    with open(out) as handle:
        return json.load(handle), run


def test_f12_warns_and_prepass_render_image_renders_current_results(shot, tmp_path):
    report, run = _session("ui_session.py", shot, tmp_path)
    f12, render_image = report["steps"]
    assert report["threads"] == [False, False]          # both renders' handlers: the render thread
    assert f12["before"]["not_current"] == [["Cube", "no prepass results"]]
    actions = [entry[1] for entry in f12["after"]["history"]]
    assert actions == ["stale in the UI", "shown in the UI"], f12["after"]["history"]
    assert "Render > S(wi)SS Prepass + Render Image" in f12["after"]["history"][0][2]
    assert "swiss_sss: warning: frame 1: the S(wi)SS prepass results are not current" in run.stdout
    assert f12["after"]["not_current"] == f12["before"]["not_current"]       # nothing changed by F12
    assert render_image["after"]["not_current"] == []
    assert [entry[1] for entry in render_image["after"]["history"][len(actions):]] == ["current"]


def test_auto_update_keeps_a_rendered_viewport_current(shot, tmp_path):
    report, _run = _session("ui_auto_preview.py", shot, tmp_path)
    start, first, relit = report["steps"]
    assert report["auto_preview"] is True                                   # on by default
    assert start["not_current"] == [["Cube", "no prepass results"]]
    assert first["step"] == "first" and first["not_current"] == [] and first["preview_quality"], first
    assert first["last"][0] == "updated"
    assert relit["step"] == "relit" and relit["energy"] == 2 * first["energy"]
    assert relit["not_current"] == [] and relit["preview_quality"], relit
