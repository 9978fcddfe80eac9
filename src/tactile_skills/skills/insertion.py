"""Peg-in-hole insertion as the contact-initiation primitive of seed A.2 (Experiments 1–3).

From the estimated hole pose the skill moves the peg tip ``start_height`` above the hole's mouth
and then follows one of two strategies.

``seed`` — the insertion phase of seed A.2, for ``duration`` seconds:

* the reference descends along −z at ``ẋ_z`` = 2 mm/s (seed A.2 Table I) from the start pose,
  without an end condition — the seed compares how each controller behaves at the bottom;
* the wiggle feed-forward ``f_ff = [0, a cos(2π ω t), 0, 0, 0, 0]``, ``a = −3`` N, ``ω = 3`` Hz
  (A.2 eq. (20)), acts along ``wiggle_axis`` (default y of ``O``);
* the desired force ``f_d^ee = [0, 0, 10, 0, 0, 0]`` (robot on the environment, TCP frame, whose
  z axis points into the hole) is handed to force-controlled laws;
* the expected contact surface is ``δ_pc`` below the start (A.2 eq. (21)).

The seed relies on this alone to correct a displaced start (Experiment 2: "using the momentum
caused by the feed-forward force, the robot moves towards the hole compliantly"; the wiggle must
point toward the hole). In simulation it does not: a flat peg pressed on the surface finds the
hole only when its centre comes within ≈ 0.45 mm of the hole axis (then the end face fits inside
the 0.5 mm chamfer and drops), the symmetric wiggle carries the peg no net distance, and a
compliant arm (``K = ρ_imp K_max``, ``D ∝ √K``) drifts instead. ``search`` is our addition, for
a start whose direction to the hole is unknown; it keeps the seed's controller and equations.

``search`` — tactile touch probing, then the seed's insertion. Sliding the pressed peg over the
surface is no good search in simulation: with μ = 0.6 the dragged peg chatters (it hops at ~27 Hz
with estimated force peaks of 6–18 N at 5–10 mm/s) and catches the hole only within ±0.3 mm of
its path in most directions. The search therefore never slides; it *touches*: lift the peg's
lowest point ``hover`` above the top, move, lower under pure impedance (the reference
``touch_lead`` below the tip: the spring against the damping sets ~4 mm/s) until the estimated
normal force exceeds ``contact_force``, and read the height of the lowest point of the end face
from the measured TCP pose, ``z_low = p_z − r √(R₂₀² + R₂₁²)`` (``r`` the peg radius). The top
of the block is flat, so a touch that stops in contact ``drop_*`` below the highest touch so far
has met the chamfer. A touch that falls ``probe_depth`` without contact counts as no find: past
an edge of the block it falls freely too, while near the hole the chamfer stops it (measured
drops in contact 0.17–0.76 mm); only the first touch takes a fall for the bore:

1. *first touch*, peg upright at the estimate: if it travels ``first_touch_range`` below the
   estimated mouth without contact, the peg is in the hole — insert. Whether it stopped on the
   chamfer is known only once three more touches have measured the top;
2. *coarse touches* with the peg tilted by ``tilt_deg`` (its rim's lowest point toward
   ``tilt_direction_deg``): the tilted rim meets the chamfer over a far larger area than the flat
   face (measured for this peg and hole at 20°: a drop ≥ 0.04 mm while the hole axis lies in an
   ellipse ``capture_center`` ahead of the TCP along the tilt direction, semi-axes
   ``capture_along`` × ``capture_across`` ≈ 1.8 × 1.3 mm; the flat face: a disc of 0.45 mm). The
   touches tile the disc of ``radius`` around the estimate with that ellipse shrunk by
   ``coverage`` (:func:`ellipse_lattice`), visited outward so that the search time grows with the
   distance to the hole (≈ 0.3 s per touch, one touch per 4.4 mm²), not with ``radius``;
3. *fine touches* with the peg upright, tiling the capture ellipse of the positive coarse touch
   with the flat capture disc (``flat_capture``). A dropping touch counts only if four touches
   ``verify_offset`` away toward ±x, ±y all meet the top: a peg overhanging an edge of the block
   drops on its corner as on the chamfer, and beyond an edge there is no top. Back to the coarse
   touches if none counts;
4. *insert*: from the positive flat touch (the end face on the chamfer, its centre within
   ``flat_capture`` of the axis) the seed's insertion — the reference descending at 2 mm/s from
   the tip, the wiggle along ``wiggle_axis`` (the seed's y: the search is told no direction) —
   for ``insert_duration`` s, with ``f_d = insert_force`` (ramped in with the wiggle over
   ``force_ramp``) and the rotational stiffness ``insert_rotational_stiffness`` (see
   :class:`TouchSearchConfig` for why not Table I's). The chamfer centres the peg against the lateral impedance; at the
   bottom the seed's impedance shaping makes the arm compliant and it stops.

During the touches force control is shaped off by placing the expected contact ``x_c`` far below
the tool (``ρ_pc = 0``, A.2 eq. (13)): a touch is an impedance-controlled guarded move whose
short, weak contact (``S = |f_extᵀ x̃|`` ≲ 0.3 N·mm < ``S_t``) keeps the stiffness at ``K_max``,
so the controller does not re-anchor and the touches land where the skill puts them. The lifts
are slow (``lift_speed``): tearing the peg off the contact faster shows as a 10 N force spike.

Along the way the skill reports, from the robot's own measurements only, its travel below the
start (``start_height`` above the mouth: the estimate for ``seed``, the measured surface for
``search``), whether it came to rest at the depth of the hole (the seed's success criterion:
20 mm travel and ~0 velocity), and when.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, PositiveFloat

from tactile_skills.config import Config
from tactile_skills.control.reference import SEED_STIFFNESS, Reference
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, as_quat, quat_multiply
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to
from tactile_skills.skills.press import DOWN

SEED_DESCENT_SPEED = 0.002
SEED_WIGGLE_AMPLITUDE = -3.0
SEED_WIGGLE_FREQUENCY = 3.0
SEED_DESIRED_FORCE = 10.0
STRATEGIES = ("seed", "search")
Strategy = Literal["seed", "search"]


class TouchSearchConfig(Config):
    """Parameters of the ``search`` strategy (module docstring); lengths in m, angles in degrees.

    The capture parameters are measured for the scene of seed A.2 (Ø 3 mm peg, 0.1 mm clearance,
    0.5 mm chamfer) with the default tilt; another peg or hole needs them measured again.

    Attributes:
        radius: radius of the searched disc around the estimated hole axis.
        tilt_deg: tilt of the peg during the coarse touches.
        tilt_direction_deg: direction (in the xy plane of ``O``) of the tilted rim's lowest point.
        capture_center: centre of the coarse capture ellipse ahead of the TCP along the tilt direction.
        capture_along: its semi-axis along the tilt direction.
        capture_across: its semi-axis across the tilt direction.
        flat_capture: radius of the flat peg's capture disc around its TCP.
        coverage: shrink factor of the capture shapes when tiling (margin for their edges), in (0, 1].
        hover: height of the lowest point above the surface for the moves between touches.
        turn_clearance: height of the lowest point above the surface while the peg tilts.
        touch_lead: how far the reference leads the tip down during a touch: the spring ``K_z ·
            touch_lead`` against the damping sets the approach speed (≈ 4 mm/s) and bounds the
            force at impact; it must exceed ``contact_force / K_z``.
        move_speed: peak speed of the moves between touches (m/s).
        lift_speed: peak speed of the lift off the surface after a touch (m/s): a faster lift tears
            the peg off the contact with an estimated force spike of over 10 N.
        turn_speed: peak angular speed when the peg tilts or rights itself (rad/s).
        contact_force: estimated normal force that ends a touch (N).
        drop_tilted: drop of a tilted touch below the surface that counts as the hole.
        drop_flat: drop of a flat touch below the surface that counts as the hole.
        probe_depth: how far below the surface a touch may go; a touch that falls this far without
            contact is no find (off an edge of the top, or rarely straight into the bore).
        first_touch_range: how far below the estimated mouth the first touch may go.
        verify_offset: distance from a dropping flat touch of the four touches that check that the top
            surrounds it (:meth:`PegInsertion._surrounded`): beyond the chamfer's outer rim (2.05 mm)
            plus the peg radius (1.5 mm) plus ``flat_capture``, so that around the hole they land on
            the top.
        insert_duration: length of the insertion after the hole was found (s).
        insert_force: ``f_d,z`` of the insertion (N), Table I: 10 N. The randomised starts tilt the peg
            up to 0.5° against a fit that allows 0.29° (0.1 mm over 20 mm): the peg wedges in the
            bore, the force control winds up and the peg stick-slips; with 10 N the estimated force
            peaks at 17–28 N (13.5 N already at the bottom, where the reference keeps pressing).
            5 N inserts every tested start with peaks ≤ 12.4 N.
        insert_rotational_stiffness: rotational stiffness of the insertion (N·m/rad), Table I: 150.
            At 150 the bore must exert ~1.3 N·m to straighten a peg tilted by 0.5°, i.e. wall forces
            of ~130 N over a 10 mm lever; 5 N·m/rad lets the bore align the peg.
        force_ramp: time over which the insertion ramps ``f_d`` and the wiggle in (s): it starts in
            contact, where ``ρ_pc = 1`` already, and a step of ``f_d`` makes the PID push ``3 f_d``
            (``f_d + K_p (f_d − 0)``) the moment the peg slips off the chamfer into the bore.
    """

    radius: PositiveFloat = Field(0.025, le=0.1)
    tilt_deg: float = Field(20.0, gt=0.0, le=45.0)
    tilt_direction_deg: float = 0.0
    capture_center: float = Field(0.0013, ge=0.0, le=0.01)
    capture_along: PositiveFloat = Field(0.0018, le=0.01)
    capture_across: PositiveFloat = Field(0.0013, le=0.01)
    flat_capture: PositiveFloat = Field(0.00045, le=0.005)
    coverage: float = Field(0.85, gt=0.0, le=1.0)
    hover: PositiveFloat = Field(0.0003, le=0.005)
    turn_clearance: PositiveFloat = Field(0.0015, le=0.01)
    touch_lead: PositiveFloat = Field(0.0006, le=0.005)
    move_speed: PositiveFloat = Field(0.03, le=0.2)
    lift_speed: PositiveFloat = Field(0.01, le=0.2)
    turn_speed: PositiveFloat = Field(0.4, le=5.0)
    contact_force: PositiveFloat = Field(0.4, le=5.0)
    drop_tilted: PositiveFloat = Field(4e-5, le=0.002)
    drop_flat: PositiveFloat = Field(6e-5, le=0.002)
    probe_depth: PositiveFloat = Field(0.0015, le=0.01)
    first_touch_range: PositiveFloat = Field(0.003, le=0.02)
    verify_offset: PositiveFloat = Field(0.0045, le=0.02)
    insert_duration: PositiveFloat = Field(15.0, le=120.0)
    insert_force: PositiveFloat = Field(5.0, le=30.0)
    insert_rotational_stiffness: float = Field(5.0, ge=0.0, le=1000.0)
    force_ramp: float = Field(0.5, ge=0.0, le=10.0)


@dataclass
class InsertionResult:
    """What the skill measured (robot sensing only).

    Attributes:
        max_travel: largest descent below the start pose (m).
        bottom_time: robot time from the start of insertion until it first rested at depth (s), or NaN.
        rested_at_depth: whether the peg came to rest ≥ ``depth − tolerance`` below the start and
            never went more than ``depth + tolerance`` below it (deeper than the hole: not the hole,
            e.g. the peg slid off an edge of the block).
        touches: number of touches of the search (0 for ``seed``).
        found: whether the search found the hole (always True for ``seed``).
        search_time: robot time spent searching (s).
    """

    max_travel: float
    bottom_time: float
    rested_at_depth: bool
    touches: int = 0
    found: bool = True
    search_time: float = 0.0


def ellipse_lattice(radius: float, along: float, across: float, direction: float) -> FloatArray:
    """Points whose ellipses (semi-axes ``along`` × ``across``, the first along ``direction``) cover the
    disc of ``radius`` about the origin, in the order of an outward spiral; ``(n, 2)`` in m.

    The lattice is the hexagonal covering of unit circles (rows ``1.5`` apart, points ``√3`` apart
    along a row, alternate rows shifted by half) stretched by the semi-axes, so every point of the
    plane lies inside the ellipse of some lattice point. Points whose ellipse cannot reach the disc
    are dropped; the rest are visited annulus by annulus (width ``√3 · along``, the wider spacing),
    counter-clockwise within each, so that consecutive points are neighbours and the touches reach
    distance ``d`` after about the number of points within ``d``.
    """
    if radius <= 0 or along <= 0 or across <= 0:
        raise ConfigError("ellipse_lattice needs radius, along and across > 0")
    da, db = math.sqrt(3.0) * along, 1.5 * across
    reach = radius + max(along, across)
    rows = math.ceil(reach / db) + 1
    cols = math.ceil(reach / da) + 1
    j, i = np.meshgrid(np.arange(-rows, rows + 1), np.arange(-cols, cols + 1), indexing="ij")
    a = (i + 0.5 * (j % 2)) * da
    b = j * db
    c, s = math.cos(direction), math.sin(direction)
    pts = np.column_stack([(a * c - b * s).ravel(), (a * s + b * c).ravel()])
    r = np.linalg.norm(pts, axis=1)
    pts, r = pts[r <= reach], r[r <= reach]
    theta = np.mod(np.arctan2(pts[:, 1], pts[:, 0]), 2.0 * math.pi)
    annulus = np.floor(r / max(da, db))
    return np.asarray(pts[np.lexsort((theta, annulus))])


def lowest_point_height(state: RobotState, peg_radius: float) -> float:
    """Height in ``O`` of the lowest point of the peg's end face (m): ``p_z − r √(R₂₀² + R₂₁²)``."""
    R = state.R
    return float(state.p[2]) - peg_radius * math.hypot(float(R[2, 0]), float(R[2, 1]))


class PegInsertion:
    """The insertion phase of seed A.2 and the touch search, see the module docstring.

    Args:
        hole: estimated hole mouth position in ``O`` (m).
        depth: expected insertion depth (m), 20 mm in the seed.
        start_height: start of the peg tip above the mouth (m), 2 mm in the seed.
        duration: length of the insertion phase (s) for ``seed``; for ``search`` the longest the
            search may take before the skill gives up.
        stiffness: ``K_max`` of the reference during insertion (seed Table I).
        descent_speed: ``ẋ_z`` (m/s).
        wiggle_amplitude: ``a`` (N); 0 disables the wiggle.
        wiggle_frequency: ``ω`` (Hz).
        wiggle_axis: unit direction of the wiggle in ``O``.
        force: desired contact force ``f_d,z`` (N).
        delta_pc: distance of the expected contact surface below the start (m).
        quat: TCP orientation (default: pointing down).
        rest_speed: speed below which the peg counts as resting (m/s).
        depth_tolerance: how close to ``depth`` counts as the bottom (m).
        strategy: ``seed`` or ``search`` (module docstring).
        search: parameters of the ``search`` strategy.
        peg_radius: radius of the peg's end face (m), for the lowest-point height of a touch.
    """

    name = "peg_insertion"
    signal_names = ("travel", "wiggle", "touches", "drop")

    def __init__(self, hole: ArrayLike, depth: float = 0.02, start_height: float = 0.002, duration: float = 20.0,
                 stiffness: ArrayLike = SEED_STIFFNESS, descent_speed: float = SEED_DESCENT_SPEED,
                 wiggle_amplitude: float = SEED_WIGGLE_AMPLITUDE, wiggle_frequency: float = SEED_WIGGLE_FREQUENCY,
                 wiggle_axis: ArrayLike = (0.0, 1.0, 0.0), force: float = SEED_DESIRED_FORCE,
                 delta_pc: float = 0.002, quat: ArrayLike = DOWN, rest_speed: float = 0.001,
                 depth_tolerance: float = 0.001, strategy: str = "seed", search: TouchSearchConfig | None = None,
                 peg_radius: float = 0.0015) -> None:
        if depth <= 0 or start_height < 0 or duration <= 0 or descent_speed <= 0 or peg_radius <= 0:
            raise ConfigError("depth, duration, descent_speed and peg_radius must be > 0 and start_height >= 0")
        if strategy not in STRATEGIES:
            raise ConfigError(f"unknown insertion strategy {strategy!r}; known: {', '.join(STRATEGIES)}")
        axis = np.asarray(wiggle_axis, dtype=float)
        if not math.isclose(float(np.linalg.norm(axis)), 1.0, rel_tol=1e-6):
            raise ConfigError(f"wiggle_axis must be a unit vector, got {axis}")
        self.hole = np.asarray(hole, dtype=float).reshape(3)
        self.depth = depth
        self.start_height = start_height
        self.duration = duration
        self.stiffness = np.asarray(stiffness, dtype=float).reshape(6)
        self.descent_speed = descent_speed
        self.wiggle_amplitude = wiggle_amplitude
        self.wiggle_frequency = wiggle_frequency
        self.wiggle_axis = axis
        self.force = force
        self.delta_pc = delta_pc
        self.quat = as_quat(quat)
        self.rest_speed = rest_speed
        self.depth_tolerance = depth_tolerance
        self.strategy: Strategy = "search" if strategy == "search" else "seed"
        self.search = search or TouchSearchConfig()
        self.peg_radius = peg_radius
        cfg = self.search
        if self.strategy == "search" and cfg.contact_force >= self.stiffness[2] * cfg.touch_lead:
            raise ConfigError(f"search.contact_force {cfg.contact_force} N is out of reach of the touch spring "
                              f"K_z · touch_lead = {self.stiffness[2] * cfg.touch_lead:.3g} N")
        self.signals = np.zeros(len(self.signal_names))
        self._touches = 0
        self._highest = -math.inf
        #: how much lower the tilted peg's lowest point lies than the upright one's (m).
        self._tilt_lift = peg_radius * math.sin(math.radians(cfg.tilt_deg))
        direction = math.radians(cfg.tilt_direction_deg)
        self._tilt_dir = np.array([math.cos(direction), math.sin(direction)])
        # Tilt about the horizontal axis across the tilt direction so the rim's lowest point lies along it.
        half = math.radians(cfg.tilt_deg) / 2.0
        across = np.array([-math.sin(direction), math.cos(direction), 0.0])
        self.tilted_quat = quat_multiply(np.r_[math.cos(half), math.sin(half) * across], self.quat)
        #: hole-axis candidates of the coarse touches, relative to the estimate, ``(n, 2)`` (m).
        self.coarse_lattice = ellipse_lattice(cfg.radius, cfg.coverage * cfg.capture_along,
                                              cfg.coverage * cfg.capture_across, direction)

    def run(self, state: RobotState) -> SkillRun[InsertionResult]:
        ref = Reference.hold(state, phase="approach")
        start = self.hole + np.array([0.0, 0.0, self.start_height])
        state = yield from move_to(ref, state, start + np.array([0.0, 0.0, 0.03]), self.quat, speed=0.1)
        state = yield from move_to(ref, state, start, self.quat, speed=0.02)
        state = yield from hold(ref, state, 0.5)
        ref.stiffness = self.stiffness
        if self.strategy == "seed":
            return (yield from self._insert(ref, state, start, self.duration, self.force))
        t_search = state.t
        state, mouth = yield from self._search(ref, state, t_search)
        search_time = state.t - t_search
        if mouth is None:
            return InsertionResult(0.0, math.nan, False, self._touches, False, search_time)
        cfg = self.search
        ref.stiffness[3:] = cfg.insert_rotational_stiffness
        result = yield from self._insert(ref, state, mouth + np.array([0.0, 0.0, self.start_height]),
                                         cfg.insert_duration, cfg.insert_force, from_tip=True, ramp=cfg.force_ramp)
        result.touches, result.search_time = self._touches, search_time
        return result

    # --- seed insertion ------------------------------------------------------------------

    def _insert(self, ref: Reference, state: RobotState, start: FloatArray, duration: float, force: float,
                from_tip: bool = False, ramp: float = 0.0) -> SkillRun[InsertionResult]:
        """The seed's insertion phase with ``f_d,z = force``; the reference descends from ``start`` (or from the tip).

        ``start`` is ``start_height`` above the mouth: travel is measured from it. ``f_d`` and the
        wiggle amplitude rise linearly over the first ``ramp`` seconds (0: the seed's step).
        """
        ref.phase = "insert"
        ref.wrench_d[:] = 0.0
        ref.p_contact = start - np.array([0.0, 0.0, self.delta_pc])
        ref.twist_d[:] = 0.0
        ref.accel_d[:] = 0.0
        ref.twist_d[2] = -self.descent_speed
        z_top = float(state.p[2]) if from_tip else float(start[2])
        z0 = float(start[2])
        t0 = state.t
        max_travel = 0.0
        bottom_time = math.nan
        bottom_travel = self.depth + self.start_height - self.depth_tolerance
        too_deep = self.depth + self.start_height + self.depth_tolerance
        two_pi_w = 2.0 * math.pi * self.wiggle_frequency
        wiggle: FloatArray = np.zeros(3)
        while state.t - t0 < duration:
            t = state.t - t0
            scale = min(1.0, t / ramp) if ramp > 0.0 else 1.0
            ref.wrench_d[2] = scale * force
            ref.p_d[2] = z_top - self.descent_speed * t
            np.multiply(self.wiggle_axis, scale * self.wiggle_amplitude * math.cos(two_pi_w * t), out=wiggle)
            ref.wrench_ff[:3] = wiggle
            travel = z0 - float(state.p[2])
            max_travel = max(max_travel, travel)
            if math.isnan(bottom_time) and travel >= bottom_travel and abs(float(state.twist[2])) < self.rest_speed:
                bottom_time = t
            self.signals[0] = travel
            self.signals[1] = float(np.dot(wiggle, self.wiggle_axis))
            state = yield ref
        rested = not math.isnan(bottom_time) and max_travel <= too_deep
        return InsertionResult(max_travel, bottom_time if rested else math.nan, rested)

    # --- touch search --------------------------------------------------------------------

    def _search(self, ref: Reference, state: RobotState,
                t_start: float) -> SkillRun[tuple[RobotState, FloatArray | None]]:
        """Touch probing (module docstring); returns ``(state, mouth)``, ``mouth`` ``None`` if not found.

        ``mouth`` is where the insertion starts: the positive flat touch's TCP at the height of the
        top (the estimated height if the first touch went straight into the hole).
        """
        cfg = self.search
        ref.phase = "search"
        ref.wrench_d[:] = 0.0
        self._touches = 0
        self._highest = -math.inf
        center = self.hole[:2]
        state, z_first, contacted = yield from self._touch(ref, state, center, self.quat, None,
                                                           float(self.hole[2]) - cfg.first_touch_range)
        if not contacted:
            return state, np.r_[state.p[:2], self.hole[2]]
        ahead = cfg.capture_center * self._tilt_dir
        found_at: FloatArray | None = None
        upright = True
        for candidate in self.coarse_lattice:
            if state.t - t_start > self.duration:
                break
            if upright:  # clear the top before the peg tilts
                state = yield from self._lift_to(ref, state, self._highest + self._tilt_lift + cfg.turn_clearance)
                upright = False
            tcp = center + candidate - ahead
            state, z, contacted = yield from self._touch(ref, state, tcp, self.tilted_quat, self._highest,
                                                         self._highest - cfg.probe_depth)
            if self._touches == 4 and self._highest - z_first >= cfg.drop_flat:
                # With the top's height known from three more touches, the first was on the chamfer.
                state, found_at = yield from self._fine(ref, state, center, cfg.flat_capture, cfg.flat_capture)
                upright = True
            if found_at is None and contacted and self._highest - z >= cfg.drop_tilted:
                state, found_at = yield from self._fine(ref, state, tcp + ahead, cfg.capture_along,
                                                        cfg.capture_across)
                upright = True
            if found_at is not None:
                return state, np.r_[found_at, self._highest]
        return state, None

    def _fine(self, ref: Reference, state: RobotState, around: FloatArray, along: float,
              across: float) -> SkillRun[tuple[RobotState, FloatArray | None]]:
        """Upright touches tiling the ellipse about ``around`` (semi-axes ``along`` the tilt direction
        and ``across`` it) with the flat capture disc; returns the state and the TCP of the first touch
        that dropped once a dropping touch was found surrounded by the top (:meth:`_surrounded`), the
        peg resting on it, or ``None``."""
        cfg = self.search
        state = yield from self._lift_to(ref, state, self._highest + self._tilt_lift + cfg.turn_clearance)
        disc = cfg.coverage * cfg.flat_capture
        pts = ellipse_lattice(max(along, across), disc, disc, 0.0)
        u = pts @ self._tilt_dir
        v = pts @ np.array([-self._tilt_dir[1], self._tilt_dir[0]])
        verified = False
        for offset in pts[(u / (along + disc)) ** 2 + (v / (across + disc)) ** 2 <= 1.0]:
            tcp = around + offset
            state, z, contacted = yield from self._touch(ref, state, tcp, self.quat, self._highest,
                                                         self._highest - cfg.probe_depth)
            if not (contacted and self._highest - z >= cfg.drop_flat):
                continue
            if verified:
                return state, tcp
            state, verified = yield from self._surrounded(ref, state, tcp)
            if not verified:
                return state, None
            # Back onto the chamfer, where the insertion starts; a marginal find may not drop again,
            # then the remaining fine touches go on without another check.
            state, z, contacted = yield from self._touch(ref, state, tcp, self.quat, self._highest,
                                                         self._highest - cfg.probe_depth)
            if contacted and self._highest - z >= cfg.drop_flat:
                return state, tcp
        return state, None

    def _surrounded(self, ref: Reference, state: RobotState, at: FloatArray) -> SkillRun[tuple[RobotState, bool]]:
        """Whether upright touches ``verify_offset`` from ``at`` toward ±x and ±y of ``O`` all meet the
        top (in contact, less than ``drop_flat`` below it): true around the hole; at an edge of the
        block, where a peg overhanging the corner drops as on the chamfer, a touch beyond it falls."""
        cfg = self.search
        for angle in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
            tcp = at + cfg.verify_offset * np.array([math.cos(angle), math.sin(angle)])
            state, z, contacted = yield from self._touch(ref, state, tcp, self.quat, self._highest,
                                                         self._highest - cfg.probe_depth)
            if not contacted or self._highest - z >= cfg.drop_flat:
                return state, False
        return state, True

    def _lift_to(self, ref: Reference, state: RobotState, z_low: float) -> SkillRun[RobotState]:
        """Raise the TCP so that the peg's lowest point is at least at ``z_low``."""
        lift = z_low - lowest_point_height(state, self.peg_radius)
        if lift <= 0.0:
            return state
        goal = ref.p_d.copy()
        goal[2] = float(state.p[2]) + lift
        return (yield from move_to(ref, state, goal, ref.quat_d, speed=self.search.lift_speed))

    def _touch(self, ref: Reference, state: RobotState, xy: FloatArray, quat: FloatArray, top: float | None,
               floor: float) -> SkillRun[tuple[RobotState, float, bool]]:
        """One touch at TCP position ``xy`` with orientation ``quat``.

        Lift the lowest point to ``hover`` above ``top`` (``None``: stay at the current height),
        move over ``xy``, and lower with the reference ``touch_lead`` below the tip until the
        estimated normal force exceeds ``contact_force`` or the lowest point passes ``floor``.
        Returns ``(state, lowest point height, contacted)`` and keeps the highest contacted height
        (the top of the block); the reference is left on the tip.
        """
        cfg = self.search
        ref.p_contact = state.p - np.array([0.0, 0.0, 1.0])  # x_c far below: ρ_pc = 0, no force control
        goal = ref.p_d.copy()
        if top is not None:
            state = yield from self._lift_to(ref, state, top + cfg.hover)
            goal[2] = ref.p_d[2]
        goal[:2] = xy
        state = yield from move_to(ref, state, goal, quat, speed=cfg.move_speed, angular_speed=cfg.turn_speed)
        ref.twist_d[:] = 0.0
        ref.accel_d[:] = 0.0
        contacted = False
        while True:
            low = lowest_point_height(state, self.peg_radius)
            if float(state.wrench_ext_O[2]) > cfg.contact_force:
                contacted = True
                break
            if low < floor:
                break
            ref.p_d[2] = state.p[2] - cfg.touch_lead
            state = yield ref
        ref.p_d[2] = state.p[2]
        if contacted:
            self._highest = max(self._highest, low)
        self._touches += 1
        self.signals[2] = self._touches
        self.signals[3] = self._highest - low
        return state, low, contacted
