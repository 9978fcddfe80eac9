"""The history a task needs, found by the learner (beyond seed A.3 §3.3.1).

Seed A.3 eq. (10) extends a state by ``κ`` previous poses, ``s_k = {p_k, q_k, …, p_{k−κ},
q_{k−κ}}``, with ``κ`` "chosen manually by the user" so that every transition is determined by
the state and the action. A fixed ``κ`` fails when the event that decides a transition lies
further back than any small window: a gate whose key lies at the end of a long dead end, or a
lock that was released many moves ago. :class:`HistoryModel` finds the history itself.

Every transition is recorded as a sample ``(path, action, outcome)`` under the learner's base
window ``w = (n_k, …, n_{k−κ})``, the path being the nodes of the episode so far. Where the same
state and action are seen to lead to different nodes (the gate blocked once and open once), the
samples are told apart by the shortest piece of history that does it significantly, taken from
the candidates, shortest first:

* ``back j``: the node ``j > κ`` transitions back (a larger κ, eq. (10));
* ``visited x``: node ``x`` was visited earlier in the episode;
* ``passed (x, y)``: the state ``(x, y)`` — node ``x`` entered from ``y`` — occurred earlier in
  the episode; ``(x, x)`` is a blocked action at ``x`` (seed A.3 §4.2: "the system applying action
  1 remains in the same position B").

A candidate tells the outcomes apart when the likelihood-ratio test of independence between its
value and the outcome (the G-test, ``G = 2 Σ O ln(O/E)``, χ² with ``(r − 1)(c − 1)`` degrees of
freedom) rejects independence at ``significance`` divided by the number of candidates
(Bonferroni). The best candidate (smallest p, ties to the shorter) is added to the features of
every state with that base window; a state is then ``(w, ((feature, value), …))``. A transition
that stays mixed when no candidate is significant is stochastic to the learner (the door's first
pull, whose lock nothing before it shows): :meth:`HistoryModel.stochastic`.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydantic import Field
from scipy.stats import chi2, chi2_contingency

from tactile_skills.config import Config
from tactile_skills.learning.graph import EdgeKey

#: A base window: the current node and the ``κ`` before it, most recent first (eq. (10)).
Window = tuple[int, ...]
#: A history feature: ``("back", j)``, ``("visited", x)`` or ``("passed", (x, y))``.
Feature = tuple[str, int | tuple[int, int]]
#: A learned state: the base window and the values of its features.
LearnedState = tuple[Window, tuple[tuple[Feature, Hashable], ...]]


class HistoryConfig(Config):
    """Parameters of :class:`HistoryModel` (not in the seed).

    Attributes:
        significance: family-wise level of the G-test over the candidates of one refinement.
        max_back: the largest ``j`` of a ``back j`` candidate (a κ up to this).
        min_samples: samples of a mixed transition before it is tested.
    """

    significance: float = Field(0.01, gt=0.0, lt=1.0)
    max_back: int = Field(4, ge=1, le=20)
    min_samples: int = Field(6, ge=2)


@dataclass(frozen=True)
class _Facts:
    """What the candidates need of a path: its nodes most recent first (up to ``max_back``),
    the nodes visited before the current one, the ``(node, previous)`` states before it."""

    back: tuple[int, ...]
    visited: frozenset[int]
    passed: frozenset[tuple[int, int]]


@dataclass(frozen=True)
class _Sample:
    """One transition: the facts of the path before and after it."""

    before: _Facts
    after: _Facts


@dataclass
class _Episode:
    """What has happened so far in an episode: the path and its running sets."""

    path: list[int]
    visited: set[int] = field(default_factory=set)
    passed: set[tuple[int, int]] = field(default_factory=set)


def feature_value(feature: Feature, facts: _Facts) -> Hashable:
    """The value of ``feature`` on a path."""
    kind, arg = feature
    if kind == "back":
        j = int(arg)  # type: ignore[arg-type]
        return facts.back[j] if j < len(facts.back) else None
    if kind == "visited":
        return arg in facts.visited
    return arg in facts.passed


#: Names of nodes for the descriptions (a node without one is its number).
Names = Mapping[int, str]


def describe(feature: Feature, names: Names | None = None) -> str:
    """A feature in words."""
    def n(node: int) -> str:
        return (names or {}).get(node, str(node))

    kind, arg = feature
    if kind == "back":
        return f"the node {arg} transitions back (κ = {arg})"
    if kind == "visited":
        return f"node {n(int(arg))} visited in this episode"  # type: ignore[arg-type]
    x, y = arg  # type: ignore[misc]
    return f"node {n(x)} entered from {n(y)} in this episode" if x != y else f"blocked at node {n(x)} in this episode"


def describe_state(state: LearnedState, names: Names | None = None) -> str:
    """A learned state in words: its window and its features' values."""
    window, values = state
    text = "(" + ", ".join((names or {}).get(w, str(w)) for w in window) + ")"
    return text + "".join(f", {describe(f, names)}: {v}" for f, v in values)


class HistoryModel:
    """Samples of the transitions and the features found to tell their outcomes apart.

    Args:
        kappa: previous nodes in the base window (the user's κ of eq. (10)).
        config: the test's parameters.
    """

    def __init__(self, kappa: int, config: HistoryConfig | None = None) -> None:
        self.kappa = kappa
        self.config = config or HistoryConfig()
        #: features of the states of each base window, in the order they were found
        self.features: dict[Window, list[Feature]] = {}
        self._samples: dict[tuple[Window, EdgeKey], list[_Sample]] = defaultdict(list)
        self._stochastic: set[tuple[LearnedState, EdgeKey]] = set()
        self._episode = _Episode([])
        self._facts = self._now()

    # -- states ------------------------------------------------------------------------

    def start(self, node: int) -> LearnedState:
        """Begin an episode at ``node``; its state."""
        self._episode = _Episode([node])
        self._facts = self._now()
        return self.state(self._facts)

    def move(self, node: int, action: EdgeKey | None = None) -> LearnedState:
        """The episode reached ``node``, by ``action`` if it is to be recorded as a sample; the
        new state."""
        ep = self._episode
        ep.visited.add(ep.path[-1])
        if len(ep.path) >= 2:
            ep.passed.add((ep.path[-1], ep.path[-2]))
        ep.path.append(node)
        before, self._facts = self._facts, self._now()
        if action is not None:
            self._samples[(before.back[: self.kappa + 1], action)].append(_Sample(before, self._facts))
        return self.state(self._facts)

    def _now(self) -> _Facts:
        ep = self._episode
        depth = max(self.config.max_back, self.kappa) + 1
        return _Facts(tuple(ep.path[-1 : -depth - 1 : -1]), frozenset(ep.visited), frozenset(ep.passed))

    def state(self, facts: _Facts) -> LearnedState:
        """The learned state of a path: its base window and its features' values."""
        window = facts.back[: self.kappa + 1]
        return window, tuple((f, feature_value(f, facts)) for f in self.features.get(window, []))

    @staticmethod
    def parent(state: LearnedState) -> LearnedState | None:
        """The state without its last feature (the state it was split from), or None."""
        window, values = state
        return (window, values[:-1]) if values else None

    def stochastic(self, state: LearnedState, action: EdgeKey) -> bool:
        """Whether ``action`` from ``state`` was seen to lead to different states that no
        candidate history tells apart (at the last :meth:`refine`)."""
        return (state, action) in self._stochastic

    def random_transitions(self, names: Names | None = None) -> list[str]:
        """The transitions that stay mixed with no history to tell them apart, in words."""
        def n(node: int) -> str:
            return (names or {}).get(node, str(node))

        return sorted(f"{n(a[0])} → {n(a[1])} from {describe_state(s, names)}" for s, a in self._stochastic)

    def chosen(self, names: Names | None = None) -> dict[str, list[str]]:
        """The features found, in words, by base window (``"2,1"`` for the window (2, 1))."""
        return {",".join((names or {}).get(x, str(x)) for x in w): [describe(f, names) for f in fs]
                for w, fs in self.features.items() if fs}

    # -- refinement ----------------------------------------------------------------------

    def refine(self) -> list[tuple[Window, Feature]]:
        """Add features until every mixed transition is told apart or no candidate is
        significant; returns the features added now. A transition's outcome is the learned
        state it reached, so a feature found at one state is found again, where it tells
        their values apart, at the states before it."""
        added: list[tuple[Window, Feature]] = []
        changed = True
        while changed:
            changed = False
            self._stochastic = set()
            for (window, action), samples in self._samples.items():
                feats = self.features.setdefault(window, [])
                mixed = self._mixed(feats, samples)
                if not mixed:
                    continue
                best = self._best(feats, mixed)
                if best is None:
                    self._stochastic.update((self.state(g[0].before), action) for g in mixed)
                    continue
                feats.append(best)
                added.append((window, best))
                changed = True
        return added

    def _mixed(self, feats: Sequence[Feature], samples: Sequence[_Sample]) -> list[list[_Sample]]:
        """The samples grouped by their state, the groups of enough samples with more than one
        outcome state."""
        groups: dict[tuple[Hashable, ...], list[_Sample]] = defaultdict(list)
        for s in samples:
            groups[tuple(feature_value(f, s.before) for f in feats)].append(s)
        return [g for g in groups.values()
                if len(g) >= self.config.min_samples and len({self.state(s.after) for s in g}) > 1]

    def _candidates(self, feats: Sequence[Feature], samples: Sequence[_Sample]) -> list[Feature]:
        """Shortest first: ``back j``, ``visited x``, ``passed (x, y)``, not yet features."""
        nodes = sorted(set().union(*(s.before.visited for s in samples)))
        pairs = sorted(set().union(*(s.before.passed for s in samples)))
        out: list[Feature] = [("back", j) for j in range(self.kappa + 1, self.config.max_back + 1)]
        out += [("visited", x) for x in nodes]
        out += [("passed", p) for p in pairs]
        return [f for f in out if f not in feats]

    def _best(self, feats: Sequence[Feature], mixed: Sequence[Sequence[_Sample]]) -> Feature | None:
        """The candidate with the smallest p over the mixed groups, if significant."""
        candidates = self._candidates(feats, [s for g in mixed for s in g])
        if not candidates:
            return None
        best, best_p = None, math.inf
        for f in candidates:
            p = self._g_test(mixed, f)
            if p < best_p:
                best, best_p = f, p
        return best if best_p < self.config.significance / len(candidates) else None

    def _g_test(self, groups: Sequence[Sequence[_Sample]], feature: Feature) -> float:
        """p of the G-test of independence between the feature's value and the outcome state,
        stratified by the groups (their statistics and degrees of freedom added)."""
        g_total, dof = 0.0, 0
        for group in groups:
            values = [feature_value(feature, s.before) for s in group]
            outcomes = [self.state(s.after) for s in group]
            rows, cols = list(dict.fromkeys(values)), list(dict.fromkeys(outcomes))
            if len(rows) < 2:
                continue
            table = np.zeros((len(rows), len(cols)))
            for v, o in zip(values, outcomes, strict=True):
                table[rows.index(v), cols.index(o)] += 1
            stat, _, d, _ = chi2_contingency(table, correction=False, lambda_="log-likelihood")
            g_total += float(stat)
            dof += int(d)
        return float(chi2.sf(g_total, dof)) if dof else 1.0
