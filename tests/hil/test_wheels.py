"""Force feedback that keeps playing, wheel profiles, torque scaling, calibration, shared options.

A fake device layer (python-evdev need not be installed) records every upload and play and
plays effects the way the kernel drivers read for the profiles do (ff-memless, new-lg4ff,
hid-fanatecff): an effect plays from its play until ``replay.length`` ms after its latest play
or update, for ever when the length is 0; once it ended, only a new play starts it again.
"""

from __future__ import annotations

import errno
import io
import json
import math
import subprocess
import sys
import textwrap
import types
from collections import namedtuple
from contextlib import redirect_stdout

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sharedsteer.errors import InputError
from sharedsteer.hil.evdev_wheel import EvdevCalibration, EvdevWheel, calibration_for_device
from sharedsteer.hil.wheels import (PROFILE_FIELDS, LEVEL_MAX, TorqueMap, WheelProfile, get_profile, load_calibration,
                                    load_profiles, match_profile, profile_from_dict, torque_map_for)

ecodes = types.SimpleNamespace(EV_KEY=1, EV_ABS=3, EV_FF=21, ABS_X=0, ABS_WHEEL=8, BTN_TRIGGER=288, BTN_SOUTH=304,
                               FF_CONSTANT=82, FF_SPRING=83, FF_AUTOCENTER=97, FF_GAIN=96)
Event = namedtuple("Event", "type code value")
AbsInfo = namedtuple("AbsInfo", "value min max fuzz flat resolution")
DevInfo = namedtuple("DevInfo", "bustype vendor product version")
ff = types.SimpleNamespace(
    Constant=namedtuple("Constant", "level ff_envelope"), Envelope=namedtuple("Envelope", "a b c d"),
    Effect=namedtuple("Effect", "type id direction trigger replay u"), Trigger=namedtuple("Trigger", "button interval"),
    Replay=namedtuple("Replay", "length delay"), EffectType=lambda ff_constant_effect: ff_constant_effect)


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


class KernelLikeDevice:
    """Records uploads (time, effect), plays (time, id, value) and writes; plays like ff-memless."""

    def __init__(self, clock, *, vendor=0x046D, product=0xC24F, uniq="SER1", path="/dev/input/event7",
                 fail_uploads=(), counts_per_level=0.0):
        self.clock, self.path, self.name, self.uniq = clock, path, "Fake wheel", uniq
        self.info = DevInfo(3, vendor, product, 0x111)
        self.uploads, self.plays, self.writes, self.erased = [], [], [], []
        self.fail_uploads = set(fail_uploads)  # upload indices that raise EIO
        self.effects = {}  # id -> dict(level, length, started, stop_at)
        self.raw = self.rest = 32768.0
        self.counts_per_level = counts_per_level  # the fake wheel turns with the force (calibration)
        self.closed = False

    def capabilities(self):
        return {ecodes.EV_ABS: [(ecodes.ABS_X, AbsInfo(32768, 0, 65535, 0, 0, 0))], ecodes.EV_KEY: [ecodes.BTN_TRIGGER],
                ecodes.EV_FF: [ecodes.FF_CONSTANT, ecodes.FF_SPRING, ecodes.FF_AUTOCENTER, ecodes.FF_GAIN]}

    def absinfo(self, code):
        return AbsInfo(int(self.raw), 0, 65535, 0, 0, 0)

    def read_one(self):
        if getattr(self, "_reported", None) == self.raw:
            return None
        self._reported = self.raw
        return Event(ecodes.EV_ABS, ecodes.ABS_X, int(self.raw))

    def write(self, etype, code, value):
        t = self.clock()
        self.writes.append((etype, code, value))
        if etype == ecodes.EV_FF and code in self.effects:
            self.plays.append((t, code, value))
            e = self.effects[code]
            e["started"] = value > 0
            e["stop_at"] = t + e["length"] / 1000.0

    def upload_effect(self, effect):
        n = len(self.uploads)
        self.uploads.append((self.clock(), effect))
        if n in self.fail_uploads:
            raise OSError(errno.EIO, "Input/output error")
        eid = len(self.effects) if effect.id == -1 else effect.id
        e = self.effects.setdefault(eid, {"started": False, "stop_at": 0.0})
        e["level"], e["length"] = effect.u.level, effect.replay.length
        if e["started"] and self.clock() < e["stop_at"] or e["length"] == 0:
            e["stop_at"] = self.clock() + e["length"] / 1000.0  # an update restarts a playing effect's length
        if self.counts_per_level:
            self.raw = min(65535.0, max(0.0, self.rest - self.counts_per_level * effect.u.level))
        return eid

    def erase_effect(self, eid):
        self.erased.append(eid)
        self.effects.pop(eid, None)

    def playing_level(self, t):
        """The force level the wheel renders at time ``t`` (0 when no effect plays)."""
        total = 0
        for e in self.effects.values():
            if e["started"] and (e["length"] == 0 or t < e["stop_at"]):
                total += e["level"]
        return total

    def close(self):
        self.closed = True


def backend_with(*devices):
    by_path = {d.path: d for d in devices}
    return types.SimpleNamespace(ecodes=ecodes, ff=ff, InputDevice=lambda p: by_path[p],
                                 list_devices=lambda: list(by_path))


def _run(wheel, dev, clock, seconds, torque=1.0, rate_hz=500.0, check_every=0.5):
    """Command ``torque`` at ``rate_hz`` for ``seconds``; the wheel's rendered level every
    ``check_every`` seconds."""
    n = int(round(seconds * rate_hz))
    seen = []
    for k in range(n):
        clock.t += 1.0 / rate_hz
        wheel.command(torque)
        if k % int(check_every * rate_hz) == 0:
            seen.append(dev.playing_level(clock.t))
    return seen


def test_force_keeps_playing_for_120_s_and_the_fake_catches_the_old_bug():
    clock = Clock()
    dev = KernelLikeDevice(clock)
    w = EvdevWheel(dev, backend_with(dev), EvdevCalibration(max_torque=2.0, torque_limit=2.0), clock=clock)
    w.start()
    seen = _run(w, dev, clock, 120.0, torque=1.0)  # a constant torque: uploads stop after the first
    assert all(level == round(0.5 * LEVEL_MAX) for level in seen[1:])
    assert dev.uploads[0][1].replay.length == 0
    plays = [t for t, _, v in dev.plays if v == 1]
    assert plays[0] == 0.0 and max(b - a for a, b in zip(plays, plays[1:])) <= 2.0 + 0.002 + 1e-9  # one command late at most
    assert len(dev.uploads) <= 3  # level 0 at start, 1 N m once: play does not need uploads

    # the same fake with the old behavior (65.535 s, played once) loses the force at 65.5 s
    clock2 = Clock()
    dev2 = KernelLikeDevice(clock2)
    old = EvdevWheel(dev2, backend_with(dev2), EvdevCalibration(max_torque=2.0, torque_limit=2.0,
                                                                replay_length_ms=0xFFFF, replay_interval=1e9),
                     clock=clock2)
    old.start()
    seen2 = _run(old, dev2, clock2, 120.0, torque=1.0)
    assert seen2[100] != 0 and seen2[-1] == 0


def test_play_is_reissued_after_a_pause_and_after_a_failed_upload():
    clock = Clock()
    dev = KernelLikeDevice(clock, fail_uploads={1})
    w = EvdevWheel(dev, backend_with(dev), EvdevCalibration(max_torque=2.0, torque_limit=2.0,
                                                            replay_length_ms=0xFFFF), clock=clock)
    w.start()
    _run(w, dev, clock, 1.0, torque=0.5)
    # upload 1 (the first command, t = 2 ms) failed with EIO: the effect was created anew (id -1)
    # at the next command and played at once; the force stayed on
    assert w.upload_errors == 1 and not w.lost
    assert dev.uploads[2][1].id == -1 and (0.004, 1, 1) in [(round(t, 6), i, v) for t, i, v in dev.plays]
    assert dev.playing_level(clock.t) == round(0.25 * LEVEL_MAX)
    w.stop()  # end of a trial
    clock.t += 300.0  # a long break: a finite-length effect has long ended
    n_plays = len(dev.plays)
    seen = _run(w, dev, clock, 1.0, torque=0.8)
    assert len(dev.plays) > n_plays and dev.plays[n_plays][0] == pytest.approx(300.0 + 1.0 + 0.002)
    assert all(level == round(0.4 * LEVEL_MAX) for level in seen)


def test_unplugged_device_is_lost_at_the_first_enodev():
    clock = Clock()
    dev = KernelLikeDevice(clock)
    w = EvdevWheel(dev, backend_with(dev), EvdevCalibration(), clock=clock)
    w.start()

    def gone(effect):
        raise OSError(errno.ENODEV, "No such device")

    dev.upload_effect = gone
    clock.t = 0.01
    w.command(1.0)
    assert w.lost and w.command(1.0) == 0.0


def _autocenter_sysfs(tmp_path, value):
    d = tmp_path / "class" / "input" / "event7" / "device" / "device"
    d.mkdir(parents=True)
    (d / "autocenter").write_text(f"{value}\n")
    (d / "range").write_text("540\n")
    return str(tmp_path)


def _restored(dev, gain, autocenter):
    ff_writes = [(c, v) for t, c, v in dev.writes if t == ecodes.EV_FF and c in (ecodes.FF_GAIN, ecodes.FF_AUTOCENTER)]
    return ff_writes[-2:] == [(ecodes.FF_GAIN, gain), (ecodes.FF_AUTOCENTER, autocenter)]


def test_close_and_a_crash_restore_gain_and_autocenter(tmp_path):
    root = _autocenter_sysfs(tmp_path, 12345)
    clock = Clock()
    dev = KernelLikeDevice(clock)
    cal = EvdevCalibration(autocenter_attribute="autocenter", restore_gain=0xFFFF)
    w = EvdevWheel(dev, backend_with(dev), cal, clock=clock, sysfs_root=root)
    w.start()
    assert (ecodes.EV_FF, ecodes.FF_AUTOCENTER, 0) in dev.writes  # off during the run
    clock.t = 0.01
    w.command(1.0)
    w.close()
    assert _restored(dev, 0xFFFF, 12345) and dev.erased == [0] and dev.closed
    n = len(dev.writes)
    w.close()  # idempotent
    assert len(dev.writes) == n

    dev2 = KernelLikeDevice(clock)
    with pytest.raises(RuntimeError):
        with EvdevWheel(dev2, backend_with(dev2), EvdevCalibration(restore_autocenter=777), clock=clock) as w2:
            w2.start()
            w2.command(1.0)
            raise RuntimeError("the simulation crashed")
    assert _restored(dev2, 0xFFFF, 777) and dev2.erased == [0]


def test_sigterm_restores_gain_and_autocenter(tmp_path):
    """A real SIGTERM in a child process: the handler restores the device and the process exits 143."""
    log = tmp_path / "writes.json"
    script = textwrap.dedent(f"""
        import json, os, signal, types
        from collections import namedtuple
        from sharedsteer.hil.evdev_wheel import EvdevCalibration, EvdevWheel
        e = types.SimpleNamespace(EV_KEY=1, EV_ABS=3, EV_FF=21, ABS_X=0, BTN_TRIGGER=288, FF_CONSTANT=82,
                                  FF_AUTOCENTER=97, FF_GAIN=96)
        A = namedtuple("A", "value min max")
        ff = types.SimpleNamespace(Constant=lambda l, env: l, Envelope=lambda *a: None,
                                   Effect=namedtuple("Effect", "type id direction trigger replay u"),
                                   Trigger=lambda *a: None, Replay=lambda *a: a, EffectType=lambda ff_constant_effect: 0)
        class Dev:
            path, name = "/dev/input/event9", "x"
            writes = []
            def capabilities(self): return {{3: [0], 1: [288], 21: [82, 97, 96]}}
            def absinfo(self, c): return A(0, -100, 100)
            def read_one(self): return None
            def write(self, *w):
                self.writes.append(w)
                json.dump(self.writes, open({str(log)!r}, "w"))
            def upload_effect(self, eff): return 0
            def erase_effect(self, i): self.writes.append(("erase", i))
            def close(self): pass
        w = EvdevWheel(Dev(), types.SimpleNamespace(ecodes=e, ff=ff), EvdevCalibration(restore_autocenter=4321))
        w.start()
        w.command(1.0)
        os.kill(os.getpid(), signal.SIGTERM)
        raise SystemExit("not reached")
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert r.returncode == 143, r.stderr
    writes = [tuple(w) for w in json.loads(log.read_text())]
    assert writes[-2:] == [(21, 96, 0xFFFF), (21, 97, 4321)]


# --- profiles -----------------------------------------------------------------------------------

UNIT_SUFFIX = {"N m": "_nm", "deg": "_deg", "ms": "_ms", "s": "_s"}


def test_every_profile_parses_is_complete_and_names_its_units():
    profiles = load_profiles()
    assert len(profiles) >= 13
    import dataclasses

    for f in dataclasses.fields(WheelProfile):
        unit = f.metadata["unit"]
        assert f.metadata["doc"]
        if unit != "-":
            assert f.name.endswith(UNIT_SUFFIX[unit]), f.name  # the unit is in the name, as in the files
    for pid, p in profiles.items():
        assert set(dataclasses.asdict(p)) == set(PROFILE_FIELDS)
        for name in PROFILE_FIELDS:
            v = getattr(p, name)
            assert v is not None and (not isinstance(v, str) or v.strip() or name.endswith("_attribute")), (pid, name)
        assert 0 < p.safe_torque_nm <= p.peak_torque_nm
        if not p.peak_torque_verified:
            assert any(w in p.peak_torque_source for w in ("unverified", "not re-checked", "placeholder")), pid
        if p.kernel_driver.startswith("hid-pidff") or "pidff" in p.kernel_driver:
            assert p.replay_length_ms == 0xFFFF, pid  # PID's infinite; 0 plays nothing before Linux 6.15
        else:
            assert p.replay_length_ms == 0, pid
        if p.is_direct_drive:
            assert p.safe_torque_nm <= min(10.0, 0.61 * p.peak_torque_nm), pid
    wanted = {(0x046D, 0xC24F): "logitech_g29", (0x046D, 0xC262): "logitech_g920", (0x046D, 0xC267): "logitech_g923",
              (0x044F, 0xB66E): "thrustmaster_t300rs", (0x044F, 0xB696): "thrustmaster_t248",
              (0x0EB7, 0x0020): "fanatec_csl_dd", (0x346E, 0x0004): "moza_r5", (0x346E, 0x0002): "moza_r9",
              (0x16D0, 0x0D60): "simucube2_pro", (0x1209, 0xFFB0): "openffboard"}
    for (v, d), pid in wanted.items():
        assert match_profile(v, d, profiles).id == pid
    assert match_profile(0x1234, 0x5678, profiles) is None


def test_a_profile_missing_a_field_or_with_bad_values_is_refused():
    import tomllib
    from importlib import resources

    text = (resources.files("sharedsteer") / "data" / "wheels" / "logitech_g29.toml").read_text()
    data = tomllib.loads(text)
    for name in ("peak_torque_nm", "replay_length_ms", "range_method"):
        bad = {k: v for k, v in data.items() if k != name}
        with pytest.raises(InputError, match=f"missing field.*{name}"):
            profile_from_dict(bad, "x")
    with pytest.raises(InputError, match="unknown field"):
        profile_from_dict({**data, "torque": 3}, "x")
    with pytest.raises(InputError, match="safe_torque_nm 9 exceeds"):
        profile_from_dict({**data, "safe_torque_nm": 9}, "x")
    with pytest.raises(InputError, match="usb_ids"):
        profile_from_dict({**data, "usb_ids": ["46d-c24f"]}, "x")
    with pytest.raises(InputError, match="unknown wheel profile 'g30'"):
        get_profile("g30")


# --- torque scaling -----------------------------------------------------------------------------


def test_torque_map_scale_limit_and_counted_saturations():
    m = TorqueMap(scale=30.0, limit_nm=2.0, peak_torque_nm=2.2)
    assert m.apply(30.0) == (1.0, False)  # 30 N m of rig torque = 1 N m at the wheel
    assert m.apply(-90.0) == (-2.0, True)
    assert m.apply(math.nan) == (0.0, False)
    assert m.level(1.1) == round(0.5 * LEVEL_MAX) and m.level(5.0) == m.level_limit == math.floor(2 / 2.2 * LEVEL_MAX)
    g29 = get_profile("logitech_g29")
    assert torque_map_for(g29, torque_scale="fit").scale == pytest.approx(66.0 / 2.2)
    with pytest.raises(InputError, match=r"--wheel-torque-limit 5 N m exceeds the Logitech G29 profile's safe limit"):
        torque_map_for(g29, torque_limit_nm=5.0)
    with pytest.raises(InputError, match="--wheel-peak-torque"):
        torque_map_for(get_profile("openffboard"))
    # OpenFFBoard: the measured peak caps the limit too
    assert torque_map_for(get_profile("openffboard"), peak_torque_nm=2.0).limit_nm == 2.0
    # saturations are counted, not silent: the wheel's counters and time
    clock = Clock()
    dev = KernelLikeDevice(clock)
    w = EvdevWheel(dev, backend_with(dev), EvdevCalibration(max_torque=2.2, torque_limit=1.0, torque_scale=10.0),
                   clock=clock)
    w.start()
    rig = [5.0, 12.0, -30.0, 9.9, 10.5, 0.0]  # device 0.5, 1.2*, -3*, 0.99, 1.05*, 0
    out = []
    for r in rig:
        clock.t += 0.001
        out.append(w.command(r))
    assert w.saturations == 3 and w.saturated_time == pytest.approx(0.003)
    assert out == pytest.approx([5.0, 10.0, -10.0, 9.9, 10.0, 0.0])  # rendered rig torque = limited device x scale


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3)), min_size=1,
                max_size=40),
       st.sampled_from([1.0, 3.0, "fit"]), st.sampled_from(["fanatec_csl_dd", "moza_r9", "simucube2_ultimate"]),
       st.one_of(st.none(), st.floats(0.5, 40.0)))
def test_a_direct_drive_base_never_receives_more_than_its_safe_limit(torques, scale, pid, claimed_peak):
    """Whatever the commands, the scale and a peak torque given on the command line (true or not):
    the torque at the wheel stays within the safe limit at the base's real strength."""
    prof = get_profile(pid)
    clock = Clock()
    dev = KernelLikeDevice(clock)
    cal = calibration_for_device(dev, profile=prof, torque_scale=scale, torque_limit=None, peak_torque=claimed_peak,
                                 sysfs_root="/nonexistent")
    w = EvdevWheel(dev, backend_with(dev), cal, clock=clock)
    w.start()
    for t in torques:
        clock.t += 0.003
        w.command(t)
        assert abs(w.device_torque) <= prof.safe_torque_nm
    worst = max(abs(e.u.level) for _, e in dev.uploads)
    true_peak = max(prof.peak_torque_nm, claimed_peak or 0.0)  # the stronger of the two figures
    assert worst / LEVEL_MAX * true_peak <= prof.safe_torque_nm + 1e-9
    with pytest.raises(InputError, match="safe limit"):
        calibration_for_device(dev, profile=prof, torque_limit=prof.safe_torque_nm * 1.01)


# --- calibration and list -----------------------------------------------------------------------


def _cli(argv, backend, *, ask=None, timing=None):
    from sharedsteer.cli.main import build_parser

    args = build_parser().parse_args(argv)
    args._backend, args._ask, args._timing = backend, ask, timing or {}
    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = args.func(args)
    return rc, buf.getvalue()


def test_wheel_list_with_no_device_and_with_a_g29(tmp_path):
    rc, out = _cli(["wheel", "list", "--config-dir", str(tmp_path)], backend_with())
    assert rc == 0 and "no force-feedback wheel found" in out
    dev = KernelLikeDevice(Clock())
    rc, out = _cli(["wheel", "list", "--json", "--config-dir", str(tmp_path)], backend_with(dev))
    listed = json.loads(out)["wheels"]
    assert [(w["usb_id"], w["profile"], w["calibration"]) for w in listed] == [("046d:c24f", "logitech_g29", None)]
    assert "FF_CONSTANT" in listed[0]["force_feedback"]


def test_calibrate_with_a_scripted_operator_stores_and_is_used(tmp_path):
    clock = Clock()
    # this fake wheel's axis grows to the LEFT and a positive level turns it RIGHT: both signs differ
    # from the profile's assumptions, so the stored calibration must carry both
    dev = KernelLikeDevice(clock, counts_per_level=0.5)
    positions = iter([33000.0, 60000.0, 4000.0])  # centre, left lock, right lock

    def operator(prompt):
        if prompt.startswith(("1/5", "2/5", "3/5")):
            dev.raw = next(positions)
            return ""
        if prompt.startswith("4/5"):
            assert "[900]" in prompt
            return "900"
        if prompt.startswith("5/5"):
            dev.raw = dev.rest = 33000.0  # centred, hands off
            return ""
        return "y" if prompt.startswith("Did") else ""

    rc, out = _cli(["wheel", "calibrate", "--config-dir", str(tmp_path), "--json"], backend_with(dev), ask=operator,
                   timing={"clock": clock, "sleep": clock.sleep})
    stored = json.loads(out)
    assert rc == 0 and stored["file"].endswith("wheels/046d_c24f_SER1.json")
    assert (stored["center_raw"], stored["axis_left_sign"], stored["level_left_sign"]) == (33000.0, 1, -1)
    assert stored["sweep_confirmed"] and stored["sweep_torque_nm"] == pytest.approx(0.25 * 2.2)
    # the sweep never exceeded its torque and the device was restored afterwards
    assert max(abs(e.u.level) for _, e in dev.uploads) <= 0.25 * LEVEL_MAX + 1
    assert _restored(dev, 0xFFFF, 0)
    cal = load_calibration(0x046D, 0xC24F, "SER1", tmp_path)
    ec = calibration_for_device(dev, profile=get_profile("logitech_g29"), stored=cal, sysfs_root="/nonexistent")
    assert ec.center == 33000.0 and ec.invert and ec.force_invert and ec.range_deg == 900.0
    # angle: left of centre is positive with this axis; torque left gives a negative level
    w = EvdevWheel(dev, backend_with(dev), ec, clock=clock)
    dev.raw = 34000.0
    assert w.read()[0] > 0
    w.start()
    clock.t += 1.0
    w.command(1.0)
    assert dev.uploads[-1][1].u.level < 0


def test_range_comes_from_the_driver_attribute_and_is_set_when_given(tmp_path):
    root = _autocenter_sysfs(tmp_path, 0)
    dev = KernelLikeDevice(Clock())
    g29 = get_profile("logitech_g29")
    assert calibration_for_device(dev, profile=g29, sysfs_root=root).range_deg == 540.0
    assert calibration_for_device(dev, profile=g29, range_deg=720.0, sysfs_root=root).range_deg == 720.0
    assert (tmp_path / "class/input/event7/device/device/range").read_text() == "720\n"


# --- shared options -----------------------------------------------------------------------------


def _options(noun, verb):
    import argparse

    from sharedsteer.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    verbs = next(a for a in sub.choices[noun]._actions if isinstance(a, argparse._SubParsersAction))
    return {s for a in verbs.choices[verb]._actions for s in a.option_strings}


def test_drive_and_session_take_the_same_wheel_options_and_errors_name_existing_ones():
    import re
    from pathlib import Path

    import sharedsteer.cli._wheel_options as wo
    import sharedsteer.hil.evdev_wheel as ev
    import sharedsteer.hil.wheels as wh

    drive, session = _options("scenario", "drive"), _options("study", "session")
    wheel_opts = {"--wheel", "--rig-port", "--device-timeout", "--device", "--wheel-profile", "--wheel-range-deg",
                  "--wheel-peak-torque", "--wheel-torque-limit", "--wheel-torque-scale", "--evdev-invert",
                  "--evdev-axis", "--evdev-button", "--config-dir", "--evdev-range-deg", "--evdev-max-torque",
                  "--evdev-torque-limit"}
    assert wheel_opts <= drive and wheel_opts <= session
    named = set()
    for mod in (ev, wh, wo):
        named |= set(re.findall(r"(--[a-z][a-z-]+)", Path(mod.__file__).read_text()))
    named -= {"--peak-torque", "--sweep-torque"}  # options of `wheel calibrate`, named in its messages only
    assert named <= drive and named <= session, named - (drive & session)


def test_drive_options_open_a_profiled_wheel_and_refuse_a_limit_above_the_safe_one(tmp_path):
    from sharedsteer.cli._wheel_options import open_wheel_from_args
    from sharedsteer.cli.main import build_parser

    dd = KernelLikeDevice(Clock(), vendor=0x0EB7, product=0x0020, path="/dev/input/event3")
    base = ["scenario", "drive", "--scheme", "manual", "--out", str(tmp_path / "r.parquet"), "--wheel", "evdev",
            "--config-dir", str(tmp_path)]
    w = open_wheel_from_args(build_parser().parse_args(base + ["--wheel-torque-scale", "fit"]),
                             backend=backend_with(dd))
    assert w.cal.profile == "fanatec_csl_dd" and w.cal.replay_length_ms == 0
    assert w.torque_map.limit_nm == 3.0 and w.torque_map.scale == pytest.approx(66.0 / 3.0)
    with pytest.raises(InputError, match=r"^--wheel-torque-limit 4 N m exceeds the Fanatec CSL DD"):
        open_wheel_from_args(build_parser().parse_args(base + ["--wheel-torque-limit", "4"]), backend=backend_with(dd))
    with pytest.raises(InputError, match="--wheel-torque-scale must be a positive number"):
        open_wheel_from_args(build_parser().parse_args(base + ["--wheel-torque-scale", "big"]),
                             backend=backend_with(dd))
