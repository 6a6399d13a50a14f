"""Swept surfaces and tubes: a profile carried along a path, kept normal to it.

S(u, s) = C(s) + R(s) Q(u): the profile Q (a curve drawn in its own plane, z = 0 being the
plane and the local z axis its normal) is turned by the frame R(s), whose third column is the
path's unit tangent T(s), and moved to the path point C(s). R is the rotation-minimizing frame
(double reflection, Wang et al. 2008) started from the smallest rotation taking z to T(0); for
a path in a plane through the profile's x axis, as the seed's triangle swept along
z = 8s, y = sin(pi s) - 1, that is exactly the rotation about x of the notes' worked example.

Neither a rotation-minimizing frame nor a general path is rational, so C(s) and R(s) are
interpolated by polynomials (degree 7 at Chebyshev points, on as many equal spans of s as it
takes) until the surface is within ``SWEEP_TOLERANCE`` of the scene size of the true sweep at
every check point; the tensor product with the profile's exact Bezier segments is then exact
for that interpolant. The error reached is reported by `raytrace info`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .bezier import bernstein
from .bezier import interpolate_bernstein as _span_fit
from .curves import Curve, arc
from .pack import Piece

SWEEP_TOLERANCE = 1e-9  # relative to the surface's size
_DEGREE = 7
_MAX_SPANS = 256

PathFn = Callable[[np.ndarray], np.ndarray]  # s in [0, 1] -> points (n, 3)


class SweepError(ValueError):
    """A path or profile a sweep cannot use."""


def _tangents(path: PathFn, s: np.ndarray, tangent: PathFn | None = None) -> np.ndarray:
    if tangent is not None:  # exact unit tangents (a Bezier segment's hodograph)
        return tangent(s)
    h = 1e-6
    lo = np.clip(s - h, 0.0, 1.0)
    hi = np.clip(s + h, 0.0, 1.0)
    d = (path(hi) - path(lo)) / (hi - lo)[:, None]
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm <= 1e-12 * max(1.0, float(np.abs(path(s)).max()))):
        raise SweepError("the path stops (zero tangent); it needs a direction everywhere")
    return d / norm[:, None]


def _start_frame(t0: np.ndarray) -> np.ndarray:
    """The smallest rotation taking z to t0 (a half turn about x when t0 = -z)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, t0)
    s = np.linalg.norm(axis)
    c = float(z @ t0)
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def _reflection(v: np.ndarray) -> np.ndarray:
    """The reflections I - 2 v v^T / (v . v), (n, 3, 3); the identity where v = 0."""
    c = np.einsum("ij,ij->i", v, v)
    scale = np.divide(2.0, c, out=np.zeros_like(c), where=c > 0)
    return np.eye(3)[None] - scale[:, None, None] * v[:, :, None] * v[:, None, :]


def _carried(r0: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """r_1 .. r_(n-1) of the double reflection method from r_0 along the points x and unit
    tangents t (n, 3). Each step is r_(i+1) = H2_i H1_i r_i, where H1_i reflects in the
    bisector plane of x_i x_(i+1) and H2_i takes H1_i t_i to t_(i+1): neither depends on r, so
    all the steps are built at once and chained by a prefix product in log2(n) batched matrix
    products (a Python loop of 4096 small steps took 0.1-0.3 s a call, several seconds a tube
    under tracemalloc)."""
    v1 = x[1:] - x[:-1]
    h1 = _reflection(v1)
    v2 = t[1:] - np.einsum("nij,nj->ni", h1, t[:-1])
    steps = _reflection(v2) @ h1  # (n - 1, 3, 3): step i takes r_i to r_(i+1)
    steps[~np.any(v1 != 0, axis=1)] = np.eye(3)  # a repeated point: the frame stays
    span = 1
    while span < len(steps):  # prefix: steps[i] becomes step i @ ... @ step 0
        steps[span:] = steps[span:] @ steps[:-span]
        span *= 2
    return steps @ r0


def rmf(path: PathFn, s: np.ndarray, steps: int = 4096,
        start: np.ndarray | None = None, normal: np.ndarray | None = None,
        tangent: PathFn | None = None) -> np.ndarray:
    """Rotation-minimizing frames (n, 3, 3) at sorted parameters s (columns: r, t x r, t),
    started from the smallest rotation taking z to the first tangent or, given ``start``,
    from that vector made normal to it (to carry a frame on from the previous segment).

    A path in a plane of unit ``normal`` has them in closed form: r = a n + b (t x n) with a,
    b constant (no torsion, so the frame turns with the tangent in the plane). ``tangent``:
    the path's unit tangents, if known exactly (else central differences)."""
    if normal is not None:
        t = _tangents(path, np.asarray(s, dtype=np.float64), tangent)
        t0 = _tangents(path, np.array([0.0]), tangent)[0]
        r0 = _start_frame(t0)[:, 0] if start is None else start - (start @ t0) * t0
        r0 = r0 / np.linalg.norm(r0)
        a, b = float(r0 @ normal), float(r0 @ np.cross(t0, normal))
        rr = a * normal[None, :] + b * np.cross(t, normal[None, :])
        rr /= np.linalg.norm(rr, axis=1, keepdims=True)
        return np.stack([rr, np.cross(t, rr), t], axis=2)
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, steps + 1), s]))
    x = path(grid)
    t = _tangents(path, grid, tangent)
    r = np.empty((len(grid), 3))
    r[0] = _start_frame(t[0])[:, 0]
    if start is not None:
        r0 = start - (start @ t[0]) * t[0]
        if np.linalg.norm(r0) > 1e-9 * np.linalg.norm(start):
            r[0] = r0 / np.linalg.norm(r0)
    r[1:] = _carried(r[0], x, t)
    idx = np.searchsorted(grid, s)
    rr, tt = r[idx], t[idx]
    rr = rr - np.sum(rr * tt, axis=1, keepdims=True) * tt
    rr /= np.linalg.norm(rr, axis=1, keepdims=True)
    return np.stack([rr, np.cross(tt, rr), tt], axis=2)


def sweep(profile: Curve, path: PathFn, size: float,
          scale: Callable[[np.ndarray], np.ndarray] | None = None,
          start: np.ndarray | None = None,
          normal: np.ndarray | None = None,
          tangent: PathFn | None = None) -> tuple[list[Piece], float]:
    """Pieces of the swept surface and the largest deviation from the true sweep found. With
    ``scale`` (s -> (n,) factors), the profile is also scaled by scale(s) at the path point
    C(s) (a tube whose radius is a number of pixels at each point's own depth); ``start``:
    the frame's first axis at s = 0, ``normal``: the plane of a planar path (see :func:`rmf`)."""
    cheb = 0.5 - 0.5 * np.cos(np.pi * (np.arange(_DEGREE + 1) + 0.5) / (_DEGREE + 1))
    check = (np.arange(4 * _DEGREE) + 0.5) / (4 * _DEGREE)
    spans = 1
    while True:
        edges = np.linspace(0.0, 1.0, spans + 1)
        nodes = (edges[:-1, None] + np.diff(edges)[:, None] * cheb[None]).ravel()
        probes = (edges[:-1, None] + np.diff(edges)[:, None] * check[None]).ravel()
        both = np.concatenate([nodes, probes])
        order = np.argsort(both)
        frames = np.empty((len(both), 3, 3))
        frames[order] = rmf(path, both[order], start=start, normal=normal, tangent=tangent)
        if scale is not None:
            frames *= scale(both)[:, None, None]
        points = path(both)
        fn, fp = frames[:len(nodes)], frames[len(nodes):]
        pn, pp = points[:len(nodes)], points[len(nodes):]
        # per span: Bernstein coefficients of C(s) and R(s), checked at the probes
        k = _DEGREE + 1
        c_fit = [_span_fit(pn[i * k:(i + 1) * k], cheb) for i in range(spans)]
        r_fit = [_span_fit(fn[i * k:(i + 1) * k], cheb) for i in range(spans)]
        err = 0.0
        bc = bernstein(_DEGREE, check)  # (probes per span, degree + 1)
        reach = max(float(np.abs(seg[:, :3] / seg[:, 3:]).max()) for seg in profile.segments)
        for i in range(spans):
            sel = slice(i * len(check), (i + 1) * len(check))
            c_err = np.abs(bc @ c_fit[i] - pp[sel]).max()
            r_err = np.abs(np.einsum("pk,kab->pab", bc, r_fit[i]) - fp[sel]).max()
            err = max(err, c_err + 3 * reach * r_err)
        if err <= SWEEP_TOLERANCE * size or spans >= _MAX_SPANS:
            break
        spans *= 2
    pieces = []
    for i in range(spans):
        for j, seg in enumerate(profile.segments):
            w = seg[:, 3]
            q = seg[:, :3] / w[:, None]  # profile control points in the local frame
            # H_ab = w_a (C_b + R_b q_a), W_ab = w_a
            pts = c_fit[i][None, :, :] + np.einsum("bxy,ay->abx", r_fit[i], q)
            cp = np.concatenate([pts * w[:, None, None], np.broadcast_to(
                w[:, None, None], pts.shape[:2] + (1,))], axis=-1)
            lo, hi = profile.breaks[j], profile.breaks[j + 1]
            pieces.append(Piece(cp, (lo, hi, edges[i], edges[i + 1]),
                                patch=len(pieces)))
    return pieces, err


def path_size(path: PathFn) -> float:
    """The extent of a path (and its distance from the origin), sampled at 257 points: the
    scale its fitting tolerance is relative to."""
    pts = path(np.linspace(0.0, 1.0, 257))
    return float(max(np.ptp(pts, axis=0).max(), np.abs(pts).max(), 1e-300))


def sweep_size(profile: Curve, path: PathFn) -> float:
    """The scale of a sweep: the path's size plus the profile's farthest control point."""
    return path_size(path) + max(float(np.abs(s[:, :3] / s[:, 3:]).max())
                                 for s in profile.segments)


def curve_path(curve: Curve) -> PathFn:
    return lambda s: curve.point(np.clip(s, 0.0, 1.0))


def tube(curve: Curve, radius: float, size: float,
         scale: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[list[Piece], float]:
    """The tube of the given radius around a curve: a circle swept along it (along its exact
    path when it has one, an expression curve's), its radius times scale(s) if given."""
    circle = arc([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], radius, [1.0, 0.0, 0.0], 360.0)
    return sweep(circle, curve.exact or curve_path(curve), size, scale)


def expression_path(fx: Callable, fy: Callable, fz: Callable) -> PathFn:
    def path(s):
        s = np.asarray(s, dtype=np.float64)
        out = np.stack([np.broadcast_to(f(s), s.shape) for f in (fx, fy, fz)], axis=-1)
        if not np.all(np.isfinite(out)):
            raise SweepError("the path is not finite everywhere on s in [0, 1]")
        return out
    return path

