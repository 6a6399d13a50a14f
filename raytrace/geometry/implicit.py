"""Algebraic (implicit polynomial) surfaces: exact restriction to a ray, value and gradient.

A polynomial is stored as rows of a global term table: ``exps[t] = (i, j, k)`` and
``coefs[t]``, its terms occupying rows ``start:end`` sorted by (i, j, k) descending.

``compose`` computes g(s) = f(o + s d) *exactly* in the sense of POV-Ray's ``Poly::intersect``:
no sampling or interpolation, only the binomial expansion of each monomial, organised as a
nested Horner scheme (f = sum_i X^i sum_j Y^j sum_k c_ijk Z^k with X = ox + dx s, ...), which
costs O(terms x degree) instead of O(terms x degree^2).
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
