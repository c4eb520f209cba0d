"""Helpers shared by the bpy test modules: scenes, objects, renders and the extension's modules.

Imported by the tests (``from .helpers import ...``); no test lives here.
"""
import contextlib
import importlib
import os
import subprocess
import tempfile
import types

import bpy
import numpy as np
import pytest

from .conftest import ADDON_MODULE


def core(name):
    """A bpy-free module of the extension as Blender loaded it (``<extension>.core.<name>``)."""
    return importlib.import_module("{}.core.{}".format(ADDON_MODULE, name))


def module(name):
    return importlib.import_module("{}.swiss_sss_addon.{}".format(ADDON_MODULE, name))


def fresh_object(name="Probe"):
    """A UV sphere without material, active and selected."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=0.1)
    obj = bpy.context.active_object
    obj.name = name
    return obj


def snapshot(material):
    """What a refused request must leave alone: settings, nodes and links of a material."""
    api = module("api")
    tree = material.node_tree
    nodes = sorted((n.name, n.bl_idname) for n in tree.nodes) if tree else []
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links) if tree else []
    return api.read_settings(material), nodes, links, len(bpy.data.node_groups), len(bpy.data.materials)


def tiny_cycles(scene, samples=4, size=32):
    """The tests' renders: Cycles on the CPU, ``samples``, no denoising, a size × size frame at 100 %."""
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100


def render_tiny(scene, samples=4, size=32):
    """Render a size×size Cycles CPU frame; return its RGBA pixels (H, W, 4) as float32."""
    tiny_cycles(scene, samples, size)
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    path = os.path.join(tempfile.mkdtemp(prefix="swiss_render_"), "frame.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(path, check_existing=False)
    try:
        pixels = np.empty(size * size * 4, np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(size, size, 4)


def render_layers(scene, path):
    """Render the frame to a 32-bit multilayer EXR at ``path`` and read it back with OpenEXR:
    {"ViewLayer.<pass>.<channel>": (H, W) array}. (OpenEXR is imported here, not at the top: the
    modules that do not read passes must not need it.)"""
    import OpenEXR
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # 5.x: the media type first (BLENDER_NOTES P3)
        settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    with OpenEXR.File(path, separate_channels=True) as exr:
        return {name: np.array(channel.pixels) for part in exr.parts for name, channel in part.channels.items()}


def render_aov(scene, path, name="sss1_front"):
    """One AOV of a one-sample render with a near-box pixel filter, (H, W, 3): what the attributes
    give at each pixel's centre."""
    aov = bpy.context.view_layer.aovs.add()
    aov.name, aov.type = name, 'COLOR'
    scene.cycles.samples = 1
    scene.cycles.filter_width = 0.01
    channels = render_layers(scene, path)
    return np.stack([channels["ViewLayer.{}.{}".format(name, c)] for c in "RGB"], axis=-1)


def group_node(material):
    return module("api").group_nodes(material)[0]


def input_values(node):
    """{socket name: value} of a group node's unlinked inputs, as plain floats/tuples."""
    values = {}
    for socket in node.inputs:
        value = getattr(socket, "default_value", None)
        if value is None:
            continue
        values[socket.name] = tuple(round(float(v), 7) for v in value) if hasattr(value, "__len__") \
            else round(float(value), 7)
    return values


def assert_refused(operator, message, **properties):
    """Headless, an operator that reports an ERROR raises RuntimeError carrying the report."""
    with pytest.raises(RuntimeError, match=message):
        operator(**properties)


def surface_source(material):
    output = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    links = output.inputs["Surface"].links
    return links[0].from_node if links else None


def linked_library_material(folder):
    """A material linked from a library .blend written into ``folder`` (read-only data)."""
    library_material = bpy.data.materials.new("LibraryMaterial")
    library_path = str(folder / "library.blend")
    bpy.data.libraries.write(library_path, {library_material}, fake_user=True)
    bpy.data.materials.remove(library_material)
    with bpy.data.libraries.load(library_path, link=True) as (data_from, data_to):
        data_to.materials = ["LibraryMaterial"]
    return data_to.materials[0]


KNOWN_SSS = {"sss1_front": (0.25, 0.5, 1.0), "sss1_back": (0.4, 0.2, 0.1), "sss1_single": (0.1, 0.3, 0.2),
             "sss2_front": (0.6, 0.1, 0.3), "sss3_back": (0.2, 0.2, 0.7)}


# Oblique Light off: a Lambertian exit, so that each SSS pass is its known attribute x its weight
# whatever the view (the exit shapes are tested on their own, tests/blender/test_oblique_light.py)
THREE_LAYERS = {"sss1": {"weight": 0.5, "back_weight": 0.25, "single_weight": 0.3},
                "sss2": {"enabled": True, "weight": 0.4}, "sss3": {"enabled": True, "weight": 0.3},
                "diffuse_weight": 0.3, "oblique_light": False}


def write_sss_attributes(obj, values=KNOWN_SSS, scale=1.0):
    """What the prepass writes: the contract colour attributes and the sss_prepass flag. The
    object's scenes render them as they are (Plain Renders: Render As Is), as a script that writes
    its own results sets them; otherwise a render would run the prepass over them (render_guard)."""
    for scene in obj.users_scene:
        scene.swiss_sss.plain_renders = 'OFF'
    mesh = obj.data
    for name, colour in values.items():
        attribute = mesh.color_attributes.get(name) or mesh.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
        rgba = np.array(tuple(scale * c for c in colour) + (1.0,), np.float32)
        attribute.data.foreach_set("color", np.tile(rgba, len(attribute.data)))
    flag = mesh.attributes.get("sss_prepass") or mesh.attributes.new("sss_prepass", 'FLOAT', 'POINT')
    flag.data.foreach_set("value", np.ones(len(flag.data), np.float32))
    mesh.update()


def three_layer_scene(settings=THREE_LAYERS):
    """Factory cube with a three-layer S(wi)SS material (diffuse and both speculars on), known SSS
    attributes, a ground plane; Cycles CPU 32×32, 4 samples, fixed seed. Returns (scene, cube)."""
    scene = bpy.context.scene
    tiny_cycles(scene, samples=4, size=32)
    scene.cycles.seed = 7
    cube = bpy.data.objects["Cube"]
    module("api").setup_material(cube, preset="skin", settings=settings)
    write_sss_attributes(cube)
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1))
    bpy.context.view_layer.objects.active = cube
    return scene, cube


SUN = 3.0          # W/m², normal incidence: E = SUN, bake B = E/π


MFP = 0.005        # mean free path (m) of the test layer: the 0.3 m slab is 60 mean free paths wide


ALBEDO = (0.3, 0.5, 0.7)


def empty_scene(world=False):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    scene.world = None if not world else scene.world
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.render.resolution_x = scene.render.resolution_y = 32
    return scene


def add_camera(location=(0.0, 0.0, 1.0), rotation=(0.0, 0.0, 0.0), ortho=False):
    bpy.ops.object.camera_add(location=location, rotation=rotation)
    camera = bpy.context.active_object
    if ortho:
        camera.data.type = 'ORTHO'
    bpy.context.scene.camera = camera
    return camera


def add_sun(strength=SUN, rotation=(0.0, 0.0, 0.0)):
    bpy.ops.object.light_add(type='SUN', rotation=rotation)
    sun = bpy.context.active_object
    sun.data.energy = strength
    sun.data.angle = 0.0
    return sun


def add_slab(size, cuts, name="Slab", location=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cuts, y_subdivisions=cuts, size=size, location=location)
    slab = bpy.context.active_object
    slab.name = name
    return slab


def swiss(obj, model="DIPOLE", albedo=ALBEDO, mfp=MFP, oblique_light=False, **layer1):
    """The radiometric tests' material on ``obj``: layer 1 of ``model`` alone, profiles baked. Oblique
    Light off by default: these tests hold the prepass to the normal-beam formulas of
    docs/prepass.md §5; its factors on top are tests/test_oblique.py and test_oblique_light.py."""
    api = module("api")
    sss1 = {"model": model, "scatter_color": albedo, "scatter_radius": (1.0, 1.0, 1.0), "radius_scale": mfp,
            "weight": 1.0, "back_weight": 0.0, "single_weight": 0.0}
    sss1.update(layer1)
    material = api.setup_material(obj, settings={"sss1": sss1, "specular1": {"weight": 0.0},
                                                 "oblique_light": oblique_light}, allow_shared=True)
    api.bake_profiles(material)
    return material


def attribute(obj, name):
    data = obj.data.color_attributes[name].data
    values = np.empty(len(data) * 4, np.float32)
    data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3]


def positions(obj):
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def rd_total(material, layer="sss1"):
    api = module("api")
    import importlib
    profiles = importlib.import_module(api.__name__.rsplit(".", 2)[0] + ".profiles")
    model, sigma_a, sigma_s_prime, eta, near = api.layer_medium(api.read_settings(material), layer)
    assert not near                      # these tests use no single scattering: no near-source correction
    return np.asarray(profiles.rd_total(model, sigma_a, sigma_s_prime, eta), float), profiles, \
        (model, sigma_a, sigma_s_prime, eta)


class RecordingLayout:
    """Stands in for bpy.types.UILayout headless: accepts every call, records what is shown."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = self.active = self.enabled = True

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.log.append((name, args, kwargs))
            return RecordingLayout(self.log) if name in {"row", "column", "box", "split"} else \
                types.SimpleNamespace(preset=None)
        return call


def draw_panel(panel_name, material, scene, engine="CYCLES"):
    panel = getattr(bpy.types, panel_name)
    log = []
    context = types.SimpleNamespace(material=material, engine=engine, scene=scene, object=bpy.context.object)
    if not panel.poll(context):
        return None
    fake = types.SimpleNamespace(layout=RecordingLayout(log), layer_key=getattr(panel, "layer_key", None),
                                 specular_key=getattr(panel, "specular_key", None))
    if hasattr(panel, "draw_header"):
        panel.draw_header(fake, context)
    panel.draw(fake, context)
    return log


def panel_labels(log):
    return [kwargs.get("text", "") for name, args, kwargs in log if name == "label"]


def _writable(folder):
    try:
        probe = tempfile.NamedTemporaryFile(dir=folder, delete=True)
    except OSError:
        return False
    probe.close()
    return True


@contextlib.contextmanager
def read_only_folder(path):
    """``path`` as a folder nobody can write into for the duration, then writable again. Mode 0555
    stops a normal user; the tests usually run as root, which writes through permissions, so the
    folder is then also made immutable (``chattr +i``, ext4/xfs/btrfs). Skipped only where
    neither is possible (a filesystem without attributes, as root): the fault cannot be made."""
    os.makedirs(path, exist_ok=True)
    os.chmod(path, 0o555)
    immutable = False
    if _writable(path):
        immutable = subprocess.run(["chattr", "+i", path], capture_output=True).returncode == 0
    try:
        if _writable(path):
            pytest.skip("cannot make a read-only folder here (root on a filesystem without chattr)")
        yield path
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", path], check=True)
        os.chmod(path, 0o755)
