"""Triangular Bezier patches (any degree, rational or not), traced as tensor-product patches.

A triangular patch of degree n has control points b_ijk (i + j + k = n) and is
sum n!/(i! j! k!) u^i v^j w^k b_ijk with w = 1 - u - v. Substituting u = s (1 - t), v = s t
(a bilinear map of the unit square onto the triangle that collapses the edge s = 0 to the
vertex w = 1) gives, exactly, a tensor-product patch of degree (n, n): row a of it is the
degree-a Bezier curve b_{a-j, j, n-a} (j = 0..a) raised to degree n. So the one tensor-product
intersector serves triangles too; the collapsed edge is a pole handled like the teapot's lid.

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
