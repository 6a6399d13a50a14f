"""Rays double precision could not decide, re-solved exactly.

The kernels flag a ray (``doubt``) when a Sturm sequence on its way to the answer ended at a
non-constant gcd (a multiple or clustered root: tangent rays, rays through singular points),
or when a piece was still ill-conditioned or parity-inconsistent after the last halving, and
the certifier (solvers/certify.py) could not prove the kernel's answer anyway. For those rays
only, f(o + t d) is composed exactly over Q (a float64 origin and direction are
exact rationals), and the smallest root of its square-free part in the clip interval found
exactly: up to degree 6 by bisection on an exact Sturm sequence between doubles, above by
FLINT/Arb isolation after Descartes' rule has checked the interval holds a root. The result
is what exact arithmetic says about the rounded ray; the count of such rays is the
``diag.resolved`` channel.

Solid regions are re-solved the same way: every real root of every factor on the clip
interval, each factor's sign between its own roots evaluated exactly at a rational point, and
the events swept in order as the kernel does (tracer/region.py). A surface cut by a
condition keeps its first root where the condition holds, each condition factor's sign at
that root decided exactly (:func:`signs_at_root`: Arb balls refined until the sign is certain,
and a factor sharing the root with the surface counted as positive).
"""

from __future__ import annotations

import flint
import numpy as np

from ..arrays import SceneArrays
from ..geometry.clip import clip_interval
from ..layout import R_AND, R_LEAF, R_NOT, R_OR, R_XOR, SURF_CUTOUT, SURF_REGION


def _q(x: float) -> flint.fmpq:
    num, den = float(x).as_integer_ratio()
    return flint.fmpq(num, den)


def ray_polynomial(poly, origin, direction) -> flint.fmpq_poly:
    """F(t) = poly(origin + t direction) exactly (poly: fmpq_mpoly in x, y, z), by FLINT's
    multivariate composition (C; the power-table loop below took 0.7 s a ray on a dense
    degree-40 surface of 12341 terms, this 0.13 s)."""
    if hasattr(poly, "compose") and hasattr(flint, "fmpq_mpoly_ctx"):
        ctx = flint.fmpq_mpoly_ctx.get(("t",))
        (t,) = ctx.gens()
        G = poly.compose(*[_q(origin[a]) + _q(direction[a]) * t for a in range(3)], ctx=ctx)
        coeffs = [flint.fmpq(0)] * (1 if G.is_zero() else G.total_degree() + 1)
        for (e,), c in zip(G.monoms(), G.coeffs()):
            coeffs[e] = c
        return flint.fmpq_poly(coeffs)
    return _ray_polynomial_loop(poly, origin, direction)


def _ray_polynomial_loop(poly, origin, direction) -> flint.fmpq_poly:
    lines = [flint.fmpq_poly([_q(origin[a]), _q(direction[a])]) for a in range(3)]
    powers: list[dict[int, flint.fmpq_poly]] = [{0: flint.fmpq_poly([1])} for _ in range(3)]

    def power(axis: int, e: int) -> flint.fmpq_poly:
        table = powers[axis]
        if e not in table:
            table[e] = power(axis, e - 1) * lines[axis]
        return table[e]

    total = flint.fmpq_poly([0])
    for (i, j, k), c in zip(poly.monoms(), poly.coeffs()):
        total += power(0, int(i)) * power(1, int(j)) * power(2, int(k)) * c
    return total


def _sign_variations(F: flint.fmpq_poly) -> int:
    signs = [c > 0 for c in F.coeffs() if c != 0]
    return sum(1 for a, b in zip(signs, signs[1:]) if a != b)


def _roots_inside(F: flint.fmpq_poly, lo: float, hi: float) -> int:
    """An upper bound on the roots of F in (lo, hi) by Descartes' rule of signs: 0 proves
    there is none (then Arb is never asked), with the same parity as their number."""
    a = _q(lo)
    if hi == np.inf:
        return _sign_variations(F(flint.fmpq_poly([a, 1])))  # F(lo + x), x > 0
    width = _q(hi) - a
    G = F(flint.fmpq_poly([a, width])).coeffs()  # on (0, 1); then (1+x)^n G(1/(1+x))
    n = len(G) - 1
    return _sign_variations(flint.fmpq_poly(G[::-1])(flint.fmpq_poly([1, 1]))) if n > 0 else 0


def real_roots(F: flint.fmpq_poly, lo: float, hi: float) -> list[float]:
    """The distinct real roots of F in (lo, hi], ascending (nearest doubles).

    Descartes' rule first: when it proves the interval empty, the roots elsewhere are never
    isolated (``(1e200 x)^2 + y^2 + z^2 - 1`` has root pairs 1e-200 apart behind the camera,
    which took Arb 90 ms a ray to separate)."""
    if F.degree() < 1:
        return []
    square_free = F / F.gcd(F.derivative())
    if square_free.degree() < 1:
        return []
    if _roots_inside(square_free, lo, hi) == 0 and (hi == np.inf or square_free(_q(hi)) != 0):
        return []
    found = []
    for root, _ in square_free.complex_roots():
        if root.imag != 0:  # Arb returns real roots with an exactly zero imaginary part
            continue
        t = float(root.real.mid())
        if lo < t <= hi:
            found.append(t)
    return sorted(found)


#: Up to this degree the first root is found by bisection on an exact Sturm sequence (cheap
#: at low degree, and it never separates roots closer than a double apart, which Arb must);
#: above it, Arb isolates the roots (an exact Sturm sequence of degree 40 takes seconds).
STURM_DEGREE = 6


def _sturm_changes(seq, x) -> int:
    count, last = 0, 0
    for p in seq:
        v = p(x)
        s = (v > 0) - (v < 0)
        if s:
            if last and s != last:
                count += 1
            last = s
    return count


def _changes_at_infinity(seq) -> int:
    count, last = 0, 0
    for p in seq:
        s = 1 if p.coeffs()[-1] > 0 else -1
        if last and s != last:
            count += 1
        last = s
    return count


def _first_root_sturm(sq: flint.fmpq_poly, lo: float, hi: float) -> float:
    """The smallest root of the square-free sq in (lo, hi] to the nearest double, by
    bisection on exact Sturm counts between doubles: no two roots ever need separating."""
    seq = [sq, sq.derivative()]
    while seq[-1].degree() > 0:
        r = -(seq[-2] % seq[-1])
        if r == 0:
            break
        seq.append(r)
    a = lo
    va = _sturm_changes(seq, _q(a))
    vb = _changes_at_infinity(seq) if hi == np.inf else _sturm_changes(seq, _q(hi))
    if va - vb <= 0:
        return np.inf
    b = hi
    if b == np.inf:  # a finite end: double until the first root is inside
        b = max(1.0, 2.0 * abs(a))
        while va - _sturm_changes(seq, _q(b)) <= 0:
            b *= 2.0
    while True:
        mid = 0.5 * (a + b)
        if not a < mid < b:
            break  # adjacent doubles: the root is in (a, b]
        vm = _sturm_changes(seq, _q(mid))
        if va - vm >= 1:
            b = mid
        else:
            a, va = mid, vm
    if sq(_q(b)) == 0:
        return b
    # the root lies strictly between two adjacent doubles: the nearer one
    half = (_q(a) + _q(b)) / 2
    return a if va - _sturm_changes(seq, half) >= 1 else b


def first_root(F: flint.fmpq_poly, lo: float, hi: float) -> float:
    """Smallest real root of F in (lo, hi], or inf; multiple roots count once."""
    if 1 <= F.degree() <= STURM_DEGREE:
        square_free = F / F.gcd(F.derivative())
        if square_free.degree() >= 1:
            return _first_root_sturm(square_free, lo, hi)
        return np.inf
    roots = real_roots(F, lo, hi)
    return roots[0] if roots else np.inf


def _sign_between(F: flint.fmpq_poly, lo: float, hi: float) -> float:
    """The sign of F between two consecutive roots (or interval ends), exactly."""
    value = F(_q(0.5 * (lo + hi)))
    if value == 0:  # the midpoint rounded onto a root: roots closer than a double apart
        value = F(_q(lo) * flint.fmpq(3, 4) + _q(hi) * flint.fmpq(1, 4))
    return 1.0 if value >= 0 else -1.0


def _tree_value(arrays: SceneArrays, s: int, signs: list[float]) -> bool:
    """Region s's boolean tree with its factors at the given signs (tracer/region.py)."""
    stack: list[bool] = []
    for op, leaf in arrays.region_prog[arrays.region_prog_start[s]:
                                       arrays.region_prog_start[s + 1]]:
        if op == R_LEAF:
            sign = 1.0
            for k in arrays.leaf_factor[arrays.leaf_start[leaf]:arrays.leaf_start[leaf + 1]]:
                sign *= signs[k]
            stack.append(sign == arrays.leaf_want[leaf])
        elif op == R_NOT:
            stack[-1] = not stack[-1]
        else:
            b, a = stack.pop(), stack.pop()
            stack.append({R_AND: a and b, R_OR: a or b, R_XOR: a != b}[int(op)])
    return stack[0]


def region_hit_exact(arrays: SceneArrays, s: int, fz, origin, direction, tmin: float,
                     t0: float, t1: float) -> tuple[float, int]:
    """(t, traced poly or -1): where the ray first enters region s in (t0, t1], exactly."""
    p0 = int(arrays.surf_poly_start[s])
    cap = int(arrays.surf_poly_start[s + 1]) - 1
    polys = [ray_polynomial(f, origin, direction) for f, _ in fz.factors]
    roots = [real_roots(F, t0, t1) for F in polys]
    # each factor's sign on each stretch between its own roots
    signs = []
    for F, rs in zip(polys, roots):
        ends = [t0] + rs + [t1]
        signs.append([_sign_between(F, ends[j], ends[j + 1]) for j in range(len(ends) - 1)])
    cursor = [0] * len(polys)
    inside = _tree_value(arrays, s, [signs[k][0] for k in range(len(polys))])
    if inside and t0 > tmin:
        return t0, cap
    for t in sorted({r for rs in roots for r in rs}):
        first = -1
        for k, rs in enumerate(roots):
            while cursor[k] < len(rs) and rs[cursor[k]] == t:
                cursor[k] += 1
                first = k if first < 0 else first
        now = _tree_value(arrays, s, [signs[k][cursor[k]] for k in range(len(polys))])
        if now and not inside:
            return t, p0 + first
        inside = now
    return np.inf, -1


#: Arb working precisions tried in turn (bits) before a sign is declared undecidable (a common
#: root is found exactly by a gcd first, so this is only reached by roots 2^-4096 apart)
_PRECISIONS = (64, 128, 256, 512, 1024, 4096)


def _arb_poly(F: flint.fmpq_poly) -> flint.arb_poly:
    return flint.arb_poly([flint.arb(c) for c in F.coeffs()])


def signs_at_root(F: flint.fmpq_poly, lo: float, hi: float,
                  conditions: list) -> list[tuple[float, list[float]]]:
    """Each distinct real root of F in (lo, hi], ascending (nearest doubles), with the sign
    of every polynomial of ``conditions`` at that root, decided exactly: where a condition
    shares the root (their gcd vanishes there) its sign is 0, reported as +1 (the kernel's
    convention for a value of exactly 0); otherwise Arb's balls are refined until the value's
    ball excludes 0."""
    if F.degree() < 1:
        return []
    sq = F / F.gcd(F.derivative())
    if sq.degree() < 1 or not real_roots(sq, lo, hi):
        return []
    common = [sq.gcd(G) for G in conditions]
    saved = flint.ctx.prec
    try:
        for prec in _PRECISIONS:
            flint.ctx.prec = prec
            roots = [r.real for r, _ in sq.complex_roots() if r.imag == 0]
            out, decided = [], True
            for r in roots:
                t = float(r.mid())
                if not lo < t <= hi:
                    continue
                signs = []
                for G, H in zip(conditions, common):
                    if H.degree() >= 1 and any(h.overlaps(r) for h in
                                               (x.real for x, _ in H.complex_roots()
                                                if x.imag == 0)):
                        # a root of the gcd in r's ball: the same root if no other root of sq
                        # is near (sq's balls are disjoint), else refine
                        if sum(1 for q in roots if q.overlaps(r)) == 1:
                            signs.append(1.0)
                            continue
                        decided = False
                        break
                    v = _arb_poly(G)(r)
                    if v > 0:
                        signs.append(1.0)
                    elif v < 0:
                        signs.append(-1.0)
                    else:
                        decided = False
                        break
                if not decided:
                    break
                out.append((t, signs))
            if decided:
                return sorted(out, key=lambda e: e[0])
    finally:
        flint.ctx.prec = saved
    raise ArithmeticError("a condition's sign at a root could not be decided at 4096 bits")


def cutout_hit_exact(arrays: SceneArrays, s: int, fz, origin, direction, t0: float,
                     t1: float) -> tuple[float, int]:
    """(t, traced poly or -1): the first root of surface s's factors in (t0, t1] where its
    condition clip holds, every sign exactly."""
    p0 = int(arrays.surf_poly_start[s])
    conds = [ray_polynomial(g, origin, direction) for g in arrays.conditions[s]]
    best_t, best_p = np.inf, -1
    for k, (factor, _) in enumerate(fz.factors):
        for t, signs in signs_at_root(ray_polynomial(factor, origin, direction), t0,
                                      min(t1, best_t), conds):
            if t < best_t and _tree_value(arrays, s, signs):
                best_t, best_p = t, p0 + k
                break
    return best_t, best_p


def closest_hit_exact(arrays: SceneArrays, origin, direction, tmin: float,
                      tmax: float) -> tuple[float, int]:
    """(t, traced poly or -1): the nearest hit over the algebraic surfaces, solid regions and
    surfaces cut by conditions, exactly."""
    best_t, best_p = np.inf, -1
    o = np.ascontiguousarray(origin, dtype=np.float64)
    d = np.ascontiguousarray(direction, dtype=np.float64)
    for s, fz in enumerate(arrays.factorizations):
        if fz is None:
            continue
        t0, t1 = clip_interval(arrays.surf_clip_kind[s], arrays.surf_clip[s], o, d, tmin,
                               min(tmax, best_t))
        if not t0 < t1:
            continue
        if arrays.surf_kind[s] in (SURF_REGION, SURF_CUTOUT):
            t, p = (region_hit_exact(arrays, s, fz, o, d, tmin, t0, t1)
                    if arrays.surf_kind[s] == SURF_REGION else
                    cutout_hit_exact(arrays, s, fz, o, d, t0, t1))
            if t < best_t:
                best_t, best_p = t, p
            continue
        for k, (factor, _) in enumerate(fz.factors):
            t = first_root(ray_polynomial(factor, o, d), t0, t1)
            if t < best_t:
                best_t, best_p = t, int(arrays.surf_poly_start[s]) + k
    return best_t, best_p


def resolve_batch(arrays: SceneArrays, origins, directions, tmin, tmax, t, poly, normal,
                  doubt) -> int:
    """Re-solve the rays marked in ``doubt`` exactly, updating t, poly and normal in place;
    returns how many there were."""
    from . import kernels
    from .records import new_trace_scratch

    rays = np.flatnonzero(doubt)
    if rays.size == 0:
        return 0
    geo = kernels.scene_record(arrays)
    scratch = new_trace_scratch()
    for r in rays:
        o, d = origins[r], directions[r]
        t[r], poly[r] = closest_hit_exact(arrays, o, d, float(tmin[r]), float(tmax[r]))
        if poly[r] >= 0:
            p = o + t[r] * d
            normal[r] = kernels.oriented_normal(p[0], p[1], p[2], d[0], d[1], d[2], int(poly[r]),
                                                geo, scratch)
        else:
            normal[r] = 0.0
    return int(rays.size)
