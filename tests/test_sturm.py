"""The Sturm solver against polynomials with known roots and against exact isolation over Q."""

from __future__ import annotations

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
