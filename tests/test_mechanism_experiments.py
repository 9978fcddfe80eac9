"""Quick runs of the mechanism experiments (seed A.3 §4.2–4.4), graded by the mechanisms' ground truth,
with the task knowledge a person taught them (default teaching errors)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tactile_skills.experiments.gearbox import TARGET_GEAR, gear_rig, gear_states, teach_gears
from tactile_skills.experiments.runner import run_experiment
from tactile_skills.learning.graph import TaskGraph
from tactile_skills.learning.task import ANGLE_ERROR_DEG, POSITION_ERROR
from test_task import todays_labels

KEYS = {"nodes_found", "nodes_true", "exploration_time_s", "episodes_to_converge"}


def results(name: str, tmp_path: Path) -> dict:
    out = run_experiment(name, tmp_path / name, quick=True)
    data = json.loads((out / "results.json").read_text())
    assert data.keys() >= KEYS
    assert data["episodes_to_converge"].keys() >= {"mean", "std"}
    assert list(out.glob("*.png"))
    return data


@pytest.mark.slow
def test_door_quick(tmp_path: Path) -> None:
    data = results("door", tmp_path)
    assert data["nodes_found"] == data["nodes_true"] == 4
    assert data["shortest_path_opens"] == {"unlocked": True, "locked": False}
    assert data["learning_seeds"] == list(range(1000, 1020))
    for name, learner in data["learners"].items():
        # a seed whose final decided plans were general on the memoised physics opens both doors when
        # its plans are executed afresh, graded by the hinge
        greedy, truth = learner["final_greedy_steps"], learner["learned_policy_opens_door_truth"]["per_seed"]
        general = [u == data["unlocked_optimal_steps"] and lk is not None
                   for u, lk in zip(greedy["unlocked"], greedy["locked"], strict=True)]
        assert all(t for t, g in zip(truth, general, strict=True) if g), name
        assert learner["episodes_to_first_general"]["converged_seeds"] >= 15, name
    # the learned history tells the pull at B apart by the visit of D (the hook turned up)
    chosen = data["learners"]["learned_history"]["history_chosen"]
    assert sum(any("visited" in f for fs in h.values() for f in fs) for h in chosen) >= 15
    # the robot's open door is the angle a person taught, with a person's error
    task = data["task"]
    assert task["angle_error_deg"] == ANGLE_ERROR_DEG and 0.0 < abs(task["teaching_error_deg"]) < 3 * ANGLE_ERROR_DEG


@pytest.mark.slow
def test_gearbox_quick(tmp_path: Path) -> None:
    data = results("gearbox", tmp_path)
    assert set(data["states_matched"]) == {"1", "2", "3", "4", "5", "R", "N12", "N34", "N5R"}
    assert all(data["shift_executed_truth"].values())
    # the names were taught by a person (default error), and the truth agrees with every one
    assert data["task"]["position_error_m"] == POSITION_ERROR
    assert 0.0 < max(data["task"]["teaching_error_m"].values()) < 4 * POSITION_ERROR
    labels = data["labels_truth"]
    assert labels["labelled"] >= 9 and labels["correct"] == labels["labelled"] and not labels["wrong"]
    # on the graph the run discovered, a teaching without error gives the truth's labels, and the
    # same target node
    graph = TaskGraph.from_dict(json.loads((tmp_path / "gearbox" / "gearbox_graph.json").read_text()))
    gearbox = gear_rig().gearbox  # placed as in the run
    exact = teach_gears(gearbox)
    named = gear_states(graph, exact)
    assert named == todays_labels(graph, gearbox)
    assert exact.named_nodes(graph, named, axes=(0, 1))[TARGET_GEAR] == graph.goal


@pytest.mark.slow
def test_plate_lamp_quick(tmp_path: Path) -> None:
    data = results("plate-lamp", tmp_path)
    assert data["nodes"] == {"cover": {"found": 2, "true": 2}, "bulb": {"found": 4, "true": 4}}
    assert data["disassembly_success"] and data["assembly_success"]
