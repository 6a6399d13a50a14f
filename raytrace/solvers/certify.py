"""A second opinion, in double precision with rigorous error bounds, on a doubtful Sturm answer.

The Sturm solver (sturm.py) flags a piece of a ray when its sequence came near a common
factor (a root pair or cluster closer than double precision resolves), ended at a gcd, or the
piece stayed ill-conditioned. Most such pieces are harmless: the cluster is a pair of complex
roots, or lies beyond the root found (x^20 + y^20 + z^20 = 1 has 20-fold clusters of complex
roots on every ray nearly parallel to a face). Before such a ray is sent to the exact
re-solve (tracer/exact.py, about 0.3-20 ms a ray in Python), this module tries to *prove* the
kernel's answer, for every polynomial within the composition's error bound of g:

* no root on [0, s - w]: the Bernstein coefficients on that interval, subdivided by de
  Casteljau where needed, all have one sign beyond their error bound (g lies in their convex
  hull on each sub-interval);
* a root in [s - w, s + w]: g's values at both ends have opposite signs beyond the error
  bound of their evaluation (w = ``config.CERTIFY_WINDOW`` of the piece).

With no root found (s < 0), the first part on all of [0, 1] proves there is none. A proof
that fails within its budget of sub-intervals (a real double root, a true cluster on the real
axis) leaves the ray doubtful, and it is re-solved exactly as before.

Error bounds: ``bound[i]`` bounds |g_i - G_i|, G the exact polynomial of the rounded ray, from
the composition with absolute values (tracer: compose on |c|, |o|, |d|) times a count of
rounding steps; Bernstein conversion and each de Casteljau level add their own rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from .sturm import _BINOMIAL

MAXD = config.MAX_DEGREE
_EPS = np.finfo(np.float64).eps
_WINDOW = config.CERTIFY_WINDOW
_BUDGET = config.CERTIFY_BUDGET
_LEVELS = 40


@njit(cache=True)
def new_certify_scratch():
    """Rows of Bernstein coefficients for the subdivision stack, and (error bound, level)."""
    return np.zeros((_LEVELS + 2, MAXD + 1)), np.zeros((_LEVELS + 2, 2))


@njit(cache=True)
def _value_and_bound(g, bound, n, s):
    """g(s) by Horner and a bound on its distance from G(s) (composition + evaluation)."""
    v = g[n]
    size = abs(g[n])
    err = bound[n]
    for i in range(n - 1, -1, -1):
        v = v * s + g[i]
        size = size * s + abs(g[i])
        err = err * s + bound[i]
    return v, err + 2.0 * (2 * n + 2) * _EPS * size


@njit(cache=True)
def _no_root_on(g, bound, n, end, rows, info):
    """True if no polynomial within ``bound`` of g has a root in [0, end] (0 < end <= 1)."""
    b = rows[0]
    size = 0.0
    err = 0.0
    scale = 1.0
    for i in range(n + 1):
        size += abs(g[i]) * scale
        err += bound[i] * scale
        scale *= end
    for k in range(n + 1):  # Bernstein coefficients of g(end u) on u in [0, 1]
        acc = 0.0
        scale = 1.0
        for i in range(k + 1):
            acc += _BINOMIAL[k, i] / _BINOMIAL[n, i] * g[i] * scale
            scale *= end
        b[k] = acc
    info[0, 0] = err + 4.0 * (n + 1) * _EPS * size  # the node's coefficient error bound
    info[0, 1] = 0.0  # its level
    top = 1
    nodes = 0
    while top > 0:
        top -= 1
        nodes += 1
        if nodes > _BUDGET:
            return False
        row = rows[top]
        tol = info[top, 0]
        level = info[top, 1]
        positive = 0
        negative = 0
        biggest = 0.0
        for k in range(n + 1):
            if row[k] > tol:
                positive += 1
            elif row[k] < -tol:
                negative += 1
            biggest = max(biggest, abs(row[k]))
        if positive == n + 1 or negative == n + 1:
            continue  # one sign on this sub-interval: no root
        if (row[0] > tol and row[n] < -tol) or (row[0] < -tol and row[n] > tol):
            return False  # a certain sign change: a root the kernel did not report
        if level >= _LEVELS:
            return False
        # de Casteljau at u = 1/2: the right half stays in this row, the left half goes on
        # top of the stack (so the search runs left to right)
        left = rows[top + 1]
        left[0] = row[0]
        for r in range(1, n + 1):
            for k in range(n - r + 1):
                row[k] = 0.5 * (row[k] + row[k + 1])
            left[r] = row[0]
        child_tol = tol + 2.0 * n * _EPS * biggest
        info[top, 0] = info[top + 1, 0] = child_tol
        info[top, 1] = info[top + 1, 1] = level + 1
        top += 2
    return True


@njit(cache=True)
def certify_first_root(g, bound, n, s_root, rows, info):
    """True if, for every polynomial within ``bound`` of g (degree n), the first root in
    (0, 1] lies within ``CERTIFY_WINDOW`` of s_root (s_root < 0: there is no root)."""
    if n <= 0:
        return s_root < 0.0 and abs(g[0]) > bound[0]
    if s_root < 0.0:
        return _no_root_on(g, bound, n, 1.0, rows, info)
    lo = max(s_root - _WINDOW, 0.0)
    hi = min(s_root + _WINDOW, 1.0)
    vlo, elo = _value_and_bound(g, bound, n, lo)
    vhi, ehi = _value_and_bound(g, bound, n, hi)
    if not (abs(vlo) > elo and abs(vhi) > ehi and (vlo > 0.0) != (vhi > 0.0)):
        return False
    return lo <= 0.0 or _no_root_on(g, bound, n, lo, rows, info)
