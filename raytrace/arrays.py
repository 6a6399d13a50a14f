"""SceneArrays: the flat arrays a scene becomes, the only thing the render code reads.

Kept apart from scene/build.py so that the render loop and kernels never import the parser or
the algebra (data flows one way: parse -> build -> arrays -> kernels -> image).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SceneArrays:
    """Everything a render kernel needs, as contiguous arrays (see README: data flow)."""

    width: int
    height: int
    samples: int
    camera: np.ndarray  # float64[18]: origin, forward, right, up, tan_half, aspect, proj, ...
    background: np.ndarray  # float64[3]
    # traced polynomials (irreducible factors), terms in rows poly_start[p]:poly_start[p+1]
    poly_start: np.ndarray
    exps: np.ndarray
    coefs: np.ndarray
    poly_degree: np.ndarray
    poly_mult: np.ndarray
    poly_surface: np.ndarray
    # surfaces: their factors are polys surf_poly_start[s]:surf_poly_start[s+1]
    surf_poly_start: np.ndarray
    surf_clip_kind: np.ndarray
    surf_clip: np.ndarray
    surf_sign: np.ndarray
    surf_material: np.ndarray
    poly_color: np.ndarray  # front and back colour of each traced factor
    light_kind: np.ndarray
    light_data: np.ndarray  # vec (3), rgb * intensity (3), shadows (1)
    # solid regions (layout.SURF_REGION) and condition clips (SURF_CUTOUT): boolean tree per
    # surface in postfix, and its leaves
    surf_kind: np.ndarray  # int64 (NS,)
    region_prog_start: np.ndarray  # int64 (NS + 1,)
    region_prog: np.ndarray  # int64 (N, 2): opcode (layout.R_*), leaf index
    leaf_start: np.ndarray  # int64 (NL + 1,): each leaf's factors, local to its surface
    leaf_factor: np.ndarray  # int64
    leaf_want: np.ndarray  # float64 (NL,): the product of factor signs that makes it true
    # bounding-volume hierarchy over the clipped algebraic surfaces (geometry/bvh.py)
    bvh_lo: np.ndarray  # float64 (M, 3) node boxes
    bvh_hi: np.ndarray
    bvh_child: np.ndarray  # int64 (M,): first child of an inner node
    bvh_start: np.ndarray  # int64 (M,): a leaf's first item
    bvh_count: np.ndarray  # int64 (M,): a leaf's item count (0: inner node)
    bvh_items: np.ndarray  # int64: surface indices
    surf_box_lo: np.ndarray  # float64 (NS, 3): each surface's clip box (spheres: bounded)
    surf_box_hi: np.ndarray
    unbounded: np.ndarray  # int64: algebraic surfaces without a clip (tested by every ray)
    scale: float
    shadow_offset: float
    factorizations: list = field(default_factory=list)  # algebra.Factorization per surface
    # per surface: the traced factors of a clip's condition (layout.SURF_CUTOUT), or None
    conditions: list = field(default_factory=list)
    patches: PatchArrays | None = None  # the scene's parametric surfaces, if any
    # surface index -> the intersection curves drawn on it (tracer/intersections.py)
    curves: dict = field(default_factory=dict)

    @property
    def max_degree(self) -> int:
        return int(self.poly_degree.max()) if self.poly_degree.size else 0


@dataclass
class SectionArrays:
    """What colours a section: its function's distinct factors as term tables, colours."""

    factors: list  # [(exps int64 (T, 3), coefs float64 (T,))], normalized
    sign_exps: np.ndarray  # the whole function (its sign picks the colour)
    sign_coefs: np.ndarray
    positive: np.ndarray
    negative: np.ndarray
    line: np.ndarray
    width: float  # pixels


@dataclass
class CurveArrays:
    """An intersection curve drawn on a surface: the other surface's distinct factors as term
    tables (the distance to the nearest one's zero set is measured), width in pixels, colour."""

    factors: list  # [(exps int64 (T, 3), coefs float64 (T,))], normalized
    width: float
    color: np.ndarray


@dataclass
class IsolineArrays:
    """The isolines of a patch surface: u and v spacings (or the lines' sorted u and v
    values, for knot lines), width in pixels, colour."""

    u: float
    v: float
    width: float
    color: np.ndarray
    u_values: np.ndarray | None = None  # float64 (., ): the lines u = value, instead of u
    v_values: np.ndarray | None = None


@dataclass
class PatchArrays:
    """All patches of a scene as flat arrays: flat sub-patches (the unit the intersector and
    the hull boxes work on), the pieces they were cut from, trim loops, and the hull mesh."""

    sub_cp: np.ndarray  # float64 (K, 4): homogeneous control points, row-major per sub-patch
    sub_start: np.ndarray  # int64 (S + 1,)
    sub_deg: np.ndarray  # int64 (S, 2): degree (m, n)
    sub_piece: np.ndarray  # int64 (S,)
    sub_dom: np.ndarray  # float64 (S, 4): (s0, s1, t0, t1) inside the piece's [0, 1]^2
    piece_kind: np.ndarray  # int64 (P,): 0 affine parameter map, 1 triangle (collapsed
    # edge), 2 and 3 a triangle with its labels rotated (patches/triangular.py: collapse_corner)
    piece_domain: np.ndarray  # float64 (P, 4): the user's (u0, u1, v0, v1) of the piece
    piece_surface: np.ndarray  # int64 (P,): index among the scene's patch surfaces
    piece_patch: np.ndarray  # int64 (P,): patch number shown in id.patch
    surf_loop_start: np.ndarray  # int64 (NS + 1,): trim loops of each patch surface
    loop_seg_start: np.ndarray  # int64 (L + 1,)
    seg_cp_start: np.ndarray  # int64 (G + 1,)
    seg_cp: np.ndarray  # float64 (., 3): homogeneous (w u, w v, w) trim curve control points
    seg_edge: np.ndarray  # int64 (G,): the shared 3-D edge of each trim segment, or -1
    seg_sense: np.ndarray  # float64 (G,): +1 / -1 face left / right of the edge; 0 a seam
    edge_seg_start: np.ndarray  # int64 (NE + 1,): Bezier segments of each shared edge
    edge_cp_start: np.ndarray  # int64 (ES + 1,)
    edge_cp: np.ndarray  # float64 (., 4): homogeneous 3-D edge control points
    edge_box: np.ndarray  # float64 (ES, 6): each edge segment's control points' box
    edge_band: np.ndarray  # float64 (NE,): hits this near an edge are decided by it
    hull_vertices: np.ndarray  # float32 (8 S, 3), normalized frame
    hull_triangles: np.ndarray  # int32 (12 S, 3)
    hull_centre: np.ndarray  # float64 (3,)
    hull_scale: float
    box_frame: np.ndarray  # float64 (S, 15): world centre, axes (3 x 3), half extents
    box_nbr_start: np.ndarray  # int64 (S + 1,): boxes overlapping each box (CSR)
    box_nbr: np.ndarray  # int64 (E,)
    sub_wide: np.ndarray  # float64 like sub_cp: each net over [-1/16, 17/16]^2 (the root cell)
    grid: np.ndarray  # float64 (4,): base corner and cell size of a uniform grid of the boxes
    grid_keys: np.ndarray  # int64 (G,): sorted cell keys, with ...
    grid_boxes: np.ndarray  # int64 (G,): ... the box in each (the boxes holding a ray's start)
    scene_scale: float
    surf_material: np.ndarray  # float64 (NS, MATERIAL_WIDTH)
    surf_color: np.ndarray  # float64 (NS, COLOR_WIDTH)
    surf_shading: np.ndarray  # int64 (NS,): layout.SHADE_*
    surf_index: np.ndarray  # int64 (NS,): the surface's index in the scene (id.surface)
    sections: dict = field(default_factory=dict)  # patch surface -> SectionArrays
    isolines: dict = field(default_factory=dict)  # patch surface -> IsolineArrays

    @property
    def count(self) -> int:
        return int(self.sub_deg.shape[0])
