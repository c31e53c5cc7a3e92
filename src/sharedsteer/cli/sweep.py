"""``sharedsteer study sweep`` (formerly ``sharedsteer sweep``): hit rate against automation authority
(spec Fig. 3.1) over a grid. Added to the ``study`` verbs by :func:`sharedsteer.cli.study.register`
through :func:`add_sweep`."""

from __future__ import annotations

from sharedsteer.cli._common import number_text, positive_int, print_json
from sharedsteer.cli._study_options import add_executor_options, one_line_io_errors, print_failures

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def _sweep(args) -> int:
    from sharedsteer.studies.sweep import run_sweep

    res = run_sweep(args.parameter, args.values, args.behaviors, args.participants, args.out, seed=args.seed,
                    repetitions=args.repetitions, study=args.study, workers=args.workers, scheduler=args.scheduler,
                    trial_function=args.trial_function, progress=not args.no_progress,
                    scheduler_timeout=args.scheduler_timeout, coupled_scheme=args.coupled_scheme)
    if args.json:
        print_json({"sweep_dir": str(res.run.study_dir), "rows": res.rows, "csv": str(res.csv),
                    "figure": str(res.figure), "completed": len(res.run.completed), "failed": list(res.run.failed),
                    "skipped": len(res.run.skipped)})
    else:
        print(f"sweep {args.parameter}: {res.run.planned} trials; this run completed {len(res.run.completed)}, "
              f"failed {len(res.run.failed)}, skipped {len(res.run.skipped)} already completed")
        width = max(len(r["value"]) for r in res.rows)
        print(f"{'value'.ljust(width)}  behavior     hits/obstacles  hit rate")
        for r in res.rows:
            rate = "-" if r["hit_rate"] is None else f"{100.0 * r['hit_rate']:.1f}%"
            print(f"{r['value'].ljust(width)}  {r['behavior'].ljust(11)}  "
                  f"{(str(r['hits']) + '/' + str(r['obstacles'])).ljust(14)}  {rate}")
        print(f"table: {res.csv}\nfigure: {res.figure}")
        if res.run.failed:
            print_failures(res.run.study_dir)
            print("rerun the same command to retry the failed trials (completed ones are skipped)")
    return 1 if res.run.failed else 0


def add_sweep(commands) -> None:

    p = commands.add_parser(
        "sweep", help="hit rate against automation authority over a parameter grid (Fig. 3.1)",
        description="Run Chapter 3 evasions for every value of a scheme parameter and every automation "
                    "behavior; writes sweep.csv (value, behavior, obstacles, hits, hit_rate) and sweep.png "
                    "into --out. The value 'decoupled' runs the decoupled scheme. Resumable like a study.")
    p.add_argument("--parameter", default="automation_stiffness",
                   help="scheme parameter to sweep (default: automation_stiffness, in N m/rad)")
    p.add_argument("--values", type=number_text("N m/rad"), default="0,2,6,12,18.46,decoupled",
                   help="comma-separated values of --parameter in its unit (N m/rad for automation_stiffness), "
                        "or 'decoupled' (default: 0,2,6,12,18.46,decoupled)")
    p.add_argument("--behaviors", default="intended,idle,adversarial", help="automation behaviors (default: intended,idle,adversarial)")
    p.add_argument("--participants", type=positive_int(), default=16,
                   help="synthetic participants per value and behavior (default: 16)")
    p.add_argument("--repetitions", type=positive_int(), default=1,
                   help="trials per participant, value and behavior (default: 1)")
    p.add_argument("--study", default="ch3", help="study whose obstacles and placement are used (default: ch3)")
    p.add_argument("--coupled-scheme", default="coupled_low",
                   help="scheme of the numeric values, its automation impedance replaced by the value "
                        "(default: coupled_low)")
    p.add_argument("--out", required=True, help="sweep directory")
    add_executor_options(p)
    p.set_defaults(func=one_line_io_errors(_sweep))
