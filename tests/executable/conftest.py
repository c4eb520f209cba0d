"""Tests of a real ``blender`` executable (tools/setup_env.sh blender: Debian 13's 4.3.2).

Collected only when ``SWISS_SSS_BLENDER`` names the executable: ``tools/run_tests.sh`` sets it for
its ``blender`` environment (``SWISS_SSS_ENVS=blender tools/run_tests.sh``); the bpy-module
environments leave this folder out (it needs the executable, not ``bpy``).
"""
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BLENDER = os.environ.get("SWISS_SSS_BLENDER", "")
collect_ignore_glob = [] if os.environ.get("SWISS_SSS_BLENDER") else ["test_*.py"]


MAKE_SCENE = """
import importlib, sys, bpy
sys.path.insert(0, {tools!r})
import swiss_render
package = swiss_render._worktree_package()
package.register()
api = importlib.import_module(package.__name__ + ".swiss_sss_addon.api")
scene = bpy.context.scene
scene.render.engine = 'CYCLES'
scene.cycles.device = 'CPU'
scene.cycles.samples = 16
scene.cycles.seed = 3
scene.cycles.use_denoising = False         # Debian's build has no OpenImageDenoise
scene.render.resolution_x = scene.render.resolution_y = 32
scene.frame_start, scene.frame_end = 1, 2
light = bpy.data.objects["Light"]
for frame, energy in ((1, 300.0), (2, 900.0)):
    light.data.energy = energy
    light.data.keyframe_insert("energy", frame=frame)
api.setup_material(bpy.data.objects["Cube"], preset="skin")
scene.swiss_sss.prepass_samples = 1        # plain renders' prepass: as swiss_render --prepass-samples 1
bpy.ops.wm.save_as_mainfile(filepath={blend!r})
package.unregister()
"""


def blender(*args, cwd=None, timeout=600):
    return subprocess.run([BLENDER, "-b"] + list(args), cwd=cwd or ROOT, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def shot(tmp_path_factory):
    """A .blend made by the executable itself: the factory cube with the skin preset, no prepass
    results, the light 300 W at frame 1 and 900 W at frame 2, Cycles CPU 32×32 at 16 samples, Prepass
    Samples 1 for plain renders."""
    folder = tmp_path_factory.mktemp("exe")
    blend = str(folder / "shot.blend")
    made = blender("--python-exit-code", "1", "--python-expr",
                   MAKE_SCENE.format(tools=os.path.join(ROOT, "tools"), blend=blend))
    assert made.returncode == 0 and os.path.isfile(blend), made.stdout[-3000:] + made.stderr[-3000:]
    return blend
