"""Fault injection, by fault class (docs/reliability.md): every case asserts what the user sees.

A refusal names the field or the file and the fix, and leaves settings, nodes, scene and files as
they were; anything accepted gives finite, right results. Each case was reproduced before its fix
(issue 11).
"""
import math
import os

import bpy
import numpy as np
import pytest

from .helpers import (add_camera, add_slab, add_sun, attribute, core, empty_scene, group_node, input_values,
                      module, read_only_folder, snapshot, swiss, three_layer_scene)

OpenEXR = pytest.importorskip("OpenEXR")


def lit_slab(name="Slab", x=0.0):
    slab = add_slab(0.05, 6, name=name, location=(x, 0.0, 0.0))
    return slab, swiss(slab, "DIPOLE")


def lit_scene():
    empty_scene()
    add_camera()
    add_sun()


def finite_front(obj):
    values = attribute(obj, "sss1_front")
    assert np.all(np.isfinite(values)) and np.all(values >= 0)
    return values


# -- scene faults ------------------------------------------------------------------------------------

def test_repeated_prepass_and_objects_linked_or_removed_through_bpy_data(swiss_sss):
    """Two prepasses in a row, then an object linked through bpy.data (not the operator), then one
    removed: each call sees the scene as it is (the view layer was not synced: AttributeError)."""
    prepass = module("prepass")
    lit_scene()
    slab, material = lit_slab()
    prepass.bake_prepass(samples=1, write_cache_files=False)
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    assert set(report["objects"]) == {"Slab"}
    linked = bpy.data.objects.new("Linked", slab.data.copy())
    linked.location.x = 0.2
    bpy.context.scene.collection.objects.link(linked)
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    assert set(report["objects"]) == {"Slab", "Linked"}          # the new object is not skipped
    finite_front(linked)
    bpy.data.objects.remove(linked)
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    assert set(report["objects"]) == {"Slab"}


def test_a_material_with_its_sss_switched_off_does_not_stop_the_others(swiss_sss):
    prepass, api = module("prepass"), module("api")
    lit_scene()
    slab, _ = lit_slab()
    off, off_material = lit_slab("Off", x=0.2)
    api.configure(off_material, {"sss1": {"enabled": False}})
    report = prepass.bake_prepass(samples=1, write_cache_files=False)
    assert set(report["objects"]) == {"Slab"}
    assert any("'Off'" in w and "no SSS component switched on" in w for w in report["warnings"])
    assert np.all(finite_front(slab).max(0) > 0)
    api.configure(off_material, {"sss1": {"enabled": True, "weight": 0.0}})       # all weights 0: the same
    with pytest.raises(api.SwissSSSError, match="nothing to compute.*'Off'.*enable a layer or raise its weight"):
        prepass.bake_prepass(objects=[off], samples=1, write_cache_files=False)


def test_an_object_hidden_from_rendering_is_named(swiss_sss):
    prepass = module("prepass")
    lit_scene()
    slab, _ = lit_slab()
    slab.hide_render = True
    with pytest.raises(module("api").SwissSSSError, match="'Slab' is hidden from rendering"):
        prepass.bake_prepass(samples=1, write_cache_files=False)


def test_a_scene_that_does_not_render_with_cycles(swiss_sss, tmp_path):
    """Workbench and EEVEE render without the node group's AOVs: the batch refuses and says so, the
    prepass (which bakes with Cycles itself) warns."""
    scene, _cube = three_layer_scene()
    for engine in ('BLENDER_WORKBENCH', next(e for e in ('BLENDER_EEVEE_NEXT', 'BLENDER_EEVEE')
                                              if e in scene.render.bl_rna.properties["engine"].enum_items.keys())):
        scene.render.engine = engine
        with pytest.raises(module("batch").BatchError, match="renders with {}.*set Render Engine to Cycles".format(engine)):
            module("batch").render_frames(scene, [1], str(tmp_path), prepass=False, log=lambda m: None)
        assert not os.listdir(tmp_path)
    lit_scene()
    lit_slab()
    bpy.context.scene.render.engine = 'BLENDER_WORKBENCH'
    report = module("prepass").bake_prepass(samples=1, write_cache_files=False)
    assert any("renders with BLENDER_WORKBENCH" in w for w in report["warnings"])


# -- invalid values through the property route (the panel) and the API ------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("scatter_radius", (math.inf, 1.0, 1.0), "mean free path scatter_radius × radius_scale must be at most"),
    ("radius_scale", math.inf, "mean free path scatter_radius × radius_scale must be at most"),
])
def test_infinity_typed_into_a_property_is_refused_at_bake(swiss_sss, field, value, message):
    """Blender clamps inf to 3.4e38: it used to validate and render black SSS."""
    api = module("api")
    lit_scene()
    _slab, material = lit_slab()
    setattr(material.swiss_sss.sss1, field, value)                 # what the panel does
    assert any(message in m for m in api.warnings_for(material, bpy.context.scene))
    with pytest.raises(api.SwissSSSError, match=message):
        api.bake_profiles(material)


def _float_fields(group, prefix=""):
    """(dotted name, property group path, identifier, length) of every float setting."""
    for prop in group.bl_rna.properties:
        if prop.type == 'POINTER' and prop.identifier in ("sss1", "sss2", "sss3", "specular1", "specular2"):
            yield from _float_fields(getattr(group, prop.identifier), prefix + prop.identifier + ".")
        elif prop.type == 'FLOAT':
            yield prefix + prop.identifier, group, prop.identifier, prop.array_length


PHYSICAL_FIELDS = ("sigma_a", "sigma_s_prime", "g")      # a layer's coefficients in the PHYSICAL mode


def _nan_problems(material, fields, checked, scene, cube, folder):
    """Set NaN in each field in turn (the first channel of a vector); what went wrong, as lines.
    Every field must leave the group's inputs as they were; the ``checked`` ones (those the
    material uses) must also be named by the panel and refused by baking, the prepass and a batch job."""
    api, batch, prepass = module("api"), module("batch"), module("prepass")
    good = input_values(group_node(material))
    problems = []
    for name, group, identifier, length in fields:
        kept = tuple(getattr(group, identifier)) if length else getattr(group, identifier)
        setattr(group, identifier, (math.nan,) + kept[1:] if length else math.nan)     # the panel's route
        now = input_values(group_node(material))
        if now != good:
            problems.append("{}: group inputs changed to {}".format(
                name, {k: v for k, v in now.items() if v != good.get(k)}))
        if checked(identifier):
            if not any(name in w for w in api.warnings_for(material, scene)):
                problems.append("{}: not in the panel's warnings".format(name))
            for what, call, error in (
                    ("bake", lambda: api.bake_profiles(material), api.SwissSSSError),
                    ("prepass", lambda: prepass.bake_prepass(objects=[cube], samples=1, write_cache_files=False),
                     api.SwissSSSError),
                    ("batch", lambda: batch.render_frames(scene, [1], folder, prepass=False, log=lambda m: None),
                     core("errors").BatchError)):
                try:
                    call()
                    problems.append("{}: {} accepted NaN".format(name, what))
                except error as refused:
                    if name not in str(refused):
                        problems.append("{}: {} refused without naming it: {}".format(name, what, refused))
        setattr(group, identifier, kept)
        if input_values(group_node(material)) != good:
            problems.append("{}: inputs not back after the value was typed back".format(name))
    return problems


def test_nan_set_in_any_float_property_never_reaches_a_render(swiss_sss, tmp_path):
    """Blender stores NaN in a float property (a script, a driver, an add-on): for every float
    setting of the material, in both input modes, the group keeps its last valid values (no NaN in
    any input); a setting the material uses is named by the panel and refused by baking, the
    prepass and a batch job; typing the value back brings the inputs back."""
    api = module("api")
    scene, cube = three_layer_scene()
    material = cube.active_material
    api.bake_profiles(material)
    fields = list(_float_fields(material.swiss_sss))
    assert len(fields) >= 30                      # every layer, specular and global float
    problems = _nan_problems(material, fields, lambda i: i not in PHYSICAL_FIELDS, scene, cube, str(tmp_path))
    api.configure(material, {k: {"input_mode": "PHYSICAL"} for k in ("sss1", "sss2", "sss3")})
    api.bake_profiles(material)
    layer_fields = [f for f in fields if f[2] in PHYSICAL_FIELDS]
    problems += _nan_problems(material, layer_fields, lambda i: True, scene, cube, str(tmp_path))
    assert not problems, "\n".join(problems)
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize("changes, message", [
    ({"sss1": {"input_mode": "PHYSICAL", "sigma_a": (3.4e38, 1.0, 1.0)}},
     "sss1.sigma_a must be at most 1e\\+15 per scene unit"),                      # a clamped infinity
    ({"sss1": {"radius_scale": True}}, "sss1.radius_scale must be a length > 0 \\(got True\\)"),
    ({"sss1": {"scatter_radius": (1e-46, 1.0, 1.0)}}, "sss1.scatter_radius must be > 0"),   # float32: 0
], ids=["infinite coefficient", "boolean length", "radius float32 cannot hold"])
def test_refused_values_change_nothing(swiss_sss, changes, message):
    api = module("api")
    lit_scene()
    _slab, material = lit_slab()
    before = snapshot(material)
    with pytest.raises(api.SwissSSSError, match=message):
        api.configure(material, changes)
    assert snapshot(material) == before


@pytest.mark.parametrize("changes", [
    {"lut_tolerance": 1e-6}, {"lut_tolerance": 0.1}, {"auto_tolerance": 1e-3},
    {"sss1": {"input_mode": "PHYSICAL", "g": (0.99, -0.99, 0.99)}}, {"illumination_density": 1e-6},
])
def test_documented_bounds_survive_the_float32_round_trip(swiss_sss, changes):
    """A value at a documented bound is stored as float32 and read back beyond it (1e-6 ->
    9.99999997e-7): the material must still pass its own check and bake."""
    api = module("api")
    lit_scene()
    _slab, material = lit_slab()
    api.configure(material, changes)
    assert core("settings").validate(api.read_settings(material)) == []
    assert api.bake_profiles(material)


# -- corrupt, truncated, empty, incomplete and NaN-filled cache files ------------------------------

def _cached_slab(tmp_path):
    prepass = module("prepass")
    lit_scene()
    slab, _ = lit_slab()
    report = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path))
    return slab, report["objects"]["Slab"]["cache"], finite_front(slab).copy()


def _rewrite(path, transform):
    exr = core("exr")
    with OpenEXR.File(path, separate_channels=True) as handle:
        header = handle.header()          # its values are only there while the file is open
        count, digest, frame = int(header["swiss_sss_vertices"]), header["swiss_sss_hash"], header["swiss_sss_frame"]
        values = {name: np.stack([handle.channels()["{}.{}".format(name, c)].pixels.ravel() for c in "RGB"], 1)
                  for name in header["swiss_sss_components"].split()}
    values = transform({k: v[:count].copy() for k, v in values.items()})
    exr.write_cache(path, values, digest, frame)


def _nan(values):
    values["sss1_front"][0, 0] = np.nan
    values["sss1_front"][1, 1] = np.inf
    return values


FAULTS = {
    "truncated": lambda path: open(path, "r+b").truncate(os.path.getsize(path) // 2),
    "empty": lambda path: open(path, "wb").close(),
    "corrupt": lambda path: open(path, "wb").write(b"\x76\x2f\x31\x01" + bytes(range(256)) * 8),
    "not an exr": lambda path: open(path, "w").write("hello"),
    "nan and inf": lambda path: _rewrite(path, _nan),
    "incomplete": lambda path: _rewrite(path, lambda v: {"other": v["sss1_front"]}),
    # foreign files: an EXR that is not a cache, and the inputs' digest over another mesh's values
    "a plain exr": lambda path: core("exr").write_layers(path, {"": np.ones((4, 4, 4), np.float32)}),
    "another vertex count": lambda path: _rewrite(path, lambda v: {k: a[:-1] for k, a in v.items()}),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_broken_cache_is_reported_once_and_recomputed(swiss_sss, tmp_path, fault):
    prepass = module("prepass")
    slab, path, fresh = _cached_slab(tmp_path)
    FAULTS[fault](path)
    report = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path), use_cache=True)
    warnings = [w for w in report["warnings"] if path in w]
    assert len(warnings) == 1 and "recomputed" in warnings[0], report["warnings"]
    assert not report["objects"]["Slab"].get("from_cache")
    np.testing.assert_allclose(finite_front(slab), fresh, rtol=1e-5)
    again = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(tmp_path), use_cache=True)
    assert again["objects"]["Slab"].get("from_cache") and not [w for w in again["warnings"] if path in w], (
        again["warnings"], report["objects"]["Slab"].get("cache"))


# -- killed and resumed jobs --------------------------------------------------------------------------

def test_resume_renders_a_truncated_frame_again_and_cleans_a_dead_jobs_scratch(swiss_sss, tmp_path):
    batch = module("batch")
    scene, _cube = three_layer_scene()
    out = str(tmp_path)
    lines = []
    report = batch.render_frames(scene, [1, 2], out, name="shot", prepass=False, log=lines.append)
    assert report["rendered"] == [1, 2]
    passes = report["files"][2]["passes"]
    open(passes, "r+b").truncate(os.path.getsize(passes) * 2 // 3)
    dead = os.path.join(out, ".swiss_sss_tmp_{}".format(2 ** 22 + 12345))    # no such process
    os.makedirs(os.path.join(dead, "components"))
    lines.clear()
    again = batch.render_frames(scene, [1, 2], out, name="shot", prepass=False, log=lines.append)
    assert again["rendered"] == [2] and again["skipped"] == [1], lines
    assert any("frame 2" in line and "rendered again" in line and "shot_0002.exr" in line for line in lines), lines
    assert not os.path.exists(dead)
    core("exr").verify(passes, ("Combined",))


# -- degenerate and hostile geometry ------------------------------------------------------------------

def test_inward_normals_are_named_with_the_fix(swiss_sss):
    """A closed mesh with flipped normals rendered black SSS without a word."""
    import bmesh
    prepass = module("prepass")
    lit_scene()
    bpy.ops.mesh.primitive_cube_add(size=0.05)
    cube = bpy.context.active_object
    swiss(cube, "DIPOLE")

    def inward_warnings():
        report = prepass.bake_prepass(objects=[cube], samples=1, write_cache_files=False, max_samples=5000)
        return [w for w in report["warnings"] if "normals point inward" in w]
    assert inward_warnings() == []
    cube.scale.x = -1.0                                   # mirrored: the normals stay outward
    assert inward_warnings() == []
    bm = bmesh.new()
    bm.from_mesh(cube.data)
    bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
    bm.to_mesh(cube.data)
    bm.free()
    found = inward_warnings()
    assert len(found) == 1 and "'Cube'" in found[0] and "Recalculate Outside" in found[0]


def test_the_uv_route_stays_within_the_sample_budget(swiss_sss):
    """Manual density at its documented maximum on a coarse mesh with UVs asked for a 2048 px image
    whatever the budget; the texels now keep the sample budget, with a word."""
    api, prepass = module("api"), module("prepass")
    lit_scene()
    bpy.ops.mesh.primitive_plane_add(size=0.05)
    plane = bpy.context.active_object
    material = swiss(plane, "DIPOLE")
    api.configure(material, {"illumination_source": "MANUAL", "illumination_density": 1e6})
    report = prepass.bake_prepass(objects=[plane], samples=1, write_cache_files=False, max_samples=3000)
    info = report["objects"][plane.name]
    assert info["route"] == "uv texture" and info["texels"] <= 3000
    assert any("budget of 3000 texels" in w for w in report["warnings"]), report["warnings"]
    finite_front(plane)


def test_a_killed_batch_job_leaves_no_finished_looking_file_and_resumes(swiss_sss, tmp_path):
    """A real SIGKILL of a real batch process (python -m tools.swiss_render) in the middle of a
    range: every frame file that exists is complete, and the same command afterwards finishes the
    range, renders only what is missing and removes the dead job's scratch folder."""
    import signal
    import subprocess
    import sys
    import time
    from .conftest import REPO_ROOT
    three_layer_scene()
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    out = str(tmp_path / "frames")
    command = [sys.executable, "-m", "tools.swiss_render", blend, "--out", out, "--frames", "1-4", "--no-prepass"]
    job = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first = os.path.join(out, "shot_0001.exr")
    deadline = time.monotonic() + 180
    while not os.path.exists(first) and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert job.poll() is None, "the job ended before it could be killed: " + job.stdout.read()[-2000:]
    os.kill(job.pid, signal.SIGKILL)
    job.wait(timeout=60)
    assert job.returncode == -signal.SIGKILL
    finished = sorted(n for n in os.listdir(out) if n.endswith(".exr") and ".partial" not in n)
    assert finished and len(finished) < 12                       # killed inside the range
    for name in finished:
        core("exr").verify(os.path.join(out, name))              # nothing half-written under a final name
    resumed = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    # The job builds the compositor's File Output: 4.5 leaked each slot it removed (BLENDER_NOTES P10)
    assert "Not freed memory blocks" not in resumed.stdout + resumed.stderr
    assert "removed" in resumed.stdout and ".swiss_sss_tmp_{}".format(job.pid) in resumed.stdout
    assert "frame 1 [1/4] already written, skipped" in resumed.stdout
    for frame in range(1, 5):
        for suffix, required in (("", ("Combined",)), ("_beauty", ()), ("_components", ("Image",))):
            core("exr").verify(os.path.join(out, "shot_{:04d}{}.exr".format(frame, suffix)), required)
    assert not [n for n in os.listdir(out) if n.startswith(".swiss_sss_tmp_")]


def test_non_ascii_folders_for_caches_and_frames(swiss_sss, tmp_path):
    prepass, batch = module("prepass"), module("batch")
    folder = tmp_path / "Ñandú ü 日本 é"
    scene, _cube = three_layer_scene()
    report = batch.render_frames(scene, [1], str(folder / "frames"), name="plan_ü", prepass=False, log=lambda m: None)
    assert report["rendered"] == [1] and not report["failed"]
    core("exr").verify(report["files"][1]["passes"], ("Combined",))
    lit_scene()
    slab, _ = lit_slab()
    first = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(folder / "cache"))
    assert os.path.isfile(first["objects"]["Slab"]["cache"])
    again = prepass.bake_prepass(objects=[slab], samples=1, cache_dir=str(folder / "cache"), use_cache=True)
    assert again["objects"]["Slab"].get("from_cache") and not again["warnings"]


def test_read_only_folders_for_caches_frames_and_regrades(swiss_sss, tmp_path):
    """A frames folder nobody can write: the batch job (function and command line) is refused
    before anything renders, naming the folder. A regrade into it: exit 2 naming the file. A cache
    folder nobody can write: the prepass keeps its results and says once, for every object, that
    the cache was not written and what to do. Nothing is left in the folder."""
    import subprocess
    import sys
    from .conftest import REPO_ROOT
    prepass, batch = module("prepass"), module("batch")
    locked = str(tmp_path / "locked")
    scene, _cube = three_layer_scene()
    source = batch.render_frames(scene, [1], str(tmp_path / "ok"), prepass=False,
                                 log=lambda m: None)["files"][1]["passes"]
    blend = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    with read_only_folder(locked):
        kept = scene.render.filepath
        frames = os.path.join(locked, "frames")
        with pytest.raises(core("errors").OutputFolderError, match="output folder {} is not writable".format(frames)):
            batch.render_frames(scene, [1], frames, prepass=False, log=lambda m: None)
        assert scene.render.filepath == kept
        job = subprocess.run([sys.executable, "-m", "tools.swiss_render", blend, "--out", locked, "--no-prepass"],
                             cwd=REPO_ROOT, capture_output=True, text=True, timeout=240)
        assert job.returncode == 2, job.stdout[-2000:] + job.stderr[-2000:]
        assert "swiss_render: error: output folder {} is not writable".format(locked) in job.stderr

        regraded = os.path.join(locked, "graded.exr")
        graded = subprocess.run([sys.executable, "tools/swiss_regrade.py", source, "-o", regraded],
                                cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
        assert graded.returncode == 2, graded.stderr
        assert "swiss_regrade: error: {}: could not write".format(regraded) in graded.stderr

        lit_scene()
        first, _ = lit_slab("SlabA", x=-0.1)
        second, _ = lit_slab("SlabB", x=0.1)
        report = prepass.bake_prepass(objects=[first, second], samples=1, cache_dir=locked)
        assert sorted(report["objects"]) == ["SlabA", "SlabB"]
        finite_front(first), finite_front(second)
        unwritten = [w for w in report["warnings"] if "could not write the prepass cache" in w]
        assert len(unwritten) == 1, report["warnings"]
        assert locked in unwritten[0] and "1 other object" in unwritten[0]
        assert "choose a writable Cache Folder" in unwritten[0]
        assert not any("cache" in info for info in report["objects"].values())
        assert os.listdir(locked) == []


@pytest.mark.parametrize("text, message", [
    ('{"sss1": {"weight": NaN}}', "sss1.weight must be within \\[0.0, 1.0\\] \\(got nan\\)"),
    ('{"sss1": {"weight": -Infinity}}', "sss1.weight must be within"),
    ('{"ior": 1e400}', "ior must be within"),
    ('{"ior": "glass"}', "ior must be a number"),
    ('{"near_source": 1}', "near_source must be True or False"),
    ('{"specular1": {"glossiness": true}}', "specular1.glossiness must be a number, not True"),
    ('{"sss2": 0.5}', "setting 'sss2' must be a dict of its fields"),
    ('{"sss1": {"colour": [1, 0, 0]}}', "unknown setting 'colour'"),
    ('[1, 2]', "settings must be a JSON object"),
    ('{"sss1": {', "settings is not valid JSON"),
], ids=["nan", "-inf", "overflow", "string", "int for bool", "bool for number", "value for a group",
        "unknown key", "not an object", "not json"])
def test_the_configure_operator_refuses_every_bad_value_and_changes_nothing(swiss_sss, text, message):
    lit_scene()
    slab, material = lit_slab()
    before = snapshot(material)
    with bpy.context.temp_override(object=slab, active_object=slab, material=material):
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.swiss_sss.configure(settings=text)
    assert snapshot(material) == before


# -- every operator's properties: what Blender's own checks do not catch ---------------------------------

def _scene_state(cube):
    """What a refused operator must leave alone: the material, the mesh's attributes, the compositor."""
    tree = module("compat").scene_compositor_tree(bpy.context.scene, create=False)
    return (snapshot(cube.active_material), sorted(a.name for a in cube.data.attributes),
            sorted(n.name for n in tree.nodes) if tree is not None else None)


def test_every_operators_folder_property_is_checked_before_anything_changes(swiss_sss, tmp_path):
    """Enums, booleans and numbers are checked by Blender (an unknown preset or scope raises a
    TypeError listing the choices; Bake Samples is clamped to 1..4096). Folders are ours: a file
    where a folder belongs, a ``//`` folder in an unsaved file (it would be the process's working
    folder) and an unwritable one are refused naming the field, with nothing changed."""
    scene, cube = three_layer_scene()
    assert not bpy.data.filepath
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    before = _scene_state(cube)
    cases = [
        (bpy.ops.swiss_sss.bake_prepass, {"cache_dir": str(a_file)},
         "cache folder {} is a file; choose a folder as Cache Folder".format(a_file)),
        (bpy.ops.swiss_sss.bake_prepass, {"cache_dir": "//cache"},
         "cache folder '//cache' is relative to the .blend file, which is not saved; save the file first or "
         "choose an absolute Cache Folder"),
        (bpy.ops.swiss_sss.build_compositor, {"file_output_dir": str(a_file)},
         "components folder {} is a file; choose a folder as Components Folder".format(a_file)),
        (bpy.ops.swiss_sss.build_compositor, {"file_output_dir": "//components"},
         "components folder '//components' is relative to the .blend file, which is not saved"),
        (bpy.ops.swiss_sss.render, {"output_dir": str(a_file), "use_prepass": False},
         "output folder {} is a file; choose a folder as Output Folder".format(a_file)),
        (bpy.ops.swiss_sss.render, {"output_dir": "", "use_prepass": False}, "no output folder: choose an Output Folder"),
        (bpy.ops.swiss_sss.render, {"output_dir": str(tmp_path), "frame_start": -7, "frame_end": -3},
         "bad frame range: Start and End take frames >= 0, or -1 for the scene's range (got -7 to -3)"),
    ]
    for operator, properties, message in cases:
        with pytest.raises(RuntimeError) as refused:
            operator(**properties)
        assert message in str(refused.value), (properties, str(refused.value))
        assert _scene_state(cube) == before, properties
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"] and not os.path.exists("components")
    with pytest.raises(TypeError, match='enum "NONE" not found in \\(\'ALL\', \'SELECTED\'\\)'):
        bpy.ops.swiss_sss.bake_prepass(scope="NONE")
    with pytest.raises(TypeError, match='enum "no such preset" not found in'):
        bpy.ops.swiss_sss.apply_preset(preset="no such preset")
    assert _scene_state(cube) == before
    assert bpy.ops.swiss_sss.bake_prepass.get_rna_type().properties["samples"].hard_max == 4096


@pytest.mark.parametrize("options, message", [
    ({"samples": 5000}, "samples: the bake takes 1 to 4096 samples \\(got 5000"),
    ({"samples": 0}, "samples: the bake takes 1 to 4096 samples \\(got 0"),
    ({"samples": 2.5}, "samples must be a whole number \\(got 2.5\\)"),
    ({"samples": True}, "samples must be a whole number \\(got True\\)"),
    ({"max_samples": 10}, "max_samples: 100 to 4000000 surface samples per object \\(got 10;"),
], ids=["too many samples", "no sample", "fraction", "boolean", "tiny budget"])
def test_prepass_numbers_out_of_their_range_are_refused(swiss_sss, options, message):
    api, prepass = module("api"), module("prepass")
    _scene, cube = three_layer_scene()
    before = _scene_state(cube)
    with pytest.raises(api.SwissSSSError, match=message):
        prepass.bake_prepass(objects=[cube], write_cache_files=False, **options)
    assert _scene_state(cube) == before


def test_the_command_line_refuses_prepass_samples_beyond_the_limit(swiss_sss, tmp_path):
    with pytest.raises(core("errors").UsageError, match="--prepass-samples must be within 1 to 4096 \\(got 9999\\)"):
        core("cli_args").parse_args(["--out", str(tmp_path), "--prepass-samples", "9999"])


def test_a_camera_inside_the_object_is_named(swiss_sss):
    """Inside a closed object every sample faces away from the camera: all back, front SSS black."""
    prepass = module("prepass")
    empty_scene()
    add_sun()
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.05)
    ball = bpy.context.active_object
    swiss(ball, "DIPOLE")
    add_camera(location=(0.0, 0.0, 1.0))
    outside = prepass.bake_prepass(objects=[ball], samples=1, write_cache_files=False, max_samples=3000)
    assert not [w for w in outside["warnings"] if "camera is inside" in w]
    bpy.context.scene.camera.location = (0.0, 0.0, 0.01)
    inside = prepass.bake_prepass(objects=[ball], samples=1, write_cache_files=False, max_samples=3000)
    found = [w for w in inside["warnings"] if "camera is inside" in w]
    assert len(found) == 1 and "'Icosphere'" in found[0] and "move the camera out" in found[0]
    assert inside["objects"]["Icosphere"]["back_fraction"] == 1.0
