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
from .bezier import project

#: Unit-cube corners and the 12 outward triangles of a box over them.
_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
_BOX_TRIANGLES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                           [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]],
                          dtype=np.int32)
assert len(_BOX_TRIANGLES) == TRIANGLES_PER_BOX


@dataclass
class SubPatches:
    """The flat sub-patches of all pieces, grouped by net shape (the compiled loops want one
    shape per array). Sub-patch g of the scene (pieces in order, each depth-first) is
    ``nets[k][i]`` where ``position[k][i] == g``."""

    nets: list[np.ndarray]  # per shape: (S_k, m + 1, n + 1, 4) homogeneous control points
    domains: list[np.ndarray]  # per shape: (S_k, 4) (s0, s1, t0, t1) in the piece's [0, 1]^2
    owners: list[np.ndarray]  # per shape: (S_k,) the piece's index
    positions: list[np.ndarray]  # per shape: (S_k,) the sub-patch's index in scene order
    count: int = 0

    def in_order(self, per_group: list[np.ndarray]) -> np.ndarray:
        """Rows given per group (like ``domains``) gathered into scene order."""
        if not per_group:
            return np.zeros((0,))
        out = np.empty((self.count,) + per_group[0].shape[1:], dtype=per_group[0].dtype)
        for rows, pos in zip(per_group, self.positions):
            out[pos] = rows
        return out


def refine_all(cps: list[np.ndarray]) -> SubPatches:
    """Flat sub-patches of every piece (in piece order and, within a piece, depth-first).

    A sub-patch is split at the middle until its flatness (the largest distance of a
    projected control point from the bilinear patch of its corners, over the net's diagonal)
    is at most ``PATCH_FLATNESS`` (or ``PATCH_MAX_REFINE`` levels), across the direction in
    which its net bends more (both when they are within a factor 2): compiled, net by net
    (patches/build_kernels.py), one call per net shape."""
    from .build_kernels import refine_stack  # (compiled: not loaded with the parser)

    by_shape: dict[tuple, list[int]] = {}
    for i, cp in enumerate(cps):
        by_shape.setdefault(cp.shape, []).append(i)
    nets, domains, owners = [], [], []
    for shape, idx in by_shape.items():
        m, n = shape[0] - 1, shape[1] - 1
        arr = np.empty((len(idx),) + shape)
        for k, i in enumerate(idx):
            arr[k] = cps[i]
        sub, dom, own = refine_stack(arr, np.linspace(0, 1, m + 1), np.linspace(0, 1, n + 1),
                                     config.PATCH_FLATNESS, config.PATCH_MAX_REFINE)
        nets.append(sub)
        domains.append(dom)
        owners.append(np.asarray(idx, dtype=np.int64)[own])
    # scene order: by piece, and within a piece (one shape) in the order refined
    order = np.argsort(np.concatenate(owners) if owners else np.zeros(0, np.int64),
                       kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    positions, first = [], 0
    for own in owners:
        positions.append(rank[first:first + len(own)])
        first += len(own)
    return SubPatches(nets, domains, owners, positions, len(order))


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


def hull_mesh(subs: SubPatches) -> HullMesh:
    """Boxes for the sub-patches, translated and scaled to [-1, 1]^3 before the float32 cast,
    and for each box the boxes that overlap it (the walk checks those at each hull hit: two
    overlapping boxes can have faces within the re-cast offset of each other, e.g. the flat
    bottom of the teapot, and Embree reports only one of two coincident faces)."""
    projected = [project(c).reshape(len(c), -1, 3) for c in subs.nets]
    lo = np.min([p.min(axis=(0, 1)) for p in projected if len(p)], axis=0)
    hi = np.max([p.max(axis=(0, 1)) for p in projected if len(p)], axis=0)
    centre = 0.5 * (lo + hi)
    scale = max(float(np.max(hi - lo)) / 2, 1e-300)
    pad = config.PATCH_HULL_PAD * scale
    count = subs.count
    frames = np.empty((count, 15))
    for p, pos in zip(projected, subs.positions):  # batched: one SVD call per degree
        if not len(p):
            continue
        mean = p.mean(axis=1, keepdims=True)
        centred = p - mean
        # (K, 3, 3), rows the axes; the thin SVD (no 16 x 16 U) gives the same V bit for bit,
        # tried on 220,000 nets of 4 to 64 points, planar, collinear and tied ones included
        _, _, axes = np.linalg.svd(centred, full_matrices=False)
        local = np.einsum("kpj,kaj->kpa", centred, axes)
        lo = local.min(axis=1) - pad
        hi = local.max(axis=1) + pad
        mid = 0.5 * (lo + hi)
        frames[pos, 0:3] = mean[:, 0] + np.einsum("ka,kaj->kj", mid, axes)
        frames[pos, 3:12] = axes.reshape(len(pos), 9)
        frames[pos, 12:15] = 0.5 * (hi - lo)
    corners = (frames[:, None, 0:3] + np.einsum(
        "cka,kaj->kcj", (2 * _CORNERS - 1)[:, None, :] * frames[None, :, 12:15],
        frames[:, 3:12].reshape(-1, 3, 3)))
    verts = corners.reshape(-1, 3)
    tris = (_BOX_TRIANGLES[None, :, :] + 8 * np.arange(count)[:, None, None])
    start, nbrs = _overlaps(corners, 2 * config.PATCH_RECAST_OFFSET * scale)
    grid, keys, boxes = _point_grid(corners, pad)
    return HullMesh(((verts - centre) / scale).astype(np.float32),
                    tris.reshape(-1, 3).astype(np.int32), centre, scale, frames, start, nbrs,
                    grid, keys, boxes)


def _cell_size(lo: np.ndarray, hi: np.ndarray) -> float:
    """Cell size of a uniform grid of boxes [lo, hi]: twice the median box size, doubled
    while the boxes would make more than 16 grid entries each on average (a few faces much
    larger than the median, as on CAD parts, otherwise touch millions of cells). The pairs and
    point lookups found through the grid do not depend on it, only their cost does."""
    if not len(lo):
        return 1.0
    size = float(np.median(np.max(hi - lo, axis=1)))
    extent = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
    cell = max(2.0 * size, extent / 2.0 ** 20, 1e-300)  # keys stay within 21 bits per axis
    base = lo.min(axis=0)
    while cell < extent:
        # the cells each box touches, counted as box_cells counts them
        per_axis = ((hi - base) / cell).astype(np.int64) - ((lo - base) / cell).astype(np.int64)
        if np.prod(per_axis + 1.0, axis=1).sum() <= 16.0 * len(lo):
            break
        cell *= 2.0
    return cell


def _point_grid(corners: np.ndarray, grow: float):
    """A uniform grid of the boxes' bounds, cells twice the median box size: a ray that
    starts inside a box never meets that box's entry face, so the walk looks its start point
    up here (the exit face may lie beyond the best hit, where Embree no longer looks)."""
    from ..geometry.box_grid import box_cells  # (compiled: not loaded with the parser)

    lo = corners.min(axis=1) - grow
    hi = corners.max(axis=1) + grow
    cell = _cell_size(lo, hi)
    grid = np.array([*(lo.min(axis=0) if len(lo) else np.zeros(3)), cell])
    keys, boxes = box_cells(lo, hi, grid)
    return grid, keys, boxes


def _overlaps(corners: np.ndarray, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of boxes whose axis-aligned bounds (grown by ``grow``) overlap, as CSR lists
    (a uniform grid of twice the median box size, in Numba)."""
    from ..geometry.box_grid import overlap_pairs  # (compiled: not loaded with the parser)
    from .build_kernels import neighbour_lists

    lo = corners.min(axis=1) - grow
    hi = corners.max(axis=1) + grow
    a, b = overlap_pairs(lo, hi, _cell_size(lo, hi))
    return neighbour_lists(a, b, len(corners))
