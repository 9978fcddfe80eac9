"""The lowest level of seed A.3 on physics: the CSF controller as the discovery's Explorer.

:class:`ConstraintExplorer` implements :class:`~tactile_skills.learning.discovery.Explorer` on a
simulated robot through the tick loop (:func:`tactile_skills.loop.run`, so the safety layer
applies to every motion):

* :meth:`ConstraintExplorer.probe` first runs a :class:`StartPush`: the
  :class:`~tactile_skills.control.csf.CSFController` in its *guided* mode pushes along the
  search direction ``d`` (the tangent held on ``d``, no probing wrench — seed A.3 §3.3.3
  footnote 3). If within ``start_time`` the pose has not advanced ``start_distance`` (or
  ``start_angle``) along ``d`` — which must exceed the constraint's play — no motion is possible
  that way and the probe returns None. Otherwise a :class:`ConstraintFollow` switches the
  probing wrench on and lets the CSF law follow the constraint (seed A.3 §3.2, Algorithm 1
  lines 8–10), recording a pose every ``sample_distance`` / ``sample_angle`` of motion, until

  - the task's goal predicate holds for the measured pose (``GOAL``; the predicate is armed once
    it has been false, so a probe may leave the goal),
  - the middle level's monitor reports a loop for a recorded pose (``LOOP``),
  - the pose has not moved by ``stall_distance`` / ``stall_angle`` for ``stall_time`` (``STALLED``:
    the constraint allows no further motion along the tangent — a corner turning away from the
    probing wrench, a dead end), or ``max_probe_time`` passed, or the safety layer stopped the
    run (also ``STALLED``; such stops are listed in :attr:`ConstraintExplorer.safety_stops`).

  The trace starts at the pose the probe started from and ends where the robot is when the probe
  returns.
* :meth:`ConstraintExplorer.follow` replays a stored edge (its raw recorded trajectory, re-timed
  to ``follow_speed`` / ``follow_angular_speed`` with a minimum-jerk law along the path) under
  Cartesian impedance with ``follow_stiffness``, then settles (:class:`TrajectoryReplay`). If the
  tracking error exceeds ``block_distance`` / ``block_angle`` the motion is blocked (a locked gate
  or door): :meth:`ConstraintExplorer.execute` returns to the start and reports it, ``follow``
  raises.

Task-specific choices are constructor arguments: the goal predicate, the contact wrench held
in ``O`` during every motion (e.g. pressing the maze stylus on its plate), the CSF gains (which
parts follow, which hold), the speeds and thresholds; the search directions and probing
wrenches come from the discovery call. Robot time is accounted in
:attr:`ConstraintExplorer.robot_time_s` (every run, including pushes that found no motion).

:class:`MemoisedEnvironment` is a Q-learning
:class:`~tactile_skills.learning.qlearning.Environment` on the same simulated robot whose
transitions are executed physically once per (action, world state) — the world state being
what the task's mechanisms hold (a gate, a lock), read from the simulator — and memoised;
:class:`PhysicalEnvironment` executes the task graph's edges that way. An episode costs physics
only for transitions not executed before, while the robot time it would cost on a real robot is
accounted all the same (:attr:`MemoisedEnvironment.equivalent_time_s`). :func:`snapshot` and
:func:`restore` save and restore the simulation for it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field

from tactile_skills import loop
from tactile_skills.config import Config
from tactile_skills.control.csf import CSFController
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.discovery import Monitor, ProbeEnd, Trace
from tactile_skills.learning.graph import EdgeKey, TaskGraph, Trajectory
from tactile_skills.learning.graph_world import Execution
from tactile_skills.learning.qlearning import GraphEnvironment, Outcome
from tactile_skills.motion.cartesian_dmp import continuous_quats
from tactile_skills.motion.interpolation import min_jerk
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.skills.base import SkillRun

#: ``goal(p (3,), q (4,))``: the task's target state, on the measured pose.
GoalPredicate = Callable[[FloatArray, FloatArray], bool]

Vec6 = tuple[float, float, float, float, float, float]


class ExplorerConfig(Config):
    """Speeds and thresholds of :class:`ConstraintExplorer` (none is given in the seed).

    Attributes:
        speed: desired speed along the constraint ``v_d`` (m/s).
        angular_speed: desired angular speed along the rotational constraint ``ω_d`` (rad/s).
        start_distance, start_angle: advance along the search direction (m, rad) that shows
            motion is possible that way; larger than the constraint's play.
        start_time: how long the start push may take to show it (s).
        stall_distance, stall_angle: the pose must move this much (m, rad) ...
        stall_time: ... within this time (s), else the probe has stalled.
        sample_distance, sample_angle: a pose is recorded every this much motion (m, rad).
        max_probe_time: a probe ends (stalled) after this long (s).
        follow_speed, follow_angular_speed: peak speeds of a replay (m/s, rad/s).
        follow_stiffness: Cartesian stiffness of a replay (N/m ×3, N·m/rad ×3) in ``O``.
        settle_time: hold at the end of a replay (s).
        block_distance, block_angle: tracking error (m, rad) that means a replay is blocked.
    """

    speed: float = Field(0.05, gt=0.0, le=0.5)
    angular_speed: float = Field(0.3, gt=0.0, le=2.0)
    start_distance: float = Field(0.004, gt=0.0)
    start_angle: float = Field(0.05, gt=0.0)
    start_time: float = Field(0.6, gt=0.0)
    stall_distance: float = Field(0.002, gt=0.0)
    stall_angle: float = Field(0.02, gt=0.0)
    stall_time: float = Field(0.4, gt=0.0)
    sample_distance: float = Field(0.0025, gt=0.0)
    sample_angle: float = Field(0.025, gt=0.0)
    max_probe_time: float = Field(60.0, gt=0.0)
    follow_speed: float = Field(0.08, gt=0.0, le=0.5)
    follow_angular_speed: float = Field(0.4, gt=0.0, le=2.0)
    follow_stiffness: Vec6 = (1500.0, 1500.0, 1500.0, 60.0, 60.0, 60.0)
    settle_time: float = Field(0.15, ge=0.0)
    block_distance: float = Field(0.01, gt=0.0)
    block_angle: float = Field(0.2, gt=0.0)


@dataclass(frozen=True)
class Snapshot:
    """The simulator's integration state and the last commanded torque (sim only)."""

    state: FloatArray
    tau_cmd: FloatArray


class _Path:
    """Poses recorded every ``sample_distance`` / ``sample_angle`` of motion, with times."""

    def __init__(self, state: RobotState, cfg: ExplorerConfig) -> None:
        self.t0 = state.t
        self.t: list[float] = [0.0]
        self.p: list[FloatArray] = [state.p.copy()]
        self.q: list[FloatArray] = [state.quat.copy()]
        self._d = cfg.sample_distance
        self._a = cfg.sample_angle

    def record(self, state: RobotState) -> bool:
        """Record the pose if it moved far enough from the last sample; True if it did."""
        if not _moved(state.p, state.quat, self.p[-1], self.q[-1], self._d, self._a):
            return False
        self.t.append(state.t - self.t0)
        self.p.append(state.p.copy())
        self.q.append(state.quat.copy())
        return True

    def close(self, state: RobotState) -> Trajectory:
        """The trajectory, ending at ``state`` (appended unless it is the last sample)."""
        if state.t - self.t0 > self.t[-1]:
            self.t.append(state.t - self.t0)
            self.p.append(state.p.copy())
            self.q.append(state.quat.copy())
        return Trajectory(np.array(self.t), np.array(self.p), np.array(self.q))


class _Direction:
    """A search direction ``(6,)`` split into unit linear and angular parts (None where zero)."""

    def __init__(self, direction: ArrayLike) -> None:
        d = np.asarray(direction, dtype=float).reshape(6)
        n_lin, n_ang = float(np.linalg.norm(d[:3])), float(np.linalg.norm(d[3:]))
        if n_lin < 1e-9 and n_ang < 1e-9:
            raise ValueError("a search direction must not be zero")
        self.linear = d[:3] / n_lin if n_lin >= 1e-9 else None
        self.angular = d[3:] / n_ang if n_ang >= 1e-9 else None


def _probe_reference(state: RobotState, direction: _Direction, contact_wrench: FloatArray, q_null: FloatArray,
                     config: ExplorerConfig, phase: str) -> Reference:
    """The CSF reference of a probe: speeds along the search direction, the contact wrench."""
    ref = Reference(phase=phase, p_d=state.p, quat_d=state.quat, q_null=q_null)
    ref.wrench_ff = contact_wrench
    if direction.linear is not None:
        ref.twist_d[:3] = config.speed * direction.linear
    if direction.angular is not None:
        ref.twist_d[3:] = config.angular_speed * direction.angular
    return ref


class StartPush:
    """The start of a probe: push along the search direction until the pose has advanced
    ``start_distance`` / ``start_angle`` along it, at most ``start_time`` (seed A.3 §3.3.3,
    footnote 3). Run it with :attr:`CSFController.guided <tactile_skills.control.csf.CSFController.guided>`
    set, so the push keeps its direction. Records into ``path``; returns whether motion is
    possible that way.
    """

    name = "start_push"
    signal_names: tuple[str, ...] = ()

    def __init__(self, direction: _Direction, path: _Path, contact_wrench: FloatArray, q_null: FloatArray,
                 config: ExplorerConfig) -> None:
        self.direction = direction
        self.path = path
        self.contact_wrench = contact_wrench
        self.q_null = q_null
        self.config = config
        self.signals = np.zeros(0)
        self._local = np.zeros(3)
        self._turn = np.zeros(3)

    def run(self, state: RobotState) -> SkillRun[bool]:
        cfg = self.config
        ref = _probe_reference(state, self.direction, self.contact_wrench, self.q_null, cfg, "push")
        p0, q0 = state.p.copy(), state.quat.copy()
        t0 = state.t
        while not self._advanced(state, p0, q0):
            if state.t - t0 >= cfg.start_time:
                return False
            state = yield ref
            self.path.record(state)
        return True

    def _advanced(self, state: RobotState, p0: FloatArray, q0: FloatArray) -> bool:
        cfg, d = self.config, self.direction
        if d.linear is not None and float((state.p - p0) @ d.linear) >= cfg.start_distance:
            return True
        if d.angular is not None:
            # mju_subQuat gives the turn in q0's own frame; the search direction is in O
            mujoco.mju_subQuat(self._local, state.quat, q0)
            mujoco.mju_rotVecQuat(self._turn, self._local, q0)
            return float(self._turn @ d.angular) >= cfg.start_angle
        return False


class ConstraintFollow:
    """Follow the constraint with the probing wrench until goal, loop or stall (module docstring).

    Args:
        direction: the search direction the probe started in.
        wrench: probing wrench ``[f_s; m_s]`` in the FS frames (N, N·m), seed A.3 eq. (6).
        monitor: the middle level's loop test, called with every pose recorded here (the
            explorer has given it those of the start push).
        goal: the task's goal predicate.
        armed: whether the goal counts from the start (False if the probe starts at the goal).
        path: the probe's recorded poses, continued here.
        contact_wrench: wrench held in ``O`` throughout (N, N·m).
        q_null: nullspace posture (rad).
        config: thresholds and speeds.

    Returns (from ``run``) why the probe ended.
    """

    name = "constraint_follow"
    signal_names: tuple[str, ...] = ()

    def __init__(self, direction: _Direction, wrench: FloatArray, monitor: Monitor, goal: GoalPredicate,
                 armed: bool, path: _Path, contact_wrench: FloatArray, q_null: FloatArray,
                 config: ExplorerConfig) -> None:
        self.direction = direction
        self.wrench = np.asarray(wrench, dtype=float).reshape(6)
        self.monitor = monitor
        self.goal = goal
        self.armed = armed
        self.path = path
        self.contact_wrench = contact_wrench
        self.q_null = q_null
        self.config = config
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[ProbeEnd]:
        cfg, path = self.config, self.path
        ref = _probe_reference(state, self.direction, self.contact_wrench, self.q_null, cfg, "follow")
        ref.wrench_d = self.wrench
        anchor_p, anchor_q, anchor_t = state.p.copy(), state.quat.copy(), state.t
        t0 = state.t
        while True:
            if path.record(state):
                p, q = path.p[-1], path.q[-1]
                at_goal = self.goal(p, q)
                if self.armed and at_goal:
                    return ProbeEnd.GOAL
                self.armed = self.armed or not at_goal
                if self.monitor(p, q):
                    return ProbeEnd.LOOP
            if _moved(state.p, state.quat, anchor_p, anchor_q, cfg.stall_distance, cfg.stall_angle):
                anchor_p[:] = state.p
                anchor_q[:] = state.quat
                anchor_t = state.t
            elif state.t - anchor_t >= cfg.stall_time or state.t - t0 >= cfg.max_probe_time:
                return ProbeEnd.STALLED
            state = yield ref


class TrajectoryReplay:
    """Track a recorded trajectory under impedance, re-timed along its path (minimum jerk).

    The path starts at the robot's pose ``start_p``, ``start_q`` and continues through the
    trajectory's samples: where the robot arrived at a node and where a stored edge leaves it
    can differ by up to the discovery's node tolerance (different passes reach a junction from
    different corridors). The straight approach to the first sample may graze a corner of the
    constraint; the tracking error is only tested for blocking after it.

    Each segment's duration is the longer of its translation at ``follow_speed`` and its
    rotation at ``follow_angular_speed``; the path parameter follows a minimum-jerk law whose
    peak rate (1.875 × mean) keeps those speeds. The reference pose interpolates the samples
    (positions linearly, orientations normalised-linearly: the samples are dense).

    Returns (from ``run``): the :class:`~tactile_skills.learning.graph_world.Execution`; when
    blocked, the robot has come back along the travelled part to the first pose.
    """

    name = "trajectory_replay"
    signal_names: tuple[str, ...] = ()

    def __init__(self, trajectory: Trajectory, start_p: FloatArray, start_q: FloatArray, contact_wrench: FloatArray,
                 q_null: FloatArray, config: ExplorerConfig) -> None:
        self.trajectory = trajectory
        self.contact_wrench = contact_wrench
        self.q_null = q_null
        self.config = config
        self.signals = np.zeros(0)
        p = np.vstack((start_p, trajectory.p))
        q = continuous_quats(np.vstack((start_q, trajectory.q)))
        self._p, self._q = p, q
        self._local = np.zeros(3)
        self._turn = np.zeros(3)
        step_p = np.linalg.norm(np.diff(p, axis=0), axis=1)
        step_a = 2.0 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q[1:], q[:-1])), 0.0, 1.0))
        seg = np.maximum(step_p / config.follow_speed, step_a / config.follow_angular_speed)
        #: path parameter at every sample: the time at constant peak speeds (s)
        self._tau = np.concatenate(([0.0], np.cumsum(seg)))

    @property
    def duration(self) -> float:
        """Duration of the replay without the settling (s)."""
        return 1.875 * float(self._tau[-1])

    def run(self, state: RobotState) -> SkillRun[Execution]:
        cfg = self.config
        ref = Reference(phase="replay", p_d=self._p[0], quat_d=self._q[0], q_null=self.q_null,
                        stiffness=np.asarray(cfg.follow_stiffness))
        ref.wrench_ff = self.contact_wrench
        t0 = state.t
        total = float(self._tau[-1])
        duration = self.duration
        reached = 0.0
        blocked = False
        while reached < total:
            u = (state.t - t0) / duration if duration > 0.0 else 1.0
            s, ds, _ = min_jerk(u)
            reached = total * s if u < 1.0 else total
            self._sample(reached, total * ds / duration if duration > 0.0 else 0.0, ref)
            if reached > self._tau[1] and self._off_track(state, ref):
                blocked = True
                break
            state = yield ref
        length = float(np.sum(np.linalg.norm(np.diff(self._p, axis=0), axis=1)))
        if blocked:
            state = yield from self._back(ref, state, reached)
            length = 2.0 * _arc_to(self._p, self._tau, reached)
        else:
            ref.twist_d[:] = 0.0
            t_end = state.t + cfg.settle_time
            while state.t < t_end:
                state = yield ref
        return Execution(blocked, state.t - t0, length)

    def _back(self, ref: Reference, state: RobotState, reached: float) -> SkillRun[RobotState]:
        """Return from path parameter ``reached`` to the start, as fast as the way there."""
        t0 = state.t
        duration = 1.875 * reached
        while True:
            u = (state.t - t0) / duration if duration > 0.0 else 1.0
            s, ds, _ = min_jerk(u)
            self._sample(reached * (1.0 - s), -reached * ds / duration if duration > 0.0 else 0.0, ref)
            if u >= 1.0:
                break
            state = yield ref
        ref.twist_d[:] = 0.0
        t_end = state.t + self.config.settle_time
        while state.t < t_end:
            state = yield ref
        return state

    def _sample(self, tau: float, rate: float, ref: Reference) -> None:
        """Reference pose at path parameter ``tau`` and twist for ``dτ/dt = rate``."""
        taus = self._tau
        i = min(max(int(np.searchsorted(taus, tau, side="right")) - 1, 0), len(taus) - 2)
        span = float(taus[i + 1] - taus[i])
        f = (tau - float(taus[i])) / span if span > 0.0 else 1.0
        p0, p1, q0, q1 = self._p[i], self._p[i + 1], self._q[i], self._q[i + 1]
        np.subtract(p1, p0, out=ref.twist_d[:3])
        np.multiply(ref.twist_d[:3], f, out=ref.p_d)
        ref.p_d += p0
        np.subtract(q1, q0, out=ref.quat_d)
        ref.quat_d *= f
        ref.quat_d += q0
        ref.quat_d /= _norm4(ref.quat_d)
        # the turn from sample i to i + 1, in O (mju_subQuat gives it in q0's own frame)
        mujoco.mju_subQuat(self._local, q1, q0)
        mujoco.mju_rotVecQuat(self._turn, self._local, q0)
        ref.twist_d[3:] = self._turn
        ref.twist_d *= rate / span if span > 0.0 else 0.0

    def _off_track(self, state: RobotState, ref: Reference) -> bool:
        cfg = self.config
        return _moved(state.p, state.quat, ref.p_d, ref.quat_d, cfg.block_distance, cfg.block_angle)


class ConstraintExplorer:
    """The :class:`~tactile_skills.learning.discovery.Explorer` on a simulated robot.

    The robot's pose at construction is the task's start (:meth:`reset` returns there).

    Args:
        robot: the simulated Franka.
        controller: the CSF controller of the probes (its configuration says which parts of the
            motion follow the constraints and which are held).
        goal: the task's goal predicate on the measured TCP pose.
        config: speeds and thresholds.
        contact_wrench: wrench (N, N·m) in ``O`` held during every probe and replay, ``(6,)``.
        safety: limits of the safety layer (default: the scene's).
        q_null: nullspace posture (rad); default: the joint configuration at construction.
    """

    def __init__(self, robot: MujocoRobot, controller: CSFController, goal: GoalPredicate,
                 config: ExplorerConfig | None = None, *, contact_wrench: ArrayLike = (0.0,) * 6,
                 safety: SafetyLimits | None = None, q_null: ArrayLike | None = None) -> None:
        self.robot = robot
        self.controller = controller
        self.goal = goal
        self.config = config or ExplorerConfig()
        self.contact_wrench = np.asarray(contact_wrench, dtype=float).reshape(6)
        self.safety = safety or robot.scene.config.safety
        state = robot.read()
        self.q_null = state.q.copy() if q_null is None else np.asarray(q_null, dtype=float).reshape(7)
        self.tracker = CartesianImpedance()
        #: robot time of every run so far (s)
        self.robot_time_s = 0.0
        #: probes run (including those that found no motion) and replays run
        self.probes = 0
        self.replays = 0
        #: runs the safety layer stopped (a probe stopped that way counts as stalled)
        self.safety_stops: list[str] = []
        #: the simulation at construction: the task's start
        self.start = snapshot(robot)

    # -- Explorer -------------------------------------------------------------------------

    def pose(self) -> tuple[FloatArray, FloatArray]:
        state = self.robot.read()
        return state.p.copy(), state.quat.copy()

    def probe(self, direction: FloatArray, wrench: FloatArray, monitor: Monitor) -> Trace | None:
        cfg = self.config
        d = _Direction(direction)
        self.probes += 1
        state = self.robot.read()
        path = _Path(state, cfg)
        armed = not self.goal(state.p, state.quat)
        self.controller.guided = True
        try:
            push = self._run(StartPush(d, path, self.contact_wrench, self.q_null, cfg), self.controller,
                             cfg.start_time + 1.0)
        finally:
            self.controller.guided = False
        if not (push.completed and push.skill_result):
            return None
        # the start push's poses go to the monitor first; a loop there ends the probe before
        # the follow starts (a skill must not return before its first reference)
        if any(monitor(p, q) for p, q in zip(path.p[1:], path.q[1:], strict=True)):
            return Trace(path.close(self.robot.read()), ProbeEnd.LOOP)
        follow = ConstraintFollow(d, wrench, monitor, self.goal, armed, path, self.contact_wrench, self.q_null,
                                  cfg)
        result = self._run(follow, self.controller, cfg.max_probe_time + 1.0)
        end = result.skill_result if result.completed and result.skill_result is not None else ProbeEnd.STALLED
        return Trace(path.close(self.robot.read()), end)

    def follow(self, trajectory: Trajectory) -> float:
        run = self.execute(trajectory)
        if run.blocked:
            raise RuntimeError("a replayed edge was blocked (tracking error above block_distance/block_angle)")
        return run.duration_s

    # -- execution ------------------------------------------------------------------------

    def execute(self, trajectory: Trajectory) -> Execution:
        """Replay ``trajectory``; a blocked motion returns to its start (module docstring)."""
        self.replays += 1
        state = self.robot.read()
        skill = TrajectoryReplay(trajectory, state.p, state.quat, self.contact_wrench, self.q_null, self.config)
        limit = 2.0 * skill.duration + 2.0 * self.config.settle_time + 1.0
        result = self._run(skill, self.tracker, limit)
        if not result.completed or result.skill_result is None:
            raise RuntimeError(f"a replay did not complete: {result.status} {result.stop_reason or ''} "
                               f"{result.detail}".strip())
        return result.skill_result

    def _run(self, skill: StartPush | ConstraintFollow | TrajectoryReplay,
             controller: CSFController | CartesianImpedance, limit: float) -> loop.RunResult:
        result = loop.run(self.robot, skill, controller, max_duration=limit, safety=SafetyLayer(self.safety),
                          record=False)
        self.robot_time_s += result.duration_s
        if result.status == "stopped":
            self.safety_stops.append(f"{skill.name}: {result.stop_reason} {result.detail}")
        return result

    def reset(self) -> None:
        """Back to the start pose of the task (a simulator snapshot)."""
        restore(self.robot, self.start)


def snapshot(robot: MujocoRobot) -> Snapshot:
    """The simulation's integration state now (the sensor filters are not included)."""
    m, d = robot.model, robot.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    buf = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, buf, spec)
    return Snapshot(buf, robot.state.tau_cmd.copy())


def restore(robot: MujocoRobot, snap: Snapshot) -> None:
    """Put the simulation back to ``snap``; mechanisms see time run backwards (a reset)."""
    m, d = robot.model, robot.data
    mujoco.mj_setState(m, d, snap.state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(m, d)
    robot.state.tau_cmd[:] = snap.tau_cmd


class MemoisedEnvironment:
    """A Q-learning :class:`~tactile_skills.learning.qlearning.Environment` on the simulated
    robot whose transitions are executed physically once and memoised.

    A transition is keyed by the action and the world state (``world_state()``: what the
    task's mechanisms hold, e.g. whether a gate is locked; None for a world without any). The
    first time a key occurs the action is executed on the robot (:meth:`_run`) from its start
    node: if the robot is not there already, the simulation is put back to the snapshot taken
    when the robot first arrived at that node, and the world state is set with
    ``set_world_state``. Later occurrences reuse the outcome, which is exact as long as the
    physics of an action depends only on the start node and the world state.

    Subclasses give ``actions``, ``is_goal`` and :meth:`_run`.

    Args:
        robot: the simulated robot, at the start node.
        start: the start node.
        world_state: reads the world state from the simulator (hashable).
        set_world_state: sets it, after a snapshot was restored.

    Attributes:
        physical_steps: transitions executed on the robot.
        physical_time_s: robot time of those executions (s).
        steps: all transitions of all episodes.
        equivalent_time_s: robot time all transitions would take on a robot (s).
    """

    def __init__(self, robot: MujocoRobot, start: int, world_state: Callable[[], Hashable] = lambda: None,
                 set_world_state: Callable[[Hashable], None] = lambda state: None) -> None:
        self.robot = robot
        self.start_node = start
        self.world_state = world_state
        self.set_world_state = set_world_state
        self.initial_world_state = world_state()
        self._snapshots: dict[int, Snapshot] = {start: snapshot(robot)}
        self._memo: dict[tuple[EdgeKey, Hashable], tuple[Outcome, Hashable]] = {}
        self._world: Hashable = self.initial_world_state
        self._physical: tuple[int, Hashable] | None = (start, self.initial_world_state)
        self.physical_steps = 0
        self.physical_time_s = 0.0
        self.steps = 0
        self.equivalent_time_s = 0.0

    @property
    def nodes_reached(self) -> int:
        """Nodes the robot has physically been at."""
        return len(self._snapshots)

    def reset(self) -> int:
        self._world = self.initial_world_state
        return self.start_node

    def step(self, action: EdgeKey) -> Outcome:
        key = (action, self._world)
        if key not in self._memo:
            self._memo[key] = self._execute(action)
        outcome, self._world = self._memo[key]
        self.steps += 1
        self.equivalent_time_s += outcome.duration_s
        return outcome

    def _execute(self, action: EdgeKey) -> tuple[Outcome, Hashable]:
        u = action[0]
        if self._physical != (u, self._world):
            restore(self.robot, self._snapshots[u])
            self.set_world_state(self._world)
        outcome = self._run(action)
        after = self.world_state()
        self._snapshots.setdefault(outcome.node, snapshot(self.robot))
        self._physical = (outcome.node, after)
        self.physical_steps += 1
        self.physical_time_s += outcome.duration_s
        return outcome, after

    def _run(self, action: EdgeKey) -> Outcome:
        """Execute ``action`` on the robot, which is at its start node."""
        raise NotImplementedError


class PhysicalEnvironment(MemoisedEnvironment, GraphEnvironment):
    """The task graph's edges executed by the explorer (:meth:`ConstraintExplorer.execute`).

    A blocked edge leaves the robot at its start node, so the transition depends on the history
    (seed A.3 §4.1: the maze exit unlocks only after state four was visited).

    Args:
        explorer: executes the edges; its robot must be at the graph's start node.
        graph: the discovered task graph (start and goal set).
        world_state, set_world_state: see :class:`MemoisedEnvironment`.
    """

    def __init__(self, explorer: ConstraintExplorer, graph: TaskGraph,
                 world_state: Callable[[], Hashable] = lambda: None,
                 set_world_state: Callable[[Hashable], None] = lambda state: None) -> None:
        GraphEnvironment.__init__(self, graph)
        MemoisedEnvironment.__init__(self, explorer.robot, self.start, world_state, set_world_state)
        self.explorer = explorer

    def _run(self, action: EdgeKey) -> Outcome:
        run = self.explorer.execute(self.graph.edge(action).trajectory)
        return Outcome(action[0] if run.blocked else action[1], run.length_m, run.duration_s)


def _moved(p: FloatArray, q: FloatArray, p_ref: FloatArray, q_ref: FloatArray, distance: float,
           angle: float) -> bool:
    """True if ``(p, q)`` is at least ``distance`` (m) or ``angle`` (rad) away from the reference."""
    x0, x1, x2 = p.tolist()
    r0, r1, r2 = p_ref.tolist()
    d0, d1, d2 = x0 - r0, x1 - r1, x2 - r2
    if d0 * d0 + d1 * d1 + d2 * d2 >= distance * distance:
        return True
    w0, w1, w2, w3 = q.tolist()
    v0, v1, v2, v3 = q_ref.tolist()
    dot = min(abs(w0 * v0 + w1 * v1 + w2 * v2 + w3 * v3), 1.0)
    return 2.0 * math.acos(dot) >= angle


def _norm4(q: FloatArray) -> float:
    w, x, y, z = q.tolist()
    return math.sqrt(w * w + x * x + y * y + z * z)


def _arc_to(p: FloatArray, tau: FloatArray, reached: float) -> float:
    """Path length (m) of the positions up to path parameter ``reached``."""
    i = int(np.searchsorted(tau, reached, side="right"))
    return float(np.sum(np.linalg.norm(np.diff(p[: max(i, 1) + 1], axis=0), axis=1)))
