"""Tactile primitives and their sequencing: the skeleton every tactile skill is built from (seed A.1 III-A).

Seed A.1 decomposes any tactile skill into three primitives, each with its own policy
``(x_d, f_d)``:

* ``P1`` contact initiation between tool and work piece (:class:`ContactInitiation`);
* ``P2`` manipulation, a periodic motion with its force policy (:class:`PeriodicManipulation`);
* ``P3`` contact termination, which ends the interaction and decides success
  (:class:`ContactTermination`),

connected by transitions and blended so the reference stays continuous (A.1 IV, Algorithm 1).

**Primitive contract.** A primitive's ``run(state, ref)`` is a generator like a skill's, with one
difference: it writes its policy into ``ref`` — its own :class:`~tactile_skills.control.reference.Reference`,
a copy of the output reference at the moment it was entered — and ``yield``s an *event* (a
string naming a transition condition that holds this tick, or ``None``), receiving the next
:class:`~tactile_skills.robot.state.RobotState`. Events are conditions: a primitive raises its
event on every tick the condition holds, and it keeps producing a reference afterwards (the
outgoing primitive of a blend is still stepped). A primitive that returns has its last reference
held and its return value raised as its event from then on.

**Sequencing** (:class:`PrimitiveSequence`) is a transition table ``(primitive, event) → next``
whose targets are primitive names or the terminal outcomes :data:`SUCCESS` / :data:`FAILURE`.
Entering a primitive starts a blend of duration ``blend_time``: the output is
``(1 − b) ref_old + b ref_new`` over every reference field (pose, twist, acceleration, wrenches,
impedance), with the minimum-jerk weight ``b(t)`` (quaternions renormalised, and the terms of
the moving weight added to the translational twist and acceleration), so position, force and
stiffness change without steps. Events of the incoming primitive are acted on once its blend
is complete; an event without an entry in the table is ignored. Algorithm 1 of A.1 (polishing) is the table::

    (P1, contact)      → P2          # "if x_g = x then go to P2"
    (P2, contact_lost) → P1          # "if ρ_frc < 1 then go to P1"
    (P2, done)         → P3          # "if x = x_g then go to P3"
    (P3, done)         → SUCCESS     # "if x = x_g then return success"

with ``if ρ_imp < 1 then adapt Ω, ω`` inside ``P2`` (its learner is gated by ``1 − ρ_imp``).
The *parameter server* of Algorithm 1 line 2 is :class:`ParameterServer`: the goal ``x_g`` the
primitives hand each other, the desired force, and the controller's shaping values
``ρ_frc, ρ_imp`` (through :class:`ShapingSignals` — controller state on the robot side, not
simulator truth).

**Other skills in the same skeleton.** Levering a lid (seed A.7) — P1 touches the lid's edge
with the blade, P2 rocks the blade about the hinge with a periodic motion while pressing into
the gap, P3 retracts once the lid has popped (the force along the blade has dropped)::

    server = ParameterServer(shaping=controller, x_g=edge_estimate, f_d=8.0, normal=blade_axis)
    lever = PrimitiveSequence("levering", [
        ContactInitiation(server, approach_height=0.02, search_speed=0.005, contact_force=2.0),
        PeriodicManipulation(server, rocking_learner, axes=(0,), duration=6.0, inset=0.002),
        ContactTermination(server, retract_height=0.05),
    ], {("P1", "contact"): "P2", ("P2", "contact_lost"): "P3", ("P2", "done"): "P3",
        ("P1", "no_contact"): FAILURE, ("P3", "done"): SUCCESS})

Rocking, unscrewing (a periodic twist about the screw axis with an axial force) and
exploration (a periodic sweep with a light contact force, ``contact_lost`` → P1 to find the
surface again) swap only the manipulation primitive's motion and the table.

All vectors are in the base frame ``O``. The force policy is written into
``Reference.wrench_d`` with the task frame ``quat_task`` at identity, i.e. in ``O``: run the
primitives under :class:`~tactile_skills.control.ufic.UnifiedForceImpedance` with
``task_frame="reference"``.

**Tared forces.** A real arm's estimate ``O_F_ext_hat_K`` is off by a few newtons even in free
motion (:mod:`tactile_skills.robot.sensing`), so the primitives read every force relative to a
baseline :attr:`ParameterServer.tare` (:mod:`tactile_skills.skills.tare`) that
:class:`ContactInitiation` captures, still and in free air at the approach point, before it
searches for the surface: contact is detected, the force ``f_d`` regulated and the release in
``P3`` judged on the tared normal force ``(F̂ − F̂₀)·n``. The controller's force PID closes on the
raw estimate, so the force policy asks it for ``f_d + F̂₀·n`` (:meth:`ParameterServer.force_command`).
"""

from __future__ import annotations

import math
from collections.abc import Generator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.motion.interpolation import min_jerk
from tactile_skills.motion.teaching import PeriodicMotionLearner
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import move_to
from tactile_skills.skills.tare import WrenchTare, tare

SUCCESS = "success"
FAILURE = "failure"
TERMINAL = (SUCCESS, FAILURE)

#: A running primitive: yields the event raised this tick (or None), receives the next state.
PrimitiveRun = Generator[str | None, RobotState, str | None]
T = TypeVar("T")


class ShapingSignals(Protocol):
    """The shaping values a skill may read from its controller (e.g. ``UnifiedForceImpedance``)."""

    rho_imp: float
    rho_frc: float


@dataclass
class FixedShaping:
    """Constant shaping values, for a controller without shaping (or for tests)."""

    rho_imp: float = 1.0
    rho_frc: float = 1.0


class TactilePrimitive(Protocol):
    """A primitive under the contract of the module docstring."""

    @property
    def name(self) -> str: ...

    def run(self, state: RobotState, ref: Reference) -> PrimitiveRun: ...


def unit(vector: ArrayLike, name: str) -> FloatArray:
    """``vector`` ``(3,)`` normalised, else a one-line :class:`ConfigError`."""
    v = np.asarray(vector, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(v)) if v.size == 3 and np.all(np.isfinite(v)) else 0.0
    if norm < 1e-9:
        raise ConfigError(f"{name} must be a finite non-zero 3-vector, got {vector!r}")
    return v / norm


@dataclass
class ParameterServer:
    """Algorithm 1 line 2: what the primitives of one skill share.

    Attributes:
        shaping: the controller's ``ρ_imp``, ``ρ_frc``.
        x_g: the goal the primitives hand each other (m, ``O``): P1's contact goal, the contact
            point P1 felt, where P2's motion is (P1 follows it while P2 slows down after a
            contact loss), P3's retract point.
        v_g: the velocity of ``x_g`` (m/s, ``O``), zero unless P2 moves it.
        f_d: desired contact force along ``−normal`` (N, the force the robot exerts), ≥ 0.
        normal: unit surface normal (``O``), pointing away from the work piece.
        tare: the free-motion baseline of the wrench estimate ``wrench_ext_O`` that every force
            is read relative to (zero until :class:`ContactInitiation` captures it).
    """

    shaping: ShapingSignals
    x_g: FloatArray
    f_d: float = 0.0
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    v_g: FloatArray = field(default_factory=lambda: np.zeros(3))
    tare: WrenchTare = field(default_factory=WrenchTare)

    def __post_init__(self) -> None:
        x_g = np.asarray(self.x_g, dtype=float).reshape(-1)
        if x_g.size != 3 or not np.all(np.isfinite(x_g)):
            raise ConfigError(f"x_g must be a finite 3-vector (m), got {self.x_g!r}")
        if not (math.isfinite(self.f_d) and self.f_d >= 0.0):
            raise ConfigError(f"f_d must be a finite force >= 0 N, got {self.f_d!r}")
        self.x_g = x_g.copy()
        self.v_g = np.zeros(3)
        self.normal = unit(self.normal, "normal")

    def lateral_into(self, out: FloatArray, v: FloatArray) -> FloatArray:
        """The part of ``v`` ``(3,)`` orthogonal to the normal, into ``out``."""
        n = self.normal
        np.multiply(n, -float(np.dot(v, n)), out=out)
        out += v
        return out

    def normal_force(self, state: RobotState) -> float:
        """The estimated contact force the work piece exerts along ``normal``, relative to the
        tare (N, > 0 in contact)."""
        return float(np.dot(self.tare.wrench(state)[:3], self.normal))

    def force_command(self, f: float) -> float:
        """The command along ``−normal`` that makes the *tared* normal force ``f`` (N): the
        controller's force PID closes on the raw estimate, which reads ``F̂₀·n`` with no contact."""
        return f + float(np.dot(self.tare.baseline[:3], self.normal))

    def set_force_policy(self, ref: Reference, f_d: float) -> None:
        """``ref.wrench_d = −f_d n`` in ``O`` (task frame at identity); ``f_d`` is the command,
        see :meth:`force_command`."""
        ref.quat_task[:] = (1.0, 0.0, 0.0, 0.0)
        ref.wrench_d[:3] = self.normal
        ref.wrench_d[:3] *= -f_d
        ref.wrench_d[3:] = 0.0


def _drive(sub: SkillRun[T]) -> Generator[None, RobotState, T]:
    """Run a reference-yielding sub-skill (e.g. :func:`move_to`) inside a primitive, raising no event."""
    try:
        next(sub)
        while True:
            state = yield None
            sub.send(state)
    except StopIteration as done:
        return done.value


class ContactInitiation:
    """``P1``: bring the tool to the goal ``x_g``; with a force policy, until contact is felt.

    Free motion (``search=False``): a minimum-jerk move to ``x_g``; then ``reached``.
    Contact: a move to ``approach_height`` above ``x_g`` along ``normal`` (only when the reference
    is farther above it — re-entered after a contact loss, the search starts where the reference
    is), then a guarded search along ``−normal`` at ``search_speed`` with the force policy
    ``f_d`` already active, so force shaping ``ρ_frc`` brings the force in. The force policy is
    zero during the approach move and ramps (minimum jerk, ``force_ramp`` s) from what the
    primitive inherited to ``f_d`` when the search starts. After the approach move, still and in
    free air, it tares the wrench (``tare_settle`` s to settle, then the mean over ``tare_time``
    s into :attr:`ParameterServer.tare`); re-entered in contact, it keeps the earlier baseline.
    ``f_d`` and ``contact_force`` are tared normal forces. During the search the reference's
    position and velocity orthogonal to the normal are those of ``x_g``, ``v_g``: after a contact
    loss the manipulation primitive still moves the goal while its motion slows to a stop, so the
    two references agree and the blend between them is seamless. ``contact`` is raised
    when the estimated normal force reaches ``contact_force`` and ``ρ_frc = 1`` (the reference
    has caught up with the tool the surface holds: ``x = x_g``), and ``x_g`` becomes the contact
    point; from then on the reference sinks on at ``search_speed`` to ``inset`` below it and holds
    there. ``no_contact`` after ``max_search`` metres without contact.

    Args:
        server: the shared parameters.
        approach_height: height of the approach point above ``x_g`` (m).
        approach_speed: speed of the approach move (m/s).
        search_speed: speed of the guarded search (m/s).
        max_search: search length beyond the approach point (m).
        contact_force: normal force that counts as contact (N).
        search: False for free motion (no contact is sought).
        quat: TCP orientation during the approach (w, x, y, z); default: keep the reference's.
        force_ramp: duration of the force ramp at the start of the search (s).
        tare_time: how long the wrench is averaged for the tare (s); 0: no tare (raw forces).
        tare_settle: how long the arm is held still after the approach before the tare (s).
        inset: after contact the reference sinks on at ``search_speed`` to this depth below the
            contact point (m): the depth the next primitive presses from (P2's ``inset``).
    """

    name = "P1"

    def __init__(self, server: ParameterServer, approach_height: float = 0.03, approach_speed: float = 0.1,
                 search_speed: float = 0.01, max_search: float = 0.08, contact_force: float = 2.0,
                 search: bool = True, quat: ArrayLike | None = None, force_ramp: float = 0.3,
                 tare_time: float = 0.2, tare_settle: float = 0.3, inset: float = 0.0) -> None:
        if min(approach_height, max_search, contact_force, force_ramp, tare_time, tare_settle, inset) < 0.0 or min(
                approach_speed, search_speed) <= 0.0:
            raise ConfigError("P1 needs approach_height, max_search, contact_force, force_ramp, tare_time, "
                              "tare_settle, inset >= 0 and speeds > 0")
        self.server = server
        self.approach_height = float(approach_height)
        self.approach_speed = float(approach_speed)
        self.search_speed = float(search_speed)
        self.max_search = float(max_search)
        self.contact_force = float(contact_force)
        self.search = search
        self.quat = None if quat is None else np.asarray(quat, dtype=float)
        self.force_ramp = float(force_ramp)
        self.tare_time = float(tare_time)
        self.tare_settle = float(tare_settle)
        self.inset = float(inset)

    def run(self, state: RobotState, ref: Reference) -> PrimitiveRun:
        srv = self.server
        n = srv.normal
        if not self.search:
            srv.set_force_policy(ref, 0.0)
            state = yield from _drive(move_to(ref, state, srv.x_g, self.quat, speed=self.approach_speed))
            while True:
                state = yield "reached"
        f_start = -float(np.dot(ref.wrench_d[:3], n))
        above = srv.x_g + self.approach_height * n
        height = float(np.dot(ref.p_d - above, n))
        offset = float(np.linalg.norm(ref.p_d - above - height * n))
        if height > 1e-3 or (height > -1e-3 and offset > 1e-3):
            f_start = 0.0
            srv.set_force_policy(ref, 0.0)
            state = yield from _drive(move_to(ref, state, above, self.quat, speed=self.approach_speed))
            if self.tare_time > 0.0:
                state, _ = yield from _drive(tare(ref, state, self.tare_time, settle=self.tare_settle,
                                                  into=srv.tare, phase=None))
        start_height = float(np.dot(ref.p_d, n))
        f_command = srv.force_command(srv.f_d)
        lateral = np.zeros(3)
        t0 = state.t
        ref.twist_d[3:] = 0.0
        ref.accel_d[:] = 0.0
        travel = 0.0
        while travel < self.max_search + self.approach_height:
            if srv.normal_force(state) >= self.contact_force and srv.shaping.rho_frc >= 1.0:
                ref.twist_d[:] = 0.0
                srv.x_g[:] = state.p
                srv.v_g[:] = 0.0
                # The reference sinks on at the search speed to `inset` below the contact point:
                # the tool is still pressing into the surface, and a reference held above it would
                # let ρ_frc dip below 1 while the next primitive blends in.
                depth = float(np.dot(ref.p_d - srv.x_g, n)) + self.inset
                t_prev = state.t
                while True:
                    if depth > 0.0:
                        step = min(depth, self.search_speed * max(state.t - t_prev, 0.0))
                        depth -= step
                        ref.p_d -= np.multiply(n, step, out=lateral)
                        np.multiply(n, -self.search_speed if depth > 0.0 else 0.0, out=ref.twist_d[:3])
                    t_prev = state.t
                    state = yield "contact"
            ramp = min_jerk((state.t - t0) / self.force_ramp)[0] if self.force_ramp > 0.0 else 1.0
            srv.set_force_policy(ref, f_start + ramp * (f_command - f_start))
            travel = self.search_speed * (state.t - t0)
            np.multiply(n, start_height - travel, out=ref.p_d)
            ref.p_d += srv.lateral_into(lateral, srv.x_g)
            np.multiply(n, -self.search_speed, out=ref.twist_d[:3])
            ref.twist_d[:3] += srv.lateral_into(lateral, srv.v_g)
            state = yield None
        ref.twist_d[:] = 0.0
        return "no_contact"


class PeriodicManipulation:
    """``P2``: a periodic motion in the surface plane and a constant force along the normal.

    The motion of the coordinates ``axes`` (indices into ``O``'s x, y, z) comes from a
    :class:`~tactile_skills.motion.teaching.PeriodicMotionLearner` that learns from the measured
    TCP motion gated by ``1 − ρ_imp`` (Algorithm 1: "if ρ_imp < 1 then adapt Ω, ω"); the learner
    is started at its DMP's start on the first entry and continues where it stopped on re-entry,
    speeding up over ``ramp_time`` s each time, and slowing to a stop over ``stop_time`` s while it
    raises ``contact_lost`` (no polishing motion without contact). Until it raises ``done`` it
    keeps the goal ``x_g``, ``v_g`` of the parameter server on its motion (the components along
    ``axes``), which the contact-initiation primitive follows.
    Along the normal ``n`` (orthogonal to ``axes``) the reference holds ``x_g − inset·n`` —
    ``inset`` (m) inside the surface the contact point ``x_g`` lies on, so the force shaping of A.1
    eq. (9) reads ``ρ_frc = 1`` exactly while the surface holds the tool — and the force policy is
    ``f_d`` (tared, :meth:`ParameterServer.force_command`). If the surface rises (the reference
    lies more than ``4 inset`` deep), the reference
    follows it up — never down — with the time constant ``follow_time`` (s): a deep reference
    would store the energy ``½ K_n d²`` in the normal spring, which the stiffness shaping would
    read as a person's interaction. Events:
    ``contact_lost`` while ``ρ_frc < 1`` (only with ``contact=True``), ``done`` once the primitive
    has run ``duration`` seconds in total.
    """

    name = "P2"

    def __init__(self, server: ParameterServer, learner: PeriodicMotionLearner, axes: Sequence[int] = (0, 1),
                 duration: float = 20.0, inset: float = 0.002, contact: bool = True, ramp_time: float = 0.5,
                 stop_time: float = 0.3, follow_time: float = 0.5) -> None:
        if len(axes) != learner.dmp.n_dims or any(a not in (0, 1, 2) for a in axes) or len(set(axes)) != len(axes):
            raise ConfigError(f"axes must be {learner.dmp.n_dims} distinct indices of x, y, z, got {tuple(axes)}")
        if not duration > 0.0 or inset < 0.0 or min(ramp_time, stop_time) < 0.0 or not follow_time > 0.0:
            raise ConfigError(f"P2 needs duration > 0 s, inset >= 0 m, ramp_time, stop_time >= 0 s, follow_time > 0 s, "
                              f"got {duration}, {inset}, {ramp_time}, {stop_time}, {follow_time}")
        if float(np.abs(server.normal[list(axes)]).max()) > 1e-9:
            raise ConfigError(f"the normal {server.normal} must be orthogonal to the motion axes {tuple(axes)}")
        self.server = server
        self.learner = learner
        self.axes = np.asarray(axes, dtype=int)
        self.duration = float(duration)
        self.inset = float(inset)
        self.contact = contact
        self.ramp_time = float(ramp_time)
        self.stop_time = float(stop_time)
        self.follow_time = float(follow_time)
        self.elapsed = 0.0
        self.started = False
        self._x = np.zeros(len(axes))
        self._dx = np.zeros(len(axes))

    def run(self, state: RobotState, ref: Reference) -> PrimitiveRun:
        srv = self.server
        learner = self.learner
        axes = self.axes
        if not self.started:
            learner.begin(ramp_time=self.ramp_time)
            self.started = True
        else:
            learner.ramp(1.0, self.ramp_time)
        n = srv.normal
        inset = self.inset if self.contact else 0.0
        srv.set_force_policy(ref, srv.force_command(srv.f_d) if self.contact else 0.0)
        ref.p_d[:] = srv.x_g - inset * n
        ref.p_d[axes] = learner.dmp.x
        ref.twist_d[:] = 0.0
        ref.accel_d[:] = 0.0
        height = float(np.dot(ref.p_d, n))
        t_prev = state.t
        event = None
        try:
            while True:
                dt = state.t - t_prev
                t_prev = state.t
                if dt > 0.0:
                    self.elapsed += dt
                    np.take(state.p, axes, out=self._x)
                    np.take(state.twist, axes, out=self._dx)
                    x_d, dx_d, ddx_d = learner.step(self._x, self._dx, srv.shaping.rho_imp, dt)
                    ref.p_d[axes] = x_d
                    ref.twist_d[axes] = dx_d
                    ref.accel_d[axes] = ddx_d
                    surface = float(np.dot(state.p, n)) - inset
                    if self.contact and surface - height > 3.0 * inset:
                        height += (surface - height) * min(dt / self.follow_time, 1.0)
                        ref.p_d += (height - float(np.dot(ref.p_d, n))) * n
                if event != "done":
                    np.take(ref.p_d, axes, out=self._x)
                    srv.x_g[axes] = self._x
                    np.take(ref.twist_d, axes, out=self._dx)
                    srv.v_g[axes] = self._dx
                event = None
                lost = self.contact and srv.shaping.rho_frc < 1.0
                if lost != (learner.ramp_target == 0.0):
                    learner.ramp(0.0 if lost else 1.0, self.stop_time if lost else self.ramp_time)
                if lost:
                    event = "contact_lost"
                elif self.elapsed >= self.duration:
                    event = "done"
                state = yield event
        finally:
            srv.v_g[:] = 0.0


class ContactTermination:
    """``P3``: release the force and retract ``retract_height`` along the normal to ``x_g``; ``done`` there.

    ``done`` is raised once the reference has arrived and the estimated normal force, relative to
    the tare, is below ``release_force`` (N): the contact is over and the skill can report success.
    """

    name = "P3"

    def __init__(self, server: ParameterServer, retract_height: float = 0.05, speed: float = 0.05,
                 release_force: float = 1.0) -> None:
        if retract_height < 0.0 or speed <= 0.0 or release_force <= 0.0:
            raise ConfigError("P3 needs retract_height >= 0 m, speed > 0 m/s and release_force > 0 N")
        self.server = server
        self.retract_height = float(retract_height)
        self.speed = float(speed)
        self.release_force = float(release_force)

    def run(self, state: RobotState, ref: Reference) -> PrimitiveRun:
        srv = self.server
        srv.set_force_policy(ref, 0.0)
        srv.x_g[:] = ref.p_d + self.retract_height * srv.normal
        state = yield from _drive(move_to(ref, state, srv.x_g, speed=self.speed))
        while abs(srv.normal_force(state)) >= self.release_force:
            state = yield None
        return "done"


@dataclass
class SequenceResult:
    """How a sequence ended.

    Attributes:
        outcome: :data:`SUCCESS` or :data:`FAILURE`.
        event: the event that ended it (e.g. ``done``, ``no_contact``).
        visits: ``(robot time (s), primitive name)`` of every entry, in order.
    """

    outcome: str
    event: str
    visits: list[tuple[float, str]]

    @property
    def success(self) -> bool:
        return self.outcome == SUCCESS


class PrimitiveSequence:
    """A :class:`~tactile_skills.skills.base.Skill` running primitives by a transition table with blending.

    Args:
        name: the skill's name.
        primitives: the primitives (names unique); the first is entered first unless ``start`` says.
        transitions: ``(primitive name, event) → primitive name | SUCCESS | FAILURE``.
        blend_time: duration of the blend into a newly entered primitive (s), ≥ 0.
        start: name of the first primitive.
        stiffness: ``K_max`` of the initial reference (default: the seed's, A.2 Table I); the
            primitives inherit it.

    The recorded phase label is the active primitive's name. ``signals``: the index of the
    active primitive (in ``primitives``) and the blend weight ``b``.
    """

    signal_names = ("primitive", "blend")

    def __init__(self, name: str, primitives: Sequence[TactilePrimitive], transitions: Mapping[tuple[str, str], str],
                 blend_time: float = 0.3, start: str | None = None, stiffness: ArrayLike | None = None) -> None:
        names = [p.name for p in primitives]
        if not names or len(set(names)) != len(names):
            raise ConfigError(f"a sequence needs primitives with unique names, got {names}")
        for (source, event), target in transitions.items():
            if source not in names or (target not in names and target not in TERMINAL):
                raise ConfigError(f"transition ({source!r}, {event!r}) -> {target!r} names an unknown primitive; "
                                  f"known: {', '.join(names)}, {SUCCESS}, {FAILURE}")
            if source == target:
                raise ConfigError(f"transition ({source!r}, {event!r}) leads back to {source!r}; a primitive "
                                  "handles its own events")
        if not (math.isfinite(blend_time) and blend_time >= 0.0):
            raise ConfigError(f"blend_time must be >= 0 s, got {blend_time}")
        self.name = name
        self.primitives = {p.name: p for p in primitives}
        self.order = names
        self.transitions = dict(transitions)
        self.blend_time = float(blend_time)
        self.start = names[0] if start is None else start
        if self.start not in self.primitives:
            raise ConfigError(f"start primitive {self.start!r} is not one of {', '.join(names)}")
        self.stiffness = None if stiffness is None else np.asarray(stiffness, dtype=float).reshape(6)
        self.signals = np.zeros(2)
        self.active = self.start
        self._dp = np.zeros(3)

    def _blend(self, out: Reference, old: Reference, new: Reference, u: float) -> float:
        """``out = (1 − b) old + b new`` with ``b = s(u)`` (minimum jerk); return ``b``.

        The translational twist and acceleration get the terms of the moving weight,
        ``ḃ Δp`` and ``b̈ Δp + 2 ḃ Δv``, so the blended position, velocity and acceleration are
        consistent (the feed-forward matches the motion the reference makes).
        """
        b, ds, dds = min_jerk(u)
        buf = out.packed
        np.subtract(new.packed, old.packed, out=buf)
        buf *= b
        buf += old.packed
        for q in (out.quat_d, out.quat_task):
            q /= math.sqrt(float(np.dot(q, q)))
        db = ds / self.blend_time
        ddb = dds / (self.blend_time * self.blend_time)
        dp = self._dp
        np.subtract(new.p_d, old.p_d, out=dp)
        out.twist_d[:3] += db * dp
        out.accel_d[:3] += ddb * dp
        np.subtract(new.twist_d[:3], old.twist_d[:3], out=dp)
        out.accel_d[:3] += 2.0 * db * dp
        return b

    def run(self, state: RobotState) -> SkillRun[SequenceResult]:
        out = Reference.hold(state, self.stiffness, phase=self.start)
        refs = {name: out.copy() for name in self.order}
        visits: list[tuple[float, str]] = [(state.t, self.start)]
        active = self.start
        gen, event = _enter(self.primitives[active], state, refs[active])
        old: tuple[PrimitiveRun | None, Reference] | None = None
        t_enter = state.t
        try:
            while True:
                u = 1.0 if old is None or self.blend_time == 0.0 else (state.t - t_enter) / self.blend_time
                b = 1.0
                if old is not None and u < 1.0:
                    b = self._blend(out, old[1], refs[active], u)
                else:
                    if old is not None and old[0] is not None:
                        old[0].close()
                    old = None
                    out.packed[:] = refs[active].packed
                out.phase = active
                self.active = active
                self.signals[0] = self.order.index(active)
                self.signals[1] = b
                state = yield out
                if old is not None and old[0] is not None:
                    old = (_advance(old[0], state)[0], old[1])
                if gen is not None:
                    gen, event = _advance(gen, state)
                target = None if old is not None or event is None else self.transitions.get((active, event))
                if target in TERMINAL:
                    return SequenceResult(str(target), str(event), visits)
                if target is not None:
                    refs[target].packed[:] = out.packed
                    old = (gen, refs[active])
                    active = target
                    visits.append((state.t, active))
                    t_enter = state.t
                    gen, event = _enter(self.primitives[active], state, refs[active])
        finally:
            if gen is not None:
                gen.close()
            if old is not None and old[0] is not None:
                old[0].close()


def _enter(primitive: TactilePrimitive, state: RobotState, ref: Reference) -> tuple[PrimitiveRun | None, str | None]:
    """Start a primitive: ``(gen, first event)``, or ``(None, event)`` if it returned at once."""
    gen = primitive.run(state, ref)
    try:
        return gen, next(gen)
    except StopIteration as done:
        return None, done.value


def _advance(gen: PrimitiveRun, state: RobotState) -> tuple[PrimitiveRun | None, str | None]:
    """Send ``state`` to a running primitive: ``(gen, event)``, or ``(None, final event)`` once it returned."""
    try:
        return gen, gen.send(state)
    except StopIteration as done:
        return None, done.value
