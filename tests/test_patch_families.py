"""Every patch family's exact Bezier conversion against its textbook formula at many (u, v).

The references here are written independently of raytrace.patches: Bernstein sums with
math.comb, Cox-de Boor recursion, the Hermite and Catmull-Rom basis matrices, trigonometric
circles. A conversion passes when its pieces reproduce the formula to 1e-12 of the size.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES
from raytrace.patches import bezier, continuity, curves, nurbs, triangular
from raytrace.patches import constructions as cons

RNG = np.random.default_rng(20261213)


def bernstein_sum(points, weights, u, v):
    """sum w_ij B_i(u) B_j(v) P_ij / sum w_ij B_i(u) B_j(v), by math.comb (the reference)."""
    m, n = len(points) - 1, len(points[0]) - 1
    num = np.zeros(3)
    den = 0.0
    for i in range(m + 1):
        for j in range(n + 1):
            b = (math.comb(m, i) * u ** i * (1 - u) ** (m - i) * math.comb(n, j) * v ** j
                 * (1 - v) ** (n - j) * weights[i][j])
            num += b * np.asarray(points[i][j])
            den += b
    return num / den


def cox_de_boor(i, p, knots, u):
    """The B-spline basis N_{i,p}(u) by the Cox-de Boor recursion (right end included)."""
    if p == 0:
        last = knots[i + 1] == knots[-1] and knots[i] < knots[i + 1]
        return 1.0 if knots[i] <= u < knots[i + 1] or (last and u == knots[-1]) else 0.0
    a = 0.0 if knots[i + p] == knots[i] else (u - knots[i]) / (knots[i + p] - knots[i]) * \
        cox_de_boor(i, p - 1, knots, u)
    b = 0.0 if knots[i + p + 1] == knots[i + 1] else (knots[i + p + 1] - u) / (
        knots[i + p + 1] - knots[i + 1]) * cox_de_boor(i + 1, p - 1, knots, u)
    return a + b


def pieces_point(pieces, u, v):
    """Evaluate converted pieces at the user's (u, v) (each piece covers its domain)."""
    for p in pieces:
        u0, u1, v0, v1 = p.domain
        if u0 <= u <= u1 and v0 <= v <= v1:
            return bezier.patch_point(p.cp, (u - u0) / (u1 - u0), (v - v0) / (v1 - v0))
    raise AssertionError(f"no piece covers {(u, v)}")


def close(a, b, size=1.0):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= 1e-12 * max(size, 1.0)


def test_nurbs_surface_matches_cox_de_boor():
    p, q = 3, 2
    nu, nv = 7, 5
    pts = RNG.normal(size=(nu, nv, 3))
    w = RNG.uniform(0.5, 2.0, size=(nu, nv))
    ku = np.concatenate([[0] * (p + 1), np.sort(RNG.uniform(0, 1, nu - p - 1)), [1] * (p + 1)])
    kv = np.array([0, 0, 0, 0.5, 0.5, 1, 1, 1])  # a double interior knot too
    cp = bezier.homogeneous(pts, w)
    pieces = nurbs.surface_pieces(cp, ku, kv, p, q)
    for _ in range(300):
        u, v = RNG.uniform(0, 1, 2)
        num, den = np.zeros(3), 0.0
        for i in range(nu):
            for j in range(nv):
                b = cox_de_boor(i, p, ku, u) * cox_de_boor(j, q, kv, v) * w[i, j]
                num += b * pts[i, j]
                den += b
        ref = num / den
        for (u0, u1, v0, v1), piece in pieces:
            if u0 <= u <= u1 and v0 <= v <= v1:
                got = bezier.patch_point(piece, (u - u0) / (u1 - u0), (v - v0) / (v1 - v0))
                break
        assert close(got, ref, 10), (u, v, got, ref)


def test_periodic_bspline_closes_with_continuity():
    ring = np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4),
                     np.zeros(8)], axis=1)
    c = curves.nurbs(ring, 3, periodic=True)
    a, b = c.point(np.array([0.0, 1.0]))
    assert close(a, b)  # closed
    h = 1e-6  # and C1 across the seam
    d0 = (c.point(h) - c.point(0.0)) / h
    d1 = (c.point(1.0) - c.point(1.0 - h)) / h
    assert np.allclose(d0, d1, atol=1e-4)


def test_triangular_patch_matches_barycentric_formula():
    for n in (2, 3, 4):
        rows = [RNG.normal(size=(n + 1 - k, 3)) for k in range(n + 1)]
        wrows = [RNG.uniform(0.5, 2, size=n + 1 - k) for k in range(n + 1)]
        tensor = triangular.to_tensor([bezier.homogeneous(r, w) for r, w in zip(rows, wrows)],
                                      n)
        for _ in range(100):
            s, t = RNG.uniform(0, 1, 2)
            u, v = s * (1 - t), s * t
            num, den = np.zeros(3), 0.0
            for k, (row, wr) in enumerate(zip(rows, wrows)):
                for j, (pt, wt) in enumerate(zip(row, wr)):
                    i = n - k - j
                    b = (math.factorial(n) / (math.factorial(i) * math.factorial(j)
                                              * math.factorial(k)) * u ** i * v ** j
                         * (1 - u - v) ** k * wt)
                    num += b * pt
                    den += b
            assert close(bezier.patch_point(tensor, s, t), num / den, 10)


def test_revolution_matches_rotated_profile():
    profile = curves.bezier([[1.0, 0, 0], [2.0, 0, 1.0], [0.5, 0, 2.0]], [1, 2, 1])
    pieces = cons.revolution(profile, [0, 0, 0], [0, 0, 1], 360)
    for _ in range(200):
        u, v = RNG.uniform(0, 1, 2)
        got = pieces_point(pieces, u, v)
        p = profile.point(u)
        # the point must lie on p's circle about z: same height, same radius
        assert abs(got[2] - p[2]) < 1e-12
        assert abs(math.hypot(got[0], got[1]) - math.hypot(p[0], p[1])) < 1e-12


def test_revolution_is_exact_torus_and_sphere():
    torus = cons.revolution(curves.arc([1, 0, 0], [0, 1, 0], 0.4, [1, 0, 0], 360), [0, 0, 0],
                            [0, 0, 1], 360)
    sphere = cons.revolution(curves.arc([0, 0, 0], [0, 1, 0], 1.0, [0, 0, -1], 180),
                             [0, 0, 0], [0, 0, 1], 360)
    for _ in range(300):
        u, v = RNG.uniform(0, 1, 2)
        x, y, z = pieces_point(torus, u, v)
        assert abs((x * x + y * y + z * z + 1 - 0.16) ** 2 - 4 * (x * x + y * y)) < 1e-13
        assert abs(np.linalg.norm(pieces_point(sphere, u, v)) - 1.0) < 1e-14


def test_ruled_tabulated_and_cone():
    c0 = curves.bezier([[0, 0, 0], [1, 1, 0], [2, 0, 0]])
    c1 = curves.nurbs([[0, 0, 2], [1, 2, 2], [2, 1, 2], [3, 0, 2]], 2,
                      weights=[1, 3, 1, 1])  # rational, other weights: cross-multiplied
    ruled = cons.ruled(c0, c1)
    vec = np.array([0.5, -1.0, 3.0])
    tab = cons.tabulated(c1, vec)
    apex = np.array([1.0, 1.0, 5.0])
    cone = cons.ruled(c0, curves.point_curve(apex))
    for _ in range(200):
        u, v = RNG.uniform(0, 1, 2)
        assert close(pieces_point(ruled, u, v), (1 - v) * c0.point(u) + v * c1.point(u), 10)
        assert close(pieces_point(tab, u, v), c1.point(u) + v * vec, 10)
        assert close(pieces_point(cone, u, v), (1 - v) * c0.point(u) + v * apex, 10)


def test_coons_patch_of_the_seed_example():
    c0 = curves.lagrange([[-1, -1, 0], [0, -1, -0.5], [1, -1, 0]])
    c1 = curves.lagrange([[-1, 1, 0], [0, 1, 0.5], [1, 1, 0]])
    d0 = curves.line([-1, -1, 0], [-1, 1, 0])
    d1 = curves.lagrange([[1, -1, 0], [1, -0.5, 0.5], [1, 0.5, -0.5], [1, 1, 0]])
    pieces = cons.coons(c0, c1, d0, d1)
    for _ in range(200):
        u, w = RNG.uniform(0, 1, 2)
        # the notes' closed forms of the boundary curves
        pu0 = np.array([2 * u - 1, -1, 2 * u * u - 2 * u])
        pu1 = np.array([2 * u - 1, 1, -2 * u * u + 2 * u])
        p0w = np.array([-1, 2 * w - 1, 0])
        p1w = np.array([1, (-4 - w + 27 * w * w - 18 * w ** 3) / 4,
                        27 * (w - 3 * w * w + 2 * w ** 3) / 4])
        corners = ((1 - u) * (1 - w) * np.array([-1, -1, 0]) + u * (1 - w) * np.array([1, -1, 0])
                   + (1 - u) * w * np.array([-1, 1, 0]) + u * w * np.array([1, 1, 0]))
        ref = (1 - w) * pu0 + w * pu1 + (1 - u) * p0w + u * p1w - corners
        assert close(pieces_point(pieces, u, w), ref, 10)


def test_coons_rejects_curves_that_do_not_meet():
    with pytest.raises(cons.ConstructionError, match="corner"):
        cons.coons(curves.line([0, 0, 0], [1, 0, 0]), curves.line([0, 1, 0], [1, 1, 0]),
                   curves.line([0, 0, 0], [0, 1, 0]), curves.line([1, 0, 0], [1, 1.5, 0]))


def test_gordon_interpolates_its_network():
    vp, up = [0.0, 0.5, 1.0], [0.0, 0.4, 1.0]

    def surf(u, v):  # a smooth polynomial surface whose iso-curves form the network
        return np.array([u, v, u * u * v - 0.5 * v * v * u + 0.3 * u * v])

    ucurves = [curves.lagrange([surf(u, v) for u in np.linspace(0, 1, 4)]) for v in vp]
    vcurves = [curves.lagrange([surf(u, v) for v in np.linspace(0, 1, 4)]) for u in up]
    pieces = cons.gordon(ucurves, vp, vcurves, up)
    for _ in range(100):
        t = RNG.uniform()
        for v, c in zip(vp, ucurves):
            assert close(pieces_point(pieces, t, v), c.point(t), 10)
        for u, c in zip(up, vcurves):
            assert close(pieces_point(pieces, u, t), c.point(t), 10)
        u, v = RNG.uniform(0, 1, 2)  # cubic in u, quadratic in v: reproduced exactly
        assert close(pieces_point(pieces, u, v), surf(u, v), 10)


def test_hermite_patch_matches_basis_matrix():
    p = RNG.normal(size=(2, 2, 3))
    pu, pv, puv = (RNG.normal(size=(2, 2, 3)) for _ in range(3))
    (piece,) = cons.hermite_patch(p, pu, pv, puv)
    m = np.array([[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]], dtype=float)
    g = np.empty((4, 4, 3))  # the geometry matrix [[P, Pv], [Pu, Puv]]
    g[:2, :2] = p
    g[:2, 2:] = pv
    g[2:, :2] = pu
    g[2:, 2:] = puv
    for _ in range(100):
        u, v = RNG.uniform(0, 1, 2)
        uu = np.array([u ** 3, u ** 2, u, 1]) @ m
        vv = np.array([v ** 3, v ** 2, v, 1]) @ m
        ref = np.einsum("i,ijk,j->k", uu, g, vv)
        assert close(bezier.patch_point(piece.cp, u, v), ref, 10)


def test_catmull_rom_interpolates_and_matches_the_spline_formula():
    grid = RNG.normal(size=(6, 5, 3))
    pieces = cons.catmull_rom(grid)
    nu, nv = 3, 2
    for i in range(nu + 1):
        for j in range(nv + 1):
            assert close(pieces_point(pieces, i / nu, j / nv), grid[i + 1, j + 1], 10)
    m = 0.5 * np.array([[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]])
    for _ in range(100):
        u, v = RNG.uniform(0, 1, 2)
        i, j = min(int(u * nu), nu - 1), min(int(v * nv), nv - 1)
        a, b = u * nu - i, v * nv - j
        ua = np.array([a ** 3, a ** 2, a, 1]) @ m
        vb = np.array([b ** 3, b ** 2, b, 1]) @ m
        ref = np.einsum("i,ijk,j->k", ua, grid[i:i + 4, j:j + 4], vb)
        assert close(pieces_point(pieces, u, v), ref, 10)


def test_height_field_is_a_graph():
    h = RNG.normal(size=(4, 3))
    (piece,) = cons.height_field(h, (-1, 2), (0, 1))
    for _ in range(100):
        u, v = RNG.uniform(0, 1, 2)
        x, y, z = bezier.patch_point(piece.cp, u, v)
        assert abs(x - (-1 + 3 * u)) < 1e-14 and abs(y - v) < 1e-14
        ref = bernstein_sum([[[0, 0, h[i, j]] for j in range(3)] for i in range(4)],
                            np.ones((4, 3)), u, v)[2]
        assert abs(z - ref) < 1e-13


def test_rational_patch_matches_its_expressions():
    num = [{(1, 0): 2.0}, {(0, 1): 2.0}, {(0, 0): 1.0, (2, 0): -1.0, (0, 2): -1.0}]
    den = {(0, 0): 1.0, (2, 0): 1.0, (0, 2): 1.0}
    pieces = cons.rational_patch(num, den, (-2, 2), (-2, 2))
    assert all(np.all(p.cp[..., 3] > 0) for p in pieces)
    for _ in range(200):
        s, t = RNG.uniform(-2, 2, 2)
        w = 1 + s * s + t * t
        ref = np.array([2 * s, 2 * t, 1 - s * s - t * t]) / w
        assert close(pieces_point(pieces, s, t), ref)


def test_curves_match_their_formulas():
    t = RNG.uniform(0, 1, 200)
    pts = RNG.normal(size=(5, 3))
    params = np.array([0, 0.1, 0.45, 0.7, 1.0])
    lag = curves.lagrange(pts, params)
    assert close(lag.point(params), pts, 10)
    h = curves.hermite(pts[0], pts[1], pts[2], pts[3])
    hh = np.stack([2 * t ** 3 - 3 * t ** 2 + 1, t ** 3 - 2 * t ** 2 + t, -2 * t ** 3 + 3 * t ** 2,
                   t ** 3 - t ** 2], axis=1)
    assert close(h.point(t), hh @ pts[[0, 2, 1, 3]], 10)  # p0, t0, p1, t1
    quarter = curves.nurbs([[1, 0, 0], [1, 1, 0], [0, 1, 0]], 2, [0, 0, 0, 1, 1, 1],
                           [1, math.sqrt(0.5), 1])
    assert np.max(np.abs(np.linalg.norm(quarter.point(t), axis=1) - 1)) < 1e-15
    arc = curves.arc([1, 2, 3], [0, 0, 1], 2.0, [1, 0, 0], 270)
    q = arc.point(t) - np.array([1, 2, 3])
    assert np.max(np.abs(np.linalg.norm(q, axis=1) - 2)) < 1e-14
    assert np.all(np.abs(q[:, 2]) < 1e-15)


def teapot_patches():
    """The teapot's 32 control nets read straight from the scene file."""
    with open(os.path.join(SCENES, "teapot.toml"), "rb") as f:
        s = tomllib.load(f)["surface"][0]
    verts = np.array(s["vertices"], dtype=float)
    return [verts[np.array(p) - 1].reshape(4, 4, 3) for p in s["patches"]]


def test_teapot_scene_has_the_classic_data():
    nets = teapot_patches()
    assert len(nets) == 32
    allpts = np.concatenate([n.reshape(-1, 3) for n in nets])
    assert np.isclose(allpts[:, 2].max(), 3.15) and np.isclose(allpts[:, 2].min(), 0.0)
    assert np.isclose(allpts[:, 0].min(), -3.0) and np.isclose(allpts[:, 0].max(), 3.525)


def test_swept_triangle_matches_the_rotation_about_x():
    """Seed 002's sweep: the frame that turns z onto the tangent of a path in the yz plane is a
    rotation about x, so the sweep is C(s) + x_l e_x + y_l (0, T_z, -T_y) in closed form."""
    from raytrace.patches import sweep

    tri = curves.nurbs([[-5, 0, 0], [0, 5, 0], [5, 0, 0], [-5, 0, 0]], 1)
    path = lambda s: np.stack([0 * s, np.sin(np.pi * s) - 1, 8 * s], -1)  # noqa: E731
    pieces, err = sweep.sweep(tri, path, 10.0)
    assert err <= 1e-9 * 10
    for _ in range(300):
        u, s = RNG.uniform(0, 1, 2)
        q = tri.point(u)
        ty, tz = math.pi * math.cos(math.pi * s), 8.0
        n = math.hypot(ty, tz)
        ref = np.array([q[0], math.sin(math.pi * s) - 1 + q[1] * tz / n, 8 * s - q[1] * ty / n])
        assert np.max(np.abs(pieces_point(pieces, u, s) - ref)) < 2e-8, (u, s)


def test_tube_points_are_at_the_radius_around_the_curve():
    from raytrace.patches import sweep

    curve = curves.nurbs([[0, 0, 0], [1, 2, 0], [2, -1, 1], [3, 0, 2], [4, 1, 0]], 3)
    r = 0.15
    pieces, err = sweep.tube(curve, r, 5.0)
    assert err <= 1e-9 * 5
    for _ in range(300):
        u, s = RNG.uniform(0, 1, 2)
        p = pieces_point(pieces, u, s)
        c = curve.point(s)
        h = 1e-6
        t = curve.point(min(s + h, 1)) - curve.point(max(s - h, 0))
        t /= np.linalg.norm(t)
        assert abs(np.linalg.norm(p - c) - r) < 1e-8
        assert abs((p - c) @ t) < 1e-6


CUBE_V = [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1],
          [1, 1, 1], [-1, 1, 1]]
CUBE_F = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
PRISM_V = [[4.0, 0.0, -1], [3.309, 0.951, -1], [2.191, 0.588, -1], [2.191, -0.588, -1],
           [3.309, -0.951, -1], [4.0, 0.0, 1], [3.309, 0.951, 1], [2.191, 0.588, 1],
           [2.191, -0.588, 1], [3.309, -0.951, 1]]  # (scenes/catmull_clark.toml's prism)
PRISM_F = [[0, 4, 3, 2, 1], [5, 6, 7, 8, 9], [0, 1, 6, 5], [1, 2, 7, 6], [2, 3, 8, 7],
           [3, 4, 9, 8], [4, 0, 5, 9]]


def test_catmull_clark_regular_patches_end_at_limit_points():
    """Each regular bicubic patch's corners are the limit positions of its quad's vertices
    (the classic limit mask, computed here independently of the conversion)."""
    from raytrace.patches import subdivision as sd

    mesh = sd.QuadMesh(np.array(CUBE_V, dtype=float), [tuple(f) for f in CUBE_F])
    for _ in range(2):
        mesh, _ = sd._step(mesh)
    checked = 0
    for f, face in enumerate(mesh.faces):
        if any(mesh.valence[a] != 4 for a in face):
            continue
        b = sd._bezier_from_grid(mesh.verts[sd._grid(mesh, f)])
        for corner, a in zip((b[0, 0], b[3, 0], b[3, 3], b[0, 3]), face):
            n = 4
            ring = [mesh.verts[x] for (y, x) in mesh.edge_face if y == a]  # noqa: B007
            diag = []
            for (y, _), g in mesh.edge_face.items():
                if y == a:
                    fc = mesh.faces[g]
                    diag.append(mesh.verts[fc[(fc.index(a) + 2) % 4]])
            limit = (n * n * mesh.verts[a] + 4 * sum(ring) + sum(diag)) / (n * (n + 5))
            assert np.linalg.norm(corner - limit) < 1e-14
        checked += 1
    assert checked == 72


def test_catmull_clark_is_g2_between_regular_patches_and_converges_at_evs():
    from raytrace.patches import subdivision as sd

    pieces, err4 = sd.catmull_clark(CUBE_V, CUBE_F, 4)
    _, err6 = sd.catmull_clark(CUBE_V, CUBE_F, 6)
    assert err6 < err4 / 10 and err6 < 1e-6
    regular = pieces[:-24]  # (the last 8 x 3 are the fills at the vertices of valence 3)
    joints = continuity.joints(regular, 2.0)
    assert len(joints) > 400 and all(j.order == "G2" for j in joints)
    # the fills: tangent-continuous with the exact pieces, joined to each other along the
    # edges through the vertex (a crease of at most 0.04 degrees at 4 levels)
    fills = [j for j in continuity.joints(pieces, 2.0) if max(j.a, j.b) >= len(regular)]
    pairs = [(min(j.a, j.b) >= len(regular), j.order) for j in fills]
    assert sorted(pairs) == [(False, "G1")] * 48 + [(True, "G0")] * 24
    assert max(j.angle_degrees for j in fills) < 0.04
    # the limit surface of a cube is symmetric: every piece point mirrored is on it too
    pts = np.concatenate([bezier.patch_point(p.cp, *np.meshgrid(np.linspace(0, 1, 3),
                                                                np.linspace(0, 1, 3))
                                             ).reshape(-1, 3) for p in pieces])
    r = np.linalg.norm(pts, axis=1)
    assert 0.8 < r.min() and r.max() < 1.3


def _cubic(t):
    """The cubic Bernstein basis at t (k,) -> (k, 4), by math.comb."""
    t = np.asarray(t, dtype=float)[:, None]
    i = np.arange(4)
    return np.array([math.comb(3, k) for k in range(4)]) * t ** i * (1 - t) ** (3 - i)


def _quadratic(t):
    """The quadratic Bernstein basis at t (k,) -> (k, 3)."""
    return np.stack([(1 - t) ** 2, 2 * t * (1 - t), t ** 2], axis=1)


def _edge_gaps(pieces, k=7):
    """For k points on each edge of each piece (bilinear pieces raised to cubic), the
    distance to the nearest point of any other piece's edges: the nearest of 17 samples on
    each edge whose box meets the point's edge, then Newton on that cubic."""
    def net(cp):
        x = cp[..., :3] / cp[..., 3:]
        if x.shape[:2] == (2, 2):  # the same bilinear patch, as a bicubic net
            w = np.array([[1, 0], [2 / 3, 1 / 3], [1 / 3, 2 / 3], [0, 1]])
            x = np.einsum("ai,bj,ijk->abk", w, w, x)
        return x
    nets = np.stack([net(p.cp) for p in pieces])
    e = np.concatenate([nets[:, 0], nets[:, 3], nets[:, :, 0], nets[:, :, 3]])  # (M, 4, 3)
    owner = np.tile(np.arange(len(pieces)), 4)
    pts = np.einsum("ki,mij->mkj", _cubic(np.linspace(0, 1, k)), e)
    lo, hi = e.min(axis=1), e.max(axis=1)
    m, q = np.nonzero(np.all(lo[:, None] <= hi[None] + 1e-9, axis=2)
                      & np.all(hi[:, None] >= lo[None] - 1e-9, axis=2)
                      & (owner[:, None] != owner[None]))
    g = np.linspace(0, 1, 17)
    dist = np.linalg.norm(np.einsum("gi,qij->qgj", _cubic(g), e)[q][:, None]
                          - pts[m][:, :, None], axis=3)  # (pairs, k, 17)
    nearest = dist.min(axis=2)
    least = np.full((len(e), k), np.inf)
    np.minimum.at(least, m, nearest)
    pick = np.full((len(e), k), -1)
    pair, sample = np.nonzero(nearest == least[m])
    pick[m[pair], sample] = pair
    assert np.all(pick >= 0)  # (every edge has edges of other pieces around it)
    pair = pick.ravel()
    c, p = e[q[pair]], pts.reshape(-1, 3)
    s = g[np.argmin(dist[pair, np.tile(np.arange(k), len(e))], axis=1)]
    d1 = 3 * np.diff(c, axis=1)
    d2 = 2 * np.diff(d1, axis=1)
    for _ in range(10):
        r = np.einsum("ni,nij->nj", _cubic(s), c) - p
        dp = np.einsum("ni,nij->nj", _quadratic(s), d1)
        ddp = (1 - s)[:, None] * d2[:, 0] + s[:, None] * d2[:, 1]
        hess = np.sum(dp * dp, axis=1) + np.sum(r * ddp, axis=1)
        s = np.clip(s - np.sum(r * dp, axis=1) / np.where(hess > 0, hess, np.inf), 0.0, 1.0)
    return np.linalg.norm(np.einsum("ni,nij->nj", _cubic(s), c) - p, axis=1)


@pytest.mark.parametrize("mesh, levels", [("cube", 0), ("cube", 2), ("prism", 1)])
def test_catmull_clark_pieces_meet_along_every_edge_to_rounding(mesh, levels):
    """Watertight: every point of every piece's edge lies on an edge of another piece, to
    rounding (16 ulp of the largest coordinate), whether the neighbour shares the whole
    edge or is coarser (a T-junction: the finer pieces' edges are halves of its edge). The
    fills at extraordinary vertices (valence 3 and 5 here) included: their edges away from
    the vertex are the exact neighbours', the ones through it are shared with the next fill.
    (The bilinear fills of before left gaps of 2e-3 at 2 levels, 8e-6 at 8.)"""
    from raytrace.patches import subdivision as sd

    verts, faces = (CUBE_V, CUBE_F) if mesh == "cube" else (PRISM_V, PRISM_F)
    pieces, _ = sd.catmull_clark(verts, faces, levels)
    gaps = _edge_gaps(pieces)
    largest = max(np.abs(p.cp[..., :3]).max() for p in pieces)
    assert gaps.max() <= 16 * 2.0 ** -52 * largest, gaps.max()


def test_catmull_clark_builds_meshes_with_coincident_vertices():
    """Coincident vertices make degenerate (collapsed) patches, not invalid input: a cube
    whose top face is collapsed to a point, and a mesh collapsed to one point, build, and
    the fill error (measured by Gauss-Newton on each fill patch, whose normal equations are
    singular where it collapses) stays a finite number (it raised LinAlgError, reported as
    an overflow)."""
    from raytrace.patches import subdivision as sd

    top = np.array(CUBE_V, dtype=float)
    top[4:] = [0.0, 0.0, 1.0]
    for verts in (top, np.zeros((8, 3))):
        pieces, err = sd.catmull_clark(verts, CUBE_F, 2)
        assert pieces and np.isfinite(err)
    assert err == 0.0  # (every point of the collapsed mesh is the same point)


def test_open_mesh_is_refused():
    from raytrace.patches import subdivision as sd

    with pytest.raises(sd.MeshError, match="open"):
        sd.catmull_clark(CUBE_V, CUBE_F[:-1], 2)


def test_continuity_finds_the_same_joints_as_comparing_every_pair_of_edges():
    """joints() finds its candidates through a grid of edge midpoints; here every pair of
    edges is compared at all samples, the definition of a shared edge."""
    from raytrace.patches import subdivision as sd

    pieces, _ = sd.catmull_clark(CUBE_V, CUBE_F, 2)
    t = np.linspace(0.0, 1.0, continuity.SAMPLES)
    sides = {"u=0": (0 * t, t), "u=1": (0 * t + 1, t), "v=0": (t, 0 * t), "v=1": (t, 0 * t + 1)}
    edges, names = [], []
    for i, p in enumerate(pieces):
        for name, (u, v) in sides.items():
            pts = np.array([bezier.patch_point(p.cp, a, b) for a, b in zip(u, v)])
            if np.ptp(pts, axis=0).max() > 2e-9:  # (poles join nothing)
                edges.append(pts)
                names.append((i, name))
    edges = np.array(edges)
    reach = 1e3 * continuity.G0_TOLERANCE * 2.0
    expected = set()
    for x in range(len(edges)):
        forward = np.linalg.norm(edges - edges[x], axis=2).max(axis=1)
        backward = np.linalg.norm(edges[:, ::-1] - edges[x], axis=2).max(axis=1)
        for y in np.flatnonzero((forward <= reach) | (backward <= reach)):
            if y > x and names[x][0] != names[y][0]:
                expected.add(names[x] + names[y])
    found = {(j.a, j.edge_a, j.b, j.edge_b) for j in continuity.joints(pieces, 2.0)}
    assert len(expected) > 100
    assert found == expected


def test_continuity_measured_as_stacks_is_the_same_bits_as_one_pair_at_a_time():
    """joints() measures all pairs of one degree as one numpy stack (raytrace info took 12 s
    on catmull_clark one pair at a time); each measure must be the same bits as measuring the
    pair alone (the printed gaps are rounding noise, 2.2e-16, so any other order of
    operations shows). Rational pieces, flipped edges, G0 to G3 joins (g_joins), a cone's
    apex (samples without a normal) and a net that is not C-contiguous (measured alone)."""
    from raytrace import api
    from raytrace.patches import subdivision as sd

    mesh, _ = sd.catmull_clark(CUBE_V, CUBE_F, 2)
    mesh = mesh[:80]  # (bicubic and bilinear pieces; enough joints, a second)
    scene = api.load_scene(os.path.join(SCENES, "g_joins.toml"))
    joins = [p for s in scene.surfaces for p in getattr(s, "pieces", ())]
    rng = np.random.default_rng(7)
    # (a piece's homogeneous net times a constant is the same surface, through the rational
    # quotients)
    rational = [replace(p, cp=p.cp * rng.uniform(0.5, 2.0)) for p in mesh]
    apex = np.zeros((2, 2, 4))
    apex[..., 3] = 1.0
    apex[1, 0, :3], apex[1, 1, :3] = (1, 0, 0), (0, 1, 0)  # (u = 0 is the apex)
    twin = apex.copy()
    twin[1, 1, :3] = (0, -1, 0)  # (shares the edge v = 0 with the first)
    cone = [replace(mesh[0], cp=c) for c in (apex, twin)]
    odd = np.asfortranarray(mesh[1].cp)  # (not C-contiguous: measured alone)
    loose = [mesh[0], replace(mesh[1], cp=odd)] + mesh[2:]
    t = np.linspace(0.0, 1.0, continuity.SAMPLES)
    for pieces, size, every in ((mesh, 2.0, 5), (joins, 4.0, 1), (rational, 2.0, 5),
                                (cone, 1.0, 1), (loose, 2.0, 5)):
        found = continuity.joints(pieces, size)
        assert found
        for jt in found[::every] + [jt for jt in found if 1 in (jt.a, jt.b)]:
            pa = continuity._edge_points(pieces[jt.a].cp, jt.edge_a, t)
            pb = continuity._edge_points(pieces[jt.b].cp, jt.edge_b, t)
            flip = np.max(np.linalg.norm(pa - pb, axis=1)) > 1e3 * 1e-9 * size
            alone = continuity._measure_one(pieces, continuity._Pair(
                jt.a, jt.edge_a, pa, jt.b, jt.edge_b, bool(flip)), t, size, jt.size_tol)
            assert repr(alone) == repr(jt)  # (repr: every bit of each float; NaN too)
    assert {jt.order for jt in continuity.joints(joins, 4.0)} >= {"G2", "G3"}
