"""Basis functions as plane curves, for 2-D plots drawn by the renderer: the Bernstein
polynomials B_i,n and the B-spline blending functions N_i,k of any knot vector (uniform,
periodic, non-uniform, multiple knots), k the order (degree k - 1) as in seed 002.

Each function's graph (t, N(t)) is exact polynomial Bezier segments, one per non-empty knot
span of its support: on a span [t_j, t_j+1] the Cox-de Boor recursion

    N_i,1 = 1 on [t_i, t_i+1), N_i,k = (t - t_i) / (t_i+k-1 - t_i) N_i,k-1
                                      + (t_i+k - t) / (t_i+k - t_i+1) N_i+1,k-1   (0/0 = 0)

is carried out on polynomials in the span's local parameter, then converted to Bernstein form
(x = t is linear there). The graph is mapped into the plot's rectangle: t from the plotted
range to [0, width], the value from [0, 1] to [0, height].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from .bezier import homogeneous, power_to_bernstein
from .curves import Curve


@dataclass(frozen=True)
class PlotFrame:
    """Where a plot lies: its lower-left corner, the directions of its t and value axes (unit),
    its size, and the t range mapped onto its width."""

    origin: np.ndarray
    right: np.ndarray
    up: np.ndarray
    width: float
    height: float
    t_range: tuple[float, float]

    def place(self, t: np.ndarray, value: np.ndarray) -> np.ndarray:
        """Plot coordinates (t, value) -> points in space (n, 3)."""
        t0, t1 = self.t_range
        x = (np.asarray(t, dtype=np.float64) - t0) / (t1 - t0) * self.width
        y = np.asarray(value, dtype=np.float64) * self.height
        return self.origin + x[..., None] * self.right + y[..., None] * self.up


def bspline_span_polys(knots, order: int, i: int) -> list[tuple[float, float, np.ndarray]]:
    """N_i,order on each non-empty span of its support: (t_j, t_j+1, power coefficients in the
    local parameter a = (t - t_j) / (t_j+1 - t_j), a in [0, 1])."""
    knots = np.asarray(knots, dtype=np.float64)
    out = []
    for j in range(i, i + order):
        lo, hi = knots[j], knots[j + 1]
        if hi <= lo:
            continue
        h = hi - lo
        t_poly = np.array([lo, h])  # t as a polynomial in a
        # order-1 functions on this span: N_m,1 = 1 for m = j only
        level = {m: np.array([1.0 if m == j else 0.0]) for m in range(i, i + order)}
        for k in range(2, order + 1):
            nxt = {}
            for m in range(i, i + order - k + 1):
                left = right = np.array([0.0])
                d1 = knots[m + k - 1] - knots[m]
                if d1 > 0:
                    left = P.polymul(P.polysub(t_poly, [knots[m]]), level[m]) / d1
                d2 = knots[m + k] - knots[m + 1]
                if d2 > 0:
                    right = P.polymul(P.polysub([knots[m + k]], t_poly), level[m + 1]) / d2
                nxt[m] = P.polyadd(left, right)
            level = nxt
        coef = np.zeros(order)
        coef[:len(level[i])] = level[i]
        out.append((float(lo), float(hi), coef))
    return out


def _graph(pieces: list[tuple[float, float, np.ndarray]], frame: PlotFrame) -> list[Curve]:
    """The graph of a piecewise polynomial (spans with local power coefficients) as curves in
    the plot: one curve per run of spans that meet without a jump."""
    chains: list[list] = []
    for lo, hi, coef in pieces:
        deg = max(len(coef) - 1, 1)
        value = np.zeros(deg + 1)
        value[:len(coef)] = coef
        tpow = np.zeros(deg + 1)
        tpow[0], tpow[1] = lo, hi - lo
        local = np.stack([tpow, value], axis=1)  # power coefficients of (t, N) in a
        bern = power_to_bernstein(local)  # Bernstein control points (t_k, N_k)
        seg = homogeneous(frame.place(bern[:, 0], bern[:, 1]))
        start, end = float(np.polyval(coef[::-1], 0.0)), float(np.polyval(coef[::-1], 1.0))
        if chains and chains[-1][-1][1] == lo and abs(chains[-1][-1][3] - start) <= 1e-12:
            chains[-1].append((lo, hi, seg, end))
        else:
            chains.append([(lo, hi, seg, end)])
    out = []
    for chain in chains:
        lo, hi = chain[0][0], chain[-1][1]
        breaks = [(c[0] - lo) / (hi - lo) for c in chain] + [1.0]
        out.append(Curve([c[2] for c in chain], np.array(breaks)))
    return out


def bspline_graphs(knots, order: int, frame: PlotFrame) -> list[list[Curve]]:
    """The graphs of every N_i,order of the knot vector (len(knots) - order of them)."""
    return [_graph(bspline_span_polys(knots, order, i), frame)
            for i in range(len(knots) - order)]


def bernstein_graphs(degree: int, frame: PlotFrame) -> list[list[Curve]]:
    """The graphs of B_i,n(t) = C(n, i) t^i (1 - t)^(n - i), i = 0..n, on [0, 1]: exactly the
    Bezier curves of control points (k / n, delta_ik)."""
    n = degree
    out = []
    for i in range(n + 1):
        pts = frame.place(np.arange(n + 1) / n, (np.arange(n + 1) == i).astype(float))
        out.append([Curve([homogeneous(pts)], np.array([0.0, 1.0]))])
    return out


def largest_multiplicity(knots) -> int:
    """How many times the most repeated knot appears."""
    return int(np.unique(np.asarray(knots), return_counts=True)[1].max())


def axes(frame: PlotFrame, knots, tick: float = 0.07) -> list[Curve]:
    """The plot's axes as lines: t along the bottom, the value up to 1 with a tick at 1, and a
    tick below the axis at each distinct knot in the range, ``tick`` x the height long per
    multiplicity."""
    lo, hi = frame.t_range
    length = tick * frame.height

    def at(t, v):
        return frame.place(np.array(float(t)), np.array(float(v)))

    lines = [(at(lo, 0), at(hi, 0)), (at(lo, 0), at(lo, 1)),
             (at(lo, 1), at(lo, 1) - length * frame.right)]
    values, counts = np.unique(np.asarray(knots, dtype=np.float64), return_counts=True)
    for v, m in zip(values, counts):
        if lo <= v <= hi:
            lines.append((at(v, 0), at(v, 0) - m * length * frame.up))
    return [Curve([homogeneous([a, b])], np.array([0.0, 1.0])) for a, b in lines]


def bernstein_knots(degree: int) -> np.ndarray:
    """The clamped knot vector whose order-(n + 1) B-splines are the Bernstein polynomials."""
    return np.array([0.0] * (degree + 1) + [1.0] * (degree + 1))
