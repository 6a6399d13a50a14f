"""Where Numba caches compiled kernels: a folder keyed by a hash of every kernel source.

Numba's on-disk cache keys each function on its own file's timestamp only; it does not see
changes in the modules that function calls. After an upgrade that changed the solver but not
the tracer, it would load the tracer's stale machine code, linked to the old solver. So the
cache lives in ``<NUMBA_CACHE_DIR or ~/.cache/raytrace>/numba-<hash of the kernel sources>``:
any change to any kernel module (or to the constants they compile in) starts a fresh cache.

Every module that defines ``@njit(cache=True)`` functions imports this module first.
"""

from __future__ import annotations

import hashlib
import os

from numba.core import config as numba_config

_PACKAGE = os.path.dirname(os.path.abspath(__file__))
#: The modules whose code or constants end up in compiled kernels.
KERNEL_SOURCES = ("config.py", "layout.py", "solvers/sturm.py", "geometry/implicit.py",
                  "geometry/clip.py", "geometry/bvh.py", "tracer/roots.py",
                  "tracer/borrow.py",
                  "tracer/region.py", "tracer/kernels.py", "tracer/patch_kernels.py")


def kernel_hash() -> str:
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        with open(os.path.join(_PACKAGE, name), "rb") as handle:
            digest.update(name.encode() + b"\0" + handle.read())
    return digest.hexdigest()[:16]


def cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "raytrace")
    return os.path.join(base, f"numba-{kernel_hash()}")


numba_config.CACHE_DIR = cache_dir()


def is_cached(*functions: str) -> bool:
    """Whether Numba's cache holds compiled code for every ``module.function`` named (e.g.
    ``"kernels.render_rows"``): if not, the next render compiles them first (tens of seconds)."""
    import glob

    folder = cache_dir()
    return all(glob.glob(os.path.join(folder, "*", f"{name}-*.nbi")) for name in functions)


def compile_notice(*functions: str) -> str | None:
    """The line to show before a render that will compile kernels, or None when cached."""
    if is_cached(*functions):
        return None
    return ("raytrace: compiling the render kernels for this machine (once per install or "
            "upgrade: about 35 s on 2 cores, 12 s more for patches; cached in "
            f"{cache_dir()})")
