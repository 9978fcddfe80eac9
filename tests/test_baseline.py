"""The RL baseline without constraints: grid moves on physics, tabular Q-learning, the Gymnasium
environment and the optional stable-baselines3 agent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactile_skills.experiments.maze import PRESS, SAFETY, build_rig, maze_goal
from tactile_skills.learning import baseline
from tactile_skills.learning.baseline import (
    SB3_MISSING,
    GridMoves,
    ReachConfig,
    ReachTask,
    deep_baseline,
    gym_environment,
    tabular_baseline,
)

CORRIDOR = """
######
#S..G#
######
"""
CELL = 0.05


@pytest.fixture(scope="module")
def layout(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mazes") / "corridor.txt"
    path.write_text(CORRIDOR)
    return path


def reach_task(layout: Path, **config: float) -> ReachTask:
    rig = build_rig(str(layout), CELL)
    return ReachTask(rig.robot, maze_goal(rig), np.array([0.0, 0.0, -PRESS, 0.0, 0.0, 0.0]),
                     ReachConfig(step=CELL / 2, **config), SAFETY)


@pytest.fixture(scope="module")
def grid(layout: Path) -> GridMoves:
    return GridMoves(reach_task(layout))


def test_grid_moves_reach_neighbours_and_walls_keep_the_state(grid: GridMoves) -> None:
    start = grid.reset()
    east, north = grid.actions(start)[0], grid.actions(start)[1]
    out = grid.step(north)  # into the wall above the start
    assert out.node == start and out.duration_s > 0.0
    out = grid.step(east)
    assert out.node == east[1] and out.length_m == pytest.approx(CELL / 2, abs=0.003)
    p, _ = grid.task.pose()
    np.testing.assert_allclose(p[:2], grid.point(east[1]), atol=0.002)
    physical = grid.physical_steps
    grid.reset()
    assert grid.step(north).node == start and grid.step(east).node == east[1]
    assert grid.physical_steps == physical  # the same moves from the same states come from the memo
    assert grid.steps == 4


def test_tabular_q_learning_reaches_the_goal_of_a_straight_corridor(grid: GridMoves) -> None:
    result = tabular_baseline(grid, seed=0, budget=200, max_moves=6)
    assert result.succeeded and 1 <= result.rollouts < 200
    assert result.robot_time_s > 0.0 and result.test_rollouts == result.rollouts
    assert grid.is_goal(grid.node((6, 0)))
    assert not grid.is_goal(grid.node((5, 0)))


def test_deep_baseline_reports_the_missing_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(baseline, "sb3_available", lambda: False)

    def no_task() -> ReachTask:
        raise AssertionError("nothing may run without the extra")

    assert deep_baseline(no_task, 0, 10, 10, 1.0) == SB3_MISSING


def test_gymnasium_environment_steps_reward_and_checker(layout: Path) -> None:
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    task = reach_task(layout, max_actions=40)
    env = gym_environment(task)
    check_env(env, skip_render_check=True)
    episodes = env.episodes
    obs, _ = env.reset()
    assert obs.shape == (4,) and np.allclose(obs[:2], 0.0, atol=0.01)
    total, steps, terminated, truncated = 0.0, 0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        total += reward
        steps += 1
        assert info["robot_time_s"] == pytest.approx(task.config.action_period, abs=2e-3)
    assert terminated and total == 1.0 and steps < 40  # 15 cm at 0.1 m/s
    env.reset()
    for _ in range(40):
        _, reward, terminated, truncated, _ = env.step(np.array([-1.0, 0.0]))  # into the wall behind S
        assert reward == 0.0 and not terminated
    assert truncated and env.episodes == episodes + 2


@pytest.mark.slow
def test_stable_baselines3_agent_runs_within_its_budget(layout: Path) -> None:
    pytest.importorskip("stable_baselines3")
    result = deep_baseline(lambda: reach_task(layout, max_actions=64), seed=0, budget_steps=256, test_every=128,
                           max_length=0.2, hyperparameters={"n_steps": 64, "batch_size": 32})
    assert not isinstance(result, str)
    assert result.steps >= 256 or result.succeeded
    assert result.rollouts >= 1 and result.test_rollouts >= 1 and result.robot_time_s > 0.0
