"""The steering-wheel and vehicle plant: the physics that must run at 1 kHz.

One compiled kernel integrates, per physics step (1 ms by default):

* the automation's motor torque law (PI eq. 2.3 with its reset rule and anti-windup; with
  ``automation_integral_gain = 0`` it is the proportional impedance eq. 3.1 of Chapter 3), evaluated on the setpoint
  trajectory theta_A, its command held between the rig's 350 Hz PWM cycles (``models.rig``);
  the motor's back-EMF and friction act through the steering parameters
  (``models.steering.rig_steering_params``),
* the steering wheel with the driver's arm impedance, the self-centering spring and the motor
  limit (eq. 3.1-3.4, ``models.steering.steering_step``),
* the road wheels: ``theta_S / steering_ratio`` when coupled, the automation's road-wheel command
  when decoupled (steer-by-wire, 3.2.4),
* the 3-DOF vehicle with Magic Formula tires (``models.vehicle_dynamics.vehicle3dof_step``).

The component exchanges its inputs and outputs with the agents every ``period`` (10 ms by
default) and holds the inputs over it; theta_H and theta_A are extrapolated linearly inside the
interval with the rates the agents give, so a setpoint trajectory is followed smoothly between
exchanges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from sharedsteer.automation.torque import PIGains, pi_law_step
from sharedsteer.models.rig import RIG
from sharedsteer.models.steering import arm_torque, centering_torque, steering_step, wheel_acceleration
from sharedsteer.models.vehicle_dynamics import vehicle3dof_step as _vehicle3dof_step
from sharedsteer.params import as_kernel, values
from sharedsteer.sim.component import Component

_pi_step = pi_law_step.numeric
vehicle3dof_step = _vehicle3dof_step.numeric
_arm = arm_torque.numeric
_centering = centering_torque.numeric

# state vector layout
X, Y, HEADING, LATERAL_SPEED, YAW_RATE, ANGLE, RATE, INTEGRAL, EQUAL_COUNT, HELD, SINCE_PWM = range(11)
N_STATE = 11
# output vector layout (values at the end of the interval, torques of its last physics step)
OUT_NAMES = ("x", "y", "heading", "lateral_speed", "yaw_rate", "steering_angle", "steering_rate",
             "road_wheel_angle", "automation_torque", "driver_torque", "centering_torque")
# the virtual plant also reports the wheel's acceleration at the exchange instant (a device
# wheel, ``hil.plant``, measures no acceleration and has no such output)
VIRTUAL_OUT_NAMES = OUT_NAMES + ("steering_acceleration",)


@numba.njit(cache=False)
def automation_torque_step(state, theta_a, dt, automation_stiffness, automation_integral_gain, tolerance, equal_samples,
                           motor_torque_limit):
    """One physics step of the automation's motor torque law at the wheel angle ``state[ANGLE]``.

    The PI law eq. 2.3 with its reset rule towards the setpoint ``theta_a`` (rad), proportional
    gain ``automation_stiffness`` (K_A, N m/rad) and ``automation_integral_gain`` (N m/(rad s); 0:
    the proportional impedance eq. 3.1); the integral and the equal-sample count are carried
    in ``state``. Returns the command (N m), saturated at ``motor_torque_limit``. The virtual
    plant and the real-time device plant (``hil.plant``) both step the automation with it.
    """
    command, integral, count = _pi_step(theta_a, state[ANGLE], state[INTEGRAL], state[EQUAL_COUNT], dt,
                                        automation_stiffness, automation_integral_gain, tolerance, equal_samples,
                                        motor_torque_limit)
    state[INTEGRAL] = integral
    state[EQUAL_COUNT] = count
    return command


@numba.njit(cache=False)
def road_wheels_and_vehicle_step(state, decoupled, road_wheel_command, steering_ratio, speed, dt,
                                 vehicle_kernel):
    """One physics step of the road wheels and the 3-DOF vehicle, in place on ``state``.

    The road wheels follow ``state[ANGLE] / steering_ratio`` when coupled and
    ``road_wheel_command`` (rad) when ``decoupled`` (steer-by-wire, 3.2.4). Returns the road-wheel
    angle that acted (rad). Shared by the virtual and the real-time device plant.
    """
    if decoupled > 0.5:
        delta = road_wheel_command
    else:
        delta = state[ANGLE] / steering_ratio
    x, y, psi, v, r = vehicle3dof_step((state[X], state[Y], state[HEADING], state[LATERAL_SPEED],
                                        state[YAW_RATE]), delta, speed, dt, vehicle_kernel)
    state[X], state[Y], state[HEADING], state[LATERAL_SPEED], state[YAW_RATE] = x, y, psi, v, r
    return delta


@numba.njit(cache=False)
def plant_advance(state, n_steps, dt, speed, driver_setpoint, driver_setpoint_rate, arm_stiffness,
                  arm_damping, automation_setpoint, automation_setpoint_rate, automation_stiffness,
                  automation_integral_gain, tolerance, equal_samples, decoupled, road_wheel_command, road_feedback_torque, steering_ratio,
                  motor_torque_limit, pwm_period, steer_kernel, vehicle_kernel, out):
    """Integrate ``n_steps`` physics steps of ``dt`` in place on ``state``; fill ``out``."""
    motor = state[HELD]
    delta = 0.0
    for k in range(n_steps):
        tau = k * dt
        theta_a = automation_setpoint + automation_setpoint_rate * tau
        theta_h = driver_setpoint + driver_setpoint_rate * tau
        command = automation_torque_step(state, theta_a, dt, automation_stiffness, automation_integral_gain, tolerance,
                                         equal_samples, motor_torque_limit)
        # the Arduino takes a new command once per PWM cycle (350 Hz, 2.2.2) and holds it; the
        # remainder is carried so that the long-run rate is exact on the 1 kHz grid
        state[SINCE_PWM] += dt
        if state[SINCE_PWM] >= pwm_period - 0.5 * dt:
            state[SINCE_PWM] -= pwm_period
            state[HELD] = command
        motor = state[HELD]
        angle, rate = steering_step(state[ANGLE], state[RATE], theta_h, driver_setpoint_rate, arm_stiffness,
                                    arm_damping, motor, road_feedback_torque, steer_kernel, dt)
        delta = road_wheels_and_vehicle_step(state, decoupled, road_wheel_command, steering_ratio, speed, dt,
                                             vehicle_kernel)
        state[ANGLE], state[RATE] = angle, rate
    theta_h_end = driver_setpoint + driver_setpoint_rate * n_steps * dt
    out[0] = state[X]
    out[1] = state[Y]
    out[2] = state[HEADING]
    out[3] = state[LATERAL_SPEED]
    out[4] = state[YAW_RATE]
    out[5] = state[ANGLE]
    out[6] = state[RATE]
    out[7] = road_wheel_command if decoupled > 0.5 else state[ANGLE] / steering_ratio
    out[8] = motor
    out[9] = _arm(arm_stiffness, arm_damping, theta_h_end, driver_setpoint_rate, state[ANGLE], state[RATE])
    out[10] = _centering(steer_kernel.centering_stiffness, state[ANGLE]) + road_feedback_torque
    # the acceleration at the end of the interval, from the same state and the motor command
    # held there (out[8]): consistent with the torques reported beside it
    out[11] = wheel_acceleration(state[ANGLE], state[RATE], theta_h_end, driver_setpoint_rate, arm_stiffness,
                                 arm_damping, motor, road_feedback_torque, steer_kernel)


@dataclass(frozen=True)
class PlantConfig:
    """What the plant needs besides its inputs (SI units)."""

    speed: float
    physics_period: float = 0.001
    pi_tolerance: float = PIGains().equal_tolerance
    pi_equal_samples: float = float(PIGains().equal_samples)
    pwm_period: float = RIG.pwm_period


class VehiclePlant(Component):
    """Steering wheel + road wheels + vehicle, integrated at ``physics_period`` inside ``period``.

    Inputs (held over the exchange period)
    ---------------------------------------
    driver_setpoint, driver_setpoint_rate : rad, rad/s
    arm_stiffness, arm_damping : N m/rad, N m s/rad (0 and 0: hands off the wheel)
    automation_setpoint, automation_setpoint_rate : rad, rad/s (steering-wheel angle theta_A)
    automation_stiffness, automation_integral_gain : N m/rad, N m/(rad s) (0 and 0: no automation torque)
    decoupled : 0/1, road_wheel_command : rad (road wheels follow it when decoupled)
    road_feedback_torque : N m, extra road feedback added to the self-centering torque

    Outputs
    -------
    x, y, heading, lateral_speed, yaw_rate, steering_angle, steering_rate, road_wheel_angle,
    automation_torque, driver_torque, centering_torque, steering_acceleration (rad/s^2, at the end of
    the interval), speed
    """

    direct_feedthrough = False
    inputs = ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping",
              "automation_setpoint", "automation_setpoint_rate", "automation_stiffness", "automation_integral_gain",
              "decoupled", "road_wheel_command", "road_feedback_torque")
    input_defaults = {name: 0.0 for name in inputs}
    outputs = VIRTUAL_OUT_NAMES + ("speed",)

    def __init__(self, vehicle_params, steering_params, config: PlantConfig, *, initial_pose=(0.0, 0.0, 0.0),
                 period: float = 0.01, name: str = "plant"):
        self.name, self.period = name, period
        n = period / config.physics_period
        if abs(n - round(n)) > 1e-9:
            raise ValueError("plant period must be a whole multiple of physics_period")
        self.n_steps = int(round(n))
        self.vehicle_params, self.steering_params, self.config = vehicle_params, steering_params, config
        self._veh = as_kernel(vehicle_params)
        self._steer = as_kernel(steering_params)
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.state = np.zeros(N_STATE)
        self._out = np.zeros(len(VIRTUAL_OUT_NAMES))
        self.reset(None)

    def reset(self, rng) -> None:
        self.state[:] = 0.0
        self.state[X], self.state[Y], self.state[HEADING] = self.initial_pose
        self.state[SINCE_PWM] = self.config.pwm_period  # the first step takes a command
        self._out[:] = 0.0
        self._out[0:3] = self.initial_pose

    def _outputs(self):
        d = dict(zip(VIRTUAL_OUT_NAMES, self._out.tolist()))
        d["speed"] = self.config.speed
        return d

    def initial_outputs(self):
        return self._outputs()

    def output(self, time):
        return self._outputs()

    def advance(self, time, u):
        c = self.config
        plant_advance(self.state, self.n_steps, c.physics_period, c.speed, u["driver_setpoint"],
                      u["driver_setpoint_rate"], u["arm_stiffness"], u["arm_damping"], u["automation_setpoint"],
                      u["automation_setpoint_rate"], u["automation_stiffness"], u["automation_integral_gain"], c.pi_tolerance,
                      c.pi_equal_samples, u["decoupled"], u["road_wheel_command"], u["road_feedback_torque"],
                      self.steering_params.steering_ratio, self.steering_params.motor_torque_limit,
                      c.pwm_period, self._steer, self._veh, self._out)

    def get_state(self):
        return self.state.copy(), self._out.copy()

    def set_state(self, s):
        self.state[:], self._out[:] = s

    def describe(self):
        return {"kind": "VehiclePlant", "vehicle": values(self.vehicle_params),
                "steering": values(self.steering_params), "speed": self.config.speed,
                "physics_period": self.config.physics_period}
