"""``raytrace gallery``: PNG previews of scenes and a Markdown page listing them.

Everything that can fail on input is checked before anything is written: the folder, every
scene file (parsed in full), clashing names, and the existing page. A page made by this command
keeps the rows of scenes not given this time (so one scene can be re-rendered on its own), but
only when it was made at the same size; a page it did not make is never replaced.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass

from .errors import OutputError, RaytraceError

MARKER = "Made by the command; do not edit by hand."
_ROW = re.compile(r"^\| `([^`]+)` \| !\[")
_SETTINGS = re.compile(r" at (\d+)x(\d+), (\d+) samples per pixel\.")


@dataclass(frozen=True)
class _Page:
    rows: dict[str, str]  # scene name -> its table row
    settings: tuple[int, int, int] | None


def _read_page(path: str) -> _Page | None:
    if not os.path.exists(path):
        return None
    if not os.path.isfile(path):
        raise OutputError("exists and is not a regular file; choose another -o", path)
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read(16 * 1024 * 1024)
    except (OSError, UnicodeDecodeError) as exc:
        raise OutputError(f"cannot read the existing page ({exc}); choose another -o",
                          path) from None
    if MARKER not in text:
        raise OutputError("exists and was not made by raytrace gallery; it is not replaced: "
                          "choose another -o", path)
    rows = {m.group(1): line for line in text.splitlines() if (m := _ROW.match(line))}
    m = _SETTINGS.search(text)
    return _Page(rows, tuple(int(v) for v in m.groups()) if m else None)


def _comment(path: str) -> str:
    """The scene's opening comment lines, joined, for the table."""
    comment = []
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("#").strip())
    return " ".join(comment).replace("|", "\\|")


def make_gallery(scenes: list[str], out: str, width: int, height: int, samples: int,
                 dask: str | None = None) -> int:
    """Render ``scenes`` to ``out``/NAME.png and write ``out``/README.md; returns the number
    of rows on the page. Raises :class:`RaytraceError` before writing anything on bad input.
    ``dask``: render the scenes as tasks on that cluster (raytrace/distributed.py)."""
    from . import api
    from .io.exr import write_png
    from .io.paths import atomic_target, check_output_path

    if os.path.exists(out) and not os.path.isdir(out):
        raise OutputError("exists and is not a folder; give a folder for the gallery", out)
    names: dict[str, str] = {}
    for path in sorted(scenes):
        name = os.path.splitext(os.path.basename(path))[0]
        if name in names:
            raise RaytraceError(f"{names[name]} and {path} would both be {name}.png; rename "
                                "one or make two galleries")
        names[name] = path
    loaded = {name: api.load_scene(path) for name, path in names.items()}  # every error first
    page_path = os.path.join(out, "README.md")
    page = _read_page(page_path)
    kept = {} if page is None else {n: row for n, row in page.rows.items() if n not in names
                                    and os.path.isfile(os.path.join(out, f"{n}.png"))}
    if kept and page.settings != (width, height, samples):
        made = "at {}x{}, {} samples".format(*page.settings) if page.settings else "otherwise"
        raise OutputError(
            f"lists {len(kept)} other scene(s) ({', '.join(sorted(kept)[:3])}"
            f"{', ...' if len(kept) > 3 else ''}) made {made}; give all the scenes, the same "
            f"--width/--height/--samples, or another -o", page_path)
    os.makedirs(out, exist_ok=True)
    for name in names:
        check_output_path(os.path.join(out, f"{name}.png"), (".png",), "preview",
                          inputs=tuple(names.values()))
    check_output_path(page_path, (".md",), "page", inputs=tuple(names.values()))
    rows = dict(kept)
    if dask is None:
        renders = ((name, api.render(scene, width, height, samples))
                   for name, scene in loaded.items())
    else:
        from .distributed import render_scenes
        renders = render_scenes(dask, names, width, height, samples)
    for name, image in renders:
        write_png(os.path.join(out, f"{name}.png"), image.rgb)
        rows[name] = f"| `{name}` | ![{name}]({name}.png) | {_comment(names[name])} |"
        print(f"{name}: {image.render_seconds:.2f} s", file=sys.stderr)
    text = ("# Gallery\n\nEvery scene in `scenes/`, rendered by `raytrace gallery "
            f"scenes/*.toml -o {out}` at {width}x{height}, {samples} samples per pixel. "
            f"{MARKER}\n\n| scene | preview | what it shows |\n| --- | --- | --- |\n"
            + "\n".join(rows[n] for n in sorted(rows)) + "\n")
    with atomic_target(page_path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8") as handle:
                handle.write(text)
        except OSError as exc:
            from .io.paths import os_reason
            raise OutputError(f"cannot write the page: {os_reason(exc)}", page_path) from None
    return len(rows)
