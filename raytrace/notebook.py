"""Renders that show themselves in Jupyter: the sRGB preview, its size and timings, and any
channel (AOV) through a colour map.

``raytrace.render`` returns a :class:`RenderImage` (a dict of channels, as before) whose
``_repr_png_``/``_repr_html_`` Jupyter calls; ``image.show("N")`` displays the normals and
``image.show("id.surface")`` the surface ids in categorical colours; ``raytrace.show(scene)``
renders and displays in one call. IPython is needed only to display (``raytrace[notebook]``).
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Callable

import numpy as np

from .errors import RaytraceError
from .io.png import png_bytes, srgb8
from .tracer.pipeline import RenderResult

#: Viridis at nine stops (sRGB bytes), linearly interpolated between them.
_VIRIDIS = np.array([[68, 1, 84], [71, 45, 123], [59, 82, 139], [44, 114, 142],
                     [33, 145, 140], [40, 174, 128], [94, 201, 98], [173, 220, 48],
                     [253, 231, 37]], dtype=np.float64)
_MISS = np.array([40, 40, 40], dtype=np.uint8)  # pixels where no surface is hit
COLORMAPS = ("viridis", "gray", "diverging", "categorical")


class Picture:
    """An 8-bit sRGB picture with a caption; displays itself in Jupyter."""

    def __init__(self, pixels: np.ndarray, caption: str) -> None:
        self.pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
        self.caption = caption

    @property
    def png(self) -> bytes:
        """The picture as PNG file bytes."""
        return png_bytes(self.pixels)

    def save(self, path: str | os.PathLike) -> None:
        """Write the PNG to ``path`` (atomically)."""
        from .io.paths import atomic_target, check_output_path
        path = os.fspath(path)
        check_output_path(path, (".png",), "picture")
        with atomic_target(path) as tmp, open(tmp, "wb") as out:
            out.write(self.png)

    def __repr__(self) -> str:
        return f"<Picture {self.pixels.shape[1]}x{self.pixels.shape[0]}: {self.caption}>"

    def _repr_png_(self) -> bytes:
        return self.png

    def _repr_html_(self) -> str:
        data = base64.b64encode(self.png).decode("ascii")
        h, w = self.pixels.shape[:2]
        return (f'<figure style="margin:0"><img src="data:image/png;base64,{data}" '
                f'width="{w}" height="{h}" alt="render"><figcaption style="font-size:small">'
                f"{html.escape(self.caption)}</figcaption></figure>")


class RenderImage(RenderResult):
    """A render: ``{channel: (height, width) float32}``, its timings, and displays."""

    samples: int = 1

    @classmethod
    def wrap(cls, result: RenderResult, samples: int = 1) -> RenderImage:
        """The same channels and attributes as ``result``, as a RenderImage."""
        image = cls(result)
        image.__dict__.update(result.__dict__)  # timings, legend, threads, and any added later
        image.samples = samples
        return image

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        h, w = self["R"].shape
        return w, h

    def diagnostics(self) -> dict[str, int]:
        """Counts a person should see: pixels re-solved exactly, centre rays with undecided
        patch cells, patch hits decided in the band."""
        out = {"resolved": int(np.count_nonzero(self["diag.resolved"] > 0))}
        if "diag.undecided" in self:
            out["undecided"] = int(np.count_nonzero(self["diag.undecided"] > 0))
        if "diag.band" in self:
            out["band"] = int(np.count_nonzero(self["diag.band"] > 0))
        return out

    def describe(self) -> str:
        """One line: size, samples, timings and diagnostics."""
        w, h = self.size
        diag = ", ".join(f"{k} {v}" for k, v in self.diagnostics().items())
        return (f"{w}x{h}, {self.samples} sample(s)/pixel, render {self.render_seconds:.2f} s, "
                f"compile/load {self.compile_seconds:.2f} s, {self.threads} thread(s); {diag}")

    def view(self, channel: str | None = None,
             cmap: str | Callable[[np.ndarray], np.ndarray] | None = None) -> Picture:
        """The sRGB preview (no ``channel``), or a channel through a colour map.

        ``channel`` is a channel name (``"Z"``, ``"id.surface"``, ``"curv.K"``) or a group of
        three (``"N"``, ``"P"``: mapped to RGB). ``cmap``: one of :data:`COLORMAPS` or a
        callable taking values in [0, 1] and returning (..., 3 or 4) floats in [0, 1] (a
        matplotlib colormap works). Defaults: categorical for ids, diverging for curvatures,
        viridis otherwise. Pixels no surface covers are dark grey.
        """
        if channel is None:
            return Picture(srgb8(self.rgb), f"RGB preview (sRGB), {self.describe()}")
        pixels, note = colorize(self, channel, cmap)
        return Picture(pixels, f"{channel}: {note}; {self.describe()}")

    def show(self, channel: str | None = None,
             cmap: str | Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Display :meth:`view` in Jupyter (IPython's ``display``)."""
        display(self.view(channel, cmap))

    def __repr__(self) -> str:  # (a dict's repr prints every array: pages of numbers)
        return f"<RenderImage {self.describe()}; channels {' '.join(self)}>"

    def _repr_png_(self) -> bytes:
        return self.view().png

    def _repr_html_(self) -> str:
        return self.view()._repr_html_()


def display(obj: object) -> None:
    """IPython's display, or a message saying what to install."""
    try:
        from IPython.display import display as ipython_display
    except ImportError:
        raise RaytraceError("showing a render needs IPython: pip install 'raytrace[notebook]' "
                            "(or use .view(...).save('x.png'))") from None
    ipython_display(obj)


def colorize(image: dict[str, np.ndarray], channel: str,
             cmap: str | Callable[[np.ndarray], np.ndarray] | None = None
             ) -> tuple[np.ndarray, str]:
    """8-bit RGB of ``channel`` of ``image`` and a note on the mapping."""
    group = [f"{channel}.{axis}" for axis in ("X", "Y", "Z")]
    if channel not in image and not all(c in image for c in group):
        raise RaytraceError(f"no channel {channel!r}; the render has {', '.join(image)}")
    miss = image["id.surface"] < 0 if "id.surface" in image else None
    if channel not in image:  # a vector: normals as 0.5 + 0.5 n, others per axis
        v = np.stack([image[c] for c in group], axis=-1).astype(np.float64)
        if channel == "N":
            rgb, note = 0.5 + 0.5 * v, "RGB = 0.5 + 0.5 (x, y, z)"
        else:
            rgb, lo, hi = _normalize(v, miss, per_axis=True)
            note = "RGB = each axis from its min to its max"
        pixels = np.round(255 * np.clip(np.nan_to_num(rgb), 0, 1)).astype(np.uint8)
    else:
        values = image[channel].astype(np.float64)
        name = cmap if isinstance(cmap, str) or cmap is None else "custom"
        if name is None:
            name = ("categorical" if channel.startswith("id.") else
                    "diverging" if channel.startswith("curv.") else "viridis")
        if name == "categorical":
            pixels = categorical(values)
            note = "categorical colours, one per value (-1: dark grey)"
            miss = values < 0
        else:
            if name == "diverging":
                finite = values[np.isfinite(values) & (True if miss is None else ~miss)]
                scale = float(np.max(np.abs(finite))) if finite.size else 1.0
                scale = scale or 1.0
                t = 0.5 + 0.5 * values / scale
                note = f"blue -{scale:.4g} .. white 0 .. red +{scale:.4g}"
            else:
                t, lo, hi = _normalize(values, miss)
                note = f"{name} from {lo:.4g} to {hi:.4g}"
            t = np.clip(np.nan_to_num(t, nan=0.0, posinf=1.0, neginf=0.0), 0, 1)
            pixels = _apply(cmap if callable(cmap) else name, t)
    if miss is not None:
        pixels[miss] = _MISS
    return pixels, note


def _normalize(values: np.ndarray, miss: np.ndarray | None, per_axis: bool = False):
    keep = np.isfinite(values)
    if miss is not None:
        keep &= ~(miss[..., None] if values.ndim == 3 else miss)
    if per_axis:
        parts = [values[..., k][keep[..., k]] for k in range(3)]
        lo = np.array([p.min() if p.size else 0.0 for p in parts])
        hi = np.array([p.max() if p.size else 1.0 for p in parts])
    else:
        flat = values[keep]
        lo = float(flat.min()) if flat.size else 0.0
        hi = float(flat.max()) if flat.size else 1.0
    span = np.where(np.asarray(hi - lo) > 0, hi - lo, 1.0)
    return (values - lo) / span, lo, hi


def _apply(cmap, t: np.ndarray) -> np.ndarray:
    if callable(cmap):
        rgb = np.asarray(cmap(t), dtype=np.float64)[..., :3]
        return np.round(255 * np.clip(rgb, 0, 1)).astype(np.uint8)
    if cmap == "gray":
        g = np.round(255 * t).astype(np.uint8)
        return np.repeat(g[..., None], 3, axis=-1)
    if cmap == "viridis":
        x = t * (len(_VIRIDIS) - 1)
        k = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
        f = (x - k)[..., None]
        return np.round(_VIRIDIS[k] * (1 - f) + _VIRIDIS[k + 1] * f).astype(np.uint8)
    if cmap == "diverging":  # blue (0) - white (0.5) - red (1)
        s = 2 * t - 1
        r = np.where(s < 0, 1 + s, 1.0)
        b = np.where(s > 0, 1 - s, 1.0)
        g = 1 - np.abs(s)
        return np.round(255 * np.stack([r, g, b], -1)).astype(np.uint8)
    raise RaytraceError(f"unknown colour map {cmap!r}; use one of {', '.join(COLORMAPS)} or a "
                        "callable")


def categorical(values: np.ndarray) -> np.ndarray:
    """Distinct colours for whole numbers (hues a golden angle apart); negatives dark grey."""
    k = np.nan_to_num(values, nan=-1).astype(np.int64)
    hue = (np.maximum(k, 0) * 0.618033988749895 + 0.1) % 1.0
    rgb = _hsv(hue, 0.65, 0.95)
    out = np.round(255 * rgb).astype(np.uint8)
    out[k < 0] = _MISS
    return out


def _hsv(h: np.ndarray, s: float, v: float) -> np.ndarray:
    i = np.floor(h * 6).astype(np.int64) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    out = np.zeros(h.shape + (3,))
    for n, (r, g, b) in enumerate(table):
        sel = i == n
        out[sel] = np.stack([np.broadcast_to(c, h.shape)[sel] for c in (r, g, b)], -1)
    return out


def show(scene, width: int | None = None, height: int | None = None,
         samples: int | None = None, channel: str | None = None,
         cmap: str | Callable[[np.ndarray], np.ndarray] | None = None, *,
         threads: int | None = None) -> None:
    """Render ``scene`` (a path or a Scene) and display it (or ``channel``) in Jupyter."""
    from . import api
    api.render(scene, width, height, samples, threads=threads).show(channel, cmap)
