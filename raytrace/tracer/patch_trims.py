"""Trim loops of patches: whether a (u, v) is inside a surface's trimmed region, by exact
crossings of a ray in (u, v) with each trim curve (Bernstein sign changes and bisection).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)


@njit(cache=True)
def _crossings(seg_cp, c0, deg, u, v, work):
    """Crossings of the segment (homogeneous (wu, wv, w) Bezier, degree deg) with the ray
    from (u, v) towards +u: the places where the predicate v(s) >= v changes, located by
    Bernstein sign changes and bisection. Judging "above" with >= on the closed curve counts a
    crossing through a joint between segments exactly once, with no half-open special case."""
    count = 0
    top = 0
    for i in range(deg + 1):
        work[0, 0, i] = seg_cp[c0 + i, 1] - v * seg_cp[c0 + i, 2]
        work[0, 1, i] = 0.0
    # stack entries hold coefficients of g on a sub-interval; s-range kept alongside
    ranges = np.empty((work.shape[0], 2))
    ranges[0, 0], ranges[0, 1] = 0.0, 1.0
    top = 1
    while top > 0:
        top -= 1
        g = work[top, 0]
        s0, s1 = ranges[top, 0], ranges[top, 1]
        changes = 0
        for i in range(deg):
            if (g[i] < 0.0) != (g[i + 1] < 0.0):
                changes += 1
        if changes == 0:
            continue
        if changes == 1 or s1 - s0 < 1e-13 or top + 2 >= work.shape[0]:
            if (g[0] < 0.0) == (g[deg] < 0.0):
                continue  # one sign change inside but equal end signs: no crossing
            lo, hi = s0, s1
            glo = g[0]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                val = _curve_value(seg_cp, c0, deg, mid, 1, v)
                if (val < 0.0) == (glo < 0.0):
                    lo = mid
                else:
                    hi = mid
            s = 0.5 * (lo + hi)
            wu = _curve_value(seg_cp, c0, deg, s, 0, u)
            if wu > 0.0:
                count += 1
            continue
        # de Casteljau split at the middle into two children on the stack
        left = work[top, 1]
        tmp = work[top + 1, 0]
        for i in range(deg + 1):
            tmp[i] = g[i]
        right = work[top + 1, 1]
        for r in range(deg + 1):
            left[r] = tmp[0]
            right[deg - r] = tmp[deg - r]
            for i in range(deg - r):
                tmp[i] = 0.5 * (tmp[i] + tmp[i + 1])
        sm = 0.5 * (s0 + s1)
        for i in range(deg + 1):
            work[top, 0, i] = left[i]
            work[top + 1, 0, i] = right[i]
        ranges[top, 0], ranges[top, 1] = s0, sm
        ranges[top + 1, 0], ranges[top + 1, 1] = sm, s1
        top += 2
    return count


@njit(cache=True)
def _curve_value(seg_cp, c0, deg, s, axis, value):
    """(axis coordinate - value) * w of the homogeneous segment at s (de Casteljau sign)."""
    total = 0.0
    coef = 1.0
    # Bernstein sum with running binomials; degrees are small (<= PATCH_MAX_DEGREE)
    for i in range(deg + 1):
        if i > 0:
            coef = coef * (deg - i + 1) / i
        total += coef * s ** i * (1.0 - s) ** (deg - i) * (
            seg_cp[c0 + i, axis] - value * seg_cp[c0 + i, 2])
    return total


@njit(cache=True)
def trimmed_away(pgeo, surface, u, v, work):
    """Whether (u, v) is outside the surface's trim region (even-odd rule over its loops)."""
    surf_loop_start, loop_seg_start = pgeo.surf_loop_start, pgeo.loop_seg_start
    seg_cp_start, seg_cp = pgeo.seg_cp_start, pgeo.seg_cp
    l0, l1 = surf_loop_start[surface], surf_loop_start[surface + 1]
    if l0 == l1:
        return False
    count = 0
    for loop in range(l0, l1):
        for seg in range(loop_seg_start[loop], loop_seg_start[loop + 1]):
            c0 = seg_cp_start[seg]
            deg = seg_cp_start[seg + 1] - c0 - 1
            count += _crossings(seg_cp, c0, deg, u, v, work)
    return count % 2 == 0

