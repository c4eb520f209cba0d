"""The illumination-map prepass (DESIGN.md §2, docs/prepass.md): samples, Cycles irradiance, gather.

    from bl_ext.<repo>.swiss_sss.swiss_sss_addon import prepass
    report = prepass.bake_prepass()                  # current frame, every object with S(wi)SS
    report = prepass.bake_prepass(objects=[obj], samples=16, use_cache=True)

Per object using an S(wi)SS material (one S(wi)SS material per object):

1. a temporary mesh from the evaluated object (modifiers, shape keys, animation applied), refined
   by edge halving on that copy until the sample spacing (prepass_math.choose_spacing) is reached;
   its vertices are the samples (position, normal, a third of the adjacent triangle areas);
2. Cycles bakes DIFFUSE direct + indirect (no colour filter) of all temporary copies to a FLOAT_COLOR
   point attribute: B = E/π. Meanwhile every S(wi)SS material renders as a Lambert of the
   material's albedo and the originals are hidden from rendering; everything is restored after,
   also on error or cancel;
3. each sample is front or back relative to the active camera (none: all front, with a warning);
4. profiles.gather gives, per contract component, V = Σ Rd(|x − x_i|) B_i A_i at the query points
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
import hashlib
import math
import os
import tempfile
import time

import bpy
import numpy as np

from . import api, compat, nodes, prepass_math as pm, prepass_transfer as transfer, state

OUTPUTS = {"sss1_front": ("sss1", "front"), "sss1_back": ("sss1", "back"), "sss1_single": ("sss1_single", "all"),
           "sss2_front": ("sss2", "front"), "sss3_back": ("sss3", "back")}
HASH_PROPERTY = "swiss_sss_prepass_hash"
BAKE_ATTRIBUTE = "swiss_sss_prepass_irradiance"
TEMP_PREFIX = "SwissSSS prepass "
LAMBERT_NODE = "SwissSSS prepass Lambert"
TEXTURE_NODE = "SwissSSS prepass texture "   # + component (UV route)
UV_NODE = "SwissSSS prepass UV"
IMAGE_MARK = "swiss_sss_prepass_image"
DEFAULT_SAMPLES = 16
CACHE_DIR_NAME = "swiss_sss_cache"
CACHE_WIDTH = 1024
QUERY_CHUNK = 2048

SwissSSSError = api.SwissSSSError


def log(message):
    print("S(wi)SS prepass: " + message, flush=True)


# -- profile tables of a material -------------------------------------------------------------------

def material_luts(material, settings=None, bake=True):
    """{table key: profiles.LUT} of a material, read back from its baked lookup images.

    Stale or missing tables are baked first (api.bake_profiles) when ``bake``; otherwise they raise
    SwissSSSError. The images hold Rd and the cumulative energy as float32 (docs/material.md §4).
    """
    from ..profiles import LUT
    settings = settings or api.read_settings(material)
    needed = [k for k in api.LAYER_KEYS if state.layer_needed(settings, k)]
    tables = []
    for key in needed:
        tables.append(key)
        if state.includes_single(settings, key):
            tables.append("sss1_single")
    stale = [k for k in needed if api.layer_state(material, k, settings) != state.BAKED]
    if stale:
        if not bake:
            raise SwissSSSError("material {!r}: profile tables {} are not baked; run bake_profiles".format(
                material.name, ", ".join(stale)))
        api.bake_profiles(material)
    luts = {}
    for key in tables:
        image = getattr(material.swiss_sss, api.LUT_IMAGE_PROPERTY[key])
        if image is None:
            raise SwissSSSError("material {!r}: table {} is missing after baking".format(material.name, key))
        width, height = image.size
        pixels = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(pixels)
        pixels = pixels.reshape(height, width, 4).astype(np.float64)
        luts[key] = LUT(image.get("model", key), float(image["r_max"]), pixels[0, :, :3], pixels[1, :, :3],
                        np.array(image["total"], float), np.array(image["energy_left_out"], float),
                        float(image["tolerance"]), np.zeros(3), {})
    return luts


def smallest_mean_free_path(settings):
    """The smallest mean free path 1/σt′ over the channels of every needed layer (scene units)."""
    values = []
    for key in api.LAYER_KEYS:
        if not state.layer_needed(settings, key):
            continue
        layer = settings[key]
        if layer["input_mode"] == "ARTIST":
            values += [r * layer["radius_scale"] for r in layer["scatter_radius"]]
        else:
            values += [1.0 / max(a + s, 1e-30) for a, s in zip(layer["sigma_a"], layer["sigma_s_prime"])]
    values = [v for v in values if v > 0 and math.isfinite(v)]
    return min(values) if values else None


def bake_albedo(settings, luts):
    """Lambert colour standing in for the material during the irradiance bake: what its surface
    reflects back (front components' weight × total + diffuse), capped at 1 (DESIGN §7)."""
    albedo = np.array(settings["diffuse_color"], float) * settings["diffuse_weight"]
    for component in nodes.signature(settings):
        if component in ("sss1_front", "sss2_front", "sss1_single"):
            key = OUTPUTS[component][0]
            weight = {"sss1_front": settings["sss1"]["weight"], "sss2_front": settings["sss2"]["weight"],
                      "sss1_single": settings["sss1"]["single_weight"]}[component]
            albedo = albedo + weight * luts[key].total
    return tuple(float(v) for v in np.clip(albedo, 0.0, 1.0))


# -- scene queries ---------------------------------------------------------------------------------

def swiss_materials(obj):
    """The enabled S(wi)SS materials in the object's slots (with their slot indices)."""
    found = {}
    for index, slot in enumerate(getattr(obj, "material_slots", ())):
        material = slot.material
        if material is not None and getattr(material, "swiss_sss", None) is not None and \
                material.swiss_sss.enabled and api.group_nodes(material):
            found.setdefault(material, []).append(index)
    return found


def prepass_objects(scene, view_layer, selected_only=False):
    """Mesh objects of the view layer that use an S(wi)SS material and render."""
    out = []
    for obj in view_layer.objects:
        if obj.type != 'MESH' or obj.hide_render or not swiss_materials(obj):
            continue
        if selected_only and not obj.select_get(view_layer=view_layer):
            continue
        out.append(obj)
    return out


def camera_info(scene, depsgraph):
    """The active camera as plain data for prepass_math (None without a camera)."""
    camera = scene.camera
    if camera is None or camera.type != 'CAMERA':
        return None
    evaluated = camera.evaluated_get(depsgraph)
    matrix = np.array(evaluated.matrix_world, dtype=np.float64)
    forward = -matrix[:3, 2]
    forward = forward / max(np.linalg.norm(forward), 1e-300)
    data = evaluated.data
    render = scene.render
    resolution = max(render.resolution_x, render.resolution_y) * render.resolution_percentage / 100.0
    return {"type": "ORTHO" if data.type == 'ORTHO' else "PERSP", "location": matrix[:3, 3].copy(),
            "forward": forward, "fov": float(data.angle), "ortho_scale": float(data.ortho_scale),
            "resolution": max(resolution, 1.0)}


def _mesh_arrays(mesh):
    n = len(mesh.vertices)
    co = np.empty(n * 3, np.float64)
    mesh.vertices.foreach_get("co", co)
    normals = np.empty(n * 3, np.float64)
    mesh.vertices.foreach_get("normal", normals)
    mesh.calc_loop_triangles()
    t = len(mesh.loop_triangles)
    tris = np.empty(t * 3, np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    material_index = np.empty(t, np.int64)
    mesh.loop_triangles.foreach_get("material_index", material_index)
    return co.reshape(n, 3), normals.reshape(n, 3), tris.reshape(t, 3), material_index


def _cache_dir(explicit=None):
    if explicit:
        return bpy.path.abspath(explicit)
    if bpy.data.filepath:
        return bpy.path.abspath("//" + CACHE_DIR_NAME)
    return os.path.join(tempfile.gettempdir(), CACHE_DIR_NAME)


def cache_path(cache_dir, obj, frame):
    return os.path.join(cache_dir, bpy.path.clean_name(obj.name), "{:06d}.exr".format(int(frame)))


def cache_digest(tables_digest, scene, obj):
    """The key a cache file is valid for: the profile tables and components (state.prepass_hash)
    and the scene as the results saw it (api.scene_fingerprint: frame, camera, lights, placement),
    so a moved light or camera never reuses old results."""
    text = "{}:{}".format(tables_digest, api.scene_fingerprint(scene, obj))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()


def write_cache(path, values, digest, frame):
    """Per-vertex results as a float EXR: channels <component>.R/G/B, row-major, CACHE_WIDTH wide."""
    import OpenEXR
    count = next(iter(values.values())).shape[0]
    width = max(1, min(CACHE_WIDTH, count))
    height = max(1, -(-count // width))
    channels = {}
    for name, array in values.items():
        padded = np.zeros((height * width, 3), np.float32)
        padded[:count] = array[:, :3]
        for c, letter in enumerate("RGB"):
            channels["{}.{}".format(name, letter)] = np.ascontiguousarray(padded[:, c].reshape(height, width))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "swiss_sss_hash": digest, "swiss_sss_vertices": int(count), "swiss_sss_frame": int(frame),
              "swiss_sss_components": " ".join(values)}
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with OpenEXR.File(header, channels) as exr:
        exr.write(path)


def read_cache(path, digest=None, count=None):
    """{component: (count, 3)} from a cache file, or None when absent or made with other inputs."""
    try:
        import OpenEXR
    except ImportError:
        return None
    if not os.path.exists(path):
        return None
    with OpenEXR.File(path, separate_channels=True) as exr:
        header = exr.header()
        n = int(header.get("swiss_sss_vertices", -1))
        if (digest is not None and header.get("swiss_sss_hash") != digest) or (count is not None and n != count):
            return None
        channels = {name: channel.pixels for name, channel in exr.channels().items()}
        out = {}
        for name in str(header.get("swiss_sss_components", "")).split():
            out[name] = np.stack([channels["{}.{}".format(name, c)].ravel()[:n] for c in "RGB"], axis=1)
    return out


# -- the job ---------------------------------------------------------------------------------------

class _Item:
    """One object's plan and intermediate data."""

    def __init__(self, obj, material, slots):
        self.obj, self.material, self.slots = obj, material, slots
        self.settings = api.read_settings(material)
        self.components = [c for c in nodes.signature(self.settings) if c in OUTPUTS]
        self.digest = state.prepass_hash(self.settings)
        self.luts = {}
        self.temp = None
        self.cached = None
        self.info = {}


class PrepassJob:
    """The prepass as steps (for the modal operator's progress and Esc) or all at once (``run``)."""

    def __init__(self, context=None, objects=None, selected_only=False, samples=DEFAULT_SAMPLES,
                 use_cache=False, write_cache_files=True, cache_dir=None, albedo="material",
                 conserve_energy=True, quadrature=True, method="auto", max_samples=pm.MAX_SAMPLES):
        self.context = context or bpy.context
        self.scene = self.context.scene
        self.view_layer = self.context.view_layer
        self.samples = int(samples)
        self.use_cache, self.write_cache_files = use_cache, write_cache_files
        self.cache_dir = _cache_dir(cache_dir)
        self.albedo, self.conserve_energy, self.method = albedo, conserve_energy, method
        self.quadrature = quadrature
        self.max_samples = int(max_samples)
        self.warnings = []
        self.report = {"objects": {}, "warnings": self.warnings, "frame": self.scene.frame_current}
        self._restore = []             # callables, run in reverse by cleanup()
        self._temps = []
        self._done = False
        self._uv_materials = {}        # material name -> the object taking the UV route with it
        if self.samples < 1:
            raise SwissSSSError("samples: the bake needs at least 1 sample (got {})".format(samples))
        if albedo not in ("material", "white"):
            raise SwissSSSError("albedo: 'material' or 'white' (got {!r})".format(albedo))
        self.items = self._plan(objects, selected_only)

    # planning: everything is checked before anything changes
    def _plan(self, objects, selected_only):
        if objects is None:
            objects = prepass_objects(self.scene, self.view_layer, selected_only)
            if not objects:
                raise SwissSSSError("no {}mesh object uses an enabled S(wi)SS material".format(
                    "selected " if selected_only else ""))
        items, meshes = [], {}
        for obj in objects:
            if obj is None or obj.type != 'MESH':
                raise SwissSSSError("object {!r} is not a mesh; the prepass writes mesh attributes".format(
                    getattr(obj, "name", obj)))
            if compat.is_linked_data(obj) or compat.is_linked_data(obj.data):
                raise SwissSSSError("object {!r} (or its mesh) is linked from a library and read-only".format(obj.name))
            if self.scene.objects.get(obj.name) is not obj:
                raise SwissSSSError("object {!r} is not in the scene {!r}".format(obj.name, self.scene.name))
            found = swiss_materials(obj)
            if not found:
                raise SwissSSSError("object {!r} uses no enabled S(wi)SS material".format(obj.name))
            if len(found) > 1:
                raise SwissSSSError("object {!r} uses {} S(wi)SS materials ({}); the prepass supports one "
                                    "per object".format(obj.name, len(found), ", ".join(m.name for m in found)))
            if obj.data.name in meshes:
                raise SwissSSSError("objects {!r} and {!r} share the mesh {!r}; their results would overwrite "
                                    "each other: make the mesh single-user".format(meshes[obj.data.name], obj.name,
                                                                                   obj.data.name))
            meshes[obj.data.name] = obj.name
            for name in OUTPUTS:
                existing = obj.data.attributes.get(name)
                if existing is not None and (existing.data_type != 'FLOAT_COLOR' or existing.domain != 'POINT'):
                    raise SwissSSSError("mesh {!r} already has an attribute {!r} of type {} on {}; the prepass "
                                        "needs that name for a FLOAT_COLOR point attribute: rename it".format(
                                            obj.data.name, name, existing.data_type, existing.domain))
            flag = obj.data.attributes.get(nodes.PREPASS_FLAG)
            if flag is not None and (flag.data_type != 'FLOAT' or flag.domain != 'POINT'):
                raise SwissSSSError("mesh {!r} has an attribute {!r} that is not a FLOAT point attribute".format(
                    obj.data.name, nodes.PREPASS_FLAG))
            material, slots = next(iter(found.items()))
            errors = api.validation.validate(api.read_settings(material))
            if errors:
                raise SwissSSSError("material {!r}: {}".format(material.name, "; ".join(errors)))
            items.append(_Item(obj, material, slots))
        if self.scene.camera is None:
            self.warn("no active camera: every sample counts as front (back components stay black)")
        try:
            from .. import profiles
            if not profiles.HAVE_NUMBA:
                self.warn("numba is not available ({}): the numpy path is used (same numbers, slower)".format(
                    profiles.NUMBA_ERROR))
        except ImportError as error:
            raise SwissSSSError("the physics package (profiles/) is not available: {}".format(error))
        return items

    def warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)
            log("warning: " + message)

    # steps
    def steps(self):
        """Generator of (fraction done, message); the last step writes the results."""
        try:
            total = 2 * len(self.items) + 2
            done = 0
            for item in self.items:
                item.luts = material_luts(item.material, item.settings)
                yield done / total, "tables of {}".format(item.material.name)
            depsgraph = self.context.evaluated_depsgraph_get()
            camera = camera_info(self.scene, depsgraph)
            for item in self.items:
                start = time.perf_counter()
                self._prepare(item, depsgraph, camera)
                item.info["sample_s"] = time.perf_counter() - start
                done += 1
                yield done / total, "sampled {} ({} samples)".format(item.obj.name, item.info.get("samples", 0))
            pending = [item for item in self.items if item.cached is None]
            if pending:
                start = time.perf_counter()
                self._bake(pending)
                for item in pending:
                    item.info["bake_s"] = (time.perf_counter() - start) / len(pending)
            done += 1
            yield done / total, "baked irradiance ({} object{})".format(len(pending), "" if len(pending) == 1 else "s")
            for item in self.items:
                if item.cached is None:
                    for fraction in self._gather(item, camera):
                        yield (done + fraction) / total, "gathering {} {:.0%}".format(item.obj.name, fraction)
                done += 1
            start = time.perf_counter()
            self._commit()
            self.report["commit_s"] = time.perf_counter() - start
            self._done = True
            yield 1.0, "done"
        finally:
            self.cleanup()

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
            mesh = obj.data
            bpy.data.objects.remove(obj, do_unlink=True)
            if mesh is not None and mesh.users == 0:
                bpy.data.meshes.remove(mesh)
        self._temps.clear()

    # 1: samples on a temporary copy of the evaluated mesh
    def _prepare(self, item, depsgraph, camera):
        import bmesh
        obj = item.obj
        evaluated = obj.evaluated_get(depsgraph)
        matrix = np.array(evaluated.matrix_world, dtype=np.float64)
        mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=False, depsgraph=depsgraph)
        mesh.name = TEMP_PREFIX + obj.name
        temp = bpy.data.objects.new(TEMP_PREFIX + obj.name, mesh)
        self._temps.append(temp)
        item.temp = temp
        temp.matrix_world = evaluated.matrix_world
        co, _normals, tris, material_index = _mesh_arrays(mesh)
        if tris.shape[0] == 0:
            raise SwissSSSError("object {!r} has no faces after its modifiers: nothing to sample".format(obj.name))
        world = pm.transform_points(matrix, co)
        own = np.isin(material_index, item.slots).astype(np.float64)
        item.query_positions = world
        item.query_areas = pm.vertex_areas(world, tris, own)
        base_count = len(obj.data.vertices)
        same_topology = len(co) == base_count and len(mesh.polygons) == len(obj.data.polygons)
        if same_topology:
            item.route, item.query_index = "vertex", None
        else:
            # The evaluated topology differs (subdivision, mirror, ...): each base vertex takes the
            # value of the evaluated vertex nearest to it (object space); Cycles interpolates between.
            from mathutils import kdtree
            tree = kdtree.KDTree(len(co))
            for index, point in enumerate(co):
                tree.insert(point, index)
            tree.balance()
            base = np.empty(base_count * 3)
            obj.data.vertices.foreach_get("co", base)
            item.query_index = np.array([tree.find(p)[1] for p in base.reshape(-1, 3)], np.int64) \
                if base_count else np.zeros(0, np.int64)
            item.route = "geometry nodes transfer"
            item.evaluated_points = co.copy()
            self.warn("object {!r}: its modifiers change the topology ({} -> {} vertices); the results reach the "
                      "render through the '{}' modifier".format(obj.name, base_count, len(co), transfer.MODIFIER_NAME))
        # density
        mfp = smallest_mean_free_path(item.settings)
        distance = pm.nearest_distance_to_box(camera["location"], world) if camera else 0.0
        footprint = pm.pixel_footprint(camera, distance)
        mode = item.settings["illumination_source"]
        spacing = pm.choose_spacing(mfp, footprint, mode, item.settings["illumination_density"])
        edge = pm.sample_spacing(item.query_areas)
        steps, capped = pm.subdivision_steps(edge, spacing, len(co), self.max_samples)
        if capped:
            self.warn("object {!r}: sample spacing {:.3g} not reached (mean edge {:.3g} after {} refinements, "
                      "budget {} samples)".format(obj.name, spacing, edge / 2 ** steps, steps, self.max_samples))
        item.uv = None
        if item.route == "vertex":
            self._plan_uv_route(item, mesh, world, tris, own, spacing, edge)
        if steps:
            bm = bmesh.new()
            bm.from_mesh(mesh)
            bmesh.ops.triangulate(bm, faces=[f for f in bm.faces if len(f.verts) > 4])
            for _ in range(steps):
                bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True)
            bm.to_mesh(mesh)
            bm.free()
            mesh.update()
        item.info.update({"route": item.route, "queries": int(len(world)),
                          "spacing": float(spacing), "mesh_spacing": float(edge), "refinements": int(steps),
                          "footprint": float(footprint), "mfp_min": float(mfp)})
        co, normals, tris, material_index = _mesh_arrays(mesh)
        item.positions = pm.transform_points(matrix, co)
        item.normals = pm.transform_normals(matrix, normals)
        item.areas = pm.vertex_areas(item.positions, tris, np.isin(material_index, item.slots).astype(np.float64))
        item.sides = pm.classify_sides(item.positions, item.normals, camera)
        item.info["samples"] = int(len(co))
        item.info["back_fraction"] = float(np.mean(item.sides == pm.BACK)) if len(co) else 0.0
        attribute = mesh.color_attributes.new(BAKE_ATTRIBUTE, 'FLOAT_COLOR', 'POINT')
        item.bake_attribute = attribute.name
        mesh.color_attributes.active_color = attribute
        for index, slot in enumerate(obj.material_slots):
            if index < len(mesh.materials):
                mesh.materials[index] = slot.material
        if self.use_cache:
            count = len(item.query_positions)
            item.cached = read_cache(cache_path(self.cache_dir, obj, self.scene.frame_current),
                                     cache_digest(item.digest, self.scene, obj), count)
            if item.cached is not None and not all(c in item.cached for c in item.components):
                item.cached = None
            if item.cached is not None:
                item.info["from_cache"] = True

    def _plan_uv_route(self, item, mesh, world, tris, own, spacing, edge):
        """UV route (docs/prepass.md §6): on a mesh much coarser than the samples (vertex spacing >
        UV_COARSE sample spacings) with a UV map, the results are also gathered at the texel centres
        of an image per component, read by the node group through that UV map."""
        obj = item.obj
        if not edge > pm.UV_COARSE * spacing:
            return
        layers = obj.data.uv_layers
        uv_layer = next((layer for layer in layers if layer.active_render), None) or layers.active
        if uv_layer is None:
            self.warn("object {!r}: its mesh is coarser than the SSS needs ({:.3g} vs {:.3g}) and has no UV map: "
                      "the SSS is interpolated between its vertices".format(obj.name, edge, spacing))
            return
        other = self._uv_materials.get(item.material.name)
        if other is not None:
            self.warn("object {!r}: material {!r} already takes the UV route for {!r}; one object per material: "
                      "the SSS is interpolated between its vertices".format(obj.name, item.material.name, other))
            return
        mesh.calc_loop_triangles()
        loops = np.empty(len(mesh.loop_triangles) * 3, np.int64)
        mesh.loop_triangles.foreach_get("loops", loops)
        uv = np.empty(len(obj.data.loops) * 2, np.float64)
        uv_layer.data.foreach_get("uv", uv)
        keep = own > 0
        uv_tris = uv.reshape(-1, 2)[loops.reshape(-1, 3)][keep]
        world_tris = world[tris][keep]
        size = pm.uv_image_size(uv_tris, world_tris, spacing)
        if size is None:
            self.warn("object {!r}: its UV map {!r} covers no area: the SSS is interpolated between its "
                      "vertices".format(obj.name, uv_layer.name))
            return
        texels, points = pm.uv_texels(uv_tris, world_tris, size)
        if not len(texels):
            return
        self._uv_materials[item.material.name] = obj.name
        item.uv = {"map": uv_layer.name, "size": size, "texels": texels, "first": len(item.query_positions)}
        item.query_positions = np.concatenate([item.query_positions, points])
        item.route = "uv texture"
        item.info.update({"uv_map": uv_layer.name, "uv_size": size, "texels": int(len(texels))})

    # 2: Cycles bake of every temporary copy at once
    def _bake(self, items):
        scene, view_layer = self.scene, self.view_layer
        for item in items:
            scene.collection.objects.link(item.temp)
        self._swap_materials()
        originals = [item.obj for item in self.items]
        hidden = [(obj, obj.hide_render) for obj in originals]
        self._restore.append(lambda: [setattr(o, "hide_render", h) for o, h in hidden])
        for obj in originals:
            obj.hide_render = True
        selection = [(obj, obj.select_get(view_layer=view_layer)) for obj in view_layer.objects]
        active = view_layer.objects.active
        self._restore.append(lambda: self._restore_selection(selection, active))
        for obj in view_layer.objects:
            if obj.select_get(view_layer=view_layer):
                obj.select_set(False, view_layer=view_layer)
        temps = [item.temp for item in items]
        for obj in temps:
            obj.select_set(True, view_layer=view_layer)
        view_layer.objects.active = temps[0]
        engine, samples = scene.render.engine, scene.cycles.samples
        self._restore.append(lambda: (setattr(scene.render, "engine", engine),
                                      setattr(scene.cycles, "samples", samples)))
        scene.render.engine = 'CYCLES'
        scene.cycles.samples = self.samples
        with self.context.temp_override(scene=scene, view_layer=view_layer, active_object=temps[0],
                                        object=temps[0], selected_objects=temps, selected_editable_objects=temps):
            result = bpy.ops.object.bake(type='DIFFUSE', pass_filter={'DIRECT', 'INDIRECT'},
                                         target='VERTEX_COLORS', use_selected_to_active=False, use_clear=True)
        if 'FINISHED' not in result:
            raise SwissSSSError("the Cycles bake did not finish ({})".format(result))
        for item in items:
            mesh = item.temp.data
            attribute = mesh.color_attributes[item.bake_attribute]
            values = np.empty(len(attribute.data) * 4, np.float32)
            attribute.data.foreach_get("color", values)
            item.irradiance = pm.sanitize(values.reshape(-1, 4)[:, :3]).astype(np.float64)

    @staticmethod
    def _restore_selection(selection, active):
        for obj, selected in selection:
            try:
                obj.select_set(selected)
            except (ReferenceError, RuntimeError):
                pass
        bpy.context.view_layer.objects.active = active

    def _swap_materials(self):
        """Every S(wi)SS material of the scene renders as a Lambert of its albedo during the bake."""
        used = {}
        for obj in self.scene.objects:
            for material in swiss_materials(obj):
                used[material.name] = material
        for material in used.values():
            tree = material.node_tree
            output = compat.material_output_node(tree)
            created = output is None
            if created:
                output = tree.nodes.new("ShaderNodeOutputMaterial")
            surface = compat.socket(output.inputs, "Surface")
            previous = [(link.from_node.name, link.from_socket.identifier) for link in surface.links]
            lambert = tree.nodes.new("ShaderNodeBsdfDiffuse")
            lambert.name = lambert.label = LAMBERT_NODE
            settings = api.read_settings(material)
            colour = (1.0, 1.0, 1.0)
            if self.albedo == "material":
                item = next((i for i in self.items if i.material == material and i.luts), None)
                luts = item.luts if item else None
                if luts is None:
                    try:
                        luts = material_luts(material, settings, bake=False)
                    except SwissSSSError:
                        luts = None
                if luts is not None:
                    colour = bake_albedo(settings, luts)
            compat.socket(lambert.inputs, "Color").default_value = colour + (1.0,)
            tree.links.new(lambert.outputs[0], surface)
            lambert_name, output_name = lambert.name, output.name

            def restore(material=material, lambert_name=lambert_name, output_name=output_name,
                        previous=previous, created=created):
                tree = material.node_tree
                node = tree.nodes.get(lambert_name)
                if node is not None:
                    tree.nodes.remove(node)
                output = tree.nodes.get(output_name)
                if created and output is not None:
                    tree.nodes.remove(output)
                elif output is not None:
                    for from_name, identifier in previous:
                        if from_name in tree.nodes:
                            tree.links.new(compat.socket(tree.nodes[from_name].outputs, identifier),
                                           compat.socket(output.inputs, "Surface"))
            self._restore.append(restore)

    # 4: gather
    def _gather(self, item, camera):
        from ..profiles import gather as gather_module
        start = time.perf_counter()
        queries = item.query_positions
        by_lut = {}
        for component in item.components:
            key, side = OUTPUTS[component]
            by_lut.setdefault(key, []).append((component, side))
        results = {c: np.zeros((len(queries), 3)) for c in item.components}
        # Only samples that carry area take part (degenerate faces and loose vertices carry none; a
        # zero-area sample at a query point would be a 0 x infinity in the gather's point rule).
        keep = item.areas > 0
        positions, areas, power, sides = item.positions[keep], item.areas[keep], item.irradiance[keep], item.sides[keep]
        scale_info = {}
        jobs = []
        energy_start = time.perf_counter()

        def lattice_gather(*args):
            # The quadrature factor from the gather itself (exact sums): it follows its near-field rule.
            return gather_module.gather(*args, method="brute")
        all_weights = None
        if self.conserve_energy and len(positions):
            # How much of each sample's power its profile hands to the surface (the samples' own
            # dense quadrature); more than the profile's total happens in thin and concave parts.
            # One traversal for every table.
            keys = list(by_lut)
            all_weights = gather_module.gather(positions, areas, np.ones((len(positions), 3)),
                                               np.zeros(len(positions), np.int8), positions,
                                               {k: item.luts[k] for k in keys}, [(k, "all") for k in keys],
                                               method=self.method)
        for number_key, (key, wanted) in enumerate(by_lut.items()):
            irradiance = power
            if all_weights is not None:
                weights = all_weights[:, number_key]
                lattice = pm.lattice_factors(item.luts[key], np.sqrt(areas), gather=lattice_gather) \
                    if self.quadrature else None
                scale = pm.energy_scale(weights, item.luts[key].total, lattice)
                scale_info[key] = float(np.mean(scale < 0.999))
                irradiance = power * scale
            elif self.quadrature:
                irradiance = power / np.clip(pm.lattice_factors(item.luts[key], np.sqrt(areas),
                                                                gather=lattice_gather), 0.2, 1.0)
            jobs.append((key, wanted, irradiance))
        item.info["energy_capped_fraction"] = scale_info
        item.info["energy_s"] = time.perf_counter() - energy_start
        # Σ B A: the power entering the object over π c, in the units of Σ V A over its surface.
        item.info["entering"] = [float(v) for v in (power * areas[:, None]).sum(axis=0)]
        count = max(1, len(queries))
        chunks = list(range(0, len(queries), QUERY_CHUNK)) or [0]
        # One tree per table, built once and queried chunk by chunk (chunked results are identical
        # to one call; rebuilding per chunk dominated the gather at 400k samples).
        gatherers = []
        if len(positions) and len(queries):
            for key, wanted, irradiance in jobs:
                gatherers.append((wanted, gather_module.Gatherer(
                    positions, areas, irradiance, sides, {key: item.luts[key]},
                    [(key, side) for _c, side in wanted], method=self.method, n_queries=len(queries))))
        for number, first in enumerate(chunks):
            part = queries[first:first + QUERY_CHUNK]
            if len(part):
                for wanted, gatherer in gatherers:
                    out = gatherer(part)
                    for o, (component, _side) in enumerate(wanted):
                        results[component][first:first + len(part)] = out[:, o]
            yield min(1.0, (first + QUERY_CHUNK) / count)
        item.results = {c: pm.sanitize(v) for c, v in results.items()}
        item.info["gather_s"] = time.perf_counter() - start

    # 5: results on the objects (the only step that changes the user's data)
    def _commit(self):
        frame = self.scene.frame_current
        for item in self.items:
            obj, mesh = item.obj, item.obj.data
            results = item.cached if item.cached is not None else item.results
            count = len(mesh.vertices)
            queried = results
            if item.query_index is not None:
                transfer.write(obj, item.evaluated_points, {c: results[c] for c in item.components})
                results = {c: results[c][item.query_index] for c in item.components}   # base-mesh fallback
            else:
                transfer.remove(obj)
            active_name = mesh.color_attributes.active_color_name if mesh.color_attributes.active_color else None
            render_index = mesh.color_attributes.render_color_index
            for component in item.components:
                values = np.ones((count, 4), np.float32)
                values[:, :3] = pm.sanitize(results[component])[:count]
                attribute = mesh.color_attributes.get(component)
                if attribute is None:
                    attribute = mesh.color_attributes.new(component, 'FLOAT_COLOR', 'POINT')
                attribute.data.foreach_set("color", values.ravel())
            flag = mesh.attributes.get(nodes.PREPASS_FLAG)
            if flag is None:
                flag = mesh.attributes.new(nodes.PREPASS_FLAG, 'FLOAT', 'POINT')
            flag.data.foreach_set("value", np.ones(count, np.float32))
            self._commit_uv(item, results)
            if active_name is not None and active_name in mesh.color_attributes:
                mesh.color_attributes.active_color = mesh.color_attributes[active_name]
            if 0 <= render_index < len(mesh.color_attributes):
                mesh.color_attributes.render_color_index = render_index
            obj[HASH_PROPERTY] = item.digest
            obj[api.SCENE_PROPERTY] = api.scene_fingerprint(self.scene, obj)
            mesh.update()
            item.info["components"] = list(item.components)
            if self.write_cache_files and item.cached is None and item.components:
                path = cache_path(self.cache_dir, obj, frame)
                try:
                    write_cache(path, {c: queried[c] for c in item.components},
                                cache_digest(item.digest, self.scene, obj), frame)
                    item.info["cache"] = path
                except (ImportError, OSError) as error:
                    self.warn("could not write the cache {}: {}".format(path, error))
            self.report["objects"][obj.name] = item.info


    def _commit_uv(self, item, results):
        """UV route: one float image per component (packed, Non-Color), an Image Texture per component
        in the material feeding the group's "<component> Texture" input, and ``sss_prepass_uv`` = 1
        on the mesh; any other route sets that flag to 0 (the attributes are read again)."""
        obj, mesh = item.obj, item.obj.data
        flag = mesh.attributes.get(nodes.UV_ROUTE_FLAG)
        if item.uv is None:
            if flag is not None:
                flag.data.foreach_set("value", np.zeros(len(mesh.vertices), np.float32))
            return
        if flag is None:
            flag = mesh.attributes.new(nodes.UV_ROUTE_FLAG, 'FLOAT', 'POINT')
        flag.data.foreach_set("value", np.ones(len(mesh.vertices), np.float32))
        size, texels, first = item.uv["size"], item.uv["texels"], item.uv["first"]
        tree = item.material.node_tree
        group = api.group_nodes(item.material)[0]
        uv_node = tree.nodes.get(UV_NODE)
        if uv_node is None:
            uv_node = tree.nodes.new("ShaderNodeUVMap")
            uv_node.name = uv_node.label = UV_NODE
            uv_node.location = (group.location.x - 600, group.location.y - 400)
        uv_node.uv_map = item.uv["map"]
        images = {}
        for number, component in enumerate(item.components):
            pixels = pm.uv_image(size, texels, pm.sanitize(results[component][first:first + len(texels)]))
            name = "SwissSSS {} {}".format(obj.name, component)[:63]
            image = bpy.data.images.get(name)
            if image is not None and (tuple(image.size) != (size, size) or not image.is_float):
                bpy.data.images.remove(image)
                image = None
            if image is None:
                image = bpy.data.images.new(name, size, size, alpha=False, float_buffer=True)
            image.colorspace_settings.name = 'Non-Color'
            image.pixels.foreach_set(pixels.ravel())
            image.update()
            image.pack()
            image[IMAGE_MARK] = obj.name
            node_name = TEXTURE_NODE + component
            node = tree.nodes.get(node_name)
            if node is None:
                node = tree.nodes.new("ShaderNodeTexImage")
                node.name = node.label = node_name
                node.location = (group.location.x - 300, group.location.y - 300 * number - 400)
            node.image, node.interpolation, node.extension = image, 'Linear', 'EXTEND'
            tree.links.new(uv_node.outputs[0], node.inputs[0])
            for target in api.group_nodes(item.material):
                tree.links.new(compat.socket(node.outputs, "Color"),
                               next(s for s in target.inputs if s.name == nodes.TEXTURE_INPUT.format(component)))
            images[component] = image.name
        item.info["images"] = images


def bake_prepass(context=None, objects=None, selected_only=False, **options):
    """Run the prepass for the current frame; see PrepassJob for the options. Returns a report:
    {"objects": {name: info}, "warnings": [...], "frame": n}."""
    job = PrepassJob(context, objects, selected_only, **options)
    return job.run()
