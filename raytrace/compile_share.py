"""Cold compiles on two cores: a helper process compiles part of the kernel tree while this
process compiles the rest, both through the one on-disk Numba cache.

A dispatcher first looks its signature up in the cache (numba/core/caching.py), and it reads
the cache's index afresh each time: a callee that another process has compiled and saved is
loaded, not compiled again. So at the start of a cold render :func:`start` launches a
helper process that compiles a *plan* (a list of kernels and argument types, see
:data:`PLANS`) and both processes go on compiling. Neither compiles what the other is
compiling: while a helper runs, each process *claims* a (function, signature) before
compiling it, by creating a file named after it in a folder both know (``O_EXCL``: one
winner), and writes a second file once the result is in the cache. A process that finds a
claim by the other waits for that file (or for the other's end) and then loads the result.
The call graph has no cycles, so two processes each waiting on the other cannot happen; a
wait also ends after :data:`_WAIT_LIMIT` seconds (it then compiles itself).

Robustness: the helper dies with this process (``PR_SET_PDEATHSIG`` on Linux, and it checks
its parent while it waits), is killed at exit and by :func:`stop`, takes SIGINT and SIGTERM
with their default action (Ctrl-C in a terminal reaches both processes, and a signal sent to
this process alone ends the helper through the exit), prints nothing, and a helper that dies
or fails changes nothing but the time: this process then compiles what is left itself. With
a warm cache (the plan's kernels all in the index) no helper is started.

Compiles in the helper run as callees (``jit.as_callee``: Numba's cheap module pass, not
LLVM's full pipeline), as they would in this process, so the code linked into the entry is
the same and so are the pixels (tests/test_compile_share.py).
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

from numba.core import caching as numba_caching

from . import jit

_WAIT_LIMIT = 300.0  # seconds a process waits for the other's claimed compile at most
_POLL = 0.02  # seconds between looks at the board while waiting
_BOARD_ENV = "RAYTRACE_COMPILE_BOARD"  # the claims folder (set in the helper)
_PARENT_ENV = "RAYTRACE_COMPILE_PARENT"  # the parent's pid (set in the helper)
_OFF_ENV = "RAYTRACE_COMPILE_HELPER"  # "0": never start a helper


class _Board:
    """The claims folder of one helper and its parent: ``<key>.claim`` holds the claimer's
    pid, ``<key>.done`` appears once its result is in the cache."""

    def __init__(self, folder: str, other_alive) -> None:
        self.folder = folder
        self.other_alive = other_alive  # () -> bool: the other process still runs
        self.mine: set[str] = set()
        self.waited = 0.0  # seconds spent waiting for the other's compiles
        self.loaded = 0  # compiles the other did and this process loaded

    @staticmethod
    def key(cache, sig) -> str:
        text = f"{cache._cache_file._index_name}|{sig}"
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def path(self, key: str, kind: str) -> str:
        return os.path.join(self.folder, f"{key}.{kind}")

    def claim(self, key: str) -> bool:
        """True if this process may compile ``key`` (claimed now, or the board is gone)."""
        try:
            fd = os.open(self.path(key, "claim"), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
        except FileExistsError:
            return False
        except OSError:
            return True
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        self.mine.add(key)
        return True

    def wait(self, key: str) -> bool:
        """Wait while the other process compiles ``key``: True once it is in the cache,
        False if the other process ended (or the wait limit passed) without it."""
        since = time.perf_counter()
        try:
            while not os.path.exists(self.path(key, "done")):
                if not self.other_alive() or time.perf_counter() - since > _WAIT_LIMIT:
                    return False
                time.sleep(_POLL)
            return True
        finally:
            self.waited += time.perf_counter() - since

    def done(self, key: str) -> None:
        if key in self.mine:
            with contextlib.suppress(OSError):
                with open(self.path(key, "done"), "w"):
                    pass


_board: _Board | None = None
_load = numba_caching.Cache.load_overload
_save = numba_caching.Cache.save_overload


def _load_overload(self, sig, target_context):
    found = _load(self, sig, target_context)
    board = _board
    if found is not None or board is None or not board.other_alive():
        return found
    key = board.key(self, sig)
    if board.claim(key):
        return None  # (this process compiles it)
    if board.wait(key):
        found = _load(self, sig, target_context)
        if found is not None:
            board.loaded += 1
    return found


def _save_overload(self, sig, data):
    board = _board
    if board is None:
        return _save(self, sig, data)
    # the index of a function is read, extended and written whole: two processes saving two
    # signatures of one function at once would lose one of them
    lock = os.path.join(board.folder, _lock_name(self))
    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            _save(self, sig, data)
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
    board.done(board.key(self, sig))
    return None


def _lock_name(cache) -> str:
    return hashlib.sha256(cache._cache_file._index_name.encode()).hexdigest()[:24] + ".lock"


def _install(board: _Board) -> None:
    global _board
    _board = board
    if not getattr(numba_caching.Cache.load_overload, "_raytrace", False):
        _load_overload._raytrace = True
        numba_caching.Cache.load_overload = _load_overload
        numba_caching.Cache.save_overload = _save_overload


# ---- plans: what a helper compiles, as (dispatcher, argument types, entry) in order -------

def ahead(tasks: list) -> None:
    """Compile ``tasks`` now if a helper is running (this process's share of the work, moved
    before what it will wait for); nothing otherwise, or once they are compiled."""
    helper = _helper
    if helper is None or not helper.alive():
        return
    for dispatcher, args, entry in tasks:
        with jit.as_callee(not entry):
            dispatcher.compile(tuple(args))


#: name -> "package.module:function", function(spec) -> tasks; a spec is JSON (what the plan
#: needs to know of the scene). A plan may also be named by its "package.module:function"
#: directly. (Named, not imported: the plans live beside the kernels they compile, which use
#: this module, so this module imports none of them.)
PLANS = {"patches": "raytrace.tracer.compile_plans:patch_plan"}


def _plan(name: str, spec: dict) -> list:
    name = PLANS.get(name, name)
    import importlib
    module, _, function = name.partition(":")
    return getattr(importlib.import_module(module), function)(spec)


def _cached(tasks) -> bool:
    """Whether every task's signature is in the on-disk cache's index (no load)."""
    for dispatcher, args, _ in tasks:
        cache = dispatcher._cache
        if not isinstance(cache, numba_caching.Cache):
            continue
        key = cache._index_key(tuple(args), dispatcher.targetctx.codegen())
        if key not in cache._cache_file._load_index():
            return False
    return True


# ---- the parent's side -------------------------------------------------------------------

class _Helper:
    def __init__(self, process: subprocess.Popen, folder: str) -> None:
        self.process = process
        self.folder = folder

    def alive(self) -> bool:
        return self.process.poll() is None


_helper: _Helper | None = None
_lock = threading.Lock()


def start(plan: str, spec: dict | None = None) -> bool:
    """Start a helper compiling ``plan`` unless one runs, the cache holds the plan already,
    or ``RAYTRACE_COMPILE_HELPER=0``; True if one was started. Safe to call more than once."""
    global _helper
    if os.environ.get(_OFF_ENV) == "0" or os.environ.get(_BOARD_ENV):
        return False  # (off, or this is a helper itself)
    spec = spec or {}
    with _lock:
        if _helper is not None and _helper.alive():
            return False
    stop()  # (a helper that has finished its plan: its board goes)
    with _lock:
        try:
            if _cached(_plan(plan, spec)):
                return False
        except Exception:  # noqa: BLE001 (a plan that cannot be built: no helper, same result)
            return False
        folder = tempfile.mkdtemp(prefix="raytrace-compile-")
        env = dict(os.environ, **{_BOARD_ENV: folder, _PARENT_ENV: str(os.getpid())})
        try:
            process = subprocess.Popen(
                [sys.executable, "-c", _BOOT, plan, json.dumps(spec)],
                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, close_fds=True)
        except OSError:
            shutil.rmtree(folder, ignore_errors=True)
            return False
        _helper = _Helper(process, folder)
        _install(_Board(folder, _helper.alive))
        atexit.register(stop)
        return True


def stop() -> None:
    """End the helper (if any) and remove its board: compiles after this are this process's."""
    global _helper, _board
    with _lock:
        helper, _helper = _helper, None
        _board = None
    if helper is None:
        return
    if helper.alive():
        with contextlib.suppress(OSError):
            helper.process.terminate()
    try:
        helper.process.wait(timeout=1.0)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(OSError):
            helper.process.kill()
        helper.process.wait()
    shutil.rmtree(helper.folder, ignore_errors=True)


def statistics() -> dict:
    """This process's view of the sharing so far (tests and probes)."""
    board = _board
    return {"helper": _helper is not None, "waited": board.waited if board else 0.0,
            "loaded": board.loaded if board else 0}


# ---- the helper's side -------------------------------------------------------------------

#: The helper's first lines, before it imports anything heavy (numba takes a second or more):
#: the default action for SIGINT and SIGTERM (ends it at once, even inside LLVM), and on
#: Linux SIGKILL when its parent dies (prctl PR_SET_PDEATHSIG; the parent may have died
#: before that line, hence the check after it).
_BOOT = """
import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)
signal.signal(signal.SIGTERM, signal.SIG_DFL)
try:
    import ctypes
    ctypes.CDLL(None).prctl(1, signal.SIGKILL)
except Exception:
    pass
if os.getppid() != int(os.environ["RAYTRACE_COMPILE_PARENT"]):
    os._exit(0)
from raytrace.compile_share import _helper_main
sys.exit(_helper_main(sys.argv[1:]))
"""


def _helper_main(argv: list[str]) -> int:
    parent = int(os.environ[_PARENT_ENV])
    _install(_Board(os.environ[_BOARD_ENV], lambda: os.getppid() == parent))
    plan, spec = argv[0], json.loads(argv[1]) if len(argv) > 1 else {}
    for dispatcher, args, entry in _plan(plan, spec):
        if os.getppid() != parent:
            return 0
        with jit.as_callee(not entry):
            dispatcher.compile(tuple(args))
    return 0

