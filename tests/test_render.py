"""Whole images: analytic coverage, the pixel-centre convention, determinism, channels."""

from __future__ import annotations

import math

import numpy as np
import pytest

import raytrace
from conftest import scene_text
from raytrace.scene.parse import parse_scene_text

ORTHO = ('position = [0.0, -10.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\n'
         'projection = "orthographic"\nheight = 3.0')


def test_flat_sphere_coverage_is_pi_r2_over_frame():
    r = 1.1
    text = scene_text(f'[[surface]]\nequation = "x^2 + y^2 + z^2 - {r * r}"', camera=ORTHO,
                      image="width = 400\nheight = 300\nsamples = 16")
    image = raytrace.render(parse_scene_text(text))
    frame_w, frame_h = 3.0 * 400 / 300, 3.0
    expected = math.pi * r * r / (frame_w * frame_h)
    coverage = float(image["A"].mean())
    # antialiased coverage converges far faster than pixel counting: 1e-3 is many sigma
    assert coverage == pytest.approx(expected, abs=1e-3)


def test_centre_ray_goes_through_pixel_centre():
    text = scene_text('[[surface]]\nequation = "y"', camera=ORTHO,
                      image="width = 4\nheight = 3\nsamples = 1")
    image = raytrace.render(parse_scene_text(text))
    # orthographic, frame 4 x 3 world units: pixel (i, j) centre at x = -2 + i + 0.5 ...
    xs = image["P.X"][0]
    zs = image["P.Z"][:, 0]
    assert xs.tolist() == pytest.approx([-1.5, -0.5, 0.5, 1.5])
    assert zs.tolist() == pytest.approx([1.0, 0.0, -1.0])  # row 0 at the top
    assert np.allclose(image["Z"], 10.0)
    assert np.allclose(image["N.Y"], 1.0)  # N points to f > 0, here +y (away from the eye)


def test_channels_and_background():
    text = scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"',
                      image="width = 40\nheight = 30\nsamples = 1\nbackground = [0.1, 0.2, 0.3]")
    image = raytrace.render(parse_scene_text(text))
    assert list(image) == ["R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z",
                           "id.surface", "diag.roots", "diag.resolved"]
    miss = image["id.surface"] == -1
    assert miss[0, 0] and not miss[15, 20]
    assert image["R"][0, 0] == pytest.approx(0.1) and image["B"][0, 0] == pytest.approx(0.3)
    assert np.all(np.isinf(image["Z"][miss])) and np.all(image["A"][miss] == 0)
    hit = ~miss
    n = np.stack([image["N.X"], image["N.Y"], image["N.Z"]], -1)[hit]
    p = np.stack([image["P.X"], image["P.Y"], image["P.Z"]], -1)[hit]
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-3)
    assert np.allclose(n, p, atol=2e-3)  # unit sphere: outward normal = point (half floats)
    assert np.all(image["diag.roots"][hit] == 2)  # a line through a sphere: two roots


def test_same_bytes_for_any_block_size(monkeypatch):
    from raytrace import config
    scene = parse_scene_text(open(f"{__import__('conftest').SCENES}/torus.toml").read())
    monkeypatch.setattr(config, "ROWS_PER_BLOCK", 1)
    a = raytrace.render(scene, width=40, height=30, samples=2)
    monkeypatch.setattr(config, "ROWS_PER_BLOCK", 29)
    b = raytrace.render(scene, width=40, height=30, samples=2)
    for name in a:
        assert a[name].tobytes() == b[name].tobytes(), name


def test_same_bytes_for_any_thread_count():
    text = open(f"{__import__('conftest').SCENES}/kummer.toml").read()
    scene = parse_scene_text(text, "kummer.toml")
    import numba
    many = numba.config.NUMBA_NUM_THREADS  # every core this machine has (2 here and on CI)
    a = raytrace.render(scene, width=48, height=36, samples=4, threads=1)
    b = raytrace.render(scene, width=48, height=36, samples=4, threads=many)
    c = raytrace.render(scene, width=48, height=36, samples=4, threads=many)
    for name in a:
        assert a[name].tobytes() == b[name].tobytes() == c[name].tobytes(), name


def test_patch_scenes_same_bytes_for_any_thread_count_and_block_size():
    """The wavefront path (patches, and the implicit Clebsch cubic beside them in the
    showcase): Embree walk split over 1 or 2 threads, rows in blocks of 16 or 5."""
    from raytrace.tracer.wavefront import render_wavefront
    arrays = raytrace.prepare(f"{__import__('conftest').SCENES}/showcase.toml", 48, 36, 2)
    a = render_wavefront(arrays, threads=1)[0]
    b = render_wavefront(arrays, threads=2, rows_per_block=5)[0]
    c = render_wavefront(arrays, threads=2)[0]
    for name in a:
        assert a[name].tobytes() == b[name].tobytes() == c[name].tobytes(), name


def test_each_factor_in_its_own_colour():
    # ambient light only, ambient weight 1: a pixel's colour is its factor's colour exactly
    lights = '[[light]]\ntype = "ambient"\nintensity = 1.0'
    surface = ('[[surface]]\nequation = "(2 - y)*(x^2 + y^2 + z^2 - 1)"\n'
               'factor_colors = [[0.25, 0.5, 0.75], [1.0, 0.5, 0.0]]\n'
               'clip = { box = [[-3, -3, -3], [3, 3, 3]] }')
    text = scene_text(surface, camera=ORTHO, lights=lights,
                      image="width = 8\nheight = 6\nsamples = 1")
    image = raytrace.render(parse_scene_text(text))
    rgb = np.stack([image["R"], image["G"], image["B"]], -1)
    assert rgb[3, 4].tolist() == pytest.approx([1.0, 0.5, 0.0])     # the sphere, in front
    assert rgb[0, 0].tolist() == pytest.approx([0.25, 0.5, 0.75])   # the plane y = 2 behind


def test_factor_colors_must_match_the_factors():
    text = scene_text('[[surface]]\nequation = "(x + 3)*(x^2 + y^2 + z^2 - 1)"\n'
                      'factor_colors = [[1, 0, 0]]')
    with pytest.raises(raytrace.SceneError) as info:
        raytrace.prepare(parse_scene_text(text, "f.toml"))
    message = str(info.value)
    assert message.startswith("f.toml:") and "surface[0].factor_colors" in message
    assert "1 colours but the equation has 2 distinct factors: (x + 3), (x^2 + y^2 + z^2 - 1)" \
        in message
