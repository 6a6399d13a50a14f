"""One frame of an animation: its number, parameter values and orbit phase, and the scene they
give. Shared by the animation loop (animate.py) and the Dask tasks (distributed.py), which
both build a frame's scene from the scene text alone.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

from .scene.model import Scene
from .scene.parameters import Orbit


@dataclass(frozen=True)
class Frame:
    """One frame: its number, parameter values, orbit phase (0..1) and output file."""

    index: int
    values: dict[str, Fraction]
    phase: Fraction
    path: str
    key: str = ""


def orbit_camera(scene: Scene, orbit: Orbit | None, phase: Fraction) -> Scene:
    """``scene`` with its camera turned about the orbit's axis by ``phase`` of its turns."""
    if orbit is None or phase == 0:
        return scene
    import numpy as np

    angle = 2.0 * math.pi * orbit.turns * float(phase)
    k = np.array(orbit.axis) / np.linalg.norm(orbit.axis)
    c = np.array(orbit.center)

    def turn(p) -> tuple:  # Rodrigues' rotation about k through c
        v = np.array(p) - c
        r = v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * (k @ v) * (
            1 - math.cos(angle))
        return tuple(float(x) for x in r + c)

    cam = scene.camera
    up = np.array(cam.up)
    up = up * math.cos(angle) + np.cross(k, up) * math.sin(angle) + k * (k @ up) * (
        1 - math.cos(angle))
    camera = dataclasses.replace(cam, position=turn(cam.position), look_at=turn(cam.look_at),
                                 up=tuple(float(x) for x in up))
    return dataclasses.replace(scene, camera=camera)


def frame_scene(text: str, path: str, frame: Frame, orbit: Orbit | None) -> Scene:
    """The scene of one frame: its parameters bound, its camera on the orbit."""
    from .scene.parse import parse_scene_text
    return orbit_camera(parse_scene_text(text, path, frame.values), orbit, frame.phase)
