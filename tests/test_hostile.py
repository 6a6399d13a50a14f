"""Hostile input, round two (issue 14): each case is a wrong answer, a hang or a traceback
that was found by hand; here each gets its one-line error (exit 2, nothing touched) or its
right answer. In-process through ``raytrace.cli.main`` unless a real process is the point."""

from __future__ import annotations

import os
import stat

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import SCENES, scene_text
from raytrace.cli import main

FIGURE_1 = os.path.join(SCENES, "figure_1.toml")


def cli(capsys, *args) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of one in-process command."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def write_image(path, pixels: np.ndarray, names=("R", "G", "B", "A")) -> None:
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    spec.channelnames = tuple(names)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels.astype(np.float32))
    assert out.close()


@pytest.fixture
def images(tmp_path):
    """A random RGBA image a.exr and an all-NaN one of the same size, n.exr."""
    rng = np.random.default_rng(14)
    a, n = tmp_path / "a.exr", tmp_path / "n.exr"
    write_image(a, rng.random((60, 80, 4)))
    write_image(n, np.full((60, 80, 4), np.nan))
    return a, n


# -- compare: no wrong passes ------------------------------------------------------------------

def test_compare_nan_image_fails(capsys, images):
    a, n = images
    code, out, _ = cli(capsys, "compare", a, n)
    assert code == 1 and out.startswith("FAIL") and "max error inf" in out
    code, out, _ = cli(capsys, "compare", n, n)  # NaN against NaN is no difference
    assert code == 0 and out.startswith("PASS")


def test_compare_one_nan_or_inf_pixel_counts(capsys, tmp_path, images):
    a, _ = images
    pixels = oiio.ImageBuf(str(a)).get_pixels(oiio.FLOAT)
    for bad in (np.nan, np.inf):
        b = tmp_path / "b.exr"
        changed = pixels.copy()
        changed[5, 7, 1] = bad
        write_image(b, changed)
        code, out, _ = cli(capsys, "compare", a, b, "--hardfail", "inf")
        assert code == 0 and "1 pixels" in out  # one pixel of 4800 fails: within 2%
        code, out, _ = cli(capsys, "compare", a, b)  # default hard limit 0.012
        assert code == 1 and "at pixel (7, 5)" in out


@pytest.mark.parametrize("size", [50, 2000, 0])
def test_compare_truncated_file_is_an_error(capsys, tmp_path, images, size):
    a, _ = images
    t = tmp_path / "t.exr"
    t.write_bytes(a.read_bytes()[:size])
    code, _, err = cli(capsys, "compare", a, t)
    one_line_error(code, err, str(t), "cannot read image")


def test_compare_diff_never_overwrites_an_input(capsys, tmp_path, images):
    a, n = images
    before = a.read_bytes()
    for target in (a, tmp_path / "." / "a.exr"):
        code, _, err = cli(capsys, "compare", a, n, "--diff", target)
        one_line_error(code, err, "is also an input")
    os.link(a, tmp_path / "hard.exr")
    code, _, err = cli(capsys, "compare", n, a, "--diff", tmp_path / "hard.exr")
    one_line_error(code, err, "is also an input")
    assert a.read_bytes() == before
    code, _, err = cli(capsys, "compare", a, a, "--diff", "/nonexistent/d.exr")
    one_line_error(code, err, "/nonexistent", "does not exist")
    code, _, err = cli(capsys, "compare", a, a, "--diff", tmp_path / "d.png")
    one_line_error(code, err, "must end in .exr")
    code, out, _ = cli(capsys, "compare", a, n, "--diff", tmp_path / "d.exr")
    assert code == 1 and (tmp_path / "d.exr").exists()


def test_compare_fifo_is_an_error_not_a_hang(capsys, tmp_path, images):
    a, _ = images
    fifo = tmp_path / "f.exr"
    os.mkfifo(fifo)
    code, _, err = cli(capsys, "compare", a, fifo)
    one_line_error(code, err, "not a regular file")


def test_compare_defaults_to_common_channels(capsys, tmp_path, images):
    a, _ = images
    pixels = oiio.ImageBuf(str(a)).get_pixels(oiio.FLOAT)
    b = tmp_path / "b.exr"
    write_image(b, np.concatenate([pixels, pixels[..., :1]], axis=2),
                ("R", "G", "B", "A", "diag.resolved"))
    code, out, _ = cli(capsys, "compare", b, a)
    assert code == 0 and "diag.resolved only in A" in out
    code, _, err = cli(capsys, "compare", b, a, "--channels", "diag.resolved")
    one_line_error(code, err, "no channel 'diag.resolved'")
    code, _, err = cli(capsys, "compare", b, a, "--channels", "R,,G")
    one_line_error(code, err, "--channels")


# -- writes: full disk, permissions, inputs never overwritten ------------------------------------

@pytest.fixture
def full_disk(monkeypatch):
    """Every image write goes to /dev/full (each write fails with ENOSPC), never renamed."""
    import contextlib

    from raytrace.io import exr

    @contextlib.contextmanager
    def to_dev_full(path):
        yield "/dev/full"
        raise AssertionError("a failed write must not reach the rename")
    monkeypatch.setattr(exr, "atomic_target", to_dev_full)


@pytest.mark.parametrize("what", ["PNG", "EXR"])
def test_full_disk_is_a_clear_error(full_disk, what):
    from raytrace.errors import OutputError
    from raytrace.io.exr import write_exr, write_png

    rgb = np.random.default_rng(1).random((300, 400, 3)).astype(np.float32)
    with pytest.raises(OutputError) as err:
        if what == "PNG":
            write_png("out.png", rgb)
        else:
            write_exr("out.exr", {c: rgb[..., k] for k, c in enumerate("RGB")}, {})
    assert f"cannot write {what}: the write failed; is the disk full?" in str(err.value)


def test_render_keeps_permissions_and_refuses_to_overwrite_inputs(capsys, tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"'))
    out, png = tmp_path / "o.exr", tmp_path / "o.png"
    out.write_bytes(b"old")
    png.write_bytes(b"old")
    os.chmod(out, 0o600)
    os.chmod(png, 0o640)
    assert cli(capsys, "render", scene, "-o", out, "--preview", png, "--quiet")[0] == 0
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o600 and out.read_bytes() != b"old"
    assert stat.S_IMODE(os.stat(png).st_mode) == 0o640 and png.read_bytes() != b"old"
    # a scene file named like an output is not its own output
    exr_scene = tmp_path / "scene.exr"
    exr_scene.write_text(scene.read_text())
    for args in (("-o", exr_scene), ("-o", tmp_path / "x.exr", "--preview", exr_scene)):
        code, _, err = cli(capsys, "render", exr_scene, *args)
        one_line_error(code, err, "scene.exr")
    assert exr_scene.read_text() == scene.read_text()
    code, _, err = cli(capsys, "render", scene, "-o", "")
    one_line_error(code, err, "file name is empty")
    code, _, err = cli(capsys, "render", scene, "-o", out, "--preview", "")
    one_line_error(code, err, "file name is empty")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.exr", "o.png", "s.toml",
                                                          "scene.exr"]


def test_failed_preview_replaces_neither_file(capsys, tmp_path, monkeypatch):
    from raytrace.errors import OutputError
    from raytrace.io import exr

    scene = tmp_path / "s.toml"
    scene.write_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"'))
    out, png = tmp_path / "o.exr", tmp_path / "o.png"
    out.write_bytes(b"old exr")
    png.write_bytes(b"old png")
    real = exr._write_file

    def fail_png(tmp, spec, pixels, what, path):
        if what == "PNG":
            raise OutputError("cannot write PNG: the write failed; is the disk full?", path)
        real(tmp, spec, pixels, what, path)
    monkeypatch.setattr(exr, "_write_file", fail_png)
    code, _, err = cli(capsys, "render", scene, "-o", out, "--preview", png, "--quiet")
    one_line_error(code, err, "o.png", "disk full")
    assert out.read_bytes() == b"old exr" and png.read_bytes() == b"old png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.exr", "o.png", "s.toml"]


def test_vanished_folder_is_a_clear_error(tmp_path):
    from raytrace.errors import OutputError
    from raytrace.io.paths import atomic_target

    folder = tmp_path / "gone"
    folder.mkdir()
    with pytest.raises(OutputError) as err:
        with atomic_target(str(folder / "o.exr")) as tmp:
            os.unlink(tmp)
            os.rmdir(folder)
    assert "folder has vanished" in str(err.value)
    with pytest.raises(OutputError):
        with atomic_target(str(folder / "o.exr")):
            pass


# -- the grammar: digits, parentheses, sizes ---------------------------------------------------

@pytest.mark.parametrize("text, column", [("x^2 + y^2 + z^2 - 1\u0663", 20), ("x^1\u07c0", 4),
                                          ("\u0661x + 1", 1), ("x + 1.\u0665", 7),
                                          ("x + 1e\u0662", 6)])
def test_non_ascii_digits_are_refused_not_read(text, column):
    from raytrace.algebra import ExpressionError, parse_polynomial
    with pytest.raises(ExpressionError) as err:
        parse_polynomial(text)
    assert err.value.column == column


def test_non_ascii_digits_in_coefficients_and_functions():
    from raytrace.algebra import ExpressionError
    from raytrace.algebra.numeric import parse_function
    from raytrace.errors import SceneError
    from raytrace.scene.parse import parse_scene_text
    with pytest.raises(SceneError, match="is not a number"):
        parse_scene_text(scene_text('[[surface]]\ncoefficients = [["1\u0663", 2, 0, 0], '
                                    '[-1, 0, 0, 0]]'))
    with pytest.raises(ExpressionError):
        parse_function("s + 1\u0663", "s")


@pytest.mark.parametrize("text", ["((x < 1))", "not ((x < 1))", "(((x-2)^2 + y^2 < 4))",
                                  "((x^2 + y^2 + z^2 < 1 and x < 0.5))",
                                  "not (((x < 1) or ((y > 0))))"])
def test_redundant_parentheses_in_conditions(text):
    from raytrace.algebra.region import Leaf, parse_condition
    tree = parse_condition(text)
    assert isinstance(tree, Leaf) or tree.op in ("and", "not")


@pytest.mark.parametrize("row, message", [
    ('["1e999999999", 2, 0, 0]', "decimal exponent at most 400"),
    ('["1e99999999999999999999", 2, 0, 0]', "out of range"),
    ('["1/0", 2, 0, 0]', "division by zero"),
    (f'[1{"0" * 5000}, 2, 0, 0]', "4300 digits"),
    (f'[1{"0" * 4200}, 2, 0, 0]', "no surface"),  # 13,952 bits: accepted (and x^2 alone)
])
def test_coefficient_literals_are_sized_before_they_are_built(row, message):
    import time

    from raytrace.errors import SceneError
    from raytrace.scene.parse import parse_scene_text
    start = time.perf_counter()
    text = scene_text(f"[[surface]]\ncoefficients = [{row}]")
    if message == "no surface":
        assert parse_scene_text(text).surfaces[0].polynomial.total_degree() == 2
    else:
        with pytest.raises(SceneError, match=message):
            parse_scene_text(text)
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("text", ["*".join(["1e400"] * 33000), " ".join(["1e400"] * 100) + "x",
                                  "(x + 1e300)^40", "(x/3 + y/7 + 1e200)^40",
                                  "+".join(f"1/{p}" for p in range(2, 20000))])
def test_coefficient_growth_is_refused_by_estimate(text):
    import time

    from raytrace.algebra import ExpressionError, parse_polynomial
    start = time.process_time()  # (CPU: other work on the machine must not fail it)
    with pytest.raises(ExpressionError, match="bits"):
        parse_polynomial(text)
    assert time.process_time() - start < 5.0  # (the sum of 1/p: 2-3 s, 18,000 terms parsed)


def test_scene_nesting_bom_and_special_files(capsys, tmp_path):
    from raytrace.errors import SceneError
    from raytrace.scene.parse import parse_scene_text
    deep = scene_text('[[surface]]\nequation = "x"\nclip = ' + "[" * 100_000 + "]" * 100_000)
    with pytest.raises(SceneError, match="nested 100000 deep"):
        parse_scene_text(deep)
    bom = "\ufeff" + scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"')
    assert parse_scene_text(bom).surfaces[0].polynomial.total_degree() == 2
    # brackets inside strings and comments nest nothing
    ok = scene_text('[[surface]]\nname = "' + "[" * 50 + '"  # ' + "[" * 50 +
                    '\nequation = "x^2 + y^2 + z^2 - 1"')
    assert parse_scene_text(ok).surfaces[0].name == "[" * 50
    fifo = tmp_path / "f.toml"
    os.mkfifo(fifo)
    code, _, err = cli(capsys, "info", fifo)
    one_line_error(code, err, "f.toml", "not a regular file")


# -- gallery: never drops rows, never replaces what it did not make --------------------------------

def test_gallery_keeps_rows_of_scenes_not_given(capsys, tmp_path):
    torus, fig = (os.path.join(SCENES, n) for n in ("torus.toml", "figure_2b.toml"))
    small = ("--width", "24", "--height", "18", "--samples", "1")
    assert cli(capsys, "gallery", torus, fig, "-o", tmp_path, *small)[0] == 0
    page = tmp_path / "README.md"
    first = page.read_text()
    assert first.count("\n| `") == 2
    torus_png = (tmp_path / "torus.png").read_bytes()
    # one scene again: the other's row stays
    assert cli(capsys, "gallery", fig, "-o", tmp_path, *small)[0] == 0
    assert page.read_text() == first and (tmp_path / "torus.png").read_bytes() == torus_png
    # at another size the kept rows would lie about theirs: refused, nothing changed
    code, _, err = cli(capsys, "gallery", fig, "-o", tmp_path, "--width", "30")
    one_line_error(code, err, "README.md", "1 other scene(s) (torus)", "--width")
    assert page.read_text() == first
    # a bad scene among good ones: nothing written at all
    bad = tmp_path / "bad.toml"
    bad.write_text(scene_text('[[surface]]\nequation = "x^2 +"'))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    code, _, err = cli(capsys, "gallery", torus, bad, "-o", tmp_path, *small)
    one_line_error(code, err, "bad.toml", "surface[0].equation")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_gallery_refuses_a_bad_sections_file_before_writing(capsys, tmp_path):
    torus = os.path.join(SCENES, "torus.toml")
    out = tmp_path / "gal"
    small = ("--width", "24", "--height", "18", "--samples", "1")
    for text, words in (
            ("[[group]\n", ("sections.toml", "not valid TOML")),
            ('[[group]]\nseed = "s"\nsection = "x"\n', ("group[0]", "seed, section and scenes")),
            ('[[group]]\nseed = "s"\nsection = "x"\nscenes = { torus = 3 }\n',
             ("group[0].scenes", "where in the seed")),
            ('[[group]]\nseed = "s"\nsection = "x"\nscenes = { torus = "a" }\n'
             '[[group]]\nseed = "s"\nsection = "y"\nscenes = { torus = "b" }\n',
             ("group[1].scenes.torus", "listed twice"))):
        sections = tmp_path / "sections.toml"
        sections.write_text(text)
        code, _, err = cli(capsys, "gallery", torus, "-o", out, *small, "--sections", sections)
        one_line_error(code, err, *words)
        assert not out.exists()
    code, _, err = cli(capsys, "gallery", torus, "-o", out, *small, "--sections",
                       tmp_path / "missing.toml")
    one_line_error(code, err, "missing.toml", "cannot read the sections file")
    assert not out.exists()


def test_gallery_refuses_files_and_foreign_pages(capsys, tmp_path):
    torus = os.path.join(SCENES, "torus.toml")
    target = tmp_path / "file"
    target.write_text("mine")
    code, _, err = cli(capsys, "gallery", torus, "-o", target)
    one_line_error(code, err, "not a folder")
    (tmp_path / "README.md").write_text("# My notes\n")
    code, _, err = cli(capsys, "gallery", torus, "-o", tmp_path)
    one_line_error(code, err, "not made by raytrace gallery")
    other = tmp_path / "x"
    other.mkdir()
    (other / "torus.toml").write_text(open(torus).read())
    code, _, err = cli(capsys, "gallery", torus, other / "torus.toml", "-o", tmp_path)
    one_line_error(code, err, "would both be torus.png")
    assert (tmp_path / "README.md").read_text() == "# My notes\n" and target.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "file", "x"]


def test_gallery_help_states_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["gallery", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "240x180, 4 samples per pixel" in text and "one sample" not in text


# -- limits by estimate, before the work -----------------------------------------------------

def _timed_error(text: str, *needles: str, seconds: float = 2.0) -> None:
    import time

    from raytrace.errors import SceneError
    from raytrace.scene.parse import parse_scene_text
    start = time.perf_counter()
    with pytest.raises(SceneError) as err:
        parse_scene_text(text, "s.toml")
    assert time.perf_counter() - start < seconds, str(err.value)
    for needle in needles:
        assert needle in str(err.value), str(err.value)


def test_interpolation_too_costly_is_refused_first():
    import random
    rng = random.Random(14)
    points = ", ".join(f"[{rng.uniform(-2, 2)!r}, {rng.uniform(-2, 2)!r}, {rng.uniform(-2, 2)!r}]"
                       for _ in range(454))
    _timed_error(scene_text(f'[[surface]]\ntype = "interpolated"\ndegree = 12\n'
                            f"points = [{points}]"),
                 "surface[0].points", "454 conditions on 455 coefficients", "fewer points")


def test_interpolation_with_huge_coefficients_gives_an_answer_not_a_traceback():
    import random

    from raytrace.scene.parse import parse_scene_text
    rng = random.Random(6)
    points = ", ".join(f"[{rng.uniform(-2, 2)!r}, {rng.uniform(-2, 2)!r}, {rng.uniform(-2, 2)!r}]"
                       for _ in range(83))  # (tidy() once called str() on 5000-digit ints)
    scene = parse_scene_text(scene_text(f'[[surface]]\ntype = "interpolated"\ndegree = 6\n'
                                        f"points = [{points}]"))
    assert scene.surfaces[0].polynomial.total_degree() == 6


def _net(n: int) -> str:
    return "[" + ",".join("[" + ",".join(f"[{i}, {j}, {(i * 7 + j * 3) % 5 * 0.1}]"
                                         for j in range(n)) + "]" for i in range(n)) + "]"


def test_large_nets_are_refused_by_estimate():
    _timed_error(scene_text(f'[[surface]]\ntype = "bspline"\ncontrol_points = {_net(100)}'),
                 "a 100 x 100 net of degree 3 x 3", "split it into several surfaces")
    big = [[[0.0, 0.0, 0.0]] * 2] * 200_000  # (built as a value: the TOML text would be slow)
    from raytrace.errors import SceneError
    from raytrace.scene import parse_patches
    from raytrace.scene.reader import Context, Table
    table = Table(Context("s.toml", ""), {"control_points": big}, ("surface", 0),
                  ("control_points",))
    with pytest.raises(SceneError, match="about 1200000 numbers"):
        parse_patches._grid_cp(table)


def test_scene_file_size_is_limited(capsys, tmp_path):
    scene = tmp_path / "big.toml"
    scene.write_text("# " + "x" * (5 << 20) + "\n")
    code, _, err = cli(capsys, "info", scene)
    one_line_error(code, err, "larger than 4 MiB")


def test_line_numbers_of_arrays_written_on_one_line_and_over_many():
    """The scanner skips an array that closes on its own line whole (a 100,000-row coefficient
    table took 20 s to refuse, element by element): each element's line is then the array's,
    found through its enclosing path; brackets in strings and comments still nest nothing."""
    from raytrace.errors import SceneError
    from raytrace.scene.parse import parse_scene_text
    from raytrace.scene.toml_lines import key_lines, line_of

    text = ('a = [[1, 2], [3, 4]]\n'
            'b = [\n  [5, 6],  # ] not a bracket\n  [7, "]", [8]],\n]\n'
            'c = { d = [[9]], e = "[" }\n'
            '[[surface]]\ncontrol_points = [[[0, 0, 0], [1, 0, 0]],\n  [[0, 1, 0], [1, 1, 0]]]\n')
    lines = key_lines(text)
    expected = {("a", 1, 0): 1, ("b", 0, 1): 3, ("b", 1, 1): 4, ("b", 1, 2, 0): 4, ("c", "d", 0): 6,
                ("c", "e"): 6, ("surface", 0, "control_points", 0, 1, 2): 8,
                ("surface", 0, "control_points", 1, 0): 9}
    assert {p: line_of(lines, p) for p in expected} == expected
    assert ("a", 1) not in lines  # (skipped whole)
    rows = "coefficients = [\n" + "".join(f"  [1, {k % 40}, 0, 0],\n" for k in range(20000))
    text = scene_text("[[surface]]\n" + rows + "  [1, 41, 0, 0],\n]\n")
    with pytest.raises(SceneError, match=r":200[0-9]{2}: surface\[0\]\.coefficients\[20000\]"):
        parse_scene_text(text, "rows.toml")


# -- magnitudes double precision cannot trace ------------------------------------------------------

_NET = ("[[[0,0,0],[1,0,0],[2,0,0],[3,0,0]],[[0,1,0],[1,1,{z}],[2,1,0],[3,1,0]],"
        "[[0,2,0],[1,2,0],[2,2,0],[3,2,0]],[[0,3,0],[1,3,0],[2,3,0],[3,3,0]]]")


@pytest.mark.parametrize("kind, z", [("nurbs", "1e10"), ("nurbs", "1e308"), ("bezier", "1e308"),
                                     ("bezier", "-1e300")])
def test_huge_patch_coordinates_are_refused_before_any_numerics(kind, z):
    _timed_error(scene_text(f'[[surface]]\ntype = "{kind}"\ncontrol_points = '
                            + _NET.format(z=z)), "surface[0]", "rescale the scene")


def test_a_far_camera_gets_the_right_message():
    _timed_error(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"',
                            camera="position = [0.0, -1e300, 0.0]"),
                 "camera.position", "rescale the scene")


def test_intersect_with_tiny_and_huge_directions():
    import raytrace
    from raytrace import api
    arrays = api.prepare(os.path.join(SCENES, "torus.toml"))
    ref = raytrace.intersect(arrays, [0, -10, 0.1], [0, 1, 0])
    assert ref.surface[0] == 0
    for k in (1e-200, 1e200):
        hits = raytrace.intersect(arrays, [0, -10, 0.1], [0, k, 0])
        assert hits.surface[0] == 0 and hits.roots[0] == ref.roots[0]
        assert hits.t[0] * k == pytest.approx(ref.t[0], rel=1e-12)
    with pytest.raises(ValueError, match="underflows"):
        raytrace.intersect(arrays, [0, -10, 0.1], [0, 5e-324, 0])


# -- the compile notice and the compile time count real compilations only ------------------------

def test_compile_watch_counts_compiles_not_slow_work(capsys):
    import time

    import numba

    from raytrace.jit import CompileWatch
    with CompileWatch(True, after=0.05) as watch:
        time.sleep(0.3)  # slow work (a slow first block of rows, a cache load): no notice
    assert watch.seconds == 0.0 and capsys.readouterr().err == ""

    def body(x):
        return x * 2.0 + 1.0
    fresh = numba.njit(body)  # (not cached: a real compilation)
    with CompileWatch(True, after=0.0) as watch:
        time.sleep(0.05)
        assert fresh(1.0) == 3.0
    time.sleep(0.1)
    assert watch.seconds > 0.0
    assert capsys.readouterr().err.count("compiling the render kernels") == 1
    with CompileWatch(False) as quiet:
        assert numba.njit(body)(2.0) == 5.0
    assert quiet.seconds > 0.0 and capsys.readouterr().err == ""


def test_compare_refuses_a_header_claiming_a_huge_image(capsys, tmp_path, images):
    import struct
    a, _ = images
    data = bytearray(a.read_bytes())
    key = b"dataWindow\0box2i\0" + struct.pack("<i", 16)
    at = data.index(key) + len(key)
    data[at:at + 16] = struct.pack("<4i", 0, 0, 99_999, 99_999)  # 10^10 pixels, 56 KB file
    huge = tmp_path / "huge.exr"
    huge.write_bytes(bytes(data))
    code, _, err = cli(capsys, "compare", a, huge)
    one_line_error(code, err, "huge.exr")


def test_trim_polygons_round_and_long():
    import math

    from raytrace.scene.parse import parse_scene_text
    net = "[[[0,0,0],[1,0,0]],[[0,1,0],[1,1,0]]]"

    def loop(n):
        return ", ".join(f"[{0.5 + 0.3 * math.cos(2 * math.pi * k / n)!r}, "
                         f"{0.5 + 0.3 * math.sin(2 * math.pi * k / n)!r}]" for k in range(n))
    # a round hole of 100 points: its straight edges were once sampled 64 times each, and
    # rounding between collinear samples read as "the trim loop crosses itself"
    text = scene_text(f'[[surface]]\ntype = "bezier"\ncontrol_points = {net}\n'
                      f'trim = {{ holes = [{{ type = "polygon", points = [{loop(100)}] }}] }}')
    assert len(parse_scene_text(text).surfaces[0].loops) == 2
    _timed_error(scene_text(f'[[surface]]\ntype = "bezier"\ncontrol_points = {net}\ntrim = '
                            f'{{ holes = [{{ type = "polygon", points = [{loop(3000)}] }}] }}'),
                 "trim.holes[0]", "3000 points is too long", seconds=1.0)


# -- Ctrl-C is answered within a second in the slow stages -----------------------------------------

@pytest.mark.parametrize("stage", ["toml", "nurbs"])
def test_sigint_during_loading_is_answered_quickly(capsys, tmp_path, stage):
    import signal
    import threading
    import time
    if stage == "toml":  # tomllib on 3 MiB of numbers: several seconds of pure Python
        rows = ", ".join("[1.5, 2, 0, 0]" for _ in range(200_000))
        text = scene_text(f"[[surface]]\ncoefficients = [{rows}]")
    else:  # Boehm insertion on three 80 x 80 nets, each within its limit
        text = scene_text(3 * f'[[surface]]\ntype = "bspline"\ncontrol_points = {_net(80)}\n')
    scene = tmp_path / "slow.toml"
    scene.write_text(text)
    sent, running = [], threading.Event()

    def interrupt():
        if running.is_set():  # (never into the test itself, had the work been quicker)
            sent.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)
    timer = threading.Timer(0.4, interrupt)
    running.set()
    timer.start()
    try:
        code, _, err = cli(capsys, "info", scene)
    finally:
        running.clear()
        timer.cancel()
    assert sent and code == 130 and "interrupted" in err
    assert time.perf_counter() - sent[0] < 1.0


# -- messages and documentation that matched nothing ----------------------------------------------

@pytest.mark.parametrize("argv", [["render"], ["render", "s.toml", "--width", "0"],
                                  ["compare", "a.exr"], ["bogus"], [],
                                  ["render", "s.toml", "--max-memory", "lots"]])
def test_argparse_errors_are_one_line(capsys, argv):
    code, out, err = cli(capsys, *argv)
    one_line_error(code, err, "error:", "--help")
    assert out == ""


def test_readme_synopsis_matches_the_program_defaults():
    import re

    from raytrace import config
    from raytrace.cli import build_parser
    readme = open(os.path.join(os.path.dirname(SCENES), "README.md")).read()
    subs = build_parser()._subparsers._group_actions[0].choices
    defaults = {(cmd, a.option_strings[-1]): a.default for cmd, p in subs.items()
                for a in p._actions if a.option_strings}
    assert f"--max-memory {config.DEFAULT_MAX_IMAGE_BYTES // 2**30}G" in readme
    for cmd, flag in (("compare", "--fail"), ("compare", "--failpercent"),
                      ("compare", "--hardfail"), ("gallery", "--width"),
                      ("gallery", "--height"), ("gallery", "--samples"),
                      ("gallery", "--out")):
        shown = re.search(rf"raytrace {cmd} [^\n]*\n?[^\n]*{flag}\s+([\w./]+)", readme)
        short = "-o" if flag == "--out" else flag
        shown = shown or re.search(rf"raytrace {cmd} [^\n]*\[{short} ([\w./]+)", readme)
        assert shown, (cmd, flag)
        value = defaults[(cmd, flag)]
        assert shown.group(1) == (f"{value:g}" if isinstance(value, float) else str(value)), \
            (cmd, flag, shown.group(1), value)


def test_camera_close_to_its_target_is_not_degenerate():
    from raytrace.scene.build import build_scene
    from raytrace.scene.parse import parse_scene_text
    scene = parse_scene_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"',
                                        camera="position = [0.0, -1e-300, 0.0]"))
    assert np.all(np.isfinite(build_scene(scene, 8, 6, 1).camera))


def test_an_overlong_output_name_is_refused_before_rendering(capsys, tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"'))
    code, _, err = cli(capsys, "render", scene, "-o", tmp_path / ("a" * 240 + ".exr"))
    one_line_error(code, err, "too long")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_compare_a_shifted_copy_fails(capsys, tmp_path, images):
    a, _ = images
    buf = oiio.ImageBuf(str(a))
    spec = oiio.ImageSpec(buf.spec())
    spec.x, spec.y = 5, 0
    shifted = tmp_path / "shifted.exr"
    out = oiio.ImageOutput.create(str(shifted))
    assert out.open(str(shifted), spec) and out.write_image(buf.get_pixels(oiio.FLOAT))
    assert out.close()
    code, text, _ = cli(capsys, "compare", a, shifted)
    assert code == 1 and "data windows differ" in text


# -- found by the audit of 2026-12-22 ----------------------------------------------------------

@pytest.mark.parametrize("equation, t", [("1e400*x", 2.0), ("-1e400*(x - 1/3)", 7 / 3),
                                         ("x*" + "*".join(["1.5"] * 2000), 2.0)])
def test_a_coefficient_beyond_double_range_is_traced(equation, t):
    """A surface whose content (the gcd of its coefficients) is beyond double range: its
    sign was taken with float(content) (OverflowError, a traceback on `info` and `render`)."""
    import raytrace
    scene = raytrace.Scene.from_toml(f'[[surface]]\nequation = "{equation}"\n')
    hits = raytrace.intersect(scene, [-2.0, 0.1, 0.0], [1.0, 0.0, 0.0])
    assert hits.surface[0] == 0 and hits.t[0] == pytest.approx(t, rel=1e-12)


def test_a_tiny_up_vector_gets_the_default_light(capsys, tmp_path):
    """up = [0, 0, 1e-300] is valid (not zero, not parallel to the view); the default light
    over the camera's shoulder divided by sqrt(sum of squares), which underflowed to 0."""
    scene = tmp_path / "s.toml"
    scene.write_text('[camera]\nposition = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1e-300]\n'
                     '[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\n')  # (no [[light]])
    code, _, err = cli(capsys, "info", scene)
    assert code == 0, err
    from raytrace.scene.parse import load_scene
    light = load_scene(str(scene)).lights[0]
    assert light.position == pytest.approx((0.0, -10.0, 5.0))


# Reference t values are the exact roots, by hand (no tracer code): the ray lies in a plane
# y = y0 on which the extra terms vanish exactly, so f along it is the one-variable factor.

def _first_hit(equation: str, origin, direction):
    import raytrace
    scene = raytrace.Scene.from_toml(f'[[surface]]\nequation = "{equation}"\n')
    return raytrace.intersect(scene, [origin], [direction])


def test_a_tangent_ray_is_not_lost_unflagged():
    """The ray touches the surface at x = 333/25000 (a double root of f along it, which the
    rounded composition turns into a complex pair): the Sturm sequence found no root on a
    piece the Bernstein screen could not clear, and the ray was a certain miss. Now such a
    piece goes to the certifier, which cannot prove it empty, and the ray is re-solved."""
    hits = _first_hit("(300*x + 3257)*(25000*x - 333)^2*(x^2 + 4820*x + 3058100)^2"
                      " - 1500000000000*(y + 1/4)*x^4*y^2", [-5.237, -0.25, 0.25], [3.5, 0, 0])
    assert hits.surface[0] == 0
    assert hits.t[0] == pytest.approx((333 / 25000 + 5.237) / 3.5, rel=1e-12)


def test_the_polish_never_moves_a_hit_behind_the_origin():
    """f is the tiny one-variable factor (coefficients near 1e-60) plus O(1) terms that vanish
    on the ray's plane y = 3/2 only: the composition is cancellation noise, a root was found at
    the start of a doubtful piece and Newton moved it to t = -2e-8, before tmin = 0, which also
    hid the piece's doubt. The first real root is at x = (6600 - sqrt(2e9)) / 20000."""
    hits = _first_hit("1/18984375000000000000000000000000000000000000000000000000000000000000000"
                      "000000000*(75x + 767)*(20x + 121)*(10000x^2 - 6600x - 48911)*(x + 10040)^2"
                      "*(1125000x^3 - 10057500x^2 + 29971350x - 29896541)^2"
                      " + (y - 3/2)*(4x^9y^2 + 3x^8z - 2x^2y^2z^7)",
                      [-4.501, 1.5, 0.375], [0.125, 0.0, 0.5])
    x = (6600 - 2e9 ** 0.5) / 20000
    assert hits.t[0] > 0
    assert hits.t[0] == pytest.approx((x + 4.501) / 0.125, rel=1e-12)


def test_info_on_a_thousand_copies_of_one_patch_is_bounded(capsys, tmp_path):
    """1,000 copies of one bilinear patch (a 10 KB file): `info` paired every copy's edges
    with every other's, 2 million joints measured in one stack (23 GB, killed by the kernel;
    200 copies: 2.9 GB and 30 s). Now the shared-edge search is sized first and the
    continuity line says why it was not measured."""
    import tracemalloc
    scene = tmp_path / "s.toml"
    scene.write_text('[[surface]]\ntype = "bezier_mesh"\nvertices = [[0, 0, 0], [1, 0, 0], '
                     '[0, 1, 0], [1, 1, 1]]\ndegree = [1, 1]\npatches = ['
                     + ", ".join(["[0, 1, 2, 3]"] * 1000) + "]\n")
    tracemalloc.start()
    try:
        code, out, err = cli(capsys, "info", scene)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert code == 0, err
    assert "continuity: not measured" in out and "duplicated patches" in out
    assert peak < 300 * 2**20


def test_intersect_refuses_what_it_would_answer_wrongly():
    """An origin at 1e20 (a unit sphere is thinner than the spacing of t's doubles there), a
    NaN tmin or tmax, complex arrays: each was a silent miss or a dropped imaginary part."""
    import raytrace
    scene = raytrace.Scene.from_toml('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\n')
    hit = raytrace.intersect(scene, [0, -1e12, 0], [0, 1, 0])  # (the scene's own limit)
    assert hit.t[0] == 1e12 - 1
    with pytest.raises(ValueError, match="rescale"):
        raytrace.intersect(scene, [0, -1e20, 0], [0, 1, 0])
    with pytest.raises(ValueError, match="NaN"):
        raytrace.intersect(scene, [0, -5, 0], [0, 1, 0], tmin=np.nan)
    with pytest.raises(ValueError, match="NaN"):
        raytrace.intersect(scene, [[0, -5, 0]] * 2, [0, 1, 0], tmax=np.array([9.0, np.nan]))
    with pytest.raises(ValueError, match="real"):
        raytrace.intersect(scene, np.array([0, -5, 0], dtype=complex), [0, 1, 0])


def test_a_small_memory_limit_is_printed_in_its_own_unit(capsys, tmp_path):
    """--max-memory 1k: the refusal read "needs 0.0 MiB of buffers, more than the limit of
    0.0 MiB" (both sizes rounded away)."""
    scene = tmp_path / "s.toml"
    scene.write_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"'))
    code, _, err = cli(capsys, "render", scene, "-o", tmp_path / "o.exr", "--max-memory", "1k")
    one_line_error(code, err, "1.0 KiB", "--max-memory")
    assert "0.0 MiB" not in err and sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
