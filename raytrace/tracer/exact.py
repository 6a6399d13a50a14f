"""Rays double precision could not decide, re-solved exactly.

The kernels flag a ray (``doubt``) when a Sturm sequence on its way to the answer ended at a
non-constant gcd (a multiple or clustered root: tangent rays, rays through singular points),
or when a piece was still ill-conditioned or parity-inconsistent after the last halving, and
the certifier (solvers/certify.py) could not prove the kernel's answer anyway. For those rays
only, f(o + t d) is composed exactly over Q (a float64 origin and direction are
exact rationals), its square-free part's real roots isolated with FLINT/Arb, and the smallest
root in the clip interval taken. The result is what exact arithmetic says about the rounded
ray; the count of such rays is the ``diag.resolved`` channel.

Solid regions keep the kernel's answer (their events are not re-solved here).
"""

from __future__ import annotations

import flint
import numpy as np

from ..arrays import SceneArrays
from ..geometry.clip import clip_interval
from ..layout import SURF_REGION


def _q(x: float) -> flint.fmpq:
    num, den = float(x).as_integer_ratio()
    return flint.fmpq(num, den)


def ray_polynomial(poly, origin, direction) -> flint.fmpq_poly:
    """F(t) = poly(origin + t direction) exactly (poly: fmpq_mpoly in x, y, z)."""
    lines = [flint.fmpq_poly([_q(origin[a]), _q(direction[a])]) for a in range(3)]
    powers: list[dict[int, flint.fmpq_poly]] = [{0: flint.fmpq_poly([1])} for _ in range(3)]

    def power(axis: int, e: int) -> flint.fmpq_poly:
        table = powers[axis]
        if e not in table:
            table[e] = power(axis, e - 1) * lines[axis]
        return table[e]

    total = flint.fmpq_poly([0])
    for (i, j, k), c in zip(poly.monoms(), poly.coeffs()):
        total += power(0, int(i)) * power(1, int(j)) * power(2, int(k)) * c
    return total


def first_root(F: flint.fmpq_poly, lo: float, hi: float) -> float:
    """Smallest real root of F in (lo, hi], or inf; multiple roots count once."""
    if F.degree() < 1:
        return np.inf
    square_free = F / F.gcd(F.derivative())
    best = np.inf
    for root, _ in square_free.complex_roots():
        if root.imag != 0:  # Arb returns real roots with an exactly zero imaginary part
            continue
        t = float(root.real.mid())
        if lo < t <= hi and t < best:
            best = t
    return best


def closest_hit_exact(arrays: SceneArrays, origin, direction, tmin: float, tmax: float,
                      kernel_t: float, kernel_poly: int) -> tuple[float, int]:
    """(t, traced poly or -1): the nearest hit over the algebraic surfaces, exactly.

    A region's hit found by the kernel stays a candidate (regions are not re-solved).
    """
    best_t, best_p = np.inf, -1
    if kernel_poly >= 0 and arrays.surf_kind[arrays.poly_surface[kernel_poly]] == SURF_REGION:
        best_t, best_p = kernel_t, kernel_poly
    o = np.ascontiguousarray(origin, dtype=np.float64)
    d = np.ascontiguousarray(direction, dtype=np.float64)
    for s, fz in enumerate(arrays.factorizations):
        if fz is None or arrays.surf_kind[s] == SURF_REGION:
            continue
        t0, t1 = clip_interval(arrays.surf_clip_kind[s], arrays.surf_clip[s], o, d, tmin,
                               min(tmax, best_t))
        if not t0 < t1:
            continue
        for k, (factor, _) in enumerate(fz.factors):
            t = first_root(ray_polynomial(factor, o, d), t0, t1)
            if t < best_t:
                best_t, best_p = t, int(arrays.surf_poly_start[s]) + k
    return best_t, best_p


def resolve_batch(arrays: SceneArrays, origins, directions, tmin, tmax, t, poly, normal,
                  doubt) -> int:
    """Re-solve the rays marked in ``doubt`` exactly, updating t, poly and normal in place;
    returns how many there were."""
    from . import kernels

    rays = np.flatnonzero(doubt)
    if rays.size == 0:
        return 0
    geo = kernels.geometry_tuple(arrays)
    scratch = kernels.new_trace_scratch()
    for r in rays:
        o, d = origins[r], directions[r]
        t[r], poly[r] = closest_hit_exact(arrays, o, d, float(tmin[r]), float(tmax[r]),
                                          float(t[r]), int(poly[r]))
        if poly[r] >= 0:
            p = o + t[r] * d
            normal[r] = kernels.oriented_normal(p[0], p[1], p[2], d[0], d[1], d[2], int(poly[r]),
                                                geo, scratch)
        else:
            normal[r] = 0.0
    return int(rays.size)
