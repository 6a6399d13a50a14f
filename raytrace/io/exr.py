"""Multi-channel EXR through OpenImageIO (the only module that writes images)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterable

import numpy as np
import OpenImageIO as oiio

from ..errors import OutputError
from .paths import atomic_target
from .png import srgb8

#: Channels kept in 32-bit float even with ``half`` (write_exr).
FLOAT_CHANNELS = ("Z", "P.X", "P.Y", "P.Z", "id.surface", "diag.roots", "uv.U", "uv.V",
                  "id.patch", "curv.K", "curv.H", "diag.undecided")


def write_exr(path: str, channels: dict[str, np.ndarray], metadata: dict[str, object],
              half: bool = False, what: str = "EXR", preview: str | None = None) -> None:
    """Write ``channels`` (name -> (h, w) array) to ``path`` with zip compression.

    Every channel is 32-bit float, unless ``half``: then colour, coverage and normals are
    half (a file about half the size). Float is the default because OpenImageIO converts
    mixed per-channel formats slowly (1280x960, 14 channels: 0.37 s mixed, 0.23 s float).
    Metadata values become string/float/int header attributes. With ``preview``, the sRGB
    PNG of channels R, G, B is written too, and neither file replaces its old one unless both
    were written completely.
    """
    names = list(channels)
    h, w = channels[names[0]].shape
    spec = _exr_spec(names, w, h, metadata, half)
    pixels = _interleave(channels, names)
    if preview is None:
        _write(path, spec, pixels, what)
        return
    png = _png(np.stack([channels[c] for c in ("R", "G", "B")], axis=-1))
    with atomic_target(path) as tmp:
        _write_file(tmp, spec, pixels, what, path)
        _write(preview, *png, "PNG")  # renamed first; the EXR is renamed as this block ends


def _exr_spec(names: list[str], w: int, h: int, metadata: dict[str, object],
              half: bool) -> oiio.ImageSpec:
    """The header of a zip-compressed EXR of channels ``names`` (see :func:`write_exr`)."""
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
    return spec


def _interleave(channels: dict[str, np.ndarray], names: list[str]) -> np.ndarray:
    """(h, w, len(names)) float32 pixels of the channel planes, as OpenImageIO takes them."""
    h, w = channels[names[0]].shape
    pixels = np.empty((h, w, len(names)), dtype=np.float32)
    for k, name in enumerate(names):
        pixels[..., k] = channels[name]
    return pixels


class BandWriter:
    """An EXR (and optionally its sRGB PNG preview) written band by band, top to bottom, as
    the bands of rows arrive: OpenImageIO's ``write_scanlines``, so the whole image is never
    held (the file's bytes are those :func:`write_exr` gives for the same pixels and header:
    zip compresses blocks of 16 scanlines either way). Both files are written under temporary
    names and renamed only when every row was written: an interrupted render leaves neither.

    Use as a context manager: ``with BandWriter(path, names, w, h, meta) as out:
    out.write(row0, band)``. The header is written when the file opens, so it cannot hold
    figures known only at the end (timings)."""

    def __init__(self, path: str, names: list[str], width: int, height: int,
                 metadata: dict[str, object], half: bool = False,
                 preview: str | None = None) -> None:
        self.path, self.preview, self.names = path, preview, list(names)
        self.width, self.height = width, height
        self.spec = _exr_spec(self.names, width, height, metadata, half)
        self.rows_written = 0
        self._stack = contextlib.ExitStack()
        self._outputs: list[tuple[oiio.ImageOutput, str, str, str]] = []

    def __enter__(self) -> BandWriter:
        with self._stack as stack:
            self._open(stack, self.path, self.spec, "EXR")
            if self.preview is not None:
                spec = oiio.ImageSpec(self.width, self.height, 3, oiio.TypeUInt8)
                spec.attribute("oiio:ColorSpace", "sRGB")
                self._open(stack, self.preview, spec, "PNG")
            self._stack = stack.pop_all()
        return self

    def _open(self, stack: contextlib.ExitStack, path: str, spec: oiio.ImageSpec,
              what: str) -> None:
        tmp = stack.enter_context(atomic_target(path))  # (renamed as the stack unwinds)
        out = oiio.ImageOutput.create(path)  # the format from the final name's extension
        if out is None:
            raise OutputError(f"cannot write {what}: {_reason(oiio.geterror())}", path)
        self._outputs.append((out, tmp, path, what))
        stack.callback(self._close_all)  # (an unfinished file is closed before its removal)
        if not out.open(tmp, spec):
            raise OutputError(f"cannot write {what}: {_reason(out.geterror())}", path)

    def _close_all(self) -> None:
        while self._outputs:
            self._outputs.pop()[0].close()

    def write(self, row0: int, band: dict[str, np.ndarray]) -> None:
        """Rows ``row0 ..`` of every channel; bands must come in order, top to bottom."""
        nrows = band[self.names[0]].shape[0]
        if row0 != self.rows_written or row0 + nrows > self.height:
            raise ValueError(f"band at row {row0} ({nrows} rows) out of order: "
                             f"{self.rows_written} rows written of {self.height}")
        pixels = [_interleave(band, self.names)]
        if self.preview is not None:
            pixels.append(srgb8(np.stack([band[c] for c in ("R", "G", "B")], axis=-1)))
        for (out, tmp, path, what), data in zip(self._outputs, pixels):
            if not out.write_scanlines(row0, row0 + nrows, 0, data):
                raise OutputError(f"cannot write {what}: "
                                  f"{_reason(out.geterror().replace(tmp, path))}", path)
        self.rows_written += nrows

    def _finish(self) -> None:
        if self.rows_written != self.height:
            raise ValueError(f"only {self.rows_written} of {self.height} rows were written")
        while self._outputs:
            out, tmp, path, what = self._outputs.pop()
            ok = out.close()
            errors = "\n".join(e for e in (out.geterror(), oiio.geterror()) if e)
            if not ok or errors:
                raise OutputError(f"cannot write {what}: {_reason(errors.replace(tmp, path))}",
                                  path)

    def __exit__(self, kind, exc, trace) -> bool:
        if kind is None:  # every row written: close the files, then rename them into place
            try:
                self._finish()
            except BaseException:
                if not self._stack.__exit__(*sys.exc_info()):
                    raise
                return False
        return self._stack.__exit__(kind, exc, trace)  # (on an error: both files removed)


def write_exr_bands(path: str, bands: Iterable[tuple[int, dict[str, np.ndarray]]], width: int,
                    height: int, metadata: dict[str, object], half: bool = False,
                    preview: str | None = None) -> None:
    """Write ``(row0, band)`` pairs, in order and covering every row, as one EXR (and PNG
    preview) through a :class:`BandWriter`: the channels are the first band's."""
    with contextlib.ExitStack() as stack:
        out = None
        for row0, band in bands:
            if out is None:
                out = stack.enter_context(BandWriter(path, list(band), width, height, metadata,
                                                     half, preview))
            out.write(row0, band)
        if out is None:
            raise ValueError("no bands to write")


def _write(path: str, spec: oiio.ImageSpec, pixels: np.ndarray, what: str) -> None:
    """Write one image through OpenImageIO to a temporary file, renamed over ``path``."""
    with atomic_target(path) as tmp:
        _write_file(tmp, spec, pixels, what, path)


def _write_file(tmp: str, spec: oiio.ImageSpec, pixels: np.ndarray, what: str,
                path: str) -> None:
    """Write to ``tmp``; errors name ``path``. OpenImageIO's PNG writer reports a short write
    (a full disk) only through geterror(), every call returning True: the text is checked."""
    out = oiio.ImageOutput.create(path)  # the format from the final name's extension
    if out is None:
        raise OutputError(f"cannot write {what}: {_reason(oiio.geterror())}", path)
    ok = out.open(tmp, spec)
    ok = ok and out.write_image(pixels)
    errors = out.geterror()
    ok = out.close() and ok
    errors = "\n".join(e for e in (errors, out.geterror(), oiio.geterror()) if e)
    if not ok or errors:
        raise OutputError(f"cannot write {what}: {_reason(errors.replace(tmp, path))}", path)


def _reason(errors: str) -> str:
    """The first line of OpenImageIO's error text, with the likely cause of a short write."""
    lines = [line.strip() for line in errors.splitlines() if line.strip()]
    if not lines:
        return "the write failed (is the disk full or the folder gone?)"
    if any("rite error" in line or "could only write" in line or "File output failed" in line
           for line in lines):
        return f"the write failed; is the disk full? ({lines[0]})"
    return lines[0]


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
    _write(path, *_png(rgb), "PNG")


def _png(rgb: np.ndarray) -> tuple[oiio.ImageSpec, np.ndarray]:
    data = srgb8(rgb)  # (the same bytes as the in-memory previews of notebooks and the viewer)
    h, w, _ = data.shape
    spec = oiio.ImageSpec(w, h, 3, oiio.TypeUInt8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    return spec, data


def read_header(path: str) -> dict[str, object]:
    """The header attributes of an image file without reading its pixels ({} if unreadable)."""
    image = oiio.ImageInput.open(path)
    if image is None:
        oiio.geterror()  # (clear it)
        return {}
    try:
        return {a.name: a.value for a in image.spec().extra_attribs}
    finally:
        image.close()


def exr_bytes(channels: dict[str, np.ndarray], metadata: dict[str, object],
              half: bool = False) -> bytes:
    """The bytes :func:`write_exr` would write (through a temporary file): what a Dask worker
    sends for a frame, zip-compressed, instead of its float channels."""
    import os
    import tempfile

    folder = tempfile.mkdtemp(prefix="raytrace-frame-")
    path = os.path.join(folder, "frame.exr")
    try:
        write_exr(path, channels, metadata, half=half)
        with open(path, "rb") as handle:
            return handle.read()
    finally:
        for name in os.listdir(folder):
            os.unlink(os.path.join(folder, name))
        os.rmdir(folder)
