"""Numbers in scene tables: regular nested lists of them (control nets, knots, heights),
weights, degrees, parameter ranges and flags, each checked, every error naming file, line and
the element at fault. Shared by the curve, patch and trim readers."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import config
from .reader import Table, check_number, type_name


def read_array(t: Table, key: str | tuple, depth: int, width: int | None = 3,
               value: Any = None, minimum: float | None = None) -> np.ndarray:
    """A regular nested list of numbers: ``depth`` list levels above rows of ``width`` numbers
    (width None: the innermost level is numbers). Errors name the offending element."""
    path = (key,) if isinstance(key, str) else key
    if value is None:
        value = t.raw(path[0]) if len(path) == 1 else None
    count, v = 1, value  # the size its first elements imply, refused before the walk
    for _ in range(depth + (width is not None)):
        if not isinstance(v, list) or not v:
            break
        count, v = count * len(v), v[0]
    if count > config.PATCH_MAX_NUMBERS:
        raise t.error(path, f"about {count} numbers; at most {config.PATCH_MAX_NUMBERS} are "
                            "accepted in one array (split the surface into several)")

    def walk(v, sub, level):
        if level == depth:
            if width is None:
                return check_number(t, sub, v, minimum=minimum)
            if not isinstance(v, list) or len(v) != width:
                raise t.error(sub, f"must be a list of {width} numbers, e.g. "
                                   f"{[0.0] * width}, not {type_name(v)}")
            return [check_number(t, sub + (i,), x, minimum=minimum) for i, x in enumerate(v)]
        if not isinstance(v, list) or not v:
            raise t.error(sub, f"must be a non-empty list, not {type_name(v)}")
        return [walk(x, sub + (i,), level + 1) for i, x in enumerate(v)]

    nested = walk(value, path, 0)
    try:
        arr = np.array(nested, dtype=np.float64)
    except ValueError:
        raise t.error(path, "rows have different lengths; the control net must be a full "
                            "rectangular grid") from None
    want = depth + (1 if width is not None else 0)
    if arr.ndim != want:
        raise t.error(path, "rows have different lengths; the control net must be a full "
                            "rectangular grid")
    return arr


def read_weights(t: Table, shape: tuple, key: str = "weights") -> np.ndarray | None:
    """Positive weights of the control net's ``shape`` (without its last axis), or None."""
    if not t.has(key):
        return None
    w = read_array(t, key, len(shape) - 1, None)
    if w.shape != shape[:-1]:
        raise t.error(key, f"must match the control points' shape {list(shape[:-1])}, "
                           f"not {list(w.shape)}")
    if np.any(w <= 0):
        raise t.error(key, "weights must be positive (a zero or negative weight sends the "
                           "surface through infinity)")
    return w


def read_degree(t: Table, key: str, count: int | None = None) -> list[int]:
    """A degree, or ``count`` of them, each within 1..config.PATCH_MAX_DEGREE."""
    value = t.raw(key)
    items = value if isinstance(value, list) else [value]
    if count is not None and len(items) != count:
        raise t.error(key, f"must be {count} whole numbers [degree_u, degree_v], not "
                           f"{type_name(value)}")
    out = []
    for i, d in enumerate(items):
        sub = (key, i) if isinstance(value, list) else (key,)
        if isinstance(d, bool) or not isinstance(d, int):
            raise t.error(sub, f"a degree must be a whole number, not {type_name(d)}")
        if not 1 <= d <= config.PATCH_MAX_DEGREE:
            raise t.error(sub, f"a degree must be between 1 and {config.PATCH_MAX_DEGREE}, "
                               f"not {d}")
        out.append(d)
    return out


def read_range(t: Table, key: str, default=None) -> tuple[float, float]:
    """A parameter range [low, high], low < high, within config.PATCH_MAX_PARAMETER."""
    value = t.raw(key, default)
    if not isinstance(value, list) or len(value) != 2:
        raise t.error(key, f"must be [low, high], not {type_name(value)}")
    lo, hi = (check_number(t, (key, i), v, minimum=-config.PATCH_MAX_PARAMETER,
                           maximum=config.PATCH_MAX_PARAMETER) for i, v in enumerate(value))
    if not lo < hi:
        raise t.error(key, f"is empty: {lo:g} is not below {hi:g}")
    return lo, hi


def read_bools(t: Table, key: str, count: int) -> list[bool]:
    """``count`` flags: one boolean for all, or a list of them (default all false)."""
    value = t.raw(key, [False] * count)
    if isinstance(value, bool):
        value = [value] * count
    if not isinstance(value, list) or len(value) != count or not all(
            isinstance(v, bool) for v in value):
        raise t.error(key, f"must be true/false or a list of {count} of them")
    return value


def check_degenerate(t: Table, key, pts: np.ndarray) -> None:
    """Refuse points that all coincide (a curve or surface of no extent)."""
    span = np.ptp(pts.reshape(-1, pts.shape[-1]), axis=0).max()
    if not span > 0:
        raise t.error(key, "all points coincide: the curve or surface is degenerate")
