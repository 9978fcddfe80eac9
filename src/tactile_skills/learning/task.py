"""What a person teaches the cell about a task: the names and goals the robot cannot discover.

The graph discovery (:mod:`~tactile_skills.learning.discovery`) finds a task's key states and
the motions between them, but not what they mean: which node is fifth gear, where a maze ends,
how far a door must turn to count as open. The seed has a person give this: "the semantic
mapping between the robot pose and the gear numbers is given in advance", "we set the fifth
gear as a target node" (seed A.3 §4.3), "a positive reward when the door opening angle exceeded
20 deg" (§4.2). On a real cell it is taught: the person moves the robot, or the part the robot
holds, into each named state once, and the robot records its TCP there. A
:class:`TaskDescription` is that knowledge — named taught positions, named taught angles, the
goal's name — together with the size of the person's error, and it names the discovered nodes
(:meth:`TaskDescription.label_nodes`) or refuses, in one line, when its positions cannot name
them unambiguously.

Where the knowledge comes from in the simulation: :func:`teach` is the simulated person. It
takes the true positions and angles — what the experiment grades with, read from the fixture
or the seed's task definition; each experiment's ``teach_…`` function says which, and it is the
only place the learner's knowledge of them comes from — and adds the person's error, a Gaussian
of σ ``position_error`` per axis (m) and ``angle_error`` (deg) drawn from the run's seed. The
learner gets only the :class:`TaskDescription`; the truth goes on to the grading. With zero
error the description is the truth itself, which is what the experiments used before the
knowledge became an input.

How large a person's error is: hand-guiding a Panda into a state and holding it there while the
pose is recorded puts the TCP within a few millimetres of the intended place
(:data:`POSITION_ERROR`, 2 mm σ per axis); an angle shown the same way, by the pose of a part a
few decimetres from its axis, is off by a fraction of a degree (:data:`ANGLE_ERROR_DEG`).
:func:`check_error` refuses, before a run, an error too large for the tolerance a task matches
taught knowledge with.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.learning.graph import TaskGraph

#: A person's error of a taught position (m, σ per axis): the TCP hand-guided into a state.
POSITION_ERROR = 0.002
#: A person's error of a taught angle (deg, σ): a part turned by hand to the angle and held,
#: :data:`POSITION_ERROR` at a grip about 0.3 m from the axis.
ANGLE_ERROR_DEG = 0.4
#: The option that sets the teaching error of an experiment (``--set teach_error=…``).
OPTION = "teach_error"
#: Spawn key of the teaching's random stream, so that it is not the stream of other draws
#: seeded with the same ``--seed``.
_STREAM = 13


@dataclass(frozen=True)
class TaskDescription:
    """What a person taught the cell about one task.

    Attributes:
        points: named key states, each the position (m, base frame ``O``) the robot recorded
            while the person held it in that state.
        angles: named angles (deg), e.g. the door's ``"open"`` angle.
        goal: the name of the goal state among ``points`` (None if the task's goal is not a
            taught position).
        position_error: σ (m per axis) of the person's error in ``points``.
        angle_error: σ (deg) of the person's error in ``angles``.
        source: how the knowledge was taught, in words (for the report).
    """

    points: Mapping[str, FloatArray] = field(default_factory=dict)
    angles: Mapping[str, float] = field(default_factory=dict)
    goal: str | None = None
    position_error: float = 0.0
    angle_error: float = 0.0
    source: str = ""

    def point(self, name: str) -> FloatArray:
        """The taught position of ``name`` (m, ``O``)."""
        if name not in self.points:
            raise ConfigError(f"the task description has no taught position {name!r}; "
                              f"it has {', '.join(self.points) or 'none'}")
        return np.array(self.points[name], dtype=float)

    def goal_point(self) -> FloatArray:
        """The taught position of the goal state."""
        if self.goal is None:
            raise ConfigError("the task description names no goal state")
        return self.point(self.goal)

    def angle(self, name: str) -> float:
        """The taught angle ``name`` (deg)."""
        if name not in self.angles:
            raise ConfigError(f"the task description has no taught angle {name!r}; "
                              f"it has {', '.join(self.angles) or 'none'}")
        return float(self.angles[name])

    def label_nodes(self, graph: TaskGraph, radius: float, axes: Sequence[int] = (0, 1, 2),
                    what: str = "state") -> dict[int, str]:
        """Name the discovered nodes by the taught positions: node → name.

        A node takes the name of the taught position within ``radius`` (m, distance over the
        coordinates ``axes``); several nodes may take one name (the same place reached in
        different ways, e.g. a gear with the lever pressed down and not), nodes far from every
        taught position stay unnamed. A one-line :class:`ConfigError` (``what`` names the
        states in it, e.g. "gear") refuses a teaching that cannot name the nodes: a taught
        position with no node within ``radius`` (the person's error too large, or the
        discovery did not reach the state), or a node within ``radius`` of two taught positions.
        """
        idx = list(axes)
        out: dict[int, str] = {}
        hint = f"the teaching error (--set {OPTION}) is too large"
        for name in self.points:
            taught = self.point(name)[idx]
            d = {n: float(np.linalg.norm(graph.position(n)[idx] - taught)) for n in graph.nodes}
            near = [n for n, dist in d.items() if dist <= radius]
            if not near:
                nearest = f"{min(d.values()) * 1e3:.1f} mm from the nearest discovered node" if d else \
                    "taught, but the graph has no nodes"
                raise ConfigError(f"taught {what} {name!r} is {nearest}, more than the {radius * 1e3:g} mm that "
                                  f"name a node: {hint} or the discovery did not reach it")
            for node in near:
                if node in out:
                    raise ConfigError(f"node {node} is within {radius * 1e3:g} mm of taught {what}s {out[node]!r} "
                                      f"and {name!r}: the teaching cannot tell them apart ({hint})")
                out[node] = name
        return dict(sorted(out.items()))

    def named_nodes(self, graph: TaskGraph, labels: Mapping[int, str], axes: Sequence[int] = (0, 1, 2)
                    ) -> dict[str, int]:
        """Name → node: of the nodes ``labels`` (:meth:`label_nodes`) gives one name, the one
        nearest to its taught position (over ``axes``); the lowest id on a tie."""
        idx = list(axes)
        out: dict[str, int] = {}
        for name in self.points:
            nodes = [n for n, label in sorted(labels.items()) if label == name]
            if nodes:
                taught = self.point(name)[idx]
                out[name] = min(nodes, key=lambda n: float(np.linalg.norm(graph.position(n)[idx] - taught)))
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able form (m and deg) for ``results.json``."""
        out: dict[str, Any] = {}
        if self.points:
            out |= {"points": {k: [float(x) for x in v] for k, v in self.points.items()},
                    "position_error_m": self.position_error}
        if self.angles:
            out |= {"angles": {k: float(v) for k, v in self.angles.items()}, "angle_error_deg": self.angle_error}
        return out | {"goal": self.goal, "source": self.source}


def teach(points: Mapping[str, ArrayLike] | None = None, angles: Mapping[str, float] | None = None, *,
          goal: str | None = None, position_error: float = POSITION_ERROR, angle_error: float = ANGLE_ERROR_DEG,
          seed: int = 0, source: str = "") -> TaskDescription:
    """The simulated person's teaching of the true ``points`` (m, ``O``) and ``angles`` (deg).

    Every taught position is the true one plus a Gaussian error of σ ``position_error`` on each
    axis, every taught angle the true one plus σ ``angle_error``, drawn in the order given from
    a generator seeded with ``seed``; zero errors hand the truth through unchanged. The caller
    is the only place where the truth enters the task description: say there which fixture
    value it reads.
    """
    for value, name in ((position_error, "position_error"), (angle_error, "angle_error")):
        if not (np.isfinite(value) and value >= 0.0):
            raise ConfigError(f"{name} must be a finite σ ≥ 0, got {value}")
    rng = np.random.default_rng([seed, _STREAM])
    taught = {name: np.asarray(p, dtype=float) + position_error * rng.standard_normal(3)
              for name, p in (points or {}).items()}
    shown = {name: float(a) + angle_error * float(rng.standard_normal()) for name, a in (angles or {}).items()}
    if goal is not None and goal not in taught:
        raise ConfigError(f"the goal {goal!r} is not among the taught positions {', '.join(taught) or '(none)'}")
    return TaskDescription(taught, shown, goal, position_error, angle_error, source)


def check_error(sigma: float, tolerance: float, what: str, unit: str = "mm", scale: float = 1e3) -> None:
    """Refuse a person's error ``sigma`` whose 3σ exceeds the ``tolerance`` the task matches taught
    knowledge with (same units; ``scale`` turns them into ``unit`` for the message), or a negative
    one: a one-line :class:`ConfigError` naming ``--set teach_error`` and the largest that fits.

    Beyond 3σ a taught value would miss its state in about one run of a hundred; a larger error
    is bad input, not a result.
    """
    if sigma < 0.0:
        raise ConfigError(f"--set {OPTION}={sigma * scale:g}: a teaching error (σ, {unit}) cannot be negative")
    if 3.0 * sigma > tolerance:
        raise ConfigError(f"--set {OPTION}={sigma * scale:g}: 3σ = {3.0 * sigma * scale:g} {unit} is more than "
                          f"{what} ({tolerance * scale:g} {unit}); give at most {tolerance * scale / 3.0:.3g} {unit}")
