"""Live CAN: the estimator node on python-can's virtual bus, end to end, against the batch estimator."""

import gc
import math
import sys
import threading
import uuid

import numpy as np
import pytest

from sharedsteer.errors import InputError

can = pytest.importorskip("can", reason="python-can is an optional dependency: pip install python-can")
cantools = pytest.importorskip("cantools", reason="cantools is optional: pip install cantools")

from sharedsteer.rackforce import estimate  # noqa: E402
from sharedsteer.rackforce.can_live import CanRackForceNode, low_latency_interpreter, open_bus  # noqa: E402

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
 SG_ Spare : 56|8@1+ (1,0) [0|255] "" ECU
"""
CIRC = 2.2
RATIO = 16.0
MAPPING = {
    "steering_angle": {"signal": "SteeringWheelAngle", "scale": math.pi / 180 / RATIO},
    "wheel_speed_rear_left": {"signal": "WheelSpeedRL"},
    "wheel_speed_rear_right": {"signal": "WheelSpeedRR"},
    "rolling_circumference": CIRC,
    "lateral_slope": {"signal": "Roll"},
    "longitudinal_slope": {"signal": "Pitch"},
    "estimate": {"message": "RackForceEstimate",
                 "signals": {"rack_force": {"signal": "RackForce"},
                             "column_torque": {"signal": "ColumnTorque"},
                             "counter": {"signal": "Counter"}}},
}


def _cycle(db, k):
    """The three input frames of sample k (250 Hz): a slalom on a slope, the trigger last."""
    t = k / 250.0
    v = 8.0 + 0.5 * math.sin(0.7 * t)
    omega = v / CIRC * 2 * math.pi
    msg = db.get_message_by_name
    return [
        can.Message(arbitration_id=257, is_extended_id=False,
                    data=msg("WheelSpeeds").encode({"WheelSpeedRL": omega * 1.01, "WheelSpeedRR": omega * 0.99})),
        can.Message(arbitration_id=258, is_extended_id=False,
                    data=msg("Imu").encode({"Roll": 0.08 * math.sin(0.3 * t), "Pitch": -0.02})),
        can.Message(arbitration_id=256, is_extended_id=False,
                    data=msg("Steering").encode({"SteeringWheelAngle": 90.0 * math.sin(2 * math.pi * 0.5 * t)})),
    ]


def _run(model, n, mapping=MAPPING, **options):
    """Send n cycles to a node on a fresh virtual channel; return (input frames, estimate frames, node)."""
    db = cantools.database.load_string(DBC, "dbc")
    channel = f"test-{uuid.uuid4().hex}"
    node_bus = can.Bus(interface="virtual", channel=channel)
    sender = can.Bus(interface="virtual", channel=channel)
    listener = can.Bus(interface="virtual", channel=channel)
    node = CanRackForceNode(DBC, mapping, model=model, **options)
    done = threading.Event()
    th = threading.Thread(target=node.serve, args=(node_bus,), kwargs={"max_estimates": n, "stop": done})
    th.start()
    try:
        for k in range(n):
            for f in _cycle(db, k):
                sender.send(f)
        seen = []
        while sum(1 for f in seen if f.arbitration_id == 512) < n:
            f = listener.recv(timeout=5.0)
            assert f is not None, "the node stopped answering"
            seen.append(f)
    finally:
        done.set()
        th.join(5.0)
        for b in (node_bus, sender, listener):
            b.shutdown()
    return seen, node, db


@pytest.mark.parametrize("model", ["brush", "rigid_ring"])
def test_estimate_frames_equal_the_batch_estimator(model):
    n = 400
    seen, node, db = _run(model, n)
    # the test's own decoding of the input frames it saw: the held value of each signal at each trigger
    held, rows, est = {}, [], []
    for f in seen:
        d = db.decode_message(f.arbitration_id, f.data)
        if f.arbitration_id == 512:
            est.append(d)
            continue
        held.update(d)
        if f.arbitration_id == 256:
            rows.append((f.timestamp, held["SteeringWheelAngle"] * math.pi / 180 / RATIO,
                         CIRC * 0.5 * (held["WheelSpeedRL"] + held["WheelSpeedRR"]) / (2 * math.pi),
                         held["Roll"], held["Pitch"]))
    t, delta, u, theta, phi = (np.array(c) for c in zip(*rows))
    ref = estimate(model, {"time": t, "steering_angle": delta, "speed": u, "lateral_slope": theta,
                           "longitudinal_slope": phi})
    rf = np.array([e["RackForce"] for e in est])
    assert len(rf) == n and np.max(np.abs(ref["rack_force"])) > 200.0  # a real signal, not zeros
    assert np.max(np.abs(rf - ref["rack_force"])) <= 0.005 + 1e-9  # half the DBC resolution, 0.01 N
    tc = ref["rack_force"] / (node.estimator.model.vehicle.rack_moment_ratio * node.estimator.model.vehicle.steering_ratio)
    assert np.max(np.abs(np.array([e["ColumnTorque"] for e in est]) - tc)) <= 0.0005 + 1e-12
    assert [e["Counter"] for e in est] == [k % 256 for k in range(n)]
    s = node.stats.summary()
    assert s["estimates_out"] == n and s["frames_in"] == 3 * n and s["saturated"] == {}
    assert len(node.stats.latencies_s) == n and s["trigger_to_send"]["p50_us"] > 0.0


def test_saturation_is_counted_and_waiting_for_signals():
    db = cantools.database.load_string(DBC, "dbc")
    mapping = dict(MAPPING, estimate={"message": "RackForceEstimate",
                                      "signals": {"rack_force": {"signal": "ColumnTorque", "scale": 1.0}}})
    node = CanRackForceNode(DBC, mapping, model="brush")
    frames = _cycle(db, 0)
    assert node.handle(frames[2]) is None  # the trigger before the other signals: wait
    assert node.stats.waiting_for_signals == 1
    out = None
    for k in range(1, 300):
        for j, f in enumerate(_cycle(db, k)):
            f.timestamp = k / 250.0 + j * 1e-4
            out = node.handle(f) or out
    # the rack force (hundreds of N) sent in a +-30 signal: at the limit, and counted
    assert db.decode_message(512, out.data)["ColumnTorque"] == pytest.approx(30.0, abs=1e-3) or \
        db.decode_message(512, out.data)["ColumnTorque"] == pytest.approx(-30.0, abs=1e-3)
    assert node.stats.saturated["rack_force"] > 100
    # a repeated timestamp is refused by the estimator's clock and counted, not raised
    again = _cycle(db, 299)[2]
    again.timestamp = 299 / 250.0 + 2e-4
    assert node.handle(again) is None and node.stats.out_of_order == 1


@pytest.mark.parametrize("change,words", [
    ({"estimate": {"message": "Nope", "signals": {}}}, "estimate message 'Nope' is not a message"),
    ({"estimate": {"message": "RackForceEstimate", "signals": {"torque": {"signal": "RackForce"}}}},
     "'torque' is not an estimate"),
    ({"estimate": {"message": "RackForceEstimate", "signals": {"rack_force": {"signal": "Force"}}}},
     "signal 'Force' is not in message RackForceEstimate"),
    ({"estimate": {"message": "RackForceEstimate", "signals": {"effective_height": {"signal": "RackForce"}}}},
     "rigid_ring output"),
    ({"estimate": None}, "mapping entry 'estimate' must be"),
    ({"trigger": "Gearbox"}, "trigger 'Gearbox' is not a message"),
    ({"estimate": {"message": "Steering", "signals": {}}}, "also an input message"),
    ({"lateral_slope": {"signal": "Bank"}}, "not in the DBC: lateral_slope (Bank)"),
])
def test_mapping_errors_name_the_entry(change, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)")):
        CanRackForceNode(DBC, dict(MAPPING, **change))


def test_open_bus_error_names_interface_and_fix():
    with pytest.raises(InputError, match=r"cannot open CAN interface 'socketcan' channel 'nocan7'.*ip link set nocan7 up"):
        open_bus("socketcan", "nocan7")


def test_cli_live_on_the_virtual_bus(tmp_path, capsys):
    import json

    from sharedsteer.cli.main import main

    (tmp_path / "car.dbc").write_text(DBC)
    (tmp_path / "map.json").write_text(json.dumps(MAPPING))
    channel = f"cli-{uuid.uuid4().hex}"
    result = {}

    def run():
        result["rc"] = main(["rackforce", "live", "--interface", "virtual", "--channel", channel,
                             "--dbc", str(tmp_path / "car.dbc"), "--mapping", str(tmp_path / "map.json"),
                             "--max-estimates", "30", "--duration", "60", "--out", str(tmp_path / "est.csv"),
                             "--json"])

    th = threading.Thread(target=run)
    th.start()
    db = cantools.database.load_string(DBC, "dbc")
    with can.Bus(interface="virtual", channel=channel) as sender:
        k = 0
        while th.is_alive() and k < 20000:  # the node joins the bus after it has compiled: keep sending
            for f in _cycle(db, k):
                sender.send(f)
            k += 1
            th.join(0.002)
    assert result["rc"] == 0
    d = json.loads(capsys.readouterr().out)
    assert d["estimates_out"] == 30 and d["interrupted"] is False and d["trigger_to_send"]["p99_us"] > 0
    import pandas as pd

    rec = pd.read_csv(tmp_path / "est.csv")
    assert len(rec) == 30 and {"time", "steering_angle", "speed", "rack_force", "column_torque"} <= set(rec.columns)
    assert np.all(np.diff(rec["time"]) > 0)
    # a missing DBC is a one-line error, exit 2
    assert main(["rackforce", "live", "--interface", "virtual", "--channel", channel, "--dbc",
                 str(tmp_path / "none.dbc"), "--mapping", str(tmp_path / "map.json")]) == 2
    assert "DBC file" in capsys.readouterr().err


def test_low_latency_interpreter_sets_and_restores_the_interpreter_also_on_error():
    before = sys.getswitchinterval()
    with pytest.raises(RuntimeError):
        with low_latency_interpreter(3e-4) as previous:
            assert previous == before
            assert sys.getswitchinterval() == pytest.approx(3e-4)
            assert gc.get_freeze_count() > 0  # the objects alive at entry are out of the collector's reach
            raise RuntimeError("a crash inside the live run")
    assert sys.getswitchinterval() == before
    assert gc.get_freeze_count() == 0
    with pytest.raises(InputError, match="interval_s"):
        with low_latency_interpreter(0.0):
            pass
    assert sys.getswitchinterval() == before
