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

from dataclasses import dataclass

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


#: The first root is found by bisection on Sturm counts (it never separates roots closer
#: than a double apart, which isolation must), in Arb balls first. Where no ball sequence
#: decides, up to this degree the counts are made with rationals; above it FLINT isolates the
#: roots exactly instead (an exact Sturm sequence of degree 40 takes seconds).
STURM_DEGREE = 6


@dataclass
class ExactWork:
    """What the exact path did in one render or batch (the summary line reports it)."""

    rays: int = 0  # rays re-solved
    arb_counts: int = 0  # Sturm sign counts decided in Arb balls (at most ARB_BITS bits)
    rational_counts: int = 0  # ... that needed exact rational arithmetic
    isolations: int = 0  # high-degree rays whose roots were isolated by FLINT (exactly)

    def describe(self) -> str:
        """A phrase for the summary line, e.g. '12 ray(s) re-solved exactly (...)'."""
        how = []
        if self.arb_counts:
            how.append(f"{self.arb_counts} Sturm counts in Arb balls of at most {ARB_BITS} bits")
        if self.rational_counts:
            how.append(f"{self.rational_counts} with rationals")
        if self.isolations:
            how.append(f"{self.isolations} ray(s) isolated by FLINT above degree {STURM_DEGREE}")
        return f"{self.rays} ray(s) re-solved exactly" + (f" ({', '.join(how)})" if how else "")


#: Arb working precisions (bits) tried in turn for a Sturm count, then exact rationals. The
#: remainders cancel about as many bits as the coefficients' size over the answer's (a
#: 1e200-scaled quadric: 1330 bits), unknown beforehand, so the precision grows fourfold up
#: to a cap. A ball's cost hardly grows with the rationals' size: (1e50 x)^6 + y^6 + z^6 - 1
#: gave rational sequences of thousands of digits, 18 ms a ray, 0.8 ms in balls.
_STURM_BITS = (128, 512, 2048, 4096)
ARB_BITS = _STURM_BITS[-1]


class _Sturm:
    """A square-free polynomial's Sturm sequence, counting sign changes at rationals: first
    as a sequence of Arb ball polynomials (bounded precision; each ball holds the exact
    coefficient, every divisor's leading ball excludes 0, so the balls' signs are the exact
    sequence's), exactly with rationals only where no ball sequence decides."""

    def __init__(self, sq: flint.fmpq_poly, work: ExactWork | None, rationals: bool = True):
        self.sq = sq
        self.work = work
        self.rationals = rationals  # False: raise _NoBalls where rationals would be needed
        self._balls: dict[int, list | None] = {}
        self._exact: list | None = None
        self._first = 0  # precisions below _STURM_BITS[_first] gave no ball sequence

    def _ball_sequence(self, prec: int) -> list | None:
        if prec not in self._balls:
            flint.ctx.prec = prec
            seq = [flint.arb_poly([flint.arb(c) for c in self.sq.coeffs()])]
            seq.append(seq[0].derivative())
            while seq[-1].degree() > 0:
                if not _excludes_zero(seq[-1].coeffs()[-1]):
                    seq = None  # a divisor's degree is not certain at this precision
                    break
                r = -(seq[-2] % seq[-1])
                while r.degree() >= 0 and r.coeffs()[-1] == 0:  # (exact zeros only)
                    r = r.truncate(r.degree())
                if r.degree() < 0 or not _excludes_zero(r.coeffs()[-1]):
                    seq = None  # a zero or uncertain remainder: the exact sequence decides
                    break
                seq.append(r)
            self._balls[prec] = seq
        return self._balls[prec]

    def _exact_sequence(self) -> list:
        if self._exact is None:
            seq = [self.sq, self.sq.derivative()]
            while seq[-1].degree() > 0:
                r = -(seq[-2] % seq[-1])
                if r == 0:
                    break
                seq.append(r)
            self._exact = seq
        return self._exact

    def changes(self, x: flint.fmpq) -> int:
        """Sign changes of the sequence at x (zeros skipped), exactly."""
        saved = flint.ctx.prec
        try:
            for k in range(self._first, len(_STURM_BITS)):
                prec = _STURM_BITS[k]
                seq = self._ball_sequence(prec)
                if seq is None:
                    if k == self._first:
                        self._first += 1
                    continue
                flint.ctx.prec = prec
                xa = flint.arb(x)
                signs = []
                for p in seq:
                    v = p(xa)
                    if v > 0:
                        signs.append(1)
                    elif v < 0:
                        signs.append(-1)
                    else:
                        break  # the ball holds 0 (maybe exactly 0: only rationals can say)
                else:
                    if self.work is not None:
                        self.work.arb_counts += 1
                    return sum(1 for a, b in zip(signs, signs[1:]) if a != b)
        finally:
            flint.ctx.prec = saved
        if not self.rationals:
            raise _NoBalls
        if self.work is not None:
            self.work.rational_counts += 1
        return _sturm_changes(self._exact_sequence(), x)

    def sign(self, x: flint.fmpq) -> int:
        """The sign of sq at x, exactly (balls first)."""
        saved = flint.ctx.prec
        try:
            for prec in _STURM_BITS[self._first:]:
                if self._ball_sequence(prec) is None:
                    continue
                flint.ctx.prec = prec
                v = self._balls[prec][0](flint.arb(x))
                if v > 0 or v < 0:
                    return 1 if v > 0 else -1
        finally:
            flint.ctx.prec = saved
        v = self.sq(x)
        return (v > 0) - (v < 0)

    def refine(self, a: float, b: float) -> float | None:
        """The nearest double to the only root of sq in (a, b], by Newton's method kept
        inside a sign bracket, in balls; None unless a sign change across the double's
        rounding cell (between the midpoints to its neighbours) proves it."""
        if self._first >= len(_STURM_BITS):
            return None
        fa, fb = self.sign(_q(a)), self.sign(_q(b))
        if fa == 0 or fb == 0 or fa == fb:
            return None  # a root at an end: the bisection decides
        x = 0.5 * (a + b)
        if not a < x < b:
            return None
        prec = _STURM_BITS[self._first]
        saved = flint.ctx.prec
        try:
            flint.ctx.prec = prec
            P, D = self._balls[prec][0], self._balls[prec][1]
            for _ in range(200):
                v = P(flint.arb(x))
                if not (v > 0 or v < 0):
                    break  # within the ball's width of the root
                if (v > 0) == (fa > 0):
                    a = x
                else:
                    b = x
                d = D(flint.arb(x))
                step = float((v / d).mid()) if (d > 0 or d < 0) else np.nan
                nxt = x - step
                if not a < nxt < b:
                    nxt = 0.5 * (a + b)
                if nxt == x or not a < nxt < b:
                    break
                x = nxt
        finally:
            flint.ctx.prec = saved
        below, above = np.nextafter(x, -np.inf), np.nextafter(x, np.inf)
        if not np.isfinite(below) or not np.isfinite(above):
            return None
        cell_lo, cell_hi = (_q(x) + _q(below)) / 2, (_q(x) + _q(above)) / 2
        s_lo, s_hi = self.sign(cell_lo), self.sign(cell_hi)
        if s_lo * s_hi < 0:
            return float(x)
        return None

    def changes_at_infinity(self) -> int:
        """Sign changes at +infinity: the leading coefficients' signs (a ball sequence's
        exclude 0, so they are the exact ones')."""
        for prec in _STURM_BITS[self._first:]:
            seq = self._ball_sequence(prec)
            if seq is not None:
                signs = [1 if p.coeffs()[-1] > 0 else -1 for p in seq]
                return sum(1 for a, b in zip(signs, signs[1:]) if a != b)
            self._first += 1
        if not self.rationals:
            raise _NoBalls
        return _changes_at_infinity(self._exact_sequence())


class _NoBalls(Exception):
    """No Arb ball sequence decided, and rationals were not to be used."""


def _excludes_zero(c: flint.arb) -> bool:
    return bool(c > 0 or c < 0)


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


def _first_root_sturm(sq: flint.fmpq_poly, lo: float, hi: float,
                      work: ExactWork | None = None, rationals: bool = True) -> float:
    """The smallest root of the square-free sq in (lo, hi] to the nearest double: Sturm
    counts between doubles isolate it (no two roots ever need separating), then Newton's
    method in balls within the isolating interval, the result proven by a sign change across
    its rounding cell; bisection on Sturm counts down to adjacent doubles where that fails.
    Without ``rationals``, raises _NoBalls where the balls cannot decide."""
    seq = _Sturm(sq, work, rationals)
    a = lo
    va = seq.changes(_q(a))
    vb = seq.changes_at_infinity() if hi == np.inf else seq.changes(_q(hi))
    if va - vb <= 0:
        return np.inf
    b = hi
    if b == np.inf:  # a finite end: double until the first root is inside
        b = max(1.0, 2.0 * abs(a))
        vb = seq.changes(_q(b))
        while va - vb <= 0:
            b *= 2.0
            vb = seq.changes(_q(b))
    while True:
        if va - vb == 1:  # (a, b] isolates the first root
            t = seq.refine(a, b)
            if t is not None:
                return t
            vb = -1  # (bisect to the end)
        mid = 0.5 * (a + b)
        if not a < mid < b:
            break  # adjacent doubles: the root is in (a, b]
        vm = seq.changes(_q(mid))
        if va - vm >= 1:
            b, vb = mid, (vm if vb >= 0 else -1)
        else:
            a, va = mid, vm
    if sq(_q(b)) == 0:
        return b
    # the root lies strictly between two adjacent doubles: the nearer one
    half = (_q(a) + _q(b)) / 2
    return a if va - seq.changes(half) >= 1 else b


def first_root(F: flint.fmpq_poly, lo: float, hi: float,
               work: ExactWork | None = None) -> float:
    """Smallest real root of F in (lo, hi], or inf; multiple roots count once."""
    if 1 <= F.degree() <= STURM_DEGREE:
        square_free = F / F.gcd(F.derivative())
        if square_free.degree() >= 1:
            return _first_root_sturm(square_free, lo, hi, work)
        return np.inf
    if F.degree() >= 1:  # above: an exact Sturm sequence is too costly, but balls are not
        square_free = F / F.gcd(F.derivative())
        try:
            return _first_root_sturm(square_free, lo, hi, work, rationals=False)
        except _NoBalls:
            pass
    if work is not None and F.degree() >= 1:
        work.isolations += 1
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
                      tmax: float, work: ExactWork | None = None) -> tuple[float, int]:
    """(t, traced poly or -1): the nearest hit over the algebraic surfaces, solid regions and
    surfaces cut by conditions, exactly; ``work`` counts what it took."""
    if work is not None:
        work.rays += 1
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
            t = first_root(ray_polynomial(factor, o, d), t0, t1, work)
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
