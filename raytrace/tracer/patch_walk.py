"""Ray queries against patches: Embree finds hull boxes in order of distance, Numba solves.

Embree returns only the nearest hull hit, so each ray is re-cast from just past its last hull
hit (a fixed offset in the normalized frame, below the boxes' padding, so no box is skipped)
with tfar cut to the best surface hit found so far: the walk ends for a ray as soon as no hull
box starts before its best hit. Rays are split between two threads; embreex and the nogil Numba
kernels both release the GIL, so both cores work.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .. import config
from ..patches.hull import TRIANGLES_PER_BOX
from . import patch_kernels as pk


@dataclass
class PatchHits:
    t: np.ndarray  # float64 (n,), inf on a miss
    sub: np.ndarray  # int64 (n,), sub-patch index, -1 on a miss
    a: np.ndarray  # sub-patch parameters of the hit
    b: np.ndarray
    undecided: np.ndarray  # int64 (n,), fallback cells left undecided (diagnostic)
    hull_steps: np.ndarray  # int64 (n,), hull boxes visited


class PatchTracer:
    """Closest-hit and any-hit queries of rays against every patch of a scene."""

    def __init__(self, patches, threads: int | None = None) -> None:
        from embreex import mesh_construction, rtcore_scene

        self.patches = patches
        self.pgeo = pk.patch_tuple(patches)
        self.centre = patches.hull_centre
        self.scale = patches.hull_scale
        self.scene = rtcore_scene.EmbreeScene(robust=True)  # watertight: no leaks at box edges
        mesh_construction.TriangleMesh(self.scene, patches.hull_vertices,
                                       patches.hull_triangles)
        self.threads = threads or min(2, os.cpu_count() or 1)
        self.tol = config.PATCH_NEWTON_TOLERANCE * patches.scene_scale

    def _walk(self, origins, directions, tmin, tmax, any_hit, sel, out):
        best_t, best_sub, best_a, best_b, undecided, steps = out
        o32 = np.empty((sel.size, 3), dtype=np.float32)
        d32 = directions[sel].astype(np.float32)
        t_cur = tmin[sel].copy()  # world t from which the next hull box is searched
        active = np.arange(sel.size)
        offset = config.PATCH_RECAST_OFFSET * self.scale
        while active.size:
            rays = sel[active]
            o32 = ((origins[rays] + t_cur[active, None] * directions[rays] - self.centre)
                   / self.scale).astype(np.float32)
            far = (np.minimum(best_t[rays], tmax[rays]) - t_cur[active]) / self.scale
            far = np.where(np.isfinite(far), far, 3.0e38).astype(np.float32)
            res = self.scene.run(o32, np.ascontiguousarray(d32[active]), dists=far, output=1)
            hit = res["geomID"] >= 0
            active = active[hit]
            if not active.size:
                break
            rays = sel[active]
            t_hull = t_cur[active] + res["tfar"][hit].astype(np.float64) * self.scale
            box = (res["primID"][hit] // TRIANGLES_PER_BOX).astype(np.int64)
            steps[rays] += 1
            pk.hull_hits(rays, origins, directions, t_hull, box, tmin, best_t, best_sub,
                         best_a, best_b, undecided, self.tol, offset, self.pgeo, any_hit)
            t_cur[active] = t_hull + offset
            keep = t_cur[active] < np.minimum(best_t[rays], tmax[rays])
            if any_hit:
                keep &= best_sub[rays] < 0
            active = active[keep]

    def query(self, origins: np.ndarray, directions: np.ndarray, tmin: np.ndarray,
              tmax: np.ndarray, any_hit: bool = False) -> PatchHits:
        """Nearest hit in (tmin, tmax) of each ray (unit directions); ``any_hit`` stops at
        the first hit found (shadow rays)."""
        n = origins.shape[0]
        origins = np.ascontiguousarray(origins, dtype=np.float64)
        directions = np.ascontiguousarray(directions, dtype=np.float64)
        tmin = np.ascontiguousarray(tmin, dtype=np.float64)
        tmax = np.ascontiguousarray(tmax, dtype=np.float64)
        best_t = tmax.copy()
        out = (best_t, np.full(n, -1, dtype=np.int64), np.zeros(n), np.zeros(n),
               np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
        # rays interleaved between threads (neighbouring pixels cost alike)
        parts = [np.arange(k, n, self.threads, dtype=np.int64) for k in range(self.threads)]
        if self.threads == 1 or n < 256:
            self._walk(origins, directions, tmin, tmax, any_hit, np.arange(n), out)
        else:
            with ThreadPoolExecutor(self.threads) as pool:
                jobs = [pool.submit(self._walk, origins, directions, tmin, tmax, any_hit, p,
                                    out) for p in parts]
                for job in jobs:
                    job.result()
        best_t, best_sub = out[0], out[1]
        best_t = np.where(best_sub >= 0, best_t, np.inf)
        return PatchHits(best_t, best_sub, out[2], out[3], out[4], out[5])

    def details(self, hits: PatchHits):
        """(normal (n, 3), uv (n, 2), patch id (n,), curvature (n, 2)) of the hits."""
        n = hits.t.shape[0]
        normal = np.zeros((n, 3))
        uv = np.zeros((n, 2))
        patch = np.full(n, -1, dtype=np.int64)
        curvature = np.zeros((n, 2))
        rays = np.flatnonzero(hits.sub >= 0).astype(np.int64)
        pk.hit_details(rays, hits.sub, hits.a, hits.b, self.pgeo, normal, uv, patch, curvature)
        return normal, uv, patch, curvature
