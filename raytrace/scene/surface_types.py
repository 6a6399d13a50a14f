"""The one table of ``[[surface]]`` types: each type's name, the keys it accepts and its reader.

``parse.py`` reads a surface's ``type`` (default ``"algebraic"``), checks its keys against
:attr:`SurfaceType.keys` (an unknown key is an error naming file, line and the nearest known
key) and calls :attr:`SurfaceType.read`, which returns the one result type :data:`Surface`.
The order of :data:`SURFACE_TYPES` is the order the error for an unknown ``type`` lists them.

Adding a type is one entry here:

* an algebraic kind (an equation the scene computes: CAD readers, parameters, ...):
  ``SurfaceType("name", "one line for errors and docs", COMPUTED_KEYS + ("own", "keys"),
  read_name)``, with ``read_name(ctx: Context, t: Table) -> Surface`` reading the keys from
  ``t`` (``t.number``, ``t.vec3``, ``t.string``, ... name file, line and field in their errors;
  raise ``t.error(key, message)`` for anything else) and, for a computed equation, returning
  ``parse_algebraic.computed_surface(ctx, t, t.path, poly, note)``;
* a patch family: ``family("name", ("own", "keys"), read_name, "doc")``, with
  ``read_name(ctx, t) -> PatchPieces`` returning the rational Bezier pieces
  (``raytrace.patches`` builds them); the keys every patch shares (:data:`PATCH_KEYS`: material,
  ``front``, ``shading``, ``trim``, ``overlay``, ``isolines``) and the trims, the control-net
  overlays and the isolines are read for it (scene/parse_overlays.py).

Then add a scene in scenes/ that uses it, its golden image, and a row in the README's table of
types: ``tests/test_surface_types.py`` checks all three, and the unknown-key error, per type.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import parse_patches as pp
from .model import AlgebraicSurface, ParametricSurface, RegionSurface
from .parse_algebraic import read_algebraic, read_material, read_region
from .parse_cad import CAD_KEYS, parse_cad_surface
from .parse_constructions import (
    read_bundles,
    read_implicitized,
    read_interpolated,
    read_pencils,
)
from .parse_lines import BASIS_KEYS, CURVE_KEYS, read_basis_plot, read_curve
from .parse_overlays import read_overlays
from .reader import Context, Table

#: What every reader returns (a CAD file's reader: a tuple of them, one per face, which
#: parse.py flattens into the scene's surfaces).
Surface = AlgebraicSurface | RegionSurface | ParametricSurface


@dataclass(frozen=True)
class SurfaceType:
    """One ``type = "..."`` of ``[[surface]]``."""

    name: str
    doc: str  # one line: what the type is
    keys: tuple[str, ...]  # every key it accepts, "type" first, in the order errors list them
    read: Callable[[Context, Table], Surface]  # the table (its keys checked) -> the surface
    #: patch families only: their own keys (what ``implicitized``'s ``patch = {...}`` accepts)
    #: and the reader of their pieces
    family_keys: tuple[str, ...] = ()
    build: Callable[[Context, Table], pp.PatchPieces] | None = None


#: The keys of every algebraic surface whose equation is computed (all but the equation).
COMPUTED_KEYS = ("type", "name", "clip", "color", "back_color", "factor_colors", "ambient",
                 "diffuse", "specular", "shininess", "front", "intersections")
#: The keys every patch family accepts besides its own.
PATCH_KEYS = ("type", "name", "color", "back_color", "ambient", "diffuse", "specular",
              "shininess", "front", "shading", "trim", "overlay", "isolines")


def family(name: str, keys: tuple[str, ...], build: Callable[[Context, Table], pp.PatchPieces],
           doc: str) -> SurfaceType:
    """A patch family's entry: its own ``keys`` and the reader ``build`` of its pieces."""

    def read(ctx: Context, t: Table) -> ParametricSurface | tuple[ParametricSurface, ...]:
        surface = pp.parse_patch_surface(ctx, t, name, read_material(t), build)
        overlays = read_overlays(ctx, t, surface)  # (its control net: surfaces of their own)
        return (surface,) + overlays if overlays else surface

    return SurfaceType(name, doc, PATCH_KEYS + keys, read, family_keys=keys, build=build)


def _cad_file(ctx: Context, t: Table) -> tuple[ParametricSurface, ...]:
    # (the CAD reader checks its own keys: the same CAD_KEYS as this entry's)
    return parse_cad_surface(ctx, t.data, t.path)


def _implicitized(ctx: Context, t: Table) -> AlgebraicSurface:
    # (its patch may be of any family: the reader is handed the table's families)
    return read_implicitized(ctx, t, {s.name: s for s in SURFACE_TYPES.values() if s.build})


SURFACE_TYPES: dict[str, SurfaceType] = {s.name: s for s in (
    SurfaceType("algebraic", "the surface f(x, y, z) = 0 of an equation or coefficient rows",
                ("type", "name", "equation", "coefficients", "clip", "color", "back_color",
                 "factor_colors", "ambient", "diffuse", "specular", "shininess", "front",
                 "intersections"), read_algebraic),
    SurfaceType("region", "a solid: where a boolean tree of inequalities holds, clipped",
                ("type", "name", "condition", "clip", "color", "factor_colors", "cap_color",
                 "ambient", "diffuse", "specular", "shininess"), read_region),
    SurfaceType("interpolated", "the algebraic surface through given points and curves",
                COMPUTED_KEYS + ("degree", "basis", "points", "curves"), read_interpolated),
    SurfaceType("implicitized", "the implicit equation of a rational patch",
                COMPUTED_KEYS + ("patch", "offset"), _implicitized),
    SurfaceType("pencils", "the ruled quadric of two pencils of planes",
                COMPUTED_KEYS + ("planes",), read_pencils),
    SurfaceType("bundles", "the cubic of three bundles of planes",
                COMPUTED_KEYS + ("planes",), read_bundles),
    family("bezier", ("control_points", "weights"), pp.read_bezier,
           "one (rational) tensor-product Bezier patch"),
    family("bezier_mesh", ("vertices", "patches", "degree", "index_base"), pp.read_bezier_mesh,
           "Bezier patches indexing a shared vertex list (the teapot)"),
    family("height_field", ("heights", "x_range", "y_range"), pp.read_height_field,
           "the nonparametric Bezier patch z = s(x, y) of a grid of heights"),
    family("nurbs", ("control_points", "weights", "degree", "knots_u", "knots_v", "periodic"),
           pp.read_nurbs, "a NURBS surface"),
    family("bspline", ("control_points", "degree", "knots_u", "knots_v", "periodic"),
           pp.read_bspline, "a (non-rational) B-spline surface"),
    family("triangular", ("degree", "control_points", "weights"), pp.read_triangular,
           "a (rational) triangular Bezier patch"),
    family("plane", ("points",), pp.read_plane, "the parallelogram of three points"),
    family("bilinear", ("corners",), pp.read_bilinear, "the bilinear patch of four corners"),
    family("ruled", ("curves",), pp.read_ruled, "the ruled (lofted) surface of two curves"),
    family("tabulated", ("curve", "vector"), pp.read_tabulated,
           "a curve swept along a vector"),
    family("cone", ("curve", "apex"), pp.read_cone, "the cone of a curve and an apex"),
    family("revolution", ("profile", "axis_point", "axis", "angle"), pp.read_revolution,
           "a profile curve turned about an axis"),
    family("coons", ("u0", "u1", "v0", "v1"), pp.read_coons,
           "the linear Coons patch of four boundary curves"),
    family("gordon", ("u_curves", "v_params", "v_curves", "u_params"), pp.read_gordon,
           "the Gordon surface of a curve network"),
    family("hermite", ("points", "du", "dv", "twist"), pp.read_hermite,
           "the bicubic Hermite patch"),
    family("catmull_rom", ("points",), pp.read_catmull_rom,
           "bicubic patches through a grid of points"),
    family("rational", ("x", "y", "z", "w", "s_range", "t_range"), pp.read_rational,
           "a patch given by polynomial expressions in s and t"),
    family("swept", ("profile", "path"), pp.read_swept, "a profile carried along a path"),
    family("tube", ("curve", "radius"), pp.read_tube, "a circle swept along a curve"),
    SurfaceType("curve", "any curve table drawn as a line of constant width, shaded flat",
                CURVE_KEYS, read_curve),
    SurfaceType("basis_plot", "the graphs of Bernstein or B-spline basis functions, as lines",
                BASIS_KEYS, read_basis_plot),
    family("catmull_clark", ("vertices", "faces", "index_base", "levels"),
           pp.read_catmull_clark, "the Catmull-Clark limit surface of a closed mesh"),
    family("section", ("equation", "center", "normal", "up", "size", "positive_color",
                       "negative_color", "line_color", "line_width"), pp.read_section,
           "a plane rectangle coloured by the sign of f, its zero curve drawn"),
    family("bundle_patch", ("planes",), pp.read_bundle_patch,
           "the cubic triangular patch of three bundles of planes"),
    SurfaceType("step", "every face of a STEP part, as trimmed NURBS (the [cad] extra)",
                CAD_KEYS, _cad_file),
    SurfaceType("iges", "every face of an IGES part, as trimmed NURBS (the [cad] extra)",
                CAD_KEYS, _cad_file),
    SurfaceType("3dm", "every face of a Rhino .3dm file, as trimmed NURBS (the [cad] extra)",
                CAD_KEYS, _cad_file),
)}
