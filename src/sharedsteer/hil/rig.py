"""The UDP rig protocol (version 2) between the simulator and a motorized steering wheel (spec 2.2.2).

The rig (a micro-controller reading the encoder and driving the motor amplifier, or the
emulator of :mod:`sharedsteer.hil.emulator`) streams *wheel packets* to the simulator's UDP port;
the simulator answers every physics tick with a *torque packet* to the rig it pinned. Both are
fixed-size, little-endian :mod:`struct` records followed by a 16-byte MAC
(``docs/simulator.md`` lists them byte by byte)::

    wheel  (rig -> simulator), 60 bytes = WHEEL_FORMAT "<2sBBIIdddII" (44) + tag (16)
      0  2  magic       b"SW"
      2  1  version     2
      3  1  kind        1 (wheel)
      4  4  session     u32, random per start of the sender (a restart is a new session)
      8  4  sequence    u32, +1 per packet, wraps
     12  8  send_time   f64, s, the rig's monotonic clock when the packet was sent
     20  8  angle       f64, rad, steering-wheel angle, positive left
     28  8  rate        f64, rad/s
     36  4  buttons     u32 bitfield, bit 0 = the red button
     40  4  flags       u32: bit 1 SAFE_STATE (the rig latched its safe state: motor off),
                        bit 3 RESYNC (the rig resynchronised its window to a new torque stream)
     44 16  tag         HMAC-SHA256(key, bytes 0..43), first 16 bytes

    torque (simulator -> rig), 52 bytes = TORQUE_FORMAT "<2sBBIIIddI" (36) + tag (16)
      0  2  magic       b"SW"
      2  1  version     2
      3  1  kind        2 (torque)
      4  4  session     u32, random per start of the simulator's wheel
      8  4  sequence    u32, +1 per packet, wraps
     12  4  echo_seq    u32, sequence of the newest wheel packet used for this torque
     16  8  echo_time   f64, s, that packet's send_time (the rig's clock, echoed)
     24  8  torque      f64, N m at the steering wheel, positive left
     32  4  flags       u32: bit 0 ENABLED (motor may apply torque), bit 1 SAFE_STATE (the run
                        entered its safe state), bit 2 DEVICE_LOST (the simulator's watchdog),
                        bit 3 RESYNC (the simulator resynchronised its window to a new wheel stream)
     36 16  tag         HMAC-SHA256(key, bytes 0..35), first 16 bytes

Rules each receiver applies, in this order (cheap checks first, so a flood costs little):

1. at most :data:`MAX_DRAIN` datagrams are read per tick (the rest wait in the kernel buffer);
2. once a peer is pinned (the first authenticated packet), a datagram from any other address is
   dropped unread and counted (``foreign``);
3. wrong size, magic, version or kind, or a tag that does not verify: dropped and counted
   (``rejected``); nothing of its content is used;
4. the sequence window (:class:`SequenceWindow`): a packet of the current session is taken when
   it is 1..:data:`SEQUENCE_WINDOW` ahead of the newest (serial-number arithmetic modulo 2^32,
   RFC 1982); one behind it, or exactly 2^31 away (neither ahead nor behind), is dropped
   (``out_of_window``), so no packet can make later packets look old. A further jump ahead -
   after the stream was lost (watchdog expired), or confirmed by 3 consecutive packets - or a
   new session while the stream is lost *resynchronises* the window; the receiver then sets
   RESYNC in its next :data:`RESYNC_ANNOUNCE` packets, so the other side is told;
5. physical plausibility (:class:`RigLimits`): every number finite, ``|angle| <= 4 pi rad``,
   ``|rate| <= 100 rad/s`` (wheel), ``|torque| <= 66 N m`` (torque). A violation from the
   authenticated peer latches the receiver's safe state: the simulator commands zero torque with
   SAFE_STATE (and its run enters the safe state); the rig zeroes its motor and reports
   SAFE_STATE in its wheel packets.

The key (:func:`load_rig_key`): at least 16 bytes from ``--rig-key-file`` (a file readable by
its owner only) or the ``SHAREDSTEER_RIG_KEY`` environment variable. Without one, both sides use
the public :data:`LOOPBACK_KEY`, which authenticates nothing and is allowed only on loopback
(the pinned peer still refuses other local sockets); any other address needs a key.

The echo lets the rig measure the input-to-torque latency on its own clock (``now - echo_time``
on receipt). Each side runs a :class:`Watchdog`: without a valid packet for 50 ms the rig zeroes
its motor and the simulator declares the device lost and commands zero.

Example
-------
>>> key = b"0123456789abcdef0123456789abcdef"
>>> data = WheelPacket(sequence=7, send_time=1.5, angle=0.25, rate=0.0, buttons=BUTTON_RED).encode(key)
>>> len(data), data[:2], list(data[2:4])  # magic, version 2, kind 1 (wheel)
(60, b'SW', [2, 1])
>>> decode_wheel(data, key).angle
0.25
>>> decode_wheel(data, b"another key, 16 bytes or more")
Traceback (most recent call last):
...
sharedsteer.hil.rig.PacketError: wheel packet tag does not verify (wrong key or altered packet)
>>> reply = TorquePacket(sequence=0, echo_sequence=7, echo_time=1.5, torque=-2.0).encode(key)
>>> decode_torque(reply, key).enabled, len(reply)
(True, 52)
"""

from __future__ import annotations

import hmac
import math
import os
import secrets
import socket
import stat
import struct
import time as _time
from dataclasses import dataclass
from pathlib import Path

from sharedsteer.errors import InputError
from sharedsteer.models.rig_params import RIG

PROTOCOL_VERSION = 2
MAGIC = b"SW"
KIND_WHEEL = 1
KIND_TORQUE = 2
WHEEL_FORMAT = "<2sBBIIdddII"
TORQUE_FORMAT = "<2sBBIIIddI"
TAG_SIZE = 16
WHEEL_BODY = struct.calcsize(WHEEL_FORMAT)    # 44
TORQUE_BODY = struct.calcsize(TORQUE_FORMAT)  # 36
WHEEL_SIZE = WHEEL_BODY + TAG_SIZE            # 60
TORQUE_SIZE = TORQUE_BODY + TAG_SIZE          # 52
FLAG_ENABLED = 1
FLAG_SAFE_STATE = 2
FLAG_DEVICE_LOST = 4
FLAG_RESYNC = 8
BUTTON_RED = 1
WATCHDOG_TIMEOUT_S = 0.05
DEFAULT_PORT = 28600
MAX_DRAIN = 32
"""Datagrams read per tick at most (chosen: 32 times the 1 kHz packet rate of a rig)."""
SEQUENCE_WINDOW = 1024
"""How far ahead (packets) a sequence may jump and still be in order (chosen: 1 s at 1 kHz, 20
times the watchdog's 50 ms); a further jump is a resynchronisation (:class:`SequenceWindow`)."""
RESYNC_ANNOUNCE = 20
"""Packets that carry RESYNC after a resynchronisation (chosen: survives a few lost packets)."""
KEY_ENV = "SHAREDSTEER_RIG_KEY"
MIN_KEY_BYTES = 16
LOOPBACK_KEY = b"sharedsteer rig protocol: public loopback key, authenticates nothing"
"""The key both sides use when none is given; public, so it is allowed on loopback only."""
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
_U32 = 0xFFFFFFFF
_HALF = 0x80000000
_pack_wheel = struct.Struct(WHEEL_FORMAT)
_pack_torque = struct.Struct(TORQUE_FORMAT)


class PacketError(ValueError):
    """A datagram that is not a valid packet of this protocol (the message says why)."""


def _tag(key: bytes, body: bytes) -> bytes:
    # HMAC-SHA256 (RFC 2104) truncated to 128 bits (RFC 2104 section 5 allows t >= L/2)
    return hmac.digest(key, body, "sha256")[:TAG_SIZE]


def new_session() -> int:
    """A random u32 session identifier, never 0 (0 marks "no session yet")."""
    return secrets.randbelow(_U32) + 1


@dataclass(frozen=True)
class RigLimits:
    """Physical limits of the rig that every received value must respect.

    ``max_torque_nm`` is the motor's 66 N m at the wheel (spec 2.2.2: A28-150 through a 72:15
    belt). ``max_angle_rad`` (4 pi, two turns each way) and ``max_rate_rad_s`` (100 rad/s) are
    values chosen here, beyond any road car's steering lock and above the rig's no-load speed
    (66 N m over the emulator's 1 N m s/rad column damping = 66 rad/s); a reading outside them is
    a fault (an encoder or firmware error, or an attack), not a driver.
    """

    max_angle_rad: float = 4.0 * math.pi
    max_rate_rad_s: float = 100.0
    # the rig's limit from models.rig_params, which (unlike models.rig) imports no numba: this
    # wire-protocol module stays light to import; the other hil modules take the limit from here
    max_torque_nm: float = RIG.torque_limit

    def wheel_problem(self, angle: float, rate: float, send_time: float) -> str:
        """Why a wheel packet is implausible ('' when it is fine)."""
        if not (math.isfinite(angle) and math.isfinite(rate) and math.isfinite(send_time)):
            return f"wheel packet with a non-finite value (angle {angle}, rate {rate}, send_time {send_time})"
        if abs(angle) > self.max_angle_rad:
            return f"wheel angle {angle:g} rad outside +-{self.max_angle_rad:.4g} rad"
        if abs(rate) > self.max_rate_rad_s:
            return f"wheel rate {rate:g} rad/s outside +-{self.max_rate_rad_s:g} rad/s"
        return ""

    def torque_problem(self, torque: float, echo_time: float) -> str:
        """Why a torque packet is implausible ('' when it is fine)."""
        if not (math.isfinite(torque) and math.isfinite(echo_time)):
            return f"torque packet with a non-finite value (torque {torque}, echo_time {echo_time})"
        if abs(torque) > self.max_torque_nm:
            return f"torque {torque:g} N m outside +-{self.max_torque_nm:g} N m"
        return ""


@dataclass(frozen=True)
class WheelPacket:
    """Rig -> simulator: the wheel's state (rad, rad/s) and buttons, stamped by the rig."""

    sequence: int
    send_time: float
    angle: float
    rate: float
    buttons: int = 0
    flags: int = 0
    session: int = 1
    version: int = PROTOCOL_VERSION

    def encode(self, key: bytes = LOOPBACK_KEY) -> bytes:
        body = _pack_wheel.pack(MAGIC, self.version, KIND_WHEEL, self.session & _U32, self.sequence & _U32,
                                self.send_time, self.angle, self.rate, self.buttons & _U32, self.flags & _U32)
        return body + _tag(key, body)

    @property
    def button(self) -> bool:
        return bool(self.buttons & BUTTON_RED)


@dataclass(frozen=True)
class TorquePacket:
    """Simulator -> rig: the motor torque (N m) and the echo of the wheel packet it answers."""

    sequence: int
    echo_sequence: int
    echo_time: float
    torque: float
    flags: int = FLAG_ENABLED
    session: int = 1
    version: int = PROTOCOL_VERSION

    def encode(self, key: bytes = LOOPBACK_KEY) -> bytes:
        body = _pack_torque.pack(MAGIC, self.version, KIND_TORQUE, self.session & _U32, self.sequence & _U32,
                                 self.echo_sequence & _U32, self.echo_time, self.torque, self.flags & _U32)
        return body + _tag(key, body)

    @property
    def enabled(self) -> bool:
        return bool(self.flags & FLAG_ENABLED)


def _check(data: bytes, size: int, kind: int, key: bytes, what: str) -> None:
    # the version before the size, so that a version 1 rig (36-byte packets) is told why
    if len(data) < 4:
        raise PacketError(f"{what} packet must be {size} bytes, got {len(data)}")
    if data[:2] != MAGIC:
        raise PacketError(f"{what} packet magic must be {MAGIC!r}, got {bytes(data[:2])!r}")
    if data[2] != PROTOCOL_VERSION:
        raise PacketError(f"{what} packet version {data[2]} is not supported (this side speaks "
                          f"{PROTOCOL_VERSION}); update the rig firmware or the simulator")
    if data[3] != kind:
        raise PacketError(f"{what} packet kind must be {kind}, got {data[3]}")
    if len(data) != size:
        raise PacketError(f"{what} packet must be {size} bytes, got {len(data)}")
    body = size - TAG_SIZE
    if not hmac.compare_digest(_tag(key, data[:body]), data[body:]):
        raise PacketError(f"{what} packet tag does not verify (wrong key or altered packet)")


def decode_wheel(data: bytes, key: bytes = LOOPBACK_KEY) -> WheelPacket:
    """Authenticate and parse a wheel packet; raise :class:`PacketError` for anything else.

    The numbers are returned as sent (NaN included): plausibility is the receiver's
    :class:`RigLimits` check, because an implausible value from the authenticated peer is a
    fault that enters the safe state, not a packet to ignore.
    """
    _check(data, WHEEL_SIZE, KIND_WHEEL, key, "wheel")
    _, version, _, session, seq, t, angle, rate, buttons, flags = _pack_wheel.unpack_from(data)
    return WheelPacket(seq, t, angle, rate, buttons, flags, session, version)


def decode_torque(data: bytes, key: bytes = LOOPBACK_KEY) -> TorquePacket:
    """Authenticate and parse a torque packet; raise :class:`PacketError` for anything else."""
    _check(data, TORQUE_SIZE, KIND_TORQUE, key, "torque")
    _, version, _, session, seq, echo_seq, echo_t, torque, flags = _pack_torque.unpack_from(data)
    return TorquePacket(seq, echo_seq, echo_t, torque, flags, session, version)


def serial_distance(sequence: int, than: int) -> int:
    """``(sequence - than) mod 2**32``: how far ``sequence`` is ahead of ``than`` (RFC 1982)."""
    return (sequence - than) & _U32


def newer(sequence: int, than: int | None) -> bool:
    """Whether u32 ``sequence`` comes after ``than`` (serial-number arithmetic, wraps at 2**32).

    A distance of exactly 2**31 is undefined in RFC 1982 and counts as not newer.
    """
    if than is None:
        return True
    return 0 < serial_distance(sequence, than) < _HALF


class SequenceWindow:
    """The receive window of one side: which (session, sequence) it takes.

    :meth:`accept` returns ``"new"`` (in order, 1..``window`` ahead), ``"first"`` (the first
    packet ever), ``"resync"`` or ``"drop"``. A packet behind the newest (a duplicate or a
    replay), or exactly 2**31 away, is always dropped. A jump further ahead than ``window`` is
    a *resynchronisation*: taken at once when the stream is lost (its watchdog expired), else
    only once ``confirm`` consecutive packets continue it (a backlog the kernel partly dropped,
    say), so one stray packet can never move the window. A new session (the peer restarted) is
    taken only while the stream is lost, and a session once left never again (a replay).
    """

    def __init__(self, window: int = SEQUENCE_WINDOW, confirm: int = 3):
        self.window, self.confirm = int(window), int(confirm)
        self.session: int | None = None
        self.newest: int | None = None
        self.resyncs = 0
        self.dropped = 0
        self._old_sessions: list[int] = []
        self._candidate: int | None = None  # newest packet of a far jump awaiting confirmation
        self._confirmed = 0

    def _drop(self) -> str:
        self.dropped += 1
        return "drop"

    def accept(self, session: int, sequence: int, *, stream_lost: bool) -> str:
        if self.session is None:
            self.session, self.newest = session, sequence
            return "first"
        if session == self.session:
            d = serial_distance(sequence, self.newest)
            if 0 < d <= self.window:
                self.newest, self._candidate = sequence, None
                return "new"
            if not 0 < d < _HALF:
                return self._drop()
            if not stream_lost:
                c = self._candidate
                if c is not None and 0 < serial_distance(sequence, c) <= self.window:
                    self._confirmed += 1
                else:
                    self._confirmed = 1
                self._candidate = sequence
                if self._confirmed < self.confirm:
                    return self._drop()
            self.newest, self._candidate = sequence, None
            self.resyncs += 1
            return "resync"
        if stream_lost and session not in self._old_sessions:
            self._old_sessions = (self._old_sessions + [self.session])[-64:]
            self.session, self.newest, self._candidate = session, sequence, None
            self.resyncs += 1
            return "resync"
        return self._drop()


class Watchdog:
    """Expires ``timeout`` seconds after the last :meth:`feed` (or after :meth:`start`)."""

    def __init__(self, timeout: float = WATCHDOG_TIMEOUT_S):
        if not (timeout > 0 and math.isfinite(timeout)):
            raise InputError(f"watchdog timeout must be a positive number of seconds, got {timeout!r}")
        self.timeout = float(timeout)
        self.last: float | None = None

    def start(self, now: float) -> None:
        self.last = now

    def feed(self, now: float) -> None:
        self.last = now

    def expired(self, now: float) -> bool:
        return self.last is None or now - self.last > self.timeout


def load_rig_key(key_file: str | os.PathLike | None = None, *, environ=None) -> bytes | None:
    """The shared rig key: ``key_file``'s content, else ``$SHAREDSTEER_RIG_KEY``, else None.

    The key is the file's (or variable's) text without surrounding white space, at least 16
    bytes (``python -c "import secrets; print(secrets.token_hex(32))" > rig.key; chmod 600
    rig.key``). A key file that group or others may read is refused, as ssh refuses such keys.
    Never put the key itself on a command line: any local user can read command lines.
    """
    environ = os.environ if environ is None else environ
    if key_file is not None:
        path = Path(key_file)
        try:
            mode = path.stat().st_mode
            raw = path.read_bytes()
        except OSError as exc:
            raise InputError(f"--rig-key-file {path}: cannot read it ({exc.strerror}); give a file holding the "
                             "rig's shared key") from None
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise InputError(f"--rig-key-file {path}: readable by other users (mode {stat.S_IMODE(mode):04o}); "
                             f"run chmod 600 {path}")
        key, source = raw.strip(), f"--rig-key-file {path}"
    elif environ.get(KEY_ENV):
        key, source = environ[KEY_ENV].strip().encode(), f"${KEY_ENV}"
    else:
        return None
    if len(key) < MIN_KEY_BYTES:
        raise InputError(f"{source}: the rig key must be at least {MIN_KEY_BYTES} bytes, got {len(key)}; make one "
                         "with: python -c \"import secrets; print(secrets.token_hex(32))\"")
    return key


def is_loopback(host: str) -> bool:
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def check_rig_host(host: str, key: bytes | None) -> bytes:
    """The key to use on ``host``: the given one, or :data:`LOOPBACK_KEY` on loopback only."""
    if key:
        return key
    if is_loopback(host):
        return LOOPBACK_KEY
    raise InputError(f"--host {host} puts the rig protocol (the wheel motor) on the network without a key; give "
                     f"--rig-key-file FILE or set {KEY_ENV} (the same key on the rig), or bind 127.0.0.1")


def resolve_udp(host: str, port: int) -> tuple:
    """``(family, sockaddr)`` of ``host:port`` for UDP, looked up once (an InputError if it fails)."""
    if not (0 <= int(port) < 65536):
        raise InputError(f"UDP port must be 0..65535, got {port!r}")
    try:
        info = socket.getaddrinfo(host, int(port), 0, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise InputError(f"--host {host}: cannot resolve it ({exc}); give an IP address such as 127.0.0.1") from None
    # IPv4 first: "localhost" often resolves to ::1 first, and both ends must agree
    family, _, _, _, addr = sorted(info, key=lambda i: i[0] != socket.AF_INET)[0]
    return family, addr


class UdpWheel:
    """The simulator's end of the rig protocol: a device wheel over UDP.

    Bind ``(host, port)`` and wait for the rig's wheel packets; :meth:`poll` reads at most
    :data:`MAX_DRAIN` datagrams without blocking and keeps the newest valid packet;
    :meth:`command` sends a torque packet to the pinned rig. ``lost`` is True while the watchdog
    (50 ms) has expired and ``fault`` names a latched plausibility violation; in either case the
    torque sent is zero whatever was asked.

    Parameters
    ----------
    port
        UDP port to bind (0 picks a free one: read :attr:`port`).
    host
        Address to bind; loopback by default. Any other address needs ``key``.
    key
        The shared rig key (:func:`load_rig_key`); None uses :data:`LOOPBACK_KEY` (loopback only).
    limits
        The :class:`RigLimits` every wheel packet must respect.
    """

    kind = "udp"

    def __init__(self, port: int = DEFAULT_PORT, *, host: str = "127.0.0.1", key: bytes | None = None,
                 limits: RigLimits = RigLimits(), timeout: float = WATCHDOG_TIMEOUT_S, clock=_time.perf_counter):
        self.key = check_rig_host(host, key)
        self.keyed = self.key != LOOPBACK_KEY
        self.limits = limits
        self.clock = clock
        family, addr = resolve_udp(host, port)
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.sock.bind(addr)
        except OSError as exc:
            self.sock.close()
            raise InputError(f"cannot bind UDP {host}:{port} for the rig ({exc.strerror}); choose another "
                             "port with --rig-port") from None
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.watchdog = Watchdog(timeout)
        self.window = SequenceWindow()
        self.session = new_session()
        self.peer = None
        self.last: WheelPacket | None = None
        self.received_at = math.nan
        self.fault = ""
        self.rejected = 0
        self.last_rejection = ""
        self.foreign = 0
        self.received = 0
        self.out_of_window = 0
        self.peer_resyncs = 0
        self.drain_limited = 0
        self._peer_flagged = False
        self._announce = 0
        self._seq = 0
        self.sent = 0
        self.ever_connected = False
        self.latency = math.nan  # s, from the arrival of the wheel packet to the torque answering it

    # -- device interface ---------------------------------------------------------------------
    def start(self) -> None:
        self.watchdog.start(self.clock())

    def poll(self) -> WheelPacket | None:
        """Read what arrived (at most MAX_DRAIN datagrams); return the newest valid wheel packet."""
        for _ in range(MAX_DRAIN):
            try:
                data, addr = self.sock.recvfrom(256)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            if self.peer is not None and addr != self.peer:
                self.foreign += 1  # pinned: another socket cannot take over, whatever it sends
                continue
            try:
                pkt = decode_wheel(data, self.key)
            except PacketError as exc:
                self.rejected += 1
                self.last_rejection = str(exc)  # why, for the operator (a wrong key, an old rig)
                continue
            now = self.clock()
            verdict = self.window.accept(pkt.session, pkt.sequence, stream_lost=self.watchdog.expired(now))
            if verdict == "drop":
                self.out_of_window += 1
                continue
            if self.peer is None:
                self.peer = addr
            if verdict == "resync":
                self._announce = RESYNC_ANNOUNCE
            flagged = bool(pkt.flags & FLAG_RESYNC)
            self.peer_resyncs += flagged and not self._peer_flagged
            self._peer_flagged = flagged
            problem = self.limits.wheel_problem(pkt.angle, pkt.rate, pkt.send_time)
            if problem:
                self.fault = self.fault or problem
                continue
            if pkt.flags & FLAG_SAFE_STATE and not self.fault:
                self.fault = "the rig reported its safe state (motor off)"
            self.last = pkt
            self.received += 1
            self.received_at = now
            self.watchdog.feed(now)
            self.ever_connected = True
        else:
            self.drain_limited += 1
        return self.last

    @property
    def lost(self) -> bool:
        return self.watchdog.expired(self.clock())

    def read(self):
        """``(angle rad, rate rad/s, buttons)`` of the newest valid packet, polling first."""
        p = self.poll()
        if p is None:
            return 0.0, 0.0, 0
        return p.angle, p.rate, p.buttons

    def command(self, torque: float, flags: int = FLAG_ENABLED) -> float:
        """Send ``torque`` (N m); zero while the watchdog has expired (DEVICE_LOST) or a fault is
        latched (SAFE_STATE). Returns the torque actually commanded."""
        if self.peer is None:
            return 0.0
        if self.lost:
            flags = (flags & ~FLAG_ENABLED) | FLAG_DEVICE_LOST
        if self.fault:
            flags = (flags & ~FLAG_ENABLED) | FLAG_SAFE_STATE
        if not (flags & FLAG_ENABLED) or not math.isfinite(torque):
            torque, flags = 0.0, flags & ~FLAG_ENABLED
        torque = max(-self.limits.max_torque_nm, min(self.limits.max_torque_nm, float(torque)))
        if self._announce > 0:
            flags |= FLAG_RESYNC
            self._announce -= 1
        last = self.last
        self.latency = self.clock() - self.received_at
        pkt = TorquePacket(self._seq, last.sequence if last else 0, last.send_time if last else 0.0, torque, flags,
                           self.session)
        self._seq = (self._seq + 1) & _U32
        try:
            self.sock.sendto(pkt.encode(self.key), self.peer)
            self.sent += 1
        except OSError:
            pass
        return pkt.torque

    def stop(self) -> None:
        """Command zero torque with the motor disabled (best effort), keep the socket."""
        if self.peer is not None:
            for _ in range(3):
                self.command(0.0, FLAG_SAFE_STATE)

    def close(self) -> None:
        self.stop()
        self.sock.close()

    def describe(self) -> dict:
        return {"kind": "udp", "port": self.port, "protocol_version": PROTOCOL_VERSION,
                "watchdog_timeout": self.watchdog.timeout, "authenticated": self.keyed,
                "limits": {"max_angle_rad": self.limits.max_angle_rad, "max_rate_rad_s": self.limits.max_rate_rad_s,
                           "max_torque_nm": self.limits.max_torque_nm}}

    def statistics(self) -> dict:
        return {"received": self.received, "rejected": self.rejected, "foreign": self.foreign,
                "out_of_window": self.out_of_window, "resyncs": self.window.resyncs,
                "peer_resyncs": self.peer_resyncs, "drain_limited": self.drain_limited, "sent": self.sent,
                "fault": self.fault or None}
