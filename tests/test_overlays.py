"""Overlays of a patch's control structure (spheres at the control points, tubes along the net)
and isolines: where they show, their ids and colours, and their widths in pixels, checked
against the camera's projection computed here."""

from __future__ import annotations

import math

import numpy as np
import pytest

import raytrace
from raytrace.errors import SceneError
from raytrace.scene.model import Scene

NET = [[[0, 0, 0], [0, 1, 0.5], [0, 2, 0.5], [0, 3, 0]],
       [[1, 0, 0.5], [1, 1, 1.5], [1, 2, 1.5], [1, 3, 0.5]],
       [[2, 0, 0.5], [2, 1, 1.5], [2, 2, 1.5], [2, 3, 0.5]],
       [[3, 0, 0], [3, 1, 0.5], [3, 2, 0.5], [3, 3, 0]]]


def _scene(surface: str, position=(1.5, -5.0, 3.5), look_at=(1.5, 1.5, 0.3), up=(0, 0, 1),
           fov=35.0, width=64, height=48) -> str:
    return (f"[camera]\nposition = {list(position)}\nlook_at = {list(look_at)}\n"
            f"up = {list(up)}\nfov = {fov}\n\n[image]\nwidth = {width}\nheight = {height}\n\n"
            '[[light]]\ntype = "point"\nposition = [4.0, -4.0, 6.0]\n\n'
            f"[[surface]]\n{surface}\n")


def _bezier(extra: str, net=NET) -> str:
    return f'type = "bezier"\ncolor = [0.7, 0.8, 0.9]\ncontrol_points = {net}\n{extra}'


def project(scene: Scene, points) -> np.ndarray:
    """(x, y) image positions in pixels (x to the right, y down, pixel centres at k + 0.5) of
    world points, from the camera's position, look_at, up and vertical fov."""
    cam, image = scene.camera, scene.image
    eye = np.array(cam.position, dtype=float)
    forward = np.array(cam.look_at, dtype=float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points, dtype=float) - eye
    z = rel @ forward
    tan_half = math.tan(math.radians(cam.fov) / 2)
    focal = image.height / (2 * tan_half)  # pixels per unit of x / z
    x = image.width / 2 + focal * (rel @ right) / z
    y = image.height / 2 - focal * (rel @ up) / z
    return np.stack([x, y], axis=-1)


def test_control_points_show_where_they_project_with_their_own_id_and_colour():
    text = _scene(_bezier('overlay = { radius = "3px", net = false, color = [0.9, 0.1, 0.1] }'))
    scene = Scene.from_toml(text, "net.toml")
    assert [s.name for s in scene.surfaces] == ["", "bezier control points"]
    r = raytrace.render(scene)
    ids, rgb = r["id.surface"], r.rgb
    for x, y in project(scene, np.reshape(NET, (-1, 3))):
        row, col = int(y), int(x)
        assert ids[row, col] == 1, (x, y, ids[row - 1:row + 2, col - 1:col + 2])
        # (lit, highlighted or in a shadow: red above equal green and blue, as the colour;
        # the patch is bluish and the background black)
        red, green, blue = rgb[row, col]
        assert red - max(green, blue) > 0.05 and abs(green - blue) < 0.01, rgb[row, col]
    # the patch is still there (id 0), and nothing else
    assert set(np.unique(ids)) == {-1.0, 0.0, 1.0}
    # a sphere of 3 px radius: about pi 3^2 pixels each (the nearer ones a little larger)
    area = np.sum(ids == 1) / 16
    assert 0.6 * math.pi * 9 <= area <= 1.6 * math.pi * 9, area


@pytest.mark.parametrize("height,radius", [(8.0, "2px"), (14.0, "1.5px")])
def test_net_tubes_cover_the_projected_edges_at_the_requested_width(height, radius):
    """A flat 3 x 3 net seen from straight above: its edges project to image rows and columns,
    and a tube's run of pixels across an edge is 2 radius pixels wide, at two distances."""
    flat = [[[x, y, 0.0] for y in (0.0, 1.0, 2.0)] for x in (0.0, 1.0, 2.0)]
    # (the view centre 0.3 px off the edges x = 1 and y = 1: a run of pixel centres across a
    # band of width w then counts w pixels, not w + 1 for a band centred on a pixel border)
    shift = 0.3 * 2 * height * math.tan(math.radians(15.0)) / 64
    text = _scene(_bezier(f'overlay = {{ points = false, net_radius = "{radius}" }}', flat),
                  position=(1.0 + shift, 1.0 + shift, height),
                  look_at=(1.0 + shift, 1.0 + shift, 0.0), up=(0, 1, 0), fov=30.0, width=64,
                  height=64)
    scene = Scene.from_toml(text, "flat.toml")
    r = raytrace.render(scene)
    net = r["id.surface"] == 1
    want = 2 * float(radius[:-2])
    widths = []
    # along the edges x = 1 (crossing image rows) and y = 1, away from their crossing
    for a in (0.15, 0.25, 0.35, 0.65, 0.75, 0.85):
        (x0, y0), (x1, y1) = project(scene, [[1.0, a * 2, 0.0], [a * 2, 1.0, 0.0]])
        across = net[int(y0), :]  # a row of the image crosses the edge x = 1
        assert across[int(x0)], (a, x0)
        widths.append(_run(across, int(x0)))
        across = net[:, int(x1)]
        assert across[int(y1)], (a, y1)
        widths.append(_run(across, int(y1)))
    assert abs(np.mean(widths) - want) <= 0.5, (widths, want)
    assert all(abs(w - want) <= 1.0 for w in widths), (widths, want)
    # every edge of the net, midway: the net's id (its colour is the default dark grey)
    pts = np.asarray(flat)
    mids = np.concatenate([((pts[:, :-1] + pts[:, 1:]) / 2).reshape(-1, 3),
                           ((pts[:-1] + pts[1:]) / 2).reshape(-1, 3)])
    for x, y in project(scene, mids):
        assert net[int(y), int(x)] and np.all(r.rgb[int(y), int(x)] < 0.3), (x, y)


def _run(mask: np.ndarray, at: int) -> int:
    """Length of the run of True in the 1-D ``mask`` through index ``at``."""
    lo = at
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    hi = at
    while hi + 1 < mask.size and mask[hi + 1]:
        hi += 1
    return hi - lo + 1


def test_world_radius_and_the_net_of_pieces():
    """A radius in world units is that radius; a family without a written net (bilinear) shows
    its pieces' nets."""
    text = _scene('type = "bilinear"\ncorners = [[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 1]]\n'
                  'overlay = { radius = 0.1, net = false }')
    scene = Scene.from_toml(text, "bilinear.toml")
    spheres = scene.surfaces[1]
    cps = np.concatenate([p.cp[..., :3] / p.cp[..., 3:] for p in spheres.pieces]).reshape(-1, 3)
    centres = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 1]], dtype=float)
    distance = np.min(np.linalg.norm(cps[:, None] - centres[None], axis=2), axis=1)
    assert len(spheres.pieces) == 4 * 8 and len(scene.surfaces) == 2
    # every control point of a sphere lies within the radius' circumscribed box of a centre
    assert np.all(distance <= 0.1 * math.sqrt(3) + 1e-9)


@pytest.mark.parametrize("overlay,message", [
    ("{ point = true }", "surface[0].overlay.point: unknown key 'point'; did you mean "
                         "'points'?"),
    ("{ radius = -0.1 }", "surface[0].overlay.radius: must be > 0"),
    ('{ net_radius = "-2px" }', "surface[0].overlay.net_radius: '-2px' is not a size"),
    ("{ size_at = \"middle\" }", "surface[0].overlay.size_at: unknown value 'middle'"),
])
def test_bad_overlay_is_one_line_naming_file_line_and_field(overlay, message):
    text = _scene(_bezier(f"overlay = {overlay}"))
    with pytest.raises(SceneError) as info:
        Scene.from_toml(text, "bad.toml")
    line = text.splitlines().index(f"overlay = {overlay}") + 1
    assert str(info.value).startswith(f"bad.toml:{line}: {message}"), str(info.value)
    assert "\n" not in str(info.value)
