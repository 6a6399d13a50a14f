"""Exact polynomials in x, y, z: a safe expression parser, rational arithmetic and factoring."""

from .expr import ExpressionError, parse_polynomial
from .poly import Factorization, Polynomial, factor, from_terms, gens, polynomial_to_arrays

__all__ = [
    "ExpressionError",
    "Factorization",
    "Polynomial",
    "factor",
    "from_terms",
    "gens",
    "parse_polynomial",
    "polynomial_to_arrays",
]
