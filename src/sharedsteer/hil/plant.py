"""The device wheel plant of a real-time run: a physical wheel and the simulated vehicle at 1 kHz.

The steering-wheel angle and rate come from a device (UDP rig, evdev wheel, keyboard/gamepad
wheel) and the motor torque goes back to it, ``saturate(PI law eq. 2.3 + self-centering eq. 3.3 +
road feedback)``. The automation's torque law, the road wheels and the vehicle are stepped by the
same compiled functions as the virtual plant (:mod:`sharedsteer.sim.plant`), on its state layout.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sharedsteer.hil.rig import FLAG_ENABLED, FLAG_SAFE_STATE
from sharedsteer.models.steering import TABLE_3_1, centering_torque, saturate_motor_torque
from sharedsteer.params import as_kernel, values
from sharedsteer.sim.component import Component
from sharedsteer.sim.plant import (ANGLE, HEADING, LATERAL_SPEED, N_STATE, OUT_NAMES, RATE, X, Y, YAW_RATE,
                                   automation_torque_step, road_wheels_and_vehicle_step)

_centering = centering_torque.numeric
_saturate = saturate_motor_torque.numeric


@numba.njit(cache=False)
def device_step(state, theta_a, automation_stiffness, automation_integral_gain, tolerance, equal_samples, road_feedback,
                centering_stiffness, limit, dt):
    """The motor torque for the measured angle ``state[ANGLE]`` at 1 kHz (PI eq. 2.3 + centering eq. 3.3).

    The automation's law is the virtual plant's (:func:`~sharedsteer.sim.plant.automation_torque_step`,
    integral and equal-sample count carried in ``state``); the device has no simulated wheel, so
    the self-centering spring and the road feedback are commanded to its motor too. Returns
    ``(motor_torque, road_torque)`` (N m): the saturated sum commanded to the motor and its
    centering + road feedback part.
    """
    tau_a = automation_torque_step(state, theta_a, dt, automation_stiffness, automation_integral_gain, tolerance,
                                   equal_samples, limit)
    tau_c = _centering(centering_stiffness, state[ANGLE]) + road_feedback
    return _saturate(tau_a + tau_c, limit), tau_c


class DeviceWheelPlant(Component):
    """A device steering wheel and the vehicle, at ``physics_period`` (1 kHz).

    Inputs are those of :class:`~sharedsteer.sim.plant.VehiclePlant` (the arm inputs are unused:
    a person holds the wheel) plus ``safe_state`` (0/1, from :class:`SafetyMonitor`) and
    ``ui_steer``/``ui_button`` (the browser's keyboard/gamepad wheel). Outputs are the
    VehiclePlant's plus ``button``, ``motor_torque``, ``device_lost``, ``device_latency`` and
    ``driver_setpoint`` (the driver setpoint estimate ``theta + tau_H / K_H`` with a nominal
    ``K_H``; ``driver_torque`` is estimated from the wheel's inertia and damping:
    ``tau_H = J_S ddtheta + B_S dtheta - tau_motor``, low-passed at 10 Hz).
    """

    direct_feedthrough = False
    inputs = ("driver_setpoint", "driver_setpoint_rate", "arm_stiffness", "arm_damping", "automation_setpoint",
              "automation_setpoint_rate", "automation_stiffness", "automation_integral_gain", "decoupled", "road_wheel_command",
              "road_feedback_torque", "safe_state", "ui_steer", "ui_button")
    input_defaults = {name: 0.0 for name in inputs}
    outputs = OUT_NAMES + ("speed", "button", "motor_torque", "device_lost", "device_latency", "driver_setpoint",
                           "device_torque", "torque_saturations", "torque_saturated_time",
                           "device_fault")

    def __init__(self, device, vehicle_params, steering_params, config, *, initial_pose=(0.0, 0.0, 0.0),
                 control_period: float = 0.01,
                 nominal_arm_stiffness: float = TABLE_3_1["manual"].arm_stiffness, name: str = "plant"):
        self.name = name
        self.device = device
        self.period = config.physics_period
        self.control_period = control_period
        self.vehicle_params, self.steering_params, self.config = vehicle_params, steering_params, config
        self._veh = as_kernel(vehicle_params)
        self.initial_pose = tuple(float(v) for v in initial_pose)
        self.k_nominal = float(nominal_arm_stiffness)
        self.state = np.zeros(N_STATE)  # the layout of the virtual plant (sim.plant); the wheel's angle
        self.reset(None)                # and rate are the device's, the PWM entries unused
        # compile now, not in the first millisecond of the run, with this run's own parameters
        sp = steering_params
        device_step(self.state.copy(), 0.0, 0.0, 0.0, config.pi_tolerance, config.pi_equal_samples, 0.0,
                    sp.centering_stiffness, sp.motor_torque_limit, self.period)
        road_wheels_and_vehicle_step(self.state.copy(), 0.0, 0.0, sp.steering_ratio, config.speed, self.period,
                                     self._veh)

    def reset(self, rng) -> None:
        self.state[:] = 0.0
        self.state[X], self.state[Y], self.state[HEADING] = self.initial_pose
        self._angle = self._rate = self._prev_rate = 0.0
        self._acc_f = 0.0
        self._sent = 0.0
        self._out = {n: 0.0 for n in self.outputs}
        self._out.update(x=self.initial_pose[0], y=self.initial_pose[1], heading=self.initial_pose[2],
                         speed=self.config.speed, button=0, device_lost=0, device_fault="")
        self._started = False

    def initial_outputs(self):
        return dict(self._out)

    def output(self, time):
        if not self._started:
            self.device.start()
            self._started = True
        angle, rate, buttons = self.device.read()
        self._angle, self._rate = float(angle), float(rate)
        lost = bool(self.device.lost)
        acc = (self._rate - self._prev_rate) / self.period
        self._prev_rate = self._rate
        self._acc_f += min(self.period * 2 * math.pi * 10.0, 1.0) * (acc - self._acc_f)
        sp = self.steering_params
        tau_h = sp.wheel_inertia * self._acc_f + sp.wheel_damping * self._rate - self._sent
        s, o = self.state, self._out
        o.update(x=s[X], y=s[Y], heading=s[HEADING], lateral_speed=s[LATERAL_SPEED], yaw_rate=s[YAW_RATE],
                 steering_angle=self._angle, steering_rate=self._rate, driver_torque=tau_h,
                 button=int(buttons & 1), device_lost=int(lost),
                 device_latency=float(getattr(self.device, "latency", math.nan)),
                 device_fault=getattr(self.device, "fault", ""),
                 driver_setpoint=self._angle + tau_h / self.k_nominal)
        return o

    def advance(self, time, u):
        c, sp = self.config, self.steering_params
        dt = self.period
        if hasattr(self.device, "set_input"):
            self.device.set_input(u["ui_steer"], u["ui_button"])
        tau = time - self.control_period * math.floor(time / self.control_period + 1e-9)
        theta_a = u["automation_setpoint"] + u["automation_setpoint_rate"] * tau
        self.state[ANGLE], self.state[RATE] = self._angle, self._rate
        motor, tau_c = device_step(self.state, theta_a, u["automation_stiffness"], u["automation_integral_gain"], c.pi_tolerance,
                                   c.pi_equal_samples, u["road_feedback_torque"], sp.centering_stiffness,
                                   sp.motor_torque_limit, dt)
        safe = u["safe_state"] > 0.5
        self._sent = float(self.device.command(0.0 if safe else motor, FLAG_SAFE_STATE if safe else FLAG_ENABLED))
        delta = road_wheels_and_vehicle_step(self.state, u["decoupled"], u["road_wheel_command"], sp.steering_ratio,
                                             c.speed, dt, self._veh)
        dev = self.device
        self._out.update(motor_torque=self._sent, automation_torque=self._sent - tau_c if self._sent else 0.0,
                         centering_torque=tau_c, road_wheel_angle=delta,
                         # a device with a torque map (evdev) reports its own torque and saturations
                         device_torque=getattr(dev, "device_torque", self._sent),
                         torque_saturations=getattr(dev, "saturations", 0),
                         torque_saturated_time=getattr(dev, "saturated_time", 0.0))

    def close(self, status: str) -> None:
        try:
            self.device.stop()
        except Exception:
            pass

    def get_state(self):
        return self.state.copy()

    def set_state(self, s):
        self.state[:] = s

    def describe(self):
        return {"kind": "DeviceWheelPlant", "device": self.device.describe(), "vehicle": values(self.vehicle_params),
                "steering": values(self.steering_params), "speed": self.config.speed,
                "physics_period": self.config.physics_period, "nominal_arm_stiffness": self.k_nominal}
