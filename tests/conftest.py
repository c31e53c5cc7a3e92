"""Shared test fixtures.

Tests run with ``--import-mode=importlib`` (test files in different folders may share names),
so helpers are offered as fixtures rather than importable functions.
"""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pytest
from hypothesis import settings

# CI is a gate, so its property tests draw the same examples on every run (a red CI names a commit,
# not a lucky draw); a local run keeps exploring new examples. A failure found locally is fixed and
# its example kept as an explicit test.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture
def require_executable():
    """``require_executable(name, install_hint)``: the path, or skip saying what to install."""

    def _require(name: str, install_hint: str) -> str:
        path = shutil.which(name)
        if path is None:
            pytest.skip(f"{name} not found; install it with: {install_hint}")
        return path

    return _require


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def same_json_tree():
    """``same_json_tree(a, b, rel=, abs_=, where=)``: assert two JSON trees equal, floats to ``rel``
    relative (or ``abs_``), NaN equal to NaN, naming the path of the first difference."""

    def _same(a, b, *, rel: float, abs_: float, where: str = "tree") -> None:
        if isinstance(a, float) or isinstance(b, float):
            assert isinstance(a, (int, float)) and isinstance(b, (int, float)), f"{where}: {a!r} != {b!r}"
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=rel, abs=abs_), \
                f"{where}: {a!r} != {b!r}"
        elif isinstance(a, dict) and isinstance(b, dict):
            assert sorted(a) == sorted(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
            for k in a:
                _same(a[k], b[k], rel=rel, abs_=abs_, where=f"{where}.{k}")
        elif isinstance(a, list) and isinstance(b, list):
            assert len(a) == len(b), f"{where}: {len(a)} items != {len(b)}: {a[len(b):] or b[len(a):]}"
            for i, (x, y) in enumerate(zip(a, b)):
                _same(x, y, rel=rel, abs_=abs_, where=f"{where}[{i}]")
        else:
            assert a == b, f"{where}: {a!r} != {b!r}"

    return _same
