"""``sharedsteer model tire`` and ``sharedsteer model bicycle``: evaluate the physics models.

SI units and radians throughout; signs as in docs/conventions.md (a positive slip angle gives a
negative lateral force). ``--json`` prints one JSON object with every parameter used.
"""

from __future__ import annotations

import math

from sharedsteer.cli._common import positive_float, print_json, real
from sharedsteer.errors import InputError, require_finite, require_positive

_TIRE_MODELS = ("linear", "brush", "magic")

# Option ranges (chosen; docs/cli.md). Angles are bounded by a quarter turn, where the models'
# tangents diverge; the bicycle's speed by 0.1 m/s (its slip angles divide by the speed) and
# 100 m/s (360 km/h); its road-wheel angle by 0.7 rad (40 deg), beyond the lock of road vehicles
# and far outside the small-angle range of the linear-tire model; the tire load by 1e6 N (100 t).
HALF_PI = real("rad", low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True)
SPEED = real("m/s", low=0.1, high=100.0)
ROAD_WHEEL_ANGLE = real("rad", low=-0.7, high=0.7)
FZ = real("N", low=0.0, high=1e6)


def _overrides(pairs) -> dict[str, float]:
    out: dict[str, float] = {}
    for text in pairs or ():
        name, sep, value = text.partition("=")
        if not sep or not name:
            raise InputError(f"--set takes NAME=VALUE (for example mass=1500), got {text!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise InputError(f"--set {name}: value must be a number, got {value!r}") from None
    return out


def _require_finite_result(values: dict) -> None:
    """Refuse to print a result that overflowed (parameters given with --set far out of range)."""
    bad = [k for k, v in values.items() if not math.isfinite(float(v))]
    if bad:
        raise InputError(f"the result {', '.join(bad)} is not finite: the inputs are outside the model's range; "
                         f"check the --set values")


def _apply(p, overrides):
    """Parameters with --set overrides (unknown names and invalid values raise InputError)."""
    from sharedsteer.params import replace

    return replace(p, **overrides) if overrides else p


def _describe(p, sources=None, overrides=()):
    from sharedsteer.params import describe

    d = describe(p)
    for k, entry in d.items():
        if k in overrides:
            entry["source"] = "command line"
        elif sources is not None and k in sources:
            entry["source"] = sources[k]["source"]
    return d


def _tire_params(args):
    from sharedsteer.models import tires
    from sharedsteer.models.vehicles import get_vehicle

    sources = None
    if args.vehicle is None:
        p = {"linear": tires.LinearTireParams(), "brush": tires.BrushTireParams(),
             "magic": tires.HMMWV_AXLE_MF}[args.model]
    else:
        v = get_vehicle(args.vehicle)
        if args.model == "magic":
            p = v.body.axle_tire()
            body = v.describe_group("body")
            sources = {k: body[k] for k in body}
        else:
            group = f"{args.axle}_axle_{args.model}"
            p = getattr(v, group)
            sources = v.describe_group(group)
    overrides: dict[str, float] = {}
    if args.mu is not None:
        require_positive("--mu", args.mu, "-")
        overrides["LMUY" if args.model == "magic" else "friction_coefficient"] = args.mu
    overrides.update(_overrides(args.set))
    p = _apply(p, overrides)
    return p, _describe(p, sources, overrides)


def _tire(args) -> int:
    from sharedsteer.models import tires

    require_finite("--alpha", args.alpha)
    if not abs(args.alpha) < math.pi / 2:
        raise InputError(f"--alpha must be a slip angle in radians with |alpha| < pi/2, got {args.alpha}")
    require_positive("--fz", args.fz, "N", allow_zero=True)
    p, params = _tire_params(args)
    fn = {"linear": tires.linear_tire, "brush": tires.brush_tire,
          "magic": tires.magic_formula_tire}[args.model]
    fy, mz, trail = fn(float(args.alpha), float(args.fz), p)
    _require_finite_result({"fy": fy, "mz": mz, "trail": trail})
    out = {"model": args.model, "alpha": args.alpha, "fz": args.fz, "fy": fy, "mz": mz,
           "trail": trail, "units": {"alpha": "rad", "fz": "N", "fy": "N", "mz": "N m",
                                     "trail": "m"},
           "params": params}
    if args.model == "magic":
        out["trail_model"] = ("brush trail with the sliding ratio matched to the MF stiffness and "
                              "peak (magic_formula_tire, docs/models.md)")
    if args.json:
        print_json(out)
    else:
        print(f"fy = {fy:.6g} N, mz = {mz:.6g} N m, trail = {trail:.6g} m ({args.model} tire)")
    return 0


def _bicycle(args) -> int:
    import numpy as np

    from sharedsteer.models.vehicle import bicycle_steady_state, understeer_gradient
    from sharedsteer.models.vehicles import get_vehicle

    require_positive("--speed", args.speed, "m/s")
    require_finite("--steer", args.steer)
    require_finite("--slope", args.slope)
    if not abs(args.slope) < math.pi / 2:
        raise InputError(f"--slope must be a lateral slope in radians with |slope| < pi/2, got {args.slope}")
    v = get_vehicle(args.vehicle)
    overrides = _overrides(args.set)
    p = _apply(v.bicycle, overrides)
    try:
        lateral_speed, yaw_rate = bicycle_steady_state(args.speed, args.steer, args.slope, p)
    except np.linalg.LinAlgError:
        raise InputError("the bicycle's state matrix is singular for these parameters; check the --set values") from None
    _require_finite_result({"lateral_speed": lateral_speed, "yaw_rate": yaw_rate})
    out = {"vehicle": v.name, "speed": args.speed, "road_wheel_angle": args.steer,
           "lateral_slope": args.slope, "lateral_speed": lateral_speed, "yaw_rate": yaw_rate,
           "understeer_gradient": understeer_gradient(p),
           "units": {"speed": "m/s", "road_wheel_angle": "rad", "lateral_slope": "rad",
                     "lateral_speed": "m/s", "yaw_rate": "rad/s",
                     "understeer_gradient": "rad/(m/s^2)"},
           "params": _describe(p, v.describe_group("bicycle"), overrides)}
    if args.json:
        print_json(out)
    else:
        print(f"lateral_speed = {lateral_speed:.6g} m/s, yaw_rate = {yaw_rate:.6g} rad/s "
              f"({v.name}, linear tires)")
    return 0


# Listed here so that building the parser does not import the models (and numba); a test
# checks the list against sharedsteer.models.vehicles.VEHICLE_NAMES.
VEHICLE_NAMES = ("hmmwv", "d_class_sedan", "midsize_suv")


def register(sub) -> None:
    p = sub.add_parser("model", help="evaluate the vehicle and tire models (spec 4.3)")
    s = p.add_subparsers(dest="model_command", metavar="MODEL", required=True)

    t = s.add_parser(
        "tire", help="tire lateral force, aligning moment and pneumatic trail",
        description="Evaluate one tire model at a slip angle and normal load (spec eq. 4.6-4.11; "
        "REFERENCES.md sections 1 and 3). Slip angle in rad, positive counter-clockwise from the "
        "wheel heading to its velocity, so a positive slip angle gives a negative force. Without "
        "--vehicle: linear and brush use one SUV front tire (pass a per-tire load), magic uses "
        "the HMMWV axle Magic Formula (pass an axle load, about 13680 N front). With --vehicle, "
        "the vehicle's lumped axle tire (pass the axle load).",
)
    t.add_argument("--model", required=True, choices=_TIRE_MODELS,
                   help="linear (LT, eq. 4.6-4.8), brush (BT, eq. 4.9-4.11) or magic "
                   "(pure-slip Magic Formula with a brush-type trail)")
    t.add_argument("--fz", required=True, type=FZ, metavar="NEWTONS",
                   help="normal load in N (0 to 1e6)")
    t.add_argument("--alpha", required=True, type=HALF_PI, metavar="RADIANS",
                   help="slip angle in rad (|alpha| < pi/2; 0.0873 rad = 5 deg)")
    t.add_argument("--mu", type=positive_float("-", high=10.0), default=None, metavar="MU",
                   help="friction coefficient (-) for linear and brush (default 1, spec 4.3); for "
                   "magic the peak-friction scale LMUY (1 = the tire as fitted)")
    t.add_argument("--vehicle", default=None, metavar="NAME",
                   help=f"take the tire of this vehicle's axle (see --axle): {', '.join(VEHICLE_NAMES)}")
    t.add_argument("--axle", choices=("front", "rear"), default="front",
                   help="axle of --vehicle (default front)")
    t.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one tire parameter in SI units (repeatable), e.g. "
                   "cornering_stiffness=80000 (N/rad)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=_tire)

    b = s.add_parser(
        "bicycle", help="steady state of the linear-tire bicycle on a lateral slope",
        description="Steady lateral speed and yaw rate of the 2-DOF bicycle with linear tires "
        "(spec eq. 4.3-4.6), x = -A^-1 B u with u = (road-wheel angle, sin(slope)).",
)
    b.add_argument("--speed", required=True, type=SPEED, metavar="M_PER_S",
                   help="constant forward speed in m/s (0.1 to 100; 10 m/s = 36 km/h)")
    b.add_argument("--steer", required=True, type=ROAD_WHEEL_ANGLE, metavar="RADIANS",
                   help="road-wheel angle delta in rad, positive left (steering-wheel angle / "
                   "steering ratio; |delta| <= 0.7 rad)")
    b.add_argument("--slope", type=HALF_PI, default=0.0, metavar="RADIANS",
                   help="lateral road slope theta in rad (default 0; positive: right side lower, "
                   "docs/conventions.md; 11 deg = 0.192 rad)")
    b.add_argument("--vehicle", default="midsize_suv", metavar="NAME",
                   help=f"vehicle parameter set: {', '.join(VEHICLE_NAMES)} (default midsize_suv)")
    b.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one bicycle parameter in SI units (repeatable), e.g. mass=1800 "
                   "(kg), front_cornering_stiffness=100000 (N/rad)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=_bicycle)
