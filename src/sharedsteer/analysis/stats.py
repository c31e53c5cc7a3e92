"""Statistics reported the way the dissertation reports them (spec 2.2.6, 3.2.8).

Models
------
* :func:`fit_glmm_binomial` - binary (or binomial-count) logistic regression with a random
  intercept per participant, fitted by maximising the Laplace or adaptive Gauss-Hermite
  approximation of the marginal likelihood (the estimator of R ``lme4::glmer`` with
  ``nAGQ = n_quadrature``). statsmodels has no frequentist GLMM, hence this implementation.
* :func:`fit_lmm` - linear mixed model with a random intercept (statsmodels ``MixedLM``, REML).
* :func:`fit_poisson` - Poisson regression of counts (statsmodels ``GLM``), optional exposure.
* :func:`anova_type3` - univariate ANOVA with Type III sums of squares (ordinary least squares).

Every fit returns a :class:`ModelFit`, which carries the estimates and their covariance and
answers the follow-up questions of the spec: Wald tests of main effects and interactions
(:meth:`ModelFit.tests`), simple main effects (:meth:`ModelFit.simple_effects`), estimated
marginal means (:meth:`ModelFit.marginal_means`) and pairwise comparisons with sequential
Bonferroni (Holm) and plain Bonferroni adjustment (:meth:`ModelFit.pairwise`).

Coding and tests
----------------
Factors use treatment coding with their levels in sorted order unless ``levels`` says
otherwise, so the coefficients read as differences from the first level. The *tests* do not
depend on the coding: each term is tested as a set of contrasts among the estimated cell means
(main effects average the cell means over the other factors with equal weights), which is the
Type III hypothesis that SPSS tests with sum-to-zero contrasts (REFERENCES.md section 5).

Degrees of freedom: SPSS GENLINMIXED, which the spec used, reports F tests with the residual
degrees of freedom ``n - rank(X)`` as denominator (``F(2, 981)`` for 990 obstacles and 9 cell
means in 2.3.1; ``F(3, 508)`` for 512 manoeuvres and 4 schemes in 3.3.2). The GLMM, LMM and
ANOVA tests use that ``df2``; the Poisson tests are Wald chi-square tests (``df2`` is None), as
the spec reports ``chi^2`` for them (3.3.1.1.1).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import math
import re
import warnings
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy import optimize, special
from scipy import stats as sps

from sharedsteer.errors import InputError, require_columns, require_in

__all__ = [
    "ModelFit",
    "fit_glmm_binomial",
    "fit_lmm",
    "fit_poisson",
    "anova_type3",
    "holm",
    "bonferroni",
    "glmm_loglik",
]

MAX_QUADRATURE = 25  # lme4 allows up to 25 nodes for a single scalar random effect
SIGMA_BOUNDARY = 1e-2  # logit-scale SD below which SEs are conditional on sigma (a near-singular fit)


# --------------------------------------------------------------------------------------------
# multiple comparisons


def bonferroni(pvalues: Sequence[float]) -> np.ndarray:
    """Bonferroni-adjusted p-values: ``min(1, m p)`` for ``m`` tests.

    Parameters
    ----------
    pvalues : sequence of float, shape (m,)
        Unadjusted p-values in [0, 1].

    Returns
    -------
    numpy.ndarray, shape (m,)
    """
    return _adjust(pvalues, "bonferroni")


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm's step-down ("sequential Bonferroni") adjusted p-values.

    The ``k``-th smallest p-value (``k = 1..m``) is multiplied by ``m - k + 1``; a running
    maximum keeps the adjusted values in the order of the raw ones, and values are capped at 1.
    A hypothesis is rejected at level alpha when its adjusted p-value is below alpha, which is
    the SPSS "sequential Bonferroni" decision rule.

    Parameters
    ----------
    pvalues : sequence of float, shape (m,)
        Unadjusted p-values in [0, 1].

    Returns
    -------
    numpy.ndarray, shape (m,)
        Adjusted p-values in the order of the input.
    """
    return _adjust(pvalues, "holm")


def _adjust(pvalues: Sequence[float], method: str) -> np.ndarray:
    """Adjusted p-values, the values of statsmodels' ``multipletests`` (tested equal); written
    here because ``multipletests`` runs a full garbage collection on every call (0.1-0.4 s),
    which dominated the analysis of a replicated study in a power analysis."""
    p = _pvalues(pvalues)
    m = p.size
    if m == 0:
        return p
    if method == "bonferroni":
        return np.minimum(1.0, m * p)
    order = np.argsort(p, kind="stable")
    stepped = np.maximum.accumulate(p[order] * np.arange(m, 0, -1))  # Holm's step-down
    out = np.empty(m)
    out[order] = np.minimum(1.0, stepped)
    return out


def _pvalues(pvalues: Sequence[float]) -> np.ndarray:
    p = np.asarray(pvalues, dtype=float).ravel()
    if np.any(~np.isfinite(p)) or np.any(p < 0) or np.any(p > 1):
        raise InputError(f"pvalues must lie in [0, 1], got {p.tolist()}")
    return p


# --------------------------------------------------------------------------------------------
# design matrices


@dataclasses.dataclass(frozen=True)
class _Design:
    response: str
    y: np.ndarray
    X: np.ndarray
    names: tuple[str, ...]
    design_info: Any  # patsy DesignInfo of the right-hand side
    term_columns: dict[str, tuple[int, ...]]
    term_factors: dict[str, tuple[str, ...]]
    factor_levels: dict[str, tuple[Any, ...]]
    covariate_means: dict[str, float]
    frame: Any  # the rows used, with factors as ordered categoricals


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*")


def _variables_in(formula: str, columns: Sequence[str]) -> list[str]:
    tokens = set(_IDENT.findall(formula))
    return [c for c in columns if c in tokens]


def _build_design(data, formula: str, *, levels: Mapping[str, Sequence[Any]] | None,
                  factors: Sequence[str] | None, extra: Sequence[str] = ()) -> _Design:
    import pandas as pd
    import patsy

    if not isinstance(formula, str) or "~" not in formula:
        raise InputError(f"formula must look like 'response ~ a * b', got {formula!r}")
    if data is None or len(data) == 0:
        raise InputError("data is empty; expected one row per observation")
    df = pd.DataFrame(data).copy()
    df.columns = [str(c) for c in df.columns]
    lhs, rhs = formula.split("~", 1)
    response = lhs.strip()
    if not _IDENT.fullmatch(response):
        raise InputError(f"formula response must be a column name, got {response!r}")
    used = _variables_in(rhs, list(df.columns))
    require_columns("data", df.columns, [response, *extra])
    # identifiers not followed by "(" are variables; function names (C, I, np.log) are not
    unknown = [t for t in re.findall(r"[A-Za-z_][A-Za-z0-9_.]*(?!\s*\()(?![A-Za-z0-9_.])", rhs)
               if t not in df.columns and t not in ("Sum", "Treatment", "Poly", "Diff", "Helmert")]
    if unknown:
        require_columns("data (formula terms)", df.columns, unknown)
    levels = dict(levels or {})
    factors = set(factors or ()) | set(levels)
    for name in factors:
        if name not in df.columns:
            raise InputError(f"factor {name!r} is not a column of data; it has: {', '.join(df.columns)}")
    keep = [response, *used, *[e for e in extra if e not in used and e != response]]
    df = df[keep]
    if df.isna().any().any():
        col = df.columns[df.isna().any()].tolist()[0]
        row = int(np.flatnonzero(df[col].isna().to_numpy())[0])
        raise InputError(f"data column {col!r} has a missing value at data row {row + 1}")
    factor_levels: dict[str, tuple[Any, ...]] = {}
    covariate_means: dict[str, float] = {}
    for name in used:
        col = df[name]
        is_factor = name in factors or not pd.api.types.is_numeric_dtype(col) or pd.api.types.is_bool_dtype(col)
        if is_factor:
            present = sorted(pd.unique(col), key=_sort_key)
            order = list(levels.get(name, present))
            missing = [v for v in present if v not in order]
            if missing:
                raise InputError(f"levels for {name!r} lack {missing}; given {order}")
            if len(order) < 2:
                raise InputError(f"factor {name!r} needs at least 2 levels, got {order}")
            df[name] = pd.Categorical(col, categories=order, ordered=False)
            factor_levels[name] = tuple(order)
        else:
            covariate_means[name] = float(col.mean())
    y = pd.to_numeric(df[response], errors="coerce").to_numpy(dtype=float)
    if np.any(~np.isfinite(y)):
        row = int(np.flatnonzero(~np.isfinite(y))[0])
        raise InputError(f"response {response!r} must be numeric; data row {row + 1} has {df[response].iloc[row]!r}")
    try:
        X = patsy.dmatrix(rhs, df, return_type="dataframe", NA_action="raise")
    except patsy.PatsyError as exc:
        raise InputError(f"cannot build the model from formula {formula!r}: {str(exc).splitlines()[0]}") from None
    info = X.design_info
    rank = np.linalg.matrix_rank(X.to_numpy())
    if rank < X.shape[1]:
        raise InputError(
            f"the design of {formula!r} is rank deficient ({rank} of {X.shape[1]} columns); "
            "some factor combination has no data - drop the interaction or the empty level"
        )
    term_columns, term_factors = {}, {}
    for term, sl in info.term_name_slices.items():
        if term == "Intercept":
            continue
        term_columns[term] = tuple(range(sl.start, sl.stop))
        term_factors[term] = tuple(v for v in used if v in set(_IDENT.findall(term)))
    return _Design(response, y, X.to_numpy(dtype=float), tuple(X.columns), info, term_columns,
                   term_factors, factor_levels, covariate_means, df)


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float, np.integer, np.floating)) else (1, 0, str(v))


# --------------------------------------------------------------------------------------------
# the fit result and its follow-up tests


@dataclasses.dataclass(frozen=True)
class ModelFit:
    """A fitted model: estimates, covariance and what is needed for follow-up tests.

    Attributes
    ----------
    kind : str
        ``"glmm_binomial"``, ``"lmm"``, ``"poisson"`` or ``"anova"``.
    formula : str
    names : tuple of str
        Coefficient names (patsy, treatment coding), e.g. ``"scheme[T.CL]"``.
    params : numpy.ndarray, shape (p,)
        Fixed-effect estimates (link scale: logit, identity or log).
    cov : numpy.ndarray, shape (p, p)
        Their covariance.
    df_resid : float or None
        Denominator degrees of freedom of the F and t tests; None for chi-square/z tests.
    loglik : float
        Maximised log-likelihood (REML criterion for the LMM, as statsmodels reports it).
    random_effects : dict
        Grouping variable -> random-intercept variance (empty without random effects).
    n_obs, n_groups : int
    scale : float
        Residual variance (LMM, ANOVA) or 1.
    converged : bool
    warnings : tuple of str
        Conditions worth reading before the tests (separation, boundary fits).
    """

    kind: str
    formula: str
    names: tuple[str, ...]
    params: np.ndarray
    cov: np.ndarray
    df_resid: float | None
    loglik: float
    random_effects: dict[str, float]
    n_obs: int
    n_groups: int
    scale: float
    converged: bool
    warnings: tuple[str, ...]
    design: _Design = dataclasses.field(repr=False)
    extra: dict[str, Any] = dataclasses.field(default_factory=dict, repr=False)

    # -- coefficients ------------------------------------------------------------------------
    def coefficients(self) -> dict[str, dict[str, float]]:
        """``name -> {estimate, se, z, p}`` (``t`` and df-based p when ``df_resid`` is set
        for the ANOVA; z and normal p otherwise, as lme4, statsmodels MixedLM and GLM do)."""
        se = np.sqrt(np.clip(np.diag(self.cov), 0.0, None))
        out = {}
        for i, n in enumerate(self.names):
            z = self.params[i] / se[i] if se[i] > 0 else math.nan
            if self.kind == "anova":
                p = 2 * sps.t.sf(abs(z), self.df_resid)
            else:
                p = 2 * sps.norm.sf(abs(z))
            out[n] = {"estimate": float(self.params[i]), "se": float(se[i]), "z": float(z), "p": float(p)}
        return out

    # -- Wald tests --------------------------------------------------------------------------
    def _wald(self, L: np.ndarray, ddf: str = "residual") -> dict[str, float]:
        L = np.atleast_2d(L)
        # drop contrasts that are linear combinations of others (empty or repeated rows)
        u, s, vt = np.linalg.svd(L, full_matrices=False)
        keep = s > 1e-10 * max(1.0, s.max(initial=0.0))
        L = (np.diag(s[keep]) @ vt[keep])
        df1 = int(L.shape[0])
        est = L @ self.params
        V = L @ self.cov @ L.T
        chi2 = float(est @ np.linalg.solve(V, est))
        if self.df_resid is None:
            return {"statistic": chi2, "df1": df1, "df2": None, "p": float(sps.chi2.sf(chi2, df1)),
                    "kind": "chi2"}
        F = chi2 / df1
        df2 = float(self.df_resid)
        if ddf == "satterthwaite":
            df2 = self.satterthwaite_df(L)
        elif ddf != "residual":
            raise InputError(f"ddf must be 'residual' or 'satterthwaite', got {ddf!r}")
        return {"statistic": F, "df1": df1, "df2": df2, "p": float(sps.f.sf(F, df1, df2)), "kind": "F"}

    # -- Satterthwaite degrees of freedom (LMM) ----------------------------------------------
    @functools.cached_property
    def _variance_parameters(self):
        """(profile, theta = (sigma_b^2, sigma^2), asymptotic covariance of theta) of an LMM."""
        if self.kind != "lmm":
            raise InputError(f"Satterthwaite degrees of freedom are defined for the LMM, not for {self.kind!r}")
        group = next(iter(self.random_effects))
        gidx, groups = _group_index(self.design.frame[group])
        prof = _RandomInterceptProfile(self.design.X, self.design.y, gidx, len(groups),
                                       self.extra.get("method", "reml") == "reml")
        theta = np.array([self.random_effects[group], self.scale])

        def ll(t):
            return prof.loglik(t[0] / t[1], t[1])

        h = 1e-4 * np.maximum(theta, 1e-8 * theta[1])
        H = _hessian(ll, theta, h)  # of the log-likelihood: its negative inverse is the covariance
        return prof, theta, np.linalg.inv(-H)

    def satterthwaite_df(self, L: np.ndarray) -> float:
        """Satterthwaite denominator df of the F test of ``L beta = 0`` (LMM only).

        For one contrast ``l``: ``nu = 2 (l C l')^2 / (g' A g)``, ``C(theta)`` the covariance of
        the fixed effects as a function of the variance parameters ``theta = (sigma_b^2,
        sigma^2)``, ``g`` its gradient (central differences) and ``A`` the asymptotic
        covariance of ``theta`` (inverse of the negative Hessian of the (RE)ML log-likelihood).
        For q contrasts, the q eigen-directions of ``L C L'`` give ``nu_m`` and
        ``df = 2 E / (E - q)``, ``E = sum nu_m / (nu_m - 2)`` (2 when some ``nu_m <= 2``): the
        method of SPSS MIXED and of R lmerTest (Kuznetsova et al. 2017), which the tests
        check. At a zero random-intercept variance the residual df is returned.
        """
        if self.kind == "lmm" and next(iter(self.random_effects.values())) <= 0.0:
            return float(self.df_resid)  # no variance component to carry: the residual df
        prof, theta, A = self._variance_parameters
        L = np.atleast_2d(np.asarray(L, dtype=float))

        def cov_at(t):
            _beta, Amat, _Q = prof.gls(t[0] / t[1])
            return t[1] * np.linalg.inv(Amat)

        h = 1e-5 * theta
        dC = [(cov_at(theta + e) - cov_at(theta - e)) / (2 * e.max()) for e in np.diag(h)]
        w, P = np.linalg.eigh(L @ self.cov @ L.T)
        nus = []
        for m in range(len(w)):
            l = P[:, m] @ L
            g = np.array([l @ d @ l for d in dC])
            nus.append(2.0 * w[m] ** 2 / float(g @ A @ g))
        nus = np.array(nus)
        if nus.size == 1:
            return float(nus[0])
        if np.all(np.abs(np.diff(nus)) < 1e-8):
            return float(nus.mean())
        if np.any(nus <= 2):
            return 2.0
        E = float(np.sum(nus / (nus - 2)))
        return 2 * E / (E - nus.size)

    def _grid(self):
        """Cell-mean design rows over all factor-level combinations (covariates at their mean)."""
        return self._cell_grid

    @functools.cached_property
    def _cell_grid(self):
        # built once per fit: every test, simple effect and comparison reads it
        import pandas as pd
        import patsy

        d = self.design
        names = list(d.factor_levels)
        combos = list(itertools.product(*(d.factor_levels[n] for n in names))) or [()]
        grid = pd.DataFrame(combos, columns=names) if names else pd.DataFrame(index=[0])
        for n in names:
            grid[n] = pd.Categorical(grid[n], categories=list(d.factor_levels[n]))
        for c, m in d.covariate_means.items():
            grid[c] = m
        G = np.asarray(patsy.build_design_matrices([d.design_info], grid)[0], dtype=float)
        shape = tuple(len(d.factor_levels[n]) for n in names)
        return names, shape, G

    def _contrast(self, contrast_factors: Sequence[str], at: Mapping[str, Any] | None = None) -> np.ndarray:
        """Rows ``L`` with ``L beta`` = the Type III contrasts of ``contrast_factors``.

        Factors in ``at`` are fixed at the given level; all others are averaged with equal
        weights, so a main effect in a model with an interaction is tested on the marginal means.
        """
        names, shape, G = self._grid()
        at = dict(at or {})
        K = np.ones((1, 1))
        for n, k in zip(names, shape):
            if n in contrast_factors:
                M = np.hstack([np.ones((k - 1, 1)), -np.eye(k - 1)])  # first level minus each other
            elif n in at:
                M = np.zeros((1, k))
                M[0, self.design.factor_levels[n].index(at[n])] = 1.0
            else:
                M = np.full((1, k), 1.0 / k)
            K = np.kron(K, M)
        return K @ G

    def tests(self, ddf: str = "residual") -> dict[str, dict[str, float]]:
        """Wald tests of every model term: ``term -> {statistic, df1, df2, p, kind}``.

        Terms made only of factors are tested as Type III contrasts among cell means; a term
        with a numeric covariate is tested on its own coefficients. ``ddf``: the denominator df
        of the F tests, ``"residual"`` (``n - p``, SPSS GENLINMIXED, the default) or
        ``"satterthwaite"`` (LMM only, :meth:`satterthwaite_df`).
        """
        out = {}
        d = self.design
        for term, cols in d.term_columns.items():
            tf = d.term_factors[term]
            if tf and all(f in d.factor_levels for f in tf):
                L = self._contrast(tf)
            else:
                L = np.zeros((len(cols), len(self.names)))
                for r, c in enumerate(cols):
                    L[r, c] = 1.0
            out[term] = self._wald(L, ddf)
        return out

    def _require_factor(self, name: str) -> None:
        require_in("factor", name, list(self.design.factor_levels))

    def simple_effects(self, factor: str, by: str, ddf: str = "residual") -> dict[Any, dict[str, float]]:
        """Test of ``factor`` at each level of ``by`` (other factors averaged); ``ddf`` as in
        :meth:`tests`.

        Returns ``by_level -> {statistic, df1, df2, p, kind}``.
        """
        self._require_factor(factor)
        self._require_factor(by)
        if factor == by:
            raise InputError(f"simple_effects needs two different factors, got factor=by={factor!r}")
        return {lvl: self._wald(self._contrast([factor], {by: lvl}), ddf) for lvl in self.design.factor_levels[by]}

    def _mean_rows(self, factor: str, at: Mapping[str, Any]) -> np.ndarray:
        names, shape, G = self._grid()
        K = np.ones((1, 1))
        for n, k in zip(names, shape):
            if n == factor:
                M = np.eye(k)
            elif n in at:
                M = np.zeros((1, k))
                M[0, self.design.factor_levels[n].index(at[n])] = 1.0
            else:
                M = np.full((1, k), 1.0 / k)
            K = np.kron(K, M)
        return K @ G

    def marginal_means(self, factor: str, by: str | None = None) -> list[dict[str, Any]]:
        """Estimated marginal means of ``factor`` (optionally within each level of ``by``).

        Returns rows ``{factor, [by], estimate, se, response}``: ``estimate`` and ``se`` on the
        link scale, ``response`` the inverse link of the estimate (a probability for the GLMM, a
        rate for Poisson, the mean itself otherwise).
        """
        self._require_factor(factor)
        by_levels = [None] if by is None else list(self.design.factor_levels[by])
        if by is not None:
            self._require_factor(by)
        inv = _INVERSE_LINK[self.kind]
        rows = []
        for b in by_levels:
            R = self._mean_rows(factor, {} if b is None else {by: b})
            est = R @ self.params
            var = np.einsum("ij,jk,ik->i", R, self.cov, R)
            se = np.sqrt(np.where(var > 0, var, np.nan))
            for lvl, e, s in zip(self.design.factor_levels[factor], est, se):
                row = {factor: lvl, "estimate": float(e), "se": float(s), "response": float(inv(e))}
                if b is not None:
                    row[by] = b
                rows.append(row)
        return rows

    def pairwise(self, factor: str, by: str | None = None) -> list[dict[str, Any]]:
        """All pairwise differences of the marginal means of ``factor``.

        Within each level of ``by`` (one family per level, as SPSS adjusts per simple effect)
        or over all data. Differences are on the link scale (log odds ratio for the GLMM).

        Returns
        -------
        list of dict
            ``{level_a, level_b, [by], estimate, se, statistic, df, p, p_holm, p_bonferroni}``;
            ``statistic`` is t with ``df = df_resid`` or z when ``df`` is None.
        """
        self._require_factor(factor)
        if by is not None:
            self._require_factor(by)
            if by == factor:
                raise InputError(f"pairwise needs by different from factor, got {by!r} twice")
        levels = self.design.factor_levels[factor]
        out = []
        for b in ([None] if by is None else self.design.factor_levels[by]):
            R = self._mean_rows(factor, {} if b is None else {by: b})
            family = []
            for i, j in itertools.combinations(range(len(levels)), 2):
                c = R[i] - R[j]
                est = float(c @ self.params)
                var = float(c @ self.cov @ c)
                # a diverged (separated) cell leaves a flat, numerically indefinite direction
                se = math.sqrt(var) if var > 0 else math.nan
                stat = est / se if se > 0 else math.nan
                if self.df_resid is None:
                    p = float(2 * sps.norm.sf(abs(stat)))
                else:
                    p = float(2 * sps.t.sf(abs(stat), self.df_resid))
                row = {"level_a": levels[i], "level_b": levels[j], "estimate": est, "se": se,
                       "statistic": stat, "df": self.df_resid, "p": p}
                if b is not None:
                    row["by"] = {by: b}
                family.append(row)
            ps = [r["p"] if math.isfinite(r["p"]) else 1.0 for r in family]
            for r, ph, pb in zip(family, holm(ps), bonferroni(ps)):
                r["p_holm"], r["p_bonferroni"] = float(ph), float(pb)
            out.extend(family)
        return out

    # -- export ------------------------------------------------------------------------------
    def to_dict(self, *, posthoc: bool = False) -> dict[str, Any]:
        """The JSON structure of ``sharedsteer analyze <kind> --json``.

        With ``posthoc``: marginal means, pairwise comparisons of every factor and, for each
        pair of factors, simple main effects and pairwise comparisons within the other factor.
        """
        out: dict[str, Any] = {
            "model": self.kind,
            "formula": self.formula,
            "coefficients": self.coefficients(),
            "random_effects": dict(self.random_effects),
            "tests": self.tests(),
            "loglik": self.loglik,
            "n_obs": self.n_obs,
            "n_groups": self.n_groups,
            "df_resid": self.df_resid,
            "scale": self.scale,
            "converged": self.converged,
            "warnings": list(self.warnings),
            "factor_levels": {k: list(v) for k, v in self.design.factor_levels.items()},
        }
        out.update(self.extra)
        if posthoc:
            facs = list(self.design.factor_levels)
            ph: dict[str, Any] = {"marginal_means": {}, "pairwise": {}, "simple_effects": {}}
            for f in facs:
                ph["marginal_means"][f] = self.marginal_means(f)
                ph["pairwise"][f] = self.pairwise(f)
                for g in facs:
                    if g != f:
                        key = f"{f} | {g}"
                        ph["simple_effects"][key] = {str(k): v for k, v in self.simple_effects(f, g).items()}
                        ph["pairwise"][key] = self.pairwise(f, by=g)
            out["posthoc"] = ph
        return out


_INVERSE_LINK: dict[str, Callable[[float], float]] = {
    "glmm_binomial": lambda e: float(special.expit(e)),
    "poisson": lambda e: float(np.exp(e)),
    "lmm": lambda e: float(e),
    "anova": lambda e: float(e),
}


def _separation_warnings(design: _Design, y: np.ndarray, trials: np.ndarray | None, kind: str) -> list[str]:
    """Cells (factor-level combinations) whose responses are all 0 (or all successes)."""

    if not design.factor_levels:
        return []
    names = list(design.factor_levels)
    # cells in the order of a groupby over the factors (level order, observed cells only)
    codes = np.column_stack([design.frame[n].cat.codes.to_numpy() for n in names])
    cells, inverse = np.unique(codes, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    events = np.bincount(inverse, y, minlength=len(cells))
    trials_per_cell = np.bincount(inverse, np.ones_like(y) if trials is None else trials, minlength=len(cells))
    out = []
    for c, key in enumerate(cells):
        label = ", ".join(f"{n}={design.factor_levels[n][k]}" for n, k in zip(names, key))
        if events[c] == 0:
            out.append(f"no events in cell ({label}): its estimate diverges (separation); "
                       "its Wald tests are unreliable")
        elif kind == "binomial" and events[c] == trials_per_cell[c]:
            out.append(f"only events in cell ({label}): its estimate diverges (separation); "
                       "its Wald tests are unreliable")
    return out


# --------------------------------------------------------------------------------------------
# GLMM: random-intercept logistic regression by Laplace / adaptive Gauss-Hermite quadrature


def _group_index(values) -> tuple[np.ndarray, list[Any]]:
    import pandas as pd

    codes, uniques = pd.factorize(pd.Series(values), sort=True)
    return codes.astype(np.int64), list(uniques)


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
    """
    design, y, n, gidx, G = _glmm_inputs(data, formula, group, trials, levels, factors)
    _check_quadrature(n_quadrature)
    beta = np.asarray(params, dtype=float)
    if beta.shape != (design.X.shape[1],):
        raise InputError(f"params must have {design.X.shape[1]} values ({', '.join(design.names)}), got {beta.size}")
    if not sigma >= 0:
        raise InputError(f"sigma must be >= 0 (logit scale), got {sigma}")
    return _GlmmObjective(design.X, y, n, gidx, G, n_quadrature).loglik(beta, float(sigma))


def _numeric_column(frame, column: str, role: str) -> np.ndarray:
    """``frame[column]`` as finite floats, or an InputError naming the first bad row."""
    import pandas as pd

    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    if np.any(~np.isfinite(values)):
        row = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(f"{role} column {column!r} must be numeric; data row {row + 1} has "
                         f"{frame[column].iloc[row]!r}")
    return values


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
    import ctypes
    import glob
    import os

    import scipy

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


def _hessian(f, x, h):
    """Central-difference Hessian of a scalar function (f evaluated 2 p^2 + 1 times at most)."""
    p = x.size
    H = np.empty((p, p))
    f0 = f(x)
    for i in range(p):
        ei = np.zeros(p)
        ei[i] = h[i]
        H[i, i] = (f(x + ei) - 2 * f0 + f(x - ei)) / h[i] ** 2
        for j in range(i):
            ej = np.zeros(p)
            ej[j] = h[j]
            H[i, j] = H[j, i] = (f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej) + f(x - ei - ej)) / (4 * h[i] * h[j])
    return H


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
    for _ in range(8):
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
               "n_quadrature": int(n_quadrature), "random_effects_sd": {group: sigma}},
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


# --------------------------------------------------------------------------------------------
# LMM, Poisson, ANOVA on statsmodels


def fit_lmm(data, formula: str, group: str, *, reml: bool = True,
            levels: Mapping[str, Sequence[Any]] | None = None,
            factors: Sequence[str] | None = None) -> ModelFit:
    """Linear mixed model with a random intercept per ``group`` (REML or ML).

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

    Returns
    -------
    ModelFit
        ``random_effects = {group: variance}``, ``scale`` the residual variance, ``loglik`` the
        maximised (RE)ML log-likelihood (statsmodels' ``llf``; lme4's ``logLik``).
    """
    if not isinstance(group, str) or not group:
        raise InputError(f"group must name the participant column, got {group!r}")
    design = _build_design(data, formula, levels=levels, factors=factors, extra=[group])
    gidx, groups = _group_index(design.frame[group])
    if len(groups) < 2:
        raise InputError(f"group {group!r} has {len(groups)} level; a random intercept needs at least 2")
    p = design.X.shape[1]
    if len(design.y) <= p:
        raise InputError(f"the LMM needs more observations ({len(design.y)}) than coefficients ({p})")
    fit = _fit_random_intercept(design.X, design.y, gidx, len(groups), reml)
    notes = []
    if fit["var_b"] == 0.0:
        notes.append("The MLE may be on the boundary of the parameter space: random-intercept variance 0")
    return ModelFit(
        kind="lmm", formula=formula, names=design.names, params=fit["beta"], cov=fit["cov"],
        df_resid=float(len(design.y) - p), loglik=fit["loglik"], random_effects={group: fit["var_b"]},
        n_obs=int(len(design.y)), n_groups=len(groups), scale=fit["scale"], converged=True, warnings=tuple(notes),
        design=design, extra={"method": "reml" if reml else "ml", "_lmm": fit["profile"]},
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


def fit_poisson(data, formula: str, *, exposure: str | None = None,
                levels: Mapping[str, Sequence[Any]] | None = None,
                factors: Sequence[str] | None = None) -> ModelFit:
    """Poisson regression of counts (statsmodels ``GLM``, log link), as spec 3.2.8.

    Parameters
    ----------
    data, formula, levels, factors
        As in :func:`fit_glmm_binomial`; the response is a non-negative integer count
        (obstacle hits per participant).
    exposure : str, optional
        Column with the number of opportunities (obstacles encountered); enters as the offset
        ``log(exposure)`` so that ``exp(estimate)`` is a rate per obstacle.

    Returns
    -------
    ModelFit
        Term tests are Wald chi-square (``df2`` None).

    Notes
    -----
    A level with zero counts drives its coefficient to minus infinity (the spec's Decoupled with
    Feedback scheme had no hits in the intended case); the fit then carries a warning and the
    Wald tests involving that level are unreliable.
    """
    import statsmodels.api as sm

    extra = [exposure] if exposure else []
    design = _build_design(data, formula, levels=levels, factors=factors, extra=extra)
    y = design.y
    if np.any(y < 0) or np.any(y != np.round(y)):
        i = int(np.flatnonzero((y < 0) | (y != np.round(y)))[0])
        raise InputError(f"response {design.response!r} must be a non-negative integer count; data row {i + 1} has {y[i]!r}")
    offset = None
    if exposure:
        e = _numeric_column(design.frame, exposure, "exposure")
        if np.any(e <= 0):
            raise InputError(f"exposure column {exposure!r} must be > 0 (obstacles encountered)")
        offset = np.log(e)
    notes = _separation_warnings(design, y, None, "poisson")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sm.GLM(y, design.X, family=sm.families.Poisson(), offset=offset).fit()
    for w in caught:
        msg = str(w.message).splitlines()[0]
        if msg not in notes:
            notes.append(msg)
    return ModelFit(
        kind="poisson", formula=formula, names=design.names, params=np.asarray(res.params, dtype=float),
        cov=np.asarray(res.cov_params()), df_resid=None, loglik=float(res.llf), random_effects={},
        n_obs=int(len(y)), n_groups=0, scale=1.0, converged=bool(res.converged), warnings=tuple(notes),
        design=design, extra={"deviance": float(res.deviance), "exposure": exposure},
    )


def anova_type3(data, formula: str, *, levels: Mapping[str, Sequence[Any]] | None = None,
                factors: Sequence[str] | None = None) -> ModelFit:
    """Univariate ANOVA with Type III sums of squares (ordinary least squares).

    The Type III hypothesis of each term is tested as contrasts among the cell means, which
    gives the same F as ``statsmodels.stats.anova.anova_lm(typ=3)`` on a sum-to-zero-coded
    model (REFERENCES.md section 5) while keeping the treatment-coded coefficients.

    Returns
    -------
    ModelFit
        ``tests`` gives F, df1, df2 = residual df, p; ``extra["anova_table"]`` adds each term's
        sum of squares and the residual sum of squares.
    """
    design = _build_design(data, formula, levels=levels, factors=factors)
    X, y = design.X, design.y
    n, p = X.shape
    if n <= p:
        raise InputError(f"ANOVA needs more observations ({n}) than cell means/coefficients ({p})")
    XtX_inv = np.linalg.inv(X.T @ X)
    beta = XtX_inv @ X.T @ y
    resid = y - X @ beta
    sse = float(resid @ resid)
    mse = sse / (n - p)
    fit = ModelFit(
        kind="anova", formula=formula, names=design.names, params=beta, cov=mse * XtX_inv,
        df_resid=float(n - p), loglik=float(-0.5 * n * (math.log(2 * math.pi * sse / n) + 1)),
        random_effects={}, n_obs=n, n_groups=0, scale=mse, converged=True, warnings=(), design=design,
    )
    table = {t: {"sum_sq": v["statistic"] * v["df1"] * mse, "df": v["df1"], "F": v["statistic"], "p": v["p"]}
             for t, v in fit.tests().items()}
    table["Residual"] = {"sum_sq": sse, "df": n - p, "F": None, "p": None}
    return dataclasses.replace(fit, extra={"anova_table": table})
