"""The web app of ``grasp-testbed inspect`` and ``grasp-testbed view``.

**Why Starlette and plain HTML + canvas.** The pages draw 2D things the testbed computes
itself (a rendered image, outline samples, keypoints, boxes, an error curve), so they need a
small JSON API and a canvas, not a 3D engine or a front-end build: Starlette (the ASGI toolkit
under FastAPI, maintained by the encode project) serves that with uvicorn in a few routes, and
the pages are two static files without external scripts, which keeps the app working on a
machine without network. A 3D library such as viser would draw the model itself but not the
MuJoCo render with the tracker's outline over it, which is the point of the page.

**Threads.** MuJoCo's GL context belongs to the thread that made it, so every render runs on
one worker thread (:data:`App.render_pool`); reading a sequence runs on another. The page
sends a state only when the previous answer has come back (keeping the newest change), so a
dragged slider never queues stale renders.

**Binding.** The server binds 127.0.0.1 by default; :func:`bind` opens the socket before the
server starts, so a taken port is a one-line error naming the address and the option to
change it, and ``--port 0`` takes a free one.
"""

from __future__ import annotations

import asyncio
import errno
import json
import socket
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

STATIC = Path(__file__).resolve().parent / "static"
DEFAULT_PORT = 8765


class PortTaken(OSError):
    """The address is in use; the message says which and what to do."""


def bind(host: str = "127.0.0.1", port: int = DEFAULT_PORT) -> socket.socket:
    """A listening TCP socket on ``host:port`` (``port`` 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.bind((host, int(port)))
    except OSError as e:
        sock.close()
        if e.errno == errno.EADDRINUSE:
            raise PortTaken(f"{host}:{port} is already in use (another inspector or server?): choose another with "
                            "--port N, or --port 0 for a free one") from None
        raise OSError(f"{host}:{port}: cannot listen there ({e.strerror})") from None
    sock.listen(64)
    sock.set_inheritable(True)
    return sock


class App:
    """The app's state: the inspector (built on first use), the sequence (if any), the
    output folder for saved postures and views."""

    def __init__(self, *, scenario=None, sequence=None, results=None, out_dir="inspect_output", quality="draft"):
        from .live import BASE_SCENARIO

        self.scenario = Path(scenario) if scenario else BASE_SCENARIO
        self.quality = quality
        self.out_dir = Path(out_dir)
        self.render_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="render")
        self.seq_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sequence")
        self._inspector = None
        self.sequence = None
        if sequence is not None:
            from .sequence import SequenceView

            self.sequence = SequenceView(sequence, results)

    def inspector(self):
        if self._inspector is None:
            from .live import Inspector

            self._inspector = Inspector(self.scenario, quality=self.quality)
        return self._inspector

    def close(self):
        if self._inspector is not None:
            self.render_pool.submit(self._inspector.close).result()
        self.render_pool.shutdown()
        self.seq_pool.shutdown()
        if self.sequence is not None:
            self.sequence.close()


def _safe_name(name) -> str:
    import re

    n = str(name or "").strip()
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", n) or ".." in n:
        raise ValueError(f"name: {name!r} is not a file name (letters, digits, _ . -; up to 64)")
    return n


def create_app(app: App):
    """The Starlette application over ``app``."""
    from starlette.applications import Starlette
    from starlette.responses import FileResponse, JSONResponse, RedirectResponse
    from starlette.routing import Route

    from .live import StateError, default_state, limits, nominal_spec, part_params, posture_yaml

    async def run(pool, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(pool, fn, *args)

    def error(e, status=400):
        return JSONResponse({"error": str(e).splitlines()[0] if str(e) else e.__class__.__name__}, status_code=status)

    async def state_of(request):
        try:
            body = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise StateError("the request body is not JSON") from None
        if not isinstance(body, dict):
            raise StateError("the request body must be a JSON object")
        return body

    async def index(request):
        if app.sequence is not None:
            return RedirectResponse("/view")
        return FileResponse(STATIC / "inspect.html")

    async def inspect_page(request):
        return FileResponse(STATIC / "inspect.html")

    async def view_page(request):
        if app.sequence is None:
            return error("no sequence: start the app with grasp-testbed view SEQUENCE", 404)
        return FileResponse(STATIC / "view.html")

    async def defaults(request):
        try:
            st = await run(app.render_pool, default_state, app.scenario)
        except (StateError, ValueError) as e:
            return error(e)
        from models.hand.spec import DIGITS, JOINT_NAMES
        from models.camera import RIG_PRESETS

        from ...hand.spec import PARTICIPANTS

        spec = nominal_spec()
        return JSONResponse({"state": st, "joint_names": list(JOINT_NAMES), "limits": limits(st["participant"]),
                             "participants": {str(k): p.note for k, p in PARTICIPANTS.items()},
                             "parts": ["palm", *DIGITS], "part_params": {p: part_params(spec, p) for p in ("palm", *DIGITS)},
                             "presets": {k: {kk: (list(v) if isinstance(v, tuple) else v) for kk, v in p.items()}
                                         for k, p in RIG_PRESETS.items()},
                             "out_dir": str(app.out_dir.resolve())})

    async def get_limits(request):
        try:
            return JSONResponse(limits(int(request.query_params.get("participant", "1"))))
        except ValueError as e:
            return error(e)

    async def frame(request):
        try:
            st = await state_of(request)
            out = await run(app.render_pool, lambda: app.inspector().frame(st))
        except (StateError, ValueError) as e:
            return error(e)
        out.pop("_view", None)
        return JSONResponse(out)

    async def figures(request):
        try:
            st = await state_of(request)
            return JSONResponse(await run(app.render_pool, lambda: app.inspector().figures(st)))
        except (StateError, ValueError) as e:
            return error(e)

    async def save_posture(request):
        try:
            body = await state_of(request)
            name = _safe_name(body.get("name"))
            text = posture_yaml(body.get("state") or {}, name)
        except (StateError, ValueError) as e:
            return error(e)
        path = app.out_dir / "postures" / f"{name}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".yaml.part")
        tmp.write_text(text)
        tmp.replace(path)
        return JSONResponse({"path": str(path.resolve())})

    async def save_png(request):
        try:
            body = await state_of(request)
            name = _safe_name(body.get("name"))
            path = app.out_dir / "views" / f"{name}.png"
            await run(app.render_pool, lambda: app.inspector().save_png(body.get("state") or {}, path))
        except (StateError, ValueError, OSError) as e:
            return error(e)
        return JSONResponse({"path": str(path.resolve())})

    async def seq_meta(request):
        if app.sequence is None:  # not an error: the inspector asks to know whether to link the viewer
            return JSONResponse({"sequence": None})
        try:
            return JSONResponse(await run(app.seq_pool, app.sequence.meta))
        except (ValueError, OSError) as e:
            return error(e, 500)

    async def seq_frame(request):
        if app.sequence is None:
            return error("no sequence", 404)
        q = request.query_params
        try:
            i = int(q.get("i", "0"))
            cam = q.get("camera") or app.sequence.camera_names[0]
            parts = q.get("parts", "0") == "1"
            return JSONResponse(await run(app.seq_pool, app.sequence.frame, i, cam, parts))
        except (ValueError, KeyError, IndexError) as e:
            return error(e)

    routes = [Route("/", index), Route("/inspect", inspect_page), Route("/view", view_page),
              Route("/api/defaults", defaults), Route("/api/limits", get_limits),
              Route("/api/frame", frame, methods=["POST"]), Route("/api/figures", figures, methods=["POST"]),
              Route("/api/save-posture", save_posture, methods=["POST"]), Route("/api/save-png", save_png, methods=["POST"]),
              Route("/api/sequence", seq_meta), Route("/api/sequence/frame", seq_frame)]
    return Starlette(routes=routes)


class Server:
    """A running app: ``url``, and :meth:`stop`. ``serve`` blocks; :meth:`start` runs it on a
    background thread (tests, the benchmark)."""

    def __init__(self, app: App, sock: socket.socket):
        import uvicorn

        self.app, self.sock = app, sock
        host, port = sock.getsockname()[:2]
        self.url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"
        config = uvicorn.Config(create_app(app), log_level="warning", lifespan="off")
        self._server = uvicorn.Server(config)
        self._thread = None

    def serve(self):
        try:
            self._server.run(sockets=[self.sock])
        finally:
            self.app.close()

    def start(self) -> "Server":
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self._thread.start()
        import time

        for _ in range(200):
            if self._server.started:
                return self
            time.sleep(0.05)
        raise RuntimeError("the inspector's server did not start")

    def stop(self):
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        self.app.close()
        self.sock.close()
