"""The composition of a polynomial along a ray (geometry/implicit.py): compose_dense4, the
straight-line scheme for degree <= 4, gives compose's bits, and both stay within the
composition's error bound of the exact composition (over Q, sharing no code with the tracer)
on random polynomials and rays, far origins (large cancellation) included."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import raytrace
from conftest import SCENES
from raytrace.geometry.implicit import DENSE4, compose, compose_dense4, dense4_table
from raytrace.tracer import kernels

_EPS = np.finfo(np.float64).eps
MONOMIALS = [(i, j, k) for i in range(4, -1, -1) for j in range(4 - i, -1, -1)
             for k in range(4 - i - j, -1, -1)]


def _random_poly(rng, degree):
    """A sorted term table (exps, coefs) of total degree ``degree``: a random subset of the
    monomials of degree <= degree (one of the top degree at least), coefficients of random
    sign spanning 16 orders of magnitude."""
    pool = [m for m in MONOMIALS if sum(m) <= degree]
    top = [m for m in pool if sum(m) == degree]
    chosen = {top[rng.integers(len(top))]}
    chosen |= {m for m in pool if rng.random() < 0.5}
    exps = np.array(sorted(chosen, reverse=True), dtype=np.int64)
    coefs = rng.choice([-1.0, 1.0], len(exps)) * 10.0 ** rng.uniform(-8, 8, len(exps))
    return exps, coefs


def _random_ray(rng):
    scale = 10.0 ** rng.choice([0, 0, 1, 3, 5])  # far origins: large cancellation
    o = rng.normal(size=3) * scale
    d = rng.normal(size=3) * 10.0 ** rng.uniform(-2, 3)
    if rng.random() < 0.2:
        d[rng.integers(3)] = 0.0  # axis-parallel rays: exact zeros in the levels
    return o, d


def _linear_product(rng, degree):
    """The expanded product of ``degree`` random linear forms l(x) = a . x + b (rounded to
    floats), and a far point (|p| ~ 1e3 - 1e5) near the first plane: along rays from there
    the composition's low coefficients cancel by many digits."""
    forms = [(rng.normal(size=3), rng.normal()) for _ in range(degree)]
    poly = {(0, 0, 0): Fraction(1)}
    for a, b in forms:
        new = {}
        for e, c in poly.items():
            for v, w in ((0, a[0]), (1, a[1]), (2, a[2]), (None, b)):
                f = list(e)
                if v is not None:
                    f[v] += 1
                new[tuple(f)] = new.get(tuple(f), Fraction(0)) + c * Fraction(float(w))
        poly = new
    items = sorted(((e, float(c)) for e, c in poly.items() if c != 0), reverse=True)
    exps = np.array([e for e, _ in items], dtype=np.int64)
    coefs = np.array([c for _, c in items])
    a, b = forms[0]
    far = rng.normal(size=3)
    far -= a * (far @ a) / (a @ a)  # a direction within the first plane
    far *= 10.0 ** rng.uniform(3, 5) / np.linalg.norm(far)
    return exps, coefs, far - a * b / (a @ a) + rng.normal(size=3) * 1e-3


def _exact_composition(exps, coefs, o, d):
    """sum_t c_t prod_a (o_a + d_a s)^e_a over Q, as a coefficient list."""
    n = int(exps.sum(axis=1).max())
    total = [Fraction(0)] * (n + 1)
    lines = [(Fraction(float(o[a])), Fraction(float(d[a]))) for a in range(3)]
    for e, c in zip(exps.tolist(), coefs.tolist()):
        p = [Fraction(c)]
        for a in range(3):
            for _ in range(e[a]):
                a0, a1 = lines[a]
                q = [Fraction(0)] * (len(p) + 1)
                for m, v in enumerate(p):
                    q[m] += v * a0
                    q[m + 1] += v * a1
                p = q
        for m, v in enumerate(p):
            total[m] += v
    return total


def _compose(exps, coefs, o, d):
    out = np.full(44, 7.0)  # (entries above the degree must be left alone)
    n = compose(exps, coefs, 0, len(coefs), o, d, out, np.zeros(44), np.zeros(44))
    return n, out


def _dense(exps, coefs, o, d):
    row = dense4_table(exps, coefs, np.array([0, len(coefs)]))[0]
    out = np.full(44, 7.0)
    n = compose_dense4(row, o, d, out)
    return n, out


def test_dense4_table_orders_monomials_as_compose_and_marks_higher_degrees():
    exps = np.array([[1, 0, 0], [0, 0, 1], [0, 0, 0], [5, 0, 0], [0, 0, 0]])
    coefs = np.array([2.0, -3.0, 0.5, 1.0, 4.0])
    table = dense4_table(exps, coefs, np.array([0, 3, 5]))
    assert table.shape == (2, DENSE4 + 1)
    assert table[0, DENSE4] == 1.0 and table[1, DENSE4] == -1.0
    assert table[0, MONOMIALS.index((1, 0, 0))] == 2.0
    assert table[0, MONOMIALS.index((0, 0, 1))] == -3.0
    assert table[0, MONOMIALS.index((0, 0, 0))] == 0.5
    assert np.count_nonzero(table[0, :DENSE4]) == 3
    assert len(MONOMIALS) == DENSE4 and MONOMIALS == sorted(MONOMIALS, reverse=True)


@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_dense4_gives_the_bits_of_compose(degree):
    rng = np.random.default_rng(100 + degree)
    for _ in range(400):
        if rng.random() < 0.3:
            exps, coefs, o = _linear_product(rng, degree)
            d = rng.normal(size=3)
        else:
            exps, coefs = _random_poly(rng, degree)
            o, d = _random_ray(rng)
        n, g = _compose(exps, coefs, o, d)
        m, h = _dense(exps, coefs, o, d)
        assert m == n == degree
        # equal as numbers (a zero's sign may differ, see compose_dense4), bits otherwise
        assert np.array_equal(g[:n + 1], h[:n + 1])
        nonzero = g[:n + 1] != 0.0
        assert np.array_equal(g[:n + 1][nonzero].view(np.int64),
                              h[:n + 1][nonzero].view(np.int64))
        assert (h[n + 1:] == 7.0).all()


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_dense4_is_within_the_composition_error_bound(degree):
    """|g_k - G_k| <= (2 terms + 4 degree + 16) eps A_k, G the exact composition of the
    float polynomial along the float ray, A that of |c| along |o|, |d| (roots._certified's
    bound, which the Bernstein filter's sums up), also where G_k is far below A_k."""
    rng = np.random.default_rng(7 + degree)
    cancelled = 0
    for case in range(200):
        if case % 2:
            exps, coefs = _random_poly(rng, degree)
            o, d = _random_ray(rng)
        else:
            exps, coefs, o = _linear_product(rng, degree)
            d = rng.normal(size=3)
        n, h = _dense(exps, coefs, o, d)
        exact = _exact_composition(exps, coefs, o, d)
        size = _exact_composition(exps, np.abs(coefs), np.abs(o), np.abs(d))
        steps = 2 * len(coefs) + 4 * n + 16
        for k in range(n + 1):
            assert abs(Fraction(float(h[k])) - exact[k]) <= steps * Fraction(_EPS) * size[k]
            if abs(exact[k]) < 1e-6 * size[k]:
                cancelled += 1
    assert cancelled > 50  # the far origins near the planes did cancel


def test_kernels_compose_low_degree_polys_densely():
    """scene_record gives each traced polynomial of degree <= 4 its dense row (from the
    kernels' coefficients) and the others none."""
    for name, dense in (("torus", True), ("barth_sextic", False)):
        arrays = raytrace.prepare(f"{SCENES}/{name}.toml")
        geo = kernels.scene_record(arrays)
        start = geo.polys.start
        for p in range(start.shape[0] - 1):
            row = geo.polys.dense4[p]
            if dense:
                assert row[DENSE4] == 4.0
                assert sorted(row[:DENSE4][row[:DENSE4] != 0].tolist()) == sorted(
                    geo.polys.coefs[start[p]:start[p + 1]].tolist())
            else:
                assert row[DENSE4] == -1.0
