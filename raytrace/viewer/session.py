"""One viewed scene file: loaded, reloaded when it changes, rendered for the page, saved.

Nothing here knows HTTP (raytrace/viewer/app.py does); every method is a plain call, so the
viewer's logic is tested without a browser too.
"""

from __future__ import annotations

import json
import os
import re
import threading
import time
from dataclasses import dataclass
from fractions import Fraction

from .. import __version__
from ..errors import RaytraceError
from ..scene.model import Camera, Scene
from ..scene.parameters import Parameter
from . import controls

#: The coarse picture (while the mouse drags) has 1/COARSE of the full width and height.
COARSE = 4


@dataclass(frozen=True)
class Frame:
    """A rendered picture for the page and what the status line shows."""

    png: bytes
    info: dict


class Session:
    """The scene file at ``path``, its latest good Scene, and the latest error."""

    def __init__(self, path: str, width: int | None = None, height: int | None = None,
                 threads: int | None = None) -> None:
        self.path = path
        self.width, self.height, self.threads = width, height, threads
        self.scene: Scene | None = None
        self.text = ""
        self.error: str | None = None
        self.generation = 0  # +1 at every change of the file (scene or error)
        self._stamp: tuple | None = None
        self._lock = threading.Lock()  # one load or render at a time (Numba's thread pool)
        self.reload_if_changed()

    def _file_stamp(self) -> tuple | None:
        try:
            st = os.stat(self.path)
        except OSError:
            return None
        return (st.st_mtime_ns, st.st_size, st.st_ino)

    def reload_if_changed(self) -> bool:
        """Re-read the file if it changed since the last look; returns whether it did."""
        from ..scene.parse import parse_scene_text, read_scene_file
        stamp = self._file_stamp()
        if stamp == self._stamp and self._stamp is not None:
            return False
        with self._lock:
            self._stamp = stamp
            try:
                text = read_scene_file(self.path)  # (one read: parameters re-read this text)
                scene = parse_scene_text(text, self.path)
            except RaytraceError as exc:
                self.error = str(exc)
            else:
                self.scene, self.text, self.error = scene, text, None
            self.generation += 1
        return True

    def state(self) -> dict:
        """What the page needs: sliders, the file's view values, the error if any."""
        self.reload_if_changed()
        scene = self.scene
        stem = os.path.splitext(os.path.basename(self.path))[0]
        return {"path": self.path, "generation": self.generation, "error": self.error,
                "sliders": [s.to_json() for s in controls.sliders(scene, self.text)]
                if scene else [],
                "values": controls.view_values(scene) if scene else {},
                "frame": controls.Orbit.of(scene.camera).frame() if scene else None,
                "projection": scene.camera.projection if scene else None,
                "view_height": scene.camera.height if scene else None,
                "size": list(self.size()) if scene else None, "coarse": COARSE,
                "save_as": [f"{stem}-view.toml", f"{stem}-view.exr"],
                "version": __version__}

    def size(self) -> tuple[int, int]:
        assert self.scene is not None
        return (self.width or self.scene.image.width, self.height or self.scene.image.height)

    def _scene(self, values: dict) -> Scene:
        if self.scene is None:
            raise RaytraceError(self.error or "no scene loaded")
        return controls.apply(self.scene, values, self.text)

    def render(self, values: dict, quality: str = "full") -> Frame:
        """The scene seen as ``values`` say, at ``quality`` "coarse" or "full"."""
        from .. import api
        from ..io.png import png_bytes, srgb8
        if quality not in ("coarse", "full"):
            raise RaytraceError(f"quality must be coarse or full, not {quality!r}")
        start = time.perf_counter()
        with self._lock:
            scene = self._scene(values)
            w, h = self.size()
            samples = None
            if quality == "coarse":
                w, h, samples = max(8, w // COARSE), max(6, h // COARSE), 1
            image = api.render(scene, w, h, samples, threads=self.threads)
        png = png_bytes(srgb8(image.rgb), level=1)  # (level 1: a third of level 6's time)
        info = {"quality": quality, "width": w, "height": h, "samples": image.samples,
                "render_seconds": round(image.render_seconds, 4),
                "compile_seconds": round(image.compile_seconds, 3),
                "seconds": round(time.perf_counter() - start, 4),
                "generation": self.generation, **image.diagnostics(),
                "parameters": {controls.PARAMETER + name: controls.format_exact(value)
                               for name, value in scene.parameters}}
        return Frame(png, info)

    def save(self, values: dict, scene_out: str | None, exr_out: str | None) -> list[str]:
        """Write the current view as a scene file (the file's text with a new [camera] and
        [parameters] of the view's values) and/or an EXR at full size; relative names are
        relative to the scene's folder."""
        from .. import api
        from ..io.exr import write_exr
        from ..io.paths import atomic_target, check_output_path
        from ..scene.parse import parse_scene_text
        folder = os.path.dirname(os.path.abspath(self.path))
        written = []
        with self._lock:
            scene = self._scene(values)
            targets = {}
            for key, name, suffix in (("scene", scene_out, ".toml"), ("exr", exr_out, ".exr")):
                if name:
                    target = os.path.join(folder, name)
                    check_output_path(target, (suffix,), f"saved {key}", inputs=(self.path,))
                    targets[key] = target
            if not targets:
                raise RaytraceError("give a scene file name or an EXR name to save")
            if "scene" in targets:
                text = replace_camera(self.text, scene.camera)
                if scene.parameters:
                    text = replace_parameters(text, controls.declared_parameters(
                        self.text, self.path), dict(scene.parameters))
                check = parse_scene_text(text, targets["scene"])  # the same checks as a file
                if check.camera != scene.camera:
                    raise RaytraceError("the saved scene would not read back with this camera "
                                        "(is the camera given outside a [camera] table?)",
                                        self.path)
                if check.parameters != scene.parameters:
                    raise RaytraceError("the saved scene would not read back with these "
                                        "parameter values (are they given outside a "
                                        "[parameters] table?)", self.path)
            if "exr" in targets:
                w, h = self.size()
                image = api.render(scene, w, h, threads=self.threads)
            if "scene" in targets:
                with atomic_target(targets["scene"]) as tmp, \
                        open(tmp, "w", encoding="utf-8") as out:
                    out.write(text)
                written.append(targets["scene"])
            if "exr" in targets:
                settings = {"width": w, "height": h, "samples": image.samples}
                write_exr(targets["exr"], image, {
                    "Software": f"raytrace {__version__}", "raytrace:version": __version__,
                    "raytrace:scene": os.path.abspath(targets.get("scene", self.path)),
                    "raytrace:settings": json.dumps(settings, sort_keys=True),
                    "raytrace:render_seconds": float(image.render_seconds)})
                written.append(targets["exr"])
        return written


_HEADER = re.compile(r"^\s*\[")
_CAMERA = re.compile(r"^\s*\[\s*camera\s*\]\s*(#.*)?$")
_PARAMETERS = re.compile(r"^\s*\[\s*parameters\s*(\.[^\]]*)?\]\s*(#.*)?$")


def camera_toml(camera: Camera) -> str:
    """A [camera] table of ``camera`` (numbers written with repr: they read back exactly)."""
    def vec(v) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    lines = ["[camera]", f"position = {vec(camera.position)}",
             f"look_at = {vec(camera.look_at)}", f"up = {vec(camera.up)}",
             f"fov = {float(camera.fov)!r}", f'projection = "{camera.projection}"',
             f"height = {float(camera.height)!r}"]
    for key in ("near", "far"):
        if getattr(camera, key) is not None:
            lines.append(f"{key} = {float(getattr(camera, key))!r}")
    return "\n".join(lines) + "\n"


def replace_camera(text: str, camera: Camera) -> str:
    """``text`` with its [camera] table replaced by ``camera``'s (or one added first); the
    rest of the file, comments included, is kept as written."""
    return _replace_tables(text, _CAMERA, camera_toml(camera))


def toml_exact(value: Fraction) -> str:
    """An exact rational as a TOML value the parameter reader reads back exactly: an integer,
    a decimal (when its shortest double literal is the value itself) or a string "p/q"."""
    if value.denominator == 1 and abs(value.numerator) < 2**63:
        return str(value.numerator)
    if value.denominator != 1 and Fraction(repr(float(value))) == value:
        return repr(float(value))
    return f'"{value.numerator}/{value.denominator}"'


def parameters_toml(declared: dict[str, Parameter], values: dict[str, Fraction]) -> str:
    """A [parameters] table giving each parameter its value in ``values``: the default of a
    ranged one (its from and to kept), the value of the others."""
    lines = ["[parameters]"]
    for name, p in declared.items():
        value = toml_exact(values.get(name, p.default))
        if p.start is None:
            lines.append(f"{name} = {value}")
        else:
            lines.append(f"{name} = {{ from = {toml_exact(p.start)}, to = "
                         f"{toml_exact(p.end)}, default = {value} }}")
    return "\n".join(lines) + "\n"


def replace_parameters(text: str, declared: dict[str, Parameter],
                       values: dict[str, Fraction]) -> str:
    """``text`` with its [parameters] table (and any [parameters.NAME] tables) replaced by
    :func:`parameters_toml`; the rest of the file is kept as written."""
    return _replace_tables(text, _PARAMETERS, parameters_toml(declared, values))


def _replace_tables(text: str, header: re.Pattern, new: str) -> str:
    """``text`` with the tables whose header matches ``header`` removed and ``new`` written
    where the first one was (or first in the file)."""
    lines = text.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if header.match(line)]
    if not starts:
        return new + "\n" + text
    out, i = [], 0
    for start in starts:
        if start < i:
            continue
        end = next((j for j in range(start + 1, len(lines)) if _HEADER.match(lines[j])),
                   len(lines))
        while end > start + 1 and (not lines[end - 1].strip()
                                   or lines[end - 1].lstrip().startswith("#")):
            end -= 1  # (blank lines and the next table's comment stay with the next table)
        out.extend(lines[i:start])
        if start == starts[0]:
            out.append(new)
        i = end
    out.extend(lines[i:])
    return "".join(out)
