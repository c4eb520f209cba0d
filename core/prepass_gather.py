"""The gather of every SSS component at the query points from the prepass samples (no bpy).

Exitance per component, DESIGN.md §2 (after Jensen & Buhler 2002, eq. 5: the illumination map
integrated with the diffusion profile):

    V(x) = Σ_i Rd(|x − x_i|) · B_i · s_i · A_i        over the samples i of the component's side

with B_i = E_i/π the baked irradiance, A_i the sample's area and s_i its power correction
(``prepass_math.energy_scale``): the quadrature correction 1/lattice_factor on a flat lattice, and
a cap so that no sample gives out more than the profile's total (thin and concave parts). The
tables are those of ``core.contract.COMPONENT_SOURCE``; all components of one table share one tree
(``profiles.gather.Gatherer``), queried in chunks so that a caller can show progress.
"""
import hashlib
import time

import numpy as np

from . import prepass_math as pm
from ._physics import gather as profile_gather
from .contract import COMPONENT_SOURCE

QUERY_CHUNK = 2048      # queries per Gatherer call: chunked results equal one call; progress per chunk


class ComponentGather:
    """The gather of ``components`` for one object: ``steps()`` yields the fraction done; then
    ``results`` holds {component: (Q, 3) float32} and ``info`` the timings and energy figures."""

    def __init__(self, positions, areas, irradiance, sides, queries, luts, components, conserve_energy=True,
                 quadrature=True, method="auto", lattice_cache=None, entry_scale=None):
        # Only samples that carry area take part (degenerate faces and loose vertices carry none; a
        # zero-area sample at a query point would be a 0 x infinity in the gather's point rule).
        keep = np.asarray(areas) > 0
        self.positions, self.areas = np.asarray(positions)[keep], np.asarray(areas)[keep]
        self.power, self.sides = np.asarray(irradiance)[keep], np.asarray(sides)[keep]
        self.queries = np.asarray(queries)
        # {table key: (N, 3)} a factor on the light entering that table's gather (a pre-scatter
        # texture); the energy cap and the quadrature factors stay those of the geometry.
        self.entry_scale = {key: np.asarray(value, np.float64)[keep] for key, value in (entry_scale or {}).items()}
        self.luts, self.components = luts, list(components)
        self.conserve_energy, self.quadrature, self.method = conserve_energy, quadrature, method
        self.results = {}
        self.info = {}
        # {(id(lut), digest of the sample spacings): (lut, factors)}, shared by the gathers of one
        # prepass: linked duplicates and instances made real have the same samples, the factors
        # (a deterministic function of the table and the spacings) are computed once for all.
        self.lattice_cache = {} if lattice_cache is None else lattice_cache

    def _by_table(self):
        """{table key: [(component, side)]} in the order the components come."""
        by_table = {}
        for component in self.components:
            table, side = COMPONENT_SOURCE[component]
            by_table.setdefault(table, []).append((component, side))
        return by_table

    def _lattice(self, lut):
        # The quadrature factor from the gather itself (exact sums): it follows its near-field rule.
        spacings = np.sqrt(self.areas)
        key = (id(lut), hashlib.sha1(np.ascontiguousarray(spacings, np.float64).tobytes()).hexdigest())
        hit = self.lattice_cache.get(key)
        if hit is not None and hit[0] is lut:
            return hit[1]
        factors = pm.lattice_factors(lut, spacings, gather=lambda *args: profile_gather.gather(*args, method="brute"))
        self.lattice_cache[key] = (lut, factors)
        return factors

    def corrected_irradiance(self, by_table):
        """{table key: (N, 3) irradiance × energy scale}; records the capped fraction per table."""
        start = time.perf_counter()
        out, capped = {}, {}
        weights = None
        if self.conserve_energy and len(self.positions):
            # How much of each sample's power its profile hands to the surface (the samples' own
            # dense quadrature); more than the profile's total happens in thin and concave parts.
            # One traversal for every table.
            keys = list(by_table)
            # A function of the geometry and tables only: the gathers of one object's light groups
            # (the same samples, another irradiance) share it through the lattice cache.
            digest = hashlib.sha1(np.ascontiguousarray(self.positions, np.float64).tobytes() +
                                  np.ascontiguousarray(self.areas, np.float64).tobytes()).hexdigest()
            cache_key = ("energy", digest, tuple((k, id(self.luts[k])) for k in keys), self.method)
            # Only the last one is kept (memory: one object's weights at a time).
            hit = self.lattice_cache.get("energy")
            if hit is not None and hit[0] == cache_key and all(a is b for a, b in zip(hit[1], (self.luts[k] for k in keys))):
                weights = hit[2]
            else:
                weights = profile_gather.gather(self.positions, self.areas, np.ones((len(self.positions), 3)),
                                                 np.zeros(len(self.positions), np.int8), self.positions,
                                                 {k: self.luts[k] for k in keys}, [(k, "all") for k in keys],
                                                 method=self.method)
                self.lattice_cache["energy"] = (cache_key, [self.luts[k] for k in keys], weights)
        for number, key in enumerate(by_table):
            power = self.power * self.entry_scale[key] if key in self.entry_scale else self.power
            if weights is not None:
                lattice = self._lattice(self.luts[key]) if self.quadrature else None
                scale = pm.energy_scale(weights[:, number], self.luts[key].total, lattice)
                capped[key] = float(np.mean(scale < 0.999))
                out[key] = power * scale
            elif self.quadrature:
                out[key] = power / np.clip(self._lattice(self.luts[key]), pm.LATTICE_FLOOR, 1.0)
            else:
                out[key] = power
        self.info["energy_capped_fraction"] = capped
        self.info["energy_s"] = time.perf_counter() - start
        return out

    def steps(self):
        start = time.perf_counter()
        by_table = self._by_table()
        count = len(self.queries)
        results = {c: np.zeros((count, 3)) for c in self.components}
        irradiance = self.corrected_irradiance(by_table)
        # Σ B A: the power entering the object over π c, in the units of Σ V A over its surface.
        self.info["entering"] = [float(v) for v in (self.power * self.areas[:, None]).sum(axis=0)]
        # One tree per table, built once and queried chunk by chunk (chunked results are identical
        # to one call; rebuilding per chunk dominated the gather at 400k samples).
        gatherers = []
        if len(self.positions) and count:
            for key, wanted in by_table.items():
                gatherers.append((wanted, profile_gather.Gatherer(
                    self.positions, self.areas, irradiance[key], self.sides, {key: self.luts[key]},
                    [(key, side) for _component, side in wanted], method=self.method, n_queries=count)))
        for first in list(range(0, count, QUERY_CHUNK)) or [0]:
            part = self.queries[first:first + QUERY_CHUNK]
            if len(part):
                for wanted, gatherer in gatherers:
                    out = gatherer(part)
                    for column, (component, _side) in enumerate(wanted):
                        results[component][first:first + len(part)] = out[:, column]
            yield min(1.0, (first + QUERY_CHUNK) / max(1, count))
        self.results = {c: pm.sanitize(v) for c, v in results.items()}
        self.info["gather_s"] = time.perf_counter() - start
