"""Run inside a real Blender with a window (SWISS_SSS_XVFB=1 .venv/blender/blender shot.blend -P this -- OUT.json).

What a look-dev artist does: the largest area becomes a 3D viewport in Rendered shading (Cycles), Auto
Update Preview on (its default); the shot's cube has no prepass results. Auto Update (the extension's
own timer, swiss_sss_addon.look_dev) must bring them current at preview quality by itself; then the
light is made brighter (a depsgraph change) and it must do so again. Each step's state goes to
OUT.json, and Blender quits. Used by tests/executable/test_blender_ui.py.
"""
import importlib
import json
import os
import sys
import time

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import swiss_render  # noqa: E402  (the working tree as the package swiss_sss_worktree)

OUT = sys.argv[sys.argv.index("--") + 1]
TIMEOUT_S = 120.0
package = swiss_render._worktree_package()
package.register()
api = importlib.import_module(package.__name__ + ".swiss_sss_addon.api")
look_dev = importlib.import_module(package.__name__ + ".swiss_sss_addon.look_dev")
report = {"steps": [], "auto_preview": None}
state = {"step": "start", "since": time.monotonic()}


def snapshot(scene):
    cube = bpy.data.objects["Cube"]
    return {"not_current": [list(row) for row in api.results_not_current(scene)],
            "preview_quality": bool(api.preview_quality(cube)), "last": look_dev.last_auto(),
            "energy": bpy.data.objects["Light"].data.energy, "seconds": time.monotonic() - state["since"]}


def finish():
    with open(OUT, "w") as handle:
        json.dump(report, handle, indent=1)
    bpy.ops.wm.quit_blender()


def tick():
    scene = bpy.context.scene
    if state["step"] == "start":
        window = bpy.context.window_manager.windows[0]
        area = max(window.screen.areas, key=lambda a: a.width * a.height)
        area.type = 'VIEW_3D'
        area.spaces[0].shading.type = 'RENDERED'
        report["auto_preview"] = bool(scene.swiss_sss.auto_preview)
        report["steps"].append(dict(snapshot(scene), step="rendered viewport"))
        state.update(step="first", since=time.monotonic())
        return 0.5
    current = not api.results_not_current(scene) and api.preview_quality(bpy.data.objects["Cube"])
    if current or time.monotonic() - state["since"] > TIMEOUT_S:
        report["steps"].append(dict(snapshot(scene), step=state["step"]))
        if state["step"] == "first" and current:
            bpy.data.objects["Light"].data.energy *= 2.0       # the artist brightens the key light
            state.update(step="relit", since=time.monotonic())
            return 0.5
        finish()
        return None
    return 0.5


bpy.app.timers.register(tick, first_interval=2.0)
