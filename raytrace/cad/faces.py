"""One B-rep face (OCP TopoDS_Face) -> rational Bezier pieces and trim loops, the record a
``nurbs`` surface with a ``trim`` becomes in the scene parser.

The face is first converted by OpenCASCADE's BRepBuilderAPI_NurbsConvert: planes, cylinders,
cones, spheres, tori, surfaces of revolution and extrusion become exact rational B-spline
surfaces, and the face's pcurves are re-expressed in the new parameters. The B-spline surface is
split into Bezier pieces by knot insertion (patches/nurbs.py), each pcurve into 2-D rational
Bezier segments; both are mapped to the unit domain the tracer's trims live in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..patches import nurbs as nb
from ..patches.bezier import first_derivatives, split
from ..patches.pack import EdgeRef, Piece, SharedEdge
from . import CadError

#: End gaps between consecutive pcurves of a wire up to this (in units of the face's parameter
#: span) are closed by moving both ends to their midpoint; larger ones are an open loop.
LOOP_GAP = 1e-6
#: Hits this many edge tolerances (at least SEAM_RELATIVE x the part's size) from a shared
#: edge are decided by the 3-D edge, not by the faces' pcurves, which agree with it only to its
#: tolerance (tracer/patch_trims.py: edge_keeps).
EDGE_BAND_TOLERANCES = 16.0
#: Trim loops are pushed outwards by SEAM_TOLERANCES x the face's edge tolerance in space (at
#: least SEAM_RELATIVE x the face's size), so that neighbours overlap by that much instead of
#: leaving a crack where no shared edge decides: near vertices, and without shared edges (3dm
#: files, rhino.py). Less than the edges' band, so it changes nothing where an edge decides.
SEAM_TOLERANCES = 3.0
SEAM_RELATIVE = 1e-10
#: The largest push in the unit (u, v) domain (near a pole the surface's speed vanishes), and
#: how far the border pieces are extended past the domain to carry it (and the surface past
#: its edges, so that a face's hit exists wherever its edge keeps it).
SEAM_MAX_UV = 1e-5


@dataclass
class FaceRecord:
    """A face converted: what a trimmed ``nurbs`` surface holds, plus what ``info`` prints."""

    pieces: list[Piece]
    loops: list[list[np.ndarray]]  # each (degree + 1, 3) homogeneous (w u, w v, w) segments
    reversed: bool  # TopAbs_REVERSED: the outward side is -(S_u x S_v)
    surface_type: str  # the face's own geometry before conversion: "plane", "cylinder", ...
    tolerance: float  # the largest OpenCASCADE edge tolerance of the face (3-D units)
    domain: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)  # OCC (u, v) of [0, 1]^2
    edges: list = field(default_factory=list)  # the face's oriented edges (TopoDS_Edge)
    edge_refs: list = field(default_factory=list)  # per loop, per segment an EdgeRef or None


def _array1(arr) -> np.ndarray:
    return np.array([arr.Value(i) for i in range(arr.Lower(), arr.Upper() + 1)])


def surface_type(face) -> str:
    """The face's geometry type as OpenCASCADE names it (GeomAbs_Plane -> "plane")."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    name = BRepAdaptor_Surface(face).GetType().name.removeprefix("GeomAbs_")
    return {"SurfaceOfExtrusion": "extrusion", "SurfaceOfRevolution": "revolution",
            "BSplineSurface": "bspline", "BezierSurface": "bezier",
            "OffsetSurface": "offset", "OtherSurface": "other"}.get(name, name.lower())


def _bspline_surface(face):
    """The face's surface as a non-periodic Geom_BSplineSurface (a copy), and its periods."""
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_BSplineSurface
    from OCP.GeomConvert import GeomConvert

    s = BRep_Tool.Surface_s(face)  # (the face's location applied)
    if not isinstance(s, Geom_BSplineSurface):
        s = GeomConvert.SurfaceToBSplineSurface_s(s)
    s = s.Copy()
    periods = [s.UPeriod() if s.IsUPeriodic() else 0.0, s.VPeriod() if s.IsVPeriodic() else 0.0]
    if s.IsUPeriodic():
        s.SetUNotPeriodic()
    if s.IsVPeriodic():
        s.SetVNotPeriodic()
    return s, periods


def _net(s) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    nu, nv = s.NbUPoles(), s.NbVPoles()
    cp = np.empty((nu, nv, 4))
    for i in range(nu):
        for j in range(nv):
            p = s.Pole(i + 1, j + 1)
            w = s.Weight(i + 1, j + 1)
            cp[i, j] = (w * p.X(), w * p.Y(), w * p.Z(), w)
    return (cp, _array1(s.UKnotSequence()), _array1(s.VKnotSequence()), s.UDegree(),
            s.VDegree())


def _pcurve_segments(edge, face) -> list[np.ndarray]:
    """The edge's pcurve on the face, in the wire's direction, as homogeneous 2-D Bezier
    segments (degree + 1, 3) of (w u, w v, w) in OpenCASCADE's (u, v)."""
    from OCP.BRep import BRep_Tool
    from OCP.Geom2d import Geom2d_BSplineCurve, Geom2d_TrimmedCurve
    from OCP.Geom2dConvert import Geom2dConvert
    from OCP.TopAbs import TopAbs_REVERSED

    curve = BRep_Tool.CurveOnSurface_s(edge, face, 0.0, 0.0)
    if curve is None:
        raise CadError("an edge has no curve on the face (pcurve); the B-rep is incomplete")
    a, b = BRep_Tool.Range_s(edge, face)
    if isinstance(curve, Geom2d_BSplineCurve) and not curve.IsPeriodic() and \
            abs(curve.FirstParameter() - a) < 1e-15 and abs(curve.LastParameter() - b) < 1e-15:
        bs = curve.Copy()
    else:
        bs = Geom2dConvert.CurveToBSplineCurve_s(Geom2d_TrimmedCurve(curve, a, b))
    if edge.Orientation() == TopAbs_REVERSED:
        bs.Reverse()
    return bspline2d_segments(bs)


def bspline2d_segments(bs) -> list[np.ndarray]:
    """A Geom2d_BSplineCurve -> homogeneous (w u, w v, w) Bezier segments (a copy is made
    non-periodic first)."""
    if bs.IsPeriodic():
        bs = bs.Copy()
        bs.SetNotPeriodic()
    n = bs.NbPoles()
    cp = np.zeros((n, 4))
    for i in range(n):
        p, w = bs.Pole(i + 1), bs.Weight(i + 1)
        cp[i] = (w * p.X(), w * p.Y(), 0.0, w)
    return [np.stack([c[:, 0], c[:, 1], c[:, 3]], axis=1) for c in _bezier_segments(bs, cp)]


def _bezier_segments(bs, cp: np.ndarray) -> list[np.ndarray]:
    """The Bezier segments of the B-spline curve ``bs`` (Geom or Geom2d, not periodic) whose
    homogeneous poles are ``cp``: slices of cp when the curve already is in Bezier form (end
    knots of multiplicity degree + 1, inner ones of degree, as OpenCASCADE writes conics),
    else by knot insertion (nurbs.bezier_pieces). Either way the same numbers."""
    degree, count = bs.Degree(), bs.NbKnots()
    mults = [bs.Multiplicity(i) for i in range(1, count + 1)]
    if mults[0] == mults[-1] == degree + 1 and all(m == degree for m in mults[1:-1]):
        return [cp[i * degree:i * degree + degree + 1] for i in range(count - 1)]
    return [c for _, _, c in nb.bezier_pieces(cp, _array1(bs.KnotSequence()), degree)]


def _close(loop: list[list[np.ndarray]], span: float, index: int) -> list[np.ndarray]:
    """Join each edge's end to the next edge's start (their midpoint), refusing real gaps."""
    for i, segs in enumerate(loop):
        nxt = loop[(i + 1) % len(loop)][0]
        end, start = segs[-1][-1], nxt[0]
        a, b = end[:2] / end[2], start[:2] / start[2]
        gap = float(np.max(np.abs(a - b)))
        if gap > LOOP_GAP * span:
            raise CadError(f"trim loop {index} does not close: edge {i} ends at "
                           f"{[round(float(x), 9) for x in a]} but edge {(i + 1) % len(loop)} "
                           f"starts at {[round(float(x), 9) for x in b]} in (u, v)")
        mid = 0.5 * (a + b)
        segs[-1][-1, :2] = mid * end[2]
        nxt[0, :2] = mid * start[2]
    return [s for segs in loop for s in segs]


def _wires(face) -> list:
    from OCP.BRepTools import BRepTools
    from OCP.TopAbs import TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    outer = BRepTools.OuterWire_s(face)
    wires = [outer] if not outer.IsNull() else []
    ex = TopExp_Explorer(face, TopAbs_WIRE)
    while ex.More():
        w = TopoDS.Wire(ex.Current())
        if outer.IsNull() or not w.IsSame(outer):
            wires.append(w)
        ex.Next()
    return wires


def convert_face(face, converted, shared: SharedEdges | None = None) -> FaceRecord:
    """``face`` (for its type) and ``converted`` (its BRepBuilderAPI_NurbsConvert image) ->
    a :class:`FaceRecord`, its trims tied to the ``shared`` edges of the converted shape (if
    given). Raises CadError for a face that cannot be represented."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.TopAbs import TopAbs_REVERSED

    s, periods = _bspline_surface(converted)
    cp, ku, kv, p, q = _net(s)
    raw_loops, edges, tol, refs = [], [], 0.0, []
    for wire in _wires(converted):
        loop, loop_refs = [], []
        we = BRepTools_WireExplorer(wire, converted)
        while we.More():
            edge = we.Current()
            edges.append(edge)
            tol = max(tol, BRep_Tool.Tolerance_s(edge))
            loop.append(_pcurve_segments(edge, converted))
            shared_edge = None if shared is None else shared.get(edge, converted)
            loop_refs.append(None if shared_edge is None else
                             (shared_edge, -1.0 if edge.Orientation() == TopAbs_REVERSED
                              else 1.0))
            we.Next()
        if not loop:
            raise CadError(f"wire {len(raw_loops)} of the face has no edges")
        raw_loops.append(loop)
        refs.append(loop_refs)
    if not raw_loops:
        raise CadError("the face has no boundary wire")
    return build_record(cp, ku, kv, p, q, periods, raw_loops, tol,
                        reversed=face.Orientation() == TopAbs_REVERSED,
                        surface_type=surface_type(face), edges=edges,
                        edge_refs=refs if shared is not None else None)


def build_record(cp: np.ndarray, ku: np.ndarray, kv: np.ndarray, p: int, q: int,
                 periods, raw_loops: list, tol: float, reversed: bool, surface_type: str,
                 edges: list | None = None, edge_refs: list | None = None) -> FaceRecord:
    """A face from its B-spline net (homogeneous ``cp``, full knot vectors ``ku``, ``kv``,
    degrees ``p``, ``q``; ``periods`` per direction, 0 if not periodic) and its trim loops
    ``raw_loops`` (per loop, per edge in order, homogeneous (w u, w v, w) Bezier segments in
    the net's parameters): pieces and loops in the unit domain, loops closed. With
    ``edge_refs`` (per loop, per edge: (SharedEdge, +1 if the loop runs along the edge's curve
    else -1) or None) each segment gets its EdgeRef. The loops are pushed out either way.
    The segment arrays of ``raw_loops`` are reused (changed in place)."""
    lo = np.array([ku[p], kv[q]])
    hi = np.array([ku[cp.shape[0]], kv[cp.shape[1]]])
    # periodic surfaces: a loop may sit one period away from [lo, hi] (or straddle the seam);
    # move each loop by whole periods, then repeat the pieces over whatever it still covers
    shifts = [np.zeros(2) for _ in raw_loops]
    for k, loop in enumerate(raw_loops):
        pts = np.concatenate([s_[:, :2] / s_[:, 2:] for segs in loop for s_ in segs])
        mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        for axis in (0, 1):
            if periods[axis]:
                shifts[k][axis] = -np.floor((mid[axis] - lo[axis]) / periods[axis]) * \
                    periods[axis]
    for loop, shift in zip(raw_loops, shifts):
        for segs in loop:
            for s_ in segs:
                s_[:, :2] += shift * s_[:, 2:]
    pts = np.concatenate([s_[:, :2] / s_[:, 2:] for loop in raw_loops for segs in loop
                          for s_ in segs])
    reps = []
    for axis in (0, 1):
        k0 = k1 = 0
        if periods[axis]:
            eps = 1e-9 * periods[axis]
            k0 = int(np.floor((pts[:, axis].min() + eps - lo[axis]) / periods[axis]))
            k1 = int(np.ceil((pts[:, axis].max() - eps - hi[axis]) / periods[axis]))
        reps.append((k0, k1))
    full_lo = lo + np.array([reps[0][0] * periods[0], reps[1][0] * periods[1]])
    full_hi = hi + np.array([reps[0][1] * periods[0], reps[1][1] * periods[1]])
    size = full_hi - full_lo
    pieces = []
    bez = nb.surface_pieces(cp, ku, kv, p, q)
    for i in range(reps[0][0], reps[0][1] + 1):
        for j in range(reps[1][0], reps[1][1] + 1):
            off = np.array([i * periods[0], j * periods[1]])
            for (u0, u1, v0, v1), net in bez:
                a0, b0 = (np.array([u0, v0]) + off - full_lo) / size
                a1, b1 = (np.array([u1, v1]) + off - full_lo) / size
                pieces.append(Piece(net, (a0, a1, b0, b1), patch=len(pieces)))
    loops, seg_refs = [], []
    for k, loop in enumerate(raw_loops):
        for segs in loop:
            for s_ in segs:
                s_[:, :2] = (s_[:, :2] - full_lo * s_[:, 2:]) / size
        counts = [len(segs) for segs in loop]
        loops.append(_close(loop, 1.0, k))
        if edge_refs is not None:
            left = _left_of_loop(loops[-1], k)
            seg_refs.append([None if ref is None else EdgeRef(ref[0], ref[1] * left)
                             for ref, n in zip(edge_refs[k], counts) for _ in range(n)])
    # the push-out still serves where no edge decides: near vertices (two edges within the
    # band), faces seen edge-on, edges along the ray, and faces without shared edges (3dm);
    # it is smaller than the band, so elsewhere near an edge the edge alone decides
    pts3 = np.concatenate([(p_.cp[..., :3] / p_.cp[..., 3:]).reshape(-1, 3) for p_ in pieces])
    reach = SEAM_TOLERANCES * tol + SEAM_RELATIVE * float(np.ptp(pts3, axis=0).max())
    _dilate(loops, pieces, reach)
    pieces = [_extend(p_, 2 * SEAM_MAX_UV) for p_ in pieces]
    return FaceRecord(pieces=pieces, loops=loops, reversed=reversed,
                      surface_type=surface_type, tolerance=tol,
                      domain=(full_lo[0], full_hi[0], full_lo[1], full_hi[1]),
                      edges=edges or [], edge_refs=seg_refs)


def _left_of_loop(loop: list[np.ndarray], index: int) -> float:
    """+1 if the face lies to the left of the loop's direction in (u, v), else -1: an outer
    loop (index 0) running counter-clockwise, or a hole clockwise."""
    poly = np.concatenate([seg[:-1, :2] / seg[:-1, 2:] for seg in loop])
    area = float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1)
                        - np.roll(poly[:, 0], -1) * poly[:, 1]))
    return 1.0 if (area > 0) == (index == 0) else -1.0


class SharedEdges:
    """The edges of a (converted) shape that two faces share, each as one SharedEdge (its
    3-D curve as rational Bezier segments) made on first use; seams are marked as such."""

    def __init__(self, shape, size: float) -> None:
        from OCP.collections import (
            IndexedDataMap_TopoDS_Shape_List_TopoDS_Shape_TopTools_ShapeMapHasher as EdgeFaces,
        )
        from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
        from OCP.TopExp import TopExp

        self.ancestors = EdgeFaces()
        TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, self.ancestors)
        self.size = size
        self.made: dict[int, SharedEdge | None] = {}

    def get(self, edge, face) -> SharedEdge | None:
        """The SharedEdge of ``edge`` (of ``face``), or None where no other face meets it."""
        from OCP.BRep import BRep_Tool

        index = self.ancestors.FindIndex(edge)
        if index == 0 or BRep_Tool.Degenerated_s(edge):
            return None
        seam = BRep_Tool.IsClosed_s(edge, face)
        key = (index, seam)
        if key not in self.made:
            faces = self.ancestors.FindFromIndex(index)
            # (iterating an OCP list costs ~0.3 ms; First/Last/Size do not)
            if faces.Size() <= 2:
                two = faces.Size() == 2 and not faces.First().IsSame(faces.Last())
            else:
                distinct = []
                for f in faces:
                    if not any(f.IsSame(g) for g in distinct):
                        distinct.append(f)
                two = len(distinct) == 2
            self.made[key] = self._make(edge, seam) if seam or two else None
        return self.made[key]

    def _make(self, edge, seam: bool) -> SharedEdge | None:
        from OCP.BRep import BRep_Tool
        from OCP.Geom import Geom_TrimmedCurve
        from OCP.GeomConvert import GeomConvert

        curve = BRep_Tool.Curve_s(edge, 0.0, 0.0)  # (the edge's location applied)
        if curve is None:
            return None
        a, b = BRep_Tool.Range_s(edge)
        bs = GeomConvert.CurveToBSplineCurve_s(Geom_TrimmedCurve(curve, a, b))
        return shared_edge(bs, BRep_Tool.Tolerance_s(edge), self.size, seam)


def shared_edge(bs, tolerance: float, size: float, seam: bool) -> SharedEdge | None:
    """The SharedEdge of a 3-D Geom_BSplineCurve (made non-periodic in place) whose faces'
    trims agree with it to ``tolerance``, in a part ``size`` across; None if the tracer cannot
    hold it (degree too high, a weight not positive)."""
    from ..config import PATCH_MAX_DEGREE

    if bs.IsPeriodic():
        bs.SetNotPeriodic()
    if bs.Degree() > PATCH_MAX_DEGREE:
        return None
    n = bs.NbPoles()
    cp = np.zeros((n, 4))
    for i in range(n):
        pt, w = bs.Pole(i + 1), bs.Weight(i + 1)
        cp[i] = (w * pt.X(), w * pt.Y(), w * pt.Z(), w)
    if not np.all(cp[:, 3] > 0):
        return None
    segments = tuple(_bezier_segments(bs, cp))
    band = EDGE_BAND_TOLERANCES * tolerance + SEAM_RELATIVE * size
    return SharedEdge(segments=segments, band=band, seam=seam)


def _speeds(pieces: list[Piece], uv: np.ndarray, n: np.ndarray) -> np.ndarray:
    """|dS/ds| along unit (u, v) directions n (N, 2) at points uv (N, 2), each evaluated on
    the piece nearest to it (clamped into it)."""
    dom = np.array([p.domain for p in pieces])
    outside = np.max(np.stack([dom[None, :, 0] - uv[:, :1], uv[:, :1] - dom[None, :, 1],
                               dom[None, :, 2] - uv[:, 1:], uv[:, 1:] - dom[None, :, 3]]),
                     axis=0)
    nearest = np.argmin(outside, axis=1)
    out = np.empty(len(uv))
    for k in np.unique(nearest):
        sel = nearest == k
        a0, a1, b0, b1 = dom[k]
        su, sv = first_derivatives(pieces[k].cp,
                                    np.clip((uv[sel, 0] - a0) / (a1 - a0), 0, 1),
                                    np.clip((uv[sel, 1] - b0) / (b1 - b0), 0, 1))
        out[sel] = np.linalg.norm(su * (n[sel, :1] / (a1 - a0))
                                  + sv * (n[sel, 1:] / (b1 - b0)), axis=-1)
    return out


def _dilate(loops: list[list[np.ndarray]], pieces: list[Piece], reach: float) -> None:
    """Push every loop outwards of the face (the outer loop out, holes in) by ``reach`` in
    space: each control point moves along the loop's normal there, by reach over the surface's
    speed in that direction (capped at SEAM_MAX_UV); where segments join, both ends move by the
    same mitred vector, so the loop stays closed. Lines move exactly; curves by a convex
    combination of their control points' moves (what the exactness of a crack-free seam
    needs is only "outwards, by about reach"). The control points of all loops are handled
    as one array, the surface's speeds found in one pass."""
    plans = []  # per loop: (points (P, 2), the move vectors (P, 2), segment starts)
    for k, loop in enumerate(loops):
        proj = [seg[:, :2] / seg[:, 2:] for seg in loop]
        poly = np.concatenate([p[:-1] for p in proj])
        area = 0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1)
                                  - np.roll(poly[:, 0], -1) * poly[:, 1]))
        # the right-hand normal (t_y, -t_x) points out of a counter-clockwise loop; a hole's
        # outside-of-the-face is its inside
        sign = 1.0 if (area > 0) == (k == 0) else -1.0
        sizes = np.array([len(p) for p in proj])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        ends = starts + sizes - 1
        pts = np.concatenate(proj)
        own = np.repeat(np.arange(len(proj)), sizes)  # each point's segment
        i = np.arange(len(pts))
        # the tangent at a control point: the chord between its neighbours in its segment
        tangent = pts[np.minimum(i + 1, ends[own])] - pts[np.maximum(i - 1, starts[own])]
        length = np.hypot(tangent[:, 0], tangent[:, 1])
        none = length == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            normals = sign * np.stack([tangent[:, 1], -tangent[:, 0]], axis=1) / length[:, None]
        for j in np.flatnonzero(none):  # an interior point without a direction: its
            if j not in starts and j not in ends:  # predecessor's, or none
                if none[j - 1]:
                    normals[j] = 0.0
                else:
                    normals[j] = normals[j - 1]
                none[j] = False
        mitres = []
        for j in range(len(proj)):  # one vector at each joint, the same for both segments
            nxt = (j + 1) % len(proj)
            a = None if none[ends[j]] else normals[ends[j]]
            b = None if none[starts[nxt]] else normals[starts[nxt]]
            if a is None or b is None:
                m = a if b is None else b
                m = np.zeros(2) if m is None else m
            else:
                c = 1.0 + float(a @ b)
                m = (a + b) / c if c > 0.25 else (a + b) / max(np.linalg.norm(a + b), 0.5)
            mitres.append((ends[j], starts[nxt], m))
        for e, s, m in mitres:
            normals[e] = normals[s] = m
        plans.append((pts, normals, starts, ends))
    vecs = np.concatenate([n for _, n, _, _ in plans])
    size = np.linalg.norm(vecs, axis=1)
    moving = size > 0
    step = np.zeros(len(vecs))
    if np.any(moving):
        uv = np.concatenate([p for p, _, _, _ in plans])[moving]
        speed = _speeds(pieces, uv, vecs[moving] / size[moving, None])
        with np.errstate(divide="ignore"):
            step[moving] = np.minimum(np.where(speed > 0, reach / speed, SEAM_MAX_UV),
                                      SEAM_MAX_UV)
    moves = vecs * step[:, None]
    at = 0
    for loop, (pts, _, starts, ends) in zip(loops, plans):
        mv = moves[at:at + len(pts)]
        at += len(pts)
        mv[starts] = mv[np.roll(ends, 1)]  # a joint moves once, the same for both segments
        for seg, s0 in zip(loop, starts):
            seg[:, :2] = (pts[s0:s0 + len(seg)] + mv[s0:s0 + len(seg)]) * seg[:, 2:]


def _extend(piece: Piece, margin: float) -> Piece:
    """The piece continued by ``margin`` (unit-domain units) past each side that lies on the
    domain's border (de Casteljau extrapolates exactly), so the pushed-out trims have surface
    to keep."""
    a0, a1, b0, b1 = piece.domain
    cp = piece.cp
    lo = [-margin / (a1 - a0) if a0 <= 0.0 else 0.0, -margin / (b1 - b0) if b0 <= 0.0 else 0.0]
    hi = [1 + margin / (a1 - a0) if a1 >= 1.0 else 1.0,
          1 + margin / (b1 - b0) if b1 >= 1.0 else 1.0]
    for axis in (0, 1):
        if hi[axis] > 1.0:
            cp = split(cp, hi[axis], axis)[0]
        if lo[axis] < 0.0:
            cp = split(cp, lo[axis] / hi[axis], axis)[1]
    du, dv = a1 - a0, b1 - b0
    return Piece(cp, (a0 + lo[0] * du, a0 + hi[0] * du, b0 + lo[1] * dv, b0 + hi[1] * dv),
                 kind=piece.kind, patch=piece.patch)


def shape_faces(shape) -> list:
    """The faces of ``shape`` in explorer order (the order of the scene's surfaces)."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out.append(TopoDS.Face(ex.Current()))
        ex.Next()
    return out


def convert_shape(shape, progress=None, faces: list | None = None) -> list[FaceRecord]:
    """Every face of ``shape`` (or the given ``faces`` of it) converted (``progress(done,
    total)`` called as it goes). A face that fails raises CadError naming its index and
    type."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
    from OCP.TopoDS import TopoDS

    faces = shape_faces(shape) if faces is None else faces
    conv = BRepBuilderAPI_NurbsConvert(shape, True)
    shared = SharedEdges(conv.Shape(), _size(shape))
    out = []
    for i, face in enumerate(faces):
        try:
            image = TopoDS.Face(conv.ModifiedShape(face))
            out.append(convert_face(face, image, shared))
        except CadError as exc:
            raise CadError(f"face {i} ({surface_type(face)}): {exc}") from None
        if progress is not None:
            progress(i + 1, len(faces))
    return out


def _size(shape) -> float:
    """The largest side of the shape's bounding box."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    lo, hi = box.CornerMin(), box.CornerMax()
    return max(hi.X() - lo.X(), hi.Y() - lo.Y(), hi.Z() - lo.Z())
