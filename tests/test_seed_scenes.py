"""The seed figures' scenes against the seeds' own numbers (issue 16, "Scenes to fix").

Sederberg (seed 000), "Curve interpolation": a line on a cubic costs 4 conditions, two lines
that meet 7, three coplanar lines meeting pairwise in three points 9 (Figures 5a-c), three
parabolas meeting pairwise 18, plus one interior point (Figure 6). The scenes must give 19
independent conditions (a null space of dimension 1: the cubic is unique), and the lines must
lie on the computed cubic exactly (the parametrization substituted with exact rationals).
"""

from __future__ import annotations

import os
import re
import tomllib
from fractions import Fraction as F

import flint
import pytest

from conftest import SCENES
from raytrace.algebra import parse_polynomial
from raytrace.algebra.interpolate import curve_points, interpolate, monomial_basis
from raytrace.scene.parse import load_scene
from raytrace.scene.parse_curves import parse_curve


def _data(name):
    with open(os.path.join(SCENES, f"{name}.toml"), "rb") as f:
        return tomllib.load(f)


def _counts(surface):
    m = re.search(r"interpolated: (\d+) points, (\d+) independent conditions on (\d+) "
                  r"coefficients, null space of dimension (\d+)", surface.construction)
    assert m, surface.construction
    return tuple(int(v) for v in m.groups())


def _q(v):
    v = F(v)
    return flint.fmpq(v.numerator, v.denominator)


def _on_line(poly, a, b):
    """f(a + t (b - a)) as the values at 12 rational t: a cubic in t is zero iff 4 of them are."""
    a, b = [F(v) for v in a], [F(v) for v in b]
    return [poly(*[_q(a[i] + t * (b[i] - a[i])) for i in range(3)])
            for t in (F(k, 5) - F(7, 3) for k in range(12))]


def _line_rank(lines):
    """Independent conditions the lines alone impose on a cubic (their 4 points each, shared
    points once, as the scene's construction samples them)."""
    pts = []
    for c in lines:
        for q in curve_points(parse_curve(None, c, ("curve",)).segments[0], 4):
            if q not in pts:
                pts.append(q)
    return interpolate(pts, monomial_basis(3)).conditions


def _cross(u, v):
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _sub(u, v):
    return [F(a) - F(b) for a, b in zip(u, v)]


def test_figure_4_three_collinear_points_and_the_line_pierces_the_cubic():
    data = _data("figure_4")["surface"][0]
    s = load_scene(os.path.join(SCENES, "figure_4.toml")).surfaces[0]
    assert _counts(s) == (19, 19, 20, 1)
    assert s.polynomial == parse_polynomial("x^3 - 3 x y^2 - 4 z")
    pts = [[F(v) for v in p] for p in data["points"]]
    collinear = [(i, j, k) for i in range(19) for j in range(i + 1, 19) for k in range(j + 1, 19)
                 if _cross(_sub(pts[j], pts[i]), _sub(pts[k], pts[i])) == [0, 0, 0]]
    assert len(collinear) == 1  # exactly one collinear triple, as in the seed's Figure 4
    i, j, k = collinear[0]
    values = _on_line(s.polynomial, pts[i], pts[j])
    assert any(v != 0 for v in values)  # the line is not on the surface: 3 points are all


@pytest.mark.parametrize("name, lines, line_conditions, points", [
    ("figure_5a", 1, 4, 15), ("figure_5b", 2, 7, 12), ("figure_5c", 3, 9, 10)])
def test_figure_5_lines_cost_4_7_9_conditions_and_lie_on_the_cubic(name, lines, line_conditions,
                                                                   points):
    data = _data(name)["surface"][0]
    s = load_scene(os.path.join(SCENES, f"{name}.toml")).surfaces[0]
    assert _counts(s) == (19, 19, 20, 1)
    assert len(data["curves"]) == lines and len(data["points"]) == points
    assert _line_rank(data["curves"]) == line_conditions  # the seed's 4, 7 and 9
    ends = [[[F(v) for v in p] for p in c["points"]] for c in data["curves"]]
    for a, b in ends:
        assert all(v == 0 for v in _on_line(s.polynomial, a, b))
    if lines >= 2:  # the second line meets the first (at the first's end A)
        assert ends[0][0] == ends[1][0]
        assert _cross(_sub(ends[0][1], ends[0][0]), _sub(ends[1][1], ends[1][0])) != [0, 0, 0]
    if lines == 3:  # a triangle: three coplanar lines meeting pairwise in three distinct points
        a, b, c = ends[0][0], ends[0][1], ends[1][1]
        assert ends[2] == [b, c] and len({tuple(a), tuple(b), tuple(c)}) == 3
        n = _cross(_sub(b, a), _sub(c, a))
        assert n != [0, 0, 0]
        # the plane cuts the cubic in exactly the three lines: f restricted to the plane is
        # (up to a constant) the product of the three lines' equations in plane coordinates
        for u, v in [(F(1, 3), F(1, 5)), (F(2), F(-1, 2)), (F(-3, 7), F(5, 4))]:
            p = [a[i] + u * (b[i] - a[i]) + v * (c[i] - a[i]) for i in range(3)]
            product = v * u * (1 - u - v)  # the lines AB (v = 0), AC (u = 0), BC (u + v = 1)
            p0 = [a[i] + F(1, 4) * (b[i] - a[i]) + F(1, 4) * (c[i] - a[i]) for i in range(3)]
            ratio = s.polynomial(*[_q(x) for x in p0]) / _q(F(1, 4) * F(1, 4) * F(1, 2))
            assert s.polynomial(*[_q(x) for x in p]) == ratio * _q(product)


def test_figure_5a_is_figure_4_with_one_point_moved_onto_the_line():
    four = [tuple(F(v) for v in p) for p in _data("figure_4")["surface"][0]["points"]]
    five = _data("figure_5a")["surface"][0]
    pts = [tuple(F(v) for v in p) for p in five["points"]]
    line = curve_points(parse_curve(None, five["curves"][0], ("curve",)).segments[0], 4)
    assert set(pts) <= set(four) and len(set(four) - set(pts)) == 4
    kept_on_line = [q for q in line if q in four]
    assert len(kept_on_line) == 3  # Figure 4's three collinear points, and one moved point
    moved = set(four) - set(pts) - set(kept_on_line)
    assert len(moved) == 1 and moved.pop() not in line


def test_figure_6_parabolas_in_general_position_give_a_unique_cubic():
    data = _data("figure_6")["surface"][0]
    s = load_scene(os.path.join(SCENES, "figure_6.toml")).surfaces[0]
    assert _counts(s) == (19, 19, 20, 1)
    pts = []
    for c in data["curves"]:
        assert len(c["points"]) == 3  # quadratic Bezier: a parabola
        for q in curve_points(parse_curve(None, c, ("curve",)).segments[0], 7):
            if q not in pts:
                pts.append(q)
        for q in curve_points(parse_curve(None, c, ("curve",)).segments[0], 19):
            assert s.polynomial(*[_q(v) for v in q]) == 0
    assert len(pts) == 18 and interpolate(pts, monomial_basis(3)).conditions == 18


def test_figure_10_draws_all_nine_planes_of_the_three_pencils():
    """The seed: "P0, P'0 and P''0 are white; P1, P'1 and P''1 are red; and P(.5), P'(.5) and
    P''(.5) are pink". Each drawn section must be one of the pencils' planes at its t, in its
    colour, and all nine must be there."""
    data = _data("figure_10")["surface"]
    pencils = data[0]["curve"]["planes"]
    sections = [s for s in data if s.get("type") == "section"]
    assert len(sections) == 9
    colour = {F(0): [0.9, 0.9, 0.9], F(1): [0.85, 0.2, 0.15], F(1, 2): [0.95, 0.6, 0.7]}
    x, y, z = (parse_polynomial(v) for v in "xyz")
    found = set()
    for s in sections:
        centre = [F(v) for v in s["center"]]
        normal = [F(v) for v in s["normal"]]
        plane = sum((_q(n) * g for n, g in zip(normal, (x, y, z))), parse_polynomial("0"))
        plane = plane - _q(sum(n * c for n, c in zip(normal, centre)))
        match = []
        for k, (p0, p1) in enumerate(pencils):
            for t in colour:
                pt = parse_polynomial(p0) * _q(1 - t) + parse_polynomial(p1) * _q(t)
                # the same plane: proportional coefficients
                ratio = [a / b for a, b in zip(plane.coeffs(), pt.coeffs())] \
                    if len(plane.coeffs()) == len(pt.coeffs()) else []
                if ratio and plane.monoms() == pt.monoms() and len(set(ratio)) == 1:
                    match.append((k, t))
        assert len(match) == 1, s["name"]
        k, t = match[0]
        assert s["positive_color"] == s["negative_color"] == colour[t]
        assert centre == [t, t * t, t ** 3]  # the curve point where the three planes of t meet
        found.add((k, t))
    assert len(found) == 9
