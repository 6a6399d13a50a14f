"""Sections: a plane coloured by the sign of f, its zero curve drawn with a constant width."""

from __future__ import annotations

import os

import numpy as np

import raytrace
from conftest import SCENES

W, H = 160, 120


def test_figure_2b_colours_the_exclusive_or_and_draws_the_circles():
    r = raytrace.render(os.path.join(SCENES, "figure_2b.toml"), W, H, 1)
    rgb = r.rgb

    def pixel(x, y):  # world (x, y) on z = 0 -> pixel; the view is 8 x 6 around (1, 0)
        return int((3.0 - y) / 6.0 * H), int((x - 1.0 + 4.0) / 8.0 * W)

    for x, y in [(-1.0, 0.0), (3.0, 0.0), (0.0, 1.9)]:  # inside exactly one disc: blue
        f = (x * x + y * y - 4) * ((x - 2) ** 2 + y * y - 4)
        assert f < 0
        c = rgb[pixel(x, y)]
        assert c[2] > c[0] + 0.2, (x, y, c)
    for x, y in [(1.0, 0.0), (-2.8, 2.5), (4.8, -2.5)]:  # inside both, or outside both: white
        c = rgb[pixel(x, y)]
        assert np.all(c > 0.9), (x, y, c)
    # along the row y = 0 the curve crosses at x = -2, 0, 2, 4: dark within a pixel, and the
    # line is about line_width = 2.5 pixels wide everywhere
    row = rgb[H // 2, :, :].mean(axis=1)
    dark = np.flatnonzero(row < 0.3)
    for x in (-2.0, 0.0, 2.0, 4.0):
        col = (x - 1.0 + 4.0) / 8.0 * W
        near = dark[np.abs(dark + 0.5 - col) <= 2]
        assert 2 <= near.size <= 4, (x, near)
    assert dark.size <= 4 * 4


def test_section_in_a_3d_scene_sees_the_solid():
    r = raytrace.render(os.path.join(SCENES, "section_torus.toml"), 80, 60, 1)
    assert set(np.unique(r["id.surface"])) == {-1.0, 0.0, 1.0}
    # where the section shows, its colour follows the sign of the torus polynomial
    sec = r["id.surface"] == 1
    p = np.stack([r["P.X"], r["P.Y"], r["P.Z"]], axis=-1)[sec]
    f = (np.sum(p * p, axis=1) + 0.84) ** 2 - 4 * (p[:, 0] ** 2 + p[:, 1] ** 2)
    blue = r.rgb[sec][:, 2] > r.rgb[sec][:, 0] + 0.1
    far = np.abs(f) > 0.05  # away from the drawn curve
    assert np.array_equal(blue[far], (f < 0)[far])
