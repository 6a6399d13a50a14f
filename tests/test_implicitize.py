"""Base points and implicitization of rational patches (Sederberg, seed 000), checked exactly.

Every implicit equation found is checked by exact substitution of the parametrization (an
identity over Q, independent of how it was found); base points by evaluating the four
homogeneous polynomials there; the implicit surface against the Newton tracer's patch hits.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import replace

import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from raytrace.algebra import gens, parse_polynomial
from raytrace.algebra.implicitize import (
    base_points,
    format_point,
    from_expressions,
    from_tensor,
    implicitize,
)
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text


def expressions(*texts):
    return from_expressions([parse_polynomial(t, "st") for t in texts])


def vanishes_on(poly, par) -> bool:
    """F(f1/f4, f2/f4, f3/f4) * f4^d == 0 exactly (forms: homogeneous of equal degree)."""
    f1, f2, f3, f4 = par.polys
    d = poly.total_degree()
    total = 0
    for (i, j, k), c in zip(poly.monoms(), poly.coeffs()):
        total += c * f1 ** int(i) * f2 ** int(j) * f3 ** int(k) * f4 ** int(d - i - j - k)
    return total == 0


def values_at(par, point):
    """|f_i| at a base point over the largest coefficient (homogeneous forms, complex)."""
    out = []
    for f in par.polys:
        v, size = 0j, 0.0
        for (i, j, k), c in zip(f.monoms(), f.coeffs()):
            c = int(c.p) / int(c.q)
            v += c * point[0] ** int(i) * point[1] ** int(j) * point[2] ** int(k)
            size = max(size, abs(c))
        out.append(abs(v) / size)
    return out


def test_quadric_example_1_base_points_and_equation():
    par = expressions("s*(s + t - 1)", "t*(s + t - 1)", "s + t - 1", "s^2 + t^2 + s*t - 1")
    bp = base_points(par)
    assert (bp.r, bp.implicit_degree) == (2, 2)
    texts = sorted(format_point(p) for p in bp.points)
    assert texts == ["(S : T : U) = (0 : 1 : 1), (s, t) = (0, 1)",
                     "(S : T : U) = (1 : 0 : 1), (s, t) = (1, 0)"]
    found = implicitize(par)
    assert (found.degree, found.nullity) == (2, 1)
    assert vanishes_on(found.polynomial, par)
    # the seed's "+ z^2" contradicts its own substitution; -z^2 is the quadric of Equation 3
    assert found.polynomial == parse_polynomial("x^2 + y^2 + x*y - z^2 - x - y + z")


def test_sphere_example_2_base_points_are_complex_and_at_infinity():
    par = expressions("2*s", "1 - s^2 - t^2", "2*t", "s^2 + t^2 + 1")
    bp = base_points(par)
    assert (bp.r, bp.implicit_degree) == (2, 2)
    texts = sorted(format_point(p) for p in bp.points)
    # (i, 1, 0) of the seed is (1, -i, 0) scaled
    assert texts == ["(S : T : U) = (1 : -i : 0) (at infinity)",
                     "(S : T : U) = (1 : i : 0) (at infinity)"]
    for p in bp.points:
        assert max(values_at(par, p.coords)) < 1e-12
    assert implicitize(par).polynomial == parse_polynomial("x^2 + y^2 + z^2 - 1")


def test_steiner_patch_with_a_base_point_is_a_ruled_cubic():
    par = expressions("s^2 - 1 + t", "t*(s + t)", "s + 1 + t^2", "(s + 1)^2 + t^2 + (s + 1)")
    bp = base_points(par)
    assert (bp.r, bp.implicit_degree) == (1, 3)
    assert [format_point(p) for p in bp.points] == ["(S : T : U) = (1 : 0 : -1), (s, t) = (-1, 0)"]
    found = implicitize(par)
    assert found.degree == 3 and vanishes_on(found.polynomial, par)


def test_generic_steiner_patch_has_no_base_points_and_a_quartic():
    par = expressions("2*s*t", "s^2", "t^2 + s", "1 + s^2 + t^2")
    bp = base_points(par)
    assert (bp.r, bp.implicit_degree) == (0, 4)
    found = implicitize(par)
    assert found.degree == 4 and vanishes_on(found.polynomial, par)


def test_bilinear_patch_is_a_quadric_with_no_base_points():
    cp = np.zeros((2, 2, 4))
    cp[..., 3] = 1
    cp[0, 0, :3], cp[1, 0, :3], cp[0, 1, :3], cp[1, 1, :3] = [0, 0, 0], [1, 0, 1], [0, 1, 1], \
        [1, 1, 0]
    par = from_tensor(cp)
    bp = base_points(par)
    assert (bp.r, bp.implicit_degree, bp.formula) == (0, 2, "2mn - r")
    found = implicitize(par)
    assert found.degree == 2 and vanishes_on(found.polynomial, par)
    x, y, z = gens()
    assert found.polynomial in (x + y - 2 * x * y - z, -(x + y - 2 * x * y - z))


def test_bundle_cubic_patch_implicitizes_to_the_determinant():
    """Six base points; the implicit cubic is the bundles' determinant up to a constant."""
    scene = raytrace.load_scene(os.path.join(SCENES, "implicit_bundle.toml"))
    par = scene.surfaces[0].parametrization
    bp = base_points(par)
    assert (len(bp.points), bp.r, bp.implicit_degree) == (6, 6, 3)
    for p in bp.points:
        assert max(values_at(par, p.coords)) < 1e-9
    found = implicitize(par)
    det = raytrace.load_scene(os.path.join(SCENES, "bundles_implicit.toml")).surfaces[0]
    f, g = found.polynomial, det.polynomial
    mono = next(iter(f.to_dict()))
    assert g.to_dict().get(mono, 0) != 0
    assert f * g.to_dict()[mono] == g * f.to_dict()[mono]  # proportional, exactly


@pytest.mark.parametrize("name", ["implicit_bilinear", "implicit_steiner", "base_points_quadric",
                                  "base_points_steiner", "implicit_bundle"])
def test_patch_and_its_implicit_surface_agree(name):
    """Rays at the patch (Newton tracer): the implicit surface (Sturm tracer, moved back by
    the offset) has a root at the same t, to 1e-9 of the size; the patch's hit points satisfy
    the implicit equation."""
    path = os.path.join(SCENES, f"{name}.toml")
    scene = raytrace.load_scene(path)
    with open(path, "rb") as handle:
        offset = np.array(tomllib.load(handle)["surface"][1]["offset"], dtype=float)
    implicit = scene.surfaces[1]
    patch_only = replace(scene, surfaces=scene.surfaces[:1])
    implicit_only = replace(scene, surfaces=(replace(implicit, clip=replace(implicit.clip,
                                                                            kind="none")),))
    pts = np.concatenate([(p.cp[..., :3] / p.cp[..., 3:]).reshape(-1, 3)
                          for p in scene.surfaces[0].pieces])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = float(np.max(hi - lo))
    rng = np.random.default_rng(3)
    targets = lo + (hi - lo) * rng.uniform(size=(400, 3))
    origins = targets + 4 * size * np.array([0.3, -1.0, 0.6])
    d = targets - origins
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hp = raytrace.intersect(patch_only, origins, d, 0.0, 20 * size)
    assert hp.hit.sum() > 40
    o2 = origins[hp.hit] + offset
    t_patch = hp.t[hp.hit]
    hi_ = raytrace.intersect(implicit_only, o2, d[hp.hit], t_patch - 1e-6 * size,
                             t_patch + 1e-6 * size)
    assert hi_.hit.all()
    assert np.max(np.abs(hi_.t - t_patch)) < 1e-9 * size


def test_implicitized_errors():
    bad = {
        'patch = { type = "nurbs_typo" }': "patch.type",
        'patch = { type = "teapot" }': "patch.type",
        'patch = { type = "bezier_mesh", vertices = [[0,0,0],[1,0,0],[0,1,0],[1,1,0],[0,2,1],'
        '[1,2,1]], patches = [[0,1,2,3],[2,3,4,5]], degree = [1, 1] }': "not one rational patch",
        'patch = 3': "must be a table",
        '': "needs patch",
    }
    for body, message in bad.items():
        with pytest.raises(SceneError) as info:
            parse_scene_text(scene_text(f'[[surface]]\ntype = "implicitized"\n{body}'))
        assert message in str(info.value), (body, str(info.value))


def test_info_lists_base_points_and_the_implicit_degree(capsys):
    from raytrace.cli import main

    assert main(["info", os.path.join(SCENES, "parametric_sphere.toml")]) == 0
    out = capsys.readouterr().out
    assert "(S : T : U) = (1 : i : 0) (at infinity)" in out
    assert "implicit degree n^2 - r = 4 - 2 = 2" in out
    assert main(["info", os.path.join(SCENES, "base_points_steiner.toml")]) == 0
    out = capsys.readouterr().out
    assert "(s, t) = (-1, 0)" in out and "4 - 1 = 3" in out
    assert "implicitized rational patch: degree 3 (base points predict 3)" in out
