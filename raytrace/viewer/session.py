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

from .. import __version__
from ..errors import RaytraceError
from ..scene.model import Camera, Scene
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
        from .. import api
        stamp = self._file_stamp()
        if stamp == self._stamp and self._stamp is not None:
            return False
        with self._lock:
            self._stamp = stamp
            try:
                scene = api.load_scene(self.path)
                with open(self.path, encoding="utf-8") as handle:
                    text = handle.read()
            except RaytraceError as exc:
                self.error = str(exc)
            except OSError as exc:  # (vanished between the two reads)
                self.error = f"{self.path}: cannot read the scene file: {exc.strerror}"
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
                "sliders": [s.to_json() for s in controls.sliders(scene)] if scene else [],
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
        return controls.apply(self.scene, values)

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
                "generation": self.generation, **image.diagnostics()}
        return Frame(png, info)

    def save(self, values: dict, scene_out: str | None, exr_out: str | None) -> list[str]:
        """Write the current view as a scene file (the file's text with a new [camera]) and/or
        an EXR at full size; relative names are relative to the scene's folder."""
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
                check = parse_scene_text(text, targets["scene"])  # the same checks as a file
                if check.camera != scene.camera:
                    raise RaytraceError("the saved scene would not read back with this camera "
                                        "(is the camera given outside a [camera] table?)",
                                        self.path)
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
    lines = text.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if _CAMERA.match(line)), None)
    new = camera_toml(camera)
    if start is None:
        return new + "\n" + text
    end = next((i for i in range(start + 1, len(lines)) if _HEADER.match(lines[i])),
               len(lines))
    while end > start + 1 and (not lines[end - 1].strip()
                               or lines[end - 1].lstrip().startswith("#")):
        end -= 1  # (blank lines and the next table's comment stay with the next table)
    return "".join(lines[:start]) + new + "".join(lines[end:])
