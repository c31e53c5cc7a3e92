"""The runnable examples in the road docstrings (STYLE.md habit 5)."""

import doctest

import pytest

import sharedsteer.road.centerline as centerline
import sharedsteer.road.opendrive as opendrive
import sharedsteer.road.profile as profile
import sharedsteer.road.road as road


@pytest.mark.parametrize("module", [centerline, road, profile, opendrive], ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
