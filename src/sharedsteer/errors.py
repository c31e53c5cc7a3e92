"""Errors and boundary validation shared by every layer.

Every check names the argument, what was expected, what arrived and, where it helps, the fix
(STYLE.md habit 6). The CLI turns an :class:`InputError` into a one-line message and exit code 2.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np


class InputError(ValueError):
    """Bad input from a user: a parameter, a file, a column or a device.

    The message is one line, complete on its own, and is shown as is by the CLI.
    """


def require_finite(name: str, value: Any) -> None:
    """Raise :class:`InputError` unless ``value`` (scalar or array) is finite everywhere."""
    if isinstance(value, float) and math.isfinite(value):  # the common case, without numpy's overhead
        return
    arr = np.asarray(value, dtype=float)
    if not (math.isfinite(arr) if arr.ndim == 0 else np.isfinite(arr).all()):
        bad = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0]) if arr.ndim else 0
        where = f" (first at index {bad})" if arr.ndim else ""
        raise InputError(f"{name} must be finite, got NaN or infinity{where}")


def require_positive(name: str, value: float, unit: str = "", *, allow_zero: bool = False) -> None:
    """Raise :class:`InputError` unless ``value`` is a finite number > 0 (>= 0 with ``allow_zero``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number{_u(unit)}, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite{_u(unit)}, got {v}")
    if v < 0 or (v == 0 and not allow_zero):
        rel = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be {rel}{_u(unit)}, got {v}")


def require_in(name: str, value: Any, allowed: Iterable[Any]) -> None:
    """Raise :class:`InputError` unless ``value`` is one of ``allowed``."""
    allowed = list(allowed)
    if value not in allowed:
        choices = ", ".join(map(str, allowed))
        raise InputError(f"unknown {name} {value!r}; choose one of: {choices}")


def require_monotonic(name: str, values: Any, *, strict: bool = True) -> None:
    """Raise :class:`InputError` unless ``values`` increase (strictly by default)."""
    arr = np.asarray(values, dtype=float)
    require_finite(name, arr)
    d = np.diff(arr)
    bad = np.flatnonzero(d <= 0) if strict else np.flatnonzero(d < 0)
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{name} must be {'strictly ' if strict else ''}increasing; "
            f"row {i + 1} has {float(arr[i + 1])!r} after {float(arr[i])!r}"
        )


def require_columns(source: str, columns: Iterable[str], required: Iterable[str]) -> None:
    """Raise :class:`InputError` naming every required column missing from ``source``."""
    have = set(columns)
    missing = [c for c in required if c not in have]
    if missing:
        raise InputError(
            f"{source} is missing column(s) {', '.join(missing)}; "
            f"it has: {', '.join(sorted(have)) or '(none)'}"
        )


def reject_unknown(name: str, given: Mapping[str, Any], known: Iterable[str]) -> None:
    """Raise :class:`InputError` for keyword options that ``name`` does not take."""
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise InputError(
            f"{name} got unknown option(s) {', '.join(unknown)}; it takes: {', '.join(sorted(known))}"
        )


def _u(unit: str) -> str:
    return f" (in {unit})" if unit else ""
