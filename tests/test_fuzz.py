"""Hostile input: the equation parser and the scene loader fail only with their own clear
errors, never a traceback, a hang or code execution."""

from __future__ import annotations

import json
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from raytrace.algebra import ExpressionError, parse_polynomial
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text

FUZZ = settings(max_examples=300, deadline=2000, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow])

ALPHABET = "xyz0123456789.+-*/^()= eE\t\n"


def parse_or_error(text: str):
    start = time.perf_counter()
    try:
        parse_polynomial(text)
    except ExpressionError as exc:
        assert str(exc)  # a message, and nothing else escapes
    assert time.perf_counter() - start < 2.0


@FUZZ
@given(st.text(alphabet=ALPHABET, max_size=200))
def test_random_expressions(text):
    parse_or_error(text)


@FUZZ
@given(st.text(max_size=100))
def test_random_unicode(text):
    parse_or_error(text)


@st.composite
def expression_trees(draw, depth=0):
    if depth > 6 or draw(st.booleans()):
        return draw(st.sampled_from(["x", "y", "z", "1", "2.5", "1e3", "0", "7/3"]))
    op = draw(st.sampled_from(["+", "-", "*", "/", "^"]))
    a = draw(expression_trees(depth + 1))
    b = draw(st.integers(0, 60)) if op == "^" else draw(expression_trees(depth + 1))
    return f"({a}){op}({b})"


@FUZZ
@given(expression_trees())
def test_random_expression_trees(text):
    parse_or_error(text)


ADVERSARIAL = [
    "(" * 10000 + "x" + ")" * 10000,
    "-" * 10000 + "x",
    "x^100000", "x^(10^10)", "2^(10^10)", "(x+y)^99999999999999999999",
    "9" * 100000, "1e999999", "x" + "*x" * 60, "x+" * 120000 + "1",
    "((((x+1)^2)^2)^2)^2", "(x+y+z+1)^40", "x\x00", "x²", "__import__('os').system('true')",
    "exec('1')", "x;import os", "x # comment", "", "   ", "=", "x==y", "x=y=z",
    "\u202ex", "١+x",
]


@pytest.mark.parametrize("text", ADVERSARIAL, ids=range(len(ADVERSARIAL)))
def test_adversarial_expressions(text):
    parse_or_error(text)


KEYS = {
    "camera": ["position", "look_at", "up", "fov", "projection", "height", "near", "far", "x"],
    "image": ["width", "height", "samples", "background", "y"],
    "light": ["type", "position", "direction", "color", "intensity", "shadows"],
    "surface": ["type", "equation", "coefficients", "clip", "color", "back_color", "front",
                "specular", "shininess", "name"],
}

values = st.recursive(
    st.one_of(st.integers(-10**30, 10**30), st.floats(allow_nan=True), st.booleans(),
              st.text(max_size=20), st.sampled_from(["x^2+y^2+z^2-1", "point", "box", "nan"])),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.sampled_from(["box", "sphere", "center", "radius", "q"]), inner, max_size=3),
    max_leaves=12)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else
                                     "-inf" if v == float("-inf") else repr(v))
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"


@st.composite
def scene_documents(draw):
    lines = []
    for table in ("camera", "image"):
        if draw(st.booleans()):
            lines.append(f"[{table}]")
            for key in draw(st.lists(st.sampled_from(KEYS[table]), max_size=4, unique=True)):
                lines.append(f"{key} = {toml_value(draw(values))}")
    for table in ("light", "surface"):
        for _ in range(draw(st.integers(0, 2))):
            lines.append(f"[[{table}]]")
            for key in draw(st.lists(st.sampled_from(KEYS[table]), max_size=4, unique=True)):
                lines.append(f"{key} = {toml_value(draw(values))}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(scene_documents())
def test_random_scene_documents(text):
    try:
        parse_scene_text(text, "fuzz.toml")
    except SceneError as exc:
        assert str(exc).startswith("fuzz.toml")


@FUZZ
@given(st.text(max_size=300))
def test_random_scene_text(text):
    try:
        parse_scene_text(text, "fuzz.toml")
    except SceneError as exc:
        assert str(exc).startswith("fuzz.toml")


AUDIT = r'''
import json, os, sys
import numba, OpenImageIO, flint, raytrace.api, raytrace.cli, raytrace.io.exr  # warm imports
from raytrace.cli import main
events = []
def hook(event, args):
    if event == "open" and isinstance(args[0], (str, bytes)):
        events.append(("open", os.fsdecode(args[0])))
    elif event == "exec":  # lazy imports run module code: record where it comes from
        events.append(("exec", getattr(args[0], "co_filename", repr(args[0]))))
    elif event in ("os.system", "subprocess.Popen", "os.exec", "os.posix_spawn", "os.spawn",
                   "os.fork", "socket.connect"):
        events.append((event, repr(args)[:200]))
sys.addaudithook(hook)
code = main(sys.argv[1:])
print(json.dumps({"code": code, "events": events}))
'''


@pytest.mark.parametrize("equation", ["x^2 + y^2 + z^2 - 1",
                                      "__import__('os').system('touch pwned')",
                                      "open('/etc/passwd').read()"])
def test_scenes_run_no_code_and_open_only_their_files(tmp_path, equation):
    import os
    import subprocess
    import sys

    from conftest import ROOT
    scene = tmp_path / "s.toml"
    scene.write_text(f'[[surface]]\nequation = "{equation}"\n')
    out = tmp_path / "o.exr"
    proc = subprocess.run([sys.executable, "-c", AUDIT, "render", str(scene), "-o", str(out),
                           "--width", "8", "--height", "6", "--quiet"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    cache = os.environ.get("NUMBA_CACHE_DIR", "")
    allowed = [str(tmp_path), cache, ROOT, sys.prefix, sys.base_prefix, "/proc", "/sys",
               "/dev", "/etc/localtime"]
    for event, detail in report["events"]:
        # only files of the scene, the output, the Numba cache and installed modules are
        # opened, and only installed modules' code runs
        assert event in ("open", "exec"), (event, detail)
        path = os.path.realpath(detail)
        ok = [a for a in allowed if a] if event == "open" else [ROOT, sys.prefix,
                                                                sys.base_prefix]
        library = "/site-packages/" in path or "/lib/python3" in path  # (numba reads its own
        # sources by the paths its wheel was built with)
        assert library or any(path.startswith(os.path.realpath(a)) for a in ok), (event, path)
    opened = {os.path.realpath(d) for e, d in report["events"] if e == "open"}
    assert os.path.realpath(str(scene)) in opened
    assert not (tmp_path / "pwned").exists()
    assert report["code"] == (0 if equation.startswith("x^2") else 2)
