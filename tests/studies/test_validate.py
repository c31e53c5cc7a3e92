"""``study validate`` on constructed study directories whose virtual numbers are known in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sharedsteer.cli.main import main
from sharedsteer.errors import InputError
from sharedsteer.studies.published import Condition, PublishedDifference, load_published
from sharedsteer.studies.validate import (TOLERANCE, DifferenceCheck, Estimate, t_interval, validate_study,
                                          virtual_estimate, wilson_interval)

CH3_SCHEMES = ("manual", "coupled_low", "coupled_high", "decoupled")
CH3_METRICS = ("peak_excursion", "excursion_time", "peak_steering_angle", "peak_driver_setpoint",
               "peak_driver_torque", "driver_lag")
CH3_DESCRIPTIVE = ("peak_automation_torque",)  # 3.2.5, beside the analysed metrics
SI = {"deg": math.pi / 180.0}  # printed unit -> SI factor of the obstacles.csv columns
PER_SCHEME = 16  # participants per Chapter 3 group, 8 intended obstacles each (spec 3.2.6)


def _finish(d, chapter, rows):
    d.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(d / "obstacles.csv", index=False)
    (d / "summary.json").write_text(json.dumps({"study": f"constructed-ch{chapter}", "chapter": chapter,
                                                "trials": {"completed": 1}}))
    return d


def make_exact_ch3(d, *, scale=None):
    """A Chapter 3 study whose hits are the published counts and whose metric means are the
    published means (participants alternate +-1 % around them, so the mean over participants is
    exact), times ``scale[(scheme, metric)]`` where given."""
    pub = load_published(3)
    scale = scale or {}
    rows = []
    for si, scheme in enumerate(CH3_SCHEMES):
        main_level = "manual" if scheme == "manual" else "intended"
        hits = pub.find("hit_rate", Condition("automation_behavior", (scheme,), (main_level,))).hits
        for i in range(PER_SCHEME):
            participant = f"S{si}P{i:02d}"
            jitter = 1.0 + (0.01 if i % 2 == 0 else -0.01)
            for k in range(8):
                hit = k * PER_SCHEME + i < hits  # hits spread round robin: at most 5 of 8 per participant
                row = {"run_id": f"{participant}-{k}", "participant": participant, "scheme": scheme,
                       "obstacle_index": k, "hit": int(hit), "automation_behavior": main_level,
                       "take_over_time": np.nan if scheme == "manual" else 1.0}
                for metric in (*CH3_METRICS, *CH3_DESCRIPTIVE):
                    v = pub.find(metric, Condition("automation_behavior", (scheme,), (main_level,)))
                    row[metric] = (np.nan if v is None else
                                   v.value * SI.get(v.unit, 1.0) * jitter * scale.get((scheme, metric), 1.0))
                rows.append(row)
            if scheme == "manual":
                continue
            behavior = "idle" if i < PER_SCHEME // 2 else "adversarial"
            h = pub.find("hit_rate", Condition("automation_behavior", (scheme,), (behavior,))).hits
            rows.append({"run_id": f"{participant}-fault", "participant": participant, "scheme": scheme,
                         "obstacle_index": 0, "hit": int(i % (PER_SCHEME // 2) < h),
                         "automation_behavior": behavior, **{m: np.nan for m in (*CH3_METRICS, *CH3_DESCRIPTIVE, "take_over_time")}})
    return _finish(d, 3, rows)


def test_a_study_that_reproduces_every_published_number_passes_every_check(tmp_path):
    res = validate_study(make_exact_ch3(tmp_path / "ch3"))
    s = res.summary()
    assert (s["directions_reproduced"], s["directions_total"], s["directions_not_computed"]) == (27, 27, 0)
    assert (s["descriptive_directions_reproduced"], s["descriptive_directions_total"]) == (5, 5)
    # 34 values: 6 of Manual Driving calibrated; of the 28 predicted (with 3.2.5's Coupled Low
    # automation torque), Decoupled's 0/128 has no relative difference
    assert (s["predicted_within"], s["predicted_total"], s["predicted_published_zero"]) == (27, 27, 1)
    assert (s["calibrated_within"], s["calibrated_total"]) == (6, 6)
    for v in res.values:
        assert v.virtual.mean == pytest.approx(v.published.value, rel=1e-9, abs=0.051)  # hit % printed to 0.1
        if v.published.metric == "hit_rate":
            assert (v.virtual.hits, v.virtual.obstacles) == (v.published.hits, v.published.obstacles)
            assert v.virtual.interval == "wilson over obstacles"
        else:
            assert v.virtual.participants == PER_SCHEME and v.virtual.interval == "t over participants"
            assert v.published_in_interval  # the +-1 % spread brackets the published mean


def test_a_reversed_direction_and_a_missed_magnitude_are_counted(tmp_path):
    # Coupled High's peak driver torque at 40 %: 3.07 N m, below Coupled Low 3.55, Manual 4.14 and Decoupled 4.82
    res = validate_study(make_exact_ch3(tmp_path / "ch3", scale={("coupled_high", "peak_driver_torque"): 0.4}))
    s = res.summary()
    assert (s["directions_reproduced"], s["directions_total"]) == (24, 27)
    assert (s["predicted_within"], s["predicted_total"]) == (26, 27)
    assert s["by_metric"]["peak_driver_torque"] == {"predicted_within": 2, "predicted_total": 3,
                                                    "directions_reproduced": 1, "directions_total": 4}
    failed = {(d.published.larger.schemes[0], d.published.smaller.schemes[0])
              for d in res.differences if d.reproduced is False}
    assert failed == {("coupled_high", "coupled_low"), ("coupled_high", "decoupled"), ("coupled_high", "manual")}
    ch = next(v for v in res.values if v.published.metric == "peak_driver_torque"
              and v.published.condition.schemes == ("coupled_high",))
    assert ch.relative_difference == pytest.approx(-0.6) and ch.within_tolerance is False


@pytest.mark.parametrize("factor, within", [(1.0 + TOLERANCE - 0.01, True), (1.0 + TOLERANCE + 0.01, False),
                                            (1.0 - TOLERANCE + 0.01, True), (1.0 - TOLERANCE - 0.01, False)])
def test_the_tolerance_is_25_percent_either_way(tmp_path, factor, within):
    res = validate_study(make_exact_ch3(tmp_path / "ch3", scale={("coupled_low", "excursion_time"): factor}))
    v = next(v for v in res.values if v.published.metric == "excursion_time"
             and v.published.condition.schemes == ("coupled_low",))
    assert v.relative_difference == pytest.approx(factor - 1.0)
    assert v.within_tolerance is within


def _frame(rows, factor="fault"):
    return pd.DataFrame([{"participant": p, "scheme": s, factor: lv, "hit": h, "approach_distance": v,
                          "peak_steering_angle": v} for p, s, lv, h, v in rows])


def test_a_mean_weighs_participants_equally_with_a_t_interval_on_their_means():
    # participant means 2, 4, 6 from 2, 1 and 3 obstacles (the obstacle mean would be 26 / 6)
    obs = _frame([("A", "hsc", "none", 0, 1.0), ("A", "hsc", "none", 0, 3.0), ("B", "hsc", "none", 0, 4.0),
                  ("C", "hsc", "none", 0, 6.0), ("C", "hsc", "none", 0, 6.0), ("C", "hsc", "none", 0, 6.0),
                  ("C", "hsc", "none", 1, np.nan)])
    est = virtual_estimate(obs, "approach_distance", Condition("fault", ("hsc",), ("none",)))
    half = stats.t.ppf(0.975, 2) * 2.0 / math.sqrt(3)
    assert (est.mean, est.participants, est.obstacles) == (pytest.approx(4.0), 3, 6)
    assert (est.low, est.high) == (pytest.approx(4.0 - half), pytest.approx(4.0 + half))
    assert est.interval == "t over participants"


def test_a_marginal_is_the_unweighted_mean_of_cells_per_participant():
    # A: none 2 (3 obstacles), human 4 -> 3; B: none 3, human 5 -> 4; C has no human value (hit): left out
    obs = _frame([("A", "hsc", "none", 0, 2.0)] * 3 + [("A", "hsc", "human", 0, 4.0), ("B", "hsc", "none", 0, 3.0),
                                                        ("B", "hsc", "human", 0, 5.0), ("C", "hsc", "none", 0, 1.0),
                                                        ("C", "hsc", "human", 1, np.nan)])
    est = virtual_estimate(obs, "approach_distance", Condition("fault", ("hsc",), ("none", "human")))
    half = stats.t.ppf(0.975, 1) * math.sqrt(0.5) / math.sqrt(2)
    assert (est.mean, est.participants, est.obstacles) == (pytest.approx(3.5), 2, 6)
    assert (est.low, est.high) == (pytest.approx(3.5 - half), pytest.approx(3.5 + half))


def test_hit_rates_pool_obstacles_with_the_wilson_interval():
    from statsmodels.stats.proportion import proportion_confint

    obs = _frame([("A", "hsc", "human", 1, np.nan)] * 2 + [("A", "hsc", "human", 0, 1.0)] * 3
                 + [("B", "hsc", "human", 1, np.nan)] + [("B", "hsc", "human", 0, 1.0)] * 4
                 + [("B", "hsc", "none", 1, np.nan)])  # another cell: not counted
    est = virtual_estimate(obs, "hit_rate", Condition("fault", ("hsc",), ("human",)))
    low, high = proportion_confint(3, 10, alpha=0.05, method="wilson")
    assert (est.mean, est.hits, est.obstacles, est.participants) == (pytest.approx(30.0), 3, 10, 2)
    assert (est.low, est.high) == (pytest.approx(100 * low), pytest.approx(100 * high))
    # the closed form at 0 hits: [0, z^2 / (n + z^2)]
    z = stats.norm.ppf(0.975)
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z * z / (10 + z * z)))


def test_angles_are_compared_in_degrees():
    obs = _frame([("A", "coupled_low", "intended", 0, math.pi / 2), ("B", "coupled_low", "intended", 0, math.pi / 2)],
                 factor="automation_behavior")
    est = virtual_estimate(obs, "peak_steering_angle", Condition("automation_behavior", ("coupled_low",),
                                                                 ("intended",)))
    assert (est.mean, est.low, est.high) == (pytest.approx(90.0), pytest.approx(90.0), pytest.approx(90.0))


def test_a_baseline_without_participants_gets_an_interval_over_its_obstacles():
    obs = _frame([(None, "automatic", "none", 0, v) for v in (9.0, 10.0, 11.0, 12.0)])
    est = virtual_estimate(obs, "approach_distance", Condition("fault", ("automatic",), ("none",)))
    mean, low, high = t_interval([9.0, 10.0, 11.0, 12.0])
    assert (est.mean, est.low, est.high, est.participants) == (pytest.approx(10.5), low, high, 1)
    assert est.interval == "t over obstacles (one participant)"


def test_a_condition_the_study_lacks_is_not_computed_and_says_why():
    obs = _frame([("A", "hsc", "none", 0, 1.0)])
    est = virtual_estimate(obs, "approach_distance", Condition("fault", ("hsc", "autopilot"), ("none",)))
    assert est.mean is None and "autopilot / none" in est.reason


def test_a_tie_does_not_reproduce_a_direction():
    cond_a, cond_b = Condition("fault", ("hsc",), ("none",)), Condition("fault", ("autopilot",), ("none",))
    d = PublishedDifference("approach_distance", cond_a, cond_b, "significant", "test")
    same = Estimate(2.0, 1.0, 3.0, "t over participants", 2, 2)
    assert DifferenceCheck(d, same, same, 3.0, 1.0).reproduced is False
    assert DifferenceCheck(d, Estimate(None, None, None, "none", 0, 0), same, 3.0, 1.0).reproduced is None


def _ch2_exact(d):
    """A Chapter 2 study with the published hit counts and every avoided obstacle at its cell's
    published mean: 11 participants, the Table 2.2 and 2.3 denominators."""
    pub = load_published(2)
    per_participant = {"none": 18, "human": 6, "automation": 6}
    rows = []
    for scheme in ("active_safety", "hsc", "autopilot", "manual"):
        for fault, n in per_participant.items():
            if scheme == "manual" and fault == "automation":
                continue
            count = n + (6 if scheme == "manual" and fault == "none" else 0)  # Manual: 264 = 11 x 24 no fault
            hits = pub.find("hit_rate", Condition("fault", (scheme,), (fault,))).hits
            values = {m: pub.find(m, Condition("fault", (scheme,), (fault,)))
                      for m in ("rms_lateral_deviation", "approach_distance")}
            for i in range(11):
                for k in range(count):
                    hit = k * 11 + i < hits
                    rows.append({"run_id": f"P{i:02d}-{scheme}-{fault}-{k}", "participant": f"P{i:02d}",
                                 "scheme": scheme, "obstacle_index": k, "hit": int(hit), "fault": fault,
                                 **{m: np.nan if hit or v is None else v.value for m, v in values.items()}})
    for fault, n in (("none", 24), ("automation", 6)):
        v = {m: pub.find(m, Condition("fault", ("automatic",), (fault,)))
             for m in ("rms_lateral_deviation", "approach_distance")}
        for k in range(n):
            hit = fault == "automation"
            rows.append({"run_id": f"auto-{fault}-{k}", "participant": None, "scheme": "automatic",
                         "obstacle_index": k, "hit": int(hit), "fault": fault,
                         **{m: np.nan if hit or x is None else x.value * (1 + 0.01 * (k % 3 - 1))
                            for m, x in v.items()}})
    return _finish(d, 2, rows)


def test_chapter_2_marginals_and_directions_follow_from_the_published_cells(tmp_path):
    res = validate_study(_ch2_exact(tmp_path / "ch2"))
    s = res.summary()
    assert (s["directions_reproduced"], s["directions_total"]) == (20, 20)
    assert (s["descriptive_directions_reproduced"], s["descriptive_directions_total"]) == (17, 17)
    assert s["predicted_within"] == s["predicted_total"] and s["calibrated_within"] == s["calibrated_total"]
    for v in res.values:
        # the printed marginals are the model's means: within rounding (0.01) of the cells' unweighted mean
        assert v.virtual.mean == pytest.approx(v.published.value, abs=0.051 if v.published.metric == "hit_rate"
                                               else 0.0101)


def test_the_cli_writes_json_and_html_with_the_figure(tmp_path, capsys):
    d = make_exact_ch3(tmp_path / "ch3")
    j, h = tmp_path / "out" / "v.json", tmp_path / "out" / "v.html"
    assert main(["study", "validate", str(d), "--json", str(j), "--html", str(h)]) == 0
    printed = capsys.readouterr().out
    assert "significant directions reproduced: 27/27" in printed
    doc = json.loads(j.read_text())
    assert doc["summary"] == validate_study(d).summary()
    assert {"metric", "condition", "role", "published", "virtual", "virtual_low", "virtual_high",
            "relative_difference", "within_tolerance"} <= set(doc["values"][0])
    assert [u["metric"] for u in doc["unpublished"]] == ["take_over_time"]
    page = h.read_text()
    assert "data:image/png;base64," in page and "27 / 27" in page
    assert (h.with_suffix(".png")).stat().st_size > 0 and (h.with_suffix(".svg")).exists()


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    assert main(["study", "validate", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    d = make_exact_ch3(tmp_path / "ch3")
    with pytest.raises(InputError, match="Chapter 2 results but .* is a Chapter 3 study"):
        validate_study(d, published="ch2")
    bad = tmp_path / "bad.toml"
    bad.write_text('chapter = 3\n[[value]]\nmetric = "peak_steering_angle"\nscheme = "decoupled"\n'
                   'automation_behavior = "intended"\nvalue = 0.7\nunit = "rad"\nsource = "x"\nrole = "predicted"\n')
    with pytest.raises(InputError, match=r"value 1: peak_steering_angle is printed in 'deg'.*'rad'"):
        validate_study(d, published=bad)
    bad.write_text(bad.read_text().replace('"rad"', '"deg"').replace('"intended"', '"sleepy"'))
    with pytest.raises(InputError, match="unknown automation_behavior 'sleepy'"):
        validate_study(d, published=bad)


def test_the_study_report_writes_and_links_the_validation(tmp_path, monkeypatch):
    from sharedsteer.studies import report
    from sharedsteer.studies.report import build

    monkeypatch.setattr(build, "analyse_study", lambda study: [])  # models and figures: tests/studies/test_report.py
    monkeypatch.setattr(build, "ch3_figures", lambda *args: [])

    rows = []  # a small Chapter 3 study: 2 participants per scheme, 2 obstacles each
    for scheme in CH3_SCHEMES:
        for i in range(2):
            for k in range(2):
                rows.append({"run_id": f"{scheme}{i}-{k}", "participant": f"{scheme}{i}", "scheme": scheme,
                             "obstacle_index": k, "hit": int(k == 0 and scheme == "manual"),
                             "automation_behavior": "manual" if scheme == "manual" else "intended",
                             **{m: 1.0 + i + k for m in (*CH3_METRICS, "take_over_time")}})
    d = _finish(tmp_path / "small", 3, rows)
    res = report.build_report(d, tmp_path / "rep" / "report.html", trajectories=False)
    assert res.validation == tmp_path / "rep" / "validation.html" and res.validation.exists()
    assert "href='validation.html'" in res.html.read_text()
    doc = json.loads((tmp_path / "rep" / "validation.json").read_text())
    hits = next(v for v in doc["values"] if v["metric"] == "hit_rate" and v["condition"]["scheme"] == "manual")
    assert (hits["virtual_hits"], hits["obstacles"], hits["virtual"]) == (2, 4, 50.0)
    plain = report.build_report(d, tmp_path / "plain" / "report.html", trajectories=False, published=False)
    assert plain.validation is None and not (tmp_path / "plain" / "validation.html").exists()
