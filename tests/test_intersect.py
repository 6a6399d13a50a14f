"""``raytrace.intersect`` against analytic shapes and exact root isolation over Q."""

from __future__ import annotations

import numpy as np
import pytest

import raytrace
from conftest import scene_text
from naive import first_root_reference, singular_points
from raytrace.scene.parse import parse_scene_text


def scene(equation: str, clip: str = ""):
    clip_line = f"clip = {clip}" if clip else ""
    text = scene_text(f'[[surface]]\nequation = "{equation}"\n{clip_line}')
    return parse_scene_text(text, "<test>")


def random_rays(rng, n, center, radius, spread):
    """Rays from a sphere of ``radius`` around ``center``, aimed at points within ``spread``."""
    u = rng.normal(size=(n, 3))
    origins = center + radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    targets = center + spread * rng.uniform(-1, 1, size=(n, 3))
    d = targets - origins
    return origins, d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e6])
def test_sphere_distances_and_normals(scale):
    r = 0.75 * scale
    c = np.array([0.3, -0.2, 0.1]) * scale
    cx, cy, cz = (float(v) for v in c)
    sc = scene(f"(x - {cx!r})^2 + (y - {cy!r})^2 + (z - {cz!r})^2 - {float(r * r)!r}")
    rng = np.random.default_rng(1)
    o, d = random_rays(rng, 2000, c, 4 * scale, 1.2 * r)
    hits = raytrace.intersect(sc, o, d, 0.0, 10 * scale)
    # analytic: |o + t d - c| = r
    oc = o - c
    b = np.sum(oc * d, axis=1)
    disc = b * b - (np.sum(oc * oc, axis=1) - r * r)
    expect_hit = disc > 0
    t_true = -b - np.sqrt(np.where(expect_hit, disc, 0))
    grazing = np.abs(disc) < 1e-6 * r * r  # within 1e-3 radii of tangency: either answer
    assert np.array_equal(hits.hit[~grazing], expect_hit[~grazing])
    ok = expect_hit & ~grazing
    assert np.max(np.abs(hits.t[ok] - t_true[ok]) / scale) < 1e-9
    p = o[ok] + hits.t[ok, None] * d[ok]
    n_true = (p - c) / r
    assert np.max(np.abs(hits.normal[ok] - n_true)) < 1e-9
    assert np.all(hits.t[~hits.hit] == np.inf)
    assert np.all(hits.surface[~hits.hit] == -1)


def test_plane_exact():
    sc = scene("2x + 3y - z - 5")
    rng = np.random.default_rng(2)
    o = rng.uniform(-10, 10, size=(500, 3))
    d = rng.normal(size=(500, 3))
    hits = raytrace.intersect(sc, o, d, 0.0, 1e3)
    n = np.array([2.0, 3.0, -1.0])
    t_true = (5 - o @ n) / (d @ n)
    expect = (t_true > 0) & (t_true <= 1e3)
    assert np.array_equal(hits.hit, expect)
    assert np.allclose(hits.t[expect], t_true[expect], rtol=1e-12, atol=0)
    assert np.allclose(hits.normal[expect], n / np.linalg.norm(n), atol=1e-12)


def test_tangent_ray_of_sphere_hits_once():
    sc = scene("x^2 + y^2 + z^2 - 1")
    hits = raytrace.intersect(sc, [[-5.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]], 0.0, 10.0)
    assert hits.hit[0] and hits.t[0] == pytest.approx(5.0, abs=1e-7)
    assert hits.roots[0] == 1


def test_square_factor_is_traced_as_its_root():
    sc = scene("(x^2 + y^2 + z^2 - 1)^2")
    hits = raytrace.intersect(sc, [[0.0, -3.0, 0.0]], [[0.0, 1.0, 0.0]], 0.0, 10.0)
    assert hits.t[0] == pytest.approx(2.0, rel=1e-12)
    assert np.allclose(hits.normal[0], [0.0, -1.0, 0.0], atol=1e-12)


def test_reducible_cubic_factor_and_normal_sign():
    sc = scene("(x + 3)*(x^2 + y^2 + z^2 - 1)", "{ box = [[-4, -4, -4], [4, 4, 4]] }")
    hits = raytrace.intersect(sc, [[6.0, 0.0, 0.0], [-3.5, 2.0, 0.0]],
                              [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert hits.t.tolist() == pytest.approx([5.0, 0.5], rel=1e-12)
    # f > 0 outside the sphere for x > -3, so the normal points outwards at (1, 0, 0) ...
    assert np.allclose(hits.normal[0], [1.0, 0.0, 0.0])
    # ... and at the plane, f = (x + 3)(r^2 - 1) grows with x where r > 1
    assert np.allclose(hits.normal[1], [1.0, 0.0, 0.0])
    assert sorted(hits.factor.tolist()) == [0, 1]


def test_normal_at_a_vanishing_gradient_faces_the_ray():
    """A single-factor surface's normal comes from a short call (kernels.oriented_normal);
    where the gradient vanishes (the cone's apex) it falls back to the general one, whose
    normal there faces the ray; elsewhere it is the unit gradient."""
    sc = scene("x^2 + y^2 - z^2", "{ box = [[-2, -2, -2], [2, 2, 2]] }")
    d = np.array([[1.0, 2.0, 0.5], [0.0, 0.0, 1.0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = raytrace.intersect(sc, [-3.0 * d[0], [1.0, 0.0, -2.0]], d)
    assert hits.t[0] == pytest.approx(3.0, rel=1e-12)
    assert np.allclose(hits.normal[0], -d[0], rtol=0, atol=1e-12)
    p = np.array([1.0, 0.0, -1.0])  # the second ray meets the cone at z = -1
    assert hits.t[1] == pytest.approx(1.0, rel=1e-12)
    grad = np.array([2 * p[0], 2 * p[1], -2 * p[2]])
    assert np.allclose(hits.normal[1], grad / np.linalg.norm(grad), rtol=0, atol=1e-12)


def test_clip_sphere_limits_the_surface():
    sc = scene("z", "{ sphere = { center = [0, 0, 0], radius = 1 } }")
    hits = raytrace.intersect(sc, [[0.5, 0.0, 2.0], [1.5, 0.0, 2.0]], [[0.0, 0.0, -1.0]] * 2,
                              0.0, 10.0)
    assert hits.hit.tolist() == [True, False]


HARD = {
    # (nodes: "nodes" aims at the first three that naive.singular_points finds)
    "cayley": ("4*(x^2 + y^2 + z^2) + 16*x*y*z - 1", 2.0, [[-0.5, -0.5, -0.5], [0.5, 0.5, -0.5]]),
    "kummer": ("(x^2 + y^2 + z^2 - 1.69)^2 - 407/131*(1 + x + y + z)*(1 + x - y - z)*"
               "(1 - x + y - z)*(1 - x - y + z)", 3.0, "nodes"),
    "whitney": ("x^2 - y^2*z", 1.5, [[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]]),
    "torus": ("(x^2 + y^2 + z^2 + 1 - 0.16)^2 - 4*(x^2 + y^2)", 1.5, [[1.0, 0.0, 0.0]]),
    "degree20": ("x^20 + y^20 + z^20 - 1", 1.5, [[1.0, 1.0, 1.0], [1.0, 0.0, 0.0]]),
    "barth": ("4*(2.6180339887498948482*x^2 - y^2)*(2.6180339887498948482*y^2 - z^2)*"
              "(2.6180339887498948482*z^2 - x^2) - 4.2360679774997896964*(x^2 + y^2 + z^2 - 1)^2",
              2.0, "nodes"),
    "clebsch": ("x^3 + y^3 + z^3 + 1 - (x + y + z + 1)^3", 3.0, [[0.0, 0.0, -1.0]]),
    "torus_1e-4": ("(x^2 + y^2 + z^2 + 1e-8 - 0.16e-8)^2 - 4e-8*(x^2 + y^2)", 1.5e-4,
                   [[1e-4, 0.0, 0.0]]),
    "torus_1e6": ("(x^2 + y^2 + z^2 + 1e12 - 0.16e12)^2 - 4e12*(x^2 + y^2)", 1.5e6,
                  [[1e6, 0.0, 0.0]]),
}


@pytest.mark.parametrize("name", sorted(HARD))
def test_hard_surfaces_against_exact_roots(name):
    """Random rays and rays aimed at singular points, against exact isolation over Q."""
    equation, size, specials = HARD[name]
    box = f"{{ box = [[-{size!r}, -{size!r}, -{size!r}], [{size!r}, {size!r}, {size!r}]] }}"
    sc = scene(equation, box)
    arrays = raytrace.prepare(sc)
    factors = [f for f, _ in arrays.factorizations[0].factors]
    if specials == "nodes":
        specials = singular_points(factors[0], size, starts=300)[:3]
        assert len(specials) == 3
    rng = np.random.default_rng(7)
    # exact isolation of degree 20 over Q is slow: fewer rays for the high degrees
    count = 60 if arrays.max_degree <= 6 else 24
    o, d = random_rays(rng, count, np.zeros(3), 3 * size, size)
    so, sd = random_rays(rng, count // 3, np.zeros(3), 3 * size, 0.0)
    for target in specials:  # aimed near (not exactly at) singular points
        aim = np.asarray(target, float) + 1e-3 * rng.normal(size=(count // 3, 3))
        dd = aim - so
        o = np.vstack([o, so])
        d = np.vstack([d, dd / np.linalg.norm(dd, axis=1, keepdims=True)])
    # the clip box interval, exactly as the renderer computes it
    lo_box, hi_box = -size, size
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo_box - o) / d
        tb = (hi_box - o) / d
    t0 = np.max(np.minimum(ta, tb), axis=1).clip(min=0)
    t1 = np.min(np.maximum(ta, tb), axis=1)
    hits = raytrace.intersect(sc, o, d, 0.0, 10 * size)
    wrong = []
    for i in range(len(o)):
        if not t0[i] < t1[i]:
            assert not hits.hit[i]
            continue
        t_ref, _ = first_root_reference(factors, o[i], d[i], t0[i], t1[i])
        if np.isfinite(t_ref) != hits.hit[i] or (
                np.isfinite(t_ref) and abs(hits.t[i] - t_ref) > 1e-9 * size):
            wrong.append((i, hits.t[i], t_ref))
    assert not wrong, wrong


def test_coefficient_table_is_the_same_surface():
    text = scene_text('[[surface]]\ncoefficients = [[1, 2, 0, 0], [1, 0, 2, 0], [1, 0, 0, 2], '
                      '["-9/16", 0, 0, 0]]')
    table = parse_scene_text(text, "<test>")
    equation = scene("x^2 + y^2 + z^2 - 9/16")
    assert table.surfaces[0].polynomial == equation.surfaces[0].polynomial
    hits = raytrace.intersect(table, [[0.0, -3.0, 0.0]], [[0.0, 1.0, 0.0]], 0.0, 10.0)
    assert hits.t[0] == pytest.approx(3.0 - 0.75, rel=1e-14)


# (the tube radius is 1/2, not 0.4: the float ray z = 0.4 passes 2e-17 above a torus of exact
# tube radius 2/5, and the exact re-solve of doubtful rays rightly calls it a miss)
@pytest.mark.parametrize("origin, direction, t_first, roots", [
    # along the top of the tube, tangent at x = -1 and x = +1 (two double roots)
    ([-3.0, 0.0, 0.5], [1.0, 0.0, 0.0], 2.0, 2),
    # tangent to the inner equator at (0.5, 0, 0) from inside the tube: the simple root where
    # the ray enters comes first (a double root at the end of an isolating interval once hid it)
    ([0.5, -3.0, 0.0], [0.0, 1.0, 0.0], 3.0 - float(np.sqrt(2.25 - 0.25)), 3),
    # tangent to the outer equator at (1.5, 0, 0): a lone double root, to full precision
    ([1.5, -3.0, 0.0], [0.0, 1.0, 0.0], 3.0, 1),
])
def test_tangent_rays_of_a_torus(origin, direction, t_first, roots):
    sc = scene("(x^2 + y^2 + z^2 + 1 - 0.25)^2 - 4*(x^2 + y^2)",
               "{ sphere = { center = [0, 0, 0], radius = 1.6 } }")
    hits = raytrace.intersect(sc, [origin], [direction], 0.0, 10.0)
    assert hits.t[0] == pytest.approx(t_first, abs=1e-12)
    assert hits.roots[0] == roots
