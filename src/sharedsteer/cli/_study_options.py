"""Options and wrappers shared by the ``study`` verbs (``run``, ``sweep``, ``power``).

Apart from :mod:`sharedsteer.cli.study` so that the verb modules it registers can use them without
importing it back (an import cycle).
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

from sharedsteer.cli._common import positive_float, positive_int, seed
from sharedsteer.studies import DEFAULT_TRIAL_FUNCTION

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def one_line_io_errors(command):
    """A command that turns :class:`~sharedsteer.studies.runner.StudyIOError` (a full disk, a lost
    file system) into its one-line message and exit status 2, never a traceback."""

    @functools.wraps(command)
    def run(args) -> int:
        from sharedsteer.studies.runner import StudyIOError

        try:
            return command(args)
        except StudyIOError as exc:
            print(f"sharedsteer: error: {exc}", file=sys.stderr)
            return 2

    return run


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """The options that choose where trials run (shared by ``study run``, ``study sweep`` and ``study power``)."""
    p.add_argument("--workers", type=positive_int(), default=None,
                   help="local worker processes; 1 runs serially (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786 (start it with "
                        "dask scheduler and dask worker ADDRESS)")
    p.add_argument("--scheduler-timeout", type=positive_float("s"), default=10.0,
                   help="time to wait for the scheduler, in s (default: 10)")
    p.add_argument("--seed", type=seed, default=0,
                   help="study seed; the same seed gives the same results on any executor (default: 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--trial-function", default=DEFAULT_TRIAL_FUNCTION, metavar="MODULE:FUNCTION",
                   help="the function run for each trial: another simulator, or a test double "
                        f"(default: {DEFAULT_TRIAL_FUNCTION})")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON")


def print_failures(study_dir: Path, limit: int = 10) -> None:
    """Print the failed trials of ``study_dir``, those that failed by themselves first."""
    from sharedsteer.studies.catalog import trials_frame

    runs = trials_frame(study_dir)
    failed = runs[runs["status"] == "failed"]
    # the trials that failed by themselves first; those a session skipped after them in one line
    skipped = failed["error"].fillna("").str.startswith("not run:")
    causes = failed[~skipped]
    for _, row in causes.head(limit).iterrows():
        print(f"  failed {row['run_id']}: {row['error']}")
    if len(causes) > limit:
        print(f"  ... and {len(causes) - limit} more (sharedsteer study status {study_dir} --json)")
    if skipped.any():
        print(f"  {int(skipped.sum())} more not run after a failure earlier in their session")
