"""The real-time runner: the same schemes and automation as a virtual run, on the wall clock.

This module assembles the run; its parts have a module each: :mod:`~sharedsteer.hil.plant`
(the device wheel plant), :mod:`~sharedsteer.hil.clock` (the measuring wall clock),
:mod:`~sharedsteer.hil.monitors` (rate and safe state), :mod:`~sharedsteer.hil.planner` (the NMPC
in its own process), :mod:`~sharedsteer.hil.keyboard` (the wheel without hardware) and
:mod:`~sharedsteer.hil.devices` (opening a wheel). Their names are importable from here too.

A run is the diagram of :func:`sharedsteer.scenarios.run.build_run` with two substitutions:

* the plant is a :class:`DeviceWheelPlant` (1 kHz): the steering-wheel angle and rate come from
  a device (UDP rig, evdev wheel, keyboard/gamepad wheel) and the motor torque goes back to it,
  ``saturate(PI law eq. 2.3 + self-centering eq. 3.3 + road feedback)``, computed with
  the automation torque law, road wheels and vehicle of the virtual plant
  (``sim.plant.automation_torque_step``, ``sim.plant.road_wheels_and_vehicle_step``);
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
import sys
from dataclasses import dataclass, field
from typing import Any

import pyarrow as pa

from sharedsteer.errors import InputError
from sharedsteer.hil.clock import MonitoredWallClock
from sharedsteer.hil.devices import open_wheel, wait_for_device
from sharedsteer.hil.keyboard import KeyboardWheel
from sharedsteer.hil.monitors import RateMonitor, SafetyMonitor
from sharedsteer.hil.planner import AutomationHealth, PlannerProcess
from sharedsteer.hil.plant import DeviceWheelPlant, device_step
from sharedsteer.hil.server import add_ui_bridge
from sharedsteer.road.obstacles import clearance
from sharedsteer.scenarios.result import RunResult
from sharedsteer.scenarios.run import automation_kind, build_run
from sharedsteer.scenarios.scenario import Scenario, load_scenario
from sharedsteer.schemes import SCHEME_IDS
from sharedsteer.sim import Simulator

__all__ = ["AutomationHealth", "DeviceWheelPlant", "KeyboardWheel", "MonitoredWallClock", "PlannerProcess",
           "RUNTIME_CHANNELS", "RateMonitor", "RealtimeResult", "RealtimeRun", "SafetyMonitor", "build_realtime_run",
           "device_step", "open_wheel", "wait_for_device"]

RUNTIME_CHANNELS = ("motor_torque", "device_lost", "device_latency", "safe_state", "achieved_rate",
                    "deadline_misses", "period_error", "tick_lateness")
"""Channels a real-time run adds to the log (see docs/simulator.md); an evdev wheel adds
``device_torque``, ``torque_saturations`` and ``torque_saturated_time``."""


@dataclass
class RealtimeResult:
    """Outcome of a real-time run: the engine's status and message, the safe-state reason ('' if
    none), the measured timing (:meth:`MonitoredWallClock.summary` plus device latency) and the
    run's :class:`~sharedsteer.scenarios.result.RunResult` (hits, clearances)."""

    status: str
    message: str
    time: float
    wall_time: float
    safe_reason: str
    timing: dict = field(default_factory=dict)
    log: str | None = None
    stopped: bool = False
    run: RunResult | None = None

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
                              stopped=bool(getattr(self.components.get("ui"), "stopped", False)),
                              run=self.run.result(res))

    def close(self) -> None:
        if self.planner is not None:
            self.planner.close()


def _warm_up(sim, comps) -> None:
    """Run every component's code once before the clock starts (numba compiles on first use,
    which would otherwise stall the first ticks), then reset."""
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
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if scheme not in SCHEME_IDS:
        raise InputError(f"unknown scheme {scheme!r}; available: {', '.join(SCHEME_IDS)}")
    clock = MonitoredWallClock(period=scenario.physics_period)
    own_planner = False
    kind = automation_kind(scheme, scenario)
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
            add_ui_bridge(b, ui, scenario=scenario, scheme=scheme, trial=trial_metadata)
        return channels

    try:
        # the device's scale and hard limit go into the log's metadata before its first batch;
        # the 100 Hz work is spread over the 1 ms ticks: the recorder (5 ms) and the display
        # (3 ms, hil/server.py) do not share a tick with the agents
        device = ({"device": {"profile": wheel.cal.profile, **wheel.torque_map.describe()}}
                  if hasattr(wheel, "torque_map") else None)
        run = build_run(scenario, scheme=scheme, seed=seed, out=out, duration=duration, driver="none",
                        planner=planner, plant_factory=plant_factory, extend=extend, clock="wall",
                        metadata_extra=device, recorder_offset=0.005)
    except Exception:
        if own_planner:
            planner.close()
        raise
    comps = run.components
    sim = Simulator(run.simulator.diagram, seed=seed, clock=clock)
    _warm_up(sim, comps)
    return RealtimeRun(run=run, simulator=sim, clock=clock, wheel=wheel, planner=planner if own_planner else None,
                       duration=run.duration, components=comps)
