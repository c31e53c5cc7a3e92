"""Scheduling policy of the helper processes of a real-time run.

A child inherits its parent's scheduling policy. When the simulator already runs at
``SCHED_FIFO`` (``--realtime-priority``) as it starts the NMPC process, the UI server or a
browser, they run at the same real-time priority as the 1 kHz loop: a FIFO task is never
preempted by another of equal priority, so a 0.3-0.8 s NMPC solve or a browser frame then
holds a CPU the loop needs (the 20-50 ms stalls of docs/simulator.md). Helpers call
:func:`drop_realtime_priority` first.
"""

from __future__ import annotations

import os


def is_realtime(pid: int = 0) -> bool:
    """Whether ``pid`` (0: this thread) runs at a real-time policy (SCHED_FIFO or SCHED_RR)."""
    if not hasattr(os, "sched_getscheduler"):
        return False
    policy = os.sched_getscheduler(pid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
    return policy in (os.SCHED_FIFO, os.SCHED_RR)


def drop_realtime_priority() -> bool:
    """Put this thread back on the ordinary time-shared policy (SCHED_OTHER) if it runs at a
    real-time one (lowering needs no privilege); True if it did. No-op where unsupported."""
    try:
        if is_realtime(0):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            return True
    except OSError:
        pass
    return False


def raise_nice(nice: int = -10) -> bool:
    """Give this process more CPU than ordinary ones (a negative nice needs root or
    CAP_SYS_NICE; without it nothing changes); True if the nice value is now ``nice``.

    Used by the NMPC process: off the real-time policy it shares the CPUs with the browser and
    any other job, and a replan unanswered for a second puts the run into the safe state. At any
    nice value it stays below the real-time loop.
    """
    if not hasattr(os, "setpriority"):
        return False
    try:
        os.setpriority(os.PRIO_PROCESS, 0, int(nice))
        return True
    except OSError:
        return False
