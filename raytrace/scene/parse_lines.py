"""Curves drawn on their own, and plots of basis functions: ``type = "curve"`` and
``type = "basis_plot"``.

A ``curve`` is any curve table (the reader of parse_curves.py: lines, Bezier, B-spline, NURBS,
Hermite, Lagrange, arcs, the twisted cubic of three pencils, expressions such as a helix) drawn
as a line ``width`` wide: a tube of radius width / 2 (world units, or ``"Npx"`` pixels at each
point's own depth) with round joints at its ends and kinks (``raytrace.patches.lines``), shaded
flat: its colour under any light (ambient weight 1 / the scene's ambient light, no diffuse, no
specular). Seen from any side a tube's outline is the curve offset by its radius, so the line
is exact and has the same width everywhere in the picture.

A ``basis_plot`` draws the graphs of the Bernstein polynomials B_i,n or of the B-spline blending
functions N_i,k of a knot vector (``raytrace.patches.basis``) as such lines in the plane z =
origin z, t to the right (x) and the value up (y), with the t axis, the value axis up to 1 and a
tick at each distinct knot (one tick length per multiplicity); view it with an orthographic
camera looking down z. Each function is a surface of its own (``id.surface``), then its joints,
then the axes.
"""

from __future__ import annotations

import numpy as np

from ..patches import basis as bs
from ..patches import curves as cv
from ..patches import lines as ln
from ..patches import overlays as ov
from ..patches.pack import Piece
from .model import AlgebraicSurface, Clip, Material, ParametricSurface
from .parse_arrays import read_array
from .parse_curves import curve_of
from .parse_overlays import ctx_view, read_overlays, read_size
from .reader import Context, Table

CURVE_KEYS = ("type", "name", "curve", "width", "color", "overlay")
BASIS_KEYS = ("type", "name", "basis", "degree", "order", "knots", "origin", "size", "t_range",
              "width", "colors", "axes", "axis_color", "axis_width")
#: the default colours of a plot's functions, in turn
PALETTE = ((0.85, 0.25, 0.2), (0.2, 0.5, 0.85), (0.25, 0.65, 0.3), (0.85, 0.6, 0.15),
           (0.6, 0.3, 0.75), (0.15, 0.65, 0.7), (0.8, 0.35, 0.6), (0.45, 0.45, 0.45))


def flat_material(ctx: Context, color) -> Material:
    """A material that shows ``color`` itself: the ambient light's weight that cancels its
    intensity, nothing from the other lights."""
    ambient = max(ctx.ambient)
    color = tuple(float(c) for c in color)
    return Material(color=color, back_color=color, ambient=1.0 / ambient if ambient > 0 else 1.0,
                    diffuse=0.0, specular=0.0)


def _radius_fn(ctx: Context, width: float, pixels: bool) -> ln.RadiusFn:
    camera, image = ctx_view(ctx)
    return ln.radius_function(width, pixels, camera, image.height)


def _drawn(ctx: Context, t: Table, curves: list[cv.Curve], radius: ln.RadiusFn, material,
           name: str, key: str = "type") -> tuple:
    """The line surface of ``curves`` and one sphere per joint."""
    pieces, error, joints = [], 0.0, []
    for c in curves:
        d = ln.draw(c, radius)
        pieces += [Piece(p.cp, p.domain, p.kind, len(pieces) + i)
                   for i, p in enumerate(d.pieces)]
        error, joints = max(error, d.error), joints + d.joints
    if not pieces:
        raise t.error(key, "the curve has no length to draw")
    loc = ctx.loc(t.path + (key,))
    notes = "; ".join(c.note for c in curves if c.note)
    line = ParametricSurface(kind="curve", pieces=tuple(pieces), loops=(), material=material,
                             loc=loc, name=name,
                             note=f"a line: its tube interpolated within {error:.2g} of the "
                                  f"true tube" + (f"; {notes}" if notes else ""))
    spheres = []
    for k, (p, r) in enumerate(joints):
        c = tuple(float(v) for v in p)
        spheres.append(AlgebraicSurface(
            polynomial=_sphere(c, r), source="sphere", material=material, loc=loc,
            clip=Clip("sphere", lo=c, radius=1.05 * r), name=f"{name} joint {k}",
            construction=f"a round joint of the line: the sphere of radius {r:.6g} about "
                         f"{list(c)}"))
    return (line,) + tuple(spheres)


def _sphere(centre, radius: float):
    from ..algebra import from_terms

    return from_terms(ov.sphere_terms(centre, radius))


def read_curve(ctx: Context, t: Table) -> tuple:
    """``type = "curve"``: the line, its joints, then its overlay (the control polygon)."""
    curve = curve_of(ctx, t, "curve")
    width, pixels = read_size(t, "width", "2px")
    name = t.string("name", "")
    material = flat_material(ctx, t.color("color", [0.1, 0.1, 0.1]))
    surfaces = _drawn(ctx, t, [curve], _radius_fn(ctx, width, pixels), material,
                      name or "curve", "curve")
    return surfaces + read_overlays(ctx, t, surfaces[0])


def read_basis_plot(ctx: Context, t: Table) -> tuple:
    """``type = "basis_plot"``: each basis function's graph (and its joints), then the axes."""
    kind = t.string("basis", "bspline", choices=("bspline", "bernstein"))
    if kind == "bernstein":
        for key in ("order", "knots"):
            if t.has(key):
                raise t.error(key, "a Bernstein plot takes degree = n only")
        degree = t.integer("degree", 3, minimum=1, maximum=20)
        knots = bs.bernstein_knots(degree)
        label = f"B_{{i}},{degree}"
    else:
        if t.has("degree"):
            raise t.error("degree", "a B-spline plot takes order = k (degree k - 1), as the "
                                    "seed writes N_i,k")
        order = t.integer("order", 4, minimum=1, maximum=10)
        knots = read_array(t, "knots", 1, None)
        if any(b < a for a, b in zip(knots[:-1], knots[1:])):
            raise t.error("knots", "knots must not decrease")
        if len(knots) < order + 1:
            raise t.error("knots", f"order {order} needs at least {order + 1} knots, not "
                                   f"{len(knots)}")
        most = bs.largest_multiplicity(knots)
        if most > order:
            raise t.error("knots", f"a knot repeated {most} times; at most the order "
                                   f"({order})")
        label = f"N_{{i}},{order}"
    lo, hi = (float(knots[0]), float(knots[-1]))
    if t.has("t_range"):
        from .parse_arrays import read_range

        lo, hi = read_range(t, "t_range")
    size = read_array(t, "size", 1, None) if t.has("size") else np.array([4.0, 2.0])
    if size.shape != (2,) or np.any(size <= 0):
        raise t.error("size", "must be [width, height], both > 0")
    frame = bs.PlotFrame(np.asarray(t.vec3("origin", [0.0, 0.0, 0.0]), dtype=np.float64),
                         np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                         float(size[0]), float(size[1]), (lo, hi))
    graphs = bs.bernstein_graphs(degree, frame) if kind == "bernstein" else \
        bs.bspline_graphs(knots, order, frame)
    colors = [tuple(c) for c in read_array(t, "colors", 1, 3)] if t.has("colors") else PALETTE
    width, pixels = read_size(t, "width", "2px")
    radius = _radius_fn(ctx, width, pixels)
    name = t.string("name", "")
    out: list = []
    for i, curves in enumerate(graphs):
        out += _drawn(ctx, t, curves, radius, flat_material(ctx, colors[i % len(colors)]),
                      (f"{name} " if name else "") + label.format(i=i), "knots"
                      if t.has("knots") else "type")
    if t.boolean("axes", True):
        aw, apx = read_size(t, "axis_width", f"{width / 2}px" if pixels else width / 2)
        axes = bs.axes(frame, knots)
        out += _drawn(ctx, t, axes, _radius_fn(ctx, aw, apx),
                      flat_material(ctx, t.color("axis_color", [0.2, 0.2, 0.2])),
                      (f"{name} " if name else "") + "axes", "axes" if t.has("axes")
                      else "type")[:1]
    return tuple(out)
