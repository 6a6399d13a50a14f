"""How render time grows with polynomial degree, image size and the number of surfaces,
beside POV-Ray 3.7 in the same run where POV-Ray can render the scene.

    python benchmarks/bench_scaling.py [--repeat 3] [--no-povray]

* degree: one irreducible surface of degree 2k, the product of k small spheres (a 3 x 3 x 2
  grid, as in tests/test_certified.py) lowered by 1e-3, k = 1 .. 18, at 320x240;
* image size: the torus scene at 160x120 .. 1280x960;
* surfaces: n separate spheres (each its own clipped surface) in a grid, n = 1 .. 100, at
  320x240. Rays find their candidate surfaces through the bounding-volume hierarchy over
  clip boxes (geometry/bvh.py) once a scene has more than bvh.FEW of them.

Times are the median render time after compilation (both cores, shadows from both lights).
Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

CAMERA = 'position = [3.0, -7.0, 4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40'
LIGHTS = ('[[light]]\ntype = "point"\nposition = [5.0, -8.0, 9.0]\n\n'
          '[[light]]\ntype = "point"\nposition = [-6.0, -3.0, 4.0]\nintensity = 0.4')


def scene_text(surfaces: str, width: int, height: int) -> str:
    return (f"[camera]\n{CAMERA}\n\n[image]\nwidth = {width}\nheight = {height}\n\n{LIGHTS}\n\n"
            f"{surfaces}\n")


def spheres_product(k: int) -> str:
    factors = [f"((x - {i % 3 - 1})^2 + (y - {(i // 3) % 3 - 1})^2 + (z - {i // 9 - 0.5})^2"
               f" - 0.1)" for i in range(k)]
    return " * ".join(factors) + " - 1e-3"


def sphere_grid(n: int) -> str:
    side = math.ceil(math.sqrt(n))
    step = 4.0 / side
    out = []
    for i in range(n):
        cx, cy = -2 + step * (i % side + 0.5), -2 + step * (i // side + 0.5)
        r = 0.4 * step
        out.append(f'[[surface]]\nequation = "(x - {cx!r})^2 + (y - {cy!r})^2 + z^2 - {r * r!r}"\n'
                   f"clip = {{ box = [[{cx - r!r}, {cy - r!r}, {-r!r}], "
                   f"[{cx + r!r}, {cy + r!r}, {r!r}]] }}")
    return "\n\n".join(out)


def measure(text: str, repeat: int, with_pov: bool, width: int, height: int):
    from bench_algebraic import povray_trace_seconds
    from povray import scene_to_pov

    import raytrace
    from raytrace.scene.parse import parse_scene_text

    scene = parse_scene_text(text)
    arrays = raytrace.prepare(scene)
    from raytrace.tracer.pipeline import render_arrays

    render_arrays(arrays)  # compile / load
    ours = statistics.median(render_arrays(arrays).render_seconds for _ in range(repeat))
    pov = None
    if with_pov:
        try:
            pov = statistics.median(povray_trace_seconds(scene_to_pov(scene, width, height),
                                                         width, height)[0]
                                    for _ in range(repeat))
        except (RuntimeError, ValueError):
            pov = None
    return ours, pov


def row(label, ours, pov, rays) -> str:
    text = f"| {label} | {ours:.3f} | {rays / ours / 1e6:.2f} |"
    if pov is None:
        return text + " - | - |"
    return text + f" {pov:.3f} | {pov / ours:.2f} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-povray", action="store_true")
    args = parser.parse_args()
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="raytrace-bench-cache-"))
    pov = shutil.which("povray") is not None and not args.no_povray
    head = "| raytrace s | camera Mrays/s | POV-Ray trace s | POV-Ray / raytrace |"
    line = "| --- | --- | --- | --- | --- |"

    print(f"Degree (one irreducible surface, 320x240, median of {args.repeat})\n")
    print("| degree " + head)
    print(line)
    for k in (1, 2, 3, 4, 6, 9, 12, 15, 18):
        text = scene_text(f'[[surface]]\nequation = "{spheres_product(k)}"\n'
                          "clip = { box = [[-2, -2, -2], [2, 2, 2]] }", 320, 240)
        # (POV-Ray above degree 24 takes minutes a frame: 100 s at degree 30; its poly stops at 35)
        ours, p = measure(text, args.repeat, pov and 2 * k <= 24, 320, 240)
        print(row(2 * k, ours, p, 320 * 240))

    print(f"\nImage size (scenes/torus.toml, median of {args.repeat})\n")
    print("| size " + head)
    print(line)
    with open(os.path.join(ROOT, "scenes", "torus.toml")) as handle:
        torus = handle.read()
    for w, h in ((160, 120), (320, 240), (640, 480), (1280, 960)):
        text = torus.replace("width = 320", f"width = {w}").replace(
            "height = 240", f"height = {h}").replace("samples = 4", "samples = 1")
        ours, p = measure(text, args.repeat, pov, w, h)
        print(row(f"{w}x{h}", ours, p, w * h))

    print(f"\nSurfaces (n clipped spheres, 320x240, median of {args.repeat})\n")
    print("| surfaces " + head)
    print(line)
    for n in (1, 4, 16, 36, 64, 100):
        ours, p = measure(scene_text(sphere_grid(n), 320, 240), args.repeat, pov, 320, 240)
        print(row(n, ours, p, 320 * 240))


if __name__ == "__main__":
    main()
