"""The live page's server: one aiohttp application serving the page, its scripts and one
websocket per open page.

Every request must carry the session's random token (``?token=``, compared in constant time),
name this server in its Host header (a loopback name or an IP address and our port, which
defeats DNS rebinding) and, if it has an Origin, come from this server's own origin; a
websocket must have that Origin. Anything else gets 403. Nothing the page needs comes from
elsewhere: its script and style are ours, the plotting library is uPlot, vendored in
``static/vendor`` (its README gives the version and digests), and the Content-Security-Policy
allows only this origin.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import secrets
import socket
from pathlib import Path

from aiohttp import WSMsgType, web

from cosim.errors import ConfigError
from cosim.live import catalog
from cosim.live.control import PACES, LiveControl
from cosim.run import strict_json

STATIC = Path(__file__).with_name("static")
PAGE_FILES = {"live.js": "text/javascript", "live.css": "text/css",
              "uPlot.iife.min.js": "text/javascript", "uPlot.min.css": "text/css"}
VENDOR = ("uPlot.iife.min.js", "uPlot.min.css")  # in static/vendor
TICK_S = 0.04  # the pages' update period: at most 25 updates a second
GRACE_S = 2.0  # a page reloaded within this reconnects before its run is stopped
MAX_MESSAGE = 64 * 1024  # bytes of one message from a page
MAX_DEPTH = 4  # nesting of one message: {"cmd": "set", "values": {"a.b": 1}} is 2
LOOPBACK = ("127.0.0.1", "::1", "localhost")
HEADERS = {
    "Content-Security-Policy": "default-src 'self'; script-src 'self'; style-src 'self' "
                               "'unsafe-inline'; img-src 'self' data: blob:; connect-src 'self'; "
                               "frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
    "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store", "X-Frame-Options": "DENY",
    "Cross-Origin-Resource-Policy": "same-origin",
}


def check_host(host, flag: str = "--host") -> str:
    """The address to listen on: 'localhost' or an IP address of this machine. An empty one
    (every interface, to asyncio) is refused, and so is a DNS name: a page reached through
    one is refused by the Host check below, against DNS rebinding."""
    if not isinstance(host, str) or not host.strip():
        raise ConfigError(f"{flag} {host!r}: empty; give 127.0.0.1 (this machine only, the "
                          "default) or an IP address of this machine to listen on")
    host = host.strip()
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ConfigError(f"{flag} {host[:60]!r}: not an IP address; give 127.0.0.1, ::1 "
                              "or an address of this machine (the page answers only to IP "
                              "addresses and localhost, against DNS rebinding)") from None
    return host


def beyond_this_machine(host: str) -> bool:
    return host != "localhost" and not ipaddress.ip_address(host).is_loopback


def _addresses(version: int) -> list[str]:
    """This machine's addresses of one IP version, best effort with the standard library:
    the one its default route leaves from (a UDP socket 'connected' to a documentation
    address sends nothing) and those its host name resolves to; loopback last."""
    family, probe, loop = ((socket.AF_INET, "192.0.2.1", "127.0.0.1") if version == 4 else
                           (socket.AF_INET6, "2001:db8::1", "::1"))
    found = []
    with contextlib.suppress(OSError), socket.socket(family, socket.SOCK_DGRAM) as sock:
        sock.connect((probe, 9))
        found.append(sock.getsockname()[0])
    with contextlib.suppress(OSError):
        found += [info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None, family)]
    own = [a for a in dict.fromkeys(found) if not ipaddress.ip_address(a).is_loopback]
    return [*own, loop]


def _host_allowed(host_header: str, port: int) -> bool:
    """A Host of a loopback name or an IP literal, with our port; no other DNS name."""
    host, sep, port_text = host_header.rpartition(":")
    if not sep or port_text != str(port):
        return False
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if host == "localhost":
        return True
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


class LiveServer:
    def __init__(self, control: LiveControl, scenario, view=None, host: str = "127.0.0.1",
                 port: int = 0, title: str = "", grace_s: float = GRACE_S) -> None:
        self.control, self.scenario, self.view = control, scenario, view
        self.grace_s = grace_s
        self.host, self.port, self.title = check_host(host), port, title
        self.token = secrets.token_urlsafe(32)
        self.clients: dict[web.WebSocketResponse, list[int]] = {}  # ws -> [row, note] cursors
        self.closed = asyncio.Event()  # set when the server should end
        self._grace: asyncio.TimerHandle | None = None
        self._runner: web.AppRunner | None = None
        self._ticker: asyncio.Task | None = None
        self._scene_error: str | None = None
        self._hello = self._describe()

    # --- set-up --------------------------------------------------------------------------------
    def _describe(self) -> dict:
        s, v = self.scenario, self.view
        panels = (getattr(v, "panels", None) and v.panels(s)) or catalog.default_panels(s)
        featured = (getattr(v, "controls", None) and v.controls(s)) or []
        about = s.doc.get("description")
        title = self.title or (f"{s.path.name}: {about}" if about else str(s.path))
        return {"title": title, "start_time": s.start_time,
                "stop_time": s.stop_time, "step": s.step, "paces": list(PACES),
                "columns": ["time", *(f"{c}.{n}" for c, n in s.record)],
                "outputs": catalog.outputs(s), "panels": panels, "featured": featured,
                "controls": catalog.controls(s), "has_scene": hasattr(v, "scene"),
                "events": [{"t": e.t, "set": {f"{c}.{n}": x for (c, n), x in e.values.items()}}
                           for e in s.events]}

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_MESSAGE)
        app.on_response_prepare.append(self._headers)
        app.router.add_get("/", self._page)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/ws", self._socket)
        return app

    async def start(self) -> None:
        self._runner = web.AppRunner(self.app(), access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        try:
            await site.start()
        except OSError as exc:
            await self._runner.cleanup()
            raise ConfigError(f"--host {self.host} --port {self.port}: cannot listen there "
                              f"({exc.strerror}); choose another port, or 0 for any free one"
                              ) from None
        self.port = site._server.sockets[0].getsockname()[1]
        self._ticker = asyncio.get_running_loop().create_task(self._tick())

    async def close(self) -> None:
        """The pages get what they have not seen yet (the run's end), then the server ends."""
        if self._ticker:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._ticker
        await self._push(None)
        for ws in list(self.clients):
            with contextlib.suppress(Exception):
                await ws.close()
        if self._runner:
            await self._runner.cleanup()

    def url(self) -> str:
        """The page's URL on this machine."""
        return self.urls()[-1] if self.unspecified() else self._url(self.host)

    def urls(self) -> list[str]:
        """Every URL the page answers at: one, or for an unspecified address (0.0.0.0, ::,
        every interface) one per address of this machine, loopback last."""
        if not self.unspecified():
            return [self._url(self.host)]
        return [self._url(a) for a in _addresses(ipaddress.ip_address(self.host).version)]

    def unspecified(self) -> bool:
        return self.host != "localhost" and ipaddress.ip_address(self.host).is_unspecified

    def family(self) -> str:
        """'IPv4' or 'IPv6': what an unspecified address listens on (asyncio binds '::' with
        IPV6_V6ONLY, so '::' is IPv6 alone)."""
        return f"IPv{ipaddress.ip_address(self.host).version}"

    def _url(self, host: str) -> str:
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.port}/?token={self.token}"

    # --- the checks ----------------------------------------------------------------------------
    def refused(self, request: web.Request) -> str | None:
        """Why a request is refused, or None."""
        if not _host_allowed(request.headers.get("Host", ""), self.port):
            return "the Host header must name this server by a loopback name or address"
        given = request.query.get("token", "")
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            return "a missing or wrong token (open the URL the command printed)"
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"http://{request.headers['Host']}":
            return "a request from another origin"
        if request.headers.get("Sec-Fetch-Site") not in (None, "same-origin", "none"):
            return "a request from another site"
        if request.path == "/ws" and origin is None:
            return "a websocket without an Origin"
        return None

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        why = self.refused(request)
        if why:
            return web.Response(status=403, text=f"forbidden: {why}\n")
        return await handler(request)

    @staticmethod
    async def _headers(request: web.Request, response: web.StreamResponse) -> None:
        response.headers.update(HEADERS)

    # --- the page ------------------------------------------------------------------------------
    async def _page(self, request: web.Request) -> web.Response:
        html = (STATIC / "index.html").read_text().replace("{{TOKEN}}", self.token)
        return web.Response(text=html, content_type="text/html")

    async def _static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name not in PAGE_FILES:
            raise web.HTTPNotFound()
        path = STATIC / "vendor" / name if name in VENDOR else STATIC / name
        return web.FileResponse(path, headers={"Content-Type": PAGE_FILES[name]})

    async def _socket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE)
        await ws.prepare(request)
        if self._grace:
            self._grace.cancel()
            self._grace = None
        c = self.control
        n_rows, n_notes = len(c.rows), len(c.notes)
        hello = {"type": "hello", **self._hello, "rows": c.rows.since(0, n_rows),
                 "notes": c.notes.since(0, n_notes), "state": c.state(),
                 "values": self._values(), "scene": self._scene()}
        await ws.send_str(strict_json(hello, None))
        self.clients[ws] = [n_rows, n_notes]
        c.page_connected()
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    reply = self._answer(msg.data)
                    if reply:
                        await ws.send_str(strict_json(reply, None))
        finally:
            self.clients.pop(ws, None)
            if not self.clients:
                self._grace = asyncio.get_running_loop().call_later(self.grace_s,
                                                                   self._all_closed)
        return ws

    def command(self, text: str) -> dict | None:
        """One message from a page: {"cmd": "pause" | "resume" | "step" | "stop" | "pace" |
        "set", ...}; a reply only for what is refused or needs an answer."""
        try:
            msg = json.loads(text)
        except (ValueError, RecursionError):
            return {"type": "error", "reason": "a message must be JSON, nested at most "
                                              f"{MAX_DEPTH} deep"}
        if _depth(msg) > MAX_DEPTH:
            return {"type": "error", "reason": f"a message is nested at most {MAX_DEPTH} deep"}
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        if not isinstance(cmd, str):
            return {"type": "error", "reason": "a message is {\"cmd\": NAME, ...}, NAME one of "
                                              "pause, resume, step, stop, pace, set"}
        c = self.control
        simple = {"pause": c.pause, "resume": c.resume, "step": c.step,
                  "stop": lambda: c.stop("stopped from the page")}
        if cmd in simple:
            simple[cmd]()
            return None
        if cmd == "pace":
            if not isinstance(msg.get("pace"), str):
                return {"type": "error", "reason": f"pace: one of {', '.join(PACES)}"}
            try:
                c.set_pace(msg.get("pace"))
            except ConfigError as exc:
                return {"type": "error", "reason": str(exc)}
            return None
        if cmd == "set":
            cid, why = c.request(msg.get("values"))
            if why:
                return {"type": "rejected", "id": cid, "client_id": msg.get("client_id"),
                        "set": msg.get("values") if isinstance(msg.get("values"), dict)
                        else None, "reason": why}
            return {"type": "queued", "id": cid, "client_id": msg.get("client_id")}
        return {"type": "error", "reason": f"unknown command {str(cmd)[:30]!r}"}

    def _answer(self, text: str) -> dict | None:
        """``command``, and no message can drop the page: a failure is an error reply."""
        try:
            return self.command(text)
        except Exception as exc:  # noqa: BLE001 - one bad message must not end the page
            return {"type": "error", "reason": f"the message could not be handled "
                                              f"({type(exc).__name__})"}

    def _all_closed(self) -> None:
        """The last page closed and none came back: the run stops, then the server ends."""
        self._grace = None
        if not self.clients:
            self.control.stop("the page was closed")
            self.closed.set()

    # --- updates -------------------------------------------------------------------------------
    def _values(self) -> dict:
        return {f"{c}.{v}": x for (c, v), x in dict(self.control.current).items()}

    def _scene(self) -> dict | None:
        if not self._hello["has_scene"] or self._scene_error or not self.control.rows:
            return None
        values = dict(zip(self._hello["columns"], self.control.rows.last(), strict=True))
        values.update(self._values())
        try:
            return self.view.scene(self.scenario, values)
        except Exception as exc:  # noqa: BLE001 - a broken view must not stop the run
            self._scene_error = f"the top view failed: {type(exc).__name__}: {exc}"[:300]
            self.control.note("error", reason=self._scene_error)
            return None

    async def _tick(self) -> None:
        state = None
        while True:
            await asyncio.sleep(TICK_S)
            if self.clients:
                state = await self._push(state)

    async def _push(self, state: dict | None) -> dict:
        """Send each page the rows and notes it has not seen, and the state if it changed."""
        c = self.control
        n_rows, n_notes, now = len(c.rows), len(c.notes), c.state()
        changed = now != state
        scene = self._scene() if any(cur[0] < n_rows for cur in self.clients.values()) \
            else None
        for ws, cur in list(self.clients.items()):
            if cur[0] >= n_rows and cur[1] >= n_notes and not changed:
                continue
            msg = {"type": "update", "rows": c.rows.since(cur[0], n_rows),
                   "notes": c.notes.since(cur[1], n_notes), "state": now}
            if scene is not None and cur[0] < n_rows:
                msg["scene"] = scene
            cur[0], cur[1] = n_rows, n_notes
            with contextlib.suppress(ConnectionError, RuntimeError):
                await ws.send_str(strict_json(msg, None))
        return now



def _depth(value, limit: int = MAX_DEPTH + 1) -> int:
    """How deep lists and mappings nest in ``value`` (counted up to ``limit``)."""
    if not isinstance(value, dict | list) or limit <= 0:
        return 0
    items = value.values() if isinstance(value, dict) else value
    return 1 + max((_depth(v, limit - 1) for v in items), default=0)
