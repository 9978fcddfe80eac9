"""Seed A.3 §4.1: maze learning on physics — experiments ``maze`` and ``maze-locked``.

The Panda holds a stylus (spherical tip, radius 5 mm) whose tip rides on the floor plate of a
maze (:mod:`tactile_skills.sim.maze`; corridors 2 mm wider than the tip, walls from the layout
file). The operator's guidance to the start node (seed §4.1, "we manually guided the robot to
the start node") is a scripted impedance move; from there:

1. **Discovery** (middle and lowest level): Algorithm 1
   (:func:`~tactile_skills.learning.discovery.discover`) with the four planar search
   directions and the ±7 N binormal probing wrenches, the lowest level being
   :class:`~tactile_skills.learning.physical.ConstraintExplorer` with the
   :class:`~tactile_skills.control.csf.CSFController` — translation following the constraint
   with the seed's 2000 N/m tangential gain and zero across, the stylus orientation held, the
   stylus pressed on the plate with 3 N. The goal predicate is the measured TCP within
   0.2 cells (:data:`GOAL_RADIUS`) of the goal point a person taught (:func:`teach_maze`: the
   goal cell's centre with a person's error, ``--set teach_error``). Graded against the
   layout's true graph (simulator truth): nodes matched within half a cell, the goal node
   against the true goal cell, edges, robot time.
2. **Q-learning** (highest level) over 20 seeds with the seed's α = 0.9, γ = 0.92, ε = 0.8:

   * ``maze``: on the discovered graph alone (seed §4.1: "the algorithm at the highest level has
     all the necessary information and can continue learning without the robot having to
     perform the movements"), with the reward held at 20 (the seed's 20/k does not stay
     converged with α = 0.9: see :mod:`~tactile_skills.learning.qlearning`; reported beside);
   * ``maze-locked``: the graph alone cannot know the gate, so every transition is executed on
     the simulated robot (:class:`~tactile_skills.learning.physical.PhysicalEnvironment`): a
     replayed edge through the locked gate is blocked and returns to its start node. Each
     (edge, gate state) pair is executed physically once and memoised; the robot time a real
     robot would spend on all episodes is reported as well. States carry ``κ = 1`` previous
     node (seed eq. (10)) with eligibility traces (λ = 0.9) and the held reward; the seed's
     shortest-path alternative is executed on the robot and fails. Beside it, the same learner
     with the history it finds itself (``history="learned"``,
     :mod:`~tactile_skills.learning.history`, beyond the seed), and the history it chose: the
     packaged ``locked_long_dead_end`` puts the key at the end of a long dead end on the other
     branch from the gate, where no small κ tells whether the key was visited.

   Convergence: the first episode after which the greedy policy stays on the optimal number of
   transitions (:func:`~tactile_skills.learning.qlearning.episodes_to_converge`); the optimum is
   computed from the layout's truth (for the locked maze, over the gate's states).
3. **Baseline** (``maze`` only): reinforcement learning that does not exploit the constraints
   (:mod:`tactile_skills.learning.baseline`) — tabular Q-learning over 2.5 cm moves always, and
   a stable-baselines3 agent when the optional extra ``rl`` is installed (full run, or
   ``--set sb3=on``; ``--set sb3=off`` skips it). Physical rollouts and robot time until the
   greedy policy reaches the goal, against the hierarchical learner's probes.

Options: ``--set layout=FILE`` (a layout file or packaged maze name), ``--set cell=0.05`` (cell
size, m), ``--set teach_error=2`` (σ of the taught goal point, mm per axis), ``--set sb3=auto|on|off``.

What the robot is told: where the maze ends, as one point a person taught (:func:`teach_maze`);
the start is where the operator put the stylus (:class:`GuideToStart`). Everything else it
discovers; the layout file is the simulator's truth, for grading.
"""

from __future__ import annotations

import time
from collections import Counter, deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np

from tactile_skills import loop
from tactile_skills.config import validate
from tactile_skills.control.csf import CSFConfig, CSFController, CSFPart
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.baseline import (
    TABULAR_Q,
    BaselineResult,
    GridMoves,
    ReachConfig,
    ReachTask,
    deep_baseline,
    summary,
    tabular_baseline,
)
from tactile_skills.learning.discovery import Discovery, ProbeEnd, discover
from tactile_skills.learning.graph import TaskGraph
from tactile_skills.learning.graph_world import maze_discovery_config
from tactile_skills.learning.physical import ConstraintExplorer, ExplorerConfig, GoalPredicate, PhysicalEnvironment
from tactile_skills.learning.qlearning import (
    Environment,
    EpisodeRecord,
    GraphEnvironment,
    QLearner,
    QLearningConfig,
    episodes_to_converge,
    execute_plan,
    shortest_path_plan,
)
from tactile_skills.learning.task import OPTION, POSITION_ERROR, TaskDescription, check_error, teach
from tactile_skills.log.plots import save
from tactile_skills.log.report import Comparison
from tactile_skills.robot.safety import SafetyLimits
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.fixtures import Table
from tactile_skills.sim.maze import Maze, MazeGate, attach_gate
from tactile_skills.sim.maze_layout import Cell, MazeLayout, MazeNode
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.reach import Reach, check_maze, tcp_height_over_floor
from tactile_skills.sim.scene import RobotConfig, Scene, SceneConfig
from tactile_skills.sim.tools import ProbeTool
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to

#: Radius of the stylus tip (m) and the corridors' free play across (m).
TIP_RADIUS = 0.005
CORRIDOR_PLAY = 0.002
#: Force (N) pressing the stylus on the plate, held in ``O``.
PRESS = 3.0
#: Centre of the maze plate's underside in ``O`` (m): in front of the robot, on a table.
MAZE_POS = (0.48, 0.0, 0.09)
SEEDS = 20
#: Q-learning episodes per seed (graph model) and on the robot (locked maze).
EPISODES = 30
LOCKED_EPISODES = 40
#: The baselines succeed when their greedy route is at most this much longer than the shortest.
ROUTE_FACTOR = 1.25
#: The user's grid of the tabular baseline (m): about a corridor width, not tied to the cells.
USER_STEP = 0.01
#: Training actions of the stable-baselines3 baseline in a full run.
SB3_BUDGET = 16384
#: Safety limits of every run: Franka's defaults with a 0.3 m/s Cartesian speed reflex.
SAFETY = SafetyLimits(tcp_speed_limit=0.3)
#: The goal predicate's radius around the taught goal point, in cells; a person's error up to a
#: third of it is accepted (:func:`~tactile_skills.learning.task.check_error`).
GOAL_RADIUS = 0.2


@dataclass
class MazeRig:
    """A maze scene with the robot holding the stylus on the start cell."""

    robot: MujocoRobot
    maze: Maze
    layout: MazeLayout
    gate: MazeGate | None
    guide_time_s: float
    #: What the robot was taught: the goal point (:func:`teach_maze`).
    task: TaskDescription


class GuideToStart:
    """The operator's guidance to the start node: above it, down onto the plate, press."""

    name = "guide_to_start"
    signal_names: tuple[str, ...] = ()

    def __init__(self, target: FloatArray) -> None:
        self.target = target
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = Reference.hold(state)
        state = yield from move_to(ref, state, self.target + np.array([0.0, 0.0, 0.03]), speed=0.15)
        state = yield from move_to(ref, state, self.target + np.array([0.0, 0.0, 0.002]), speed=0.05)
        ref.stiffness[2] = 0.0
        ref.wrench_ff[2] = -PRESS
        yield from hold(ref, state, 0.5)


def maze_scene(layout: str, cell: float) -> SceneConfig:
    """The Panda with the stylus and the maze on a table."""
    maze = validate(Maze, {"name": "maze", "layout": layout, "cell_size": cell,
                           "corridor_width": 2 * TIP_RADIUS + CORRIDOR_PLAY, "pos": MAZE_POS}, "--set layout")
    w, h = maze.maze_layout().size
    table = Table(name="table", pos=(MAZE_POS[0], MAZE_POS[1], 0.0), size=(w + 0.1, h + 0.1, MAZE_POS[2]))
    tool = ProbeTool(tip_radius=TIP_RADIUS, friction=0.15)
    return SceneConfig(robot=RobotConfig(tool=tool), safety=SAFETY, fixtures=(table, maze))


def teach_maze(maze: Maze, layout: MazeLayout, error: float = 0.0, seed: int = 0) -> TaskDescription:
    """The person's teaching of the maze's goal: they guide the stylus to the goal cell once and
    the robot records the TCP there. Simulated: the centre of the layout's goal cell ``G``
    (:meth:`Maze.cell_point` — the only place the learner's goal comes from the maze) plus a
    person's error of σ ``error`` (m per axis), drawn from ``seed``; 0 hands the truth through."""
    goal = maze.cell_point(layout, layout.goal) + np.array([0.0, 0.0, TIP_RADIUS])
    return teach({"goal": goal}, goal="goal", position_error=error, seed=seed,
                 source="goal: the stylus guided to the maze's goal cell once by a person")


def build_rig(layout: str, cell: float, seed: int = 0, teach_error: float = 0.0) -> MazeRig:
    """Compile the scene, add the gate mechanism, guide the stylus onto the start cell, and have
    the person teach the goal with an error of σ ``teach_error`` (m per axis, :func:`teach_maze`;
    the default 0 teaches the goal cell's centre, for tests of the explorer)."""
    config = maze_scene(layout, cell)
    robot = MujocoRobot(Scene.from_config(config), seed=seed)
    maze = config.fixture("maze")
    assert isinstance(maze, Maze)
    grid = maze.maze_layout()
    gate = attach_gate(robot, maze)
    start = maze.cell_point(grid, grid.start) + np.array([0.0, 0.0, TIP_RADIUS])
    result = loop.run(robot, GuideToStart(start), CartesianImpedance(), max_duration=20.0, record=False)
    if not result.completed:
        raise RuntimeError(f"guiding the stylus to the start failed: {result.stop_reason} {result.detail}")
    return MazeRig(robot, maze, grid, gate, result.duration_s, teach_maze(maze, grid, teach_error, seed))


def maze_goal(rig: MazeRig) -> GoalPredicate:
    """The task's goal: the measured TCP within :data:`GOAL_RADIUS` cells of the taught goal
    point (in the plane of the maze)."""
    goal = rig.task.goal_point()[:2]
    radius = GOAL_RADIUS * rig.layout.cell_size

    def reached(p: FloatArray, q: FloatArray) -> bool:
        return float(np.hypot(p[0] - goal[0], p[1] - goal[1])) <= radius

    return reached


def maze_explorer(rig: MazeRig) -> ConstraintExplorer:
    """The CSF explorer of the maze: translation follows, the stylus orientation is held."""
    csf = CSFController(CSFConfig(rotation=CSFPart(follow=False, stiffness=60.0, max_lag=0.05)))
    c = rig.layout.cell_size
    config = ExplorerConfig(speed=0.05, start_distance=0.4 * c, follow_speed=0.1)
    return ConstraintExplorer(rig.robot, csf, maze_goal(rig), config, contact_wrench=(0, 0, -PRESS, 0, 0, 0),
                              safety=SAFETY)


# -- grading -------------------------------------------------------------------------------


def match_nodes(graph: TaskGraph, layout: MazeLayout) -> dict[int, Cell]:
    """Discovered node → true node (cell) within half a cell, each true node at most once."""
    truth = layout.true_graph()
    pairs = sorted((float(np.linalg.norm(truth.nodes[c]["xy"] - graph.position(n)[:2])), n, c)
                   for n in graph.nodes for c in truth.nodes)
    mapping: dict[int, Cell] = {}
    for dist, n, c in pairs:
        if dist <= 0.5 * layout.cell_size and n not in mapping and c not in mapping.values():
            mapping[n] = c
    return mapping


def grade(discovery: Discovery, layout: MazeLayout) -> dict[str, Any]:
    """Nodes and edges found against the layout's true graph."""
    graph = discovery.graph
    truth = layout.true_graph()
    mapping = match_nodes(graph, layout)
    found_edges = {frozenset((mapping[u], mapping[v])) for u, v, _ in graph.edges
                   if u in mapping and v in mapping and mapping[u] != mapping[v]}
    true_edges = {frozenset(e) for e in truth.edges}
    return {
        "nodes_found": len(mapping),
        "nodes_true": truth.number_of_nodes(),
        "nodes_discovered": len(graph),
        "spurious_nodes": len(graph) - len(mapping),
        "edges_found": len(found_edges & true_edges),
        "edges_true": len(true_edges),
        "spurious_edges": len(found_edges - true_edges),
        "directed_edges": len(graph.edges),
        "start_matched": mapping.get(graph.start) == layout.start if graph.start is not None else False,
        "goal_matched": mapping.get(graph.goal) == layout.goal if graph.goal is not None else False,
        "node_error_m": {"max": max((float(np.linalg.norm(truth.nodes[c]["xy"] - graph.position(n)[:2]))
                                     for n, c in mapping.items()), default=None)},
    }


def optimal_steps(layout: MazeLayout) -> int:
    """Fewest edges from start to goal of the true graph, the gate included (breadth-first over
    (node, unlocked)): a gated edge leaves the robot where it was until the key node was visited."""
    truth = layout.true_graph()
    start = (layout.start, layout.gate is None)
    depth = {start: 0}
    todo = deque([start])
    while todo:
        node, unlocked = todo.popleft()
        if node == layout.goal:
            return depth[(node, unlocked)]
        for nxt in truth.neighbors(node):
            target = node if truth.edges[node, nxt]["gated"] and not unlocked else nxt
            state = (target, unlocked or truth.nodes[target]["kind"] is MazeNode.KEY)
            if state not in depth:
                depth[state] = depth[(node, unlocked)] + 1
                todo.append(state)
    raise ConfigError(f"{layout.source}: the goal cannot be reached")


# -- Q-learning ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Learning:
    """Q-learning over seeds: per-seed records and episodes to converge."""

    label: str
    records: list[list[EpisodeRecord]]
    converged: list[int | None]
    first_optimal: list[int | None]
    #: the history each seed's learner found (``history="learned"``), else empty
    histories: list[dict[str, list[str]]]

    def stats(self) -> dict[str, Any]:
        done = [c for c in self.converged if c is not None]
        first = [f for f in self.first_optimal if f is not None]
        return {
            "mean": float(np.mean(done)) if done else None,
            "std": float(np.std(done)) if done else None,
            "converged_seeds": len(done),
            "seeds": len(self.converged),
            "first_optimal": {"mean": float(np.mean(first)) if first else None,
                              "std": float(np.std(first)) if first else None, "seeds": len(first)},
        }


def learn(label: str, env: Environment, config: QLearningConfig, optimal: int, episodes: int) -> Learning:
    learners = [QLearner(config, seed=seed) for seed in range(SEEDS)]
    records = [learner.learn(env, episodes) for learner in learners]
    return Learning(label, records, [episodes_to_converge(r, optimal) for r in records],
                    [next((e.episode for e in r if e.greedy_steps == optimal), None) for r in records],
                    [learner.history.chosen() if learner.history is not None else {} for learner in learners])


# -- figures -------------------------------------------------------------------------------


def graph_figure(ctx: ExperimentContext, discovery: Discovery, layout: MazeLayout, title: str) -> Path:
    """The discovered graph on the maze with the recorded passes (seed A.3 Fig. 5)."""
    fig, ax = plt.subplots(figsize=(7, 6))
    for r in layout.wall_rectangles():
        ax.add_patch(plt.Rectangle((r.x_min, r.y_min), r.x_max - r.x_min, r.y_max - r.y_min, color="0.82", zorder=-2))
    if layout.gate is not None and layout.key is not None:
        for cell, color, label in ((layout.gate, "tab:red", "gate"), (layout.key, "gold", "key")):
            x, y = layout.center(cell)
            c = layout.cell_size
            ax.add_patch(plt.Rectangle((x - c / 2, y - c / 2), c, c, color=color, alpha=0.35, zorder=-1,
                                       label=label))
    for trace in discovery.traces:
        p = trace.trajectory.p
        ax.plot(p[:, 0], p[:, 1], color="0.55", lw=0.6, alpha=0.7, zorder=0)
    for key in discovery.graph.edges:
        edge = discovery.graph.edge(key)
        right = edge.action.wrench[2] > 0.0
        p = edge.trajectory.p
        ax.plot(p[:, 0], p[:, 1], color="tab:blue" if right else "tab:purple", lw=1.2, alpha=0.8, zorder=0,
                label="edge, +7 N (right-hand wall)" if right else "edge, −7 N (left-hand wall)")
    discovery.graph.draw(ax, trajectories=False, title=title)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), fontsize=7, loc="upper right")
    return save(fig, ctx.path("discovered_graph.png"))


def learning_figure(ctx: ExperimentContext, runs: list[Learning], optimal: int, name: str) -> Path:
    """Learning cost (path length of each learning episode) over 20 seeds, median and 70 % band
    (seed A.3 Fig. 7), and the share of seeds whose greedy policy is optimal after each episode."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for run in runs:
        cost = np.array([[r.path_length_m for r in recs] for recs in run.records])
        episodes = np.arange(1, cost.shape[1] + 1)
        lo, mid, hi = np.percentile(cost, [15, 50, 85], axis=0)
        line = axes[0].plot(episodes, mid, label=run.label)[0]
        axes[0].fill_between(episodes, lo, hi, color=line.get_color(), alpha=0.2)
        optimal_share = np.mean([[r.greedy_steps == optimal for r in recs] for recs in run.records], axis=0)
        axes[1].step(episodes, optimal_share, where="post", color=line.get_color(), label=run.label)
    axes[0].set_xlabel("episode")
    axes[0].set_ylabel("path length of the episode (m)")
    axes[0].set_title("learning cost, median and 70 % band of 20 seeds", fontsize=9)
    axes[1].set_xlabel("episode")
    axes[1].set_ylabel(f"seeds whose greedy policy is optimal ({optimal} transitions)")
    axes[1].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=7)
    axes[0].legend(fontsize=7)
    return save(fig, ctx.path(name))


# -- experiments ---------------------------------------------------------------------------


#: Help texts of the maze experiments' ``--set layout=`` and ``--set cell=`` options.
LAYOUT_HELP = "a maze layout file (.txt) or a packaged maze's name"
CELL_HELP = "cell size in metres (default 0.05)"


def maze_options(ctx: ExperimentContext, default_layout: str) -> tuple[str, float]:
    layout = ctx.option("layout", default_layout)
    try:
        cell = ctx.float_option("cell", 0.05)
    except ValueError:
        raise ConfigError(f"--set cell must be a number of metres, got {ctx.option('cell', '')!r}") from None
    if not 2 * TIP_RADIUS + CORRIDOR_PLAY < cell <= 0.2:
        raise ConfigError(f"--set cell={cell}: the cell must be wider than the corridor "
                          f"({2 * TIP_RADIUS + CORRIDOR_PLAY} m) and at most 0.2 m")
    check_maze_reach(layout, cell)
    return layout, cell


#: Help text of the maze experiments' ``--set teach_error=`` option.
TEACH_HELP = f"σ of a person's taught goal point, mm per axis (default {POSITION_ERROR * 1e3:g})"


def teach_option(ctx: ExperimentContext, cell: float) -> float:
    """``--set teach_error`` (mm) as metres, refused in one line if 3σ exceeds the goal radius."""
    error = ctx.float_option(OPTION, POSITION_ERROR * 1e3) / 1e3
    check_error(error, GOAL_RADIUS * cell, f"the goal radius of {GOAL_RADIUS:g} cells")
    return error


def check_maze_reach(layout: str, cell: float) -> None:
    """Refuse, before any run, a maze whose cells the stylus cannot reach held as at the start
    (:func:`~tactile_skills.sim.reach.check_maze`: one-line :class:`ConfigError` naming the cells
    out of reach and the cell size that fits)."""
    config = maze_scene(layout, cell)
    maze = config.fixture("maze")
    assert isinstance(maze, Maze)
    arm = Scene.from_config(config.model_copy(update={"fixtures": ()}))
    check_maze(Reach(arm), maze, tcp_height_over_floor(arm))


def check_goal_taught(rig: MazeRig, discovery: Discovery) -> None:
    """After a discovery that never reached the goal: refuse, in one line, a taught goal point
    the stylus passed within half a cell of but never within the goal radius of (the person's
    error put the goal beside the corridor). A goal point far from everywhere the stylus went
    may lie behind a gate that stayed shut: that is a result, not bad input."""
    if discovery.graph.goal is not None or not discovery.traces:
        return
    goal = rig.task.goal_point()[:2]
    nearest = min(float(np.min(np.linalg.norm(t.trajectory.p[:, :2] - goal, axis=1))) for t in discovery.traces)
    c = rig.layout.cell_size
    if nearest <= 0.5 * c:
        raise ConfigError(f"the taught goal point is {nearest * 1e3:.1f} mm from the nearest place the stylus "
                          f"reached, beyond the goal radius ({GOAL_RADIUS * c * 1e3:g} mm): the teaching error "
                          f"(--set {OPTION}) is too large")


def _explore(ctx: ExperimentContext, layout_name: str, cell: float, kappa: int, teach_error: float
             ) -> tuple[MazeRig, ConstraintExplorer, Discovery, dict[str, Any]]:
    ctx.progress("guiding the stylus to the start", 0.02)
    rig = build_rig(layout_name, cell, ctx.seed, teach_error)
    ctx.film(rig.robot)
    explorer = maze_explorer(rig)
    ctx.progress("discovering the graph on physics", 0.05)
    wall0 = time.perf_counter()
    discovery = discover(explorer, config=maze_discovery_config(cell, kappa))
    wall = time.perf_counter() - wall0
    check_goal_taught(rig, discovery)
    graded = grade(discovery, rig.layout)
    ends = [t.end.value for t in discovery.traces]
    metrics = {
        **graded,
        "exploration_time_s": explorer.robot_time_s,
        "exploration": {
            "robot_time_s": explorer.robot_time_s,
            "discovery_time_s": discovery.exploration_time_s,
            "wall_time_s": wall,
            "realtime_factor": explorer.robot_time_s / wall if wall > 0 else None,
            "probes": explorer.probes,
            "probes_moving": len(discovery.traces),
            "replays": explorer.replays,
            "ends": {e.value: ends.count(e.value) for e in ProbeEnd},
            "safety_stops": explorer.safety_stops,
            "kappa": kappa,
            "speed_m_s": explorer.config.speed,
        },
        "layout": {"source": rig.layout.source, "cell_size_m": cell, "rows": list(rig.layout.rows)},
        "task": {**rig.task.to_dict(), "teaching_error_m": float(np.linalg.norm(rig.task.goal_point()[:2]
                                                                                - rig.layout.goal_xy))},
    }
    return rig, explorer, discovery, metrics


def _discovery_comparisons(m: dict[str, Any]) -> list[Comparison]:
    e = m["exploration"]
    return [
        Comparison("nodes found / true", f"{m['nodes_found']}/{m['nodes_true']} ({m['spurious_nodes']} spurious)",
                   "8/8 (three passes find all, two more confirm)", "matched to the layout's truth within ½ cell"),
        Comparison("edges found / true (undirected)", f"{m['edges_found']}/{m['edges_true']}", "all (Fig. 5)", ""),
        Comparison("exploration robot time", f"{m['exploration_time_s']:.0f} s ({e['probes']} probes, "
                   f"{e['replays']} replays)", "not given (≈10× shorter than [7])",
                   f"stylus at {e['speed_m_s'] * 100:.0f} cm/s along the corridors"),
    ]


@experiment("maze", "Maze learning on physics: CSF discovery, Q-learning, RL baseline",
            "seed A.3 §3.2–3.4, §4.1, Fig. 5 and Fig. 7 left; Algorithm 1; eq. (1)–(13)",
            options={"layout": LAYOUT_HELP + " (default seed_maze)", "cell": CELL_HELP, OPTION: TEACH_HELP,
                     "sb3": "the Stable-Baselines3 baseline: auto (not with --quick), on or off"})
def maze_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The stylus explores the seed's maze (A.3 Fig. 6) with the CSF controller until the graph is
    complete; Q-learning then finds the optimal sequence of nodes on the discovered graph without
    the robot; reinforcement learning that ignores the constraints is run on the same robot for
    comparison."""
    layout_name, cell = maze_options(ctx, "seed_maze")
    teach_error = teach_option(ctx, cell)
    rig, explorer, discovery, metrics = _explore(ctx, layout_name, cell, 0, teach_error)
    graph = discovery.graph
    optimal = optimal_steps(rig.layout)
    ctx.progress("Q-learning on the graph", 0.6)
    figures = [graph_figure(ctx, discovery, rig.layout, "discovered graph (seed A.3 Fig. 5)")]
    notes: list[str] = []
    comparisons = _discovery_comparisons(metrics)
    if graph.goal is None:
        notes.append("the goal was not reached during discovery: no Q-learning")
        metrics["episodes_to_converge"] = {"mean": None, "std": None}
        return ExperimentOutput(metrics, comparisons, figures, notes)
    env = GraphEnvironment(graph)
    held = learn("reward held at 20", env, QLearningConfig(reward_over_steps=False), optimal, EPISODES)
    seed_reward = learn("seed's reward 20/k", env, QLearningConfig(), optimal, EPISODES)
    figures.append(learning_figure(ctx, [held, seed_reward], optimal, "learning_curve.png"))
    metrics["episodes_to_converge"] = held.stats()
    metrics["q_learning"] = {"optimal_steps": optimal, "reward_held": held.stats(),
                             "reward_over_steps": seed_reward.stats(), "episodes": EPISODES,
                             "robot_time_s": 0.0}
    hierarchical = explorer.probes
    metrics["hierarchical_rollouts"] = hierarchical
    ctx.progress("baseline: tabular Q-learning over moves", 0.7)
    explorer.reset()
    user = _tabular(rig, explorer, USER_STEP, 500, budget=400 if ctx.quick else 3000, seeds=2 if ctx.quick else 5)
    aligned = _tabular(rig, explorer, cell / 2, 200, budget=400 if ctx.quick else 1000,
                       seeds=3 if ctx.quick else SEEDS)
    metrics["baseline"] = {"tabular_user_grid": user, "tabular_cell_grid": aligned}
    metrics["baseline_rollouts"] = user["rollouts"]["mean"]
    sb3 = ctx.option("sb3", "auto")
    if sb3 not in ("auto", "off", "on"):
        raise ConfigError(f"--set sb3 must be auto, on or off, got {sb3!r}")
    deep: BaselineResult | str | None = None
    if sb3 == "on" or (sb3 == "auto" and not ctx.quick):
        ctx.progress("baseline: stable-baselines3 PPO", 0.8)
        deep = deep_baseline(lambda: _reach_task(layout_name, cell, ctx.seed, teach_error), ctx.seed,
                             budget_steps=2048 if ctx.quick else SB3_BUDGET, test_every=2048,
                             max_length=ROUTE_FACTOR * _route_length(rig.layout))
    if isinstance(deep, BaselineResult):
        metrics["baseline"]["sb3"] = summary([deep]) | {"actions": deep.steps, "test_rollouts": deep.test_rollouts}
    elif isinstance(deep, str):
        metrics["baseline"]["sb3"] = {"skipped": deep}
        notes.append(deep)
    else:
        metrics["baseline"]["sb3"] = {"skipped": "not run (quick run or --set sb3=off)"}
    ratio = metrics["baseline_rollouts"] / hierarchical
    metrics["baseline_ratio"] = ratio
    figures.append(_baseline_figure(ctx, metrics, explorer.robot_time_s))
    held_stats = held.stats()
    seed_stats = seed_reward.stats()
    comparisons += [
        Comparison("Q-learning episodes to the optimal policy (20 seeds)",
                   f"{_fmt(held_stats['mean'])} ± {_fmt(held_stats['std'])} ({held_stats['converged_seeds']}/20 "
                   "converged)", "≤ 5 on average (Fig. 7 left)",
                   "reward held at 20; on the discovered graph, no robot motion"),
        Comparison("… with the seed's reward 20/k",
                   f"first optimal after {_fmt(seed_stats['first_optimal']['mean'])} episodes; stays optimal in "
                   f"{seed_stats['converged_seeds']}/20",
                   "—", "20/k with α = 0.9 lets long exploratory episodes undo the optimum"),
        Comparison("physical rollouts: baseline / hierarchical",
                   f"{'≥ ' if user['lower_bound'] else ''}{_fmt(user['rollouts']['mean'])} / {hierarchical} "
                   f"({'≥ ' if user['lower_bound'] else ''}{_fmt(ratio)}×)",
                   "hierarchical ≫ faster than RL without constraints (§2, [7])",
                   f"tabular Q over {USER_STEP * 100:.0f} cm moves ({user['succeeded']}/{user['runs']} seeds "
                   f"succeed within {user['budget']} episodes); hierarchical: every discovery probe, including "
                   "pushes that found no motion"),
        Comparison("… with moves aligned to the maze's cells (best case)",
                   f"{_fmt(aligned['rollouts']['mean'])} ± {_fmt(aligned['rollouts']['std'])} / {hierarchical} "
                   f"({_fmt(aligned['rollouts']['mean'] / hierarchical)}×); robot time "
                   f"{_fmt(aligned['robot_time_s']['mean'])} s vs {explorer.robot_time_s:.0f} s",
                   "—", f"{cell / 2 * 100:.1f} cm moves from the start cell's centre: uses the cell grid the "
                   "learner is not supposed to know"),
    ]
    notes += [
        "Q-learning runs on the discovered graph alone (seed §4.1); the physical cost of the hierarchical "
        "learner is its discovery.",
        "The baseline's moves are memoised per (grid point, move) after their first physical execution; its "
        "robot time counts every move of every episode.",
    ]
    return ExperimentOutput(metrics, comparisons, figures, notes)


@experiment("maze-locked", "Locked maze on physics: the gate opens after the key cell is visited",
            "seed A.3 §3.1, §3.3.1 eq. (10), §4.1 (second maze), Fig. 7 right, §5",
            options={"layout": LAYOUT_HELP + " with a key K and a gate L (default seed_maze_locked)",
                     "cell": CELL_HELP, OPTION: TEACH_HELP})
def maze_locked_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The maze's exit is blocked by a gate that opens only once the stylus has pressed on the key
    cell (a touch sensor in the simulator). Discovery with κ = 1 finds the graph; Q-learning with
    κ = 1 states then learns, with the transitions executed on the robot, to visit the key first —
    where the shortest path through the graph runs into the locked gate."""
    layout_name, cell = maze_options(ctx, "seed_maze_locked")
    teach_error = teach_option(ctx, cell)
    rig, explorer, discovery, metrics = _explore(ctx, layout_name, cell, 1, teach_error)
    if rig.gate is None:
        raise ConfigError(f"{rig.layout.source}: the locked maze needs a key 'K' and a gate 'L'")
    gate = rig.gate
    graph = discovery.graph
    figures = [graph_figure(ctx, discovery, rig.layout, "discovered graph, locked maze")]
    comparisons = _discovery_comparisons(metrics)
    notes: list[str] = []
    metrics["gate_opened_during_discovery"] = not gate.locked
    if graph.goal is None:
        notes.append("the goal was not reached during discovery: no Q-learning")
        metrics["episodes_to_converge"] = {"mean": None, "std": None}
        return ExperimentOutput(metrics, comparisons, figures, notes)
    ctx.progress("shortest path on the robot", 0.6)
    explorer.reset()
    gate.set_locked(True, rig.robot.data)
    data = rig.robot.data
    env = PhysicalEnvironment(explorer, graph, lambda: gate.locked, lambda locked: gate.set_locked(bool(locked), data))
    plan = shortest_path_plan(graph)
    plan_result = execute_plan(env, plan)
    optimal = optimal_steps(rig.layout)
    ctx.progress("Q-learning with the robot", 0.7)
    config = QLearningConfig(kappa=1, trace_decay=0.9, reward_over_steps=False)
    episodes = LOCKED_EPISODES if ctx.quick else 2 * LOCKED_EPISODES
    with_history = learn("κ = 1, Q(λ), reward held", env, config, optimal, episodes)
    found = learn("κ = 1 + learned history", env, config.model_copy(update={"history": "learned"}), optimal,
                  episodes)
    memoryless = learn("κ = 0", env, QLearningConfig(reward_over_steps=False, max_steps=60), optimal, 10)
    figures.append(learning_figure(ctx, [with_history, found], optimal, "learning_curve.png"))
    stats = with_history.stats()
    successes = sum(recs[-1].greedy_steps is not None for recs in with_history.records)
    found_stats = found.stats()
    found_successes = sum(recs[-1].greedy_steps is not None for recs in found.records)
    metrics["episodes_to_converge"] = stats
    metrics["q_learning"] = {
        "optimal_steps": optimal, "kappa": 1, "trace_decay": 0.9, "episodes": episodes,
        "final_greedy_reaches_goal": successes,
        "learned_history": {"episodes_to_converge": found_stats, "final_greedy_reaches_goal": found_successes,
                            "history_chosen": found.histories},
        "memoryless_final_greedy_reaches_goal": sum(recs[-1].greedy_steps is not None
                                                    for recs in memoryless.records),
        "physical_transitions": env.physical_steps, "physical_robot_time_s": env.physical_time_s,
        "transitions": env.steps, "equivalent_robot_time_s": env.equivalent_time_s,
    }
    metrics["shortest_path"] = {"plan_edges": len(plan), "reached_goal": plan_result.reached_goal,
                                "nodes_visited": list(plan_result.nodes)}
    comparisons += [
        Comparison("shortest path through the graph", "reaches the goal" if plan_result.reached_goal else
                   f"fails: blocked at node {plan_result.nodes[-1]} after {len(plan_result.nodes) - 1} edges",
                   "fails (§4.1, §5)", "executed on the robot with the gate locked"),
        Comparison("Q-learning (κ = 1) episodes to the first optimal greedy policy (20 seeds)",
                   f"{_fmt(stats['first_optimal']['mean'])} ± {_fmt(stats['first_optimal']['std'])} "
                   f"({stats['first_optimal']['seeds']}/20); the final greedy policy reaches the goal in "
                   f"{successes}/20", "converges (Fig. 7 right)",
                   f"optimal: {optimal} transitions via the key; every transition executed on the robot"),
        Comparison("… stays optimal to the last episode", f"{stats['converged_seeds']}/20 seeds, from episode "
                   f"{_fmt(stats['mean'])} ± {_fmt(stats['std'])}", "—",
                   "a κ = 1 state does not tell whether the key was visited earlier in the episode, so "
                   "exploratory episodes keep revising the gate node's values (the same on the synthetic world)"),
        Comparison("Q-learning with the history it found (κ = 1 + learned, beyond the seed)",
                   f"{found_stats['converged_seeds']}/20 seeds stay optimal, from episode {_fmt(found_stats['mean'])}"
                   f" ± {_fmt(found_stats['std'])}; the final greedy policy reaches the goal in {found_successes}/20",
                   "κ chosen by the user (§3.3.1)",
                   "states extended where the same state and action led to different nodes; chosen (seed 0): "
                   f"{_history_text(found.histories[0])} (key cell: node {_key_node(graph, rig.layout)}, truth); "
                   "with the gate locked at the start, reaching the goal means the key was visited"),
        Comparison("Q-learning without history (κ = 0)",
                   f"greedy policy reaches the goal in {metrics['q_learning']['memoryless_final_greedy_reaches_goal']}"
                   "/20 seeds", "—", "the gate's state is not in a κ = 0 state"),
    ]
    notes += [
        f"{env.physical_steps} distinct (edge, gate state) transitions were executed on the robot "
        f"({env.physical_time_s:.0f} s); all {env.steps} transitions of the 20 × {episodes} episodes and "
        f"their greedy tests would take {env.equivalent_time_s:.0f} s of robot time.",
    ]
    return ExperimentOutput(metrics, comparisons, figures, notes)


def _reach_task(layout: str, cell: float, seed: int, teach_error: float) -> ReachTask:
    rig = build_rig(layout, cell, seed, teach_error)  # the same seed: the same taught goal
    return ReachTask(rig.robot, maze_goal(rig), np.array([0.0, 0.0, -PRESS, 0.0, 0.0, 0.0]),
                     ReachConfig(), SAFETY)


def _route_length(layout: MazeLayout) -> float:
    """Length (m) of the shortest corridor route from start to goal (truth)."""
    return float(nx.shortest_path_length(layout.true_graph(), layout.start, layout.goal, weight="length"))


def _tabular(rig: MazeRig, explorer: ConstraintExplorer, step: float, max_moves: int, budget: int,
             seeds: int) -> dict[str, Any]:
    """Tabular Q-learning over moves of ``step`` from the start, ``seeds`` seeds of ``budget`` episodes."""
    explorer.reset()
    config = ReachConfig(step=step, move_time=max(0.2, 16.0 * step))
    task = ReachTask(rig.robot, maze_goal(rig), explorer.contact_wrench, config, SAFETY)
    grid = GridMoves(task)
    optimal = round(_route_length(rig.layout) / step)
    q = TABULAR_Q.model_copy(update={"max_steps": max_moves})
    out = summary([tabular_baseline(grid, seed, budget, int(ROUTE_FACTOR * optimal), q) for seed in range(seeds)])
    out.update({"step_m": step, "max_moves": max_moves, "optimal_moves": optimal, "route_factor": ROUTE_FACTOR,
                "physical_moves": grid.physical_steps, "physical_time_s": grid.physical_time_s,
                "grid_points_reached": grid.nodes_reached, "safety_stops": task.safety_stops})
    return out


def _baseline_figure(ctx: ExperimentContext, metrics: dict[str, Any], hierarchical_time: float) -> Path:
    """Rollouts and robot time until success, hierarchical against the baselines (log scale)."""
    base = metrics["baseline"]
    rows = [("hierarchical\n(discovery)", metrics["hierarchical_rollouts"], hierarchical_time, False),
            (f"tabular Q\n{USER_STEP * 100:.0f} cm moves", base["tabular_user_grid"]["rollouts"]["mean"],
             base["tabular_user_grid"]["robot_time_s"]["mean"], base["tabular_user_grid"]["lower_bound"]),
            ("tabular Q\ncell-aligned", base["tabular_cell_grid"]["rollouts"]["mean"],
             base["tabular_cell_grid"]["robot_time_s"]["mean"], base["tabular_cell_grid"]["lower_bound"])]
    sb3 = base.get("sb3", {})
    if sb3.get("rollouts"):
        rows.append(("SB3 PPO\ncontinuous", sb3["rollouts"]["mean"], sb3["robot_time_s"]["mean"], sb3["lower_bound"]))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    labels = [r[0] for r in rows]
    colors = ["tab:green"] + ["tab:gray"] * (len(rows) - 1)
    for ax, column, ylabel in ((axes[0], 1, "physical rollouts until success"),
                               (axes[1], 2, "robot time until success (s)")):
        bars = ax.bar(labels, [r[column] for r in rows], color=colors)
        for bar, row in zip(bars, rows, strict=True):
            if row[3]:
                bar.set_hatch("//")
        ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.tick_params(axis="x", labelsize=7)
    fig.suptitle("learning without the constraints (hatched: budget spent without success, a lower bound)",
                 fontsize=9)
    return save(fig, ctx.path("baseline.png"))


def _history_text(chosen: dict[str, list[str]]) -> str:
    """The features a learner found, each with the number of base windows it extends."""
    counts = Counter(f for features in chosen.values() for f in features)
    return "; ".join(f"{f} (at {n} windows)" for f, n in counts.most_common()) or "none"


def _key_node(graph: TaskGraph, layout: MazeLayout) -> int | None:
    """The discovered node at the key cell (the layout's truth, for the report)."""
    kinds = layout.true_graph().nodes
    return next((n for n, c in match_nodes(graph, layout).items() if kinds[c]["kind"] is MazeNode.KEY), None)


def _fmt(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f}"
