"""The binary logistic GLMM of the obstacle hits (spec 2.2.6, 3.2.8): random-intercept logistic
regression fitted by Laplace or adaptive Gauss-Hermite quadrature.

:func:`fit_glmm_binomial` maximises the Laplace or adaptive Gauss-Hermite approximation of the
marginal likelihood (the estimator of R ``lme4::glmer`` with ``nAGQ = n_quadrature``; statsmodels
has no frequentist GLMM, hence this implementation); :func:`glmm_loglik` evaluates it at given
values. The likelihood's inner loop is compiled (:mod:`sharedsteer.analysis._glmm_kernel`).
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

from sharedsteer.analysis.modelfit import (ModelFit, _build_design, _group_index, _hessian, _numeric_column,
                                           _separation_warnings)
from sharedsteer.errors import InputError

__all__ = ["fit_glmm_binomial", "glmm_loglik", "MAX_QUADRATURE", "SIGMA_BOUNDARY", "FLAT_CURVATURE"]

MAX_QUADRATURE = 25  # lme4 allows up to 25 nodes for a single scalar random effect
SIGMA_BOUNDARY = 1e-2  # logit-scale SD below which SEs are conditional on sigma (a near-singular fit)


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
        self.const = float(np.sum(special.gammaln(trials + 1) - special.gammaln(y + 1)
                                  - special.gammaln(trials - y + 1)))
        # rows with the same cluster and design row enter the likelihood only through their
        # summed successes and trials (y eta - n log(1 + exp(eta)) is linear in y and n), so the
        # compiled kernel runs on the collapsed rows: 99 instead of 990 for Chapter 2
        keys, inverse = np.unique(np.column_stack([gidx.astype(float), X]), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        self._Xc = np.ascontiguousarray(keys[:, 1:])
        self._gc = keys[:, 0].astype(np.int64)
        self._yc = np.bincount(inverse, y, minlength=len(keys)).astype(float)
        self._nc = np.bincount(inverse, trials, minlength=len(keys)).astype(float)

    def loglik(self, beta, sigma) -> float:
        """Log-likelihood at (beta, sigma); updates the warm-start modes ``self.u``."""
        # lazy: numba compiles (or loads from its cache) the kernel on import; only a fit needs it
        from sharedsteer.analysis._glmm_kernel import glmm_loglik_kernel

        eta_f = self._Xc @ np.asarray(beta, dtype=float)
        ll = glmm_loglik_kernel(eta_f, self._yc, self._nc, self._gc, float(sigma), self.u, self.z, self.logw)
        return float(ll + self.const)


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


def _glmm_inputs(data, formula, group, trials, levels, factors):
    if not isinstance(group, str) or not group:
        raise InputError(f"group must name the participant column, got {group!r}")
    extra = [group] + ([trials] if trials else [])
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



def _maximise(obj: _GlmmObjective, X: np.ndarray, y: np.ndarray, n: np.ndarray, *,
              polish: bool = True) -> tuple[np.ndarray, bool]:
    """Maximum of the GLMM log-likelihood ``obj`` over ``(beta, sigma)``: ``(x, converged)``.

    A damped IRLS start (fixed-effects logistic fit), L-BFGS-B with central-difference
    gradients, then (``polish``) Newton steps on the finite-difference Hessian, which move the
    estimates by up to ~1e-4 and the log-likelihood by far less than a likelihood-ratio test
    resolves: the refits of :class:`_ReducedGlmm` skip them (measured: 0.11 s instead of 0.3 s
    per refit of a Chapter 2-sized model under load; starting them from the full fit projected
    on the reduced design was slower still, the separated coordinates being far out).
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
    x0 = np.concatenate([beta0, [1.0]])

    def negll(x):
        return -obj.loglik(x[:p], max(float(x[p]), 0.0))

    def grad(x):
        g = np.empty_like(x)
        for i in range(x.size):
            h = 1e-6 * max(1.0, abs(x[i]))
            lo = x.copy()
            hi = x.copy()
            hi[i] += h
            lo[i] -= h
            if i == p and lo[i] < 0:  # one-sided at the sigma = 0 boundary
                lo[i] = x[i]
                g[i] = (negll(hi) - negll(lo)) / h
                continue
            g[i] = (negll(hi) - negll(lo)) / (2 * h)
        return g

    bounds = [(None, None)] * p + [(0.0, None)]
    with _scipy_blas_threads(1):
        res = optimize.minimize(negll, x0, jac=grad, method="L-BFGS-B", bounds=bounds,
                                options={"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-9, "maxcor": 30})
    x = res.x
    # polish with Newton steps on the finite-difference Hessian: L-BFGS-B stops on a flat
    # criterion a little short of the optimum, which matters for comparisons with lme4
    converged = bool(res.success)
    for _ in range(8 if polish else 0):
        h = 1e-4 * np.maximum(1.0, np.abs(x))
        interior = x[p] >= SIGMA_BOUNDARY
        h[p] = min(h[p], 0.1 * x[p]) if interior else h[p]
        idx = np.arange(p + 1) if interior else np.arange(p)
        H = _hessian(lambda v: negll(_put(x, idx, v)), x[idx], h[idx])
        gvec = grad(x)[idx]
        try:
            step = np.linalg.solve(H, gvec)
        except np.linalg.LinAlgError:
            break
        trial = _put(x, idx, x[idx] - step)
        if trial[p] < 0:
            trial[p] = 0.0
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
    :meth:`ModelFit.likelihood_ratio`.
    """

    y: np.ndarray
    trials: np.ndarray
    gidx: np.ndarray
    n_groups: int
    n_quadrature: int

    def __call__(self, X0: np.ndarray) -> float:
        X0 = np.ascontiguousarray(X0, dtype=float)
        obj = _GlmmObjective(X0, self.y, self.trials, self.gidx, self.n_groups, self.n_quadrature)
        x, _converged = _maximise(obj, X0, self.y, self.trials, polish=False)
        q = X0.shape[1]
        return obj.loglik(x[:q], max(float(x[q]), 0.0))


def fit_glmm_binomial(data, formula: str, group: str, *, n_quadrature: int = 1,
                      trials: str | None = None, levels: Mapping[str, Sequence[Any]] | None = None,
                      factors: Sequence[str] | None = None) -> ModelFit:
    """Random-intercept logistic regression (binary logistic GLMM), as spec 2.2.6 and 3.2.8.

    ``logit P(y_ij = 1 | b_i) = x_ij beta + b_i``, ``b_i ~ N(0, sigma^2)``, fitted by maximum
    of the Laplace (``n_quadrature = 1``) or adaptive Gauss-Hermite (``n_quadrature > 1``)
    approximation of the marginal likelihood over (beta, sigma), the estimator of
    ``lme4::glmer(..., nAGQ = n_quadrature)``. Standard errors come from the finite-difference
    Hessian of the approximate log-likelihood over (beta, sigma) jointly, as ``lme4`` computes
    them by default.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per observation (obstacle).
    formula : str
        ``"response ~ terms"`` in patsy syntax, e.g. ``"hit ~ scheme * fault"``.
    group : str
        Column identifying the cluster (participant) of the random intercept.
    n_quadrature : int, default 1
        Quadrature nodes per cluster, 1..25 (1 = Laplace).
    trials : str, optional
        Column with the number of trials when the response counts successes.
    levels : mapping, optional
        Factor -> level order (first = reference). Default: sorted levels.
    factors : sequence of str, optional
        Numeric columns to treat as factors.

    Returns
    -------
    ModelFit
        ``random_effects = {group: sigma^2}``; ``df_resid = n_obs - p`` (SPSS residual df).

    Raises
    ------
    InputError
        For fewer than two clusters, a response that is not 0/1 (or a count up to ``trials``),
        a bad formula, factor, column or ``n_quadrature``.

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
    """
    _check_quadrature(n_quadrature)
    design, y, n, gidx, G = _glmm_inputs(data, formula, group, trials, levels, factors)
    if G < 2:
        raise InputError(f"group {group!r} has {G} level; a random intercept needs at least 2 clusters")
    X = design.X
    p = X.shape[1]
    obj = _GlmmObjective(X, y, n, gidx, G, n_quadrature)
    notes = _separation_warnings(design, y, n if trials else None, "binomial")
    separated = bool(notes)
    x, converged = _maximise(obj, X, y, n)

    def negll(x):
        return -obj.loglik(x[:p], max(float(x[p]), 0.0))

    sigma = float(max(x[p], 0.0))
    h = 1e-4 * np.maximum(1.0, np.abs(x))
    if sigma >= SIGMA_BOUNDARY:
        h[p] = min(h[p], 0.1 * sigma)  # keep the sigma steps inside sigma >= 0
        H = _hessian(negll, x, h)
        cov = _covariance(H)[:p, :p]
    else:
        notes.append(f"random-intercept variance at the boundary (sigma = {sigma:.3g}); "
                     "standard errors are conditional on it")
        H = _hessian(lambda v: negll(np.concatenate([v, [sigma]])), x[:p], h[:p])
        cov = _covariance(H)
    cov = 0.5 * (cov + cov.T)
    loglik = -negll(x)
    return ModelFit(
        kind="glmm_binomial", formula=formula, names=design.names, params=x[:p].copy(), cov=cov,
        df_resid=float(len(y) - p), loglik=loglik, random_effects={group: sigma**2},
        n_obs=int(len(y)), n_groups=G, scale=1.0, converged=converged, warnings=tuple(notes),
        design=design,
        extra={"method": "laplace" if n_quadrature == 1 else "adaptive_gauss_hermite",
               "n_quadrature": int(n_quadrature), "random_effects_sd": {group: sigma},
               "_separated": separated, "_reduced_loglik": _ReducedGlmm(y, n, gidx, G, int(n_quadrature))},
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

