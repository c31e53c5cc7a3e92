"""``sharedsteer rackforce ...``: rack force estimation, decomposition, comparison, C export, CAN input."""

from __future__ import annotations

from sharedsteer.cli._commands import add_verbs
from sharedsteer.cli._common import integer, positive_float, positive_int

from pathlib import Path

import numpy as np

from sharedsteer.cli._common import existing_file, positive_float, print_json, read_csv
from sharedsteer.errors import InputError

# lazy imports: a command imports what it runs when it runs, so that `sharedsteer --help` starts in
# 0.4 s instead of the 11 s of importing every command's code (docs/architecture.md)

_MODELS = ("linear", "brush", "rigid_ring")


def register(subparsers) -> None:
    p = subparsers.add_parser("rackforce", help="rack force estimation on uneven roads (spec ch. 4)",
                              description="Rack force estimators LT/BT/RR (spec 4.3), decomposition "
                              "(eq. 4.18-4.20), NRMSE (eq. 4.21), targeted compensation, C export. "
                              "SI units, radians.")
    sub = add_verbs(p, "rackforce_command")

    def common(q):
        q.add_argument("--model", required=True, choices=_MODELS, help="tire model of the estimator")
        q.add_argument("--input", required=True, type=existing_file,
                       help="CSV with time (s), steering_angle (road wheel, "
                       "rad), speed (m/s), lateral_slope (rad); optional longitudinal_slope (rad), "
                       "station (m, front axle)")
        q.add_argument("--out", required=True, help="output CSV (inputs repeated, estimates added)")
        q.add_argument("--cleats", type=existing_file,
                       help="CSV with station (m), height (m), length (m), angle (rad); rigid_ring only")
        q.add_argument("--vehicle", default="midsize_suv", help="vehicle set (default midsize_suv)")
        q.add_argument("--tire", help=".tir file for the rigid ring model (default: TVD 205/60R15)")
        q.add_argument("--json", action="store_true", help="print a JSON summary")

    q = sub.add_parser("estimate", help="estimate rack force from steering, speed and road profile")
    common(q)
    q.set_defaults(func=_estimate)
    q = sub.add_parser("decompose", help="rack force and its steering, road and residual components")
    common(q)
    q.set_defaults(func=_decompose)

    q = sub.add_parser("compare", help="NRMSE (eq. 4.21, percent) of estimates against a reference")
    q.add_argument("--input", required=True, nargs="+", type=existing_file, help="one or more CSV files")
    q.add_argument("--reference", required=True, help="column of the reference (e.g. measured) rack force")
    q.add_argument("--estimates", required=True, help="comma-separated estimate columns")
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")
    q.set_defaults(func=_compare)

    q = sub.add_parser("replica", help="write the synthetic input of Experiment 1, 2 or 3 (spec 4.4.1)")
    q.add_argument("--experiment", required=True, choices=("1", "2", "3"))
    q.add_argument("--out", required=True, help="input CSV to write")
    q.add_argument("--cleats-out", help="cleat CSV to write (experiment 3)")
    q.add_argument("--vehicle", default="midsize_suv")
    q.set_defaults(func=_replica)

    q = sub.add_parser("compensate", help="targeted compensation torque from a decomposed CSV (4.3.5, 6.3.4)")
    q.add_argument("--input", required=True, type=existing_file, help="CSV written by 'rackforce decompose'")
    q.add_argument("--out", required=True)
    q.add_argument("--preset", default="comfort", help="gain preset (see docs/rack-force.md)")
    q.add_argument("--vehicle", default="midsize_suv")
    q.set_defaults(func=_compensate)

    q = sub.add_parser("export-c", help="write dependency-free C99 source of the LT/BT/RR estimator step "
                       "(RR: with the enveloping over a cleat table set at run time, rf_set_cleats)")
    q.add_argument("--model", required=True, choices=("linear", "brush", "rigid_ring"))
    q.add_argument("--vehicle", default="midsize_suv")
    q.add_argument("--out", help="C file to write (default: print)")
    q.set_defaults(func=_export_c)

    q = sub.add_parser("from-can", help="convert a CAN log (BLF, ASC, CSV) to estimator input CSV")
    q.add_argument("--log", required=True, type=existing_file, help="CAN log file (.blf, .asc or python-can .csv)")
    q.add_argument("--dbc", required=True, type=existing_file, help="DBC file decoding the frames")
    q.add_argument("--mapping", required=True, type=existing_file,
                   help="JSON mapping signals to columns (docs/rack-force.md)")
    q.add_argument("--out", required=True, help="estimator input CSV")
    q.add_argument("--cleats-out", help="write cleat onsets detected from acceleration impulses")
    q.add_argument("--rate", type=positive_float("Hz", high=1e5), default=250.0,
                   help="output sample rate (Hz), (0, 1e5], default 250")
    q.set_defaults(func=_from_can)

    q = sub.add_parser("live", help="run an estimator on a live CAN bus: decode inputs, publish estimates",
                       description="Listen on a CAN bus (python-can), decode the input frames with a DBC "
                       "and a JSON mapping, step the estimator on every trigger frame and send the "
                       "estimate frame (docs/rack-force.md, 'Live CAN'). Stops after --duration, "
                       "--max-estimates or Ctrl-C and prints the counters and latencies.")
    q.add_argument("--interface", default="socketcan",
                   help="python-can interface (default socketcan; virtual for an in-process test bus)")
    q.add_argument("--channel", required=True, help="bus channel, e.g. can0 or vcan0")
    q.add_argument("--bitrate", type=integer(1, unit="bit/s"), default=None, help="bit rate in bit/s where the interface sets it (default: the interface's)")
    q.add_argument("--dbc", required=True, help="DBC file with the input messages and the estimate message")
    q.add_argument("--mapping", required=True, help="JSON mapping with 'estimate' (and optional 'trigger')")
    q.add_argument("--model", default="brush", choices=_MODELS, help="tire model of the estimator (default brush)")
    q.add_argument("--vehicle", default="midsize_suv", help="vehicle set (default midsize_suv)")
    q.add_argument("--tire", help=".tir file for the rigid ring model (default: TVD 205/60R15)")
    q.add_argument("--duration", type=positive_float("s"), default=None, metavar="SECONDS", help="stop after this wall time in s (default: run until Ctrl-C)")
    q.add_argument("--max-estimates", type=positive_int(), default=None, metavar="N", help="stop after N estimates (default: no limit)")
    q.add_argument("--out", help="CSV of every estimate: time, inputs (SI) and outputs")
    q.add_argument("--realtime-priority", action="store_true",
                   help="ask for SCHED_FIFO 10 once the estimator is compiled (root or CAP_SYS_NICE)")
    q.add_argument("--json", action="store_true", help="print the counters and latencies as JSON")
    q.set_defaults(func=_live)


def _read_inputs(path):
    from sharedsteer.rackforce import INPUT_COLUMNS, OPTIONAL_INPUT_COLUMNS

    df = read_csv(path, INPUT_COLUMNS, optional=OPTIONAL_INPUT_COLUMNS)
    return df, {c: df[c].to_numpy(dtype=float) for c in INPUT_COLUMNS + OPTIONAL_INPUT_COLUMNS
                if c in df.columns}


def read_cleats(path):
    """Cleats from a CSV with station, height, length, angle columns (as dicts)."""
    df = read_csv(path, ("station", "height", "length", "angle"), time_column=None)
    return [dict(station=r.station, height=r.height, length=r.length, angle=r.angle)
            for r in df.itertuples(index=False)]


def _options(args):
    if args.cleats and args.model != "rigid_ring":
        # the LT and BT estimators have a point contact (spec 4.3.1-4.3.2): cleats would be ignored
        raise InputError(f"--cleats acts only on --model rigid_ring (the road enveloping of spec 4.3.3); the "
                         f"{args.model} estimator has a point contact and would ignore {args.cleats}: drop "
                         f"--cleats or use --model rigid_ring")
    return dict(vehicle=args.vehicle, tire=args.tire,
                cleats=read_cleats(args.cleats) if args.cleats else None)


def _write(df, result, out, extra):

    out_df = df.copy()
    for name in extra:
        out_df[name] = result[name]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    out_df.to_csv(out, index=False, float_format="%.17g")
    return out_df


def _summary(args, result, names):
    return {"model": args.model, "input": args.input, "out": args.out, "samples": int(result["time"].size),
            **{f"{n}_range": [float(np.min(result[n])), float(np.max(result[n]))] for n in names}}


def _estimate(args):
    from sharedsteer.rackforce import OUTPUT_COLUMNS, RIGID_RING_COLUMNS, estimate

    df, inputs = _read_inputs(args.input)
    res = estimate(args.model, inputs, **_options(args))
    names = OUTPUT_COLUMNS + (RIGID_RING_COLUMNS if args.model == "rigid_ring" else ())
    _write(df, res, args.out, names)
    if args.json:
        print_json(_summary(args, res, ("rack_force",)))
    return 0


def _decompose(args):
    from sharedsteer.rackforce import OUTPUT_COLUMNS, RIGID_RING_COLUMNS, decompose, nrmse_percent

    df, inputs = _read_inputs(args.input)
    res = decompose(args.model, inputs, **_options(args))
    names = OUTPUT_COLUMNS + (RIGID_RING_COLUMNS if args.model == "rigid_ring" else ()) + (
        "rack_force_steering", "rack_force_road", "rack_force_residual")
    _write(df, res, args.out, names)
    if args.json:
        s = _summary(args, res, ("rack_force", "rack_force_steering", "rack_force_road", "rack_force_residual"))
        if np.ptp(res["rack_force"]) > 0:
            s["nrmse_sum_of_components_percent"] = nrmse_percent(
                res["rack_force"], res["rack_force_steering"] + res["rack_force_road"])
        print_json(s)
    return 0


def _compare(args):
    from sharedsteer.rackforce import nrmse_percent

    estimates = [c.strip() for c in args.estimates.split(",") if c.strip()]
    if not estimates:
        raise InputError("--estimates needs at least one column name, e.g. --estimates rack_force")
    table = {}
    for path in args.input:
        df = read_csv(path, [args.reference] + estimates, time_column=None)
        ref = df[args.reference].to_numpy()
        table[path] = {c: nrmse_percent(ref, df[c].to_numpy()) for c in estimates}
    if args.json:
        if len(args.input) == 1:
            print_json({"reference": args.reference, "nrmse_percent": table[args.input[0]]})
        else:
            print_json({"reference": args.reference, "nrmse_percent": table})
        return 0
    # Table 4.1 layout: one row per estimate, one column per file
    names = [Path(p).stem for p in args.input]
    width = max(len(e) for e in estimates + ["Estimator/File"])
    print(f"{'Estimator/File':<{width}}  " + "  ".join(f"{n:>12s}" for n in names))
    for e in estimates:
        print(f"{e:<{width}}  " + "  ".join(f"{table[p][e]:>11.2f}%" for p in args.input))
    return 0


def _replica(args):
    import pandas as pd

    from sharedsteer.rackforce.replicas import EXPERIMENTS

    inputs, cleats = EXPERIMENTS[args.experiment](args.vehicle)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(inputs).to_csv(args.out, index=False, float_format="%.17g")
    if args.cleats_out:
        pd.DataFrame(cleats, columns=["station", "height", "length", "angle"]).to_csv(
            args.cleats_out, index=False)
    elif cleats:
        raise InputError(f"experiment {args.experiment} has cleats; give --cleats-out FILE to write them")
    return 0


def _compensate(args):
    from sharedsteer.rackforce.compensation import compensation_torque, get_preset
    from sharedsteer.rackforce.estimators import resolve_vehicle

    cols = ("rack_force", "rack_force_steering", "rack_force_road", "rack_force_residual")
    df = read_csv(args.input, cols)
    gains = get_preset(args.preset)
    out = compensation_torque({c: df[c].to_numpy() for c in cols}, gains, resolve_vehicle(args.vehicle))
    for k, v in out.items():
        df[k] = v
    df.to_csv(args.out, index=False, float_format="%.17g")
    return 0


def _export_c(args):
    from sharedsteer.rackforce.export_c import c_source

    src = c_source(args.model, vehicle=args.vehicle)
    if args.out:
        Path(args.out).write_text(src)
    else:
        print(src, end="")
    return 0


def _from_can(args):
    import pandas as pd

    from sharedsteer.rackforce.can_input import detect_cleat_onsets, read_can_log, read_mapping

    mapping = read_mapping(args.mapping)
    inputs = read_can_log(args.log, args.dbc, mapping, rate_hz=args.rate)
    pd.DataFrame(inputs).to_csv(args.out, index=False, float_format="%.17g")
    if args.cleats_out:
        onsets = detect_cleat_onsets(inputs, mapping)
        pd.DataFrame(onsets, columns=["station", "height", "length", "angle"]).to_csv(args.cleats_out, index=False)
    return 0


def _live(args):
    from sharedsteer.rackforce.can_live import CanRackForceNode, low_latency_interpreter, open_bus

    if args.max_estimates is not None and args.max_estimates < 1:
        raise InputError(f"--max-estimates must be >= 1, got {args.max_estimates}")
    options = {"vehicle": args.vehicle}
    if args.tire:
        options["tire"] = args.tire
    node = CanRackForceNode(args.dbc, args.mapping, model=args.model, record=bool(args.out), **options)
    kwargs = {"bitrate": args.bitrate} if args.bitrate is not None else {}
    bus = open_bus(args.interface, args.channel, **kwargs)
    from sharedsteer.cli.drive import set_realtime_priority

    priority = set_realtime_priority(args.realtime_priority)  # after compiling, which must not run at FIFO
    interrupted = False
    try:
        with low_latency_interpreter():  # the bus's own threads (python-can notifiers) must not delay the node
            node.serve(bus, duration_s=args.duration, max_estimates=args.max_estimates)
    except KeyboardInterrupt:  # Ctrl-C ends a live run normally: report what was done
        interrupted = True
    finally:
        bus.shutdown()
    if args.out:
        import pandas as pd

        pd.DataFrame(node.records).to_csv(args.out, index=False, float_format="%.17g")
    summary = {"interface": args.interface, "channel": args.channel, "model": args.model,
               "interrupted": interrupted, "priority": priority, **node.stats.summary(), "units": "latencies in microseconds"}
    if args.json:
        print_json(summary)
    else:
        lat = summary["trigger_to_send"]
        print(f"{summary['estimates_out']} estimates from {summary['frames_in']} input frames; trigger frame "
              f"to estimate frame p50 {lat['p50_us']} us, p99 {lat['p99_us']} us; saturated {summary['saturated']}")
    return 0
