"""Trim loops of a patch surface (``trim = { outer = [...], holes = [[...], ...] }``) -> closed,
simple loops of homogeneous 2-D Bezier segments in the (u, v) domain. Every error names file,
line and field."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import config
from ..geometry.predicates import polygon_is_simple
from ..patches import curves as cv
from .parse_arrays import read_array
from .parse_curves import parse_curve
from .reader import Context, Table
from .toml_lines import Path


def read_trim_loop(ctx: Context, data: Any, path: Path) -> list[np.ndarray]:
    """A closed loop of (u, v) curves -> homogeneous 2-D segments (w u, w v, w)."""
    if isinstance(data, dict) and data.get("type") == "polygon":
        t = Table(ctx, data, path, ("type", "points"))
        pts = read_array(t, "points", 1, 2)
        if len(pts) < 3:
            raise t.error("points", "a polygon loop needs at least 3 points")
        curves = cv.polygon(pts)
        poly = pts  # (its own vertices: samples along straight edges are collinear, and
        # rounding made neighbouring ones look crossed)
    else:
        if not isinstance(data, list) or not data:
            raise ctx.error(path, "a trim loop is a list of curve tables in (u, v) joined end "
                                  "to start, or { type = \"polygon\", points = [[u, v], ...] }")
        curves = [parse_curve(ctx, c, path + (i,), dim=2) for i, c in enumerate(data)]
        poly = None
    if len(curves) * (1 if poly is not None else 64) > config.PATCH_MAX_TRIM_POINTS:
        raise ctx.error(path, f"a trim loop of {len(curves)} "
                              f"{'points' if poly is not None else 'curves'} is too long to "
                              f"check for crossings (at most {config.PATCH_MAX_TRIM_POINTS} "
                              "points, or 64 per curve); simplify it")
    segs = []
    for c in curves:
        segs.extend(c.segments)
    gap = cv.loop_gap(curves)
    if gap is not None:
        i, end, start = gap
        raise ctx.error(path + (i,) if len(curves) > 1 else path,
                        f"the trim loop is open: curve {i} ends at {list(np.round(end, 9))}"
                        f" but the next starts at {list(np.round(start, 9))}")
    if poly is None:
        poly = cv.loop_points(curves, 64)
    # exact orientation predicates (geometry/predicates.py): every simple polygon is accepted
    # and every crossing or touching one refused; a curved loop is judged by 64 points a curve
    if not polygon_is_simple(poly):
        raise ctx.error(path, "the trim loop crosses or touches itself (or repeats a point); "
                              "split it into simple loops")
    return [np.stack([s[:, 0], s[:, 1], s[:, 3]], axis=1) for s in segs]


def read_trims(ctx: Context, t: Table) -> list[list[np.ndarray]]:
    """The surface's trim loops (outer first, if given), or [] without ``trim``."""
    if not t.has("trim"):
        return []
    tt = Table(ctx, t.raw("trim"), t.path + ("trim",), ("outer", "holes"))
    loops = []
    if tt.has("outer"):
        loops.append(read_trim_loop(ctx, tt.raw("outer"), tt.path + ("outer",)))
    holes = tt.raw("holes", [])
    if not isinstance(holes, list):
        raise tt.error("holes", "must be a list of loops")
    if len(holes) > config.PATCH_MAX_TRIM_LOOPS:
        raise tt.error("holes", f"{len(holes)} holes; at most {config.PATCH_MAX_TRIM_LOOPS} "
                                "per surface")
    for i, h in enumerate(holes):
        loops.append(read_trim_loop(ctx, h, tt.path + ("holes", i)))
    if not loops:
        raise tt.error((), "give an outer loop, holes, or both")
    return loops
