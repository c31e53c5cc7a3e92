"""Study reports: one self-contained HTML file with the tables, tests and figures of a study.

:func:`build_report` reads a study directory (``summary.json``, ``obstacles.csv``, ``runs.csv``,
and where present ``study.sqlite`` for the survey and ``logs/*.parquet`` for the trajectories),
fits the models of spec 2.2.6 / 3.2.8 and writes

* ``report.html``: tables in the form of Tables 2.2-2.5 (Chapter 2) or of the Chapter 3 results,
  the statistical tests with effect sizes and p values, and the figures inlined as PNG;
* ``figures/<name>.png`` and ``figures/<name>.svg`` for every figure;
* ``obstacles.csv``: the per-obstacle metrics the report analysed (``report_obstacles.csv`` when
  the report is written into the study directory itself, whose ``obstacles.csv`` is the input).

The same code reads virtual studies and human-participant studies (the same directory layout,
``docs/studies.md``); nothing depends on how the obstacle rows were produced.

Models (:mod:`sharedsteer.analysis.stats`)
    Chapter 2: GLMM binary logistic ``hit ~ scheme * fault`` with a random intercept per
    participant for the three shared conditions (main effects, interaction, simple main effects,
    pairwise with sequential Bonferroni = Holm); LMM of RMS Lateral Deviation and Approach
    Distance with the same terms. Chapter 3: Poisson regression of the hits per participant
    (intended automation and Manual Driving, exposure = obstacles met); GLMM ``hit ~ scheme`` for
    idle and adversarial automation; LMM ``metric ~ scheme`` of the seven continuous metrics;
    univariate ANOVA of each survey item; pairwise with Bonferroni (3.2.8).

Effect sizes: odds ratios (GLMM), rate ratios (Poisson), mean differences (LMM, ANOVA), each with
its 95 % confidence interval. A model that the data cannot carry (one participant, no hits at all,
a single level) is reported "not estimable" with the reason instead of stopping the report.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import html
import json
import math
import warnings
from contextlib import closing
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from sharedsteer.analysis.figures import (bar_figure, save_figure, significance_stars, timeseries_figure,
                                          trajectory_figure)
from sharedsteer.errors import InputError, require_columns
from sharedsteer.studies.protocol import SCHEMES_WITHOUT_AUTOMATION

__all__ = [
    "METRICS",
    "StudyData",
    "ModelReport",
    "Table",
    "ReportResult",
    "load_study",
    "fit_model",
    "analyse_study",
    "study_tables",
    "encounter_traces",
    "build_report",
    "format_p",
    "scheme_label",
]

# --------------------------------------------------------------------------------------------
# names and units

METRICS: dict[str, tuple[str, str, float]] = {
    # column: (spec name, display unit, factor from the SI column to the display unit)
    "rms_lateral_deviation": ("RMS Lateral Deviation", "m", 1.0),
    "approach_distance": ("Approach Distance", "m", 1.0),
    "peak_excursion": ("Peak Excursion", "m", 1.0),
    "excursion_time": ("Excursion Time", "s", 1.0),
    "take_over_time": ("Take-over Time", "s", 1.0),
    "peak_steering_angle": ("Peak Steering Angle", "deg", 180.0 / math.pi),
    "peak_driver_setpoint": ("Peak Driver Setpoint", "deg", 180.0 / math.pi),
    "peak_driver_torque": ("Peak Driver Torque", "N m", 1.0),
    "driver_lag": ("Driver Lag", "s", 1.0),
}
"""Metric column -> (spec name, display unit, SI-to-display factor). The spec reports angles in
degrees (3.3.2.1-2); the catalog stores radians."""

CH2_SHARED = ("active_safety", "hsc", "autopilot")
"""The spec's three control-sharing conditions (Table 2.2), in its order."""
CH2_BASELINE = ("manual", "automatic")
"""The baseline conditions (Table 2.3). Any other scheme of a Chapter 2 study (e.g.
``adaptive_hsc``, spec 6.3.1) counts as a control-sharing condition, after the spec's three."""
CH3_SCHEMES = ("manual", "coupled_low", "coupled_high", "decoupled")
FAULTS = ("none", "human", "automation")
BEHAVIOURS = ("intended", "idle", "adversarial", "manual")
FAULT_LABELS = {"none": "No Fault", "human": "Human Fault", "automation": "Automation Fault"}
BEHAVIOUR_LABELS = {"intended": "Intended", "idle": "Idle", "adversarial": "Adversarial", "manual": "Manual"}
CH2_METRICS = ("rms_lateral_deviation", "approach_distance")
CH3_METRICS = ("peak_excursion", "excursion_time", "take_over_time", "peak_steering_angle",
               "peak_driver_setpoint", "peak_driver_torque", "driver_lag")
_REQUIRED = ("run_id", "participant", "scheme", "obstacle_index", "hit")
_REQUIRED_BY_CHAPTER = {2: ("fault", *CH2_METRICS), 3: ("automation_behavior", *CH3_METRICS)}
_Z95 = 1.959963984540054


def scheme_label(scheme: str) -> str:
    """The spec's name of a scheme (``hsc`` -> Haptic Shared Control); unknown ids unchanged."""
    from sharedsteer.schemes.registry import LABELS

    short = {"manual": "Manual", "automatic": "Automatic"}  # the row names of Tables 2.3-2.5
    return short.get(scheme) or LABELS.get(scheme, str(scheme))


def _shared_schemes(obs) -> list:
    """The Chapter 2 control-sharing conditions of a study: every scheme but the baselines."""
    return [s for s in _order(obs["scheme"], CH2_SHARED) if s not in CH2_BASELINE]


def _order(present, preferred) -> list:
    """Levels in the spec's order, unknown ones after them in sorted order."""
    present = [p for p in dict.fromkeys(present) if p is not None and p == p]
    return [p for p in preferred if p in present] + sorted(p for p in present if p not in preferred)


# --------------------------------------------------------------------------------------------
# reading a study directory


@dataclasses.dataclass(frozen=True)
class StudyData:
    """What a report reads from a study directory.

    Attributes
    ----------
    study_dir : pathlib.Path
    name : str
        Study name (``summary.json`` ``study``).
    chapter : int
        2 (cells by fault type) or 3 (cells by automation behaviour).
    summary : dict
        ``summary.json``.
    obstacles : pandas.DataFrame
        One row per obstacle of the formal trials (training rows dropped), metrics in SI units;
        Chapter 2 ``fault`` as summarised (a fault of an absent agent counts as none); Chapter 3
        ``automation_behavior`` filled (``manual`` for Manual Driving, else ``intended``).
    runs : pandas.DataFrame or None
        ``runs.csv`` (log paths), None when absent.
    survey : pandas.DataFrame or None
        Survey answers ``participant, item, rating`` with the participant's ``scheme``, None
        without a catalog or without answers.
    identity : dict
        The catalog's ``study`` table (empty without a catalog).
    """

    study_dir: Path
    name: str
    chapter: int
    summary: dict
    obstacles: Any
    runs: Any
    survey: Any
    identity: dict


def load_study(study_dir: str | Path) -> StudyData:
    """Read and check a study directory for a report.

    Parameters
    ----------
    study_dir : str or pathlib.Path
        Directory with ``summary.json`` and ``obstacles.csv`` (``docs/studies.md``); ``runs.csv``,
        ``study.sqlite`` and ``logs/`` are used when present.

    Returns
    -------
    StudyData

    Raises
    ------
    InputError
        The directory, ``summary.json`` or ``obstacles.csv`` is missing or unreadable, a
        required column is missing, or the study has no obstacle rows.
    """
    import pandas as pd

    d = Path(study_dir)
    if not d.is_dir():
        raise InputError(f"study directory {d} does not exist; give the --out directory of `sharedsteer study run`")
    sp = d / "summary.json"
    if not sp.exists():
        raise InputError(f"{d} has no summary.json; run `sharedsteer study run` into it, or write it with "
                         "sharedsteer.studies.summary.write_summary(DIR)")
    try:
        summary = json.loads(sp.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{sp} is not valid JSON ({exc}); rewrite it with write_summary(DIR)") from None
    chapter = summary.get("chapter")
    if chapter not in (2, 3):
        raise InputError(f"{sp}: 'chapter' must be 2 or 3, got {chapter!r}")
    op = d / "obstacles.csv"
    if not op.exists():
        raise InputError(f"{d} has no obstacles.csv; rewrite the summaries with "
                         "sharedsteer.studies.summary.write_summary(DIR)")
    try:
        obstacles = pd.read_csv(op)
    except pd.errors.EmptyDataError:
        raise InputError(f"{op} is empty; expected a header and one row per obstacle") from None
    require_columns(str(op), obstacles.columns, [*_REQUIRED, *_REQUIRED_BY_CHAPTER[chapter]])
    if "kind" in obstacles.columns:
        obstacles = obstacles[obstacles["kind"] != "training"]
    if len(obstacles) == 0:
        raise InputError(f"{op} has no obstacle rows: the study has no completed formal trial yet; "
                         f"run (or resume) it with `sharedsteer study run ... --out {d}`")
    obstacles = obstacles.reset_index(drop=True).copy()
    bad = ~obstacles["hit"].isin([0, 1, True, False])
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(f"{op}: column 'hit' must be 0 or 1; data row {i + 1} has {obstacles['hit'].iloc[i]!r}")
    obstacles["hit"] = obstacles["hit"].astype(int)
    obstacles["participant"] = obstacles["participant"].astype("string")
    for m in _REQUIRED_BY_CHAPTER[chapter][1:]:
        obstacles[m] = pd.to_numeric(obstacles[m], errors="coerce")
    if chapter == 2:
        from sharedsteer.studies.summary import effective_fault

        obstacles["fault"] = [effective_fault(s, f if isinstance(f, str) else None)
                              for s, f in zip(obstacles["scheme"], obstacles["fault"])]
    else:
        obstacles["automation_behavior"] = [
            b if isinstance(b, str) and b else ("manual" if s == "manual" else "intended")
            for s, b in zip(obstacles["scheme"], obstacles["automation_behavior"])]
    rp = d / "runs.csv"
    runs = pd.read_csv(rp) if rp.exists() and rp.stat().st_size > 0 else None
    identity, survey = {}, None
    if (d / "study.sqlite").exists():
        from sharedsteer.studies import catalog

        with closing(catalog.connect(d)) as conn:
            identity = catalog.read_identity(conn)
        sv = catalog.read_table(d, "survey")
        sv = sv[sv["rating"].notna()] if len(sv) else sv
        if len(sv):
            scheme_of = obstacles.dropna(subset=["participant"]).groupby("participant")["scheme"].first()
            if runs is not None and "participant" in runs.columns:
                scheme_of = runs.dropna(subset=["participant"]).groupby("participant")["scheme"].first()
            scheme_of.index = scheme_of.index.astype(str)  # ids may be numbers in one file, text in another
            sv = sv.assign(participant=sv["participant"].astype(str))
            sv["scheme"] = sv["participant"].map(scheme_of)
            survey = sv.dropna(subset=["scheme"])[["participant", "scheme", "item", "rating"]]
            survey = survey if len(survey) else None
    return StudyData(d, str(summary.get("study") or identity.get("study") or d.name), int(chapter), summary,
                     obstacles, runs, survey, identity)


# --------------------------------------------------------------------------------------------
# models


@dataclasses.dataclass(frozen=True)
class ModelReport:
    """One fitted (or not estimable) model, ready for the report.

    Attributes
    ----------
    title : str
        What is analysed, e.g. "Obstacle Hits (shared conditions)".
    model : str
        Model and random structure, e.g. "GLMM binary logistic, random intercept per participant".
    formula : str
    effect : str
        Effect-size name: "odds ratio", "rate ratio" or "mean difference (unit)".
    adjustment : str
        ``"holm"`` (sequential Bonferroni, Chapter 2) or ``"bonferroni"`` (Chapter 3).
    n_obs : int
    estimable : bool
    reason : str
        Why the model is not estimable ("" when it is).
    tests : tuple of dict
        ``{term, statistic, df1, df2, p, kind}``; for the LMM also ``df2_satterthwaite`` and
        ``p_satterthwaite`` (Satterthwaite denominator df, ``ModelFit.satterthwaite_df``).
    simple_effects : tuple of dict
        ``{factor, within, level, statistic, df1, df2, p, kind}`` (LMM: with the same two).
    pairwise : tuple of dict
        ``{factor, within, level_a, level_b, effect, ci_low, ci_high, p, p_adjusted}``; ``effect``
        is ``level_a`` relative to ``level_b``.
    warnings : tuple of str
    """

    title: str
    model: str
    formula: str
    effect: str
    adjustment: str
    n_obs: int
    estimable: bool
    reason: str = ""
    tests: tuple = ()
    simple_effects: tuple = ()
    pairwise: tuple = ()
    warnings: tuple = ()

    def comparison(self, factor: str, a: Any, b: Any, within: Mapping[str, Any] | None = None) -> dict | None:
        """The pairwise row of ``a`` vs ``b`` (either order) of ``factor`` [within a level], or None."""
        for r in self.pairwise:
            same_family = r["factor"] == factor and (r["within"] or {}) == dict(within or {})
            if same_family and {r["level_a"], r["level_b"]} == {a, b}:
                return r
        return None


_MODEL_NAMES = {
    "glmm": ("GLMM binary logistic, random intercept per participant (Laplace)", "odds ratio"),
    "lmm": ("LMM, random intercept per participant (REML)", "mean difference"),
    "poisson": ("Poisson regression, log link, exposure = obstacles met", "rate ratio"),
    "anova": ("univariate ANOVA, Type III", "mean difference"),
}


def fit_model(kind: str, data, response: str, factors: Sequence[str], *, title: str,
              levels: Mapping[str, Sequence[Any]] | None = None, interaction: bool = True,
              adjustment: str = "holm", unit: str = "", exposure: str | None = None,
              group: str = "participant") -> ModelReport:
    """Fit one model of the report and collect its tests, or say why it is not estimable.

    Parameters
    ----------
    kind : str
        ``"glmm"`` (binary logistic, random intercept), ``"lmm"``, ``"poisson"`` or ``"anova"``.
    data : pandas.DataFrame
        One row per observation; rows with a missing response are dropped.
    response : str
        Response column (0/1 for the GLMM, counts for Poisson, continuous otherwise).
    factors : sequence of str
        Fixed factors (one or two); with two and ``interaction``, their product.
    title : str
    levels : mapping, optional
        Factor -> level order (first = reference); levels without data are dropped.
    adjustment : str
        ``"holm"`` or ``"bonferroni"``: the p value reported as adjusted for pairwise comparisons.
    unit : str
        Unit of the response (for the mean-difference label).
    exposure : str, optional
        Poisson exposure column (obstacles met).
    group : str
        Random-intercept column of the mixed models.

    Returns
    -------
    ModelReport
        ``estimable`` False with ``reason`` when the data cannot carry the model.
    """
    from sharedsteer.analysis import stats

    if kind not in _MODEL_NAMES:
        raise InputError(f"kind must be one of {', '.join(_MODEL_NAMES)}, got {kind!r}")
    if adjustment not in ("holm", "bonferroni"):
        raise InputError(f"adjustment must be 'holm' or 'bonferroni', got {adjustment!r}")
    model_name, effect = _MODEL_NAMES[kind]
    if effect == "mean difference" and unit:
        effect = f"mean difference ({unit})"
    factors = list(factors)
    sep = " * " if interaction else " + "
    formula = f"{response} ~ {sep.join(factors)}"
    need = [response, *factors, *([group] if kind in ("glmm", "lmm") else []), *([exposure] if exposure else [])]
    df = data[need].dropna().copy() if len(data) else data
    base = dict(title=title, model=model_name, formula=formula, effect=effect, adjustment=adjustment,
                n_obs=int(len(df)))

    def not_estimable(reason):
        return ModelReport(estimable=False, reason=reason, **base)

    if len(df) == 0:
        return not_estimable(f"no observations of {response}")
    lv = {}
    for f in factors:
        present = list(dict.fromkeys(df[f]))
        wanted = list((levels or {}).get(f, []))
        order = [v for v in wanted if v in present] + sorted(v for v in present if v not in wanted)
        if len(order) < 2:
            return not_estimable(f"{f} has a single level with data ({order[0] if order else 'none'}); "
                                 "a comparison needs at least two")
        lv[f] = order
    if kind in ("glmm", "lmm"):
        df[group] = df[group].astype(str)
        ng = df[group].nunique()
        if ng < 2:
            return not_estimable(f"data from {ng} participant; the random intercept needs at least 2")
    y = df[response].to_numpy(dtype=float)
    if kind == "glmm" and (y.sum() == 0 or y.sum() == y.size):
        what = "no hits" if y.sum() == 0 else "only hits"
        return not_estimable(f"{what} in any condition ({int(y.sum())}/{y.size}): the odds are not estimable")
    if kind == "poisson" and y.sum() == 0:
        return not_estimable(f"no hits in any condition (0 of {int(df[exposure].sum()) if exposure else y.size}): "
                             "the rates are not estimable")
    if kind in ("lmm", "anova") and np.ptp(y) == 0:
        return not_estimable(f"all {y.size} values of {response} are equal ({y[0]:.4g}); no variance to test")
    notes = []
    if len(factors) == 2 and interaction:
        present = set(zip(df[factors[0]], df[factors[1]]))
        empty = [(a, b) for a in lv[factors[0]] for b in lv[factors[1]] if (a, b) not in present]
        if empty:
            # the interaction is not estimable without every cell; the main effects still are
            interaction = False
            formula = f"{response} ~ {' + '.join(factors)}"
            base["formula"] = formula
            notes.append(f"interaction left out: no data in {len(empty)} cell(s), e.g. {factors[0]} = {empty[0][0]}, "
                         f"{factors[1]} = {empty[0][1]}; main effects only")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the fit records the warnings worth reading
            if kind == "glmm":
                fit = stats.fit_glmm_binomial(df, formula, group, levels=lv)
            elif kind == "lmm":
                fit = stats.fit_lmm(df, formula, group, levels=lv)
            elif kind == "poisson":
                fit = stats.fit_poisson(df, formula, exposure=exposure, levels=lv)
            else:
                fit = stats.anova_type3(df, formula, levels=lv)
            tests = [{"term": t, **v} for t, v in fit.tests().items()]
            if kind == "lmm":  # the Satterthwaite alternative (SPSS MIXED, lmerTest) beside it
                for row, v in zip(tests, fit.tests(ddf="satterthwaite").values()):
                    row.update(df2_satterthwaite=v["df2"], p_satterthwaite=v["p"])
            simple, pairs = [], []
            for f in factors:
                pairs += _pairwise(fit, f, None, kind, adjustment)
            if len(factors) == 2 and interaction:
                for f, g in (factors, factors[::-1]):
                    sat = fit.simple_effects(f, g, ddf="satterthwaite") if kind == "lmm" else {}
                    for lvl, v in fit.simple_effects(f, g).items():
                        extra = {"df2_satterthwaite": sat[lvl]["df2"], "p_satterthwaite": sat[lvl]["p"]} if sat else {}
                        simple.append({"factor": f, "within": g, "level": lvl, **v, **extra})
                    pairs += _pairwise(fit, f, g, kind, adjustment)
    except (InputError, np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        return not_estimable(f"the fit failed: {str(exc).splitlines()[0]}")
    return ModelReport(estimable=True, tests=tuple(tests), simple_effects=tuple(simple), pairwise=tuple(pairs),
                       warnings=tuple(notes) + tuple(fit.warnings), **base)


def _pairwise(fit, factor, by, kind, adjustment) -> list[dict]:
    from scipy import stats as sps

    out = []
    for r in fit.pairwise(factor, by=by):
        est, se = r["estimate"], r["se"]
        q = sps.t.ppf(0.975, r["df"]) if r["df"] else _Z95
        lo, hi = est - q * se, est + q * se
        if kind in ("glmm", "poisson"):  # link scale is log odds / log rate: report the ratio
            with np.errstate(over="ignore"):
                est, lo, hi = (float(np.exp(v)) if math.isfinite(v) else math.nan for v in (est, lo, hi))
        out.append({"factor": factor, "within": r.get("by") or {}, "level_a": r["level_a"], "level_b": r["level_b"],
                    "effect": est, "ci_low": lo, "ci_high": hi, "p": r["p"],
                    "p_adjusted": r["p_holm"] if adjustment == "holm" else r["p_bonferroni"]})
    return out


def _scaled(frame, metric):
    """The frame with ``metric`` in its display unit (deg for angles)."""
    factor = METRICS[metric][2]
    if factor == 1.0:
        return frame
    out = frame.copy()
    out[metric] = out[metric] * factor
    return out


def analyse_study(study: StudyData) -> list[ModelReport]:
    """Every model of the spec's analysis for the study's chapter (see the module docstring)."""
    obs = study.obstacles
    out: list[ModelReport] = []
    if study.chapter == 2:
        shared = obs[~obs["scheme"].isin(CH2_BASELINE)]
        lv = {"scheme": _shared_schemes(obs), "fault": list(FAULTS)}
        out.append(fit_model("glmm", shared, "hit", ["scheme", "fault"], levels=lv, adjustment="holm",
                             title="Obstacle Hits (shared conditions)"))
        for m in CH2_METRICS:
            name, unit, _ = METRICS[m]
            out.append(fit_model("lmm", _scaled(shared, m), m, ["scheme", "fault"], levels=lv, adjustment="holm",
                                 unit=unit, title=f"{name} (shared conditions, obstacles not hit)"))
        return out
    lv = {"scheme": list(CH3_SCHEMES)}
    main = obs[obs["automation_behavior"].isin(["intended", "manual"])]
    counts = (main.dropna(subset=["participant"]).groupby(["participant", "scheme"], as_index=False)
              .agg(hits=("hit", "sum"), obstacles=("hit", "size")))
    out.append(fit_model("poisson", counts, "hits", ["scheme"], levels=lv, adjustment="bonferroni",
                         exposure="obstacles", title="Obstacle Hits, intended automation / Manual Driving"))
    totals = counts.groupby("scheme")["hits"].sum()
    empty = sorted(totals.index[totals == 0])
    if empty and (totals > 0).sum() >= 2:
        # a scheme without hits has a diverging log rate; the spec's chi2(2) for four schemes
        # (3.3.1.1.1) suggests it was left out of the test, so that test is given as well
        out.append(fit_model("poisson", counts[~counts["scheme"].isin(empty)], "hits", ["scheme"], levels=lv,
                             adjustment="bonferroni", exposure="obstacles",
                             title="Obstacle Hits, intended automation / Manual Driving, without "
                                   + ", ".join(scheme_label(e) for e in empty) + " (no hits)"))
    for b in ("idle", "adversarial"):
        out.append(fit_model("glmm", obs[obs["automation_behavior"] == b], "hit", ["scheme"], levels=lv,
                             adjustment="bonferroni", title=f"Obstacle Hits, {b} automation"))
    for m in CH3_METRICS:
        name, unit, _ = METRICS[m]
        out.append(fit_model("lmm", _scaled(main, m), m, ["scheme"], levels=lv, adjustment="bonferroni", unit=unit,
                             title=f"{name} (intended automation / Manual Driving)"))
    if study.survey is not None:
        for item, g in study.survey.groupby("item", sort=True):
            per = g.groupby(["participant", "scheme"], as_index=False)["rating"].mean()
            out.append(fit_model("anova", per, "rating", ["scheme"], levels=lv, adjustment="bonferroni",
                                 unit="points 1-5", title=f"Survey rating: {item}"))
    return out


# --------------------------------------------------------------------------------------------
# tables


@dataclasses.dataclass(frozen=True)
class Table:
    """A report table: ``header`` (with units) and ``rows`` of display strings."""

    id: str
    title: str
    header: tuple
    rows: tuple
    note: str = ""


def _hits(h: int, n: int) -> tuple[str, str]:
    return (f"{h}/{n}", f"{100.0 * h / n:.1f}") if n else ("–", "–")


def _published_sum(chapter, schemes, levels):
    """The published hits of the cells ``schemes x levels``, summed, as ``"h/n (p %)"``."""
    from sharedsteer.studies.published import published_hits

    vals = [published_hits(chapter, s, lv) for s in schemes for lv in levels]
    vals = [v for v in vals if v is not None]
    if not vals:
        return "–"
    h, n = sum(v[0] for v in vals), sum(v[1] for v in vals)
    return f"{h}/{n} ({100.0 * h / n:.1f} %)"


def _hit_table(obs, tid, title, schemes, factor, levels, labels, chapter, published, total_row):
    header = ["control condition" if chapter == 2 else "evasion scheme"]
    for lv in [*levels, None]:
        name = labels[lv] if lv is not None else ("All fault conditions" if chapter == 2 else "All behaviours")
        header += [f"{name}: obstacles hit (hits/obstacles)", f"{name}: hits (%)"]
        if published:
            header.append(f"{name}: published (spec) (hits/obstacles, %)")
    rows = []
    for s in [*schemes, *([None] if total_row else [])]:
        sub = obs if s is None else obs[obs["scheme"] == s]
        row = [scheme_label(s) if s is not None else "All control conditions"]
        for lv in [*levels, None]:
            cell = sub if lv is None else sub[sub[factor] == lv]
            row += list(_hits(int(cell["hit"].sum()), len(cell)))
            if published:
                cells = levels if lv is None else [lv]
                if chapter == 3 and "intended" in cells:
                    cells = [*cells, "manual"]  # the spec files Manual Driving under its own level
                row.append(_published_sum(chapter, schemes if s is None else [s], list(dict.fromkeys(cells))))
        rows.append(tuple(row))
    return Table(tid, title, tuple(header), tuple(rows))


def _mean_se(values) -> tuple[float, float, int]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, 0
    se = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan
    return float(v.mean()), se, int(v.size)


def _num(v: float, digits: int = 2) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _effect(v: float) -> str:
    """An effect size: 3 decimals, or 3 significant digits for the tiny and huge ratios of
    separated cells (which would otherwise print as 0.000)."""
    if v is None or math.isnan(v):
        return "–"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.3g}" if v != 0 and (abs(v) < 0.01 or abs(v) >= 1e4) else f"{v:.3f}"


def _mean_table(obs, metric, tid, title, schemes, factor, levels, labels, total_row):
    name, unit, k = METRICS[metric]
    header = ["control condition"]
    columns = [*levels, None] if len(levels) > 1 else list(levels)  # "All" repeats a single level
    for lv in columns:
        lab = labels[lv] if lv is not None else "All fault conditions"
        header += [f"{lab}: mean ({unit})", f"{lab}: S.E. ({unit})", f"{lab}: n (obstacles)"]
    rows = []
    for s in [*schemes, *([None] if total_row else [])]:
        sub = obs if s is None else obs[obs["scheme"] == s]
        row = [scheme_label(s) if s is not None else "All control conditions"]
        for lv in columns:
            cell = sub if lv is None else sub[sub[factor] == lv]
            m, se, n = _mean_se(cell[metric] * k)
            row += [_num(m), _num(se), str(n)]
        rows.append(tuple(row))
    return Table(tid, title, tuple(header), tuple(rows),
                 note="S.E. is the standard error of the cell's obstacle values (sample SD / sqrt(n)); "
                      "means skip obstacles hit and metrics that do not apply.")


def study_tables(study: StudyData, *, published: bool = True) -> list[Table]:
    """The tables of the report: Tables 2.2-2.5 (Chapter 2) or the Chapter 3 results."""
    obs = study.obstacles
    tables = []
    if study.chapter == 2:
        shared = _shared_schemes(obs)
        base = [s for s in CH2_BASELINE if s in set(obs["scheme"])]
        sh = obs[obs["scheme"].isin(shared)]
        bs = obs[obs["scheme"].isin(base)]
        if shared:
            tables.append(_hit_table(sh, "table-2-2", "Table 2.2: Obstacle Hits for each Control Sharing Condition "
                                     "separated by Fault Conditions", shared, "fault", FAULTS, FAULT_LABELS, 2,
                                     published, True))
        if base:
            tables.append(_hit_table(bs, "table-2-3", "Table 2.3: Obstacle Hits for Baseline Conditions separated "
                                     "by Fault Conditions", base, "fault", FAULTS, FAULT_LABELS, 2, published, False))
        for metric, num in zip(CH2_METRICS, ("2.4", "2.5")):
            name = METRICS[metric][0]
            if shared:
                tables.append(_mean_table(sh, metric, f"table-{num.replace('.', '-')}",
                                          f"Table {num}: Means and Standard Errors of {name} for the Control "
                                          "Sharing Conditions separated by Fault Conditions",
                                          shared, "fault", FAULTS, FAULT_LABELS, True))
            if base:
                tables.append(_mean_table(bs[bs["fault"] == "none"], metric, f"table-{num.replace('.', '-')}-baseline",
                                          f"Table {num} (baseline): {name}, No Fault", base, "fault", ("none",),
                                          FAULT_LABELS, False))
        return tables
    from sharedsteer.studies.published import CHAPTER3_MEANS

    schemes = _order(obs["scheme"], CH3_SCHEMES)
    # Manual Driving is compared with intended automation (3.3.1.1.1, Fig. 3.9): one column
    grouped = obs.assign(automation_behavior=obs["automation_behavior"].replace("manual", "intended"))
    behaviours = [b for b in BEHAVIOURS if (grouped["automation_behavior"] == b).any()]
    labels = {**BEHAVIOUR_LABELS, "intended": "Intended / Manual"}
    tables.append(_hit_table(grouped, "table-3-hits", "Obstacle Hits by evasion scheme and automation behaviour "
                             "(3.3.1.1, Fig. 3.9)", schemes, "automation_behavior", behaviours, labels, 3,
                             published, False))
    main = obs[obs["automation_behavior"].isin(["intended", "manual"])]
    header = ["evasion scheme"]
    for m in CH3_METRICS:
        name, unit, _ = METRICS[m]
        header += [f"{name}: mean ({unit})", f"{name}: S.E. ({unit})", f"{name}: n (obstacles)"]
        if published and any(m in v for v in CHAPTER3_MEANS.values()):
            header.append(f"{name}: published (spec) mean ({unit})")
    rows = []
    for s in schemes:
        sub = main[main["scheme"] == s]
        row = [scheme_label(s)]
        for m in CH3_METRICS:
            mean, se, n = _mean_se(sub[m] * METRICS[m][2])
            row += [_num(mean), _num(se), str(n)]
            if published and any(m in v for v in CHAPTER3_MEANS.values()):
                v = CHAPTER3_MEANS.get(s, {}).get(m)
                row.append(_num(v) if v is not None else "–")
        rows.append(tuple(row))
    tables.append(Table("table-3-metrics", "Means and Standard Errors of the trajectory and steering metrics "
                        "(intended automation / Manual Driving; 3.3.1.2-3.3.2.4)", tuple(header), tuple(rows),
                        note="S.E. is the standard error of the obstacle values (sample SD / sqrt(n)); Excursion "
                             "and Take-over Time do not apply to Manual Driving."))
    if study.survey is not None:
        items = sorted(study.survey["item"].unique())
        header = ["evasion scheme"] + [h for it in items
                                       for h in (f"{it}: mean (1-5)", f"{it}: S.E. (1-5)", f"{it}: n (participants)")]
        rows = []
        for s in _order(study.survey["scheme"], CH3_SCHEMES):
            row = [scheme_label(s)]
            for it in items:
                g = study.survey[(study.survey["scheme"] == s) & (study.survey["item"] == it)]
                mean, se, n = _mean_se(g["rating"])
                row += [_num(mean), _num(se), str(n)]
            rows.append(tuple(row))
        tables.append(Table("table-3-survey", "Subjective ratings (3.3.3; 1 Very Low - 5 Very High)", tuple(header),
                            tuple(rows)))
    return tables


# --------------------------------------------------------------------------------------------
# trajectories from the logs


@dataclasses.dataclass(frozen=True)
class _Encounter:
    scheme: str
    level: str
    hit: int
    participant: str
    obstacle: tuple  # (lateral offset, semi_along, semi_across) (m)
    station: np.ndarray  # grid relative to the obstacle center (m)
    offset: np.ndarray  # lateral offset from the centerline on the grid (m), NaN outside the log
    time: np.ndarray  # grid relative to reaching the obstacle station (s)
    signals: dict  # channel -> values on the time grid (deg, N m), folded into the evasion direction


STATION_WINDOW = (-60.0, 80.0)
"""Stations (m) from the obstacle center shown in the trajectory figures."""

TIME_WINDOW = (-2.0, 3.0)
"""Time (s) from reaching the obstacle station shown in the steering and torque figure."""

_SIGNALS = {"steering_angle": 180.0 / math.pi, "automation_setpoint": 180.0 / math.pi,
            "driver_setpoint": 180.0 / math.pi, "driver_torque": 1.0, "automation_torque": 1.0}


def _log_path(study: StudyData, run_id: str) -> Path:
    if study.runs is not None and "log" in study.runs.columns:
        hit = study.runs.loc[study.runs["run_id"] == run_id, "log"]
        if len(hit) and isinstance(hit.iloc[0], str) and hit.iloc[0]:
            return study.study_dir / hit.iloc[0]
    return study.study_dir / "logs" / f"{run_id}.parquet"


def _centerline_of(meta, cache):
    from sharedsteer.scenarios.run import road_of
    from sharedsteer.scenarios.scenario import scenario_from_dict

    sc = scenario_from_dict(meta["scenario"], "log metadata")
    if sc.track not in cache:
        cache[sc.track] = road_of(sc).centerline
    return cache[sc.track]


def _estimated_channels(t, channels, scheme) -> tuple[dict, str]:
    """Driver setpoint and torques by the interaction inverse (eq. 3.5) when the log lacks them.

    A person's log has the steering angle and the automation setpoint but not theta_H (spec
    3.2.5: it is estimated); the Table 3.1 impedances of the scheme invert the wheel dynamics,
    as :func:`sharedsteer.analysis.metrics.obstacle_metrics` does for the peak metrics.

    Returns
    -------
    (estimated, reason) : dict of arrays, str
        ``reason`` says why nothing was estimated when something was missing ("" otherwise).
    """
    from sharedsteer.analysis.interaction import estimate_driver_setpoint
    from sharedsteer.models.steering import TABLE_3_1

    wanted = [c for c in ("driver_setpoint", "driver_torque", "automation_torque") if c not in channels]
    if not wanted:
        return {}, ""
    params = TABLE_3_1.get(scheme)
    if params is None:
        return {}, f"scheme {scheme!r} has no Table 3.1 impedances"
    if "steering_angle" not in channels:
        return {}, "the log has no steering_angle"
    theta_a = channels.get("automation_setpoint")
    if theta_a is None:
        if params.automation_impedance > 0:
            return {}, "the log has no automation_setpoint, which the inverse needs for this scheme"
        theta_a = np.zeros_like(t)
    try:
        est = estimate_driver_setpoint(t, channels["steering_angle"], theta_a,
                                       automation_impedance=params.automation_impedance,
                                       arm_stiffness=params.arm_stiffness, arm_damping=params.arm_damping,
                                       inertia=params.inertia, centering_stiffness=params.centering_stiffness)
    except InputError as exc:
        return {}, str(exc)
    return {c: est[c] for c in wanted}, ""


def encounter_traces(study: StudyData, *, max_per_cell: int = 60,
                     station_step: float = 0.5, time_step: float = 0.02) -> tuple[list[_Encounter], list[str]]:
    """Trajectories around each obstacle, read lazily from the logs, at most ``max_per_cell`` per cell.

    A log is read once for all its selected obstacles and dropped before the next. Station and
    lateral offset come from the log's ``station`` and ``lateral_offset`` channels, or from ``x``
    and ``y`` with the centerline of the track in the run metadata
    (:func:`sharedsteer.analysis.metrics.frenet`); the obstacle's station, offset and size from
    the metadata's ``obstacles`` (index ``obstacle_index``). In Chapter 3, a log without the
    driver setpoint or torques (a person's) gets them from the interaction inverse of eq. 3.5
    with the scheme's Table 3.1 impedances.

    Returns
    -------
    (encounters, notes) : list, list of str
        ``notes`` say which logs could not be used and why.
    """
    from sharedsteer.analysis.metrics import evasion_direction, frenet
    from sharedsteer.sim.log import read_log

    if max_per_cell < 1:
        raise InputError(f"max_per_cell must be >= 1, got {max_per_cell}")
    obs = study.obstacles
    level = "fault" if study.chapter == 2 else "automation_behavior"
    chosen = (obs.sort_values(["run_id", "obstacle_index"]).groupby(["scheme", level], sort=False)
              .head(max_per_cell))
    s_grid = np.arange(STATION_WINDOW[0], STATION_WINDOW[1] + 1e-9, station_step)
    t_grid = np.arange(TIME_WINDOW[0], TIME_WINDOW[1] + 1e-9, time_step)
    out, notes, cache = [], [], {}
    for run_id, rows in chosen.groupby("run_id", sort=True):
        path = _log_path(study, str(run_id))
        try:
            log = read_log(path)
        except InputError as exc:
            notes.append(f"{run_id}: {exc}")
            continue
        d, meta = log.data, log.metadata
        specs = meta.get("obstacles") or []
        if "time" not in d.columns:
            notes.append(f"{run_id}: the log has no time channel")
            continue
        try:
            if "station" in d.columns and "lateral_offset" in d.columns:
                st, off = d["station"].to_numpy(float), d["lateral_offset"].to_numpy(float)
            elif "x" in d.columns and "y" in d.columns and "scenario" in meta:
                st, off = frenet(d["x"].to_numpy(float), d["y"].to_numpy(float), _centerline_of(meta, cache))
            else:
                notes.append(f"{run_id}: the log has neither station/lateral_offset nor x/y with a scenario")
                continue
        except InputError as exc:
            notes.append(f"{run_id}: {exc}")
            continue
        t = d["time"].to_numpy(float)
        channels = {ch: d[ch].to_numpy(float) for ch in _SIGNALS if ch in d.columns}
        if study.chapter == 3:
            scheme = str(rows["scheme"].iloc[0])
            estimated, why = _estimated_channels(t, channels, scheme)
            if why:
                notes.append(f"{run_id}: driver setpoint not estimated: {why}")
            channels.update(estimated)
        for _, r in rows.iterrows():
            k = int(r["obstacle_index"])
            if k >= len(specs):
                notes.append(f"{run_id}: obstacle {k} is not in the log metadata's obstacles")
                continue
            o = specs[k]
            so, oo = float(o["station"]), float(o.get("lateral_offset", 0.0))
            a = float(o.get("semi_axis_along") or 0.0) or float(o.get("radius") or 0.0)
            b = float(o.get("semi_axis_across") or 0.0) or float(o.get("radius") or 0.0)
            rel = st - so
            inside = (rel >= STATION_WINDOW[0] - 5) & (rel <= STATION_WINDOW[1] + 5)
            if inside.sum() < 2:
                notes.append(f"{run_id}: the log does not pass obstacle {k}")
                continue
            # station can stall or step back by a sample; keep it non-decreasing for interpolation
            rs = np.maximum.accumulate(rel[inside])
            grid_off = np.interp(s_grid, rs, off[inside], left=np.nan, right=np.nan)
            direction = evasion_direction(off[inside] - oo)
            t_pass = float(np.interp(0.0, rs, t[inside])) if rs[0] <= 0.0 <= rs[-1] else math.nan
            signals = {}
            if math.isfinite(t_pass):
                for ch, values in channels.items():
                    signals[ch] = direction * _SIGNALS[ch] * np.interp(t_pass + t_grid, t, values,
                                                                       left=np.nan, right=np.nan)
            out.append(_Encounter(str(r["scheme"]), str(r[level]), int(r["hit"]), str(r["participant"]),
                                  (oo, a, b), s_grid, grid_off, t_grid, signals))
        del log, d
    return out, notes


# --------------------------------------------------------------------------------------------
# figures


@dataclasses.dataclass(frozen=True)
class _Figure:
    name: str
    title: str
    caption: str
    png: Path
    svg: Path


def _flat_comparisons(model: ModelReport | None, factor, within_factor, groups, series, by_group: bool):
    """``(i, j, p_adjusted)`` of the pairwise rows that a bar panel shows (flat indices g*S+s)."""
    if model is None or not model.estimable:
        return []
    out = []
    S = len(series)
    for r in model.pairwise:
        if r["factor"] != factor:
            continue
        w = r["within"] or {}
        if within_factor is None and w:
            continue
        if within_factor is not None and list(w) != [within_factor]:
            continue
        if by_group:  # bars of `factor` are the series, one group per level of within_factor
            if within_factor is None:
                continue
            g = groups.index(w[within_factor]) if w[within_factor] in groups else None
            if g is None or r["level_a"] not in series or r["level_b"] not in series:
                continue
            out.append((g * S + series.index(r["level_a"]), g * S + series.index(r["level_b"]), r["p_adjusted"]))
        else:  # one bar per group (levels of factor)
            if r["level_a"] not in groups or r["level_b"] not in groups:
                continue
            out.append((groups.index(r["level_a"]) * S, groups.index(r["level_b"]) * S, r["p_adjusted"]))
    return out


def _hit_pct(sub):
    n = len(sub)
    return (100.0 * sub["hit"].sum() / n if n else math.nan), (f"{int(sub['hit'].sum())}/{n}" if n else "")


def _ch2_figures(study, models, out_dir, published, encounters) -> list[_Figure]:
    obs = study.obstacles
    shared = _shared_schemes(obs)
    faults = [f for f in FAULTS if (obs["fault"] == f).any()]
    sh = obs[obs["scheme"].isin(shared)]
    hits = next((m for m in models if m.title.startswith("Obstacle Hits")), None)
    figs = []
    if shared and faults:
        from sharedsteer.studies.published import published_hits

        def one_level(factor, levels, labels):
            vals, labs, pub = [], [], []
            for lv in levels:
                v, lab = _hit_pct(sh[sh[factor] == lv])
                vals.append([v])
                labs.append([lab])
                # the published percentage of the same margin: summed over the other factor
                cells = [(lv, f) for f in FAULTS] if factor == "scheme" else [(s, lv) for s in shared]
                ps = [p for p in (published_hits(2, s, f) for s, f in cells) if p] if published else []
                pub.append([100.0 * sum(p[0] for p in ps) / sum(p[1] for p in ps) if ps else math.nan])
            return {"groups": [labels(lv) for lv in levels], "series": [""], "values": vals, "labels": labs,
                    "published": pub, "ylabel": "obstacles hit (%)",
                    "comparisons": _flat_comparisons(hits, factor, None, levels, [""], False)}

        p1 = one_level("scheme", shared, scheme_label)
        p1["title"] = "(a) by control condition"
        p2 = one_level("fault", faults, FAULT_LABELS.get)
        p2["title"] = "(b) by fault condition"
        figs.append(_save(bar_figure([p1, p2], title="Percent obstacle hits"), out_dir, "fig2_4_hits",
                          "Fig. 2.4: Percent obstacle hits", "Percent obstacles hit by control condition (a) and "
                          "fault condition (b), shared conditions; stars: Holm-adjusted pairwise GLMM tests "
                          "(* p < .05, ** p < .01, *** p < .001); black diamonds: published (spec)."))
        figs.append(_save(bar_figure(_grouped_hit_panels(sh, shared, faults, hits, published)),
                          out_dir, "fig2_5_hits_grouped", "Fig. 2.5: Percent obstacle hits, simple effects",
                          "(a) each fault condition grouped by control condition, (b) each control condition "
                          "grouped by fault condition; stars: Holm-adjusted pairwise tests within the group."))
    for metric, (num1, num2) in zip(CH2_METRICS, (("2_7", "2_8"), ("2_9", "2_10"))):
        name, unit, k = METRICS[metric]
        model = next((m for m in models if m.title.startswith(name)), None)
        if not (shared and faults):
            break
        p = []
        for factor, levels, labels, tag in (("scheme", shared, scheme_label, "(a) by control condition"),
                                           ("fault", faults, FAULT_LABELS.get, "(b) by fault condition")):
            ms = [_mean_se(sh.loc[sh[factor] == lv, metric] * k) for lv in levels]
            p.append({"title": tag, "groups": [labels(lv) for lv in levels], "series": [""],
                      "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms],
                      "ylabel": f"{name} ({unit})",
                      "comparisons": _flat_comparisons(model, factor, None, levels, [""], False)})
        figs.append(_save(bar_figure(p, title=f"Mean {name}"), out_dir, f"fig{num1}_{metric}",
                          f"Fig. {num1.replace('_', '.')}: Mean {name}",
                          f"Mean {name} ({unit}) +-1 standard error by control (a) and fault condition (b); "
                          "stars: Holm-adjusted pairwise LMM tests."))
        panels = []
        for outer, inner, ofac, ifac, olab, ilab, tag in (
                (shared, faults, "scheme", "fault", scheme_label, FAULT_LABELS.get, "(a) fault grouped by control"),
                (faults, shared, "fault", "scheme", FAULT_LABELS.get, scheme_label, "(b) control grouped by fault")):
            vals, errs = [], []
            for o in outer:
                ms = [_mean_se(sh.loc[(sh[ofac] == o) & (sh[ifac] == i), metric] * k) for i in inner]
                vals.append([m[0] for m in ms])
                errs.append([m[1] for m in ms])
            panels.append({"title": tag, "groups": [olab(o) for o in outer], "series": [ilab(i) for i in inner],
                           "values": vals, "errors": errs, "ylabel": f"{name} ({unit})",
                           "comparisons": _flat_comparisons(model, ifac, ofac, outer, inner, True)})
        figs.append(_save(bar_figure(panels, title=f"Mean {name}, simple effects"), out_dir,
                          f"fig{num2}_{metric}_grouped", f"Fig. {num2.replace('_', '.')}: Mean {name}, simple effects",
                          f"Mean {name} ({unit}) +-1 standard error; stars: Holm-adjusted pairwise tests within "
                          "the group."))
    if encounters:
        figs.append(_trajectory(encounters, study, out_dir, "fig2_6_trajectories",
                                "Fig. 2.6: Trajectories around the obstacles",
                                "Lateral offset from the centerline around each obstacle per control and fault "
                                "condition: black line 50th percentile, band 5th-95th percentile, grey lines "
                                "individual trajectories (capped), obstacles to scale in red."))
    return figs


def _grouped_hit_panels(sh, shared, faults, hits, published):
    from sharedsteer.studies.published import published_hits

    panels = []
    for outer, inner, ofac, ifac, olab, ilab, tag in (
            (shared, faults, "scheme", "fault", scheme_label, FAULT_LABELS.get, "(a) fault grouped by control"),
            (faults, shared, "fault", "scheme", FAULT_LABELS.get, scheme_label, "(b) control grouped by fault")):
        vals, labs, pub = [], [], []
        for o in outer:
            row_v, row_l, row_p = [], [], []
            for i in inner:
                v, lab = _hit_pct(sh[(sh[ofac] == o) & (sh[ifac] == i)])
                row_v.append(v)
                row_l.append(lab)
                s, f = (o, i) if ofac == "scheme" else (i, o)
                pv = published_hits(2, s, f) if published else None
                row_p.append(100.0 * pv[0] / pv[1] if pv else math.nan)
            vals.append(row_v)
            labs.append(row_l)
            pub.append(row_p)
        panels.append({"title": tag, "groups": [olab(o) for o in outer], "series": [ilab(i) for i in inner],
                       "values": vals, "labels": labs, "published": pub, "ylabel": "obstacles hit (%)",
                       "comparisons": _flat_comparisons(hits, ifac, ofac, outer, inner, True)})
    return panels


def _ch3_figures(study, models, out_dir, published, encounters) -> list[_Figure]:
    from sharedsteer.studies.published import CHAPTER3_MEANS, published_hits

    obs = study.obstacles
    schemes = _order(obs["scheme"], CH3_SCHEMES)
    figs = []
    # Fig. 3.9: groups are the obstacle types, bars the schemes
    groups = [g for g in (("intended", "Intended / Manual"), ("idle", "Idle"), ("adversarial", "Adversarial"))
              if (obs["automation_behavior"].isin(["intended", "manual"] if g[0] == "intended" else [g[0]])).any()]
    vals, labs, pub, comps = [], [], [], []
    S = len(schemes)
    for gi, (b, _) in enumerate(groups):
        sel = obs["automation_behavior"].isin(["intended", "manual"] if b == "intended" else [b])
        rv, rl, rp = [], [], []
        for s in schemes:
            v, lab = _hit_pct(obs[sel & (obs["scheme"] == s)])
            rv.append(v)
            rl.append(lab)
            pv = published_hits(3, s, "manual" if s == "manual" and b == "intended" else b) if published else None
            rp.append(100.0 * pv[0] / pv[1] if pv else math.nan)
        vals.append(rv)
        labs.append(rl)
        pub.append(rp)
        title = ("Obstacle Hits, intended automation / Manual Driving" if b == "intended"
                 else f"Obstacle Hits, {b} automation")
        model = next((m for m in models if m.title == title), None)
        for (i, j, p) in _flat_comparisons(model, "scheme", None, schemes, [""], False):
            comps.append((gi * S + i, gi * S + j, p))  # i, j are scheme indices here (S = 1 above)
    if groups and schemes:
        figs.append(_save(bar_figure([{"title": "", "groups": [g[1] for g in groups],
                                       "series": [scheme_label(s) for s in schemes], "values": vals,
                                       "labels": labs, "published": pub, "ylabel": "obstacles hit (%)",
                                       "comparisons": comps}], title="Percent obstacle hits"),
                          out_dir, "fig3_9_hits", "Fig. 3.9: Percent obstacle hits",
                          "Hits/obstacles above each bar; stars: Bonferroni-adjusted pairwise tests (Poisson for "
                          "intended / manual, GLMM for idle and adversarial; * p < .05, ** p < .01, *** p < .001); "
                          "black diamonds: published (spec)."))
    main = obs[obs["automation_behavior"].isin(["intended", "manual"])]

    def metric_panel(metric, tag):
        name, unit, k = METRICS[metric]
        model = next((m for m in models if m.title.startswith(name)), None)
        present = [s for s in schemes if main.loc[main["scheme"] == s, metric].notna().any()]
        ms = [_mean_se(main.loc[main["scheme"] == s, metric] * k) for s in present]
        pubv = [[CHAPTER3_MEANS.get(s, {}).get(metric, math.nan) if published else math.nan] for s in present]
        return {"title": f"{tag} {name}", "groups": [scheme_label(s) for s in present], "series": [""],
                "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms], "published": pubv,
                "ylabel": f"{name} ({unit})",
                "comparisons": _flat_comparisons(model, "scheme", None, present, [""], False)}

    for name, metrics, title in (("fig3_10_excursion", ("peak_excursion", "excursion_time"), "Fig. 3.10"),
                                 ("fig3_12_steering", ("peak_steering_angle", "peak_driver_setpoint"), "Fig. 3.12"),
                                 ("fig3_13_torque_lag", ("peak_driver_torque", "driver_lag"), "Fig. 3.13")):
        panels = [metric_panel(m, f"({chr(97 + i)})") for i, m in enumerate(metrics)]
        if name == "fig3_13_torque_lag" and study.survey is not None:
            item = next((it for it in sorted(study.survey["item"].unique()) if "control" in str(it)), None)
            if item is not None:
                model = next((m for m in models if m.title == f"Survey rating: {item}"), None)
                present = _order(study.survey["scheme"], CH3_SCHEMES)
                per = study.survey[study.survey["item"] == item]
                ms = [_mean_se(per.loc[per["scheme"] == s, "rating"]) for s in present]
                panels.append({"title": f"(c) rating: {item}", "groups": [scheme_label(s) for s in present],
                               "series": [""], "values": [[m[0]] for m in ms], "errors": [[m[1]] for m in ms],
                               "ylabel": "rating (1-5)",
                               "comparisons": _flat_comparisons(model, "scheme", None, present, [""], False)})
        panels = [p for p in panels if p["groups"]]
        if panels:
            figs.append(_save(bar_figure(panels), out_dir, name, f"{title}: Means with standard errors",
                              "Means +-1 standard error (intended automation / Manual Driving); stars: "
                              "Bonferroni-adjusted pairwise tests; black diamonds: published (spec) means."))
    if encounters:
        figs.append(_trajectory(encounters, study, out_dir, "fig3_8_trajectories",
                                "Fig. 3.8: Trajectories around the obstacles",
                                "Lateral offset from the road centerline around each obstacle per evasion scheme "
                                "and automation behaviour: individual trajectories (grey, capped), median and "
                                "5th-95th percentile band; obstacles to scale in red; hits/obstacles and N."))
        fig = _steering_figure(encounters, schemes)
        if fig is not None:
            figs.append(_save(fig, out_dir, "fig3_11_steering_torque",
                              "Fig. 3.11: Steering angle and torque trajectories",
                              "Mean steering angle theta_S (solid), automation setpoint theta_A (dashed), driver "
                              "setpoint theta_H (dash-dot) and driver / automation torque, intended automation and "
                              "Manual Driving, aligned at reaching the obstacle station and folded into the "
                              "evasion direction; shaded: 95 % confidence interval of the mean."))
    return figs


def _trajectory(encounters, study, out_dir, name, title, caption) -> _Figure:
    level = "fault" if study.chapter == 2 else "automation_behavior"
    preferred = CH2_SHARED + CH2_BASELINE if study.chapter == 2 else CH3_SCHEMES
    schemes = _order([e.scheme for e in encounters], preferred)
    levels = _order([e.level for e in encounters], FAULTS if study.chapter == 2 else BEHAVIOURS)
    labels = dict(FAULT_LABELS) if study.chapter == 2 else dict(BEHAVIOUR_LABELS)
    if study.chapter == 3:  # Manual Driving is compared with intended automation (Fig. 3.8)
        labels["intended"] = labels["manual"] = "Intended / Manual"
        levels = list(dict.fromkeys(["intended" if lv == "manual" else lv for lv in levels]))
    obs = study.obstacles
    cells = []
    for s in schemes:
        for lv in levels:
            same = ("intended", "manual") if study.chapter == 3 and lv == "intended" else (lv,)
            es = [e for e in encounters if e.scheme == s and e.level in same]
            if not es:
                continue
            allrows = obs[(obs["scheme"] == s) & obs[level].isin(same)]
            shapes = list(dict.fromkeys(e.obstacle for e in es))
            cells.append({"row": scheme_label(s), "column": labels.get(lv, lv), "station": es[0].station,
                          "offsets": np.vstack([e.offset for e in es]),
                          "obstacles": [(0.0, o, a, b) for (o, a, b) in shapes],
                          "inset": study.chapter == 3,
                          "text": f"hits {int(allrows['hit'].sum())}/{len(allrows)}, "
                                  f"N = {allrows['participant'].nunique()}, plotted {len(es)}"})
    fig = trajectory_figure(cells, columns=list(dict.fromkeys(labels.get(lv, lv) for lv in levels)),
                            rows=[scheme_label(s) for s in schemes], title=title)
    return _save(fig, out_dir, name, title, caption)


def _band(matrix):
    m = np.asarray(matrix, dtype=float)
    n = np.sum(np.isfinite(m), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # columns without data stay NaN
        mean = np.nanmean(m, axis=0)
        se = np.nanstd(m, axis=0, ddof=1) / np.sqrt(n)
    half = np.where(n > 1, _Z95 * se, np.nan)
    return mean, mean - half, mean + half


def _steering_figure(encounters, schemes):
    panels = []
    for s in schemes:
        es = [e for e in encounters if e.scheme == s and e.level in ("intended", "manual") and e.signals]
        if not es:
            continue
        t = es[0].time
        for group, channels, ylabel in (
                ("angles", (("steering_angle", "theta_S", "-", "C0"), ("automation_setpoint", "theta_A", "--", "C1"),
                            ("driver_setpoint", "theta_H", "-.", "C2")), "angle (deg)"),
                ("torques", (("driver_torque", "tau_H", "-.", "C2"), ("automation_torque", "tau_A", "--", "C1")),
                 "torque (N m)")):
            lines = []
            for ch, lab, style, color in channels:
                if s in SCHEMES_WITHOUT_AUTOMATION and ch.startswith("automation"):
                    continue  # logged for reference only: no automation acts on the wheel
                rows = [e.signals[ch] for e in es if ch in e.signals]
                if rows:
                    mean, lo, hi = _band(np.vstack(rows))
                    lines.append({"label": f"{lab} (n = {len(rows)})", "mean": mean, "low": lo, "high": hi,
                                  "style": style, "color": color})
            if lines:
                panels.append({"title": f"{scheme_label(s)}: {group}", "ylabel": ylabel, "time": t, "lines": lines})
    if not panels:
        return None
    return timeseries_figure(panels, columns=2, title="Steering angle and torque trajectories")


def _save(fig, out_dir, name, title, caption) -> _Figure:
    png, svg = save_figure(fig, out_dir, name)
    return _Figure(name, title, caption, png, svg)


# --------------------------------------------------------------------------------------------
# HTML


_CSS = """
body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.82em}
th,td{border:1px solid #bbb;padding:2px 6px;text-align:right}
th{background:#eee;text-align:center} td:first-child,th:first-child{text-align:left}
.wide{overflow-x:auto} .txt td:nth-child(-n+3){text-align:left}
figure{margin:1em 0 2em} figure img{max-width:100%} figcaption{font-size:0.85em;color:#444}
.ne{color:#a00} .note{font-size:0.85em;color:#555}
"""


def _e(v) -> str:
    return html.escape(str(v))


def _header_html(header) -> str:
    """One header row, or two when headers read ``"group: column"`` (the spec's layout: the
    fault or behaviour spans its columns)."""
    split = [h.split(": ", 1) if ": " in h else [None, h] for h in header]
    if all(g is None for g, _ in split):
        return "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"
    top, sub, i = [], [], 0
    while i < len(split):
        g, name = split[i]
        if g is None:
            top.append(f'<th rowspan="2">{_e(name)}</th>')
            i += 1
            continue
        j = i
        while j < len(split) and split[j][0] == g:
            sub.append(f"<th>{_e(split[j][1])}</th>")
            j += 1
        top.append(f'<th colspan="{j - i}">{_e(g)}</th>')
        i = j
    return "<tr>" + "".join(top) + "</tr><tr>" + "".join(sub) + "</tr>"


def _table_html(t: Table) -> str:
    body = "".join("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>" for row in t.rows)
    note = f'<p class="note">{_e(t.note)}</p>' if t.note else ""
    return (f'<h3 id="{_e(t.id)}">{_e(t.title)}</h3><div class="wide"><table>{_header_html(t.header)}'
            f"{body}</table></div>{note}")


def format_p(p) -> str:
    """A p value the way the spec prints it: ``< .001`` below .001, three decimals otherwise.

    >>> format_p(0.0004), format_p(0.0372), format_p(float("nan"))
    ('< .001', '.037', '–')
    """
    if p is None or not math.isfinite(float(p)):
        return "–"
    p = float(p)
    return "< .001" if p < 0.001 else f"{p:.3f}".replace("0.", ".", 1)


def _stat(v) -> str:
    if v["kind"] == "F":
        return f"F({v['df1']}, {v['df2']:.0f}) = {v['statistic']:.3f}"
    return f"chi2({v['df1']}) = {v['statistic']:.3f}"


def _level(v) -> str:
    if v in FAULT_LABELS:
        return FAULT_LABELS[v]
    if v in BEHAVIOUR_LABELS and v != "manual":  # "manual" is the Manual Driving scheme
        return BEHAVIOUR_LABELS[v]
    return scheme_label(v)


def _model_html(m: ModelReport, idx: int) -> str:
    head = (f'<h3 id="model-{idx}">{_e(m.title)}</h3><p>{_e(m.model)}; formula <code>{_e(m.formula)}</code>; '
            f"{m.n_obs} observations.</p>")
    if not m.estimable:
        return head + f'<p class="ne">not estimable: {_e(m.reason)}</p>'
    rows = "".join(f"<tr><td>{_e(t['term'])}</td><td>{_e(_stat(t))}</td><td>{_e(format_p(t['p']))}</td>"
                   f"<td>{significance_stars(t['p'])}</td></tr>" for t in m.tests)
    out = head + ("<table><tr><th>term</th><th>test statistic (-)</th><th>p (-)</th><th>significance</th></tr>"
                  f"{rows}</table>")
    if m.simple_effects:
        rows = "".join(f"<tr><td>{_e(s['factor'])}</td><td>{_e(s['within'])} = {_e(_level(s['level']))}</td>"
                       f"<td>{_e(_stat(s))}</td><td>{_e(format_p(s['p']))}</td>"
                       f"<td>{significance_stars(s['p'])}</td></tr>"
                       for s in m.simple_effects)
        out += ("<p>Simple main effects:</p><table class='txt'><tr><th>factor</th><th>within</th>"
                "<th>test statistic (-)</th>"
                f"<th>p (-)</th><th>significance</th></tr>{rows}</table>")
    if m.pairwise:
        adj = "Holm (sequential Bonferroni)" if m.adjustment == "holm" else "Bonferroni"
        rows = "".join(
            f"<tr><td>{_e(r['factor'])}</td>"
            f"<td>{_e(', '.join(f'{k} = {_level(v)}' for k, v in r['within'].items()) or 'all')}</td>"
            f"<td>{_e(_level(r['level_a']))} vs {_e(_level(r['level_b']))}</td><td>{_effect(r['effect'])}</td>"
            f"<td>[{_effect(r['ci_low'])}, {_effect(r['ci_high'])}]</td><td>{_e(format_p(r['p']))}</td>"
            f"<td>{_e(format_p(r['p_adjusted']))}</td><td>{significance_stars(r['p_adjusted'])}</td></tr>"
            for r in m.pairwise)
        out += (f"<p>Pairwise comparisons ({_e(adj)} adjusted within each family):</p><div class='wide'>"
                f"<table class='txt'><tr><th>factor</th>"
                f"<th>within</th><th>comparison</th><th>{_e(m.effect)}</th><th>95 % CI ({_e(m.effect)})</th>"
                f"<th>p unadjusted (-)</th><th>p adjusted (-)</th><th>significance</th></tr>{rows}</table></div>")
    if m.warnings:
        out += "<ul class='note'>" + "".join(f"<li>{_e(w)}</li>" for w in m.warnings) + "</ul>"
    return out


def _figure_html(f: _Figure) -> str:
    data = base64.b64encode(f.png.read_bytes()).decode("ascii")
    rel_png = Path("figures") / f.png.name
    rel_svg = Path("figures") / f.svg.name
    return (f'<figure id="{_e(f.name)}"><h3>{_e(f.title)}</h3>'
            f'<img alt="{_e(f.title)}" src="data:image/png;base64,{data}">'
            f'<figcaption>{_e(f.caption)} Files: <a href="{_e(rel_png.as_posix())}">{_e(rel_png.name)}</a>, '
            f'<a href="{_e(rel_svg.as_posix())}">{_e(rel_svg.name)}</a>.</figcaption></figure>')


def _html(study, tables, models, figures, notes, csv_name, published, validation=None, power_html: str = "") -> str:
    from sharedsteer import __version__

    trials = study.summary.get("trials") or {}
    toc = ['<li><a href="#tables">Tables</a><ul>']
    toc += [f'<li><a href="#{_e(t.id)}">{_e(t.title)}</a></li>' for t in tables]
    toc += ['</ul></li><li><a href="#statistics">Statistical tests</a><ul>']
    toc += [f'<li><a href="#model-{i}">{_e(m.title)}</a>{"" if m.estimable else " (not estimable)"}</li>'
            for i, m in enumerate(models)]
    toc += ['</ul></li><li><a href="#figures">Figures</a><ul>']
    toc += [f'<li><a href="#{_e(f.name)}">{_e(f.title)}</a></li>' for f in figures]
    toc += ['</ul></li>' + ('<li><a href="#power">Power analysis</a></li>' if power_html else "")
            + '<li><a href="#notes">Notes</a></li>']
    if validation is not None:
        toc.append(f'<li><a href="{_e(validation.name)}">Validation against the published results</a></li>')
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>Study report: {_e(study.name)}</title><style>{_CSS}</style></head><body>",
        f"<h1>Study report: {_e(study.name)} (Chapter {study.chapter} analysis)</h1>",
        f"<p>Study directory <code>{_e(study.study_dir)}</code>; {study.obstacles['participant'].nunique()} "
        f"participants with obstacle rows; {len(study.obstacles)} obstacles; trials: "
        f"{_e(', '.join(f'{v} {k}' for k, v in trials.items()) or 'unknown')}. sharedsteer {_e(__version__)}, "
        f"written {_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}. Per-obstacle metrics: "
        f"<a href='{_e(csv_name)}'>{_e(csv_name)}</a>."
        + (" Columns and markers labelled <em>published (spec)</em> are the dissertation's values."
           if published else "")
        + (f" Every published number beside the study's, calibrated or predicted, and the published directions: "
           f"<a href='{_e(validation.name)}'>{_e(validation.name)}</a> (`sharedsteer study validate`)."
           if validation is not None else "")
        + "</p>",
        "<h2>Contents</h2><ul>" + "".join(toc) + "</ul>",
        '<h2 id="tables">Tables</h2>', *(_table_html(t) for t in tables),
        '<h2 id="statistics">Statistical tests</h2>',
        "<p class='note'>Significance: * p &lt; .05, ** p &lt; .01, *** p &lt; .001 (adjusted p for pairwise "
        "comparisons). Effect sizes: odds ratio (GLMM), rate ratio (Poisson) and mean difference (LMM, ANOVA) "
        "of the first level relative to the second, with 95 % confidence intervals.</p>",
        *(_model_html(m, i) for i, m in enumerate(models)),
        '<h2 id="figures">Figures</h2>', *(_figure_html(f) for f in figures),
        *(['<h2 id="power">Power analysis</h2>', power_html] if power_html else []),
        '<h2 id="notes">Notes</h2><ul class="note">' + "".join(f"<li>{_e(n)}</li>" for n in notes)
        + ("" if notes else "<li>none</li>") + "</ul>",
        "</body></html>",
    ]
    return "\n".join(parts)


# --------------------------------------------------------------------------------------------
# the report


@dataclasses.dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote.

    Attributes
    ----------
    html : pathlib.Path
        The self-contained report.
    figures : dict
        Figure name -> (png path, svg path).
    obstacles_csv : pathlib.Path
        The per-obstacle metrics.
    tables : list of Table
    models : list of ModelReport
    notes : list of str
        What was left out and why (unreadable logs, models not estimable).
    validation : pathlib.Path or None
        ``validation.html`` (with ``validation.json``) beside the report; None with
        ``published=False`` or when it could not be written (a note says why).
    """

    html: Path
    figures: dict
    obstacles_csv: Path
    tables: list
    models: list
    notes: list
    validation: Path | None = None


def _write_validation(study: StudyData, out_dir: Path, notes: list) -> Path | None:
    """``validation.html`` and ``validation.json`` beside the report (``sharedsteer.studies.validate``)."""
    from sharedsteer.studies.validate import validate_study, write_html, write_json

    try:
        validation = validate_study(study.study_dir)
    except InputError as exc:
        notes.append(f"validation against the published results not written: {exc}")
        return None
    write_json(validation, out_dir / "validation.json")
    return write_html(validation, out_dir / "validation.html")


def build_report(study_dir: str | Path, out: str | Path, *, published: bool = True, trajectories: bool = True,
                 max_traces: int = 60) -> ReportResult:
    """Write the HTML report of a study directory, its figures (PNG, SVG) and per-obstacle CSV.

    Parameters
    ----------
    study_dir : str or pathlib.Path
        The study directory (``docs/studies.md``), virtual or with human participants.
    out : str or pathlib.Path
        The HTML file to write; ``figures/`` and the CSV go next to it.
    published : bool
        Show the spec's published values (``sharedsteer.studies.published``) beside the study's,
        labelled "published (spec)", and write ``validation.html`` and ``validation.json``
        (``sharedsteer study validate``) beside the report, linked from it.
    trajectories : bool
        Draw the trajectory figures (Figs. 2.6, 3.8, 3.11) from the logs.
    max_traces : int
        Obstacles read from the logs per condition cell (bounds the time and memory for big studies).

    Returns
    -------
    ReportResult
    """
    study = load_study(study_dir)
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out must name an .html file, got {out}")
    out_dir = out.parent if str(out.parent) else Path(".")
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    models = analyse_study(study)
    tables = study_tables(study, published=published)
    notes = [f"{m.title}: not estimable: {m.reason}" for m in models if not m.estimable]
    trials = study.summary.get("trials") or {}
    unfinished = {k: v for k, v in trials.items() if k != "completed" and v}
    if unfinished:
        notes.insert(0, "trials not completed (" + ", ".join(f"{v} {k}" for k, v in unfinished.items())
                     + "): their obstacles are not in this report; `sharedsteer study status DIR` lists them")
    encounters = []
    if trajectories:
        encounters, log_notes = encounter_traces(study, max_per_cell=max_traces)
        if log_notes:
            shown = log_notes[:20]
            notes += [f"trajectories: {n}" for n in shown]
            if len(log_notes) > len(shown):
                notes.append(f"trajectories: ... and {len(log_notes) - len(shown)} more log problems")
        if not encounters:
            notes.append("trajectories: no usable log; the trajectory figures are left out")
    figs = (_ch2_figures if study.chapter == 2 else _ch3_figures)(study, models, fig_dir, published, encounters)
    csv = out_dir / "obstacles.csv"
    if csv.resolve() == (study.study_dir / "obstacles.csv").resolve():
        csv = out_dir / "report_obstacles.csv"  # never overwrite the study's own input
    frame = study.obstacles.copy()
    for m in (CH2_METRICS if study.chapter == 2 else CH3_METRICS):
        name, unit, k = METRICS[m]
        if k != 1.0:
            frame[f"{m}_{unit}"] = frame[m] * k
    frame.to_csv(csv, index=False)
    validation = _write_validation(study, out_dir, notes) if published else None
    # a power analysis stored with the study (`study power ... --out DIR/power`) is shown too
    from sharedsteer.studies.power_report import find_power, power_section_html

    found = find_power(study.study_dir)
    power_html = power_section_html(found[0], found[1] / "figures" / "power_curves.png") if found else ""
    text = _html(study, tables, models, figs, notes, csv.name, published, validation, power_html)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)  # a reader never sees half a report
    return ReportResult(out, {f.name: (f.png, f.svg) for f in figs}, csv, tables, models, notes, validation)
