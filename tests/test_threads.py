"""Bands on threads (tracer/threads.py): after an error or an interrupt the main thread waits
for the running bands with signal handlers told not to raise (cleaning()), so a second
interrupt cannot land inside concurrent.futures' lock handling and hang the process."""

from __future__ import annotations

import time

import pytest

from raytrace.tracer import threads


def test_cleaning_is_true_only_while_running_bands_finish():
    seen = []

    def kernel(first, count):
        if first == 0:
            time.sleep(0.05)  # (band 1 has started on the other thread)
            raise RuntimeError("band 0 fails")
        time.sleep(0.3)  # still running when the main thread has seen band 0 fail
        seen.append(threads.cleaning())

    assert not threads.cleaning()
    with pytest.raises(RuntimeError, match="band 0 fails"):
        threads.run_bands(kernel, [(0, 1), (1, 1)], 2)
    assert seen == [True]
    assert not threads.cleaning()


def test_a_normal_run_never_reports_cleaning():
    seen = []
    threads.run_bands(lambda first, count: seen.append(threads.cleaning()),
                      threads.bands(8, 2), 2)
    assert seen == [False] * 4 and not threads.cleaning()
