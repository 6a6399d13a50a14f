"""Clip volumes (box, sphere): the interval of a ray inside them."""

from __future__ import annotations

import math

from numba import njit

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from ..layout import CLIP_BOX, CLIP_SPHERE


@njit(cache=True, inline="always")
def clip_interval(kind, params, o, d, t0, t1):
    """The part of [t0, t1] where o + t d is inside the clip volume; (1, 0) if empty.

    params: box (x0, y0, z0, x1, y1, z1); sphere (cx, cy, cz, r).
    """
    if kind == CLIP_BOX:
        for a in range(3):
            if d[a] != 0.0:
                inv = 1.0 / d[a]
                ta = (params[a] - o[a]) * inv
                tb = (params[a + 3] - o[a]) * inv
                if ta > tb:
                    ta, tb = tb, ta
                if ta > t0:
                    t0 = ta
                if tb < t1:
                    t1 = tb
            elif o[a] < params[a] or o[a] > params[a + 3]:
                return 1.0, 0.0
        return t0, t1
    if kind == CLIP_SPHERE:
        # |o + t d - c|^2 = r^2 with the numerically stable quadratic formula
        fx = o[0] - params[0]
        fy = o[1] - params[1]
        fz = o[2] - params[2]
        inv_a = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        tm = -(fx * d[0] + fy * d[1] + fz * d[2]) * inv_a
        # c via the perpendicular distance: better than |f|^2 - r^2 for far-away origins
        px = fx + tm * d[0]
        py = fy + tm * d[1]
        pz = fz + tm * d[2]
        h = params[3] * params[3] - (px * px + py * py + pz * pz)
        if h < 0.0:
            return 1.0, 0.0
        half = math.sqrt(h * inv_a)  # half the chord, in units of t
        ta = tm - half
        tb = tm + half
        if ta > t0:
            t0 = ta
        if tb < t1:
            t1 = tb
        return t0, t1
    return t0, t1
