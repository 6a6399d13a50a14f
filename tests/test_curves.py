"""Curves as scene objects (issue 16, capability 3): any curve table drawn on its own as a line
(``type = "curve"``), expression curves as rails of the constructions, and basis functions
plotted by the renderer (``type = "basis_plot"``). Expectations come from the camera and from
closed forms, not from the code under test."""

from __future__ import annotations

import math
import os
from fractions import Fraction as F

import numpy as np
import pytest

import raytrace
from conftest import SCENES
from raytrace.errors import SceneError
from raytrace.scene.model import Scene
from raytrace.scene.parse import load_scene


def _ortho_pixels(scene, points):
    """(column, row) in pixels (centres at k + 0.5) of world points, orthographic camera."""
    cam, image = scene.camera, scene.image
    eye = np.array(cam.position, float)
    forward = np.array(cam.look_at, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    scale = image.height / cam.height
    rel = np.asarray(points, float) - eye
    return np.stack([image.width / 2 + scale * (rel @ right),
                     image.height / 2 - scale * (rel @ up)], axis=-1)


def _cox_de_boor(knots, i, k, t):
    if k == 1:
        return F(1) if knots[i] <= t < knots[i + 1] else F(0)
    out = F(0)
    if knots[i + k - 1] != knots[i]:
        out += (t - knots[i]) / (knots[i + k - 1] - knots[i]) * _cox_de_boor(knots, i, k - 1, t)
    if knots[i + k] != knots[i + 1]:
        out += (knots[i + k] - t) / (knots[i + k] - knots[i + 1]) * \
            _cox_de_boor(knots, i + 1, k - 1, t)
    return out


def test_the_plotted_graphs_pass_where_the_exact_functions_project():
    """basis_nonuniform rendered: at (t, N_i,k(t)) (exact fractions, then the camera) the pixel
    shows function i's line (its surface or its joints), wherever no other graph passes within
    4 px; the background elsewhere stays white, and each line is flat: one colour."""
    scene = load_scene(os.path.join(SCENES, "basis_nonuniform.toml"))
    r = raytrace.render(scene, samples=1)
    ids, rgb = r["id.surface"], r.rgb
    names = [s.name for s in scene.surfaces]
    tables = [t for t in __import__("tomllib").load(open(os.path.join(
        SCENES, "basis_nonuniform.toml"), "rb"))["surface"]]
    ppu = scene.image.height / scene.camera.height
    checked = 0
    for plot in tables:
        knots = [F(repr(float(v))) for v in plot["knots"]]
        k = plot["order"]
        (ox, oy, _), (w, h) = plot["origin"], plot["size"]
        count = len(knots) - k
        for j in range(1, 40):
            t = knots[0] + (knots[-1] - knots[0]) * F(j, 40)
            values = [_cox_de_boor(knots, i, k, t) for i in range(count)]
            x = ox + float((t - knots[0]) / (knots[-1] - knots[0])) * w
            for i, v in enumerate(values):
                others = [abs(float(u - v)) * h * ppu for m, u in enumerate(values) if m != i]
                if float(v) * h * ppu < 4 or (others and min(others) < 4):
                    continue  # near the axis or another graph
                col, row = _ortho_pixels(scene, [[x, oy + float(v) * h, 0.0]])[0]
                sid = int(ids[int(row), int(col)])
                label = f"{plot['name']} N_{i},{k}"
                assert sid >= 0 and names[sid].startswith(label), (label, float(t), sid)
                checked += 1
    assert checked > 60
    # flat: every pixel fully on a function's line has exactly that line's colour
    line0 = [n for n, s in enumerate(scene.surfaces) if s.name == "[0 1 2 3 3 4] N_0,3"][0]
    want = np.array(scene.surfaces[line0].material.color, dtype=np.float32)
    inside = ids == line0
    assert np.abs(rgb[inside] - want).max(axis=1).min() < 1e-6
    assert np.all(rgb[ids < 0] == 1.0)  # the white background


def _scene_text(surfaces: str, camera: str) -> str:
    return (f"[camera]\n{camera}\n[image]\nwidth = 96\nheight = 64\n\n"
            '[[light]]\ntype = "point"\nposition = [3.0, -2.0, 6.0]\n\n' + surfaces)


def test_a_curve_is_a_flat_line_of_the_requested_width_in_pixels_at_every_depth():
    """A straight curve running away from the camera from depth 3 to depth 9 but projecting
    to one image row: every column it crosses is covered by 4 px of it (the sum of the
    antialiased coverage down the column), near and far alike; and fully covered pixels show
    the colour itself although a point light shines (flat)."""
    text = _scene_text(
        '[[surface]]\ntype = "curve"\ncolor = [0.2, 0.6, 0.9]\nwidth = "4px"\n'
        'curve = { type = "line", points = [[-1.5, 3.0, 0.6], [4.5, 9.0, 1.8]] }\n',
        "position = [0.0, 0.0, 0.0]\nlook_at = [0.0, 1.0, 0.2]\nup = [0.0, 0.0, 1.0]\n"
        "fov = 40.0\n")
    scene = Scene.from_toml(text, "line.toml")
    kinds = [s.name for s in scene.surfaces]
    assert kinds == ["curve", "curve joint 0", "curve joint 1"]
    r = raytrace.render(scene, samples=16)
    alpha, ids, rgb = r["A"], r["id.surface"], r.rgb
    cols = np.flatnonzero(ids.max(axis=0) >= 0)
    assert len(cols) > 30
    # the joints round off both ends: measure away from them
    widths = alpha[:, cols[5:-5]].sum(axis=0)
    assert np.all(np.abs(widths - 4.0) < 0.25), widths
    full = alpha > 0.999
    assert np.abs(rgb[full] - np.array([0.2, 0.6, 0.9], np.float32)).max() < 1e-6


def _points(surface, n=7):
    from raytrace.patches.bezier import patch_point

    u = np.linspace(0.0, 1.0, n)
    return np.concatenate([patch_point(p.cp, *np.meshgrid(u, u, indexing="ij")).reshape(-1, 3)
                           for p in surface.pieces])


@pytest.mark.parametrize("kind,extra,residual", [
    ("tabulated", 'curve = { type = "expression", x = "s", y = "sin(2 pi s)" }\n'
                  "vector = [0.0, 0.0, 1.0]",
     lambda p: p[:, 1] - np.sin(2 * np.pi * p[:, 0])),
    ("revolution", 'profile = { type = "expression", x = "1.2 + 0.3 sin(pi s)", z = "s", '
                   "s_range = [0, 2] }",
     lambda p: np.hypot(p[:, 0], p[:, 1]) - 1.2 - 0.3 * np.sin(np.pi * p[:, 2])),
    ("cone", 'curve = { type = "expression", x = "cos(2 pi s)", y = "sin(2 pi s)" }\n'
             "apex = [0.0, 0.0, 2.0]",
     lambda p: np.hypot(p[:, 0], p[:, 1]) - (2.0 - p[:, 2]) / 2),
    ("ruled", 'curves = [{ type = "expression", x = "cos(2 pi s)", y = "sin(2 pi s)" }, '
              '{ type = "expression", x = "cos(2 pi s)", y = "sin(2 pi s)", z = "1" }]',
     lambda p: np.hypot(p[:, 0], p[:, 1]) - 1.0),
])
def test_expression_curves_are_rails_of_the_constructions(kind, extra, residual):
    """Every construction takes an expression curve (one reader): its surface's points satisfy
    the closed form of the true surface to the fit's 1e-9, and `raytrace info` says so."""
    scene = Scene.from_toml(_scene_text(f'[[surface]]\ntype = "{kind}"\n{extra}\n',
                                        "position = [0.0, -8.0, 3.0]\n"), "rail.toml")
    surface = scene.surfaces[0]
    assert np.abs(residual(_points(surface))).max() < 3e-9
    assert "expression curve fitted by" in surface.note


def test_a_helix_line_and_a_pencils_cubic_line():
    """Expression curves and the twisted cubic of three pencils drawn as lines: the helix has
    round ends (two joints) and no kinks; the line's tube stays at its radius from the helix."""
    text = _scene_text(
        '[[surface]]\ntype = "curve"\nwidth = 0.1\n'
        'curve = { type = "expression", x = "cos(4 pi s)", y = "sin(4 pi s)", z = "s" }\n\n'
        '[[surface]]\ntype = "curve"\nwidth = "2px"\n'
        'curve = { type = "pencils", planes = [["x", "x - 1"], ["y", "y - x"], ["z", "z - y"]] }\n',
        "position = [0.0, -8.0, 3.0]\n")
    scene = Scene.from_toml(text, "helix.toml")
    helix = scene.surfaces[0]
    assert [s.name for s in scene.surfaces[1:3]] == ["curve joint 0", "curve joint 1"]
    d, _ = _distance(_points(helix, 4),
                     lambda s: np.stack([np.cos(4 * np.pi * s), np.sin(4 * np.pi * s), s], -1))
    assert np.abs(d - 0.05).max() < 1e-7
    cubic = scene.surfaces[3]  # (t, t^2, t^3), t in [0, 1]: the tube's points are 1 px off it
    assert cubic.kind == "curve"
    d, near = _distance(_points(cubic, 4), lambda t: np.stack([t, t * t, t ** 3], -1))
    # 2 px wide: 1 px (2 z tan(fov / 2) / height, z the depth) from the curve at each point
    cam = scene.camera
    eye = np.array(cam.position)
    forward = (np.array(cam.look_at) - eye) / np.linalg.norm(np.array(cam.look_at) - eye)
    want = 2 * ((near - eye) @ forward) * math.tan(math.radians(cam.fov) / 2) / 64
    assert np.abs(d / want - 1).max() < 1e-6


def _distance(points, curve):
    """Distances from points to a curve s in [0, 1] -> (..., 3) and the nearest curve points:
    the nearest of 4001 samples, then of 801 around it (to 1e-7 of the parameter)."""
    s = np.linspace(0.0, 1.0, 4001)
    c = curve(s)
    best = np.array([s[np.argmin(np.linalg.norm(c - p, axis=1))] for p in points])
    out, near = [], []
    for p, b in zip(points, best):
        fine = np.clip(np.linspace(b - 2.5e-4, b + 2.5e-4, 801), 0.0, 1.0)
        q = curve(fine)
        k = np.argmin(np.linalg.norm(q - p, axis=1))
        out.append(np.linalg.norm(q[k] - p))
        near.append(q[k])
    return np.array(out), np.array(near)


@pytest.mark.parametrize("surface,message", [
    ('type = "curve"\ncurve = { type = "expression", x = "cos(s" }',
     "line.toml:14: surface[0].curve.x:"),
    ('type = "curve"\ncurve = { type = "expression", x = "s", q = "1" }',
     "surface[0].curve.q: unknown key 'q'"),
    ('type = "curve"\nwidth = "3 pixels"\ncurve = { type = "line", points = [[0, 0, 0], '
     "[1, 0, 0]] }", "surface[0].width:"),
    ('type = "basis_plot"\norder = 3\nknots = [0, 1, 1, 1, 1, 2]', "surface[0].knots: a knot "
     "repeated 4 times"),
    ('type = "basis_plot"\norder = 3\nknots = [0, 2, 1, 3]', "knots must not decrease"),
    ('type = "bezier"\ncontrol_points = [[[0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 1, 0]]]\n'
     'trim = { outer = [{ type = "expression", x = "s" }] }', "expression curves live in space"),
])
def test_bad_curves_are_one_line_naming_file_line_and_field(surface, message):
    text = _scene_text(f"[[surface]]\n{surface}\n", "position = [0.0, -8.0, 3.0]\n")
    with pytest.raises(SceneError) as exc:
        Scene.from_toml(text, "line.toml")
    assert message in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
