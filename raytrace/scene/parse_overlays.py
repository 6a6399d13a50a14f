"""The ``overlay`` and ``isolines`` keys of a patch surface: its control structure drawn as
surfaces of their own, and its parameter lines.

``overlay = { points = true, net = true, hull = false, radius = "4px", net_radius = "2px",
hull_radius = "1px", color = [...], net_color = [...], hull_color = [...], size_at = "center" }``
adds, after the patch, one surface of cylinders along the edges of the control net, one of
thinner cylinders along the edges of the net's convex hull, and an algebraic sphere at each
control point (the geometry is ``raytrace.patches.overlays``). The net is the one the user
wrote: the ``control_points`` of ``bezier``, ``nurbs`` and ``bspline`` (weights ignored for
position), the rows of a ``triangular`` patch, the ``points`` of ``catmull_rom``; every other
family shows the control nets of the rational Bezier pieces it was converted to, but ``tube``
and ``swept`` show the control polygon of their ``curve`` or ``path`` (a line, Bezier, B-spline
or NURBS curve table).

A size is a number (world units) or a string ``"Npx"``: N pixels of the scene's image height,
converted with the camera as ``N * 2 z tan(fov / 2) / height`` (orthographic:
``N * camera.height / height``), z the depth along the view direction of the centre of the
net's bounding box (``size_at = "center"``) or of each point and each edge's midpoint
(``size_at = "each"``, every sphere and tube then looks the same size).
"""

from __future__ import annotations

import re

import numpy as np

from ..algebra import from_terms
from ..patches import overlays as ov
from .model import (
    AlgebraicSurface,
    Camera,
    Clip,
    ImageSettings,
    Isolines,
    Material,
    ParametricSurface,
)
from .parse_arrays import read_array
from .reader import Context, Table, type_name

OVERLAY_KEYS = ("points", "net", "hull", "radius", "net_radius", "hull_radius", "color",
                "net_color", "hull_color", "size_at")
ISOLINE_KEYS = ("u", "v", "knots", "width", "color")
#: families whose user net is read from the table (the others show their pieces' nets)
GRID_NETS = {"bezier": "control_points", "nurbs": "control_points",
             "bspline": "control_points", "catmull_rom": "points"}
#: families drawn along a curve the user wrote: the overlay shows that curve's control polygon
#: (for the curve types that have one), not the pieces (a tube's are interpolants of its sweep)
CURVE_NETS = {"tube": "curve", "swept": "path", "curve": "curve"}
POLYGON_CURVES = ("line", "bezier", "nurbs", "bspline")
PIXELS = re.compile(r"\s*(\d+(\.\d*)?|\.\d+)\s*px\s*", re.ASCII)


def read_size(t: Table, key: str, default: object) -> tuple[float, bool]:
    """(value, in pixels?) of a size: a positive number of world units or ``"Npx"``."""
    value = t.raw(key, default)
    if isinstance(value, str):
        m = PIXELS.fullmatch(value)
        if not m or float(m.group(1)) <= 0:
            raise t.error(key, f"{value!r} is not a size; give world units (a number > 0) or "
                               'pixels, e.g. "3px"')
        return float(m.group(1)), True
    return t.number(key, minimum=0, exclusive_min=True) if key in t.data else float(value), \
        False


def user_net(t: Table, kind: str, pieces) -> tuple[np.ndarray, np.ndarray]:
    """(points, edges) of the control net the table wrote (see the module's docstring)."""
    if kind in GRID_NETS:
        return ov.grid_net(read_array(t, GRID_NETS[kind], 2, 3))
    curve = t.raw(CURVE_NETS[kind]) if kind in CURVE_NETS else None
    if isinstance(curve, dict) and curve.get("type") in POLYGON_CURVES:
        key = CURVE_NETS[kind]
        return ov.polyline_net(read_array(t, (key, "points"), 1, 3, value=curve.get("points")))
    if kind == "triangular":
        rows = t.raw("control_points")
        return ov.triangle_net([read_array(t, ("control_points", k), 1, 3, value=row)
                                for k, row in enumerate(rows)])
    return ov.piece_nets(list(pieces))


def _sizes(ctx: Context, value: float, pixels: bool, at: np.ndarray,
           centre: np.ndarray | None) -> np.ndarray:
    """World sizes at the points ``at`` of a size read by :func:`read_size`."""
    camera, image = ctx_view(ctx)
    return ov.world_sizes(value, pixels, at, centre, camera, image.height)


def ctx_view(ctx: Context) -> tuple[Camera, ImageSettings]:
    """The scene's camera and image (set on the context once they are read)."""
    return ctx.view if ctx.view is not None else (Camera(), ImageSettings())


def read_overlays(ctx: Context, t: Table, surface: ParametricSurface
                  ) -> tuple[ParametricSurface | AlgebraicSurface, ...]:
    """The overlay surfaces of ``surface`` from its ``overlay`` table (none without one), in
    this order: the net's cylinders, the hull's cylinders, then one sphere per control point
    (or, without points, one per joint of the net, in the net's colour)."""
    if not t.has("overlay"):
        return ()
    o = Table(ctx, t.raw("overlay"), t.path + ("overlay",), OVERLAY_KEYS)
    show_points, show_net = o.boolean("points", True), o.boolean("net", True)
    radius, radius_px = read_size(o, "radius", "4px")
    net_radius, net_px = read_size(o, "net_radius", f"{radius / 2}px" if radius_px else
                                   radius / 2)
    each = o.string("size_at", "center", choices=("center", "each")) == "each"
    points, edges = user_net(t, surface.kind, surface.pieces)
    centre = None if each else ov.net_centre(points)
    label = surface.name or surface.kind
    point_color = o.color("color", [0.85, 0.2, 0.1])
    net_color = o.color("net_color", [0.12, 0.12, 0.12])
    out: list = []
    if show_net and len(edges):
        radii = _sizes(ctx, net_radius, net_px, ov.edge_midpoints(points, edges), centre)
        tubes = ov.net_pieces(points, edges, radii)
        if tubes:  # (none when every edge is shorter than a hundredth of its radius)
            out.append(_tubes(ctx, o, "net", tubes, net_color, f"{label} control net"))
    if o.boolean("hull", False):
        hull_radius, hull_px = read_size(o, "hull_radius", f"{net_radius / 2}px" if net_px
                                         else net_radius / 2)
        hull = ov.hull_edges(points)
        radii = _sizes(ctx, hull_radius, hull_px, ov.edge_midpoints(points, hull), centre)
        hull_color = o.color("hull_color", [0.2, 0.45, 0.85])
        tubes = ov.net_pieces(points, hull, radii)
        if tubes:
            out.append(_tubes(ctx, o, "hull", tubes, hull_color, f"{label} convex hull"))
    if show_points:
        radii = _sizes(ctx, radius, radius_px, points, centre)
        out += [_sphere(ctx, o, "points", p, r, point_color, f"{label} control point {k}")
                for k, (p, r) in enumerate(zip(points, radii))]
    elif show_net and len(edges):  # round joints
        radii = _sizes(ctx, net_radius, net_px, points, centre)
        out += [_sphere(ctx, o, "net", p, r, net_color, f"{label} control net joint {k}")
                for k, (p, r) in enumerate(zip(points, radii))]
    return tuple(out)


def _loc(ctx: Context, o: Table, key: str):
    return ctx.loc(o.path + ((key,) if key in o.data else ()))


def _tubes(ctx: Context, o: Table, key: str, pieces, color, name: str) -> ParametricSurface:
    return ParametricSurface(kind="overlay", pieces=tuple(pieces), loops=(),
                             material=Material(color=color, back_color=color),
                             loc=_loc(ctx, o, key), name=name,
                             note="exact cylinders of revolution")


def _sphere(ctx: Context, o: Table, key: str, centre, radius: float, color,
            name: str) -> AlgebraicSurface:
    # (clipped to a ball a little larger than the sphere: the Sturm tracer's interval is the
    # ray's passage through that ball only)
    poly = from_terms(ov.sphere_terms(centre, radius))
    c = tuple(float(v) for v in centre)
    return AlgebraicSurface(polynomial=poly, source=str(poly),
                            clip=Clip("sphere", lo=c, radius=1.05 * radius),
                            material=Material(color=color, back_color=color),
                            loc=_loc(ctx, o, key), name=name,
                            construction=f"control-net overlay: the sphere of radius "
                                         f"{radius:.6g} about {list(c)}")


def read_isolines(ctx: Context, t: Table, shading: str) -> Isolines | None:
    """The ``isolines`` table (or ``shading = "isolines"``'s defaults); None for neither."""
    if not t.has("isolines"):
        return Isolines() if shading == "isolines" else None
    value = t.raw("isolines")
    if value == "knots":
        return Isolines(knots=True)
    if not isinstance(value, dict):
        raise t.error("isolines", 'must be a table such as { u = 0.1, v = 0.1, width = 1.5 } '
                                  f'or "knots", not {type_name(value)}')
    i = Table(ctx, value, t.path + ("isolines",), ISOLINE_KEYS)
    d = Isolines()
    knots = i.boolean("knots", False)
    if knots and (i.has("u") or i.has("v")):
        raise i.error("u" if i.has("u") else "v", "knots = true draws the knot lines; leave "
                                                  "out the spacings u and v")
    return Isolines(u=i.number("u", d.u, minimum=0, exclusive_min=True),
                    v=i.number("v", d.v, minimum=0, exclusive_min=True),
                    width=i.number("width", d.width, minimum=0, maximum=100,
                                   exclusive_min=True),
                    color=i.color("color", list(d.color)), knots=knots)
