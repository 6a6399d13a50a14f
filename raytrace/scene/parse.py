"""TOML scene file -> :class:`Scene`, validating every value and naming its file and line.

This module never imports Numba or the render code: parsing is plain Python over ``tomllib``.
Unknown keys are errors (with the nearest known key suggested), as pbrt's ``ReportUnused``.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from fractions import Fraction
from typing import Any

from .. import config
from ..algebra import ExpressionError, from_terms, gens, parse_polynomial
from ..algebra.expr import parse_number
from ..algebra.poly import constant
from ..errors import SceneError
from .model import (
    AlgebraicSurface,
    Camera,
    Clip,
    FileLoc,
    ImageSettings,
    Light,
    Material,
    RegionSurface,
    Scene,
)
from .toml_lines import Path, key_lines, line_of, nesting_depth

_MISSING = object()


def _field_name(path: Path) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


class _Context:
    """The scene file being read: its path and the line of every key."""

    def __init__(self, path: str, text: str) -> None:
        self.path = path
        self.lines = key_lines(text)

    def loc(self, path: Path) -> FileLoc:
        return FileLoc(self.path, line_of(self.lines, path), _field_name(path))

    def error(self, path: Path, message: str) -> SceneError:
        loc = self.loc(path)
        return SceneError(message, self.path, loc.line, loc.field or None)


class _Table:
    """One TOML table: typed getters with defaults, and a check for unknown keys."""

    def __init__(self, ctx: _Context, data: Any, path: Path, known: tuple[str, ...]) -> None:
        if not isinstance(data, dict):
            raise ctx.error(path, f"must be a table, not {_type_name(data)}")
        self.ctx = ctx
        self.data = data
        self.path = path
        self.known = known
        unknown = [k for k in data if k not in known]
        if unknown:
            key = unknown[0]
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ctx.error(path + (key,), f"unknown key {key!r}{hint} "
                            f"(known keys: {', '.join(known)})")

    def has(self, key: str) -> bool:
        return key in self.data

    def error(self, key: str | Path, message: str) -> SceneError:
        sub = (key,) if isinstance(key, str) else key
        return self.ctx.error(self.path + sub, message)

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.ctx.error(self.path, f"missing required key {key!r}")
        return default

    def number(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
               maximum: float | None = None, exclusive_min: bool = False,
               exclusive_max: bool = False) -> float:
        value = self.raw(key, default)
        if value is None:
            return value
        return _check_number(self, (key,), value, minimum, maximum, exclusive_min, exclusive_max)

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int, maximum: int) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                raise self.error(key, f"must be a whole number without a decimal point, "
                                      f"e.g. {int(value)}")
            raise self.error(key, f"must be a whole number, not {_type_name(value)}")
        if not minimum <= value <= maximum:
            raise self.error(key, f"must be between {minimum} and {maximum}, not {value}")
        return value

    def vec3(self, key: str, default: Any = _MISSING, *, nonzero: bool = False) -> tuple:
        value = self.raw(key, default)
        return _check_vec3(self, (key,), value, nonzero=nonzero)

    def color(self, key: str, default: Any = _MISSING) -> tuple:
        value = self.raw(key, default)
        if value is None:
            return None
        vec = _check_vec3(self, (key,), value)
        if min(vec) < 0:
            raise self.error(key, f"colour components must be >= 0, not {list(vec)}")
        return vec

    def string(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] = ()) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, not {_type_name(value)}")
        if choices and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(key, f"unknown value {value!r}{hint} "
                                  f"(choose one of: {', '.join(choices)})")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, not {_type_name(value)}")
        return value


def _check_number(table: _Table, sub: Path, value: Any, minimum=None, maximum=None,
                  exclusive_min=False, exclusive_max=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise table.error(sub, f"must be a number, not {_type_name(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise table.error(sub, f"{str(value)[:12]}... is too large for double precision") \
            from None
    if not math.isfinite(value):
        raise table.error(sub, f"must be a finite number, not {value}")
    if minimum is not None and (value < minimum or (exclusive_min and value == minimum)):
        op = ">" if exclusive_min else ">="
        raise table.error(sub, f"must be {op} {minimum:g}, not {value:g}")
    if maximum is not None and (value > maximum or (exclusive_max and value == maximum)):
        op = "<" if exclusive_max else "<="
        raise table.error(sub, f"must be {op} {maximum:g}, not {value:g}")
    return value


def _check_vec3(table: _Table, sub: Path, value: Any, nonzero: bool = False) -> tuple:
    if not isinstance(value, list) or len(value) != 3:
        raise table.error(sub, f"must be a list of 3 numbers, e.g. [1.0, 0.0, 0.0], "
                               f"not {_type_name(value)}")
    vec = tuple(_check_number(table, sub + (i,), v) for i, v in enumerate(value))
    if max(abs(v) for v in vec) > config.MAX_COORDINATE:
        raise table.error(sub, f"{list(vec)} is beyond {config.MAX_COORDINATE:g}, more than "
                               "double precision can trace; rescale the scene to smaller "
                               "numbers")
    if nonzero and not any(vec):
        raise table.error(sub, "must not be the zero vector")
    return vec


# -- sections -----------------------------------------------------------------------------------

def _camera(ctx: _Context, data: Any) -> Camera:
    t = _Table(ctx, data, ("camera",), ("position", "look_at", "up", "fov", "projection",
                                         "height", "near", "far"))
    d = Camera()
    cam = Camera(
        position=t.vec3("position", list(d.position)),
        look_at=t.vec3("look_at", list(d.look_at)),
        up=t.vec3("up", list(d.up), nonzero=True),
        fov=t.number("fov", d.fov, minimum=0, maximum=180, exclusive_min=True,
                     exclusive_max=True),
        projection=t.string("projection", d.projection, choices=("perspective", "orthographic")),
        height=t.number("height", d.height, minimum=0, exclusive_min=True),
        near=t.number("near", None, minimum=0, exclusive_min=True),
        far=t.number("far", None, minimum=0, exclusive_min=True),
    )
    view = [b - a for a, b in zip(cam.position, cam.look_at)]
    length = math.hypot(*view)  # (hypot: no underflow or overflow of the squares)
    if length == 0:
        raise t.error("look_at", "is the same point as camera.position; the camera needs "
                                 "a direction to look in")
    up_len = math.hypot(*cam.up)
    cross = (view[1] * cam.up[2] - view[2] * cam.up[1], view[2] * cam.up[0] - view[0] *
             cam.up[2], view[0] * cam.up[1] - view[1] * cam.up[0])
    if math.hypot(*cross) <= 1e-9 * length * up_len:
        raise t.error("up", f"{list(cam.up)} is parallel to the view direction "
                            f"look_at - position; choose an up vector across it, e.g. "
                            f"[0, 0, 1] or [0, 1, 0]")
    if cam.near is not None and cam.far is not None and cam.near >= cam.far:
        raise t.error("far", f"must be greater than camera.near ({cam.near:g})")
    return cam


def check_image_size(width: int, height: int,
                     max_bytes: int = config.DEFAULT_MAX_IMAGE_BYTES) -> str | None:
    """A message if the image buffers would not fit in ``max_bytes``; None if they fit."""
    need = width * height * config.IMAGE_BYTES_PER_PIXEL
    if need > max_bytes:
        return (f"a {width}x{height} image needs {need / 2**30:.1f} GiB of buffers, more than "
                f"the limit of {max_bytes / 2**30:.1f} GiB; render smaller or raise the limit "
                f"with --max-memory")
    return None


def _image(ctx: _Context, data: Any) -> ImageSettings:
    t = _Table(ctx, data, ("image",), ("width", "height", "samples", "background"))
    d = ImageSettings()
    image = ImageSettings(
        width=t.integer("width", d.width, minimum=1, maximum=1 << 20),
        height=t.integer("height", d.height, minimum=1, maximum=1 << 20),
        samples=t.integer("samples", d.samples, minimum=1, maximum=config.MAX_SAMPLES),
        background=t.color("background", list(d.background)),
    )
    message = check_image_size(image.width, image.height)
    if message:
        raise t.error("width", message)
    return image


def _light(ctx: _Context, data: Any, index: int) -> Light:
    path = ("light", index)
    if not isinstance(data, dict):
        raise ctx.error(path, f"must be a table, not {_type_name(data)}")
    kinds = ("point", "directional", "ambient")
    kind_table = _Table(ctx, {"type": data.get("type", "point")}, path, ("type",))
    kind = kind_table.string("type", choices=kinds)
    keys = {"point": ("type", "position", "color", "intensity", "shadows"),
            "directional": ("type", "direction", "color", "intensity", "shadows"),
            "ambient": ("type", "color", "intensity")}[kind]
    t = _Table(ctx, data, path, keys)
    d = Light(kind)
    return Light(
        kind=kind,
        position=t.vec3("position") if kind == "point" else d.position,
        direction=t.vec3("direction", nonzero=True) if kind == "directional" else d.direction,
        color=t.color("color", list(d.color)),
        intensity=t.number("intensity", d.intensity, minimum=0),
        shadows=t.boolean("shadows", True) if kind != "ambient" else False,
    )


def _clip(ctx: _Context, t: _Table) -> Clip:
    if not t.has("clip"):
        return Clip("none")
    c = _Table(ctx, t.raw("clip"), t.path + ("clip",), ("box", "sphere"))
    if len(c.data) != 1:
        raise c.error((), "give exactly one of box = [[x0, y0, z0], [x1, y1, z1]] or "
                          "sphere = { center = [x, y, z], radius = r }")
    if c.has("box"):
        box = c.raw("box")
        if not isinstance(box, list) or len(box) != 2:
            raise c.error("box", "must be two corners, e.g. [[-1, -1, -1], [1, 1, 1]]")
        lo = _check_vec3(c, ("box", 0), box[0])
        hi = _check_vec3(c, ("box", 1), box[1])
        if any(a >= b for a, b in zip(lo, hi)):
            raise c.error("box", f"is empty: the first corner {list(lo)} must be below the "
                                 f"second {list(hi)} in x, y and z")
        return Clip("box", lo=lo, hi=hi)
    s = _Table(ctx, c.raw("sphere"), c.path + ("sphere",), ("center", "radius"))
    return Clip("sphere", lo=s.vec3("center"),
                radius=s.number("radius", minimum=0, exclusive_min=True))


# ASCII digits only (\d alone matches any script's digits)
_RATIONAL = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?(\s*/\s*\d+)?\s*", re.ASCII)


def _coefficients(ctx: _Context, t: _Table):
    rows = t.raw("coefficients")
    if not isinstance(rows, list) or not rows:
        raise t.error("coefficients", "must be a non-empty list of [c, i, j, k] rows meaning "
                                      "c x^i y^j z^k")
    terms: dict[tuple[int, int, int], Fraction] = {}
    for n, row in enumerate(rows):
        sub = ("coefficients", n)
        if not isinstance(row, list) or len(row) != 4:
            raise t.error(sub, f"must be a row [c, i, j, k], not {_type_name(row)}")
        c = row[0]
        if isinstance(c, str):
            if not _RATIONAL.fullmatch(c) or len(c) > config.MAX_NUMBER_DIGITS:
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
            c = Fraction(_check_number(t, sub + (0,), c)) if not isinstance(c, int) or \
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


_SURFACE_KEYS = ("type", "name", "equation", "coefficients", "clip", "color", "back_color",
                 "factor_colors", "ambient", "diffuse", "specular", "shininess", "front")


def _factor_colors(t: _Table):
    if not t.has("factor_colors"):
        return None
    value = t.raw("factor_colors")
    if value == "auto":
        return "auto"
    if not isinstance(value, list) or not value:
        raise t.error("factor_colors", 'must be "auto" or a list of colours, one per distinct '
                                       "factor in the order `raytrace info` prints them")
    colors = tuple(_check_vec3(t, ("factor_colors", i), v) for i, v in enumerate(value))
    for i, c in enumerate(colors):
        if min(c) < 0:
            raise t.error(("factor_colors", i), f"colour components must be >= 0, not "
                                                f"{list(c)}")
    return colors


def _material(t: _Table) -> Material:
    d = Material()
    return Material(
        color=t.color("color", list(d.color)),
        back_color=t.color("back_color", None),
        factor_colors=_factor_colors(t) if "factor_colors" in t.known else None,
        ambient=t.number("ambient", d.ambient, minimum=0),
        diffuse=t.number("diffuse", d.diffuse, minimum=0),
        specular=t.number("specular", d.specular, minimum=0),
        shininess=t.number("shininess", d.shininess, minimum=0, maximum=1e4),
    )


def _surface(ctx: _Context, data: Any, index: int):
    path = ("surface", index)
    if not isinstance(data, dict):
        raise ctx.error(path, f"must be a table, not {_type_name(data)}")
    from . import parse_patches  # (imports this module: a cycle at load time otherwise)

    if data.get("type") in ("step", "iges", "3dm"):  # a CAD file: a tuple, one per face
        from .parse_cad import parse_cad_surface
        return parse_cad_surface(ctx, data, path)
    kind = _Table(ctx, {"type": data.get("type", "algebraic")}, path, ("type",)).string(
        "type", choices=("algebraic", "region", "interpolated", "implicitized", "pencils",
                         "bundles")
        + tuple(parse_patches.FAMILIES))
    if kind == "bundles":
        return _bundles(ctx, data, path)
    if kind == "region":
        return _region(ctx, data, path)
    if kind == "implicitized":
        return _implicitized(ctx, data, path)
    if kind == "interpolated":
        return _interpolated(ctx, data, path)
    if kind == "pencils":
        return _pencils(ctx, data, path)
    if kind != "algebraic":
        t = _Table(ctx, data, path, parse_patches.COMMON_KEYS + parse_patches.FAMILY_KEYS[kind])
        return parse_patches.parse_patch_surface(ctx, t, kind, _material(t))
    t = _Table(ctx, data, path, _SURFACE_KEYS)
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
        poly = _coefficients(ctx, t)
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
        polynomial=poly, source=source, clip=_clip(ctx, t), material=_material(t),
        loc=ctx.loc(path + (field,)), name=t.string("name", ""),
        front=t.string("front", "positive", choices=("positive", "negative")))


_REGION_KEYS = ("type", "name", "condition", "clip", "color", "factor_colors", "cap_color",
                "ambient", "diffuse", "specular", "shininess")


def _region(ctx: _Context, data: Any, path: Path) -> RegionSurface:
    """A solid: where a boolean tree of inequalities holds, inside a clip box or sphere."""
    from ..algebra.region import parse_condition

    t = _Table(ctx, data, path, _REGION_KEYS)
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
    material = _material(t)
    return RegionSurface(
        condition=tree, source=text, clip=_clip(ctx, t), material=material,
        cap_color=t.color("cap_color", [min(1.0, 0.5 + 0.5 * c) for c in material.color]),
        loc=ctx.loc(path + ("condition",)), name=t.string("name", ""))


_INTERPOLATED_KEYS = tuple(k for k in _SURFACE_KEYS if k not in ("equation", "coefficients")) \
    + ("degree", "basis", "points", "curves")


def _interpolated(ctx: _Context, data: Any, path: Path) -> AlgebraicSurface:
    """A surface computed from the points (and curves, by Bezout's count) it must contain."""
    from ..algebra.interpolate import InterpolationError, curve_points, interpolate, monomial_basis
    from .parse_patches import parse_curve

    t = _Table(ctx, data, path, _INTERPOLATED_KEYS)
    if t.has("basis"):
        raw = t.raw("basis")
        if not isinstance(raw, list) or not raw:
            raise t.error("basis", "must be a list of polynomials, e.g. [\"x^2 + y^2 + z^2\", "
                                   "\"x\", \"y\", \"z\", \"1\"]")
        basis = []
        for i, text in enumerate(raw):
            if not isinstance(text, str):
                raise t.error(("basis", i), f"must be a string, not {_type_name(text)}")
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
        vec = _check_vec3(t, ("points", i), p)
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
    return _computed(ctx, t, path, poly, note)


def _computed(ctx: _Context, t: _Table, path: Path, poly, construction: str) -> AlgebraicSurface:
    """An algebraic surface whose equation a construction computed (interpolation, pencils,
    bundles, implicitization): the common keys read from ``t``, ``construction`` for info."""
    return AlgebraicSurface(
        polynomial=poly, source=str(poly), clip=_clip(ctx, t), material=_material(t),
        loc=ctx.loc(path + ("type",)), name=t.string("name", ""),
        front=t.string("front", "positive", choices=("positive", "negative")),
        construction=construction)


def _pencils(ctx: _Context, data: Any, path: Path) -> AlgebraicSurface:
    """The ruled quadric P0 Q1 - P1 Q0 of two pencils of planes (Sederberg, Figure 9)."""
    import numpy as np

    from .parse_patches import parse_pencils, plane_vector

    t = _Table(ctx, data, path, tuple(k for k in _SURFACE_KEYS
                                      if k not in ("equation", "coefficients")) + ("planes",))
    (p0, p1), (q0, q1) = parse_pencils(t, "planes", 2)
    poly = p0 * q1 - p1 * q0
    if poly.is_zero() or poly.total_degree() < 1:
        raise t.error("planes", "the two pencils are the same pencil: they sweep no surface")

    def axis(a, b):  # the line a = b = 0: a point and a direction
        na, nb = (np.array(plane_vector(x)) for x in (a, b))
        d = np.cross(na[:3], nb[:3])
        if np.linalg.norm(d) < 1e-12:
            return None, None
        m = np.stack([na[:3], nb[:3], d])
        return np.linalg.solve(m, [-na[3], -nb[3], 0.0]), d / np.linalg.norm(d)

    (pa, da), (pb, db) = axis(p0, p1), axis(q0, q1)
    if da is None or db is None:
        shape = "a pencil of parallel planes"
    elif np.linalg.norm(np.cross(da, db)) < 1e-9:
        shape = "parallel axes: a cylinder"
    elif abs(np.dot(np.cross(da, db), pb - pa)) < 1e-9 * max(1.0, np.linalg.norm(pb - pa)):
        shape = "intersecting axes: a cone"
    else:
        shape = "skew axes: a hyperbolic paraboloid or hyperboloid"
    return _computed(ctx, t, path, poly, f"two pencils of planes, P0 Q1 - P1 Q0 ({shape})")


def _bundles(ctx: _Context, data: Any, path: Path) -> AlgebraicSurface:
    """The cubic of three bundles of planes: the 3 x 3 determinant of their planes."""
    from ..patches.constructions import bundle_forms
    from .parse_patches import parse_bundles

    t = _Table(ctx, data, path, tuple(k for k in _SURFACE_KEYS
                                      if k not in ("equation", "coefficients")) + ("planes",))
    poly, _ = bundle_forms(parse_bundles(t))
    if poly.is_zero() or poly.is_constant():
        raise t.error("planes", "the bundles are degenerate: their determinant is constant")
    return _computed(ctx, t, path, poly, "three bundles of planes: det [[Ps Pt Pu], "
                                         "[P's P't P'u], [P''s P''t P''u]]")


def _implicitized(ctx: _Context, data: Any, path: Path) -> AlgebraicSurface:
    """The implicit equation of a rational patch (``patch = { type = ..., ... }``), moved by
    ``offset``: the whole algebraic surface the patch is a piece of."""
    from ..algebra.implicitize import ImplicitizationError, implicitize
    from . import parse_patches

    t = _Table(ctx, data, path, tuple(k for k in _SURFACE_KEYS if k not in (
        "equation", "coefficients")) + ("patch", "offset"))
    if not t.has("patch"):
        raise ctx.error(path, 'an implicitized surface needs patch = { type = "bilinear", ... } '
                              "(any patch with one rational parametrization)")
    raw = t.raw("patch")
    if not isinstance(raw, dict):
        raise t.error("patch", f"must be a table, not {_type_name(raw)}")
    sub = path + ("patch",)
    kind = _Table(ctx, {"type": raw.get("type")}, sub, ("type",)).string(
        "type", choices=tuple(parse_patches.FAMILIES))
    pt = _Table(ctx, raw, sub, ("type",) + parse_patches.FAMILY_KEYS[kind])
    patch = parse_patches.parse_patch_surface(ctx, pt, kind, Material())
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
    return _computed(ctx, t, path, poly, note)


def _array_of_tables(ctx: _Context, top: dict, key: str) -> list:
    value = top.get(key, [])
    if isinstance(value, dict):
        raise ctx.error((key,), f"write [[{key}]] (an array of tables), not [{key}]")
    if not isinstance(value, list):
        raise ctx.error((key,), f"must be a list of [[{key}]] tables, not {_type_name(value)}")
    return value


def parse_scene_text(text: str, path: str = "<string>") -> Scene:
    """Parse scene TOML ``text``; ``path`` is used in error messages."""
    text = text.removeprefix("\ufeff")  # a byte-order mark: allowed, and says nothing
    depth, line = nesting_depth(text)
    if depth > config.MAX_TOML_NESTING:
        raise SceneError(f"arrays or tables nested {depth} deep (at most "
                         f"{config.MAX_TOML_NESTING})", path, line)
    try:
        top = tomllib.loads(text)
    except ValueError as exc:  # (an integer of more than 4300 digits is a bare ValueError)
        if not isinstance(exc, tomllib.TOMLDecodeError):
            raise SceneError(f"TOML value out of range: {str(exc).split(';')[0]}; write "
                             "long numbers in a coefficient string with an exponent, e.g. "
                             '"1e400"', path) from None
        raise _syntax_error(exc, path) from None
    ctx = _Context(path, text)
    _Table(ctx, top, (), ("camera", "image", "light", "surface"))
    camera = _camera(ctx, top.get("camera", {}))
    image = _image(ctx, top.get("image", {}))
    lights = tuple(_light(ctx, d, i) for i, d in enumerate(_array_of_tables(ctx, top, "light")))
    surfaces = tuple(_surface(ctx, d, i)
                     for i, d in enumerate(_array_of_tables(ctx, top, "surface")))
    surfaces = tuple(f for s in surfaces for f in (s if isinstance(s, tuple) else (s,)))
    if not surfaces:
        raise SceneError("the scene has no [[surface]]; add one, e.g. [[surface]] "
                         "equation = \"x^2 + y^2 + z^2 - 1\"", path)
    if not lights:  # a sensible default: a light over the camera's shoulder
        lights = (Light("point", position=_over_shoulder(camera)),)
    if not any(light.kind == "ambient" for light in lights):
        lights = lights + (Light("ambient", intensity=0.1),)
    return Scene(path=path, camera=camera, image=image, lights=lights, surfaces=surfaces)


def _syntax_error(exc: ValueError, path: str) -> SceneError:
    message = str(exc)
    m = re.search(r"\(at line (\d+), column (\d+)\)", message)
    line = int(m.group(1)) if m else None
    if m:
        message = message[:m.start()].rstrip() + f" (column {m.group(2)})"
    return SceneError(f"TOML syntax error: {message}", path, line)


def _over_shoulder(camera: Camera) -> tuple:
    view = [b - a for a, b in zip(camera.position, camera.look_at)]
    dist = math.sqrt(sum(v * v for v in view))
    up_len = math.sqrt(sum(u * u for u in camera.up))
    return tuple(p + 0.5 * dist * u / up_len for p, u in zip(camera.position, camera.up))


def load_scene(path: str) -> Scene:
    """Read and validate the scene file at ``path``.

    Raises :class:`raytrace.errors.SceneError` with file, line and field on any problem.
    """
    import os
    import stat
    try:  # a FIFO or a device would block or never end: only regular files are read
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
            raise SceneError("is not a regular file (a pipe or a device?); give a scene file",
                             path)
    except OSError:
        pass  # (open() below names the reason)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(config.MAX_SCENE_BYTES + 1)
    except FileNotFoundError:
        raise SceneError("no such scene file; check the path", path) from None
    except IsADirectoryError:
        raise SceneError("is a folder, not a scene file", path) from None
    except OSError as exc:
        raise SceneError(f"cannot read the scene file: {exc.strerror}", path) from None
    if len(raw) > config.MAX_SCENE_BYTES:
        raise SceneError(f"scene file is larger than {config.MAX_SCENE_BYTES >> 20} MiB (reading "
                         "TOML takes about a second per MiB); split large nets or meshes into "
                         "several surfaces, or raise config.MAX_SCENE_BYTES", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise SceneError("scene file is not UTF-8 text", path, line) from None
    return parse_scene_text(text, path)
