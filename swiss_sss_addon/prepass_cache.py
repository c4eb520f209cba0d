"""Where the prepass caches go and what a cache file is valid for (the file format: core.exr).

A cache file holds one object's per-vertex results of one frame, keyed by the profile tables and
components (``core.state.prepass_hash``) and the scene as the results saw it
(``scene_state.scene_fingerprint``), so a moved light or camera never reuses old results.
"""
import hashlib
import os
import tempfile

import bpy

from ..core.errors import SwissSSSError

CACHE_DIR_NAME = "swiss_sss_cache"


def cache_dir(explicit=None):
    """The cache folder: the one given, else //swiss_sss_cache beside a saved file, else the temp
    folder. A folder given relative (``//`` in an unsaved file: the process's working folder) or
    naming a file is refused (SwissSSSError); one that cannot be written is found when writing
    (a cache is optional: the prepass warns)."""
    if explicit:
        path = bpy.path.abspath(explicit)
        if not os.path.isabs(path):
            raise SwissSSSError("cache folder {!r} is relative{}; save the file first or choose an absolute "
                                "Cache Folder".format(explicit, " to the .blend file, which is not saved"
                                                      if explicit.startswith("//") else ""))
        if os.path.exists(path) and not os.path.isdir(path):
            raise SwissSSSError("cache folder {} is a file; choose a folder as Cache Folder".format(path))
        return path
    if bpy.data.filepath:
        return bpy.path.abspath("//" + CACHE_DIR_NAME)
    return os.path.join(tempfile.gettempdir(), CACHE_DIR_NAME)


def cache_path(folder, obj, frame):
    return os.path.join(folder, bpy.path.clean_name(obj.name), "{:06d}.exr".format(int(frame)))


def cache_digest(tables_digest, fingerprint):
    """The key a cache file is valid for: the tables and components, and the object's scene
    fingerprint (``scene_state.scene_fingerprint``)."""
    text = "{}:{}".format(tables_digest, fingerprint)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()
