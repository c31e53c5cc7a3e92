"""Deprecated: the study report moved to :mod:`sharedsteer.studies.report` (issue 17).

The report reads study directories, runs logs through the scenarios' tracks and writes the
validation page, so it belongs to the studies layer, above ``analysis/``
(``../shared/DESIGN.md``, "Layers"). The old names still work for one release:
``from sharedsteer.analysis.report import build_report`` gives
:func:`sharedsteer.studies.report.build_report` with a :class:`DeprecationWarning`. Importing this
module imports nothing of ``studies/``: the new module is looked up by name only when an old
name is used (module ``__getattr__``, PEP 562). That lookup by name goes up the layers; it is
listed, with its end in 0.3, in ``BY_NAME`` of ``tests/test_layers.py``.
"""

from __future__ import annotations

import importlib
import warnings

_NEW_MODULE = "sharedsteer.studies.report"
_MOVED = ("METRICS", "StudyData", "ModelReport", "Table", "ReportResult", "Encounter", "load_study", "fit_model",
          "analyse_study", "study_tables", "encounter_traces", "build_report", "format_p", "scheme_label",
          "CH2_SHARED", "CH2_BASELINE", "CH3_SCHEMES", "FAULTS", "BEHAVIOURS", "FAULT_LABELS", "BEHAVIOUR_LABELS",
          "CH2_METRICS", "CH3_METRICS", "STATION_WINDOW", "TIME_WINDOW")

__all__: list[str] = []  # nothing new is to be imported from here
_RENAMED = {"BEHAVIOURS": "BEHAVIORS", "BEHAVIOUR_LABELS": "BEHAVIOR_LABELS"}  # 0.1 spelling -> new name


def __getattr__(name: str):
    if name not in _MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    new = _RENAMED.get(name, name)
    warnings.warn(f"sharedsteer.analysis.report.{name} moved to {_NEW_MODULE}.{new}; import it from there "
                  "(the old name is removed in the next release)", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(_NEW_MODULE), new)


def __dir__() -> list[str]:
    return sorted([*globals(), *_MOVED])
