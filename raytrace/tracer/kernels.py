"""Numba kernels: camera rays, closest hit over all surfaces, shading, shadow rays.

Two-phase intersection (pbrt's BasicIntersect -> InteractionFromIntersection): the hit search
returns only (t, traced polynomial, root count); the normal and the shading are computed once,
for the winning hit. Every pixel is a pure function of the scene arrays and its coordinates, so
the image is the same bytes whatever the thread count or block size.

``geo`` is the :class:`records.Scene` made by :func:`scene_record` from a SceneArrays.

Speed (README, "Kernel structure"): the per-ray functions are inlined into the serial band
kernels (render_rows, intersect_band, occluded_band), which release the GIL and run side by
side on threads (tracer/threads.py), on borrowed views (tracer/borrow.py). The nearest-hit
search, :func:`closest_hit`, is compiled as a function of its own and inlined by LLVM
(jit.inlined_by_llvm): one compilation, cached on its own, for every kernel that calls it, and
no call in the machine code; the rest is inlined by Numba (``inline='always'``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from .. import config
from .. import jit as _jit  # (first: it chooses the Numba cache folder)
from ..geometry.bvh import FEW, candidates
from ..geometry.clip import clip_interval
from ..geometry.implicit import evaluate, polish_root, value_and_gradient
from ..layout import (
    C_ASPECT,
    C_FAR,
    C_FORWARD,
    C_NEAR,
    C_ORIGIN,
    C_ORTHO_HALF,
    C_PROJECTION,
    C_RIGHT,
    C_TAN_HALF,
    C_UP,
    L_AMBIENT,
    M_FRONT,
    SURF_REGION,
    SURF_SURFACE,
)
from .borrow import borrowed, keep_alive
from .records import Hierarchy, Lights, Polys, Regions, Scene, Surfaces, new_trace_scratch
from .region import cap_normal, region_hit_if_any
from .roots import (
    abs_by_degree,
    axis_scales,
    bound_settings,
    ray_bound,
    ray_root,
    root_pinned,
)
from .shading import ambient_term, light_vector, lit_term, seen_side
from .threads import bands, run_bands

_WINDOW = config.CERTIFY_WINDOW  # (roots.root_pinned: a hit's root pinned to this much of
_ULPS = 8.0 * np.finfo(np.float64).eps  # the ray's interval, or to 8 ulps of t)


def scene_record(a) -> Scene:
    """The :class:`records.Scene` the kernels read, from a SceneArrays.

    Without solid regions or condition clips ``regions`` is None: the kernels then compile
    without the region code (tracer/region.py: region_hit_if_any). The root-bound settings come from
    tracer/roots.py (bound_settings)."""
    regions = None
    if np.any(a.surf_kind != SURF_SURFACE):  # solid regions or condition clips
        regions = Regions(a.region_prog_start, a.region_prog, a.leaf_start, a.leaf_factor,
                          a.leaf_want)
    # the variables of plain surfaces' polynomials scaled by powers of two where that
    # balances their coefficients (roots.axis_scales; regions keep theirs)
    plain = (a.surf_kind[a.poly_surface] == SURF_SURFACE) & (a.poly_mult > 0)
    scale, coefs = axis_scales(a, plain)
    abs_table = abs_by_degree(a, coefs)
    when, centre, far = bound_settings(a, abs_table, scale)
    polys = Polys(a.poly_start, a.exps, coefs, np.abs(coefs), abs_table, a.poly_degree,
                  a.poly_mult, a.poly_surface, a.poly_color, when, centre, scale)
    surfaces = Surfaces(a.surf_poly_start, a.surf_clip_kind, a.surf_clip, a.surf_sign,
                        a.surf_material, a.surf_kind)
    hierarchy = Hierarchy(a.bvh_lo, a.bvh_hi, a.bvh_child, a.bvh_start, a.bvh_count,
                          a.bvh_items, a.surf_box_lo, a.surf_box_hi, a.unbounded)
    return Scene(polys, surfaces, Lights(a.light_kind, a.light_data), regions, hierarchy, far)


@njit(cache=True, inline='always')
def _candidates(ox, oy, oz, dx, dy, dz, tmin, tmax, geo, scratch):
    """The surfaces the ray may meet, by entry distance, into scratch.cand_surface / cand_t."""
    h = geo.hierarchy
    return candidates(ox, oy, oz, dx, dy, dz, tmin, tmax, h.lo, h.hi, h.child, h.start, h.count,
                      h.items, h.box_lo, h.box_hi, h.unbounded, scratch.cand_surface,
                      scratch.cand_t, scratch.bvh_stack)


@njit(cache=True, inline='always')
def _surface_interval(kind, params, ox, oy, oz, dx, dy, dz, tmin, tmax, o, d):
    """The part of (tmin, tmax] of the ray inside a clip volume; (1, 0) if none.

    (The ray is written into ``o`` and ``d``, scratch vectors, for clip_interval.)"""
    o[0], o[1], o[2] = ox, oy, oz
    d[0], d[1], d[2] = dx, dy, dz
    return clip_interval(kind, params, o, d, tmin, tmax)


@_jit.inlined_by_llvm
@njit(cache=True, no_cpython_wrapper=True)
def closest_hit(ox, oy, oz, dx, dy, dz, tmin, tmax, geo, scratch, count_all, shadow=False):
    """Nearest root of any surface on the ray in (tmin, tmax].

    Returns (t, traced polynomial index or -1, distinct real roots seen, doubt). With
    ``count_all`` every surface is searched over its whole interval (exact root counts for the
    diagnostic channel); otherwise the interval shrinks to the best hit so far. ``doubt``: some
    polynomial's search before the answer was not decidable in double precision (see
    roots.ray_root), or the winning hit's root is not pinned down (roots.root_pinned: f does
    not change sign beyond its error bound within CERTIFY_WINDOW of the ray's interval around
    t, a multiple or clustered root); the caller re-solves the ray exactly. With ``shadow`` it
    answers only whether there is a root (shadow rays): the first found returns at once,
    unpolished, and t < inf says so (the fused kernel traces camera and shadow rays through
    one call of this function: the second copy that any_hit inlined cost a third of its
    compile).

    Compiled on its own (no Python wrapper: call it from compiled code only; to compile it
    ahead, ``closest_hit.compile(signature)``) and inlined into its callers by LLVM, not by
    Numba (jit.inlined_by_llvm): render_rows' own compile step is then the pixel loop and
    the shading, and this one compiles apart from it (README "Cold start").
    """
    polys, surfaces = geo.polys, geo.surfaces
    poly_start, exps, coefs, surf_poly_start = polys.start, polys.exps, polys.coefs, \
        surfaces.poly_start
    best_t = np.inf
    best_p = -1
    best_piece = 0.0
    best_chord = 0.0
    best_loose = False
    nroots = 0
    doubt_from = np.inf  # where the earliest doubtful search began
    cand_s, cand_t = scratch.cand_surface, scratch.cand_t
    few = geo.hierarchy.items.shape[0] <= FEW  # (then every surface is tested: no tree walk)
    nsurf = surf_poly_start.shape[0] - 1
    for c in range(nsurf if few else _candidates(ox, oy, oz, dx, dy, dz, tmin, tmax, geo,
                                                   scratch)):
        if not few and cand_t[c] > best_t and not count_all:
            break  # (candidates come by entry distance: none further can be nearer)
        s = c if few else cand_s[c]
        hi = tmax if count_all or best_t > tmax else best_t
        t0, t1 = _surface_interval(surfaces.clip_kind[s], surfaces.clip[s], ox, oy, oz, dx, dy,
                                   dz, tmin, hi,
                                   scratch.o, scratch.d)
        if not t0 < t1:
            continue
        if surfaces.kind[s] != SURF_SURFACE:  # a region, or a surface cut by a condition
            t, p, piece, count, doubt = region_hit_if_any(s, ox, oy, oz, dx, dy, dz, tmin, t0,
                                                          t1, geo, scratch, shadow)
            if shadow:
                if t < np.inf:
                    return t, p, 0, False
                continue
            nroots += count
            doubt_from = min(doubt_from, doubt)
            if t < best_t:
                best_t, best_p, best_piece, best_loose = t, p, piece, False
            continue
        for p in range(surf_poly_start[s], surf_poly_start[s + 1]):
            sc = polys.axis_scale[p]  # (1, 1, 1) but where roots.axis_scales scaled p
            qx, qy, qz = ox * sc[0], oy * sc[1], oz * sc[2]
            ex, ey, ez = dx * sc[0], dy * sc[1], dz * sc[2]
            a, b, strict = ray_bound(polys, geo.far[0], p, dx, dy, dz, qx, qy, qz, ex, ey, ez,
                                     t0, t1, scratch)
            if not a < b:
                continue
            t, count, piece, doubt, loose = ray_root(exps, coefs, polys.abs_coefs,
                                              polys.abs_by_degree[p], poly_start[p],
                                              poly_start[p + 1], qx, qy, qz, ex, ey, ez, a, b,
                                              scratch, count_all, shadow, strict)
            if shadow:
                if t < np.inf:
                    return t, p, 0, False
                continue
            nroots += count
            if doubt and a < doubt_from:
                doubt_from = a
            if t < best_t:
                best_t = t
                best_p = p
                best_piece = piece
                best_chord = b - a
                best_loose = loose
    if shadow:
        return np.inf, -1, 0, False
    if best_p >= 0 and polys.mult[best_p] > 0:  # full precision for the winning hit (not caps)
        sc = polys.axis_scale[best_p]
        polished = polish_root(exps, coefs, poly_start[best_p], poly_start[best_p + 1],
                               ox * sc[0], oy * sc[1], oz * sc[2], dx * sc[0], dy * sc[1],
                               dz * sc[2], best_t, 1e-6 * best_piece, scratch.powers)
        # (never out of (tmin, tmax], nor before the doubtful piece: Newton on a composition
        # lost to cancellation moved a root found at the piece's start to t < 0, a hit behind
        # the origin, and that hid the piece's doubt)
        if tmin < polished <= tmax and (polished >= doubt_from) == (best_t >= doubt_from):
            best_t = polished
        # a root double precision cannot pin down (a multiple root rounded into a simple one
        # or a close pair, a cluster) passed every test of ray_root: f itself must change
        # sign within CERTIFY_WINDOW of the ray's interval around t, or the ray is re-solved
        if best_loose and not root_pinned(exps, coefs, polys.abs_coefs, poly_start[best_p],
                                          poly_start[best_p + 1], ox * sc[0], oy * sc[1],
                                          oz * sc[2], dx * sc[0], dy * sc[1], dz * sc[2],
                                          best_t, max(_WINDOW * best_chord, _ULPS * abs(best_t)),
                                          scratch.cert_rows):
            return best_t, best_p, nroots, True
    return best_t, best_p, nroots, doubt_from < np.inf and doubt_from <= best_t


@njit(cache=True, inline='always')
def any_hit(ox, oy, oz, dx, dy, dz, tmin, tmax, geo, scratch):
    """Whether any surface has a root on the ray in (tmin, tmax] (shadow rays)."""
    return closest_hit(ox, oy, oz, dx, dy, dz, tmin, tmax, geo, scratch, False, True)[0] \
        < np.inf


@njit(cache=True, inline='always')
def oriented_normal(px, py, pz, dx, dy, dz, poly, geo, scratch):
    """Unit normal at a hit on ``poly``, pointing to the side where the surface's f > 0.

    The gradient of the factor that was hit (never of the product, which vanishes on a
    factor of multiplicity > 1), times the sign of the other factors there. On a region (a
    solid) the normal points out of the solid: towards the ray's origin, where it came from;
    on a region's cap it is the clip volume's normal. (A call, not inlined, with only the
    arrays it reads: it runs once per hit, and its inlined copy was compile time.)
    """
    polys, surfaces = geo.polys, geo.surfaces
    return _oriented_normal(px, py, pz, dx, dy, dz, poly, polys.start, polys.exps, polys.coefs,
                            polys.mult, polys.surface, surfaces.poly_start, surfaces.sign,
                            surfaces.clip_kind, surfaces.clip, surfaces.kind, polys.axis_scale,
                            scratch.powers, scratch.point)


@njit(cache=True)
def _oriented_normal(px, py, pz, dx, dy, dz, poly, poly_start, exps, coefs, poly_mult,
                     poly_surface, surf_poly_start, surf_sign, clip_kind, clip, surf_kind,
                     axis_scale, powers, p):
    """:func:`oriented_normal` on the arrays it reads. A polynomial traced with scaled
    variables (F(S x) = f(x), roots.axis_scales) has gradient S grad F(S x), taken here as
    (S / max S) grad F: powers of two, exact, and nothing overflows."""
    s = poly_surface[poly]
    if poly_mult[poly] == 0:
        gx, gy, gz = cap_normal(clip_kind[s], clip[s], px, py, pz)
    else:
        sc = axis_scale[poly]
        _, gx, gy, gz = value_and_gradient(exps, coefs, poly_start[poly], poly_start[poly + 1],
                                           px * sc[0], py * sc[1], pz * sc[2], powers)
        top = max(sc[0], sc[1], sc[2])
        gx, gy, gz = gx * (sc[0] / top), gy * (sc[1] / top), gz * (sc[2] / top)
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if not (norm > 0.0 and norm < np.inf):  # the gradient vanishes only at a singular point
        gx, gy, gz = -dx, -dy, -dz
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if surf_kind[s] == SURF_REGION:
        k = (-1.0 if gx * dx + gy * dy + gz * dz > 0.0 else 1.0) / norm
        return gx * k, gy * k, gz * k
    sign = surf_sign[s]
    for q in range(surf_poly_start[s], surf_poly_start[s + 1]):
        if q != poly and poly_mult[q] % 2 == 1:
            sq = axis_scale[q]
            p[0], p[1], p[2] = px * sq[0], py * sq[1], pz * sq[2]
            if evaluate(exps, coefs, poly_start[q], poly_start[q + 1], p) < 0.0:
                sign = -sign
    k = sign / norm
    return gx * k, gy * k, gz * k


@njit(cache=True, inline='always')
def _next_light(li, m, cr, cg, cb, px, py, pz, nx, ny, nz, dx, dy, dz, far, r, g, b,
                light_kind, light_data):
    """Adds the shares of lights li, li + 1, ... that need no shadow ray (ambient, unshadowed,
    or not reaching the side seen) to (r, g, b), up to the first that needs one: returns that
    light's index (the light count when none is left), the colour so far, and the light's
    direction, distance and n . l (the light loop of :func:`shade` and of the fused kernel)."""
    nl = light_kind.shape[0]
    while li < nl:
        ld = light_data[li]
        kind = light_kind[li]
        if kind == L_AMBIENT:
            lr, lg, lb = ambient_term(m, cr, cg, cb, ld)
        else:
            lx, ly, lz, dist = light_vector(kind, ld, px, py, pz, far)
            ndl = nx * lx + ny * ly + nz * lz
            if not (dist > 0.0 and ndl > 0.0):
                li += 1
                continue
            if ld[6] > 0.0:
                return li, r, g, b, lx, ly, lz, dist, ndl
            lr, lg, lb = lit_term(m, cr, cg, cb, nx, ny, nz, dx, dy, dz, lx, ly, lz, ndl, ld)
        r += lr
        g += lg
        b += lb
        li += 1
    return nl, r, g, b, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, inline='always')
def shade(ox, oy, oz, dx, dy, dz, t, poly, geo, shadow_offset, far, scratch):
    """Colour of a hit: ambient + Lambert + Blinn-Phong per light, with shadow rays (the terms
    of tracer/shading.py, which the wavefront of scenes with patches shares). The fused
    kernel does the same through :func:`_next_light` with its shadow rays in its own loop;
    this is the exact path's (tracer/pipeline.py: render_pixel_exactly)."""
    px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
    onx, ony, onz = oriented_normal(px, py, pz, dx, dy, dz, poly, geo, scratch)
    m = geo.surfaces.material[geo.polys.surface[poly]]
    color = geo.polys.color[poly]
    facing, base = seen_side(onx, ony, onz, dx, dy, dz, m[M_FRONT])
    cr, cg, cb = color[base], color[base + 1], color[base + 2]
    nx, ny, nz = (onx, ony, onz) if facing else (-onx, -ony, -onz)  # the side the eye sees
    nl = geo.lights.kind.shape[0]
    li, r, g, b, lx, ly, lz, dist, ndl = _next_light(0, m, cr, cg, cb, px, py, pz, nx, ny, nz,
                                                     dx, dy, dz, far, 0.0, 0.0, 0.0,
                                                     geo.lights.kind, geo.lights.data)
    while li < nl:  # light li needs a shadow ray
        if not any_hit(px + shadow_offset * nx, py + shadow_offset * ny,
                       pz + shadow_offset * nz, lx, ly, lz, 0.0, dist, geo, scratch):
            lr, lg, lb = lit_term(m, cr, cg, cb, nx, ny, nz, dx, dy, dz, lx, ly, lz, ndl,
                                  geo.lights.data[li])
            r += lr
            g += lg
            b += lb
        li, r, g, b, lx, ly, lz, dist, ndl = _next_light(li + 1, m, cr, cg, cb, px, py, pz, nx,
                                                         ny, nz, dx, dy, dz, far, r, g, b,
                                                         geo.lights.kind, geo.lights.data)
    return r, g, b, onx, ony, onz


@njit(cache=True)
def camera_ray(cam, width, height, sx, sy):
    """Ray through image position (sx, sy) in pixels (row 0 at the top); unit direction."""
    u = 2.0 * sx / width - 1.0
    v = 1.0 - 2.0 * sy / height
    if cam[C_PROJECTION] == 0.0:
        a = u * cam[C_TAN_HALF] * cam[C_ASPECT]
        bb = v * cam[C_TAN_HALF]
        dx = cam[C_FORWARD] + a * cam[C_RIGHT] + bb * cam[C_UP]
        dy = cam[C_FORWARD + 1] + a * cam[C_RIGHT + 1] + bb * cam[C_UP + 1]
        dz = cam[C_FORWARD + 2] + a * cam[C_RIGHT + 2] + bb * cam[C_UP + 2]
        k = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
        return cam[C_ORIGIN], cam[C_ORIGIN + 1], cam[C_ORIGIN + 2], dx * k, dy * k, dz * k
    a = u * cam[C_ORTHO_HALF] * cam[C_ASPECT]
    bb = v * cam[C_ORTHO_HALF]
    ox = cam[C_ORIGIN] + a * cam[C_RIGHT] + bb * cam[C_UP]
    oy = cam[C_ORIGIN + 1] + a * cam[C_RIGHT + 1] + bb * cam[C_UP + 1]
    oz = cam[C_ORIGIN + 2] + a * cam[C_RIGHT + 2] + bb * cam[C_UP + 2]
    return ox, oy, oz, cam[C_FORWARD], cam[C_FORWARD + 1], cam[C_FORWARD + 2]


@njit(cache=True)
def _hash01(a, b, c):
    """A uniform number in [0, 1) from three integers (splitmix64 finalizer)."""
    x = (np.uint64(a) * np.uint64(0x9E3779B97F4A7C15)) ^ (
        np.uint64(b) * np.uint64(0xC2B2AE3D27D4EB4F)) ^ (
        np.uint64(c) * np.uint64(0x165667B19E3779F9))
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def sample_offset(i, j, k, samples):
    """Stratified position of sample k of ``samples`` inside pixel (i, j), in [0, 1)^2.

    A jittered m x m grid when samples is a square, else jittered N-rooks strata. With one
    sample the ray goes through the pixel centre exactly.
    """
    if samples == 1:
        return 0.5, 0.5
    pixel = j * 65536 + i
    ju = _hash01(pixel, k, np.int64(1))  # (np.int64: one compiled _hash01, not one per
    jv = _hash01(pixel, k, np.int64(2))  # literal argument)
    m = int(math.sqrt(samples) + 0.5)
    if m * m == samples:
        return ((k % m) + ju) / m, ((k // m) + jv) / m
    # N-rooks: row strata permuted by a multiplicative step coprime with `samples`
    step = 1
    for cand in range(int(0.618 * samples), samples):
        if cand > 0 and math.gcd(cand, samples) == 1:
            step = cand
            break
    return (k + ju) / samples, (((k * step) % samples) + jv) / samples


@njit(cache=True, nogil=True)
def render_rows(row0, nrows, first, width, height, samples, cam, background, geo,
                shadow_offset, rgba, zbuf, nbuf, pbuf, sid, roots, doubt):
    """Render image rows row0 .. row0 + nrows - 1 into the channel buffers: (rows, width)
    planes, and (4 | 3, rows, width) for RGBA, N and P (each channel contiguous), whose row 0
    is image row ``first`` (a band of a big image holds only its own rows).

    AOVs (Z, N, P, id, roots) come from the ray through the pixel centre; R, G, B average the
    stratified samples (the centre ray itself when samples == 1) and A is their coverage.
    ``doubt`` marks pixels where some ray was not decidable in double precision; the caller
    renders those again with exact root isolation (tracer/exact.py). Without the GIL: the
    caller runs bands of rows on several threads (tracer/threads.py, which says why not
    ``prange``).

    Every ray of a pixel - its centre ray (k = -1), its samples, and the shadow ray of each
    light that needs one - goes through ONE call site of closest_hit, which LLVM inlines here:
    a second inlined copy (shadow rays through any_hit, inside shade) made a third of this
    function's compile time. So the pixel is a small loop over rays: ``li < 0`` means
    the next ray is sample k's camera ray, ``li >= 0`` the shadow ray of light li of the hit
    being shaded (the terms and their order are :func:`shade`'s, which the exact path uses)."""
    near = cam[C_NEAR]
    far = cam[C_FAR]
    # (see tracer/borrow.py: no reference counting per call)
    geo = borrowed(geo)
    owner = new_trace_scratch()
    scratch = borrowed(owner)
    material = geo.surfaces.material
    nl = geo.lights.kind.shape[0]
    extra = samples if samples > 1 else 0  # stratified samples besides the centre ray
    m = material[0]
    for j in range(row0, row0 + nrows):
        row = j - first  # (the buffers' row)
        for i in range(width):
            ar = 0.0
            ag = 0.0
            ab = 0.0
            hits = 0
            doubt[row, i] = 0.0
            k = np.int64(-1)  # (not a literal: see _hash01)
            li = -1
            ox = oy = oz = dx = dy = dz = 0.0
            px = py = pz = nx = ny = nz = onx = ony = onz = 0.0
            lx = ly = lz = dist = ndl = 0.0
            cr = cg = cb = r = g = b = 0.0
            hit_t = 0.0
            hit_poly = -1
            hit_count = 0
            while k < extra:
                if li < 0:  # sample k's camera ray
                    fu, fv = (0.5, 0.5) if k < 0 else sample_offset(i, j, k, samples)
                    ox, oy, oz, dx, dy, dz = camera_ray(cam, width, height, i + fu, j + fv)
                    qx, qy, qz, ex, ey, ez = ox, oy, oz, dx, dy, dz
                    lo, hi, count_all, shadow = near, far, k < 0, False
                else:  # light li's shadow ray, from just off the side the eye sees
                    qx = px + shadow_offset * nx
                    qy = py + shadow_offset * ny
                    qz = pz + shadow_offset * nz
                    ex, ey, ez = lx, ly, lz
                    lo, hi, count_all, shadow = 0.0, dist, False, True
                t, poly, count, unsure = closest_hit(qx, qy, qz, ex, ey, ez, lo, hi, geo, scratch,
                                                     count_all, shadow)
                if li >= 0:
                    if not t < np.inf:  # the light reaches the point
                        lr, lg, lb = lit_term(m, cr, cg, cb, nx, ny, nz, dx, dy, dz, lx, ly, lz,
                                              ndl, geo.lights.data[li])
                        r += lr
                        g += lg
                        b += lb
                    li += 1  # the lights after li
                else:
                    if unsure:
                        doubt[row, i] = 1.0
                    hit_t, hit_poly, hit_count = t, poly, count
                    li = nl
                    if poly >= 0:
                        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
                        onx, ony, onz = oriented_normal(px, py, pz, dx, dy, dz, poly, geo, scratch)
                        m = material[geo.polys.surface[poly]]
                        color = geo.polys.color[poly]
                        facing, base = seen_side(onx, ony, onz, dx, dy, dz, m[M_FRONT])
                        cr, cg, cb = color[base], color[base + 1], color[base + 2]
                        nx, ny, nz = (onx, ony, onz) if facing else (-onx, -ony, -onz)
                        li, r, g, b = 0, 0.0, 0.0, 0.0  # every light
                if li < nl:  # (one call site: its inlined copy is compile time)
                    li, r, g, b, lx, ly, lz, dist, ndl = _next_light(
                        li, m, cr, cg, cb, px, py, pz, nx, ny, nz, dx, dy, dz, far, r, g, b,
                        geo.lights.kind, geo.lights.data)
                if li < nl:
                    continue  # this sample's next ray is a shadow ray
                # the sample is done: its colour, and the centre ray's AOVs
                t, poly = hit_t, hit_poly
                if poly >= 0:
                    sr, sg, sb = r, g, b
                else:
                    sr, sg, sb = background[0], background[1], background[2]
                    onx, ony, onz = 0.0, 0.0, 0.0
                if k < 0:
                    roots[row, i] = hit_count
                    zbuf[row, i] = t if poly >= 0 else np.inf
                    nbuf[0, row, i], nbuf[1, row, i], nbuf[2, row, i] = onx, ony, onz
                    if poly >= 0:
                        pbuf[0, row, i] = ox + t * dx
                        pbuf[1, row, i] = oy + t * dy
                        pbuf[2, row, i] = oz + t * dz
                        sid[row, i] = geo.polys.surface[poly]
                    else:
                        pbuf[0, row, i], pbuf[1, row, i], pbuf[2, row, i] = 0.0, 0.0, 0.0
                        sid[row, i] = -1
                if k >= 0 or extra == 0:
                    ar += sr
                    ag += sg
                    ab += sb
                    hits += 1 if poly >= 0 else 0
                k += 1
                li = -1
            n = max(extra, 1)
            rgba[0, row, i] = ar / n
            rgba[1, row, i] = ag / n
            rgba[2, row, i] = ab / n
            rgba[3, row, i] = hits / n
    keep_alive(owner)


#: rays per band of the batch kernels: one scratch allocation serves them all (a scratch per
#: ray made the 300k-ray batch slower than the whole fused render), and a band is short
#: enough for Ctrl-C (tracer/threads.py)
_BAND = 4096


@njit(cache=True, nogil=True)
def intersect_band(first, count, origins, directions, tmin, tmax, geo, count_all, t_out,
                   poly_out, normal_out, roots_out, doubt_out):
    """Rays first .. first + count - 1 of :func:`intersect_rays`, without the GIL."""
    geo = borrowed(geo)
    owner = new_trace_scratch()
    scratch = borrowed(owner)
    for r in range(first, first + count):
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        dx, dy, dz = directions[r, 0], directions[r, 1], directions[r, 2]
        t, poly, roots, unsure = closest_hit(ox, oy, oz, dx, dy, dz, tmin[r], tmax[r], geo,
                                             scratch, count_all)
        doubt_out[r] = unsure
        t_out[r] = t
        poly_out[r] = poly
        roots_out[r] = roots
        if poly >= 0:
            nx, ny, nz = oriented_normal(ox + t * dx, oy + t * dy, oz + t * dz, dx, dy, dz,
                                         poly, geo, scratch)
            normal_out[r, 0], normal_out[r, 1], normal_out[r, 2] = nx, ny, nz
        else:
            normal_out[r, 0], normal_out[r, 1], normal_out[r, 2] = 0.0, 0.0, 0.0
    keep_alive(owner)


def intersect_rays(origins, directions, tmin, tmax, geo, count_all, t_out, poly_out, normal_out,
                   roots_out, doubt_out, threads: int | None = None) -> None:
    """Closest hits of arbitrary rays (the ``raytrace.intersect`` API, wavefront renders).

    With ``count_all`` every surface's roots are counted over its whole interval (the
    diagnostic); otherwise the search stops at the nearest hit. ``doubt_out`` marks rays to
    re-solve exactly (see closest_hit). Bands of rays run on ``threads`` threads (None:
    Numba's thread count).
    """
    def band(first, count):
        intersect_band(first, count, origins, directions, tmin, tmax, geo, count_all, t_out,
                       poly_out, normal_out, roots_out, doubt_out)
    _run(band, origins.shape[0], threads)


@njit(cache=True, nogil=True)
def occluded_band(first, count, origins, directions, tmax, geo, out):
    """Rays first .. first + count - 1 of :func:`occluded_rays`, without the GIL."""
    geo = borrowed(geo)
    owner = new_trace_scratch()
    scratch = borrowed(owner)
    for r in range(first, first + count):
        out[r] = any_hit(origins[r, 0], origins[r, 1], origins[r, 2], directions[r, 0],
                         directions[r, 1], directions[r, 2], 0.0, tmax[r], geo, scratch)
    keep_alive(owner)


def occluded_rays(origins, directions, tmax, geo, out, threads: int | None = None) -> None:
    """Whether each ray meets an algebraic surface in (0, tmax] (shadow rays, wavefront)."""
    def band(first, count):
        occluded_band(first, count, origins, directions, tmax, geo, out)
    _run(band, origins.shape[0], threads)


def _run(band, rays: int, threads: int | None) -> None:
    """Bands of at most _BAND rays, about eight per thread (load balance), on the threads."""
    threads = numba.get_num_threads() if threads is None else threads
    size = min(_BAND, max(256, -(-rays // (8 * threads))))
    run_bands(band, bands(rays, size), threads)


@njit(parallel=True, cache=True)
def camera_rays(cam, width, height, samples, row0, nrows, origins, directions):
    """Rays of rows row0 .. row0 + nrows - 1: first every pixel's centre ray (row-major), then,
    with samples > 1, every pixel's stratified samples (pixel-major)."""
    count = nrows * width
    for r in prange(nrows):
        j = row0 + r
        for i in range(width):
            p = r * width + i
            ox, oy, oz, dx, dy, dz = camera_ray(cam, width, height, i + 0.5, j + 0.5)
            origins[p, 0], origins[p, 1], origins[p, 2] = ox, oy, oz
            directions[p, 0], directions[p, 1], directions[p, 2] = dx, dy, dz
            if samples == 1:
                continue
            for k in range(samples):
                fu, fv = sample_offset(i, j, k, samples)
                ox, oy, oz, dx, dy, dz = camera_ray(cam, width, height, i + fu, j + fv)
                q = count + p * samples + k
                origins[q, 0], origins[q, 1], origins[q, 2] = ox, oy, oz
                directions[q, 0], directions[q, 1], directions[q, 2] = dx, dy, dz
