"""Calibrate the synthetic driver's free parameters on the manual conditions only (docs/driver.md).

The targets are the published values marked ``role = "calibrated"`` in
``sharedsteer/data/published/ch2.toml`` and ``ch3.toml``: Chapter 2 Manual Control (hit rates,
RMS lateral deviation 2.63 m of Table 2.4, approach distance 11.38 m of Table 2.5) and Chapter 3
Manual Driving (hits 76/128, peak excursion, peak steering angle, peak driver setpoint and torque,
driver lag of 3.3). They are read from those files, not written here, and the virtual values are
computed by ``study validate``'s own estimator (``studies.validate.virtual_estimate``) on the
obstacle rows of the manual trials of the study protocols. No shared-control condition is run.

Every point of a grid over any ``DriverParams`` field (``--grid NAME=v1,v2``; ``two_point.NAME``
for the two-point law) is scored by the sum over targets of squared errors: relative for
continuous metrics, in units of 25 percentage points for hit rates (so that a 25-point miss of a
rate weighs like a 25 % miss of a magnitude, the acceptance tolerance of the fidelity issue).
The participants of each point are drawn around it with the protocol's seeds, so grid points
differ only in the population parameters; ``--seeds 0,1,2`` pools the participants of several
study seeds (a fit to one seed's few participants is a fit to their noise). Prints JSON (targets,
grid with per-target values, best); progress on stderr.

    .venv/bin/python benchmarks/calibrate_driver.py --chapters 3 --participants 4 --seeds 0,1,2 \\
        --grid perception_latency=0.8,0.9,1.0 --workers 2

With no ``--grid`` it evaluates the shipped defaults on the targets (the present calibration).

``--hidden-while-entering`` calibrates under the other reading of the Chapter 3 obstacles: seen
by the drivers only once they stop, at 1 s time to collision (3.2.6, "The obstacles were not
visible to the drivers until one second time-to-collision"), instead of while they move in
(3.2.2, the issue's reading and the shipped protocol's, ``visible_while_entering = true``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import pandas as pd

from sharedsteer.driver.synthetic import DriverParams
from sharedsteer.driver.two_point import TwoPointParams
from sharedsteer.studies.protocol import expand
from sharedsteer.studies.published import load_published
from sharedsteer.studies.trial import run_trial
from sharedsteer.studies.validate import virtual_estimate

RATE_SCALE = 25.0  # percentage points that weigh like a 25 % relative error


def targets(chapters) -> list:
    """The calibrated published values of ``chapters`` (Manual conditions only)."""
    out = []
    for ch in chapters:
        out += [v for v in load_published(ch).values if v.role == "calibrated"]
    return out


def population(point: dict) -> DriverParams:
    """DriverParams with the grid point's fields (``two_point.NAME`` for the two-point law)."""
    tp = {k.split(".", 1)[1]: v for k, v in point.items() if k.startswith("two_point.")}
    rest = {k: v for k, v in point.items() if not k.startswith("two_point.")}
    base = DriverParams()
    return dataclasses.replace(base, two_point=dataclasses.replace(base.two_point, **tp), **rest)


def manual_rows(chapter: int, participants: int, seeds, base: DriverParams,
                hidden_while_entering: bool = False) -> pd.DataFrame:
    """Obstacle rows of the Manual trials of ``participants`` participants of the chapter's study,
    for each study seed (the participants of different seeds are different people); with
    ``hidden_while_entering`` the Chapter 3 obstacles are seen only once they stop."""
    rows = []
    for seed in seeds:
        with tempfile.TemporaryDirectory() as out:
            states = {}
            for t in expand(f"ch{chapter}", participants=participants, seed=seed):
                if t.scheme != "manual":
                    continue
                trial = dataclasses.asdict(t)
                if hidden_while_entering and chapter == 3:
                    overrides = dict(trial["scenario_overrides"] or {})
                    overrides["obstacles"] = [{**o, "visible_while_entering": False} for o in overrides["obstacles"]]
                    trial["scenario_overrides"] = overrides
                res = run_trial(trial, out, driver_state=states.get(t.participant),
                                driver_base=base)
                states[t.participant] = res["driver_state"]
                for r in res["obstacles"]:
                    rows.append({**r, "participant": f"s{seed}-{t.participant}", "scheme": t.scheme})
    frame = pd.DataFrame(rows)
    if chapter == 3 and "automation_behavior" not in frame:
        frame["automation_behavior"] = "manual"
    return frame


def evaluate(args) -> dict:
    point, chapters, participants, seeds, hidden_while_entering = args
    base = population(point)
    frames = {ch: manual_rows(ch, participants[ch], seeds, base, hidden_while_entering) for ch in chapters}
    per_target, error = [], 0.0
    for v in targets(chapters):
        # a target's chapter is the factor of its condition (fault: 2, automation_behavior: 3)
        chapter = 2 if v.condition.factor == "fault" else 3
        est = virtual_estimate(frames[chapter], v.metric, v.condition)
        if est.mean is None:
            term = None
        elif v.metric == "hit_rate":
            term = ((est.mean - v.value) / RATE_SCALE) ** 2
        else:
            term = ((est.mean - v.value) / v.value) ** 2
        error += 1.0 if term is None else term  # a metric the model cannot produce counts as a full miss
        per_target.append({"metric": v.metric, "condition": v.condition.label(), "published": v.value,
                           "virtual": est.mean, "low": est.low, "high": est.high, "unit": v.unit,
                           "error_term": term})
    return {"point": point, "error": error, "targets": per_target,
            "obstacles": {ch: len(f) for ch, f in frames.items()}}


def _grid(specs) -> list[dict]:
    axes = []
    for spec in specs:
        name, _, values = spec.partition("=")
        if not values:
            raise SystemExit(f"--grid {spec!r}: expected NAME=v1,v2,...")
        field_names = {f.name for f in dataclasses.fields(DriverParams)}
        tp_names = {f"two_point.{f.name}" for f in dataclasses.fields(TwoPointParams)}
        if name not in field_names | tp_names:
            raise SystemExit(f"--grid {name!r}: not a DriverParams field; one of "
                             f"{', '.join(sorted(field_names | tp_names))}")
        axes.append([(name, float(x)) for x in values.split(",")])
    return [dict(c) for c in itertools.product(*axes)] if axes else [{}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chapters", default="2,3", help="2, 3 or 2,3 (default)")
    ap.add_argument("--grid", action="append", default=[], help="NAME=v1,v2,... (repeatable)")
    ap.add_argument("--participants", type=int, default=2, help="Manual participants per chapter (default 2)")
    ap.add_argument("--seeds", default="0", help="study seeds whose participants are pooled, e.g. 0,1,2 (default 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--hidden-while-entering", action="store_true",
                    help="Chapter 3 obstacles seen only once they stop (3.2.6), not while they move in")
    a = ap.parse_args()
    chapters = [int(c) for c in a.chapters.split(",")]
    # the protocols expand whole studies: Chapter 2 is within-subject (every participant drives
    # Manual Control), Chapter 3 between-subject (a quarter of them drive Manual)
    participants = {2: a.participants, 3: 4 * a.participants}
    seeds = [int(x) for x in a.seeds.split(",")]
    grid = [(p, chapters, participants, seeds, a.hidden_while_entering) for p in _grid(a.grid)]
    start, results = time.perf_counter(), []
    with ProcessPoolExecutor(a.workers) as pool:
        futures = [pool.submit(evaluate, g) for g in grid]
        for i, f in enumerate(as_completed(futures), 1):
            results.append(f.result())
            print(f"[{i}/{len(grid)}] {results[-1]['point']} error {results[-1]['error']:.3f} "
                  f"({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)
    results.sort(key=lambda r: r["error"] if math.isfinite(r["error"]) else math.inf)
    print(json.dumps({"chapters": chapters, "participants": {2: a.participants, 3: a.participants},
                      "seeds": seeds, "hidden_while_entering": a.hidden_while_entering, "grid": results,
                      "best": results[0]}, indent=1))


if __name__ == "__main__":
    main()
