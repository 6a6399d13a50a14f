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


def test_bundle_patch_lies_on_the_bundle_cubic():
    """Sederberg's two forms of the cubic of three bundles: every point of the rational
    triangular patch satisfies the implicit determinant, and, seen by the same camera, the
    implicit surface is hit at the patch's depth wherever the patch is (or nearer, where
    another sheet of the cubic is in front)."""
    from raytrace.patches import bezier

    implicit = load_scene(os.path.join(SCENES, "bundles_implicit.toml")).surfaces[0]
    patch = load_scene(os.path.join(SCENES, "bundles_patch.toml")).surfaces[0]
    terms = [(tuple(int(e) for e in m), int(c.p) / int(c.q))
             for m, c in zip(implicit.polynomial.monoms(), implicit.polynomial.coeffs())]
    rng = np.random.default_rng(2)
    cp = patch.pieces[0].cp
    for a, b in rng.uniform(0, 1, (300, 2)):
        x, y, z = bezier.patch_point(cp, a, b)
        value = sum(c * x ** i * y ** j * z ** k for (i, j, k), c in terms)
        size = sum(abs(c * x ** i * y ** j * z ** k) for (i, j, k), c in terms)
        assert abs(value) <= 1e-12 * max(size, 1.0)
    import raytrace

    ri = raytrace.render(os.path.join(SCENES, "bundles_implicit.toml"), 120, 90, 1)
    rp = raytrace.render(os.path.join(SCENES, "bundles_patch.toml"), 120, 90, 1)
    on = rp["A"] > 0
    assert on.sum() > 30
    assert np.all(ri["A"][on] > 0)
    zi, zp = ri["Z"][on], rp["Z"][on]
    assert np.all(zi <= zp * (1 + 1e-5))
    assert np.mean(np.abs(zi - zp) <= 1e-5 * zp) > 0.5
