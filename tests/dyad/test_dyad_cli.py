"""``sharedsteer dyad ...``: contracts of the JSON outputs and one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from sharedsteer.cli.main import main
from sharedsteer.dyad import model, simulate as sim


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_design_json(capsys):
    rc, out, _ = run(capsys, "dyad", "design", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "1", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["c1"] == pytest.approx(-11 / 3)
    assert d["slope"] * 1.0 + d["intercept"] == pytest.approx(d["c1"])
    assert d["slope"] == pytest.approx(-4 / 3) and d["intercept"] == pytest.approx(-7 / 3)
    assert d["wc_check"] == pytest.approx(6.0)
    assert d["printed_eq_5_5"]["c1"] == pytest.approx(-29 / 9)
    assert d["haptic_delay_robust"] is False
    lo, hi = d["haptic_delay_robust_c2_interval"]
    assert (lo, hi) == pytest.approx((-13.0, -1.0))


def test_simulate_json_contract(capsys, tmp_path):
    png = tmp_path / "sim.png"
    rc, out, _ = run(capsys, "dyad", "simulate", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "1",
                     "--reference", "step", "--duration", "6", "--json", "--plot", str(png))
    assert rc == 0
    d = json.loads(out)
    for name in sim.CASES:
        m = d[name]
        assert m["rise_time"] == pytest.approx(math.log(9) / m["crossover"], rel=0.02)
        assert m["rms_error"] > 0
    assert "peak_force_2" not in d["agent1_full"] and "peak_force_1" in d["agent1_full"]
    assert "peak_internal_force" in d["dyad_haptic"] and "peak_internal_force" not in d["agent2_half"]
    assert d["dyad_haptic"]["crossover"] == pytest.approx(6.0)
    assert png.stat().st_size > 20_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_multisine_has_no_rise_time(capsys):
    rc, out, _ = run(capsys, "dyad", "simulate", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "1",
                     "--reference", "multisine", "--duration", "20", "--json")
    d = json.loads(out)
    assert rc == 0 and "rise_time" not in d["dyad_haptic"]
    assert d["dyad_haptic"]["rms_error"] < d["dyad_no_haptic"]["rms_error"]


def test_map_writes_a_figure(capsys, tmp_path):
    png = tmp_path / "map.png"
    rc, out, _ = run(capsys, "dyad", "map", "--wc1", "1", "--wc2", "1.5", "--out", str(png))
    assert rc == 0 and png.stat().st_size > 20_000


@pytest.mark.parametrize("argv, fragment", [
    (["design", "--wc1", "-1", "--wc2", "1.5", "--wc", "6", "--c2", "1"], "--wc1: expected a number > 0 (rad/s)"),
    (["design", "--wc1", "1", "--wc2", "nan", "--wc", "6", "--c2", "1"], "--wc2: expected a finite number > 0"),
    (["design", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "-1"], "undefined line"),
    (["simulate", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "1", "--c1", "-3"], "undefined line"),
    (["simulate", "--wc1", "1", "--wc2", "1.5", "--wc", "6", "--c2", "1", "--duration", "-2"], "duration"),
    (["map", "--wc1", "0", "--wc2", "1.5", "--out", "x.png"], "--wc1: expected a number > 0"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, fragment):
    rc, out, err = run(capsys, "dyad", *argv)
    assert rc == 2
    assert fragment in err and err.count("\n") == 1 and err.startswith("sharedsteer: error:")


def _write_record(path, run, rng, noise=0.0):
    n = run.t.size
    pd.DataFrame({"time": run.t, "r": run.r, "y": run.y + noise * rng.standard_normal(n),
                  "F_1": run.F_1 + 10 * noise * rng.standard_normal(n),
                  "F_2": run.F_2 + 10 * noise * rng.standard_normal(n)}).to_csv(path, index=False)


def test_identify_round_trip_through_csv(capsys, tmp_path, rng):
    p = model.DyadParams(c1=3.0, c2=-4.0)
    run_ = sim.simulate(p, "multisine", 40.0, cases=("dyad_haptic", "agent2_full"))
    csv = tmp_path / "dyad.csv"
    _write_record(csv, run_["dyad_haptic"], rng, 0.003)
    solo = tmp_path / "solo2.csv"
    s = run_["agent2_full"]
    pd.DataFrame({"time": s.t, "r": s.r, "y": s.y, "F": s.F_2}).to_csv(solo, index=False)
    rc, out, _ = run(capsys, "dyad", "identify", "--input", str(csv), "--wc1", "1", "--solo2", str(solo), "--json")
    assert rc == 0
    d = json.loads(out)
    assert abs(d["c1"]["value"] - 3.0) < 4 * d["c1"]["se"] + 0.02
    assert abs(d["c2"]["value"] + 4.0) < 4 * d["c2"]["se"] + 0.02
    assert d["wc2"] == pytest.approx(1.5, rel=0.01)
    assert "estimated" in d["agent_crossover_source"]["wc2"]


def test_identify_errors(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"time": [0, 1], "r": [0, 1], "y": [0, 1]}).to_csv(bad, index=False)
    rc, _, err = run(capsys, "dyad", "identify", "--input", str(bad), "--json")
    assert rc == 2 and "F_1" in err and "F_2" in err
    nan = tmp_path / "nan.csv"
    t = np.arange(200) * 0.01
    pd.DataFrame({"time": t, "r": np.sin(t), "y": np.r_[np.nan, np.sin(t[1:])], "F_1": t, "F_2": t}).to_csv(nan, index=False)
    rc, _, err = run(capsys, "dyad", "identify", "--input", str(nan), "--json")
    assert rc == 2 and "'y'" in err
    rc, _, err = run(capsys, "dyad", "identify", "--input", str(tmp_path / "missing.csv"))
    assert rc == 2 and "does not exist" in err


def test_help_states_units(capsys):
    for sub in ("design", "simulate", "map", "identify"):
        with pytest.raises(SystemExit):
            main(["dyad", sub, "--help"])
        out = capsys.readouterr().out
        assert "rad/s" in out


def test_identify_bare_contract_assumes_the_spec_agents(capsys, tmp_path, rng):
    run_ = sim.simulate(model.DyadParams(), "multisine", 30.0, cases=("dyad_haptic",))["dyad_haptic"]
    csv = tmp_path / "dyad.csv"
    _write_record(csv, run_, rng, 0.002)
    rc, out, _ = run(capsys, "dyad", "identify", "--input", str(csv), "--json")
    d = json.loads(out)
    assert rc == 0 and d["identifiable"] is True
    assert "assumed" in d["agent_crossover_source"]["wc1"]
    assert abs(d["c1"]["value"] + 11 / 3) < 4 * d["c1"]["se"] + 0.02
    assert abs(d["c2"]["value"] - 1.0) < 4 * d["c2"]["se"] + 0.01
    assert d["dyad_crossover"]["value"] == pytest.approx(6.0, rel=0.01)
