"""Golden-image comparison of a render, with the pictures a person needs when it fails.

The rule is idiff's (``raytrace.io.compare``) with the OpenImageIO testsuite's thresholds.
This module knows nothing of pytest: the pytest plugin (``raytrace.pytest_plugin``) and
notebooks call :func:`compare_with_golden`, which returns a :class:`GoldenResult` that prints
itself as a failure message and shows itself in Jupyter as the three images side by side.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
import shutil
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .errors import OutputError
from .io.compare import CompareReport, compare_images, pixel_errors
from .io.exr import read_exr, write_exr
from .io.paths import atomic_target
from .io.png import png_bytes, srgb8

#: The OpenImageIO testsuite's thresholds (idiff -fail 0.004 -failpercent 2 -hardfail 0.012).
FAIL, FAIL_PERCENT, HARD_FAIL = 0.004, 2.0, 0.012
#: What is compared by default: colour and coverage. ``ids`` channels hold whole numbers (which
#: surface a pixel shows): they must be equal, on all but ``failpercent`` % of the pixels.
CHANNELS, IDS = ("R", "G", "B", "A"), ("id.surface",)


@dataclass(frozen=True)
class Thresholds:
    """How close a render must be to its golden (every field overridable per test)."""

    fail: float = FAIL  # a pixel fails when a channel differs by more
    failpercent: float = FAIL_PERCENT  # the image fails when more % of pixels fail
    hardfail: float = HARD_FAIL  # ... or when any pixel differs by more than this
    channels: tuple[str, ...] = CHANNELS
    ids: tuple[str, ...] = IDS

    def describe(self) -> str:
        return (f"fail {self.fail:g}, failpercent {self.failpercent:g}, hardfail "
                f"{self.hardfail:g}, channels {','.join(self.channels)}"
                + (f", ids {','.join(self.ids)}" if self.ids else ""))


@dataclass
class GoldenResult:
    """The outcome of one comparison; ``str()`` is the failure message."""

    name: str
    golden: str
    passed: bool
    message: str
    report: CompareReport | None = None
    folder: str | None = None  # expected/actual/diff .png and .exr (kept only on failure)
    note: str = ""  # channels only one side has (a golden of an older version)
    missing: bool = False  # no golden file yet
    pictures: dict[str, bytes] = field(default_factory=dict)  # expected/actual/diff PNG bytes

    def __str__(self) -> str:
        return self.message

    def __repr__(self) -> str:
        return f"<GoldenResult {self.name}: {self.message}>"

    def _repr_html_(self) -> str:  # Jupyter: the verdict and the three images side by side
        return (f"<div><p><b>{'PASS' if self.passed else 'FAIL'}</b> {html.escape(self.name)}: "
                f"{html.escape(self.message)}</p>{_figures(self.pictures, inline=True)}</div>")


def safe_name(name: str) -> str:
    """A file name for a test or golden name (``test_a[x-1]`` -> ``test_a_x-1_``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "golden"


def golden_metadata(scene_label: str, width: int, height: int, samples: int) -> dict:
    """Header of a golden: no timings, thread count or absolute path, so the same scene and
    version give the same bytes on any machine."""
    # (OpenImageIO stamps the write time as DateTime unless given one; empty means none)
    return {"Software": f"raytrace {__version__}", "raytrace:version": __version__,
            "DateTime": "",
            "raytrace:scene": scene_label,
            "raytrace:settings": json.dumps({"width": width, "height": height,
                                             "samples": samples}, sort_keys=True)}


def write_golden(render: dict[str, np.ndarray], path: str, metadata: dict) -> None:
    """Write ``render`` (every channel) as the golden ``path`` (atomically)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_exr(path, dict(render), metadata, what="golden image")


def compare_with_golden(render: dict[str, np.ndarray], golden: str, folder: str,
                        name: str, thresholds: Thresholds = Thresholds(),
                        metadata: dict | None = None,
                        update_hint: str = "pytest --raytrace-update-goldens") -> GoldenResult:
    """Compare ``render`` with the EXR ``golden``.

    The render is written to ``folder``/actual.exr for the comparison; on failure
    that folder also gets expected.exr (a copy of the golden), diff.exr (|actual - golden|)
    and expected/actual/diff .png; on success the folder is removed. A missing golden is a
    failure whose message says how to create it (``update_hint``).
    """
    if not os.path.isfile(golden):
        return GoldenResult(name, golden, False, missing=True, message=(
            f"no golden image {golden}; create it with `{update_hint}` (and look at it "
            "before committing it)"))
    _clear(folder)
    os.makedirs(folder, exist_ok=True)
    actual, diff = os.path.join(folder, "actual.exr"), os.path.join(folder, "diff.exr")
    write_exr(actual, dict(render), metadata or {}, what="actual image")
    expected, header = read_exr(golden)
    old = header.get("raytrace:version", "unknown")
    note = _channel_note(list(render), list(expected), old)
    t = thresholds
    lacking = [c for c in t.channels if c not in expected]
    if lacking:
        message = (f"golden {golden} (raytrace {old}) has no channel {', '.join(lacking)}; "
                   f"compare fewer channels (channels=...) or refresh it with `{update_hint}`")
        return _failed(name, golden, message, None, folder, note, render, expected, t)
    report = compare_images(actual, golden, fail=t.fail, failpercent=t.failpercent,
                            hardfail=t.hardfail, diff=diff, channels=t.channels)
    problems = [] if report.passed else [report.summary()]
    for channel in t.ids:
        if channel in expected and channel in render and \
                expected[channel].shape == render[channel].shape:
            moved = float(np.mean(expected[channel] != render[channel]))
            if moved > t.failpercent / 100:
                problems.append(f"{100 * moved:.2f}% of pixels changed {channel} (at most "
                                f"{t.failpercent:g}%)")
    if not problems:
        _clear(folder)
        return GoldenResult(name, golden, True, f"{report.summary()} ({t.describe()})", report,
                            None, note)
    message = "; ".join(problems) + f" ({t.describe()})" + (f"; {note}" if note else "")
    return _failed(name, golden, message, report, folder, note, render, expected, t)


def _failed(name: str, golden: str, message: str, report: CompareReport | None, folder: str,
            note: str, render: dict, expected: dict, t: Thresholds) -> GoldenResult:
    with atomic_target(os.path.join(folder, "expected.exr")) as tmp:
        shutil.copyfile(golden, tmp)
    pictures = {"expected": png_bytes(srgb8(_rgb(expected))),
                "actual": png_bytes(srgb8(_rgb(render)))}
    shown = [c for c in t.channels if c in expected and c in render]
    if shown and expected[shown[0]].shape == render[shown[0]].shape:
        d = pixel_errors(np.stack([render[c] for c in shown], -1),
                         np.stack([expected[c] for c in shown], -1)).max(axis=2)
        pictures["diff"] = png_bytes(diff_picture(d, t.fail, t.hardfail))
    for key, data in pictures.items():
        with atomic_target(os.path.join(folder, f"{key}.png")) as tmp, open(tmp, "wb") as out:
            out.write(data)
    return GoldenResult(name, golden, False, f"{message}; expected, actual and difference "
                        f"images (PNG and EXR) in {folder}", report, folder, note,
                        pictures=pictures)


def diff_picture(error: np.ndarray, fail: float, hardfail: float) -> np.ndarray:
    """8-bit RGB of per-pixel errors: grey up to ``fail`` (black = equal), red above it
    (brighter towards ``hardfail``), yellow above ``hardfail``."""
    e = np.nan_to_num(error, nan=math.inf, posinf=math.inf)
    out = np.zeros(e.shape + (3,), dtype=np.uint8)
    grey = np.round(160 * np.clip(e / fail if fail > 0 else (e > 0), 0, 1)).astype(np.uint8)
    out[...] = grey[..., None]
    over = e > fail
    span = hardfail - fail if math.isfinite(hardfail) and hardfail > fail else 1.0
    red = 128 + np.round(127 * np.clip((e - fail) / span, 0, 1))
    out[over] = np.stack([red[over], np.zeros_like(red[over]), np.zeros_like(red[over])], -1)
    out[e > hardfail] = (255, 255, 0)
    return out


def _rgb(channels: dict) -> np.ndarray:
    return np.stack([channels[c] if c in channels else np.zeros_like(channels[next(iter(
        channels))]) for c in ("R", "G", "B")], axis=-1)


def _channel_note(new: list[str], old: list[str], version: str) -> str:
    added = [c for c in new if c not in old]
    dropped = [c for c in old if c not in new]
    parts = []
    if added:
        parts.append(f"the golden (raytrace {version}) lacks {', '.join(added)}: channels "
                     "added since it was written, not compared")
    if dropped:
        parts.append(f"the golden has {', '.join(dropped)}, which this render does not")
    return "; ".join(parts)


def _clear(folder: str) -> None:
    """Remove the files this module writes in ``folder``, then the folder if empty."""
    for key in ("actual", "expected", "diff"):
        for ext in (".exr", ".png"):
            try:
                os.remove(os.path.join(folder, key + ext))
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise OutputError(f"cannot remove an old result: {exc.strerror}",
                                  folder) from None
    try:
        os.rmdir(folder)
    except OSError:
        pass  # absent, or holds someone else's files


def _figures(pictures: dict[str, bytes], inline: bool, prefix: str = "") -> str:
    cells = []
    for key in ("expected", "actual", "diff"):
        if key not in pictures:
            cells.append(f"<figure><figcaption>{key}: (sizes differ)</figcaption></figure>")
            continue
        src = ("data:image/png;base64," + base64.b64encode(pictures[key]).decode("ascii")
               if inline else f"{prefix}{key}.png")
        cells.append(f'<figure style="display:inline-block;margin:4px"><img src="{src}" '
                     f'style="image-rendering:pixelated;min-width:160px" alt="{key}">'
                     f"<figcaption>{key}</figcaption></figure>")
    return "<div>" + "".join(cells) + "</div>"


def summary_page(results: list[GoldenResult], folder: str) -> str:
    """One HTML page of every failing comparison: its message and the three images."""
    rows = []
    for r in results:
        prefix = os.path.relpath(r.folder, folder).replace(os.sep, "/") + "/" if r.folder \
            else ""
        figures = _figures(r.pictures, inline=False, prefix=prefix) if r.folder else ""
        rows.append(f"<section><h2>{html.escape(r.name)}</h2><p>golden: "
                    f"<code>{html.escape(r.golden)}</code></p><p>{html.escape(r.message)}</p>"
                    f"{figures}</section>")
    legend = ("difference image: grey up to the fail threshold (black: equal), red above it "
              "(brighter towards the hard limit), yellow above the hard limit")
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>raytrace golden "
            f"failures</title></head><body><h1>raytrace: {len(results)} golden comparison(s) "
            f"failed</h1><p>{legend}</p>{''.join(rows)}</body></html>\n")


def write_summary(results: list[GoldenResult], folder: str) -> str:
    """Write ``folder``/index.html (atomically); returns its path."""
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "index.html")
    with atomic_target(path) as tmp, open(tmp, "w", encoding="utf-8") as out:
        out.write(summary_page(results, folder))
    return path
