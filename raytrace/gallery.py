"""``raytrace gallery``: PNG previews of scenes and a Markdown page listing them.

Everything that can fail on input is checked before anything is written: the folder, every
scene file (parsed in full), clashing names, the sections file, and the existing page. A page
made by this command keeps the rows of scenes not given this time (so one scene can be
re-rendered on its own), but only when it was made at the same size; a page it did not make is
never replaced. With a sections file (``--sections``, e.g. docs/gallery_sections.toml) the rows
are grouped under one heading per seed document and section, in the file's order, and each
caption starts with where in the seed the scene comes from; scenes it does not list come last.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass

from .errors import OutputError, RaytraceError

MARKER = "Made by the command; do not edit by hand."
_ROW = re.compile(r"^\| `([^`]+)` \| !\[[^\]]*\]\([^)]*\) \| (.*) \|$")
_WHERE = re.compile(r"^\*\*[^*]+\*\* ")  # a caption's "where in the seed" prefix
_SETTINGS = re.compile(r" at (\d+)x(\d+), (\d+) samples per pixel\.")
_HEADER = "| scene | preview | what it shows |\n| --- | --- | --- |\n"


@dataclass(frozen=True)
class _Page:
    captions: dict[str, str]  # scene name -> its caption (the scene file's comment)
    settings: tuple[int, int, int] | None


@dataclass(frozen=True)
class Group:
    """One heading of a grouped gallery: a seed document's section and its scenes."""

    seed: str
    section: str
    scenes: dict[str, str]  # scene name -> where in the seed it comes from, in page order


def read_sections(path: str) -> list[Group]:
    """The groups of a sections file: ``[[group]]`` tables with ``seed``, ``section`` and a
    ``[group.scenes]`` table of scene name = "where in the seed". Raises
    :class:`RaytraceError` (one line, with the file) on anything else."""
    import tomllib

    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as exc:
        from .io.paths import os_reason
        raise RaytraceError(f"cannot read the sections file: {os_reason(exc)}", path) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RaytraceError(f"not valid TOML: {exc}", path) from None
    groups, seen = [], {}
    raw = data.get("group")
    if not isinstance(raw, list) or set(data) != {"group"}:
        raise RaytraceError("must hold only [[group]] tables (seed, section, scenes)", path)
    for k, g in enumerate(raw):
        field = f"group[{k}]"
        if not isinstance(g, dict) or set(g) != {"seed", "section", "scenes"}:
            raise RaytraceError("needs exactly the keys seed, section and scenes", path,
                                field=field)
        if not all(isinstance(g[key], str) and g[key].strip() for key in ("seed", "section")):
            raise RaytraceError("seed and section must be non-empty strings", path, field=field)
        scenes = g["scenes"]
        if not isinstance(scenes, dict) or not scenes or not all(
                isinstance(v, str) and v.strip() and "*" not in v for v in scenes.values()):
            raise RaytraceError('scenes must be a table of scene = "where in the seed" (text '
                                "without *)", path, field=f"{field}.scenes")
        for name in scenes:
            if name in seen:
                raise RaytraceError(f"{name} is listed twice (also in group[{seen[name]}])",
                                    path, field=f"{field}.scenes.{name}")
            seen[name] = k
        groups.append(Group(g["seed"].strip(), g["section"].strip(),
                            {n: v.strip().replace("|", "\\|") for n, v in scenes.items()}))
    return groups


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
    captions = {m.group(1): _WHERE.sub("", m.group(2)) for line in text.splitlines()
                if (m := _ROW.match(line))}
    m = _SETTINGS.search(text)
    return _Page(captions, tuple(int(v) for v in m.groups()) if m else None)


def _comment(path: str) -> str:
    """The scene's opening comment lines, joined, for the table."""
    comment = []
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("#").strip())
    return " ".join(comment).replace("|", "\\|")


def _row(name: str, caption: str, where: str | None) -> str:
    prefix = f"**{where}.** " if where else ""
    return f"| `{name}` | ![{name}]({name}.png) | {prefix}{caption} |"


def _page_text(captions: dict[str, str], groups: list[Group] | None, intro: str) -> str:
    if groups is None:
        return intro + "\n\n" + _HEADER + "\n".join(
            _row(n, captions[n], None) for n in sorted(captions)) + "\n"
    parts, placed, seed = [intro], set(), None
    for g in groups:
        names = [n for n in g.scenes if n in captions]
        if not names:
            continue
        if g.seed != seed:
            parts.append(f"## {g.seed}")
            seed = g.seed
        parts.append(f"### {g.section}\n\n" + _HEADER + "\n".join(
            _row(n, captions[n], g.scenes[n]) for n in names))
        placed.update(names)
    rest = sorted(set(captions) - placed)
    if rest:
        parts.append("## Other scenes\n\n" + _HEADER + "\n".join(
            _row(n, captions[n], None) for n in rest))
    return "\n\n".join(parts) + "\n"


def make_gallery(scenes: list[str], out: str, width: int, height: int, samples: int,
                 dask: str | None = None, sections: str | None = None) -> int:
    """Render ``scenes`` to ``out``/NAME.png and write ``out``/README.md; returns the number
    of rows on the page. Raises :class:`RaytraceError` before writing anything on bad input.
    ``dask``: render the scenes as tasks on that cluster (raytrace/distributed.py);
    ``sections``: a sections file grouping the rows by seed and section (:func:`read_sections`)."""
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
    groups = None if sections is None else read_sections(sections)
    loaded = {name: api.load_scene(path) for name, path in names.items()}  # every error first
    page_path = os.path.join(out, "README.md")
    page = _read_page(page_path)
    kept = {} if page is None else {n: c for n, c in page.captions.items() if n not in names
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
    captions = dict(kept)
    if dask is None:
        renders = ((name, api.render(scene, width, height, samples))
                   for name, scene in loaded.items())
    else:
        from .distributed import render_scenes
        renders = render_scenes(dask, names, width, height, samples)
    for name, image in renders:
        write_png(os.path.join(out, f"{name}.png"), image.rgb)
        captions[name] = _comment(names[name])
        print(f"{name}: {image.render_seconds:.2f} s", file=sys.stderr)
    grouping = "" if sections is None else f" --sections {sections}"
    intro = ("# Gallery\n\nEvery scene in `scenes/`, rendered by `raytrace gallery "
             f"scenes/*.toml -o {out}{grouping}` at {width}x{height}, {samples} samples per "
             "pixel." + ("" if sections is None else " Grouped by the seed document and "
                         "section each scene comes from; in bold, where in the seed, then the "
                         "scene file's own comment.") + f" {MARKER}")
    text = _page_text(captions, groups, intro)
    with atomic_target(page_path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8") as handle:
                handle.write(text)
        except OSError as exc:
            from .io.paths import os_reason
            raise OutputError(f"cannot write the page: {os_reason(exc)}", page_path) from None
    return len(captions)
