"""Seed A.3 §4.2: learning to open a door with a hook lock, locked or not — experiment ``door``.

The door (:mod:`tactile_skills.sim.door`, seed A.3 Fig. 8a) starts locked for the discovery;
Q(λ) on κ = 1 histories with the seed's α, γ, ε and reward (:data:`DOOR_Q`) learns one policy for
locked and unlocked doors: each episode's door is locked or not at random and the learner is not
told. A locked door shows itself only through the physics: the pull at B is blocked, the robot
stays at B, and the state after it is (B, B), the blocked pose recorded as the previous pose
(seed A.3 eq. (10) with κ = 1; §4.2: "the system applying action 1 remains in the same position
B. This way, the algorithm recognizes that the door is locked"). Edges are executed physically by
:class:`~tactile_skills.learning.physical.PhysicalEnvironment` (outcomes memoised per (edge, lock
state)). The graph's shortest path and every seed's final learned policy are executed on a locked
and on an unlocked door and graded by the hinge.

The learning seeds are :data:`LEARN_SEED0` + 20 ``--seed`` + 0 … 19: seeds ≥ 1000, none of which
was used to choose anything here.

What the robot is told: the angle at which the door counts as open, taught by a person
(:func:`teach_door`, ``--set teach_error``); the door's geometry (hinge and handle, through
:meth:`~tactile_skills.sim.door.Door.opening_angle`) is the task designer's. The grading uses
the seed's 20° on the hinge (truth). The rig, the Q-learning statistics and the figures are
shared with the other mechanisms (:mod:`~tactile_skills.experiments.mechanism_common`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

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
from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.learning.discovery import DiscoveryConfig, discover
from tactile_skills.learning.graph import EdgeKey, TaskGraph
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
#: Q-learning of the door: the seed's κ = 1 (§4.2), α = 0.9, γ = 0.92, ε = 0.8 and reward 20/k
#: (§4), with Watkins's Q(λ) traces (§4.2: "enhanced with eligibility traces" [41]). λ is not
#: given in the seed; 0.9 as in the locked maze. With the hook held up by its detent a κ = 1
#: policy is consistent for both doors: (A) down, (B, A) pull, and after a blocked pull (B, B)
#: up, (A, B) up, (D, A) down, (A, D) down, (B, A) pull — the seed's locked path A B B A D A B C.
#:
#: Measured (full run, seeds 1000–1019): a general greedy policy appears after 9.0 ± 8.8 episodes
#: in 20/20 seeds but stays general to the end of the run in 2/20; the history learner
#: (``history="learned"``) finds "D visited" at (B, A) and (A, B) and does not change that (3/20).
#: Why, on a model of the door's memoised transitions (development seeds 0–19, 60 episodes):
#: the first pull at B succeeds or not with the door's hidden start state, which no history before
#: it shows, and α = 0.9 keeps the last outcome; the reward 20/k counts the episode's ε = 0.8
#: exploratory steps, and α = 0.9 keeps the last episode's. So Q at A tracks the last episode's
#: door and length, and the greedy choice between "down first" (unlocked 2, locked 7) and "up
#: first" (4 on both) flips. Even a learner told the full history it needs (D visited, pull
#: blocked) stays general in only 6/20 seeds with α = 0.9; neither naive traces, other λ,
#: ε 0.1–0.5, nor the reward held at 20 (which makes "up first" the better policy in expectation,
#: γ³·20 > ½ (γ + γ⁶)·20) reach the seed's ≈ 7 episodes.
DOOR_Q = QLearningConfig(kappa=1, trace_decay=0.9)
#: The seed's general policy on a locked door, A B B A D A B C (§4.2: "it moves to states 3, 4, 5,
#: 6, and 7 to unlock and open the door"): transitions.
SEED_LOCKED_PATH = 7
#: The first learning seed (module docstring).
LEARN_SEED0 = 1000
#: Share of the episodes whose door is locked.
LOCKED_SHARE = 0.5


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
    """Q-learning of the door over seeds: the transitions of each episode (seed A.3 Fig. 9) by the
    door's lock state (NaN where the episode's door was the other one), convergence, and each
    seed's final decided greedy plans (:func:`decided_plan`) for an
    unlocked and a locked door."""

    cost: dict[str, list[list[float]]] = field(default_factory=lambda: {"unlocked": [], "locked": []})
    greedy: dict[str, list[list[int | None]]] = field(default_factory=lambda: {"unlocked": [], "locked": []})
    converged: list[int | None] = field(default_factory=list)
    plans: dict[str, list[list[EdgeKey] | None]] = field(default_factory=lambda: {"unlocked": [], "locked": []})
    seeds: list[int] = field(default_factory=list)
    #: the first episode after which the greedy policy was general, whether or not it stayed so
    first_general: list[int | None] = field(default_factory=list)
    #: the history each seed's learner found (``history="learned"``, :meth:`HistoryModel.chosen`)
    histories: list[dict[str, list[str]]] = field(default_factory=list)
    #: the transitions each seed's learned history could not tell apart (:meth:`HistoryModel.random_transitions`)
    random_transitions: list[list[str]] = field(default_factory=list)


def learn_door(env: PhysicalEnvironment, unlocked_optimal: int, episodes: int, config: QLearningConfig,
               seeds: Sequence[int], names: Mapping[int, str] | None = None) -> DoorLearning:
    """Q(λ) on κ-histories; each episode's door is locked with probability :data:`LOCKED_SHARE`,
    drawn from the seed (the learner is not told); ``names`` name the nodes in the report of the
    learned history.

    After every episode the greedy policy (:meth:`QLearner.greedy_plan`, which fails on a tied
    choice) of the one Q table is rolled out on an unlocked and on a locked door; the run has
    converged at the first episode after which, for every remaining episode, it opens the
    unlocked door along its shortest path and also opens the locked door — the general policy of
    seed A.3 §4.2.
    """
    out = DoorLearning(seeds=list(seeds))
    for seed in seeds:
        learner = QLearner(config, seed=seed)
        doors = np.random.default_rng([seed, 1])
        costs: dict[str, list[float]] = {"unlocked": [], "locked": []}
        greedy: dict[str, list[int | None]] = {"unlocked": [], "locked": []}
        plans: dict[str, list[EdgeKey] | None] = {}
        general = []
        for _ in range(episodes):
            kind = "locked" if doors.random() < LOCKED_SHARE else "unlocked"
            env.initial_world_state = kind == "locked"
            steps, _, _, _ = learner.episode(env)
            for label in ("unlocked", "locked"):
                costs[label].append(float(steps) if label == kind else math.nan)
                env.initial_world_state = label == "locked"
                plan = plans[label] = decided_plan(learner, env)
                greedy[label].append(None if plan is None else len(plan))
            general.append(greedy["unlocked"][-1] == unlocked_optimal and greedy["locked"][-1] is not None)
        converged = None
        for e in range(episodes, 0, -1):
            if not general[e - 1]:
                break
            converged = e
        out.first_general.append(next((e + 1 for e, g in enumerate(general) if g), None))
        out.histories.append(learner.history.chosen(names) if learner.history is not None else {})
        out.random_transitions.append(learner.history.random_transitions(names) if learner.history is not None
                                      else [])
        for label in ("unlocked", "locked"):
            out.cost[label].append(costs[label])
            out.greedy[label].append(greedy[label])
            out.plans[label].append(plans[label])
        out.converged.append(converged)
    return out


def node_names(graph: TaskGraph, door: Door) -> dict[int, str]:
    """The report's names of the discovered nodes (seed A.3 Fig. 8a): A the start, C the goal, B
    and D the others below and above the start's grip (the handle down, up). For the report
    only; the learner does not use them."""
    assert graph.start is not None and graph.goal is not None
    names = {graph.start: "A", graph.goal: "C"}
    up = np.asarray(matrix_from_quat(door.quat))[:, 2]
    z0 = float(graph.position(graph.start) @ up)
    for n in graph.nodes:
        if n not in names:
            names[n] = "D" if float(graph.position(n) @ up) > z0 else "B"
    return names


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


def _comparisons(label: str, learning: DoorLearning, general: list[bool], config: QLearningConfig,
                 greedy: dict[str, list[int | None]]) -> list[Comparison]:
    """The report's rows of one learner, beside the seed's Fig. 9."""
    conv, first = stats(learning.converged), stats(learning.first_general)
    costs = {k: sorted({c for c in v if c is not None}) for k, v in greedy.items()}
    return [
        Comparison(f"{label}: episodes to a general policy that stays general",
                   fmt(conv), "≈ 7 (6 on average, Fig. 9)",
                   f"κ = {config.kappa}, α = {config.alpha:g}, γ = {config.gamma:g}, ε = {config.epsilon:g}, "
                   f"λ = {config.trace_decay}, {config.traces} traces, history {config.history}; doors locked at "
                   "random; the greedy plan must open the unlocked door on its shortest path and the locked door "
                   "after every remaining episode"),
        Comparison(f"{label}: episodes to the first general greedy policy", fmt(first), "≈ 7 (Fig. 9)",
                   "whether or not it stayed general"),
        Comparison(f"{label}: final plans that open both doors (hinge > 20°)",
                   f"{sum(general)} / {SEEDS}", "general policy learned",
                   f"greedy plan costs (transitions): unlocked {costs['unlocked'] or '—'}, locked "
                   f"{costs['locked'] or '—'}; every seed's final plans executed on the robot, graded by the hinge"),
    ]


@experiment("door", "Learning to open a door with a hook lock, locked or not", "seed A.3 §4.2, Fig. 8-9",
            options={"kappa": "previous nodes κ in a learner's state (default 1)",
                     "alpha": "learning rate α (default 0.9)", "epsilon": "exploration rate ε (default 0.8)",
                     "trace_decay": "eligibility trace decay λ (default 0.9)",
                     "traces": "watkins (default) or naive Q(λ) traces",
                     OPTION: f"σ of the person's taught open angle, degrees (default {ANGLE_ERROR_DEG:g})"})
def door_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the lever handle of a door whose hook is turned up by lifting the handle
    (position D), where it stays; the latch is released by pressing the handle down (B). It
    discovers the door's graph by probing down, up, pull and push with the CSF controller from a
    locked door, then learns with Q(λ) (:data:`DOOR_Q`: κ = 1, the seed's α, γ, ε and reward) one
    policy that opens the door whether it is locked or not, and again with the history found by
    the learner (:class:`~tactile_skills.learning.history.HistoryModel`, beyond the seed). Each
    episode's door is locked at random; its edges are executed on the robot (memoised per lock
    state). The graph's shortest path and each seed's final learned policy are executed on a
    locked and an unlocked door and graded on the hinge angle (> 20°). The robot's own test of an
    open door is the angle a person taught (:func:`teach_door`, ``--set teach_error``)."""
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
    # the memo's key (physics only): the detent's state; the learner sees the nodes reached
    env = PhysicalEnvironment(rig.explorer, graph, lambda: rig.mech.lock_set,
                              lambda locked: rig.mech.set_lock(bool(locked)))
    unlocked_optimal = int(nx.shortest_path_length(nx.DiGraph(graph.nx), graph.start, graph.goal))
    ctx.progress(f"Q-learning over {SEEDS} seeds", 0.4)
    seeds = range(LEARN_SEED0 + SEEDS * ctx.seed, LEARN_SEED0 + SEEDS * (ctx.seed + 1))
    learned_config = config.model_copy(update={"history": "learned"})
    names = node_names(graph, rig.door)
    learners = {name: (cfg, learn_door(env, unlocked_optimal, episodes, cfg, seeds, names))
                for name, cfg in (("seed", config), ("learned_history", learned_config))}
    ctx.progress("grading the learned policies on the robot", 0.8)
    # executed after the last use of env: these runs move the robot behind the memo's back
    runs: dict[tuple[bool, tuple[EdgeKey, ...] | None], bool] = {}

    def opens(locked: bool, plan: Sequence[EdgeKey] | None) -> bool:
        """Every distinct plan is executed once per lock state (the physics is the same)."""
        key = (locked, None if plan is None else tuple(plan))
        if key not in runs:
            runs[key] = execute_on_physics(rig, env, locked, plan)
        return runs[key]

    shortest_plan = shortest_path_plan(graph)
    shortest = {label: opens(label == "locked", shortest_plan) for label in ("unlocked", "locked")}
    results: dict[str, Any] = {}
    comparisons = []
    for name, (cfg, learning) in learners.items():
        opened = {label: [opens(label == "locked", plan) for plan in learning.plans[label]]
                  for label in ("unlocked", "locked")}
        general_truth = [u and lk for u, lk in zip(opened["unlocked"], opened["locked"], strict=True)]
        final_greedy = {label: [g[-1] for g in learning.greedy[label]] for label in ("unlocked", "locked")}
        results[name] = {
            "q_learning": cfg.model_dump(),
            "episodes_to_converge": {**stats(learning.converged), "per_seed": learning.converged},
            "episodes_to_first_general": {**stats(learning.first_general), "per_seed": learning.first_general},
            "final_greedy_steps": final_greedy,
            "learned_policy_opens_door_truth": {**{label: sum(v) for label, v in opened.items()},
                                                "both": sum(general_truth), "seeds": SEEDS,
                                                "per_seed": general_truth},
            "history_chosen": learning.histories,
            "random_transitions": learning.random_transitions,
        }
        comparisons += _comparisons("κ = 1, seed's settings" if name == "seed" else "κ = 1 + learned history",
                                    learning, general_truth, cfg, final_greedy)
    seed_run = learners["seed"][1]
    metrics: dict[str, Any] = {
        "nodes_found": len(graph),
        "nodes_true": DOOR_NODES_TRUE,
        "edges_found": len(graph.edges),
        "exploration_time_s": found.exploration_time_s,
        "probes": found.probes,
        "episodes_to_converge": results["seed"]["episodes_to_converge"],
        "episodes": episodes,
        "learning_seeds": seed_run.seeds,
        "unlocked_optimal_steps": unlocked_optimal,
        "learners": results,
        "shortest_path_opens": shortest,
        "physical_transitions": env.physical_steps,
        "physical_time_s": env.physical_time_s,
        "equivalent_learning_time_s": env.equivalent_time_s,
        "safety_stops": rig.explorer.safety_stops,
        "task": {**rig.task.to_dict(), "graded_open_angle_deg": DOOR_GOAL_DEG,
                 "teaching_error_deg": rig.task.angle("open") - DOOR_GOAL_DEG},
    }
    assert graph.start is not None
    labels = {n: {"A": "A (closed)", "C": "C (open)"}.get(name, name) for n, name in names.items()}
    figures = [graph_figure(ctx, found, (0, 2), "door: discovered graph (x-z of the grip)", "door_graph.png", labels)]
    for name, (_, learning) in learners.items():
        figures.append(band_figure(ctx, {k: np.array(v, dtype=float) for k, v in learning.cost.items()},
                                   {"unlocked": float(unlocked_optimal), "locked": float(SEED_LOCKED_PATH)},
                                   "transitions before opening", f"door ({name})", f"door_learning_{name}.png"))
    comparisons += [
        Comparison("nodes found / true", f"{len(graph)} / {DOOR_NODES_TRUE}", "A, B, C, D (Fig. 8)", ""),
        Comparison("shortest path on a locked door", "opens" if shortest["locked"] else "fails",
                   "fails (§5)", "Dijkstra on the edges' lengths, executed blindly, graded by the hinge angle"),
    ]
    notes = [f"Taught: the door counts as open for the robot beyond {rig.task.angle('open'):.2f}° + "
             f"{DOOR_GOAL_MARGIN_DEG:g}° on its grip (a person's teaching, σ {teach_error:g}°); graded at "
             f"{DOOR_GOAL_DEG:g}° on the hinge.",
             "The door's hook is turned up by a full lift of the handle and held there by a detent (a mechanism "
             "model); the lock blocks the door by contact (tongues and keepers).",
             f"Learning seeds {seed_run.seeds[0]}…{seed_run.seeds[-1]}, not used to choose anything.",
             "No probe starts at the open door (the task ends there, seed Algorithm 1 line 8)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)
