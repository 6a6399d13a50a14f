"""[[surface]] tables of ``type = "step" | "iges" | "3dm"``, and CAD files given directly to
``raytrace render part.step``: every B-rep face becomes one :class:`ParametricSurface`
(trimmed rational Bezier pieces, raytrace/cad/faces.py), traced like any trimmed ``nurbs``.

Keys: ``path`` (relative to the scene file), ``transform`` (a 4 x 4 row-major affine matrix
applied to the part, ``[[a, b, c, tx], [d, e, f, ty], [g, h, i, tz], [0, 0, 0, 1]]``) or
``scale`` (a number) and ``translate`` ([x, y, z]) applied in that order, ``name``, the
material keys and ``shading``. Without ``color``, faces take the file's colours where it has
them (STEP through XCAF, 3dm object colours), else the default grey.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from .. import config
from ..cad import CadError, placement
from ..errors import SceneError
from .model import Camera, ImageSettings, Light, Material, ParametricSurface, Scene
from .parse_algebraic import read_material
from .reader import Context, Table, check_number, type_name

CAD_TYPES = ("step", "iges", "3dm")
CAD_KEYS = ("type", "path", "name", "color", "back_color", "ambient", "diffuse", "specular",
            "shininess", "shading", "transform", "scale", "translate")
#: File name endings read directly by ``raytrace render`` / ``info`` (no scene file).
CAD_SUFFIXES = {".step": "step", ".stp": "step", ".iges": "iges", ".igs": "iges", ".3dm": "3dm"}


@dataclasses.dataclass
class CadPart:
    """A CAD file read and converted: one record per face, and the file's colour per face."""

    records: list  # raytrace.cad.faces.FaceRecord
    colors: list  # (r, g, b) or None, per face
    bodies: int  # solids (STEP/IGES) or Breps (3dm)
    bounds: tuple | None = None  # ((x0, y0, z0), (x1, y1, z1)) of the faces, for framing
    shape: object = None  # the OpenCASCADE shape (STEP / IGES), for info's edge continuity
    names: list = dataclasses.field(default_factory=list)  # per face: its body's name or None
    edges: list = dataclasses.field(default_factory=list)  # .3dm: rhino.EdgeFaces, for info
    kind: str = "step"  # "step", "iges" or "3dm"


def cad_kind(path: str) -> str | None:
    """"step", "iges" or "3dm" for a file name with a CAD ending, else None."""
    return CAD_SUFFIXES.get(os.path.splitext(path)[1].lower())


def read_part(path: str, kind: str, progress: bool = False) -> CadPart:
    """Read and convert the CAD file at ``path`` (raises CadError)."""
    report = None
    if progress:
        import sys

        def report(done: int, total: int) -> None:
            if done == total or done % 200 == 0:
                print(f"\r{os.path.basename(path)}: {done}/{total} faces converted",
                      end="\n" if done == total else "", file=sys.stderr, flush=True)
    if kind == "3dm":
        from ..cad import rhino
        got = rhino.read_part(path, report)
        return CadPart(got.records, got.colors, got.bodies, got.bounds, names=got.names,
                       edges=got.edges, kind=kind)
    from ..cad import faces, step
    shape, face_list, colors, names = step.read_shape_colors(path, kind)
    step.check_solids_closed(shape, face_list)
    records = faces.convert_shape(shape, report, face_list)
    if kind == "step":  # (after the faces: an open trim loop is the more precise message)
        step.check_declared_solids(path, shape, face_list)
    return CadPart(records, colors, step.count_solids(shape), step.bounds(shape), shape,
                   names=names, kind=kind)


def _transform(t: Table):
    """The 4 x 4 affine matrix of ``transform``, or of ``scale`` then ``translate``."""
    if t.has("transform"):
        if t.has("scale") or t.has("translate"):
            raise t.error("transform", "give either transform or scale/translate, not both")
        rows = t.raw("transform")
        if not isinstance(rows, list) or len(rows) != 4 or not all(
                isinstance(r, list) and len(r) == 4 for r in rows):
            raise t.error("transform", f"must be 4 rows of 4 numbers, not {type_name(rows)}")
        m = np.array([[check_number(t, ("transform", i, j), v) for j, v in enumerate(r)]
                      for i, r in enumerate(rows)])
        problem = placement.affine_problem(m)
        if problem:
            raise t.error("transform", problem)
        return m
    return placement.affine(t.number("scale", 1.0, minimum=0, exclusive_min=True),
                            t.vec3("translate", [0.0, 0.0, 0.0]))


def surfaces_of(part: CadPart, material: Material, own_color: bool, loc, name: str,
                shading: str = "phong", matrix=None) -> tuple:
    """One ParametricSurface per face of ``part`` (moved by the 4 x 4 ``matrix``)."""
    m = placement.affine() if matrix is None else matrix
    flip = placement.mirrors(m)  # a mirror turns S_u x S_v inside out
    moved_edges: dict = {}  # (each shared edge moved once, for both of its faces)
    out = []
    names = part.names or [None] * len(part.records)
    for i, (rec, color, body) in enumerate(zip(part.records, part.colors, names)):
        mat = material if own_color or color is None else dataclasses.replace(
            material, color=tuple(color))
        out.append(ParametricSurface(
            kind="cad face", pieces=placement.moved(rec.pieces, m), loops=tuple(rec.loops),
            edges=placement.moved_edges(rec.edge_refs, m, moved_edges),
            material=mat, loc=loc, name=f"{name} face {i} ({rec.surface_type})"
                                        + (f" of {body}" if body else ""),
            front="negative" if rec.reversed != flip else "positive", shading=shading,
            note=(f"exact: the file's own NURBS surface (a {rec.surface_type})"
                  if part.kind == "3dm" else
                  f"exact: OpenCASCADE's NURBS conversion of a {rec.surface_type}")
            + f", edge tolerance {rec.tolerance:.1g}"))
    return tuple(out)


def parse_cad_surface(ctx: Context, data: Any, path: tuple) -> tuple:
    """A [[surface]] table of a CAD type -> a tuple of ParametricSurface, one per face."""
    from .parse_patches import SHADINGS
    t = Table(ctx, data, path, CAD_KEYS)
    kind = t.string("type", choices=CAD_TYPES)
    rel = t.string("path")
    base = os.path.dirname(ctx.path) if ctx.path not in ("", "<string>") else "."
    file = os.path.normpath(os.path.join(base, rel))
    matrix = _transform(t)
    try:
        part = read_part(file, kind)
    except CadError as exc:
        raise t.error("path", f"{rel}: {exc}") from None
    out = surfaces_of(part, read_material(t), t.has("color"), ctx.loc(path + ("type",)),
                      t.string("name", os.path.basename(rel)),
                      t.string("shading", "phong", choices=SHADINGS), matrix)
    limit = config.PATCH_MAX_COORDINATE  # (as for every patch: what doubles can trace)
    big = placement.largest_coordinate(p for f in out for p in f.pieces)
    if not big <= limit:
        key = "transform" if t.has("transform") else "scale" if t.has("scale") else "path"
        raise t.error(key, f"puts the part's control points {big:.3g} from the origin; beyond "
                           f"{limit:g} double precision cannot trace them (scale it down)")
    return out


def default_view(surfaces: tuple, bounds=None) -> tuple[Camera, tuple[Light, ...]]:
    """A camera framing ``bounds`` (else the surfaces' control points) from the front right,
    above, and two lights (a key light over the camera's shoulder, a fill light, ambient)."""
    v = placement.default_view([p for s in surfaces for p in s.pieces], bounds)
    camera = Camera(position=v["eye"], look_at=v["centre"], up=(0.0, 0.0, 1.0), fov=v["fov"])
    return camera, (Light("point", position=v["key"], intensity=0.9),
                    Light("point", position=v["fill"], intensity=0.35, shadows=False),
                    Light("ambient", intensity=0.12))


def load_cad_scene(path: str, progress: bool = False) -> Scene:
    """A CAD file as a whole scene: its faces, a camera framing it, default lights."""
    try:
        part = read_part(path, cad_kind(path), progress)
    except CadError as exc:
        raise SceneError(str(exc), path, exc.line) from None
    from .model import FileLoc
    surfaces = surfaces_of(part, Material(color=(0.75, 0.77, 0.8)), False,
                           FileLoc(path, None, "face"), os.path.basename(path))
    camera, lights = default_view(surfaces, part.bounds)
    return Scene(path=path, camera=camera, image=ImageSettings(640, 480),
                 lights=lights, surfaces=surfaces)


def info_lines(path: str) -> list[str]:
    """``raytrace info part.step``: the part's bodies, faces by type, trims, edge continuity."""
    from ..cad import report
    try:
        part = read_part(path, cad_kind(path), progress=False)
        return [f"CAD file {path} ({cad_kind(path)})"] + report.describe(part, part.shape)
    except CadError as exc:
        raise SceneError(str(exc), path, exc.line) from None
