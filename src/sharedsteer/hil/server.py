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

The server binds 127.0.0.1; any other address needs an access token, which every page and
websocket request must then carry as ``?token=...``.
"""

from __future__ import annotations

import asyncio
import json
import math
import mimetypes
import time as _time
from collections import deque
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from sharedsteer.errors import InputError
from sharedsteer.hil.rig import check_bind_host
from sharedsteer.sim.component import Component

STATIC = Path(__file__).with_name("static")
PAGES = {"/": "driver.html", "/driver": "driver.html", "/operator": "operator.html"}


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
        import select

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
                msg = json.loads(data)
            except ValueError:
                continue
            kind = msg.get("type")
            if kind == "operator":
                self._actions.append(msg.get("action"))
            elif kind == "survey":
                self._surveys.append(msg.get("answers") or {})
            self._pending.append(msg)

    def take_requests(self) -> list[dict]:
        """Every request the browsers sent since the last call (the sync point)."""
        self._drain()
        out = list(self._pending)
        self._pending.clear()
        return out

    def post(self, request: dict) -> None:
        """Queue a request as if a browser had sent it (tests, scripted operators)."""
        self._pending.append(request)
        if request.get("type") == "operator":
            self._actions.append(request.get("action"))
        elif request.get("type") == "survey":
            self._surveys.append(request.get("answers") or {})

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

    def wait_for_survey(self, timeout: float | None = None) -> dict:
        """Block until the driver view submits valid survey answers; return them."""
        from sharedsteer.hil.session import check_survey

        deadline = None if timeout is None else _time.monotonic() + timeout
        while True:
            self._drain()
            while self._surveys:
                try:
                    return check_survey(self._surveys.popleft())
                except InputError:
                    continue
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

    def __init__(self, hub: UiHub, scene: dict, *, period: float = 0.01, publish_every: int = 2, name: str = "ui"):
        self.name, self.period, self.hub, self.scene = name, period, hub, scene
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
            if kind == "input":
                s = _num(r.get("steer"))
                self._steer = max(-1.0, min(1.0, s)) if s is not None else 0.0
                self._button = int(bool(r.get("button")))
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
    import numpy as np

    from sharedsteer.scenarios.run import road_of
    from sharedsteer.schemes.registry import CHAPTER2, LABELS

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
    bridge = b.add(UiBridge(hub, scene_of(scenario, scheme, trial), period=scenario.control_period))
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


def _serve(sock, host: str, port: int, token: str | None) -> None:  # pragma: no cover - child process
    """The server process: pages, websocket, and the datagram link to the simulation."""
    import signal

    from websockets.asyncio.server import broadcast, serve

    from sharedsteer.hil.priority import drop_realtime_priority

    drop_realtime_priority()  # never at the 1 kHz loop's real-time priority (hil.priority)
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the simulation's to handle
    sock.setblocking(False)
    clients: set = set()
    latest: dict = {}

    def authorized(path: str) -> bool:
        return not token or parse_qs(urlsplit(path).query).get("token", [None])[0] == token

    async def process_request(connection, request):
        path = urlsplit(request.path).path
        if not authorized(request.path):
            return connection.respond(403, "access token missing or wrong: add ?token=...\n")
        if path == "/ws":
            return None
        name = PAGES.get(path)
        if name is None and path.startswith("/static/"):
            name = path[len("/static/"):]
        target = (STATIC / name).resolve() if name else None
        if target is None or STATIC.resolve() not in target.parents or not target.is_file():
            return connection.respond(404, f"no page {path}; pages: /driver, /operator\n")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        body = target.read_bytes()
        return Response(200, "OK", Headers([("Content-Type", ctype), ("Content-Length", str(len(body))),
                                            ("Cache-Control", "no-store")]), body)

    async def handler(ws):
        clients.add(ws)
        try:
            for kind in ("status", "scene", "frame"):
                if kind in latest:
                    await ws.send(latest[kind])
            async for raw in ws:
                try:
                    msg = json.loads(raw)
                except (TypeError, ValueError):
                    continue
                if isinstance(msg, dict) and msg.get("type") in ("input", "operator", "survey"):
                    try:
                        sock.send(json.dumps(msg).encode())
                    except OSError:
                        pass
        except Exception:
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
                if not data:
                    stopped.set()
                    return
                if data == b"stop":
                    stopped.set()
                    return
                text = data.decode()
                kind = json.loads(text).get("type")
                latest[kind] = text
                if clients:
                    broadcast(list(clients), text)

        try:
            server = await serve(handler, host, port, process_request=process_request, compression=None,
                                 max_size=65536)
        except OSError as exc:
            sock.send(json.dumps({"type": "error", "message": str(exc.strerror)}).encode())
            return
        sock.setblocking(True)
        sock.send(json.dumps({"type": "ready", "port": server.sockets[0].getsockname()[1]}).encode())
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
        Address to bind: 127.0.0.1 by default; anything else requires ``token``.
    token
        Access token required as ``?token=`` on every request when set.
    """

    def __init__(self, port: int = 8765, *, host: str = "127.0.0.1", token: str | None = None):
        check_bind_host(host, token)
        self.host, self.port, self.token = host, int(port), token
        self.hub: UiHub | None = None
        self._process = None

    def url(self, page: str = "driver") -> str:
        q = f"?token={self.token}" if self.token else ""
        return f"http://{self.host}:{self.port}/{page}{q}"

    def start(self, timeout: float = 30.0) -> "UiServer":
        import multiprocessing as mp
        import select
        import socket

        try:
            import websockets  # noqa: F401
        except ImportError:
            raise InputError("the browser UI needs websockets: pip install 'sharedsteer[hil]'") from None
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        for sk in (mine, theirs):
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 21)
            sk.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        ctx = mp.get_context("spawn")
        self._process = ctx.Process(target=_serve, args=(theirs, self.host, self.port, self.token), daemon=True,
                                    name="sharedsteer-ui")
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
