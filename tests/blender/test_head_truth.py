"""The head-like hold-out scene (tools/gen_truth_scenes.py "head", docs/accuracy.md §4.1): S(wi)SS
against the stored volumetric truth is within issue 15's targets with the material's defaults (QD;
Thin Parts, Slab Shapes and Oblique Light on, the last with its exit shapes) — relative RMSE, the
truth's own noise taken out, over the head / on the thin parts (the ears) / on the face: skin
<= 16 / 17 / 10 %, marble <= 15 % everywhere, the translucent medium <= 25 / 30 / 15 % — and every
channel's mean over the head within 15 % of the truth's. The scene is rebuilt as
tools/bench_accuracy.py does (the remeshed head as it is, diffuse bounces for the prepass's bake).
"""
import os

import bpy
import numpy as np
import pytest

import bench_accuracy as bench            # tools/ is on the path (conftest)
import gen_truth_scenes as truth

from .helpers import module

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TARGETS = {"skin": {"whole": 0.16, "ears": 0.17, "face": 0.10},
           "marble": {"whole": 0.15, "ears": 0.15, "face": 0.15},
           "translucent": {"whole": 0.25, "ears": 0.30, "face": 0.15}}


@pytest.mark.parametrize("medium", ["skin", "marble", "translucent"])
def test_the_head_meets_the_targets_against_the_volumetric_truth(swiss_sss, medium):
    meta, mean, diff, alpha, labels = bench.load_truth(os.path.join(ROOT, "tests", "data", "truth",
                                                                    "head_{}.npz".format(medium)))
    scene = bench.swiss_scene(bpy, "head", medium, meta)
    head = scene.objects["Head"]
    head.data.materials.clear()
    settings = bench.swiss_settings(medium, "QD")
    defaults = ("thin_parts", "slab_shapes", "oblique_light", "see_through")
    for default in defaults:                                              # the material's own defaults
        del settings[default]
    material = module("api").setup_material(head, settings=settings)
    assert all(module("api").read_settings(material)[k] for k in defaults)
    module("api").bake_profiles(material)
    module("api").bake_prepass(samples=16, write_cache_files=False)
    image = truth.render_rgba(bpy, scene, seed=1)[..., :3].astype(np.float64)
    regions = bench.regions("head", alpha, labels)
    assert regions["ears"].sum() > 150 and regions["face"].sum() > 1000
    for region, target in TARGETS[medium].items():
        _rmse, clean, ratio = bench.errors(image, mean, diff, regions[region])
        assert clean <= target, (region, clean, ratio)
        if region == "whole":
            assert np.all(np.abs(ratio - 1.0) <= 0.15), ratio
