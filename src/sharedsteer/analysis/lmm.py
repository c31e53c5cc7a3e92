"""The linear mixed model of the continuous metrics (spec 2.2.6, 3.2.8): a random intercept per
participant, fitted by REML or ML in closed form up to the variance ratio.

:func:`fit_lmm` gives the model of statsmodels ``MixedLM`` and ``lme4::lmer(y ~ x + (1 | group))``
(agreement with both is tested); its Satterthwaite degrees of freedom are
:meth:`sharedsteer.analysis.modelfit.ModelFit.satterthwaite_df`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import optimize

from sharedsteer.analysis.glmm import _scipy_blas_threads
from sharedsteer.analysis.modelfit import (ModelFit, _build_design, _check_nested_name, _group_index, _nested_runs,
                                           _run_index, run_random_effect)
from sharedsteer.errors import InputError

__all__ = ["fit_lmm", "lmm_run_effect"]

lmm_run_effect = run_random_effect
"""The name :func:`~sharedsteer.analysis.modelfit.run_random_effect` had while only the LMM had a
run effect; the same function (it now reaches :func:`fit_glmm_binomial` too)."""


def fit_lmm(data, formula: str, group: str, *, reml: bool = True,
            levels: Mapping[str, Sequence[Any]] | None = None,
            factors: Sequence[str] | None = None, nested: str | None = None) -> ModelFit:
    """Linear mixed model with a random intercept per ``group`` (REML or ML), optionally one
    per level of ``nested`` within each group as well.

    Used for the continuous metrics (RMS Lateral Deviation, Approach Distance, Peak Excursion,
    Excursion and Take-over Time, peaks and Driver Lag). ``y_ij = x_ij beta + b_i + e_ij``,
    ``b_i ~ N(0, sigma_b^2)``, ``e_ij ~ N(0, sigma^2)``: the model of statsmodels ``MixedLM``
    and ``lme4::lmer(y ~ x + (1 | group))``, fitted in closed form up to one dimension (see
    :func:`_fit_random_intercept`; agreement with both is tested). Coefficient tests are Wald
    z; term tests are F with ``df2 = n_obs - p`` (the SPSS residual df of the spec; SPSS MIXED
    would use Satterthwaite df, given by :meth:`ModelFit.satterthwaite_df`).

    Parameters
    ----------
    data, formula, group, levels, factors
        As in :func:`fit_glmm_binomial`; the response is continuous.
    reml : bool, default True
        Restricted maximum likelihood (SPSS, statsmodels and lme4 default) or ML.
    nested : str, optional
        Column of a unit nested in the group (the run of a participant): adds
        ``r_ik ~ N(0, sigma_r^2)`` for run k of participant i, the model of
        ``lme4::lmer(y ~ x + (1 | group) + (1 | group:nested))`` (:class:`_NestedInterceptProfile`).
        Observations of one run then share more than the participant: the correction for a
        factor that varies between runs (the scheme of Chapter 2, one run per scheme), whose
        test otherwise treats the obstacles of a run as independent replicates. Its F tests
        need the Satterthwaite df (``tests(ddf="satterthwaite")``): the residual df ignores the
        runs. Inside :func:`~sharedsteer.analysis.modelfit.run_random_effect` the runs come
        from that block.

    Returns
    -------
    ModelFit
        ``random_effects = {group: variance}`` (and ``{nested: variance}`` with ``nested``),
        ``scale`` the residual variance, ``loglik`` the maximised (RE)ML log-likelihood
        (statsmodels' ``llf``; lme4's ``logLik``).

    Raises
    ------
    InputError
        For a missing ``group`` or ``nested`` name, fewer than two groups, no more observations
        than coefficients, runs that miss rows of the data, or a bad formula, factor or column.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> rng = np.random.default_rng(0)
    >>> g, x = np.repeat(np.arange(8), 6), np.tile([0.0, 1.0], 24)
    >>> d = pd.DataFrame({"y": 1.0 + 0.5 * x + rng.normal(0, 0.3, 8)[g] + rng.normal(0, 0.1, 48), "x": x, "g": g})
    >>> fit = fit_lmm(d, "y ~ x", "g")
    >>> bool(abs(fit.params[1] - 0.5) < 3 * fit.coefficients()["x"]["se"]), fit.tests()["x"]["df2"]
    (True, 46.0)
    >>> bool(fit.random_effects["g"] > fit.scale)   # between-participant variance 0.09 vs residual 0.01
    True
    """
    if not isinstance(group, str) or not group:
        raise InputError(f"group must name the participant column, got {group!r}")
    _check_nested_name(nested)
    design = _build_design(data, formula, levels=levels, factors=factors,
                           extra=[group] + ([nested] if nested else []))
    gidx, groups = _group_index(design.frame[group])
    if len(groups) < 2:
        raise InputError(f"group {group!r} has {len(groups)} level; a random intercept needs at least 2")
    p = design.X.shape[1]
    if len(design.y) <= p:
        raise InputError(f"the LMM needs more observations ({len(design.y)}) than coefficients ({p})")
    run_of, nested = _nested_runs(design, nested, "fit_lmm")
    if run_of is not None:
        return _fit_nested_model(design, formula, group, nested, gidx, len(groups), run_of, reml)
    fit = _fit_random_intercept(design.X, design.y, gidx, len(groups), reml)
    notes = []
    if fit["var_b"] == 0.0:
        notes.append("The MLE may be on the boundary of the parameter space: random-intercept variance 0")
    return ModelFit(
        kind="lmm", formula=formula, names=design.names, params=fit["beta"], cov=fit["cov"],
        df_resid=float(len(design.y) - p), loglik=fit["loglik"], random_effects={group: fit["var_b"]},
        n_obs=int(len(design.y)), n_groups=len(groups), scale=fit["scale"], converged=True, warnings=tuple(notes),
        design=design, extra={"method": "reml" if reml else "ml", "_lmm": fit["profile"],
                                      "_theta": (fit["var_b"], fit["scale"]), "_blocks": (gidx, None)},
    )


class _RandomInterceptProfile:
    """Sufficient statistics of a random-intercept LMM and its (RE)ML log-likelihood.

    With ``gamma = sigma_b^2 / sigma^2`` the inverse covariance of cluster i is
    ``(I - c_i J) / sigma^2``, ``c_i = gamma / (1 + n_i gamma)``, so every quantity of the fit
    is a sum over clusters of the per-cluster sums of x, y and their products: the GLS
    estimate, the residual quadratic form ``Q`` and ``log det(X' H^-1 X)`` cost O(G p^2) per
    value of gamma. The log-likelihood with sigma^2 profiled out (``Q / (N - p)`` for REML,
    ``Q / N`` for ML) is maximised over gamma alone.
    """

    def __init__(self, X, y, gidx, G, reml):
        self.N, self.p = X.shape
        self.reml = bool(reml)
        self.n = np.bincount(gidx, minlength=G).astype(float)
        self.Sx = np.zeros((G, self.p))
        np.add.at(self.Sx, gidx, X)
        self.Sy = np.bincount(gidx, y, minlength=G)
        self.XtX, self.Xty, self.yty = X.T @ X, X.T @ y, float(y @ y)

    def gls(self, gamma):
        c = gamma / (1.0 + self.n * gamma)
        A = self.XtX - (self.Sx * c[:, None]).T @ self.Sx
        b = self.Xty - (self.Sx * c[:, None]).T @ self.Sy
        beta = np.linalg.solve(A, b)
        Q = self.yty - float(np.sum(c * self.Sy**2)) - float(beta @ b)
        return beta, A, max(Q, 1e-300)

    def loglik(self, gamma, sigma2=None):
        """(RE)ML log-likelihood at ``gamma``; with ``sigma2`` given, not profiled."""
        beta, A, Q = self.gls(gamma)
        dof = self.N - self.p if self.reml else self.N
        logdet_h = float(np.sum(np.log1p(self.n * gamma)))
        logdet_a = float(np.linalg.slogdet(A)[1]) if self.reml else 0.0
        if sigma2 is None:
            return -0.5 * (dof * (math.log(2 * math.pi) + math.log(Q / dof) + 1.0) + logdet_h + logdet_a)
        # V = sigma^2 H: log|V| = N log sigma^2 + log|H|, and for REML log|X'V^-1 X| = log|A| - p log sigma^2
        return -0.5 * (dof * math.log(2 * math.pi) + dof * math.log(sigma2) + logdet_h + logdet_a + Q / sigma2)

    # the variance parameters theta = (sigma_b^2, sigma^2) of ModelFit.satterthwaite_df
    def loglik_theta(self, theta) -> float:
        """(RE)ML log-likelihood at ``theta = (sigma_b^2, sigma^2)``, not profiled."""
        return self.loglik(theta[0] / theta[1], theta[1])

    def cov_beta(self, theta) -> np.ndarray:
        """Covariance of the GLS fixed effects at ``theta``: ``sigma^2 (X' H^-1 X)^-1``."""
        _beta, A, _Q = self.gls(theta[0] / theta[1])
        return theta[1] * np.linalg.inv(A)


def _fit_random_intercept(X, y, gidx, G, reml) -> dict:
    """REML/ML fit of the random-intercept LMM over ``gamma`` (coarse grid, then Brent)."""
    prof = _RandomInterceptProfile(X, y, gidx, G, reml)
    grid = np.linspace(-20.0, 12.0, 33)  # log gamma: variance ratios 2e-9 .. 1.6e5
    vals = [prof.loglik(math.exp(t)) for t in grid]
    k = int(np.argmax(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = optimize.minimize_scalar(lambda t: -prof.loglik(math.exp(t)), bounds=(lo, hi), method="bounded",
                                   options={"xatol": 1e-10, "maxiter": 500})
    t_best, ll_best = float(res.x), -float(res.fun)
    gamma = math.exp(t_best)
    ll0 = prof.loglik(0.0)
    if ll0 >= ll_best or (k == 0 and t_best <= grid[0] + 1e-6):
        gamma, ll_best = 0.0, max(ll0, ll_best) if ll0 >= ll_best else ll0
    beta, A, Q = prof.gls(gamma)
    scale = Q / (prof.N - prof.p if reml else prof.N)
    cov = scale * np.linalg.inv(A)
    return {"beta": beta, "cov": 0.5 * (cov + cov.T), "scale": float(scale), "var_b": float(gamma * scale),
            "loglik": float(prof.loglik(gamma)), "profile": prof}



class _NestedInterceptProfile:
    """Sufficient statistics and (RE)ML log-likelihood of the LMM with a random intercept per
    group and one per run within it.

    With ``gamma_b = sigma_b^2 / sigma^2`` and ``gamma_r = sigma_r^2 / sigma^2`` the covariance of
    group i is ``sigma^2 H_i``, ``H_i = I + gamma_r blockdiag_k(J_k) + gamma_b J``. Inverting the
    run blocks first (``c_k = gamma_r / (1 + m_k gamma_r)``, ``w_k = 1 / (1 + m_k gamma_r)`` for a
    run of ``m_k`` rows) and then the group's rank-one term (``t_i = sum_k m_k w_k``,
    ``d_i = gamma_b / (1 + gamma_b t_i)``) gives

    ``a' H_i^-1 b = a'b - sum_k c_k S_a,k S_b,k - d_i (sum_k w_k S_a,k) (sum_k w_k S_b,k)``,
    ``log det H_i = sum_k log(1 + m_k gamma_r) + log(1 + gamma_b t_i)``,

    with ``S_a,k`` the sum of a over run k: every quantity from the per-run sums of x and y, as
    :class:`_RandomInterceptProfile` does per group (to which it reduces at ``gamma_r = 0``).
    """

    def __init__(self, X, y, gidx, G, ridx, R, run_group, reml):
        self.N, self.p = X.shape
        self.reml = bool(reml)
        self.G = G
        self.m = np.bincount(ridx, minlength=R).astype(float)
        self.Sx = np.zeros((R, self.p))
        np.add.at(self.Sx, ridx, X)
        self.Sy = np.bincount(ridx, y, minlength=R)
        self.to_group = np.zeros((G, R))  # sums over the runs of each group as one product
        self.to_group[run_group, np.arange(R)] = 1.0
        self.XtX, self.Xty, self.yty = X.T @ X, X.T @ y, float(y @ y)

    def _per_group(self, v):
        return self.to_group @ v

    def gls(self, gamma_b, gamma_r):
        c = gamma_r / (1.0 + self.m * gamma_r)
        w = 1.0 / (1.0 + self.m * gamma_r)
        t = self._per_group(self.m * w)
        d = gamma_b / (1.0 + gamma_b * t)
        Tx = self._per_group(self.Sx * w[:, None])
        Ty = self._per_group(self.Sy * w)
        A = self.XtX - (self.Sx * c[:, None]).T @ self.Sx - (Tx * d[:, None]).T @ Tx
        b = self.Xty - (self.Sx * c[:, None]).T @ self.Sy - (Tx * d[:, None]).T @ Ty
        beta = np.linalg.solve(A, b)
        Q = self.yty - float(np.sum(c * self.Sy**2)) - float(np.sum(d * Ty**2)) - float(beta @ b)
        logdet_h = float(np.sum(np.log1p(self.m * gamma_r)) + np.sum(np.log1p(gamma_b * t)))
        return beta, A, max(Q, 1e-300), logdet_h

    def loglik(self, gamma_b, gamma_r, sigma2=None):
        """(RE)ML log-likelihood at the variance ratios; with ``sigma2`` given, not profiled."""
        beta, A, Q, logdet_h = self.gls(gamma_b, gamma_r)
        dof = self.N - self.p if self.reml else self.N
        logdet_a = float(np.linalg.slogdet(A)[1]) if self.reml else 0.0
        if sigma2 is None:
            return -0.5 * (dof * (math.log(2 * math.pi) + math.log(Q / dof) + 1.0) + logdet_h + logdet_a)
        return -0.5 * (dof * math.log(2 * math.pi) + dof * math.log(sigma2) + logdet_h + logdet_a + Q / sigma2)

    # the variance parameters theta = (sigma_b^2, sigma_r^2, sigma^2) of ModelFit.satterthwaite_df
    def loglik_theta(self, theta) -> float:
        return self.loglik(theta[0] / theta[2], theta[1] / theta[2], theta[2])

    def cov_beta(self, theta) -> np.ndarray:
        _beta, A, _Q, _ld = self.gls(theta[0] / theta[2], theta[1] / theta[2])
        return theta[2] * np.linalg.inv(A)


def _fit_nested(prof: _NestedInterceptProfile) -> dict:
    """(RE)ML fit over ``(gamma_b, gamma_r) >= 0``: the best point of a coarse grid in log
    ratios (with each ratio also at 0), then L-BFGS-B on the square roots (lme4's ``theta``
    parametrisation, which keeps the boundary reachable)."""
    logs = np.linspace(-8.0, 4.0, 7)
    cand = [0.0] + [math.exp(v) for v in logs]
    best = max(((gb, gr) for gb in cand for gr in cand), key=lambda g: prof.loglik(*g))

    def neg(s):
        return -prof.loglik(s[0] ** 2, s[1] ** 2)

    with _scipy_blas_threads(1):  # tiny matrices: OpenBLAS threads cost more than they give (glmm.py)
        res = optimize.minimize(neg, np.sqrt(best), method="L-BFGS-B", bounds=[(0.0, None)] * 2,
                                options={"ftol": 1e-15, "gtol": 1e-10, "maxiter": 500})
    s = res.x if -res.fun >= prof.loglik(*best) else np.sqrt(best)
    gb, gr = float(s[0] ** 2), float(s[1] ** 2)
    for i in (0, 1):  # a ratio that L-BFGS-B leaves just above 0 is 0 when that is no worse
        g = [gb, gr]
        g[i] = 0.0
        if g[i] != (gb, gr)[i] and prof.loglik(*g) >= prof.loglik(gb, gr) - 1e-10:
            gb, gr = g
    beta, A, Q, _ld = prof.gls(gb, gr)
    scale = Q / (prof.N - prof.p if prof.reml else prof.N)
    cov = scale * np.linalg.inv(A)
    return {"beta": beta, "cov": 0.5 * (cov + cov.T), "scale": float(scale), "var_b": gb * scale,
            "var_r": gr * scale, "loglik": float(prof.loglik(gb, gr)), "converged": bool(res.success)}


def _fit_nested_model(design, formula, group, nested, gidx, G, run_of, reml) -> ModelFit:
    """:func:`fit_lmm` with a random intercept per run within each group."""
    ridx, run_group = _run_index(gidx, run_of)
    prof = _NestedInterceptProfile(design.X, design.y, gidx, G, ridx, len(run_group), run_group, reml)
    fit = _fit_nested(prof)
    notes = [f"The MLE may be on the boundary of the parameter space: {name} variance 0"
             for name, v in ((f"random-intercept ({group})", fit["var_b"]), (f"run ({nested})", fit["var_r"]))
             if v == 0.0]
    p = design.X.shape[1]
    return ModelFit(
        kind="lmm", formula=formula, names=design.names, params=fit["beta"], cov=fit["cov"],
        df_resid=float(len(design.y) - p), loglik=fit["loglik"],
        random_effects={group: fit["var_b"], f"{nested} within {group}": fit["var_r"]},
        n_obs=int(len(design.y)), n_groups=G, scale=fit["scale"], converged=fit["converged"], warnings=tuple(notes),
        design=design, extra={"method": "reml" if reml else "ml", "n_runs": int(len(run_group)), "_lmm": prof,
                              "_theta": (fit["var_b"], fit["var_r"], fit["scale"]),
                              "_blocks": (gidx, ridx)},
    )
