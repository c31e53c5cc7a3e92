"""The study runner: the same results on every executor, resume, failed runs, interruption,
and the exact Table 2.2/2.3 denominators end to end (with the fake trial functions of
``sharedsteer.studies._testing``, importable by spawned and Dask workers)."""

from __future__ import annotations

import json
import signal
import sqlite3

import pandas as pd
import pytest

from sharedsteer.errors import InputError
from sharedsteer.studies._testing import read_calls
from sharedsteer.studies.catalog import obstacles_frame, read_table, status_counts
from sharedsteer.studies.protocol import expand
from sharedsteer.studies.runner import run_study

FAKE = "sharedsteer.studies._testing:fake_trial"
FAILING = "sharedsteer.studies._testing:failing_trial"
STATEFUL = "sharedsteer.studies._testing:stateful_trial"

# columns that describe the outcome, not when or how fast it was computed
_RUN_COLUMNS = ["run_id", "participant", "trial_order", "kind", "scheme", "automation_behavior", "condition",
                "repetition", "seed", "status", "run_status", "error", "log"]


def _outcome(study_dir):
    runs = pd.read_csv(study_dir / "runs.csv")[_RUN_COLUMNS]
    obstacles = pd.read_csv(study_dir / "obstacles.csv")
    summary = json.loads((study_dir / "summary.json").read_text())
    return runs, obstacles, summary


@pytest.fixture(scope="module")
def serial_ch3(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    res = run_study("ch3", out, participants=4, seed=11, workers=1, trial_function=FAKE, progress=False)
    return out, res


def test_pool_and_dask_give_the_serial_results(serial_ch3, tmp_path):
    distributed = pytest.importorskip("distributed")
    out, serial = serial_ch3
    pool = run_study("ch3", tmp_path / "pool", participants=4, seed=11, workers=2, trial_function=FAKE,
                     progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        dask = run_study("ch3", tmp_path / "dask", participants=4, seed=11, scheduler=cluster.scheduler_address,
                         trial_function=FAKE, progress=False)
    runs, obstacles, summary = _outcome(out)
    assert len(runs) == 4 * 9 + 3 and len(obstacles) > 0
    for res, d in ((pool, tmp_path / "pool"), (dask, tmp_path / "dask")):
        r, o, s = _outcome(d)
        pd.testing.assert_frame_equal(r, runs)
        pd.testing.assert_frame_equal(o, obstacles)
        assert s == summary
        assert [x["run_id"] for x in res.results] == [x["run_id"] for x in serial.results]
        assert [x["obstacles"] for x in res.results] == [x["obstacles"] for x in serial.results]
    assert [x["run_id"] for x in serial.results] == sorted(x["run_id"] for x in serial.results)


def test_another_seed_gives_other_results(serial_ch3, tmp_path):
    out, serial = serial_ch3
    other = run_study("ch3", tmp_path, participants=4, seed=12, workers=1, trial_function=FAKE, progress=False)
    assert [x["obstacles"] for x in other.results] != [x["obstacles"] for x in serial.results]


def test_rerun_skips_completed_runs_and_reruns_a_run_whose_log_is_gone(tmp_path):
    opts = dict(participants=2, trial_function=FAKE, progress=False, sessions=False)
    first = run_study("ch2", tmp_path, workers=1, **opts)
    calls = read_calls(tmp_path)
    assert len(calls) == first.planned == 27 and len(set(calls)) == 27
    again = run_study("ch2", tmp_path, workers=1, **opts)
    assert read_calls(tmp_path) == calls  # nothing ran
    assert len(again.skipped) == 27 and again.completed == ()
    assert again.summary == first.summary
    (tmp_path / "logs" / "P02-T05.parquet").unlink()
    third = run_study("ch2", tmp_path, workers=2, **opts)
    assert read_calls(tmp_path)[len(calls):] == ["P02-T05"]
    assert third.completed == ("P02-T05",)
    assert third.summary == first.summary  # the rerun reproduces the lost run exactly


def _session_calls(study_dir):
    """``{participant: [(trial, state count), ...]}`` in call order."""
    out = {}
    for call in read_calls(study_dir):
        run_id, seen = call.split(":")
        out.setdefault(run_id[:3], []).append((run_id, int(seen)))
    return out


def test_sessions_carry_the_participant_state_in_order_on_every_executor(tmp_path):
    opts = dict(participants=2, trial_function=STATEFUL, progress=False)
    serial = run_study("ch2", tmp_path / "serial", workers=1, **opts)
    pool = run_study("ch2", tmp_path / "pool", workers=2, **opts)
    for d in ("serial", "pool"):
        calls = _session_calls(tmp_path / d)
        for pid in ("P01", "P02"):
            assert calls[pid] == [(f"{pid}-T{i:02d}", i - 1) for i in range(1, 13)]
        # no participant, no state; separate units, so in any order on a pool
        assert sorted(calls["AUT"]) == [(f"AUTO-T0{i}", 0) for i in (1, 2, 3)]
    assert [r["obstacles"] for r in pool.results] == [r["obstacles"] for r in serial.results]
    stateless = run_study("ch2", tmp_path / "stateless", workers=1, sessions=False, **opts)
    assert [r["obstacles"] for r in stateless.results] != [r["obstacles"] for r in serial.results]


def test_a_session_reruns_whole_when_one_of_its_trials_is_missing(tmp_path):
    opts = dict(participants=2, workers=1, trial_function=STATEFUL, progress=False)
    first = run_study("ch2", tmp_path, **opts)
    n = len(read_calls(tmp_path))
    (tmp_path / "logs" / "P02-T05.parquet").unlink()
    again = run_study("ch2", tmp_path, **opts)
    rerun = [c.split(":") for c in read_calls(tmp_path)[n:]]
    assert rerun == [[f"P02-T{i:02d}", str(i - 1)] for i in range(1, 13)]
    assert len(again.skipped) == 15 and len(again.completed) == 12
    assert again.summary == first.summary


def test_a_failed_trial_ends_its_session_and_the_others_continue(tmp_path):
    res = run_study("ch2", tmp_path, participants=2, workers=2, trial_function=FAILING, progress=False)
    trials = read_table(tmp_path, "trials").set_index("run_id")
    assert trials.loc["P01-T02", "error"] == "RuntimeError: simulated crash in P01-T02"
    assert trials.loc["P01-T03", "error"] == "not run: P01-T02 of the same session failed"
    assert set(res.completed) == {"P01-T01", "P02-T01", "AUTO-T01", "AUTO-T03"}
    assert "P01-T03" not in read_calls(tmp_path)


def test_a_failing_run_is_recorded_and_the_study_continues(tmp_path):
    res = run_study("ch2", tmp_path, participants=2, workers=2, trial_function=FAILING, progress=False,
                    sessions=False)
    assert res.failed == ("AUTO-T02", "P01-T02", "P02-T02")
    assert len(res.completed) == 24
    trials = read_table(tmp_path, "trials").set_index("run_id")
    row = trials.loc["P01-T02"]
    assert row["status"] == "failed"
    assert row["error"] == "RuntimeError: simulated crash in P01-T02"  # one line
    assert "Traceback" in row["traceback"] and "second line of the message" in row["traceback"]
    assert status_counts(tmp_path) == {"pending": 0, "running": 0, "completed": 24, "failed": 3}
    obstacles = obstacles_frame(tmp_path)
    assert "P01-T02" not in set(obstacles["run_id"])
    # keys beyond the contract are kept as JSON
    assert all(0.0 <= json.loads(e)["min_clearance"] <= 3.0 for e in obstacles["extra"])
    # a rerun retries exactly the failed runs
    before = len(read_calls(tmp_path))
    fixed = run_study("ch2", tmp_path, participants=2, workers=1, trial_function=FAKE, progress=False,
                      sessions=False)
    assert sorted(read_calls(tmp_path)[before:]) == ["AUTO-T02", "P01-T02", "P02-T02"]
    assert fixed.completed == ("AUTO-T02", "P01-T02", "P02-T02") and fixed.failed == ()
    assert pd.isna(read_table(tmp_path, "trials").set_index("run_id").loc["P01-T02", "error"])


def test_a_result_that_breaks_the_contract_is_a_failed_run(tmp_path):
    res = run_study("ch2", tmp_path, participants=1, workers=1, progress=False, sessions=False,
                    trial_function="sharedsteer.studies._testing:bad_result_trial")
    assert res.failed == ("AUTO-T01", "P01-T01") and len(res.completed) == 13
    error = read_table(tmp_path, "trials").set_index("run_id").loc["P01-T01", "error"]
    assert error.startswith("invalid trial result:") and "does not exist" in error


def test_ctrl_c_leaves_the_catalog_consistent_and_resumable(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run_study("ch3", tmp_path, participants=2, workers=1, progress=False,
                  trial_function="sharedsteer.studies._testing:interrupting_trial")
    planned = len(expand("ch3", participants=2))
    counts = status_counts(tmp_path)
    # sorted by run id, P01-T03 and P01-T04 ran before the interrupt at P01-T05
    assert counts == {"pending": planned - 2, "running": 0, "completed": 2, "failed": 0}
    with sqlite3.connect(tmp_path / "study.sqlite") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        assert conn.execute("PRAGMA journal_mode").fetchone() == ("wal",)
    # P01's session was cut: it reruns from its start, so nothing is skipped
    res = run_study("ch3", tmp_path, participants=2, workers=1, trial_function=FAKE, progress=False)
    assert res.skipped == () and len(res.completed) == planned
    assert status_counts(tmp_path)["completed"] == planned


def test_sigterm_unwinds_like_ctrl_c_and_restores_the_handler(tmp_path):
    received = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: received.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt):
            run_study("ch3", tmp_path, participants=2, workers=1, progress=False, sessions=False,
                      trial_function="sharedsteer.studies._testing:terminating_trial")
        assert received == []  # the runner's handler, not the fallback, took the signal
        counts = status_counts(tmp_path)
        assert counts["running"] == 0 and counts["completed"] == 2
        assert signal.getsignal(signal.SIGTERM) is not None and signal.getsignal(signal.SIGTERM).__name__ == "<lambda>"
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_directory_holds_one_study(tmp_path):
    run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
    with pytest.raises(InputError, match="different study .*seed is 0, this run has 5"):
        run_study("ch2", tmp_path, participants=1, seed=5, workers=1, trial_function=FAKE, progress=False)
    with pytest.raises(InputError, match="different study"):
        run_study("ch3", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)


def test_a_directory_is_never_resumed_by_other_model_code(tmp_path, monkeypatch):
    import sharedsteer.studies.runner as runner

    first = run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
    # the same code resumes: every trial skipped
    again = run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)
    assert len(again.skipped) == len(first.completed) and again.completed == ()
    # other code (another version, a changed default) must not add its trials to these
    monkeypatch.setattr(runner, "model_fingerprint", lambda trial_function: "9.9.9+0123456789abcdef")
    with pytest.raises(InputError, match=r"other sharedsteer code or data \(model 0\.1.*this code is "
                                         r"9\.9\.9\+0123456789abcdef\).*another --out"):
        run_study("ch2", tmp_path, participants=1, workers=1, trial_function=FAKE, progress=False)


def test_tree_digest_follows_code_and_data_not_caches(tmp_path):
    from sharedsteer.studies.runner import tree_digest

    (tmp_path / "pkg" / "data").mkdir(parents=True)
    (tmp_path / "pkg" / "m.py").write_text("K_NEAR = 10.0\n")
    (tmp_path / "pkg" / "data" / "ch2.toml").write_text("speed = 10.0\n")
    base = tree_digest(tmp_path / "pkg")
    (tmp_path / "pkg" / "__pycache__").mkdir()
    (tmp_path / "pkg" / "__pycache__" / "m.cpython-311.pyc").write_bytes(b"\x00" * 16)
    (tmp_path / "pkg" / ".hidden.py").write_text("x = 1\n")
    assert tree_digest(tmp_path / "pkg") == base  # caches and hidden files do not count
    (tmp_path / "pkg" / "data" / "ch2.toml").write_text("speed = 12.0\n")
    assert tree_digest(tmp_path / "pkg") != base  # a data file does
    (tmp_path / "pkg" / "data" / "ch2.toml").write_text("speed = 10.0\n")
    assert tree_digest(tmp_path / "pkg") == base
    (tmp_path / "pkg" / "m.py").rename(tmp_path / "pkg" / "n.py")
    assert tree_digest(tmp_path / "pkg") != base  # so does a file's name


@pytest.mark.parametrize("kwargs, message", [
    ({"workers": 0}, "workers must be an integer >= 1"),
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "either workers"),
    ({"trial_function": "no_colon"}, "package.module:function"),
    ({"trial_function": "sharedsteer.nowhere:f"}, "cannot import"),
    ({"trial_function": "sharedsteer.studies._testing:absent"}, "has no function 'absent'"),
    ({"seed": -1}, "seed must be a non-negative integer"),
])
def test_bad_runner_options_are_input_errors(tmp_path, kwargs, message):
    with pytest.raises(InputError, match=message):
        run_study("ch2", tmp_path / "x", participants=1, progress=False, **{"trial_function": FAKE, **kwargs})
    assert not (tmp_path / "x" / "study.sqlite").exists()


def test_the_whole_ch2_design_reproduces_the_denominators_of_tables_2_2_and_2_3(tmp_path):
    res = run_study("ch2", tmp_path, workers=1, trial_function=FAKE, progress=False)
    cells = {(c["scheme"], c["fault"]): c["obstacles"] for c in res.summary["conditions"]}
    for scheme in ("active_safety", "hsc", "autopilot"):
        assert (cells[(scheme, "none")], cells[(scheme, "human")], cells[(scheme, "automation")]) == (198, 66, 66)
    assert cells[("manual", "none")] == 264 and cells[("manual", "human")] == 66
    assert ("manual", "automation") not in cells
    assert cells[("automatic", "none")] == 24 and cells[("automatic", "automation")] == 6
    assert ("automatic", "human") not in cells
    assert sum(v for (s, _), v in cells.items() if s in ("active_safety", "hsc", "autopilot")) == 990
    conditions = read_table(tmp_path, "conditions").set_index("id")["planned_trials"].to_dict()
    assert conditions == {"manual": 33, "active_safety": 33, "hsc": 33, "autopilot": 33, "automatic": 3}


def test_training_trials_run_on_request_and_stay_out_of_the_summary(tmp_path):
    plain = run_study("ch3", tmp_path / "a", participants=4, workers=1, trial_function=FAKE, progress=False)
    trained = run_study("ch3", tmp_path / "b", participants=4, workers=1, trial_function=FAKE, progress=False,
                        include_training=True)
    assert trained.planned == plain.planned + 8
    assert trained.summary["conditions"] == plain.summary["conditions"]  # same seeds, training not counted
    conditions = read_table(tmp_path / "b", "conditions").set_index("id")
    training = conditions[conditions["kind"] == "training"]
    assert training["planned_trials"].sum() == 8 and all(i.endswith("/training") for i in training.index)


def test_the_whole_ch3_design_gives_the_evasion_counts_of_3_2_6(tmp_path):
    res = run_study("ch3", tmp_path, workers=1, trial_function=FAKE, progress=False)
    cells = {(c["scheme"], c["automation_behavior"]): c["obstacles"] for c in res.summary["conditions"]}
    assert cells == {("manual", "manual"): 128,
                     **{(s, b): n for s in ("coupled_low", "coupled_high", "decoupled")
                        for b, n in (("intended", 128), ("idle", 8), ("adversarial", 8))}}
    participants = read_table(tmp_path, "participants")
    assert participants["group_name"].value_counts().to_dict() == {g: 16 for g in
                                                                   ("coupled_low", "coupled_high", "decoupled", "manual")}
    # the protocol's draw (the fault) and the participant's own (from the trial) side by side
    params = {r.id: json.loads(r.parameters) for r in participants.itertuples()}
    assert sum(p.get("automation_fault") == "idle" for p in params.values()) == 24
    assert all(0.8 <= p["reaction_time"] <= 1.4 for p in params.values())
    survey = read_table(tmp_path, "survey")
    assert len(survey) == 48 * 4 and survey["rating"].between(1, 5).all()
