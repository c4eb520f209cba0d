"""profiles/ is plain Python: it imports without bpy/mathutils and without numba, same numbers."""
import os

import numpy as np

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
