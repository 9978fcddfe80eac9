"""Sub-skills every skill composes with ``yield from``: moves, holds, guarded moves."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray, rotation_error
from tactile_skills.motion.interpolation import CartesianMinJerk, min_jerk_duration
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun


def move_to(ref: Reference, state: RobotState, p_goal: FloatArray, quat_goal: FloatArray | None = None,
            speed: float = 0.1, angular_speed: float = 0.5, phase: str | None = None) -> SkillRun[RobotState]:
    """Move the reference from its current pose to the goal with a minimum-jerk law.

    The move starts where the reference is (not where the robot is), so a move after contact
    does not jump. Returns the state at the end of the move.
    """
    quat_goal = ref.quat_d.copy() if quat_goal is None else np.asarray(quat_goal, dtype=float)
    dist = float(np.linalg.norm(np.asarray(p_goal) - ref.p_d))
    angle = float(np.linalg.norm(rotation_error(quat_goal, ref.quat_d)))
    duration = min_jerk_duration(dist, angle, speed, angular_speed)
    move = CartesianMinJerk(ref.p_d, ref.quat_d, p_goal, quat_goal, duration)
    if phase is not None:
        ref.phase = phase
    t0 = state.t
    while True:
        done = move.sample(state.t - t0, ref.p_d, ref.quat_d, ref.twist_d, ref.accel_d)
        if done:
            ref.twist_d[:] = 0.0
            ref.accel_d[:] = 0.0
            return state
        state = yield ref


def hold(ref: Reference, state: RobotState, duration: float, phase: str | None = None) -> SkillRun[RobotState]:
    """Keep the reference unchanged for ``duration`` seconds; return the last state."""
    if phase is not None:
        ref.phase = phase
    t_end = state.t + duration
    while state.t < t_end:
        state = yield ref
    return state


def move_until(ref: Reference, state: RobotState, velocity: FloatArray, stop: Callable[[RobotState], bool],
               max_distance: float, phase: str | None = None) -> SkillRun[tuple[RobotState, bool]]:
    """Drive the reference at a constant ``velocity`` (m/s, ``(3,)`` in ``O``) until ``stop(state)``.

    Returns ``(state, stopped)``: ``stopped`` is False when ``max_distance`` (m) was travelled
    without the condition. The reference stays where it was when the condition fired.
    """
    if phase is not None:
        ref.phase = phase
    v = np.asarray(velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed <= 0.0:
        raise ValueError("move_until needs a non-zero velocity")
    start = ref.p_d.copy()
    t0 = state.t
    ref.twist_d[:3] = v
    ref.twist_d[3:] = 0.0
    ref.accel_d[:] = 0.0
    while True:
        if stop(state):
            ref.twist_d[:] = 0.0
            return state, True
        travelled = speed * (state.t - t0)
        if travelled >= max_distance:
            ref.twist_d[:] = 0.0
            return state, False
        ref.p_d[:] = start + v * (state.t - t0)
        state = yield ref


def settle_on(ref: Reference, state: RobotState, p_goal: FloatArray, tolerance: float, max_time: float,
              gain: float = 4.0, mask: FloatArray | None = None) -> SkillRun[tuple[RobotState, bool]]:
    """Bring the *measured* TCP onto ``p_goal`` (m, ``(3,)`` in ``O``) by integral action on the reference.

    An impedance-controlled arm stops short of its reference by the force its unmodelled
    gravity and its joint stiction hold against the stiffness (on a real arm up to ~1.5 mm at
    1000 N/m); the encoders still measure where the tip is. Each tick

        p_d ← p_d + gain · P (p_goal − p) Δt,        P = diag(mask)

    (``gain`` in 1/s; ``mask`` selects the axes of ``O`` that are servoed, default all) until
    ``‖P (p_goal − p)‖ < tolerance`` (m) or ``max_time`` (s) has passed. Returns
    ``(state, settled)``.
    """
    goal = np.asarray(p_goal, dtype=float)
    axes = np.ones(3) if mask is None else np.asarray(mask, dtype=float)
    err = np.zeros(3)
    ref.twist_d[:] = 0.0
    ref.accel_d[:] = 0.0
    t0 = state.t
    t_last = state.t
    while True:
        np.subtract(goal, state.p, out=err)
        err *= axes
        if float(np.linalg.norm(err)) < tolerance:
            return state, True
        if state.t - t0 >= max_time:
            return state, False
        ref.p_d += (gain * (state.t - t_last)) * err
        t_last = state.t
        state = yield ref
