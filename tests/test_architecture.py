"""The layering of docs/architecture.md holds: every import points down, no cycles, no stray lazy imports.

Measured by tools/arch_report.py from the sources (ast), so a new module that imports upwards, a
cycle, or a lazy import without its reason fails here, before it can reach a release.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import arch_report  # noqa: E402

KNOWN, EDGES = arch_report.graph(ROOT)


def test_every_extension_module_has_a_layer():
    assert not [m for m in KNOWN if arch_report.layer_of(m) is None]
    assert {m.split(".")[0] for m in KNOWN} >= {"profiles", "core", "swiss_sss_addon", "ops", "ui", "registration"}


def test_no_import_points_up():
    assert arch_report.upward_arrows(EDGES) == []


def test_no_import_cycles_between_modules_or_packages():
    assert arch_report.cycles(EDGES) == []
    assert arch_report.cycles(EDGES, key=lambda m: m.split(".")[0]) == []


def test_core_and_profiles_never_import_blender_modules():
    assert arch_report.blender_imports_in_bpy_free(EDGES) == []


def test_every_lazy_import_says_why():
    assert [(m, t, line) for m, t, line, why in arch_report.lazy_imports(EDGES) if not why] == []


def test_registration_is_only_imported_by_the_entry_point():
    importers = sorted(m for m, targets in EDGES.items() for t, *_ in targets if t == "registration")
    assert importers == ["__init__"]


def test_the_report_finds_an_upward_arrow_and_a_cycle(tmp_path):
    """The checks above can fail: a planted core -> swiss_sss_addon import and a cycle are found."""
    for package in ("core", "swiss_sss_addon", "profiles"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "core" / "a.py").write_text("from ..swiss_sss_addon import b\n")
    (tmp_path / "swiss_sss_addon" / "b.py").write_text("import bpy\n")
    (tmp_path / "profiles" / "x.py").write_text("from . import y\n")
    (tmp_path / "profiles" / "y.py").write_text("def f():\n    from . import x\n")
    known, edges = arch_report.graph(str(tmp_path))
    assert [(m, t) for m, t, *_ in arch_report.upward_arrows(edges)] == [("core.a", "swiss_sss_addon.b")]
    assert arch_report.cycles(edges) == [["profiles.x", "profiles.y"]]
    assert [(m, t) for m, t, *_ in arch_report.lazy_imports(edges)] == [("profiles.y", "profiles.x")]
