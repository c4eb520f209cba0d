"""Run inside a real Blender with a window (SWISS_SSS_XVFB=1 .venv/blender/blender shot.blend -P this -- OUT.json).

It does what an artist does, from a timer on the main thread (the UI's event loop):
1. F12 (``render.render('INVOKE_DEFAULT')``: a render job in its own thread) on a scene whose
   S(wi)SS results are not current;
2. Render > S(wi)SS Prepass + Render Image (``swiss_sss.render_image`` invoked the same way);
then writes what the render guard saw (its history), which thread ran its handlers, and whether the
results are current, to OUT.json, and quits. Used by tests/executable/test_blender_ui.py.
"""
import importlib
import json
import os
import sys
import threading

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import swiss_render  # noqa: E402  (the working tree as the package swiss_sss_worktree)

OUT = sys.argv[sys.argv.index("--") + 1]
package = swiss_render._worktree_package()
package.register()
api = importlib.import_module(package.__name__ + ".swiss_sss_addon.api")
guard = importlib.import_module(package.__name__ + ".swiss_sss_addon.render_guard")
report = {"steps": [], "threads": []}


def watch(scene, *_args):
    report["threads"].append(threading.current_thread() is threading.main_thread())


bpy.app.handlers.render_pre.append(watch)
steps = ["f12", "render_image", "done"]


def window_context():
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    return {"window": window, "screen": window.screen, "area": area}


def tick():
    if bpy.app.is_job_running('RENDER'):
        return 0.5
    scene = bpy.context.scene
    if report["steps"]:
        report["steps"][-1]["after"] = {"history": [list(entry) for entry in guard.history],
                                        "not_current": api.results_not_current(scene)}
    step = steps.pop(0)
    if step == "done":
        bpy.app.handlers.render_pre.remove(watch)
        with open(OUT, "w") as handle:
            json.dump(report, handle, indent=1)
        bpy.ops.wm.quit_blender()
        return None
    record = {"step": step, "before": {"not_current": api.results_not_current(scene)}}
    with bpy.context.temp_override(**window_context()):
        if step == "f12":
            record["result"] = sorted(bpy.ops.render.render('INVOKE_DEFAULT'))
        else:
            record["result"] = sorted(bpy.ops.swiss_sss.render_image('INVOKE_DEFAULT'))
    report["steps"].append(record)
    return 2.0          # the popup timer (0.5 s) runs in between


bpy.app.timers.register(tick, first_interval=2.0)
