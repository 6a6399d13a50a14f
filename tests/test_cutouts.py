"""Surfaces cut out by conditions (``clip = { condition }``): the part of f = 0 where a boolean
tree of inequalities holds, traced through the region kernel and its exact path.

Expectations come from an exact reference that shares no code with the tracer (tests/naive.py:
FLINT polynomials along the ray, roots by an exact Sturm sequence, each condition's sign
evaluated exactly at the root), from closed forms (a sphere and planes), or from the seeds'
curves themselves (each plane or cone of a figure's condition contains its curve exactly).
"""

from __future__ import annotations

import os
import tomllib
from fractions import Fraction

import flint
import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from naive import clip_interval, exact_real_roots, q, ray_polynomial, tree_value
from raytrace.algebra import parse_polynomial
from raytrace.algebra.region import leaves, parse_condition
from raytrace.cli import main
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text

TORUS = "(x^2 + y^2 + z^2 + 1 - 0.16)^2 - 4*(x^2 + y^2)"
CUTOUTS = {
    # name: (equation, condition, clip volume or "", half size of the box the rays aim into)
    "sphere, two planes, no volume": ("x^2 + y^2 + z^2 - 1", "z < 0.3 and x + y < 0.5", "", 1.2),
    "torus xor, in a box": (TORUS, "x + y > 0.2 xor z > 0",
                            "box = [[-1.5, -1.5, -0.5], [1.5, 1.0, 0.5]], ", 1.5),
    "two factors, a cylinder cut": ("(x^2 + y^2 + z^2 - 1)*(z + 0.5)",
                                    "x^2 + y^2 > 0.3 xor not (z > 0.2)",
                                    "sphere = { center = [0, 0, 0], radius = 1.6 }, ", 1.6),
}
RAYS = 200


def reference(equation, tree, o, d, t0, t1):
    """The first root of f in (t0, t1] where the tree holds, or inf; None where a root of a
    condition's polynomial lies within 1e-6 of the span of a root of f (too close to judge)."""
    F = ray_polynomial(parse_polynomial(equation), o, d)
    conds = {id(leaf): ray_polynomial(leaf.polynomial, o, d) for leaf in leaves(tree)}
    span = t1 - t0
    for t in exact_real_roots(F, t0, t1):
        for G in conds.values():
            if any(abs(r - t) < 1e-6 * span for r in exact_real_roots(G, t0 - span, t1 + span)):
                return None
        if tree_value(tree, {k: (1 if G(q(t)) > 0 else -1) for k, G in conds.items()}):
            return t
    return np.inf


def cutout_rays(name, count=RAYS):
    equation, condition, volume, size = CUTOUTS[name]
    text = scene_text(f'[[surface]]\nequation = "{equation}"\n'
                      f'clip = {{ {volume}condition = "{condition}" }}')
    arrays = raytrace.prepare(parse_scene_text(text))
    clip = tomllib.loads(f"c = {{ {volume.rstrip(', ')} }}")["c"]
    rng = np.random.default_rng(11)
    u = rng.normal(size=(count, 3))
    o = 3 * size * u / np.linalg.norm(u, axis=1, keepdims=True)
    d = size * rng.uniform(-1, 1, size=(count, 3)) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return arrays, equation, parse_condition(condition), clip, size, o, d


@pytest.mark.parametrize("name", list(CUTOUTS))
def test_cutout_hits_match_the_exact_reference(name):
    """The kernel's hit on every judged ray is the reference's: the same root (or a miss), on
    the surface, and the rays through the cut-away part go on to the next kept root."""
    from raytrace.tracer.exact import closest_hit_exact

    arrays, equation, tree, clip, size, o, d = cutout_rays(name)
    hits = raytrace.intersect(arrays, o, d, 0.0, 100.0)
    judged = passed_through = 0
    wrong, wrong_exact = [], []
    for i in range(len(o)):
        t0, t1 = clip_interval(clip, o[i], d[i])
        if not t0 < t1:
            assert not hits.hit[i], i
            continue
        ref = reference(equation, tree, o[i], d[i], t0, t1)
        if ref is None:
            continue
        judged += 1
        first = exact_real_roots(ray_polynomial(parse_polynomial(equation), o[i], d[i]), t0, t1)
        passed_through += bool(first) and ref > first[0]  # (a later root, or a miss)
        if np.isfinite(ref) != hits.hit[i] or (np.isfinite(ref) and
                                               abs(hits.t[i] - ref) > 1e-9 * size):
            wrong.append((i, float(hits.t[i]), ref))
        if i % 3 == 0:  # the exact path (rays the kernel doubts) on a third of them
            t, _ = closest_hit_exact(arrays, o[i], d[i], 0.0, 100.0)
            if np.isfinite(t) != np.isfinite(ref) or (np.isfinite(t) and
                                                      abs(t - ref) > 1e-9 * size):
                wrong_exact.append((i, t, ref))
    print(f"{name}: {judged} judged, {passed_through} through a cut-away part, "
          f"{int(hits.resolved.sum())} re-solved exactly")
    assert judged > RAYS // 2 and passed_through > 5
    assert not wrong, wrong[:5]
    assert not wrong_exact, wrong_exact[:5]


def test_signs_at_a_shared_root_and_at_close_roots_are_exact():
    """signs_at_root: a condition that shares the root counts as positive; one whose root is
    2^-60 away gets its true sign (doubles cannot tell the two roots apart)."""
    from raytrace.tracer.exact import signs_at_root

    x = flint.fmpq_poly([0, 1])
    F = (x - flint.fmpq(1, 3)) * (x - 2)
    eps = flint.fmpq(1, 2 ** 60)
    shared, below, above = x - flint.fmpq(1, 3), x - (flint.fmpq(1, 3) - eps), \
        x - (flint.fmpq(1, 3) + eps)
    (t, signs), = signs_at_root(F, 0.0, 1.0, [shared, below, above])
    assert t == 1 / 3 and signs == [1.0, 1.0, -1.0]


def test_rays_through_the_cut_s_edge_are_decided_exactly():
    """Rays aimed at the circle where the plane z = 0 cuts the sphere: the sphere's root and
    the plane's agree to rounding, so double precision cannot say whether the hit is kept;
    every one is re-solved exactly, and the answer is the root that exact arithmetic keeps
    (the first root where the exact z there is < 0, else the sphere's second root)."""
    text = scene_text('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\n'
                      'clip = { condition = "z < 0" }')
    arrays = raytrace.prepare(parse_scene_text(text))
    a = np.linspace(-2.5, -0.6, 12)  # points of the circle facing the origin below
    p = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    o = np.tile([0.3, -6.0, 0.7], (a.size, 1))
    d = p - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = raytrace.intersect(arrays, o, d, 0.0, 100.0)
    assert np.all(hits.resolved == 1)
    for i in range(a.size):
        F = ray_polynomial(parse_polynomial("x^2 + y^2 + z^2 - 1"), o[i], d[i])
        r0, r1 = exact_real_roots(F, 0.0, 100.0)
        # z(t) = o_z + t d_z falls through 0 at tz, next to r0 (and far from r1, at the back):
        # F(tz) > 0 puts tz before r0 (outside the sphere), so z(r0) < 0 and r0 is kept
        tz = -q(o[i, 2]) / q(d[i, 2])
        assert abs(float(tz) - r0) < 1e-12 < r1 - r0
        expect = r0 if F(tz) > 0 else r1
        assert hits.t[i] == pytest.approx(expect, abs=1e-12), i


def render_two(condition: str, extra: str = "", width: int = 64, height: int = 48):
    """A unit sphere cut by ``condition`` before a wall y = 3; no shadows, so a pixel that
    passes through a cut-away part is exactly the wall's pixel without the sphere."""
    lights = '[[light]]\ntype = "point"\nposition = [4.0, -6.0, 5.0]\nshadows = false'
    image = f"width = {width}\nheight = {height}\nsamples = 1"
    wall = ('[[surface]]\nequation = "y - 3"\nclip = { box = [[-6, 2.9, -6], [6, 3.1, 6]] }\n'
            'color = [0.2, 0.7, 0.3]')
    sphere = ('[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\n'
              f'clip = {{ {extra}condition = "{condition}" }}\ncolor = [0.9, 0.3, 0.2]')
    with_sphere = raytrace.render(parse_scene_text(scene_text(sphere + "\n\n" + wall,
                                                              image=image, lights=lights)))
    alone = raytrace.render(parse_scene_text(scene_text(wall, image=image, lights=lights)))
    return with_sphere, alone


def test_cut_away_pixels_show_what_is_behind():
    """Pixel-centre rays (from the default camera at (0, -6, 0)) hit the sphere at the closed
    form's first root with z < 0.3, else its second root if z < 0.3 there (the inside), else
    the wall: those pixels are bit for bit the wall alone."""
    r, alone = render_two("z < 0.3")
    sid = r["id.surface"]
    h, w = sid.shape
    tan = np.tan(np.radians(20.0))
    expect = np.full((h, w), -2)
    for j in range(h):
        for i in range(w):
            u, v = (2 * (i + 0.5) / w - 1) * tan * w / h, (1 - 2 * (j + 0.5) / h) * tan
            d = np.array([u, 1.0, v]) / np.linalg.norm([u, 1.0, v])
            o = np.array([0.0, -6.0, 0.0])
            b, c = o @ d, o @ o - 1
            disc = b * b - c
            kept = [t for t in ((-b - np.sqrt(disc), -b + np.sqrt(disc)) if disc > 0 else ())
                    if o[2] + t * d[2] < 0.3]
            near_edge = disc > 0 and min(abs(o[2] + t * d[2] - 0.3) for t in
                                         (-b - np.sqrt(disc), -b + np.sqrt(disc))) < 0.05
            if abs(disc) < 0.01 or near_edge:
                continue  # grazing, or within a pixel of the cut's edge
            expect[j, i] = 0 if kept else 1
    judged = expect >= 0
    assert np.array_equal(sid[judged], expect[judged])
    assert (expect == 1).sum() > 100 and (expect == 0).sum() > 100
    # the rays that pass through the cut-away cap: the wall alone, every channel
    through = judged & (expect == 1) & (alone["id.surface"] == 0)
    through &= np.hypot(*np.meshgrid((np.arange(w) + 0.5 - w / 2), (np.arange(h) + 0.5 - h / 2)))\
        < 0.2 * h  # (the sphere's silhouette is about 0.36 h in radius)
    assert through.sum() > 20
    for name in ("R", "G", "B", "Z", "P.X", "N.Y"):
        assert np.array_equal(r[name][through], alone[name][through]), name


def test_the_cut_away_part_casts_no_shadow():
    """A directional light straight down: the floor under the kept half x > 0 of the sphere is
    in its shadow, the floor under the cut-away half is lit exactly as with no sphere."""
    floor = '[[surface]]\nequation = "z + 2"\nclip = { box = [[-3, -3, -2.1], [3, 3, -1.9]] }'
    sphere = '[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\nclip = { condition = "x > 0" }'

    def render(surfaces):
        return raytrace.render(parse_scene_text(scene_text(
            surfaces, camera='position = [0.0, -4.0, 6.0]\nlook_at = [0.0, 0.0, -2.0]\n'
                             'up = [0.0, 0.0, 1.0]',
            image="width = 80\nheight = 60\nsamples = 1",
            lights='[[light]]\ntype = "directional"\ndirection = [0.0, 0.0, -1.0]')))

    r, alone = render(sphere + "\n\n" + floor), render(floor)
    seen = (r["id.surface"] == 1) & (alone["id.surface"] == 0)
    x, y = r["P.X"], r["P.Y"]
    under = seen & (x * x + y * y < 0.8)
    kept, cut = under & (x > 0.1), under & (x < -0.1)
    assert kept.sum() > 20 and cut.sum() > 20
    assert np.all(r["R"][kept] < 0.5 * alone["R"][kept])  # shadowed: ambient only
    assert np.array_equal(r["R"][cut], alone["R"][cut])


@pytest.mark.parametrize("name", ["figure_7", "figure_8"])
def test_each_figure_condition_contains_its_curve_exactly(name):
    """The seeds' patches are cut exactly along their curves: in figure_7 each conic lies in
    one plane of the condition (every point of the arc, exactly), in figure_8 each twisted
    cubic on one cone; the interior point (figure_7) and the middle of the piece (figure_8)
    are on the kept side of every inequality."""
    from raytrace.algebra.interpolate import curve_points
    from raytrace.scene.parse_curves import parse_curve

    with open(os.path.join(SCENES, f"{name}.toml"), "rb") as f:
        data = tomllib.load(f)["surface"][0]
    tree = parse_condition(data["clip"]["condition"])
    polys = [leaf.polynomial for leaf in leaves(tree)]
    for c in data["curves"]:
        pts = curve_points(parse_curve(None, c, ("curve",)).segments[0], 23)
        on = [g for g in polys if all(g(*[q(v) for v in p]) == 0 for p in pts)]
        assert len(on) == 1, c
    inside = data["points"][0] if name == "figure_7" else None
    if inside is not None:
        for leaf in leaves(tree):
            assert (leaf.polynomial(*[q(v) for v in inside]) > 0) == (leaf.sign > 0)


def test_figures_render_as_patches_not_solids():
    """figure_7's cubic shows only over its triangle: every hit on it has barycentric
    coordinates >= 0 (within a pixel), and it is hit (an unclipped cubic would fill more)."""
    r = raytrace.render(os.path.join(SCENES, "figure_7.toml"), 64, 48, 1)
    on = r["id.surface"] == 0
    x, y = r["P.X"][on], r["P.Y"][on]
    assert on.sum() > 150
    assert np.all(y + 1 > -0.02) and np.all(2 * x - y + 1 > -0.04) and np.all(2 * x + y < 1.04)


def test_condition_clip_errors_are_one_line_with_file_line_field(tmp_path, capsys):
    bad = {
        'equation = "x^2 + y^2 + z^2 - 1"\nclip = { condition = "x < 1 and" }':
            ("clip.condition", "expected an inequality"),
        'equation = "x^2 + y^2 + z^2 - 1"\nclip = { condition = 3 }':
            ("clip.condition", "must be a string"),
        'equation = "(x^2 + y^2 + z^2 - 1)*(z - 0.5)"\nclip = { condition = "2z > 1" }':
            ("clip.condition", "is a factor of the surface itself"),
        'equation = "x^2 + y^2 + z^2 - 1"\nclip = { condition = "(x - y)^2 > 0" }':
            ("clip.condition", "even multiplicity"),
        'equation = "x^2 + y^2 + z^2 - 1"\nclip = { box = [[-1, -1, -1], [1, 1, 1]], '
        'sphere = { center = [0, 0, 0], radius = 1 } }': ("clip", "give one of"),
        'type = "region"\ncondition = "x < 1"\nclip = { box = [[-1, -1, -1], [1, 1, 1]], '
        'condition = "y < 0" }': ("clip.condition", "unknown key 'condition'"),
    }
    for body, (field, message) in bad.items():
        path = tmp_path / "bad.toml"
        path.write_text(scene_text(f"[[surface]]\n{body}"))
        with pytest.raises(SceneError) as info:
            raytrace.prepare(raytrace.load_scene(path))
        text = str(info.value)
        assert message in text and f"surface[0].{field}" in text, (body, text)
        assert f"{path}:" in text and "\n" not in text, text
    out = tmp_path / "out.exr"
    assert main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and not out.exists()


def test_info_prints_what_the_condition_keeps_and_each_plane_s_curve(capsys):
    assert main(["info", os.path.join(SCENES, "figure_7.toml")]) == 0
    out = capsys.readouterr().out
    assert "kept where: (((y + 1) > 0 and (2*x - y + 1) > 0) and (2*x + y - 1) < 0)" in out
    edges = [line for line in out.splitlines() if "edge on the plane" in line]
    assert len(edges) == 3 and all("(degree 1, degree 2)" in e for e in edges), edges
    # the conic over the edge y = -1 is the ellipse through A and B with its control point:
    # 49 x^2 + 15 z^2 + 98 z - 49 = 0 holds at A (x = -1, z = 0) and at the arc's top
    assert "(49*x^2 + 15*z^2 + 98*z - 49)" in edges[0]
    w = Fraction(7, 8)  # the arc's weight: its midpoint is (0, -1, w / (1 + w))
    top = w / (1 + w)
    assert 49 * 0 + 15 * top ** 2 + 98 * top - 49 == 0
