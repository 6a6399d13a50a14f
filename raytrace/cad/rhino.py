"""Rhino .3dm files (rhino3dm, OpenNURBS) -> face records like STEP's (faces.py).

Each Brep face's NURBS surface is taken as it is (rhino3dm gives homogeneous control points
and OpenNURBS knots, which lack the two end knots other systems write). rhino3dm does not
expose the trims' 2-D curves, only which edge each trim runs along: the edge's 3-D NURBS curve
is projected onto the surface by OpenCASCADE (GeomProjLib, within 1e-9), and placed on the
seam side OpenNURBS' convention implies (outer loops counter-clockwise in (u, v)). Singular
trims (a sphere's poles) have no edge: they become straight (u, v) segments joining their
neighbours.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from . import EXTRA_MESSAGE, CadError
from .faces import bspline2d_segments, build_record, shared_edge

PROJECTION_TOLERANCE = 1e-9
#: A .3dm edge has no tolerance of its own: it is taken as twice the largest distance, at this
#: many points of the edge, between the edge and its faces' projected trims (at least
#: PROJECTION_TOLERANCE); it sets the edge's band and the trims' push-out, as OpenCASCADE's
#: edge tolerance does for STEP.
DEVIATION_SAMPLES = 17


def _rhino():
    try:
        import rhino3dm
    except ImportError:
        raise CadError(EXTRA_MESSAGE) from None
    return rhino3dm


def _full_knots(knots, count: int, degree: int) -> np.ndarray:
    """OpenNURBS knots (count + degree - 1) -> the usual count + degree + 1 (ends repeated)."""
    k = np.array([knots[i] for i in range(len(knots))], dtype=np.float64)
    if k.size != count + degree - 1:
        raise CadError(f"a NURBS has {k.size} knots for {count} control points of degree "
                       f"{degree}")
    return np.concatenate([k[:1], k, k[-1:]])


def _surface_net(srf):
    nu, nv = srf.Points.CountU, srf.Points.CountV
    p, q = srf.OrderU - 1, srf.OrderV - 1
    cp = np.empty((nu, nv, 4))
    for i in range(nu):
        for j in range(nv):
            h = srf.Points[i, j]  # homogeneous (w x, w y, w z, w)
            cp[i, j] = (h.X, h.Y, h.Z, h.W)
    return cp, _full_knots(srf.KnotsU, nu, p), _full_knots(srf.KnotsV, nv, q), p, q


def _occ_surface(cp, ku, kv, p, q):
    from OCP.collections import Array1_double, Array1_int, Array2_double, Array2_gp_Pnt
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt

    def knots_mults(k):
        values, mults = np.unique(k, return_counts=True)
        a, m = Array1_double(1, len(values)), Array1_int(1, len(values))
        for i, (v, c) in enumerate(zip(values, mults)):
            a.SetValue(i + 1, float(v))
            m.SetValue(i + 1, int(c))
        return a, m

    nu, nv = cp.shape[:2]
    poles, weights = Array2_gp_Pnt(1, nu, 1, nv), Array2_double(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            w = cp[i, j, 3]
            poles.SetValue(i + 1, j + 1, gp_Pnt(*(cp[i, j, :3] / w)))
            weights.SetValue(i + 1, j + 1, float(w))
    (uk, um), (vk, vm) = knots_mults(ku), knots_mults(kv)
    return Geom_BSplineSurface(poles, weights, uk, vk, um, vm, p, q, False, False)


def _occ_curve(crv):
    from OCP.collections import Array1_double, Array1_gp_Pnt, Array1_int
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt

    n, deg = len(crv.Points), crv.Order - 1
    k = _full_knots(crv.Knots, n, deg)
    values, mults = np.unique(k, return_counts=True)
    poles, weights = Array1_gp_Pnt(1, n), Array1_double(1, n)
    for i in range(n):
        h = crv.Points[i]
        poles.SetValue(i + 1, gp_Pnt(h.X / h.W, h.Y / h.W, h.Z / h.W))
        weights.SetValue(i + 1, float(h.W))
    kv, km = Array1_double(1, len(values)), Array1_int(1, len(values))
    for i, (v, c) in enumerate(zip(values, mults)):
        kv.SetValue(i + 1, float(v))
        km.SetValue(i + 1, int(c))
    return Geom_BSplineCurve(poles, weights, kv, km, deg, False)


def _project(edge_curve, surface, reversed_: bool):
    """(the trim's segments in the loop's direction, the projected 2-D curve in the edge's
    direction and parameter, how far from the edge it puts the surface at sampled points)."""
    from OCP.Geom2dConvert import Geom2dConvert
    from OCP.GeomProjLib import GeomProjLib

    a, b = edge_curve.FirstParameter(), edge_curve.LastParameter()
    c2 = GeomProjLib.Curve2d_s(edge_curve, a, b, surface, PROJECTION_TOLERANCE)
    if c2 is None:
        raise CadError("OpenCASCADE could not project an edge onto its face")
    gap = 0.0
    for t in np.linspace(a, b, DEVIATION_SAMPLES):
        uv = c2.Value(t)
        gap = max(gap, surface.Value(uv.X(), uv.Y()).Distance(edge_curve.Value(t)))
    bs = Geom2dConvert.CurveToBSplineCurve_s(c2)
    if reversed_:
        bs.Reverse()
    return bspline2d_segments(bs), c2, gap


def _shift(segs, du: float, dv: float) -> None:
    for s in segs:
        s[:, 0] += du * s[:, 2]
        s[:, 1] += dv * s[:, 2]


def _ends(segs):
    return segs[0][0, :2] / segs[0][0, 2], segs[-1][-1, :2] / segs[-1][-1, 2]


def _line(a, b) -> list[np.ndarray]:
    return [np.array([[a[0], a[1], 1.0], [b[0], b[1], 1.0]])]


def _loop(loop, curves, surface, lo, hi, closed, outer: bool):
    """(the trims of one Brep loop as per-edge segment lists in (u, v) of the surface, and per
    trim its TrimUse, None for a singular trim); ``curves``: the Brep's edges (OCC curves)."""
    span = hi - lo
    trims, uses = [], []
    for trim in loop.Trims:
        if trim.EdgeIndex < 0:
            trims.append(None)  # singular: filled in below
            uses.append(None)
            continue
        curve = curves[trim.EdgeIndex]
        segs, c2, gap = _project(curve, surface, trim.IsReversed)
        uses.append(TrimUse(trim.EdgeIndex, trim.IsReversed, c2, gap))
        a, b = _ends(segs)
        for axis in (0, 1):  # a trim along a seam of a closed direction: pick its side
            if not closed[axis]:
                continue
            pts = np.concatenate([s[:, axis] / s[:, 2] for s in segs])
            on_lo = np.all(np.abs(pts - lo[axis]) < 1e-9 * span[axis])
            on_hi = np.all(np.abs(pts - hi[axis]) < 1e-9 * span[axis])
            if on_lo or on_hi:
                other = 1 - axis
                rising = b[other] > a[other]
                # counter-clockwise: the right side (u = hi) rises, the top (v = hi) runs back
                want_hi = (rising if axis == 0 else not rising) == outer
                shift = (hi[axis] - lo[axis]) * ((1 if want_hi else 0) - (1 if on_hi else 0))
                _shift(segs, shift if axis == 0 else 0.0, shift if axis == 1 else 0.0)
        trims.append(segs)
    if all(t is None for t in trims):
        raise CadError("a trim loop has no edges")
    out = []
    for i, segs in enumerate(trims):
        if segs is None:
            prev = next(trims[(i - k) % len(trims)] for k in range(1, len(trims))
                        if trims[(i - k) % len(trims)] is not None)
            nxt = next(trims[(i + k) % len(trims)] for k in range(1, len(trims))
                       if trims[(i + k) % len(trims)] is not None)
            segs = _line(_ends(prev)[1], _ends(nxt)[0])
        out.append(segs)
    return out, uses  # (faces.build_record closes gaps up to LOOP_GAP, refuses larger ones)


@dataclass
class TrimUse:
    """One trim's edge: its index in the Brep, whether the loop runs against the edge's
    direction, the projected 2-D curve (in the edge's direction and parameter) and how far it
    lies from the edge in space at sampled points."""

    edge: int
    reversed: bool
    curve2d: object  # Geom2d_Curve
    gap: float


@dataclass
class EdgeFaces:
    """An edge two faces of a Brep share, for ``info``'s continuity (report.py): its 3-D
    curve and, per face, (surface, 2-D curve on it, +1 or -1 for the outward side)."""

    curve: object  # Geom_BSplineCurve
    faces: list


@dataclass
class RhinoPart:
    """What :func:`read_part` gives: one record, colour and body name per face, the Breps."""

    records: list
    colors: list
    bodies: int
    bounds: tuple
    names: list = field(default_factory=list)  # per face: "object name, layer L" or None
    edges: list = field(default_factory=list)  # EdgeFaces of the shared edges


def read_part(path: str, progress=None) -> RhinoPart:
    """The Breps (and extrusions, surfaces) of a .3dm file as face records, their shared edges
    tied to one 3-D edge curve each as STEP's are (faces.SharedEdge)."""
    r = _rhino()
    if not os.path.exists(path):
        raise CadError("no such file; check the path")
    model = r.File3dm.Read(path)
    if model is None:
        raise CadError("rhino3dm cannot read this file: not a .3dm file, or truncated")
    breps = []
    for obj in model.Objects:
        g = obj.Geometry
        if isinstance(g, r.Extrusion):
            g = g.ToBrep(True)
        elif isinstance(g, r.Surface):
            g = r.Brep.CreateFromSurface(g)
        if not isinstance(g, r.Brep):
            continue
        attrs = obj.Attributes
        color = None
        layer = model.Layers[attrs.LayerIndex] if 0 <= attrs.LayerIndex < len(model.Layers) \
            else None
        if attrs.ColorSource == r.ObjectColorSource.ColorFromObject:
            color = attrs.ObjectColor
        elif layer is not None:
            color = layer.Color
        rgb = None if color is None else tuple(c / 255.0 for c in color[:3])
        name = ", ".join(filter(None, [attrs.Name, f"layer {layer.Name}" if layer is not None
                                       and layer.Name else None])) or None
        breps.append((g, rgb, name))
    if not breps:
        raise CadError("the .3dm file holds no Brep, extrusion or surface objects")
    total = sum(len(b.Faces) for b, _, _ in breps)
    lo3, hi3 = [], []
    for brep, _, _ in breps:
        box = brep.GetBoundingBox()
        lo3.append((box.Min.X, box.Min.Y, box.Min.Z))
        hi3.append((box.Max.X, box.Max.Y, box.Max.Z))
    bounds = (tuple(map(float, np.min(lo3, axis=0))), tuple(map(float, np.max(hi3, axis=0))))
    size = float(np.max(np.subtract(bounds[1], bounds[0])))
    part = RhinoPart([], [], len(breps), bounds)
    for brep, rgb, name in breps:
        curves = [_occ_curve(brep.Edges[i].ToNurbsCurve()) for i in range(len(brep.Edges))]
        plans = []
        for fi in range(len(brep.Faces)):
            try:
                plans.append(_plan(brep.Faces[fi], curves))
            except CadError as exc:
                raise CadError(f"face {len(part.records) + fi}: {exc}") from None
        shared, tolerance = _shared_edges(plans, curves, size, part.edges)
        for plan in plans:
            try:
                part.records.append(_record(plan, shared, tolerance))
            except CadError as exc:
                raise CadError(f"face {len(part.records)}: {exc}") from None
            part.colors.append(rgb)
            part.names.append(name)
            if progress is not None:
                progress(len(part.records), total)
    return part


@dataclass
class _FacePlan:
    net: tuple  # (cp, ku, kv, p, q)
    surface: object  # Geom_BSplineSurface
    loops: list  # (segments per trim, TrimUse per trim), the outer loop first
    reversed: bool
    kind: str


def _plan(face, curves) -> _FacePlan:
    srf = face.UnderlyingSurface().ToNurbsSurface()
    cp, ku, kv, p, q = _surface_net(srf)
    surface = _occ_surface(cp, ku, kv, p, q)
    lo = np.array([ku[p], kv[q]])
    hi = np.array([ku[cp.shape[0]], kv[cp.shape[1]]])
    closed = (srf.IsClosed(0), srf.IsClosed(1))
    loops = []
    for loop in face.Loops:
        outer = str(loop.LoopType).endswith("Outer")
        loops.append((not outer, _loop(loop, curves, surface, lo, hi, closed, outer)))
    loops.sort(key=lambda x: x[0])  # the outer loop first
    kind = ("plane" if face.IsPlanar() else "sphere" if face.IsSphere() else
            "cylinder" if face.IsCylinder() else "cone" if face.IsCone() else
            "torus" if face.IsTorus() else "nurbs")
    return _FacePlan((cp, ku, kv, p, q), surface, [t for _, t in loops],
                     face.OrientationIsReversed, kind)


def _shared_edges(plans: list, curves: list, size: float, out: list):
    """({edge index: SharedEdge} for the edges two faces share or a face's seam, {edge index:
    tolerance}); the two-face edges are appended to ``out`` as EdgeFaces."""
    users: dict = {}
    for fi, plan in enumerate(plans):
        for _, uses in plan.loops:
            for use in uses:
                if use is not None:
                    users.setdefault(use.edge, []).append((fi, use))
    shared, tolerance = {}, {}
    for index, us in users.items():
        tolerance[index] = max(PROJECTION_TOLERANCE, 2 * max(u.gap for _, u in us))
        owners = {fi for fi, _ in us}
        if len(us) != 2:
            continue
        edge = shared_edge(curves[index], tolerance[index], size, seam=len(owners) == 1)
        if edge is not None:
            shared[index] = edge
        if len(owners) == 2:
            out.append(EdgeFaces(curves[index], [
                (plans[fi].surface, u.curve2d, -1.0 if plans[fi].reversed else 1.0)
                for fi, u in us]))
    return shared, tolerance


def _record(plan: _FacePlan, shared: dict, tolerance: dict):
    tol = max([PROJECTION_TOLERANCE] + [tolerance[u.edge] for _, uses in plan.loops
                                        for u in uses if u is not None])
    refs = [[None if u is None or u.edge not in shared else
             (shared[u.edge], -1.0 if u.reversed else 1.0) for u in uses]
            for _, uses in plan.loops]
    return build_record(*plan.net, (0.0, 0.0), [segs for segs, _ in plan.loops], tol,
                        reversed=plan.reversed, surface_type=plan.kind, edge_refs=refs)
