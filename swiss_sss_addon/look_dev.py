"""The look-dev preview: the prepass itself at preview quality, kept current while an artist works.

Why not Cycles' Random Walk, the live preview S(wi)SS had (measured with ``tools/bench_preview.py``,
docs/material.md §5): fitted per layer to the profile's reflectance and mean distance, it renders the
demo head 1.40 / 1.19 / 1.12x the final render (R / G / B) and its ears 2.6 / 1.6 / 1.2x (the
ketchup preset's ears 16x in red). The walk carries light through thin parts and around curvature
that the prepass's profiles do not, so no per-layer colour and radius closes the gap on the face and
the ears at once; and a closure's light never reaches an AOV (Cycles has no shader-to-colour), so it
lands in the diffuse passes, with no single or back scattering. The preview is therefore the prepass
with fewer bake and surface samples (contract ``PREVIEW_BAKE_SAMPLES``, ``PREVIEW_MAX_SAMPLES``):
the same profiles, components, energy cap, light groups and AOVs, so the same passes, within 1.5 %
of the final's means per channel and region, 3.7-6.0x faster.

* ``update_preview(context)``: the preview prepass of every S(wi)SS object of the scene whose results
  are not current (``scene_state.results_not_current``), each in the view layer its prepass sees.
  Results are marked PREVIEW_QUALITY; plain headless renders compute them again at full quality,
  S(wi)SS's own renders always run their own prepass.
* Auto Update (``scene.swiss_sss.auto_preview``, in a window only): a main-thread timer runs it once
  the scene has not changed for ``AUTO_DELAY_S`` while a 3D viewport shows Rendered shading with
  Cycles and no render or bake job runs. A refused or failed update is reported once (console and
  ``last_auto()`` for the panel) and tried again only after an edit changes what the results
  would be made from (``_wanted``: each stale object's prepass hash and scene fingerprint), never
  in a loop.

Objects with no results yet, and materials with Live Preview on, render Cycles' Random Walk.
"""
import time

import bpy

from . import changes
from ..core.contract import PREVIEW_BAKE_SAMPLES, PREVIEW_MAX_SAMPLES, RENDER_ENGINE
from ..core.errors import SwissSSSError

AUTO_POLL_S = 0.25          # how often the timer looks
AUTO_DELAY_S = 0.75         # the scene unchanged this long before an update (a dragged slider: none)
AUTO_SLOW_S = 8.0           # an update slower than this switches Auto Update off (the UI waits for it)

_auto = {"seen": None, "since": 0.0, "checked": None, "last": None, "viewport": False, "tried": None}


def stale_objects(scene, objects=None):
    """[(object name, why)] of the scene's S(wi)SS objects whose results are not current (only
    those named in ``objects`` when given)."""
    from . import scene_state  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    stale = scene_state.results_not_current(scene)
    if objects is not None:
        names = {getattr(obj, "name", obj) for obj in objects}
        stale = [row for row in stale if row[0] in names]
    return stale


def update_preview(context=None, objects=None):
    """The preview prepass of the objects whose results are not current; a prepass report with
    "updated" (names; [] when everything was current) and "quality"."""
    from . import prepass  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    context = context or bpy.context
    scene = context.scene
    _auto["last"] = None               # a new try: the panel's last Auto Update line is gone
    stale = stale_objects(scene, objects)
    if not stale:
        return {"objects": {}, "warnings": [], "frame": scene.frame_current, "updated": [], "quality": None}
    report = prepass.bake_prepass(context, objects=[scene.objects[name] for name, _why in stale],
                                  samples=PREVIEW_BAKE_SAMPLES, max_samples=PREVIEW_MAX_SAMPLES, preview=True,
                                  write_cache_files=False)
    report["updated"] = sorted(report["objects"])
    return report


# -- Auto Update ---------------------------------------------------------------------------------

def rendered_viewport(window_manager):
    """The first window showing a 3D viewport in Rendered shading, or None."""
    for window in getattr(window_manager, "windows", ()):
        for area in window.screen.areas:
            if area.type == 'VIEW_3D' and any(space.type == 'VIEW_3D' and space.shading.type == 'RENDERED'
                                              for space in area.spaces):
                return window
    return None


def auto_due(generation, now, delay=None):
    """Whether the scene has been still long enough since its last change (changes.generation) and
    was not looked at since: the timer's debounce, kept apart to be testable headless."""
    if generation != _auto["seen"]:
        _auto["seen"], _auto["since"] = generation, now
        return False
    return generation != _auto["checked"] and now - _auto["since"] >= (AUTO_DELAY_S if delay is None else delay)


def auto_update(context, window=None):
    """One look of the Auto Update timer: the preview prepass when it is due. Returns the report
    when one ran, else None."""
    scene = window.scene if window is not None else context.scene
    if scene is None or not scene.swiss_sss.auto_preview or scene.render.engine != RENDER_ENGINE:
        return None
    if any(bpy.app.is_job_running(kind) for kind in ('RENDER', 'OBJECT_BAKE', 'COMPOSITE')):
        return None
    if window is not None and (context.mode != 'OBJECT' or len(getattr(window, "modal_operators", ())) > 0):
        return None                    # edit or paint modes, a grab or a slider held: not now
    if not auto_due(changes.generation(), time.monotonic()):
        return None
    _auto["checked"] = changes.generation()
    stale = stale_objects(scene)
    if not stale:
        return None
    # What the results would have to be made from: a state already tried (the update's own writes,
    # a failed job's cleanup, a refusal) is not tried again; any edit of what matters is a new one.
    key = _wanted(scene, stale)
    if key == _auto["tried"]:
        return None
    _auto["tried"] = key
    start = time.perf_counter()
    try:
        if window is not None:
            with context.temp_override(window=window):
                report = update_preview(bpy.context)
        else:
            report = update_preview(context)
    except (SwissSSSError, RuntimeError, ValueError) as error:   # say it once; the next change tries again
        _auto["last"] = ("refused", str(error))
        print("swiss_sss: Auto Update: {}".format(error), flush=True)
        return None
    seconds = time.perf_counter() - start
    if report["updated"]:
        _auto["last"] = ("updated", "{} at preview quality in {:.1f} s".format(", ".join(report["updated"]), seconds))
        if seconds > AUTO_SLOW_S:
            scene.swiss_sss.auto_preview = False
            _auto["last"] = ("paused", "the preview prepass took {:.1f} s (over {:.0f} s): Auto Update is off; press "
                                       "Update Preview when an edit is done".format(seconds, AUTO_SLOW_S))
            print("swiss_sss: Auto Update: " + _auto["last"][1], flush=True)
        for warning in report["warnings"]:
            print("swiss_sss: Auto Update: warning: {}".format(warning), flush=True)
    # The prepass's own writes are changes too: what they bumped is looked at once, current.
    return report


def _wanted(scene, stale):
    """For each stale object: its name, the prepass hash its results need and the scene fingerprint
    they would carry (scene_state: what Update Preview would compute from)."""
    from . import prepass_scene, scene_state  # lazy: Blender start-up time (swiss_sss_addon/__init__.py)
    key, shared = [], {}                # the scene part once per view layer, as results_not_current does
    for name, _why in stale:
        obj = scene.objects.get(name)
        if obj is None:
            continue
        layer = prepass_scene.view_layer_of(scene, obj)
        if layer.name not in shared:
            shared[layer.name] = scene_state.scene_digest(scene, layer)
        key.append((name, scene_state.object_digest(obj)[0],
                    scene_state.scene_fingerprint(scene, obj, layer, shared=shared[layer.name])))
    return tuple(key)


def last_auto():
    """(what, detail) of the last Auto Update that did something, or None: the panel's line."""
    return _auto["last"]


def _tick():
    try:
        window = rendered_viewport(bpy.context.window_manager)
        if (window is not None) != _auto["viewport"]:
            _auto["viewport"], _auto["checked"] = window is not None, None   # shading switched: look again
        if window is not None:
            auto_update(bpy.context, window)
    except Exception as error:  # a timer that raises is dropped by Blender: report once and keep looking
        last = ("failed", "{}: {}".format(type(error).__name__, error))
        if last != _auto["last"]:
            print("swiss_sss: Auto Update failed: " + last[1], flush=True)
        _auto["last"] = last
    return AUTO_POLL_S


def install():
    """The Auto Update timer, in a window only (headless has no viewport and no event loop)."""
    if not bpy.app.background and not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=AUTO_POLL_S, persistent=True)


def uninstall():
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    _auto.update(seen=None, since=0.0, checked=None, last=None, viewport=False, tried=None)
