"""Scenario files: built-ins, validation, seeded obstacle schedules."""

import subprocess
import sys

import numpy as np
import pytest

from sharedsteer.errors import InputError
from sharedsteer.scenarios.scenario import ObstacleSchedule, load_scenario


def test_builtin_ch2_matches_the_spec_numbers():
    s = load_scenario("ch2")
    assert (s.speed, s.visibility_distance, s.motor_torque_limit) == (10.0, 40.0, 66.0)
    obs = s.resolve_obstacles(np.random.default_rng(1))
    assert len(obs) == 10
    gaps = np.diff([o.station for o in obs])
    assert np.all((gaps >= 40.0) & (gaps <= 50.0))
    assert all(o.radius == 1.0 and o.lateral_offset == 0.0 for o in obs)


def test_ch3_is_right_lane_at_60_kmh():
    s = load_scenario("ch3")
    assert s.speed * 3.6 == pytest.approx(60.0)
    assert s.lane_offset == -2.0


def test_schedule_hides_disjoint_obstacles_and_depends_only_on_seed():
    sched = ObstacleSchedule(count=10, hidden_from_human=2, hidden_from_automation=2)
    a = sched.draw(np.random.default_rng(5))
    b = sched.draw(np.random.default_rng(5))
    assert a == b
    assert sum(o.hidden_from_human for o in a) == 2 and sum(o.hidden_from_automation for o in a) == 2
    assert not any(o.hidden_from_human and o.hidden_from_automation for o in a)
    assert a != sched.draw(np.random.default_rng(6))


def test_bad_files_give_one_line_errors(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('speed = 10\nspeeed = 3\n')
    with pytest.raises(InputError, match="unknown key.*speeed"):
        load_scenario(p)
    p.write_text('speed = -1\n')
    with pytest.raises(InputError, match="speed must be > 0"):
        load_scenario(p)
    p.write_text('speed = [\n')
    with pytest.raises(InputError, match="not valid TOML"):
        load_scenario(p)
    with pytest.raises(InputError, match="neither a built-in"):
        load_scenario(tmp_path / "missing.toml")
    p.write_text('[[obstacles]]\nstation = 10\nradius = 0\n')
    with pytest.raises(InputError, match="radius > 0"):
        load_scenario(p)


def test_a_scenario_and_the_rig_protocol_load_without_the_compiled_backend():
    # a scenario needs the rig's numbers (models.rig_params), not its model functions, and no road
    # geometry: neither it nor the wire protocol imports numba (about 0.4 s, docs/architecture.md)
    code = ("import sys, sharedsteer.scenarios.scenario as s, sharedsteer.hil.rig as r; "
            "print('numba' in sys.modules, s.Scenario().motor_torque_limit, r.RigLimits().max_torque_nm)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "66.0", "66.0"]
