"""Q-learning on task graphs (seed A.3 §3.4, eq. (12)–(13)) and the shortest-path baseline."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from tactile_skills.learning.discovery import DiscoveryConfig, discover
from tactile_skills.learning.graph import Action, Edge, TaskGraph, Trajectory, state_at
from tactile_skills.learning.graph_world import (
    GraphWorld,
    Lock,
    WorldEnvironment,
    maze_discovery_config,
    maze_world,
)
from tactile_skills.learning.qlearning import (
    EpisodeRecord,
    GraphEnvironment,
    Outcome,
    QLearner,
    QLearningConfig,
    episodes_to_converge,
    execute_plan,
    shortest_path_plan,
)
from tactile_skills.sim.maze_layout import MazeLayout

MAZES = resources.files("tactile_skills") / "data" / "mazes"
SEEDS = range(20)


def maze(name: str, kappa: int = 0) -> WorldEnvironment:
    layout = MazeLayout.load(Path(str(MAZES / name)))
    world = maze_world(layout)
    graph = discover(world, config=maze_discovery_config(layout.cell_size, kappa), encode=False).graph
    return WorldEnvironment(world, graph)


def locked_door() -> WorldEnvironment:
    """Grasp A — push down to B — pull open C, locked until the hook D next to B is pushed."""
    a, b, c, d = (0.0, 0.0), (0.0, 0.1), (0.1, 0.1), (-0.1, 0.1)
    world = GraphWorld([[a, b], [b, c], [b, d]], a, c, [Lock(1, d)])
    return WorldEnvironment(world, discover(world, config=DiscoveryConfig(kappa=1), encode=False).graph)


@pytest.fixture(scope="module")
def seed_maze() -> WorldEnvironment:
    return maze("seed_maze.txt")


def learn(env, optimal: int, episodes: int = 30, **config) -> tuple[list[int | None], list[int | None]]:
    """Episodes to converge and to the first optimal greedy policy, for each of 20 seeds."""
    converged, first = [], []
    for seed in SEEDS:
        records = QLearner(QLearningConfig(**config), seed=seed).learn(env, episodes)
        converged.append(episodes_to_converge(records, optimal))
        first.append(next((r.episode for r in records if r.greedy_steps == optimal), None))
    return converged, first


def diamond() -> TaskGraph:
    """1 → 2 → 4 (two steps) or 1 → 3 → 5 → 4 (three), every edge both ways."""
    g = TaskGraph()
    xy = {1: (0, 0), 2: (1, 1), 3: (1, -1), 4: (2, 0), 5: (2, -1)}
    for n in xy:
        g.add_node(state_at([*xy[n], 0.0], [1, 0, 0, 0]))
    t = np.array([0.0, 1.0, 2.0])
    for u, v in [(1, 2), (2, 4), (1, 3), (3, 5), (5, 4)]:
        for a, b in ((u, v), (v, u)):
            p = np.array([[*xy[a], 0.0], [(xy[a][0] + xy[b][0]) / 2, (xy[a][1] + xy[b][1]) / 2, 0.0],
                          [*xy[b], 0.0]])
            g.add_edge(a, b, Edge(Action((1, 0, 0, 0, 0, 0), (0, 0, 7, 0, 0, 0)),
                                  Trajectory(t, p, np.tile([1.0, 0, 0, 0], (3, 1)))))
    g.start, g.goal = 1, 4
    return g


def test_learns_the_shortest_route_of_a_known_graph() -> None:
    env = GraphEnvironment(diamond())
    learner = QLearner(seed=3)
    records = learner.learn(env, 40)
    assert learner.greedy_rollout(env) == [1, 2, 4]
    assert episodes_to_converge(records, 2) is not None
    assert all(r.reached_goal for r in records)


def test_an_untrained_tie_is_no_greedy_plan() -> None:
    env = GraphEnvironment(diamond())
    learner = QLearner(QLearningConfig(reward_over_steps=False), seed=0)
    assert learner.greedy_plan(env) is None  # every Q is 0: the first-listed edge is no decision
    for _ in range(40):
        learner.episode(env)
    greedy = learner.greedy_plan(env)
    assert greedy is not None
    edges, nodes = greedy
    assert nodes == [1, 2, 4] and len(edges) == 2


def test_seed_maze_converges_within_five_episodes(seed_maze: WorldEnvironment) -> None:
    """Measured over 20 seeds (40 episodes: see the report): with the reward held at R the greedy
    policy stays optimal after 2.8 ± 0.4 episodes (1.0 ± 0 with Q(λ)); the seed's ``R/k``
    reaches the optimum first after 6.2 ± 7.9 episodes but rarely stays there."""
    env = GraphEnvironment(seed_maze.graph)
    optimal = seed_maze.optimal_steps()
    assert optimal == 4
    converged, _ = learn(env, optimal, reward_over_steps=False)
    assert None not in converged and np.mean(converged) <= 5.0
    traced, _ = learn(env, optimal, reward_over_steps=False, trace_decay=0.9)
    assert None not in traced and np.mean(traced) <= np.mean(converged)
    seed_converged, seed_first = learn(env, optimal, episodes=40)
    assert None not in seed_first and np.mean(seed_first) <= 10.0
    assert sum(c is not None for c in seed_converged) < len(SEEDS) // 2


@pytest.mark.parametrize("make", [lambda: maze("seed_maze_locked.txt", kappa=1), locked_door],
                         ids=["locked maze", "locked door"])
def test_shortest_path_fails_where_q_learning_with_history_succeeds(make) -> None:
    env = make()
    plan = shortest_path_plan(env.graph)
    result = execute_plan(env, plan)
    assert not result.reached_goal
    assert result.nodes[-1] == result.nodes[-2]  # the locked motion left the robot where it was
    optimal = env.optimal_steps()
    assert optimal is not None and optimal > len(plan)
    successes, optimal_found = 0, 0
    for seed in SEEDS:
        learner = QLearner(QLearningConfig(kappa=1, trace_decay=0.9, reward_over_steps=False), seed=seed)
        records = learner.learn(env, 40)
        successes += records[-1].greedy_steps is not None
        optimal_found += any(r.greedy_steps == optimal for r in records)
    assert successes >= 18 and optimal_found == len(SEEDS)
    memoryless = QLearner(QLearningConfig(kappa=0, max_steps=60), seed=0).learn(env, 10)
    assert all(r.greedy_steps is None for r in memoryless)


def test_state_graph_of_the_locked_door_has_history_states() -> None:
    env = locked_door()
    learner = QLearner(QLearningConfig(kappa=1, trace_decay=0.9), seed=1)
    learner.learn(env, 10)
    states = learner.state_graph(env.graph)
    assert states.start is not None and len(states) > len(env.graph)
    assert {states.state(n).kappa for n in states.nodes} == {0, 1}
    stayed = [n for n in states.nodes
              if states.state(n).kappa == 1 and np.allclose(*states.state(n).p)]
    assert stayed, "the blocked pull (B from B, seed A.3 Fig. 8c state 3) was visited"


def test_episodes_to_converge_is_the_start_of_the_final_optimal_run() -> None:
    def records(greedy: list[int | None]) -> list[EpisodeRecord]:
        return [EpisodeRecord(i + 1, 5, 1.0, 1.0, True, g) for i, g in enumerate(greedy)]

    assert episodes_to_converge(records([4, None, 4, 4, 4]), 4) == 3
    assert episodes_to_converge(records([4, 4, 4]), 4) == 1
    assert episodes_to_converge(records([4, 4, 6]), 4) is None


def test_seeded_learning_is_reproducible(seed_maze: WorldEnvironment) -> None:
    env = GraphEnvironment(seed_maze.graph)
    a = QLearner(seed=7).learn(env, 5)
    b = QLearner(seed=7).learn(env, 5)
    assert a == b


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="epsilon"):
        QLearningConfig(epsilon=1.5)
    with pytest.raises(ValueError, match="start and a goal"):
        GraphEnvironment(TaskGraph())


class Chain:
    """start 0 → 1 → 2 (goal), with a dead-end detour 1 → 3 → 1: a minimal graph environment."""

    start = 0

    def reset(self) -> int:
        return 0

    def actions(self, node: int) -> list[tuple[int, int, int]]:
        return {0: [(0, 1, 0)], 1: [(1, 2, 0), (1, 3, 0)], 3: [(3, 1, 0)]}.get(node, [])

    def step(self, action: tuple[int, int, int]) -> Outcome:
        return Outcome(action[1], 0.1, 1.0)

    def is_goal(self, node: int) -> bool:
        return node == 2


@pytest.mark.parametrize("traces", ["watkins", "naive"])
def test_naive_traces_credit_the_steps_before_an_exploratory_action(traces: str) -> None:
    """The detour is valued above the goal edge, so taking the goal edge (ε = 1, a random
    choice) is exploratory: Watkins's traces are cut there and the first transition learns only
    its one-step target; naive Q(λ) also passes it the goal's reward, discounted by γλ."""
    def learner(seed: int) -> QLearner:
        out = QLearner(QLearningConfig(epsilon=1.0, trace_decay=0.9, traces=traces), seed=seed)
        out.q[(1,)] = {(1, 3, 0): 1.0}
        return out

    seed = next(s for s in range(100) if learner(s).episode(Chain())[0] == 2)
    q = learner(seed)
    steps, _, _, reached = q.episode(Chain())
    assert reached and steps == 2
    one_step = 0.9 * 0.92 * 1.0  # α γ max Q(1, ·)
    goal_share = 0.9 * (20.0 / 2) * 0.92 * 0.9  # α r γλ
    expected = one_step + (goal_share if traces == "naive" else 0.0)
    assert q.value((0,), (0, 1, 0)) == pytest.approx(expected)
