"""Renders in notebooks: the displays of raytrace.notebook, Scene.from_toml, and the example
notebook docs/examples.ipynb executed in a real Jupyter kernel (nbclient)."""

from __future__ import annotations

import base64
import os

import nbclient
import nbformat
import numpy as np
import OpenImageIO as oiio
import pytest

import raytrace
from conftest import ROOT, scene_text
from raytrace.io.exr import write_exr
from raytrace.notebook import RenderImage, categorical

TWO = ('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\ncolor = [0.9, 0.2, 0.2]\n\n'
       '[[surface]]\nequation = "(x - 2.2)^2 + y^2 + z^2 - 0.5"\ncolor = [0.2, 0.3, 0.9]\n')


def decode_png(data: bytes, tmp_path, name: str = "x.png") -> np.ndarray:
    path = tmp_path / name
    path.write_bytes(data)
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return np.asarray(buf.get_pixels(oiio.UINT8))


@pytest.fixture(scope="module")
def image() -> RenderImage:
    camera = 'position = [1.1, -8.0, 0.0]\nlook_at = [1.1, 0.0, 0.0]\nfov = 40.0'
    return raytrace.render(raytrace.Scene.from_toml(scene_text(TWO, camera=camera)), 48, 32)


def test_preview_is_the_same_srgb_as_the_cli_preview(image, tmp_path):
    assert isinstance(image, RenderImage) and image.size == (48, 32)
    shown = decode_png(image._repr_png_(), tmp_path)
    cli = tmp_path / "cli.exr"
    write_exr(str(cli), image, {}, preview=str(tmp_path / "cli.png"))
    expected = np.asarray(oiio.ImageBuf(str(tmp_path / "cli.png")).get_pixels(oiio.UINT8))
    assert np.array_equal(shown, expected)
    assert shown[16, 20, 0] > 150 > shown[16, 20, 2]  # the red ball left of centre
    assert shown[16, 32, 2] > shown[16, 32, 0]  # the blue ball right of it


def test_html_shows_picture_size_and_timings(image, tmp_path):
    page = image._repr_html_()
    assert "48x32" in page and "render " in page and "resolved 0" in page
    data = page.split("base64,")[1].split('"')[0]
    assert base64.b64decode(data) == image._repr_png_()
    assert "RenderImage 48x32" in repr(image) and "array" not in repr(image)


def test_channels_through_colour_maps(image, tmp_path):
    ids = image.view("id.surface").pixels
    surface = image["id.surface"]
    colours = {tuple(ids[y, x]) for y, x in zip(*np.nonzero(surface == 1))}
    assert colours == {tuple(categorical(np.array([1.0]))[0])}  # one colour per surface
    assert tuple(ids[16, 20]) != tuple(ids[16, 32])
    assert tuple(ids[0, 0]) == (40, 40, 40)  # a miss
    normals = image.view("N").pixels.astype(int)
    # left limb of the red ball faces -x (dark red channel), its right limb +x (bright)
    row = np.nonzero(surface[16] == 0)[0]
    assert normals[16, row[0], 0] < 60 and normals[16, row[-1], 0] > 190
    depth = image.view("Z", cmap="gray").pixels
    assert depth[16, 20, 0] < depth[16, 32, 0]  # the big ball is nearer: darker
    assert image.view("Z").caption.startswith("Z: viridis from ")
    custom = image.view("Z", cmap=lambda t: np.stack([t, t, t], -1)).pixels
    assert np.array_equal(custom, depth)
    with pytest.raises(raytrace.RaytraceError, match="no channel 'Q'"):
        image.view("Q")
    with pytest.raises(raytrace.RaytraceError, match="unknown colour map"):
        image.view("Z", cmap="jet")


def test_from_toml_checks_like_a_file():
    with pytest.raises(raytrace.SceneError) as error:
        raytrace.Scene.from_toml(scene_text('[[surface]]\nequation = "x^2 + (y"\n'))
    assert str(error.value).startswith("<string>:")
    assert ": surface[0].equation: '(' is never closed" in str(error.value)
    with pytest.raises(raytrace.SceneError, match=r"^part\.toml:1: camera\.fov"):
        raytrace.Scene.from_toml('camera = { fov = 400 }\n[[surface]]\nequation = "x"',
                                 "part.toml")


def test_example_notebook_runs(tmp_path):
    nb = nbformat.read(os.path.join(ROOT, "docs", "examples.ipynb"), as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "commit docs/examples.ipynb without outputs"
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": os.path.join(ROOT, "docs")}}
                            ).execute()  # raises CellExecutionError with the cell's traceback
    code = [c for c in nb.cells if c.cell_type == "code"]
    pictures = [[decode_png(base64.b64decode(o["data"]["image/png"]), tmp_path)
                 for o in c.outputs if "image/png" in o.get("data", {})] for c in code]
    cubic = pictures[0][0]
    assert cubic.shape == (72, 96, 3)
    assert "96x72" in code[0].outputs[0]["data"]["text/html"]
    # factor colours: the plane and the sphere of the reducible cubic differ in hue
    hues = {tuple(p // 64) for p in cubic.reshape(-1, 3) if p.max() > 90}
    assert len(hues) >= 2
    assert len(pictures[1]) == 3  # N, id.surface, Z
    half, zebra = pictures[2][0], pictures[3][0]
    assert (half.max(axis=2) > 60).mean() > 0.1  # the half-ball fills part of the frame
    # zebra stripes: along the patch's middle row brightness alternates many times
    lit = zebra[36, :, :].mean(axis=1)
    covered = lit[zebra[36].max(axis=1) > 0]
    assert np.count_nonzero(np.diff((covered > 128).astype(int))) >= 4
    assert "'(' is never closed" in code[4].outputs[0]["text"]
    passed, failed = code[5].outputs[0]["data"], code[6].outputs[0]["data"]
    assert "<b>PASS</b>" in passed["text/html"]
    assert "<b>FAIL</b>" in failed["text/html"]
    assert failed["text/html"].count("data:image/png;base64,") == 3  # expected, actual, diff
