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

from math import factorial

import numpy as np

from .bezier import elevate_to


def index_rows(n: int) -> list[list[tuple[int, int, int]]]:
    """(i, j, k) of the control points in scene order (see module docstring)."""
    return [[(n - k - j, j, k) for j in range(n - k + 1)] for k in range(n + 1)]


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


def triangle_homogeneous(rows: list[np.ndarray], n: int, u, v) -> np.ndarray:
    """The direct formula: homogeneous points of the triangular patch at (u, v)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = 1.0 - u - v
    total = 0.0
    for k, row in enumerate(rows):
        for j, point in enumerate(row):
            i = n - k - j
            c = factorial(n) / (factorial(i) * factorial(j) * factorial(k))
            total = total + (c * u ** i * v ** j * w ** k)[..., None] * np.asarray(point)
    return total


def square_to_triangle(s, t):
    """The parameter map of the tensor form: (s, t) in [0, 1]^2 -> (u, v) in the triangle."""
    return s * (1.0 - t), s * t
