"""Models without random effects (spec 3.2.8): Poisson regression of hit counts and the
univariate ANOVA (Type III) of the survey ratings.

* :func:`fit_poisson` - Poisson regression of counts (statsmodels ``GLM``, log link), optional
  exposure.
* :func:`anova_type3` - univariate ANOVA with Type III sums of squares (ordinary least squares).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, Mapping, Sequence

import numpy as np

from sharedsteer.analysis.modelfit import ModelFit, _build_design, _numeric_column, _separation_warnings
from sharedsteer.errors import InputError

__all__ = ["fit_poisson", "anova_type3"]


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

    Raises
    ------
    InputError
        For a response that is not a non-negative integer count, a non-positive exposure, or a
        bad formula, factor or column (:func:`fit_glmm_binomial`).

    Examples
    --------
    >>> import pandas as pd
    >>> d = pd.DataFrame({"scheme": ["A", "B"] * 6, "hits": [0, 2, 1, 3, 0, 2, 1, 4, 0, 3, 1, 2]})
    >>> fit = fit_poisson(d, "hits ~ scheme")
    >>> round(fit.coefficients()["scheme[T.B]"]["estimate"], 4)   # log(16 / 3): the rate ratio's log
    1.674
    >>> fit.tests()["scheme"]["kind"], fit.tests()["scheme"]["df2"]
    ('chi2', None)

    Notes
    -----
    A level with zero counts drives its coefficient to minus infinity (the spec's Decoupled with
    Feedback scheme had no hits in the intended case); the fit then carries a warning and the
    Wald tests involving that level are unreliable.
    """
    # lazy: statsmodels costs 2.8 s at import (python -X importtime); only these fits need it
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
    separated = bool(notes)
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
        design=design, extra={"deviance": float(res.deviance), "exposure": exposure,
                              "_separated": separated, "_reduced_loglik": _ReducedPoisson(y, offset)},
    )


@dataclasses.dataclass(frozen=True)
class _ReducedPoisson:
    """The maximised Poisson log-likelihood of the same counts under another design ``X0``
    (the reduced model of :meth:`ModelFit.likelihood_ratio`)."""

    y: np.ndarray
    offset: np.ndarray | None

    def __call__(self, X0: np.ndarray) -> float:
        # lazy: statsmodels costs 2.8 s at import (python -X importtime); only these fits need it
        import statsmodels.api as sm

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a separated reduced fit warns as the full one did
            res = sm.GLM(self.y, X0, family=sm.families.Poisson(), offset=self.offset).fit()
        return float(res.llf)


def anova_type3(data, formula: str, *, levels: Mapping[str, Sequence[Any]] | None = None,
                factors: Sequence[str] | None = None) -> ModelFit:
    """Univariate ANOVA with Type III sums of squares (ordinary least squares).

    The Type III hypothesis of each term is tested as contrasts among the cell means, which
    gives the same F as ``statsmodels.stats.anova.anova_lm(typ=3)`` on a sum-to-zero-coded
    model (REFERENCES.md section 5) while keeping the treatment-coded coefficients.

    Parameters
    ----------
    data, formula, levels, factors
        As in :func:`fit_glmm_binomial`; the response is continuous (a survey rating).

    Returns
    -------
    ModelFit
        ``tests`` gives F, df1, df2 = residual df, p; ``extra["anova_table"]`` adds each term's
        sum of squares and the residual sum of squares.

    Raises
    ------
    InputError
        For no more observations than cell means, or a bad formula, factor or column.

    Examples
    --------
    >>> import pandas as pd
    >>> d = pd.DataFrame({"scheme": ["A", "B", "C"] * 4,
    ...                   "y": [1.0, 2.1, 2.9, 1.2, 1.9, 3.1, 0.9, 2.0, 3.0, 1.1, 2.2, 2.8]})
    >>> fit = anova_type3(d, "y ~ scheme")
    >>> t = fit.tests()["scheme"]
    >>> round(t["statistic"], 1), t["df1"], t["df2"]
    (216.8, 2, 9.0)
    >>> round(fit.extra["anova_table"]["Residual"]["sum_sq"], 3)   # the within-cell squares
    0.15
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
