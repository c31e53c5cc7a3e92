"""The two-point visual steering law (Salvucci & Gray 2004) as a path follower.

The driver looks at a near point (a fixed distance ahead on its intended path) and a far point
(a preview time ahead). With ``theta_n`` and ``theta_f`` the visual angles of those points from
the vehicle's heading (rad, positive left), the steering-wheel setpoint changes as

    d(theta_H)/dt = k_far * d(theta_f)/dt + k_near * d(theta_n)/dt + k_integral * theta_n

(Salvucci & Gray 2004, Perception 33(10), eq. 2; REFERENCES.md section 2). The near term keeps
the vehicle centred, the far term anticipates curvature. The law is integrated at the driver's
own rate with finite-difference angle rates; it needs no model of the vehicle.

Parameter values: the published gains (20, 9, 10) are for that paper's simulator and units and
are marked unverified in REFERENCES.md. ``k_near`` is calibrated on the manual conditions of both
studies (``benchmarks/calibrate_driver.py``, ``--grid two_point.k_near=...``; docs/virtual-studies.md).
The other defaults were chosen by hand, on an earlier model of the wheel, after a small grid
search (k_far 5, 10, 15; k_near 8, 15, 25; k_I 3, 6; near point 6, 10 m) over the visible
obstacles of two Chapter 2 runs with the HMMWV at 10 m/s; no script reproduces them (k_I = 4 was
not a point of that grid, and the search script was removed in issue 17). They are parameters,
not constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sharedsteer.angles import wrap_angle  # noqa: F401 - also importable from here, as before
from sharedsteer.params import param, validate


@dataclass(frozen=True)
class TwoPointParams:
    """Gains and preview geometry of the two-point law (units at the steering wheel)."""

    near_distance: float = param(6.0, "m", "chosen near Salvucci & Gray 2004 (about 8 m ahead, REFERENCES.md s.2): 6 m tracked evasion paths best in the Chapter 2 tuning runs", positive=True)
    far_time: float = param(1.5, "s", "chosen: far point preview time; 0.9 s in Salvucci & Gray puts it almost on the near point at 10 m/s", positive=True)
    far_distance_min: float = param(15.0, "m", "chosen: keeps the far point beyond the near point at low speed", positive=True)
    k_far: float = param(5.0, "-", "chosen by hand (published 20, other units), then checked on every calibrated value of both manual conditions at k_near 10 (benchmarks/calibrate_driver.py --chapters 2,3 --participants 3 --seeds 0,1,2 --grid two_point.k_far=...: 3.5 / 5 / 7 scored 0.525 / 0.209 / 0.243, docs/virtual-studies.md), so kept: gain on the far-point angle rate", nonnegative=True)
    k_near: float = param(10.0, "-", "calibrated on every calibrated value of both manual conditions with the driver's evidence gain and latency fixed (benchmarks/calibrate_driver.py --chapters 2,3 --participants 3 --seeds 0,1,2 --grid two_point.k_near=...: 7.5 / 10 / 15 / 20 scored 1.215 / 0.209 / 0.472 / 4.816, docs/virtual-studies.md); before, 15 chosen by hand on an earlier wheel; Salvucci & Gray 2004 publish 9 in their units: gain on the near-point angle rate", nonnegative=True)
    k_integral: float = param(4.0, "1/s", "chosen by hand (published 10), then checked like k_far (--grid two_point.k_integral=...: 2 / 4 / 6 scored 0.229 / 0.209 / 0.330), so kept: gain on the near-point angle", nonnegative=True)
    max_setpoint: float = param(math.radians(450.0), "rad", "chosen: lock-to-lock limit of a 900 degree wheel", positive=True)

    def __post_init__(self):
        validate(self)


def visual_angle(px: float, py: float, x: float, y: float, heading: float) -> float:
    """Bearing of point (px, py) seen from (x, y) relative to ``heading`` (rad, positive left)."""
    return wrap_angle(math.atan2(py - y, px - x) - heading)


@dataclass
class TwoPointState:
    """Driver state: the current setpoint and the previous visual angles."""

    setpoint: float = 0.0
    near_angle: float | None = None
    far_angle: float | None = None


def two_point_step(state: TwoPointState, near_angle: float, far_angle: float, dt: float,
                   p: TwoPointParams) -> tuple[float, float]:
    """Advance the law by ``dt`` (s); return (setpoint, setpoint_rate) in rad, rad/s.

    The first call only records the angles (no rate is known yet) and applies the integral term.
    """
    d_near = 0.0 if state.near_angle is None else wrap_angle(near_angle - state.near_angle) / dt
    d_far = 0.0 if state.far_angle is None else wrap_angle(far_angle - state.far_angle) / dt
    rate = p.k_far * d_far + p.k_near * d_near + p.k_integral * near_angle
    new = min(max(state.setpoint + rate * dt, -p.max_setpoint), p.max_setpoint)
    rate = (new - state.setpoint) / dt
    state.setpoint, state.near_angle, state.far_angle = new, near_angle, far_angle
    return new, rate
