"""Reading one TOML table of a scene file: typed getters that name file, line and field.

The shared machinery of every scene reader (``parse.py`` and the surface readers beside it):
:class:`Context` knows the file and the line of every key, :class:`Table` checks a table's keys
against the ones its reader knows (an unknown key is an error naming the nearest known one, as
pbrt's ``ReportUnused``) and reads typed values with defaults. No geometry here.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

from .. import config
from ..errors import SceneError
from .model import FileLoc
from .toml_lines import Path, key_lines, line_of

_MISSING = object()


def field_name(path: Path) -> str:
    """The dotted field of a key path, as errors print it: ``surface[2].clip.box``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out


def type_name(value: Any) -> str:
    """What a TOML value is, for messages: "a number", "a list of 3", "a table"."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


class Context:
    """The scene file being read: its path and the line of every key."""

    def __init__(self, path: str, text: str) -> None:
        self.path = path
        self.lines = key_lines(text)
        #: (Camera, ImageSettings) once the parser has read them: sizes given in pixels
        self.view: tuple | None = None
        #: the ambient light's (r, g, b) once the lights are read: curves drawn flat
        self.ambient: tuple[float, float, float] = (0.1, 0.1, 0.1)

    def loc(self, path: Path) -> FileLoc:
        return FileLoc(self.path, line_of(self.lines, path), field_name(path))

    def error(self, path: Path, message: str) -> SceneError:
        loc = self.loc(path)
        return SceneError(message, self.path, loc.line, loc.field or None)


class Table:
    """One TOML table: typed getters with defaults, and a check for unknown keys."""

    def __init__(self, ctx: Context, data: Any, path: Path, known: tuple[str, ...]) -> None:
        if not isinstance(data, dict):
            raise ctx.error(path, f"must be a table, not {type_name(data)}")
        self.ctx = ctx
        self.data = data
        self.path = path
        self.known = known
        unknown = [k for k in data if k not in known]
        if unknown:
            key = unknown[0]
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ctx.error(path + (key,), f"unknown key {key!r}{hint} "
                            f"(known keys: {', '.join(known)})")

    def has(self, key: str) -> bool:
        return key in self.data

    def error(self, key: str | Path, message: str) -> SceneError:
        sub = (key,) if isinstance(key, str) else key
        return self.ctx.error(self.path + sub, message)

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.ctx.error(self.path, f"missing required key {key!r}")
        return default

    def number(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
               maximum: float | None = None, exclusive_min: bool = False,
               exclusive_max: bool = False) -> float:
        value = self.raw(key, default)
        if value is None:
            return value
        return check_number(self, (key,), value, minimum, maximum, exclusive_min, exclusive_max)

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int, maximum: int) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                raise self.error(key, f"must be a whole number without a decimal point, "
                                      f"e.g. {int(value)}")
            raise self.error(key, f"must be a whole number, not {type_name(value)}")
        if not minimum <= value <= maximum:
            raise self.error(key, f"must be between {minimum} and {maximum}, not {value}")
        return value

    def vec3(self, key: str, default: Any = _MISSING, *, nonzero: bool = False) -> tuple:
        value = self.raw(key, default)
        return check_vec3(self, (key,), value, nonzero=nonzero)

    def color(self, key: str, default: Any = _MISSING) -> tuple:
        value = self.raw(key, default)
        if value is None:
            return None
        vec = check_vec3(self, (key,), value)
        if min(vec) < 0:
            raise self.error(key, f"colour components must be >= 0, not {list(vec)}")
        return vec

    def string(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] = ()) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, not {type_name(value)}")
        if choices and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(key, f"unknown value {value!r}{hint} "
                                  f"(choose one of: {', '.join(choices)})")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, not {type_name(value)}")
        return value


def check_number(table: Table, sub: Path, value: Any, minimum=None, maximum=None,
                 exclusive_min=False, exclusive_max=False) -> float:
    """``value`` (at ``table.path + sub``) as a finite float within the bounds, or an error."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise table.error(sub, f"must be a number, not {type_name(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise table.error(sub, f"{str(value)[:12]}... is too large for double precision") \
            from None
    if not math.isfinite(value):
        raise table.error(sub, f"must be a finite number, not {value}")
    if minimum is not None and (value < minimum or (exclusive_min and value == minimum)):
        op = ">" if exclusive_min else ">="
        raise table.error(sub, f"must be {op} {minimum:g}, not {value:g}")
    if maximum is not None and (value > maximum or (exclusive_max and value == maximum)):
        op = "<" if exclusive_max else "<="
        raise table.error(sub, f"must be {op} {maximum:g}, not {value:g}")
    return value


def check_vec3(table: Table, sub: Path, value: Any, nonzero: bool = False) -> tuple:
    """``value`` as three finite numbers within ``config.MAX_COORDINATE`` (and not all zero)."""
    if not isinstance(value, list) or len(value) != 3:
        raise table.error(sub, f"must be a list of 3 numbers, e.g. [1.0, 0.0, 0.0], "
                               f"not {type_name(value)}")
    vec = tuple(check_number(table, sub + (i,), v) for i, v in enumerate(value))
    if max(abs(v) for v in vec) > config.MAX_COORDINATE:
        raise table.error(sub, f"{list(vec)} is beyond {config.MAX_COORDINATE:g}, more than "
                               "double precision can trace; rescale the scene to smaller "
                               "numbers")
    if nonzero and not any(vec):
        raise table.error(sub, "must not be the zero vector")
    return vec
