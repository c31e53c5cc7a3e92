"""Study reports from small hand-made study directories with known numbers."""

from __future__ import annotations

import dataclasses
import html
import json
import math
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sharedsteer.analysis.figures import significance_stars
from sharedsteer.errors import InputError
from sharedsteer.sim.log import METADATA_KEY
from sharedsteer.studies import report

OBSTACLE_STATIONS = (100.0, 200.0)


def _write_log(path, stations, *, evade=3.0, lane_offset=0.0, channels=True):
    """A 10 m/s run past obstacles at ``stations``: a trapezoidal evasion of ``evade`` m each."""
    t = np.arange(0.0, 30.0, 0.05)
    s = 10.0 * t
    n = np.full_like(s, lane_offset)
    for so in stations:
        n += evade * (np.clip((s - so + 20) / 10, 0, 1) - np.clip((s - so - 10) / 10, 0, 1))
    cols = {"time": t, "station": s, "lateral_offset": n, "x": s, "y": n}
    if channels:
        bump = np.exp(-((s - stations[0]) / 10.0) ** 2)
        cols.update(steering_angle=0.5 * bump, automation_setpoint=0.6 * bump, driver_setpoint=0.4 * bump,
                    driver_torque=2.0 * bump, automation_torque=3.0 * bump)
    meta = {"scenario": {"name": "test", "track": "chapter2"},
            "obstacles": [{"station": so, "lateral_offset": lane_offset, "radius": 1.0,
                           "semi_axis_along": 0.0, "semi_axis_across": 0.0} for so in stations]}
    table = pa.table(cols).replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _finish(d, chapter, rows, runs, *, survey=None):
    d.mkdir(parents=True, exist_ok=True)
    obstacles = pd.DataFrame(rows)
    obstacles.to_csv(d / "obstacles.csv", index=False)
    pd.DataFrame(runs).to_csv(d / "runs.csv", index=False)
    (d / "summary.json").write_text(json.dumps({"study": f"test-ch{chapter}", "chapter": chapter,
                                                "trials": {"completed": len(runs)}}))
    if survey is not None:
        from sharedsteer.studies import catalog

        conn = catalog.connect(d, create=True)
        conn.execute("PRAGMA foreign_keys=OFF")  # the test fills only the tables the report reads
        conn.executemany("INSERT INTO survey (participant, run_id, item, rating) VALUES (?, ?, ?, ?)", survey)
        conn.close()
    return d


# Chapter 2: per shared scheme and participant 6 no-fault, 2 human-fault, 2 automation-fault
# obstacles; hits are chosen so every cell count is known.
CH2_HITS = {  # scheme: {fault: hits over all 6 participants}
    "active_safety": {"none": 1, "human": 7, "automation": 0},
    "hsc": {"none": 0, "human": 1, "automation": 1},
    "autopilot": {"none": 2, "human": 2, "automation": 1},
}
PARTICIPANTS = [f"P{i:02d}" for i in range(1, 7)]


def make_ch2(d, *, logs=True):
    rng = np.random.default_rng(1)
    rows, runs = [], []
    for scheme in ("manual", *CH2_HITS):
        per = {"none": 6, "human": 2, "automation": 2}
        budget = dict(CH2_HITS.get(scheme, {"none": 0, "human": 12, "automation": 0}))
        for pi, p in enumerate(PARTICIPANTS):
            run_id = f"{p}-{scheme}"
            runs.append({"run_id": run_id, "participant": p, "scheme": scheme, "log": f"logs/{run_id}.parquet"})
            if logs:
                _write_log(d / "logs" / f"{run_id}.parquet", OBSTACLE_STATIONS)
            k = 0
            for fault, n in per.items():
                for _ in range(n):
                    hit = 1 if budget.get(fault, 0) > 0 else 0
                    budget[fault] = budget.get(fault, 0) - hit
                    rows.append({"run_id": run_id, "participant": p, "kind": "formal", "scheme": scheme,
                                 "obstacle_index": k % 2, "fault": fault, "hit": hit,
                                 "rms_lateral_deviation": None if hit else 2.0 + 0.3 * (scheme == "active_safety")
                                 + rng.normal(0, 0.2),
                                 "approach_distance": None if hit else 12.0 + rng.normal(0, 1.0)})
                    k += 1
    # Automatic Control baseline: no participant, 1 automation-fault hit of 3
    runs.append({"run_id": "AUTO-T01", "participant": None, "scheme": "automatic", "log": "logs/AUTO-T01.parquet"})
    for k, (fault, hit) in enumerate((("none", 0), ("none", 0), ("automation", 1))):
        rows.append({"run_id": "AUTO-T01", "participant": None, "kind": "formal", "scheme": "automatic",
                     "obstacle_index": k, "fault": fault, "hit": hit, "rms_lateral_deviation": None if hit else 2.4,
                     "approach_distance": None if hit else 10.0})
    # a training row that must never be counted
    rows.append({"run_id": "P01-hsc", "participant": "P01", "kind": "training", "scheme": "hsc",
                 "obstacle_index": 9, "fault": "human", "hit": 1, "rms_lateral_deviation": None,
                 "approach_distance": None})
    return _finish(d, 2, rows, runs)


CH3_INTENDED_HITS = {"manual": 10, "coupled_low": 4, "coupled_high": 1, "decoupled": 0}
PREFIX = {"manual": "MD", "coupled_low": "CL", "coupled_high": "CH", "decoupled": "DF"}


def make_ch3(d, *, survey=True):
    rng = np.random.default_rng(2)
    rows, runs, answers = [], [], []
    for scheme, hits in CH3_INTENDED_HITS.items():
        behavior = "manual" if scheme == "manual" else "intended"
        for pi in range(4):
            p = f"{PREFIX[scheme]}{pi}"
            run_id = f"{p}-T01"
            runs.append({"run_id": run_id, "participant": p, "scheme": scheme, "log": f"logs/{run_id}.parquet"})
            _write_log(d / "logs" / f"{run_id}.parquet", OBSTACLE_STATIONS, lane_offset=-2.0)
            for k in range(4):  # 16 obstacles per scheme
                hit = int(pi * 4 + k < hits)
                rows.append({"run_id": run_id, "participant": p, "kind": "formal", "scheme": scheme,
                             "obstacle_index": k % 2, "automation_behavior": behavior, "hit": hit,
                             "peak_excursion": 4.0 + (scheme == "manual") + rng.normal(0, 0.3),
                             "excursion_time": None if scheme == "manual" else 3.2 + rng.normal(0, 0.1),
                             "take_over_time": None if scheme == "manual" else 1.0 + rng.normal(0, 0.1),
                             "peak_steering_angle": math.radians(80 + rng.normal(0, 5)),
                             "peak_driver_setpoint": math.radians(70 + rng.normal(0, 5)),
                             "peak_driver_torque": 4.0 + 3.0 * (scheme == "coupled_high") + rng.normal(0, 0.3),
                             "driver_lag": 0.3 + rng.normal(0, 0.05)})
            if scheme != "manual":
                fault = ("idle", "adversarial")[pi % 2]
                run_id = f"{p}-T10"
                runs.append({"run_id": run_id, "participant": p, "scheme": scheme, "log": f"logs/{run_id}.parquet"})
                _write_log(d / "logs" / f"{run_id}.parquet", OBSTACLE_STATIONS[:1], lane_offset=-2.0)
                rows.append({"run_id": run_id, "participant": p, "kind": "fault", "scheme": scheme,
                             "obstacle_index": 0, "automation_behavior": fault,
                             "hit": int(scheme != "coupled_low" and pi < 3)})
                for item, base in (("perceived_control", {"coupled_low": 4, "coupled_high": 3, "decoupled": 1}),
                                   ("trust", {"coupled_low": 3, "coupled_high": 3, "decoupled": 3})):
                    answers.append((p, run_id, item, base[scheme] + (pi % 2 if item == "perceived_control" else 0)))
    return _finish(d, 3, rows, runs, survey=answers if survey else None)


def _cells(html_text, table_id):
    """The rows of one HTML table as lists of cell texts."""
    part = html_text.split(f'id="{table_id}"', 1)[1].split("</table>", 1)[0]
    rows = [re.findall(r"<td>(.*?)</td>", r) for r in part.split("<tr>")]
    return [r for r in rows if r]  # header rows have no <td>


@pytest.fixture(scope="module")
def ch2_report(tmp_path_factory):
    d = make_ch2(tmp_path_factory.mktemp("ch2"))
    out = tmp_path_factory.mktemp("ch2out") / "report.html"
    return report.build_report(d, out, max_traces=5)


@pytest.fixture(scope="module")
def ch3_report(tmp_path_factory):
    d = make_ch3(tmp_path_factory.mktemp("ch3"))
    return report.build_report(d, d / "report.html", max_traces=6)


def test_significance_stars_follow_p():
    assert [significance_stars(p) for p in (0.0009, 0.001, 0.0099, 0.01, 0.049, 0.05, float("nan"))] == \
        ["***", "**", "**", "*", "*", "", ""]


def test_ch2_table_2_2_counts_and_percentages(ch2_report):
    text = ch2_report.html.read_text()
    rows = {r[0]: r for r in _cells(text, "table-2-2")}
    # columns per fault level: hits/obstacles, %, published; then All
    a = rows["Active Safety"]
    assert a[1:3] == ["1/36", "2.8"] and a[4:6] == ["7/12", "58.3"] and a[7:9] == ["0/12", "0.0"]
    assert a[10:12] == ["8/60", "13.3"]
    assert a[3] == "3/198 (1.5 %)"  # published (spec) beside the study's value
    assert rows["Haptic Shared Control"][10:12] == ["2/60", "3.3"]
    assert rows["All control conditions"][1:3] == ["3/108", "2.8"]  # the training row is not counted
    assert rows["All control conditions"][10:12] == ["15/180", "8.3"]
    assert rows["All control conditions"][12] == "38/990 (3.8 %)"  # the spec's bottom-right cell
    base = {r[0]: r for r in _cells(text, "table-2-3")}
    assert base["Manual"][4:6] == ["12/12", "100.0"] and base["Automatic"][7:9] == ["1/1", "100.0"]
    assert base["Automatic"][1:3] == ["0/2", "0.0"]


def test_ch2_mean_table_matches_the_data(ch2_report, tmp_path):
    d = make_ch2(tmp_path / "again", logs=False)
    obs = pd.read_csv(d / "obstacles.csv")
    obs = obs[(obs["kind"] == "formal") & (obs["scheme"] == "hsc") & (obs["fault"] == "none")]
    v = obs["rms_lateral_deviation"].dropna()
    rows = {r[0]: r for r in _cells(ch2_report.html.read_text(), "table-2-4")}
    assert rows["Haptic Shared Control"][1:4] == [f"{v.mean():.2f}", f"{v.std(ddof=1) / math.sqrt(len(v)):.2f}",
                                                  str(len(v))]


def test_ch2_models_tests_and_effects(ch2_report):
    hits = ch2_report.models[0]
    assert hits.estimable and hits.model.startswith("GLMM binary logistic")
    assert {t["term"] for t in hits.tests} == {"scheme", "fault", "scheme:fault"}
    assert next(t for t in hits.tests if t["term"] == "fault")["df2"] == 180 - 9
    # simple effects both ways, 3 levels each; Holm-adjusted pairwise odds ratios with CIs
    assert len(hits.simple_effects) == 6
    r = hits.comparison("fault", "human", "none", {"scheme": "active_safety"})
    assert r is not None and r["ci_low"] <= r["effect"] <= r["ci_high"]
    assert (r["effect"] > 1) == (r["level_a"] == "human")  # 7/12 against 1/36 hits
    rms = ch2_report.models[1]
    assert rms.estimable and rms.effect == "mean difference (m)"
    d = rms.comparison("scheme", "active_safety", "hsc")
    sign = 1 if d["level_a"] == "active_safety" else -1
    assert 0.1 < sign * d["effect"] < 0.5  # the data put Active Safety 0.3 m higher


def test_html_stars_follow_the_p_values(ch2_report):
    text = ch2_report.html.read_text()
    rows = re.findall(r"<tr><td>[^<]*</td><td>[^<]*</td><td>[^<]* vs [^<]*</td>(.*?)</tr>", text)
    # 2 main-effect families of 3 pairs + 2 x 3 within-level families of 3, for each of 3 models
    assert len(rows) == 3 * (6 + 18)
    assert sum(html.unescape(r).count("***") for r in rows) >= 1  # the 0.3 m RMS difference
    for row in rows:
        cells = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        p_adj, stars = cells[-2], cells[-1]
        if p_adj == "–":
            assert stars == ""
        elif p_adj == "< .001":
            assert stars == "***"
        else:
            assert stars == significance_stars(float("0" + p_adj))


def test_html_references_every_figure_and_files_exist(ch2_report):
    text = ch2_report.html.read_text()
    names = set(ch2_report.figures)
    assert {"fig2_4_hits", "fig2_5_hits_grouped", "fig2_6_trajectories", "fig2_7_rms_lateral_deviation",
            "fig2_8_rms_lateral_deviation_grouped", "fig2_9_approach_distance",
            "fig2_10_approach_distance_grouped"} <= names
    for name, (png, svg) in ch2_report.figures.items():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and svg.read_text().lstrip().startswith("<?xml")
        assert f'id="{name}"' in text and f'href="#{name}"' in text and f"figures/{name}.svg" in text
    assert text.count("data:image/png;base64,") == len(names)
    assert '<a href="#tables">' in text and "(m)" in text and "(%)" in text
    csv = pd.read_csv(ch2_report.obstacles_csv)
    assert ch2_report.obstacles_csv.name == "obstacles.csv" and len(csv) == 4 * 60 + 3


def test_ch3_report(ch3_report):
    text = ch3_report.html.read_text()
    rows = {r[0]: r for r in _cells(text, "table-3-hits")}
    # intended / manual, idle, adversarial columns (3 each with published), then All
    assert rows["Coupled Low"][1:3] == ["4/16", "25.0"] and rows["Coupled Low"][3] == "29/128 (22.7 %)"
    assert rows["Manual"][1:4] == ["10/16", "62.5", "76/128 (59.4 %)"] and rows["Manual"][4] == "–"
    assert rows["Manual"][10:12] == ["10/16", "62.5"]
    assert rows["Coupled Low"][10:13] == ["4/20", "20.0", "34/144 (23.6 %)"]
    assert rows["Coupled High"][4:6] == ["2/2", "100.0"] and rows["Coupled Low"][7:9] == ["0/2", "0.0"]
    poisson = ch3_report.models[0]
    assert poisson.model.startswith("Poisson") and poisson.effect == "rate ratio" and poisson.estimable
    assert poisson.tests[0]["kind"] == "chi2" and poisson.adjustment == "bonferroni"
    assert poisson.tests[0]["df1"] == 3 and any("no events" in w for w in poisson.warnings)
    # Decoupled with Feedback has no hits: the test without it has 2 df, as the spec's chi2(2)
    reduced = ch3_report.models[1]
    assert reduced.title.endswith("without Decoupled with Feedback (no hits)") and reduced.tests[0]["df1"] == 2
    rr = reduced.comparison("scheme", "manual", "coupled_high")
    assert (rr["effect"] if rr["level_a"] == "manual" else 1 / rr["effect"]) == pytest.approx(10.0, rel=1e-6)
    control = next(m for m in ch3_report.models if m.title == "Survey rating: perceived_control")
    # 4 participants per shared scheme rate 4,5,4,5 / 3,4,3,4 / 1,2,1,2: one-way ANOVA F(2, 9)
    test = control.tests[0]
    assert (test["df1"], test["df2"]) == (2, 9) and test["p"] < 0.001
    diff = control.comparison("scheme", "coupled_low", "decoupled")
    assert abs(diff["effect"]) == pytest.approx(3.0) and control.effect == "mean difference (points 1-5)"
    trust = next(m for m in ch3_report.models if m.title == "Survey rating: trust")
    assert not trust.estimable and "equal" in trust.reason  # everyone rated 3
    survey = {r[0]: r for r in _cells(text, "table-3-survey")}
    assert survey["Decoupled with Feedback"][1:4] == ["1.50", "0.29", "4"]
    idle = ch3_report.models[2]  # one idle row per participant, 2 per scheme, all Coupled Low rows 0
    assert idle.title == "Obstacle Hits, idle automation"
    torque = next(m for m in ch3_report.models if m.title.startswith("Peak Driver Torque"))
    assert torque.effect == "mean difference (N m)"
    angle = next(m for m in ch3_report.models if m.title.startswith("Peak Steering Angle"))
    assert angle.effect == "mean difference (deg)"
    for name in ("fig3_8_trajectories", "fig3_9_hits", "fig3_10_excursion", "fig3_11_steering_torque",
                 "fig3_12_steering", "fig3_13_torque_lag"):
        assert name in ch3_report.figures and f'id="{name}"' in text
    # written into the study directory: its own obstacles.csv is left alone
    assert ch3_report.obstacles_csv.name == "report_obstacles.csv"
    assert "peak_steering_angle_deg" in pd.read_csv(ch3_report.obstacles_csv).columns


def test_encounter_traces_give_the_logged_offsets(tmp_path):
    d = make_ch3(tmp_path / "s", survey=False)
    study = report.load_study(d)
    enc, notes = report.encounter_traces(study, max_per_cell=3)
    # 4 intended/manual cells of 16 obstacles capped at 3, and idle / adversarial cells of 2 each
    assert not notes and len(enc) == 4 * 3 + 3 * 2 * 2
    e = enc[0]
    k = np.argmin(np.abs(e.station))
    assert e.offset[k] == pytest.approx(1.0)  # -2 m lane + 3 m evasion at the obstacle
    assert e.signals["steering_angle"].max() == pytest.approx(math.degrees(0.5), rel=1e-3)


def test_trajectories_from_x_y_and_the_track_of_the_metadata(tmp_path):
    """A log with only x and y (e.g. another simulator's): station and offset from the track."""
    from sharedsteer.road.tracks import chapter2_track

    line = chapter2_track().centerline
    d = tmp_path / "xy"
    path = d / "logs" / "P01-hsc.parquet"
    _write_log(path, [150.0], channels=False)
    table = pq.read_table(path)
    st, n = table["station"].to_numpy(), table["lateral_offset"].to_numpy()
    x, y = line.to_cartesian(st, n)
    table = pa.table({"time": table["time"], "x": x, "y": y}).replace_schema_metadata(table.schema.metadata)
    pq.write_table(table, path)
    rows = [{"run_id": "P01-hsc", "participant": "P01", "scheme": "hsc", "obstacle_index": 0, "fault": "none",
             "hit": 0, "rms_lateral_deviation": 2.0, "approach_distance": 15.0}]
    _finish(d, 2, rows, [{"run_id": "P01-hsc", "participant": "P01", "scheme": "hsc", "log": "logs/P01-hsc.parquet"}])
    enc, notes = report.encounter_traces(report.load_study(d))
    assert not notes and len(enc) == 1
    k = np.argmin(np.abs(enc[0].station - 5.0))
    assert enc[0].offset[k] == pytest.approx(3.0, abs=1e-3)


def test_driver_setpoint_estimated_when_the_log_lacks_it(tmp_path):
    """A person's log has theta_S and theta_A only: theta_H comes from eq. 3.5 with Table 3.1."""
    from sharedsteer.analysis.interaction import estimate_driver_setpoint
    from sharedsteer.models.steering import TABLE_3_1

    d = make_ch3(tmp_path / "s", survey=False)
    path = d / "logs" / "CH0-T01.parquet"
    table = pq.read_table(path)
    keep = [c for c in table.column_names if c not in ("driver_setpoint", "driver_torque", "automation_torque")]
    pq.write_table(table.select(keep), path)
    study = report.load_study(d)
    study = dataclasses.replace(study, obstacles=study.obstacles[study.obstacles["run_id"] == "CH0-T01"])
    enc, notes = report.encounter_traces(study, max_per_cell=1)
    assert not notes and len(enc) == 1
    p = TABLE_3_1["coupled_high"]
    t = table["time"].to_numpy()
    est = estimate_driver_setpoint(t, table["steering_angle"].to_numpy(), table["automation_setpoint"].to_numpy(),
                                   automation_stiffness=p.automation_stiffness, arm_stiffness=p.arm_stiffness,
                                   arm_damping=p.arm_damping, inertia=p.inertia,
                                   centering_stiffness=p.centering_stiffness)
    t_pass = OBSTACLE_STATIONS[0] / 10.0
    expected = np.degrees(np.interp(t_pass + enc[0].time, t, est["driver_setpoint"]))
    np.testing.assert_allclose(enc[0].signals["driver_setpoint"], expected, rtol=1e-9, atol=1e-9)
    assert "driver_torque" in enc[0].signals and "automation_torque" in enc[0].signals


def make_one_participant(d):
    """Chapter 2 with one participant and no hits: nothing is estimable; the log is missing."""
    rows = [{"run_id": "P01-x", "participant": "P01", "scheme": s, "obstacle_index": i, "fault": f, "hit": 0,
             "rms_lateral_deviation": 2.0 + 0.1 * i, "approach_distance": 10.0 + i}
            for s in report.CH2_SHARED for i, f in enumerate(("none", "human", "automation"))]
    return _finish(d, 2, rows, [{"run_id": "P01-x", "participant": "P01", "scheme": "hsc",
                                 "log": "logs/none.parquet"}])


def test_other_schemes_count_as_control_sharing(tmp_path):
    d = make_one_participant(tmp_path / "one")
    obs = pd.read_csv(d / "obstacles.csv")
    extra = obs[obs["scheme"] == "hsc"].assign(scheme="adaptive_hsc", hit=[1, 0, 0])
    pd.concat([obs, extra]).to_csv(d / "obstacles.csv", index=False)
    tables = {t.id: t for t in report.study_tables(report.load_study(d))}
    rows = {r[0]: r for r in tables["table-2-2"].rows}
    assert list(rows)[-2:] == ["Adaptive Haptic Shared Control", "All control conditions"]
    assert rows["Adaptive Haptic Shared Control"][1:4] == ("1/1", "100.0", "–")  # nothing published
    assert "table-2-3" not in tables  # no baseline scheme in this study


def test_not_estimable_with_one_participant_and_no_hits(tmp_path):
    d = make_one_participant(tmp_path / "one")
    (d / "summary.json").write_text(json.dumps({"study": "one", "chapter": 2, "trials": {"completed": 1, "failed": 2}}))
    res = report.build_report(d, tmp_path / "out" / "r.html")
    assert res.notes[0].startswith("trials not completed (2 failed)")
    assert not any(m.estimable for m in res.models)
    assert "no hits" in res.models[0].reason or "participant" in res.models[0].reason
    text = res.html.read_text()
    assert text.count("not estimable:") >= 3
    assert any("trajectories" in n for n in res.notes)  # the missing log is a note, not a crash
    assert "fig2_4_hits" in res.figures and "fig2_6_trajectories" not in res.figures


def test_fit_model_reasons():
    df = pd.DataFrame({"participant": ["a", "b", "a", "b"], "scheme": ["x", "x", "y", "y"], "hit": [0, 0, 0, 0]})
    assert "no hits" in report.fit_model("glmm", df, "hit", ["scheme"], title="t").reason
    assert "single level" in report.fit_model("glmm", df[df.scheme == "x"], "hit", ["scheme"], title="t").reason
    one = df.assign(participant="a", hit=[0, 1, 1, 0])
    assert "1 participant" in report.fit_model("glmm", one, "hit", ["scheme"], title="t").reason
    # an empty cell of scheme x fault: main effects only, said in the warnings
    rng = np.random.default_rng(3)
    cells = [(s, f) for s in ("a", "b") for f in ("none", "human") if (s, f) != ("b", "human")]
    two = pd.DataFrame([{"participant": f"P{i}", "scheme": s, "fault": f, "y": rng.normal() + (s == "b")}
                        for i in range(4) for s, f in cells for _ in range(3)])
    m = report.fit_model("lmm", two, "y", ["scheme", "fault"], title="t")
    assert m.estimable and m.formula == "y ~ scheme + fault" and m.warnings[0].startswith("interaction left out")
    assert {t["term"] for t in m.tests} == {"scheme", "fault"} and not m.simple_effects
    with pytest.raises(InputError, match="kind"):
        report.fit_model("ols", df, "hit", ["scheme"], title="t")


def test_a_separated_fit_shows_likelihood_ratio_tests_beside_the_wald_ones(tmp_path):
    # scheme "never" hits none of 60 obstacles, "often" 30 of 60: the Wald test of a separated
    # cell cannot reject (estimate and standard error diverge together); the likelihood ratio can
    rows = [{"participant": f"P{i}", "scheme": s, "hit": int(s == "often" and k < 5)}
            for i in range(6) for s in ("never", "often") for k in range(10)]
    df = pd.DataFrame(rows)
    m = report.fit_model("glmm", df, "hit", ["scheme"], title="t")
    assert m.estimable and any("separat" in w for w in m.warnings)
    (t,) = m.tests
    assert t["p"] > 0.05 and t["p_lr"] < 1e-6
    # the LR statistic against a hand-written one: the random intercept is at its boundary (no
    # between-participant variance, every participant the same), so the GLMM is the logistic
    # regression and 2 (ll_full - ll_null) with ll_full -> 60 log(1/2) and ll_null = 120 log(1/4) ...
    p_hit = 30 / 120
    ll_null = 30 * math.log(p_hit) + 90 * math.log(1 - p_hit)
    ll_full = 60 * math.log(0.5)
    assert t["statistic_lr"] == pytest.approx(2 * (ll_full - ll_null), rel=1e-3)
    (pair,) = m.pairwise
    assert pair["p_adjusted_lr"] == pytest.approx(t["p_lr"], rel=1e-6)  # one comparison: no correction
    # a fit without separation has no such columns
    mixed = df.assign(hit=[int(k < (3 if s == "never" else 6)) for s, k in
                           zip(df["scheme"], list(range(10)) * 12)])
    assert "p_lr" not in report.fit_model("glmm", mixed, "hit", ["scheme"], title="t").tests[0]


def test_bad_inputs_give_clear_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        report.load_study(tmp_path / "nowhere")
    d = tmp_path / "s"
    d.mkdir()
    with pytest.raises(InputError, match="no summary.json"):
        report.load_study(d)
    (d / "summary.json").write_text(json.dumps({"study": "x", "chapter": 2}))
    with pytest.raises(InputError, match="no obstacles.csv"):
        report.load_study(d)
    pd.DataFrame({"run_id": ["a"], "participant": ["P"], "scheme": ["hsc"], "obstacle_index": [0], "hit": [0],
                  "fault": ["none"], "approach_distance": [1.0]}).to_csv(d / "obstacles.csv", index=False)
    with pytest.raises(InputError, match="missing column.*rms_lateral_deviation"):
        report.load_study(d)
    cols = ["run_id", "participant", "scheme", "obstacle_index", "hit", "fault", "rms_lateral_deviation",
            "approach_distance"]
    pd.DataFrame(columns=cols).to_csv(d / "obstacles.csv", index=False)
    with pytest.raises(InputError, match="no obstacle rows"):
        report.load_study(d)
    (d / "summary.json").write_text(json.dumps({"study": "x", "chapter": 4}))
    with pytest.raises(InputError, match="chapter"):
        report.load_study(d)
    (d / "summary.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        report.load_study(d)


def test_cli_report(tmp_path, capsys):
    from sharedsteer.cli.main import main

    d = make_one_participant(tmp_path / "s")  # the CLI, not the models, is under test here
    out = tmp_path / "r" / "report.html"
    assert main(["study", "report", str(d), "--out", str(out), "--no-trajectories"]) == 0
    assert out.exists() and "report.html" in capsys.readouterr().out
    assert main(["study", "report", str(d), "--out", str(out), "--no-trajectories", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["html"] == str(out) and set(printed["figures"]) >= {"fig2_4_hits"}
    assert main(["study", "report", str(tmp_path / "missing"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sharedsteer: error:") and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------------------------
# equivalence: the report of fixed study directories, parsed, against a recorded snapshot
#
# The snapshot (tests/studies/data/report_snapshot.json) was recorded from the f-string report of
# `sharedsteer.analysis.report` before it moved to `sharedsteer.studies.report` (issue 17). The
# markup may change; the text of every heading, paragraph, list item and caption, every table
# cell (with its span), every link and id, the model numbers, the tables and the per-obstacle CSV
# may not. Rewrite it only on purpose: SHAREDSTEER_WRITE_SNAPSHOT=1 pytest -k snapshot.

SNAPSHOT = Path(__file__).resolve().parent / "data" / "report_snapshot.json"
_BLOCKS = {"title", "h1", "h2", "h3", "p", "li", "figcaption", "th", "td"}


class _PageText(HTMLParser):
    """An HTML page as an ordered list of blocks: ``[tag, text]``, ``["table", rows]`` with rows of
    ``[tag, colspan, rowspan, text]``, ``["id", value]``, ``["href", target]``, ``["img", alt]``."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.blocks, self._open, self._tables = [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.blocks.append(["id", a["id"]])
        if tag == "a" and a.get("href"):
            self.blocks.append(["href", a["href"]])
        if tag == "img":
            self.blocks.append(["img", a.get("alt", "")])
        if tag == "table":
            self._tables.append([])
        elif tag == "tr" and self._tables:
            self._tables[-1].append([])
        if tag in _BLOCKS:
            self._open.append([tag, [], a.get("colspan", "1"), a.get("rowspan", "1")])

    def handle_endtag(self, tag):
        if tag == "table" and self._tables:
            self.blocks.append(["table", [r for r in self._tables.pop() if r]])
        if tag in _BLOCKS and self._open and self._open[-1][0] == tag:
            name, parts, colspan, rowspan = self._open.pop()
            text = re.sub(r"\s+", " ", "".join(parts)).strip()
            if name in ("th", "td") and self._tables and self._tables[-1]:
                self._tables[-1][-1].append([name, colspan, rowspan, text])
            else:
                self.blocks.append([name, text])

    def handle_data(self, data):
        if self._open:
            self._open[-1][1].append(data)


def _page(path, replace):
    text = Path(path).read_text(encoding="utf-8")
    for old, new in replace.items():
        text = text.replace(old, new)
    text = re.sub(r"\d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC", "[time]", text)
    parser = _PageText()
    parser.feed(text)
    parser.close()
    return parser.blocks


def _report_snapshot(res, study_dir):
    import sharedsteer

    # paths differ between machines and trees: the study, the output and the package directory
    replace = {str(study_dir): "[study]", str(res.html.parent): "[out]",
               str(Path(sharedsteer.__file__).parent): "[package]"}
    snap = {"report": _page(res.html, replace), "figures": sorted(res.figures), "notes": list(res.notes),
            "tables": [dataclasses.asdict(t) for t in res.tables],
            "models": [dataclasses.asdict(m) for m in res.models],
            "obstacles_csv": res.obstacles_csv.read_text().splitlines()}
    if res.validation is not None:
        snap["validation"] = _page(res.validation, replace)
        snap["validation_json"] = json.loads((res.validation.parent / "validation.json").read_text())
    text = json.dumps(snap, default=list)  # tuples as lists, as the file holds them
    for old, new in replace.items():
        text = text.replace(json.dumps(old)[1:-1], new)
    return json.loads(text)


POWER = {"study": "ch2", "chapter": 2, "design": "within", "replications": 4, "method": "pool",
         "pool": {"participants": 6, "dir": "[pool]"}, "alpha": 0.05, "size_unit": "participants",
         "sizes": [4, 8], "null_design": {"kind": "no scheme effect", "scheme": "hsc"},
         "power": [{"model": "Obstacle Hits (shared conditions)", "effect": "Obstacle Hits (shared conditions): scheme",
                    "kind": "test", "smallest_size_80": 8, "smallest_size_90": None,
                    "by_size": [{"size": 4, "rate": 0.5, "ci_low": 0.07, "ci_high": 0.93, "failed": 1},
                                {"size": 8, "rate": 1.0, "ci_low": 0.4, "ci_high": 1.0, "failed": 0}]}],
         "type1": [{"effect": "Obstacle Hits (shared conditions): scheme", "anticonservative": False,
                    "by_size": [{"size": 4, "rate": 0.0, "ci_low": 0.0, "ci_high": 0.6, "failed": 0},
                                {"size": 8, "rate": 0.25, "ci_low": 0.01, "ci_high": 0.81, "failed": 2}]}]}


def _all_snapshots(ch2_report, ch3_report, tmp_path):
    from sharedsteer.studies.power_report import write_power_outputs

    snap = {"ch2": _report_snapshot(ch2_report, _study_dir_of(ch2_report)),
            "ch3": _report_snapshot(ch3_report, ch3_report.html.parent)}
    # a study without logs holding a power analysis: the power section, and power.html itself
    d = make_ch2(tmp_path / "with_power", logs=False)
    (d / "power").mkdir()
    _jp, power_html, _png = write_power_outputs(POWER, d / "power")
    res = report.build_report(d, tmp_path / "out" / "report.html", trajectories=False, published=False)
    snap["power_section"] = _report_snapshot(res, d)
    snap["power_page"] = _page(power_html, {str(d): "[study]"})
    return snap


def _study_dir_of(res):
    return Path(re.search(r"Study directory <code>([^<]*)</code>", res.html.read_text()).group(1))


def _numeric_stack_is_pinned() -> bool:
    """Whether numpy, scipy, statsmodels, pandas and patsy are the versions of requirements.lock,
    the ones the snapshot was recorded with (`make test`; `make test-lowest` installs others)."""
    import importlib.metadata

    lock = Path(__file__).resolve().parents[2] / "requirements.lock"
    pins = dict(line.split("==", 1) for line in lock.read_text().splitlines() if "==" in line and not line.startswith("#"))
    stack = ("numpy", "scipy", "statsmodels", "pandas", "patsy")
    return all(pins.get(n, "").strip() == importlib.metadata.version(n) for n in stack)


def test_report_matches_the_recorded_snapshot(ch2_report, ch3_report, tmp_path, same_json_tree):
    if not _numeric_stack_is_pinned() and os.environ.get("SHAREDSTEER_WRITE_SNAPSHOT") != "1":
        # the fits' last digits (and a separated GLMM's statistic by about 1 %) move with the
        # optimizer versions: the equivalence of the move is checked where it was recorded
        pytest.skip("the report snapshot was recorded with the versions of requirements.lock; this "
                    "environment has others (make test-lowest)")
    snap = _all_snapshots(ch2_report, ch3_report, tmp_path)
    if os.environ.get("SHAREDSTEER_WRITE_SNAPSHOT") == "1":
        SNAPSHOT.parent.mkdir(parents=True, exist_ok=True)
        SNAPSHOT.write_text(json.dumps(snap, indent=0, allow_nan=True) + "\n")
        pytest.skip(f"snapshot written to {SNAPSHOT}")
    recorded = json.loads(SNAPSHOT.read_text())
    # the snapshot is not vacuous: it holds the cells the tests above check by hand
    blocks = recorded["ch2"]["report"]
    table_2_2 = blocks[blocks.index(["id", "table-2-2"]) + 2]
    assert table_2_2[0] == "table" and ["td", "1", "1", "3/198 (1.5 %)"] in table_2_2[1][2]  # Active Safety row
    assert sum(b[0] == "table" for b in recorded["ch3"]["validation"]) == 4
    same_json_tree(snap, recorded, rel=1e-9, abs_=1e-12, where="snapshot")


def test_the_templates_are_package_data():
    """A wheel holds every template and stylesheet (pyproject package-data), or reports fail."""
    import fnmatch
    import tomllib

    root = Path(report.__file__).resolve().parents[4]
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["sharedsteer"]
    package = root / "src" / "sharedsteer"
    files = [f.relative_to(package).as_posix() for f in (package / "studies" / "templates").iterdir()]
    assert {"page.html.j2", "report.html.j2", "style.css"} <= {Path(f).name for f in files}
    assert [f for f in files if not any(fnmatch.fnmatch(f, p) for p in patterns)] == []


def test_values_are_escaped_in_the_page(tmp_path):
    """A study name or note with markup shows as text: the template autoescapes every value."""
    d = make_one_participant(tmp_path / "one")
    evil = "<script>alert('x')</script> & co"
    (d / "summary.json").write_text(json.dumps({"study": evil, "chapter": 2, "trials": {"completed": 1}}))
    res = report.build_report(d, tmp_path / "out" / "r.html", trajectories=False, published=False)
    text = res.html.read_text()
    shown = "&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; co"
    assert "<script>" not in text and f"<title>Study report: {shown}</title>" in text
    assert _page(res.html, {})[1] == ["h1", f"Study report: {evil} (Chapter 2 analysis)"]  # read back as text


def test_the_old_import_path_warns_and_keeps_analysis_below_studies():
    """``sharedsteer.analysis.report`` is a deprecated alias that imports ``studies/`` only on use."""
    import subprocess
    import sys

    code = ("import sys, warnings\n"
            "import sharedsteer.analysis.report as old\n"
            "assert not [m for m in sys.modules if m.startswith('sharedsteer.studies')], 'studies imported'\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    from sharedsteer.analysis.report import build_report, load_study\n"
            "import sharedsteer.studies.report as new\n"
            "assert build_report is new.build_report and load_study is new.load_study\n"
            "assert [x.category.__name__ for x in w] == ['DeprecationWarning'] * 2, w\n"
            "assert 'sharedsteer.studies.report.build_report' in str(w[0].message)\n"
            "try:\n"
            "    old.no_such_name\n"
            "except AttributeError as exc:\n"
            "    print('refused:', exc)\n")
    env = {**os.environ, "PYTHONPATH": str(Path(report.__file__).resolve().parents[3])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "refused: module 'sharedsteer.analysis.report' has no attribute 'no_such_name'" in done.stdout


def test_old_british_spellings_of_the_report_names_still_resolve():
    import sharedsteer.analysis.report as old
    from sharedsteer.studies import report

    with pytest.warns(DeprecationWarning, match="studies.report.BEHAVIORS"):
        assert old.BEHAVIOURS is report.BEHAVIORS
    with pytest.warns(DeprecationWarning, match="studies.report.BEHAVIOR_LABELS"):
        assert old.BEHAVIOUR_LABELS is report.BEHAVIOR_LABELS
