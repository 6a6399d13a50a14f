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



@njit(cache=True)
def _segment_meets_box(seg_cp, c0, deg, u0, u1, v0, v1, stack):
    """Whether the trim segment (homogeneous (wu, wv, w) Bezier) may pass through the box
    [u0, u1] x [v0, v1]: False only when every piece of it, halved by de Casteljau, has a
    control hull (positive weights: the rational curve lies in it) outside the box. Pieces
    are halved until they are a quarter of the box's size, then counted as meeting it."""
    size = 0.25 * min(u1 - u0, v1 - v0)
    for i in range(deg + 1):
        for k in range(3):
            stack[0, i, k] = seg_cp[c0 + i, k]
    top = 1
    while top > 0:
        top -= 1
        lo_u = lo_v = np.inf
        hi_u = hi_v = -np.inf
        for i in range(deg + 1):
            w = stack[top, i, 2]
            if not w > 0.0:
                return True  # (no hull to reason with)
            pu, pv = stack[top, i, 0] / w, stack[top, i, 1] / w
            lo_u, hi_u = min(lo_u, pu), max(hi_u, pu)
            lo_v, hi_v = min(lo_v, pv), max(hi_v, pv)
        if hi_u < u0 or lo_u > u1 or hi_v < v0 or lo_v > v1:
            continue
        if (hi_u - lo_u <= size and hi_v - lo_v <= size) or top + 2 > stack.shape[0]:
            return True
        # halve by de Casteljau at 1/2: the left half into stack[top + 1], the right in place
        for i in range(deg + 1):
            for k in range(3):
                stack[top + 1, i, k] = stack[top, i, k]
        for r in range(1, deg + 1):
            for i in range(deg, r - 1, -1):
                for k in range(3):
                    stack[top + 1, i, k] = 0.5 * (stack[top + 1, i - 1, k] + stack[top + 1, i, k])
            for i in range(deg - r + 1):
                for k in range(3):
                    stack[top, i, k] = 0.5 * (stack[top, i, k] + stack[top, i + 1, k])
        top += 2
    return False


@njit(cache=True)
def box_trimmed_away(pgeo, surface, u0, u1, v0, v1, work, stack):
    """Whether every (u, v) of the box [u0, u1] x [v0, v1] is outside the surface's trim
    region: no trim segment passes through it (_segment_meets_box) and its centre is trimmed
    away. False whenever that is not proved (and for untrimmed surfaces)."""
    surf_loop_start, loop_seg_start = pgeo.surf_loop_start, pgeo.loop_seg_start
    seg_cp_start, seg_cp = pgeo.seg_cp_start, pgeo.seg_cp
    l0, l1 = surf_loop_start[surface], surf_loop_start[surface + 1]
    if l0 == l1 or not (u0 < u1 and v0 < v1):
        return False
    for loop in range(l0, l1):
        for seg in range(loop_seg_start[loop], loop_seg_start[loop + 1]):
            c0 = seg_cp_start[seg]
            deg = seg_cp_start[seg + 1] - c0 - 1
            if _segment_meets_box(seg_cp, c0, deg, u0, u1, v0, v1, stack):
                return False
    return trimmed_away(pgeo, surface, 0.5 * (u0 + u1), 0.5 * (v0 + v1), work)
