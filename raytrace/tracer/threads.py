"""Bands of work spread over OS threads, each band one call of a ``nogil`` Numba kernel.

Why not ``prange``: a parallel loop compiles its body into a gufunc that links the per-row
function's machine code and optimizes it again, and so does the serial entry that a nested
record forces around it (records.py). Measured on the torus's first run: those two copies
were 16 of 70 seconds of compiling, for no render speed. Here the kernel is compiled once and
Python threads call it; it releases the GIL, so the bands run side by side. Every band writes
its own rows or rays, and every pixel is a pure function of its coordinates, so the result is
the same bytes for any thread count or band order.

The main thread only waits: it sees Ctrl-C at once (a band already running finishes, a
fraction of a second: the callers bound a band's work), drops the bands not started, and
reports each finished band to ``advance`` (the progress bar).
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from collections.abc import Callable, Sequence

#: how often the waiting main thread wakes (Ctrl-C is seen within this)
_POLL_SECONDS = 0.1


def bands(total: int, size: int) -> list[tuple[int, int]]:
    """``(first, count)`` pairs covering 0 .. total - 1 in bands of at most ``size``."""
    size = max(1, int(size))
    return [(first, min(size, total - first)) for first in range(0, total, size)]


def run_bands(kernel: Callable[[int, int], object], work: Sequence[tuple[int, int]],
              threads: int, advance: Callable[[int], object] | None = None) -> None:
    """Call ``kernel(first, count)`` for every band of ``work`` on ``threads`` threads.

    With one thread the bands run in order on the calling thread. An exception in a band
    (a bug) is raised here once the running bands have finished; the rest are not started.
    A band must not call this function itself (the pool's threads would wait on each
    other).
    """
    if threads <= 1 or len(work) <= 1:
        for first, count in work:
            kernel(first, count)
            if advance is not None:
                advance(count)
        return
    pending: dict[cf.Future, int] = {}
    try:
        pool = _pool(threads)
        for first, count in work:
            pending[pool.submit(kernel, first, count)] = count
        while pending:
            done, _ = cf.wait(pending, timeout=_POLL_SECONDS,
                              return_when=cf.FIRST_COMPLETED)
            for future in done:
                count = pending.pop(future)
                future.result()  # (re-raises a band's exception)
                if advance is not None:
                    advance(count)
    finally:
        # Ctrl-C or an error: bands not started are dropped, running ones finish. A second
        # interrupt must not land in here: raised inside concurrent.futures' acquisition of
        # the futures' locks, it left one held, a band thread then blocked on it for good, and
        # the process hung at exit (the CLI's handler resends an unseen interrupt every 0.2 s;
        # it skips while cleaning() is true, since the first is already on its way)
        if pending:
            global _CLEANING
            _CLEANING += 1
            try:
                for future in pending:
                    future.cancel()
                cf.wait(pending)
            finally:
                _CLEANING -= 1


#: run_bands calls in their clean-up (see there)
_CLEANING = 0


def cleaning() -> bool:
    """Whether a :func:`run_bands` call is waiting for its running bands after an interrupt or
    an error: a signal handler should not raise then (the first exception is on its way)."""
    return _CLEANING > 0


#: one pool per thread count, kept for the process: starting and joining threads for each
#: call cost 0.7 ms, and the patch tracer makes some twenty calls per render
_POOLS: dict[int, cf.ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()


def _pool(threads: int) -> cf.ThreadPoolExecutor:
    with _POOLS_LOCK:
        pool = _POOLS.get(threads)
        if pool is None:
            pool = _POOLS[threads] = cf.ThreadPoolExecutor(
                max_workers=threads, thread_name_prefix=f"raytrace-band{threads}")
        return pool
