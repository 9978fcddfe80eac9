"""Seed A.3 §4.2–4.4: learning a locked door, a manual gearbox and a licence-plate lamp on physics.

Each experiment builds one mechanism (:mod:`tactile_skills.sim.door`, :mod:`~tactile_skills.sim.gearbox`,
:mod:`~tactile_skills.sim.plate_lamp`) in front of the Panda, placed so that the part the robot
holds is at the TCP of the ready pose (the seed's kinesthetically taught grasp pose), closes the
grasp, and runs the three levels of seed A.3: the CSF controller
(:class:`~tactile_skills.control.csf.CSFController`) probing through
:class:`~tactile_skills.learning.physical.ConstraintExplorer`, graph discovery
(:func:`~tactile_skills.learning.discovery.discover`) and Q-learning
(:class:`~tactile_skills.learning.qlearning.QLearner`, seed parameters α = 0.9, γ = 0.92,
ε = 0.8, r = 20/k). Grading reads the mechanisms' ground truth; the learner sees only measured
poses.

* ``door`` — the door starts locked for the discovery; Q(λ) on κ = 3 histories with α = 0.1
  (deviations from the seed's κ = 1 and α = 0.9, see :data:`DOOR_Q`) learns one policy for
  locked and unlocked doors (the lock state of each episode alternates and is not observed).
  Edges are executed physically by :class:`~tactile_skills.learning.physical.PhysicalEnvironment`
  (outcomes memoised per (edge, cam state)). The graph's shortest path and every seed's final
  learned policy are executed on a locked and on an unlocked door and graded by the hinge.
* ``gearbox`` — discovery from third gear with in-plane wall-following wrenches and a press
  down (reverse); then Q-learning of every shift between two gears on the graph (transitions do
  not depend on the history, seed A.3 §4.1), the seed's two missing shifts 2→3 and 3→4 in
  particular (Fig. 11), with the seed's reward 20/k and with a constant reward 20 (a deviation, as
  in the maze experiment: with 20/k and α = 0.9 a long exploratory episode overwrites the goal's
  value and the greedy policy loops); the shifts learned with the constant reward are executed on
  the robot and graded by the engaged gear.
* ``plate-lamp`` — the cover's and the bulb's disassembly graphs; between them the operator's
  moves (scripted, reported as human-demonstrated); Q-learning of the bulb's sequence on its
  graph, which the disassembly executes; then assembly by the reversed plans (replayed stiffer,
  :data:`ASSEMBLY_STIFFNESS`, and ended by a press) and the reversed operator moves, graded by
  the clip and the bulb's notch.

Convergence is counted on :meth:`QLearner.greedy_plan`, which fails on a tied choice instead of
taking the first edge (that tie-break can look like a learned policy).
"""

from __future__ import annotations

import json
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from functools import cache
from itertools import pairwise
from pathlib import Path
from typing import Any, TypeVar, cast

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np

from tactile_skills import loop
from tactile_skills.control.csf import CSFConfig, CSFController, CSFPart
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.learning.discovery import Discovery, DiscoveryConfig, discover
from tactile_skills.learning.graph import EdgeKey, TaskGraph, Trajectory
from tactile_skills.learning.physical import ConstraintExplorer, ExplorerConfig, GoalPredicate, PhysicalEnvironment
from tactile_skills.learning.qlearning import (
    Environment,
    EpisodeRecord,
    GraphEnvironment,
    QLearner,
    QLearningConfig,
    episodes_to_converge,
    shortest_path_plan,
)
from tactile_skills.log.plots import save
from tactile_skills.log.report import Comparison
from tactile_skills.robot.mujoco_robot import MujocoRobot
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.door import Door, DoorMechanism
from tactile_skills.sim.fixtures import Fixture
from tactile_skills.sim.gearbox import GEARS, Gearbox, GearboxMechanism
from tactile_skills.sim.plate_lamp import PlateLamp, PlateLampMechanism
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


# -- shared ------------------------------------------------------------------------------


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


# -- door ----------------------------------------------------------------------------------

#: The door's search directions: press the handle down, lift it, pull, push (seed A.3 §4.2:
#: "forces and torques in random directions"; the handle and the door move in these).
DOOR_DIRECTIONS = ((0.0, 0.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
                   (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
#: Reward angle (seed A.3 §4.2: 20°) and the door stop of our mock-up (the seed's robot could
#: not open further either).
DOOR_GOAL_DEG = 20.0
DOOR_STOP_DEG = 24.0
#: The task's own goal test on the measured grip, 1.5° beyond the graded angle so that the
#: open state still counts as open after the door closer has taken up the robot's compliance.
DOOR_GOAL_MARGIN_DEG = 1.5
#: The key states of the door for these directions: closed (A), handle down (B), handle up
#: (D), open (C) — seed A.3 Fig. 8.
DOOR_NODES_TRUE = 4
DOOR_DISCOVERY = DiscoveryConfig(path_tolerance=0.005, node_tolerance=0.02, min_divergence=0.02, kappa=1,
                                 explore_goal=False)
#: Q-learning of the door: the seed's γ, ε and reward 20/k, but not its κ = 1 and α = 0.9.
#:
#: * κ = 3. The seed picks κ so that the states are Markov (§3.3.1). Our graph splits the
#:   handle's stroke at the start node A (between B, handle down, and D, hook thrown), and the
#:   hook is a push-push cam, so whether the door is locked is the hidden start state and the
#:   parity of the lifts since. A failed pull shows up as the state (B, B); κ = 1 forgets it at
#:   the next step: (A, B) "lifted after a failed pull" (throw the hook next) is the same state
#:   as a random lift from B on a door of unknown state (pull first). Measured with the seed's
#:   α and with α = 0.1, λ = 0.9: 0/20 and 3/20 seeds converge in 60 episodes. With any finite
#:   κ a policy can wash the failure out of its window by moving back and forth into a state
#:   whose value averages locked and unlocked doors; κ = 3 is the smallest window that keeps the
#:   failure in every state from the failed pull to the throw of the hook, (B, B) → (A, B, B)
#:   → (D, A, B, B) (κ = 2: 17/20 converged, 8 losses of a general policy over the seeds;
#:   κ = 3: 20/20, 2 losses; κ = 4: 20/20, 1 loss — same α, λ, 60 episodes).
#: * α = 0.1. The first pull at B succeeds on an unlocked door and fails on a locked one, and
#:   every aliased state mixes both, so the transitions are stochastic for the learner; a
#:   constant gain averages over about 1/α visits, while α = 0.9 keeps the last outcome and the
#:   greedy policy flips after every locked episode (κ = 3, λ = 0.9: α = 0.9 converges in 6/20
#:   seeds, α = 0.05–0.2 in 19–20/20).
#: * λ = 0.9 (Watkins's traces, seed §4.2 "enhanced with eligibility traces", λ not given; as in
#:   the locked maze).
#: The seed's reward 20/k is kept: a constant reward converged in fewer seeds (κ = 2, α = 0.1,
#: λ = 0.9: 6/20 against 17/20), as 20/k also charges the detours that wash out the window.
#: The figures above were measured before the cam re-armed half-way down (sim/door.py); with the
#: repeatable cam, quick runs (40 episodes) converge in 1/20 seeds (κ = 1, α = 0.9), 5/20 (κ = 1,
#: α = 0.1), 19/20 (κ = 2, α = 0.1) and the full run (κ = 3) in 20/20 after 15.7 ± 11.8 episodes.
#: Neither the traces nor less exploration rescue κ = 1 (quick runs, converged seeds of 20):
#: naive Q(λ) (``--set traces=naive``, λ = 0.9) 3/20 (α = 0.9), 2/20 (α = 0.3), 2/20 (α = 0.1);
#: ε = 0.2 10/20 (α = 0.9), 12/20 after 8.3 ± 8.7 (α = 0.1); ε = 0.5 4/20 (α = 0.9), 14/20 after
#: 13.3 ± 12.7 (α = 0.1). Less exploration speeds up κ = 3 but converges in fewer seeds: α = 0.1,
#: ε = 0.5 17/20 after 8.1 ± 4.8; ε = 0.2 12/20 after 9.2 ± 3.8.
DOOR_Q = QLearningConfig(kappa=3, alpha=0.1, trace_decay=0.9)


@dataclass
class DoorRig:
    robot: MujocoRobot
    door: Door
    mech: DoorMechanism
    explorer: ConstraintExplorer


def door_rig(locked: bool = True) -> DoorRig:
    door = Door(name="door", open_limit_deg=DOOR_STOP_DEG, locked=locked)
    robot, fixture = build_robot(door, door.grip)
    mech = fixture.attach(robot)
    robot.read()
    mech.grasp.close(robot.data)
    goal_angle = math.radians(DOOR_GOAL_DEG + DOOR_GOAL_MARGIN_DEG)

    def goal(p: FloatArray, q: FloatArray) -> bool:
        return fixture.opening_angle(p) >= goal_angle

    explorer = ConstraintExplorer(robot, CSFController(CSFConfig(rotation=HAND_HOLD)), goal)
    return DoorRig(robot, fixture, mech, explorer)


@dataclass
class DoorLearning:
    """Q-learning of the door over seeds: learning cost per episode, convergence, and each seed's
    final decided greedy plans (:func:`decided_plan`) for an unlocked and a locked door."""

    cost: dict[str, list[list[int]]] = field(default_factory=lambda: {"unlocked": [], "locked": []})
    greedy: dict[str, list[list[int | None]]] = field(default_factory=lambda: {"unlocked": [], "locked": []})
    converged: list[int | None] = field(default_factory=list)
    plans: dict[str, list[list[EdgeKey] | None]] = field(default_factory=lambda: {"unlocked": [], "locked": []})


def learn_door(env: PhysicalEnvironment, unlocked_optimal: int, episodes: int, config: QLearningConfig) -> DoorLearning:
    """Q(λ) on κ-histories; episodes alternate unlocked / locked (the learner is not told).

    Alternating gives every seed the same, balanced share of both doors; nothing in a κ-history
    tells the learner the episode's number, so the door is unknown to it all the same.

    After every episode the greedy policy (:meth:`QLearner.greedy_plan`, which fails on a tied
    choice) of the one Q table is rolled out on an unlocked and on a locked door; the run has
    converged at the first episode after which, for every remaining episode, it opens the
    unlocked door along its shortest path and also opens the locked door — the general policy of
    seed A.3 §4.2.
    """
    out = DoorLearning()
    for seed in range(SEEDS):
        learner = QLearner(config, seed=seed)
        costs: dict[str, list[int]] = {"unlocked": [], "locked": []}
        greedy: dict[str, list[int | None]] = {"unlocked": [], "locked": []}
        plans: dict[str, list[EdgeKey] | None] = {}
        general = []
        for e in range(episodes):
            kind = "locked" if e % 2 else "unlocked"
            env.initial_world_state = (kind == "locked", True)
            steps, _, _, _ = learner.episode(env)
            costs[kind].append(steps)
            for label in ("unlocked", "locked"):
                env.initial_world_state = (label == "locked", True)
                plan = plans[label] = decided_plan(learner, env)
                greedy[label].append(None if plan is None else len(plan))
            general.append(greedy["unlocked"][-1] == unlocked_optimal and greedy["locked"][-1] is not None)
        converged = None
        for e in range(episodes, 0, -1):
            if not general[e - 1]:
                break
            converged = e
        for label in ("unlocked", "locked"):
            out.cost[label].append(costs[label])
            out.greedy[label].append(greedy[label])
            out.plans[label].append(plans[label])
        out.converged.append(converged)
    return out


def execute_on_physics(rig: DoorRig, env: PhysicalEnvironment, locked: bool, plan: Sequence[EdgeKey] | None) -> bool:
    """Execute an edge sequence on the robot from the start; True if the door opens (truth)."""
    if plan is None:
        return False
    rig.explorer.reset()
    rig.mech.set_lock(locked)
    node = env.start
    for key in plan:
        if key[0] != node:
            break
        run = rig.explorer.execute(env.graph.edge(key).trajectory)
        node = key[0] if run.blocked else key[1]
    return rig.mech.door_angle() >= math.radians(DOOR_GOAL_DEG)


@experiment("door", "Learning to open a door with a hook lock, locked or not", "seed A.3 §4.2, Fig. 8-9",
            options={"kappa": "previous nodes κ in a learner's state (default 3)",
                     "alpha": "learning rate α (default 0.1)", "epsilon": "exploration rate ε (default 0.8)",
                     "trace_decay": "eligibility trace decay λ (default 0.9)",
                     "traces": "watkins (default) or naive Q(λ) traces"})
def door_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the lever handle of a door whose hook lock is thrown by lifting the handle
    (a push-push cam); the latch is released by pressing it down. It discovers the door's graph by
    probing down, up, pull and push with the CSF controller from a locked door (κ = 1), then
    learns with Q(λ) on κ-histories (:data:`DOOR_Q`) one policy that opens the door whether it is
    locked or not; each episode's edges are executed on the robot (memoised per lock state). The
    graph's shortest path and each seed's final learned policy are executed on a locked and an
    unlocked door and graded on the hinge angle (> 20°)."""
    episodes = 40 if ctx.quick else 60
    config = ctx.config_options(QLearningConfig, DOOR_Q, ("kappa", "alpha", "epsilon", "trace_decay", "traces"))
    ctx.progress("discovering the door's graph", 0.05)
    rig = door_rig(locked=True)
    found = discover(rig.explorer, DOOR_DIRECTIONS, [(0.0,) * 6], DOOR_DISCOVERY)
    graph = found.graph
    if graph.goal is None:
        raise RuntimeError("the door's discovery never opened the door")
    save_graph(ctx, graph, "door_graph.json")
    rig.explorer.reset()
    rig.mech.set_lock(True)
    def set_cam(state: Hashable) -> None:
        lock_set, armed = cast(tuple[bool, bool], state)
        rig.mech.set_lock(lock_set, armed)

    env = PhysicalEnvironment(rig.explorer, graph, rig.mech.cam_state, set_cam)
    unlocked_optimal = int(nx.shortest_path_length(nx.DiGraph(graph.nx), graph.start, graph.goal))
    ctx.progress("Q-learning over 20 seeds", 0.4)
    learning = learn_door(env, unlocked_optimal, episodes, config)
    ctx.progress("grading the learned policy on the robot", 0.8)
    # executed after the last use of env: these runs move the robot behind the memo's back
    runs: dict[tuple[bool, tuple[EdgeKey, ...] | None], bool] = {}

    def opens(locked: bool, plan: Sequence[EdgeKey] | None) -> bool:
        """Every distinct plan is executed once per lock state (the physics is the same)."""
        key = (locked, None if plan is None else tuple(plan))
        if key not in runs:
            runs[key] = execute_on_physics(rig, env, locked, plan)
        return runs[key]

    opened = {label: [opens(label == "locked", plan) for plan in learning.plans[label]]
              for label in ("unlocked", "locked")}
    shortest_plan = shortest_path_plan(graph)
    shortest = {label: opens(label == "locked", shortest_plan) for label in ("unlocked", "locked")}
    general_truth = [u and lk for u, lk in zip(opened["unlocked"], opened["locked"], strict=True)]
    conv = stats(learning.converged)
    final_greedy = {label: [g[-1] for g in learning.greedy[label]] for label in ("unlocked", "locked")}
    metrics: dict[str, Any] = {
        "nodes_found": len(graph),
        "nodes_true": DOOR_NODES_TRUE,
        "edges_found": len(graph.edges),
        "exploration_time_s": found.exploration_time_s,
        "probes": found.probes,
        "episodes_to_converge": {**conv, "per_seed": learning.converged},
        "episodes": episodes,
        "q_learning": config.model_dump(),
        "unlocked_optimal_steps": unlocked_optimal,
        "final_greedy_steps": final_greedy,
        "shortest_path_opens": shortest,
        "learned_policy_opens_door_truth": {**{label: sum(v) for label, v in opened.items()},
                                            "both": sum(general_truth), "seeds": SEEDS,
                                            "per_seed": general_truth},
        "physical_transitions": env.physical_steps,
        "physical_time_s": env.physical_time_s,
        "equivalent_learning_time_s": env.equivalent_time_s,
        "safety_stops": rig.explorer.safety_stops,
    }
    assert graph.start is not None
    locked_cost = float(np.median([float(c) for c in final_greedy["locked"] if c is not None] or [math.nan]))
    labels = {graph.start: "A (closed)", graph.goal: "C (open)"}
    figures = [
        graph_figure(ctx, found, (0, 2), "door: discovered graph (x-z of the grip)", "door_graph.png", labels),
        band_figure(ctx, {k: np.array(v, dtype=float) for k, v in learning.cost.items()},
                    {"unlocked": float(unlocked_optimal), "locked": locked_cost},
                    "states visited before opening", "door", "door_learning.png"),
    ]
    comparisons = [
        Comparison("episodes to a general policy (locked and unlocked)",
                   fmt(conv), "≈ 7 (6 on average)",
                   f"Q(λ), κ = {config.kappa}, α = {config.alpha:g}, λ = {config.trace_decay:g} (seed: κ = 1, "
                   "α = 0.9); episodes alternate unlocked/locked; the greedy policy must open both doors to the "
                   "end of the run"),
        Comparison("final learned policies that open both doors (hinge > 20°)",
                   f"{sum(general_truth)} / {SEEDS}", "general policy learned",
                   "every seed's final greedy plans executed on the robot, graded by the mechanism"),
        Comparison("nodes found / true", f"{len(graph)} / {DOOR_NODES_TRUE}", "A, B, C, D (Fig. 8)", ""),
        Comparison("shortest path on a locked door", "opens" if shortest["locked"] else "fails",
                   "fails (§5)", "Dijkstra on the edges' lengths, executed blindly, graded by the hinge angle"),
    ]
    notes = ["The door's hook is thrown by a push-push cam on the handle's lift (a mechanism model); "
             "the lock blocks the door by contact (tongues and keepers).",
             "No probe starts at the open door (the task ends there, seed Algorithm 1 line 8)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


# -- gearbox -------------------------------------------------------------------------------

#: In-plane search directions of the knob (seed A.3 §4.3: "all Cartesian axes").
GEAR_DIRECTIONS = ((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
                   (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0, 0.0, 0.0))
#: Probing wrenches in the FS frame ``[t n b]`` (the normal is carried from +z): ±f₀ along the
#: in-plane binormal (wall following), then −f₀ along the normal, i.e. pressing down (the
#: seed's "negative binormal", which in its frame was z).
GEAR_WRENCHES = ((0.0, 0.0, F0, 0.0, 0.0, 0.0), (0.0, 0.0, -F0, 0.0, 0.0, 0.0), (0.0, -F0, 0.0, 0.0, 0.0, 0.0))
GEAR_DISCOVERY = DiscoveryConfig(path_tolerance=0.006, node_tolerance=0.015, min_divergence=0.015)
#: A node within this distance (m) of a gear's or a neutral junction's knob position is that state.
GEAR_MATCH = 0.012
#: The seed's two shifts learned by Q-learning after the discovery (Fig. 11).
SEED_SHIFTS = (("2", "3"), ("3", "4"))


def gear_rig() -> tuple[MujocoRobot, Gearbox, GearboxMechanism, ConstraintExplorer]:
    gb = Gearbox(name="gearbox")
    robot, fixture = build_robot(gb, (gb.throw, 0.0, gb.knob_height))
    mech = fixture.attach(robot)
    mech.set_lever(fixture.throw, 0.0)
    robot.read()
    mech.grasp.close(robot.data)
    fifth = fixture.knob_world(*fixture.gear_positions["5"])

    def goal(p: FloatArray, q: FloatArray) -> bool:
        return float(np.linalg.norm(p[:2] - fifth[:2])) <= GEAR_MATCH

    explorer = ConstraintExplorer(robot, CSFController(CSFConfig(rotation=HAND_HOLD)), goal)
    return robot, fixture, mech, explorer


def gear_states(graph: TaskGraph, gb: Gearbox) -> dict[int, str]:
    """The semantic map of seed A.3 §4.3: node → gear or neutral junction, by the knob position."""
    names = {**gb.gear_positions, **gb.neutral_positions}
    out = {}
    for node in graph.nodes:
        p = graph.position(node)
        for name, (x, y) in names.items():
            if float(np.linalg.norm(p[:2] - gb.knob_world(x, y)[:2])) <= GEAR_MATCH:
                out[node] = name
    return out


class ShiftEnvironment(GraphEnvironment):
    """The gearbox graph with a chosen start and goal node (transitions follow the edges)."""

    def __init__(self, graph: TaskGraph, start: int, goal: int) -> None:
        super().__init__(graph)
        self.start = start
        self.goal = goal


def shift_steps(graph: TaskGraph, start: int, goal: int) -> int | None:
    try:
        return int(nx.shortest_path_length(nx.DiGraph(graph.nx), start, goal))
    except nx.NetworkXNoPath:
        return None


@experiment("gearbox", "Learning to shift a manual gearbox with five gears and reverse", "seed A.3 §4.3, Fig. 10-11")
def gearbox_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the knob of a gear lever in an H-gate (five gears, reverse behind a lockout
    that needs a press down) from third gear, compliant in orientation. It discovers the gate's
    graph with the CSF controller, probing ±x, ±y with an in-plane wall-following force of ±7 N
    and a 7 N press down; fifth gear is the target of the discovery. Q-learning then learns, on
    the graph, how to shift between any two gears, the seed's missing 2→3 and 3→4 in particular,
    with the seed's reward 20/k and with a constant reward (:data:`CONSTANT_REWARD`); the shifts
    learned with the constant reward are executed on the robot (from the gear reached over the
    graph's shortest path) and graded by the engaged gear."""
    episodes = 20 if ctx.quick else 30
    ctx.progress("discovering the gate", 0.05)
    _, gb, mech, explorer = gear_rig()
    found = discover(explorer, GEAR_DIRECTIONS, GEAR_WRENCHES, GEAR_DISCOVERY)
    graph = found.graph
    save_graph(ctx, graph, "gearbox_graph.json")
    states = gear_states(graph, gb)
    node_of = {name: node for node, name in states.items()}
    ctx.progress("Q-learning the shifts", 0.5)
    shifts = SEED_SHIFTS if ctx.quick else tuple((a, b) for a in GEARS for b in GEARS if a != b)
    per_pair: dict[str, Any] = {}
    constant: dict[str, Any] = {}
    plans: dict[str, list[EdgeKey] | None] = {}
    seed_conv: list[int | None] = []
    held_conv: list[int | None] = []
    all_conv: list[int | None] = []
    curves: dict[str, np.ndarray] = {}
    optimal: dict[str, float] = {}
    for a, b in shifts:
        label = f"{a}->{b}"
        steps = shift_steps(graph, node_of[a], node_of[b]) if a in node_of and b in node_of else None
        if steps is None:
            per_pair[label] = {"reachable": False}
            continue
        env = ShiftEnvironment(graph, node_of[a], node_of[b])
        seed_reward = learn_graph_task(env, QLearningConfig(), steps, episodes)
        held = learn_graph_task(env, CONSTANT_REWARD, steps, episodes)
        per_pair[label] = {"reachable": True, "optimal_steps": steps, **stats(seed_reward.converged)}
        constant[label] = stats(held.converged)
        all_conv += held.converged
        if (a, b) in SEED_SHIFTS:
            plans[label] = held.plan
            seed_conv += seed_reward.converged
            held_conv += held.converged
            curves[f"{a}→{b} (r = 20/k)"] = np.array(seed_reward.cost, dtype=float)
            curves[f"{a}→{b} (r = 20)"] = np.array(held.cost, dtype=float)
            optimal[f"{a}→{b} (r = 20/k)"] = optimal[f"{a}→{b} (r = 20)"] = steps + 1
    ctx.progress("shifting on the robot", 0.8)
    executed: dict[str, bool | None] = {}
    for a, b in SEED_SHIFTS:
        plan = plans.get(f"{a}->{b}")
        if plan is None:
            executed[f"{a}->{b}"] = None
            continue
        explorer.reset()
        to_start = nx.shortest_path(nx.DiGraph(graph.nx), graph.start, node_of[a])
        for u, v in pairwise(to_start):
            explorer.execute(graph.edge(min(k for k in graph.out_edges(u) if k[1] == v)).trajectory)
        for key in plan:
            explorer.execute(graph.edge(key).trajectory)
        executed[f"{a}->{b}"] = mech.gear() == b

    seed_labels = [f"{a}->{b}" for a, b in SEED_SHIFTS]
    metrics: dict[str, Any] = {
        "nodes_found": len(graph),
        "nodes_true": len(gb.gear_positions) + len(gb.neutral_positions),
        "states_matched": sorted(states.values()),
        "edges_found": len(graph.edges),
        "exploration_time_s": found.exploration_time_s,
        "probes": found.probes,
        "episodes_to_converge": {**stats(held_conv), "shifts": seed_labels,
                                 "reward": "constant 20 (the seed's 20/k: seed_reward_episodes_to_converge)"},
        "seed_reward_episodes_to_converge": stats(seed_conv),
        "all_shifts_episodes_to_converge": stats(all_conv),
        "seed_reward_shifts": per_pair,
        "constant_reward_shifts": constant,
        "shift_plans": {k: None if v is None else [list(e) for e in v] for k, v in plans.items()},
        "shift_executed_truth": executed,
        "episodes": episodes,
        "safety_stops": explorer.safety_stops,
    }
    figures = [graph_figure(ctx, found, (0, 1), "gearbox: discovered graph (x-y of the knob)", "gearbox_graph.png",
                            {n: s for n, s in states.items()})]
    if curves:
        figures.append(band_figure(ctx, curves, optimal, "states visited in the episode", "shift",
                                   "gearbox_learning.png"))

    def cycles(table: dict[str, Any]) -> str:
        return ", ".join(f"{k.replace('->', '→')}: {fmt(table[k])}" for k in seed_labels
                         if "mean" in table.get(k, {})) or "—"

    comparisons = [
        Comparison("nodes found / true", f"{len(graph)} / {metrics['nodes_true']}", "gears 1–5, R, neutral (Fig. 10)",
                   ""),
        Comparison("cycles to learn the missing shifts (2→3, 3→4), r = 20/k", cycles(per_pair), "6–7 (Fig. 11)",
                   "first episode after which the greedy shift stays shortest and untied, 20 seeds"),
        Comparison("the same, constant reward r = 20", cycles(constant), "—",
                   "deviation: with 20/k and α = 0.9 a long exploratory episode overwrites the goal value"),
        Comparison("learned shifts executed on the robot", ", ".join(
            f"{k.replace('->', '→')}: {'engaged' if v else 'failed' if v is not None else '—'}"
            for k, v in executed.items()), "shown in the video", "graded by the simulator's engaged gear"),
    ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures)


# -- licence-plate lamp ----------------------------------------------------------------------

#: Cover: pull, tilt about ±y, and pull while tilting (seed A.3 §4.4: "a force in the z direction
#: and a torque around the y axis").
COVER_DIRECTIONS = ((0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, -1.0, 0.0),
                    (0.0, 0.0, 1.0, 0.0, 1.0, 0.0), (0.0, 0.0, 1.0, 0.0, -1.0, 0.0))
#: Bulb: push, pull, turn both ways about z (seed A.3 §4.4).
BULB_DIRECTIONS = ((0.0, 0.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
                   (0.0, 0.0, 0.0, 0.0, 0.0, -1.0))
COVER_LIFT = 0.01
BULB_LIFT = 0.025
COVER_DISCOVERY = DiscoveryConfig(path_tolerance=0.004, node_tolerance=0.008, min_divergence=0.008,
                                  rotation_scale=0.02, explore_goal=False)
BULB_DISCOVERY = DiscoveryConfig(path_tolerance=0.0015, node_tolerance=0.0025, min_divergence=0.003,
                                 rotation_scale=0.02, explore_goal=False)
BULB_EXPLORER = ExplorerConfig(speed=0.02, angular_speed=0.3, start_distance=0.003, start_angle=0.25, start_time=1.2,
                               stall_distance=0.0008, sample_distance=0.0008, sample_angle=0.02)
#: Q-learning episodes of the bulb's sequence.
BULB_EPISODES = 12
#: True key states: cover seated, cover off; bulb locked, pushed in, turned, out.
LAMP_NODES_TRUE = {"cover": 2, "bulb": 4}
#: Press that clips the cover back on at the end of the assembly (m below the seated pose).
SEAT_PRESS = 0.003
#: Replay stiffness of the assembly (N/m ×3, N·m/rad ×3), double the discovery's translational
#: 1500 N/m (still within the Panda's Cartesian impedance). Pressing the bulb back down its entry
#: leg works against the socket's spring and the bulb's friction (~4 N): at 1500 N/m the replay
#: leaves the pins ~1.2 mm above the horizontal leg, where the tooth blocks the turn back.
ASSEMBLY_STIFFNESS = (3000.0, 3000.0, 3000.0, 60.0, 60.0, 60.0)
#: Stiffness of the final press (N/m ×3, N·m/rad ×3) and how long it is held (s): soft in
#: orientation, so that the cover, re-grasped from the tray with a slightly different hold, is
#: turned flat by the base.
SEAT_PRESS_STIFFNESS = (3000.0, 3000.0, 3000.0, 2.0, 2.0, 2.0)
SEAT_PRESS_HOLD = 1.0


def lamp_rig() -> tuple[MujocoRobot, PlateLamp, PlateLampMechanism]:
    lamp = PlateLamp(name="lamp")
    robot, fixture = build_robot(lamp, lamp.cover_grip)
    mech = fixture.attach(robot)
    robot.read()
    mech.cover_grasp.close(robot.data)
    return robot, fixture, mech


def _lifted(z0: float, lift: float) -> GoalPredicate:
    def goal(p: FloatArray, q: FloatArray) -> bool:
        return float(p[2]) >= z0 + lift

    return goal


def _world(lamp: PlateLamp, local: Sequence[float]) -> FloatArray:
    return np.asarray(lamp.pos) + matrix_from_quat(lamp.quat) @ np.asarray(local, dtype=float)


def _reversed(graph: TaskGraph, plan: Sequence[EdgeKey]) -> list[Trajectory]:
    """The trajectories of a disassembly plan start → goal, reversed: goal → start (assembly)."""
    return [graph.edge(k).trajectory.reversed() for k in reversed(plan)]


@experiment("plate-lamp", "Licence-plate lamp: disassembly learned, assembly by the reversed graph",
            "seed A.3 §4.4, Fig. 12")
def plate_lamp_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the cover of a licence-plate lamp, clipped by two side pins that let go only
    under a pull plus a twist, and discovers the cover's removal; the operator (scripted,
    human-demonstrated) puts the cover on a tray and guides the robot to the bayonet bulb, whose
    graph (push, turn, pull; a push while turned leads back) the robot discovers. Q-learning on the
    graph finds the bulb's sequence (constant reward; the seed's 20/k is reported beside it), and
    the learned plan removes the bulb. Assembly executes the reversed bulb plan, the reversed
    operator moves and the reversed cover removal with a final press; the truth grades the clip
    and the bulb's notch."""
    robot, lamp, mech = lamp_rig()
    demos: list[dict[str, Any]] = []
    z0 = robot.read().p[2]
    ctx.progress("discovering the cover's removal", 0.05)
    cover_ex = ConstraintExplorer(robot, CSFController(), _lifted(z0, COVER_LIFT))
    cover = discover(cover_ex, COVER_DIRECTIONS, [(0.0,) * 6], COVER_DISCOVERY)
    if cover.graph.goal is None:
        raise RuntimeError("the cover did not come off during the discovery")
    cover_plan = shortest_path_plan(cover.graph)
    cover_back = _reversed(cover.graph, cover_plan)
    cover_ex.reset()
    for key in cover_plan:
        cover_ex.execute(cover.graph.edge(key).trajectory)
    cover_off = not mech.cover_on()
    ctx.progress("operator: cover to the tray, robot to the bulb", 0.3)
    p_off, q_off = cover_ex.pose()
    # set down onto the tray (pressed 1 mm into it), so that letting go does not drop the cover and
    # the robot takes it back with the hold it had
    tray = _world(lamp, lamp.tray_top) + np.array([0.0, 0.0, lamp.cover_size[2] - 0.001])
    t = guide(robot, [(p_off + np.array([0.0, 0.0, 0.03]), None), (tray + np.array([0.0, 0.0, 0.03]), q_off),
                      (tray, q_off)])
    mech.cover_grasp.open(robot.data)
    p_tray, q_tray = robot.read().p.copy(), robot.read().quat.copy()
    bulb_grip = _world(lamp, lamp.bulb_grip)
    t += guide(robot, [(p_tray + np.array([0.0, 0.0, 0.05]), None), (bulb_grip + np.array([0.0, 0.0, 0.04]), q_off),
                       (bulb_grip, q_off)])
    mech.bulb_grasp.close(robot.data)
    demos.append({"transition": "cover to the tray, robot to the bulb", "robot_time_s": t})
    ctx.progress("discovering the bulb's bayonet", 0.45)
    zb = robot.read().p[2]
    bulb_ex = ConstraintExplorer(robot, CSFController(), _lifted(zb, BULB_LIFT), BULB_EXPLORER)
    bulb = discover(bulb_ex, BULB_DIRECTIONS, [(0.0,) * 6], BULB_DISCOVERY)
    if bulb.graph.goal is None:
        raise RuntimeError("the bulb did not come out during the discovery")
    ctx.progress("Q-learning the bulb's sequence", 0.6)
    optimal = len(shortest_path_plan(bulb.graph))
    env = GraphEnvironment(bulb.graph)
    seed_reward = learn_graph_task(env, QLearningConfig(), optimal, BULB_EPISODES)
    held = learn_graph_task(env, CONSTANT_REWARD, optimal, BULB_EPISODES)
    if held.plan is None:
        raise RuntimeError(f"Q-learning found no decided bulb sequence in {BULB_EPISODES} episodes")
    bulb_plan = held.plan
    bulb_back = _reversed(bulb.graph, bulb_plan)
    bulb_ex.reset()
    for key in bulb_plan:
        bulb_ex.execute(bulb.graph.edge(key).trajectory)
    bulb_out = mech.bulb_out()
    disassembled = cover_off and bulb_out
    ctx.progress("assembly by the reversed graph", 0.75)
    for explorer in (cover_ex, bulb_ex):
        explorer.config = explorer.config.model_copy(update={"follow_stiffness": ASSEMBLY_STIFFNESS})
    for trajectory in bulb_back:
        bulb_ex.execute(trajectory)
    mech.bulb_grasp.open(robot.data)
    p_bulb, _ = bulb_ex.pose()
    t = guide(robot, [(p_bulb + np.array([0.0, 0.0, 0.04]), None), (p_tray + np.array([0.0, 0.0, 0.03]), q_tray),
                      (p_tray, q_tray)])
    mech.cover_grasp.close(robot.data)
    t += guide(robot, [(p_tray + np.array([0.0, 0.0, 0.03]), None), (p_off, q_off)])
    demos.append({"transition": "robot to the cover on the tray, cover back over the base", "robot_time_s": t})
    for trajectory in cover_back:
        cover_ex.execute(trajectory)
    # the press: from where the reversed removal ended to below the seated pose the robot measured
    # at the start of the discovery, soft in orientation so that the base aligns the cover
    cover_ex.config = cover_ex.config.model_copy(update={"follow_stiffness": SEAT_PRESS_STIFFNESS,
                                                         "settle_time": SEAT_PRESS_HOLD})
    p_end, q_end = cover_ex.pose()
    seated = cover.graph.state(cast(int, cover.graph.start))
    cover_ex.execute(Trajectory(np.array([0.0, 1.0]),
                                np.vstack((p_end, seated.position - [0.0, 0.0, SEAT_PRESS])),
                                np.vstack((q_end, seated.orientation))))
    mech.cover_grasp.open(robot.data)
    guide(robot, [(robot.read().p + np.array([0.0, 0.0, 0.03]), None)])
    truth = mech.truth()
    assembled = bool(truth["cover_on"] and truth["bulb_seated"])
    nodes_found = len(cover.graph) + len(bulb.graph)
    c = stats(held.converged)
    metrics: dict[str, Any] = {
        "nodes_found": nodes_found,
        "nodes_true": sum(LAMP_NODES_TRUE.values()),
        "nodes": {"cover": {"found": len(cover.graph), "true": LAMP_NODES_TRUE["cover"]},
                  "bulb": {"found": len(bulb.graph), "true": LAMP_NODES_TRUE["bulb"]}},
        "exploration_time_s": cover.exploration_time_s + bulb.exploration_time_s,
        "episodes_to_converge": {**c, "per_seed": held.converged, "optimal_steps": optimal,
                                 "reward": "constant 20 (the seed's 20/k: seed_reward_episodes_to_converge)"},
        "seed_reward_episodes_to_converge": {**stats(seed_reward.converged), "per_seed": seed_reward.converged},
        "episodes": BULB_EPISODES,
        "bulb_plan": [list(k) for k in bulb_plan],
        "disassembly_success": disassembled,
        "assembly_success": assembled,
        "truth_after_assembly": truth,
        "human_demonstrated": demos,
        "safety_stops": cover_ex.safety_stops + bulb_ex.safety_stops,
    }
    figures = [
        graph_figure(ctx, cover, (0, 2), "cover removal (x-z)", "lamp_cover_graph.png"),
        graph_figure(ctx, bulb, (0, 2), "bulb removal (x-z; turns are drawn in place)", "lamp_bulb_graph.png"),
    ]
    comparisons = [
        Comparison("disassembly graph found", f"cover {len(cover.graph)}, bulb {len(bulb.graph)} nodes",
                   "trivial cover graph; bulb push-turn-pull with one decision (Fig. 12)", ""),
        Comparison("assembly by the reversed graph", "succeeds" if assembled else "fails", "succeeds",
                   "graded by the simulator: cover clipped, bulb in its notch"),
        Comparison("Q-learning episodes for the bulb, r = 20 / r = 20/k",
                   f"{fmt(c)} / {fmt(stats(seed_reward.converged))}", "—",
                   f"first episode after which the decided greedy plan stays shortest, {SEEDS} seeds"),
    ]
    notes = ["Human-demonstrated transitions (seed Fig. 12 violet states) are scripted impedance moves: "
             + "; ".join(d["transition"] for d in demos) + ".",
             "The bulb stays on the socket's axis (slide and hinge joints); the seed's robot aligned it by compliance.",
             f"Assembly replays run at {ASSEMBLY_STIFFNESS[0]:g} N/m (the discovery's: "
             f"{ExplorerConfig().follow_stiffness[0]:g} N/m) and the cover is pressed {SEAT_PRESS * 1e3:g} mm "
             f"below its seat for {SEAT_PRESS_HOLD:g} s, soft in orientation (not in the seed)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)

