"""Triangular Bezier patches (any degree, rational or not), traced as tensor-product patches.

A triangular patch of degree n has control points b_ijk (i + j + k = n) and is
sum n!/(i! j! k!) u^i v^j w^k b_ijk with w = 1 - u - v. Substituting u = s (1 - t), v = s t
(a bilinear map of the unit square onto the triangle that collapses the edge s = 0 to the
vertex w = 1) gives, exactly, a tensor-product patch of degree (n, n): row a of it is the
degree-a Bezier curve b_{a-j, j, n-a} (j = 0..a) raised to degree n. So the one tensor-product
intersector serves triangles too; the collapsed edge is a pole handled like the teapot's lid.
A triangle whose w-corner is degenerate (a neighbouring control point on it) has its labels
rotated first, so that a non-degenerate corner is collapsed (:func:`collapse_corner`).

Scene order of control points: row k = 0..n lists b_{n-k-j, j, k} for j = 0..n-k (row 0 is the
edge w = 0 from the u-corner to the v-corner; the last row is the w-corner).
"""

from __future__ import annotations

import numpy as np

from .bezier import elevate_to


def to_tensor(rows: list[np.ndarray], n: int) -> np.ndarray:
    """Scene-ordered homogeneous control rows of a degree-n triangle -> (n+1, n+1, 4) patch."""
    b = {}
    for k, row in enumerate(rows):
        for j, point in enumerate(row):
            b[(n - k - j, j, k)] = np.asarray(point, dtype=np.float64)
    out = np.empty((n + 1, n + 1, 4))
    for a in range(n + 1):
        curve = np.stack([b[(a - j, j, n - a)] for j in range(a + 1)])
        out[a] = elevate_to(curve, n)
    return out


#: a corner whose nearest neighbouring control point is within this much of the triangle's
#: size is not collapsed if another corner is farther from its neighbours: near-degenerate
#: corners (a neighbour 1e-5..1e-4 of the size away) left up to a thousand cells undecided
#: on 1,000 rays near them, as degenerate ones did (1e-6 was the former limit)
_NEAR_DEGENERATE = 1e-2


def _corner_gap(b: dict, n: int, corner: tuple[int, int, int]) -> float:
    """Least distance in space from a corner's control point to its two neighbours."""
    def point(key):
        h = b[key]
        return h[:3] / h[3]
    p = point(corner)
    gaps = []
    for key in b:
        if sum(abs(x - y) for x, y in zip(key, corner)) == 2:
            gaps.append(float(np.linalg.norm(point(key) - p)))
    return min(gaps)


def collapse_corner(rows: list[np.ndarray], n: int) -> tuple[list[np.ndarray], int]:
    """The triangle's scene-ordered homogeneous rows with its labels rotated so that the
    w-corner, which the tensor form collapses, is not a degenerate corner (a neighbouring
    control point on it: a zero edge derivative there) or a nearly degenerate one (a
    neighbour within _NEAR_DEGENERATE of the size), and the rotation r: 0 = as given;
    1 = the rows' (u, v, w) are the user's (v, w, u) (its u-corner collapsed); 2 = they are
    the user's (w, u, v) (its v-corner collapsed).

    At a degenerate collapsed corner the tensor form's two partial derivatives agree to first
    order in the distance s from the pole and differ only at s^2: below the rounding of the
    projected control points, no cell there could be decided (tests/test_patch_exact.py).
    Rotated, the degenerate corner is an ordinary tensor corner (derivatives differing at
    order s), and the rotation is undone in the (u, v) the tracer reports
    (tracer/patch_eval.py: piece_params). Triangles whose w-corner is fine are kept as given.
    """
    if n < 2:
        return rows, 0
    b = {}
    for k, row in enumerate(rows):
        for j, point in enumerate(row):
            b[(n - k - j, j, k)] = np.asarray(point, dtype=np.float64)
    pts = np.array([h[:3] / h[3] for h in b.values()])
    size = float(np.max(np.ptp(pts, axis=0)))
    gaps = [_corner_gap(b, n, c) for c in [(0, 0, n), (n, 0, 0), (0, n, 0)]]
    if not gaps[0] <= _NEAR_DEGENERATE * size:
        return rows, 0
    r = int(np.argmax(gaps))  # the old u-corner (r = 1) or v-corner (r = 2) becomes w
    if gaps[r] <= gaps[0]:
        return rows, 0
    perm = (lambda i, j, k: (k, i, j)) if r == 1 else (lambda i, j, k: (j, k, i))
    out = [np.array([b[perm(n - k - j, j, k)] for j in range(n - k + 1)])
           for k in range(n + 1)]
    return out, r
