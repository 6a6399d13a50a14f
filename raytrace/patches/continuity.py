"""Geometric continuity between adjacent patches (seed 001, "continuity"): G0, G1 or G2.

Two pieces of a surface are adjacent when one of the four boundary edges of each coincides
(as point sets, in either direction, to 1e-9 of the surface's size). Along the shared edge,
sampled at 33 points: G0 gap = largest distance between the two sides; G1 angle = largest
angle between their normals (orientation ignored: a flipped parameterization is still G1);
G2 jump = largest difference of the normal curvature in the direction across the edge,
relative to the largest curvature seen there. Poles (edges collapsed to a point) are skipped:
they join no neighbour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bezier import curvatures, patch_derivatives, patch_point

SAMPLES = 33
G0_TOLERANCE = 1e-9  # relative to the surface's size
G1_TOLERANCE_DEGREES = 1e-4
G2_TOLERANCE = 1e-4  # relative curvature jump

# the four edges of the unit square: (u(t), v(t)) and the inward direction
_EDGES = {
    "u=0": (lambda t: (np.zeros_like(t), t), (1.0, 0.0)),
    "u=1": (lambda t: (np.ones_like(t), t), (-1.0, 0.0)),
    "v=0": (lambda t: (t, np.zeros_like(t)), (0.0, 1.0)),
    "v=1": (lambda t: (t, np.ones_like(t)), (0.0, -1.0)),
}


@dataclass
class Joint:
    a: int  # piece indices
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
        return "G2"

    size_tol: float = 0.0


def _edge_points(cp, name, t):
    uv, _ = _EDGES[name]
    u, v = uv(t)
    return patch_point(cp, u, v)  # (the same bits as patch_derivatives' S, a sixth of the work)


def _normal_curvature_across(cp, name, t):
    """Unit normals and the normal curvature across the edge (direction into the patch,
    perpendicular to the edge in the tangent plane)."""
    uv, (du, dv) = _EDGES[name]
    u, v = uv(t)
    der = patch_derivatives(cp, u, v)
    n, _, _ = curvatures(der)
    along = der["Sv"] if name.startswith("u") else der["Su"]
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
    pairs = set()
    for x, (a, b, c) in enumerate(keys):
        for da in (-1, 0, 1):
            for db in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    for y in grid.get((a + da, b + db, c + dc), ()):
                        if y > x and np.linalg.norm(midpoints[x] - midpoints[y]) <= reach:
                            pairs.add((x, y))
    return sorted(pairs)


def joints(pieces, size: float) -> list[Joint]:
    """Every pair of pieces sharing an edge, with its continuity measures."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    tol = G0_TOLERANCE * max(size, 1e-300)
    edges = []
    for i, p in enumerate(pieces):
        for name in _EDGES:
            pts = _edge_points(p.cp, name, t)
            if np.ptp(pts, axis=0).max() <= tol:
                continue  # a pole
            edges.append((i, name, pts))
    out = []
    for x, y in _candidate_pairs([pts[SAMPLES // 2] for _, _, pts in edges], 1e3 * tol):
        i, ni, pi = edges[x]
        j, nj, pj = edges[y]
        if i == j:
            continue
        flip = None
        if np.max(np.linalg.norm(pi - pj, axis=1)) <= 1e3 * tol:
            flip = False
        elif np.max(np.linalg.norm(pi - pj[::-1], axis=1)) <= 1e3 * tol:
            flip = True
        if flip is None:
            continue
        tj = 1.0 - t if flip else t
        gap = float(np.max(np.linalg.norm(_edge_points(pieces[j].cp, nj, tj) - pi, axis=1)))
        na, ka = _normal_curvature_across(pieces[i].cp, ni, t)
        nb, kb = _normal_curvature_across(pieces[j].cp, nj, tj)
        cos = np.clip(np.abs(np.sum(na * nb, axis=1)), 0.0, 1.0)
        angle = float(np.degrees(np.max(np.arccos(cos))))
        # across the edge the inward directions are opposite: curvature in a common
        # direction flips sign with the normal's orientation
        same = np.sign(np.sum(na * nb, axis=1))
        jump = np.abs(ka - same * kb)
        scale = np.maximum(np.maximum(np.abs(ka), np.abs(kb)).max(), 1.0 / size)
        out.append(Joint(i, j, ni, nj, gap, angle, float(np.nanmax(jump) / scale),
                         size_tol=tol))
    return out


def report(pieces, size: float) -> list[str]:
    """Lines `raytrace info` prints: one per adjacent pair, then a summary."""
    lines = []
    counts: dict[str, int] = {}
    for jt in joints(pieces, size):
        counts[jt.order] = counts.get(jt.order, 0) + 1
        lines.append(f"    piece {jt.a} {jt.edge_a} ~ piece {jt.b} {jt.edge_b}: {jt.order} "
                     f"(gap {jt.gap:.1e}, angle {jt.angle_degrees:.3g} deg, curvature jump "
                     f"{jt.curvature_jump:.2g})")
    summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "no shared edges"
    return [f"  continuity: {summary}"] + lines
