"""The patch tracer against independent references: direct surface evaluation, a dense
tessellation traced by a plain numpy intersector, the implicit torus and sphere, exact trims.

Tolerances: hit points within 1e-9 of the scene size of the surface; tessellation agreement
required for every ray outside a band of twice the tessellation's chordal error around
silhouettes (rays whose jittered neighbours disagree in the reference are in the band).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import raytrace
from conftest import SCENES, scene_text
from raytrace.patches import bezier, nurbs
from raytrace.scene.parse import parse_scene_text
from test_patch_families import bernstein_sum, teapot_patches

RNG = np.random.default_rng(7)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def scene(name):
    return raytrace.prepare(os.path.join(SCENES, f"{name}.toml"))


@pytest.fixture(scope="module")
def teapot():
    return scene("teapot"), teapot_patches()


def teapot_point(nets, k, u, v):
    return bernstein_sum(nets[k], np.ones((4, 4)), u, v)


def rays_at_teapot_points(nets, n, lo, hi):
    """(targets, origins, unit directions): rays from random points around the pot to points
    of random patches at (u, v) uniform in [lo, hi]^2."""
    ks = RNG.integers(0, 32, n)
    uv = RNG.uniform(lo, hi, (n, 2))
    targets = np.array([teapot_point(nets, k, u, v) for k, (u, v) in zip(ks, uv)])
    origins = RNG.normal(size=(n, 3)) * 6 + np.array([0, 0, 1.5])
    return targets, origins, unit(targets - origins)


def test_teapot_hits_lie_on_the_surface_and_never_pass_their_target(teapot):
    arrays, nets = teapot
    n = 3000
    targets, origins, d = rays_at_teapot_points(nets, n, 0.0, 1.0)
    dist = np.linalg.norm(targets - origins, axis=1)
    hits = raytrace.intersect(arrays, origins, d, 0.0, dist * 1.01)
    size = 6.5  # the teapot's extent
    assert hits.hit.all(), f"{np.sum(~hits.hit)} rays missed the point they were aimed at"
    assert np.all(hits.t <= dist + 1e-9 * size)
    p = origins + hits.t[:, None] * d
    on = np.array([teapot_point(nets, k, u, v) for k, (u, v) in zip(hits.patch, hits.uv)])
    err = np.linalg.norm(on - p, axis=1)
    assert err.max() < 1e-9 * size, f"worst hit is {err.max():.2e} off the surface"
    assert np.allclose(np.linalg.norm(hits.normal, axis=1), 1.0)


def test_teapot_poles_get_the_limit_normal(teapot):
    arrays, nets = teapot
    # lid knob top: patches 20..23 collapse their u = 0 edge to the point (0, 0, 3.15)
    for u in (0.0, 1e-9, 1e-5):
        targets = np.array([teapot_point(nets, 20 + k % 4, u, v)
                            for k, v in enumerate(np.linspace(0.05, 0.95, 12))])
        origins = targets + np.array([0.3, -0.2, 5.0])
        hits = raytrace.intersect(arrays, origins, unit(targets - origins), 0.0, 10.0)
        assert hits.hit.all()
        assert np.all(np.isfinite(hits.normal)) and np.allclose(
            np.linalg.norm(hits.normal, axis=1), 1.0)
        assert np.all(np.abs(hits.normal[:, 2]) > 0.99), hits.normal  # the knob's top is flat


def tessellate(nets, n):
    """Triangles of an n x n grid on every patch (direct evaluation) and the chordal error."""
    g = np.linspace(0, 1, n + 1)
    tris = []
    err = 0.0
    for net in nets:
        pts = np.array([[bernstein_sum(net, np.ones((4, 4)), u, v) for v in g] for u in g])
        a, b, c, d = pts[:-1, :-1], pts[1:, :-1], pts[:-1, 1:], pts[1:, 1:]
        tris.append(np.stack([a, b, d], axis=-2).reshape(-1, 3, 3))
        tris.append(np.stack([a, d, c], axis=-2).reshape(-1, 3, 3))
        mid = (g[:-1] + g[1:]) / 2
        for u in mid[::3]:
            for v in mid[::3]:
                s = bernstein_sum(net, np.ones((4, 4)), u, v)
                i, j = int(u * n), int(v * n)
                err = max(err, np.linalg.norm(s - 0.25 * (pts[i, j] + pts[i + 1, j]
                                                          + pts[i, j + 1] + pts[i + 1, j + 1])))
    return np.concatenate(tris), err


def numpy_hits(tris, origins, dirs, group=48):
    """Nearest Moller-Trumbore hit of each ray on the triangles (inf on a miss). Runs of
    ``group`` consecutive triangles are culled by their bounding box (slab test, padded), so
    each ray meets only the triangles near it; the hits are those of testing every one."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out = np.full(len(origins), np.inf)
    pad = 1e-9 * np.abs(tris).max()
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_d = 1.0 / dirs
        for g in range(0, len(tris), group):
            lo = tris[g:g + group].min(axis=(0, 1)) - pad
            hi = tris[g:g + group].max(axis=(0, 1)) + pad
            ta, tb = (lo - origins) * inv_d, (hi - origins) * inv_d
            near = np.nanmax(np.minimum(ta, tb), axis=1)
            far = np.nanmin(np.maximum(ta, tb), axis=1)
            rays = np.flatnonzero((near <= far) & (far > 0))
            if not len(rays):
                continue
            o, d = origins[rays, None, :], dirs[rays, None, :]
            sl = slice(g, g + group)
            p = np.cross(d, e2[None, sl])
            det = np.einsum("rtk,tk->rt", p, e1[sl])
            inv = 1.0 / det
            s = o - v0[None, sl]
            u = np.einsum("rtk,rtk->rt", s, p) * inv
            q = np.cross(s, e1[None, sl])
            v = np.einsum("rtk,rtk->rt", d, q) * inv
            t = np.einsum("tk,rtk->rt", e2[sl], q) * inv
            ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
            out[rays] = np.minimum(out[rays], np.where(ok, t, np.inf).min(axis=1))
    return out


def test_teapot_against_a_dense_tessellation(teapot):
    """No missed or invented hit outside the silhouette band, over camera rays."""
    arrays, nets = teapot
    tris, chord = tessellate(nets, 24)
    n = 1500
    cam = np.array([6.5, -9.0, 6.0])
    look = np.array([0.2, 0.0, 1.3])
    fwd = unit(look - cam)
    right = unit(np.cross(fwd, [0, 0, 1.0]))
    up = np.cross(right, fwd)
    a, b = RNG.uniform(-0.3, 0.3, (2, n))
    d = unit(fwd + a[:, None] * right + b[:, None] * up)
    o = np.tile(cam, (n, 1))
    ref = numpy_hits(tris, o, d)
    ours = raytrace.intersect(arrays, o, d, 0.0, 50.0)
    # the band: jitter each ray sideways by 2x the chordal error; disagreement = in band
    band = np.zeros(n, dtype=bool)
    for off in (right, -right, up, -up):
        band |= np.isfinite(numpy_hits(tris, o + 2 * chord * off, d)) != np.isfinite(ref)
    mismatch = (np.isfinite(ref) != ours.hit) & ~band
    assert not mismatch.any(), f"{mismatch.sum()} rays disagree outside the band"
    both = np.isfinite(ref) & ours.hit & ~band
    cos = np.abs(np.einsum("ij,ij->i", ours.normal, d))
    steady = both & (cos > 0.2)
    assert np.all(np.abs(ours.t[steady] - ref[steady]) < 4 * chord / 0.2)
    assert band.sum() < 0.1 * n  # the band is thin


def random_rays_near(n, radius, centre=(0, 0, 0)):
    targets = RNG.uniform(-radius, radius, (n, 3)) + np.asarray(centre)
    origins = unit(RNG.normal(size=(n, 3))) * 4 * radius + np.asarray(centre)
    return origins, unit(targets - origins)


@pytest.mark.parametrize("implicit, nurbs_scene", [
    ("torus", "torus_revolution"),
])
def test_nurbs_torus_agrees_with_the_implicit_torus(implicit, nurbs_scene):
    a = scene(implicit)
    b = scene(nurbs_scene)
    o, d = random_rays_near(4000, 1.5)
    ha = raytrace.intersect(a, o, d, 0.0, 20.0)
    hb = raytrace.intersect(b, o, d, 0.0, 20.0)
    assert np.array_equal(ha.hit, hb.hit), f"{np.sum(ha.hit != hb.hit)} rays disagree"
    both = ha.hit & hb.hit
    assert both.sum() > 1000
    assert np.max(np.abs(ha.t[both] - hb.t[both])) < 1e-9 * 3.0
    # and the outward normals agree (S_u x S_v of the revolved circle points outwards)
    assert np.max(np.abs(np.abs(np.einsum("ij,ij->i", ha.normal[both], hb.normal[both])) - 1)) \
        < 1e-7


def test_nurbs_sphere_agrees_with_the_implicit_sphere():
    text = scene_text('[[surface]]\ntype = "revolution"\nprofile = { type = "arc", center = '
                      '[0, 0, 0], normal = [0, 1, 0], radius = 1.0, start = [0, 0, -1], '
                      'angle = 180 }')
    arrays = raytrace.prepare(parse_scene_text(text))
    implicit = raytrace.prepare(parse_scene_text(scene_text(
        '[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"')))
    o, d = random_rays_near(4000, 1.2)
    hb = raytrace.intersect(arrays, o, d, 0.0, 20.0)
    ha = raytrace.intersect(implicit, o, d, 0.0, 20.0)
    # exact reference: the quadratic's smaller root
    bq = np.einsum("ij,ij->i", o, d)
    disc = bq * bq - (np.einsum("ij,ij->i", o, o) - 1)
    exact_hit = disc > 0
    t_exact = -bq - np.sqrt(np.maximum(disc, 0))
    assert np.array_equal(hb.hit, exact_hit) and np.array_equal(ha.hit, exact_hit)
    assert np.max(np.abs(hb.t[exact_hit] - t_exact[exact_hit])) < 1e-9 * 2
    assert np.max(np.abs(ha.t[exact_hit] - hb.t[exact_hit])) < 1e-9 * 2


def test_pixel_masks_of_nurbs_and_implicit_torus_agree():
    a = raytrace.render(os.path.join(SCENES, "torus.toml"), 96, 72, 1)
    b = raytrace.render(os.path.join(SCENES, "torus_revolution.toml"), 96, 72, 1)
    assert np.array_equal(a["A"] > 0, b["A"] > 0)
    hit = a["A"] > 0
    assert np.max(np.abs(a["Z"][hit] - b["Z"][hit])) < 1e-5  # float32 channel


def test_seams_of_the_nurbs_torus_are_closed():
    b = scene("torus_revolution")
    # rays aimed exactly at the piece boundaries (every 90 degrees around both circles)
    pts = []
    for phi in np.arange(4) * math.pi / 2:
        for theta in np.linspace(0, 2 * math.pi, 24, endpoint=False):
            r = 1 + 0.4 * math.cos(phi)
            pts.append([r * math.cos(theta), r * math.sin(theta), 0.4 * math.sin(phi)])
        for theta in np.arange(4) * math.pi / 2:
            for phi2 in np.linspace(0, 2 * math.pi, 24, endpoint=False):
                r = 1 + 0.4 * math.cos(phi2)
                pts.append([r * math.cos(theta), r * math.sin(theta), 0.4 * math.sin(phi2)])
    targets = np.array(pts)
    normals = np.stack([targets[:, 0], targets[:, 1], targets[:, 2]], axis=1)
    rad = np.hypot(targets[:, 0], targets[:, 1])
    normals[:, 0] -= targets[:, 0] / rad
    normals[:, 1] -= targets[:, 1] / rad
    origins = targets + 2.0 * unit(normals) + 0.3 * unit(RNG.normal(size=targets.shape))
    d = unit(targets - origins)
    hits = raytrace.intersect(b, origins, d, 0.0, 10.0)
    dist = np.linalg.norm(targets - origins, axis=1)
    assert hits.hit.all()
    assert np.all(hits.t <= dist + 1e-9)


def test_trims_cut_exactly():
    arrays = scene("trimmed_nurbs")
    s = arrays.patches
    # the panel's control net, for de Boor evaluation of the points we aim at
    import tomllib
    with open(os.path.join(SCENES, "trimmed_nurbs.toml"), "rb") as f:
        data = tomllib.load(f)["surface"][0]
    cp = bezier.homogeneous(np.array(data["control_points"], dtype=float))
    knots = nurbs.uniform_knots(3, 4)
    assert s is not None

    def aim(uv):
        pts = np.array([nurbs.surface_point(cp, knots, knots, 3, 3, u, v) for u, v in uv])
        o = pts + np.array([0.2, -0.1, 4.0])
        return o, unit(pts - o), np.linalg.norm(pts - o, axis=1)

    cases = []
    for eps, inside in ((1e-6, True), (-1e-6, False)):
        # circular hole: centre (0.3, 0.5), radius 0.2 (outside the hole = on the panel)
        for a in np.linspace(0, 2 * math.pi, 16, endpoint=False):
            r = 0.2 + eps
            cases.append(((0.3 + r * math.cos(a), 0.5 + r * math.sin(a)), inside))
        # outer border line u = 0.95 (inside = on the panel side)
        for v in np.linspace(0.2, 0.8, 8):
            cases.append(((0.95 - eps, v), inside))
        # the triangle hole's edge from (0.6, 0.25) to (0.85, 0.25)
        for u in np.linspace(0.65, 0.8, 5):
            cases.append(((u, 0.25 - eps), inside))
    uv = np.array([c[0] for c in cases])
    want = np.array([c[1] for c in cases])
    o, d, dist = aim(uv)
    hits = raytrace.intersect(arrays, o, d, 0.0, dist + 1.0)
    assert np.array_equal(hits.hit, want), np.flatnonzero(hits.hit != want)
    assert np.max(np.abs(hits.uv[want] - uv[want])) < 1e-9


def test_patch_scene_renders_with_uv_and_patch_channels():
    r = raytrace.render(os.path.join(SCENES, "teapot.toml"), 48, 36, 1)
    for name in ("uv.U", "uv.V", "id.patch", "curv.K", "curv.H", "diag.undecided"):
        assert name in r
    hit = r["A"] > 0
    assert hit.mean() > 0.15
    assert np.all(r["id.patch"][hit] >= 0) and np.all(r["id.patch"][~hit] == -1)
    assert np.all((r["uv.U"][hit] >= 0) & (r["uv.U"][hit] <= 1))
    assert len(np.unique(r["id.patch"][hit])) > 10


def bezier_grid(net, n):
    """Points of a bicubic net on an (n+1) x (n+1) parameter grid, by math.comb Bernstein."""
    g = np.linspace(0, 1, n + 1)
    basis = np.array([[math.comb(3, i) * s ** i * (1 - s) ** (3 - i) for i in range(4)]
                      for s in g])
    return np.einsum("ui,ijk,vj->uvk", basis, net, basis)


def test_teapot_image_against_a_dense_tessellation_per_pixel(teapot):
    """Goal: no missed or invented pixel outside a band of one pixel around silhouettes.

    Reference: Embree (a different code path from the tracer's hull walk) on a 96 x 96
    tessellation per patch (chordal error 2.3e-4, 2% of a pixel's footprint at 640x480).
    A pixel is in the band when any of its 8 neighbours has the other reference coverage.
    Inside the band we measure (and bound) how often the two disagree, in coverage or depth
    (the tessellation's chords can stick out of a saddle-shaped part: one such pixel, where the
    exact rim passes 3e-6 beside the ray, was checked by direct distance minimization).
    """
    from embreex import mesh_construction, rtcore_scene

    from raytrace.tracer import kernels
    arrays, nets = teapot
    width, height = 640, 480
    n = 96
    verts, tris = [], []
    fine = [bezier_grid(net, 2 * n) for net in nets]  # the chordal error at cell centres
    chord = max(np.linalg.norm(f[1::2, 1::2] - 0.25 * (f[:-1:2, :-1:2] + f[2::2, :-1:2]
                                                       + f[:-1:2, 2::2] + f[2::2, 2::2]),
                               axis=-1).max() for f in fine)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    for k, net in enumerate(nets):
        verts.append(bezier_grid(net, n).reshape(-1, 3))
        a, b, c, d = (x + k * (n + 1) ** 2 for x in
                      (idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]))
        tris += [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    emb = rtcore_scene.EmbreeScene(robust=True)
    mesh_construction.TriangleMesh(emb, np.concatenate(verts).astype(np.float32),
                                   np.concatenate(tris).astype(np.int32))
    prepared = raytrace.prepare(os.path.join(SCENES, "teapot.toml"), width, height, 1)
    o = np.empty((width * height, 3))
    d = np.empty((width * height, 3))
    kernels.camera_rays(prepared.camera, width, height, 1, 0, height, o, d)
    out = emb.run(o.astype(np.float32), d.astype(np.float32), output=1)
    ref = (out["primID"] >= 0).reshape(height, width)
    ref_t = out["tfar"].reshape(height, width)
    image = raytrace.render(os.path.join(SCENES, "teapot.toml"), width, height, 1)
    ours = image["id.surface"] >= 0
    # the band: a neighbour differs in coverage, or in depth by more than ~10 pixel
    # footprints (an occluding contour in front of another part of the teapot)
    pad = np.pad(ref, 1, mode="edge")
    pad_t = np.pad(np.where(ref, ref_t, 0.0), 1, mode="edge")
    band = np.zeros_like(ref)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near = pad[1 + dy:1 + dy + height, 1 + dx:1 + dx + width]
            near_t = pad_t[1 + dy:1 + dy + height, 1 + dx:1 + dx + width]
            band |= (near != ref) | (ref & near & (np.abs(near_t - ref_t) > 0.1))
    cos = np.abs(image["N.X"] * d[:, 0].reshape(height, width)
                 + image["N.Y"] * d[:, 1].reshape(height, width)
                 + image["N.Z"] * d[:, 2].reshape(height, width))
    tol = 4 * chord / np.maximum(cos, 0.05) + 1e-5  # float32 Embree and Z: 1e-6 relative
    wrong = (ours != ref) | (ours & ref & (np.abs(image["Z"] - ref_t) > tol))
    outside = wrong & ~band
    assert not outside.any(), f"{outside.sum()} pixels disagree outside the one-pixel band"
    inside = wrong & band
    print(f"teapot {width}x{height}: chordal error {chord:.1e}, {ref.sum()} covered pixels, "
          f"band {band.sum()}, disagreeing inside the band {inside.sum()} "
          f"({inside.sum() / band.sum():.2%})")
    assert inside.sum() <= 0.02 * band.sum()


# -- cells past a sub-patch's edge (the degree-11 x 9 Coons crash) ------------------------------

def _blossom_reparam(points, t0, t1):
    """Bezier points of the curve `points` on [t0, t1], exactly (Fractions): the k-th is the
    blossom at (t0 x (deg - k), t1 x k)."""
    deg = len(points) - 1
    out = []
    for k in range(deg + 1):
        level = [list(p) for p in points]
        for x in [t0] * (deg - k) + [t1] * k:
            level = [[(1 - x) * a + x * b for a, b in zip(level[i], level[i + 1])]
                     for i in range(len(level) - 1)]
        out.append(level[0])
    return out


@pytest.mark.parametrize("a0, a1", [(-0.0662, 0.0009), (-0.05, -0.003), (-0.03, 0.0),
                                    (-1.0 / 17, 1.0), (0.2, 0.4), (0.999, 1.0625)])
def test_cell_extraction_past_the_edge_matches_exact_reparameterization(a0, a1):
    """A cell that Krawczyk shrinks into a sub-patch's widened margin can lie mostly before 0;
    extracting it as [0, a1] then a0 / a1 extrapolated by |a0 / a1| per de Casteljau step
    (rounding times ~1e16 at degree 11, garbage nets) and divided by zero at a1 = 0."""
    from fractions import Fraction

    from raytrace.tracer.patch_cells import extract_cell
    from raytrace.tracer.patch_eval import _MAXD
    rng = np.random.default_rng(11)
    m, n = 11, 9
    net = np.concatenate([rng.uniform(-2.4, 2.4, ((m + 1) * (n + 1), 3)),
                          np.ones(((m + 1) * (n + 1), 1))], axis=1)
    b0, b1 = 0.31, 0.36
    cell = np.zeros((3, _MAXD, _MAXD, 4))
    got = extract_cell(net, 0, m, n, a0, a1, b0, b1, cell)[:(m + 1) * (n + 1), :3]
    grid = [[[Fraction(x) for x in net[i * (n + 1) + j, :3]] for j in range(n + 1)]
            for i in range(m + 1)]
    fa0, fa1, fb0, fb1 = (Fraction(x) for x in (a0, a1, b0, b1))
    cols = [_blossom_reparam([grid[i][j] for i in range(m + 1)], fa0, fa1) for j in range(n + 1)]
    rows = [_blossom_reparam([cols[j][i] for j in range(n + 1)], fb0, fb1) for i in range(m + 1)]
    exact = np.array([[float(x) for x in rows[i][j]] for i in range(m + 1) for j in range(n + 1)])
    worst = np.abs(got - exact).max()
    assert worst <= 64 * 2.0 ** -52 * 2.4 * 3, f"extraction off by {worst:.1e}"


def _coons_case(degree_u, degree_v, amplitude):
    """A linear Coons patch of wavy Bezier boundaries (z waves of the given amplitude): the
    curves helper's crash scene at (11, 9, 2.4); its boundary curves, and the scene text."""
    def curve(deg, along_x, fixed, wobble, phase):
        pts = []
        for i in range(deg + 1):
            s = -2 + 4 * i / deg
            z = 0.0 if i in (0, deg) else amplitude * (1 if (i + phase) % 2 else -1)
            p = [s, fixed] if along_x else [fixed, s]
            if wobble and 0 < i < deg:
                p[1 if along_x else 0] += 0.3 * (1 if i % 2 else -1)
            pts.append([float(f"{x:g}") for x in (p[0], p[1], z)])  # (as the scene file)
        return pts
    u0, u1 = curve(degree_u, True, -2, True, 0), curve(degree_u, True, 2, False, 1)
    v0, v1 = curve(degree_v, False, -2, False, 0), curve(degree_v, False, 2, True, 1)
    text = "[[surface]]\ntype = \"coons\"\n" + "".join(
        f"{k} = {{ type = \"bezier\", points = {c} }}\n"
        for k, c in (("u0", u0), ("u1", u1), ("v0", v0), ("v1", v1)))
    return (np.array(u0), np.array(u1), np.array(v0), np.array(v1)), text


def _bezier_point(points, t):
    deg = len(points) - 1
    return sum(math.comb(deg, i) * t ** i * (1 - t) ** (deg - i) * points[i]
               for i in range(deg + 1))


def _coons_point(curves, u, v):
    """The linear Coons formula itself, from the boundary curves (the reference)."""
    c0, c1, d0, d1 = curves
    corners = ((1 - u) * (1 - v) * c0[0] + u * (1 - v) * c0[-1] + (1 - u) * v * c1[0]
               + u * v * c1[-1])
    return ((1 - v) * _bezier_point(c0, u) + v * _bezier_point(c1, u)
            + (1 - u) * _bezier_point(d0, v) + u * _bezier_point(d1, v) - corners)


# the ray that crashed the render (SystemError from walk_rays: a ZeroDivisionError in the cell
# search of a garbage cell), camera ray 3667 of the crash scene at 320 x 240, 4 samples
_CRASH_RAY = ([4.4, -6.4, 4.6], [-0.5192912058869111, 0.6920734177145224, -0.5013691534004243])


@pytest.mark.parametrize("degrees, amplitude", [((11, 9), 2.4), ((11, 9), 4.0), ((8, 7), 2.4),
                                                ((5, 4), 4.0)])
def test_wavy_high_degree_coons_patches_trace(degrees, amplitude):
    """Rays from the crash scene's camera aimed at points of the patch, and shadow rays from
    their hits to its light, on wavy Coons patches of high degree: every query finishes, every
    aimed ray hits at or before its target, every hit lies on the Coons surface, none is
    undecided."""
    curves, text = _coons_case(*degrees, amplitude)
    camera = (f"position = {_CRASH_RAY[0]}\nlook_at = [0.0, 0.0, -0.1]\nup = [0.0, 0.0, 1.0]\n"
              "fov = 38.0")
    lights = ('[[light]]\ntype = "point"\nposition = [4.0, -6.0, 8.0]\n\n'
              '[[light]]\ntype = "point"\nposition = [-6.0, -2.0, 3.0]\nintensity = 0.4')
    image = "width = 320\nheight = 240\nsamples = 4"  # (the crash scene's)
    arrays = raytrace.prepare(parse_scene_text(scene_text(text, camera, image, lights)))
    rng = np.random.default_rng(sum(degrees) + int(amplitude * 10))
    size = 4.0 + 2 * amplitude
    uv = rng.uniform(0, 1, (60, 2))
    targets = np.array([_coons_point(curves, u, v) for u, v in uv])
    eye = np.array(_CRASH_RAY[0])
    d = unit(targets - eye)
    dist = np.linalg.norm(targets - eye, axis=1)
    d = np.concatenate([d, [_CRASH_RAY[1]]])
    dist = np.concatenate([dist, [np.inf]])
    o = np.broadcast_to(eye, d.shape)
    hits = raytrace.intersect(arrays, o, d, 0.0, np.minimum(dist * 1.01, 1e3))
    assert hits.hit[:-1].all() and (hits.undecided == 0).all()
    if (degrees, amplitude) == ((11, 9), 2.4):  # (an exception in a walk thread can also be
        assert hits.hit[-1] and abs(hits.t[-1] - 9.1737090328742) < 1e-9 * size  # lost)
    assert np.all(hits.t[:-1] <= dist[:-1] + 1e-9 * size)
    p = o + hits.t[:, None] * d
    on = np.array([_coons_point(curves, u, v) for u, v in hits.uv[hits.hit]])
    err = np.linalg.norm(on - p[hits.hit], axis=1).max()
    assert err < 1e-9 * size, f"a hit lies {err:.1e} off the Coons surface"
    # shadow rays: from each hit towards a light (the closest-hit query, from the surface)
    light = np.array([4.0, -6.0, 8.0])
    s = p[hits.hit]
    sd = unit(light - s)
    shadow = raytrace.intersect(arrays, s, sd, 1e-7 * size, np.linalg.norm(light - s, axis=1))
    assert (shadow.undecided == 0).all()
    if shadow.hit.any():
        q = s[shadow.hit] + shadow.t[shadow.hit, None] * sd[shadow.hit]
        on = np.array([_coons_point(curves, u, v) for u, v in shadow.uv[shadow.hit]])
        assert np.linalg.norm(on - q, axis=1).max() < 1e-9 * size


def test_a_ray_whose_walk_raises_is_reported_not_a_silent_miss():
    """An exception inside the parallel walk (a prange chunk) used to vanish: the query
    returned and the ray came back a miss. A sub-patch's root net with a zero weight makes
    its search divide by zero; every ray reaching it must make the query raise, naming the
    ray and the exception, in a batch (many chunks on both threads) as alone."""
    from raytrace.tracer.patch_walk import PatchTracer, PatchWalkError

    arrays, nets = scene("teapot"), teapot_patches()
    tracer = PatchTracer(arrays.patches)
    n = 400
    _, origins, d = rays_at_teapot_points(nets, n, 0.1, 0.9)
    lo, hi = np.zeros(n), np.full(n, 50.0)
    good = tracer.query(origins, d, lo, hi)
    assert (good.sub >= 0).all()
    victim = int(good.sub[n // 2])  # a sub-patch that some rays of the batch search
    pg = tracer.pgeo
    wide = pg.sub_wide.copy()
    start = pg.sub_start[victim]
    count = (pg.sub_deg[victim, 0] + 1) * (pg.sub_deg[victim, 1] + 1)
    wide[start:start + count, 3] = 0.0
    tracer.pgeo = pg._replace(sub_wide=wide)
    for rays in (np.arange(n), np.array([n // 2])):
        for _ in range(2):  # (and again: the first failure leaves nothing behind)
            with pytest.raises(PatchWalkError, match="ZeroDivisionError") as caught:
                tracer.query(origins[rays], d[rays], lo[rays], hi[rays])
            assert "origin" in str(caught.value)
    # shadow rays stop at their first hit, which may come before the broken sub-patch: break
    # every sub-patch's root net, so each ray's first search raises
    wide[:, 3] = 0.0
    for rays in (np.arange(n), np.array([n // 2])):
        with pytest.raises(PatchWalkError, match="ZeroDivisionError"):
            tracer.query(origins[rays], d[rays], lo[rays], hi[rays], any_hit=True)


def test_the_hull_scene_is_kept_for_the_same_mesh_and_rebuilt_for_any_change():
    """embree.kept_triangles: a render of the same mesh reuses the last Embree scene; equal
    bytes in new arrays are the same mesh, and one changed vertex or index is not."""
    from raytrace.tracer import embree

    rng = np.random.default_rng(12)
    vertices = rng.random((8, 3)).astype(np.float32)
    triangles = np.array([[0, 1, 2], [2, 3, 0], [4, 5, 6], [6, 7, 4]], dtype=np.int32)
    first = embree.kept_triangles(vertices, triangles)
    assert embree.kept_triangles(vertices.copy(), triangles.copy()) is first
    moved = vertices.copy()
    moved[5, 1] = np.nextafter(moved[5, 1], np.float32(2.0))  # one ulp
    second = embree.kept_triangles(moved, triangles)
    assert second is not first
    assert np.array_equal(second._vertices[:-1], moved)
    flipped = triangles[:, ::-1].copy()
    third = embree.kept_triangles(moved, flipped)
    assert third is not second
    assert np.array_equal(third._triangles, flipped)
    assert embree.kept_triangles(moved, flipped) is third


def test_a_replaced_hull_scene_is_freed_and_a_tracer_holding_it_still_hits_its_own_mesh(teapot):
    """The kept scene is one mesh's: rendering another mesh replaces it, the replaced scene
    lives exactly as long as a tracer still holds it (no leak, no use after free), and that
    tracer goes on meeting its own mesh, not the newer one (no stale scene)."""
    import gc
    import weakref

    from raytrace.tracer import embree
    from raytrace.tracer.patch_walk import PatchTracer

    arrays, _ = teapot
    other = scene("bezier_closed")
    rng = np.random.default_rng(5)
    o = np.tile([[0.3, -6.0, 0.8]], (400, 1)) + rng.normal(0.0, 0.01, (400, 3))
    d = unit(np.stack([rng.uniform(-0.2, 0.2, 400), np.ones(400),
                       rng.uniform(-0.15, 0.05, 400)], axis=1))
    lo, hi = np.zeros(400), np.full(400, np.inf)
    teapot_tracer = PatchTracer(arrays.patches)
    before = teapot_tracer.query(o, d, lo, hi)
    assert (before.sub >= 0).sum() > 100  # (the rays are aimed at the pot)
    held = weakref.ref(teapot_tracer.embree)
    other_tracer = PatchTracer(other.patches)
    assert other_tracer.embree is not teapot_tracer.embree
    after = teapot_tracer.query(o, d, lo, hi)
    assert np.array_equal(after.t, before.t) and np.array_equal(after.sub, before.sub)
    gc.collect()
    assert held() is not None  # (the teapot's tracer still holds it)
    del teapot_tracer
    gc.collect()
    assert held() is None  # (replaced and no longer held: freed)
    freed = weakref.ref(other_tracer.embree)
    del other_tracer
    embree.kept_triangles(np.zeros((3, 3), dtype=np.float32), np.array([[0, 1, 2]]))
    gc.collect()
    assert freed() is None


def _paraboloid_arrays(saddle: bool = False):
    """z = x^2 + y^2 (or the saddle z = x^2 - y^2) over [-1, 1]^2 as one bicubic patch (exact:
    degree 2 elevated)."""
    c = [1.0, -1.0 / 3.0, -1.0 / 3.0, 1.0]  # (2u - 1)^2 in the cubic Bernstein basis
    sy = -1.0 if saddle else 1.0
    rows = [[[-1 + 2 * i / 3, -1 + 2 * j / 3, c[i] + sy * c[j]] for j in range(4)]
            for i in range(4)]
    text = f'[[surface]]\ntype = "bezier"\ncontrol_points = {rows}\n'
    return raytrace.prepare(parse_scene_text(scene_text(text)))


def _paraboloid_crossings(o, d, saddle: bool = False):
    """Closed form: the two roots t (nan where none) of o + t d on z = x^2 + y^2 (or
    x^2 - y^2), and the discriminant."""
    sy = -1.0 if saddle else 1.0
    a = d[:, 0] ** 2 + sy * d[:, 1] ** 2
    b = 2 * (o[:, 0] * d[:, 0] + sy * o[:, 1] * d[:, 1]) - d[:, 2]
    c = o[:, 0] ** 2 + sy * o[:, 1] ** 2 - o[:, 2]
    disc = b * b - 4 * a * c
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    with np.errstate(divide="ignore", invalid="ignore"):
        # (the form without cancellation; a = 0 leaves the one root -c / b)
        q = -0.5 * (b + np.copysign(root, b))
        roots = (q / a, c / q)
    return roots, disc


def _paraboloid_blocked(o, d, tmax, saddle: bool = False):
    """Closed form: whether o + t d meets z = x^2 + y^2 (or x^2 - y^2) with |x|, |y| <= 1 at t
    in (0, tmax), and whether that is clear (no root, domain edge or double root close by)."""
    roots, disc = _paraboloid_crossings(o, d, saddle)
    blocked, clear = np.zeros(len(o), bool), np.abs(disc) > 1e-12
    for t in roots:
        x, y = o[:, 0] + t * d[:, 0], o[:, 1] + t * d[:, 1]
        inside = (np.abs(x) <= 1) & (np.abs(y) <= 1)
        clear &= np.isnan(t) | ((np.abs(t) > 1e-9) & (np.abs(t - tmax) > 1e-9) & (
            np.abs(np.maximum(np.abs(x), np.abs(y)) - 1) > 1e-9))
        blocked |= inside & (t > 0) & (t < tmax)
    return blocked, clear


@pytest.mark.parametrize("side", ["convex", "concave", "saddle"])
def test_shadow_rays_skip_their_own_sub_patch_only_where_it_is_proved_behind_them(side):
    """A shadow ray told which sub-patch it leaves skips that sub-patch's search where
    patch_cells.clear_ahead proves the ray never meets it (a plane, or a cone around the ray,
    between them). On the paraboloid z = x^2 + y^2, rays leave random points at angles down to
    1e-6 radians: below the bowl (convex towards the ray) the proof must hold for most of
    them; inside it (concave), and on the saddle z = x^2 - y^2, for the steeper rays (the
    cone), and never for a ray that meets the sub-patch's (widened) square, by the closed
    form; rays crossing the bowl's far side must be blocked. Every side: blocked exactly where
    the closed form says so, with the hint as without it."""
    from raytrace.tracer import patch_cells as pc
    from raytrace.tracer.patch_walk import PatchTracer

    saddle = side == "saddle"
    arrays = _paraboloid_arrays(saddle)
    tracer = PatchTracer(arrays.patches)
    rng = np.random.default_rng({"convex": 31, "concave": 32, "saddle": 33}[side])
    n = 3000
    xy = rng.uniform(-0.97, 0.97, (n, 2))
    sign = -1.0 if side == "convex" else 1.0  # the side the rays leave: below, or inside
    eye = np.column_stack([xy, np.full(n, 5.0 * sign)])
    down = np.tile([0.0, 0.0, -sign], (n, 1))
    first = tracer.query(eye, down, np.zeros(n), np.full(n, 20.0))
    assert (first.sub >= 0).all()
    p = eye + first.t[:, None] * down
    sy = -1.0 if saddle else 1.0
    normal = unit(np.column_stack([-2 * p[:, 0], -2 * sy * p[:, 1], np.ones(n)])) * sign
    o = p + arrays.shadow_offset * normal
    tangent = unit(np.cross(normal, rng.normal(size=(n, 3))))
    cos = np.exp(rng.uniform(np.log(1e-6), 0.0, n))  # n . d, down to grazing
    d = unit(cos[:, None] * normal + np.sqrt(1 - cos ** 2)[:, None] * tangent)
    tmax = np.full(n, 10.0)
    ab = np.column_stack([first.a, first.b])
    basis, out = np.zeros((6, 32)), np.zeros((6, 4))
    proved = np.array([pc.clear_ahead(tracer.pgeo, first.sub[i], ab[i, 0], ab[i, 1], *o[i],
                                      *d[i], basis, out) for i in range(n)])
    with_hint = tracer.query(o, d, np.zeros(n), tmax, any_hit=True, start_sub=first.sub,
                             start_ab=ab).sub >= 0
    without = tracer.query(o, d, np.zeros(n), tmax, any_hit=True).sub >= 0
    blocked, clear = _paraboloid_blocked(o, d, tmax, saddle)
    assert clear.mean() > 0.9
    assert np.array_equal(with_hint, without)
    assert np.array_equal(with_hint[clear], blocked[clear])
    # the square each ray's sub-patch covers in (x, y) (x and y are linear in the parameters,
    # so its control points span it), widened by a sixteenth each side as the search is
    pg = tracer.pgeo
    roots, _ = _paraboloid_crossings(o, d, saddle)
    for i in np.flatnonzero(proved):
        s = first.sub[i]
        net = pg.sub_cp[pg.sub_start[s]:pg.sub_start[s] + 16]
        x, y = net[:, 0] / net[:, 3], net[:, 1] / net[:, 3]
        wx, wy = (x.max() - x.min()) / 16, (y.max() - y.min()) / 16
        for t in (roots[0][i], roots[1][i]):
            px, py = o[i, 0] + t * d[i, 0], o[i, 1] + t * d[i, 1]
            assert not (t > 0 and x.min() - wx <= px <= x.max() + wx
                        and y.min() - wy <= py <= y.max() + wy), (i, t)
    if side == "convex":
        assert proved.mean() > 0.9 and not blocked.any()
    else:
        assert proved.mean() > 0.1  # (the steeper rays: none before the cone)
    if side == "concave":
        assert blocked.sum() > 100
