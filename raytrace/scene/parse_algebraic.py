"""[[surface]] tables of the algebraic kinds -> :class:`AlgebraicSurface` or
:class:`RegionSurface`: an equation or coefficient rows, a solid's condition, and the keys every
algebraic surface shares (clip volume, material, front). Every error names file, line and field.
"""

from __future__ import annotations

import re
from fractions import Fraction

from .. import config
from ..algebra import ExpressionError, from_terms, parse_polynomial
from ..algebra.expr import parse_number
from .model import AlgebraicSurface, Clip, Intersection, Material, RegionSurface
from .reader import Context, Table, check_number, check_vec3, type_name
from .toml_lines import Path


def read_clip(ctx: Context, t: Table, condition: bool = True) -> Clip:
    """The clip table: a box or a sphere, and (on surfaces, ``condition``) a boolean
    condition keeping only the part of the surface where it holds."""
    if not t.has("clip"):
        return Clip("none")
    keys = ("box", "sphere", "condition") if condition else ("box", "sphere")
    c = Table(ctx, t.raw("clip"), t.path + ("clip",), keys)
    volumes = [k for k in ("box", "sphere") if c.has(k)]
    if len(volumes) > 1 or not c.data:
        raise c.error((), "give one of box = [[x0, y0, z0], [x1, y1, z1]] or sphere = "
                          "{ center = [x, y, z], radius = r }"
                          + (', and/or condition = "..."' if condition else ""))
    cut = {}
    if c.has("condition"):
        from ..algebra.region import parse_condition

        text = c.string("condition")
        try:
            tree = parse_condition(text)
        except ExpressionError as exc:
            raise c.error("condition", str(exc)) from None
        cut = dict(condition=tree, condition_source=text,
                   condition_loc=ctx.loc(c.path + ("condition",)))
    if c.has("box"):
        box = c.raw("box")
        if not isinstance(box, list) or len(box) != 2:
            raise c.error("box", "must be two corners, e.g. [[-1, -1, -1], [1, 1, 1]]")
        lo = check_vec3(c, ("box", 0), box[0])
        hi = check_vec3(c, ("box", 1), box[1])
        if any(a >= b for a, b in zip(lo, hi)):
            raise c.error("box", f"is empty: the first corner {list(lo)} must be below the "
                                 f"second {list(hi)} in x, y and z")
        return Clip("box", lo=lo, hi=hi, **cut)
    if c.has("sphere"):
        s = Table(ctx, c.raw("sphere"), c.path + ("sphere",), ("center", "radius"))
        return Clip("sphere", lo=s.vec3("center"),
                    radius=s.number("radius", minimum=0, exclusive_min=True), **cut)
    return Clip("none", **cut)


def read_intersections(ctx: Context, t: Table) -> tuple[Intersection, ...]:
    """``intersections = [{ with = "g", width = 2, color = [...] }, { surface = "name" }]``:
    the curves where other surfaces meet this one, drawn on it."""
    if not t.has("intersections"):
        return ()
    items = t.raw("intersections")
    if not isinstance(items, list) or not items:
        raise t.error("intersections", 'must be a list of tables such as { with = "z - 0.5" } '
                                       'or { surface = "name" }')
    out = []
    for i, item in enumerate(items):
        c = Table(ctx, item, t.path + ("intersections", i), ("with", "surface", "width", "color"))
        if c.has("with") == c.has("surface"):
            raise c.error((), 'give one of with = "equation" (the other surface g = 0) or '
                              'surface = "name" (another surface of the scene)')
        poly, name = None, ""
        if c.has("with"):
            source = c.string("with")
            try:
                poly = parse_polynomial(source)
            except ExpressionError as exc:
                raise c.error("with", str(exc)) from None
            if poly.is_constant():
                raise c.error("with", "is a constant: it defines no surface to meet")
            field = "with"
        else:
            name = source = c.string("surface")
            field = "surface"
        out.append(Intersection(poly, name, source,
                                c.number("width", 2.0, minimum=0, exclusive_min=True,
                                         maximum=1000),
                                c.color("color", [0.05, 0.05, 0.05]),
                                ctx.loc(c.path + (field,))))
    return tuple(out)


# ASCII digits only (\d alone matches any script's digits)
RATIONAL = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?(\s*/\s*\d+)?\s*", re.ASCII)


def read_coefficients(ctx: Context, t: Table):
    rows = t.raw("coefficients")
    if not isinstance(rows, list) or not rows:
        raise t.error("coefficients", "must be a non-empty list of [c, i, j, k] rows meaning "
                                      "c x^i y^j z^k")
    terms: dict[tuple[int, int, int], Fraction] = {}
    for n, row in enumerate(rows):
        sub = ("coefficients", n)
        if not isinstance(row, list) or len(row) != 4:
            raise t.error(sub, f"must be a row [c, i, j, k], not {type_name(row)}")
        c = row[0]
        if isinstance(c, str):
            if not RATIONAL.fullmatch(c) or len(c) > config.MAX_NUMBER_DIGITS:
                raise t.error(sub + (0,), f"{c!r} is not a number such as 3, -0.25 or '1/3'")
            num, _, den = c.partition("/")
            try:  # (the exponent is checked before 10**exponent is built)
                num, den = parse_number(num.strip().lstrip("+")), Fraction(den.strip() or 1)
            except ExpressionError as exc:
                raise t.error(sub + (0,), str(exc)) from None
            if den == 0:
                raise t.error(sub + (0,), "division by zero")
            c = num / den
        else:
            c = Fraction(check_number(t, sub + (0,), c)) if not isinstance(c, int) or \
                isinstance(c, bool) else Fraction(c)
        bits = max(abs(c.numerator).bit_length(), c.denominator.bit_length())
        if bits > config.MAX_COEFFICIENT_BITS:
            raise t.error(sub + (0,), f"a coefficient of {bits} bits is too large (at most "
                                      f"{config.MAX_COEFFICIENT_BITS})")
        exps = []
        for k in (1, 2, 3):
            e = row[k]
            if isinstance(e, bool) or not isinstance(e, int) or e < 0:
                raise t.error(sub + (k,), f"exponents must be whole numbers >= 0, not {e!r}")
            if e > config.MAX_DEGREE:
                raise t.error(sub + (k,), f"exponent {e} exceeds the supported maximum degree "
                                          f"{config.MAX_DEGREE}")
            exps.append(e)
        if sum(exps) > config.MAX_DEGREE:
            raise t.error(sub, f"term degree {sum(exps)} exceeds the supported maximum "
                               f"{config.MAX_DEGREE}")
        key = tuple(exps)
        terms[key] = terms.get(key, Fraction(0)) + c
    return from_terms(terms)


def read_algebraic(ctx: Context, t: Table) -> AlgebraicSurface:
    """A surface given by its equation (or its coefficient rows): f(x, y, z) = 0."""
    path = t.path
    if t.has("equation") == t.has("coefficients"):
        raise ctx.error(path, "give exactly one of equation = \"...\" or coefficients = "
                              "[[c, i, j, k], ...]")
    if t.has("equation"):
        text = t.string("equation")
        try:
            poly = parse_polynomial(text)
        except ExpressionError as exc:
            raise t.error("equation", str(exc)) from None
        source, field = text, "equation"
    else:
        poly = read_coefficients(ctx, t)
        source, field = "coefficients", "coefficients"
    if poly.is_zero():
        raise t.error(field, "is the zero polynomial, which holds everywhere; it defines "
                             "no surface")
    if poly.is_constant():
        raise t.error(field, "is a non-zero constant, which holds nowhere; it defines "
                             "no surface")
    if poly.total_degree() > config.MAX_DEGREE:
        raise t.error(field, f"degree {poly.total_degree()} exceeds the supported maximum "
                             f"{config.MAX_DEGREE}")
    return AlgebraicSurface(
        polynomial=poly, source=source, clip=read_clip(ctx, t), material=read_material(t),
        loc=ctx.loc(path + (field,)), name=t.string("name", ""),
        front=t.string("front", "positive", choices=("positive", "negative")),
        intersections=read_intersections(ctx, t))


def read_factor_colors(t: Table):
    if not t.has("factor_colors"):
        return None
    value = t.raw("factor_colors")
    if value == "auto":
        return "auto"
    if not isinstance(value, list) or not value:
        raise t.error("factor_colors", 'must be "auto" or a list of colours, one per distinct '
                                       "factor in the order `raytrace info` prints them")
    colors = tuple(check_vec3(t, ("factor_colors", i), v) for i, v in enumerate(value))
    for i, c in enumerate(colors):
        if min(c) < 0:
            raise t.error(("factor_colors", i), f"colour components must be >= 0, not "
                                                f"{list(c)}")
    return colors


def read_material(t: Table) -> Material:
    d = Material()
    return Material(
        color=t.color("color", list(d.color)),
        back_color=t.color("back_color", None),
        factor_colors=read_factor_colors(t) if "factor_colors" in t.known else None,
        ambient=t.number("ambient", d.ambient, minimum=0),
        diffuse=t.number("diffuse", d.diffuse, minimum=0),
        specular=t.number("specular", d.specular, minimum=0),
        shininess=t.number("shininess", d.shininess, minimum=0, maximum=1e4),
    )


def read_region(ctx: Context, t: Table) -> RegionSurface:
    """A solid: where a boolean tree of inequalities holds, inside a clip box or sphere."""
    from ..algebra.region import parse_condition

    path = t.path
    if not t.has("condition"):
        raise ctx.error(path, 'a region needs condition = "...", an inequality such as '
                              '"x^2 + y^2 + z^2 < 1" or a tree of them joined by and, or, '
                              'xor, not')
    text = t.string("condition")
    try:
        tree = parse_condition(text)
    except ExpressionError as exc:
        raise t.error("condition", str(exc)) from None
    if not t.has("clip"):
        raise ctx.error(path, "a region is a solid and needs a clip volume to cut it open: "
                              "clip = { box = [[x0, y0, z0], [x1, y1, z1]] } or clip = "
                              "{ sphere = { center = [x, y, z], radius = r } }")
    material = read_material(t)
    return RegionSurface(
        condition=tree, source=text, clip=read_clip(ctx, t, condition=False), material=material,
        cap_color=t.color("cap_color", [min(1.0, 0.5 + 0.5 * c) for c in material.color]),
        loc=ctx.loc(path + ("condition",)), name=t.string("name", ""))


def computed_surface(ctx: Context, t: Table, path: Path, poly,
                     construction: str) -> AlgebraicSurface:
    """An algebraic surface whose equation a construction computed (interpolation, pencils,
    bundles, implicitization): the common keys read from ``t``, ``construction`` for info."""
    return AlgebraicSurface(
        polynomial=poly, source=str(poly), clip=read_clip(ctx, t), material=read_material(t),
        loc=ctx.loc(path + ("type",)), name=t.string("name", ""),
        front=t.string("front", "positive", choices=("positive", "negative")),
        construction=construction, intersections=read_intersections(ctx, t))
