"""Curves drawn on their own: a tube around the curve whose radius may follow a size in pixels,
and the points where round joints (spheres) close it.

A curve's Bezier segments are each smooth, so each is swept on its own (``sweep.sweep``: a
circle carried along it, rotation-minimizing frame, fitted to within 1e-9 of the size); where
two segments meet at an angle, or the curve ends, a sphere of the tube's radius there rounds it
off (seen flat, the line has round caps and no gaps at kinks). An expression curve is swept
along its exact function in one piece. A radius in pixels is the pixel size at each point's
own depth (``overlays.world_per_pixel``): the tube's radius varies along the curve so that the
line keeps its width in the picture; orthographic, it is constant.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import sweep as sw
from .bezier import bernstein, curve_point
from .curves import Curve, arc
from .overlays import world_per_pixel
from .pack import Piece

RadiusFn = Callable[[np.ndarray], np.ndarray]  # points (n, 3) -> radii (n,)


@dataclass
class DrawnCurve:
    """The tube's pieces (``id.patch``: the curve segment), how close they are to the true
    tube, and the joints: (point, radius) where a sphere closes the line."""

    pieces: list[Piece]
    error: float
    joints: list[tuple[np.ndarray, float]]


def _end_tangent(seg: np.ndarray, at_end: bool) -> np.ndarray | None:
    """The unit tangent direction of a rational Bezier segment at its start or end (the first
    control point that differs from the end one: repeated control points have a direction)."""
    pts = seg[:, :3] / seg[:, 3:]
    if at_end:
        pts = pts[::-1]
    size = max(float(np.abs(pts).max()), 1e-300)
    for p in pts[1:]:
        d = p - pts[0]
        n = float(np.linalg.norm(d))
        if n > 1e-12 * size:
            return (d if not at_end else -d) / n
    return None


def segment_tangent(seg: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The unit tangent of a rational Bezier segment, from its hodograph (C' = (P' W - P W') /
    W^2); where C' vanishes (repeated control points: a cubic through a triple point stops
    there) the direction it arrives from or leaves in, +-C'' (so the tube's frame stays exact,
    where a difference quotient would lose half the digits)."""
    n = seg.shape[0] - 1
    d1 = n * np.diff(seg, axis=0)
    d2 = (n - 1) * np.diff(d1, axis=0) if n > 1 else np.zeros((1, 4))
    size = max(float(np.abs(seg[:, :3] / seg[:, 3:]).max()), 1e-300)

    def tangent(s: np.ndarray) -> np.ndarray:
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
        h = bernstein(n, s) @ seg
        h1 = bernstein(n - 1, s) @ d1
        h2 = bernstein(max(n - 2, 0), s) @ d2
        w, w1, w2 = h[:, 3:], h1[:, 3:], h2[:, 3:]
        c = h[:, :3] / w
        c1 = (h1[:, :3] - w1 * c) / w
        c2 = (h2[:, :3] - 2 * w1 * c1 - w2 * c) / w
        norm = np.linalg.norm(c1, axis=1)
        still = norm <= 1e-9 * size
        sign = np.where(s > 0.5, -1.0, 1.0)[:, None]
        out = np.where(still[:, None], sign * c2, c1)
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)

    return tangent


def joint_points(curve: Curve) -> list[np.ndarray]:
    """Where the drawn curve needs a round joint: its two ends (unless it is closed and smooth
    there), every break where the tangent turns (a kink: a multiple knot, a C0 join) and both
    sides of a gap."""
    segs = curve.segments
    size = max(float(np.abs(np.concatenate([s[:, :3] / s[:, 3:] for s in segs])).max()),
               1e-300)
    out: list[np.ndarray] = []

    def meet(a: np.ndarray, b: np.ndarray) -> None:  # the end of a, the start of b
        pa, pb = curve_point(a, 1.0), curve_point(b, 0.0)
        if np.linalg.norm(pa - pb) > 1e-9 * size:
            out.extend([pa, pb])
            return
        ta, tb = _end_tangent(a, True), _end_tangent(b, False)
        if ta is None or tb is None or np.linalg.norm(ta - tb) > 1e-9:
            out.append(pa)

    for a, b in zip(segs[:-1], segs[1:]):
        meet(a, b)
    start, end = curve_point(segs[0], 0.0), curve_point(segs[-1], 1.0)
    if np.linalg.norm(end - start) <= 1e-9 * size:
        meet(segs[-1], segs[0])  # closed: a joint only at a kink
    else:
        out = [start] + out + [end]
    return out


def radius_function(width: float, pixels: bool, camera, image_height: int) -> RadiusFn:
    """points -> the tube's radius there: half the width, in world units or (``pixels``) in
    pixels at each point's own depth (``overlays.world_per_pixel``)."""
    if not pixels:
        return lambda p: np.full(len(p), width / 2)
    return lambda p: np.array([width / 2 * world_per_pixel(camera, image_height, q)
                               for q in np.asarray(p).reshape(-1, 3)])


def plane_normal(curve: Curve) -> np.ndarray | None:
    """The unit normal of the plane a curve's control points lie in (to 1e-12 of its size), or
    None for a curve in space (a straight line lies in many: one of them). An expression curve
    is sampled."""
    if curve.exact is not None:
        pts = curve.exact(np.linspace(0.0, 1.0, 257))
    else:
        pts = np.concatenate([s[:, :3] / s[:, 3:] for s in curve.segments])
    centred = pts - pts.mean(axis=0)
    size = max(float(np.abs(pts).max()), float(np.ptp(pts, axis=0).max()), 1e-300)
    _, sv, vt = np.linalg.svd(centred, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(3 - len(sv))])
    if sv[2] > 1e-12 * size * math.sqrt(len(pts)):
        return None
    if sv[1] <= 1e-12 * size * math.sqrt(len(pts)):  # straight: a plane through it
        d = vt[0]
        n = np.cross(d, np.eye(3)[int(np.argmin(np.abs(d)))])
        return n / np.linalg.norm(n)
    return vt[2] / np.linalg.norm(vt[2])


def draw(curve: Curve, radius: RadiusFn) -> DrawnCurve:
    """The tube around ``curve`` of radius ``radius(point)`` and its round joints."""
    circle = arc([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, [1.0, 0.0, 0.0], 360.0)
    if curve.exact is not None:  # an expression: one sweep along the function itself
        paths = [(curve.exact, 0.0, 1.0, None)]
    else:
        paths = [((lambda s, seg=seg: curve_point(seg, np.clip(s, 0.0, 1.0))), lo, hi,
                  segment_tangent(seg))
                 for seg, lo, hi in zip(curve.segments, curve.breaks[:-1], curve.breaks[1:])]
    normal = plane_normal(curve)
    pieces: list[Piece] = []
    error = 0.0
    # (the frame is carried from segment to segment, so their borders match; a planar curve's
    # keeps the plane's normal)
    start = normal
    for k, (path, lo, hi, tangent) in enumerate(paths):
        size = sw.path_size(path) + float(radius(path(np.array([0.5])))[0])
        try:
            got, err = sw.sweep(circle, path, size, lambda s, path=path: radius(path(s)),
                                start, normal, tangent)
            start = sw.rmf(path, np.array([1.0]), start=start, normal=normal,
                           tangent=tangent)[0][:, 0]
        except sw.SweepError:
            continue  # a segment that stops (zero length): its joint spheres draw it
        error = max(error, err)
        for p in got:
            u0, u1, v0, v1 = p.domain
            pieces.append(Piece(p.cp, (u0, u1, lo + (hi - lo) * v0, lo + (hi - lo) * v1),
                                patch=k))
    joints = [] if curve.exact is not None else joint_points(curve)
    if curve.exact is not None:
        ends = curve.exact(np.array([0.0, 1.0]))
        size = sw.path_size(curve.exact)
        if np.linalg.norm(ends[1] - ends[0]) > 1e-9 * size:
            joints = [ends[0], ends[1]]
    radii = radius(np.array(joints)) if joints else []
    return DrawnCurve(pieces, error, [(np.asarray(p), float(r)) for p, r in zip(joints, radii)])
