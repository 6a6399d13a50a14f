"""The render loop for scenes with patches: rays in batches through both tracers.

Embree cannot be called from inside a Numba kernel, so scenes with parametric surfaces are
rendered as a wavefront, one block of rows at a time (and so are scenes with intersection
curves, drawn over the shading here): camera rays (Numba) -> closest algebraic
hit (Numba, Sturm) -> closest patch hit nearer than it (Embree + Newton) -> shadow rays through
both tracers -> shading (tracer/shading.py, the terms ``kernels.shade`` inlines). Scenes with
algebraic surfaces only keep the fused per-pixel kernel (``pipeline.render_rows``).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import compile_share
from ..arrays import SceneArrays
from ..jit import CompileWatch
from ..layout import (
    C_FAR,
    C_NEAR,
    C_UP,
    L_AMBIENT,
    SHADE_GAUSSIAN,
    SHADE_ISOPHOTES,
    SHADE_MEAN,
    SHADE_PHONG,
    SHADE_SECTION,
    SHADE_ZEBRA,
)
from . import kernels, shading
from .channels import CHANNELS, PATCH_CHANNELS
from .compile_plans import patch_ahead
from .exact import resolve_batch
from .intersections import curve_coverage, poly_value_grad
from .isolines import isoline_coverage
from .patch_walk import PatchTracer
from .progress import progress_bar

ZEBRA_STRIPES = 12  # light/dark pairs over the half-circle of reflection directions
ISOPHOTE_BANDS = 10  # bands of equal brightness n . v


class HitBatch:
    """Closest hits of a batch of rays through every tracer, with what shading needs."""

    def __init__(self, n: int) -> None:
        self.t = np.full(n, np.inf)
        self.surface = np.full(n, -1, dtype=np.int64)
        self.normal = np.zeros((n, 3))  # towards f > 0 (algebraic) or along S_u x S_v
        self.color = np.zeros((n, 6))  # front and back colour
        self.material = np.zeros((n, 5))
        self.shading = np.zeros(n, dtype=np.int64)
        self.roots = np.zeros(n)
        self.uv = np.zeros((n, 2))
        self.patch = np.full(n, -1, dtype=np.int64)
        self.curvature = np.zeros((n, 2))
        self.undecided = np.zeros(n)
        self.in_band = np.zeros(n)  # patch hits decided in the band (tracer/patch_cells.py)
        self.resolved = np.zeros(n)  # algebraic hits re-solved exactly (tracer/exact.py)
        self.psurf = np.full(n, -1, dtype=np.int64)  # index among the patch surfaces
        self.sub = np.full(n, -1, dtype=np.int64)  # patch hits: the sub-patch, and ...
        self.ab = np.zeros((n, 2))  # ... its parameters there (isolines' derivatives)

    @property
    def hit(self) -> np.ndarray:
        return self.surface >= 0


def closest_hits(arrays: SceneArrays, tracer: PatchTracer | None, origins, directions, tmin,
                 tmax, count_all) -> HitBatch:
    """Nearest hit of each ray (unit directions) over algebraic surfaces and patches."""
    n = origins.shape[0]
    out = HitBatch(n)
    if arrays.poly_degree.size:
        poly = np.empty(n, dtype=np.int64)
        roots = np.empty(n, dtype=np.int64)
        doubt = np.zeros(n, dtype=np.bool_)
        kernels.intersect_rays(origins, directions, tmin, tmax, kernels.scene_record(arrays),
                               count_all, out.t, poly, out.normal, roots, doubt)
        resolve_batch(arrays, origins, directions, tmin, tmax, out.t, poly, out.normal, doubt)
        out.resolved = doubt.astype(np.float64)
        out.roots = roots.astype(np.float64)
        hit = poly >= 0
        p = poly[hit]
        out.surface[hit] = arrays.poly_surface[p]
        out.color[hit] = arrays.poly_color[p]
        out.material[hit] = arrays.surf_material[out.surface[hit]]
    if tracer is not None:
        hits = tracer.query(origins, directions, tmin, np.minimum(out.t, tmax))
        # the rows of the patch hits (each nearer than any algebraic hit), written in place
        tracer.details(hits, out.normal, out.uv, out.patch, out.curvature)
        won = hits.sub >= 0
        pa = tracer.patches
        ps = pa.piece_surface[pa.sub_piece[hits.sub[won]]]
        out.t[won] = hits.t[won]
        out.surface[won] = pa.surf_index[ps]
        out.color[won] = pa.surf_color[ps]
        out.material[won] = pa.surf_material[ps]
        out.shading[won] = pa.surf_shading[ps]
        out.undecided = hits.undecided.astype(np.float64)
        out.in_band = ((hits.in_band > 0) & won).astype(np.float64)
        out.psurf[won] = ps
        out.sub[won] = hits.sub[won]
        out.ab[won, 0], out.ab[won, 1] = hits.a[won], hits.b[won]
    return out


def occluded(arrays: SceneArrays, tracer: PatchTracer | None, origins, directions, tmax,
             start_sub=None, start_ab=None):
    """Whether each shadow ray is blocked before tmax by any surface; ``start_sub`` and
    ``start_ab``: the sub-patch (-1: none) and its parameters that each ray leaves (a hint
    for the patch walk, PatchTracer.query)."""
    n = origins.shape[0]
    blocked = np.zeros(n, dtype=np.bool_)
    if arrays.poly_degree.size:
        kernels.occluded_rays(origins, directions, tmax, kernels.scene_record(arrays),
                              blocked)
    if tracer is not None:
        rest = np.flatnonzero(~blocked)
        if rest.size:
            hits = tracer.query(origins[rest], directions[rest], np.zeros(rest.size),
                                tmax[rest], any_hit=True,
                                start_sub=None if start_sub is None else start_sub[rest],
                                start_ab=None if start_ab is None else start_ab[rest])
            blocked[rest[hits.sub >= 0]] = True
    return blocked


def _stripes(x: np.ndarray) -> np.ndarray:
    """Soft-edged 0/1 stripes of period 1 in x (a narrow smoothstep keeps edges crisp)."""
    return 0.5 + 0.5 * np.clip(np.sin(2 * math.pi * x) * 6.0, -1.0, 1.0)


def shade_hits(arrays: SceneArrays, tracer: PatchTracer | None, h: HitBatch, origins,
               directions, curvature_range) -> np.ndarray:
    """RGB of each ray: the background on a miss, else Blinn-Phong with shadows (the Numba
    terms of tracer/shading.py, shared with ``kernels.shade``) or the surface's analysis
    view. Shadow rays go through both tracers in one batch per light."""
    n = origins.shape[0]
    rgb = np.tile(arrays.background, (n, 1))
    hit = np.flatnonzero(h.hit)
    if not hit.size:
        return rgb
    k = hit.size
    d = directions[hit]
    p = origins[hit] + h.t[hit, None] * d
    mat = h.material[hit]
    ns = np.empty((k, 3))  # the normal of the side the eye sees
    color = np.empty((k, 3))  # the colour that side wears
    shading.seen_sides(h.normal[hit], d, mat, h.color[hit], ns, color)
    mode = h.shading[hit]
    line = None
    if np.any(mode == SHADE_SECTION):
        color, line = _section_colors(arrays, h, hit, p, mode == SHADE_SECTION, color)
    out = np.zeros((k, 3))
    far = float(arrays.camera[C_FAR])
    lvec, dist, ndl = np.zeros((k, 3)), np.zeros(k), np.zeros(k)
    lit, shadow_origin = np.zeros(k, dtype=np.bool_), np.zeros((k, 3))
    for kind, ld in zip(arrays.light_kind, arrays.light_data):
        if kind != L_AMBIENT:
            shading.light_rays(kind, ld, p, ns, far, arrays.shadow_offset, lvec, dist, ndl, lit,
                               shadow_origin)
            if ld[6] > 0.0 and lit.any():
                idx = np.flatnonzero(lit)
                blocked = occluded(arrays, tracer, shadow_origin[idx], lvec[idx], dist[idx],
                                   h.sub[hit[idx]], h.ab[hit[idx]])
                lit[idx[blocked]] = False
        shading.add_light(kind, ld, mat, color, ns, d, lvec, ndl, lit, out)
    if np.any((mode != SHADE_PHONG) & (mode != SHADE_SECTION)):
        out = _analysis(out, mode, ns, d, color, h.curvature[hit], arrays, curvature_range,
                        h.surface[hit])
    if line is not None:  # the zero curve over the lit section, unlit and antialiased
        coverage, line_rgb = line
        out = out * (1 - coverage[:, None]) + line_rgb * coverage[:, None]
    if tracer is not None and arrays.patches.isolines:  # u and v lines, likewise
        coverage, line_rgb = isoline_coverage(arrays, h.psurf[hit], h.sub[hit], h.ab[hit],
                                              h.uv[hit], p)
        out = out * (1 - coverage[:, None]) + line_rgb * coverage[:, None]
    if arrays.curves:  # intersection curves on algebraic surfaces, likewise
        coverage, line_rgb = curve_coverage(arrays, h.surface[hit], p, h.normal[hit])
        out = out * (1 - coverage[:, None]) + line_rgb * coverage[:, None]
    rgb[hit] = out
    return rgb


def _section_colors(arrays: SceneArrays, h: HitBatch, hit: np.ndarray, p: np.ndarray,
                    is_section: np.ndarray, color: np.ndarray):
    """Section hits: the colour of the sign of f at the point, and the zero curve's coverage
    of the pixel from the distance estimate |g| / |grad g| of the nearest factor g, against
    the pixel's footprint at that distance (a line of constant width in pixels)."""
    from ..layout import C_ORTHO_HALF, C_PROJECTION, C_TAN_HALF

    color = color.copy()
    coverage = np.zeros(hit.size)
    line_rgb = np.zeros((hit.size, 3))
    cam = arrays.camera
    if cam[C_PROJECTION] == 0.0:
        footprint = 2.0 * h.t[hit] * cam[C_TAN_HALF] / arrays.height
    else:
        footprint = np.full(hit.size, 2.0 * cam[C_ORTHO_HALF] / arrays.height)
    ps = h.psurf[hit]
    for index, sec in arrays.patches.sections.items():
        sel = np.flatnonzero(is_section & (ps == index))
        if not sel.size:
            continue
        q = p[sel]
        value, _ = poly_value_grad(sec.sign_exps, sec.sign_coefs, q)
        color[sel] = np.where((value > 0)[:, None], sec.positive, sec.negative)
        dist = np.full(sel.size, np.inf)
        for exps, coefs in sec.factors:
            g, grad = poly_value_grad(exps, coefs, q)
            norm = np.linalg.norm(grad, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                dist = np.minimum(dist, np.where(norm > 0, np.abs(g) / norm, np.inf))
        half = 0.5 * sec.width
        coverage[sel] = np.clip(half + 0.5 - dist / footprint[sel], 0.0, 1.0)
        line_rgb[sel] = sec.line
    return color, (coverage, line_rgb)


def _analysis(out, mode, ns, d, color, curvature, arrays, curvature_range, surface):
    """Zebra stripes (reflection lines), isophotes and curvature maps (diverging colours)."""
    out = out.copy()
    cos_view = np.clip(-np.einsum("ij,ij->i", ns, d), 0.0, 1.0)
    up = arrays.camera[C_UP:C_UP + 3]
    z = mode == SHADE_ZEBRA
    if z.any():
        r = d[z] - 2.0 * np.einsum("ij,ij->i", d[z], ns[z])[:, None] * ns[z]
        elevation = np.arcsin(np.clip(r @ up, -1.0, 1.0)) / math.pi  # in [-1/2, 1/2]
        s = _stripes(elevation * ZEBRA_STRIPES)
        out[z] = (0.08 + 0.87 * s)[:, None] * (0.35 + 0.65 * cos_view[z])[:, None]
    iso = mode == SHADE_ISOPHOTES
    if iso.any():
        band = np.floor(cos_view[iso] * ISOPHOTE_BANDS) % 2
        out[iso] = color[iso] * (0.45 + 0.55 * band)[:, None] * (0.5 + 0.5 * cos_view[iso])[
            :, None]
    for which, column in ((SHADE_GAUSSIAN, 0), (SHADE_MEAN, 1)):
        sel = mode == which
        if sel.any():
            k = curvature[sel, column]
            rng = np.array([curvature_range.get((int(s), column), 1.0) for s in surface[sel]])
            x = np.clip(np.nan_to_num(k / rng), -1.0, 1.0)
            out[sel] = diverging(x) * (0.55 + 0.45 * cos_view[sel])[:, None]
    return out


def diverging(x: np.ndarray) -> np.ndarray:
    """Blue (-1) - white (0) - red (+1), the curvature legend's colours."""
    x = np.asarray(x, dtype=np.float64)[..., None]
    blue = np.array([0.15, 0.3, 0.85])
    red = np.array([0.85, 0.15, 0.1])
    white = np.array([0.95, 0.95, 0.95])
    return np.where(x < 0, white + (-x) * (blue - white), white + x * (red - white))


def curvature_ranges(arrays: SceneArrays, tracer: PatchTracer | None) -> dict:
    """Colour scale of each curvature map: the 95th percentile of |K| and |H| over a 5 x 5 grid
    of every sub-patch of the surface ((surface index, 0 or 1) -> value), so a scale does not
    depend on the view. Recorded in the EXR metadata as the legend."""
    if tracer is None:
        return {}
    pa = tracer.patches
    wanted = np.isin(pa.surf_shading, (SHADE_GAUSSIAN, SHADE_MEAN))
    if not wanted.any():
        return {}  # no curvature map in the scene: nothing to scale (7% of a teapot render)
    subs = np.flatnonzero(wanted[pa.piece_surface[pa.sub_piece]])
    subs = np.repeat(subs, 25)
    g = (np.arange(5) + 0.5) / 5
    a = np.tile(np.repeat(g, 5), subs.size // 25)
    b = np.tile(np.tile(g, 5), subs.size // 25)
    from .patch_eval import sample_curvature

    curv = np.zeros((subs.size, 2))
    sample_curvature(subs, a, b, tracer.pgeo, curv)
    surf = pa.surf_index[pa.piece_surface[pa.sub_piece[subs]]]
    out = {}
    for s in np.unique(surf):
        for column in (0, 1):
            v = np.abs(curv[surf == s, column])
            v = v[np.isfinite(v)]
            out[(int(s), column)] = float(np.percentile(v, 95)) if v.size and \
                np.percentile(v, 95) > 0 else 1.0
    return out


def render_wavefront(arrays: SceneArrays, progress: bool = False, rows_per_block: int | None = None,
                     threads: int | None = None, rows: tuple[int, int] | None = None):
    """Render a scene that has patches; returns (planes dict, compile seconds, render
    seconds, extra metadata). ``threads``: the patch walk's threads (default: up to 2).
    ``rows = (first, count)``: only those rows (a band of the image, for distributed
    renders: every ray is a pure function of the scene and its pixel, so a band is those rows
    of the whole image, byte for byte); the planes then hold ``count`` rows."""
    w, h, samples = arrays.width, arrays.height, arrays.samples
    first, count_rows = rows if rows is not None else (0, h)
    start = time.perf_counter()
    # (no patches: the algebraic surfaces alone, as the fused kernel draws them; tests)
    tracer = PatchTracer(arrays.patches, threads=threads) if arrays.patches else None
    watch = CompileWatch(progress)  # (real compiles, in whichever block they happen)
    if tracer is not None:
        with watch:  # (a cold cache, while a helper compiles the walk's search: raytrace/
            compile_share.ahead(patch_ahead(tracer.pgeo))  # compile_share.py)
    names = CHANNELS + PATCH_CHANNELS
    planes = {name: np.zeros((count_rows, w), dtype=np.float32) for name in names}
    near, far = arrays.camera[C_NEAR], arrays.camera[C_FAR]
    extra = samples if samples > 1 else 0
    with watch:
        ranges = curvature_ranges(arrays, tracer)
        with progress_bar(count_rows, progress) as advance:
            # blocks of about 32,768 pixels: few enough Python rounds, and Ctrl-C and the
            # progress bar answer between blocks
            if rows_per_block is None:
                rows_per_block = max(1, min(h, 32768 // max(w, 1)))
            for row0 in range(first, first + count_rows, rows_per_block):
                nrows = min(rows_per_block, first + count_rows - row0)
                npix = nrows * w
                count = npix * (1 + extra)
                o = np.empty((count, 3))
                d = np.empty((count, 3))
                kernels.camera_rays(arrays.camera, w, h, samples, row0, nrows, o, d)
                tmin = np.full(count, near)
                tmax = np.full(count, far)
                centre = closest_hits(arrays, tracer, o[:npix], d[:npix], tmin[:npix],
                                      tmax[:npix], True)
                rgb_c = shade_hits(arrays, tracer, centre, o[:npix], d[:npix], ranges)
                rows = slice(row0 - first, row0 - first + nrows)
                hit = centre.hit
                put = lambda name, v: planes[name].__setitem__(rows, v.reshape(nrows, w))  # noqa
                pos = o[:npix] + np.where(hit, centre.t, 0.0)[:, None] * d[:npix]
                put("Z", np.where(hit, centre.t, np.inf))
                for k, axis in enumerate("XYZ"):
                    put(f"N.{axis}", centre.normal[:, k])
                    put(f"P.{axis}", np.where(hit, pos[:, k], 0.0))
                put("id.surface", centre.surface.astype(np.float64))
                put("diag.roots", centre.roots)
                put("diag.resolved", centre.resolved)
                put("uv.U", centre.uv[:, 0])
                put("uv.V", centre.uv[:, 1])
                put("id.patch", centre.patch.astype(np.float64))
                put("curv.K", np.where(centre.patch >= 0, centre.curvature[:, 0], 0.0))
                put("curv.H", np.where(centre.patch >= 0, centre.curvature[:, 1], 0.0))
                put("diag.undecided", centre.undecided)
                put("diag.band", centre.in_band)
                if extra:
                    sh = closest_hits(arrays, tracer, o[npix:], d[npix:], tmin[npix:], tmax[npix:],
                                      False)
                    rgb_s = shade_hits(arrays, tracer, sh, o[npix:], d[npix:], ranges)
                    rgb = rgb_s.reshape(npix, extra, 3).mean(axis=1)
                    alpha = sh.hit.reshape(npix, extra).mean(axis=1)
                else:
                    rgb, alpha = rgb_c, hit.astype(np.float64)
                for k, name in enumerate("RGB"):
                    put(name, rgb[:, k])
                put("A", alpha)
                advance(nrows)
    done = time.perf_counter()
    shown = {int(i): int(m) for i, m in zip(arrays.patches.surf_index,
                                            arrays.patches.surf_shading)} if tracer else {}
    legend = {f"surface {s} {'Gaussian' if c == 0 else 'mean'} curvature": v
              for (s, c), v in ranges.items()
              if shown.get(s) == (SHADE_GAUSSIAN if c == 0 else SHADE_MEAN)}
    return planes, watch.seconds, max(done - start - watch.seconds, 0.0), legend
