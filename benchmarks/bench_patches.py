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
Then (or alone, with --scaling-only) how parse, build and render time grow with the number of
patches, 32 to 102,400: grids of 1, 16 and 256 teapots, a Catmull-Clark torus of n x m quads
(16 n m bicubic patches) and a wavy sheet of tiled bicubic B-spline surfaces, each framed
whole by its camera; --max-patches skips the larger scenes. Prints Markdown.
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


def _frame(cam, look, width: int, height: int, fov: float = 36.0) -> str:
    return f"""
[camera]
position = [{cam[0]!r}, {cam[1]!r}, {cam[2]!r}]
look_at = [{look[0]!r}, {look[1]!r}, {look[2]!r}]
up = [0.0, 0.0, 1.0]
fov = {fov}
[image]
width = {width}
height = {height}
samples = 1
background = [0.05, 0.05, 0.08]
[[light]]
type = "point"
position = [5.0, -8.0, 9.0]
[[light]]
type = "point"
position = [-6.0, -2.0, 3.0]
intensity = 0.4
"""


def torus_mesh_scene(n: int, m: int, width: int, height: int) -> str:
    """A Catmull-Clark torus: a closed n x m quad mesh (every vertex of valence 4, so its two
    subdivision steps give 16 n m bicubic patches), radii 2 and 0.7."""
    verts = []
    for i in range(n):
        a = 2 * np.pi * i / n
        for j in range(m):
            b = 2 * np.pi * j / m
            r = 2.0 + 0.7 * np.cos(b)
            verts.append((float(r * np.cos(a)), float(r * np.sin(a)), float(0.7 * np.sin(b))))
    faces = [[i * m + j, (i + 1) % n * m + j, (i + 1) % n * m + (j + 1) % m, i * m + (j + 1) % m]
             for i in range(n) for j in range(m)]
    vtext = ", ".join(f"[{x!r}, {y!r}, {z!r}]" for x, y, z in verts)
    ftext = ", ".join("[" + ", ".join(map(str, f)) + "]" for f in faces)
    return (_frame((3.5, -6.5, 4.5), (0.0, 0.0, 0.0), width, height, 40.0)
            + f'[[surface]]\ntype = "catmull_clark"\ncolor = [0.8, 0.45, 0.3]\n'
              f"vertices = [{vtext}]\nfaces = [{ftext}]\n")


def sheet_scene(tiles: int, pieces: int, width: int, height: int) -> str:
    """A wavy sheet z = 0.3 sin(3x) cos(3y) over [-2, 2]^2 as tiles x tiles bicubic B-spline
    surfaces of pieces x pieces Bezier pieces each (one net of pieces + 3 points a side per
    tile; neighbouring tiles share their border rows of control points, so the clamped
    surfaces meet exactly)."""
    k = pieces + 3
    out = [_frame((2.2, -5.0, 3.8), (0.0, 0.0, -0.2), width, height, 40.0)]
    step = 4.0 / tiles
    for a in range(tiles):
        for b in range(tiles):
            rows = []
            for i in range(k):
                x = -2.0 + step * (a + i / (k - 1))
                row = []
                for j in range(k):
                    y = -2.0 + step * (b + j / (k - 1))
                    row.append(f"[{x!r}, {y!r}, {float(0.3 * np.sin(3 * x) * np.cos(3 * y))!r}]")
                rows.append("[" + ", ".join(row) + "]")
            out.append('[[surface]]\ntype = "bspline"\ncolor = [0.35, 0.6, 0.8]\n'
                       f"control_points = [{', '.join(rows)}]\n")
    return "\n".join(out)


#: (family, label of the size, patch count, scene text maker) of the scaling table, smallest
#: first.
SCALING = (
    [("teapot grid", f"{c} x 32", 32 * c, lambda w, h, c=c: grid_scene(c, w, h))
     for c in (1, 16, 256)]
    + [("Catmull-Clark torus", f"{n} x {m} quads", 16 * n * m, lambda w, h, n=n, m=m:
        torus_mesh_scene(n, m, w, h)) for n, m in ((4, 3), (8, 4), (16, 8), (32, 16), (64, 32),
                                                   (112, 56))]
    + [("B-spline sheet", f"{t} x {t} tiles of {p} x {p}", (t * p) ** 2, lambda w, h, t=t, p=p:
        sheet_scene(t, p, w, h)) for t, p in ((1, 6), (2, 8), (4, 10), (8, 10), (8, 20),
                                                 (16, 20))]
)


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
    parser.add_argument("--scaling-only", action="store_true",
                        help="only the table of time against the number of patches")
    parser.add_argument("--max-patches", type=int, default=110_000,
                        help="skip scaling scenes with more patches than this")
    args = parser.parse_args()
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="raytrace-bench-"))

    from bench_algebraic import povray_trace_seconds
    from povray import scene_to_pov

    import raytrace

    if args.scaling_only:
        scaling(args.width, args.height, args.repeat, args.max_patches)
        return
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
    scaling(w, h, args.repeat, args.max_patches)


def scaling(w: int, h: int, repeat: int, max_patches: int) -> None:
    """Parse, build and render time against the number of patches (Markdown table)."""
    import raytrace
    from raytrace.scene.parse import parse_scene_text
    from raytrace.tracer.embree import EmbreeTriangles
    from raytrace.tracer.pipeline import render_arrays

    render_arrays(raytrace.prepare(parse_scene_text(SCALING[0][3](w, h)), w, h, 1))  # (loads
    # the compiled build and render kernels, so that no row pays for it)
    print()
    print(f"{w}x{h}, 1 sample per pixel, 2 threads. parse = scene text -> pieces (for the "
          "mesh: two Catmull-Clark steps and the B-spline patches; for the sheet: Boehm knot "
          "insertion); build = pieces -> kernel arrays (refinement, hull boxes, neighbours, "
          f"widened nets); render = median of {repeat} renders, which includes Embree's BVH "
          "of the boxes' triangles, built per render (its time alone in the next column)")
    print()
    print("| surface | size | patches | sub-patches (hull boxes) | parse s | build s | "
          "render s | of which Embree BVH s | camera Mrays/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for family, label, patches, make in SCALING:
        if patches > max_patches:
            continue
        text = make(w, h)
        start = time.perf_counter()
        sc = parse_scene_text(text, "scaling.toml")
        parsed = time.perf_counter()
        count = sum(len(s.pieces) for s in sc.surfaces)
        arr = raytrace.prepare(sc, w, h, 1)
        built = time.perf_counter()
        render_arrays(arr)  # (one untimed render)
        r = statistics.median(render_arrays(arr).render_seconds for _ in range(repeat))
        bvh = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            EmbreeTriangles(arr.patches.hull_vertices, arr.patches.hull_triangles)
            bvh.append(time.perf_counter() - t0)
        print(f"| {family} | {label} | {count:,} | {arr.patches.count:,} | "
              f"{parsed - start:.2f} | {built - parsed:.2f} | {r:.3f} | "
              f"{statistics.median(bvh):.3f} | {w * h / r / 1e6:.2f} |", flush=True)
        del arr, sc


if __name__ == "__main__":
    main()
