"""[[surface]] tables of the parametric families -> :class:`ParametricSurface` (validated, and
converted to rational Bezier pieces by ``raytrace.patches``). Every error names file, line and
field, like the rest of the parser."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import config
from ..algebra import ExpressionError, parse_polynomial
from ..algebra import implicitize as implicit
from ..patches import constructions as cons
from ..patches import curves as cv
from ..patches import nurbs as nb
from ..patches import subdivision
from ..patches import sweep as sw
from ..patches import triangular as tri
from ..patches.bezier import homogeneous
from ..patches.pack import TRIANGLE_ROTATED, Piece
from .model import ParametricSurface, Section
from .parse_arrays import (
    check_degenerate,
    read_array,
    read_bools,
    read_degree,
    read_range,
    read_weights,
)
from .parse_curves import curve_of, curves_of, fit_notes, path_of, pencil_cubic_text
from .parse_overlays import read_isolines
from .parse_planes import parse_bundles
from .parse_trims import read_trims
from .reader import Context, Table, type_name

SHADINGS = ("phong", "zebra", "isophotes", "gaussian", "mean", "isolines")


@dataclass
class PatchPieces:
    """What every family reader returns: the rational Bezier pieces, how exact they are (for
    ``raytrace info``), and the one rational parametrization when there is one (for base points
    and implicitization; a single Bezier patch gets its own later)."""

    pieces: list[Piece]
    note: str = "exact"
    parametrization: implicit.Parametrization | None = None


# -- families ----------------------------------------------------------------------------------

def _grid_cp(t: Table, key: str = "control_points") -> np.ndarray:
    pts = read_array(t, key, 2, 3)
    if pts.shape[0] < 2 or pts.shape[1] < 2:
        raise t.error(key, f"a control net needs at least 2 x 2 points, not "
                           f"{pts.shape[0]} x {pts.shape[1]}")
    check_degenerate(t, key, pts)
    return pts


def read_bezier(ctx: Context, t: Table) -> PatchPieces:
    pts = _grid_cp(t)
    if max(pts.shape[:2]) - 1 > config.PATCH_MAX_DEGREE:
        raise t.error("control_points", f"degree {pts.shape[0] - 1} x {pts.shape[1] - 1} is "
                                        f"above the supported {config.PATCH_MAX_DEGREE}")
    return PatchPieces([Piece(homogeneous(pts, read_weights(t, pts.shape)))])


def read_bezier_mesh(ctx: Context, t: Table) -> PatchPieces:
    verts = read_array(t, "vertices", 1, 3)
    du, dv = read_degree(t, "degree", 2) if t.has("degree") else (3, 3)
    base = t.integer("index_base", 0, minimum=0, maximum=1)
    patches = t.raw("patches")
    if not isinstance(patches, list) or not patches:
        raise t.error("patches", "must be a list of patches, each a list of vertex indices")
    need = (du + 1) * (dv + 1)
    pieces = []
    for k, idx in enumerate(patches):
        sub = ("patches", k)
        if not isinstance(idx, list) or len(idx) != need:
            raise t.error(sub, f"a degree {du} x {dv} patch lists {need} vertex indices, "
                               f"not {type_name(idx)}")
        for i, v in enumerate(idx):
            if isinstance(v, bool) or not isinstance(v, int) or not \
                    base <= v < len(verts) + base:
                raise t.error(sub + (i,), f"vertex index must be a whole number from {base} "
                                          f"to {len(verts) - 1 + base}, not {v!r}")
        cp = verts[np.asarray(idx) - base].reshape(du + 1, dv + 1, 3)
        check_degenerate(t, sub, cp)
        pieces.append(Piece(homogeneous(cp), patch=k))
    return PatchPieces(pieces)


def read_height_field(ctx: Context, t: Table) -> PatchPieces:
    h = read_array(t, "heights", 2, None)
    if h.shape[0] < 2 or h.shape[1] < 2:
        raise t.error("heights", "needs at least a 2 x 2 grid of heights")
    return PatchPieces(cons.height_field(h, read_range(t, "x_range", [0.0, 1.0]),
                                         read_range(t, "y_range", [0.0, 1.0])))


def read_bspline(ctx: Context, t: Table) -> PatchPieces:
    return read_nurbs(ctx, t, rational=False)


def read_nurbs(ctx: Context, t: Table, rational: bool = True) -> PatchPieces:
    pts = _grid_cp(t)
    w = read_weights(t, pts.shape) if rational else None
    p, q = read_degree(t, "degree", 2) if t.has("degree") else (min(3, pts.shape[0] - 1),
                                                                 min(3, pts.shape[1] - 1))
    periodic = read_bools(t, "periodic", 2)
    # Boehm insertion copies the net per inserted knot: about 15 n^3 row copies for a bicubic
    # n x n net (measured 7e6 a second); refuse what would take long, before it starts
    nu, nv = pts.shape[:2]
    work = nu * p * nu * nv + max(nu - p, 1) * nv * q * (p + 1) * nv
    if work > config.PATCH_MAX_NET_WORK:
        seconds = work / 7e6
        raise t.error("control_points", f"a {nu} x {nv} net of degree {p} x {q} would take "
                                        f"about {seconds:.0f} s to convert to Bezier pieces "
                                        f"(the limit is about "
                                        f"{config.PATCH_MAX_NET_WORK / 7e6:.1f} s); split it "
                                        "into several surfaces")
    cp = homogeneous(pts, w)
    knots = []
    for axis, (deg, key) in enumerate(((p, "knots_u"), (q, "knots_v"))):
        count = cp.shape[axis]
        if deg > count - 1:
            raise t.error("degree", f"degree {deg} needs at least {deg + 1} control points "
                                    f"along {'u' if axis == 0 else 'v'}, not {count}")
        if periodic[axis]:
            if t.has(key):
                raise t.error(key, "a periodic direction uses uniform knots; leave it out")
            cp, k = nb.periodic(cp, deg, axis)
        else:
            k = read_array(t, key, 1, None) if t.has(key) else nb.uniform_knots(deg, count)
        try:
            knots.append(nb.check_knots(k, deg, cp.shape[axis]))
        except nb.KnotError as exc:
            raise t.error(key, str(exc)) from None
    pieces = []
    ku, kv = knots
    lo_u, hi_u = ku[p], ku[cp.shape[0]]
    lo_v, hi_v = kv[q], kv[cp.shape[1]]
    for (u0, u1, v0, v1), piece in nb.surface_pieces(cp, ku, kv, p, q):
        dom = ((u0 - lo_u) / (hi_u - lo_u), (u1 - lo_u) / (hi_u - lo_u),
               (v0 - lo_v) / (hi_v - lo_v), (v1 - lo_v) / (hi_v - lo_v))
        pieces.append(Piece(piece, dom, patch=len(pieces)))
    return PatchPieces(pieces)


def read_triangular(ctx: Context, t: Table) -> PatchPieces:
    n = read_degree(t, "degree")[0]
    rows = t.raw("control_points")
    if not isinstance(rows, list) or len(rows) != n + 1:
        raise t.error("control_points", f"a degree {n} triangle has {n + 1} rows of control "
                                        f"points (n + 1, n, ..., 1 points), not "
                                        f"{type_name(rows)}")
    weights = t.raw("weights", None)
    if weights is not None and (not isinstance(weights, list) or len(weights) != n + 1):
        raise t.error("weights", f"needs {n + 1} rows matching control_points")
    hrows = []
    for k, row in enumerate(rows):
        pts = read_array(t, ("control_points", k), 1, 3, value=row)
        if len(pts) != n + 1 - k:
            raise t.error(("control_points", k), f"row {k} of a degree {n} triangle has "
                                                 f"{n + 1 - k} points, not {len(pts)}")
        w = None
        if weights is not None:
            w = read_array(t, ("weights", k), 1, None, value=weights[k])
            if w.shape != (n + 1 - k,):
                raise t.error(("weights", k), f"needs {n + 1 - k} weights")
            if np.any(w <= 0):
                raise t.error(("weights", k), "weights must be positive")
        hrows.append(homogeneous(pts, w))
    check_degenerate(t, "control_points", np.concatenate([r[:, :3] for r in hrows]))
    trows, rotation = tri.collapse_corner(hrows, n)  # (never a degenerate corner collapsed)
    return PatchPieces([Piece(tri.to_tensor(trows, n), kind=TRIANGLE_ROTATED[rotation])],
                       "exact", implicit.from_triangle(hrows, n))


def read_plane(ctx: Context, t: Table) -> PatchPieces:
    pts = read_array(t, "points", 1, 3)
    if len(pts) != 3:
        raise t.error("points", f"give exactly three points, not {len(pts)}")
    return PatchPieces(cons.plane(*pts))


def read_bilinear(ctx: Context, t: Table) -> PatchPieces:
    c = read_array(t, "corners", 1, 3)
    if len(c) != 4:
        raise t.error("corners", "give four corners [p00, p10, p01, p11]")
    check_degenerate(t, "corners", c)
    return PatchPieces(cons.bilinear(*c))


def read_ruled(ctx: Context, t: Table) -> PatchPieces:
    curves = curves_of(ctx, t, "curves", 2)
    return PatchPieces(cons.ruled(*curves), fit_notes(*curves))


def read_tabulated(ctx: Context, t: Table) -> PatchPieces:
    curve = curve_of(ctx, t, "curve")
    return PatchPieces(cons.tabulated(curve, t.vec3("vector", nonzero=True)), fit_notes(curve))


def read_cone(ctx: Context, t: Table) -> PatchPieces:
    curve = curve_of(ctx, t, "curve")
    return PatchPieces(cons.ruled(curve, cv.point_curve(t.vec3("apex"))), fit_notes(curve))


def read_revolution(ctx: Context, t: Table) -> PatchPieces:
    profile = curve_of(ctx, t, "profile")
    pieces = cons.revolution(profile, t.vec3("axis_point", [0, 0, 0]),
                             t.vec3("axis", [0.0, 0.0, 1.0], nonzero=True),
                             t.number("angle", 360.0, minimum=0, maximum=360,
                                      exclusive_min=True))
    return PatchPieces(pieces, fit_notes(profile))


def read_coons(ctx: Context, t: Table) -> PatchPieces:
    cs = [curve_of(ctx, t, k) for k in ("u0", "u1", "v0", "v1")]
    return PatchPieces(cons.coons(*cs))


def _params(t, key, count):
    p = read_array(t, key, 1, None)
    if p.shape != (count,):
        raise t.error(key, f"needs {count} parameters, one per curve")
    if np.any(np.diff(p) <= 0) or p[0] < 0 or p[-1] > 1:
        raise t.error(key, "parameters must increase strictly within [0, 1]")
    return p


def read_gordon(ctx: Context, t: Table) -> PatchPieces:
    uc = curves_of(ctx, t, "u_curves")
    vc = curves_of(ctx, t, "v_curves")
    return PatchPieces(cons.gordon(uc, _params(t, "v_params", len(uc)), vc,
                                   _params(t, "u_params", len(vc))))


def read_hermite(ctx: Context, t: Table) -> PatchPieces:
    arrays = []
    for key in ("points", "du", "dv", "twist"):
        a = read_array(t, key, 2, 3) if key != "twist" or t.has(key) else np.zeros((2, 2, 3))
        if a.shape != (2, 2, 3):
            raise t.error(key, "must be a 2 x 2 grid [[p00, p01], [p10, p11]] of vectors")
        arrays.append(a)
    return PatchPieces(cons.hermite_patch(*arrays))


def read_catmull_rom(ctx: Context, t: Table) -> PatchPieces:
    g = read_array(t, "points", 2, 3)
    if g.shape[0] < 4 or g.shape[1] < 4:
        raise t.error("points", "a Catmull-Rom surface needs at least a 4 x 4 grid of points")
    return PatchPieces(cons.catmull_rom(g))


def read_rational(ctx: Context, t: Table) -> PatchPieces:
    polys, exact = [], []
    for key in ("x", "y", "z", "w"):
        text = t.string(key, "1" if key == "w" else None)
        try:
            poly = parse_polynomial(text, "st")
        except ExpressionError as exc:
            raise t.error(key, str(exc)) from None
        exact.append(poly)
        terms = {}
        for exps, c in zip(poly.monoms(), poly.coeffs()):
            if exps[2] or max(exps[0], exps[1]) > config.PATCH_MAX_DEGREE:
                raise t.error(key, f"degree in s or t above {config.PATCH_MAX_DEGREE}")
            terms[(exps[0], exps[1])] = int(c.p) / int(c.q)
        polys.append(terms)
    if not polys[3]:
        raise t.error("w", "the denominator is zero")
    try:
        pieces = cons.rational_patch(polys[:3], polys[3], read_range(t, "s_range", [-1.0, 1.0]),
                                     read_range(t, "t_range", [-1.0, 1.0]))
        return PatchPieces(pieces, "exact", implicit.from_expressions(exact))
    except cons.ConstructionError as exc:
        raise t.error("w", str(exc)) from None


def read_swept(ctx: Context, t: Table) -> PatchPieces:
    profile = curve_of(ctx, t, "profile")
    path = path_of(ctx, t, "path")
    try:
        pieces, error = sw.sweep(profile, path, sw.sweep_size(profile, path))
    except sw.SweepError as exc:
        raise t.error("path", str(exc)) from None
    return PatchPieces(pieces, f"path and frame interpolated: within {error:.2g} of the true "
                               "sweep")


def read_tube(ctx: Context, t: Table) -> PatchPieces:
    curve = curve_of(ctx, t, "curve")
    radius = t.number("radius", minimum=0, exclusive_min=True)
    path = curve.exact or sw.curve_path(curve)
    try:
        pieces, error = sw.tube(curve, radius, sw.path_size(path) + radius)
    except sw.SweepError as exc:
        raise t.error("curve", str(exc)) from None
    note = f"frame interpolated: within {error:.2g} of the true tube"
    cubic = pencil_cubic_text(ctx, t.raw("curve"), t.path + ("curve",))
    if cubic is not None:  # the twisted cubic where three pencils meet, exactly
        note += f"; its curve, where the three pencils meet (Cramer's rule, exact): {cubic}"
    return PatchPieces(pieces, note)


def read_catmull_clark(ctx: Context, t: Table) -> PatchPieces:
    verts = read_array(t, "vertices", 1, 3)
    base = t.integer("index_base", 0, minimum=0, maximum=1)
    levels = t.integer("levels", 4, minimum=0, maximum=10)
    faces = t.raw("faces")
    if not isinstance(faces, list) or not faces:
        raise t.error("faces", "must be a list of faces, each a list of vertex indices")
    out = []
    for k, face in enumerate(faces):
        sub = ("faces", k)
        if not isinstance(face, list) or len(face) < 3:
            raise t.error(sub, f"a face lists at least 3 vertex indices, not {type_name(face)}")
        for i, v in enumerate(face):
            if isinstance(v, bool) or not isinstance(v, int) or not \
                    base <= v < len(verts) + base:
                raise t.error(sub + (i,), f"vertex index must be a whole number from {base} "
                                          f"to {len(verts) - 1 + base}, not {v!r}")
        if len(set(face)) != len(face):
            raise t.error(sub, "a face repeats a vertex")
        out.append([v - base for v in face])
    try:
        pieces, error = subdivision.catmull_clark(verts, out, levels)
    except subdivision.MeshError as exc:
        raise t.error("faces", str(exc)) from None
    return PatchPieces(pieces, f"exact bicubic patches; the quads left at extraordinary "
                               f"vertices after {levels} local levels are filled by bicubic "
                               f"patches that meet their neighbours, within {error:.2g} of "
                               f"the limit surface (measured at 25 points each)")


def read_section(ctx: Context, t: Table) -> PatchPieces:
    centre = t.vec3("center", [0.0, 0.0, 0.0])
    normal = t.vec3("normal", [0.0, 0.0, 1.0], nonzero=True)
    frame = cons.section_frame(normal, t.vec3("up", cons.section_up(normal), nonzero=True))
    if frame is None:
        raise t.error("up", "is parallel to the normal; give a direction in the plane")
    size = read_array(t, "size", 1, None, value=t.raw("size", [4.0, 4.0]))
    if size.shape != (2,) or np.any(size <= 0):
        raise t.error("size", "must be [width, height], both positive")
    return PatchPieces(cons.section_rectangle(centre, frame, size))


def _check_trims_meet_domain(t: Table, pieces, loops) -> None:
    """Refuses a trim loop that lies wholly outside the (u, v) domain: an outer loop there
    would draw nothing and a hole there would cut nothing, without a word. Judged by the
    loop's control points' box (which holds the curve, weights being positive), so a loop
    that touches the domain is never refused."""
    dom = np.array([p.domain for p in pieces])
    u0, u1, v0, v1 = dom[:, 0].min(), dom[:, 1].max(), dom[:, 2].min(), dom[:, 3].max()
    has_outer = isinstance(t.raw("trim"), dict) and "outer" in t.raw("trim")
    for k, loop in enumerate(loops):
        uv = np.concatenate([s[:, :2] / s[:, 2:3] for s in loop])
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        if hi[0] < u0 or lo[0] > u1 or hi[1] < v0 or lo[1] > v1:
            field = ("trim", "outer") if has_outer and k == 0 else \
                ("trim", "holes", k - 1 if has_outer else k)
            raise t.error(field, f"the loop (u in [{lo[0]:g}, {hi[0]:g}], v in [{lo[1]:g}, "
                                 f"{hi[1]:g}]) lies wholly outside the surface's (u, v) "
                                 f"domain [{u0:g}, {u1:g}] x [{v0:g}, {v1:g}], so it "
                                 f"would {'draw' if field[1] == 'outer' else 'cut'} nothing; "
                                 "give its points in the domain's parameters")


def _section_data(t):
    text = t.string("equation")
    try:
        poly = parse_polynomial(text)
    except ExpressionError as exc:
        raise t.error("equation", str(exc)) from None
    if poly.is_constant():
        raise t.error("equation", "is constant: its sign colours nothing and it has no zero "
                                  "curve")
    return Section(polynomial=poly,
                   positive_color=t.color("positive_color", [0.85, 0.55, 0.3]),
                   negative_color=t.color("negative_color", [0.3, 0.5, 0.85]),
                   line_color=t.color("line_color", [0.02, 0.02, 0.02]),
                   line_width=t.number("line_width", 2.0, minimum=0, maximum=100,
                                       exclusive_min=True))


def read_bundle_patch(ctx: Context, t: Table) -> PatchPieces:
    _, forms = cons.bundle_forms(parse_bundles(t))
    # (its collapsed corner never a degenerate one, as for triangles: read_triangular)
    rows, rotation = tri.collapse_corner(cons.bundle_rows(forms), 3)
    return PatchPieces([Piece(tri.to_tensor(rows, 3), kind=TRIANGLE_ROTATED[rotation])],
                       "exact", implicit.from_forms(forms, 3))


def _check_magnitude(t: Table, pieces) -> None:
    """Refuse control points double precision cannot trace (hull boxes, Newton and curvature
    lose every digit past ~1e9 x the patch's detail; 1e308 overflows into NaN), before any
    numerical work on them (an SVD of 1e308 entries never returns)."""
    limit = config.PATCH_MAX_COORDINATE
    by_shape: dict[tuple, list] = {}
    for p in pieces:  # one check per net shape: a mesh has 100,000 pieces of one shape
        by_shape.setdefault(p.cp.shape, []).append(p.cp)
    for nets in by_shape.values():
        cp = np.stack(nets)
        w = cp[..., 3]
        with np.errstate(all="ignore"):
            ok = np.all(np.isfinite(cp)) and np.all(w > 0) and \
                np.all(np.abs(cp[..., :3]) <= limit * w[..., None])
        if not ok:
            raise t.error((), f"control points beyond {limit:g} from the origin cannot be "
                              "traced in double precision; rescale the scene (and the camera) "
                              "to smaller numbers")


def parse_patch_surface(ctx: Context, t: Table, kind: str, material,
                        build: Callable[[Context, Table], PatchPieces]) -> ParametricSurface:
    """One [[surface]] of the parametric family ``kind`` (whose reader is ``build``): its
    pieces, trims and the keys all patches share, validated and converted."""
    path = t.path
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            built = build(ctx, t)
    except cons.ConstructionError as exc:
        raise t.error((), str(exc)) from None
    except (OverflowError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError):
        # (the numbers given are finite but their construction is not in double precision)
        raise t.error((), "building this surface overflows double precision (or divides by "
                          "zero); rescale its coordinates or parameter ranges to smaller "
                          "numbers") from None
    pieces, note, parametrization = built.pieces, built.note, built.parametrization
    _check_magnitude(t, pieces)
    if parametrization is None and len(pieces) == 1 and pieces[0].kind not in TRIANGLE_ROTATED and \
            tuple(pieces[0].domain) == (0.0, 1.0, 0.0, 1.0):
        parametrization = implicit.from_tensor(pieces[0].cp)  # one Bezier patch
    for shape in {p.cp.shape for p in pieces}:  # (_check_magnitude refused non-finite ones)
        if max(shape[:2]) - 1 > config.PATCH_MAX_DEGREE:
            raise t.error((), f"a piece of degree {shape[0] - 1} x {shape[1] - 1} "
                              f"is above the supported {config.PATCH_MAX_DEGREE}")
    loops = read_trims(ctx, t)
    if loops and kind == "triangular":
        raise t.error("trim", "trims apply to rectangular patches, not triangles")
    if loops:
        _check_trims_meet_domain(t, pieces, loops)
    if loops and not (isinstance(t.raw("trim"), dict) and "outer" in t.raw("trim")):
        # holes only: the outer loop is the parameter domain's border (a hair outside it, so
        # the border itself stays in)
        dom = np.array([p.domain for p in pieces])
        u0, u1, v0, v1 = dom[:, 0].min(), dom[:, 1].max(), dom[:, 2].min(), dom[:, 3].max()
        eps = 1e-9 * max(u1 - u0, v1 - v0)
        corners = [(u0 - eps, v0 - eps), (u1 + eps, v0 - eps), (u1 + eps, v1 + eps),
                   (u0 - eps, v1 + eps)]
        border = [np.array([[a[0], a[1], 1.0], [b[0], b[1], 1.0]])
                  for a, b in zip(corners, corners[1:] + corners[:1])]
        loops = [border] + loops
    shading = "section" if kind == "section" else t.string("shading", "phong",
                                                           choices=SHADINGS)
    return ParametricSurface(
        kind=kind, pieces=tuple(pieces), loops=tuple(loops), material=material,
        loc=ctx.loc(path + ("type",)), name=t.string("name", ""),
        front=t.string("front", "positive", choices=("positive", "negative")),
        shading=shading, note=note,
        section=_section_data(t) if kind == "section" else None,
        parametrization=parametrization, isolines=read_isolines(ctx, t, shading))


