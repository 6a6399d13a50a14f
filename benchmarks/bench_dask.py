"""Dask-distributed rendering on this machine: speedup of ``local:2`` against one process,
the overhead per band (tile) of rows, the best band size, and a model of larger clusters.

    python benchmarks/bench_dask.py [--scene scenes/kummer.toml] [--width 640 --height 480]
                                    [--samples 4] [--repeat 3]

* one process: ``raytrace.render`` with all cores (Numba threads), after compilation;
* ``local:2``: a LocalCluster of 2 worker processes of 1 thread each (started once, kernels
  loaded once per worker, the scene built once per worker), the image in bands of R rows;
* overhead per band: (time with many bands - time with few) / (extra bands), on one worker
  of one thread, so the pixels' cost cancels out;
* the model: T(N workers) = setup + max(rounds * t_band, bands * t_sched + bytes / B): the
  compute in whole rounds of bands beside the client's serial part (scheduling, receiving,
  assembling), with t_band from the measured cost per sample, t_sched the measured overhead
  per band and B an assumed network bandwidth; bands send 56 bytes a pixel, frames their
  EXR (this scene's, measured).

Prints Markdown. Times are medians of --repeat runs; the 2 cores may be shared.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

BYTES_PER_PIXEL = 14 * 4  # the channels a band returns: 14 float32 planes
# (a frame of `animate --dask` returns its zip-compressed EXR instead: measured per scene)


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "kummer.toml"))
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bandwidth", type=float, default=100e6,
                    help="bytes/s assumed between workers and client in the model (1 Gbit/s)")
    args = ap.parse_args()

    import distributed

    from raytrace import api
    from raytrace.distributed import render_distributed
    from raytrace.scene.parse import read_scene_file

    text = read_scene_file(args.scene)
    w, h, s = args.width, args.height, args.samples
    api.render(args.scene, 8, 6, 1)  # compile / load once
    local = median_time(lambda: api.render(args.scene, w, h, s), args.repeat)
    one_thread = median_time(lambda: api.render(args.scene, w, h, s, threads=1), args.repeat)
    reference = api.render(args.scene, w, h, s)
    from raytrace.io.exr import exr_bytes
    frame_bpp = len(exr_bytes(reference, {})) / (w * h)

    arrays = api.prepare(args.scene, w, h, s)

    def run(address: str, rows: int, threads: int | None = None):  # (built once, as the CLI)
        return render_distributed(address, text, args.scene, None, w, h, s, rows_per_band=rows,
                                  arrays=arrays, threads=threads)

    rows_list = [r for r in (1, 4, 16, 60, 120, 240) if r <= h]
    print(f"scene {os.path.basename(args.scene)}, {w}x{h}, {s} sample(s)/pixel; "
          f"{os.cpu_count()} cores\n")
    print(f"one process, all cores: {local:.3f} s; one thread: {one_thread:.3f} s\n")
    rows_time = {}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=40) as cluster:
        start = time.perf_counter()
        first = run(cluster.scheduler_address, 60)  # warms: kernels loaded, scene built
        warm = time.perf_counter() - start
        assert all(first[k].tobytes() == reference[k].tobytes() for k in reference)
        print("| rows per band | bands | local:2 seconds | one process, same moment | speedup |")
        print("| --- | --- | --- | --- | --- |")
        for rows in rows_list:  # (the baseline again beside each: the cores may be shared)
            t = median_time(lambda r=rows: run(cluster.scheduler_address, r), args.repeat)
            base = median_time(lambda: api.render(args.scene, w, h, s), args.repeat)
            rows_time[rows] = t
            print(f"| {rows} | {math.ceil(h / rows)} | {t:.3f} | {base:.3f} | {base / t:.2f} |")
        # (each task runs cores / 2 = 1 Numba thread: the two workers share the 2 cores)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=40) as cluster:
        run(cluster.scheduler_address, h, 1)
        few = median_time(lambda: run(cluster.scheduler_address, h, 1), args.repeat)
        many = median_time(lambda: run(cluster.scheduler_address, 1, 1), args.repeat)
    per_band = max(0.0, (many - few) / (h - 1))
    best = min(rows_time, key=rows_time.get)
    print(f"\nfirst call on a fresh cluster (workers load kernels, build the scene): {warm:.2f} s")
    print(f"one worker, one thread: {few:.3f} s in 1 band, {many:.3f} s in {h} bands: "
          f"overhead {1e3 * per_band:.2f} ms per band")
    print(f"best band size here: {best} rows ({rows_time[best]:.3f} s)")

    # -- the model ---------------------------------------------------------------------------
    per_sample = one_thread / (w * h * s)  # seconds per primary sample on one core
    setup = 5.0  # seconds: a cluster's workers loading kernels and building the scene (guess
    # from the warm-up above, rounded up for remote machines)
    print(f"\nmeasured cost: {1e9 * per_sample:.0f} ns per sample on one core; model with "
          f"{args.bandwidth / 1e6:.0f} MB/s to the client, {1e3 * per_band:.2f} ms per band, "
          f"{setup:.0f} s setup, bands of {BYTES_PER_PIXEL} and frames of {frame_bpp:.1f} "
          "bytes a pixel:\n")
    print("| job | workers | bands or frames | compute | client serial | estimate |")
    print("| --- | --- | --- | --- | --- | --- |")
    jobs = {"16K poster 16384x9216, 64 spp": (16384, 9216, 64, 1),
            "600 frames 1920x1080, 4 spp": (1920, 1080, 4, 600)}
    for name, (jw, jh, js, frames) in jobs.items():
        total = per_sample * jw * jh * js * frames
        for n in (8, 64, 512):
            if frames == 1:
                units = max(4 * n, math.ceil(jh / 64))  # bands of rows, >= 4 per worker
            else:
                units = frames
            bpp = BYTES_PER_PIXEL if frames == 1 else frame_bpp
            serial = units * per_band + jw * jh * frames * bpp / args.bandwidth
            compute = math.ceil(units / n) * total / units  # whole rounds of units
            print(f"| {name} | {n} | {units} | {compute:.0f} s | {serial:.0f} s | "
                  f"{setup + max(compute, serial):.0f} s |")


if __name__ == "__main__":
    main()
