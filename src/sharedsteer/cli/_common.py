"""Helpers shared by the CLI modules: CSV reading with clear errors, JSON printing."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from sharedsteer.errors import InputError, require_columns, require_finite, require_monotonic


def exact_float_parsing() -> dict[str, str]:
    """``pd.read_csv`` keywords that parse every float exactly (as written by ``repr``).

    pandas before 3.0 parses with a fast routine that can be one unit in the last place off
    (19 of the 200 values ``0.01 * k`` with pandas 2.1); its ``float_precision="round_trip"`` is
    exact. pandas 3 parses exactly by default and deprecates the keyword.
    """
    import pandas as pd

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def read_csv(path: str | Path, required: Iterable[str] = (), *, time_column: str | None = "time",
             optional: Iterable[str] = ()):
    """Read a CSV into a pandas DataFrame; check required columns, NaN and monotonic time.

    Raises :class:`InputError` with the file and column named.
    """
    import pandas as pd

    p = Path(path)
    if not p.exists():
        raise InputError(f"input file {p} does not exist")
    if p.is_dir():
        raise InputError(f"input {p} is a directory, expected a CSV file")
    try:
        df = pd.read_csv(p, **exact_float_parsing())
    except pd.errors.EmptyDataError:
        raise InputError(f"{p} is empty; expected a CSV with a header row") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{p} is not a readable CSV: {str(exc).splitlines()[0]}") from None
    df.columns = [str(c).strip() for c in df.columns]
    required = list(required)
    require_columns(str(p), df.columns, required)
    if len(df) == 0:
        raise InputError(f"{p} has a header but no rows")
    for c in list(required) + [c for c in optional if c in df.columns]:
        col = pd.to_numeric(df[c], errors="coerce")
        if col.isna().any():
            i = int(np.flatnonzero(col.isna().to_numpy())[0])
            raise InputError(f"{p}: column {c!r} has a missing or non-numeric value at data row {i + 1}")
        df[c] = col.astype(float)
        require_finite(f"{p}: column {c!r}", df[c].to_numpy())
    if time_column and time_column in df.columns:
        require_monotonic(f"{p}: column {time_column!r}", df[time_column].to_numpy())
    return df


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_clean(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def print_json(obj: Any) -> None:
    """Print ``obj`` as JSON (numpy scalars converted, NaN and inf as null)."""
    json.dump(_clean(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def to_jsonable(obj: Any) -> Any:
    """The structure :func:`print_json` would print."""
    return _clean(obj)
