"""EXR writing: values survive the round trip, a failed write leaves the old file intact."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from raytrace.io.compare import compare_images
from raytrace.io.exr import read_exr, write_exr
from raytrace.io.paths import atomic_target


def channels(h=6, w=8):
    rng = np.random.default_rng(3)
    out = {n: rng.uniform(0, 1, (h, w)).astype(np.float32) for n in ("R", "G", "B", "A")}
    out["Z"] = np.full((h, w), np.inf, dtype=np.float32)
    out["Z"][2:4] = 7.125
    out["id.surface"] = np.full((h, w), -1.0, dtype=np.float32)
    return out


def test_mixed_half_and_float_channels_round_trip(tmp_path):
    path = str(tmp_path / "a.exr")
    data = channels()
    write_exr(path, data, {"raytrace:version": "test"}, half=True)
    back, meta = read_exr(path)
    assert meta["raytrace:version"] == "test" and meta["compression"] == "zip"
    for name in ("R", "G", "B", "A"):  # half: 11 significant bits
        assert np.allclose(back[name], data[name], atol=1e-3), name
    assert np.array_equal(back["Z"], data["Z"]) and np.array_equal(back["id.surface"],
                                                                   data["id.surface"])
    # regression: OIIO's channels() misreads mixed half/float files; compare must not
    report = compare_images(path, path, channels=("R", "G", "B", "A"), hardfail=0.0)
    assert report.passed and report.max_error == 0.0
    other = str(tmp_path / "b.exr")
    data["G"][1, 1] += 0.5
    write_exr(other, data, {}, half=True)
    report = compare_images(path, other, channels=("G",), failpercent=0.0)
    assert not report.passed and report.max_pixel == (1, 1)
    assert report.max_error == pytest.approx(0.5, abs=2e-3)


def test_failed_write_keeps_previous_file(tmp_path):
    path = tmp_path / "out.exr"
    path.write_bytes(b"previous")
    with pytest.raises(RuntimeError):
        with atomic_target(str(path)) as tmp:
            open(tmp, "wb").write(b"half written")
            raise RuntimeError("interrupted")
    assert path.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr"]


def test_written_file_has_ordinary_permissions(tmp_path):
    path = str(tmp_path / "c.exr")
    write_exr(path, channels(), {})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~umask
