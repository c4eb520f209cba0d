"""The illumination-map prepass (DESIGN.md §2, docs/prepass.md): samples, Cycles irradiance, gather.

    from bl_ext.<repo>.swiss_sss.swiss_sss_addon import prepass
    report = prepass.bake_prepass()                  # current frame, every object with S(wi)SS
    report = prepass.bake_prepass(objects=[obj], samples=16, use_cache=True)

Per object using an S(wi)SS material (one S(wi)SS material per object):

1. a temporary mesh from the evaluated object (modifiers, shape keys, animation applied), refined
   by edge halving on that copy until the sample spacing (core.prepass_math.choose_spacing) is reached;
   its vertices are the samples (position, normal, a third of the adjacent triangle areas);
2. Cycles bakes DIFFUSE direct + indirect (no colour filter) of all temporary copies to a FLOAT_COLOR
   point attribute: B = E/π. Meanwhile every S(wi)SS material renders as a Lambert of the
   material's albedo and the originals are hidden from rendering; everything is restored after,
   also on error or cancel;
3. each sample is front or back relative to the active camera (none: all front, with a warning);
4. core.prepass_gather (over profiles.gather) gives, per contract component, V = Σ Rd(|x − x_i|) B_i A_i at the query points
   (the object's evaluated vertices), with each sample's power capped so that it never gives out
   more than the profile's total (thin parts);
5. the results are written as FLOAT_COLOR point attributes named after the AOV contract on the
   object's own mesh, with ``sss_prepass`` = 1 and ``object["swiss_sss_prepass_hash"]``, and cached
   per frame and object as OpenEXR. A mesh much coarser than the samples with a UV map also gets one
   float image per component, gathered at its texel centres and read through that UV map (the
   "uv texture" route, docs/prepass.md §6).

Nothing of the user's data changes before every object is computed: a failure or a cancel leaves
the scene as it was (temporary data removed, materials, visibility, selection and settings back).
"""
import numbers
import os
import time

import bpy
import numpy as np

from . import (instances, light_groups, node_values, nodes, prepass_bake, prepass_cache, prepass_results,
               prepass_samples, scatter_maps)
from ..core import exr, prepass_math as pm, settings as plain_settings, state
from ..core._physics import profiles
from ..core.contract import (COMPONENT_SOURCE, DEFAULT_BAKE_SAMPLES, FINAL_QUALITY, MAX_BAKE_SAMPLES, PREVIEW_QUALITY,
                             PART_ATTRIBUTES, RENDER_ENGINE, SINGLE_TABLE, SSS_COMPONENTS, light_group_name)
from ..core.errors import ExrError, SwissSSSError
from ..core.medium import layer_medium
from ..core.prepass_gather import ComponentGather, GatherCache
from .material import read_settings
from .prepass_scene import (camera_info, check_objects, mesh_shared, nothing_to_compute, prepass_objects,
                            prepass_view_layers, renders, view_layer_of)
from .view_layers import rendered_view_layers
from .scene_state import scene_digest, scene_fingerprint
from .tables import material_luts

DEFAULT_SAMPLES = DEFAULT_BAKE_SAMPLES
ALBEDO_MODES = ("material", "white")
# The gather's geometry-and-table work kept between prepasses (the demo head at 540 px: 38 MB);
# a static object's next frame reuses it, a deforming one's computes it again.
GATHER_CACHE_BYTES = 128 * 2 ** 20
GATHER_CACHE = GatherCache(GATHER_CACHE_BYTES)


def clear_caches():
    """Drop what prepasses keep between runs (registration.unregister, and tests)."""
    GATHER_CACHE.clear()
    prepass_samples.THICKNESS_CACHE.clear()


def log(message):
    print("S(wi)SS prepass: " + message, flush=True)


class _Part:
    """One S(wi)SS material of an object: the faces of its slots, its tables, its queries."""

    def __init__(self, material, slots):
        self.material, self.slots = material, list(slots)
        self.settings = read_settings(material)
        self.components = [c for c in plain_settings.components(self.settings) if c in COMPONENT_SOURCE]
        self.luts = {}
        self.maps = scatter_maps.scatter_maps(material, self.settings)   # {layer: socket} acting before the gather
        self.map_signature = scatter_maps.map_signature(material, self.settings)
        self.map_values = {}        # {layer: (samples, 3)} the maps' colours at the samples (the bake)
        self.uv = None
        self.vertices = None        # the evaluated vertices it is gathered at (None: every vertex)
        self.first = self.count = 0  # its rows in the object's queries
        self.areas = None
        self.media = None           # {table key: (sigma_a, sigma_s', eta[, g])} with Thin Parts or Oblique Light on
        # Thin Parts or See-Through: its queries get the part attributes (prepass_samples.part_values)
        self.thin_values = bool(self.settings["see_through"] or self.settings["thin_parts"]) and \
            any(c in SSS_COMPONENTS for c in self.components)


class _Item:
    """One object's plan and intermediate data: its materials (parts), samples, queries, results."""

    def __init__(self, obj, parts):
        self.obj = obj
        self.parts = [_Part(material, slots) for material, slots in parts]
        self.off = [part.material.name for part in self.parts if not part.components]
        self.parts = [part for part in self.parts if part.components]
        # The union of the materials' components, in the contract's order; a part without one of
        # them contributes zeros to it (its faces read 0, as a single material without it would).
        self.components = [c for c in COMPONENT_SOURCE if any(c in p.components for p in self.parts)]
        self.digest = state.object_prepass_hash([(p.slots, p.settings, p.map_signature) for p in self.parts])
        self.slots = sorted(s for p in self.parts for s in p.slots)
        self.shared_mesh = False
        self.thickness = self.thickness_rays = None      # Thin Parts (prepass_samples.measure_thickness)
        self.ray_hierarchy = None                         # their hierarchy (prepass_samples.hierarchy)
        self.temp = None
        self.sample_edges = None             # (E, 2) the sample mesh's edges (prepass_samples.sample)
        self.shared = self.fingerprint = self.queried = None
        self.cached = None
        self.info = {}
        self.thin_values = any(part.thin_values for part in self.parts)
        self.names = list(self.components)   # what it writes: the components, then each light group's share
        self.group_irradiance = {}           # {light group: (samples, 3)} its bake
        self.incidence = None                # Oblique Light: (samples, 3) the incidence bake (T)
        self.group_incidence = {}            # {light group: (samples, 3)} its incidence bake
        self.incidence_temp = None           # the unrefined copy that bake reads (prepass_samples.sample)

    @property
    def material(self):
        """The first S(wi)SS material (the one an object with one material has)."""
        return self.parts[0].material

    @property
    def several(self):
        return len(self.parts) > 1


def entry_scale(part):
    """{table key: (samples, 3)} the factor on the light entering each of the part's tables: a
    layer's Scatter Map (T) relative to the colour its profile gives a flat region (C, the table's
    total), to the power Pre-Scatter: (T / C)^pre. The node group applies (T / C)^(1 − pre) at the
    exit, so a flat region of colour T renders T whatever the split (docs/material.md)."""
    out = {}
    for layer_key, values in part.map_values.items():
        reference = np.maximum(np.asarray(part.luts[layer_key].total, float), nodes.MAP_FLOOR)
        factor = np.maximum(values / reference, 0.0) ** part.settings[layer_key]["pre_scatter"]
        for table_key in part.luts:
            if table_key == layer_key or table_key.startswith(layer_key + "_"):
                out[table_key] = factor
    return out


def artist_tables(settings, luts):
    """The table keys of the artist-input layers (Oblique Light keeps their colour on average over directions)."""
    return [key for key in luts
            if settings["sss1" if key == SINGLE_TABLE else key]["input_mode"] != "PHYSICAL"]


def exit_shape(part, item, rows, camera):
    """({table key: coefficients}, view cosines) of the part's exit shapes at its queries (the node
    group's: node_values.exit_coefficients for single scattering, layer_exit_coefficients for each
    layer's multiple scattering), or None with Oblique Light off (the exit stays Lambertian)."""
    if not part.settings["oblique_light"]:
        return None
    coefficients = {key: (node_values.exit_coefficients(part.settings) if key == SINGLE_TABLE else
                          node_values.layer_exit_coefficients(part.settings, key)) for key in part.luts}
    return coefficients, pm.view_cosines(item.query_positions[rows], item.query_normals[rows], camera)


def table_media(settings, luts):
    """{table key: (sigma_a, sigma_s', eta[, g])} of a material's tables (Thin Parts' slab factors):
    a layer's coefficients; the single-scattering table's also its g (physical input; artist 0)."""
    out = {}
    for key in luts:
        layer_key = "sss1" if key == SINGLE_TABLE else key
        medium = layer_medium(settings, layer_key)[1:4]
        if key == SINGLE_TABLE:
            layer = settings[layer_key]
            g = np.array(layer["g"], float) if layer["input_mode"] == "PHYSICAL" else np.zeros(3)
            medium = medium + (g,)
        out[key] = medium
    return out


class PrepassJob:
    """The prepass as named steps (for the modal operator's progress and Esc) or all at once (``run``).

    tables -> samples -> bake -> gather -> commit; only commit changes the user's data, and every
    temporary change of the others is undone by ``cleanup`` (also on error or cancel).
    """

    def __init__(self, context=None, objects=None, selected_only=False, samples=DEFAULT_SAMPLES,
                 use_cache=False, write_cache_files=True, cache_dir=None, cache_only=False, albedo="material",
                 conserve_energy=True, quadrature=True, method="auto", max_samples=pm.MAX_SAMPLES, preview=False):
        self.context = context or bpy.context
        self.scene = self.context.scene
        self.view_layer = self.context.view_layer
        # Objects linked or removed through bpy.data (and the temporary copies of an earlier
        # prepass) reach view_layer.objects only when the view layer is synced: sync once, here.
        self.view_layer.update()
        for name, value in (("samples", samples), ("max_samples", max_samples)):
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise SwissSSSError("{} must be a whole number (got {!r})".format(name, value))
        self.samples = int(samples)
        # cache_only: the results come from the cache folder or not at all (a render task after a
        # prepass task, maybe on another machine): a missing, stale or broken cache is refused.
        self.cache_only = bool(cache_only)
        self.use_cache = use_cache or self.cache_only
        self.write_cache_files = write_cache_files and not cache_only and not preview   # caches hold final results
        if self.cache_only and not cache_dir:
            raise SwissSSSError("cache_only: give the cache folder the prepass task wrote (cache_dir)")
        self.cache_dir = prepass_cache.cache_dir(cache_dir)
        self.albedo, self.conserve_energy, self.method = albedo, conserve_energy, method
        self.quadrature = quadrature
        self.max_samples = int(max_samples)
        # preview: the results are marked PREVIEW_QUALITY (look_dev.update_preview passes its fewer
        # samples); plain headless renders compute such results again at full quality.
        self.quality = PREVIEW_QUALITY if preview else FINAL_QUALITY
        self.warnings = []
        self.report = {"objects": {}, "warnings": self.warnings, "frame": self.scene.frame_current,
                       "quality": self.quality}
        self._restore = []             # callables, run in reverse by cleanup()
        self._temps = []
        self._uv_materials = {}        # material name -> the object taking the UV route with it
        # ComponentGather's geometry-and-table work (kernel weights, quadrature factors), kept
        # between prepasses by content (core.prepass_gather.GatherCache)
        self._gather_cache = GATHER_CACHE
        if not 1 <= self.samples <= MAX_BAKE_SAMPLES:
            raise SwissSSSError("samples: the bake takes 1 to {} samples (got {}; its time grows with them, "
                                "16 is the default)".format(MAX_BAKE_SAMPLES, samples))
        if not 100 <= self.max_samples <= 10 * pm.MAX_SAMPLES:
            raise SwissSSSError("max_samples: 100 to {} surface samples per object (got {}; memory and time "
                                "grow with it)".format(10 * pm.MAX_SAMPLES, max_samples))
        if albedo not in ALBEDO_MODES:
            raise SwissSSSError("albedo: 'material' or 'white' (got {!r})".format(albedo))
        self.items = self._plan(objects, selected_only)
        # Light groups of the view layer whose SSS is split (light_groups.groups); the material
        # AOVs cover every rendered view layer's groups (a material may render in several).
        self.light_groups = light_groups.groups(self.scene, self.view_layer)
        self.scene_light_groups = light_groups.scene_groups(self.scene)
        for item in self.items:
            item.names = list(item.components) + [light_group_name(c, g) for g in self.light_groups
                                                  for c in item.components if c in SSS_COMPONENTS]
            if item.thin_values:
                item.names.extend(PART_ATTRIBUTES)
        if set(self.scene_light_groups) - set(self.light_groups):
            others = [v.name for v in rendered_view_layers(self.scene) if v != self.view_layer
                      and any(renders(v, item.obj) for item in self.items)]
            if others:
                self.warn("the objects' light-group SSS comes from view layer {!r} (groups: {}); in {} their SSS "
                          "of other light groups is in the light in no group".format(
                              self.view_layer.name, ", ".join(self.light_groups) or "none",
                              ", ".join(repr(n) for n in others)))
        # What the results will be valid for: the scene as it is now, before the prepass's temporary
        # copies, material swaps and hidden originals (the panel, plain renders and caches compare it).
        shared = scene_digest(self.scene, self.view_layer)
        for item in self.items:
            item.shared = shared
            item.fingerprint = scene_fingerprint(self.scene, item.obj, self.view_layer, shared=shared)

    def _plan(self, objects, selected_only):
        """Everything is checked before anything changes."""
        if objects is None:
            objects = prepass_objects(self.scene, self.view_layer, selected_only)
            if not objects:
                rows = instances.instanced(self.context.evaluated_depsgraph_get())
                raise SwissSSSError(nothing_to_compute(self.view_layer, selected_only) +
                                    ("; " + instances.warning(rows) if rows else ""))
        items = [_Item(obj, parts) for obj, parts in check_objects(self.scene, objects)]
        # A material whose SSS is switched off has nothing to gather: its objects are left out (they
        # still cast shadows and bounce light in the bake), the others are computed.
        for item in items:
            for name in item.off:
                self.warn("object {!r}: material {!r} has no SSS component switched on (every layer disabled or "
                          "its weights 0): nothing to compute{}".format(
                              item.obj.name, name, " for its faces" if item.parts else ", skipped"))
            item.shared_mesh = mesh_shared(item.obj)
        items = [item for item in items if item.parts]
        if not items:
            raise SwissSSSError("nothing to compute: the S(wi)SS materials of {} have their SSS switched off; "
                                "enable a layer or raise its weight".format(", ".join(repr(o.name) for o in objects)))
        instanced = instances.instanced(self.context.evaluated_depsgraph_get())
        if instanced:
            self.warn(instances.warning(instanced))
        if self.scene.camera is None:
            self.warn("no active camera: every sample counts as front (back components stay black)")
        if self.scene.render.engine != RENDER_ENGINE:
            self.warn("the scene renders with {}: the results show in Cycles only (set Render Engine to "
                      "Cycles)".format(self.scene.render.engine))
        if not profiles.HAVE_NUMBA:
            self.warn("numba is not available ({}): the numpy path is used (same numbers, slower)".format(
                profiles.NUMBA_ERROR))
        return items

    def warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)
            log("warning: " + message)

    # -- the pipeline ---------------------------------------------------------------------------

    def steps(self):
        """Generator of (fraction done, message); the last step writes the results."""
        self._total = 2 * len(self.items) + 2
        self._done = 0
        try:
            yield from self._timed("tables", self._step_tables())
            yield from self._timed("samples", self._step_samples())
            yield from self._timed("bake", self._step_bake())
            yield from self._timed("gather", self._step_gather())
            yield from self._timed("commit", self._step_commit())
        finally:
            start = time.perf_counter()
            self.cleanup()
            self.report.setdefault("steps_s", {})["cleanup"] = time.perf_counter() - start

    def _timed(self, name, steps):
        """``steps`` passed through; the time spent inside it (not between its yields: a modal
        operator's waits) goes to report["steps_s"][name]."""
        spent, start = 0.0, time.perf_counter()
        for value in steps:
            spent += time.perf_counter() - start
            yield value
            start = time.perf_counter()
        self.report.setdefault("steps_s", {})[name] = spent + time.perf_counter() - start

    def _progress(self, message, fraction=0.0):
        return (self._done + fraction) / self._total, message

    def _step_tables(self):
        tables = {}                    # one read per material: its objects share the tables
        for item in self.items:
            for part in item.parts:
                if part.material.name not in tables:
                    tables[part.material.name] = material_luts(part.material, part.settings)
                    yield self._progress("tables of {}".format(part.material.name))
                part.luts = tables[part.material.name]
                if part.settings["thin_parts"] or part.settings["oblique_light"]:
                    # the media of the tables: their slab factors and oblique factors (core.prepass_gather)
                    part.media = table_media(part.settings, part.luts)

    def _step_samples(self):
        depsgraph = self.context.evaluated_depsgraph_get()
        self._camera = camera_info(self.scene, depsgraph)
        for item in self.items:
            start = time.perf_counter()
            prepass_samples.sample(item, depsgraph, self._camera, self.max_samples, self._temps, self.warn,
                                   self._uv_materials, thin_parts=item.thin_values)
            if self.use_cache:
                self._load_cache(item)
            item.info["sample_s"] = time.perf_counter() - start
            self._done += 1
            yield self._progress("sampled {} ({} samples)".format(item.obj.name, item.info.get("samples", 0)))

    def _load_cache(self, item):
        path = prepass_cache.cache_path(self.cache_dir, item.obj, self.scene.frame_current)
        problem = None
        try:
            item.cached = exr.read_cache(path, prepass_cache.cache_digest(item.digest, item.fingerprint),
                                         len(item.query_positions))
            if item.cached is None:
                problem = "{}: {}".format(path, "no such file" if not os.path.exists(path) else
                                          "made with other inputs (the scene or the material changed since)")
        except ExrError as error:     # a broken cache is never used: say so once, compute instead
            problem, item.cached = str(error), None
            if not self.cache_only:
                self.warn("{}; recomputed (the cache is rewritten)".format(error))
        missing = [c for c in item.names if item.cached is not None and c not in item.cached]
        if missing:
            problem = "{}: incomplete prepass cache: no {}".format(path, ", ".join(missing))
            if not self.cache_only:
                self.warn(problem + "; recomputed (the cache is rewritten)")
            item.cached = None
        if item.cached is None and self.cache_only:
            raise SwissSSSError("frame {}: object {!r} has no valid prepass cache ({}); run the prepass task for "
                                "this frame first (swiss_render --prepass-only --out {})".format(
                                    self.scene.frame_current, item.obj.name, problem, self.cache_dir))
        if item.cached is not None:
            item.info["from_cache"] = True

    def _step_bake(self):
        pending = [item for item in self.items if item.cached is None]
        if pending:
            start = time.perf_counter()
            prepass_bake.bake_irradiance(self.context, pending, self.items, self.samples, self.albedo, self._restore,
                                         self.light_groups, incidence=any(part.settings["oblique_light"]
                                                                          for item in pending for part in item.parts))
            for item in pending:
                item.info["bake_s"] = (time.perf_counter() - start) / len(pending)
        self._done += 1
        yield self._progress("baked irradiance ({} object{})".format(len(pending), "" if len(pending) == 1 else "s"))

    def _thin_option(self, item, part):
        """(thin, slab shapes) of one object's material: as the material says, or with Auto Thin
        Parts the cheapest option predicted within its tolerance on this object's samples
        (profiles.auto.choose_thin_option; the choice and the predicted errors go in the report)."""
        settings = part.settings
        if not (self.conserve_energy and settings["thin_parts"] and prepass_samples.measure_thickness(item) is not None):
            return False, False
        slab_shapes = bool(settings.get("slab_shapes", False))
        if not settings.get("thin_auto"):
            return True, slab_shapes
        media = [medium for key, medium in (part.media or {}).items() if key != SINGLE_TABLE]
        own = part.areas > 0
        option, errors, share = profiles.choose_thin_option(media, item.thickness[own], part.areas[own],
                                                            settings["auto_tolerance"], slab_shapes=slab_shapes)
        item.info.setdefault("thin_option", {})[part.material.name] = dict(
            option=option, predicted={k: round(v, 4) for k, v in errors.items()}, thin_share=round(share, 4))
        return option != "off", option == "slab_shapes"

    def _step_gather(self):
        for item in self.items:
            if item.cached is None:
                item.results = {c: np.zeros((len(item.query_positions), 3)) for c in item.names}
                # The whole light, then each light group's (its own bake, the same gather).
                sources = [(None, item.irradiance)] + [(g, item.group_irradiance[g]) for g in self.light_groups]
                # Oblique Light: the mean incident cosine of each source's own light (a light group's
                # share is the prepass with only its lights), the whole light's as its groups' and the
                # rest's (so the groups' results and the rest's sum to the whole)
                cosines = {}
                if item.incidence is not None:
                    smooth = prepass_bake.incidence_smoothing(item)
                    cosines[None] = pm.incidence_shares(item.irradiance, item.incidence, [
                        (item.group_irradiance[g], item.group_incidence[g]) for g in self.light_groups], smooth)
                    for g in self.light_groups:
                        cosines[g] = pm.incidence_cosine(item.group_irradiance[g], item.group_incidence[g], smooth)
                for part in item.parts:
                    # The part's areas count its own faces only: a sample of another material's faces
                    # carries none and is left out (light does not cross a material boundary).
                    rows = slice(part.first, part.first + part.count)
                    components = [c for c in part.components if c in SSS_COMPONENTS]
                    thin, slab_shapes = self._thin_option(item, part)
                    for group, irradiance in sources:
                        gather = ComponentGather(item.positions, part.areas, irradiance, item.sides,
                                                 item.query_positions[rows],
                                                 part.luts, part.components if group is None else components,
                                                 conserve_energy=self.conserve_energy,
                                                 quadrature=self.quadrature, method=self.method,
                                                 cache=self._gather_cache, entry_scale=entry_scale(part),
                                                 normals=item.normals if thin else None,
                                                 query_normals=item.query_normals[rows] if thin else None,
                                                 thickness=item.thickness if thin else None,
                                                 slab_shapes=slab_shapes,
                                                 media=part.media,
                                                 incidence=cosines.get(group) if part.settings["oblique_light"] else None,
                                                 incidence_diffuse=artist_tables(part.settings, part.luts),
                                                 exit_shape=exit_shape(part, item, rows, self._camera) if thin else None)
                        label = item.obj.name if group is None else "{} (light group {})".format(item.obj.name, group)
                        for fraction in gather.steps():
                            yield self._progress("gathering {} {:.0%}".format(label, fraction), fraction)
                        for component in (part.components if group is None else components):
                            name = component if group is None else light_group_name(component, group)
                            item.results[name][rows] = gather.results[component]
                        if group is None:
                            info = dict(gather.info)
                            if item.several:
                                item.info.setdefault("materials", {})[part.material.name] = info
                            # the object's timings are its materials' sums (each gathers its own faces)
                            item.info.update({k: v for k, v in info.items() if not k.endswith("_s")})
                            for key in (k for k in info if k.endswith("_s")):
                                item.info[key] = item.info.get(key, 0.0) + info[key]
                        else:
                            item.info["light_groups_gather_s"] = item.info.get("light_groups_gather_s", 0.0) + \
                                gather.info.get("gather_s", 0.0)
                if self.light_groups:
                    item.info["light_groups"] = list(self.light_groups)
                if item.thin_values:
                    values = prepass_samples.part_values(item)
                    item.results.update(zip(PART_ATTRIBUTES, values))
            self._done += 1

    def _step_commit(self):
        start = time.perf_counter()
        # The light groups' AOV nodes first: the UV route links its images into them.
        for material in {part.material for item in self.items for part in item.parts}:
            light_groups.sync_material(material, self.scene_light_groups)
        prepass_results.commit(self.items, self.scene, self.view_layer, self.cache_dir, self.write_cache_files, self.warn,
                               self.report["objects"], self.quality)
        self.report["commit_s"] = time.perf_counter() - start
        yield 1.0, "done"

    def run(self):
        for fraction, message in self.steps():
            log("{:3.0f}% {}".format(100 * fraction, message))
        return self.report

    def cancel(self):
        """Stop: undo every temporary change (nothing was written yet)."""
        self.cleanup()
        log("cancelled; the scene is as it was")

    def cleanup(self):
        while self._restore:
            undo = self._restore.pop()
            try:
                undo()
            except Exception as error:  # keep restoring the rest
                log("warning: could not restore: {}".format(error))
        for obj in self._temps:
            try:
                mesh = obj.data
                bpy.data.objects.remove(obj, do_unlink=True)
            except ReferenceError:  # already gone with its file (a reload): nothing left to remove
                continue
            if mesh is not None and mesh.users == 0:
                bpy.data.meshes.remove(mesh)
        self._temps.clear()


def bake_scene(scene, **options):
    """The prepass of ``scene`` as every S(wi)SS command runs it (batch frames, plain renders),
    whatever the context's scene is: every S(wi)SS object a render of the scene renders, in any of
    its rendered view layers (prepass_scene.prepass_view_layers). See PrepassJob for the options."""
    groups = prepass_view_layers(scene)
    objects = [obj for _layer, members in groups for obj in members] or None   # none: the job says why
    view_layer = groups[0][0] if groups else scene.view_layers[0]
    with bpy.context.temp_override(scene=scene, view_layer=view_layer):
        return bake_prepass(context=bpy.context, objects=objects, **options)


def view_layer_jobs(context, objects=None, selected_only=False):
    """None when one job in the context's view layer computes ``objects`` (or the view layer's
    objects) with the view layer each one's prepass sees; else [(view layer, [objects])], one job
    each (bake_prepass runs them). Only reads Blender data."""
    scene, current = context.scene, context.view_layer
    if objects is None:
        current.update()
        objects = prepass_objects(scene, current, selected_only)
    groups = {}
    for obj in objects:
        layer = view_layer_of(scene, obj, fallback=current)
        groups.setdefault(layer.name, (layer, []))[1].append(obj)
    if not groups or list(groups) == [current.name]:
        return None
    return list(groups.values())


def bake_prepass(context=None, objects=None, selected_only=False, **options):
    """Run the prepass for the current frame; see PrepassJob for the options. Returns a report:
    {"objects": {name: info}, "warnings": [...], "frame": n}.

    Each object's prepass sees the lights and shadow casters of the first rendered view layer that
    renders it (prepass_scene.view_layer_of; the context's view layer for an object no rendered
    view layer renders): with several view layers, one job per view layer, reports merged."""
    context = context or bpy.context
    groups = view_layer_jobs(context, objects, selected_only)
    if groups is None:
        return PrepassJob(context, objects, selected_only, **options).run()
    # Every job is planned (and checked) before any runs: a refusal in one view layer changes nothing.
    jobs = []
    for layer, members in groups:
        with context.temp_override(view_layer=layer):
            jobs.append((layer, PrepassJob(bpy.context, members, selected_only, **options)))
    merged = None
    for layer, job in jobs:
        with context.temp_override(view_layer=layer):
            job.context = bpy.context
            report = job.run()
        if merged is None:
            merged = report
            continue
        merged["objects"].update(report["objects"])
        merged["warnings"].extend(w for w in report["warnings"] if w not in merged["warnings"])
        for key, value in report.items():
            if key.endswith("_s") and isinstance(value, (int, float)):
                merged[key] = merged.get(key, 0.0) + value
    return merged
