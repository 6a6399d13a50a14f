"""Hit search primitives on one sub-patch: the ray as two planes, Newton on the ray,
accepting a crossing (range, piece, trims), reparameterizing a net's rows, and culling by the
control net.

The ray o + t d is the intersection of two planes n1.x = c1 and n2.x = c2 (Kajiya; Martin et
al.). On a rational patch with homogeneous points H = (X, Y, Z, W) the conditions
f_k = n_k.(X, Y, Z) - c_k W = 0 are polynomial in (a, b), so Newton needs no division, and the
projected control points f_k(P_ij) bound f_k over the patch (convex hull, W > 0), which is what
the certified search (tracer/patch_cells.py) uses to discard cells that cannot meet the ray.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from .patch_eval import evaluate, in_piece, piece_params
from .patch_trims import edge_keeps, trimmed_away

_ITER = config.PATCH_NEWTON_ITERATIONS
_MARGIN = config.PATCH_NEWTON_MARGIN
_ZERO = 64 * 2.0 ** -52  # rounding allowance of a projected control point, relative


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
        evaluate(cp, start, m, n, a, b, np.int64(1), basis, out)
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
def _accept(pgeo, sub, a, b, ox, oy, oz, dx, dy, dz, tmin, best, scratch, out):
    """t of a converged Newton point if it is a valid hit nearer than ``best``, else inf."""
    return accept_t(pgeo, sub, a, b, _hit_t(out, ox, oy, oz, dx, dy, dz), tmin, best, scratch,
                    ox, oy, oz, dx, dy, dz)


@njit(cache=True)
def accept_t(pgeo, sub, a, b, t, tmin, best, scratch, ox, oy, oz, dx, dy, dz):
    """t if the crossing at sub-patch parameters (a, b) and ray parameter t is a valid hit
    nearer than ``best`` (in range, inside its piece, not trimmed away), else inf. Near a
    shared edge the edge decides (patch_trims.edge_keeps; scratch.ray holds the ray's
    planes), elsewhere the trim loops. Overwrites scratch.point and scratch.basis."""
    if not (tmin < t < best):
        return np.inf
    if not in_piece(pgeo, sub, a, b, scratch.ray, scratch.basis, scratch.point):
        return np.inf
    if not trims_keep(pgeo, sub, a, b, t, ox, oy, oz, dx, dy, dz, scratch):
        return np.inf
    return t


def trims_keep(pgeo, sub, a, b, t, ox, oy, oz, dx, dy, dz, scratch):
    """Whether the trims of the crossing's surface keep it (the shared edge near one, else
    the trim loops); compiled to ``True`` for records without trims (``pgeo.trims`` None),
    whose kernels then hold no trim code."""
    raise NotImplementedError("only callable from Numba code")


@overload(trims_keep, jit_options={"cache": True})
def _trims_keep(pgeo, sub, a, b, t, ox, oy, oz, dx, dy, dz, scratch):
    if isinstance(pgeo.types[pgeo.fields.index("trims")], types.NoneType):
        def untrimmed(pgeo, sub, a, b, t, ox, oy, oz, dx, dy, dz, scratch):
            return True
        return untrimmed

    def trimmed(pgeo, sub, a, b, t, ox, oy, oz, dx, dy, dz, scratch):
        surface = pgeo.piece_surface[pgeo.sub_piece[sub]]
        if pgeo.surf_loop_start[surface] != pgeo.surf_loop_start[surface + 1]:
            keep = -1
            if pgeo.edge_band.shape[0] > 0:
                keep = edge_keeps(pgeo, surface, sub, a, b, ox + t * dx, oy + t * dy,
                                  oz + t * dz, scratch.ray, scratch)
            if keep == 0:
                return False
            if keep < 0:
                u, v = piece_params(pgeo, sub, a, b)
                if trimmed_away(pgeo, surface, u, v, scratch.trim):
                    return False
        return True
    return trimmed


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def _segment_line(c, deg, fixed, t0, t1, axis, stride, tmp):
    """Reparameterize one column (axis 0) or row (axis 1) of the flat net c to [t0, t1]."""
    line = tmp[0]
    for i in range(deg + 1):
        r = i * stride + fixed if axis == 0 else fixed * stride + i
        for k in range(4):
            line[i, k] = c[r, k]
    if t0 + t1 < 0.0:
        # a cell lying mostly before 0 (a Krawczyk-shrunk cell in the widened margin): [0, t1]
        # first would then extrapolate to t0 / t1 < -1, multiplying the rounding by up to
        # 1 + 2 |t0 / t1| per step (|t0 / t1| reached 70 at degree 11: garbage nets), and
        # divide by zero at t1 = 0; from [t0, 1] the second step interpolates. (Cells whose
        # middle is in [0, 1] keep the usual path and their bits; it costs up to 3 per step.)
        _keep_part(line, deg, t0, False, tmp[1])  # [t0, 1] (t0 < 0: a short extrapolation)
        _keep_part(line, deg, (t1 - t0) / (1.0 - t0), True, tmp[1])  # then [t0, t1]
    else:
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
    if count == 16:
        return _points_miss_body(c, start, 16, ray, ox, oy, oz, dx, dy, dz, tmin, best)
    return _points_miss_body(c, start, count, ray, ox, oy, oz, dx, dy, dz, tmin, best)


@njit(cache=True, inline="always")
def _points_miss_body(c, start, count, ray, ox, oy, oz, dx, dy, dz, tmin, best):
    """The body of :func:`ray_planes` (inlined, so constant degrees unroll its loops)."""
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

