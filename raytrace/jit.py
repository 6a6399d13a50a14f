"""Where Numba caches compiled kernels: a folder keyed by a hash of every kernel source.

Numba's on-disk cache keys each function on its own file's timestamp only; it does not see
changes in the modules that function calls. After an upgrade that changed the solver but not
the tracer, it would load the tracer's stale machine code, linked to the old solver. So the
cache lives in ``<NUMBA_CACHE_DIR or ~/.cache/raytrace>/numba-<hash of the kernel sources>``:
any change to any kernel module (or to the constants they compile in) starts a fresh cache.

Every module that defines ``@njit(cache=True)`` functions imports this module first.
"""

from __future__ import annotations

import hashlib
import os
import sys
import threading
import time

from numba.core import config as numba_config
from numba.core import event as numba_event

_PACKAGE = os.path.dirname(os.path.abspath(__file__))
#: Modules whose constants are compiled into kernels without defining any themselves.
_CONSTANT_SOURCES = ("config.py", "layout.py")
_KERNEL_MARKERS = (b"@njit", b"@overload", b"@intrinsic")


def kernel_sources() -> list[str]:
    """Every module whose code or constants end up in compiled kernels (found, not listed:
    a new kernel module must not be forgotten)."""
    found = []
    for folder, _, files in os.walk(_PACKAGE):
        for name in files:
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            relative = os.path.relpath(path, _PACKAGE).replace(os.sep, "/")
            with open(path, "rb") as handle:
                text = handle.read()
            if relative in _CONSTANT_SOURCES or any(m in text for m in _KERNEL_MARKERS):
                found.append(relative)
    return sorted(found)


def kernel_hash() -> str:
    digest = hashlib.sha256()
    for name in kernel_sources():
        with open(os.path.join(_PACKAGE, name), "rb") as handle:
            digest.update(name.encode() + b"\0" + handle.read())
    return digest.hexdigest()[:16]


def cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "raytrace")
    return os.path.join(base, f"numba-{kernel_hash()}")


numba_config.CACHE_DIR = cache_dir()


class CompileNotice:
    """Says on stderr that kernels are being compiled, if what runs between :meth:`start` and
    :meth:`stop` takes longer than ``after`` seconds.

    A load from the cache takes about 0.2 s, a compilation tens of seconds, so the delay tells
    them apart without reading Numba's cache index (which cannot say whether *this* scene's
    specialization - with or without solid regions - is in it)."""

    def __init__(self, enabled: bool, after: float = 2.0) -> None:
        self._timer = None
        self.said = False
        if enabled:
            self._timer = threading.Timer(after, self._say)
            self._timer.daemon = True

    def _say(self) -> None:
        self.said = True
        print("raytrace: compiling the render kernels for this machine (once per install or "
              "upgrade: about 30 s on 2 cores; 40 s for the first scene with solid "
              f"regions, 90 s for the first with patches; cached in {cache_dir()})",
              file=sys.stderr, flush=True)

    def start(self) -> None:
        if self._timer is not None:
            self._timer.start()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None


class CompileWatch(numba_event.Listener):
    """While installed (``with CompileWatch(enabled) as watch``), adds up the seconds Numba
    spends compiling, on any thread and at any stage, in ``watch.seconds``; and says so on
    stderr (if ``enabled``) once a compilation has run for ``after`` seconds.

    Numba fires "numba:compile" only on a cache miss, so a cache load counts nothing and says
    nothing however slow the first rows are, and a compile in a later stage is still counted
    as compile time, not render time. Nested compilations (callees) count once.
    """

    def __init__(self, enabled: bool, after: float = 1.0) -> None:
        self.enabled = enabled
        self.after = after
        self.seconds = 0.0
        self._depth = 0
        self._since = 0.0
        self._notice: CompileNotice | None = None
        self._said = False

    def on_start(self, event) -> None:
        self._depth += 1
        if self._depth == 1:
            self._since = time.perf_counter()
            if self.enabled and not self._said:
                self._notice = CompileNotice(True, self.after)
                self._notice.start()

    def on_end(self, event) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._since
            self._stop_notice()

    def _stop_notice(self) -> None:
        if self._notice is not None:
            self._said = self._said or self._notice.said
            self._notice.stop()
            self._notice = None

    def __enter__(self) -> CompileWatch:
        numba_event.register("numba:compile", self)
        return self

    def __exit__(self, *exc) -> None:
        numba_event.unregister("numba:compile", self)
        self._stop_notice()
