"""The view server: one port for the page (HTTP) and its data (WebSocket), in a thread of its own.

``GET /`` is the page, ``GET /static/...`` the page's script and the vendored three.js (public library
code, served without the token), ``/ws`` the WebSocket. A client gets the scene, the event log so far and
the state, then each new frame as it comes (looked for every :data:`POLL_S`); a client that reads slower than
frames come gets the latest one when it is ready again (``send`` awaits the socket's drain, the frames in
between are skipped), so a slow browser never slows the session, which only swaps a reference (no wake-up,
no system call: docs/view.md).

Bound to 127.0.0.1 unless ``host`` says otherwise; then the page and the WebSocket need the random
``token`` printed with the URL (403 without it). With ``tls_cert`` / ``tls_key`` it speaks HTTPS / WSS
(headset browsers grant WebXR only to secure origins; localhost counts as one: docs/view.md).
"""
from __future__ import annotations

import asyncio
import ipaddress
import json
import secrets
import ssl
import threading
from http import HTTPStatus
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import serve
from websockets.datastructures import Headers
from websockets.http11 import Response

from ..errors import InputError
from .feed import ViewFeed

STATIC_DIR = Path(__file__).with_name("static")
#: Content types of the files the server hands out; any other suffix is 404.
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8"}
#: Largest message accepted from a page (bytes): a command is ~20 bytes.
MAX_PAGE_MESSAGE = 256
#: Bytes of randomness in a token (URL-safe base64: 22 characters).
TOKEN_BYTES = 16
#: A connected client's loop looks for news this often (s) when it has sent everything: the session is never
#: woken for the view nor wakes it (no system call, so no hand-over of the interpreter lock, in its frame:
#: docs/view.md), and at 250 looks a second every frame of a 110 Hz stream is still seen, ≤ 4 ms late.
POLL_S = 0.004


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _response(status: HTTPStatus, body: bytes, content_type: str = "text/plain; charset=utf-8") -> Response:
    headers = Headers([("Content-Type", content_type), ("Content-Length", str(len(body))),
                       ("Cache-Control", "no-store"), ("X-Content-Type-Options", "nosniff")])
    return Response(status.value, status.phrase, headers, body)


class ViewServer:
    """Serve ``feed`` on ``host:port`` (0 = a free port) until :meth:`close`.

    Attributes: ``url`` (with the token when there is one), ``port``, ``token``, ``clients`` (connected
    now), ``sent`` (binary frames sent, all clients).
    """

    def __init__(self, feed: ViewFeed, host: str = "127.0.0.1", port: int = 0, *, tls_cert=None, tls_key=None):
        self.feed = feed
        self.host = host
        self.token = None if is_loopback(host) else secrets.token_urlsafe(TOKEN_BYTES)
        self.ssl = None
        if (tls_cert is None) != (tls_key is None):
            raise InputError("--tls-cert and --tls-key go together, got only one")
        if tls_cert is not None:
            self.ssl = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            try:
                self.ssl.load_cert_chain(str(tls_cert), str(tls_key))
            except (OSError, ssl.SSLError) as exc:
                raise InputError(f"--tls-cert {tls_cert} / --tls-key {tls_key}: {exc}") from None
        self.clients = 0
        self.sent = 0
        self.port = port
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Future | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="vgrasp-view", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            raise InputError(f"view: cannot serve on {host}:{port}: {self._error}")

    @property
    def url(self) -> str:
        scheme = "https" if self.ssl is not None else "http"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{scheme}://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    # -- the loop thread -------------------------------------------------------------------------
    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as exc:  # noqa: BLE001 - reported to the starting thread
            self._error = exc
            self._ready.set()
        finally:
            loop.close()

    async def _main(self) -> None:
        self._stop = asyncio.get_running_loop().create_future()
        async with serve(self._client, self.host, self.port, process_request=self._http, ssl=self.ssl,
                         max_size=MAX_PAGE_MESSAGE, compression=None) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._stop

    def _authorised(self, query: str) -> bool:
        if self.token is None:
            return True
        got = parse_qs(query).get("token", [""])[0]
        return secrets.compare_digest(got, self.token)

    def _http(self, connection, request):
        parts = urlsplit(request.path)
        path = parts.path
        if path == "/ws":
            return None if self._authorised(parts.query) else _response(HTTPStatus.FORBIDDEN, b"token required\n")
        if path in ("/", "/index.html"):
            if not self._authorised(parts.query):
                return _response(HTTPStatus.FORBIDDEN, b"token required: use the URL vgrasp printed\n")
            return _response(HTTPStatus.OK, (STATIC_DIR / "index.html").read_bytes(), CONTENT_TYPES[".html"])
        if path.startswith("/static/"):
            rel = path[len("/static/"):]
            target = (STATIC_DIR / rel).resolve()
            if (STATIC_DIR.resolve() in target.parents and target.suffix in CONTENT_TYPES and target.is_file()):
                return _response(HTTPStatus.OK, target.read_bytes(), CONTENT_TYPES[target.suffix])
        return _response(HTTPStatus.NOT_FOUND, b"not found\n")

    async def _client(self, ws) -> None:
        self.clients += 1
        feed = self.feed
        reader = asyncio.ensure_future(self._commands(ws))
        sent_scene = sent_state = sent_frame = -1
        sent_events = 0
        try:
            while not reader.done():
                if feed.scene is not None and feed.scene_version != sent_scene:
                    sent_scene = feed.scene_version
                    await ws.send(json.dumps(feed.scene))
                if feed.events_total > sent_events:
                    new, sent_events = feed.events_since(sent_events)
                    if new:
                        await ws.send(json.dumps({"type": "events", "events": new}, default=str))
                if feed.state is not None and feed.state_version != sent_state:
                    sent_state = feed.state_version
                    await ws.send(json.dumps({**feed.state, "paused": feed.paused}))
                if feed.latest is not None and feed.frame_version != sent_frame:
                    sent_frame = feed.frame_version
                    await ws.send(feed.latest)
                    self.sent += 1
                if not self._news(feed, sent_scene, sent_events, sent_state, sent_frame):
                    # nothing new: look again in POLL_S (or at once when the page's reader ends)
                    await asyncio.wait([reader], timeout=POLL_S)
        except Exception:  # noqa: BLE001 - a client that went away; the session goes on
            pass
        finally:
            reader.cancel()
            self.clients -= 1

    @staticmethod
    def _news(feed, sent_scene: int, sent_events: int, sent_state: int, sent_frame: int) -> bool:
        """Whether the feed has something a client has not been sent yet."""
        return ((feed.scene is not None and feed.scene_version != sent_scene) or feed.events_total > sent_events
                or (feed.state is not None and feed.state_version != sent_state)
                or (feed.latest is not None and feed.frame_version != sent_frame))

    async def _commands(self, ws) -> None:
        try:
            async for msg in ws:
                self.feed.command(msg)
        except Exception:  # noqa: BLE001 - closed
            pass

    def close(self) -> None:
        if self._loop is not None and self._stop is not None and not self._loop.is_closed():
            try:
                self._loop.call_soon_threadsafe(lambda: self._stop.done() or self._stop.set_result(None))
            except RuntimeError:
                pass
        self._thread.join(timeout=5)

    def __enter__(self) -> "ViewServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["CONTENT_TYPES", "STATIC_DIR", "ViewServer", "is_loopback"]
