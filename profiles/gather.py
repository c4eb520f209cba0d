"""Illumination-map gather: exitance at shading points from irradiated surface samples (bpy-free).

For every query point x and every requested output o = (LUT, side):

    M_o(x) = sum over samples i on that side of  Rd_o(|x - x_i|) * B_i * A_i        (per RGB channel)

with B_i the sample's irradiance-like value (the prepass passes Cycles' baked E/pi, see
docs/prepass.md for why the Fresnel factors cancel) and A_i its area. A sample whose own footprint
(a disk of area A_i, radius rho_i = sqrt(A_i / pi)) contains x contributes B_i * C(rho_i), the
profile's energy within that disk (``LUT.energy_within``), not Rd at the distance: near r = 0 the
profiles diverge like 1/r and a point evaluation would be wrong by orders of magnitude.

This module is the contract the prepass codes against. ``method="brute"`` is the exact O(N M)
reference (numpy, chunked); faster methods share the signature and must agree with it.
"""
import numpy as np

SIDES = {"front": (0,), "back": (1,), "all": (0, 1)}
FRONT, BACK = 0, 1


def _check(positions, areas, irradiance, sides, queries):
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError("positions: expected an (N, 3) array")
    n = positions.shape[0]
    areas = np.ascontiguousarray(areas, dtype=np.float64).reshape(-1)
    irradiance = np.ascontiguousarray(irradiance, dtype=np.float64)
    sides = np.ascontiguousarray(sides, dtype=np.int8).reshape(-1)
    queries = np.ascontiguousarray(queries, dtype=np.float64)
    if areas.shape != (n,):
        raise ValueError("areas: expected one area per sample")
    if irradiance.shape != (n, 3):
        raise ValueError("irradiance: expected an (N, 3) array")
    if sides.shape != (n,) or np.any((sides != FRONT) & (sides != BACK)):
        raise ValueError("sides: expected one 0 (front) or 1 (back) per sample")
    if queries.ndim != 2 or queries.shape[1] != 3:
        raise ValueError("queries: expected an (M, 3) array")
    for name, arr in (("positions", positions), ("areas", areas), ("irradiance", irradiance),
                      ("queries", queries)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: must be finite")
    if np.any(areas < 0):
        raise ValueError("areas: must be >= 0")
    return positions, areas, irradiance, sides, queries


def gather(positions, areas, irradiance, sides, queries, luts, outputs, method="brute", chunk=256,
           **options):
    """Exitance (M, len(outputs), 3) at ``queries`` for each output (lut_key, side).

    positions (N, 3), areas (N,), irradiance (N, 3), sides (N,) 0 = front / 1 = back,
    queries (M, 3), luts {key: profiles.LUT}, outputs [(lut_key, "front" | "back" | "all"), ...].
    """
    positions, areas, irradiance, sides, queries = _check(positions, areas, irradiance, sides, queries)
    for key, side in outputs:
        if key not in luts:
            raise ValueError(f"outputs: no LUT named {key!r}")
        if side not in SIDES:
            raise ValueError(f"outputs: side must be front, back or all (got {side!r})")
    if method != "brute":
        raise ValueError(f"method: unknown gather method {method!r}")
    return _brute(positions, areas, irradiance, sides, queries, luts, outputs, chunk)


def _brute(positions, areas, irradiance, sides, queries, luts, outputs, chunk):
    out = np.zeros((queries.shape[0], len(outputs), 3))
    rho = np.sqrt(areas / np.pi)
    power = irradiance * areas[:, None]                         # B_i A_i
    disk = {key: luts[key].energy_within(rho) for key in {k for k, _ in outputs}}   # (N, 3)
    for start in range(0, queries.shape[0], chunk):
        q = queries[start:start + chunk]
        d = np.sqrt(((q[:, None, :] - positions[None, :, :]) ** 2).sum(-1))       # (m, N)
        inside = d < rho[None, :]
        for o, (key, side) in enumerate(outputs):
            lut = luts[key]
            mask = np.isin(sides, SIDES[side])
            rd = lut(d[:, mask].ravel()).reshape(d.shape[0], -1, 3)               # (m, n_side, 3)
            contrib = rd * power[mask][None]
            own = inside[:, mask]
            if np.any(own):
                contrib = np.where(own[..., None], (disk[key][mask] * irradiance[mask])[None], contrib)
            out[start:start + chunk, o] = contrib.sum(axis=1)
    return out
