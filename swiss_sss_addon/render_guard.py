"""Plain renders never silently stale: F12, Render Animation, ``blender -b -a`` / ``-f``, a farm
plug-in's ``frame_set`` + ``render`` (docs/batch.md §6).

A ``render_pre`` handler checks, per frame, that every object the prepass computes holds this
frame's results (``scene_state.results_not_current``). What a handler may do there was measured
(BLENDER_NOTES P13, P15):

* headless (``blender -b``, the bpy module) ``render_pre`` runs on the main thread. The view layer
  holds the previous frame's evaluation there; after a ``frame_set`` of the frame being rendered
  the prepass sees this frame and the frame renders its results. ``os._exit(1)`` there ends the
  process with status 1 before the frame is written (a raised exception would not: the frame is
  rendered and Blender exits 0);
* in the UI every render handler runs in the render job's thread, and the prepass there crashes
  Blender (4.3.2: SIGSEGV at its first change of a render setting). There nothing is changed:
  the render goes on, the console says what is stale, and when the main thread runs again a popup
  names it and the command that renders it right (Render > S(wi)SS Prepass + Render Image).

``scene.swiss_sss.plain_renders``: 'PREPASS' (default) the prepass runs headless and a failed one
fails the frame; 'FAIL' a frame without current results fails headless; 'OFF' the objects' results
render as they are. S(wi)SS's own renders (``batch.render_frames``: swiss_render, the farm
templates, Render S(wi)SS Frames) run their prepass themselves, inside ``suspended()``.
"""
import contextlib
import os
import sys
import threading
import time

import bpy

RENDER_COMMANDS = ("render S(wi)SS frames with `blender -b shot.blend --python-exit-code 1 -P tools/swiss_render.py "
                   "-- --out DIR` (docs/batch.md) or the farm templates farm/openjd, farm/flamenco")
RUN_THE_PREPASS = ", or set Render Properties > S(wi)SS > Plain Renders to Run the Prepass"
UI_ADVICE = ("a render started from the UI cannot run the prepass (its handlers run in Blender's render thread): "
             "use Render > S(wi)SS Prepass + Render Image, or Render S(wi)SS Frames for a frame range")
HISTORY_LIMIT = 200
POLL_SECONDS = 0.5

history = []          # (frame, action, detail) per frame the guard saw, newest last: the panel, tests
_pending = []         # UI: messages from the render thread, shown by the main thread's timer
_state = {"suspended": 0, "busy": False}


@contextlib.contextmanager
def suspended():
    """S(wi)SS's own renders: they run the prepass themselves (or were told not to)."""
    _state["suspended"] += 1
    try:
        yield
    finally:
        _state["suspended"] -= 1


def _note(frame, action, detail=""):
    history.append((frame, action, detail))
    del history[:-HISTORY_LIMIT]


def _describe(stale):
    shown = "; ".join("{}: {}".format(name, why) for name, why in stale[:3])
    more = " and {} more object{}".format(len(stale) - 3, "s" if len(stale) > 4 else "") if len(stale) > 3 else ""
    return "the S(wi)SS prepass results are not current ({}{})".format(shown, more)


def _fail(frame, reason, advice=""):
    """The frame fails: the process ends with status 1 before it is written. ``os._exit``, not
    ``sys.exit``: from a render handler sys.exit ends the process on the 4.3.2 executable, but
    hangs the bpy module 4.5.17 and crashes bpy 4.2.23 at exit (measured, BLENDER_NOTES P15); the
    frames written before are complete files (written and closed before their render returned)."""
    _note(frame, "failed", reason)
    message = "swiss_sss: frame {} FAILED: {}; {}{}".format(frame, reason, RENDER_COMMANDS, advice)
    print(message, flush=True)
    print(message, file=sys.stderr, flush=True)
    os._exit(1)


@bpy.app.handlers.persistent
def on_render_pre(scene, *_args):
    if _state["suspended"] or _state["busy"] or not isinstance(scene, bpy.types.Scene):
        return
    settings = getattr(scene, "swiss_sss", None)
    mode = settings.plain_renders if settings is not None else 'PREPASS'
    from . import material  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    if not material.scene_materials(scene):
        return
    if mode == 'OFF':
        _note(scene.frame_current, "as is")
        return
    if threading.current_thread() is not threading.main_thread():
        _render_thread(scene)
        return
    _state["busy"] = True
    try:
        _headless(scene, mode, settings)
    finally:
        _state["busy"] = False


def _headless(scene, mode, settings):
    from . import prepass, scene_state  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    frame = scene.frame_current
    scene.frame_set(frame, subframe=scene.frame_subframe)       # P15: the view layer at this frame
    stale = scene_state.results_not_current(scene, final=True)     # a farm frame: no preview results
    if not stale:
        _note(frame, "current")
        return
    if mode == 'FAIL':
        _fail(frame, _describe(stale) + " and Plain Renders is set to Fail the Frame", RUN_THE_PREPASS)
    samples = settings.prepass_samples if settings is not None else prepass.DEFAULT_SAMPLES
    start = time.perf_counter()
    try:
        report = prepass.bake_scene(scene, samples=samples, use_cache=True)
    except Exception as error:  # any failure fails the frame: never a stale or black frame, exit 0
        _fail(frame, "{}, and the prepass failed: {}: {}".format(_describe(stale), type(error).__name__,
                                                                  str(error).strip()))
    left = scene_state.results_not_current(scene, final=True)
    if left:
        _fail(frame, "after the prepass " + _describe(left))
    seconds = time.perf_counter() - start
    _note(frame, "prepass", "{:.2f} s".format(seconds))
    print("swiss_sss: frame {}: prepass for a plain render ({:.2f} s, {} object{})".format(
        frame, seconds, len(report["objects"]), "" if len(report["objects"]) == 1 else "s"), flush=True)
    for warning in report["warnings"]:
        print("swiss_sss: frame {}: warning: {}".format(frame, warning), flush=True)


def _render_thread(scene):
    """The UI's render job: read only (see the module docstring)."""
    from . import scene_state  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    frame = scene.frame_current
    try:
        stale = scene_state.results_not_current(scene)
    except Exception as error:  # reading in the render thread: report it, never break the render
        stale = [("(scene)", "could not be checked: {}: {}".format(type(error).__name__, error))]
    if not stale:
        _note(frame, "current")
        return
    message = "frame {}: {}; {}".format(frame, _describe(stale), UI_ADVICE)
    _note(frame, "stale in the UI", message)
    print("swiss_sss: warning: " + message, flush=True)
    _pending.append(message)


def _show_pending():
    """Main-thread timer of the UI: the render thread's warnings as one popup."""
    if not _pending:
        return POLL_SECONDS
    messages = list(_pending)
    del _pending[:len(messages)]
    manager = bpy.context.window_manager
    windows = list(manager.windows) if manager is not None else []
    if windows:
        def draw(menu, _context):
            for line in messages[:4]:
                menu.layout.label(text=line[:200])
            if len(messages) > 4:
                menu.layout.label(text="... and {} more frames".format(len(messages) - 4))
        with bpy.context.temp_override(window=windows[0]):
            manager.popup_menu(draw, title="S(wi)SS: this render shows stale SSS", icon='ERROR')
    _note(None, "shown in the UI", messages[-1])
    return POLL_SECONDS


def install():
    bpy.app.handlers.render_pre.append(on_render_pre)
    if not bpy.app.background and not bpy.app.timers.is_registered(_show_pending):
        bpy.app.timers.register(_show_pending, first_interval=POLL_SECONDS, persistent=True)


def uninstall():
    while on_render_pre in bpy.app.handlers.render_pre:
        bpy.app.handlers.render_pre.remove(on_render_pre)
    if bpy.app.timers.is_registered(_show_pending):
        bpy.app.timers.unregister(_show_pending)
