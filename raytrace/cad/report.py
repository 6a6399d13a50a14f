"""What ``raytrace info part.step`` prints: bodies, faces by surface type, trim loops, and the
continuity across each shared edge (G0 / G1 / G2 from the two faces' normals and normal
curvatures across the edge, sampled at points of the edge curve)."""

from __future__ import annotations

from collections import Counter

import numpy as np

#: Across a shared edge: normals within this angle (radians) are G1; normal curvatures across
#: the edge within this (relative to the larger, or absolute for flat) are G2.
G1_ANGLE = 1e-6
G2_RELATIVE = 1e-4


def _curvature_across(face, edge, t: float):
    """(outward unit normal, normal curvature in the direction across the edge) of ``face``
    at the edge's parameter t, or None where the surface is singular."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d, BRepAdaptor_Surface
    from OCP.BRepLProp import BRepLProp_SLProps
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_REVERSED

    uv = BRepAdaptor_Curve2d(edge, face).Value(t)
    props = BRepLProp_SLProps(BRepAdaptor_Surface(face), uv.X(), uv.Y(), 2, 1e-9)
    p, tan = gp_Pnt(), gp_Vec()
    BRepAdaptor_Curve(edge).D1(t, p, tan)
    return _across(props, tan, -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0)


def _across(props, tan, sign: float):
    """(outward unit normal, normal curvature across the curve of tangent ``tan``) from a
    surface's local properties (BRepLProp or GeomLProp SLProps), ``sign`` -1 where the face's
    outside is -(S_u x S_v); None where the surface is singular."""
    from OCP.gp import gp_Dir

    if not props.IsNormalDefined() or not props.IsCurvatureDefined():
        return None
    n = props.Normal()
    normal = np.array([n.X(), n.Y(), n.Z()])
    across = np.cross(normal, [tan.X(), tan.Y(), tan.Z()])
    if np.linalg.norm(across) == 0:
        return None
    across /= np.linalg.norm(across)
    # normal curvature along `across`: Euler's formula with the principal directions
    d1, d2 = gp_Dir(), gp_Dir()
    props.CurvatureDirections(d1, d2)
    c1 = float(np.dot(across, [d1.X(), d1.Y(), d1.Z()]))
    k = props.MaxCurvature() * c1 * c1 + props.MinCurvature() * (1 - c1 * c1)
    return sign * normal, sign * k


def _level(samples) -> int:
    """G0, G1 or G2 (0, 1, 2) from (side a, side b) pairs of :func:`_across` at points of one
    edge (pairs with a None skipped)."""
    level = 2
    for sa, sb in samples:
        if sa is None or sb is None:
            continue
        angle = float(np.arccos(np.clip(sa[0] @ sb[0], -1.0, 1.0)))
        if angle > G1_ANGLE:
            return 0
        # the two faces lie on opposite sides of the edge: "across" flips with the face,
        # the normal curvature along a line does not
        if abs(sa[1] - sb[1]) > G2_RELATIVE * max(abs(sa[1]), abs(sb[1]), 1.0):
            level = 1
    return level


#: How many of the file's body names ``info`` lists (the most faces first).
NAMES_SHOWN = 8

#: Where along each shared edge its continuity is sampled (fractions of its parameter range).
EDGE_SAMPLES = (0.21, 0.5, 0.79)


def rhino_edge_continuity(edges) -> Counter:
    """{"G0": n, "G1": n, "G2": n} over a .3dm part's shared edges (rhino.EdgeFaces)."""
    from OCP.GeomLProp import GeomLProp_SLProps

    out: Counter = Counter()
    for e in edges:
        a, b = e.curve.FirstParameter(), e.curve.LastParameter()
        samples = []
        for t in a + (b - a) * np.array(EDGE_SAMPLES):
            tan = e.curve.DN(t, 1)
            sides = []
            for surface, curve2d, sign in e.faces:
                uv = curve2d.Value(t)
                sides.append(_across(GeomLProp_SLProps(surface, uv.X(), uv.Y(), 2, 1e-9),
                                     tan, sign))
            samples.append(tuple(sides))
        out[f"G{_level(samples)}"] += 1
    return out


def edge_continuity(shape) -> Counter:
    """{"G0": n, "G1": n, "G2": n} over the edges shared by two faces (seams excluded)."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    out: Counter = Counter()
    for edge, faces in two_face_edges(shape):
        curve = BRepAdaptor_Curve(edge)
        a, b = curve.FirstParameter(), curve.LastParameter()
        ts = a + (b - a) * np.array(EDGE_SAMPLES)
        level = _level([tuple(_curvature_across(f, edge, t) for f in faces) for t in ts])
        out[f"G{level}"] += 1
    return out


def two_face_edges(shape) -> list:
    """[(edge, (face, face))] for every edge of ``shape`` that bounds exactly two distinct
    faces (no degenerate edges; a seam bounds one face twice and is left out)."""
    from OCP.BRep import BRep_Tool
    from OCP.collections import (
        IndexedDataMap_TopoDS_Shape_List_TopoDS_Shape_TopTools_ShapeMapHasher as EdgeFaces,
    )
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    ancestors = EdgeFaces()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, ancestors)
    out = []
    for i in range(1, ancestors.Size() + 1):
        owners = ancestors.FindFromIndex(i)
        edge = TopoDS.Edge(ancestors.FindKey(i))
        if owners.Size() < 2 or BRep_Tool.Degenerated_s(edge):
            continue
        if owners.Size() == 2:  # (iterating an OCP list is slow: First and Last are not)
            distinct = [owners.First()] + ([] if owners.Last().IsSame(owners.First())
                                           else [owners.Last()])
        else:
            distinct = []
            for f in owners:
                if not any(f.IsSame(g) for g in distinct):
                    distinct.append(f)
        if len(distinct) == 2:
            out.append((edge, (TopoDS.Face(distinct[0]), TopoDS.Face(distinct[1]))))
    return out


def describe(part, shape=None) -> list[str]:
    """The lines ``raytrace info`` prints for a CAD part (parse_cad.CadPart), with edge
    continuity when the OpenCASCADE ``shape`` is given."""
    records = part.records
    kinds = Counter(r.surface_type for r in records)
    holes = sum(len(r.loops) - 1 for r in records)
    pieces = sum(len(r.pieces) for r in records)
    degrees = Counter((p.cp.shape[0] - 1, p.cp.shape[1] - 1) for r in records
                      for p in r.pieces)
    body = "body" if part.bodies == 1 else "bodies"
    lines = [f"  {part.bodies} {body}, {len(records)} faces: " + ", ".join(
        f"{n} {k}" for k, n in sorted(kinds.items())),
        f"  trim loops: {len(records)} outer, {holes} holes",
        f"  {pieces} rational Bezier pieces of degree " + ", ".join(
            f"{m} x {n} ({c})" for (m, n), c in sorted(degrees.items())),
        f"  reversed faces (front on the -(S_u x S_v) side): "
        f"{sum(r.reversed for r in records)}",
        f"  largest edge tolerance {max(r.tolerance for r in records):.2g}; "
        + (f"{shared_edges(records)} shared edges decide hits near them (within 16 x it; "
           "near vertices the trims, pushed out by 3 x it)"
           if any(r.edge_refs for r in records) else
           "trims pushed out by 3 x it, so neighbours overlap instead of cracking")]
    named = Counter(n for n in part.names if n)
    if named:
        shown = ", ".join(f"'{n}' ({c} faces)" for n, c in named.most_common(NAMES_SHOWN))
        more = len(named) - NAMES_SHOWN
        lines.append(f"  names from the file: {shown}" + (f", and {more} more" if more > 0 else ""))
    if part.bounds is not None:
        lo, hi = part.bounds
        lines.append(f"  bounds {[round(v, 6) for v in lo]} to {[round(v, 6) for v in hi]}")
    if shape is not None or part.edges:
        cont = edge_continuity(shape) if shape is not None else \
            rhino_edge_continuity(part.edges)
        lines.append(f"  shared edges: {sum(cont.values())}, continuity across them: " +
                     ", ".join(f"{k} {cont[k]}" for k in ("G0", "G1", "G2")))
    return lines


def shared_edges(records) -> int:
    """How many distinct shared 3-D edges (seams included) the faces' trims refer to."""
    return len({id(ref.edge) for r in records for loop in r.edge_refs for ref in loop
                if ref is not None})
