"""The live viewer: its camera arithmetic and scene saving, its server's guards, and the page in
a real headless Chromium (Debian's, driven by Playwright; one browser for the module)."""

from __future__ import annotations

import json
import math
import os
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import OpenImageIO as oiio
import pytest

import raytrace
from conftest import scene_text
from raytrace.io.exr import read_exr
from raytrace.scene.parse import parse_scene_text
from raytrace.viewer import controls
from raytrace.viewer.app import bind, make_server
from raytrace.viewer.session import Session, replace_camera

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
CAMERA = ("# the camera\nposition = [2.4, -3.0, 1.8]   # where it stands\n"
          "look_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = 40.0")
TORUS = ('[[surface]]\nequation = "(x^2 + y^2 + z^2 + 0.75)^2 - 4*(x^2 + y^2)"\n'
         'clip = {{ sphere = {{ center = [0, 0, 0], radius = 1.6 }} }}\ncolor = {color}\n')
IMAGE = "width = 64\nheight = 48\nsamples = 1\nbackground = [0.1, 0.1, 0.12]"


def torus_scene(color: str = "[0.9, 0.7, 0.3]") -> str:
    return scene_text(TORUS.format(color=color), camera=CAMERA, image=IMAGE)


# -- without a browser --------------------------------------------------------------------

def test_orbit_reproduces_the_file_camera_and_moves_around_the_target():
    scene = raytrace.Scene.from_toml(torus_scene())
    values = controls.view_values(scene)
    assert values["distance"] == pytest.approx(math.sqrt(18))
    same = controls.apply(scene, values).camera
    assert np.allclose(same.position, scene.camera.position, atol=1e-12)
    turned = controls.apply(scene, {**values, "azimuth": values["azimuth"] + 90}).camera
    assert np.linalg.norm(turned.position) == pytest.approx(math.sqrt(18))
    assert turned.position[2] == pytest.approx(1.8)  # orbits about the up axis
    assert np.dot(turned.position[:2], [2.4, -3.0]) == pytest.approx(0.0, abs=1e-9)
    moved = controls.apply(scene, {**values, "target_x": 1.0, "distance": 2.0}).camera
    assert moved.look_at == (1.0, 0.0, 0.0)
    assert np.linalg.norm(np.subtract(moved.position, moved.look_at)) == pytest.approx(2.0)
    with pytest.raises(raytrace.RaytraceError, match="unknown view value"):
        controls.apply(scene, {"zoom": 2})
    names = [s.name for s in controls.sliders(scene)]
    assert names == ["azimuth", "elevation", "distance", "fov"]


def test_saved_camera_replaces_the_table_and_keeps_the_rest():
    text = torus_scene()
    scene = raytrace.Scene.from_toml(text)
    camera = controls.apply(scene, {"azimuth": 33.0, "fov": 25.0}).camera
    out = replace_camera(text, camera)
    again = parse_scene_text(out, "x.toml")
    assert again.camera == camera
    assert [(s.polynomial, s.material) for s in again.surfaces] == \
        [(s.polynomial, s.material) for s in scene.surfaces]
    assert "[image]" in out and out.count("[camera]") == 1 and "where it stands" not in out
    assert out.split("[image]")[1] == text.split("[image]")[1]  # the rest as written
    no_table = text.replace("[camera]", "").replace(CAMERA, "")
    assert parse_scene_text(replace_camera(no_table, camera), "y.toml").camera == camera


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    """A viewer server for a small torus, on a free port; yields (url, scene path, session)."""
    folder = tmp_path_factory.mktemp("viewer")
    path = folder / "scene.toml"
    path.write_text(torus_scene())
    session = Session(str(path))
    sock = bind(0)
    server = make_server(session, sock)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started
    yield f"http://127.0.0.1:{sock.getsockname()[1]}/", path, session
    server.should_exit = True
    thread.join(10)


def _status(url: str, headers: dict, data: bytes | None = None) -> int:
    request = urllib.request.Request(url, data=data, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_server_refuses_other_hosts_and_calls_without_the_token(viewer):
    url, _, _ = viewer
    assert _status(url, {}) == 200
    assert _status(url, {"Host": "example.com"}) == 400  # DNS rebinding
    assert _status(url + "api/state", {}) == 403
    save = json.dumps({"scene": "x.toml"}).encode()
    assert _status(url + "api/save", {"X-Raytrace-Token": "guess"}, save) == 403


# -- in the browser -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def page(viewer, tmp_path_factory):
    from playwright.sync_api import sync_playwright
    if not os.path.exists(CHROMIUM):
        message = ("no Chromium at /usr/bin/chromium: the browser tests need Debian's chromium "
                   "(apt-get install chromium; .ci/run installs it)")
        # CI requires them (.ci/run sets this); elsewhere they are reported as skipped
        assert os.environ.get("RAYTRACE_BROWSER_TESTS") != "required", message
        pytest.skip(message)
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM,
            headless=True, args=ARGS, viewport={"width": 900, "height": 600})
        tab = context.new_page()
        tab.goto(viewer[0])
        yield tab
        context.close()


def frames(page) -> int:
    return page.evaluate("window.raytraceFrames.length")


def wait_full(page, after: int, timeout: float = 120_000) -> dict:
    """Wait for a full-size frame shown after frame number ``after``; returns its info."""
    page.wait_for_function(
        f"window.raytraceFrames.length > {after} && "
        "window.raytraceFrames[window.raytraceFrames.length - 1].quality === 'full'",
        timeout=timeout)
    return page.evaluate("window.raytraceFrames[window.raytraceFrames.length - 1]")


def picture(page) -> np.ndarray:
    """A screenshot of the rendered picture, as (h, w, 3) bytes."""
    data = page.locator("#view").screenshot()
    return decode(data)


def decode(data: bytes) -> np.ndarray:
    path = f"/tmp/raytrace-viewer-{os.getpid()}-{time.monotonic_ns()}.png"
    with open(path, "wb") as out:
        out.write(data)
    try:
        return np.asarray(oiio.ImageBuf(path).get_pixels(oiio.UINT8))[..., :3]
    finally:
        os.remove(path)


def coverage(pixels: np.ndarray) -> float:
    """The fraction of pixels not of the background colour (sRGB of 0.1, 0.1, 0.12)."""
    background = pixels[0, 0].astype(int)
    return float(np.mean(np.abs(pixels.astype(int) - background).max(axis=2) > 12))


def test_page_loads_with_the_picture_and_its_figures(page):
    info = wait_full(page, 0)
    assert (info["width"], info["height"], info["resolved"]) == (64, 48, 0)
    shot = picture(page)
    assert shot.shape == (48, 64, 3)
    assert 0.15 < coverage(shot) < 0.8  # a torus in the frame, background around it
    assert shot[0, 0].tolist() == [89, 89, 97]  # the scene's background, sRGB
    assert len({tuple(p) for p in shot.reshape(-1, 3)}) > 100  # shaded, not flat
    status = page.inner_text("#status")
    assert "full 64x48" in status and "re-solved 0" in status and "render " in status
    assert page.locator("#slider-azimuth").count() == 1


def test_drag_orbits_coarse_then_full(page):
    before = picture(page)
    start = frames(page)
    box = page.locator("#stage").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, 13):
        page.mouse.move(x + 10 * step, y + 2 * step)
        page.wait_for_timeout(40)
    page.mouse.up()
    info = wait_full(page, start)
    seen = page.evaluate(f"window.raytraceFrames.slice({start}).map(f => f.quality)")
    assert "coarse" in seen and seen[-1] == "full"
    coarse = page.evaluate(f"window.raytraceFrames.slice({start}).find("
                           "f => f.quality === 'coarse')")
    assert (coarse["width"], coarse["height"]) == (16, 12)
    assert info["width"] == 64
    after = picture(page)
    assert np.mean(np.abs(after.astype(int) - before.astype(int))) > 3  # another view
    assert page.evaluate("window.raytraceFrames.at(-1).quality") == "full"
    assert float(page.input_value("#slider-azimuth")) != 0.0  # the slider followed


def test_slider_rerenders(page):
    before = picture(page)
    start = frames(page)
    page.locator("#slider-fov").fill("20")  # zoom in: the torus fills more of the frame
    wait_full(page, start)
    after = picture(page)
    assert coverage(after) > coverage(before) + 0.15


def centroid(pixels: np.ndarray) -> np.ndarray:
    background = pixels[0, 0].astype(int)
    ys, xs = np.nonzero(np.abs(pixels.astype(int) - background).max(axis=2) > 12)
    return np.array([xs.mean(), ys.mean()])


def test_wheel_zooms_and_shift_drag_pans_with_the_mouse(page):
    before = picture(page)
    start = frames(page)
    box = page.locator("#stage").bounding_box()
    distance = page.evaluate("window.raytraceValues().distance")
    page.mouse.move(box["x"] + 30, box["y"] + 20)
    page.mouse.wheel(0, 400)  # away from the user: farther, smaller
    wait_full(page, start)
    assert page.evaluate("window.raytraceValues().distance") > 1.5 * distance
    smaller = picture(page)
    assert coverage(smaller) < coverage(before) - 0.1
    assert 0.05 < coverage(smaller) and smaller[0].max() - smaller[0].min() < 13  # not clipped
    start = frames(page)
    x, y = box["x"] + 20, box["y"] + 20
    page.keyboard.down("Shift")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 6, y + 4, steps=3)  # right and down, 6 and 4 screen pixels
    page.mouse.up()
    page.keyboard.up("Shift")
    wait_full(page, start)
    shift = centroid(picture(page)) - centroid(smaller)
    # the surface follows the mouse (the picture is shown at its own size: 1 px = 1 px)
    assert shift[0] == pytest.approx(6, abs=1.5) and shift[1] == pytest.approx(4, abs=1.5)


def test_broken_scene_shows_its_error_and_a_fix_reloads(page, viewer):
    _, path, _ = viewer
    good = path.read_text()
    path.write_text(good.replace("4*(x^2 + y^2)", "4*(x^2 + y^2"))
    line = next(n for n, text in enumerate(good.splitlines(), 1) if "equation" in text)
    banner = page.locator("#error")
    banner.wait_for(state="visible", timeout=20_000)
    assert banner.inner_text().startswith(f"{path}:{line}: surface[0].equation:")
    shot = decode(page.screenshot())
    red = np.all(np.abs(shot.astype(int) - [122, 31, 31]) < 4, axis=2)
    assert red.sum() > 2000  # the banner is on the screen, not only in the page's text
    start = frames(page)
    path.write_text(good.replace("[0.9, 0.7, 0.3]", "[0.2, 0.4, 0.9]"))  # fixed, and blue
    banner.wait_for(state="hidden", timeout=20_000)
    wait_full(page, start)
    shot = picture(page)
    torus = np.abs(shot.astype(int) - shot[0, 0].astype(int)).max(axis=2) > 12
    assert shot[torus][:, 2].mean() > shot[torus][:, 0].mean() + 30  # the new colour


def test_save_writes_the_view_as_scene_and_exr(page, viewer):
    _, path, session = viewer
    page.fill("#save-scene", "saved.toml")
    page.fill("#save-exr", "saved.exr")
    page.click("#save")
    page.wait_for_function("document.getElementById('saved').textContent.startsWith('wrote')",
                           timeout=60_000)
    folder = path.parent
    values = page.evaluate("window.raytraceValues()")
    saved = raytrace.load_scene(folder / "saved.toml")
    assert saved.camera.fov == pytest.approx(20.0)
    assert saved.camera.position != session.scene.camera.position  # the dragged view
    expected = controls.apply(session.scene, values).camera
    assert np.allclose(saved.camera.position, expected.position, rtol=0, atol=1e-12)
    channels, header = read_exr(str(folder / "saved.exr"))
    assert channels["R"].shape == (48, 64)
    again = raytrace.render(saved, 64, 48)
    assert np.array_equal(channels["R"], again["R"])  # the EXR is that scene's render
    assert header["raytrace:scene"] == str(folder / "saved.toml")
    page.fill("#save-scene", "scene.toml")  # the viewed file itself: refused
    page.fill("#save-exr", "")
    page.click("#save")
    page.wait_for_function("document.getElementById('saved').textContent.includes('input')",
                           timeout=20_000)
    assert "[camera]" in path.read_text()


def test_the_page_is_one_file_of_our_own(viewer):
    url, _, _ = viewer
    with urllib.request.urlopen(url, timeout=30) as response:
        page = response.read().decode()
    assert "<script src" not in page and "http" not in page.split("<body")[1]  # no CDN


def test_cli_view_errors_are_one_line(tmp_path, capsys):
    from raytrace.cli import main
    assert main(["view", str(tmp_path / "none.toml"), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none.toml: no such scene file" in err
    scene = tmp_path / "s.toml"
    scene.write_text(torus_scene())
    busy = bind(0)  # a port already taken
    try:
        port = str(busy.getsockname()[1])
        assert main(["view", str(scene), "--port", port, "--no-browser"]) == 2
    finally:
        busy.close()
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith(f"raytrace: error: cannot listen on 127.0.0.1:{port}: ")
    assert "--port" in err[-1] and len(err) == 1


def test_raytrace_view_serves_and_stops_on_ctrl_c(tmp_path):
    import re
    import signal
    import subprocess
    import sys
    scene = tmp_path / "s.toml"
    scene.write_text(torus_scene())
    proc = subprocess.Popen([sys.executable, "-m", "raytrace.cli", "view", str(scene),
                             "--port", "0", "--no-browser"], stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stderr.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert url, line
        with urllib.request.urlopen(url.group(0), timeout=30) as response:
            assert response.status == 200 and b"raytrace-token" in response.read()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
        assert proc.stderr.read().strip() == "raytrace view: stopped"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
