"""Parameter sweeps: the trial grid, common random numbers, the sweep.csv arithmetic, resume."""

from __future__ import annotations

import pandas as pd
import pytest

from sharedsteer.errors import InputError
from sharedsteer.studies._testing import read_calls
from sharedsteer.studies.sweep import parse_values, run_sweep, sweep_rows, sweep_trials

FAKE = "sharedsteer.studies._testing:fake_trial"


def test_grid_of_trials_with_overrides_and_common_random_numbers():
    trials = sweep_trials("automation_stiffness", (0.0, 6.0, "decoupled"), ("intended", "idle"), 3, seed=4)
    assert len(trials) == 3 * 2 * 3
    assert len({t.run_id for t in trials}) == len(trials)
    coupled = [t for t in trials if t.run_id.startswith("6-")]
    assert all(t.scheme == "coupled_low" and t.parameter_overrides == {"automation_stiffness": 6.0} for t in coupled)
    dec = [t for t in trials if t.run_id.startswith("decoupled-")]
    assert all(t.scheme == "decoupled" and t.parameter_overrides == {} for t in dec)
    # the same participant and behavior meets the same road, obstacle and seed at every value
    for t in trials:
        twin = next(u for u in trials if u.run_id == "decoupled-" + t.run_id.split("-", 1)[1])
        assert (t.seed, t.scenario_overrides, t.participant_seed) == (twin.seed, twin.scenario_overrides,
                                                                      twin.participant_seed)
    idle = [t for t in trials if t.automation_behavior == "idle"]
    assert all(t.kind == "fault" and t.scenario_overrides["obstacle_trigger"]["time_to_collision"] == 1.5
               for t in idle)


def test_the_coupled_scheme_of_numeric_values_can_be_chosen():
    trials = sweep_trials("automation_stiffness", (6.0, "decoupled"), ("idle",), 1, coupled_scheme="coupled_low")
    assert [t.scheme for t in trials] == ["coupled_low", "decoupled"]
    assert trials[0].parameter_overrides == {"automation_stiffness": 6.0}
    with pytest.raises(InputError, match="unknown coupled scheme 'decoupled'"):
        sweep_trials("automation_stiffness", (6.0,), ("idle",), 1, coupled_scheme="decoupled")


def test_sweep_rows_count_hits_per_value_and_behavior():
    trials = sweep_trials("automation_stiffness", (2.0, "decoupled"), ("intended",), 2)
    ids = [t.run_id for t in trials]
    obstacles = pd.DataFrame({"run_id": [ids[0], ids[1], ids[2], ids[3]], "hit": [1, 0, 1, 1]})
    rows = sweep_rows(obstacles, trials, (2.0, "decoupled"), ("intended",))
    by = {r["value"]: r for r in rows}
    expected = {}
    for t, h in zip(trials, [1, 0, 1, 1]):
        key = "decoupled" if t.scheme == "decoupled" else "2"
        n, k = expected.get(key, (0, 0))
        expected[key] = (n + 1, k + h)
    for key, (n, k) in expected.items():
        assert (by[key]["obstacles"], by[key]["hits"]) == (n, k)
        assert by[key]["hit_rate"] == pytest.approx(k / n)
    empty = sweep_rows(obstacles.iloc[:0], trials, (2.0,), ("intended",))
    assert empty == [{"value": "2", "behavior": "intended", "obstacles": 0, "hits": 0, "hit_rate": None}]


def test_run_sweep_writes_the_table_and_figure_and_resumes(tmp_path):
    res = run_sweep("automation_stiffness", "0,6,18.46,decoupled", "intended,idle,adversarial", 2, tmp_path,
                    workers=2, trial_function=FAKE, progress=False)
    table = pd.read_csv(tmp_path / "sweep.csv", dtype={"value": str})
    assert list(table.columns) == ["value", "behavior", "obstacles", "hits", "hit_rate"]
    assert list(table["value"]) == [v for v in ("0", "6", "18.46", "decoupled") for _ in range(3)]
    obstacles = pd.read_csv(tmp_path / "obstacles.csv")
    assert table["obstacles"].sum() == len(obstacles) == 4 * 3 * 2
    assert table["hits"].sum() == obstacles["hit"].sum()
    assert (table["hit_rate"] == table["hits"] / table["obstacles"]).all()
    assert (tmp_path / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    calls = len(read_calls(tmp_path))
    again = run_sweep("automation_stiffness", "0,6,18.46,decoupled", "intended,idle,adversarial", 2, tmp_path,
                      workers=1, trial_function=FAKE, progress=False)
    assert len(read_calls(tmp_path)) == calls and again.rows == res.rows
    with pytest.raises(InputError, match="different study"):
        run_sweep("automation_stiffness", "0,6", "idle", 2, tmp_path, workers=1, trial_function=FAKE, progress=False)


@pytest.mark.parametrize("text, message", [
    ("0,x", "neither a number nor 'decoupled'"),
    ("0,-1", ">= 0"),
    ("2,2", "twice"),
    ("", "neither a number"),
])
def test_bad_values_are_named(text, message):
    with pytest.raises(InputError, match=message):
        parse_values(text)


def test_bad_behaviors_and_counts_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="unknown behavior 'sleepy'"):
        run_sweep("automation_stiffness", "0", "sleepy", 1, tmp_path, trial_function=FAKE)
    with pytest.raises(InputError, match="participants must be an integer >= 1"):
        run_sweep("automation_stiffness", "0", "idle", 0, tmp_path, trial_function=FAKE)


def test_the_old_parameter_name_automation_impedance_sweeps_the_same(tmp_path):
    from sharedsteer.studies.trial import _build_overrides

    new = run_sweep("automation_stiffness", "0,6", "idle", 1, tmp_path / "new", workers=1, trial_function=FAKE,
                    progress=False)
    with pytest.warns(FutureWarning, match="now called automation_stiffness"):
        old = run_sweep("automation_impedance", "0,6", "idle", 1, tmp_path / "old", workers=1, trial_function=FAKE,
                        progress=False)
    assert old.rows == new.rows
    # a trial record of 0.1 names the override the old way; it still assembles the same run
    assert _build_overrides({"automation_impedance": 6}) == _build_overrides({"automation_stiffness": 6}) \
        == {"automation_stiffness": 6.0}
