"""raytrace: exact ray tracing of algebraic surfaces of any degree.

>>> import raytrace
>>> scene = raytrace.load_scene("scenes/figure_1.toml")
>>> image = raytrace.render(scene, width=160, height=120)
>>> image["Z"].shape
(120, 160)

The API is imported lazily, so that ``import raytrace.scene.parse`` (the parser alone) does not
load Numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import RaytraceError, SceneError
from .version import __version__

_API = ("Hits", "RenderImage", "Scene", "intersect", "load_scene", "prepare", "render", "show")

if TYPE_CHECKING:
    from .api import (  # noqa: F401
        Hits,
        RenderImage,
        Scene,
        intersect,
        load_scene,
        prepare,
        render,
        show,
    )


def __getattr__(name: str):
    if name in _API:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'raytrace' has no attribute {name!r}")


__all__ = ["Hits", "RaytraceError", "RenderImage", "Scene", "SceneError", "__version__",
           "intersect", "load_scene", "prepare", "render", "show"]
