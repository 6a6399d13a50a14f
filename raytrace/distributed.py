"""Renders beyond one process with Dask (``dask.distributed``): an image split into bands of
rows, an animation into frames, each a task on the cluster's workers.

Tasks carry the scene as its text (and the parameter values), never pickled kernels: each
worker parses and builds the scene itself (kept for the next band of the same scene) and runs
its own compiled kernels (Numba's cache, ``NUMBA_CACHE_DIR``, may be shared on one machine).
Scheduling, retries and the loss of a worker are Dask's: a band lost with its worker is
computed again elsewhere. Since every pixel is a pure function of the scene and its
coordinates, the assembled image is the same bytes as a local render.

``--dask local:N`` starts a ``LocalCluster`` of N worker processes (one thread each) on the
loopback interface; any other value is a scheduler address such as ``tcp://host:8786``.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import sys
from collections.abc import Callable, Iterator
from fractions import Fraction

from .errors import RaytraceError
from .tiles import band_rows  # noqa: F401 (part of this module's interface)

#: seconds to wait for a scheduler to answer
CONNECT_TIMEOUT = 5.0
#: seconds to wait for a first worker of a scheduler that has none
WAIT_FOR_WORKERS = 30.0

#: worker-side cache of built scenes: key -> SceneArrays (the last few only)
_BUILT: dict[str, object] = {}
_BUILT_MAX = 4


def _require_dask():
    try:
        import distributed
    except ImportError:
        raise RaytraceError("--dask needs dask.distributed, which is not installed: pip "
                            "install 'raytrace[dask]' (on the client and every worker)") from None
    return distributed


@contextlib.contextmanager
def client_for(spec: str) -> Iterator:
    """A ``distributed.Client`` for ``spec``: ``local`` / ``local:N`` (a LocalCluster of N
    processes on 127.0.0.1, closed afterwards) or a scheduler address. The client and cluster
    are closed with SIGINT ignored: the CLI's handler repeats Ctrl-C until the command returns,
    which would interrupt the close (measured: 10 s to exit instead of under one)."""
    distributed = _require_dask()
    import dask

    cluster = client = None
    try:
        if spec == "local" or spec.startswith("local:"):
            n = spec.partition(":")[2] or "2"
            if not n.isdigit() or not 1 <= int(n) <= 256:
                raise RaytraceError(f"--dask {spec}: give local:N with N from 1 to 256 worker "
                                    "processes")
            # (the scheduler's HTTP server on a free loopback port: 8787 may be taken)
            # worker processes started while SIGINT is ignored keep ignoring it (Python and
            # asyncio install no handler then): Ctrl-C on a terminal, sent to the whole
            # process group, stops this process, which stops them, without their tracebacks
            with dask.config.set({"distributed.worker.daemon": False,
                                  "logging.distributed": "error"}), _sigint_ignored():
                cluster = distributed.LocalCluster(
                    n_workers=int(n), threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address="127.0.0.1:0", silence_logs=40)
            client = distributed.Client(cluster)
        else:
            try:
                client = distributed.Client(spec, timeout=f"{CONNECT_TIMEOUT}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise RaytraceError(f"--dask {spec}: cannot reach the scheduler ({exc}); start "
                                    "one with `dask scheduler` and workers with `dask worker "
                                    "ADDRESS`, or use --dask local:N") from None
            try:  # (a scheduler without workers would leave the tasks waiting forever)
                client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS)
            except (OSError, TimeoutError) as exc:
                raise RaytraceError(f"--dask {spec}: the scheduler has no workers after "
                                    f"{WAIT_FOR_WORKERS:g} s; start some with `dask worker "
                                    f"{spec}`") from exc
        yield client
    finally:
        with _sigint_ignored():
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close(timeout=5)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _threads_per_task(client) -> dict[str, int]:
    """Task slots per worker host: its worker processes times their threads (the scheduler's
    view); each task then runs ``cores // slots`` Numba threads on its worker (_threads)."""
    slots: dict[str, int] = {}
    for w in client.scheduler_info().get("workers", {}).values():
        host = w.get("host", "")
        slots[host] = slots.get(host, 0) + max(1, int(w.get("nthreads", 1)))
    return slots


def _threads(slots: dict[str, int] | int) -> int:
    """Numba threads for a task on this worker: its machine's cores shared by the task slots
    of the workers on it (so 2 processes on 2 cores run 1 thread each, not 2 each), or the
    number asked for (at most the cores)."""
    import numba
    if isinstance(slots, int):
        return max(1, min(slots, numba.config.NUMBA_NUM_THREADS))
    try:
        from distributed import get_worker
        host = get_worker().address.rpartition("://")[2].rpartition(":")[0]
    except (ImportError, ValueError):
        host = ""
    cores = numba.config.NUMBA_NUM_THREADS
    return max(1, min(cores, cores // max(1, slots.get(host, 1))))


def _built(text: str, path: str, values: dict[str, Fraction], orbit, phase, width, height,
           samples, max_memory, stream: bool = False):
    """The scene's kernel arrays on this worker (built once per scene and settings);
    ``stream``: for bands, so only a band's buffers must fit in ``max_memory``."""
    key = hashlib.sha256(repr((text, path, sorted(values.items()), orbit, phase, width, height,
                               samples, max_memory, stream)).encode()).hexdigest()
    arrays = _BUILT.get(key)
    if arrays is None:
        from . import api, config
        from .frames import Frame, frame_scene
        scene = frame_scene(text, path, Frame(0, dict(values), phase, ""), orbit)
        arrays = api.prepare(scene, width, height, samples,
                             max_memory or config.DEFAULT_MAX_IMAGE_BYTES, stream=stream)
        while len(_BUILT) >= _BUILT_MAX:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = arrays
    return arrays


def band_task(text: str, path: str, values: dict[str, Fraction], orbit, phase, width, height,
              samples, max_memory, row0: int, nrows: int, threads: dict[str, int]) -> dict:
    """Worker side: rows ``row0 .. row0 + nrows - 1`` of the scene's image."""
    from .tiles import render_band
    arrays = _built(text, path, values, orbit, phase, width, height, samples, max_memory,
                    stream=True)
    return render_band(arrays, row0, nrows, _threads(threads))


def frame_task(text: str, path: str, values: dict[str, Fraction], orbit, phase, width, height,
               samples, max_memory, threads: dict[str, int]) -> dict:
    """Worker side: a whole image (its channels and its legend, if any)."""
    from .tracer.pipeline import render_arrays
    arrays = _built(text, path, values, orbit, phase, width, height, samples, max_memory)
    result = render_arrays(arrays, threads=_threads(threads))
    return {"channels": dict(result), "legend": result.legend,
            "seconds": result.render_seconds}


def _bar(total: int, unit: str, enabled: bool):
    if enabled and sys.stderr.isatty():
        from tqdm import tqdm
        return tqdm(total=total, unit=unit, desc=f"dask {unit}s", leave=False, file=sys.stderr)
    return None


def render_distributed(spec: str, text: str, path: str, values: dict[str, Fraction] | None = None,
                       width: int | None = None, height: int | None = None,
                       samples: int | None = None, max_memory: int | None = None,
                       rows_per_band: int | None = None, progress: bool = False,
                       arrays=None, threads: int | None = None):
    """Render a scene (its text) on the Dask cluster ``spec`` in bands of rows; returns the
    assembled RenderResult, equal to a local render's. ``arrays``: the scene already built
    with these settings (api.prepare), if the caller has them."""
    import time

    from . import api, config
    from .scene.parse import parse_scene_text
    from .tiles import assemble, splittable
    from .tracer.pipeline import RenderResult

    scene = parse_scene_text(text, path, values)  # errors here, before any cluster starts
    values = dict(scene.parameters)
    if arrays is None:  # (the workers build their own; this one finds errors first)
        arrays = api.prepare(scene, width, height, samples,
                             max_memory or config.DEFAULT_MAX_IMAGE_BYTES)
    w, h, s = arrays.width, arrays.height, arrays.samples
    start = time.perf_counter()
    with client_for(spec) as client:
        slots = _threads_per_task(client)
        threads = slots if threads is None else threads
        common = (text, path, values, None, Fraction(0), w, h, s, max_memory)
        if not splittable(arrays):  # a curvature map's legend: the whole image in one task
            out = client.submit(frame_task, *common, threads, pure=False).result()
            result = RenderResult(out["channels"])
            result.legend = out["legend"]
        else:
            workers = max(1, len(client.scheduler_info().get("workers", {})))
            rows = rows_per_band or max(1, math.ceil(h / (4 * workers)))
            futures = {client.submit(band_task, *common, r0, n, threads, pure=False): r0
                       for r0, n in band_rows(h, rows)}
            bar = _bar(len(futures), "band", progress)
            bands = []
            try:
                from distributed import as_completed
                for future in as_completed(futures):
                    bands.append((futures[future], future.result()))
                    if bar is not None:
                        bar.update(1)
            finally:
                if bar is not None:
                    bar.close()
                client.cancel(list(futures))
            result = assemble(bands, h)
    result.render_seconds = time.perf_counter() - start
    result.threads = sum(slots.values())
    return result


class BandStream:
    """The bands of a streamed render on a cluster (:func:`stream_bands`): ``threads`` in use
    across the cluster, ``rows`` per band, and ``bands()``, the ``(row0, band)`` pairs in
    order, top to bottom."""

    def __init__(self, client, submit: Callable, height: int, rows: int, window: int,
                 threads: int, bar) -> None:
        self.client, self.submit, self.height = client, submit, height
        self.rows, self.window, self.threads, self.bar = rows, window, threads, bar

    def bands(self) -> Iterator[tuple[int, dict]]:
        """At most ``window`` bands are submitted or waiting for the rows above them at any
        time, so the client holds at most that many bands whatever the image's size; a band
        that arrives early waits (OpenEXR scanlines are written in order)."""
        from distributed import as_completed

        todo = iter(band_rows(self.height, self.rows))
        running: dict = {}  # future -> row0
        arrived: dict[int, dict] = {}
        done = as_completed()
        next_row = 0

        def top_up() -> None:
            while len(running) + len(arrived) < self.window:
                band = next(todo, None)
                if band is None:
                    return
                future = self.submit(*band)
                running[future] = band[0]
                done.add(future)

        try:
            top_up()
            for future in done:
                arrived[running.pop(future)] = future.result()
                del future  # (the cluster frees a result nobody holds)
                if self.bar is not None:
                    self.bar.update(1)
                while next_row in arrived:
                    band = arrived.pop(next_row)
                    yield next_row, band
                    next_row += next(iter(band.values())).shape[0]
                    del band
                top_up()
        finally:
            self.client.cancel(list(running))


@contextlib.contextmanager
def stream_bands(spec: str, text: str, path: str, values: dict[str, Fraction], arrays,
                 max_memory: int, rows_per_band: int | None = None, progress: bool = False,
                 threads: int | None = None) -> Iterator[BandStream]:
    """A streamed render of a scene (its text, built as ``arrays``) on the Dask cluster
    ``spec``: a :class:`BandStream` whose bands, at most two per worker in flight, fit in
    ``max_memory`` together (scene.parse.stream_rows)."""
    from .scene.parse import stream_rows

    w, h, s = arrays.width, arrays.height, arrays.samples
    with client_for(spec) as client:
        slots = _threads_per_task(client)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        window = max(2, 2 * workers)
        rows = min(rows_per_band or math.ceil(h / (4 * workers)),
                   max(1, stream_rows(w, h, max_memory, window)))
        common = (text, path, dict(values), None, Fraction(0), w, h, s, max_memory)
        per_task = slots if threads is None else threads

        def submit(row0: int, nrows: int):
            return client.submit(band_task, *common, row0, nrows, per_task, pure=False)

        bar = _bar(math.ceil(h / rows), "band", progress)
        try:
            yield BandStream(client, submit, h, rows, window, sum(slots.values()), bar)
        finally:
            if bar is not None:
                bar.close()


def frame_exr_task(text: str, path: str, values: dict[str, Fraction], orbit, phase, width,
                   height, samples, max_memory, threads: dict[str, int],
                   metadata: dict[str, object], half: bool) -> bytes:
    """Worker side: a whole frame as the bytes of its EXR (zip-compressed: about 5x less to
    send than its float channels; the same bytes the client would write)."""
    from .io.exr import exr_bytes
    out = frame_task(text, path, values, orbit, phase, width, height, samples, max_memory,
                     threads)
    return exr_bytes(out["channels"], metadata, half)


def render_frames(spec: str, text: str, path: str, frames: list, orbit, width, height, samples,
                  max_memory, metadata: Callable[[object], dict], half: bool = False
                  ) -> Iterator:
    """Yield ``(frame, EXR bytes)`` as the cluster finishes each frame (any order);
    ``metadata(frame)`` is its header."""
    from distributed import as_completed

    from . import api, config

    if not frames:
        return
    arrays = api.prepare(_scene_of(text, path, frames[0], orbit), width, height, samples,
                         max_memory or config.DEFAULT_MAX_IMAGE_BYTES)  # (the image size)
    w, h, s = arrays.width, arrays.height, arrays.samples
    with client_for(spec) as client:
        threads = _threads_per_task(client)
        futures = {client.submit(frame_exr_task, text, path, f.values, orbit, f.phase, w, h, s,
                                 max_memory, threads, metadata(f), half, pure=False): f
                   for f in frames}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            client.cancel(list(futures))


def submit_scene(client, path: str, width: int | None, height: int | None,
                 samples: int | None, values: dict[str, Fraction] | None = None,
                 text: str | None = None, threads: dict[str, int] | int | None = None):
    """A future of the whole render of the TOML scene file ``path`` (its text, read here,
    travels with the task) on ``client``'s cluster; :func:`scene_result` makes it a
    RenderResult. ``values`` override its parameters' defaults."""
    from .scene.parse import read_scene_file
    text = read_scene_file(path) if text is None else text
    threads = _threads_per_task(client) if threads is None else threads
    return client.submit(frame_task, text, path, dict(values or {}), None, Fraction(0), width,
                         height, samples, None, threads, pure=False)


def scene_result(out: dict):
    """The RenderResult of a finished :func:`submit_scene` task."""
    from .tracer.pipeline import RenderResult
    result = RenderResult(out["channels"])
    result.legend = out["legend"]
    result.render_seconds = out["seconds"]
    return result


def render_scenes(spec: str, scenes: dict[str, str], width: int, height: int, samples: int
                  ) -> Iterator:
    """Yield ``(name, RenderResult)`` for scene files ``{name: path}`` (their default
    parameter values) as the cluster finishes each, one task per scene."""
    from distributed import as_completed

    from .scene.parse import read_scene_file

    texts = {name: read_scene_file(path) for name, path in scenes.items()}
    with client_for(spec) as client:
        threads = _threads_per_task(client)
        futures = {submit_scene(client, path, width, height, samples, text=texts[name],
                                threads=threads): name
                   for name, path in scenes.items()}
        try:
            for future in as_completed(futures):
                yield futures[future], scene_result(future.result())
        finally:
            client.cancel(list(futures))


def _scene_of(text, path, frame, orbit):
    from .frames import frame_scene
    return frame_scene(text, path, frame, orbit)
