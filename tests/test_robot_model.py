"""The Panda model: torque motors with Franka limits, 1 ms step, gravity compensated, tools and TCPs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from conftest import make_robot
from tactile_skills.errors import ModelNotFoundError
from tactile_skills.robot.state import TORQUE_LIMITS
from tactile_skills.sim import panda
from tactile_skills.sim.tools import TOOL_TYPES


def test_arm_actuators_are_torque_motors_with_franka_limits() -> None:
    robot = make_robot(fixtures=[])
    m = robot.model
    assert m.opt.timestep == 0.001
    for i, limit in enumerate(TORQUE_LIMITS):
        assert m.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        assert m.actuator_gainprm[i, 0] == 1.0
        assert m.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
        np.testing.assert_allclose(m.actuator_forcerange[i], [-limit, limit])
        np.testing.assert_allclose(m.actuator_ctrlrange[i], [-limit, limit])


def test_gravity_is_compensated_by_the_backend() -> None:
    """Zero commanded torque holds the arm still: controllers never add gravity."""
    # Exact-model property: only the ideal profile compensates the plant's true gravity
    # (franka adds ĝ ≠ g and unmodelled friction, so the arm sags and τ_ext reads the error).
    robot = make_robot(tool={"type": "polishing_disc"}, fixtures=[], sensors={"profile": "ideal"})
    q0 = robot.read().q.copy()
    for _ in range(1000):
        robot.read()
        robot.write(np.zeros(7))
    state = robot.read()
    assert np.abs(state.q - q0).max() < 1e-6
    assert np.abs(state.tau_ext).max() < 0.1


def test_a_commanded_torque_moves_the_joint() -> None:
    robot = make_robot(fixtures=[])
    q0 = robot.read().q.copy()
    tau = np.zeros(7)
    tau[6] = 0.5
    for _ in range(200):
        robot.read()
        robot.write(tau)
    assert robot.read().q[6] > q0[6] + 0.01


@pytest.mark.parametrize("tool", TOOL_TYPES)
def test_every_tool_mounts_with_a_tcp_beyond_the_fingers(tool: str) -> None:
    robot = make_robot(tool={"type": tool}, fixtures=[])
    state = robot.read()
    d = robot.data
    flange = d.site_xpos[robot.scene.flange_site]
    reach = float(np.dot(state.p - flange, state.R[:, 2]))
    assert reach > 0.11, f"{tool} TCP only {reach} m from the flange"
    np.testing.assert_allclose(state.R, d.site_xmat[robot.scene.flange_site].reshape(3, 3), atol=1e-12)


def test_peg_dimensions_are_configurable() -> None:
    short = make_robot(tool={"type": "peg", "length": 0.02}, fixtures=[]).read().p
    long = make_robot(tool={"type": "peg", "length": 0.05}, fixtures=[]).read().p
    # The TCP points down in the default posture: a 30 mm longer peg puts it 30 mm lower.
    assert short[2] - long[2] == pytest.approx(0.03, abs=1e-9)


def test_gripper_stays_usable() -> None:
    robot = make_robot(fixtures=[])
    robot.set_gripper(0.0)
    for _ in range(1500):
        robot.read()
        robot.write(np.zeros(7))
    assert robot.read().gripper_width < 0.01
    robot.set_gripper(0.08)
    for _ in range(1500):
        robot.read()
        robot.write(np.zeros(7))
    assert robot.read().gripper_width > 0.07


def test_missing_model_names_menagerie_root(monkeypatch: pytest.MonkeyPatch) -> None:
    class Unreachable:
        def spec(self, name: str) -> None:
            raise OSError("Name or service not known")

    monkeypatch.setattr(panda.mm, "get", lambda name: Unreachable())
    with pytest.raises(ModelNotFoundError, match="MENAGERIE_ROOT") as info:
        panda.panda_spec()
    assert "\n" not in str(info.value)
