"""Sample parts built in code with OCP, for the tests, ``scripts/make_cad_scenes.py`` and the
benchmark: a filleted box, a revolved profile with a cross hole, a loft through B-spline
sections, and the shelled, filleted bottle of OpenCASCADE's tutorial (without its thread)."""

from __future__ import annotations

import math


def _edges(shape) -> list:
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out, ex = [], TopExp_Explorer(shape, TopAbs_EDGE)
    while ex.More():
        out.append(TopoDS.Edge(ex.Current()))
        ex.Next()
    return out


def filleted_box(dx: float = 2.0, dy: float = 1.5, dz: float = 1.0, radius: float = 0.2):
    """A box with every edge rounded: 6 planes, 12 cylinders, 8 sphere corners (poles)."""
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt

    box = BRepPrimAPI_MakeBox(gp_Pnt(-dx / 2, -dy / 2, -dz / 2), dx, dy, dz).Shape()
    fillet = BRepFilletAPI_MakeFillet(box)
    for e in _edges(box):
        fillet.Add(radius, e)
    return fillet.Shape()


def _polygon_wire(points):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakePolygon
    from OCP.gp import gp_Pnt

    poly = BRepBuilderAPI_MakePolygon()
    for p in points:
        poly.Add(gp_Pnt(*p))
    poly.Close()
    return poly.Wire()


def revolved_with_hole():
    """A flanged sleeve: an L-shaped profile with a chamfer revolved once about z (planes,
    cylinders, a cone, the seam on each), then a radial hole drilled through the sleeve (its
    cylinder faces get a hole loop each)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakeRevol
    from OCP.gp import gp_Ax1, gp_Ax2, gp_Dir, gp_Pnt

    profile = _polygon_wire([(0.4, 0, 0), (1.2, 0, 0), (1.2, 0, 0.25), (0.75, 0, 0.35),
                             (0.75, 0, 1.2), (0.4, 0, 1.2)])
    face = BRepBuilderAPI_MakeFace(profile).Face()
    solid = BRepPrimAPI_MakeRevol(face, gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)),
                                  2 * math.pi).Shape()
    drill = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(-2, 0, 0.8), gp_Dir(1, 0, 0)), 0.18,
                                     4.0).Shape()
    return BRepAlgoAPI_Cut(solid, drill).Shape()


def _bspline_section(z: float, radius: float, wobble: float, phase: float):
    """A closed B-spline through 8 points of a wobbly circle at height z (periodic
    interpolation), as a wire."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeWire
    from OCP.collections import HArray1_gp_Pnt
    from OCP.GeomAPI import GeomAPI_Interpolate
    from OCP.gp import gp_Pnt

    n = 8
    pts = HArray1_gp_Pnt(1, n)
    for i in range(n):
        a = 2 * math.pi * i / n
        r = radius * (1 + wobble * math.cos(2 * a + phase))
        pts.SetValue(i + 1, gp_Pnt(r * math.cos(a), r * math.sin(a), z))
    interp = GeomAPI_Interpolate(pts, True, 1e-9)
    interp.Perform()
    edge = BRepBuilderAPI_MakeEdge(interp.Curve()).Edge()
    return BRepBuilderAPI_MakeWire(edge).Wire()


def loft():
    """A smooth solid lofted through three closed B-spline sections: one B-spline side face
    (closed in one direction: a seam) and two planar caps trimmed by B-spline loops."""
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    thru = BRepOffsetAPI_ThruSections(True, False, 1e-6)
    for z, r, w, ph in ((0.0, 1.0, 0.15, 0.0), (0.8, 0.6, 0.25, 0.8), (1.6, 0.9, 0.1, 1.7)):
        thru.AddWire(_bspline_section(z, r, w, ph))
    thru.Build()
    return thru.Shape()


def bottle(width: float = 1.0, height: float = 1.4, thickness: float = 0.6):
    """OpenCASCADE's tutorial bottle (its thread left out): a profile of two arcs and lines,
    extruded, every edge filleted, a neck fused on top, and the solid shelled open at the neck:
    planes, cylinders, B-splines of the fillets, an offset shell."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeWire,
        BRepBuilderAPI_Transform,
    )
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.BRepOffsetAPI import BRepOffsetAPI_MakeThickSolid
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakePrism
    from OCP.collections import List_TopoDS_Shape
    from OCP.GC import GC_MakeArcOfCircle, GC_MakeSegment
    from OCP.gp import gp, gp_Ax2, gp_Dir, gp_Pnt, gp_Trsf, gp_Vec
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    p1, p2 = gp_Pnt(-width / 2, 0, 0), gp_Pnt(-width / 2, -thickness / 4, 0)
    p3 = gp_Pnt(0, -thickness / 2, 0)
    p4, p5 = gp_Pnt(width / 2, -thickness / 4, 0), gp_Pnt(width / 2, 0, 0)
    e1 = BRepBuilderAPI_MakeEdge(GC_MakeSegment(p1, p2).Value()).Edge()
    e2 = BRepBuilderAPI_MakeEdge(GC_MakeArcOfCircle(p2, p3, p4).Value()).Edge()
    e3 = BRepBuilderAPI_MakeEdge(GC_MakeSegment(p4, p5).Value()).Edge()
    half = BRepBuilderAPI_MakeWire(e1, e2, e3).Wire()
    mirror = gp_Trsf()
    mirror.SetMirror(gp.OX_s())
    other = TopoDS.Wire(BRepBuilderAPI_Transform(half, mirror).Shape())
    wire = BRepBuilderAPI_MakeWire()
    wire.Add(half)
    wire.Add(other)
    face = BRepBuilderAPI_MakeFace(wire.Wire()).Face()
    body = BRepPrimAPI_MakePrism(face, gp_Vec(0, 0, height)).Shape()
    fillet = BRepFilletAPI_MakeFillet(body)
    for e in _edges(body):
        fillet.Add(thickness / 12, e)
    body = fillet.Shape()
    neck_h, neck_r = height / 10, thickness / 4
    neck = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, height), gp_Dir(0, 0, 1)), neck_r,
                                    neck_h).Shape()
    body = BRepAlgoAPI_Fuse(body, neck).Shape()
    top, top_z = None, -math.inf  # the neck's top face, opened by the shell
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_Plane
    ex = TopExp_Explorer(body, TopAbs_FACE)
    while ex.More():
        f = TopoDS.Face(ex.Current())
        s = BRep_Tool.Surface_s(f)
        if isinstance(s, Geom_Plane) and s.Location().Z() > top_z:
            top, top_z = f, s.Location().Z()
        ex.Next()
    remove = List_TopoDS_Shape()
    remove.Append(top)
    shell = BRepOffsetAPI_MakeThickSolid()
    shell.MakeThickSolidByJoin(body, remove, -thickness / 50, 1e-3)
    return shell.Shape()


def cone_and_sphere():
    """Two bodies in one compound: a cone with its apex (a degenerate edge) and a whole
    sphere (one face: a seam and two poles)."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCone, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
    from OCP.TopoDS import TopoDS_Compound

    cone = BRepPrimAPI_MakeCone(gp_Ax2(gp_Pnt(-1.1, 0, -0.6), gp_Dir(0, 0, 1)), 0.8, 0.0,
                                1.4).Shape()
    sphere = BRepPrimAPI_MakeSphere(gp_Pnt(1.0, 0, 0), 0.8).Shape()
    compound, builder = TopoDS_Compound(), BRep_Builder()
    builder.MakeCompound(compound)
    builder.Add(compound, cone)
    builder.Add(compound, sphere)
    return compound


PARTS = {"filleted_box": filleted_box, "cone_sphere": cone_and_sphere,
         "revolved_hole": revolved_with_hole, "loft": loft, "bottle": bottle}


#: The solids of :func:`write_rhino_primitives`: a unit sphere at the origin, a capped cylinder
#: (axis z through (2.5, 0), radius 0.7, z in [-1, 1]) and a box, for analytic references.
RHINO_SPHERE = ((0.0, 0.0, 0.0), 1.0)
RHINO_CYLINDER = ((2.5, 0.0), 0.7, (-1.0, 1.0))
RHINO_BOX = ((-3.5, -0.6, -1.0), (-2.0, 0.6, 0.5))


def write_rhino_primitives(path: str) -> None:
    """A .3dm file (rhino3dm) of a sphere (one face: a seam and two poles), a capped cylinder
    and a box, coloured per object."""
    import rhino3dm as r

    model = r.File3dm()
    (c, radius) = RHINO_SPHERE
    (cx, cy), cr, (z0, z1) = RHINO_CYLINDER
    lo, hi = RHINO_BOX
    breps = [r.Brep.CreateFromSphere(r.Sphere(r.Point3d(*c), radius)),
             r.Brep.CreateFromCylinder(r.Cylinder(r.Circle(r.Point3d(cx, cy, z0), cr), z1 - z0),
                                       True, True),
             r.Brep.CreateFromBox(r.Box(r.BoundingBox(*lo, *hi)))]
    for brep, color in zip(breps, ((200, 120, 60, 255), (70, 130, 200, 255),
                                   (110, 180, 90, 255))):
        attrs = r.ObjectAttributes()
        attrs.ColorSource = r.ObjectColorSource.ColorFromObject
        attrs.ObjectColor = color
        model.Objects.AddBrep(brep, attrs)
    if not model.Write(path, 7):
        raise OSError(f"rhino3dm could not write {path}")


#: The tube of :func:`write_rhino_tube`: axis z, outer and inner radius, z from 0 to height.
RHINO_TUBE = (1.0, 0.5, 0.8)


def write_rhino_tube(path: str) -> None:
    """A .3dm file (rhino3dm) of a capped thick tube: an extrusion of a circle with a smaller
    one as inner profile, so both caps are planes trimmed by an outer loop and a hole."""
    import rhino3dm as r

    outer_r, inner_r, height = RHINO_TUBE
    ext = r.Extrusion.Create(r.Circle(r.Point3d(0, 0, 0), outer_r).ToNurbsCurve(), height,
                             True)
    # the inner profile is given in the profile plane's own coordinates: the axis (the world
    # origin) there is (-O.X, -O.Y) along the plane's axes
    plane = ext.GetProfilePlane(0)
    o, x, y = plane.Origin, plane.XAxis, plane.YAxis
    centre = r.Point3d(-(o.X * x.X + o.Y * x.Y + o.Z * x.Z), -(o.X * y.X + o.Y * y.Y + o.Z * y.Z),
                       0.0)
    if not ext.AddInnerProfile(r.Circle(centre, inner_r).ToNurbsCurve()):
        raise OSError("rhino3dm refused the tube's inner profile")
    model = r.File3dm()
    model.Objects.AddBrep(ext.ToBrep(False))
    if not model.Write(path, 7):
        raise OSError(f"rhino3dm could not write {path}")


def write_rhino_tilted(path: str) -> None:
    """A .3dm file (rhino3dm) of a box and a capped cylinder, each turned about a skew axis and
    moved, so that no edge lies along a coordinate axis or plane; both on layer "Parts", the
    box named "tilted box"."""
    import rhino3dm as r

    box = r.Brep.CreateFromBox(r.Box(r.BoundingBox(-0.5, -0.4, -0.3, 0.5, 0.4, 0.3)))
    box.Transform(r.Transform.Rotation(0.7, r.Vector3d(1, 2, 3), r.Point3d(0, 0, 0)))
    cylinder = r.Brep.CreateFromCylinder(
        r.Cylinder(r.Circle(r.Point3d(0, 0, -0.4), 0.45), 0.8), True, True)
    cylinder.Transform(r.Transform.Rotation(1.1, r.Vector3d(-2, 1, 0.5), r.Point3d(0, 0, 0)))
    cylinder.Transform(r.Transform.Translation(1.6, 0.3, -0.2))
    model = r.File3dm()
    layer = r.Layer()
    layer.Name = "Parts"
    index = model.Layers.Add(layer)
    for brep, name in ((box, "tilted box"), (cylinder, "")):
        attrs = r.ObjectAttributes()
        attrs.Name = name
        attrs.LayerIndex = index
        model.Objects.AddBrep(brep, attrs)
    if not model.Write(path, 7):
        raise OSError(f"rhino3dm could not write {path}")
