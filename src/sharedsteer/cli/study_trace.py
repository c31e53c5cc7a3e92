"""``sharedsteer study trace DIR RUN_ID [--out FILE.csv] [--figure FILE.png]`` (see ``docs/studies.md``).

Added to the ``study`` verbs by :func:`sharedsteer.cli.study.register` through :func:`add_trace`.
"""

from __future__ import annotations

from pathlib import Path

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def _trace(args) -> int:
    from sharedsteer.analysis.figures import pyplot
    from sharedsteer.studies.trace import trace_figure, trace_trial

    res = trace_trial(args.dir, args.run_id)
    print(f"{res.run_id}: {len(res.frame)} driver steps traced")
    for o in res.obstacles:
        print(f"  obstacle {o['obstacle_index']}: {'hit' if o['hit'] else 'avoided'}")
    if res.reproduced:
        print("  the rerun reproduces the catalogued trial (hits and every metric)")
    else:
        why = "" if res.model_matches else " (the study was run by another model: another version or trial function)"
        print(f"  the rerun does NOT reproduce the catalogued trial{why}: the trace is of this code's model")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        res.frame.to_csv(out, index=False)
        print(f"wrote {out}")
    if args.figure:
        out = Path(args.figure)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig = trace_figure(res)
        fig.savefig(out, dpi=120)
        pyplot().close(fig)  # the command may be called in a loop from Python (main([...]))
        print(f"wrote {out}")
    return 0


def add_trace(commands) -> None:
    p = commands.add_parser(
        "trace", help="rerun one trial of a study with the synthetic participant's internal state recorded",
        description="Rerun RUN_ID of a study directory (after the participant's earlier trials when the study "
                    "carries participant state) with the driver model's internals recorded at every step: the "
                    "torque it made out, whether it goes along, its conviction, grip, arm impedance, setpoint, "
                    "intended path and the wheel angle it predicts the torque leads to. Says whether the rerun "
                    "reproduces the catalogued trial (docs/studies.md, 'Tracing a virtual participant').")
    p.add_argument("dir", metavar="DIR", help="study directory, e.g. the --out of sharedsteer study run ch3")
    p.add_argument("run_id", metavar="RUN_ID", help="a participant's trial, e.g. P05-T03 (runs.csv lists them)")
    p.add_argument("--out", metavar="FILE", help="write the trace as CSV (columns in docs/studies.md)")
    p.add_argument("--figure", metavar="FILE", help="write a figure of the trace (PNG or SVG by the suffix)")
    p.set_defaults(func=_trace)
