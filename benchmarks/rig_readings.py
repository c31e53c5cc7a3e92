"""Driverless check (d) of the Table 2.1 identification (docs/rig.md): Automatic Control runs.

For each candidate reading of Table 2.1 (a factor on the package's gains, R4 = 1), run the NMPC
alone on the Chapter 2 track and report how well the wheel follows the automation setpoint and
how far the vehicle strays from the centerline. Prints JSON.

    .venv/bin/python benchmarks/rig_readings.py --seeds 0,1

Readings relative to R4 (road-wheel angle, volts of the 0-5 V command): R1 x 110/35.2,
R2 x 7.33/35.2, R3 x 528/35.2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq

READINGS = {"R1": 110.0 / 35.2, "R2": 7.333 / 35.2, "R4": 1.0}


def run(reading: str, seed: int, out: str, predict_with: str = "plan", delay_compensation: bool = True) -> dict:
    import sharedsteer.scenarios.run as scenario_run
    import sharedsteer.schemes.registry as registry

    factor = READINGS[reading]
    original = registry.table_2_1_gains

    def scaled(condition, *args, **kwargs):
        g = original(condition, *args, **kwargs)
        return dataclasses.replace(g, proportional_gain=g.proportional_gain * factor,
                                   integral_gain=g.integral_gain * factor)

    # build_run reads both names from these modules' namespaces (imported at their tops)
    original_settings = scenario_run.scheme_settings
    registry.table_2_1_gains = scaled
    scenario_run.scheme_settings = lambda scheme, **kw: original_settings(
        scheme, predict_with=predict_with, delay_compensation=delay_compensation, **kw)
    try:
        r = scenario_run.build_run("ch2", scheme="automatic", seed=seed, out=out)
        # the patches must have reached the run (an import change once made them no-ops silently)
        assert r.planner.settings.predict_with == predict_with
        assert r.planner.settings.delay_compensation == delay_compensation
        r.run()
    finally:
        registry.table_2_1_gains = original
        scenario_run.scheme_settings = original_settings
    t = pq.read_table(out).to_pandas()
    err = np.degrees(t.automation_setpoint - t.steering_angle)
    return {"reading": reading, "seed": seed, "predict_with": predict_with,
            "delay_compensation": delay_compensation,
            "tracking_error_rms_deg": float(np.sqrt(np.mean(err ** 2))),
            "tracking_error_max_deg": float(np.max(np.abs(err))),
            "lateral_deviation_rms_m": float(np.sqrt(np.mean(t.lateral_offset ** 2))),
            "lateral_deviation_max_m": float(np.max(np.abs(t.lateral_offset)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--readings", default="R1,R2,R4")
    ap.add_argument("--out", default="/tmp")
    ap.add_argument("--predict-with", default="plan", choices=("plan", "measured"),
                    help="how the NMPC predicts the state at delivery (NMPCSettings.predict_with)")
    ap.add_argument("--no-delay-compensation", dest="delay_compensation", action="store_false",
                    help="plan from the state sampled at t0, as the dissertation's NMPC source does "
                         "(PredictX0=false), instead of the predicted delivery state "
                         "(NMPCSettings.delay_compensation, on in every scheme)")
    a = ap.parse_args()
    rows = [run(r, int(s), f"{a.out}/rig_reading_{r}_{s}_{a.predict_with}_{int(a.delay_compensation)}.parquet",
                a.predict_with, a.delay_compensation)
            for r in a.readings.split(",") for s in a.seeds.split(",")]
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
