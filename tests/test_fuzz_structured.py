"""Structure-aware fuzzing (issue 14): scene files of every surface type, every CLI command and
flag, and corrupt EXR files for ``compare``.

Scenes are built by mutating the real scenes in scenes/ (every surface type is there): a leaf
replaced by a hostile value (1e308, NaN, a huge integer, an Arabic-Indic digit, a deep list, a
wrong type), a key dropped or added, a list grown or emptied. Each case must end, within its
deadline and a memory budget, in a scene or the loader's own one-line error; a scene that
loads must also build (hulls, factoring, interpolation, implicitization) or fail the same way.
The CLI cases run ``raytrace.cli.main`` in-process in a fresh folder: exit 0, 1 or 2, one
line on stderr for 2, no traceback, and nothing written or changed on an error. Corrupt EXRs
are compared with their original: an error (2) or a verdict that agrees with an independent
reading of both files; never a wrong pass.
"""

from __future__ import annotations

import contextlib
import glob
import io
import json
import math
import os
import tempfile
import time
import tomllib
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SCENES, scene_text
from raytrace.errors import RaytraceError, SceneError
from raytrace.scene.parse import parse_scene_text

#: Bounded: the suite's time is shared (each case well under its deadline on 2 cores).
FUZZ = settings(max_examples=60, deadline=10000, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
CLI_FUZZ = settings(FUZZ, max_examples=30, deadline=15000)
MEMORY_BUDGET = 300 * 2**20  # bytes traced by tracemalloc (Python and numpy) per case

SEEDS = {os.path.basename(p): tomllib.load(open(p, "rb"))
         for p in sorted(glob.glob(os.path.join(SCENES, "*.toml")))}

HOSTILE = st.one_of(
    st.sampled_from([1e308, -1e308, 1e10, 5e-324, -0.0, 0, -1, 2**63, 10**400, math.nan,
                     math.inf, -math.inf, True, "", "1\u0663", "x^1\u07c0", "1e999999999",
                     "((x < 1))", "__import__('os')", "x" * 5000, "(" * 300 + "x" + ")" * 300,
                     "\ufeffx", [], [[]], {}, [[[[[[[[[[1]]]]]]]]]], [1e308] * 3, [0, 0, 0]]),
    st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.floats(-1e3, 1e3), max_size=5))


def _toml(v) -> str:
    """Any value as TOML (inline tables and arrays; the special floats as TOML spells them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**4000 else "1" + "0" * 4000  # (keep under 4300 digits)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else "-inf" if v == -math.inf
                                     else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v))


def _document(top: dict) -> str:
    return "".join(f"{json.dumps(k)} = {_toml(v)}\n" for k, v in top.items())


def _paths(v, prefix=()):
    """Every path to a value inside ``v`` (dict keys and list indices)."""
    yield prefix
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _paths(x, prefix + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v[:6]):
            yield from _paths(x, prefix + (i,))


@st.composite
def mutated_scenes(draw) -> str:
    name = draw(st.sampled_from(sorted(SEEDS)))
    top = json.loads(json.dumps(SEEDS[name], default=str))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(top) if p]
        path = draw(st.sampled_from(paths))
        parent = top
        for part in path[:-1]:
            parent = parent[part]
        key = path[-1]
        action = draw(st.sampled_from(["replace", "replace", "replace", "drop", "grow",
                                       "wrap"]))
        if action == "replace":
            parent[key] = draw(HOSTILE)
        elif action == "drop":
            del parent[key]
        elif action == "grow" and isinstance(parent[key], list) and parent[key]:
            parent[key] = parent[key] * draw(st.sampled_from([0, 2, 50]))
        else:
            parent[key] = [parent[key]]
    if draw(st.booleans()):  # keep the build small
        top["image"] = {"width": 8, "height": 6, "samples": 1}
    return _document(top)


def _bounded(fn, *args):
    """Run ``fn``; returns its value; asserts the memory budget."""
    tracemalloc.start()
    try:
        return fn(*args)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert peak < MEMORY_BUDGET, f"{peak / 2**20:.0f} MiB traced"


def _load_and_build(text: str) -> None:
    from raytrace.scene.build import build_scene
    try:
        scene = parse_scene_text(text, "fuzz.toml")
    except SceneError as exc:
        assert str(exc).startswith("fuzz.toml") and "\n" not in str(exc)
        return
    try:
        build_scene(scene, 8, 6, 1)
    except RaytraceError as exc:
        assert str(exc) and "\n" not in str(exc)


@pytest.fixture(scope="module")
def warm_build() -> None:
    """Compile (or load) the build's kernels once, outside the per-case deadline."""
    for name in ("tubes.toml", "teapot.toml", "region_boolean.toml", "figure_4.toml"):
        _load_and_build(_document(SEEDS[name]))


@settings(FUZZ, deadline=None)  # (the bound below is in CPU seconds; hypothesis's is wall)
@given(mutated_scenes())
def test_mutated_scenes_load_and_build_or_fail_cleanly(warm_build, text):
    from raytrace.jit import CompileWatch

    # CPU seconds (not wall: other work on the machine must not fail the bound), less a build
    # kernel's first compile for a new array layout (a one-time cost, not the build's)
    start = time.process_time()
    with CompileWatch(False) as watch:
        _bounded(_load_and_build, text)
    # (the heavy class is a "grow" of a scene's surface list: bezier_c1_join x 50 is 400 tubes,
    # 15 s to parse them (rotation-minimizing frames, 52 s before they left numpy) and 17 s to
    # build, mostly the box overlaps of 50 coincident copies, which grow as the square)
    assert time.process_time() - start - watch.seconds < 30.0


def test_every_surface_type_has_a_seed():
    from raytrace.scene.surface_types import SURFACE_TYPES
    seen = {s.get("type", "algebraic") for top in SEEDS.values() for s in top.get("surface", [])}
    wanted = {"algebraic", "region", "interpolated", "implicitized", "pencils", "bundles"} | \
        set(SURFACE_TYPES)
    assert wanted <= seen, sorted(wanted - seen)


# -- the command line ----------------------------------------------------------------------------

GOOD_SCENE = scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"')
VALUES = st.sampled_from(["0", "-1", "1", "3", "abc", "", " ", "1e309", "nan", "inf", "16G",
                          "0G", "-3G", "1e30T", "80,60", "3,2", "-1,0", "99999,1", "\u0663",
                          "R,G,B,A", "R,,G", "Z", "nope", "0.004", "1e-300"])
FLAGS = {
    "render": ["--width", "--height", "--samples", "--threads", "--half", "--quiet",
               "--max-memory", "--pixel", "-o", "--preview", "--float", "--help"],
    "info": ["-v", "--help"],
    "gallery": ["-o", "--width", "--height", "--samples", "--sections", "--help"],
    "compare": ["--fail", "--failpercent", "--hardfail", "--channels", "--diff", "--help"],
}
SWITCHES = {"--half", "--quiet", "--float", "--help", "-v"}


@st.composite
def command_lines(draw) -> list[str]:
    command = draw(st.sampled_from(sorted(FLAGS) + ["bogus", "--version"]))
    if command in ("bogus", "--version"):
        return [command]
    files = ["good.toml", "bad.toml", "missing.toml", "folder", "a.exr", "b.exr", "good.exr",
             "out.exr", "sub/x.exr", "/nonexistent/x.exr", "p.png", ""]
    argv = [command]
    for _ in range(1 if command != "compare" else 2):
        argv.append(draw(st.sampled_from(files)))
    for flag in draw(st.lists(st.sampled_from(FLAGS[command]), max_size=4)):
        argv.append(flag)
        if flag in SWITCHES:
            continue
        if flag in ("-o", "--preview", "--diff", "--sections"):
            argv.append(draw(st.sampled_from(files + ["new.exr", "new.png", "gal"])))
        else:
            argv.append(draw(VALUES))
    if command in ("render", "gallery"):  # (small and quick, whatever came before)
        argv += ["--width", "8", "--height", "6", "--samples", "1"]
    return argv


def _folder_state(root: str) -> dict:
    state = {}
    for folder, _, names in os.walk(root):
        for name in names:
            path = os.path.join(folder, name)
            st_ = os.lstat(path)
            state[os.path.relpath(path, root)] = (st_.st_size, st_.st_mtime_ns, st_.st_mode)
    return state


def _fixture_files(root: str, exr: bytes) -> None:
    with open(os.path.join(root, "good.toml"), "w") as f:
        f.write(GOOD_SCENE)
    with open(os.path.join(root, "bad.toml"), "w") as f:
        f.write(GOOD_SCENE.replace("z^2 - 1", "z^2 - 1)"))
    os.mkdir(os.path.join(root, "folder"))
    os.mkdir(os.path.join(root, "sub"))
    for name, data in (("a.exr", exr), ("good.exr", exr), ("b.exr", exr[: len(exr) // 2]),
                       ("out.exr", b"previous"), ("p.png", b"previous")):
        with open(os.path.join(root, name), "wb") as f:
            f.write(data)


@pytest.fixture(scope="module")
def small_exr() -> bytes:
    from raytrace.cli import main
    with tempfile.TemporaryDirectory() as root:
        scene = os.path.join(root, "s.toml")
        with open(scene, "w") as f:
            f.write(GOOD_SCENE)
        out = os.path.join(root, "s.exr")
        assert main(["render", scene, "-o", out, "--quiet", "--width", "8", "--height", "6",
                     "--samples", "1"]) == 0
        with open(out, "rb") as f:
            return f.read()


@CLI_FUZZ
@given(command_lines())
def test_command_lines(small_exr, argv):
    from raytrace.cli import main
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as root:
        _fixture_files(root, small_exr)
        before = _folder_state(root)
        out, err = io.StringIO(), io.StringIO()
        os.chdir(root)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = _bounded(main, list(argv))
                except SystemExit as exc:  # argparse: --help, --version, bad flags
                    code = exc.code
        finally:
            os.chdir(cwd)
        err_text = err.getvalue()
        assert code in (0, 1, 2), (argv, code, err_text)
        assert "Traceback" not in err_text, (argv, err_text)
        if code == 2:
            lines = [line for line in err_text.splitlines() if line.strip()]
            assert len(lines) == 1 and lines[0].startswith("raytrace"), (argv, err_text)
            assert _folder_state(root) == before, argv  # nothing written or changed
        if code == 1:  # compare's FAIL: only its difference image may be new
            added = set(_folder_state(root)) - set(before)
            assert argv[0] == "compare" and all(a.endswith(".exr") for a in added), argv


# -- corrupt EXR files ------------------------------------------------------------------------

def _independent_read(path: str):
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(path)
    if buf.has_error or not buf.spec().nchannels:
        return None
    pixels = buf.get_pixels(oiio.FLOAT)
    if buf.has_error or pixels is None:
        return None
    return list(buf.spec().channelnames), np.asarray(pixels)


@FUZZ
@given(st.data())
def test_corrupt_exr_never_passes_wrongly(small_exr, data):
    from raytrace.cli import main
    corrupt = bytearray(small_exr)
    for _ in range(data.draw(st.integers(1, 4))):
        action = data.draw(st.sampled_from(["truncate", "flip", "zero", "nan", "insert"]))
        at = data.draw(st.integers(0, max(len(corrupt) - 1, 0)))
        if action == "truncate":
            del corrupt[at:]
        elif action == "flip" and corrupt:
            corrupt[at] ^= 1 << data.draw(st.integers(0, 7))
        elif action == "zero":
            corrupt[at:at + 64] = bytes(len(corrupt[at:at + 64]))
        elif action == "nan":  # a float NaN pattern over the pixel data
            corrupt[at:at + 4] = b"\x00\x00\xc0\x7f"
        else:
            corrupt[at:at] = bytes(data.draw(st.binary(min_size=1, max_size=16)))
    with tempfile.TemporaryDirectory() as root:
        a, b = os.path.join(root, "a.exr"), os.path.join(root, "b.exr")
        with open(a, "wb") as f:
            f.write(small_exr)
        with open(b, "wb") as f:
            f.write(bytes(corrupt))
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = _bounded(main, ["compare", a, b])
        assert code in (0, 1, 2) and "Traceback" not in err.getvalue()
        if code == 0:  # a pass must be true of what both files really hold
            ra, rb = _independent_read(a), _independent_read(b)
            assert rb is not None, out.getvalue()
            common = [c for c in ra[0] if c in rb[0]]
            pa = ra[1][..., [ra[0].index(c) for c in common]]
            pb = rb[1][..., [rb[0].index(c) for c in common]]
            assert pa.shape == pb.shape
            same = (pa == pb) | (np.isnan(pa) & np.isnan(pb))
            with np.errstate(invalid="ignore"):
                close = np.abs(pa.astype(np.float64) - pb) <= 0.012
            assert np.all(same | close), out.getvalue()
