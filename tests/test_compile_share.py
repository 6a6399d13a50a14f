"""The compile helper (raytrace/compile_share.py): a second process compiling part of the
kernel tree into the shared cache, claims that keep both from compiling the same function,
and the helper's lifetime (it never outlives its parent, never blocks it)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest
from numba import typeof

from conftest import ROOT
from raytrace import compile_share
from raytrace.tracer import compile_plans

_TOY = '''
import os
import time

from numba import njit, types


@njit(cache=True)
def callee(x):
    return x * 2.0 + 1.0


@njit(cache=True)
def caller(x):
    return callee(x) + 0.5


def plan(spec):
    if os.environ.get("RAYTRACE_COMPILE_BOARD") and spec.get("sleep"):
        time.sleep(spec["sleep"])  # (a helper that takes its time)
    return [(callee, (types.float64,), False)]
'''


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """A module of two cached kernels (a fresh file, so a fresh cache entry) and its plan."""
    name = f"toy_share_{os.getpid()}_{time.monotonic_ns()}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(_TOY))
    monkeypatch.syspath_prepend(str(tmp_path))
    root = os.path.dirname(os.path.dirname(os.path.abspath(compile_share.__file__)))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), root]))
    monkeypatch.delenv("RAYTRACE_COMPILE_HELPER", raising=False)
    module = __import__(name)
    yield module, f"{name}:plan"
    compile_share.stop()
    sys.modules.pop(name, None)


def _helper_process():
    helper = compile_share._helper
    return helper.process if helper is not None else None


def test_the_parent_loads_what_the_helper_compiled(toy):
    module, plan = toy
    assert compile_share.start(plan)
    process = _helper_process()
    assert process.wait(timeout=120) == 0
    assert module.caller(1.0) == 3.5
    # the callee came from the cache the helper wrote, not from a compile here
    assert module.callee.stats.cache_misses == {}
    assert sum(module.callee.stats.cache_hits.values()) == 1
    # and with the plan in the cache no helper starts
    compile_share.stop()
    assert not compile_share.start(plan)


def test_a_helper_that_dies_changes_nothing_but_the_time(toy):
    module, plan = toy
    assert compile_share.start(plan, {"sleep": 30})
    process = _helper_process()
    process.kill()
    process.wait(timeout=10)
    since = time.perf_counter()
    assert module.caller(2.0) == 5.5
    assert time.perf_counter() - since < 25  # (did not wait out the helper's sleep)
    assert sum(module.callee.stats.cache_misses.values()) == 1  # (compiled here)


def test_no_helper_when_turned_off(toy, monkeypatch):
    monkeypatch.setenv("RAYTRACE_COMPILE_HELPER", "0")
    assert not compile_share.start(toy[1])


def test_stop_ends_a_running_helper_at_once(toy):
    assert compile_share.start(toy[1], {"sleep": 60})
    process = _helper_process()
    since = time.perf_counter()
    compile_share.stop()
    assert process.poll() is not None
    assert time.perf_counter() - since < 2.0


_PARENT = '''
import os, sys, time
from raytrace import compile_share
assert compile_share.start(sys.argv[1], {"sleep": 60})
print(compile_share._helper.process.pid, compile_share._helper.folder, flush=True)
time.sleep(60)
'''


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_the_helper_does_not_outlive_its_parent(toy, how):
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, toy[1]], stdout=subprocess.PIPE,
                              text=True)
    folder = ""
    try:
        pid, folder = parent.stdout.readline().split()
        pid = int(pid)
        os.kill(parent.pid, how)
        parent.wait(timeout=10)
        gone = time.perf_counter() + 1.5
        while time.perf_counter() < gone and _running(pid):
            time.sleep(0.02)
        assert not _running(pid)
    finally:
        parent.kill()
        parent.wait()
        if folder:  # (a parent killed outright leaves its board)
            shutil.rmtree(folder, ignore_errors=True)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_claim_waits_for_the_other_process(tmp_path):
    alive = [True]
    board = compile_share._Board(str(tmp_path), lambda: alive[0])
    other = compile_share._Board(str(tmp_path), lambda: True)
    assert other.claim("k")
    assert not board.claim("k")  # (claimed by the other)
    threading.Timer(0.3, other.done, ("k",)).start()
    since = time.perf_counter()
    assert board.wait("k")
    assert 0.2 < time.perf_counter() - since < 5
    # the other process ends without finishing: the wait ends too, and says so
    assert other.claim("j")
    threading.Timer(0.2, lambda: alive.__setitem__(0, False)).start()
    assert not board.wait("j")


@pytest.mark.parametrize("scene", ["scenes/catmull_clark.toml", "scenes/trimmed_nurbs.toml"])
def test_the_plan_types_are_the_render_types(scene):
    """The helper builds the walk's argument types without the scene: they must be the types
    the render passes (else it compiles a signature nobody calls)."""
    from raytrace import api
    from raytrace.tracer.records import patch_record
    path = os.path.join(ROOT, scene)  # (the tests' checkout: the package may be installed)
    parsed = api.load_scene(path)
    trims = any(s.loops for s in parsed.surfaces if isinstance(s, api.ParametricSurface))
    arrays = api.prepare(parsed, 8, 6)
    real = typeof(patch_record(arrays.patches))
    assert typeof(compile_plans.patch_record_type_sample(trims)) == real
    assert (real.types[-1] != typeof(None)) == trims
    assert np.asarray(arrays.patches.surf_loop_start)[-1] > 0 or not trims
