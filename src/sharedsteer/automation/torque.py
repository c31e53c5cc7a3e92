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
Table 2.1 gives ``k_p`` in V/rad and ``k_i`` in V/(rad s): the PI output was a voltage command
"passed to the Arduino micro-controller where a PWM signal was generated and applied to the motor
amplifier" (2.2.3). Two things the spec leaves open decide what that means on the wheel: which
angle the gains multiply, and which voltage. ``docs/rig.md`` tabulates every reading against the
dissertation's own statements; the one they allow is:

* the angle is the **road-wheel** angle ``delta``, the MPC's "steering angle" (2.2.3 uses the
  word for the MPC state delta as well as for the wheel angle theta), so a wheel-angle error
  ``theta_A - theta`` is ``(theta_A - theta) / N`` in the law, ``N`` the steering ratio;
* the volts are the **Arduino's 0-5 V PWM command**, which the bridge turns into the 24 V supply:
  ``k = 66 N m / 5 V = 13.2 N m/V`` at rest (``models.rig``), plus the motor's back-EMF damping.

So on the wheel angle, at rest, ``k_p = 40 V/rad x 13.2 N m/V / 15 = 35.2 N m/rad`` and
``k_i = 70.4 N m/(rad s)`` for Haptic Shared Control (Autopilot, Automatic), and 48.4 N m/rad and
88 N m/(rad s) for Active Safety. The gains here are these stall-torque equivalents in N m; the
plant applies them through the rig (voltage saturation, 350 Hz hold, back-EMF).

Anti-windup: eq. 2.3 says nothing of saturation. We assume the common clamping rule (conditional
integration): while the law's output is at the motor limit and the error drives it further, the
integral is held. Documented in ``docs/rig.md``; it matters only beyond 66 N m of command.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sharedsteer.errors import InputError, require_finite, require_in, require_positive
from sharedsteer.models.backend import fabs, if_else, model_function
from sharedsteer.models.rig import RIG
from sharedsteer.models.steering import (CENTERING_STIFFNESS, TABLE_3_1, automation_torque, centering_torque,
                                         saturate_motor_torque)
from sharedsteer.models.vehicle_catalog import hmmwv
from sharedsteer.params import as_kernel, param, validate

MAX_MOTOR_TORQUE_NM = RIG.torque_limit
"""Peak motor torque at the steering wheel (N m), section 2.2.2 (``models.rig``)."""
TORQUE_PER_VOLT = RIG.torque_per_command_volt
"""The rig's torque at rest per volt of controller command, 66 N m / 5 V (N m/V, ``models.rig``)."""
CHAPTER2_STEERING_RATIO = hmmwv().steering_ratio
"""Steering ratio of the Chapter 2 vehicle (-): converts Table 2.1's road-wheel gains."""
ENCODER_COUNT_RAD = 2.0 * math.pi / 10_000.0
"""One count of the 10,000 count/rev steering encoder (rad), section 2.2.2."""


@dataclass(frozen=True)
class PIGains:
    """Gains and reset rule of the PI law eq. 2.3 (N m on the wheel angle, from Table 2.1).

    The gains are stall-torque equivalents on the steering-wheel angle:
    ``k [N m/rad] = k [V per rad of road-wheel angle] x 13.2 N m/V / N`` with the rig's torque
    per command volt and the Chapter 2 steering ratio ``N = 15`` (module docstring). 
    ``proportional_gain`` and ``integral_gain`` are eq. 2.3's ``k_p`` and ``k_i``; a scheme passes
    them to the plant as ``Coupling.automation_stiffness`` and ``automation_integral_gain``
    (``schemes.registry``).

    Examples
    --------
    >>> round(PIGains().proportional_gain, 3)   # 40 V/rad x 13.2 N m/V / 15
    35.2
    """

    proportional_gain: float = param(40.0 * TORQUE_PER_VOLT / CHAPTER2_STEERING_RATIO, "N m/rad",
                                     "Table 2.1 k_p = 40 V/rad of road-wheel angle x 13.2 N m/V / 15 "
                                     "(module docstring, docs/rig.md)", positive=True)
    integral_gain: float = param(80.0 * TORQUE_PER_VOLT / CHAPTER2_STEERING_RATIO, "N m/(rad s)",
                                 "Table 2.1 k_i = 80 V/(rad s) x 13.2 N m/V / 15", nonnegative=True)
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


def _pi_from_volts(kp_v: float, ki_v: float, steering_ratio: float) -> PIGains:
    k = TORQUE_PER_VOLT / steering_ratio
    return dataclasses.replace(PIGains(), proportional_gain=kp_v * k, integral_gain=ki_v * k)


TABLE_2_1_VOLTS = {
    "active_safety": (55.0, 100.0),
    "haptic_shared_control": (40.0, 80.0),
    "autopilot": (40.0, 80.0),
    "automatic": (40.0, 80.0),
}
"""Table 2.1 as printed: ``{condition: (k_p in V/rad, k_i in V/(rad s))}`` on the road-wheel angle."""


def table_2_1_gains(condition: str, steering_ratio: float = CHAPTER2_STEERING_RATIO) -> PIGains:
    """PI gains of Table 2.1 for a Chapter 2 control condition, in N m on the wheel angle.

    Parameters
    ----------
    condition
        One of ``active_safety``, ``haptic_shared_control``, ``autopilot``, ``automatic``
        (Manual Control has no automation torque).
    steering_ratio
        Steering-wheel to road-wheel angle ratio of the vehicle (-); Table 2.1 acts on the
        road-wheel angle (module docstring). Default: the Chapter 2 HMMWV's.

    Returns
    -------
    PIGains
        ``k_p`` and ``k_i`` times :data:`TORQUE_PER_VOLT` / ``steering_ratio``.

    Examples
    --------
    >>> round(table_2_1_gains("active_safety").proportional_gain, 3)   # 55 x 13.2 / 15
    48.4
    """
    require_in("condition", condition, TABLE_2_1_VOLTS)
    require_positive("steering_ratio", steering_ratio, "-")
    # Table 2.1's printed k_p, k_i in V/rad and V/(rad s) of road-wheel angle: not yet the N m/rad
    # of automation_stiffness on the wheel, which _pi_from_volts converts them to
    kp_v, ki_v = TABLE_2_1_VOLTS[condition]
    return _pi_from_volts(kp_v, ki_v, steering_ratio)


@model_function
def pi_law_step(setpoint, steering_angle, integral, equal_count, dt, automation_stiffness, automation_integral_gain,
                tolerance, equal_samples, max_torque):
    """One sample of the PI torque law eq. 2.3 with the reset rule at ``t_eq``.

    ``tau_A = k_p e + k_i * integral_{t_eq}^{t} e dT``, ``e = theta_A - theta``.
    The sample counts as "equal" when ``|e| <= tolerance``. ``equal_count`` counts consecutive
    equal samples including this one. ``t_eq`` is the latest sample at which the last
    ``equal_samples`` samples were all equal; the integral restarts from zero there, so it is
    exactly zero on every sample at which the five-sample condition holds and accumulates
    ``e dt`` (rectangle rule, the error of this sample) on every other sample, except while the
    output is at ``max_torque`` and the error drives it further (anti-windup by clamping). With
    ``automation_integral_gain = 0`` (the automation not acting) the integral is held at zero, so
    it starts at an engagement.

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
    automation_stiffness
        ``k_p`` of eq. 2.3 on the wheel angle (N m/rad); with ``automation_integral_gain = 0`` the
        automation stiffness K_A of eq. 3.1.
    automation_integral_gain
        ``k_i`` of eq. 2.3 on the wheel angle (N m/(rad s)).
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

    Examples
    --------
    >>> torque, integral, count = pi_law_step(0.1, 0.0, 0.0, 0.0, 1e-3, 35.2, 70.4, 1e-3, 5.0, 66.0)
    >>> round(torque, 5), round(integral, 6), count   # 35.2 x 0.1 + 70.4 x 1e-4 N m
    (3.52704, 0.0001, 0.0)
    >>> pi_law_step(0.0, 0.0, 0.5, 4.0, 1e-3, 35.2, 70.4, 1e-3, 5.0, 66.0)   # fifth equal sample: reset
    (0.0, 0.0, 5.0)
    """
    error = setpoint - steering_angle
    count = if_else(fabs(error) <= tolerance, equal_count + 1.0, 0.0)
    candidate = integral + error * dt
    # anti-windup (clamping, module docstring): hold the integral while the output would be at
    # the motor limit and the error pushes it further
    unsaturated = automation_stiffness * error + automation_integral_gain * candidate
    winding_up = if_else(fabs(unsaturated) > max_torque, if_else(error * unsaturated > 0.0, 1.0, 0.0), 0.0)
    candidate = if_else(winding_up > 0.5, integral, candidate)
    new_integral = if_else(count >= equal_samples, 0.0, candidate)
    # no integral gain, no integral: while the automation is off (k_i = 0) the error between
    # its background setpoint and the driver's wheel must not pile up, or the first sample
    # after an engagement would carry seconds of it (the integral starts at the engagement)
    new_integral = if_else(automation_integral_gain <= 0.0, 0.0, new_integral)
    torque = saturate_motor_torque(automation_stiffness * error + automation_integral_gain * new_integral, max_torque)
    return torque, new_integral, count


@dataclass
class PIState:
    """State of the PI law: the integral since ``t_eq`` (rad s) and the equal-sample count.

    Parameters
    ----------
    integral : float
        Integral of the error since ``t_eq`` (rad s); default 0.
    equal_count : int
        Consecutive equal samples so far; default 0.

    Examples
    --------
    >>> law = PITorqueLaw()
    >>> _ = law.step(0.1, 0.0, 0.001)
    >>> law.state
    PIState(integral=0.0001, equal_count=0)
    """

    integral: float = 0.0
    equal_count: int = 0


class PITorqueLaw:
    """PI torque law eq. 2.3 with the five-sample integral reset (stateful wrapper).

    Call :meth:`step` once per sample (the engine calls it at the physics rate); it returns the
    saturated motor torque (N m).

    Parameters
    ----------
    gains : PIGains, optional
        Default ``PIGains()`` (Table 2.1, Haptic Shared Control).

    Examples
    --------
    >>> law = PITorqueLaw(table_2_1_gains("automatic"))
    >>> round(law.step(0.1, 0.0, 0.001), 4)   # 35.2 x 0.1 + 70.4 x 0.1 x 0.001
    3.527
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

        Returns
        -------
        float
            The saturated motor torque (N m).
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
    """Proportional automation impedance eq. 3.1 plus self-aligning torque (section 3.2.3).

    Examples
    --------
    >>> g = ProportionalGains()
    >>> g.automation_stiffness, g.centering_stiffness, g.max_torque   # N m/rad, N m/rad, N m
    (5.96, 1.98, 66.0)
    """

    automation_stiffness: float = param(TABLE_3_1["coupled_low"].automation_stiffness, "N m/rad",
                                        "Table 3.1 K_A (Coupled Low, Decoupled), models.steering.TABLE_3_1",
                                        nonnegative=True)
    centering_stiffness: float = param(CENTERING_STIFFNESS, "N m/rad",
                                       "3.2.3 / Table 3.1 K_C, models.steering.CENTERING_STIFFNESS",
                                       nonnegative=True)
    max_torque: float = param(MAX_MOTOR_TORQUE_NM, "N m", "2.2.2 (same motor in 3.2.2)",
                              positive=True)

    def __post_init__(self):
        validate(self)


TABLE_3_1_AUTOMATION_STIFFNESS = {scheme: p.automation_stiffness for scheme, p in TABLE_3_1.items()}
"""Table 3.1 ``K_A`` (N m/rad) per evasion scheme, read from ``models.steering.TABLE_3_1``."""


def table_3_1_gains(scheme: str) -> ProportionalGains:
    """Proportional gains of Table 3.1 for an evasion scheme.

    Parameters
    ----------
    scheme
        ``coupled_high``, ``coupled_low``, ``decoupled`` or ``manual``.

    Returns
    -------
    ProportionalGains
        With the scheme's ``K_A``.

    Examples
    --------
    >>> table_3_1_gains("coupled_high").automation_stiffness   # N m/rad
    18.46
    """
    require_in("scheme", scheme, TABLE_3_1_AUTOMATION_STIFFNESS)
    return ProportionalGains(automation_stiffness=TABLE_3_1_AUTOMATION_STIFFNESS[scheme])


@model_function
def proportional_law(setpoint, steering_angle, automation_stiffness, centering_stiffness,
                     max_torque):
    """Motor torque of Chapter 3: ``K_A (theta_A - theta_S) - K_C theta_S``, saturated (N m).

    eq. 3.1 (automation impedance) plus eq. 3.3 (self-centering), both commanded to the motor
    (3.2.3: "A self-aligning torque was further added to the automation torque feedback").
    Both terms are the steering model's own functions (``models.steering``), not a copy.

    Parameters
    ----------
    setpoint, steering_angle : float
        ``theta_A`` and ``theta_S`` (rad).
    automation_stiffness : float
        ``K_A`` (N m/rad).
    centering_stiffness : float
        ``K_C`` (N m/rad).
    max_torque : float
        Motor limit (N m).

    Returns
    -------
    float
        The motor torque (N m).

    Examples
    --------
    >>> round(proportional_law(0.5, 0.1, 5.96, 1.98, 66.0), 6)   # 5.96 x 0.4 - 1.98 x 0.1 N m
    2.186
    >>> proportional_law(50.0, 0.0, 5.96, 1.98, 66.0)   # saturated
    66.0
    """
    return saturate_motor_torque(
        automation_torque(automation_stiffness, setpoint, steering_angle)
        + centering_torque(centering_stiffness, steering_angle), max_torque)


class ProportionalTorqueLaw:
    """Stateless proportional law with the same ``reset``/``step`` interface as the PI law.

    Parameters
    ----------
    gains : ProportionalGains, optional
        Default ``ProportionalGains()`` (Coupled Low).

    Examples
    --------
    >>> round(ProportionalTorqueLaw(table_3_1_gains("coupled_low")).step(0.5, 0.1), 6)   # N m
    2.186
    """

    def __init__(self, gains: ProportionalGains | None = None):
        self.gains = gains if gains is not None else ProportionalGains()

    def reset(self) -> None:
        """Nothing to reset (kept for a uniform interface)."""

    def step(self, setpoint: float, steering_angle: float, dt: float = 0.0) -> float:
        """Motor torque (N m) for setpoint and steering angle (rad); ``dt`` is unused.

        Parameters
        ----------
        setpoint, steering_angle : float
            ``theta_A`` and ``theta_S`` (rad).
        dt : float
            Ignored (the law has no state).

        Returns
        -------
        float
            :func:`proportional_law` with these gains (N m).
        """
        require_finite("setpoint", setpoint)
        require_finite("steering_angle", steering_angle)
        g = self.gains
        return proportional_law(float(setpoint), float(steering_angle), g.automation_stiffness,
                                g.centering_stiffness, g.max_torque)
