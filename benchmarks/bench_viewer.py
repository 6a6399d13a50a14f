"""Interactive frame rate of ``raytrace view``: coarse frames (while dragging) and full ones.

    python benchmarks/bench_viewer.py [scenes/torus.toml scenes/teapot.toml] [--frames 20]

For each scene, a viewer server on 127.0.0.1 and Debian's headless Chromium (Playwright):

* server side: --frames POST /api/render calls per size, the azimuth turning 3 degrees a
  frame; the median time from request to PNG received (render, sRGB, PNG, HTTP), as frames
  per second;
* in the browser: a 4 s mouse drag across the picture, and the coarse frames the page showed
  per second (the rate a person sees while turning the surface), then the time from releasing
  the mouse to the full picture.

Prints a Markdown table. Kernels are compiled (or loaded) before anything is timed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import threading
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from raytrace.viewer.app import bind, make_server  # noqa: E402
from raytrace.viewer.session import Session  # noqa: E402

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def start(path: str):
    session = Session(path)
    sock = bind(0)
    server = make_server(session, sock, token="bench")
    threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    return server, f"http://127.0.0.1:{sock.getsockname()[1]}/", session


def post_frame(url: str, quality: str, azimuth: float) -> dict:
    body = json.dumps({"values": {"azimuth": azimuth}, "quality": quality}).encode()
    request = urllib.request.Request(url + "api/render", data=body,
                                     headers={"X-Raytrace-Token": "bench"})
    with urllib.request.urlopen(request, timeout=600) as response:
        response.read()
        return json.loads(response.headers["X-Raytrace-Info"])


def server_rate(url: str, quality: str, frames: int) -> tuple[float, dict]:
    post_frame(url, quality, 0.0)  # (compiles or loads the kernels)
    times, info = [], {}
    for k in range(frames):
        t = time.perf_counter()
        info = post_frame(url, quality, 3.0 * (k + 1))
        times.append(time.perf_counter() - t)
    return statistics.median(times), info


def browser_rate(url: str) -> tuple[float, float, float]:
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            tempfile.mkdtemp(), executable_path="/usr/bin/chromium", headless=True, args=ARGS,
            viewport={"width": 1200, "height": 800})
        page = context.new_page()
        page.goto(url)
        page.wait_for_function("window.raytraceFrames.length > 0", timeout=600_000)
        box = page.locator("#stage").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.evaluate("window.moves = 0; document.getElementById('stage')"
                      ".addEventListener('pointermove', () => { window.moves += 1; })")
        page.mouse.move(x, y)
        page.mouse.down()
        start = page.evaluate("performance.now()")
        n0 = page.evaluate("window.raytraceFrames.length")
        for step in range(200):  # 4 s of dragging, a mouse event every 20 ms
            page.mouse.move(x + 120 * math.sin(step / 20), y)
            page.wait_for_timeout(20)
        shown = page.evaluate(f"window.raytraceFrames.slice({n0}).filter("
                              f"f => f.quality === 'coarse' && f.shown_at > {start}).length")
        seconds = (page.evaluate("performance.now()") - start) / 1000
        moves = page.evaluate("window.moves") / seconds
        trip = page.evaluate(f"(() => {{ const f = window.raytraceFrames.slice({n0}).filter("
                             "f => f.quality === 'coarse'); return f.reduce((a, b) => a + "
                             "b.round_trip, 0) / f.length; })()")
        print(f"  {shown} coarse frames in {seconds:.1f} s, browser round trip {trip:.3f} s",
              file=sys.stderr)
        released = page.evaluate("performance.now()")
        page.mouse.up()
        page.wait_for_function("window.raytraceFrames.at(-1).quality === 'full' && "
                               f"window.raytraceFrames.at(-1).shown_at > {released}",
                               timeout=600_000)
        settle = (page.evaluate("window.raytraceFrames.at(-1).shown_at") - released) / 1000
        context.close()
    return shown / seconds, moves, settle


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenes", nargs="*", default=["scenes/torus.toml", "scenes/teapot.toml"])
    parser.add_argument("--frames", type=int, default=20)
    args = parser.parse_args()
    print("| scene | coarse size | coarse frame (server) | full size | full frame (server) | "
          "coarse frames/s while dragging (browser) | release to full picture |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for scene in args.scenes:
        server, url, _ = start(os.path.join(ROOT, scene) if not os.path.isabs(scene)
                               else scene)
        coarse, ci = server_rate(url, "coarse", args.frames)
        full, fi = server_rate(url, "full", max(3, args.frames // 4))
        fps, moves, settle = browser_rate(url)
        server.should_exit = True
        print(f"| {os.path.basename(scene)} | {ci['width']}x{ci['height']} | {coarse:.3f} s "
              f"({1 / coarse:.1f}/s) | {fi['width']}x{fi['height']}, {fi['samples']} spp | "
              f"{full:.3f} s ({1 / full:.1f}/s) | {fps:.1f} (of {moves:.0f} mouse events/s) | "
              f"{settle:.2f} s |", flush=True)


if __name__ == "__main__":
    main()
