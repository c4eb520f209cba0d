"""docs/parameters.md is what tools/gen_parameter_docs.py generates from the registered code.

The generator reads the PropertyGroups, validation ranges, presets, compositor template and
operators of the enabled extension; a changed setting without a regenerated page fails here.
"""
import difflib
import importlib.util
import os

from .conftest import ADDON_MODULE, REPO_ROOT

GENERATOR = os.path.join(REPO_ROOT, "tools", "gen_parameter_docs.py")


def _generator():
    spec = importlib.util.spec_from_file_location("swiss_gen_parameter_docs", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_parameter_docs_are_up_to_date(swiss_sss):
    gen = _generator()
    text = gen.markdown(ADDON_MODULE)
    with open(gen.DOC_PATH, encoding="utf-8") as f:
        committed = f.read()
    if committed != text:
        diff = "".join(list(difflib.unified_diff(committed.splitlines(True), text.splitlines(True),
                                                 "docs/parameters.md (committed)", "generated", n=1))[:60])
        raise AssertionError("docs/parameters.md is out of date; regenerate it with\n    {}\n{}".format(
            gen.COMMAND, diff))


def test_parameter_docs_cover_every_setting(swiss_sss):
    """Every property of the settings groups appears with its Python path."""
    import bpy
    text = _generator().markdown(ADDON_MODULE)
    settings = bpy.types.Material.bl_rna.properties["swiss_sss"].fixed_type
    inherited = {p.identifier for p in bpy.types.PropertyGroup.bl_rna.properties}      # rna_type, name
    for prop in settings.properties:
        if prop.identifier in inherited:
            continue
        if prop.type == "POINTER" and prop.fixed_type.identifier != "Image":
            group = prop.fixed_type
            path = "material.swiss_sss.{}N".format("sss" if prop.identifier.startswith("sss") else "specular")
            for sub in group.properties:
                if sub.identifier not in inherited:
                    assert "`{}.{}`".format(path, sub.identifier) in text, sub.identifier
        else:
            assert "`material.swiss_sss.{}`".format(prop.identifier) in text, prop.identifier
