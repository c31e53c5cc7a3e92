"""The models of the study report (spec 2.2.6, 3.2.8): one :class:`ModelReport` per analysis.

Chapter 2: GLMM binary logistic ``hit ~ scheme * fault`` with a random intercept per participant
for the three shared conditions (main effects, interaction, simple main effects, pairwise with
sequential Bonferroni = Holm); LMM of RMS Lateral Deviation and Approach Distance with the same
terms. Chapter 3: Poisson regression of the hits per participant (intended automation and Manual
Driving, exposure = obstacles met); GLMM ``hit ~ scheme`` for idle and adversarial automation; LMM
``metric ~ scheme`` of the seven continuous metrics; univariate ANOVA of each survey item; pairwise
with Bonferroni (3.2.8). The fits are :mod:`sharedsteer.analysis.stats`; a model that the data
cannot carry is reported "not estimable" with the reason instead of stopping the report.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import stats as sps

from sharedsteer.analysis import stats
from sharedsteer.analysis.descriptive import Z95
from sharedsteer.analysis.modelfit import likelihood_ratio_offered
from sharedsteer.errors import InputError
from sharedsteer.studies.report.labels import scheme_label
from sharedsteer.studies.results import (CH2_BASELINE, CH2_METRICS, CH3_METRICS, CH3_SCHEMES, FAULTS, METRICS,
                                         StudyData, shared_schemes)

__all__ = ["ModelReport", "fit_model", "analyse_study"]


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
            # a separated cell makes its Wald test unable to reject (the estimate and its
            # standard error diverge together): the likelihood-ratio test is given beside it
            lr = kind in ("glmm", "poisson") and bool(fit.extra.get("_separated")) and likelihood_ratio_offered()
            if lr:
                for row, v in zip(tests, fit.tests(method="lr").values()):
                    row.update(statistic_lr=v["statistic"], p_lr=v["p"])
            simple, pairs = [], []
            for f in factors:
                pairs += _pairwise(fit, f, None, kind, adjustment, lr)
            if len(factors) == 2 and interaction:
                for f, g in (factors, factors[::-1]):
                    sat = fit.simple_effects(f, g, ddf="satterthwaite") if kind == "lmm" else {}
                    lrs = fit.simple_effects(f, g, method="lr") if lr else {}
                    for lvl, v in fit.simple_effects(f, g).items():
                        extra = {"df2_satterthwaite": sat[lvl]["df2"], "p_satterthwaite": sat[lvl]["p"]} if sat else {}
                        if lrs:
                            extra.update(statistic_lr=lrs[lvl]["statistic"], p_lr=lrs[lvl]["p"])
                        simple.append({"factor": f, "within": g, "level": lvl, **v, **extra})
                    pairs += _pairwise(fit, f, g, kind, adjustment, lr)
    except (InputError, np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        return not_estimable(f"the fit failed: {str(exc).splitlines()[0]}")
    return ModelReport(estimable=True, tests=tuple(tests), simple_effects=tuple(simple), pairwise=tuple(pairs),
                       warnings=tuple(notes) + tuple(fit.warnings), **base)


def _pairwise(fit, factor, by, kind, adjustment, lr: bool = False) -> list[dict]:
    out = []
    lrs = fit.pairwise(factor, by=by, method="lr") if lr else None
    for i, r in enumerate(fit.pairwise(factor, by=by)):
        est, se = r["estimate"], r["se"]
        q = sps.t.ppf(0.975, r["df"]) if r["df"] else Z95
        lo, hi = est - q * se, est + q * se
        if kind in ("glmm", "poisson"):  # link scale is log odds / log rate: report the ratio
            with np.errstate(over="ignore"):
                est, lo, hi = (float(np.exp(v)) if math.isfinite(v) else math.nan for v in (est, lo, hi))
        out.append({"factor": factor, "within": r.get("by") or {}, "level_a": r["level_a"], "level_b": r["level_b"],
                    "effect": est, "ci_low": lo, "ci_high": hi, "p": r["p"],
                    "p_adjusted": r["p_holm"] if adjustment == "holm" else r["p_bonferroni"]})
        if lrs is not None:
            q = lrs[i]
            out[-1].update(p_lr=q["p"], p_adjusted_lr=q["p_holm"] if adjustment == "holm" else q["p_bonferroni"])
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
        lv = {"scheme": shared_schemes(obs), "fault": list(FAULTS)}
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
