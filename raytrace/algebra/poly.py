"""Exact multivariate polynomials over the rationals, backed by python-flint.

FLINT's ``fmpq_mpoly`` gives exact arithmetic and multivariate factoring over Q; both are far
faster and better tested than anything we would write by hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np

CONTEXT = flint.fmpq_mpoly_ctx.get(("x", "y", "z"), "deglex")

#: The polynomial type: ``flint.fmpq_mpoly`` in the variables x, y, z.
Polynomial = flint.fmpq_mpoly


def gens() -> tuple[Polynomial, Polynomial, Polynomial]:
    """The polynomials x, y, z."""
    return CONTEXT.gens()


def constant(value: int | Fraction) -> Polynomial:
    """The constant polynomial ``value`` (exact)."""
    value = Fraction(value)
    return CONTEXT.constant(flint.fmpq(value.numerator, value.denominator))


def from_terms(terms: dict[tuple[int, int, int], Fraction | int]) -> Polynomial:
    """Build a polynomial from ``{(i, j, k): c}`` meaning ``sum c x^i y^j z^k``."""
    data = {}
    for exps, c in terms.items():
        c = Fraction(c)
        if c:
            key = tuple(int(e) for e in exps)
            q = data.get(key, flint.fmpq(0)) + flint.fmpq(c.numerator, c.denominator)
            data[key] = q
    return CONTEXT.from_dict(data) if data else CONTEXT.constant(0)


def coefficient_fraction(c: flint.fmpq) -> Fraction:
    return Fraction(int(c.p), int(c.q))


def polynomial_to_arrays(poly: Polynomial, normalized: bool = False
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Exponents (n x 3, int64) and float64 coefficients, sorted by (i, j, k) descending.

    The order is the one the nested-Horner composition kernel expects. With ``normalized`` the
    coefficients are first divided, exactly, by the largest in magnitude (so integers of
    hundreds of digits, as interpolation can produce, still round to doubles). Raises
    OverflowError when a coefficient does not fit in a double.
    """
    items = sorted(zip(poly.monoms(), poly.coeffs()), reverse=True)
    exps = np.array([m for m, _ in items], dtype=np.int64).reshape(-1, 3)
    coefs = np.empty(len(items), dtype=np.float64)
    fractions = [coefficient_fraction(c) for _, c in items]
    if normalized and fractions:
        big = max(abs(f) for f in fractions)
        fractions = [f / big for f in fractions]
    for n, f in enumerate(fractions):
        coefs[n] = float(f)  # correctly rounded; raises OverflowError
    return exps, coefs


@dataclass(frozen=True)
class Factorization:
    """``poly = content * prod(factor ** multiplicity)``, factors irreducible over Q."""

    content: Fraction
    factors: tuple[tuple[Polynomial, int], ...]

    def format(self) -> str:
        parts = []
        for f, m in self.factors:
            text = f"({f})"
            parts.append(text if m == 1 else f"{text}^{m}")
        body = " * ".join(parts) if parts else "1"
        if self.content == 1:
            return body
        return f"{self.content} * {body}"


def factor(poly: Polynomial) -> Factorization:
    """Factor exactly over the rationals, with multiplicities.

    Each factor is scaled to integer coefficients with a positive leading term (FLINT's
    convention is a monic factor; we rescale to primitive integer form, which reads better and
    keeps float conversion exact for small integers).
    """
    content, factors = poly.factor()
    content = coefficient_fraction(content)
    normalized = []
    for f, m in factors:
        denominators = [coefficient_fraction(c).denominator for c in f.coeffs()]
        lcm = math.lcm(*denominators)
        scaled = f * lcm
        numerators = [abs(coefficient_fraction(c).numerator) for c in scaled.coeffs()]
        g = math.gcd(*numerators)
        scaled = scaled / g
        scale = Fraction(lcm, g)
        content /= scale ** int(m)
        normalized.append((scaled, int(m)))
    normalized.sort(key=lambda fm: (fm[0].total_degree(), str(fm[0])))
    return Factorization(content=content, factors=tuple(normalized))

