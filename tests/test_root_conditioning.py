"""Multiple and clustered roots along a ray: raytrace.intersect against roots known exactly.

The ray polynomials here have double and triple roots, pairs of roots 2^-20 .. 2^-40 of the
size apart (single or doubled), complex pairs, and coefficients scaled by 2^-100 .. 2^100;
rounding turns a multiple root into a simple one or a close simple pair, which none of the
Sturm solver's own tests (ill-conditioned piece, broken parity, a gcd, a near-constant
remainder) notices. The tracer's root conditioning test (roots.root_pinned) must send every
ray whose root double precision cannot pin down to the exact path: every returned t lies
within 1e-9 of the size of the exact first root.

Each surface is f = P(n . p) + (m . (p - o)) G(p): P a product of known factors in one
variable (Fractions, dyadic roots), n and m integer vectors with m perpendicular to the ray's
direction d, so along the ray o + t d the second term vanishes and the roots in t are those of
P, known exactly, while f itself is irreducible (its factorization does not split the
multiple root off). Nothing here shares code with the tracer.
"""

from __future__ import annotations

import random
from fractions import Fraction as F
from typing import NamedTuple

import numpy as np
import pytest

import raytrace
from conftest import scene_text
from raytrace.scene.parse import parse_scene_text

SEEDS = 240


def _lit(c: F) -> str:
    """An exact rational literal for the equation parser."""
    c = F(c)
    return f"({c.numerator}/{c.denominator})"


def _scene(equation: str, size: F):
    h = float(size)
    clip = f"{{ box = [[-{h!r}, -{h!r}, -{h!r}], [{h!r}, {h!r}, {h!r}]] }}"
    return parse_scene_text(scene_text(f'[[surface]]\nequation = "{equation}"\nclip = {clip}'))


class Case(NamedTuple):
    """One seeded surface and ray: along o + t d, f = scale * P(t) with
    P(t) = prod over ``roots`` of nd (t - r), times positive factors (the complex pairs)."""

    equation: str
    size: F
    origin: list
    direction: list
    first_root: F
    kinds: str
    roots: list
    nd: F


def _case(seed) -> Case:
    """A seeded surface and ray with known roots (see :class:`Case`)."""
    rng = random.Random(seed)
    size = F(2) ** rng.choice([-6, 0, 6])
    while True:  # a unit direction the tracer's own normalization leaves as it is (it
        # traces d / |d| rounded: the rounded ray would leave the plane m . (p - o) = 0)
        v = np.array([rng.gauss(0.0, 1.0) for _ in range(3)])
        v /= np.linalg.norm(v)
        big = np.max(np.abs(v))
        if np.linalg.norm(v / big) * big == 1.0:
            break
    d = [F(float(c)) for c in v]
    target = [F(rng.randint(-8, 8), 16) * size for _ in range(3)]
    step = 4 * size  # o lies outside the box, o + step d = target (to rounding) inside it
    o = [F(float(target[a] - step * d[a])) for a in range(3)]
    while True:
        n = [rng.randint(-3, 3) for _ in range(3)]
        nd = sum(n[a] * d[a] for a in range(3))
        if abs(nd) > 0.1:
            break
    no = sum(n[a] * o[a] for a in range(3))
    unit = size  # roots t = step + offset * unit (|offset| <= 0.4) stay inside the box

    u = " + ".join(f"{_lit(n[k])}*{'xyz'[k]}" for k in range(3))

    def linear(t):  # n . p - n . (o + t d): zero where the ray reaches t
        return f"({u} - {_lit(no + t * nd)})"

    factors, roots, kinds, degree = [], [], [], 0
    top = rng.randint(3, 10)
    while degree < top:
        kind = rng.choice(["double", "triple", "pair", "double pair", "simple", "complex"])
        t = step + F(rng.randint(-400, 400), 1000) * unit
        gap = F(1, 2 ** rng.randint(20, 40)) * unit
        ts = {"simple": [t], "double": [t, t], "triple": [t, t, t], "pair": [t, t + gap],
              "double pair": [t, t, t + gap, t + gap], "complex": [None, None]}[kind]
        if degree + len(ts) > 10:
            break
        if kind == "complex":  # a pair 0.1 .. 0.4 of the size off the real axis
            width = F(rng.randint(100, 400), 1000) * unit * nd
            factors.append(f"({linear(t)}^2 + {_lit(width * width)})")
        else:
            factors += [linear(r) for r in ts]
            roots += ts
        degree += len(ts)
        kinds.append(kind)
    if not roots:  # (at least one real root on the ray)
        t = step + F(rng.randint(-400, 400), 1000) * unit
        factors += [linear(t), linear(t)]
        roots, degree = [t, t], degree + 2
        kinds.append("double")
    # + (m . (p - o)) G(p), m = d x e: zero on the ray, and f irreducible
    while True:
        e = [rng.randint(-3, 3) for _ in range(3)]
        m = [d[1] * e[2] - d[2] * e[1], d[2] * e[0] - d[0] * e[2], d[0] * e[1] - d[1] * e[0]]
        if sum(c * c for c in m) > F(1, 10):
            break
    plane = " + ".join(f"{_lit(m[k])}*({'xyz'[k]} - {_lit(o[k])})" for k in range(3))
    g = []
    for _ in range(rng.randint(1, 3)):
        i = rng.randint(0, 2)
        j = rng.randint(0, 2 - i)
        k = rng.randint(0, 2 - i - j)
        c = rng.choice([-3, -2, -1, 1, 2, 3]) * size ** (degree - 1 - i - j - k)
        g.append(f"{_lit(c)}*x^{i}*y^{j}*z^{k}")
    scale = F(2) ** rng.choice([-100, -40, 0, 40, 100])
    equation = f"{_lit(scale)}*({'*'.join(factors)} + ({plane})*({' + '.join(g)}))"
    return Case(equation, size, o, d, min(roots), "+".join(kinds), roots, nd)


REPRODUCTIONS = [
    # (equation, origin, direction, exact first root: the roots of the first factors in x)
    ("(100000000000*x + 122699999999)*(1000*x + 1227)*(75000000*x^2 - 240000*x + 167)"
     "/7500000000000000000000 + (y - 2)*(2*x^2*y - 12*x^3)",
     [-5.237, 2.0, -0.375], [1.5, 0.0, 0.25], [F(-122699999999, 10**11), F(-1227, 1000)]),
    ("1e22*(10000*x^2 + 43400*x + 70789)^2*(x^2 + 5400*x + 4540000)^3 + "
     "(y + 2)*(8*x^9 + 3*x^6*z)", [-1.416, -2.0, 0.5], [-5.0, 0.0, 0.0], None),
]


def test_reproductions():
    """The audit's two rays: a pair of double roots 1e-11 apart (t was off by 3e-8), and a
    triple root (off by 2.5e-3) - both returned unflagged before the conditioning test."""
    from decimal import Decimal, getcontext
    getcontext().prec = 60
    for equation, o, d, xs in REPRODUCTIONS:
        scene = parse_scene_text(scene_text(f'[[surface]]\nequation = "{equation}"'))
        hit = raytrace.intersect(scene, np.array([o]), np.array([d]))
        if xs is None:  # x^2 + 5400 x + 4540000 = 0: x = -2700 +- sqrt(2750000)
            root = Decimal(2750000).sqrt()
            xs = [Decimal(-2700) - root, Decimal(-2700) + root]
        else:
            xs = [Decimal(x.numerator) / Decimal(x.denominator) for x in xs]
        ox, dx = Decimal(F(o[0]).numerator) / Decimal(F(o[0]).denominator), Decimal(d[0])
        ts = sorted(t for t in ((x - ox) / dx for x in xs) if t > 0)
        assert hit.hit[0]
        assert abs(Decimal(float(hit.t[0])) - ts[0]) < Decimal(1e-9) * max(1, abs(ts[0])), \
            (equation, float(hit.t[0]), ts[0])


@pytest.mark.parametrize("block", range(4))
def test_multiple_and_clustered_roots(block):
    """Seeded surfaces with multiple roots, clusters and extreme scales along random rays:
    every hit within 1e-9 of the size of the exact first root (the exact path re-solves the
    rays whose root double precision cannot pin down)."""
    wrong, resolved, kinds = [], 0, set()
    for seed in range(block * SEEDS // 4, (block + 1) * SEEDS // 4):
        equation, size, o, d, t_true, kind, _, _ = _case(seed)
        kinds.update(kind.split("+"))
        scene = _scene(equation, size)
        of = np.array([[float(c) for c in o]])
        df = np.array([[float(c) for c in d]])
        assert all(F(float(c)) == c for c in o + d)  # (the ray is exactly the one solved)
        hit = raytrace.intersect(scene, of, df)
        resolved += int(hit.resolved[0])
        if not hit.hit[0] or abs(F(float(hit.t[0])) - t_true) > F(1e-9) * size:
            wrong.append((seed, kind, float(hit.t[0]), float(t_true),
                          bool(hit.resolved[0])))
    print(f"block {block}: {SEEDS // 4} rays, {resolved} re-solved exactly, {len(wrong)} "
          f"wrong; {sorted(kinds)}")
    assert not wrong, wrong[:5]
