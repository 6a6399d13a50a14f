"""The one-way data flow, held by tests: parser without Numba, kernels without the parser."""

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
