"""The hit GLMM with a random intercept per run within the participant: lme4, limits, LR refits."""

from __future__ import annotations

import subprocess

import numpy as np
import pandas as pd
import pytest
from scipy import optimize, special

from sharedsteer.analysis import stats as S
from sharedsteer.errors import InputError


def hits_in_runs(rng, *, participants=8, runs=9, per_run=6, participant_sd=1.0, run_sd=0.8):
    """Chapter 2's structure with hits: the scheme constant within a run (``runs`` runs, the
    schemes in turn), the fault varying within it; a participant and a run offset (logit)."""
    rows = []
    for i in range(participants):
        b = rng.normal(0.0, participant_sd)
        for j in range(runs):
            c = rng.normal(0.0, run_sd)
            s = "abc"[j % 3]
            for k in range(per_run):
                f = "nxy"[k % 3]
                eta = -1.0 + 0.4 * (s == "b") - 0.3 * (s == "c") + 0.6 * (f == "x") + b + c
                rows.append({"participant": f"P{i:02d}", "run": f"R{j:02d}", "scheme": s, "fault": f,
                             "hit": int(rng.random() < special.expit(eta))})
    return pd.DataFrame(rows)


def _lme4_name(name: str) -> str:
    # patsy "scheme[T.b]:fault[T.x]" -> lme4 "schemeb:faultx"
    return "(Intercept)" if name == "Intercept" else name.replace("[T.", "").replace("]", "")


def _objective(data, formula):
    d = S._build_design(data, formula, levels=None, factors=None, extra=["participant", "run"])
    gidx, groups = S._group_index(d.frame["participant"])
    ridx, run_group = S._run_index(gidx, d.frame["run"])
    return d, S._NestedGlmmObjective(d.X, d.y, np.ones_like(d.y), gidx, len(groups), ridx, run_group)


def test_the_arrow_laplace_equals_the_dense_laplace():
    """The closed-form (Schur complement) modes and log-determinant against a dense Laplace
    approximation per participant: joint modes by scipy BFGS on all 1 + J random effects, then
    ``g(u*) - log det(Z' W Z + I) / 2`` with the full matrix (1e-7: BFGS's own accuracy)."""
    rng = np.random.default_rng(1)
    data = hits_in_runs(rng, participants=4, runs=3, per_run=6)
    design, obj = _objective(data, "hit ~ scheme + fault")
    beta, s1, s2 = np.array([-0.8, 0.3, -0.2, 0.5, 0.1]), 0.9, 0.6
    d = S._build_design(data, "hit ~ scheme + fault", levels=None, factors=None, extra=["participant", "run"])
    total = 0.0
    for g in sorted(set(d.frame["participant"])):
        m = (d.frame["participant"] == g).to_numpy()
        X, y, run = d.X[m], d.y[m], d.frame["run"].to_numpy()[m]
        Z = np.column_stack([np.full(m.sum(), s1)] + [s2 * (run == r) for r in sorted(set(run))])

        def neg_g(t, X=X, y=y, Z=Z):
            eta = X @ beta + Z @ t
            return -(np.sum(y * eta - np.logaddexp(0.0, eta)) - 0.5 * t @ t)

        res = optimize.minimize(neg_g, np.zeros(Z.shape[1]), method="BFGS", options={"gtol": 1e-12})
        mu = special.expit(X @ beta + Z @ res.x)
        A = Z.T @ (Z * (mu * (1 - mu))[:, None]) + np.eye(Z.shape[1])
        total += -res.fun - 0.5 * np.linalg.slogdet(A)[1]
    assert obj.loglik(beta, s1, s2) == pytest.approx(total, abs=1e-7)


def test_without_run_variance_the_nested_model_is_the_random_intercept_one():
    """At s2 = 0 the nested likelihood is the random-intercept Laplace likelihood (1e-9, any
    beta and s1); on data without a run effect whose fit puts s2 at the boundary, the nested
    fit's log-likelihood is the plain fit's (1e-6) and the SEs are conditional on s2 = 0."""
    rng = np.random.default_rng(6)  # a seed whose fit puts s2 at 0 (seeds 5-13: six of nine do)
    data = hits_in_runs(rng, participants=10, runs=6, per_run=8, run_sd=0.0)
    formula = "hit ~ scheme + fault"
    _design, obj = _objective(data, formula)
    for beta, s1 in (([-1.0, 0.2, 0.1, 0.4, 0.0], 0.0), ([-0.5, -0.3, 0.6, 0.2, 0.3], 0.7), ([0.0] * 5, 2.5)):
        plain = S.glmm_loglik(data, formula, "participant", beta, s1)
        assert obj.loglik(np.array(beta), s1, 0.0) == pytest.approx(plain, abs=1e-9)
    fit = S.fit_glmm_binomial(data, formula, "participant", nested="run")
    plain = S.fit_glmm_binomial(data, formula, "participant")
    assert fit.extra["random_effects_sd"]["run within participant"] < S.SIGMA_BOUNDARY
    assert fit.loglik == pytest.approx(plain.loglik, abs=1e-6)
    assert np.allclose(fit.params, plain.params, atol=1e-6)
    assert fit.random_effects["participant"] == pytest.approx(plain.random_effects["participant"], rel=1e-3)
    assert any("run-intercept variance at the boundary" in w for w in fit.warnings)
    assert not any("run" in w for w in plain.warnings)


R_NESTED_GLMM = r"""
suppressMessages(library(lme4))
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1]); d$scheme <- factor(d$scheme); d$fault <- factor(d$fault)
f <- hit ~ scheme * fault + (1 | participant) + (1 | participant:run)
# lme4's default PIRLS tolerance (tolPwrss 1e-7) leaves the conditional modes short by ~1e-3 of
# log-likelihood on this design; tightened, its Laplace deviance is the exact one
ctl <- glmerControl(optimizer = "bobyqa", tolPwrss = 1e-12, optCtrl = list(maxfun = 1e5, rhoend = 1e-12))
m <- glmer(f, data = d, family = binomial, nAGQ = 1, control = ctl)
fe <- fixef(m); se <- sqrt(diag(as.matrix(vcov(m)))); th <- getME(m, "theta")
out <- data.frame(kind = c(rep("estimate", length(fe)), rep("se", length(se)), "sd_run", "sd_participant", "loglik"),
                  name = c(names(fe), names(fe), "", "", ""),
                  value = c(unname(fe), unname(se), th[["participant:run.(Intercept)"]],
                            th[["participant.(Intercept)"]], as.numeric(logLik(m))))
# the Laplace log-likelihood at the point given (ours): -deviance / 2 of the deviance function
p <- read.csv(args[3])
dev <- glmer(f, data = d, family = binomial, nAGQ = 1, devFunOnly = TRUE, control = ctl)
out <- rbind(out, data.frame(kind = "loglik_at", name = "", value = -dev(p$value) / 2))
write.csv(out, args[2], row.names = FALSE)
"""


def test_nested_glmm_agrees_with_lme4_glmer(rng, tmp_path, require_executable):
    """``glmer(hit ~ scheme * fault + (1 | participant) + (1 | participant:run), nAGQ = 1)`` on a
    simulated set with a real run variance (8 participants x 9 runs x 6 obstacles). Both are the
    same Laplace approximation: at our estimates lme4's deviance function gives our
    log-likelihood to 1e-6; lme4 fitted with tight tolerances (PIRLS 1e-12, bobyqa rhoend 1e-12)
    gives fixed effects and both SDs to 1e-4 relative, the log-likelihood to 1e-3 (and ours not
    below it), the SEs to 1e-3 relative (both from finite-difference Hessians). With lme4's
    default PIRLS tolerance its log-likelihood comes out ~1e-3 low on such data. Measured here:
    log-likelihood at the same point 5e-8 apart, fits 5e-8, fixed effects 2e-5 relative, SDs
    3e-7, SEs 9e-5."""
    rscript = require_executable("Rscript", "apt-get install --no-install-recommends r-base-core r-cran-lme4")
    if subprocess.run([rscript, "-e", "library(lme4)"], capture_output=True).returncode != 0:
        pytest.skip("R package lme4 not installed; install it with: apt-get install --no-install-recommends r-cran-lme4")
    data = hits_in_runs(rng)
    fit = S.fit_glmm_binomial(data, "hit ~ scheme * fault", "participant", nested="run")
    sd = fit.extra["random_effects_sd"]
    assert sd["run within participant"] > 0.1 and fit.extra["n_runs"] == 72
    # lme4's parameter vector of the deviance function: theta (run first, then participant), beta
    point = np.concatenate([[sd["run within participant"], sd["participant"]], fit.params])
    data.to_csv(tmp_path / "d.csv", index=False)
    pd.DataFrame({"value": point}).to_csv(tmp_path / "p.csv", index=False)
    (tmp_path / "g.R").write_text(R_NESTED_GLMM)
    run = subprocess.run([rscript, str(tmp_path / "g.R"), str(tmp_path / "d.csv"), str(tmp_path / "o.csv"),
                          str(tmp_path / "p.csv")], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    ref = pd.read_csv(tmp_path / "o.csv", keep_default_na=False)
    val = {k: g.set_index("name")["value"] for k, g in ref.groupby("kind")}
    assert fit.loglik == pytest.approx(float(val["loglik_at"].iloc[0]), abs=1e-6)
    ll = float(val["loglik"].iloc[0])
    assert fit.loglik == pytest.approx(ll, abs=1e-3) and fit.loglik >= ll - 1e-6
    assert sd["run within participant"] == pytest.approx(float(val["sd_run"].iloc[0]), rel=1e-4)
    assert sd["participant"] == pytest.approx(float(val["sd_participant"].iloc[0]), rel=1e-4)
    for name, c in fit.coefficients().items():
        assert c["estimate"] == pytest.approx(val["estimate"][_lme4_name(name)], rel=1e-4, abs=1e-6), name
        assert c["se"] == pytest.approx(val["se"][_lme4_name(name)], rel=1e-3), name


def test_the_likelihood_ratio_refit_keeps_the_run_effect():
    """The LR test of a term of the nested fit equals ``2 (loglik - loglik_reduced)`` with the
    reduced formula fitted directly with the same random effects (the refit skips the Newton
    polish: 1e-4), on data with and without a separated cell (no hits in scheme a, fault n)."""
    rng = np.random.default_rng(7)
    data = hits_in_runs(rng, participants=10, runs=6, per_run=9)
    separated = data.assign(hit=np.where((data["scheme"] == "a") & (data["fault"] == "n"), 0, data["hit"]))
    for label, d in (("clean", data), ("separated", separated)):
        full = S.fit_glmm_binomial(d, "hit ~ scheme + fault", "participant", nested="run")
        assert bool(full.extra["_separated"]) == (label == "separated")
        lr = full.tests(method="lr")
        for term, reduced in (("fault", "hit ~ scheme"), ("scheme", "hit ~ fault")):
            red = S.fit_glmm_binomial(d, reduced, "participant", nested="run")
            assert sorted(red.random_effects) == ["participant", "run within participant"]
            assert lr[term]["statistic"] == pytest.approx(2 * (full.loglik - red.loglik), abs=1e-4), (label, term)
        plain = S.fit_glmm_binomial(d, "hit ~ scheme + fault", "participant").tests(method="lr")
        assert abs(lr["scheme"]["statistic"] - plain["scheme"]["statistic"]) > 1e-3  # another model's test
    with S.likelihood_ratio_when_separated():
        fit = S.fit_glmm_binomial(separated, "hit ~ scheme + fault", "participant", nested="run")
        assert fit.tests()["scheme"]["kind"] == "lr"


def test_the_runs_block_and_the_column_give_the_same_fit_and_bad_inputs_are_one_line():
    rng = np.random.default_rng(2)
    data = hits_in_runs(rng, participants=6, runs=3, per_run=6)
    by_column = S.fit_glmm_binomial(data, "hit ~ scheme", "participant", nested="run")
    shuffled = data.sample(frac=1.0, random_state=0)  # the Series aligns on the index, not the order
    with S.run_random_effect(shuffled["run"]):
        in_block = S.fit_glmm_binomial(data, "hit ~ scheme", "participant")
        lmm = S.fit_lmm(data.assign(y=data["hit"] + rng.normal(0, 1, len(data))), "y ~ scheme", "participant")
    assert in_block.loglik == pytest.approx(by_column.loglik, abs=1e-9)
    assert np.allclose(in_block.params, by_column.params, atol=1e-9)
    assert sorted(in_block.random_effects) == sorted(lmm.random_effects) == ["participant", "run within participant"]
    assert sorted(S.fit_glmm_binomial(data, "hit ~ scheme", "participant").random_effects) == ["participant"]
    # runs of different participants with the same id are different runs
    assert by_column.extra["n_runs"] == 18
    with pytest.raises(InputError, match="n_quadrature = 5 with a run effect"):
        S.fit_glmm_binomial(data, "hit ~ scheme", "participant", nested="run", n_quadrature=5)
    with pytest.raises(InputError, match="lacks 3 rows"):
        with S.run_random_effect(data["run"].iloc[3:]):
            S.fit_glmm_binomial(data, "hit ~ scheme", "participant")
    with pytest.raises(InputError, match="nested must name the run column"):
        S.fit_glmm_binomial(data, "hit ~ scheme", "participant", nested="")
    with pytest.raises(InputError, match="missing column"):
        S.fit_glmm_binomial(data, "hit ~ scheme", "participant", nested="trial")


def test_one_obstacle_per_run_is_refused_as_lme4_does():
    """One row per run makes the run intercept an observation-level effect: for a 0/1 response
    it only rescales the logit of that row, which the fixed effects and the participant's
    intercept already do (marginally ``expit(eta / sqrt(1 + c s2^2))``, approximately), so
    the fit would trade s2 against them (measured, docs/statistics.md: the Laplace likelihood
    profiled over s2 dips and rises again at large s2 with threefold coefficients, an artefact);
    lme4 refuses it ("number of levels of each grouping factor must be < number of
    observations"), and so does this fit."""
    rng = np.random.default_rng(3)
    data = hits_in_runs(rng, participants=6, runs=6, per_run=1)
    data["run"] = [f"R{i}" for i in range(len(data))]
    with pytest.raises(InputError, match="36 runs .* for 36 observations"):
        S.fit_glmm_binomial(data, "hit ~ scheme", "participant", nested="run")
