"""The clip does not matter: each ray's polynomial bounds its own roots (tracer/roots.py:
root_bound), so a closed surface looks the same unclipped, in a loose clip and in a tight
one, and ``intersect`` without ``tmax`` searches the whole ray.

Each surface is rendered three ways and every channel must be the same bytes; the surfaces
sweep degree (2 to 20), orientation (a torus tilted about two axes) and scale (1e-3, 1e3).
"""

from __future__ import annotations

import numpy as np
import pytest

import raytrace
from conftest import scene_text
from raytrace.scene.parse import parse_scene_text


def _torus(axis, big=1.5, small=0.5, scale=1.0):
    n = np.asarray(axis, dtype=float)
    n /= np.linalg.norm(n)
    a = f"({float(n[0])!r}*x + {float(n[1])!r}*y + {float(n[2])!r}*z)"
    R2, r2 = big * big * scale * scale, small * small * scale * scale
    return (f"(x^2 + y^2 + z^2 + {R2 - r2!r})^2 - {4 * R2!r}*(x^2 + y^2 + z^2 - {a}^2)",
            (big + small) * scale)


CLOSED = {
    # name: (equation, radius of a sphere about the origin holding the surface)
    "sphere": ("x^2 + y^2 + z^2 - 1", 1.0),
    "tilted torus": _torus([0.0, 0.6, 0.8]),
    "torus tilted twice": _torus([0.3, -0.5, 0.8]),
    "torus 1e-3": _torus([0.0, 0.6, 0.8], scale=1e-3),
    "torus 1e3": _torus([0.2, 0.6, 0.8], scale=1e3),
    "quartic blob": ("x^4 + y^4 + z^4 + x^2*y^2 - 2*x*y*z - 1", 1.6),
    "degree 20": ("x^20 + y^20 + z^20 - 1", 1.8),
    "two spheres lowered": ("((x - 0.6)^2 + y^2 + z^2 - 0.5)*((x + 0.6)^2 + y^2 + z^2 - 0.5)"
                            " - 0.01", 1.5),
}


def _render(equation, clip, scale):
    d = 3.5 * scale
    camera = (f"position = [{0.3 * d!r}, {-d!r}, {0.5 * d!r}]\nlook_at = [0.0, 0.0, 0.0]\n"
              "up = [0.0, 0.0, 1.0]\nfov = 40.0")
    light = f'[[light]]\ntype = "point"\nposition = [{d!r}, {-d!r}, {d!r}]'
    surface = f'[[surface]]\nequation = "{equation}"\n{clip}'
    scene = parse_scene_text(scene_text(surface, camera=camera, image="width = 64\nheight = 48",
                                        lights=light))
    return raytrace.render(scene)


@pytest.mark.parametrize("name", list(CLOSED))
def test_clip_does_not_change_the_picture(name):
    equation, radius = CLOSED[name]
    scale = radius
    tight = f"clip = {{ sphere = {{ center = [0, 0, 0], radius = {1.02 * radius!r} }} }}"
    big = 1000.0 * radius
    loose = f"clip = {{ box = [[{-big!r}, {-big!r}, {-big!r}], [{big!r}, {big!r}, {big!r}]] }}"
    images = {c: _render(equation, clip, scale) for c, clip in
              (("tight", tight), ("loose", loose), ("none", ""))}
    assert (images["tight"]["A"] > 0).sum() > 200  # the surface is in the picture
    for c in ("loose", "none"):
        for channel, plane in images["tight"].items():
            assert np.array_equal(plane, images[c][channel], equal_nan=True), (c, channel)


def test_intersect_searches_the_whole_ray():
    """Without tmax an unclipped surface is found however far along the ray it lies: a sphere
    1e9 away, beyond the camera's far (1000 x its distance of 6 from look_at)."""
    scene = parse_scene_text(scene_text(
        '[[surface]]\nequation = "(x - 1e9)^2 + y^2 + z^2 - 1"'))
    hits = raytrace.intersect(scene, [[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]],
                              [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert hits.hit.tolist() == [True, False]
    assert abs(hits.t[0] - (1e9 - 1.0)) < 1e-9 * 1e9
    # and a finite tmax still stops the search
    assert not raytrace.intersect(scene, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], tmax=1e8).hit[0]
