"""Bad patch definitions get the foundation's clear errors: file, line, field, how to fix."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import scene_text
from raytrace.errors import SceneError
from raytrace.patches import bezier, continuity
from raytrace.patches.pack import Piece
from raytrace.scene.parse import parse_scene_text
from test_cli import check_clean_failure, run

NET = "[[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 1]]]"
NET33 = ("[[[0, 0, 0], [0, 1, 0], [0, 2, 0]], [[1, 0, 0], [1, 1, 1], [1, 2, 0]], "
         "[[2, 0, 0], [2, 1, 0], [2, 2, 0]]]")
LINE = '{ type = "line", points = [[0, 0, 0], [1, 0, 0]] }'

BAD = {
    "ragged net": ('type = "bezier"\ncontrol_points = [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0]]]',
                   "surface[0].control_points", "rectangular grid"),
    "point of 2": ('type = "bezier"\ncontrol_points = [[[0, 0], [0, 1, 0]], [[1, 0, 0], '
                   '[1, 1, 1]]]', "surface[0].control_points[0][0]", "list of 3 numbers"),
    "weights shape": (f'type = "bezier"\ncontrol_points = {NET}\nweights = [[1, 1, 1], [1, 1, 1]]',
                      "surface[0].weights", "match"),
    "zero weight": (f'type = "bezier"\ncontrol_points = {NET}\nweights = [[1, 0], [1, 1]]',
                    "surface[0].weights", "positive"),
    "knots decreasing": (f'type = "nurbs"\ndegree = [2, 2]\ncontrol_points = {NET33}\n'
                         'knots_u = [0, 0, 0, 1, 0.5, 1]', "surface[0].knots_u",
                         "non-decreasing"),
    "knots count": (f'type = "nurbs"\ndegree = [2, 2]\ncontrol_points = {NET33}\n'
                    'knots_u = [0, 0, 1, 1]', "surface[0].knots_u", "needs 6 knots"),
    "degree too high for net": (f'type = "nurbs"\ndegree = [3, 2]\ncontrol_points = {NET33}',
                                "surface[0].degree", "needs at least 4"),
    "unknown family": ('type = "nurb"', "surface[0].type", "did you mean 'nurbs'"),
    "unknown key": (f'type = "bezier"\ncontrol_points = {NET}\nknots = [0, 1]',
                    "surface[0].knots", "unknown key"),
    "degenerate net": ('type = "bezier"\ncontrol_points = [[[1, 1, 1], [1, 1, 1]], '
                       '[[1, 1, 1], [1, 1, 1]]]', "surface[0].control_points", "degenerate"),
    "nan point": ('type = "bezier"\ncontrol_points = [[[nan, 0, 0], [0, 1, 0]], '
                  '[[1, 0, 0], [1, 1, 1]]]', "surface[0].control_points[0][0][0]", "finite"),
    "triangle rows": ('type = "triangular"\ndegree = 2\ncontrol_points = [[[0, 0, 0], '
                      '[1, 0, 0]], [[0, 1, 0]]]', "surface[0].control_points", "3 rows"),
    "trim open": (f'type = "bezier"\ncontrol_points = {NET}\ntrim = {{ outer = ['
                  '{ type = "line", points = [[0.1, 0.1], [0.9, 0.1]] }, '
                  '{ type = "line", points = [[0.9, 0.1], [0.9, 0.9]] }] }',
                  "surface[0].trim.outer", "open"),
    "trim self-intersecting": (f'type = "bezier"\ncontrol_points = {NET}\ntrim = {{ outer = '
                               '{ type = "polygon", points = [[0.1, 0.1], [0.9, 0.9], '
                               '[0.9, 0.1], [0.1, 0.9]] } }', "surface[0].trim.outer",
                               "crosses or touches itself"),
    "trim outside domain": (f'type = "bezier"\ncontrol_points = {NET}\ntrim = {{ outer = '
                            '{ type = "polygon", points = [[1.5, 0.1], [1.9, 0.1], '
                            '[1.7, 0.9]] } }', "surface[0].trim.outer", "wholly outside"),
    "trim hole outside domain": (f'type = "bezier"\ncontrol_points = {NET}\ntrim = {{ holes = '
                                 '[{ type = "polygon", points = [[0.1, -0.5], [0.9, -0.5], '
                                 '[0.5, -0.1]] }] }', "surface[0].trim.holes[0]", "cut nothing"),
    "degenerate curve": ('type = "ruled"\ncurves = [{ type = "line", points = [[0, 0, 0], '
                         f'[0, 0, 0]] }}, {LINE}]', "surface[0].curves[0].points",
                         "degenerate"),
    "coons corners": ('type = "coons"\nu0 = { type = "line", points = [[0, 0, 0], [1, 0, 0]] }'
                      '\nu1 = { type = "line", points = [[0, 1, 0], [1, 1, 0]] }\n'
                      'v0 = { type = "line", points = [[0, 0, 0], [0, 1, 0]] }\n'
                      'v1 = { type = "line", points = [[1, 0, 0], [1, 2, 0]] }',
                      "surface[0]", "do not meet at a corner"),
    "rational expression": ('type = "rational"\nx = "s"\ny = "t"\nz = "os.system(1)"',
                            "surface[0].z", "unknown name"),
    "rational pole": ('type = "rational"\nx = "s"\ny = "t"\nz = "1"\nw = "s"',
                      "surface[0].w", "not positive"),
    "mesh index": ('type = "bezier_mesh"\ndegree = [1, 1]\nvertices = [[0, 0, 0], [1, 0, 0], '
                   '[0, 1, 0], [1, 1, 1]]\npatches = [[0, 1, 2, 9]]',
                   "surface[0].patches[0][3]", "vertex index"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_patch_definition(case):
    body, field, what = BAD[case]
    text = scene_text("[[surface]]\n" + body)
    with pytest.raises(SceneError) as info:
        parse_scene_text(text, "bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml:"), message
    assert field in message and what in message, message
    line = int(message.split(":")[1])
    assert "[[surface]]" in "\n".join(text.splitlines()[:line]) or field == "surface[0]"


def test_bad_patch_scene_on_the_command_line(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text(scene_text("[[surface]]\n" + BAD["knots decreasing"][0]))
    out = tmp_path / "out.exr"
    proc = run("render", str(scene), "-o", str(out))
    check_clean_failure(proc, str(scene), "surface[0].knots_u", "non-decreasing")
    assert not out.exists()


def _two(cp_a, cp_b):
    return [Piece(bezier.homogeneous(cp_a)), Piece(bezier.homogeneous(cp_b))]


def test_continuity_classes():
    rng = np.random.default_rng(3)
    g = np.linspace(0, 1, 4)
    base = np.stack(np.meshgrid(g, g, indexing="ij"), -1)
    net = np.concatenate([base, rng.uniform(-0.3, 0.3, (4, 4, 1))], -1)
    lo, hi = bezier.split(net, 0.5, 0)  # one patch cut in two: C-infinity across the cut
    (jt,) = continuity.joints(_two(lo, hi), 1.0)
    assert jt.order == "G3" and jt.g3_jump < 1e-9
    # G2 but not G3: the third row moved, the first three kept (C2 at equal spacing)
    third = hi.copy()
    third[3, :, 2] += 0.2
    (jt,) = continuity.joints(_two(lo, third), 1.0)
    assert jt.order == "G2" and jt.g3_jump > 0.01, jt
    # G1 but not G2: the second patch continues the tangent but bends differently
    crease = hi.copy()
    crease[1] = 2 * hi[0] - lo[2]  # keeps the cross tangent: collinear with lo's last row
    crease[2] = crease[1] + np.array([0.3, 0.0, 0.4])
    (jt,) = continuity.joints(_two(lo, crease), 1.0)
    assert jt.order == "G1", jt
    kink = hi.copy()
    kink[1:, :, 2] += 0.5  # a fold along the shared edge
    (jt,) = continuity.joints(_two(lo, kink), 1.0)
    assert jt.order == "G0" and jt.angle_degrees > 1


def test_bad_sweep_path_expression():
    text = scene_text('[[surface]]\ntype = "swept"\nprofile = { type = "line", points = '
                      '[[0, 0, 0], [1, 0, 0]] }\npath = { type = "expression", x = "0", '
                      'y = "open(s)", z = "s" }')
    with pytest.raises(SceneError, match=r"surface\[0\]\.path\.y: unknown name 'open'"):
        parse_scene_text(text, "bad.toml")


def test_normal_angle_resolves_tiny_angles():
    """Normals 1e-10 rad apart: atan2(|a x b|, |a . b|) gives 1e-10 (arccos of the cosine,
    which rounds to 1, gives 0, and one ulp below 1 gives 1.5e-8); orientation is ignored."""
    import numpy as np

    a = np.array([[0.0, 0.0, 1.0]])
    for angle in (1e-10, 1e-13, 0.3):
        b = np.array([[np.sin(angle), 0.0, np.cos(angle)]])
        assert continuity.normal_angle(a, b)[0] == pytest.approx(angle, rel=1e-12)
        assert continuity.normal_angle(a, -b)[0] == pytest.approx(angle, rel=1e-12)
