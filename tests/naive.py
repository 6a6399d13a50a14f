"""Plain-Python references for the kernels, kept independent of them (stumpy's naive.py).

Everything here is exact: floats are converted to the rationals they are, polynomials are
FLINT ``fmpq_poly`` and real roots are isolated by an exact Sturm sequence over Q. (Except
``singular_points``: plain float Newton, used only to aim rays at nodes.)
"""

from __future__ import annotations

from fractions import Fraction

import flint
import numpy as np


def q(x) -> flint.fmpq:
    """The exact rational value of a float (or int, or Fraction)."""
    f = Fraction(x)
    return flint.fmpq(f.numerator, f.denominator)


def ray_polynomial(poly, origin, direction) -> flint.fmpq_poly:
    """F(t) = poly(origin + t direction), exactly (poly is an fmpq_mpoly in x, y, z)."""
    X = flint.fmpq_poly([q(origin[0]), q(direction[0])])
    Y = flint.fmpq_poly([q(origin[1]), q(direction[1])])
    Z = flint.fmpq_poly([q(origin[2]), q(direction[2])])
    total = flint.fmpq_poly([0])
    cache: dict[tuple[str, int], flint.fmpq_poly] = {}

    def power(name, base, e):
        key = (name, e)
        if key not in cache:
            cache[key] = base**e
        return cache[key]

    for (i, j, k), c in zip(poly.monoms(), poly.coeffs()):
        total += power("x", X, i) * power("y", Y, j) * power("z", Z, k) * c
    return total


def _sign(v) -> int:
    return (v > 0) - (v < 0)


def _changes(seq, x) -> int:
    count, last = 0, 0
    for p in seq:
        s = _sign(p(x))
        if s:
            if last and s != last:
                count += 1
            last = s
    return count


def exact_real_roots(F: flint.fmpq_poly, lo, hi, bits: int = 80) -> list[float]:
    """Distinct real roots of F in (lo, hi], ascending, each to ``bits`` bits then rounded."""
    if F.degree() < 1:
        return []
    lo, hi = q(lo), q(hi)
    sq = F / F.gcd(F.derivative())  # square-free part: same distinct roots, all simple
    seq = [sq, sq.derivative()]
    while seq[-1].degree() > 0:
        r = -(seq[-2] % seq[-1])
        if r == 0:
            break
        seq.append(r)
    roots: list[float] = []

    def isolate(a, va, b, vb):
        n = va - vb
        if n <= 0:
            return
        if n == 1:
            roots.append(_refine(sq, a, b, bits))
            return
        m = (a + b) / 2
        vm = _changes(seq, m)
        isolate(a, va, m, vm)
        isolate(m, vm, b, vb)

    isolate(lo, _changes(seq, lo), hi, _changes(seq, hi))
    return roots


def _refine(sq, a, b, bits) -> float:
    """Bisect (a, b], which holds one simple root of sq, to ``bits`` bits."""
    if sq(b) == 0:
        return float(Fraction(int(b.p), int(b.q)))
    sa = _sign(sq(a))
    if sa == 0:  # a is the previous root (simple): the sign just right of it is sq'(a)'s
        sa = _sign(sq.derivative()(a))
    for _ in range(bits + 64):
        m = (a + b) / 2
        sm = _sign(sq(m))
        if sm == 0:
            return float(Fraction(int(m.p), int(m.q)))
        if sm == sa:
            a = m
        else:
            b = m
        if b - a < abs(b) * flint.fmpq(1, 2**bits) + flint.fmpq(1, 2**1000):
            break
    m = (a + b) / 2
    return float(Fraction(int(m.p), int(m.q)))


def first_root_reference(poly_factors, origin, direction, lo, hi):
    """Smallest exact root in (lo, hi] over the given factors: (t, factor index) or (inf, -1)."""
    best, which = float("inf"), -1
    for n, f in enumerate(poly_factors):
        roots = exact_real_roots(ray_polynomial(f, origin, direction), lo, hi)
        if roots and roots[0] < best:
            best, which = roots[0], n
    return best, which


def singular_points(poly, size: float, seed: int = 0, starts: int = 400) -> list:
    """Points where f and its gradient vanish (nodes), in the cube |x|, |y|, |z| <= size.

    Newton on grad f = 0 (the Hessian from the exact partial derivatives) from random starts;
    a critical point is kept when f vanishes there too, and duplicates are merged. ``poly`` is
    a FLINT fmpq_mpoly in x, y, z. Independent of the tracer (plain floats)."""
    terms = [(tuple(int(e) for e in m), float(c)) for m, c in zip(poly.monoms(), poly.coeffs())]

    def derivative(ts, axis):
        out = []
        for e, c in ts:
            if e[axis]:
                e2 = list(e)
                e2[axis] -= 1
                out.append((tuple(e2), c * e[axis]))
        return out

    grad = [derivative(terms, a) for a in range(3)]
    hess = [[derivative(grad[a], b) for b in range(3)] for a in range(3)]

    def value(ts, p):
        return sum(c * p[0] ** e[0] * p[1] ** e[1] * p[2] ** e[2] for e, c in ts)

    scale = sum(abs(c) * size ** sum(e) for e, c in terms)
    rng = np.random.default_rng(seed)
    found: list = []
    for p in rng.uniform(-size, size, (starts, 3)):
        for _ in range(60):
            g = np.array([value(grad[a], p) for a in range(3)])
            h = np.array([[value(hess[a][b], p) for b in range(3)] for a in range(3)])
            try:
                step = np.linalg.solve(h, g)
            except np.linalg.LinAlgError:
                break
            p = p - step
            if not np.all(np.abs(p) <= 2 * size):
                break
            if np.linalg.norm(step) < 1e-15 * size:
                break
        if (np.all(np.abs(p) <= size) and abs(value(terms, p)) < 1e-12 * scale
                and all(np.linalg.norm(p - f) > 1e-9 * size for f in found)):
            found.append(p)
    return found
