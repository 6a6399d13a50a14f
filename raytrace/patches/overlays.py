"""The geometry of control-structure overlays: a patch's control net as points and edges, its
convex hull's edges, sizes in pixels, and the exact surfaces that draw them.

``scene/parse_overlays.py`` reads the ``overlay = {...}`` key of a patch surface and calls these.
Edges are cylinders of revolution (``constructions.revolution``: exact rational pieces for the
patch tracer, 4 flat sub-patches each). Points are algebraic spheres (:func:`sphere_terms`, the
Sturm tracer), because a sphere of rational patches needs about 1,800 sub-patches at the
refinement's flatness, and the box-overlap search of many of them took 20 s for 16 spheres.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from . import constructions as cons
from . import curves as cv
from .pack import Piece


def grid_net(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A tensor-product net (m, n, 3) -> (its points (m n, 3), its edges (E, 2) as point
    indices: every row and every column of the net as a polygon)."""
    m, n = points.shape[:2]
    index = np.arange(m * n).reshape(m, n)
    edges = [np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], axis=1),
             np.stack([index[:-1, :].ravel(), index[1:, :].ravel()], axis=1)]
    return points.reshape(-1, 3).astype(np.float64), np.concatenate(edges)


def polyline_net(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A control polygon (n, 3) -> (its points, its n - 1 edges)."""
    n = len(points)
    return (np.asarray(points, dtype=np.float64).reshape(-1, 3),
            np.stack([np.arange(n - 1), np.arange(1, n)], axis=1).astype(np.int64))


def triangle_net(rows: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A triangular net (rows of n + 1, n, ..., 1 points) -> (points, edges): each small
    triangle P(k, i) P(k, i + 1) P(k + 1, i) of the net contributes its three sides."""
    start = np.cumsum([0] + [len(r) for r in rows])
    edges = set()
    for k in range(len(rows) - 1):
        for i in range(len(rows[k]) - 1):
            a, b, c = start[k] + i, start[k] + i + 1, start[k + 1] + i
            edges.update({(a, b), (a, c), (b, c)})
    pts = np.concatenate([np.asarray(r, dtype=np.float64).reshape(-1, 3) for r in rows])
    return pts, np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)


def piece_nets(pieces: list[Piece]) -> tuple[np.ndarray, np.ndarray]:
    """The control nets of rational Bezier pieces (positions: weights divided out) as one set
    of points and edges; a triangle piece's collapsed edge repeats one point (drawn once)."""
    pts, edges = [], []
    offset = 0
    for piece in pieces:
        cp = piece.cp[..., :3] / piece.cp[..., 3:]
        p, e = grid_net(cp)
        pts.append(p)
        edges.append(e + offset)
        offset += len(p)
    return unique_net(np.concatenate(pts), np.concatenate(edges))


def unique_net(points: np.ndarray, edges: np.ndarray,
               tolerance: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Points that coincide (to ``tolerance`` of the net's size) merged, edges of length zero
    and repeated edges dropped (shared piece borders, collapsed triangle edges)."""
    size = max(float(np.ptp(points, axis=0).max()), 1e-300)
    key = np.round(points / (tolerance * size * 1e3)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    e = np.sort(inverse[edges], axis=1)
    e = np.unique(e[e[:, 0] != e[:, 1]], axis=0)
    # renumber in the order the points first appear
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return points[first[order]], rank[e].reshape(-1, 2)


def hull_edges(points: np.ndarray) -> np.ndarray:
    """The edges (E, 2) of the convex hull of ``points`` (indices): the edges between two
    facets that are not coplanar (a quadrilateral face draws its 4 sides, not a diagonal). A
    flat set gives its convex polygon, a collinear one its two extreme points."""
    pts = np.asarray(points, dtype=np.float64)
    size = max(float(np.ptp(pts, axis=0).max()), 1e-300)
    eps = 1e-9 * size
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if sv[1] <= eps:  # collinear: the extreme points along the line
        t = centred @ vt[0]
        return np.array([[int(np.argmin(t)), int(np.argmax(t))]], dtype=np.int64)
    if sv[2] <= eps:  # flat: the convex polygon in the plane (monotone chain)
        xy = centred @ vt[:2].T
        order = sorted(range(len(xy)), key=lambda i: (xy[i, 0], xy[i, 1]))

        def chain(idx: list[int]) -> list[int]:
            out: list[int] = []
            for i in idx:
                while len(out) >= 2 and _cross2(xy[out[-2]], xy[out[-1]], xy[i]) <= eps * size:
                    out.pop()
                out.append(i)
            return out

        ring = chain(order)[:-1] + chain(order[::-1])[:-1]
        return np.array([[a, b] for a, b in zip(ring, ring[1:] + ring[:1])], dtype=np.int64)
    faces = _hull_faces(pts, eps)
    normals = {}
    for f in faces:
        a, b, c = pts[list(f)]
        n = np.cross(b - a, c - a)
        normals[f] = n / np.linalg.norm(n)
    sides: dict[tuple[int, int], list] = {}
    for f in faces:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            sides.setdefault((min(a, b), max(a, b)), []).append(normals[f])
    edges = [e for e, ns in sides.items() if len(ns) != 2 or float(ns[0] @ ns[1]) < 1 - 1e-9]
    return np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)


def _cross2(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _hull_faces(pts: np.ndarray, eps: float) -> list[tuple[int, int, int]]:
    """Outward-oriented triangles of the convex hull of points spanning 3-D (incremental)."""
    n = len(pts)
    i0 = 0
    i1 = int(np.argmax(np.linalg.norm(pts - pts[i0], axis=1)))
    line = pts[i1] - pts[i0]
    i2 = int(np.argmax(np.linalg.norm(np.cross(pts - pts[i0], line), axis=1)))
    normal = np.cross(line, pts[i2] - pts[i0])
    i3 = int(np.argmax(np.abs((pts - pts[i0]) @ normal)))
    inside = pts[[i0, i1, i2, i3]].mean(axis=0)
    faces: list[tuple[int, int, int]] = []

    def add(a: int, b: int, c: int) -> None:
        nrm = np.cross(pts[b] - pts[a], pts[c] - pts[a])
        faces.append((a, b, c) if (pts[a] - inside) @ nrm > 0 else (a, c, b))

    for f in ((i0, i1, i2), (i0, i1, i3), (i0, i2, i3), (i1, i2, i3)):
        add(*f)
    for p in range(n):
        if p in (i0, i1, i2, i3):
            continue
        visible = []
        for f in faces:
            a, b, c = pts[list(f)]
            nrm = np.cross(b - a, c - a)
            if (pts[p] - a) @ nrm > eps * np.linalg.norm(nrm):
                visible.append(f)
        if not visible:
            continue
        directed = {(f[k], f[(k + 1) % 3]) for f in visible for k in range(3)}
        horizon = [(a, b) for a, b in directed if (b, a) not in directed]
        faces = [f for f in faces if f not in visible]
        faces += [(a, b, p) for a, b in horizon]
    return faces


def knot_lines(pieces: list[Piece]) -> tuple[np.ndarray, np.ndarray]:
    """The distinct u and v values of the pieces' borders (sorted): a B-spline's distinct
    knots in its normalized domain, a single patch's 0 and 1."""
    dom = np.array([p.domain for p in pieces], dtype=np.float64)
    out = []
    for cols in (dom[:, :2], dom[:, 2:]):
        values = np.unique(cols)
        keep = np.concatenate([[True], np.diff(values) > 1e-12 * max(1.0, np.ptp(values))])
        out.append(values[keep])
    return out[0], out[1]


def world_per_pixel(camera, image_height: int, point) -> float:
    """World units one pixel spans at ``point``: ``2 z tan(fov / 2) / height`` for a
    perspective camera, with z the point's depth along the view direction (its distance in
    front of the camera), and ``camera.height / height`` for an orthographic one. (fov is the
    vertical field of view, as the camera rays use it.)"""
    if camera.projection == "orthographic":
        return camera.height / image_height
    eye = np.asarray(camera.position, dtype=np.float64)
    forward = np.asarray(camera.look_at, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    depth = float((np.asarray(point, dtype=np.float64) - eye) @ forward)
    # (behind the camera nothing is seen; the distance keeps the size positive)
    depth = depth if depth > 0 else float(np.linalg.norm(np.asarray(point) - eye))
    return 2.0 * depth * math.tan(math.radians(camera.fov) / 2.0) / image_height


def world_sizes(value: float, pixels: bool, at: np.ndarray, centre: np.ndarray | None,
                camera, image_height: int) -> np.ndarray:
    """A size for each point of ``at``: ``value`` world units, or ``value`` pixels converted
    by :func:`world_per_pixel` at ``centre`` (the same for all) or, centre None, at each."""
    if not pixels:
        return np.full(len(at), float(value))
    where = [centre] * len(at) if centre is not None else at
    return np.array([value * world_per_pixel(camera, image_height, p) for p in where])


def edge_midpoints(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The midpoint of each edge (E, 2) of a net."""
    return 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])


def net_centre(points: np.ndarray) -> np.ndarray:
    """The centre of the net's bounding box (where a size in pixels is measured)."""
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def sphere_terms(centre, radius: float) -> dict[tuple[int, int, int], Fraction]:
    """The exact terms of (x - a)^2 + (y - b)^2 + (z - c)^2 - r^2, an algebraic sphere for the
    Sturm tracer: {(i, j, k): coefficient of x^i y^j z^k}. The centre is taken as the shortest
    decimal of each float (0.8 is 4/5, as a scene's decimals are read), the radius to 9
    significant digits."""
    a, b, c = (Fraction(repr(float(v))) for v in centre)
    r = Fraction(f"{float(radius):.9g}")
    return {(2, 0, 0): Fraction(1), (0, 2, 0): Fraction(1), (0, 0, 2): Fraction(1),
            (1, 0, 0): -2 * a, (0, 1, 0): -2 * b, (0, 0, 1): -2 * c,
            (0, 0, 0): a * a + b * b + c * c - r * r}


def cylinder_pieces(a, b, radius: float) -> list[Piece]:
    """The open cylinder of ``radius`` about the segment a-b: 4 exact rational pieces, a line
    parallel to the axis turned about it (S_u x S_v points outwards)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    k = (b - a) / np.linalg.norm(b - a)
    side = np.cross(k, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 0.5:
        side = np.cross(k, [0.0, 1.0, 0.0])
    side *= radius / np.linalg.norm(side)
    return cons.revolution(cv.line(b + side, a + side), a, k, 360.0)


def net_pieces(points: np.ndarray, edges: np.ndarray, edge_radii: np.ndarray) -> list[Piece]:
    """The cylinders of a net's edges (``edge_radii[e]`` each; edges shorter than a hundredth
    of their radius skipped)."""
    pieces = []
    for (i, j), r in zip(edges, edge_radii):
        if np.linalg.norm(points[j] - points[i]) > 1e-2 * r:
            pieces += cylinder_pieces(points[i], points[j], float(r))
    return numbered(pieces)


def numbered(pieces: list[Piece]) -> list[Piece]:
    """The pieces numbered 0, 1, ... in their order (what id.patch shows on them)."""
    return [Piece(p.cp, p.domain, p.kind, patch=k) for k, p in enumerate(pieces)]

