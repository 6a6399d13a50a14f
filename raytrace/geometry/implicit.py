"""Algebraic (implicit polynomial) surfaces: exact restriction to a ray, value and gradient.

A polynomial is stored as rows of a global term table: ``exps[t] = (i, j, k)`` and
``coefs[t]``, its terms occupying rows ``start:end`` sorted by (i, j, k) descending.

``compose`` computes g(s) = f(o + s d) *exactly* in the sense of POV-Ray's ``Poly::intersect``:
no sampling or interpolation, only the binomial expansion of each monomial, organised as a
nested Horner scheme (f = sum_i X^i sum_j Y^j sum_k c_ijk Z^k with X = ox + dx s, ...), which
costs O(terms x degree) instead of O(terms x degree^2). Polynomials of degree 4 or less go
through :func:`compose_dense4` instead: the same scheme on all 35 monomials, straight-line,
the same bits.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)

MAXD = config.MAX_DEGREE


@njit(cache=True)
def new_compose_scratch():
    """Three polynomial buffers for one thread (result, y-level and z-level accumulators)."""
    return np.zeros(MAXD + 2), np.zeros(MAXD + 2), np.zeros(MAXD + 2)


@njit(cache=True, inline="always")
def _times_linear(p, deg, a, b, times):
    """p <- p * (a + b s)^times, in place; returns the new degree."""
    for _ in range(times):
        prev = p[0]
        p[0] = a * prev
        for k in range(1, deg + 1):
            cur = p[k]
            p[k] = a * cur + b * prev
            prev = cur
        p[deg + 1] = b * prev
        deg += 1
    return deg


@njit(cache=True)
def compose(exps, coefs, start, end, o, d, out, gy, gz):
    """Fill ``out`` with g(s) = f(o + s d); return deg g.

    Only out[0..deg] is written (entries above are left as they were: every reader stops at
    the returned degree). ``gy`` and ``gz`` must be all zero on entry and are left so: each is
    cleared only as far as it was used (clearing whole MAX_DEGREE buffers per call cost more
    than the arithmetic for low degrees)."""
    ox, oy, oz = o[0], o[1], o[2]
    dx, dy, dz = d[0], d[1], d[2]
    out[0] = 0.0
    deg = 0
    t = start
    prev_i = -1
    while t < end:
        i = exps[t, 0]
        gy_deg = 0
        prev_j = -1
        while t < end and exps[t, 0] == i:
            j = exps[t, 1]
            gz_deg = 0
            prev_k = -1
            while t < end and exps[t, 0] == i and exps[t, 1] == j:
                k = exps[t, 2]
                if prev_k >= 0:
                    gz_deg = _times_linear(gz, gz_deg, oz, dz, prev_k - k)
                gz[0] += coefs[t]
                prev_k = k
                t += 1
            gz_deg = _times_linear(gz, gz_deg, oz, dz, prev_k)
            if prev_j >= 0:
                gy_deg = _times_linear(gy, gy_deg, oy, dy, prev_j - j)
            for q in range(gz_deg + 1):
                gy[q] += gz[q]
                gz[q] = 0.0
            if gz_deg > gy_deg:
                gy_deg = gz_deg
            prev_j = j
        gy_deg = _times_linear(gy, gy_deg, oy, dy, prev_j)
        if prev_i >= 0:
            deg = _times_linear(out, deg, ox, dx, prev_i - i)
        for q in range(deg + 1, gy_deg + 1):  # out is unset above deg: extend it
            out[q] = 0.0
        for q in range(gy_deg + 1):
            out[q] += gy[q]
            gy[q] = 0.0
        if gy_deg > deg:
            deg = gy_deg
        prev_i = i
    deg = _times_linear(out, deg, ox, dx, prev_i)
    return deg


#: the monomials of total degree <= 4 (compose_dense4's table), and the table's last entry,
#: the polynomial's degree or -1 (not of degree <= 4: compose it with compose)
DENSE4 = 35


def dense4_table(exps: np.ndarray, coefs: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(polys, DENSE4 + 1): for each polynomial (terms start[p]:start[p + 1]) of total
    degree <= 4 its coefficients on every monomial x^i y^j z^k with i + j + k <= 4, in
    :func:`compose`'s order ((i, j, k) descending; absent ones 0), then its degree (that of
    its highest term, what compose returns); for others the last entry is -1. Built once per
    scene (tracer/kernels.py: scene_record, from the kernels' coefficients)."""
    order = {}
    for i in range(4, -1, -1):
        for j in range(4 - i, -1, -1):
            for k in range(4 - i - j, -1, -1):
                order[(i, j, k)] = len(order)
    table = np.zeros((max(start.shape[0] - 1, 1), DENSE4 + 1))
    table[:, DENSE4] = -1.0
    for p in range(start.shape[0] - 1):
        lo, hi = int(start[p]), int(start[p + 1])
        if hi <= lo or int(exps[lo:hi].sum(axis=1).max()) > 4:
            continue
        for (i, j, k), c in zip(exps[lo:hi].tolist(), coefs[lo:hi].tolist()):
            table[p, order[(i, j, k)]] = c
        table[p, DENSE4] = float(exps[lo:hi].sum(axis=1).max())
    return table


@njit(cache=True, inline="always")
def _times_linear4(p0, p1, p2, p3, p4, a, b):
    """(p0 + p1 s + ... + p4 s^4) (a + b s) without its s^5 term (0 here: degree <= 4)."""
    return a * p0, a * p1 + b * p0, a * p2 + b * p1, a * p3 + b * p2, a * p4 + b * p3


@njit(cache=True)
def compose_dense4(c, o, d, out):
    """:func:`compose` for a polynomial of degree <= 4 given by its :func:`dense4_table` row
    ``c`` (finite o and d): the same bits, at less than half the cost (the oblique torus).

    compose's nested Horner scheme skips absent monomials; here every one of the 35 is
    visited, in compose's order, with coefficient 0 where absent, by straight-line code
    whose loops all have the same trip counts on every call (compose's data-dependent loops
    and branches were two thirds of its time). The same bits: each absent monomial adds an
    exact 0.0 to a level's constant term (x + 0 = x), and each gap that compose bridges by
    k multiplications by (a + b s) in one call of _times_linear is bridged here by the same k
    multiplications, one per visited monomial, with the same two products and one sum per
    coefficient (p_k <- a p_k + b p_(k-1)). The levels are five-wide, their coefficients above
    a level's degree 0 (compose writes b p_deg into p_(deg+1), here a 0 + b p_deg: the same
    value), and a level not yet started is 0 times (a + b s), still 0 (a and b finite),
    where compose starts at its first term. Only the sign of a zero coefficient may differ
    (compose leaves +0.0 where this may compute -0.0), and no reader of g tells them apart
    (comparisons, |.|, sums with non-zero terms). Writes out[0..deg] for the row's degree."""
    ox, oy, oz = o[0], o[1], o[2]
    dx, dy, dz = d[0], d[1], d[2]
    r0 = r1 = r2 = r3 = r4 = 0.0
    pos = 0
    for i in range(4, -1, -1):
        y0 = y1 = y2 = y3 = y4 = 0.0
        for j in range(4 - i, -1, -1):
            z0 = z1 = z2 = z3 = z4 = 0.0
            for _ in range(5 - i - j):
                z0, z1, z2, z3, z4 = _times_linear4(z0, z1, z2, z3, z4, oz, dz)
                z0 += c[pos]
                pos += 1
            y0, y1, y2, y3, y4 = _times_linear4(y0, y1, y2, y3, y4, oy, dy)
            y0 += z0
            y1 += z1
            y2 += z2
            y3 += z3
            y4 += z4
        r0, r1, r2, r3, r4 = _times_linear4(r0, r1, r2, r3, r4, ox, dx)
        r0 += y0
        r1 += y1
        r2 += y2
        r3 += y3
        r4 += y4
    deg = int(c[DENSE4])
    out[0] = r0
    if deg >= 1:
        out[1] = r1
    if deg >= 2:
        out[2] = r2
    if deg >= 3:
        out[3] = r3
    if deg >= 4:
        out[4] = r4
    return deg


@njit(cache=True)
def evaluate(exps, coefs, start, end, p):
    """f(p)."""
    total = 0.0
    for t in range(start, end):
        total += coefs[t] * p[0] ** exps[t, 0] * p[1] ** exps[t, 1] * p[2] ** exps[t, 2]
    return total


@njit(cache=True)
def new_power_scratch():
    """Power tables x^i, y^i, z^i (one row each) for :func:`value_and_gradient`."""
    return np.zeros((3, MAXD + 1))


@njit(cache=True, inline="always")
def value_and_gradient(exps, coefs, start, end, x, y, z, powers):
    """(f, df/dx, df/dy, df/dz) at (x, y, z) in one pass over the terms.

    The powers come from tables built once per call (``powers``: see new_power_scratch), not
    from ``x ** i`` per term: this is the polish and the normal of every hit."""
    top = 0
    for t in range(start, end):
        top = max(top, exps[t, 0], exps[t, 1], exps[t, 2])
    px, py, pz = powers[0], powers[1], powers[2]
    px[0], py[0], pz[0] = 1.0, 1.0, 1.0
    for i in range(1, top + 1):
        px[i] = px[i - 1] * x
        py[i] = py[i - 1] * y
        pz[i] = pz[i - 1] * z
    f = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for t in range(start, end):
        i, j, k = exps[t, 0], exps[t, 1], exps[t, 2]
        c = coefs[t]
        yz = py[j] * pz[k]
        f += c * px[i] * yz
        if i > 0:
            gx += c * i * px[i - 1] * yz
        if j > 0:
            gy += c * j * px[i] * py[j - 1] * pz[k]
        if k > 0:
            gz += c * k * px[i] * py[j] * pz[k - 1]
    return f, gx, gy, gz


@njit(cache=True)
def polish_root(exps, coefs, start, end, ox, oy, oz, dx, dy, dz, t, max_step, powers):
    """Newton on F(t) = f(o + t d) with f evaluated directly at the point.

    The composed polynomial g(s) loses precision for high degrees (its coefficients can be
    1e12 times its values near a root); f at a point does not. Steps larger than ``max_step``
    are refused, so the polish never moves to another root. Newton converges quadratically
    from the Sturm root, so once a step is below 1e-6 of ``max_step`` (1e-12 of the piece the
    root was isolated on) the next one would be below rounding: stop there.
    """
    for _ in range(4):
        f, gx, gy, gz = value_and_gradient(exps, coefs, start, end, ox + t * dx, oy + t * dy,
                                           oz + t * dz, powers)
        df = gx * dx + gy * dy + gz * dz
        if not (df != 0.0 and abs(f) < np.inf and abs(df) < np.inf):
            break
        step = f / df
        if abs(step) > max_step:
            break
        t -= step
        if abs(step) <= 1e-6 * max_step or abs(step) <= 2.2e-16 * abs(t):
            break
    return t
