"""``sharedsteer scenario run`` (formerly ``sharedsteer simulate``) and ``sharedsteer demo``.

``demo`` stays a top-level command: it is the application's entry point, the one command a
newcomer runs first (``make demo``), not an operation on a noun. ``scenario run`` is registered by
:mod:`sharedsteer.cli.scenario` through :func:`add_run`.
"""

from __future__ import annotations

from pathlib import Path

from sharedsteer.cli._common import existing_file, positive_float, positive_int, print_json, seed
from sharedsteer.schemes.ids import SCHEME_IDS

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def _simulate(args) -> int:
    from sharedsteer.scenarios.run import build_run
    from sharedsteer.sim.log import read_log, summarize

    run = build_run(args.scenario, scheme=args.scheme, seed=args.seed, out=args.out, duration=args.duration,
                    steering_input=args.steering_input, driver=args.driver)
    res = run.run()
    summary = summarize(read_log(args.out))
    summary.update({"log": str(args.out), "message": res.message, "wall_time": res.wall_time})
    if args.json:
        print_json(summary)
    else:
        print(f"{res.status}: {res.message} at t = {res.time:.2f} s ({res.wall_time:.2f} s wall)")
        rate = summary["sample_rate"]
        print(f"log: {args.out} ({summary['samples']} samples" + (f" at {rate:.0f} Hz)" if rate else ")"))
        if "rms_lateral_offset" in summary:
            print(f"lateral offset: RMS {summary['rms_lateral_offset']:.3f} m, "
                  f"max {summary['max_abs_lateral_offset']:.3f} m")
    return 0 if res.success else 1


def _demo(args) -> int:
    from sharedsteer.scenarios.run import build_run
    from sharedsteer.sim.log import read_log, summarize
    from sharedsteer.studies.published import published_hits
    from sharedsteer.studies.runner import run_study

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "ch2_manual.parquet"
    print("sharedsteer demo")
    print("1. One run: a synthetic driver steers the HMMWV around the 850 m Chapter 2 track at 10 m/s")
    print("   (manual control, ten visible obstacles, 1 kHz physics, 100 Hz log)")
    res = build_run("ch2", scheme="manual", seed=args.seed, out=log).run()
    s = summarize(read_log(log))
    print(f"   {res.status}: {res.message} at t = {res.time:.1f} s, {res.wall_time:.2f} s wall")
    print(f"   distance {s['distance_along_road']:.1f} m, RMS lateral offset {s['rms_lateral_offset']:.3f} m, "
          f"largest steering angle {s['max_abs_steering_angle']:.3f} rad")
    print(f"   log: {log}  (inspect: sharedsteer log info {log})")
    print(f"2. A reduced virtual Chapter 2 study: {args.participants} synthetic participant(s), every condition "
          "(three runs each, two human and two automation faults per run) and the Automatic baseline")
    study_dir = out / "ch2_study"
    if study_dir.exists():
        # the demo shows what this code does: a study left by an earlier version is not resumed
        import shutil

        shutil.rmtree(study_dir)
    result = run_study("ch2", study_dir, participants=args.participants, seed=args.seed,
                       workers=args.workers, progress=not args.no_progress)
    cells = result.summary["conditions"]
    print("   obstacle hits, virtual (published Tables 2.2-2.3):")
    levels = ("none", "human", "automation")
    print("   " + "scheme".ljust(15) + "".join(f"{lv:>22}" for lv in levels))
    for scheme in dict.fromkeys(c["scheme"] for c in cells):
        row = []
        for lv in levels:
            c = next((c for c in cells if c["scheme"] == scheme and c["fault"] == lv), None)
            pub = published_hits(2, scheme, lv)
            v = "-" if c is None else f"{c['hits']}/{c['obstacles']}"
            p = "" if pub is None else f" ({100.0 * pub[0] / pub[1]:.0f}%)"
            vp = "" if c is None or not c["obstacles"] else f" {100.0 * c['hits'] / c['obstacles']:.0f}%"
            row.append(f"{v}{vp}{p}")
        print("   " + scheme.ljust(15) + "".join(f"{r:>22}" for r in row))
    print(f"   study directory: {result.study_dir} (summary.json, obstacles.csv, runs.csv, study.sqlite, logs/)")
    from sharedsteer.studies.report import build_report
    from sharedsteer.studies.power import run_power

    # a small power run on the demo's own participants as the pool (no new simulation); its
    # power/ directory is shown by the report below
    power = run_power("ch2", result.study_dir / "power", sizes=[11], replications=10, seed=args.seed,
                      pool_dir=result.study_dir, null=False, workers=args.workers, progress=False)
    report = build_report(result.study_dir, out / "ch2_report.html")
    print(f"3. Report with the tables, statistics and figures of 2.3: {report.html}")
    print("   Where the full virtual replication agrees with the published study, where it does not, "
          "and why: docs/virtual-studies.md.")
    print(f"4. Power with 11 participants resampled from the demo's {power.data['pool']['participants']} "
          f"(illustrative; a real run simulates a pool of 64: docs/studies.md): {power.headline()}")
    return 0 if res.success and not result.failed else 1


def add_run(commands) -> None:
    """Add ``run`` (one virtual run of a scenario) to the verbs ``commands``."""
    p = commands.add_parser(
        "run", help="run one scenario with a synthetic driver and write its Parquet log",
        description="Run one scenario with a scheme and write the run log (Parquet, 100 Hz, SI units).")
    p.add_argument("--scenario", default="ch2", help="ch2, ch3, or a scenario TOML file (docs/scenarios.md)")
    p.add_argument("--scheme", default="manual", choices=SCHEME_IDS, help="control-sharing scheme")
    p.add_argument("--driver", default="synthetic", choices=("synthetic", "two_point", "none"),
                   help="who is at the wheel: the synthetic driver model, the plain two-point path "
                        "follower, or nobody (hands off)")
    p.add_argument("--seed", type=seed, default=0, help="run seed (same seed, same log)")
    p.add_argument("--duration", type=positive_float("s"), default=None, help="override the scenario duration (s; default: the scenario's)")
    p.add_argument("--steering-input", type=existing_file, default=None,
                   help="CSV with time (s) and steering_angle (rad, steering wheel) imposed open loop")
    p.add_argument("--out", required=True, help="output run log, FILE.parquet")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_simulate)


def register(sub) -> None:
    d = sub.add_parser("demo", help="the main job: one run and a reduced virtual Chapter 2 study (used by make demo)")
    d.add_argument("--out", default="out/demo", metavar="DIR", help="output folder")
    d.add_argument("--seed", type=seed, default=0, help="seed of the run and the study")
    d.add_argument("--participants", type=positive_int(), default=1, help="synthetic participants of the reduced study")
    d.add_argument("--workers", type=positive_int(), default=None, help="worker processes (default: all cores)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.set_defaults(func=_demo)
