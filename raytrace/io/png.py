"""sRGB encoding and in-memory PNG bytes (for notebooks and the viewer, which send pictures
rather than write files; files go through OpenImageIO in exr.py)."""

from __future__ import annotations

import struct
import zlib

import numpy as np


def srgb8(rgb: np.ndarray) -> np.ndarray:
    """8-bit sRGB of linear ``rgb`` ((h, w, 3)): clamped to [0, 1], NaN as 0."""
    linear = np.clip(np.nan_to_num(np.asarray(rgb), nan=0.0), 0.0, 1.0)
    srgb = np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(linear, 1 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


def png_bytes(pixels: np.ndarray, level: int = 6) -> bytes:
    """A PNG file's bytes of 8-bit ``pixels`` ((h, w, 3) RGB or (h, w) grey).

    Written with the standard library (filter 0 on every row): zlib ``level`` 1 is the
    viewer's choice, about 3x faster than 6 for a slightly larger file.
    """
    data = np.ascontiguousarray(pixels, dtype=np.uint8)
    if data.ndim == 2:
        data = data[..., None]
    h, w, c = data.shape
    if c not in (1, 3) or h < 1 or w < 1:
        raise ValueError(f"png_bytes needs (h, w, 3) or (h, w) pixels, not {pixels.shape}")
    rows = np.empty((h, 1 + w * c), dtype=np.uint8)
    rows[:, 0] = 0  # filter type "None" on every row
    rows[:, 1:] = data.reshape(h, w * c)

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (struct.pack(">I", len(body)) + kind + body
                + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", w, h, 8, 2 if c == 3 else 0, 0, 0, 0)
    # sRGB chunk (rendering intent 0, perceptual): the bytes are sRGB, say so
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"sRGB", b"\x00")
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + chunk(b"IEND", b""))
