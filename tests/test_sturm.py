"""The Sturm solver against polynomials with known roots and against exact isolation over Q."""

from __future__ import annotations

import math

import flint
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from naive import exact_real_roots, q
from raytrace.solvers import count_real_roots, real_roots

P = np.polynomial.polynomial
LOST_DOUBLE_ROOTS = 120  # measured 104 of 1000 (2026-12-13); see the test below
SETTINGS = settings(max_examples=150, deadline=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow])


def exact_roots_of_float_coefficients(c, lo=0.0, hi=1.0):
    """Exact distinct real roots of the polynomial whose coefficients are the floats ``c``."""
    return exact_real_roots(flint.fmpq_poly([q(v) for v in c]), lo, hi)


def conditioned_tolerance(c, roots, atol=1e-9):
    """atol plus the error float64 evaluation of g can cause at each root (running-error
    bound of Horner over the derivative): no double-precision solver can do better."""
    c = np.asarray(c, dtype=float)
    dc = P.polyder(c)
    r = np.asarray(roots, dtype=float)
    size = P.polyval(np.abs(r), np.abs(c))
    slope = np.abs(P.polyval(r, dc))
    return atol + 64 * np.finfo(float).eps * size / np.maximum(slope, 1e-300)


def separated(values, gap):
    values = sorted(values)
    return all(b - a >= gap for a, b in zip(values, values[1:]))


@st.composite
def root_sets(draw, max_real=8, max_pairs=4):
    real = draw(st.lists(st.floats(0.001, 0.999), min_size=0, max_size=max_real))
    real = [r for r in real]
    pairs = draw(st.lists(st.tuples(st.floats(-0.5, 1.5), st.floats(0.01, 1.0)),
                          max_size=max_pairs))
    scale = draw(st.sampled_from([1.0, -1.0, 1e-30, 1e30, 3.7]))
    return real, pairs, scale


def build(real, pairs, scale):
    c = np.array([scale])
    for r in real:
        c = P.polymul(c, [-r, 1.0])
    for re, im in pairs:
        c = P.polymul(c, [re * re + im * im, -2 * re, 1.0])
    return c


@SETTINGS
@given(root_sets())
def test_simple_roots_match_exact_isolation(case):
    real, pairs, scale = case
    if not separated(real, 1e-3):
        return
    c = build(real, pairs, scale)
    found = real_roots(c)
    expected = exact_roots_of_float_coefficients(c)
    assert len(found) == len(expected), (c.tolist(), found, expected)
    tol = conditioned_tolerance(c, expected)
    assert np.all(np.abs(found - expected) <= tol), (c.tolist(), found, expected, tol)
    # and the roots we built it from, to the accuracy their conditioning allows
    # (building c rounded each product: allow that error, a few ulps per factor)
    built = sorted(real)
    assert np.all(np.abs(found - built) <= len(c) * conditioned_tolerance(c, built))


@pytest.mark.parametrize("multiplicity", [2, 3, 4])
@pytest.mark.parametrize("k", [1, 13, 32, 47, 63])
def test_lone_multiple_root_is_found_once(k, multiplicity):
    # a root k/64 keeps the float coefficients exact, so it really is a multiple root
    # (rounded coefficients would turn a double root into two close roots or a complex pair)
    c = P.polypow([-k / 64, 1.0], multiplicity)
    found = real_roots(c)
    # a double root is refined on gcd(g, g'), where it is simple: full precision; higher
    # multiplicities are resolved to what float evaluation allows, about eps^(1/(m-1))
    tol = {2: 1e-12, 3: 1e-5, 4: 1e-4}[multiplicity]
    assert len(found) == 1 and abs(found[0] - k / 64) <= tol, (c.tolist(), found)


def test_double_root_among_other_roots_measured():
    """A known limit, measured rather than hidden. An exact double root beside other real
    roots or complex pairs can be lost: the remainder that should vanish is rounding noise
    above the zero test (a running error bound instead loses far more simple roots). Real
    rays are exactly tangent with probability zero, and surfaces given as g^2 are factored
    before tracing; the certification work is to re-solve such rays exactly. This pins the
    rate measured on 1000 random cases (a double root at k/64 with 0-3 simple roots and 0-2
    complex pairs), so that a regression shows and an improvement can tighten it."""
    rng = np.random.default_rng(0)
    lost = 0
    for _ in range(1000):
        ks = rng.choice(np.arange(1, 64), size=4, replace=False)
        c = P.polypow([-ks[0] / 64, 1.0], 2)
        for kk in ks[1:1 + rng.integers(0, 4)]:
            c = P.polymul(c, [-kk / 64, 1.0])
        for _ in range(rng.integers(0, 3)):
            re, im = rng.uniform(-0.5, 1.5), rng.uniform(0.05, 1.0)
            c = P.polymul(c, [re * re + im * im, -2 * re, 1.0])
        found = real_roots(c)
        lost += not np.any(np.abs(found - ks[0] / 64) < 1e-6)
    print(f"double roots lost: {lost} of 1000")
    assert lost <= LOST_DOUBLE_ROOTS, lost


@SETTINGS
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(0.05, 2)), min_size=1, max_size=8))
def test_no_real_roots(pairs):
    # (complex pairs much closer to the real axis, repeated, are numerically double real
    # roots: which answer is right is decided by the exact fallback of the certification work)
    c = build([], pairs, 1.0)
    assert exact_roots_of_float_coefficients(c) == []
    assert list(real_roots(c)) == []


def test_ends_of_the_interval():
    # (0, 1]: a root at 0 is outside, a root at 1 is inside
    assert real_roots(P.polyfromroots([0.0, 0.5])).tolist() == pytest.approx([0.5])
    assert real_roots(P.polyfromroots([0.5, 1.0])).tolist() == pytest.approx([0.5, 1.0])
    tiny = real_roots(P.polyfromroots([1e-12, 0.5, 1 - 1e-12]))
    assert tiny.tolist() == pytest.approx([1e-12, 0.5, 1 - 1e-12], rel=1e-9, abs=1e-15)


def test_endpoint_root_does_not_hide_interior_root():
    # POV-Ray's documented fault: a root near the end returned instead of the interior one
    c = P.polyfromroots([0.3, 0.9999999, 1.7])
    assert real_roots(c)[0] == pytest.approx(0.3, abs=1e-12)
    assert real_roots(c).tolist() == pytest.approx([0.3, 0.9999999], abs=1e-12)


def test_clustered_roots_stay_in_the_cluster():
    c = P.polyfromroots([0.5, 0.5 + 1e-6, 0.8])
    found = real_roots(c)
    assert found[-1] == pytest.approx(0.8, abs=1e-12)
    assert 1 <= len(found) - 1 <= 2
    assert all(0.5 - 1e-6 <= f <= 0.5 + 2e-6 for f in found[:-1])


def test_tangent_double_root():
    # a ray tangent to a sphere: t^2 - 2 t + 1 = (t - 1)^2 on (0, 2]
    assert real_roots([1.0, -2.0, 1.0], 0, 2).tolist() == pytest.approx([1.0], abs=1e-8)
    assert count_real_roots([1.0, -2.0, 1.0], 0, 2) == 1


def test_square_never_changes_sign():
    g = P.polyfromroots([0.2, 0.6])
    f = P.polymul(g, g)
    assert real_roots(f).tolist() == pytest.approx([0.2, 0.6], abs=1e-7)


@pytest.mark.parametrize("degree", [20, 30, 36, 40])
def test_high_degree(degree):
    rng = np.random.default_rng(degree)
    real = np.sort(rng.choice(np.linspace(0.05, 0.95, 10), size=4, replace=False))
    pairs = [(rng.uniform(-1, 2), rng.uniform(0.3, 1.0)) for _ in range((degree - 4) // 2)]
    c = build(list(real), pairs, 1.0)
    assert len(c) - 1 == degree
    expected = exact_roots_of_float_coefficients(c)
    found = real_roots(c)
    assert len(found) == len(expected)
    assert np.all(np.abs(found - expected) <= conditioned_tolerance(c, expected))


def test_any_interval_is_mapped_to_unit():
    c = P.polyfromroots([-1234.5, 0.001, 7.25, 1e4])
    # mapped to [0, 1], a root is resolved relative to the interval's length, not to itself:
    # measured 4e-10 here, 2e-14 of the length 22000
    assert real_roots(c, -2000, 2e4).tolist() == pytest.approx([-1234.5, 0.001, 7.25, 1e4],
                                                              rel=1e-12, abs=1e-13 * 22000)


def test_validation():
    with pytest.raises(ValueError):
        real_roots([])
    with pytest.raises(ValueError):
        real_roots([1.0, np.nan])
    with pytest.raises(ValueError):
        real_roots(np.ones(50))
    with pytest.raises(ValueError):
        real_roots([1.0, 1.0], 1.0, 0.0)


@SETTINGS
@given(root_sets(max_real=4, max_pairs=3))
def test_bernstein_filter_never_hides_a_root(case):
    from raytrace.solvers.sturm import certainly_no_root
    real, pairs, scale = case
    c = build(real, pairs, scale)
    exact = exact_roots_of_float_coefficients(c, -1e-300, 1.0)
    if certainly_no_root(np.ascontiguousarray(c), len(c) - 1):
        assert exact == [], (c.tolist(), exact)


def test_bernstein_filter_proves_simple_cases():
    from raytrace.solvers.sturm import certainly_no_root
    assert certainly_no_root(np.array([1.0, 0.0, 1.0]), 2)        # 1 + s^2
    assert certainly_no_root(np.array([-2.0, 1.0]), 1)            # root at 2
    assert not certainly_no_root(np.array([-0.5, 1.0]), 1)        # root at 0.5
    assert not certainly_no_root(np.array([0.25, -1.0, 1.0]), 2)  # double root at 0.5


def _split(c, err, depth=3):
    from raytrace.solvers.sturm import bernstein_row_margin, bernstein_split
    g = np.ascontiguousarray(c, dtype=float)
    n = len(g) - 1
    rows = np.zeros((2 * depth + 1, n + 1))
    bernstein_row_margin(g, n, rows[0])
    return bernstein_split(g, n, err, rows, depth)


def _exact_in(c, shift, lo, hi):
    """Exact distinct roots in (lo, hi] of the float polynomial c with shift added to c[0]."""
    coeffs = [q(v) for v in c]
    coeffs[0] += q(shift)
    return exact_real_roots(flint.fmpq_poly(coeffs), lo, hi)


@SETTINGS
@given(root_sets(max_real=4, max_pairs=3),
       st.sampled_from([0.0, 1e-12, 1e-6]), st.sampled_from([1, 3, 5]),
       st.floats(-0.3, 0.3))
def test_bernstein_split_claims_only_what_exact_isolation_confirms(case, rel_err, depth, lift):
    """A split verdict of no root (1) must hold for every polynomial within ``err`` of g (here
    checked on g +- err, by exact isolation over Q on [0, 1]), and one of a root (-1) must too:
    the conversion's and de Casteljau's rounding are covered by the bound. ``lift`` moves g
    up or down by a fraction of its size, making near misses and shallow dips."""
    real, pairs, scale = case
    c = build(real, pairs, scale)
    size = float(np.abs(c).sum())
    c = c.copy()
    c[0] += lift * size
    err = rel_err * size
    verdict = _split(c, err, depth)
    for shift in (-err, err) if err else (0.0,):
        roots = _exact_in(c, shift, -1e-300, 1.0)  # [0, 1]
        if verdict == 1:
            assert roots == [], (c.tolist(), err, roots)
        elif verdict == -1:
            assert [r for r in roots if 0.0 < r < 1.0], (c.tolist(), err, roots)


@pytest.mark.parametrize("delta", [1e-2, 1e-6, 1e-12])
def test_bernstein_split_ends_near_misses_and_proves_shallow_dips(delta):
    """(s - 1/2)^2 + delta misses the axis by delta at s = 1/2: the filter on [0, 1] cannot
    tell (coefficients 1/4, -1/4, 1/4), its halves can; with - delta it dips below, and a
    half's end values (1/4 and -delta) prove the root."""
    assert _split([0.25 + delta, -1.0, 1.0], 0.0) == 1
    assert _split([0.25 - delta, -1.0, 1.0], 0.0) == -1
    # an error bound larger than the miss decides nothing
    assert _split([0.25 + delta, -1.0, 1.0], 4.0 * delta) == 0
    assert _split([0.25 - delta, -1.0, 1.0], 4.0 * delta) == 0


@pytest.mark.parametrize("value", [5e-324, 1e-310, 2.0 ** -1022, 1e-300, 0.75, 1.0, 3.0,
                                   1e300, 2.0 ** 1021, 2.0 ** 1022, 1.7e308])
def test_sturm_normalization_is_frexps_power_of_two(value):
    """The exponent-bit shortcut of _normalize gives libm's 2^-e (frexp) exactly, subnormal and
    huge norms (where 2^-e would not be normal: those keep frexp and ldexp) included."""
    import math

    from raytrace.solvers.sturm import _normalize
    for sign in (1.0, -1.0):
        row = np.array([0.5 * value, sign * value])
        scale = _normalize(row, 1)
        with np.errstate(over="ignore"):  # (2^1073 for the least subnormal: inf, as libm's)
            expected = float(np.ldexp(1.0, -math.frexp(value)[1]))
        assert scale == expected
        if expected < np.inf:
            assert row[1] == sign * value * scale and 0.5 <= abs(row[1]) < 1.0


@SETTINGS
@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=41),
       st.sampled_from([1.0, 1e-200, 1e200]))
def test_bernstein_row_is_within_its_tolerance_of_the_exact_coefficients(coefs, scale):
    """The filter's Bernstein coefficients (Pascal's rule on g_i / C(n, i)) against the exact
    rational ones, sum_i C(k, i) / C(n, i) g_i over Q: within 4 (n + 1) eps sum |g_i| (the
    ``tol`` every verdict of the filter and the split allows for), and the margin is the
    least |b_k| less tol exactly when all keep one sign beyond tol."""
    from fractions import Fraction
    from math import comb

    from raytrace.solvers.sturm import bernstein_row_margin
    g = np.array(coefs) * scale
    n = len(g) - 1
    row = np.zeros(n + 1)
    margin = bernstein_row_margin(g, n, row)
    size = float(np.abs(g).sum())
    tol = 4.0 * (n + 1) * np.finfo(float).eps * size
    for k in range(n + 1):
        exact = sum(Fraction(comb(k, i), comb(n, i)) * Fraction(float(g[i]))
                    for i in range(k + 1))
        assert abs(Fraction(float(row[k])) - exact) <= Fraction(tol) / 4, (k, row[k], exact)
    if all(row > tol) or all(row < -tol):
        assert margin == np.abs(row).min() - tol > 0.0
    else:
        assert margin == -1.0


def _isolate(c, err, depth=3):
    from raytrace.solvers.sturm import bernstein_isolate, bernstein_row_margin
    g = np.ascontiguousarray(c, dtype=float)
    n = len(g) - 1
    rows = np.zeros((2 * depth + 1, n + 1))
    bernstein_row_margin(g, n, rows[0])
    return bernstein_isolate(g, n, err, rows, depth)


@SETTINGS
@given(root_sets(max_real=4, max_pairs=3),
       st.sampled_from([0.0, 1e-12, 1e-6]), st.sampled_from([1, 3, 5]),
       st.floats(-0.3, 0.3))
def test_bernstein_isolation_counts_what_exact_isolation_finds(case, rel_err, depth, lift):
    """Descartes' rule on the Bernstein pieces: a verdict of no root (1) holds for every
    polynomial within ``err`` of g, and one of ``count`` roots (2) gives exactly the distinct
    roots exact isolation finds in [0, 1] (checked on g +- err), with the interval (a, b]
    holding the first of them and no other, and its parent dyadic interval (the one
    bisection looked at before it) holding another (the stop of first_root's bisection)."""
    real, pairs, scale = case
    c = build(real, pairs, scale)
    size = float(np.abs(c).sum())
    c = c.copy()
    c[0] += lift * size
    err = rel_err * size
    verdict, count, a, b = _isolate(c, err, depth)
    for shift in (-err, err) if err else (0.0,):
        roots = _exact_in(c, shift, -1e-300, 1.0)
        if verdict == 1:
            assert roots == [], (c.tolist(), err, roots)
        if verdict == 2:
            assert len(roots) == count and 0.0 < roots[0] and roots[-1] < 1.0, (
                c.tolist(), err, roots, count)
            assert [r for r in roots if a < r <= b] == [roots[0]], (c.tolist(), a, b, roots)
            width = b - a
            if width < 1.0:
                lo = math.floor(a / (2 * width)) * 2 * width
                assert len([r for r in roots if lo < r <= lo + 2 * width]) >= 2, (
                    c.tolist(), a, b, roots)


@SETTINGS
@given(root_sets(max_real=4, max_pairs=3), st.floats(-0.3, 0.3))
def test_isolated_first_root_is_first_roots_own_answer(case, lift):
    """Where the Bernstein pieces isolate the roots, the first root found from that interval
    without a Sturm sequence is the exact first root to within what double precision can
    resolve, and the same float first_root finds with its Sturm sequence (its third value,
    whether the sequence ended at a constant, is not compared: a multiple complex root, as
    in (s - 1/4)(s^2 + 1)^2, makes it False, while every root on [0, 1] is simple)."""
    from raytrace.solvers.sturm import first_root, isolated_first_root, new_scratch
    real, pairs, scale = case
    c = build(real, pairs, scale)
    c = c.copy()
    c[0] += lift * float(np.abs(c).sum())
    verdict, count, a, b = _isolate(c, 0.0)
    if verdict != 2:
        return
    g = np.ascontiguousarray(c)
    root = isolated_first_root(g, len(g) - 1, a, b)
    if root == -2.0:
        return
    exact = exact_roots_of_float_coefficients(c, -1e-300, 1.0)
    assert abs(root - exact[0]) <= conditioned_tolerance(c, [exact[0]])[0], (c.tolist(), root,
                                                                           exact)
    seq, degs = new_scratch()
    sturm_root, sturm_count, _ = first_root(g.copy(), len(g) - 1, seq, degs)
    assert (root, count) == (sturm_root, sturm_count), (c.tolist(), root, sturm_root)


def test_bernstein_isolation_of_two_and_three_roots():
    """(s - 0.3)(s - 0.6): the halves hold one root each, so bisection stops at (0, 1/2];
    (s - 0.1)(s - 0.2)(s - 0.9): the first two share (0, 1/4] and are apart in its halves,
    so it stops at (0, 1/8]. A double root (s - 1/2)^2 is never isolated (its Bernstein
    coefficients touch zero on every piece holding it), nor decided as rootless."""
    assert _isolate(P.polyfromroots([0.3, 0.6]), 0.0) == (2, 2, 0.0, 0.5)
    assert _isolate(P.polyfromroots([0.1, 0.2, 0.9]), 0.0) == (2, 3, 0.0, 0.125)
    assert _isolate(P.polyfromroots([0.5, 0.5]), 0.0)[0] == 0
    assert _isolate([1.0, 0.0, 1.0], 0.0)[0] == 1
