"""Statistics: known answers, independent implementations, statsmodels' documented results."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate, special
from scipy import stats as sps

from sharedsteer.analysis import stats as S
from sharedsteer.errors import InputError


def clustered_binary(rng, *, n_groups=40, per_cell=4, sigma=0.9):
    """3 x 3 factorial within participants, random intercept, known coefficients."""
    schemes, faults = ["a_as", "b_hsc", "c_ap"], ["hf", "af", "nf"]  # sorted = reference first
    beta = {"Intercept": -1.0, "scheme[T.b_hsc]": -0.6, "scheme[T.c_ap]": 0.4,
            "fault[T.hf]": 0.0, "fault[T.nf]": -0.8}
    rows = []
    b = rng.normal(0.0, sigma, n_groups)
    for g in range(n_groups):
        for s in schemes:
            for f in faults:
                eta = beta["Intercept"] + beta.get(f"scheme[T.{s}]", 0.0) + beta.get(f"fault[T.{f}]", 0.0) + b[g]
                eta += 0.9 if (s == "c_ap" and f == "hf") else 0.0
                for _ in range(per_cell):
                    rows.append({"participant": f"p{g:02d}", "scheme": s, "fault": f,
                                 "hit": int(rng.random() < special.expit(eta))})
    return pd.DataFrame(rows), beta


# --- multiple comparisons -------------------------------------------------------------------


def test_holm_and_bonferroni_agree_with_statsmodels(rng):
    from statsmodels.stats.multitest import multipletests

    for m in (1, 2, 5, 17):
        p = rng.random(m) ** 3
        p[0] = p[-1]  # a tie
        assert np.allclose(S.holm(p), multipletests(p, method="holm")[1], rtol=0, atol=1e-15)
        assert np.allclose(S.bonferroni(p), multipletests(p, method="bonferroni")[1], rtol=0, atol=1e-15)
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        S.holm([0.2, 1.5])


# --- GLMM -----------------------------------------------------------------------------------


def test_adaptive_quadrature_matches_direct_integration(rng):
    data, _ = clustered_binary(rng, n_groups=6, per_cell=2)
    design_beta = np.array([-0.9, -0.5, 0.3, 0.1, -0.7])
    sigma = 1.3
    formula = "hit ~ scheme + fault"
    # independent: integrate each participant's likelihood over b ~ N(0, sigma^2) with scipy quad
    fit_design = S._build_design(data, formula, levels=None, factors=None, extra=["participant"])
    eta_f = fit_design.X @ design_beta
    y = fit_design.y
    total = 0.0
    for g in data["participant"].unique():
        idx = (data["participant"] == g).to_numpy()

        def integrand(b, idx=idx):
            eta = eta_f[idx] + b
            return math.exp(np.sum(y[idx] * eta - np.logaddexp(0, eta))) * sps.norm.pdf(b, 0, sigma)

        val, _ = integrate.quad(integrand, -12 * sigma, 12 * sigma, epsabs=0, epsrel=1e-12, limit=200)
        total += math.log(val)
    agq = S.glmm_loglik(data, formula, "participant", design_beta, sigma, n_quadrature=25)
    laplace = S.glmm_loglik(data, formula, "participant", design_beta, sigma, n_quadrature=1)
    assert agq == pytest.approx(total, abs=1e-8)
    # Laplace is an approximation: close but not equal for 18 binary observations per cluster
    assert abs(laplace - total) < 0.05 * 6 and abs(laplace - total) > 1e-6


def test_glmm_recovers_known_parameters(rng):
    data, beta = clustered_binary(rng, n_groups=60, per_cell=6, sigma=0.9)
    fit = S.fit_glmm_binomial(data, "hit ~ scheme + fault", "participant")
    assert fit.converged
    coef = fit.coefficients()
    for name, true in beta.items():
        if name == "fault[T.hf]":
            continue  # the omitted interaction shifts it; checked in the interaction model below
        assert abs(coef[name]["estimate"] - true) < 3.5 * coef[name]["se"], name
    assert fit.random_effects["participant"] == pytest.approx(0.81, rel=0.35)
    full = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant")
    c = full.coefficients()
    assert abs(c["scheme[T.c_ap]:fault[T.hf]"]["estimate"] - 0.9) < 3.5 * c["scheme[T.c_ap]:fault[T.hf]"]["se"]
    assert full.tests()["scheme:fault"]["df2"] == len(data) - 9  # SPSS residual df
    assert full.loglik > fit.loglik


def test_glmm_interaction_tests_do_not_depend_on_the_reference_level(rng):
    data, _ = clustered_binary(rng, n_groups=20, per_cell=3)
    a = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant")
    b = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant",
                            levels={"scheme": ["c_ap", "b_hsc", "a_as"], "fault": ["nf", "af", "hf"]})
    assert a.loglik == pytest.approx(b.loglik, abs=1e-6)
    for term in ("scheme", "fault", "scheme:fault"):
        assert a.tests()[term]["statistic"] == pytest.approx(b.tests()[term]["statistic"], rel=1e-3)
    se_a = {(r["level_a"], r["level_b"]): r["p"] for r in a.pairwise("scheme", by="fault")
            if r["by"]["fault"] == "hf"}
    se_b = {(r["level_b"], r["level_a"]): r["p"] for r in b.pairwise("scheme", by="fault")
            if r["by"]["fault"] == "hf"}
    for k, v in se_a.items():
        assert se_b[k] == pytest.approx(v, rel=1e-3)


R_SCRIPT = r"""
suppressMessages(library(lme4))
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1])
d$scheme <- factor(d$scheme); d$fault <- factor(d$fault)
out <- c()
for (k in c(1, 10)) {
  m <- suppressWarnings(glmer(hit ~ scheme * fault + (1 | participant), data = d,
                              family = binomial, nAGQ = k))
  fe <- fixef(m); se <- sqrt(diag(as.matrix(vcov(m))))
  out <- rbind(out, data.frame(nagq = k, name = c(names(fe), names(se), "variance", "loglik"),
                               kind = c(rep("estimate", length(fe)), rep("se", length(se)), "variance", "loglik"),
                               value = c(unname(fe), unname(se), VarCorr(m)$participant[1], as.numeric(logLik(m)))))
}
write.csv(out, args[2], row.names = FALSE)
"""


def _lme4_name(name: str) -> str:
    # patsy "scheme[T.b_hsc]:fault[T.nf]" -> lme4 "schemeb_hsc:faultnf"
    return "(Intercept)" if name == "Intercept" else name.replace("[T.", "").replace("]", "")


def test_glmm_agrees_with_lme4_glmer(rng, tmp_path, require_executable):
    """Fixed effects, SEs, random-intercept variance and log-likelihood vs lme4::glmer.

    Tolerances: estimates within 0.02 standard errors, standard errors within 2 % (Laplace) and
    0.1 % (10-node quadrature), variance within 2 % (+1e-3 absolute), log-likelihood within 1e-3.
    lme4 stops on its own gradient tolerance (about 1e-3 on the deviance), which sets these;
    measured on this data: |d beta| <= 6e-4 (0.001 SE), SE 1.0 % / 2e-5, variance 0.1 % / 6e-5,
    log-likelihood 2e-4 / 1e-6 (Laplace / nAGQ = 10).
    """
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lme4")
    check = subprocess.run([rscript, "-e", "library(lme4)"], capture_output=True, text=True)
    if check.returncode != 0:
        pytest.skip("R package lme4 not installed; install it with: apt-get install --no-install-recommends r-cran-lme4")
    data, _ = clustered_binary(rng, n_groups=14, per_cell=5, sigma=1.0)
    csv, script, result = tmp_path / "d.csv", tmp_path / "fit.R", tmp_path / "out.csv"
    data.to_csv(csv, index=False)
    script.write_text(R_SCRIPT)
    run = subprocess.run([rscript, str(script), str(csv), str(result)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(result)
    for k in (1, 10):
        fit = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant", n_quadrature=k)
        r = ref[ref["nagq"] == k]
        est = r[r["kind"] == "estimate"].set_index("name")["value"]
        se = r[r["kind"] == "se"].set_index("name")["value"]
        coef = fit.coefficients()
        for name, c in coef.items():
            assert c["estimate"] == pytest.approx(est[_lme4_name(name)], abs=0.02 * c["se"]), (k, name)
            assert c["se"] == pytest.approx(se[_lme4_name(name)], rel=0.02 if k == 1 else 1e-3), (k, name)
        var = float(r[r["kind"] == "variance"]["value"].iloc[0])
        assert fit.random_effects["participant"] == pytest.approx(var, rel=0.02, abs=1e-3)
        ll = float(r[r["kind"] == "loglik"]["value"].iloc[0])
        assert fit.loglik == pytest.approx(ll, abs=1e-3)
        assert fit.loglik >= ll - 1e-4  # we reach at least lme4's maximum


def test_glmm_bad_inputs():
    good = pd.DataFrame({"hit": [0, 1, 0, 1], "scheme": ["a", "a", "b", "b"], "participant": [1, 2, 1, 2]})
    with pytest.raises(InputError, match="missing column"):
        S.fit_glmm_binomial(good, "hit ~ scheme", "person")
    with pytest.raises(InputError, match="missing column"):
        S.fit_glmm_binomial(good, "hit ~ scheme * fault", "participant")
    with pytest.raises(InputError, match="empty"):
        S.fit_glmm_binomial(good.iloc[:0], "hit ~ scheme", "participant")
    with pytest.raises(InputError, match="must be 0 or 1"):
        S.fit_glmm_binomial(good.assign(hit=[0, 2, 0, 1]), "hit ~ scheme", "participant")
    with pytest.raises(InputError, match="n_quadrature"):
        S.fit_glmm_binomial(good, "hit ~ scheme", "participant", n_quadrature=40)
    with pytest.raises(InputError, match="formula"):
        S.fit_glmm_binomial(good, "hit scheme", "participant")


def test_glmm_flags_separation():
    rng = np.random.default_rng(3)
    d = pd.DataFrame({"participant": np.repeat(np.arange(10), 20), "scheme": np.tile(["a", "b"], 100)})
    d["hit"] = np.where(d["scheme"] == "a", 0, (rng.random(200) < 0.4).astype(int))
    fit = S.fit_glmm_binomial(d, "hit ~ scheme", "participant")
    assert any("no events in cell (scheme=a)" in w for w in fit.warnings)


# --- LMM --------------------------------------------------------------------------------------


def test_lmm_reproduces_statsmodels_documented_dietox_results():
    """statsmodels' documentation (mixed_linear.html): Weight ~ Time, groups Pig, REML:
    Intercept 15.724 (0.788), Time 6.943 (0.033), Group Var 40.394, Scale 11.3669,
    Log-Likelihood -2404.7753."""
    import statsmodels

    path = Path(statsmodels.__file__).parent / "regression" / "tests" / "results" / "dietox.csv"
    if not path.exists():
        pytest.skip(f"statsmodels test data {path} not installed")
    data = pd.read_csv(path)[["Weight", "Time", "Pig"]]
    fit = S.fit_lmm(data, "Weight ~ Time", "Pig")
    c = fit.coefficients()
    assert c["Intercept"]["estimate"] == pytest.approx(15.724, abs=5e-4)
    assert c["Intercept"]["se"] == pytest.approx(0.788, abs=5e-4)
    assert c["Time"]["estimate"] == pytest.approx(6.943, abs=5e-4)
    assert c["Time"]["se"] == pytest.approx(0.033, abs=5e-4)
    assert fit.random_effects["Pig"] == pytest.approx(40.394, abs=5e-3)
    assert fit.scale == pytest.approx(11.3669, abs=5e-4)
    assert fit.loglik == pytest.approx(-2404.7753, abs=5e-4)
    assert fit.tests()["Time"]["statistic"] == pytest.approx(c["Time"]["z"] ** 2, rel=1e-9)
    assert fit.tests()["Time"]["df2"] == len(data) - 2


def test_lmm_recovers_a_scheme_effect(rng):
    n_p, per = 48, 8
    scheme = np.repeat(np.array(["cl", "ch", "df", "md"]), n_p // 4 * per)
    part = np.repeat(np.arange(n_p), per)
    effect = {"ch": 0.0, "cl": -0.3, "df": -0.4, "md": 1.1}
    y = 4.1 + np.vectorize(effect.get)(scheme) + rng.normal(0, 0.5, n_p)[part] + rng.normal(0, 0.3, part.size)
    fit = S.fit_lmm(pd.DataFrame({"y": y, "scheme": scheme, "participant": part}), "y ~ scheme", "participant")
    c = fit.coefficients()
    for lvl in ("cl", "df", "md"):  # reference = "ch" (sorted)
        assert abs(c[f"scheme[T.{lvl}]"]["estimate"] - effect[lvl]) < 3 * c[f"scheme[T.{lvl}]"]["se"]
    t = fit.tests()["scheme"]
    assert (t["df1"], t["df2"]) == (3, part.size - 4) and t["p"] < 1e-6


# --- Poisson ----------------------------------------------------------------------------------


def test_poisson_one_factor_is_log_group_means(rng):
    scheme = np.repeat(["ch", "cl", "md"], 16)
    rate = {"ch": 6 / 128, "cl": 29 / 128, "md": 76 / 128}
    hits = rng.poisson(8 * np.vectorize(rate.get)(scheme))
    d = pd.DataFrame({"hits": hits, "scheme": scheme, "obstacles": 8})
    fit = S.fit_poisson(d, "hits ~ scheme", exposure="obstacles")
    mean = d.groupby("scheme")["hits"].mean()
    c = fit.coefficients()
    assert c["Intercept"]["estimate"] == pytest.approx(math.log(mean["ch"] / 8), abs=1e-8)
    assert c["scheme[T.md]"]["estimate"] == pytest.approx(math.log(mean["md"] / mean["ch"]), abs=1e-8)
    # Wald chi-square of the factor agrees with statsmodels' own wald_test_terms
    import statsmodels.formula.api as smf

    ref = smf.glm("hits ~ scheme", d, family=__import__("statsmodels.api").api.families.Poisson(),
                  offset=np.log(d["obstacles"])).fit().wald_test_terms(scalar=True)
    assert fit.tests()["scheme"]["statistic"] == pytest.approx(float(ref.statistic[1]), rel=1e-8)
    assert fit.tests()["scheme"]["df2"] is None


def test_poisson_warns_about_a_level_without_events():
    d = pd.DataFrame({"hits": [0, 0, 0, 2, 3, 1], "scheme": ["df"] * 3 + ["cl"] * 3})
    fit = S.fit_poisson(d, "hits ~ scheme")
    assert any("scheme=df" in w for w in fit.warnings)


# --- ANOVA ----------------------------------------------------------------------------------


def test_anova_type3_agrees_with_statsmodels_sum_coding(rng):
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    a = rng.choice(["x", "y", "z"], 90)
    b = rng.choice(["p", "q"], 90)  # unbalanced, so Type I, II and III differ
    yv = rng.normal(0, 1, 90) + (a == "y") * 0.8 + (a == "z") * (b == "q") * 1.2
    d = pd.DataFrame({"a": a, "b": b, "y": yv})
    ours = S.anova_type3(d, "y ~ a * b")
    ref = anova_lm(smf.ols("y ~ C(a, Sum) * C(b, Sum)", d).fit(), typ=3)
    for term, key in (("a", "C(a, Sum)"), ("b", "C(b, Sum)"), ("a:b", "C(a, Sum):C(b, Sum)")):
        assert ours.tests()[term]["statistic"] == pytest.approx(ref.loc[key, "F"], rel=1e-9)
        assert ours.extra["anova_table"][term]["sum_sq"] == pytest.approx(ref.loc[key, "sum_sq"], rel=1e-9)
    assert ours.df_resid == ref.loc["Residual", "df"]


def test_simple_effect_is_the_one_way_anova_within_a_level(rng):
    a = np.tile(["x", "y", "z"], 40)
    b = np.repeat(["p", "q"], 60)
    yv = rng.normal(0, 1, 120) + (a == "z") * (b == "q") * 1.5
    d = pd.DataFrame({"a": a, "b": b, "y": yv})
    fit = S.anova_type3(d, "y ~ a * b")
    mse = fit.scale
    for lvl in ("p", "q"):
        sub = d[d["b"] == lvl]
        groups = [g["y"].to_numpy() for _, g in sub.groupby("a")]
        grand = sub["y"].mean()
        ss = sum(g.size * (g.mean() - grand) ** 2 for g in groups)
        expected = ss / 2 / mse  # between-cell SS within the level over the full-model error
        assert fit.simple_effects("a", "b")[lvl]["statistic"] == pytest.approx(expected, rel=1e-9)


def test_pairwise_is_the_pooled_t_test_with_bonferroni(rng):
    g = np.repeat(["cl", "ch", "df"], [15, 17, 16])
    yv = rng.normal(3, 1, g.size) + (g == "df") * -1.0
    d = pd.DataFrame({"g": g, "y": yv})
    fit = S.anova_type3(d, "y ~ g")
    mse = fit.scale
    rows = {(r["level_a"], r["level_b"]): r for r in fit.pairwise("g")}
    m = d.groupby("g")["y"].agg(["mean", "size"])
    raw = []
    for (i, j), r in rows.items():
        t = (m.loc[i, "mean"] - m.loc[j, "mean"]) / math.sqrt(mse * (1 / m.loc[i, "size"] + 1 / m.loc[j, "size"]))
        p = 2 * sps.t.sf(abs(t), g.size - 3)
        assert r["statistic"] == pytest.approx(t, rel=1e-9)
        assert r["p_bonferroni"] == pytest.approx(min(1, 3 * p), rel=1e-9)
        raw.append(p)
    one_way = sps.f_oneway(*[d.loc[d["g"] == k, "y"] for k in ("cl", "ch", "df")])
    assert fit.tests()["g"]["statistic"] == pytest.approx(one_way.statistic, rel=1e-9)


def test_design_errors_are_one_line():
    d = pd.DataFrame({"y": [1.0, 2.0, 3.0], "g": ["a", "a", "a"]})
    with pytest.raises(InputError, match="at least 2 levels"):
        S.anova_type3(d, "y ~ g")
    d2 = pd.DataFrame({"y": [1.0, None, 3.0, 4.0], "g": ["a", "b", "a", "b"]})
    with pytest.raises(InputError, match="missing value at data row 2"):
        S.anova_type3(d2, "y ~ g")
    d3 = pd.DataFrame({"y": [1.0, 2.0, 3.0, 4.0], "a": ["p", "p", "q", "q"], "b": ["u", "v", "u", "u"]})
    with pytest.raises(InputError, match="rank deficient"):
        S.anova_type3(d3.iloc[:3], "y ~ a * b")


def test_binomial_counts_equal_the_expanded_binary_rows(rng):
    data, _ = clustered_binary(rng, n_groups=12, per_cell=4)
    counts = data.groupby(["participant", "scheme", "fault"], as_index=False).agg(hits=("hit", "sum"), n=("hit", "size"))
    binary = S.fit_glmm_binomial(data, "hit ~ scheme + fault", "participant", n_quadrature=5)
    binom = S.fit_glmm_binomial(counts, "hits ~ scheme + fault", "participant", trials="n", n_quadrature=5)
    assert np.allclose(binom.params, binary.params, atol=1e-5)
    assert binom.random_effects["participant"] == pytest.approx(binary.random_effects["participant"], rel=1e-4)
    # the log-likelihoods differ by the binomial coefficients only
    lchoose = np.sum(special.gammaln(counts["n"] + 1) - special.gammaln(counts["hits"] + 1)
                     - special.gammaln(counts["n"] - counts["hits"] + 1))
    assert binom.loglik == pytest.approx(binary.loglik + lchoose, abs=1e-6)


def test_separated_cell_does_not_corrupt_the_other_standard_errors():
    # spec 3.3.1.1.3 shape: one obstacle per participant, 3/8, 7/8 and 8/8 hits
    rows = [{"scheme": s, "participant": f"{s}{k}", "hit": int(k < h)}
            for s, h in (("CL", 3), ("CH", 7), ("DF", 8)) for k in range(8)]
    fit = S.fit_glmm_binomial(pd.DataFrame(rows), "hit ~ scheme", "participant",
                              levels={"scheme": ["CL", "CH", "DF"]})
    assert any("only events in cell (scheme=DF)" in w for w in fit.warnings)
    assert any("boundary" in w for w in fit.warnings)  # one row per participant: no variance
    c = fit.coefficients()
    # with sigma = 0 the CL intercept is the plain logistic fit: logit(3/8), SE 1/sqrt(n p q)
    assert c["Intercept"]["estimate"] == pytest.approx(math.log(3 / 5), abs=1e-4)
    assert c["Intercept"]["se"] == pytest.approx(1 / math.sqrt(8 * 3 / 8 * 5 / 8), rel=1e-3)
    assert c["scheme[T.CH]"]["se"] == pytest.approx(math.sqrt(1 / (8 * 3 / 8 * 5 / 8) + 1 / (8 * 7 / 8 * 1 / 8)), rel=1e-3)
    pairs = {(r["level_a"], r["level_b"]): r for r in fit.pairwise("scheme")}
    assert pairs[("CL", "DF")]["p"] > 0.9 and math.isfinite(pairs[("CL", "DF")]["se"])
    assert fit.tests()["scheme"]["df2"] == 21  # the spec's F(2, 21)


R_LMER = r"""
suppressMessages(library(lme4))
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1]); d$scheme <- factor(d$scheme); d$fault <- factor(d$fault)
m <- lmer(y ~ scheme * fault + (1 | participant), data = d, REML = TRUE)
fe <- fixef(m); se <- sqrt(diag(as.matrix(vcov(m)))); vc <- as.data.frame(VarCorr(m))
out <- data.frame(name = c(names(fe), paste0("se:", names(se)), "group", "residual"),
                  value = c(unname(fe), unname(se), vc$vcov[1], vc$vcov[2]))
write.csv(out, args[2], row.names = FALSE)
"""


def test_lmm_agrees_with_lme4_lmer(rng, tmp_path, require_executable):
    """REML fixed effects, SEs and variance components vs lme4::lmer (to 1e-4 relative)."""
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lme4")
    if subprocess.run([rscript, "-e", "library(lme4)"], capture_output=True).returncode != 0:
        pytest.skip("R package lme4 not installed; install it with: apt-get install --no-install-recommends r-cran-lme4")
    data, _ = clustered_binary(rng, n_groups=12, per_cell=3)
    person = rng.normal(0, 0.6, 12)
    data["y"] = (2.5 + (data["scheme"] == "b_hsc") * -0.3 + (data["fault"] == "af") * 0.5
                 + person[data["participant"].str[1:].astype(int)] + rng.normal(0, 0.4, len(data)))
    data.to_csv(tmp_path / "d.csv", index=False)
    (tmp_path / "lmer.R").write_text(R_LMER)
    run = subprocess.run([rscript, str(tmp_path / "lmer.R"), str(tmp_path / "d.csv"), str(tmp_path / "o.csv")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(tmp_path / "o.csv").set_index("name")["value"]
    fit = S.fit_lmm(data, "y ~ scheme * fault", "participant")
    for name, c in fit.coefficients().items():
        assert c["estimate"] == pytest.approx(ref[_lme4_name(name)], rel=1e-4, abs=1e-5), name
        assert c["se"] == pytest.approx(ref["se:" + _lme4_name(name)], rel=1e-4), name
    assert fit.random_effects["participant"] == pytest.approx(ref["group"], rel=1e-4)
    assert fit.scale == pytest.approx(ref["residual"], rel=1e-4)


def _between_within(rng, n_participants=14):
    """A between-participant factor (group) crossed with a within one (fault), unbalanced."""
    rows = []
    for i in range(n_participants):
        g = ("a", "b")[i % 2]
        b = rng.normal(0, 0.8)
        for f in ("x", "y", "z"):
            for _ in range(int(rng.integers(1, 4))):
                rows.append({"participant": f"p{i:02d}", "group": g, "fault": f,
                             "y": 1 + 0.5 * (g == "b") + 0.3 * (f == "y") + b + rng.normal(0, 1)})
    return pd.DataFrame(rows)


def test_lmm_agrees_with_statsmodels_mixedlm(rng):
    """The closed-form random-intercept fit against statsmodels MixedLM (an independent optimiser)."""
    import warnings

    from statsmodels.regression.mixed_linear_model import MixedLM

    data = _between_within(rng, 20)
    for reml in (True, False):
        fit = S.fit_lmm(data, "y ~ group * fault", "participant", reml=reml)
        d = fit.design
        gidx, _ = S._group_index(d.frame["participant"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = MixedLM(d.y, d.X, groups=gidx).fit(reml=reml)
        assert fit.loglik == pytest.approx(ref.llf, abs=1e-6)  # ours is the maximum, statsmodels near it
        assert fit.loglik >= ref.llf - 1e-9
        assert np.allclose(fit.params, ref.fe_params, rtol=0, atol=1e-4)
        assert fit.random_effects["participant"] == pytest.approx(float(np.asarray(ref.cov_re)[0, 0]), rel=1e-3)
        assert fit.scale == pytest.approx(ref.scale, rel=1e-4)


R_LMERTEST = r"""
suppressMessages(library(lmerTest))
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1]); d$group <- factor(d$group); d$fault <- factor(d$fault)
m <- lmer(y ~ group * fault + (1 | participant), data = d, REML = TRUE)
a <- anova(m, type = 3, ddf = "Satterthwaite")
write.csv(data.frame(term = rownames(a), F = a[["F value"]], df2 = a[["DenDF"]], p = a[["Pr(>F)"]]),
          args[2], row.names = FALSE)
"""


def test_satterthwaite_df_agree_with_lmertest(rng, tmp_path, require_executable):
    """Type III F tests with Satterthwaite df vs R lmerTest (Debian r-cran-lmertest)."""
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lmertest")
    if subprocess.run([rscript, "-e", "library(lmerTest)"], capture_output=True).returncode != 0:
        pytest.skip("R package lmerTest not installed; install it with: "
                    "apt-get install --no-install-recommends r-cran-lmertest")
    data = _between_within(rng)
    data.to_csv(tmp_path / "d.csv", index=False)
    (tmp_path / "t.R").write_text(R_LMERTEST)
    run = subprocess.run([rscript, str(tmp_path / "t.R"), str(tmp_path / "d.csv"), str(tmp_path / "o.csv")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(tmp_path / "o.csv").set_index("term")
    fit = S.fit_lmm(data, "y ~ group * fault", "participant")
    tests = fit.tests(ddf="satterthwaite")
    for term in ("group", "fault", "group:fault"):
        assert tests[term]["statistic"] == pytest.approx(ref.loc[term, "F"], rel=1e-4), term
        assert tests[term]["df2"] == pytest.approx(ref.loc[term, "df2"], rel=1e-3), term
        assert tests[term]["p"] == pytest.approx(ref.loc[term, "p"], rel=1e-3), term
    # the between-participant factor has about participants - 2 df, far below the residual df
    assert tests["group"]["df2"] < 20 < fit.tests()["group"]["df2"]


def test_stats_re_exports_the_split_modules():
    """``analysis.stats`` keeps its names after the split into corrections, modelfit, glmm, lmm
    and regression: the same objects, so callers written before the split see no change."""
    from sharedsteer.analysis import corrections, glmm, lmm, modelfit, regression

    homes = {"ModelFit": modelfit, "likelihood_ratio_when_separated": modelfit, "fit_glmm_binomial": glmm, "glmm_loglik": glmm, "fit_lmm": lmm,
             "run_random_effect": modelfit, "fit_poisson": regression, "anova_type3": regression,
             "holm": corrections, "bonferroni": corrections}
    assert sorted(S.__all__) == sorted([*homes, "lmm_run_effect"])
    for name, module in homes.items():
        assert getattr(S, name) is getattr(module, name), name
        assert getattr(S, name).__module__ == module.__name__
    # the name the run effect had while only the LMM had one: the same function
    assert S.lmm_run_effect is lmm.lmm_run_effect is modelfit.run_random_effect


# --- likelihood-ratio tests (the fallback for separated fits) ---------------------------------

R_LR = r"""
suppressMessages(library(lme4))
options(contrasts = c("contr.sum", "contr.poly"))  # dropping a term's columns = its Type III hypothesis
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1]); d$scheme <- factor(d$scheme); d$fault <- factor(d$fault)
X <- model.matrix(~ scheme * fault, d); a <- attr(X, "assign")
ctl <- glmerControl(optimizer = "bobyqa", optCtrl = list(maxfun = 1e5))
full <- suppressWarnings(glmer(hit ~ 0 + X + (1 | participant), family = binomial, data = d, control = ctl))
out <- data.frame()
for (k in 1:3) {
  X0 <- X[, a != k]
  red <- suppressWarnings(glmer(hit ~ 0 + X0 + (1 | participant), family = binomial, data = d, control = ctl))
  out <- rbind(out, data.frame(model = "glmm", term = k, lr = as.numeric(2 * (logLik(full) - logLik(red)))))
}
c <- aggregate(hit ~ participant + scheme, d, sum); c$n <- aggregate(hit ~ participant + scheme, d, length)$hit
P <- glm(hit ~ scheme, family = poisson, offset = log(n), data = c, control = glm.control(epsilon = 1e-12, maxit = 100))
P0 <- glm(hit ~ 1, family = poisson, offset = log(n), data = c)
out <- rbind(out, data.frame(model = "poisson", term = 1, lr = as.numeric(2 * (logLik(P) - logLik(P0)))))
write.csv(out, args[2], row.names = FALSE)
"""


def _separated(data):
    """``clustered_binary`` data with no hits at all in one cell (scheme a_as, fault nf)."""
    cell = (data["scheme"] == "a_as") & (data["fault"] == "nf")
    return data.assign(hit=np.where(cell, 0, data["hit"]))


def test_likelihood_ratio_tests_agree_with_lme4_and_glm(rng, tmp_path, require_executable):
    """LR tests of the Type III terms of a GLMM (lme4 glmer, Laplace) and of a Poisson model
    (R glm, offset), on data with and without a separated cell: the statistic within 2e-3 of
    R's ``2 (logLik(full) - logLik(reduced))`` (lme4 stops at about 1e-3 on the deviance;
    separated estimates stop wherever each optimiser gives up, at a log-likelihood within ~1e-6
    of the supremum)."""
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lme4")
    if subprocess.run([rscript, "-e", "library(lme4)"], capture_output=True).returncode != 0:
        pytest.skip("R package lme4 not installed; install it with: apt-get install --no-install-recommends r-cran-lme4")
    base, _ = clustered_binary(rng, n_groups=12, per_cell=4, sigma=0.8)
    (tmp_path / "lr.R").write_text(R_LR)
    for label, data in (("clean", base), ("separated", _separated(base))):
        csv, out = tmp_path / f"{label}.csv", tmp_path / f"{label}_out.csv"
        data.to_csv(csv, index=False)
        run = subprocess.run([rscript, str(tmp_path / "lr.R"), str(csv), str(out)], capture_output=True, text=True,
                             timeout=300)
        assert run.returncode == 0, run.stderr
        ref = pd.read_csv(out)
        fit = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant")
        assert bool(fit.extra["_separated"]) == (label == "separated")
        lr = fit.tests(method="lr")
        for k, term in enumerate(["scheme", "fault", "scheme:fault"], start=1):
            want = float(ref[(ref["model"] == "glmm") & (ref["term"] == k)]["lr"].iloc[0])
            assert lr[term]["statistic"] == pytest.approx(want, abs=2e-3), (label, term)
            assert lr[term]["kind"] == "lr" and lr[term]["df1"] == {1: 2, 2: 2, 3: 4}[k]
        counts = (data.groupby(["participant", "scheme"], as_index=False)
                  .agg(hit=("hit", "sum"), n=("hit", "size")))
        pois = S.fit_poisson(counts, "hit ~ scheme", exposure="n")
        want = float(ref[ref["model"] == "poisson"]["lr"].iloc[0])
        assert pois.tests(method="lr")["scheme"]["statistic"] == pytest.approx(want, abs=2e-3), label


def test_likelihood_ratio_of_a_separated_poisson_fit_is_the_closed_form():
    """One factor, unit exposure: the full model fits each group's mean, the reduced one the
    overall mean, so LR = 2 sum y log(group mean / overall mean) (0 log 0 = 0), finite although
    the level without counts has a diverging estimate; its Wald test cannot reject, the LR does."""
    y = np.array([0, 0, 0, 0, 0, 0, 3, 5, 4, 2, 6, 4], dtype=float)
    d = pd.DataFrame({"hits": y, "scheme": ["a"] * 6 + ["b"] * 6})
    fit = S.fit_poisson(d, "hits ~ scheme")
    gm = np.where(d["scheme"] == "a", 0.0, y[6:].mean())
    want = 2 * float(np.sum(np.where(y > 0, y * np.log(np.where(y > 0, gm, 1.0) / y.mean()), 0.0)))
    lr = fit.likelihood_ratio(fit._contrast(["scheme"]))
    assert lr["statistic"] == pytest.approx(want, rel=1e-6)
    assert lr["p"] < 1e-6 and fit.tests()["scheme"]["p"] > 0.9  # Wald: the SE diverges with the estimate
    with S.likelihood_ratio_when_separated():
        assert fit.tests()["scheme"]["p"] == lr["p"]
        (pair,) = fit.pairwise("scheme")
        assert pair["p"] == lr["p"] and pair["test"] == "lr"  # one df: the same hypothesis
    assert fit.tests()["scheme"]["kind"] == "chi2"  # outside the block: Wald again


def test_likelihood_ratio_of_an_always_hit_never_hit_glmm_is_2n_log2():
    """Scheme a always hits, scheme b never does, each participant drives both equally often:
    the full model reaches log-likelihood 0 (its supremum), the reduced one (no scheme effect,
    every participant at 50 %) N log(1/2), so LR = 2 N log 2 and the test rejects."""
    d = pd.DataFrame({"participant": np.repeat(np.arange(6), 8), "scheme": np.tile(["a", "b"], 24)})
    d["hit"] = (d["scheme"] == "a").astype(int)
    fit = S.fit_glmm_binomial(d, "hit ~ scheme", "participant")
    assert fit.tests()["scheme"]["p"] > 0.5  # the Wald test of a diverged estimate
    lr = fit.tests(method="lr")["scheme"]
    assert lr["statistic"] == pytest.approx(2 * len(d) * math.log(2), rel=1e-4)
    assert lr["p"] < 1e-12
    with pytest.raises(InputError, match="likelihood-ratio"):
        S.fit_lmm(d.assign(y=np.arange(48.0)), "y ~ scheme", "participant").tests(method="lr")


# --- the run effect (a random intercept per run within the participant) ----------------------


def runs_within_participants(rng, *, participants=11, per_cell=10, run_sd=0.7, scheme_shift=0.0):
    """Chapter 2's structure: each participant drives one run per scheme, the fault varies within
    the run; a run effect (``run_sd``) shared by the obstacles of a run, none of the scheme."""
    rows = []
    for i in range(participants):
        b = rng.normal(0.0, 1.0)
        for s in ("a", "b", "c"):
            r = rng.normal(0.0, run_sd)
            for f in ("n", "x", "y"):
                for _ in range(per_cell):
                    rows.append({"participant": f"P{i:02d}", "scheme": s, "fault": f, "run": f"{s}",
                                 "y": b + r + 0.3 * (f == "x") + scheme_shift * (s == "c") + rng.normal(0.0, 1.0)})
    return pd.DataFrame(rows)


R_NESTED = r"""
suppressMessages({library(lmerTest); library(emmeans)})
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1]); d$scheme <- factor(d$scheme); d$fault <- factor(d$fault)
m <- lmer(y ~ scheme * fault + (1 | participant) + (1 | participant:run), data = d, REML = TRUE)
a <- anova(m, type = 3, ddf = "Satterthwaite")
vc <- as.data.frame(VarCorr(m))
out <- data.frame(what = "F", name = rownames(a), value = a[["F value"]], df = a[["DenDF"]], p = a[["Pr(>F)"]])
out <- rbind(out, data.frame(what = "var", name = vc$grp, value = vc$vcov, df = NA, p = NA))
out <- rbind(out, data.frame(what = "loglik", name = "", value = as.numeric(logLik(m)), df = NA, p = NA))
m1 <- lmer(y ~ scheme * fault + (1 | participant), data = d, REML = TRUE)
e <- as.data.frame(pairs(emmeans(m1, ~ scheme | fault, lmer.df = "satterthwaite"), adjust = "none"))
out <- rbind(out, data.frame(what = "pair", name = paste(e$contrast, e$fault), value = e$estimate, df = e$df,
                             p = e$p.value))
write.csv(out, args[2], row.names = FALSE)
"""


def test_run_effect_lmm_and_satterthwaite_pairs_agree_with_lmertest_and_emmeans(rng, tmp_path, require_executable):
    """The LMM with a random intercept per run within the participant vs
    ``lmer(y ~ scheme * fault + (1 | participant) + (1 | participant:run))``: REML
    log-likelihood (at least lme4's, within 1e-4), variances (5e-3 relative: with 11 participants the likelihood is flat
    along them, 1e-3 of the participant variance moves it by 1e-9, within either optimiser's
    tolerance), Type III F with Satterthwaite df (lmerTest, 2e-3);
    and the pairwise comparisons of the plain LMM with Satterthwaite df vs emmeans
    (``lmer.df = "satterthwaite"``): estimate, df and p (1e-4). Debian r-cran-lmertest and
    r-cran-emmeans."""
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lmertest "
                                            "r-cran-emmeans")
    if subprocess.run([rscript, "-e", "library(lmerTest); library(emmeans)"], capture_output=True).returncode != 0:
        pytest.skip("R packages lmerTest and emmeans not installed; install them with: "
                    "apt-get install --no-install-recommends r-cran-lmertest r-cran-emmeans")
    data = runs_within_participants(rng)
    data.to_csv(tmp_path / "d.csv", index=False)
    (tmp_path / "n.R").write_text(R_NESTED)
    run = subprocess.run([rscript, str(tmp_path / "n.R"), str(tmp_path / "d.csv"), str(tmp_path / "o.csv")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(tmp_path / "o.csv")
    fit = S.fit_lmm(data, "y ~ scheme * fault", "participant", nested="run")
    var = ref[ref["what"] == "var"].set_index("name")["value"]
    assert fit.random_effects["participant"] == pytest.approx(var["participant"], rel=5e-3)
    assert fit.random_effects["run within participant"] == pytest.approx(var["participant:run"], rel=5e-3)
    assert fit.scale == pytest.approx(var["Residual"], rel=5e-3)
    ll = float(ref[ref["what"] == "loglik"]["value"].iloc[0])
    assert ll - 1e-9 <= fit.loglik <= ll + 1e-4  # at least lme4's maximum (measured: 6e-6 above it)
    F = ref[ref["what"] == "F"].set_index("name")
    tests = fit.tests(ddf="satterthwaite")
    for term in ("scheme", "fault", "scheme:fault"):
        for ours, theirs in (("statistic", "value"), ("df2", "df"), ("p", "p")):
            assert tests[term][ours] == pytest.approx(F.loc[term, theirs], rel=2e-3), (term, ours)
    # balanced split plot: the scheme's exact df is (participants - 1)(schemes - 1) = 20, the runs
    # and not the obstacles; ours at our optimum 19.99995, lmerTest's 19.974 at its own (6e-6 lower)
    assert tests["scheme"]["df2"] == pytest.approx(20.0, abs=1e-3)
    plain = S.fit_lmm(data, "y ~ scheme * fault", "participant")
    pairs = {f"{r['level_a']} - {r['level_b']} {r['by']['fault']}": r
             for r in plain.pairwise("scheme", by="fault", ddf="satterthwaite")}
    emm = ref[ref["what"] == "pair"].set_index("name")
    assert len(emm) == len(pairs) == 9
    for name, r in pairs.items():
        assert r["estimate"] == pytest.approx(emm.loc[name, "value"], rel=1e-4, abs=1e-8), name
        assert r["df"] == pytest.approx(emm.loc[name, "df"], rel=1e-4), name
        assert r["p"] == pytest.approx(emm.loc[name, "p"], rel=1e-4), name


def test_run_effect_profile_reduces_to_the_random_intercept_one():
    """At a zero run variance the nested likelihood and covariance are the random-intercept ones."""
    rng = np.random.default_rng(4)
    data = runs_within_participants(rng, participants=5, per_cell=3)
    d = S._build_design(data, "y ~ scheme * fault", levels=None, factors=None, extra=["participant", "run"])
    gidx, groups = S._group_index(d.frame["participant"])
    ridx, runs = S._group_index(d.frame["participant"] + "/" + d.frame["run"])
    run_group = np.array([groups.index(r.split("/")[0]) for r in runs])
    nested = S._NestedInterceptProfile(d.X, d.y, gidx, len(groups), ridx, len(runs), run_group, True)
    plain = S._RandomInterceptProfile(d.X, d.y, gidx, len(groups), True)
    for gamma in (0.0, 0.3, 4.0):
        assert nested.loglik(gamma, 0.0) == pytest.approx(plain.loglik(gamma), abs=1e-9)
        assert np.allclose(nested.cov_beta((gamma, 0.0, 1.3)), plain.cov_beta((gamma, 1.3)), rtol=1e-12, atol=0)


def test_run_effect_restores_the_type_one_error_of_a_between_run_factor():
    """A null design with Chapter 2's structure (the scheme constant within a run, runs
    correlated): the random-intercept LMM's scheme test with residual df (and with Satterthwaite
    df: the df are not the problem) rejects far above alpha; with a random intercept per run and
    Satterthwaite df its type-I error lies within the 95 % Clopper-Pearson interval around
    alpha (reduced: 8 participants, 80 replications)."""
    from sharedsteer.studies.power import clopper_pearson

    rng = np.random.default_rng(11)
    reps, alpha = 80, 0.05
    rejected = {"residual": 0, "satterthwaite": 0, "run effect": 0}
    for _ in range(reps):
        data = runs_within_participants(rng, participants=8, per_cell=4, run_sd=0.7)
        plain = S.fit_lmm(data, "y ~ scheme + fault", "participant")
        rejected["residual"] += plain.tests()["scheme"]["p"] < alpha
        rejected["satterthwaite"] += plain.tests(ddf="satterthwaite")["scheme"]["p"] < alpha
        with S.lmm_run_effect(data["run"]):
            nested = S.fit_lmm(data, "y ~ scheme + fault", "participant")
        rejected["run effect"] += nested.tests(ddf="satterthwaite")["scheme"]["p"] < alpha
    lo, hi = clopper_pearson(rejected["run effect"], reps)
    assert lo <= alpha <= hi, rejected
    assert clopper_pearson(rejected["residual"], reps)[0] > alpha, rejected
    assert clopper_pearson(rejected["satterthwaite"], reps)[0] > alpha, rejected


R_KR = r"""
suppressMessages({library(lme4); library(pbkrtest)})
options(contrasts = c("contr.sum", "contr.poly"))  # a term's columns = its Type III hypothesis
args <- commandArgs(trailingOnly = TRUE)
out <- data.frame()
for (which in c("plain", "runs")) {
  d <- read.csv(args[if (which == "plain") 1 else 2])
  if (which == "plain") {
    d$a <- factor(d$group); d$b <- factor(d$fault)
    m <- lmer(y ~ a * b + (1 | participant), data = d, REML = TRUE)
  } else {
    d$a <- factor(d$scheme); d$b <- factor(d$fault)
    m <- lmer(y ~ a * b + (1 | participant) + (1 | participant:run), data = d, REML = TRUE)
  }
  X <- model.matrix(m); asg <- attr(X, "assign")
  for (k in 1:3) {
    r <- KRmodcomp(m, diag(ncol(X))[asg == k, , drop = FALSE])$test
    out <- rbind(out, data.frame(model = which, term = k, F = r["Ftest", "stat"], df2 = r["Ftest", "ddf"],
                                 p = r["Ftest", "p.value"]))
  }
}
write.csv(out, args[3], row.names = FALSE)
"""


def test_kenward_roger_agrees_with_pbkrtest(rng, tmp_path, require_executable):
    """Kenward-Roger F tests (adjusted covariance, scaled F, df) of the Type III terms vs R
    pbkrtest ``KRmodcomp`` (Debian r-cran-pbkrtest): an unbalanced between x within design with a
    random intercept, and the run-effect model; F, df and p to 1e-4 relative (measured 1e-7 for
    the random intercept)."""
    import subprocess

    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-pbkrtest")
    if subprocess.run([rscript, "-e", "library(pbkrtest)"], capture_output=True).returncode != 0:
        pytest.skip("R package pbkrtest not installed; install it with: "
                    "apt-get install --no-install-recommends r-cran-pbkrtest")
    plain = _between_within(rng)
    runs = runs_within_participants(rng, participants=8, per_cell=4)
    plain.to_csv(tmp_path / "a.csv", index=False)
    runs.to_csv(tmp_path / "b.csv", index=False)
    (tmp_path / "kr.R").write_text(R_KR)
    run = subprocess.run([rscript, str(tmp_path / "kr.R"), str(tmp_path / "a.csv"), str(tmp_path / "b.csv"),
                          str(tmp_path / "o.csv")], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(tmp_path / "o.csv")
    fits = {"plain": (S.fit_lmm(plain, "y ~ group * fault", "participant"), ("group", "fault", "group:fault")),
            "runs": (S.fit_lmm(runs, "y ~ scheme * fault", "participant", nested="run"),
                     ("scheme", "fault", "scheme:fault"))}
    for model, (fit, terms) in fits.items():
        tests = fit.tests(ddf="kenward-roger")
        for k, term in enumerate(terms, start=1):
            r = ref[(ref["model"] == model) & (ref["term"] == k)].iloc[0]
            assert tests[term]["statistic"] == pytest.approx(r["F"], rel=1e-4), (model, term)
            assert tests[term]["df2"] == pytest.approx(r["df2"], rel=1e-4), (model, term)
            assert tests[term]["p"] == pytest.approx(r["p"], rel=1e-4), (model, term)
    with pytest.raises(InputError, match="Kenward-Roger"):
        S.anova_type3(plain, "y ~ group * fault").tests(ddf="kenward-roger")
