"""Regenerate the trace figure of docs/virtual-studies.md from a small virtual Chapter 3 study.

Runs the built-in ``ch3`` study with 4 synthetic participants (one per evasion scheme, seed 0,
about half a minute on 2 cores) into a temporary directory, traces the Coupled Low
participant's intended-automation trial with the largest peak driver torque
(``sharedsteer.studies.trace``) and writes ``trace_coupled_low.png`` here (100 dpi).

    .venv/bin/python docs/figures/make_trace_figures.py [--participants 4] [--keep DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=4, help="participants of the study (default 4)")
    ap.add_argument("--keep", metavar="DIR", help="run the study into DIR and keep it (default: a temporary one)")
    args = ap.parse_args(argv)

    import pandas as pd

    from sharedsteer.analysis.figures import pyplot
    from sharedsteer.studies.runner import run_study
    from sharedsteer.studies.trace import trace_figure, trace_trial

    with tempfile.TemporaryDirectory() as tmp:
        study = Path(args.keep or tmp)
        run_study("ch3", study, participants=args.participants, seed=0, workers=2, progress=False)
        rows = pd.read_csv(study / "obstacles.csv")
        cl = rows[(rows.scheme == "coupled_low") & (rows.automation_behavior == "intended")]
        run_id = cl.loc[cl.peak_driver_torque.idxmax(), "run_id"]
        res = trace_trial(study, run_id)
        fig = trace_figure(res)
        out = HERE / "trace_coupled_low.png"
        fig.savefig(out, dpi=100)
        pyplot().close(fig)
        print(f"{run_id}: reproduced {res.reproduced}; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
