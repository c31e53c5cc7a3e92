"""Fault injection with ten kills: a study runner killed with SIGKILL at ten random points of the
reduced study, resumed each time, must end with the results of an uninterrupted run.

The same procedure as ``tests/studies/test_fault_injection.py`` (which kills four times, to keep
``make test`` short): :func:`sharedsteer.studies._testing.sigkill_runs` on the study of
:func:`~sharedsteer.studies._testing.write_tiny_study` (16 trials, every trial on its own, a real
recorder log each, one runner in three with a local pool), then a final resume compared with an
uninterrupted run: catalog (status, row count and checksum of every log), obstacle metrics,
summary and the log files byte for byte. Prints JSON; exits 1 when anything differs.

Usage::

    PYTHONPATH=src .venv/bin/python benchmarks/fault_injection.py [--kills 10] [--seed 18] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from sharedsteer.studies import catalog
from sharedsteer.studies._testing import sigkill_runs, write_tiny_study
from sharedsteer.studies.runner import run_study

RECORDED = "sharedsteer.studies._testing:recorded_trial"
_OUTCOME = ["run_id", "status", "run_status", "error", "log", "log_rows", "log_size", "log_sha256"]


def _outcome(d: Path):
    trials = catalog.read_table(d, "trials")[_OUTCOME].sort_values("run_id").reset_index(drop=True)
    return trials, catalog.obstacles_frame(d)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--out", default=None, help="working directory (default: a temporary one)")
    args = ap.parse_args()
    work = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="sharedsteer-faults-"))
    study = write_tiny_study(work)
    t0 = time.perf_counter()
    reference = run_study(study, work / "reference", workers=1, trial_function=RECORDED, progress=False)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    report = sigkill_runs(study, work / "killed", kills=args.kills, seed=args.seed, env=env)
    final = run_study(study, work / "killed", workers=2, trial_function=RECORDED, progress=False)
    same_catalog = all(a.equals(b) for a, b in zip(_outcome(work / "killed"), _outcome(work / "reference")))
    same_logs = all((work / "killed" / "logs" / f"{r}.parquet").read_bytes()
                    == (work / "reference" / "logs" / f"{r}.parquet").read_bytes() for r in reference.completed)
    ok = (same_catalog and same_logs and final.summary == reference.summary
          and not any(r["violations"] for r in report) and len(final.skipped) == report[-1]["completed"])
    print(json.dumps({"kills": args.kills, "kills_that_hit_a_running_runner": sum(r["killed"] for r in report),
                      "completed_after_each_kill": [r["completed"] for r in report],
                      "violations": [v for r in report for v in r["violations"]],
                      "resumed_equals_uninterrupted": {"catalog": same_catalog, "logs": same_logs,
                                                       "summary": final.summary == reference.summary},
                      "trials": len(reference.completed), "wall_s": round(time.perf_counter() - t0, 1),
                      "ok": ok, "points": report}, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
