"""A motorized steering wheel held by a synthetic driver's arm, behind the UDP rig protocol.

The emulator stands in for the rig of spec 2.2.2 (encoder, motor, micro-controller): every
``period`` (1 ms) it applies the newest torque command it received, integrates the wheel
(``models.steering.steering_step``: wheel and arm inertia, optional column damping and return
spring, the motor limit) with the driver's arm impedance (eq. 3.2) pulling towards a setpoint
profile, and sends a wheel packet. Its own :class:`~sharedsteer.hil.rig.Watchdog` zeroes the
motor 50 ms after the last valid torque packet. It measures the input-to-torque latency from
the echo in each torque packet (``arrival - echo_time``, both on its own clock).

The physical wheel has no self-centering of its own: the simulator's motor renders it
(``centering_stiffness = 0`` by default here), exactly like the road feedback.
"""

from __future__ import annotations

import dataclasses
import math
import select
import socket
import time as _time
from dataclasses import dataclass, field

import numpy as np

from sharedsteer.errors import InputError, require_positive
from sharedsteer.hil.rig import (BUTTON_RED, DEFAULT_PORT, WATCHDOG_TIMEOUT_S, PacketError, WheelPacket, Watchdog,
                                 decode_torque, newer)
from sharedsteer.models.steering import SteeringParams, steering_step
from sharedsteer.params import as_kernel


@dataclass(frozen=True)
class ArmProfile:
    """The synthetic driver holding the emulated wheel.

    ``theta_H(t) = amplitude sin(2 pi frequency t)`` through ``K_H``, ``B_H`` (eq. 3.2);
    ``button_times`` are the instants (s) of 0.2 s presses of the red button.
    Defaults: Table 3.1 Manual Driving impedance (3.8 N m/rad, 0.56 N m s/rad), holding the
    wheel at the centre.
    """

    arm_stiffness: float = 3.8
    arm_damping: float = 0.56
    amplitude: float = 0.0
    frequency: float = 0.2
    button_times: tuple[float, ...] = ()
    press_duration: float = 0.2

    def __post_init__(self):
        from sharedsteer.errors import require_finite, require_positive

        # a NaN here would be streamed to the simulator as a NaN wheel angle
        require_positive("arm_stiffness", self.arm_stiffness, "N m/rad", allow_zero=True)
        require_positive("arm_damping", self.arm_damping, "N m s/rad", allow_zero=True)
        require_finite("amplitude", float(self.amplitude))
        require_positive("frequency", self.frequency, "Hz")
        require_positive("press_duration", self.press_duration, "s")
        require_finite("button_times", list(self.button_times))

    def setpoint(self, t: float) -> tuple[float, float]:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * math.sin(w * t), self.amplitude * w * math.cos(w * t)

    def buttons(self, t: float) -> int:
        return BUTTON_RED if any(b <= t < b + self.press_duration for b in self.button_times) else 0


@dataclass
class EmulatorStats:
    """What one emulator run measured (times in s unless named ``_ms``)."""

    ticks: int = 0
    duration: float = 0.0
    deadline_misses: int = 0
    torque_packets: int = 0
    rejected: int = 0
    stale: int = 0
    watchdog_trips: int = 0
    zero_torque_ticks: int = 0
    latencies: list = field(default_factory=list)
    final_angle: float = 0.0
    max_abs_torque: float = 0.0

    def summary(self, period: float) -> dict:
        lat = np.asarray(self.latencies) * 1e3
        rate = self.ticks / self.duration if self.duration > 0 else 0.0
        return {"ticks": self.ticks, "duration_s": self.duration, "achieved_rate_hz": rate,
                "target_rate_hz": 1.0 / period, "deadline_misses": self.deadline_misses,
                "torque_packets": self.torque_packets, "rejected_packets": self.rejected,
                "stale_packets": self.stale, "watchdog_trips": self.watchdog_trips,
                "zero_torque_ticks": self.zero_torque_ticks,
                "latency_ms": ({"median": float(np.median(lat)), "p99": float(np.percentile(lat, 99)),
                                "max": float(lat.max()), "samples": int(lat.size)} if lat.size else None),
                "final_angle_rad": self.final_angle, "max_abs_torque_nm": self.max_abs_torque}


class RigEmulator:
    """The emulated rig: sends wheel packets to ``(host, port)``, applies the torque answers.

    Parameters
    ----------
    port, host
        The simulator's UDP address (loopback by default).
    steering
        Wheel parameters; the default is ``SteeringParams(centering_stiffness=0, wheel_damping=1)``
        (the column damping of the Chapter 2 scenario, the motor renders the centering).
    arm
        The :class:`ArmProfile` of the synthetic driver; ``hands_off=True`` removes the arm.
    period
        Rig cycle (s): 1 ms.
    """

    def __init__(self, port: int = DEFAULT_PORT, *, host: str = "127.0.0.1", steering: SteeringParams | None = None,
                 arm: ArmProfile = ArmProfile(), hands_off: bool = False, period: float = 0.001,
                 watchdog_timeout: float = WATCHDOG_TIMEOUT_S):
        require_positive("period", period, "s")
        if not (0 < int(port) < 65536):
            raise InputError(f"port must be 1..65535, got {port!r}")
        if steering is None:
            steering = SteeringParams(centering_stiffness=0.0, wheel_damping=1.0)
        if hands_off:
            steering = dataclasses.replace(steering, arm_inertia=0.0)
            arm = dataclasses.replace(arm, arm_stiffness=0.0, arm_damping=0.0)
        self.steering, self.arm, self.period = steering, arm, float(period)
        self.kernel = as_kernel(steering)
        self.address = (host, int(port))
        self.watchdog_timeout = watchdog_timeout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "", 0))
        self.sock.setblocking(False)
        self.angle = 0.0
        self.rate = 0.0
        # compile the wheel step now, not inside the first millisecond
        steering_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.kernel, self.period)

    def _drain(self, stats, state, arrival):
        while True:
            try:
                data = self.sock.recv(256)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable before the simulator listens
                return
            try:
                pkt = decode_torque(data)
            except PacketError:
                stats.rejected += 1
                continue
            if not newer(pkt.sequence, state["seq"]):
                stats.stale += 1
                continue
            state["seq"] = pkt.sequence
            state["packet"] = pkt
            stats.torque_packets += 1
            state["watchdog"].feed(arrival)
            if pkt.echo_sequence in state["sent"]:
                stats.latencies.append(arrival - pkt.echo_time)

    def run(self, duration: float, *, stop=None) -> EmulatorStats:
        """Run for ``duration`` seconds (or until ``stop()`` returns True); return the statistics."""
        require_positive("duration", duration, "s")
        dt = self.period
        n = int(round(duration / dt))
        stats = EmulatorStats()
        watchdog = Watchdog(self.watchdog_timeout)
        state = {"seq": None, "packet": None, "watchdog": watchdog, "sent": set()}
        sent_order: list[int] = []
        clock = _time.perf_counter
        t0 = clock()
        watchdog.start(t0)
        try:
            self._loop(n, dt, t0, clock, stats, state, watchdog, sent_order, stop)
        except KeyboardInterrupt:  # Ctrl-C / SIGINT ends the run; the statistics are still reported
            pass
        stats.duration = clock() - t0
        stats.final_angle = self.angle
        return stats

    def _loop(self, n, dt, t0, clock, stats, state, watchdog, sent_order, stop):
        tripped = False
        seq = 0
        for k in range(n):
            target = t0 + k * dt
            while True:  # wait for the tick, stamping torque packets as they arrive
                remaining = target - clock()
                if remaining <= 0:
                    break
                if remaining > 0.0003:
                    r, _, _ = select.select([self.sock], [], [], remaining - 0.0002)
                    if r:
                        self._drain(stats, state, clock())
            now = clock()
            self._drain(stats, state, now)
            if now - target > dt:
                stats.deadline_misses += 1
            expired = watchdog.expired(now)
            if expired and not tripped and state["packet"] is not None:
                stats.watchdog_trips += 1
            tripped = expired
            pkt = state["packet"]
            torque = pkt.torque if (pkt is not None and pkt.enabled and not expired) else 0.0
            if torque == 0.0:
                stats.zero_torque_ticks += 1
            stats.max_abs_torque = max(stats.max_abs_torque, abs(torque))
            t = k * dt
            th, dth = self.arm.setpoint(t)
            self.angle, self.rate = steering_step(self.angle, self.rate, th, dth, self.arm.arm_stiffness,
                                                  self.arm.arm_damping, torque, 0.0, self.kernel, dt)
            wp = WheelPacket(seq, clock(), self.angle, self.rate, self.arm.buttons(t))
            try:
                self.sock.sendto(wp.encode(), self.address)
            except OSError:
                pass
            state["sent"].add(seq)
            sent_order.append(seq)
            if len(sent_order) > 200:
                state["sent"].discard(sent_order.pop(0))
            seq = (seq + 1) & 0xFFFFFFFF
            stats.ticks = k + 1
            if stop is not None and k % 10 == 0 and stop():
                break

    def close(self) -> None:
        self.sock.close()
