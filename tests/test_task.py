"""Task knowledge taught by a person (issue 13 item 4): the simulated teaching, the naming of
discovered nodes by taught positions, and the one-line refusals of a teaching too poor to use."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.experiments.door import DOOR_GOAL_DEG, door_rig, teach_door
from tactile_skills.experiments.gearbox import GEAR_MATCH, TARGET_GEAR, gear_states, teach_gears, true_states
from tactile_skills.experiments.maze import teach_maze, teach_option
from tactile_skills.experiments.runner import run_experiment
from tactile_skills.learning.graph import TaskGraph, state_at
from tactile_skills.learning.task import ANGLE_ERROR_DEG, POSITION_ERROR, TaskDescription, check_error, teach
from tactile_skills.sim.gearbox import Gearbox
from tactile_skills.sim.maze import Maze

GEARBOX = Gearbox(name="gearbox", pos=(0.376, 0.0, 0.224))
#: The nodes a quick run of the gearbox discovered (seed 0), relative to the knob's top in
#: neutral (mm, gearbox frame): gears at the slot ends, the neutral junctions in the lane, and
#: places reached with the lever pressed down (z ≈ −14 mm) or on the way there, some in the lane
#: 11–15 mm from a junction (7, 11, 12, 13), near the edge of the radius that names a node.
QUICK_RUN_NODES = {1: (60.0, 0.0, 0.0), 2: (61.7, 48.6, 0.1), 3: (2.0, -2.1, 0.1), 4: (61.7, -48.6, 0.1),
                   5: (-4.0, -51.2, 0.1), 6: (-61.7, -48.6, 0.2), 7: (1.0, -12.4, -14.3), 8: (-61.7, -1.4, 0.2),
                   9: (-1.7, 51.4, 0.2), 10: (-61.7, 51.4, 0.2), 11: (-10.9, 50.7, -14.4), 12: (1.0, 13.2, -4.5),
                   13: (14.8, 50.8, -13.4)}


def gate_graph(gb: Gearbox = GEARBOX) -> TaskGraph:
    """A graph with the quick run's nodes (no edges: naming looks at the nodes only)."""
    graph = TaskGraph()
    top = gb.knob_world(0.0, 0.0)
    for node, local in QUICK_RUN_NODES.items():
        graph.add_node(state_at(top + np.asarray(local) * 1e-3, (1.0, 0.0, 0.0, 0.0)), node)
    graph.start = 1
    return graph


def todays_labels(graph: TaskGraph, gb: Gearbox) -> dict[int, str]:
    """The labelling the gearbox experiment used before the knowledge was taught: every node
    within GEAR_MATCH of a true knob position takes its name (in the plane)."""
    out = {}
    for node in graph.nodes:
        for name, (x, y) in {**gb.gear_positions, **gb.neutral_positions}.items():
            if float(np.linalg.norm(graph.position(node)[:2] - gb.knob_world(x, y)[:2])) <= GEAR_MATCH:
                out[node] = name
    return out


def test_teaching_adds_the_persons_error_drawn_from_the_seed() -> None:
    truth = {f"p{i}": (0.1 * i, -0.2, 0.3) for i in range(400)}
    exact = teach(truth, {"open": 20.0}, position_error=0.0, angle_error=0.0, seed=3)
    assert all(np.array_equal(exact.point(k), np.asarray(v)) for k, v in truth.items())
    assert exact.angle("open") == 20.0
    taught = teach(truth, {"open": 20.0}, seed=3)  # the defaults: a person's error
    errors = np.array([taught.point(k) - np.asarray(v) for k, v in truth.items()])
    assert np.std(errors) == pytest.approx(POSITION_ERROR, rel=0.1)
    assert np.abs(np.mean(errors, axis=0)).max() < 4 * POSITION_ERROR / math.sqrt(len(truth))
    assert taught.angle("open") != 20.0 and abs(taught.angle("open") - 20.0) < 4 * ANGLE_ERROR_DEG
    again = teach(truth, {"open": 20.0}, seed=3)
    assert np.array_equal(again.point("p7"), taught.point("p7"))  # reproducible from the seed
    assert not np.array_equal(teach(truth, seed=4).point("p7"), taught.point("p7"))
    with pytest.raises(ConfigError, match="goal 'nope' is not among the taught positions"):
        teach(truth, goal="nope")
    with pytest.raises(ConfigError, match="no taught angle 'closed'"):
        exact.angle("closed")


def test_zero_error_names_the_gears_as_the_truth_did() -> None:
    task = teach_gears(GEARBOX, 0.0)
    assert task.goal == TARGET_GEAR
    assert np.array_equal(task.goal_point(), GEARBOX.knob_world(*GEARBOX.gear_positions["5"]))
    graph = gate_graph()
    labels = gear_states(graph, task)
    assert labels == todays_labels(graph, GEARBOX)
    assert sorted(set(labels.values())) == ["1", "2", "3", "4", "5", "N12", "N34", "N5R", "R"]
    assert [n for n, name in labels.items() if name == "N5R"] == [9, 11]  # the lever up and pressed down
    assert 7 not in labels and 12 not in labels  # 12.4 and 13.3 mm from N34: beyond the radius
    node_of = task.named_nodes(graph, labels, axes=(0, 1))
    assert node_of["N5R"] == 9  # of the two, the one nearer the taught junction
    assert {g: node_of[g] for g in ("1", "2", "3", "4", "5", "R")} == {"1": 4, "2": 6, "3": 1, "4": 8, "5": 2,
                                                                        "R": 10}


def test_the_default_teaching_error_names_the_gears_right_on_every_seed() -> None:
    for seed in range(200):
        task = teach_gears(GEARBOX, POSITION_ERROR, seed)
        graph = gate_graph()
        labels = gear_states(graph, task)
        truth = true_states(graph, GEARBOX)
        assert all(truth[n] == name for n, name in labels.items()), seed
        assert set(labels.values()) == set(truth.values()), seed
        node_of = task.named_nodes(graph, labels, axes=(0, 1))
        assert {g: node_of[g] for g in ("3", "4", "5")} == {"3": 1, "4": 8, "5": 2}, seed


def test_a_taught_position_that_names_no_node_or_two_names_is_refused_in_one_line() -> None:
    exact = teach_gears(GEARBOX, 0.0)
    graph = gate_graph()
    off = dict(exact.points)
    off["2"] = off["2"] + np.array([0.0, 0.02, 0.0])  # 20 mm off, towards the lane
    with pytest.raises(ConfigError) as err:
        gear_states(graph, TaskDescription(off, goal="5"))
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("taught gear '2' is 18.") and "--set teach_error" in str(err.value)
    both = dict(exact.points)
    both["N34"] = exact.point("3") + np.array([-0.006, 0.0, 0.0])  # N34 taught beside third gear
    with pytest.raises(ConfigError, match=r"^node 1 is within 12 mm of taught gears '3' and 'N34'"):
        gear_states(graph, TaskDescription(both, goal="5"))
    # a label the truth would call wrong is never given silently: the wrong name would also
    # have to leave its own state unnamed, which is refused
    swapped = {**exact.points, "1": exact.point("2"), "2": exact.point("1") + np.array([0.0, 0.03, 0.0])}
    with pytest.raises(ConfigError, match="taught gear '2'"):
        gear_states(graph, TaskDescription(swapped, goal="5"))


def test_a_teaching_error_too_large_for_the_task_is_refused_before_the_run(tmp_path: Path) -> None:
    check_error(0.004, GEAR_MATCH, "the radius")  # 3σ = 12 mm: fits
    with pytest.raises(ConfigError, match=r"^--set teach_error=4.1: 3σ = 12.3 mm is more than the radius \(12 mm\); "
                                          r"give at most 4 mm$"):
        check_error(0.0041, GEAR_MATCH, "the radius")
    with pytest.raises(ConfigError, match="cannot be negative"):
        check_error(-0.001, GEAR_MATCH, "the radius")
    for name, value in (("gearbox", "5"), ("door", "0.6")):
        with pytest.raises(ConfigError) as err:
            run_experiment(name, tmp_path / name, quick=True, options={"teach_error": value})
        assert str(err.value).startswith(f"--set teach_error={value}: 3σ") and "\n" not in str(err.value)
        assert not (tmp_path / name).exists()
    ctx = ExperimentContext(out_dir=tmp_path, options={"teach_error": "3.4"})
    with pytest.raises(ConfigError, match=r"more than the goal radius of 0.2 cells \(10 mm\)"):
        teach_option(ctx, 0.05)
    assert teach_option(ExperimentContext(out_dir=tmp_path), 0.05) == POSITION_ERROR


def test_the_door_and_the_maze_are_taught_their_goals() -> None:
    assert teach_door(0.0).angle("open") == DOOR_GOAL_DEG
    assert abs(teach_door(ANGLE_ERROR_DEG, 0).angle("open") - DOOR_GOAL_DEG) < 4 * ANGLE_ERROR_DEG
    seed = next(s for s in range(100) if teach_door(10.0, s).angle("open") > 23.0)
    with pytest.raises(ConfigError, match=r"beyond the door's stop at 24°: the door could never count as open"):
        door_rig(teach_error=10.0, seed=seed)  # refused before the scene is built
    maze = Maze(name="maze", layout="seed_maze", pos=(0.48, 0.0, 0.09))
    layout = maze.maze_layout()
    exact = teach_maze(maze, layout, 0.0)
    assert np.array_equal(exact.goal_point()[:2], layout.goal_xy)
    taught = teach_maze(maze, layout, POSITION_ERROR, 0)
    assert 0.0 < float(np.linalg.norm(taught.goal_point()[:2] - layout.goal_xy)) < 4 * POSITION_ERROR
