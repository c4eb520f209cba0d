"""Headless batch rendering: per frame the prepass, then the render (DESIGN.md §4 ``render``).

``render_frames(scene, frames, output_dir)`` is an explicit loop (BLENDER_NOTES §7: handlers of an
animation render see un-animated data, and ``write_still`` does not expand ``####``):

    for each frame:  skip if its files exist (unless overwrite)
                     scene.frame_set(frame)        animated lights, cameras, deforming meshes evaluated
                     prepass (swiss_sss_addon.prepass.bake_prepass)
                     render -> <name>_<frame>.exr           multilayer: every pass, AOV and Composite
                            -> <name>_<frame>_beauty.exr    the composited beauty (RGBA)
                            -> <name>_<frame>_components.exr  the File Output: every component

Every file is written under a temporary name and renamed when complete, so an interrupted job
leaves no file that looks finished and a rerun resumes where it stopped. Frames are independent:
any farm manager can split a range over machines (each runs the same command with its frames).
"""
import glob
import os
import shutil
import time

import bpy

from . import compat, compositor, passes, prepass as prepass_module, prepass_cache, render_guard
from ..core import exr, output, settings as plain_settings
from ..core.contract import RENDER_ENGINE
from ..core.errors import BatchError, ExrError
from .material import read_settings, scene_materials


def extension_prepass(options=None):
    """The per-frame prepass callable(scene, frame) of the extension: bake_prepass with ``options``
    on the scene's first view layer; nothing when the scene uses no S(wi)SS material."""
    def run(scene, frame):
        if not scene_materials(scene):
            return None
        return prepass_module.bake_scene(scene, **(options or {}))
    return run


def _file_output_node(scene):
    tree = compat.scene_compositor_tree(scene, create=False)
    if tree is None:
        return None
    return next((n for n in tree.nodes if n.get(compositor.NODE_MARK) == "file_output"), None)


def _remember(scene):
    settings = scene.render.image_settings
    kept = {"filepath": scene.render.filepath, "frame": scene.frame_current,
            "format": {k: getattr(settings, k) for k in ("media_type", "file_format", "color_depth")
                       if hasattr(settings, k)},
            "samples": scene.cycles.samples if hasattr(scene, "cycles") else None}

    def restore():
        scene.render.filepath = kept["filepath"]
        for key in ("media_type", "file_format", "color_depth"):
            if key in kept["format"]:
                try:
                    setattr(settings, key, kept["format"][key])
                except (TypeError, ValueError):
                    pass
        if kept["samples"] is not None:
            scene.cycles.samples = kept["samples"]
        scene.frame_set(kept["frame"])
    return restore


def render_frames(scene, frames, output_dir, name=None, overwrite=False, prepass=True, setup=True,
                  samples=None, prepass_options=None, log=print):
    """Render ``frames`` of ``scene`` into ``output_dir``. ``prepass``: True (the extension's
    prepass, called with ``prepass_options`` such as {"samples": 4}), False (none)
    or a callable(scene, frame). ``setup``: run
    setup_passes and build_compositor first (both idempotent). Returns
    {"rendered": [...], "skipped": [...], "failed": {frame: message}, "files": {frame: paths},
    "seconds": {frame: (prepass, render)}}."""
    frames = _check_job(scene, frames, "no frames to render",
                        "S(wi)SS renders with Cycles only (its node group and passes)")
    output_dir = output.check_output_dir(output_dir)
    name = name or os.path.splitext(os.path.basename(bpy.data.filepath or ""))[0] or scene.name
    report = {"rendered": [], "skipped": [], "failed": {}, "files": {}, "seconds": {}}
    device = getattr(scene.render, "compositor_device", None)    # given back in the finally below
    if setup:
        passes.setup_passes(scene)
        compositor.build_compositor(scene)
    if prepass is True:
        prepass = extension_prepass(prepass_options)
    elif prepass is False:
        prepass = None
    file_output = _file_output_node(scene)
    scratch = output.scratch_dir(output_dir)
    for stale in output.stale_scratch_dirs(output_dir):   # left by a killed job
        shutil.rmtree(stale, ignore_errors=True)
        log("swiss_sss: removed {} (left by a job that no longer runs)".format(stale))
    restore = _remember(scene)
    kept_file_output_dir = compat.file_output_directory(file_output) if file_output is not None else None
    compat.set_multilayer_exr(scene.render.image_settings)
    if samples is not None:
        scene.cycles.samples = int(samples)
    total = len(frames)
    try:
        for index, frame in enumerate(frames, 1):
            paths = output.frame_paths(output_dir, name, frame)
            wanted = [k for k in paths if k != "components" or file_output is not None]
            report["files"][frame] = {k: paths[k] for k in wanted}
            if not overwrite and all(os.path.isfile(paths[k]) for k in wanted):
                broken = _broken_output(paths, wanted)
                if broken is None:
                    report["skipped"].append(frame)
                    log("swiss_sss: frame {} [{}/{}] already written, skipped".format(frame, index, total))
                    continue
                log("swiss_sss: frame {} [{}/{}] rendered again: {}".format(frame, index, total, broken))
            try:
                with render_guard.suspended():     # the prepass is this loop's (or it was told: none)
                    seconds = _render_frame(scene, frame, paths, prepass, file_output, scratch, log)
            except Exception as error:  # one bad frame must not stop the others; reported, exit 1
                message = "{}: {}".format(type(error).__name__, str(error).strip())
                report["failed"][frame] = message
                log("swiss_sss: frame {} [{}/{}] FAILED: {}".format(frame, index, total, message))
                continue
            report["rendered"].append(frame)
            report["seconds"][frame] = seconds
            log("swiss_sss: frame {} [{}/{}] prepass {:.2f} s, render {:.2f} s -> {}".format(
                frame, index, total, seconds[0], seconds[1], paths["passes"]))
    finally:
        if file_output is not None:
            compat.set_file_output_directory(file_output, kept_file_output_dir)
        restore()
        if device is not None and scene.render.compositor_device != device:
            scene.render.compositor_device = device
        shutil.rmtree(scratch, ignore_errors=True)
    log("swiss_sss: done: {} rendered, {} skipped, {} failed".format(
        len(report["rendered"]), len(report["skipped"]), len(report["failed"])))
    return report


def prepass_frames(scene, frames, cache_dir, overwrite=False, prepass_options=None, log=print):
    """The prepass task of a farm job: per frame the prepass, its results written to ``cache_dir``
    (one EXR per object and frame, keyed by the scene fingerprint: prepass_cache) and nothing
    rendered; render_frames with ``prepass=from_cache(cache_dir)`` renders from them, in this
    process or another. A frame whose caches are all valid is skipped unless ``overwrite``.
    Returns {"computed": [...], "skipped": [...], "failed": {frame: message}, "files": {frame:
    {object: path}}, "seconds": {frame: s}}."""
    frames = _check_job(scene, frames, "no frames to compute", "the S(wi)SS prepass bakes with Cycles")
    cache_dir = output.check_output_dir(cache_dir, label="Cache Folder")
    options = dict(prepass_options or {}, cache_dir=cache_dir, use_cache=not overwrite, write_cache_files=True)
    run = extension_prepass(options)
    report = {"computed": [], "skipped": [], "failed": {}, "files": {}, "seconds": {}}
    restore = _remember(scene)
    total = len(frames)
    try:
        for index, frame in enumerate(frames, 1):
            scene.frame_set(frame)
            start = time.perf_counter()
            try:
                result = run(scene, frame)
                objects = result["objects"]
                unwritten = sorted(name for name, info in objects.items()
                                   if not (info.get("cache") or info.get("from_cache")))
                if unwritten:
                    raise RuntimeError("the prepass cache of {} was not written ({})".format(
                        ", ".join(unwritten), "; ".join(w for w in result["warnings"] if "cache" in w) or "no reason"))
            except Exception as error:  # one bad frame must not stop the others; reported, exit 1
                message = "{}: {}".format(type(error).__name__, str(error).strip())
                report["failed"][frame] = message
                log("swiss_sss: frame {} [{}/{}] FAILED: {}".format(frame, index, total, message))
                continue
            seconds = time.perf_counter() - start
            report["seconds"][frame] = seconds
            report["files"][frame] = {name: prepass_cache.cache_path(cache_dir, scene.objects[name], frame)
                                      for name in objects}
            if all(info.get("from_cache") for info in objects.values()):
                report["skipped"].append(frame)
                log("swiss_sss: frame {} [{}/{}] prepass cached already, skipped".format(frame, index, total))
            else:
                report["computed"].append(frame)
                log("swiss_sss: frame {} [{}/{}] prepass {:.2f} s -> {} ({} object{})".format(
                    frame, index, total, seconds, cache_dir, len(objects), "" if len(objects) == 1 else "s"))
    finally:
        restore()
    log("swiss_sss: done: {} computed, {} skipped, {} failed".format(
        len(report["computed"]), len(report["skipped"]), len(report["failed"])))
    return report


def from_cache(cache_dir, options=None):
    """A per-frame prepass for render_frames that takes every object's results from the caches a
    prepass task wrote to ``cache_dir`` and refuses a frame whose cache is missing or stale
    (SwissSSSError naming the object, the file and the command that writes it)."""
    return extension_prepass(dict(options or {}, cache_dir=cache_dir, cache_only=True))


def _check_job(scene, frames, no_frames, why_cycles):
    """The frames as a list, after what every batch job checks before it changes anything: frames
    to do, Cycles as the engine, and S(wi)SS materials that pass their own validation."""
    frames = list(frames)
    if not frames:
        raise BatchError(no_frames)
    if scene.render.engine != RENDER_ENGINE:
        raise BatchError("scene {!r} renders with {}: {}; set Render Engine to Cycles".format(
            scene.name, scene.render.engine, why_cycles))
    _check_materials(scene)
    return frames


def _check_materials(scene):
    """Refuse a job whose S(wi)SS materials hold settings that fail validation (e.g. NaN set by a
    script or a driver): their group keeps older values, so the frames would not show the settings."""
    for material in scene_materials(scene):
        errors = plain_settings.validate(read_settings(material))
        if errors:
            raise BatchError("material {!r}: {}; fix it in the S(wi)SS panel (its warnings list every "
                             "field)".format(material.name, "; ".join(errors[:3])))


def _broken_output(paths, wanted):
    """None when every existing file of a frame is a complete render, else what is wrong."""
    for key in wanted:
        try:
            exr.verify(paths[key], output.REQUIRED_LAYERS[key])
        except ExrError as error:
            return str(error)
    return None


def _render_frame(scene, frame, paths, prepass, file_output, scratch, log):
    # The scratch folder lives from the first frame to the job's end (the finally in render_frames):
    # only its contents are cleared per frame, so a job killed anywhere after its first frame began
    # leaves the folder under its pid and the next job removes it (was: removed and made again per
    # frame, and a kill between the two left nothing to say the job had died there)
    shutil.rmtree(os.path.join(scratch, "components"), ignore_errors=True)
    os.makedirs(scratch, exist_ok=True)
    scene.frame_set(frame)
    start = time.perf_counter()
    if prepass is not None:
        prepass(scene, frame)
    prepass_seconds = time.perf_counter() - start
    if file_output is not None:
        compat.set_file_output_directory(file_output, os.path.join(scratch, "components"))
    temporary = output.partial_path(paths["passes"])
    scene.render.filepath = temporary
    start = time.perf_counter()
    result = bpy.ops.render.render(write_still=True, scene=scene.name)
    if 'FINISHED' not in result or not os.path.isfile(temporary):
        raise RuntimeError("the render wrote no file ({})".format(result))
    render_seconds = time.perf_counter() - start
    beauty = output.partial_path(paths["beauty"])
    compat.save_render_result(scene, beauty)
    if file_output is not None:
        written = sorted(glob.glob(os.path.join(scratch, "components", "*.exr")))
        if not written:
            raise RuntimeError("the compositor's File Output wrote no file")
        os.replace(written[-1], paths["components"])
    os.replace(beauty, paths["beauty"])
    os.replace(temporary, paths["passes"])
    return prepass_seconds, render_seconds
