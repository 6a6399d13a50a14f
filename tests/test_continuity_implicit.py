"""A patch's edge on an implicit surface f = 0 (issue 16, capability 4): G0..G3 against
independent references: exact rational pieces of a sphere, a cylinder and a cone (on their own
equation: G-infinity, reported as G3), a cylinder tangent to a plane along a line (G1, relative
curvature jump 1), a parabolic cylinder osculating a circular one (G2 or G3 by its cubic term),
planes crossing at 90 and 45 degrees (G0); and `raytrace info` printing them."""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import SCENES
from raytrace.algebra import parse_polynomial
from raytrace.patches import continuity

R = np.sqrt(0.5)


def _sphere_octant():
    """The unit sphere's octant x, y, z >= 0, exactly: the quarter circle (1, 0) -> (0, 1) of
    the xz-plane (rational quadratic, weights 1, sqrt(1/2), 1) turned about z by the same arc.
    Edges: u=0 the equator, v=0 and v=1 the meridians in y = 0 and x = 0, u=1 the pole."""
    arc = [((1, 0), 1.0), ((1, 1), R), ((0, 1), 1.0)]
    cp = np.zeros((3, 3, 4))
    for i, ((x, z), wi) in enumerate(arc):
        for j, ((a, b), wj) in enumerate(arc):
            w = wi * wj
            cp[i, j] = [w * x * a, w * x * b, w * z, w]
    return SimpleNamespace(cp=cp)


def _quarter_cylinder():
    """x^2 + y^2 = 1, 0 <= z <= 1, the arc (1, 0) -> (0, 1): edges u=0 the line (1, 0, z),
    u=1 the line (0, 1, z), v=0 and v=1 the arcs at z = 0 and 1."""
    arc = [((1, 0), 1.0), ((1, 1), R), ((0, 1), 1.0)]
    cp = np.zeros((3, 2, 4))
    for i, ((x, y), w) in enumerate(arc):
        for j in range(2):
            cp[i, j] = [w * x, w * y, w * j, w]
    return SimpleNamespace(cp=cp)


def _cubic_profile(a: float, h: float = 0.5):
    """z = x^2 / 2 + a x^3 over 0 <= x <= h, 0 <= y <= 1 (polynomial, cubic in u): its Bernstein
    coefficients by hand: x = h u gives 0, h/3, 2h/3, h; z gives 0, 0, h^2/6, h^2/2 + a h^3."""
    xs = [0.0, h / 3, 2 * h / 3, h]
    zs = [0.0, 0.0, h * h / 6, h * h / 2 + a * h ** 3]
    cp = np.zeros((4, 2, 4))
    for i in range(4):
        for j in range(2):
            cp[i, j] = [xs[i], float(j), zs[i], 1.0]
    return SimpleNamespace(cp=cp)


def _on(piece, equation, size=2.0, clip=None):
    imp = continuity.Implicit.of(parse_polynomial(equation), clip)
    return {jt.edge_a: jt for jt in continuity.on_implicit([piece], imp, size)}


def test_sphere_octant_on_its_sphere_is_g3_and_crosses_the_coordinate_planes_at_90_degrees():
    found = _on(_sphere_octant(), "x^2 + y^2 + z^2 - 1")
    assert sorted(found) == ["u=0", "v=0", "v=1"]  # (the pole u=1 joins nothing)
    for jt in found.values():
        assert jt.order == "G3", continuity.describe(jt)
        assert jt.gap < 1e-14 and jt.angle_degrees < 1e-11
        assert jt.curvature_jump < 1e-12 and jt.g3_jump < 1e-11
    # the plane of each boundary arc contains it, perpendicular to the sphere: G0, 90 degrees
    for plane, edge in (("x", "v=1"), ("y", "v=0"), ("z", "u=0")):
        (jt,) = _on(_sphere_octant(), plane).values()
        assert jt.edge_a == edge and jt.order == "G0"
        assert jt.angle_degrees == pytest.approx(90.0, abs=1e-9)
    assert _on(_sphere_octant(), "x^2 + y^2 + z^2 - 4") == {}
    assert _on(_sphere_octant(), "x^2 + y^2 + z^2 - 1.0000001") == {}  # (1e-7 away: off f)


def test_the_clip_volume_bounds_the_drawn_part():
    from raytrace.scene.model import Clip

    inside = Clip("box", (-2.0, -2.0, -2.0), (2.0, 2.0, 2.0))
    away = Clip("box", (-2.0, -2.0, 0.5), (2.0, 2.0, 2.0))  # cuts away the equator
    assert "u=0" in _on(_sphere_octant(), "x^2 + y^2 + z^2 - 1", clip=inside)
    assert "u=0" not in _on(_sphere_octant(), "x^2 + y^2 + z^2 - 1", clip=away)


def test_a_clip_condition_keeps_the_edges_where_it_holds_or_is_on_its_cut():
    """The equator (u=0) lies in z = 0: kept by z > -1/2 and by the cut z > 0 itself (on the
    cut's zero set: drawn up to it), not by z > 1/2 nor by not (z > -1/2); the meridian in
    y = 0 (v=0) is kept by "x > 1/2 or y < 1/4" (y = 0 there), not by "x > 1/2 and y < 1/4"
    (x runs down to 0 along it)."""
    from raytrace.algebra.region import parse_condition
    from raytrace.scene.model import Clip

    def edges(condition):
        clip = Clip("none", condition=parse_condition(condition))
        return sorted(_on(_sphere_octant(), "x^2 + y^2 + z^2 - 1", clip=clip))

    assert "u=0" in edges("z > -1/2") and "u=0" in edges("z > 0")
    assert "u=0" not in edges("z > 1/2") and "u=0" not in edges("not (z > -1/2)")
    assert "v=0" in edges("x > 1/2 or y < 1/4")
    assert "v=0" not in edges("x > 1/2 and y < 1/4")
    # xor: the equator has z = 0 and x^2 + y^2 = 1; (x > 2) xor (z > -1) holds along it
    assert "u=0" in edges("x > 2 xor z > -1") and "u=0" not in edges("x > -2 xor z > -1")


def test_cylinder_tangent_to_planes_along_lines_is_g1_with_relative_jump_1():
    """Along (1, 0, z) the cylinder's normal is x, the plane x = 1's too; across it the
    cylinder curves with 1 / radius = 1 and the plane not at all: relative jump |1 - 0| / 1."""
    for plane, edge in (("x - 1", "u=0"), ("y - 1", "u=1")):
        (jt,) = _on(_quarter_cylinder(), plane).values()
        assert jt.edge_a == edge and jt.order == "G1", continuity.describe(jt)
        assert jt.angle_degrees < 1e-12
        assert jt.curvature_jump == pytest.approx(1.0, abs=1e-12)
    found = _on(_quarter_cylinder(), "x^2 + y^2 - 1")
    assert sorted(found) == ["u=0", "u=1", "v=0", "v=1"]
    assert all(jt.order == "G3" and jt.curvature_jump < 1e-12 for jt in found.values())
    (jt,) = _on(_quarter_cylinder(), "z").values()  # the bottom arc: the cylinder is vertical
    assert jt.edge_a == "v=0" and jt.order == "G0" and jt.angle_degrees == pytest.approx(90.0)


def test_parabolic_profile_osculating_a_circular_cylinder_is_g2_or_g3_by_its_cubic_term():
    """z = x^2/2 + a x^3 and the cylinder x^2 + (z - 1)^2 = 1 share the line x = z = 0 with
    the same normal (z) and the same curvature across (1: the circle of radius 1 and the
    parabola's z''(0)); the circle's normal section has h''' = 0 (z = 1 - sqrt(1 - x^2) is
    even), the profile's 6 a: for a = 1 G2 with relative dk/ds jump |6 - 0| / 6 = 1; for a = 0
    G3 (they part only at fourth order: x^4 / 8)."""
    (jt,) = _on(_cubic_profile(1.0), "x^2 + (z - 1)^2 - 1").values()
    assert jt.edge_a == "u=0" and jt.order == "G2", continuity.describe(jt)
    assert jt.angle_degrees < 1e-12 and jt.curvature_jump < 1e-12
    assert jt.g3_jump == pytest.approx(1.0, abs=1e-12)
    (jt,) = _on(_cubic_profile(0.0), "x^2 + (z - 1)^2 - 1").values()
    assert jt.order == "G3" and jt.g3_jump < 1e-12, continuity.describe(jt)
    # and against the plane z = 0 (tangent, flat): G1, relative curvature jump 1
    (jt,) = _on(_cubic_profile(1.0), "z").values()
    assert jt.order == "G1" and jt.curvature_jump == pytest.approx(1.0, abs=1e-12)


def test_a_plane_crossing_at_45_degrees_is_g0():
    """The flat patch in x = z whose edge is the y axis lies on z = 0 at 45 degrees."""
    cp = np.array([[[0, 0, 0, 1], [0, 1, 0, 1]], [[1, 0, 1, 1], [1, 1, 1, 1]]], dtype=float)
    (jt,) = _on(SimpleNamespace(cp=cp), "z").values()
    assert jt.edge_a == "u=0" and jt.order == "G0"
    assert jt.angle_degrees == pytest.approx(45.0, abs=1e-12)
    assert _on(SimpleNamespace(cp=cp), "z - 1e-6") == {}  # parallel to the edge, 1e-6 away


def test_info_prints_the_figure_2_3_cone_on_its_planes_and_on_its_own_equation(tmp_path, capsys):
    """g1_cone_planes' cone with the planes x = 0, y = 0, z = 2 and its own equation as
    algebraic surfaces: along the rulings x = 0, y = z and y = 0, x = z the planes are tangent
    (G1, the cone curved across them, the planes flat: relative jump 1); the cone lies on
    xy - (x + y - z)^2 = 0 (every edge but the apex: G3); the rim at z = 2 crosses z = 2 (G0)."""
    from raytrace.cli import main

    text = open(os.path.join(SCENES, "g1_cone_planes.toml")).read()
    text = text[:text.index('[[surface]]\ntype = "bilinear"')]
    for equation in ("x", "y", "x y - (x + y - z)^2", "z - 2", "x - 1/1000"):
        text += (f'\n[[surface]]\ntype = "algebraic"\nequation = "{equation}"\n'
                 'clip = { box = [[-1, -1, -1], [3, 3, 3]] }\n')
    path = tmp_path / "cone.toml"
    path.write_text(text)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    block = out[out.index("continuity of patch edges on implicit surfaces"):].splitlines()
    assert block[0] == "continuity of patch edges on implicit surfaces: 1 G0, 2 G1, 3 G3"
    assert block[1].startswith("  surface[0] piece 0 u=0 on surface[1] (f = 0): G1 (gap 0.0e+00,"
                               " angle 0 deg, curvature jump 1)")
    assert block[2].startswith("  surface[0] piece 0 u=1 on surface[2] (f = 0): G1")
    assert [line.split(": ")[1][:2] for line in block[3:6]] == ["G3"] * 3
    assert all("on surface[3]" in line for line in block[3:6])
    assert "on surface[4] (f = 0): G0 (gap 0.0e+00, angle 90 deg)" in block[6]
    assert len(block) == 7 or not block[7].startswith("  surface[0]")  # (x = 1/1000: none)


def test_implicit_joins_scene_info_prints_g0_to_g3_with_the_closed_forms(capsys):
    """scenes/implicit_joins.toml: each patch's edge x = 0 lies on the equations of several
    implicit surfaces, but only its own partner's clip box holds it: one join per pair, G0 at
    atan(1/2) (the plane z = x / 2 on z = 0), G1 with relative curvature jump 1, G2 with
    relative dk/ds jump 1 (x^3 / 2 against the circle's 0: 3 / 3), G3."""
    import math
    import re

    from raytrace.cli import main

    assert main(["info", os.path.join(SCENES, "implicit_joins.toml")]) == 0
    out = capsys.readouterr().out
    block = out[out.index("continuity of patch edges on implicit surfaces"):].splitlines()
    assert block[0].endswith(": 1 G0, 1 G1, 1 G2, 1 G3") and len(block) == 5
    pairs = re.findall(r"surface\[(\d)\] piece 0 u=0 on surface\[(\d)\] \(f = 0\): (G\d) \((.*)\)",
                       "\n".join(block[1:]))
    assert [(a, b, g) for a, b, g, _ in pairs] == [("0", "1", "G0"), ("2", "3", "G1"),
                                                   ("4", "5", "G2"), ("6", "7", "G3")]
    angle = float(re.search(r"angle (\S+) deg", pairs[0][3]).group(1))
    assert angle == pytest.approx(math.degrees(math.atan(0.5)), abs=0.05)
    assert pairs[1][3].endswith("curvature jump 1")
    assert re.search(r"dk/ds jump 1$", pairs[2][3])
