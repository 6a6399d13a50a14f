"""Roots of one polynomial along one ray: the interval mapped to [0, 1], composed exactly,
split where the composition is ill-conditioned, solved by Sturm sequences.

Shared by the scene kernels (tracer/kernels.py: nearest hit, shadow rays) and the solid
regions (tracer/region.py: every root, to track inside and outside).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from ..geometry.implicit import compose
from ..solvers.certify import certify_first_root
from ..solvers.sturm import (
    _BINOMIAL,
    all_roots,
    bernstein_isolate,
    bernstein_row_margin,
    bernstein_split,
    first_root,
    has_root,
    isolated_first_root,
)
from .records import new_trace_scratch

_MAX_DEPTH = config.MAX_SUBDIVISION_DEPTH
_CONDITION = config.SUBDIVIDE_CONDITION
_LOSS = config.COMPOSE_LOSS_ULPS
_SPLIT_DEPTH = config.BERNSTEIN_SPLIT_DEPTH
_EPS = np.finfo(np.float64).eps
_WINDOW = config.CERTIFY_WINDOW


@njit(cache=True)
def _certified(exps, abs_coefs, start, end, g, n, root, scratch):
    """Whether certify.py proves the piece's first root (``root`` in [0, 1], or -1 for none)
    for every polynomial within the composition's error bound of g.

    The bound: the composition run on |c|, |o|, |d| (no cancellation) times the number of
    rounding steps a coefficient passes through (the nested Horner scheme's multiplications
    and additions, and the rounding of the piece's o and d)."""
    bound, ao, ad = scratch.error_bound, scratch.abs_o, scratch.abs_d
    o2, d2 = scratch.o, scratch.d
    for a in range(3):
        ao[a], ad[a] = abs(o2[a]), abs(d2[a])
    m = compose(exps, abs_coefs, start, end, ao, ad, bound, scratch.gy, scratch.gz)
    steps = 2.0 * (end - start) + 4.0 * m + 16.0
    for i in range(n + 1):
        bound[i] = bound[i] * steps * _EPS if i <= m else 0.0
    return certify_first_root(g, bound, n, root, scratch.cert_rows, scratch.cert_info)


def abs_by_degree(arrays, coefs: np.ndarray) -> np.ndarray:
    """(polys, MAX_DEGREE + 1): each traced polynomial's sum of |c| over its terms of each
    total degree, ``coefs`` the kernels' (scaled: :func:`axis_scales`) coefficients (for
    :func:`_abs_sum_bound`; built once per scene, kernels.scene_record)."""
    table = np.zeros((arrays.poly_start.shape[0] - 1, config.MAX_DEGREE + 1))
    for p in range(table.shape[0]):
        lo, hi = arrays.poly_start[p], arrays.poly_start[p + 1]
        np.add.at(table[p], arrays.exps[lo:hi].sum(axis=1), np.abs(coefs[lo:hi]))
    return table


#: bits by which scaling the variables must narrow a polynomial's spread of coefficient
#: exponents before it is used (below it every scene keeps its own coefficients, bit for bit)
_SCALE_GAIN_BITS = 64


def axis_scales(arrays, eligible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(per poly the power of two (sx, sy, sz) its variables are scaled by, the coefficients
    of the scaled polynomials) for the kernels (kernels.scene_record).

    Polynomial p of ``eligible`` is traced as F(X, Y, Z) = f(X / sx, Y / sy, Z / sz), its
    rays as (sx ox + t sx dx, ...): the same t, and exact (powers of two), so F's composition
    along a ray is f's, rounding included, wherever no coefficient underflows.
    The exponents come from a least-squares fit of the coefficients' binary exponents by
    e + a i + b j + c k, and are used only where they narrow the spread of exponents by
    _SCALE_GAIN_BITS or more: `(1e5 x)^12 + y^12 + z^12 - 1` spreads 200 bits (the slab
    |x| < 1e-5 is a unit one in X = 2^17 x), and its root bound then cuts each ray to the slab
    (in f's own coordinates the bound's error terms, of order eps, swamp the 1e-60 terms). A
    scene whose coefficients are all within 2^64 of each other keeps them as they are."""
    npoly = arrays.poly_start.shape[0] - 1
    scale = np.ones((max(npoly, 1), 3))
    coefs = arrays.coefs  # copied only if some polynomial is scaled
    for p in range(npoly):
        lo, hi = arrays.poly_start[p], arrays.poly_start[p + 1]
        c, e = arrays.coefs[lo:hi], arrays.exps[lo:hi]
        keep = c != 0.0
        if not eligible[p] or keep.sum() < 2:
            continue
        bits = np.frexp(np.abs(c[keep]))[1].astype(np.float64)
        spread = bits.max() - bits.min()
        if spread < _SCALE_GAIN_BITS:
            continue
        design = np.column_stack([np.ones(bits.size), e[keep].astype(np.float64)])
        fit = np.linalg.lstsq(design, bits, rcond=None)[0]
        k = np.round(fit[1:]).astype(np.int64)
        shift = -(e @ k)  # each term's exponent change, exact: C = c 2^shift
        scaled = np.frexp(np.abs(c[keep]))[1] + shift[keep]
        if spread - (scaled.max() - scaled.min()) < _SCALE_GAIN_BITS:
            continue
        new = np.ldexp(c, shift)
        size = np.abs(new[keep])
        if np.any(size < 2.0 ** -1000) or np.any(size > 2.0 ** 1000):  # (rounding is kept)
            continue
        if coefs is arrays.coefs:
            coefs = coefs.copy()
        coefs[lo:hi] = new
        scale[p] = np.ldexp(1.0, k)
    return scale, coefs


#: how many times its extent a quadric's clip must be before rays are cut to the root bound
_QUADRIC_LOOSE = 32.0


def _degree(exps, start: int, end: int) -> int:
    return int(exps[start:end].sum(axis=1).max()) if end > start else 0


def bound_settings(arrays, abs_table, scale):
    """(per poly: when to cut a ray to its root bound, the centre of the bound; the camera's
    far as a 1-array) for the kernels (:func:`ray_bound`).

    The first is 0 for unclipped surfaces (always), the length above which a ray's clip
    interval is cut for surfaces whose clip is more than 4 times their extent seen from its
    centre (estimated from the root bounds of 26 lines through it; 32 times for quadrics), and
    -1 (never: a tight clip is cheaper than the bound's composition) otherwise. A polynomial
    traced with scaled variables (``scale``: :func:`axis_scales`) is always cut, the centre
    scaled with it: its clip is loose in the scaled coordinates, where the bound is taken."""
    from ..layout import C_FAR, CLIP_BOX, CLIP_NONE, CLIP_SPHERE

    npoly = arrays.poly_start.shape[0] - 1
    when = np.full(npoly, -1.0)
    centre = np.zeros((max(npoly, 1), 3))
    scratch = new_trace_scratch()
    dirs = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                     if (i, j, k) != (0, 0, 0)], dtype=np.float64)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for p in range(npoly):
        s = arrays.poly_surface[p]
        kind, clip = arrays.surf_clip_kind[s], arrays.surf_clip[s]
        if arrays.poly_mult[p] == 0:
            continue  # a region's cap: no polynomial of its own
        if kind == CLIP_NONE:
            when[p] = 0.0
            continue
        if kind == CLIP_BOX:
            centre[p] = 0.5 * (clip[:3] + clip[3:6])
            size = float(np.linalg.norm(clip[3:6] - clip[:3]))
        elif kind == CLIP_SPHERE:
            centre[p] = clip[:3]
            size = 2.0 * float(clip[3])
        else:
            continue
        if np.any(scale[p] != 1.0):
            when[p] = 0.0
            centre[p] = centre[p] * scale[p]
            continue
        extent = 0.0
        for d in dirs:
            c = centre[p]
            _, b = root_bound(arrays.exps, arrays.coefs, abs_table[p], arrays.poly_start[p],
                              arrays.poly_start[p + 1], c[0], c[1], c[2], d[0], d[1], d[2],
                              c[0], c[1], c[2], scratch)
            extent = max(extent, b)
        # a quadric's composition on a long interval is as well-conditioned as on a short
        # one, so the bound's extra composition pays only for much looser clips (figure_1's
        # sphere in a box 8 times its size: 11% more CPU cut than not, same pixels)
        loose = _QUADRIC_LOOSE if _degree(arrays.exps, arrays.poly_start[p],
                                          arrays.poly_start[p + 1]) <= 2 else 4.0
        if loose * extent < size:
            when[p] = loose * extent
    return when, centre, np.array([arrays.camera[C_FAR]])


@njit(cache=True, inline='always')
def _abs_sum_bound(abs_degree, n, o2, d2):
    """An upper bound on F(|o2| + |d2|), F = f with every coefficient |c| (the sum of the
    coefficients of the composition run on |c|, |o|, |d|): sum_k A_k u^k with A_k the
    |coefficients| of total degree k summed and u the largest |o2_a| + |d2_a|. O(degree)."""
    u = max(abs(o2[0]) + abs(d2[0]), abs(o2[1]) + abs(d2[1]), abs(o2[2]) + abs(d2[2]))
    v = 0.0
    for k in range(n, -1, -1):
        v = v * u + abs_degree[k]
    return v


@njit(cache=True)
def _abs_value(exps, abs_coefs, start, end, o2, d2, powers):
    """F(|o2| + |d2|) itself, by power tables (O(terms)): the sum of the coefficients of the
    composition on |c|, |o|, |d|, each an upper bound of a coefficient's rounding error once
    multiplied by the count of rounding steps."""
    x = abs(o2[0]) + abs(d2[0])
    y = abs(o2[1]) + abs(d2[1])
    z = abs(o2[2]) + abs(d2[2])
    top = 0
    for t in range(start, end):
        top = max(top, exps[t, 0], exps[t, 1], exps[t, 2])
    px, py, pz = powers[0], powers[1], powers[2]
    px[0], py[0], pz[0] = 1.0, 1.0, 1.0
    for i in range(1, top + 1):
        px[i] = px[i - 1] * x
        py[i] = py[i - 1] * y
        pz[i] = pz[i - 1] * z
    total = 0.0
    for t in range(start, end):
        total += abs_coefs[t] * px[exps[t, 0]] * py[exps[t, 1]] * pz[exps[t, 2]]
    return total


@njit(cache=True, inline='always')
def _screen(exps, abs_coefs, abs_degree, start, end, g, n, o2, d2, powers, rows, isolate):
    """The Bernstein filter with the composition's own error, and its loss of precision.

    Returns (no root, lossy, a root for sure, the isolation's three values, err). g was composed in
    floating point from f: each coefficient is off from the exact one (of the rounded ray and
    the rounded f) by at most ``steps`` x eps x the same coefficient composed on |c|, |o|, |d|
    (see _certified); summed, at most err = steps x eps x F(|o2| + |d2|), a bound on |g(s) -
    G(s)| on [0, 1] and on every Bernstein coefficient's error. So the piece has no root when
    every Bernstein coefficient keeps one sign by more than err (beyond its conversion's
    rounding). Dense polynomials with huge coefficients cancel: x^40-type sums of thousands of
    terms on a long piece leave g's coefficients 1e18 times smaller than err, and the plain
    filter (rounding of the conversion only) culled pieces with roots. ``lossy``: err is more
    than COMPOSE_LOSS_ULPS ulps of g's coefficient norm, so g is not accurate enough for a Sturm
    sequence (the caller halves the piece, where the cancellation is smaller, or doubts it).

    The O(degree) bound by total degree decides most pieces; F itself (O(terms)) is
    evaluated only where that bound is not enough. A piece the filter does not cull and g
    is accurate on is tried again on its halves, quarters, ... (sturm.bernstein_split, with
    the same err): a miss that passes close to the surface ends there, without a Sturm
    sequence; and a sign change of g beyond err between two points of the piece proves a
    root (the third value: shadow rays need no more). With ``isolate`` (camera rays) the
    same pieces count the roots instead (sturm.bernstein_isolate, Descartes' rule): the last
    three values are their number (0: not decided) and the interval where first_root's
    bisection would stop, so that ray_root needs no Sturm sequence for them."""
    margin = bernstein_row_margin(g, n, rows[0])
    steps = (2.0 * (end - start) + 5.0 * n + 24.0) * _EPS
    err = steps * _abs_sum_bound(abs_degree, n, o2, d2)
    if margin > err:
        return True, False, False, 0, 0.0, 0.0, err
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
    if not (margin <= 0.0 and err <= _LOSS * _EPS * size):
        err = steps * _abs_value(exps, abs_coefs, start, end, o2, d2, powers)
        if margin > err:
            return True, False, False, 0, 0.0, 0.0, err
        if err > _LOSS * _EPS * size:
            return False, True, False, 0, 0.0, 0.0, err
    if isolate:
        verdict, count, a, b = bernstein_isolate(g, n, err, rows, _SPLIT_DEPTH)
        return verdict == 1, False, False, count if verdict == 2 else 0, a, b, err
    verdict = bernstein_split(g, n, err, rows, _SPLIT_DEPTH)
    return verdict > 0, False, verdict < 0, 0, 0.0, 0.0, err


@njit(cache=True)
def root_bound(exps, coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, cx, cy, cz,
               scratch):
    """(tc, S): every root t of f(o + t d) lies in [tc - S, tc + S] (S = inf: no bound;
    S < 0: no root at all). tc is the ray's point nearest c (the clip's centre, or the origin).

    G(s) = f(p + s d), p the point at tc, is composed in floating point, each coefficient with
    the error bound steps x eps x sum_j A_j C(j, k) U^(j-k) V^k (A_j: |c| summed over total
    degree j; U, V: the largest |p_a|, |d_a|), an upper bound of the composition on |c|,
    |p|, |d|. The leading coefficient is the highest one certainly non-zero; if a higher one
    may be non-zero, there is no bound. Then Fujiwara's bound
    |s| <= 2 max_k (|g_k| / |g_m|)^(1/(m-k)) (the constant term halved), with every |g_k|
    enlarged and |g_m| reduced by its error bound. A root bound of the composed polynomial,
    not a box of the surface: it needs no compactness (planes, cylinders and hyperboloids get
    one too, along each ray), costs one composition, and is tight where it matters, on rays
    that pass near the surface.

    A direction far from unit length (a polynomial traced with scaled variables:
    :func:`axis_scales`) is first scaled by a power of two, exactly, and the bound scaled
    back; a composition that overflows gives no bound."""
    v = max(abs(dx), abs(dy), abs(dz))
    if not (v > 0.0 and v < np.inf):
        return 0.0, np.inf
    unit = 1.0  # d is taken as unit x d, and its parameter t as t / unit
    if v > 65536.0 or v < 1.0 / 65536.0:
        unit = 2.0 ** -math.floor(math.log2(v))
        dx, dy, dz = dx * unit, dy * unit, dz * unit
    g, gy, gz, o2, d2 = scratch.g, scratch.gy, scratch.gz, scratch.o, scratch.d
    dd = dx * dx + dy * dy + dz * dz
    tc = ((cx - ox) * dx + (cy - oy) * dy + (cz - oz) * dz) / dd
    o2[0], o2[1], o2[2] = ox + tc * dx, oy + tc * dy, oz + tc * dz
    d2[0], d2[1], d2[2] = dx, dy, dz
    n = compose(exps, coefs, start, end, o2, d2, g, gy, gz)
    u = max(abs(o2[0]), abs(o2[1]), abs(o2[2]))
    v = max(abs(dx), abs(dy), abs(dz))
    steps = (2.0 * (end - start) + 5.0 * n + 24.0) * _EPS
    err = scratch.error_bound
    for i in range(n + 1):
        b = 0.0
        for j in range(n, i - 1, -1):
            b = b * u + abs_degree[j] * _BINOMIAL[j, i]
        err[i] = steps * b * v ** i
    for i in range(n + 1):
        if not (abs(g[i]) < np.inf and err[i] < np.inf):
            return tc * unit, np.inf  # overflow: no bound
    m = n
    while m >= 0 and not abs(g[m]) > err[m]:
        if err[m] > 0.0:
            return tc * unit, np.inf  # a leading coefficient that may or may not vanish
        m -= 1  # exactly zero (a direction in which the top form vanishes exactly)
    if m < 0:
        return tc * unit, np.inf  # f vanishes on the whole line (or cannot be told from 0)
    if m == 0:
        return tc * unit, -1.0  # a non-zero constant: no root
    lead = abs(g[m]) - err[m]
    sign = 1.0 if g[m] > 0.0 else -1.0
    # positive roots (side 1) and negative ones (side -1, on G(-s)): only coefficients that
    # may have the sign opposite to the leading one's count (Kioustelidis' form of the bound)
    up = 0.0
    down = 0.0
    for k in range(m):
        for side in (1.0, -1.0):
            c = g[k] * sign * (side ** (m - k))
            q = (err[k] - c) / lead  # how negative it may be, relative to the leading one
            if q > 0.0:
                r = q ** (1.0 / (m - k))
                if side > 0.0:
                    up = max(up, r)
                else:
                    down = max(down, r)
    pad = 64.0 * _EPS * (u / math.sqrt(dd) + abs(tc))  # the rounding of p moves the line
    return (tc + (up - down)) * unit, ((up + down) * (1.0 + 1e-9) + pad) * unit


@njit(cache=True, inline='always')
def bounded_interval(exps, coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, center,
                     t0, t1, scratch):
    """(t0, t1) cut to the root bound of :func:`root_bound` ((1, 0) if there is no root)."""
    tc, bound = root_bound(exps, coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz,
                           center[0], center[1], center[2], scratch)
    if bound < 0.0:
        return 1.0, 0.0
    if bound < np.inf:
        t0 = max(t0, tc - bound)
        t1 = min(t1, tc + bound)
    return t0, t1


@njit(cache=True, inline='always')
def ray_bound(polys, far, p, dx, dy, dz, qx, qy, qz, ex, ey, ez, t0, t1, scratch):
    """The part of (t0, t1] where polynomial p (of the records.Polys ``polys``) can have
    roots: cut to the root bound of the ray's polynomial when its surface is unclipped, or its
    clip is much larger than the surface (``polys.bound_when``, :func:`bound_settings`), and
    otherwise as it is; an unbounded end left after that becomes the camera's ``far`` (the
    interval must be finite to be mapped to [0, 1]). The third value says whether the bound
    was applied (its pieces get the strict conditioning test). d: the ray's direction; q + t e:
    the ray in p's scaled variables (:func:`axis_scales`). The nearest-hit search
    (kernels.closest_hit) and the condition clips (region.cutout_hit) both cut rays here."""
    rb = polys.bound_when[p]
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    bounded = rb == 0.0 or (rb > 0.0 and (t1 - t0) * dn > rb)
    if bounded:
        t0, t1 = bounded_interval(polys.exps, polys.coefs, polys.abs_by_degree[p],
                                  polys.start[p], polys.start[p + 1], qx, qy, qz, ex, ey, ez,
                                  polys.bound_centre[p], t0, t1, scratch)
    if t1 == np.inf:
        t1 = max(t0, 0.0) + far / dn
    return t0, t1, bounded


@njit(cache=True)
def _ill_conditioned(g, n, strict):
    """Whether g's coefficients dwarf its values on [0, 1] (its Sturm sequence would be
    rounding noise): the sum of |coefficients| against the largest of |g| at 0, 1/2, 1 (with
    ``strict``, the median: on the intervals of a root bound, which are longer than a tight
    clip's, x^20 rises by 1e14 across the piece and the largest value hid that its Sturm
    count near the low end was noise)."""
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
    v0 = abs(g[0])
    v1 = 0.0
    vh = 0.0
    for i in range(n, -1, -1):
        v1 += g[i]
        vh = vh * 0.5 + g[i]
    value = max(v0, abs(v1), abs(vh))
    if strict:
        value = min(value, max(min(v0, abs(v1)), min(max(v0, abs(v1)), abs(vh))))
    return size > _CONDITION * value


@njit(cache=True, inline='always')
def _piece(exps, coefs, abs_coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, a, span,
           scratch, strict, isolate=False):
    """f on the piece [a, a + span] of the ray, mapped to [0, 1] and composed into scratch.g:
    (its degree, no root there by the filter (_screen), too ill-conditioned or lossy for a
    Sturm sequence, a root there for sure (_screen), and with ``isolate`` the roots counted
    by the Bernstein coefficients (sturm.bernstein_isolate: their number, 0 if not decided,
    and the interval the first one's bisection stops at), and err, the screen's bound on
    |g - G| on [0, 1]). The first step of
    :func:`ray_root` and :func:`ray_roots` on each piece."""
    g, o2, d2 = scratch.g, scratch.o, scratch.d
    o2[0], o2[1], o2[2] = ox + a * dx, oy + a * dy, oz + a * dz
    d2[0], d2[1], d2[2] = span * dx, span * dy, span * dz
    n = compose(exps, coefs, start, end, o2, d2, g, scratch.gy, scratch.gz)
    none, lossy, sure, count, ia, ib, err = _screen(exps, abs_coefs, abs_degree, start, end,
                                                    g, n, o2, d2, scratch.powers,
                                                    scratch.bernstein, isolate)
    if none:
        return n, True, False, False, 0, 0.0, 0.0, err
    return (n, False, lossy or (n > 2 and _ill_conditioned(g, n, strict)), sure, count, ia,
            ib, err)


@njit(cache=True, inline='always')
def _signed_value(exps, coefs, abs_coefs, start, end, ox, oy, oz, dx, dy, dz, t, powers):
    """(f(o + t d) evaluated in floating point at the rounded point x, a bound on its distance
    from f at the exact point X = o + t d). Each coordinate is off by at most
    delta = 2 eps (|o| + |t d|) (a product and a sum, each rounded), which moves f by at most
    sum_a dF/dx_a(|x| + delta) delta_a (F: f with every coefficient |c|; the mean value
    theorem on the segment from x to X, where |f'| <= F'); the evaluation itself is off by at
    most (2 terms + 5 degree + 24) eps F(|x| + delta), as in the screen's bound. One pass
    over the terms, with power tables of x and of |x| + delta (``powers``: six rows of
    MAX_DEGREE + 1)."""
    x, y, z = ox + t * dx, oy + t * dy, oz + t * dz
    ex = 2.0 * _EPS * (abs(ox) + abs(t * dx))
    ey = 2.0 * _EPS * (abs(oy) + abs(t * dy))
    ez = 2.0 * _EPS * (abs(oz) + abs(t * dz))
    ax, ay, az = abs(x) + ex, abs(y) + ey, abs(z) + ez
    rx = ex / ax if ex > 0.0 else 0.0  # (delta_a / (|x_a| + delta_a): d/dx_a of a term)
    ry = ey / ay if ey > 0.0 else 0.0
    rz = ez / az if ez > 0.0 else 0.0
    top = 0
    for k in range(start, end):
        top = max(top, exps[k, 0], exps[k, 1], exps[k, 2])
    px, py, pz = powers[0], powers[1], powers[2]
    qx, qy, qz = powers[3], powers[4], powers[5]
    px[0], py[0], pz[0] = 1.0, 1.0, 1.0
    qx[0], qy[0], qz[0] = 1.0, 1.0, 1.0
    for i in range(1, top + 1):
        px[i] = px[i - 1] * x
        py[i] = py[i - 1] * y
        pz[i] = pz[i - 1] * z
        qx[i] = qx[i - 1] * ax
        qy[i] = qy[i - 1] * ay
        qz[i] = qz[i - 1] * az
    v = 0.0
    total = 0.0
    moved = 0.0
    n = 0
    for k in range(start, end):
        i, j, m = exps[k, 0], exps[k, 1], exps[k, 2]
        v += coefs[k] * px[i] * py[j] * pz[m]
        term = abs_coefs[k] * qx[i] * qy[j] * qz[m]
        total += term
        moved += term * (i * rx + j * ry + m * rz)
        n = max(n, i + j + m)
    steps = (2.0 * (end - start) + 5.0 * n + 24.0) * _EPS
    return v, 2.0 * moved + steps * total


@njit(cache=True)
def root_pinned(exps, coefs, abs_coefs, start, end, ox, oy, oz, dx, dy, dz, t, window, powers):
    """Whether the exact f(o + s d) changes sign between t - window and t + window: f's
    values there, evaluated directly at the point (not from the composition g, whose
    coefficients can be 1e6 times its values), have opposite signs beyond their error bound
    (:func:`_signed_value`), so an odd number of roots lies within ``window`` of t.

    The tracer's own conditioning test of each nearest hit, after the polish (Newton on f at
    the point): a simple root's uncertainty is about the bound / |df/dt|, a double root's
    sqrt(bound / |d2f/dt2|), and a multiple root that rounding turned into a simple one, or a
    cluster that it turned into a close simple pair, fails it where double precision cannot
    pin the root to ``window``; such rays are re-solved exactly (kernels.closest_hit). Two
    evaluations of f and of F: O(terms), only for hits whose composed g did not pin the root
    already (ray_root's ``loose``)."""
    lo, hi = t - window, t + window
    vlo, elo = _signed_value(exps, coefs, abs_coefs, start, end, ox, oy, oz, dx, dy, dz, lo,
                             powers)
    vhi, ehi = _signed_value(exps, coefs, abs_coefs, start, end, ox, oy, oz, dx, dy, dz, hi,
                             powers)
    return abs(vlo) > elo and abs(vhi) > ehi and (vlo > 0.0) != (vhi > 0.0)


@njit(cache=True, inline='always')
def _err_at(abs_degree, n, terms, o2, d2, s):
    """A bound on |g - G| on [0, s] (the screen's err is one on [0, 1]): steps x eps x
    F(|o2| + s |d2|), F bounded as in :func:`_abs_sum_bound` (sum_k A_k u^k, u the largest
    |o2_a| + s |d2_a|). O(degree); a root early in its piece gets a bound smaller by
    (u(s) / u(1))^degree."""
    u = max(abs(o2[0]) + s * abs(d2[0]), abs(o2[1]) + s * abs(d2[1]),
            abs(o2[2]) + s * abs(d2[2]))
    v = 0.0
    for k in range(n, -1, -1):
        v = v * u + abs_degree[k]
    return (2.0 * terms + 5.0 * n + 24.0) * _EPS * v


@njit(cache=True, inline='always')
def _pinned(g, n, s, window, err):
    """Whether every polynomial within ``err`` of g on [0, 1] has a root within ``window``
    of g's root s: g's values at both ends of the window have opposite signs beyond err and
    their Horner rounding. O(n): most hits pass here, and only the rest pay for
    :func:`root_pinned` (O(terms)). A simple root's uncertainty is about err / |g'(s)|;
    g's err can be 1e-8 of its values (x^20 on a long piece), wider than f's own at the
    point."""
    lo = max(s - window, 0.0)
    hi = min(s + window, 1.0)
    vlo, vhi = g[n], g[n]
    alo, ahi = abs(g[n]), abs(g[n])
    for i in range(n - 1, -1, -1):
        vlo = vlo * lo + g[i]
        vhi = vhi * hi + g[i]
        alo = alo * lo + abs(g[i])
        ahi = ahi * hi + abs(g[i])
    elo = err + 2.0 * (2 * n + 2) * _EPS * alo
    ehi = err + 2.0 * (2 * n + 2) * _EPS * ahi
    return abs(vlo) > elo and abs(vhi) > ehi and (vlo > 0.0) != (vhi > 0.0)


@njit(cache=True, inline='always')
def _parity_broken(g, n, c, simple):
    """With only simple roots, Sturm's count c has the parity of the sign change of g between
    the ends of [0, 1]; True where it has not (rounding broke the sequence: the caller halves
    the piece and tries again)."""
    g1 = 0.0
    for i in range(n + 1):
        g1 += g[i]
    return (simple and g[0] != 0.0 and g1 != 0.0
            and ((g[0] > 0.0) != (g1 > 0.0)) != (c % 2 == 1))


@njit(cache=True, inline='always')
def ray_root(exps, coefs, abs_coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, t0, t1,
             scratch, count_all, any_root, strict=False):
    """The first root of one polynomial on the ray in (t0, t1].

    The interval is mapped to [0, 1] and f composed exactly on it. If its Bernstein
    coefficients prove it has no root there, that is the answer. Where the composed
    polynomial is ill-conditioned (high degree, long interval: x^20 on a ray through a box
    three times the surface's size has coefficients 1e9 times its values), the interval is
    halved, nearest half first, and each half composed anew from f: on a shorter interval the
    high-order terms shrink as span^k and the Sturm sequence is sound again. A count whose
    parity contradicts the signs at the ends also halves the interval.

    Returns (t or inf, distinct roots counted, length of the piece the root was found on, doubt,
    loose: the composed g does not pin t down, see :func:`_pinned`). With ``count_all`` every
    piece is counted; with ``any_root`` the first root ends it. ``doubt`` says double precision
    may have decided wrongly on the way to the answer: a piece up to the one holding t had a
    multiple or clustered root (its Sturm sequence ended at a non-constant gcd), or was still
    ill-conditioned or parity-inconsistent when it could be halved no more, and the certifier
    (solvers/certify.py, with ``abs_coefs`` = |coefs|) could not prove the answer anyway. Such
    rays are re-solved exactly (tracer/exact.py).
    """
    g, seq, degs = scratch.g, scratch.seq, scratch.degs
    stack, depth = scratch.stack, scratch.depth
    stack[0, 0], stack[0, 1], depth[0] = t0, t1, 0
    top = 1
    best = np.inf
    piece = t1 - t0
    count = 0
    doubt = False
    loose = False
    while top > 0:
        top -= 1
        a, b, level = stack[top, 0], stack[top, 1], depth[top]
        span = b - a
        n, none, ill, sure, isolated, ia, ib, err = _piece(exps, coefs, abs_coefs, abs_degree,
                                                           start, end, ox, oy, oz, dx, dy, dz,
                                                           a, span, scratch, strict,
                                                           not any_root)
        if none:
            continue
        if sure and any_root:  # (a proof beyond the error bound: no conditioning needed)
            return a, 1, span, False, False
        split = ill and level < _MAX_DEPTH
        if not split and any_root:
            if has_root(g, n, seq, degs):
                return a, 1, span, False, False
            continue
        if not split:
            # roots the Bernstein coefficients counted need no Sturm sequence: the first is
            # found by first_root's own steps (sturm.isolated_first_root), and all are simple
            root = isolated_first_root(g, n, ia, ib) if isolated > 0 else -2.0
            if root > -2.0:
                c, simple, near = isolated, True, False
            else:
                root, c, simple = first_root(g, n, seq, degs)
                near = degs[degs.shape[0] - 1] == 1  # (see sturm.build_sturm)
            # with only simple roots, Sturm's count has the parity of the sign change between
            # the ends; if not, rounding broke the sequence: halve the interval, try again
            odd = _parity_broken(g, n, c, simple)
            split = odd and level < _MAX_DEPTH
            # (root < 0: the screen could not clear the piece, yet the sequence found no
            # root: a tangent ray's double root, or two sheets closer than rounding resolves,
            # can be a complex pair in g, and was lost unflagged)
            if (not split and best == np.inf and not doubt
                    and (ill or odd or near or not simple or root < 0.0)):
                doubt = not _certified(exps, abs_coefs, start, end, g, n, root, scratch)
        if split:
            mid = a + 0.5 * span
            stack[top, 0], stack[top, 1], depth[top] = mid, b, level + 1  # far half later
            stack[top + 1, 0], stack[top + 1, 1], depth[top + 1] = a, mid, level + 1
            top += 2
            continue
        count += c
        if root >= 0.0 and best == np.inf:
            best = a + root * span
            piece = span
            # (g pins the root to CERTIFY_WINDOW of (t0, t1] for every G within err; where
            # not, kernels.closest_hit asks f itself after the polish: roots.root_pinned)
            # (at least 8 ulps of t: a slab the root bound cut to 1e-5 left 1e-10 of it below
            # t's rounding, and every hit of (1e-8 x)^10 + (1e5 y)^10 + z^10 = 1 was loose)
            window = max(_WINDOW * (t1 - t0), 8.0 * _EPS * abs(best)) / span
            loose = not _pinned(g, n, root, window, min(err, _err_at(
                abs_degree, n, end - start, scratch.o, scratch.d, min(root + window, 1.0))))
            if not count_all:
                break
    return best, count, piece, doubt, loose


@njit(cache=True)
def _roots_pinned(exps, coefs, abs_coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, a,
                  span, chord, n, found, err, scratch):
    """Whether double precision decided the piece [a, a + span] of a region's sweep: with no
    root found, the certifier proves there is none for every polynomial within the
    composition's error bound (a tangent ray's double root, or a close pair, that rounding
    made a complex pair: a thin slab of the solid was lost); and f changes sign beyond its
    error bound across every root found (:func:`_pinned` on g, else :func:`root_pinned` on f
    at the point: a double root rounded into a close pair, read as a slab where f never
    changes sign, fails it). The sweep reads f's sign between its roots, so each one
    matters, not only the first as in :func:`ray_root`."""
    g = scratch.g
    if found == 0:
        return _certified(exps, abs_coefs, start, end, g, n, -1.0, scratch)
    for k in range(found):
        s = scratch.piece_roots[k]
        t = a + s * span
        window = max(_WINDOW * chord, 8.0 * _EPS * abs(t)) / span
        bound = min(err, _err_at(abs_degree, n, end - start, scratch.o, scratch.d,
                                 min(s + window, 1.0)))
        if not _pinned(g, n, s, window, bound) and not root_pinned(
                exps, coefs, abs_coefs, start, end, ox, oy, oz, dx, dy, dz, t,
                window * span, scratch.cert_rows):
            return False
    return True


@njit(cache=True)
def ray_roots(exps, coefs, abs_coefs, abs_degree, start, end, ox, oy, oz, dx, dy, dz, t0, t1,
              scratch, out, strict=False):
    """Every distinct root of one polynomial on the ray in (t0, t1], ascending, into ``out``
    (as many as fit); returns (how many were stored, where the first piece double precision
    could not decide begins, or inf: see :func:`ray_root`'s ``doubt``). Solved as
    :func:`ray_root` does (kept apart from it: the extra branches cost the nearest-hit search
    20-40% in the benchmark)."""
    g, seq, degs = scratch.g, scratch.seq, scratch.degs
    stack, depth, piece_roots = scratch.stack, scratch.depth, scratch.piece_roots
    stack[0, 0], stack[0, 1], depth[0] = t0, t1, 0
    top = 1
    stored = 0
    doubt_from = np.inf
    while top > 0:
        top -= 1
        a, b, level = stack[top, 0], stack[top, 1], depth[top]
        span = b - a
        n, none, ill, _, _, _, _, err = _piece(exps, coefs, abs_coefs, abs_degree, start, end,
                                            ox, oy, oz, dx, dy, dz, a, span, scratch, strict)
        if none:
            continue
        split = ill and level < _MAX_DEPTH
        if not split:
            found, c, simple = all_roots(g, n, seq, degs, piece_roots)
            odd = _parity_broken(g, n, c, simple)
            split = odd and level < _MAX_DEPTH
            near = degs[degs.shape[0] - 1] == 1
            if not split and a < doubt_from and (
                    ill or odd or near or not simple
                    or not _roots_pinned(exps, coefs, abs_coefs, abs_degree, start, end, ox,
                                         oy, oz, dx, dy, dz, a, span, t1 - t0, n, found, err,
                                         scratch)):
                doubt_from = a
        if split:
            mid = a + 0.5 * span
            stack[top, 0], stack[top, 1], depth[top] = mid, b, level + 1  # far half later
            stack[top + 1, 0], stack[top + 1, 1], depth[top + 1] = a, mid, level + 1
            top += 2
            continue
        for k in range(found):
            if stored < out.shape[0]:
                out[stored] = a + piece_roots[k] * span
                stored += 1
    return stored, doubt_from
