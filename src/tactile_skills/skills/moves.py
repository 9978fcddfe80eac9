"""Sub-skills every skill composes with ``yield from``: moves, holds, guarded moves."""

from __future__ import annotations

import math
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


def guarded_move(ref: Reference, state: RobotState, velocity: FloatArray, force: Callable[[RobotState], float],
                 threshold: float, max_distance: float, arm: float = 0.0003, baseline: float = 0.15,
                 overrun: float = 0.005, adjust: Callable[[Reference, RobotState], None] | None = None,
                 phase: str | None = None) -> SkillRun[tuple[RobotState, bool, float]]:
    """Drive the reference at ``velocity`` (m/s, ``(3,)`` in ``O``) until the resisting force rises
    ``threshold`` (N) above the move's own drag.

    On a real arm the joints' friction after the torque sensors reads as an external force
    opposing the motion (a few newtons on the ``franka`` sensing profile, more at breakaway), so
    a fixed threshold on ``force(state)`` — the force opposing the move, N — fires in free
    motion. Contact is therefore taken relative to the drag ``F̄``: once the measured TCP has
    moved ``arm`` (m) along the move, ``F̄`` is the mean of ``force`` over the next ``baseline``
    (s), capped at ``threshold``, and contact is ``force − F̄ > threshold``. A TCP that has not
    moved at all is against something from the start: contact when ``force > 2 · threshold``.
    ``adjust(ref, state)``, if given, is called every tick after the reference has advanced
    (e.g. force control along another axis). Returns ``(state, touched, F̄)``; ``touched`` is
    False when the measured TCP travelled ``max_distance`` (m) along the move without contact,
    or the reference got ``overrun`` (m) further than that (the TCP lags the reference by the
    joints' stiction deadband, ~2–3 mm at 1000 N/m on the ``franka`` profile, so a distance
    counted on the reference would stop short). The reference stays where it was when contact
    came.
    """
    if phase is not None:
        ref.phase = phase
    v = np.asarray(velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed <= 0.0:
        raise ValueError("guarded_move needs a non-zero velocity")
    direction = v / speed
    start = float(direction @ state.p)
    t_last = state.t
    t_base = math.inf
    travelled = 0.0
    drag_sum, drag_n, drag = 0.0, 0, 0.0
    ref.twist_d[:3] = v
    ref.twist_d[3:] = 0.0
    ref.accel_d[:] = 0.0
    while True:
        f = force(state)
        if t_base == math.inf and float(direction @ state.p) - start > arm:
            t_base = state.t + baseline
        if t_base - baseline <= state.t < t_base:
            drag_sum += f
            drag_n += 1
            drag = min(drag_sum / drag_n, threshold)
        if (f - drag > threshold) if state.t >= t_base else (t_base == math.inf and f > 2.0 * threshold):
            ref.twist_d[:] = 0.0
            return state, True, drag
        if float(direction @ state.p) - start >= max_distance or travelled >= max_distance + overrun:
            ref.twist_d[:] = 0.0
            return state, False, drag
        step = speed * (state.t - t_last)
        t_last = state.t
        ref.p_d += step * direction
        travelled += step
        if adjust is not None:
            adjust(ref, state)
        state = yield ref
