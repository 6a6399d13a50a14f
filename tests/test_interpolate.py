"""Surfaces through points and curves, solved exactly (Sederberg's point interpolation)."""

from __future__ import annotations

import os
from fractions import Fraction as F

import flint
import pytest

from conftest import SCENES, scene_text
from raytrace.algebra import parse_polynomial
from raytrace.algebra.interpolate import InterpolationError, interpolate, monomial_basis
from raytrace.errors import SceneError
from raytrace.scene.parse import load_scene, parse_scene_text


def test_the_seeds_sphere_through_four_points():
    s = load_scene(os.path.join(SCENES, "sphere_four_points.toml")).surfaces[0]
    assert s.polynomial == parse_polynomial("x^2 + y^2 + z^2 - 2x - 4y - 6z + 13")
    assert "null space of dimension 1" in s.construction


def test_figure_4_recovers_the_cubic_its_points_came_from():
    s = load_scene(os.path.join(SCENES, "figure_4.toml")).surfaces[0]
    assert s.polynomial == parse_polynomial("x^3 - 3 x y^2 - 4 z")


@pytest.mark.parametrize("name, lines", [("figure_5a", 1), ("figure_5b", 2), ("figure_5c", 3)])
def test_interpolated_lines_lie_on_the_cubic(name, lines):
    import tomllib

    with open(os.path.join(SCENES, f"{name}.toml"), "rb") as f:
        data = tomllib.load(f)["surface"][0]
    s = load_scene(os.path.join(SCENES, f"{name}.toml")).surfaces[0]
    assert s.polynomial.total_degree() == 3 and "dimension 1" in s.construction
    assert len(data["curves"]) == lines
    for c in data["curves"]:
        a, b = ([F(v) for v in p] for p in c["points"])
        for k in range(11):  # any point of the line, not only the ones interpolated: exactly 0
            t = F(k, 7) - F(1, 3)
            p = [flint.fmpq(x.numerator, x.denominator) for x in
                 (a[i] + t * (b[i] - a[i]) for i in range(3))]
            assert s.polynomial(*p) == 0


def test_too_many_conditions_is_a_clear_error():
    pts = [(F(i), F((7 * i) % 11), F((3 * i * i) % 13)) for i in range(11)]  # generic
    with pytest.raises(InterpolationError, match="no surface of this degree"):
        interpolate(pts, monomial_basis(2))
    text = scene_text('[[surface]]\ntype = "interpolated"\ndegree = 1\npoints = [[0, 0, 0], '
                      '[1, 0, 0], [0, 1, 0], [0, 0, 1]]')
    with pytest.raises(SceneError, match=r"surface\[0\]\.points: .*no surface of this degree"):
        parse_scene_text(text, "bad.toml")


@pytest.mark.parametrize("name", ["figure_6", "figure_7", "figure_8"])
def test_interpolated_conics_and_cubics_lie_on_the_surface(name):
    """Every point of each curve, not only those interpolated, is on the surface (exactly)."""
    import tomllib

    from raytrace.algebra.interpolate import curve_points
    from raytrace.scene.parse_curves import parse_curve

    with open(os.path.join(SCENES, f"{name}.toml"), "rb") as f:
        data = tomllib.load(f)["surface"][0]
    s = load_scene(os.path.join(SCENES, f"{name}.toml")).surfaces[0]
    assert s.polynomial.total_degree() == 3
    for c in data["curves"]:
        curve = parse_curve(None, c, ("curve",))
        for p in curve_points(curve.segments[0], 23):  # other parameters than the 7 or 10 used
            q = [flint.fmpq(v.numerator, v.denominator) for v in p]
            assert s.polynomial(*q) == 0
