"""Each safety limit stops the run with its named reason; saturation and rate limiting clip."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make_robot
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits, StopReason, Workspace
from tactile_skills.robot.state import JOINT_UPPER, RobotState
from tactile_skills.skills.base import SkillRun


class Constant:
    """A test skill: one reference forever, modified by ``edit`` at the start."""

    name = "constant"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def __init__(self, edit=lambda ref: None) -> None:
        self.edit = edit

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = Reference.hold(state)
        self.edit(ref)
        while True:
            state = yield ref


def run_with(edit, limits: SafetyLimits | None = None, duration: float = 2.0, **robot_kw):
    robot = make_robot(fixtures=[], **robot_kw)
    return loop.run(robot, Constant(edit), CartesianImpedance(), max_duration=duration,
                    safety=SafetyLayer(limits or SafetyLimits()), record=False)


def test_tcp_speed_limit_trips() -> None:
    def shove(ref: Reference) -> None:
        ref.stiffness[:3] = 0.0
        ref.damping_ratio[:3] = 0.0
        ref.wrench_ff[0] = 30.0

    result = run_with(shove, SafetyLimits(tcp_speed_limit=0.15))
    assert result.status == "stopped"
    assert result.stop_reason == StopReason.TCP_SPEED.value
    assert "m/s" in result.detail and "\n" not in result.detail
    assert result.duration_s < 1.0


def test_joint_velocity_limit_trips() -> None:
    def spin(ref: Reference) -> None:
        ref.stiffness[:] = 0.0
        ref.damping_ratio[:] = 0.0
        ref.nullspace_stiffness = 0.0
        ref.wrench_ff[5] = 8.0

    result = run_with(spin, SafetyLimits(tcp_speed_limit=3.0, tcp_angular_speed_limit=10.0,
                                         joint_velocity_limits=(1.0,) * 7))
    assert result.stop_reason == StopReason.JOINT_VELOCITY.value


def test_joint_position_limit_trips() -> None:
    q0 = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, float(JOINT_UPPER[6]) - 0.05)

    def turn(ref: Reference) -> None:
        ref.stiffness[3:] = 0.0
        ref.wrench_ff[5] = -0.3  # the TCP z axis points down: a negative moment turns joint 7 up

    result = run_with(turn, SafetyLimits(joint_margin=0.02), q0=q0)
    assert result.stop_reason == StopReason.JOINT_POSITION.value
    assert "joint 7" in result.detail


def test_workspace_limit_trips() -> None:
    def leave(ref: Reference) -> None:
        ref.p_d[0] += 0.03

    box = Workspace(lower=(0.2, -0.5, 0.0), upper=(0.45, 0.5, 0.8))
    result = run_with(leave, SafetyLimits(workspace=box))
    assert result.stop_reason == StopReason.WORKSPACE.value


def test_non_finite_reference_stops_with_a_named_field() -> None:
    result = run_with(lambda ref: ref.p_d.__setitem__(2, np.nan))
    assert result.stop_reason == loop.REFERENCE_INVALID
    assert "reference.p_d" in result.detail


def test_negative_stiffness_stops_with_a_named_field() -> None:
    result = run_with(lambda ref: ref.stiffness.__setitem__(0, -5.0))
    assert result.stop_reason == loop.REFERENCE_INVALID
    assert "stiffness" in result.detail


def test_non_finite_torque_and_state_are_named() -> None:
    layer = SafetyLayer()
    state = RobotState()
    _, reason = layer.check(state, np.full(7, np.nan))
    assert reason == StopReason.TORQUE_NONFINITE
    state.q[0] = np.inf
    _, reason = layer.check(state, np.zeros(7))
    assert reason == StopReason.STATE_NONFINITE


def test_torque_is_rate_limited_then_saturated() -> None:
    layer = SafetyLayer()
    state = RobotState()
    state.q[:] = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785)
    layer.reset()
    sent = []
    for _ in range(100):
        tau, reason = layer.check(state, np.array([200.0, -200.0, 0.5, 0, 20.0, 0, 0]))
        assert reason is None
        sent.append(tau.copy())
    sent_arr = np.array(sent)
    assert np.abs(np.diff(sent_arr, axis=0)).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(sent_arr[0], [1.0, -1.0, 0.5, 0, 1.0, 0, 0])
    np.testing.assert_allclose(sent_arr[-1], [87.0, -87.0, 0.5, 0, 12.0, 0, 0])
    assert layer.rate_limited_ticks > 0 and layer.saturated_ticks > 0


def test_limits_are_validated() -> None:
    from tactile_skills.config import validate
    from tactile_skills.errors import ConfigError

    with pytest.raises(ConfigError, match="tcp_speed_limit"):
        validate(SafetyLimits, {"tcp_speed_limit": -1}, "safety")
    with pytest.raises(ConfigError, match="workspace"):
        validate(SafetyLimits, {"workspace": {"lower": [0, 0, 0], "upper": [1, -1, 1]}}, "safety")


def test_the_stop_reason_is_in_the_log() -> None:
    result = run_with(lambda ref: ref.p_d.__setitem__(2, np.nan))
    assert result.recording is None  # run_with records nothing; run once more with a recording
    robot = make_robot(fixtures=[])
    result = loop.run(robot, Constant(lambda ref: ref.stiffness.__setitem__(0, -1.0)), CartesianImpedance(),
                      max_duration=1.0)
    assert result.recording is not None
    assert result.recording.metadata["stop_reason"] == loop.REFERENCE_INVALID
    assert "stiffness" in result.recording.metadata["detail"]
