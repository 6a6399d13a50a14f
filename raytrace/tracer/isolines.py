"""Isoparametric lines of patch surfaces: u = k du and v = k dv drawn as antialiased lines of a
constant width in pixels, as the section's zero curve is drawn.

The distance of a hit to the nearest line is measured in pixels: |u - k du| over the length of
the screen-space gradient of u. That gradient is exact at the hit: S_a and S_b (the sub-patch's
rational derivatives) projected to the image give d(pixel)/d(a, b), the piece's parameter map
gives d(u, v)/d(a, b), and d(u, v)/d(pixel) is their quotient. So a line keeps its width under
foreshortening and at any distance; its coverage of the pixel is the box filter's
``clip(width / 2 + 1/2 - distance, 0, 1)`` (which sums to ``width`` across the line).
"""

from __future__ import annotations

import numpy as np

from ..arrays import SceneArrays
from ..layout import (
    C_FORWARD,
    C_ORIGIN,
    C_ORTHO_HALF,
    C_PROJECTION,
    C_RIGHT,
    C_TAN_HALF,
    C_UP,
)
from .patch_eval import PIECE_TRIANGLE, PIECE_TRIANGLE_R1, PIECE_TRIANGLE_R2


def _bernstein(x: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein polynomials of ``degree`` at x (k,) and their derivatives: two (k, degree+1)."""
    from math import comb

    i = np.arange(degree + 1)
    c = np.array([comb(degree, j) for j in i], dtype=np.float64)
    x = x[:, None]
    basis = c * x ** i * (1.0 - x) ** (degree - i)
    if degree == 0:
        return basis, np.zeros_like(basis)
    lower = np.array([comb(degree - 1, j) for j in range(degree)], dtype=np.float64)
    b1 = lower * x ** np.arange(degree) * (1.0 - x) ** (degree - 1 - np.arange(degree))
    deriv = np.zeros_like(basis)
    deriv[:, 1:] += degree * b1
    deriv[:, :-1] -= degree * b1
    return basis, deriv


def surface_derivatives(arrays: SceneArrays, sub: np.ndarray, ab: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """World derivatives S_a, S_b (each (k, 3)) of the sub-patches ``sub`` at their (a, b)."""
    pa = arrays.patches
    out_a = np.zeros((sub.size, 3))
    out_b = np.zeros((sub.size, 3))
    deg = pa.sub_deg[sub]
    for m, n in {(int(x), int(y)) for x, y in deg}:
        sel = np.flatnonzero((deg[:, 0] == m) & (deg[:, 1] == n))
        idx = pa.sub_start[sub[sel]][:, None] + np.arange((m + 1) * (n + 1))[None, :]
        cp = pa.sub_cp[idx].reshape(sel.size, m + 1, n + 1, 4)
        ba, da = _bernstein(ab[sel, 0], m)
        bb, db = _bernstein(ab[sel, 1], n)
        h = np.einsum("ki,kj,kijc->kc", ba, bb, cp)
        ha = np.einsum("ki,kj,kijc->kc", da, bb, cp)
        hb = np.einsum("ki,kj,kijc->kc", ba, db, cp)
        w = h[:, 3:4]
        p = h[:, :3] / w
        out_a[sel] = (ha[:, :3] - p * ha[:, 3:4]) / w
        out_b[sel] = (hb[:, :3] - p * hb[:, 3:4]) / w
    return out_a, out_b


def parameter_jacobian(arrays: SceneArrays, sub: np.ndarray, ab: np.ndarray) -> np.ndarray:
    """d(u, v) / d(a, b) (k, 2, 2) of the piece parameter map (tracer/patch_eval.piece_params:
    affine for rectangles, (s (1 - t), s t) for triangles, or that with the labels rotated)."""
    pa = arrays.patches
    piece = pa.sub_piece[sub]
    d = pa.sub_dom[sub]
    ds, dt = d[:, 1] - d[:, 0], d[:, 3] - d[:, 2]
    s = d[:, 0] + ds * ab[:, 0]
    t = d[:, 2] + dt * ab[:, 1]
    pd = pa.piece_domain[piece]
    jac = np.zeros((sub.size, 2, 2))
    jac[:, 0, 0] = (pd[:, 1] - pd[:, 0]) * ds
    jac[:, 1, 1] = (pd[:, 3] - pd[:, 2]) * dt
    kind = pa.piece_kind[piece]
    # d(u, v)/d(s, t) of each triangle map (kinds 1-3: labels as given, rotated once, twice)
    for k, (du_ds, du_dt, dv_ds, dv_dt) in (
            (PIECE_TRIANGLE, (1.0 - t, -s, t, s)),
            (PIECE_TRIANGLE_R1, (-np.ones_like(s), np.zeros_like(s), 1.0 - t, -s)),
            (PIECE_TRIANGLE_R2, (t, s, -np.ones_like(s), np.zeros_like(s)))):
        tri = kind == k
        if tri.any():
            jac[tri, 0, 0] = du_ds[tri] * ds[tri]
            jac[tri, 0, 1] = du_dt[tri] * dt[tri]
            jac[tri, 1, 0] = dv_ds[tri] * ds[tri]
            jac[tri, 1, 1] = dv_dt[tri] * dt[tri]
    return jac


def screen_jacobian(arrays: SceneArrays, p: np.ndarray, xa: np.ndarray,
                    xb: np.ndarray) -> np.ndarray:
    """d(pixel x, pixel y) / d(a, b) (k, 2, 2) of world derivatives xa, xb at the points p."""
    cam = arrays.camera
    right, up, forward = (cam[C_RIGHT:C_RIGHT + 3], cam[C_UP:C_UP + 3],
                          cam[C_FORWARD:C_FORWARD + 3])
    jac = np.empty((p.shape[0], 2, 2))
    if cam[C_PROJECTION] == 0.0:
        focal = arrays.height / (2.0 * cam[C_TAN_HALF])  # pixels per unit of x / z
        rel = p - cam[C_ORIGIN:C_ORIGIN + 3]
        z = rel @ forward
        for col, x in enumerate((xa, xb)):
            dz = x @ forward
            jac[:, 0, col] = focal * ((x @ right) * z - (rel @ right) * dz) / (z * z)
            jac[:, 1, col] = focal * ((x @ up) * z - (rel @ up) * dz) / (z * z)
    else:
        focal = arrays.height / (2.0 * cam[C_ORTHO_HALF])
        for col, x in enumerate((xa, xb)):
            jac[:, 0, col] = focal * (x @ right)
            jac[:, 1, col] = focal * (x @ up)
    return jac


def _offset(value: np.ndarray, step: float, values: np.ndarray | None) -> np.ndarray:
    """Parameter distance to the nearest line: of k * step, or of the sorted ``values``."""
    if values is None:
        return np.abs(value - np.round(value / step) * step)
    k = np.clip(np.searchsorted(values, value), 1, max(values.size - 1, 1))
    lo = values[np.minimum(k - 1, values.size - 1)]
    hi = values[np.minimum(k, values.size - 1)]
    return np.minimum(np.abs(value - lo), np.abs(value - hi))


def isoline_coverage(arrays: SceneArrays, surface: np.ndarray, sub: np.ndarray,
                     ab: np.ndarray, uv: np.ndarray, p: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(coverage (k,), line colour (k, 3)) of the isolines at hits on the patch surfaces
    ``surface`` (index among the patch surfaces, -1 for none) at points p with (u, v) uv."""
    coverage = np.zeros(surface.size)
    rgb = np.zeros((surface.size, 3))
    for index, lines in arrays.patches.isolines.items():
        sel = np.flatnonzero(surface == index)
        if not sel.size:
            continue
        xa, xb = surface_derivatives(arrays, sub[sel], ab[sel])
        screen = screen_jacobian(arrays, p[sel], xa, xb)
        param = parameter_jacobian(arrays, sub[sel], ab[sel])
        det = screen[:, 0, 0] * screen[:, 1, 1] - screen[:, 0, 1] * screen[:, 1, 0]
        ok = np.abs(det) > 1e-300
        det = np.where(ok, det, 1.0)
        inv = np.empty_like(screen)  # d(a, b) / d(pixel)
        inv[:, 0, 0], inv[:, 1, 1] = screen[:, 1, 1] / det, screen[:, 0, 0] / det
        inv[:, 0, 1], inv[:, 1, 0] = -screen[:, 0, 1] / det, -screen[:, 1, 0] / det
        grad = np.einsum("kij,kjl->kil", param, inv)  # d(u, v) / d(pixel)
        cover = np.zeros(sel.size)
        for axis, step, values in ((0, lines.u, lines.u_values), (1, lines.v, lines.v_values)):
            value = uv[sel, axis]
            off = _offset(value, step, values)
            speed = np.linalg.norm(grad[:, axis, :], axis=1)  # parameter per pixel
            with np.errstate(divide="ignore", invalid="ignore"):
                dist = np.where(ok & (speed > 0), off / speed, np.inf)
            cover = np.maximum(cover, np.clip(0.5 * lines.width + 0.5 - dist, 0.0, 1.0))
        coverage[sel] = np.nan_to_num(cover)
        rgb[sel] = lines.color
    return coverage, rgb
