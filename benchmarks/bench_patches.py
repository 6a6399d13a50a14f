"""The patch tracer on the Utah teapot beside embreex alone and POV-Ray 3.7, in one run.

    python benchmarks/bench_patches.py [--width 640 --height 480 --repeat 3]

(a) raytrace: the teapot (32 bicubic patches, two point lights with shadows) framed as a
    POV-Ray user would (benchmarks/scenes/teapot_pov_framing.toml: the pot fills about half of
    the frame) and with the README's camera (scenes/teapot.toml), each at the given size and
    twice it, 1 sample per pixel, median render time after compilation;
(b) embreex alone: the same camera rays against a dense tessellation of the same patches
    (64 x 64 quads per patch, 262,144 triangles), closest hit only: the hardware's reference;
(c) POV-Ray 3.7 ``bicubic_patch`` (type 1, u_steps = v_steps = 4: 512 flat triangles per
    patch), +WT2, no antialiasing, when ``povray`` is installed.
Then how raytrace's time grows with the number of patches: 1 patch, the teapot (32), and grids
of 16 and 256 teapots (512 and 8192 patches) framed by the same camera. Prints Markdown.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
TEAPOT = os.path.join(ROOT, "scenes", "teapot.toml")
#: The teapot as a POV-Ray user frames it (scaled to ~3.3 units, camera 6 away, 40 degrees wide).
POV_FRAMING = os.path.join(HERE, "scenes", "teapot_pov_framing.toml")


def teapot_data():
    with open(TEAPOT, "rb") as f:
        s = tomllib.load(f)["surface"][0]
    return np.array(s["vertices"], dtype=float), [list(p) for p in s["patches"]]


def grid_scene(copies: int, width: int, height: int, patches: int | None = None) -> str:
    """The teapot scene with ``copies`` teapots on a square grid (or the first patch only)."""
    verts, pats = teapot_data()
    if patches is not None:
        pats = pats[:patches]
    side = int(round(copies ** 0.5))
    all_v, all_p = [], []
    for k in range(copies):
        off = np.array([7.0 * (k % side), 7.0 * (k // side), 0.0])
        base = len(all_v)
        all_v.extend((verts + off).tolist())
        all_p.extend([[i - 1 + base for i in p] for p in pats])
    centre = np.array([7.0 * (side - 1) / 2, 7.0 * (side - 1) / 2, 1.3])
    dist = max(1.0, side) * 12.0
    cam = centre + dist * np.array([0.5, -0.7, 0.5])
    vtext = ",\n".join(f"[{x!r}, {y!r}, {z!r}]" for x, y, z in all_v)
    ptext = ",\n".join("[" + ", ".join(map(str, p)) + "]" for p in all_p)
    return f"""
[camera]
position = [{cam[0]}, {cam[1]}, {cam[2]}]
look_at = [{centre[0]}, {centre[1]}, {centre[2]}]
up = [0.0, 0.0, 1.0]
fov = 32.0
[image]
width = {width}
height = {height}
samples = 1
background = [0.05, 0.05, 0.08]
[[light]]
type = "point"
position = [{cam[0] + 2}, {cam[1] - 1}, {cam[2] + 6}]
[[light]]
type = "point"
position = [{centre[0] - dist}, {centre[1] - 0.3 * dist}, {centre[2] + 0.4 * dist}]
intensity = 0.35
[[surface]]
type = "bezier_mesh"
front = "negative"
color = [0.8, 0.45, 0.3]
vertices = [{vtext}]
patches = [{ptext}]
"""


def embree_alone(scene, width, height, repeat):
    """Seconds for embreex to trace the camera rays against a 64 x 64 tessellation."""
    from embreex import mesh_construction, rtcore_scene

    from raytrace.patches.bezier import patch_point
    from raytrace.scene.build import build_scene
    from raytrace.tracer import kernels

    n = 64
    g = np.linspace(0, 1, n + 1)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    verts, tris = [], []
    for piece in scene.surfaces[0].pieces:
        pts = patch_point(piece.cp, uu, vv).reshape(-1, 3)
        base = sum(len(v) for v in verts)
        idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + base
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
        tris.append(np.stack([a, b, d], -1).reshape(-1, 3))
        tris.append(np.stack([a, d, c], -1).reshape(-1, 3))
        verts.append(pts)
    verts = np.concatenate(verts).astype(np.float32)
    tris = np.concatenate(tris).astype(np.int32)
    emb = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(emb, verts, tris)
    arrays = build_scene(scene, width, height, 1)
    o = np.empty((width * height, 3))
    d = np.empty((width * height, 3))
    kernels.camera_rays(arrays.camera, width, height, 1, 0, height, o, d)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        emb.run(o32, d32, output=1)
        times.append(time.perf_counter() - start)
    return statistics.median(times), len(tris)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-povray", action="store_true")
    parser.add_argument("--no-scaling", action="store_true")
    args = parser.parse_args()
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="raytrace-bench-"))

    from bench_algebraic import povray_trace_seconds
    from povray import scene_to_pov

    import raytrace
    from raytrace.scene.parse import parse_scene_text

    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}, raytrace "
          f"{raytrace.__version__}; 1 sample per pixel, medians of {args.repeat} renders, "
          "raytrace and POV-Ray alternating")
    print()
    print("| scene | size | raytrace render s | POV-Ray trace s | POV-Ray / raytrace | "
          "embreex alone s | first render s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    w, h = args.width, args.height
    for label, path in (("teapot, POV-Ray's framing", POV_FRAMING), ("teapot, README camera",
                                                                      TEAPOT)):
        for sw, sh in ((w, h), (2 * w, 2 * h)):
            scene = raytrace.load_scene(path)
            arrays = raytrace.prepare(scene, sw, sh, 1)
            first = raytrace.tracer.pipeline.render_arrays(arrays)  # compiles or loads
            ours, pov = [], []
            for _ in range(args.repeat):
                ours.append(raytrace.tracer.pipeline.render_arrays(arrays).render_seconds)
                if shutil.which("povray") and not args.no_povray:
                    pov.append(povray_trace_seconds(scene_to_pov(scene, sw, sh), sw, sh)[0])
            o = statistics.median(ours)
            p = statistics.median(pov) if pov else None
            emb, _ = embree_alone(scene, sw, sh, args.repeat)
            ratio = f"{p / o:.2f}" if p else "-"
            print(f"| {label} | {sw}x{sh} | {o:.3f} | {p if p else '-'} | {ratio} | "
                  f"{emb:.3f} | {first.compile_seconds + first.render_seconds:.1f} |")
    if args.no_scaling:
        return
    print()
    print("| patches | sub-patches (hull boxes) | build s | render s | camera Mrays/s |")
    print("| --- | --- | --- | --- | --- |")
    for copies, patches in ((1, 1), (1, None), (16, None), (256, None)):
        sc = parse_scene_text(grid_scene(copies, w, h, patches), "grid.toml")
        start = time.perf_counter()
        arr = raytrace.prepare(sc, w, h, 1)
        build = time.perf_counter() - start
        r = statistics.median(raytrace.tracer.pipeline.render_arrays(arr).render_seconds
                              for _ in range(max(1, args.repeat - 1)))
        count = len(sc.surfaces[0].pieces)
        print(f"| {count} | {arr.patches.count:,} | {build:.2f} | {r:.3f} | "
              f"{w * h / r / 1e6:.2f} |")


if __name__ == "__main__":
    main()
