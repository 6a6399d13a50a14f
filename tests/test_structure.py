"""The one-way data flow, held by tests: parser without Numba, kernels without the parser, no
import cycles, ``patches`` below ``scene`` and ``tracer``, and a parser that computes no geometry.

The import graph is read from the source (every ``import`` and ``from ... import`` anywhere in a
module, function-level and ``TYPE_CHECKING`` ones included, relative and absolute): a lazy
import is still a dependency, and hiding a cycle in a function is how the ones of issue 15 grew.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys

from conftest import ROOT

PACKAGE = os.path.join(ROOT, "raytrace")


def imported_modules(path: str) -> set[str]:
    """Absolute names of the raytrace modules a file imports."""
    package = os.path.relpath(os.path.dirname(path), ROOT).replace(os.sep, ".")
    names = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def module_name(path: str, root: str = ROOT) -> str:
    """``raytrace/scene/parse.py`` -> ``raytrace.scene.parse``; a package is its ``__init__``."""
    name = os.path.relpath(path, root)[:-3].replace(os.sep, ".")
    return name.removesuffix(".__init__")


def module_graph(root: str = ROOT, package: str = "raytrace") -> dict[str, set[str]]:
    """Every module of ``package`` under ``root`` -> the modules of the package it imports.

    ``from a import b`` is an edge to ``a.b`` when that is a module, else to ``a`` (a name
    defined in ``a``); names resolve to the nearest enclosing module. The implicit import of a
    module's parent packages is not an edge (Python runs every ``__init__`` on the way down, so
    those edges would put every package that imports its own modules on a cycle).
    """
    files = {}
    for dirpath, _, names in os.walk(os.path.join(root, package)):
        for name in names:
            if name.endswith(".py"):
                path = os.path.join(dirpath, name)
                files[module_name(path, root)] = path

    def resolve(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for module, path in files.items():
        here = module if path.endswith("__init__.py") else module.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(open(path).read(), path)):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = here.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
                for alias in node.names:
                    full = f"{base}.{alias.name}"
                    edges.add(full if full in files else resolve(base))
            elif isinstance(node, ast.Import):
                edges.update(resolve(alias.name) for alias in node.names)
        graph[module] = {m for m in edges if m and m != module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as [a, b, ..., a], or None (depth-first search, in sorted order)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected group of modules (so every separate cycle is named)."""
    groups, done = [], set()
    for node in sorted(graph):
        if node in done:
            continue
        reach = _reachable(graph, node)
        group = {m for m in reach if node in _reachable(graph, m)}
        done |= group | {node}
        if node in reach:
            groups.append({m: graph[m] & group for m in group})
    return [find_cycle(g) for g in groups]


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), list(graph.get(start, ()))
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return seen


def path_to(graph: dict[str, set[str]], start: str, prefixes: tuple[str, ...]) -> list[str] | None:
    """The first import chain from ``start`` to a module named by ``prefixes``, or None."""
    seen, queue = {start}, [[start]]
    while queue:
        chain = queue.pop(0)
        for nxt in sorted(graph.get(chain[-1], ())):
            if nxt == prefixes or nxt.startswith(prefixes):
                return chain + [nxt]
            if nxt not in seen:
                seen.add(nxt)
                queue.append(chain + [nxt])
    return None


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _crossings(graph: dict[str, set[str]], sources: list[str], banned: tuple[str, ...]) -> list:
    """One import chain per distinct edge by which ``sources`` reach a ``banned`` module."""
    found = {}  # (last module before, first banned) -> the first chain that takes that edge
    for module in sources:
        chain = path_to(graph, module, banned)
        if chain:
            found.setdefault(tuple(chain[-2:]), " -> ".join(chain))
    return list(found.values())


RENDER = ("tracer", "solvers", "geometry")


def test_no_import_cycles():
    cycles = find_cycles(module_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_render_code_reaches_no_scene_algebra_or_patches():
    """The render code reads SceneArrays only: not even a constant from the layers above."""
    graph = module_graph()
    render = [m for m in sorted(graph) if any(_in(m, f"raytrace.{p}") for p in RENDER)]
    crossings = _crossings(graph, render, ("raytrace.scene", "raytrace.algebra",
                                           "raytrace.patches"))
    assert not crossings, "render code reaches the layers above it:\n" + "\n".join(crossings)


def test_patches_import_neither_scene_nor_tracer():
    """patches/ is a layer below both: the scene reads into it, the tracer reads its arrays."""
    graph = module_graph()
    crossings = _crossings(graph, [m for m in sorted(graph) if _in(m, "raytrace.patches")],
                           ("raytrace.scene", "raytrace.tracer"))
    assert not crossings, "patches/ reaches scene/ or tracer/:\n" + "\n".join(crossings)


def test_cycle_check_catches_a_deliberate_cycle(tmp_path):
    """A cycle hidden in a function-level relative import is found and printed."""
    pkg = tmp_path / "fake"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("from ..b import helper\n")
    (pkg / "b.py").write_text("def helper():\n    from .sub import a\n    return a\n")
    (pkg / "c.py").write_text("import fake.b\n")
    graph = module_graph(str(tmp_path), "fake")
    assert graph["fake.sub.a"] == {"fake.b"} and graph["fake.b"] == {"fake.sub.a"}
    assert graph["fake.c"] == {"fake.b"}
    assert find_cycle(graph) == ["fake.b", "fake.sub.a", "fake.b"]
    assert find_cycles(graph) == [["fake.b", "fake.sub.a", "fake.b"]]
    assert find_cycle({"x": {"y"}, "y": set()}) is None
    assert path_to(graph, "fake.c", ("fake.sub",)) == ["fake.c", "fake.b", "fake.sub.a"]


#: The parser (scene/ but the data model and the array builder) reads and checks numbers; it
#: computes no geometry. Concretely: it uses only these numpy names, to hold the arrays it read
#: and check them (shape, sign, finiteness, all points coinciding) - no linear algebra, no
#: products, no sampling, no ``@``; geometry a check needs (an arc's normal parallel to its
#: start, a trim loop's gaps) is a named function in patches/, algebra/ or geometry/.
PARSER_NUMPY = {"array", "asarray", "zeros", "concatenate", "stack", "float64", "ndarray",
                "any", "all", "diff", "abs", "ptp", "isfinite", "round", "errstate",
                "linalg.LinAlgError"}
#: ... and of math: finiteness, and the scalar checks and default of the camera section (its
#: view length, up not parallel to the view, the default light over its shoulder), which read
#: better written out on three numbers than moved away from the messages they decide.
PARSER_MATH = {"isfinite", "hypot", "sqrt"}
NOT_PARSER = ("build.py", "model.py", "__init__.py")


def _dotted(node: ast.AST) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id] + parts[::-1])
    return None


def geometry_in(path: str) -> list[str]:
    """The numpy and math uses outside PARSER_NUMPY / PARSER_MATH in a file, and any ``@``."""
    tree = ast.parse(open(path).read(), path)
    aliases = {}  # local name -> "numpy" or "math"
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in ("numpy", "math", "scipy"):
                    aliases[a.asname or a.name] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in (
                "numpy", "math", "scipy"):
            allowed = PARSER_MATH if node.module == "math" else PARSER_NUMPY
            bad.extend(f"from {node.module} import {a.name}" for a in node.names
                       if node.module == "scipy" or a.name not in allowed)
    inner = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    for node in ast.walk(tree):
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.MatMult):
            bad.append(f"@ at line {node.lineno}")
        if isinstance(node, ast.Attribute) and id(node) not in inner:  # whole chains only
            name = _dotted(node)
            head = name.split(".")[0] if name else None
            if head in aliases:
                rest = name[len(head) + 1:]
                allowed = PARSER_MATH if aliases[head] == "math" else PARSER_NUMPY
                if aliases[head] == "scipy" or not any(
                        rest == a or rest.startswith(a + ".") for a in allowed):
                    bad.append(f"{name} at line {node.lineno}")
    return bad


def test_parser_computes_no_geometry():
    folder = os.path.join(PACKAGE, "scene")
    checked = 0
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py") and name not in NOT_PARSER:
            bad = geometry_in(os.path.join(folder, name))
            assert not bad, f"scene/{name} computes geometry: {bad}"
            checked += 1
    assert checked >= 3  # parse.py, reader.py, the surface readers at least


def test_geometry_check_sees_numpy_geometry(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("import numpy as np\nfrom math import cos\n\n\ndef f(a, b):\n"
                    "    np.asarray(a)\n    return np.linalg.norm(np.cross(a, b)) @ a\n")
    bad = geometry_in(str(path))
    assert "from math import cos" in bad and any(b.startswith("@") for b in bad)
    assert any(b.startswith("np.linalg.norm") for b in bad)
    assert any(b.startswith("np.cross") for b in bad) and not any("asarray" in b for b in bad)


def test_parser_does_not_load_numba():
    code = ("import sys, raytrace.scene.parse, raytrace.algebra; "
            "sys.exit(1 if 'numba' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0


def test_render_code_never_imports_parser_or_algebra():
    for folder in ("tracer", "solvers", "geometry"):
        for name in os.listdir(os.path.join(PACKAGE, folder)):
            if name.endswith(".py"):
                path = os.path.join(PACKAGE, folder, name)
                bad = {m for m in imported_modules(path)
                       if m.startswith(("raytrace.scene", "raytrace.algebra"))}
                assert not bad, f"{folder}/{name} imports {bad}"


def test_only_io_imports_openimageio():
    for dirpath, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py") and os.path.basename(dirpath) != "io":
                mods = imported_modules(os.path.join(dirpath, name))
                assert "OpenImageIO" not in mods, os.path.join(dirpath, name)


def test_readme_names_every_module():
    """README's "Where things live" table names every module of the package."""
    readme = open(os.path.join(ROOT, "README.md")).read()
    start = readme.index("| path |", readme.index("Where things live:"))
    lines = readme[start:].splitlines()
    table = "\n".join(lines[:next(k for k, line in enumerate(lines) if not line.startswith("|"))])
    missing = []
    for dirpath, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py") and name != "__init__.py" and f"{name}`" not in table:
                missing.append(os.path.relpath(os.path.join(dirpath, name), ROOT))
    assert not missing, f"README's 'Where things live' does not name {sorted(missing)}"


def test_gallery_sections_list_every_scene_once():
    """docs/gallery_sections.toml groups the gallery by seed: every scene in scenes/ is in one
    group, and it names no scene that does not exist."""
    import glob

    from raytrace.gallery import read_sections

    groups = read_sections(os.path.join(ROOT, "docs", "gallery_sections.toml"))
    listed = [name for g in groups for name in g.scenes]  # (a name twice is refused on reading)
    scenes = {os.path.splitext(os.path.basename(p))[0]
              for p in glob.glob(os.path.join(ROOT, "scenes", "*.toml"))}
    assert set(listed) == scenes, (sorted(scenes - set(listed)), sorted(set(listed) - scenes))
