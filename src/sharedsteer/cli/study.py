"""``sharedsteer study VERB``: virtual studies and study directories (see ``docs/studies.md``).

``run`` and ``status`` are defined here; the other verbs in their own modules, each adding itself
to the ``study`` verbs through one function called from :func:`register`: ``report``
(:mod:`~sharedsteer.cli.study_report`), ``validate`` (:mod:`~sharedsteer.cli.study_validate`),
``power`` (:mod:`~sharedsteer.cli.study_power`), ``trace`` (:mod:`~sharedsteer.cli.study_trace`), ``sweep`` (:mod:`~sharedsteer.cli.sweep`,
formerly the top-level ``sharedsteer sweep``) and ``session`` (:mod:`~sharedsteer.cli.session`,
formerly ``sharedsteer session``: a study with real participants).
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

from sharedsteer.cli._commands import add_verbs, deprecated_alias
from sharedsteer.cli._common import positive_int, print_json
from sharedsteer.cli._study_options import add_executor_options, one_line_io_errors, print_failures
from sharedsteer.cli.session import add_session
from sharedsteer.cli.study_power import add_power
from sharedsteer.cli.study_report import add_report
from sharedsteer.cli.study_trace import add_trace
from sharedsteer.cli.study_validate import add_validate
from sharedsteer.cli.sweep import add_sweep

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def _print_outcome(res, name: str) -> None:
    from sharedsteer.studies.summary import hit_table

    print(f"{name}: {res.planned} trials; this run completed {len(res.completed)}, failed {len(res.failed)}, "
          f"skipped {len(res.skipped)} already completed -> {res.study_dir}")
    if res.summary.get("conditions"):
        print("obstacle hits (hits/obstacles):")
        print(hit_table(res.summary))


def _run(args) -> int:
    from sharedsteer.studies.protocol import load_study
    from sharedsteer.studies.runner import run_study

    definition = load_study(args.study)
    res = run_study(definition, args.out, participants=args.participants, seed=args.seed, workers=args.workers,
                    scheduler=args.scheduler, trial_function=args.trial_function, progress=not args.no_progress,
                    include_training=args.include_training, scheduler_timeout=args.scheduler_timeout,
                    sessions=args.sessions)
    if args.json:
        print_json({"study_dir": str(res.study_dir), "planned": res.planned, "completed": list(res.completed),
                    "failed": list(res.failed), "skipped": len(res.skipped), "summary": res.summary})
    else:
        _print_outcome(res, definition.name)
        if res.failed:
            print_failures(res.study_dir)
            print("rerun the same command to retry the failed trials (completed ones are skipped)")
    return 1 if res.failed else 0


def _status(args) -> int:
    from sharedsteer.studies.catalog import connect, read_identity, trials_frame, verified_status
    from sharedsteer.studies.summary import hit_table

    study_dir = Path(args.dir)
    conn = connect(study_dir)
    try:
        identity = read_identity(conn)
    finally:
        conn.close()
    state = verified_status(study_dir)  # every completed trial's log checked against the catalog
    counts, bad, runner = state["counts"], state["bad"], state["runner"]
    runs = trials_frame(study_dir)
    summary_path = study_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    if args.json:
        failed = runs[runs["status"] == "failed"][["run_id", "error"]].to_dict("records")
        print_json({"study": identity.get("study"), "seed": identity.get("seed"),
                    "participants": identity.get("participants"), "trials": counts,
                    "bad": [{"run_id": r, "reason": why} for r, why in sorted(bad.items())],
                    "runner": None if runner is None else {"pid": runner.pid, "host": runner.host,
                                                           "started": runner.started},
                    "interrupted": state["interrupted"],
                    "by_kind": runs.groupby(["kind", "status"]).size().unstack(fill_value=0).to_dict("index"),
                    "failed": failed, "summary": summary})
        return 0
    total = sum(counts.values())
    print(f"{identity.get('study')} (seed {identity.get('seed')}, {identity.get('participants')} participants): "
          f"{total} trials: " + ", ".join(f"{counts[s]} {s}" for s in counts))
    print(f"  runner: {runner.describe()}" if runner is not None else "  runner: none")
    if state["interrupted"]:
        print(f"  {state['interrupted']} trials were left running by a runner that is gone; counted pending "
              f"(rerun to continue)")
    for kind, group in runs.groupby("kind"):
        done = int((group["status"] == "completed").sum() - sum(r in bad for r in group["run_id"]))
        print(f"  {kind}: {done}/{len(group)} completed")
    for run_id, why in sorted(bad.items())[:10]:
        print(f"  bad {run_id}: {why}")
    if bad:
        print(f"  {len(bad)} completed trials have a bad log; they are not counted and run again on the next "
              f"`study run`")
    print_failures(study_dir)
    if summary and summary.get("conditions"):
        print("obstacle hits (hits/obstacles):")
        print(hit_table(summary))
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "study", help="run a virtual study (ch2, ch3 or a study file) and inspect study directories",
        description="Run the trials of a study protocol serially, in a local process pool or on a Dask "
                    "cluster; the study directory holds the logs, a SQLite catalog and summaries.")
    commands = add_verbs(p, "study_command")

    r = commands.add_parser(
        "run", help="run (or resume) a study into a directory",
        description="Run a study; rerunning into the same --out skips the completed trials and retries the "
                    "failed ones. Prints a table of obstacle hits at the end.")
    r.add_argument("study", metavar="STUDY", help="ch2, ch3, or a study TOML file (docs/studies.md)")
    r.add_argument("--out", required=True, help="study directory")
    r.add_argument("--participants", type=positive_int(), default=None,
                   help="number of participants (default: the study's)")
    r.add_argument("--include-training", action="store_true", help="also run the training trials")
    r.add_argument("--no-sessions", dest="sessions", action="store_const", const=False, default=None,
                   help="run every trial on its own instead of each participant's trials in order with "
                        "its state carried (the study's [session] carry_state)")
    add_executor_options(r)
    r.set_defaults(func=one_line_io_errors(_run))

    s = commands.add_parser("status", help="trial counts, failures and hits of a study directory",
                            description="Read a study directory's catalog (also while the study runs).")
    s.add_argument("dir", metavar="DIR", help="study directory")
    s.add_argument("--json", action="store_true", help="print as JSON")
    s.set_defaults(func=_status)


    add_report(commands)
    add_validate(commands)
    add_trace(commands)
    add_power(commands)
    add_sweep(commands)
    add_session(commands)
    deprecated_alias(sub, add_sweep, "sweep", "study sweep")
    deprecated_alias(sub, add_session, "session", "study session")


def study_commands(sub) -> argparse._SubParsersAction:
    """Deprecated (removed in 0.3): the ``study`` verbs of the top-level ``sub``.

    The verbs are now added by :func:`register` itself, each through its module's ``add_*``
    function; this finds them for code written against the old hook.
    """
    warnings.warn("sharedsteer.cli.study.study_commands is deprecated: add a study verb from "
                  "sharedsteer.cli.study.register (removed in 0.3)", DeprecationWarning, stacklevel=2)
    parser = sub.choices.get("study")
    if parser is None:
        raise RuntimeError("the study command is not registered yet; call sharedsteer.cli.study.register first")
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
