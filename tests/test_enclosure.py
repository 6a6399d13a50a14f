"""The certified bounding sphere of a closed surface (raytrace/algebra/enclosure.py), checked
against exact real roots on random lines (FLINT and Descartes' rule in tests/naive.py, no
code shared with the enclosure): every real point of the surface found anywhere in space lies
inside the sphere, for random compact surfaces of degree 2 to 8 turned by exact rotations,
shifted and scaled; surfaces that are not proved compact get no sphere; the scene builder
uses the sphere only where it holds the same roots as the scene's clip."""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import pytest

from conftest import scene_text
from naive import descartes_real_roots, ray_polynomial_fast
from raytrace.algebra.enclosure import bounding_sphere
from raytrace.algebra.expr import parse_polynomial
from raytrace.algebra.poly import constant, gens
from raytrace.layout import CLIP_BOX, CLIP_NONE, CLIP_SPHERE
from raytrace.scene.build import build_scene
from raytrace.scene.parse import parse_scene_text


def _rotation(rng: random.Random) -> list[list[Fraction]]:
    """An exact rational rotation (Cayley: (I - A)(I + A)^-1, A skew)."""
    a, b, c = (Fraction(rng.randint(-9, 9), rng.randint(1, 9)) for _ in range(3))
    n = 1 + a * a + b * b + c * c
    return [[(1 + a * a - b * b - c * c) / n, 2 * (a * b - c) / n, 2 * (a * c + b) / n],
            [2 * (a * b + c) / n, (1 - a * a + b * b - c * c) / n, 2 * (b * c - a) / n],
            [2 * (a * c - b) / n, 2 * (b * c + a) / n, (1 - a * a - b * b + c * c) / n]]


def _random_closed(rng: random.Random):
    """A polynomial whose leading form is definite (so its real zeros are bounded), with
    random terms below it, turned, shifted and scaled exactly; most have real points."""
    x, y, z = gens()
    k = rng.choice([1, 1, 2, 2, 3, 4])
    d = 2 * k
    if rng.random() < 0.5:
        lead = (x * x + y * y + z * z) ** k
    else:  # anisotropic, with a cross term that is never negative
        a = rng.randint(0, k)
        lead = (rng.randint(1, 4) * x ** d + rng.randint(1, 4) * y ** d + rng.randint(1, 4) * z ** d
                + rng.randint(0, 3) * x ** (2 * a) * y ** (2 * (k - a)))
    f = lead
    for _ in range(rng.randint(2, 8)):
        e = rng.randint(0, d - 1)
        i = rng.randint(0, e)
        j = rng.randint(0, e - i)
        f = f + constant(Fraction(rng.randint(-6, 6), rng.randint(1, 3))) * x ** i * y ** j \
            * z ** (e - i - j)
    f = f - constant(rng.randint(1, 4))  # (a negative constant: a real surface, mostly)
    m = _rotation(rng)
    scale = Fraction(rng.choice([1, 1, 2, 10, 1000]), rng.choice([1, 1, 3, 1000]))
    shift = [Fraction(rng.randint(-50, 50), rng.randint(1, 10)) * scale for _ in range(3)]
    # f(M (p - shift) / scale): the surface turned, scaled by `scale`, moved to `shift`
    p = [v - constant(s) for v, s in zip((x, y, z), shift)]
    args = [sum((constant(m[r][c] / scale) * p[c] for c in range(3)), constant(0))
            for r in range(3)]
    return f.compose(*args), float(scale)


def _real_points(poly, origin, direction):
    """Every real point of poly = 0 on the line origin + t direction (exact roots)."""
    F = ray_polynomial_fast(poly, origin, direction)
    if F.degree() < 1:
        return []
    # Cauchy's bound: every root is below 1 + max |c_k / c_n|
    cs = [Fraction(int(c.p), int(c.q)) for c in F.coeffs()]
    big = 1 + max(abs(c / cs[-1]) for c in cs[:-1])
    ts = descartes_real_roots(F, -float(big) - 1, float(big) + 1, bits=60)
    return [np.asarray(origin) + t * np.asarray(direction) for t in ts]


@pytest.mark.parametrize("seed", range(24))
def test_every_real_point_is_inside_the_sphere(seed):
    rng = random.Random(seed)
    poly, scale = _random_closed(rng)
    ball = bounding_sphere(poly)
    assert ball is not None, str(poly)  # every leading form here is definite
    c, radius = np.asarray(ball.centre), ball.radius
    nprng = np.random.default_rng(seed)
    found, farthest = 0, 0.0
    for _ in range(40):
        # lines through random points of a box 3 times the sphere, in random directions
        origin = c + nprng.uniform(-3, 3, 3) * radius
        direction = nprng.normal(size=3)
        for point in _real_points(poly, origin.tolist(), direction.tolist()):
            found += 1
            distance = float(np.linalg.norm(point - c))
            farthest = max(farthest, distance)
            assert distance <= radius * (1 + 1e-9), (str(poly), point.tolist(), ball)
    if found:  # and the sphere is a useful one: not much larger than the points seen
        assert radius < 4 * farthest + 1e-9 * scale, (ball, farthest)


def test_spheres_of_known_surfaces():
    cases = {  # equation: (centre, the surface's own radius about it)
        "x^2 + y^2 + z^2 - 1": ((0, 0, 0), 1.0),
        "(x - 3)^2 + (y + 1)^2 + z^2 - 4": ((3, -1, 0), 2.0),
        "(x - 1e9)^2 + y^2 + z^2 - 1": ((1e9, 0, 0), 1.0),
        "(x^2 + y^2 + z^2 + 2)^2 - 9*(x^2 + y^2)": ((0, 0, 0), 2.0),  # torus R 1.5, r 0.5
        "1 - x^2 - y^2 - z^2": ((0, 0, 0), 1.0),  # f ~ -|x|^2
        "x^20 + y^20 + z^20 - 1": ((0, 0, 0), 3 ** 0.5 * 3 ** (-1 / 20)),
    }
    for equation, (centre, size) in cases.items():
        ball = bounding_sphere(parse_polynomial(equation))
        assert ball is not None, equation
        assert np.allclose(ball.centre, centre, rtol=1e-12, atol=1e-12), (equation, ball)
        assert size < ball.radius < 1.3 * size, (equation, ball)


@pytest.mark.parametrize("seed", range(40))
def test_ellipsoids_get_their_circumscribed_sphere(seed):
    """Quadrics take a closed-form path (enclosure._quadric_sphere): turned, shifted and
    scaled ellipsoids with known semi-axes a_i get a sphere about their centre that holds
    them (radius >= max a_i) and is tight (within 0.2% of it), from exact rotations."""
    rng = random.Random(1000 + seed)
    x, y, z = gens()
    scale = Fraction(rng.choice([1, 3, 1000]), rng.choice([1, 7, 1000]))
    axes = [Fraction(rng.randint(1, 40), rng.randint(1, 9)) * scale for _ in range(3)]
    shift = [Fraction(rng.randint(-90, 90), rng.randint(1, 9)) * scale for _ in range(3)]
    m = _rotation(rng)
    p = [v - constant(s) for v, s in zip((x, y, z), shift)]
    turned = [sum((constant(m[r][c]) * p[c] for c in range(3)), constant(0)) for r in range(3)]
    sign = rng.choice([1, -1])
    poly = constant(sign) * (sum((q * q * constant(1 / (a * a)) for q, a in zip(turned, axes)),
                                 constant(0)) - constant(1))
    ball = bounding_sphere(poly)
    assert ball is not None, str(poly)
    offset = float(np.linalg.norm(np.array(ball.centre) - np.array([float(v) for v in shift])))
    top = float(max(axes))
    assert offset <= 1e-12 * (top + float(max(abs(v) for v in shift)))
    assert top + offset <= ball.radius <= 1.002 * top + offset, (ball, top)


@pytest.mark.parametrize("equation", [
    "x^2 + y^2 - z^2 - 1",  # hyperboloid
    "x^2 + y^2 - 1",  # cylinder
    "x^3 + y^3 + z^3 - 1",  # odd degree
    "(x^2 + y^2 - 1)^2 + z^2",  # a circle: compact, but its leading form vanishes at z
    "x^4 - y^4 + z^4 - 1",
    "x*y*z - 1",
    "(1e200*x)^2 + y^2 + z^2 - 1",  # coefficients beyond double precision
    "x - 1",
])
def test_no_sphere_where_none_is_proved(equation):
    assert bounding_sphere(parse_polynomial(equation)) is None


def _clip_row(clip: str, equation: str = "(x^2 + y^2 + z^2 + 2)^2 - 9*(x^2 + y^2)"):
    arrays = build_scene(parse_scene_text(scene_text(
        f'[[surface]]\nequation = "{equation}"\n{clip}')))
    return int(arrays.surf_clip_kind[0]), arrays.surf_clip[0]


def test_the_builder_uses_the_sphere_only_where_it_holds_the_same_roots():
    ball = bounding_sphere(parse_polynomial("(x^2 + y^2 + z^2 + 2)^2 - 9*(x^2 + y^2)"))
    # no clip, or a clip holding the sphere: the sphere
    for clip in ("", "clip = { box = [[-1000, -1000, -1000], [1000, 1000, 1000]] }",
                 "clip = { sphere = { center = [0.5, 0, 0], radius = 100 } }"):
        kind, row = _clip_row(clip)
        assert kind == CLIP_SPHERE and row[3] == ball.radius, clip
    # a clip that cuts the surface, or lies within the sphere: the scene's own
    kind, row = _clip_row("clip = { box = [[0, -3, -3], [3, 3, 3]] }")
    assert kind == CLIP_BOX and row.tolist() == [0, -3, -3, 3, 3, 3]
    kind, row = _clip_row("clip = { sphere = { center = [0, 0, 0], radius = 2.05 } }")
    assert kind == CLIP_SPHERE and row[3] == 2.05
    # a surface that is not compact keeps no clip
    assert _clip_row("", "x^2 + y^2 - z^2 - 1")[0] == CLIP_NONE


@pytest.mark.parametrize("distance", [10.0, 1e6, 1e9])
def test_rays_from_far_away_still_find_roots_near_the_sphere_rim(distance):
    """The proved sphere (the clip the builder gives an unclipped sphere) cuts no root of
    rays from far away: rays passing the unit sphere's centre at 0.99 .. 0.9999 of its
    radius hit it at the exact distance."""
    import raytrace

    scene = parse_scene_text(scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"'))
    offsets = np.array([0.99, 0.999, 0.9999])
    origins = np.stack([np.full(3, -distance), offsets, np.zeros(3)], axis=1)
    hits = raytrace.intersect(scene, origins, np.tile([1.0, 0.0, 0.0], (3, 1)))
    assert hits.hit.all(), hits.t
    expected = distance - np.sqrt(1 - offsets ** 2)
    assert np.all(np.abs(hits.t - expected) <= 1e-9 * distance), (hits.t, expected)
