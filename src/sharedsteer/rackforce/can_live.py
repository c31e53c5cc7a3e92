"""The rack force estimators on a live CAN bus (python-can): decode inputs, publish estimates.

A :class:`CanRackForceNode` listens on a python-can bus (socketcan on Linux, any python-can
interface, or python-can's in-process ``virtual`` bus for tests), decodes the input frames with a
DBC (cantools) and the same JSON mapping as CAN logs (:mod:`sharedsteer.rackforce.can_input`),
and on every *trigger* frame steps a :class:`~sharedsteer.rackforce.estimators.StreamingEstimator`
with the latest value of every mapped signal (zero-order hold) at the trigger frame's timestamp,
then encodes and sends the estimate frame. It measures, per estimate, the time from the trigger
frame's timestamp to the moment the estimate frame was handed to the bus.

The mapping adds two entries to the log mapping::

    "trigger": "Steering",
    "estimate": {"message": "RackForceEstimate",
                 "signals": {"rack_force": {"signal": "RackForce", "scale": 1.0},
                             "aligning_moment": {"signal": "AligningMoment"},
                             "column_torque": {"signal": "ColumnTorque"},
                             "counter": {"signal": "Counter"}}}

``trigger`` is a DBC message name (default: the message that carries ``steering_angle``); put it
last in each input cycle so that an estimate uses the cycle's other values. Every estimate signal
entry means, as for the inputs, ``SI value = scale * DBC value + offset``; its keys are the
estimator outputs (``rack_force``, ``aligning_moment``, ``slip_angle_front``, ``lateral_speed``,
``yaw_rate``, the rigid ring's ``effective_height`` ... ``contact_normal_force``),
``column_torque`` (:meth:`StreamingEstimator.column_torque`) and ``counter`` (the estimate number
modulo the signal's range, for the receiver to detect a lost frame). Signals of the estimate
message that are not mapped are sent as 0. A value outside its DBC signal's range is sent at the
range limit and counted in :attr:`NodeStats.saturated`, never dropped silently.

Examples
--------
>>> import can  # doctest: +SKIP
>>> node = CanRackForceNode("car.dbc", "map.json", model="brush")  # doctest: +SKIP
>>> with can.Bus(interface="socketcan", channel="can0") as bus:  # doctest: +SKIP
...     stats = node.serve(bus, duration_s=60.0)
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import json
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from sharedsteer.errors import InputError, require_positive
from sharedsteer.rackforce.can_input import can_libraries, read_mapping
from sharedsteer.rackforce.estimators import OUTPUT_COLUMNS, RIGID_RING_COLUMNS, StreamingEstimator

#: Thread switch interval for a live node that shares its process with other Python threads (s).
#: Chosen and measured (docs/rack-force.md, "Live CAN"): with the interpreter's default 5 ms a node
#: woken by a frame waits up to 5 ms for the interpreter lock held by the sending thread (p99
#: 4.2-5.8 ms on the virtual bus, quiet 2-core machine); at 0.2 ms p99 is 0.5-1.5 ms.
LIVE_SWITCH_INTERVAL_S = 2e-4

ESTIMATE_KEYS = OUTPUT_COLUMNS + RIGID_RING_COLUMNS + ("column_torque", "counter")
_INPUT_KEYS = ("steering_angle", "lateral_slope", "longitudinal_slope", "speed",
               "wheel_speed_rear_left", "wheel_speed_rear_right")


def load_dbc(dbc):
    """A cantools database from a path or DBC text; errors name the file.

    Parameters
    ----------
    dbc : str or Path
        A .dbc file, or DBC text (anything with a newline).

    Returns
    -------
    cantools.database.Database
        The database.

    Raises
    ------
    InputError
        For a missing or unreadable file or text.

    Examples
    --------
    >>> dbc = ('VERSION ""\\nBS_:\\nBU_: ECU EST\\n'
    ...        'BO_ 256 Steering: 8 ECU\\n SG_ SteeringWheelAngle : 0|16@1- (0.1,0) [-780|780] "deg" EST\\n'
    ...        'BO_ 257 Vehicle: 8 ECU\\n SG_ Speed : 0|16@1+ (0.01,0) [0|300] "m/s" EST\\n'
    ...        ' SG_ Roll : 16|16@1- (0.0001,0) [-3|3] "rad" EST\\n'
    ...        'BO_ 512 RackForceEstimate: 8 EST\\n SG_ RackForce : 0|32@1- (0.01,0) [-20000|20000] "N" ECU\\n')
    >>> load_dbc(dbc).get_message_by_name("Steering").frame_id
    256
    >>> load_dbc("/nonexistent.dbc")
    Traceback (most recent call last):
    ...
    sharedsteer.errors.InputError: DBC file /nonexistent.dbc does not exist; give the bus's .dbc file
    """
    _, cantools = can_libraries()

    if not isinstance(dbc, (str, Path)) or ("\n" not in str(dbc)):
        p = Path(dbc)
        if not p.exists():
            raise InputError(f"DBC file {p} does not exist; give the bus's .dbc file")
        try:
            return cantools.database.load_file(str(p))
        except Exception as exc:  # cantools raises several parse error types
            raise InputError(f"cannot read DBC {p}: {exc}") from None
    try:
        return cantools.database.load_string(str(dbc), "dbc")
    except Exception as exc:
        raise InputError(f"cannot read the DBC text: {exc}") from None


@dataclasses.dataclass
class NodeStats:
    """Counters and latencies of a :class:`CanRackForceNode` (latencies in seconds).

    Parameters
    ----------
    frames_in : int
        Input frames received.
    estimates_out : int
        Estimate frames produced.
    waiting_for_signals : int
        Triggers before every mapped signal had arrived.
    out_of_order : int
        Triggers whose timestamp did not increase (skipped).
    decode_errors : int
        Frames the DBC could not decode (skipped).
    saturated : dict of str to int
        Per estimate signal, values sent at the DBC range limit.
    latencies_s : list of float
        Trigger timestamp to send, per estimate (s).
    processing_s : list of float
        Receive to send, per estimate (s).

    Examples
    --------
    >>> NodeStats(frames_in=3).summary()["trigger_to_send"]   # no estimate yet
    {'p50_us': None, 'p99_us': None, 'max_us': None}
    """

    frames_in: int = 0
    estimates_out: int = 0
    waiting_for_signals: int = 0
    out_of_order: int = 0
    decode_errors: int = 0
    saturated: dict[str, int] = dataclasses.field(default_factory=dict)
    latencies_s: list[float] = dataclasses.field(default_factory=list)
    processing_s: list[float] = dataclasses.field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """Counts and the 50th/99th percentile and maximum of both latencies, in microseconds.

        Returns
        -------
        dict
            The counters, ``trigger_to_send`` and ``processing`` (``p50_us``, ``p99_us``, ``max_us``).
        """
        def pct(xs):
            if not xs:
                return {"p50_us": None, "p99_us": None, "max_us": None}
            a = np.asarray(xs) * 1e6
            return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
                    "max_us": float(a.max())}

        return {"frames_in": self.frames_in, "estimates_out": self.estimates_out,
                "waiting_for_signals": self.waiting_for_signals, "out_of_order": self.out_of_order,
                "decode_errors": self.decode_errors, "saturated": dict(self.saturated),
                "trigger_to_send": pct(self.latencies_s), "processing": pct(self.processing_s)}


class CanRackForceNode:
    """Decode input frames, step a streaming rack force estimator, encode the estimate frame.

    Parameters
    ----------
    dbc : path or str
        The DBC file of the bus (or its text), with the input messages and the estimate message.
    mapping : path or dict
        The log mapping of :mod:`~sharedsteer.rackforce.can_input` plus ``estimate`` (required)
        and ``trigger`` (optional), see the module docstring.
    model : str
        ``linear``, ``brush`` or ``rigid_ring``; further keyword options go to
        :class:`~sharedsteer.rackforce.estimators.StreamingEstimator` (``vehicle``, ``tire``, ...).
    record : bool
        Keep every estimate's time, inputs and outputs in :attr:`records` (for a replay or a CSV).
    **options
        Options of :class:`~sharedsteer.rackforce.estimators.StreamingEstimator`.

    Raises
    ------
    InputError
        For a bad DBC or mapping: the entry, message or signal is named.

    Examples
    --------
    One estimate per ``Steering`` frame (the trigger), from frames handed over one by one:

    >>> import math
    >>> import can
    >>> dbc = ('VERSION ""\\nBS_:\\nBU_: ECU EST\\n'
    ...        'BO_ 256 Steering: 8 ECU\\n SG_ SteeringWheelAngle : 0|16@1- (0.1,0) [-780|780] "deg" EST\\n'
    ...        'BO_ 257 Vehicle: 8 ECU\\n SG_ Speed : 0|16@1+ (0.01,0) [0|300] "m/s" EST\\n'
    ...        ' SG_ Roll : 16|16@1- (0.0001,0) [-3|3] "rad" EST\\n'
    ...        'BO_ 512 RackForceEstimate: 8 EST\\n SG_ RackForce : 0|32@1- (0.01,0) [-20000|20000] "N" ECU\\n')
    >>> mapping = {"steering_angle": {"signal": "SteeringWheelAngle", "scale": math.pi / 180 / 16.0},
    ...            "speed": {"signal": "Speed"}, "lateral_slope": {"signal": "Roll"},
    ...            "estimate": {"message": "RackForceEstimate", "signals": {"rack_force": {"signal": "RackForce"}}}}
    >>> node = CanRackForceNode(dbc, mapping, model="brush")
    >>> db = node.db
    >>> for k in range(250):   # 1 s at 250 Hz: 8 m/s, 18 deg at the wheel
    ...     _ = node.handle(can.Message(timestamp=0.004 * k, arbitration_id=257, is_extended_id=False,
    ...                                 data=db.encode_message(257, {"Speed": 8.0, "Roll": 0.0})))
    ...     frame = node.handle(can.Message(timestamp=0.004 * k + 0.001, arbitration_id=256,
    ...                                     is_extended_id=False,
    ...                                     data=db.encode_message(256, {"SteeringWheelAngle": 18.0})))
    >>> node.stats.estimates_out, bool(db.decode_message(frame.arbitration_id, frame.data)["RackForce"] < 0.0)
    (250, True)
    """

    def __init__(self, dbc, mapping, *, model: str = "brush", record: bool = False, **options):
        self.db = load_dbc(dbc)
        m = read_mapping(_log_part(mapping))
        self.mapping = m
        full = _as_dict(mapping)
        est = full.get("estimate")
        if not isinstance(est, dict) or "message" not in est or not isinstance(est.get("signals"), dict):
            raise InputError("mapping entry 'estimate' must be {\"message\": NAME, \"signals\": {OUTPUT: "
                             "{\"signal\": NAME, \"scale\": s, \"offset\": o}}}; see docs/rack-force.md")
        self.out_msg = self._message(est["message"], "estimate message")
        out_signals = {s.name: s for s in self.out_msg.signals}
        self._out: list[tuple[str, str, float, float, float, float]] = []
        for key, e in est["signals"].items():
            if key not in ESTIMATE_KEYS:
                raise InputError(f"mapping 'estimate' signal {key!r} is not an estimate; choose from "
                                 f"{', '.join(ESTIMATE_KEYS)}")
            if not isinstance(e, dict) or e.get("signal") not in out_signals:
                raise InputError(f"mapping 'estimate' {key!r}: signal {e.get('signal') if isinstance(e, dict) else e!r} "
                                 f"is not in message {self.out_msg.name} (signals: {', '.join(out_signals)})")
            if key in RIGID_RING_COLUMNS and model != "rigid_ring":
                raise InputError(f"mapping 'estimate' {key!r} is a rigid_ring output; use --model rigid_ring "
                                 "or remove it")
            s = out_signals[e["signal"]]
            scale = float(e.get("scale", 1.0))
            if scale == 0.0 or not math.isfinite(scale):
                raise InputError(f"mapping 'estimate' {key!r}: scale must be a non-zero number, got {scale}")
            lo, hi = _signal_range(s)
            self._out.append((key, s.name, scale, float(e.get("offset", 0.0)), lo, hi))
        self._template = {s.name: 0.0 for s in self.out_msg.signals}
        # inputs: DBC signal name -> (column, scale, offset)
        wanted = {k: m[k] for k in _INPUT_KEYS if k in m}
        if "speed" in wanted:
            wanted.pop("wheel_speed_rear_left", None)
            wanted.pop("wheel_speed_rear_right", None)
        sig_owner = {s.name: msg for msg in self.db.messages for s in msg.signals}
        missing = [f"{k} ({e['signal']})" for k, e in wanted.items() if e["signal"] not in sig_owner]
        if missing:
            raise InputError(f"mapped input signals not in the DBC: {', '.join(missing)}")
        self._inputs = {e["signal"]: (k, float(e.get("scale", 1.0)), float(e.get("offset", 0.0)))
                        for k, e in wanted.items()}
        self._input_ids = {sig_owner[e["signal"]].frame_id for e in wanted.values()}
        trig = full.get("trigger")
        self.trigger = self._message(trig, "trigger") if trig is not None else sig_owner[m["steering_angle"]["signal"]]
        self._input_ids.add(self.trigger.frame_id)
        # per input frame id: its DBC message and the mapped signals it carries, so that a frame is
        # decoded by its own message (no database lookup) and only mapped signals are converted
        self._by_id = {fid: (self.db.get_message_by_frame_id(fid),
                             tuple((name, *self._inputs[name]) for name in
                                   (s.name for s in self.db.get_message_by_frame_id(fid).signals)
                                   if name in self._inputs))
                       for fid in self._input_ids}
        self._frame = can_libraries()[0].Message
        # the estimator's other outputs are read only when a mapped signal or the records need them
        self._all_outputs = record or any(key not in ("rack_force", "column_torque", "counter")
                                          for key, *_ in self._out)
        if self.out_msg.frame_id in self._input_ids:
            raise InputError(f"the estimate message {self.out_msg.name} is also an input message; give it its own id")
        self._circ = float(m.get("rolling_circumference", 0.0))
        self._held: dict[str, float] = {}
        # compile the estimator's step before the first frame (numba compiles on the first call;
        # a throwaway instance of the same class keeps that out of the first estimate's latency)
        warm = StreamingEstimator(model, **options)
        warm.step(0.0, 0.0, 5.0, 0.0)
        warm.step(0.004, 0.0, 5.0, 0.0)
        self.estimator = StreamingEstimator(model, **options)
        self.stats = NodeStats()
        self.records: list[dict[str, float]] | None = [] if record else None
        self._last_time = -math.inf

    def _message(self, name, what):
        try:
            return self.db.get_message_by_name(str(name))
        except KeyError:
            raise InputError(f"{what} {name!r} is not a message of the DBC (messages: "
                             f"{', '.join(m.name for m in self.db.messages)})") from None

    def inputs(self) -> dict[str, float] | None:
        """The held inputs in SI units, or None until every mapped signal has been received.

        Returns
        -------
        dict of str to float or None
            ``steering_angle`` (rad), ``speed`` (m/s), ``lateral_slope``, ``longitudinal_slope`` (rad).
        """
        h = self._held
        if len(h) < len(self._inputs):
            return None
        if "speed" in h:
            speed = h["speed"]
        else:  # spec 4.4.1: rolling circumference times the rear wheels' mean angular speed
            speed = self._circ * 0.5 * (h["wheel_speed_rear_left"] + h["wheel_speed_rear_right"]) / (2.0 * math.pi)
        return {"steering_angle": h["steering_angle"], "speed": speed, "lateral_slope": h["lateral_slope"],
                "longitudinal_slope": h.get("longitudinal_slope", 0.0)}

    def handle(self, msg):
        """Process one received frame; return the estimate frame to send, or None.

        Parameters
        ----------
        msg : can.Message
            A received frame.

        Returns
        -------
        can.Message or None
            The estimate frame after a trigger frame with every input known, else None.
        """
        entry = self._by_id.get(msg.arbitration_id)
        if entry is None or msg.is_error_frame:
            return None
        self.stats.frames_in += 1
        message, signals = entry
        try:
            decoded = message.decode(bytes(msg.data), decode_choices=False)
        except Exception:  # a malformed frame is counted and skipped, as bus loggers do
            self.stats.decode_errors += 1
            return None
        held = self._held
        for name, key, scale, offset in signals:
            value = decoded.get(name)  # absent: a multiplexed signal of another multiplexer value
            if value is not None:
                held[key] = scale * float(value) + offset
        if msg.arbitration_id != self.trigger.frame_id:
            return None
        u = self.inputs()
        if u is None:
            self.stats.waiting_for_signals += 1
            return None
        t = float(msg.timestamp)
        if not t > self._last_time:
            self.stats.out_of_order += 1
            return None
        self._last_time = t
        est = self.estimator
        rf = est.step(t, u["steering_angle"], u["speed"], u["lateral_slope"], u["longitudinal_slope"])
        values = est.outputs() if self._all_outputs else {"rack_force": rf}
        values["column_torque"] = est.column_torque(rf)
        values["counter"] = float(self.stats.estimates_out)
        self.stats.estimates_out += 1
        data = dict(self._template)
        for key, sig, scale, offset, lo, hi in self._out:
            v = (values[key] - offset) / scale
            if key == "counter":
                v = v % (hi + 1.0) if lo == 0.0 else v
            if v < lo or v > hi:
                v = min(max(v, lo), hi)
                self.stats.saturated[key] = self.stats.saturated.get(key, 0) + 1
            data[sig] = v
        frame = self._frame(arbitration_id=self.out_msg.frame_id, is_extended_id=self.out_msg.is_extended_frame,
                            data=self.out_msg.encode(data, strict=False), is_fd=bool(self.out_msg.is_fd))
        if self.records is not None:
            self.records.append({"time": t, **u, **{k: values[k] for k in values if k != "counter"}})
        return frame

    def serve(self, bus, *, duration_s: float | None = None, max_estimates: int | None = None,
              stop: threading.Event | None = None, recv_timeout_s: float = 0.05) -> NodeStats:
        """Receive, estimate and send until ``duration_s`` (wall), ``max_estimates`` or ``stop``.

        The latency of each estimate is ``time.time()`` after ``bus.send`` minus the trigger
        frame's timestamp (the interface's receive time: the kernel's on socketcan, the sender's
        on the virtual bus); the processing time is from ``recv`` returning to ``send`` returning.

        Parameters
        ----------
        bus : can.BusABC
            An open bus (:func:`open_bus`).
        duration_s : float, optional
            Wall-clock limit (s).
        max_estimates : int, optional
            Stop after this many estimates.
        stop : threading.Event, optional
            Stop when set.
        recv_timeout_s : float
            Receive timeout between checks of the limits (s).

        Returns
        -------
        NodeStats
            :attr:`stats`.
        """
        if duration_s is not None:
            require_positive("duration_s", duration_s, "s")
        end = math.inf if duration_s is None else time.monotonic() + duration_s
        st = self.stats
        while time.monotonic() < end and (stop is None or not stop.is_set()):
            if max_estimates is not None and st.estimates_out >= max_estimates:
                break
            msg = bus.recv(timeout=recv_timeout_s)
            if msg is None:
                continue
            t_in = time.perf_counter()
            frame = self.handle(msg)
            if frame is None:
                continue
            bus.send(frame)
            st.processing_s.append(time.perf_counter() - t_in)
            st.latencies_s.append(time.time() - float(msg.timestamp))
        return st


@contextlib.contextmanager
def low_latency_interpreter(interval_s: float = LIVE_SWITCH_INTERVAL_S):
    """Tune the interpreter for a live run: short thread switches, no full collection pauses.

    Two CPython behaviours each break a 2 ms latency target, and both are process-wide, so they
    are changed only for the ``with`` block and restored when it ends, also on an exception:

    - A thread that waits for the interpreter lock takes it only after the holder has run for
      the switch interval (``sys.getswitchinterval()``, 5 ms by default). A node woken by a
      frame while another thread of the process runs (the sender and listener of the virtual
      bus, python-can notifiers, a logger) waits up to that long. The block runs at
      ``interval_s``.
    - The cyclic garbage collector's oldest generation walks every tracked object of the
      process; with numpy, numba and cantools loaded that pause was 150-190 ms, once per 2000
      cycles of the benchmark. The objects alive at entry (the loaded libraries, the compiled
      estimator) are moved out of the collector's reach with :func:`gc.freeze`, so a collection
      walks only what the run allocates.

    Parameters
    ----------
    interval_s : float
        The switch interval while the block runs (s), > 0; default
        :data:`LIVE_SWITCH_INTERVAL_S`.

    Yields
    ------
    float
        The switch interval in force before the block (s).

    Raises
    ------
    InputError
        If ``interval_s`` is not a positive number.

    Examples
    --------
    >>> import gc, sys
    >>> before = sys.getswitchinterval()
    >>> with low_latency_interpreter(1e-4):
    ...     round(sys.getswitchinterval(), 6), gc.get_freeze_count() > 0
    (0.0001, True)
    >>> sys.getswitchinterval() == before
    True
    """
    require_positive("interval_s", interval_s, "s")
    previous = sys.getswitchinterval()
    gc.collect()
    gc.freeze()
    sys.setswitchinterval(float(interval_s))
    try:
        yield previous
    finally:
        sys.setswitchinterval(previous)
        gc.unfreeze()


def _signal_range(s) -> tuple[float, float]:
    """The physical range a DBC signal can carry (its declared min/max within the raw range)."""
    if s.is_float:
        lim = 3.4028234663852886e38 if s.length == 32 else 1.7976931348623157e308
        raw_lo, raw_hi = -lim, lim
    elif s.is_signed:
        raw_lo, raw_hi = -(2 ** (s.length - 1)), 2 ** (s.length - 1) - 1
    else:
        raw_lo, raw_hi = 0, 2 ** s.length - 1
    a, b = s.scale * raw_lo + s.offset, s.scale * raw_hi + s.offset
    lo, hi = min(a, b), max(a, b)
    if s.minimum is not None:
        lo = max(lo, float(s.minimum))
    if s.maximum is not None:
        hi = min(hi, float(s.maximum))
    return float(lo), float(hi)


def _as_dict(mapping) -> dict[str, Any]:
    if isinstance(mapping, dict):
        return dict(mapping)
    p = Path(mapping)
    if not p.exists():
        raise InputError(f"mapping file {p} does not exist")
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"mapping file {p} is not valid JSON: {exc}") from None


def _log_part(mapping) -> dict[str, Any]:
    return {k: v for k, v in _as_dict(mapping).items() if k not in ("estimate", "trigger")}


def open_bus(interface: str, channel: str, **kwargs):
    """``can.Bus(interface=..., channel=...)`` with a one-line error naming both and the fix.

    Parameters
    ----------
    interface : str
        A python-can interface (``socketcan``, ``virtual``, ...).
    channel : str
        The channel (``can0``, ...).
    **kwargs
        Further ``can.Bus`` arguments (``bitrate``, ...).

    Returns
    -------
    can.BusABC
        The open bus; shut it down when done.

    Raises
    ------
    InputError
        If the bus cannot be opened (for socketcan, with the commands that bring it up).

    Examples
    --------
    >>> bus = open_bus("virtual", "example")   # python-can's in-process bus
    >>> type(bus).__name__
    'VirtualBus'
    >>> bus.shutdown()
    """
    can, _ = can_libraries()

    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        hint = (f"; bring it up first: sudo ip link set {channel} up type can bitrate 500000 (or a vcan: "
                f"sudo modprobe vcan && sudo ip link add dev {channel} type vcan && sudo ip link set up {channel})"
                if interface == "socketcan" else "")
        raise InputError(f"cannot open CAN interface {interface!r} channel {channel!r}: {exc}{hint}") from None
