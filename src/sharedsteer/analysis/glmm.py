"""The binary logistic GLMM of the obstacle hits (spec 2.2.6, 3.2.8): random-intercept logistic
regression fitted by Laplace or adaptive Gauss-Hermite quadrature, optionally with a random
intercept per run within the participant (Laplace).

:func:`fit_glmm_binomial` maximises the Laplace or adaptive Gauss-Hermite approximation of the
marginal likelihood (the estimator of R ``lme4::glmer`` with ``nAGQ = n_quadrature``; statsmodels
has no frequentist GLMM, hence this implementation); :func:`glmm_loglik` evaluates it at given
values. The random-intercept likelihood's inner loop is compiled
(:mod:`sharedsteer.analysis._glmm_kernel`); the nested model's (:class:`_NestedGlmmObjective`,
``lme4``'s ``(1 | group) + (1 | group:run)``) is numpy, closed form per participant.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import glob
import os
from typing import Any, Mapping, Sequence

import numpy as np
import scipy
from scipy import optimize, special

from sharedsteer.analysis.modelfit import (ModelFit, _build_design, _check_nested_name, _group_index, _hessian,
                                           _nested_runs, _numeric_column, _run_index, _separation_warnings)
from sharedsteer.errors import InputError

__all__ = ["fit_glmm_binomial", "glmm_loglik", "MAX_QUADRATURE", "SIGMA_BOUNDARY", "FLAT_CURVATURE"]

MAX_QUADRATURE = 25  # lme4 allows up to 25 nodes for a single scalar random effect
SIGMA_BOUNDARY = 1e-2  # logit-scale SD below which SEs are conditional on sigma (a near-singular fit)


def _binomial_constant(y, trials) -> float:
    """``sum log C(n, y)``: the part of the binomial log-likelihood free of the parameters."""
    return float(np.sum(special.gammaln(trials + 1) - special.gammaln(y + 1) - special.gammaln(trials - y + 1)))


def _collapse(cluster, X, y, trials):
    """Rows with the same cluster index and design row summed into one binomial count.

    They enter the likelihood only through their summed successes and trials
    (``y eta - n log(1 + exp(eta))`` is linear in y and n). Returns ``(X, cluster, y, trials)``
    of the collapsed rows (cluster as int64).
    """
    keys, inverse = np.unique(np.column_stack([np.asarray(cluster, dtype=float), X]), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    return (np.ascontiguousarray(keys[:, 1:]), keys[:, 0].astype(np.int64),
            np.bincount(inverse, y, minlength=len(keys)).astype(float),
            np.bincount(inverse, trials, minlength=len(keys)).astype(float))


class _GlmmObjective:
    """Marginal log-likelihood of a random-intercept logistic model for given (beta, sigma).

    With the random intercept written ``b_i = sigma u_i``, ``u_i ~ N(0, 1)``, cluster ``i``
    contributes ``log integral exp(g_i(u)) du / sqrt(2 pi)`` with
    ``g_i(u) = sum_j [y_ij eta_ij - n_ij log(1 + exp(eta_ij))] - u^2 / 2`` and
    ``eta_ij = x_ij beta + sigma u``. The integral is taken with ``K`` Gauss-Hermite nodes
    centred on the mode ``u_i*`` of ``g_i`` and scaled by ``s_i = (-g_i''(u_i*))^(-1/2)``
    (adaptive quadrature); ``K = 1`` is the Laplace approximation ``s_i exp(g_i(u_i*))``.
    The conditional modes are kept between calls to warm-start the next Newton solve.
    """

    def __init__(self, X, y, trials, gidx, n_groups, n_quadrature):
        self.X, self.y, self.n = X, y, trials
        self.gidx, self.G = gidx, n_groups
        z, w = np.polynomial.hermite_e.hermegauss(n_quadrature)  # weight exp(-z^2/2)
        self.z = z
        self.logw = np.log(w) + 0.5 * z**2  # adds back the node weight removed from exp(g)
        self.u = np.zeros(n_groups)
        self.const = _binomial_constant(y, trials)
        # the compiled kernel runs on the collapsed rows: 99 instead of 990 for Chapter 2
        self._Xc, self._gc, self._yc, self._nc = _collapse(gidx, X, y, trials)

    def loglik(self, beta, sigma) -> float:
        """Log-likelihood at (beta, sigma); updates the warm-start modes ``self.u``."""
        # lazy: numba compiles (or loads from its cache) the kernel on import; only a fit needs it
        from sharedsteer.analysis._glmm_kernel import glmm_loglik_kernel

        eta_f = self._Xc @ np.asarray(beta, dtype=float)
        ll = glmm_loglik_kernel(eta_f, self._yc, self._nc, self._gc, float(sigma), self.u, self.z, self.logw)
        return float(ll + self.const)


class _NestedGlmmObjective:
    """Laplace log-likelihood of the logistic model with a random intercept per group and one
    per run within it, for given (beta, s1, s2): ``lme4``'s ``(1 | group) + (1 | group:run)``.

    With ``b_i = s1 u_i`` and ``c_ij = s2 v_ij`` (``u``, ``v`` standard normal) participant ``i``
    contributes ``log integral exp(g_i(u, v)) du dv / (2 pi)^((1 + J_i) / 2)`` over its ``1 + J_i``
    random effects, with

    ``g_i(u, v) = sum_jk [y_ijk eta_ijk - n_ijk log(1 + exp(eta_ijk))] - u^2 / 2 - sum_j v_j^2 / 2``,
    ``eta_ijk = x_ijk beta + s1 u + s2 v_j``.

    Writing ``r_j = sum_k (y_ijk - n_ijk p_ijk)`` and ``w_j = sum_k n_ijk p_ijk (1 - p_ijk)`` for run
    j, the gradient is ``(s1 sum_j r_j - u, s2 r_j - v_j)`` and the negative Hessian has arrow
    structure: ``A = [[a, b'], [b, D]]``, ``a = 1 + s1^2 sum_j w_j``, ``b_j = s1 s2 w_j``,
    ``D = diag(d_j)``, ``d_j = 1 + s2^2 w_j``. Eliminating the diagonal block, the Schur
    complement is ``S = a - sum_j b_j^2 / d_j = 1 + s1^2 sum_j w_j / d_j`` (> 0), so

    * ``log det A = sum_j log d_j + log S``;
    * the Newton step ``A (du, dv) = (g_u, g_v)`` is ``du = (g_u - sum_j b_j g_vj / d_j) / S``,
      ``dv_j = (g_vj - b_j du) / d_j``;

    both in O(J_i) per participant, all participants at once with numpy. The Laplace
    approximation is ``log L_i = g_i(u*, v*) - log det A(u*, v*) / 2`` at the conditional modes
    (the ``(2 pi)^(d/2)`` of the Gaussian integral cancels the normal densities' constants); for
    the logit (canonical) link the negative Hessian equals lme4's ``Z' W Z + I`` term by term, so
    this is ``glmer(..., nAGQ = 1)``'s deviance. At ``s2 = 0`` every ``d_j = 1`` and ``v = 0``:
    ``S = 1 + s1^2 sum_j w_j`` is the random-intercept curvature of :class:`_GlmmObjective`.
    Rows with the same run and design row are collapsed to binomial counts (as there); the
    conditional modes are kept between calls to warm-start the next Newton solve.
    """

    def __init__(self, X, y, trials, gidx, n_groups, ridx, run_group):
        self.G, self.R = int(n_groups), int(len(run_group))
        self.run_group = np.asarray(run_group, dtype=np.int64)
        self.const = _binomial_constant(y, trials)
        self._Xc, self._rc, self._yc, self._nc = _collapse(ridx, X, y, trials)
        self._gc = self.run_group[self._rc]
        self.u = np.zeros(self.G)
        self.v = np.zeros(self.R)

    def _per_group(self, per_run):
        return np.bincount(self.run_group, per_run, minlength=self.G)

    def _g(self, eta_f, s1, s2, u, v):
        """``g_i(u, v)`` of every participant, shape (G,)."""
        eta = eta_f + s1 * u[self._gc] + s2 * v[self._rc]
        run_ll = np.bincount(self._rc, self._yc * eta - self._nc * np.logaddexp(0.0, eta), minlength=self.R)
        return self._per_group(run_ll - 0.5 * v**2) - 0.5 * u**2

    def _derivatives(self, eta_f, s1, s2, u, v):
        """Per-run residual sums ``r`` and weights ``w`` at (u, v)."""
        mu = special.expit(eta_f + s1 * u[self._gc] + s2 * v[self._rc])
        r = np.bincount(self._rc, self._yc - self._nc * mu, minlength=self.R)
        w = np.bincount(self._rc, self._nc * mu * (1.0 - mu), minlength=self.R)
        return r, w

    def modes(self, beta, s1, s2):
        """Conditional modes ``(u*, v*)`` at (beta, s1, s2) by Newton's method with step halving
        per participant (``g_i`` is strictly concave), to a step below 1e-11."""
        eta_f = self._Xc @ np.asarray(beta, dtype=float)
        u = np.zeros(self.G) if s1 == 0.0 else self.u.copy()
        v = np.zeros(self.R) if s2 == 0.0 else self.v.copy()
        g = self._g(eta_f, s1, s2, u, v)
        for _ in range(100):
            r, w = self._derivatives(eta_f, s1, s2, u, v)
            gu = s1 * self._per_group(r) - u
            gv = s2 * r - v
            d = 1.0 + s2 * s2 * w
            b = s1 * s2 * w
            S = 1.0 + s1 * s1 * self._per_group(w / d)
            du = (gu - self._per_group(b * gv / d)) / S
            dv = (gv - b * du[self.run_group]) / d
            t = np.ones(self.G)
            for _half in range(30):
                u_new = u + t * du
                v_new = v + t[self.run_group] * dv
                g_new = self._g(eta_f, s1, s2, u_new, v_new)
                bad = g_new < g - 1e-12 * (1.0 + np.abs(g))
                if not bad.any():
                    break
                t[bad] *= 0.5
            biggest = max(float(np.max(np.abs(t * du), initial=0.0)),
                          float(np.max(np.abs(t[self.run_group] * dv), initial=0.0)))
            u, v, g = u_new, v_new, g_new
            if biggest < 1e-11:
                break
        return eta_f, u, v, g

    def loglik(self, beta, s1, s2) -> float:
        """Laplace log-likelihood at (beta, s1, s2); updates the warm-start modes."""
        s1, s2 = float(s1), float(s2)
        eta_f, u, v, g = self.modes(beta, s1, s2)
        self.u, self.v = u, v
        _r, w = self._derivatives(eta_f, s1, s2, u, v)
        d = 1.0 + s2 * s2 * w
        logdet = float(np.sum(np.log(d))) + float(np.sum(np.log1p(s1 * s1 * self._per_group(w / d))))
        return float(np.sum(g)) - 0.5 * logdet + self.const


def glmm_loglik(data, formula: str, group: str, params: Sequence[float], sigma: float, *,
                n_quadrature: int = 1, trials: str | None = None,
                levels: Mapping[str, Sequence[Any]] | None = None,
                factors: Sequence[str] | None = None) -> float:
    """Approximate marginal log-likelihood of a random-intercept logistic GLMM at given values.

    Parameters
    ----------
    data, formula, group, n_quadrature, trials, levels, factors
        As in :func:`fit_glmm_binomial`.
    params : sequence of float, shape (p,)
        Fixed effects in the order of the treatment-coded design.
    sigma : float
        Random-intercept standard deviation (logit scale), >= 0.

    Returns
    -------
    float
        The log-likelihood (including the binomial coefficients when ``trials`` is given).

    Raises
    ------
    InputError
        For ``params`` of the wrong length, a negative ``sigma``, or bad data, formula or
        quadrature (as :func:`fit_glmm_binomial`).

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> d = pd.DataFrame({"y": [0.0, 1.0, 1.0, 0.0], "g": [0, 0, 1, 1]})
    >>> bool(np.isclose(glmm_loglik(d, "y ~ 1", "g", [0.0], 0.0), 4 * np.log(0.5)))   # sigma 0: plain logistic
    True
    """
    design, y, n, gidx, G = _glmm_inputs(data, formula, group, trials, levels, factors)
    _check_quadrature(n_quadrature)
    beta = np.asarray(params, dtype=float)
    if beta.shape != (design.X.shape[1],):
        raise InputError(f"params must have {design.X.shape[1]} values ({', '.join(design.names)}), got {beta.size}")
    if not sigma >= 0:
        raise InputError(f"sigma must be >= 0 (logit scale), got {sigma}")
    return _GlmmObjective(design.X, y, n, gidx, G, n_quadrature).loglik(beta, float(sigma))



@contextlib.contextmanager
def _scipy_blas_threads(n: int):
    """Limit scipy's bundled OpenBLAS to ``n`` threads within the block (a no-op elsewhere).

    scipy's L-BFGS-B calls BLAS on matrices of a few dozen elements; with the OpenBLAS thread
    pool awake each call waits for the other threads, which on this 2-core machine, shared
    with other work, measured 7-9 ms per iteration instead of 0.2 ms: most of a GLMM fit. The
    thread count is restored after. scipy wheels bundle ``libscipy_openblas`` in ``scipy.libs``;
    without it (a distribution build) nothing is changed.
    """
    lib = _scipy_openblas()
    if lib is None:
        yield
        return
    before = int(lib.scipy_openblas_get_num_threads())
    lib.scipy_openblas_set_num_threads(int(n))
    try:
        yield
    finally:
        lib.scipy_openblas_set_num_threads(before)


@functools.lru_cache(maxsize=1)
def _scipy_openblas():
    libs = os.path.join(os.path.dirname(os.path.dirname(scipy.__file__)), "scipy.libs")
    for path in sorted(glob.glob(os.path.join(libs, "libscipy_openblas*.so*"))):
        try:
            lib = ctypes.CDLL(path)  # already loaded by scipy: this returns the same library
        except OSError:
            continue
        if hasattr(lib, "scipy_openblas_set_num_threads") and hasattr(lib, "scipy_openblas_get_num_threads"):
            return lib
    return None


def _check_quadrature(n_quadrature):
    if not isinstance(n_quadrature, (int, np.integer)) or not 1 <= n_quadrature <= MAX_QUADRATURE:
        raise InputError(f"n_quadrature must be an integer 1..{MAX_QUADRATURE} (1 = Laplace), got {n_quadrature!r}")


def _glmm_inputs(data, formula, group, trials, levels, factors, nested=None):
    if not isinstance(group, str) or not group:
        raise InputError(f"group must name the participant column, got {group!r}")
    extra = [group] + ([trials] if trials else []) + ([nested] if nested else [])
    design = _build_design(data, formula, levels=levels, factors=factors, extra=extra)
    y = design.y
    if trials:
        n = _numeric_column(design.frame, trials, "trials")
        if np.any(n < 1) or np.any(n != np.round(n)):
            raise InputError(f"trials column {trials!r} must hold positive integers")
        if np.any(y < 0) or np.any(y > n) or np.any(y != np.round(y)):
            raise InputError(f"response {design.response!r} must be an integer count between 0 and {trials!r}")
    else:
        bad = ~np.isin(y, (0.0, 1.0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"response {design.response!r} must be 0 or 1 (hit / no hit); data row {i + 1} has {y[i]!r}"
                             " - give trials= for binomial counts")
        n = np.ones_like(y)
    gidx, groups = _group_index(design.frame[group])
    return design, y, n, gidx, len(groups)



def _maximise(obj, X: np.ndarray, y: np.ndarray, n: np.ndarray, *,
              polish: bool = True, n_sd: int = 1) -> tuple[np.ndarray, bool]:
    """Maximum of the GLMM log-likelihood ``obj`` over ``(beta, sd_1..sd_n_sd)``: ``(x, converged)``.

    ``obj.loglik(beta, *sds)`` is the approximate log-likelihood (:class:`_GlmmObjective`, one
    SD; :class:`_NestedGlmmObjective`, the participant's and the run's). A damped IRLS start
    (fixed-effects logistic fit, every SD 1), L-BFGS-B with central-difference gradients
    (one-sided at an SD of 0), then (``polish``) Newton steps on the finite-difference Hessian
    over the fixed effects and the SDs not at the boundary, which move the estimates by up to
    ~1e-4 and the log-likelihood by far less than a likelihood-ratio test resolves: the refits
    of :class:`_ReducedGlmm` skip them (measured: 0.11 s instead of 0.3 s per refit of a
    Chapter 2-sized model under load; starting them from the full fit projected on the reduced
    design was slower still, the separated coordinates being far out).
    """
    p = X.shape[1]
    # start from the fixed-effects logistic fit (a few IRLS steps, damped against separation)
    beta0 = np.zeros(p)
    for _ in range(25):
        mu = special.expit(X @ beta0)
        W = n * mu * (1 - mu) + 1e-9
        step = np.linalg.solve(X.T @ (W[:, None] * X) + 1e-8 * np.eye(p), X.T @ (y - n * mu))
        beta0 = beta0 + np.clip(step, -5, 5)
        if np.max(np.abs(step)) < 1e-8:
            break
    x0 = np.concatenate([beta0, np.ones(n_sd)])
    sd_idx = range(p, p + n_sd)

    def negll(x):
        return -obj.loglik(x[:p], *(max(float(x[k]), 0.0) for k in sd_idx))

    def grad(x):
        g = np.empty_like(x)
        for i in range(x.size):
            h = 1e-6 * max(1.0, abs(x[i]))
            lo = x.copy()
            hi = x.copy()
            hi[i] += h
            lo[i] -= h
            if i >= p and lo[i] < 0:  # one-sided at the sd = 0 boundary
                lo[i] = x[i]
                g[i] = (negll(hi) - negll(lo)) / h
                continue
            g[i] = (negll(hi) - negll(lo)) / (2 * h)
        return g

    bounds = [(None, None)] * p + [(0.0, None)] * n_sd
    with _scipy_blas_threads(1):
        res = optimize.minimize(negll, x0, jac=grad, method="L-BFGS-B", bounds=bounds,
                                options={"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-9, "maxcor": 30})
    x = res.x
    # polish with Newton steps on the finite-difference Hessian: L-BFGS-B stops on a flat
    # criterion a little short of the optimum, which matters for comparisons with lme4
    converged = bool(res.success)
    for _ in range(8 if polish else 0):
        h = 1e-4 * np.maximum(1.0, np.abs(x))
        interior = [k for k in sd_idx if x[k] >= SIGMA_BOUNDARY]
        for k in interior:
            h[k] = min(h[k], 0.1 * x[k])
        idx = np.array(list(range(p)) + interior)
        H = _hessian(lambda v: negll(_put(x, idx, v)), x[idx], h[idx])
        gvec = grad(x)[idx]
        try:
            step = np.linalg.solve(H, gvec)
        except np.linalg.LinAlgError:
            break
        trial = _put(x, idx, x[idx] - step)
        trial[p:] = np.maximum(trial[p:], 0.0)
        if negll(trial) <= negll(x) + 1e-12:
            x = trial
        else:
            break  # no further progress along the Newton direction
        if np.max(np.abs(step)) < 1e-7:
            converged = True
            break
    return x, converged


@dataclasses.dataclass(frozen=True)
class _ReducedGlmm:
    """The maximised log-likelihood of the same GLMM data under another fixed-effects design.

    ``self(X0)`` refits the model with design ``X0`` (the full design times a basis of the null
    space of a hypothesis ``L beta = 0``) and returns its maximum: the reduced model of
    :meth:`ModelFit.likelihood_ratio`. With ``runs = (ridx, run_group)`` the refit is the
    nested model (:class:`_NestedGlmmObjective`), the random effects of the full fit.
    """

    y: np.ndarray
    trials: np.ndarray
    gidx: np.ndarray
    n_groups: int
    n_quadrature: int
    runs: tuple[np.ndarray, np.ndarray] | None = None

    def __call__(self, X0: np.ndarray) -> float:
        X0 = np.ascontiguousarray(X0, dtype=float)
        obj = _objective(X0, self.y, self.trials, self.gidx, self.n_groups, self.n_quadrature, self.runs)
        n_sd = 1 if self.runs is None else 2
        x, _converged = _maximise(obj, X0, self.y, self.trials, polish=False, n_sd=n_sd)
        q = X0.shape[1]
        return obj.loglik(x[:q], *np.maximum(x[q:], 0.0))


def _objective(X, y, n, gidx, G, n_quadrature, runs):
    if runs is None:
        return _GlmmObjective(X, y, n, gidx, G, n_quadrature)
    return _NestedGlmmObjective(X, y, n, gidx, G, *runs)


def fit_glmm_binomial(data, formula: str, group: str, *, n_quadrature: int = 1,
                      trials: str | None = None, levels: Mapping[str, Sequence[Any]] | None = None,
                      factors: Sequence[str] | None = None, nested: str | None = None) -> ModelFit:
    """Random-intercept logistic regression (binary logistic GLMM), as spec 2.2.6 and 3.2.8,
    optionally with a random intercept per run within each group as well.

    ``logit P(y_ij = 1 | b_i) = x_ij beta + b_i``, ``b_i ~ N(0, sigma^2)``, fitted by maximum
    of the Laplace (``n_quadrature = 1``) or adaptive Gauss-Hermite (``n_quadrature > 1``)
    approximation of the marginal likelihood over (beta, sigma), the estimator of
    ``lme4::glmer(..., nAGQ = n_quadrature)``. Standard errors come from the finite-difference
    Hessian of the approximate log-likelihood over (beta, sigma) jointly, as ``lme4`` computes
    them by default.

    With ``nested`` (or inside :func:`~sharedsteer.analysis.modelfit.run_random_effect`) the
    model is ``logit P(y_ijk = 1 | b_i, c_ij) = x_ijk beta + b_i + c_ij``, ``b_i ~ N(0, s1^2)``
    per group, ``c_ij ~ N(0, s2^2)`` per run j of group i, fitted by the Laplace approximation
    over the joint random effects of each group (:class:`_NestedGlmmObjective`: the Hessian is
    an arrow, so the log-determinant and the Newton steps of the conditional modes are closed
    form) and maximised over (beta, s1 >= 0, s2 >= 0): the estimator of
    ``lme4::glmer(y ~ x + (1 | group) + (1 | group:nested), family = binomial, nAGQ = 1)``.
    Obstacles of one run share more than their participant (the driver's state, the road);
    a factor constant within a run (Chapter 2's scheme) is then tested against the run-to-run
    variation. An SD below :data:`SIGMA_BOUNDARY` makes the SEs conditional on it (a warning
    says so); the likelihood-ratio refits (:meth:`ModelFit.likelihood_ratio`) keep both random
    effects.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per observation (obstacle).
    formula : str
        ``"response ~ terms"`` in patsy syntax, e.g. ``"hit ~ scheme * fault"``.
    group : str
        Column identifying the cluster (participant) of the random intercept.
    n_quadrature : int, default 1
        Quadrature nodes per cluster, 1..25 (1 = Laplace). Only 1 with ``nested`` (lme4 allows
        adaptive quadrature only for a single scalar random effect).
    trials : str, optional
        Column with the number of trials when the response counts successes.
    levels : mapping, optional
        Factor -> level order (first = reference). Default: sorted levels.
    factors : sequence of str, optional
        Numeric columns to treat as factors.
    nested : str, optional
        Column of the run (a unit nested in the group; the same id in two groups names two
        runs): adds the random intercept ``c_ij`` per run.

    Returns
    -------
    ModelFit
        ``random_effects = {group: sigma^2}`` (logit scale, squared); with ``nested``,
        ``{group: s1^2, "<nested> within <group>": s2^2}`` (``"run within <group>"`` inside
        the block), the SDs in ``extra["random_effects_sd"]`` and the number of runs in
        ``extra["n_runs"]``; ``df_resid = n_obs - p`` (SPSS residual df).

    Raises
    ------
    InputError
        For fewer than two clusters, a response that is not 0/1 (or a count up to ``trials``),
        a bad formula, factor, column or ``n_quadrature``; with ``nested``, ``n_quadrature > 1``,
        or as many runs as observations (one row per run: a run intercept per observation,
        which the binomial likelihood cannot tell from the fixed effects; lme4 refuses it
        too, "number of levels of each grouping factor must be < number of observations").

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> rng = np.random.default_rng(0)
    >>> g = np.repeat(np.arange(30), 20)
    >>> x = np.tile([0.0, 1.0], 300)
    >>> eta = -0.5 + 1.0 * x + rng.normal(0, 1.0, 30)[g]
    >>> d = pd.DataFrame({"y": rng.random(600) < 1 / (1 + np.exp(-eta)), "x": x, "g": g})
    >>> fit = fit_glmm_binomial(d.astype(float), "y ~ x", "g")
    >>> bool(abs(fit.params[1] - 1.0) < 2 * fit.coefficients()["x"]["se"])
    True
    >>> sorted(fit.tests())
    ['x']

    A random intercept per run of 10 rows as well (two runs per participant):

    >>> d["run"] = np.arange(600) // 10 % 2
    >>> runs = fit_glmm_binomial(d.astype(float), "y ~ x", "g", nested="run")
    >>> sorted(runs.random_effects), runs.extra["n_runs"]
    (['g', 'run within g'], 60)
    """
    _check_quadrature(n_quadrature)
    _check_nested_name(nested)
    design, y, n, gidx, G = _glmm_inputs(data, formula, group, trials, levels, factors, nested)
    if G < 2:
        raise InputError(f"group {group!r} has {G} level; a random intercept needs at least 2 clusters")
    run_of, nested = _nested_runs(design, nested, "fit_glmm_binomial")
    runs = None
    if run_of is not None:
        if n_quadrature != 1:
            raise InputError(f"n_quadrature = {n_quadrature} with a run effect ({nested!r}): adaptive quadrature is "
                             "defined for a single scalar random effect (as in lme4); use n_quadrature=1 (Laplace)")
        runs = _run_index(gidx, run_of)
        if len(runs[1]) >= len(y):
            raise InputError(f"{len(runs[1])} runs ({nested!r} within {group!r}) for {len(y)} observations: a run "
                             "intercept per observation is not identifiable in a binomial GLMM (lme4: the number of "
                             "levels of each grouping factor must be < number of observations); fit without the run "
                             "effect")
    X = design.X
    p = X.shape[1]
    obj = _objective(X, y, n, gidx, G, n_quadrature, runs)
    notes = _separation_warnings(design, y, n if trials else None, "binomial")
    separated = bool(notes)
    n_sd = 1 if runs is None else 2
    x, converged = _maximise(obj, X, y, n, n_sd=n_sd)

    def negll(x):
        return -obj.loglik(x[:p], *(max(float(v), 0.0) for v in x[p:]))

    x = np.concatenate([x[:p], np.maximum(x[p:], 0.0)])
    sds = [float(v) for v in x[p:]]
    names = [group] if runs is None else [group, f"{nested} within {group}"]
    h = 1e-4 * np.maximum(1.0, np.abs(x))
    interior = [p + k for k in range(n_sd) if sds[k] >= SIGMA_BOUNDARY]
    for k in interior:
        h[k] = min(h[k], 0.1 * x[k])  # keep the sd steps inside sd >= 0
    for k in range(n_sd):
        if sds[k] < SIGMA_BOUNDARY:
            what = "random-intercept" if k == 0 else "run-intercept"
            label = "sigma" if runs is None else f"sd of {names[k]}"
            notes.append(f"{what} variance at the boundary ({label} = {sds[k]:.3g}); "
                         "standard errors are conditional on it")
    idx = np.array(list(range(p)) + interior)
    H = _hessian(lambda v: negll(_put(x, idx, v)), x[idx], h[idx])
    cov = _covariance(H)[:p, :p]
    cov = 0.5 * (cov + cov.T)
    loglik = -negll(x)
    extra = {"method": "laplace" if n_quadrature == 1 else "adaptive_gauss_hermite",
             "n_quadrature": int(n_quadrature), "random_effects_sd": dict(zip(names, sds)),
             "_separated": separated, "_reduced_loglik": _ReducedGlmm(y, n, gidx, G, int(n_quadrature), runs)}
    if runs is not None:
        extra["n_runs"] = int(len(runs[1]))
    return ModelFit(
        kind="glmm_binomial", formula=formula, names=design.names, params=x[:p].copy(), cov=cov,
        df_resid=float(len(y) - p), loglik=loglik, random_effects={k: sd**2 for k, sd in zip(names, sds)},
        n_obs=int(len(y)), n_groups=G, scale=1.0, converged=converged, warnings=tuple(notes),
        design=design, extra=extra,
    )


FLAT_CURVATURE = 1e-9
"""Relative curvature below which a direction of the negative log-likelihood counts as flat."""


def _covariance(H: np.ndarray) -> np.ndarray:
    """Inverse of a finite-difference Hessian that stays sensible under separation.

    A diverged (separated) coefficient leaves a direction whose true curvature is ~exp(-20),
    below the finite-difference noise, so a plain inverse can come out indefinite and corrupt
    every variance. Eigenvalues below ``FLAT_CURVATURE * max`` are raised to that floor: the flat
    directions get huge variances (as lme4 reports for separated cells) and the others keep
    theirs. For a well-conditioned Hessian this is the plain inverse.
    """
    H = 0.5 * (H + H.T)
    w, v = np.linalg.eigh(H)
    floor = FLAT_CURVATURE * max(float(w.max()), 1e-300)
    w = np.maximum(w, floor)
    return (v / w) @ v.T


def _put(x, idx, v):
    y = x.copy()
    y[idx] = v
    return y

