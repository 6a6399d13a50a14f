"""Image comparison with idiff's pass rule, computed in numpy on pixels read by OpenImageIO.

The rule is ``ImageBufAlgo.compare``'s, with two differences that keep garbage from passing:
a NaN against anything but NaN, and an infinity against anything but the same infinity, is an
infinite difference (OIIO's compare skips NaN, so an all-NaN image "matched" any image); and a
file that cannot be read completely (truncated, corrupt) is an error, never a comparison.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from .. import config
from ..errors import OutputError
from .paths import check_output_path, same_file


@dataclass(frozen=True)
class CompareReport:
    passed: bool
    reason: str
    max_error: float
    max_pixel: tuple[int, int]
    mean_error: float
    failed_pixels: int
    pixels: int
    note: str = ""

    def summary(self) -> str:
        percent = 100.0 * self.failed_pixels / max(self.pixels, 1)
        return (f"{'PASS' if self.passed else 'FAIL'}: {self.reason}; max error "
                f"{self.max_error:.6g} at pixel {self.max_pixel}, mean error "
                f"{self.mean_error:.6g}, {self.failed_pixels} pixels ({percent:.3f}%) over "
                f"the fail threshold" + (f"; {self.note}" if self.note else ""))


def _read(path: str) -> tuple[list[str], np.ndarray, tuple[int, int]]:
    """Channel names, float pixels (h, w, c) of the whole image and the data window's origin,
    or OutputError."""
    if os.path.exists(path) and not os.path.isfile(path):
        raise OutputError("is not a regular file", path)  # a FIFO would block the reader
    try:
        return _read_buffer(path)
    except UnicodeDecodeError:  # corrupt header text or error message, not UTF-8
        raise OutputError("cannot read image: its header is corrupt", path) from None


def _read_buffer(path: str) -> tuple[list[str], np.ndarray, tuple[int, int]]:
    buf = oiio.ImageBuf(path)
    if buf.has_error or not buf.spec().nchannels:
        raise OutputError(f"cannot read image: {_reason(buf.geterror()) or 'no such file'}",
                          path)
    spec = buf.spec()
    values = spec.width * spec.height * spec.nchannels  # (a header can claim any size)
    if values > config.COMPARE_MAX_VALUES:
        raise OutputError(f"is {spec.width}x{spec.height} with {spec.nchannels} channels, more "
                          f"than compare reads (at most {config.COMPARE_MAX_VALUES} values: "
                          "about 8 GiB of buffers)", path)
    pixels = buf.get_pixels(oiio.FLOAT)
    if buf.has_error or pixels is None:  # a truncated file reads as zeros plus this error
        raise OutputError(f"cannot read image: {_reason(buf.geterror()) or 'unreadable'} "
                          f"(truncated or corrupt)", path)
    spec = buf.spec()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width,
                                                          spec.nchannels)
    return list(spec.channelnames), pixels, (spec.x, spec.y)


def _reason(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else ""


def _select(path: str, names: list[str], pixels: np.ndarray,
            wanted: list[str]) -> np.ndarray:
    missing = [c for c in wanted if c not in names]
    if missing:
        raise OutputError(f"has no channel {missing[0]!r} (it has {', '.join(names)})", path)
    return pixels[..., [names.index(c) for c in wanted]]


def pixel_errors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| per channel, where equal values (infinities too) and NaN against NaN are 0 and
    a NaN or infinity against anything else is inf."""
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.abs(a.astype(np.float64) - b.astype(np.float64))
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    d[same] = 0.0
    d[np.isnan(d)] = math.inf  # a NaN against a number (inf - inf of one sign is 'same')
    return d


def compare_images(a: str, b: str, fail: float = 0.004, failpercent: float = 2.0,
                   hardfail: float = math.inf, warn: float | None = None,
                   diff: str | None = None,
                   channels: tuple[str, ...] | None = None) -> CompareReport:
    """Compare images ``a`` and ``b`` the way OIIO's idiff does.

    A pixel fails when any channel differs by more than ``fail``; the images fail when more
    than ``failpercent`` % of pixels fail or any pixel differs by more than ``hardfail``.
    ``channels`` None compares the channels both images have (the report names any only one
    has; none in common is an error). ``diff`` receives |a - b| for a person to look at; it
    must not be either input. Unreadable input raises :class:`OutputError`.
    """
    del warn  # (idiff's warning level changes no verdict)
    if diff is not None:
        check_output_path(diff, (".exr",), "difference image")
        for src in (a, b):
            if same_file(diff, src):
                raise OutputError(f"is also an input image; write the difference elsewhere, "
                                  f"e.g. {os.path.splitext(diff)[0]}.diff.exr", diff)
    names_a, pa, origin_a = _read(a)
    names_b, pb, origin_b = _read(b)
    note = ""
    if channels:
        wanted = list(channels)
    else:
        wanted = [c for c in names_a if c in names_b]
        if not wanted:
            raise OutputError(f"has no channel in common with {b} ({', '.join(names_a)} vs "
                              f"{', '.join(names_b)})", a)
        only = [f"{c} only in A" for c in names_a if c not in names_b] + \
               [f"{c} only in B" for c in names_b if c not in names_a]
        if only:
            note = "not compared: " + ", ".join(only)
    A, B = _select(a, names_a, pa, wanted), _select(b, names_b, pb, wanted)
    (ha, wa), (hb, wb) = A.shape[:2], B.shape[:2]
    if (wa, ha) != (wb, hb) or origin_a != origin_b:  # (a shifted copy is not the same)
        return CompareReport(False, f"sizes or data windows differ ({wa}x{ha} at {origin_a} "
                                    f"vs {wb}x{hb} at {origin_b})", math.inf, (0, 0),
                             math.inf, 0, 0, note)
    d = pixel_errors(A, B)
    worst = d.max(axis=2) if d.shape[2] else np.zeros((ha, wa))
    pixels = wa * ha
    if diff is not None:
        _write_diff(diff, np.where(np.isinf(d), np.float32(np.inf), d).astype(np.float32),
                    wanted)
    index = int(np.argmax(worst)) if pixels else 0
    max_error = float(worst.flat[index]) if pixels else 0.0
    nfail = int(np.count_nonzero(worst > fail))
    with np.errstate(invalid="ignore"):
        mean_error = float(np.mean(d)) if d.size else 0.0
    too_many = nfail > failpercent / 100.0 * pixels
    too_big = max_error > hardfail
    if too_many:
        reason = f"more than {failpercent:g}% of pixels differ by more than {fail:g}"
    elif too_big:
        reason = f"a pixel differs by more than the hard limit {hardfail:g}"
    else:
        reason = "within thresholds"
    return CompareReport(not (too_many or too_big), reason, max_error,
                         (index % max(wa, 1), index // max(wa, 1)), mean_error, nfail,
                         pixels, note)


def _write_diff(path: str, d: np.ndarray, names: list[str]) -> None:
    from .exr import write_exr
    write_exr(path, {n: d[..., k] for k, n in enumerate(names)},
              {"Software": "raytrace compare"}, what="difference image")
