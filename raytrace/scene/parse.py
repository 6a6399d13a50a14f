"""TOML scene file -> :class:`Scene`, validating every value and naming its file and line.

This module never imports Numba or the render code: parsing is plain Python over ``tomllib``.
Unknown keys are errors (with the nearest known key suggested), as pbrt's ``ReportUnused``.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from .. import config
from ..errors import SceneError
from .model import Camera, ImageSettings, Light, Scene, register_toml_reader
from .parameters import bind as bind_parameters
from .reader import Context, Table, type_name
from .surface_types import SURFACE_TYPES, Surface
from .toml_lines import nesting_depth

# -- sections -----------------------------------------------------------------------------------

# Narrower than this, neighbouring pixels' ray directions differ by less than a few hundred
# units in the last place of a double even at 16k pixels across, so the picture degenerates
# to one colour: refuse it rather than draw that.
MIN_FOV_DEGREES = 1e-6

def _camera(ctx: Context, data: Any) -> Camera:
    t = Table(ctx, data, ("camera",), ("position", "look_at", "up", "fov", "projection",
                                        "height", "near", "far"))
    d = Camera()
    cam = Camera(
        position=t.vec3("position", list(d.position)),
        look_at=t.vec3("look_at", list(d.look_at)),
        up=t.vec3("up", list(d.up), nonzero=True),
        fov=t.number("fov", d.fov, minimum=0, maximum=180, exclusive_min=True,
                     exclusive_max=True),
        projection=t.string("projection", d.projection, choices=("perspective", "orthographic")),
        height=t.number("height", d.height, minimum=0, exclusive_min=True),
        near=t.number("near", None, minimum=0, exclusive_min=True),
        far=t.number("far", None, minimum=0, exclusive_min=True),
    )
    if cam.fov < MIN_FOV_DEGREES:
        raise t.error("fov", f"{cam.fov:g} degrees is too narrow to resolve in double precision "
                             f"(at least {MIN_FOV_DEGREES:g}); move the camera closer instead")
    view = [b - a for a, b in zip(cam.position, cam.look_at)]
    length = math.hypot(*view)  # (hypot: no underflow or overflow of the squares)
    if length == 0:
        raise t.error("look_at", "is the same point as camera.position; the camera needs "
                                 "a direction to look in")
    up_len = math.hypot(*cam.up)
    cross = (view[1] * cam.up[2] - view[2] * cam.up[1], view[2] * cam.up[0] - view[0] *
             cam.up[2], view[0] * cam.up[1] - view[1] * cam.up[0])
    if math.hypot(*cross) <= 1e-9 * length * up_len:
        raise t.error("up", f"{list(cam.up)} is parallel to the view direction "
                            f"look_at - position; choose an up vector across it, e.g. "
                            f"[0, 0, 1] or [0, 1, 0]")
    if cam.near is not None and cam.far is not None and cam.near >= cam.far:
        raise t.error("far", f"must be greater than camera.near ({cam.near:g})")
    return cam


def check_image_size(width: int, height: int,
                     max_bytes: int = config.DEFAULT_MAX_IMAGE_BYTES,
                     stream: bool = False) -> str | None:
    """A message if the image buffers would not fit in ``max_bytes``; None if they fit.
    ``stream``: the image is written band by band (stream_rows), so one band must fit."""
    if width * height > config.MAX_IMAGE_PIXELS:
        return (f"a {width}x{height} image has more than the {config.MAX_IMAGE_PIXELS:.3g} "
                f"pixels (65536^2) a render allows: its EXR could take "
                f"{width * height * 56 / 2**30:.0f} GiB before compression")
    if stream:
        if stream_rows(width, height, max_bytes) >= 1:
            return None
        need = width * config.IMAGE_BYTES_PER_PIXEL
        return (f"even one row of a {width}-pixel-wide image needs {_bytes(need)} of "
                f"buffers, more than the limit of {_bytes(max_bytes)}; raise it with "
                f"--max-memory")
    need = width * height * config.IMAGE_BYTES_PER_PIXEL
    if need > max_bytes:
        return (f"a {width}x{height} image needs {_bytes(need)} of buffers, more than "
                f"the limit of {_bytes(max_bytes)}; render smaller or raise the limit "
                f"with --max-memory")
    return None


def _bytes(n: float) -> str:
    """A size in the largest binary unit it fills (--max-memory 1k printed "0.0 MiB")."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} bytes"


def stream_rows(width: int, height: int, max_bytes: int = config.DEFAULT_MAX_IMAGE_BYTES,
                in_flight: int = 1) -> int:
    """Rows per band of a streamed render whose ``in_flight`` bands (rendering, or arrived
    and waiting for the rows above them) together fit in ``max_bytes``, each at most
    config.STREAM_BAND_BYTES; 0 if not even one row fits."""
    budget = min(max_bytes, in_flight * config.STREAM_BAND_BYTES)
    rows = min(height, budget // (max(1, in_flight) * width * config.IMAGE_BYTES_PER_PIXEL))
    return rows - rows % 16 if 16 <= rows < height else rows


def _image(ctx: Context, data: Any) -> ImageSettings:
    t = Table(ctx, data, ("image",), ("width", "height", "samples", "background"))
    d = ImageSettings()
    image = ImageSettings(
        width=t.integer("width", d.width, minimum=1, maximum=1 << 20),
        height=t.integer("height", d.height, minimum=1, maximum=1 << 20),
        samples=t.integer("samples", d.samples, minimum=1, maximum=config.MAX_SAMPLES),
        background=t.color("background", list(d.background)),
    )
    message = check_image_size(image.width, image.height, stream=True)  # (render streams it)
    if message:
        raise t.error("width", message)
    return image


def _light(ctx: Context, data: Any, index: int) -> Light:
    path = ("light", index)
    if not isinstance(data, dict):
        raise ctx.error(path, f"must be a table, not {type_name(data)}")
    kinds = ("point", "directional", "ambient")
    kind_table = Table(ctx, {"type": data.get("type", "point")}, path, ("type",))
    kind = kind_table.string("type", choices=kinds)
    keys = {"point": ("type", "position", "color", "intensity", "shadows"),
            "directional": ("type", "direction", "color", "intensity", "shadows"),
            "ambient": ("type", "color", "intensity")}[kind]
    t = Table(ctx, data, path, keys)
    d = Light(kind)
    return Light(
        kind=kind,
        position=t.vec3("position") if kind == "point" else d.position,
        direction=t.vec3("direction", nonzero=True) if kind == "directional" else d.direction,
        color=t.color("color", list(d.color)),
        intensity=t.number("intensity", d.intensity, minimum=0),
        shadows=t.boolean("shadows", True) if kind != "ambient" else False,
    )




def _surface(ctx: Context, data: Any, index: int) -> Surface:
    """One [[surface]] table, read by its type's entry in ``surface_types.SURFACE_TYPES``."""
    path = ("surface", index)
    if not isinstance(data, dict):
        raise ctx.error(path, f"must be a table, not {type_name(data)}")
    kind = Table(ctx, {"type": data.get("type", "algebraic")}, path, ("type",)).string(
        "type", choices=tuple(SURFACE_TYPES))
    entry = SURFACE_TYPES[kind]
    return entry.read(ctx, Table(ctx, data, path, entry.keys))


def _array_of_tables(ctx: Context, top: dict, key: str) -> list:
    value = top.get(key, [])
    if isinstance(value, dict):
        raise ctx.error((key,), f"write [[{key}]] (an array of tables), not [{key}]")
    if not isinstance(value, list):
        raise ctx.error((key,), f"must be a list of [[{key}]] tables, not {type_name(value)}")
    return value


def parse_scene_text(text: str, path: str = "<string>",
                     parameters: Mapping[str, Fraction | int | str] | None = None) -> Scene:
    """Parse scene TOML ``text``; ``path`` is used in error messages. ``parameters`` override
    the values the scene's ``[parameters]`` declare (scene/parameters.py)."""
    text = text.removeprefix("\ufeff")  # a byte-order mark: allowed, and says nothing
    depth, line = nesting_depth(text)
    if depth > config.MAX_TOML_NESTING:
        raise SceneError(f"arrays or tables nested {depth} deep (at most "
                         f"{config.MAX_TOML_NESTING})", path, line)
    try:
        top = tomllib.loads(text)
    except ValueError as exc:  # (an integer of more than 4300 digits is a bare ValueError)
        if not isinstance(exc, tomllib.TOMLDecodeError):
            raise SceneError(f"TOML value out of range: {str(exc).split(';')[0]}; write "
                             "long numbers in a coefficient string with an exponent, e.g. "
                             '"1e400"', path) from None
        raise _syntax_error(exc, path) from None
    ctx = Context(path, text)
    Table(ctx, top, (), ("camera", "image", "light", "surface", "parameters", "animation"))
    top, values = bind_parameters(top, ctx.error, parameters)
    camera = _camera(ctx, top.get("camera", {}))
    image = _image(ctx, top.get("image", {}))
    ctx.view = (camera, image)  # (overlay sizes in pixels)
    lights = tuple(_light(ctx, d, i) for i, d in enumerate(_array_of_tables(ctx, top, "light")))
    ambient = [lt for lt in lights if lt.kind == "ambient"] or [Light("ambient", intensity=0.1)]
    ctx.ambient = tuple(sum(lt.intensity * lt.color[c] for lt in ambient) for c in range(3))
    surfaces = tuple(_surface(ctx, d, i)
                     for i, d in enumerate(_array_of_tables(ctx, top, "surface")))
    # (a CAD file's entry reads one surface per face)
    surfaces = tuple(f for s in surfaces for f in (s if isinstance(s, tuple) else (s,)))
    if not surfaces:
        raise SceneError("the scene has no [[surface]]; add one, e.g. [[surface]] "
                         "equation = \"x^2 + y^2 + z^2 - 1\"", path)
    if not lights:  # a sensible default: a light over the camera's shoulder
        lights = (Light("point", position=_over_shoulder(camera)),)
    if not any(light.kind == "ambient" for light in lights):
        lights = lights + (Light("ambient", intensity=0.1),)
    return Scene(path=path, camera=camera, image=image, lights=lights, surfaces=surfaces,
                 parameters=tuple(values.items()))


def _syntax_error(exc: ValueError, path: str) -> SceneError:
    message = str(exc)
    m = re.search(r"\(at line (\d+), column (\d+)\)", message)
    line = int(m.group(1)) if m else None
    if m:
        message = message[:m.start()].rstrip() + f" (column {m.group(2)})"
    return SceneError(f"TOML syntax error: {message}", path, line)


def _over_shoulder(camera: Camera) -> tuple:
    view = [b - a for a, b in zip(camera.position, camera.look_at)]
    dist = math.hypot(*view)
    up_len = math.hypot(*camera.up)  # (sqrt of the sum of squares: 0 for up = [0, 0, 1e-300])
    return tuple(p + 0.5 * dist * u / up_len for p, u in zip(camera.position, camera.up))


def load_scene(path: str, parameters: Mapping[str, Fraction | int | str] | None = None
               ) -> Scene:
    """Read and validate the scene file at ``path`` (``parameters``: see parse_scene_text).

    Raises :class:`raytrace.errors.SceneError` with file, line and field on any problem.
    """
    return parse_scene_text(read_scene_file(path), path, parameters)


def read_scene_file(path: str) -> str:
    """The text of the scene file at ``path``: a regular UTF-8 file within the size limit."""
    import os
    import stat
    try:  # a FIFO or a device would block or never end: only regular files are read
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
            raise SceneError("is not a regular file (a pipe or a device?); give a scene file",
                             path)
    except OSError:
        pass  # (open() below names the reason)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(config.MAX_SCENE_BYTES + 1)
    except FileNotFoundError:
        raise SceneError("no such scene file; check the path", path) from None
    except IsADirectoryError:
        raise SceneError("is a folder, not a scene file", path) from None
    except OSError as exc:
        raise SceneError(f"cannot read the scene file: {exc.strerror}", path) from None
    if len(raw) > config.MAX_SCENE_BYTES:
        raise SceneError(f"scene file is larger than {config.MAX_SCENE_BYTES >> 20} MiB (reading "
                         "TOML takes about a second per MiB); split large nets or meshes into "
                         "several surfaces, or raise config.MAX_SCENE_BYTES", path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise SceneError("scene file is not UTF-8 text", path, line) from None
    return text


register_toml_reader(parse_scene_text)
