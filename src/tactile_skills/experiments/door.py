"""Seed A.3 §4.2: learning to open a door with a hook lock, locked or not — experiment ``door``.

The door (:mod:`tactile_skills.sim.door`) starts locked for the discovery; Q(λ) on κ = 3
histories with α = 0.1 (deviations from the seed's κ = 1 and α = 0.9, see :data:`DOOR_Q`)
learns one policy for locked and unlocked doors (the lock state of each episode alternates and
is not observed). Edges are executed physically by
:class:`~tactile_skills.learning.physical.PhysicalEnvironment` (outcomes memoised per (edge, cam
state)). The graph's shortest path and every seed's final learned policy are executed on a
locked and on an unlocked door and graded by the hinge.

What the robot is told: the angle at which the door counts as open, taught by a person
(:func:`teach_door`, ``--set teach_error``); the door's geometry (hinge and handle, through
:meth:`~tactile_skills.sim.door.Door.opening_angle`) is the task designer's. The grading uses
the seed's 20° on the hinge (truth). The rig, the Q-learning statistics and the figures are
shared with the other mechanisms (:mod:`~tactile_skills.experiments.mechanism_common`).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import networkx as nx
import numpy as np

from tactile_skills.control.csf import CSFConfig, CSFController
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.mechanism_common import (
    HAND_HOLD,
    SEEDS,
    band_figure,
    build_robot,
    decided_plan,
    fmt,
    graph_figure,
    save_graph,
    stats,
)
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.discovery import DiscoveryConfig, discover
from tactile_skills.learning.graph import EdgeKey
from tactile_skills.learning.physical import ConstraintExplorer, PhysicalEnvironment
from tactile_skills.learning.qlearning import QLearner, QLearningConfig, shortest_path_plan
from tactile_skills.learning.task import ANGLE_ERROR_DEG, OPTION, TaskDescription, check_error, teach
from tactile_skills.log.report import Comparison
from tactile_skills.sim.door import Door, DoorMechanism
from tactile_skills.sim.mujoco_robot import MujocoRobot

#: The door's search directions: press the handle down, lift it, pull, push (seed A.3 §4.2:
#: "forces and torques in random directions"; the handle and the door move in these).
DOOR_DIRECTIONS = ((0.0, 0.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
                   (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
#: Reward angle (seed A.3 §4.2: 20°): the grading's, on the hinge, and the angle the person
#: means when teaching the open door (:func:`teach_door`); and the door stop of our mock-up (the
#: seed's robot could not open further either).
DOOR_GOAL_DEG = 20.0
DOOR_STOP_DEG = 24.0
#: The task's own goal test on the measured grip, 1.5° beyond the taught angle so that the
#: open state still counts as open after the door closer has taken up the robot's compliance;
#: a person's error up to a third of it is accepted (:func:`~tactile_skills.learning.task.check_error`).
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


def teach_door(error_deg: float = 0.0, seed: int = 0) -> TaskDescription:
    """The person's teaching of the door: with the robot holding the handle, they pull the door
    open to the angle at which it counts as open and the robot takes the angle from its grip
    (:meth:`Door.opening_angle`). Simulated: the seed's reward angle :data:`DOOR_GOAL_DEG` (the
    value the grading uses) plus a person's error of σ ``error_deg``, drawn from ``seed``
    (:func:`~tactile_skills.learning.task.teach`); 0 hands the graded angle through."""
    return teach(angles={"open": DOOR_GOAL_DEG}, angle_error=error_deg, seed=seed,
                 source="open angle: the door pulled open to it once by a person, read from the robot's grip")


@dataclass
class DoorRig:
    robot: MujocoRobot
    door: Door
    mech: DoorMechanism
    explorer: ConstraintExplorer
    #: What the robot was taught: the angle (deg) of the open door, ``task.angle("open")``.
    task: TaskDescription


def door_rig(locked: bool = True, teach_error: float = 0.0, seed: int = 0) -> DoorRig:
    """The door, the robot holding its handle, and the explorer whose goal is the open angle
    taught with a person's error of σ ``teach_error`` (deg, :func:`teach_door`) plus
    :data:`DOOR_GOAL_MARGIN_DEG`, tested on the measured grip. The default 0 teaches the graded
    angle itself (for tests of the mechanism).

    Raises:
        ConfigError: the taught angle puts the goal test beyond the door's stop, so no run
            could reach it (the person's error too large).
    """
    task = teach_door(teach_error, seed)
    door = Door(name="door", open_limit_deg=DOOR_STOP_DEG, locked=locked)
    taught = task.angle("open")
    if taught + DOOR_GOAL_MARGIN_DEG >= door.open_limit_deg:
        raise ConfigError(f"the taught open angle {taught:.2f}° plus the goal margin {DOOR_GOAL_MARGIN_DEG:g}° "
                          f"is beyond the door's stop at {door.open_limit_deg:g}°: the door could never count as "
                          f"open (--set {OPTION} is too large)")
    robot, fixture = build_robot(door, door.grip)
    mech = fixture.attach(robot)
    robot.read()
    mech.grasp.close(robot.data)
    goal_angle = math.radians(taught + DOOR_GOAL_MARGIN_DEG)

    def goal(p: FloatArray, q: FloatArray) -> bool:
        return fixture.opening_angle(p) >= goal_angle

    explorer = ConstraintExplorer(robot, CSFController(CSFConfig(rotation=HAND_HOLD)), goal)
    return DoorRig(robot, fixture, mech, explorer, task)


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
                     "traces": "watkins (default) or naive Q(λ) traces",
                     OPTION: f"σ of the person's taught open angle, degrees (default {ANGLE_ERROR_DEG:g})"})
def door_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the lever handle of a door whose hook lock is thrown by lifting the handle
    (a push-push cam); the latch is released by pressing it down. It discovers the door's graph by
    probing down, up, pull and push with the CSF controller from a locked door (κ = 1), then
    learns with Q(λ) on κ-histories (:data:`DOOR_Q`) one policy that opens the door whether it is
    locked or not; each episode's edges are executed on the robot (memoised per lock state). The
    graph's shortest path and each seed's final learned policy are executed on a locked and an
    unlocked door and graded on the hinge angle (> 20°). The robot's own test of an open door is
    the angle a person taught (:func:`teach_door`, ``--set teach_error``)."""
    episodes = 40 if ctx.quick else 60
    config = ctx.config_options(QLearningConfig, DOOR_Q, ("kappa", "alpha", "epsilon", "trace_decay", "traces"))
    teach_error = ctx.float_option(OPTION, ANGLE_ERROR_DEG)
    check_error(teach_error, DOOR_GOAL_MARGIN_DEG, "the goal test's margin beyond the graded angle", "°", 1.0)
    ctx.progress("discovering the door's graph", 0.05)
    rig = door_rig(locked=True, teach_error=teach_error, seed=ctx.seed)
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
        "task": {**rig.task.to_dict(), "graded_open_angle_deg": DOOR_GOAL_DEG,
                 "teaching_error_deg": rig.task.angle("open") - DOOR_GOAL_DEG},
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
    notes = [f"Taught: the door counts as open for the robot beyond {rig.task.angle('open'):.2f}° + "
             f"{DOOR_GOAL_MARGIN_DEG:g}° on its grip (a person's teaching, σ {teach_error:g}°); graded at "
             f"{DOOR_GOAL_DEG:g}° on the hinge.",
             "The door's hook is thrown by a push-push cam on the handle's lift (a mechanism model); "
             "the lock blocks the door by contact (tongues and keepers).",
             "No probe starts at the open door (the task ends there, seed Algorithm 1 line 8)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


