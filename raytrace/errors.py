"""User-facing errors: one clear line, naming file, line and field where there is one."""

from __future__ import annotations


class RaytraceError(Exception):
    """An error caused by the user's input; the CLI prints it as one line and exits 2."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None,
                 field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line
        self.field = field

    def __str__(self) -> str:
        where = ""
        if self.path:
            where = f"{self.path}:{self.line}: " if self.line else f"{self.path}: "
        if self.field:
            where += f"{self.field}: "
        return where + self.message


class SceneError(RaytraceError):
    """A scene file that is malformed or asks for something impossible."""


class OutputError(RaytraceError):
    """An output path that cannot be written."""
