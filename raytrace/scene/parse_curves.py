"""Curve tables -> exact rational Bezier segments (``raytrace.patches.curves``): lines, Bezier,
NURBS and B-spline, Hermite, Lagrange, arcs and the cubic where three pencils of planes meet, in
space or (for trims) in the (u, v) domain; expression curves (x, y, z functions of s, fitted by
polynomials for the constructions, followed exactly by sweeps and tubes); and the paths a sweep
follows. This one reader serves every surface that takes a curve. Every error names file, line
and field."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import config
from ..algebra import ExpressionError
from ..algebra.numeric import parse_function
from ..patches import constructions as cons
from ..patches import curves as cv
from ..patches import nurbs as nb
from ..patches import sweep as sw
from .parse_arrays import check_degenerate, read_array, read_degree, read_range, read_weights
from .parse_planes import parse_pencils
from .reader import Context, Table, type_name

CURVE_KEYS = {
    "line": ("type", "points"),
    "bezier": ("type", "points", "weights"),
    "nurbs": ("type", "points", "weights", "degree", "knots", "periodic"),
    "bspline": ("type", "points", "degree", "knots", "periodic"),
    "hermite": ("type", "points", "tangents"),
    "lagrange": ("type", "points", "params"),
    "arc": ("type", "center", "normal", "radius", "start", "angle"),
    "pencils": ("type", "planes", "t_range"),
    "expression": ("type", "x", "y", "z", "s_range"),
}


def parse_curve(ctx: Context, data: Any, path: tuple, dim: int = 3) -> cv.Curve:
    """A curve table (3-D, or 2-D with dim = 2 for trims) -> exact Bezier segments."""
    if not isinstance(data, dict):
        raise ctx.error(path, f"must be a curve table such as {{ type = \"bezier\", points = "
                              f"[...] }}, not {type_name(data)}")
    kind_t = Table(ctx, {"type": data.get("type", "")}, path, ("type",))
    kind = kind_t.string("type", choices=tuple(CURVE_KEYS))
    t = Table(ctx, data, path, CURVE_KEYS[kind])
    if kind == "expression":
        if dim != 3:
            raise t.error("type", "expression curves live in space; use a polygon or a "
                                  "spline curve in the (u, v) domain")
        try:
            return cv.expression(_expression_fn(t))
        except cv.CurveError as exc:
            raise t.error("x", str(exc)) from None
    if kind == "pencils":
        if dim != 3:
            raise t.error("type", "pencil curves live in space, not in the (u, v) domain")
        pencils = parse_pencils(t, "planes", 3)
        planes = [tuple(cons.plane_vector(p) for p in pair) for pair in pencils]
        try:
            return cons.pencil_curve(planes, read_range(t, "t_range", [0.0, 1.0]))
        except cons.ConstructionError as exc:
            raise t.error("planes", str(exc)) from None
    if kind == "arc":
        if dim != 3:
            raise t.error("type", "use a nurbs curve for circles in the (u, v) domain")
        radius = t.number("radius", minimum=0, exclusive_min=True)
        angle = t.number("angle", 360.0, minimum=0, maximum=360, exclusive_min=True)
        normal = t.vec3("normal", [0.0, 0.0, 1.0], nonzero=True)
        start = t.vec3("start", [1.0, 0.0, 0.0], nonzero=True)
        if cv.parallel(normal, start):
            raise t.error("start", "is parallel to the normal; give a direction in the "
                                   "circle's plane")
        return cv.arc(t.vec3("center", [0.0, 0.0, 0.0]), normal, radius, start, angle)
    pts = read_array(t, "points", 1, dim)
    if dim == 2:
        pts = np.concatenate([pts, np.zeros((len(pts), 1))], axis=1)
    need = {"line": 2, "hermite": 2}.get(kind)
    if need and len(pts) != need:
        raise t.error("points", f"a {kind} curve takes exactly {need} points, not {len(pts)}")
    if len(pts) < 2:
        raise t.error("points", "a curve needs at least 2 points")
    check_degenerate(t, "points", pts)
    if kind == "line":
        return cv.line(pts[0], pts[1])
    if kind == "hermite":
        tan = read_array(t, "tangents", 1, dim)
        if len(tan) != 2:
            raise t.error("tangents", "give the two end tangents [[...], [...]]")
        if dim == 2:
            tan = np.concatenate([tan, np.zeros((2, 1))], axis=1)
        return cv.hermite(pts[0], pts[1], tan[0], tan[1])
    if kind == "lagrange":
        if len(pts) - 1 > config.PATCH_MAX_DEGREE:
            raise t.error("points", f"at most {config.PATCH_MAX_DEGREE + 1} points")
        params = None
        if t.has("params"):
            params = read_array(t, "params", 1, None)
            if params.shape != (len(pts),):
                raise t.error("params", f"needs one parameter per point ({len(pts)})")
            if np.any(np.diff(params) <= 0):
                raise t.error("params", "parameters must increase strictly")
            params = (params - params[0]) / (params[-1] - params[0])
        return cv.lagrange(pts, params)
    weights = read_weights(t, pts.shape) if kind != "bspline" else None
    if kind == "bezier":
        if len(pts) - 1 > config.PATCH_MAX_DEGREE:
            raise t.error("points", f"degree {len(pts) - 1} is above the supported "
                                    f"{config.PATCH_MAX_DEGREE}")
        return cv.bezier(pts, weights)
    degree = read_degree(t, "degree")[0] if t.has("degree") else min(3, len(pts) - 1)
    periodic = t.boolean("periodic", False)
    if degree > len(pts) - 1:
        raise t.error("degree", f"degree {degree} needs at least {degree + 1} points")
    knots = None
    if t.has("knots"):
        if periodic:
            raise t.error("knots", "a periodic curve uses uniform knots; leave knots out")
        knots = read_array(t, "knots", 1, None)
    try:
        return cv.nurbs(pts, degree, knots, weights, periodic)
    except nb.KnotError as exc:
        raise t.error("knots", str(exc)) from None


def curve_of(ctx: Context, t: Table, key: str) -> cv.Curve:
    """The curve table under ``key``."""
    return parse_curve(ctx, t.raw(key), t.path + (key,))


def curves_of(ctx: Context, t: Table, key: str, count: int | None = None) -> list[cv.Curve]:
    """The list of curve tables under ``key`` (``count`` of them, if given)."""
    value = t.raw(key)
    if not isinstance(value, list) or (count and len(value) != count) or not value:
        want = f"{count} curve tables" if count else "a list of curve tables"
        raise t.error(key, f"must be {want}, not {type_name(value)}")
    return [parse_curve(ctx, c, t.path + (key, i)) for i, c in enumerate(value)]


def _expression_fn(t: Table) -> sw.PathFn:
    """The function s in [0, 1] -> (n, 3) of an expression curve's table: x, y, z (default
    "0") in s, the functions of the safe numeric parser, s running over ``s_range``."""
    fns = []
    for axis in "xyz":
        text = t.string(axis, "0")
        try:
            fns.append(parse_function(text, "s"))
        except ExpressionError as exc:
            raise t.error(axis, str(exc)) from None
    lo, hi = read_range(t, "s_range", [0.0, 1.0])
    path = sw.expression_path(*fns)
    if (lo, hi) == (0.0, 1.0):
        return path
    return lambda s: path(lo + (hi - lo) * np.asarray(s, dtype=np.float64))


def path_of(ctx: Context, t: Table, key: str) -> sw.PathFn:
    """A path: a curve table, or { type = "expression", x = "...", y = "...", z = "...",
    s_range = [0, 1] } in s (functions of the safe numeric parser), followed exactly."""
    data = t.raw(key)
    if isinstance(data, dict) and data.get("type") == "expression":
        return _expression_fn(Table(ctx, data, t.path + (key,), CURVE_KEYS["expression"]))
    return sw.curve_path(parse_curve(ctx, data, t.path + (key,)))


def fit_notes(*curves: cv.Curve) -> str:
    """The representation note of a surface built from these curves: "exact", or how close
    the polynomial fits of its expression curves are."""
    notes = [c.note for c in curves if c.note]
    return "; ".join(notes) if notes else "exact"


def pencil_cubic_text(ctx: Context, data: Any, path: tuple) -> str | None:
    """For a ``pencils`` curve table, its exact parametric cubic (Cramer's rule over Q) as text,
    "(x, y, z) = (X(t), Y(t), Z(t)) / W(t), t in [t0, t1]" (for ``raytrace info``); None for
    any other curve table. The table has been read (and checked) already."""
    from fractions import Fraction

    if not isinstance(data, dict) or data.get("type") != "pencils":
        return None
    t = Table(ctx, data, path, CURVE_KEYS["pencils"])
    pencils = parse_pencils(t, "planes", 3)

    def vector(poly):  # (a, b, c, d) of a x + b y + c z + d, exactly
        coef = {tuple(int(v) for v in m): Fraction(int(c.p), int(c.q))
                for m, c in zip(poly.monoms(), poly.coeffs())}
        return [coef.get(k, Fraction(0)) for k in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 0))]

    def mul(a, b):
        out = [Fraction(0)] * (len(a) + len(b) - 1)
        for i, x in enumerate(a):
            for j, y in enumerate(b):
                out[i + j] += x * y
        return out

    def add(a, b, sign=1):
        n = max(len(a), len(b))
        return [(a[i] if i < len(a) else 0) + sign * (b[i] if i < len(b) else 0)
                for i in range(n)]

    def det3(m):
        total = [Fraction(0)]
        for j in range(3):
            r1 = [m[1][c] for c in range(3) if c != j]
            r2 = [m[2][c] for c in range(3) if c != j]
            minor = add(mul(r1[0], r2[1]), mul(r1[1], r2[0]), -1)
            total = add(total, mul(m[0][j], minor), -1 if j == 1 else 1)
        return total

    rows = []
    for p0, p1 in pencils:  # entries a(t) = a0 (1 - t) + a1 t as [c0, c1]
        a0, a1 = vector(p0), vector(p1)
        rows.append([[a0[i], a1[i] - a0[i]] for i in range(4)])
    matrix = [r[:3] for r in rows]
    rhs = [[-c for c in r[3]] for r in rows]
    w = det3(matrix)
    coords = [det3([[rhs[r] if c == i else matrix[r][c] for c in range(3)] for r in range(3)])
              for i in range(3)]

    def trim(p):
        p = list(p)
        while len(p) > 1 and p[-1] == 0:
            p.pop()
        return p

    coords, w = [trim(c) for c in coords], trim(w)
    if len(w) == 1 and w[0] != 0:  # a polynomial curve: divide through
        coords, w = [[c / w[0] for c in p] for p in coords], [Fraction(1)]

    def text(p):
        terms = []
        for k in range(len(p) - 1, -1, -1):
            c = p[k]
            if c == 0:
                continue
            mag = abs(c)
            power = "" if k == 0 else ("t" if k == 1 else f"t^{k}")
            body = str(mag) if not power else (power if mag == 1 else f"{mag} {power}")
            terms.append(("-" if c < 0 else "+", body))
        if not terms:
            return "0"
        out = ("-" if terms[0][0] == "-" else "") + terms[0][1]
        for sign, body in terms[1:]:
            out += f" {sign} {body}"
        return out

    lo, hi = read_range(t, "t_range", [0.0, 1.0])
    xyz = ", ".join(text(c) for c in coords)
    where = f"t in [{lo:g}, {hi:g}]"
    if w == [1]:
        return f"(x, y, z) = ({xyz}), {where}"
    return f"(x, y, z) = ({xyz}) / ({text(w)}), {where}"
