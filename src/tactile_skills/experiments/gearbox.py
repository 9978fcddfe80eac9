"""Seed A.3 §4.3: learning to shift a manual gearbox with five gears and reverse — experiment ``gearbox``.

The robot holds the knob of the lever (:mod:`tactile_skills.sim.gearbox`) in third gear.
Discovery from third gear with in-plane wall-following wrenches and a press down (reverse); then
Q-learning of every shift between two gears on the graph (transitions do not depend on the
history, seed A.3 §4.1), the seed's two missing shifts 2→3 and 3→4 in particular (Fig. 11), with
the seed's reward 20/k and with a constant reward 20 (a deviation, as in the maze experiment:
with 20/k and α = 0.9 a long exploratory episode overwrites the goal's value and the greedy
policy loops); the shifts learned with the constant reward are executed on the robot and graded
by the engaged gear.

What the robot is told: the semantic map "gear ↔ knob position" (seed §4.3: "given in
advance") and that fifth gear is the target, both from a person who moves the knob into each
gear and through the three neutral junctions once (:func:`teach_gears`, ``--set
teach_error``). The taught positions name the discovered nodes (:data:`GEAR_MATCH`), and the
names pick the graph's goal and every Q-learning task's start and goal. The discovery itself
uses none of it (:func:`gear_rig`), so a person's error can change names, never what the robot
finds. The truth grades the naming (:func:`true_states`) and the executed shifts (the engaged
gear). The rig, the Q-learning
statistics and the figures are shared with the other mechanisms
(:mod:`~tactile_skills.experiments.mechanism_common`).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import networkx as nx
import numpy as np

from tactile_skills.control.csf import CSFConfig, CSFController
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.mechanism_common import (
    CONSTANT_REWARD,
    F0,
    HAND_HOLD,
    band_figure,
    build_robot,
    fmt,
    graph_figure,
    learn_graph_task,
    save_graph,
    stats,
)
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.discovery import DiscoveryConfig, discover
from tactile_skills.learning.graph import EdgeKey, TaskGraph
from tactile_skills.learning.physical import ConstraintExplorer
from tactile_skills.learning.qlearning import GraphEnvironment, QLearningConfig
from tactile_skills.learning.task import OPTION, POSITION_ERROR, TaskDescription, check_error, teach
from tactile_skills.log.report import Comparison
from tactile_skills.sim.gearbox import GEARS, Gearbox, GearboxMechanism
from tactile_skills.sim.mujoco_robot import MujocoRobot

#: In-plane search directions of the knob (seed A.3 §4.3: "all Cartesian axes").
GEAR_DIRECTIONS = ((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
                   (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0, 0.0, 0.0))
#: Probing wrenches in the FS frame ``[t n b]`` (the normal is carried from +z): ±f₀ along the
#: in-plane binormal (wall following), then −f₀ along the normal, i.e. pressing down (the
#: seed's "negative binormal", which in its frame was z).
GEAR_WRENCHES = ((0.0, 0.0, F0, 0.0, 0.0, 0.0), (0.0, 0.0, -F0, 0.0, 0.0, 0.0), (0.0, -F0, 0.0, 0.0, 0.0, 0.0))
GEAR_DISCOVERY = DiscoveryConfig(path_tolerance=0.006, node_tolerance=0.015, min_divergence=0.015)
#: A node within this distance (m, in the gate's plane) of a taught gear's or neutral junction's
#: knob position takes its name (:meth:`TaskDescription.label_nodes`). A person's error up to a
#: third of it is accepted (:func:`~tactile_skills.learning.task.check_error`).
GEAR_MATCH = 0.012
#: The graph's target (seed A.3 §4.3: "We set the fifth gear as a target node"), named after
#: the discovery.
TARGET_GEAR = "5"
#: The seed's two shifts learned by Q-learning after the discovery (Fig. 11).
SEED_SHIFTS = (("2", "3"), ("3", "4"))


def teach_gears(gb: Gearbox, error: float = 0.0, seed: int = 0) -> TaskDescription:
    """The person's teaching of the gearbox ``gb`` (placed): they move the knob, held by the
    robot, into each gear and through the three neutral junctions once and name each; the robot
    records its TCP there. Simulated: the true knob positions (:attr:`Gearbox.gear_positions`,
    :attr:`Gearbox.neutral_positions` through :meth:`Gearbox.knob_world` — the only place the
    learner's knowledge of the gate comes from the fixture) plus a person's error of σ ``error``
    (m per axis), drawn from ``seed``; 0 hands the truth through. The goal is fifth gear."""
    names = {**gb.gear_positions, **gb.neutral_positions}
    return teach({name: gb.knob_world(x, y) for name, (x, y) in names.items()}, goal=TARGET_GEAR,
                 position_error=error, seed=seed,
                 source="gear names: the knob moved into each gear and neutral junction once by a person")


@dataclass
class GearRig:
    robot: MujocoRobot
    gearbox: Gearbox
    mech: GearboxMechanism
    explorer: ConstraintExplorer
    #: What the robot was taught: the named knob positions and the target gear.
    task: TaskDescription


def never(p: FloatArray, q: FloatArray) -> bool:
    """The discovery's goal test: none (see :func:`gear_rig`)."""
    return False


def gear_rig(teach_error: float = 0.0, seed: int = 0) -> GearRig:
    """The gearbox in third gear, the robot holding the knob, the explorer, and the person's
    teaching of the gate with an error of σ ``teach_error`` (m per axis, :func:`teach_gears`;
    the default 0 teaches the true positions, for tests of the mechanism).

    The explorer has no goal test: the discovery probes every node anyway (``explore_goal``),
    and fifth gear, the target, is named after it from the taught positions. The seed's target
    ends the first pass where the knob comes within :data:`GEAR_MATCH` of it; tested on a
    taught position, that place moved by a recorded sample (2.5 mm) with a person's error of
    2 mm σ, and the discovery that followed missed fourth gear (σ 2 mm, seeds 0–3; with the
    true position it found every gear). Without the goal test the discovery is the same for
    every teaching and finds all nine states.
    """
    gb = Gearbox(name="gearbox")
    robot, fixture = build_robot(gb, (gb.throw, 0.0, gb.knob_height))
    mech = fixture.attach(robot)
    mech.set_lever(fixture.throw, 0.0)
    robot.read()
    mech.grasp.close(robot.data)
    explorer = ConstraintExplorer(robot, CSFController(CSFConfig(rotation=HAND_HOLD)), never)
    return GearRig(robot, fixture, mech, explorer, teach_gears(fixture, teach_error, seed))


def gear_states(graph: TaskGraph, task: TaskDescription) -> dict[int, str]:
    """The semantic map of seed A.3 §4.3: node → gear or neutral junction, by the knob position
    taught nearest in the gate's plane (one-line ConfigError if the teaching cannot name the
    nodes, :meth:`TaskDescription.label_nodes`)."""
    return task.label_nodes(graph, GEAR_MATCH, axes=(0, 1), what="gear")


def true_states(graph: TaskGraph, gb: Gearbox) -> dict[int, str]:
    """Grading: node → the gear or neutral junction whose true knob position is nearest in the
    gate's plane, for nodes within half the spacing of the gate (truth)."""
    names = {**gb.gear_positions, **gb.neutral_positions}
    reach = min(gb.throw, gb.plane_spacing) / 2
    out = {}
    for node in graph.nodes:
        p = graph.position(node)[:2]
        d = {name: float(np.linalg.norm(p - gb.knob_world(x, y)[:2])) for name, (x, y) in names.items()}
        name = min(d, key=lambda k: d[k])
        if d[name] <= reach:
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


@experiment("gearbox", "Learning to shift a manual gearbox with five gears and reverse", "seed A.3 §4.3, Fig. 10-11",
            options={OPTION: f"σ of a person's taught knob positions, mm per axis (default {POSITION_ERROR * 1e3:g})"})
def gearbox_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the knob of a gear lever in an H-gate (five gears, reverse behind a lockout
    that needs a press down) from third gear, compliant in orientation. It discovers the gate's
    graph with the CSF controller, probing ±x, ±y with an in-plane wall-following force of ±7 N
    and a 7 N press down; fifth gear is the graph's target. Q-learning then learns, on
    the graph, how to shift between any two gears, the seed's missing 2→3 and 3→4 in particular,
    with the seed's reward 20/k and with a constant reward (:data:`CONSTANT_REWARD`); the shifts
    learned with the constant reward are executed on the robot (from the gear reached over the
    graph's shortest path) and graded by the engaged gear. The gear names and the target come
    from a person's teaching (:func:`teach_gears`, ``--set teach_error``)."""
    episodes = 20 if ctx.quick else 30
    teach_error = ctx.float_option(OPTION, POSITION_ERROR * 1e3) / 1e3
    check_error(teach_error, GEAR_MATCH, "the radius within which a taught knob position names a node")
    ctx.progress("discovering the gate", 0.05)
    rig = gear_rig(teach_error, ctx.seed)
    gb, mech, explorer = rig.gearbox, rig.mech, rig.explorer
    found = discover(explorer, GEAR_DIRECTIONS, GEAR_WRENCHES, GEAR_DISCOVERY)
    graph = found.graph
    states = gear_states(graph, rig.task)
    node_of = rig.task.named_nodes(graph, states, axes=(0, 1))
    graph.goal = node_of[TARGET_GEAR]
    save_graph(ctx, graph, "gearbox_graph.json")
    truth = true_states(graph, gb)
    true_points = teach_gears(gb).points  # grading: the positions a person without error would teach
    wrong = {node: {"taught": name, "true": truth.get(node)} for node, name in states.items()
             if truth.get(node) != name}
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
        "labels_truth": {"labelled": len(states), "correct": len(states) - len(wrong), "wrong": wrong},
        "task": {**rig.task.to_dict(), "teaching_error_m": {
            name: float(np.linalg.norm(rig.task.point(name)[:2] - p[:2])) for name, p in true_points.items()}},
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
        Comparison("nodes named by the taught gears, right / named", f"{len(states) - len(wrong)} / {len(states)}",
                   "semantic map given in advance", f"taught by a person, σ {teach_error * 1e3:g} mm; graded by the "
                   "nearest true knob position"),
    ]
    notes = [f"Gear names and the target (fifth gear) come from a person's teaching of the knob positions "
             f"(σ {teach_error * 1e3:g} mm per axis); a node within {GEAR_MATCH * 1e3:g} mm of a taught position takes "
             "its name, and the names pick each shift's start and goal."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


