"""The trial function: fault behaviors become perception, results emerge from the closed loop."""

import dataclasses

import pytest

from sharedsteer.studies.trial import run_trial, trial_scenario


def _ch3_trial(behavior):
    return {"run_id": "X", "scheme": "coupled_low", "scenario": "ch3", "seed": 1, "automation_behavior": behavior,
            "scenario_overrides": {"start_station": 100.0, "duration": 10.0,
                                   "obstacles": [{"station": 250.0, "lateral_offset": 2.0 if behavior == "adversarial" else -2.0,
                                                  "radius": 1.0}],
                                   "obstacle_trigger": {"rule": "time_to_collision", "time_to_collision": 1.5}}}


def test_idle_and_adversarial_are_perception_faults_of_the_automation():
    idle = trial_scenario(_ch3_trial("idle"))
    (o,) = idle.obstacles
    assert o.hidden_from_automation and not o.hidden_from_human and o.appear_ttc == 1.5
    adv = trial_scenario(_ch3_trial("adversarial"))
    (real,) = adv.obstacles
    assert real.hidden_from_automation and real.lateral_offset == 2.0
    # the swerve starts when the oncoming obstacle is 1.5 s away
    assert adv.adversarial_station == pytest.approx(250.0 - 1.5 * adv.speed)
    intended = trial_scenario(_ch3_trial("intended"))
    assert not any(o.hidden_from_automation for o in intended.obstacles) and intended.adversarial_station is None


def test_manual_chapter2_trial_hits_exactly_the_obstacles_the_driver_cannot_see(tmp_path):
    trial = {"run_id": "P01-T01", "scheme": "manual", "scenario": "ch2", "seed": 7, "participant_seed": 11,
             "automation_behavior": None,
             "scenario_overrides": {"obstacle_schedule": {"count": 6, "first_station": 60.0, "min_gap": 40.0,
                                                          "max_gap": 50.0, "radius": 1.0, "hidden_from_human": 2,
                                                          "hidden_from_automation": 2}}}
    r = run_trial(trial, str(tmp_path))
    assert (tmp_path / r["log"]).exists()
    faults = [o["fault"] for o in r["obstacles"]]
    assert faults.count("human") == 2 and faults.count("automation") == 2
    for o in r["obstacles"]:
        # nobody steers a driver around what it cannot see; everything it sees it avoids
        assert o["hit"] == (o["fault"] == "human")
        assert o["hit"] == o["world_hit"]  # metrics library and the world's exact check agree
        assert (o["approach_distance"] is None) == bool(o["hit"])


def test_the_driver_metrics_use_the_gain_that_acted(tmp_path):
    # a sweep value of K_A (12 N m/rad instead of Coupled Low's 5.96) is logged, and the
    # driver-setpoint metrics are those of the interaction model with 12 (issue 17)
    import numpy as np

    from sharedsteer.analysis.metrics import obstacle_metrics
    from sharedsteer.models.steering import TABLE_3_1
    from sharedsteer.road.tracks import chapter3_road
    from sharedsteer.sim.log import read_log
    from sharedsteer.studies.trial import acting_stiffness

    trial = {**_ch3_trial("intended"), "parameter_overrides": {"automation_stiffness": 12.0}}
    r = run_trial(trial, str(tmp_path))
    data = read_log(tmp_path / r["log"]).data
    engaged = data["automation_engaged"].astype(bool)
    assert engaged.any() and np.all(data["automation_stiffness"][engaged] == 12.0)
    assert acting_stiffness(data, 5.96) == 12.0
    spec = trial_scenario(trial).obstacles[0]
    from sharedsteer.road.obstacles import place_circle

    road = chapter3_road()
    shape = place_circle(road.centerline, spec.station, spec.lateral_offset, spec.radius)
    m = {k: obstacle_metrics(data, road.centerline, [shape], automation_behavior="intended", vehicle_length=4.85,
                             vehicle_width=2.1, expansion="footprint", lane_offset=-2.0,
                             interaction=dataclasses.replace(TABLE_3_1["coupled_low"], automation_stiffness=k))
         ["obstacles"][0]["peak_driver_setpoint"] for k in (12.0, 5.96)}
    assert m[12.0] != m[5.96]
    assert r["obstacles"][0]["peak_driver_setpoint"] == pytest.approx(m[12.0])


def test_the_participant_is_drawn_around_the_population_the_caller_passes(tmp_path, monkeypatch):
    # calibration scripts fit the population's DriverParams; the trial must draw its participant
    # around them (a name imported at module top cannot be patched from outside, so it is an argument)
    import numpy as np

    import sharedsteer.studies.trial as trial_module
    from sharedsteer.driver.synthetic import DriverParams, draw_participant

    seen = []

    class Stop(Exception):
        pass

    def capture(*args, driver_params=None, **kwargs):
        seen.append(driver_params)
        raise Stop

    monkeypatch.setattr(trial_module, "build_run", capture)
    base = dataclasses.replace(DriverParams(), evidence_gain=7.0, evasive_lateral_acceleration=2.0)
    trial = {"run_id": "P01-T01", "scheme": "manual", "scenario": "ch2", "seed": 7, "participant_seed": 11,
             "automation_behavior": None}
    for kwargs in ({}, {"driver_base": base}):
        with pytest.raises(Stop):
            run_trial(trial, str(tmp_path), **kwargs)
    default, fitted = seen
    assert default == draw_participant(np.random.default_rng(11))
    assert fitted == draw_participant(np.random.default_rng(11), base)
    assert fitted.evidence_gain / default.evidence_gain == pytest.approx(7.0 / DriverParams().evidence_gain)
