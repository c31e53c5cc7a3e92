"""Steering torque laws: the impedance through which the automation acts on the wheel.

Two laws from the specification:

* the PI law of Chapter 2 (eq. 2.3) with the integral reset at ``t_eq``;
* the proportional law of Chapter 3 (eq. 3.1) plus the self-aligning torque of section 3.2.3.

Both produce the motor torque about the steering column (N m, positive turns the wheel to the
left, docs/conventions.md), saturated to the motor's limit (66 N m, section 2.2.2).

The per-sample kernels are :func:`~sharedsteer.models.backend.model_function` s, so the engine's
compiled 1 kHz loop can call ``pi_law_step.numeric``; :class:`PITorqueLaw` and
:class:`ProportionalTorqueLaw` are thin stateful wrappers for Python callers and tests.

Units of Table 2.1
------------------
Table 2.1 gives ``k_p`` in V/rad and ``k_i`` in V/(rad s): the PI output was a voltage command to
the motor amplifier (PWM, section 2.2.2). We convert with one static factor,
``torque_per_volt = max_motor_torque / supply_voltage = 66 N m / 24 V = 2.75 N m/V``
(the AmpFlow A28-150 is a 24 V motor; full PWM duty gives the full 66 N m at the wheel through the
72:15 belt). This ignores the motor's back-EMF, which in the real rig adds viscous damping to a
voltage command; the wheel model (``models.steering``) must provide damping, because a PI law on a
pure inertia is not stable. So ``k_p = 40 V/rad`` becomes 110 N m/rad and ``k_i = 80 V/(rad s)``
becomes 220 N m/(rad s).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sharedsteer.errors import InputError, require_finite, require_in, require_positive
from sharedsteer.models.backend import fabs, if_else, model_function
from sharedsteer.models.steering import automation_torque, centering_torque, saturate_motor_torque
from sharedsteer.params import as_kernel, param, validate

SUPPLY_VOLTAGE_V = 24.0
"""Motor supply voltage (V): AmpFlow A28-150 rated voltage (chosen, see module docstring)."""
MAX_MOTOR_TORQUE_NM = 66.0
"""Peak motor torque at the steering wheel (N m), section 2.2.2."""
TORQUE_PER_VOLT = MAX_MOTOR_TORQUE_NM / SUPPLY_VOLTAGE_V
"""Static conversion of the PI command from V to N m at the wheel (N m/V)."""
ENCODER_COUNT_RAD = 2.0 * math.pi / 10_000.0
"""One count of the 10,000 count/rev steering encoder (rad), section 2.2.2."""


@dataclass(frozen=True)
class PIGains:
    """Gains and reset rule of the PI law eq. 2.3 (in N m, converted from Table 2.1)."""

    proportional_gain: float = param(40.0 * TORQUE_PER_VOLT, "N m/rad",
                                     "Table 2.1 k_p = 40 V/rad x 2.75 N m/V (module docstring)",
                                     positive=True)
    integral_gain: float = param(80.0 * TORQUE_PER_VOLT, "N m/(rad s)",
                                 "Table 2.1 k_i = 80 V/(rad s) x 2.75 N m/V", nonnegative=True)
    equal_tolerance: float = param(ENCODER_COUNT_RAD, "rad",
                                   "chosen: 'equal' = within one encoder count (10,000 counts/rev, "
                                   "2.2.2), the finest difference the rig could measure",
                                   positive=True)
    equal_samples: int = param(5, "-", "2.2.3: at least five consecutive sampling instances",
                               positive=True)
    max_torque: float = param(MAX_MOTOR_TORQUE_NM, "N m", "2.2.2: up to 66 N m", positive=True)

    def __post_init__(self):
        validate(self)
        if int(self.equal_samples) != self.equal_samples:
            raise InputError(f"equal_samples must be a whole number of samples, got {self.equal_samples!r}")


def _pi_from_volts(kp_v: float, ki_v: float) -> PIGains:
    return dataclasses.replace(PIGains(), proportional_gain=kp_v * TORQUE_PER_VOLT,
                               integral_gain=ki_v * TORQUE_PER_VOLT)


TABLE_2_1_VOLTS = {
    "active_safety": (55.0, 100.0),
    "haptic_shared_control": (40.0, 80.0),
    "autopilot": (40.0, 80.0),
    "automatic": (40.0, 80.0),
}
"""Table 2.1 as printed: ``{condition: (k_p in V/rad, k_i in V/(rad s))}``."""


def table_2_1_gains(condition: str) -> PIGains:
    """PI gains of Table 2.1 for a Chapter 2 control condition, converted to N m.

    Parameters
    ----------
    condition
        One of ``active_safety``, ``haptic_shared_control``, ``autopilot``, ``automatic``
        (Manual Control has no automation torque).

    Returns
    -------
    PIGains
        ``k_p`` and ``k_i`` times :data:`TORQUE_PER_VOLT`.

    Example
    -------
    >>> round(table_2_1_gains("active_safety").proportional_gain, 2)
    151.25
    """
    require_in("condition", condition, TABLE_2_1_VOLTS)
    kp, ki = TABLE_2_1_VOLTS[condition]
    return _pi_from_volts(kp, ki)


@model_function
def pi_law_step(setpoint, steering_angle, integral, equal_count, dt, kp, ki, tolerance,
                equal_samples, max_torque):
    """One sample of the PI torque law eq. 2.3 with the reset rule at ``t_eq``.

    ``tau_A = k_p e + k_i * integral_{t_eq}^{t} e dT``, ``e = theta_A - theta``.
    The sample counts as "equal" when ``|e| <= tolerance``. ``equal_count`` counts consecutive
    equal samples including this one. ``t_eq`` is the latest sample at which the last
    ``equal_samples`` samples were all equal; the integral restarts from zero there, so it is
    exactly zero on every sample at which the five-sample condition holds and accumulates
    ``e dt`` (rectangle rule, the error of this sample) on every other sample. With ``k_i = 0``
    (the automation not acting) the integral is held at zero, so it starts at an engagement.

    Parameters
    ----------
    setpoint, steering_angle
        ``theta_A`` and ``theta`` (rad), steering-wheel angles.
    integral
        The integral carried from the previous sample (rad s).
    equal_count
        Consecutive equal samples before this one.
    dt
        Sample period (s).
    kp, ki
        Gains (N m/rad, N m/(rad s)).
    tolerance
        Equality tolerance (rad).
    equal_samples
        Samples needed for the reset (5 in 2.2.3).
    max_torque
        Motor limit (N m).

    Returns
    -------
    (torque, integral, equal_count)
        Saturated motor torque (N m) and the updated state.
    """
    error = setpoint - steering_angle
    count = if_else(fabs(error) <= tolerance, equal_count + 1.0, 0.0)
    new_integral = if_else(count >= equal_samples, 0.0, integral + error * dt)
    # no integral gain, no integral: while the automation is off (k_i = 0) the error between
    # its background setpoint and the driver's wheel must not pile up, or the first sample
    # after an engagement would carry seconds of it (the integral starts at the engagement)
    new_integral = if_else(ki <= 0.0, 0.0, new_integral)
    torque = saturate_motor_torque(kp * error + ki * new_integral, max_torque)
    return torque, new_integral, count


@dataclass
class PIState:
    """State of the PI law: the integral since ``t_eq`` (rad s) and the equal-sample count."""

    integral: float = 0.0
    equal_count: int = 0


class PITorqueLaw:
    """PI torque law eq. 2.3 with the five-sample integral reset (stateful wrapper).

    Call :meth:`step` once per sample (the engine calls it at the physics rate); it returns the
    saturated motor torque (N m).

    Example
    -------
    >>> law = PITorqueLaw(table_2_1_gains("automatic"))
    >>> round(law.step(0.1, 0.0, 0.001), 3)
    11.022
    """

    def __init__(self, gains: PIGains | None = None):
        self.gains = gains if gains is not None else PIGains()
        self._k = as_kernel(self.gains)
        self.state = PIState()

    def reset(self) -> None:
        """Zero the integral and the equal-sample count."""
        self.state = PIState()

    def step(self, setpoint: float, steering_angle: float, dt: float) -> float:
        """Advance one sample and return the motor torque (N m).

        Parameters
        ----------
        setpoint
            Automation setpoint ``theta_A`` (rad, steering wheel).
        steering_angle
            Measured steering-wheel angle ``theta`` (rad).
        dt
            Sample period (s), > 0.
        """
        require_positive("dt", dt, "s")
        require_finite("setpoint", setpoint)
        require_finite("steering_angle", steering_angle)
        k = self._k
        torque, integral, count = pi_law_step(float(setpoint), float(steering_angle),
                                              self.state.integral, float(self.state.equal_count),
                                              float(dt), k.proportional_gain, k.integral_gain,
                                              k.equal_tolerance, k.equal_samples, k.max_torque)
        self.state = PIState(integral=integral, equal_count=int(count))
        return torque


@dataclass(frozen=True)
class ProportionalGains:
    """Proportional automation impedance eq. 3.1 plus self-aligning torque (section 3.2.3)."""

    automation_stiffness: float = param(5.96, "N m/rad", "Table 3.1 K_A (Coupled Low, Decoupled)",
                                        nonnegative=True)
    self_aligning_stiffness: float = param(1.98, "N m/rad", "3.2.3 / Table 3.1 K_C",
                                           nonnegative=True)
    max_torque: float = param(MAX_MOTOR_TORQUE_NM, "N m", "2.2.2 (same motor in 3.2.2)",
                              positive=True)

    def __post_init__(self):
        validate(self)


TABLE_3_1_AUTOMATION_STIFFNESS = {
    "coupled_high": 18.46,
    "coupled_low": 5.96,
    "decoupled": 5.96,
    "manual": 0.0,
}
"""Table 3.1 ``K_A`` (N m/rad) per evasion scheme."""


def table_3_1_gains(scheme: str) -> ProportionalGains:
    """Proportional gains of Table 3.1 for an evasion scheme.

    Parameters
    ----------
    scheme
        ``coupled_high``, ``coupled_low``, ``decoupled`` or ``manual``.
    """
    require_in("scheme", scheme, TABLE_3_1_AUTOMATION_STIFFNESS)
    return ProportionalGains(automation_stiffness=TABLE_3_1_AUTOMATION_STIFFNESS[scheme])


@model_function
def proportional_law(setpoint, steering_angle, automation_stiffness, self_aligning_stiffness,
                     max_torque):
    """Motor torque of Chapter 3: ``K_A (theta_A - theta_S) - K_C theta_S``, saturated (N m).

    eq. 3.1 (automation impedance) plus eq. 3.3 (self-centering), both commanded to the motor
    (3.2.3: "A self-aligning torque was further added to the automation torque feedback").
    Both terms are the steering model's own functions (``models.steering``), not a copy.
    """
    return saturate_motor_torque(
        automation_torque(automation_stiffness, setpoint, steering_angle)
        + centering_torque(self_aligning_stiffness, steering_angle), max_torque)


class ProportionalTorqueLaw:
    """Stateless proportional law with the same ``reset``/``step`` interface as the PI law."""

    def __init__(self, gains: ProportionalGains | None = None):
        self.gains = gains if gains is not None else ProportionalGains()

    def reset(self) -> None:
        """Nothing to reset (kept for a uniform interface)."""

    def step(self, setpoint: float, steering_angle: float, dt: float = 0.0) -> float:
        """Motor torque (N m) for setpoint and steering angle (rad); ``dt`` is unused."""
        require_finite("setpoint", setpoint)
        require_finite("steering_angle", steering_angle)
        g = self.gains
        return proportional_law(float(setpoint), float(steering_angle), g.automation_stiffness,
                                g.self_aligning_stiffness, g.max_torque)
