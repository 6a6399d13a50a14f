"""Render time of algebraic surfaces beside POV-Ray 3.7, in one run.

    python benchmarks/bench_algebraic.py [--width 640 --height 480 --repeat 3]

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

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

SCENES = ["torus", "figure_1", "kummer", "clebsch", "barth_sextic"]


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
    scenes = {name: raytrace.load_scene(os.path.join(ROOT, "scenes", f"{name}.toml"))
              for name in args.scenes}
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
        path = os.path.join(ROOT, "scenes", f"{name}.toml")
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
