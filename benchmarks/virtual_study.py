"""Speed of virtual runs and studies (DESIGN.md targets), printed as JSON.

* one 90 s Chapter 2 run with the NMPC alone (scheme ``automatic``), one with the NMPC and the
  synthetic driver (Haptic Shared Control, ``hsc``) and one with the driver alone (``manual``):
  wall time, excluding the one-off build and numba/CasADi compilation of a first run, median of
  ``--repeats`` runs scaled to 90 s simulated; targets (``TARGET_WALL_S_PER_90_S``): ``hsc``
  <= 0.5 s (DESIGN.md, Performance targets; issue 15), ``automatic`` <= 1.5 s (the earlier
  target for the NMPC alone, docs/simulation.md), none for ``manual``;
* optionally (``--full``) the whole Chapter 2 (11 participants) and Chapter 3 (64) replications
  on all cores: target <= 60 s each (DESIGN.md; issue 15).

Usage: .venv/bin/python benchmarks/virtual_study.py [--full] [--workers N] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

# wall-time targets (s) per 90 s simulated, per scheme (None: no target), and per replication
TARGET_WALL_S_PER_90_S = {"hsc": 0.5, "automatic": 1.5, "manual": None}
TARGET_STUDY_WALL_S = 60.0


def one_run(scheme: str, seed: int = 3, repeats: int = 5) -> dict:
    """Wall time of one Chapter 2 run, ``repeats`` times (the same run: the results are identical).

    The run ends at the end of the track (85-88 s simulated); ``wall_s_per_90_s`` scales the
    median to the 90 s of the target. The minimum is the cost with the least interference from
    the rest of the machine (on this VM repeats of the same run vary by 10-20 %).
    """
    from sharedsteer.scenarios.run import build_run

    warm = build_run("ch2", scheme=scheme, seed=seed, duration=2.0)
    warm.run()  # compile everything once
    planner = warm.planner  # None without the NMPC
    walls, cpus = [], []
    for _ in range(repeats):
        run = build_run("ch2", scheme=scheme, seed=seed, planner=planner)
        t, c = time.perf_counter(), time.process_time()
        res = run.run()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    median = statistics.median(walls)
    return {"scheme": scheme, "seed": seed, "simulated_s": res.time, "repeats": repeats, "wall_s_min": min(walls),
            "wall_s_median": median, "wall_s_max": max(walls), "wall_s_per_90_s": median * 90.0 / res.time,
            "cpu_s_median": statistics.median(cpus), "real_time_factor": res.time / median,
            "target_wall_s_for_90_s": TARGET_WALL_S_PER_90_S.get(scheme)}


def study(name: str, workers: int | None) -> dict:
    from sharedsteer.studies.runner import run_study

    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        r = run_study(name, d, workers=workers, progress=False)
        wall = time.perf_counter() - t
    return {"study": name, "trials": r.planned, "failed": len(r.failed), "wall_s": wall, "target_wall_s": TARGET_STUDY_WALL_S}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--full", action="store_true", help="also time the full Chapter 2 and 3 replications")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=5, help="runs timed per scheme (default 5)")
    a = ap.parse_args()
    out = {"cpu_count": os.cpu_count(),
           "runs": [one_run(s, repeats=a.repeats) for s in ("automatic", "hsc", "manual")]}
    if a.full:
        out["studies"] = [study("ch2", a.workers), study("ch3", a.workers)]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
