"""Streamed renders (issue 17): an image whose buffers exceed the memory limit is written to
its EXR band by band as it is rendered, never held whole. The file holds the same pixels as
a whole-image render, bit for bit; an interrupted one leaves nothing under its name."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from conftest import SCENES, sigint_once_partial
from raytrace import api, config
from raytrace.cli import main
from raytrace.io.exr import BandWriter, read_exr
from raytrace.scene.parse import check_image_size, stream_rows

FIGURE_3A = os.path.join(SCENES, "figure_3a.toml")


def cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def same(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(a[k].tobytes() == b[k].tobytes() for k in a)


def test_the_limit_allows_a_streamed_poster():
    """32768^2: 176 bytes a pixel of whole-image buffers (176 GiB) is refused; streamed, bands
    of 32 rows (the multiple of 16 below 2^28 / (32768 * 176) = 46.5) fit in 256 MiB."""
    assert "176.0 GiB" in check_image_size(32768, 32768)
    assert check_image_size(32768, 32768, stream=True) is None
    assert stream_rows(32768, 32768) == 32
    assert 32 * 32768 * config.IMAGE_BYTES_PER_PIXEL <= config.STREAM_BAND_BYTES
    assert stream_rows(32768, 32768, 8 * 2**30, in_flight=128) == 11  # 2^33/128/32768/176
    assert stream_rows(300, 200, 3 * 2**20) == 48  # 3 MiB / (300 * 176) = 59.6
    assert stream_rows(10**6, 10, 2**20) == 0  # not one row fits
    assert "even one row" in check_image_size(10**6, 10, 2**20, stream=True)
    assert "65536^2" in check_image_size(70000, 70000, 2**40, stream=True)


def test_a_streamed_exr_is_the_whole_render(tmp_path, capsys):
    """300 x 200 in bands of 48 rows (the last 8): every channel bit-identical to the whole
    image's, and the preview PNG the same bytes; the header says so and holds no timings."""
    whole = api.render(FIGURE_3A, 300, 200, 2)
    out, png = tmp_path / "s.exr", tmp_path / "s.png"
    code, err = cli(capsys, "render", FIGURE_3A, "--width", 300, "--height", 200, "--samples",
                    2, "--max-memory", "3M", "-o", out, "--preview", png)
    assert code == 0, err
    assert "streaming (its buffers exceed --max-memory)" in err and "bands of 48 rows" in err
    channels, meta = read_exr(str(out))
    assert same(channels, dict(whole))
    assert "raytrace:render_seconds" not in meta
    assert '"threads"' in meta["raytrace:settings"]
    code, err = cli(capsys, "render", FIGURE_3A, "--width", 300, "--height", 200, "--samples",
                    2, "-o", tmp_path / "w.exr", "--preview", tmp_path / "w.png", "--quiet")
    assert code == 0 and png.read_bytes() == (tmp_path / "w.png").read_bytes()
    assert sorted(os.listdir(tmp_path)) == ["s.exr", "s.png", "w.exr", "w.png"]


def test_bands_out_of_order_or_missing_write_nothing(tmp_path):
    path = str(tmp_path / "o.exr")
    (tmp_path / "o.exr").write_bytes(b"previous")
    band = {"R": np.zeros((2, 4), np.float32), "G": np.ones((2, 4), np.float32)}
    with pytest.raises(ValueError, match="out of order"), \
            BandWriter(path, ["R", "G"], 4, 6, {}) as out:
        out.write(0, band)
        out.write(4, band)
    with pytest.raises(ValueError, match="only 4 of 6 rows"), \
            BandWriter(path, ["R", "G"], 4, 6, {}) as out:
        out.write(0, band)
        out.write(2, band)
    with pytest.raises(KeyboardInterrupt), BandWriter(path, ["R", "G"], 4, 6, {}) as out:
        out.write(0, band)
        raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["o.exr"] and (tmp_path / "o.exr").read_bytes() == b"previous"


def test_ctrl_c_during_a_streamed_render(tmp_path, capsys):
    """Ctrl-C once the file is half written: the command answers within a second, the
    temporary file is gone and the previous file under the output name is intact."""
    out = tmp_path / "big.exr"
    out.write_bytes(b"previous render")
    with sigint_once_partial(tmp_path, settle=0.05) as sent:  # (some bands written)
        code, err = cli(capsys, "render", FIGURE_3A, "--width", 1600, "--height", 1600,
                        "--samples", 4, "--max-memory", "8M", "-o", out, "--quiet")
    assert sent and code == 130 and "interrupted" in err, err
    assert time.perf_counter() - sent[0] < 1.0
    assert os.listdir(tmp_path) == ["big.exr"]
    assert out.read_bytes() == b"previous render"
