"""Shared test set-up: a fresh Numba cache, the golden-image plugin, small helpers."""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
import time

# Numba's on-disk cache does not notice changes in other modules' symbols: tests always start
# from an empty one unless the caller chose a cache folder (CI passes a fresh one).
os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="raytrace-numba-"))

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")
GOLDEN = os.path.join(ROOT, "golden_images")


def _plugin_installed() -> bool:
    """Whether pytest loads raytrace.pytest_plugin through its entry point (an installed
    raytrace); a checkout on PYTHONPATH without one gets it from pytest_plugins below."""
    from importlib.metadata import entry_points
    return any(ep.value == "raytrace.pytest_plugin" for ep in entry_points(group="pytest11"))


#: Arguments that make an inner pytest run (pytester) load the plugin the same way.
PLUGIN_ARGS: list[str] = [] if _plugin_installed() else ["-p", "raytrace.pytest_plugin"]
pytest_plugins = ["pytester"] + ([] if _plugin_installed() else ["raytrace.pytest_plugin"])


def scene_text(surfaces: str, camera: str = "", image: str = "", lights: str = "") -> str:
    """A small scene TOML with defaults that tests can override piece by piece."""
    camera = camera or ('position = [0.0, -6.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\n'
                        'up = [0.0, 0.0, 1.0]\nfov = 40.0')
    image = image or "width = 32\nheight = 24\nsamples = 1"
    lights = lights or '[[light]]\ntype = "point"\nposition = [5.0, -5.0, 5.0]'
    return f"[camera]\n{camera}\n\n[image]\n{image}\n\n{lights}\n\n{surfaces}\n"


@contextlib.contextmanager
def sigint_once_partial(folder, settle: float = 0.0):
    """Send this process SIGINT (as Ctrl-C does) once a ``.partial`` file appears in
    ``folder`` (and ``settle`` seconds more); yields the list the send time goes into (empty
    if the command ended first)."""
    sent, running = [], threading.Event()

    def interrupt():
        deadline = time.perf_counter() + 60
        while running.is_set() and time.perf_counter() < deadline:
            if any(".partial" in name for name in os.listdir(folder)):
                time.sleep(settle)
                if running.is_set():
                    sent.append(time.perf_counter())
                    os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.01)
    watcher = threading.Thread(target=interrupt)
    running.set()
    watcher.start()
    try:
        yield sent
    finally:
        running.clear()
        watcher.join()


from hypothesis import settings as _hyp_settings  # noqa: E402

# CI explores the same examples every run (reproducible); locally hypothesis explores anew
# and prints the failing example and a reproduce blob.
_hyp_settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    _hyp_settings.load_profile("ci")
