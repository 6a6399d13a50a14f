"""The classical CAD surfaces, each converted exactly to rational Bezier pieces.

Every function returns a list of :class:`raytrace.patches.pack.Piece`. Conversions are exact
(up to rounding): the tests compare each with its textbook formula at many (u, v).
"""

from __future__ import annotations

import math

import numpy as np

from ..algebra import gens
from .bezier import (
    elevate_to,
    homogeneous,
    power_to_bernstein,
    product_bernstein,
    segment,
)
from .curves import Curve, _circle_segments, lagrange_power
from .pack import Piece


class ConstructionError(ValueError):
    """Input a construction cannot use (the message says what to change)."""


def bilinear(p00, p10, p01, p11) -> list[Piece]:
    """S(u, v) = (1-u)(1-v) p00 + u(1-v) p10 + (1-u) v p01 + u v p11."""
    return [Piece(homogeneous([[p00, p01], [p10, p11]]))]


def plane(p0, p1, p2) -> list[Piece]:
    """The parallelogram P0 + u (P1 - P0) + v (P2 - P0) of the plane through three points."""
    p0, p1, p2 = (np.asarray(p, dtype=np.float64) for p in (p0, p1, p2))
    if np.linalg.norm(np.cross(p1 - p0, p2 - p0)) <= 1e-12 * max(
            np.linalg.norm(p1 - p0), np.linalg.norm(p2 - p0)) ** 2:
        raise ConstructionError("the three points are on one line; they span no plane")
    return bilinear(p0, p1, p2, p1 + p2 - p0)


def _matched(c0: Curve, c1: Curve) -> tuple[np.ndarray, list, list]:
    breaks = np.unique(np.concatenate([c0.breaks, c1.breaks]))
    return breaks, c0.split_at(breaks), c1.split_at(breaks)


def ruled(c0: Curve, c1: Curve) -> list[Piece]:
    """The ruled (lofted) surface S(u, v) = (1 - v) C0(u) + v C1(u).

    Rational curves with different weights are cross-multiplied,
    S = ((1-v) H0 W1 + v H1 W0) / (W0 W1), which doubles the degree in u but stays exact.
    """
    breaks, s0, s1 = _matched(c0, c1)
    pieces = []
    for i, (a, b) in enumerate(zip(s0, s1)):
        deg = max(a.shape[0], b.shape[0]) - 1
        a, b = elevate_to(a, deg), elevate_to(b, deg)
        ratio = a[:, 3] / b[:, 3]
        if not np.allclose(ratio, ratio[0], rtol=1e-14, atol=0):
            wa, wb = a[:, 3:4], b[:, 3:4]
            a, b = product_bernstein(a, wb), product_bernstein(b, wa)
        else:
            b = b * ratio[0]  # same weights up to a constant: scale to equal
        cp = np.stack([a, b], axis=1)
        pieces.append(Piece(cp, (breaks[i], breaks[i + 1], 0.0, 1.0)))
    return pieces


def tabulated(curve: Curve, vector) -> list[Piece]:
    """The tabulated cylinder: the curve swept along a vector (direction times length)."""
    v = np.asarray(vector, dtype=np.float64)
    moved = Curve([s + np.concatenate([v * s[:, 3:4], np.zeros((s.shape[0], 1))], axis=1)
                   for s in curve.segments], curve.breaks)
    return ruled(curve, moved)


def revolution(profile: Curve, axis_point, axis_direction, angle_degrees: float) -> list[Piece]:
    """The profile turned about the axis by ``angle_degrees`` (exact rational arcs).

    Each control point P of the profile sweeps the arc of its own circle; since the arc's
    control points and weights are linear in P, the tensor product is the exact surface.
    u runs along the profile, v from 0 to 1 over the angle.
    """
    a = np.asarray(axis_point, dtype=np.float64)
    k = np.asarray(axis_direction, dtype=np.float64)
    k = k / np.linalg.norm(k)
    angle = math.radians(angle_degrees)
    pieces = []
    unit = _circle_segments(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), angle)
    vbreaks = unit.breaks
    for i, seg in enumerate(profile.segments):
        pts = seg[:, :3] / seg[:, 3:4]
        w = seg[:, 3]
        rel = pts - a
        along = rel @ k
        centre = a + along[:, None] * k
        r1 = pts - centre
        r2 = np.cross(k, r1)
        arcs = [_circle_segments(centre[j], r1[j], r2[j], angle) for j in range(len(pts))]
        for s in range(len(vbreaks) - 1):
            cp = np.stack([arcs[j].segments[s] * w[j] for j in range(len(pts))])
            pieces.append(Piece(cp, (profile.breaks[i], profile.breaks[i + 1], vbreaks[s],
                                     vbreaks[s + 1])))
    return pieces


def _polynomial(curve: Curve, name: str) -> None:
    if curve.rational:
        raise ConstructionError(f"{name} is a rational curve; a linear Coons or Gordon patch "
                                "is exact only for polynomial curves (weights all 1)")


def coons(c0: Curve, c1: Curve, d0: Curve, d1: Curve) -> list[Piece]:
    """The linear Coons patch of four boundary curves: C0(u) at v = 0, C1(u) at v = 1,
    D0(v) at u = 0, D1(v) at u = 1 (the corners must match)."""
    for c, name in ((c0, "curve u0"), (c1, "curve u1"), (d0, "curve v0"), (d1, "curve v1")):
        _polynomial(c, name)
    corners = {"C0(0) = D0(0)": (c0.point(0.0), d0.point(0.0)),
               "C0(1) = D1(0)": (c0.point(1.0), d1.point(0.0)),
               "C1(0) = D0(1)": (c1.point(0.0), d0.point(1.0)),
               "C1(1) = D1(1)": (c1.point(1.0), d1.point(1.0))}
    size = max(np.ptp(np.concatenate([c.point(np.linspace(0, 1, 9)) for c in (c0, c1, d0, d1)]),
                      axis=0))
    for name, (p, q) in corners.items():
        if np.linalg.norm(p - q) > 1e-9 * max(size, 1e-300):
            raise ConstructionError(f"the boundary curves do not meet at a corner: {name} "
                                    f"fails ({list(np.round(p, 6))} vs {list(np.round(q, 6))})")
    ub, c0s, c1s = _matched(c0, c1)
    vb, d0s, d1s = _matched(d0, d1)
    p00, p10, p01, p11 = c0.point(0.0), c0.point(1.0), c1.point(0.0), c1.point(1.0)
    pieces = []
    for i in range(len(ub) - 1):
        m = max(c0s[i].shape[0], c1s[i].shape[0], 2) - 1
        a, b = elevate_to(c0s[i], m)[:, :3], elevate_to(c1s[i], m)[:, :3]
        uu = ub[i] + (ub[i + 1] - ub[i]) * np.arange(m + 1) / m  # Bernstein coefs of u
        for j in range(len(vb) - 1):
            n = max(d0s[j].shape[0], d1s[j].shape[0], 2) - 1
            c, d = elevate_to(d0s[j], n)[:, :3], elevate_to(d1s[j], n)[:, :3]
            vv = vb[j] + (vb[j + 1] - vb[j]) * np.arange(n + 1) / n
            U, V = uu[:, None, None], vv[None, :, None]
            cp = ((1 - V) * a[:, None] + V * b[:, None] + (1 - U) * c[None] + U * d[None]
                  - ((1 - U) * (1 - V) * p00 + U * (1 - V) * p10 + (1 - U) * V * p01
                     + U * V * p11))
            pieces.append(Piece(homogeneous(cp), (ub[i], ub[i + 1], vb[j], vb[j + 1])))
    return pieces


def gordon(u_curves: list[Curve], v_params, v_curves: list[Curve], u_params) -> list[Piece]:
    """The Gordon surface of a curve network: curves C_i(u) at v = v_i and D_j(v) at u = u_j,
    blended by Lagrange polynomials, S = P_u + P_v - P_uv (polynomial curves, one segment each).
    """
    for k, c in enumerate(u_curves + v_curves):
        _polynomial(c, f"network curve {k}")
        if len(c.segments) != 1:
            raise ConstructionError("Gordon network curves must be single Bezier, Lagrange or "
                                    "Hermite curves")
    vp = np.asarray(v_params, dtype=float)
    up = np.asarray(u_params, dtype=float)
    lv = [power_to_bernstein(c) for c in lagrange_power(vp).T]  # L_i(v) in Bernstein form
    lu = [power_to_bernstein(c) for c in lagrange_power(up).T]
    m = max(max(c.degree() for c in u_curves), len(up) - 1, 1)
    n = max(max(c.degree() for c in v_curves), len(vp) - 1, 1)
    cu = [elevate_to(c.segments[0], m)[:, :3] for c in u_curves]
    dv = [elevate_to(d.segments[0], n)[:, :3] for d in v_curves]
    lv_n = [elevate_to(b[:, None], n)[:, 0] for b in lv]
    lu_m = [elevate_to(b[:, None], m)[:, 0] for b in lu]
    cp = np.zeros((m + 1, n + 1, 3))
    for i, c in enumerate(cu):
        cp += c[:, None, :] * lv_n[i][None, :, None]
    for j, d in enumerate(dv):
        cp += lu_m[j][:, None, None] * d[None, :, :]
    for i, c in enumerate(u_curves):
        for j in range(len(up)):
            p = c.point(up[j])
            cp -= lu_m[j][:, None, None] * lv_n[i][None, :, None] * p
    return [Piece(homogeneous(cp))]


def hermite_patch(points, du, dv, twist) -> list[Piece]:
    """The bicubic Hermite patch from 2 x 2 corner points, u- and v-tangents and twists."""
    p, pu, pv, puv = (np.asarray(a, dtype=np.float64) for a in (points, du, dv, twist))
    cp = np.empty((4, 4, 3))
    for i, si in ((0, 1.0), (1, -1.0)):
        for j, sj in ((0, 1.0), (1, -1.0)):
            a, b = 3 * i, 3 * j  # corner index in the Bezier net
            da, db = (1 if i == 0 else -1), (1 if j == 0 else -1)
            cp[a, b] = p[i, j]
            cp[a + da, b] = p[i, j] + si * pu[i, j] / 3
            cp[a, b + db] = p[i, j] + sj * pv[i, j] / 3
            cp[a + da, b + db] = (p[i, j] + si * pu[i, j] / 3 + sj * pv[i, j] / 3
                                  + si * sj * puv[i, j] / 9)
    return [Piece(homogeneous(cp))]


_CATMULL_ROM = np.array([[0, 1, 0, 0], [-1 / 6, 1, 1 / 6, 0], [0, 1 / 6, 1, -1 / 6],
                         [0, 0, 1, 0]])


def catmull_rom(grid) -> list[Piece]:
    """The bicubic Catmull-Rom surface through an (M, N) grid of points (M, N >= 4): one
    Bezier patch per interior cell, interpolating the grid points other than the border."""
    g = np.asarray(grid, dtype=np.float64)
    rows, cols = g.shape[0], g.shape[1]
    pieces = []
    nu, nv = rows - 3, cols - 3
    for i in range(nu):
        for j in range(nv):
            block = g[i:i + 4, j:j + 4]
            cp = np.einsum("ai,bj,ijk->abk", _CATMULL_ROM, _CATMULL_ROM, block)
            pieces.append(Piece(homogeneous(cp), (i / nu, (i + 1) / nu, j / nv, (j + 1) / nv),
                                patch=i * nv + j))
    return pieces


def height_field(heights, x_range, y_range) -> list[Piece]:
    """The nonparametric Bezier patch z = s(x, y): control points evenly spaced in x and y."""
    h = np.asarray(heights, dtype=np.float64)
    m, n = h.shape[0] - 1, h.shape[1] - 1
    xs = np.linspace(x_range[0], x_range[1], m + 1)
    ys = np.linspace(y_range[0], y_range[1], n + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return [Piece(homogeneous(np.stack([X, Y, h], axis=-1)))]


def rational_patch(numerators, denominator, s_range, t_range, max_split: int = 6):
    """A rational parametric surface x = X(s, t) / W(s, t), ... over a rectangle.

    ``numerators`` are three and ``denominator`` one dict {(i, j): coefficient of s^i t^j}.
    The power basis is converted to Bernstein form on the rectangle; where a Bernstein weight
    is not positive the rectangle is split (W > 0 on the domain is required) until it is.
    """
    polys = [*numerators, denominator]
    deg_s = max(max((i for i, _ in p), default=0) for p in polys)
    deg_t = max(max((j for _, j in p), default=0) for p in polys)
    deg_s, deg_t = max(deg_s, 1), max(deg_t, 1)
    coef = np.zeros((deg_s + 1, deg_t + 1, 4))
    for k, p in enumerate(polys):
        for (i, j), c in p.items():
            coef[i, j, k] = float(c)
    pieces = []

    def bern(s0, s1, t0, t1):
        # substitute s = s0 + (s1 - s0) a, t = t0 + (t1 - t0) b, then power -> Bernstein
        ps = _affine_power(coef, s0, s1, axis=0)
        pst = _affine_power(ps, t0, t1, axis=1)
        out = power_to_bernstein(pst)
        return np.moveaxis(power_to_bernstein(np.moveaxis(out, 1, 0)), 0, 1)

    def visit(s0, s1, t0, t1, depth):
        cp = bern(s0, s1, t0, t1)
        if np.all(cp[..., 3] > 0):
            pieces.append(Piece(cp, (s0, s1, t0, t1)))
            return
        if depth >= max_split:
            raise ConstructionError("the denominator is not positive over the parameter "
                                    "domain (or too close to 0); shrink the domain")
        sm, tm = 0.5 * (s0 + s1), 0.5 * (t0 + t1)
        for a, b in ((s0, sm), (sm, s1)):
            for c, d in ((t0, tm), (tm, t1)):
                visit(a, b, c, d, depth + 1)

    visit(s_range[0], s_range[1], t_range[0], t_range[1], 0)
    return pieces


def _affine_power(coef, lo, hi, axis):
    """Power coefficients in x -> power coefficients in a where x = lo + (hi - lo) a."""
    c = np.moveaxis(coef, axis, 0)
    n = c.shape[0] - 1
    out = np.zeros_like(c)
    span = hi - lo
    for k in range(n + 1):
        for j in range(k + 1):
            out[j] += c[k] * math.comb(k, j) * lo ** (k - j) * span ** j
    return np.moveaxis(out, 0, axis)


def pencil_curve(pencils, t_range=(0.0, 1.0)) -> Curve:
    """The curve where three pencils of planes P_k(t) = (1 - t) A_k + t B_k meet (Sederberg,
    Figure 10): for each t the point solving the three plane equations, by Cramer's rule, a
    rational cubic (X, Y, Z, W) = (det M_x, det M_y, det M_z, det M) in t. ``pencils`` are three
    pairs of planes, each plane (a, b, c, d) meaning a x + b y + c z + d = 0."""
    t0, t1 = t_range
    # entries of M(t) as polynomials in the local s in [0, 1] (t = t0 + (t1 - t0) s)
    rows = []
    for a_k, b_k in pencils:
        a_k, b_k = np.asarray(a_k, dtype=float), np.asarray(b_k, dtype=float)
        at0 = a_k + t0 * (b_k - a_k)
        slope = (t1 - t0) * (b_k - a_k)
        rows.append([np.array([at0[i], slope[i]]) for i in range(4)])  # c0 + c1 s

    def det3(m):
        total = np.zeros(1)
        for j in range(3):
            minor = [[m[r][c] for c in range(3) if c != j] for r in (1, 2)]
            sub = np.polynomial.polynomial.polysub(
                np.polynomial.polynomial.polymul(minor[0][0], minor[1][1]),
                np.polynomial.polynomial.polymul(minor[0][1], minor[1][0]))
            term = np.polynomial.polynomial.polymul(m[0][j], sub)
            total = np.polynomial.polynomial.polyadd(total, term if j != 1 else -term)
        return total

    matrix = [[r[i] for i in range(3)] for r in rows]
    rhs = [-r[3] for r in rows]
    w = det3(matrix)
    coords = []
    for i in range(3):
        mi = [[rhs[r] if c == i else matrix[r][c] for c in range(3)] for r in range(3)]
        coords.append(det3(mi))
    power = np.zeros((4, 4))
    for k, poly in enumerate(coords + [w]):
        power[:len(poly), k] = poly
    cp = power_to_bernstein(power)
    if np.sum(cp[:, 3]) < 0:
        cp = -cp
    # a positive W may still have Bernstein coefficients <= 0: split until they are positive
    segments, breaks = [], [0.0]
    stack = [(0.0, 1.0, 0)]
    while stack:
        a, b, depth = stack.pop()
        piece = segment(cp, a, b)
        if np.all(piece[:, 3] > 0):
            segments.append(piece)
            breaks.append(b)
            continue
        if depth >= 10:
            raise ConstructionError("the pencils' planes become parallel for some t in the "
                                    "range (the curve runs to infinity); narrow t_range")
        m = 0.5 * (a + b)
        stack += [(m, b, depth + 1), (a, m, depth + 1)]
    return Curve(segments, np.array(breaks))


def section_up(normal) -> list[float]:
    """A section plane's default up direction: y, or z when the normal is within ~25 degrees
    of y."""
    normal = np.array(normal)
    normal /= np.linalg.norm(normal)
    return [0.0, 1.0, 0.0] if abs(normal[1]) < 0.9 else [0.0, 0.0, 1.0]


def section_frame(normal, up) -> tuple[np.ndarray, np.ndarray] | None:
    """A section plane's (up, right) unit directions in the plane of ``normal``: ``up`` made
    perpendicular to the normal; None when it is parallel to it."""
    normal = np.array(normal)
    normal /= np.linalg.norm(normal)
    up = np.array(up)
    up = up - (up @ normal) * normal
    if np.linalg.norm(up) <= 1e-9:
        return None
    up /= np.linalg.norm(up)
    return up, np.cross(up, normal)


def section_rectangle(centre, frame: tuple[np.ndarray, np.ndarray], size) -> list[Piece]:
    """The size[0] x size[1] rectangle about ``centre`` spanned by ``frame`` (section_frame)."""
    up, right = frame
    centre = np.array(centre)
    w, h = size / 2
    corners = [centre - w * right - h * up, centre + w * right - h * up,
               centre - w * right + h * up, centre + w * right + h * up]
    return bilinear(*corners)


def plane_vector(poly) -> tuple[float, float, float, float]:
    """(a, b, c, d) of the plane a x + b y + c z + d."""
    coef = {tuple(int(v) for v in m): int(c.p) / int(c.q)
            for m, c in zip(poly.monoms(), poly.coeffs())}
    return (coef.get((1, 0, 0), 0.0), coef.get((0, 1, 0), 0.0), coef.get((0, 0, 1), 0.0),
            coef.get((0, 0, 0), 0.0))


def pencil_quadric_shape(p0, p1, q0, q1) -> str:
    """Which ruled quadric two pencils of planes sweep, told by their axes (the lines
    P0 = P1 = 0 and Q0 = Q1 = 0): parallel planes, a cylinder, a cone or a skew quadric."""

    def axis(a, b):  # the line a = b = 0: a point and a direction
        na, nb = (np.array(plane_vector(x)) for x in (a, b))
        d = np.cross(na[:3], nb[:3])
        if np.linalg.norm(d) < 1e-12:
            return None, None
        m = np.stack([na[:3], nb[:3], d])
        return np.linalg.solve(m, [-na[3], -nb[3], 0.0]), d / np.linalg.norm(d)

    (pa, da), (pb, db) = axis(p0, p1), axis(q0, q1)
    if da is None or db is None:
        return "a pencil of parallel planes"
    if np.linalg.norm(np.cross(da, db)) < 1e-9:
        return "parallel axes: a cylinder"
    if abs(np.dot(np.cross(da, db), pb - pa)) < 1e-9 * max(1.0, np.linalg.norm(pb - pa)):
        return "intersecting axes: a cone"
    return "skew axes: a hyperbolic paraboloid or hyperboloid"


def pencil_quadric_terms(p0, p1, q0, q1):
    """P0 Q1 - P1 Q0 for planes given as exact polynomials: the ruled quadric swept by the
    lines where the pencils P(t) = (1-t) P0 + t P1 and Q(t) meet (Sederberg, Figure 9)."""
    return p0 * q1 - p1 * q0


def bundle_forms(bundles):
    """Three bundles of planes (each three planes as exact polynomials P_s, P_t, P_u in x, y, z)
    -> (implicit cubic det [[P_s P_t P_u], [P'_s ...], [P''_s ...]], and the homogeneous
    parametric forms (X, Y, Z, W) as cubic forms in (s, t, u), written in the polynomial ring's
    x, y, z). Sederberg, "bundles of planes"; Cramer's rule for the point where the planes
    s P_s + t P_t + u P_u of the three bundles meet."""

    def det3(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))

    implicit = det3([list(b) for b in bundles])
    s, t, u = gens()
    rows = []  # for each bundle, a(s,t,u), b, c, d as linear forms in (s, t, u)
    for bundle in bundles:
        vecs = [plane_vector(p) for p in bundle]
        rows.append([_exact(vecs[0][k]) * s + _exact(vecs[1][k]) * t + _exact(vecs[2][k]) * u
                     for k in range(4)])
    m = [[r[0], r[1], r[2]] for r in rows]
    w = det3(m)
    coords = []
    for i in range(3):
        mi = [[-r[3] if c == i else r[c] for c in range(3)] for r in rows]
        coords.append(det3(mi))
    return implicit, (*coords, w)


def _exact(v: float):
    from fractions import Fraction

    from ..algebra.poly import constant

    return constant(Fraction(v))


def bundle_patch(forms) -> np.ndarray:
    """The rational cubic triangular patch of the parametric cubic forms as a tensor patch
    (its corners as given: see :func:`bundle_rows` for the triangle's own rows)."""
    from .triangular import to_tensor

    return to_tensor(bundle_rows(forms), 3)


def bundle_rows(forms) -> list[np.ndarray]:
    """The rational cubic triangular patch of the parametric cubic forms: scene-ordered rows of
    homogeneous control points (see ``triangular``), b_ijk = c_ijk / (3! / (i! j! k!))."""
    from math import factorial

    coef = []
    for form in forms:
        table = {tuple(int(e) for e in mono): int(c.p) / int(c.q)
                 for mono, c in zip(form.monoms(), form.coeffs())}
        coef.append(table)
    rows = []
    for k in range(4):
        row = []
        for j in range(4 - k):
            i = 3 - k - j
            multinomial = factorial(3) / (factorial(i) * factorial(j) * factorial(k))
            row.append([c.get((i, j, k), 0.0) / multinomial for c in coef])
        rows.append(np.array(row))
    w = np.concatenate([r[:, 3] for r in rows])
    if np.all(w < 0):
        rows = [-r for r in rows]
    elif not np.all(w > 0):
        raise ConstructionError("the three bundles' planes become parallel over the triangle "
                                "s, t, u >= 0 (a weight is not positive): the patch runs to "
                                "infinity; move the bundles")
    return rows
