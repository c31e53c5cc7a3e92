"""Shared fixtures of the study tests."""

from __future__ import annotations

import json

import pytest

from sharedsteer.studies.runner import run_study


@pytest.fixture(scope="module")
def summary_cells(tmp_path_factory):
    """``summary_cells(study, participants, level)``: run ``study`` (seed 0, both cores) into a fresh
    directory and return its summary cells keyed by (scheme, ``level``)."""
    def run(study: str, participants: int, level: str) -> dict:
        out = tmp_path_factory.mktemp(study)
        run_study(study, out, participants=participants, seed=0, workers=2, progress=False)
        cells = json.loads((out / "summary.json").read_text())["conditions"]
        return {(c["scheme"], c[level]): c for c in cells}
    return run
