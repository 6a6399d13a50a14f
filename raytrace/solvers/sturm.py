"""Real roots of a univariate polynomial on (0, 1] by Sturm sequences, in fixed-size arrays.

A polynomial is an ascending coefficient array ``p[0] + p[1] s + ... + p[n] s^n``. The kernels
assume the caller reparameterized the interval of interest to [0, 1] (better conditioned than
[t0, t1] for large t) and work in scratch arrays the caller owns, so they allocate nothing.

* The Sturm sequence p0 = g, p1 = g', p_{k+1} = -rem(p_{k-1}, p_k) is built with every member
  scaled to max-norm about 1 by a power of two (exact, and positive, so signs are kept). A
  remainder within ``STURM_ZERO_ULPS`` times its running error estimate is zero: the
  sequence then ends at gcd(g, g') and still counts *distinct* roots (multiple roots included).
* The smallest root is isolated by bisection on sign-change counts, then refined by
  bracketed Newton when g changes sign across the isolating interval (odd multiplicity);
  otherwise (tangent rays) count bisection goes on until g clearly changes sign or the counts
  turn to noise, and a double root is refined on gcd(g, g') or g', where it is simple.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from .. import config
from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)

MAXD = config.MAX_DEGREE
_TRIM = config.TRIM_RELATIVE
_ZERO = config.STURM_ZERO_ULPS
_NEAR = config.STURM_NEAR_FACTOR
_EPS = np.finfo(np.float64).eps


@njit(cache=True)
def new_scratch():
    """Scratch arrays for one thread: Sturm sequence rows and their degrees."""
    return np.zeros((MAXD + 2, MAXD + 2)), np.zeros(MAXD + 2, dtype=np.int64)


def _binomials(n: int) -> np.ndarray:
    table = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        table[i, 0] = 1.0
        for k in range(1, i + 1):
            table[i, k] = table[i - 1, k - 1] + table[i - 1, k]
    return table


#: C(i, k) as floats (exact up to degree 40: C(40, 20) < 2^53)
_BINOMIAL = _binomials(MAXD + 1)


@njit(cache=True, inline="always")
def certainly_no_root(g, n):
    """True when g provably has no root in [0, 1]: every Bernstein coefficient of g on [0, 1]
    has the same sign, beyond its rounding error (g lies in their convex hull).

    A cheap exact filter in front of the Sturm sequence: most rays that miss, and most shadow
    rays, end here. False says nothing (the Sturm sequence decides).
    """
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
    tol = 4.0 * (n + 1) * _EPS * size
    sign = 0.0
    for k in range(n + 1):
        b = 0.0  # b_k = sum_i C(k, i) / C(n, i) g_i
        for i in range(k + 1):
            b += _BINOMIAL[k, i] / _BINOMIAL[n, i] * g[i]
        if abs(b) <= tol:
            return False
        if sign == 0.0:
            sign = b
        elif (b > 0.0) != (sign > 0.0):
            return False
    return True


@njit(cache=True, inline="always")
def bernstein_row_margin(g, n, row):
    """How far every Bernstein coefficient of g on [0, 1] stays from zero beyond its rounding
    error ``tol``, when all have one sign: min |b_k| - tol (> 0); else -1.0. The coefficients
    are left in row[0..n] for :func:`bernstein_split`.

    :func:`certainly_no_root` with the margin kept: the caller compares it with the error
    bound of g's own coefficients (tracer/roots.py: the composition's), so that a polynomial
    computed with cancellation is culled only where the proof holds for the exact one.

    By n + 1 divisions and n (n + 1) / 2 additions instead of (n + 1) (n + 2) / 2 of each:
    a_i = g_i / C(n, i), then b_k = sum_i C(k, i) a_i by Pascal's rule (n rounds of
    b_k += b_(k-1), k from the top). Each b_k is a sum of at most k + 1 terms
    C(k, i) a_i (|C(k, i) a_i| <= |g_i|) through at most k additions on any term's path, so
    its rounding error is below (k + 1) eps/2 sum |g_i|, inside the same ``tol``."""
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
        row[i] = g[i] / _BINOMIAL[n, i]
    for r in range(1, n + 1):
        for k in range(n, r - 1, -1):
            row[k] += row[k - 1]
    tol = 4.0 * (n + 1) * _EPS * size
    sign = 0.0
    least = np.inf
    mixed = False
    for k in range(n + 1):
        b = row[k]
        if abs(b) <= tol:
            mixed = True
        elif sign == 0.0:
            sign = b
        elif (b > 0.0) != (sign > 0.0):
            mixed = True
        least = min(least, abs(b))
    return -1.0 if mixed else least - tol


@njit(cache=True, inline="always")
def _bernstein_verdict(c, n, bound):
    """1 if the Bernstein coefficients c[0..n] all keep one sign by more than ``bound`` (no
    root on the piece), -1 if the end ones (the polynomial's values at the piece's ends)
    have opposite signs by more than it (a root inside), else 0."""
    if not (c[0] > bound or c[0] < -bound):
        return 0
    positive = c[0] > 0.0
    if (c[n] > bound or c[n] < -bound) and (c[n] > 0.0) != positive:
        return -1
    for k in range(1, n + 1):
        if not ((c[k] > bound) if positive else (c[k] < -bound)):
            return 0
    return 1


@njit(cache=True, inline="always")
def _halve(src, n, left, right):
    """The Bernstein coefficients src[0..n] on [0, 1] split at 1/2 (de Casteljau): left and
    right get those of the two halves (src untouched unless it is right)."""
    for i in range(n + 1):
        right[i] = src[i]
    for r in range(1, n + 1):
        left[r - 1] = right[0]
        for i in range(n + 1 - r):
            right[i] = 0.5 * (right[i] + right[i + 1])
    left[n] = right[0]


@njit(cache=True)
def bernstein_split(g, n, err, rows, depth):
    """Where the Bernstein filter on [0, 1] fails, the same test on the halves, quarters, ...
    down to 2^-depth, by de Casteljau at each midpoint: 1 if every piece provably has no root
    (so g has none on [0, 1]), -1 if some piece's end values provably differ in sign (g has
    a root in (0, 1)), 0 if undecided. Misses that pass near a surface (a torus's hole) fail
    the filter on the whole ray and end here without a Sturm sequence; shadow rays that
    cross a surface twice get their proof of a root here.

    ``rows[0, 0..n]``: g's Bernstein coefficients on [0, 1], as :func:`bernstein_row_margin`
    leaves them. ``err`` bounds the error of every Bernstein coefficient of g against the
    exact polynomial's (the composition's, tracer/roots.py). To it come the conversion's
    rounding (``tol`` of :func:`bernstein_row_margin`: 4 (n + 1) eps sum |g_i|) and, per level,
    the rounding of de Casteljau's averages: a sub-piece's coefficient is n nested averages
    0.5 (x + y) of its parent's, each rounded by at most eps/2 of max(|x|, |y|) <= sum |g_i|
    (every Bernstein coefficient is a convex combination of g's scaled ones, and the exact
    sub-piece coefficients are the same averages of the exact parent's, so the errors carried
    in do not grow); n eps/2 sum |g_i| a level, taken 4 times over. ``rows``: (2 depth + 1,
    n + 1) or larger scratch (depth k's two pieces in rows 2k - 1, 2k)."""
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
    if not 1e-280 < size < 1e300:  # (no underflow in the halvings, no overflow in the sums)
        return 0
    bound = 4.0 * (n + 1) * _EPS * size + err
    step = 2.0 * n * _EPS * size
    # depth-first over the binary tree of pieces: ``path`` bit k - 1 set when the piece at
    # depth k is its parent's right half
    k = 0
    path = 0
    row = 0
    while True:
        verdict = _bernstein_verdict(rows[row], n, bound + k * step)
        if verdict < 0:
            return -1
        if verdict == 0:
            if k == depth:
                return 0
            _halve(rows[row], n, rows[2 * k + 1], rows[2 * k + 2])
            k += 1
            row = 2 * k - 1
            continue
        # this piece is clear: on to the next right sibling up the tree
        while k > 0 and (path >> (k - 1)) & 1:
            path &= ~(1 << (k - 1))
            k -= 1
        if k == 0:
            return 1
        path |= 1 << (k - 1)
        row = 2 * k


@njit(cache=True, inline="always")
def _sign_changes_beyond(c, n, bound):
    """Sign changes of c[0..n] when every coefficient is beyond ``bound`` in magnitude, else
    -1 (some sign is not known)."""
    if not (c[0] > bound or c[0] < -bound):
        return -1
    positive = c[0] > 0.0
    changes = 0
    for k in range(1, n + 1):
        if c[k] > bound:
            now = True
        elif c[k] < -bound:
            now = False
        else:
            return -1
        if now != positive:
            changes += 1
            positive = now
    return changes


@njit(cache=True)
def bernstein_isolate(g, n, err, rows, depth):
    """The roots of g on [0, 1] counted by Descartes' rule on Bernstein coefficients, on the
    halves, quarters, ... down to 2^-depth (the pieces and bounds of :func:`bernstein_split`).

    A piece whose Bernstein coefficients all keep their signs beyond the bound and change
    sign once holds exactly one root of the exact polynomial (Descartes' rule for the
    Bernstein basis: the roots in (0, 1), with multiplicity, are the sign changes less an
    even number), and none with no change. Returns (verdict, count, a, b):

    * (1, 0, ...) every piece has no root (:func:`bernstein_split`'s 1: the same pieces and
      bounds decide it);
    * (2, count, a, b) every piece is decided, ``count`` simple roots in all, and (a, b] is
      the interval where the bisection of :func:`first_root` on exact Sturm counts stops:
      the largest of the dyadic intervals holding the first root that holds no other;
    * (0, 0, ...) undecided (some piece at depth ``depth`` is not): the caller builds the
      Sturm sequence.

    ``rows`` as for :func:`bernstein_split` (rows[0]: g's Bernstein coefficients on [0, 1])."""
    size = 0.0
    for i in range(n + 1):
        size += abs(g[i])
    if not 1e-280 < size < 1e300:
        return 0, 0, 0.0, 0.0
    bound = 4.0 * (n + 1) * _EPS * size + err
    step = 2.0 * n * _EPS * size
    k = 0
    path = 0
    row = 0
    count = 0
    first_path = 0
    first_k = 0
    shared = -1  # the longest common path prefix of the first root's piece with a later one's
    while True:
        changes = _sign_changes_beyond(rows[row], n, bound + k * step)
        if changes == 1:
            if count == 0:
                first_path, first_k = path, k
            else:
                c = 0
                while c < min(k, first_k) and ((path >> c) & 1) == ((first_path >> c) & 1):
                    c += 1
                shared = max(shared, c)
            count += 1
        elif changes != 0:
            if k == depth:
                return 0, 0, 0.0, 0.0
            _halve(rows[row], n, rows[2 * k + 1], rows[2 * k + 2])
            k += 1
            row = 2 * k - 1
            continue
        while k > 0 and (path >> (k - 1)) & 1:
            path &= ~(1 << (k - 1))
            k -= 1
        if k == 0:
            break
        path |= 1 << (k - 1)
        row = 2 * k
    if count == 0:
        return 1, 0, 0.0, 0.0
    a = 0.0
    w = 1.0
    for i in range(shared + 1):  # the first root's ancestor at depth shared + 1
        w *= 0.5
        if (first_path >> i) & 1:
            a += w
    return 2, count, a, a + w


@njit(cache=True)
def isolated_first_root(g, n, a, b):
    """The smallest root of g on (0, 1] as :func:`first_root` finds it, given the interval
    (a, b] its bisection stops at (:func:`bernstein_isolate`): the same bisection points
    and the same bracketed Newton, so the same bits, without the Sturm sequence. -2.0 where
    that path would not be the one :func:`first_root` takes (a bisection point or an end
    where g rounds to 0, or no sign change across (a, b]): the caller builds the sequence."""
    n = trim_degree(g, n)
    if n <= 0:
        return -2.0
    lo, hi = 0.0, 1.0
    while hi - lo > b - a:  # the bisection points first_root would evaluate its counts at
        mid = 0.5 * (lo + hi)
        if _horner(g, n, mid) == 0.0:
            return -2.0
        if b <= mid:
            hi = mid
        else:
            lo = mid
    ga = _horner(g, n, a)
    gb = _horner(g, n, b)
    if gb == 0.0 or ga == 0.0 or (ga > 0.0) == (gb > 0.0):
        return -2.0
    return _refine_bracketed(g, n, a, b, ga)


@njit(cache=True, inline="always")
def _horner(p, n, s):
    v = p[n]
    for i in range(n - 1, -1, -1):
        v = v * s + p[i]
    return v


@njit(cache=True, inline="always")
def _horner_d(p, n, s):
    v = p[n]
    dv = 0.0
    for i in range(n - 1, -1, -1):
        dv = dv * s + v
        v = v * s + p[i]
    return v, dv


@njit(cache=True, inline="always")
def trim_degree(p, n):
    """Degree of ``p`` after dropping leading coefficients negligible on [0, 1]; -1 if p ~ 0."""
    norm = 0.0
    for i in range(n + 1):
        a = abs(p[i])
        if a > norm:
            norm = a
    if norm == 0.0:
        return -1
    while n > 0 and abs(p[n]) <= _TRIM * norm:
        n -= 1
    return n


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE bits of a float64 as an int64 (a bit cast, no conversion)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.int64))
    return types.int64(types.float64), codegen


@intrinsic
def _bits_float(typingctx, x):
    """The float64 whose IEEE bits are the int64 x."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.float64))
    return types.float64(types.int64), codegen


@njit(cache=True, inline="always")
def _normalize(row, n):
    """Scale to max-norm in [0.5, 1) by a power of two and return the factor: exact, so every
    sign is kept and seq[0] vanishes exactly where g does.

    The factor is 2^-e for frexp's e, read off the exponent bits where norm is a normal
    number below 2^1022 (2^-e is then normal too): libm's frexp and ldexp, twice per member
    of every Sturm sequence, were a sixth of building one."""
    norm = 0.0
    for i in range(n + 1):
        a = abs(row[i])
        if a > norm:
            norm = a
    if norm == 0.0:
        return 1.0
    biased = (_float_bits(norm) >> 52) & 0x7FF  # norm = 1.f 2^(biased - 1023)
    if 1 <= biased <= 2044:
        scale = _bits_float((2045 - biased) << 52)  # 2^(1022 - biased) = 2^-e
    else:
        _, e = math.frexp(norm)
        scale = math.ldexp(1.0, -e)
    for i in range(n + 1):
        row[i] *= scale
    return scale


@njit(cache=True)
def build_sturm(g, n, seq, degs):
    """Fill ``seq`` with the Sturm sequence of ``g`` (degree n >= 1); return its length.

    A remainder is zero when every coefficient is within ``STURM_ZERO_ULPS`` x degree ulps of
    the size of the terms that produced it. This local test was measured against a running
    error bound carried through the whole sequence: the running bound declared false common
    factors, hence lost roots, far more often; the local test can miss an exact double root
    next to other roots (a grazing ray), which costs at most a silhouette pixel.

    So the test's near misses are reported: ``degs[-1]`` is set to 1 when a remainder kept as
    non-zero was within ``STURM_NEAR_FACTOR`` of the zero test (a root pair or a multiple root
    closer than double precision resolves: the count may be off by a double root), else 0.
    The tracer re-solves such rays exactly."""
    degs[degs.shape[0] - 1] = 0
    for i in range(n + 1):
        seq[0, i] = g[i]
    degs[0] = n
    _normalize(seq[0], n)
    for i in range(n):
        seq[1, i] = (i + 1) * seq[0, i + 1]
    degs[1] = n - 1
    _normalize(seq[1], n - 1)
    m = 2
    while degs[m - 1] > 0:
        a = seq[m - 2]
        da = degs[m - 2]
        b = seq[m - 1]
        db = degs[m - 1]
        r = seq[m]
        for i in range(da + 1):
            r[i] = a[i]
        qmax = 0.0
        bmax = 0.0
        for j in range(db + 1):
            bmax = max(bmax, abs(b[j]))
        for i in range(da, db - 1, -1):
            q = r[i] / b[db]
            qmax = max(qmax, abs(q))
            for j in range(db):
                r[i - db + j] -= q * b[j]
            r[i] = 0.0
        tol = _ZERO * n * _EPS * (1.0 + qmax * bmax)
        dr = db - 1
        while dr >= 0 and abs(r[dr]) <= tol:
            r[dr] = 0.0
            dr -= 1
        if dr < 0:
            break  # zero remainder: seq[m-1] is gcd(g, g'), g has multiple roots
        rmax = 0.0
        for i in range(dr + 1):
            rmax = max(rmax, abs(r[i]))
            r[i] = -r[i]
        if rmax <= _NEAR * tol:
            degs[degs.shape[0] - 1] = 1
        degs[m] = dr
        _normalize(r, dr)
        m += 1
    return m


@njit(cache=True)
def _taylor(p, n, s, k):
    """Coefficient of (x - s)^k in p (k-th derivative at s over k!), by repeated deflation."""
    # b holds the running synthetic-division quotient; at most MAXD + 2 coefficients
    b = np.empty(n + 1)
    for i in range(n + 1):
        b[i] = p[i]
    deg = n
    for _ in range(k):
        # divide by (x - s): quotient into b[1..deg] shifted down
        acc = b[deg]
        for i in range(deg - 1, -1, -1):
            acc, b[i] = acc * s + b[i], acc
        deg -= 1
        if deg < 0:
            return 0.0
    return _horner(b, deg, s)


@njit(cache=True)
def sign_changes(seq, degs, m, s):
    """Sign changes of the Sturm sequence just right of ``s`` (zeros skipped).

    When g has multiple roots the sequence ends at D = gcd(g, g') and every member vanishes
    at a root of D. There each member p_i = D q_i is counted by its k-th Taylor coefficient
    (k = the root's multiplicity in D), which has the sign of q_i times a common factor, and
    p_0 is dropped: exactly the count of the square-free sequence q_i, so V(a) - V(b) counts
    the distinct roots in (a, b] even when a bisection point lands on a multiple root.
    """
    last_deg = degs[m - 1]
    if last_deg > 0 and _horner(seq[m - 1], last_deg, s) == 0.0:
        k = np.int64(1)  # (not a literal: Numba would compile _taylor once more for it)
        while k < last_deg and _taylor(seq[m - 1], last_deg, s, k) == 0.0:
            k += 1
        count = 0
        last = 0.0
        for i in range(1, m):
            v = _taylor(seq[i], degs[i], s, k)
            if v != 0.0:
                if last != 0.0 and (v > 0.0) != (last > 0.0):
                    count += 1
                last = v
        return count
    count = 0
    last = 0.0
    for i in range(m):
        v = _horner(seq[i], degs[i], s)
        if v != 0.0:
            if last != 0.0 and (v > 0.0) != (last > 0.0):
                count += 1
            last = v
    return count


@njit(cache=True)
def _refine_bracketed(g, n, a, b, ga):
    """Root of g in [a, b] where g(a) and g(b) differ in sign: Newton kept inside the bracket."""
    x = 0.5 * (a + b)
    for _ in range(200):
        fx, dfx = _horner_d(g, n, x)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (ga > 0.0):
            a = x
        else:
            b = x
        if b - a <= 2.0 * _EPS * max(abs(a), abs(b)) or b - a <= 1e-300:
            return 0.5 * (a + b)
        step_ok = dfx != 0.0
        if step_ok:
            xn = x - fx / dfx
            step_ok = a < xn < b and abs(xn - x) < 0.5 * (b - a)
        if step_ok:
            if abs(xn - x) <= 4.0 * _EPS * abs(x):
                return xn  # converged: Newton's step is down to the last few ulps
            x = xn
        else:
            x = 0.5 * (a + b)
    return x


@njit(cache=True)
def _noise(g, n, s):
    """A bound on the rounding error of evaluating g at s by Horner."""
    size = 0.0
    for i in range(n, -1, -1):
        size = size * abs(s) + abs(g[i])
    return 16.0 * (n + 1) * _EPS * size


@njit(cache=True)
def _split_point(g, n, a, b):
    """The midpoint of (a, b), moved off it if it is exactly a root of g.

    Counts at an exact root are fragile (every member may vanish at a multiple root, and
    rounding decides which side a vanishing middle member falls on), so bisection never
    evaluates them there; a moved point still halves the interval well enough.
    """
    mid = 0.5 * (a + b)
    if _horner(g, n, mid) == 0.0:
        mid += 0.0078125 * (b - a)
    return mid


@njit(cache=True)
def _next_root(g, n, seq, degs, m, lo, vlo, hi, vhi, refine=True):
    """Smallest root in (lo, hi] given the sign-change counts there.

    Returns (root or -1.0, next_lo, v_next_lo): where a search for the next root starts.
    Without ``refine`` a root bracketed by a sign change of g is returned as the end of its
    isolating interval (enough to know it exists: shadow rays).
    """
    while vlo - vhi > 0:
        a, va, b, vb = lo, vlo, hi, vhi
        # isolate the smallest root: bisect until (a, b] holds exactly one
        while va - vb > 1 and b - a > 4.0 * _EPS * b:
            mid = _split_point(g, n, a, b)
            vm = sign_changes(seq, degs, m, mid)
            if va - vm >= 1:
                b, vb = mid, vm
            else:
                a, va = mid, vm
        ga = _horner(g, n, a)
        gb = _horner(g, n, b)
        if gb == 0.0:
            return b, b, vb
        if ga != 0.0 and (ga > 0.0) != (gb > 0.0):
            if not refine:
                return b, b, vb
            return _refine_bracketed(g, n, a, b, ga), b, vb
        root = _unbracketed_root(g, n, seq, degs, m, a, va, b, vb)
        # a root without a sign change is real only where g is lost in rounding noise;
        # elsewhere rounding in the sequence made the count up: search on past it
        if abs(_horner(g, n, root)) > 64.0 * _noise(g, n, root):
            lo, vlo = b, vb
            continue
        # the next search starts where g is clearly non-zero again, past the noise zone
        step = 4.0 * _EPS * max(root, 1e-290)
        x = max(b, root + step)
        while x < hi and abs(_horner(g, n, x)) <= _noise(g, n, x):
            step *= 2.0
            x = root + step
        if x >= hi:
            return root, hi, vhi
        return root, x, sign_changes(seq, degs, m, x)
    return -1.0, hi, vhi


@njit(cache=True)
def _clear_sign_change(g, n, a, ga, b, gb):
    """g(a) and g(b) differ in sign, and neither is within g's rounding noise."""
    return ((ga > 0.0) != (gb > 0.0) and abs(ga) > _noise(g, n, a)
            and abs(gb) > _noise(g, n, b))


@njit(cache=True)
def _unbracketed_root(g, n, seq, degs, m, a, va, b, vb):
    """The root counted in (a, b] where g does not change sign across (a, b].

    An even-multiplicity root (a tangent ray), roots closer than double precision resolves,
    a count that rounding made up (the caller checks), or a simple root next to an end that
    is numerically a multiple root (g there is rounding noise of the wrong sign). Bisect on
    the counts: as soon as g changes sign across the part that holds the root, it is a simple
    root, refined as one. The counts stop being consistent only inside a rounding-noise zone;
    there the root is refined on D = gcd(g, g') or on g', where a double root is simple (full
    precision, where g itself is good only to sqrt(eps)).
    """
    a0, b0 = a, b
    ga = _horner(g, n, a)
    while b - a > 4.0 * _EPS * b:
        mid = _split_point(g, n, a, b)
        vm = sign_changes(seq, degs, m, mid)
        gm = _horner(g, n, mid)
        if va - vm >= 1:
            b, vb = mid, vm
            if _clear_sign_change(g, n, a, ga, b, gm):
                return _refine_bracketed(g, n, a, b, ga)
        elif vm - vb >= 1:
            a, va, ga = mid, vm, gm
            gb = _horner(g, n, b)
            if _clear_sign_change(g, n, a, ga, b, gb):
                return _refine_bracketed(g, n, a, b, ga)
        else:
            break
    # widen [a, b] to the edges of the noise zone (bisection inside it wanders), then refine
    # on D = gcd(g, g') or, when rounding hid the gcd, on g' = seq[1] (scaled by a power of
    # two): a double root of g is a simple root of both
    w = max(b - a, 4.0 * _EPS * b)
    while a > a0 and abs(_horner(g, n, a)) <= _noise(g, n, a):
        w *= 2.0
        a = max(a0, b - w)
    while b < b0 and abs(_horner(g, n, b)) <= _noise(g, n, b):
        w *= 2.0
        b = min(b0, a + w)
    for k in (m - 1, 1):
        if degs[k] > 0:
            pa = _horner(seq[k], degs[k], a)
            pb = _horner(seq[k], degs[k], b)
            if pb == 0.0:
                return b
            if pa != 0.0 and (pa > 0.0) != (pb > 0.0):
                return _refine_bracketed(seq[k], degs[k], a, b, pa)
    return 0.5 * (a + b)


@njit(cache=True)
def first_root(g, n, seq, degs):
    """(smallest root in (0, 1] or -1.0, distinct real roots in (0, 1], square-free).

    ``square-free`` is False when the sequence ended at a non-constant gcd(g, g'): g has a
    multiple root, and the count (of distinct roots) need not have the parity of the sign
    change between the ends.
    """
    n = trim_degree(g, n)
    if n <= 0:
        return -1.0, 0, True
    m = build_sturm(g, n, seq, degs)
    simple = degs[m - 1] == 0
    v0 = sign_changes(seq, degs, m, 0.0)
    v1 = sign_changes(seq, degs, m, 1.0)
    if v0 - v1 <= 0:
        return -1.0, 0, simple
    return _next_root(g, n, seq, degs, m, 0.0, v0, 1.0, v1, np.bool_(True))[0], v0 - v1, simple


@njit(cache=True)
def has_root(g, n, seq, degs):
    """Whether g has a real root in (0, 1] (shadow rays need no refinement).

    A sign change between the ends settles it; otherwise the roots the Sturm count claims are
    searched as for ``first_root``, so a count made up by rounding casts no shadow.
    """
    n = trim_degree(g, n)
    if n <= 0:
        return False
    if g[0] != 0.0:
        s1 = 0.0
        for i in range(n + 1):
            s1 += g[i]
        if s1 == 0.0 or (s1 > 0.0) != (g[0] > 0.0):
            return True
    m = build_sturm(g, n, seq, degs)
    v0 = sign_changes(seq, degs, m, 0.0)
    v1 = sign_changes(seq, degs, m, 1.0)
    if v0 - v1 <= 0:
        return False
    return _next_root(g, n, seq, degs, m, 0.0, v0, 1.0, v1, np.bool_(False))[0] >= 0.0


@njit(cache=True)
def all_roots(g, n, seq, degs, out):
    """Distinct roots of g in (0, 1], ascending, into ``out`` (as many as fit).

    Returns (roots stored, distinct roots Sturm counts, square-free) - the last two as
    :func:`first_root`. A root the count claims but the search rejects as made up by
    rounding (see ``_next_root``) is not stored, so the first value can be the smaller.
    """
    n = trim_degree(g, n)
    if n <= 0:
        return 0, 0, True
    m = build_sturm(g, n, seq, degs)
    simple = degs[m - 1] == 0
    v0 = sign_changes(seq, degs, m, 0.0)
    v1 = sign_changes(seq, degs, m, 1.0)
    lo, vlo = 0.0, v0
    count = 0
    while count < out.shape[0] and vlo - v1 > 0:
        r, lo, vlo = _next_root(g, n, seq, degs, m, lo, vlo, 1.0, v1, np.bool_(True))
        if r < 0.0:
            break
        out[count] = r
        count += 1
    return count, max(v0 - v1, 0), simple


def _as_coefficients(coefficients) -> np.ndarray:
    g = np.ascontiguousarray(coefficients, dtype=np.float64)
    if g.ndim != 1 or g.size == 0:
        raise ValueError("coefficients must be a non-empty 1-D array, constant term first")
    if g.size - 1 > MAXD:
        raise ValueError(f"degree {g.size - 1} exceeds the supported maximum {MAXD}")
    if not np.all(np.isfinite(g)):
        raise ValueError("coefficients must be finite")
    return g


def _to_unit_interval(g: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Coefficients of g(lo + s (hi - lo)) by the exact Taylor shift (Horner, O(n^2))."""
    n = g.size - 1
    out = g.copy()
    for k in range(n):  # Taylor shift by lo
        for i in range(n - 1, k - 1, -1):
            out[i] += lo * out[i + 1]
    return out * (hi - lo) ** np.arange(n + 1)


def real_roots(coefficients, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """Distinct real roots of ``sum c[i] t^i`` in (lo, hi], ascending.

    The interval is mapped to (0, 1] first, as the renderer does. Multiple roots appear once.
    """
    if not hi > lo:
        raise ValueError("need lo < hi")
    g = _to_unit_interval(_as_coefficients(coefficients), float(lo), float(hi))
    seq, degs = new_scratch()
    out = np.empty(MAXD + 1)
    count = all_roots(g, g.size - 1, seq, degs, out)[0]
    return lo + out[:count] * (hi - lo)


def count_real_roots(coefficients, lo: float = 0.0, hi: float = 1.0) -> int:
    """Number of distinct real roots of ``sum c[i] t^i`` in (lo, hi] (Sturm's theorem)."""
    if not hi > lo:
        raise ValueError("need lo < hi")
    g = _to_unit_interval(_as_coefficients(coefficients), float(lo), float(hi))
    seq, degs = new_scratch()
    return int(first_root(g, g.size - 1, seq, degs)[1])
