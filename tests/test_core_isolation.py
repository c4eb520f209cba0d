"""core/ is plain Python: every module imports with bpy, mathutils and bmesh blocked, and works there."""
from isolation import run_without_blender

CODE = """
import importlib, pkgutil
import core
names = sorted(m.name for m in pkgutil.iter_modules(core.__path__))
for name in names:
    importlib.import_module('core.' + name)
from core import contract, medium, settings, state
plain = settings.merged(settings.DEFAULTS, {"sss2": {"enabled": True}})
assert settings.components(plain) == ("sss1_front", "sss2_front", "specular1"), settings.components(plain)
model, sigma_a, sigma_s_prime, eta, near = medium.layer_medium(plain, "sss1")
assert sigma_a.shape == (3,) and len(state.prepass_hash(plain)) == 40
print(" ".join(names))
"""


def test_every_core_module_imports_and_runs_without_blender():
    names = run_without_blender(CODE).split()
    for wanted in ("contract", "errors", "settings", "medium", "state", "presets", "lut_codec", "prepass_math",
                   "prepass_gather", "uv_route", "exr", "recombine", "regrade", "output", "cli_args"):
        assert wanted in names
