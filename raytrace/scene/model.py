"""The scene description: plain dataclasses, each value checked, each with its file location."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..algebra import Polynomial


@dataclass(frozen=True)
class FileLoc:
    """Where a value was written: ``path:line`` and the dotted field name."""

    path: str
    line: int | None
    field: str

    def __str__(self) -> str:
        line = f":{self.line}" if self.line else ""
        return f"{self.path}{line}: {self.field}"


Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Camera:
    position: Vec3 = (0.0, -10.0, 0.0)
    look_at: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 0.0, 1.0)
    fov: float = 40.0
    projection: str = "perspective"  # or "orthographic"
    height: float = 2.0  # orthographic view height in world units
    near: float | None = None  # None: relative to the camera's distance (config)
    far: float | None = None


@dataclass(frozen=True)
class ImageSettings:
    width: int = 320
    height: int = 240
    samples: int = 1
    background: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Light:
    kind: str  # "point", "directional" or "ambient"
    position: Vec3 = (0.0, 0.0, 0.0)  # point lights
    direction: Vec3 = (0.0, 0.0, -1.0)  # directional lights: the way the light travels
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    shadows: bool = True


@dataclass(frozen=True)
class Material:
    color: Vec3 = (0.8, 0.8, 0.8)
    back_color: Vec3 | None = None  # None: a darker shade of color
    factor_colors: tuple[Vec3, ...] | str | None = None  # per irreducible factor, or "auto"
    ambient: float = 1.0  # multiplies the ambient light
    diffuse: float = 0.8
    specular: float = 0.3
    shininess: float = 40.0


@dataclass(frozen=True)
class Clip:
    """A clip volume (box or sphere), and/or a condition: the surface shows only inside the
    volume and where the boolean tree of inequalities holds (its roots are cut out)."""

    kind: str  # "none", "box" or "sphere"
    lo: Vec3 = (0.0, 0.0, 0.0)  # box corner / sphere centre
    hi: Vec3 = (0.0, 0.0, 0.0)  # box corner
    radius: float = 0.0
    condition: object = None  # algebra.region.Leaf | Node, or None
    condition_source: str = ""  # its text
    condition_loc: FileLoc | None = None  # where it was written (build-time errors)


@dataclass(frozen=True)
class Intersection:
    """The curve where the surface meets another surface g = 0 (``with``: its equation, or
    ``surface``: the name of an algebraic surface of the scene, the curve then drawn on both),
    drawn on the surface as a line ``width`` pixels wide (antialiased, unlit)."""

    polynomial: Polynomial | None  # g, or None for a named surface
    surface: str  # the other surface's name ("" with an equation)
    source: str  # the equation text or the name, for info
    width: float  # pixels
    color: Vec3
    loc: FileLoc


@dataclass(frozen=True)
class AlgebraicSurface:
    polynomial: Polynomial
    source: str  # the equation text, or "coefficients"
    clip: Clip
    material: Material
    loc: FileLoc
    name: str = ""
    front: str = "positive"  # which side of f = 0 is the front: "positive" (f > 0) or "negative"
    construction: str = ""  # how the equation was computed (interpolated surfaces)
    intersections: tuple[Intersection, ...] = ()  # curves drawn where other surfaces meet it


@dataclass(frozen=True)
class RegionSurface:
    """The solid where a boolean tree of inequalities holds, cut by its clip volume; the
    cut faces ("caps") are drawn in ``cap_color``."""

    condition: object  # algebra.region.Leaf | Node
    source: str  # the condition text
    clip: Clip
    material: Material
    cap_color: Vec3
    loc: FileLoc
    name: str = ""
    front: str = "positive"  # a solid is seen from outside: always its front


@dataclass(frozen=True)
class Section:
    """A plane rectangle coloured by the sign of a polynomial, its zero curve drawn."""

    polynomial: Polynomial
    positive_color: Vec3
    negative_color: Vec3
    line_color: Vec3
    line_width: float  # pixels


@dataclass(frozen=True)
class Isolines:
    """Parameter lines drawn on a patch surface: u = k * u_step and v = k * v_step (or, with
    ``knots``, the borders of its Bezier pieces: a B-spline's knot lines), each ``width``
    pixels wide whatever the distance (antialiased, unlit)."""

    u: float = 0.1  # spacing in u
    v: float = 0.1  # spacing in v
    width: float = 1.5  # pixels
    color: Vec3 = (0.05, 0.05, 0.05)
    knots: bool = False  # the pieces' borders instead of the spacings


@dataclass(frozen=True)
class ParametricSurface:
    """A patch surface of any family, already converted to rational Bezier pieces
    (``raytrace.patches.pack.Piece``) with its trim loops in the (u, v) domain."""

    kind: str  # the scene type: "bezier", "nurbs", "revolution", ...
    pieces: tuple
    loops: tuple  # each a list of (degree + 1, 3) homogeneous (w u, w v, w) segments
    material: Material
    loc: FileLoc
    name: str = ""
    front: str = "positive"  # "positive": the side S_u x S_v points to is the front
    shading: str = "phong"  # or "zebra", "isophotes", "gaussian", "mean"
    note: str = "exact"  # how the Bezier pieces represent the surface (sweeps: to what error)
    edges: tuple = ()  # per loop, per segment its patches.pack.EdgeRef or None (CAD faces)
    section: Section | None = None  # for type = "section": what colours the plane
    # the exact rational map (algebra.implicitize.Parametrization) where the family has one
    # (one Bezier patch, a triangle, power-basis expressions, three bundles): base points,
    # implicitization
    parametrization: object = None
    isolines: Isolines | None = None  # the u and v lines drawn over the shading


@dataclass(frozen=True)
class Scene:
    path: str
    camera: Camera
    image: ImageSettings
    lights: tuple[Light, ...]
    surfaces: tuple[AlgebraicSurface | RegionSurface | ParametricSurface, ...]
    parameters: tuple = ()  # ((name, Fraction value), ...): the [parameters] bound here

    @classmethod
    def from_toml(cls, text: str, path: str = "<string>") -> Scene:
        """A scene from TOML ``text``, with the checks and ``path:line: field:`` messages of
        a scene file (raises SceneError)."""
        return _toml_reader(text, path)


#: The scene reader, scene/parse.py's parse_scene_text: it registers itself here when it
#: loads (the package's __init__ loads it), because these classes cannot import the parser
#: that builds them (an import cycle).
_toml_reader: Callable[[str, str], Scene] | None = None


def register_toml_reader(reader: Callable[[str, str], Scene]) -> None:
    """Called once by scene/parse.py: the reader behind :meth:`Scene.from_toml`."""
    global _toml_reader
    _toml_reader = reader
