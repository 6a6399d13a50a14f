"""Numba kernels for parametric patches: evaluation, Newton on the ray, the subdivision
fallback, trims, normals and curvature.

The ray o + t d is the intersection of two planes n1.x = c1 and n2.x = c2 (Kajiya; Martin et
al.). On a rational patch with homogeneous points H = (X, Y, Z, W) the conditions
f_k = n_k.(X, Y, Z) - c_k W = 0 are polynomial in (a, b), so Newton needs no division, and the
projected control points f_k(P_ij) bound f_k over the patch (convex hull, W > 0), which is what
the fallback uses to discard cells that cannot meet the ray.

``pgeo`` is the tuple from :func:`patch_tuple` (the order matters).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from .borrow import borrowed, keep_alive

_MAXD = config.PATCH_MAX_DEGREE + 1
_ITER = config.PATCH_NEWTON_ITERATIONS
_MARGIN = config.PATCH_NEWTON_MARGIN
_NUDGE = config.PATCH_POLE_NUDGE
_ZERO = 64 * 2.0 ** -52  # rounding allowance of a projected control point, relative

PIECE_AFFINE, PIECE_TRIANGLE = 0, 1


def patch_tuple(p):
    """The arrays of a PatchArrays in the order the kernels unpack them."""
    return (p.sub_cp, p.sub_start, p.sub_deg, p.sub_piece, p.sub_dom, p.piece_kind,
            p.piece_domain, p.piece_surface, p.surf_loop_start, p.loop_seg_start,
            p.seg_cp_start, p.seg_cp, p.piece_patch, p.box_frame, p.box_nbr_start, p.box_nbr,
            p.sub_wide, p.grid, p.grid_keys, p.grid_boxes)


@njit(cache=True)
def new_patch_scratch():
    """Per-thread work arrays: basis values (3 x 2 rows), cells for the fallback, trim curve
    work, the ray as two planes, and a point with its derivatives (6 x 4)."""
    basis = np.zeros((6, _MAXD))
    cell = np.zeros((1, 1, 1, 4))  # (unused slots: the cell search has its own, patch_cells)
    stack = np.zeros((1, 5))
    trim = np.zeros((2 * 64 + 4, 2, _MAXD))
    return basis, cell, stack, trim, np.zeros(8), np.zeros((6, 4))


@njit(cache=True)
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


@njit(cache=True)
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
def ray_planes(dx, dy, dz):
    """Two unit normals spanning the plane across the unit direction d."""
    if abs(dx) > abs(dz):
        ax, ay, az = -dy, dx, 0.0
    else:
        ax, ay, az = 0.0, -dz, dy
    k = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax * k, ay * k, az * k
    bx, by, bz = dy * az - dz * ay, dz * ax - dx * az, dx * ay - dy * ax
    return ax, ay, az, bx, by, bz


@njit(cache=True)
def newton(cp, start, m, n, a, b, lo_a, hi_a, lo_b, hi_b, ray, tol, basis, out):
    """Newton on f1 = f2 = 0 from (a, b); returns (converged, a, b).

    Fails when an iterate leaves [lo_a, hi_a] x [lo_b, hi_b] or the residual grows for
    three steps running. ``ray`` = (n1x, n1y, n1z, c1, n2x, n2y, n2z, c2).
    """
    prev = np.inf
    worse = 0
    done = 0
    step = np.inf
    for _ in range(_ITER):
        evaluate(cp, start, m, n, a, b, 1, basis, out)
        w = out[0, 3]
        if not w > 0.0:
            return False, a, b
        f1 = ray[0] * out[0, 0] + ray[1] * out[0, 1] + ray[2] * out[0, 2] - ray[3] * w
        f2 = ray[4] * out[0, 0] + ray[5] * out[0, 1] + ray[6] * out[0, 2] - ray[7] * w
        res = math.sqrt(f1 * f1 + f2 * f2) / w
        if res <= tol:
            done += 1
            # steps past the tolerance until they stop shrinking: full precision (a grazing
            # ray's t moves by the residual over the sine of its angle)
            if done >= 2 and (step <= 1e-15 or done >= 5):
                return True, a, b
        if res >= prev:
            worse += 1
            if worse >= 3:
                return False, a, b
        else:
            worse = 0
        prev = res
        j11 = ray[0] * out[1, 0] + ray[1] * out[1, 1] + ray[2] * out[1, 2] - ray[3] * out[1, 3]
        j12 = ray[0] * out[2, 0] + ray[1] * out[2, 1] + ray[2] * out[2, 2] - ray[3] * out[2, 3]
        j21 = ray[4] * out[1, 0] + ray[5] * out[1, 1] + ray[6] * out[1, 2] - ray[7] * out[1, 3]
        j22 = ray[4] * out[2, 0] + ray[5] * out[2, 1] + ray[6] * out[2, 2] - ray[7] * out[2, 3]
        det = j11 * j22 - j12 * j21
        if det == 0.0 or not math.isfinite(det):
            return done > 0, a, b
        da = (f1 * j22 - f2 * j12) / det
        db = (j11 * f2 - j21 * f1) / det
        step = abs(da) + abs(db)
        a -= da
        b -= db
        if not (lo_a <= a <= hi_a and lo_b <= b <= hi_b):
            return False, a, b
    return done > 0, a, b


@njit(cache=True)
def _hit_t(out, ox, oy, oz, dx, dy, dz):
    w = out[0, 3]
    return (out[0, 0] / w - ox) * dx + (out[0, 1] / w - oy) * dy + (out[0, 2] / w - oz) * dz


@njit(cache=True)
def piece_params(pgeo, sub, a, b):
    """Sub-patch parameters (a, b) -> the user's (u, v) of the patch it came from."""
    sub_piece, sub_dom, piece_kind, piece_domain = pgeo[3], pgeo[4], pgeo[5], pgeo[6]
    piece = sub_piece[sub]
    d = sub_dom[sub]
    s = d[0] + (d[1] - d[0]) * a
    t = d[2] + (d[3] - d[2]) * b
    if piece_kind[piece] == PIECE_TRIANGLE:
        return s * (1.0 - t), s * t
    pd = piece_domain[piece]
    return pd[0] + (pd[1] - pd[0]) * s, pd[2] + (pd[3] - pd[2]) * t


@njit(cache=True)
def _in_piece(pgeo, sub, a, b):
    """Whether sub-patch parameters (a, b) fall inside the piece the sub-patch belongs to."""
    d = pgeo[4][sub]
    s = d[0] + (d[1] - d[0]) * a
    t = d[2] + (d[3] - d[2]) * b
    eps = 1e-12
    return -eps <= s <= 1.0 + eps and -eps <= t <= 1.0 + eps


# -- trims ---------------------------------------------------------------------------------

@njit(cache=True)
def _crossings(seg_cp, c0, deg, u, v, work):
    """Crossings of the segment (homogeneous (wu, wv, w) Bezier, degree deg) with the ray
    from (u, v) towards +u: the places where the predicate v(s) >= v changes, located by
    Bernstein sign changes and bisection. Judging "above" with >= on the closed curve counts a
    crossing through a joint between segments exactly once, with no half-open special case."""
    count = 0
    top = 0
    for i in range(deg + 1):
        work[0, 0, i] = seg_cp[c0 + i, 1] - v * seg_cp[c0 + i, 2]
        work[0, 1, i] = 0.0
    # stack entries hold coefficients of g on a sub-interval; s-range kept alongside
    ranges = np.empty((work.shape[0], 2))
    ranges[0, 0], ranges[0, 1] = 0.0, 1.0
    top = 1
    while top > 0:
        top -= 1
        g = work[top, 0]
        s0, s1 = ranges[top, 0], ranges[top, 1]
        changes = 0
        for i in range(deg):
            if (g[i] < 0.0) != (g[i + 1] < 0.0):
                changes += 1
        if changes == 0:
            continue
        if changes == 1 or s1 - s0 < 1e-13 or top + 2 >= work.shape[0]:
            if (g[0] < 0.0) == (g[deg] < 0.0):
                continue  # one sign change inside but equal end signs: no crossing
            lo, hi = s0, s1
            glo = g[0]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                val = _curve_value(seg_cp, c0, deg, mid, 1, v)
                if (val < 0.0) == (glo < 0.0):
                    lo = mid
                else:
                    hi = mid
            s = 0.5 * (lo + hi)
            wu = _curve_value(seg_cp, c0, deg, s, 0, u)
            if wu > 0.0:
                count += 1
            continue
        # de Casteljau split at the middle into two children on the stack
        left = work[top, 1]
        tmp = work[top + 1, 0]
        for i in range(deg + 1):
            tmp[i] = g[i]
        right = work[top + 1, 1]
        for r in range(deg + 1):
            left[r] = tmp[0]
            right[deg - r] = tmp[deg - r]
            for i in range(deg - r):
                tmp[i] = 0.5 * (tmp[i] + tmp[i + 1])
        sm = 0.5 * (s0 + s1)
        for i in range(deg + 1):
            work[top, 0, i] = left[i]
            work[top + 1, 0, i] = right[i]
        ranges[top, 0], ranges[top, 1] = s0, sm
        ranges[top + 1, 0], ranges[top + 1, 1] = sm, s1
        top += 2
    return count


@njit(cache=True)
def _curve_value(seg_cp, c0, deg, s, axis, value):
    """(axis coordinate - value) * w of the homogeneous segment at s (de Casteljau sign)."""
    total = 0.0
    coef = 1.0
    # Bernstein sum with running binomials; degrees are small (<= PATCH_MAX_DEGREE)
    for i in range(deg + 1):
        if i > 0:
            coef = coef * (deg - i + 1) / i
        total += coef * s ** i * (1.0 - s) ** (deg - i) * (
            seg_cp[c0 + i, axis] - value * seg_cp[c0 + i, 2])
    return total


@njit(cache=True)
def trimmed_away(pgeo, surface, u, v, work):
    """Whether (u, v) is outside the surface's trim region (even-odd rule over its loops)."""
    surf_loop_start, loop_seg_start, seg_cp_start, seg_cp = pgeo[8], pgeo[9], pgeo[10], pgeo[11]
    l0, l1 = surf_loop_start[surface], surf_loop_start[surface + 1]
    if l0 == l1:
        return False
    count = 0
    for loop in range(l0, l1):
        for seg in range(loop_seg_start[loop], loop_seg_start[loop + 1]):
            c0 = seg_cp_start[seg]
            deg = seg_cp_start[seg + 1] - c0 - 1
            count += _crossings(seg_cp, c0, deg, u, v, work)
    return count % 2 == 0


# -- hits ----------------------------------------------------------------------------------

@njit(cache=True)
def _accept(pgeo, sub, a, b, ox, oy, oz, dx, dy, dz, tmin, best, scratch, out):
    """t of a converged Newton point if it is a valid hit nearer than ``best``, else inf."""
    return accept_t(pgeo, sub, a, b, _hit_t(out, ox, oy, oz, dx, dy, dz), tmin, best, scratch)


@njit(cache=True)
def accept_t(pgeo, sub, a, b, t, tmin, best, scratch):
    """t if the crossing at sub-patch parameters (a, b) and ray parameter t is a valid hit
    nearer than ``best`` (in range, inside its piece, not trimmed away), else inf."""
    if not _in_piece(pgeo, sub, a, b):
        return np.inf
    if not (tmin < t < best):
        return np.inf
    surface = pgeo[7][pgeo[3][sub]]
    if pgeo[8][surface] != pgeo[8][surface + 1]:
        u, v = piece_params(pgeo, sub, a, b)
        if trimmed_away(pgeo, surface, u, v, scratch[3]):
            return np.inf
    return t


@njit(cache=True)
def _keep_part(line, deg, t, left, work):
    """de Casteljau at t on line[0..deg] in place, keeping the part before t (left) or after."""
    for q in range(deg + 1):
        edge = 0 if left else deg - q
        for k in range(4):
            work[q if left else deg - q, k] = line[edge, k]
        for i in range(deg - q):
            for k in range(4):
                line[i, k] = (1.0 - t) * line[i, k] + t * line[i + 1, k]
    for i in range(deg + 1):
        for k in range(4):
            line[i, k] = work[i, k]


@njit(cache=True)
def _segment_line(c, deg, fixed, t0, t1, axis, stride, tmp):
    """Reparameterize one column (axis 0) or row (axis 1) of the flat net c to [t0, t1]."""
    line = tmp[0]
    for i in range(deg + 1):
        r = i * stride + fixed if axis == 0 else fixed * stride + i
        for k in range(4):
            line[i, k] = c[r, k]
    if t1 != 1.0:
        _keep_part(line, deg, t1, True, tmp[1])  # [0, t1] (extrapolated when t1 > 1)
    if t0 != 0.0:
        _keep_part(line, deg, t0 / t1, False, tmp[1])  # then [t0, t1]
    for i in range(deg + 1):
        r = i * stride + fixed if axis == 0 else fixed * stride + i
        for k in range(4):
            c[r, k] = line[i, k]


@njit(cache=True)
def points_miss(c, start, count, ray, ox, oy, oz, dx, dy, dz, tmin, best):
    """Whether control points c[start:start + count] prove that the ray cannot meet their
    patch (or cell) in (tmin, best).

    Seen along the ray the patch projects into the convex hull of its projected control points
    (W > 0); the ray is the origin of that plane. It is out if a line through the
    origin separates it from all of them: tried along the two ray planes, towards the points'
    centroid and along their minor principal axis (silhouette cells project to thin slivers
    whose bounding box holds the origin though the sliver does not). And out if every point
    lies before tmin or beyond best along the ray.
    """
    pos1 = neg1 = pos2 = neg2 = False
    near = far = False
    do = dx * ox + dy * oy + dz * oz
    sx = sy = sxx = sxy = syy = 0.0
    for row in range(start, start + count):
        x, y, z, w = c[row, 0], c[row, 1], c[row, 2], c[row, 3]
        f1 = ray[0] * x + ray[1] * y + ray[2] * z - ray[3] * w
        f2 = ray[4] * x + ray[5] * y + ray[6] * z - ray[7] * w
        tw = dx * x + dy * y + dz * z - do * w
        # rounding: a ray through a control point (a corner on the ray) must not be culled
        e = _ZERO * (abs(x) + abs(y) + abs(z) + (abs(ray[3]) + abs(ray[7]) + abs(do)) * w)
        pos1 |= f1 >= -e
        neg1 |= f1 <= e
        pos2 |= f2 >= -e
        neg2 |= f2 <= e
        near |= tw < best * w + e
        far |= tw > tmin * w - e
        g1, g2 = f1 / w, f2 / w
        sx += g1
        sy += g2
        sxx += g1 * g1
        sxy += g1 * g2
        syy += g2 * g2
    if not (pos1 and neg1 and pos2 and neg2 and near and far):
        return True
    mx, my = sx / count, sy / count
    cxx, cxy, cyy = sxx / count - mx * mx, sxy / count - mx * my, syy / count - my * my
    # minor axis of the 2x2 covariance, oriented towards the centroid
    half = 0.5 * (cxx - cyy)
    theta = 0.5 * math.atan2(2.0 * cxy, 2.0 * half) if (cxy != 0.0 or half != 0.0) else 0.0
    ex, ey = -math.sin(theta), math.cos(theta)
    if ex * mx + ey * my < 0.0:
        ex, ey = -ex, -ey
    for k in range(2):
        if k == 1:
            ex, ey = mx, my  # towards the centroid
        if ex == 0.0 and ey == 0.0:
            continue
        separated = True
        norm = math.sqrt(ex * ex + ey * ey)
        for row in range(start, start + count):
            x, y, z, w = c[row, 0], c[row, 1], c[row, 2], c[row, 3]
            f1 = ray[0] * x + ray[1] * y + ray[2] * z - ray[3] * w
            f2 = ray[4] * x + ray[5] * y + ray[6] * z - ray[7] * w
            e = _ZERO * (abs(x) + abs(y) + abs(z) + (abs(ray[3]) + abs(ray[7])) * w)
            if ex * f1 + ey * f2 <= e * norm:
                separated = False
                break
        if separated:
            return True
    return False


@njit(cache=True)
def box_interval(frame, ox, oy, oz, dx, dy, dz, grow):
    """(t_in, t_out) of the ray through an oriented box grown by ``grow`` (slab test)."""
    t0, t1 = -np.inf, np.inf
    rx, ry, rz = ox - frame[0], oy - frame[1], oz - frame[2]
    for k in range(3):
        ax, ay, az = frame[3 + 3 * k], frame[4 + 3 * k], frame[5 + 3 * k]
        half = frame[12 + k] + grow
        o = rx * ax + ry * ay + rz * az
        dd = dx * ax + dy * ay + dz * az
        if dd == 0.0:
            if abs(o) > half:
                return np.inf, -np.inf
            continue
        a = (-half - o) / dd
        b = (half - o) / dd
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
    return t0, t1


@njit(cache=True)
def patch_normal(pgeo, sub, a, b, scratch, out):
    """Unit S_a x S_b at (a, b) (same orientation as S_u x S_v); at a pole, the limit normal
    taken a little way towards the sub-patch's centre."""
    sub_cp, sub_start, sub_deg = pgeo[0], pgeo[1], pgeo[2]
    m, n = sub_deg[sub, 0], sub_deg[sub, 1]
    start = sub_start[sub]
    for attempt in range(4):
        evaluate(sub_cp, start, m, n, a, b, 1, scratch[0], out)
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
    sub_cp, sub_start, sub_deg = pgeo[0], pgeo[1], pgeo[2]
    m, n = sub_deg[sub, 0], sub_deg[sub, 1]
    evaluate(sub_cp, sub_start[sub], m, n, a, b, 2, scratch[0], out)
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
    gauss = (l_ * n_ - m_ * m_) / den
    mean = (e * n_ - 2.0 * f * m_ + g * l_) / (2.0 * den)
    return gauss, mean


@njit(nogil=True, cache=True)
def hit_details(rays, best_sub, best_a, best_b, pgeo, normal, uv, patch, curvature):
    """Normal, (u, v), patch id and curvature of each found hit."""
    owner = new_patch_scratch()
    scratch = borrowed(owner)
    out = scratch[5]
    pgeo = borrowed(pgeo)
    for k in range(rays.shape[0]):
        r = rays[k]
        sub = best_sub[r]
        if sub < 0:
            continue
        a, b = best_a[r], best_b[r]
        nx, ny, nz = patch_normal(pgeo, sub, a, b, scratch, out)
        normal[r, 0], normal[r, 1], normal[r, 2] = nx, ny, nz
        u, v = piece_params(pgeo, sub, a, b)
        uv[r, 0], uv[r, 1] = u, v
        patch[r] = pgeo[12][pgeo[3][sub]]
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
        kg, km = patch_curvature(pgeo, subs[k], a[k], b[k], scratch, scratch[5])
        out[k, 0], out[k, 1] = kg, km
    keep_alive(owner)


@njit(cache=True)
def box_cells(lo, hi, grid):
    """(key, box) of every uniform-grid cell each box's bounds [lo, hi] touch, sorted by key
    (grid = (base x, y, z, cell size)): the point lookup of :func:`boxes_holding`."""
    n = lo.shape[0]
    count = 0
    for i in range(n):
        c = 1
        for k in range(3):
            c *= int((hi[i, k] - grid[k]) / grid[3]) - int((lo[i, k] - grid[k]) / grid[3]) + 1
        count += c
    keys = np.empty(count, dtype=np.int64)
    owner = np.empty(count, dtype=np.int64)
    q = 0
    for i in range(n):
        a0, a1 = int((lo[i, 0] - grid[0]) / grid[3]), int((hi[i, 0] - grid[0]) / grid[3])
        b0, b1 = int((lo[i, 1] - grid[1]) / grid[3]), int((hi[i, 1] - grid[1]) / grid[3])
        c0, c1 = int((lo[i, 2] - grid[2]) / grid[3]), int((hi[i, 2] - grid[2]) / grid[3])
        for x in range(a0, a1 + 1):
            for y in range(b0, b1 + 1):
                for z in range(c0, c1 + 1):
                    keys[q] = (x * 2097152 + y) * 2097152 + z
                    owner[q] = i
                    q += 1
    order = np.argsort(keys, kind="mergesort")
    return keys[order], owner[order]


@njit(cache=True)
def overlap_pairs(lo, hi, cell):
    """(a, b) index pairs (a < b) of boxes whose bounds [lo, hi] overlap, found through a
    uniform grid of the given cell size (each box listed in every cell it touches), so the work
    grows with the number of boxes, not with their square."""
    grid = np.empty(4)
    for k in range(3):
        grid[k] = lo[:, k].min()
    grid[3] = cell
    keys, owner = box_cells(lo, hi, grid)
    n = lo.shape[0]
    count = keys.shape[0]
    cap = 16 * n + 16
    pa = np.empty(cap, dtype=np.int64)
    pb = np.empty(cap, dtype=np.int64)
    m = 0
    start = 0
    while start < count:
        end = start
        while end < count and keys[end] == keys[start]:
            end += 1
        for u in range(start, end):
            i = owner[u]
            for v in range(u + 1, end):
                j = owner[v]
                if lo[j, 0] <= hi[i, 0] and hi[j, 0] >= lo[i, 0] and lo[j, 1] <= hi[i, 1] \
                        and hi[j, 1] >= lo[i, 1] and lo[j, 2] <= hi[i, 2] \
                        and hi[j, 2] >= lo[i, 2]:
                    if m == cap:
                        cap *= 2
                        a2 = np.empty(cap, dtype=np.int64)
                        b2 = np.empty(cap, dtype=np.int64)
                        a2[:m] = pa[:m]
                        b2[:m] = pb[:m]
                        pa, pb = a2, b2
                    pa[m] = min(i, j)
                    pb[m] = max(i, j)
                    m += 1
        start = end
    return pa[:m], pb[:m]


@njit(cache=True)
def cell_range(keys, grid, px, py, pz):
    """[start, end) of the entries of ``keys`` in the grid cell holding the point (empty when
    the point lies outside the grid)."""
    cx, cy, cz = (px - grid[0]) / grid[3], (py - grid[1]) / grid[3], (pz - grid[2]) / grid[3]
    if not (0.0 <= cx < 2097151.0 and 0.0 <= cy < 2097151.0 and 0.0 <= cz < 2097151.0):
        return 0, 0
    key = (int(cx) * 2097152 + int(cy)) * 2097152 + int(cz)
    start = np.searchsorted(keys, key)
    end = start
    while end < keys.shape[0] and keys[end] == key:
        end += 1
    return start, end


@njit(cache=True)
def box_holds(frame, px, py, pz, grow):
    """Whether the oriented box ``frame`` (grown by ``grow``) holds the point."""
    rx, ry, rz = px - frame[0], py - frame[1], pz - frame[2]
    for k in range(3):
        o = rx * frame[3 + 3 * k] + ry * frame[4 + 3 * k] + rz * frame[5 + 3 * k]
        if abs(o) > frame[12 + k] + grow:
            return False
    return True
