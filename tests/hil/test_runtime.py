"""The real-time runner: device-wheel plant, rate monitor, safe state, NMPC process, drive CLI."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

import sharedsteer.hil.clock as clock_module
import sharedsteer.sim.engine as engine_module

from sharedsteer.hil.rig import FLAG_ENABLED, UdpWheel
from sharedsteer.hil.runtime import (DeviceWheelPlant, KeyboardWheel, MonitoredWallClock, RateMonitor, SafetyMonitor,
                                     build_realtime_run, wait_for_device)
from sharedsteer.models.steering import SteeringParams
from sharedsteer.models.vehicle_catalog import get_vehicle
from sharedsteer.sim.plant import PlantConfig

NO_STORM = 10**6  # the machine is shared: tests of other things must not trip the storm guard


class FakeDevice:
    """A wheel held at a fixed angle; remembers every command."""

    kind = "fake"
    latency = 0.0

    def __init__(self, angle=0.0):
        self.angle, self.lost, self.commands = angle, False, []

    def start(self):
        pass

    def read(self):
        return self.angle, 0.0, 0

    def command(self, torque, flags=FLAG_ENABLED):
        torque = torque if flags & FLAG_ENABLED else 0.0
        self.commands.append((torque, flags))
        return torque

    def stop(self):
        pass

    def describe(self):
        return {"kind": "fake"}


def _plant(device):
    v = get_vehicle("hmmwv")
    return DeviceWheelPlant(device, v.body, SteeringParams(steering_ratio=v.steering_ratio),
                            PlantConfig(speed=10.0))


def test_device_plant_commands_the_pi_law_plus_centering():
    dev = FakeDevice(angle=0.1)
    p = _plant(dev)
    p.reset(None)
    u = {k: 0.0 for k in p.inputs}
    u.update(automation_setpoint=0.3, automation_stiffness=10.0)
    out = p.output(0.0)
    assert out["steering_angle"] == 0.1
    p.advance(0.0, u)
    torque, flags = dev.commands[-1]
    assert torque == pytest.approx(10.0 * 0.2 - 1.98 * 0.1)
    assert flags & FLAG_ENABLED
    # the road wheels follow the device angle through the steering ratio; the vehicle moves
    p.advance(0.001, u)
    assert p._out["road_wheel_angle"] == pytest.approx(0.1 / p.steering_params.steering_ratio)
    assert p.output(0.002)["x"] == pytest.approx(0.02, rel=1e-3)
    u["safe_state"] = 1
    p.advance(0.002, u)
    assert dev.commands[-1][0] == 0.0 and not dev.commands[-1][1] & FLAG_ENABLED


def test_safety_monitor_latches_the_first_reason_and_ends_later():
    s = SafetyMonitor(linger=0.5)
    ok = {"device_lost": 0, "automation_alive": 1, "overrun_storm": 0}
    assert s.update(0.0, ok)["safe_state"] == 0
    out = s.update(0.1, dict(ok, automation_alive=0))
    assert out == {"safe_state": 1, "safe_reason": "automation process dead or stalled"}
    assert s.update(0.2, dict(ok, device_lost=1))["safe_reason"].startswith("automation")
    assert s.done() is None
    s.update(0.61, ok)
    assert s.done() == "safe state: automation process dead or stalled"


def test_monitored_clock_counts_misses():
    c = MonitoredWallClock(period=0.001)
    c.start()
    for k in range(20):
        c.wait_until(k * 0.001)
    time.sleep(0.01)
    c.wait_until(0.021)  # 10 ms late: a miss
    s = c.summary()
    assert s["ticks"] == 21 and s["deadline_misses"] >= 1
    assert s["period_error_max_ms"] > 5.0


def test_monitored_clock_miss_is_a_tick_starting_more_than_one_period_late(fake_time):
    fake = fake_time  # a loaded machine must not add misses of its own
    c = MonitoredWallClock(period=0.001)
    c.start()
    c.wait_until(0.0)
    fake.sleep(0.0015)
    c.wait_until(0.0)  # due at 0, started >= 1.5 ms late: a miss
    c.wait_until(0.5)  # waits for its due time: on time
    s = c.summary()
    assert c.lateness[1] >= 0.0015 and s["deadline_misses"] == 1
    assert c.lateness[2] < 0.001 <= c.lateness[1]
    assert s["lateness_max_ms"] >= 1.5 and s["spin_threshold_ms"] == pytest.approx(0.4)


def test_monitored_clock_waits_until_the_due_time_and_grows_its_arrays():
    c = MonitoredWallClock(period=0.001, capacity=16)  # smaller than the run: the arrays grow
    c.start()
    for k in range(40):
        c.wait_until(k * 0.001)
        assert time.perf_counter() - c._t0 >= k * 0.001  # never released early (spin to the due time)
    c.stop()
    s = c.summary()
    assert c.lateness.size == 40 and c.period_errors.size == 39 and s["ticks"] == 40
    assert np.all(c.lateness >= 0.0)
    assert s["process_cpu_percent"] > 0.0
    c.reserve(100_000)
    assert c._late.size >= 100_002 and c.lateness.size == 40


class _FakeTime:
    """A stand-in for the time module: sleep advances the clock, each reading moves it 1 us (so
    the busy wait ends) and a young-generation collection costs ``gc_cost`` s. Deterministic on
    a loaded machine, unlike wall time."""

    def __init__(self, gc_cost=0.0002):
        self.now, self.gc_cost = 100.0, gc_cost

    def perf_counter(self):
        self.now += 1e-6
        return self.now

    def sleep(self, seconds):
        self.now += max(seconds, 0.0)

    def process_time(self):
        return self.now


@pytest.fixture
def fake_time(monkeypatch):
    """The clock and the engine read :class:`_FakeTime` instead of the time module."""
    fake = _FakeTime()
    monkeypatch.setattr(clock_module, "_time", fake)
    monkeypatch.setattr(engine_module, "_time", fake)
    return fake


def test_monitored_clock_collects_the_young_generation_only_with_time_to_spare(fake_time, monkeypatch):
    fake = fake_time
    collected = []

    def collect(generation):
        assert generation == 0  # the youngest generation only
        collected.append(fake.now)
        fake.now += fake.gc_cost

    monkeypatch.setattr(clock_module.gc, "collect", collect)
    c = MonitoredWallClock(period=0.001, gc_interval=0.002)
    c.start()
    late = [c.wait_until(k * 0.001) for k in range(30)]
    s = c.summary()
    # at most one collection per gc_interval, each inside a wait with time to spare, and no tick late
    assert s["gc_collections"] == len(collected) >= 8
    assert all(b - a >= 0.002 for a, b in zip(collected, collected[1:]))
    assert max(late) < 1e-5 and s["gc_time_max_ms"] == pytest.approx(0.2, abs=0.01)
    collected.clear()
    off = MonitoredWallClock(period=0.001)  # off by default (RealtimeRun.execute turns it on)
    off.start()
    for k in range(10):
        off.wait_until(k * 0.001)
    assert off.summary()["gc_collections"] == 0 and not collected
    tight = MonitoredWallClock(period=0.001, gc_interval=0.001)
    tight.start()
    fake.sleep(0.002)
    for k in range(5):
        tight.wait_until(0.002 + k * 0.0005)  # 0.5 ms to spare: less than the 0.6 ms gc_slack
    assert tight.summary()["gc_collections"] == 0 and not collected


def test_rate_monitor_reports_the_worst_tick_since_its_last_sample(fake_time):
    fake = fake_time
    c = MonitoredWallClock(period=0.001)
    m = RateMonitor(c, storm_misses=1)
    c.start()
    for k in range(5):
        c.wait_until(k * 0.001)
    first = m.update(0.0, {})
    assert first["deadline_misses"] == 0 and first["overrun_storm"] == 0 and first["tick_lateness"] < 0.001
    fake.sleep(0.004)
    c.wait_until(0.005)
    c.wait_until(0.006)
    out = m.update(0.01, {})
    assert out["deadline_misses"] == 2 and out["overrun_storm"] == 1
    assert out["tick_lateness"] >= 0.002 and isinstance(out["tick_lateness"], float)
    assert m.update(0.02, {})["tick_lateness"] == 0.0  # nothing new since


def test_lost_device_zeroes_torque_and_marks_the_run(tmp_path):
    class Dropping(FakeDevice):
        def __init__(self):
            super().__init__(0.05)
            self.t0 = None

        def start(self):
            self.t0 = time.perf_counter()

        @property
        def lost(self):
            return self.t0 is not None and time.perf_counter() - self.t0 > 0.5

        @lost.setter
        def lost(self, v):
            pass

    dev = Dropping()
    rr = build_realtime_run("ch3", scheme="coupled_low", wheel=dev, out=tmp_path / "lost.parquet", duration=5.0,
                            storm_misses=NO_STORM)
    res = rr.execute()
    rr.close()
    assert res.safe_reason.startswith("device lost") and not res.success
    assert res.status == "terminated" and res.time < 2.5
    df = pd.read_parquet(tmp_path / "lost.parquet")
    after = df[df.safe_state == 1]
    assert len(after) > 50 and (after.motor_torque == 0).all()
    assert (df[df.safe_state == 0].device_lost == 0).all()
    assert {"achieved_rate", "deadline_misses", "period_error", "device_latency"} <= set(df.columns)


def test_keyboard_wheel_follows_the_input_and_feels_the_motor():
    w = KeyboardWheel(max_angle=1.0)
    w.set_input(0.5, 0)
    for _ in range(3000):
        w.command(0.0)
    assert w.read()[0] == pytest.approx(0.5, abs=0.01)
    for _ in range(3000):
        w.command(2.0)  # the motor pushes against the arm (K_H = 14 N m/rad)
    assert w.read()[0] == pytest.approx(0.5 + 2.0 / 14.0, abs=0.01)
    w.set_input(0.0, 0)
    for _ in range(5000):
        w.command(2.0)  # keys released: the relaxed arm (3.8 N m/rad) yields to the motor
    assert w.read()[0] == pytest.approx(2.0 / 3.8, abs=0.01)


@pytest.fixture
def emulator():
    procs = []

    def start(port, *extra, duration=30):
        p = subprocess.Popen([sys.executable, "-m", "sharedsteer.cli.main", "rig", "emulate", "--port", str(port),
                              "--duration", str(duration), "--json", *extra], stdout=subprocess.PIPE, text=True)
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.terminate()
        p.communicate(timeout=10)


def test_udp_rig_run_records_rate_and_latency(tmp_path, emulator):
    wheel = UdpWheel(0)
    emulator(wheel.port, "--amplitude", "0.2", "--frequency", "0.5")
    try:
        rr = build_realtime_run("ch3", scheme="coupled_low", wheel=wheel, out=tmp_path / "rig.parquet",
                                duration=4.0, storm_misses=NO_STORM)
        wait_for_device(wheel, 60)
        res = rr.execute()
        rr.close()
    finally:
        wheel.close()
    assert res.success, (res.message, res.timing.get("device_statistics"), res.timing["deadline_misses"])
    t = res.timing
    print(json.dumps(t))
    assert t["ticks"] >= 3990
    df = pd.read_parquet(tmp_path / "rig.parquet")
    assert abs(df.achieved_rate.iloc[-10:].median() - 1000.0) < 200.0
    assert df.device_latency.median() < 0.002  # arrival to torque inside the simulator (generous)
    # the emulated driver's sine reached the simulation through the device angle
    assert df.steering_angle.max() > 0.1 and df.steering_angle.min() < -0.1
    assert df.time.diff().iloc[1:].round(6).eq(0.01).all()


@pytest.mark.slow
def test_nmpc_process_death_enters_the_safe_state(tmp_path):
    wheel = KeyboardWheel()
    rr = build_realtime_run("ch2", scheme="hsc", wheel=wheel, out=tmp_path / "nmpc.parquet", duration=8.0,
                            storm_misses=NO_STORM)
    planner = rr.planner
    crashed = {}

    try:
        import threading

        timer = threading.Timer(1.5, lambda: (planner.crash_for_test(), crashed.setdefault("t", time.perf_counter())))
        timer.start()
        res = rr.execute()
        timer.cancel()
    finally:
        rr.close()
    assert planner.plans_received >= 3  # plans came back from the process before it died
    assert res.safe_reason == "automation process dead or stalled"
    df = pd.read_parquet(tmp_path / "nmpc.parquet")
    assert (df[df.safe_state == 1].motor_torque == 0).all()
    first = df.time[df.safe_state == 1].iloc[0]
    assert 1.0 < first < 3.0
    assert (df.planner_status[df.time > 0.5] != "").all()


def test_drive_cli_with_the_emulator(tmp_path, emulator, udp_port):
    port = udp_port
    emulator(port)
    out = tmp_path / "drive.parquet"
    r = subprocess.run([sys.executable, "-m", "sharedsteer.cli.main", "scenario", "drive", "--scheme", "coupled_high", "--wheel",
                        "udp", "--scenario", "ch3", "--rig-port", str(port), "--out", str(out), "--duration", "2",
                        "--storm-misses", str(NO_STORM), "--json", "--device-timeout", "60"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["status"] == "truncated" and summary["safe_state"] is None
    assert summary["ticks"] >= 1990 and out.exists()
    import pyarrow.parquet as pq

    meta = json.loads(pq.read_schema(out).metadata[b"sharedsteer"])
    assert meta["clock"] == "wall" and meta["scheme"] == "coupled_high"


def test_drive_cli_errors_are_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sharedsteer.cli.main", "scenario", "drive", "--scheme", "manual", "--wheel",
                        "udp", "--host", "0.0.0.0", "--out", str(tmp_path / "x.parquet")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--rig-key-file" in r.stderr


def test_keyboard_wheel_needs_the_browser(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sharedsteer.cli.main", "scenario", "drive", "--scheme", "manual", "--wheel",
                        "keyboard", "--out", str(tmp_path / "x.parquet")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--ui-port" in r.stderr


def test_new_commands_are_listed():
    r = subprocess.run([sys.executable, "-m", "sharedsteer.cli.main", "--help"], capture_output=True, text=True,
                       timeout=60)
    for cmd in ("scenario", "rig", "study"):  # scenario drive, rig emulate, study session
        assert cmd in r.stdout


def test_nmpc_and_ui_processes_leave_the_realtime_policy_of_their_parent():
    """Started from a SCHED_FIFO parent (--realtime-priority), the helpers must not run at the
    loop's priority: an equal-priority FIFO task is never preempted by the loop."""
    import os

    from sharedsteer.hil.priority import is_realtime
    from sharedsteer.hil.runtime import PlannerProcess
    from sharedsteer.hil.server import UiServer

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (AttributeError, PermissionError, OSError):
        pytest.skip("needs SCHED_FIFO (root or CAP_SYS_NICE)")
    planner = server = None
    try:
        planner = PlannerProcess("ch2", "hsc")
        server = UiServer(0).start()
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        assert not is_realtime(planner.process.pid)
        assert not is_realtime(server._process.pid)
        # with the privilege that allowed FIFO, the NMPC is favoured over ordinary processes
        assert os.getpriority(os.PRIO_PROCESS, planner.process.pid) == -10
        assert os.getpriority(os.PRIO_PROCESS, server._process.pid) == os.getpriority(os.PRIO_PROCESS, 0)
    finally:
        if planner is not None:
            planner.close()
        if server is not None:
            server.stop()
