"""Solid regions along a ray: exact inside/outside tracking from every root of every factor.

A region is a boolean tree of inequalities ``f_i < 0`` / ``> 0`` inside a clip volume. Along a
ray only the signs of its distinct odd-multiplicity factors matter, and each factor's sign is
constant between consecutive roots of that factor. So every root of every factor on the clip
interval is found (Sturm, tracer/roots.py), each factor's sign is read once per gap between
its *own* roots (at the gap's midpoint, far from that factor's zeros, so rounding cannot flip
it even where another factor's root is close by), and the events are swept in order: the
first event where the tree turns true is the hit; a tree already true where the ray enters
the clip volume is a hit on the cap.

Region data: ``geo.surfaces.kind`` says which surfaces are regions, ``geo.regions`` holds
their trees (tracer/records.py: Regions). A region surface's traced
polys are its factors followed by one term-less "cap" poly (multiplicity 0). A scene without
regions has None in ``geo.regions``; :func:`region_hit_if_any` then compiles to nothing (the region
code is a quarter of the kernels' compile time).

Condition clips (``clip = { condition }``, layout.SURF_CUTOUT) go through the same code: the
surface's roots are the hits, and each is kept where the tree holds, the tree read with each
condition factor at its sign between its own roots (:func:`cutout_hit`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)
from ..geometry.implicit import evaluate
from ..layout import CLIP_BOX, CLIP_SPHERE, R_AND, R_LEAF, R_NOT, R_OR, R_XOR, SURF_CUTOUT
from .roots import ray_bound, ray_roots

#: a surface root closer than this (times the traced stretch) to a root of a condition's
#: factor is too close for double precision to say on which side of it the root lies: the
#: ray goes to the exact path (tracer/exact.py), which decides the sign exactly
COINCIDENT = 1e-9


@njit(cache=True)
def _tree_value(s, geo, fsign, fstart, fcur, stack):
    """The region's boolean tree with each factor at its current own-segment sign."""
    tree = geo.regions
    prog_start, prog, leaf_start = tree.prog_start, tree.prog, tree.leaf_start
    leaf_factor, leaf_want = tree.leaf_factor, tree.leaf_want
    top = 0
    for r in range(prog_start[s], prog_start[s + 1]):
        op = prog[r, 0]
        if op == R_LEAF:
            leaf = prog[r, 1]
            sign = 1.0
            for q in range(leaf_start[leaf], leaf_start[leaf + 1]):
                k = leaf_factor[q]
                sign *= fsign[fstart[k] + k + fcur[k]]
            stack[top] = 1 if sign == leaf_want[leaf] else 0
            top += 1
        elif op == R_NOT:
            stack[top - 1] = 1 - stack[top - 1]
        else:
            a, b = stack[top - 2], stack[top - 1]
            top -= 1
            if op == R_AND:
                stack[top - 1] = a & b
            elif op == R_OR:
                stack[top - 1] = a | b
            elif op == R_XOR:
                stack[top - 1] = a ^ b
    return stack[0] == 1


@njit(cache=True)
def region_hit(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow):
    """Where the ray first enters region s inside its clip interval (t0, t1].

    Returns (t or inf, traced poly hit (a factor, or the cap poly when the ray is inside the
    solid where it enters the clip volume), piece length for polishing, roots seen, where the
    first piece double precision could not decide begins (inf if none; the caller has such
    rays re-solved exactly, tracer/exact.py)). With ``shadow`` any inside stretch is a hit
    (t is then its start).
    """
    polys = geo.polys
    poly_start, exps, coefs = polys.start, polys.exps, polys.coefs
    surf_poly_start = geo.surfaces.poly_start
    events, fsign, fstart = scratch.region_events, scratch.factor_signs, scratch.factor_start
    fcur, stack, point = scratch.factor_cursor, scratch.tree_stack, scratch.point
    p0 = surf_poly_start[s]
    nf = surf_poly_start[s + 1] - 1 - p0  # the last poly is the cap
    pos = 0
    doubt_from = np.inf
    for k in range(nf):
        fstart[k] = pos
        p = p0 + k
        if pos < events.shape[0]:  # (the builder bounds the total degree: always true)
            # (strict as a bool, here and below, not the omitted default's literal False:
            # one compiled roots._ill_conditioned, the nearest-hit search's)
            stored, doubt = ray_roots(exps, coefs, polys.abs_coefs, polys.abs_by_degree[p],
                                      polys.dense4[p], poly_start[p], poly_start[p + 1], ox,
                                      oy, oz, dx, dy, dz, t0, t1, scratch, events[pos:],
                                      np.bool_(False))
            pos += stored
            doubt_from = min(doubt_from, doubt)
    fstart[nf] = pos
    for k in range(nf):
        p = p0 + k
        m = fstart[k + 1] - fstart[k]
        for j in range(m + 1):
            lo = t0 if j == 0 else events[fstart[k] + j - 1]
            hi = t1 if j == m else events[fstart[k] + j]
            mid = 0.5 * (lo + hi)
            point[0], point[1], point[2] = ox + mid * dx, oy + mid * dy, oz + mid * dz
            v = evaluate(exps, coefs, poly_start[p], poly_start[p + 1], point)
            fsign[fstart[k] + k + j] = 1.0 if v >= 0.0 else -1.0
        fcur[k] = 0
    inside = _tree_value(s, geo, fsign, fstart, fcur, stack)
    cap = surf_poly_start[s + 1] - 1
    if inside and (shadow or t0 > tmin):
        return t0, cap, t1 - t0, pos, doubt_from
    while True:
        t_next = np.inf
        for k in range(nf):
            if fstart[k] + fcur[k] < fstart[k + 1]:
                t_next = min(t_next, events[fstart[k] + fcur[k]])
        if not t_next < t1:
            return np.inf, -1, 0.0, pos, doubt_from
        first = -1
        for k in range(nf):
            while fstart[k] + fcur[k] < fstart[k + 1] and events[fstart[k] + fcur[k]] == t_next:
                fcur[k] += 1
                if first < 0:
                    first = k
        now = _tree_value(s, geo, fsign, fstart, fcur, stack)
        if now and not inside:
            return t_next, p0 + first, t1 - t0, pos, doubt_from
        inside = now


@njit(cache=True)
def _condition_holds(s, t, nc, tol, geo, events, fsign, fstart, fcur, stack):
    """(the condition tree at the surface root t, whether some condition factor has a root
    within tol of t: then double precision cannot say on which side t lies)."""
    close = False
    for k in range(nc):
        c = fstart[k]
        while c < fstart[k + 1] and events[c] < t:
            c += 1
        if (c < fstart[k + 1] and events[c] - t <= tol) or (c > fstart[k]
                                                             and t - events[c - 1] <= tol):
            close = True
        fcur[k] = c - fstart[k]
    return _tree_value(s, geo, fsign, fstart, fcur, stack), close


@njit(cache=True)
def cutout_hit(s, ox, oy, oz, dx, dy, dz, t0, t1, geo, scratch, shadow):
    """The first root in (t0, t1] of surface s's own factors where its condition holds.

    The surface's traced polys are its factors (multiplicity >= 1) then the condition's
    (multiplicity 0). Every root of every condition factor is found on the stretch where the
    surface can have roots, and each factor's sign read once per gap between its own roots
    (as :func:`region_hit` does); a surface root takes each factor's sign from the gap it lies
    in. A surface root within COINCIDENT of a condition root is doubted (the caller re-solves
    the ray exactly). Returns what :func:`region_hit` does; the root count is the surface's.
    """
    polys = geo.polys
    poly_start, exps, coefs, mult = polys.start, polys.exps, polys.coefs, polys.mult
    events, fsign, fstart = scratch.region_events, scratch.factor_signs, scratch.factor_start
    fcur, stack, point = scratch.factor_cursor, scratch.tree_stack, scratch.point
    p0, p1 = geo.surfaces.poly_start[s], geo.surfaces.poly_start[s + 1]
    nsf = 0
    while p0 + nsf < p1 and mult[p0 + nsf] > 0:
        nsf += 1
    nc = p1 - p0 - nsf
    lo, hi = np.inf, -np.inf
    for j in range(nsf):
        # (region polys keep their own variables: roots.axis_scales scales plain ones)
        a, b, _ = ray_bound(polys, geo.far[0], p0 + j, dx, dy, dz, ox, oy, oz, dx, dy, dz,
                            t0, t1, scratch)
        if a < b:
            lo, hi = min(lo, a), max(hi, b)
    if not lo < hi:
        return np.inf, -1, 0.0, 0, np.inf
    pos = 0
    doubt_from = np.inf
    for k in range(nc):
        fstart[k] = pos
        p = p0 + nsf + k
        stored, doubt = ray_roots(exps, coefs, polys.abs_coefs, polys.abs_by_degree[p],
                                  polys.dense4[p], poly_start[p], poly_start[p + 1], ox, oy, oz,
                                  dx, dy, dz, lo,
                                  hi, scratch, events[pos:], np.bool_(False))
        pos += stored
        doubt_from = min(doubt_from, doubt)
    fstart[nc] = pos
    for k in range(nc):
        p = p0 + nsf + k
        m = fstart[k + 1] - fstart[k]
        for j in range(m + 1):
            a = lo if j == 0 else events[fstart[k] + j - 1]
            b = hi if j == m else events[fstart[k] + j]
            mid = 0.5 * (a + b)
            point[0], point[1], point[2] = ox + mid * dx, oy + mid * dy, oz + mid * dz
            v = evaluate(exps, coefs, poly_start[p], poly_start[p + 1], point)
            fsign[fstart[k] + k + j] = 1.0 if v >= 0.0 else -1.0
    tol = COINCIDENT * (hi - lo)
    best_t, best_p, count = np.inf, -1, 0
    for j in range(nsf):
        p = p0 + j
        a, b, _ = ray_bound(polys, geo.far[0], p, dx, dy, dz, ox, oy, oz, dx, dy, dz, t0,
                            t1, scratch)
        if not a < b:
            continue
        stored, doubt = ray_roots(exps, coefs, polys.abs_coefs, polys.abs_by_degree[p],
                                  polys.dense4[p], poly_start[p], poly_start[p + 1], ox, oy, oz,
                                  dx, dy, dz, a,
                                  b, scratch, events[pos:], np.bool_(False))
        count += stored
        doubt_from = min(doubt_from, doubt)
        for r in range(pos, pos + stored):
            t = events[r]
            if t >= best_t:
                break
            holds, close = _condition_holds(s, t, nc, tol, geo, events, fsign, fstart, fcur,
                                            stack)
            if close:
                doubt_from = min(doubt_from, lo)
            if holds:
                if shadow:
                    return t, p, hi - lo, count, doubt_from
                best_t, best_p = t, p
                break
    return best_t, best_p, hi - lo, count, doubt_from


@njit(cache=True)
def cap_normal(kind, params, px, py, pz):
    """Outward unit normal of the clip volume's boundary at a point on it."""
    if kind == CLIP_SPHERE:
        nx, ny, nz = px - params[0], py - params[1], pz - params[2]
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        return nx / norm, ny / norm, nz / norm
    if kind == CLIP_BOX:
        best, axis, side = np.inf, 0, -1.0
        p = (px, py, pz)
        for a in range(3):
            extent = params[a + 3] - params[a]
            lo = abs(p[a] - params[a]) / extent
            hi = abs(p[a] - params[a + 3]) / extent
            if lo < best:
                best, axis, side = lo, a, -1.0
            if hi < best:
                best, axis, side = hi, a, 1.0
        return (side if axis == 0 else 0.0, side if axis == 1 else 0.0,
                side if axis == 2 else 0.0)
    return 0.0, 0.0, 1.0


def region_hit_if_any(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow):
    """:func:`region_hit` (or, on a surface cut by a condition, :func:`cutout_hit`) in
    kernels; chosen at compile time from the type of ``geo.regions``: a scene without regions
    or condition clips (None there) compiles a stub that never hits."""
    raise NotImplementedError("only callable from Numba code")


@overload(region_hit_if_any, jit_options={"cache": True})
def _region_hit_if_any(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow):
    if isinstance(geo.types[geo.fields.index("regions")], types.NoneType):
        def no_regions(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow):
            return np.inf, np.int64(-1), 0.0, np.int64(0), np.inf
        return no_regions

    def with_regions(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow):
        if geo.surfaces.kind[s] == SURF_CUTOUT:
            return cutout_hit(s, ox, oy, oz, dx, dy, dz, t0, t1, geo, scratch, shadow)
        return region_hit(s, ox, oy, oz, dx, dy, dz, tmin, t0, t1, geo, scratch, shadow)
    return with_regions
