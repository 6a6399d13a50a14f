"""Refinement of Bezier pieces into flat sub-patches and their conservative hull boxes.

Each piece is split by de Casteljau until its control net is nearly flat (every control point
within ``FLATNESS`` of the sub-patch's size from the bilinear patch through its corners); each
sub-patch gets an oriented box around its projected control points (principal axes of the net).
The patch lies inside the convex hull of its control points (positive weights), hence inside the
box: a ray that hits the surface enters the box first. Boxes are inflated by a few float32 steps
of the scene size so the float32 cast for Embree cannot open a gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import config
from .bezier import project, split

#: Unit-cube corners and the 12 outward triangles of a box over them.
_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
_BOX_TRIANGLES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                           [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]],
                          dtype=np.int32)
TRIANGLES_PER_BOX = 12


def flatness(cp: np.ndarray) -> float:
    """Largest distance of a control point from the bilinear patch of the corners, relative
    to the sub-patch's diagonal (0 for a bilinear patch)."""
    p = project(cp)
    m, n = p.shape[0] - 1, p.shape[1] - 1
    s = np.linspace(0, 1, m + 1)[:, None, None]
    t = np.linspace(0, 1, n + 1)[None, :, None]
    bil = ((1 - s) * (1 - t) * p[0, 0] + s * (1 - t) * p[m, 0] + (1 - s) * t * p[0, n]
           + s * t * p[m, n])
    size = np.ptp(p.reshape(-1, 3), axis=0)
    diag = float(np.linalg.norm(size))
    if diag == 0.0:
        return 0.0
    return float(np.max(np.linalg.norm(p - bil, axis=-1))) / diag


def _refine(cp, dom, depth, out):
    m, n = cp.shape[0] - 1, cp.shape[1] - 1
    if depth >= config.PATCH_MAX_REFINE or flatness(cp) <= config.PATCH_FLATNESS:
        out.append((dom, cp))
        return
    # split across the direction in which the net bends more (both when comparable)
    p = project(cp)
    bend_u = np.max(np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1)) if m > 1 else 0.0
    bend_v = np.max(np.linalg.norm(p[:, 2:] - 2 * p[:, 1:-1] + p[:, :-2], axis=-1)) \
        if n > 1 else 0.0
    su = bend_u >= 0.5 * bend_v or n == 1
    sv = bend_v >= 0.5 * bend_u or m == 1
    s0, s1, t0, t1 = dom
    parts = [(cp, dom)]
    if su:
        sm = 0.5 * (s0 + s1)
        new = []
        for c, (a0, a1, b0, b1) in parts:
            lo, hi = split(c, 0.5, 0)
            new += [(lo, (a0, sm, b0, b1)), (hi, (sm, a1, b0, b1))]
        parts = new
    if sv:
        new = []
        for c, (a0, a1, b0, b1) in parts:
            bm = 0.5 * (b0 + b1)
            lo, hi = split(c, 0.5, 1)
            new += [(lo, (a0, a1, b0, bm)), (hi, (a0, a1, bm, b1))]
        parts = new
    for c, d in parts:
        _refine(c, d, depth + 1, out)


def refine(cp: np.ndarray) -> list[tuple[tuple[float, float, float, float], np.ndarray]]:
    """Flat sub-patches of a piece: [((s0, s1, t0, t1) in the piece's [0,1]^2, control points)]."""
    out: list = []
    _refine(np.asarray(cp, dtype=np.float64), (0.0, 1.0, 0.0, 1.0), 0, out)
    return out


def box_corners(cp: np.ndarray, pad: float) -> np.ndarray:
    """The 8 corners of an oriented box holding every projected control point, padded."""
    pts = project(cp).reshape(-1, 3)
    centre = pts.mean(axis=0)
    centred = pts - centre
    try:
        _, _, axes = np.linalg.svd(centred, full_matrices=True)
    except np.linalg.LinAlgError:
        axes = np.eye(3)
    local = centred @ axes.T
    lo = local.min(axis=0) - pad
    hi = local.max(axis=0) + pad
    corners_local = lo + _CORNERS * (hi - lo)
    return centre + corners_local @ axes


@dataclass
class HullMesh:
    """Hull boxes of all sub-patches, in the normalized frame Embree sees (float32)."""

    vertices: np.ndarray  # float32 (8 B, 3): (world - centre) / scale
    triangles: np.ndarray  # int32 (12 B, 3); triangle // 12 is the sub-patch index
    centre: np.ndarray  # float64 (3,)
    scale: float


def hull_mesh(sub_cps: list[np.ndarray]) -> HullMesh:
    """Boxes for the sub-patches, translated and scaled to [-1, 1]^3 before the float32 cast."""
    pts = np.concatenate([project(c).reshape(-1, 3) for c in sub_cps])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    scale = max(float(np.max(hi - lo)) / 2, 1e-300)
    pad = config.PATCH_HULL_PAD * scale
    verts = np.empty((8 * len(sub_cps), 3))
    for b, c in enumerate(sub_cps):
        verts[8 * b:8 * b + 8] = box_corners(c, pad)
    tris = (_BOX_TRIANGLES[None, :, :] + 8 * np.arange(len(sub_cps))[:, None, None])
    return HullMesh(((verts - centre) / scale).astype(np.float32),
                    tris.reshape(-1, 3).astype(np.int32), centre, scale)
