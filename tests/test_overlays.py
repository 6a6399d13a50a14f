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
    """Each control point's sphere (surface 1 + k for point k, row-major) at the pixel where the
    camera projects the point; seen from high up, the projections are 5.5 px apart or more, so
    no 3 px sphere hides another's centre."""
    text = _scene(_bezier('overlay = { radius = "3px", net = false, color = [0.9, 0.1, 0.1] }'),
                  position=(2.5, -0.5, 8.0), look_at=(1.5, 1.5, 0.5))
    scene = Scene.from_toml(text, "net.toml")
    assert [s.name for s in scene.surfaces] == [""] + [f"bezier control point {k}"
                                                       for k in range(16)]
    r = raytrace.render(scene)
    ids, rgb = r["id.surface"], r.rgb
    for k, (x, y) in enumerate(project(scene, np.reshape(NET, (-1, 3)))):
        row, col = int(y), int(x)
        assert ids[row, col] == 1 + k, (k, x, y, ids[row - 1:row + 2, col - 1:col + 2])
        # (lit, highlighted or in a shadow: red above equal green and blue, as the colour;
        # the patch is bluish and the background black)
        red, green, blue = rgb[row, col]
        assert red - max(green, blue) > 0.05 and abs(green - blue) < 0.01, rgb[row, col]
    # the patch is still there (id 0), and nothing else
    assert set(np.unique(ids)) == set(range(-1, 17))
    # a sphere of 3 px radius: about pi 3^2 pixels each (the nearer ones a little larger)
    area = np.sum(ids >= 1) / 16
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
    its pieces' nets: a sphere at each of the 4 corners, the 4 sides as tubes."""
    from raytrace.algebra import polynomial_to_arrays

    text = _scene('type = "bilinear"\ncorners = [[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 1]]\n'
                  'overlay = { radius = 0.1 }')
    scene = Scene.from_toml(text, "bilinear.toml")
    assert len(scene.surfaces) == 1 + 1 + 4
    assert len(scene.surfaces[1].pieces) == 4 * 4  # 4 edges, 4 quarter cylinders each
    corners = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 1]], dtype=float)
    for sphere in scene.surfaces[2:]:
        exps, coefs = polynomial_to_arrays(sphere.polynomial)
        exps = np.asarray(exps, dtype=float)

        def f(p, exps=exps, coefs=coefs):
            return float(np.sum(np.asarray(coefs, float) * np.prod(np.asarray(p) ** exps, axis=1)))

        centre = corners[np.argmin(np.linalg.norm(corners - sphere.clip.lo, axis=1))]
        assert np.allclose(sphere.clip.lo, centre)
        for d in np.eye(3):  # zero at the radius, negative inside
            assert abs(f(centre + 0.1 * d)) < 1e-12 and f(centre) < 0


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


# -- isolines -----------------------------------------------------------------------------------

SQUARE = [[[0, 0, 0], [0, 2, 0]], [[2, 0, 0], [2, 2, 0]]]  # u along x, v along y, z = 0
LINE = [1.0, 0.0, 0.0]


def _square(lines: str, **camera) -> tuple:
    """The render of the square with ``lines`` and without (the same shading), and the scene."""
    out = []
    for extra in (lines, ""):
        scene = Scene.from_toml(_scene(_bezier(extra, SQUARE), **camera), "square.toml")
        out.append(raytrace.render(scene))
    return out[0], out[1], scene


def _coverage(with_lines, without) -> np.ndarray:
    """How much of each pixel the line colour covers: the pixel is (1 - c) base + c LINE."""
    base, rgb = without.rgb, with_lines.rgb
    line = np.asarray(LINE)
    denom = np.sum((line - base) ** 2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.sum((rgb - base) * (line - base), axis=-1) / denom
    return np.where(with_lines["id.surface"] == 0, np.nan_to_num(c), 0.0)


def _line_widths(cover: np.ndarray, param: np.ndarray, step: float, axis: int) -> list[float]:
    """Width in pixels of each interior line param = k step, measured along image rows
    (axis 1) or columns (axis 0): the sum of its coverage over the pixels nearer to it than to
    any other line, for every row (column) the line crosses, averaged."""
    widths = []
    for k in range(1, round(1 / step)):
        near = np.abs(param - k * step) < step / 2
        sums = np.sum(np.where(near, cover, 0.0), axis=axis)
        crossing = np.sum(near, axis=axis) > 0
        if crossing.sum() >= 3:
            widths.append(float(np.mean(sums[crossing][1:-1])))  # (not the ends of the line)
    return widths


@pytest.mark.parametrize("height", [5.0, 9.0])
def test_isolines_are_the_requested_width_in_pixels_at_any_distance(height):
    """Seen from straight above, u lines are image columns: across each one, the coverage of a
    row sums to the width in pixels, near or far."""
    lit, plain, scene = _square(f"isolines = {{ u = 0.25, v = 0.5, width = 2.5, color = {LINE} }}",
                                position=(1.0, 1.0, height), look_at=(1.0, 1.0, 0.0),
                                up=(0, 1, 0), fov=30.0, width=64, height=48)
    cover = _coverage(lit, plain)
    u, v = lit["uv.U"], lit["uv.V"]
    rows = np.abs(v - np.round(v / 0.5) * 0.5) > 0.15  # away from the v lines 0, 0.5, 1
    widths = _line_widths(np.where(rows, cover, 0.0), np.where(rows, u, -1.0), 0.25, 1)
    assert len(widths) == 3, widths
    assert all(abs(w - 2.5) <= 0.2 for w in widths), (height, widths)  # (measured: 2.5)


def test_isolines_keep_their_width_under_foreshortening_and_colour_only_the_lines():
    """The square seen at a slant: v lines are image rows at different depths (the v spacing
    shrinks on screen with depth), yet each is 2 pixels wide down a column. Pixels on a line
    (their (u, v) from the uv channels, the distance in pixels from the channels' own
    differences) are the line's colour; pixels far from every line are the shading without
    lines, bit for bit."""
    lit, plain, scene = _square(f"isolines = {{ u = 0.5, v = 0.125, width = 2.0, color = {LINE} }}",
                                position=(1.0, -1.5, 2.0), look_at=(1.0, 1.2, 0.0),
                                up=(0, 0, 1), fov=50.0, width=64, height=64)
    cover = _coverage(lit, plain)
    u, v = lit["uv.U"].astype(float), lit["uv.V"].astype(float)
    cols = np.abs(u - np.round(u / 0.5) * 0.5) > 0.15  # away from the u lines 0, 0.5, 1
    widths = _line_widths(np.where(cols, cover, 0.0), np.where(cols, v, -1.0), 0.125, 0)
    assert len(widths) >= 5, widths
    assert all(abs(w - 2.0) <= 0.5 for w in widths), widths
    # the distance to the nearest line in pixels, from the uv channels alone
    on = lit["id.surface"] == 0
    inner = on & np.roll(on, 1, 0) & np.roll(on, -1, 0) & np.roll(on, 1, 1) & np.roll(on, -1, 1)
    dist = np.full(u.shape, np.inf)
    for value, step in ((u, 0.5), (v, 0.125)):
        gy, gx = np.gradient(value)
        speed = np.hypot(gx, gy)
        off = np.abs(value - np.round(value / step) * step)
        dist = np.minimum(dist, off / np.maximum(speed, 1e-12))
    on_line = inner & (dist < 0.3)
    far = inner & (dist > 2.0 / 2 + 1.5)
    assert on_line.sum() >= 40 and far.sum() >= 30, (on_line.sum(), far.sum())
    assert np.all(cover[on_line] > 0.85), cover[on_line].min()
    assert np.array_equal(lit.rgb[far], plain.rgb[far])


def test_isolines_shading_and_bad_isolines():
    text = _scene('type = "bilinear"\ncorners = [[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 1]]\n'
                  'shading = "isolines"')
    lines = Scene.from_toml(text, "s.toml").surfaces[0].isolines
    assert (lines.u, lines.v, lines.width) == (0.1, 0.1, 1.5)
    assert Scene.from_toml(text.replace('shading = "isolines"', ""), "s.toml").surfaces[
        0].isolines is None
    for bad, message in (("{ w = 0.1 }", "surface[0].isolines.w: unknown key 'w'"),
                         ("{ u = -0.1 }", "surface[0].isolines.u: must be > 0"),
                         ("{ width = 0 }", "surface[0].isolines.width: must be > 0"),
                         ('"knot"', "surface[0].isolines: must be a table"),
                         ("{ knots = true, v = 0.2 }",
                          "surface[0].isolines.v: knots = true draws the knot lines")):
        src = text.replace('shading = "isolines"', f"isolines = {bad}")
        with pytest.raises(SceneError) as info:
            Scene.from_toml(src, "s.toml")
        line = src.splitlines().index(f"isolines = {bad}") + 1
        assert str(info.value).startswith(f"s.toml:{line}: {message}"), str(info.value)


def test_isolines_at_the_knots_of_a_bspline():
    """isolines = "knots": lines where the knots are (normalized), none between them. A flat
    biquadratic B-spline over [0, 4] x [0, 2] with knots_u 0 0 0 1 3 4 4 4 (interior knots at
    u = 1/4, 3/4) and uniform knots_v (one interior knot at v = 1/2), seen from above."""
    net = [[[x, y, 0.0] for y in (0.0, 1.0, 2.0, 3.0)] for x in (0.0, 1.0, 2.0, 3.0, 4.0)]
    text = _scene(f'type = "bspline"\ndegree = [2, 2]\ncontrol_points = {net}\n'
                  'knots_u = [0, 0, 0, 1, 3, 4, 4, 4]\nisolines = "knots"',
                  position=(2.0, 1.5, 9.0), look_at=(2.0, 1.5, 0.0), up=(0, 1, 0),
                  width=64, height=48)
    assert Scene.from_toml(text, "knots.toml").surfaces[0].isolines.knots
    # (2.5 px wide: every pixel centre within 0.75 px of the line is fully covered)
    text = text.replace('isolines = "knots"', "isolines = { knots = true, width = 2.5 }")
    scene = Scene.from_toml(text, "knots.toml")
    r = raytrace.render(scene)
    u, v = r["uv.U"].astype(float), r["uv.V"].astype(float)
    on = r["id.surface"] == 0
    gu = np.hypot(*np.gradient(u))  # u per pixel, from the channel
    gv = np.hypot(*np.gradient(v))
    dark = np.all(r.rgb < 0.1, axis=-1)  # the default line colour (the square is lit grey)
    for knot in (0.25, 0.75):
        sel = on & (np.abs(u - knot) < 0.6 * gu) & (np.abs(v - 0.5) > 3 * gv)
        assert sel.sum() >= 10 and np.all(dark[sel]), (knot, sel.sum())
    sel = on & (np.abs(v - 0.5) < 0.6 * gv) & (np.abs(u - 0.5) > 3 * gu)
    assert sel.sum() >= 10 and np.all(dark[sel])
    between = on & (np.abs(u - 0.5) < 0.1) & (np.abs(v - 0.25) < 0.1)  # no knot line here
    assert between.sum() >= 4 and not dark[between].any()


def test_convex_hull_edges_and_overlay():
    """The hull's edges are those between facets that are not coplanar: a cube's 12 with a
    point inside and one on a face; a flat grid's border; the 4 x 4 net's hull drawn as its
    own surface, seen where its front bottom edge (0, 0, 0)-(3, 0, 0) projects."""
    from raytrace.patches.overlays import hull_edges

    cube = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    pts = np.array(cube + [[0.5, 0.5, 0.5], [0.5, 0.5, 1.0]], dtype=float)
    edges = {tuple(sorted(e)) for e in hull_edges(pts).tolist()}
    want = {(i, j) for i in range(8) for j in range(i + 1, 8)
            if np.sum(np.abs(pts[i] - pts[j])) == 1}
    assert edges == want
    grid = np.array([[x, y, 0] for x in (0, 1, 2) for y in (0, 1, 2)], dtype=float)
    assert {tuple(sorted(e)) for e in hull_edges(grid).tolist()} == {(0, 2), (2, 8), (6, 8),
                                                                     (0, 6)}
    text = _scene(_bezier('overlay = { points = false, net = false, hull = true, '
                          'hull_radius = "1.5px" }'))
    scene = Scene.from_toml(text, "hull.toml")
    assert [s.name for s in scene.surfaces] == ["", "bezier convex hull"]
    r = raytrace.render(scene)
    (x, y), = project(scene, [[1.5, 0.0, 0.0]])
    assert r["id.surface"][int(y), int(x)] == 1


def test_sizes_in_pixels_follow_the_documented_rule():
    """"Npx" is N * 2 z tan(fov / 2) / height world units, z the depth of the net's centre
    (size_at = "center") or of each point ("each"); orthographic: N * camera.height / height.
    A triangle's net is its small triangles' sides."""
    net = [[[0, 0, 0], [0, 4, 0]], [[4, 0, 0], [4, 4, 6]]]
    text = _scene(_bezier('overlay = { radius = "3px", net = false }', net),
                  position=(2.0, -8.0, 2.0), look_at=(2.0, 2.0, 2.0), fov=40.0, height=48)
    radii = [s.clip.radius / 1.05 for s in Scene.from_toml(text, "s.toml").surfaces[1:]]
    depth = 8.0 + 2.0  # the bounding box's centre (2, 2, 3) is 10 in front of the camera
    assert np.allclose(radii, 3 * 2 * depth * math.tan(math.radians(20.0)) / 48)
    each = Scene.from_toml(text.replace('net = false', 'net = false, size_at = "each"'), "s.toml")
    pts = np.reshape(net, (-1, 3))
    want = 3 * 2 * (pts[:, 1] + 8.0) * math.tan(math.radians(20.0)) / 48
    assert np.allclose([s.clip.radius / 1.05 for s in each.surfaces[1:]], want)
    ortho = text.replace("fov = 40.0", 'projection = "orthographic"\nheight = 5.0')
    radii = [s.clip.radius / 1.05 for s in Scene.from_toml(ortho, "s.toml").surfaces[1:]]
    assert np.allclose(radii, 3 * 5.0 / 48)
    tri = ('type = "triangular"\ndegree = 2\ncontrol_points = [[[0, 0, 0], [1, 0, 0], [2, 0, 0]],'
           ' [[0, 1, 0], [1, 1, 1]], [[0, 2, 0]]]\noverlay = { points = false }')
    scene = Scene.from_toml(_scene(tri), "t.toml")
    assert len(scene.surfaces[1].pieces) == 9 * 4  # 9 sides of 4 small triangles, 4 pieces each
    assert len(scene.surfaces) == 2 + 6  # and a joint at each of the 6 points


def test_a_tube_shows_its_curve_s_control_polygon():
    """A curve drawn as a tube: its overlay is the Bezier curve's control polygon (3 edges, a
    sphere at each of the 4 points), not the sweep's pieces; the polygon's first edge shows
    where its midpoint projects (0.44 from the curve there)."""
    pts = [[0, 0, 0], [1, 2, 0], [2, -2, 0], [3, 0, 0]]
    text = _scene(f'type = "tube"\ncurve = {{ type = "bezier", points = {pts} }}\n'
                  'radius = 0.05\noverlay = { radius = "2px", net_radius = "1px" }',
                  position=(1.5, 0.0, 8.0), look_at=(1.5, 0.0, 0.0), up=(0, 1, 0))
    scene = Scene.from_toml(text, "tube.toml")
    assert len(scene.surfaces) == 1 + 1 + 4 and len(scene.surfaces[1].pieces) == 3 * 4
    assert [tuple(s.clip.lo) for s in scene.surfaces[2:]] == [tuple(map(float, p)) for p in pts]
    r = raytrace.render(scene)
    (x, y), = project(scene, [[0.5, 1.0, 0.0]])  # the middle of the edge (0, 0)-(1, 2)
    assert r["id.surface"][int(y), int(x)] == 1


def test_a_net_whose_pixel_radius_dwarfs_its_edges_is_left_out():
    """A camera 1e10 away makes "6px" tubes longer in radius than the net is long: every edge
    is skipped, and the net's surface is left out rather than built empty (the fuzz test found
    an empty surface crashing the scene's extent)."""
    from raytrace.scene.build import build_scene
    from raytrace.scene.parse import parse_scene_text

    text = ('[camera]\nposition = [1e10, -4.6, 4.6]\nlook_at = [1.5, 1.5, 0.45]\n'
            '[[surface]]\ntype = "bezier"\nname = "p"\ncontrol_points = [[[0, 0, 0], [0, 1, 0]],'
            ' [[1, 0, 0], [1, 1, 0.5]]]\noverlay = { radius = "6px", net_radius = "3px" }\n')
    scene = parse_scene_text(text, "far.toml")
    names = [s.name for s in scene.surfaces]
    assert "p control net" not in names and "p control point 0" in names
    build_scene(scene, 8, 6, 1)
