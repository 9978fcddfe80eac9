"""Quick runs of the mechanism experiments (seed A.3 §4.2–4.4), graded by the mechanisms' ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tactile_skills.experiments.mechanisms  # noqa: F401  (registers the experiments)
from tactile_skills.experiments.runner import run_experiment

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
    # one general policy per seed, learned within the quick run's episodes (DOOR_Q) ...
    conv = data["episodes_to_converge"]
    assert conv["converged_seeds"] >= 18
    # ... whose greedy plans open both doors when executed on the robot, graded by the hinge
    truth = data["learned_policy_opens_door_truth"]["per_seed"]
    assert all(truth[i] for i, e in enumerate(conv["per_seed"]) if e is not None)


@pytest.mark.slow
def test_gearbox_quick(tmp_path: Path) -> None:
    data = results("gearbox", tmp_path)
    assert set(data["states_matched"]) == {"1", "2", "3", "4", "5", "R", "N12", "N34", "N5R"}
    assert all(data["shift_executed_truth"].values())


@pytest.mark.slow
def test_plate_lamp_quick(tmp_path: Path) -> None:
    data = results("plate-lamp", tmp_path)
    assert data["nodes"] == {"cover": {"found": 2, "true": 2}, "bulb": {"found": 4, "true": 4}}
    assert data["disassembly_success"] and data["assembly_success"]
