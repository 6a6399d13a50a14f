"""The Python API: load a scene, render it, intersect rays with it. The CLI is built on this."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from . import compile_share, config
from .arrays import SceneArrays
from .errors import RaytraceError
from .layout import C_FAR
from .notebook import RenderImage
from .scene.build import build_scene
from .scene.model import ParametricSurface, Scene
from .scene.parse import check_image_size
from .scene.parse import load_scene as _load_scene
from .tracer import kernels
from .tracer.exact import resolve_batch
from .tracer.pipeline import RenderResult, render_arrays
from .version import __version__


def load_scene(path: str | os.PathLike, parameters: Mapping[str, Fraction | int | str] | None
               = None) -> Scene:
    """Read and validate a TOML scene file (raises SceneError naming file, line and field), or
    a CAD file (.step .stp .iges .igs .3dm: its faces framed by a default camera and lights).

    ``parameters`` override the values its ``[parameters]`` table declares, e.g.
    ``{"t": Fraction(1, 4)}`` (exact: see raytrace/scene/parameters.py)."""
    from .scene.parse_cad import cad_kind, load_cad_scene
    if cad_kind(os.fspath(path)):  # (a CAD file has no parameters)
        return load_cad_scene(os.fspath(path), progress=sys.stderr.isatty())
    return _load_scene(os.fspath(path), parameters)


def _check_override(name: str, value: int | None, maximum: int) -> None:
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise RaytraceError(f"{name} must be a whole number, not {value!r}")
    if not 1 <= value <= maximum:
        raise RaytraceError(f"{name} must be between 1 and {maximum}, not {value}")


def prepare(scene: Scene | str | os.PathLike, width: int | None = None,
            height: int | None = None, samples: int | None = None,
            max_memory: int = config.DEFAULT_MAX_IMAGE_BYTES, *,
            stream: bool = False) -> SceneArrays:
    """Validate overrides and build the kernel arrays of ``scene``. ``stream``: the image
    will be written band by band (io/exr.py BandWriter), so only a band must fit in
    ``max_memory``, not the whole image."""
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    _check_override("width", width, 1 << 20)
    _check_override("height", height, 1 << 20)
    patches = [s for s in scene.surfaces if isinstance(s, ParametricSurface)]
    if patches:  # (a cold cache: a helper process compiles half of the patch kernels)
        compile_share.start("patches", {"trims": any(s.loops for s in patches)})
    _check_override("samples", samples, config.MAX_SAMPLES)
    w = width or scene.image.width
    h = height or scene.image.height
    message = check_image_size(w, h, max_memory, stream)
    if message:
        raise RaytraceError(message)
    return build_scene(scene, w, h, samples)


def render(scene: Scene | str | os.PathLike, width: int | None = None,
           height: int | None = None, samples: int | None = None, *,
           threads: int | None = None, progress: bool = False,
           max_memory: int = config.DEFAULT_MAX_IMAGE_BYTES) -> RenderImage:
    """Render ``scene``; returns ``{channel: (height, width) float32 array}``, a
    :class:`RenderImage` that also shows itself in Jupyter (raytrace/notebook.py).

    Channels: R G B A, Z (ray distance, inf on a miss), N.X N.Y N.Z (unit normal towards
    f > 0), P.X P.Y P.Z (hit point), id.surface (-1 on a miss), diag.roots (distinct real
    roots on the pixel-centre ray). ``width``/``height``/``samples`` override the scene's.
    """
    arrays = prepare(scene, width, height, samples, max_memory)
    return RenderImage.wrap(render_arrays(arrays, threads=threads, progress=progress),
                            arrays.samples)


@dataclass(frozen=True)
class Hits:
    """Closest hits of a batch of rays (n rays)."""

    t: np.ndarray  # float64 (n,), inf on a miss
    surface: np.ndarray  # int64 (n,), -1 on a miss
    normal: np.ndarray  # float64 (n, 3), unit: towards f > 0, or S_u x S_v on a patch; 0 on a miss
    roots: np.ndarray  # int64 (n,), distinct real roots on the ray in (tmin, tmax] of the
    # algebraic surfaces (patches have no polynomial: a ray that only meets patches counts 0)
    factor: np.ndarray  # int64 (n,), index of the traced factor hit within its surface, -1
    uv: np.ndarray | None = None  # float64 (n, 2), patch parameters of patch hits (else 0)
    patch: np.ndarray | None = None  # int64 (n,), patch number within its surface, else -1
    undecided: np.ndarray | None = None  # int64 (n,), patch cells the fallback left undecided
    resolved: np.ndarray | None = None  # bool (n,), re-solved exactly (double precision could
    # not decide the algebraic hit: tracer/exact.py)
    in_band: np.ndarray | None = None  # bool (n,), a patch hit decided in the band: the ray
    # passes within config.PATCH_BAND of the scene size of the surface there (tracer/patch_cells)

    @property
    def hit(self) -> np.ndarray:
        return self.surface >= 0


def intersect(scene: Scene | SceneArrays | str | os.PathLike, origins, directions,
              tmin: float | np.ndarray = 0.0, tmax: float | np.ndarray = np.inf) -> Hits:
    """Closest hits of rays ``origins + t * directions`` for t in (tmin, tmax].

    ``t`` is in units of the given direction (not normalized here). Without ``tmax`` the
    whole ray is searched: each algebraic surface's polynomial along the ray bounds its own
    roots (tracer/roots.py: root_bound); only where that bound fails (a leading coefficient
    rounding cannot tell from zero) does an unclipped search stop at the camera's far.
    """
    arrays = scene if isinstance(scene, SceneArrays) else prepare(scene)
    if np.iscomplexobj(origins) or np.iscomplexobj(directions):  # (numpy drops the imaginary
        raise ValueError("origins and directions must be real")  # part with a warning)
    o = np.ascontiguousarray(origins, dtype=np.float64)
    d = np.ascontiguousarray(directions, dtype=np.float64)
    if o.ndim == 1:
        o = o[None, :]
    if d.ndim == 1:
        d = d[None, :]
    if o.shape[-1] != 3 or d.shape[-1] != 3 or o.ndim != 2 or d.ndim != 2:
        raise ValueError("origins and directions must be (n, 3) arrays")
    o, d = np.broadcast_arrays(o, d)
    o, d = np.ascontiguousarray(o), np.ascontiguousarray(d)
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
        raise ValueError("origins and directions must be finite")
    if o.size and np.max(np.abs(o)) > config.MAX_COORDINATE:
        # (as the scene's vectors: from 1e20 a unit sphere is thinner than the spacing of t's
        # doubles there, and the ray was a certain miss)
        raise ValueError(f"an origin is beyond {config.MAX_COORDINATE:g} of the scene's origin, "
                         "more than double precision can trace; rescale the scene")
    if np.any(np.all(d == 0, axis=1)):
        raise ValueError("a direction is the zero vector")
    n = o.shape[0]
    far = arrays.camera[C_FAR]
    # the kernels work in unit directions (a direction of 1e-200 made the interval 1e203 long
    # and the ray polynomial overflow); t is converted back to the caller's units at the end
    scale = np.max(np.abs(d), axis=1)
    length = np.linalg.norm(d / scale[:, None], axis=1) * scale
    with np.errstate(all="ignore"):  # (a hit's t in the caller's units must be a double)
        representable = (length > 0) & np.isfinite(length) & np.isfinite(far / length)
    if not np.all(representable):
        raise ValueError("a direction's length underflows or overflows double precision")
    d = d / length[:, None]
    lo = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (n,)) * length
    hi = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (n,)) * length
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):  # (a NaN bound was a silent miss)
        raise ValueError("tmin and tmax must be numbers, not NaN")
    # (an infinite tmax stays infinite: each surface's polynomial bounds its own roots)
    t = np.empty(n)
    poly = np.empty(n, dtype=np.int64)
    normal = np.empty((n, 3))
    roots = np.empty(n, dtype=np.int64)
    doubt = np.zeros(n, dtype=np.bool_)
    kernels.intersect_rays(o, d, lo, hi, kernels.scene_record(arrays), True, t, poly, normal,
                           roots, doubt)
    resolve_batch(arrays, o, d, lo, hi, t, poly, normal, doubt)
    if arrays.poly_surface.size:
        surface = np.where(poly >= 0, arrays.poly_surface[np.maximum(poly, 0)], -1)
        first = arrays.surf_poly_start[np.maximum(surface, 0)]
        factor_index = np.where(poly >= 0, poly - first, -1)
    else:  # patches only
        surface = np.full(n, -1, dtype=np.int64)
        factor_index = surface.copy()
    uv = np.zeros((n, 2))
    patch = np.full(n, -1, dtype=np.int64)
    undecided = np.zeros(n, dtype=np.int64)
    in_band = np.zeros(n, dtype=np.bool_)
    if arrays.patches is not None:
        tracer = patch_tracer(arrays)
        ph = tracer.query(o, d, lo, np.minimum(t, hi))
        p_normal, p_uv, p_patch, _ = tracer.details(ph)
        won = ph.sub >= 0
        pa = arrays.patches
        t[won] = ph.t[won]
        surface[won] = pa.surf_index[pa.piece_surface[pa.sub_piece[ph.sub[won]]]]
        normal[won] = p_normal[won]
        factor_index[won] = -1
        uv[won] = p_uv[won]
        patch[won] = p_patch[won]
        undecided = ph.undecided
        in_band = won & (ph.in_band > 0)
    t = t / length  # (inf stays inf)
    return Hits(t=t, surface=surface, normal=normal, roots=roots, factor=factor_index, uv=uv,
                patch=patch, undecided=undecided, resolved=doubt, in_band=in_band)


def patch_tracer(arrays: SceneArrays):
    """The Embree-backed patch tracer of ``arrays`` (built once, kept with the arrays)."""
    from .tracer.patch_walk import PatchTracer

    tracer = getattr(arrays, "_patch_tracer", None)
    if tracer is None:
        tracer = PatchTracer(arrays.patches)
        arrays._patch_tracer = tracer
    return tracer


def show(scene, width: int | None = None, height: int | None = None,
         samples: int | None = None, channel: str | None = None,
         cmap: str | Callable[[np.ndarray], np.ndarray] | None = None, *,
         threads: int | None = None) -> None:
    """Render ``scene`` (a path or a Scene) and display it (or ``channel``) in Jupyter."""
    render(scene, width, height, samples, threads=threads).show(channel, cmap)


__all__ = ["Hits", "RenderImage", "RenderResult", "Scene", "__version__", "intersect",
           "load_scene", "prepare", "render", "show"]
