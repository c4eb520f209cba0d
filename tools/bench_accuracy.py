#!/usr/bin/env python3
"""S(wi)SS on geometry against the volumetric truth (docs/accuracy.md; issue 15).

For every stored truth scene (tests/data/truth/<scene>_<medium>.npz, made by
tools/gen_truth_scenes.py) the same geometry, lights and camera are built again and the object
gets an S(wi)SS material of the same medium: physical input on the basic layer (σa, σs′ = σs and
g of gen_truth_scenes.MEDIA, in 1/m), IOR 1 (the truth is index-matched), front, back and single
scattering at weight 1, the other layers, the diffuse and both speculars off. Then Bake Prepass
(--prepass-samples) and a render at the truth's size and samples, for each --models and each
--thin-parts setting (the material's Thin Parts: off, on) and each --oblique-light setting (the
material's Oblique Light, off, on; default on, as the material) and --see-through setting (the
material's See-Through, off, on; default on, as the material). The meshes are first split until no
edge is longer than --edge mm (default 1; the same surfaces): the stored scenes are coarse meshes,
and S(wi)SS's results live at the vertices (the head is remeshed at 1 mm already and kept as it is).
The S(wi)SS side renders with --bounces diffuse bounces (default 16; the truth's settings have none,
its light going from part to part as volume bounces): the light one part sends onto another reaches
the prepass's bake (swiss_scene).

Per scene, medium, model and region (whole object; the wedge's thin and thick halves; the
spheres one by one; the head's ears and face): the relative RMSE sqrt(Σ (S - T)² / Σ T²) over the region's pixels and the
three channels, the same with the truth's own noise taken out (its variance from the two seeds,
subtracted from the squared error), and the mean ratio S / T per channel. Writes accuracy.csv
and accuracy.md into --out, and for the head head_<medium>.png (the truth and each S(wi)SS render,
one exposure) and head_<medium>.npz (the same images, linear).

--slab-ratios prints only the slab ratios of Thin Parts (profiles/slab.py) against the
finite-slab Monte Carlo (docs/accuracy.md §6), in about a minute.

--radial-shapes prints only how much of a slab's light each radial shape puts in the wrong annuli
against the finite-slab Monte Carlo: the semi-infinite shape Thin Parts scales by the totals, and
the multipole's own shapes (profiles.slab.shape_ratios, slab_profiles), in a quarter of a minute.

Every run also draws the speed-against-accuracy chart (accuracy_chart.png: per medium, the error of
the thin and of the thick regions against the time per frame, one point per model and Thin Parts
option); --chart CSV [CSV ...] draws it again from stored CSVs without Blender (--docs: into docs/figures).

--oblique prints the semi-infinite media's reflectance under an oblique beam against the normal
beam the profiles assume (the finite-slab Monte Carlo), and its average over a lit sphere: the
curved-surface deficit of docs/accuracy.md §7, in a few minutes.

Usage: bench_accuracy.py --slab-ratios
       bench_accuracy.py --radial-shapes
       bench_accuracy.py --oblique
       bench_accuracy.py --chart out/bench/accuracy.csv [more.csv ...] [--docs]
       bench_accuracy.py [--scenes plate,wedge,...] [--media skin,...] [--models QD,BETTER_DIPOLE,DIPOLE]
                         [--thin-parts off,on,slab,auto] [--oblique-light on] [--see-through off,on]
                         [--prepass-samples 16] [--edge 1]
                         [--bounces 16]
                         [--truth tests/data/truth] [--out out/bench]
"""
import argparse
import json
import math
import os
import sys
import tempfile
import time

if __name__ == "__main__":  # started as written (tools/bench_accuracy.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="swiss_bench_user_"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import numpy as np  # noqa: E402

import demo  # noqa: E402  (enable_extension, extension_modules)
import demo_figures as figures  # noqa: E402
import gen_truth_scenes as truth  # noqa: E402

MODELS = ("QD", "BETTER_DIPOLE", "DIPOLE")


def regions(kind, alpha, labels=None):
    """{region: mask} on screen: the whole object, and the parts that differ in thickness (by the
    world x of each pixel column: the orthographic camera of gen_truth_scenes sees x to the right;
    the head's ears and face by the part each pixel sees, ``labels``, stored with its truth)."""
    mask = alpha > 0.5
    out = {"whole": mask}
    if kind == "head":
        for name in ("ears", "face"):
            out[name] = mask & (labels == truth.HEAD_LABELS[name])
        return out
    width = truth.CAMERA_WIDTH
    x = (np.arange(alpha.shape[1]) + 0.5) / alpha.shape[1] * width - 0.5 * width
    x = np.broadcast_to(x, alpha.shape)
    if kind == "wedge":                           # 0.5 mm thick at x = -30 mm, 12 mm at +30 mm
        out["thin half"], out["thick half"] = mask & (x < 0.0), mask & (x >= 0.0)
    if kind == "sphere":
        for name, (lo, hi) in (("r 2 mm", (-0.043, -0.037)), ("r 10 mm", (-0.031, -0.009)),
                               ("r 30 mm", (-0.006, 0.056))):
            out[name] = mask & (x >= lo) & (x <= hi)
    return out


def load_truth(path):
    """(settings dict, mean (H, W, 3), seed difference (H, W, 3), alpha (H, W), labels (H, W) or None)
    of a stored truth scene (tools/gen_truth_scenes.py; labels: the head's parts)."""
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        mean = np.stack([data["mean_" + c] for c in "RGB"], axis=-1).astype(np.float64)
        diff = np.stack([data["diff_" + c] for c in "RGB"], axis=-1).astype(np.float64)
        labels = data["labels"] if "labels" in data.files else None
        return meta, mean, diff, data["alpha"], labels


def swiss_settings(medium, model, thin_parts=False, oblique_light=True, see_through=True):
    """The material of a truth medium; thin_parts False / True, "slab" (Thin Parts with Slab Shapes)
    or "auto" (Auto Thin Parts: per object the cheapest of the three within the tolerance)."""
    sigma_s, sigma_a, g = truth.MEDIA[medium]
    return {"ior": 1.0, "thin_parts": bool(thin_parts), "slab_shapes": thin_parts in ("slab", "auto"),
            "thin_auto": thin_parts == "auto", "see_through": bool(see_through),
            "oblique_light": bool(oblique_light), "diffuse_weight": 0.0, "specular1": {"weight": 0.0}, "specular2": {"weight": 0.0},
            "sss1": {"enabled": True, "model": model, "input_mode": "PHYSICAL", "sigma_a": tuple(sigma_a),
                     "sigma_s_prime": tuple(s * (1.0 - g) for s in sigma_s), "g": (g, g, g), "weight": 1.0,
                     "back_weight": 1.0, "single_weight": 1.0},
            "sss2": {"enabled": False}, "sss3": {"enabled": False}}


#: The light paths of the S(wi)SS renders. The truth's scene settings (gen_truth_scenes.settings) have
#: no diffuse bounces, right for a medium without surfaces, whose light goes from one part to another
#: as volume bounces; an S(wi)SS object's light gets there as the diffuse bounces of the prepass's
#: bake (its stand-ins) instead, so the S(wi)SS side needs them: with none, the light one part sends
#: onto another (a concave bowl's walls, an ear and the head's side) was missing from every
#: comparison. 16 (Blender's default is 4) so that a high-albedo cavity's series is summed
#: (0.45⁵ ≈ 2 % of it is left after Blender's four).
SWISS_BOUNCES = 16


def swiss_scene(bpy, kind, medium, meta, bounces=SWISS_BOUNCES):
    """The truth scene ``kind`` built again for an S(wi)SS render of ``medium``: the same geometry,
    lights, camera, size and samples (gen_truth_scenes.geometry_scene), with ``bounces`` diffuse
    (and total) bounces for the prepass's bake and the render, and plain renders off (the results
    are made just before the render)."""
    sigma_s, sigma_a, g = truth.MEDIA[medium]
    scene = truth.geometry_scene(bpy, kind, sigma_s[0], sigma_a[0], g, meta["size"], meta["samples"])
    cycles = scene.cycles
    cycles.max_bounces = max(bounces, 1)
    cycles.diffuse_bounces = bounces
    cycles.glossy_bounces = cycles.transmission_bounces = min(bounces, 4)
    scene.swiss_sss.plain_renders = 'OFF'
    return scene


def densify(bpy, obj, edge):
    """Apply the object's modifiers and split every edge longer than ``edge`` (world units) until
    none is: the same surface (flat pieces stay flat), with vertices close enough that the results
    S(wi)SS computes at them are not interpolated across a part (the truth scenes are coarse
    meshes: the wedge is 8 vertices, its thickness changes across one face)."""
    import bmesh
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph), preserve_all_data_layers=True,
                                           depsgraph=depsgraph)
    obj.modifiers.clear()
    old, obj.data = obj.data, mesh
    bpy.data.meshes.remove(old)
    scale = max(abs(v) for v in obj.matrix_world.to_scale())
    bm = bmesh.new()
    bm.from_mesh(mesh)
    for _ in range(12):
        long_edges = [e for e in bm.edges if e.calc_length() * scale > edge]
        if not long_edges:
            break
        bmesh.ops.subdivide_edges(bm, edges=long_edges, cuts=1, use_grid_fill=True)
    bmesh.ops.triangulate(bm, faces=[f for f in bm.faces if len(f.verts) > 4])
    bm.to_mesh(mesh)
    bm.free()
    mesh.update()


def errors(image, mean, diff, mask):
    """(relative RMSE, the same without the truth's noise, mean ratio per channel) over ``mask``."""
    s, t, d = image[mask], mean[mask], diff[mask]
    squared = float(np.sum((s - t) ** 2))
    noise = float(np.sum(d ** 2)) / 4.0          # var(mean of two) = var(a - b) / 4, summed
    reference = float(np.sum(t ** 2))
    ratio = s.mean(axis=0) / np.maximum(t.mean(axis=0), 1e-12)
    return math.sqrt(squared / reference), math.sqrt(max(squared - noise, 0.0) / reference), ratio


SLAB_ALBEDOS = (0.999, 0.99, 0.9, 0.7, 0.5)
SLAB_RATIO_TAUS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)


def slab_ratios(photons=100_000):
    """[(albedo, tau, model f_R, Monte Carlo, model f_T, Monte Carlo)]: profiles.slab's multiple-
    scattering ratios R(d)/R(inf), T(d)/R(inf) against the finite-slab Monte Carlo (η = 1, g = 0)."""
    sys.path.insert(0, ROOT)
    from profiles import slab
    from tests.reference.slab_mc import simulate_slab
    rows = []
    for albedo in SLAB_ALBEDOS:
        semi = simulate_slab(albedo, 300.0, n_photons=2 * photons, seed=3)["R_multiple"]
        f_R, f_T = slab.slab_factors(1.0 - albedo, albedo, 1.0, np.array(SLAB_RATIO_TAUS))
        for k, tau in enumerate(SLAB_RATIO_TAUS):
            mc = simulate_slab(albedo, tau, n_photons=photons, seed=5 + k)
            rows.append((albedo, tau, float(f_R[k, 0]), mc["R_multiple"] / semi, float(f_T[k, 0]),
                         mc["T_multiple"] / semi))
    return rows


SLAB_SHAPE_ALBEDOS = (0.999, 0.99, 0.9)
SLAB_SHAPE_TAUS = (1.0, 2.0, 4.0, 8.0, 16.0)
def radial_shapes(photons=200_000):
    """[(albedo, tau, R now, R multipole, T now, T multipole, mean radius R / T in the Monte Carlo)]:
    the share of multiple scattering's light put in the wrong annuli (``misplaced``) by the radial
    shapes of a slab against the finite-slab Monte Carlo's (eta = 1, g = 0, order >= 2). "now":
    Thin Parts' semi-infinite shape scaled by the slab's totals, for both faces; "multipole": on the
    lit face the semi-infinite shape times profiles.slab.shape_ratios' S_R, on the far face the
    multipole's T(r) itself. The semi-infinite shape is the Monte Carlo's own (tau = 300), so only
    the slab's effect on the shape is measured, not a model's semi-infinite error."""
    sys.path.insert(0, ROOT)
    from profiles import slab
    from tests.reference.metrics import SHAPE_EDGES as edges, misplaced
    from tests.reference.slab_mc import simulate_slab
    mid = np.sqrt(np.maximum(edges[:-1], 0.01) * edges[1:])
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    rows = []
    for albedo in SLAB_SHAPE_ALBEDOS:
        semi = simulate_slab(albedo, 300.0, n_photons=photons, seed=21, edges=edges)["rd_multiple"]
        for k, tau in enumerate(SLAB_SHAPE_TAUS):
            mc = simulate_slab(albedo, tau, n_photons=photons, seed=22 + k, edges=edges)
            S_R, _ = slab.shape_ratios([1.0 - albedo], [albedo], 1.0, tau, mid)
            T = slab.slab_profiles([1.0 - albedo], [albedo], 1.0, tau, mid)[1]
            rd, td = mc["rd_multiple"], mc["td_multiple"]
            mean_r = [float((v * area * mid).sum() / (v * area).sum()) for v in (rd, td)]
            rows.append((albedo, tau, misplaced(semi, rd, area), misplaced(semi * S_R[:, 0], rd, area),
                         misplaced(semi, td, area), misplaced(T[:, 0], td, area), *mean_r,
                         float((semi * area * mid).sum() / (semi * area).sum())))
    return rows


OBLIQUE_NODES = 5              # Gauss-Legendre nodes in mu0 for the average over a lit sphere


def oblique_factors(photons=100_000):
    """[(medium, channel, reduced albedo, {mu0: R(mu0) / R(1)}, lit-sphere average, {mu0: model},
    model's lit-sphere average)]: the semi-infinite
    medium's total reflectance (single + multiple) under a beam at cosine mu0, against the normal
    beam that the profiles assume (the finite-slab Monte Carlo at tau = 200, eta = 1, g = 0, the
    truth media's reduced albedos). The lit-sphere average 2 ∫ R(mu0) mu0 dmu0 / R(1) is what a
    distant light on a sphere (or any smooth convex part) sees, by Gauss-Legendre in mu0. The model
    is Oblique Light's (profiles/oblique.py): its single- and multiple-scattering factors weighted by
    the Monte Carlo's own single-scattering share of the normal beam's reflectance."""
    sys.path.insert(0, ROOT)
    from tests.reference.slab_mc import simulate_slab
    from profiles import oblique
    x, w = np.polynomial.legendre.leggauss(OBLIQUE_NODES)
    mus, weights = 0.5 * (x + 1.0), 0.5 * w
    rows = []
    for medium, (sigma_s, sigma_a, _g) in truth.MEDIA.items():
        for channel in range(3):
            albedo = sigma_s[channel] / (sigma_s[channel] + sigma_a[channel])
            run = simulate_slab(albedo, 200.0, n_photons=photons, seed=11)
            normal, share = run["R"], run["R_single"] / run["R"]
            ratios = {float(m): simulate_slab(albedo, 200.0, n_photons=photons, seed=12 + k, mu0=float(m))["R"] / normal
                      for k, m in enumerate(mus)}
            model = {float(m): share * oblique.factors("single", [m], 1.0)[0, 0]
                     + (1.0 - share) * oblique.factors("multiple", [m], 1.0, alpha_prime=[albedo])[0, 0] for m in mus}
            average = 2.0 * float(sum(wt * m * ratios[float(m)] for m, wt in zip(mus, weights)))
            model_average = 2.0 * float(sum(wt * m * model[float(m)] for m, wt in zip(mus, weights)))
            rows.append((medium, "RGB"[channel], albedo, ratios, average, model, model_average))
    return rows


def _read_csv(paths):
    """The rows of one CSV this tool wrote, or of several one after the other (runs of other models
    or options drawn on one chart)."""
    import csv
    rows = []
    for path in [paths] if isinstance(paths, str) else paths:
        with open(path, newline="") as f:
            rows.extend(csv.DictReader(f))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", default=",".join(truth.SCENES))
    parser.add_argument("--media", default=",".join(truth.MEDIA))
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--oblique-light", default="on",
                        help="the Oblique Light setting to measure with: off, on or both (off,on)")
    parser.add_argument("--thin-parts", default="off,on",
                        help="the Thin Parts setting to measure with: off, on, slab (on, with Slab Shapes), auto "
                             "(Auto Thin Parts) or several (off,on,slab,auto)")
    parser.add_argument("--see-through", default="on",
                        help="the See-Through setting to measure with: off, on or both (off,on)")
    parser.add_argument("--prepass-samples", type=int, default=16)
    parser.add_argument("--bounces", type=int, default=SWISS_BOUNCES,
                        help="diffuse bounces of the S(wi)SS side's bake and render (the light between parts; "
                             "0: none, as every figure before this option)")
    parser.add_argument("--edge", type=float, default=1.0,
                        help="split the scenes' meshes until no edge is longer than this, in mm (0: as stored)")
    parser.add_argument("--truth", default=os.path.join(ROOT, "tests", "data", "truth"))
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    parser.add_argument("--slab-ratios", action="store_true",
                        help="only print Thin Parts' slab ratios against the slab Monte Carlo (no Blender)")
    parser.add_argument("--radial-shapes", action="store_true",
                        help="only print the radial shapes of a slab's reflectance and transmittance against the "
                             "slab Monte Carlo (no Blender)")
    parser.add_argument("--oblique", action="store_true",
                        help="only print the oblique-incidence factors R(mu0)/R(1) of the truth media (no Blender)")
    parser.add_argument("--chart", metavar="CSV", nargs="+",
                        help="only draw the speed-against-accuracy chart from one or more CSVs this tool wrote "
                             "(no Blender)")
    parser.add_argument("--docs", action="store_true", help="with --chart: also copy it to docs/figures/accuracy_speed.png")
    args = parser.parse_args(argv)
    if args.oblique:
        rows = oblique_factors()
        mus = list(rows[0][3])
        print("Monte Carlo / Oblique Light's model (profiles/oblique.py)")
        print("| medium | channel | albedo | " + " | ".join("R({:.3f})/R(1)".format(m) for m in mus)
              + " | lit-sphere average |")
        print("|---|---|---|" + "---|" * len(mus) + "---|")
        for medium, channel, albedo, ratios, average, model, model_average in rows:
            print("| {} | {} | {:.4f} | ".format(medium, channel, albedo)
                  + " | ".join("{:.3f} / {:.3f}".format(ratios[m], model[m]) for m in mus)
                  + " | {:.3f} / {:.3f} |".format(average, model_average))
        return 0
    if args.chart:
        os.makedirs(args.out, exist_ok=True)
        print("wrote " + chart(args.chart, args.out, docs=args.docs))
        for medium, by_key in chart_points(_read_csv(args.chart)).items():
            for (model, thin), (frame, thin_err, thick_err) in by_key.items():
                print("{} {} thin_parts={}: {:.2f} s per frame, thin regions {:.1f} %, thick {:.1f} %".format(
                    medium, model, thin, frame, 100 * thin_err, 100 * thick_err))
        return 0
    if args.slab_ratios:
        print("| albedo | tau | R(d)/R(inf) model | Monte Carlo | T(d)/R(inf) model | Monte Carlo |")
        print("|---|---|---|---|---|---|")
        for row in slab_ratios():
            print("| {} | {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} |".format(*row))
        return 0
    if args.radial_shapes:
        print("| albedo | tau | lit face: semi-infinite shape | × S_R | far face: semi-infinite shape | multipole T(r) "
              "| mean radius R / T (Monte Carlo; semi-infinite) |")
        print("|---|---|---|---|---|---|---|")
        for row in radial_shapes():
            print("| {} | {} | {:.1%} | {:.1%} | {:.1%} | {:.1%} | {:.2f} / {:.2f} ({:.2f}) |".format(*row))
        return 0
    scenes, media, models = ([v for v in text.split(",") if v] for text in (args.scenes, args.media, args.models))
    thin_options = [v for v in args.thin_parts.split(",") if v]
    oblique_options = [v for v in args.oblique_light.split(",") if v]
    see_options = [v for v in args.see_through.split(",") if v]
    bad = [s for s in scenes if s not in truth.SCENES] + [m for m in media if m not in truth.MEDIA] + \
        [m for m in models if m not in MODELS] + [v for v in thin_options if v not in ("off", "on", "slab", "auto")] + \
        [v for v in oblique_options + see_options if v not in ("off", "on")]
    if bad or not (scenes and media and models and thin_options and oblique_options and see_options):
        parser.error("unknown scene, medium, model, thin-parts, oblique-light or see-through option: "
                     + (", ".join(bad) or "(none)"))
    import bpy
    enabled = demo.enable_extension(bpy)
    os.makedirs(args.out, exist_ok=True)
    rows, heads = [], {}
    try:
        api, compat = demo.extension_modules(enabled, "swiss_sss_addon.api", "swiss_sss_addon.compat")
        for kind in scenes:
            for medium in media:
                path = os.path.join(args.truth, "{}_{}.npz".format(kind, medium))
                if not os.path.isfile(path):
                    parser.error("no stored truth {} (tools/gen_truth_scenes.py writes it)".format(path))
                meta, mean, diff, alpha, labels = load_truth(path)
                for model, thin, oblique, see in ((m, t, o, v) for m in models for t in thin_options
                                                  for o in oblique_options for v in see_options):
                    scene = swiss_scene(bpy, kind, medium, meta, args.bounces)
                    for obj in [o for o in scene.objects if o.type == 'MESH']:
                        obj.data.materials.clear()
                    # the head is remeshed at HEAD_VOXEL already: its edges are not split again
                    if args.edge > 0 and kind != "head":
                        for obj in [o for o in scene.objects if o.type == 'MESH']:
                            densify(bpy, obj, args.edge * 1e-3)
                    first = next(o for o in scene.objects if o.type == 'MESH')
                    material = api.setup_material(first, settings=swiss_settings(
                        medium, model, thin if thin in ("slab", "auto") else thin == "on", oblique == "on",
                        see == "on"))
                    for obj in scene.objects:
                        if obj.type == 'MESH' and obj is not first:
                            obj.data.materials.append(material)
                    start = time.perf_counter()
                    api.bake_profiles(material)
                    report = api.bake_prepass(samples=args.prepass_samples, write_cache_files=False)
                    prepass_s = time.perf_counter() - start
                    # Auto Thin Parts: what each object got, and the errors predicted for the cheaper options
                    chosen = {name: info["thin_option"][material.name] for name, info in report["objects"].items()
                              if "thin_option" in info}
                    if chosen:
                        print("auto thin parts: " + "; ".join("{} {} (thin region {:.1%} of the area; predicted there: off {off:.3f}, thin parts {thin_parts:.3f})".format(
                            name, c["option"], c["thin_share"], **c["predicted"]) for name, c in sorted(chosen.items())), flush=True)
                    start = time.perf_counter()
                    image = truth.render_rgba(bpy, scene, seed=1)[..., :3].astype(np.float64)
                    render_s = time.perf_counter() - start
                    if kind == "head":
                        heads.setdefault(medium, [("truth", mean)]).append(
                            ("{} Thin Parts {} Oblique {}{}".format(model.lower().replace("_", " "), thin, oblique,
                                                                    " See-Through" if see == "on" else ""), image))
                    for region, mask in regions(kind, alpha, labels).items():
                        if mask.sum() < 4:
                            continue
                        rmse, clean, ratio = errors(image, mean, diff, mask)
                        rows.append({"scene": kind, "medium": medium, "model": model, "thin_parts": thin,
                                     "oblique_light": oblique, "see_through": see, "region": region,
                                     "pixels": int(mask.sum()), "rel_rmse": round(rmse, 4),
                                     "rel_rmse_noise_free": round(clean, 4), "ratio_r": round(float(ratio[0]), 3),
                                     "ratio_g": round(float(ratio[1]), 3), "ratio_b": round(float(ratio[2]), 3),
                                     "prepass_s": round(prepass_s, 2), "render_s": round(render_s, 2)})
                        print(" ".join("{}={}".format(k, v) for k, v in rows[-1].items()), flush=True)
    finally:
        demo.disable_extension(bpy, enabled)
    columns = [("scene", "scene"), ("medium", "medium"), ("model", "model"), ("thin_parts", "thin parts"),
               ("oblique_light", "oblique light"), ("see_through", "see-through"), ("region", "region"),
               ("pixels", "pixels"), ("rel_rmse", "rel. RMSE"), ("rel_rmse_noise_free", "without truth noise"),
               ("ratio_r", "S/T R"), ("ratio_g", "S/T G"), ("ratio_b", "S/T B"), ("prepass_s", "prepass s"),
               ("render_s", "render s")]
    md, csv_path = figures.write_table(os.path.join(args.out, "accuracy.md"), os.path.join(args.out, "accuracy.csv"),
                                       columns, rows, title="S(wi)SS against the volumetric truth",
                                       notes=["bpy {}, truth from {}".format(bpy.app.version_string, args.truth)])
    print("wrote " + md)
    print("wrote " + csv_path)
    print("wrote " + chart(csv_path, args.out))
    for medium, tiles in heads.items():
        path = os.path.join(args.out, "head_{}.png".format(medium))
        exposure = figures.exposure_for(tiles[0][1].reshape(1, -1, 3))
        figures.grid(path, tiles, exposure, columns=min(4, len(tiles)),
                     title="the head in {}: volumetric truth and S(wi)SS (one exposure)".format(medium))
        print("wrote " + path)
        np.savez_compressed(os.path.join(args.out, "head_{}.npz".format(medium)),
                            **{label: image.astype(np.float32) for label, image in tiles})
    return 0


# Region classes of the chart: where the part is thin against its profile, and where it is not.
THIN_REGIONS = {("plate", "whole"), ("wedge", "thin half"), ("bowl", "whole"), ("head", "ears")}
THICK_REGIONS = {("sphere", "whole"), ("cylinder", "whole"), ("wedge", "thick half"), ("head", "face")}


def chart_points(rows):
    """{medium: {(model, thin parts): (median frame s, RMS error thin regions, RMS error thick regions)}}:
    frame = prepass + render of one scene; the error is each region's relative RMSE without the
    truth's noise, combined as the root mean square over the class's regions."""
    out = {}
    # one point per model and Thin Parts option, at the material's Oblique Light (on; rows made
    # before the setting existed have none: they were without it) and See-Through
    oblique = {r.get("oblique_light", "off") for r in rows}
    see = {r.get("see_through", "off") for r in rows}      # likewise See-Through (on; before it: off)
    rows = [r for r in rows if r.get("oblique_light", "off") == ("on" if "on" in oblique else "off")
            and r.get("see_through", "off") == ("on" if "on" in see else "off")]
    for medium in sorted({r["medium"] for r in rows}):
        mine = [r for r in rows if r["medium"] == medium]
        for key in sorted({(r["model"], r["thin_parts"]) for r in mine}):
            these = [r for r in mine if (r["model"], r["thin_parts"]) == key]
            frames = {r["scene"]: float(r["prepass_s"]) + float(r["render_s"]) for r in these}   # one per scene

            def rms(regions):
                e = [float(r["rel_rmse_noise_free"]) for r in these if (r["scene"], r["region"]) in regions]
                return float(np.sqrt(np.mean(np.square(e)))) if e else float("nan")
            out.setdefault(medium, {})[key] = (float(np.median(list(frames.values()))), rms(THIN_REGIONS),
                                               rms(THICK_REGIONS))
    return out


def chart(csv_path, out_dir, docs=False):
    """Scene error against time per frame, per medium: one point per model and Thin Parts option,
    filled for the thin regions, open for the thick ones (THIN_REGIONS, THICK_REGIONS). ``csv_path``:
    one CSV or a list of them."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = _read_csv(csv_path)
    if not rows or "render_s" not in rows[0]:
        raise SystemExit("{}: no rows with render times (rerun bench_accuracy.py)".format(
            csv_path if isinstance(csv_path, str) else ", ".join(csv_path)))
    points = chart_points(rows)
    fig, axes = plt.subplots(1, len(points), figsize=(4.2 * len(points), 3.6), squeeze=False)
    colours = {"QD": "C0", "BETTER_DIPOLE": "C1", "DIPOLE": "C2"}
    for ax, (medium, by_key) in zip(axes[0], points.items()):
        for (model, thin), (frame, thin_err, thick_err) in by_key.items():
            marker = {"on": "o", "slab": "D", "auto": "*"}.get(thin, "s")
            ax.plot(frame, 100 * thin_err, marker, color=colours.get(model, "k"), ms=8,
                    label="{} Thin Parts {}".format(model.lower().replace("_", " "), thin))
            ax.plot(frame, 100 * thick_err, marker, color=colours.get(model, "k"), ms=8, mfc="none")
        ax.set_title(medium)
        ax.set_xlabel("time per frame, s (prepass + render, median)")
        ax.set_ylabel("relative RMSE, %  (filled: thin regions, open: thick)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(out_dir, "accuracy_chart.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if docs:
        import shutil
        shutil.copyfile(path, os.path.join(ROOT, "docs", "figures", "accuracy_speed.png"))
    return path


if __name__ == "__main__":
    sys.exit(main())
