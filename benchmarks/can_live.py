"""Live CAN latency: input frame to estimate frame on python-can's virtual bus, printed as JSON.

A sender thread plays 250 Hz input cycles (wheel speeds, IMU, then the steering frame that
triggers an estimate) on a virtual channel; a :class:`CanRackForceNode` thread decodes them, steps
the streaming estimator and sends the estimate frame; a listener thread receives the estimates.
Reported, in microseconds: ``frame_to_frame`` = the estimate frame's bus timestamp minus the
trigger frame's (both stamped by the virtual bus when sent: the DESIGN.md measure, target p99 <=
2 ms), ``frame_to_receipt`` = the listener's receive time minus the trigger frame's timestamp,
and the node's own ``processing`` time (recv returned to send returned). All three threads share
one process and its interpreter lock, as the virtual bus requires, so a sender in another process
or an ECU would see no more than this. The first cycles (until the estimator's compiled step is
warm) are excluded: ``--warmup`` of them.

The threads run inside :func:`sharedsteer.rackforce.can_live.low_latency_interpreter` (0.2 ms
thread switches, the loaded objects frozen out of the garbage collector), as ``rackforce live``
does; ``--switch-interval-us 0`` measures the untuned interpreter.

Usage: .venv/bin/python benchmarks/can_live.py [--model brush] [--cycles 2000] [--rate 250]
       [--switch-interval-us 200] [--realtime-priority]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import platform
import sys
import threading
import time
import uuid

import numpy as np

TARGET_P99_US = 2000.0
DBC = """VERSION ""
NS_ :
BS_:
BU_: ECU EST
BO_ 256 Steering: 8 ECU
 SG_ SteeringWheelAngle : 0|16@1- (0.1,0) [-780|780] "deg" EST
BO_ 257 WheelSpeeds: 8 ECU
 SG_ WheelSpeedRL : 0|16@1+ (0.001,0) [0|65] "rad/s" EST
 SG_ WheelSpeedRR : 16|16@1+ (0.001,0) [0|65] "rad/s" EST
BO_ 258 Imu: 8 ECU
 SG_ Roll : 0|16@1- (0.0001,0) [-3|3] "rad" EST
 SG_ Pitch : 16|16@1- (0.0001,0) [-3|3] "rad" EST
BO_ 512 RackForceEstimate: 8 EST
 SG_ RackForce : 0|32@1- (0.01,0) [-20000|20000] "N" ECU
 SG_ ColumnTorque : 32|16@1- (0.001,0) [-30|30] "N m" ECU
 SG_ Counter : 48|8@1+ (1,0) [0|255] "" ECU
"""
MAPPING = {
    "steering_angle": {"signal": "SteeringWheelAngle", "scale": math.pi / 180 / 16.0},
    "wheel_speed_rear_left": {"signal": "WheelSpeedRL"},
    "wheel_speed_rear_right": {"signal": "WheelSpeedRR"},
    "rolling_circumference": 2.2,
    "lateral_slope": {"signal": "Roll"},
    "longitudinal_slope": {"signal": "Pitch"},
    "estimate": {"message": "RackForceEstimate",
                 "signals": {"rack_force": {"signal": "RackForce"}, "column_torque": {"signal": "ColumnTorque"},
                             "counter": {"signal": "Counter"}}},
}


def _pct(xs):
    a = np.asarray(xs) * 1e6
    return {"p50_us": round(float(np.percentile(a, 50)), 1), "p99_us": round(float(np.percentile(a, 99)), 1),
            "max_us": round(float(a.max()), 1), "n": int(a.size)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="brush", choices=("linear", "brush", "rigid_ring"))
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--rate", type=float, default=250.0, help="input cycles per second")
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--switch-interval-us", type=float, default=None,
                    help="run the threads inside can_live.low_latency_interpreter with this switch "
                         "interval (us); default LIVE_SWITCH_INTERVAL_S; 0 leaves the interpreter as it is "
                         "(5 ms switches, full garbage collections)")
    ap.add_argument("--realtime-priority", action="store_true",
                    help="ask for SCHED_FIFO 10 for the process's threads (root or CAP_SYS_NICE)")
    args = ap.parse_args()

    import can
    import cantools

    from sharedsteer.cli.drive import set_realtime_priority
    from sharedsteer.rackforce.can_live import LIVE_SWITCH_INTERVAL_S, CanRackForceNode, low_latency_interpreter

    db = cantools.database.load_string(DBC, "dbc")
    t0 = time.perf_counter()
    node = CanRackForceNode(DBC, MAPPING, model=args.model)
    compile_s = time.perf_counter() - t0
    # after compiling (which must not run at a real-time policy), before the threads start: they inherit it
    priority = set_realtime_priority(args.realtime_priority)
    interval = LIVE_SWITCH_INTERVAL_S if args.switch_interval_us is None else args.switch_interval_us * 1e-6
    switching = low_latency_interpreter(interval) if interval > 0 else contextlib.nullcontext()
    with switching:
        return _measure(args, db, node, compile_s, priority, sys.getswitchinterval())


def _measure(args, db, node, compile_s, priority, switch_interval) -> int:
    import can
    import cantools

    channel = f"bench-{uuid.uuid4().hex}"
    node_bus, sender, listener = (can.Bus(interface="virtual", channel=channel) for _ in range(3))
    stop = threading.Event()
    th = threading.Thread(target=node.serve, args=(node_bus,), kwargs={"stop": stop}, daemon=True)
    th.start()
    triggers: list[float] = []
    received: list[tuple[float, float]] = []

    def listen():
        while len(received) < args.cycles:
            f = listener.recv(timeout=2.0)
            if f is None:
                return
            if f.arbitration_id == 256:
                triggers.append(f.timestamp)
            elif f.arbitration_id == 512:
                received.append((f.timestamp, time.time()))

    lt = threading.Thread(target=listen, daemon=True)
    lt.start()
    enc = {n: db.get_message_by_name(n) for n in ("Steering", "WheelSpeeds", "Imu")}
    period = 1.0 / args.rate
    start = time.perf_counter()
    for k in range(args.cycles):
        t = k * period
        omega = 8.0 / 2.2 * 2 * math.pi
        sender.send(can.Message(arbitration_id=257, is_extended_id=False,
                                data=enc["WheelSpeeds"].encode({"WheelSpeedRL": omega, "WheelSpeedRR": omega})))
        sender.send(can.Message(arbitration_id=258, is_extended_id=False,
                                data=enc["Imu"].encode({"Roll": 0.05 * math.sin(0.3 * t), "Pitch": 0.0})))
        sender.send(can.Message(arbitration_id=256, is_extended_id=False,
                                data=enc["Steering"].encode({"SteeringWheelAngle": 90.0 * math.sin(math.pi * t)})))
        wait = start + (k + 1) * period - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
    lt.join(5.0)
    stop.set()
    th.join(5.0)
    for b in (node_bus, sender, listener):
        b.shutdown()
    n = min(len(triggers), len(received))
    w = args.warmup
    f2f = [received[i][0] - triggers[i] for i in range(w, n)]
    f2r = [received[i][1] - triggers[i] for i in range(w, n)]
    st = node.stats
    p99 = _pct(f2f)["p99_us"]
    print(json.dumps({
        "benchmark": "can_live", "model": args.model, "cycles": args.cycles, "rate_hz": args.rate,
        "estimates": st.estimates_out, "priority": priority, "switch_interval_us": round(switch_interval * 1e6, 1), "lost": args.cycles - n, "compile_s": round(compile_s, 2),
        "frame_to_frame": _pct(f2f), "frame_to_receipt": _pct(f2r), "processing": _pct(st.processing_s[w:]),
        "target_p99_us": TARGET_P99_US, "meets_target": bool(p99 <= TARGET_P99_US),
        "python": sys.version.split()[0], "machine": platform.machine(),
        "python_can": can.__version__, "cantools": cantools.__version__,
    }, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
