"""Solid regions along rays with multiple and clustered roots: where a ray first enters
{f < 0} in its clip box, against the entry known exactly.

The surfaces and rays are test_root_conditioning's (f = scale * P(t) along the ray, P's roots
known as Fractions: double and triple roots, pairs 2^-20 .. 2^-40 of the size apart, complex
pairs, coefficients scaled by 2^-100 .. 2^100). A region's sweep (roots.ray_roots) finds every
root of f on the ray and reads f's sign between them; rounding that splits a double root into
a close pair (or merges a close pair into a complex one) makes it enter the solid where f does
not change sign, or miss a thin slab of it. Each such ray must be re-solved exactly: every
returned entry lies within 1e-9 of the size of the exact one, and every exact miss is a miss.
Nothing here shares code with the tracer.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from test_root_conditioning import _case

import raytrace
from conftest import scene_text
from raytrace.scene.parse import parse_scene_text

SEEDS = 120


def _box_interval(o, d, h):
    """The exact (t_in, t_out) of the ray o + t d through the box [-h, h]^3."""
    t_in, t_out = -np.inf, np.inf
    for a in range(3):
        if d[a] == 0:
            continue
        lo, hi = (-h - o[a]) / d[a], (h - o[a]) / d[a]
        t_in, t_out = max(t_in, min(lo, hi)), min(t_out, max(lo, hi))
    return t_in, t_out


def _exact_entry(case):
    """The first t in the clip box where f < 0 holds on the way in (the box's entry if f < 0
    just inside it), or None: the sign of prod nd (t - r) between the sorted roots."""
    t_in, t_out = _box_interval(case.origin, case.direction, case.size)

    def negative(t):  # the sign of f just after t (no root at t itself)
        sign = 1
        for r in case.roots:
            sign *= (1 if case.nd > 0 else -1) * (1 if t > r else -1)
        return sign < 0

    if negative(t_in):
        return t_in
    for r in sorted(set(case.roots)):
        if t_in < r < t_out and negative(r + F(1, 10**60)):
            return r
    return None


@pytest.mark.parametrize("block", range(2))
def test_region_entries_with_multiple_and_clustered_roots(block):
    wrong, resolved, entries = [], 0, 0
    for seed in range(block * SEEDS // 2, (block + 1) * SEEDS // 2):
        case = _case(seed)
        h = float(case.size)
        text = scene_text(f'[[surface]]\ntype = "region"\ncondition = "{case.equation} < 0"\n'
                          f'clip = {{ box = [[-{h!r}, -{h!r}, -{h!r}], [{h!r}, {h!r}, {h!r}]] }}')
        truth = _exact_entry(case)
        entries += truth is not None
        resolved += _check(text, case, truth, wrong)
    print(f"block {block}: {SEEDS // 2} rays, {entries} entries, {resolved} re-solved "
          f"exactly, {len(wrong)} wrong")
    assert entries > SEEDS // 8  # (both hits and misses are exercised)
    assert not wrong, wrong[:5]


def test_cutout_hits_with_multiple_and_clustered_roots():
    """The same surfaces cut by a condition that holds in the whole box (so the surface's own
    roots go through the same sweep): every hit at the exact first root."""
    wrong, resolved = [], 0
    for seed in range(SEEDS // 2):
        case = _case(seed)
        h = float(case.size)
        text = scene_text(f'[[surface]]\nequation = "{case.equation}"\n'
                          f'clip = {{ box = [[-{h!r}, -{h!r}, -{h!r}], [{h!r}, {h!r}, {h!r}]], '
                          f'condition = "x < {2 * h!r}" }}')
        resolved += _check(text, case, case.first_root, wrong)
    print(f"{SEEDS // 2} rays, {resolved} re-solved exactly, {len(wrong)} wrong")
    assert not wrong, wrong[:5]


def _check(text, case, truth, wrong) -> int:
    """Traces the case's ray in the scene; appends to ``wrong`` unless it hits within 1e-9 of
    the size of ``truth`` (or misses where ``truth`` is None). Returns 1 if it was re-solved."""
    scene = parse_scene_text(text)
    of = np.array([[float(c) for c in case.origin]])
    df = np.array([[float(c) for c in case.direction]])
    hit = raytrace.intersect(scene, of, df)
    if truth is None:
        ok = not hit.hit[0]
    else:
        ok = bool(hit.hit[0]) and abs(F(float(hit.t[0])) - truth) <= F(1e-9) * case.size
    if not ok:
        wrong.append((case.kinds, float(hit.t[0]) if hit.hit[0] else None,
                      None if truth is None else float(truth), bool(hit.resolved[0])))
    return int(hit.resolved[0])
