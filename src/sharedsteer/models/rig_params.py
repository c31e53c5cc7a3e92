"""The rig's hardware data: :class:`RigParams` and :data:`RIG` (spec 2.2.2, 3.2.2).

The data half of :mod:`sharedsteer.models.rig`, which re-exports both beside the rig's model
functions (the command path, its derivation and the motor equations are documented there).
They live in a module of their own so that what needs only the rig's numbers - a scenario's
motor limit, the rig's wire protocol (``hil.rig``) - does not import the model functions'
compiled backend (numba, about 0.4 s): ``python -X importtime -c "import
sharedsteer.scenarios.scenario"`` took 0.47-1.2 s with ``models.rig`` and ``road.obstacles``
imported there, 0.27-0.36 s without (2-core VM shared with other work, 10 cold runs each).

Examples
--------
>>> RIG.torque_limit, round(RIG.back_emf_damping, 3)   # N m, N m s/rad
(66.0, 0.54)
"""

from __future__ import annotations

import dataclasses
import math

from sharedsteer.params import param, validate

__all__ = ["RIG", "RigParams"]


@dataclasses.dataclass(frozen=True)
class RigParams:
    """The fixed-base rig's motor, amplifier and transmission (spec 2.2.2; one rig, both chapters).

    Derived quantities (properties, never stored): :attr:`motor_stall_torque`,
    :attr:`torque_per_volt`, :attr:`back_emf_constant`, :attr:`winding_resistance`,
    :attr:`back_emf_damping`, :attr:`friction_torque`, :attr:`pwm_period`.

    Examples
    --------
    >>> rig = RigParams()
    >>> round(rig.torque_limit, 6), round(rig.pwm_period * 1e3, 3)   # N m, ms
    (66.0, 2.857)
    >>> round(RigParams(no_load_speed=2 * 586.43).back_emf_damping, 2)   # b_emf ~ 1 / w_nl
    0.27
    """

    supply_voltage: float = param(
        24.0, "V",
        "chosen: AmpFlow's rated voltage for the A28 motors ('We don't recommend running our "
        "motors at more than 24V', AmpFlow motor tips); the spec names the motor and the OSMC "
        "bridge but not the supply", positive=True)
    belt_ratio: float = param(72.0 / 15.0, "-", "spec 2.2.2: timing belt, 72:15 mechanical advantage",
                              positive=True)
    stall_torque_at_wheel: float = param(
        66.0, "N m",
        "spec 2.2.2: 'up to 66 Nm torque available to be imposed on the human driver', read as the "
        "motor's stall torque at the supply voltage through the belt", positive=True)
    no_load_speed: float = param(
        5600.0 * 2.0 * math.pi / 60.0, "rad/s",
        "chosen, unverified: 5600 rpm at 24 V, the order of AmpFlow's published no-load speeds "
        "for its A28 series (no datasheet retrievable here); b_emf scales as 1/no_load_speed",
        positive=True)
    no_load_current: float = param(3.4, "A", "AmpFlow motor tips: no-load current about 3.4 A (A28-150)",
                                   nonnegative=True)
    column_damping: float = param(
        0.0, "N m s/rad",
        "chosen: 0; bearing and belt viscous drag is not reported and is small beside b_emf",
        nonnegative=True)
    friction_velocity: float = param(
        0.02, "rad/s",
        "chosen: width of the tanh that regularises the Coulomb friction for the 1 ms fixed step "
        "(stable while dt F / (v J) < 2: 0.47 hands off)", positive=True)
    command_full_scale: float = param(
        5.0, "V",
        "chosen: the controller's volts are those of the Arduino Mega 2560's 0-5 V PWM output "
        "(its operating voltage), whose full duty the OSMC bridge turns into the full supply "
        "(docs/rig.md, identification of Table 2.1)", positive=True)
    pwm_rate: float = param(350.0, "Hz", "spec 2.2.2: 'The Arduino code was cycled at 350 Hz'",
                            positive=True)
    link_period: float = param(0.01, "s", "spec 2.2.2: 'The two PCs communicated every 10 ms' over UDP",
                               positive=True)

    def __post_init__(self):
        validate(self)

    @property
    def motor_stall_torque(self) -> float:
        """Stall torque at the motor shaft at the supply voltage, ``66 N m / G`` (N m)."""
        return self.stall_torque_at_wheel / self.belt_ratio

    @property
    def back_emf_constant(self) -> float:
        """``K_e = V_s / w_nl`` (V s/rad); equal to the torque constant ``K_t`` (N m/A) in SI."""
        return self.supply_voltage / self.no_load_speed

    @property
    def winding_resistance(self) -> float:
        """``R = K_t V_s / T_s`` (ohm), from the stall condition."""
        return self.back_emf_constant * self.supply_voltage / self.motor_stall_torque

    @property
    def torque_per_volt(self) -> float:
        """``k_u = G K_t / R = 66 N m / V_s`` (N m/V at the wheel, at rest)."""
        return self.belt_ratio * self.back_emf_constant / self.winding_resistance

    @property
    def torque_per_command_volt(self) -> float:
        """Torque at rest per volt of controller command, ``k_u V_s / V_cmd,max`` (N m/V).

        The Arduino's 0-5 V PWM command spans the bridge's 0-24 V: 66 N m / 5 V = 13.2 N m/V.
        """
        return self.torque_per_volt * self.supply_voltage / self.command_full_scale

    @property
    def back_emf_damping(self) -> float:
        """``b_emf = G^2 K_t K_e / R = G * 66 N m / w_nl`` (N m s/rad at the wheel)."""
        k = self.back_emf_constant
        return self.belt_ratio ** 2 * k * k / self.winding_resistance

    @property
    def friction_torque(self) -> float:
        """Coulomb friction at the wheel, ``G K_t I_0`` (N m)."""
        return self.belt_ratio * self.back_emf_constant * self.no_load_current

    @property
    def wheel_damping(self) -> float:
        """Total viscous damping of the column, ``b_emf + column_damping`` (N m s/rad)."""
        return self.back_emf_damping + self.column_damping

    @property
    def pwm_period(self) -> float:
        """Hold period of the PWM command, ``1 / pwm_rate`` (s)."""
        return 1.0 / self.pwm_rate

    @property
    def torque_limit(self) -> float:
        """Largest commandable torque at rest, ``k_u V_s`` = the 66 N m of 2.2.2 (N m)."""
        return self.torque_per_volt * self.supply_voltage


RIG = RigParams()
"""The one rig of both studies (spec 2.2.2, 3.2.2)."""
