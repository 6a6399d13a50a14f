"""What the viewer's sliders and mouse change: a flat dict of named numbers -> a Scene.

The page knows nothing of cameras: it draws the sliders :func:`sliders` lists and sends back
every value by name. The mouse moves the same names (orbit: azimuth/elevation, pan: target,
zoom: distance). Scene parameters (issue 17's ``[parameters]``) are one more group, named
``parameters.NAME`` (so no parameter name can clash with a camera name): their values are
bound exactly, as rationals on the slider's grid of :data:`STEPS` steps, and the scene is
read again from its text with them (:func:`apply`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..errors import RaytraceError
from ..scene.model import Camera, Scene
from ..scene.parameters import Parameter, declared, file_error, number_expression

#: the value name of scene parameter ``c`` is ``parameters.c``
PARAMETER = "parameters."
#: a parameter slider has this many steps from its minimum to its maximum
STEPS = 400


@dataclass(frozen=True)
class Slider:
    """One slider of the page (``name`` is the key of its value)."""

    name: str
    label: str
    minimum: float
    maximum: float
    step: float
    value: float  # the scene file's value (the page starts there, and returns on reset)
    group: str = "camera"

    def to_json(self) -> dict:
        return {"name": self.name, "label": self.label, "min": self.minimum,
                "max": self.maximum, "step": self.step, "value": self.value,
                "group": self.group}


@dataclass(frozen=True)
class Orbit:
    """The scene camera as an orbit: a fixed frame (e1, e2 across, e3 up) around a target.

    Azimuth 0 and the file's elevation reproduce the file's camera position exactly (up to
    rounding): the frame is built from it.
    """

    e1: tuple[float, float, float]
    e2: tuple[float, float, float]
    e3: tuple[float, float, float]
    base: Camera

    @classmethod
    def of(cls, camera: Camera) -> Orbit:
        up = _unit(np.array(camera.up, dtype=np.float64))
        back = np.array(camera.position, dtype=np.float64) - np.array(camera.look_at)
        across = back - np.dot(back, up) * up
        if np.linalg.norm(across) < 1e-12 * max(np.linalg.norm(back), 1e-300):
            across = np.cross(up, [1.0, 0.0, 0.0])
            if np.linalg.norm(across) < 1e-6:
                across = np.cross(up, [0.0, 1.0, 0.0])
        e1 = _unit(across)
        e2 = np.cross(up, e1)
        return cls(tuple(e1), tuple(e2), tuple(up), camera)

    def frame(self) -> list[list[float]]:
        """e1, e2, e3 (the page pans in the view plane with them)."""
        return [list(self.e1), list(self.e2), list(self.e3)]

    def values(self) -> dict[str, float]:
        """The file camera's slider values."""
        cam = self.base
        back = np.array(cam.position, dtype=np.float64) - np.array(cam.look_at)
        distance = float(np.linalg.norm(back))
        elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(
            np.dot(back, self.e3)) / distance))))
        azimuth = math.degrees(math.atan2(float(np.dot(back, self.e2)),
                                          float(np.dot(back, self.e1))))
        return {"azimuth": azimuth, "elevation": elevation, "distance": distance,
                "fov": cam.fov, "target_x": cam.look_at[0], "target_y": cam.look_at[1],
                "target_z": cam.look_at[2]}

    def camera(self, values: dict[str, float]) -> Camera:
        """The camera these slider values describe (others as in the file)."""
        base = self.values()
        v = {k: float(values.get(k, base[k])) for k in base}
        for key, value in v.items():
            if not math.isfinite(value):
                raise RaytraceError(f"view value {key} must be a finite number, not {value}")
        if v["distance"] <= 0:
            raise RaytraceError(f"view distance must be positive, not {v['distance']}")
        az, el = math.radians(v["azimuth"]), math.radians(max(-89.9, min(89.9, v["elevation"])))
        e1, e2, e3 = (np.array(e) for e in (self.e1, self.e2, self.e3))
        target = np.array([v["target_x"], v["target_y"], v["target_z"]])
        offset = v["distance"] * (math.cos(el) * (math.cos(az) * e1 + math.sin(az) * e2)
                                  + math.sin(el) * e3)
        changes = {"position": tuple(float(x) for x in target + offset),
                   "look_at": tuple(float(x) for x in target)}
        if self.base.projection == "orthographic":  # zoom scales the view height
            changes["height"] = self.base.height * v["distance"] / base["distance"]
        else:
            changes["fov"] = min(179.0, max(0.1, v["fov"]))
        return dataclasses.replace(self.base, **changes)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class ParameterRange:
    """A parameter slider, exactly: ``low + k * step`` for k = 0 .. STEPS, and the file's
    value (which need not be on that grid)."""

    name: str
    low: Fraction
    high: Fraction
    value: Fraction
    declared: bool  # from ... to ... in the file (else: around the value)

    @property
    def step(self) -> Fraction:
        return (self.high - self.low) / STEPS

    def exact(self, raw: object) -> Fraction:
        """The page's value ``raw`` as the exact rational to bind: a float is the nearest grid
        point (or the file's value, if it is that value's double); a Fraction or int is
        itself, a string such as "1/3" is read exactly."""
        what = f"parameter {self.name}"
        if isinstance(raw, bool):
            raise RaytraceError(f"{what} must be a number, not a boolean")
        if isinstance(raw, (int, Fraction)):
            return Fraction(raw)
        if isinstance(raw, str):
            return number_expression(raw, lambda m: RaytraceError(f"{what}: {m}"))
        if not isinstance(raw, float) or not math.isfinite(raw):
            raise RaytraceError(f"{what} must be a finite number, not {raw!r}")
        if raw == float(self.value):
            return self.value
        return self.low + round((Fraction(raw) - self.low) / self.step) * self.step


def around(value: Fraction) -> tuple[Fraction, Fraction]:
    """The slider range of a parameter declared without one: from 0 to twice its value (so
    ``w = 1``: 0 to 2, ``t = -0.5``: -1 to 0), or -1 to 1 for a value of 0."""
    if value == 0:
        return Fraction(-1), Fraction(1)
    return min(Fraction(0), 2 * value), max(Fraction(0), 2 * value)


@functools.lru_cache(maxsize=4)
def declared_parameters(text: str, path: str = "<string>") -> dict[str, Parameter]:
    """The ``[parameters]`` a scene's text declares, with their ranges (the text already
    accepted by the scene reader; do not change the dict: it is cached)."""
    top = tomllib.loads(text.removeprefix("\ufeff"))
    return declared(top, file_error(path, text))


def parameter_ranges(scene: Scene, text: str | None = None) -> dict[str, ParameterRange]:
    """Name -> slider range of every parameter ``scene`` binds: the declared from..to (and
    the value, if outside it), else :func:`around` the value; ``text`` is the scene's TOML
    (without it every range is around the value)."""
    decl = declared_parameters(text, scene.path) if text is not None and scene.parameters \
        else {}
    out = {}
    for name, value in scene.parameters:
        p = decl.get(name)
        if p is not None and p.start is not None and p.start != p.end:
            low, high = min(p.start, p.end, value), max(p.start, p.end, value)
            out[name] = ParameterRange(name, low, high, value, True)
        else:
            out[name] = ParameterRange(name, *around(value), value, False)
    return out


def format_exact(value: Fraction) -> str:
    """``value`` as the page shows it: ``3``, ``-3/2``."""
    return str(value.numerator) if value.denominator == 1 else \
        f"{value.numerator}/{value.denominator}"


def sliders(scene: Scene, text: str | None = None) -> list[Slider]:
    """Every slider of the page for ``scene``, in order: the camera's, then one for each
    scene parameter (group "parameters"; ranges from ``text``, see :func:`parameter_ranges`).
    """
    orbit = Orbit.of(scene.camera)
    v = orbit.values()
    d = v["distance"]
    out = [Slider("azimuth", "azimuth (degrees)", -180.0, 180.0, 0.5, v["azimuth"]),
           Slider("elevation", "elevation (degrees)", -89.0, 89.0, 0.5,
                  max(-89.0, min(89.0, v["elevation"]))),
           Slider("distance", "distance", d / 20, d * 5, d / 400, d)]
    if scene.camera.projection != "orthographic":
        out.append(Slider("fov", "field of view (degrees)", 1.0, 150.0, 0.5, v["fov"]))
    for r in parameter_ranges(scene, text).values():
        label = r.name if r.declared else f"{r.name} (no range declared: 0 to twice it)"
        out.append(Slider(PARAMETER + r.name, label, float(r.low), float(r.high),
                          float(r.step), float(r.value), "parameters"))
    return out


def view_values(scene: Scene) -> dict[str, float]:
    """The scene file's values of every name :func:`apply` reads (sliders and mouse)."""
    values = Orbit.of(scene.camera).values()
    values.update({PARAMETER + name: float(value) for name, value in scene.parameters})
    return values


@functools.lru_cache(maxsize=4)
def _bound(text: str, path: str, values: tuple[tuple[str, Fraction], ...]) -> Scene:
    from ..scene.parse import parse_scene_text  # (the parser builds scenes: import late)
    return parse_scene_text(text, path, dict(values))


def apply(scene: Scene, values: Mapping[str, object], text: str | None = None) -> Scene:
    """``scene`` as the page's ``values`` show it (unknown names are refused).

    Parameter values (``parameters.NAME``) are bound exactly (:meth:`ParameterRange.exact`)
    by reading ``text``, the scene's TOML, again with them; camera values equal to the
    file's keep that scene's own camera exactly (a camera written with parameters follows
    them), others give the orbit camera about the file's camera.
    """
    base = view_values(scene)
    orbit = Orbit.of(scene.camera)  # (about the file's camera, whatever the parameters)
    unknown = sorted(set(values) - set(base))
    if unknown:
        raise RaytraceError(f"unknown view value(s) {', '.join(unknown)}")
    bound = dict(scene.parameters)
    given = {k[len(PARAMETER):]: v for k, v in values.items() if k.startswith(PARAMETER)}
    if given:
        ranges = parameter_ranges(scene, text)
        exact = {**bound, **{n: ranges[n].exact(v) for n, v in given.items()}}
        if exact != bound:
            if text is None:
                raise RaytraceError("changing a scene parameter needs the scene's text")
            scene = _bound(text, scene.path, tuple(exact.items()))
    camera_values = {k: v for k, v in values.items() if not k.startswith(PARAMETER)}
    if all(v == base[k] for k, v in camera_values.items()):
        return scene
    return dataclasses.replace(scene, camera=orbit.camera(camera_values))
