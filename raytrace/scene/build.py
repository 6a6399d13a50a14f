"""Scene description -> :class:`SceneArrays`: flat numpy arrays the kernels read.

Each algebraic surface is factored exactly over Q; its distinct irreducible factors are traced
separately (lower degree, better conditioning, and a square factor g^2 becomes the simple
surface g = 0). Coefficients are rounded to float64 only here, after factoring.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .. import config
from ..algebra import Factorization, factor, polynomial_to_arrays
from ..algebra.enclosure import Enclosure, bounding_sphere
from ..algebra.region import Leaf
from ..arrays import CurveArrays, IsolineArrays, SceneArrays, SectionArrays
from ..errors import SceneError
from ..geometry import bvh
from ..layout import (
    CAMERA_WIDTH,
    CLIP_BOX,
    CLIP_NONE,
    CLIP_SPHERE,
    CLIP_WIDTH,
    COLOR_WIDTH,
    L_AMBIENT,
    L_DIRECTIONAL,
    L_POINT,
    LIGHT_WIDTH,
    MATERIAL_WIDTH,
    R_AND,
    R_LEAF,
    R_NOT,
    R_OR,
    R_XOR,
    SHADING_MODES,
    SURF_CUTOUT,
    SURF_REGION,
    SURF_SURFACE,
)
from ..patches.overlays import knot_lines
from ..patches.pack import PatchSurface, extent, pack
from .model import Camera, ParametricSurface, RegionSurface, Scene

CLIP_KINDS = {"none": CLIP_NONE, "box": CLIP_BOX, "sphere": CLIP_SPHERE}
LIGHT_KINDS = {"point": L_POINT, "directional": L_DIRECTIONAL, "ambient": L_AMBIENT}
PROJECTIONS = {"perspective": 0, "orthographic": 1}


def _normalize(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    v = v / np.max(np.abs(v))  # (first to unit size: the norm of [1e-300, 0, 0] underflows)
    return v / np.linalg.norm(v)


def camera_array(camera: Camera, width: int, height: int, near: float, far: float) -> np.ndarray:
    origin = np.asarray(camera.position, dtype=np.float64)
    forward = _normalize(np.subtract(camera.look_at, camera.position))
    right = _normalize(np.cross(forward, camera.up))
    up = np.cross(right, forward)
    tan_half = math.tan(math.radians(camera.fov) / 2)
    row = np.concatenate([origin, forward, right, up,
                          [tan_half, width / height, PROJECTIONS[camera.projection],
                           camera.height / 2, near, far]])
    assert row.size == CAMERA_WIDTH  # kept in step with the C_* offsets in layout.py
    return row


def _scene_scale(scene: Scene) -> float:
    cam = scene.camera
    scale = math.dist(cam.position, cam.look_at)
    for s in scene.surfaces:
        if isinstance(s, ParametricSurface):
            scale = max(scale, extent(s.pieces))
            continue
        c = s.clip
        if c.kind == "box":
            scale = max(scale, math.dist(c.lo, c.hi), *(abs(v) for v in c.lo + c.hi))
        elif c.kind == "sphere":
            scale = max(scale, 2 * c.radius, *(abs(v) + c.radius for v in c.lo))
    return scale


#: Colours for factor_colors = "auto": distinct, mid-bright, in the order factors are listed.
AUTO_FACTOR_COLORS = ((0.85, 0.55, 0.25), (0.3, 0.55, 0.85), (0.45, 0.75, 0.4),
                      (0.8, 0.35, 0.45), (0.65, 0.5, 0.85), (0.85, 0.8, 0.35),
                      (0.35, 0.75, 0.75), (0.6, 0.6, 0.6))


def _factor_color_rows(surface, fz) -> list[list[float]]:
    """Front and back colour of each traced factor of ``surface``."""
    mat = surface.material
    n = len(fz.factors)
    if mat.factor_colors is None:
        fronts = [mat.color] * n
    elif mat.factor_colors == "auto":
        fronts = [AUTO_FACTOR_COLORS[i % len(AUTO_FACTOR_COLORS)] for i in range(n)]
    else:
        if len(mat.factor_colors) != n:
            listed = ", ".join(f"({f})" for f, _ in fz.factors)
            raise SceneError(f"factor_colors has {len(mat.factor_colors)} colours but the "
                             f"equation has {n} distinct factors: {listed}", surface.loc.path,
                             surface.loc.line, surface.loc.field.rsplit(".", 1)[0]
                             + ".factor_colors")
        fronts = list(mat.factor_colors)
    rows = []
    for front in fronts:
        back = mat.back_color if mat.back_color is not None else tuple(0.55 * v for v in front)
        rows.append(list(front) + list(back))
    return rows


def build_scene(scene: Scene, width: int | None = None, height: int | None = None,
                samples: int | None = None) -> SceneArrays:
    """Factor, round and pack ``scene`` for the kernels; overrides replace [image] values."""
    width = width or scene.image.width
    height = height or scene.image.height
    samples = samples or scene.image.samples
    cam = scene.camera
    scale = _scene_scale(scene)
    dist = math.dist(cam.position, cam.look_at)
    near = cam.near if cam.near is not None else config.DEFAULT_NEAR_RELATIVE * dist
    far = cam.far if cam.far is not None else max(config.DEFAULT_FAR_RELATIVE * dist, 10 * scale)

    poly_start, poly_color = [0], []
    exps_parts, coef_parts = [], []
    degree, mult, poly_surface = [], [], []
    surf_poly_start = [0]
    clip_kind, clip_params, sign, materials, factorizations = [], [], [], [], []
    conditions: list = []  # per surface: a condition clip's traced factors, or None
    patch_surfaces = []
    surf_kind, region_prog_start, region_prog = [], [0], []
    leaf_start, leaf_factor, leaf_want = [0], [], []
    for index, surface in enumerate(scene.surfaces):
        mat = surface.material
        front = 1.0 if surface.front == "positive" else -1.0
        if isinstance(surface, ParametricSurface):
            # no traced factors; its row keeps surface indices the same in both tracers
            patch_surfaces.append(_patch_surface(surface, index, front))
            factorizations.append(None)
            conditions.append(None)
            surf_kind.append(SURF_SURFACE)
            region_prog_start.append(len(region_prog))
            surf_poly_start.append(len(degree))
            clip_kind.append(CLIP_NONE)
            clip_params.append([0.0] * 6)
            sign.append(1.0)
            materials.append([mat.ambient, mat.diffuse, mat.specular, mat.shininess, front])
            continue
        cut: tuple = ()  # a condition clip's traced factors (after the surface's own)
        if isinstance(surface, RegionSurface):
            fz, program = _region_program(surface.condition, surface.loc, len(leaf_want),
                                          leaf_start, leaf_factor, leaf_want)
            region_prog.extend(program)
            kind = SURF_REGION
        else:
            fz = factor(surface.polynomial)
            kind = SURF_SURFACE
            if surface.clip.condition is not None:
                cut, program = _cutout_program(surface, fz, len(leaf_want), leaf_start,
                                               leaf_factor, leaf_want)
                region_prog.extend(program)
                kind = SURF_CUTOUT
        region_prog_start.append(len(region_prog))
        surf_kind.append(kind)
        factorizations.append(fz)
        conditions.append(cut or None)
        # traced polys: the factors (multiplicity >= 1), then a condition clip's factors
        # (multiplicity 0: they bound the surface, they are not drawn)
        for f, m in list(fz.factors) + [(g, 0) for g in cut]:
            exps, coefs = _factor_arrays(f, surface)
            exps_parts.append(exps)
            coef_parts.append(coefs)
            poly_start.append(poly_start[-1] + len(coefs))
            degree.append(f.total_degree())
            mult.append(m)
            poly_surface.append(index)
        if isinstance(surface, RegionSurface):  # the cap: a poly without terms
            poly_start.append(poly_start[-1])
            degree.append(0)
            mult.append(0)
            poly_surface.append(index)
        surf_poly_start.append(len(degree))
        rows = _factor_color_rows(surface, fz)
        poly_color.extend(rows + [rows[0]] * len(cut))
        if isinstance(surface, RegionSurface):
            poly_color.append(list(surface.cap_color) + list(surface.cap_color))
        kind_name, params = _clip_row(surface)
        clip_kind.append(CLIP_KINDS[kind_name])
        clip_params.append(params)
        sign.append(-1.0 if fz.content < 0 else 1.0)  # (exact: float() of a content beyond
        # double range, e.g. 1e400 * x, overflowed)
        materials.append([mat.ambient, mat.diffuse, mat.specular, mat.shininess, front])

    light_kind, light_data = [], []
    for light in scene.lights:
        light_kind.append(LIGHT_KINDS[light.kind])
        if light.kind == "point":
            vec = light.position
        elif light.kind == "directional":
            vec = tuple(_normalize(light.direction))
        else:
            vec = (0.0, 0.0, 0.0)
        rgb = [v * light.intensity for v in light.color]
        light_data.append(list(vec) + rgb + [1.0 if light.shadows else 0.0])

    box_lo, box_hi, bounded, unbounded = _surface_boxes(scene, clip_kind, clip_params)
    if len(bounded) + len(unbounded) > config.MAX_SURFACES:
        raise SceneError(f"the scene has {len(bounded) + len(unbounded)} algebraic surfaces; "
                         f"at most {config.MAX_SURFACES} are supported", scene.path, None, None)
    tree = bvh.build(box_lo[bounded], box_hi[bounded])
    items = np.asarray(bounded, dtype=np.int64)[tree[5]] if bounded else tree[5]
    return SceneArrays(
        width=width, height=height, samples=samples,
        camera=camera_array(cam, width, height, near, far),
        background=np.asarray(scene.image.background, dtype=np.float64),
        poly_start=np.asarray(poly_start, dtype=np.int64),
        exps=np.ascontiguousarray(np.concatenate(exps_parts) if exps_parts else
                                  np.zeros((0, 3)), dtype=np.int64),
        coefs=np.ascontiguousarray(np.concatenate(coef_parts) if coef_parts else np.zeros(0)),
        poly_degree=np.asarray(degree, dtype=np.int64),
        poly_mult=np.asarray(mult, dtype=np.int64),
        poly_surface=np.asarray(poly_surface, dtype=np.int64),
        surf_poly_start=np.asarray(surf_poly_start, dtype=np.int64),
        surf_clip_kind=np.asarray(clip_kind, dtype=np.int64),
        surf_clip=np.asarray(clip_params, dtype=np.float64).reshape(-1, CLIP_WIDTH),
        surf_sign=np.asarray(sign, dtype=np.float64),
        surf_material=np.asarray(materials, dtype=np.float64).reshape(-1, MATERIAL_WIDTH),
        poly_color=np.asarray(poly_color, dtype=np.float64).reshape(-1, COLOR_WIDTH),
        light_kind=np.asarray(light_kind, dtype=np.int64),
        light_data=np.asarray(light_data, dtype=np.float64).reshape(-1, LIGHT_WIDTH),
        surf_kind=np.asarray(surf_kind, dtype=np.int64),
        region_prog_start=np.asarray(region_prog_start, dtype=np.int64),
        region_prog=np.asarray(region_prog, dtype=np.int64).reshape(-1, 2),
        leaf_start=np.asarray(leaf_start, dtype=np.int64),
        leaf_factor=np.asarray(leaf_factor, dtype=np.int64),
        leaf_want=np.asarray(leaf_want, dtype=np.float64),
        bvh_lo=tree[0], bvh_hi=tree[1], bvh_child=tree[2], bvh_start=tree[3],
        bvh_count=tree[4], bvh_items=items, surf_box_lo=box_lo, surf_box_hi=box_hi,
        unbounded=np.asarray(unbounded, dtype=np.int64),
        scale=scale,
        shadow_offset=config.SHADOW_OFFSET_RELATIVE * scale,
        factorizations=factorizations,
        conditions=conditions,
        curves=_intersection_curves(scene),
        patches=pack(patch_surfaces, scale) if patch_surfaces else None,
    )


def _clip_row(surface) -> tuple[str, list[float]]:
    """The clip the kernels use: the scene's, or, for a plain surface whose real points are
    proved to lie in a sphere (algebra/enclosure.py) smaller than its clip or without one,
    that sphere. No real root lies outside it, so every ray finds the same roots, and the
    rays that miss it are culled by its box instead of searched along their whole length."""
    c = surface.clip
    if isinstance(surface, RegionSurface) or c.condition is not None or c.kind not in (
            "none", "box", "sphere"):
        return _user_clip_row(c)
    ball = bounding_sphere(surface.polynomial)
    if ball is None or not _clip_holds(c, ball):
        return _user_clip_row(c)
    return "sphere", list(ball.centre) + [ball.radius, 0.0, 0.0]


def _user_clip_row(c) -> tuple[str, list[float]]:
    if c.kind == "box":
        return "box", list(c.lo) + list(c.hi)
    if c.kind == "sphere":
        return "sphere", list(c.lo) + [c.radius, 0.0, 0.0]
    return c.kind, [0.0] * 6


def _clip_holds(c, ball: Enclosure) -> bool:
    """Whether the scene's clip holds the whole sphere (then the sphere alone is the clip)."""
    r = ball.radius
    if c.kind == "none":
        return True
    if c.kind == "box":
        return all(lo <= x - r and x + r <= hi for lo, x, hi in zip(c.lo, ball.centre, c.hi))
    return math.dist(c.lo, ball.centre) + r <= c.radius


def _surface_boxes(scene: Scene, clip_kind: list, clip_params: list):
    """Each surface's clip box (a sphere's bounding box), which clipped algebraic surfaces
    go into the hierarchy and which unclipped ones every ray must test."""
    n = len(scene.surfaces)
    lo, hi = np.zeros((n, 3)), np.zeros((n, 3))
    bounded, unbounded = [], []
    for s, surface in enumerate(scene.surfaces):
        if isinstance(surface, ParametricSurface):
            continue  # traced by the patch tracer
        p = clip_params[s]
        if clip_kind[s] == CLIP_BOX:
            lo[s], hi[s] = p[:3], p[3:6]
        elif clip_kind[s] == CLIP_SPHERE:
            lo[s], hi[s] = np.subtract(p[:3], p[3]), np.add(p[:3], p[3])
        else:
            unbounded.append(s)
            continue
        bounded.append(s)
    return lo, hi, bounded, unbounded


def _factor_arrays(f, surface) -> tuple[np.ndarray, np.ndarray]:
    """A traced factor's term table, coefficients scaled to max-norm 1 (signs kept)."""
    try:
        exps, coefs = polynomial_to_arrays(f, normalized=True)
    except OverflowError:
        raise SceneError("a coefficient is too large for double precision (above 1.8e308); "
                         "rescale the equation", surface.loc.path, surface.loc.line,
                         surface.loc.field) from None
    norm = np.abs(coefs).max()
    if norm == 0 or not np.isfinite(norm):
        raise SceneError("coefficients vanish when rounded to double precision; rescale the "
                         "equation", surface.loc.path, surface.loc.line, surface.loc.field)
    return exps, coefs / norm  # a positive scale keeps every sign


_OPCODES = {"not": R_NOT, "and": R_AND, "or": R_OR, "xor": R_XOR}


def _region_program(condition, loc, first_leaf: int, leaf_start: list,
                    leaf_factor: list, leaf_want: list) -> tuple[Factorization, list]:
    """A boolean tree's distinct odd-multiplicity factors (as a Factorization listing them)
    and the tree in postfix; appends its leaves to the leaf tables (a region's, or a
    condition clip's: ``loc`` is where the condition was written).

    A leaf ``c * prod f_i^m_i < 0`` holds where the product of the signs of its factors of odd
    multiplicity equals -sign(c) (> 0: +sign(c)); factors of even multiplicity change no sign
    (their zero set has no volume) and are not traced.
    """
    traced: list = []
    program: list = []
    leaf_index = first_leaf

    def emit(node) -> None:
        nonlocal leaf_index
        if isinstance(node, Leaf):
            fz = factor(node.polynomial)
            for f, m in fz.factors:
                if m % 2 == 1:
                    if f not in traced:
                        traced.append(f)
                    leaf_factor.append(traced.index(f))
            leaf_start.append(len(leaf_factor))
            leaf_want.append(float(node.sign) * (1.0 if fz.content > 0 else -1.0))
            program.append([R_LEAF, leaf_index])
            leaf_index += 1
            return
        for child in node.children:
            emit(child)
        program.append([_OPCODES[node.op], 0])

    emit(condition)
    if not traced:
        raise SceneError("no inequality here changes sign anywhere (every factor has even "
                         "multiplicity), so the region is empty or everything", loc.path,
                         loc.line, loc.field)
    if len(traced) > config.MAX_REGION_FACTORS:
        raise SceneError(f"the inequalities have {len(traced)} distinct factors; a region may "
                         f"have at most {config.MAX_REGION_FACTORS}", loc.path, loc.line,
                         loc.field)
    total = sum(f.total_degree() for f in traced)
    if total > config.MAX_REGION_ROOTS:
        raise SceneError(f"the factors' degrees add up to {total}; a region may have at most "
                         f"{config.MAX_REGION_ROOTS}", loc.path, loc.line, loc.field)
    return Factorization(content=Fraction(1), factors=tuple((f, 1) for f in traced)), program


def _cutout_program(surface, fz: Factorization, first_leaf: int, leaf_start: list,
                    leaf_factor: list, leaf_want: list) -> tuple[tuple, list]:
    """A condition clip's traced factors and its tree in postfix (see _region_program).

    A factor the surface shares is zero all over that part of the surface: its sign there
    decides nothing, so it is refused. Every root of the condition's factors and of one
    surface factor must fit the kernel's root table."""
    loc = surface.clip.condition_loc
    cond, program = _region_program(surface.clip.condition, loc, first_leaf, leaf_start,
                                    leaf_factor, leaf_want)
    cut = tuple(g for g, _ in cond.factors)
    own = [f for f, _ in fz.factors]
    for g in cut:
        if g in own:
            raise SceneError(f"the condition's factor ({g}) is a factor of the surface itself: "
                             "it is zero all over that part of the surface, so it cannot cut "
                             "it", loc.path, loc.line, loc.field)
    total = sum(g.total_degree() for g in cut) + max(f.total_degree() for f in own)
    if total > config.MAX_REGION_ROOTS:
        raise SceneError(f"the condition's factors and the surface's have degrees adding up to "
                         f"{total}; at most {config.MAX_REGION_ROOTS}", loc.path, loc.line,
                         loc.field)
    return cut, program


def _curve_arrays(g, curve, surface) -> CurveArrays:
    factors = []
    for h, _ in factor(g).factors:
        exps, coefs = _factor_arrays(h, surface)
        factors.append((exps.astype(np.int64), coefs))
    return CurveArrays(factors=factors, width=curve.width, color=np.array(curve.color))


def _intersection_curves(scene: Scene) -> dict:
    """Surface index -> the intersection curves drawn on it: with = "g" on its own surface,
    surface = "name" on both (each with the other's polynomial)."""
    named = {s.name: i for i, s in enumerate(scene.surfaces)
             if getattr(s, "polynomial", None) is not None and s.name}
    curves: dict = {}
    for index, surface in enumerate(scene.surfaces):
        for curve in getattr(surface, "intersections", ()):
            if curve.polynomial is not None:
                curves.setdefault(index, []).append(_curve_arrays(curve.polynomial, curve,
                                                                  surface))
                continue
            other = named.get(curve.surface)
            loc = curve.loc
            if other is None or other == index:
                known = ", ".join(repr(n) for n in named) or "none"
                raise SceneError(f"no other algebraic surface is named {curve.surface!r} "
                                 f"(named algebraic surfaces: {known})", loc.path, loc.line,
                                 loc.field)
            g = scene.surfaces[other].polynomial
            curves.setdefault(index, []).append(_curve_arrays(g, curve, surface))
            curves.setdefault(other, []).append(_curve_arrays(surface.polynomial, curve,
                                                              scene.surfaces[other]))
    return curves


def _section_arrays(section) -> SectionArrays:
    def table(poly):
        exps, coefs = polynomial_to_arrays(poly, normalized=True)
        return exps.astype(np.int64), coefs

    fz = factor(section.polynomial)
    exps, coefs = polynomial_to_arrays(section.polynomial, normalized=True)
    return SectionArrays(factors=[table(f) for f, _ in fz.factors],
                         sign_exps=exps.astype(np.int64),
                         sign_coefs=coefs,
                         positive=np.array(section.positive_color),
                         negative=np.array(section.negative_color),
                         line=np.array(section.line_color), width=section.line_width)


def _patch_surface(surface: ParametricSurface, index: int, front: float) -> PatchSurface:
    mat = surface.material
    back = mat.back_color if mat.back_color is not None else tuple(0.55 * v for v in mat.color)
    return PatchSurface(
        pieces=list(surface.pieces), loops=[list(loop) for loop in surface.loops],
        edges=[list(refs) for refs in surface.edges],
        material=np.array([mat.ambient, mat.diffuse, mat.specular, mat.shininess, front]),
        color=np.array(list(mat.color) + list(back)),
        shading=SHADING_MODES[surface.shading], index=index,
        section=_section_arrays(surface.section) if surface.section is not None else None,
        isolines=_isoline_arrays(surface.isolines, surface.pieces))


def _isoline_arrays(lines, pieces) -> IsolineArrays | None:
    if lines is None:
        return None
    u_values, v_values = knot_lines(list(pieces)) if lines.knots else (None, None)
    return IsolineArrays(u=lines.u, v=lines.v, width=lines.width, color=np.array(lines.color),
                         u_values=u_values, v_values=v_values)
