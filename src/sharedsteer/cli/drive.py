"""``sharedsteer scenario drive`` (formerly ``sharedsteer drive``): one real-time run with a device
wheel (spec 2.2.2, 3.2.2). Registered by :mod:`sharedsteer.cli.scenario` through :func:`add_drive`."""

from __future__ import annotations

from sharedsteer.cli._common import ipv4_host, port, positive_float, positive_int, print_json, seed
from sharedsteer.schemes.ids import SCHEME_IDS

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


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
    from sharedsteer.cli._wheel_options import open_wheel_from_args
    from sharedsteer.hil.runtime import build_realtime_run, wait_for_device

    from sharedsteer.hil.server import load_ui_token

    token = load_ui_token(args.token_file)
    wheel = open_wheel_from_args(args)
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


def add_drive(commands) -> None:
    """Add ``drive`` (one real-time run with a person at a wheel) to the verbs ``commands``."""
    from sharedsteer.cli._wheel_options import add_wheel_options
    p = commands.add_parser(
        "drive", help="drive in real time with a device wheel (UDP rig, evdev, keyboard)",
        description="One wall-clock run: physics and the wheel at 1 kHz, the scheme and automation as in a "
                    "virtual run (the NMPC in its own process), recording at 100 Hz, the browser UI at 50 Hz. "
                    "The motor torque goes to zero and the run is marked on a lost device, a dead automation "
                    "process or an overrun storm. See docs/simulator.md.")
    p.add_argument("--scheme", required=True, choices=SCHEME_IDS, metavar="NAME",
                   help=f"control-sharing scheme: {', '.join(SCHEME_IDS)}")
    p.add_argument("--scenario", default="ch2", help="ch2, ch3 or a scenario TOML file (default: ch2)")
    p.add_argument("--out", required=True, help="run log (.parquet)")
    p.add_argument("--duration", type=positive_float("s"), default=None, help="seconds (default: the scenario's)")
    p.add_argument("--seed", type=seed, default=0, help="obstacle draw seed (default: 0)")
    add_wheel_options(p, device_timeout_default=10.0)
    p.add_argument("--ui-port", type=port, default=None,
                   help="serve the browser UI on this port, 1..65535 (default: none)")
    p.add_argument("--host", type=ipv4_host, default="127.0.0.1",
                   help="IPv4 address or host name to bind, resolved once at start (default: 127.0.0.1; others "
                        "need a rig key for --wheel udp)")
    p.add_argument("--token-file", default=None, metavar="FILE",
                   help="UI access token from this owner-only file (default: $SHAREDSTEER_UI_TOKEN, else a random "
                        "one, printed in the URL)")
    p.add_argument("--storm-misses", type=positive_int(), default=50,
                   help="deadline misses within one second that trigger the safe state (default: 50)")
    p.add_argument("--wait-for-operator", action="store_true", help="start the run from the operator page")
    p.add_argument("--realtime-priority", action="store_true", help="ask for SCHED_FIFO scheduling")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_drive)
