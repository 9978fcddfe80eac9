"""The robustness grid: cells, grading table, options, and the quick run on physics."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.experiments.robustness import Cell, _grid, _table
from tactile_skills.experiments.runner import run_experiment


def test_the_table_counts_success_and_false_success_per_skill_profile_and_vision() -> None:
    cells = [Cell("lid", "ideal", 1.0, "a", None, 0), Cell("lid", "ideal", 1.0, "b", None, 1),
             Cell("lid", "franka", 1.0, "a", None, 0), Cell("press", "ideal", None, "p", None, 2)]
    graded = [{"success": True, "false_success": False}, {"success": False, "false_success": True},
              {"success": False, "false_success": False}, {"success": True, "false_success": False}]
    table = _table(cells, graded)
    assert table["lid"]["ideal"]["1"] == {"runs": 2, "success_rate": 0.5, "false_success_rate": 0.5}
    assert table["lid"]["franka"]["1"] == {"runs": 1, "success_rate": 0.0, "false_success_rate": 0.0}
    assert table["press"]["ideal"]["any"]["success_rate"] == 1.0


def test_every_cell_of_a_skill_runs_the_same_devices_and_seeds(tmp_path: Path) -> None:
    ctx = ExperimentContext(out_dir=tmp_path, quick=True, seed=3,
                            options={"skills": "rocking", "vision": "0.5,2", "sensing": "ideal,harsh", "count": "1"})
    cells = _grid(ctx)
    assert len(cells) == 2 * 2 * 2  # profiles × vision × (packaged + 1 randomised)
    by_condition: dict[tuple[str, float | None], list[tuple[str, int, tuple[float, ...]]]] = {}
    for c in cells:
        assert c.fixture is not None
        by_condition.setdefault((c.profile, c.vision_mm), []).append((c.label, c.seed, c.fixture.pos))
    first, *rest = by_condition.values()
    assert all(other == first for other in rest)


@pytest.mark.parametrize(("key", "value", "needle"), [
    ("sensing", "frank", "choose among ideal, franka, harsh"),
    ("skills", "unscrewing", "choose among levering, lid, rocking, press"),
    ("vision", "a,b", "give millimetres"),
    ("vision", "50", "--set vision=50"),
])
def test_bad_grid_options_are_one_line_errors(tmp_path: Path, key: str, value: str, needle: str) -> None:
    ctx = ExperimentContext(out_dir=tmp_path, quick=True, options={key: value})
    with pytest.raises(ConfigError, match=needle):
        _grid(ctx)


@pytest.mark.slow
def test_the_quick_grid_runs_on_physics_and_grades_on_truth(tmp_path: Path) -> None:
    out = run_experiment("robustness", tmp_path / "rob", quick=True, seed=0)
    grid = json.loads((out / "results.json").read_text())["grid"]
    assert set(grid) == {"levering", "lid", "rocking", "press"}
    for skill, by_profile in grid.items():
        assert set(by_profile) == {"ideal", "franka"}
        for by_vision in by_profile.values():
            assert set(by_vision) == ({"any"} if skill == "press" else {"1", "3"})
            for cell in by_vision.values():
                assert cell["runs"] >= 1
                assert cell["success_rate"] + cell["false_success_rate"] <= 1.0
    # With exact sensing the tared press estimate is within 10 % of the true force, and the
    # levering skill frees the packaged hca_a at 1 mm vision (what the suite established before).
    assert grid["press"]["ideal"]["any"]["success_rate"] == 1.0
    assert grid["levering"]["ideal"]["1"]["success_rate"] == 1.0
    assert (out / "robustness.png").stat().st_size > 10_000
