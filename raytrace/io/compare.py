"""Image comparison with OpenImageIO's ``ImageBufAlgo.compare`` and idiff's pass rule."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from ..errors import OutputError
from .paths import atomic_target


@dataclass(frozen=True)
class CompareReport:
    passed: bool
    reason: str
    max_error: float
    max_pixel: tuple[int, int]
    mean_error: float
    failed_pixels: int
    pixels: int

    def summary(self) -> str:
        percent = 100.0 * self.failed_pixels / max(self.pixels, 1)
        return (f"{'PASS' if self.passed else 'FAIL'}: {self.reason}; max error "
                f"{self.max_error:.6g} at pixel {self.max_pixel}, mean error "
                f"{self.mean_error:.6g}, {self.failed_pixels} pixels ({percent:.3f}%) over "
                f"the fail threshold")


def _load(path: str, channels: tuple[str, ...] | None) -> oiio.ImageBuf:
    """The image as float pixels, keeping only ``channels`` (all when None).

    Channels are picked in numpy: ``ImageBufAlgo.channels`` on an EXR with mixed half/float
    channels returns garbage in OpenImageIO 3.2 (it copies the float buffer as if it were
    half), so the selection is rebuilt into a float ImageBuf here.
    """
    buf = oiio.ImageBuf(path)
    if buf.has_error or not buf.spec().nchannels:
        raise OutputError(f"cannot read image: {buf.geterror() or 'no such file'}", path)
    spec = buf.spec()
    names = list(spec.channelnames)
    wanted = list(channels) if channels else names
    missing = [c for c in wanted if c not in names]
    if missing:
        raise OutputError(f"has no channel {missing[0]!r} (it has {', '.join(names)})", path)
    pixels = buf.get_pixels(oiio.FLOAT)[..., [names.index(c) for c in wanted]]
    out = oiio.ImageBuf(oiio.ImageSpec(spec.width, spec.height, len(wanted), oiio.FLOAT))
    out.specmod().channelnames = tuple(wanted)
    out.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels))
    return out


def compare_images(a: str, b: str, fail: float = 0.004, failpercent: float = 2.0,
                   hardfail: float = math.inf, warn: float | None = None,
                   diff: str | None = None,
                   channels: tuple[str, ...] | None = None) -> CompareReport:
    """Compare images ``a`` and ``b`` the way OIIO's idiff does.

    A pixel fails when any channel differs by more than ``fail``; the images fail when more
    than ``failpercent`` % of pixels fail or any pixel differs by more than ``hardfail``.
    ``diff`` receives |a - b| for a person to look at.
    """
    A = _load(a, channels)
    B = _load(b, channels)
    sa, sb = A.spec(), B.spec()
    if (sa.width, sa.height) != (sb.width, sb.height):
        return CompareReport(False, f"sizes differ ({sa.width}x{sa.height} vs "
                                    f"{sb.width}x{sb.height})", math.inf, (0, 0), math.inf, 0, 0)
    if tuple(sa.channelnames) != tuple(sb.channelnames):
        return CompareReport(False, f"channels differ ({', '.join(sa.channelnames)} vs "
                                    f"{', '.join(sb.channelnames)})", math.inf, (0, 0),
                             math.inf, 0, 0)
    result = oiio.ImageBufAlgo.compare(A, B, fail, warn if warn is not None else fail)
    pixels = sa.width * sa.height
    if diff:
        d = oiio.ImageBufAlgo.absdiff(A, B)
        with atomic_target(diff) as tmp:
            if not d.write(tmp):
                raise OutputError(f"cannot write difference image: {d.geterror()}", diff)
    max_error = float(result.maxerror)
    if max_error != max_error:  # nan: inf - inf where both are inf counts as equal
        max_error = 0.0
    too_many = result.nfail > failpercent / 100.0 * pixels
    too_big = max_error > hardfail
    if too_many:
        reason = f"more than {failpercent:g}% of pixels differ by more than {fail:g}"
    elif too_big:
        reason = f"a pixel differs by more than the hard limit {hardfail:g}"
    else:
        reason = "within thresholds"
    return CompareReport(not (too_many or too_big), reason, max_error,
                         (int(result.maxx), int(result.maxy)), float(result.meanerror),
                         int(result.nfail), pixels)
