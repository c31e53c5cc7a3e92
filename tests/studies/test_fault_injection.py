"""Fault injection: a study runner killed with SIGKILL at random points, resumed each time, ends
with exactly the results of an uninterrupted run and never loses a completed trial.

The reduced study (:func:`sharedsteer.studies._testing.write_tiny_study`): two participants,
eight trials each, every trial on its own (no sessions), so a completed trial must never run
again. Its trial function writes a real recorder log (``.partial`` stream, then the atomic
Parquet write) over about 0.15 s, and a runner is killed up to 0.3 s after it began its first
or second trial, so kills land inside trials, log writes and catalog commits alike; one runner in
three uses a local pool. The runner is killed at ten random points (issue 18);
``benchmarks/fault_injection.py`` runs the same procedure and prints its report as JSON.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest

from sharedsteer.studies import catalog
from sharedsteer.studies._testing import sigkill_runs, write_tiny_study
from sharedsteer.studies.runner import run_study

RECORDED = "sharedsteer.studies._testing:recorded_trial"
SRC = str(Path(__file__).resolve().parents[2] / "src")
_OUTCOME = ["run_id", "participant", "trial_order", "kind", "scheme", "condition", "repetition", "seed", "status",
            "run_status", "error", "log", "log_rows", "log_size", "log_sha256"]


def _outcome(d: Path):
    trials = catalog.read_table(d, "trials")[_OUTCOME].sort_values("run_id").reset_index(drop=True)
    return trials, catalog.obstacles_frame(d)


@pytest.mark.slow
def test_sigkills_at_random_points_lose_nothing_and_resume_to_the_uninterrupted_results(tmp_path):
    study = write_tiny_study(tmp_path)
    reference = run_study(study, tmp_path / "reference", workers=1, trial_function=RECORDED, progress=False)
    assert len(reference.completed) == 16
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), "MPLBACKEND": "Agg"}
    report = sigkill_runs(study, out, kills=10, seed=18, env=env)
    assert [r["violations"] for r in report] == [[]] * 10, report
    assert sum(r["killed"] for r in report) >= 5, report  # the kills hit running runners
    assert 0 < report[-1]["completed"] <= 16, report  # ... between completed trials
    final = run_study(study, out, workers=2, trial_function=RECORDED, progress=False)
    assert len(final.skipped) == report[-1]["completed"]  # what survived the kills is kept, not rerun
    ref_trials, ref_obstacles = _outcome(tmp_path / "reference")
    trials, obstacles = _outcome(out)
    pd.testing.assert_frame_equal(trials, ref_trials)  # same status, row count and checksum of every log
    pd.testing.assert_frame_equal(obstacles, ref_obstacles)
    assert final.summary == reference.summary
    for run_id in ref_trials["run_id"]:
        assert (out / "logs" / f"{run_id}.parquet").read_bytes() == \
            (tmp_path / "reference" / "logs" / f"{run_id}.parquet").read_bytes()
    assert sorted(p.name for p in (out / "logs").iterdir()) == sorted(f"{r}.parquet" for r in ref_trials["run_id"])
