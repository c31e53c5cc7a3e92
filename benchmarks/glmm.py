"""Speed of one GLMM fit of a Chapter 2-sized data set (DESIGN.md target <= 0.1 s), as JSON.

The data: 11 participants x 3 shared schemes x 3 runs x 10 obstacles (6 no fault, 2 human fault,
2 automation fault) = 990 binary obstacle hits, drawn from a random-intercept logistic model
(chosen coefficients near the published hit rates of Table 2.2, sigma = 0.8 on the logit
scale), fitted as ``hit ~ scheme * fault + (1 | participant)`` by Laplace. Reported: the median
and minimum wall time of ``--repeats`` fits after one warm-up fit (which loads the compiled
kernel), and, where ``Rscript`` with lme4 is installed, ``lme4::glmer`` (nAGQ = 1) on the same
rows in the same run: its median fit time measured inside R (the R start-up is excluded), and
the largest difference of the fixed effects.

With ``--run-effect`` every run also gets its own logit offset (SD 0.6, drawn from a separate
stream, so the participants and hits of the default data are unchanged) and the model is
``hit ~ scheme * fault + (1 | participant) + (1 | participant:run)`` (``fit_glmm_binomial(...,
nested="run")``, Laplace; lme4 the same formula); ``--runs-per-scheme 5`` gives 15 runs per
participant (1650 rows). Target with the run effect: 2 s.

Usage: .venv/bin/python benchmarks/glmm.py [--repeats 7] [--seed 1] [--run-effect] [--runs-per-scheme 3]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_S = 0.1
TARGET_RUN_EFFECT_S = 2.0

R_SCRIPT = r"""
suppressMessages(library(lme4))
args <- commandArgs(trailingOnly = TRUE)
d <- read.csv(args[1])
d$scheme <- factor(d$scheme, levels = c("active_safety", "hsc", "autopilot"))
d$fault <- factor(d$fault, levels = c("none", "human", "automation"))
n <- as.integer(args[2])
walls <- c()
for (i in seq_len(n + 1)) {
  t <- proc.time()[["elapsed"]]
  m <- suppressWarnings(glmer(as.formula(args[3]), data = d, family = binomial, nAGQ = 1))
  if (i > 1) walls <- c(walls, proc.time()[["elapsed"]] - t)
}
cat(sprintf("wall %.6f\n", median(walls)))
cat(sprintf("min %.6f\n", min(walls)))
cat(sprintf("fe %s\n", paste(sprintf("%.10g", fixef(m)), collapse = " ")))
"""


def chapter2_hits(seed: int = 1, *, run_sd: float = 0.0, runs_per_scheme: int = 3):
    """990 obstacle rows of a simulated Chapter 2 study (see the module docstring); with
    ``run_sd`` > 0 a logit offset per run (its own stream), ``runs_per_scheme`` runs of each
    scheme per participant."""
    import pandas as pd
    from scipy import special

    rng = np.random.default_rng(seed)
    scheme_logit = {"active_safety": 0.0, "hsc": -0.3, "autopilot": 0.3}  # chosen
    fault_logit = {"none": -2.5, "human": -1.0, "automation": -1.5}  # chosen: ~7 %, 27 %, 18 % hits
    intercepts = rng.normal(0.0, 0.8, 11)
    run_rng = np.random.default_rng([seed, 1])
    rows = []
    for p in range(11):
        for s in scheme_logit:
            for run in range(runs_per_scheme):
                offset = run_rng.normal(0.0, run_sd) if run_sd > 0 else 0.0
                for f in ["none"] * 6 + ["human"] * 2 + ["automation"] * 2:
                    eta = scheme_logit[s] + fault_logit[f] + intercepts[p] + offset
                    rows.append({"participant": f"P{p + 1:02d}", "scheme": s, "fault": f, "run": f"{s}-{run}",
                                 "hit": int(rng.random() < special.expit(eta))})
    return pd.DataFrame(rows)


def ours(data, repeats: int, nested: str | None = None) -> dict:
    from sharedsteer.analysis.stats import fit_glmm_binomial

    levels = {"scheme": ["active_safety", "hsc", "autopilot"], "fault": ["none", "human", "automation"]}
    t = time.perf_counter()
    fit = fit_glmm_binomial(data, "hit ~ scheme * fault", "participant", levels=levels, nested=nested)
    first = time.perf_counter() - t
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        fit = fit_glmm_binomial(data, "hit ~ scheme * fault", "participant", levels=levels, nested=nested)
        walls.append(time.perf_counter() - t)
    return {"wall_s_median": statistics.median(walls), "wall_s_min": min(walls), "first_fit_s": first,
            "repeats": repeats, "loglik": fit.loglik, "fixed_effects": fit.params.tolist(),
            "random_effects": fit.random_effects, "converged": fit.converged}


def lme4(data, repeats: int, formula: str) -> dict | None:
    rscript = shutil.which("Rscript")
    if rscript is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        csv = Path(d) / "hits.csv"
        script = Path(d) / "fit.R"
        data.to_csv(csv, index=False)
        script.write_text(R_SCRIPT)
        out = subprocess.run([rscript, str(script), str(csv), str(repeats), formula], capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "Rscript failed"}
    vals = dict(line.split(" ", 1) for line in out.stdout.strip().splitlines())
    return {"wall_s_median": float(vals["wall"]), "wall_s_min": float(vals["min"]), "repeats": repeats,
            "fixed_effects": [float(v) for v in vals["fe"].split()]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--run-effect", action="store_true",
                    help="a logit offset per run in the data and a random intercept per run in the model")
    ap.add_argument("--runs-per-scheme", type=int, default=3)
    args = ap.parse_args()
    data = chapter2_hits(args.seed, run_sd=0.6 if args.run_effect else 0.0, runs_per_scheme=args.runs_per_scheme)
    formula = "hit ~ scheme * fault + (1 | participant)" + (" + (1 | participant:run)" if args.run_effect else "")
    target = TARGET_RUN_EFFECT_S if args.run_effect else TARGET_S
    res = {"benchmark": "glmm_fit_chapter2" + ("_run_effect" if args.run_effect else ""), "n_obs": len(data),
           "participants": 11, "runs_per_participant": 3 * args.runs_per_scheme,
           "formula": formula, "method": "laplace", "target_wall_s": target,
           "sharedsteer": ours(data, args.repeats, "run" if args.run_effect else None)}
    res["meets_target"] = res["sharedsteer"]["wall_s_median"] <= target
    ref = lme4(data, args.repeats, formula)
    if ref is not None:
        res["lme4"] = ref
        if "fixed_effects" in ref:
            res["max_abs_fixed_effect_difference_vs_lme4"] = float(np.max(np.abs(
                np.subtract(res["sharedsteer"]["fixed_effects"], ref["fixed_effects"]))))
            res["speedup_vs_lme4"] = ref["wall_s_median"] / res["sharedsteer"]["wall_s_median"]
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
