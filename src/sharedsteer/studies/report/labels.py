"""What the study report prints: the spec's names of the conditions and its number formats."""

from __future__ import annotations

import math

from sharedsteer.schemes.ids import LABELS

__all__ = ["FAULT_LABELS", "BEHAVIOR_LABELS", "scheme_label", "level_label", "format_p", "format_number",
           "format_effect", "format_statistic"]

FAULT_LABELS = {"none": "No Fault", "human": "Human Fault", "automation": "Automation Fault"}
BEHAVIOR_LABELS = {"intended": "Intended", "idle": "Idle", "adversarial": "Adversarial", "manual": "Manual"}
_SHORT = {"manual": "Manual", "automatic": "Automatic"}  # the row names of Tables 2.3-2.5


def scheme_label(scheme: str) -> str:
    """The spec's name of a scheme (``hsc`` -> Haptic Shared Control); unknown ids unchanged.

    >>> scheme_label("hsc"), scheme_label("manual"), scheme_label("mine")
    ('Haptic Shared Control', 'Manual', 'mine')
    """
    return _SHORT.get(scheme) or LABELS.get(scheme, str(scheme))


def level_label(v) -> str:
    """The spec's name of a level of any factor: a fault, an automation behavior or a scheme."""
    if v in FAULT_LABELS:
        return FAULT_LABELS[v]
    if v in BEHAVIOR_LABELS and v != "manual":  # "manual" is the Manual Driving scheme
        return BEHAVIOR_LABELS[v]
    return scheme_label(v)


def format_p(p) -> str:
    """A p value the way the spec prints it: ``< .001`` below .001, three decimals otherwise.

    >>> format_p(0.0004), format_p(0.0372), format_p(float("nan"))
    ('< .001', '.037', '–')
    """
    if p is None or not math.isfinite(float(p)):
        return "–"
    p = float(p)
    return "< .001" if p < 0.001 else f"{p:.3f}".replace("0.", ".", 1)


def format_number(v: float, digits: int = 2) -> str:
    """A table number with ``digits`` decimals; ``–`` for a missing one.

    >>> format_number(2.345), format_number(float("nan")), format_number(None)
    ('2.35', '–', '–')
    """
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def format_effect(v: float) -> str:
    """An effect size: 3 decimals, or 3 significant digits for the tiny and huge ratios of
    separated cells (which would otherwise print as 0.000).

    >>> format_effect(1.23456), format_effect(0.00123), format_effect(float("inf"))
    ('1.235', '0.00123', 'inf')
    """
    if v is None or math.isnan(v):
        return "–"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.3g}" if v != 0 and (abs(v) < 0.01 or abs(v) >= 1e4) else f"{v:.3f}"


def format_statistic(v) -> str:
    """A test row's statistic: ``F(df1, df2) = ...`` or ``chi2(df1) = ...``.

    >>> format_statistic({"kind": "F", "df1": 2, "df2": 9.0, "statistic": 31.5})
    'F(2, 9) = 31.500'
    """
    if v["kind"] == "F":
        return f"F({v['df1']}, {v['df2']:.0f}) = {v['statistic']:.3f}"
    return f"chi2({v['df1']}) = {v['statistic']:.3f}"
