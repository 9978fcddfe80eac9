"""What the mechanism experiments (seed A.3 §4.2–4.4: ``door``, ``gearbox``, ``plate-lamp``) share.

Each experiment (:mod:`~tactile_skills.experiments.door`, :mod:`~tactile_skills.experiments.gearbox`,
:mod:`~tactile_skills.experiments.plate_lamp`) builds one mechanism in front of the Panda, placed
so that the part the robot holds is at the TCP of the ready pose (the seed's kinesthetically
taught grasp pose, :func:`build_robot`), closes the grasp, and runs the three levels of seed
A.3: the CSF controller (:class:`~tactile_skills.control.csf.CSFController`) probing through
:class:`~tactile_skills.learning.physical.ConstraintExplorer`, graph discovery
(:func:`~tactile_skills.learning.discovery.discover`) and Q-learning
(:class:`~tactile_skills.learning.qlearning.QLearner`, seed parameters α = 0.9, γ = 0.92,
ε = 0.8, r = 20/k). Grading reads the mechanisms' ground truth; the learner sees only measured
poses and what a person taught it (:mod:`~tactile_skills.learning.task`).

Convergence is counted on :meth:`QLearner.greedy_plan`, which fails on a tied choice instead of
taking the first edge (that tie-break can look like a learned policy).

Here: the rig (placing the fixture, the operator's guided moves), Q-learning of one task on a
graph over the seeds with its statistics, and the figures.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.csf import CSFPart
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.discovery import Discovery
from tactile_skills.learning.graph import EdgeKey, TaskGraph
from tactile_skills.learning.qlearning import (
    Environment,
    EpisodeRecord,
    QLearner,
    QLearningConfig,
    episodes_to_converge,
)
from tactile_skills.log.plots import save
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.fixtures import Fixture
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to

F = TypeVar("F", bound=Fixture)

#: Q-learning runs per task (seed A.3 Fig. 7/9: 20).
SEEDS = 20
#: Orientation of the held parts: an impedance about the start orientation (N·m/rad); the
#: door handle and the gear lever are held through a ball joint, so this only keeps the hand
#: steady (the robot is compliant in orientation towards the part, seed A.3 §4.3).
HAND_HOLD = CSFPart(follow=False, stiffness=30.0, max_lag=0.05)
#: Probing force magnitude f₀ (N), seed A.3 §4.
F0 = 7.0
#: Q-learning with a constant goal reward 20 instead of the seed's 20/k (see QLearningConfig;
#: the maze experiment makes the same deviation).
CONSTANT_REWARD = QLearningConfig(reward_over_steps=False)


@cache
def ready_tcp() -> tuple[float, float, float]:
    """The TCP position (m) of the robot's ready pose, where every task's grasp point is put."""
    robot = MujocoRobot(Scene.from_config(SceneConfig()))
    p = robot.read().p
    return (float(p[0]), float(p[1]), float(p[2]))


def place_at_grip(grip_local: Sequence[float]) -> list[float]:
    """Fixture position (m) that puts ``grip_local`` (fixture frame, no rotation) at the ready TCP."""
    return [float(t - g) for t, g in zip(ready_tcp(), grip_local, strict=True)]


def build_robot(fixture: F, grip_local: Sequence[float]) -> tuple[MujocoRobot, F]:
    """The robot with ``fixture`` placed so that its ``grip_local`` point is at the ready TCP, and
    the placed fixture (as compiled into the scene)."""
    config = {**fixture.model_dump(), "pos": place_at_grip(grip_local)}
    robot = MujocoRobot(Scene.from_config(SceneConfig.model_validate({"fixtures": [config]})))
    placed = robot.scene.config.fixture(fixture.name)
    assert isinstance(placed, type(fixture))
    return robot, placed


class GuidedMoves:
    """The operator's guidance (a human-demonstrated transition, seed A.3 §4.4 states 1 and 4):
    impedance moves through ``waypoints`` (positions m, orientations; None keeps the current
    one) with ``stiffness`` (default: the seed's impedance), then a short hold."""

    name = "human_demonstration"
    signal_names: tuple[str, ...] = ()

    def __init__(self, waypoints: Sequence[tuple[FloatArray, FloatArray | None]], speed: float = 0.08,
                 stiffness: FloatArray | None = None) -> None:
        self.waypoints = list(waypoints)
        self.speed = speed
        self.stiffness = stiffness
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = Reference.hold(state, self.stiffness)
        for p, q in self.waypoints:
            state = yield from move_to(ref, state, p, q, speed=self.speed)
        yield from hold(ref, state, 0.3)


def guide(robot: MujocoRobot, waypoints: Sequence[tuple[FloatArray, FloatArray | None]],
          stiffness: FloatArray | None = None) -> float:
    """Run the operator's guidance (:class:`GuidedMoves`); returns its robot time (s)."""
    result = loop.run(robot, GuidedMoves(waypoints, stiffness=stiffness), CartesianImpedance(), max_duration=30.0,
                      safety=None, record=False)
    if not result.completed:
        raise RuntimeError(f"the demonstrated move did not complete: {result.stop_reason} {result.detail}")
    return result.duration_s


def stats(values: Sequence[float | int | None]) -> dict[str, Any]:
    done = [float(v) for v in values if v is not None]
    return {"mean": float(np.mean(done)) if done else None, "std": float(np.std(done)) if done else None,
            "converged_seeds": len(done), "seeds": len(values)}


def fmt(st: dict[str, Any]) -> str:
    """A :func:`stats` result as ``mean ± std (converged/seeds)``."""
    if st["mean"] is None:
        return f"not converged (0/{st['seeds']})"
    return f"{st['mean']:.1f} ± {st['std']:.1f} ({st['converged_seeds']}/{st['seeds']})"


def decided_plan(learner: QLearner, env: Environment) -> list[EdgeKey] | None:
    """The edges of :meth:`QLearner.greedy_plan`, or None (a miss or a tied choice)."""
    greedy = learner.greedy_plan(env)
    return None if greedy is None else greedy[0]


@dataclass
class GraphLearning:
    """Q-learning of one task on its graph over seeds: the states visited per episode (seed A.3
    Fig. 9/11), the episode after which the decided greedy plan (:meth:`QLearner.greedy_plan`) stays
    shortest, and the final plan of the first seed."""

    cost: list[list[int]]
    converged: list[int | None]
    plan: list[EdgeKey] | None


def learn_graph_task(env: Environment, config: QLearningConfig, optimal: int, episodes: int) -> GraphLearning:
    """:data:`SEEDS` runs of ``episodes`` episodes; ``optimal`` is the shortest plan's length."""
    cost, converged, first_plan = [], [], None
    for seed in range(SEEDS):
        learner = QLearner(config, seed=seed)
        records, plan = [], None
        for e in range(1, episodes + 1):
            steps, length, duration, reached = learner.episode(env)
            plan = decided_plan(learner, env)
            records.append(EpisodeRecord(e, steps, length, duration, reached, None if plan is None else len(plan)))
        cost.append([r.steps + 1 for r in records])
        converged.append(episodes_to_converge(records, optimal))
        if seed == 0:
            first_plan = plan
    return GraphLearning(cost, converged, first_plan)


def save_graph(ctx: ExperimentContext, graph: TaskGraph, name: str) -> None:
    """Write the discovered graph (:meth:`TaskGraph.to_dict`) as JSON beside the figures."""
    ctx.path(name).write_text(json.dumps(graph.to_dict()))


def graph_figure(ctx: ExperimentContext, discovery: Discovery, axes: tuple[int, int], title: str, name: str,
                 labels: dict[int, str] | None = None) -> Path:
    """The discovered graph over its recorded passes (seed A.3 Fig. 8/10/12)."""
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    for trace in discovery.traces:
        p = trace.trajectory.p[:, list(axes)]
        ax.plot(p[:, 0], p[:, 1], color="0.6", lw=0.7, alpha=0.8, zorder=0)
    discovery.graph.draw(ax, axes=axes, trajectories=False, title=title)
    for node, text in (labels or {}).items():
        xy = discovery.graph.position(node)[list(axes)]
        ax.annotate(text, (float(xy[0]), float(xy[1])), xytext=(6, 6), textcoords="offset points", fontsize=8,
                    color="tab:red")
    return save(fig, ctx.path(name))


def band_figure(ctx: ExperimentContext, curves: dict[str, np.ndarray], optimal: dict[str, float], ylabel: str,
                title: str, name: str) -> Path:
    """Learning cost per episode over seeds: median and 70 % band (seed A.3 Fig. 7/9/11)."""
    fig, axes = plt.subplots(1, len(curves), figsize=(5.0 * len(curves), 3.8), squeeze=False)
    for ax, (label, cost) in zip(axes[0], curves.items(), strict=True):
        episodes = np.arange(1, cost.shape[1] + 1)
        lo, mid, hi = np.nanpercentile(cost, [15, 50, 85], axis=0)
        ax.plot(episodes, mid, label="median")
        ax.fill_between(episodes, lo, hi, alpha=0.25, label="70 % band")
        ax.axhline(optimal[label], color="k", ls="--", lw=0.8, label=f"optimal ({optimal[label]:g})")
        ax.set_title(f"{title}: {label}", fontsize=9)
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    return save(fig, ctx.path(name))
