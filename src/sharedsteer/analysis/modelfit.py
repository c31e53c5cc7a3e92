"""The fitted model and its follow-up tests, shared by every fit of the statistics (spec 2.2.6, 3.2.8).

:class:`ModelFit` carries the estimates and their covariance and answers the follow-up questions
of the spec: Wald tests of main effects and interactions (:meth:`ModelFit.tests`), simple main
effects (:meth:`ModelFit.simple_effects`), estimated marginal means
(:meth:`ModelFit.marginal_means`) and pairwise comparisons with sequential Bonferroni (Holm) and
plain Bonferroni adjustment (:meth:`ModelFit.pairwise`). The fits that produce it live in
:mod:`sharedsteer.analysis.glmm`, :mod:`sharedsteer.analysis.lmm` and
:mod:`sharedsteer.analysis.regression`; :mod:`sharedsteer.analysis.stats` gathers them.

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
import contextvars
import dataclasses
import functools
import itertools
import math
import re
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np
from scipy import special
from scipy import stats as sps

from sharedsteer.analysis.corrections import bonferroni, holm
from sharedsteer.errors import InputError, require_columns, require_in

__all__ = ["ModelFit", "likelihood_ratio_when_separated", "likelihood_ratio_offered", "run_random_effect"]

_SEPARATED_TEST: contextvars.ContextVar[str] = contextvars.ContextVar("separated_test", default="wald")
_RUNS: contextvars.ContextVar[Any] = contextvars.ContextVar("run_effect_runs", default=None)


@contextlib.contextmanager
def likelihood_ratio_when_separated(enabled: bool = True) -> Iterator[None]:
    """Within the block, the tests of a separated GLMM or Poisson fit are likelihood-ratio tests.

    A separated fit (a cell of the design without events, or with only events: the warning
    "separation" of the fit) has a diverging estimate whose Wald test cannot reject, however
    large the effect. Inside this block :meth:`ModelFit.tests`, :meth:`ModelFit.simple_effects`
    and :meth:`ModelFit.pairwise` of such a fit, called without ``method``, give the
    likelihood-ratio test (:meth:`ModelFit.likelihood_ratio`) instead; other fits, and every fit
    outside the block, keep the Wald tests of the spec. A scoped setting (like
    ``numpy.errstate``) because the fits are called from the study analysis, which takes no
    statistics options: the power analysis sets it around the analysis of a replicated study.

    Parameters
    ----------
    enabled : bool, default True
        False keeps the Wald tests inside the block too (a caller's switch), and tells callers
        that offer likelihood-ratio tests beside the Wald ones (the study report) not to: the
        caller has chosen to count a separated fit as failed, so the refits would be wasted
        (:func:`likelihood_ratio_offered`).

    Yields
    ------
    None
        Inside the block, the default test of a separated fit is the likelihood-ratio test.

    Examples
    --------
    >>> with likelihood_ratio_when_separated():
    ...     _SEPARATED_TEST.get()
    'lr'
    >>> _SEPARATED_TEST.get()
    'wald'
    """
    token = _SEPARATED_TEST.set("lr" if enabled else "wald only")
    try:
        yield
    finally:
        _SEPARATED_TEST.reset(token)


def likelihood_ratio_offered() -> bool:
    """Whether a separated fit's likelihood-ratio tests should be given beside its Wald tests.

    True except inside ``likelihood_ratio_when_separated(False)``, where the caller counts a
    separated fit as failed (``study power --separated fail``) and would discard them.

    Returns
    -------
    bool

    Examples
    --------
    >>> likelihood_ratio_offered()
    True
    >>> with likelihood_ratio_when_separated(False):
    ...     likelihood_ratio_offered()
    False
    """
    return _SEPARATED_TEST.get() != "wald only"


@contextlib.contextmanager
def run_random_effect(runs) -> Iterator[None]:
    """Within the block, the mixed models add a random intercept per run (nested in the group).

    Every call of :func:`sharedsteer.analysis.lmm.fit_lmm` and
    :func:`sharedsteer.analysis.glmm.fit_glmm_binomial` inside the block fits the model with a
    random intercept per run within the participant as well (their ``nested`` argument, the run
    of each row taken from ``runs``): ``lme4``'s ``(1 | group) + (1 | group:run)``. ``runs`` is
    a pandas Series giving the run of every row of the data frames the models will be fitted
    to, aligned on their index (the study's obstacle table, whose row selections keep its
    index); a call with ``nested`` given, or outside the block, is unchanged. Why a scoped
    setting: the study analysis selects the rows and columns of each model and calls the fits
    itself, so the run column does not reach them; the power analysis sets this around the
    analysis of a replicated study (``study power --run-effect``). ``lmm_run_effect`` is the
    same function under the name it had while only the LMM had a run effect.

    Parameters
    ----------
    runs : pandas.Series
        The run id of every row of the data frames to be fitted, aligned on their index.

    Yields
    ------
    None
        Inside the block, the LMM and GLMM fits add the run's random intercept.

    Raises
    ------
    InputError
        If ``runs`` is not a pandas Series.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sharedsteer.analysis.lmm import fit_lmm
    >>> rng = np.random.default_rng(0)
    >>> g, x = np.repeat(np.arange(8), 6), np.tile([0.0, 1.0], 24)
    >>> d = pd.DataFrame({"y": 1.0 + 0.5 * x + rng.normal(0, 0.3, 8)[g] + rng.normal(0, 0.1, 48), "x": x, "g": g})
    >>> with run_random_effect(pd.Series(np.repeat(np.arange(24), 2))):   # two rows per run
    ...     fit = fit_lmm(d, "y ~ x", "g")
    >>> sorted(fit.random_effects)
    ['g', 'run within g']
    >>> sorted(fit_lmm(d, "y ~ x", "g").random_effects)   # outside the block: unchanged
    ['g']
    """
    # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
    import pandas as pd

    if not isinstance(runs, pd.Series):
        raise InputError(f"runs must be a pandas Series of run ids aligned on the data's index, got {type(runs).__name__}")
    token = _RUNS.set(runs)
    try:
        yield
    finally:
        _RUNS.reset(token)


def _nested_runs(design, nested, caller: str):
    """The run of each row of ``design`` for a nested random intercept, and its name.

    ``(None, None)`` without ``nested`` and outside :func:`run_random_effect`; ``nested`` names a
    column of the design's frame; inside the block the runs come from it (named ``"run"``).
    """
    if nested is not None:
        return design.frame[nested], nested
    runs = _RUNS.get()
    if runs is None:
        return None, None
    run_of = runs.reindex(design.frame.index)
    if run_of.isna().any():
        raise InputError(f"{caller} in run_random_effect: the runs Series lacks {int(run_of.isna().sum())} rows of "
                         "the data (give the run of every row, aligned on the data's index)")
    return run_of, "run"


def _check_nested_name(nested) -> None:
    if nested is not None and (not isinstance(nested, str) or not nested):
        raise InputError(f"nested must name the run column, got {nested!r}")


def _run_index(gidx: np.ndarray, run_of) -> tuple[np.ndarray, np.ndarray]:
    """``(ridx, run_group)``: the index 0..R-1 of each row's run within its group (runs of
    different groups are different even under the same id) and the group of each run."""
    # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
    import pandas as pd

    keys = pd.Series(list(zip(gidx.tolist(), pd.Series(run_of).astype(str).tolist())))
    ridx, uniq = pd.factorize(keys, sort=True)
    return ridx.astype(np.int64), np.array([k[0] for k in uniq], dtype=np.int64)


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
    # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
    import pandas as pd
    # lazy: patsy costs 0.8 s at import; only formula designs need it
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
    design : object
        The model's design (response, design matrix, factor levels, the data frame used), from
        which the follow-up tests build their contrasts.
    extra : dict
        Model-specific results (``anova_table``, ``deviance``, ``method``, ...); keys starting
        with ``_`` are internal (the likelihood profile of the LMM, the refit of the LR test)
        and are left out of :meth:`to_dict`.

    Examples
    --------
    >>> import pandas as pd
    >>> from sharedsteer.analysis.regression import anova_type3
    >>> d = pd.DataFrame({"scheme": ["A", "B", "C"] * 4,
    ...                   "y": [1.0, 2.1, 2.9, 1.2, 1.9, 3.1, 0.9, 2.0, 3.0, 1.1, 2.2, 2.8]})
    >>> fit = anova_type3(d, "y ~ scheme")
    >>> fit.names
    ('Intercept', 'scheme[T.B]', 'scheme[T.C]')
    >>> round(fit.coefficients()["scheme[T.B]"]["estimate"], 6)   # B's mean minus A's: 2.05 - 1.05
    1.0
    >>> [round(m["estimate"], 2) for m in fit.marginal_means("scheme")]
    [1.05, 2.05, 2.95]
    >>> first = fit.pairwise("scheme")[0]
    >>> (first["level_a"], first["level_b"]), round(first["estimate"], 6), first["df"]
    (('A', 'B'), -1.0, 9.0)
    >>> sorted(fit.to_dict())[:3]
    ['anova_table', 'coefficients', 'converged']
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
        """The coefficient table.

        Returns
        -------
        dict
            ``name -> {estimate, se, z, p}`` (``z`` is t and ``p`` df-based for the ANOVA,
            with ``df_resid``; z and normal p otherwise, as lme4, statsmodels MixedLM and GLM do).
        """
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
        elif ddf == "kenward-roger":
            return self.kenward_roger(L)
        elif ddf != "residual":
            raise InputError(f"ddf must be 'residual', 'satterthwaite' or 'kenward-roger', got {ddf!r}")
        return {"statistic": F, "df1": df1, "df2": df2, "p": float(sps.f.sf(F, df1, df2)), "kind": "F"}

    # -- Kenward-Roger (LMM) -----------------------------------------------------------------
    @functools.cached_property
    def _kenward_roger_parts(self):
        """``(Phi, P, W, Phi_A)`` of Kenward & Roger (1997) for an LMM.

        ``V = sum_k theta_k G_k`` with ``G`` the participant blocks ``J``, the run blocks (with a
        run effect) and ``I``: linear in ``theta``, so the second derivatives ``R_kl`` vanish.
        ``Phi = (X'V^-1 X)^-1``; ``P_k = -X'V^-1 G_k V^-1 X``; ``Q_kl = X'V^-1 G_k V^-1 G_l V^-1 X``;
        ``W`` the inverse of the expected REML information
        ``I_kl = (tr(V^-1 G_k V^-1 G_l) - 2 tr(Phi Q_kl) + tr(Phi P_k Phi P_l)) / 2``; the adjusted
        covariance ``Phi_A = Phi + 2 Phi [sum_kl W_kl (Q_kl - P_k Phi P_l)] Phi``. V is block
        diagonal by participant, so every sum runs over the participants' blocks.
        """
        if self.kind != "lmm" or "_blocks" not in self.extra:
            raise InputError(f"Kenward-Roger degrees of freedom are defined for the LMM, not for {self.kind!r}")
        gidx, ridx = self.extra["_blocks"]
        theta = np.asarray(self.extra["_theta"], dtype=float)
        X, p = self.design.X, self.design.X.shape[1]
        K = len(theta)
        XtVX = np.zeros((p, p))
        P = [np.zeros((p, p)) for _ in range(K)]
        Q = [[np.zeros((p, p)) for _ in range(K)] for _ in range(K)]
        trace = np.zeros((K, K))
        for g in range(int(gidx.max()) + 1):
            rows = np.flatnonzero(gidx == g)
            n = rows.size
            G = [np.ones((n, n))]
            if ridx is not None:
                r = ridx[rows]
                G.append((r[:, None] == r[None, :]).astype(float))
            G.append(np.eye(n))
            V = sum(t * Gk for t, Gk in zip(theta, G))
            Vinv = np.linalg.inv(V)
            Xg = X[rows]
            VX = Vinv @ Xg
            XtVX += Xg.T @ VX
            GV = [Gk @ Vinv for Gk in G]  # G_k V^-1
            GVX = [Gk @ VX for Gk in G]  # G_k V^-1 X
            for k in range(K):
                P[k] -= VX.T @ GVX[k]
                for m in range(K):
                    Q[k][m] += GVX[k].T @ Vinv @ GVX[m]
                    trace[k, m] += float(np.sum(GV[k] * GV[m].T))
        Phi = np.linalg.inv(XtVX)
        info = np.array([[0.5 * (trace[k, m] - 2 * np.sum(Phi * Q[k][m]) + np.sum((Phi @ P[k]) * (Phi @ P[m]).T))
                          for m in range(K)] for k in range(K)])
        W = np.linalg.pinv(info)
        U = sum(W[k, m] * (Q[k][m] - P[k] @ Phi @ P[m]) for k in range(K) for m in range(K))
        Phi_A = Phi + 2 * Phi @ U @ Phi
        return Phi, P, W, 0.5 * (Phi_A + Phi_A.T)

    def kenward_roger(self, L: np.ndarray) -> dict[str, float]:
        """Kenward-Roger F test of ``L beta = 0`` (LMM only): the Wald statistic on the adjusted
        covariance ``Phi_A``, scaled by ``lambda``, on ``(q, m)`` df (Kenward & Roger 1997).

        With ``Theta = L'(L Phi L')^-1 L`` and ``u_k = Theta Phi P_k Phi``: ``A1 = sum W_kl
        tr(u_k) tr(u_l)``, ``A2 = sum W_kl tr(u_k u_l)``, ``B = (A1 + 6 A2) / (2q)``,
        ``g = ((q+1) A1 - (q+4) A2) / ((q+2) A2)``, ``c1, c2, c3 = g, q - g, q + 2 - g`` over
        ``3q + 2(1 - g)``; ``E* = 1 / (1 - A2/q)``, ``V* = (2/q)(1 + c1 B) / ((1 - c2 B)^2 (1 - c3 B))``,
        ``rho = V* / (2 E*^2)``, ``m = 4 + (q + 2) / (q rho - 1)``, ``lambda = m / (E* (m - 2))``.
        Checked against R pbkrtest (``KRmodcomp``), which the tests compare.

        Parameters
        ----------
        L : numpy.ndarray, shape (q, p) or (p,)
            Contrast rows on the fixed effects; linearly dependent rows are dropped.

        Returns
        -------
        dict
            ``{statistic (lambda F), df1 = q, df2 = m, p, kind: "F", scale: lambda}``.
        """
        Phi, P, W, Phi_A = self._kenward_roger_parts
        L = np.atleast_2d(np.asarray(L, dtype=float))
        u_, s_, vt = np.linalg.svd(L, full_matrices=False)
        L = vt[s_ > 1e-10 * max(1.0, s_.max(initial=0.0))]
        q = L.shape[0]
        Theta = L.T @ np.linalg.solve(L @ Phi @ L.T, L)
        u = [Theta @ Phi @ Pk @ Phi for Pk in P]
        K = len(P)
        A1 = sum(W[k, m] * np.trace(u[k]) * np.trace(u[m]) for k in range(K) for m in range(K))
        A2 = sum(W[k, m] * np.trace(u[k] @ u[m]) for k in range(K) for m in range(K))
        B = (A1 + 6 * A2) / (2 * q)
        g = ((q + 1) * A1 - (q + 4) * A2) / ((q + 2) * A2)
        den = 3 * q + 2 * (1 - g)
        c1, c2, c3 = g / den, (q - g) / den, (q + 2 - g) / den
        E_star = 1.0 / (1.0 - A2 / q)
        V_star = (2.0 / q) * (1 + c1 * B) / ((1 - c2 * B) ** 2 * (1 - c3 * B))
        rho = V_star / (2 * E_star**2)
        m = 4 + (q + 2) / (q * rho - 1)
        lam = m / (E_star * (m - 2))
        est = L @ self.params
        F = float(est @ np.linalg.solve(L @ Phi_A @ L.T, est)) / q
        return {"statistic": float(lam * F), "df1": q, "df2": float(m), "p": float(sps.f.sf(lam * F, q, m)),
                "kind": "F", "scale": float(lam)}

    # -- Satterthwaite degrees of freedom (LMM) ----------------------------------------------
    @functools.cached_property
    def _variance_parameters(self):
        """(profile, theta, asymptotic covariance of theta) of an LMM: ``theta`` its variance
        parameters, the residual variance last (``(sigma_b^2, sigma^2)`` for a random intercept;
        the fit keeps its likelihood profile in ``extra["_lmm"]``)."""
        if self.kind != "lmm":
            raise InputError(f"Satterthwaite degrees of freedom are defined for the LMM, not for {self.kind!r}")
        prof = self.extra["_lmm"]
        theta = np.asarray(self.extra["_theta"], dtype=float)
        h = 1e-4 * np.maximum(theta, 1e-8 * theta[-1])
        H = _hessian(prof.loglik_theta, theta, h)  # of the log-likelihood: its negative inverse is the covariance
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

        Parameters
        ----------
        L : numpy.ndarray, shape (q, p) or (p,)
            Contrast rows on the fixed effects.

        Returns
        -------
        float
            The denominator degrees of freedom.
        """
        if self.kind == "lmm" and min(self.random_effects.values()) <= 0.0:
            return float(self.df_resid)  # a variance component at zero: the residual df
        prof, theta, A = self._variance_parameters
        L = np.atleast_2d(np.asarray(L, dtype=float))
        h = 1e-5 * theta
        dC = [(prof.cov_beta(theta + e) - prof.cov_beta(theta - e)) / (2 * e.max()) for e in np.diag(h)]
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

    # -- likelihood-ratio tests (GLMM, Poisson) ---------------------------------------------
    def _use_lr(self, method: str | None) -> bool:
        if method is None:
            return (_SEPARATED_TEST.get() == "lr" and bool(self.extra.get("_separated"))
                    and "_reduced_loglik" in self.extra)
        if method not in ("wald", "lr"):
            raise InputError(f"method must be 'wald' or 'lr', got {method!r}")
        return method == "lr"

    @functools.cached_property
    def _lr_cache(self) -> dict:
        return {}

    def likelihood_ratio(self, L: np.ndarray) -> dict[str, float]:
        """Likelihood-ratio test of ``L beta = 0`` against the model refitted under it.

        The reduced model has the design ``X N``, ``N`` an orthonormal basis of the null space
        of ``L`` (so ``beta = N gamma`` satisfies the hypothesis), fitted by the same estimator
        (the Laplace / quadrature GLMM with its random intercept, or the Poisson GLM). The
        statistic ``2 (loglik - loglik_reduced)`` is referred to chi-square with ``rank(L)``
        df: the test of ``anova(reduced, full)`` in R (lme4, glm), which the tests check.
        Unlike the Wald test it stays valid when a cell is separated (its estimate diverges
        and its standard error with it, so a Wald test can never reject): both
        log-likelihoods stay finite, the full one at its supremum.

        Parameters
        ----------
        L : numpy.ndarray, shape (q, p) or (p,)
            Contrast rows on the fixed effects; the test has ``rank(L)`` df.

        Returns
        -------
        dict
            ``{statistic, df1, df2: None, p, kind: "lr"}``.

        Raises
        ------
        InputError
            For a fit without a likelihood to refit (LMM, ANOVA).
        """
        refit = self.extra.get("_reduced_loglik")
        if refit is None:
            raise InputError(f"likelihood-ratio tests are defined here for the GLMM and Poisson fits, not for "
                             f"{self.kind!r}; use the Wald tests (method='wald')")
        L = np.atleast_2d(np.asarray(L, dtype=float))
        u, s, vt = np.linalg.svd(L, full_matrices=True)
        rank = int(np.sum(s > 1e-10 * max(1.0, s.max(initial=0.0))))
        key = np.round(vt[:rank].T @ vt[:rank], 10).tobytes()  # projector on the row space of L
        if key not in self._lr_cache:
            N = vt[rank:].T  # orthonormal basis of the null space of L
            ll0 = float(refit(self.design.X @ N))
            stat = max(0.0, 2.0 * (self.loglik - ll0))
            self._lr_cache[key] = {"statistic": stat, "df1": rank, "df2": None,
                                   "p": float(sps.chi2.sf(stat, rank)), "kind": "lr"}
        return dict(self._lr_cache[key])

    def _grid(self):
        """Cell-mean design rows over all factor-level combinations (covariates at their mean)."""
        return self._cell_grid

    @functools.cached_property
    def _cell_grid(self):
        # built once per fit: every test, simple effect and comparison reads it
        # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
        import pandas as pd
        # lazy: patsy costs 0.8 s at import; only formula designs need it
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

    def tests(self, ddf: str = "residual", method: str | None = None) -> dict[str, dict[str, float]]:
        """Tests of every model term: ``term -> {statistic, df1, df2, p, kind}``.

        Terms made only of factors are tested as Type III contrasts among cell means; a term
        with a numeric covariate is tested on its own coefficients. ``ddf``: the denominator df
        of the F tests, ``"residual"`` (``n - p``, SPSS GENLINMIXED, the default),
        ``"satterthwaite"`` (LMM only, :meth:`satterthwaite_df`) or ``"kenward-roger"`` (LMM
        only, :meth:`kenward_roger`: adjusted covariance, scaled F). ``method``: ``"wald"`` or
        ``"lr"`` (:meth:`likelihood_ratio`, GLMM and Poisson); by default Wald, except for a
        separated fit inside :func:`likelihood_ratio_when_separated`.

        Parameters
        ----------
        ddf : str, default "residual"
            ``"residual"``, ``"satterthwaite"`` or ``"kenward-roger"``.
        method : str, optional
            ``"wald"`` or ``"lr"``; None chooses as described above.

        Returns
        -------
        dict
            ``term -> {statistic, df1, df2, p, kind}`` (``kind`` ``F``, ``chi2`` or ``lr``).
        """
        lr = self._use_lr(method)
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
            out[term] = self.likelihood_ratio(L) if lr else self._wald(L, ddf)
        return out

    def _require_factor(self, name: str) -> None:
        require_in("factor", name, list(self.design.factor_levels))

    def simple_effects(self, factor: str, by: str, ddf: str = "residual",
                       method: str | None = None) -> dict[Any, dict[str, float]]:
        """Test of ``factor`` at each level of ``by`` (other factors averaged).

        Parameters
        ----------
        factor : str
            The factor tested.
        by : str
            Another factor, at each of whose levels ``factor`` is tested.
        ddf, method : str
            As in :meth:`tests`.

        Returns
        -------
        dict
            ``by_level -> {statistic, df1, df2, p, kind}``.

        Raises
        ------
        InputError
            For a name that is not a factor of the model, or ``factor == by``.
        """
        self._require_factor(factor)
        self._require_factor(by)
        if factor == by:
            raise InputError(f"simple_effects needs two different factors, got factor=by={factor!r}")
        test = self.likelihood_ratio if self._use_lr(method) else (lambda L: self._wald(L, ddf))
        return {lvl: test(self._contrast([factor], {by: lvl})) for lvl in self.design.factor_levels[by]}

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

        Parameters
        ----------
        factor : str
            A factor of the model.
        by : str, optional
            Another factor; the means are given within each of its levels.

        Returns
        -------
        list of dict
            Rows ``{factor, [by], estimate, se, response}``: ``estimate`` and ``se`` on the link
            scale, ``response`` the inverse link of the estimate (a probability for the GLMM, a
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

    def pairwise(self, factor: str, by: str | None = None, ddf: str = "residual",
                 method: str | None = None) -> list[dict[str, Any]]:
        """All pairwise differences of the marginal means of ``factor``.

        Within each level of ``by`` (one family per level, as SPSS adjusts per simple effect)
        or over all data. Differences are on the link scale (log odds ratio for the GLMM).

        Parameters
        ----------
        factor, by : str
        ddf : str
            ``"residual"`` (``df = df_resid``, the default) or ``"satterthwaite"`` (LMM only:
            each difference's own Satterthwaite df, :meth:`satterthwaite_df`; the emmeans and
            lmerTest df of the same contrast).
        method : str, optional
            ``"wald"`` or ``"lr"`` as in :meth:`tests`: with ``"lr"`` the ``p`` of each
            difference is its likelihood-ratio test (one df), and the corrections adjust those;
            ``estimate``, ``se``, ``statistic`` and ``df`` stay the Wald ones (the interval).

        Returns
        -------
        list of dict
            ``{level_a, level_b, [by], estimate, se, statistic, df, p, p_holm, p_bonferroni}``;
            ``statistic`` is t with ``df`` (``df_resid``, or the Satterthwaite df) or z when
            ``df`` is None; ``test`` is ``"lr"`` for likelihood-ratio p values.

        Raises
        ------
        InputError
            For an unknown ``ddf``, a name that is not a factor of the model, or ``by == factor``.
        """
        if ddf not in ("residual", "satterthwaite"):
            raise InputError(f"ddf must be 'residual' or 'satterthwaite', got {ddf!r}")
        lr = self._use_lr(method)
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
                df = self.df_resid if ddf == "residual" else self.satterthwaite_df(c[None, :])
                if df is None:
                    p = float(2 * sps.norm.sf(abs(stat)))
                else:
                    p = float(2 * sps.t.sf(abs(stat), df))
                row = {"level_a": levels[i], "level_b": levels[j], "estimate": est, "se": se,
                       "statistic": stat, "df": df, "p": p}
                if lr:
                    row.update(p=self.likelihood_ratio(c[None, :])["p"], test="lr")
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
        """The JSON structure of ``sharedsteer analysis <kind> --json``.

        Parameters
        ----------
        posthoc : bool, default False
            Add marginal means, pairwise comparisons of every factor and, for each pair of
            factors, simple main effects and pairwise comparisons within the other factor.

        Returns
        -------
        dict
            ``model``, ``formula``, ``coefficients``, ``random_effects``, ``tests``, ``loglik``,
            ``n_obs``, ``n_groups``, ``df_resid``, ``scale``, ``converged``, ``warnings``,
            ``factor_levels``, the public ``extra`` entries and, with ``posthoc``, ``posthoc``.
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
        out.update({k: v for k, v in self.extra.items() if not k.startswith("_")})  # "_": internal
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



def _group_index(values) -> tuple[np.ndarray, list[Any]]:
    # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
    import pandas as pd

    codes, uniques = pd.factorize(pd.Series(values), sort=True)
    return codes.astype(np.int64), list(uniques)



def _numeric_column(frame, column: str, role: str) -> np.ndarray:
    """``frame[column]`` as finite floats, or an InputError naming the first bad row."""
    # lazy: pandas costs 0.7 s at import (python -X importtime); only the frame helpers need it
    import pandas as pd

    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    if np.any(~np.isfinite(values)):
        row = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(f"{role} column {column!r} must be numeric; data row {row + 1} has "
                         f"{frame[column].iloc[row]!r}")
    return values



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

