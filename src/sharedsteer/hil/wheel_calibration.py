"""``sharedsteer wheel list|calibrate``: connected force-feedback wheels and their calibration.

:func:`list_wheels` reports every evdev device with an absolute axis and FF_CONSTANT, its USB
ids, serial, matched profile and stored calibration. :func:`calibrate_wheel` asks the operator
(``ask(prompt) -> answer``, ``input`` on a terminal, a script in tests) to centre the wheel, turn
it to both locks and confirm the range, then runs a slow torque sweep (up to ``sweep_torque_nm``:
a ramp over 2 s and back, left level first, then the other sign) that gives the force direction
from the axis motion and that the operator confirms; the result is stored per device
(:func:`sharedsteer.hil.wheels.save_calibration`).
"""

from __future__ import annotations

import math
import time as _time
from typing import Callable

from sharedsteer.errors import InputError
from sharedsteer.hil.evdev_wheel import (EvdevCalibration, EvdevWheel, device_identity, has_force_feedback_wheel,
                                         read_sysfs_int)
from sharedsteer.hil.wheels import StoredCalibration, calibration_path, load_calibration, match_profile


def list_wheels(backend, *, config_dir=None) -> list[dict]:
    """Every connected force-feedback wheel: path, name, USB ids, uniq, profile, calibration."""
    out = []
    for path in backend.list_devices():
        try:
            dev = backend.InputDevice(path)
        except OSError:
            continue
        try:
            if not has_force_feedback_wheel(dev, backend):
                continue
            vendor, product, uniq = device_identity(dev)
            prof = match_profile(vendor, product)
            cal_file = calibration_path(vendor, product, uniq, config_dir)
            e = backend.ecodes
            ff_names = sorted(n for n in ("FF_CONSTANT", "FF_SPRING", "FF_DAMPER", "FF_FRICTION", "FF_INERTIA",
                                          "FF_PERIODIC", "FF_RAMP", "FF_GAIN", "FF_AUTOCENTER")
                              if getattr(e, n, None) in dev.capabilities().get(e.EV_FF, []))
            out.append({"path": path, "name": dev.name, "usb_id": f"{vendor:04x}:{product:04x}", "uniq": uniq,
                        "force_feedback": ff_names, "profile": prof.id if prof else None,
                        "profile_name": prof.name if prof else None,
                        "calibration": str(cal_file) if cal_file.exists() else None})
        finally:
            try:
                dev.close()
            except OSError:
                pass
    return out


def _drain(wheel: EvdevWheel) -> float:
    wheel.read()
    return float(wheel.raw)


def calibrate_wheel(dev, backend, *, profile=None, ask: Callable[[str], str] = input,
                    say: Callable[[str], None] = print, peak_torque_nm: float | None = None,
                    sweep_torque_nm: float | None = None, sweep_seconds: float = 2.0, clock=_time.perf_counter,
                    sleep=_time.sleep, sysfs_root: str = "/sys") -> StoredCalibration:
    """Measure centre, direction, range and force direction of ``dev`` with the operator.

    ``sweep_torque_nm`` (N m at the wheel) defaults to a quarter of the profile's safe limit, at
    most 1 N m (chosen: enough to turn a free wheel, small enough to hold); the sweep never
    exceeds it (the sweep's own torque map has it as its hard limit).
    """
    vendor, product, uniq = device_identity(dev)
    name = getattr(dev, "name", "")
    peak = peak_torque_nm if peak_torque_nm is not None else (profile.peak_torque_nm if profile else 2.2)
    if profile is not None and profile.measured_peak_required and peak_torque_nm is None:
        raise InputError(f"the {profile.name} has no fixed peak torque: measure it and give --peak-torque N_M")
    safe = min(profile.safe_torque_nm, peak) if profile else peak
    sweep = sweep_torque_nm if sweep_torque_nm is not None else min(0.25 * safe, 1.0)
    if not (0 < sweep <= safe):
        raise InputError(f"--sweep-torque must be within 0..{safe:g} N m (the safe limit), got {sweep!r}")
    say(f"{name} ({vendor:04x}:{product:04x}), profile: {profile.name if profile else 'none (unknown wheel)'}")
    axis = profile.axis if profile else "ABS_X"
    wheel = EvdevWheel(dev, backend, EvdevCalibration(axis=axis, max_torque=peak, torque_limit=sweep,
                                                      force_invert=False,
                                                      replay_length_ms=profile.replay_length_ms if profile else 0,
                                                      restore_gain=profile.default_gain if profile else 0xFFFF,
                                                      restore_autocenter=profile.default_autocenter if profile else 0,
                                                      autocenter_attribute=(profile.autocenter_sysfs_attribute
                                                                            if profile else ""),
                                                      profile=profile.id if profile else ""),
                       clock=clock, sysfs_root=sysfs_root)
    try:
        wheel.start()
        ask("1/5 Turn the wheel straight ahead and let go of it, then press Enter: ")
        center = _drain(wheel)
        ask("2/5 Turn the wheel to its LEFT lock and hold it there, then press Enter: ")
        left = _drain(wheel)
        ask("3/5 Turn the wheel to its RIGHT lock and hold it there, then press Enter: ")
        right = _drain(wheel)
        span = wheel.raw_max - wheel.raw_min
        if abs(left - right) < 0.05 * span:
            raise InputError(f"the {axis} axis hardly moved between the locks ({left:g} vs {right:g}); check the axis "
                             "(--evdev-axis) and run the calibration again")
        axis_left_sign = 1 if left > right else -1
        default_range = (read_sysfs_int(getattr(dev, "path", ""), profile.range_sysfs_attribute, sysfs_root)
                         if profile else None) or (profile.rotation_range_deg if profile else 900.0)
        answer = ask(f"4/5 Lock-to-lock rotation in degrees [{default_range:g}]: ").strip()
        try:
            range_deg = float(answer) if answer else float(default_range)
        except ValueError:
            raise InputError(f"range: expected a number of degrees, got {answer!r}") from None
        if not (0 < range_deg <= 3600 and math.isfinite(range_deg)):
            raise InputError(f"range: expected 1..3600 degrees, got {range_deg:g}")
        answer = ask(f"5/5 Centre the wheel and let go of it: it will turn slowly, at most {sweep:.2f} N m, one way "
                     "and then the other. Press Enter to start (s to skip): ").strip().lower()
        level_left_sign = profile.level_left_sign if profile else 1
        confirmed = False
        if answer != "s":
            moved = []
            for sign in (1, -1):
                start = _drain(wheel)
                extreme = start
                steps = max(int(round(sweep_seconds / 0.01)), 1)
                for k in list(range(1, steps + 1)) + list(range(steps - 1, -1, -1)):  # up and back down
                    wheel.command(sign * sweep * k / steps)
                    sleep(0.01)
                    raw = _drain(wheel)
                    if abs(raw - start) > abs(extreme - start):
                        extreme = raw
                moved.append(extreme - start)
            wheel.stop()
            # a positive level moved the raw axis by moved[0]; left is axis_left_sign
            if abs(moved[0]) > 0.01 * span and moved[0] * moved[1] < 0:
                level_left_sign = 1 if moved[0] * axis_left_sign > 0 else -1
            else:
                say("the wheel did not move clearly during the sweep; the profile's force direction is kept")
            confirmed = ask("Did the wheel turn slowly one way and then the other, without a jolt? [y/N]: "
                            ).strip().lower() in ("y", "yes")
            if not confirmed:
                say("not confirmed: the calibration is stored with sweep_confirmed = false; check the wheel's "
                    "own strength setting and run it again")
    finally:
        wheel.restore()
    return StoredCalibration(vendor=vendor, product=product, uniq=uniq, name=name,
                             profile=profile.id if profile else "", axis=axis, center_raw=center, left_raw=left,
                             right_raw=right, range_deg=range_deg, axis_left_sign=axis_left_sign,
                             level_left_sign=level_left_sign, sweep_torque_nm=sweep, sweep_confirmed=confirmed,
                             peak_torque_nm=peak_torque_nm)


__all__ = ["calibrate_wheel", "list_wheels", "load_calibration"]
