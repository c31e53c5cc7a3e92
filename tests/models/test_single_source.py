"""One home for each constant of the spec (issue 17): Table 3.1, K_C, J_S, J_H in
``models.steering``, the motor's limit in ``models.rig_params``; every other place derives from them."""

import ast
import inspect
from pathlib import Path

import sharedsteer
from sharedsteer.automation.torque import (MAX_MOTOR_TORQUE_NM, TABLE_3_1_AUTOMATION_STIFFNESS, PIGains,
                                           ProportionalGains, table_3_1_gains)
from sharedsteer.driver.synthetic import SyntheticDriver
from sharedsteer.hil.emulator import ArmProfile
from sharedsteer.hil.evdev_wheel import calibration_for_device
from sharedsteer.hil.keyboard import KeyboardWheel
from sharedsteer.hil.plant import DeviceWheelPlant
from sharedsteer.hil.rig import RigLimits
from sharedsteer.hil.wheels import torque_map_for
from sharedsteer.models.arm import ArmImpedanceFit
from sharedsteer.models.rig import RIG
from sharedsteer.models.steering import (ARM_INERTIA, CENTERING_STIFFNESS, TABLE_3_1, WHEEL_INERTIA,
                                         InteractionParams, SteeringParams)
from sharedsteer.scenarios.scenario import Scenario


def _default(fn, name):
    return inspect.signature(fn).parameters[name].default


def test_the_automation_stiffness_of_the_torque_laws_is_table_3_1s():
    assert TABLE_3_1_AUTOMATION_STIFFNESS == {k: p.automation_stiffness for k, p in TABLE_3_1.items()}
    for scheme, p in TABLE_3_1.items():
        assert table_3_1_gains(scheme).automation_stiffness == p.automation_stiffness
    g = ProportionalGains()
    assert g.automation_stiffness == TABLE_3_1["coupled_low"].automation_stiffness
    assert g.centering_stiffness == CENTERING_STIFFNESS


def test_wheel_constants_have_one_value_everywhere():
    for p in (SteeringParams(), InteractionParams(), *TABLE_3_1.values()):
        assert (p.centering_stiffness, p.wheel_inertia, p.arm_inertia) == (CENTERING_STIFFNESS, WHEEL_INERTIA, ARM_INERTIA)
    assert _default(SyntheticDriver.__init__, "wheel_feel") == (CENTERING_STIFFNESS, 0.0, 0.0, WHEEL_INERTIA)


def test_the_motor_limit_is_the_rigs_stall_torque_at_the_wheel():
    limit = RIG.stall_torque_at_wheel
    assert RIG.torque_limit == limit  # k_u V_s = G T_s, exactly
    assert Scenario().motor_torque_limit == limit
    assert SteeringParams().motor_torque_limit == limit
    assert MAX_MOTOR_TORQUE_NM == PIGains().max_torque == ProportionalGains().max_torque == limit
    # the wire protocol takes it from models.rig_params (no numba there)
    assert RigLimits().max_torque_nm == limit
    assert _default(torque_map_for, "rig_limit_nm") == limit
    assert _default(calibration_for_device, "rig_limit_nm") == limit


def test_the_arm_fit_and_the_hil_arms_read_table_3_1():
    fit = ArmImpedanceFit()
    rows = [TABLE_3_1[k] for k in ("manual", "coupled_low", "coupled_high")]
    assert fit.arm_stiffness == tuple(r.arm_stiffness for r in rows)
    assert fit.arm_damping == tuple(r.arm_damping for r in rows)
    manual, low = TABLE_3_1["manual"], TABLE_3_1["coupled_low"]
    assert (ArmProfile().arm_stiffness, ArmProfile().arm_damping) == (manual.arm_stiffness, manual.arm_damping)
    kb = {n: _default(KeyboardWheel.__init__, n) for n in ("arm_stiffness", "arm_damping", "relaxed_stiffness",
                                                            "relaxed_damping")}
    assert kb == {"arm_stiffness": low.arm_stiffness, "arm_damping": low.arm_damping,
                  "relaxed_stiffness": manual.arm_stiffness, "relaxed_damping": manual.arm_damping}
    assert _default(DeviceWheelPlant.__init__, "nominal_arm_stiffness") == manual.arm_stiffness


# K_A and B_H (Table 3.1), K_C, J_H, J_S and the motor's 66 N m: the only modules allowed to write them as
# numbers in code (docstrings and comments are text, not ast.Constant floats, so they may show them)
_HOMES = {
    5.96: {"models/steering.py"}, 18.46: {"models/steering.py"}, 1.98: {"models/steering.py"},
    0.094: {"models/steering.py"}, 0.048: {"models/steering.py"},
    0.725: {"models/steering.py"},  # Table 3.1 B_H at 3.3 N m (3.8 and 0.56 also size figures)
    66.0: {"models/rig_params.py"},
}


def test_spec_constants_are_written_as_numbers_only_in_their_home():
    root = Path(sharedsteer.__file__).parent
    found = {v: set() for v in _HOMES}
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, float) and node.value in found:
                found[node.value].add(path.relative_to(root).as_posix())
    assert found == _HOMES
