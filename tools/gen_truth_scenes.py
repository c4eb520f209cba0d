#!/usr/bin/env python3
"""Volumetric ground truth on geometry, rendered by Cycles (issue 15, PHYSICS.md §11).

At η = 1 a medium is a closed mesh whose material has no surface shader and a volume of Volume
Scatter (white, density σs, anisotropy g) + Volume Absorption (black, density σa): Cycles' path
tracer then simulates the radiative transfer itself (homogeneous: exact distance sampling), with
volume bounces 1024, no clamping, no denoising. One grey render per colour channel (a chromatic
medium is much noisier in one render) and two seeds per render, whose difference is the truth's
own noise. Lengths in metres, σ in 1/m (Blender's density).

Media (``MEDIA``; Jensen et al. 2001's table, PHYSICS.md §7, reduced coefficients with g = 0,
plus a translucent one):
  skin      skin1: σs' = 0.74, 0.88, 1.01 /mm, σa = 0.032, 0.17, 0.48 /mm
  marble    σs' = 2.19, 2.62, 3.00 /mm, σa = 0.0021, 0.0041, 0.0071 /mm
  translucent  σs = 0.20, 0.25, 0.30 /mm, σa = 0.002, 0.02, 0.06 /mm (red passes thin parts)

Scenes (``SCENES``; each lit by a key area light in front and a rim spot behind, the lights hidden
from the camera, orthographic camera on -Y, film transparent: alpha is the object's mask):
  plate     an ear-like thin plate (40 mm x 3 mm x 50 mm, its rims rounded by a bevel)
  wedge     a wedge 0.5 -> 12 mm thick across the image
  sphere    spheres of radius 2, 10 and 30 mm side by side
  cylinder  a cylinder of radius 5 mm
  bowl      a concave bowl (a thick hemispherical shell) seen from inside
  head      the head-like hold-out scene (``HEAD_PARTS``): cranium, face, nose and two 4 mm ears,
            ellipsoids joined and voxel-remeshed (1 mm) into one closed surface, 0.22 m tall; seen
            from the front left (the left ear in view), its lights 2.5x as far, the key on the
            camera's side; its .npz also holds ``labels`` (per pixel: 1 ears, 2 face, 3 rest,
            ``head_labels``), the parts bench_accuracy.py measures apart
and the validation set (``slab_checks``), compared in tests/blender/test_volumetric_truth.py with
the finite-slab Monte Carlo (tests/reference/slab_mc.py):
  slab R    a slab under a uniform white world with a black backing: by reciprocity the pixel at
            normal view is the slab's total reflectance for a normal beam (R);
  slab T    the same slab, black world, an emitting plane (radiance 1) behind: the pixel is its
            total transmittance T (diffuse + the unscattered exp(-τ));
  absorber  a cube of pure absorber in front of the emitting plane: exp(-σa L) (the medium check).

Writes one .npz per scene and medium into --out (default tests/data/truth): per channel the mean
image of the two seeds (H, W), their difference, the alpha mask, and the settings as JSON.
--slabs (or --slabs-only) also writes slabs.npz: each medium's channels as slabs of 0.25-30 mean
free paths (``SLAB_TAUS``), total reflectance R (lit from the front) and transmittance T (lit
from behind) of a normal beam with their standard errors (``render_slabs``).

--figure PNG draws every stored scene of --out (the three channels' means as one RGB image) as a
grid, scenes by rows, media by columns (docs/figures/truth_scenes.png); --figure-only skips rendering.

Usage: gen_truth_scenes.py [--scenes plate,wedge,...] [--media skin,marble,translucent] [--size 64]
                           [--samples 256] [--out DIR] [--slabs | --slabs-only] [--figure PNG [--figure-only]]
       gen_truth_scenes.py --slab-figure PNG [--out DIR]
       gen_truth_scenes.py --exit-factors     (the Lambertian-exit check of docs/accuracy.md §4)
"""
import argparse
import json
import math
import os
import sys
import tempfile

if __name__ == "__main__":  # started as written (tools/gen_truth_scenes.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MM = 1e-3
# {name: (σs, σa, g)}, RGB, 1/m
MEDIA = {
    "skin": ((740.0, 880.0, 1010.0), (32.0, 170.0, 480.0), 0.0),
    "marble": ((2190.0, 2620.0, 3000.0), (2.1, 4.1, 7.1), 0.0),
    "translucent": ((200.0, 250.0, 300.0), (2.0, 20.0, 60.0), 0.0),
}
SCENES = ("plate", "wedge", "sphere", "cylinder", "bowl", "head")
SLAB_TAUS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0)   # optical thicknesses of the stored slabs
VOLUME_BOUNCES = 1024
CAMERA_WIDTH = 0.12    # m: what the geometry scenes' orthographic camera sees across

# The head-like hold-out scene: a union of ellipsoids made one closed surface by a voxel remesh.
# {part: (centre, half-axes, rotation about z in degrees)}, metres; it faces -Y, z is up, the ears
# are 4 mm thick plates at the sides, their front edges sunk into the cranium.
HEAD_PARTS = {
    "cranium": ((0.0, 0.012, 0.022), (0.074, 0.092, 0.094), 0.0),
    "face": ((0.0, -0.018, -0.032), (0.060, 0.072, 0.078), 0.0),
    "nose": ((0.0, -0.086, -0.012), (0.011, 0.018, 0.024), 0.0),
    "ear_l": ((-0.079, 0.014, -0.002), (0.002, 0.019, 0.030), 28.0),
    "ear_r": ((0.079, 0.014, -0.002), (0.002, 0.019, 0.030), -28.0),
}
HEAD_VOXEL = 1.0 * MM              # the remesh's voxel: the mesh's edge length
HEAD_SCALE = 2.5                   # its lights: the small scenes' 2.5x as far (2.5² as strong), the key mirrored
HEAD_CAMERA_WIDTH = 0.26           # m; the camera looks from the front left (the left ear in view)
HEAD_CAMERA_YAW = 55.0             # degrees from -Y towards -X
HEAD_LABELS = {"ears": 1, "face": 2, "rest": 3}


def _clear(bpy):
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.unit_settings.scale_length = 1.0
    return scene


def settings(scene, size, samples, seed=1):
    """Cycles as a volumetric path tracer: CPU, no denoising, no clamping, 1024 volume bounces."""
    scene.render.engine = 'CYCLES'
    c = scene.cycles
    c.device = 'CPU'
    c.samples = samples
    c.seed = seed
    c.use_denoising = False
    c.use_adaptive_sampling = False
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.max_bounces = VOLUME_BOUNCES            # Cycles caps both at 1024
    c.volume_bounces = VOLUME_BOUNCES
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0
    c.transparent_max_bounces = 16
    c.caustics_reflective = c.caustics_refractive = True
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = 'Standard'


def _use_nodes(bpy, datablock):
    """Node trees on: use_nodes on 4.x; always on (and deprecated) on 5.x."""
    if bpy.app.version < (5, 0, 0) and not datablock.use_nodes:
        datablock.use_nodes = True


def medium_material(bpy, name, sigma_s, sigma_a, g):
    """No surface shader (η = 1), Volume Scatter + Volume Absorption, homogeneous."""
    material = bpy.data.materials.new(name)
    _use_nodes(bpy, material)
    tree = material.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    scatter = tree.nodes.new("ShaderNodeVolumeScatter")
    scatter.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    scatter.inputs["Density"].default_value = float(sigma_s)
    scatter.inputs["Anisotropy"].default_value = float(g)
    absorb = tree.nodes.new("ShaderNodeVolumeAbsorption")
    absorb.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    absorb.inputs["Density"].default_value = float(sigma_a)
    add = tree.nodes.new("ShaderNodeAddShader")
    tree.links.new(scatter.outputs[0], add.inputs[0])
    tree.links.new(absorb.outputs[0], add.inputs[1])
    tree.links.new(add.outputs[0], out.inputs["Volume"])
    if hasattr(material, "cycles") and hasattr(material.cycles, "homogeneous_volume"):
        material.cycles.homogeneous_volume = True
    return material


def _surface_material(bpy, name, emission=None):
    """Black Lambert (emission None) or an emitter of radiance ``emission``."""
    material = bpy.data.materials.new(name)
    _use_nodes(bpy, material)
    tree = material.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    if emission is None:
        shader = tree.nodes.new("ShaderNodeBsdfDiffuse")
        shader.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    else:
        shader = tree.nodes.new("ShaderNodeEmission")
        shader.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        shader.inputs["Strength"].default_value = float(emission)
    tree.links.new(shader.outputs[0], out.inputs["Surface"])
    return material


def _world(bpy, scene, strength):
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    _use_nodes(bpy, world)
    background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = float(strength)


def _box(bpy, name, size, location, material):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=location)
    obj = bpy.context.active_object
    obj.name = name
    obj.scale = size
    obj.data.materials.append(material)
    return obj


def _ortho_camera(bpy, scene, location, rotation, width):
    bpy.ops.object.camera_add(location=location, rotation=rotation)
    camera = bpy.context.active_object
    camera.data.type = 'ORTHO'
    camera.data.ortho_scale = width
    scene.camera = camera
    return camera


def slab_scene(bpy, kind, thickness, sigma_s, sigma_a, g, size=16, samples=128, seed=1):
    """The validation scenes (module docstring): kind 'R' (white world, black backing), 'T' (black
    world, emitter behind) or 'absorber' (σs ignored: a pure absorber in front of the emitter).
    The slab's front face is z = 0, its back z = -thickness; it is 200 mean free paths wide; the
    camera looks down -z at its centre, over 2 % of its width."""
    scene = _clear(bpy)
    settings(scene, size, samples, seed)
    sigma_t = sigma_s + sigma_a
    width = 200.0 / sigma_t
    gap = 1e-3 * thickness
    medium = medium_material(bpy, "Medium", 0.0 if kind == "absorber" else sigma_s, sigma_a, g)
    _box(bpy, "Slab", (width, width, thickness), (0.0, 0.0, -0.5 * thickness), medium)
    behind = (0.0, 0.0, -thickness - gap - 0.5e-3 * thickness)
    if kind == "R":
        _world(bpy, scene, 1.0)
        _box(bpy, "Backing", (1.2 * width, 1.2 * width, 1e-3 * thickness), behind, _surface_material(bpy, "Black"))
    else:
        _world(bpy, scene, 0.0)
        _box(bpy, "Emitter", (1.2 * width, 1.2 * width, 1e-3 * thickness), behind,
             _surface_material(bpy, "Emitter", emission=1.0))
    _ortho_camera(bpy, scene, (0.0, 0.0, 10.0 * thickness + 1.0), (0.0, 0.0, 0.0), 0.02 * width)
    return scene


def render_rgba(bpy, scene, seed=None):
    """Render the scene; (H, W, 4) float32 linear pixels read back from an OpenEXR."""
    if seed is not None:
        scene.cycles.seed = seed
    settings_ = scene.render.image_settings
    settings_.file_format = 'OPEN_EXR'
    settings_.color_depth = '32'
    scene.render.filepath = os.path.join(tempfile.mkdtemp(prefix="swiss_truth_"), "frame.exr")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath, check_existing=False)
    try:
        pixels = np.empty(len(image.pixels), np.float32)
        image.pixels.foreach_get(pixels)
        return pixels.reshape(scene.render.resolution_y, scene.render.resolution_x, 4)
    finally:
        bpy.data.images.remove(image)


def pair_mean(bpy, scene, seeds=(1, 2)):
    """(mean of the pixels' first channel over two seeds, the standard error of that mean from
    the seeds' difference): the truth and its own noise."""
    a, b = (render_rgba(bpy, scene, seed)[..., 0].astype(np.float64) for seed in seeds)
    mean = 0.5 * (a.mean() + b.mean())
    se = float(np.std(a - b)) / math.sqrt(2.0) / math.sqrt(a.size) / math.sqrt(2.0)
    return float(mean), se


EXIT_ALBEDOS = (0.999, 0.99, 0.9, 0.7)


def exit_factors(bpy, albedos=EXIT_ALBEDOS, tau=40.0, samples=256, photons=200_000):
    """[(albedo, π L / R)]: the radiance L a thick slab (τ, g = 0) sends back along the normal of a
    normal collimated beam of irradiance 1 (a sun, hidden from the camera), against the Lambertian
    M/π = R/π of its total reflectance R (the slab Monte Carlo): how far from Lambertian the exit is."""
    sys.path.insert(0, ROOT)
    from tests.reference.slab_mc import simulate_slab
    out = []
    for albedo in albedos:
        sigma_t = 100.0
        scene = slab_scene(bpy, "R", tau / sigma_t, albedo * sigma_t, (1.0 - albedo) * sigma_t, 0.0, 16, samples)
        _world(bpy, scene, 0.0)
        bpy.data.objects.remove(bpy.data.objects["Backing"])
        bpy.ops.object.light_add(type='SUN', location=(0.0, 0.0, 5.0))
        sun = bpy.context.active_object
        sun.data.energy, sun.data.angle = 1.0, 0.0
        sun.visible_camera = False
        radiance, _se = pair_mean(bpy, scene)
        out.append((albedo, math.pi * radiance / simulate_slab(albedo, tau, n_photons=photons)["R"]))
    return out


def render_slabs(bpy, media, samples, size=16, log=print):
    """{medium: {"R", "se_R", "T", "se_T": (3 channels, len(SLAB_TAUS))}}: each medium's channels as
    slabs of SLAB_TAUS mean free paths (1/σt of the channel) under the validation set's lighting
    (``slab_scene``): total reflectance and transmittance of a normal beam, with their noise."""
    out = {}
    for medium in media:
        sigma_s, sigma_a, g = MEDIA[medium]
        table = {key: np.zeros((3, len(SLAB_TAUS))) for key in ("R", "se_R", "T", "se_T")}
        for channel in range(3):
            sigma_t = sigma_s[channel] + sigma_a[channel]
            for index, tau in enumerate(SLAB_TAUS):
                for kind in ("R", "T"):
                    scene = slab_scene(bpy, kind, tau / sigma_t, sigma_s[channel], sigma_a[channel], g, size, samples)
                    table[kind][channel, index], table["se_" + kind][channel, index] = pair_mean(bpy, scene)
            log("slabs {} {}: R {} T {}".format(medium, "RGB"[channel], np.round(table["R"][channel], 4),
                                                np.round(table["T"][channel], 4)))
        out[medium] = table
    return out


# -- scenes on geometry ------------------------------------------------------------------------

def _geometry(bpy, kind, material):
    """The object(s) of a geometry scene, centred at the origin, facing the camera on -Y."""
    from mathutils import Matrix
    objects = []
    if kind == "plate":
        bpy.ops.mesh.primitive_cube_add(size=1.0)
        obj = bpy.context.active_object
        obj.data.transform(Matrix.Diagonal((40 * MM, 3 * MM, 50 * MM, 1.0)))
        modifier = obj.modifiers.new("Round", 'BEVEL')         # rounded rims, as an ear's
        modifier.width, modifier.segments = 1.2 * MM, 3
        objects.append(obj)
    elif kind == "wedge":
        bpy.ops.mesh.primitive_cube_add(size=1.0)
        obj = bpy.context.active_object
        for vertex in obj.data.vertices:          # thickness (y) from 0.5 mm at -x to 12 mm at +x
            t = 0.5 + 11.5 * (vertex.co.x + 0.5)
            vertex.co.y = math.copysign(0.5 * t * MM, vertex.co.y)
        obj.data.transform(Matrix.Diagonal((60 * MM, 1.0, 40 * MM, 1.0)))
        objects.append(obj)
    elif kind == "sphere":
        for radius, x in ((2 * MM, -40 * MM), (10 * MM, -20 * MM), (30 * MM, 25 * MM)):
            bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=(x, 0.0, 0.0), segments=48, ring_count=24)
            bpy.ops.object.shade_smooth()
            objects.append(bpy.context.active_object)
    elif kind == "cylinder":
        bpy.ops.mesh.primitive_cylinder_add(radius=5 * MM, depth=60 * MM, vertices=64, rotation=(0.0, 0.0, 0.0))
        bpy.ops.object.shade_smooth()
        objects.append(bpy.context.active_object)
    elif kind == "bowl":
        bpy.ops.mesh.primitive_uv_sphere_add(radius=30 * MM, segments=64, ring_count=32)
        obj = bpy.context.active_object
        mesh = obj.data
        import bmesh
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bmesh.ops.delete(bm, geom=[v for v in bm.verts if v.co.y < -1e-6], context='VERTS')   # open to -Y
        bm.to_mesh(mesh)
        bm.free()
        solid = obj.modifiers.new("Shell", 'SOLIDIFY')
        solid.thickness = 8 * MM
        objects.append(obj)
    elif kind == "head":
        objects.append(_head(bpy))
    else:
        raise ValueError("unknown scene {!r} (known: {})".format(kind, ", ".join(SCENES)))
    for obj in objects:
        obj.data.materials.append(material)
    return objects


def _head(bpy):
    """The head (HEAD_PARTS): its ellipsoids joined and remeshed into one closed, manifold surface
    (the Remesh modifier, voxel HEAD_VOXEL, applied), shaded smooth."""
    from mathutils import Euler, Matrix
    parts = []
    for centre, axes, yaw in HEAD_PARTS.values():
        bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, segments=64, ring_count=32)
        obj = bpy.context.active_object
        obj.data.transform(Matrix.Translation(centre) @ Euler((0.0, 0.0, math.radians(yaw))).to_matrix().to_4x4()
                           @ Matrix.Diagonal((*axes, 1.0)))
        parts.append(obj)
    bpy.ops.object.select_all(action='DESELECT')
    for obj in parts:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = parts[0]
    bpy.ops.object.join()
    head = bpy.context.active_object
    head.name = "Head"
    remesh = head.modifiers.new("Remesh", 'REMESH')
    remesh.mode, remesh.voxel_size = 'VOXEL', HEAD_VOXEL
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = bpy.data.meshes.new_from_object(head.evaluated_get(depsgraph), depsgraph=depsgraph)
    head.modifiers.clear()
    old, head.data = head.data, mesh
    bpy.data.meshes.remove(old)
    mesh.shade_smooth()
    return head


def head_part(points):
    """HEAD_LABELS' label of each surface point (N, 3) of the head: ears where a point lies on an
    ear's plate (within 1.5 mm of its ellipsoid, scaled) and not on the cranium; face in front of
    the ears' plane, below the brow and between the cheeks; rest elsewhere."""
    points = np.asarray(points, dtype=np.float64)

    def inside(part, pad):
        centre, axes, yaw = HEAD_PARTS[part]
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        d = points - np.asarray(centre)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        return np.sum((local / (np.asarray(axes) + pad)) ** 2, axis=1) <= 1.0
    ears = (inside("ear_l", 1.5 * MM) | inside("ear_r", 1.5 * MM)) & ~inside("cranium", 0.5 * MM)
    face = ~ears & (points[:, 1] < -0.045) & (points[:, 2] < 0.055) & (np.abs(points[:, 0]) < 0.052)
    return np.where(ears, HEAD_LABELS["ears"], np.where(face, HEAD_LABELS["face"], HEAD_LABELS["rest"]))


def head_labels(bpy, scene):
    """(H, W) uint8: the HEAD_LABELS part each pixel of the head scene's orthographic camera sees
    (0: none), from a ray cast along the view through the head's mesh."""
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree
    head = scene.objects["Head"]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    tree = BVHTree.FromObject(head, depsgraph)             # object space; the head's matrix is the identity
    camera = scene.camera
    h, w = scene.render.resolution_y, scene.render.resolution_x
    width = camera.data.ortho_scale
    rotation = camera.matrix_world.to_3x3()
    right, up, forward = rotation @ Vector((1, 0, 0)), rotation @ Vector((0, 1, 0)), rotation @ Vector((0, 0, -1))
    labels = np.zeros((h, w), np.uint8)
    hits, where = [], []
    for row in range(h):
        for col in range(w):
            x = ((col + 0.5) / w - 0.5) * width
            y = (0.5 - (row + 0.5) / h) * width * h / w
            location, _normal, _index, _distance = tree.ray_cast(camera.location + right * x + up * y, forward)
            if location is not None:
                hits.append(tuple(location))
                where.append((h - 1 - row, col))           # image rows bottom-up, as render_rgba reads them
    if hits:
        parts = head_part(np.array(hits))
        for (row, col), part in zip(where, parts):
            labels[row, col] = part
    return labels


def geometry_scene(bpy, kind, sigma_s, sigma_a, g, size, samples):
    scene = _clear(bpy)
    settings(scene, size, samples)
    scene.render.film_transparent = True
    _world(bpy, scene, 0.0)
    _geometry(bpy, kind, medium_material(bpy, "Medium", sigma_s, sigma_a, g))
    k, side = (HEAD_SCALE, -1.0) if kind == "head" else (1.0, 1.0)     # the head's key on the camera's side
    bpy.ops.object.light_add(type='AREA', location=(0.15 * k * side, -0.25 * k, 0.15 * k))
    key = bpy.context.active_object
    key.data.energy, key.data.size = 1.5 * k * k, 0.15 * k
    _aim(key, (0.0, 0.0, 0.0))
    bpy.ops.object.light_add(type='SPOT', location=(0.0, 0.3 * k, 0.05 * k))
    rim = bpy.context.active_object
    rim.data.energy = 8.0 * k * k
    _aim(rim, (0.0, 0.0, 0.0))
    for light in (key, rim):
        light.visible_camera = False
    if kind == "head":
        yaw = math.radians(HEAD_CAMERA_YAW)
        camera = _ortho_camera(bpy, scene, (-0.5 * math.sin(yaw), -0.5 * math.cos(yaw), 0.0), (0.0, 0.0, 0.0),
                               HEAD_CAMERA_WIDTH)
        _aim(camera, (0.0, 0.0, 0.0))
    else:
        _ortho_camera(bpy, scene, (0.0, -0.5, 0.0), (math.pi / 2, 0.0, 0.0), CAMERA_WIDTH)
    return scene


def _aim(obj, target):
    from mathutils import Vector
    obj.rotation_euler = (Vector(target) - obj.location).to_track_quat('-Z', 'Y').to_euler()


def render_geometry(bpy, kind, medium, size, samples):
    """{channel: (mean image, seed difference)}, alpha: the truth of one scene and medium."""
    sigma_s, sigma_a, g = MEDIA[medium]
    out, alpha = {}, None
    for channel, name in enumerate("RGB"):
        scene = geometry_scene(bpy, kind, sigma_s[channel], sigma_a[channel], g, size, samples)
        a, b = (render_rgba(bpy, scene, seed) for seed in (1, 2))
        out[name] = (0.5 * (a[..., 0] + b[..., 0]), a[..., 0] - b[..., 0])
        alpha = a[..., 3]
    return out, alpha, scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", default=",".join(SCENES), help="comma-separated: " + ", ".join(SCENES))
    parser.add_argument("--media", default=",".join(MEDIA), help="comma-separated: " + ", ".join(MEDIA))
    parser.add_argument("--size", type=int, default=64, help="render resolution in pixels (square)")
    parser.add_argument("--samples", type=int, default=256, help="Cycles samples per pixel per seed")
    parser.add_argument("--out", default=os.path.join(ROOT, "tests", "data", "truth"))
    parser.add_argument("--slabs", action="store_true",
                        help="also the slab set: every medium's channels as slabs of {} mean free paths "
                             "(slabs.npz)".format(", ".join("{:g}".format(t) for t in SLAB_TAUS)))
    parser.add_argument("--slabs-only", action="store_true", help="only the slab set")
    parser.add_argument("--exit-factors", action="store_true",
                        help="only print pi L / R of a thick slab at normal incidence and view (render nothing else)")
    parser.add_argument("--figure", help="also draw the stored scenes of --out into this PNG")
    parser.add_argument("--figure-only", action="store_true", help="only draw --figure, render nothing")
    parser.add_argument("--slab-figure", help="draw the stored slabs (slabs.npz of --out) against the Monte Carlo "
                                              "into this PNG, render nothing")
    args = parser.parse_args(argv)
    if args.slab_figure:
        return slab_figure(args.out, args.slab_figure)
    if args.figure_only:
        if not args.figure:
            parser.error("--figure-only needs --figure PNG")
        return figure(args.out, args.figure)
    scenes = [s for s in args.scenes.split(",") if s]
    media = [m for m in args.media.split(",") if m]
    bad = [s for s in scenes if s not in SCENES] + [m for m in media if m not in MEDIA]
    if bad or not scenes or not media:
        parser.error("unknown scene or medium: {} (scenes: {}; media: {})".format(
            ", ".join(bad) or "(none)", ", ".join(SCENES), ", ".join(MEDIA)))
    if args.size < 8 or args.samples < 1:
        parser.error("--size must be >= 8 and --samples >= 1")
    import bpy
    if args.exit_factors:
        for albedo, factor in exit_factors(bpy):
            print("albedo {:g}: pi L / R = {:.3f}".format(albedo, factor))
        return 0
    os.makedirs(args.out, exist_ok=True)
    if args.slabs or args.slabs_only:
        tables = render_slabs(bpy, media, args.samples)
        path = os.path.join(args.out, "slabs.npz")
        meta = {"media": {m: MEDIA[m] for m in media}, "taus": list(SLAB_TAUS), "samples": args.samples,
                "size": 16, "seeds": [1, 2], "bpy": bpy.app.version_string}
        tmp = path + ".tmp.npz"
        np.savez_compressed(tmp, meta=json.dumps(meta), **{"{}_{}".format(m, k): v for m, t in tables.items()
                                                           for k, v in t.items()})
        os.replace(tmp, path)
        print("wrote " + path)
        if args.slabs_only:
            return 0
    for kind in scenes:
        for medium in media:
            images, alpha, scene = render_geometry(bpy, kind, medium, args.size, args.samples)
            extra = {"labels": head_labels(bpy, scene)} if kind == "head" else {}
            meta = {"scene": kind, "medium": medium, "media": MEDIA[medium], "size": args.size,
                    "samples": args.samples, "seeds": [1, 2], "volume_bounces": VOLUME_BOUNCES,
                    "bpy": bpy.app.version_string}
            path = os.path.join(args.out, "{}_{}.npz".format(kind, medium))
            tmp = path + ".tmp.npz"
            np.savez_compressed(tmp, alpha=alpha.astype(np.float32), meta=json.dumps(meta), **extra,
                                **{"mean_" + c: v[0].astype(np.float32) for c, v in images.items()},
                                **{"diff_" + c: v[1].astype(np.float32) for c, v in images.items()})
            os.replace(tmp, path)                  # atomic: a killed run leaves no half file
            noise = np.mean([np.std(v[1][alpha > 0.5]) / np.sqrt(2) / max(1e-12, np.mean(v[0][alpha > 0.5]))
                             for v in images.values()])
            print("wrote {} (per-pixel noise {:.1%})".format(path, noise))
    return figure(args.out, args.figure) if args.figure else 0


def slab_figure(folder, path, photons=100_000):
    """R and T of the stored slabs against optical thickness, per medium and channel: Cycles (points
    with 2σ bars) and the finite-slab Monte Carlo (lines, tests/reference/slab_mc.py); dashed, the
    semi-infinite reflectance (what a semi-infinite profile gives whatever the thickness)."""
    sys.path.insert(0, ROOT)
    from tests.reference.slab_mc import simulate_slab
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with np.load(os.path.join(folder, "slabs.npz")) as data:
        meta = json.loads(str(data["meta"]))
        tables = {m: {k: data["{}_{}".format(m, k)] for k in ("R", "se_R", "T", "se_T")} for m in meta["media"]}
    taus = np.array(meta["taus"])
    fig, axes = plt.subplots(1, len(tables), figsize=(4.2 * len(tables), 3.4), squeeze=False)
    colours = ("tab:red", "tab:green", "tab:blue")
    for ax, (medium, table) in zip(axes[0], tables.items()):
        sigma_s, sigma_a, g = MEDIA[medium]
        for channel, colour in enumerate(colours):
            albedo = sigma_s[channel] / (sigma_s[channel] + sigma_a[channel])
            mc = [simulate_slab(albedo, t, g=g, n_photons=photons) for t in taus]
            semi = simulate_slab(albedo, 400.0, g=g, n_photons=photons)["R"]
            ax.plot(taus, [m["R"] for m in mc], "-", color=colour, lw=1)
            ax.plot(taus, [m["T"] for m in mc], ":", color=colour, lw=1)
            ax.axhline(semi, color=colour, ls="--", lw=0.6)
            ax.errorbar(taus, table["R"][channel], yerr=2 * table["se_R"][channel], fmt="o", ms=3, color=colour)
            ax.errorbar(taus, table["T"][channel], yerr=2 * table["se_T"][channel], fmt="s", ms=3, color=colour,
                        mfc="none")
        ax.set_xscale("log")
        ax.set_xlabel("slab thickness (mean free paths of the channel)")
        ax.set_title("{}: R (o, -), T (□, ···); semi-infinite R (--)".format(medium), fontsize=8)
        ax.set_ylim(0.0, 1.0)
    axes[0][0].set_ylabel("of the power entering")
    fig.suptitle("Cycles volumetric slabs (points) against the finite-slab Monte Carlo (lines)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print("wrote " + path)
    return 0


def figure(folder, path):
    """The stored truth of ``folder`` as a grid (scenes by rows, media by columns)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import demo_figures
    tiles = []
    for kind in SCENES:
        for medium in MEDIA:
            name = os.path.join(folder, "{}_{}.npz".format(kind, medium))
            if not os.path.isfile(name):
                continue
            with np.load(name) as data:
                tiles.append(("{} / {}".format(kind, medium),
                              np.stack([data["mean_" + c] for c in "RGB"], axis=-1).astype(np.float64)))
    if not tiles:
        print("no stored truth in " + folder)
        return 1
    exposure = demo_figures.exposure_for(np.concatenate([t[1].reshape(-1, 3) for t in tiles])[None])
    demo_figures.grid(path, tiles, exposure, columns=len(MEDIA), title="volumetric truth (Cycles, η = 1)")
    print("wrote " + path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
