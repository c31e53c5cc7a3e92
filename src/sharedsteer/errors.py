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


def key_text(key: Any) -> str:
    """A key from a user's file as it may appear in a one-line message.

    A plain name is shown as is; anything else (spaces, newlines, an empty string, a non-string
    key) is shown as its ``repr``, so a message stays one line and a stray key is visible.
    """
    if isinstance(key, str) and key.isidentifier():
        return key
    return short_repr(key)


def require_known_keys(where: str, table: Iterable[Any], known: Iterable[str], *, word: str = "known") -> None:
    """Raise :class:`InputError` if ``table`` (a mapping, or its keys) has a key not in ``known``.

    The message names ``where``, every unknown key (through :func:`key_text`) and the keys that
    exist, in the order ``known`` gives them.

    Examples
    --------
    >>> require_known_keys("study.toml [placement]", {"gap": 1, "\\n": 2}, ("obstacle_gap",))
    Traceback (most recent call last):
    ...
    sharedsteer.errors.InputError: study.toml [placement]: unknown key(s) '\\n', gap; known: obstacle_gap
    """
    known = list(known)
    known_set = set(known)
    unknown = sorted((k for k in table if k not in known_set), key=lambda k: (str(type(k)), str(k)))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(key_text(k) for k in unknown)}; "
                         f"{word}: {', '.join(known)}")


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


MEMORY_BUDGET_BYTES = 2 ** 30
"""Largest memory (bytes) one command may plan to allocate for its arrays before it starts: 1 GiB,
chosen (a quarter of a small laptop's memory; the project's own runs need < 100 MB)."""


def require_budget(what: str, samples: float, bytes_per_sample: float, fix: str, *,
                   samples_per_second: float | None = None,
                   budget_bytes: float = MEMORY_BUDGET_BYTES) -> None:
    """Refuse a computation whose arrays would not fit in ``budget_bytes``, before it starts.

    Parameters
    ----------
    what
        What is computed and from which options, e.g. ``"dyad simulate --duration 1e9 --dt 1e-9"``.
    samples
        Number of samples the computation stores (may be huge or infinite).
    bytes_per_sample
        Bytes stored per sample (all arrays together).
    fix
        What the user can change, e.g. ``"raise --dt or shorten --duration"``.
    samples_per_second
        Throughput, if known, to add a time estimate to the message.

    Raises
    ------
    InputError
        Naming the estimate (samples, memory and, with ``samples_per_second``, time) and the limit.
    """
    samples = float(samples)
    need = samples * float(bytes_per_sample)
    if math.isfinite(need) and need <= budget_bytes:
        return
    when = ""
    if samples_per_second:
        when = f" and about {_duration(samples / samples_per_second)}"
    raise InputError(f"{what} would store {samples:.3g} samples, about {_bytes(need)} of memory{when}; "
                     f"the limit is {_bytes(budget_bytes)}: {fix}")


def _bytes(n: float) -> str:
    if not math.isfinite(n):
        return "unbounded"
    for unit, size in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "forever"
    for unit, size in (("years", 3.15576e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            return f"{s / size:.3g} {unit}"
    return f"{s:.3g} s"


def require_type(where: str, value: Any, kind: type | tuple[type, ...], expected: str) -> None:
    """Raise :class:`InputError` unless ``value`` is an instance of ``kind`` (``bool`` is never a number).

    ``expected`` says what was wanted in the user's words (``"a table"``, ``"an array of tables"``).
    """
    kinds = kind if isinstance(kind, tuple) else (kind,)
    is_bool = isinstance(value, bool)
    if not isinstance(value, kinds) or (is_bool and bool not in kinds):
        raise InputError(f"{where} must be {expected}, got {kind_of(value)} {short_repr(value)}")


def kind_of(value: Any) -> str:
    """What a parsed TOML/JSON value is, in the user's words (``"an integer"``, ``"a table"``)."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to 60 characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
