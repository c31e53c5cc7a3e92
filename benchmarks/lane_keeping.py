"""Lane keeping of the synthetic driver on the rig's wheel: does it weave? (docs/driver.md)

Two measurements, each for every value of ``DriverParams.friction_compensation`` given:

* ``corner``: a manual run on the Chapter 3 road from station 1400 m, 57 m before its first 300 m
  corner, with no obstacle; the steering-wheel angle above 0.25 Hz (second-order Butterworth,
  zero phase) after the first 10 s is the weave, its RMS in degrees, with the largest distance from
  the lane centre.
* ``trials``: the Manual Driving trials of a Chapter 3 study (``--participants``, ``--seed``),
  the same weave over the lane keeping between obstacles (everything from 0.5 s before an obstacle
  appears to 12 s after is left out), and the Driver Lag of every obstacle.

Prints JSON. ``friction_compensation = 0`` is the driver before session 11.

    .venv/bin/python benchmarks/lane_keeping.py --compensation 0,1 --participants 8 --seed 0
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from sharedsteer.driver.synthetic import DriverParams
from sharedsteer.scenarios.run import build_run
from sharedsteer.scenarios.scenario import load_scenario
from sharedsteer.sim.log import read_log
from sharedsteer.studies.protocol import expand
from sharedsteer.studies.trial import run_trial

HIGH_PASS = butter(2, 0.25, "highpass", fs=100.0, output="sos")


def weave(time, steering_angle, keep) -> float:
    """RMS (deg) of the wheel angle above 0.25 Hz over the samples ``keep``."""
    hp = sosfiltfilt(HIGH_PASS, np.degrees(np.asarray(steering_angle, dtype=float)))
    return float(np.sqrt(np.mean(hp[keep] ** 2))) if np.any(keep) else float("nan")


def corner(compensation: float, out_dir: Path) -> dict:
    scenario = dataclasses.replace(load_scenario("ch3"), start_station=1400.0, obstacles=())
    out = out_dir / f"corner_{compensation}.parquet"
    build_run(scenario, scheme="manual", seed=0, duration=30.0, out=out,
              driver_params=DriverParams(friction_compensation=compensation)).run()
    log = read_log(out)
    t = log.channel("time")
    keep = t > 10.0
    return {"weave_deg": round(weave(t, log.channel("steering_angle"), keep), 3),
            "max_lane_offset_m": round(float(np.abs(log.channel("lateral_offset")[keep] + 2.0).max()), 3)}


def trials(compensation: float, participants: int, seed: int, out_dir: Path) -> dict:
    base = DriverParams(friction_compensation=compensation)
    states, rows, weaves = {}, [], []
    out = out_dir / f"trials_{compensation}"
    for trial in expand("ch3", participants=participants, seed=seed):
        if trial.scheme != "manual":
            continue
        res = run_trial(dataclasses.asdict(trial), str(out), driver_state=states.get(trial.participant),
                        driver_base=base)
        states[trial.participant] = res["driver_state"]
        rows += res["obstacles"]
        log = read_log(out / "logs" / f"{trial.run_id}.parquet")
        t = log.channel("time")
        keep = t > 3.0
        for k, e in enumerate(log.channel("event")):
            if e and "appear:" in e:
                keep &= ~((t > t[k] - 0.5) & (t < t[k] + 12.0))
        if keep.sum() > 500:    # at least 5 s of lane keeping
            weaves.append(weave(t, log.channel("steering_angle"), keep))
            print(f"  {trial.run_id}: weave {weaves[-1]:.2f} deg", file=sys.stderr)
    lag = np.array([r["driver_lag"] for r in rows if r.get("driver_lag") is not None])
    return {"trials": len(weaves), "weave_deg_median": round(float(np.median(weaves)), 3),
            "weave_deg_max": round(float(np.max(weaves)), 3),
            "obstacles": len(rows), "hits": int(sum(r["hit"] for r in rows)),
            "driver_lag_mean_s": round(float(lag.mean()), 3), "driver_lag_median_s": round(float(np.median(lag)), 3),
            "driver_lag_over_2s": int((lag > 2.0).sum())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compensation", default="0,1", help="friction_compensation values (default 0,1)")
    ap.add_argument("--participants", type=int, default=8,
                    help="Chapter 3 study size whose Manual Driving trials are run (a quarter drive manually; 0: none)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        values = [float(v) for v in args.compensation.split(",")]
    except ValueError:
        ap.error(f"--compensation must be comma-separated numbers, got {args.compensation!r}")
    if any(v < 0 for v in values) or args.participants < 0:
        ap.error("--compensation values and --participants must be >= 0")
    result = {"participants": args.participants, "seed": args.seed, "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        for c in values:
            entry = {"friction_compensation": c, "corner": corner(c, Path(tmp))}
            if args.participants > 0:
                entry["trials"] = trials(c, args.participants, args.seed, Path(tmp))
            result["runs"].append(entry)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
