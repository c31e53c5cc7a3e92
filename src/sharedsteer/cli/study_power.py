"""``sharedsteer study power STUDY --sizes ... --replications R --out DIR`` (``docs/studies.md``).

Added to the ``study`` verbs by :func:`sharedsteer.cli.study.register` through :func:`add_power`.
"""

from __future__ import annotations

from sharedsteer.cli._common import DIMENSIONLESS, number_text, positive_int, print_json, real
from sharedsteer.cli._study_options import add_executor_options

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)


def _power(args) -> int:
    from sharedsteer.studies.power import parse_sizes, run_power

    res = run_power(args.study, args.out, sizes=parse_sizes(args.sizes), replications=args.replications,
                    alpha=args.alpha, seed=args.seed, pool_size=args.pool_size, workers=args.workers,
                    scheduler=args.scheduler, fresh=args.fresh, null=not args.no_null, null_scheme=args.null_scheme,
                    trial_function=args.trial_function, progress=not args.no_progress,
                    scheduler_timeout=args.scheduler_timeout, pool_dir=args.pool,
                    separated=args.separated, run_effect=args.run_effect)
    if args.json:
        print_json({"power_json": str(res.json), "html": str(res.html), "figure": str(res.figure),
                    "headline": res.headline(), "wall_s": res.data["wall_s"]})
        return 0
    d = res.data
    print(f"{d['study']}: power of {len(d['power'])} tests at {', '.join(map(str, d['sizes']))} {d['size_unit']} "
          f"({d['replications']} replications, {d['method']}) -> {res.json}, {res.html}")
    print("smallest size reaching 80 % / 90 % power (model terms):")
    for r in d["power"]:
        if r["kind"] == "test":
            s80, s90 = r["smallest_size_80"], r["smallest_size_90"]
            print(f"  {r['effect']}: {s80 if s80 is not None else '-'} / {s90 if s90 is not None else '-'}")
    anti = [r["effect"] for r in d["type1"] if r["anticonservative"]]
    if d["type1"]:
        print(f"type-I error: {len(anti)} of {len(d['type1'])} tests anti-conservative"
              + (f" (e.g. {anti[0]})" if anti else ""))
    print(res.headline())
    return 0


def add_power(commands) -> None:
    p = commands.add_parser(
        "power", help="power analysis: the chance of detecting each effect of the study's analysis at each size",
        description="Simulate a pool of synthetic participants once (resumable, on the executors of study run), "
                    "draw replicated studies from it with replacement (or simulate each from scratch with "
                    "--fresh), analyse each as study report does, and write power.json, power.html and "
                    "figures/power_curves.png: power per effect and size with 95 % Monte Carlo intervals, the "
                    "smallest sizes for 80 % and 90 % power, and the type-I error of each test on a null design.")
    p.add_argument("study", metavar="STUDY", help="ch2, ch3, or a study TOML file (docs/studies.md)")
    p.add_argument("--sizes", type=number_text(""), required=True,
                   help="participants per replicated study (per group for a between design), e.g. 6,11,16,24")
    p.add_argument("--replications", type=positive_int(), default=200, help="replicated studies per size (default: 200)")
    p.add_argument("--out", required=True, help="output directory (the pool, the fits and the results)")
    p.add_argument("--alpha", type=real(DIMENSIONLESS, low=0.0, high=1.0, low_open=True, high_open=True), default=0.05, help="significance level, dimensionless (default: 0.05)")
    p.add_argument("--pool-size", type=positive_int(), default=None,
                   help="participants in the pool, per group for a between design (default: max(64, largest size))")
    p.add_argument("--pool", default=None, metavar="DIR",
                   help="use this study directory (study run output of the same study) as the pool "
                        "instead of simulating one")
    p.add_argument("--fresh", action="store_true", help="simulate every replicated study from scratch")
    p.add_argument("--no-null", action="store_true", help="skip the null design (type-I error calibration)")
    p.add_argument("--null-scheme", default=None,
                   help="between design: the group the null design's two groups are drawn from "
                        "(default: the first condition with automation)")
    p.add_argument("--separated", choices=("lr", "fail"), default="lr",
                   help="a separated GLMM or Poisson fit (a cell without or with only hits): test it by likelihood "
                        "ratio (lr) or count it as a failed fit (fail) (default: lr)")
    p.add_argument("--run-effect", action="store_true",
                   help="also give the LMM and hit GLMM tests with a random intercept per run within each "
                        "participant (LMMs with Satterthwaite df; the correction where obstacles of one run are "
                        "correlated)")

    add_executor_options(p)
    p.set_defaults(func=_power)
