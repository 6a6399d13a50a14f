"""Evaluating patches: Bernstein bases, points with derivatives of a rational Bezier
sub-patch, the user's (u, v), normals (poles included) and curvature.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from .borrow import borrowed, keep_alive
from .records import new_patch_scratch

_MAXD = config.PATCH_MAX_DEGREE + 1
_NUDGE = config.PATCH_POLE_NUDGE
_CHUNKS = 64  # interleaved chunks of hits per call (load balance between threads)
_EDGE = 1e-12  # a crossing this far outside its piece (in the piece's parameters) is kept ...
_EDGE_CAP = config.PATCH_EDGE_CAP  # ... or up to this far, where rounding cannot tell
_EDGE_ROUND = 64 * 2.0 ** -52  # rounding allowance of f1, f2 at a point, relative (as in
# patch_hit.points_miss: the dot products of the ray planes with the point's coordinates)

PIECE_AFFINE, PIECE_TRIANGLE = 0, 1
PIECE_TRIANGLE_R1, PIECE_TRIANGLE_R2 = 2, 3  # labels rotated (patches/triangular.py)


@njit(cache=True, inline="always")
def _bernstein(n, t, out):
    """out[0..n] = B_i^n(t) (n >= 0); out is untouched past n."""
    out[0] = 1.0
    s = 1.0 - t
    for j in range(1, n + 1):
        saved = 0.0
        for k in range(j):
            tmp = out[k]
            out[k] = saved + s * tmp
            saved = t * tmp
        out[j] = saved


@njit(cache=True, inline="always")
def _basis(n, t, order, b, db, ddb):
    """Bernstein values, first and (order 2) second derivatives of degree n at t."""
    for i in range(n + 1):
        db[i] = 0.0
        ddb[i] = 0.0
    if order >= 2 and n >= 2:
        _bernstein(n - 2, t, b)
        for i in range(n - 1):
            c = n * (n - 1) * b[i]
            ddb[i] += c
            ddb[i + 1] -= 2.0 * c
            ddb[i + 2] += c
    if n >= 1:
        _bernstein(n - 1, t, b)
        for i in range(n):
            c = n * b[i]
            db[i] -= c
            db[i + 1] += c
    _bernstein(n, t, b)


@njit(cache=True)
def evaluate(cp, start, m, n, a, b, order, basis, out):
    """Homogeneous point and derivatives of the patch with control points cp[start:...].

    out rows: 0 H, 1 H_a, 2 H_b, and with order 2 also 3 H_aa, 4 H_ab, 5 H_bb.
    """
    if m == 3 and n == 3:  # bicubics: the same arithmetic with constant loop bounds
        _evaluate(cp, start, 3, 3, a, b, order, basis, out)
    else:
        _evaluate(cp, start, m, n, a, b, order, basis, out)


@njit(cache=True, inline="always")
def _evaluate(cp, start, m, n, a, b, order, basis, out):
    _basis(m, a, order, basis[0], basis[1], basis[2])
    _basis(n, b, order, basis[3], basis[4], basis[5])
    rows = 6 if order >= 2 else 3
    for r in range(rows):
        for k in range(4):
            out[r, k] = 0.0
    for i in range(m + 1):
        ua, uda, udda = basis[0, i], basis[1, i], basis[2, i]
        for j in range(n + 1):
            vb, vdb, vddb = basis[3, j], basis[4, j], basis[5, j]
            row = start + i * (n + 1) + j
            for k in range(4):
                c = cp[row, k]
                out[0, k] += ua * vb * c
                out[1, k] += uda * vb * c
                out[2, k] += ua * vdb * c
                if order >= 2:
                    out[3, k] += udda * vb * c
                    out[4, k] += uda * vdb * c
                    out[5, k] += ua * vddb * c


@njit(cache=True)
def piece_params(pgeo, sub, a, b):
    """Sub-patch parameters (a, b) -> the user's (u, v) of the patch it came from."""
    sub_piece, sub_dom = pgeo.sub_piece, pgeo.sub_dom
    piece_kind, piece_domain = pgeo.piece_kind, pgeo.piece_domain
    piece = sub_piece[sub]
    d = sub_dom[sub]
    s = d[0] + (d[1] - d[0]) * a
    t = d[2] + (d[3] - d[2]) * b
    kind = piece_kind[piece]
    if kind == PIECE_TRIANGLE:
        return s * (1.0 - t), s * t
    if kind == PIECE_TRIANGLE_R1:  # the tensor form's (u', v', w') are the user's (v, w, u)
        return 1.0 - s, s * (1.0 - t)
    if kind == PIECE_TRIANGLE_R2:  # ... the user's (w, u, v)
        return s * t, 1.0 - s
    pd = piece_domain[piece]
    return pd[0] + (pd[1] - pd[0]) * s, pd[2] + (pd[3] - pd[2]) * t


@njit(cache=True)
def _net_lengths(c, m, n):
    """Longest control polygon of the net along a and along b (in space)."""
    if m == 3 and n == 3:
        return _net_lengths_body(c, 3, 3)
    return _net_lengths_body(c, m, n)


@njit(cache=True, inline="always")
def _net_lengths_body(c, m, n):
    """The body of :func:`_net_lengths` (inlined, so constant degrees unroll its loops)."""
    stride = n + 1
    len_a = len_b = 0.0
    for j in range(n + 1):
        total = 0.0
        for i in range(m):
            p, q = c[i * stride + j], c[(i + 1) * stride + j]
            total += math.sqrt((p[0] / p[3] - q[0] / q[3]) ** 2 + (p[1] / p[3] - q[1] / q[3]) ** 2
                               + (p[2] / p[3] - q[2] / q[3]) ** 2)
        len_a = max(len_a, total)
    for i in range(m + 1):
        total = 0.0
        for j in range(n):
            p, q = c[i * stride + j], c[i * stride + j + 1]
            total += math.sqrt((p[0] / p[3] - q[0] / q[3]) ** 2 + (p[1] / p[3] - q[1] / q[3]) ** 2
                               + (p[2] / p[3] - q[2] / q[3]) ** 2)
        len_b = max(len_b, total)
    return len_a, len_b


@njit(cache=True)
def _speed_ratios(cp, start, m, n, point):
    """How fast the sub-patch moves in space at the point evaluated in ``point`` (rows H,
    H_a, H_b), along a and along b, relative to the longest control polygon of its net along
    each (both per unit of the sub-patch's parameter), each at most 1; 1 where undefined.
    Near a collapsed edge (a pole, a triangle's collapsed corner) the ratio along the edge
    goes to 0 with the distance from it."""
    w = point[0, 3]
    if not w > 0.0:
        return 1.0, 1.0
    sa = sb = 0.0
    for k in range(3):
        p = point[0, k] / w
        sa += ((point[1, k] - p * point[1, 3]) / w) ** 2
        sb += ((point[2, k] - p * point[2, 3]) / w) ** 2
    len_a, len_b = _net_lengths(cp[start:start + (m + 1) * (n + 1)], m, n)
    ra = math.sqrt(sa) / len_a if len_a > 0.0 else 1.0
    rb = math.sqrt(sb) / len_b if len_b > 0.0 else 1.0
    return (ra if ra < 1.0 else 1.0), (rb if rb < 1.0 else 1.0)


@njit(cache=True)
def in_piece(pgeo, sub, a, b, ray, basis, point):
    """Whether sub-patch parameters (a, b) of a crossing of the ray ``ray`` (its two planes,
    patch_hit.ray_planes) fall inside the piece the sub-patch belongs to, up to what double
    precision can tell: 1e-12 of the piece's range, or, where more, the distance the rounding
    of the plane conditions f1, f2 at the point can move the solved crossing (|J^-1| times
    their rounding allowance, J the Jacobian of (f1, f2) in (a, b): the allowance of the
    Krawczyk test, tracer/patch_cells.py), at most config.PATCH_EDGE_CAP of the piece's size
    in space. On a small piece far from the origin 1e-12 of its range is below the rounding
    of a coordinate, and a ray aimed at the edge two pieces share passed between them (both
    rejected their crossing).

    The cap is a distance in space: the overshoot in a parameter, times how fast the surface
    moves along it there relative to its net (:func:`_speed_ratios`, at most 1). Near a
    collapsed edge (a pole of a sphere, the collapsed corner of a triangle traced in tensor
    form) the parameter along the edge moves the point by almost nothing, so rounding moves
    the solved crossing far in it (10^-5 of the range, 5e-6 of the size from a triangle's
    corner 600 units out) while it stays 10^-11 of the size from the edge in space: capped in
    the parameter, a ray through a shared edge there passed between the pieces.
    ``point`` is overwritten (point and derivatives at (a, b))."""
    d = pgeo.sub_dom[sub]
    ws, wt = d[1] - d[0], d[3] - d[2]
    s = d[0] + ws * a
    t = d[2] + wt * b
    over_s = max(-s, s - 1.0, 0.0)
    over_t = max(-t, t - 1.0, 0.0)
    if over_s <= _EDGE and over_t <= _EDGE:
        return True
    if not (over_s <= 1.0 and over_t <= 1.0):
        return False
    m, n = pgeo.sub_deg[sub, 0], pgeo.sub_deg[sub, 1]
    start = pgeo.sub_start[sub]
    evaluate(pgeo.sub_cp, start, m, n, a, b, np.int64(1), basis, point)
    x, y, z, w = point[0, 0], point[0, 1], point[0, 2], point[0, 3]
    e = _EDGE_ROUND * (abs(x) + abs(y) + abs(z) + (abs(ray[3]) + abs(ray[7])) * abs(w))
    ha, hb = point[1], point[2]  # the Jacobian of (f1, f2) in (a, b)
    j11 = ray[0] * ha[0] + ray[1] * ha[1] + ray[2] * ha[2] - ray[3] * ha[3]
    j12 = ray[0] * hb[0] + ray[1] * hb[1] + ray[2] * hb[2] - ray[3] * hb[3]
    j21 = ray[4] * ha[0] + ray[5] * ha[1] + ray[6] * ha[2] - ray[7] * ha[3]
    j22 = ray[4] * hb[0] + ray[5] * hb[1] + ray[6] * hb[2] - ray[7] * hb[3]
    det = abs(j11 * j22 - j12 * j21)
    if not (det > 0.0 and math.isfinite(det)):
        return False
    reach_s = (abs(j22) + abs(j12)) / det * e * abs(ws)  # rows of |J^-1|, in piece units
    reach_t = (abs(j21) + abs(j11)) / det * e * abs(wt)
    if not (over_s <= max(_EDGE, reach_s) and over_t <= max(_EDGE, reach_t)):
        return False
    if over_s <= _EDGE_CAP and over_t <= _EDGE_CAP:
        return True
    speed_s, speed_t = _speed_ratios(pgeo.sub_cp, start, m, n, point)
    return over_s * speed_s <= _EDGE_CAP and over_t * speed_t <= _EDGE_CAP


@njit(cache=True)
def patch_normal(pgeo, sub, a, b, scratch, out):
    """Unit S_a x S_b at (a, b) (same orientation as S_u x S_v); at a pole, the limit normal
    taken a little way towards the sub-patch's centre."""
    sub_cp, sub_start, sub_deg = pgeo.sub_cp, pgeo.sub_start, pgeo.sub_deg
    m, n = sub_deg[sub, 0], sub_deg[sub, 1]
    start = sub_start[sub]
    for attempt in range(4):
        evaluate(sub_cp, start, m, n, a, b, np.int64(1), scratch.basis, out)
        w = out[0, 3]
        px, py, pz = out[0, 0] / w, out[0, 1] / w, out[0, 2] / w
        ux = (out[1, 0] - px * out[1, 3]) / w
        uy = (out[1, 1] - py * out[1, 3]) / w
        uz = (out[1, 2] - pz * out[1, 3]) / w
        vx = (out[2, 0] - px * out[2, 3]) / w
        vy = (out[2, 1] - py * out[2, 3]) / w
        vz = (out[2, 2] - pz * out[2, 3]) / w
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        su = math.sqrt(ux * ux + uy * uy + uz * uz)
        sv = math.sqrt(vx * vx + vy * vy + vz * vz)
        big = max(su, sv)
        if norm > 1e-10 * big * big and norm > 0.0:  # else a pole: one derivative vanishes
            return nx / norm, ny / norm, nz / norm
        step = _NUDGE * 10.0 ** attempt  # towards the centre, growing until it is off the pole
        a += step if a < 0.5 else -step
        b += step if b < 0.5 else -step
    return 0.0, 0.0, 0.0


@njit(cache=True)
def patch_curvature(pgeo, sub, a, b, scratch, out):
    """Gaussian and mean curvature at (a, b), mean with respect to the normal S_a x S_b."""
    sub_cp, sub_start, sub_deg = pgeo.sub_cp, pgeo.sub_start, pgeo.sub_deg
    m, n = sub_deg[sub, 0], sub_deg[sub, 1]
    evaluate(sub_cp, sub_start[sub], m, n, a, b, np.int64(2), scratch.basis, out)
    w = out[0, 3]
    s = np.empty((6, 3))
    for k in range(3):
        s[0, k] = out[0, k] / w
    wa, wb = out[1, 3], out[2, 3]
    for k in range(3):
        s[1, k] = (out[1, k] - wa * s[0, k]) / w
        s[2, k] = (out[2, k] - wb * s[0, k]) / w
    for k in range(3):
        s[3, k] = (out[3, k] - 2.0 * wa * s[1, k] - out[3, 3] * s[0, k]) / w
        s[4, k] = (out[4, k] - wa * s[2, k] - wb * s[1, k] - out[4, 3] * s[0, k]) / w
        s[5, k] = (out[5, k] - 2.0 * wb * s[2, k] - out[5, 3] * s[0, k]) / w
    nx = s[1, 1] * s[2, 2] - s[1, 2] * s[2, 1]
    ny = s[1, 2] * s[2, 0] - s[1, 0] * s[2, 2]
    nz = s[1, 0] * s[2, 1] - s[1, 1] * s[2, 0]
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not norm > 0.0:
        return np.nan, np.nan
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    e = s[1, 0] ** 2 + s[1, 1] ** 2 + s[1, 2] ** 2
    f = s[1, 0] * s[2, 0] + s[1, 1] * s[2, 1] + s[1, 2] * s[2, 2]
    g = s[2, 0] ** 2 + s[2, 1] ** 2 + s[2, 2] ** 2
    l_ = s[3, 0] * nx + s[3, 1] * ny + s[3, 2] * nz
    m_ = s[4, 0] * nx + s[4, 1] * ny + s[4, 2] * nz
    n_ = s[5, 0] * nx + s[5, 1] * ny + s[5, 2] * nz
    den = e * g - f * f
    if not den > 0.0:  # (a degenerate point: the normal's norm rounded, e g - f^2 did not)
        return np.nan, np.nan
    gauss = (l_ * n_ - m_ * m_) / den
    mean = (e * n_ - 2.0 * f * m_ + g * l_) / (2.0 * den)
    return gauss, mean


@njit(parallel=True, cache=True)
def hit_details(rays, best_sub, best_a, best_b, pgeo, normal, uv, patch, curvature):
    """Normal, (u, v), patch id and curvature of each found hit (rows ``rays`` of the
    outputs; the others are left as they are), over the threads in interleaved chunks."""
    chunks = min(_CHUNKS, rays.shape[0])
    for c in prange(chunks):
        _details_chunk(np.int64(c), chunks, rays, best_sub, best_a, best_b, pgeo, normal, uv, patch,
                       curvature)


@njit(cache=True)
def _details_chunk(c, chunks, rays, best_sub, best_a, best_b, pgeo, normal, uv, patch,
                   curvature):
    owner = new_patch_scratch()
    scratch = borrowed(owner)
    out = scratch.point
    pgeo = borrowed(pgeo)
    for k in range(c, rays.shape[0], chunks):
        r = rays[k]
        sub = best_sub[r]
        if sub < 0:
            continue
        a, b = best_a[r], best_b[r]
        nx, ny, nz = patch_normal(pgeo, sub, a, b, scratch, out)
        normal[r, 0], normal[r, 1], normal[r, 2] = nx, ny, nz
        u, v = piece_params(pgeo, sub, a, b)
        uv[r, 0], uv[r, 1] = u, v
        patch[r] = pgeo.piece_patch[pgeo.sub_piece[sub]]
        kg, km = patch_curvature(pgeo, sub, a, b, scratch, out)
        curvature[r, 0], curvature[r, 1] = kg, km
    keep_alive(owner)


@njit(nogil=True, cache=True)
def sample_curvature(subs, a, b, pgeo, out):
    """Gaussian and mean curvature at given sub-patch parameters (curvature legends)."""
    owner = new_patch_scratch()
    scratch = borrowed(owner)
    pgeo = borrowed(pgeo)
    for k in range(subs.shape[0]):
        kg, km = patch_curvature(pgeo, subs[k], a[k], b[k], scratch, scratch.point)
        out[k, 0], out[k, 1] = kg, km
    keep_alive(owner)

