"""Where a CAD part goes in the scene: its affine transform applied to the Bezier pieces, the
checks the scene reader reports, and the default camera and lights that frame a part."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..patches.pack import Piece


def affine(scale: float = 1.0, translate=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 4 x 4 matrix of a uniform ``scale`` followed by ``translate``."""
    m = np.eye(4)
    m[:3, :3] *= scale
    m[:3, 3] = translate
    return m


def affine_problem(m: np.ndarray) -> str | None:
    """Why the 4 x 4 matrix ``m`` is not a usable affine transform, or None."""
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        return "the last row of an affine transform is [0, 0, 0, 1]"
    if np.linalg.slogdet(m[:3, :3])[0] == 0 or np.linalg.cond(m[:3, :3]) > 1e12:
        return "is singular (or nearly): it flattens the part"
    return None


def mirrors(m: np.ndarray) -> bool:
    """Whether ``m`` turns space inside out (then every face's front changes side)."""
    return bool(np.linalg.slogdet(m[:3, :3])[0] < 0)


def moved(pieces: list[Piece], m: np.ndarray) -> tuple:
    """The pieces under ``m``: an affine map of the projected points is the same map of the
    homogeneous ones, so this is exact (to rounding)."""
    if np.array_equal(m, np.eye(4)):
        return tuple(pieces)
    return tuple(dataclasses.replace(p, cp=p.cp @ m.T) for p in pieces)


def moved_edges(refs: list, m: np.ndarray, done: dict) -> tuple:
    """A face's edge references (per loop, per segment: patches.pack.EdgeRef or None) with
    their 3-D curves under ``m``; ``done`` maps each edge already moved (by id) to its image,
    so the two faces of an edge keep sharing one. (No sense changes: the face's side of an
    edge is N x E', which a mirror maps as it maps everything.)"""
    if np.array_equal(m, np.eye(4)):
        return tuple(tuple(loop) for loop in refs)
    out = []
    for loop in refs:
        row = []
        for ref in loop:
            if ref is not None:
                edge = done.get(id(ref.edge))
                if edge is None:
                    edge = done[id(ref.edge)] = dataclasses.replace(
                        ref.edge, segments=tuple(seg @ m.T for seg in ref.edge.segments),
                        band=ref.edge.band * scale_of(m))
                ref = dataclasses.replace(ref, edge=edge)
            row.append(ref)
        out.append(tuple(row))
    return tuple(out)


def scale_of(m: np.ndarray) -> float:
    """The largest stretch of the affine map's linear part."""
    return float(np.linalg.norm(m[:3, :3], 2))


def largest_coordinate(pieces) -> float:
    """The largest |coordinate| of the pieces' projected control points (inf on overflow)."""
    with np.errstate(all="ignore"):
        big = max(float(np.max(np.abs(p.cp[..., :3] / p.cp[..., 3:]))) for p in pieces)
    return big if big == big else math.inf


def default_view(pieces, bounds=None, fov: float = 35.0) -> dict:
    """A camera framing ``bounds`` ((lo, hi) corners; else the pieces' control points) from
    the front right and above, a key light over the camera's shoulder and a fill light:
    {"eye", "centre", "fov", "key", "fill"} as tuples of floats."""
    if bounds is None:
        pts = np.concatenate([(p.cp[..., :3] / p.cp[..., 3:]).reshape(-1, 3) for p in pieces])
        bounds = pts.min(axis=0), pts.max(axis=0)
    lo, hi = np.array(bounds[0], dtype=float), np.array(bounds[1], dtype=float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    dist = 1.15 * radius / math.sin(math.radians(fov) / 2)

    def towards(v):
        v = np.array(v, dtype=float)
        return tuple(float(x) for x in centre + dist * v / np.linalg.norm(v))

    return {"eye": towards([1.0, -1.6, 0.9]), "centre": tuple(float(x) for x in centre),
            "fov": fov, "key": towards([0.6, -1.0, 1.4]), "fill": towards([-1.2, -0.4, 0.3])}
