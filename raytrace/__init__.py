"""raytrace: exact ray tracing of algebraic surfaces of any degree.

>>> import raytrace
>>> scene = raytrace.load_scene("scenes/reducible_cubic.toml")
>>> image = raytrace.render(scene, width=160, height=120)
>>> image["Z"].shape
(120, 160)
"""

__version__ = "0.1.0"

from .api import Hits, intersect, load_scene, prepare, render  # noqa: E402
from .errors import RaytraceError, SceneError  # noqa: E402

__all__ = ["Hits", "RaytraceError", "SceneError", "__version__", "intersect", "load_scene",
           "prepare", "render"]
