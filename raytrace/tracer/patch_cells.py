"""The certified search for a ray's nearest crossing of one sub-patch.

A sub-patch is searched as a tree of parameter cells, nearest first. Each cell is

* culled when its control net proves that the ray misses it (the convex hull, seen along the
  ray, does not hold the ray, or lies wholly before ``tmin`` or beyond the best hit);
* decided by the Krawczyk test of interval analysis (Krawczyk 1969; Moore, Kearfott and Cloud,
  *Introduction to Interval Analysis*, ch. 8) applied to F(a, b) = (f1, f2), the two plane
  conditions of the ray (see patch_hit): with Y the inverse Jacobian at the cell's centre
  m and J(X) an enclosure of the Jacobian over the cell X (from the Bernstein coefficients of
  the partial derivatives), K(X) = m - Y F(m) + (I - Y J(X)) (X - m). If K(X) misses X, F has
  no zero in X; if K(X) lies inside X, F has exactly one zero in X, which Newton then finds to
  full precision;
* or split in four, unless it is already smaller than ``band`` in space: then the ray passes
  within ``band`` of the surface there and the cell's centre is taken as the hit (a "band"
  decision, counted: this is where double precision cannot tell a touching ray from a
  crossing one, e.g. a ray through a pole or tangent at a silhouette).

Every cell therefore ends culled, proven empty, proven to hold one crossing, or in the band:
nothing is guessed. Cells are widened by 1/16 of their width on each side before the test, so
a crossing on the border between two cells lies inside one of them (Krawczyk needs interior
zeros). Intervals are widened by a bound on the rounding of the projected control points.

The hot helpers are written once for any degree and called through a branch that passes the
bicubic degrees as constants (``_x_body(..., 3, 3)``, inlined): the same operations in the same
order, so the same bits, with loops the compiler unrolls (the teapot's searches ~25% faster).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from .patch_eval import _MAXD, _basis, _net_lengths, evaluate, piece_params
from .patch_hit import _accept, _hit_t, _segment_line, accept_t, newton, points_miss, ray_planes
from .patch_trims import box_trimmed_away, edge_may_keep, edge_near_box

_WIDEN = config.PATCH_CELL_WIDEN  # each side, in cell widths
_DEPTH = config.PATCH_CELL_DEPTH
_CELLS = config.PATCH_CELL_LIMIT
_TRIM_DEPTH = 4  # cells this deep that Krawczyk leaves undecided are tried against the trims
_MIN_WIDTH = 32 * 2.0 ** -52  # a shrunk cell's least half-width, relative to its magnitude
_ROUND = 64 * 2.0 ** -52  # rounding allowance of a projected control point, relative (as
# points_miss: the dot products and about 24 de Casteljau steps of extraction, each within
# 2 ulp of the magnitudes involved)


@njit(cache=True)
def extract_cell(cp, start, m, n, a0, a1, b0, b1, cell):
    """Control points of the sub-patch reparameterized to [a0, a1] x [b0, b1] (which may
    reach past [0, 1]: de Casteljau extrapolates), row-major like cp, in the flat view of
    cell[2] (returned); cell[0] and cell[1] are work space."""
    if m == 3 and n == 3:
        return _extract_cell_body(cp, start, 3, 3, a0, a1, b0, b1, cell)
    return _extract_cell_body(cp, start, m, n, a0, a1, b0, b1, cell)


@njit(cache=True, inline="always")
def _extract_cell_body(cp, start, m, n, a0, a1, b0, b1, cell):
    """The body of :func:`extract_cell` (inlined, so constant degrees unroll its loops)."""
    c = cell[2].reshape((_MAXD * _MAXD, 4))
    stride = n + 1
    for r in range((m + 1) * stride):
        for k in range(4):
            c[r, k] = cp[start + r, k]
    if a0 != 0.0 or a1 != 1.0:
        for j in range(n + 1):
            _segment_line(c, m, j, a0, a1, 0, stride, cell[1])
    if b0 != 0.0 or b1 != 1.0:
        for i in range(m + 1):
            _segment_line(c, n, i, b0, b1, 1, stride, cell[1])
    return c


@njit(cache=True)
def _project(c, count, ray, ox, oy, oz, dx, dy, dz, proj):
    """proj rows 0-3 = f1, f2, t w, w of each control point; returns (rounding allowance of
    f1 and f2, spatial diameter of the net)."""
    if count == 16:
        return _project_body(c, 16, ray, ox, oy, oz, dx, dy, dz, proj)
    return _project_body(c, count, ray, ox, oy, oz, dx, dy, dz, proj)


@njit(cache=True, inline="always")
def _project_body(c, count, ray, ox, oy, oz, dx, dy, dz, proj):
    """The body of :func:`_project` (inlined, so constant degrees unroll its loops)."""
    do = dx * ox + dy * oy + dz * oz
    worst = 0.0
    lo_x = lo_y = lo_z = np.inf
    hi_x = hi_y = hi_z = -np.inf
    for row in range(count):
        x, y, z, w = c[row, 0], c[row, 1], c[row, 2], c[row, 3]
        proj[0, row] = ray[0] * x + ray[1] * y + ray[2] * z - ray[3] * w
        proj[1, row] = ray[4] * x + ray[5] * y + ray[6] * z - ray[7] * w
        proj[2, row] = dx * x + dy * y + dz * z - do * w
        proj[3, row] = w
        e = abs(x) + abs(y) + abs(z) + (abs(ray[3]) + abs(ray[7])) * w
        worst = max(worst, e)
        px, py, pz = x / w, y / w, z / w
        lo_x, hi_x = min(lo_x, px), max(hi_x, px)
        lo_y, hi_y = min(lo_y, py), max(hi_y, py)
        lo_z, hi_z = min(lo_z, pz), max(hi_z, pz)
    diameter = math.sqrt((hi_x - lo_x) ** 2 + (hi_y - lo_y) ** 2 + (hi_z - lo_z) ** 2)
    return _ROUND * worst, diameter


@njit(cache=True)
def _slab_miss(proj, count, err, tmin, best):
    """Whether the projected net lies wholly on one side of one of the two ray planes, or
    wholly before tmin or beyond best along the ray (the cheap half of points_miss)."""
    if count == 16:
        return _slab_miss_body(proj, 16, err, tmin, best)
    return _slab_miss_body(proj, count, err, tmin, best)


@njit(cache=True, inline="always")
def _slab_miss_body(proj, count, err, tmin, best):
    """The body of :func:`_slab_miss` (inlined, so constant degrees unroll its loops)."""
    pos1 = neg1 = pos2 = neg2 = near = far = False
    for row in range(count):
        f1, f2, tw, w = proj[0, row], proj[1, row], proj[2, row], proj[3, row]
        pos1 |= f1 >= -err
        neg1 |= f1 <= err
        pos2 |= f2 >= -err
        neg2 |= f2 <= err
        near |= tw < best * w + err
        far |= tw > tmin * w - err
    return not (pos1 and neg1 and pos2 and neg2 and near and far)


@njit(cache=True)
def _interval_product(y, lo, hi):
    """The interval y * [lo, hi] as (low, high)."""
    p, q = y * lo, y * hi
    return (p, q) if p <= q else (q, p)


@njit(cache=True)
def _projected(proj, m, n, s, r, basis):
    """(f1, f2, w) of the projected net and the Jacobian of (f1, f2) at local (s, r); the
    ray's t there is :func:`_projected_t`."""
    if m == 3 and n == 3:
        return _projected_body(proj, 3, 3, s, r, basis)
    return _projected_body(proj, m, n, s, r, basis)


@njit(cache=True, inline="always")
def _projected_body(proj, m, n, s, r, basis):
    """The body of :func:`_projected` (inlined, so constant degrees unroll its loops)."""
    _basis(m, s, 1, basis[0], basis[1], basis[2])
    _basis(n, r, 1, basis[3], basis[4], basis[5])
    stride = n + 1
    f1 = f2 = w = j11 = j12 = j21 = j22 = 0.0
    for i in range(m + 1):
        bi, dbi = basis[0, i], basis[1, i]
        for j in range(n + 1):
            bj, dbj = basis[3, j], basis[4, j]
            g1, g2 = proj[0, i * stride + j], proj[1, i * stride + j]
            bb = bi * bj
            f1 += bb * g1
            f2 += bb * g2
            w += bb * proj[3, i * stride + j]
            j11 += dbi * bj * g1
            j21 += dbi * bj * g2
            j12 += bi * dbj * g1
            j22 += bi * dbj * g2
    return f1, f2, w, j11, j12, j21, j22


@njit(cache=True)
def _projected_t(proj, m, n, s, r, basis):
    """t of the point at local (s, r): sum B t w / sum B w (proj rows 2 and 3)."""
    if m == 3 and n == 3:
        return _projected_t_body(proj, 3, 3, s, r, basis)
    return _projected_t_body(proj, m, n, s, r, basis)


@njit(cache=True, inline="always")
def _projected_t_body(proj, m, n, s, r, basis):
    """The body of :func:`_projected_t` (inlined, so constant degrees unroll its loops)."""
    _basis(m, s, 0, basis[0], basis[1], basis[2])
    _basis(n, r, 0, basis[3], basis[4], basis[5])
    stride = n + 1
    tw = w = 0.0
    for i in range(m + 1):
        for j in range(n + 1):
            bb = basis[0, i] * basis[3, j]
            tw += bb * proj[2, i * stride + j]
            w += bb * proj[3, i * stride + j]
    return tw / w


@njit(cache=True)
def krawczyk(proj, m, n, err, basis):
    """The Krawczyk test of the projected net on its own (local) square [0, 1]^2.

    Returns (verdict, s, r, rs, rr): verdict -1 = no zero of F in the cell, 1 = exactly one;
    0 = undecided. Every zero in the cell lies in K = [s - rs, s + rs] x [r - rr, r + rr]
    (the mean value theorem), whatever the verdict."""
    if m == 3 and n == 3:
        return _krawczyk_body(proj, 3, 3, err, basis)
    return _krawczyk_body(proj, m, n, err, basis)


@njit(cache=True, inline="always")
def _krawczyk_body(proj, m, n, err, basis):
    """The body of :func:`krawczyk` (inlined, so constant degrees unroll its loops)."""
    if m < 1 or n < 1:
        return 0, 0.5, 0.5, 1.0, 1.0
    stride = n + 1
    # enclosure of the Jacobian over the cell: ranges of the derivative nets' coefficients
    l11 = l21 = l12 = l22 = np.inf
    h11 = h21 = h12 = h22 = -np.inf
    for i in range(m):
        for j in range(n + 1):
            r0 = i * stride + j
            v1 = m * (proj[0, r0 + stride] - proj[0, r0])
            v2 = m * (proj[1, r0 + stride] - proj[1, r0])
            l11, h11 = min(l11, v1), max(h11, v1)
            l21, h21 = min(l21, v2), max(h21, v2)
    for i in range(m + 1):
        for j in range(n):
            r0 = i * stride + j
            v1 = n * (proj[0, r0 + 1] - proj[0, r0])
            v2 = n * (proj[1, r0 + 1] - proj[1, r0])
            l12, h12 = min(l12, v1), max(h12, v1)
            l22, h22 = min(l22, v2), max(h22, v2)
    ej = 2.0 * max(m, n) * err
    l11, l21, l12, l22 = l11 - ej, l21 - ej, l12 - ej, l22 - ej
    h11, h21, h12, h22 = h11 + ej, h21 + ej, h12 + ej, h22 + ej
    # F and its Jacobian at the centre
    _basis(m, 0.5, 1, basis[0], basis[1], basis[2])
    _basis(n, 0.5, 1, basis[3], basis[4], basis[5])
    f1 = f2 = j11 = j12 = j21 = j22 = 0.0
    for i in range(m + 1):
        bi, dbi = basis[0, i], basis[1, i]
        for j in range(n + 1):
            bj, dbj = basis[3, j], basis[4, j]
            g1, g2 = proj[0, i * stride + j], proj[1, i * stride + j]
            f1 += bi * bj * g1
            f2 += bi * bj * g2
            j11 += dbi * bj * g1
            j21 += dbi * bj * g2
            j12 += bi * dbj * g1
            j22 += bi * dbj * g2
    det = j11 * j22 - j12 * j21
    if det == 0.0 or not math.isfinite(det):
        return 0, 0.5, 0.5, 1.0, 1.0
    y11, y12, y21, y22 = j22 / det, -j12 / det, -j21 / det, j11 / det
    s = 0.5 - (y11 * f1 + y12 * f2)
    r = 0.5 - (y21 * f1 + y22 * f2)
    # M = I - Y J(X), interval entries; K = (s, r) +- (|M| [-1/2, 1/2] + |Y| err)
    a_lo, a_hi = _interval_product(y11, l11, h11)
    b_lo, b_hi = _interval_product(y12, l21, h21)
    m11 = max(abs(1.0 - (a_lo + b_lo)), abs(1.0 - (a_hi + b_hi)))
    a_lo, a_hi = _interval_product(y11, l12, h12)
    b_lo, b_hi = _interval_product(y12, l22, h22)
    m12 = max(abs(a_lo + b_lo), abs(a_hi + b_hi))
    a_lo, a_hi = _interval_product(y21, l11, h11)
    b_lo, b_hi = _interval_product(y22, l21, h21)
    m21 = max(abs(a_lo + b_lo), abs(a_hi + b_hi))
    a_lo, a_hi = _interval_product(y21, l12, h12)
    b_lo, b_hi = _interval_product(y22, l22, h22)
    m22 = max(abs(1.0 - (a_lo + b_lo)), abs(1.0 - (a_hi + b_hi)))
    slack = 1e-12  # the arithmetic of this test itself
    es = (abs(y11) + abs(y12)) * err + slack
    er = (abs(y21) + abs(y22)) * err + slack
    # Krawczyk's iteration with J(X) kept: every zero of the cell lies in K(B) for any box
    # B of the cell that holds them all, so B = K(B) (a little wider) n B never loses one, and
    # a B with K(B) inside it holds exactly one
    s0, s1, r0, r1 = 0.0, 1.0, 0.0, 1.0
    for _ in range(8):
        hs, hr = 0.5 * (s1 - s0), 0.5 * (r1 - r0)
        rs = m11 * hs + m12 * hr + es
        rr = m21 * hs + m22 * hr + er
        if s + rs < s0 or s - rs > s1 or r + rr < r0 or r - rr > r1:
            return -1, s, r, rs, rr
        if s0 < s - rs and s + rs < s1 and r0 < r - rr and r + rr < r1:
            return 1, s, r, rs, rr
        n0, n1 = max(s - 1.125 * rs, s0), min(s + 1.125 * rs, s1)
        q0, q1 = max(r - 1.125 * rr, r0), min(r + 1.125 * rr, r1)
        if (n1 - n0) * (q1 - q0) > 0.5 * (s1 - s0) * (r1 - r0):
            break  # not contracting: split or shrink the cell instead
        s0, s1, r0, r1 = n0, n1, q0, q1
        cs, cr = 0.5 * (s0 + s1), 0.5 * (r0 + r1)
        f1, f2, _, _, _, _, _ = _projected(proj, m, n, cs, cr, basis)
        s = cs - (y11 * f1 + y12 * f2)
        r = cr - (y21 * f1 + y22 * f2)
    return 0, s, r, rs, rr


@njit(cache=True)
def _solve_unique(proj, m, n, s, r, tol, basis):
    """The zero of F that the Krawczyk test proved unique in the cell (local [0, 1]^2), from
    the test's centre (s, r): Newton on the projected net, and where Newton would leave the
    cell, the simplified iteration with the Jacobian frozen at the start (a contraction on
    the cell, by the test). Stops once the steps stop shrinking past the tolerance: a grazing
    ray's t moves by the residual over the sine of its angle. Returns (converged, s, r)."""
    f1, f2, w, j11, j12, j21, j22 = _projected(proj, m, n, s, r, basis)
    k11, k12, k21, k22 = j11, j12, j21, j22
    frozen = False
    converged = False
    last = np.inf
    for _ in range(96):
        if not frozen:
            k11, k12, k21, k22 = j11, j12, j21, j22
        det = k11 * k22 - k12 * k21
        if det == 0.0 or not math.isfinite(det):
            return converged, s, r
        ds = (f1 * k22 - f2 * k12) / det
        dr = (k11 * f2 - k21 * f1) / det
        step = abs(ds) + abs(dr)
        if w > 0.0 and math.sqrt(f1 * f1 + f2 * f2) <= tol * w:
            converged = True
        if converged and (step <= 1e-16 or step >= last):
            return True, s, r  # the steps stopped shrinking: as precise as it gets
        last = step
        ns, nr = s - ds, r - dr
        if not (0.0 <= ns <= 1.0 and 0.0 <= nr <= 1.0):
            if frozen:
                ns, nr = min(max(ns, 0.0), 1.0), min(max(nr, 0.0), 1.0)
            else:
                frozen = True  # restart the step with the start's Jacobian
                continue
        s, r = ns, nr
        f1, f2, w, j11, j12, j21, j22 = _projected(proj, m, n, s, r, basis)
    return converged, s, r


@njit(cache=True)
def _cell_trimmed_away(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells):
    """Whether the trims keep no point of the cell [a0, a1] x [b0, b1] of sub-patch ``sub``
    (control net c[:count]): its (u, v) image (bilinear in the corners for every piece kind,
    so inside the corners' box) meets no trim segment and its centre is trimmed away, and it
    comes nowhere near a shared edge that may keep what the loops reject there
    (patch_trims.edge_keeps, edge_may_keep).
    Without this, a ray lying in the surface (a plane face seen exactly edge-on, a cylinder
    along a ruling) is split into cells along all of its trimmed-away stretch down to the
    band, and never finishes."""
    if pgeo.edge_band.shape[0] > 0:
        lo_x = lo_y = lo_z = np.inf
        hi_x = hi_y = hi_z = -np.inf
        for row in range(count):
            w = c[row, 3]
            if not w > 0.0:
                return False
            x, y, z = c[row, 0] / w, c[row, 1] / w, c[row, 2] / w
            lo_x, hi_x = min(lo_x, x), max(hi_x, x)
            lo_y, hi_y = min(lo_y, y), max(hi_y, y)
            lo_z, hi_z = min(lo_z, z), max(hi_z, z)
        diameter = math.sqrt((hi_x - lo_x) ** 2 + (hi_y - lo_y) ** 2 + (hi_z - lo_z) ** 2)
        l0, l1 = pgeo.surf_loop_start[surface], pgeo.surf_loop_start[surface + 1]
        for seg in range(pgeo.loop_seg_start[l0], pgeo.loop_seg_start[l1]):
            e = pgeo.seg_edge[seg]
            if e < 0:
                continue
            if not edge_near_box(pgeo, e, lo_x, hi_x, lo_y, hi_y, lo_z, hi_z,
                                 cells.trim_pieces):
                continue
            # near the edge: culled only if it is small (so that the view of the edge is the
            # same all over it, to far less than its limit) and the edge decides nothing there
            if diameter > 2.0 * pgeo.edge_band[e] or edge_may_keep(
                    pgeo, surface, sub, 0.5 * (a0 + a1), 0.5 * (b0 + b1), e, scratch.ray,
                    scratch):
                return False
    lo_u = lo_v = np.inf
    hi_u = hi_v = -np.inf
    for k in range(4):
        u, v = piece_params(pgeo, sub, a0 if k % 2 == 0 else a1, b0 if k < 2 else b1)
        lo_u, hi_u = min(lo_u, u), max(hi_u, u)
        lo_v, hi_v = min(lo_v, v), max(hi_v, v)
    return box_trimmed_away(pgeo, surface, lo_u, hi_u, lo_v, hi_v, scratch.trim,
                            cells.trim_pieces)


def _cell_trims_cull(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells):
    """:func:`_cell_trimmed_away`, compiled to ``False`` for records without trims."""
    raise NotImplementedError("only callable from Numba code")


@overload(_cell_trims_cull, jit_options={"cache": True})
def _cell_trims_cull_impl(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells):
    if isinstance(pgeo.types[pgeo.fields.index("trims")], types.NoneType):
        def untrimmed(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells):
            return False
        return untrimmed

    def trimmed(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells):
        return _cell_trimmed_away(pgeo, sub, surface, a0, a1, b0, b1, c, count, scratch, cells)
    return trimmed


@njit(cache=True)
def _shrunk(lo, hi, k0, k1):
    """The part [k0, k1] (local, in [0, 1]) of the cell side [lo, hi], and whether it had to be
    grown to its minimal width: the next cell's widening (1/16 of its width) must still cover
    this map's rounding (a couple of ulp), and a cell of width 0 would be a curve that no test
    can shrink (Krawczyk clips K at the cell's border, so k1 - k0 can be anything >= 0)."""
    a0 = lo + (hi - lo) * k0
    a1 = lo + (hi - lo) * k1
    pad = _MIN_WIDTH * max(abs(lo), abs(hi))
    if a1 - a0 < pad:
        return a0 - pad, a1 + pad, True
    return a0, a1, False


@njit(cache=True)
def _third_bound(c, m, n, stride, da, db, nx, ny, nz):
    """Max |n . D| over the Bernstein coefficients D of the third partial derivative of the
    polynomial net c taken da times along a and db times along b (da + db = 3): a bound on
    |n . x_(a^da b^db)| over the net's square (convex hull: nonnegative Bernstein basis)."""
    if da > m or db > n:
        return 0.0
    scale = 1.0
    for k in range(da):
        scale *= m - k
    for k in range(db):
        scale *= n - k
    worst = 0.0
    for i in range(m + 1 - da):
        for j in range(n + 1 - db):
            # the finite difference of order (da, db) at (i, j), dotted with n
            total = 0.0
            for p in range(da + 1):
                cp = 1.0 if p == 0 or p == da else 3.0 if da == 3 else 2.0
                sp = -1.0 if (da - p) % 2 else 1.0
                for q in range(db + 1):
                    cq = 1.0 if q == 0 or q == db else 3.0 if db == 3 else 2.0
                    sq = -1.0 if (db - q) % 2 else 1.0
                    row = (i + p) * stride + j + q
                    total += sp * sq * cp * cq * (nx * c[row, 0] + ny * c[row, 1]
                                                  + nz * c[row, 2])
            worst = max(worst, abs(total))
    return scale * worst


@njit(cache=True)
def _third_norm(c, m, n, stride, da, db):
    """Max Euclidean norm of the Bernstein coefficients of the third partial derivative of
    the polynomial net c taken da times along a and db times along b (da + db = 3): a bound on
    |x_(a^da b^db)| over the net's square (the convex hull of the coefficients lies in the
    ball of that radius)."""
    if da > m or db > n:
        return 0.0
    scale = 1.0
    for k in range(da):
        scale *= m - k
    for k in range(db):
        scale *= n - k
    worst = 0.0
    for i in range(m + 1 - da):
        for j in range(n + 1 - db):
            tx = ty = tz = 0.0
            for p in range(da + 1):
                cp = 1.0 if p == 0 or p == da else 3.0 if da == 3 else 2.0
                sp = -1.0 if (da - p) % 2 else 1.0
                for q in range(db + 1):
                    cq = 1.0 if q == 0 or q == db else 3.0 if db == 3 else 2.0
                    sq = -1.0 if (db - q) % 2 else 1.0
                    row = (i + p) * stride + j + q
                    f = sp * sq * cp * cq
                    tx += f * c[row, 0]
                    ty += f * c[row, 1]
                    tz += f * c[row, 2]
            worst = max(worst, math.sqrt(tx * tx + ty * ty + tz * tz))
    return scale * worst


@njit(cache=True)
def clear_ahead(pgeo, sub, a, b, ox, oy, oz, dx, dy, dz, basis, out):
    """Whether sub-patch ``sub`` provably has no crossing of the ray o + t d for any t >= 0:
    for a shadow ray that leaves the surface at the sub-patch's parameters (a, b) (o just off
    the surface, d leaving it). With x_p the point at (a, b), N its normal turned to o's side,
    h(x) = N . (x - x_p) the height over the tangent plane and lat(x) the rest of x - x_p, both
    bounded by Taylor's theorem at (a, b) over the widened net (the whole square the cell
    search explores: the derivatives at (a, b), the third derivatives from the net's
    coefficients), at parameter distance r:

    * the plane: h is at least e0 = N . (o - x_p) > 0 all along the ray (N . d > 0), while on
      the sub-patch h <= |grad| r + r^2 (lam / 2 + T r / 6) < 0.5 e0 (lam, the Hessian of h's
      largest eigenvalue, < 0: convex towards the ray);
    * else the cone: the ray lies in the cone h >= e0' + kappa |lat| (kappa = N . d / |d - (N .
      d) N|, the slope of its climb; e0' = e0 - kappa |lat(o)|), and on the sub-patch
      h - kappa |lat| <= r (|grad| - kappa s + r ((lam + kappa M) / 2 + r (T + kappa T') / 6))
      with s the Jacobian's least singular value (|lat| >= s r - M r^2 / 2 - T' r^3 / 6, M and
      T' bounds of the second and third derivatives' lengths): the bracket is convex in r,
      so negative on all of [0, r_max] when it is at both ends. This covers the saddles and
      concave stretches the plane cannot (two in three of those on the teapot) wherever the
      ray climbs faster than the surface bends up over the sub-patch.

    Polynomial nets only (all weights equal); False when in doubt (the cell search then
    decides)."""
    m, n = pgeo.sub_deg[sub, 0], pgeo.sub_deg[sub, 1]
    start = pgeo.sub_start[sub]
    count = (m + 1) * (n + 1)
    c = pgeo.sub_wide[start:start + count]
    w0 = c[0, 3]
    mag = 0.0
    for row in range(count):
        if c[row, 3] != w0:
            return False
        mag = max(mag, abs(c[row, 0]), abs(c[row, 1]), abs(c[row, 2]))
    if not w0 > 0.0:
        return False
    wide = 1.0 + 2.0 * _WIDEN
    aw, bw = (a + _WIDEN) / wide, (b + _WIDEN) / wide  # (a, b) on the widened square
    if not (0.0 <= aw <= 1.0 and 0.0 <= bw <= 1.0):
        return False
    evaluate(c, np.int64(0), m, n, aw, bw, np.int64(2), basis, out)  # (evaluate's one signature)
    k = 1.0 / w0
    px, py, pz = out[0, 0] * k, out[0, 1] * k, out[0, 2] * k
    ux, uy, uz = out[1, 0] * k, out[1, 1] * k, out[1, 2] * k
    vx, vy, vz = out[2, 0] * k, out[2, 1] * k, out[2, 2] * k
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not norm > 0.0:
        return False
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    rx, ry, rz = ox - px, oy - py, oz - pz
    e0 = nx * rx + ny * ry + nz * rz
    if e0 < 0.0:
        nx, ny, nz, e0 = -nx, -ny, -nz, -e0
    nd = nx * dx + ny * dy + nz * dz
    if not nd > 1e-12:
        return False  # (the ray must leave the plane h = e0 upwards)
    h11 = (nx * out[3, 0] + ny * out[3, 1] + nz * out[3, 2]) * k
    h12 = (nx * out[4, 0] + ny * out[4, 1] + nz * out[4, 2]) * k
    h22 = (nx * out[5, 0] + ny * out[5, 1] + nz * out[5, 2]) * k
    lam = 0.5 * (h11 + h22) + math.sqrt(0.25 * (h11 - h22) ** 2 + h12 * h12)
    stride = n + 1
    i0, i1, i2, i3 = np.int64(0), np.int64(1), np.int64(2), np.int64(3)  # (one compile,
    t3 = (_third_bound(c, m, n, stride, i3, i0, nx, ny, nz)  # not one per literal order)
          + _third_bound(c, m, n, stride, i0, i3, nx, ny, nz)
          + 3.0 * 0.385 * (_third_bound(c, m, n, stride, i2, i1, nx, ny, nz)
                           + _third_bound(c, m, n, stride, i1, i2, nx, ny, nz))) * k
    # (max of |cos|^3, and of cos^2 |sin|: 2 / 3^1.5 < 0.385)
    grad = abs(nx * ux + ny * uy + nz * uz) + abs(nx * vx + ny * vy + nz * vz)
    r = math.sqrt(max(aw, 1.0 - aw) ** 2 + max(bw, 1.0 - bw) ** 2)
    # rounding: of x_p, of the widened net against the sub-patch, of e0, and of the
    # derivatives (all far below 1e-12 of the magnitudes involved)
    slack = 1e-12 * (mag + abs(ox) + abs(oy) + abs(oz))
    if lam < 0.0:
        rise = r * r * (0.5 * lam + t3 * r / 6.0)
        if slack + 1e-9 * r * r * (abs(h11) + abs(h12) + abs(h22) + t3 * r) + grad * r + max(
                rise, 0.0) < 0.5 * e0:
            return True
    # the cone: the ray's climb per unit of sideways travel, and its start's sideways offset
    dd = dx * dx + dy * dy + dz * dz
    side = dd - nd * nd
    if not side > 1e-24 * dd:
        return False  # (a ray along the normal: the cone degenerates)
    kappa = nd / math.sqrt(side) * (1.0 - 1e-9)
    lx, ly, lz = rx - e0 * nx, ry - e0 * ny, rz - e0 * nz
    if not slack + kappa * math.sqrt(lx * lx + ly * ly + lz * lz) < e0:
        return False
    # least singular value of the Jacobian (E G - F^2 over the larger eigenvalue of the first
    # fundamental form, with its cancellation allowed for)
    ee = ux * ux + uy * uy + uz * uz
    gg = vx * vx + vy * vy + vz * vz
    ff = ux * vx + uy * vy + uz * vz
    det = ee * gg - ff * ff - 1e-12 * ee * gg
    if not det > 0.0:
        return False
    sigma = math.sqrt(det / (0.5 * (ee + gg) + math.sqrt(0.25 * (ee - gg) ** 2 + ff * ff))) * (
        1.0 - 1e-9)
    # |x_aa da^2 + 2 x_ab da db + x_bb db^2| <= (max(|x_aa|, |x_bb|) + |x_ab|) r^2
    m2 = (max(math.sqrt(out[3, 0] ** 2 + out[3, 1] ** 2 + out[3, 2] ** 2),
              math.sqrt(out[5, 0] ** 2 + out[5, 1] ** 2 + out[5, 2] ** 2))
          + math.sqrt(out[4, 0] ** 2 + out[4, 1] ** 2 + out[4, 2] ** 2)) * k
    t3v = (_third_norm(c, m, n, stride, 3, 0) + _third_norm(c, m, n, stride, 0, 3)
           + 3.0 * 0.385 * (_third_norm(c, m, n, stride, 2, 1)
                            + _third_norm(c, m, n, stride, 1, 2))) * k
    lin = grad - kappa * sigma
    quad = 0.5 * (lam + kappa * m2)
    cubic = (t3 + kappa * t3v) / 6.0
    margin = 1e-9 * (grad + kappa * sigma + r * (abs(lam) + kappa * m2)
                     + r * r * (t3 + kappa * t3v))
    return lin + margin < 0.0 and lin + r * (quad + r * cubic) + margin < 0.0


@njit(cache=True)
def hit_subpatch(pgeo, sub, ox, oy, oz, dx, dy, dz, tmin, best, tol, band, any_hit,
                 scratch, cells, out):
    """Nearest crossing of the ray with sub-patch ``sub`` in (tmin, best), by the certified
    cell search of this module. Returns (t, a, b, undecided, in_band): t = inf when there is
    none nearer than ``best``; ``undecided`` counts cells left when the cell limit was reached
    (0 in every scene measured); ``in_band`` counts band decisions. With ``any_hit`` the search
    stops at the first crossing found (shadow rays)."""
    sub_cp, sub_start, sub_deg = pgeo.sub_cp, pgeo.sub_start, pgeo.sub_deg
    m, n = sub_deg[sub, 0], sub_deg[sub, 1]
    start = sub_start[sub]
    count = (m + 1) * (n + 1)
    basis = scratch.basis
    stack, cell, proj = cells.stack, cells.nets, cells.proj
    ax, ay, az, bx, by, bz = ray_planes(dx, dy, dz)
    ray = scratch.ray
    ray[0], ray[1], ray[2], ray[3] = ax, ay, az, ax * ox + ay * oy + az * oz
    ray[4], ray[5], ray[6], ray[7] = bx, by, bz, bx * ox + by * oy + bz * oz
    best_t, best_a, best_b = best, -1.0, -1.0
    in_band = 0
    surface = pgeo.piece_surface[pgeo.sub_piece[sub]]
    trimmed = pgeo.surf_loop_start[surface] != pgeo.surf_loop_start[surface + 1]
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0.0, 1.0, 0.0, 1.0
    stack[0, 4], stack[0, 5] = 0.0, -np.inf
    top = 1
    visited = 0
    while top > 0:
        if visited >= _CELLS:
            return best_t if best_t < best else np.inf, best_a, best_b, top, in_band
        top -= 1
        a0, a1, b0, b1 = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        depth = int(stack[top, 4])
        visited += 1
        wa, wb = _WIDEN * (a1 - a0), _WIDEN * (b1 - b0)
        lo_a, hi_a, lo_b, hi_b = a0 - wa, a1 + wa, b0 - wb, b1 + wb
        if depth == 0:  # the widened root net, made once per scene (patches/pack.py); the
            c = pgeo.sub_wide[start:start + count]  # sub-patch's own net was not culled above
        else:
            c = extract_cell(sub_cp, start, m, n, lo_a, hi_a, lo_b, hi_b, cell)
            if points_miss(c, 0, count, ray, ox, oy, oz, dx, dy, dz, tmin, best_t):
                continue
        err, diameter = _project(c, count, ray, ox, oy, oz, dx, dy, dz, proj)
        if depth == 0 and _slab_miss(proj, count, err, tmin, best_t):
            continue  # the root's cheap cull (deeper cells had the full points_miss)
        if diameter <= band or depth >= _DEPTH:
            # the ray passes within ``band`` of this piece of surface: its centre is the hit
            am, bm = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
            evaluate(sub_cp, start, m, n, am, bm, np.int64(1), basis, out)
            t = _accept(pgeo, sub, am, bm, ox, oy, oz, dx, dy, dz, tmin, best_t, scratch, out)
            if not t < best_t and lo_a <= 1.0 and hi_a >= 0.0 and lo_b <= 1.0 and hi_b >= 0.0:
                # a cell across the sub-patch's border whose centre lies outside it (at a
                # pole: a thin cell along the collapsed edge, half of it past the border of
                # its piece, and its neighbour's the mirror image: both centres rejected,
                # and the ray passed between them): every point of the (widened) cell is as
                # near the ray, so the one nearest the centre inside the sub-patch is taken
                ca, cb = min(max(am, 0.0), 1.0), min(max(bm, 0.0), 1.0)
                if ca != am or cb != bm:
                    am, bm = ca, cb
                    evaluate(sub_cp, start, m, n, am, bm, np.int64(1), basis, out)
                    t = _accept(pgeo, sub, am, bm, ox, oy, oz, dx, dy, dz, tmin, best_t,
                                scratch, out)
            if t < best_t:
                best_t, best_a, best_b = t, am, bm
                in_band += 1
                if any_hit:
                    break
            continue
        verdict, s, r, rs, rr = krawczyk(proj, m, n, err, basis)
        if verdict < 0:
            continue
        if verdict == 0 and depth >= _TRIM_DEPTH and trimmed and \
                _cell_trims_cull(pgeo, sub, surface, lo_a, hi_a, lo_b, hi_b, c, count,
                                 scratch, cells):
            continue  # no point of the (widened) cell is kept by the trims: nothing to find
        if verdict == 0 and depth < _DEPTH and top < stack.shape[0]:
            # interval Newton: every zero of the cell lies in K, so where K cuts the cell
            # down to less than half, K's part of it is searched instead (no zero is lost)
            ks0, ks1 = max(s - rs, 0.0), min(s + rs, 1.0)
            kr0, kr1 = max(r - rr, 0.0), min(r + rr, 1.0)
            if (ks1 - ks0) * (kr1 - kr0) < 0.25:  # (then it shrinks even once widened)
                na0, na1, thin_a = _shrunk(lo_a, hi_a, ks0, ks1)
                nb0, nb1, thin_b = _shrunk(lo_b, hi_b, kr0, kr1)
                if not (thin_a or thin_b) or ((na1 - na0) * (nb1 - nb0)
                                              < 0.25 * (hi_a - lo_a) * (hi_b - lo_b)):
                    stack[top, 0], stack[top, 1] = na0, na1
                    stack[top, 2], stack[top, 3] = nb0, nb1
                    stack[top, 4] = depth + 1.0
                    top += 1
                    continue
                # (a sliver K kept at its minimal width no longer shrinks: split instead)
        if verdict > 0:
            ok, s, r = _solve_unique(proj, m, n, s, r, tol, basis)
            if ok:
                a = lo_a + (hi_a - lo_a) * s
                b = lo_b + (hi_b - lo_b) * r
                # deeper cells: polish on the sub-patch's own net, since the cell's net
                # carries the rounding of its extraction, which a grazing ray would turn into
                # an error in t (the root's widened net was made once, to a few ulp)
                good = False
                if depth > 0:
                    good, pa, pb = newton(sub_cp, start, m, n, a, b, lo_a, hi_a, lo_b, hi_b,
                                          ray, tol, basis, out)
                    if good:
                        a, b = pa, pb
                if good:
                    t = _hit_t(out, ox, oy, oz, dx, dy, dz)
                else:
                    t = _projected_t(proj, m, n, s, r, basis)
                # the cell's only crossing: a hit if in range, in the piece and not trimmed
                # (the range first, here: accept_t rejects it too, but a call passing the
                # scene's arrays costs a shadow ray, whose own surface's crossing lies just
                # behind its start, a quarter of its search)
                if tmin < t < best_t:
                    t = accept_t(pgeo, sub, a, b, t, tmin, best_t, scratch, ox, oy, oz, dx,
                                 dy, dz)
                else:
                    t = np.inf
                if t < best_t:
                    best_t, best_a, best_b = t, a, b
                    if any_hit:
                        break
                continue
        # split across the longer direction in space (both when within a factor 2): at a
        # pole, cells along the collapsed edge are never split along it, so only a few of
        # them stay near a ray that passes close by
        if top + 4 > stack.shape[0]:
            return best_t if best_t < best else np.inf, best_a, best_b, top + 1, in_band
        len_a, len_b = _net_lengths(c, m, n)
        split_a = len_a >= 0.5 * len_b
        split_b = len_b >= 0.5 * len_a
        am = 0.5 * (a0 + a1) if split_a else a1
        bm = 0.5 * (b0 + b1) if split_b else b1
        mn = m * (n + 1)
        t00 = proj[2, 0] / proj[3, 0]
        t10 = proj[2, mn] / proj[3, mn]
        t01 = proj[2, n] / proj[3, n]
        t11 = proj[2, mn + n] / proj[3, mn + n]
        base = top
        for q in range(4):
            qa, qb = q % 2, q // 2
            if (qa == 1 and not split_a) or (qb == 1 and not split_b):
                continue
            ca0, ca1 = (a0, am) if qa == 0 else (am, a1)
            cb0, cb1 = (b0, bm) if qb == 0 else (bm, b1)
            # t at the child's centre, bilinear in the corners' t: orders the search only
            sa = 0.5 * (ca0 + ca1 - 2.0 * a0) / (a1 - a0) if a1 > a0 else 0.5
            sb = 0.5 * (cb0 + cb1 - 2.0 * b0) / (b1 - b0) if b1 > b0 else 0.5
            est = ((1.0 - sa) * (1.0 - sb) * t00 + sa * (1.0 - sb) * t10
                   + (1.0 - sa) * sb * t01 + sa * sb * t11)
            k = top  # insertion: far estimates deeper in the stack
            while k > base and stack[k - 1, 5] < est:
                for f in range(6):
                    stack[k, f] = stack[k - 1, f]
                k -= 1
            stack[k, 0], stack[k, 1], stack[k, 2], stack[k, 3] = ca0, ca1, cb0, cb1
            stack[k, 4] = depth + 1.0
            stack[k, 5] = est
            top += 1
    if not best_t < best:  # (found or not: an accepted hit may have a, b a few ulp below 0)
        return np.inf, -1.0, -1.0, 0, in_band
    return best_t, best_a, best_b, 0, in_band
