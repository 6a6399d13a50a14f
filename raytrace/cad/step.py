"""STEP and IGES files -> an OpenCASCADE shape (OCP), with file errors as :class:`CadError`."""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile

from . import EXTRA_MESSAGE, CadError


@contextlib.contextmanager
def _captured_stdout(into: list):
    """OpenCASCADE's STEP parser prints its errors with C++ stdio, past Python: catch file
    descriptor 1 for the duration, and hand back its lines (the first error goes into ours)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            into.extend(re.sub(r"\x1b\[[0-9;]*m", "", text).splitlines())


def _first_error(lines: list[str]) -> str:
    for line in lines:
        if "ERR" in line or "Error" in line:
            text = line.strip(" *\t")
            text = re.sub(r"^ERR\s+\w+\s*:\s*", "", text)
            return "; " + re.sub(r"\s+", " ", text).strip(" *")
    return ""


def _ocp():
    try:
        from OCP.Message import Message, Message_Gravity
    except ImportError:
        raise CadError(EXTRA_MESSAGE) from None
    # OpenCASCADE prints its own diagnostics and statistics to stdout; ours is one line
    printers = Message.DefaultMessenger_s().Printers()
    for i in range(1, printers.Length() + 1):
        printers.Value(i).SetTraceLevel(Message_Gravity.Message_Fail)


def read_shape(path: str, kind: str):
    """The shape in the STEP (``kind = "step"``) or IGES (``"iges"``) file at ``path``.

    Raises CadError for a missing file, a file that is not STEP / IGES, or one whose
    transfer gives no faces (a truncated file typically)."""
    return _read(path, kind, xcaf=False)[0]


def _read(path: str, kind: str, xcaf: bool):
    """(shape, XCAF document or None): :func:`read_shape`, for STEP with ``xcaf`` through
    OpenCASCADE's XCAF reader (one parse gives the shape and the file's colours and names;
    the shape is the same the plain reader gives, ``Reader().OneShape()``)."""
    _ocp()
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    if not os.path.exists(path):
        raise CadError("no such file; check the path")
    if not os.path.isfile(path):
        raise CadError("is not a regular file")
    name = "STEP" if kind == "step" else "IGES"
    doc = None
    if kind == "step":
        with open(path, "rb") as handle:  # OpenCASCADE reads any text "successfully"
            head = handle.read(64).lstrip()
        if not head.startswith(b"ISO-10303-21"):
            raise CadError("is not a STEP file (it does not start with ISO-10303-21;)")
        if xcaf:
            from OCP.STEPCAFControl import STEPCAFControl_Reader
            from OCP.TCollection import TCollection_ExtendedString
            from OCP.TDocStd import TDocStd_Document
            doc = TDocStd_Document(TCollection_ExtendedString("raytrace"))
            reader = STEPCAFControl_Reader()
            reader.SetColorMode(True)
            reader.SetNameMode(True)
        else:
            from OCP.STEPControl import STEPControl_Reader
            reader = STEPControl_Reader()
    else:
        from OCP.IGESControl import IGESControl_Reader
        reader = IGESControl_Reader()
    said: list[str] = []
    with _captured_stdout(said):
        status = reader.ReadFile(path)
        if status != IFSelect_ReturnStatus.IFSelect_RetDone:
            transferred = 0
        elif doc is not None:
            transferred = reader.Reader().NbShapes() if reader.Transfer(doc) else 0
        else:
            transferred = reader.TransferRoots()
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        m = re.search(r"Line (\d+)", _first_error(said))
        raise CadError(f"OpenCASCADE cannot read this {name} file (truncated, or not "
                       f"{name}){_first_error(said)}", int(m.group(1)) if m else None)
    if transferred == 0:
        raise CadError(f"the {name} file holds no shape OpenCASCADE can transfer"
                       f"{_first_error(said)}")
    shape = (reader.Reader() if doc is not None else reader).OneShape()
    if shape.IsNull() or not TopExp_Explorer(shape, TopAbs_FACE).More():
        raise CadError(f"the {name} file holds no faces (truncated?)")
    return shape, doc


def write_step(shape, path: str) -> None:
    """Write ``shape`` to a STEP file (AP214), for tests and the scene generator."""
    _ocp()
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    Interface_Static.SetCVal_s("write.step.schema", "AP214")
    writer.Transfer(shape, STEPControl_AsIs)
    if writer.Write(path) != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise CadError(f"OpenCASCADE could not write {path}")


def count_solids(shape) -> int:
    """Solids in ``shape`` (a bare shell or face set counts as one body)."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    n, ex = 0, TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        n += 1
        ex.Next()
    return max(n, 1)


def bounds(shape) -> tuple:
    """The shape's bounding box ((x0, y0, z0), (x1, y1, z1)) from its geometry (OCC's quick
    box, a little loose on curved faces: it frames the default camera)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box, False)
    lo, hi = box.CornerMin(), box.CornerMax()
    return (lo.X(), lo.Y(), lo.Z()), (hi.X(), hi.Y(), hi.Z())


def read_shape_colors(path: str, kind: str):
    """(shape, faces, per-face colour or None, per-face name or None) of a STEP or IGES file.
    STEP colours and names come through XCAF: a face's own colour, else the nearest coloured
    shape containing it; the names of the assemblies, parts and instances containing it."""
    try:
        shape, doc = _read(path, kind, xcaf=kind == "step")
    except CadError:
        raise
    except Exception:  # (an OCC exception in XCAF's own transfer: read the plain way)
        shape, doc = _read(path, kind, xcaf=False)
    from .faces import shape_faces
    faces = shape_faces(shape)
    if doc is not None:
        try:
            top, got = _xcaf_faces(doc)
            if len(got) == len(faces) and any(c is not None for _, c, _ in got):
                return top, [f for f, _, _ in got], [c for _, c, _ in got], \
                    [n for _, _, n in got]
            if len(got) == len(faces) and all(f.IsSame(g) for f, (g, _, _) in zip(faces, got)):
                return shape, faces, [None] * len(faces), [n for _, _, n in got]
        except (ImportError, AttributeError, NameError):
            raise  # (our bug, not the file's)
        except Exception:  # colours are a nicety: a file XCAF cannot read keeps its grey
            pass
    return shape, faces, [None] * len(faces), [None] * len(faces)


def _label_name(label) -> str | None:
    from OCP.TDataStd import TDataStd_Name

    attr = TDataStd_Name()
    return attr.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), attr) \
        else None


def _xcaf_faces(doc) -> list:
    """(shape, [(face, colour or None, name or None)] in explorer order), from the XCAF
    document of the file (the shape: its free shapes, in one compound if several; a face's
    name: the names of the assemblies, parts or instances above it, outermost first)."""
    from OCP.BRep import BRep_Builder
    from OCP.collections import Sequence_TDF_Label
    from OCP.Quantity import Quantity_Color
    from OCP.TDF import TDF_Label
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopoDS import TopoDS, TopoDS_Compound, TopoDS_Iterator
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colors = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    labels = Sequence_TDF_Label()
    shapes.GetFreeShapes(labels)
    kinds = (XCAFDoc_ColorType.XCAFDoc_ColorSurf, XCAFDoc_ColorType.XCAFDoc_ColorGen)

    def color_of(s):
        c = Quantity_Color()
        for k in kinds:
            if colors.GetColor(s, k, c):
                return (c.Red(), c.Green(), c.Blue())
        return None

    def name_of(s):
        """The name the file gives the shape (an assembly, part or instance), or None; an
        instance without a name of its own takes its part's."""
        label = TDF_Label()
        if s.ShapeType() == TopAbs_FACE or not shapes.Search(s, label, True, True, False):
            return None
        got = _label_name(label)
        ref = TDF_Label()
        if (got is None or got.startswith("=>")) and XCAFDoc_ShapeTool.IsReference_s(label) \
                and XCAFDoc_ShapeTool.GetReferredShape_s(label, ref):
            got = _label_name(ref)
        # (OpenCASCADE's writer names an unnamed product after itself: no name of the user's)
        if got is None or got.startswith(("=>", "Open CASCADE STEP translator")):
            return None
        return got

    out: list = []

    def walk(s, inherited, path):  # depth first, as TopExp_Explorer visits the faces
        c = color_of(s) or inherited
        if s.ShapeType() == TopAbs_FACE:
            out.append((TopoDS.Face(s), c, " / ".join(path) or None))
            return
        name = name_of(s)
        path = path + [name] if name and (not path or path[-1] != name) else path
        it = TopoDS_Iterator(s)
        while it.More():
            walk(it.Value(), c, path)
            it.Next()

    tops = [shapes.GetShape_s(labels.Value(i)) for i in range(1, labels.Length() + 1)]
    for top in tops:
        walk(top, None, [])
    if len(tops) == 1:
        return tops[0], out
    compound, builder = TopoDS_Compound(), BRep_Builder()
    builder.MakeCompound(compound)
    for top in tops:
        builder.Add(compound, top)
    return compound, out


def write_iges(shape, path: str) -> None:
    """Write ``shape`` to an IGES file (5.3, B-rep mode), for tests."""
    _ocp()
    from OCP.IGESControl import IGESControl_Writer

    writer = IGESControl_Writer("MM", 1)
    writer.AddShape(shape)
    writer.ComputeModel()
    if not writer.Write(path):
        raise CadError(f"OpenCASCADE could not write {path}")


def check_solids_closed(shape, faces: list) -> None:
    """Refuse a solid whose shells are open (an edge bounding one face only, seams and
    degenerate edges aside): its inside would show through. Faces outside solids (surface
    models) are not checked."""
    from OCP.BRep import BRep_Tool
    from OCP.collections import (
        IndexedDataMap_TopoDS_Shape_List_TopoDS_Shape_TopTools_ShapeMapHasher as EdgeFaces,
    )
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS

    ex, body = TopExp_Explorer(shape, TopAbs_SOLID), 0
    while ex.More():
        edge_faces = EdgeFaces()
        TopExp.MapShapesAndAncestors_s(ex.Current(), TopAbs_EDGE, TopAbs_FACE, edge_faces)
        free = []
        for i in range(1, edge_faces.Size() + 1):
            owners = edge_faces.FindFromIndex(i)
            if owners.Size() != 1:
                continue
            edge = TopoDS.Edge(edge_faces.FindKey(i))
            face = TopoDS.Face(owners.First())
            if not BRep_Tool.Degenerated_s(edge) and not BRep_Tool.IsClosed_s(edge, face):
                free.append(face)
        if free:
            index = next((k for k, f in enumerate(faces) if f.IsSame(free[0])), "?")
            raise CadError(f"body {body} is not closed: {len(free)} edge(s) bound only one "
                           f"face (the first at face {index}); its inside would show")
        body += 1
        ex.Next()


def write_step_colors(shape, path: str, color, face_colors: dict | None = None) -> None:
    """Write ``shape`` to STEP through XCAF with a colour for the part and, optionally, for
    some faces ({face index in explorer order: (r, g, b)}), for tests and scenes."""
    _ocp()
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    from .faces import shape_faces
    rgb = Quantity_TypeOfColor.Quantity_TOC_RGB
    doc = TDocStd_Document(TCollection_ExtendedString("raytrace"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colors = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    label = shapes.AddShape(shape, False)
    colors.SetColor(label, Quantity_Color(*color, rgb), XCAFDoc_ColorType.XCAFDoc_ColorGen)
    faces = shape_faces(shape)
    for index, c in (face_colors or {}).items():
        sub = shapes.AddSubShape(label, faces[index])
        colors.SetColor(sub, Quantity_Color(*c, rgb), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
    writer = STEPCAFControl_Writer()
    writer.SetColorMode(True)
    writer.Transfer(doc, STEPControl_AsIs)
    if writer.Write(path) != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise CadError(f"OpenCASCADE could not write {path}")


def write_step_assembly(name: str, parts: list, path: str) -> None:
    """Write an assembly ``name`` of ``parts`` [(shape, part name, instance name or "",
    (dx, dy, dz))] to STEP through XCAF, each part placed once by its translation, for tests."""
    _ocp()
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("raytrace"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    top = shapes.NewShape()
    TDataStd_Name.Set_s(top, TCollection_ExtendedString(name))
    for shape, part_name, instance, move in parts:
        label = shapes.AddShape(shape, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(part_name))
        trsf = gp_Trsf()
        trsf.SetTranslation(gp_Vec(*move))
        component = shapes.AddComponent(top, label, TopLoc_Location(trsf))
        if instance:
            TDataStd_Name.Set_s(component, TCollection_ExtendedString(instance))
    shapes.UpdateAssemblies()
    writer = STEPCAFControl_Writer()
    writer.SetNameMode(True)
    said: list[str] = []
    with _captured_stdout(said):  # (the writer's statistics go to stdout)
        writer.Transfer(doc, STEPControl_AsIs)
        status = writer.Write(path)
    if status != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise CadError(f"OpenCASCADE could not write {path}")


def check_declared_solids(path: str, shape, faces: list) -> None:
    """Refuse a STEP file that declares more solids (MANIFOLD_SOLID_BREP entities, counted in
    its text) than OpenCASCADE made of it: the reader turns a solid whose CLOSED_SHELL is open
    into a bare shell, which would render with its inside showing. Names a face at the hole."""
    import re

    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    with open(path, "rb") as handle:
        text = handle.read().decode("latin-1")
    declared = len(re.findall(r"=\s*MANIFOLD_SOLID_BREP\s*\(", text, flags=re.IGNORECASE))
    made, ex = 0, TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        made += 1
        ex.Next()
    if declared <= made:
        return
    from OCP.BRep import BRep_Tool
    from OCP.collections import (
        IndexedDataMap_TopoDS_Shape_List_TopoDS_Shape_TopTools_ShapeMapHasher as EdgeFaces,
    )
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    edge_faces = EdgeFaces()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, edge_faces)
    free = []
    for i in range(1, edge_faces.Size() + 1):
        owners = edge_faces.FindFromIndex(i)
        edge = TopoDS.Edge(edge_faces.FindKey(i))
        if owners.Size() == 1 and not BRep_Tool.Degenerated_s(edge) and \
                not BRep_Tool.IsClosed_s(edge, TopoDS.Face(owners.First())):
            free.append(TopoDS.Face(owners.First()))
    where = ""
    if free:
        index = next((k for k, f in enumerate(faces) if f.IsSame(free[0])), "?")
        where = f": {len(free)} edge(s) bound only one face (the first at face {index})"
    raise CadError(f"{declared - made} of the {declared} solid(s) the file declares "
                   f"(MANIFOLD_SOLID_BREP) is not closed{where}; its inside would show")
