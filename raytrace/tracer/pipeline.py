"""The render loop: SceneArrays -> channel buffers, in blocks of rows with a progress bar."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from .. import config
from ..arrays import SceneArrays
from ..errors import RaytraceError
from ..jit import CompileWatch
from ..layout import C_FAR, C_NEAR
from . import kernels
from .channels import CHANNELS
from .exact import ExactWork
from .progress import progress_bar
from .records import new_trace_scratch
from .threads import bands, run_bands


class RenderResult(dict):
    """``{channel name: (height, width) float32 array}`` plus timings in seconds."""

    compile_seconds: float = 0.0
    legend: dict | None = None  # curvature colour scales of analysis views, if any
    exact: ExactWork | None = None  # what re-solving doubtful rays took (None: no such ray)
    render_seconds: float = 0.0
    threads: int = 1

    @property
    def rgb(self) -> np.ndarray:
        return np.stack([self["R"], self["G"], self["B"]], axis=-1)


#: A block of rows holds at most this many primary rays (about 1 s on 2 cores for a quartic),
#: unless one row has more: the kernels cannot be interrupted inside a block.
_MAX_RAYS_PER_BLOCK = 1 << 21


def set_threads(threads: int | None) -> int:
    """Use ``threads`` Numba threads (None: all cores); returns the count in use."""
    limit = numba.config.NUMBA_NUM_THREADS
    if threads is None:
        threads = limit
    if not 1 <= threads <= limit:
        raise RaytraceError(f"--threads must be between 1 and {limit} on this machine, "
                            f"not {threads}")
    numba.set_num_threads(threads)
    return threads


@dataclass
class FusedBuffers:
    """The fused kernel's output planes for image rows first .. first + rows - 1, each channel
    contiguous (a band of rows of a big image holds only its own rows)."""

    rgba: np.ndarray  # (4, rows, width)
    zbuf: np.ndarray  # (rows, width)
    nbuf: np.ndarray  # (3, rows, width)
    pbuf: np.ndarray  # (3, rows, width)
    sid: np.ndarray
    roots: np.ndarray
    doubt: np.ndarray  # 1 where a ray was not decidable in double precision
    first: int = 0  # the image row of the planes' row 0

    @classmethod
    def zeros(cls, rows: int, width: int, first: int = 0) -> FusedBuffers:
        """The 14 planes as views of one allocation: large enough for numpy to ask the
        kernel for huge pages, so the kernel's first writes fault on a few 2 MiB pages, not
        thousands of 4 KiB ones (torus at 640x480: 3,200-3,700 page faults a render, 90-400
        after; a render whose planes happened to reuse freed memory, 1 fault, took 4% less
        CPU than its neighbours)."""
        slab = np.zeros((14, rows, width), dtype=np.float32)
        return cls(slab[0:4], slab[4], slab[5:8], slab[8:11], slab[11], slab[12], slab[13],
                   first)

    def kernel_args(self) -> tuple:
        """The buffers in the order ``kernels.render_rows`` takes them."""
        return (self.rgba, self.zbuf, self.nbuf, self.pbuf, self.sid, self.roots, self.doubt)

    def channels(self) -> dict[str, np.ndarray]:
        """``{channel: its plane}``, in CHANNELS order, contiguous."""
        planes = [*self.rgba, self.zbuf, *self.nbuf, *self.pbuf, self.sid, self.roots,
                  self.doubt]
        return {name: np.ascontiguousarray(plane) for name, plane in zip(CHANNELS, planes)}


def rows_per_block(arrays: SceneArrays) -> int:
    """Rows per call (band) of the fused kernel: a band cannot be interrupted, so fewer rows
    when each has very many rays."""
    rays = arrays.width * arrays.samples
    return max(1, min(config.ROWS_PER_BLOCK, _MAX_RAYS_PER_BLOCK // rays))


def render_arrays(arrays: SceneArrays, threads: int | None = None,
                  progress: bool = False) -> RenderResult:
    """Render every pixel of ``arrays``; the result does not depend on ``threads``."""
    used = set_threads(threads)
    if arrays.patches is not None or arrays.curves:  # (curves: drawn by the wavefront)
        return _render_with_patches(arrays, used, progress)
    w, h, samples = arrays.width, arrays.height, arrays.samples
    out = FusedBuffers.zeros(h, w)
    geo = kernels.scene_record(arrays)
    args = (0, w, h, samples, arrays.camera, arrays.background, geo, arrays.shadow_offset,
            *out.kernel_args())

    with CompileWatch(progress) as watch:  # (real compiles, wherever they happen)
        start = time.perf_counter()
        kernels.render_rows(0, 0, *args)  # compiles (or loads from cache) without rendering
        warm = time.perf_counter() - start
        compiled_in_warm = watch.seconds
        with progress_bar(h, progress) as advance:
            run_bands(lambda row0, nrows: kernels.render_rows(row0, nrows, *args),
                      bands(h, rows_per_block(arrays)), used, advance)
        exact_load = 0.0
        doubtful = np.nonzero(out.doubt > 0.0)  # (a bool mask: 5x faster than on floats)
        work = ExactWork() if doubtful[0].size else None
        if doubtful[0].size:
            before = watch.seconds
            exact_load = _compile_exact_path(arrays, geo) - (watch.seconds - before)
        scratch = new_trace_scratch() if doubtful[0].size else None
        for j, i in zip(*doubtful):
            render_pixel_exactly(arrays, geo, int(i), int(j), out, work, scratch)
        done = time.perf_counter()
    compile_seconds = warm + exact_load + (watch.seconds - compiled_in_warm)

    result = RenderResult()
    result.update(out.channels())
    result.compile_seconds = compile_seconds  # (and cache loads)
    result.render_seconds = max(done - start - compile_seconds, 0.0)
    result.threads = used
    result.exact = work
    return result


def _compile_exact_path(arrays: SceneArrays, geo) -> float:
    """Compile (or load) the kernels the exact re-render calls from Python, on a ray that
    misses everything; returns the seconds it took (reported as compile time, not render)."""
    start = time.perf_counter()
    scratch = new_trace_scratch()
    cam = arrays.camera
    kernels.camera_ray(cam, arrays.width, arrays.height, 0.5, 0.5)
    if arrays.poly_start.size > 1:
        kernels.shade(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0, geo, 0.0, 0.0, scratch)
    return time.perf_counter() - start


def render_pixel_exactly(arrays: SceneArrays, geo, i: int, j: int, out: FusedBuffers,
                         work: ExactWork | None = None, scratch=None) -> None:
    """Pixel (i, j) of the image again (row j - out.first of ``out``), every ray's hit re-solved
    exactly (tracer/exact.py): the pixels the kernel marked as not decidable in double
    precision. Shading is the kernel's own;
    ``work`` counts what the exact path did; ``scratch`` (records.new_trace_scratch) may be
    shared by the pixels of one render (0.2 ms each to make)."""
    from .exact import closest_hit_exact

    cam, w, h, samples = arrays.camera, arrays.width, arrays.height, arrays.samples
    near, far = cam[C_NEAR], cam[C_FAR]
    if scratch is None:
        scratch = new_trace_scratch()

    def trace(sx: float, sy: float):
        ray = kernels.camera_ray(cam, w, h, sx, sy)
        t, poly = closest_hit_exact(arrays, ray[:3], ray[3:], near, far, work)
        if poly < 0:
            return ray, t, poly, tuple(arrays.background) + (0.0, 0.0, 0.0)
        return ray, t, poly, kernels.shade(*ray, t, poly, geo, arrays.shadow_offset, far,
                                           scratch)

    rgba, zbuf, nbuf, pbuf, sid = out.rgba, out.zbuf, out.nbuf, out.pbuf, out.sid
    ray, t, poly, shaded = trace(i + 0.5, j + 0.5)
    hit = poly >= 0
    row = j - out.first
    zbuf[row, i] = t if hit else np.inf
    nbuf[:, row, i] = shaded[3:] if hit else 0.0
    pbuf[:, row, i] = [ray[a] + t * ray[a + 3] for a in range(3)] if hit else 0.0
    sid[row, i] = arrays.poly_surface[poly] if hit else -1
    if samples == 1:
        rgba[:, row, i] = list(shaded[:3]) + [1.0 if hit else 0.0]
        return
    total, hits = np.zeros(3), 0
    for k in range(samples):
        fu, fv = kernels.sample_offset(i, j, k, samples)
        _, _, poly, shaded = trace(i + fu, j + fv)
        total += shaded[:3]
        hits += poly >= 0
    rgba[:, row, i] = list(total / samples) + [hits / samples]


def _render_with_patches(arrays: SceneArrays, used: int, progress: bool) -> RenderResult:
    from .wavefront import render_wavefront

    planes, compile_s, render_s, legend = render_wavefront(arrays, progress=progress,
                                                           threads=used)
    result = RenderResult()
    for name, plane in planes.items():
        result[name] = np.ascontiguousarray(plane)
    result.compile_seconds = compile_s
    result.render_seconds = render_s
    result.threads = used
    result.legend = legend
    return result
