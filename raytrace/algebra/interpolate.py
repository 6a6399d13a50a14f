"""Surfaces through given points and curves (Sederberg, "point interpolation"), exactly.

The surface is a combination sum a_j b_j(x, y, z) of basis polynomials (default: every
monomial of degree <= n, the (n+1)(n+2)(n+3)/6 coefficients of Table 1) that vanishes at each
point: a homogeneous linear system over Q, solved exactly (FLINT's reduced row echelon form).
Its null space is the family of interpolating surfaces; dimension 1 means the points determine
the surface. Points are exact rationals (a float in a scene file is the rational it denotes),
so the residuals are exactly zero; they are reported in floating point as a check of the
rounding to double precision done afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import flint

from .. import config
from .poly import CONTEXT, Polynomial, gens


class InterpolationError(ValueError):
    """Points that no surface of the basis passes through (the message says why)."""


@dataclass
class Interpolant:
    polynomial: Polynomial
    nullity: int  # dimension of the family of surfaces through the points
    conditions: int  # independent conditions (rank)
    residual: float  # largest |f(p)| over the points with f rounded to double, relative


def monomial_basis(degree: int) -> list[Polynomial]:
    x, y, z = gens()
    return [x ** i * y ** j * z ** k for i in range(degree + 1) for j in range(degree + 1 - i)
            for k in range(degree + 1 - i - j)]


def solve_cost(points: list[tuple[Fraction, Fraction, Fraction]],
               basis: list[Polynomial]) -> float:
    """An estimate of the exact elimination's work, in bit operations: rows x columns x rank,
    times the size of an entry (degree x the points' coordinate bits). Measured: 2e9 takes
    about 4 s on one core (degree 8, 164 points of random doubles); the limit is a quarter."""
    degree = max((max(b.total_degree(), 0) for b in basis), default=0)
    bits = max((max(abs(c.numerator).bit_length(), c.denominator.bit_length())
                for p in points for c in p), default=1)
    rank = min(len(points), len(basis))
    return float(len(points) * len(basis) * rank * max(degree, 1) * max(bits, 1))


def interpolate(points: list[tuple[Fraction, Fraction, Fraction]],
                basis: list[Polynomial]) -> Interpolant:
    """The surface of the basis through the points (the first null vector if not unique).

    Refuses (before any work) a system whose exact solve would exceed
    ``config.INTERPOLATE_MAX_WORK`` (see :func:`solve_cost`)."""
    if not points:
        raise InterpolationError("no points or curves to interpolate")
    cost = solve_cost(points, basis)
    if cost > config.INTERPOLATE_MAX_WORK:
        seconds = cost / 5e8
        raise InterpolationError(
            f"{len(points)} conditions on {len(basis)} coefficients would take about "
            f"{seconds:.0f} s to solve exactly (the limit is about "
            f"{config.INTERPOLATE_MAX_WORK / 5e8:.0f} s); use fewer points, a "
            "lower degree, or shorter coordinates (integers or short decimals solve fastest)")
    fq = [tuple(flint.fmpq(c.numerator, c.denominator) for c in p) for p in points]
    rows = [[b(*p) for b in basis] for p in fq]
    m = flint.fmpq_mat(len(rows), len(basis), [v for r in rows for v in r])
    coeffs, rank = null_vector(m)
    if coeffs is None:
        raise InterpolationError(f"{len(points)} points impose {rank} independent conditions on "
                                 f"{len(basis)} coefficients: no surface of this degree passes "
                                 "through all of them; remove points or raise the degree")
    poly = CONTEXT.constant(0)
    for c, b in zip(coeffs, basis):
        if c != 0:
            poly = poly + c * b
    if poly.is_zero():
        raise InterpolationError("the basis polynomials are dependent; no surface found")
    poly = tidy(poly)
    residual = _residual(poly, points)
    return Interpolant(poly, len(basis) - rank, rank, residual)


def null_vector(m: flint.fmpq_mat) -> tuple[list | None, int]:
    """(a non-zero exact solution of m c = 0 or None if only c = 0, rank of m).

    FLINT's reduced row echelon form; the first free column is set to 1.
    """
    rref, rank = m.rref()
    ncols = m.ncols()
    if rank == ncols:
        return None, rank
    pivots = []
    row = 0
    for col in range(ncols):
        if row < rank and rref[row, col] != 0:
            pivots.append(col)
            row += 1
    f = next(c for c in range(ncols) if c not in pivots)
    coeffs = [flint.fmpq(0)] * ncols
    coeffs[f] = flint.fmpq(1)
    for r, col in enumerate(pivots):
        coeffs[col] = -rref[r, f]
    return coeffs, rank


def tidy(poly: Polynomial) -> Polynomial:
    """Scale to integer coefficients with no common factor (readable in `raytrace info`) when
    they stay short; otherwise so that the largest coefficient is 1 (still exact)."""
    den = 1
    for c in poly.coeffs():
        den = den * int(c.q) // _gcd(den, int(c.q))
    scaled = poly * den
    g = 0
    for c in scaled.coeffs():
        g = _gcd(g, abs(int(c.p)))
    scaled = scaled * flint.fmpq(1, g)
    if max(abs(int(c.p)) for c in scaled.coeffs()) < 10**30:  # (str() of a huge int raises)
        return scaled
    big = max(scaled.coeffs(), key=lambda c: abs(int(c.p)))
    return scaled / big


def _gcd(a: int, b: int) -> int:
    while b:
        a, b = b, a % b
    return a


def _residual(poly: Polynomial, points) -> float:
    terms = [(tuple(int(v) for v in e), int(c.p) / int(c.q))
             for e, c in zip(poly.monoms(), poly.coeffs())]
    scale = max(abs(c) for _, c in terms)
    worst = 0.0
    for p in points:
        x, y, z = (float(v) for v in p)
        try:
            value = sum(c * x ** i * y ** j * z ** k for (i, j, k), c in terms)
            size = sum(abs(c * x ** i * y ** j * z ** k) for (i, j, k), c in terms)
        except OverflowError:  # (a point near 1e308: the diagnostic says so, not a traceback)
            return float("inf")
        worst = max(worst, abs(value) / max(size, scale * 1e-300))
    return worst


def curve_points(segment, count: int) -> list[tuple[Fraction, Fraction, Fraction]]:
    """``count`` exact points of a rational Bezier segment ((deg + 1, 4) homogeneous floats) at
    the parameters k / (count - 1), ends included (so curves that share an end share that
    point exactly and it counts once), by de Casteljau over the rationals."""
    cp = [[Fraction(float(v)) for v in row] for row in segment]
    out = []
    for k in range(count):
        t = Fraction(k, max(count - 1, 1))
        pts = [row[:] for row in cp]
        n = len(pts) - 1
        for r in range(1, n + 1):
            for i in range(n - r + 1):
                pts[i] = [(1 - t) * a + t * b for a, b in zip(pts[i], pts[i + 1])]
        x, y, z, w = pts[0]
        out.append((x / w, y / w, z / w))
    return out
