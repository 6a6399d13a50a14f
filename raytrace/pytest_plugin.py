"""pytest plugin (entry point ``pytest11``): golden-image tests of raytrace renders.

::

    def test_part(raytrace_golden):
        raytrace_golden("scenes/part.toml", width=160, height=120)

renders the scene and compares it with ``goldens/test_part.exr`` beside the test file (or in
the ini option ``raytrace_golden_dir``) by idiff's rule and the OpenImageIO testsuite's
thresholds, each overridable per call or with ``@pytest.mark.raytrace_golden(fail=...)``.
``pytest --raytrace-update-goldens`` writes missing goldens and refreshes failing ones; it is
the only way a golden is ever written. A failure leaves expected/actual/diff images (PNG and
EXR) in the results folder and one ``index.html`` there summarising every failing test, as
pytest-mpl does; the path is in the failure message.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from .golden import GoldenResult

# (raytrace.golden, with numpy and OpenImageIO, is imported only when a test asks for the
# fixture: every pytest run of a project that merely has raytrace installed loads this file)

_RESULTS = pytest.StashKey[list]()
_WRITTEN = pytest.StashKey[list]()
_CLUSTER = pytest.StashKey["_Cluster"]()
_UPDATE_HINT = "pytest --raytrace-update-goldens"


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("raytrace", "raytrace golden-image tests")
    group.addoption("--raytrace-update-goldens", action="store_true", default=False,
                    help="write missing goldens and rewrite those that fail or whose channels "
                         "changed, instead of failing (look at them before committing)")
    group.addoption("--raytrace-results", metavar="DIR", default=None,
                    help="folder for the images of failed comparisons and index.html "
                         "(default: the ini option raytrace_results_dir, or raytrace-results "
                         "under the rootdir)")
    group.addoption("--raytrace-dask", metavar="ADDRESS", default=None,
                    help="render the golden tests' scene files on this Dask cluster (a "
                         "scheduler address or local:N; needs raytrace[dask]) and compare "
                         "here; tests marked raytrace_scene are all submitted at once")
    parser.addini("raytrace_golden_dir", "folder of golden EXRs, relative to the rootdir "
                  "(default: goldens/ beside each test file)", default="")
    parser.addini("raytrace_results_dir", "folder for failed comparisons' images, relative to "
                  "the rootdir (default raytrace-results)", default="raytrace-results")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "raytrace_golden(fail=, failpercent=, hardfail=, channels=, ids=): "
                   "thresholds of this test's golden comparisons")
    config.addinivalue_line(
        "markers", "raytrace_scene(scene, width=, height=, samples=): the render this test "
                   "asks raytrace_golden for; with --raytrace-dask it is submitted to the "
                   "cluster when the tests are collected, so the cluster renders them all in "
                   "parallel while the tests compare them one by one")
    config.stash[_RESULTS] = []
    config.stash[_WRITTEN] = []
    address = config.getoption("--raytrace-dask", None)
    if address:
        config.stash[_CLUSTER] = _Cluster(address, str(config.rootpath))
    stale = os.path.join(results_dir(config), "index.html")
    if os.path.isfile(stale):  # a summary of an earlier run would describe other failures
        os.remove(stale)


class _Cluster:
    """The session's Dask client (connected when first needed, closed when pytest ends) and
    the renders submitted ahead of their tests: ``(scene path, width, height, samples)`` ->
    future (raytrace/distributed.py)."""

    def __init__(self, address: str, root: str) -> None:
        import contextlib
        self.address, self.root = address, root
        self._stack = contextlib.ExitStack()
        self._client = None
        self.pending: dict[tuple, object] = {}

    def client(self):
        if self._client is None:
            from .distributed import client_for
            from .errors import RaytraceError
            try:
                self._client = self._stack.enter_context(client_for(self.address))
            except RaytraceError as exc:
                raise pytest.UsageError(f"--raytrace-dask: {exc}") from None
        return self._client

    def key(self, scene, width, height, samples) -> tuple:
        return (os.path.abspath(os.path.join(self.root, os.fspath(scene))), width, height,
                samples)

    def submit(self, scene, width=None, height=None, samples=None) -> None:
        from .distributed import submit_scene
        key = self.key(scene, width, height, samples)
        if key not in self.pending:
            self.pending[key] = submit_scene(self.client(), key[0], width, height, samples)

    def render(self, scene, width, height, samples):
        """The render of scene file ``scene`` on the cluster (submitted now, or before)."""
        from .distributed import scene_result
        self.submit(scene, width, height, samples)
        return scene_result(self.pending.pop(self.key(scene, width, height, samples)).result())

    def close(self) -> None:
        if self._client is not None and self.pending:
            self._client.cancel(list(self.pending.values()))
        self.pending.clear()
        self._stack.close()


def pytest_collection_finish(session: pytest.Session) -> None:
    cluster = session.config.stash.get(_CLUSTER, None)
    if cluster is None:
        return
    for item in session.items:
        for mark in item.iter_markers("raytrace_scene"):
            cluster.submit(*mark.args, **mark.kwargs)


def pytest_unconfigure(config: pytest.Config) -> None:
    cluster = config.stash.get(_CLUSTER, None)
    if cluster is not None:
        cluster.close()


def results_dir(config: pytest.Config) -> str:
    """Where failed comparisons leave their images."""
    chosen = config.getoption("--raytrace-results") or config.getini("raytrace_results_dir")
    return os.path.join(str(config.rootpath), chosen)


def _golden_dir(request: pytest.FixtureRequest) -> str:
    chosen = request.config.getini("raytrace_golden_dir")
    if chosen:
        return os.path.join(str(request.config.rootpath), chosen)
    return os.path.join(os.path.dirname(str(request.path)), "goldens")


@pytest.fixture
def raytrace_golden(request: pytest.FixtureRequest) -> Callable[..., GoldenResult]:
    """``check(scene, name=None, *, width=None, height=None, samples=None, fail=0.004,
    failpercent=2, hardfail=0.012, channels=("R","G","B","A"), ids=("id.surface",),
    golden_dir=None, threads=None)``: render ``scene`` (a path, relative to the rootdir; a
    Scene; or an existing render's channels) and compare it with ``golden_dir``/``name``.exr;
    fails the test with the figures and the results folder, or returns the
    :class:`GoldenResult`."""
    marker = request.node.get_closest_marker("raytrace_golden")
    defaults = dict(marker.kwargs) if marker else {}
    update = request.config.getoption("--raytrace-update-goldens")
    config = request.config

    def check(scene, name: str | None = None, *, width: int | None = None,
              height: int | None = None, samples: int | None = None,
              golden_dir: str | None = None, threads: int | None = None,
              **overrides) -> GoldenResult:
        from . import api
        from .golden import (
            FAIL,
            FAIL_PERCENT,
            HARD_FAIL,
            Thresholds,
            compare_with_golden,
            golden_metadata,
            safe_name,
            write_golden,
        )
        from .scene.model import Scene

        unknown = set(overrides) - {"fail", "failpercent", "hardfail", "channels", "ids"}
        if unknown:
            raise TypeError(f"raytrace_golden got unknown argument(s) {sorted(unknown)}")
        t = {"fail": FAIL, "failpercent": FAIL_PERCENT, "hardfail": HARD_FAIL}
        t.update(defaults)
        t.update(overrides)
        for key in ("channels", "ids"):
            if key in t:
                t[key] = tuple(t[key])
        thresholds = Thresholds(**t)
        label = name or request.node.name
        folder = golden_dir or _golden_dir(request)
        golden = os.path.join(folder, safe_name(label) + ".exr")
        if isinstance(scene, dict):  # already rendered
            render, scene_label = scene, "(a render given to the fixture)"
            used_samples = getattr(scene, "samples", 0)
        else:
            cluster = config.stash.get(_CLUSTER, None)
            path = None
            if not isinstance(scene, Scene):  # a path: relative to the rootdir, as goldens are
                path = os.fspath(scene)
                scene = api.load_scene(os.path.join(str(config.rootpath), path))  # (errors here)
            if cluster is not None and path is not None and path.endswith(".toml"):
                render = cluster.render(path, width, height, samples)
            else:  # (a Scene built here, or a CAD file, is rendered here)
                render = api.render(scene, width, height, samples, threads=threads)
            scene_label = _label(scene.path, str(config.rootpath))
            used_samples = samples or scene.image.samples
        h, w = next(iter(render.values())).shape
        metadata = golden_metadata(scene_label, w, h, used_samples)
        # one results folder per test and golden (tests may share a golden)
        key = f"{request.path.stem}.{request.node.name}" + (f".{name}" if name else "")
        result = compare_with_golden(render, golden,
                                     os.path.join(results_dir(config), safe_name(key)), label,
                                     thresholds, metadata, update_hint=_UPDATE_HINT)
        if update and (not result.passed or result.note):
            write_golden(render, golden, metadata)
            config.stash[_WRITTEN].append(golden)
            return result
        if not result.passed:
            config.stash[_RESULTS].append(result)
            pytest.fail(result.message + (
                "" if result.missing else
                f"; all failures: {os.path.join(results_dir(config), 'index.html')}"),
                pytrace=False)
        return result

    return check


def _label(path: str, root: str) -> str:
    """The scene's path relative to the rootdir (a golden's header names no machine)."""
    if os.path.isabs(path) and os.path.commonpath([root, os.path.abspath(path)]) == root:
        return os.path.relpath(path, root).replace(os.sep, "/")
    return path.replace(os.sep, "/")


def pytest_sessionfinish(session: pytest.Session) -> None:
    failed = [r for r in session.config.stash.get(_RESULTS, []) if not r.missing]
    if failed:
        from .golden import write_summary
        write_summary(failed, results_dir(session.config))


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:
    written = config.stash.get(_WRITTEN, [])
    failed = [r for r in config.stash.get(_RESULTS, []) if not r.missing]
    if written:
        terminalreporter.write_line(f"raytrace: wrote {len(written)} golden image(s); look at "
                                    "them before committing: " + ", ".join(written[:5])
                                    + (", ..." if len(written) > 5 else ""))
    if failed:
        terminalreporter.write_line(f"raytrace: {len(failed)} golden comparison(s) failed; "
                                    "expected/actual/diff side by side in "
                                    f"{os.path.join(results_dir(config), 'index.html')}")
