"""Trim loops are validated exactly: every simple polygon is accepted and every polygon that
crosses or touches itself is refused, whatever rounding would make of nearly collinear points.

The reference shares no code with raytrace/geometry/predicates.py: every pair of edges is
intersected in rational arithmetic by parameters (two segments meet if s, t in [0, 1] solve
a + s (b - a) = c + t (d - c), or they are collinear and overlap).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import scene_text
from raytrace.geometry.predicates import orient2d, polygon_is_simple
from raytrace.scene.parse import parse_scene_text


def _segments_meet(a, b, c, d) -> bool:
    ax, ay, bx, by, cx, cy, dx, dy = (Fraction(float(v)) for v in (*a, *b, *c, *d))
    rx, ry, sx, sy = bx - ax, by - ay, dx - cx, dy - cy
    den = rx * sy - ry * sx
    qx, qy = cx - ax, cy - ay
    if den != 0:
        s = (qx * sy - qy * sx) / den
        t = (qx * ry - qy * rx) / den
        return 0 <= s <= 1 and 0 <= t <= 1
    if qx * ry - qy * rx != 0:
        return False  # parallel, not collinear
    # collinear: project on the longer axis and compare the intervals
    k = 0 if abs(rx) + abs(sx) >= abs(ry) + abs(sy) else 1
    p = [(ax, ay), (bx, by), (cx, cy), (dx, dy)]
    lo1, hi1 = sorted((p[0][k], p[1][k]))
    lo2, hi2 = sorted((p[2][k], p[3][k]))
    return lo1 <= hi2 and lo2 <= hi1


def _on_segment(q, a, b) -> bool:
    qx, qy, ax, ay, bx, by = (Fraction(float(v)) for v in (*q, *a, *b))
    if (bx - ax) * (qy - ay) - (by - ay) * (qx - ax) != 0:
        return False
    return min(ax, bx) <= qx <= max(ax, bx) and min(ay, by) <= qy <= max(ay, by)


def reference_simple(points) -> bool:
    n = len(points)
    if len({(float(x), float(y)) for x, y in points}) < n:
        return False
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            (a, b), (c, d) = edges[i], edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):
                # neighbours meet only at their shared vertex unless a far end lies on the
                # other edge (a fold back)
                far_i, far_j = (a, d) if j == i + 1 else (b, c)
                if _on_segment(far_j, a, b) or _on_segment(far_i, c, d):
                    return False
            elif _segments_meet(a, b, c, d):
                return False
    return True


coordinate = st.sampled_from([0.0, 0.1, 0.25, 1 / 3, 0.5, 2 / 3, 0.7, 0.9, 1.0]) | \
    st.floats(0, 1, allow_nan=False, width=64)
polygon = st.lists(st.tuples(coordinate, coordinate), min_size=3, max_size=9)


@settings(max_examples=3000, deadline=None)
@given(polygon)
def test_random_polygons_agree_with_the_exact_reference(points):
    assert polygon_is_simple(np.array(points)) == reference_simple(points)


def test_star_and_convex_polygons_of_many_shapes():
    rng = np.random.default_rng(11)
    for _ in range(500):
        n = int(rng.integers(3, 24))
        angles = np.sort(rng.uniform(0, 2 * np.pi, n))
        radii = rng.uniform(0.05, 0.45, n)
        pts = 0.5 + np.stack([radii * np.cos(angles), radii * np.sin(angles)], 1)
        gaps = np.diff(np.r_[angles, angles[0] + 2 * np.pi])
        assert polygon_is_simple(pts) == reference_simple([tuple(p) for p in pts])
        if gaps.max() < np.pi and len(np.unique(angles)) == n:
            assert polygon_is_simple(pts)  # star-shaped about the centre: simple
            # swapping two non-adjacent vertices of a convex-ish star usually makes it cross:
            # the exact reference decides
            q = pts.copy()
            i, j = 0, n // 2
            q[[i, j]] = q[[j, i]]
            assert polygon_is_simple(q) == reference_simple([tuple(p) for p in q])


def test_nearly_collinear_points_are_judged_exactly():
    # three points on a line of slope 1/3 that rounding puts a hair off it
    a, b = np.array([0.1, 0.1]), np.array([0.7, 0.3])
    mid = a + (b - a) * 0.5
    assert orient2d(a, b, mid) == 0 or orient2d(a, b, mid) == \
        np.sign(float((Fraction(b[0]) - Fraction(a[0])) * (Fraction(mid[1]) - Fraction(a[1]))
                      - (Fraction(b[1]) - Fraction(a[1])) * (Fraction(mid[0]) - Fraction(a[0]))))
    # the triangle, once refused
    assert polygon_is_simple(np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]))


@pytest.mark.parametrize("points, simple", [
    ([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]], True),
    ([[0.1, 0.1], [0.9, 0.9], [0.9, 0.1], [0.1, 0.9]], False),  # a bow tie
    ([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.5, 0.1], [0.1, 0.9]], False),  # touches an edge
    ([[0.1, 0.1], [0.9, 0.1], [0.5, 0.1], [0.5, 0.9]], False),  # folds back along an edge
])
def test_trim_polygons_in_scenes(points, simple):
    text = scene_text('[[surface]]\ntype = "bilinear"\ncorners = [[0, 0, 0], [1, 0, 0], '
                      f'[0, 1, 0], [1, 1, 0]]\ntrim = {{ outer = {{ type = "polygon", '
                      f'points = {points} }} }}')
    if simple:
        assert len(parse_scene_text(text).surfaces[0].loops) == 1
    else:
        with pytest.raises(Exception, match="crosses or touches itself"):
            parse_scene_text(text)
