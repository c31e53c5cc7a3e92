"""Linear interpolation of one value, for the per-sample paths of the 100 Hz agents.

:func:`numpy.interp` costs a few microseconds of call overhead on a scalar; the agents read
one interpolated value per sample (a plan's setpoint, the arm's impedance), where that overhead
was a measurable part of a run (docs/virtual-studies.md, Speed).
"""

from __future__ import annotations

import bisect
from typing import Sequence


def interp_scalar(x: float, xp: Sequence[float], fp: Sequence[float]) -> float:
    """:func:`numpy.interp` for one float ``x`` on increasing ``xp``, to the last bit.

    Values are held beyond the ends; a node returns its own value. The arithmetic is numpy's
    (``slope * (x - xp[j]) + fp[j]``), so both give the same float (tested).
    """
    k = bisect.bisect_right(xp, x)
    if k == 0:
        return float(fp[0])
    if k == len(xp):
        return float(fp[-1])
    x0 = xp[k - 1]
    if x == x0:
        return float(fp[k - 1])
    return (fp[k] - fp[k - 1]) / (xp[k] - x0) * (x - x0) + fp[k - 1]
