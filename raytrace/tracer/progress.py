"""Progress on long work: a bar on a terminal, nothing off one."""

from __future__ import annotations

import contextlib
import sys


@contextlib.contextmanager
def progress_bar(rows: int, enabled: bool):
    """A tqdm bar over ``rows`` on a terminal (nothing otherwise); yields ``advance(n)``."""
    bar = None
    if enabled and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=rows, unit="row", desc="render", leave=False, file=sys.stderr)
    try:
        yield (bar.update if bar is not None else (lambda n: None))
    finally:
        if bar is not None:
            bar.close()
