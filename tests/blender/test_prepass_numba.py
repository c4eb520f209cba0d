"""The prepass in a Blender whose numba cannot be imported: a clear message and the same numbers."""
import json
import os
import subprocess
import sys
import tempfile

from .conftest import EXTENSION_ID, REPO_ROOT

SCRIPT = r"""
import sys, importlib.abc
BLOCK_NUMBA = {block}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if BLOCK_NUMBA and name.split('.')[0] in {{'numba', 'llvmlite'}}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
import os, json, importlib
os.environ['BLENDER_USER_RESOURCES'] = {resources!r}
import bpy, addon_utils, numpy as np
repo_dir = {repo_dir!r}
bpy.context.preferences.extensions.repos.new(name='swiss_nonumba', module='swiss_nonumba',
                                             custom_directory=repo_dir, source='USER')
name = 'bl_ext.swiss_nonumba.{extension}'
addon_utils.enable(name, default_set=True)
try:
    api = importlib.import_module(name + '.swiss_sss_addon.api')
    prepass = importlib.import_module(name + '.swiss_sss_addon.prepass')
    profiles = importlib.import_module(name + '.profiles')
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.context.scene.world = None
    bpy.ops.object.camera_add(location=(0, 0, 1)); bpy.context.scene.camera = bpy.context.active_object
    bpy.ops.object.light_add(type='SUN'); bpy.context.active_object.data.energy = 3.0
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=12, y_subdivisions=12, size=0.05)
    slab = bpy.context.active_object
    material = api.setup_material(slab, settings={{'sss1': {{'model': 'DIPOLE', 'radius_scale': 0.005}}}})
    report = prepass.bake_prepass(objects=[slab], samples=1, write_cache_files=False, method='brute')
    data = slab.data.color_attributes['sss1_front'].data
    values = np.empty(len(data) * 4, np.float32); data.foreach_get('color', values)
    print(json.dumps({{'numba': bool(profiles.HAVE_NUMBA), 'warnings': report['warnings'],
                      'values': values.reshape(-1, 4)[:, :3].tolist(),
                      'numba_loaded': 'numba' in sys.modules}}))
finally:
    addon_utils.disable(name, default_set=True)
"""


def _run(block):
    temp = tempfile.mkdtemp(prefix="swiss_nonumba_")
    repo_dir = os.path.join(temp, "repo")
    os.makedirs(repo_dir)
    os.symlink(REPO_ROOT, os.path.join(repo_dir, EXTENSION_ID), target_is_directory=True)
    code = SCRIPT.format(block=block, resources=os.path.join(temp, "user"), repo_dir=repo_dir, extension=EXTENSION_ID)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_prepass_without_numba_warns_and_matches(swiss_sss):
    without = _run(True)
    assert not without["numba"] and not without["numba_loaded"]
    assert any("numba is not available" in w for w in without["warnings"]), without["warnings"]
    with_numba = _run(False)
    import numpy as np
    a, b = np.array(without["values"]), np.array(with_numba["values"])
    assert np.all(np.isfinite(a)) and a.max() > 0
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-9)
