"""``sharedsteer drive``: one real-time run with a device wheel (spec 2.2.2, 3.2.2)."""

from __future__ import annotations

from sharedsteer.cli._common import print_json


def set_realtime_priority(enabled: bool) -> str:
    """Ask for SCHED_FIFO (Linux, needs privileges); returns what was obtained."""
    if not enabled:
        return "normal"
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        return "SCHED_FIFO 10"
    except (AttributeError, PermissionError, OSError) as exc:
        return f"normal ({type(exc).__name__}: real-time priority needs CAP_SYS_NICE)"


def _drive(args) -> int:
    from sharedsteer.errors import InputError
    from sharedsteer.hil.runtime import build_realtime_run, open_wheel, wait_for_device

    if args.wheel == "keyboard" and args.ui_port is None:
        raise InputError("--wheel keyboard steers from the browser: add --ui-port PORT and open the driver view")
    cal = None
    if args.wheel == "evdev":
        from sharedsteer.hil.evdev_wheel import EvdevCalibration

        cal = EvdevCalibration(range_deg=args.evdev_range_deg, max_torque=args.evdev_max_torque,
                               torque_limit=min(args.evdev_torque_limit or args.evdev_max_torque, args.evdev_max_torque),
                               invert=args.evdev_invert)
    from sharedsteer.hil.rig import load_rig_key
    from sharedsteer.hil.server import load_ui_token

    token = load_ui_token(args.token_file)
    wheel = open_wheel(args.wheel, rig_port=args.rig_port, host=args.host, rig_key=load_rig_key(args.rig_key_file),
                       device_path=args.device, evdev_calibration=cal)
    hub = None
    rr = None
    try:
        if args.ui_port is not None:
            from sharedsteer.hil.server import UiServer

            hub = UiServer(port=args.ui_port, host=args.host, token=token)
            hub.start()
            print(f"driver view: {hub.url('driver')}\noperator page: {hub.url('operator')}", flush=True)
        rr = build_realtime_run(args.scenario, scheme=args.scheme, wheel=wheel, out=args.out, duration=args.duration,
                                seed=args.seed, ui=hub.hub if hub else None, storm_misses=args.storm_misses)
        wait_for_device(wheel, args.device_timeout)
        if args.wait_for_operator:
            if hub is None:
                raise InputError("--wait-for-operator waits for Start on the operator page: add --ui-port PORT")
            hub.hub.set_status(state="waiting", message="waiting for the operator to start")
            print("waiting for Start on the operator page", flush=True)
            hub.hub.wait_for_action(("start",))
            hub.hub.set_status(state="running", message=args.scheme)
        priority = set_realtime_priority(args.realtime_priority)
        res = rr.execute()
    finally:
        if rr is not None:
            rr.close()
        wheel.close()
        if hub is not None:
            hub.stop()
    summary = {"status": res.status, "message": res.message, "safe_state": res.safe_reason or None,
               "stopped_by_operator": res.stopped,
               "time": res.time, "wall_time": res.wall_time, "log": res.log, "priority": priority, **res.timing}
    if args.json:
        print_json(summary)
    else:
        print(f"{res.status}: {res.message} at t = {res.time:.2f} s")
        if res.safe_reason:
            print(f"SAFE STATE: {res.safe_reason}; motor torque was set to zero")
        t = res.timing
        print(f"timing: {t['ticks']} ticks, {t['deadline_misses']} deadline misses "
              f"({100 * t['deadline_miss_fraction']:.3f} %), p99 period error {t['period_error_p99_ms']:.3f} ms")
        if res.log:
            print(f"log: {res.log}")
    return 0 if res.success else 1


def register(sub) -> None:
    from sharedsteer.schemes import SCHEME_IDS

    p = sub.add_parser(
        "drive", help="drive in real time with a device wheel (UDP rig, evdev, keyboard)",
        description="One wall-clock run: physics and the wheel at 1 kHz, the scheme and automation as in a "
                    "virtual run (the NMPC in its own process), recording at 100 Hz, the browser UI at 50 Hz. "
                    "The motor torque goes to zero and the run is marked on a lost device, a dead automation "
                    "process or an overrun storm. See docs/simulator.md.")
    p.add_argument("--scheme", required=True, choices=SCHEME_IDS, metavar="NAME",
                   help=f"control-sharing scheme: {', '.join(SCHEME_IDS)}")
    p.add_argument("--wheel", required=True, choices=("evdev", "udp", "keyboard"),
                   help="udp: a rig speaking the UDP rig protocol (or sharedsteer rig-emulator); evdev: a Linux "
                        "force-feedback wheel; keyboard: arrow keys / gamepad in the browser (needs --ui-port)")
    p.add_argument("--scenario", default="ch2", help="ch2, ch3 or a scenario TOML file (default: ch2)")
    p.add_argument("--out", required=True, help="run log (.parquet)")
    p.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="obstacle draw seed (default: 0)")
    p.add_argument("--rig-port", type=int, default=28600, help="UDP port for --wheel udp (default: 28600)")
    p.add_argument("--device", default=None, help="evdev device path, e.g. /dev/input/event5 (default: the first "
                                                  "wheel with force feedback)")
    p.add_argument("--evdev-range-deg", type=float, default=900.0, help="evdev wheel lock-to-lock rotation "
                                                                         "in degrees (default: 900)")
    p.add_argument("--evdev-max-torque", type=float, default=2.2, help="evdev wheel torque at full force-feedback "
                                                                       "level, N m (default: 2.2)")
    p.add_argument("--evdev-torque-limit", type=float, default=None, help="clip evdev torque commands, N m "
                                                                          "(default: the max torque)")
    p.add_argument("--evdev-invert", action="store_true", help="the evdev axis grows to the left")
    p.add_argument("--device-timeout", type=float, default=10.0, help="seconds to wait for the rig (default: 10)")
    p.add_argument("--ui-port", type=int, default=None, help="serve the browser UI on this port (default: none)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default: 127.0.0.1; others need a rig key for --wheel udp)")
    p.add_argument("--token-file", default=None, metavar="FILE",
                   help="UI access token from this owner-only file (default: $SHAREDSTEER_UI_TOKEN, else a random "
                        "one, printed in the URL)")
    p.add_argument("--rig-key-file", default=None, metavar="FILE",
                   help="shared key of the UDP rig protocol, an owner-only file (default: $SHAREDSTEER_RIG_KEY; "
                        "required off loopback)")
    p.add_argument("--storm-misses", type=int, default=50,
                   help="deadline misses within one second that trigger the safe state (default: 50)")
    p.add_argument("--wait-for-operator", action="store_true", help="start the run from the operator page")
    p.add_argument("--realtime-priority", action="store_true", help="ask for SCHED_FIFO scheduling")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_drive)
