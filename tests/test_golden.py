"""Golden images: every scene in scenes/ rendered small and compared with its golden EXR by
the project's own pytest plugin (raytrace.pytest_plugin; pyproject.toml sets its folders).

With ``--raytrace-dask ADDRESS`` (or ``local:N``) every scene is rendered on that Dask cluster,
all submitted when the tests are collected (each is marked raytrace_scene), and compared here.

Regenerate only on purpose: ``pytest tests/test_golden.py --raytrace-update-goldens``. A
failure never rewrites a golden; it leaves expected, actual and difference images in
test-output/NAME/ and a summary of every failure in test-output/index.html.
"""

from __future__ import annotations

import glob
import os

import pytest

from conftest import GOLDEN, SCENES

WIDTH, HEIGHT = 160, 120
NAMES = sorted(os.path.splitext(os.path.basename(p))[0]
               for p in glob.glob(os.path.join(SCENES, "*.toml")))


def test_every_scene_has_a_golden_image():
    missing = [n for n in NAMES if not os.path.exists(os.path.join(GOLDEN, f"{n}.exr"))]
    assert not missing, f"no golden image for {missing}; run pytest --raytrace-update-goldens"


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.raytrace_scene(os.path.join(SCENES, f"{n}.toml"),
                                                     width=WIDTH, height=HEIGHT))
    for n in NAMES])
def test_golden(name, raytrace_golden):
    # the OIIO testsuite's thresholds (the plugin's defaults): R G B A within 0.004 on all but
    # 2% of pixels, none beyond 0.012; and at most 2% of pixels show another surface
    raytrace_golden(os.path.join(SCENES, f"{name}.toml"), name, width=WIDTH, height=HEIGHT)
