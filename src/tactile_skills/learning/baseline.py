"""Reinforcement learning that does not exploit the constraints: the baseline of seed A.3 §4.1.

The seed compares the hierarchical learner with "reinforcement and deep reinforcement learning
methods that do not exploit the constraints of contact tasks" (§2, [7]). Here that baseline is
the maze task as a user would hand it to RL: the same robot, the same stylus pressed on the same
plate with the same contact wrench, the same safety layer, Cartesian impedance control — but no
CSF controller, no graph, no notion of corridors. The reward is reaching the goal region (1 on
arrival, which ends the episode; 0 otherwise) and an episode is cut after a fixed number of
actions. Every episode is a physical rollout from the start.

Two learners:

* **tabular Q-learning over discretised moves** (always available): the state is the measured
  TCP position rounded to a grid of ``step`` metres anchored at the start, the actions are the
  four moves of ``step`` along ±x, ±y of ``O``, each a minimum-jerk motion of the impedance
  reference from the measured pose to the neighbouring grid point plus a short settle
  (:class:`GridMoves`). A move into a wall ends against the wall and rounds back to the same
  state. The learner is :class:`~tactile_skills.learning.qlearning.QLearner` with textbook
  parameters (:data:`TABULAR_Q`), the moves' outcomes memoised per (state, move) by
  :class:`~tactile_skills.learning.physical.MemoisedEnvironment` (a move's physics depends only
  on where it starts), so the episodes cost the simulator little while their robot time is
  accounted in full.
* **a deep RL agent from stable-baselines3** (optional extra ``rl``): the task as a Gymnasium
  environment (:func:`gym_environment`) with continuous actions — a Cartesian velocity command in
  the plane (``max_speed`` × action ∈ [−1, 1]², held for ``action_period``), observations the
  position relative to the start and the velocity. Every step runs the physics.
  :func:`deep_baseline` trains PPO or SAC in chunks and tests the deterministic policy after each;
  without the extra it reports :data:`SB3_MISSING` and runs nothing.

Success criterion of both (:class:`BaselineResult`): after a learning episode, one rollout of the
greedy (deterministic) policy from the start reaches the goal along a route at most
``route_factor`` (1.25) times as long as the shortest — the counterpart of the hierarchical
learner's optimal sequence of nodes. The learning episodes until then are the physical
rollouts; each test rollout is counted separately. A fixed budget of episodes (or steps) ends a
run that does not succeed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from tactile_skills import loop
from tactile_skills.config import Config
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.graph import EdgeKey
from tactile_skills.learning.physical import GoalPredicate, MemoisedEnvironment, Snapshot, restore, snapshot
from tactile_skills.learning.qlearning import Outcome, QLearner, QLearningConfig
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to

Vec6 = tuple[float, float, float, float, float, float]

#: Message when the optional extra is missing.
SB3_MISSING = ("the deep RL baseline needs the optional extra 'rl' (stable-baselines3, gymnasium, torch): "
               "pip install -e '.[rl]'")

#: Tabular Q-learning as a user would set it up: α 0.5, γ 0.95, ε 0.2, reward 1 at the goal.
TABULAR_Q = QLearningConfig(alpha=0.5, gamma=0.95, epsilon=0.2, reward=1.0, reward_over_steps=False,
                            max_steps=200)

#: The four moves of the grid: +x, +y, −x, −y.
MOVES: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))


class ReachConfig(Config):
    """The motions a user's RL commands (none of this is in the seed).

    Attributes:
        step: grid spacing and move length of the tabular learner (m).
        move_time: duration of one move (s).
        settle_time: hold after a move (s).
        max_speed: speed of the continuous action ±1 (m/s).
        action_period: how long one continuous action is held (s).
        max_actions: continuous episodes are cut after this many actions.
        stiffness: Cartesian stiffness of the impedance reference (N/m ×3, N·m/rad ×3).
    """

    step: float = Field(0.025, gt=0.0)
    move_time: float = Field(0.4, gt=0.0)
    settle_time: float = Field(0.1, ge=0.0)
    max_speed: float = Field(0.1, gt=0.0, le=0.5)
    action_period: float = Field(0.1, gt=0.0)
    max_actions: int = Field(300, ge=1)
    stiffness: Vec6 = (1500.0, 1500.0, 1500.0, 60.0, 60.0, 60.0)


class _Move:
    """Move the impedance reference from the measured pose to ``target`` (m, ``(3,)``), then settle."""

    name = "baseline_move"
    signal_names: tuple[str, ...] = ()

    def __init__(self, target: FloatArray, quat: FloatArray, task: ReachTask) -> None:
        self.target = target
        self.quat = quat
        self.task = task
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        cfg = self.task.config
        ref = self.task.reference(state)
        distance = float(np.linalg.norm(self.target - state.p))
        speed = max(1.875 * distance / cfg.move_time, 1e-3)
        state = yield from move_to(ref, state, self.target, self.quat, speed=speed)
        yield from hold(ref, state, cfg.settle_time)


class _Push:
    """Drive the reference at ``velocity`` (m/s, ``(3,)``) from the measured pose for ``period`` s."""

    name = "baseline_push"
    signal_names: tuple[str, ...] = ()

    def __init__(self, velocity: FloatArray, period: float, task: ReachTask) -> None:
        self.velocity = velocity
        self.period = period
        self.task = task
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = self.task.reference(state)
        start = ref.p_d.copy()
        ref.twist_d[:3] = self.velocity
        t0 = state.t
        while state.t - t0 < self.period:
            np.multiply(self.velocity, state.t - t0, out=ref.p_d)
            ref.p_d += start
            state = yield ref


class ReachTask:
    """The maze as a plain reaching task on the robot (module docstring).

    The robot's pose at construction is the start of every episode.

    Args:
        robot: the simulated robot, at the start.
        goal: the goal predicate on the measured pose (the same as the hierarchical learner's).
        contact_wrench: wrench (N, N·m) in ``O`` held throughout, ``(6,)``.
        config: the motions.
        safety: limits of the safety layer (default: the scene's).
    """

    def __init__(self, robot: MujocoRobot, goal: GoalPredicate, contact_wrench: FloatArray,
                 config: ReachConfig | None = None, safety: SafetyLimits | None = None) -> None:
        self.robot = robot
        self.goal = goal
        self.contact_wrench = np.asarray(contact_wrench, dtype=float).reshape(6)
        self.config = config or ReachConfig()
        self.safety = safety or robot.scene.config.safety
        self.controller = CartesianImpedance()
        state = robot.read()
        self.start_p = state.p.copy()
        self.start_q = state.quat.copy()
        self.q_null = state.q.copy()
        self.start: Snapshot = snapshot(robot)
        #: robot time of every motion run (s)
        self.robot_time_s = 0.0
        self.safety_stops = 0

    def reference(self, state: RobotState) -> Reference:
        """An impedance reference at the measured position, at the start's height and orientation."""
        p = state.p.copy()
        p[2] = self.start_p[2]
        ref = Reference(phase="baseline", p_d=p, quat_d=self.start_q, q_null=self.q_null,
                        stiffness=np.asarray(self.config.stiffness))
        ref.wrench_ff = self.contact_wrench
        return ref

    def reset(self) -> None:
        restore(self.robot, self.start)

    def pose(self) -> tuple[FloatArray, FloatArray]:
        state = self.robot.read()
        return state.p.copy(), state.quat.copy()

    def move(self, target_xy: FloatArray) -> float:
        """Move to the grid point ``target_xy`` (m, ``(2,)``); returns the robot time (s)."""
        target = np.array([target_xy[0], target_xy[1], self.start_p[2]])
        return self._run(_Move(target, self.start_q, self), 2.0 * self.config.move_time + 1.0)

    def push(self, velocity_xy: FloatArray) -> float:
        """Command the planar velocity ``velocity_xy`` (m/s) for one action period; robot time (s)."""
        velocity = np.array([velocity_xy[0], velocity_xy[1], 0.0])
        return self._run(_Push(velocity, self.config.action_period, self), self.config.action_period + 1.0)

    def _run(self, skill: _Move | _Push, limit: float) -> float:
        result = loop.run(self.robot, skill, self.controller, max_duration=limit, safety=SafetyLayer(self.safety),
                          record=False)
        self.robot_time_s += result.duration_s
        self.safety_stops += result.status == "stopped"
        return result.duration_s


class GridMoves(MemoisedEnvironment):
    """The tabular baseline's :class:`~tactile_skills.learning.qlearning.Environment`.

    Nodes are grid points ``(i, j)`` (numbered as first met; 0 is the start), actions the four
    moves as edge keys ``(node, target node, move)``; the node reached is the measured position
    rounded to the grid.
    """

    def __init__(self, task: ReachTask) -> None:
        self.task = task
        self._ids: dict[tuple[int, int], int] = {(0, 0): 0}
        self._cells: list[tuple[int, int]] = [(0, 0)]
        super().__init__(task.robot, 0)

    def node(self, cell: tuple[int, int]) -> int:
        """The node of grid cell ``(i, j)`` (steps along x and y from the start), numbered on first use."""
        if cell not in self._ids:
            self._ids[cell] = len(self._cells)
            self._cells.append(cell)
        return self._ids[cell]

    def point(self, node: int) -> FloatArray:
        """The grid point of ``node`` (m, ``(2,)``)."""
        i, j = self._cells[node]
        return self.task.start_p[:2] + self.task.config.step * np.array([i, j], dtype=float)

    def actions(self, node: int) -> list[EdgeKey]:
        i, j = self._cells[node]
        return [(node, self.node((i + di, j + dj)), k) for k, (di, dj) in enumerate(MOVES)]

    def is_goal(self, node: int) -> bool:
        p = np.array([*self.point(node), self.task.start_p[2]])
        return self.task.goal(p, self.task.start_q)

    def _run(self, action: EdgeKey) -> Outcome:
        before, _ = self.task.pose()
        duration = self.task.move(self.point(action[1]))
        after, _ = self.task.pose()
        rel = (after[:2] - self.task.start_p[:2]) / self.task.config.step
        node = self.node((round(float(rel[0])), round(float(rel[1]))))
        return Outcome(node, float(np.linalg.norm(after - before)), duration)


@dataclass(frozen=True)
class BaselineResult:
    """How long a baseline learner took to succeed (module docstring).

    Attributes:
        method: e.g. ``tabular-q`` or ``sb3-ppo``.
        seed: the learner's seed.
        succeeded: the greedy policy reached the goal within the budget.
        rollouts: learning episodes until success (the budget if it did not succeed).
        test_rollouts: greedy test rollouts run.
        robot_time_s: robot time of all learning and test rollouts until then (s).
        steps: actions executed in those rollouts.
        budget: the budget: episodes (tabular) or actions (deep RL).
    """

    method: str
    seed: int
    succeeded: bool
    rollouts: int
    test_rollouts: int
    robot_time_s: float
    steps: int
    budget: int


def tabular_baseline(env: GridMoves, seed: int, budget: int, max_moves: int,
                     config: QLearningConfig = TABULAR_Q) -> BaselineResult:
    """Tabular Q-learning over :class:`GridMoves` until the greedy rollout reaches the goal in at
    most ``max_moves`` moves."""
    learner = QLearner(config, seed=seed)
    time0, steps0 = env.equivalent_time_s, env.steps
    for episode in range(1, budget + 1):
        learner.episode(env)
        greedy = learner.greedy_rollout(env)
        if greedy is not None and len(greedy) - 1 <= max_moves:
            return BaselineResult("tabular-q", seed, True, episode, episode, env.equivalent_time_s - time0,
                                  env.steps - steps0, budget)
    return BaselineResult("tabular-q", seed, False, budget, budget, env.equivalent_time_s - time0,
                          env.steps - steps0, budget)


def sb3_available() -> bool:
    """Whether the optional extra ``rl`` is installed."""
    try:
        import gymnasium  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def gym_environment(task: ReachTask) -> Any:
    """The task as a :class:`gymnasium.Env` with continuous actions (module docstring).

    Raises:
        ImportError: with :data:`SB3_MISSING` when gymnasium is not installed.
    """
    try:
        import gymnasium as gym
    except ImportError:
        raise ImportError(SB3_MISSING) from None
    cfg = task.config
    span = 0.5

    class MazeReachEnv(gym.Env):
        """Observation ``[(x − x₀)/0.5 m, (y − y₀)/0.5 m, vx/v_max, vy/v_max]`` (clipped to ±10);
        action: the planar velocity command over ``max_speed``, ∈ [−1, 1]²."""

        def __init__(self) -> None:
            self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(4,), dtype=np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
            self.actions_taken = 0
            #: episodes started (each a physical rollout) and actions executed in all of them
            self.episodes = 0
            self.total_actions = 0

        def _obs(self) -> np.ndarray:
            state = task.robot.read()
            rel = (state.p[:2] - task.start_p[:2]) / span
            obs = np.array([*rel, *(state.twist[:2] / cfg.max_speed)], dtype=np.float32)
            return np.clip(obs, -10.0, 10.0)

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
                  ) -> tuple[np.ndarray, dict[str, Any]]:
            super().reset(seed=seed)
            task.reset()
            self.actions_taken = 0
            self.episodes += 1
            return self._obs(), {}

        def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
            a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
            duration = task.push(cfg.max_speed * a)
            self.actions_taken += 1
            self.total_actions += 1
            p, q = task.pose()
            reached = bool(task.goal(p, q))
            truncated = not reached and self.actions_taken >= cfg.max_actions
            return self._obs(), float(reached), reached, truncated, {"robot_time_s": duration}

    return MazeReachEnv()


def deep_baseline(make_task: Callable[[], ReachTask], seed: int, budget_steps: int, test_every: int,
                  max_length: float, algorithm: Literal["PPO", "SAC"] = "PPO",
                  hyperparameters: dict[str, Any] | None = None) -> BaselineResult | str:
    """Train a stable-baselines3 agent in chunks of ``test_every`` actions (PPO collects whole
    rollouts of its ``n_steps``, so a chunk may run longer), testing the deterministic policy after
    each chunk on a second simulation, until it reaches the goal along a path of at most
    ``max_length`` (m) or ``budget_steps`` training actions were executed. ``hyperparameters`` go to
    the algorithm (its defaults otherwise). Returns :data:`SB3_MISSING` (and runs nothing) without
    the extra ``rl``."""
    if not sb3_available():
        return SB3_MISSING
    import stable_baselines3 as sb3

    train_task, test_task = make_task(), make_task()
    train, test = gym_environment(train_task), gym_environment(test_task)
    model = getattr(sb3, algorithm)("MlpPolicy", train, seed=seed, verbose=0, device="cpu", **(hyperparameters or {}))
    tests = 0
    while train.total_actions < budget_steps:
        model.learn(total_timesteps=min(test_every, budget_steps - train.total_actions), reset_num_timesteps=False)
        tests += 1
        obs, _ = test.reset()
        done, reached, length = False, False, 0.0
        before, _ = test_task.pose()
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, reached, truncated, _ = test.step(action)
            after, _ = test_task.pose()
            length += float(np.linalg.norm(after - before))
            before = after
            done = reached or truncated
        if reached and length <= max_length:
            return BaselineResult(f"sb3-{algorithm.lower()}", seed, True, train.episodes, tests,
                                  train_task.robot_time_s + test_task.robot_time_s, train.total_actions, budget_steps)
    return BaselineResult(f"sb3-{algorithm.lower()}", seed, False, train.episodes, tests,
                          train_task.robot_time_s + test_task.robot_time_s, train.total_actions, budget_steps)


def summary(results: list[BaselineResult]) -> dict[str, Any]:
    """Mean and spread of the rollouts to success, and how many runs succeeded."""
    rollouts = np.array([r.rollouts for r in results], dtype=float)
    time_s = np.array([r.robot_time_s for r in results])
    return {
        "method": results[0].method if results else None,
        "runs": len(results),
        "succeeded": sum(r.succeeded for r in results),
        "rollouts": {"mean": float(rollouts.mean()), "std": float(rollouts.std()),
                     "min": float(rollouts.min()), "max": float(rollouts.max())} if results else None,
        "robot_time_s": {"mean": float(time_s.mean()), "std": float(time_s.std())} if results else None,
        "budget": results[0].budget if results else None,
        "lower_bound": any(not r.succeeded for r in results),
    }
