"""A human session records a run's obstacle rows as a virtual trial does (one home, issue 17).

The session's real-time run is replaced by the same trial driven virtually by the synthetic
participant :func:`~sharedsteer.studies.trial.run_trial` would draw, so the session's log is the
virtual trial's log; the rows the session writes into its catalog must then be the trial's rows,
column for column and value for value (the acting K_A, the obstacle's kind, ``world_hit`` and
the clearance included).
"""

from __future__ import annotations

import re
from importlib.resources import files

import numpy as np

from sharedsteer.driver.synthetic import DriverParams, draw_participant
from sharedsteer.hil import session as session_module
from sharedsteer.hil.runtime import RealtimeResult
from sharedsteer.hil.session import run_session
from sharedsteer.scenarios.run import build_run
from sharedsteer.studies import catalog
from sharedsteer.studies.protocol import expand, load_study
from sharedsteer.studies.trial import run_trial


def _small_ch3_study(path):
    """The Chapter 3 study with one shared group and one formal one-obstacle trial plus the fault trial."""
    text = (files("sharedsteer.data.studies") / "ch3.toml").read_text(encoding="utf-8")
    text = text.replace("participants = 64", "participants = 1")
    text = text.replace("obstacles_per_trial = [0, 0, 0, 1, 1, 1, 1, 2, 2]", "obstacles_per_trial = [1]")
    text = text.replace('schemes = ["coupled_low", "coupled_high", "decoupled"]', 'schemes = ["coupled_low"]')
    text, n = re.subn(r"\[\[conditions\]\].*?(?=\[training\])", '[[conditions]]\nscheme = "coupled_low"\n\n',
                      text, flags=re.S)
    assert n == 1
    path.write_text(text, encoding="utf-8")
    return path


class _VirtualRealtimeRun:
    """Stands in for :class:`~sharedsteer.hil.runtime.RealtimeRun`: the trial run virtually, with the
    synthetic participant and the build :func:`run_trial` uses for it."""

    def __init__(self, trial, scenario, *, scheme, out, seed):
        params = draw_participant(np.random.default_rng(int(trial["participant_seed"])), DriverParams())
        self.run = build_run(scenario, scheme=scheme, seed=seed, out=out, driver_params=params)
        self.components = self.run.components

    def execute(self) -> RealtimeResult:
        r = self.run.run()
        return RealtimeResult(status=r.status, message=r.message, time=r.time, wall_time=r.wall_time,
                              safe_reason="", run=r)

    def close(self) -> None:
        pass


def test_a_session_records_the_rows_a_virtual_trial_records(tmp_path, monkeypatch):
    study = _small_ch3_study(tmp_path / "small.toml")
    plan = {t.run_id: t.to_dict() for t in expand(load_study(study), 1, 0, include_training=False)}
    assert sorted(t["automation_behavior"] for t in plan.values()) == ["adversarial", "intended"]

    def fake_build(scenario, *, scheme, wheel, out, seed, trial_metadata, **_):
        return _VirtualRealtimeRun(plan[trial_metadata["run_id"]], scenario, scheme=scheme, out=out, seed=seed)

    recorded: dict = {}
    record = catalog.record_completed

    def spy(conn, trial, result, **kw):
        recorded[trial["run_id"]] = result["obstacles"]
        return record(conn, trial, result, **kw)

    monkeypatch.setattr(session_module, "build_realtime_run", fake_build)
    monkeypatch.setattr(catalog, "record_completed", spy)
    done = run_session(study, tmp_path / "session", wheel=object(), participant="P01", participants=1,
                       include_training=False, break_seconds=0.0, log=lambda line: None)
    assert sorted(done.completed) == sorted(plan)

    for run_id, trial in plan.items():
        virtual = run_trial(trial, str(tmp_path / "virtual"))["obstacles"]
        assert virtual, f"{run_id} has no obstacle: nothing compared"
        assert [list(r) for r in recorded[run_id]] == [list(r) for r in virtual]  # the same columns, in order
        assert recorded[run_id] == virtual
    # the intended evasion's driver metrics are those of the acting K_A, in both
    intended = next(recorded[k] for k, t in plan.items() if t["automation_behavior"] == "intended")
    assert intended[0]["driver_lag"] is not None and intended[0]["obstacle_kind"]
    # and the catalog holds what the session computed (the metrics columns and the extras)
    frame = catalog.obstacles_frame(tmp_path / "session")
    assert len(frame) == sum(len(v) for v in recorded.values())
