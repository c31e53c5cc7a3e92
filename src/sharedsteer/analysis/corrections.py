"""Multiple-comparison corrections of the spec's post-hoc tests (spec 2.2.6, 3.2.8).

* :func:`holm` - Holm's step-down adjustment, the "sequential Bonferroni" of SPSS that Chapter 2
  uses for its pairwise comparisons.
* :func:`bonferroni` - plain Bonferroni, used by Chapter 3.

Both return adjusted p values (reject at alpha when the adjusted value is below alpha) and equal
statsmodels' ``multipletests`` (tested); they are written here because ``multipletests`` runs a
full garbage collection on every call.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from sharedsteer.errors import InputError

__all__ = ["holm", "bonferroni"]


def bonferroni(pvalues: Sequence[float]) -> np.ndarray:
    """Bonferroni-adjusted p-values: ``min(1, m p)`` for ``m`` tests.

    Parameters
    ----------
    pvalues : sequence of float, shape (m,)
        Unadjusted p-values in [0, 1].

    Returns
    -------
    numpy.ndarray, shape (m,)
        Adjusted p-values in the order of the input, capped at 1.

    Raises
    ------
    InputError
        For a p-value outside [0, 1] or not a number (raised by the shared check).

    Examples
    --------
    >>> bonferroni([0.01, 0.04, 0.03]).tolist()
    [0.03, 0.12, 0.09]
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

    Raises
    ------
    InputError
        For a p-value outside [0, 1] or not a number (raised by the shared check).

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03]).round(6).tolist()   # 3 x 0.01; 2 x 0.03; max(1 x 0.04, 0.06)
    [0.03, 0.06, 0.06]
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

