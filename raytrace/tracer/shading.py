"""Shading, written once: the side a hit is seen from, and ambient + Lambert + Blinn-Phong per
light. The fused per-pixel kernel (kernels.shade) inlines these per ray; the wavefront of
scenes with patches (tracer/wavefront.py) runs them over batches in two passes around its
batched shadow rays. Both paths do the same arithmetic, so an algebraic scene rendered
through either gives the same bytes (tests/test_shading.py).
"""

from __future__ import annotations

import math

from numba import njit

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from ..layout import (
    K_BACK,
    K_FRONT,
    L_AMBIENT,
    L_POINT,
    M_AMBIENT,
    M_DIFFUSE,
    M_FRONT,
    M_SHININESS,
    M_SPECULAR,
)


@njit(cache=True, inline='always')
def power(x, e):
    """x ** e for x in (0, 1]: by squaring when e is a small whole number (shininess usually
    is; libm's pow was 3% of a render), else pow."""
    if e == int(e) and 0.0 <= e <= 1024.0:
        n = int(e)
        result = 1.0
        while n > 0:
            if n & 1:
                result *= x
            x *= x
            n >>= 1
        return result
    return x ** e


@njit(cache=True, inline='always')
def seen_side(nx, ny, nz, dx, dy, dz, front_sign):
    """(facing, colour row offset): whether the eye is on the side the normal points to, and
    which colour (K_FRONT or K_BACK) the side it sees wears (material M_FRONT > 0: the side
    the normal points to is the front)."""
    facing = nx * dx + ny * dy + nz * dz < 0.0
    front = facing if front_sign > 0.0 else not facing
    return facing, K_FRONT if front else K_BACK


@njit(cache=True, inline='always')
def light_vector(kind, ld, px, py, pz, far):
    """(lx, ly, lz, dist): unit direction from the point to a point or directional light and
    how far a shadow ray must go; dist = 0 for a point light at the point itself (no light)."""
    if kind == L_POINT:
        lx, ly, lz = ld[0] - px, ld[1] - py, ld[2] - pz
        dist = math.sqrt(lx * lx + ly * ly + lz * lz)
        if dist == 0.0:
            return 0.0, 0.0, 0.0, 0.0
        return lx / dist, ly / dist, lz / dist, dist
    return -ld[0], -ld[1], -ld[2], far


@njit(cache=True, inline='always')
def ambient_term(m, cr, cg, cb, ld):
    """An ambient light's share of the colour (cr, cg, cb)."""
    return m[M_AMBIENT] * cr * ld[3], m[M_AMBIENT] * cg * ld[4], m[M_AMBIENT] * cb * ld[5]


@njit(cache=True, inline='always')
def lit_term(m, cr, cg, cb, nx, ny, nz, dx, dy, dz, lx, ly, lz, ndl, ld):
    """Lambert + Blinn-Phong of a light that reaches the point (n . l = ndl > 0; n is the
    normal of the side the eye sees, d the view ray)."""
    hx, hy, hz = lx - dx, ly - dy, lz - dz
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    spec = 0.0
    if hn > 0.0:
        ndh = (nx * hx + ny * hy + nz * hz) / hn
        if ndh > 0.0:
            spec = m[M_SPECULAR] * power(ndh, m[M_SHININESS])
    kd = m[M_DIFFUSE] * ndl
    return (kd * cr + spec) * ld[3], (kd * cg + spec) * ld[4], (kd * cb + spec) * ld[5]


# -- batches (the wavefront): one pass before the shadow rays, one after ------------------

@njit(cache=True)
def seen_sides(normal, directions, material, colors, shading_normal, base_color):
    """Per hit: the normal of the side the eye sees, and the colour that side wears."""
    for i in range(normal.shape[0]):
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        dx, dy, dz = directions[i, 0], directions[i, 1], directions[i, 2]
        facing, base = seen_side(nx, ny, nz, dx, dy, dz, material[i, M_FRONT])
        if not facing:
            nx, ny, nz = -nx, -ny, -nz
        shading_normal[i, 0], shading_normal[i, 1], shading_normal[i, 2] = nx, ny, nz
        for k in range(3):
            base_color[i, k] = colors[i, base + k]


@njit(cache=True)
def light_rays(kind, ld, points, shading_normal, far, shadow_offset, lvec, dist, ndl, lit,
               shadow_origin):
    """One point or directional light over a batch: its direction and distance, n . l, and
    whether it can light the point (lit, before shadows); shadow rays start a little off the
    surface on the side the eye sees."""
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        nx, ny, nz = shading_normal[i, 0], shading_normal[i, 1], shading_normal[i, 2]
        lx, ly, lz, di = light_vector(kind, ld, px, py, pz, far)
        lvec[i, 0], lvec[i, 1], lvec[i, 2] = lx, ly, lz
        dist[i] = di
        ndl[i] = nx * lx + ny * ly + nz * lz
        lit[i] = di > 0.0 and ndl[i] > 0.0
        shadow_origin[i, 0] = px + shadow_offset * nx
        shadow_origin[i, 1] = py + shadow_offset * ny
        shadow_origin[i, 2] = pz + shadow_offset * nz


@njit(cache=True)
def add_light(kind, ld, material, base_color, shading_normal, directions, lvec, ndl, lit, rgb):
    """Adds one light's share to rgb: ambient everywhere, or Lambert + Blinn-Phong where
    ``lit`` (after the shadow rays)."""
    for i in range(rgb.shape[0]):
        m = material[i]
        cr, cg, cb = base_color[i, 0], base_color[i, 1], base_color[i, 2]
        if kind == L_AMBIENT:
            r, g, b = ambient_term(m, cr, cg, cb, ld)
        elif lit[i]:
            r, g, b = lit_term(m, cr, cg, cb, shading_normal[i, 0], shading_normal[i, 1],
                               shading_normal[i, 2], directions[i, 0], directions[i, 1],
                               directions[i, 2], lvec[i, 0], lvec[i, 1], lvec[i, 2], ndl[i], ld)
        else:
            continue
        rgb[i, 0] += r
        rgb[i, 1] += g
        rgb[i, 2] += b
