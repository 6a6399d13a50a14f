"""Oriented hull boxes and a uniform grid over them: slab and point tests for the walk, and
the grid keys that find overlapping boxes (build) and the boxes holding a point (walk).

Plain geometry on arrays, compiled: the patch build (patches/hull.py) and the tracer
(tracer/patch_walk.py) both use it, so it sits below both.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)


@njit(cache=True)
def box_interval(frame, ox, oy, oz, dx, dy, dz, grow):
    """(t_in, t_out) of the ray through an oriented box grown by ``grow`` (slab test)."""
    t0, t1 = -np.inf, np.inf
    rx, ry, rz = ox - frame[0], oy - frame[1], oz - frame[2]
    for k in range(3):
        ax, ay, az = frame[3 + 3 * k], frame[4 + 3 * k], frame[5 + 3 * k]
        half = frame[12 + k] + grow
        o = rx * ax + ry * ay + rz * az
        dd = dx * ax + dy * ay + dz * az
        if dd == 0.0:
            if abs(o) > half:
                return np.inf, -np.inf
            continue
        a = (-half - o) / dd
        b = (half - o) / dd
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
    return t0, t1


@njit(cache=True)
def box_cells(lo, hi, grid):
    """(key, box) of every uniform-grid cell each box's bounds [lo, hi] touch, sorted by key
    (grid = (base x, y, z, cell size)): the point lookup of :func:`boxes_holding`."""
    n = lo.shape[0]
    count = 0
    for i in range(n):
        c = 1
        for k in range(3):
            c *= int((hi[i, k] - grid[k]) / grid[3]) - int((lo[i, k] - grid[k]) / grid[3]) + 1
        count += c
    keys = np.empty(count, dtype=np.int64)
    owner = np.empty(count, dtype=np.int64)
    q = 0
    for i in range(n):
        a0, a1 = int((lo[i, 0] - grid[0]) / grid[3]), int((hi[i, 0] - grid[0]) / grid[3])
        b0, b1 = int((lo[i, 1] - grid[1]) / grid[3]), int((hi[i, 1] - grid[1]) / grid[3])
        c0, c1 = int((lo[i, 2] - grid[2]) / grid[3]), int((hi[i, 2] - grid[2]) / grid[3])
        for x in range(a0, a1 + 1):
            for y in range(b0, b1 + 1):
                for z in range(c0, c1 + 1):
                    keys[q] = (x * 2097152 + y) * 2097152 + z
                    owner[q] = i
                    q += 1
    order = np.argsort(keys, kind="mergesort")
    return keys[order], owner[order]


@njit(cache=True)
def overlap_pairs(lo, hi, cell):
    """(a, b) index pairs (a < b) of boxes whose bounds [lo, hi] overlap, found through a
    uniform grid of the given cell size (each box listed in every cell it touches), so the work
    grows with the number of boxes, not with their square."""
    grid = np.empty(4)
    for k in range(3):
        grid[k] = lo[:, k].min()
    grid[3] = cell
    keys, owner = box_cells(lo, hi, grid)
    n = lo.shape[0]
    count = keys.shape[0]
    cap = 16 * n + 16
    pa = np.empty(cap, dtype=np.int64)
    pb = np.empty(cap, dtype=np.int64)
    m = 0
    start = 0
    while start < count:
        end = start
        while end < count and keys[end] == keys[start]:
            end += 1
        for u in range(start, end):
            i = owner[u]
            for v in range(u + 1, end):
                j = owner[v]
                if lo[j, 0] <= hi[i, 0] and hi[j, 0] >= lo[i, 0] and lo[j, 1] <= hi[i, 1] \
                        and hi[j, 1] >= lo[i, 1] and lo[j, 2] <= hi[i, 2] \
                        and hi[j, 2] >= lo[i, 2]:
                    if m == cap:
                        cap *= 2
                        a2 = np.empty(cap, dtype=np.int64)
                        b2 = np.empty(cap, dtype=np.int64)
                        a2[:m] = pa[:m]
                        b2[:m] = pb[:m]
                        pa, pb = a2, b2
                    pa[m] = min(i, j)
                    pb[m] = max(i, j)
                    m += 1
        start = end
    return pa[:m], pb[:m]


@njit(cache=True)
def cell_range(keys, grid, px, py, pz):
    """[start, end) of the entries of ``keys`` in the grid cell holding the point (empty when
    the point lies outside the grid)."""
    cx, cy, cz = (px - grid[0]) / grid[3], (py - grid[1]) / grid[3], (pz - grid[2]) / grid[3]
    if not (0.0 <= cx < 2097151.0 and 0.0 <= cy < 2097151.0 and 0.0 <= cz < 2097151.0):
        return 0, 0
    key = (int(cx) * 2097152 + int(cy)) * 2097152 + int(cz)
    start = np.searchsorted(keys, key)
    end = start
    while end < keys.shape[0] and keys[end] == key:
        end += 1
    return start, end


@njit(cache=True)
def box_holds(frame, px, py, pz, grow):
    """Whether the oriented box ``frame`` (grown by ``grow``) holds the point."""
    rx, ry, rz = px - frame[0], py - frame[1], pz - frame[2]
    for k in range(3):
        o = rx * frame[3 + 3 * k] + ry * frame[4 + 3 * k] + rz * frame[5 + 3 * k]
        if abs(o) > frame[12 + k] + grow:
            return False
    return True

