"""The highest level of seed A.3 (§3.4): ε-greedy tabular Q-learning on the task graph.

States are the ``κ``-histories of graph nodes ``s_k = (n_k, n_{k-1}, …, n_{k-κ})`` — the node
form of seed A.3 eq. (10) — and actions are the node's edges ``A(s_k)`` (eq. (11)). An episode
starts at the start node and ends at the goal or after ``max_steps`` transitions. Action
selection is ε-greedy (seed A.3 eq. (12)): a random action with probability ``ε``, else the
greedy one (ties broken at random). The update is Q-learning (eq. (13))::

    Q(s_k, a_k) ← Q(s_k, a_k) + α (r_k + γ max_a Q(s_{k+1}, a) − Q(s_k, a_k))

with the seed's parameters ``α = 0.9``, ``γ = 0.92``, ``ε = 0.8`` (seed A.3 §4) and the reward
``r = 20/k`` on reaching the goal after ``k`` transitions, no intermediate rewards and no
bootstrap from the goal. ``reward_over_steps=False`` holds the reward at ``20`` instead (not in
the seed; the discount alone then prefers short paths, and the greedy policy stays put once
optimal — see :class:`QLearningConfig`). Optionally Watkins's Q(λ) eligibility traces (seed A.3 §4.2 uses
traces for the door): replacing traces ``e(s_k, a_k) = 1``, every pair updated with ``α δ e``,
traces decayed by ``γ λ`` after a greedy next action and cleared after an exploratory one.

With ``history="learned"`` (beyond the seed) the states are the ``κ``-windows extended by the
history the learner found to tell apart transitions that led to different nodes
(:mod:`~tactile_skills.learning.history`); a state split that way starts from the values of the
state it was split from.

The environment is a protocol (:class:`Environment`): executing an edge on the robot, in the
synthetic :class:`~tactile_skills.learning.graph_world.GraphWorld`, or in the graph itself
(:class:`GraphEnvironment`, the seed's "the algorithm at the highest level … can continue
learning without the robot", valid when transitions do not depend on the history).

Learning curve and convergence: after every learning episode the greedy policy (ties to the
first action) is rolled out once without learning; :attr:`EpisodeRecord.greedy_steps` is its
number of transitions (None if it misses the goal within ``max_steps``).
:func:`episodes_to_converge` is the first episode ``e`` (1-based) after which the greedy
rollout has the optimal number of steps for every remaining episode of the run.

Baseline: :func:`shortest_path_plan` (Dijkstra on the edges' path lengths) and
:func:`execute_plan`; on a graph whose transitions depend on the history (a locked gate or
door) the plan is executed blindly and can fail (seed A.3 §3.1, §5).
"""

from __future__ import annotations

import itertools
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, cast

import networkx as nx
import numpy as np
from pydantic import Field

from tactile_skills.config import Config
from tactile_skills.errors import ConfigError
from tactile_skills.learning.graph import EdgeKey, State, TaskGraph
from tactile_skills.learning.history import HistoryModel, LearnedState

#: A Q-learning state: the current node and the ``κ`` nodes before it, most recent first.
History = tuple[int, ...]
#: A state of either kind: a :data:`History`, or a
#: :data:`~tactile_skills.learning.history.LearnedState` (``history="learned"``).
QState = Hashable


@dataclass(frozen=True)
class Outcome:
    """The result of executing one edge: the node reached and the motion's cost."""

    node: int
    length_m: float
    duration_s: float


class Environment(Protocol):
    """Executes edges of a task graph: on the robot, in a synthetic world, or in a model."""

    def reset(self) -> int:
        """Start an episode; returns the start node."""
        ...

    def actions(self, node: int) -> Sequence[EdgeKey]:
        """The edges ``A(s)`` that can be executed from ``node``."""
        ...

    def step(self, action: EdgeKey) -> Outcome:
        """Execute ``action`` from its start node; returns the node actually reached."""
        ...

    def is_goal(self, node: int) -> bool:
        ...


class GraphEnvironment:
    """An :class:`Environment` that follows the graph's edges: every edge reaches its end."""

    def __init__(self, graph: TaskGraph) -> None:
        if graph.start is None or graph.goal is None:
            raise ConfigError("the task graph needs a start and a goal node for learning")
        self.graph = graph
        self.start: int = graph.start
        self.goal: int = graph.goal

    def reset(self) -> int:
        return self.start

    def actions(self, node: int) -> list[EdgeKey]:
        return self.graph.out_edges(node)

    def step(self, action: EdgeKey) -> Outcome:
        traj = self.graph.edge(action).trajectory
        return Outcome(action[1], traj.length, traj.duration)

    def is_goal(self, node: int) -> bool:
        return node == self.goal


class QLearningConfig(Config):
    """Parameters of the highest level (seed A.3 §3.4, §4).

    Attributes:
        alpha: learning gain ``α`` (seed: 0.9).
        gamma: discount ``γ`` (seed: 0.92).
        epsilon: exploration probability ``ε`` of eq. (12) (seed: 0.8).
        reward: numerator ``R`` of the goal reward ``r = R/k`` (seed: 20).
        reward_over_steps: True for the seed's ``r = R/k``; False for a constant ``r = R``
            (not in the seed: with ``R/k`` the value of the last transition drops after every
            long exploratory episode, below values bootstrapped from earlier ones, and the
            greedy policy can turn into a loop until they decay).
        kappa: previous nodes ``κ`` in a state (seed A.3 eq. (10); 1 for the locked door).
        history: ``window`` for the seed's states of ``κ`` previous nodes (eq. (10));
            ``learned`` extends them where the same state and action were seen to lead to
            different nodes, by the shortest history that tells them apart
            (:class:`~tactile_skills.learning.history.HistoryModel`; not in the seed).
        trace_decay: ``λ`` of Q(λ); None for one-step Q-learning. Not given in the seed.
        traces: ``watkins`` cuts the traces after an exploratory action (off-policy Q(λ));
            ``naive`` keeps decaying them (Sutton & Barto's naive Q(λ), the seed's reference
            [41]: every transition of the episode shares in the returns that follow it).
        max_steps: an episode that has not reached the goal after this many transitions ends.
    """

    alpha: float = Field(0.9, gt=0.0, le=1.0)
    gamma: float = Field(0.92, gt=0.0, le=1.0)
    epsilon: float = Field(0.8, ge=0.0, le=1.0)
    reward: float = Field(20.0, gt=0.0)
    reward_over_steps: bool = True
    kappa: int = Field(0, ge=0)
    history: Literal["window", "learned"] = "window"
    trace_decay: float | None = Field(None, ge=0.0, le=1.0)
    traces: Literal["watkins", "naive"] = "watkins"
    max_steps: int = Field(300, ge=1)


@dataclass(frozen=True)
class EpisodeRecord:
    """One point of the learning curve.

    Attributes:
        episode: 1-based episode number.
        steps: transitions ``k`` of the learning episode (states visited − 1).
        path_length_m: path length (m) the robot travelled in the episode.
        duration_s: robot time (s) of the episode.
        reached_goal: whether the episode reached the goal.
        greedy_steps: transitions of the greedy rollout after the episode, None if it failed.
    """

    episode: int
    steps: int
    path_length_m: float
    duration_s: float
    reached_goal: bool
    greedy_steps: int | None


class QLearner:
    """Tabular Q-learning over ``κ``-histories, or over learned ones (see the module docstring).

    Args:
        config: the parameters (seed defaults).
        seed: seed of the random generator (exploration and tie-breaking).
    """

    def __init__(self, config: QLearningConfig | None = None, seed: int = 0) -> None:
        self.config = config or QLearningConfig()
        self.rng = np.random.default_rng(seed)
        self.q: dict[QState, dict[EdgeKey, float]] = {}
        #: every transition ``(s, a, s')`` seen while learning
        self.transitions: set[tuple[QState, EdgeKey, QState]] = set()
        #: the learned history (``history="learned"``), else None
        self.history = HistoryModel(self.config.kappa) if self.config.history == "learned" else None

    def _row(self, state: QState) -> dict[EdgeKey, float]:
        """The Q row of ``state``; a learned state not yet updated has its parent's values."""
        row = self.q.get(state)
        if row is None and self.history is not None:
            parent = HistoryModel.parent(cast(LearnedState, state))
            return self._row(parent) if parent is not None else {}
        return row or {}

    def value(self, state: QState, action: EdgeKey) -> float:
        return self._row(state).get(action, 0.0)

    def _values(self, state: QState, actions: Sequence[EdgeKey]) -> list[float]:
        row = self._row(state)
        return [row.get(a, 0.0) for a in actions]

    def best_value(self, state: QState, actions: Sequence[EdgeKey]) -> float:
        return max(self._values(state, actions), default=0.0)

    def _choose(self, state: QState, actions: Sequence[EdgeKey]) -> tuple[EdgeKey, bool]:
        """ε-greedy action (eq. (12)) and whether it is greedy."""
        values = self._values(state, actions)
        best = max(values)
        greedy = [i for i, v in enumerate(values) if v == best]
        if self.rng.random() < self.config.epsilon:
            i = int(self.rng.integers(len(actions)))
        else:
            i = greedy[int(self.rng.integers(len(greedy)))]
        return actions[i], values[i] == best

    def window(self, state: QState) -> History:
        """The nodes of a state's base window, most recent first."""
        return cast(History, state) if self.history is None else cast(LearnedState, state)[0]

    def _start(self, node: int) -> QState:
        return (node,) if self.history is None else self.history.start(node)

    def _next(self, state: QState, node: int, action: EdgeKey | None = None) -> QState:
        """The state after reaching ``node`` (by ``action``, recorded as a learned history's
        sample; None in a greedy rollout)."""
        if self.history is None:
            return (node, *cast(History, state))[: self.config.kappa + 1]
        return self.history.move(node, action)

    def _update(self, state: QState, action: EdgeKey, delta: float, scale: float) -> None:
        row = self.q.get(state)
        if row is None:
            row = self.q[state] = dict(self._row(state))
        row[action] = row.get(action, 0.0) + self.config.alpha * delta * scale

    def episode(self, env: Environment) -> tuple[int, float, float, bool]:
        """One learning episode; returns ``(steps, path length m, duration s, reached goal)``."""
        cfg = self.config
        node = env.reset()
        state = self._start(node)
        actions = env.actions(node)
        if not actions:
            return 0, 0.0, 0.0, env.is_goal(node)
        action, _ = self._choose(state, actions)
        traces: dict[tuple[QState, EdgeKey], float] = {}
        length = duration = 0.0
        for k in range(1, cfg.max_steps + 1):
            out = env.step(action)
            length += out.length_m
            duration += out.duration_s
            nxt = self._next(state, out.node, action)
            self.transitions.add((state, action, nxt))
            done = env.is_goal(out.node)
            nxt_actions = [] if done else env.actions(out.node)
            if done:
                target = cfg.reward / k if cfg.reward_over_steps else cfg.reward
            else:
                target = cfg.gamma * self.best_value(nxt, nxt_actions)
            delta = target - self.value(state, action)
            nxt_action, nxt_greedy = (self._choose(nxt, nxt_actions) if nxt_actions
                                      else (action, False))
            if cfg.trace_decay is None:
                self._update(state, action, delta, 1.0)
            else:
                traces[(state, action)] = 1.0
                for (s, a), e in traces.items():
                    self._update(s, a, delta, e)
                if nxt_greedy or cfg.traces == "naive":
                    decay = cfg.gamma * cfg.trace_decay
                    traces = {sa: e * decay for sa, e in traces.items()}
                else:
                    traces.clear()
            if done or not nxt_actions:
                self._refine()
                return k, length, duration, done
            state, action = nxt, nxt_action
        self._refine()
        return cfg.max_steps, length, duration, False

    def _refine(self) -> None:
        """After an episode: let the learned history tell mixed transitions apart."""
        if self.history is not None:
            self.history.refine()

    def greedy_plan(self, env: Environment) -> tuple[list[EdgeKey], list[int]] | None:
        """The greedy policy's edges and visited nodes from the start to the goal.

        None if it misses the goal within ``max_steps`` or if any step's best action is tied: a
        tie is an untrained choice, which a first-listed tie-break would pass off as learned
        whenever the edges happen to be listed in the right order.
        """
        node = env.reset()
        state = self._start(node)
        plan: list[EdgeKey] = []
        nodes = [node]
        for _ in range(self.config.max_steps):
            if env.is_goal(node):
                return plan, nodes
            actions = env.actions(node)
            values = self._values(state, actions)
            if not values or values.count(max(values)) > 1:
                return None
            plan.append(actions[values.index(max(values))])
            node = env.step(plan[-1]).node
            state = self._next(state, node)
            nodes.append(node)
        return (plan, nodes) if env.is_goal(node) else None

    def greedy_rollout(self, env: Environment) -> list[int] | None:
        """The nodes visited by the greedy policy (:meth:`greedy_plan`), or None."""
        greedy = self.greedy_plan(env)
        return None if greedy is None else greedy[1]

    def learn(self, env: Environment, episodes: int, evaluate: bool = True) -> list[EpisodeRecord]:
        """Run ``episodes`` learning episodes; with ``evaluate`` a greedy rollout after each."""
        records = []
        for e in range(1, episodes + 1):
            steps, length, duration, reached = self.episode(env)
            greedy = self.greedy_rollout(env) if evaluate else None
            records.append(EpisodeRecord(e, steps, length, duration, reached,
                                         None if greedy is None else len(greedy) - 1))
        return records

    def state_graph(self, graph: TaskGraph) -> TaskGraph:
        """The graph of the ``κ``-states visited while learning (seed A.3 Fig. 8c).

        Each state becomes a node whose :class:`~tactile_skills.learning.graph.State` stacks
        the poses of its history (eq. (10)); edges carry the place graph's edges.
        """
        out = TaskGraph()
        ids: dict[QState, int] = {}

        def node_of(h: QState) -> int:
            if h not in ids:
                states = [graph.state(n) for n in self.window(h)]
                ids[h] = out.add_node(State(np.vstack([s.p[:1] for s in states]),
                                            np.vstack([s.q[:1] for s in states])))
            return ids[h]

        for s, a, s2 in sorted(self.transitions, key=repr):
            out.add_edge(node_of(s), node_of(s2), graph.edge(a))
        out.start = ids.get(self._start(int(graph.start))) if graph.start is not None else None
        goals = [i for h, i in ids.items() if self.window(h)[0] == graph.goal]
        out.goal = goals[0] if len(goals) == 1 else None
        return out


def episodes_to_converge(records: Sequence[EpisodeRecord], optimal_steps: int) -> int | None:
    """The first episode (1-based) after which the greedy policy stays optimal.

    That is the smallest ``e`` with ``greedy_steps == optimal_steps`` for episodes
    ``e, e + 1, …`` to the end of the run; None if the last episode's greedy policy is not
    optimal. A run must be long enough for "stays" to mean something.
    """
    converged = None
    for rec in reversed(records):
        if rec.greedy_steps != optimal_steps:
            break
        converged = rec.episode
    return converged


@dataclass(frozen=True)
class PlanResult:
    """What executing a fixed plan did: the nodes visited and whether the goal was reached."""

    nodes: tuple[int, ...]
    reached_goal: bool


def shortest_path_plan(graph: TaskGraph) -> list[EdgeKey]:
    """The shortest path (m) from start to goal through the graph's edges (Dijkstra)."""
    if graph.start is None or graph.goal is None:
        raise ConfigError("the task graph needs a start and a goal node for planning")
    g = nx.DiGraph()
    for key in graph.edges:
        u, v, _ = key
        length = graph.edge(key).length
        if not g.has_edge(u, v) or g.edges[u, v]["length"] > length:
            g.add_edge(u, v, length=length, key=key)
    nodes = nx.dijkstra_path(g, graph.start, graph.goal, weight="length")
    return [g.edges[u, v]["key"] for u, v in itertools.pairwise(nodes)]


def execute_plan(env: Environment, plan: Sequence[EdgeKey]) -> PlanResult:
    """Execute ``plan`` blindly from the start; stops when an edge does not reach its end."""
    node = env.reset()
    nodes = [node]
    for action in plan:
        if action[0] != node:
            break
        node = env.step(action).node
        nodes.append(node)
        if node != action[1]:
            break
    return PlanResult(tuple(nodes), env.is_goal(node))
