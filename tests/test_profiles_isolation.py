"""profiles/ is plain Python: it imports without bpy/mathutils and without numba, same numbers."""
import os

import numpy as np
import pytest

import profiles
from isolation import run_json_without_blender

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

def _run(code, **env):
    return run_json_without_blender(code, **env)


CODE = """
import json, numpy as np, profiles
m = profiles.MEASURED['skin1']
lut = profiles.bake_lut('qd', m['sigma_a'], m['sigma_s_prime'], 1.3)
sa, ssp = profiles.invert('better_dipole', [0.5, 0.6, 0.7], 1.0, 1.3, include_single=True)
print(json.dumps({'numba': profiles.HAVE_NUMBA, 'lut': lut(np.linspace(0, lut.r_max, 50)).tolist(),
                  'ssp': ssp.tolist(), 'modules': sorted(k for k in __import__('sys').modules if k.startswith('bpy'))}))
"""


def test_imports_without_blender():
    out = _run(CODE)
    assert out["modules"] == []
    here = profiles.bake_lut("qd", profiles.MEASURED["skin1"]["sigma_a"], profiles.MEASURED["skin1"]["sigma_s_prime"], 1.3)
    np.testing.assert_allclose(out["lut"], here(np.linspace(0, here.r_max, 50)), rtol=1e-12, atol=1e-14)


def test_numpy_fallback_same_numbers():
    out = _run(CODE, SWISS_SSS_NO_NUMBA="1")
    assert out["numba"] is False
    ref = _run(CODE)
    np.testing.assert_allclose(out["lut"], ref["lut"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(out["ssp"], ref["ssp"], rtol=1e-12)


def test_no_blender_import_in_the_sources():
    for folder, _, files in os.walk(os.path.join(ROOT, "profiles")):
        for name in files:
            if name.endswith(".py"):
                text = open(os.path.join(folder, name)).read()
                for banned in ("import bpy", "from bpy", "import mathutils", "from mathutils"):
                    assert banned not in text, f"{name} mentions {banned!r}"


def test_reduced_scattering():
    np.testing.assert_allclose(profiles.reduced_scattering([1.0, 2.0], 0.8), [0.2, 0.4])
    import pytest
    with pytest.raises(ValueError, match="g"):
        profiles.reduced_scattering(1.0, 1.0)


ROUTE_CODE = """
import importlib, importlib.util, json, os, sys
import numpy as np
import pytest
if {alias!r}:
    spec = importlib.util.spec_from_file_location({alias!r}, os.path.join({root!r}, "__init__.py"),
                                                  submodule_search_locations=[{root!r}])
    package = importlib.util.module_from_spec(spec)
    sys.modules[{alias!r}] = package
    spec.loader.exec_module(package)
prefix = {alias!r} + "." if {alias!r} else ""
profiles = importlib.import_module(prefix + "profiles")
gather = importlib.import_module(prefix + "profiles.gather")
rng = np.random.default_rng(1)
positions = rng.uniform(0, 1, (3000, 3))
positions[:, 2] = 0
lut = profiles.bake_lut("qd", np.ones(3), np.full(3, 50.0), 1.3)
out = gather.gather(positions, np.full(3000, 1e-3), np.ones((3000, 3)), np.zeros(3000, np.int8), positions[:50],
                    {{"a": lut}}, [("a", "all")], method="tree")
print(json.dumps({{"numba": profiles.HAVE_NUMBA, "sum": float(out.sum())}}))
"""


def test_no_import_route_poisons_the_jit_cache_of_another(tmp_path):
    """The batch script imports the checkout as ``swiss_sss_worktree``; with the same (empty) JIT
    cache, a plain ``import profiles`` afterwards must still load and run its kernels."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path)}       # what _jit sets from SWISS_SSS_CACHE_DIR
    worktree = _run(ROUTE_CODE.format(alias="swiss_sss_worktree", root=ROOT), **env)
    plain = _run(ROUTE_CODE.format(alias="", root=ROOT), **env)
    again = _run(ROUTE_CODE.format(alias="swiss_sss_worktree", root=ROOT), **env)
    assert worktree["numba"] and plain["numba"]
    assert plain["sum"] == pytest.approx(worktree["sum"], rel=1e-12) == again["sum"]
    assert sorted(os.listdir(tmp_path)) == ["profiles", "swiss_sss_worktree.profiles"]
