"""The golden-image pytest plugin, run as a user would: a small project in a temporary folder,
pytest run on it (in this process, so the kernels are compiled once).

pytester's in-process runs remove from sys.modules whatever they imported, and Numba imports
modules lazily when it first loads a kernel: a re-import of those breaks later renders in
this process. So the kernels are loaded here (_kernels_loaded) before any inner run."""

from __future__ import annotations

import os
import re

import numpy as np
import OpenImageIO as oiio
import pytest

import raytrace
from conftest import PLUGIN_ARGS, scene_text
from raytrace.golden import diff_picture
from raytrace.io.exr import read_exr, write_exr

SPHERE = '[[surface]]\nequation = "x^2 + y^2 + z^2 - 1"\ncolor = [{c}, 0.5, 0.2]\n'
TEST = '''
import pytest

def test_part(raytrace_golden):
    raytrace_golden("scene.toml", width=32, height=24)

@pytest.mark.raytrace_golden(failpercent=100, hardfail=float("inf"))
def test_lenient(raytrace_golden):
    raytrace_golden("scene.toml", "test_part", width=32, height=24)

def test_override(raytrace_golden):
    raytrace_golden("scene.toml", "test_part", width=32, height=24, fail=1.0, hardfail=2.0)
'''


@pytest.fixture(scope="module", autouse=True)
def _kernels_loaded() -> None:
    raytrace.render(raytrace.Scene.from_toml(scene_text(SPHERE.format(c=0.8))), 8, 6)


def _project(pytester, color: float = 0.8) -> None:
    pytester.path.joinpath("scene.toml").write_text(scene_text(SPHERE.format(c=color)))
    pytester.makepyfile(test_user=TEST)


def _png(path) -> np.ndarray:
    buf = oiio.ImageBuf(str(path))
    return np.asarray(buf.get_pixels(oiio.UINT8))


def test_missing_golden_fails_and_says_how_to_create_it(pytester):
    _project(pytester)
    result = pytester.runpytest(*PLUGIN_ARGS, "-k", "test_part")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*no golden image*test_part.exr*pytest "
                                 "--raytrace-update-goldens*"])
    assert not (pytester.path / "goldens").exists()  # never written without the option


def test_update_writes_then_compare_passes_then_a_change_fails_with_pictures(pytester):
    _project(pytester)
    result = pytester.runpytest(*PLUGIN_ARGS, "--raytrace-update-goldens", "-k", "test_part")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*raytrace: wrote 1 golden image*"])
    golden = pytester.path / "goldens" / "test_part.exr"
    first = golden.read_bytes()
    channels, header = read_exr(str(golden))
    assert set(channels) >= {"R", "G", "B", "A", "Z", "id.surface"}
    assert header["raytrace:scene"] == "scene.toml"  # relative: no machine's path in a golden
    assert "raytrace:render_seconds" not in header and "DateTime" not in header  # same bytes
    assert channels["A"].max() == 1.0 and channels["A"].min() == 0.0  # a sphere in the frame

    # the same scene again: passes, and a refresh would write the very same bytes
    pytester.runpytest(*PLUGIN_ARGS).assert_outcomes(passed=3)
    golden.unlink()
    pytester.runpytest(*PLUGIN_ARGS, "--raytrace-update-goldens", "-k", "test_part")
    assert golden.read_bytes() == first

    # another colour: the default thresholds fail, the per-test overrides pass
    _project(pytester, color=0.2)
    result = pytester.runpytest(*PLUGIN_ARGS)
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["*FAIL: more than 2% of pixels differ by more than 0.004*"
                                 "raytrace-results/test_user.test_part*"])
    folder = pytester.path / "raytrace-results" / "test_user.test_part"
    for name in ("expected", "actual", "diff"):
        for ext in ("png", "exr"):
            assert (folder / f"{name}.{ext}").stat().st_size > 0
    expected, actual, diff = (_png(folder / f"{n}.png") for n in ("expected", "actual", "diff"))
    assert expected.shape == actual.shape == diff.shape == (24, 32, 3)
    hit = channels["A"] > 0
    # the sphere's red differs (0.8 vs 0.2): red in the new render is lower where it shows
    assert actual[hit][:, 0].mean() < expected[hit][:, 0].mean() - 50
    assert (diff[hit][:, 0] >= 128).mean() > 0.9 and (diff[~hit] == 0).all()
    page = (pytester.path / "raytrace-results" / "index.html").read_text()
    assert page.count("<section>") == 1 and "test_part" in page
    assert all(f'src="test_user.test_part/{n}.png"' in page for n in ("expected", "actual", "diff"))
    assert "more than 2% of pixels" in page

    # refreshing rewrites the failing golden; then everything passes and the summary is gone
    pytester.runpytest(*PLUGIN_ARGS, "--raytrace-update-goldens").assert_outcomes(passed=3)
    result = pytester.runpytest(*PLUGIN_ARGS)
    result.assert_outcomes(passed=3)
    assert not (pytester.path / "raytrace-results" / "index.html").exists()
    assert not folder.exists()  # a passing comparison leaves nothing behind


def test_old_golden_without_new_channels_is_compared_channel_by_channel(pytester):
    _project(pytester)
    pytester.runpytest(*PLUGIN_ARGS, "--raytrace-update-goldens", "-k", "test_part")
    golden = str(pytester.path / "goldens" / "test_part.exr")
    channels, header = read_exr(golden)
    del channels["diag.resolved"]  # as a golden of an older version, before that channel
    write_exr(golden, channels, {"raytrace:version": "0.0.9"})
    pytester.makepyfile(test_old='''
def test_part(raytrace_golden):
    result = raytrace_golden("scene.toml", width=32, height=24)
    assert "golden (raytrace 0.0.9) lacks diag.resolved" in result.note, result.note

def test_alpha(raytrace_golden):
    raytrace_golden("scene.toml", "test_part", width=32, height=24, channels=["R", "Q"])
''')
    result = pytester.runpytest(*PLUGIN_ARGS, "test_old.py")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*golden*(raytrace 0.0.9) has no channel Q*channels=*"])


def test_difference_picture_scale():
    error = np.array([[0.0, 0.002, 0.004, 0.008, 0.012, 0.5, np.nan]])
    rgb = diff_picture(error, 0.004, 0.012)[0]
    assert rgb[0].tolist() == [0, 0, 0] and rgb[1].tolist() == [80, 80, 80]
    assert rgb[2].tolist() == [160, 160, 160]  # at the threshold: still a pass, grey
    assert rgb[3].tolist() == [192, 0, 0] and rgb[4].tolist() == [255, 0, 0]
    assert rgb[5].tolist() == [255, 255, 0] and rgb[6].tolist() == [255, 255, 0]


def test_plugin_is_registered_for_pytest():
    text = open(os.path.join(os.path.dirname(__file__), "..", "pyproject.toml")).read()
    assert re.search(r'\[project\.entry-points\.pytest11\]\s*raytrace = '
                     r'"raytrace\.pytest_plugin"', text)
