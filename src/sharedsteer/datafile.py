"""Reading the project's data files (JSON/TOML tracks and road profiles, CSV signals) with one-line errors."""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from sharedsteer.errors import (InputError, kind_of, require_columns, require_finite, require_known_keys,
                               require_monotonic, short_repr)


def read_data_file(path: str | Path, what: str, *, doc: str = "docs/road.md") -> Any:
    """The parsed content of a ``.json`` or ``.toml`` file.

    Parameters
    ----------
    path
        The file.
    what
        What the file is, for messages (``"track file"``).
    doc
        Where the format is documented, named in the message for an empty file.

    Raises
    ------
    InputError
        Missing file, a directory, another suffix, not UTF-8, empty, or a syntax error with its
        position.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {p} does not exist")
    if p.is_dir():
        raise InputError(f"{what} {p} is a directory, expected a .json or .toml file")
    suffix = p.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise InputError(f"{what} {p} must end in .json or .toml, got {p.suffix or 'no suffix'!r}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{what} {p} is not UTF-8 text") from None
    if not text.strip():
        raise InputError(f"{what} {p} is empty; see {doc} for the format")
    if suffix == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: invalid TOML: {str(exc).splitlines()[0]}") from None


def read_text(path: str | Path, what: str) -> str:
    """The UTF-8 text of ``path``, or an :class:`InputError` naming ``what`` and the problem."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {p} does not exist")
    if p.is_dir():
        raise InputError(f"{what} {p} is a directory, expected a file")
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {p} is not UTF-8 text (byte {exc.start}: {exc.reason}); "
                         f"save it as UTF-8") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} {p}: {exc.strerror or exc}") from None


def read_toml(path: str | Path, what: str) -> dict:
    """The parsed TOML of ``path`` (UTF-8), with one-line errors naming the file."""
    text = read_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {path} is not valid TOML: {str(exc).splitlines()[0]}") from None


def check_fields(cls: type, table: Any, where: str) -> dict:
    """Check a parsed TOML/JSON table against the fields of dataclass ``cls``; return it.

    Unknown keys raise; every present value must have its field's type: a number (int or
    float, never a boolean) for ``float``, an integer for ``int``, a string, a boolean, an array
    for a tuple (elements checked), a table for a ``dict`` or a nested dataclass. Values are not
    converted; range checks stay with the dataclass.

    Raises
    ------
    InputError
        Naming ``where``, the key, the expected type and what was found.
    """
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table, got {kind_of(table)} {short_repr(table)}")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls)]
    require_known_keys(where, table, sorted(known))
    for key, value in table.items():
        _check_value(f"{where} {key}", value, hints[key])
    return table


_WORDS = {float: "a number", int: "an integer", str: "a string", bool: "true or false", dict: "a table"}


def _check_value(where: str, value: Any, hint: Any) -> None:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None or len(options) != 1:
            return  # None is not expressible in TOML; several options: left to the dataclass
        hint, origin = options[0], typing.get_origin(options[0])
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise InputError(f"{where} must be an array, got {kind_of(value)} {short_repr(value)}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            for i, v in enumerate(value):
                _check_value(f"{where}[{i}]", v, args[0])
        elif args:
            if len(value) != len(args):
                raise InputError(f"{where} must be an array of {len(args)} values, got {len(value)}: {short_repr(value)}")
            for i, (v, a) in enumerate(zip(value, args)):
                _check_value(f"{where}[{i}]", v, a)
        return
    if origin is dict or hint is dict:
        if not isinstance(value, dict):
            raise InputError(f"{where} must be a table, got {kind_of(value)} {short_repr(value)}")
        return
    if dataclasses.is_dataclass(hint):
        check_fields(hint, value, where)
        return
    if hint is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif hint is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif hint in (str, bool):
        ok = isinstance(value, hint)
    else:
        return
    if not ok:
        raise InputError(f"{where} must be {_WORDS[hint]}, got {kind_of(value)} {short_repr(value)}")


def exact_float_parsing() -> dict[str, str]:
    """``pd.read_csv`` keywords that parse every float exactly (as written by ``repr``).

    pandas before 3.0 parses with a fast routine that can be one unit in the last place off
    (19 of the 200 values ``0.01 * k`` with pandas 2.1); its ``float_precision="round_trip"`` is
    exact. pandas 3 parses exactly by default and deprecates the keyword.
    """
    import pandas as pd  # lazy: pandas costs 0.5 s at import (docs/architecture.md)

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def read_csv(path: str | Path, required: Iterable[str] = (), *, time_column: str | None = "time",
             optional: Iterable[str] = ()):
    """Read a CSV into a pandas DataFrame; check required columns, NaN and monotonic time.

    Raises :class:`InputError` with the file and column named.
    """
    import pandas as pd  # lazy: pandas costs 0.5 s at import (docs/architecture.md)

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
