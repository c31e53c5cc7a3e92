"""Steering system: wheel inertia, self-centering, arm and automation impedance (spec 3.2.5).

The physical driver-automation interaction model of spec Fig. 3.3: the automation pulls the
steering wheel towards its setpoint ``automation_setpoint`` (theta_A) through a virtual spring
``automation_stiffness`` (K_A); the driver pulls it towards the driver setpoint
``driver_setpoint`` (theta_H) through the arm's stiffness ``arm_stiffness`` (K_H) and damping
``arm_damping`` (B_H); a self-centering spring ``centering_stiffness`` (K_C) pulls it to zero;
the wheel and the arms move together with inertia ``J = J_S + J_H``.

Equations (spec 3.2.5), signs as in ``docs/conventions.md`` (angles and torques positive to the
left)::

    tau_A = K_A (theta_A - theta_S)                                   (3.1)
    tau_H = K_H (theta_H - theta_S) + B_H (dtheta_H - dtheta_S)        (3.2)
    tau_C = -K_C theta_S                                              (3.3)
    J ddtheta_S = tau_A + tau_H + tau_C  [- B_S dtheta_S]             (3.4)

``B_S`` (``wheel_damping``) is an optional bearing/column damping that the spec does not have;
its default is 0, which gives eq. 3.4 exactly.

Coupling (spec 3.2.4): with a coupled wheel the road wheels follow the steering wheel
(``road_wheel_angle = steering_angle / steering_ratio``); with the decoupled steer-by-wire
scheme (*Decoupled with Feedback*) the road wheels follow the automation command while the wheel
dynamics, and so the torques the driver feels, are unchanged.

Every equation is a :func:`~sharedsteer.models.backend.model_function` (plain, ``.numeric``
numba, ``.symbolic`` CasADi). :func:`steering_step` is the numba-compiled fixed-step integrator;
:func:`simulate_steering` runs it over arrays for tests, synthetic data and the inverse's round
trip.

Examples
--------
>>> p = SteeringParams()
>>> round(p.inertia, 3)
0.142
>>> automation_torque(5.96, 0.5, 0.1)  # eq. 3.1, N m
2.384
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

import numba
import numpy as np

from sharedsteer.errors import InputError, require_finite, require_monotonic
from sharedsteer.models.backend import fmax, fmin, if_else, model_function
from sharedsteer.models.rig import RIG, RigParams, friction_torque
from sharedsteer.params import as_kernel, param, validate

__all__ = [
    "WHEEL_INERTIA",
    "ARM_INERTIA",
    "CENTERING_STIFFNESS",
    "SteeringParams",
    "rig_steering_params",
    "Coupling",
    "InteractionParams",
    "TABLE_3_1",
    "SCHEME_COUPLING",
    "automation_torque",
    "arm_torque",
    "centering_torque",
    "steering_acceleration",
    "saturate_motor_torque",
    "road_wheel_angle",
    "wheel_acceleration_model",
    "wheel_acceleration",
    "steering_step_model",
    "steering_step",
    "wheel_energy",
    "simulate_steering",
]


# --- parameters -----------------------------------------------------------------------------

# The spec's constants of the wheel, each written once: every dataclass default and every other
# module derives from these names (and from TABLE_3_1 below, the one home of Table 3.1).
WHEEL_INERTIA = 0.048
"""J_S, inertia of the simulator's steering wheel (kg m^2), spec 3.2.5 (printed 'kg/m^2')."""
ARM_INERTIA = 0.094
"""J_H, inertia of the driver's arms (kg m^2), spec 3.2.5 and Table 3.1 (Pick & Cole Table 3)."""
CENTERING_STIFFNESS = 1.98
"""K_C, the self-centering (self-aligning) stiffness of every scheme (N m/rad), spec 3.2.3, 3.2.5."""


@dataclasses.dataclass(frozen=True)
class SteeringParams:
    """Steering wheel of the spec's fixed-base simulator (spec 2.2.2, 3.2.2, 3.2.5).

    The combined inertia ``inertia = wheel_inertia + arm_inertia`` (J = J_S + J_H, spec 3.2.5)
    is derived, not stored. Set ``arm_inertia = 0`` for a hands-off wheel.

    Examples
    --------
    >>> round(SteeringParams().inertia, 3), SteeringParams(arm_inertia=0.0).inertia   # kg m^2
    (0.142, 0.048)
    """

    wheel_inertia: float = param(
        WHEEL_INERTIA, "kg m^2",
        "spec 3.2.5: J_S of the simulator wheel (printed 'kg/m^2', a unit typo for kg m^2)",
        positive=True)
    arm_inertia: float = param(
        ARM_INERTIA, "kg m^2",
        "spec 3.2.5 and Table 3.1: J_H, Pick & Cole Table 3 averaged over subjects "
        "(printed 'kg/m^2', a unit typo)",
        nonnegative=True)
    centering_stiffness: float = param(
        CENTERING_STIFFNESS, "N m/rad", "spec 3.2.3 and 3.2.5: self-centering gain K_C of every scheme",
        nonnegative=True)
    steering_ratio: float = param(
        16.0, "-",
        "chosen: typical passenger-car overall ratio (steering-wheel to road-wheel angle); "
        "the spec gives none for the Chapter 2 HMMWV or the Chapter 3 CarSim D-Class sedan; "
        "with it the Chapter 2 road-wheel limit of 30 deg is 480 deg at the wheel",
        positive=True)
    motor_torque_limit: float = param(
        RIG.torque_limit, "N m",
        "models.rig.RIG.torque_limit; spec 2.2.2: DC motor through a 72:15 timing belt, up to 66 N m at the wheel; "
        "spec 3.2.2 says Chapter 3 used the same wheel, motor and assembly, so 66 N m there too",
        positive=True)
    wheel_damping: float = param(
        0.0, "N m s/rad",
        "chosen: 0 reproduces eq. 3.4, which has no wheel damping; the simulator rig's motor adds "
        "its back-EMF here (models.rig.RigParams.wheel_damping, 0.54 N m s/rad)",
        nonnegative=True)
    wheel_friction: float = param(
        0.0, "N m",
        "chosen: 0 reproduces eq. 3.4; the rig's brush and bearing friction is "
        "models.rig.RigParams.friction_torque (0.67 N m at the wheel)", nonnegative=True)
    friction_velocity: float = param(
        0.02, "rad/s", "models.rig.RigParams.friction_velocity: regularisation of the friction",
        positive=True)

    def __post_init__(self):
        validate(self)

    @property
    def inertia(self) -> float:
        """J = J_S + J_H (kg m^2), spec 3.2.5."""
        return self.wheel_inertia + self.arm_inertia


def rig_steering_params(steering_ratio: float, rig: RigParams = RIG, **overrides) -> SteeringParams:
    """The steering wheel of the simulator rig: eq. 3.4 plus the rig's motor (``models.rig``).

    The motor's back-EMF becomes the column damping ``wheel_damping`` (plus the rig's
    ``column_damping``), its brush and bearing drag the Coulomb ``wheel_friction``, and its
    torque at the supply voltage the ``motor_torque_limit``: with a voltage saturating at the
    supply, ``saturate(command) - b_emf w`` is exactly the voltage-mode motor torque (rig eq. 1).
    One rig, so the same values in both chapters.

    Parameters
    ----------
    steering_ratio : float
        Steering-wheel to road-wheel angle ratio of the vehicle (-).
    rig : RigParams
        The rig (default :data:`~sharedsteer.models.rig.RIG`).
    **overrides
        Any other :class:`SteeringParams` field.

    Returns
    -------
    SteeringParams
        The wheel with the rig's damping, friction and torque limit.

    Examples
    --------
    >>> p = rig_steering_params(15.0)
    >>> round(p.wheel_damping, 3), round(p.wheel_friction, 3), p.motor_torque_limit
    (0.54, 0.668, 66.0)
    """
    fields = dict(steering_ratio=steering_ratio, wheel_damping=rig.wheel_damping,
                  wheel_friction=rig.friction_torque, friction_velocity=rig.friction_velocity,
                  motor_torque_limit=rig.torque_limit)
    fields.update(overrides)
    return SteeringParams(**fields)


class Coupling(enum.Enum):
    """How the road wheels are driven (spec 3.2.4).

    Examples
    --------
    >>> Coupling("decoupled").flag, Coupling.COUPLED.flag
    (1.0, 0.0)
    """

    COUPLED = "coupled"
    """Road wheels follow the steering wheel (Coupled High, Coupled Low, Manual Driving)."""
    DECOUPLED = "decoupled"
    """Steer-by-wire: road wheels follow the automation command; the driver still feels the
    automation torque on the wheel (Decoupled with Feedback)."""

    @property
    def flag(self) -> float:
        """1.0 for DECOUPLED, 0.0 for COUPLED: the ``decoupled`` input of :func:`road_wheel_angle`."""
        return 1.0 if self is Coupling.DECOUPLED else 0.0


@dataclasses.dataclass(frozen=True)
class InteractionParams:
    """Impedances of one evasion scheme of spec Table 3.1.

    ``inertia = wheel_inertia + arm_inertia`` (J of eq. 3.4, 3.5) is derived.

    Examples
    --------
    >>> p = TABLE_3_1["coupled_low"]
    >>> p.automation_stiffness, p.arm_stiffness, round(p.inertia, 3)   # N m/rad, N m/rad, kg m^2
    (5.96, 14.0, 0.142)
    """

    automation_stiffness: float = param(0.0, "N m/rad", "spec Table 3.1: K_A (default: Manual Driving)", nonnegative=True)
    arm_stiffness: float = param(3.8, "N m/rad", "spec Table 3.1: K_H (default: Manual Driving)", nonnegative=True)
    arm_damping: float = param(0.56, "N m s/rad", "spec Table 3.1: B_H (default: Manual Driving)", nonnegative=True)
    arm_inertia: float = param(ARM_INERTIA, "kg m^2", "spec Table 3.1: J_H", nonnegative=True)
    centering_stiffness: float = param(CENTERING_STIFFNESS, "N m/rad", "spec 3.2.5: K_C, all schemes",
                                       nonnegative=True)
    wheel_inertia: float = param(WHEEL_INERTIA, "kg m^2", "spec 3.2.5: J_S", positive=True)

    def __post_init__(self):
        validate(self)

    @property
    def inertia(self) -> float:
        """J = J_S + J_H (kg m^2)."""
        return self.wheel_inertia + self.arm_inertia


TABLE_3_1: dict[str, InteractionParams] = {
    # spec Table 3.1, columns CH, CL, DF, MD; J_H and K_C (spec 3.2.5) are the same in every
    # scheme: the InteractionParams defaults ARM_INERTIA and CENTERING_STIFFNESS
    "coupled_high": InteractionParams(automation_stiffness=18.46, arm_stiffness=22.0, arm_damping=1.0),
    "coupled_low": InteractionParams(automation_stiffness=5.96, arm_stiffness=14.0, arm_damping=0.725),
    "decoupled": InteractionParams(automation_stiffness=5.96, arm_stiffness=14.0, arm_damping=0.725),
    "manual": InteractionParams(automation_stiffness=0.0, arm_stiffness=3.8, arm_damping=0.56),
}
"""Impedance parameters of the four Chapter 3 evasion schemes (spec Table 3.1).

The one home of Table 3.1: K_A of the proportional torque law (``automation.torque``), the arm
fit's points (``models.arm``) and the study metrics all derive from this table."""

SCHEME_COUPLING: dict[str, Coupling] = {
    "coupled_high": Coupling.COUPLED,
    "coupled_low": Coupling.COUPLED,
    "decoupled": Coupling.DECOUPLED,
    "manual": Coupling.COUPLED,
}
"""Road-wheel coupling of each Table 3.1 scheme (spec 3.2.4)."""


# --- model equations (one definition, numeric and symbolic variants) -------------------------


@model_function
def automation_torque(automation_stiffness, automation_setpoint, steering_angle):
    """Automation torque on the wheel, eq. 3.1: ``tau_A = K_A (theta_A - theta_S)``.

    Parameters
    ----------
    automation_stiffness : float
        K_A (N m/rad).
    automation_setpoint : float
        theta_A, steering-wheel angle the automation wants (rad).
    steering_angle : float
        theta_S (rad).

    Returns
    -------
    float
        tau_A (N m), positive to the left.

    Examples
    --------
    >>> automation_torque(5.96, 0.5, 0.1)   # 5.96 N m/rad x 0.4 rad
    2.384
    """
    return automation_stiffness * (automation_setpoint - steering_angle)


@model_function
def arm_torque(arm_stiffness, arm_damping, driver_setpoint, driver_setpoint_rate,
               steering_angle, steering_rate):
    """Driver torque through the arm impedance, eq. 3.2.

    ``tau_H = K_H (theta_H - theta_S) + B_H (dtheta_H - dtheta_S)``.

    Parameters
    ----------
    arm_stiffness, arm_damping : float
        K_H (N m/rad) and B_H (N m s/rad).
    driver_setpoint, driver_setpoint_rate : float
        theta_H (rad) and its rate (rad/s), the driver's motion source.
    steering_angle, steering_rate : float
        theta_S (rad) and its rate (rad/s).

    Returns
    -------
    float
        tau_H (N m), positive to the left.

    Examples
    --------
    >>> round(arm_torque(14.0, 0.725, 0.2, 0.0, 0.1, 0.5), 4)   # 14 x 0.1 - 0.725 x 0.5 N m
    1.0375
    """
    return (arm_stiffness * (driver_setpoint - steering_angle)
            + arm_damping * (driver_setpoint_rate - steering_rate))


@model_function
def centering_torque(centering_stiffness, steering_angle):
    """Self-centering torque, eq. 3.3: ``tau_C = -K_C theta_S`` (N m; K_C in N m/rad).

    Parameters
    ----------
    centering_stiffness : float
        K_C (N m/rad).
    steering_angle : float
        theta_S (rad).

    Returns
    -------
    float
        tau_C (N m), positive to the left.

    Examples
    --------
    >>> centering_torque(1.98, 0.5)
    -0.99
    """
    return -centering_stiffness * steering_angle


@model_function
def steering_acceleration(automation_torque, driver_torque, centering_torque, inertia,
                          wheel_damping=0.0, steering_rate=0.0):
    """Angular acceleration of wheel and arms, eq. 3.4.

    ``J ddtheta_S = tau_A + tau_H + tau_C - B_S dtheta_S``; with the default
    ``wheel_damping = 0`` this is eq. 3.4 exactly.

    Parameters
    ----------
    automation_torque, driver_torque, centering_torque : float
        tau_A, tau_H, tau_C (N m).
    inertia : float
        J = J_S + J_H (kg m^2).
    wheel_damping : float
        B_S (N m s/rad), not in the spec; default 0.
    steering_rate : float
        dtheta_S (rad/s), used only with ``wheel_damping``.

    Returns
    -------
    float
        ddtheta_S (rad/s^2).

    Examples
    --------
    >>> round(steering_acceleration(1.0, 0.5, -0.2, 0.142), 4)   # 1.3 N m / 0.142 kg m^2
    9.1549
    """
    return (automation_torque + driver_torque + centering_torque
            - wheel_damping * steering_rate) / inertia


@model_function
def saturate_motor_torque(torque, limit):
    """Clip a motor torque to ``[-limit, limit]`` (N m; spec 2.2.2: 66 N m).

    Parameters
    ----------
    torque : float
        Commanded torque (N m).
    limit : float
        The motor's limit (N m), > 0.

    Returns
    -------
    float
        The torque the motor renders (N m).

    Examples
    --------
    >>> saturate_motor_torque(80.0, 66.0), saturate_motor_torque(-80.0, 66.0), saturate_motor_torque(3.0, 66.0)
    (66.0, -66.0, 3.0)
    """
    return fmin(fmax(torque, -limit), limit)


@model_function
def road_wheel_angle(decoupled, steering_angle, automation_command, steering_ratio):
    """Road-wheel angle delta (rad) for a coupled or decoupled wheel (spec 3.2.4).

    Parameters
    ----------
    decoupled : float or bool
        > 0.5 (or True) for steer-by-wire *Decoupled with Feedback*, else coupled
        (use :attr:`Coupling.flag`).
    steering_angle : float
        theta_S (rad).
    automation_command : float
        The automation's steering-wheel angle command theta_A (rad, steering-wheel frame); spec
        3.2.4: "only the steering angle produced by the automation system was passed to the
        CarSim model".
    steering_ratio : float
        Steering-wheel to road-wheel angle ratio (-).

    Returns
    -------
    float
        ``theta_A / ratio`` when decoupled, else ``theta_S / ratio`` (rad).

    Examples
    --------
    >>> road_wheel_angle(Coupling.DECOUPLED.flag, 0.8, 1.6, 16.0), road_wheel_angle(0.0, 0.8, 1.6, 16.0)
    (0.1, 0.05)
    """
    return if_else(decoupled > 0.5, automation_command, steering_angle) / steering_ratio


@model_function
def wheel_acceleration_model(angle, rate, driver_setpoint, driver_setpoint_rate, arm_stiffness,
                             arm_damping, motor_torque, road_feedback_torque, params_kernel):
    """The wheel's angular acceleration ddtheta_S (rad/s^2) in a state, eq. 3.4 with the rig's terms.

    ``J ddtheta_S = tau_A + tau_H + tau_C - B_S dtheta_S - F tanh(dtheta_S / v_F)``, where the
    motor renders the automation torque together with the road feedback and saturates on their
    sum (``steering_step_model``). This is the one definition of the wheel's acceleration: the
    integrator steps with it, and the plant reports it at each exchange instant, so that what a
    driver's internal model of the wheel subtracts (inertia, centering, damping, friction) is
    evaluated at one instant (``driver.synthetic.SyntheticDriver._external_torque``).

    Parameters
    ----------
    angle, rate : float
        theta_S (rad), dtheta_S (rad/s).
    driver_setpoint, driver_setpoint_rate : float
        theta_H (rad), dtheta_H (rad/s).
    arm_stiffness, arm_damping : float
        K_H (N m/rad), B_H (N m s/rad).
    motor_torque : float
        Automation torque commanded to the motor (N m).
    road_feedback_torque : float
        Extra road feedback on the wheel (N m), added to ``-K_C theta_S``.
    params_kernel : NamedTuple
        ``as_kernel(SteeringParams(...))``.

    Returns
    -------
    float
        ddtheta_S (rad/s^2).

    Examples
    --------
    >>> from sharedsteer.params import as_kernel
    >>> k = as_kernel(SteeringParams())
    >>> round(wheel_acceleration_model(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.42, 0.0, k), 6)  # 1.42 N m / 0.142 kg m^2
    10.0
    """
    p = params_kernel
    tau_h = arm_torque(arm_stiffness, arm_damping, driver_setpoint, driver_setpoint_rate,
                       angle, rate)
    tau_road = centering_torque(p.centering_stiffness, angle) + road_feedback_torque
    # the automation's share after the one motor saturates on automation + road feedback
    tau_a = saturate_motor_torque(motor_torque + tau_road, p.motor_torque_limit) - tau_road
    inertia = p.wheel_inertia + p.arm_inertia
    return (steering_acceleration(tau_a, tau_h, tau_road, inertia, p.wheel_damping, rate)
            + friction_torque(rate, p.wheel_friction, p.friction_velocity) / inertia)


@model_function
def steering_step_model(angle, rate, driver_setpoint, driver_setpoint_rate, arm_stiffness,
                        arm_damping, motor_torque, road_feedback_torque, params_kernel, dt):
    """One semi-implicit (symplectic) Euler step of eq. 3.4.

    Torques are evaluated at the start of the step and held over it (zero-order hold, the
    engine's one control point per step); then ``rate += dt * acc`` and ``angle += dt * rate``
    with the *new* rate.

    Road feedback: the motor renders the automation torque ``motor_torque`` together with the
    road feedback ``tau_C + road_feedback_torque`` (spec 3.2.3: the self-aligning torque "was
    further added to the automation torque feedback"), so the limit
    ``params_kernel.motor_torque_limit`` applies to their sum. ``road_feedback_torque`` is
    *added* to the K_C torque; to replace K_C by, say, an estimated rack-force torque, build the
    kernel from ``SteeringParams(centering_stiffness=0)`` and pass that torque here.

    Parameters
    ----------
    angle, rate : float
        theta_S (rad), dtheta_S (rad/s) at the start of the step.
    driver_setpoint, driver_setpoint_rate : float
        theta_H (rad), dtheta_H (rad/s), held over the step.
    arm_stiffness, arm_damping : float
        K_H (N m/rad), B_H (N m s/rad).
    motor_torque : float
        Automation torque commanded to the motor (N m), e.g. eq. 3.1.
    road_feedback_torque : float
        Extra road feedback on the wheel (N m), added to ``-K_C theta_S``; 0 for none.
    params_kernel : NamedTuple
        ``as_kernel(SteeringParams(...))``.
    dt : float
        Step (s).

    Returns
    -------
    (float, float)
        theta_S (rad) and dtheta_S (rad/s) at the end of the step.

    Examples
    --------
    >>> from sharedsteer.params import as_kernel
    >>> k = as_kernel(SteeringParams())
    >>> angle, rate = steering_step_model(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.42, 0.0, k, 1e-3)
    >>> round(rate, 6), round(angle, 8)   # 1.42 N m / 0.142 kg m^2 for 1 ms; then the new rate
    (0.01, 1e-05)
    """
    acc = wheel_acceleration_model(angle, rate, driver_setpoint, driver_setpoint_rate, arm_stiffness,
                                   arm_damping, motor_torque, road_feedback_torque, params_kernel)
    new_rate = rate + dt * acc
    return angle + dt * new_rate, new_rate


wheel_acceleration = wheel_acceleration_model.numeric
"""numba-compiled :func:`wheel_acceleration_model`."""

steering_step = steering_step_model.numeric
"""numba-compiled :func:`steering_step_model`: ``steering_step(angle, rate, driver_setpoint,
driver_setpoint_rate, arm_stiffness, arm_damping, motor_torque, road_feedback_torque,
params_kernel, dt) -> (angle, rate)``; callable from Python and from other jitted code.

Why semi-implicit Euler: one model evaluation per 1 kHz step with the inputs held over the
step (RK4's intermediate stages would only re-use the same held inputs); it is symplectic, so
the undamped wheel keeps a modified energy exactly and its energy error stays bounded,
``|E/E0 - 1| <= w dt / (1 - w dt/2)`` with ``w = sqrt(K/J)``, with no drift over any number of
periods (0.37 % for K_C alone at 1 kHz; see ``docs/steering.md``); it is stable for
``w dt < 2`` (dt < 0.11 s even for Coupled High, hands on).
"""


def wheel_energy(steering_angle, steering_rate, inertia, stiffness):
    """Mechanical energy ``J w^2/2 + K theta^2/2`` (J) of a wheel on a spring of stiffness K.

    Parameters
    ----------
    steering_angle, steering_rate : float or array
        theta_S (rad), dtheta_S (rad/s).
    inertia : float
        J (kg m^2).
    stiffness : float
        Total spring stiffness about theta = 0 (N m/rad), e.g. K_C.

    Returns
    -------
    float or ndarray
        The energy (J), shaped like the inputs.

    Examples
    --------
    >>> float(wheel_energy(0.5, 0.0, 0.142, 1.98))   # 1.98 x 0.25 / 2 J
    0.2475
    """
    th = np.asarray(steering_angle, dtype=float)
    w = np.asarray(steering_rate, dtype=float)
    return 0.5 * inertia * w * w + 0.5 * stiffness * th * th


# --- array simulation ------------------------------------------------------------------------

_automation_torque_nb = automation_torque.numeric
_arm_torque_nb = arm_torque.numeric
_centering_torque_nb = centering_torque.numeric
_saturate_nb = saturate_motor_torque.numeric
_road_wheel_angle_nb = road_wheel_angle.numeric
_acceleration_nb = steering_acceleration.numeric
_friction_nb = friction_torque.numeric


@numba.njit(cache=False)
def _simulate_kernel(time, driver_setpoint, driver_setpoint_rate, automation_setpoint,
                     automation_stiffness, arm_stiffness, arm_damping, road_feedback,
                     decoupled, k, angle0, rate0):
    n = time.shape[0]
    angle = np.empty(n)
    rate = np.empty(n)
    acc = np.empty(n)
    tau_h = np.empty(n)
    tau_a = np.empty(n)
    tau_c = np.empty(n)
    tau_m = np.empty(n)
    delta = np.empty(n)
    th, w = angle0, rate0
    inertia = k.wheel_inertia + k.arm_inertia
    for i in range(n):
        angle[i] = th
        rate[i] = w
        tau_h[i] = _arm_torque_nb(arm_stiffness[i], arm_damping[i], driver_setpoint[i],
                                  driver_setpoint_rate[i], th, w)
        tau_a[i] = _automation_torque_nb(automation_stiffness[i], automation_setpoint[i], th)
        tau_c[i] = _centering_torque_nb(k.centering_stiffness, th)
        road = tau_c[i] + road_feedback[i]
        tau_m[i] = _saturate_nb(tau_a[i] + road, k.motor_torque_limit)
        acc[i] = (_acceleration_nb(tau_m[i] - road, tau_h[i], road, inertia, k.wheel_damping, w)
                  + _friction_nb(w, k.wheel_friction, k.friction_velocity) / inertia)
        delta[i] = _road_wheel_angle_nb(decoupled, th, automation_setpoint[i], k.steering_ratio)
        if i + 1 < n:
            th, w = steering_step(th, w, driver_setpoint[i], driver_setpoint_rate[i],
                                  arm_stiffness[i], arm_damping[i], tau_a[i], road_feedback[i],
                                  k, time[i + 1] - time[i])
    return angle, rate, acc, tau_h, tau_a, tau_c, tau_m, delta


def _series(name: str, value: Any, n: int, unit: str, *, nonnegative: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.shape[0] != n:
        raise InputError(
            f"{name} must be a number or a 1-D array of {n} samples (one per time sample), "
            f"got shape {arr.shape}")
    require_finite(name, arr)
    if nonnegative and np.any(arr < 0):
        i = int(np.flatnonzero(arr < 0)[0])
        raise InputError(f"{name} must be >= 0 (in {unit}), got {arr[i]} at index {i}")
    return np.ascontiguousarray(arr)


def simulate_steering(time, driver_setpoint, automation_setpoint, *, automation_stiffness,
                      arm_stiffness, arm_damping, params: SteeringParams | None = None,
                      driver_setpoint_rate=None, road_feedback_torque=0.0,
                      coupling: Coupling = Coupling.COUPLED, initial_angle: float = 0.0,
                      initial_rate: float = 0.0) -> dict[str, np.ndarray]:
    """Integrate the wheel of eq. 3.1-3.4 over a time grid with :func:`steering_step`.

    Each input sample ``i`` is held over ``[time[i], time[i+1])``; outputs at index ``i`` are
    the state at ``time[i]`` and the torques computed from it.

    Parameters
    ----------
    time : (n,) array
        Strictly increasing sample times (s); the physics step is their difference (use 1 ms).
    driver_setpoint : (n,) array
        theta_H (rad).
    automation_setpoint : (n,) array
        theta_A (rad).
    automation_stiffness, arm_stiffness, arm_damping : float or (n,) array
        K_A (N m/rad), K_H (N m/rad), B_H (N m s/rad), all >= 0.
    params : SteeringParams, optional
        Wheel parameters (default ``SteeringParams()``).
    driver_setpoint_rate : (n,) array, optional
        dtheta_H (rad/s); default ``numpy.gradient(driver_setpoint, time)``.
    road_feedback_torque : float or (n,) array
        Road feedback added to the self-centering torque (N m); default 0.
    coupling : Coupling
        COUPLED or DECOUPLED; only ``road_wheel_angle`` depends on it.
    initial_angle, initial_rate : float
        theta_S (rad) and dtheta_S (rad/s) at ``time[0]``.

    Returns
    -------
    dict of (n,) arrays
        ``time``, ``steering_angle`` (rad), ``steering_rate`` (rad/s), ``steering_acceleration``
        (rad/s^2), ``driver_torque`` (eq. 3.2, N m), ``automation_torque`` (eq. 3.1, commanded,
        N m), ``centering_torque`` (eq. 3.3, N m), ``motor_torque`` (rendered by the motor after
        saturation: automation + road feedback, N m), ``road_wheel_angle`` (rad).

    Raises
    ------
    InputError
        If ``params`` or ``coupling`` has the wrong type, ``time`` is not strictly increasing,
        a series has the wrong length or is not finite, or an impedance is negative.

    Examples
    --------
    >>> t = np.arange(0, 20.0, 1e-3)
    >>> out = simulate_steering(t, np.zeros_like(t), np.full_like(t, 0.5),
    ...                         automation_stiffness=5.96, arm_stiffness=0.0, arm_damping=0.0,
    ...                         params=SteeringParams(wheel_damping=0.5))
    >>> round(float(out["steering_angle"][-1]), 4)  # K_A theta_A / (K_A + K_C)
    0.3753
    """
    if params is None:
        params = SteeringParams()
    if not isinstance(params, SteeringParams):
        raise InputError(f"params must be a SteeringParams, got {type(params).__name__}")
    if not isinstance(coupling, Coupling):
        raise InputError(f"coupling must be Coupling.COUPLED or Coupling.DECOUPLED, got {coupling!r}")
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.shape[0] < 1:
        raise InputError(f"time must be a 1-D array with at least one sample, got shape {t.shape}")
    require_monotonic("time", t)
    n = t.shape[0]
    th_h = _series("driver_setpoint", driver_setpoint, n, "rad")
    th_a = _series("automation_setpoint", automation_setpoint, n, "rad")
    if driver_setpoint_rate is None:
        dth_h = np.gradient(th_h, t) if n > 1 else np.zeros(1)
    else:
        dth_h = _series("driver_setpoint_rate", driver_setpoint_rate, n, "rad/s")
    k_a = _series("automation_stiffness", automation_stiffness, n, "N m/rad", nonnegative=True)
    k_h = _series("arm_stiffness", arm_stiffness, n, "N m/rad", nonnegative=True)
    b_h = _series("arm_damping", arm_damping, n, "N m s/rad", nonnegative=True)
    road = _series("road_feedback_torque", road_feedback_torque, n, "N m")
    require_finite("initial_angle", initial_angle)
    require_finite("initial_rate", initial_rate)
    out = _simulate_kernel(t, th_h, dth_h, th_a, k_a, k_h, b_h, road, coupling.flag,
                           as_kernel(params), float(initial_angle), float(initial_rate))
    names = ("steering_angle", "steering_rate", "steering_acceleration", "driver_torque",
             "automation_torque", "centering_torque", "motor_torque", "road_wheel_angle")
    result = {"time": t.copy()}
    result.update(zip(names, out))
    return result
