"""The docstring examples of the studies modules run as tests (STYLE.md habit 5)."""

from __future__ import annotations

import doctest
import importlib

import pytest


@pytest.mark.parametrize("module", ["sharedsteer.studies.protocol", "sharedsteer.studies.summary",
                                    "sharedsteer.studies.sweep", "sharedsteer.studies.validate",
                                    "sharedsteer.studies.power"])
def test_docstring_examples(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
