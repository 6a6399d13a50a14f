"""Shading is written once (tracer/shading.py): an algebraic scene gives the same bytes through
the fused kernel and through the wavefront of scenes with patches. And the curvature channels
hold the right values: K = 1/r^2, H = -1/r on a NURBS sphere, and finite differences of an
independent Bezier evaluator on a random bicubic patch."""

from __future__ import annotations

import os
from math import comb

import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from raytrace.scene.parse import parse_scene_text
from raytrace.tracer.channels import CHANNELS
from raytrace.tracer.pipeline import render_arrays
from raytrace.tracer.wavefront import render_wavefront


@pytest.mark.parametrize("name, samples", [("torus", 1), ("reducible_cubic_factors", 4),
                                           ("xor_balls", 1), ("figure_1", 2)])
def test_fused_kernel_and_wavefront_give_the_same_bytes(name, samples):
    arrays = raytrace.prepare(os.path.join(SCENES, f"{name}.toml"), 48, 36, samples)
    assert arrays.patches is None
    fused = render_arrays(arrays)
    planes = render_wavefront(arrays)[0]
    assert fused["A"].any(), "the scene must show something"
    for channel in CHANNELS:
        a, b = fused[channel], planes[channel]
        assert a.dtype == b.dtype == np.float32
        differ = np.count_nonzero(a.view(np.uint32) != b.view(np.uint32))
        assert differ == 0, f"{channel}: {differ} pixels differ"


W = 0.7071067811865476
RING = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
RING_W = [1, W, 1, W, 1, W, 1, W, 1]


def test_curvature_of_a_nurbs_sphere():
    r = 2.0
    rows = [[[r * c for c in p] for p in
             ([0, 0, -1], [x, y, -1], [x, y, 0], [x, y, 1], [0, 0, 1])] for x, y in RING]
    weights = [[a * b for b in (1, W, 1, W, 1)] for a in RING_W]
    scene = parse_scene_text(scene_text(
        '[[surface]]\ntype = "nurbs"\ndegree = [2, 2]\nshading = "gaussian"\n'
        'knots_u = [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]\n'
        f'knots_v = [0, 0, 0, 0.5, 0.5, 1, 1, 1]\ncontrol_points = {rows}\n'
        f'weights = {weights}\n', camera='position = [3.0, -9.0, 4.0]\nfov = 40.0',
        image="width = 40\nheight = 30\nsamples = 1"))
    image = raytrace.render(scene)
    hit = image["id.surface"] >= 0
    assert hit.sum() > 150
    k, h = image["curv.K"][hit], image["curv.H"][hit]
    assert np.isfinite(k).all() and np.isfinite(h).all()
    # S_u x S_v of this net may point inwards or outwards:
    # either way |H| = 1/r, with one sign over the whole sphere
    np.testing.assert_allclose(k, 1 / r ** 2, rtol=1e-6)
    np.testing.assert_allclose(np.abs(h), 1 / r, rtol=1e-6)
    assert np.all(np.sign(h) == np.sign(h[0]))


def bezier_point(net: np.ndarray, u: float, v: float) -> np.ndarray:
    """An independent evaluator: sum B_i(u) B_j(v) P_ij, Bernstein bases written out."""
    m, n = net.shape[0] - 1, net.shape[1] - 1
    bu = np.array([comb(m, i) * u ** i * (1 - u) ** (m - i) for i in range(m + 1)])
    bv = np.array([comb(n, j) * v ** j * (1 - v) ** (n - j) for j in range(n + 1)])
    return np.einsum("i,j,ijk->k", bu, bv, net)


def fd_curvature(net: np.ndarray, u: float, v: float, step: float = 1e-4):
    """K and H (H w.r.t. S_u x S_v) from central finite differences of bezier_point."""
    def s(a, b):
        return bezier_point(net, u + a * step, v + b * step)
    su = (s(1, 0) - s(-1, 0)) / (2 * step)
    sv = (s(0, 1) - s(0, -1)) / (2 * step)
    suu = (s(1, 0) - 2 * s(0, 0) + s(-1, 0)) / step ** 2
    svv = (s(0, 1) - 2 * s(0, 0) + s(0, -1)) / step ** 2
    suv = (s(1, 1) - s(1, -1) - s(-1, 1) + s(-1, -1)) / (4 * step ** 2)
    normal = np.cross(su, sv)
    normal /= np.linalg.norm(normal)
    e, f, g = su @ su, su @ sv, sv @ sv
    ll, mm, nn = suu @ normal, suv @ normal, svv @ normal
    den = e * g - f * f
    return (ll * nn - mm * mm) / den, (e * nn - 2 * f * mm + g * ll) / (2 * den)


@pytest.mark.parametrize("seed", [3, 11])
def test_curvature_of_a_random_bicubic_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, 1.0, 4)
    net = np.array([[[x, y, rng.uniform(-0.4, 0.4)] for y in grid] for x in grid])
    scene = parse_scene_text(scene_text(
        f'[[surface]]\ntype = "bezier"\nshading = "mean"\ncontrol_points = {net.tolist()}\n',
        camera='position = [0.5, 0.5, 6.0]\nlook_at = [0.5, 0.5, 0.0]\nup = [0.0, 1.0, 0.0]\n'
               'projection = "orthographic"\nheight = 1.4',
        image="width = 24\nheight = 24\nsamples = 1"))
    image = raytrace.render(scene)
    hit = np.flatnonzero((image["id.surface"] >= 0).ravel())
    assert hit.size > 200
    checked = 0
    for index in rng.choice(hit, 40, replace=False):
        u, v = float(image["uv.U"].ravel()[index]), float(image["uv.V"].ravel()[index])
        if not (0.01 < u < 0.99 and 0.01 < v < 0.99):
            continue  # (central differences need room on both sides)
        k, h = fd_curvature(net, u, v)
        scale = max(1.0, abs(k), abs(h))
        assert abs(image["curv.K"].ravel()[index] - k) < 1e-4 * scale, (u, v)
        assert abs(image["curv.H"].ravel()[index] - h) < 1e-4 * scale, (u, v)
        checked += 1
    assert checked >= 25
