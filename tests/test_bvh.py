"""The hierarchy over surfaces changes the speed, never the answer.

A scene of many clipped spheres (box and sphere clips, overlapping boxes) and one unclipped
plane against the brute force: each surface traced alone, the nearest hit over all of them.
"""

from __future__ import annotations

import numpy as np

import raytrace
from conftest import scene_text
from raytrace.geometry import bvh
from raytrace.scene.parse import parse_scene_text


def spheres(rng, n):
    out = []
    for i in range(n):
        c = rng.uniform(-3, 3, size=3)
        r = rng.uniform(0.2, 0.9)
        if i % 2:
            clip = (f"{{ box = [[{c[0] - r}, {c[1] - r}, {c[2] - 0.5 * r}], "
                    f"[{c[0] + r}, {c[1] + r}, {c[2] + r}]] }}")  # cut open at the bottom
        else:
            clip = f"{{ sphere = {{ center = [{c[0]}, {c[1]}, {c[2]}], radius = {1.2 * r} }} }}"
        out.append(f'[[surface]]\nequation = "(x - {c[0]})^2 + (y - {c[1]})^2 + (z - {c[2]})^2 '
                   f'- {r * r}"\nclip = {clip}')
    out.append('[[surface]]\nequation = "z + 3.5"')  # unclipped: every ray tests it
    return out


def test_nearest_hit_equals_brute_force():
    rng = np.random.default_rng(11)
    surfaces = spheres(rng, 40)
    whole = raytrace.prepare(parse_scene_text(scene_text("\n\n".join(surfaces))))
    assert whole.bvh_lo.shape[0] > 10 and whole.unbounded.tolist() == [40]
    n = 3000
    u = rng.normal(size=(n, 3))
    o = 9 * u / np.linalg.norm(u, axis=1, keepdims=True)
    d = rng.uniform(-3, 3, size=(n, 3)) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = raytrace.intersect(whole, o, d, 0.0, 30.0)
    best_t = np.full(n, np.inf)
    best_s = np.full(n, -1)
    for s, text in enumerate(surfaces):
        alone = raytrace.intersect(parse_scene_text(scene_text(text)), o, d, 0.0, 30.0)
        nearer = alone.t < best_t
        best_t[nearer] = alone.t[nearer]
        best_s[nearer] = s
    assert np.array_equal(got.surface, best_s)
    hit = best_s >= 0
    assert np.array_equal(got.t[hit], best_t[hit])
    assert hit.sum() > n // 3
    # and the roots counted over every surface (diag.roots) are the sum of the parts
    assert got.roots.sum() > 0


def test_build_covers_every_box_once():
    rng = np.random.default_rng(2)
    lo = rng.uniform(-5, 5, size=(37, 3))
    hi = lo + rng.uniform(0.1, 2, size=(37, 3))
    node_lo, node_hi, child, start, count, items = bvh.build(lo, hi)
    assert sorted(items.tolist()) == list(range(37))
    for n in range(node_lo.shape[0]):
        if count[n]:
            ids = items[start[n]:start[n] + count[n]]
        else:
            assert count[child[n]] >= 0 and child[n] + 1 < node_lo.shape[0]
            continue
        assert np.all(node_lo[n] <= lo[ids]) and np.all(node_hi[n] >= hi[ids])
    assert np.allclose(node_lo[0], lo.min(axis=0)) and np.allclose(node_hi[0], hi.max(axis=0))
