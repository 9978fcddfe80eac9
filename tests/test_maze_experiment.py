"""The maze experiments (seed A.3 §4.1): grading against the layout's truth, the maze fixture, and
the quick runs of ``maze`` and ``maze-locked`` on physics."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest

import tactile_skills.experiments.maze as maze_experiments
from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.runner import run_experiment
from tactile_skills.learning.discovery import discover
from tactile_skills.learning.graph_world import maze_discovery_config, maze_world
from tactile_skills.learning.task import POSITION_ERROR, TaskDescription
from tactile_skills.sim.maze import Maze, resolve_layout
from tactile_skills.sim.maze_layout import MazeLayout


def seed_layout(name: str) -> MazeLayout:
    return MazeLayout.load(data_path("mazes", f"{name}.txt"))


def test_optimal_steps_count_the_detour_to_the_key() -> None:
    assert maze_experiments.optimal_steps(seed_layout("seed_maze")) == 4
    assert maze_experiments.optimal_steps(seed_layout("seed_maze_locked")) == 6  # S-J-J-K-J-corner-G


def test_grading_matches_a_complete_discovery_and_counts_what_is_missing() -> None:
    layout = seed_layout("seed_maze")
    result = discover(maze_world(layout), config=maze_discovery_config(layout.cell_size), encode=False)
    graded = maze_experiments.grade(result, layout)
    assert graded["nodes_found"] == graded["nodes_true"] == 8 and graded["spurious_nodes"] == 0
    assert graded["edges_found"] == graded["edges_true"] == 7 and graded["spurious_edges"] == 0
    assert graded["start_matched"] and graded["goal_matched"]
    result.graph.nx.remove_node(result.graph.goal)
    result.graph.goal = None
    graded = maze_experiments.grade(result, layout)
    assert graded["nodes_found"] == 7 and graded["edges_found"] == 6 and not graded["goal_matched"]


def test_a_taught_goal_beside_the_corridor_is_refused_in_one_line() -> None:
    layout = seed_layout("seed_maze")
    result = discover(maze_world(layout), config=maze_discovery_config(layout.cell_size), encode=False)
    result.graph.goal = None  # as if the goal test around the taught point had never fired

    def rig(offset: tuple[float, float]) -> maze_experiments.MazeRig:
        taught = TaskDescription({"goal": np.array([*(layout.goal_xy + offset), 0.1])}, goal="goal")
        return maze_experiments.MazeRig(cast(Any, None), cast(Any, None), layout, None, 0.0, taught)

    with pytest.raises(ConfigError) as err:  # across the goal's corridor, beyond the 10 mm goal radius
        maze_experiments.check_goal_taught(rig((0.012, 0.0)), result)
    assert "\n" not in str(err.value) and "--set teach_error" in str(err.value)
    assert re.match(r"the taught goal point is 1\d\.\d mm from the nearest place the stylus reached, beyond the "
                    r"goal radius \(10 mm\)", str(err.value)), err.value
    maze_experiments.check_goal_taught(rig((0.0, -0.2)), result)  # far from every corridor: a result, not bad input
    result.graph.goal = 1
    maze_experiments.check_goal_taught(rig((0.012, 0.0)), result)  # reached: nothing to check


def test_maze_fixture_validation() -> None:
    assert resolve_layout("seed_maze_locked").name == "seed_maze_locked.txt"
    with pytest.raises(ConfigError, match="packaged: locked_long_dead_end, seed_maze, seed_maze_locked"):
        resolve_layout("no_such_maze")
    with pytest.raises(ValueError, match="euler_deg"):
        Maze(name="m", euler_deg=(0.0, 0.0, 30.0))
    with pytest.raises(ValueError, match="corridor_width"):
        Maze(name="m", cell_size=0.03, corridor_width=0.03)
    maze = Maze(name="m", layout="seed_maze", cell_size=0.04, pos=(0.5, 0.1, 0.2))
    layout = maze.maze_layout()
    w, h = layout.size
    assert layout.origin == pytest.approx((0.5 - w / 2, 0.1 - h / 2))
    assert maze.cell_point(layout, layout.start)[2] == pytest.approx(0.2 + maze.plate_thickness)


def test_experiment_options_are_checked() -> None:
    from tactile_skills.experiments.base import ExperimentContext

    ctx = ExperimentContext(out_dir=Path("."), options={"cell": "0.01"})
    with pytest.raises(ConfigError, match="cell must be wider than the corridor"):
        maze_experiments.maze_options(ctx, "seed_maze")
    ctx = ExperimentContext(out_dir=Path("."), options={"cell": "five"})
    with pytest.raises(ConfigError, match="number of metres"):
        maze_experiments.maze_options(ctx, "seed_maze")


@pytest.mark.slow
def test_quick_maze_finds_every_node_and_beats_the_baseline(tmp_path: Path) -> None:
    out = run_experiment("maze", tmp_path / "maze", quick=True, options={"sb3": "off"})
    r = json.loads((out / "results.json").read_text())
    assert r["nodes_found"] == r["nodes_true"] == 8 and r["spurious_nodes"] == 0
    assert r["edges_found"] == r["edges_true"] == 7
    assert r["goal_matched"] and r["start_matched"] and not r["exploration"]["safety_stops"]
    # the goal point was taught by a person, with the default error (graded by the layout's G)
    assert r["task"]["position_error_m"] == POSITION_ERROR
    assert 0.0 < r["task"]["teaching_error_m"] < maze_experiments.GOAL_RADIUS * 0.05
    assert 0.0 < r["exploration_time_s"] < 400.0
    assert r["episodes_to_converge"]["converged_seeds"] == 20 and r["episodes_to_converge"]["mean"] <= 5.0
    assert r["baseline_rollouts"] >= 10 * r["hierarchical_rollouts"]
    assert r["baseline"]["tabular_cell_grid"]["succeeded"] >= 1
    for figure in ("discovered_graph.png", "learning_curve.png", "baseline.png"):
        assert (out / figure).is_file()


@pytest.mark.slow
def test_quick_locked_maze_is_solved_where_the_shortest_path_fails(tmp_path: Path) -> None:
    out = run_experiment("maze-locked", tmp_path / "locked", quick=True)
    r = json.loads((out / "results.json").read_text())
    assert r["nodes_found"] == r["nodes_true"] == 8 and r["spurious_nodes"] == 0
    assert not r["shortest_path"]["reached_goal"]
    q = r["q_learning"]
    assert q["final_greedy_reaches_goal"] >= 18 and q["memoryless_final_greedy_reaches_goal"] == 0
    assert r["episodes_to_converge"]["first_optimal"]["seeds"] == 20
    assert r["episodes_to_converge"]["first_optimal"]["mean"] <= 10.0
    assert q["physical_transitions"] < 60 < q["transitions"]
    # the learner that finds its history: every seed converges, on the visit of the key cell
    found = q["learned_history"]
    assert found["episodes_to_converge"]["converged_seeds"] == 20 and found["final_greedy_reaches_goal"] == 20
    assert all(any("visited in this episode" in f for fs in h.values() for f in fs) for h in found["history_chosen"])
