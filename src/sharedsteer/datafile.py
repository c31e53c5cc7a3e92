"""Reading the project's JSON/TOML data files (tracks, road profiles) with one-line errors."""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from sharedsteer.errors import InputError, kind_of, short_repr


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
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(str, unknown))}; known: {', '.join(sorted(known))}")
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
