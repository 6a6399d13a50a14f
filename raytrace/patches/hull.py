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
from ..layout import TRIANGLES_PER_BOX
from .bezier import project, split

#: Unit-cube corners and the 12 outward triangles of a box over them.
_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
_BOX_TRIANGLES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                           [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]],
                          dtype=np.int32)
assert len(_BOX_TRIANGLES) == TRIANGLES_PER_BOX


def refine_all(cps: list[np.ndarray]) -> list[tuple[int, tuple, np.ndarray]]:
    """Flat sub-patches of every piece: [(piece index, (s0, s1, t0, t1) in the piece's
    [0, 1]^2, control points)], in piece order and, within a piece, depth-first.

    A sub-patch is split at the middle until its :func:`flatness` is at most
    ``PATCH_FLATNESS`` (or ``PATCH_MAX_REFINE`` levels), across the direction in which its net
    bends more (both when they are within a factor 2). Vectorized over pieces of one degree."""
    by_shape: dict[tuple, list[int]] = {}
    for i, cp in enumerate(cps):
        by_shape.setdefault(cp.shape, []).append(i)
    results: dict[int, list] = {i: [] for i in range(len(cps))}
    for shape, idx in by_shape.items():
        m, n = shape[0] - 1, shape[1] - 1
        arr = np.stack([np.asarray(cps[i], dtype=np.float64) for i in idx])
        dom = np.tile([0.0, 1.0, 0.0, 1.0], (len(idx), 1))
        owner = np.asarray(idx)
        # a key per sub-patch (the split choices, 0 = lower half) that sorts like refine's
        # depth-first order: leaves are never prefixes of each other
        key: list[tuple] = [()] * len(idx)
        for depth in range(config.PATCH_MAX_REFINE + 1):
            p = project(arr)
            flat = flatness(p, m, n)
            done = flat <= config.PATCH_FLATNESS
            if depth == config.PATCH_MAX_REFINE:
                done[:] = True
            for k in np.flatnonzero(done):
                results[int(owner[k])].append((key[k], tuple(dom[k]), arr[k]))
            keep = ~done
            if not keep.any():
                break
            arr, dom, owner, p = arr[keep], dom[keep], owner[keep], p[keep]
            key = [key[k] for k in np.flatnonzero(keep)]
            bend_u = (np.max(np.linalg.norm(p[:, 2:] - 2 * p[:, 1:-1] + p[:, :-2], axis=-1),
                             axis=(1, 2)) if m > 1 else np.zeros(len(arr)))
            bend_v = (np.max(np.linalg.norm(p[:, :, 2:] - 2 * p[:, :, 1:-1] + p[:, :, :-2],
                                            axis=-1), axis=(1, 2)) if n > 1 else
                      np.zeros(len(arr)))
            su = (bend_u >= 0.5 * bend_v) | (n == 1)
            sv = (bend_v >= 0.5 * bend_u) | (m == 1)
            new_arr, new_dom, new_owner, new_key = [], [], [], []
            for mask_u, mask_v in ((True, True), (True, False), (False, True)):
                sel = np.flatnonzero((su == mask_u) & (sv == mask_v))
                if not sel.size:
                    continue
                pieces = [(arr[sel], dom[sel].copy(), [key[k] for k in sel])]
                for axis, go in ((1, mask_u), (2, mask_v)):
                    if not go:
                        continue
                    nxt = []
                    lo_col, hi_col = (0, 1) if axis == 1 else (2, 3)
                    for a, d, kk in pieces:
                        lo, hi = split(a, 0.5, axis)
                        mid = 0.5 * (d[:, lo_col] + d[:, hi_col])
                        dl, dh = d.copy(), d.copy()
                        dl[:, hi_col], dh[:, lo_col] = mid, mid
                        nxt += [(lo, dl, [x + (0,) for x in kk]), (hi, dh, [x + (1,) for x in kk])]
                    pieces = nxt
                for a, d, kk in pieces:
                    new_arr.append(a)
                    new_dom.append(d)
                    new_owner.append(owner[sel])
                    new_key += kk
            arr = np.concatenate(new_arr)
            dom = np.concatenate(new_dom)
            owner = np.concatenate(new_owner)
            key = new_key
    out = []
    for i in range(len(cps)):
        for _, d, c in sorted(results[i], key=lambda r: r[0]):
            out.append((i, d, c))
    return out


def flatness(p: np.ndarray, m: int, n: int) -> np.ndarray:
    """For a stack of projected nets (K, m + 1, n + 1, 3): the largest distance of a control
    point from the bilinear patch of the corners, relative to the net's diagonal (0 for a
    bilinear patch)."""
    s = np.linspace(0, 1, m + 1)[None, :, None, None]
    t = np.linspace(0, 1, n + 1)[None, None, :, None]
    c00, c10 = p[:, None, None, 0, 0], p[:, None, None, m, 0]
    c01, c11 = p[:, None, None, 0, n], p[:, None, None, m, n]
    bil = (1 - s) * (1 - t) * c00 + s * (1 - t) * c10 + (1 - s) * t * c01 + s * t * c11
    flatp = p.reshape(len(p), -1, 3)
    diag = np.linalg.norm(flatp.max(axis=1) - flatp.min(axis=1), axis=-1)
    dev = np.max(np.linalg.norm(p - bil, axis=-1), axis=(1, 2))
    return np.where(diag > 0, dev / np.where(diag > 0, diag, 1.0), 0.0)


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
    grid: np.ndarray  # float64 (4,): a uniform grid of the boxes (base, cell size) ...
    grid_keys: np.ndarray  # int64 (G,): sorted keys of the cells each box touches, and ...
    grid_boxes: np.ndarray  # int64 (G,): ... the box (which boxes hold a ray's start point)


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
    frames = np.empty((len(sub_cps), 15))
    by_shape: dict[tuple, list[int]] = {}
    for i, c in enumerate(sub_cps):
        by_shape.setdefault(c.shape, []).append(i)
    for idx in by_shape.values():  # batched: one SVD call per degree
        p = project(np.stack([sub_cps[i] for i in idx])).reshape(len(idx), -1, 3)
        mean = p.mean(axis=1, keepdims=True)
        centred = p - mean
        _, _, axes = np.linalg.svd(centred, full_matrices=True)  # (K, 3, 3) rows = axes
        local = np.einsum("kpj,kaj->kpa", centred, axes)
        lo = local.min(axis=1) - pad
        hi = local.max(axis=1) + pad
        mid = 0.5 * (lo + hi)
        frames[idx, 0:3] = mean[:, 0] + np.einsum("ka,kaj->kj", mid, axes)
        frames[idx, 3:12] = axes.reshape(len(idx), 9)
        frames[idx, 12:15] = 0.5 * (hi - lo)
    corners = (frames[:, None, 0:3] + np.einsum(
        "cka,kaj->kcj", (2 * _CORNERS - 1)[:, None, :] * frames[None, :, 12:15],
        frames[:, 3:12].reshape(-1, 3, 3)))
    verts = corners.reshape(-1, 3)
    tris = (_BOX_TRIANGLES[None, :, :] + 8 * np.arange(len(sub_cps))[:, None, None])
    start, nbrs = _overlaps(corners, 2 * config.PATCH_RECAST_OFFSET * scale)
    grid, keys, boxes = _point_grid(corners, pad)
    return HullMesh(((verts - centre) / scale).astype(np.float32),
                    tris.reshape(-1, 3).astype(np.int32), centre, scale, frames, start, nbrs,
                    grid, keys, boxes)


def _point_grid(corners: np.ndarray, grow: float):
    """A uniform grid of the boxes' bounds, cells twice the median box size: a ray that
    starts inside a box never meets that box's entry face, so the walk looks its start point
    up here (the exit face may lie beyond the best hit, where Embree no longer looks)."""
    from ..geometry.box_grid import box_cells  # (compiled: not loaded with the parser)

    lo = corners.min(axis=1) - grow
    hi = corners.max(axis=1) + grow
    size = float(np.median(np.max(hi - lo, axis=1))) if len(lo) else 1.0
    extent = float(np.max(hi.max(axis=0) - lo.min(axis=0))) if len(lo) else 1.0
    cell = max(2.0 * size, extent / 2.0 ** 20, 1e-300)
    grid = np.array([*(lo.min(axis=0) if len(lo) else np.zeros(3)), cell])
    keys, boxes = box_cells(lo, hi, grid)
    return grid, keys, boxes


def _overlaps(corners: np.ndarray, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes whose axis-aligned bounds (grown by ``grow``) overlap, as CSR lists
    (a uniform grid of twice the median box size, in Numba)."""
    from ..geometry.box_grid import overlap_pairs  # (compiled: not loaded with the parser)

    lo = corners.min(axis=1) - grow
    hi = corners.max(axis=1) + grow
    size = np.median(np.max(hi - lo, axis=1))
    extent = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
    cell = max(2.0 * size, extent / 2.0 ** 20, 1e-300)  # keys stay within 21 bits per axis
    a, b = overlap_pairs(lo, hi, cell)
    pairs = np.unique(np.stack([a, b], axis=1), axis=0) if len(a) else np.zeros((0, 2), int)
    a, b = pairs[:, 0], pairs[:, 1]
    first = np.concatenate([a, b])
    second = np.concatenate([b, a])
    sort = np.lexsort((second, first))
    first, second = first[sort], second[sort]
    start = np.zeros(len(corners) + 1, dtype=np.int64)
    np.add.at(start, first + 1, 1)
    return np.cumsum(start), second.astype(np.int64)
