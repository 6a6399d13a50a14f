"""The certifier (solvers/certify.py) against polynomials with known roots: whenever it says
yes, the exact first root in (0, 1] is within its window of the answer it certified.

Roots are dyadic (k / 2^10) and products are formed in exact rational arithmetic, then
rounded once to double; the error bound given to the certifier is that rounding (1 ulp of
each coefficient), so the polynomial the certifier must speak for is the exact one.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from raytrace import config
from raytrace.solvers.certify import certify_first_root, new_certify_scratch

ROWS, INFO = new_certify_scratch()
W = config.CERTIFY_WINDOW


def exact_poly(real_roots, complex_pairs):
    """Ascending exact coefficients of prod (s - r) prod ((s - a)^2 + b^2)."""
    p = [Fraction(1)]
    factors = [[-Fraction(r), Fraction(1)] for r in real_roots]
    factors += [[Fraction(a) ** 2 + Fraction(b) ** 2, -2 * Fraction(a), Fraction(1)]
                for a, b in complex_pairs]
    for f in factors:
        out = [Fraction(0)] * (len(p) + len(f) - 1)
        for i, x in enumerate(p):
            for j, y in enumerate(f):
                out[i + j] += x * y
        p = out
    return p


def certify(exact, s):
    n = len(exact) - 1
    g = np.zeros(config.MAX_DEGREE + 2)
    bound = np.zeros(config.MAX_DEGREE + 2)
    g[:n + 1] = [float(c) for c in exact]
    bound[:n + 1] = [abs(float(c) - c) * 1.0 for c in exact]  # exactly the rounding
    bound[:n + 1] = np.maximum(bound[:n + 1], np.spacing(np.abs(g[:n + 1])))
    return certify_first_root(g, bound, n, s, ROWS, INFO)


@pytest.mark.parametrize("roots, pairs, s, expect", [
    ([0.3, 0.7], [], 0.3, True),
    ([0.3, 0.7], [], 0.7, False),  # a root before the one claimed
    ([0.3, 0.3 + 1e-13], [], 0.3, False),  # a pair double precision cannot separate
    ([0.3, 0.3, 0.7], [], 0.7, False),  # a double root before
    ([0.3, 0.3], [], 0.3, False),  # a double root has no sign change to prove it
    ([0.6], [(0.4, 1e-6)], 0.6, True),  # complex pair close to the axis, before the root
    ([0.6], [(0.4, 1e-6)], -1.0, False),  # "no root" is false
    ([], [(0.4, 1e-6)], -1.0, True),
    ([0.5], [], 0.5 + 10 * W, False),  # outside the window
    ([1.5], [], -1.0, True),  # the root lies beyond the piece
])
def test_known_cases(roots, pairs, s, expect):
    assert certify(exact_poly(roots, pairs), s) == expect


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(-200, 1300), max_size=8),
       st.lists(st.tuples(st.integers(-200, 1200), st.integers(1, 400)), max_size=4),
       st.integers(0, 4))
def test_a_yes_is_always_right(roots, pairs, offset):
    """Certify the double-precision first root (and slightly wrong claims): a yes must match
    the exact first root in (0, 1]."""
    real = [Fraction(k, 1024) for k in roots]
    cpairs = [(Fraction(a, 1024), Fraction(b, 1024) ** 3) for a, b in pairs]  # some very close
    exact = exact_poly(real, cpairs)
    inside = sorted(r for r in real if 0 < r <= 1)
    first = float(inside[0]) if inside else -1.0
    claim = first + (0.0, 1e-12, -1e-12, 3 * W, -3 * W)[offset] if first >= 0 else -1.0
    if certify(exact, claim):
        if claim < 0:
            assert first < 0, "certified 'no root' but there is one"
        else:
            assert first >= 0 and abs(first - claim) <= W
