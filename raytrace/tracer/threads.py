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
    """
    if threads <= 1 or len(work) <= 1:
        for first, count in work:
            kernel(first, count)
            if advance is not None:
                advance(count)
        return
    pool = cf.ThreadPoolExecutor(max_workers=threads, thread_name_prefix="raytrace-band")
    try:
        pending = {pool.submit(kernel, first, count): count for first, count in work}
        while pending:
            done, _ = cf.wait(pending, timeout=_POLL_SECONDS,
                              return_when=cf.FIRST_COMPLETED)
            for future in done:
                count = pending.pop(future)
                future.result()  # (re-raises a band's exception)
                if advance is not None:
                    advance(count)
    finally:
        # Ctrl-C or an error: bands not started are dropped, running ones finish
        pool.shutdown(wait=True, cancel_futures=True)
