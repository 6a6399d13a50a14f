"""Videos and GIFs of rendered frames, encoded by imageio (GIF through Pillow, MP4 and other
containers through imageio-ffmpeg's ffmpeg binary): the optional ``[video]`` extra."""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterable

import numpy as np

from ..errors import OutputError
from .paths import atomic_target, check_output_path

SUFFIXES = (".gif", ".mp4", ".webm", ".mkv", ".mov")


def _missing(video: str) -> str | None:
    """What is missing to write ``video``, or None."""
    if importlib.util.find_spec("imageio") is None:
        return "imageio"
    if video.lower().endswith(".gif"):
        return None if importlib.util.find_spec("PIL") is not None else "pillow"
    return None if importlib.util.find_spec("imageio_ffmpeg") is not None else \
        "imageio-ffmpeg"


def check_video(video: str, inputs: tuple[str, ...] = ()) -> None:
    """Raise OutputError unless ``video`` can be written (before any frame is rendered)."""
    check_output_path(video, SUFFIXES, "video", inputs=inputs)
    missing = _missing(video)
    if missing:
        raise OutputError(f"writing {os.path.splitext(video)[1]} needs {missing}, which is not "
                          "installed: pip install 'raytrace[video]' (the frames can be "
                          "rendered without --video)", video)


def write_video(video: str, frames: Iterable[np.ndarray], fps: float = 24.0) -> None:
    """Encode linear-RGB ``frames`` ((h, w, 3) float) to ``video``, written atomically."""
    import imageio.v2 as imageio

    from .png import srgb8

    check_video(video)
    gif = video.lower().endswith(".gif")
    with atomic_target(video) as tmp:
        try:
            if gif:  # (Pillow: duration per frame in milliseconds, loop forever)
                images = [srgb8(f) for f in frames]
                imageio.mimsave(tmp, images, format="GIF", duration=1000.0 / fps, loop=0)
            else:
                # (yuv420p, which players expect, needs even sizes: macro_block_size 2 pads)
                writer = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264",
                                            quality=8, macro_block_size=2,
                                            ffmpeg_log_level="error")
                try:
                    for f in frames:
                        writer.append_data(srgb8(f))
                finally:
                    writer.close()
        except (OSError, RuntimeError, ValueError) as exc:
            raise OutputError(f"cannot write the video: {str(exc).splitlines()[0]}",
                              video) from None
