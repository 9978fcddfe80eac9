"""Cartesian impedance control: tracking, stability, compliance, nullspace decoupling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_robot
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import quat_from_euler, quat_multiply, rotation_error
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to


class MoveAndHold:
    name = "move"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def __init__(self, offset: np.ndarray, rotation: np.ndarray) -> None:
        self.offset = offset
        self.rotation = rotation

    def run(self, state: RobotState) -> SkillRun[np.ndarray]:
        ref = Reference.hold(state)
        goal_q = quat_multiply(self.rotation, state.quat)
        goal_p = state.p + self.offset
        state = yield from move_to(ref, state, goal_p, goal_q, speed=0.2)
        state = yield from hold(ref, state, 1.0)
        return np.r_[state.p - goal_p, rotation_error(goal_q, state.quat)]


def test_tracks_a_move_and_settles() -> None:
    robot = make_robot(tool={"type": "peg"}, fixtures=[])
    skill = MoveAndHold(np.array([0.05, -0.08, 0.06]), quat_from_euler("xyz", [0.2, -0.15, 0.3]))
    result = loop.run(robot, skill, CartesianImpedance(), max_duration=10.0)
    assert result.completed, result.detail
    error = result.skill_result
    assert np.linalg.norm(error[:3]) < 1e-3
    assert np.linalg.norm(error[3:]) < 5e-3
    rec = result.recording
    tracking = np.linalg.norm(rec.signal("state.p") - rec.signal("reference.p_d"), axis=1)
    assert tracking.max() < 0.01  # the feed-forward keeps the lag below 1 cm during the move


def test_disturbed_arm_returns_without_oscillation() -> None:
    """After an initial 3 cm offset the TCP converges monotonically enough: the energy decays."""
    robot = make_robot(fixtures=[])
    state = robot.read()
    ref = Reference.hold(state)
    ref.p_d[2] += 0.03
    controller = CartesianImpedance()
    errors = []
    for _ in range(3000):
        robot.write(controller.torque(state, ref))
        state = robot.read()
        errors.append(np.linalg.norm(ref.p_d - state.p))
    errors_arr = np.array(errors)
    # Default (franka) sensing: the backend's gravity compensation ĝ ≠ g and the unmodelled joint
    # friction leave a steady-state error of (ĝ − g)/K plus the stiction band, 0.5–1.6 mm at
    # K = 1000 N/m over seeds 0–3 (this seed: 0.54 mm; ideal sensing: < 1e-9 m). So the arm must
    # come to rest near the reference, not on it: < 2 mm, and still (< 20 µm over the last 0.5 s).
    assert errors_arr[-1] < 2e-3
    assert np.ptp(errors_arr[-500:]) < 2e-5  # settled, not oscillating or creeping
    assert errors_arr.max() <= 0.0301  # no overshoot beyond the start error
    assert errors_arr[1500:].max() < 0.002


@given(st.floats(200, 3000), st.floats(0.3, 1.5))
@settings(max_examples=5, deadline=None)
def test_static_compliance_matches_the_stiffness(k: float, xi: float) -> None:
    """A steady 4 N push displaces the TCP by 4/k metres along the push."""
    robot = make_robot(fixtures=[], sensors={"tau_ext_noise_std": 0.0})
    state = robot.read()
    ref = Reference.hold(state)
    ref.stiffness[:3] = k
    ref.damping_ratio[:3] = xi
    tool = robot.model.body("hand").id
    controller = CartesianImpedance()
    for _ in range(2500):
        robot.data.xfrc_applied[tool, :3] = [0.0, 4.0, 0.0]
        robot.write(controller.torque(state, ref))
        state = robot.read()
    assert abs((state.p[1] - ref.p_d[1]) - 4.0 / k) < 0.1 * 4.0 / k + 2e-4


def test_nullspace_torque_does_not_disturb_the_task() -> None:
    """The posture task lives in the dynamically consistent nullspace: J̄ᵀ τ_null = 0."""
    robot = make_robot(fixtures=[])
    state = robot.read()
    ref = Reference.hold(state)
    ref.q_null[:] = state.q + 0.3
    ref.nullspace_stiffness = 30.0
    with_null = CartesianImpedance(nullspace=True).torque(state, ref).copy()
    without = CartesianImpedance(nullspace=False).torque(state, ref).copy()
    tau_null = with_null - without
    assert np.linalg.norm(tau_null) > 0.01
    task_wrench = state.Lambda @ state.M_inv_JT.T @ tau_null
    np.testing.assert_allclose(task_wrench, 0.0, atol=1e-8)


def test_damping_uses_the_task_space_inertia() -> None:
    robot = make_robot(fixtures=[])
    state = robot.read()
    ref = Reference.hold(state)
    state.twist[:] = [0.1, 0, 0, 0, 0, 0]
    controller = CartesianImpedance(nullspace=False)
    controller.torque(state, ref)
    expected = -2 * ref.damping_ratio[0] * np.sqrt(ref.stiffness[0] * state.Lambda[0, 0]) * 0.1
    assert controller.signals[0] == pytest.approx(expected, rel=1e-12)
