"""The published-results files: complete (every metric of issue 14) and consistent with themselves,
with the numbers the text states in its prose, and with the study protocols' denominators."""

from __future__ import annotations

import itertools

import pytest

from sharedsteer.studies import published
from sharedsteer.studies.protocol import load_study
from sharedsteer.studies.published import Condition, load_published

SHARED2 = ("active_safety", "hsc", "autopilot")
FAULTS = ("none", "human", "automation")
CH3 = ("manual", "coupled_low", "coupled_high", "decoupled")

ISSUE_METRICS = {  # issue 14, Deliver 4
    2: {"hit_rate", "rms_lateral_deviation", "approach_distance"},
    3: {"hit_rate", "peak_excursion", "excursion_time", "take_over_time", "peak_steering_angle",
        "peak_driver_setpoint", "peak_driver_torque", "driver_lag"},
}
STATED_BESIDE = {3: {"peak_automation_torque"}}  # numbers the spec states about its data outside 3.3


def _cond(chapter, schemes, levels):
    as_tuple = (lambda v: (v,) if isinstance(v, str) else tuple(v))
    return Condition(published.FACTORS[chapter], as_tuple(schemes), as_tuple(levels))


def _value(chapter, metric, schemes, levels):
    v = load_published(chapter).find(metric, _cond(chapter, schemes, levels))
    assert v is not None, (metric, schemes, levels)
    return v


@pytest.mark.parametrize("chapter", [2, 3])
def test_every_metric_of_the_issue_is_published_or_declared_unpublished(chapter):
    pub = load_published(chapter)
    named = {v.metric for v in pub.values} | {u.metric for u in pub.unpublished}
    assert named == ISSUE_METRICS[chapter] | STATED_BESIDE.get(chapter, set())
    assert {u.metric for u in pub.unpublished} == ({"take_over_time"} if chapter == 3 else set())


def test_chapter_2_has_every_cell_and_marginal_of_tables_2_2_to_2_5():
    pub = load_published(2)
    rows = [*SHARED2, list(SHARED2)]
    cols = [*FAULTS, list(FAULTS)]
    for metric in ("hit_rate", "rms_lateral_deviation", "approach_distance"):
        for s, f in itertools.product(rows, cols):
            assert pub.find(metric, _cond(2, s, f)) is not None, (metric, s, f)
        for s in ("manual", "automatic"):
            assert _value(2, metric, s, "none").role == ("calibrated" if s == "manual" else "predicted")
    assert len(pub.values) == 3 * 16 + 6 + 2 * 2  # Tables 2.2/2.4/2.5 grids, Table 2.3, the baselines


def test_chapter_3_has_every_scheme_of_each_metric():
    pub = load_published(3)
    for metric in ISSUE_METRICS[3] - {"take_over_time", "hit_rate"}:
        schemes = {v.condition.schemes[0] for v in pub.values if v.metric == metric}
        # Excursion Time needs automation (3.2.7): no Manual Driving value
        assert schemes == set(CH3) - ({"manual"} if metric == "excursion_time" else set()), metric
    for b in ("idle", "adversarial"):
        assert {v.condition.schemes[0] for v in pub.values if v.condition.levels == (b,)} == set(CH3[1:])
    for v in pub.values:
        assert v.role == ("calibrated" if v.condition.schemes == ("manual",) else "predicted")
    # 3.2.5: the mean peak automation torque of Coupled Low, the load of Fig. 3.4 and of the arm fit
    from sharedsteer.models.arm import TABLE_3_1_LOAD_TORQUE
    assert _value(3, "peak_automation_torque", "coupled_low", "intended").value == TABLE_3_1_LOAD_TORQUE["coupled_low"]


@pytest.mark.parametrize("chapter", [2, 3])
def test_hit_percentages_match_the_counts(chapter):
    for v in load_published(chapter).values:
        if v.metric == "hit_rate":
            assert 0 <= v.hits <= v.obstacles
            assert v.value == pytest.approx(100.0 * v.hits / v.obstacles, abs=0.05 + 1e-9), v


def test_chapter_2_marginal_counts_are_the_sums_of_their_cells():
    pub = load_published(2)
    for v in pub.values:
        if v.metric != "hit_rate" or len(v.condition.cells) == 1:
            continue
        cells = [pub.find("hit_rate", Condition("fault", (s,), (f,))) for s, f in v.condition.cells]
        assert sum(c.hits for c in cells) == v.hits and sum(c.obstacles for c in cells) == v.obstacles, v


def test_chapter_2_marginal_means_are_unweighted_means_of_their_cells():
    pub = load_published(2)
    for v in pub.values:
        if v.metric == "hit_rate" or len(v.condition.cells) == 1:
            continue
        cells = [pub.find(v.metric, Condition("fault", (s,), (f,))).value for s, f in v.condition.cells]
        assert v.value == pytest.approx(sum(cells) / len(cells), abs=0.0101), v  # model means, rounded


def test_the_prose_of_2_3_1_agrees_with_the_tables():
    # percentages written out in the text of 2.3.1, transcribed apart from the tables
    prose = {("hsc", "human"): 4.5, ("autopilot", "human"): 6.1, ("active_safety", "human"): 28.8,
             ("hsc", "automation"): 3.0, ("autopilot", "automation"): 1.5, ("active_safety", "automation"): 0.0,
             ("active_safety", FAULTS): 6.7, ("hsc", FAULTS): 1.8, (SHARED2, "human"): 13.1,
             (SHARED2, "automation"): 1.5, (SHARED2, "none"): 1.5, ("manual", ("none", "human")): 20.0,
             ("automatic", ("none", "automation")): 20.0, ("manual", "human"): 100.0,
             ("automatic", "automation"): 100.0}
    for (s, f), pct in prose.items():
        assert _value(2, "hit_rate", s, f).value == pct


def test_the_prose_of_3_3_agrees_with_the_data():
    counts = {("manual", "manual"): 76, ("coupled_low", "intended"): 29, ("coupled_high", "intended"): 6,
              ("decoupled", "intended"): 0, ("coupled_low", "idle"): 2, ("coupled_high", "idle"): 4,
              ("decoupled", "idle"): 6, ("coupled_low", "adversarial"): 3, ("coupled_high", "adversarial"): 7,
              ("decoupled", "adversarial"): 8}
    for (s, b), h in counts.items():
        assert _value(3, "hit_rate", s, b).hits == h
    assert _value(3, "peak_steering_angle", "decoupled", "intended").value == 41.01
    assert _value(3, "peak_driver_setpoint", "manual", "manual").value == 112.71
    assert _value(3, "driver_lag", "coupled_high", "intended").value == 0.14


def _published_value(pub, metric, cond):
    """The printed value, or one derived from the printed cells (pooled hits, unweighted means)."""
    v = pub.find(metric, cond)
    if v is not None:
        return v.value
    cells = [pub.find(metric, Condition(cond.factor, (s,), (lv,))) for s, lv in cond.cells]
    assert all(cells), (metric, cond)
    if metric == "hit_rate":
        return 100.0 * sum(c.hits for c in cells) / sum(c.obstacles for c in cells)
    return sum(c.value for c in cells) / len(cells)


@pytest.mark.parametrize("chapter", [2, 3])
def test_every_published_direction_agrees_with_the_published_values(chapter):
    pub = load_published(chapter)
    assert pub.differences
    for d in pub.differences:
        assert _published_value(pub, d.metric, d.larger) > _published_value(pub, d.metric, d.smaller), d
        assert (d.p is not None) == (d.significance == "significant")


def test_the_denominators_are_the_protocols():
    ch2 = load_study("ch2")
    sched = ch2.run_obstacle_schedule
    runs = ch2.participants * ch2.conditions[0].repetitions
    per_fault = {"none": sched["count"] - sched["hidden_from_human"] - sched["hidden_from_automation"],
                 "human": sched["hidden_from_human"], "automation": sched["hidden_from_automation"]}
    for s in SHARED2:
        for f in FAULTS:
            assert _value(2, "hit_rate", s, f).obstacles == runs * per_fault[f]
    ch3 = load_study("ch3")
    group = ch3.participants // len(ch3.conditions)
    for s in CH3:
        level = "manual" if s == "manual" else "intended"
        assert _value(3, "hit_rate", s, level).obstacles == group * sum(ch3.formal_obstacles)
    for s in CH3[1:]:
        for b in ch3.fault_behaviors:
            assert _value(3, "hit_rate", s, b).obstacles == group // len(ch3.fault_behaviors)


def test_the_report_views_are_the_built_in_files():
    assert published.published_hits(2, "active_safety", "human") == (19, 66)
    assert published.published_hits(2, "manual", "none") == (0, 264)
    assert published.published_hits(3, "manual", "manual") == (76, 128)
    assert published.published_hits(3, "decoupled", "idle") == (6, 8)
    assert published.published_hits(2, "manual", "automation") is None
    assert published.CHAPTER3_MEANS["coupled_high"]["peak_driver_torque"] == 7.67
    assert "excursion_time" not in published.CHAPTER3_MEANS["manual"]
