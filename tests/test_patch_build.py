"""The patch build (patches/hull.py, build_kernels.py, pack.py): the flat sub-patches of each
piece tile its [0, 1]^2, each sub-patch's net is the piece over its domain, and every point of
the surface lies inside the hull box of the sub-patch that covers it (what makes the tracer
exact: a box that misses part of its surface is a hole).

The reference is a direct Bernstein sum written here (math.comb), sharing no code with the
de Casteljau splits of the build.
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from raytrace.patches.pack import PatchSurface, Piece, pack


def bernstein_point(cp: np.ndarray, u: float, v: float) -> np.ndarray:
    """The rational patch (m + 1, n + 1, 4) at (u, v), by the textbook double sum."""
    m, n = cp.shape[0] - 1, cp.shape[1] - 1
    acc = np.zeros(4)
    for i in range(m + 1):
        bu = comb(m, i) * u ** i * (1 - u) ** (m - i)
        for j in range(n + 1):
            acc += bu * comb(n, j) * v ** j * (1 - v) ** (n - j) * cp[i, j]
    return acc[:3] / acc[3]


def random_pieces(rng, count: int, wave: float = 0.6, noise: float = 0.05,
                  weights: tuple[float, float] = (0.3, 3.0)) -> list[Piece]:
    """Wavy rational pieces of several degrees (shapes mixed, so several shape groups)."""
    out = []
    for k in range(count):
        m, n = [(3, 3), (2, 3), (1, 4), (3, 3), (5, 2)][k % 5]
        s = np.linspace(0, 1, m + 1)[:, None]
        t = np.linspace(0, 1, n + 1)[None, :]
        pts = np.stack([s + 0 * t, t + 0 * s, wave * np.sin(6 * s + k) * np.cos(5 * t)], -1)
        pts += noise * rng.standard_normal(pts.shape)
        w = rng.uniform(*weights, (m + 1, n + 1))
        cp = np.concatenate([pts * w[..., None], w[..., None]], axis=-1)
        out.append(Piece(cp, patch=k))
    return out


@pytest.fixture(scope="module")
def built():
    rng = np.random.default_rng(12)
    pieces = random_pieces(rng, 12)
    surface = PatchSurface(pieces=pieces, material=np.zeros(5), color=np.zeros(6))
    return pieces, pack([surface], 4.0)


def test_sub_patches_tile_each_piece(built):
    pieces, arr = built
    assert arr.count > len(pieces)  # these pieces bend enough to be split
    assert np.all(np.diff(arr.sub_piece) >= 0)  # pieces in order
    for p in range(len(pieces)):
        dom = arr.sub_dom[arr.sub_piece == p]
        area = np.sum((dom[:, 1] - dom[:, 0]) * (dom[:, 3] - dom[:, 2]))
        assert area == 1.0  # dyadic domains: exact
        # no two domains overlap (they meet only on their borders)
        du = np.minimum(dom[:, None, 1], dom[None, :, 1]) - np.maximum(dom[:, None, 0],
                                                                       dom[None, :, 0])
        dv = np.minimum(dom[:, None, 3], dom[None, :, 3]) - np.maximum(dom[:, None, 2],
                                                                       dom[None, :, 2])
        overlap = (du > 0) & (dv > 0)
        assert np.array_equal(overlap, np.eye(len(dom), dtype=bool))


def test_each_sub_net_is_its_piece_over_its_domain(built):
    pieces, arr = built
    rng = np.random.default_rng(3)
    for g in range(arr.count):
        m, n = arr.sub_deg[g]
        net = arr.sub_cp[arr.sub_start[g]:arr.sub_start[g + 1]].reshape(m + 1, n + 1, 4)
        s0, s1, t0, t1 = arr.sub_dom[g]
        piece = pieces[arr.sub_piece[g]].cp
        for a, b in rng.uniform(0, 1, (2, 2)):
            got = bernstein_point(net, a, b)
            want = bernstein_point(piece, s0 + a * (s1 - s0), t0 + b * (t1 - t0))
            assert np.max(np.abs(got - want)) < 1e-12


def _inside(frame: np.ndarray, x: np.ndarray) -> bool:
    axes = frame[3:12].reshape(3, 3)
    local = axes @ (x - frame[:3])
    return bool(np.all(np.abs(local) <= frame[12:15]))


def test_every_surface_point_is_inside_its_box(built):
    pieces, arr = built
    rng = np.random.default_rng(4)
    for g in range(arr.count):
        s0, s1, t0, t1 = arr.sub_dom[g]
        piece = pieces[arr.sub_piece[g]].cp
        uv = rng.uniform(0, 1, (3, 2))
        uv = np.concatenate([uv, [[0, 0], [1, 0], [0, 1], [1, 1]]])  # corners too
        for a, b in uv:
            x = bernstein_point(piece, s0 + a * (s1 - s0), t0 + b * (t1 - t0))
            assert _inside(arr.box_frame[g], x), (g, a, b)


def test_hull_triangles_are_the_boxes(built):
    _, arr = built
    # each box's 8 vertices, back in world units, are its frame's corners (float32 rounding)
    v = arr.hull_vertices.astype(np.float64) * arr.hull_scale + arr.hull_centre
    for g in range(0, arr.count, 5):
        frame = arr.box_frame[g]
        axes = frame[3:12].reshape(3, 3)
        local = (v[8 * g:8 * g + 8] - frame[:3]) @ axes.T
        assert np.allclose(np.abs(local), frame[12:15], rtol=0, atol=1e-6 * arr.hull_scale)
    assert arr.hull_triangles.shape == (12 * arr.count, 3)
    assert np.all(arr.hull_triangles // 8 == np.repeat(np.arange(arr.count), 12)[:, None])


def test_neighbours_are_the_overlapping_boxes(built):
    """box_nbr lists, for each box, exactly the other boxes whose axis-aligned bounds (grown by
    the re-cast offset) overlap it: here by brute force over all pairs."""
    from raytrace import config

    _, arr = built
    v = arr.hull_vertices.astype(np.float64).reshape(-1, 8, 3)
    frame = arr.box_frame
    axes = frame[:, 3:12].reshape(-1, 3, 3)
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    corners = frame[:, None, :3] + np.einsum("ca,ka,kaj->kcj", signs, frame[:, 12:15], axes)
    grow = 2 * config.PATCH_RECAST_OFFSET * arr.hull_scale
    lo, hi = corners.min(axis=1) - grow, corners.max(axis=1) + grow
    overlap = np.all((lo[:, None] <= hi[None, :]) & (hi[:, None] >= lo[None, :]), axis=-1)
    np.fill_diagonal(overlap, False)
    assert len(v) == arr.count
    for g in range(arr.count):
        got = arr.box_nbr[arr.box_nbr_start[g]:arr.box_nbr_start[g + 1]]
        assert np.array_equal(got, np.flatnonzero(overlap[g])), g


def test_sub_patches_are_flat_or_at_the_depth_limit():
    """Each sub-patch's projected net lies within PATCH_FLATNESS of its diagonal from the
    bilinear patch of its corners (measured here, point by point), unless it was split
    PATCH_MAX_REFINE times (a level halves u, v or both, so a sub-patch of widths 2^-a and
    2^-b was split at most a + b times)."""
    from raytrace import config

    pieces = random_pieces(np.random.default_rng(7), 10, wave=0.3, noise=0.02,
                           weights=(0.8, 1.25))
    arr = pack([PatchSurface(pieces=pieces, material=np.zeros(5), color=np.zeros(6))], 4.0)
    limited = 0
    for g in range(arr.count):
        m, n = arr.sub_deg[g]
        net = arr.sub_cp[arr.sub_start[g]:arr.sub_start[g + 1]].reshape(m + 1, n + 1, 4)
        p = net[..., :3] / net[..., 3:]
        diag = np.linalg.norm(p.reshape(-1, 3).max(axis=0) - p.reshape(-1, 3).min(axis=0))
        worst = 0.0
        for i in range(m + 1):
            for j in range(n + 1):
                s, t = i / m, j / n
                bil = ((1 - s) * (1 - t) * p[0, 0] + s * (1 - t) * p[m, 0]
                       + (1 - s) * t * p[0, n] + s * t * p[m, n])
                worst = max(worst, float(np.linalg.norm(p[i, j] - bil)))
        s0, s1, t0, t1 = arr.sub_dom[g]
        at_limit = -np.log2(s1 - s0) - np.log2(t1 - t0) >= config.PATCH_MAX_REFINE
        assert at_limit or worst <= config.PATCH_FLATNESS * diag * (1 + 1e-12), g
        limited += at_limit
    assert arr.count - limited >= 100  # (enough sub-patches are checked: 149 here)
