"""The named records the kernels read, grouped by meaning, and their per-thread scratch.

A scene's arrays reach the kernels as one :class:`Scene` record of polynomials, surfaces,
lights, solid regions (None in scenes without them: the kernels then compile without the
region code, tracer/region.py) and the hierarchy; the patches as one :class:`Patches` record.
Numba compiles NamedTuples as plain tuples (no cost per access), so a kernel reads
``geo.polys.coefs[k]``, never a position.

This module is part of the kernel-source hash (jit.py): kernels compile the field order in,
and a swap of two same-typed fields must start a fresh cache, not load stale machine code.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from ..geometry.implicit import new_compose_scratch, new_power_scratch
from ..solvers.certify import new_certify_scratch
from ..solvers.sturm import new_scratch

_MAXD = config.PATCH_MAX_DEGREE + 1
_MAX_DEPTH = config.MAX_SUBDIVISION_DEPTH


class Polys(NamedTuple):
    """The traced polynomials (irreducible factors): terms in rows start[p]:start[p + 1]."""

    start: np.ndarray  # int64 (NP + 1,)
    exps: np.ndarray  # int64 (T, 3)
    coefs: np.ndarray  # float64 (T,)
    abs_coefs: np.ndarray  # float64 (T,): |coefs| (error bounds of the composition)
    abs_by_degree: np.ndarray  # float64 (NP, D + 1): sum |c| by total degree (roots.py)
    degree: np.ndarray  # int64 (NP,)
    mult: np.ndarray  # int64 (NP,): multiplicity in its surface (0: a cap, a condition factor)
    surface: np.ndarray  # int64 (NP,)
    color: np.ndarray  # float64 (NP, COLOR_WIDTH): front and back colour
    bound_when: np.ndarray  # float64 (NP,): when to cut a ray to its root bound (roots.py)
    bound_centre: np.ndarray  # float64 (NP, 3): the centre the bound is taken from
    axis_scale: np.ndarray  # float64 (NP, 3): powers of two the variables are scaled by
    # (roots.axis_scales: coefs are then F's, F(S x) = f(x), and rays are traced as S o + t S d)
    dense4: np.ndarray  # float64 (NP, 36): degree <= 4 as all 35 monomials' coefficients and
    # the degree, else last entry -1 (geometry/implicit.py: dense4_table, compose_dense4)


class Surfaces(NamedTuple):
    """Per surface: its polys surf.poly_start[s]:poly_start[s + 1], clip, sign, material."""

    poly_start: np.ndarray  # int64 (NS + 1,)
    clip_kind: np.ndarray  # int64 (NS,): layout.CLIP_*
    clip: np.ndarray  # float64 (NS, CLIP_WIDTH)
    sign: np.ndarray  # float64 (NS,): which side is the front
    material: np.ndarray  # float64 (NS, MATERIAL_WIDTH)
    kind: np.ndarray  # int64 (NS,): layout.SURF_SURFACE, SURF_REGION or SURF_CUTOUT


class Lights(NamedTuple):
    kind: np.ndarray  # int64 (NL,): layout.L_*
    data: np.ndarray  # float64 (NL, LIGHT_WIDTH)


class Regions(NamedTuple):
    """Solid regions: each region surface's boolean tree in postfix and its leaves."""

    prog_start: np.ndarray  # int64 (NS + 1,)
    prog: np.ndarray  # int64 (N, 2): opcode (layout.R_*), leaf index
    leaf_start: np.ndarray  # int64 (NLeaf + 1,): each leaf's factors, local to its surface
    leaf_factor: np.ndarray  # int64
    leaf_want: np.ndarray  # float64 (NLeaf,): the product of factor signs that makes it true


class Hierarchy(NamedTuple):
    """The bounding-volume hierarchy over the clipped surfaces (geometry/bvh.py)."""

    lo: np.ndarray  # float64 (M, 3) node boxes
    hi: np.ndarray
    child: np.ndarray  # int64 (M,): first child of an inner node
    start: np.ndarray  # int64 (M,): a leaf's first item
    count: np.ndarray  # int64 (M,): a leaf's item count (0: inner node)
    items: np.ndarray  # int64: surface indices
    box_lo: np.ndarray  # float64 (NS, 3): each surface's clip box
    box_hi: np.ndarray
    unbounded: np.ndarray  # int64: surfaces without a clip (tested by every ray)


class Scene(NamedTuple):
    """Everything the algebraic kernels read of a scene."""

    polys: Polys
    surfaces: Surfaces
    lights: Lights
    regions: Regions | None
    hierarchy: Hierarchy
    far: np.ndarray  # float64 (1,): the camera's far, where an unbounded ray interval ends


class Patches(NamedTuple):
    """All patches of a scene (arrays.PatchArrays, which documents each field)."""

    sub_cp: np.ndarray
    sub_start: np.ndarray
    sub_deg: np.ndarray
    sub_piece: np.ndarray
    sub_dom: np.ndarray
    piece_kind: np.ndarray
    piece_domain: np.ndarray
    piece_surface: np.ndarray
    surf_loop_start: np.ndarray
    loop_seg_start: np.ndarray
    seg_cp_start: np.ndarray
    seg_cp: np.ndarray
    seg_edge: np.ndarray
    seg_sense: np.ndarray
    edge_seg_start: np.ndarray
    edge_cp_start: np.ndarray
    edge_cp: np.ndarray
    edge_box: np.ndarray
    edge_band: np.ndarray
    piece_patch: np.ndarray
    box_frame: np.ndarray
    box_nbr_start: np.ndarray
    box_nbr: np.ndarray
    sub_wide: np.ndarray
    grid: np.ndarray
    grid_keys: np.ndarray
    grid_boxes: np.ndarray
    trims: np.ndarray | None  # surf_loop_start, or None where no surface has a trim loop:
    # the kernels then compile without the trim code (patch_hit.trims_keep, patch_cells)


def patch_record(p) -> Patches:
    """The :class:`Patches` record of an arrays.PatchArrays."""
    trims = p.surf_loop_start if p.surf_loop_start[-1] > 0 else None
    return Patches(*(getattr(p, name) for name in Patches._fields[:-1]), trims)


class TraceScratch(NamedTuple):
    """Per-thread work arrays of the algebraic kernels."""

    g: np.ndarray  # the composed polynomial along the ray, and its y, z partial work
    gy: np.ndarray
    gz: np.ndarray
    seq: np.ndarray  # the Sturm sequence (solvers/sturm.py)
    degs: np.ndarray
    o: np.ndarray  # the ray origin and direction as 3-vectors (clip, composition)
    d: np.ndarray
    point: np.ndarray  # a 3-vector: a hit point (normals, regions)
    stack: np.ndarray  # bisection stack of intervals, and their depths
    depth: np.ndarray
    piece_roots: np.ndarray  # the roots of one piece of the ray
    region_events: np.ndarray  # a region's roots by factor (tracer/region.py)
    factor_signs: np.ndarray  # own-segment signs
    factor_start: np.ndarray  # and cursors
    factor_cursor: np.ndarray
    tree_stack: np.ndarray  # the boolean stack
    powers: np.ndarray  # power tables (polish, normals)
    cand_surface: np.ndarray  # the ray's candidate surfaces, their entry distances, BVH stack
    cand_t: np.ndarray
    bvh_stack: np.ndarray
    error_bound: np.ndarray  # a doubtful piece's error bounds, |o|, |d| (solvers/certify.py)
    abs_o: np.ndarray
    abs_d: np.ndarray
    cert_rows: np.ndarray  # the certifier's stack
    cert_info: np.ndarray
    bernstein: np.ndarray  # Bernstein coefficients of a piece's halves (sturm.bernstein_split)


@njit(cache=True)
def new_trace_scratch():
    """A fresh :class:`TraceScratch`."""
    g, gy, gz = new_compose_scratch()
    seq, degs = new_scratch()
    rows, info = new_certify_scratch()
    roots, factors, leaves = (config.MAX_REGION_ROOTS, config.MAX_REGION_FACTORS,
                              config.MAX_REGION_LEAVES)
    return TraceScratch(
        g, gy, gz, seq, degs, np.zeros(3), np.zeros(3), np.zeros(3),
        np.zeros((_MAX_DEPTH + 2, 2)), np.zeros(_MAX_DEPTH + 2, dtype=np.int64),
        np.zeros(config.MAX_DEGREE + 1), np.zeros(roots), np.zeros(roots + factors),
        np.zeros(factors + 1, dtype=np.int64), np.zeros(factors, dtype=np.int64),
        np.zeros(leaves, dtype=np.int64), new_power_scratch(),
        np.zeros(config.MAX_SURFACES, dtype=np.int64), np.zeros(config.MAX_SURFACES),
        np.zeros(128, dtype=np.int64), np.zeros(config.MAX_DEGREE + 2), np.zeros(3),
        np.zeros(3), rows, info,
        np.zeros((2 * config.BERNSTEIN_SPLIT_DEPTH + 1, config.MAX_DEGREE + 2)))


class PatchScratch(NamedTuple):
    """Per-thread work arrays of the patch kernels."""

    basis: np.ndarray  # Bernstein values and derivatives, 3 x 2 rows
    trim: np.ndarray  # trim curve bisection work (tracer/patch_trims.py)
    ray: np.ndarray  # the ray as two planes (n1, c1, n2, c2)
    point: np.ndarray  # a point with its derivatives, (6, 4) homogeneous


@njit(cache=True)
def new_patch_scratch():
    """A fresh :class:`PatchScratch`."""
    return PatchScratch(np.zeros((6, _MAXD)), np.zeros((2 * 64 + 4, 2, _MAXD)), np.zeros(8),
                        np.zeros((6, 4)))


class CellScratch(NamedTuple):
    """Work arrays of the certified cell search (tracer/patch_cells.py)."""

    stack: np.ndarray  # cells: (a0, a1, b0, b1, depth, t estimate that orders the search)
    nets: np.ndarray  # three nets: two work, one result
    proj: np.ndarray  # the projected net (f1, f2, t w, w)
    trim_pieces: np.ndarray  # halved trim or edge segments (patch_trims.py)


@njit(cache=True)
def new_cell_scratch():
    """A fresh :class:`CellScratch`."""
    depth = config.PATCH_CELL_DEPTH
    return CellScratch(np.zeros((4 * depth + 8, 6)), np.zeros((3, _MAXD, _MAXD, 4)),
                       np.zeros((4, _MAXD * _MAXD)), np.zeros((48, _MAXD, 4)))
