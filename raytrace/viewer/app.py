"""The viewer's web application (Starlette) and its server (uvicorn, 127.0.0.1 only).

Routes: ``/`` the page (static HTML and JavaScript, no build step), ``/api/state`` sliders,
file values and the scene error, ``/api/render`` a PNG of the view, ``/api/save``. Every
``/api`` call must carry the page's random token (``X-Raytrace-Token``) and every request a
localhost Host header: another web site open in the same browser can neither drive the
renderer nor write files through it (nor reach it by DNS rebinding).
"""

from __future__ import annotations

import json
import os
import secrets
import socket
from importlib import resources

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from ..errors import RaytraceError
from .session import Session

HOST = "127.0.0.1"


def _static(name: str) -> str:
    return resources.files("raytrace.viewer").joinpath("static", name).read_text("utf-8")


def create_app(session: Session, token: str | None = None) -> Starlette:
    """The application serving ``session``; ``token`` (default: random) guards /api."""
    token = token or secrets.token_urlsafe(24)
    page = _static("index.html").replace("{{TOKEN}}", token).replace(
        "{{SCRIPT}}", _static("viewer.js")).replace("{{STYLE}}", _static("viewer.css"))

    def guard(request: Request) -> Response | None:
        if not secrets.compare_digest(request.headers.get("x-raytrace-token", ""), token):
            return JSONResponse({"error": "missing or wrong token: reload the page"}, 403)
        return None

    async def index(request: Request) -> Response:
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    async def state(request: Request) -> Response:
        return guard(request) or JSONResponse(await run_in_threadpool(session.state))

    async def render(request: Request) -> Response:
        if (denied := guard(request)) is not None:
            return denied
        body = await _json(request)
        try:
            frame = await run_in_threadpool(session.render, body.get("values", {}),
                                            body.get("quality", "full"))
        except RaytraceError as exc:
            return JSONResponse({"error": str(exc)}, 422)
        except Exception as exc:  # a bug: say so on the page rather than a bare 500
            return JSONResponse({"error": f"internal error while rendering: {exc!r}"}, 500)
        return Response(frame.png, media_type="image/png",
                        headers={"X-Raytrace-Info": json.dumps(frame.info),
                                 "Cache-Control": "no-store"})

    async def save(request: Request) -> Response:
        if (denied := guard(request)) is not None:
            return denied
        body = await _json(request)
        try:
            written = await run_in_threadpool(session.save, body.get("values", {}),
                                              body.get("scene") or None, body.get("exr") or None)
        except RaytraceError as exc:
            return JSONResponse({"error": str(exc)}, 422)
        return JSONResponse({"written": written})

    routes = [Route("/", index), Route("/api/state", state),
              Route("/api/render", render, methods=["POST"]),
              Route("/api/save", save, methods=["POST"])]
    return Starlette(routes=routes, middleware=[
        Middleware(TrustedHostMiddleware, allowed_hosts=[HOST, "localhost"])])


async def _json(request: Request) -> dict:
    try:
        body = json.loads(await request.body() or b"{}")
    except ValueError:
        body = None
    return body if isinstance(body, dict) else {}


def bind(port: int) -> socket.socket:
    """A listening socket on 127.0.0.1:``port`` (0: any free port), or RaytraceError."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((HOST, port))
    except OSError as exc:
        sock.close()
        raise RaytraceError(f"cannot listen on {HOST}:{port}: {exc.strerror}; give another "
                            "--port (0: any free port)") from None
    sock.listen(64)
    sock.set_inheritable(True)
    return sock


def make_server(session: Session, sock: socket.socket, token: str | None = None):
    """A uvicorn server for ``session`` on the bound ``sock`` (run it with ``.run(
    sockets=[sock])``)."""
    import uvicorn
    config = uvicorn.Config(create_app(session, token), log_level="warning",
                            access_log=False, lifespan="off")
    return uvicorn.Server(config)


def serve(path: str, port: int = 8765, open_browser: bool = True, width: int | None = None,
          height: int | None = None, threads: int | None = None) -> None:
    """``raytrace view``: serve the scene file ``path`` until interrupted."""
    import sys
    import threading
    import webbrowser
    if not os.path.isfile(path):
        raise RaytraceError("no such scene file; check the path", path)
    session = Session(path, width, height, threads)
    if session.error:
        print(f"raytrace view: {session.error} (shown on the page; fix the file and it "
              "reloads)", file=sys.stderr)
    sock = bind(port)
    url = f"http://{HOST}:{sock.getsockname()[1]}/"
    print(f"raytrace view: {url} (Ctrl-C to stop)", file=sys.stderr)
    if open_browser:
        threading.Timer(0.5, webbrowser.open, (url,)).start()
    try:
        make_server(session, sock).run(sockets=[sock])
    except KeyboardInterrupt:  # (uvicorn re-raises the Ctrl-C it shut down on)
        pass
    print("raytrace view: stopped", file=sys.stderr)
