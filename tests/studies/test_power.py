"""Power analysis: closed-form pools, null calibration, resampling vs fresh, executors agree."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sharedsteer.studies.results import StudyData
from sharedsteer.errors import InputError
from sharedsteer.studies import power as P

FAKE = "sharedsteer.studies._testing:fake_trial"

# a small between design run by the fake trial: Manual Driving (hit probability 0.3 per
# obstacle) against a coupled scheme with intended automation (0.05), four obstacles each
TWO_GROUPS = """
name = "two-groups"
chapter = 3
design = "between"
participants = 8
scenario = "ch3"
[randomization]
order = "randomized"
assignment = "balanced"
[[conditions]]
scheme = "coupled_low"
[[conditions]]
scheme = "manual"
[formal]
obstacles_per_trial = [2, 2]
[placement]
start_station = [0.0, 5000.0]
first_obstacle_distance = [150.0, 300.0]
obstacle_gap = [250.0, 400.0]
time_after_last_obstacle = 15.0
no_obstacle_duration = 20.0
[obstacle]
lateral_offset = -2.0
radius = 0.5
trigger = { rule = "time_to_collision", time_to_collision = 1.0, enter_from = "right" }
"""


def metric_pool(groups: dict, per_group: int, rows_per: int, rng, *, hits=None, icc_sd=0.0) -> P.Pool:
    """A Chapter 3 pool built from a synthetic metric table, no simulation.

    ``groups``: scheme -> peak_excursion mean (m); ``hits``: scheme -> hit (0/1) of every
    obstacle (default: no hits, so the hit models are not estimable and cost nothing).
    """
    rows = []
    for scheme, mean in groups.items():
        for i in range(per_group):
            pid = f"{scheme}-{i:02d}"
            b = rng.normal(0.0, icc_sd)
            for j in range(rows_per):
                rows.append({"run_id": f"{pid}-T{j:02d}", "participant": pid, "scheme": scheme, "obstacle_index": 0,
                             "automation_behavior": "manual" if scheme == "manual" else "intended",
                             "hit": int((hits or {}).get(scheme, 0)),
                             "peak_excursion": mean + b + rng.normal(0.0, 0.3)})
    obs = pd.DataFrame(rows)
    for m in ("excursion_time", "take_over_time", "peak_steering_angle", "peak_driver_setpoint",
              "peak_driver_torque", "driver_lag"):
        obs[m] = np.nan  # not measured: those models are "not estimable" at once
    study = StudyData(Path("."), "synthetic", 3, {}, obs, None, None, {})
    strata, excluded = P.pool_strata(study, "between")
    return P.Pool(study, "between", strata, excluded)


def summarise(pool, kind, sizes, reps, seed=0, null_scheme=None, alpha=0.05, separated="lr"):
    chunks = {}
    for n in sizes:
        lr = []
        res, fail = P.replicate_effects(pool, kind, n, range(reps), seed, null_scheme, separated=separated, lr_out=lr)
        chunks[f"{kind}-{n}"] = {"kind": kind, "size": n, "results": res, "failures": fail, "lr": lr}
    return P.power_summary(chunks, [kind], sizes, reps, alpha)[kind]


def row(rows, effect):
    return next(r for r in rows if r["effect"] == effect)


def test_a_deterministic_difference_has_power_one_and_always_hit_vs_never_hit_too(rng):
    # peak excursion 1 m vs 3 m with 0.3 m noise: every replicated study detects it (closed form:
    # the t statistic is ~ 2 m / (0.3 m sqrt(2 / 12)) > 20). One scheme always hits and the other
    # never: the Poisson fit is separated, its Wald test cannot reject, and the likelihood-ratio
    # test it falls back to has the closed form 2 sum y log(2) = 2 * 12 obstacles * log 2 = 16.6
    # (p = 5e-5) for 3 participants per group with 4 obstacles each: power 1
    pool = metric_pool({"coupled_low": 1.0, "manual": 3.0}, 10, 4, rng, hits={"manual": 1})
    rows = summarise(pool, "power", [3], 6)
    lmm = row(rows, "Peak Excursion (intended automation / Manual Driving): scheme")
    assert [p["rate"] for p in lmm["by_size"]] == [1.0]
    assert lmm["smallest_size_80"] == 3 and lmm["smallest_size_90"] == 3
    assert lmm["by_size"][0]["ci_low"] == pytest.approx(0.025 ** (1 / 6), rel=1e-9)  # Clopper-Pearson, 6 of 6
    assert lmm["by_size"][0]["likelihood_ratio"] == 0
    hits = row(rows, "Obstacle Hits, intended automation / Manual Driving: scheme")
    assert [(p["rate"], p["failed"], p["likelihood_ratio"]) for p in hits["by_size"]] == [(1.0, 0, 6)]
    assert hits["smallest_size_80"] == 3
    pair = row(rows, "Obstacle Hits, intended automation / Manual Driving: scheme coupled_low vs manual")
    assert [p["rate"] for p in pair["by_size"]] == [1.0]  # the Bonferroni family of one pair
    # with the spec's Wald tests only, every separated fit is a counted failure instead
    rows = summarise(pool, "power", [3], 6, separated="fail")
    hits = row(rows, "Obstacle Hits, intended automation / Manual Driving: scheme")
    assert all(p["failed"] == 6 and p["rejected"] == 0 for p in hits["by_size"])
    assert "separation" in next(iter(hits["by_size"][0]["failure_reasons"]))
    with pytest.raises(InputError, match="--separated"):
        P.study_effects(pool.study, separated="wald")


def test_separated_fail_mode_makes_no_likelihood_ratio_refits(rng, monkeypatch):
    # the report offers LR tests beside the Wald ones for a separated fit; a caller that counts
    # separated fits as failed (--separated fail) would discard them, so none may be computed
    from sharedsteer.analysis.modelfit import ModelFit

    pool = metric_pool({"coupled_low": 1.0, "manual": 3.0}, 4, 4, rng, hits={"manual": 1})
    calls = []
    original = ModelFit.likelihood_ratio
    monkeypatch.setattr(ModelFit, "likelihood_ratio", lambda self, *a, **k: calls.append(a) or original(self, *a, **k))
    failed = P.study_effects(pool.study, separated="fail")
    assert calls == []
    assert failed["Obstacle Hits, intended automation / Manual Driving: scheme"]["failed"] is True
    tested = P.study_effects(pool.study, separated="lr")  # and the LR mode does refit
    assert calls and tested["Obstacle Hits, intended automation / Manual Driving: scheme"]["lr"] is True


def test_the_null_design_rejects_at_alpha(rng):
    # two groups drawn from one group's pool: the scheme has no effect by construction
    pool = metric_pool({"coupled_low": 2.0, "manual": 1.0}, 40, 3, rng)
    rows = summarise(pool, "null", [10], 120, null_scheme="coupled_low")
    t1 = row(rows, "Peak Excursion (intended automation / Manual Driving): scheme")
    p = t1["by_size"][0]
    assert p["ci_low"] <= 0.05 <= p["ci_high"], p
    assert not t1["anticonservative"]
    assert set(t1) >= {"effect", "model", "kind", "by_size", "anticonservative"}


def test_the_null_design_of_a_within_study_permutes_scheme_labels_within_participants(rng):
    rows = []
    for i in range(6):
        for s in ("active_safety", "hsc", "autopilot"):
            for r in range(3):
                rows.append({"run_id": f"P{i}-{s}-{r}", "participant": f"P{i}", "scheme": s, "fault": "none",
                             "hit": 0, "obstacle_index": 0, "rms_lateral_deviation": 1.0, "approach_distance": 1.0})
    study = StudyData(Path("."), "w", 2, {}, pd.DataFrame(rows), None, None, {})
    strata, _ = P.pool_strata(study, "within")
    drawn = P.draw_study(P.Pool(study, "within", strata, ()), 4, rng, null_scheme="hsc")
    per = drawn.obstacles.groupby(["participant", "scheme"]).size()
    assert (per == 3).all() and len(per) == 4 * 3  # every participant keeps 3 runs of each label
    before = {r: s for r, s in zip(study.obstacles["run_id"], study.obstacles["scheme"])}
    moved = sum(before[r.split("-", 1)[1]] != s for r, s in zip(drawn.obstacles["run_id"], drawn.obstacles["scheme"]))
    assert moved > 0  # labels are permuted, runs kept whole


def test_draws_keep_groups_and_fault_halves_and_depend_only_on_the_stream(rng):
    rows = []
    for g in ("coupled_low", "manual"):
        for i in range(6):
            fault = ("idle", "adversarial")[i % 2] if g != "manual" else None
            for beh in ["intended"] + ([fault] if fault else []):
                rows.append({"run_id": f"{g}{i}-{beh}", "participant": f"{g}{i}", "scheme": g, "hit": 0,
                             "automation_behavior": beh if g != "manual" else "manual", "obstacle_index": 0})
    study = StudyData(Path("."), "s", 3, {}, pd.DataFrame(rows), None, None, {})
    strata, _ = P.pool_strata(study, "between")
    assert set(strata) == {("coupled_low", "adversarial"), ("coupled_low", "idle"), ("manual", None)}
    pool = P.Pool(study, "between", strata, ())
    a = P.draw_study(pool, 5, P._replicate_rng(3, "power", 5, 7))
    b = P.draw_study(pool, 5, P._replicate_rng(3, "power", 5, 7))
    pd.testing.assert_frame_equal(a.obstacles, b.obstacles)
    per_group = a.obstacles.groupby("scheme")["participant"].nunique()
    assert per_group.to_dict() == {"coupled_low": 5, "manual": 5}
    faults = a.obstacles[a.obstacles["automation_behavior"].isin(["idle", "adversarial"])]
    assert sorted(faults["automation_behavior"].value_counts().tolist()) == [2, 3]  # halves of 5


def test_bad_arguments_are_one_line_errors(tmp_path):
    with pytest.raises(InputError, match="--sizes item 'x'"):
        P.parse_sizes("4,x")
    with pytest.raises(InputError, match="below 2"):
        P.parse_sizes("1,4")
    with pytest.raises(InputError, match="--replications"):
        P.run_power("ch3", tmp_path, sizes=[4], replications=0)
    with pytest.raises(InputError, match="--null-scheme 'hsc' is not a condition"):
        P.run_power("ch3", tmp_path, sizes=[4], replications=2, null_scheme="hsc")


@pytest.fixture(scope="module")
def two_groups(tmp_path_factory):
    d = tmp_path_factory.mktemp("power")
    path = d / "two_groups.toml"
    path.write_text(TWO_GROUPS)
    return path


def test_resampling_agrees_with_fresh_studies(two_groups, tmp_path):
    # separated fits counted as failures: Wald rejections and separations are compared apart. (With
    # the likelihood-ratio fallback the power of this rare-event contrast, 5 % vs 30 % hits on 32
    # obstacles, moves with the pool's own hit rate: this pool's 6.3 % against the fresh studies'
    # 3.8 % gives 0.48 against ~0.8, beyond the Monte Carlo error the comparison allows.)
    opts = dict(sizes=[8], alpha=0.05, seed=5, trial_function=FAKE, progress=False, null=False, workers=1,
                separated="fail")
    # a large pool: its own sampling error (not part of the Monte Carlo interval) must be small
    resampled = P.run_power(two_groups, tmp_path / "r", replications=50, pool_size=150, **opts)
    fresh = P.run_power(two_groups, tmp_path / "f", replications=20, fresh=True, **opts)
    effect = "Obstacle Hits, intended automation / Manual Driving: scheme"
    a = row(resampled.data["power"], effect)["by_size"][0]
    b = row(fresh.data["power"], effect)["by_size"][0]
    # detections and failed (separated) fits: the same rates within Monte Carlo error
    for key in ("rejected", "failed"):
        pa, pb = a[key] / 50, b[key] / 20
        pbar = (a[key] + b[key]) / (50 + 20)
        se = math.sqrt(max(pbar * (1 - pbar), 0.05) * (1 / 50 + 1 / 20))
        assert abs(pa - pb) < 3 * se, (key, a, b)
    assert 0.1 < a["rate"] < 0.9 or 0.1 < a["failed"] / 50 < 0.9, a  # not a trivial 0 or 1
    # the outputs and their documented fields
    data = json.loads((tmp_path / "r" / "power.json").read_text())
    assert data["method"] == "resample" and data["pool"]["participants"] == 300
    assert {"study", "design", "alpha", "replications", "sizes", "size_unit", "power", "type1"} <= set(data)
    page = (tmp_path / "r" / "power.html").read_text()
    assert page.count("<table>") == 1 and "No null design was run" in page  # null=False
    assert (tmp_path / "r" / "figures" / "power_curves.png").stat().st_size > 1000
    assert "reach 80 %" in resampled.headline()


def test_dask_and_the_local_pool_give_identical_results_and_fits_resume(two_groups, tmp_path):
    distributed = pytest.importorskip("distributed")
    opts = dict(sizes=[3], replications=3, alpha=0.05, seed=2, pool_size=4, trial_function=FAKE,
                progress=False)
    local = P.run_power(two_groups, tmp_path / "local", workers=2, **opts)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        dask = P.run_power(two_groups, tmp_path / "dask", scheduler=cluster.scheduler_address, **opts)
    assert dask.data["power"] == local.data["power"]
    assert dask.data["type1"] == local.data["type1"] and local.data["type1"]
    # a rerun reads the finished chunks instead of fitting again; a lost chunk is refitted
    chunk = sorted((tmp_path / "local" / "fits").glob("*.json"))[0]
    chunk.unlink()
    again = P.run_power(two_groups, tmp_path / "local", workers=1, **opts)
    assert again.data["power"] == local.data["power"] and chunk.exists()


def test_finished_fits_are_reused_only_for_their_own_pool_and_code(two_groups, tmp_path):
    # the same --out with another --pool must fit again (not mix two pools in one estimate), and
    # a chunk fitted by other code is refitted; the pool's digest and the code are in power.json
    from sharedsteer.studies.runner import run_study

    pools = [run_study(two_groups, tmp_path / f"pool{k}", participants=8, seed=k, workers=1, trial_function=FAKE,
                       progress=False).study_dir for k in (1, 2)]
    opts = dict(sizes=[3], replications=2, alpha=0.05, seed=0, workers=1, progress=False, null=False)
    out = tmp_path / "out"

    def chunks():
        return {c.name: json.loads(c.read_text()) for c in sorted((out / "fits").glob("*.json"))}

    first = P.run_power(two_groups, out, pool_dir=pools[0], **opts)
    p_first = {k: c["results"] for k, c in chunks().items()}
    second = P.run_power(two_groups, out, pool_dir=pools[1], **opts)
    assert first.data["pool"]["digest"] != second.data["pool"]["digest"]
    assert first.data["pool"]["model"] == P.model_fingerprint(FAKE)  # the code that simulated it
    refitted = chunks()
    assert {c["pool"] for c in refitted.values()} == {second.data["pool"]["digest"]}
    assert all(refitted[k]["results"] != p_first[k] for k in p_first)  # other participants, other p values
    # a chunk of other code (here: marked so) is refitted, an identical one is read back
    name = sorted(refitted)[0]
    marked = dict(refitted[name], code="0.0.0+other", results=[{} for _ in refitted[name]["results"]])
    (out / "fits" / name).write_text(json.dumps(marked))
    again = P.run_power(two_groups, out, pool_dir=pools[1], **opts)
    assert again.data["power"] == second.data["power"] and chunks() == refitted


def test_the_documented_user_design_runs_with_its_null_design(tmp_path):
    # the worked example of docs/studies.md (adaptive HSC against HSC), read from the docs
    text = (Path(__file__).parents[2] / "docs" / "studies.md").read_text()
    toml = text.split("# adaptive.toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "adaptive.toml"
    path.write_text(toml)
    res = P.run_power(path, tmp_path / "out", sizes=[3], replications=3, pool_size=4, trial_function=FAKE,
                      workers=1, progress=False)
    effects = {r["effect"] for r in res.data["power"]}
    assert "Obstacle Hits (shared conditions): scheme:fault" in effects
    assert "RMS Lateral Deviation (shared conditions, obstacles not hit): scheme [Satterthwaite df]" in effects
    type1 = {r["effect"] for r in res.data["type1"]}
    assert "Obstacle Hits (shared conditions): scheme" in type1
    assert "Obstacle Hits (shared conditions): fault" not in type1  # the null design keeps the fault effect
    assert res.data["pool"]["participants"] == 4 and res.data["design"] == "within"


def test_a_study_directory_as_the_pool_and_the_report_shows_its_power(tmp_path):
    # the flow of `make demo`: a study run, a power analysis drawing from its participants into
    # STUDY/power, and `study report STUDY` showing it
    from sharedsteer.studies.report import build_report
    from sharedsteer.studies.runner import run_study

    study = run_study("ch2", tmp_path / "s", participants=2, seed=1, workers=1, trial_function=FAKE, progress=False)
    res = P.run_power("ch2", study.study_dir / "power", sizes=[3], replications=2, pool_dir=study.study_dir,
                      null=False, workers=1, progress=False)
    assert res.data["pool"]["participants"] == 2 and not (study.study_dir / "power" / "pool").exists()
    page = build_report(study.study_dir, tmp_path / "report.html", trajectories=False).html.read_text()
    assert '<h2 id="power">Power analysis</h2>' in page and "smallest size reaching 80 %" in page
    with pytest.raises(InputError, match="holds study 'ch2', not 'ch3'"):
        P.run_power("ch3", tmp_path / "x", sizes=[3], replications=2, pool_dir=study.study_dir)


def test_the_run_effect_makes_the_within_null_design_reject_at_alpha():
    """A Chapter 2-shaped pool (one run per shared scheme, the fault within the run) whose runs
    share an offset of their own: the within null design permutes whole runs' scheme labels, so
    the plain LMM's scheme test (obstacles as replicates) rejects far above alpha, while the same
    test with a random intercept per run and Satterthwaite df (``run_effect``) rejects within the
    Clopper-Pearson interval of alpha (reduced: 6 participants of 12, 30 replications)."""
    rng = np.random.default_rng(8)
    rows = []
    for i in range(12):
        b = rng.normal(0.0, 0.5)
        for s in ("active_safety", "autopilot", "hsc"):
            run = rng.normal(0.0, 0.6)  # the run's own offset (m): what the obstacles of a run share
            for f in ("none", "human", "automation"):
                for k in range(4):
                    rows.append({"run_id": f"P{i}-{s}", "participant": f"P{i}", "scheme": s, "fault": f,
                                 "obstacle_index": k, "hit": 0,
                                 "rms_lateral_deviation": 1.5 + b + run + rng.normal(0.0, 0.3),
                                 "approach_distance": np.nan})
    study = StudyData(Path("."), "ch2-like", 2, {}, pd.DataFrame(rows), None, None, {})
    strata, _ = P.pool_strata(study, "within")
    pool = P.Pool(study, "within", strata, ())
    reps = 30
    res, fail = P.replicate_effects(pool, "null", 6, range(reps), 3, "hsc", run_effect=True)
    rows = P.power_summary({"null": {"kind": "null", "size": 6, "results": res, "failures": fail}},
                           ["null"], [6], reps, 0.05)["null"]
    title = "RMS Lateral Deviation (shared conditions, obstacles not hit): scheme"
    plain, corrected = row(rows, title)["by_size"][0], row(rows, f"{title} {P.RUN_EFFECT}")["by_size"][0]
    assert plain["ci_low"] > 0.05 and row(rows, title)["anticonservative"], plain
    assert corrected["ci_low"] <= 0.05 <= corrected["ci_high"], corrected
    assert not row(rows, f"{title} {P.RUN_EFFECT}")["anticonservative"]


def _ch2_hits_study(rng, *, empty_cell=None):
    """A Chapter 2-shaped study (6 participants, one run per shared scheme, 12 obstacles per run
    over the three faults) whose hits share a logit offset per run; ``empty_cell`` = (scheme,
    fault) without hits (a separated fit)."""
    from scipy import special

    rows = []
    for i in range(6):
        b = rng.normal(0.0, 0.7)
        for s in ("active_safety", "autopilot", "hsc"):
            run = rng.normal(0.0, 0.9)
            for k in range(12):
                f = ("none", "human", "automation")[k % 3]
                eta = -0.8 + 0.5 * (s == "hsc") + 0.4 * (f == "human") + b + run
                hit = int(rng.random() < special.expit(eta)) if (s, f) != empty_cell else 0
                rows.append({"run_id": f"P{i}-{s}", "participant": f"P{i}", "scheme": s, "fault": f,
                             "obstacle_index": k, "hit": hit,
                             "rms_lateral_deviation": 1.5 + b + run + rng.normal(0.0, 0.3), "approach_distance": np.nan})
    return StudyData(Path("."), "ch2-like", 2, {}, pd.DataFrame(rows), None, None, {})


def test_the_run_effect_refits_the_hit_glmm_with_a_random_intercept_per_run():
    """``study_effects(..., run_effect=True)`` gives the hit GLMM's term tests and simple effects
    with the suffix :data:`RUN_EFFECT`, their p values those of ``fit_glmm_binomial(...,
    nested="run_id")`` fitted directly (Wald; likelihood ratio when separated, and a failure
    under ``separated="fail"``), not those of the first pass."""
    from sharedsteer.analysis.stats import fit_glmm_binomial, likelihood_ratio_when_separated
    from sharedsteer.studies.results import FAULTS, shared_schemes

    rng = np.random.default_rng(12)
    title = "Obstacle Hits (shared conditions)"
    for empty in (None, ("active_safety", "automation")):
        study = _ch2_hits_study(rng, empty_cell=empty)
        obs = study.obstacles
        lv = {"scheme": shared_schemes(obs), "fault": list(FAULTS)}
        with likelihood_ratio_when_separated():
            direct = fit_glmm_binomial(obs, "hit ~ scheme * fault", "participant", nested="run_id", levels=lv)
            want = {t: v["p"] for t, v in direct.tests().items()}
            for lvl, v in direct.simple_effects("scheme", "fault").items():
                want[f"scheme within fault = {lvl}"] = v["p"]
            for lvl, v in direct.simple_effects("fault", "scheme").items():
                want[f"fault within scheme = {lvl}"] = v["p"]
        assert direct.extra["_separated"] == (empty is not None)
        eff = P.study_effects(study, run_effect=True)
        got = {k[len(title) + 2:-len(P.RUN_EFFECT) - 1]: v for k, v in eff.items()
               if k.startswith(title) and k.endswith(P.RUN_EFFECT)}
        assert sorted(got) == sorted(want) and len(want) == 9
        for name, v in got.items():
            assert v["p"] == pytest.approx(want[name], rel=1e-9, abs=1e-15), (empty, name)
            assert not v["failed"] and v["lr"] == (empty is not None)
            assert v["scheme"] == name.startswith("scheme")
        assert eff[f"{title}: scheme"]["p"] != pytest.approx(got["scheme"]["p"], rel=1e-3)  # the first pass
        assert f"RMS Lateral Deviation (shared conditions, obstacles not hit): scheme {P.RUN_EFFECT}" in eff
    failed = P.study_effects(study, separated="fail", run_effect=True)[f"{title}: scheme {P.RUN_EFFECT}"]
    assert failed["failed"] and failed["p"] is None and "separation" in failed["reason"]
