"""The real-time runner: the same schemes and automation as a virtual run, on the wall clock.

A run is the diagram of :func:`sharedsteer.scenarios.run.build_run` with two substitutions:

* the plant is a :class:`DeviceWheelPlant` (1 kHz): the steering-wheel angle and rate come from
  a device (UDP rig, evdev wheel, keyboard/gamepad wheel) and the motor torque goes back to it,
  ``saturate(PI law eq. 2.3 + self-centering eq. 3.3 + road feedback)``, computed with
  ``automation.torque.pi_law_step.numeric``; the vehicle is integrated at 1 kHz with
  ``models.vehicle.vehicle3dof_step.numeric``;
* the NMPC planner runs in its own process (:class:`PlannerProcess`): every replan the state
  goes out through a pipe and the newest plan comes back; the plan computed from the state at
  ``t0`` is used from the next replan instant on (the 2.2.3 timing), so a slow solve never
  stalls the haptic loop. The pipe is polled every 10 ms.

Rates: physics and device 1 kHz, agents and scheme 100 Hz, recording 100 Hz, display 50 Hz.
A :class:`MonitoredWallClock` measures every tick; :class:`RateMonitor` publishes the achieved
rate, deadline misses, period error and the device's input-to-torque latency into the log.
:class:`SafetyMonitor` latches the safe state - motor torque zero, the run marked (``safe_state``
channel, ``safe_state:<reason>`` event) and ended one second later - when the device is lost
(no packet for 50 ms), the automation process died or stalled, or deadline misses storm
(more than ``storm_misses`` in the last second).
"""

from __future__ import annotations

import gc
import math
import multiprocessing as mp
import sys
import time as _time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from sharedsteer.automation.torque import pi_law_step
from sharedsteer.errors import InputError
from sharedsteer.hil.rig import FLAG_ENABLED, FLAG_SAFE_STATE
from sharedsteer.models.steering import centering_torque, saturate_motor_torque
from sharedsteer.models.vehicle import vehicle3dof_step as _vehicle3dof_step
from sharedsteer.params import as_kernel, values
from sharedsteer.sim.component import Component
from sharedsteer.sim.engine import WallClock
from sharedsteer.sim.plant import OUT_NAMES

_pi_step = pi_law_step.numeric
_vehicle_step = _vehicle3dof_step.numeric
_centering = centering_torque.numeric
_saturate = saturate_motor_torque.numeric

# device plant state: x, y, heading, lateral_speed, yaw_rate, integral, equal_count
_DX, _DY, _DPSI, _DV, _DR, _DINT, _DCNT = range(7)

RUNTIME_CHANNELS = ("motor_torque", "device_lost", "device_latency", "safe_state", "achieved_rate",
                    "deadline_misses", "period_error", "tick_lateness")
"""Channels a real-time run adds to the log (see docs/simulator.md); an evdev wheel adds
``device_torque``, ``torque_saturations`` and ``torque_saturated_time``."""


@numba.njit(cache=False)
def device_step(state, angle, theta_a, kp, ki, tolerance, equal_samples, road_feedback, centering_stiffness, limit,
                dt):
    """The motor torque for the measured ``angle`` at 1 kHz (PI eq. 2.3 + centering eq. 3.3).

    ``state`` carries the PI integral and equal-sample count. Returns ``(motor_torque,
    road_torque)`` (N m): the saturated sum commanded to the motor and its centering + road
    feedback part.
    """
    tau_a, integral, count = _pi_step(theta_a, angle, state[_DINT], state[_DCNT], dt, kp, ki, tolerance,
                                      equal_samples, limit)
    state[_DINT] = integral
    state[_DCNT] = count
    tau_c = _centering(centering_stiffness, angle) + road_feedback
    return _saturate(tau_a + tau_c, limit), tau_c


@numba.njit(cache=False)
def vehicle_step(state, delta, speed, dt, vehicle_kernel):
    x, y, psi, v, r = _vehicle_step((state[_DX], state[_DY], state[_DPSI], state[_DV], state[_DR]), delta, speed,
                                    dt, vehicle_kernel)
    state[_DX], state[_DY], state[_DPSI], state[_DV], state[_DR] = x, y, psi, v, r


class DeviceWheelPlant(Component):
    """A device steering wheel and the vehicle, at ``physics_period`` (1 kHz).

    Inputs are those of :class:`~sharedsteer.sim.plant.VehiclePlant` (the arm inputs are unused:
    a person holds the wheel) plus ``safe_state`` (0/1, from :class:`SafetyMonitor`) and
    ``ui_steer``/``ui_button`` (the browser's keyboard/gamepad wheel). Outputs are the
    VehiclePlant's plus ``button``, ``motor_torque``, ``device_lost``, ``device_latency`` and
    ``driver_setpoint`` (the driver setpoint estimate ``theta + tau_H / K_H`` with a nominal
    ``K_H``; ``driver_torque`` is estimated from the wheel's inertia and damping:
    ``tau_H = J_S ddtheta + B_S dtheta - tau_motor``, low-passed at 10 Hz).
    """

    direct_feedthrough = False
    inputs = ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping", "automation_setpoint",
              "automation_setpoint_rate", "torque_kp", "torque_ki", "decoupled", "road_wheel_command",
              "road_feedback_torque", "safe_state", "ui_steer", "ui_button")
    input_defaults = {name: 0.0 for name in inputs}
    outputs = OUT_NAMES + ("speed", "button", "motor_torque", "device_lost", "device_latency", "driver_setpoint",
                           "device_torque", "torque_saturations", "torque_saturated_time",
                           "device_fault")

    def __init__(self, device, vehicle_params, steering_params, config, *, initial_pose=(0.0, 0.0, 0.0),
                 control_period: float = 0.01, nominal_arm_stiffness: float = 3.8, name: str = "plant"):
        self.name = name
        self.device = device
        self.period = config.physics_period
        self.control_period = control_period
        self.vehicle_params, self.steering_params, self.config = vehicle_params, steering_params, config
        self._veh = as_kernel(vehicle_params)
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.k_nominal = float(nominal_arm_stiffness)
        self.state = np.zeros(7)
        self.reset(None)
        # compile now, not in the first millisecond of the run
        device_step(self.state.copy(), 0.0, 0.0, 0.0, 0.0, 1e-3, 5.0, 0.0, 1.98, 66.0, 1e-3)
        vehicle_step(self.state.copy(), 0.0, 1.0, 1e-3, self._veh)

    def reset(self, rng) -> None:
        self.state[:] = 0.0
        self.state[_DX], self.state[_DY], self.state[_DPSI] = self.initial_pose
        self._angle = self._rate = self._prev_rate = 0.0
        self._acc_f = 0.0
        self._sent = 0.0
        self._out = {n: 0.0 for n in self.outputs}
        self._out.update(x=self.initial_pose[0], y=self.initial_pose[1], heading=self.initial_pose[2],
                         speed=self.config.speed, button=0, device_lost=0, device_fault="")
        self._started = False

    def initial_outputs(self):
        return dict(self._out)

    def output(self, time):
        if not self._started:
            self.device.start()
            self._started = True
        angle, rate, buttons = self.device.read()
        self._angle, self._rate = float(angle), float(rate)
        lost = bool(self.device.lost)
        acc = (self._rate - self._prev_rate) / self.period
        self._prev_rate = self._rate
        self._acc_f += min(self.period * 2 * math.pi * 10.0, 1.0) * (acc - self._acc_f)
        sp = self.steering_params
        tau_h = sp.wheel_inertia * self._acc_f + sp.wheel_damping * self._rate - self._sent
        s, o = self.state, self._out
        o.update(x=s[_DX], y=s[_DY], heading=s[_DPSI], lateral_speed=s[_DV], yaw_rate=s[_DR],
                 steering_angle=self._angle, steering_rate=self._rate, driver_torque=tau_h,
                 button=int(buttons & 1), device_lost=int(lost),
                 device_latency=float(getattr(self.device, "latency", math.nan)),
                 device_fault=getattr(self.device, "fault", ""),
                 driver_setpoint=self._angle + tau_h / self.k_nominal)
        return o

    def advance(self, time, u):
        c, sp = self.config, self.steering_params
        dt = self.period
        if hasattr(self.device, "set_input"):
            self.device.set_input(u["ui_steer"], u["ui_button"])
        tau = time - self.control_period * math.floor(time / self.control_period + 1e-9)
        theta_a = u["automation_setpoint"] + u["automation_setpoint_rate"] * tau
        motor, tau_c = device_step(self.state, self._angle, theta_a, u["torque_kp"], u["torque_ki"], c.pi_tolerance,
                                   c.pi_equal_samples, u["road_feedback_torque"], sp.centering_stiffness,
                                   sp.motor_torque_limit, dt)
        safe = u["safe_state"] > 0.5
        self._sent = float(self.device.command(0.0 if safe else motor, FLAG_SAFE_STATE if safe else FLAG_ENABLED))
        delta = u["road_wheel_command"] if u["decoupled"] > 0.5 else self._angle / sp.steering_ratio
        vehicle_step(self.state, delta, c.speed, dt, self._veh)
        dev = self.device
        self._out.update(motor_torque=self._sent, automation_torque=self._sent - tau_c if self._sent else 0.0,
                         centering_torque=tau_c, road_wheel_angle=delta,
                         # a device with a torque map (evdev) reports its own torque and saturations
                         device_torque=getattr(dev, "device_torque", self._sent),
                         torque_saturations=getattr(dev, "saturations", 0),
                         torque_saturated_time=getattr(dev, "saturated_time", 0.0))

    def close(self, status: str) -> None:
        try:
            self.device.stop()
        except Exception:
            pass

    def get_state(self):
        return self.state.copy()

    def set_state(self, s):
        self.state[:] = s

    def describe(self):
        return {"kind": "DeviceWheelPlant", "device": self.device.describe(), "vehicle": values(self.vehicle_params),
                "steering": values(self.steering_params), "speed": self.config.speed,
                "physics_period": self.config.physics_period, "nominal_arm_stiffness": self.k_nominal}


# --- clock and monitors -----------------------------------------------------------------------


class MonitoredWallClock(WallClock):
    """A :class:`~sharedsteer.sim.engine.WallClock` that measures every tick it releases.

    Waiting is hybrid: :func:`time.sleep` until ``spin_threshold`` (0.4 ms) before the due time,
    then a busy wait on :func:`time.perf_counter` (CLOCK_MONOTONIC), so a tick starts within a
    few microseconds of its due time whenever the process is on a CPU then. The spin costs up
    to ``spin_threshold / period`` of one core (40 % at 1 kHz; about 50 % with the tick work).
    The 0.4 ms margin was chosen over 0.3 and 0.6 ms on the 2-core test VM in runs whose helper
    processes still inherited the loop's FIFO priority; not re-measured since (docs/simulator.md).

    ``lateness`` of a tick: how long after its due wall time it started (s). A *deadline miss*
    is a tick that started more than ``period`` late, i.e. after the due time of the tick that
    follows it: its whole slot was already over. The *period error* of a tick is its start
    interval from the previous tick minus the nominal interval. The measurements go into
    preallocated arrays (``capacity`` ticks, grown by doubling), so the hot path allocates
    no Python objects per tick beyond the floats of the arithmetic.

    ``gc_interval`` (s, 0 = off): while the cyclic collector is disabled for a run
    (:meth:`RealtimeRun.execute`), collect the youngest generation at most this often, only in a
    wait with more than ``gc_slack`` (0.6 ms) to spare, so cycles made during a long run are
    still freed without a collection ever delaying a tick.
    """

    def __init__(self, period: float = 0.001, spin_threshold: float = 0.0004, *, capacity: int = 65536,
                 gc_interval: float = 0.0, gc_slack: float = 0.0006):
        super().__init__(spin_threshold=spin_threshold)
        self.period = float(period)
        self.gc_interval, self.gc_slack = float(gc_interval), float(gc_slack)
        self._capacity = max(int(capacity), 16)
        self._late = np.zeros(self._capacity)
        self._perr = np.zeros(self._capacity)
        self._n = 0
        self.misses = 0
        self.gc_collections = 0
        self.gc_time_max = 0.0
        self._recent = deque()  # wall times of recent ticks (achieved rate over the last second)
        self._miss_times = deque()
        self._prev_now = self._prev_sim = None
        self._next_gc = 0.0
        self._cpu0 = self._wall0 = 0.0
        self._cpu_end = self._wall_end = None

    @property
    def lateness(self) -> np.ndarray:
        """Lateness of every tick so far (s), a view."""
        return self._late[:self._n]

    @property
    def period_errors(self) -> np.ndarray:
        """Period error of every tick after the first (s), a view."""
        return self._perr[:max(self._n - 1, 0)]

    def start(self) -> None:
        self._n = 0
        self.misses = 0
        self.gc_collections = 0
        self.gc_time_max = 0.0
        self._recent.clear()
        self._miss_times.clear()
        self._prev_now = self._prev_sim = None
        self._cpu0, self._wall0 = _time.process_time(), _time.perf_counter()
        self._cpu_end = self._wall_end = None
        super().start()
        self._next_gc = self._t0 + self.gc_interval

    def stop(self) -> None:
        """Mark the end of the run for the CPU-use figure of :meth:`summary` (optional)."""
        self._cpu_end, self._wall_end = _time.process_time(), _time.perf_counter()

    def reserve(self, ticks: int) -> None:
        """Make room for ``ticks`` measurements now, so no tick of the run grows the arrays."""
        while self._capacity < int(ticks) + 2:
            self._grow()

    def _grow(self) -> None:
        self._capacity *= 2
        self._late = np.concatenate([self._late, np.zeros(self._capacity - self._late.size)])
        self._perr = np.concatenate([self._perr, np.zeros(self._capacity - self._perr.size)])

    def wait_until(self, sim_time: float) -> float:
        clock = _time.perf_counter
        target = self._t0 + sim_time
        now = clock()
        remaining = target - now
        if remaining > self.spin_threshold:
            if self.gc_interval > 0.0 and remaining > self.gc_slack and now >= self._next_gc:
                gc.collect(0)
                after = clock()
                self.gc_collections += 1
                self.gc_time_max = max(self.gc_time_max, after - now)
                self._next_gc = after + self.gc_interval
                remaining = target - after
            if remaining > self.spin_threshold:
                _time.sleep(remaining - self.spin_threshold)
        now = clock()
        while now < target:
            now = clock()
        late = now - target
        n = self._n
        if n + 1 >= self._capacity:
            self._grow()
        self._late[n] = late
        if self._prev_now is not None:
            self._perr[n - 1] = (now - self._prev_now) - (sim_time - self._prev_sim)
        self._n = n + 1
        self._prev_now, self._prev_sim = now, sim_time
        if late > self.period:
            self.misses += 1
            self._miss_times.append(now)
            while now - self._miss_times[0] > 1.0:
                self._miss_times.popleft()
        self._recent.append(now)
        while now - self._recent[0] > 1.0:
            self._recent.popleft()
        return late

    @property
    def achieved_rate(self) -> float:
        """Ticks in the last second of wall time (Hz; over the elapsed time in the first second)."""
        if len(self._recent) < 2:
            return 0.0
        span = self._recent[-1] - self._recent[0]
        return (len(self._recent) - 1) / span if span > 0 else 0.0

    @property
    def recent_misses(self) -> int:
        """Deadline misses in the last second of wall time (as of the newest miss or tick)."""
        if self._miss_times and self._recent and self._recent[-1] - self._miss_times[0] > 1.0:
            now = self._recent[-1]
            while self._miss_times and now - self._miss_times[0] > 1.0:
                self._miss_times.popleft()
        return len(self._miss_times)

    def summary(self) -> dict:
        late = self.lateness
        perr = np.abs(self.period_errors)
        n = late.size
        cpu_end = self._cpu_end if self._cpu_end is not None else _time.process_time()
        wall_end = self._wall_end if self._wall_end is not None else _time.perf_counter()
        wall = wall_end - self._wall0
        return {"ticks": int(n), "deadline_misses": int(self.misses),
                "deadline_miss_fraction": float(self.misses / n) if n else 0.0,
                "period_error_p99_ms": float(np.percentile(perr, 99) * 1e3) if perr.size else 0.0,
                "period_error_max_ms": float(perr.max() * 1e3) if perr.size else 0.0,
                "lateness_p99_ms": float(np.percentile(late, 99) * 1e3) if n else 0.0,
                "lateness_max_ms": float(late.max() * 1e3) if n else 0.0,
                "spin_threshold_ms": self.spin_threshold * 1e3,
                "process_cpu_percent": float(100.0 * (cpu_end - self._cpu0) / wall) if wall > 0 else 0.0,
                "gc_collections": int(self.gc_collections), "gc_time_max_ms": self.gc_time_max * 1e3}


class RateMonitor(Component):
    """Publishes the clock's measurements at 100 Hz: achieved rate (Hz), deadline misses so far,
    the largest period error and tick lateness since the last sample (s), and ``overrun_storm``
    (1 while more than ``storm_misses`` deadlines were missed in the last second)."""

    outputs = ("achieved_rate", "deadline_misses", "period_error", "tick_lateness", "overrun_storm")

    def __init__(self, clock: MonitoredWallClock, *, storm_misses: int = 50, period: float = 0.01,
                 name: str = "rate_monitor"):
        self.name, self.period = name, period
        self.clock, self.storm_misses = clock, int(storm_misses)
        self._seen = 0

    def reset(self, rng):
        self._seen = 0

    def update(self, time, u):
        c = self.clock
        late = c.lateness[self._seen:]
        perr = c.period_errors[max(self._seen - 1, 0):]
        self._seen += late.size
        return {"achieved_rate": c.achieved_rate, "deadline_misses": c.misses,
                "period_error": float(np.abs(perr).max()) if perr.size else 0.0,
                "tick_lateness": float(late.max()) if late.size else 0.0,
                "overrun_storm": int(c.recent_misses > self.storm_misses)}


class SafetyMonitor(Component):
    """The safe state, latched at 1 kHz: ``safe_state`` 1 and ``safe_reason`` set as soon as the
    device reports a fault (an implausible reading, or the rig's own safe state), is lost, the automation process is dead or an overrun storm is on; the run ends
    ``linger`` seconds later ("safe state: <reason>") so the log shows the aftermath."""

    inputs = ("device_lost", "device_fault", "automation_alive", "overrun_storm")
    input_defaults = {"device_lost": 0, "device_fault": "", "automation_alive": 1, "overrun_storm": 0}
    outputs = ("safe_state", "safe_reason")

    def __init__(self, *, period: float = 0.001, linger: float = 1.0, name: str = "safety"):
        self.name, self.period, self.linger = name, period, linger
        self.reset(None)

    def reset(self, rng):
        self.reason = ""
        self.since = None
        self._now = 0.0

    def initial_outputs(self):
        return {"safe_state": 0, "safe_reason": ""}

    def update(self, time, u):
        self._now = time
        if not self.reason:
            if u.get("device_fault"):  # optional: a caller outside a diagram may leave it out
                self.reason = f"device fault: {u['device_fault']}"
            elif u["device_lost"]:
                self.reason = "device lost (no wheel packet for 50 ms)"
            elif not u["automation_alive"]:
                self.reason = "automation process dead or stalled"
            elif u["overrun_storm"]:
                self.reason = "overrun storm (deadline misses)"
            if self.reason:
                self.since = time
        return {"safe_state": int(bool(self.reason)), "safe_reason": self.reason}

    def done(self):
        if self.reason and self._now - self.since >= self.linger:
            return f"safe state: {self.reason}"
        return None


# --- the planner in its own process -------------------------------------------------------------


def _planner_main(conn, scenario, scheme):  # pragma: no cover - runs in the child process
    from sharedsteer.hil.priority import drop_realtime_priority, raise_nice

    drop_realtime_priority()  # a FIFO solve at the loop's priority would hold a CPU the loop needs
    raise_nice(-10)  # but ahead of the browser and other jobs: a stalled replan is a safe state
    from sharedsteer.automation.nmpc import NMPCPlanner
    from sharedsteer.automation.ocp import scheme_settings
    from sharedsteer.automation.vehicle_model import ocp_model
    from sharedsteer.models.vehicles import get_vehicle
    from sharedsteer.scenarios.run import road_of
    from sharedsteer.scenarios.scenario import load_scenario, scenario_from_dict

    sc = scenario_from_dict(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    vehicle = get_vehicle(sc.vehicle)
    settings = scheme_settings(scheme)
    planner = NMPCPlanner(road_of(sc).centerline, ocp_model(sc.vehicle, sc.speed), settings,
                          steering_ratio=vehicle.steering_ratio)
    conn.send(("ready", settings))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg[0] == "stop":
            return
        if msg[0] == "reset":
            planner.reset()
        elif msg[0] == "plan":
            _, state, t0, perceived, steer_rate, has_authority = msg
            conn.send(("plan", planner.plan(state, t0, perceived, steer_rate, has_authority=has_authority)))


class PlannerProcess:
    """The NMPC planner (``automation.nmpc.NMPCPlanner``) in a child process, behind the same
    ``plan``/``reset``/``settings`` interface that :class:`~sharedsteer.scenarios.components.NmpcAutomation`
    uses, without ever blocking the caller.

    ``plan(state, t0, ...)`` sends the state sampled at ``t0`` and returns the newest plan that
    came back - the one computed from the previous replan's state, delivered at ``t0`` - or,
    before the first, a plan holding the current road-wheel angle (``status`` "pending"). A
    request still unanswered ``stall_timeout`` seconds later marks the process stalled;
    :attr:`alive` is False then or once the process died.
    """

    def __init__(self, scenario, scheme: str, *, stall_timeout: float = 1.0, start_timeout: float = 120.0):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        sc = scenario.to_dict() if hasattr(scenario, "to_dict") else scenario
        self.process = ctx.Process(target=_planner_main, args=(child, sc, scheme), daemon=True,
                                   name="sharedsteer-nmpc")
        self.process.start()
        child.close()
        self.stall_timeout = stall_timeout
        if not self._conn.poll(start_timeout):
            self.close()
            raise InputError(f"the NMPC process did not start within {start_timeout:.0f} s")
        try:
            kind, self.settings = self._conn.recv()
        except EOFError:
            self.process.join(timeout=5.0)
            code = self.process.exitcode
            self._conn.close()
            raise RuntimeError(f"the NMPC process exited during start-up (exit code {code}); see its error above")
        self._latest = None
        self._returned = None
        self._outstanding_since = None
        self._dead = False
        self.plans_received = 0

    @property
    def alive(self) -> bool:
        if self._dead or not self.process.is_alive():
            self._dead = True
            return False
        if self._outstanding_since is not None and _time.perf_counter() - self._outstanding_since > self.stall_timeout:
            return False
        return True

    def poll(self) -> None:
        """Take every plan that arrived (called every 10 ms)."""
        if self._dead:
            return
        try:
            while self._conn.poll():
                kind, plan = self._conn.recv()
                if kind == "plan":
                    self._latest = plan
                    self.plans_received += 1
                    self._outstanding_since = None
        except (EOFError, OSError):
            self._dead = True

    def reset(self) -> None:
        self._latest = self._returned = None
        self._outstanding_since = None
        self._send(("reset",))

    def _send(self, msg) -> bool:
        if self._dead:
            return False
        try:
            self._conn.send(msg)
            return True
        except (BrokenPipeError, OSError):
            self._dead = True
            return False

    def plan(self, state, t0, perceived_obstacles=(), measured_steer_rate=0.0, has_authority=True):
        from dataclasses import replace

        from sharedsteer.automation.nmpc import Plan

        self.poll()
        if self._outstanding_since is None and self.alive:
            if self._send(("plan", tuple(float(v) for v in state), float(t0), list(perceived_obstacles),
                           None if measured_steer_rate is None else float(measured_steer_rate),
                           bool(has_authority))):
                self._outstanding_since = _time.perf_counter()
        latest = self._latest
        if latest is None:
            horizon = self.settings.horizon if hasattr(self.settings, "horizon") else 6.0
            st = np.tile(np.asarray(state, dtype=float), (2, 1))
            return Plan(t0=t0, delivered_at=t0, times=np.array([t0, t0 + horizon]), states=st,
                        controls=np.zeros(1), steering_ratio=1.0, ok=False, status="pending: first plan",
                        solver="none", iterations=0, solve_time=0.0)
        if latest is self._returned:
            return replace(latest, ok=False, status="late: previous plan held")
        self._returned = latest
        return latest

    def crash_for_test(self) -> None:
        """Kill the child process (tests of the safe state; safe to call from another thread)."""
        import os
        import signal

        os.kill(self.process.pid, signal.SIGKILL)

    def close(self) -> None:
        self._send(("stop",))
        self.process.join(timeout=2.0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=2.0)
        self._conn.close()


class AutomationHealth(Component):
    """Polls the :class:`PlannerProcess` every 10 ms; ``automation_alive`` 0 once it died or stalled."""

    outputs = ("automation_alive",)

    def __init__(self, planner: PlannerProcess, *, period: float = 0.01, name: str = "automation_health"):
        self.name, self.period, self.planner = name, period, planner

    def initial_outputs(self):
        return {"automation_alive": 1}

    def update(self, time, u):
        self.planner.poll()
        return {"automation_alive": int(self.planner.alive)}


# --- the keyboard / gamepad wheel ---------------------------------------------------------------


class KeyboardWheel:
    """A fallback wheel without hardware: the browser's keys or gamepad stick set the driver's
    setpoint ``theta_H = steer * max_angle``, an arm (``K_H``, ``B_H``) pulls a simulated wheel
    (``models.steering.steering_step``) towards it and the motor torque acts on that wheel, so
    the automation's torque still moves it (a haptic scheme without the haptics). While the
    driver steers the arm is firm (Table 3.1 Coupled Low: 14 N m/rad, 0.725 N m s/rad); with
    no input it relaxes (Manual Driving: 3.8 N m/rad, 0.56 N m s/rad), so a driver who lets go
    of the keys yields to the automation as one relaxing the grip would.

    ``set_input(steer in [-1, 1], button 0/1)`` is called by the plant at its sync point with the
    values the browser last sent.
    """

    kind = "keyboard"
    latency = 0.0

    def __init__(self, *, max_angle: float = 1.5, arm_stiffness: float = 14.0, arm_damping: float = 0.725,
                 relaxed_stiffness: float = 3.8, relaxed_damping: float = 0.56, period: float = 0.001):
        from sharedsteer.models.steering import SteeringParams, steering_step

        self._step = steering_step
        self.params = SteeringParams(centering_stiffness=0.0, wheel_damping=1.0)
        self._k = as_kernel(self.params)
        self.max_angle, self.arm = float(max_angle), (float(arm_stiffness), float(arm_damping))
        self.relaxed = (float(relaxed_stiffness), float(relaxed_damping))
        self.period = period
        self.angle = self.rate = 0.0
        self.steer = 0.0
        self.button = 0
        self._step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self._k, period)

    lost = False

    def start(self) -> None:
        self.angle = self.rate = 0.0

    def set_input(self, steer: float, button: float) -> None:
        self.steer = max(-1.0, min(1.0, float(steer)))
        self.button = int(button > 0.5)

    def read(self):
        return self.angle, self.rate, self.button

    def command(self, torque: float, flags: int = FLAG_ENABLED) -> float:
        if not (flags & FLAG_ENABLED):
            torque = 0.0
        k, b = self.arm if self.steer != 0.0 else self.relaxed
        self.angle, self.rate = self._step(self.angle, self.rate, self.steer * self.max_angle, 0.0, k, b,
                                           float(torque), 0.0, self._k, self.period)
        return float(torque)

    def stop(self) -> None:
        pass

    def close(self) -> None:
        pass

    def describe(self) -> dict:
        return {"kind": "keyboard", "max_angle": self.max_angle, "arm_stiffness": self.arm[0],
                "arm_damping": self.arm[1], "relaxed_stiffness": self.relaxed[0], "relaxed_damping": self.relaxed[1]}


def open_wheel(kind: str, *, rig_port: int = 28600, host: str = "127.0.0.1", rig_key: bytes | None = None,
               device_path: str | None = None, evdev_calibration=None):
    """The device wheel ``kind`` (``udp``, ``keyboard`` or ``evdev``; ``evdev_calibration`` is an
    :class:`~sharedsteer.hil.evdev_wheel.EvdevCalibration`; ``rig_key`` the UDP rig protocol's
    shared key, :func:`~sharedsteer.hil.rig.load_rig_key`)."""
    if kind == "udp":
        from sharedsteer.hil.rig import UdpWheel

        return UdpWheel(rig_port, host=host, key=rig_key)
    if kind == "keyboard":
        return KeyboardWheel()
    if kind == "evdev":
        from sharedsteer.hil.evdev_wheel import EvdevCalibration, EvdevWheel

        return EvdevWheel.open(device_path, evdev_calibration or EvdevCalibration())
    raise InputError(f"unknown wheel {kind!r}; choose one of: evdev, udp, keyboard")


def wait_for_device(wheel, timeout: float = 10.0) -> None:
    """Block until a UDP rig has sent its first packet (other wheels are ready at once)."""
    if getattr(wheel, "kind", "") != "udp":
        return
    deadline = _time.monotonic() + timeout
    while wheel.poll() is None:
        if _time.monotonic() > deadline:
            if getattr(wheel, "rejected", 0):
                why = wheel.last_rejection
                fix = ("; give the rig and the simulator the same key (--rig-key-file or SHAREDSTEER_RIG_KEY)"
                       if "tag" in why else "")
                raise InputError(f"no valid wheel packet on UDP port {wheel.port} within {timeout:.0f} s: "
                                 f"{wheel.rejected} refused, the last because: {why}{fix}")
            raise InputError(f"no wheel packets on UDP 127.0.0.1:{wheel.port} within {timeout:.0f} s; start the "
                             f"rig, or `sharedsteer rig-emulator --port {wheel.port}`")
        _time.sleep(0.002)


# --- the run ------------------------------------------------------------------------------------


@dataclass
class RealtimeResult:
    """Outcome of a real-time run: the engine's status and message, the safe-state reason ('' if
    none) and the measured timing (:meth:`MonitoredWallClock.summary` plus device latency)."""

    status: str
    message: str
    time: float
    wall_time: float
    safe_reason: str
    timing: dict = field(default_factory=dict)
    log: str | None = None
    stopped: bool = False

    @property
    def success(self) -> bool:
        """Ran to its end: not failed, no safe state, not stopped (aborted) by the operator."""
        return self.status in ("terminated", "truncated") and not self.safe_reason and not self.stopped


@dataclass
class RealtimeRun:
    """An assembled real-time run (see :func:`build_realtime_run`)."""

    run: Any
    simulator: Any
    clock: MonitoredWallClock
    wheel: Any
    planner: PlannerProcess | None
    duration: float
    components: dict

    def execute(self) -> RealtimeResult:
        # a full garbage collection can stall the loop for tens of ms: collect now, freeze what
        # exists and keep the automatic collector off while the clock runs; the clock collects
        # the youngest generation about once a second in a wait with time to spare
        self.clock.reserve(int(round(self.duration / self.clock.period)) + 1)
        gc.collect()
        gc.freeze()
        was_enabled = gc.isenabled()
        gc.disable()
        interval = self.clock.gc_interval
        self.clock.gc_interval = 1.0
        # a thread in this process (none by default) must hand the interpreter back quickly
        switch = sys.getswitchinterval()
        sys.setswitchinterval(0.0002)
        try:
            res = self.simulator.run(self.duration)
        finally:
            self.clock.stop()
            self.clock.gc_interval = interval
            sys.setswitchinterval(switch)
            if was_enabled:
                gc.enable()
            gc.unfreeze()
            self.wheel.stop()
        safety = self.components["safety"]
        timing = self.clock.summary()
        timing["device"] = self.wheel.describe()
        if hasattr(self.wheel, "statistics"):
            timing["device_statistics"] = self.wheel.statistics()
        if self.planner is not None:
            timing["plans_received"] = self.planner.plans_received
        rec = self.run.recorder
        return RealtimeResult(status=res.status, message=res.message, time=res.time, wall_time=res.wall_time,
                              safe_reason=safety.reason, timing=timing, log=str(rec.path) if rec else None,
                              stopped=bool(getattr(self.components.get("ui"), "stopped", False)))

    def close(self) -> None:
        if self.planner is not None:
            self.planner.close()


def _warm_up(sim, comps) -> None:
    """Run every component's code once before the clock starts (numba compiles on first use,
    which would otherwise stall the first ticks), then reset."""
    import pyarrow as pa

    from sharedsteer.road.obstacles import clearance

    # the first Arrow IPC batch of a process costs about 0.5 s (the recorder's first flush)
    schema = pa.schema([pa.field("f", pa.float64()), pa.field("i", pa.int8()), pa.field("s", pa.string())])
    writer = pa.ipc.new_stream(pa.BufferOutputStream(), schema)
    writer.write_batch(pa.record_batch([pa.array([1.0]), pa.array([1], type=pa.int8()), pa.array(["x"])],
                                       schema=schema))
    writer.close()
    world = comps.get("world")
    for o in getattr(world, "obstacles", ())[:1]:
        clearance(o.shape, 0.0, 0.0, 0.0, world.length, world.width)
    for _ in range(25):
        sim.step()
    sim.reset()


def build_realtime_run(scenario, *, scheme: str, wheel, out=None, duration: float | None = None, seed: int = 0,
                       ui=None, planner: PlannerProcess | None = None, storm_misses: int = 50,
                       trial_metadata: dict | None = None) -> RealtimeRun:
    """Compose a wall-clock run of ``scheme`` on ``scenario`` with a device ``wheel``.

    Parameters
    ----------
    scenario
        A :class:`~sharedsteer.scenarios.scenario.Scenario` or its name (``ch2``, ``ch3``, a path).
    scheme
        Scheme identifier (``sharedsteer.schemes.SCHEME_IDS``).
    wheel
        A device: :class:`~sharedsteer.hil.rig.UdpWheel`, :class:`KeyboardWheel` or
        :class:`~sharedsteer.hil.evdev_wheel.EvdevWheel` (:func:`open_wheel`).
    out
        Parquet log path (100 Hz) or None.
    ui
        A :class:`~sharedsteer.hil.server.UiHub` to show the run in the browser (50 Hz), or None.
    planner
        A running :class:`PlannerProcess` to reuse across trials; None starts one when the
        scheme's automation is the NMPC (it is closed by :meth:`RealtimeRun.close`).
    """
    from sharedsteer.scenarios.run import _automation_kind, build_run
    from sharedsteer.scenarios.scenario import Scenario, load_scenario
    from sharedsteer.sim import Simulator

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    from sharedsteer.schemes import SCHEME_IDS

    if scheme not in SCHEME_IDS:
        raise InputError(f"unknown scheme {scheme!r}; available: {', '.join(SCHEME_IDS)}")
    clock = MonitoredWallClock(period=scenario.physics_period)
    own_planner = False
    kind = _automation_kind(scheme, scenario)
    if kind == "nmpc" and planner is None:
        planner = PlannerProcess(scenario, scheme)
        own_planner = True
    if kind != "nmpc":
        planner = None

    def plant_factory(*, vehicle, steering, config, initial_pose, period):
        return DeviceWheelPlant(wheel, vehicle.body, steering, config, initial_pose=initial_pose,
                                control_period=period)

    def extend(b):
        b.add(RateMonitor(clock, storm_misses=storm_misses, period=scenario.control_period))
        b.add(SafetyMonitor(period=scenario.physics_period))
        b.connect("plant.device_lost", "safety.device_lost")
        b.connect("plant.device_fault", "safety.device_fault")
        b.connect("rate_monitor.overrun_storm", "safety.overrun_storm")
        b.connect("safety.safe_state", "plant.safe_state")
        if planner is not None:
            b.add(AutomationHealth(planner, period=scenario.control_period))
            b.connect("automation_health.automation_alive", "safety.automation_alive")
        channels = {"motor_torque": "plant", "device_lost": "plant", "device_latency": "plant",
                    "driver_setpoint": "plant", "button": "plant", "safe_state": "safety",
                    "safe_reason": "safety", "achieved_rate": "rate_monitor", "deadline_misses": "rate_monitor",
                    "period_error": "rate_monitor", "tick_lateness": "rate_monitor"}
        if hasattr(wheel, "torque_map"):  # the device's torque, scale and saturations (docs/log-format.md)
            channels.update(device_torque="plant", torque_saturations="plant", torque_saturated_time="plant")
        if ui is not None:
            from sharedsteer.hil.server import add_ui_bridge

            add_ui_bridge(b, ui, scenario=scenario, scheme=scheme, trial=trial_metadata)
        return channels

    try:
        run = build_run(scenario, scheme=scheme, seed=seed, out=out, duration=duration, driver="none",
                        planner=planner, plant_factory=plant_factory, extend=extend, clock="wall")
    except Exception:
        if own_planner:
            planner.close()
        raise
    comps = run.components
    if run.recorder is not None and hasattr(wheel, "torque_map"):
        # the scale and hard limit go into the log's metadata before its first batch is written
        run.recorder.metadata["device"] = {"profile": wheel.cal.profile, **wheel.torque_map.describe()}
        run.metadata["device"] = run.recorder.metadata["device"]
    # spread the 100 Hz work over the 1 ms ticks: the recorder and the display do not share a
    # tick with the agents, so no tick carries all of the slow work
    if "recorder" in comps:
        comps["recorder"].offset = 0.005
    if "ui" in comps:
        comps["ui"].offset = 0.003
    sim = Simulator(run.simulator.diagram, seed=seed, clock=clock)
    _warm_up(sim, comps)
    return RealtimeRun(run=run, simulator=sim, clock=clock, wheel=wheel, planner=planner if own_planner else None,
                       duration=run.duration, components=comps)
