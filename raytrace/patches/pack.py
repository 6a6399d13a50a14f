"""Bezier pieces and trim loops -> :class:`raytrace.arrays.PatchArrays` (refined, boxed)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import config
from ..arrays import PatchArrays
from .hull import SubPatches, hull_mesh, refine_all

AFFINE, TRIANGLE = 0, 1
#: a triangle whose labels were rotated before its tensor form was made (patches/triangular.py:
#: collapse_corner), so that its collapsed corner is not a degenerate one
TRIANGLE_ROTATED = (TRIANGLE, 2, 3)


@dataclass
class Piece:
    """One rational Bezier piece of a patch surface, over the user's [u0, u1] x [v0, v1]."""

    cp: np.ndarray  # (m + 1, n + 1, 4) homogeneous control points
    domain: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)
    kind: int = AFFINE
    patch: int = 0  # user-visible patch number (id.patch)


def extent(pieces: list[Piece]) -> float:
    """Largest extent of the pieces' control points, or their distance from the origin (for
    the scene's scale)."""
    by_shape: dict[tuple, list[np.ndarray]] = {}
    for p in pieces:
        by_shape.setdefault(p.cp.shape, []).append(p.cp)
    pts = np.concatenate([(c[..., :3] / c[..., 3:]).reshape(-1, 3)
                          for c in (np.stack(nets) for nets in by_shape.values())])
    return float(max(np.ptp(pts, axis=0).max(), np.abs(pts).max(), math.ulp(1.0)))


@dataclass(frozen=True, eq=False)
class SharedEdge:
    """A 3-D edge two faces share (a CAD B-rep's), which decides hits near it instead of the
    faces' own trims (tracer/patch_trims.py: edge_keeps). One object for both faces."""

    segments: tuple  # homogeneous (x w, y w, z w, w) rational Bezier segments, (deg + 1, 4)
    band: float  # hits this close to the curve are decided by it (16 x its tolerance)
    seam: bool = False  # a face's seam: the face lies on both sides, hits near it are kept


@dataclass(frozen=True)
class EdgeRef:
    """A trim segment's shared edge: the edge, and +1 or -1 where the face lies to the left
    of the curve's direction (in space, seen from S_u x S_v) or to its right."""

    edge: SharedEdge
    sense: float


@dataclass
class PatchSurface:
    """Everything the packer needs about one patch surface of the scene."""

    pieces: list[Piece]
    loops: list[list[np.ndarray]] = field(default_factory=list)  # trim loops: (deg+1, 3) segs
    edges: list = field(default_factory=list)  # per loop, per segment an EdgeRef or None
    material: np.ndarray = None
    color: np.ndarray = None
    shading: int = 0
    index: int = 0  # the surface's index in the scene
    section: object = None  # SectionArrays of a section plane
    isolines: object = None  # IsolineArrays of a surface with isolines drawn


def widened(nets: np.ndarray, margin: float = config.PATCH_CELL_WIDEN) -> np.ndarray:
    """Each net of a stack (K, m + 1, n + 1, 4) reparameterized to [-margin, 1 + margin]^2
    (de Casteljau extrapolates): the widened root cell of the certified cell search
    (tracer/patch_cells.py), once per scene."""
    from .build_kernels import widen_stack  # (compiled: not loaded with the parser)

    return widen_stack(np.ascontiguousarray(nets, dtype=np.float64), margin)


def _flat_rows(subs: SubPatches, start: np.ndarray, per_group: list[np.ndarray]) -> np.ndarray:
    """Nets given per shape group, as the (K, 4) rows of sub_cp (row-major per sub-patch, in
    scene order, sub-patch g at rows start[g]:start[g + 1])."""
    from .build_kernels import scatter_rows  # (compiled: not loaded with the parser)

    out = np.empty((int(start[-1]), 4))
    for nets, pos in zip(per_group, subs.positions):
        scatter_rows(out, start, pos, nets)
    return out


def pack(surfaces: list[PatchSurface], scene_scale: float) -> PatchArrays:
    """Refine every piece, box the sub-patches and flatten everything into arrays."""
    piece_kind, piece_domain, piece_surface, piece_patch = [], [], [], []
    surf_loop_start, loop_seg_start, seg_cp_start, seg_cp = [0], [0], [0], []
    edges = _EdgeTable()
    all_pieces = [piece for surface in surfaces for piece in surface.pieces]
    subs = refine_all([piece.cp for piece in all_pieces])
    for si, surface in enumerate(surfaces):
        for piece in surface.pieces:
            piece_kind.append(piece.kind)
            piece_domain.append(piece.domain)
            piece_surface.append(si)
            piece_patch.append(piece.patch)
        for k, loop in enumerate(surface.loops):
            refs = surface.edges[k] if surface.edges else [None] * len(loop)
            for seg, ref in zip(loop, refs):
                seg_cp.append(np.asarray(seg, dtype=np.float64))
                seg_cp_start.append(seg_cp_start[-1] + seg.shape[0])
                edges.add(ref)
            loop_seg_start.append(len(seg_cp_start) - 1)
        surf_loop_start.append(len(loop_seg_start) - 1)
    i64 = np.int64
    sub_deg = subs.in_order([np.tile(np.asarray(n.shape[1:3], dtype=i64) - 1, (len(n), 1))
                             for n in subs.nets]).reshape(-1, 2)
    sub_start = np.zeros(subs.count + 1, dtype=i64)
    np.cumsum((sub_deg[:, 0] + 1) * (sub_deg[:, 1] + 1), out=sub_start[1:])
    mesh = hull_mesh(subs)
    arrays = PatchArrays(
        sub_cp=_flat_rows(subs, sub_start, subs.nets),
        sub_start=sub_start,
        sub_deg=sub_deg,
        sub_piece=subs.in_order(subs.owners).astype(i64),
        sub_dom=subs.in_order(subs.domains).astype(np.float64).reshape(-1, 4),
        piece_kind=np.asarray(piece_kind, dtype=i64),
        piece_domain=np.asarray(piece_domain, dtype=np.float64).reshape(-1, 4),
        piece_surface=np.asarray(piece_surface, dtype=i64),
        piece_patch=np.asarray(piece_patch, dtype=i64),
        surf_loop_start=np.asarray(surf_loop_start, dtype=i64),
        loop_seg_start=np.asarray(loop_seg_start, dtype=i64),
        seg_cp_start=np.asarray(seg_cp_start, dtype=i64),
        seg_cp=np.concatenate(seg_cp) if seg_cp else np.zeros((0, 3)),
        **edges.arrays(),
        hull_vertices=mesh.vertices, hull_triangles=mesh.triangles,
        hull_centre=mesh.centre, hull_scale=mesh.scale, scene_scale=float(scene_scale),
        box_frame=mesh.frames, box_nbr_start=mesh.neighbour_start, box_nbr=mesh.neighbours,
        grid=mesh.grid, grid_keys=mesh.grid_keys, grid_boxes=mesh.grid_boxes,
        sub_wide=_flat_rows(subs, sub_start, [widened(n) for n in subs.nets]),
        surf_material=np.asarray([s.material for s in surfaces], dtype=np.float64),
        surf_color=np.asarray([s.color for s in surfaces], dtype=np.float64),
        surf_shading=np.asarray([s.shading for s in surfaces], dtype=i64),
        surf_index=np.asarray([s.index for s in surfaces], dtype=i64),
        sections={i: s.section for i, s in enumerate(surfaces) if s.section is not None},
        isolines={i: s.isolines for i, s in enumerate(surfaces) if s.isolines is not None},
    )
    return arrays


class _EdgeTable:
    """The shared edges of the trim segments, each listed once (by identity), as arrays."""

    def __init__(self) -> None:
        self.index: dict[int, int] = {}
        self.edges: list[SharedEdge] = []
        self.seg_edge: list[int] = []
        self.seg_sense: list[float] = []

    def add(self, ref: EdgeRef | None) -> None:
        if ref is None:
            self.seg_edge.append(-1)
            self.seg_sense.append(0.0)
            return
        k = self.index.get(id(ref.edge))
        if k is None:
            k = self.index[id(ref.edge)] = len(self.edges)
            self.edges.append(ref.edge)
        self.seg_edge.append(k)
        self.seg_sense.append(0.0 if ref.edge.seam else float(ref.sense))

    def arrays(self) -> dict:
        seg_start, cp_start, cps, boxes = [0], [0], [], []
        for e in self.edges:
            for seg in e.segments:
                seg = np.asarray(seg, dtype=np.float64)
                cps.append(seg)
                cp_start.append(cp_start[-1] + len(seg))
                pts = seg[:, :3] / seg[:, 3:]
                boxes.append(np.concatenate([pts.min(axis=0), pts.max(axis=0)]))
            seg_start.append(len(cp_start) - 1)
        i64 = np.int64
        return dict(seg_edge=np.asarray(self.seg_edge, dtype=i64),
                    seg_sense=np.asarray(self.seg_sense, dtype=np.float64),
                    edge_seg_start=np.asarray(seg_start, dtype=i64),
                    edge_cp_start=np.asarray(cp_start, dtype=i64),
                    edge_cp=np.concatenate(cps) if cps else np.zeros((0, 4)),
                    edge_box=np.asarray(boxes, dtype=np.float64).reshape(-1, 6),
                    edge_band=np.asarray([e.band for e in self.edges], dtype=np.float64))
