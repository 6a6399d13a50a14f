"""Render a band of rows of an image: the unit of work of distributed renders.

Every pixel is a pure function of the scene and its coordinates (tracer/pipeline.py), so bands
rendered anywhere and stacked are the same bytes as the whole image rendered at once
(tests/test_distributed.py). Scenes with patches are rendered by the wavefront tracer, which
renders whole images only: :func:`splittable` says whether a scene can be split.
"""

from __future__ import annotations

import numpy as np

from .arrays import SceneArrays
from .errors import RaytraceError
from .tracer import kernels
from .tracer.channels import CHANNELS
from .tracer.pipeline import RenderResult, render_arrays, set_threads


def splittable(arrays: SceneArrays) -> bool:
    """Whether ``arrays`` can be rendered in bands of rows (no patch surfaces)."""
    return arrays.patches is None


def render_band(arrays: SceneArrays, row0: int, nrows: int,
                threads: int | None = None) -> dict[str, np.ndarray]:
    """Rows ``row0 .. row0 + nrows - 1`` of every channel: ``{name: (nrows, width) float32}``,
    equal to those rows of :func:`raytrace.api.render` of the same arrays."""
    w, h, samples = arrays.width, arrays.height, arrays.samples
    if not (0 <= row0 and nrows >= 1 and row0 + nrows <= h):
        raise RaytraceError(f"rows {row0} .. {row0 + nrows - 1} are outside the image of "
                            f"{h} rows")
    if not splittable(arrays):
        whole = render_arrays(arrays, threads=threads)
        return {name: np.ascontiguousarray(plane[row0:row0 + nrows])
                for name, plane in whole.items()}
    set_threads(threads)
    from .tracer.pipeline import _MAX_RAYS_PER_BLOCK, _render_pixel_exactly

    # buffers of the image's rows up to the band's last (the kernel indexes rows absolutely);
    # np.zeros maps untouched pages lazily, so the rows above the band cost no memory
    rows = row0 + nrows
    rgba = np.zeros((4, rows, w), dtype=np.float32)
    zbuf = np.zeros((rows, w), dtype=np.float32)
    nbuf = np.zeros((3, rows, w), dtype=np.float32)
    pbuf = np.zeros((3, rows, w), dtype=np.float32)
    sid = np.zeros((rows, w), dtype=np.float32)
    roots = np.zeros((rows, w), dtype=np.float32)
    doubt = np.zeros((rows, w), dtype=np.float32)
    geo = kernels.scene_record(arrays)
    args = (w, h, samples, arrays.camera, arrays.background, geo, arrays.shadow_offset,
            rgba, zbuf, nbuf, pbuf, sid, roots, doubt)
    block = max(1, _MAX_RAYS_PER_BLOCK // (w * samples))
    for start in range(row0, rows, block):
        kernels.render_rows(start, min(block, rows - start), *args)
    for j, i in zip(*np.nonzero(doubt[row0:] > 0.0)):
        _render_pixel_exactly(arrays, geo, int(i), int(j) + row0, rgba, zbuf, nbuf, pbuf, sid)
    planes = [rgba[0], rgba[1], rgba[2], rgba[3], zbuf, nbuf[0], nbuf[1], nbuf[2], pbuf[0],
              pbuf[1], pbuf[2], sid, roots, doubt]
    return {name: np.ascontiguousarray(plane[row0:]) for name, plane in zip(CHANNELS, planes)}


def assemble(bands: list[tuple[int, dict[str, np.ndarray]]], height: int) -> RenderResult:
    """Stack ``(row0, band)`` pairs covering rows 0 .. height - 1 into one RenderResult."""
    bands = sorted(bands, key=lambda b: b[0])
    expected = 0
    for row0, band in bands:
        if row0 != expected:
            raise RaytraceError(f"bands do not cover the image: row {expected} is missing")
        expected += next(iter(band.values())).shape[0]
    if expected != height:
        raise RaytraceError(f"bands cover {expected} rows, not {height}")
    result = RenderResult()
    for name in bands[0][1]:
        result[name] = np.ascontiguousarray(np.concatenate([b[name] for _, b in bands]))
    return result
