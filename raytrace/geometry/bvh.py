"""A bounding-volume hierarchy over the scene's clipped algebraic surfaces.

Without it every ray tested every surface's clip volume: 100 spheres cost 5 us a camera ray
(100x one sphere). The tree is built once in numpy (median split on the longest axis of the
box centres, leaves of at most LEAF_SIZE surfaces) and traversed in Numba; a ray collects the
surfaces whose boxes it enters, sorted by entry distance, so the closest-hit search can stop at
the first box that starts beyond its best hit. Unclipped surfaces have no box: they are tested
by every ray (``unbounded``).

Flat layout: node n has box (lo[n], hi[n]); a leaf has count[n] > 0 items
``items[start[n] : start[n] + count[n]]``; an inner node's children are child[n] and
child[n] + 1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)

LEAF_SIZE = 2
#: scenes with at most this many clipped surfaces skip the tree: every ray tests every surface
#: (the kernels check this before calling :func:`candidates`)
FEW = 4


def build(lo: np.ndarray, hi: np.ndarray):
    """Tree over boxes (n, 3) -> (node_lo, node_hi, child, start, count, items)."""
    n = lo.shape[0]
    node_lo, node_hi, child, start, count = [], [], [], [], []
    items: list[int] = []

    def new_node(ids):
        node_lo.append(lo[ids].min(axis=0))
        node_hi.append(hi[ids].max(axis=0))
        child.append(-1)
        start.append(0)
        count.append(0)
        return len(node_lo) - 1

    if n == 0:
        empty = np.zeros((0, 3))
        none = np.zeros(0, dtype=np.int64)
        return empty, empty.copy(), none, none.copy(), none.copy(), none.copy()
    root = new_node(np.arange(n))
    work = [(root, np.arange(n))]
    while work:
        node, ids = work.pop()
        if ids.size <= LEAF_SIZE:
            start[node], count[node] = len(items), ids.size
            items.extend(int(i) for i in ids)
            continue
        centre = 0.5 * (lo[ids] + hi[ids])
        axis = int(np.argmax(np.ptp(centre, axis=0)))
        order = ids[np.argsort(centre[:, axis], kind="stable")]
        half = order.size // 2
        left = new_node(order[:half])
        new_node(order[half:])
        child[node] = left
        work.append((left, order[:half]))
        work.append((left + 1, order[half:]))
    return (np.asarray(node_lo, dtype=np.float64), np.asarray(node_hi, dtype=np.float64),
            np.asarray(child, dtype=np.int64), np.asarray(start, dtype=np.int64),
            np.asarray(count, dtype=np.int64), np.asarray(items, dtype=np.int64))


@njit(cache=True)
def _box_entry(lo, hi, n, ox, oy, oz, ix, iy, iz, tmin, tmax):
    """Entry distance of the ray into box n within [tmin, tmax], or inf (slab test; ix.. are
    1 / d, inf where d = 0)."""
    t0, t1 = tmin, tmax
    o = (ox, oy, oz)
    inv = (ix, iy, iz)
    for a in range(3):
        if inv[a] == np.inf or inv[a] == -np.inf:  # parallel to the slab
            if o[a] < lo[n, a] or o[a] > hi[n, a]:
                return np.inf
            continue
        ta = (lo[n, a] - o[a]) * inv[a]
        tb = (hi[n, a] - o[a]) * inv[a]
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    # a hair of slack: the clip test proper decides; the box must never cull a grazing hit
    slack = 1e-12 * max(1.0, abs(t1))
    return t0 if t0 <= t1 + slack else np.inf


@njit(cache=True)
def candidates(ox, oy, oz, dx, dy, dz, tmin, tmax, node_lo, node_hi, child, start, count,
               items, box_lo, box_hi, unbounded, out_s, out_t, stack):
    """Surfaces the ray may hit in (tmin, tmax]: unbounded ones first (entry tmin), then those
    whose own boxes (box_lo/box_hi, by surface) it enters, ascending by entry distance.
    Returns how many."""
    m = 0
    for u in range(unbounded.shape[0]):
        out_s[m], out_t[m] = unbounded[u], tmin
        m += 1
    if node_lo.shape[0] == 0:
        return m
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    iz = 1.0 / dz if dz != 0.0 else math.inf
    first = m
    top = 0
    if _box_entry(node_lo, node_hi, np.int64(0), ox, oy, oz, ix, iy, iz, tmin, tmax) < np.inf:
        stack[0] = 0
        top = 1
    while top > 0:
        top -= 1
        n = stack[top]
        if count[n] > 0:
            for k in range(start[n], start[n] + count[n]):
                t = _box_entry(box_lo, box_hi, items[k], ox, oy, oz, ix, iy, iz, tmin, tmax)
                if t == np.inf:
                    continue
                # insertion in entry order (a handful of candidates per ray)
                j = m
                while j > first and out_t[j - 1] > t:
                    out_s[j], out_t[j] = out_s[j - 1], out_t[j - 1]
                    j -= 1
                out_s[j], out_t[j] = items[k], t
                m += 1
            continue
        for c in (child[n], child[n] + 1):
            if _box_entry(node_lo, node_hi, c, ox, oy, oz, ix, iy, iz, tmin, tmax) < np.inf:
                stack[top] = c
                top += 1
    return m
