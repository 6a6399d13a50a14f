"""Render time of algebraic surfaces beside POV-Ray 3.7, in one run.

    python benchmarks/bench_algebraic.py [--width 640 --height 480 --repeat 3] [--no-variants]

Each scene is measured three ways (unless --no-variants): as in scenes/, in POV-Ray's own
framing ("pov": the camera at distance 6 from the scene's centre along the same direction, the
clip volume filling the frame), and oblique ("oblique": the surface turned by an exact
rotation, its axes along none of the coordinate axes, e.g. the torus's axis along
(48/65, -36/65, 5/13), with a tilted camera up vector, in POV-Ray's framing).

For each scene: Numba compile time (cold: empty cache, in a fresh process; warm: loading the
cache), the median render time over --repeat runs (after compilation and one untimed
render, both cores), primary
rays per second, peak memory of the process, the median whole-process time of ``raytrace render``
with a warm cache, and POV-Ray's trace time for the same surface, camera, lights and size
(``polynomial ... sturm``, +WT2, no antialiasing), with the ratio. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from fractions import Fraction

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

SCENES = ["torus", "figure_1", "kummer", "clebsch", "barth_sextic"]


#: the exact rotation of the oblique variants: about z by (3/5, 4/5) after about x by
#: (5/13, 12/13); the z axis goes to (48/65, -36/65, 5/13)
_C1, _S1, _C2, _S2 = Fraction(5, 13), Fraction(12, 13), Fraction(3, 5), Fraction(4, 5)
ROTATION = [[_C2, -_S2 * _C1, _S2 * _S1],
            [_S2, _C2 * _C1, -_C2 * _S1],
            [Fraction(0), _S1, _C1]]


def _rotate(p) -> list[float]:
    return [float(sum(ROTATION[r][c] * Fraction(p[c]) for c in range(3))) for r in range(3)]


def _toml_value(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def _toml(data: dict) -> str:
    lines = []
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in value.items()]
        else:  # arrays of tables
            for table in value:
                lines.append(f"[[{key}]]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        lines.append("")
    return "\n".join(lines)


def _clip_centre_radius(clip: dict | None) -> tuple[list[float], float]:
    if clip and "sphere" in clip:
        return [float(c) for c in clip["sphere"]["center"]], float(clip["sphere"]["radius"])
    if clip and "box" in clip:
        lo, hi = clip["box"]
        centre = [(float(a) + float(b)) / 2 for a, b in zip(lo, hi)]
        return centre, max(float(b) - float(a) for a, b in zip(lo, hi)) / 2
    return [0.0, 0.0, 0.0], 2.0


def variant(name: str, kind: str, out_dir: str) -> str:
    """The path of a TOML scene: scenes/<name>.toml in POV-Ray's framing ("pov") or also
    turned by ROTATION ("oblique")."""
    with open(os.path.join(ROOT, "scenes", f"{name}.toml"), "rb") as handle:
        data = tomllib.load(handle)
    surface = data["surface"][0]
    centre, radius = _clip_centre_radius(surface.get("clip"))
    cam = data["camera"]
    if kind == "oblique":
        inverse = [[ROTATION[c][r] for c in range(3)] for r in range(3)]  # (the transpose)
        coords = ["(" + " + ".join(f"{inverse[a][b]}*{v}" for b, v in enumerate("xyz")
                                   if inverse[a][b] != 0) + ")" for a in range(3)]
        for s in data["surface"]:  # f(R^T p): the surface turned by R
            s["equation"] = re.sub(r"\b([xyz])\b", lambda m: coords["xyz".index(m.group(1))],
                                   s["equation"])
            clip = s.get("clip")
            if clip and "sphere" in clip:
                clip["sphere"]["center"] = _rotate(clip["sphere"]["center"])
        centre = _rotate(centre)
        cam["up"] = [0.3, -0.2, 1.0]  # a tilted camera, looking from the same side
    cam["position"] = [c + p - q for c, p, q in zip(centre, cam["position"], cam["look_at"])]
    offset = [p - c for p, c in zip(cam["position"], centre)]
    norm = sum(o * o for o in offset) ** 0.5
    cam["position"] = [c + 6.0 * o / norm for c, o in zip(centre, offset)]
    cam["look_at"] = centre
    cam["fov"] = 2 * math.degrees(math.atan(radius / 6.0))  # the clip volume fills the frame
    path = os.path.join(out_dir, f"{name}_{kind}.toml")
    with open(path, "w") as handle:
        handle.write(_toml(data))
    return path


def compile_seconds(cache: str) -> float:
    """Compile (or cache-load) time reported by a fresh process using ``cache``."""
    code = ("import raytrace; r = raytrace.render('scenes/torus.toml', 8, 6, 1); "
            "print(r.compile_seconds)")
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def povray_trace_seconds(pov_text: str, width: int, height: int) -> tuple[float, float]:
    """(trace seconds as POV-Ray reports them, whole-process seconds)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "scene.pov")
        with open(path, "w") as handle:
            handle.write(pov_text)
        start = time.perf_counter()
        proc = subprocess.run(
            ["povray", f"+I{path}", f"+O{os.path.join(tmp, 'out.png')}", f"+W{width}",
             f"+H{height}", "-A", "+WT2", "-D", "+FN", "-P"],
            capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - start
    m = re.search(r"Trace Time:.*\(([\d.]+) seconds\)", proc.stderr + proc.stdout)
    if proc.returncode != 0 or not m:
        raise RuntimeError(f"povray failed:\n{proc.stderr[-2000:]}")
    return float(m.group(1)), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--scenes", nargs="+", default=SCENES)
    parser.add_argument("--no-povray", action="store_true")
    parser.add_argument("--no-variants", action="store_true",
                        help="only the scenes as in scenes/, not their pov and oblique variants")
    args = parser.parse_args()

    cache = tempfile.mkdtemp(prefix="raytrace-bench-cache-")
    cold = compile_seconds(cache)
    warm = compile_seconds(cache)
    os.environ["NUMBA_CACHE_DIR"] = cache

    from povray import scene_to_pov

    import raytrace

    have_povray = shutil.which("povray") is not None and not args.no_povray
    # Three phases, each back to back: every raytrace render (one untimed full-size render
    # per scene first), then every POV-Ray run, then every whole raytrace process. Renders
    # timed right after a POV-Ray or raytrace process came out 20-50% slower and scattered on
    # this VM (0.19-0.31 s for a torus that renders in 0.18 s back to back), while POV-Ray's
    # own times did not move; so no render is timed right after another process.
    paths = {}
    for name in args.scenes:
        paths[name] = os.path.join(ROOT, "scenes", f"{name}.toml")
        if not args.no_variants:
            for kind in ("pov", "oblique"):
                paths[f"{name} {kind}"] = variant(name, kind, cache)
    scenes = {name: raytrace.load_scene(path) for name, path in paths.items()}
    renders = {}
    for name, scene in scenes.items():
        raytrace.render(scene, args.width, args.height, 1)
        renders[name] = [raytrace.render(scene, args.width, args.height, 1).render_seconds
                         for _ in range(args.repeat)]
    pov = {name: [povray_trace_seconds(scene_to_pov(scene, args.width, args.height),
                                       args.width, args.height) for _ in range(args.repeat)]
           for name, scene in scenes.items()} if have_povray else {}
    rows = []
    for name, scene in scenes.items():
        path = paths[name]
        ours = statistics.median(renders[name])
        processes = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "raytrace", "render", path, "-o",
                            os.path.join(cache, "out.exr"), "--width", str(args.width),
                            "--height", str(args.height), "--samples", "1", "--quiet"],
                           check=True, cwd=ROOT)
            processes.append(time.perf_counter() - start)
        process = statistics.median(processes)
        row = {"scene": name, "degree": max(s.polynomial.total_degree()
                                            for s in scene.surfaces),
               "ours": ours, "rays": args.width * args.height / ours, "process": process}
        if have_povray:
            row["pov"] = statistics.median(p[0] for p in pov[name])
            row["pov_process"] = statistics.median(p[1] for p in pov[name])
        rows.append(row)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            cpu = next(line.split(":", 1)[1].strip() for line in handle
                       if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    pov_version = ""
    if have_povray:
        out = subprocess.run(["povray", "--version"], capture_output=True, text=True)
        pov_version = next((line.strip() for line in (out.stdout + out.stderr).splitlines()
                            if line.startswith("POV-Ray")), "POV-Ray (version unknown)")
    print(f"{datetime.date.today()}, {cpu}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, raytrace {raytrace.__version__}"
          + (f", {pov_version}" if pov_version else ""))
    print(f"{args.width}x{args.height}, 1 sample per pixel, shadows from every light; "
          f"median of {args.repeat}; Numba compile {cold:.1f} s cold (empty cache), "
          f"{warm:.2f} s warm (cache load); peak memory {peak:.0f} MiB")
    print()
    head = "| scene | degree | raytrace render s | Mrays/s | raytrace process s |"
    line = "| --- | --- | --- | --- | --- |"
    if have_povray:
        head += " POV-Ray trace s | POV-Ray process s | POV-Ray / raytrace |"
        line += " --- | --- | --- |"
    print(head)
    print(line)
    for r in rows:
        text = (f"| {r['scene']} | {r['degree']} | {r['ours']:.3f} | {r['rays'] / 1e6:.2f} | "
                f"{r['process']:.2f} |")
        if have_povray:
            text += f" {r['pov']:.3f} | {r['pov_process']:.2f} | {r['pov'] / r['ours']:.2f} |"
        print(text)


if __name__ == "__main__":
    main()
