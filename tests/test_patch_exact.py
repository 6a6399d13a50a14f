"""No holes: the patch tracer against surfaces whose hits are known in closed form.

The exact NURBS unit sphere (9 x 5 rational net, two collapsed edges: the poles) in random
orientations, and a cone of revolution (apex: a collapsed edge) and a cylinder, traced by
100,000 seeded rays each, aimed at the hard places: within 1e-7..1e-2 of a pole or the
apex, grazing (0.001 to 10 degrees from tangent), shallow lens-shaped chords, and anywhere.
References are the quadratic formula of the quadric, evaluated in numpy, and where that and
the tracer disagree, the same roots in 256-bit ball arithmetic (python-flint; no code shared
with the tracer). Claims: no ray that crosses the surface misses it, none that misses it hits, and
|t - t_true| < 1e-9 of the size, for every ray outside the band; the band (rays the certified
cell search decided as passing within config.PATCH_BAND of the surface) is counted and printed,
and no cell is left undecided.
"""

from __future__ import annotations

import numpy as np
import pytest
from flint import arb, ctx

import raytrace
from conftest import scene_text
from raytrace.scene.parse import parse_scene_text

W = 0.7071067811865476
RING = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
RING_W = [1, W, 1, W, 1, W, 1, W, 1]


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def nurbs_sphere(rot):
    rows = [[(rot @ np.array(p, dtype=float)).tolist() for p in
             ([0, 0, -1], [x, y, -1], [x, y, 0], [x, y, 1], [0, 0, 1])] for x, y in RING]
    weights = [[a * b for b in (1, W, 1, W, 1)] for a in RING_W]
    return raytrace.prepare(parse_scene_text(scene_text(
        '[[surface]]\ntype = "nurbs"\ndegree = [2, 2]\n'
        'knots_u = [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]\n'
        f'knots_v = [0, 0, 0, 0.5, 0.5, 1, 1, 1]\ncontrol_points = {rows}\n'
        f'weights = {weights}\n')))


def revolved(profile):
    return raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "revolution"\nprofile = {profile}\n')))


def sphere_exact(o, d):
    b = np.einsum("ij,ij->i", o, d)
    disc = b * b - (np.einsum("ij,ij->i", o, o) - 1)
    return disc > 0, -b - np.sqrt(np.maximum(disc, 0))


def cone_exact(o, d):
    """First crossing of the cone x^2 + y^2 = (1 - z)^2 with 0 <= z <= 1 (apex (0, 0, 1))."""
    a = d[:, 0] ** 2 + d[:, 1] ** 2 - d[:, 2] ** 2
    b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1] + (1 - o[:, 2]) * d[:, 2]
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - (1 - o[:, 2]) ** 2
    return _first_in_slab(o, d, a, b, c, 0.0, 1.0)


def cylinder_exact(o, d):
    """First crossing of x^2 + y^2 = 1 with 0 <= z <= 2."""
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - 1
    return _first_in_slab(o, d, a, b, c, 0.0, 2.0)


def _first_in_slab(o, d, a, b, c, z0, z1):
    disc = b * b - a * c
    ok = (disc > 0) & (a != 0)
    s = np.sqrt(np.maximum(disc, 0))
    # the smaller root without cancellation, the other from the product of the roots
    q = -(b + np.copysign(s, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = q / np.where(ok, a, 1), c / np.where(q != 0, q, 1)
    t = np.full(len(o), np.inf)
    for r in (np.maximum(r1, r2), np.minimum(r1, r2)):  # the nearer one wins if valid
        z = o[:, 2] + r * d[:, 2]
        good = ok & (r > 0) & (z >= z0) & (z <= z1)
        t = np.where(good, r, t)
    return np.isfinite(t), t


def arb_first_root(o, d, kind):
    """The first crossing of one ray in 256-bit ball arithmetic (python-flint): the
    reference wherever the double-precision formula is in doubt (grazing rays near an apex
    lose most of its digits to cancellation)."""
    old, ctx.prec = ctx.prec, 256
    try:
        ox, oy, oz = (arb(float(x)) for x in o)
        dx, dy, dz = (arb(float(x)) for x in d)
        if kind == "sphere":
            a, b, c = dx * dx + dy * dy + dz * dz, ox * dx + oy * dy + oz * dz, \
                ox * ox + oy * oy + oz * oz - 1
            zr = None
        elif kind == "cone":
            a = dx * dx + dy * dy - dz * dz
            b = ox * dx + oy * dy + (1 - oz) * dz
            c = ox * ox + oy * oy - (1 - oz) ** 2
            zr = (0, 1)
        else:
            a, b, c = dx * dx + dy * dy, ox * dx + oy * dy, ox * ox + oy * oy - 1
            zr = (0, 2)
        disc = b * b - a * c
        if not disc > 0:
            return np.inf
        roots = sorted(float(r.mid()) for r in ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a))
        for r in roots:
            z = float(o[2]) + r * float(d[2])
            if r > 0 and (zr is None or zr[0] <= z <= zr[1]):
                return r
        return np.inf
    finally:
        ctx.prec = old


def rays_at(rng, points, normals, n):
    """Rays through the given surface points: a third at random incidence, a third grazing
    (0.001 to 10 degrees from the tangent plane), a third in shallow chords (entering at
    0.5 to 5 degrees: a lens-shaped chord of depth 1e-4..4e-3)."""
    k = len(points)
    d = unit(rng.normal(size=(k, 3)))
    d = np.where((np.einsum("ij,ij->i", d, normals) > 0)[:, None], -d, d)
    tangent = unit(np.cross(normals, unit(rng.normal(size=(k, 3)))))
    kind = rng.integers(0, 3, k)
    angle = np.radians(np.where(kind == 1, 10 ** rng.uniform(-3, 1, k),
                                rng.uniform(0.5, 5.0, k)))
    skim = np.cos(angle)[:, None] * tangent - np.sin(angle)[:, None] * normals
    d = np.where((kind > 0)[:, None], skim, d)
    o = points - rng.uniform(0.5, 4.0, k)[:, None] * d
    return o, d


def check(arrays, o, d, exact, size, label, kind):
    hit, t = exact(o, d)
    h = raytrace.intersect(arrays, o, d, 0.0, 50.0)
    # where the tracer and the double-precision formula disagree, the exact root decides
    doubt = (h.hit != hit) | (hit & h.hit & (np.abs(h.t - t) >= 1e-10 * size))
    for i in np.flatnonzero(doubt):
        t[i] = arb_first_root(o[i], d[i], kind)
        hit[i] = np.isfinite(t[i])
    band = h.in_band
    wrong_cover = (h.hit != hit) & ~band
    wrong_t = hit & h.hit & ~band & (np.abs(h.t - t) >= 1e-9 * size)
    print(f"{label}: {len(o)} rays, {hit.sum()} crossing, {doubt.sum()} judged by the exact "
          f"root; in the band {band.sum()} "
          f"({100 * band.mean():.3f}%), worst |dt| outside it "
          f"{np.max(np.abs(np.where(hit & h.hit & ~band, h.t - t, 0))):.2e}")
    assert not np.any(h.undecided), "a cell was left undecided"
    assert not wrong_cover.any(), (
        f"{wrong_cover.sum()} rays hit/miss wrongly, e.g. o={o[wrong_cover][0].tolist()} "
        f"d={d[wrong_cover][0].tolist()}")
    assert not wrong_t.any(), (
        f"{wrong_t.sum()} rays at a wrong t, e.g. o={o[wrong_t][0].tolist()} "
        f"d={d[wrong_t][0].tolist()} t={h.t[wrong_t][0]} true {t[wrong_t][0]}")
    # in the band the ray passes within PATCH_BAND of the surface: measured, every band ray
    # here crosses the surface and its t is still within a few 1e-9 of the size
    crossing_band = band & hit
    assert np.all(h.hit[band])
    assert np.all(np.abs(h.t[crossing_band] - t[crossing_band]) < 1e-8 * size)
    return band.mean()


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_nurbs_sphere_in_random_orientation_has_no_holes(seed):
    rng = np.random.default_rng(seed)
    rot = rotation(rng)
    arrays = nurbs_sphere(rot)
    n = 25_000  # x 4 orientations
    pole = rng.choice([-1.0, 1.0], n // 2)
    eps = 10 ** rng.uniform(-7, -2, n // 2)
    phi = rng.uniform(0, 2 * np.pi, n // 2)
    near_pole = np.stack([eps * np.cos(phi), eps * np.sin(phi), pole * np.sqrt(1 - eps ** 2)], 1)
    anywhere = unit(rng.normal(size=(n - n // 2, 3)))
    p = np.concatenate([near_pole @ rot.T, anywhere])
    o, d = rays_at(rng, p, p, n)
    # and near misses: tangent rays passing 1e-9..1e-3 outside the sphere
    k = n // 10
    q = unit(rng.normal(size=(k, 3)))
    along = unit(np.cross(q, unit(rng.normal(size=(k, 3)))))
    o[:k] = q * (1 + 10 ** rng.uniform(-9, -3, k))[:, None] - 2.0 * along
    d[:k] = along
    band = check(arrays, o, d, sphere_exact, 2.0, f"NURBS sphere, seed {seed}", "sphere")
    # the band is where a ray both skims the surface and passes a pole: half of these rays
    # are aimed within 1e-2 of a pole, two thirds of them at 0.001-10 degrees
    assert band < 0.08


def test_the_issue_rays_enter_at_the_first_crossing():
    arrays = nurbs_sphere(np.eye(3))
    o = np.array([[1.7928726080194115, 1.133671381701936, 3.1213202061417222],
                  [-1.4489087044099918, -2.305337618712974, -1.607508329692806]])
    d = np.array([[-0.5977424446385613, -0.3777617898590546, -0.7071067811865476],
                  [0.6510798255079718, 0.48502794634335317, 0.5838175674664633]])
    h = raytrace.intersect(arrays, o, d, 0.0, 20.0)
    assert np.allclose(h.t, [3.0, 2.95528982], atol=1e-8), h.t


def test_cone_of_revolution_has_no_hole_at_its_apex():
    rng = np.random.default_rng(3)
    arrays = revolved('{ type = "line", points = [[0, 0, 1], [1, 0, 0]] }')
    n = 100_000
    k = n // 2
    eps = 10 ** rng.uniform(-6, -2, k)  # height below the apex
    phi = rng.uniform(0, 2 * np.pi, n)
    z = np.concatenate([1 - eps, rng.uniform(0.02, 0.98, n - k)])
    r = 1 - z
    p = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
    normal = unit(np.stack([np.cos(phi), np.sin(phi), np.ones(n)], 1))
    o, d = rays_at(rng, p, normal, n)
    assert check(arrays, o, d, cone_exact, 2.0, "cone of revolution", "cone") < 0.08


def test_cylinder_of_revolution_has_no_holes():
    rng = np.random.default_rng(4)
    arrays = revolved('{ type = "line", points = [[1, 0, 0], [1, 0, 2]] }')
    n = 100_000
    phi = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0.01, 1.99, n)
    p = np.stack([np.cos(phi), np.sin(phi), z], 1)
    normal = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], 1)
    o, d = rays_at(rng, p, normal, n)
    assert check(arrays, o, d, cylinder_exact, 2.0, "cylinder of revolution", "cylinder") < 0.002


@pytest.mark.parametrize("seed", range(6))
def test_rays_aimed_at_random_rational_patches_reach_their_target(seed):
    """Random rational Bezier patches (degrees 1-4 each way, weights 0.3..3.3, bent nets) and
    rays from anywhere near them, many starting inside a hull box, aimed at a surface point
    computed independently (test_patch_families.bernstein_sum): each ray must hit at or
    before its target, and no cell may be left undecided."""
    from test_patch_families import bernstein_sum

    rng = np.random.default_rng(100 + seed)
    for _ in range(2):
        m, n = (int(k) for k in rng.integers(1, 5, 2))
        net = np.array([[[i / m, j / n, 0.0] for j in range(n + 1)] for i in range(m + 1)])
        net += rng.normal(scale=0.35, size=net.shape)
        weights = np.exp(rng.uniform(-1.2, 1.2, (m + 1, n + 1)))
        arrays = raytrace.prepare(parse_scene_text(scene_text(
            f'[[surface]]\ntype = "bezier"\ncontrol_points = {net.tolist()}\n'
            f'weights = {weights.tolist()}\n')))
        k = 1500
        uv = rng.uniform(0, 1, (k, 2))
        target = np.array([bernstein_sum(net, weights, u, v) for u, v in uv])
        o = target + rng.normal(size=(k, 3)) * rng.choice([0.05, 0.5, 3.0], (k, 1))
        d = target - o
        dist = np.linalg.norm(d, axis=1)
        d /= dist[:, None]
        h = raytrace.intersect(arrays, o, d, 0.0, dist + 1e-9 * 4)
        missed = ~h.hit
        assert not missed.any(), (f"{missed.sum()} of {k} rays missed their target on a "
                                  f"{m}x{n} patch, e.g. o={o[missed][0].tolist()} "
                                  f"d={d[missed][0].tolist()} dist={dist[missed][0]}")
        assert not np.any(h.undecided)


def _square_scene(axis):
    """The unit square [0, 1]^2 of the plane ``axis`` = 0 as a bilinear Bezier patch."""
    def point(u, v):
        p = [0.0, 0.0, 0.0]
        p[(axis + 1) % 3], p[(axis + 2) % 3] = u, v
        return p
    net = [[point(0, 0), point(0, 1)], [point(1, 0), point(1, 1)]]
    return raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "bezier"\ncontrol_points = {net}\n')))


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rays_at_a_patch_edge_hit_exactly_inside_it(axis):
    """Rays aimed at the four edges and corners of a square patch, whose crossing with the
    plane is computed in Fractions: every ray crossing the closed square (even 1e-17 inside
    an edge) hits it at the exact t, and none crossing more than 1e-12 outside does. (Found
    from outside: an accepted hit whose sub-patch parameter a was a few ulp below 0, inside
    the piece's 1e-12 allowance, was taken for "no hit" by the cell search's sentinel.)"""
    from fractions import Fraction
    arrays = _square_scene(axis)
    rng = np.random.default_rng(17 + axis)
    n = 4000
    u, v = rng.uniform(0.0, 1.0, (2, n))
    edge = rng.integers(0, 6, n)  # four edges, then corners, then anywhere
    u = np.where(edge == 0, 0.0, np.where(edge == 1, 1.0, u))
    v = np.where(edge == 2, 0.0, np.where(edge == 3, 1.0, v))
    u = np.where(edge == 4, np.round(u), u)
    v = np.where(edge == 4, np.round(v), v)
    targets = np.zeros((n, 3))
    targets[:, (axis + 1) % 3], targets[:, (axis + 2) % 3] = u, v
    origins = unit(rng.normal(size=(n, 3))) * rng.uniform(1.5, 4.0, (n, 1)) + 0.5
    d = unit(targets - origins)
    hits = raytrace.intersect(arrays, origins, d, 0.0, 20.0)
    missed, false, inside = [], [], 0
    for k in range(n):
        o = [Fraction(x) for x in origins[k]]
        dd = [Fraction(x) for x in d[k]]
        if dd[axis] == 0:
            continue
        t = -o[axis] / dd[axis]
        i, j = (axis + 1) % 3, (axis + 2) % 3
        p, q_ = o[i] + t * dd[i], o[j] + t * dd[j]
        outside = max(-p, p - 1, -q_, q_ - 1, 0)
        if t > 0 and outside == 0:
            inside += 1
            if not hits.hit[k] or abs(hits.t[k] - float(t)) > 1e-9:
                missed.append((k, float(p), float(q_), float(hits.t[k]), float(t)))
        elif hits.hit[k] and (t <= 0 or outside > Fraction(1, 10**12)):
            false.append((k, float(p), float(q_), float(hits.t[k])))
    assert inside > n // 3
    assert not missed, (len(missed), missed[:3])
    assert not false, (len(false), false[:3])


PRISM_V = [[4.0, 0.0, -1], [3.309, 0.951, -1], [2.191, 0.588, -1], [2.191, -0.588, -1],
           [3.309, -0.951, -1], [4.0, 0.0, 1], [3.309, 0.951, 1], [2.191, 0.588, 1],
           [2.191, -0.588, 1], [3.309, -0.951, 1]]
PRISM_F = [[0, 4, 3, 2, 1], [5, 6, 7, 8, 9], [0, 1, 6, 5], [1, 2, 7, 6], [2, 3, 8, 7],
           [3, 4, 9, 8], [4, 0, 5, 9]]


@pytest.mark.parametrize("offset, levels", [((0.0, 0.0, 0.0), 2), ((300.0, -200.0, 100.0), 3)])
def test_rays_aimed_at_catmull_clark_edges_corners_and_extraordinary_vertices(offset, levels):
    """A pentagonal prism's Catmull-Clark surface (ten vertices of valence 3, two of valence
    5 at the pentagons' centres): regular bicubic pieces, finer ones around each
    extraordinary vertex (T-junctions where a piece meets two of the next level) and the
    fill pieces at the vertices. 7,200 seeded rays, from outside along roughly the normal or
    from inside the solid, aimed at points on the pieces' edges, at their corners, and at
    the extraordinary vertices themselves, each point evaluated from the piece's net by the
    build's numpy evaluator (patches/bezier.py, no code shared with the tracer). The segment
    from the origin to that point ends on the surface, so the first hit is at or before it:
    t <= |S - o| + 1e-9 of the size (the tracer's accuracy for t; the point itself is good
    to rounding, 1e-16 of the size). A ray passing between two pieces would go on to the far
    side of the solid, at least 0.5 further. A sixth of the rays start inside the solid and
    are aimed near a fill's edge, up to a third of the fill's size off it: the surface is
    closed, so every one must hit. Once far from the origin (300 units: a coordinate's
    rounding about 1e-13, more than 1e-12 of a fill piece's parameters), where the tracer's
    edge allowance used to be smaller than the rounding of the crossing."""
    from raytrace.patches import bezier

    verts = (np.array(PRISM_V) + offset).tolist()
    scene = parse_scene_text(scene_text(
        f'[[surface]]\ntype = "catmull_clark"\nlevels = {levels}\nvertices = {verts}\n'
        f'faces = {PRISM_F}\n'))
    pieces = scene.surfaces[0].pieces
    arrays = raytrace.prepare(scene)
    fills = len(pieces) - 40  # (the last 10 x 3 + 2 x 5 pieces touch the vertices)
    centre = np.array([3.0, 0.0, 0.0]) + offset
    rng = np.random.default_rng(levels)
    k = 7200
    # edge point, corner, a fill's edge point, its corner, its vertex, near its edge
    kind = rng.integers(0, 6, k)
    index = np.where(kind >= 2, rng.integers(fills, len(pieces), k),
                     rng.integers(0, len(pieces), k))
    s = rng.uniform(0.0, 1.0, k)
    side = rng.integers(0, 4, k)
    u = np.where(side == 0, 0.0, np.where(side == 1, 1.0, s))
    v = np.where(side == 2, 0.0, np.where(side == 3, 1.0, s))
    corner = (kind == 1) | (kind == 3)
    u, v = np.where(corner, np.round(u), u), np.where(corner, np.round(v), v)
    u, v = np.where(kind == 4, 0.0, u), np.where(kind == 4, 0.0, v)  # (a fill's corner (0, 0))
    target = np.array([bezier.patch_point(pieces[i].cp, np.array(a), np.array(b))
                       for i, a, b in zip(index, u, v)])
    normal = np.array([np.cross(*bezier.first_derivatives(pieces[i].cp, np.array(a),
                                                          np.array(b)))
                       for i, a, b in zip(index, u, v)])
    normal = unit(normal)
    outside = target + rng.uniform(0.5, 3.0, (k, 1)) * (
        normal + 0.5 * rng.uniform(-1.0, 1.0, (k, 3)))
    inside = centre + rng.uniform(-0.2, 0.2, (k, 3))
    near = kind == 5
    o = np.where((rng.integers(0, 2, (k, 1)) == 1) & ~near[:, None], outside, inside)
    fill_size = np.array([np.ptp(pieces[i].cp[..., :3].reshape(-1, 3), axis=0).max()
                          for i in index])
    target = np.where(near[:, None], target + unit(rng.normal(size=(k, 3)))
                      * (fill_size * rng.uniform(0.0, 0.33, k))[:, None], target)
    d = target - o
    dist = np.linalg.norm(d, axis=1)
    d /= dist[:, None]
    size = 2.0
    h = raytrace.intersect(arrays, o, d)
    assert not np.any(h.undecided)
    lost = near & ~h.hit
    assert not lost.any(), (
        f"{lost.sum()} of {near.sum()} rays from inside the closed surface missed it, e.g. "
        f"o={o[lost][0].tolist()} d={d[lost][0].tolist()}")
    beyond = ~near & ~(h.t <= dist + 1e-9 * size)
    assert not beyond.any(), (
        f"{beyond.sum()} of {k} rays passed their target, e.g. piece {index[beyond][0]} of "
        f"{len(pieces)} at (u, v) = ({u[beyond][0]}, {v[beyond][0]}): o={o[beyond][0].tolist()}"
        f" d={d[beyond][0].tolist()} target at {dist[beyond][0]}, hit at {h.t[beyond][0]}")


def _fan_scene(rng, centre_corner):
    """Six flat triangular patches around a shared vertex (each one's u-corner, or its
    w-corner: the tensor form's collapsed edge), a planar hexagon, in a random orientation,
    small (size 3e-3..0.1) and far from the origin (up to 1e3)."""
    rot = rotation(rng)
    scale = 10 ** rng.uniform(-2.5, -1)
    offset = 1000.0 * rng.uniform(-1, 1, 3)
    k = 6
    ang = (np.arange(k) + rng.uniform(-0.3, 0.3, k)) * 2 * np.pi / k
    rim = np.stack([np.cos(ang), np.sin(ang), np.zeros(k)], 1)

    def place(p):
        return (np.asarray(p) * scale) @ rot.T + offset
    text = ""
    for i in range(k):
        a, b = place(rim[i]).tolist(), place(rim[(i + 1) % k]).tolist()
        c = place([0.0, 0.0, 0.0]).tolist()
        rows = [[a, b], [c]] if centre_corner == "w" else [[c, a], [b]]
        text += f'[[surface]]\ntype = "triangular"\ndegree = 1\ncontrol_points = {rows}\n\n'
    return raytrace.prepare(parse_scene_text(scene_text(text))), rot, scale, rim, place


@pytest.mark.parametrize("seed", range(4))
def test_rays_through_a_fan_of_triangles_far_from_the_origin_find_it(seed):
    """A fan of six flat triangles sharing their u-corners and edges (a watertight hexagon):
    rays aimed at the shared vertex, at points of the shared edges 1e-15..1e-2 of the size
    from it and near it, from random directions and grazing ones (0.01 to 10 degrees) from
    both sides. Each target is an interior point of the hexagon, so every ray must hit. (Found
    from outside: small fans far from the origin lost up to 1% of these rays, passing between
    two triangles: 64 ulp of a coordinate, over the sine of a grazing angle, moved the
    crossing more than the former cap of 1e-9 of the piece's parameters past the shared edge,
    so that both triangles rejected it.)"""
    rng = np.random.default_rng(700 + seed)
    arrays, rot, scale, rim, place = _fan_scene(rng, "u")
    n = 4000
    kind = rng.integers(0, 3, n)
    r = 10 ** rng.uniform(-15, -2, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    spoke = rim[rng.integers(0, 6, n)]
    local = np.where((kind == 0)[:, None], 0.0, r[:, None] * np.where(
        (kind == 1)[:, None], spoke, np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)))
    target = place(local)
    normal = rot @ np.array([0.0, 0.0, 1.0])
    tangent = unit(np.cross(normal, rng.normal(size=(n, 3))))
    grazing = rng.integers(0, 2, n) == 1
    angle = np.radians(np.where(grazing, 10 ** rng.uniform(-2, 1, n), rng.uniform(10, 90, n)))
    side = rng.choice([-1.0, 1.0], n)[:, None]
    d = np.cos(angle)[:, None] * tangent - side * np.sin(angle)[:, None] * normal
    o = target - scale * rng.uniform(0.3, 3.0, (n, 1)) * d
    d = target - o
    dist = np.linalg.norm(d, axis=1)
    d /= dist[:, None]
    h = raytrace.intersect(arrays, o, d, 0.0, dist + scale)
    assert not np.any(h.undecided)
    lost = ~h.hit
    assert not lost.any(), (f"{lost.sum()} of {n} rays (scale {scale:.3g}) passed through, "
                            f"e.g. o={o[lost][0].tolist()} d={d[lost][0].tolist()}")


@pytest.mark.parametrize("seed", range(4))
def test_rays_through_a_collapsed_corner_shared_by_a_fan_far_from_the_origin_find_it(seed):
    """The fan of six flat triangles around their w-corners (the corner the tensor form
    collapses to an edge), 3e-3..0.1 in size, 1e3 from the origin: rays aimed at points of
    the shared edges 1e-12..1e-3 of the size from the corner, grazing (0.01 to 10 degrees) and
    at random incidence, from both sides. Every target is an interior point of the hexagon, so
    every ray must hit. (Lost 2-6 of 2,000 such rays per fan before: at a distance s from the
    collapsed corner the surface moves s times slower along the angular parameter, so the
    rounding of the ray's planes moved the solved crossing up to 1e-5 of that parameter past the
    shared edge, 5e-11 of the size in space, and both triangles rejected it against a cap of
    1e-6 of the parameter; the cap is now a distance in space.)"""
    rng = np.random.default_rng(900 + seed)
    arrays, rot, scale, rim, place = _fan_scene(rng, "w")
    n = 2000
    r = 10 ** rng.uniform(-12, -3, n)
    target = place(r[:, None] * rim[rng.integers(0, 6, n)])
    normal = rot @ np.array([0.0, 0.0, 1.0])
    tangent = unit(np.cross(normal, rng.normal(size=(n, 3))))
    grazing = rng.integers(0, 2, n) == 1
    angle = np.radians(np.where(grazing, 10 ** rng.uniform(-2, 1, n), rng.uniform(10, 90, n)))
    side = rng.choice([-1.0, 1.0], n)[:, None]
    d = np.cos(angle)[:, None] * tangent - side * np.sin(angle)[:, None] * normal
    o = target - scale * rng.uniform(0.3, 3.0, (n, 1)) * d
    d = target - o
    dist = np.linalg.norm(d, axis=1)
    d /= dist[:, None]
    h = raytrace.intersect(arrays, o, d, 0.0, dist + scale)
    assert not np.any(h.undecided)
    lost = ~h.hit
    assert not lost.any(), (f"{lost.sum()} of {n} rays (scale {scale:.3g}) passed through, "
                            f"e.g. o={o[lost][0].tolist()} d={d[lost][0].tolist()}")
    # outside the band each hit is at its target, to the rounding of the target's position
    # (1e3 from the origin) along the ray
    out = ~h.in_band
    err = np.abs(h.t - dist)[out] / (1e-9 * scale + 1e-12 / np.sin(angle[out]))
    print(f"fan of scale {scale:.3g}: {n} rays, in the band {h.in_band.sum()}, worst |dt| "
          f"outside it {err.max():.3g} of the allowance")
    assert np.all(err < 1.0)


def _arb_sphere_root(o, d, centre):
    """The first crossing of the ray with the unit sphere about ``centre``, in 256-bit ball
    arithmetic (o - centre exactly), inf if none."""
    old, ctx.prec = ctx.prec, 256
    try:
        ox, oy, oz = (arb(float(x)) - arb(float(c)) for x, c in zip(o, centre))
        dx, dy, dz = (arb(float(x)) for x in d)
        a, b = dx * dx + dy * dy + dz * dz, ox * dx + oy * dy + oz * dz
        disc = b * b - a * (ox * ox + oy * oy + oz * oz - 1)
        if not disc > 0:
            return np.inf
        for root in sorted(float(x.mid()) for x in ((-b - disc.sqrt()) / a,
                                                      (-b + disc.sqrt()) / a)):
            if root > 0:
                return root
        return np.inf
    finally:
        ctx.prec = old


@pytest.mark.parametrize("seed", range(4))
def test_rays_at_the_poles_of_a_sphere_far_from_the_origin_enter_it(seed):
    """The exact NURBS sphere in a random orientation 1e3 from the origin: rays aimed at points
    1e-9..1e-5 from a pole on the meridians where its pieces meet (1e-15..1e-6 radians off
    them), grazing (0.01 to 10 degrees) and at random incidence. Each enters the sphere
    there, outside the band at the entry at |t - t_true| < 2e-9 (t_true in ball arithmetic
    where the formula in doubles is in doubt). (Skipped the entry for 1-5 of 2,000 such rays per
    sphere before, returning the exit: the angular parameter's rounding near the pole moved
    the crossing past the cap of 1e-6 of it into the neighbouring piece, which rejected it
    too; and once, the thin band cells along the pole straddling the two pieces' border had
    both centres outside their pieces.)"""
    rng = np.random.default_rng(seed)
    rot = rotation(rng)
    centre = 1000 * rng.uniform(-1, 1, 3)
    rows = [[(rot @ np.array(p, dtype=float) + centre).tolist() for p in
             ([0, 0, -1], [x, y, -1], [x, y, 0], [x, y, 1], [0, 0, 1])] for x, y in RING]
    weights = [[a * b for b in (1, W, 1, W, 1)] for a in RING_W]
    arrays = raytrace.prepare(parse_scene_text(scene_text(
        '[[surface]]\ntype = "nurbs"\ndegree = [2, 2]\n'
        'knots_u = [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]\n'
        f'knots_v = [0, 0, 0, 0.5, 0.5, 1, 1, 1]\ncontrol_points = {rows}\n'
        f'weights = {weights}\n')))
    n = 2000
    pole = rng.choice([-1.0, 1.0], n)
    eps = 10 ** rng.uniform(-9, -5, n)
    phi = rng.integers(0, 4, n) * np.pi / 2 + rng.choice([-1, 1], n) * 10 ** rng.uniform(-15, -6, n)
    local = np.stack([eps * np.cos(phi), eps * np.sin(phi), pole * np.sqrt(1 - eps ** 2)], 1)
    normal = local @ rot.T
    tangent = unit(np.cross(normal, unit(rng.normal(size=(n, 3)))))
    angle = np.radians(np.where(rng.integers(0, 2, n) == 1, 10 ** rng.uniform(-2, 1, n),
                                rng.uniform(10, 90, n)))
    d = np.cos(angle)[:, None] * tangent - np.sin(angle)[:, None] * normal
    o = normal + centre - rng.uniform(0.5, 2.0, n)[:, None] * d
    h = raytrace.intersect(arrays, o, d, 0.0, 50.0)
    oc = o - centre
    b = np.einsum("ij,ij->i", oc, d)
    t = -b - np.sqrt(np.maximum(b * b - (np.einsum("ij,ij->i", oc, oc) - 1), 0))
    for i in np.flatnonzero(~h.hit | (np.abs(h.t - t) >= 1e-10)):
        t[i] = _arb_sphere_root(o[i], d[i], centre)
    assert np.all(np.isfinite(t))  # (each ray enters the sphere near its target)
    assert not np.any(h.undecided)
    wrong = ~h.in_band & ~(h.hit & (np.abs(h.t - t) < 2e-9))
    print(f"sphere at {centre.round(1).tolist()}: {n} rays at its poles, in the band "
          f"{h.in_band.sum()}")
    assert not wrong.any(), (f"{wrong.sum()} of {n} rays missed their entry, e.g. "
                             f"o={o[wrong][0].tolist()} d={d[wrong][0].tolist()} "
                             f"t={h.t[wrong][0]!r} true {t[wrong][0]!r}")
    # in the band the ray passes within config.PATCH_BAND of the scene's size (1e-9 here) of
    # the surface: the hit's point is that near the sphere (its t, at grazing incidence, not)
    p = o[h.in_band] + h.t[h.in_band, None] * d[h.in_band] - centre
    assert np.all(h.hit[h.in_band])
    assert np.all(np.abs(np.linalg.norm(p, axis=1) - 1) < 1e-8)


_DEGENERATE_W_CORNER = [
    [[-53.784067769712436, -34.0945937772531, 30.996484018933383],
     [-44.658508587223444, -13.268404823909849, 19.170280457310213],
     [-25.14799381553516, -21.51574181917004, 38.930101806219724],
     [-14.512181524754677, 18.950126116701117, 45.51037857490721]],
    [[-7.595398989237738, -23.148591013351776, 28.104626649198654],
     [-52.42426424592818, -14.968964365879083, 37.616002366797055],
     [-14.770908020038217, 8.229087736652207, 28.62333361031043]],
    [[-23.910489099863522, -23.461028442582624, 57.2520508455722],
     [-18.367201230559406, -25.277786867651713, 46.75510239772126]],
    [[-18.367201230559406, -25.277786867651713, 46.75510239772126]]]


def test_hits_at_a_degenerate_triangle_corner_do_not_raise():
    """A cubic triangular patch whose w-corner has a neighbouring control point on it (a zero
    edge derivative at the tensor form's collapsed edge): the hits there have a normal but
    E G - F^2 rounded to 0, and the curvature of the hit divided by it (ZeroDivisionError out
    of raytrace.intersect, found from outside: these three rays of a random probe raised).
    Now each hits, and at that corner."""
    rows = _DEGENERATE_W_CORNER
    arrays = raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "triangular"\ndegree = 3\ncontrol_points = {rows}\n')))
    o = np.array([[-58.46029691974219, -50.07583546909223, 193.62148177475265],
                  [-46.88977724302051, -88.0904163604182, 160.85831972887814],
                  [23.565816043871504, -64.50407604643313, 95.67857407180605]])
    d = np.array([[0.25992790218264084, 0.1607684475443155, -0.9521507191307068],
                  [0.2139149270321991, 0.4710850467634992, -0.85575655574973],
                  [-0.5558756187000662, 0.5199944860600006, -0.6485430062856389]])
    h = raytrace.intersect(arrays, o, d, 0.0, 250.0)
    corner = np.array(rows[3][0])
    assert h.hit.all()
    assert np.all(np.linalg.norm(o + h.t[:, None] * d - corner, axis=1) < 1e-6)



def test_rays_near_a_degenerate_collapsed_corner_are_decided():
    """The triangle above (its w-corner's neighbour b_012 on it), rays of a random probe
    aimed at points within 1e-2 of that corner, each at the point's distance along it: with
    the w-corner collapsed by the tensor form, the two partial derivatives there agree to
    first order in the distance from the pole, the cells along a whole parameter curve were
    neither culled nor decided by Krawczyk (their independent part is below the rounding of
    the projected net), and each ray ran into the cell limit (undecided 21-92 cells). The
    triangle is now traced with a non-degenerate corner collapsed."""
    arrays = raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "triangular"\ndegree = 3\n'
        f'control_points = {_DEGENERATE_W_CORNER}\n')))
    o = np.array([[-4.971488830676561, -31.918753735121875, 27.44595480934187],
                  [43.343272788745395, -63.73599292782322, 42.870344047572694],
                  [-138.77975816321327, 9.314742952910194, 117.37671913261003],
                  [-34.854222619645, -25.455129577625556, 43.79779793197059],
                  [-134.4387420453864, 25.264898478121363, 52.01795004005738],
                  [15.531930256030329, -55.756844524351514, 9.814018122450612]])
    d = np.array([[-0.5485299713428348, 0.27193545930018914, 0.7906743808381703],
                  [-0.8474741214351189, 0.5281489065754164, 0.05335115725985312],
                  [0.837264179125377, -0.24053210526725252, -0.4910529510034657],
                  [0.984235688328725, 0.010587047227927958, 0.1765446806082654],
                  [0.9160568929331254, -0.3988917234716349, -0.041535067780578055],
                  [-0.5777429393950952, 0.5194542398298578, 0.6295874750198736]])
    tmax = np.array([76.34962025491255, 124.74551693330012, 195.74517763949325,
                     68.67958925223529, 178.63627175142898, 110.60368279715016])
    dist = tmax - 51.9285040882813  # (the probe's scale: its target points lie at dist)
    h = raytrace.intersect(arrays, o, d, 0.0, tmax)
    assert np.all(h.undecided == 0)
    assert h.hit.all()
    assert np.all(np.abs(h.t - dist) < 1e-7)


def _triangle_point(rows, n, u, v):
    """The (polynomial) triangle's point at barycentric (u, v), by the Bernstein sum."""
    from math import factorial
    w = 1.0 - u - v
    p = np.zeros(3)
    for k, row in enumerate(rows):
        for j, point in enumerate(row):
            i = n - k - j
            c = factorial(n) / (factorial(i) * factorial(j) * factorial(k))
            p += c * u ** i * v ** j * w ** k * np.array(point)
    return p


@pytest.mark.parametrize("delta", [1e-5, 3e-5])
def test_rays_near_a_nearly_degenerate_collapsed_corner_are_decided(delta):
    """The degenerate triangle above with its w-corner's neighbour b_012 moved ``delta`` of
    the size off the corner (so only nearly degenerate there): rays from random directions at
    points within 1e-9..1e-2 of the corner, and at the corner. Each is decided (no cell left
    undecided) and hits no later than its target. (With only degenerate corners, a neighbour
    within 1e-6 of the size, traced with their labels rotated, 1,000 probe rays near such a
    corner left 155-1,016 cells undecided, and 4-12 of these rays; corners within 1e-2 of the
    size are now rotated.)"""
    rng = np.random.default_rng(31)
    rows = [[list(p) for p in row] for row in _DEGENERATE_W_CORNER]
    pts = np.array([p for row in rows for p in row])
    size = float(np.max(np.ptp(pts, axis=0)))
    rows[2][1] = (np.array(rows[3][0]) + delta * size * unit(rng.normal(size=3))).tolist()
    arrays = raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "triangular"\ndegree = 3\ncontrol_points = {rows}\n')))
    n = 1000
    eps = np.where(rng.integers(0, 8, n) == 0, 0.0, 10 ** rng.uniform(-9, -2, n))
    a = rng.uniform(0, 1, n)
    target = np.array([_triangle_point(rows, 3, e * x, e * (1 - x)) for e, x in zip(eps, a)])
    d = unit(rng.normal(size=(n, 3)))
    o = target - size * rng.uniform(0.3, 3.0, (n, 1)) * d
    dist = np.linalg.norm(target - o, axis=1)
    h = raytrace.intersect(arrays, o, d, 0.0, dist + size)
    assert not np.any(h.undecided), f"{np.count_nonzero(h.undecided)} rays left cells undecided"
    assert h.hit.all()
    assert np.all(h.t <= dist + 1e-9 * size)


@pytest.mark.parametrize("rotate", [0, 1, 2])
def test_uv_of_a_triangle_traced_with_its_labels_rotated(rotate):
    """The triangle above with its labels rotated (so its degenerate corner is the u-, v- or
    w-corner of the scene's rows; the tracer collapses a non-degenerate one): rays along the
    normal at random points report those points' (u, v), by the Bernstein sum."""
    n = 3
    b = {(n - k - j, j, k): p for k, row in enumerate(_DEGENERATE_W_CORNER)
         for j, p in enumerate(row)}
    perm = [lambda i, j, k: (i, j, k), lambda i, j, k: (k, i, j),
            lambda i, j, k: (j, k, i)][rotate]
    rows = [[b[perm(n - k - j, j, k)] for j in range(n - k + 1)] for k in range(n + 1)]
    arrays = raytrace.prepare(parse_scene_text(scene_text(
        f'[[surface]]\ntype = "triangular"\ndegree = 3\ncontrol_points = {rows}\n')))
    rng = np.random.default_rng(12 + rotate)
    uv = rng.uniform(0.05, 0.9, (40, 2))
    uv = uv[uv.sum(axis=1) < 0.95]
    h = 1e-6
    o, d = [], []
    for u, v in uv:
        p = _triangle_point(rows, n, u, v)
        su = (_triangle_point(rows, n, u + h, v) - _triangle_point(rows, n, u - h, v)) / 2 / h
        sv = (_triangle_point(rows, n, u, v + h) - _triangle_point(rows, n, u, v - h)) / 2 / h
        nrm = unit(np.cross(su, sv))
        o.append(p + 200.0 * nrm)
        d.append(-nrm)
    o, d = np.array(o), np.array(d)
    hits = raytrace.intersect(arrays, o, d, 0.0, 400.0)
    near = hits.hit & (np.abs(hits.t - 200.0) < 1e-6)
    assert near.sum() >= 0.8 * len(uv)  # (the surface may fold in front of a few points)
    assert np.all(np.abs(hits.uv[near] - uv[near]) < 1e-6)


@pytest.mark.parametrize("rotation", [0, 1, 2])
def test_parameter_jacobian_of_a_triangle_with_its_labels_rotated(rotation):
    """tracer/isolines.parameter_jacobian (the isolines' widths) is the derivative of the
    tracer's own map to the user's (u, v), patch_eval.piece_params, for triangles traced as
    given and with their labels rotated (central differences of the map)."""
    from types import SimpleNamespace

    from raytrace.tracer.isolines import parameter_jacobian
    from raytrace.tracer.patch_eval import piece_params

    rng = np.random.default_rng(40 + rotation)
    k = 50
    lo = rng.uniform(0, 0.5, (k, 2))
    dom = np.stack([lo[:, 0], lo[:, 0] + rng.uniform(0.01, 0.5, k),
                    lo[:, 1], lo[:, 1] + rng.uniform(0.01, 0.5, k)], 1)
    patches = SimpleNamespace(sub_piece=np.zeros(k, np.int64), sub_dom=dom,
                              piece_kind=np.array([1 + rotation], np.int64),
                              piece_domain=np.array([[0.0, 1.0, 0.0, 1.0]]))
    ab = rng.uniform(0, 1, (k, 2))
    jac = parameter_jacobian(SimpleNamespace(patches=patches), np.arange(k), ab)
    h = 1e-6
    for i in range(k):
        for col in range(2):
            step = np.zeros(2)
            step[col] = h
            hi = piece_params.py_func(patches, i, *(ab[i] + step))
            lo_ = piece_params.py_func(patches, i, *(ab[i] - step))
            assert np.allclose((np.array(hi) - np.array(lo_)) / (2 * h), jac[i, :, col],
                               atol=1e-8), (i, col)
