"""The geometry of control-structure overlays: a patch's control net as points and edges, and
the exact rational pieces of the spheres and cylinders that draw it.

``scene/parse_overlays.py`` reads the ``overlay = {...}`` key of a patch surface and calls these;
the spheres and cylinders are surfaces of revolution (``constructions.revolution``), so they are
exact and traced by the patch tracer like any other patch.
"""

from __future__ import annotations

import math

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


def sphere_pieces(centre, radius: float) -> list[Piece]:
    """The sphere as 8 exact rational biquadratic pieces: a half circle from the north to the
    south pole turned about the vertical axis (S_u x S_v points outwards)."""
    c = np.asarray(centre, dtype=np.float64)
    half = cv.arc(c, [1.0, 0.0, 0.0], radius, [0.0, 0.0, 1.0], 180.0)
    return cons.revolution(half, c, [0.0, 0.0, 1.0], 360.0)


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


def net_pieces(points: np.ndarray, edges: np.ndarray, edge_radii: np.ndarray,
               joint_radii: np.ndarray | None) -> list[Piece]:
    """The cylinders of a net's edges (``edge_radii[e]`` each; edges shorter than a hundredth
    of their radius skipped), with a sphere of ``joint_radii[i]`` at every point unless None
    (round ends and corners when the control points are not drawn)."""
    pieces = []
    for (i, j), r in zip(edges, edge_radii):
        if np.linalg.norm(points[j] - points[i]) > 1e-2 * r:
            pieces += cylinder_pieces(points[i], points[j], float(r))
    if joint_radii is not None:
        for p, r in zip(points, joint_radii):
            pieces += sphere_pieces(p, float(r))
    return numbered(pieces)


def point_pieces(points: np.ndarray, radii: np.ndarray) -> list[Piece]:
    """A sphere of ``radii[i]`` at every point; id.patch numbers the spheres from 0."""
    pieces = []
    for k, (p, r) in enumerate(zip(points, radii)):
        pieces += [Piece(s.cp, s.domain, s.kind, patch=k) for s in sphere_pieces(p, float(r))]
    return pieces


def numbered(pieces: list[Piece]) -> list[Piece]:
    """The pieces numbered 0, 1, ... in their order (what id.patch shows on them)."""
    return [Piece(p.cp, p.domain, p.kind, patch=k) for k, p in enumerate(pieces)]

