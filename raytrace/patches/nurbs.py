"""B-spline and NURBS curves and surfaces: direct evaluation (de Boor) and exact conversion to
rational Bezier pieces by knot insertion (Boehm), which is what the intersector traces.

Control points are homogeneous (see ``bezier``). A knot vector of a degree-p curve with n
control points has n + p + 1 non-decreasing knots; the curve lives on [U[p], U[n]]. Unclamped
and periodic knot vectors are handled by inserting the domain ends to full multiplicity.
"""

from __future__ import annotations

import numpy as np


class KnotError(ValueError):
    """A knot vector that does not fit its degree and control points (message says why)."""


def check_knots(knots, degree: int, count: int) -> np.ndarray:
    """Validate a knot vector for ``count`` control points of ``degree``; returns it as array."""
    k = np.asarray(knots, dtype=np.float64)
    if k.ndim != 1 or k.size != count + degree + 1:
        raise KnotError(f"needs {count + degree + 1} knots (control points + degree + 1 = "
                        f"{count} + {degree} + 1), not {k.size}")
    if not np.all(np.isfinite(k)):
        raise KnotError("knots must be finite numbers")
    if np.any(np.diff(k) < 0):
        i = int(np.argmax(np.diff(k) < 0))
        raise KnotError(f"knots must be non-decreasing, but knot {i + 1} ({k[i + 1]:g}) is "
                        f"below knot {i} ({k[i]:g})")
    inner = k[degree:count + 1]
    if not inner[-1] > inner[0]:
        raise KnotError(f"the domain [knot {degree}, knot {count}] is empty")
    mult = np.max(np.unique(k[1:-1], return_counts=True)[1]) if k.size > 2 else 0
    if mult > degree + 1:
        raise KnotError(f"an interior knot repeats {mult} times; at most degree + 1 = "
                        f"{degree + 1} is meaningful")
    return k


def uniform_knots(degree: int, count: int, clamped: bool = True) -> np.ndarray:
    """Clamped (open) uniform knots on [0, 1], or plain uniform knots 0, 1, 2, ..."""
    if not clamped:
        return np.arange(count + degree + 1, dtype=np.float64)
    inner = np.linspace(0.0, 1.0, count - degree + 1)
    return np.concatenate([np.zeros(degree), inner, np.ones(degree)])


def periodic(cp: np.ndarray, degree: int, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A closed (periodic) uniform B-spline from ``cp``: wrap ``degree`` points; uniform knots.

    Returns (control points, knots); the curve's domain is [degree, count] in knot units.
    """
    c = np.moveaxis(np.asarray(cp, dtype=np.float64), axis, 0)
    wrapped = np.concatenate([c, c[:degree]], axis=0)
    knots = np.arange(wrapped.shape[0] + degree + 1, dtype=np.float64)
    return np.moveaxis(wrapped, 0, axis), knots


def find_span(knots: np.ndarray, degree: int, count: int, u: float) -> int:
    """The index i with knots[i] <= u < knots[i + 1] inside the domain (last span at the end)."""
    if u >= knots[count]:
        return count - 1
    lo = int(np.searchsorted(knots, u, side="right")) - 1
    return max(degree, min(lo, count - 1))


def de_boor(cp: np.ndarray, knots: np.ndarray, degree: int, u: float) -> np.ndarray:
    """The homogeneous curve point at u by de Boor's algorithm (the reference evaluator)."""
    count = cp.shape[0]
    s = find_span(knots, degree, count, u)
    d = [cp[j + s - degree].astype(np.float64).copy() for j in range(degree + 1)]
    for r in range(1, degree + 1):
        for j in range(degree, r - 1, -1):
            lo = knots[j + s - degree]
            hi = knots[j + 1 + s - r]
            a = 0.0 if hi == lo else (u - lo) / (hi - lo)
            d[j] = (1 - a) * d[j - 1] + a * d[j]
    return d[degree]


def surface_point(cp: np.ndarray, ku: np.ndarray, kv: np.ndarray, p: int, q: int,
                  u: float, v: float) -> np.ndarray:
    """The point of a NURBS surface at (u, v) by de Boor in both directions."""
    column = np.stack([de_boor(cp[i], kv, q, v) for i in range(cp.shape[0])])
    h = de_boor(column, ku, p, u)
    return h[:3] / h[3]


def insert_knot(cp: np.ndarray, knots: np.ndarray, degree: int, u: float,
                axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Insert u once (Boehm): the same curve with one more control point along ``axis``."""
    c = np.moveaxis(cp, axis, 0)
    count = c.shape[0]
    k = int(np.searchsorted(knots, u, side="right")) - 1
    k = min(max(k, degree), count - 1 + (0 if u < knots[count] else 0))
    out = np.empty((count + 1,) + c.shape[1:])
    first = max(k - degree + 1, 0)  # rows before first and after k are copies (slices)
    out[:first] = c[:first]
    out[k + 1:] = c[k:]
    for i in range(first, k + 1):
        den = knots[i + degree] - knots[i]
        a = 0.0 if den == 0 else (u - knots[i]) / den
        out[i] = (1 - a) * c[i - 1] + a * c[i]
    new_knots = np.insert(knots, k + 1, u)
    return np.moveaxis(out, 0, axis), new_knots


def _insert_front(c: np.ndarray, knots: np.ndarray, degree: int, u: float):
    """:func:`insert_knot` along axis 0 (no axis moves: the loop of knot insertions below)."""
    count = c.shape[0]
    k = int(np.searchsorted(knots, u, side="right")) - 1
    k = min(max(k, degree), count - 1)
    out = np.empty((count + 1,) + c.shape[1:])
    first = k - degree + 1
    out[:first] = c[:first]
    out[k + 1:] = c[k:]
    for i in range(first, k + 1):
        den = knots[i + degree] - knots[i]
        a = 0.0 if den == 0 else (u - knots[i]) / den
        out[i] = (1 - a) * c[i - 1] + a * c[i]
    return out, np.concatenate([knots[:k + 1], [u], knots[k + 1:]])


def _bezier_net(cp: np.ndarray, knots: np.ndarray, degree: int,
                axis: int) -> tuple[list[float], np.ndarray]:
    """(piece edges, the control points of all Bezier pieces along ``axis``: piece i is
    points i * degree ... i * degree + degree, consecutive pieces sharing one)."""
    c = np.moveaxis(np.asarray(cp, dtype=np.float64), axis, 0)
    k = np.asarray(knots, dtype=np.float64)
    count = c.shape[0]
    lo, hi = k[degree], k[count]
    # clamp the ends: the domain ends need multiplicity degree + 1
    for end in (lo, hi):
        while np.count_nonzero(k == end) < degree + 1:
            c, k = _insert_front(c, k, degree, end)
    breaks = [b for b in np.unique(k) if lo < b < hi]
    for b in breaks:
        while np.count_nonzero(k == b) < degree:
            c, k = _insert_front(c, k, degree, b)
    # drop the control points outside [lo, hi] left by clamping
    first = int(np.searchsorted(k, lo, side="left"))
    c = c[first:first + degree * (len(breaks) + 1) + 1]
    return [float(e) for e in (lo, *breaks, hi)], np.moveaxis(c, 0, axis)


def bezier_pieces(cp: np.ndarray, knots: np.ndarray, degree: int,
                  axis: int = 0) -> list[tuple[float, float, np.ndarray]]:
    """Split a B-spline (along ``axis``) into Bezier pieces: [(u0, u1, control points)].

    Every distinct knot in the domain is raised to multiplicity ``degree`` (the ends to
    ``degree + 1``), after which consecutive groups of degree + 1 control points are the
    Bezier pieces of the same curve (exact up to rounding).
    """
    edges, c = _bezier_net(cp, knots, degree, axis)
    pieces = []
    for i in range(len(edges) - 1):
        piece = np.take(c, range(i * degree, i * degree + degree + 1), axis=axis)
        pieces.append((edges[i], edges[i + 1], piece))
    return pieces


def surface_pieces(cp: np.ndarray, ku: np.ndarray, kv: np.ndarray, p: int, q: int):
    """A NURBS surface -> [((u0, u1, v0, v1), (p + 1, q + 1, 4) Bezier control points)].

    Knots are inserted along u, then along v on the whole net at once (each row of the net
    gets the same insertions it would get strip by strip: the same numbers)."""
    eu, c = _bezier_net(cp, ku, p, 0)
    ev, c = _bezier_net(c, kv, q, 1)
    out = []
    for i in range(len(eu) - 1):
        for j in range(len(ev) - 1):
            piece = np.ascontiguousarray(c[i * p:i * p + p + 1, j * q:j * q + q + 1])
            out.append(((eu[i], eu[i + 1], ev[j], ev[j + 1]), piece))
    return out
