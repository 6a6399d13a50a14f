"""Embree called from compiled kernels: the hull boxes as a robust Embree scene whose
``rtcIntersect1`` the patch walk calls once per hull box, inside Numba.

embreex's Python API traces a whole batch per call, so a walk that re-casts each ray past
every hull box it meets needed a Python loop around it: on the teapot about a third of the
render went to that loop and its array bookkeeping. The Embree library that embreex ships
(``embreex.libs``) is loaded with ctypes here instead; the scene is built through its C API,
and :func:`intersect1` calls ``rtcIntersect1`` through a function address passed in at run
time (an address compiled into the kernel would defeat Numba's on-disk cache).

Layout of ``RTCRayHit`` (embree4/rtcore_ray.h), in 4-byte words: org 0-2, tnear 3, dir 4-6,
time 7, tfar 8, mask 9, id 10, flags 11, Ng 12-14, u 15, v 16, primID 17, geomID 18,
instID 19 (and instPrimID 20 where built with instance arrays): 96 bytes, 16-byte aligned.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import hashlib
import os
import threading

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .. import jit as _jit  # noqa: F401  (chooses the Numba cache folder first)

_GEOMETRY_TRIANGLE = 0
_BUFFER_INDEX, _BUFFER_VERTEX = 0, 1
_FORMAT_UINT3, _FORMAT_FLOAT3 = 0x5003, 0x9003
_SCENE_FLAG_ROBUST = 1 << 2  # watertight: no leaks where two box faces meet
_BUILD_QUALITY_HIGH = 2
#: Words of one RTCRayHit, and the hit fields read back.
RAYHIT_WORDS = 32
W_TFAR, W_MASK, W_ID, W_FLAGS, W_PRIM, W_GEOM, W_INST = 8, 9, 10, 11, 17, 18, 19
INVALID_ID = 0xFFFFFFFF

_LIBRARY = None


def _library() -> ctypes.CDLL:
    """The Embree 4 library embreex ships (or one on the system's library path)."""
    global _LIBRARY
    if _LIBRARY is None:
        import embreex

        folder = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
        found = sorted(glob.glob(os.path.join(folder, "embreex.libs", "libembree4*"))
                       + glob.glob(os.path.join(folder, "embreex", ".dylibs", "libembree4*")))
        name = found[0] if found else ctypes.util.find_library("embree4")
        if not name:
            raise ImportError("cannot find the Embree 4 library that embreex installs; "
                              "reinstall it with: pip install --force-reinstall embreex")
        lib = ctypes.CDLL(name)
        vp = ctypes.c_void_p
        for fname, args, res in (
                ("rtcNewDevice", [ctypes.c_char_p], vp),
                ("rtcNewScene", [vp], vp),
                ("rtcSetSceneFlags", [vp, ctypes.c_int], None),
                ("rtcSetSceneBuildQuality", [vp, ctypes.c_int], None),
                ("rtcNewGeometry", [vp, ctypes.c_int], vp),
                ("rtcSetSharedGeometryBuffer", [vp, ctypes.c_int, ctypes.c_uint, ctypes.c_int,
                                                vp, ctypes.c_size_t, ctypes.c_size_t,
                                                ctypes.c_size_t], None),
                ("rtcCommitGeometry", [vp], None),
                ("rtcAttachGeometry", [vp, vp], ctypes.c_uint),
                ("rtcReleaseGeometry", [vp], None),
                ("rtcCommitScene", [vp], None),
                ("rtcReleaseScene", [vp], None),
                ("rtcReleaseDevice", [vp], None),
                ("rtcGetDeviceError", [vp], ctypes.c_int)):
            f = getattr(lib, fname)
            f.argtypes, f.restype = args, res
        _LIBRARY = lib
    return _LIBRARY


class EmbreeTriangles:
    """A robust Embree scene of one triangle mesh; ``scene`` and ``intersect`` are the
    addresses the kernels pass to :func:`intersect1`. Keeps the vertex and index buffers
    alive (Embree shares them)."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray) -> None:
        lib = _library()
        # Embree reads 16 bytes at the last vertex: one row of padding
        self._vertices = np.zeros((len(vertices) + 1, 3), dtype=np.float32)
        self._vertices[:-1] = vertices
        self._triangles = np.ascontiguousarray(triangles, dtype=np.uint32)
        self._device = lib.rtcNewDevice(None)
        if not self._device:
            raise RuntimeError("Embree could not create a device")
        self._scene = lib.rtcNewScene(self._device)
        lib.rtcSetSceneFlags(self._scene, _SCENE_FLAG_ROBUST)
        lib.rtcSetSceneBuildQuality(self._scene, _BUILD_QUALITY_HIGH)  # (traced many times)
        geometry = lib.rtcNewGeometry(self._device, _GEOMETRY_TRIANGLE)
        lib.rtcSetSharedGeometryBuffer(geometry, _BUFFER_VERTEX, 0, _FORMAT_FLOAT3,
                                       self._vertices.ctypes.data, 0, 12, len(vertices))
        lib.rtcSetSharedGeometryBuffer(geometry, _BUFFER_INDEX, 0, _FORMAT_UINT3,
                                       self._triangles.ctypes.data, 0, 12,
                                       len(self._triangles))
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometry(self._scene, geometry)
        lib.rtcReleaseGeometry(geometry)
        lib.rtcCommitScene(self._scene)
        error = lib.rtcGetDeviceError(self._device)
        if error:
            raise RuntimeError(f"Embree could not build the hull boxes (error {error})")
        self.scene = int(self._scene)
        self.intersect = ctypes.cast(lib.rtcIntersect1, ctypes.c_void_p).value
        self._lib = lib

    def __del__(self) -> None:
        lib = getattr(self, "_lib", None)
        if lib is not None:
            lib.rtcReleaseScene(self._scene)
            lib.rtcReleaseDevice(self._device)
            self._lib = None


_KEPT: list = []  # [(digest of a mesh, its EmbreeTriangles)]: the last mesh built
_KEPT_LOCK = threading.Lock()


def kept_triangles(vertices: np.ndarray, triangles: np.ndarray) -> EmbreeTriangles:
    """The Embree scene of the mesh, the one built last if it had the same vertices and
    triangles, else a new one (which is then kept instead): a scene rendered again, by
    benchmarks, animations that move the camera only, or the viewer, skips the BVH build (on
    the teapot 0.02 s a render). Keyed by a digest of the vertex and index bytes themselves,
    not by the arrays' identity, so a changed mesh can never meet a stale scene."""
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    t = np.ascontiguousarray(triangles, dtype=np.uint32)
    digest = hashlib.blake2b(repr((v.shape, t.shape)).encode())
    digest.update(v.tobytes())
    digest.update(t.tobytes())
    key = digest.digest()
    with _KEPT_LOCK:
        if _KEPT and _KEPT[0][0] == key:
            return _KEPT[0][1]
        scene = EmbreeTriangles(v, t)
        _KEPT[:] = [(key, scene)]
        return scene


@intrinsic
def intersect1(typingctx, function, scene, rayhit):
    """``rtcIntersect1(scene, rayhit, NULL)`` through the function address ``function``
    (all three arguments int64 addresses)."""
    if not all(isinstance(a, types.Integer) for a in (function, scene, rayhit)):
        return None

    def codegen(context, builder, signature, args):
        fn, sc, rh = args
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p, i8p])
        target = builder.inttoptr(fn, fnty.as_pointer())
        builder.call(target, [builder.inttoptr(sc, i8p), builder.inttoptr(rh, i8p),
                              ir.Constant(i8p, None)])
        return context.get_dummy_value()

    return types.void(function, scene, rayhit), codegen
