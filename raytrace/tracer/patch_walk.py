"""Ray queries against patches: Embree finds hull boxes in order of distance, the certified
cell search (patch_cells) finds the crossing in each.

Embree returns only the nearest hull hit, so each ray is re-cast from just past its last hull
hit (a fixed offset in the normalized frame, below the boxes' padding, so no box is skipped)
with tfar cut to the best surface hit found so far: the walk ends for a ray as soon as no hull
box starts before its best hit. The whole walk of a ray runs in one compiled function, which
calls Embree's ``rtcIntersect1`` itself (tracer/embree.py); rays are spread over the threads
in interleaved chunks of short runs: neighbouring stretches of pixels (which cost alike) land
on different threads, while the consecutive rays of a run mostly meet the same sub-patches,
whose nets are then still in cache.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from .. import config
from ..geometry.box_grid import box_holds, box_interval, cell_range
from ..layout import TRIANGLES_PER_BOX
from . import embree
from . import patch_cells as pc
from . import patch_eval as pe
from .borrow import borrowed, keep_alive
from .records import new_cell_scratch, new_patch_scratch, patch_record

_CHUNKS = 64  # interleaved chunks of rays per query (load balance between threads)
_RUN = 16  # consecutive rays a chunk takes at a time (memory locality: the same sub-patches)
_VISITED = 64  # sub-patches remembered per ray (a sub-patch is never searched twice)
_BOUNDS_PAD = 1e-3  # of the hull scale, around the boxes' bounds (float32 rounding: ~1e-7)


@dataclass
class PatchHits:
    t: np.ndarray  # float64 (n,), inf on a miss
    sub: np.ndarray  # int64 (n,), sub-patch index, -1 on a miss
    a: np.ndarray  # sub-patch parameters of the hit
    b: np.ndarray
    undecided: np.ndarray  # int64 (n,), cells left when the cell limit was reached (diagnostic)
    hull_steps: np.ndarray  # int64 (n,), hull boxes visited
    in_band: np.ndarray  # int64 (n,), > 0 where the hit is a band decision (patch_cells)


class PatchTracer:
    """Closest-hit and any-hit queries of rays against every patch of a scene."""

    def __init__(self, patches, threads: int | None = None) -> None:
        self.patches = patches
        self.pgeo = patch_record(patches)
        # the Embree frame (centre, scale), then the hull boxes' bounds in the world, padded
        # well past float32 rounding: a ray missing them cannot meet a box (no Embree call)
        v = np.asarray(patches.hull_vertices, dtype=np.float64)
        lo = (v.min(axis=0) if len(v) else np.zeros(3)) * patches.hull_scale
        hi = (v.max(axis=0) if len(v) else np.zeros(3)) * patches.hull_scale
        pad = _BOUNDS_PAD * patches.hull_scale
        self.frame = np.array([*patches.hull_centre, patches.hull_scale,
                               *(patches.hull_centre + lo - pad),
                               *(patches.hull_centre + hi + pad)], dtype=np.float64)
        self.embree = embree.kept_triangles(patches.hull_vertices, patches.hull_triangles)
        self.threads = max(1, min(threads or 2, numba.config.NUMBA_NUM_THREADS,
                                  os.cpu_count() or 1))
        self.tol = config.PATCH_NEWTON_TOLERANCE * patches.scene_scale
        self.band = config.PATCH_BAND * patches.scene_scale
        self.offset = config.PATCH_RECAST_OFFSET * patches.hull_scale

    def query(self, origins: np.ndarray, directions: np.ndarray, tmin: np.ndarray,
              tmax: np.ndarray, any_hit: bool = False, start_sub: np.ndarray | None = None,
              start_ab: np.ndarray | None = None) -> PatchHits:
        """Nearest hit in (tmin, tmax) of each ray (unit directions); ``any_hit`` stops at
        the first hit found (shadow rays). ``start_sub`` (-1: none) and ``start_ab``: the
        sub-patch and its parameters where each ray leaves a surface (shadow rays), which
        the walk skips where it is proved to lie wholly behind the ray
        (patch_cells.clear_ahead): a hint for speed, the answers are the same without."""
        n = origins.shape[0]
        origins = np.ascontiguousarray(origins, dtype=np.float64)
        directions = np.ascontiguousarray(directions, dtype=np.float64)
        tmin = np.ascontiguousarray(tmin, dtype=np.float64)
        tmax = np.ascontiguousarray(tmax, dtype=np.float64)
        if start_sub is None or not any_hit:
            start_sub, start_ab = np.full(n, -1, dtype=np.int64), np.zeros((n, 2))
        start_sub = np.ascontiguousarray(start_sub, dtype=np.int64)
        start_ab = np.ascontiguousarray(start_ab, dtype=np.float64)
        hits = PatchHits(tmax.copy(), np.full(n, -1, dtype=np.int64), np.zeros(n),
                         np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                         np.zeros(n, dtype=np.int64))
        args = (origins, directions, tmin, tmax, any_hit, self.embree.intersect,
                self.embree.scene, self.frame, self.offset, self.tol, self.band, self.pgeo,
                hits.t, hits.sub, hits.a, hits.b, hits.undecided, hits.hull_steps,
                hits.in_band, start_sub, start_ab)
        done = np.zeros(n, dtype=np.uint8)
        previous = numba.get_num_threads()
        numba.set_num_threads(self.threads)
        try:
            walk_rays(*args, done)
        except Exception as error:  # noqa: BLE001 (re-raised as PatchWalkError below)
            _report_failure(done, args, error)
        finally:
            numba.set_num_threads(previous)
        if not (done == 2).all():
            # an exception inside a prange chunk can be lost (Numba raises only what the
            # launching thread raised: numba/numba#2811, #6976): the chunk stopped at that
            # ray, whose walk would otherwise come back a silent miss
            _report_failure(done, args, None)
        hits.t = np.where(hits.sub >= 0, hits.t, np.inf)
        return hits

    def details(self, hits: PatchHits, normal: np.ndarray | None = None,
                uv: np.ndarray | None = None, patch: np.ndarray | None = None,
                curvature: np.ndarray | None = None):
        """(normal (n, 3), uv (n, 2), patch id (n,), curvature (n, 2)) of the hits; arrays
        passed in receive the rows of the hits and keep their other rows."""
        n = hits.t.shape[0]
        normal = np.zeros((n, 3)) if normal is None else normal
        uv = np.zeros((n, 2)) if uv is None else uv
        patch = np.full(n, -1, dtype=np.int64) if patch is None else patch
        curvature = np.zeros((n, 2)) if curvature is None else curvature
        rays = np.flatnonzero(hits.sub >= 0).astype(np.int64)
        pe.hit_details(rays, hits.sub, hits.a, hits.b, self.pgeo, normal, uv, patch, curvature)
        return normal, uv, patch, curvature


class PatchWalkError(RuntimeError):
    """A ray's walk raised inside the compiled walk: a bug, never a miss."""


def _report_failure(done: np.ndarray, args: tuple, error: Exception | None) -> None:
    """Raise :class:`PatchWalkError` for a walk that stopped: a ray started but not done
    (done 1) is one whose walk raised (the other rays of its thread may never have started,
    done 0); the first is walked again alone, outside the parallel loop, so that its own
    exception is the cause."""
    undone = np.flatnonzero(done == 1)
    if not len(undone):
        undone = np.flatnonzero(done == 0)
    if not len(undone):
        raise PatchWalkError(f"the patch walk failed: {error!r}") from error
    r, n = int(undone[0]), args[0].shape[0]
    origins, directions, tmin, tmax = args[:4]
    what = (f"the patch walk failed on ray {r} of {n}: origin {origins[r].tolist()}, "
            f"direction {directions[r].tolist()}, t in ({tmin[r]!r}, {tmax[r]!r})")
    try:
        _walk_chunk(np.int64(r), np.int64(n), np.int64(1), *args, done)  # (this ray alone)
    except Exception as again:  # noqa: BLE001
        raise PatchWalkError(f"{what}: {type(again).__name__}: {again}") from again
    raise PatchWalkError(f"{what} ({error!r}; walked alone it did not fail again)") from error


@njit(cache=True)
def _misses_bounds(frame, ox, oy, oz, dx, dy, dz, t0, t1):
    """Whether the ray's stretch (t0, t1) misses the axis-aligned bounds frame[4:10]."""
    o = (ox, oy, oz)
    d = (dx, dy, dz)
    for k in range(3):
        lo, hi = frame[4 + k], frame[7 + k]
        if d[k] == 0.0:
            if not lo <= o[k] <= hi:
                return True
            continue
        a = (lo - o[k]) / d[k]
        b = (hi - o[k]) / d[k]
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
    return not t0 <= t1


@njit(parallel=True, cache=True)
def walk_rays(origins, directions, tmin, tmax, any_hit, intersect, scene, frame, offset, tol,
              band, pgeo, best_t, best_sub, best_a, best_b, undecided, steps, in_band,
              start_sub, start_ab, done):
    """The walk of every ray (see the module docstring); results in best_t .. in_band
    (``best_t`` starts as tmax), and done[r] = 1 while ray r is walked, 2 once it is done (a
    ray left at 1 raised: PatchTracer.query reports it). Each chunk's runs of rays run
    serially."""
    n = origins.shape[0]
    chunks = min(_CHUNKS, (n + _RUN - 1) // _RUN)
    for c in prange(chunks):
        _walk_chunk(np.int64(c), chunks, np.int64(_RUN), origins, directions, tmin, tmax,
                    any_hit, intersect, scene, frame, offset, tol, band, pgeo, best_t, best_sub,
                    best_a, best_b, undecided, steps, in_band, start_sub, start_ab, done)


@njit(cache=True)
def _walk_chunk(c, chunks, run, origins, directions, tmin, tmax, any_hit, intersect, scene,
                frame, offset, tol, band, pgeo, best_t, best_sub, best_a, best_b, undecided,
                steps, in_band, start_sub, start_ab, done):
    """The walk of chunk c's rays: the runs of ``run`` consecutive rays that start at
    (c + k chunks) run, k = 0, 1, ... (chunk r of n runs of 1: ray r alone)."""
    owner = new_patch_scratch()
    scratch = borrowed(owner)
    cell_owner = new_cell_scratch()
    cells = borrowed(cell_owner)
    out = scratch.point
    pg = borrowed(pgeo)
    frames, nbr_start, nbr = pg.box_frame, pg.box_nbr_start, pg.box_nbr
    grid, grid_keys, grid_boxes = pg.grid, pg.grid_keys, pg.grid_boxes
    buffer = np.zeros(embree.RAYHIT_WORDS + 4, dtype=np.float32)
    shift = ((16 - buffer.ctypes.data % 16) % 16) // 4  # RTCRayHit is 16-byte aligned
    rh = buffer[shift:shift + embree.RAYHIT_WORDS]
    words = rh.view(np.uint32)
    address = rh.ctypes.data
    visited = np.empty(_VISITED, dtype=np.int64)
    cx, cy, cz, scale = frame[0], frame[1], frame[2], frame[3]
    n = origins.shape[0]
    for i in range(n):
        r = (c + (i // run) * chunks) * run + i % run  # this chunk's i-th ray
        if r >= n:
            break
        done[r] = 1
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        dx, dy, dz = directions[r, 0], directions[r, 1], directions[r, 2]
        lo, best = tmin[r], best_t[r]
        sub_best, a_best, b_best = -1, 0.0, 0.0
        t_cur = lo
        seen = 0
        count = 0
        # the sub-patch the ray leaves, if it is proved to lie wholly behind the ray: not
        # searched (it would find nothing; for a shadow ray leaving a convex stretch of
        # surface at a low angle, its search is the deep one)
        skip = start_sub[r]
        if skip >= 0 and not pc.clear_ahead(pg, skip, start_ab[r, 0], start_ab[r, 1], ox, oy,
                                            oz, dx, dy, dz, scratch.basis, out):
            skip = -1
        # the boxes holding the start point: the walk below meets only entry faces of the
        # others, and these boxes' exit faces may lie beyond the best hit
        px, py, pz = ox + lo * dx, oy + lo * dy, oz + lo * dz
        g0, g1 = cell_range(grid_keys, grid, px, py, pz)
        last, last_exit = -1, lo  # the start box the ray leaves last, and where
        for q in range(g0, g1):
            sub = grid_boxes[q]
            if not box_holds(frames[sub], px, py, pz, offset):
                continue
            visited[seen % _VISITED] = sub
            seen += 1
            t_in, t_out = box_interval(frames[sub], ox, oy, oz, dx, dy, dz, offset)
            if t_out > last_exit:
                last, last_exit = sub, t_out
            if sub == skip:
                continue
            t, a, b, und, nb = pc.hit_subpatch(pg, sub, ox, oy, oz, dx, dy, dz, lo, best, tol,
                                               band, any_hit, scratch, cells, out)
            undecided[r] += und
            if t < best:
                best, sub_best, a_best, b_best = t, sub, a, b
                in_band[r] = nb
                if any_hit:
                    break
        if last >= 0 and not (any_hit and sub_best >= 0):
            # the ray from its start to last_exit lies in that box (grown by the offset; it
            # is convex), so every box it is in on the way overlaps it, is its neighbour, and
            # is searched here; Embree then starts past last_exit, instead of being re-cast
            # once per start box to meet their exit faces
            for q in range(nbr_start[last], nbr_start[last + 1]):
                sub = nbr[q]
                t_in, t_out = box_interval(frames[sub], ox, oy, oz, dx, dy, dz, 0.0)
                if not (t_in <= t_out and t_in <= last_exit + 2.0 * offset
                        and t_out >= lo - offset):
                    continue
                known = False
                for k in range(min(seen, _VISITED)):
                    if visited[k] == sub:
                        known = True
                        break
                if known:
                    continue
                visited[seen % _VISITED] = sub
                seen += 1
                if sub == skip:
                    continue
                t, a, b, und, nb = pc.hit_subpatch(pg, sub, ox, oy, oz, dx, dy, dz, lo, best,
                                                   tol, band, any_hit, scratch, cells, out)
                undecided[r] += und
                if t < best:
                    best, sub_best, a_best, b_best = t, sub, a, b
                    in_band[r] = nb
                    if any_hit:
                        break
            t_cur = max(lo, last_exit + offset)
        if _misses_bounds(frame, ox, oy, oz, dx, dy, dz, t_cur, min(best, tmax[r])):
            t_cur = np.inf  # (most camera rays that miss the surfaces)
        while not (any_hit and sub_best >= 0) and t_cur < min(best, tmax[r]):
            rh[0] = (ox + t_cur * dx - cx) / scale
            rh[1] = (oy + t_cur * dy - cy) / scale
            rh[2] = (oz + t_cur * dz - cz) / scale
            rh[3] = 0.0
            rh[4], rh[5], rh[6], rh[7] = dx, dy, dz, 0.0
            far = (min(best, tmax[r]) - t_cur) / scale
            rh[embree.W_TFAR] = far if far < 3.0e38 else 3.0e38
            words[embree.W_MASK] = embree.INVALID_ID
            words[embree.W_ID] = 0
            words[embree.W_FLAGS] = 0
            words[embree.W_GEOM] = embree.INVALID_ID
            words[embree.W_INST] = embree.INVALID_ID
            embree.intersect1(intersect, scene, address)
            if words[embree.W_GEOM] == embree.INVALID_ID:
                break
            th = t_cur + np.float64(rh[embree.W_TFAR]) * scale
            box = np.int64(words[embree.W_PRIM]) // TRIANGLES_PER_BOX
            count += 1
            for q in range(nbr_start[box] - 1, nbr_start[box + 1]):
                sub = box
                if q >= nbr_start[box]:
                    sub = nbr[q]
                    t_in, t_out = box_interval(frames[sub], ox, oy, oz, dx, dy, dz, 0.0)
                    # a box is lost if the ray is in it somewhere in (th, th + offset], the
                    # stretch the re-cast skips: its entry may hide there, and its exit lie
                    # beyond the best hit so far, where the re-cast no longer looks. One offset
                    # either side covers float32 rounding.
                    if not (t_in <= t_out and t_in <= th + 2.0 * offset
                            and t_out >= th - offset):
                        continue
                # a sub-patch searched once needs no second search: its nearest crossing in
                # (tmin, best) was found, and best only shrinks
                known = False
                for k in range(min(seen, _VISITED)):
                    if visited[k] == sub:
                        known = True
                        break
                if known:
                    continue
                visited[seen % _VISITED] = sub
                seen += 1
                if sub == skip:
                    continue
                t, a, b, und, nb = pc.hit_subpatch(pg, sub, ox, oy, oz, dx, dy, dz, lo, best,
                                                   tol, band, any_hit, scratch, cells, out)
                undecided[r] += und
                if t < best:
                    best, sub_best, a_best, b_best = t, sub, a, b
                    in_band[r] = nb
                    if any_hit:
                        break
            if any_hit and sub_best >= 0:
                break
            t_cur = th + offset
            if not t_cur < min(best, tmax[r]):
                break
        steps[r] = count
        if sub_best >= 0:
            best_t[r], best_sub[r], best_a[r], best_b[r] = best, sub_best, a_best, b_best
        done[r] = 2
    keep_alive(owner)
    keep_alive(cell_owner)
    keep_alive(buffer)
