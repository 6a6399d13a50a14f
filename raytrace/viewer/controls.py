"""What the viewer's sliders and mouse change: a flat dict of named numbers -> a Scene.

The page knows nothing of cameras: it draws the sliders :func:`sliders` lists and sends back
every value by name. The mouse moves the same names (orbit: azimuth/elevation, pan: target,
zoom: distance). Scene parameters (an animation's ``[parameters]``) are one more group of
sliders here, and one more step in :func:`apply`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import RaytraceError
from ..scene.model import Camera, Scene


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


def sliders(scene: Scene) -> list[Slider]:
    """Every slider of the page for ``scene``, in order."""
    orbit = Orbit.of(scene.camera)
    v = orbit.values()
    d = v["distance"]
    out = [Slider("azimuth", "azimuth (degrees)", -180.0, 180.0, 0.5, v["azimuth"]),
           Slider("elevation", "elevation (degrees)", -89.0, 89.0, 0.5,
                  max(-89.0, min(89.0, v["elevation"]))),
           Slider("distance", "distance", d / 20, d * 5, d / 400, d)]
    if scene.camera.projection != "orthographic":
        out.append(Slider("fov", "field of view (degrees)", 1.0, 150.0, 0.5, v["fov"]))
    return out


def view_values(scene: Scene) -> dict[str, float]:
    """The scene file's values of every name :func:`apply` reads (sliders and mouse)."""
    return Orbit.of(scene.camera).values()


def apply(scene: Scene, values: dict[str, float]) -> Scene:
    """``scene`` as the page's ``values`` show it (unknown names are refused)."""
    known = set(view_values(scene))
    unknown = sorted(set(values) - known)
    if unknown:
        raise RaytraceError(f"unknown view value(s) {', '.join(unknown)}")
    return dataclasses.replace(scene, camera=Orbit.of(scene.camera).camera(values))
