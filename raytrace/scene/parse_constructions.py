"""[[surface]] tables of the algebraic surfaces a construction computes ->
:class:`AlgebraicSurface`: interpolated (through points and curves), pencils and bundles of
planes, implicitized patches. The mathematics is in ``raytrace.algebra`` and
``raytrace.patches.constructions``; this module reads the keys and names file, line and field
in every error."""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from .. import config
from ..algebra import ExpressionError, gens, parse_polynomial
from ..algebra.poly import constant
from ..patches.constructions import bundle_forms, pencil_quadric_shape
from .model import AlgebraicSurface, Material
from .parse_algebraic import computed_surface
from .parse_curves import parse_curve
from .parse_patches import parse_patch_surface
from .parse_planes import parse_bundles, parse_pencils
from .reader import Context, Table, check_vec3, type_name


def read_interpolated(ctx: Context, t: Table) -> AlgebraicSurface:
    """A surface computed from the points (and curves, by Bezout's count) it must contain."""
    from ..algebra.interpolate import InterpolationError, curve_points, interpolate, monomial_basis

    path = t.path
    if t.has("basis"):
        raw = t.raw("basis")
        if not isinstance(raw, list) or not raw:
            raise t.error("basis", "must be a list of polynomials, e.g. [\"x^2 + y^2 + z^2\", "
                                   "\"x\", \"y\", \"z\", \"1\"]")
        basis = []
        for i, text in enumerate(raw):
            if not isinstance(text, str):
                raise t.error(("basis", i), f"must be a string, not {type_name(text)}")
            try:
                basis.append(parse_polynomial(text))
            except ExpressionError as exc:
                raise t.error(("basis", i), str(exc)) from None
        degree = max(b.total_degree() for b in basis)
    else:
        degree = t.integer("degree", minimum=1, maximum=min(config.MAX_DEGREE, 12))
        basis = monomial_basis(degree)
    points = []
    for i, p in enumerate(t.raw("points", [])):
        vec = check_vec3(t, ("points", i), p)
        points.append(tuple(Fraction(v) for v in vec))
    curves = t.raw("curves", [])
    if not isinstance(curves, list):
        raise t.error("curves", "must be a list of curve tables")
    for i, c in enumerate(curves):
        curve = parse_curve(ctx, c, path + ("curves", i))
        if len(curve.segments) != 1:
            raise t.error(("curves", i), "an interpolated curve must be one algebraic piece "
                                         "(a line, Bezier, Lagrange, Hermite or single-span "
                                         "curve, or an arc of at most 90 degrees)")
        m = curve.segments[0].shape[0] - 1
        # Bezout: a degree-m curve meets a degree-n surface in m n points unless it lies on it
        for q in curve_points(curve.segments[0], m * degree + 1):
            if q not in points:  # points shared by curves count once
                points.append(q)
    if len(points) > 4 * len(basis) + 64:  # more is never needed; bounds the exact solve
        raise t.error("points", f"{len(points)} conditions for {len(basis)} coefficients; at "
                                f"most {4 * len(basis) + 64} are accepted (only {len(basis) - 1} "
                                "can be independent)")
    try:
        result = interpolate(points, basis)
    except InterpolationError as exc:
        raise t.error("points" if t.has("points") else "curves", str(exc)) from None
    poly = result.polynomial
    note = (f"interpolated: {len(points)} points, {result.conditions} independent conditions on "
            f"{len(basis)} coefficients, null space of dimension {result.nullity}"
            + (" (not unique: the first basis vector is drawn)" if result.nullity > 1 else "")
            + f"; largest residual {result.residual:.1e}")
    return computed_surface(ctx, t, path, poly, note)


def read_pencils(ctx: Context, t: Table) -> AlgebraicSurface:
    """The ruled quadric P0 Q1 - P1 Q0 of two pencils of planes (Sederberg, Figure 9)."""
    path = t.path
    (p0, p1), (q0, q1) = parse_pencils(t, "planes", 2)
    poly = p0 * q1 - p1 * q0
    if poly.is_zero() or poly.total_degree() < 1:
        raise t.error("planes", "the two pencils are the same pencil: they sweep no surface")
    shape = pencil_quadric_shape(p0, p1, q0, q1)
    return computed_surface(ctx, t, path, poly, f"two pencils of planes, P0 Q1 - P1 Q0 ({shape})")


def read_bundles(ctx: Context, t: Table) -> AlgebraicSurface:
    """The cubic of three bundles of planes: the 3 x 3 determinant of their planes."""
    path = t.path
    poly, _ = bundle_forms(parse_bundles(t))
    if poly.is_zero() or poly.is_constant():
        raise t.error("planes", "the bundles are degenerate: their determinant is constant")
    return computed_surface(ctx, t, path, poly, "three bundles of planes: det [[Ps Pt Pu], "
                                         "[P's P't P'u], [P''s P''t P''u]]")


def read_implicitized(ctx: Context, t: Table, families: Mapping[str, Any]) -> AlgebraicSurface:
    """The implicit equation of a rational patch (``patch = { type = ..., ... }``), moved by
    ``offset``: the whole algebraic surface the patch is a piece of. ``families``: the
    registry's patch families by name (``surface_types.SurfaceType``: their own keys and
    reader)."""
    from ..algebra.implicitize import ImplicitizationError, implicitize

    path = t.path
    if not t.has("patch"):
        raise ctx.error(path, 'an implicitized surface needs patch = { type = "bilinear", ... } '
                              "(any patch with one rational parametrization)")
    raw = t.raw("patch")
    if not isinstance(raw, dict):
        raise t.error("patch", f"must be a table, not {type_name(raw)}")
    sub = path + ("patch",)
    kind = Table(ctx, {"type": raw.get("type")}, sub, ("type",)).string(
        "type", choices=tuple(families))
    family = families[kind]
    pt = Table(ctx, raw, sub, ("type",) + family.family_keys)
    patch = parse_patch_surface(ctx, pt, kind, Material(), family.build)
    if patch.parametrization is None:
        raise t.error(("patch", "type"), f"a {kind} surface here is not one rational patch; "
                                         "use bezier (one patch), bilinear, plane, triangular, "
                                         "rational or bundle_patch")
    try:
        found = implicitize(patch.parametrization)
    except ImplicitizationError as exc:
        raise t.error("patch", str(exc)) from None
    poly = found.polynomial
    if t.has("offset"):
        dx, dy, dz = (Fraction(repr(float(v))) for v in t.vec3("offset"))
        x, y, z = gens()
        poly = poly.compose(x - constant(dx), y - constant(dy), z - constant(dz))
    note = (f"implicitized {kind} patch: degree {found.degree} (base points predict "
            f"{found.predicted}), null space of dimension {found.nullity}")
    return computed_surface(ctx, t, path, poly, note)
