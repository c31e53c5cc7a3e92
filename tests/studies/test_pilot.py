"""The Chapter 3 pilot run that makes the automation's reference path (spec 3.2.3)."""

import dataclasses
import importlib.metadata
import json
from pathlib import Path

import numpy as np
import pytest

from sharedsteer.automation.pure_pursuit import EvasionPath
from sharedsteer.errors import InputError
from sharedsteer.scenarios.obstacle_kinds import OBSTACLE_KINDS
from sharedsteer.scenarios.scenario import ObstacleSpec
from sharedsteer.sim.log import read_log
from sharedsteer.studies.pilot import PilotDesign, average_paths, pilot_trials, run_pilot, stop_station
from sharedsteer.studies.protocol import load_study, placed_overrides
from sharedsteer.scenarios.scenario import load_scenario


def test_average_leaves_out_hits_and_ends_back_at_the_lane_centre():
    d = np.arange(6.0)
    a = np.array([0.0, 1.0, 3.0, 1.0, -0.5, -0.2])
    b = np.array([0.0, 3.0, 5.0, 1.0, 0.5, np.nan])  # cut where its next obstacle appears
    path = average_paths(d, [a, b, np.full(6, 9.0)], [False, False, True])
    # mean (0, 2, 4, 1, 0): back at the centre at 4 m, where the path ends
    np.testing.assert_allclose(path.offset, [0.0, 2.0, 4.0, 1.0, 0.0])
    np.testing.assert_allclose(path.distance, d[:5])
    with pytest.raises(InputError, match="no successful path"):
        average_paths(d, [a], [True])


def test_pilot_design_follows_the_spec():
    design = PilotDesign()
    assert (design.subjects, design.obstacles, design.duration) == (10, 10, 120.0)
    trials = pilot_trials(PilotDesign(subjects=3, obstacles=4, duration=60.0), seed=5)
    assert [t["scheme"] for t in trials] == ["manual"] * 3
    assert len({t["participant_seed"] for t in trials}) == 3
    for t in trials:
        obstacles = [ObstacleSpec(**o) for o in t["scenario_overrides"]["obstacles"]]
        assert len(obstacles) == 4 and all(o.kind in OBSTACLE_KINDS for o in obstacles)
        assert all(o.appear_ttc == 1.0 and o.entry_start_offset < o.lateral_offset for o in obstacles)
    assert pilot_trials(PilotDesign(subjects=3, obstacles=4, duration=60.0), seed=5) == trials


def test_kinds_do_not_move_the_stations():
    d = load_study("ch3")
    sc = load_scenario("ch3")
    sized = dataclasses.replace(d.obstacle, kinds=(), radius=0.5)
    with_kinds = placed_overrides(d, sc, 2, d.obstacle, np.random.default_rng(3))
    without = placed_overrides(d, sc, 2, sized, np.random.default_rng(3))
    assert [o["station"] for o in with_kinds["obstacles"]] == [o["station"] for o in without["obstacles"]]
    for o in with_kinds["obstacles"]:
        k = OBSTACLE_KINDS[o["kind"]]
        # it starts with its near side on the road edge and stops at the lane centre
        assert o["entry_start_offset"] == pytest.approx(-4.0 - k.semi_axis_across)
        assert (o["semi_axis_across"], o["entry_speed"]) == (k.semi_axis_across, k.entry_speed)


@pytest.mark.slow
def test_pilot_path_is_the_logged_path_after_the_obstacle_stopped(tmp_path):
    design = PilotDesign(subjects=1, obstacles=2, duration=30.0, lead_distance=120.0)
    # the plumbing needs one successful evasion: the first pilot seed whose subject makes one
    # (which seed that is depends on the driver model, not on what is tested here)
    for seed in range(6):
        out = tmp_path / f"seed{seed}"
        try:
            path, records = run_pilot(out, design, seed=seed)
            break
        except InputError:  # every obstacle hit: no successful path to average
            continue
    else:
        pytest.fail("no pilot seed in 0-5 gave a successful evasion")
    trial = pilot_trials(design, seed=seed)[0]
    log = read_log(out / "logs" / f"{trial['run_id']}.parquet")
    ok = [i for i, r in enumerate(records) if not r["hit"]]
    assert ok, "the reduced pilot needs one successful evasion"
    specs = [ObstacleSpec(**o) for o in trial["scenario_overrides"]["obstacles"]]
    speed = float(np.median(log.data["speed"]))
    # independently: the logged offset from the lane centre at the stations after the stop
    paths = []
    for i in ok:
        s0 = stop_station(specs[i], float(log.metadata["vehicle_length"]), speed)
        paths.append(np.interp(s0 + path.distance, log.data["station"], log.data["lateral_offset"] + 2.0))
    np.testing.assert_allclose(path.offset[:-1], np.mean(paths, axis=0)[:-1], atol=1e-9)
    assert np.max(path.offset) > 1.0  # an evasion to the left of the lane


@pytest.mark.slow
def test_shipped_reference_path_is_the_pilot_run_of_the_current_driver_model(tmp_path):
    # the shipped path is a product of the synthetic drivers (3.2.3): a driver change that is not
    # followed by a rerun of benchmarks/pilot_reference_path.py leaves the automation following the
    # paths of drivers that no longer exist (it happened: 20 driver commits, 0.3 m at the stop
    # against 0.01 m from the drivers of the time)
    recorded = json.loads((Path(__file__).resolve().parents[1] / "data" / "run_digests.json").read_text())["stack"]
    stack = {n: importlib.metadata.version(n) for n in recorded}
    if stack != recorded:
        pytest.skip(f"the shipped path was made with {recorded}; this environment has {stack}")
    path, _ = run_pilot(tmp_path, PilotDesign(), seed=0)
    shipped = EvasionPath.shipped()
    np.testing.assert_allclose(shipped.distance, path.distance, atol=1e-3)
    np.testing.assert_allclose(shipped.offset, path.offset, atol=1e-5)  # the CSV keeps 6 decimals
