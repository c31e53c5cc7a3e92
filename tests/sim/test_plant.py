"""The virtual plant's reported wheel acceleration and what a driver makes out from it."""

from __future__ import annotations

import numpy as np
import pytest

from sharedsteer.driver.synthetic import DriverObservation, DriverParams, SyntheticDriver
from sharedsteer.models.rig import RIG
from sharedsteer.models.steering import rig_steering_params
from sharedsteer.models.vehicle_catalog import get_vehicle
from sharedsteer.road.centerline import Centerline, Straight
from sharedsteer.sim.plant import PlantConfig, VehiclePlant


def _plant(period=0.01, pwm_period=RIG.pwm_period):
    v = get_vehicle("hmmwv")
    steering = rig_steering_params(steering_ratio=v.steering_ratio)
    return VehiclePlant(v.body, steering, PlantConfig(speed=10.0, pwm_period=pwm_period), period=period), steering


def _inputs(plant, t):
    u = {name: 0.0 for name in plant.inputs}
    # a driver pulling towards a sine through a stiff arm, across the friction's stick and reversals
    u.update(driver_setpoint=0.2 * np.sin(2.0 * t), driver_setpoint_rate=0.4 * np.cos(2.0 * t),
             arm_stiffness=15.0, arm_damping=1.2)
    return u


def test_the_reported_acceleration_is_the_one_the_next_physics_step_takes():
    # semi-implicit Euler: rate_next = rate + dt * acc(state) with the inputs held; the plant's
    # steering_acceleration at the end of each 10 ms exchange must be that acc of the end state
    plant, _ = _plant()
    step = VehiclePlant(plant.vehicle_params, plant.steering_params, plant.config, period=plant.config.physics_period)
    plant.reset(None)
    step.reset(None)
    checked = 0
    for k in range(300):
        t = 0.01 * k
        u = _inputs(plant, t)
        plant.advance(t, u)
        out = plant.output(t + 0.01)
        # one more physics step from the end state, the driver's setpoint continued
        state, buf = plant.get_state()
        step.set_state((state.copy(), buf.copy()))
        u_next = dict(u, driver_setpoint=u["driver_setpoint"] + 0.01 * u["driver_setpoint_rate"])
        step.advance(t + 0.01, u_next)
        dt = plant.config.physics_period
        assert step.output(0.0)["steering_rate"] == pytest.approx(
            out["steering_rate"] + dt * out["steering_acceleration"], rel=0.0, abs=1e-12)
        checked += abs(out["steering_rate"]) < 0.05  # stick and reversal instants are among them
    assert checked > 0


def test_with_no_automation_the_driver_makes_out_no_external_torque_and_with_one_the_motor_s():
    # the driver's feel of the wheel (centering, damping, friction, inertia) matches the rig's:
    # with the acceleration at the instant, the external torque it makes out is the motor's
    # held command exactly (0 with no automation), also where friction stops the wheel, where
    # the change of the rate over 10 ms gave up to 1.4 N m of phantom torque (and differs here by
    # 0.015 N m, far beyond the tolerance)
    line = Centerline.from_segments([Straight(500.0)])
    for automation_stiffness in (0.0, 5.96):
        plant, steering = _plant()
        plant.reset(None)
        driver = SyntheticDriver(DriverParams(), lane_offset=0.0, centerline=line, vehicle_half_width=1.0,
                                 road_half_width=4.0, rng=np.random.default_rng(0),
                                 wheel_feel=(steering.centering_stiffness, steering.wheel_damping,
                                             steering.wheel_friction, steering.inertia))
        for k in range(300):
            t = 0.01 * k
            u = _inputs(plant, t)
            u.update(automation_setpoint=0.1, automation_stiffness=automation_stiffness)
            plant.advance(t, u)
            o = plant.output(t + 0.01)
            obs = DriverObservation(time=t + 0.01, x=o["x"], y=o["y"], heading=o["heading"], speed=10.0,
                                    station=o["x"], lateral_offset=o["y"], steering_angle=o["steering_angle"],
                                    steering_rate=o["steering_rate"], felt_torque=0.0,
                                    hand_torque=-o["driver_torque"], steering_acceleration=o["steering_acceleration"])
            felt = driver._external_torque(obs, 0.01)
            assert felt == pytest.approx(o["automation_torque"], abs=1e-9)
