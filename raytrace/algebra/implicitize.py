"""Rational parametrizations: base points, the implicit degree, and implicitization, exactly.

A rational patch x = f1/f4, y = f2/f4, z = f3/f4 is kept as exact polynomials over Q:

* ``triangle``: homogeneous forms F_i(S, T, U) of degree n (a triangular patch's barycentric
  coordinates, or s = S/U, t = T/U of power-basis expressions). Parameter space is P^2 and
  a surface without base points has implicit degree n^2.
* ``tensor``: polynomials f_i(s, t) of degree (m, n) (a tensor-product Bezier patch on
  [0, 1]^2). Parameter space is P^1 x P^1 and the generic implicit degree is 2 m n.

A base point is a common zero of all four (Sederberg). Two plane sections
a = sum c_i f_i = 0, b = sum d_i f_i = 0 in general position meet in n^2 (or 2mn) points; the
r of them at base points do not map to the surface, so a general line meets it n^2 - r (2mn - r)
times: the implicit degree of a one-to-one parametrization.

Method (exact but for the printed coordinates): a random projective (Moebius) change of
parameters puts every base point in the affine chart with distinct s; the resultant
Res_t(a, b)(s) then has one root per intersection point, with the intersection multiplicity as
its multiplicity. Its factors shared by Res_t(a, c) and Res_t(b, c) for a third random section
c are those over base points. r is the sum of their degrees times multiplicities; the points
themselves are then found numerically (complex) and mapped back.

Implicitization: the polynomial F of least degree d with F(f1/f4, f2/f4, f3/f4) = 0, i.e.
sum c_ijk f1^i f2^j f3^k f4^(d-i-j-k) = 0 identically: an exact null space over Q.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from fractions import Fraction
from math import comb, factorial

import flint
import numpy as np

from .. import config
from .interpolate import null_vector, tidy
from .poly import CONTEXT, Polynomial, gens


class ImplicitizationError(ValueError):
    """A parametrization this module cannot treat (the message says why)."""


@dataclass(frozen=True)
class Parametrization:
    kind: str  # "triangle" (forms in x = S, y = T, z = U) or "tensor" (polys in x = s, y = t)
    polys: tuple  # (f1, f2, f3, f4) as Polynomial
    degree: tuple  # (n,) or (m, n)
    # a tensor patch's net degree when its polynomials have lower degree (a degree-elevated
    # net); ``degree`` is then the polynomials' true degree, which the base points count in
    nominal: tuple | None = None

    @property
    def generic_degree(self) -> int:
        return self.degree[0] ** 2 if self.kind == "triangle" else 2 * self.degree[0] * \
            self.degree[1]


@dataclass(frozen=True)
class BasePoint:
    coords: tuple  # homogeneous: (S, T, U) complex, or ((S0, S1), (T0, T1)) for tensor
    multiplicity: int  # how often two general plane sections meet there


@dataclass(frozen=True)
class BasePoints:
    points: tuple[BasePoint, ...]
    r: int  # intersections at base points, with multiplicity
    generic_degree: int  # n^2 or 2 m n
    formula: str  # "n^2 - r" or "2mn - r"

    @property
    def implicit_degree(self) -> int:
        return self.generic_degree - self.r


def _q(value: float) -> flint.fmpq:
    """The decimal a control point was written as (the shortest repr of the float), exactly:
    as the equation parser reads 0.1 as 1/10, so the implicit equation stays readable."""
    f = Fraction(repr(float(value)))
    return flint.fmpq(f.numerator, f.denominator)


def from_forms(forms, n: int) -> Parametrization:
    """Homogeneous forms of degree n in S, T, U (the x, y, z of the polynomial context)."""
    return Parametrization("triangle", tuple(forms), (n,))


def from_expressions(polys) -> Parametrization:
    """Power-basis x(s, t), y, z, w (s, t as the context's x, y): homogenized with U = z."""
    n = max(p.total_degree() for p in polys)
    forms = []
    _, _, u = gens()
    for p in polys:
        form = CONTEXT.constant(0)
        for (i, j, _), c in zip(p.monoms(), p.coeffs()):
            form += CONTEXT.from_dict({(i, j, n - i - j): c})
        forms.append(form)
    return from_forms(forms, n)


def from_triangle(rows, n: int) -> Parametrization:
    """Scene-ordered homogeneous control rows of a degree-n triangle (patches/triangular.py):
    F = sum n!/(i! j! k!) b_ijk S^i T^j U^k, the barycentric coordinates homogeneous."""
    forms = [CONTEXT.constant(0) for _ in range(4)]
    for k, row in enumerate(rows):
        for j, point in enumerate(row):
            i = n - k - j
            mono = CONTEXT.from_dict({(i, j, k): flint.fmpq(
                factorial(n), factorial(i) * factorial(j) * factorial(k))})
            for c in range(4):
                forms[c] += mono * _q(float(point[c]))
    return from_forms(forms, n)


def from_tensor(cp: np.ndarray) -> Parametrization:
    """A tensor-product rational Bezier patch (m+1, n+1, 4) homogeneous, on [0, 1]^2."""
    m, n = cp.shape[0] - 1, cp.shape[1] - 1
    s, t, _ = gens()

    def bern(k, deg, v):
        return comb(deg, k) * v ** k * (1 - v) ** (deg - k)

    bs = [bern(i, m, s) for i in range(m + 1)]
    bt = [bern(j, n, t) for j in range(n + 1)]
    polys = [CONTEXT.constant(0) for _ in range(4)]
    for i in range(m + 1):
        for j in range(n + 1):
            b = bs[i] * bt[j]
            for c in range(4):
                if cp[i, j, c] != 0.0:
                    polys[c] += b * _q(float(cp[i, j, c]))
    # A net that is degree-elevated in s or t (a row of weights, straight rows of points) has
    # polynomials of lower degree than the net's: homogenized to the net's degree they would
    # all share a power of the homogenizing variable, a fake curve of base points at infinity.
    # Count in the polynomials' true degree (if the patch is still a surface: both >= 1).
    true = (max(int(f.degrees()[0]) for f in polys if not f.is_zero()),
            max(int(f.degrees()[1]) for f in polys if not f.is_zero()))
    if true != (m, n) and min(true) >= 1:
        return Parametrization("tensor", tuple(polys), true, nominal=(m, n))
    return Parametrization("tensor", tuple(polys), (m, n))


def _generic_chart(par: Parametrization, rng: random.Random):
    """The four polynomials after a random change of parameters, in the affine chart (x, y),
    and the map back to homogeneous parameters."""
    x, y, z = gens()
    if par.kind == "triangle":
        while True:
            mat = [[rng.randint(-5, 5) for _ in range(3)] for _ in range(3)]
            if flint.fmpz_mat(mat).det() != 0:
                break
        lin = [mat[r][0] * x + mat[r][1] * y + mat[r][2] for r in range(3)]
        polys = [f.compose(*lin) for f in par.polys]

        def back(s0, t0):
            v = np.array([s0, t0, 1.0])
            return tuple(complex(c) for c in np.asarray(mat, dtype=float) @ v)
        return polys, back
    m, n = par.degree
    while True:
        a = [rng.randint(-5, 5) for _ in range(8)]
        if a[0] * a[3] - a[1] * a[2] != 0 and a[4] * a[7] - a[5] * a[6] != 0:
            break
    # s = (a0 s' + a1) / (a2 s' + a3), t likewise, cleared of denominators: degree (m, n) again
    num_s, den_s = a[0] * x + a[1], a[2] * x + a[3]
    num_t, den_t = a[4] * y + a[5], a[6] * y + a[7]
    polys = []
    for f in par.polys:
        g = CONTEXT.constant(0)
        for (i, j, _), c in zip(f.monoms(), f.coeffs()):
            g += c * num_s ** i * den_s ** (m - i) * num_t ** j * den_t ** (n - j)
        polys.append(g)

    def back(s0, t0):
        return ((a[0] * s0 + a[1], a[2] * s0 + a[3]), (a[4] * t0 + a[5], a[6] * t0 + a[7]))
    return polys, back


def _section(polys, rng):
    out = CONTEXT.constant(0)
    for f in polys:
        out += rng.randint(-9, 9) * f
    return out


def _univariate(p: Polynomial) -> flint.fmpq_poly:
    coeffs = [flint.fmpq(0)] * (int(p.degrees()[0]) + 1)
    for (i, _, _), c in zip(p.monoms(), p.coeffs()):
        coeffs[int(i)] += c
    return flint.fmpq_poly(coeffs)


def _in_y(p: Polynomial, s0: complex) -> np.ndarray:
    """Coefficients (ascending in y) of p(s0, y) for a complex s0."""
    out = np.zeros(int(p.degrees()[1]) + 1, dtype=complex)
    for (i, j, _), c in zip(p.monoms(), p.coeffs()):
        out[int(j)] += float(int(c.p)) / float(int(c.q)) * s0 ** int(i)
    return out


def base_points(par: Parametrization, seed: int = 1) -> BasePoints:
    """The base points of ``par`` with multiplicities, and r (see the module docstring)."""
    if any(f.is_zero() for f in par.polys[3:]):
        raise ImplicitizationError("the weight polynomial is zero")
    rng = random.Random(seed)
    polys, back = _generic_chart(par, rng)
    a, b, c = (_section(polys, rng) for _ in range(3))
    res_ab = _univariate(a.resultant(b, "y"))
    if res_ab.is_zero():
        raise ImplicitizationError("the parametric polynomials share a common factor: a whole "
                                   "curve of base points (the patch degenerates)")
    common = res_ab.gcd(_univariate(a.resultant(c, "y"))).gcd(
        _univariate(b.resultant(c, "y")))
    points, r = [], 0
    if common.degree() > 0:
        _, factors = res_ab.factor()
        for p, mult in factors:
            if (common % p).is_zero():
                r += p.degree() * int(mult)
                for root, _ in p.complex_roots():
                    s0 = complex(float(root.real.mid()), float(root.imag.mid()))
                    points.append(BasePoint(back(s0, _common_t(polys, s0)), int(mult)))
    formula = "n^2 - r" if par.kind == "triangle" else "2mn - r"
    return BasePoints(tuple(points), r, par.generic_degree, formula)


def _common_t(polys, s0: complex) -> complex:
    """The t where every f_i(s0, t) vanishes: the candidate root that fits all best, polished
    by Newton on the one of them where it is a simple root (a double root of one f_i is only
    good to sqrt(eps))."""
    rows = [r for r in (_in_y(p, s0) for p in polys if p.degrees()[1] > 0)
            if np.abs(r).sum() > 0]
    if not rows:
        return 0.0
    candidates = np.concatenate([np.polynomial.polynomial.polyroots(r) for r in rows])
    if candidates.size == 0:
        return 0.0
    P = np.polynomial.polynomial

    def misfit(t0):
        return sum(abs(P.polyval(t0, r)) / np.abs(r).sum() for r in rows)
    t0 = complex(min(candidates, key=misfit))
    row = max(rows, key=lambda r: abs(P.polyval(t0, P.polyder(r))) / np.abs(r).sum())
    for _ in range(4):
        slope = P.polyval(t0, P.polyder(row))
        if slope == 0:
            break
        t0 -= P.polyval(t0, row) / slope
    return complex(t0)


def format_point(bp: BasePoint) -> str:
    """Homogeneous coordinates, scaled so the first non-zero one is 1, simple values exact."""
    def scaled(v):
        v = np.asarray(v, dtype=complex)
        v = np.where(np.abs(v) > 1e-9 * np.abs(v).max(), v, 0.0)
        k = next(i for i in range(v.size) if v[i] != 0)
        return v / v[k]

    def num(z: complex) -> str:
        def part(x):
            f = Fraction(x).limit_denominator(1000)
            return str(f) if abs(float(f) - x) < 1e-9 else f"{x:.9g}"
        re, im = z.real, z.imag
        if abs(im) < 1e-9:
            return part(re)
        ims = {"1": "i", "-1": "-i"}.get(part(im), part(im) + "i")
        if abs(re) < 1e-9:
            return ims
        return f"{part(re)}{'+' if not ims.startswith('-') else ''}{ims}"

    if isinstance(bp.coords[0], tuple):
        s, t = (scaled(c) for c in bp.coords)
        text = f"(s0 : s1, t0 : t1) = ({num(s[0])} : {num(s[1])}, {num(t[0])} : {num(t[1])})"
        if s[1] != 0 and t[1] != 0:
            text += f", (s, t) = ({num(s[0] / s[1])}, {num(t[0] / t[1])})"
        else:
            text += " (at infinity)"
    else:
        v = scaled(bp.coords)
        text = f"(S : T : U) = ({' : '.join(num(c) for c in v)})"
        if v[2] != 0:
            text += f", (s, t) = ({num(v[0] / v[2])}, {num(v[1] / v[2])})"
        else:
            text += " (at infinity)"
    return text + (f", multiplicity {bp.multiplicity}" if bp.multiplicity > 1 else "")


@dataclass(frozen=True)
class Implicit:
    polynomial: Polynomial
    degree: int
    predicted: int  # n^2 - r or 2mn - r
    nullity: int  # dimension of the solution space at that degree (1: unique)


def implicitize(par: Parametrization, max_degree: int | None = None) -> Implicit:
    """The implicit equation of least degree (exact), searched up to the predicted degree."""
    predicted = base_points(par).implicit_degree
    limit = min(predicted, max_degree or config.IMPLICITIZE_MAX_DEGREE)
    if predicted > limit:
        raise ImplicitizationError(f"the implicit degree is {predicted} (from the base points); "
                                   f"implicitization is limited to degree {limit}")
    f1, f2, f3, f4 = par.polys
    for d in range(1, limit + 1):
        monos = [(i, j, k) for i in range(d + 1) for j in range(d + 1 - i)
                 for k in range(d + 1 - i - j)]
        products = [f1 ** i * f2 ** j * f3 ** k * f4 ** (d - i - j - k) for i, j, k in monos]
        keys = sorted({e for p in products for e in p.monoms()})
        index = {e: r for r, e in enumerate(keys)}
        entries = [flint.fmpq(0)] * (len(keys) * len(monos))
        for col, p in enumerate(products):
            for e, c in zip(p.monoms(), p.coeffs()):
                entries[index[e] * len(monos) + col] = c
        coeffs, rank = null_vector(flint.fmpq_mat(len(keys), len(monos), entries))
        if coeffs is None:
            continue
        x, y, z = gens()
        poly = CONTEXT.constant(0)
        for c, (i, j, k) in zip(coeffs, monos):
            if c != 0:
                poly += c * x ** i * y ** j * z ** k
        return Implicit(tidy(poly), d, predicted, len(monos) - rank)
    raise ImplicitizationError(f"no implicit equation of degree <= {limit} vanishes on the "
                               "patch (is it a surface? is the weight zero?)")
