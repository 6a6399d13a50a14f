"""Pencils of planes: the ruled quadric of two, the twisted cubic of three (Sederberg)."""

from __future__ import annotations

import os

import numpy as np

from conftest import SCENES
from raytrace.algebra import parse_polynomial
from raytrace.patches.constructions import pencil_curve
from raytrace.scene.parse import load_scene


def test_two_pencils_give_their_ruled_quadric():
    s = load_scene(os.path.join(SCENES, "figure_9.toml")).surfaces[0]
    assert s.polynomial == parse_polynomial("1 - x^2 - y^2")
    assert "parallel axes: a cylinder" in s.construction
    s = load_scene(os.path.join(SCENES, "figure_11.toml")).surfaces[0]
    assert s.polynomial == parse_polynomial("y - x^2")


def test_three_pencils_meet_in_a_twisted_cubic_on_each_pair_s_quadric():
    rng = np.random.default_rng(5)
    base = [((1, 0, 0, 0), (1, 0, 0, -1)), ((0, 1, 0, 0), (-1, 1, 0, 0)),
            ((0, 0, 1, 0), (0, -1, 1, 0))]  # (t, t^2, t^3), perturbed: a general cubic
    pencils = [tuple(np.array(p, dtype=float) + 0.2 * rng.normal(size=4) for p in pair)
               for pair in base]
    curve = pencil_curve(pencils, (0.0, 1.0))
    for t in rng.uniform(0, 1, 50):
        p = curve.point(t)
        h = np.append(p, 1.0)
        for a, b in pencils:  # on the plane (1 - t) A + t B of every pencil
            plane = (1 - t) * a + t * b
            assert abs(plane @ h) < 1e-9 * np.abs(plane).sum() * max(1.0, np.abs(p).max())
        (a0, a1), (b0, b1) = pencils[0], pencils[1]
        quadric = (a0 @ h) * (b1 @ h) - (a1 @ h) * (b0 @ h)
        assert abs(quadric) < 1e-8 * max(1.0, np.abs(p).max()) ** 2
    # and the scene's pencils give exactly (t, t^2, t^3)
    c = pencil_curve([((1, 0, 0, 0), (1, 0, 0, -1)), ((0, 1, 0, 0), (-1, 1, 0, 0)),
                      ((0, 0, 1, 0), (0, -1, 1, 0))], (-1.2, 1.2))
    s = np.linspace(0, 1, 9)
    t = -1.2 + 2.4 * s
    assert np.allclose(c.point(s), np.stack([t, t * t, t ** 3], axis=1), atol=1e-13)
