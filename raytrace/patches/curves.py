"""The curves the constructions use, each converted exactly to rational Bezier segments.

A :class:`Curve` is a chain of homogeneous Bezier segments over [0, 1] with breakpoints; the
tests compare each conversion with the family's textbook formula, written independently.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import nurbs as nurbs_mod
from .bezier import (
    bernstein,
    curve_point,
    homogeneous,
    interpolate_bernstein,
    power_to_bernstein,
    segment,
)

FIT_TOLERANCE = 1e-9  # an expression curve's polynomial pieces: within this x its size
_FIT_DEGREE = 7
_FIT_MAX_SPANS = 256


class CurveError(ValueError):
    """A curve that cannot be built (an expression that is not finite, a fit that fails)."""


@dataclass
class Curve:
    """Rational Bezier segments (each (degree + 1, 4)) over [breaks[i], breaks[i + 1]].

    An expression curve (a helix, sin) is not rational: its segments are a polynomial fit,
    ``exact`` is the curve itself (s in [0, 1] -> (n, 3) points; sweeps and tubes follow it)
    and ``note`` says how close the fit is (for `raytrace info`)."""

    segments: list[np.ndarray]
    breaks: np.ndarray
    exact: Callable[[np.ndarray], np.ndarray] | None = None
    note: str | None = None

    def point(self, t) -> np.ndarray:
        """Points at parameters t in [0, 1] -> (..., 3)."""
        t = np.asarray(t, dtype=np.float64)
        flat = t.reshape(-1)
        out = np.empty((flat.size, 3))
        k = np.clip(np.searchsorted(self.breaks, flat, side="right") - 1, 0,
                    len(self.segments) - 1)
        for i, seg in enumerate(self.segments):
            sel = k == i
            if sel.any():
                lo, hi = self.breaks[i], self.breaks[i + 1]
                out[sel] = curve_point(seg, (flat[sel] - lo) / (hi - lo))
        return out.reshape(t.shape + (3,))

    @property
    def rational(self) -> bool:
        return any(not np.allclose(s[:, 3], s[0, 3]) for s in self.segments)

    def split_at(self, breaks: np.ndarray) -> list[np.ndarray]:
        """Segments over consecutive intervals of ``breaks`` (a refinement of self.breaks)."""
        out = []
        for lo, hi in zip(breaks[:-1], breaks[1:]):
            mid = 0.5 * (lo + hi)
            i = int(np.clip(np.searchsorted(self.breaks, mid, side="right") - 1, 0,
                            len(self.segments) - 1))
            a, b = self.breaks[i], self.breaks[i + 1]
            out.append(segment(self.segments[i], (lo - a) / (b - a), (hi - a) / (b - a)))
        return out

    def degree(self) -> int:
        return max(s.shape[0] - 1 for s in self.segments)


def _single(cp: np.ndarray) -> Curve:
    return Curve([cp], np.array([0.0, 1.0]))


def line(p0, p1) -> Curve:
    return _single(homogeneous([p0, p1]))


def point_curve(p) -> Curve:
    """A curve that stays at one point (the apex of a cone)."""
    return _single(homogeneous([p, p]))


def bezier(points, weights=None) -> Curve:
    return _single(homogeneous(points, weights))


def nurbs(points, degree: int, knots=None, weights=None, periodic: bool = False) -> Curve:
    """A B-spline / NURBS curve, reparameterized to [0, 1] (its own domain scaled)."""
    cp = homogeneous(points, weights)
    if periodic:
        cp, knots = nurbs_mod.periodic(cp, degree)
    elif knots is None:
        knots = nurbs_mod.uniform_knots(degree, cp.shape[0])
    knots = nurbs_mod.check_knots(knots, degree, cp.shape[0])
    pieces = nurbs_mod.bezier_pieces(cp, knots, degree)
    lo, hi = pieces[0][0], pieces[-1][1]
    breaks = np.array([(p[0] - lo) / (hi - lo) for p in pieces] + [1.0])
    return Curve([p[2] for p in pieces], breaks)


def expression(path: Callable[[np.ndarray], np.ndarray]) -> Curve:
    """A curve given by a function s in [0, 1] -> points (n, 3) (parsed expressions): fitted by
    degree-7 polynomials at Chebyshev points on as many equal spans as it takes for every
    check point (28 a span) to be within FIT_TOLERANCE of the curve's size, so that ruled,
    tabulated, conical and revolved surfaces have exact Bezier pieces of that fit; ``exact``
    keeps the function for sweeps."""
    cheb = 0.5 - 0.5 * np.cos(np.pi * (np.arange(_FIT_DEGREE + 1) + 0.5) / (_FIT_DEGREE + 1))
    check = (np.arange(4 * _FIT_DEGREE) + 0.5) / (4 * _FIT_DEGREE)
    probe = path(np.linspace(0.0, 1.0, 257))
    if not np.all(np.isfinite(probe)):
        raise CurveError("the curve is not finite everywhere on s in [0, 1]")
    size = float(max(np.ptp(probe, axis=0).max(), np.abs(probe).max(), 1e-300))
    spans = 1
    basis = bernstein(_FIT_DEGREE, check)
    while True:
        edges = np.linspace(0.0, 1.0, spans + 1)
        segs, err = [], 0.0
        for lo, hi in zip(edges[:-1], edges[1:]):
            fit = interpolate_bernstein(path(lo + (hi - lo) * cheb), cheb)
            values = path(lo + (hi - lo) * check)
            if not np.all(np.isfinite(values)):
                raise CurveError("the curve is not finite everywhere on s in [0, 1]")
            err = max(err, float(np.abs(basis @ fit - values).max()))
            segs.append(homogeneous(fit))
        if err <= FIT_TOLERANCE * size:
            break
        if spans >= _FIT_MAX_SPANS:
            raise CurveError(f"no polynomial fit within {FIT_TOLERANCE:g} of its size on "
                             f"{spans} spans (is the curve smooth on [0, 1]?)")
        spans *= 2
    return Curve(segs, edges, exact=path,
                 note=f"expression curve fitted by {spans} polynomial span(s) of degree "
                      f"{_FIT_DEGREE}, within {err:.2g} of it")


def hermite(p0, p1, t0, t1) -> Curve:
    """Cubic Hermite: ends p0, p1 with tangents t0, t1 (derivatives in the [0, 1] parameter)."""
    p0, p1, t0, t1 = (np.asarray(v, dtype=np.float64) for v in (p0, p1, t0, t1))
    return _single(homogeneous([p0, p0 + t0 / 3, p1 - t1 / 3, p1]))


def lagrange_params(count: int, params=None) -> np.ndarray:
    return np.linspace(0.0, 1.0, count) if params is None else np.asarray(params, dtype=float)


def lagrange_power(params) -> np.ndarray:
    """Power-basis coefficients (k, i) of the Lagrange basis polynomials L_i(t) = sum c t^k."""
    n = len(params)
    out = np.zeros((n, n))
    for i, ti in enumerate(params):
        poly = np.array([1.0])
        for j, tj in enumerate(params):
            if j != i:
                poly = np.convolve(poly, np.array([-tj, 1.0])) / (ti - tj)
        out[:, i] = poly
    return out


def lagrange(points, params=None) -> Curve:
    """The polynomial of degree k - 1 through k points at params (default: evenly spaced)."""
    pts = np.asarray(points, dtype=np.float64)
    params = lagrange_params(len(pts), params)
    power = lagrange_power(params) @ pts  # coefficients of t^k, shape (k, 3)
    return _single(homogeneous(power_to_bernstein(power)))


def arc(center, normal, radius: float, start, angle_degrees: float) -> Curve:
    """A circular arc (exact: rational quadratic segments of at most 90 degrees each).

    ``start`` is a vector from the centre towards the arc's first point (projected into the
    circle's plane); the arc turns by ``angle_degrees`` counter-clockwise about ``normal``.
    """
    c = np.asarray(center, dtype=np.float64)
    k = np.asarray(normal, dtype=np.float64)
    k = k / np.linalg.norm(k)
    e1 = np.asarray(start, dtype=np.float64)
    e1 = e1 - (e1 @ k) * k
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(k, e1)
    return _circle_segments(c, radius * e1, radius * e2, math.radians(angle_degrees))


def parallel(a, b) -> bool:
    """Whether the vectors a and b are parallel (to 1e-12 of their lengths), as an arc's normal
    and start direction must not be."""
    return bool(np.linalg.norm(np.cross(a, b)) <= 1e-12 * np.linalg.norm(b) * np.linalg.norm(a))


def polygon(points) -> list[Curve]:
    """The closed polygon through 2-D ``points`` as lines in the z = 0 plane, last to first."""
    return [line(np.append(a, 0), np.append(b, 0))
            for a, b in zip(points, np.roll(points, -1, axis=0))]


def loop_gap(curves: list[Curve]) -> tuple[int, np.ndarray, np.ndarray] | None:
    """Where a loop of (u, v) curves is open: (i, the end of curve i, the start of the next
    one) for the first pair more than 1e-9 apart; None when every curve ends where the next
    starts (the last where the first starts)."""
    ends = [(c.point(1.0)[:2], c.point(0.0)[:2]) for c in curves]
    for i in range(len(curves)):
        end, start = ends[i][0], ends[(i + 1) % len(curves)][1]
        if np.linalg.norm(end - start) > 1e-9:
            return i, end, start
    return None


def loop_points(curves: list[Curve], per_curve: int) -> np.ndarray:
    """The (u, v) polygon of ``per_curve`` points along each curve of a loop (each curve's end
    left out: it is the next one's start)."""
    return np.concatenate([c.point(np.linspace(0, 1, per_curve, endpoint=False))[:, :2]
                           for c in curves])


def _circle_segments(c, r1, r2, total: float) -> Curve:
    count = max(1, math.ceil(abs(total) / (math.pi / 2) - 1e-12))
    span = total / count
    segs = []
    for i in range(count):
        a0 = i * span
        a1 = a0 + span
        am = 0.5 * (a0 + a1)
        w = math.cos(span / 2)
        q0 = c + math.cos(a0) * r1 + math.sin(a0) * r2
        q2 = c + math.cos(a1) * r1 + math.sin(a1) * r2
        q1 = c + (math.cos(am) * r1 + math.sin(am) * r2) / w
        segs.append(homogeneous([q0, q1, q2], [1.0, w, 1.0]))
    return Curve(segs, np.linspace(0.0, 1.0, count + 1))


