"""Geometric continuity between adjacent patches (seed 001, "continuity"): G0, G1, G2 or G3.

Two pieces of a surface are adjacent when one of the four boundary edges of each coincides
(as point sets, in either direction, to 1e-9 of the surface's size). Along the shared edge,
sampled at 33 points: G0 gap = largest distance between the two sides; G1 angle = largest
angle between their normals (orientation ignored: a flipped parameterization is still G1;
atan2(|n_a x n_b|, |n_a . n_b|), which resolves angles near 0 that arccos cannot);
G2 jump = largest difference of the normal curvature in the direction across the edge,
relative to the largest curvature seen there; G3 jump = largest difference of the derivative
of that curvature along the normal section across the edge (the curve cut by the plane of the
normal and the cross direction, in arc length), relative to the largest seen (or 1 / size^2).
Both sides are measured in one frame (the first piece's edge tangent e, normal n and inward
cross direction c): the section is h(y) = (S - p) . n over the curve where (S - p) . e = 0 and
(S - p) . c = y, whose parameters w(y) follow from the implicit function theorem with the
patch's exact derivatives up to third order (homogeneous derivative nets, Leibniz's rule), so
the second and third derivatives of h (the curvature and its derivative) are exact to rounding,
not finite differences. Poles (edges collapsed to a point) are skipped: they join no neighbour;
so are the points of an edge without a normal (a cone's apex: :func:`regular`).

:func:`between` does the same for the pieces of different surfaces of a scene (the boundaries
two separate [[surface]] tables share), which `raytrace info` prints; :func:`on_implicit` for a
piece's edges that lie on an algebraic surface f = 0 (:class:`Implicit`: f's exact
derivatives to third order), the other side being f itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb, perm

import numpy as np

from .bezier import curvatures, first_derivatives, patch_derivatives, patch_homogeneous, patch_point

SAMPLES = 33
G0_TOLERANCE = 1e-9  # relative to the surface's size
G1_TOLERANCE_DEGREES = 1e-4
G2_TOLERANCE = 1e-4  # relative curvature jump
G3_TOLERANCE = 1e-4  # relative jump of the curvature's derivative
#: comparisons of edge midpoints the search for shared edges may make (about 3 s of Python;
#: a surface's edges meet one other edge each, duplicated pieces meet every copy: 1,000
#: copies of one patch took 23 GB and were killed)
MAX_EDGE_CHECKS = 1_000_000
_BATCH = 1024  # pairs measured in one stack

# the four edges of the unit square: (u(t), v(t)) and the inward direction
_EDGES = {
    "u=0": (lambda t: (np.zeros_like(t), t), (1.0, 0.0)),
    "u=1": (lambda t: (np.ones_like(t), t), (-1.0, 0.0)),
    "v=0": (lambda t: (t, np.zeros_like(t)), (0.0, 1.0)),
    "v=1": (lambda t: (t, np.ones_like(t)), (0.0, -1.0)),
}


class CoincidentEdges(ValueError):
    """More edges coincide than continuity is measured for (the message says how many)."""


@dataclass
class Joint:
    a: int  # piece indices (b = -1, edge_b "f = 0": an edge on an implicit surface)
    b: int
    edge_a: str
    edge_b: str
    gap: float
    angle_degrees: float
    curvature_jump: float

    @property
    def order(self) -> str:
        if self.gap > self.size_tol:
            return "not G0 (open)"
        if self.angle_degrees > G1_TOLERANCE_DEGREES:
            return "G0"
        if self.curvature_jump > G2_TOLERANCE:
            return "G1"
        if self.g3_jump > G3_TOLERANCE:
            return "G2"
        return "G3"

    size_tol: float = 0.0
    g3_jump: float = 0.0  # relative jump of dk/ds across the edge (measured where G2 holds)


def normal_angle(na: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """The angle in radians between unit normals, orientation ignored (0 to pi/2), from
    atan2(|na x nb|, |na . nb|): arccos of the cosine cannot tell angles below sqrt(2 eps)
    = 1.5e-8 rad apart (one rounding of a cosine of 1 reads as 8.5e-7 degrees)."""
    sin = np.linalg.norm(np.cross(na, nb), axis=-1)
    return np.arctan2(sin, np.abs(np.sum(na * nb, axis=-1)))


def regular(cp, name: str, t, size: float) -> np.ndarray:
    """Which points t of a piece's edge have a normal: the area element |Su x Sv| above
    (1e-6 size)^2. A cone's apex or a collapsed corner has none (Su x Sv is 0 or rounding
    noise there), so no angle or curvature is measured at it (it read as 90 degrees, or as a
    NaN curvature that passed every threshold)."""
    uv, _ = _EDGES[name]
    return _regular(cp, *uv(t), size)


def _regular(cp, u, v, size: float) -> np.ndarray:
    su, sv = first_derivatives(cp, u, v)
    return _has_normal({"Su": su, "Sv": sv}, size)


def _has_normal(der, size: float) -> np.ndarray:
    return np.linalg.norm(np.cross(der["Su"], der["Sv"]), axis=-1) > (1e-6 * size) ** 2


def _edge_points(cp, name, t):
    uv, _ = _EDGES[name]
    u, v = uv(t)
    return patch_point(cp, u, v)  # (the same bits as patch_derivatives' S, a sixth of the work)


def _normal_curvature_across(cp, name, t):
    """Unit normals and the normal curvature across the edge (direction into the patch,
    perpendicular to the edge in the tangent plane)."""
    uv, (du, dv) = _EDGES[name]
    return _curvature_across(patch_derivatives(cp, *uv(t)), name.startswith("u"), du, dv)


def _curvature_across(der, along_v, du, dv):
    """:func:`_normal_curvature_across` from the derivatives ``der`` (:func:`patch_derivatives`)
    along the edge, which runs along v where ``along_v``, (du, dv) its inward direction:
    scalars, or for a stack of patches (one row each) arrays of shape (p, 1, 1)."""
    n, _, _ = curvatures(der)
    along = np.where(along_v, der["Sv"], der["Su"])
    # cross-boundary tangent: component of the inward derivative perpendicular to the edge
    inward = du * der["Su"] + dv * der["Sv"]
    a_hat = along / np.maximum(np.linalg.norm(along, axis=-1, keepdims=True), 1e-300)
    cross = inward - np.sum(inward * a_hat, axis=-1, keepdims=True) * a_hat
    # normal curvature in direction (alpha, beta) of (u, v): II / I
    ca = np.sum(cross * der["Su"], axis=-1)
    cb = np.sum(cross * der["Sv"], axis=-1)
    e = np.sum(der["Su"] ** 2, axis=-1)
    f = np.sum(der["Su"] * der["Sv"], axis=-1)
    g = np.sum(der["Sv"] ** 2, axis=-1)
    det = e * g - f * f
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = (g * ca - f * cb) / det
        beta = (e * cb - f * ca) / det
        l_ = np.sum(der["Suu"] * n, axis=-1)
        m_ = np.sum(der["Suv"] * n, axis=-1)
        n_ = np.sum(der["Svv"] * n, axis=-1)
        two = l_ * alpha ** 2 + 2 * m_ * alpha * beta + n_ * beta ** 2
        one = e * alpha ** 2 + 2 * f * alpha * beta + g * beta ** 2
        kappa = two / one
    return n, kappa


def _derivatives(cp, u, v, order: int = 3) -> dict[tuple[int, int], np.ndarray]:
    """Derivatives d^(i+j) S / du^i dv^j, i + j <= order, of the rational patch at (u, v):
    the homogeneous derivative nets, then Leibniz's rule on P = W S solved for S's."""
    m, n = cp.shape[-3] - 1, cp.shape[-2] - 1
    h = {}
    for i in range(order + 1):
        for j in range(order + 1 - i):
            if i > m or j > n:
                h[(i, j)] = np.zeros(np.shape(u) + (4,))
                continue
            net = np.diff(cp, n=i, axis=-3) if i else cp
            net = np.diff(net, n=j, axis=-2) if j else net
            h[(i, j)] = perm(m, i) * perm(n, j) * patch_homogeneous(net, u, v)
    s: dict[tuple[int, int], np.ndarray] = {}
    w0 = h[(0, 0)][..., 3:4]
    for total in range(order + 1):
        for i in range(total + 1):
            j = total - i
            acc = h[(i, j)][..., :3].copy()
            for k in range(i + 1):
                for q in range(j + 1):
                    if (k, q) != (0, 0):
                        acc -= comb(i, k) * comb(j, q) * h[(k, q)][..., 3:4] * s[(i - k, j - q)]
            s[(i, j)] = acc / w0
    return s


def _section_derivatives(cp, u, v, e, c, n):
    """The second and third derivatives at y = 0 of the normal section h(y) = (S - p) . n,
    p = S(u, v), along the curve w(y) of the patch where (S - p) . e = 0 and (S - p) . c = y
    (see the module's docstring); e, c, n: (k, 3) unit vectors, one per point."""
    d = _derivatives(cp, u, v)

    def dot(a, b):
        return np.sum(a * b, axis=-1)

    su, sv = d[(1, 0)], d[(0, 1)]
    j11, j12, j21, j22 = dot(su, e), dot(sv, e), dot(su, c), dot(sv, c)
    det = j11 * j22 - j12 * j21

    def solve(r1, r2):  # J w = (r1, r2)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (j22 * r1 - j12 * r2) / det, (j11 * r2 - j21 * r1) / det

    def b2(a, b):  # the second-derivative form on parameter directions a, b
        return (d[(2, 0)] * (a[0] * b[0])[..., None]
                + d[(1, 1)] * (a[0] * b[1] + a[1] * b[0])[..., None]
                + d[(0, 2)] * (a[1] * b[1])[..., None])

    def b3(a):
        return (d[(3, 0)] * (a[0] ** 3)[..., None]
                + 3 * d[(2, 1)] * (a[0] ** 2 * a[1])[..., None]
                + 3 * d[(1, 2)] * (a[0] * a[1] ** 2)[..., None]
                + d[(0, 3)] * (a[1] ** 3)[..., None])

    w1 = solve(np.zeros_like(det), np.ones_like(det))
    q2 = b2(w1, w1)
    w2 = solve(-dot(q2, e), -dot(q2, c))
    s2 = q2 + su * w2[0][..., None] + sv * w2[1][..., None]
    q3 = b3(w1) + 3 * b2(w1, w2)
    w3 = solve(-dot(q3, e), -dot(q3, c))
    s3 = q3 + su * w3[0][..., None] + sv * w3[1][..., None]
    return dot(s2, n), dot(s3, n)


def section_frame(cp, name: str, t):
    """(e, c, n) at the points t of a piece's edge: the unit edge tangent, the unit cross
    direction into the piece (in the tangent plane) and the unit normal."""
    uv, (du, dv) = _EDGES[name]
    return _frame(patch_derivatives(cp, *uv(t)), name.startswith("u"), du, dv)


def _frame(d, along_v, du, dv):
    """:func:`section_frame` from the derivatives ``d`` (arguments as
    :func:`_curvature_across`)."""
    n = np.cross(d["Su"], d["Sv"])
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    e = np.where(along_v, d["Sv"], d["Su"])
    e = e / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-300)
    c = np.cross(n, e)
    inward = du * d["Su"] + dv * d["Sv"]
    c *= np.where(np.sum(c * inward, axis=-1) < 0, -1.0, 1.0)[..., None]
    return e, c, n


def section_curvatures(cp, name: str, t, frame) -> tuple[np.ndarray, np.ndarray]:
    """(k, dk/ds) of the normal sections across a piece's edge at points t, in ``frame`` (from
    :func:`section_frame`; signs follow its n and c)."""
    uv, _ = _EDGES[name]
    u, v = uv(t)
    return _section_derivatives(cp, u, v, *frame)


def _g3_jump(cp_a, name_a, cp_b, name_b, t, tj, size: float) -> float:
    """The relative jump of the normal section's dk/ds across the shared edge."""
    frame = section_frame(cp_a, name_a, t)
    _, ha = section_curvatures(cp_a, name_a, t, frame)
    _, hb = section_curvatures(cp_b, name_b, tj, frame)
    return _relative_jump(ha, hb, size)


def _relative_jump(ha, hb, size: float) -> float:
    scale = max(float(np.nanmax(np.maximum(np.abs(ha), np.abs(hb)))), 1.0 / size ** 2)
    return float(np.nanmax(np.abs(ha - hb)) / scale)


def _candidate_pairs(midpoints: list, reach: float) -> list[tuple[int, int]]:
    """Index pairs (x < y, sorted) of edges whose midpoints lie within ``reach`` of each
    other, through a hash grid of cells 2 x reach wide (each midpoint meets the 27 cells
    around its own): edges that coincide to ``reach`` everywhere share their midpoint (t = 1/2
    maps to itself when one edge runs backwards), so no joint is missed, and the work grows
    with the number of edges, not its square (a 1,752-piece mesh took 10 minutes)."""
    cell = 2.0 * reach if reach > 0.0 else 1.0
    grid: dict[tuple[int, int, int], list[int]] = {}
    keys = []
    for index, point in enumerate(midpoints):
        key = tuple(int(np.floor(c / cell)) for c in point)
        keys.append(key)
        grid.setdefault(key, []).append(index)
    work = sum(len(grid.get((a + da, b + db, c + dc), ()))
               for a, b, c in keys for da in (-1, 0, 1) for db in (-1, 0, 1) for dc in (-1, 0, 1))
    if work > MAX_EDGE_CHECKS:  # (many edges at one place: duplicated pieces)
        raise CoincidentEdges(f"{len(midpoints)} edges would take {work} comparisons (more "
                              f"than {MAX_EDGE_CHECKS}): many pieces share the same edges "
                              "(duplicated patches?)")
    pairs = set()
    for x, (a, b, c) in enumerate(keys):
        for da in (-1, 0, 1):
            for db in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    for y in grid.get((a + da, b + db, c + dc), ()):
                        if y > x and np.linalg.norm(midpoints[x] - midpoints[y]) <= reach:
                            pairs.add((x, y))
    return sorted(pairs)


def joints(pieces, size: float, keep=None) -> list[Joint]:
    """Every pair of pieces sharing an edge, with its continuity measures (only the pairs
    (i, j) with keep(i, j), if given)."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    tol = G0_TOLERANCE * max(size, 1e-300)
    points = _all_edge_points(pieces, t)
    edges = []
    for i in range(len(pieces)):
        for name in _EDGES:
            pts = points[i][name]
            if np.ptp(pts, axis=0).max() <= tol:
                continue  # a pole
            edges.append((i, name, pts))
    pairs = []
    candidates = _candidate_pairs([pts[SAMPLES // 2] for _, _, pts in edges], 1e3 * tol)
    if len(candidates) > 2 * len(edges) + 1000:  # (two pieces to an edge in a surface)
        raise CoincidentEdges(f"{len(candidates)} pairs of coinciding edges among "
                              f"{len(edges)} edges (more than two pieces share an edge: "
                              "duplicated patches?)")
    for x, y in candidates:
        i, ni, pi = edges[x]
        j, nj, pj = edges[y]
        if i == j or (keep is not None and not keep(i, j)):
            continue
        if np.max(np.linalg.norm(pi - pj, axis=1)) <= 1e3 * tol:
            pairs.append(_Pair(i, ni, pi, j, nj, False))
        elif np.max(np.linalg.norm(pi - pj[::-1], axis=1)) <= 1e3 * tol:
            pairs.append(_Pair(i, ni, pi, j, nj, True))
    found: dict[int, Joint] = {}
    batches: dict[tuple, list[int]] = {}
    for k, pair in enumerate(pairs):
        a, b = pieces[pair.a].cp, pieces[pair.b].cp
        if a.flags.c_contiguous and b.flags.c_contiguous:
            batches.setdefault((a.shape, b.shape), []).append(k)
        else:  # (alone: einsum's order of summation follows the net's memory layout)
            jt = _measure_one(pieces, pair, t, size, tol)
            if jt is not None:
                found[k] = jt
    for rows in batches.values():
        for k in range(0, len(rows), _BATCH):  # (the stacks' memory grows with the batch)
            part = rows[k:k + _BATCH]
            found.update(_measure(pieces, [pairs[r] for r in part], part, t, size, tol))
    return [found[k] for k in sorted(found)]


@dataclass
class _Pair:
    """Two pieces' edges that coincide (b's runs backwards where ``flip``); pa: a's points."""
    a: int
    edge_a: str
    pa: np.ndarray
    b: int
    edge_b: str
    flip: bool


def _all_edge_points(pieces, t) -> list[dict[str, np.ndarray]]:
    """Each piece's four edges sampled at t, evaluated for all pieces of one degree together
    (the same bits as :func:`_edge_points` one edge at a time)."""
    out: list[dict[str, np.ndarray]] = [{} for _ in pieces]
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(pieces):
        if p.cp.flags.c_contiguous:
            groups.setdefault(p.cp.shape, []).append(i)
        else:
            out[i] = {name: _edge_points(p.cp, name, t) for name in _EDGES}
    for rows in groups.values():
        cp = np.stack([pieces[i].cp for i in rows for _ in _EDGES])
        uv = [_EDGES[name][0](t) for _ in rows for name in _EDGES]
        u = np.stack([a for a, _ in uv])
        v = np.stack([b for _, b in uv])
        pts = patch_point(cp, u, v).reshape(len(rows), len(_EDGES), len(t), 3)
        for r, i in enumerate(rows):
            out[i] = dict(zip(_EDGES, pts[r]))
    return out


def _params(names, ts):
    """Stacked (u, v) of edges ``names`` at parameters ``ts`` (one row each), with the edge
    direction flags and inward directions shaped (p, 1, 1) for :func:`_curvature_across`."""
    uv = [_EDGES[name][0](tt) for name, tt in zip(names, ts)]
    u = np.stack([a for a, _ in uv])
    v = np.stack([b for _, b in uv])
    along_v = np.array([name.startswith("u") for name in names])[:, None, None]
    du = np.array([_EDGES[name][1][0] for name in names])[:, None, None]
    dv = np.array([_EDGES[name][1][1] for name in names])[:, None, None]
    return u, v, along_v, du, dv


def _measure(pieces, pairs: list[_Pair], keys: list[int], t, size: float, tol: float
             ) -> dict[int, Joint]:
    """The joints of ``pairs`` (pieces of one degree each side), keyed by ``keys``: the pairs
    whose samples all have a normal on both sides measured as one stack, the others one by
    one; a pair with no such sample is no joint. Every measure is the same bits as measuring
    each pair alone (elementwise numpy, einsum on C-contiguous stacks)."""
    tjs = [1.0 - t if p.flip else t for p in pairs]
    ca = np.stack([pieces[p.a].cp for p in pairs])
    cb = np.stack([pieces[p.b].cp for p in pairs])
    ua, va, along_a, dua, dva = _params([p.edge_a for p in pairs], [t] * len(pairs))
    ub, vb, along_b, dub, dvb = _params([p.edge_b for p in pairs], tjs)
    pa = np.stack([p.pa for p in pairs])
    # (patch_derivatives' S is patch_point's bits, its Su, Sv first_derivatives')
    da, db = patch_derivatives(ca, ua, va), patch_derivatives(cb, ub, vb)
    gaps = np.max(np.linalg.norm(db["S"] - pa, axis=-1), axis=-1)
    ok = _has_normal(da, size) & _has_normal(db, size)
    full = ok.all(axis=1)
    out = {}
    for r in np.flatnonzero(~full & ok.any(axis=1)):  # (some samples without a normal)
        out[keys[r]] = _measure_one(pieces, pairs[r], t, size, tol)
    rows = np.flatnonzero(full)
    if not len(rows):
        return out
    da = {key: a[rows] for key, a in da.items()}
    db = {key: a[rows] for key, a in db.items()}
    na, ka = _curvature_across(da, along_a[rows], dua[rows], dva[rows])
    nb, kb = _curvature_across(db, along_b[rows], dub[rows], dvb[rows])
    third = []  # (indices into rows)
    for k, r in enumerate(rows):
        jt = _joint(pairs[r], float(gaps[r]), na[k], ka[k], nb[k], kb[k], size, tol)
        out[keys[r]] = jt
        if jt.order == "G3":  # (G2 holds: is the curvature's derivative continuous too?)
            third.append(k)
    if third:
        k3, r3 = np.array(third), rows[third]
        frame = _frame({key: a[k3] for key, a in da.items()}, along_a[r3], dua[r3], dva[r3])
        _, ha = _section_derivatives(ca[r3], ua[r3], va[r3], *frame)
        _, hb = _section_derivatives(cb[r3], ub[r3], vb[r3], *frame)
        for k, r in enumerate(r3):
            out[keys[r]].g3_jump = _relative_jump(ha[k], hb[k], size)
    return out


def _measure_one(pieces, p: _Pair, t, size: float, tol: float) -> Joint | None:
    """One pair's joint (None if no sample has a normal on both sides)."""
    cp_a, cp_b = pieces[p.a].cp, pieces[p.b].cp
    tj = 1.0 - t if p.flip else t
    gap = float(np.max(np.linalg.norm(_edge_points(cp_b, p.edge_b, tj) - p.pa, axis=1)))
    ok = regular(cp_a, p.edge_a, t, size) & regular(cp_b, p.edge_b, tj, size)
    if not ok.any():
        return None
    na, ka = _normal_curvature_across(cp_a, p.edge_a, t[ok])
    nb, kb = _normal_curvature_across(cp_b, p.edge_b, tj[ok])
    jt = _joint(p, gap, na, ka, nb, kb, size, tol)
    if jt.order == "G3":
        jt.g3_jump = _g3_jump(cp_a, p.edge_a, cp_b, p.edge_b, t[ok], tj[ok], size)
    return jt


def _joint(p: _Pair, gap: float, na, ka, nb, kb, size: float, tol: float) -> Joint:
    """The joint's G0..G2 measures from both sides' normals and curvatures across the edge."""
    angle = float(np.degrees(np.max(normal_angle(na, nb))))
    # across the edge the inward directions are opposite: curvature in a common
    # direction flips sign with the normal's orientation
    same = np.sign(np.sum(na * nb, axis=1))
    jump = np.abs(ka - same * kb)
    scale = max(float(np.max(np.maximum(np.abs(ka), np.abs(kb)))), 1.0 / size)
    return Joint(p.a, p.b, p.edge_a, p.edge_b, gap, angle, float(np.max(jump) / scale),
                 size_tol=tol)


def between(surfaces: list[list], size: float) -> list[tuple[int, int, Joint]]:
    """The joints between pieces of different surfaces (each a list of pieces): (index of a's
    surface, index of b's, the joint with a and b numbered within their own surfaces)."""
    flat, owner, local = [], [], []
    for k, pieces in enumerate(surfaces):
        for i, p in enumerate(pieces):
            flat.append(p)
            owner.append(k)
            local.append(i)
    out = []
    for jt in joints(flat, size, lambda x, y: owner[x] != owner[y]):
        sa, sb = owner[jt.a], owner[jt.b]
        jt.a, jt.b = local[jt.a], local[jt.b]
        out.append((sa, sb, jt))
    return out


def describe(jt: Joint) -> str:
    """A joint's class and measures, as `raytrace info` prints them."""
    text = f"{jt.order} (gap {jt.gap:.1e}, angle {jt.angle_degrees:.3g} deg"
    if jt.b >= 0 or jt.order not in ("G0", "not G0 (open)"):  # (on f: measured where G1 holds)
        text += f", curvature jump {jt.curvature_jump:.2g}"
    if jt.order in ("G2", "G3"):
        text += f", dk/ds jump {jt.g3_jump:.2g}"
    return text + ")"


def report(pieces, size: float) -> list[str]:
    """Lines `raytrace info` prints: one per adjacent pair, then a summary."""
    lines = []
    counts: dict[str, int] = {}
    try:
        found = joints(pieces, size)
    except CoincidentEdges as exc:
        return [f"  continuity: not measured: {exc}"]
    for jt in found:
        counts[jt.order] = counts.get(jt.order, 0) + 1
        lines.append(f"    piece {jt.a} {jt.edge_a} ~ piece {jt.b} {jt.edge_b}: {describe(jt)}")
    summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "no shared edges"
    return [f"  continuity: {summary}"] + lines


# -- a patch's edge on an implicit surface f = 0 -------------------------------------------------

@dataclass(frozen=True)
class Implicit:
    """f = 0 with its derivatives to third order as float polynomials (exponents, coefficients;
    f first divided exactly by its largest coefficient: the measures below are ratios), and the
    clip that bounds the drawn part ("box" lo..hi, "sphere" lo, radius, or "none"; and a
    condition, an edge kept where no leaf fails: on a leaf's zero set, to tolerance, counts
    as kept, so an edge drawn up to the cut joins)."""

    terms: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]]  # (0,) f, (i,) f_i, (i, j) ...
    degree: int
    clip_kind: str = "none"
    lo: tuple = (0.0, 0.0, 0.0)
    hi: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.0
    condition: object = None  # the clip's condition tree (algebra.region), or None
    leaf_terms: tuple = ()  # per leaf (left to right): float arrays of p, p_x, p_y, p_z

    @classmethod
    def of(cls, poly, clip=None) -> Implicit:
        """From an exact polynomial (algebra.poly) and a scene Clip (or None)."""
        import flint

        from ..algebra.poly import coefficient_fraction, polynomial_to_arrays

        big = max(abs(coefficient_fraction(c)) for c in poly.coeffs())
        f = poly * flint.fmpq(big.denominator, big.numerator)
        derivs = {(): f}
        for i in range(3):
            derivs[(i,)] = derivs[()].derivative(i)
            for j in range(i, 3):
                derivs[(i, j)] = derivs[(i,)].derivative(j)
                for k in range(j, 3):
                    derivs[(i, j, k)] = derivs[(i, j)].derivative(k)
        terms = {key: polynomial_to_arrays(d) for key, d in derivs.items()}
        if clip is None:
            return cls(terms, poly.total_degree())
        leaf_terms = ()
        if clip.condition is not None:
            from ..algebra.region import leaves

            def scaled(q):  # sign * q / (its largest coefficient), exactly
                top = max(abs(coefficient_fraction(c)) for c in q.coeffs())
                return q * flint.fmpq(top.denominator, top.numerator)

            leaf_terms = tuple(tuple(polynomial_to_arrays(d) for d in (
                q, q.derivative(0), q.derivative(1), q.derivative(2)))
                for q in (scaled(leaf.polynomial * leaf.sign)
                          for leaf in leaves(clip.condition)))
        return cls(terms, poly.total_degree(), clip.kind, tuple(clip.lo), tuple(clip.hi),
                   clip.radius, clip.condition, leaf_terms)

    def value(self, key: tuple[int, ...], p: np.ndarray) -> np.ndarray:
        """The derivative ``key`` (indices sorted: (0, 2) is f_xz) at the points p (k, 3)."""
        exps, coefs = self.terms[tuple(sorted(key))]
        if len(coefs) == 0:
            return np.zeros(len(p))
        return np.prod(p[:, None, :] ** exps[None, :, :], axis=2) @ coefs

    def gradient(self, p):
        return np.stack([self.value((i,), p) for i in range(3)], axis=1)

    def hessian(self, p):
        return np.stack([np.stack([self.value((i, j), p) for j in range(3)], axis=1)
                         for i in range(3)], axis=1)

    def third(self, p):
        return np.stack([np.stack([np.stack([self.value((i, j, k), p) for k in range(3)], axis=1)
                                   for j in range(3)], axis=1) for i in range(3)], axis=1)

    def inside_clip(self, p: np.ndarray, tol: float) -> bool:
        if self.clip_kind == "box":
            lo, hi = np.minimum(self.lo, self.hi), np.maximum(self.lo, self.hi)
            return bool(np.all(p >= lo - tol) and np.all(p <= hi + tol))
        if self.clip_kind == "sphere":
            if not np.all(np.linalg.norm(p - np.asarray(self.lo), axis=1) <= self.radius + tol):
                return False
        if self.condition is None:
            return True
        values = iter([_leaf_truth(arrays, p, tol) for arrays in self.leaf_terms])
        return bool(np.all(_kleene(self.condition, values) >= 0))


def _evaluate(arrays, p):
    exps, coefs = arrays
    if len(coefs) == 0:
        return np.zeros(len(p))
    return np.prod(p[:, None, :] ** exps[None, :, :], axis=2) @ coefs


def _leaf_truth(arrays, p, tol: float) -> np.ndarray:
    """+1 where sign * q > 0 holds, -1 where it fails, 0 on q = 0 to tolerance (the first-order
    distance |q| / |grad q| within ``tol``: an edge drawn up to the cut is kept)."""
    q = _evaluate(arrays[0], p)
    grad = np.linalg.norm(np.stack([_evaluate(a, p) for a in arrays[1:]], axis=1), axis=1)
    return np.where(np.abs(q) <= tol * grad, 0, np.sign(q)).astype(int)


def _kleene(tree, values) -> np.ndarray:
    """The condition in three-valued logic (+1 true, -1 false, 0 unknown), leaves from
    ``values`` in left-to-right order."""
    from ..algebra.region import Leaf

    if isinstance(tree, Leaf):
        return next(values)
    parts = [_kleene(c, values) for c in tree.children]
    if tree.op == "not":
        return -parts[0]
    if tree.op == "and":
        return np.minimum(*parts)
    if tree.op == "or":
        return np.maximum(*parts)
    return -(parts[0] * parts[1])  # xor: unknown if either is


def _implicit_section(imp: Implicit, p, e, c, n):
    """(h'', h''') at y = 0 of f's normal section in the frame (e, c, n) at p: the curve
    r(y) = p + y c + h(y) n on f = 0 (in the plane of c and n). From f(r(y)) = 0:
    h' = -f_c / f_n, h'' = -H(r', r') / f_n, h''' = -(T(r', r', r') + 3 h'' H(r', n)) / f_n with
    r' = c + h' n (exact derivatives of f: no finite differences)."""
    g, hm, tm = imp.gradient(p), imp.hessian(p), imp.third(p)
    fn = np.sum(g * n, axis=1)
    h1 = -np.sum(g * c, axis=1) / fn
    r1 = c + h1[:, None] * n
    h2 = -np.einsum("ki,kij,kj->k", r1, hm, r1) / fn
    h3 = -(np.einsum("kijl,ki,kj,kl->k", tm, r1, r1, r1)
           + 3 * h2 * np.einsum("ki,kij,kj->k", r1, hm, n)) / fn
    return h2, h3


def edge_midpoints(pieces) -> np.ndarray:
    """The midpoints of the pieces' four edges, (4 x pieces, 3), in the order of _EDGES."""
    mids = np.array([[0.0, 0.5], [1.0, 0.5], [0.5, 0.0], [0.5, 1.0]])
    if not pieces:
        return np.zeros((0, 3))
    return np.concatenate([patch_point(p.cp, mids[:, 0], mids[:, 1]) for p in pieces])


def on_implicit(pieces, imp: Implicit, size: float, centres=None) -> list[Joint]:
    """The edges of the pieces that lie on f = 0 (within the clip), each as a Joint (b = -1,
    edge_b "f = 0") with: gap = largest first-order distance |f| / |grad f| at the sample points
    (an edge of degree n makes W^d f a polynomial of degree n d along it: the samples, more than
    n d, all within tolerance stand for the whole edge); angle = largest angle between the
    patch's normal Su x Sv and grad f; curvature jump = largest difference of the normal
    curvature over every tangent direction (the spectral norm of the difference of the two
    second fundamental forms in one orthonormal tangent frame: the patch's L, M, N against
    -H / |grad f| projected on the tangent plane), relative to the largest curvature seen (or
    1 / size); G3 jump = as between patches, the difference of h''' of the normal section across
    the edge (given G2, the cross direction decides: derivatives along the edge follow from the
    lower orders holding all along it). Points without a normal on either side (a cone's apex,
    where grad f = 0 too) are skipped. Only edges whose midpoint is on f are sampled (``centres``:
    :func:`edge_midpoints`, if already computed)."""
    tol = G0_TOLERANCE * max(size, 1e-300)
    names = list(_EDGES)
    centre = edge_midpoints(pieces) if centres is None else centres
    if len(centre) == 0:
        return []
    near = np.abs(imp.value((), centre)) <= tol * np.linalg.norm(imp.gradient(centre), axis=1)
    out = []
    for index in np.flatnonzero(near):  # (only the edges whose midpoint is on f, to tolerance)
        i, name = divmod(int(index), 4)
        name = names[name]
        cp = pieces[i].cp
        degree = cp.shape[1 if name.startswith("u") else 0] - 1
        t = np.linspace(0.0, 1.0, max(SAMPLES, degree * imp.degree + 3))
        pts = _edge_points(cp, name, t)
        if np.ptp(pts, axis=0).max() <= tol:
            continue  # a pole
        g = imp.gradient(pts)
        gn = np.linalg.norm(g, axis=1)
        ok = regular(cp, name, t, size) & (gn > 1e-9 * gn.max())
        if ok.sum() <= degree * imp.degree or not imp.inside_clip(pts, tol):
            continue
        t, pts, g, gn = t[ok], pts[ok], g[ok], gn[ok]
        gap = float(np.max(np.abs(imp.value((), pts)) / gn))
        if gap > tol:
            continue
        uv, _ = _EDGES[name]
        der = patch_derivatives(cp, *uv(t))
        n_p, _, _ = curvatures(der)
        nf = g / gn[:, None]
        angle = float(np.degrees(np.max(normal_angle(n_p, nf))))
        jt = Joint(i, -1, name, "f = 0", gap, angle, 0.0, size_tol=tol)
        if jt.order != "G0":
            jt.curvature_jump = _form_jump(der, n_p, imp, pts, g, gn, size)
        if jt.order == "G3":
            frame = section_frame(cp, name, t)
            _, hp = section_curvatures(cp, name, t, frame)
            _, hf = _implicit_section(imp, pts, *frame)
            scale = max(float(np.max(np.maximum(np.abs(hp), np.abs(hf)))), 1.0 / size ** 2)
            jt.g3_jump = float(np.max(np.abs(hp - hf)) / scale)
        out.append(jt)
    return out


def _form_jump(der, n_p, imp: Implicit, pts, g, gn, size: float) -> float:
    """The largest difference of normal curvature over all tangent directions, relative (see
    :func:`on_implicit`): both forms in the orthonormal frame (e, c) of the patch's tangent
    plane, f's taken on the same vectors projected on its own tangent plane, oriented by n_p."""
    su, sv = der["Su"], der["Sv"]
    e = su / np.linalg.norm(su, axis=1, keepdims=True)
    c = np.cross(n_p, e)
    big_e, big_f, big_g = (np.sum(a * b, axis=1) for a, b in ((su, su), (su, sv), (sv, sv)))
    det = big_e * big_g - big_f ** 2
    ll, mm, nn = (np.sum(der[k] * n_p, axis=1) for k in ("Suu", "Suv", "Svv"))

    def params(w):  # w = alpha Su + beta Sv (w in the tangent plane)
        a, b = np.sum(w * su, axis=1), np.sum(w * sv, axis=1)
        return (big_g * a - big_f * b) / det, (big_e * b - big_f * a) / det

    def patch_form(w1, w2):
        (a1, b1), (a2, b2) = params(w1), params(w2)
        return ll * a1 * a2 + mm * (a1 * b2 + a2 * b1) + nn * b1 * b2

    nf = g / gn[:, None]
    orient = np.sign(np.sum(nf * n_p, axis=1))
    hm = imp.hessian(pts)

    def implicit_form(w1, w2):
        w1 = w1 - np.sum(w1 * nf, axis=1)[:, None] * nf
        w2 = w2 - np.sum(w2 * nf, axis=1)[:, None] * nf
        return -orient * np.einsum("ki,kij,kj->k", w1, hm, w2) / gn

    def matrix(form):
        ee, ec, cc = form(e, e), form(e, c), form(c, c)
        return np.stack([np.stack([ee, ec], axis=1), np.stack([ec, cc], axis=1)], axis=1)

    bp, bf = matrix(patch_form), matrix(implicit_form)
    jump = np.abs(np.linalg.eigvalsh(bp - bf)).max(axis=1)
    scale = max(float(np.abs(np.linalg.eigvalsh(bp)).max()),
                float(np.abs(np.linalg.eigvalsh(bf)).max()), 1.0 / size)
    return float(jump.max() / scale)


def with_implicits(surfaces: list[list], implicits: list[Implicit], size: float
                   ) -> list[tuple[int, int, Joint]]:
    """Every patch edge lying on an implicit surface of the scene: (index of the patch surface,
    index of the implicit, the joint with its piece numbered within its surface)."""
    out = []
    for k, pieces in enumerate(surfaces):
        centres = edge_midpoints(pieces)
        out += [(k, q, jt) for q, imp in enumerate(implicits)
                for jt in on_implicit(pieces, imp, size, centres)]
    return out
