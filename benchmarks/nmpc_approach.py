"""The NMPC alone (Automatic Control): Approach Distance and RMS Lateral Deviation. Prints JSON.

The check of issue 14 that needs no driver model: the dissertation's Automatic Control gives an
Approach Distance of 10.32 m (S.E. 1.12) and an RMS Lateral Deviation of 2.41 m (S.E. 0.063;
Tables 2.4, 2.5). This runs the Automatic trials of the Chapter 2 study (the study's own trial
function, so the metrics are those of ``study run``) with the shipped NMPC settings and with
variations of one setting each, and prints the mean over the avoided obstacles per variation:

    .venv/bin/python benchmarks/nmpc_approach.py [--participants 3] [--seed 0]
        [--variation NAME=FIELD:VALUE[,FIELD:VALUE]] ...

Without ``--variation`` it runs the shipped settings and the variations of ``VARIATIONS``: the
timing of the dissertation's NMPC source (no delivery-state prediction), the active-safety rate
limit, half the safety margin, a 3 s horizon. The variations are measurements of what each
setting does to the swerve, not candidates: nothing is chosen by them (docs/automation.md,
"The NMPC alone against Automatic Control").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time

VARIATIONS = {
    "shipped": {},
    "no_delay_compensation": {"delay_compensation": False},
    "steer_rate_0.18": {"max_steer_rate": 0.18},
    "safety_margin_1.0": {"safety_margin": 1.0},
    "horizon_3s": {"horizon": 3.0},
}


def _parse(text: str) -> tuple[str, dict]:
    """``NAME=FIELD:VALUE[,FIELD:VALUE]`` -> (NAME, {FIELD: value}); a one-line error otherwise."""
    from sharedsteer.automation.ocp import NMPCSettings

    fields = {f.name for f in dataclasses.fields(NMPCSettings)}
    name, _, spec = text.partition("=")
    out = {}
    for item in spec.split(","):
        key, _, value = item.partition(":")
        if key not in fields:
            raise SystemExit(f"--variation {text!r}: {key!r} is not an NMPCSettings field; one of "
                             f"{', '.join(sorted(fields))}")
        flag = {"true": True, "false": False}.get(value.lower())
        try:
            out[key] = flag if flag is not None else float(value)
        except ValueError:
            raise SystemExit(f"--variation {text!r}: {key} needs a number, true or false, got {value!r}") from None
    if not name or not out:
        raise SystemExit(f"--variation {text!r}: expected NAME=FIELD:VALUE[,FIELD:VALUE]")
    return name, out


def run_variation(overrides: dict, participants: int, seed: int) -> dict:
    import sharedsteer.scenarios.run as scenario_run
    import sharedsteer.studies.trial as trial_module
    from sharedsteer.studies.protocol import expand

    trials = [t for t in expand("ch2", participants=participants, seed=seed) if t.scheme == "automatic"]
    original = scenario_run.scheme_settings
    scenario_run.scheme_settings = lambda scheme, **kw: original(scheme, **{**kw, **overrides})
    trial_module._PLANNERS.clear()  # the trial function reuses a worker's planner: build one with these settings
    approach, rms, hits, avoided, seen = [], [], 0, 0, 0
    start = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as out:
            for trial in trials:
                record = trial_module.run_trial(dataclasses.asdict(trial), out)
                # the patch must have reached the planner the run used (a cached one would not)
                (planner,) = trial_module._PLANNERS.values()
                assert all(getattr(planner.settings, k) == v for k, v in overrides.items()), planner.settings
                for o in record["obstacles"]:
                    if o["fault"] == "automation":
                        continue  # hidden from it: driven through (Table 2.3: 100 %)
                    seen += 1
                    hits += bool(o["hit"])
                    if not o["hit"] and o.get("approach_distance") is not None:
                        avoided += 1
                        approach.append(o["approach_distance"])
                        if o.get("rms_lateral_deviation") is not None:
                            rms.append(o["rms_lateral_deviation"])
    finally:
        scenario_run.scheme_settings = original
        trial_module._PLANNERS.clear()
    return {"overrides": overrides, "trials": len(trials), "perceived_obstacles": seen, "hits": hits,
            "avoided_with_point_a": avoided,
            "approach_distance_mean_m": statistics.fmean(approach) if approach else None,
            "approach_distance_sd_m": statistics.stdev(approach) if len(approach) > 1 else None,
            "rms_lateral_deviation_mean_m": statistics.fmean(rms) if rms else None,
            "wall_s": time.perf_counter() - start}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=3,
                    help="participants of the expanded study; its Automatic trials are run (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="study seed (default 0)")
    ap.add_argument("--variation", action="append", default=[],
                    help="NAME=FIELD:VALUE[,FIELD:VALUE] of NMPCSettings (repeatable; default: VARIATIONS)")
    a = ap.parse_args()
    variations = dict(_parse(v) for v in a.variation) if a.variation else VARIATIONS
    rows = {name: run_variation(o, a.participants, a.seed) for name, o in variations.items()}
    print(json.dumps({"published": {"approach_distance_m": 10.32, "approach_distance_se_m": 1.12,
                                    "rms_lateral_deviation_m": 2.41, "rms_lateral_deviation_se_m": 0.063},
                      "participants": a.participants, "seed": a.seed, "variations": rows}, indent=1))


if __name__ == "__main__":
    main()
