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


def box_frame(cp: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, axes (3 x 3 rows), half extents) of an oriented box holding every projected
    control point, padded by ``pad``."""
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
    mid = 0.5 * (lo + hi)
    return centre + mid @ axes, axes, 0.5 * (hi - lo)


def box_corners(centre: np.ndarray, axes: np.ndarray, half: np.ndarray) -> np.ndarray:
    return centre + ((2 * _CORNERS - 1) * half) @ axes


@dataclass
class HullMesh:
    """Hull boxes of all sub-patches, in the normalized frame Embree sees (float32)."""

    vertices: np.ndarray  # float32 (8 B, 3): (world - centre) / scale
    triangles: np.ndarray  # int32 (12 B, 3); triangle // 12 is the sub-patch index
    centre: np.ndarray  # float64 (3,)
    scale: float
    frames: np.ndarray  # float64 (B, 15): world centre, 3 unit axes, 3 half extents
    neighbour_start: np.ndarray  # int64 (B + 1,): boxes overlapping box b (CSR) ...
    neighbours: np.ndarray  # int64 (E,)


def hull_mesh(sub_cps: list[np.ndarray]) -> HullMesh:
    """Boxes for the sub-patches, translated and scaled to [-1, 1]^3 before the float32 cast,
    and for each box the boxes that overlap it (the walk checks those at each hull hit: two
    overlapping boxes can have faces within the re-cast offset of each other, e.g. the flat
    bottom of the teapot, and Embree reports only one of two coincident faces)."""
    pts = np.concatenate([project(c).reshape(-1, 3) for c in sub_cps])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    scale = max(float(np.max(hi - lo)) / 2, 1e-300)
    pad = config.PATCH_HULL_PAD * scale
    verts = np.empty((8 * len(sub_cps), 3))
    frames = np.empty((len(sub_cps), 15))
    for b, c in enumerate(sub_cps):
        cen, axes, half = box_frame(c, pad)
        frames[b, 0:3], frames[b, 3:12], frames[b, 12:15] = cen, axes.reshape(-1), half
        verts[8 * b:8 * b + 8] = box_corners(cen, axes, half)
    tris = (_BOX_TRIANGLES[None, :, :] + 8 * np.arange(len(sub_cps))[:, None, None])
    start, nbrs = _overlaps(verts.reshape(-1, 8, 3), 2 * config.PATCH_RECAST_OFFSET * scale)
    return HullMesh(((verts - centre) / scale).astype(np.float32),
                    tris.reshape(-1, 3).astype(np.int32), centre, scale, frames, start, nbrs)


def _overlaps(corners: np.ndarray, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes whose axis-aligned bounds (grown by ``grow``) overlap, as CSR lists."""
    lo = corners.min(axis=1) - grow
    hi = corners.max(axis=1) + grow
    order = np.argsort(lo[:, 0], kind="stable")
    lo_s, hi_s = lo[order], hi[order]
    lists: list[list[int]] = [[] for _ in range(len(corners))]
    for k in range(len(order)):
        end = int(np.searchsorted(lo_s[:, 0], hi_s[k, 0], side="right"))
        cand = np.arange(k + 1, end)
        if not cand.size:
            continue
        ok = np.all((lo_s[cand, 1:] <= hi_s[k, 1:]) & (hi_s[cand, 1:] >= lo_s[k, 1:]), axis=1)
        a = int(order[k])
        for c in order[cand[ok]]:
            lists[a].append(int(c))
            lists[int(c)].append(a)
    start = np.zeros(len(corners) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(x) for x in lists])
    flat = np.array([c for x in lists for c in sorted(x)], dtype=np.int64)
    return start, flat
