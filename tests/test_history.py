"""The history a task needs, found by the learner (learning/history.py, beyond seed A.3 §3.3.1)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from tactile_skills.learning.discovery import discover
from tactile_skills.learning.graph_world import WorldEnvironment, maze_discovery_config, maze_world
from tactile_skills.learning.history import HistoryModel, describe
from tactile_skills.learning.qlearning import Outcome, QLearner, QLearningConfig, episodes_to_converge
from tactile_skills.sim.maze_layout import MazeLayout, MazeNode

MAZES = resources.files("tactile_skills") / "data" / "mazes"
GATE = (2, 3, 0)
DOOR_EDGES = {1: [(1, 2, 0), (1, 3, 0)], 2: [(2, 1, 0), (2, 4, 0)], 3: [(3, 1, 0)], 4: []}


def walk(model: HistoryModel, nodes: list[int], actions: list[tuple[int, int, int]]) -> None:
    """One episode: from ``nodes[0]`` by ``actions`` to ``nodes[1:]``."""
    model.start(nodes[0])
    for node, action in zip(nodes[1:], actions, strict=True):
        model.move(node, action)


def test_a_larger_kappa_is_chosen_where_it_suffices() -> None:
    model = HistoryModel(kappa=1)
    for _ in range(4):
        # 1 → 2, gate blocked (stays at 2); and 1 → 4 (key) → 1 → 2, gate open to 3
        walk(model, [1, 2, 2], [(1, 2, 0), GATE])
        walk(model, [1, 4, 1, 2, 3], [(1, 4, 0), (4, 1, 0), (1, 2, 0), GATE])
    assert model.refine() == [((2, 1), ("back", 2))]
    assert describe(("back", 2)) == "the node 2 transitions back (κ = 2)"


def test_a_key_beyond_any_window_is_told_apart_by_its_visit() -> None:
    model = HistoryModel(kappa=1)
    loop = [(1, 6, 0), (6, 7, 0), (7, 6, 0), (6, 1, 0), (1, 2, 0)]
    for _ in range(6):
        # the same last five moves; the key 4 was visited before them, or not
        walk(model, [1, 6, 7, 6, 1, 2, 2], [*loop, GATE])
        walk(model, [1, 4, 1, 6, 7, 6, 1, 2, 3], [(1, 4, 0), (4, 1, 0), *loop, GATE])
    added = model.refine()
    assert added[0] == ((2, 1), ("visited", 4))
    assert model.chosen()["2,1"] == ["node 4 visited in this episode"]
    # found again before the gate, where the next state's value depends on it (the shortest there)
    assert {w for w, _ in added} == {(2, 1), (1, 6), (6, 7), (7, 6), (6, 1)}
    # the states at the gate now differ, and the gate's transitions are deterministic in them
    assert not any(model.stochastic(((2, 1), ((("visited", 4), v),)), GATE) for v in (True, False))


def test_a_transition_no_history_explains_is_stochastic_not_split() -> None:
    model = HistoryModel(kappa=1)
    rng = np.random.default_rng(0)
    for _ in range(40):
        walk(model, [1, 2, 3 if rng.random() < 0.5 else 2], [(1, 2, 0), GATE])
    assert model.refine() == []
    assert model.stochastic(((2, 1), ()), GATE)


def test_learned_states_inherit_the_values_of_the_state_they_split() -> None:
    learner = QLearner(QLearningConfig(kappa=1, history="learned"), seed=0)
    learner.q[((2, 1), ())] = {GATE: 3.0}
    assert learner.value(((2, 1), ((("visited", 4), True),)), GATE) == 3.0
    assert learner.window(((2, 1), ((("visited", 4), True),))) == (2, 1)


class Door:
    """The seed's door (sim/door.py) as the robot executes it: A 1, B 2, D 3, C 4; the pull at B
    is blocked (back at B) until D was visited, on a door locked at the start."""

    def __init__(self) -> None:
        self.initial_locked = True

    def reset(self) -> int:
        self.locked = self.initial_locked
        return 1

    def actions(self, node: int) -> list[tuple[int, int, int]]:
        return DOOR_EDGES[node]

    def step(self, action: tuple[int, int, int]) -> Outcome:
        self.locked = self.locked and action[1] != 3
        return Outcome(2 if action == (2, 4, 0) and self.locked else action[1], 0.1, 1.0)

    def is_goal(self, node: int) -> bool:
        return node == 4


def test_the_door_learner_finds_that_the_pull_depends_on_the_hook() -> None:
    door = Door()
    learner = QLearner(QLearningConfig(kappa=1, trace_decay=0.9, history="learned"), seed=0)
    rng = np.random.default_rng(1)
    for _ in range(60):
        door.initial_locked = bool(rng.random() < 0.5)
        learner.episode(door)
    assert learner.history is not None
    assert ("visited", 3) in learner.history.features[(2, 1)]
    # the first pull of an episode: whether the door was locked, nothing before it shows
    assert any(t.startswith("2 → 4 from (2, 1)") for t in learner.history.random_transitions())


@pytest.mark.slow
def test_a_key_at_the_end_of_a_long_dead_end_needs_the_learned_history() -> None:
    layout = MazeLayout.load(Path(str(MAZES / "locked_long_dead_end.txt")))
    world = maze_world(layout)
    graph = discover(world, config=maze_discovery_config(layout.cell_size, 1), encode=False).graph
    env = WorldEnvironment(world, graph)
    optimal = env.optimal_steps()
    key = next(n for n in graph.nodes if np.linalg.norm(
        graph.position(n)[:2] - layout.true_graph().nodes[layout.key]["xy"]) < layout.cell_size / 2)
    assert layout.true_graph().nodes[layout.key]["kind"] is MazeNode.KEY
    config = QLearningConfig(kappa=1, trace_decay=0.9, reward_over_steps=False)
    for seed in range(5):
        fixed = QLearner(config, seed=seed).learn(env, 40)
        assert episodes_to_converge(fixed, optimal) is None
        learner = QLearner(config.model_copy(update={"history": "learned"}), seed=seed)
        records = learner.learn(env, 40)
        assert episodes_to_converge(records, optimal) is not None
        assert learner.history is not None
        assert any(("visited", key) in f for f in learner.history.features.values())
