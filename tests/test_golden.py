"""Golden images: every scene in scenes/ rendered small and compared with OpenImageIO.

Regenerate only on purpose: ``pytest tests/test_golden.py --update-goldens``. A failure never
rewrites a golden; it writes the new render and |new - golden| to test-output/ for a person.
"""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest

import raytrace
from conftest import GOLDEN, ROOT, SCENES
from raytrace.io.compare import compare_images
from raytrace.io.exr import read_exr, write_exr

WIDTH, HEIGHT = 160, 120
# OpenImageIO testsuite thresholds (DESIGN.md): fail 0.004, 2% of pixels, hard fail 0.012
FAIL, FAIL_PERCENT, HARD_FAIL = 0.004, 2.0, 0.012
OUTPUT = os.path.join(ROOT, "test-output")
NAMES = sorted(os.path.splitext(os.path.basename(p))[0]
               for p in glob.glob(os.path.join(SCENES, "*.toml")))


def render_to(path: str, name: str) -> None:
    image = raytrace.render(os.path.join(SCENES, f"{name}.toml"), WIDTH, HEIGHT, threads=None)
    write_exr(path, image, {"raytrace:scene": f"scenes/{name}.toml",
                            "raytrace:version": raytrace.__version__})


def test_every_scene_has_a_golden_image():
    missing = [n for n in NAMES if not os.path.exists(os.path.join(GOLDEN, f"{n}.exr"))]
    assert not missing, f"no golden image for {missing}; run pytest --update-goldens"


@pytest.mark.parametrize("name", NAMES)
def test_golden(name, update_goldens):
    golden = os.path.join(GOLDEN, f"{name}.exr")
    if update_goldens:
        render_to(golden, name)
        return
    if not os.path.exists(golden):
        pytest.fail(f"no golden image {golden}; run pytest --update-goldens")
    os.makedirs(OUTPUT, exist_ok=True)
    new = os.path.join(OUTPUT, f"{name}.exr")
    render_to(new, name)
    diff = os.path.join(OUTPUT, f"{name}.diff.exr")
    report = compare_images(new, golden, fail=FAIL, failpercent=FAIL_PERCENT,
                            hardfail=HARD_FAIL, diff=diff, channels=("R", "G", "B", "A"))
    assert report.passed, f"{report.summary()}; look at {new} and {diff}"
    # which surface each pixel shows must agree too (ids are exact small integers)
    a, _ = read_exr(new)
    b, _ = read_exr(golden)
    moved = np.mean(a["id.surface"] != b["id.surface"])
    assert moved <= FAIL_PERCENT / 100, f"{100 * moved:.2f}% of pixels changed surface"
    os.remove(new)
    os.remove(diff)
