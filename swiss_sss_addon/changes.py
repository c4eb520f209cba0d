"""A counter of scene changes, for what is too costly to compute on every panel redraw.

``scene_changed`` runs after every depsgraph update, frame change and file load (registration.py
registers it); ``generation()`` tells a cache whether anything changed since it computed.
Nothing else here: registration imports it at Blender's start (no numpy, no physics).
"""
import bpy

_generation = [0]


@bpy.app.handlers.persistent
def scene_changed(*_args):
    _generation[0] += 1


def generation():
    return _generation[0]
