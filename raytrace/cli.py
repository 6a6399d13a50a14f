"""Command line: ``raytrace render | info | compare``. Argument handling only; the work is
done by the Python API. User errors print one line and exit 2, never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import textwrap
import threading

from . import config
from .version import __version__

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other user error
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _frame_count(text: str) -> int:
    from .scene.parameters import MAX_FRAMES
    value = _positive_int(text)
    if value > MAX_FRAMES:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_FRAMES} (as [animation] "
                                         f"frames), not {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, not {text!r}")
    return value


def _memory(text: str) -> int:
    units = {"k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}
    t = text.strip().lower().removesuffix("ib").removesuffix("b")
    scale = units.get(t[-1:], 1)
    number = t[:-1] if t[-1:] in units else t
    try:
        value = float(number) * scale
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size such as 16G, not {text!r}") from None
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive size, not {text!r}")
    return int(value)


def _pixel(text: str) -> tuple[int, int]:
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y such as 80,60, not {text!r}") from None
    return x, y


def _assignment(text: str):
    from .scene.parameters import parse_assignment
    try:
        return parse_assignment(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _dask_spec(text: str) -> str:
    if not (text == "local" or text.startswith("local:") or "://" in text or ":" in text):
        raise argparse.ArgumentTypeError(f"expected a scheduler address such as "
                                         f"tcp://host:8786 or local:N, not {text!r}")
    return text


def _add_motion_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", type=_assignment, action="append", default=[], metavar="NAME=VALUE",
                   help="give a scene parameter a value, e.g. --set t=0.25 or --set t=1/3 "
                        "(exact; repeatable)")
    p.add_argument("--dask", type=_dask_spec, metavar="SCHEDULER",
                   help="render on a Dask cluster: tcp://host:8786, or local:N for N local "
                        "worker processes (needs raytrace[dask]); same bytes as a local render")


def build_parser() -> argparse.ArgumentParser:
    fmt = argparse.RawDescriptionHelpFormatter
    parser = _Parser(
        prog="raytrace", formatter_class=fmt,
        description=textwrap.dedent("""\
            Exact ray tracing of algebraic surfaces f(x, y, z) = 0 of any degree, and of
            parametric patches (Bezier, B-spline, NURBS, trimmed, CAD files).

            Each ray is reduced to a polynomial in t and its real roots are isolated with
            Sturm sequences, so singular points, tangent rays and reducible surfaces come
            out right; patches are hit by a certified subdivision and Newton's method on
            the true surface. Scenes are TOML files; see the README for every key."""),
        epilog=textwrap.dedent("""\
            examples:
              raytrace render scenes/figure_1.toml -o cubic.exr --preview cubic.png
              raytrace render scenes/torus.toml --width 160 --height 120 -o new.exr
              raytrace info scenes/kummer.toml
              raytrace compare new.exr golden_images/torus.exr --diff diff.exr
              raytrace animate scenes/motion_constant.toml -o out/f.%04d.exr --video c.gif
              raytrace view scenes/teapot.toml"""))
    parser.add_argument("--version", action="version", version=f"raytrace {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)

    r = sub.add_parser(
        "render", help="render a scene file to a multi-channel EXR", formatter_class=fmt,
        description=textwrap.dedent("""\
            Render SCENE to an EXR with channels R G B A (A = coverage), Z (ray distance,
            inf on a miss), N.X N.Y N.Z (unit normal towards f > 0), P.X P.Y P.Z (hit point),
            id.surface (-1 on a miss) and diag.roots (real roots on the pixel-centre ray).
            The file is written to a temporary name and renamed, so a failed render never
            leaves a partial file or destroys an existing one."""),
        epilog="example:\n  raytrace render scenes/torus.toml -o torus.exr --preview torus.png")
    r.add_argument("scene", help="TOML scene file")
    r.add_argument("-o", "--output", metavar="OUT.exr",
                   help="EXR to write (default: the scene's name with .exr, in the current "
                        "folder)")
    r.add_argument("--width", type=_positive_int, help="override [image] width (pixels)")
    r.add_argument("--height", type=_positive_int, help="override [image] height (pixels)")
    r.add_argument("--samples", type=_positive_int, help="override [image] samples per pixel")
    r.add_argument("--threads", type=_positive_int,
                   help="worker threads (default: all cores); the image does not depend on it")
    r.add_argument("--preview", metavar="PNG", help="also write an 8-bit sRGB PNG preview")
    r.add_argument("--half", action="store_true",
                   help="store colour, coverage and normals as half floats (a file about half "
                        "the size; default: every channel 32-bit float)")
    r.add_argument("--float", action="store_true", help=argparse.SUPPRESS)  # the old default
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary line")
    r.add_argument("--max-memory", type=_memory, default=config.DEFAULT_MAX_IMAGE_BYTES,
                   metavar="SIZE", help="refuse images whose buffers exceed SIZE (default "
                        f"{config.DEFAULT_MAX_IMAGE_BYTES // 2**30}G)")
    r.add_argument("--stream", action="store_true",
                   help="write the EXR band by band as the bands are rendered, never holding "
                        "the whole image (chosen by itself when the image's buffers exceed "
                        "--max-memory); its header then holds no timings")
    r.add_argument("--pixel", type=_pixel, metavar="X,Y",
                   help="debug: trace only pixel X,Y (column, row from the top) and print "
                        "what its centre ray hits; writes no file")
    _add_motion_arguments(r)

    a = sub.add_parser(
        "animate", help="render a sequence of frames as the scene's parameters move",
        formatter_class=fmt,
        description=textwrap.dedent("""\
            Render frames of SCENE, its ranged parameters (t = { from = a, to = b }) spread
            over the frames (exactly: frame k has t = a + (b - a) k / (N - 1), or eased by
            [animation] easing = "smooth"); [animation] orbit = { center = [...] } turns the
            camera. Each frame is written atomically; a frame already on disk with the same
            settings is skipped, so an interrupted animation resumes where it stopped."""),
        epilog="example:\n  raytrace animate scenes/motion_constant.toml --frames 48 "
               "-o out/frame.%04d.exr --video out.gif")
    a.add_argument("scene", help="TOML scene file")
    a.add_argument("-o", "--output", required=True, metavar="PATTERN.exr",
                   help="frame files with a frame-number field, e.g. out/frame.%%04d.exr")
    a.add_argument("--frames", type=_frame_count,
                   help="number of frames (default: [animation] frames)")
    a.add_argument("--video", metavar="OUT.mp4|OUT.gif",
                   help="also encode the frames (needs raytrace[video]: imageio, "
                        "imageio-ffmpeg)")
    a.add_argument("--fps", type=_positive_int, default=24, help="video frame rate (24)")
    a.add_argument("--width", type=_positive_int, help="override [image] width (pixels)")
    a.add_argument("--height", type=_positive_int, help="override [image] height (pixels)")
    a.add_argument("--samples", type=_positive_int, help="override [image] samples per pixel")
    a.add_argument("--threads", type=_positive_int, help="worker threads (default: all cores)")
    a.add_argument("--half", action="store_true", help="half-float colour channels")
    a.add_argument("--quiet", action="store_true", help="no progress bar and no summary line")
    a.add_argument("--max-memory", type=_memory, default=config.DEFAULT_MAX_IMAGE_BYTES,
                   metavar="SIZE", help="refuse images whose buffers exceed SIZE")
    a.add_argument("--dask", type=_dask_spec, metavar="SCHEDULER",
                   help="render the frames on a Dask cluster (tcp://host:8786 or local:N)")

    i = sub.add_parser("info", help="print each surface's degree, terms and factorization",
                       description="Print the scene's camera, image and, for each algebraic "
                                   "surface, its degree, number of terms, expanded and factored "
                                   "equation and clip volume; for each patch surface its Bezier "
                                   "pieces and the continuity (G0, G1, G2, G3) where they join, "
                                   "within it and with the other patch surfaces.")
    i.add_argument("scene", help="TOML scene file")
    i.add_argument("-v", "--verbose", action="store_true",
                   help="list every pair of adjacent patches with its gap, normal angle and "
                        "curvature jump")
    i.add_argument("--set", type=_assignment, action="append", default=[], metavar="NAME=VALUE",
                   help="give a scene parameter a value (exact), e.g. --set c=-3")

    g = sub.add_parser("gallery", help="render every scene to a PNG and write a Markdown page",
                       description="Render each scene (small: 240x180, 4 samples per pixel "
                                   "unless --width, --height, --samples) to OUT/NAME.png and "
                                   "write OUT/README.md: a table of previews with each scene's "
                                   "opening comment. Every scene is read before anything is "
                                   "written, and a page that lists scenes not given is not "
                                   "replaced (that would drop their rows).")
    g.add_argument("scenes", nargs="+", help="TOML scene files")
    g.add_argument("-o", "--out", default="docs/gallery", help="folder (default docs/gallery)")
    g.add_argument("--width", type=_positive_int, default=240, help="pixels (default 240)")
    g.add_argument("--height", type=_positive_int, default=180, help="pixels (default 180)")
    g.add_argument("--samples", type=_positive_int, default=4,
                   help="samples per pixel (default 4)")
    g.add_argument("--dask", type=_dask_spec, metavar="SCHEDULER",
                   help="render the scenes as tasks on a Dask cluster (tcp://host:8786 or "
                        "local:N)")
    g.add_argument("--sections", metavar="FILE",
                   help="group the page by seed and section as this TOML file says (e.g. "
                        "docs/gallery_sections.toml)")

    c = sub.add_parser(
        "compare", help="compare two images (OpenImageIO ImageBufAlgo.compare)",
        formatter_class=fmt,
        description=textwrap.dedent("""\
            Compare A and B pixel by pixel, as OpenImageIO's idiff does. A pixel fails when a
            channel differs by more than --fail; the images fail when more than --failpercent
            of pixels fail or any pixel differs by more than --hardfail. A NaN against a
            number, or an infinity against anything else, is an infinite difference; a file
            that cannot be read completely is an error. Without --channels the channels both
            images have are compared (the summary names any only one has).
            Exit status: 0 pass, 1 fail, 2 error (unreadable input, bad --diff)."""))
    c.add_argument("a", metavar="A.exr")
    c.add_argument("b", metavar="B.exr")
    c.add_argument("--fail", type=_nonnegative_float, default=0.004,
                   help="per-pixel fail threshold (default 0.004)")
    c.add_argument("--failpercent", type=_nonnegative_float, default=2.0,
                   help="percent of pixels allowed to fail (default 2)")
    c.add_argument("--hardfail", type=_nonnegative_float, default=0.012,
                   help="fail if any pixel differs by more (default 0.012; inf: no limit)")
    c.add_argument("--channels", help="comma-separated channels to compare (default: those "
                                      "both images have)")
    c.add_argument("--diff", metavar="D.exr", help="write |A - B| here")

    v = sub.add_parser("view", help="orbit a scene in the browser (a local web server)",
                       description="Serve SCENE on http://127.0.0.1:PORT/ (this machine only) "
                                   "and open it in the browser: drag to orbit, shift+drag to "
                                   "pan, wheel to zoom, sliders for the camera; coarse while "
                                   "dragging, full size when still. Editing the file reloads "
                                   "the view; errors show on the page. Needs raytrace[view].")
    v.add_argument("scene", help="TOML scene file")
    v.add_argument("--port", type=int, default=8765,
                   help="port on 127.0.0.1 (default 8765; 0: any free port)")
    v.add_argument("--no-browser", action="store_true", help="do not open a browser")
    v.add_argument("--width", type=_positive_int, help="full picture width (default: scene's)")
    v.add_argument("--height", type=_positive_int, help="full picture height (default: scene's)")
    v.add_argument("--threads", type=_positive_int, help="worker threads (default: all cores)")
    return parser


def _default_output(scene_path: str) -> str:
    return os.path.splitext(os.path.basename(scene_path))[0] + ".exr"


def _cmd_render(args: argparse.Namespace) -> int:
    from . import api
    from .io.exr import write_exr
    from .io.paths import check_output_path

    scene = api.load_scene(args.scene, dict(args.set))
    from .scene.parse import check_image_size
    whole = check_image_size(args.width or scene.image.width, args.height or scene.image.height,
                             args.max_memory)
    stream = (args.stream or whole is not None) and args.pixel is None
    arrays = api.prepare(scene, args.width, args.height, args.samples, args.max_memory,
                         stream=stream)
    if args.pixel is not None:
        return _debug_pixel(arrays, args.pixel)
    output = args.output if args.output is not None else _default_output(args.scene)
    check_output_path(output, (".exr",), "output", inputs=(args.scene,))
    if args.preview is not None:
        check_output_path(args.preview, (".png",), "preview", inputs=(args.scene, output))
    if stream:
        from .tiles import splittable
        if not splittable(arrays):
            from .errors import RaytraceError
            reason = ("a scene showing a curvature map is not written band by band: its colour "
                      "scale is measured over the whole image")
            raise RaytraceError(f"{whole}, and {reason}" if whole else f"--stream: {reason}")
        return _render_streamed(args, scene, arrays, output, whole)
    if args.dask is not None:
        from .distributed import render_distributed
        from .scene.parse import read_scene_file
        result = render_distributed(args.dask, read_scene_file(args.scene), args.scene,
                                    dict(args.set), args.width, args.height, args.samples,
                                    args.max_memory, progress=not args.quiet,
                                    arrays=arrays, threads=args.threads)
    else:
        from .tracer.pipeline import render_arrays
        result = render_arrays(arrays, threads=args.threads, progress=not args.quiet)
    metadata = _render_metadata(args, scene, arrays, result.threads, result)
    if result.legend:  # the colour scale of curvature maps: value shown fully red / blue
        metadata["raytrace:legend"] = json.dumps(result.legend, sort_keys=True)
    write_exr(output, result, metadata, half=args.half, preview=args.preview)
    if not args.quiet:
        extra = f" and {args.preview}" if args.preview else ""
        print(f"wrote {output}{extra}: {arrays.width}x{arrays.height}, {arrays.samples} "
              f"sample(s)/pixel, render {result.render_seconds:.2f} s, compile/load "
              f"{result.compile_seconds:.2f} s, {result.threads} thread(s)"
              f"{_exact_note(result)}", file=sys.stderr)
        for key, value in (result.legend or {}).items():
            print(f"legend {key}: full red = +{value:.4g}, full blue = -{value:.4g}, white = 0",
                  file=sys.stderr)
    return EXIT_OK


def _exact_note(result) -> str:
    """'; N ray(s) re-solved exactly (how)' for the summary line when the render had
    rays double precision could not decide (tracer/exact.py ExactWork), else ''."""
    work = getattr(result, "exact", None)
    return f"; {work.describe()}" if work is not None and work.rays else ""


def _render_metadata(args: argparse.Namespace, scene, arrays, threads: int,
                     result=None) -> dict:
    """The EXR header of `render`; the timings of ``result`` if it is done (a streamed file's
    header is written before its first band, so it has none)."""
    settings = {"width": arrays.width, "height": arrays.height, "samples": arrays.samples,
                "threads": threads}
    metadata = {
        "Software": f"raytrace {__version__}",
        "raytrace:version": __version__,
        "raytrace:scene": os.path.abspath(args.scene),
        "raytrace:settings": json.dumps(settings, sort_keys=True),
    }
    if result is not None:
        metadata["raytrace:compile_seconds"] = float(result.compile_seconds)
        metadata["raytrace:render_seconds"] = float(result.render_seconds)
    if scene.parameters:
        metadata["raytrace:parameters"] = json.dumps({n: str(v) for n, v in scene.parameters},
                                                     sort_keys=True)
    return metadata


def _render_streamed(args: argparse.Namespace, scene, arrays, output: str,
                     whole: str | None) -> int:
    """`render` of an image written band by band as its bands are rendered, here or on a
    cluster: the client holds a few bands, never the whole image (README: Dask)."""
    import time

    from .io.exr import write_exr_bands
    from .scene.parse import stream_rows

    w, h = arrays.width, arrays.height
    why = ("its buffers exceed --max-memory" if whole is not None else "--stream")
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if args.dask is not None:
            from .distributed import stream_bands
            from .scene.parse import read_scene_file
            source = stack.enter_context(stream_bands(
                args.dask, read_scene_file(args.scene), args.scene, dict(scene.parameters),
                arrays, args.max_memory, progress=not args.quiet, threads=args.threads))
            rows, window, threads, bands = (source.rows, source.window, source.threads,
                                            source.bands())
        else:
            from .tiles import local_bands
            from .tracer.pipeline import set_threads
            rows, window = stream_rows(w, h, args.max_memory), 1
            threads = set_threads(args.threads)
            bands = local_bands(arrays, rows, threads, progress=not args.quiet)
        stack.callback(bands.close)  # (an interrupted generator ends before its cluster)
        if not args.quiet:
            held = rows * w * config.IMAGE_BYTES_PER_PIXEL * window
            print(f"streaming ({why}): {output} is written in bands of {rows} rows as they "
                  f"are rendered; at most {window} band(s) held, about {held / 2**20:.0f} MiB "
                  "of buffers", file=sys.stderr)
        write_exr_bands(output, bands, w, h, _render_metadata(args, scene, arrays, threads),
                        half=args.half, preview=args.preview)
    if not args.quiet:
        extra = f" and {args.preview}" if args.preview else ""
        print(f"wrote {output}{extra}: {w}x{h}, {arrays.samples} sample(s)/pixel, streamed in "
              f"{time.perf_counter() - start:.2f} s (compile/load included), {threads} "
              "thread(s)", file=sys.stderr)
    return EXIT_OK


def _cmd_animate(args: argparse.Namespace) -> int:
    from .animate import animate
    plan, skipped = animate(args.scene, args.output, args.frames, width=args.width,
                            height=args.height, samples=args.samples, half=args.half,
                            threads=args.threads, video=args.video, fps=args.fps,
                            dask=args.dask, progress=not args.quiet,
                            max_memory=args.max_memory)
    if not args.quiet:
        video = f" and {args.video}" if args.video else ""
        print(f"wrote {len(plan) - skipped} frame(s) to {args.output}{video} ({skipped} "
              "already rendered with these settings)", file=sys.stderr)
    return EXIT_OK


def _debug_pixel(arrays, pixel: tuple[int, int]) -> int:
    from . import api
    from .errors import RaytraceError
    from .tracer import kernels
    x, y = pixel
    if not (0 <= x < arrays.width and 0 <= y < arrays.height):
        raise RaytraceError(f"--pixel {x},{y} is outside the {arrays.width}x{arrays.height} "
                            f"image")
    ox, oy, oz, dx, dy, dz = kernels.camera_ray(arrays.camera, arrays.width, arrays.height,
                                                x + 0.5, y + 0.5)
    from .layout import C_FAR, C_NEAR
    hits = api.intersect(arrays, [ox, oy, oz], [dx, dy, dz], arrays.camera[C_NEAR],
                         arrays.camera[C_FAR])
    print(f"pixel {x},{y}: ray origin ({ox:.9g}, {oy:.9g}, {oz:.9g}) direction "
          f"({dx:.9g}, {dy:.9g}, {dz:.9g})")
    print(f"  distinct real roots on the ray: {int(hits.roots[0])}")
    if hits.surface[0] < 0:
        print("  miss")
    else:
        t = hits.t[0]
        print(f"  hit surface[{int(hits.surface[0])}] factor {int(hits.factor[0])} at "
              f"t = {t:.17g}")
        print(f"  point ({ox + t * dx:.17g}, {oy + t * dy:.17g}, {oz + t * dz:.17g})")
        n = hits.normal[0]
        print(f"  normal ({n[0]:.9g}, {n[1]:.9g}, {n[2]:.9g})")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    from . import api
    from .scene.build import build_scene
    from .scene.parse_cad import cad_kind, info_lines
    if cad_kind(args.scene):  # a CAD file: the part's summary, then its faces as below
        print("\n".join(info_lines(args.scene)))
    scene = api.load_scene(args.scene, dict(args.set))
    arrays = build_scene(scene)
    cam, img = scene.camera, scene.image
    print(f"scene {args.scene}")
    if scene.parameters:
        print("  parameters: " + ", ".join(f"{n} = {v}" for n, v in scene.parameters))
    print(f"  camera {cam.projection} at {list(cam.position)} looking at {list(cam.look_at)}, "
          f"fov {cam.fov:g}")
    print(f"  image {img.width}x{img.height}, {img.samples} sample(s) per pixel")
    print(f"  lights: {', '.join(light.kind for light in scene.lights)}")
    for index, (surface, fz) in enumerate(zip(scene.surfaces, arrays.factorizations)):
        if fz is None:
            _info_patches(index, surface, args.verbose)
            continue
        if not hasattr(surface, "polynomial"):
            _info_region(index, surface, fz)
            continue
        poly = surface.polynomial
        print(f"surface[{index}]" + (f" {surface.name}" if surface.name else ""))
        print(f"  degree {poly.total_degree()}, {len(poly.monoms())} terms")
        if surface.construction:
            print(f"  {surface.construction}")
            if surface.construction.startswith("interpolated"):
                sphere = _sphere_of(poly)
                if sphere:
                    print(f"  {sphere}")
        print(f"  expanded: {poly} = 0")
        print(f"  factored: {fz.format()} = 0")
        factors = ", ".join(f"degree {f.total_degree()}" + (f" (multiplicity {m})" if m > 1
                                                            else "") for f, m in fz.factors)
        print(f"  traced factors: {factors}")
        _info_clip(surface.clip, poly)
        _info_intersections(surface, scene.surfaces)
    _info_between(scene)
    return EXIT_OK


def _info_intersections(surface, surfaces) -> None:
    """Each intersection curve drawn on the surface: its two equations, and where the other
    surface is a plane, the curve in it, factored exactly."""
    from .algebra import factor

    for curve in surface.intersections:
        g = curve.polynomial
        if g is None:
            g = next(s.polynomial for s in surfaces if getattr(s, "name", "") == curve.surface
                     and getattr(s, "polynomial", None) is not None)
            print(f"  intersection with surface {curve.surface!r} (drawn on both, "
                  f"{curve.width:g} px):")
        else:
            print(f"  intersection with {curve.source} = 0 ({curve.width:g} px):")
        print(f"    the curve f = g = 0 with f = {surface.polynomial}, g = {factor(g).format()}; "
              f"degree at most {surface.polynomial.total_degree() * g.total_degree()} (Bezout)")
        if g.total_degree() == 1:
            print(f"    in the plane: {_curve_on_plane(surface.polynomial, g)}")
    for index, other in enumerate(surfaces):
        for curve in getattr(other, "intersections", ()):
            if surface.name and curve.surface == surface.name and other is not surface:
                print(f"  intersection with surface[{index}] {other.name!r} (its curve, "
                      f"drawn here too)")


def _info_between(scene) -> None:
    """The boundaries that different patch surfaces share, and the patch edges that lie on an
    algebraic surface of the scene, each classified G0..G3 with its measured jumps
    (patches.continuity.between and with_implicits); nothing when no two surfaces meet."""
    from .patches import continuity
    from .patches.pack import extent
    from .scene.model import AlgebraicSurface

    index = [k for k, s in enumerate(scene.surfaces) if hasattr(s, "pieces") and
             s.kind not in ("curve", "overlay")]  # (drawn lines and nets join nothing)
    implicit = [k for k, s in enumerate(scene.surfaces) if isinstance(s, AlgebraicSurface)]
    if len(index) < 2 and not (index and implicit):
        return
    pieces = [list(scene.surfaces[k].pieces) for k in index]
    size = max(extent(p) for p in pieces)
    try:
        found = continuity.between(pieces, size) if len(index) >= 2 else []
    except continuity.CoincidentEdges as exc:
        print(f"continuity between surfaces: not measured: {exc}")
        found = []
    if found:
        print("continuity between surfaces: " + _order_counts(jt for _, _, jt in found))
    for a, b, jt in found:
        print(f"  surface[{index[a]}] piece {jt.a} {jt.edge_a} ~ surface[{index[b]}] piece "
              f"{jt.b} {jt.edge_b}: {continuity.describe(jt)}")
    if not implicit:
        return
    imps = [continuity.Implicit.of(scene.surfaces[k].polynomial, scene.surfaces[k].clip)
            for k in implicit]
    on = continuity.with_implicits(pieces, imps, size)
    if on:
        print("continuity of patch edges on implicit surfaces: " +
              _order_counts(jt for _, _, jt in on))
    for a, q, jt in on:
        print(f"  surface[{index[a]}] piece {jt.a} {jt.edge_a} on surface[{implicit[q]}] "
              f"(f = 0): {continuity.describe(jt)}")


def _order_counts(found) -> str:
    counts: dict[str, int] = {}
    for jt in found:
        counts[jt.order] = counts.get(jt.order, 0) + 1
    return ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))


def _info_clip(clip, surface_poly=None) -> None:
    if clip.kind == "box":
        print(f"  clip: box {list(clip.lo)} to {list(clip.hi)}")
    elif clip.kind == "sphere":
        print(f"  clip: sphere centre {list(clip.lo)} radius {clip.radius:g}")
    elif clip.condition is None:
        print("  clip: none")
    if clip.condition is not None:
        _info_condition(clip.condition, surface_poly)
    elif surface_poly is not None:
        from .algebra.enclosure import bounding_sphere
        ball = bounding_sphere(surface_poly)
        if ball is None:
            print("  bounding sphere: none proved (not compact, or its leading form not "
                  "definite); rays are searched within the clip and, where it is loose or "
                  "absent, their own polynomial's root bound")
        else:
            c = ", ".join(f"{v:.9g}" for v in ball.centre)
            print(f"  bounding sphere: centre [{c}] radius {ball.radius:.9g}, proved from the "
                  "equation: rays are searched only inside it (and the clip)")


def _info_condition(condition, surface_poly) -> None:
    """What a condition clip keeps: the tree, each inequality factored, and where a factor is
    a plane, the curve in which that plane meets the surface (the cut's edge lies on it)."""
    from .algebra import factor
    from .algebra.region import format_condition, leaves

    print(f"  kept where: {format_condition(condition)} (the rest of the surface is cut away)")
    planes = []
    for n, leaf in enumerate(leaves(condition)):
        fz = factor(leaf.polynomial)
        print(f"  condition {n}: {fz.format()} {'<' if leaf.sign < 0 else '>'} 0")
        planes += [f for f, m in fz.factors if f.total_degree() == 1 and m % 2 == 1
                   and f not in planes]
    for plane in planes if surface_poly is not None else []:
        print(f"  edge on the plane {plane} = 0: {_curve_on_plane(surface_poly, plane)}")


def _curve_on_plane(f, plane) -> str:
    """f restricted to the plane (one coordinate solved for), factored exactly: e.g. a conic
    and a line where a plane meets a cubic."""
    from .algebra import factor
    from .algebra.poly import gens

    x, y, z = gens()
    args = [x, y, z]
    coeffs = {tuple(int(v) for v in m): c for m, c in zip(plane.monoms(), plane.coeffs())}
    k = max(a for a in range(3) if coeffs.get(tuple(int(b == a) for b in range(3)), 0) != 0)
    unit = tuple(int(b == k) for b in range(3))
    args[k] = args[k] - plane * (1 / coeffs[unit])  # the plane's point above (x, y, z)
    g = f.compose(*args)
    name = "xyz"[k]
    if g.is_zero():
        return "the surface contains the whole plane"
    if g.is_constant():
        return "the plane does not meet the surface"
    fz = factor(g)
    return (f"{name} solved, the curve {fz.format()} = 0 (" + ", ".join(
        f"degree {h.total_degree()}" + (f" (multiplicity {m})" if m > 1 else "")
        for h, m in fz.factors) + ")")


def _info_region(index: int, surface, traced) -> None:
    from .algebra import factor
    from .algebra.region import format_condition, leaves

    print(f"surface[{index}]" + (f" {surface.name}" if surface.name else "") + ": region")
    print(f"  solid where: {format_condition(surface.condition)}")
    for n, leaf in enumerate(leaves(surface.condition)):
        print(f"  inequality {n}: {factor(leaf.polynomial).format()} "
              f"{'<' if leaf.sign < 0 else '>'} 0")
    factors = ", ".join(f"({f}) degree {f.total_degree()}" for f, _ in traced.factors)
    print(f"  traced factors (odd multiplicity; they bound the solid): {factors}")
    print(f"  caps where the clip volume cuts the solid (factor index {len(traced.factors)})")
    _info_clip(surface.clip)


def _info_patches(index: int, surface, verbose: bool) -> None:
    import numpy as np

    from .patches import continuity
    from .patches.pack import extent

    degrees = sorted({(p.cp.shape[0] - 1, p.cp.shape[1] - 1) for p in surface.pieces})
    rational = any(not np.allclose(p.cp[..., 3], p.cp[..., 3].flat[0]) for p in surface.pieces)
    print(f"surface[{index}]" + (f" {surface.name}" if surface.name else "") +
          f": {surface.kind}")
    print(f"  {len(surface.pieces)} {'rational ' if rational else ''}Bezier piece(s) of degree "
          + ", ".join(f"{m} x {n}" for m, n in degrees))
    print(f"  representation: {surface.note}")
    if surface.section is not None:
        _info_section(surface)
    if surface.loops:
        print(f"  trimmed: {len(surface.loops)} loop(s)")
    if surface.parametrization is not None:
        _info_base_points(surface.parametrization)
    lines = continuity.report(list(surface.pieces), extent(surface.pieces))
    print(lines[0])
    if verbose:
        for line in lines[1:]:
            print(line)


def _info_section(surface) -> None:
    """What a section draws: its polynomial and factors, and (for a plane x, y or z = c) the
    plane curve f = 0 there, exactly, with its irreducible factors (one line each)."""
    from fractions import Fraction

    import numpy as np

    from .algebra import factor
    from .algebra.poly import CONTEXT, gens

    f = surface.section.polynomial
    print(f"  section of f = {f}")
    print(f"  factored: {factor(f).format()}")
    cp = surface.pieces[0].cp
    corners = [cp[i, j, :3] / cp[i, j, 3] for i in (0, -1) for j in (0, -1)]
    centre = np.mean(corners, axis=0)
    normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    axis = [k for k in range(3) if normal[k] != 0]
    if len(axis) != 1:
        n = normal / np.linalg.norm(normal)
        print(f"  in the plane through ({', '.join(f'{v:.9g}' for v in centre)}) with normal "
              f"({', '.join(f'{v:.9g}' for v in n)}): the curve drawn is f = 0 there")
        return
    k = axis[0]
    c = Fraction(repr(float(corners[0][k])))  # (the decimal the plane was written as)
    x, y, z = gens()
    args = [x, y, z]
    args[k] = CONTEXT.constant(0) + _fmpq(c)
    g = f.compose(*args)
    name = "xyz"[k]
    if g.is_zero():
        print(f"  in the plane {name} = {c}: f vanishes on the whole plane")
        return
    if g.is_constant():
        print(f"  in the plane {name} = {c}: f = {g}, no curve")
        return
    fz = factor(g)
    print(f"  in the plane {name} = {c}: the curve drawn is {g} = 0, degree {g.total_degree()}")
    print(f"    factored: {fz.format()} = 0 (" + ", ".join(
        f"degree {h.total_degree()}" + (f" (multiplicity {m})" if m > 1 else "")
        for h, m in fz.factors) + ")")


def _fmpq(value):
    import flint

    return flint.fmpq(value.numerator, value.denominator)


def _sphere_of(poly) -> str | None:
    """"sphere: centre (a, b, c), radius r" when the quadric is k (x^2 + y^2 + z^2) + linear
    terms with a real radius, exactly; None otherwise."""
    from fractions import Fraction
    from math import isqrt

    if poly.total_degree() != 2:
        return None
    coef = {tuple(int(v) for v in m): Fraction(int(c.p), int(c.q))
            for m, c in zip(poly.monoms(), poly.coeffs())}
    k = coef.get((2, 0, 0), 0)
    if k == 0 or coef.get((0, 2, 0), 0) != k or coef.get((0, 0, 2), 0) != k or any(
            coef.get(m, 0) for m in ((1, 1, 0), (1, 0, 1), (0, 1, 1))):
        return None
    centre = [-coef.get(m, 0) / (2 * k) for m in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    r2 = sum(c * c for c in centre) - coef.get((0, 0, 0), 0) / k
    if r2 <= 0:
        return None
    p, q = r2.numerator, r2.denominator
    if isqrt(p) ** 2 == p and isqrt(q) ** 2 == q:
        radius = str(Fraction(isqrt(p), isqrt(q)))
    else:
        radius = f"sqrt({r2}) = {float(r2) ** 0.5:.17g}"
    return f"sphere: centre ({', '.join(str(c) for c in centre)}), radius {radius}"


def _info_base_points(par) -> None:
    from .algebra.implicitize import ImplicitizationError, base_points, format_point

    if par.generic_degree > 72:  # (resultants of that degree take long; say so, not hang)
        print(f"  base points: not computed (generic implicit degree {par.generic_degree})")
        return
    try:
        bp = base_points(par)
    except ImplicitizationError as exc:
        print(f"  base points: {exc}")
        return
    where = "S, T, U" if par.kind == "triangle" else "(s0 : s1), (t0 : t1)"
    degree = f"degree {par.degree[0]}" if par.kind == "triangle" else \
        f"degree {par.degree[0]} x {par.degree[1]}"
    if getattr(par, "nominal", None):
        degree += (f" (the net's degree {par.nominal[0]} x {par.nominal[1]} is elevated: its "
                   "polynomials have this degree)")
    print(f"  rational parametrization of {degree}: {len(bp.points)} base point(s) in "
          f"homogeneous parameters {where}, complex and at infinity included")
    for point in bp.points:
        print(f"    {format_point(point)}")
    g = bp.generic_degree
    print(f"  implicit degree {bp.formula} = {g} - {bp.r} = {bp.implicit_degree}"
          " (if the parametrization is one-to-one)")


def _cmd_gallery(args: argparse.Namespace) -> int:
    from .gallery import make_gallery
    make_gallery(args.scenes, args.out, args.width, args.height, args.samples, args.dask,
                 args.sections)
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from .errors import RaytraceError
    try:
        from .viewer.app import serve
    except ImportError as exc:
        raise RaytraceError(f"the viewer needs {exc.name}: pip install 'raytrace[view]'") from None
    if not 0 <= args.port <= 65535:
        raise RaytraceError(f"--port must be between 0 and 65535, not {args.port}")
    serve(args.scene, args.port, not args.no_browser, args.width, args.height, args.threads)
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from .errors import RaytraceError
    from .io.compare import compare_images
    channels = None
    if args.channels is not None:
        channels = tuple(c.strip() for c in args.channels.split(","))
        if not all(channels):
            raise RaytraceError(f"--channels {args.channels!r}: give channel names separated "
                                "by commas, e.g. R,G,B,A")
    report = compare_images(args.a, args.b, fail=args.fail, failpercent=args.failpercent,
                            hardfail=args.hardfail, diff=args.diff, channels=channels)
    print(report.summary())
    return EXIT_OK if report.passed else EXIT_FAIL


class _Interrupt:
    """SIGINT and SIGTERM handler: raises KeyboardInterrupt, so temporary files are removed and
    nothing half-written stays. Python drops (prints and ignores) an exception raised while a
    weakref or garbage-collector callback runs, so until :func:`main` has seen the interrupt
    the signal is sent again every 0.2 s."""

    def __init__(self) -> None:
        self.seen = False
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def __call__(self, signum, frame) -> None:
        if self.seen:  # (a repeat that crossed main's return: nothing left to interrupt)
            return
        if self._timer is None:
            self._timer = threading.Timer(0.2, self._again)
            self._timer.daemon = True
            self._timer.start()
        bands = sys.modules.get("raytrace.tracer.threads")  # (no import in a handler)
        if bands is not None and bands.cleaning():
            return  # (bands finishing after an interrupt or error, which is on its way: a
            # second one raised in there could leave a lock held; the timer resends)
        raise KeyboardInterrupt

    def _again(self) -> None:
        with self._lock:
            self._timer = None
            if not self.seen:
                os.kill(os.getpid(), signal.SIGINT)

    def done(self) -> None:
        with self._lock:
            self.seen = True
            if self._timer is not None:
                self._timer.cancel()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``raytrace`` command."""
    from .errors import RaytraceError
    interrupt = _Interrupt()
    installed = threading.current_thread() is threading.main_thread()
    if installed:
        previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        args = build_parser().parse_args(argv)
        handler = {"render": _cmd_render, "info": _cmd_info, "compare": _cmd_compare,
                   "gallery": _cmd_gallery, "animate": _cmd_animate, "view": _cmd_view}
        return handler[args.command](args)
    except RaytraceError as exc:
        print(f"raytrace: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        interrupt.done()
        print(f"raytrace: {str(exc) or 'interrupted; no output was written'}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_FAIL
    finally:
        interrupt.done()
        if installed:
            for s, handler_ in previous.items():
                signal.signal(s, handler_)


if __name__ == "__main__":
    sys.exit(main())
