"""Solid regions: boolean trees of inequalities, inside/outside tracked exactly along rays.

The reference is independent of the kernel's factor-sign bookkeeping: each *leaf* polynomial
(not its factors) is composed exactly over Q along the ray, every real root of every leaf is
isolated exactly, and the tree is evaluated with exact rational signs at the midpoint between
consecutive roots. The first outside -> inside change is the hit; a ray already inside where it
enters the clip volume hits the cap there.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from naive import clip_interval, exact_real_roots, q, ray_polynomial, tree_value
from raytrace.algebra import ExpressionError, parse_polynomial
from raytrace.algebra.region import Leaf, Node, format_condition, leaves, parse_condition
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text

TORUS = "(x^2 + y^2 + z^2 + 1 - 0.16)^2 - 4*(x^2 + y^2)"
REGIONS = {
    # name: (condition, clip, half size of the box the rays aim into)
    "two balls xor": ("x^2 + y^2 + z^2 < 1.5 xor (x - 1)^2 + y^2 + z^2 < 1.5",
                      "{ box = [[-2.0, -0.3, -2.0], [3.0, 2.0, 0.6]] }", 2.5),
    "circles xor, extruded": ("(x^2 + y^2 - 4)*((x - 2)^2 + y^2 - 4) < 0",
                              "{ box = [[-2.5, -2.5, -1.0], [4.5, 2.5, 1.0]] }", 4.5),
    "torus solid, cut": (f"{TORUS} < 0", "{ box = [[-1.5, -1.5, -0.5], [1.5, 0.0, 0.5]] }", 1.5),
    "ball minus three cylinders": ("x^2 + y^2 + z^2 < 2.25 and not (x^2 + y^2 < 0.3 or "
                                   "y^2 + z^2 < 0.3 or x^2 + z^2 < 0.3)",
                                   "{ sphere = { center = [0.2, -0.3, 0.1], radius = 1.4 } }",
                                   1.5),
    "clebsch solid": ("x^3 + y^3 + z^3 + 1 - (x + y + z + 1)^3 > 0",
                      "{ sphere = { center = [0.0, 0.0, 0.0], radius = 2.5 } }", 2.5),
}
RAYS = 600


def reference(tree, o, d, t0, t1):
    """(t of the first entry or inf, entered through the cap, decidable)."""
    polys = {id(leaf): ray_polynomial(leaf.polynomial, o, d) for leaf in leaves(tree)}
    events = sorted({r for F in polys.values() for r in exact_real_roots(F, t0, t1)})
    span = t1 - t0
    points = [t0] + events + [t1]
    if any(b - a < 1e-6 * span for a, b in zip(points, points[1:])):
        return None  # roots too close to each other or to the clip boundary to judge

    def inside(a, b):
        m = (q(a) + q(b)) / 2
        return tree_value(tree, {k: (1 if F(m) > 0 else -1) for k, F in polys.items()})

    if inside(points[0], points[1]):
        return t0, True
    for k in range(1, len(points) - 1):
        if inside(points[k], points[k + 1]):
            return points[k], False
    return np.inf, False


def region_rays(name, count=RAYS):
    """(arrays, clip, tree, size, origins, directions) for one of REGIONS."""
    import tomllib

    condition, clip_text, size = REGIONS[name]
    text = scene_text(f'[[surface]]\ntype = "region"\ncondition = "{condition}"\n'
                      f'clip = {clip_text}')
    arrays = raytrace.prepare(parse_scene_text(text))
    clip = tomllib.loads(f"c = {clip_text}")["c"]
    tree = parse_condition(condition)
    rng = np.random.default_rng(7)
    u = rng.normal(size=(count, 3))
    o = 3 * size * u / np.linalg.norm(u, axis=1, keepdims=True)
    d = size * rng.uniform(-1, 1, size=(count, 3)) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return arrays, clip, tree, size, o, d


@pytest.mark.parametrize("name", list(REGIONS))
def test_every_entry_matches_exact_reference(name):
    arrays, clip, tree, size, o, d = region_rays(name)
    cap = len(arrays.factorizations[0].factors)
    hits = raytrace.intersect(arrays, o, d, 0.0, 10 * size)
    wrong, band, entries, caps = [], 0, 0, 0
    for i in range(RAYS):
        t0, t1 = clip_interval(clip, o[i], d[i])
        if not t0 < t1:
            assert not hits.hit[i], i
            continue
        ref = reference(tree, o[i], d[i], t0, t1)
        if ref is None:
            band += 1
            continue
        t_ref, through_cap = ref
        entries += np.isfinite(t_ref)
        caps += through_cap
        got_cap = hits.hit[i] and hits.factor[i] == cap
        if (np.isfinite(t_ref) != hits.hit[i] or (np.isfinite(t_ref) and (
                abs(hits.t[i] - t_ref) > 1e-9 * size or got_cap != through_cap))):
            wrong.append((i, float(hits.t[i]), t_ref, through_cap))
            continue
        if hits.hit[i]:  # the normal faces the ray: the solid is seen from outside
            assert np.dot(hits.normal[i], d[i]) < 0, i
    print(f"{name}: {RAYS} rays, {entries} entries ({caps} through a cap), {band} in the band, "
          f"{len(wrong)} wrong, {int(hits.resolved.sum())} re-solved exactly")
    assert entries > RAYS // 10 and caps > 0
    assert not wrong, wrong[:5]


@pytest.mark.parametrize("name", list(REGIONS))
def test_exact_region_path_matches_the_reference(name):
    """tracer/exact.py's region sweep (what flagged rays get) against the reference above,
    on every ray the reference can judge: same entry, same face (cap or factor)."""
    from raytrace.tracer.exact import closest_hit_exact
    arrays, clip, tree, size, o, d = region_rays(name, 150)
    cap = int(arrays.surf_poly_start[1]) - 1
    judged = 0
    for i in range(len(o)):
        t0, t1 = clip_interval(clip, o[i], d[i])
        if not t0 < t1:
            continue
        ref = reference(tree, o[i], d[i], t0, t1)
        if ref is None:
            continue
        judged += 1
        t, poly = closest_hit_exact(arrays, o[i], d[i], 0.0, 10 * size)
        assert np.isfinite(t) == np.isfinite(ref[0]), i
        if np.isfinite(t):
            assert abs(t - ref[0]) <= 1e-9 * size and (poly == cap) == ref[1], (i, t, ref)
    assert judged > 50


def test_cap_normal_is_the_face_normal_and_factor_normal_is_radial():
    text = scene_text('[[surface]]\ntype = "region"\ncondition = "x^2 + y^2 + z^2 < 1"\n'
                      'clip = { box = [[-2, -0.5, -2], [2, 2, 2]] }')
    arrays = raytrace.prepare(parse_scene_text(text))
    o = np.array([[0.1, -5.0, 0.2], [0.0, -5.0, 0.95], [5.0, 0.5, 0.0]])
    d = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    h = raytrace.intersect(arrays, o, d, 0.0, 20.0)
    assert h.factor.tolist() == [1, 0, 0]  # the cap, the ball above the cut, the ball
    assert h.t[0] == pytest.approx(4.5, abs=1e-12)
    assert np.allclose(h.normal[0], [0, -1, 0])
    p = o[1] + h.t[1] * d[1]
    assert np.linalg.norm(p) == pytest.approx(1.0, abs=1e-12) and p[1] > -0.5
    assert np.allclose(h.normal[1], p)
    assert h.t[2] == pytest.approx(5.0 - np.sqrt(0.75), abs=1e-12)


def test_a_region_casts_shadows_and_its_caps_are_lit():
    """A ball region above a floor: the floor under it is in shadow (ambient only)."""
    scene = ('[[surface]]\ntype = "region"\ncondition = "x^2 + y^2 + (z - 1)^2 < 0.5"\n'
             'clip = { box = [[-2, -2, -2], [2, 2, 2]] }\n\n'
             '[[surface]]\nequation = "z + 0.5"\nclip = { box = [[-3, -3, -1], [3, 3, 1]] }')
    r = raytrace.render(parse_scene_text(scene_text(
        scene, camera='position = [0.0, -6.0, 2.0]\nlook_at = [0.0, 0.0, 0.0]',
        lights='[[light]]\ntype = "point"\nposition = [0.0, 0.0, 10.0]')), 64, 48, 1)
    h = raytrace.intersect(parse_scene_text(scene_text(scene)),
                           np.array([[0.0, 0.0, 10.0], [2.5, 0.0, 10.0]]),
                           np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]), 0.0, 20.0)
    assert h.surface.tolist() == [0, 1]
    floor = r["id.surface"] == 1
    lum = r.rgb.mean(axis=2)
    # the floor's darkest pixels (in the ball's shadow) against its lit ones
    assert floor.sum() > 100
    assert lum[floor].min() < 0.5 * np.median(lum[floor])


def test_condition_grammar():
    t = parse_condition("x < 0 or y < 0 and z < 0")
    assert isinstance(t, Node) and t.op == "or" and t.children[1].op == "and"
    t = parse_condition("x < 0 xor y < 0 and z < 0")
    assert t.op == "xor" and t.children[1].op == "and"
    t = parse_condition("(x < 0 or y < 0) and not z > 1")
    assert t.op == "and" and t.children[0].op == "or" and t.children[1].op == "not"
    leaf = parse_condition("((x - 2)^2 + y^2) <= 4")  # parentheses of the polynomial
    assert isinstance(leaf, Leaf) and leaf.sign == -1
    assert leaf.polynomial == parse_polynomial("(x-2)^2 + y^2 - 4")
    assert parse_condition("x^2 > y").polynomial == parse_polynomial("x^2 - y")
    assert format_condition(parse_condition("not x < 1")) == "not (x - 1) < 0"


@pytest.mark.parametrize("text, message, column", [
    ("x < ", "expected an inequality", 5),
    ("x = 1", "a region needs < or >", 3),
    ("x < 1 < 2", "chained comparisons", 7),
    ("(x < 1", "closing the group", 1),
    ("x < 1)", "unmatched ')'", 6),
    ("x + foo < 1", "unknown name 'foo'", 5),
    ("1 < 2", "does not involve x, y or z", 3),
    ("x^2", "a polynomial alone is not a region", 4),
    ("x < 1 and", "expected an inequality", 10),
    ('x < 1 and __import__("os") < 1', "unknown name '__import__'", 11),
    ("x^100000 < 1", "exceeds the supported maximum", 2),
])
def test_condition_errors_name_the_column(text, message, column):
    with pytest.raises(ExpressionError) as info:
        parse_condition(text)
    assert message in str(info.value)
    assert info.value.column == column


def test_region_scene_errors(tmp_path):
    bad = {
        'condition = "x^2 + y^2 + z^2 < 1"': "needs a clip volume",
        'clip = { box = [[-1, -1, -1], [1, 1, 1]] }': "needs condition",
        'condition = "x^2 < 1 and"\nclip = { box = [[-1, -1, -1], [1, 1, 1]] }':
            "condition: expected an inequality",
        'condition = "(x - y)^2 < 0"\nclip = { box = [[-1, -1, -1], [1, 1, 1]] }':
            "even multiplicity",
        'condition = "x < 1"\nequation = "x"\nclip = { box = [[-1, -1, -1], [1, 1, 1]] }':
            "unknown key 'equation'",
    }
    for body, message in bad.items():
        path = tmp_path / "bad.toml"
        path.write_text(scene_text(f'[[surface]]\ntype = "region"\n{body}'))
        with pytest.raises(SceneError) as info:
            raytrace.prepare(raytrace.load_scene(path))
        assert message in str(info.value), (body, str(info.value))
        assert str(path) in str(info.value)


def test_region_scenes_render():
    for name in ("xor_balls", "xor_cylinders"):
        r = raytrace.render(os.path.join(SCENES, f"{name}.toml"), 64, 48, 1)
        assert (r["id.surface"] >= 0).sum() > 200, name
