#!/usr/bin/env python3
"""The extension's import structure, measured (docs/architecture.md).

    python tools/arch_report.py            # lines per module, import arrows, upward arrows, cycles
    python tools/arch_report.py --csv out/arch.csv

Reads every module of the extension with ``ast`` (nothing is imported, no Blender needed) and
resolves each import, at module top or inside a function, to a module of the extension. Each
top-level package has a layer; an arrow from a lower layer to a higher one points *up*:

    0 profiles          bpy-free physics
    1 core              bpy-free contract, settings, tables codec, prepass maths, EXR, recombination
    2 swiss_sss_addon   Blender adapters (bpy)
    3 ops, ui           operators and panels
    4 entry             the root __init__.py and registration.py

``tests/test_architecture.py`` asserts what this prints: no arrow points up, no import cycle
between modules, core and profiles never import bpy, mathutils or bmesh, and every import inside a
function says why in a comment on its line or the line above.
"""
import argparse
import ast
import csv
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAYERS = {"profiles": 0, "core": 1, "swiss_sss_addon": 2, "compositor_templates": 2, "ops": 3, "ui": 3,
          "registration": 4, "__init__": 4}
BLENDER_MODULES = ("bpy", "mathutils", "bmesh", "addon_utils")
BPY_FREE = ("profiles", "core")


def extension_modules(root=ROOT):
    """{dotted module name: path} of every module of the extension (tests and tools excluded)."""
    out = {}
    for name in sorted(os.listdir(root)):
        path = os.path.join(root, name)
        if name.endswith(".py") and name.split(".")[0] in LAYERS:
            out[name[:-3]] = path
        elif os.path.isdir(path) and name in LAYERS and os.path.isfile(os.path.join(path, "__init__.py")):
            for folder, _dirs, files in os.walk(path):
                for file in sorted(files):
                    if file.endswith(".py"):
                        relative = os.path.relpath(os.path.join(folder, file), root)[:-3].replace(os.sep, ".")
                        out[relative[:-len(".__init__")] if relative.endswith(".__init__") else relative] = \
                            os.path.join(folder, file)
    return out


def _package_of(module, path):
    if module == "__init__":
        return ""                       # the root __init__.py: the extension package itself
    return module if path.endswith("__init__.py") else module.rpartition(".")[0]


def imports_of(module, path, known):
    """[(target module, line, is_lazy, comment)] for every import of an extension module or of a
    Blender module (target 'bpy', ...). is_lazy: inside a function or class body."""
    with open(path, encoding="utf-8") as handle:
        source = handle.read()
    lines = source.splitlines()
    tree = ast.parse(source)
    package = _package_of(module, path)
    found = []
    top_level = set(id(node) for node in tree.body)
    # Imports guarded at module level (try/except ImportError, if) count as top level.
    for node in tree.body:
        for child in ast.walk(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and not isinstance(node, (ast.FunctionDef,
                                                                                          ast.ClassDef)):
                top_level.add(id(child))

    def comment(lineno):
        here = lines[lineno - 1]
        above = lines[lineno - 2] if lineno >= 2 else ""
        text = here.partition("#")[2].strip()
        if not text and above.strip().startswith("#"):
            text = above.strip()[1:].strip()
        return text

    def resolve(base, name):
        candidate = "{}.{}".format(base, name) if base and name else (base or name)
        while candidate and candidate not in known:
            candidate = candidate.rpartition(".")[0]
        return candidate or None

    seen = set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                if top in BLENDER_MODULES:
                    targets.append(top)
                elif resolve("", alias.name):
                    targets.append(resolve("", alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                mod = "{}.{}".format(base, node.module) if node.module and base else (node.module or base)
                for alias in node.names:
                    target = resolve(mod, alias.name)
                    if target:
                        targets.append(target)
            elif node.module and node.module.split(".")[0] in BLENDER_MODULES:
                targets.append(node.module.split(".")[0])
            elif node.module and node.module.split(".")[0] in LAYERS and node.module.split(".")[0] != "__init__":
                for alias in node.names:
                    target = resolve(node.module, alias.name)
                    if target:
                        targets.append(target)
        for target in targets:
            lazy = id(node) not in top_level
            if target != module and (target, lazy) not in seen:
                seen.add((target, lazy))
                found.append((target, node.lineno, lazy, comment(node.lineno)))
    return found


def layer_of(module):
    return LAYERS.get(module.split(".")[0], None)


def graph(root=ROOT):
    known = extension_modules(root)
    edges = {}
    for module, path in known.items():
        edges[module] = imports_of(module, path, known)
    return known, edges


def upward_arrows(edges):
    out = []
    for module, targets in edges.items():
        for target, line, lazy, _ in targets:
            if target in BLENDER_MODULES:
                continue
            if layer_of(target) is not None and layer_of(module) is not None and layer_of(target) > layer_of(module):
                out.append((module, target, line, lazy))
    return out


def cycles(edges, key=lambda m: m):
    """Strongly connected components of more than one node (Tarjan), over ``key``(module)."""
    nodes = sorted(set(key(m) for m in edges))
    adjacency = {n: set() for n in nodes}
    for module, targets in edges.items():
        for target, *_ in targets:
            if target in BLENDER_MODULES or key(target) == key(module):
                continue
            adjacency[key(module)].add(key(target))
    index, low, stack, on_stack, result = {}, {}, [], set(), []
    counter = [0]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for other in sorted(adjacency.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                component.append(item)
                if item == node:
                    break
            if len(component) > 1:
                result.append(sorted(component))

    sys.setrecursionlimit(10000)
    for node in nodes:
        if node not in index:
            visit(node)
    return result


def blender_imports_in_bpy_free(edges):
    return [(m, t, line) for m, targets in edges.items() if m.split(".")[0] in BPY_FREE
            for t, line, _lazy, _ in targets if t in BLENDER_MODULES]


def lazy_imports(edges):
    return [(m, t, line, why) for m, targets in edges.items() for t, line, lazy, why in targets if lazy]


def line_counts(known):
    out = {}
    for module, path in known.items():
        with open(path, encoding="utf-8") as handle:
            out[module] = sum(1 for _ in handle)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--csv", help="write lines and imports per module to this CSV")
    parser.add_argument("--root", default=ROOT)
    args = parser.parse_args(argv)
    known, edges = graph(args.root)
    counts = line_counts(known)
    print("modules: {}, lines: {}".format(len(known), sum(counts.values())))
    for module in sorted(counts, key=lambda m: (-counts[m], m)):
        print("  {:6d}  {}".format(counts[module], module))
    up = upward_arrows(edges)
    print("import arrows: {}; pointing up: {}".format(
        sum(1 for t in edges.values() for x in t if x[0] not in BLENDER_MODULES), len(up)))
    for module, target, line, lazy in up:
        print("  up: {} -> {} (line {}{})".format(module, target, line, ", lazy" if lazy else ""))
    module_cycles = cycles(edges)
    package_cycles = cycles(edges, key=lambda m: m.split(".")[0])
    print("module cycles: {}".format(len(module_cycles)))
    for component in module_cycles:
        print("  " + " <-> ".join(component))
    print("package cycles: {}".format(len(package_cycles)))
    for component in package_cycles:
        print("  " + " <-> ".join(component))
    bad = blender_imports_in_bpy_free(edges)
    print("Blender imports in bpy-free packages: {}".format(len(bad)))
    for module, target, line in bad:
        print("  {} imports {} (line {})".format(module, target, line))
    lazy = lazy_imports(edges)
    print("imports inside functions: {} ({} without a reason comment)".format(
        len(lazy), sum(1 for *_x, why in lazy if not why)))
    for module, target, line, why in lazy:
        print("  {}:{} -> {}{}".format(module, line, target, "  # " + why if why else "  (no reason given)"))
    if args.csv:
        os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
        with open(args.csv, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(["module", "layer", "lines", "imports", "imports_up"])
            for module in sorted(known):
                writer.writerow([module, layer_of(module), counts[module], len(edges[module]),
                                 sum(1 for u in up if u[0] == module)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
