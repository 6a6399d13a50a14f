"""Intersection curves f = g = 0 drawn on a surface as lines of constant pixel width
(``intersections = [...]``; tracer/intersections.py), tested like a section's zero curve.

The sphere x^2 + y^2 + z^2 = 1 meets the plane z = 0.3 in a circle; seen from the side, the
circle crosses the image column through the centre horizontally, at the row a closed form gives.
A black line's coverage of each pixel is 1 - R / R0 (R0: the same render without the line), so
summing it down the column measures the line's width in pixels.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from raytrace.cli import main
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text

W, H = 48, 96


def sphere_render(camera: str, line: bool, width: float = 3.0, samples: int = 1):
    # (without the line: a plane that misses the sphere, so both renders take the same path)
    plane = "z - 0.3" if line else "z - 5"
    curve = f'\nintersections = [{{ with = "{plane}", width = {width}, color = [0, 0, 0] }}]'
    text = scene_text(f'[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"{curve}\n'
                      'color = [0.9, 0.8, 0.7]', camera=camera,
                      image=f"width = {W}\nheight = {H}\nsamples = {samples}",
                      lights='[[light]]\ntype = "point"\nposition = [0.0, -9.0, 0.0]')
    return raytrace.render(parse_scene_text(text))


def column_coverage(camera: str, width: float = 3.0) -> np.ndarray:
    lined, plain = sphere_render(camera, True, width), sphere_render(camera, False, width)
    col = W // 2 - 1  # the pixel left of the centre: its centre ray is at x = -0.5 px
    r, r0 = lined["R"][:, col], plain["R"][:, col]
    on = plain["id.surface"][:, col] == 0
    assert on.sum() > 20
    cover = np.zeros(H)
    cover[on] = 1.0 - r[on] / r0[on]
    # far from the curve every pixel is bit for bit the render without it
    far = np.ones(H, dtype=bool)
    far[max(0, int(np.argmax(cover)) - 4):int(np.argmax(cover)) + 5] = False
    assert np.array_equal(lined["R"][far, col], plain["R"][far, col])
    return cover


@pytest.mark.parametrize("height", [2.5, 5.0])
def test_orthographic_line_is_the_width_in_pixels_at_the_closed_form_row(height):
    cam = (f'position = [0.0, -6.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\n'
           f'projection = "orthographic"\nheight = {height}')
    cover = column_coverage(cam)
    assert cover.sum() == pytest.approx(3.0, abs=0.02)
    # the row whose centre is nearest z = 0.3 (pixel rows: z = height (1/2 - (j + 1/2) / H))
    row = H * (0.5 - 0.3 / height) - 0.5
    nearest = int(round(row))
    assert cover[nearest] == pytest.approx(1.0, abs=1e-9)  # inside the line: its colour
    assert np.all(cover[np.abs(np.arange(H) - row) > 2.0 + 1e-9] == 0.0)


@pytest.mark.parametrize("distance", [4.0, 8.0])
def test_perspective_line_keeps_its_pixel_width_at_any_distance(distance):
    """From twice as far the circle is half as large in the picture; the line is not."""
    cam = (f"position = [0.0, {-distance}, 0.0]\nlook_at = [0.0, 0.0, 0.0]\n"
           "up = [0.0, 0.0, 1.0]\nfov = 40.0")
    cover = column_coverage(cam)
    assert cover.sum() == pytest.approx(3.0, abs=0.05)
    # centred where the closed form puts the circle: the front point (x, y, z) with x at the
    # column's ray and z = 0.3 projects to row H/2 - (H/2) z / (depth tan 20 deg)
    rows = np.arange(H) + 0.5
    centre = (cover * rows).sum() / cover.sum()
    ax = -0.5 / (H / 2) * math.tan(math.radians(20))  # the column's ray: x / depth
    depth = distance - math.sqrt(1 - 0.09 - (ax * distance) ** 2)  # (to first order in ax)
    expect = H / 2 - (H / 2) * 0.3 / (depth * math.tan(math.radians(20)))
    assert centre == pytest.approx(expect, abs=0.05)


def test_a_named_surface_s_curve_is_drawn_on_both():
    """surface = "name": the sphere's curve with the cylinder (x - 0.6)^2 + z^2 = 1/2 is drawn
    on the sphere and on the cylinder, and every pixel the line covers fully (its distance
    <= width / 2 - 1/2 = 0.5 px) has its centre within 0.5 px of the curve projected by a
    closed form: on the cylinder, y^2 = 0.86 - 1.2 x (the two equations subtracted). Near the
    cylinder's silhouette a first-order distance alone drew lines 13 px off."""
    text = scene_text(
        '[[surface]]\nname = "ball"\nequation = "x^2 + y^2 + z^2 - 1"\n'
        'intersections = [{ surface = "pipe", width = 2.0, color = [0, 0, 0] }]\n\n'
        '[[surface]]\nname = "pipe"\nequation = "(x - 0.6)^2 + z^2 - 0.5"\n'
        'clip = { box = [[-1, -2, -1], [2, 2, 1]] }',
        camera='position = [1.0, -5.0, 2.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]',
        image="width = 120\nheight = 90\nsamples = 1")
    r = raytrace.render(parse_scene_text(text))
    black = (r["R"] == 0) & (r["G"] == 0) & (r["B"] == 0) & (r["id.surface"] >= 0)
    ids = r["id.surface"][black]
    assert (ids == 0).sum() > 10 and (ids == 1).sum() > 10
    pos = np.array([1.0, -5.0, 2.0])
    forward = -pos / np.linalg.norm(pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    phi = np.linspace(0, 2 * np.pi, 20001)
    x = 0.6 + np.sqrt(0.5) * np.cos(phi)
    z = np.sqrt(0.5) * np.sin(phi)
    y2 = 0.86 - 1.2 * x
    on = y2 >= 0
    curve = np.concatenate([np.stack([x[on], s * np.sqrt(y2[on]), z[on]], axis=1)
                            for s in (1, -1)])
    rel = curve - pos
    depth = rel @ forward
    tan = math.tan(math.radians(20))
    px = 60 + 60 * (rel @ right) / depth / (tan * 120 / 90)
    py = 45 - 45 * (rel @ up) / depth / tan
    rows, cols = np.nonzero(black)
    worst = max(np.min(np.hypot(px - (i + 0.5), py - (j + 0.5))) for j, i in zip(rows, cols))
    assert worst <= 0.5 + 1e-3


def test_intersection_errors_are_one_line_with_file_line_field(tmp_path):
    bad = {
        'intersections = [{ with = "z - 1", surface = "s" }]': ("intersections[0]",
                                                               "give one of"),
        'intersections = [{ with = "z -* 1" }]': ("intersections[0].with", "column"),
        'intersections = [{ with = "3" }]': ("intersections[0].with", "is a constant"),
        'intersections = [{ surface = "nobody" }]': ("intersections[0].surface",
                                                     "no other algebraic surface"),
        'intersections = [{ with = "z", width = -1 }]': ("intersections[0].width", ">"),
        'intersections = { with = "z" }': ("intersections", "must be a list"),
    }
    for body, (field, message) in bad.items():
        path = tmp_path / "bad.toml"
        path.write_text(scene_text(f'[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\n{body}'))
        with pytest.raises(SceneError) as info:
            raytrace.prepare(raytrace.load_scene(path))
        text = str(info.value)
        assert message in text and f"surface[0].{field}" in text, (body, text)
        assert f"{path}:" in text and "\n" not in text, text


def test_info_prints_the_curve_s_equations_and_the_villarceau_circles(capsys):
    assert main(["info", os.path.join(SCENES, "intersection_curves.toml")]) == 0
    out = capsys.readouterr().out
    assert "intersection with z - 0.75x = 0 (2.5 px)" in out
    # the bitangent plane z = 3/4 x cuts the torus in two circles: their projections to the
    # (x, y) plane are the ellipses 25 x^2 + 16 y^2 +- 24 y - 16 = 0 (substitute z = 3x/4:
    # (25/16 x^2 + y^2 + 1)^2 - 25/4 (x^2 + y^2) = (1/256) E+ E-, expanded by hand)
    assert "(25*x^2 + 16*y^2 + 24*y - 16) * (25*x^2 + 16*y^2 - 24*y - 16)" in out
    assert "intersection with surface 'sphere' (drawn on both, 2 px)" in out
    assert "degree at most 8 (Bezout)" in out
    assert "intersection with surface[0] 'torus' (its curve, drawn here too)" in out
