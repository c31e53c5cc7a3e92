"""Published results of the two simulator studies, as data, to compare virtual replications with.

The numbers live in ``sharedsteer/data/published/ch2.toml`` (Tables 2.2-2.5 and the significant
differences of 2.3) and ``ch3.toml`` (3.3.1-3.3.2); the format is in ``docs/studies.md``, section
"study validate". :func:`load_published` reads and checks such a file; the dictionaries below are
views of the built-in files for the study report.

A condition is a scheme and a level of the chapter's second factor (Chapter 2: the fault type
``none``/``human``/``automation``; Chapter 3: the automation behavior
``intended``/``idle``/``adversarial``, ``manual`` for Manual Driving). A list of schemes or levels
is the spec's marginal over them ("All Control Conditions", "All Fault Conditions").
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from sharedsteer.datafile import read_data_file
from sharedsteer.errors import InputError, require_known_keys

__all__ = ["FACTORS", "ROLES", "SIGNIFICANCE", "METRIC_UNITS", "Condition", "PublishedValue",
           "PublishedDifference", "Unpublished", "PublishedResults", "load_published", "published_hits",
           "CHAPTER2_HITS", "CHAPTER3_HITS", "CHAPTER3_MEANS"]

FACTORS = {2: "fault", 3: "automation_behavior"}
"""The second factor of each chapter's conditions (besides ``scheme``)."""

LEVELS = {2: ("none", "human", "automation"), 3: ("intended", "idle", "adversarial", "manual")}
"""The levels of that factor (spec 2.2.4, 3.2.6)."""

ROLES = ("calibrated", "predicted")
"""``calibrated``: a manual condition a driver parameter may be fitted to (Chapter 2 Manual
Control, Chapter 3 Manual Driving); ``predicted``: everything else (issue 14)."""

SIGNIFICANCE = ("significant", "descriptive")
"""A difference reported significant by a post-hoc test, or an ordering stated without one."""

SPREAD_KINDS = ("se", "sd")
"""The kinds of printed spread: standard error, standard deviation."""

METRIC_UNITS = {
    "hit_rate": "%",
    "rms_lateral_deviation": "m",
    "approach_distance": "m",
    "peak_excursion": "m",
    "excursion_time": "s",
    "take_over_time": "s",
    "peak_steering_angle": "deg",
    "peak_driver_setpoint": "deg",
    "peak_driver_torque": "N m",
    "driver_lag": "s",
    "peak_automation_torque": "N m",
}
"""The metrics a published file may name, with the unit the spec prints them in: the columns of
``obstacles.csv`` (``sharedsteer.studies.results.METRICS``, whose display units these are) and
``hit_rate``, hits / obstacles in % (``sweep.csv`` holds the same quantity as a fraction)."""

_BUILTIN = {2: "ch2.toml", 3: "ch3.toml", "ch2": "ch2.toml", "ch3": "ch3.toml"}


@dataclasses.dataclass(frozen=True)
class Condition:
    """A cell, or a marginal over several cells, of a study's design.

    Attributes
    ----------
    factor : str
        ``fault`` (Chapter 2) or ``automation_behavior`` (Chapter 3).
    schemes : tuple of str
        Scheme ids (``hsc``, ``coupled_low``); more than one: the marginal over them.
    levels : tuple of str
        Levels of ``factor``; more than one: the marginal over them.
    """

    factor: str
    schemes: tuple
    levels: tuple

    @property
    def cells(self) -> list[tuple[str, str]]:
        """The ``(scheme, level)`` cells the condition covers."""
        return [(s, lv) for s in self.schemes for lv in self.levels]

    def as_dict(self) -> dict[str, Any]:
        """``{"scheme": ..., factor: ...}``: a string for one value, a list for a marginal."""
        one = (lambda v: v[0] if len(v) == 1 else list(v))
        return {"scheme": one(self.schemes), self.factor: one(self.levels)}

    def label(self) -> str:
        """A short readable name, e.g. ``hsc / human`` or ``all of 3 schemes / none``."""
        part = (lambda v, what: v[0] if len(v) == 1 else f"all of {len(v)} {what}")
        what = "faults" if self.factor == "fault" else "behaviors"
        return f"{part(self.schemes, 'schemes')} / {part(self.levels, what)}"


@dataclasses.dataclass(frozen=True)
class PublishedValue:
    """One printed number (``[[value]]`` of a published file; units as printed)."""

    metric: str
    condition: Condition
    value: float
    unit: str
    role: str
    source: str
    spread: float | None = None
    spread_kind: str | None = None
    hits: int | None = None
    obstacles: int | None = None
    note: str = ""


@dataclasses.dataclass(frozen=True)
class PublishedDifference:
    """A published pairwise difference: ``larger`` has the larger ``metric`` (``[[difference]]``)."""

    metric: str
    larger: Condition
    smaller: Condition
    significance: str
    source: str
    p: str | None = None
    note: str = ""


@dataclasses.dataclass(frozen=True)
class Unpublished:
    """A metric the spec analyses without printing a number for it (``[[unpublished]]``)."""

    metric: str
    source: str
    note: str


@dataclasses.dataclass(frozen=True)
class PublishedResults:
    """The content of a published file (``sharedsteer/data/published/ch2.toml``)."""

    study: str
    chapter: int
    source: str
    values: tuple
    differences: tuple
    path: str
    unpublished: tuple = ()

    def find(self, metric: str, condition: Condition) -> PublishedValue | None:
        """The printed value of ``metric`` for exactly ``condition``, or None."""
        return next((v for v in self.values if v.metric == metric and v.condition == condition), None)


def _condition(where: str, entry: Mapping[str, Any], chapter: int) -> Condition:
    factor = FACTORS[chapter]
    other = FACTORS[5 - chapter]
    if other in entry:
        raise InputError(f"{where}: '{other}' is a Chapter {5 - chapter} factor; a Chapter {chapter} "
                         f"condition has 'scheme' and '{factor}'")
    out = {}
    for key in ("scheme", factor):
        v = entry.get(key)
        vals = [v] if isinstance(v, str) else v
        if not isinstance(vals, list) or not vals or not all(isinstance(x, str) and x for x in vals):
            raise InputError(f"{where}: '{key}' must be a name or a non-empty list of names, got {v!r}")
        if len(set(vals)) != len(vals):
            raise InputError(f"{where}: '{key}' lists a level twice: {vals!r}")
        out[key] = tuple(vals)
    bad = [lv for lv in out[factor] if lv not in LEVELS[chapter]]
    if bad:
        raise InputError(f"{where}: unknown {factor} {bad[0]!r}; expected one of {', '.join(LEVELS[chapter])}")
    return Condition(factor, out["scheme"], out[factor])


def _check_keys(where: str, entry: Mapping[str, Any], required: tuple, optional: tuple) -> None:
    missing = [k for k in required if k not in entry]
    if missing:
        raise InputError(f"{where}: missing {', '.join(repr(k) for k in missing)}; see docs/studies.md "
                         "('study validate') for the format")
    require_known_keys(where, entry, (*required, *optional), word="allowed")


def _value(where: str, entry: Mapping[str, Any], chapter: int) -> PublishedValue:
    factor = FACTORS[chapter]
    _check_keys(where, entry, ("metric", "scheme", factor, "value", "unit", "source", "role"),
                ("spread", "spread_kind", "hits", "obstacles", "note"))
    metric = entry["metric"]
    if metric not in METRIC_UNITS:
        raise InputError(f"{where}: unknown metric {metric!r}; expected one of {', '.join(METRIC_UNITS)}")
    if entry["unit"] != METRIC_UNITS[metric]:
        raise InputError(f"{where}: {metric} is printed in {METRIC_UNITS[metric]!r}, the entry says "
                         f"{entry['unit']!r}; convert the value")
    if entry["role"] not in ROLES:
        raise InputError(f"{where}: 'role' must be one of {', '.join(ROLES)}, got {entry['role']!r}")
    value = entry["value"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: 'value' must be a number, got {value!r}")
    if ("spread" in entry) != ("spread_kind" in entry):
        raise InputError(f"{where}: give 'spread' and 'spread_kind' together")
    if "spread_kind" in entry and entry["spread_kind"] not in SPREAD_KINDS:
        raise InputError(f"{where}: 'spread_kind' must be one of {', '.join(SPREAD_KINDS)}, "
                         f"got {entry['spread_kind']!r}")
    counts = ("hits" in entry, "obstacles" in entry)
    if metric == "hit_rate" and counts != (True, True):
        raise InputError(f"{where}: a hit_rate needs the printed 'hits' and 'obstacles'")
    if metric != "hit_rate" and any(counts):
        raise InputError(f"{where}: 'hits' and 'obstacles' belong to hit_rate entries only")
    if metric == "hit_rate":
        h, n = entry["hits"], entry["obstacles"]
        if not (isinstance(h, int) and isinstance(n, int) and 0 <= h <= n and n > 0):
            raise InputError(f"{where}: need integers 0 <= hits <= obstacles, obstacles > 0; got {h!r}/{n!r}")
    return PublishedValue(metric, _condition(where, entry, chapter), float(value), entry["unit"], entry["role"],
                          str(entry["source"]), spread=entry.get("spread"), spread_kind=entry.get("spread_kind"),
                          hits=entry.get("hits"), obstacles=entry.get("obstacles"), note=str(entry.get("note", "")))


def _difference(where: str, entry: Mapping[str, Any], chapter: int) -> PublishedDifference:
    _check_keys(where, entry, ("metric", "larger", "smaller", "significance", "source"), ("p", "note"))
    if entry["metric"] not in METRIC_UNITS:
        raise InputError(f"{where}: unknown metric {entry['metric']!r}; expected one of {', '.join(METRIC_UNITS)}")
    if entry["significance"] not in SIGNIFICANCE:
        raise InputError(f"{where}: 'significance' must be one of {', '.join(SIGNIFICANCE)}, "
                         f"got {entry['significance']!r}")
    conds = []
    for side in ("larger", "smaller"):
        if not isinstance(entry[side], Mapping):
            raise InputError(f"{where}: '{side}' must be a table {{ scheme = ..., {FACTORS[chapter]} = ... }}")
        _check_keys(f"{where} {side}", entry[side], ("scheme", FACTORS[chapter]), ())
        conds.append(_condition(f"{where} {side}", entry[side], chapter))
    if conds[0] == conds[1]:
        raise InputError(f"{where}: 'larger' and 'smaller' are the same condition")
    return PublishedDifference(entry["metric"], conds[0], conds[1], entry["significance"], str(entry["source"]),
                               p=None if entry.get("p") is None else str(entry["p"]), note=str(entry.get("note", "")))


def load_published(study: int | str | Path) -> PublishedResults:
    """Read and check a published-results file.

    Parameters
    ----------
    study : int, str or pathlib.Path
        2, 3, ``"ch2"`` or ``"ch3"`` for the built-in files, or the path of a ``.toml``/``.json``
        file in the same format (docs/studies.md, "study validate").

    Returns
    -------
    PublishedResults

    Raises
    ------
    InputError
        An unreadable file, a missing or unknown key, an unknown metric, level, role or unit.
    """
    key = study if isinstance(study, int) else str(study)
    if key in _BUILTIN:
        name = _BUILTIN[key]
        text = resources.files("sharedsteer.data.published").joinpath(name).read_text()
        data, where = tomllib.loads(text), f"sharedsteer/data/published/{name}"
    else:
        data, where = read_data_file(study, "published-results file", doc="docs/studies.md"), str(study)
    chapter = data.get("chapter")
    if chapter not in FACTORS:
        raise InputError(f"{where}: 'chapter' must be 2 or 3, got {chapter!r}")
    for k in ("value", "difference", "unpublished"):
        if not isinstance(data.get(k, []), list):
            raise InputError(f"{where}: '{k}' must be an array of tables ([[{k}]])")
    values = tuple(_value(f"{where} value {i + 1}", e, chapter) for i, e in enumerate(data.get("value", [])))
    if not values:
        raise InputError(f"{where}: no [[value]] entries")
    seen = set()
    for v in values:
        if (v.metric, v.condition) in seen:
            raise InputError(f"{where}: {v.metric} of {v.condition.label()} is given twice")
        seen.add((v.metric, v.condition))
    diffs = tuple(_difference(f"{where} difference {i + 1}", e, chapter)
                  for i, e in enumerate(data.get("difference", [])))
    unpublished = []
    for i, e in enumerate(data.get("unpublished", [])):
        _check_keys(f"{where} unpublished {i + 1}", e, ("metric", "source", "note"), ())
        if e["metric"] not in METRIC_UNITS:
            raise InputError(f"{where} unpublished {i + 1}: unknown metric {e['metric']!r}; expected one of "
                             f"{', '.join(METRIC_UNITS)}")
        unpublished.append(Unpublished(e["metric"], str(e["source"]), str(e["note"])))
    return PublishedResults(str(data.get("study", Path(where).stem)), int(chapter), str(data.get("source", "")),
                            values, diffs, where, tuple(unpublished))


# --------------------------------------------------------------------------------------------
# views of the built-in files for the study report (single cells only)


def _hits_view(chapter: int) -> dict:
    out: dict = {}
    for v in load_published(chapter).values:
        if v.metric == "hit_rate" and len(v.condition.schemes) == 1 and len(v.condition.levels) == 1:
            out.setdefault(v.condition.schemes[0], {})[v.condition.levels[0]] = (v.hits, v.obstacles)
    return out


def _means_view() -> dict:
    out: dict = {}
    for v in load_published(3).values:
        if v.metric != "hit_rate" and v.condition.levels[0] in ("intended", "manual"):
            out.setdefault(v.condition.schemes[0], {})[v.metric] = v.value
    return out


CHAPTER2_HITS = _hits_view(2)
"""``{scheme: {fault: (hits, obstacles)}}`` of Tables 2.2 and 2.3."""

CHAPTER3_HITS = _hits_view(3)
"""``{scheme: {automation behavior: (hits, obstacles)}}`` of 3.3.1.1 and Fig. 3.9."""

CHAPTER3_MEANS = _means_view()
"""``{scheme: {metric: mean}}`` of 3.3.1.2-3.3.2.4 (intended automation / Manual Driving; units
as printed: m, s, deg, N m)."""


def published_hits(chapter: int, scheme: str, level: str) -> tuple[int, int] | None:
    """``(hits, obstacles)`` published for one cell, or None where the spec reports none."""
    table = CHAPTER2_HITS if chapter == 2 else CHAPTER3_HITS
    return table.get(scheme, {}).get(level)
