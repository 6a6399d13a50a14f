"""Intersection curves f = g = 0 drawn on the surface f = 0 as antialiased lines of a constant
width in pixels, as isolines (tracer/isolines.py) and a section's zero curve are drawn.

At a hit on f = 0 the distance to the curve is measured in pixels: |g| over the length of the
screen-space gradient of g restricted to the surface. That gradient is exact at the hit: two
unit tangents e1, e2 of the surface (perpendicular to its normal) projected to the image give
d(pixel)/d(a, b) for the point p + a e1 + b e2 (isolines.screen_jacobian), grad g gives
dg/d(a, b), and dg/d(pixel) is their quotient. So the line keeps its width under
foreshortening and at any distance; its coverage of the pixel is the box filter's
``clip(width / 2 + 1/2 - distance, 0, 1)``. With several distinct factors of g the nearest
one's distance counts (a square factor's gradient vanishes on its zero set).

First order is not enough near a silhouette: there a pixel step is a long way on the surface,
which bends away from its tangent plane, and the linear estimate put lines where the curve is
many pixels off. So the estimate is trusted only where the surface stays within half a pixel's
footprint of the tangent plane over the step to the predicted curve point (one Newton step of g
in the tangent plane); elsewhere nothing is drawn.
"""

from __future__ import annotations

import numpy as np

from ..arrays import SceneArrays
from ..layout import C_FORWARD, C_ORIGIN, C_ORTHO_HALF, C_PROJECTION, C_TAN_HALF
from .isolines import screen_jacobian


def poly_value_grad(exps: np.ndarray, coefs: np.ndarray, p: np.ndarray):
    """Value and gradient of sum c x^i y^j z^k at points p (n, 3)."""
    powers = p[:, None, :] ** exps[None, :, :]  # (n, T, 3)
    value = np.prod(powers, axis=2) @ coefs
    grad = np.empty_like(p)
    for k in range(3):
        e = exps.copy()
        e[:, k] = np.maximum(e[:, k] - 1, 0)
        pk = p[:, None, :] ** e[None, :, :]
        grad[:, k] = np.prod(pk, axis=2) @ (coefs * exps[:, k])
    return value, grad


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (k, 3) perpendicular to the unit normals n and to each other."""
    axis = np.zeros_like(n)
    axis[np.arange(n.shape[0]), np.argmin(np.abs(n), axis=1)] = 1.0
    e1 = np.cross(n, axis)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(n, e1)


def footprint(arrays: SceneArrays, p: np.ndarray) -> np.ndarray:
    """The world size of a pixel at points p (its width across the view at their depth)."""
    cam = arrays.camera
    if cam[C_PROJECTION] == 0.0:
        depth = (p - cam[C_ORIGIN:C_ORIGIN + 3]) @ cam[C_FORWARD:C_FORWARD + 3]
        return 2.0 * depth * cam[C_TAN_HALF] / arrays.height
    return np.full(p.shape[0], 2.0 * cam[C_ORTHO_HALF] / arrays.height)


def _bend(arrays: SceneArrays, surface: int, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """How far the surface (its factor through each hit p) lies from the points q of p's
    tangent plane: |f(q)| / |grad f(q)|."""
    best = np.full(p.shape[0], np.inf)
    bend = np.full(p.shape[0], np.inf)
    for k in range(arrays.surf_poly_start[surface], arrays.surf_poly_start[surface + 1]):
        if arrays.poly_mult[k] <= 0:
            continue  # (a condition clip's factor: not the surface)
        rows = slice(arrays.poly_start[k], arrays.poly_start[k + 1])
        exps, coefs = arrays.exps[rows], arrays.coefs[rows]
        f, grad = poly_value_grad(exps, coefs, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            here = np.abs(f) / np.linalg.norm(grad, axis=1)
        fq, gq = poly_value_grad(exps, coefs, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            there = np.abs(fq) / np.linalg.norm(gq, axis=1)
        nearer = here < best  # the factor the hit is on
        best[nearer], bend[nearer] = here[nearer], there[nearer]
    return np.nan_to_num(bend, nan=np.inf)


def pixel_distance(arrays: SceneArrays, surface: int, exps: np.ndarray, coefs: np.ndarray,
                   p: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Distance in pixels from hits p on ``surface`` (with unit normals) to where g = 0
    crosses it, to first order: |g| / |d g / d pixel| (inf where the view is edge-on, or the
    surface bends more than half a pixel away over the step to the curve)."""
    g, grad = poly_value_grad(exps, coefs, p)
    e1, e2 = _tangents(normal)
    screen = screen_jacobian(arrays, p, e1, e2)  # d(pixel) / d(a, b)
    det = screen[:, 0, 0] * screen[:, 1, 1] - screen[:, 0, 1] * screen[:, 1, 0]
    ok = np.abs(det) > 1e-300
    det = np.where(ok, det, 1.0)
    ga, gb = np.einsum("ki,ki->k", grad, e1), np.einsum("ki,ki->k", grad, e2)
    # (ga, gb) times the inverse of screen: d g / d(pixel x, pixel y)
    gx = (ga * screen[:, 1, 1] - gb * screen[:, 1, 0]) / det
    gy = (-ga * screen[:, 0, 1] + gb * screen[:, 0, 0]) / det
    speed = np.hypot(gx, gy)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        dist = np.where(ok & (speed > 0), np.abs(g) / speed, np.inf)
        # the predicted curve point: the pixel step to g = 0, back in the tangent plane
        sx, sy = -g * gx / speed ** 2, -g * gy / speed ** 2
        a = (screen[:, 1, 1] * sx - screen[:, 0, 1] * sy) / det
        b = (-screen[:, 1, 0] * sx + screen[:, 0, 0] * sy) / det
    near = np.flatnonzero(np.isfinite(dist) & (dist < 1e3))
    if near.size:
        q = p[near] + a[near, None] * e1[near] + b[near, None] * e2[near]
        bend = _bend(arrays, surface, p[near], q)
        gq, _ = poly_value_grad(exps, coefs, q)
        trusted = (bend <= 0.5 * footprint(arrays, p[near])) & \
            (np.abs(gq) <= 0.5 * speed[near])  # (g is linear to half a pixel there)
        dist[near[~trusted]] = np.inf
    return dist


def curve_coverage(arrays: SceneArrays, surface: np.ndarray, p: np.ndarray,
                   normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(coverage (k,), line colour (k, 3)) of the intersection curves at hits on the scene's
    surfaces ``surface`` (indices, -1 for none) at points p with unit normals ``normal``; where
    two curves overlap the later one drawn wins."""
    coverage = np.zeros(surface.size)
    rgb = np.zeros((surface.size, 3))
    for index, curves in arrays.curves.items():
        sel = np.flatnonzero(surface == index)
        if not sel.size:
            continue
        for curve in curves:
            dist = np.full(sel.size, np.inf)
            for exps, coefs in curve.factors:
                dist = np.minimum(dist, pixel_distance(arrays, index, exps, coefs, p[sel],
                                                       normal[sel]))
            cover = np.nan_to_num(np.clip(0.5 * curve.width + 0.5 - dist, 0.0, 1.0))
            drawn = cover > 0
            coverage[sel[drawn]] = np.maximum(coverage[sel[drawn]], cover[drawn])
            rgb[sel[drawn]] = curve.color
    return coverage, rgb
