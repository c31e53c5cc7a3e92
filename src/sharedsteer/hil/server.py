"""The browser UI: driver view, dashboard, operator page, keyboard/gamepad wheel (websockets).

Two processes, one sync point (STYLE.md habit 9). The simulation owns the state; at 50 Hz the
:class:`UiBridge` component publishes a *snapshot* (plain JSON: pose, visible obstacles, wheel
angles and torques, dashboard, rate monitor) through the :class:`UiHub` and takes the
*requests* the browsers sent since the last sync (keyboard/gamepad steering, the button,
operator actions, survey answers). The server process (asyncio + ``websockets``) only forwards
snapshots to the browsers and requests back; it never touches a component, and being its own
process it never holds the interpreter the 1 kHz loop needs.

Pages (static files in ``hil/static``, no build step): ``/`` or ``/driver`` the first-person
view with the dashboard, ``/operator`` live plots, trial control and the rate monitor. The
websocket is ``/ws``. Messages (JSON):

* server -> browser: ``{"type": "scene", ...}`` once per run (road polyline, widths, labels),
  ``{"type": "frame", ...}`` at 50 Hz, ``{"type": "status", ...}`` for session state;
* browser -> server: ``{"type": "input", "steer": -1..1, "button": 0/1}``,
  ``{"type": "operator", "action": "start" | "stop" | "next"}``.

Access (``docs/reliability.md``): every HTTP and websocket request must name the server itself in
``Host`` (and in ``Origin`` when a browser sends one; a websocket must send one), so another web
page or a DNS-rebinding name cannot reach it, and must carry the session's token: a random one
(:func:`secrets.token_urlsafe`) unless ``SHAREDSTEER_UI_TOKEN`` or ``--token-file`` gives one,
printed in the URL (``?token=...``) and then kept in a cookie (``HttpOnly``, ``SameSite=Strict``).
The token reaches the server process through :mod:`multiprocessing`'s pipe, never a command line.
At most :data:`MAX_CONNECTIONS` websockets at once and :data:`MAX_MESSAGE_BYTES` per message
(closed with code 1013 or 1009 and a reason); every browser message is checked by
:func:`validate_request` and an invalid one is answered with ``{"type": "error", "message": ...}``.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import math
import mimetypes
import multiprocessing as mp
import os
import re
import secrets
import select
import signal
import socket
import stat
import time as _time
from collections import deque
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from sharedsteer.errors import InputError
from sharedsteer.hil.priority import drop_realtime_priority
from sharedsteer.hil.rig import is_loopback
from sharedsteer.hil.survey import check_survey
from sharedsteer.scenarios.run import road_of
from sharedsteer.schemes.ids import CHAPTER2, LABELS
from sharedsteer.sim.component import Component

STATIC = Path(__file__).with_name("static")
PAGES = {"/": "driver.html", "/driver": "driver.html", "/operator": "operator.html"}
TOKEN_ENV = "SHAREDSTEER_UI_TOKEN"
MAX_CONNECTIONS = 8
"""Websockets served at once (chosen: a driver view, an operator page and spares)."""
MAX_MESSAGE_BYTES = 65536
"""Largest websocket message accepted (chosen: 16 times the survey's 4000-character comment
limit, so an over-long comment still arrives and is refused with a message the participant sees)."""
OPERATOR_ACTIONS = ("start", "stop", "next")
_TOKEN_CHARS = re.compile(r"^[A-Za-z0-9_.~-]{16,256}$")


def load_ui_token(token_file: str | os.PathLike | None = None, *, environ=None) -> str | None:
    """The UI access token from ``token_file`` (owner-only), else ``$SHAREDSTEER_UI_TOKEN``, else None
    (the server then makes a random one). 16-256 URL-safe characters."""
    environ = os.environ if environ is None else environ
    if token_file is not None:
        path = Path(token_file)
        try:
            mode = path.stat().st_mode
            text = path.read_text(encoding="utf-8").strip()
        except (OSError, UnicodeError) as exc:
            raise InputError(f"--token-file {path}: cannot read it ({getattr(exc, 'strerror', None) or exc})") from None
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise InputError(f"--token-file {path}: readable by other users (mode {stat.S_IMODE(mode):04o}); "
                             f"run chmod 600 {path}")
        source = f"--token-file {path}"
    elif environ.get(TOKEN_ENV):
        text, source = environ[TOKEN_ENV].strip(), f"${TOKEN_ENV}"
    else:
        return None
    if not _TOKEN_CHARS.match(text):
        raise InputError(f"{source}: the UI token must be 16-256 characters from A-Z a-z 0-9 _ . ~ -, got "
                         f"{len(text)} characters; make one with: python -c \"import secrets; "
                         "print(secrets.token_urlsafe(32))\"")
    return text


# --- what the browsers may send ------------------------------------------------------------------


def _finite_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def validate_request(msg: Any, *, survey_content: bool = True) -> dict:
    """Check one browser -> server message against its schema; return it normalised.

    * ``{"type": "input", "steer": number in [-1, 1], "button": 0 | 1 | false | true}``
      (``button`` optional, 0);
    * ``{"type": "operator", "action": "start" | "stop" | "next"}``;
    * ``{"type": "survey", "answers": {...}}``, the answers checked by
      :func:`sharedsteer.hil.session.check_survey` unless ``survey_content`` is False.

    No other key is allowed. Raises :class:`InputError` with a one-line reason.
    """
    if not isinstance(msg, dict):
        raise InputError(f"a message must be a JSON object with a \"type\", got {type(msg).__name__}")
    kind = msg.get("type")
    allowed = {"input": {"type", "steer", "button"}, "operator": {"type", "action"}, "survey": {"type", "answers"}}
    if not isinstance(kind, str) or kind not in allowed:
        raise InputError(f"message type must be one of input, operator, survey; got {str(kind)[:40]!r}")
    extra = set(map(str, msg)) - allowed[kind]
    if extra:
        raise InputError(f"{kind} message has unknown field(s) {', '.join(sorted(extra))[:200]}; allowed: "
                         f"{', '.join(sorted(allowed[kind]))}")
    if kind == "input":
        steer, button = msg.get("steer"), msg.get("button", 0)
        if not _finite_number(steer) or not -1.0 <= steer <= 1.0:
            raise InputError(f"input steer must be a number from -1 to 1, got {str(steer)[:40]}")
        if button not in (0, 1) or isinstance(button, float):  # True == 1 and False == 0 pass
            raise InputError(f"input button must be 0 or 1, got {str(button)[:40]}")
        return {"type": "input", "steer": float(steer), "button": int(button)}
    if kind == "operator":
        action = msg.get("action")
        if not isinstance(action, str) or action not in OPERATOR_ACTIONS:
            raise InputError(f"operator action must be one of {', '.join(OPERATOR_ACTIONS)}, got {str(action)[:40]!r}")
        return {"type": "operator", "action": action}
    if "answers" not in msg:
        raise InputError("survey message needs \"answers\"")
    if not survey_content:
        return {"type": "survey", "answers": msg["answers"]}
    return {"type": "survey", "answers": check_survey(msg["answers"])}


# --- who may connect ----------------------------------------------------------------------------


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``host[:port]`` (``[v6]:port`` for IPv6) -> (host, port) in lower case; None if malformed."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return None
        host, rest = value[1:end], value[end + 1:]
    else:
        host, _, port = value.partition(":")
        rest = ":" + port if _ else ""
    if rest and not (rest.startswith(":") and rest[1:].isdigit()):
        return None
    return host, int(rest[1:]) if rest else None


class AccessPolicy:
    """Which ``Host``/``Origin`` names and which token the server accepts (pure, testable).

    ``names``: the host names the server answers to: the loopback names when it binds
    loopback; the bound address itself otherwise; for a wildcard bind (0.0.0.0, ::) any IP
    literal plus this machine's host name. ``port`` must match too.
    """

    def __init__(self, host: str, port: int, token: str, *, hostnames: tuple[str, ...] = ()):
        self.port, self.token = int(port), token
        self.cookie = f"sharedsteer_token_{self.port}"
        self.wildcard = host in ("", "0.0.0.0", "::")
        names = {"127.0.0.1", "localhost", "::1"} if is_loopback(host) else {host.lower().strip("[]")}
        self.names = names | {h.lower() for h in hostnames if h}

    def host_ok(self, value: str | None) -> bool:
        if not value:
            return False
        parsed = _split_host(value)
        if parsed is None or parsed[1] != self.port:
            return False
        name = parsed[0]
        if name in self.names:
            return True
        if self.wildcard:
            try:
                ipaddress.ip_address(name)
                return True
            except ValueError:
                return False
        return False

    def origin_ok(self, origin: str) -> bool:
        scheme, sep, rest = origin.partition("://")
        return bool(sep) and scheme == "http" and "/" not in rest and self.host_ok(rest)

    def token_of(self, path: str, cookie_header: str | None) -> str | None:
        q = parse_qs(urlsplit(path).query).get("token", [None])[0]
        if q:
            return q
        for part in (cookie_header or "").split(";"):
            k, _, v = part.strip().partition("=")
            if k == self.cookie and v:
                return v
        return None

    def check(self, path: str, headers, *, websocket: bool) -> tuple[int, str] | None:
        """None when the request may proceed, else ``(HTTP status, reason)``."""
        if hasattr(headers, "get_all"):  # websockets' Headers: a repeated header is ambiguous, refuse it
            for name in ("Host", "Origin", "Cookie"):
                if len(headers.get_all(name)) > 1:
                    return 400, f"more than one {name} header"
        if not self.host_ok(headers.get("Host")):
            return 421, f"Host {str(headers.get('Host'))[:80]!r} is not this server; open the URL the command printed"
        origin = headers.get("Origin")
        if origin is None and websocket:
            return 403, "a websocket must send Origin"
        if origin is not None and not self.origin_ok(origin):
            return 403, f"Origin {origin[:80]!r} may not use this server"
        token = self.token_of(path, headers.get("Cookie"))
        if token is None or not hmac.compare_digest(token.encode(), self.token.encode()):
            return 403, "access token missing or wrong: open the URL with ?token=... that the command printed"
        return None


class UiHub:
    """The simulation side of the UI: a datagram socket to the server process.

    :meth:`set_scene`, :meth:`publish` and :meth:`set_status` send one JSON datagram each and
    never block (a frame the server cannot take at once is dropped and counted);
    :meth:`take_requests` drains what the browsers sent; :meth:`wait_for_action` and
    :meth:`wait_for_survey` block between trials. Only the simulation thread calls them.
    """

    def __init__(self, sock):
        self._sock = sock
        self._sock.setblocking(False)
        self._pending: deque = deque(maxlen=1000)
        self._actions: deque = deque(maxlen=100)
        self._surveys: deque = deque(maxlen=10)
        self.frames_published = 0
        self.dropped = 0
        self.invalid = 0

    def _send(self, message: dict) -> None:
        try:
            self._sock.send(json.dumps(message, allow_nan=False, default=str).encode())
        except (BlockingIOError, InterruptedError):
            self.dropped += 1
        except OSError:  # the server process is gone; the run goes on without a display
            self.dropped += 1

    def set_scene(self, scene: dict) -> None:
        self._send(dict(scene, type="scene"))

    def publish(self, frame: dict) -> None:
        self._send(dict(frame, type="frame"))
        self.frames_published += 1

    def set_status(self, **status) -> None:
        self._send(dict(status, type="status"))

    def _drain(self, timeout: float | None = 0.0) -> None:
        if timeout is None or timeout > 0:
            r, _, _ = select.select([self._sock], [], [], timeout)
            if not r:
                return
        while True:
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            try:
                self.post(json.loads(data))
            except (ValueError, RecursionError):  # not JSON; post counts the invalid ones
                self.invalid += 1

    def take_requests(self) -> list[dict]:
        """Every request the browsers sent since the last call (the sync point)."""
        self._drain()
        out = list(self._pending)
        self._pending.clear()
        return out

    def post(self, request: Any) -> bool:
        """Queue a request as if a browser had sent it (tests, scripted operators).

        The message is checked by :func:`validate_request` (survey answers are the session's
        to check, so that the participant is told what was wrong); an invalid one is dropped
        and counted in :attr:`invalid`. Returns whether it was queued.
        """
        try:
            request = validate_request(request, survey_content=False)
        except InputError:
            self.invalid += 1
            return False
        if request["type"] == "operator":
            self._actions.append(request["action"])
        elif request["type"] == "survey":
            self._surveys.append(request["answers"])
        self._pending.append(request)
        return True

    def wait_for_action(self, actions=("start", "next"), timeout: float | None = None) -> str | None:
        """Block until the operator sends one of ``actions``; return it (None on timeout)."""
        deadline = None if timeout is None else _time.monotonic() + timeout
        while True:
            self._drain()
            while self._actions:
                a = self._actions.popleft()
                if a in actions:
                    return a
            self._pending.clear()  # steering between trials means nothing
            remaining = None if deadline is None else deadline - _time.monotonic()
            if remaining is not None and remaining <= 0:
                return None
            self._drain(0.2 if remaining is None else min(remaining, 0.2))

    def wait_for_survey(self, timeout: float | None = None) -> Any:
        """Block until the driver view submits survey answers; return them as sent (the
        session checks them with :func:`~sharedsteer.hil.session.check_survey`)."""
        deadline = None if timeout is None else _time.monotonic() + timeout
        while True:
            self._drain()
            if self._surveys:
                return self._surveys.popleft()
            remaining = None if deadline is None else deadline - _time.monotonic()
            if remaining is not None and remaining <= 0:
                raise InputError("no survey answers arrived from the driver view")
            self._drain(0.2 if remaining is None else min(remaining, 0.2))


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


class UiBridge(Component):
    """The UI's sync point in the diagram: every 10 ms it takes the browsers' requests; every
    other call (50 Hz) it publishes a snapshot. A beep is latched until published. An operator
    ``stop`` ends the run ("stopped by the operator")."""

    FRAME_INPUTS = ("x", "y", "heading", "speed", "station", "lateral_offset", "steering_angle", "automation_setpoint",
                    "driver_setpoint", "automation_torque", "driver_torque", "motor_torque", "hmi_message", "beep",
                    "engaged_symbol", "take_over_request", "scheme_state", "automation_engaged", "achieved_rate",
                    "deadline_misses", "period_error", "device_latency", "safe_state", "safe_reason", "button")
    inputs = FRAME_INPUTS + ("human_obstacles",)
    outputs = ("ui_steer", "ui_button")

    def __init__(self, hub: UiHub, scene: dict, *, period: float = 0.01, publish_every: int = 2, name: str = "ui",
                 offset: float = 0.0):
        self.name, self.period, self.hub, self.scene = name, period, hub, scene
        self.offset = float(offset)
        self.publish_every = int(publish_every)
        self.input_defaults = {k: ("" if k in ("hmi_message", "scheme_state", "safe_reason") else 0.0)
                               for k in self.inputs}
        self.input_defaults["human_obstacles"] = ()
        self.reset(None)

    def reset(self, rng):
        self._k = 0
        self._steer, self._button = 0.0, 0
        self._beep = 0
        self._stop = False
        self._scene_sent = False

    def initial_outputs(self):
        return {"ui_steer": 0.0, "ui_button": 0}

    def update(self, time, u):
        if not self._scene_sent:
            self.hub.set_scene(self.scene)
            self._scene_sent = True
        for r in self.hub.take_requests():
            kind = r.get("type")
            if kind == "input":  # validated by UiHub.post: steer in [-1, 1], button 0/1
                self._steer, self._button = r["steer"], r["button"]
            elif kind == "operator" and r.get("action") == "stop":
                self._stop = True
        self._beep |= int(bool(u["beep"]))
        if self._k % self.publish_every == 0:
            frame = {k: (u[k] if isinstance(u[k], str) else _num(u[k])) for k in self.FRAME_INPUTS}
            frame["time"] = time
            frame["beep"] = self._beep
            frame["obstacles"] = [_obstacle(o) for o in u["human_obstacles"]]
            self.hub.publish(frame)
            self._beep = 0
        self._k += 1
        return {"ui_steer": self._steer, "ui_button": self._button}

    @property
    def stopped(self) -> bool:
        """Whether the operator pressed Stop during this run (the run is aborted, not completed)."""
        return self._stop

    def done(self):
        return "stopped by the operator" if self._stop else None


def _obstacle(o) -> dict:
    sh = o.shape
    if hasattr(sh, "radius"):
        return {"index": o.index, "x": sh.x, "y": sh.y, "radius": sh.radius, "kind": "cylinder"}
    return {"index": o.index, "x": sh.x, "y": sh.y, "radius": max(sh.semi_axis_along, sh.semi_axis_across),
            "kind": "ellipse"}


def scene_of(scenario, scheme: str, trial: dict | None = None) -> dict:
    """The static description of a run for the browser: road polyline (every 2 m), half width,
    shoulder width, condition label (shown on the Chapter 2 dashboard), lane offset."""
    road = road_of(scenario)
    cl = road.centerline
    s = np.arange(0.0, cl.length, 2.0)
    x, y = cl.to_cartesian(s, np.zeros_like(s))
    lo, hi = road.edge_offsets
    return {"road": {"x": np.round(x, 3).tolist(), "y": np.round(y, 3).tolist(), "closed": bool(cl.closed),
                     "left": float(hi), "right": float(lo), "shoulder": 6.0},
            "lane_offset": scenario.lane_offset, "scheme": scheme, "label": LABELS.get(scheme, scheme),
            "show_label": scheme in CHAPTER2, "scenario": scenario.name, "speed": scenario.speed,
            "trial": trial or {}}


def add_ui_bridge(b, hub: UiHub, *, scenario, scheme: str, trial: dict | None = None) -> UiBridge:
    """Add the :class:`UiBridge` to a real-time diagram and wire every signal it shows."""
    # the display does not share a tick with the agents or the recorder (hil/runtime.py)
    bridge = b.add(UiBridge(hub, scene_of(scenario, scheme, trial), period=scenario.control_period, offset=0.003))
    sources = {"station": "road", "lateral_offset": "road", "human_obstacles": "world",
               "automation_setpoint": "automation", **{k: "scheme" for k in ("hmi_message", "beep", "engaged_symbol",
                                                                                 "take_over_request", "scheme_state",
                                                                                 "automation_engaged")},
               **{k: "rate_monitor" for k in ("achieved_rate", "deadline_misses", "period_error")},
               "safe_state": "safety", "safe_reason": "safety"}
    for port in UiBridge.inputs:
        try:
            b.connect(f"{sources.get(port, 'plant')}.{port}", f"ui.{port}")
        except InputError:
            pass  # a signal this run does not have (no automation under manual control)
    b.connect("ui.ui_steer", "plant.ui_steer")
    b.connect("ui.ui_button", "plant.ui_button")
    return bridge


def _serve(sock, host: str, port: int, token: str, hostnames: tuple) -> None:  # pragma: no cover - child process
    """The server process: pages, websocket, and the datagram link to the simulation."""
    # lazy: websockets is the optional extra "hil"; only the server process needs it
    from websockets.asyncio.server import broadcast, serve
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    drop_realtime_priority()  # never at the 1 kHz loop's real-time priority (hil.priority)

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the simulation's to handle
    sock.setblocking(False)
    clients: set = set()
    latest: dict = {}
    policy: list[AccessPolicy] = []  # set once the port is known

    def plain(status: int, text: str) -> Response:
        body = (text + "\n").encode()
        return Response(status, {400: "Bad Request", 403: "Forbidden", 404: "Not Found",
                                 421: "Misdirected Request", 503: "Service Unavailable"}.get(status, "Error"),
                        Headers([("Content-Type", "text/plain; charset=utf-8"), ("Content-Length", str(len(body))),
                                 ("Cache-Control", "no-store")]), body)

    async def process_request(connection, request):
        path = urlsplit(request.path).path
        if not policy:  # the port is known a moment after the socket listens
            return plain(503, "starting; try again")
        refused = policy[0].check(request.path, request.headers, websocket=path == "/ws")
        if refused is not None:
            return plain(*refused)
        if path == "/ws":
            return None
        name = PAGES.get(path)
        if name is None and path.startswith("/static/"):
            name = path[len("/static/"):]
        target = (STATIC / name).resolve() if name else None
        if target is None or STATIC.resolve() not in target.parents or not target.is_file():
            return plain(404, f"no page {path}; pages: /driver, /operator")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        body = target.read_bytes()
        headers = [("Content-Type", ctype), ("Content-Length", str(len(body))), ("Cache-Control", "no-store"),
                   ("X-Content-Type-Options", "nosniff"), ("X-Frame-Options", "DENY"),
                   ("Referrer-Policy", "no-referrer")]
        # the token from the URL is kept in a cookie for the page's scripts, styles and websocket
        headers.append(("Set-Cookie", f"{policy[0].cookie}={token}; HttpOnly; SameSite=Strict; Path=/"))
        return Response(200, "OK", Headers(headers), body)

    async def reply_error(ws, message: str, request: str | None) -> None:
        await ws.send(json.dumps({"type": "error", "message": message, "request": request}))

    async def handler(ws):
        if len(clients) >= MAX_CONNECTIONS:
            await ws.close(1013, f"too many connections: at most {MAX_CONNECTIONS} browsers at once")
            return
        clients.add(ws)
        try:
            for kind in ("status", "scene", "frame"):
                if kind in latest:
                    await ws.send(latest[kind])
            async for raw in ws:
                if isinstance(raw, bytes):
                    await reply_error(ws, "messages must be JSON text, got a binary frame", None)
                    continue
                try:
                    msg = json.loads(raw)
                except (ValueError, RecursionError):
                    await reply_error(ws, "a message must be JSON", None)
                    continue
                kind = msg.get("type") if isinstance(msg, dict) else None
                try:
                    checked = validate_request(msg)
                except InputError as exc:
                    await reply_error(ws, str(exc), kind if isinstance(kind, str) else None)
                    try:  # refused survey answers still go to the session, which keeps them on disk
                        checked = validate_request(msg, survey_content=False) if kind == "survey" else None
                    except InputError:
                        checked = None
                    if checked is None:
                        continue
                try:
                    sock.send(json.dumps(checked).encode())
                except OSError:
                    pass
        except Exception:  # a connection that breaks mid-message ends only itself
            pass
        finally:
            clients.discard(ws)

    async def main():
        loop = asyncio.get_running_loop()
        stopped = asyncio.Event()

        def on_datagram():
            while True:
                try:
                    data = sock.recv(1 << 21)
                except (BlockingIOError, InterruptedError):
                    return
                except OSError:
                    stopped.set()
                    return
                if not data or data == b"stop":
                    stopped.set()
                    return
                text = data.decode()
                kind = json.loads(text).get("type")
                latest[kind] = text
                if clients:
                    broadcast(list(clients), text)

        try:
            server = await serve(handler, host, port, process_request=process_request, compression=None,
                                 max_size=MAX_MESSAGE_BYTES, max_queue=16)
        except OSError as exc:
            sock.send(json.dumps({"type": "error", "message": str(exc.strerror)}).encode())
            return
        bound = server.sockets[0].getsockname()[1]
        policy.append(AccessPolicy(host, bound, token, hostnames=hostnames))
        sock.setblocking(True)
        sock.send(json.dumps({"type": "ready", "port": bound}).encode())
        sock.setblocking(False)
        loop.add_reader(sock.fileno(), on_datagram)
        await stopped.wait()
        server.close(close_connections=True)
        try:
            await asyncio.wait_for(server.wait_closed(), 1.0)
        except asyncio.TimeoutError:  # a browser that does not answer the close handshake
            pass

    asyncio.run(main())


class UiServer:
    """Serves the pages and the websocket from its own process.

    The websocket server runs in a child process so that it never competes with the 1 kHz loop
    for the interpreter; the simulation talks to it through :attr:`hub` (a :class:`UiHub`, one
    non-blocking datagram per message).

    Parameters
    ----------
    port
        TCP port (0 picks a free one; read :attr:`port` after :meth:`start`).
    host
        Address to bind: 127.0.0.1 by default. Another address serves the network; the token
        is required all the same, but it travels in clear (plain HTTP): prefer an SSH tunnel.
    token
        The access token every request must carry (:func:`load_ui_token`); None makes a random
        one (:attr:`token`), so a UI is never open without one, loopback included.
    """

    def __init__(self, port: int = 8765, *, host: str = "127.0.0.1", token: str | None = None):
        if not (0 <= int(port) < 65536):
            raise InputError(f"--ui-port must be 0..65535, got {port!r}")
        self.host, self.port = host, int(port)
        self.token = token or secrets.token_urlsafe(32)
        self.hub: UiHub | None = None
        self._process = None

    def url(self, page: str = "driver") -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        if host in ("0.0.0.0", "[::]", ""):
            host = socket.gethostname()
        return f"http://{host}:{self.port}/{page}?token={self.token}"

    def start(self, timeout: float = 30.0) -> "UiServer":
        try:
            import websockets  # noqa: F401  # lazy: the optional extra "hil", checked before starting
        except ImportError:
            raise InputError("the browser UI needs websockets: pip install 'sharedsteer[hil]'") from None
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        for sk in (mine, theirs):
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 21)
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        hostnames = ()
        if self.host in ("", "0.0.0.0", "::"):
            hostnames = (socket.gethostname(), socket.getfqdn())
        # spawn: the arguments (the token among them) go to the child through a pipe, not argv
        ctx = mp.get_context("spawn")
        self._process = ctx.Process(target=_serve, args=(theirs, self.host, self.port, self.token, hostnames),
                                    daemon=True, name="sharedsteer-ui")
        self._process.start()
        theirs.close()
        r, _, _ = select.select([mine], [], [], timeout)
        msg = json.loads(mine.recv(65536)) if r else {"type": "error", "message": "no answer"}
        if msg.get("type") != "ready":
            self._process.terminate()
            mine.close()
            raise InputError(f"cannot serve the UI on {self.host}:{self.port} ({msg.get('message')}); "
                             "choose another --ui-port")
        self.port = int(msg["port"])
        self.hub = UiHub(mine)
        return self

    def stop(self) -> None:
        if self._process is None:
            return
        try:
            self.hub._sock.setblocking(True)
            self.hub._sock.send(b"stop")
        except OSError:
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        self.hub._sock.close()
        self._process = None
