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


# --- seed 001's ruled-surface gallery, Figure 2.3, and seed 002's Hermite example -------------

def _samples(surface, n=9):
    """(u, v, point, derivatives) on every piece of a patch surface, interior and edges."""
    import numpy as np

    from raytrace.patches.bezier import patch_derivatives

    g = np.linspace(0.0, 1.0, n)
    u, v = np.meshgrid(g, g, indexing="ij")
    out = []
    for p in surface.pieces:
        u0, u1, v0, v1 = p.domain
        d = patch_derivatives(p.cp, u, v)
        out.append((u0 + (u1 - u0) * u, v0 + (v1 - v0) * v, d["S"], d))
    return out


def _surface(name, index=0):
    return load_scene(os.path.join(SCENES, f"{name}.toml")).surfaces[index]


def test_ruled_hyperboloid_is_doubly_ruled():
    import numpy as np

    s = _surface("ruled_hyperboloid")
    zs = []
    for _, _, p, _ in _samples(s):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        assert np.abs(2 * x * x + 2 * y * y - z * z - 1).max() < 1e-12
        zs.append(z)
    assert np.isclose(min(z.min() for z in zs), -1) and np.isclose(max(z.max() for z in zs), 1)
    tubes = [c["curve"]["points"] for c in _data("ruled_hyperboloid")["surface"][1:]]
    assert len(tubes) == 24  # twelve rulings of each family
    t = np.linspace(0, 1, 7)[:, None]
    for a, b in tubes:
        q = np.asarray(a) + t * (np.asarray(b) - np.asarray(a))
        assert np.abs(2 * q[:, 0] ** 2 + 2 * q[:, 1] ** 2 - q[:, 2] ** 2 - 1).max() < 1e-12
    turns = {round(float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0],
                                               a[0] * b[0] + a[1] * b[1]))))
             for a, b in tubes}
    assert turns == {90, -90}  # the two families twist opposite ways


def test_ruled_oblique_cone_and_cylinder():
    import numpy as np

    data = _data("ruled_oblique")["surface"]
    cone, cyl = _surface("ruled_oblique", 0), _surface("ruled_oblique", 1)
    apex = np.asarray(data[0]["apex"], dtype=float)
    centre, radius = np.asarray(data[0]["curve"]["center"], dtype=float), data[0]["curve"]["radius"]
    assert np.linalg.norm(np.cross(apex - centre, [0, 0, 1])) > 0.5  # oblique: apex off the axis
    for _, _, p, _ in _samples(cone):  # the line from the apex through P meets z = 0 on the circle
        p = p.reshape(-1, 3)
        p = p[np.abs(p[:, 2] - apex[2]) > 1e-6]
        q = apex + (p - apex) * (apex[2] / (apex[2] - p[:, 2]))[:, None]
        assert np.abs(np.linalg.norm(q - centre, axis=1) - radius).max() < 1e-12
    n = np.asarray(data[1]["vector"], dtype=float)
    centre, radius = np.asarray(data[1]["curve"]["center"], dtype=float), data[1]["curve"]["radius"]
    assert np.linalg.norm(np.cross(n, [0, 0, 1])) > 0.5  # oblique: rulings not normal to z = 0
    for _, _, p, _ in _samples(cyl):  # P moved back along n to z = 0 is on the circle
        q = p.reshape(-1, 3) - (p.reshape(-1, 3)[:, 2] / n[2])[:, None] * n
        assert np.abs(np.linalg.norm(q - centre, axis=1) - radius).max() < 1e-12


def test_ruled_conoid_rulings_meet_the_line_parallel_to_the_director_plane():
    import numpy as np

    s = _surface("ruled_conoid")
    h = 1.5
    for _, _, p, d in _samples(s):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        assert np.abs(h * h * x * x - (h - z) ** 2 * (1 - y * y)).max() < 1e-12
        assert np.abs(d["Sv"][..., 1]).max() < 1e-12  # rulings (v lines) keep y: parallel to y = 0
        assert np.abs(x[:, 0] ** 2 + y[:, 0] ** 2 - 1).max() < 1e-12 and np.abs(z[:, 0]).max() == 0
        assert np.abs(x[:, -1]).max() < 1e-15 and np.abs(z[:, -1] - h).max() < 1e-12


def test_ruled_moebius_strip_is_the_textbook_strip_and_one_sided():
    import numpy as np

    from raytrace.patches.bezier import patch_point

    s = _surface("ruled_moebius")
    w = 0.4
    for u, v, p, _ in _samples(s):
        a = 2 * np.arctan(2 * u - 1)  # t = tan(a / 2) runs over [-1, 1] as u over [0, 1]
        r = (2 * v - 1) * w
        want = np.stack([(1 + r * np.cos(a)) * np.cos(2 * a), (1 + r * np.cos(a)) * np.sin(2 * a),
                         r * np.sin(a)], axis=-1)
        assert np.abs(p - want).max() < 1e-12
    first, last = s.pieces[0].cp, s.pieces[-1].cp
    g = np.linspace(0, 1, 5)
    # the ruling at u = 0 is the one at u = 1 reversed: the strip's two edges are one curve
    assert np.abs(patch_point(first, 0 * g, g) - patch_point(last, 0 * g + 1, 1 - g)).max() < 1e-12


def test_figure_2_3_cone_is_tangent_to_the_planes_along_lines():
    import numpy as np

    f = parse_polynomial("x y - (x + y - z)^2")
    for y in range(3):  # on x = 0 the cone's equation is -(y - z)^2: a double line
        for z in range(3):
            assert f(_q(0), _q(y), _q(z)) == -_q((y - z) ** 2) and f(_q(y), _q(0), _q(z)) == \
                -_q((y - z) ** 2)
    cone, wall_x, wall_y = (_surface("g1_cone_planes", k) for k in range(3))
    for _, _, p, d in _samples(cone):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        assert np.abs(x * y - (x + y - z) ** 2).max() < 1e-12
        assert x.min() >= -1e-15 and y.min() >= -1e-15 and (x + y - z).max() < 1e-12
        n = np.cross(d["Su"], d["Sv"])
        # along the lines x = 0, y = z and y = 0, x = z the cone's normal is the plane's: G1
        on_x = np.abs(x) < 1e-14
        on_y = np.abs(y) < 1e-14
        good = np.linalg.norm(n, axis=-1) > 1e-9  # (not at the apex)
        assert (on_x & good).sum() >= 5 and (on_y & good).sum() >= 5
        unit = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
        assert np.abs(np.abs(unit[on_x & good][:, 0]) - 1).max() < 1e-12
        assert np.abs(np.abs(unit[on_y & good][:, 1]) - 1).max() < 1e-12
        assert np.abs(y[on_x] - z[on_x]).max() < 1e-12 and np.abs(x[on_y] - z[on_y]).max() < 1e-12
    for wall, k in ((wall_x, 0), (wall_y, 1)):
        for _, _, p, _ in _samples(wall):
            assert np.abs(p[..., k]).max() == 0 and (p[..., 1 - k] - p[..., 2]).min() >= -1e-15


def test_figure_2_3_cone_joins_the_walls_g1_not_g2_in_info(capsys):
    """Across the lines of tangency the cone is curved (normal curvature across a ruling of the
    cone over the conic, nonzero) and the wall is flat: G1 with relative curvature jump 1. The
    apex end of each line has no normal (Su x Sv = 0): it is skipped, not read as a 90 degree
    crease (G0) or a NaN curvature that passes every threshold (G2)."""
    out = _info("g1_cone_planes", capsys)
    between = out[out.index("continuity between surfaces"):]
    assert between.startswith("continuity between surfaces: 2 G1")
    found = re.findall(r"surface\[0\] piece 0 u=[01] ~ surface\[([12])\] piece 0 u=0: G1 \(gap "
                       r"(\S+), angle (\S+) deg, curvature jump (\S+)\)", between)
    assert [f[0] for f in found] == ["1", "2"]
    for _, gap, angle, jump in found:
        assert float(gap) == 0.0 and float(angle) < 1e-10 and float(jump) == pytest.approx(1.0)


def test_hermite_worked_example_seed_002():
    """P(0) = (2, 20, 2), P(1) = (10, 20, 2), P'(0) = (x1, 0, 4 x1), P'(1) = (x2, 0, -2 x2),
    P(0.5) = (6, 20, 6): the seed finds x1 = x2 = 16/3."""
    import numpy as np

    from raytrace.patches import curves

    t = F(1, 2)
    m = [[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]]  # the seed's matrix
    h = [sum(F(c) * t ** (3 - k) for k, c in enumerate(col)) for col in zip(*m)]  # basis at t
    assert h == [F(1, 2), F(1, 2), F(1, 8), F(-1, 8)]
    # x: 6 = h0 2 + h1 10 + h2 x1 + h3 x2;  z: 6 = h0 2 + h1 2 + h2 4 x1 + h3 (-2) x2
    a = [[h[2], h[3]], [4 * h[2], -2 * h[3]]]
    rhs = [6 - h[0] * 2 - h[1] * 10, 6 - h[0] * 2 - h[1] * 2]
    det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    x1 = (rhs[0] * a[1][1] - a[0][1] * rhs[1]) / det
    x2 = (a[0][0] * rhs[1] - rhs[0] * a[1][0]) / det
    assert x1 == x2 == F(16, 3)
    t0, t1 = (x1, 0, 4 * x1), (x2, 0, -2 * x2)
    assert t0 == (F(16, 3), 0, F(64, 3)) and t1 == (F(16, 3), 0, F(-32, 3))
    c = curves.hermite((2, 20, 2), (10, 20, 2), [float(v) for v in t0], [float(v) for v in t1])
    assert np.abs(c.point(0.5) - (6, 20, 6)).max() < 1e-12
    assert np.abs(c.point(np.array([0.0, 1.0])) - [(2, 20, 2), (10, 20, 2)]).max() < 1e-15
    # the scene draws that curve: its tube's curve table is the same Hermite cubic
    data = _data("hermite_curve")["surface"]
    table = data[0]["curve"]
    assert table["type"] == "hermite" and table["points"] == [[2, 20, 2], [10, 20, 2]]
    assert np.abs(np.asarray(table["tangents"]) - np.asarray([t0, t1], dtype=float)).max() < 1e-14
    drawn = parse_curve(None, table, ("curve",))
    assert np.abs(drawn.point(0.5) - (6, 20, 6)).max() < 1e-12
    # its tangent legs are the Bezier control polygon's: P0 + P'(0)/3 and P1 - P'(1)/3
    legs = [d["curve"]["points"] for d in data[1:3]]
    assert np.abs(np.asarray(legs[0][1]) - drawn.segments[0][1, :3]).max() < 1e-14
    assert np.abs(np.asarray(legs[1][1]) - drawn.segments[0][2, :3]).max() < 1e-14


def test_bezier_c1_join_worked_example_seed_002():
    """Q1'(1) = Q2'(0): 3 [3 - x, 4 - y, 3 - z] = 3 [2 - 3, 6 - 4, 0 - 3] gives (4, 2, 6)."""
    import numpy as np

    data = _data("bezier_c1_join")["surface"]
    q1, q2 = (d["curve"]["points"] for d in data[:2])
    assert q1[3] == q2[0] == [3, 4, 3] and q2[1] == [2, 6, 0]
    v2 = [F(a) - (F(c) - F(b)) for a, b, c in zip(q1[3], q2[0], q2[1])]  # V3 - (V1* - V0*)
    assert v2 == [4, 2, 6] and q1[2] == [4, 2, 6]
    c1, c2 = (parse_curve(None, d["curve"], ("curve",)) for d in data[:2])
    h = 1e-6  # the project's curves: equal end derivatives (one-sided differences)
    d1 = (c1.point(1.0) - c1.point(1.0 - h)) / h
    d2 = (c2.point(h) - c2.point(0.0)) / h
    assert np.allclose(d1, 3 * np.subtract(q1[3], q1[2]), atol=1e-4)
    assert np.allclose(d2, d1, atol=1e-4) and np.allclose(c1.point(1.0), c2.point(0.0))


def test_closed_quadratic_bspline_is_the_notes_matrix_form():
    import numpy as np

    data = _data("bspline_closed_quadratic")["surface"][0]["curve"]
    v = np.asarray(data["points"], dtype=float)
    assert data["periodic"] and data["degree"] == 2 and len(v) == 6
    c = parse_curve(None, data, ("curve",))
    assert len(c.segments) == 6  # six control points, six segments
    m = np.array([[1, -2, 1], [-2, 2, 0], [1, 1, 0]]) / 2  # the notes' matrix
    t = np.linspace(0, 1, 9)
    basis = np.stack([t * t, t, np.ones_like(t)], axis=1) @ m
    starts = set()
    for i in range(6):
        seg = c.point(np.asarray(c.breaks[i]) + t * (c.breaks[i + 1] - c.breaks[i]))
        starts.add(tuple(np.round(seg[0], 12)))
        # each segment is the matrix form on three consecutive control points V(j-1), V(j), V(j+1)
        assert any(np.abs(seg - basis @ np.roll(v, -j, axis=0)[:3]).max() < 1e-12
                   for j in range(6)), i
    mids = {tuple(np.round((v[i] + v[(i + 1) % 6]) / 2, 12)) for i in range(6)}
    assert starts == mids  # segments start (and end) at the midpoints of the polygon's sides
    assert np.allclose(c.point(0.0), c.point(1.0))  # closed


def test_closed_bezier_and_moving_a_control_point():
    import numpy as np

    data = _data("bezier_closed")["surface"]
    a, b = (d["curve"]["points"] for d in data[:2])
    assert a[0] == a[-1] and b[0] == b[-1]  # first and last control points coincide: closed
    moved = [i for i in range(len(a)) if a[i] != b[i]]
    assert moved == [2]
    ca, cb = (parse_curve(None, d["curve"], ("curve",)) for d in data[:2])
    assert np.allclose(ca.point(0.0), ca.point(1.0))
    t = np.linspace(0, 1, 41)
    gap = np.linalg.norm(ca.point(t) - cb.point(t), axis=1)
    assert gap[0] == gap[-1] == 0 and gap[1:-1].min() > 0  # no local control: all of it moves


# --- `raytrace info` prints what the seeds' numbers are ------------------------------------------

def _info(name, capsys):
    from raytrace.cli import main

    assert main(["info", os.path.join(SCENES, f"{name}.toml")]) == 0
    return capsys.readouterr().out


def test_info_prints_the_section_curve_and_its_factors(capsys):
    out = _info("figure_2a", capsys)  # Sederberg's two circles: a quartic, two conics
    assert "in the plane z = 0: the curve drawn is x^4 + 2*x^2*y^2 + y^4" in out
    assert "factored: (x^2 + y^2 - 4) * (x^2 + y^2 - 4*x) = 0 (degree 2, degree 2)" in out
    out = _info("section_torus", capsys)
    assert "in the plane z = 3/20: the curve drawn is" in out


def test_info_prints_the_interpolated_sphere_s_centre_and_radius(capsys):
    assert "sphere: centre (1, 2, 3), radius 1" in _info("sphere_four_points", capsys)


def test_info_prints_the_pencils_twisted_cubic(capsys):
    out = _info("figure_10", capsys)
    assert "three pencils meet (Cramer's rule, exact): (x, y, z) = (t, t^2, t^3)" in out
    from raytrace.scene.parse_curves import pencil_cubic_text

    table = {"type": "pencils", "planes": [["x - 1", "2 x - 1"], ["y", "y - x"], ["z", "z"]]}
    # (1 + t) x = 1, y = t x, z = 0: the rational curve (1, t, 0) / (1 + t)
    assert pencil_cubic_text(None, table, ("curve",)) == \
        "(x, y, z) = (1, t, 0) / (t + 1), t in [0, 1]"


def test_a_degree_elevated_net_has_no_curve_of_base_points(capsys):
    """rational_bezier_weights' "row of 3s": weights constant along v and z quadratic in v, so
    the bicubic net's polynomials have degree 3 x 2; counted in 3 x 3 they seemed to share a
    factor (a whole curve of base points). Counted in 3 x 2: three base points at t = infinity
    (where the cubic weight row's z coefficient vanishes), implicit degree 12 - 3 = 9."""
    from raytrace.algebra.implicitize import base_points

    def values_at(par, point):  # |f_i| at ((S0 : S1), (T0 : T1)) over the largest coefficient
        (s0, s1), (t0, t1) = point
        m, n = par.degree
        out = []
        for f in par.polys:
            v, size = 0j, 0.0
            for (i, j, _), c in zip(f.monoms(), f.coeffs()):
                c = int(c.p) / int(c.q)
                v += c * s0 ** int(i) * s1 ** (m - int(i)) * t0 ** int(j) * t1 ** (n - int(j))
                size = max(size, abs(c))
            out.append(abs(v) / size / max(abs(s0), abs(s1)) ** m / max(abs(t0), abs(t1)) ** n)
        return out

    par = load_scene(os.path.join(SCENES, "rational_bezier_weights.toml")).surfaces[0] \
        .parametrization
    assert par.degree == (3, 2) and par.nominal == (3, 3)
    bp = base_points(par)
    assert (len(bp.points), bp.r, bp.implicit_degree) == (3, 3, 9)
    for p in bp.points:
        assert max(values_at(par, p.coords)) < 1e-9
    out = _info("rational_bezier_weights", capsys)
    assert "a whole curve of base points" not in out
    assert "degree 3 x 2 (the net's degree 3 x 3 is elevated" in out


def test_pencils_with_intersecting_and_skew_axes(capsys):
    """Seed 000: skew axes give a paraboloid, intersecting axes a cone (Figure 9: parallel, a
    cylinder). The quadric is P0 Q1 - P1 Q0 exactly, and each pencil's axis lies on it."""
    data = _data("pencils_axes")["surface"]
    cone, saddle = (_surface("pencils_axes", k) for k in range(2))
    for s, d in ((cone, data[0]), (saddle, data[1])):
        (p0, p1), (q0, q1) = ([parse_polynomial(v) for v in pair] for pair in d["planes"])
        assert s.polynomial * (p0 * q1 - p1 * q0).leading_coefficient() == \
            (p0 * q1 - p1 * q0) * s.polynomial.leading_coefficient()
    assert "intersecting axes: a cone" in cone.construction
    assert "skew axes" in saddle.construction
    for a, b in (t["curve"]["points"] for t in data[2:]):  # the axes lie on their quadrics
        a, b = ([F(str(v)) for v in p] for p in (a, b))  # (the decimals written)
        on = [all(v == 0 for v in _on_line(s.polynomial, a, b)) for s in (cone, saddle)]
        assert on.count(True) == 1
    # the cone: its vertex (-2, 0, 0) is a singular point (f and its gradient vanish there)
    f = cone.polynomial
    v = [_q(-2), _q(0), _q(0)]
    assert f(*v) == 0 and all(f.derivative(k)(*v) == 0 for k in range(3))
    # the paraboloid: quadratic part z (x - y) of rank 2, linear part x + y - 2 z outside its
    # span, so no centre: a hyperbolic paraboloid, not a hyperboloid
    x, y, z = (parse_polynomial(c) for c in "xyz")
    g = saddle.polynomial
    assert g == z * (x - y) + x + y - 2 * z - 2


# -- seed 002: blending functions plotted by the renderer (basis_plot) -------------------------

def _cox_de_boor(knots, i, k, t):
    """N_i,k(t) in exact fractions, straight from the recursion (0/0 = 0), t inside a span."""
    if k == 1:
        return F(1) if knots[i] <= t < knots[i + 1] else F(0)
    out = F(0)
    if knots[i + k - 1] != knots[i]:
        out += (t - knots[i]) / (knots[i + k - 1] - knots[i]) * _cox_de_boor(knots, i, k - 1, t)
    if knots[i + k] != knots[i + 1]:
        out += (knots[i + k] - t) / (knots[i + k] - knots[i + 1]) * \
            _cox_de_boor(knots, i + 1, k - 1, t)
    return out


def _plots(name):
    return [s for s in _data(name)["surface"] if s.get("type") == "basis_plot"]


@pytest.mark.parametrize("name", ["basis_uniform", "basis_nonuniform", "basis_bernstein"])
def test_basis_plot_graphs_are_the_cox_de_boor_functions_in_exact_fractions(name):
    """Every point of every plotted graph lies on its function, computed by the recursion in
    exact fractions at that point's own t; each graph covers its whole support."""
    import numpy as np

    from raytrace.patches import basis as bs

    for plot in _plots(name):
        if plot.get("basis") == "bernstein":
            n = plot["degree"]
            knots, order = [F(0)] * (n + 1) + [F(1)] * (n + 1), n + 1  # Bernstein = clamped
        else:
            knots, order = [F(repr(float(v))) for v in plot["knots"]], plot["order"]
        t0, t1 = float(knots[0]), float(knots[-1])
        frame = bs.PlotFrame(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                             t1 - t0, 1.0, (t0, t1))
        graphs = bs.bernstein_graphs(plot["degree"], frame) if plot.get("basis") == \
            "bernstein" else bs.bspline_graphs(np.array(plot["knots"], dtype=float), order, frame)
        assert len(graphs) == len(knots) - order
        for i, curves in enumerate(graphs):
            xs = []
            for c in curves:
                pts = c.point(np.linspace(0.0, 1.0, 61))
                assert np.all(np.abs(pts[:, 2]) == 0)
                for x, y in pts[:, :2]:
                    t = F(float(x)) + F(t0)
                    if t >= knots[-1]:  # (the recursion's last span is half-open)
                        t = knots[-1] - F(1, 10**12)
                    assert abs(y - float(_cox_de_boor(knots, i, order, t))) < 1e-11, \
                        (name, i, float(t), y)
                xs.append((pts[0, 0] + t0, pts[-1, 0] + t0))
            spans = [(float(a), float(b)) for a, b in zip(knots[i:i + order],
                                                        knots[i + 1:i + order + 1]) if b > a]
            assert min(a for a, _ in xs) == pytest.approx(spans[0][0], abs=1e-12)
            assert max(b for _, b in xs) == pytest.approx(spans[-1][1], abs=1e-12)
            for a, b in spans:  # every span of the support is drawn
                assert any(lo <= (a + b) / 2 <= hi for lo, hi in xs)


def test_uniform_cubic_blending_functions_are_the_seed_s_four_polynomials():
    """Seed 002, slide 41: on a span of uniform knots the four cubic functions are t^3/6,
    (-3t^3 + 3t^2 + 3t + 1)/6, (3t^3 - 6t^2 + 4)/6, (1 - t)^3/6 (t local); the plot's pieces on
    [3, 4] of the uniform knots 0..7 are exactly these, and so is the exact recursion."""
    import numpy as np

    from raytrace.patches import basis as bs

    plot = _plots("basis_uniform")[0]
    knots = plot["knots"]
    assert knots == list(range(8)) and plot["order"] == 4
    seed = {3: [0, 0, 0, F(1, 6)], 2: [F(1, 6), F(1, 2), F(1, 2), F(-1, 2)],
            1: [F(4, 6), 0, -1, F(1, 2)], 0: [F(1, 6), F(-1, 2), F(1, 2), F(-1, 6)]}
    for i, coef in seed.items():  # power coefficients in t = x - 3
        pieces = {lo: c for lo, hi, c in bs.bspline_span_polys(np.array(knots, float), 4, i)}
        assert np.abs(pieces[3.0] - np.array([float(c) for c in coef])).max() < 1e-15, i
        for j in range(1, 8):
            t = F(j, 8)
            value = sum(c * t ** p for p, c in enumerate(coef))
            assert _cox_de_boor([F(v) for v in knots], i, 4, 3 + t) == value
    t = F(3, 10)  # they sum to 1 (the seed's normalizing property)
    assert sum(_cox_de_boor([F(v) for v in knots], i, 4, 3 + t) for i in range(4)) == 1


# -- seed 001: continuity G0..G3 between separate surfaces (g_joins) ---------------------------

def test_g_joins_classified_g0_to_g3_between_surfaces_with_the_closed_form_jumps(capsys):
    """The four joins of g_joins, each between two separate surfaces, are G0, G1, G2 and G3 in
    `raytrace info`; the crease angle, the relative curvature jump and the section's curvature
    and its derivative at the middle of each join are the profiles' closed forms."""
    import math

    import numpy as np

    from raytrace.patches import continuity

    out = _info("g_joins", capsys)
    between = out[out.index("continuity between surfaces"):]
    orders = re.findall(r"surface\[(\d)\] piece 0 u=1 ~ surface\[(\d)\] piece 0 u=0: (G\d)",
                        between)
    assert orders == [("0", "1", "G0"), ("2", "3", "G1"), ("4", "5", "G2"), ("6", "7", "G3")]
    mesh = out[out.index("the four joins, mean curvature"):out.index("continuity between")]
    assert "continuity: 1 G0, 1 G1, 1 G2, 1 G3" in mesh

    scene = load_scene(os.path.join(SCENES, "g_joins.toml"))
    found = {(a, b): jt for a, b, jt in continuity.between(
        [list(s.pieces) for s in scene.surfaces[:8]], 10.0)}
    v = np.linspace(0.0, 1.0, continuity.SAMPLES)
    dq = 0.6 * (1.2 * v - 0.6)  # d/dy of 0.3 (y - 0.6)^2 along the join
    # G0: normals (0, -q', 1) and (-0.4 (1 + v/2), -q', 1)
    s = 0.4 * (1 + v / 2)
    cos = (1 + dq ** 2) / np.sqrt(1 + dq ** 2) / np.sqrt(s ** 2 + 1 + dq ** 2)
    assert found[(0, 1)].angle_degrees == pytest.approx(math.degrees(np.arccos(cos).max()),
                                                        abs=1e-6)
    # G1: normal curvatures across (direction x; z_x = 0 on the join): f''(0)(1 + v/2) over
    # sqrt(1 + q'^2), +0.6 and -0.6: the relative jump is 2
    assert found[(2, 3)].curvature_jump == pytest.approx(2.0, abs=1e-9)
    # at the middle (v = 1/2, q' = 0) the section is vertical: k = z_xx, dk/ds = -z_xxx in the
    # frame of the left patch (its inward direction is -x)
    profiles = {(0, 1): (0.6, 1.2, None, None), (2, 3): (0.6, 1.2, -0.6, None),
                (4, 5): (0.6, 1.2, 0.6, -2.4), (6, 7): (0.6, 1.2, 0.6, 1.2)}
    mid = np.array([0.5])
    for (a, b), (k_a, dk_a, k_b, dk_b) in profiles.items():
        jt = found[(a, b)]
        pa, pb = scene.surfaces[a].pieces[0].cp, scene.surfaces[b].pieces[0].cp
        frame = continuity.section_frame(pa, jt.edge_a, mid)
        ka, ha = continuity.section_curvatures(pa, jt.edge_a, mid, frame)
        assert ka[0] == pytest.approx(1.25 * k_a, abs=1e-12)
        assert ha[0] == pytest.approx(-1.25 * dk_a, abs=1e-12)
        if k_b is not None:
            kb, hb = continuity.section_curvatures(pb, jt.edge_b, mid, frame)
            assert kb[0] == pytest.approx(1.25 * k_b, abs=1e-12)
            if dk_b is not None:
                assert hb[0] == pytest.approx(-1.25 * dk_b, abs=1e-12)
    assert found[(6, 7)].g3_jump < 1e-9 < 0.5 < found[(4, 5)].g3_jump


# -- seed 002: nonperiodic B-splines of several degrees, local control, repeated points --------

def _open_knots(degree, count):
    """The nonperiodic (clamped) uniform knot vector in exact fractions, on [0, 1]."""
    spans = count - degree
    return [F(0)] * degree + [F(j, spans) for j in range(spans + 1)] + [F(1)] * degree


def _bspline_exact(points, degree, t):
    knots = _open_knots(degree, len(points))
    if t == 1:
        return [F(v) for v in points[-1]]
    ns = [_cox_de_boor(knots, i, degree + 1, t) for i in range(len(points))]
    assert sum(ns) == 1
    return [sum(n * F(repr(float(p[c]))) for n, p in zip(ns, points)) for c in range(3)]


def test_nonperiodic_bsplines_of_several_degrees_local_control_and_a_triple_point():
    import numpy as np

    surfaces = {s["name"]: s["curve"] for s in _data("bspline_degrees")["surface"]}
    ts = [F(j, 16) for j in range(17)]
    for name, data in surfaces.items():
        c = parse_curve(None, data, ("curve",))
        got = c.point(np.array([float(t) for t in ts]))
        want = np.array([[float(v) for v in _bspline_exact(data["points"], data["degree"], t)]
                         for t in ts])
        assert np.abs(got - want).max() < 1e-12, name
        # nonperiodic: the curve starts at the first control point and ends at the last
        assert np.allclose(got[0], data["points"][0], atol=1e-15)
        assert np.allclose(got[-1], data["points"][-1], atol=1e-15)
    assert {surfaces[f"degree {d}"]["degree"] for d in (1, 2, 3, 5)} == {1, 2, 3, 5}
    # local control: moving V3 changes the cubic only where N_3,4 is not zero, (t_3, t_7)
    a, b = surfaces["local control: V3 as given"], surfaces["local control: V3 moved"]
    # (overlapping curves lie 0.01 apart in z, which only orders them: compare x and y)
    assert len({p[2] for p in a["points"]}) == len({p[2] for p in b["points"]}) == 1
    moved = [i for i, (p, q) in enumerate(zip(a["points"], b["points"])) if p[:2] != q[:2]]
    assert moved == [3]
    knots = _open_knots(3, 7)
    ca, cb = parse_curve(None, a, ("curve",)), parse_curve(None, b, ("curve",))
    t = np.linspace(0.0, 1.0, 401)
    diff = np.abs(ca.point(t) - cb.point(t))[:, :2].max(axis=1)
    inside = (t > float(knots[3])) & (t < float(knots[7]))
    assert diff[~inside].max() < 1e-15 and diff[inside].min() > 0
    # a triple control point: at the knot t_6 only N_3, N_4, N_5 are non-zero, so the cubic
    # passes through the point
    triple = surfaces["V3 three times"]
    pts = triple["points"]
    assert pts[3] == pts[4] == pts[5] != pts[2] and pts[6] != pts[5]
    knots = _open_knots(3, len(pts))
    at = knots[6]
    ns = [_cox_de_boor(knots, i, 4, at) for i in range(len(pts))]
    assert [i for i, n in enumerate(ns) if n] == [3, 4, 5]
    c = parse_curve(None, triple, ("curve",))
    assert np.abs(c.point(float(at)) - np.array(pts[3])).max() < 1e-14
    once = parse_curve(None, surfaces["V3 once"], ("curve",))
    gap = np.linalg.norm(once.point(np.linspace(0, 1, 2001))[:, :2] - np.array(pts[3][:2]),
                         axis=1).min()
    assert gap > 0.1  # once, the curve does not reach it


# -- seed 002: twist and tangent vectors of bicubic Hermite patches (hermite_twist) ------------

def test_hermite_twist_and_tangent_variations_are_the_seed_s_matrix_form():
    """Each patch of hermite_twist is P(s, t) = [s^3 s^2 s 1] M_H [G]_H M_H^T [t^3 t^2 t 1]^T
    (the seed's form; its second row of M_H reads "-3 3 -2 1", garbled: the standard Hermite
    matrix has -1 there), in exact fractions; and twists w move the middle by
    w s(1 - s) t(1 - t), tilted s-tangents k by k s(1 - s), against the untwisted patch."""
    import numpy as np

    from raytrace.patches.bezier import patch_point

    mh = [[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]]
    scene = load_scene(os.path.join(SCENES, "hermite_twist.toml"))
    tables = {s["name"]: s for s in _data("hermite_twist")["surface"]}

    def exact(tab, s, t):
        p, ps, pt, pst = (tab[k] for k in ("points", "du", "dv", "twist"))
        g = [[p[0][0], p[0][1], pt[0][0], pt[0][1]], [p[1][0], p[1][1], pt[1][0], pt[1][1]],
             [ps[0][0], ps[0][1], pst[0][0], pst[0][1]], [ps[1][0], ps[1][1], pst[1][0],
                                                         pst[1][1]]]
        sv, tv = [s ** 3, s ** 2, s, 1], [t ** 3, t ** 2, t, 1]
        a = [sum(sv[r] * mh[r][c] for r in range(4)) for c in range(4)]  # [s] M_H
        b = [sum(mh[c][r] * tv[c] for c in range(4)) for r in range(4)]  # M_H^T [t]^T
        return [sum(a[i] * F(g[i][j][k]) * b[j] for i in range(4) for j in range(4))
                for k in range(3)]

    grid = [F(j, 6) for j in range(7)]
    for surface in scene.surfaces:
        tab = tables[surface.name]
        (piece,) = surface.pieces
        for s in grid:
            for t in grid:
                want = np.array([float(v) for v in exact(tab, s, t)])
                got = patch_point(piece.cp, float(s), float(t))
                assert np.abs(got - want).max() < 1e-13, (surface.name, s, t)
        # against the same patch without twists and with level s-tangents
        plain = dict(tab, twist=[[[0, 0, 0]] * 2] * 2, du=[[[2, 0, 0]] * 2] * 2)
        s, t = F(1, 3), F(1, 4)
        moved = [a - b for a, b in zip(exact(tab, s, t), exact(plain, s, t))]
        w, k = tab["twist"][0][0][2], tab["du"][0][0][2]
        assert moved == [0, 0, w * s * (1 - s) * t * (1 - t) + k * s * (1 - s)], surface.name
    assert sorted(tables) == sorted(["twist -8", "twist 0", "twist 8", "tangent z -2",
                                     "tangent z 0", "tangent z 2"])


# -- seed 001: the Coons example n = 11, m = 9 ---------------------------------------------------

def _bezier_exact(points, t):
    """A Bezier curve's point at t by de Casteljau in exact fractions."""
    pts = [[F(repr(float(c))) for c in p] for p in points]
    while len(pts) > 1:
        pts = [[(1 - t) * a + t * b for a, b in zip(p, q)] for p, q in zip(pts, pts[1:])]
    return pts[0]


def test_coons_n11_m9_is_the_seed_s_linear_coons_form_with_11_by_9_lines():
    """The patch is the seed's matrix form Q(u, v) = [(1-u) u 1] [[-P00, -P01, P(0, v)],
    [-P10, -P11, P(1, v)], [P(u, 0), P(u, 1), 0]] [(1-v) v 1]^T, in exact fractions, and takes
    the boundary curves as its edges; its parameter lines are 11 along u and 9 along v."""
    import numpy as np

    from raytrace.patches.bezier import patch_point

    data = _data("coons_n11_m9")["surface"][0]
    lines = data["isolines"]
    assert round(1 / lines["u"]) + 1 == 11 and round(1 / lines["v"]) + 1 == 9
    (piece,) = _surface("coons_n11_m9").pieces
    assert piece.cp.shape[:2] == (len(data["u0"]["points"]), len(data["v0"]["points"]))
    corner = {(i, j): _bezier_exact(data[f"v{i}"]["points"], F(j)) for i in (0, 1)
              for j in (0, 1)}
    for (i, j), p in corner.items():  # the corners meet
        assert p == _bezier_exact(data[f"u{j}"]["points"], F(i))
    grid = [F(k, 8) for k in range(9)]
    for u in grid:
        for v in grid:
            left = [1 - u, u, 1]
            right = [1 - v, v, 1]
            m = [[[-c for c in corner[(0, 0)]], [-c for c in corner[(0, 1)]],
                  _bezier_exact(data["v0"]["points"], v)],
                 [[-c for c in corner[(1, 0)]], [-c for c in corner[(1, 1)]],
                  _bezier_exact(data["v1"]["points"], v)],
                 [_bezier_exact(data["u0"]["points"], u), _bezier_exact(data["u1"]["points"],
                                                                         u), [0, 0, 0]]]
            want = [sum(left[a] * m[a][b][k] * right[b] for a in range(3) for b in range(3))
                    for k in range(3)]
            got = patch_point(piece.cp, float(u), float(v))
            assert np.abs(got - np.array([float(c) for c in want])).max() < 1e-12, (u, v)
            if v == 0:
                assert np.abs(got - np.array([float(c) for c in m[2][0]])).max() < 1e-13


# -- seed 002: conversion between representations (slides 47-49, "[V]to = [M]to^-1 [M]from [V]from")

_MH = [[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]]  # Hermite (standard)
_MB = [[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 3, 0, 0], [1, 0, 0, 0]]  # the notes' Bezier, slide 27
_MS = [[F(c, 6) for c in row]  # the notes' uniform cubic B-spline, slide 42
       for row in [[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 0, 3, 0], [1, 4, 1, 0]]]


def _convert(m_to, m_from):
    """M_to^-1 M_from in exact fractions."""
    return flint.fmpq_mat([[_q(c) for c in r] for r in m_to]).inv() * flint.fmpq_mat(
        [[_q(c) for c in r] for r in m_from])


def _rows(mat, geometry):
    """mat (4 x 4 fmpq_mat) times a 4 x 3 geometry matrix, as lists of Fractions."""
    g = flint.fmpq_mat([[_q(c) for c in row] for row in geometry])
    out = mat * g
    return [[F(int(out[i, k].p), int(out[i, k].q)) for k in range(3)] for i in range(4)]


def test_conversion_between_curve_representations_seed_002():
    """The notes' V_H = [-6 0 0 1; 6 0 0 1; 9 12 0 0; 9 12 0 0] converted with their own
    matrices: V_B = M_B^-1 M_H V_H, V_S = M_S^-1 M_H V_H, and the three tables of the scene
    (moved apart along x) are one curve."""
    import numpy as np

    vh = [[-6, 0, 0], [6, 0, 0], [9, 12, 0], [9, 12, 0]]
    vb = _rows(_convert(_MB, _MH), vh)
    vs = _rows(_convert(_MS, _MH), vh)
    assert vb == [[-6, 0, 0], [-3, 4, 0], [3, -4, 0], [6, 0, 0]]
    assert vs == [[-9, -36, 0], [-9, 12, 0], [9, -12, 0], [9, 36, 0]]
    assert _rows(_convert(_MS, _MB), vb) == vs  # the slide's "from Bezier to B-spline"
    # back again: the B-spline geometry through M_S is the same cubic as V_H through M_H
    assert _rows(_convert(_MH, _MS), vs) == vh
    tables = {s["name"]: s["curve"] for s in _data("conversion_curves")["surface"]
              if "curve" in s}
    her, bez, bsp = tables["Hermite form"], tables["Bezier form"], tables["B-spline form"]
    off_h, off_s = [-32, 0, 0], [30, 0, 0]
    assert [[F(a) - b for a, b in zip(p, off_h)] for p in her["points"]] == vh[:2]
    assert [[F(a) for a in p] for p in her["tangents"]] == vh[2:]
    assert [[F(a) for a in p] for p in bez["points"]] == vb
    assert [[F(a) - b for a, b in zip(p, off_s)] for p in bsp["points"]] == vs
    assert bsp["knots"] == list(range(8)) and bsp["degree"] == 3  # uniform: the one span [3, 4]
    for k in (0, 1):  # the tangent vectors drawn full length from P(0) and P(1)
        line = tables[f"P'({k})"]["points"]
        assert [[F(a) - b for a, b in zip(p, off_h)] for p in line] == [
            vh[k], [a + b for a, b in zip(vh[k], vh[2 + k])]]
    t = np.linspace(0, 1, 17)
    h = parse_curve(None, her, ("curve",)).point(t) - off_h
    b = parse_curve(None, bez, ("curve",)).point(t)
    s = parse_curve(None, bsp, ("curve",)).point(t) - off_s
    exact = []  # [t^3 t^2 t 1] M_H V_H in exact fractions
    for tv in (F(k, 16) for k in range(17)):
        basis = [sum(tv ** (3 - r) * _MH[r][c] for r in range(4)) for c in range(4)]
        exact.append([float(sum(basis[i] * vh[i][k] for i in range(4))) for k in range(3)])
    assert np.abs(h - exact).max() < 1e-13
    assert np.abs(b - exact).max() < 1e-13 and np.abs(s - exact).max() < 1e-12


def test_conversion_between_cubic_surface_representations_seed_002():
    """V_to = [M_to^-1 M_from] V_from [M_to^-1 M_from]^T from the scene's Hermite geometry: the
    Bezier net the renderer makes of the Hermite patch is V_B, the B-spline patch's net is V_S,
    and both surfaces are the Hermite form's (exact fractions at 7 x 7 points)."""
    import numpy as np

    from raytrace.patches.bezier import patch_point

    scene = load_scene(os.path.join(SCENES, "conversion_surfaces.toml"))
    surf = {s.name: s for s in scene.surfaces}
    tables = {s["name"]: s for s in _data("conversion_surfaces")["surface"]}
    her, bsp = tables["Hermite form"], tables["uniform B-spline form"]
    off_h, off_s = F(-11), F(11)
    p, pu, pv, puv = (her[k] for k in ("points", "du", "dv", "twist"))
    cb, cs = _convert(_MB, _MH), _convert(_MS, _MH)
    (piece,) = surf["Hermite form"].pieces
    net_b = piece.cp[..., :3] / piece.cp[..., 3:]
    for k in range(3):
        move = off_h if k == 0 else 0
        g = [[F(p[0][0][k]) - move, F(p[0][1][k]) - move, pv[0][0][k], pv[0][1][k]],
             [F(p[1][0][k]) - move, F(p[1][1][k]) - move, pv[1][0][k], pv[1][1][k]],
             [pu[0][0][k], pu[0][1][k], puv[0][0][k], puv[0][1][k]],
             [pu[1][0][k], pu[1][1][k], puv[1][0][k], puv[1][1][k]]]
        gm = flint.fmpq_mat([[_q(c) for c in row] for row in g])
        vb, vs = cb * gm * cb.transpose(), cs * gm * cs.transpose()
        for i in range(4):
            for j in range(4):
                want_b = F(int(vb[i, j].p), int(vb[i, j].q)) + move
                assert net_b[i, j, k] == float(want_b), (k, i, j)
                want_s = F(int(vs[i, j].p), int(vs[i, j].q)) + (off_s if k == 0 else 0)
                assert F(bsp["control_points"][i][j][k]) == want_s, (k, i, j)
    assert bsp["knots_u"] == bsp["knots_v"] == list(range(8))
    # the three forms are one surface: the B-spline patch is the Hermite one moved by 22 in x
    (spiece,) = surf["uniform B-spline form"].pieces
    grid = np.linspace(0, 1, 7)
    for u in grid:
        for v in grid:
            a = patch_point(piece.cp, u, v) + (off_s - off_h, 0, 0)
            assert np.abs(patch_point(spiece.cp, u, v) - a).max() < 1e-12, (u, v)


# -- seed 000: Table 2 and "Defining cubic surfaces by imposing base points" -----------------------

def _info_surface(out, name):
    """The lines `raytrace info` prints for the surface named ``name``."""
    block = re.split(rf"\] {re.escape(name)}(?::[^\n]*)?\n", out, maxsplit=1)[1]
    return block.split("\nsurface[", 1)[0]


def test_general_cubic_triangle_has_implicit_degree_9(capsys):
    """No base points, so n^2 - r = 9 (info); independently, a line in general position meets
    the patch's surface 9 times: the two plane sections through it, cubic curves in (v, w),
    have a resultant of degree 9 with 9 distinct roots (Bezout, none at infinity)."""
    out = _info_surface(_info("cubic_triangle", capsys), "cubic triangle")
    assert "rational parametrization of degree 3: 0 base point(s)" in out
    assert "implicit degree n^2 - r = 9 - 0 = 9" in out
    rows = _data("cubic_triangle")["surface"][0]["control_points"]
    ctx = flint.fmpq_mpoly_ctx.get(("v", "w"), "lex")
    v, w = ctx.gens()
    u = 1 - v - w
    fact = {(3, 0, 0): 1, (2, 1, 0): 3, (1, 2, 0): 3, (0, 3, 0): 1, (2, 0, 1): 3, (1, 1, 1): 6,
            (0, 2, 1): 3, (1, 0, 2): 3, (0, 1, 2): 3, (0, 0, 3): 1}
    patch = [ctx.from_dict({}) for _ in range(3)]
    for k, row in enumerate(rows):  # row k holds b_(3-k-j, j, k)
        for j, point in enumerate(row):
            i = 3 - k - j
            for c in range(3):
                patch[c] += fact[(i, j, k)] * _q(point[c]) * u ** i * v ** j * w ** k
    # the line through (1/3, 2/7, -1/5) along (3/11, -5/13, 7/17): two planes containing it
    p0 = [F(1, 3), F(2, 7), F(-1, 5)]
    for n1, n2 in (([F(5, 13), F(3, 11), 0], [F(7, 17), 0, F(-3, 11)]),
                   ([1, F(1, 2), F(-1, 5)], [F(-2, 3), F(1, 7), F(9, 10)])):
        a, b = (sum(_q(n[c]) * (patch[c] - _q(p0[c])) for c in range(3)) for n in (n1, n2))
        res = a.resultant(b, "w")
        coeffs = {e[0]: c for e, c in zip(res.monoms(), res.coeffs())}
        poly = flint.fmpq_poly([coeffs.get(i, 0) for i in range(max(coeffs) + 1)])
        assert poly.degree() == 9
        assert poly.gcd(poly.derivative()).degree() == 0  # 9 distinct intersections


def test_biquadratic_patch_with_five_base_points_is_a_cubic(capsys):
    """Info finds the five imposed base points and 2mn - r = 8 - 5 = 3; independently, the four
    homogeneous polynomials of the scene's net vanish at those five (s, t) exactly, no quadric
    holds the patch and exactly one cubic does (null spaces of monomials at 40 exact points)."""
    out = _info("biquadratic_five_base_points", capsys)
    patch = _info_surface(out, "biquadratic patch (Newton)")
    assert "degree 2 x 2: 5 base point(s)" in patch
    assert "implicit degree 2mn - r = 8 - 5 = 3" in patch
    found = set(re.findall(r"\(s, t\) = \((-?[\d/]+), (-?[\d/]+)\)", patch))
    bases = [(F(-1), F(2)), (F(2), F(-1)), (F(3), F(3)), (F(-2), F(-3)), (F(3, 2), F(4))]
    assert {(F(a), F(b)) for a, b in found} == set(bases)
    assert "degree 3 (base points predict 3), null space of dimension 1" in _info_surface(
        out, "its implicit cubic (Sturm)")
    data = _data("biquadratic_five_base_points")["surface"][0]
    cp, wt = data["control_points"], data["weights"]
    # homogeneous Bernstein coefficients (x w, y w, z w, w) as the renderer forms them (floats)
    hom = [[[F(float(cp[i][j][c]) * wt[i][j]) for c in range(3)] + [F(wt[i][j])]
            for j in range(3)] for i in range(3)]

    def at(s, t):
        bs = [(1 - s) ** 2, 2 * s * (1 - s), s ** 2]
        bt = [(1 - t) ** 2, 2 * t * (1 - t), t ** 2]
        return [sum(bs[i] * bt[j] * hom[i][j][c] for i in range(3) for j in range(3))
                for c in range(4)]

    for s, t in bases:
        assert at(s, t) == [0, 0, 0, 0]
    assert at(F(1, 2), F(1, 2))[3] != 0
    pts = []
    for k in range(40):
        x, y, z, w = at(F(k % 7, 6) + F(1, 13), F(k // 7, 6) + F(1, 17))
        pts.append((x / w, y / w, z / w))

    def null_dim(degree):
        mons = [(i, j, k) for i in range(degree + 1) for j in range(degree + 1 - i)
                for k in range(degree + 1 - i - j)]
        m = flint.fmpq_mat([[_q(p[0] ** i * p[1] ** j * p[2] ** k) for i, j, k in mons]
                            for p in pts])
        return len(mons) - m.rank()

    assert null_dim(2) == 0 and null_dim(3) == 1


def test_base_point_maps_to_a_line_and_the_line_of_base_points_to_the_centre(capsys):
    """Example 1's x = s(s+t-1)/W, y = t(s+t-1)/W, z = (s+t-1)/W, W = s^2 + t^2 + st - 1, in
    exact fractions: along (1 + e a, e b) the point tends to lambda (1, 0, 1) with lambda =
    (a + b) / (2a + b) (the red line); on s + t = 1 all three numerators vanish and W does not
    (the point O); the lines the scene draws lie on its quadric and pass through O (the two
    base points' lines) or meet the red line where their direction lands (the grey ones)."""
    import numpy as np

    ctx = flint.fmpq_mpoly_ctx.get(("s", "t", "e"), "lex")
    s, t, e = ctx.gens()

    def param(ss, tt):
        n = ss + tt - 1
        return [ss * n, tt * n, n], ss ** 2 + tt ** 2 + ss * tt - 1

    for a, b in ((1, 0), (1, 1), (2, -1), (-1, 3), (1, 5)):
        nums, w = param(1 + a * e, b * e)
        # every numerator and W vanish at e = 0 (a base point) to first order: the limit is
        # the ratio of the e-coefficients
        lead = []
        for p in nums + [w]:
            terms = dict(zip(p.monoms(), p.coeffs()))
            assert terms.get((0, 0, 0), 0) == 0
            lead.append(terms.get((0, 0, 1), 0))
        lam = F(a + b, 2 * a + b)
        assert [F(str(c)) / F(str(lead[3])) for c in lead[:3]] == [lam, 0, lam]
    nums, w = param(s, 1 - s)
    assert all(p == 0 for p in nums) and w != 0
    surfaces = _data("base_points_lines")["surface"]
    quadric = parse_polynomial(surfaces[0]["equation"])
    lines = {d["name"]: d["curve"]["points"] for d in surfaces if d.get("type") == "curve"}

    def on_quadric(pts):
        a, b = (np.array(p, dtype=float) for p in pts)
        for u in np.linspace(0, 1, 7):
            q = a + u * (b - a)
            assert abs(float(quadric(*[_q(F(c)) for c in q]))) < 1e-9
        return a, b

    red = on_quadric(lines["image of the base point (1, 0): x = z, y = 0"])
    blue = on_quadric(lines["image of the base point (0, 1): y = z, x = 0"])
    for a, b in (red, blue):  # both through O
        assert np.linalg.norm(np.cross(b - a, -a)) < 1e-9
    assert np.allclose(np.cross(red[1] - red[0], [1, 0, 1]), 0, atol=1e-9)
    assert np.allclose(np.cross(blue[1] - blue[0], [0, 1, 1]), 0, atol=1e-9)
    greys = [(n, p) for n, p in lines.items() if n.startswith("image of the parameter line")]
    assert len(greys) == 5
    for name, pts in greys:
        k = F(name.split("t = ")[1].split(" ")[0])
        a, b = on_quadric(pts)
        lam = float((1 + k) / (2 + k))
        meet = np.array([lam, 0, lam])  # the grey ruling passes through that point of the red line
        assert np.linalg.norm(np.cross(b - a, meet - a)) < 1e-9 * np.linalg.norm(b - a), name


def test_cubic_curves_that_cannot_bound_two_c1_cubic_triangles_seed_001():
    """At each end of the shared edge AB the three tangents are coplanar (alpha, beta exist),
    but the two corners ask for different domain quadrilaterals."""
    curves = {s["name"]: [[F(c) for c in p] for p in s["curve"]["points"]]
              for s in _data("c1_triangles_impossible")["surface"]}
    ab = curves["AB (shared edge)"]
    a_pt, b_pt = ab[0], ab[3]

    def tangent(name, at_start):
        pts = curves[name]
        if at_start:
            return [3 * (q - p) for p, q in zip(pts[0], pts[1])]
        return [3 * (q - p) for p, q in zip(pts[3], pts[2])]

    def coefficients(t_other, t_c, t_edge):
        """alpha, beta with t_other = alpha t_c + beta t_edge (exact; asserts it is possible)."""
        m = flint.fmpq_mat([[_q(t_c[k]), _q(t_edge[k])] for k in range(3)])
        rhs = flint.fmpq_mat([[_q(t_other[k])] for k in range(3)])
        x = (m.transpose() * m).inv() * (m.transpose() * rhs)
        alpha, beta = (F(int(x[i, 0].p), int(x[i, 0].q)) for i in range(2))
        assert [alpha * c + beta * d for c, d in zip(t_c, t_edge)] == t_other  # coplanar
        return alpha, beta

    assert curves["AC"][0] == curves["AD"][0] == a_pt
    assert curves["BC"][0] == curves["BD"][0] == b_pt
    assert curves["AC"][3] == curves["BC"][3] and curves["AD"][3] == curves["BD"][3]
    alpha, beta = coefficients(tangent("AD", True), tangent("AC", True), tangent(
        "AB (shared edge)", True))
    alpha_b, beta_b = coefficients(tangent("BD", True), tangent("BC", True), tangent(
        "AB (shared edge)", False))
    assert (alpha, beta) == (-1, 1) and (alpha_b, beta_b) == (F(-1, 2), F(1, 2))
    # a domain pair would give alpha_b = alpha and beta_b = 1 - alpha - beta
    assert (alpha_b, beta_b) != (alpha, 1 - alpha - beta)


def _bundle_net(bundles):
    """Exact homogeneous control points b_ijk (i, j, k the exponents of s, t, u) of the cubic
    triangle of three bundles, by Cramer's rule on the planes s Ps + t Pt + u Pu, and the forms."""
    from math import factorial

    ctx = flint.fmpq_mpoly_ctx.get(("s", "t", "u"), "lex")
    s, t, u = ctx.gens()
    rows = []
    for bundle in bundles:
        vecs = []
        for text in bundle:
            p = parse_polynomial(text)
            terms = dict(zip((tuple(int(e) for e in m) for m in p.monoms()), p.coeffs()))
            vecs.append([terms.get(m, 0) for m in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 0))])
        rows.append([s * _q(F(str(vecs[0][k]))) + t * _q(F(str(vecs[1][k])))
                     + u * _q(F(str(vecs[2][k]))) for k in range(4)])

    def det3(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))

    forms = [det3([[-r[3] if c == i else r[c] for c in range(3)] for r in rows])
             for i in range(3)] + [det3([r[:3] for r in rows])]
    net = {}
    for i in range(4):
        for j in range(4 - i):
            k = 3 - i - j
            mult = F(factorial(3), factorial(i) * factorial(j) * factorial(k))
            net[i, j, k] = [F(str(dict(zip(f.monoms(), f.coeffs())).get((i, j, k), 0))) / mult
                            for f in forms]
    return net, forms, ctx


def test_second_bundle_patch_joins_c1_is_the_same_surface_and_has_twisted_edges():
    """Seed 000: the neighbour across u = 0 over the domain vertex (1, 1, -1): its four edge
    points equal the first patch's and its next three are the de Casteljau step
    b_ij1' = b_(i+1)j0 + b_i(j+1)0 - b_ij1 (C1: the seven constrained control points); its
    forms are the first's composed with (s, t, u) = (sigma + upsilon, tau + upsilon, -upsilon)
    (the same surface); both lie on det [[Ps Pt Pu], ...] = 0; no boundary cubic is planar."""
    surfaces = _data("bundles_c1_neighbour")["surface"]
    net1, forms1, ctx = _bundle_net(surfaces[0]["planes"])
    net2, forms2, _ = _bundle_net(surfaces[1]["planes"])
    constrained = 0
    for i in range(4):
        for j in range(4 - i):
            if i + j == 3:
                assert net2[i, j, 0] == net1[i, j, 0]
                constrained += 1
            elif i + j == 2:
                assert net2[i, j, 1] == [a + b - c for a, b, c in zip(
                    net1[i + 1, j, 0], net1[i, j + 1, 0], net1[i, j, 1])]
                constrained += 1
    assert constrained == 7
    s, t, u = ctx.gens()
    for f1, f2 in zip(forms1, forms2):
        assert f2 == f1.compose(s + u, t + u, -u)
    # both patches on the implicit cubic, at exact parameter points
    from raytrace.patches.constructions import bundle_forms

    implicit, _ = bundle_forms([[parse_polynomial(p) for p in b] for b in surfaces[0]["planes"]])
    for forms in (forms1, forms2):
        for a, b in ((F(1, 3), F(1, 5)), (F(2, 7), F(3, 5)), (F(1, 9), F(1, 11))):
            vals = [F(str(f(_q(a), _q(b), _q(1 - a - b)))) for f in forms]
            assert implicit(*[_q(v / vals[3]) for v in vals[:3]]) == 0
    # the boundary cubics are twisted: their four homogeneous control points span space
    edges = {"u": [(3 - j, j, 0) for j in range(4)], "t": [(3 - k, 0, k) for k in range(4)],
             "s": [(0, 3 - k, k) for k in range(4)]}
    for net, names in ((net1, "uts"), (net2, "ts")):
        for e in names:
            m = flint.fmpq_mat([[_q(c) for c in net[idx]] for idx in edges[e]])
            assert m.det() != 0, e
    # the scene draws those edges: its curve tables are the exact edges (to double precision)
    drawn = {d["name"]: d["curve"] for d in surfaces if d.get("type") == "curve"}
    for name, net, e in (("shared edge u = 0", net1, "u"), ("first patch, edge t = 0", net1, "t"),
                         ("second patch, edge s = 0", net2, "s")):
        pts = [net[idx] for idx in edges[e]]
        sign = 1 if pts[0][3] > 0 else -1
        for p, q, w in zip(pts, drawn[name]["points"], drawn[name]["weights"]):
            assert abs(float(sign * p[3]) - w) < 1e-15
            assert max(abs(float(a / p[3]) - b) for a, b in zip(p, q)) < 1e-14
    # what `raytrace info` reports for the shared edge (its "continuity between surfaces")
    from raytrace.patches import continuity
    from raytrace.patches.pack import extent

    scene = load_scene(os.path.join(SCENES, "bundles_c1_neighbour.toml"))
    pieces = [list(s.pieces) for s in scene.surfaces[:2]]
    ((a, b, joint),) = continuity.between(pieces, max(extent(p) for p in pieces))
    assert (a, b) == (0, 1) and joint.order == "G3", continuity.describe(joint)
    # one surface reparametrized: the two normals agree to rounding (1e-12 degrees is 1.7e-14
    # rad, some 80 ulps; arccos of the cosine read one rounding of 1 as 1.2e-6 degrees)
    assert joint.angle_degrees < 1e-12 and joint.curvature_jump < 1e-12
    assert joint.g3_jump < 1e-11


def test_nurbs_fan_blades_are_one_net_turned_by_quarter_turns():
    """Seed 001's NURBS blade (our own data): blades 2-4 are blade 1 turned by k x 90 degrees
    about z, exactly; the only weights not 1 are the tip's; the built surface is clamped (its
    corners are the corner control points) and rational where the weights say."""
    import numpy as np

    from raytrace.patches.bezier import patch_point

    tables = {s["name"]: s for s in _data("nurbs_fan_blade")["surface"]}
    blade = tables["blade 1"]
    for k in (1, 2, 3):
        turned = tables[f"blade {k + 1}"]
        for row, trow in zip(blade["control_points"], turned["control_points"]):
            for p, q in zip(row, trow):
                x, y = F(p[0]), F(p[1])
                for _ in range(k):
                    x, y = -y, x
                assert [F(c) for c in q] == [x, y, F(p[2])]
        assert turned["weights"] == blade["weights"] and turned["knots_u"] == blade["knots_u"]
    weights = blade["weights"]
    assert [w for row in weights[:-1] for w in row] == [1.0] * 16
    assert weights[-1] == [1.0, 1.6, 1.6, 1.0]
    assert blade["knots_u"] == [0, 0, 0, 0, 0.5, 1, 1, 1, 1]  # 5 rows, clamped: two spans
    net = np.asarray(blade["control_points"], dtype=float)
    surface = {s.name: s for s in load_scene(os.path.join(SCENES,
                                                           "nurbs_fan_blade.toml")).surfaces}
    pieces = surface["blade 1"].pieces
    assert len(pieces) == 2
    first, last = pieces[0].cp, pieces[-1].cp
    for cp, (u, row) in ((first, (0.0, 0)), (last, (1.0, -1))):
        for v, col in ((0.0, 0), (1.0, -1)):
            assert np.abs(patch_point(cp, u, v) - net[row, col]).max() < 1e-14
    assert np.ptp(last[..., 3]) > 0.1  # the tip piece is rational
