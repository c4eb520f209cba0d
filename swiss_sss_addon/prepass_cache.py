"""Where the prepass caches go and what a cache file is valid for (the file format: core.exr).

A cache file holds one object's per-vertex results of one frame, keyed by the profile tables and
components (``core.state.prepass_hash``) and the scene as the results saw it
(``scene_state.scene_fingerprint``), so a moved light or camera never reuses old results.
"""
import hashlib
import os
import tempfile

import bpy

from .scene_state import scene_fingerprint

CACHE_DIR_NAME = "swiss_sss_cache"


def cache_dir(explicit=None):
    """The cache folder: the one given, else //swiss_sss_cache beside a saved file, else the temp folder."""
    if explicit:
        return bpy.path.abspath(explicit)
    if bpy.data.filepath:
        return bpy.path.abspath("//" + CACHE_DIR_NAME)
    return os.path.join(tempfile.gettempdir(), CACHE_DIR_NAME)


def cache_path(folder, obj, frame):
    return os.path.join(folder, bpy.path.clean_name(obj.name), "{:06d}.exr".format(int(frame)))


def cache_digest(tables_digest, scene, obj):
    """The key a cache file is valid for: the tables and components, and the scene fingerprint."""
    text = "{}:{}".format(tables_digest, scene_fingerprint(scene, obj))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()
