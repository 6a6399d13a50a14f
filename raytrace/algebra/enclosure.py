"""A certified bounding sphere of a closed algebraic surface, from its polynomial alone.

A user who writes a torus without a clip should not pay for it: every ray that misses the
torus would otherwise be searched along its whole length (the per-ray root bound of the
composed polynomial also bounds complex roots, so it does not shrink for misses). When f's
leading form is definite (f ~ +-|x|^d far away, as for spheres, tori, blobs and every compact
surface of even degree written as such), the real surface lies in a ball we can prove.

With c the centre (the shift that best cancels the degree d-1 form of f(c + x): for a
sphere or torus anywhere, exactly its centre), g(x) = f(c + x) = sum_k g_k(x), each g_k
homogeneous of degree k. Every x is rho w with rho = |x|_inf and w on the surface of the
cube [-1, 1]^3, and g(rho w) = sum_k g_k(w) rho^k. On a cell of a cube face, interval
arithmetic (every operation rounded outwards) gives lo_k <= g_k(w); where lo_d > 0,
g(rho w) >= L(rho) = sum_k lo_k rho^k, and L > 0 for every rho > R once all coefficients of
L(R + s) are positive. The sphere's radius is the largest R |w| over the cells; the cells
that decide it are split a few times. A definite leading form is proved by lo_d > 0 on
every cell (or the same for -f); anything else (odd degree, cylinders, cones, planes,
hyperboloids) gets no sphere and keeps the per-ray root bound.

The sphere is used as the surface's clip where the scene gives none or one that holds it
(scene/build.py): no real root lies outside it, so the roots found are the same, and rays
that miss it cost a box test. Its tightness matters little (the tilted torus of issue 13 at
640x480 renders 3% slower in a clip sphere of 2.25 than of 2.05, 10% at 2.5), its cost does:
it is built for every plain surface of even degree, so the refinement stops early.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .poly import Polynomial, coefficient_fraction, constant, from_terms, gens

#: cells along each edge of a cube face (6 n^2 direction cells); a power of two keeps the
#: cell edges exact doubles
CELLS_PER_EDGE = 8
#: rounds of splitting the cells whose bound is within REFINE_FRACTION of the largest
REFINE_ROUNDS = 24
REFINE_FRACTION = 0.97
MAX_SPLIT = 128
REFINE_GAIN = 0.001
#: rounds of splitting the cells where the leading form is not yet proved positive
DEFINITE_ROUNDS = 6
MAX_DEFINITE_SPLIT = 2048
#: bisection steps of each cell's radius (to 2^-24 of Fujiwara's bound)
BISECTIONS = 24
#: polynomials of higher degree or more terms get no sphere (the interval sums cost terms x
#: cells and the radius bisection degree^2 x cells: degree 20 takes about 0.1 s)
MAX_DEGREE = 24
MAX_TERMS = 600
#: the sphere used is this much larger than the proved radius, so the kernels' rounded
#: ray-sphere test (geometry/clip.py) cannot cut a root just inside the proved one: a root
#: then lies at least sqrt(2e-3) r inside the chord's ends in t, and the test's rounding is
#: about eps |o - c| for a ray from o, so rays from up to ~1e12 radii away are safe
RADIUS_MARGIN = 1e-3

_DOWN, _UP = -np.inf, np.inf


@dataclass(frozen=True)
class Enclosure:
    """Every real zero of the polynomial lies strictly inside this sphere."""

    centre: tuple[float, float, float]
    radius: float


def bounding_sphere(poly: Polynomial) -> Enclosure | None:
    """A sphere holding the real zero set of ``poly``, or None where none is proved (the
    leading form is not definite, the polynomial is too large, or the bound overflows).
    Remembered per polynomial (animations and the viewer rebuild the same scene)."""
    key = str(poly)
    if key not in _REMEMBERED:
        if len(_REMEMBERED) >= 64:
            _REMEMBERED.pop(next(iter(_REMEMBERED)))
        _REMEMBERED[key] = _bounding_sphere(poly)
    return _REMEMBERED[key]


_REMEMBERED: dict[str, Enclosure | None] = {}


def _bounding_sphere(poly: Polynomial) -> Enclosure | None:
    d = int(poly.total_degree())
    if d < 2 or d % 2 or d > MAX_DEGREE or len(poly.coeffs()) > MAX_TERMS:
        return None
    try:
        if d == 2:
            quadric = _quadric_sphere(poly)
            if quadric is not None:
                return quadric
        centre = _centre(poly, d)
        x, y, z = gens()
        shifted = poly.compose(*(v + constant(c) for v, c in zip((x, y, z), centre)))
        radius = _radius(shifted, d)
    except OverflowError:  # a coefficient beyond double precision: no sphere
        return None
    if radius is None or not math.isfinite(radius):
        return None
    return Enclosure(centre=tuple(float(c) for c in centre),
                     radius=float(radius) * (1.0 + RADIUS_MARGIN))


def _quadric_sphere(poly: Polynomial) -> Enclosure | None:
    """The sphere of a quadric with a definite quadratic form, in closed form (the cell
    bound costs about 9 ms a surface, and scenes of thousands of spheres are common), or
    None to leave it to the cells (an indefinite or nearly singular form, no real points).

    f(x) = x^T A x + b . x + c; with x0 (doubles) near -A^-1 b / 2 and g(x) = f(x0 + x) =
    x^T A x + b' . x + c' (b' = 2 A x0 + b, c' = f(x0), exact), every mu with A - mu I
    positive definite (proved by its leading minors, in exact rationals) gives
    g(x) >= mu |x|^2 - beta |x| + c' for beta >= |b'|: a real zero has |x| <= R, the larger
    root (beta + sqrt(beta^2 - 4 mu c')) / (2 mu), every square root rounded up."""
    a = [[Fraction(0)] * 3 for _ in range(3)]
    b = [Fraction(0)] * 3
    c = Fraction(0)
    for m, value in zip(poly.monoms(), poly.coeffs()):
        m, value = tuple(int(e) for e in m), coefficient_fraction(value)
        if sum(m) == 0:
            c = value
        elif sum(m) == 1:
            b[m.index(1)] = value
        elif 2 in m:
            a[m.index(2)][m.index(2)] = value
        else:
            i, j = (k for k in range(3) if m[k] == 1)
            a[i][j] = a[j][i] = value / 2
    if a[0][0] < 0:  # f ~ -|x|^2: bound -f instead
        a = [[-v for v in row] for row in a]
        b, c = [-v for v in b], -c
    fa = np.array([[float(v) for v in row] for row in a])
    eig = np.linalg.eigvalsh(fa)
    if not np.all(np.isfinite(eig)) or not eig[0] > 1e-12 * eig[2]:
        return None
    mu = Fraction(float(eig[0]) * (1.0 - 1e-6))
    m = [[a[i][j] - (mu if i == j else 0) for j in range(3)] for i in range(3)]
    minor2 = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    minor3 = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
              - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
              + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    if not (m[0][0] > 0 and minor2 > 0 and minor3 > 0):
        return None
    x0 = np.linalg.solve(fa, -0.5 * np.array([float(v) for v in b]))
    if not np.all(np.isfinite(x0)):
        return None
    x0 = [Fraction(float(v)) for v in x0]
    b1 = [2 * sum(a[i][j] * x0[j] for j in range(3)) + b[i] for i in range(3)]
    c1 = sum(a[i][j] * x0[i] * x0[j] for i in range(3) for j in range(3)) \
        + sum(b[i] * x0[i] for i in range(3)) + c
    beta = _sqrt_up(sum(v * v for v in b1))
    disc = beta * beta - 4 * mu * c1
    if disc <= 0:
        return None  # (no real point, or one: the cells decide)
    radius = _float_up((beta + _sqrt_up(disc)) / (2 * mu))
    if not math.isfinite(radius):
        return None
    return Enclosure(centre=tuple(float(v) for v in x0), radius=radius * (1.0 + RADIUS_MARGIN))


def _sqrt_up(q: Fraction) -> Fraction:
    """A double >= sqrt(q), as a Fraction."""
    r = math.sqrt(_float_up(q))
    while Fraction(r) * Fraction(r) < q:
        r = math.nextafter(r, math.inf)
    return Fraction(r)


def _float_up(q: Fraction) -> float:
    """The least double >= q (inf beyond double range)."""
    try:
        r = float(q)
    except OverflowError:
        return math.inf
    while math.isfinite(r) and Fraction(r) < q:
        r = math.nextafter(r, math.inf)
    return r


def _forms(poly: Polynomial) -> dict[int, list[tuple[tuple[int, int, int], Fraction]]]:
    forms: dict[int, list] = {}
    for m, c in zip(poly.monoms(), poly.coeffs()):
        forms.setdefault(sum(m), []).append((tuple(int(e) for e in m),
                                             coefficient_fraction(c)))
    return forms


def _centre(poly: Polynomial, d: int) -> list[Fraction]:
    """The shift c (exact doubles) that best cancels the degree d-1 form of f(c + x):
    f_{d-1} + sum_i c_i df_d/dx_i = 0 in the least-squares sense."""
    forms = _forms(poly)
    lead = from_terms(dict(forms[d]))
    below = {m: float(c) for m, c in forms.get(d - 1, [])}
    columns = [_forms(lead.derivative(v)).get(d - 1, []) for v in ("x", "y", "z")]
    monoms = sorted(set(below) | {m for col in columns for m, _ in col})
    if not monoms:
        return [Fraction(0)] * 3
    a = np.zeros((len(monoms), 3))
    row = {m: i for i, m in enumerate(monoms)}
    for j, col in enumerate(columns):
        for m, c in col:
            a[row[m], j] = float(c)
    b = -np.array([below.get(m, 0.0) for m in monoms])
    scale = max(np.abs(a).max(), 1e-300)
    c, *_ = np.linalg.lstsq(a / scale, b / scale, rcond=None)
    if not np.all(np.isfinite(c)) or np.abs(c).max() > 1e150:
        return [Fraction(0)] * 3
    return [Fraction(float(v)) for v in c]


# -- interval arithmetic on numpy arrays, every result rounded outwards ---------------------

def _dn(v):
    return np.nextafter(v, _DOWN)


def _up(v):
    return np.nextafter(v, _UP)


def _mul(alo, ahi, blo, bhi):
    p = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    return _dn(p.min(axis=0)), _up(p.max(axis=0))


def _powers(lo, hi, top: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """[lo, hi]^e for e = 0..top (tight for intervals holding 0: even powers from 0)."""
    out = [(np.ones_like(lo), np.ones_like(hi))]
    mag_hi = np.maximum(np.abs(lo), np.abs(hi))
    mag_lo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    plo, phi = np.ones_like(lo), np.ones_like(hi)
    for e in range(1, top + 1):
        plo, phi = _dn(plo * mag_lo), _up(phi * mag_hi)  # |x|^e, both ends >= 0
        if e % 2 == 0:
            out.append((plo, phi))
        else:  # odd: the sign follows x
            elo = np.where(lo >= 0, plo, -phi)
            ehi = np.where(hi <= 0, -plo, phi)
            out.append((elo, ehi))
    return out


def _radius(g: Polynomial, d: int) -> float | None:
    """The proved radius about the origin of g's real zeros, or None.

    Each x is rho w with rho = |x|_inf and w on the cube's surface, so g(rho w) =
    sum_k g_k(w) rho^k >= L(rho) = sum_k lo_k rho^k for w in a cell of a face, lo_k the
    lower end of g_k's interval over the cell. L > 0 beyond R once every coefficient of
    L(R + s) is positive (then no s >= 0 is a root); R is bisected per cell on that test,
    which holds for every larger R too, and the sphere's radius is the largest R |w| over
    the cells. The cells that decide it are split again, a few times, to tighten it."""
    forms = [[(m, _dn(float(c)), _up(float(c))) for m, c in _forms(g).get(k, [])]
             for k in range(d + 1)]
    n = CELLS_PER_EDGE
    edges = np.linspace(-1.0, 1.0, n + 1)  # exact: n is a power of two
    a_lo, b_lo = (np.tile(v.ravel(), 6) for v in np.meshgrid(edges[:-1], edges[:-1],
                                                               indexing="ij"))
    a_hi, b_hi = (np.tile(v.ravel(), 6) for v in np.meshgrid(edges[1:], edges[1:],
                                                               indexing="ij"))
    face = np.repeat(np.arange(6), n * n)  # axis = face // 2, side = -1 or +1
    lead_at_x = sum(float(c) for m, c in _forms(g).get(d, []) if m[0] == d)
    if lead_at_x == 0:
        return None  # g_d(1, 0, 0) = 0: not definite
    if lead_at_x < 0:  # f ~ -|x|^d: bound -g instead
        forms = [[(m, -b, -a) for m, a, b in f] for f in forms]
    cells = (face, a_lo, a_hi, b_lo, b_hi)
    lo = _form_lower_bounds(forms, *cells)
    for _ in range(DEFINITE_ROUNDS):  # split the cells where g_d > 0 is not yet proved
        fails = ~(lo[d] > 0)
        if not fails.any() or fails.sum() > MAX_DEFINITE_SPLIT:
            break
        children = _split(tuple(v[fails] for v in cells))
        child_lo = _form_lower_bounds(forms, *children)
        cells = tuple(np.concatenate([v[~fails], c]) for v, c in zip(cells, children))
        lo = [np.concatenate([v[~fails], c]) for v, c in zip(lo, child_lo)]
    if not np.all(lo[d] > 0):
        return None  # not proved definite (or not definite)
    bound = _cell_bounds(lo, *cells[1:])
    last = np.inf
    for _ in range(REFINE_ROUNDS):
        if bound is None:
            return None
        split = bound > REFINE_FRACTION * bound.max()
        if split.sum() > MAX_SPLIT or (_ and bound.max() > (1 - REFINE_GAIN) * last):
            break  # (or the last split gained too little to go on)
        last = float(bound.max())
        children = _split(tuple(v[split] for v in cells))
        lo = _form_lower_bounds(forms, *children)
        if not np.all(lo[d] > 0):
            return None
        child_bound = _cell_bounds(lo, *children[1:])
        if child_bound is None:
            return None
        cells = tuple(np.concatenate([v[~split], c]) for v, c in zip(cells, children))
        bound = np.concatenate([bound[~split], child_bound])
    if bound is None:
        return None
    top = float(bound.max())
    return top if math.isfinite(top) else None


def _split(cells):
    """Each cell (face, a_lo, a_hi, b_lo, b_hi) cut into its four quarters (exact: the
    cells are dyadic)."""
    f, al, ah, bl, bh = cells
    am, bm = 0.5 * (al + ah), 0.5 * (bl + bh)
    return (np.concatenate([f] * 4), np.concatenate([al, am, al, am]),
            np.concatenate([am, ah, am, ah]), np.concatenate([bl, bl, bm, bm]),
            np.concatenate([bm, bm, bh, bh]))


def _cell_bounds(lo, a_lo, a_hi, b_lo, b_hi) -> np.ndarray | None:
    """Per cell, a proved radius: its reach in rho times the largest |w| over it (rounded
    up: sqrt(1 + a^2 + b^2) at its far corner)."""
    reach = _cell_reach(lo)
    if reach is None:
        return None
    a2 = _up(np.maximum(a_lo * a_lo, a_hi * a_hi))
    b2 = _up(np.maximum(b_lo * b_lo, b_hi * b_hi))
    return _up(reach * _up(np.sqrt(_up(_up(1.0 + a2) + b2))))


def _form_lower_bounds(forms, face, a_lo, a_hi, b_lo, b_hi) -> list[np.ndarray]:
    """Per cell, a lower bound of each form g_k over the cell's w (interval arithmetic: each
    monomial's interval from its coordinates' power intervals, summed). Naive intervals
    overestimate by the order of the cell's size; a centred (Taylor) form, tried, tightened
    the radius less than a split does and cost more per cell."""
    d = len(forms) - 1
    axis, side = face // 2, np.where(face % 2 == 0, -1.0, 1.0)
    first = np.where(axis == 0, 1, 0)  # the face's a axis (b is the remaining one)
    coords = []
    for i in range(3):  # coordinate i of w: the face's +-1, or a, or b
        c_lo = np.where(axis == i, side, np.where(first == i, a_lo, b_lo))
        c_hi = np.where(axis == i, side, np.where(first == i, a_hi, b_hi))
        coords.append(_powers(c_lo, c_hi, d))
    out = []
    for k in range(d + 1):
        total = np.zeros(face.size)
        for m, clo, chi in forms[k]:
            plo, phi = _mul(*coords[0][m[0]], *coords[1][m[1]])
            plo, phi = _mul(plo, phi, *coords[2][m[2]])
            total = _dn(total + _dn(np.minimum(np.minimum(clo * plo, clo * phi),
                                               np.minimum(chi * plo, chi * phi))))
        out.append(total)
    return out


def _cell_reach(lo: list[np.ndarray]) -> np.ndarray | None:
    """Per cell, an R beyond which L(rho) = sum_k lo_k rho^k stays positive (lo_d > 0):
    bisected in plain doubles, then proved with every rounding against it."""
    d = len(lo) - 1
    table = np.array(lo)  # (d + 1, cells)
    comb = np.array([[math.comb(k, j) for k in range(d + 1)] for j in range(d + 1)],
                    dtype=np.float64)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        # Fujiwara's bound holds every positive root (only terms below zero can make one)
        upper = 2.0 * np.max((np.maximum(-table[:d], 0.0) / table[d]) **
                             (1.0 / (d - np.arange(d)))[:, None], axis=0) + 1e-300
        for _ in range(64):  # the bound holds L's roots, not always its derivatives'
            ok = _shift_positive_estimate(table, comb, upper)
            if ok.all():
                break
            upper = np.where(ok, upper, 2.0 * upper + 1e-300)
        if not np.all(np.isfinite(upper)):
            return None
        lower = np.zeros_like(upper)
        for _ in range(BISECTIONS):
            mid = 0.5 * (lower + upper)
            ok = _shift_positive_estimate(table, comb, mid)
            upper = np.where(ok, mid, upper)
            lower = np.where(ok, lower, mid)
        for _ in range(8):  # prove it, widening the few that rounding leaves unproved
            proved = _shift_positive(lo, upper)
            if proved.all():
                return upper
            upper = np.where(proved, upper, upper * 1.001 + 1e-300)
    return None


def _shift_positive_estimate(table: np.ndarray, comb: np.ndarray, r: np.ndarray) -> np.ndarray:
    """:func:`_shift_positive` in plain doubles (for the bisection only)."""
    d = table.shape[0] - 1
    powers = np.cumprod(np.concatenate([np.ones((1, r.size)), np.broadcast_to(r, (d, r.size))]),
                        axis=0)
    j, k = np.indices((d + 1, d + 1))
    terms = comb[:, :, None] * table[None] * powers[np.maximum(k - j, 0)]
    return np.all(np.where((k >= j)[:, :, None], terms, 0.0).sum(axis=1) > 0, axis=0)


def _shift_positive(lo: list[np.ndarray], r: np.ndarray) -> np.ndarray:
    """Per cell, whether every coefficient of sum_k lo_k (r + s)^k in s is > 0, each
    rounded down: the coefficient of s^j is sum_{k>=j} C(k, j) lo_k r^(k-j)."""
    d = len(lo) - 1
    powers_lo, powers_hi = [np.ones_like(r)], [np.ones_like(r)]
    for _ in range(d):
        powers_lo.append(_dn(powers_lo[-1] * r))
        powers_hi.append(_up(powers_hi[-1] * r))
    ok = np.ones(r.size, dtype=bool)
    for j in range(d + 1):
        total = np.zeros_like(r)
        for k in range(j, d + 1):
            c = float(math.comb(k, j))  # exact below 2^53 (degrees up to 56)
            scaled = _dn(lo[k] * c)
            term = _dn(scaled * np.where(scaled >= 0, powers_lo[k - j], powers_hi[k - j]))
            total = _dn(total + term)
        ok &= total > 0
    return ok
