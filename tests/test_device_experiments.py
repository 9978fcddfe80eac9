"""Quick runs of the levering, lid and rocking experiments write the documented results and report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tactile_skills.experiments import load_all
from tactile_skills.experiments.runner import run_experiment


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lid", "rocking"])
def test_device_experiment_counts_and_grades_its_trials(name: str, tmp_path: Path) -> None:
    load_all()
    out = run_experiment(name, tmp_path / name, quick=True)
    data = json.loads((out / "results.json").read_text())
    assert data["runs"] == len(data["trials"]) == 2  # one packaged and one randomised exemplar
    assert data["randomised"]["runs"] == 1
    assert data["success_rate"] == pytest.approx(sum(t["success"] for t in data["trials"]) / 2)
    assert all(not t["false_success"] for t in data["trials"])
    table = [line for line in (out / "report.md").read_text().splitlines() if line.startswith("| ")]
    assert len(table) == 3 and all(len(line) < 300 for line in table)  # header and two rows


@pytest.mark.slow
def test_levering_results_have_the_documented_shape(tmp_path: Path) -> None:
    load_all()
    out = run_experiment("levering", tmp_path / "levering", quick=True, options={"types": "hca_a,hca_b"})
    types = json.loads((out / "results.json").read_text())["types"]
    assert set(types) == {"hca_a", "hca_b"}
    for stats in types.values():
        assert stats.keys() >= {"success_rate", "false_success_rate", "initial_duration_s", "adapted_duration_s"}
        assert stats["initial_duration_s"].keys() == stats["adapted_duration_s"].keys() == {"mean", "std"}
        assert stats["false_success_rate"] == 0.0
    # Adapted runs beat the learning run on hca_a; on hca_b (0.5 mm of blade clearance each side)
    # a fresh 1 mm vision error can make them search (the levering experiment reports the rates).
    assert types["hca_a"]["adapted_duration_s"]["mean"] < types["hca_a"]["initial_duration_s"]["mean"]
