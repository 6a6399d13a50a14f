"""Exact orientation of three points in the plane, for trim-loop validation.

Shewchuk's adaptive scheme ("Adaptive Precision Floating-Point Arithmetic and Fast Robust
Geometric Predicates", 1997): the determinant is computed in double precision with his a
priori error bound (stage A); only where the bound cannot certify the sign is it recomputed
exactly, here in rational arithmetic (every double is a rational). The answer is the sign of
the exact determinant of the given doubles: collinear points are 0, never +-1 by rounding.
"""

from __future__ import annotations

import numpy as np

_EPS = 2.0 ** -53
_CCW_BOUND_A = (3.0 + 16.0 * _EPS) * _EPS


def orient2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Sign (-1, 0, 1) of the area of the triangles (a, b, c), counter-clockwise positive;
    arrays of points (..., 2) broadcast against each other."""
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float),
                                  np.asarray(c, float))
    left = (a[..., 0] - c[..., 0]) * (b[..., 1] - c[..., 1])
    right = (a[..., 1] - c[..., 1]) * (b[..., 0] - c[..., 0])
    det = left - right
    bound = _CCW_BOUND_A * np.abs(left + right)
    sign = np.atleast_1d(np.sign(det).astype(np.int64))
    # opposite signs of the two products, or a determinant beyond the bound: certain
    doubt = ~(((left > 0) & (right <= 0)) | ((left < 0) & (right >= 0)) | (np.abs(det) > bound))
    flat_a, flat_b, flat_c = (x.reshape(-1, 2) for x in (a, b, c))
    flat = sign.reshape(-1)
    for k in np.flatnonzero(doubt):
        flat[k] = _exact(flat_a[k], flat_b[k], flat_c[k])
    return flat.reshape(det.shape)


def _exact(a, b, c) -> int:
    # every finite double is an integer over a power of two: scaled to the largest of the six
    # denominators they are integers, and the determinant's sign is that of the integer one
    # (Python integers, several times faster than Fraction, which the trim checks of a
    # rounded rectangle's collinear samples called thousands of times)
    ratios = [float(v).as_integer_ratio() for v in (*a, *b, *c)]
    den = max(d for _, d in ratios)
    ax, ay, bx, by, cx, cy = (n * (den // d) for n, d in ratios)
    det = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (det > 0) - (det < 0)


def polygon_is_simple(points: np.ndarray) -> bool:
    """Whether the closed polygon through ``points`` (n, 2) is simple, decided exactly: no
    repeated vertex, no two edges crossing or touching except neighbours at the vertex they
    share (a neighbour folding back over an edge touches it elsewhere)."""
    p = np.asarray(points, dtype=float)
    n = len(p)
    if n < 3 or len(np.unique(p, axis=0)) < n:
        return False
    a, b = p, np.roll(p, -1, axis=0)
    for i in range(n - 1):
        j = np.arange(i + 1, n)
        after = j == i + 1  # edge j starts where edge i ends
        before = (i == 0) & (j == n - 1)  # edge j ends where edge i starts
        o1 = orient2d(a[i], b[i], a[j])
        o2 = orient2d(a[i], b[i], b[j])
        o3 = orient2d(a[j], b[j], a[i])
        o4 = orient2d(a[j], b[j], b[i])
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return False  # a proper crossing
        # an endpoint of one edge on the other edge, other than the shared vertex
        touch = ((o1 == 0) & _within(a[j], a[i], b[i]) & ~after) \
            | ((o2 == 0) & _within(b[j], a[i], b[i]) & ~before) \
            | ((o3 == 0) & _within(a[i], a[j], b[j]) & ~before) \
            | ((o4 == 0) & _within(b[i], a[j], b[j]) & ~after)
        if np.any(touch):
            return False
    return True


def _within(point, seg_a, seg_b) -> np.ndarray:
    """Whether a point collinear with the segment [seg_a, seg_b] lies on it (exact: inside
    its bounding box, coordinate by coordinate)."""
    point, seg_a, seg_b = np.broadcast_arrays(point, seg_a, seg_b)
    lo = np.minimum(seg_a, seg_b)
    hi = np.maximum(seg_a, seg_b)
    return np.all((point >= lo) & (point <= hi), axis=-1)
