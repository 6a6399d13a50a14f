"""Output paths: checked before a render starts, written atomically after it ends."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator

from ..errors import OutputError


def check_output_path(path: str, suffixes: tuple[str, ...], what: str) -> None:
    """Raise OutputError unless ``path`` can be created or replaced as a file."""
    if not path.lower().endswith(suffixes):
        raise OutputError(f"{what} must end in {' or '.join(suffixes)}", path)
    if os.path.isdir(path):
        raise OutputError(f"is a folder; give a file name for the {what}, e.g. "
                          f"{os.path.join(path, 'out' + suffixes[0])}", path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OutputError(f"the folder {folder} does not exist; create it first", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to the folder {folder}", path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise OutputError("the existing file is read-only", path)


@contextlib.contextmanager
def atomic_target(path: str) -> Iterator[str]:
    """Yield a temporary path beside ``path``; rename it over ``path`` only on success.

    A failed or interrupted write leaves no partial file and the previous file intact.
    """
    folder = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".partial{ext}", dir=folder)
    os.close(fd)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the mode a plain open() would have
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
