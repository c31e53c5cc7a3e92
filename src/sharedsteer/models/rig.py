"""The simulator rig as hardware: amplifier, PWM, DC motor and belt (spec 2.2.2, 3.2.2).

Both studies used one fixed-base rig (3.2.2: "Details pertinent to the steering wheel design,
automation motor, encoders, and their assembly can be found in Chapter 2"): an AmpFlow A28-150
brushed DC motor driven by a Robot Power OSMC H-bridge from PWM that an Arduino produced at a
350 Hz cycle, coupled to the steering shaft by a 72:15 timing belt, "making up to 66 N m torque
available" at the wheel (2.2.2).

Command path
------------
A controller's output is a voltage command (V; Table 2.1's gains are in V/rad) on the Arduino's
0-5 V PWM scale; the H-bridge turns full duty into the supply ``V_s``, so the motor sees
``u = (V_s / 5 V) x command``, clipped to ``|u| <= V_s`` and held between the Arduino's 350 Hz
cycles. A permanent-magnet DC motor in voltage mode (winding inductance neglected: its
L/R is well below the 2.9 ms PWM cycle) gives at the motor shaft
``T_m = K_t (u - K_e w_m) / R`` with ``w_m = G w`` (``G`` = 72/15, ``w`` the steering rate), so at
the wheel::

    tau_motor = G K_t u / R - G^2 K_t K_e / R * w
              = k_u u - b_emf w                                            (rig eq. 1)

with the torque per volt at stall ``k_u = G K_t / R`` and the back-EMF damping
``b_emf = G^2 K_t K_e / R``. Derivation of the constants from the three data we have (SI units, so
``K_t = K_e``): stall torque at the supply ``T_s = K_t V_s / R`` (at the wheel ``G T_s`` = 66 N m,
2.2.2); no-load speed ``w_nl = V_s / K_e`` (friction neglected); hence

    k_u = 66 N m / V_s = 2.75 N m/V,       b_emf = G * 66 N m / w_nl.

At ``w_nl`` = 5600 rpm (chosen, below) ``b_emf = 4.8 * 66 / 586.4 = 0.540 N m s/rad``. The
brush and bearing drag is the no-load current ``I_0`` (3.4 A, AmpFlow) times ``K_t``, a Coulomb
friction ``G K_t I_0 = 0.668 N m`` at the wheel.

A torque-commanding controller (Chapter 3's K_A law, the self-aligning torque) commands
``u = tau_cmd / k_u``; so every torque the software asks for is delivered exactly only at rest,
and every motion of the wheel is damped by ``b_emf``, in both chapters alike. Because the supply
saturates the *voltage*, the largest torque against a wheel turning at ``w`` is
``66 N m - b_emf |w|``, not 66 N m.

Functions here are :func:`~sharedsteer.models.backend.model_function` s (the compiled plant calls
their ``.numeric`` variants); :class:`RigParams` holds the data with units and sources
(defined in :mod:`sharedsteer.models.rig_params`, which imports no numba, and re-exported here).

Examples
--------
>>> rig = RigParams()
>>> round(rig.torque_per_volt, 3), round(rig.back_emf_damping, 3), round(rig.friction_torque, 3)
(2.75, 0.54, 0.668)
>>> round(rig.torque_per_command_volt, 2)   # per volt of the 0-5 V command
13.2
>>> round(motor_torque(24.0, 0.0, rig.torque_per_volt, rig.back_emf_damping), 3)   # stall
66.0
"""

from __future__ import annotations

from sharedsteer.models.backend import fmax, fmin, model_function, tanh
from sharedsteer.models.rig_params import RIG, RigParams

__all__ = ["RigParams", "RIG", "motor_torque", "saturate_voltage", "friction_torque"]


@model_function
def saturate_voltage(voltage, supply_voltage):
    """The H-bridge output: the command clipped to ``[-V_s, V_s]`` (V).

    Parameters
    ----------
    voltage : float
        Commanded motor voltage (V).
    supply_voltage : float
        The bridge's supply ``V_s`` (V).

    Returns
    -------
    float
        The voltage at the motor terminals (V).

    Examples
    --------
    >>> saturate_voltage(30.0, 24.0), saturate_voltage(-30.0, 24.0), saturate_voltage(5.0, 24.0)
    (24.0, -24.0, 5.0)
    """
    return fmin(fmax(voltage, -supply_voltage), supply_voltage)


@model_function
def motor_torque(voltage, steering_rate, torque_per_volt, back_emf_damping):
    """Torque of the voltage-driven DC motor at the wheel, rig eq. 1 (module docstring).

    Parameters
    ----------
    voltage : float
        Voltage at the motor terminals (V), already within the supply.
    steering_rate : float
        Wheel rate ``w`` (rad/s); the motor turns at ``G w``.
    torque_per_volt : float
        ``k_u = G K_t / R`` (N m/V).
    back_emf_damping : float
        ``b_emf = G^2 K_t K_e / R`` (N m s/rad).

    Returns
    -------
    float
        ``k_u u - b_emf w`` (N m at the wheel, positive to the left).

    Examples
    --------
    >>> motor_torque(12.0, 2.0, 2.75, 0.54)   # 2.75 x 12 - 0.54 x 2 N m
    31.92
    """
    return torque_per_volt * voltage - back_emf_damping * steering_rate


@model_function
def friction_torque(steering_rate, friction, friction_velocity):
    """Brush and bearing friction at the wheel, ``-F tanh(w / v)`` (N m).

    A Coulomb friction ``F`` (N m) regularised over ``v`` (rad/s) so that the fixed-step
    integration stays stable (:class:`RigParams` ``friction_velocity``).

    Parameters
    ----------
    steering_rate : float
        Wheel rate ``w`` (rad/s).
    friction : float
        Coulomb friction ``F`` (N m).
    friction_velocity : float
        Regularisation width ``v`` (rad/s).

    Returns
    -------
    float
        The friction torque (N m), opposing the motion.

    Examples
    --------
    >>> round(friction_torque(1.0, 0.668, 0.02), 3)   # fully sliding: -F
    -0.668
    >>> friction_torque(0.0, 0.668, 0.02)
    -0.0
    """
    return -friction * tanh(steering_rate / friction_velocity)
