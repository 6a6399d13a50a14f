"""Multi-channel EXR through OpenImageIO (the only module that writes images)."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio

from ..errors import OutputError
from .paths import atomic_target

#: Channels kept in 32-bit float even with ``half`` (write_exr).
FLOAT_CHANNELS = ("Z", "P.X", "P.Y", "P.Z", "id.surface", "diag.roots", "uv.U", "uv.V",
                  "id.patch", "curv.K", "curv.H", "diag.undecided")


def write_exr(path: str, channels: dict[str, np.ndarray], metadata: dict[str, object],
              half: bool = False) -> None:
    """Write ``channels`` (name -> (h, w) array) to ``path`` with zip compression.

    Every channel is 32-bit float, unless ``half``: then colour, coverage and normals are
    half (a file about half the size). Float is the default because OpenImageIO converts
    mixed per-channel formats slowly (1280x960, 14 channels: 0.37 s mixed, 0.23 s float).
    Metadata values become string/float/int header attributes.
    """
    names = list(channels)
    h, w = channels[names[0]].shape
    spec = oiio.ImageSpec(w, h, len(names), oiio.TypeFloat)
    spec.channelnames = tuple(names)
    if half:
        spec.channelformats = tuple(
            oiio.TypeFloat if n in FLOAT_CHANNELS else oiio.TypeHalf for n in names)
    spec.alpha_channel = names.index("A") if "A" in names else -1
    spec.z_channel = names.index("Z") if "Z" in names else -1
    spec.attribute("compression", "zip")
    for key, value in metadata.items():
        if isinstance(value, float):
            spec.attribute(key, oiio.TypeFloat, value)
        elif isinstance(value, int):
            spec.attribute(key, oiio.TypeInt, value)
        else:
            spec.attribute(key, str(value))
    pixels = np.empty((h, w, len(names)), dtype=np.float32)
    for k, name in enumerate(names):
        pixels[..., k] = channels[name]
    _write(path, spec, pixels, "EXR")


def _write(path: str, spec: oiio.ImageSpec, pixels: np.ndarray, what: str) -> None:
    """Write one image through OpenImageIO to a temporary file, renamed over ``path``."""
    with atomic_target(path) as tmp:
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec):
            raise OutputError(f"cannot write {what}: {oiio.geterror()}", path)
        ok = out.write_image(pixels)
        ok = out.close() and ok
        if not ok:
            raise OutputError(f"cannot write {what}: {oiio.geterror()}", path)


def read_exr(path: str) -> tuple[dict[str, np.ndarray], dict[str, object]]:
    """Channels (name -> float32 (h, w)) and the header attributes of an image file."""
    buf = oiio.ImageBuf(path)
    if buf.has_error:
        raise OutputError(f"cannot read image: {buf.geterror()}", path)
    spec = buf.spec()
    pixels = buf.get_pixels(oiio.FLOAT)
    channels = {n: pixels[..., i].copy() for i, n in enumerate(spec.channelnames)}
    meta = {a.name: a.value for a in spec.extra_attribs}
    return channels, meta


def write_png(path: str, rgb: np.ndarray) -> None:
    """An 8-bit sRGB preview of linear ``rgb`` ((h, w, 3), clamped to [0, 1])."""
    linear = np.clip(np.nan_to_num(rgb, nan=0.0), 0.0, 1.0)
    srgb = np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(linear, 1 / 2.4) - 0.055)
    data = np.round(srgb * 255.0).astype(np.uint8)
    h, w, _ = data.shape
    spec = oiio.ImageSpec(w, h, 3, oiio.TypeUInt8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    _write(path, spec, data, "PNG")
