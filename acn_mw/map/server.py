"""The map's web side: one page, its script, the capture thumbnails, and a websocket.

Built on the ``websockets`` package alone: its asyncio server answers plain HTTP GETs through
``process_request`` (the page, ``map.js``, ``map.css``, thumbnails, ``/state.json``) and
upgrades ``/ws`` to a websocket, so the map needs no web framework — one small, well-kept
dependency with no dependencies of its own (aiohttp would bring a router, a client and five
further packages this page does not use).

Every ``push_period_s`` the server ages the state (:meth:`MapState.expire`), looks for the
close-ups of recent captures in the capture store, and wakes every browser's task, which sends
what changed since that browser's last ``seq`` (:meth:`MapState.delta`) as one JSON text
message — or the whole state when it has none yet or fell too far behind. An idle network
still gets one message a second, so the page's clock moves and old tracks fade. A slow
browser is never queued for: it gets one larger delta later.
"""

from __future__ import annotations

import asyncio
import email.utils
import json
import logging
import re
from collections.abc import Callable
from importlib.resources import files

import websockets
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from acn_mw.config.map import MapConfig, split_listen
from acn_mw.map.state import MapState
from acn_mw.map.store import CaptureStore

log = logging.getLogger("acn.map")

STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/map.js": ("map.js", "text/javascript; charset=utf-8"),
    "/map.css": ("map.css", "text/css; charset=utf-8"),
}
CAPTURE_PATH = re.compile(r"^/captures/([^/]+)/([^/]+)$")
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; connect-src 'self'; "
       "base-uri 'none'; frame-ancestors 'none'")
IDLE_PUSH_S = 1.0
THUMBNAIL_WAIT_S = 10.0
"""How long after its report a capture's close-up is looked for (it may be written after)."""


def _page(name: str) -> bytes:
    return (files("acn_mw.map") / "static" / name).read_bytes()


def _response(status: int, reason: str, content_type: str, body: bytes, cache: str = "no-store") -> Response:
    headers = Headers([
        ("Date", email.utils.formatdate(usegmt=True)),
        ("Connection", "close"),
        ("Content-Length", str(len(body))),
        ("Content-Type", content_type),
        ("Cache-Control", cache),
        ("X-Content-Type-Options", "nosniff"),
        ("Content-Security-Policy", CSP),
    ])
    return Response(status, reason, headers, body)


class MapServer:
    def __init__(self, cfg: MapConfig, state: MapState, clock: Callable[[], float]):
        self.cfg, self.state, self.clock = cfg, state, clock
        self.store = CaptureStore(cfg.captures) if cfg.captures else None
        self.static = {path: (_page(name), kind) for path, (name, kind) in STATIC.items()}
        self.browsers = 0
        self.sent_messages = 0
        self.sent_bytes = 0
        self._tick = asyncio.Event()
        self._server: Server | None = None
        self._ticker: asyncio.Task | None = None

    async def start(self) -> tuple[str, int]:
        """Bind and serve; the (host, port) it listens on. OSError when it cannot bind."""
        host, port = split_listen(self.cfg.listen)
        quiet = logging.getLogger("acn.map.websockets")
        quiet.setLevel(logging.WARNING)  # one INFO line per page load and per browser otherwise
        self._server = await serve(self._browser, host, port, process_request=self._http, logger=quiet,
                                   max_size=4096)
        self._ticker = asyncio.create_task(self._tick_loop())
        return host, self._server.sockets[0].getsockname()[1]

    async def close(self) -> None:
        if self._ticker is not None:
            self._ticker.cancel()
        if self._server is not None:
            self._server.close()
            self._tick.set()  # wake the browsers' tasks, which find their connections closed
            await self._server.wait_closed()

    # --- HTTP -------------------------------------------------------------------------

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            return None  # the websocket handshake (websockets answers 426 to a plain GET)
        if path in self.static:
            body, kind = self.static[path]
            return _response(200, "OK", kind, body)
        if path == "/state.json":
            body = json.dumps(self.state.snapshot(self.clock()), separators=(",", ":")).encode()
            return _response(200, "OK", "application/json", body)
        match = CAPTURE_PATH.match(path)
        if match and self.store is not None:
            image = self.store.read(match[1], match[2])
            if image is not None:
                return _response(200, "OK", "image/jpeg", image, cache="max-age=3600")
        return _response(404, "Not Found", "text/plain; charset=utf-8", b"not found\n")

    # --- the websocket ----------------------------------------------------------------

    async def _browser(self, ws: ServerConnection) -> None:
        self.browsers += 1
        since: int | None = None
        messages = -1
        last_sent = -IDLE_PUSH_S
        try:
            while True:
                now = self.clock()
                total = self.state.stats()["messages"]
                if since is None or self.state.needs_snapshot(since):
                    message = self.state.snapshot(now)
                elif self.state.seq != since or total != messages or now - last_sent >= IDLE_PUSH_S:
                    message = self.state.delta(since, now)
                else:
                    message = None
                if message is not None:
                    text = json.dumps(message, separators=(",", ":"))
                    await ws.send(text)
                    since, messages, last_sent = message["seq"], total, now
                    self.sent_messages += 1
                    self.sent_bytes += len(text)
                tick = self._tick
                await tick.wait()
        except websockets.ConnectionClosed:
            pass
        finally:
            self.browsers -= 1

    async def _tick_loop(self) -> None:
        while True:
            now = self.clock()
            self.state.expire(now)
            if self.store is not None:
                self._find_thumbnails(now)
            tick, self._tick = self._tick, asyncio.Event()
            tick.set()
            await asyncio.sleep(self.cfg.push_period_s)

    def _find_thumbnails(self, now: float) -> None:
        for capture in reversed(self.state.captures):
            if now - capture.at > THUMBNAIL_WAIT_S:
                break
            if capture.thumbnail is None:
                stored = self.store.find(capture.camera, capture.target, capture.timestamp_ms)
                if stored is not None:
                    self.state.attach_thumbnail(capture, stored.url, stored.quality, stored.score)
