"""Graph topology discovery, the middle level of seed A.3 (§3.3, Algorithm 1).

The lowest level (:class:`Explorer`: the CSF controller on the robot, or a synthetic world in
tests) follows the environment's constraints in a search direction while applying a probing
wrench and records the trajectory until the motion stalls, the goal is reached or the middle
level reports a loop. This module decides where the nodes of the task graph are and which
recorded stretches are its edges:

* **stall** — the motion cannot continue along the constraint: a node of degree 0 (only
  turning back is possible) or 1 (the motion must change direction or type); which of the two
  follows once the node's own search directions have been probed (seed A.3 §3.3.2);
* **divergence / rejoin** — every branch is travelled with each probing wrench (the
  wall-following idea of seed A.3 §3.3.2, left- and right-hand rule). A new pass is compared
  with every recorded pass in turn: where it leaves one by more than ``path_tolerance``
  (diverges), comes back onto one (rejoins) or crosses one, a node is created — at the sharpest
  turn of either path there, since one of them turns at the junction;
* **goal** — the target state, reported by the explorer;
* **loop** — a pass stops when it retraces, with the same probing wrench and heading, a stretch
  already travelled (the same segment with the same probing force, seed A.3 §3.3.2); the rest of
  the pass would replay an earlier one. A probe that would start that way is not run at all.

Algorithm 1: starting from the start node (node 1) with the search directions ``D(s_k)``, the
node closest to the start (path length through the graph found so far) with a direction not yet
examined with every probing wrench is visited by replaying stored edges, and the direction is
probed; a direction in which no motion is possible is removed from ``D(s_k)``. When every node
is fully examined, the recorded passes are split at the nodes they pass into edges, each kept
once per geometric path and encoded as a Cartesian DMP (lines 19–20). For a task that ends at
its goal (``explore_goal=False``) the goal node is never examined (line 8).

States with ``κ ≥ 1`` (seed A.3 eq. (10), §4.2): some motions become possible only after
another state was visited (a locked door, a gated maze). With ``kappa ≥ 1`` a direction that
was impossible at a node is probed again after arriving at the node along every walk of ``κ``
edges into it, so the graph also contains motions that need a history ("some parts of the graph
are explored again", seed A.3 §3.3.1). The Q-learner then works on ``κ``-histories of nodes.

Robot time is accounted: the duration of every probe plus every replayed edge is summed in
:attr:`Discovery.exploration_time_s`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Protocol

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, model_validator
from scipy.spatial import cKDTree

from tactile_skills.config import Config
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, rotation_error
from tactile_skills.learning.graph import Action, Edge, EdgeKey, TaskGraph, Trajectory, state_at
from tactile_skills.motion.cartesian_dmp import CartesianDMP

#: The four search directions of a planar maze (seed A.3 §3.3.3): ±x, ±y in ``O``.
PLANAR_DIRECTIONS: tuple[tuple[float, ...], ...] = (
    (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, -1.0, 0.0, 0.0, 0.0, 0.0),
)

#: Probing force magnitude ``f_0`` (N), seed A.3 §4.
PROBING_FORCE = 7.0


def planar_probing_wrenches(force: float = PROBING_FORCE) -> tuple[tuple[float, ...], ...]:
    """The two probing wrenches of planar wall following: ``±f_0`` along the FS binormal.

    With the FS normal on the plane normal ``z`` (seed A.3 §4.1) the binormal ``b = t × z``
    is the in-plane axis to the right of the motion, so ``+f_0`` follows the right-hand wall and
    ``−f_0`` the left-hand wall (seed A.3 §3.3.2, footnote 2).
    """
    return ((0.0, 0.0, force, 0.0, 0.0, 0.0), (0.0, 0.0, -force, 0.0, 0.0, 0.0))


class ProbeEnd(enum.Enum):
    """Why a probe ended."""

    #: the motion cannot continue along the constraint (turn back only, or change motion type)
    STALLED = "stalled"
    #: the explorer reached the task's target state
    GOAL = "goal"
    #: the middle level's monitor reported a stretch already travelled with the same wrench
    LOOP = "loop"


@dataclass(frozen=True)
class Trace:
    """What one probe recorded: the trajectory from the start pose and why it ended."""

    trajectory: Trajectory
    end: ProbeEnd


#: The monitor :meth:`Explorer.probe` calls with every recorded pose ``(p (3,), q (4,))``;
#: True ends the probe with :attr:`ProbeEnd.LOOP`.
Monitor = Callable[[FloatArray, FloatArray], bool]


class Explorer(Protocol):
    """The lowest level as seen by the middle level.

    Implementations: the CSF controller on the robot (MuJoCo or real), and
    :class:`~tactile_skills.learning.graph_world.GraphWorld` in tests.
    """

    def pose(self) -> tuple[FloatArray, FloatArray]:
        """The current TCP pose: position (m) ``(3,)`` and orientation ``(4,)`` (w, x, y, z)."""
        ...

    def follow(self, trajectory: Trajectory) -> float:
        """Replay a stored edge from its first pose (where the robot is) to its last pose.

        Returns the robot time spent (s).
        """
        ...

    def probe(self, direction: FloatArray, wrench: FloatArray, monitor: Monitor) -> Trace | None:
        """Follow the constraint from the current pose, starting in ``direction``.

        Args:
            direction: search direction ``(6,)`` in ``O`` (linear, angular); the robot pushes
                that way to start moving (seed A.3 footnote 3).
            wrench: probing wrench ``[f_s; m_s]`` ``(6,)`` (N, N·m) in the FS frame, applied
                while moving (seed A.3 eq. (6)).
            monitor: called with every recorded pose; the probe ends with ``LOOP`` when it
                returns True.

        Returns:
            The recorded trace (poses with time from the start pose), or None if no motion is
            possible in ``direction``.
        """
        ...


class LoopMonitor:
    """The loop test of seed A.3 §3.3.2 as a :data:`Monitor` for one probe.

    True when the current pose lies within ``path_tolerance`` of a sample of an earlier pass
    with the same probing wrench whose heading is within the heading cone of the current one,
    or of the probe's own path more than ``4 path_tolerance`` back (wall following around a
    cycle): from there on the pass would repeat that path. The heading is the direction from
    the last sample at least ``path_tolerance / 2`` back. Nothing is tested until the probe has
    left its start node (``node_tolerance``), where the search direction, not the constraint,
    chose the way.
    """

    def __init__(self, run: _Discovery, wrench: int) -> None:
        self._run = run
        same = [ps for ps in run.passes if ps.wrench == wrench]
        self._x = np.vstack([ps.x for ps in same]) if same else np.zeros((0, run.dim))
        self._h = np.vstack([ps.heading for ps in same]) if same else np.zeros((0, run.dim))
        self._tree = cKDTree(self._x) if same else None
        self._own_x: list[FloatArray] = []
        self._own_h: list[FloatArray] = []
        self._arc: list[float] = []
        self._anchor = 0

    def __call__(self, p: FloatArray, q: FloatArray) -> bool:
        tol = self._run.config.path_tolerance
        x = self._run.features(p, q)
        own = self._own_x
        self._arc.append(self._arc[-1] + float(np.linalg.norm(x - own[-1])) if own else 0.0)
        own.append(x)
        while (self._anchor + 1 < len(own)
               and np.linalg.norm(x - own[self._anchor + 1]) >= 0.5 * tol):
            self._anchor += 1
        heading = _unit_rows(x - own[self._anchor])
        self._own_h.append(heading)
        if not heading.any() or np.linalg.norm(x - own[0]) <= self._run.config.node_tolerance:
            return False
        if self._tree is not None:
            near = self._tree.query_ball_point(x, tol)
            if near and float(np.max(self._h[near] @ heading)) >= self._run.cos_cone:
                return True
        old = int(np.searchsorted(self._arc, self._arc[-1] - 4.0 * tol))
        if old == 0:
            return False
        close = np.linalg.norm(np.array(own[:old]) - x, axis=1) <= tol
        return bool(np.any(np.array(self._own_h[:old])[close] @ heading >= self._run.cos_cone))


class DiscoveryConfig(Config):
    """Parameters of the graph topology discovery (seed A.3 §3.3, Algorithm 1).

    None of these is given numerically in the seed. Relations that make the discovery sound:
    ``path_tolerance`` exceeds the lateral distance between passes with opposite probing
    wrenches (the play of the tool in the constraint), ``node_tolerance`` ≥ ``path_tolerance``,
    and distinct nodes are more than ``2 node_tolerance`` apart.

    Attributes:
        path_tolerance: two samples closer than this (m) lie on the same path.
        node_tolerance: a pose closer than this (m) to a node is that node.
        min_divergence: a pass must leave the known paths for at least this length (m) to
            count as diverging (shorter excursions are noise).
        heading_cone_deg: headings within this angle count as the same (loop detection and the
            search direction test).
        rotation_scale: metres per radian in pose distances (0: positions only).
        kappa: number of previous nodes ``κ`` in a state (seed A.3 eq. (10)).
        explore_goal: probe the goal node's directions too. False for a task that ends at its
            goal (Algorithm 1 line 8: a pass stops "in target node"; the open door of seed A.3
            Fig. 8 has no motion out): no probe then starts at the goal, and no travel goes
            there to start one.
        n_basis: basis functions of each edge's Cartesian DMP (seed A.3 eq. (11)).
        max_probes: stop with an error after this many probes (a safety net, not a budget).
    """

    path_tolerance: float = Field(0.02, gt=0.0)
    node_tolerance: float = Field(0.035, gt=0.0)
    min_divergence: float = Field(0.04, gt=0.0)
    heading_cone_deg: float = Field(45.0, gt=0.0, lt=90.0)
    rotation_scale: float = Field(0.0, ge=0.0)
    kappa: int = Field(0, ge=0)
    explore_goal: bool = True
    n_basis: int = Field(30, ge=1)
    max_probes: int = Field(2000, ge=1)

    @model_validator(mode="after")
    def _tolerances(self) -> DiscoveryConfig:
        if self.node_tolerance < self.path_tolerance:
            raise ValueError("node_tolerance must be at least path_tolerance")
        return self


@dataclass(frozen=True)
class Discovery:
    """The result of :func:`discover`.

    Attributes:
        graph: the task graph; node 1 is the start, ``graph.goal`` the goal if it was reached.
        exploration_time_s: robot time spent (s): all probes plus all replayed edges.
        probes: number of probes sent to the explorer (including those that found no motion).
        traces: the recorded passes, in order.
    """

    graph: TaskGraph
    exploration_time_s: float
    probes: int
    traces: tuple[Trace, ...]


def discover(explorer: Explorer, directions: Sequence[ArrayLike] = PLANAR_DIRECTIONS,
             wrenches: Sequence[ArrayLike] | None = None,
             config: DiscoveryConfig | None = None, encode: bool = True) -> Discovery:
    """Discover the task graph from the explorer's current pose (seed A.3 Algorithm 1).

    Args:
        explorer: the lowest level.
        directions: search directions ``{d_i}`` ``(6,)`` each, the same at every node.
        wrenches: probing wrenches ``(6,)`` each (default :func:`planar_probing_wrenches`).
        config: tolerances and ``κ``.
        encode: fit a Cartesian DMP to every edge (Algorithm 1 line 20).
    """
    run = _Discovery(explorer, directions,
                     planar_probing_wrenches() if wrenches is None else wrenches,
                     config or DiscoveryConfig())
    run.explore()
    if encode:
        run.encode()
    return Discovery(run.graph, run.time, run.probes, tuple(ps.trace for ps in run.passes))


@dataclass
class _Pass:
    """A recorded probe with the features used to compare paths."""

    direction: int
    wrench: int
    trace: Trace
    x: FloatArray
    heading: FloatArray


class _Discovery:
    """The state of one run of Algorithm 1 (see :func:`discover`)."""

    def __init__(self, explorer: Explorer, directions: Sequence[ArrayLike],
                 wrenches: Sequence[ArrayLike], config: DiscoveryConfig) -> None:
        self.explorer = explorer
        self.config = config
        self.directions = [_six("search direction", d) for d in directions]
        self.wrenches = [_six("probing wrench", w) for w in wrenches]
        if not self.directions or not self.wrenches:
            raise ConfigError("discovery needs at least one search direction and one probing wrench")
        self.cos_cone = math.cos(math.radians(config.heading_cone_deg))
        p0, q0 = explorer.pose()
        self.q_ref = np.asarray(q0, dtype=float)
        self.dim = 3 if config.rotation_scale == 0.0 else 6
        self.graph = TaskGraph()
        self.graph.start = self.graph.add_node(state_at(p0, q0))
        self.node_x: dict[int, FloatArray] = {
            self.graph.start: self.features(p0, self.q_ref)}
        self.passes: list[_Pass] = []
        self.examined: set[tuple[int, int, int]] = set()
        self.impossible: set[tuple[int, int]] = set()
        self.revisited: set[tuple[tuple[int, ...], int]] = set()
        self.here = self.graph.start
        self.time = 0.0
        self.probes = 0

    # -- features -------------------------------------------------------------------------

    def features(self, p: FloatArray, q: FloatArray) -> FloatArray:
        """Poses ``p (..., 3)``, ``q (..., 4)`` as points of the comparison space: the position
        (m), followed by ``rotation_scale`` times the rotation from the start (rad) if scaled."""
        if self.dim == 3:
            return np.array(p, dtype=float)
        turn = self.config.rotation_scale * rotation_error(q, self.q_ref)
        return np.concatenate((np.asarray(p, dtype=float), turn), axis=-1)

    def direction_feature(self, d: int) -> FloatArray:
        v = self.directions[d]
        scale = self.config.rotation_scale
        return _unit_rows(v[:3] if self.dim == 3 else np.concatenate((v[:3], scale * v[3:])))

    # -- Algorithm 1 ----------------------------------------------------------------------

    def explore(self) -> None:
        while True:
            while (job := self._next_job()) is not None:
                self._examine(*job)
            if not self._revisit_impossible():
                return

    def _next_job(self) -> tuple[int, int, int] | None:
        """Line 3–6: the node closest to the start with a direction/wrench not yet applied."""
        distance = self._distances_from_start()
        for node in sorted(self.graph.nodes, key=lambda n: (distance.get(n, math.inf), n)):
            if self._skipped(node):
                continue
            for d in range(len(self.directions)):
                if (node, d) in self.impossible:
                    continue
                for w in range(len(self.wrenches)):
                    if (node, d, w) not in self.examined:
                        return node, d, w
        return None

    def _skipped(self, node: int) -> bool:
        """True for the goal node unless ``explore_goal`` (see :class:`DiscoveryConfig`)."""
        return not self.config.explore_goal and node == self.graph.goal

    def _examine(self, node: int, d: int, w: int) -> None:
        """Lines 7–18 for one node, direction and probing wrench."""
        self.examined.add((node, d, w))
        if self._covered(node, d, w):
            return
        self._travel_to(node)
        trace = self._probe(d, w)
        if trace is None:
            self.impossible.add((node, d))
            return
        self._record(d, w, trace)

    def _revisit_impossible(self) -> bool:
        """``κ ≥ 1``: probe impossible directions again after arriving along each ``κ``-walk."""
        if self.config.kappa == 0:
            return False
        for node, d in sorted(self.impossible):
            if self._skipped(node):
                continue
            for walk in self._walks_into(node, self.config.kappa):
                if (walk, d) in self.revisited:
                    continue
                self.revisited.add((walk, d))
                self._travel_along(walk)
                trace = self._probe(d, 0)
                if trace is not None:
                    self.impossible.discard((node, d))
                    self.examined.add((node, d, 0))
                    self._record(d, 0, trace)
                    return True
        return False

    def _probe(self, d: int, w: int) -> Trace | None:
        self.probes += 1
        if self.probes > self.config.max_probes:
            raise RuntimeError(f"graph discovery did not terminate within {self.config.max_probes} "
                               "probes; check the tolerances against the constraint's play")
        trace = self.explorer.probe(self.directions[d], self.wrenches[w], LoopMonitor(self, w))
        if trace is not None:
            self.time += trace.trajectory.duration
        return trace

    def _record(self, d: int, w: int, trace: Trace) -> None:
        """Lines 11–15: add the nodes a new pass reveals, then re-split all passes into edges.

        A pass ending in a loop has run a little onto the earlier pass it would repeat: its end
        node is the node made where it last joined a recorded path (else the nearest node
        within ``2 node_tolerance``), and the robot backs up to it along its own path.
        """
        x = self.features(trace.trajectory.p, trace.trajectory.q)
        new = _Pass(d, w, trace, x, _headings(x))
        joined_node = None
        for ps, i, joined in self._meetings(new):
            node = self._node_at(ps, i)
            if joined:
                joined_node = node
        end = None
        if trace.end is ProbeEnd.LOOP:
            end = (joined_node if joined_node is not None
                   else self._nearest_node(x[-1], 2.0 * self.config.node_tolerance))
        if end is None:
            end = self._node_at(new, len(x) - 1)
        else:
            back = int(np.argmin(np.linalg.norm(x - self.node_x[end], axis=1)))
            if back < len(x) - 1:
                self.time += self.explorer.follow(trace.trajectory.segment(back, len(x) - 1).reversed())
        if trace.end is ProbeEnd.GOAL:
            self.graph.goal = end
        self.passes.append(new)
        self.here = end
        self._rebuild_edges()

    def _meetings(self, new: _Pass) -> list[tuple[_Pass, int, bool]]:
        """Where a new pass meets the recorded passes, compared one by one: ``(pass, sample,
        joined)`` for each junction found, ``joined`` for the last join the pass stayed on.

        With each earlier pass, a stretch closer than ``path_tolerance`` (gaps shorter than
        ``min_divergence`` closed) that is entered and left within ``2 node_tolerance`` is a
        crossing; otherwise the pass joins (rejoins) at its first sample and leaves (diverges)
        at its last — unless that is where the earlier pass itself starts or ends. The junction
        is placed where one of the two paths turns (:meth:`_turning_point`).
        """
        cfg = self.config
        x = new.x
        arc = _arc(x)
        n = len(x)
        found: list[tuple[_Pass, int, bool]] = []
        final_joins: list[tuple[int, _Pass, int]] = []
        for ps in self.passes:
            dist, nearest = cKDTree(ps.x).query(x)
            shared = dist <= cfg.path_tolerance
            own_end = (nearest <= 1) | (nearest >= len(ps.x) - 2)
            for a, b in _runs(~shared):
                if a > 0 and b < n and arc[b] - arc[a - 1] < cfg.min_divergence:
                    shared[a:b] = True
            for a, b in _runs(shared):
                enters, leaves = a > 0, b < n
                if enters and leaves and arc[b - 1] - arc[a] < 2.0 * cfg.node_tolerance:
                    i = a + int(np.argmin(dist[a:b]))
                    found.append((*self._turning_point(new, i, ps, int(nearest[i])), False))
                    continue
                enters &= not own_end[a]
                leaves &= not own_end[b - 1]
                if leaves:
                    found.append((*self._turning_point(new, b - 1, ps, int(nearest[b - 1])), False))
                if enters and b < n:
                    found.append((*self._turning_point(new, a, ps, int(nearest[a])), False))
                elif enters:
                    final_joins.append((a, ps, int(nearest[a])))
        latest = max((join[0] for join in final_joins), default=-1)
        for a, ps, j in final_joins:
            found.append((*self._turning_point(new, a, ps, j), a == latest))
        return found

    def _turning_point(self, a: _Pass, i: int, b: _Pass, j: int) -> tuple[_Pass, int]:
        """The sharpest turn of either path within ``node_tolerance`` of samples ``a[i]`` and
        ``b[j]`` where two paths meet or part (one of them turns at the junction), or ``a[i]``
        if neither turns by more than the heading cone's half angle."""
        best: tuple[_Pass, int] = (a, i)
        sharpest = math.radians(0.5 * self.config.heading_cone_deg)
        for ps, k in ((a, i), (b, j)):
            near = np.flatnonzero(np.linalg.norm(ps.x - ps.x[k], axis=1) <= self.config.node_tolerance)
            turns = _turns(ps.heading)[near]
            if turns.size and float(turns.max()) > sharpest:
                sharpest = float(turns.max())
                best = (ps, int(near[int(np.argmax(turns))]))
        return best

    def _covered(self, node: int, d: int, w: int) -> bool:
        """True if an earlier pass with wrench ``w`` left ``node`` heading along ``d``.

        The heading counts where the pass leaves the node's neighbourhood (``node_tolerance``),
        so a pass that arrives along ``d`` and turns at the node does not cover ``d``.
        """
        direction = self.direction_feature(d)
        center = self.node_x[node]
        for ps in self.passes:
            if ps.wrench != w:
                continue
            inside = np.linalg.norm(ps.x - center, axis=1) <= self.config.node_tolerance
            exits = np.flatnonzero(inside[:-1] & ~inside[1:]) + 1
            if np.any(ps.heading[exits] @ direction >= self.cos_cone):
                return True
        return False

    # -- nodes and edges ------------------------------------------------------------------

    def _node_at(self, ps: _Pass, i: int) -> int:
        """The node within ``node_tolerance`` of sample ``i`` of a pass, created if none."""
        found = self._nearest_node(ps.x[i])
        if found is not None:
            return found
        traj = ps.trace.trajectory
        node = self.graph.add_node(state_at(traj.p[i], traj.q[i]))
        self.node_x[node] = ps.x[i].copy()
        return node

    def _nearest_node(self, x: FloatArray, radius: float | None = None) -> int | None:
        best, best_d = None, self.config.node_tolerance if radius is None else radius
        for node, nx_ in self.node_x.items():
            dist = float(np.linalg.norm(nx_ - x))
            if dist <= best_d:
                best, best_d = node, dist
        return best

    def _visits(self, x: FloatArray) -> list[tuple[int, int]]:
        """``(sample, node)`` where a path passes its nodes, in path order."""
        nodes = list(self.node_x)
        centers = np.array([self.node_x[n] for n in nodes])
        dist = np.linalg.norm(x[:, None, :] - centers[None, :, :], axis=2)
        visits: list[tuple[int, int]] = []
        for k, node in enumerate(nodes):
            for a, b in _runs(dist[:, k] <= self.config.node_tolerance):
                visits.append((a + int(np.argmin(dist[a:b, k])), node))
        return sorted(visits)

    def _rebuild_edges(self) -> None:
        """Line 19: split every pass at the nodes it passes; one edge per geometric path."""
        graph = self.graph
        graph.nx.remove_edges_from(list(graph.nx.edges(keys=True)))
        for ps in self.passes:
            traj = ps.trace.trajectory
            visits = self._visits(ps.x)
            for (i, u), (j, v) in pairwise(visits):
                if j - i < 2:
                    continue
                segment = traj.segment(i, j)
                if u == v and segment.length < 2.0 * self.config.node_tolerance:
                    continue
                if any(self._same_path(graph.edge(k).trajectory, segment)
                       for k in graph.nx.edges(u, keys=True) if k[1] == v):
                    continue
                action = Action(tuple(self.directions[ps.direction]),
                                tuple(self.wrenches[ps.wrench]),
                                f"d{ps.direction} w{ps.wrench}")
                graph.add_edge(u, v, Edge(action, segment))

    def _same_path(self, a: Trajectory, b: Trajectory) -> bool:
        """Symmetric Hausdorff distance of two paths between the same nodes ≤ ``node_tolerance``.

        The ends of two passes through a node may lie anywhere within the node's tolerance,
        so the node tolerance, not the path tolerance, separates distinct parallel edges.
        """
        pa, pb = _resample(self.features(a.p, a.q), 32), _resample(self.features(b.p, b.q), 32)
        dist = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
        return max(float(dist.min(axis=0).max()), float(dist.min(axis=1).max())) <= (
            self.config.node_tolerance)

    def encode(self) -> None:
        """Line 20: a Cartesian DMP for every edge."""
        for key in self.graph.edges:
            edge = self.graph.edge(key)
            traj = edge.trajectory
            dmp = CartesianDMP.fit(traj.t, traj.p, traj.q, self.config.n_basis)
            self.graph.set_edge(key, Edge(edge.action, traj, dmp))

    # -- travel ---------------------------------------------------------------------------

    def _travel_graph(self) -> nx.Graph:
        """Undirected graph of the edges found so far, weighted by path length (m)."""
        g = nx.Graph()
        g.add_nodes_from(self.graph.nodes)
        for u, v, k in self.graph.edges:
            length = self.graph.edge((u, v, k)).length
            if u != v and (not g.has_edge(u, v) or g.edges[u, v]["length"] > length):
                g.add_edge(u, v, length=length, key=(u, v, k))
        return g

    def _distances_from_start(self) -> dict[int, float]:
        return nx.single_source_dijkstra_path_length(self._travel_graph(), self.graph.start,
                                                     weight="length")

    def _travel_to(self, node: int) -> None:
        if node == self.here:
            return
        g = self._travel_graph()
        try:
            path = nx.dijkstra_path(g, self.here, node, weight="length")
        except nx.NetworkXNoPath:
            raise RuntimeError(f"node {node} cannot be reached from node {self.here} over the "
                               "edges found so far") from None
        for u, v in pairwise(path):
            self._replay(g.edges[u, v]["key"], forward=g.edges[u, v]["key"][0] == u)
        self.here = node

    def _travel_along(self, walk: tuple[int, ...]) -> None:
        """Go to ``walk[0]``, then along the walk's edges, arriving at ``walk[-1]``."""
        self._travel_to(walk[0])
        for u, v in pairwise(walk):
            key = min(k for k in self.graph.out_edges(u) if k[1] == v)
            self._replay(key, forward=True)
        self.here = walk[-1]

    def _replay(self, key: EdgeKey, forward: bool) -> None:
        traj = self.graph.edge(key).trajectory
        self.time += self.explorer.follow(traj if forward else traj.reversed())

    def _walks_into(self, node: int, length: int) -> list[tuple[int, ...]]:
        """All node sequences of ``length`` edges that end in ``node`` (oldest first)."""
        walks: list[tuple[int, ...]] = [(node,)]
        for _ in range(length):
            walks = [(u, *walk) for walk in walks
                     for u in sorted(set(self.graph.nx.predecessors(walk[0])))]
        return walks


def _six(name: str, v: ArrayLike) -> FloatArray:
    arr = np.asarray(v, dtype=float).reshape(-1)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"a {name} must be 6 finite numbers (linear, angular), got {arr.tolist()}")
    return arr


def _arc(x: FloatArray) -> FloatArray:
    """Cumulative path length at every sample of ``x`` ``(T, m)``."""
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))))


def _turns(heading: FloatArray) -> FloatArray:
    """Angle (rad) between the headings before and after every sample (0 at the ends)."""
    out = np.zeros(len(heading))
    if len(heading) > 2:
        out[1:-1] = np.arccos(np.clip(np.einsum("ij,ij->i", heading[:-2], heading[2:]), -1.0, 1.0))
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of every run of True in ``mask`` (``stop`` exclusive)."""
    bounds = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [(int(a), int(b)) for a, b in zip(bounds[::2], bounds[1::2], strict=True)]


def _unit_rows(v: FloatArray) -> FloatArray:
    """Rows of ``v`` scaled to unit length; zero rows stay zero."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, v / np.where(norm > 1e-12, norm, 1.0), 0.0)


def _headings(x: FloatArray) -> FloatArray:
    """Unit direction of travel at every sample ``(T, m)`` (zero where standing still)."""
    if len(x) < 2:
        return np.zeros_like(x)
    return _unit_rows(np.gradient(x, axis=0))


def _resample(x: FloatArray, n: int) -> FloatArray:
    """``n`` points equally spaced in arc length along the polyline ``x``."""
    arc = _arc(x)
    if arc[-1] <= 0.0:
        return np.repeat(x[:1], n, axis=0)
    s = np.linspace(0.0, arc[-1], n)
    return np.column_stack([np.interp(s, arc, x[:, c]) for c in range(x.shape[1])])
