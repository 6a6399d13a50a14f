"""The real command line: bad input gets one clear line and exit 2, never a traceback and
never an output file; good input renders, describes and compares."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import ROOT, SCENES

GOOD = open(os.path.join(SCENES, "figure_1.toml")).read()


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "raytrace", *args], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, "PYTHONPATH": ROOT},
                          timeout=600)


def variant(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


BAD_SCENES = {
    "toml syntax": (variant("fov      = 40.0", "fov = = 40"), ":9:", "TOML syntax error"),
    "unknown key": (variant("fov      = 40.0", "fvo = 40.0"), ":9: camera.fvo",
                    "did you mean 'fov'"),
    "unknown surface key": (variant("color = [0.8, 0.5, 0.2]", "colour = [0.8, 0.5, 0.2]"),
                            "surface[0].colour", "did you mean 'color'"),
    "wrong type": (variant("fov      = 40.0", 'fov = "wide"'), "camera.fov",
                   "must be a number"),
    "wrong length": (variant("position = [6.0, -9.0, 5.0]", "position = [6.0, -9.0]"),
                     ":6: camera.position", "list of 3 numbers"),
    "nan": (variant("fov      = 40.0", "fov = nan"), "camera.fov", "finite"),
    "tiny fov": (variant("fov      = 40.0", "fov = 1e-300"), ":9: camera.fov", "too narrow"),
    "infinite": (variant("intensity = 1.0", "intensity = inf"), "light[0].intensity", "finite"),
    "bad equation": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"(x + 3)*(x^2 + y^2 +) "'),
                     ":24: surface[0].equation", "column 21"),
    "code in equation": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"__import__(\'os\')"'),
                         "surface[0].equation", "unknown name"),
    "zero polynomial": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"x - x"'),
                        "surface[0].equation", "zero polynomial"),
    "degree too high": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"x^41 + 1"'),
                        "surface[0].equation", "exceeds the supported maximum"),
    "huge exponent": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"(x + y)^100000"'),
                      "surface[0].equation", "exceeds the supported maximum"),
    "exponent beyond any degree": (variant('"(x + 3)*(x^2 + y^2 + z^2 - 1)"', '"x^99999999999"'),
                                   "surface[0].equation", "exponent 99999999999 is far beyond"),
    "up parallel": (variant("up       = [0.0, 0.0, 1.0]", "up = [7.0, -9.0, 5.0]"),
                    "camera.up", "parallel"),
    "width zero": (variant("width = 320", "width = 0"), "image.width", "between 1"),
    "width negative": (variant("width = 320", "width = -5"), "image.width", "between 1"),
    "image too big": (variant("width = 320\nheight = 240", "width = 1000000\nheight = 1000000"),
                      "image.width", "GiB"),
    "samples zero": (variant("samples = 4 ", "samples = 0 "), "image.samples", "between 1"),
    "no surface": (GOOD[:GOOD.index("[[surface]]")], "", "no [[surface]]"),
    "empty box": (variant("[[-4, -4, -4], [4, 4, 4]]", "[[4, -4, -4], [-4, 4, 4]]"),
                  "surface[0].clip.box", "is empty"),
}


def check_clean_failure(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene(tmp_path, case):
    text, where, what = BAD_SCENES[case]
    scene = tmp_path / "bad.toml"
    scene.write_text(text)
    out = tmp_path / "out.exr"
    out.write_bytes(b"previous render")
    proc = run("render", str(scene), "-o", str(out), "--preview", str(tmp_path / "p.png"))
    # "file:line: field" when the case names the line, else the file and the field
    needles = [f"{scene}{where}"] if where.startswith(":") else [str(scene), where]
    check_clean_failure(proc, *needles, what)
    assert out.read_bytes() == b"previous render"
    assert not (tmp_path / "p.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "out.exr"]


def test_missing_scene_file(tmp_path):
    proc = run("render", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "o.exr"))
    check_clean_failure(proc, "nope.toml", "no such scene file")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("target", ["missing/out.exr", "folder"])
def test_bad_output_path(tmp_path, target):
    (tmp_path / "folder").mkdir()
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    proc = run("render", str(scene), "-o", str(tmp_path / target), "--width", "8",
               "--height", "6")
    check_clean_failure(proc, "folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "s.toml"]
    assert not list((tmp_path / "folder").iterdir())


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_output_folder_that_refuses_new_files(tmp_path):
    # /proc passes every permission check for root, yet makes no files: refused before the
    # render with a reason (it read "the folder has vanished" after rendering)
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    proc = run("render", str(scene), "-o", "/proc/out.exr", "--width", "8", "--height", "6")
    # (as root: "cannot create files in the folder /proc: ..."; others fail the access check)
    check_clean_failure(proc, "/proc/out.exr", "the folder /proc")
    # the probe file is gone again where files can be made
    proc = run("render", str(scene), "-o", str(tmp_path / "out.exr"), "--width", "8",
               "--height", "6", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr", "s.toml"]


def test_bad_flags(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(GOOD)
    proc = run("render", str(scene), "--width", "0")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--width" in proc.stderr


def test_render_info_compare(tmp_path):
    scene = os.path.join(SCENES, "figure_1.toml")
    out, png = tmp_path / "c.exr", tmp_path / "c.png"
    proc = run("render", scene, "-o", str(out), "--preview", str(png), "--width", "40",
               "--height", "30", "--samples", "1")
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and png.exists()
    assert [p.name for p in tmp_path.iterdir() if "partial" in p.name] == []
    import OpenImageIO as oiio
    spec = oiio.ImageInput.open(str(out)).spec()
    assert (spec.width, spec.height) == (40, 30)
    assert "diag.roots" in spec.channelnames and "N.X" in spec.channelnames
    assert spec.get_string_attribute("compression") == "zip"
    assert spec.get_string_attribute("raytrace:version")
    assert spec.getattribute("raytrace:render_seconds") is not None

    info = run("info", scene)
    assert info.returncode == 0, info.stderr
    assert "degree 3, 8 terms" in info.stdout
    assert "(x + 3) * (x^2 + y^2 + z^2 - 1)" in info.stdout

    same = run("compare", str(out), str(out))
    assert same.returncode == 0 and same.stdout.startswith("PASS")
    other = tmp_path / "d.exr"
    assert run("render", scene, "-o", str(other), "--width", "40", "--height", "30",
               "--samples", "1", "--quiet").returncode == 0
    moved = os.path.join(SCENES, "figure_3a.toml")
    assert run("render", moved, "-o", str(other), "--width", "40", "--height", "30",
               "--quiet").returncode == 0
    diff = run("compare", str(out), str(other), "--diff", str(tmp_path / "diff.exr"))
    assert diff.returncode == 1 and diff.stdout.startswith("FAIL")
    assert (tmp_path / "diff.exr").exists()


def test_help_teaches():
    proc = run("render", "--help")
    assert proc.returncode == 0
    assert "--preview" in proc.stdout and "example" in proc.stdout


def test_pixel_debug(tmp_path):
    scene = os.path.join(SCENES, "figure_1.toml")
    proc = run("render", scene, "--pixel", "160,120", "--width", "320", "--height", "240")
    assert proc.returncode == 0, proc.stderr
    assert "hit surface[0]" in proc.stdout


def test_progress_bar_only_on_a_terminal(tmp_path, monkeypatch):
    import io

    import raytrace
    from raytrace.tracer import pipeline

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    scene = os.path.join(SCENES, "torus.toml")
    arrays = raytrace.prepare(scene, 64, 48, 1)
    for stream, expect in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        pipeline.render_arrays(arrays, progress=True)
        assert ("/48 [" in stream.getvalue()) == expect, stream.getvalue()  # tqdm: 0/48 [...]
    piped = run("render", scene, "-o", str(tmp_path / "u.exr"), "--width", "64", "--height",
                "48", "--samples", "1")
    assert piped.returncode == 0 and "row" not in piped.stderr and "wrote" in piped.stderr
    quiet = run("render", scene, "-o", str(tmp_path / "v.exr"), "--width", "64", "--height",
                "48", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_half_flag_stores_colour_as_half_and_depth_as_float(tmp_path):
    import OpenImageIO as oiio
    scene = os.path.join(SCENES, "torus.toml")
    for flag, expect in (([], "float"), (["--half"], "half"), (["--float"], "float")):
        out = tmp_path / f"f{len(flag)}.exr"
        assert run("render", scene, "-o", str(out), "--width", "16", "--height", "12",
                   "--quiet", *flag).returncode == 0
        spec = oiio.ImageInput.open(str(out)).spec()
        formats = {n: str(spec.channelformat(i)) for i, n in enumerate(spec.channelnames)}
        assert formats["R"] == expect and formats["Z"] == "float"


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_interrupted_render_leaves_previous_file(tmp_path, signame):
    """The signal comes once the progress bar (on a pseudo-terminal) shows rendered rows."""
    import fcntl
    import pty
    import select
    import signal
    import struct
    import termios
    import time
    out = tmp_path / "out.exr"
    out.write_bytes(b"previous render")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # tqdm's width
    # SIGINT is ignored in children of non-interactive shells (CI); Ctrl-C's default is wanted
    proc = subprocess.Popen([sys.executable, "-m", "raytrace", "render",
                             os.path.join(SCENES, "degree20.toml"), "-o", str(out), "--width",
                             "1280", "--height", "960"],
                            stderr=slave, stdout=subprocess.DEVNULL, cwd=ROOT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(slave)
    text = ""

    def read(seconds):
        nonlocal text
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ready, _, _ = select.select([master], [], [], 0.1)
            if ready:
                try:
                    chunk = os.read(master, 4096).decode(errors="replace")
                except OSError:  # the child closed the terminal
                    return
                if not chunk:
                    return
                text += chunk
            if proc.poll() is not None and not ready:
                return
            if "row" in text and "/960 [" in text and " 0/960" not in text.split("\r")[-1]:
                return

    read(300)  # (a cold cache compiles first)
    assert "/960 [" in text, text
    proc.send_signal(getattr(signal, signame))
    proc.wait(timeout=120)
    read(2)
    os.close(master)
    assert proc.returncode == 130, text
    assert "Traceback" not in text and "interrupted" in text
    assert out.read_bytes() == b"previous render"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr"]


class TileFailure(RuntimeError):
    pass


@pytest.mark.parametrize("scene, target", [
    ("torus", "raytrace.tracer.kernels.render_rows"),
    ("showcase", "raytrace.tracer.patch_walk.PatchTracer.query"),
])
def test_exception_in_a_tile_leaves_previous_file(tmp_path, monkeypatch, scene, target):
    """A bug that raises midway through the image (the third block of rows, or a patch walk
    on a worker thread) must not leave a partial EXR or touch the existing one."""
    import importlib

    from raytrace import cli
    module_name, _, attr = target.rpartition(".")
    try:
        owner = importlib.import_module(module_name)
    except ModuleNotFoundError:  # a method: module.Class.method
        module_name, _, cls = module_name.rpartition(".")
        owner = getattr(importlib.import_module(module_name), cls)
    original = getattr(owner, attr)
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise TileFailure("injected failure in a tile")
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, attr, failing)
    out = tmp_path / "out.exr"
    preview = tmp_path / "out.png"
    out.write_bytes(b"previous render")
    with pytest.raises(TileFailure):
        cli.main(["render", os.path.join(SCENES, f"{scene}.toml"), "-o", str(out),
                  "--preview", str(preview), "--width", "64", "--height", "48", "--quiet"])
    assert len(calls) >= 3  # (bands already running on other threads finish)
    assert out.read_bytes() == b"previous render"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr"]


def test_gallery_renders_every_scene_given_and_writes_the_page(tmp_path):
    from raytrace.cli import main

    scenes = [os.path.join(SCENES, n) for n in ("torus.toml", "figure_2b.toml")]
    assert main(["gallery", *scenes, "-o", str(tmp_path), "--width", "40", "--height", "30",
                 "--samples", "1"]) == 0
    page = (tmp_path / "README.md").read_text()
    assert "| `torus` | ![torus](torus.png) |" in page and "Figure 2b" in page
    assert (tmp_path / "torus.png").stat().st_size > 0
    assert (tmp_path / "figure_2b.png").stat().st_size > 0


def test_gallery_groups_rows_by_seed_and_section(tmp_path):
    """With --sections the page has one heading per seed and section, in the file's order,
    each caption starting with where in the seed; unlisted scenes come last; re-rendering
    one scene keeps the others' captions without doubling their prefix."""
    from raytrace.cli import main

    sections = tmp_path / "sections.toml"
    sections.write_text('[[group]]\nseed = "Seed 000"\nsection = "Figures"\n[group.scenes]\n'
                        'figure_2b = "Figure 2b: the half-space"\nfigure_2a = "Figure 2a"\n')
    out = tmp_path / "gal"
    scenes = [os.path.join(SCENES, f"{n}.toml") for n in ("torus", "figure_2a", "figure_2b")]
    small = ["--width", "24", "--height", "18", "--samples", "1", "--sections", str(sections)]
    assert main(["gallery", *scenes, "-o", str(out), *small]) == 0
    page = (out / "README.md").read_text()
    heads = [line for line in page.splitlines() if line.startswith("#")]
    assert heads == ["# Gallery", "## Seed 000", "### Figures", "## Other scenes"]
    rows = [line for line in page.splitlines() if line.startswith("| `")]
    assert [r.split("`")[1] for r in rows] == ["figure_2b", "figure_2a", "torus"]
    assert rows[0].startswith("| `figure_2b` | ![figure_2b](figure_2b.png) | **Figure 2b: the "
                              "half-space.** Sederberg (seed 000), Figure 2b")
    assert "| `torus` | ![torus](torus.png) | A torus" in rows[2]
    assert main(["gallery", scenes[1], "-o", str(out), *small]) == 0
    assert (out / "README.md").read_text() == page


def test_compile_notice_only_when_compiling_is_slow(capsys):
    """The notice comes when what it watches outlasts its delay (a compilation), not for a
    cache load, and never after it was stopped."""
    import time

    from raytrace.jit import CompileNotice
    slow = CompileNotice(True, after=0.05)
    slow.start()
    time.sleep(0.5)
    slow.stop()
    assert "compiling the render kernels" in capsys.readouterr().err
    for enabled in (True, False):
        fast = CompileNotice(enabled, after=0.2)
        fast.start()
        fast.stop()
    time.sleep(0.4)
    assert capsys.readouterr().err == ""


def test_help_examples_run_in_order_on_a_fresh_checkout(capsys):
    """`raytrace --help` ends with examples a newcomer copies one after the other: each file
    one reads is in the checkout or written by an earlier line (`compare new.exr` named a file
    no example wrote), and the golden it compares with has the size it was rendered at."""
    from raytrace.cli import build_parser

    lines = [line.split() for line in build_parser().format_help().splitlines()
             if line.strip().startswith("raytrace ")]
    assert len(lines) >= 5
    written = set()
    for argv in lines:
        command, args = argv[1], argv[2:]
        outputs = {args[k + 1] for k, a in enumerate(args)
                   if a in ("-o", "--preview", "--diff", "--video")}
        inputs = [a for k, a in enumerate(args) if not a.startswith("-")
                  and a not in outputs and not (k and args[k - 1].startswith("--"))]
        for name in inputs:
            assert name in written or os.path.exists(os.path.join(ROOT, name)), (argv, name)
        if command == "compare":
            from raytrace.io.exr import read_exr
            render = next(a for a in lines if a[1] == "render" and inputs[0] in a)
            golden, _ = read_exr(os.path.join(ROOT, inputs[1]))
            size = (int(render[render.index("--height") + 1]),
                    int(render[render.index("--width") + 1]))
            assert golden["R"].shape == size, (render, golden["R"].shape)
        written |= outputs
