"""The view's web server: the page, its data, the live stream and the operator's buttons.

Routes: ``/`` (the page) and ``/static/*`` (its script and style: everything it loads is served
here), ``/api/meta`` (replay or live, whether the buttons exist), ``/api/replay`` (the replay
bundle, gzip when the browser takes it), ``/api/live`` (the live snapshot), ``/api/stream``
(server-sent events: every node report, event list, option, reward point, once a second the clock
and health) and ``POST /api/control`` (only with ``--control``; refused with 403 otherwise).
"""
import asyncio
import contextlib
import json
import logging
import os
import signal
from typing import Any, Callable, Dict, List, Optional, Set

from aiohttp import web

STATIC = os.path.join(os.path.dirname(__file__), "static")
QUEUE_LIMIT = 2000        # updates a slow page may fall behind before it is dropped (it reconnects)
REBUILD_IDLE = 1.0        # s: the longest wait between looks at the game variables (a change wakes it at once)
TICK_PERIOD = 1.0         # s between clock / health updates
log = logging.getLogger(__name__)


def _json(payload: object, status: int = 200) -> web.Response:
    resp = web.Response(text=json.dumps(payload, separators=(",", ":")), status=status,
                        content_type="application/json")
    resp.enable_compression()
    return resp


class Hub:
    """Fans updates out to every connected page (thread-safe ``publish``)."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        self.queues: Set["asyncio.Queue[Optional[bytes]]"] = set()

    def publish(self, kind: str, payload: Dict[str, object]) -> None:
        data = ("event: %s\ndata: %s\n\n" % (kind, json.dumps(payload, separators=(",", ":")))).encode()
        try:
            self.loop.call_soon_threadsafe(self._fanout, data)
        except RuntimeError:   # the loop is closed: the server is stopping
            pass

    def _fanout(self, data: bytes) -> None:
        for queue in list(self.queues):
            if queue.qsize() >= QUEUE_LIMIT:
                self.queues.discard(queue)
                queue.put_nowait(None)
            else:
                queue.put_nowait(data)


class View:
    """One view (a replay bundle, or a live game with its shore link) and its routes.

    ``press(action, target, operator, client)`` is the operator's button (live with --control);
    it returns what was posted, or raises ValueError with what is wrong.
    """

    def __init__(self, mode: str, title: str, replay: Optional[Dict[str, Any]] = None, live: Any = None,
                 link: Any = None, press: Optional[Callable[..., List[List[str]]]] = None) -> None:
        self.mode, self.title = mode, title
        self.replay_body = json.dumps(replay, separators=(",", ":")) if replay is not None else None
        self.live, self.link, self.press = live, link, press
        self.hub: Optional[Hub] = None
        self._dirty: Optional[asyncio.Event] = None
        self._tasks: List["asyncio.Task[None]"] = []

    def app(self) -> web.Application:
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_static("/static/", STATIC, show_index=False)
        app.router.add_get("/api/meta", self._meta)
        app.router.add_get("/api/replay", self._replay)
        app.router.add_get("/api/live", self._live)
        app.router.add_get("/api/stream", self._stream)
        app.router.add_post("/api/control", self._control)
        app.on_startup.append(self._startup)
        app.on_shutdown.append(self._shutdown)
        return app

    # ---- lifecycle ---------------------------------------------------------------------------
    async def _startup(self, app: web.Application) -> None:
        if self.live is None:
            return
        loop = asyncio.get_running_loop()
        self.hub = Hub(loop)
        self.live.publish = self.hub.publish
        self._dirty = asyncio.Event()
        self.live.on_dirty = lambda: loop.call_soon_threadsafe(self._dirty.set)
        self._tasks = [asyncio.ensure_future(self._rebuilder()), asyncio.ensure_future(self._ticker())]

    async def _shutdown(self, app: web.Application) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self.hub is not None:
            for queue in list(self.hub.queues):
                queue.put_nowait(None)

    async def _rebuilder(self) -> None:
        """Re-derive the events as soon as a game variable changed (one rebuild at a time: what
        arrives meanwhile is taken by the next)."""
        while True:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self._dirty.wait(), REBUILD_IDLE)
            assert self._dirty is not None
            self._dirty.clear()
            try:
                await asyncio.get_running_loop().run_in_executor(None, self.live.rebuild)
            except Exception:  # noqa: BLE001 - one bad rebuild must not end the view
                log.exception("rebuilding the live events failed")

    async def _ticker(self) -> None:
        while True:
            await asyncio.sleep(TICK_PERIOD)
            now = self.link.moos_time() if self.link is not None and self.link.connected() else None
            assert self.hub is not None
            self.hub.publish("tick", self.live.tick(now))

    # ---- routes ------------------------------------------------------------------------------
    async def _index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(os.path.join(STATIC, "index.html"))

    async def _meta(self, request: web.Request) -> web.Response:
        return _json({"mode": self.mode, "title": self.title, "control": self.press is not None})

    async def _replay(self, request: web.Request) -> web.Response:
        if self.replay_body is None:
            return _json({"error": "this view is live, not a replay"}, 404)
        resp = web.Response(text=self.replay_body, content_type="application/json")
        resp.enable_compression()
        return resp

    async def _live(self, request: web.Request) -> web.Response:
        if self.live is None:
            return _json({"error": "this view is a replay, not live"}, 404)
        return _json(self.live.snapshot())

    async def _stream(self, request: web.Request) -> web.StreamResponse:
        if self.live is None or self.hub is None:
            return _json({"error": "this view is a replay: nothing streams"}, 404)
        resp = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache",
                                           "X-Accel-Buffering": "no"})
        await resp.prepare(request)
        queue: "asyncio.Queue[Optional[bytes]]" = asyncio.Queue()
        self.hub.queues.add(queue)
        try:
            snapshot = json.dumps(self.live.snapshot(), separators=(",", ":"))
            await resp.write(("retry: 1000\nevent: snapshot\ndata: %s\n\n" % snapshot).encode())
            while True:
                data = await queue.get()
                if data is None:
                    break
                await resp.write(data)
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        finally:
            self.hub.queues.discard(queue)
        return resp

    async def _control(self, request: web.Request) -> web.Response:
        if self.press is None:
            return _json({"error": "the view was started without --control: it has no buttons and posts nothing"}, 403)
        if request.headers.get("X-Splash-View") != "1":   # a plain cross-site form cannot set it
            return _json({"error": "a control request needs the header X-Splash-View: 1"}, 403)
        try:
            body = await request.json()
        except (ValueError, UnicodeDecodeError):
            return _json({"error": "the body is not JSON"}, 400)
        if not isinstance(body, dict):
            return _json({"error": "the body must be a JSON object"}, 400)
        operator = str(body.get("operator") or "").strip()
        try:
            posted = await asyncio.get_running_loop().run_in_executor(
                None, self.press, str(body.get("action", "")), str(body.get("target", "all")), operator,
                request.remote or "?")
        except ValueError as exc:
            return _json({"error": str(exc)}, 400)
        except ConnectionError as exc:
            return _json({"error": str(exc)}, 503)
        return _json({"posted": posted})


async def _serve(view: View, host: str, port: int, started: Callable[[str], None],
                 stop: Optional[asyncio.Event] = None) -> None:
    runner = web.AppRunner(view.app(), access_log=None, handle_signals=False)
    await runner.setup()
    try:
        site = web.TCPSite(runner, host, port, shutdown_timeout=1.0)
        await site.start()
        sockets = site._server.sockets if site._server is not None else []  # type: ignore[union-attr]
        bound = sockets[0].getsockname()[1] if sockets else port
        started("http://%s:%d/" % (host if ":" not in host else "[%s]" % host, bound))
        done = stop or asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, done.set)
        await done.wait()
    finally:
        await runner.cleanup()


def serve(view: View, host: str, port: int, started: Callable[[str], None]) -> None:
    """Serve until Ctrl-C or SIGTERM; ``started(url)`` once the socket listens."""
    asyncio.run(_serve(view, host, port, started))
