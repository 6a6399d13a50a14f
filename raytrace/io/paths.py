"""Output paths: checked before a render starts, written atomically after it ends."""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator

from ..errors import OutputError


def same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (the same path, or links to one inode)."""
    if os.path.abspath(a) == os.path.abspath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(path: str, suffixes: tuple[str, ...], what: str,
                      inputs: tuple[str, ...] = (), create_folder: bool = False) -> None:
    """Raise OutputError unless ``path`` can be created or replaced as a file.

    ``inputs`` are files the command reads: writing over one of them is refused. With
    ``create_folder`` a missing folder is fine when the caller can create it (its nearest
    existing ancestor is a writable folder): :func:`make_folder` does, after every check.
    """
    if not path or not path.strip():
        raise OutputError(f"the {what} file name is empty; give one such as "
                          f"out{suffixes[0]}", repr(path))
    if not path.lower().endswith(suffixes):
        raise OutputError(f"{what} must end in {' or '.join(suffixes)}", path)
    if len(os.path.basename(path).encode("utf-8", "surrogateescape")) > 200:
        # (the temporary name beside it adds about 20 characters to a limit of 255)
        raise OutputError(f"the {what} file name is too long (at most 200 bytes)", path)
    if os.path.isdir(path):
        raise OutputError(f"is a folder; give a file name for the {what}, e.g. "
                          f"{os.path.join(path, 'out' + suffixes[0])}", path)
    if os.path.exists(path) and not os.path.isfile(path):
        raise OutputError(f"exists and is not a regular file; give another {what} name", path)
    for source in inputs:
        if same_file(path, source):
            raise OutputError(f"is also an input of this command ({source}); the {what} would "
                              f"overwrite it: give another name", path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder) and create_folder:
        folder = _existing_ancestor(folder, path)
    if not os.path.isdir(folder):
        raise OutputError(f"the folder {folder} does not exist; create it first", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to the folder {folder}", path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise OutputError("the existing file is read-only", path)
    if os.path.isdir(os.path.dirname(os.path.abspath(path))):
        _probe_folder(folder, path)


def _probe_folder(folder: str, path: str) -> None:
    """Create and remove a file in ``folder``: the permission bits do not say whether a file
    can be made there (root passes every access check, and /proc or a read-only mount refuse
    new files anyway), and a render should not run for nothing."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".raytrace-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot create files in the folder {folder}: "
                          f"{os_reason(exc, folder)}", path) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.remove(probe)


def _existing_ancestor(folder: str, path: str) -> str:
    """The nearest folder above ``folder`` that exists (an error if it is a file)."""
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    if not os.path.isdir(folder):
        raise OutputError(f"{folder} is a file, not a folder: the {path!r} frames cannot go "
                          "below it", path)
    return folder


def make_folder(path: str) -> list[str]:
    """Create the folder that will hold ``path`` (checked by :func:`check_output_path` with
    ``create_folder``); a failure is an OutputError. Returns the folders it made, deepest
    first (for :func:`remove_empty`)."""
    folder = os.path.dirname(os.path.abspath(path))
    made = []
    while not os.path.exists(folder):
        made.append(folder)
        folder = os.path.dirname(folder)
    try:
        for folder in reversed(made):
            os.mkdir(folder)
    except OSError as exc:
        remove_empty(made)
        raise OutputError(f"cannot create the folder {folder}: {os_reason(exc)}", path) from None
    return made


def remove_empty(folders: list[str]) -> None:
    """Remove those of ``folders`` (deepest first) that exist and are empty: what a command
    that failed before writing anything made."""
    for folder in folders:
        with contextlib.suppress(OSError):
            os.rmdir(folder)


def os_reason(exc: OSError, folder: str | None = None) -> str:
    """A short reason for a failed write, with a hint for the usual causes (``folder``: the
    folder written to, when known)."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "the disk is full; free some space or write elsewhere"
    if exc.errno == errno.EROFS:
        return "the file system is read-only; write elsewhere"
    if exc.errno == errno.ENOENT:
        if folder is not None and os.path.isdir(folder):
            return ("this file system does not accept new files (a virtual one such as "
                    "/proc?); write elsewhere")
        return "the folder has vanished; create it again"
    return exc.strerror or str(exc)


@contextlib.contextmanager
def atomic_target(path: str) -> Iterator[str]:
    """Yield a temporary path beside ``path``; rename it over ``path`` only on success.

    The temporary file is flushed to disk before the rename (a full disk fails there, not
    later), and gets the permissions of the file it replaces (or of a new file under the
    umask). A failed or interrupted write leaves no partial file and the previous file intact.
    """
    folder = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    tmp = None
    try:  # (from the file's creation on: a Ctrl-C at any point still removes it)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".partial{ext}",
                                       dir=folder)
        except OSError as exc:
            raise OutputError(f"cannot write: {os_reason(exc, folder)}", path) from None
        os.close(fd)
        yield tmp
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except OSError:  # a new file: the mode a plain open() would give (mkstemp's is 0600)
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        try:
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.chmod(tmp, mode)
            os.replace(tmp, path)
        except OSError as exc:
            raise OutputError(f"cannot write: {os_reason(exc)}", path) from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_target`)."""
    with atomic_target(path) as tmp:
        try:
            with open(tmp, "wb") as handle:
                handle.write(data)
        except OSError as exc:
            raise OutputError(f"cannot write: {os_reason(exc)}", path) from None
