"""Adaptive robotic levering of a part out of its housing (seed A.7 §2.2–2.4, seed 5.2).

The lever (a blade held by the gripper, :class:`~tactile_skills.sim.tools.LeverBladeTool`) is
put into the gap between the part (a PCB) and the housing's wall, pressed under the part's edge
and turned about the wall's top edge (the fulcrum) until the part's latches let go.

Frames and signals
------------------
Everything geometric is expressed in the *object frame* of the device (origin and axes as in
``docs/devices.md``: +x from the gap toward the part, +z up), which the skill knows only as a
(noisy) estimate — :class:`LeverTarget`, what vision delivers. The blade's thickness lies along
the TCP x axis, so it goes down the gap with TCP x = ±object x, TCP z = −object z (of the two
ways round, the one nearer the robot's current wrist orientation). The *lever axis* — the
seed's tool x axis ``x₁``, parallel to the fulcrum edge — is therefore our TCP **±y** axis,
signed so that a positive turn about it leans the blade's top over the wall and lifts its tip.
All forces come from :class:`~tactile_skills.robot.state.RobotState` (the robot's Jacobian
estimate, or the flange F/T sensor with ``wrench_source="ft_sensor"``), re-expressed in the
estimated object frame as A.7 eq. (1)–(2):

* ``F_z`` — the housing pushing the tip up, ``+(R_objᵀ f_ext)_z`` (N);
* ``F_x`` — the tip pushing the part along +x, ``−(R_objᵀ f_ext)_x`` (N);
* ``M_x`` — the environment's torque on the lever about the lever axis at the TCP (N·m); the
  fulcrum and the part resist the lever, so ``M_x < 0`` in contact (seed A.7 Fig. 4);
  departure: the seed's eq. (29) and fulcrum test monitor ``M_x,0`` at the *flange* (A.7 §2.2,
  §2.5). Both are the torque about an axis parallel to the fulcrum edge; at the flange it also
  holds the tip force times the ~0.15 m from flange to tip, so every change of the force kept
  on the part by eq. (27) would move it. At the tip the part's contact force has no moment, and
  ``M_x`` is the fulcrum's reaction alone, which rises as the part resists and drops when it
  lets go (the signal eq. (29) is after);
* ``α`` — the lever angle: the blade's inclination below the object's horizontal plane (rad),
  90° for a vertical blade; it *decreases* while the lever presses the part.

Sensing on a real arm
---------------------
The seed's thresholds assume a wrench that reads zero in free air and a tip that is where it
was sent. Neither holds on a real Franka (the ``franka`` sensing profile,
:mod:`tactile_skills.robot.sensing`): the estimate is off by a few newtons that change with the
configuration, and joint stiction holds the impedance-controlled tip up to ~1.5 mm off its
reference. Before every descent the skill therefore servoes the *measured* tip onto the start
point (:func:`~tactile_skills.skills.moves.settle_on`) and tares the wrench there, still and in
free air (:attr:`ObjectFrame.tare`); every force below is read relative to that baseline. These
are departures from the seed's procedure, documented where they act:

Algorithm (initial run, no memory)
----------------------------------
0. Touch-off (not in the seed): the tip touches the part's top beside the gap, and the
   object frame's height is corrected by the landing minus the part's nominal top height. A
   vision height error of 1–3 mm is of the order of the 4–6 mm that tell a floor landing from
   a part landing in step 1.
1. §2.2 gap search: move ``approach_height`` above the estimated gap, descend along −z until
   ``F_z > F_max``. If the tip travelled less than ``d_z,min`` it stopped on the wall or the part
   instead of the housing's floor (equivalently, in the height-corrected frame: it stopped more
   than ``approach_height − d_z,min`` above the floor, the test used for re-searches, which start
   ``research_clearance`` above the wall's top), and a new start is drawn, eq. (25):
   ``[x, y] = [x₀, y₀] + [ε_x, ε_y]``, ``ε ~ N(0, σ²)``, ``σ = research_sigma · gap_width / 2``;
   the walk is reflected back into one gap width around the vision estimate (beyond it the tip
   would find the table outside the casing, as deep as the floor; a clipped walk would stick
   to the wall at its bound). Departure: along x the draw is centred on the middle of what is
   left of that span after each landing has told, by its height against the nominal wall and
   part tops, on which side of the gap it landed (a bisection with eq. (25)'s noise, σ capped
   at a quarter of the span). With 1 mm vision and a blade that has 0.5 mm clearance on each
   side of a 3 mm gap, the undirected walk of eq. (25) failed 25 re-searches in a row.
2. Part contact: slide along +x of the object on the floor until ``F_x > F_max``, the tip kept on
   the floor by force (eq. (27) along z, ``F_slide``). Departure: the seed moves the tip along x;
   a fixed clearance above the floor point put the tip ~2 mm up after stiction had caught it,
   and it then met the part's edge face, or climbed its top, instead of the edge from below.
3. Fulcrum contact: turn about the lever axis through the tip (the reference put back on the
   tip, so it is not pushed under the part) until ``M_x − M̄_x < −M_max``, ``M̄_x`` the mean over
   the first ``fulcrum_tare_deg`` of the turn (the joints' friction flips as they start to
   turn). The poses where the descent began (``start``) and ended (``floor``) and the TCP pose
   now (``contact``) are kept in the object frame.
4. §2.3 levering: the lever angle follows eq. (26) about the lever axis,
   ``φ(t) = g(t) + A sin(2π t / t_c)``, ``g(t) = offset_gain · A t / t_c``, while velocity-resolved
   force control, eq. (27)–(28), ``ẋ = k_F (F_d − F_x)``, ``x ← x + ẋ Δt``, keeps ``F_d`` on the
   part (``y``, ``z`` of the tip stay constant). The rotational stiffness ``lever_stiffness``
   turns the angle the part withholds into torque, so a growing amplitude presses harder.
5. Success (:class:`~tactile_skills.skills.lever_detector.SuccessDetector`): eq. (29), a drop of
   the resisting torque by more than ``M_max`` within the window ``t_w`` while the lever moves
   into the part (``α`` decreasing),
   or the lever angle passing ``α_max`` (a loose part that never resisted). The amplitude
   reached, ``g(t) + A``, is the result's ``amplitude``. After a torque drop the push in
   progress is finished (a part held by several latches may have let go of one first).

Adapted run (§2.4, with a :class:`LeverPrior` from the skill memory)
--------------------------------------------------------------------
Move to the recorded start (tip servoed onto it, the wrench tared there), touch the part's top
(height), at ``adapted_speed`` to just above the part's top over the nominal gap (the recorded
floor point's x and y carry the learning run's vision error on top of this run's) and down to
the recorded floor height guarded by
``F_z`` (all mapped through the current estimate of the object frame), slide to the part and
turn onto the fulcrum by force as in steps 2–3 (at ``adapted_rotate_speed_deg``), and lever with
eq. (26) at the recorded amplitude and the shorter cycle time ``adapted_cycle_time`` (``k_F``
scaled alike). Departure: the seed moves straight to the recorded contact, which a fresh 1 mm
vision error and the arm's stiction put off by more than the part's edge allows
(:meth:`Levering._to_contact`). If the descent stops short of the floor, the search of §2.2
runs; if no success comes within ``adapted_cycles`` cycles, the adaptive levering of §2.3
continues from where the lever is, at the recorded amplitude.

:func:`recall` and :func:`remember` move a result in and out of the
:class:`~tactile_skills.store.memory.SkillMemory` (``parameters``: the amplitude; contact poses
``start``, ``floor`` and ``contact`` in the object frame; trajectory ``tcp_obj``).

Parameters the seed does not give (:class:`LeverConfig`): ``F_max`` = 3 N (10× the force
noise, below the 14 N impact of an 8 mm/s descent), ``M_max`` = 0.25 N·m (13× the 0.019 N·m
σ of the estimated torque; the lightest release drops ~0.3 N·m), ``d_z,min`` = approach height
− 2 mm (the PCB tops stand 4.1–5.6 mm above the floors), ``F_d`` = 2 N, ``k_F`` = 0.002 m/(N·s)
(0.5 s time constant with the 1000 N/m stiffness), ``Δα_max`` = 8°, lever stiffness
20 N·m/rad (a blocked 10° push is bounded at 3.5 N·m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np
from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt, model_validator

from tactile_skills.config import Config
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import (
    FloatArray,
    matrix_from_quat,
)
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.lever_detector import SuccessDetector, Verdict
from tactile_skills.skills.moves import guarded_move, hold, move_to, move_until, settle_on
from tactile_skills.skills.object_frame import DOWN_OBJ, ObjectFrame
from tactile_skills.skills.tare import tare
from tactile_skills.store.memory import ContactPose, NotInMemoryError, SkillMemory

#: Skill name in the skill memory.
SKILL = "levering"
_M_Y = 4  # index of the torque about the TCP y axis in a TCP-frame wrench
_UP = np.array([0.0, 0.0, 1.0])

Failure = Literal["gap_not_found", "part_not_found", "fulcrum_not_found", "no_release"]


class LeverConfig(Config):
    """Parameters of the levering skill (seed A.7 §2.2–2.4; values the seed gives are its own).

    Search (§2.2):
        approach_height: start of the descent above the estimated gap floor (m); clears the walls.
        d_z_min: ``d_z,min``, the least descent that means the tip reached the floor (m).
        f_max: ``F_max``, contact force threshold of the descent and the part search (N).
        research_sigma: σ of eq. (25) as a fraction of the half gap width.
        max_researches: re-searches before giving up.
        research_clearance: a re-search starts this far above the wall's nominal top (m).
        descend_speed, search_speed: descent and +x speeds (m/s).
        position_tolerance, settle_time: before each descent the measured tip is servoed onto
            the start point (:func:`~tactile_skills.skills.moves.settle_on`) to within
            ``position_tolerance`` (m), for at most ``settle_time`` (s): an impedance-controlled
            arm stops short of its reference by up to ~1.5 mm (``franka`` sensing profile),
            more than the blade's clearance in a 3 mm gap.
        touch_off, touch_inset: before the first descent into the gap, touch the part's top
            ``touch_inset`` (m) beyond the gap's nominal +x side and move the object frame's
            origin along its z by the landing height minus the nominal part top: vision's height
            error (1 mm σ and more) is of the order of the part's 4–6 mm standing above the floor
            that tells a floor landing from a part landing. A landing more than
            ``touch_max_correction`` (m) off the nominal top hit something else and is ignored.
        tare_time: the wrench estimate is averaged this long, still and in free air above the
            gap, as the baseline of every later reading (s); see "Sensing on a real arm".
        slide_force, k_fz: the part search slides along the floor with the force ``slide_force``
            kept on it (N) by the velocity-resolved force control of eq. (27) along z with the
            gain ``k_fz`` (m/(N·s)).
        slide_settle: time the z force control gets on the floor before the slide starts (s).
        slide_arm, slide_baseline: ``F_x`` is read relative to the slide's drag, its mean over
            ``slide_baseline`` (s) after the tip has moved ``slide_arm`` (m);
            :func:`~tactile_skills.skills.moves.guarded_move`.
        slide_depth: the slide's reference stays between the one that holds the tip on the floor
            without pressing and this far below it (m): at most ``K · slide_depth`` on the floor.
        release_settle: after the fulcrum is found the reference is put back on the tip (the
            press on the floor ends) and held this long before levering (s), so the tip's
            release from stiction is over before eq. (29) watches the torque.
        search_distance: +x travel without contact that ends the part search (m).
        rotate_speed_deg: turning speed of the fulcrum search (deg/s).
        fulcrum_angle_max_deg: turn without fulcrum contact that ends the search (deg).
        m_max: ``M_max``, the fulcrum-contact torque and the drop of eq. (29) (N·m).
        fulcrum_tare_deg: the fulcrum torque is read relative to its mean over the first
            ``fulcrum_tare_deg`` of the turn (deg), when the blade does not yet lean on the wall.
        fulcrum_rise: the turn also stops when the measured tip has risen this far (m): the
            blade then already pivots on the fulcrum, and a turn that went on would lift the
            tip out from under the part before levering began.
    Levering (§2.3):
        amplitude_deg: ``A`` (deg), 10 in the seed.
        cycle_time: ``t_c`` (s), 3 in the seed.
        offset_gain: ``g(t) = offset_gain · A t / t_c``, 0.1 in the seed.
        window: ``t_w`` of eq. (29) (s), 1.5 in the seed.
        f_d: ``F_d``, the force kept on the part (N).
        k_f: ``k_F`` of eq. (27) (m/(N·s)).
        x_travel_max: bound of the force-controlled x excursion (m).
        delta_alpha_max_deg: ``α_max = α₀ − Δα_max``, ``α₀`` the lever angle at contact (deg).
        alpha_rate_tol_deg: the lever angle counts as decreasing below ``−alpha_rate_tol`` (deg/s).
        max_cycles: cycles of eq. (26) without success before giving up.
    Adaptation (§2.4):
        adapted_cycle_time: ``t_c`` of adapted runs (s).
        adapted_speed: speed of the direct move over the recorded floor point (m/s).
        adapted_clearance: that move ends this far above the part's nominal top (m).
        adapted_descend_speed: speed of the guarded descent to the floor (m/s).
        adapted_cycles: cycles at the recorded amplitude before falling back to §2.3.
        adapted_rotate_speed_deg: turning speed onto the fulcrum (deg/s).
    Control and sensing:
        stiffness: Cartesian stiffness ``K`` of the reference (N/m ×3, N·m/rad ×3), isotropic
            per block so it does not depend on the object's yaw.
        lever_stiffness: rotational stiffness while levering (N·m/rad): it turns the commanded
            angle into the torque on the part, so a growing amplitude presses harder.
        wrench_source: ``estimate`` (Franka's ``K_F_ext_hat_K``) or ``ft_sensor`` (flange F/T).
        trace_rate: sample rate of the recorded TCP trajectory (Hz).
    """

    approach_height: PositiveFloat = Field(0.025, le=0.2)
    d_z_min: PositiveFloat = Field(0.023, le=0.2)
    f_max: PositiveFloat = Field(3.0, le=50.0)
    research_sigma: PositiveFloat = Field(0.5, le=5.0)
    max_researches: NonNegativeInt = Field(25, le=500)
    research_clearance: PositiveFloat = Field(0.002, le=0.05)
    descend_speed: PositiveFloat = Field(0.008, le=0.05)
    search_speed: PositiveFloat = Field(0.004, le=0.05)
    tare_time: PositiveFloat = Field(0.2, le=5.0)
    position_tolerance: PositiveFloat = Field(0.00015, le=0.005)
    settle_time: PositiveFloat = Field(1.5, le=10.0)
    slide_force: PositiveFloat = Field(1.0, le=20.0)
    k_fz: PositiveFloat = Field(0.005, le=0.1)
    slide_settle: PositiveFloat = Field(0.4, le=5.0)
    slide_depth: PositiveFloat = Field(0.002, le=0.02)
    slide_arm: PositiveFloat = Field(0.0003, le=0.005)
    slide_baseline: PositiveFloat = Field(0.15, le=5.0)
    release_settle: PositiveFloat = Field(0.3, le=5.0)
    touch_off: bool = True
    touch_inset: PositiveFloat = Field(0.005, le=0.05)
    touch_max_correction: PositiveFloat = Field(0.004, le=0.02)
    search_distance: PositiveFloat = Field(0.008, le=0.05)
    rotate_speed_deg: PositiveFloat = Field(6.0, le=60.0)
    fulcrum_angle_max_deg: PositiveFloat = Field(35.0, le=80.0)
    m_max: PositiveFloat = Field(0.25, le=10.0)
    fulcrum_tare_deg: PositiveFloat = Field(1.0, le=10.0)
    fulcrum_rise: PositiveFloat = Field(0.001, le=0.01)
    amplitude_deg: PositiveFloat = Field(10.0, le=45.0)
    cycle_time: PositiveFloat = Field(3.0, le=60.0)
    offset_gain: float = Field(0.1, ge=0.0, le=2.0)
    window: PositiveFloat = Field(1.5, le=30.0)
    f_d: float = Field(2.0, ge=0.0, le=50.0)
    k_f: float = Field(0.002, ge=0.0, le=0.1)
    x_travel_max: PositiveFloat = Field(0.0015, le=0.02)
    delta_alpha_max_deg: PositiveFloat = Field(8.0, le=90.0)
    alpha_rate_tol_deg: PositiveFloat = Field(2.0, le=90.0)
    max_cycles: PositiveInt = Field(8, le=100)
    adapted_cycle_time: PositiveFloat = Field(1.5, le=60.0)
    adapted_speed: PositiveFloat = Field(0.05, le=0.3)
    adapted_clearance: PositiveFloat = Field(0.0015, le=0.02)
    adapted_descend_speed: PositiveFloat = Field(0.012, le=0.05)
    adapted_cycles: PositiveInt = Field(2, le=100)
    adapted_rotate_speed_deg: PositiveFloat = Field(10.0, le=90.0)
    stiffness: tuple[float, float, float, float, float, float] = (1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0)
    lever_stiffness: PositiveFloat = Field(20.0, le=1000.0)
    wrench_source: Literal["estimate", "ft_sensor"] = "estimate"
    trace_rate: PositiveFloat = Field(50.0, le=1000.0)

    @model_validator(mode="after")
    def _consistent(self) -> LeverConfig:
        if self.fulcrum_tare_deg >= self.fulcrum_angle_max_deg:
            raise ValueError(f"fulcrum_tare_deg {self.fulcrum_tare_deg} must be below fulcrum_angle_max_deg "
                             f"{self.fulcrum_angle_max_deg}")
        if self.d_z_min >= self.approach_height:
            raise ValueError(f"d_z_min {self.d_z_min} m must be below approach_height {self.approach_height} m")
        k = self.stiffness
        if min(k) <= 0.0 or len(set(k[:3])) != 1 or len(set(k[3:])) != 1:
            raise ValueError(f"stiffness must be positive and equal within the translational and the rotational "
                             f"block, got {list(k)}")
        return self

    @property
    def amplitude(self) -> float:
        """``A`` (rad)."""
        return math.radians(self.amplitude_deg)


@dataclass(frozen=True)
class LeverTarget:
    """What the cell knows about the device: the pose from vision, dimensions from the type's
    nominal (CAD) drawing — estimates, not the exemplar's truth.

    Attributes:
        frame: estimated pose of the object frame in ``O``.
        gap: nominal centre of the gap on the housing's floor, in the object frame (m).
        gap_width: nominal width of the gap along the object's x axis (m).
        part_top: nominal height of the part's top, object frame z (m).
        wall_top: nominal height of the wall's top (the fulcrum), object frame z (m).
    """

    frame: Pose
    gap: tuple[float, float, float]
    gap_width: float
    part_top: float
    wall_top: float


@dataclass(frozen=True)
class LeverPoses:
    """The TCP poses a search found, in the object frame (what §2.4 reuses).

    Attributes:
        start: above the gap, where the descent began.
        floor: the tip on the housing's floor, where the descent ended.
        contact: the lever touching part and fulcrum, where levering began.
    """

    start: ContactPose
    floor: ContactPose
    contact: ContactPose


@dataclass(frozen=True)
class LeverPrior:
    """What an earlier successful run on the same device type left in the skill memory.

    Attributes:
        amplitude: the amplitude ``g(t) + A`` at success (rad).
        poses: the poses its search found.
    """

    amplitude: float
    poses: LeverPoses


@dataclass
class LeverResult:
    """The skill's own account of a run (robot sensing only).

    Attributes:
        success: the skill's verdict.
        reason: the verdict's ground (``torque_drop`` eq. (29), ``lever_angle`` α_max) or the failure.
        adapted: the run started from a :class:`LeverPrior`.
        fell_back: an adapted run had to search (``search``) or to keep levering (``lever``).
        researches: re-searches of eq. (25).
        duration_s: time from the start of the levering action (the tip above the gap) to the verdict (s).
        total_s: time from the start of the skill to the verdict (s).
        amplitude: ``g(t) + A`` at the verdict (rad).
        peak_m_x: the most negative ``M_x`` while levering, up to the verdict (N·m).
        poses: the poses found by the search or taken from the prior (``None`` if not all reached).
        phase_times: robot time at which each phase began (s, from the skill's start).
        trajectory: the TCP in the object frame while levering, ``(T, 5)``: t (s, from the start
            of the levering action), x, y, z (m), α (rad).
    """

    success: bool
    reason: Verdict | Failure
    adapted: bool
    fell_back: Literal["", "search", "lever"]
    researches: int
    duration_s: float
    total_s: float
    amplitude: float
    peak_m_x: float
    poses: LeverPoses | None
    phase_times: dict[str, float] = field(default_factory=dict)
    trajectory: FloatArray = field(default_factory=lambda: np.zeros((0, 5)))


def reflect_into(point: FloatArray, centre: FloatArray, half_width: float) -> FloatArray:
    """Reflect ``point`` (in place) at the bounds ``centre ± half_width``, per coordinate."""
    offset = point - centre
    for _ in range(2):
        offset = np.where(offset > half_width, 2 * half_width - offset, offset)
        offset = np.where(offset < -half_width, -2 * half_width - offset, offset)
    np.add(centre, np.clip(offset, -half_width, half_width), out=point)
    return point


class _Trace:
    """The TCP in the object frame at a fixed rate, into a preallocated growing buffer."""

    def __init__(self, rate: float) -> None:
        self.period = 1.0 / rate
        self._rows = np.zeros((1024, 5))
        self._n = 0
        self._next = 0.0

    def add(self, t: float, p_obj: FloatArray, alpha: float) -> None:
        if t + 1e-9 < self._next:
            return
        self._next = t + self.period
        if self._n == len(self._rows):
            self._rows = np.concatenate((self._rows, np.zeros_like(self._rows)))
        row = self._rows[self._n]
        row[0] = t
        row[1:4] = p_obj
        row[4] = alpha
        self._n += 1

    def array(self) -> FloatArray:
        return self._rows[: self._n].copy()


class Levering:
    """The levering skill of the module docstring.

    Args:
        target: the vision estimate of the device.
        config: the parameters.
        prior: what the memory holds for this device type (``None``: the initial, adaptive run).
        seed: seed of the stochastic re-search, eq. (25).
        dt: control period (s).
    """

    name = SKILL
    signal_names = ("F_x", "F_z", "M_x", "phi", "alpha", "drop")

    def __init__(self, target: LeverTarget, config: LeverConfig | None = None, prior: LeverPrior | None = None,
                 seed: int = 0, dt: float = 0.001) -> None:
        self.target = target
        self.config = config or LeverConfig()
        self.prior = prior
        self.dt = dt
        self.signals = np.zeros(len(self.signal_names))
        self._rng = np.random.default_rng(seed)
        self.frame = ObjectFrame(target.frame, self.config.wrench_source)
        self._R_obj = self.frame.R
        self._q_down = self.frame.orientation(DOWN_OBJ[0])
        self._axis_tcp = np.array([0.0, 1.0, 0.0])
        self._detector = SuccessDetector(self.config.m_max, self.config.window, dt,
                                         math.radians(self.config.alpha_rate_tol_deg))
        self._trace = _Trace(self.config.trace_rate)
        self._p_rel = np.zeros(3)
        self._dq = np.zeros(4)
        self._q_c = np.zeros(4)
        self._axis_O = np.zeros(3)
        self._researches = 0
        self._hold = np.zeros(3)
        self._peak_m_x = 0.0
        self._t0 = 0.0
        self._t_action = math.inf
        self._t_verdict: float | None = None
        self._phase_times: dict[str, float] = {}

    # -- measurements (robot sensing, re-expressed in the estimated object frame) ------------

    def _measure(self, state: RobotState) -> None:
        """Refresh the signals ``F_x``, ``F_z``, ``M_x`` and ``α`` from the state."""
        f_obj = self.frame.force(state)
        sig = self.signals
        sig[0] = -f_obj[0]
        sig[1] = f_obj[2]
        sig[2] = self._axis_tcp[1] * self.frame.wrench_tcp(state)[_M_Y]
        sig[4] = self.lever_angle(state)

    def lever_angle(self, state: RobotState) -> float:
        """``α``: the blade's inclination below the estimated object's horizontal plane (rad)."""
        R, Ro = state.R, self._R_obj
        up = R[0, 2] * Ro[0, 2] + R[1, 2] * Ro[1, 2] + R[2, 2] * Ro[2, 2]
        return math.asin(max(-1.0, min(1.0, -up)))

    def _grip(self, quat: FloatArray) -> None:
        """Take the lever axis as ±TCP y so that a positive turn leans the blade's top toward −x
        of the object, for a blade held with orientation ``quat`` (either way round)."""
        x_tcp = matrix_from_quat(quat)[:, 0]
        self._axis_tcp[1] = 1.0 if float(x_tcp @ self._R_obj[:, 0]) > 0.0 else -1.0

    def _phase(self, ref: Reference, state: RobotState, name: str) -> None:
        ref.phase = name
        self._phase_times.setdefault(name, state.t - self._t0)

    # -- the skill --------------------------------------------------------------------------

    def run(self, state: RobotState) -> SkillRun[LeverResult]:
        """Measure every tick (signals, trajectory), around the phases of :meth:`_act`."""
        self._measure(state)
        action = self._act(state)
        ref = next(action)
        while True:
            state = yield ref
            self._measure(state)
            if state.t >= self._t_action:
                p_obj = self.frame.local(state.p, self._p_rel)
                self._trace.add(state.t - self._t_action, p_obj, float(self.signals[4]))
            try:
                ref = action.send(state)
            except StopIteration as done:
                result: LeverResult = done.value
                return result

    def _act(self, state: RobotState) -> SkillRun[LeverResult]:
        cfg = self.config
        self._t0 = state.t
        ref = Reference.hold(state, np.asarray(cfg.stiffness), phase="approach")
        prior = self.prior
        fell_back: Literal["", "search", "lever"] = ""
        poses: LeverPoses | Failure | None = None
        missed: tuple[float, float, bool] | None = None
        verdict: Verdict | Failure | None = None
        amplitude = cfg.amplitude if prior is None else prior.amplitude
        if prior is not None:
            state, reached, missed = yield from self._to_contact(ref, state, prior.poses)
            if reached:
                poses = prior.poses
                state, verdict, amplitude = yield from self._lever(ref, state, amplitude, cfg.adapted_cycle_time,
                                                                   cfg.adapted_cycles)
                if verdict is None:
                    fell_back = "lever"  # §2.3 goes on from where the lever is
            else:
                fell_back = "search"
        if poses is None:
            state, poses = yield from self._search(ref, state, missed)
        if isinstance(poses, str):
            verdict = poses
        elif verdict is None:
            state, verdict, amplitude = yield from self._lever(ref, state, amplitude, cfg.cycle_time, cfg.max_cycles)
        success = verdict in ("torque_drop", "lever_angle")
        result = self._result(state, success, verdict or "no_release", fell_back, amplitude,
                              None if isinstance(poses, str) else poses)
        yield from self._retract(ref, state)
        return result

    def _to_contact(self, ref: Reference, state: RobotState,
                    poses: LeverPoses) -> SkillRun[tuple[RobotState, bool, tuple[float, float, bool] | None]]:
        """§2.4: to the recorded start and down the gap to the recorded floor point without
        searching, then the short force-guarded phases into the contact.

        Departure: the seed moves straight to the recorded contact. With a fresh vision error
        of 1 mm the recorded contact, mapped through the new estimate, is off by more than the
        part's edge allows, and stiction holds the tip millimetres off a position reference; so
        the adapted run moves fast to just above the part's top over the recorded floor point,
        descends guarded by ``F_z`` at ``adapted_descend_speed``, and then slides to the part
        and turns onto the fulcrum by force as the search does (at ``adapted_rotate_speed_deg``).
        Returns ``(state, reached, missed)``: not reached (the search of §2.2 runs) if the descent
        stopped short of the floor, the landing more than half the part's height above the
        recorded floor; ``missed`` is then where, and whether on the wall's top. With
        ``touch_off`` a quick touch on the part's top corrects the height first (a fresh vision
        height error is of the order of that half height)."""
        cfg = self.config
        target = self.target
        p_s, q_s = self.frame.from_pose(poses.start)
        self._grip(q_s)
        self._q_down = q_s
        state = yield from move_to(ref, state, p_s, q_s, speed=0.15, phase="approach")
        state, _ = yield from settle_on(ref, state, p_s, cfg.position_tolerance, cfg.settle_time)
        state, _ = yield from tare(ref, state, cfg.tare_time, into=self.frame.tare)
        np.subtract(ref.p_d, state.p, out=self._hold)
        self._t_action = state.t
        self._phase(ref, state, "to_contact")
        if cfg.touch_off:  # fast: the tare above holds, and x does not matter on the part's top
            touch = self._touch_point() + cfg.adapted_clearance * _UP
            state = yield from move_to(ref, state, self.frame.point(touch) + self._hold, q_s, speed=cfg.adapted_speed)
            state, hit = yield from move_until(ref, state, -cfg.adapted_descend_speed * self._R_obj[:, 2],
                                               self._floor_contact, cfg.adapted_clearance + cfg.touch_max_correction)
            self._correct_height(float(self.frame.local(state.p)[2]) if hit else None)
        part_height = target.part_top - target.gap[2]
        # Over the nominal gap, at the recorded floor height: the recorded x and y carry the
        # learning run's vision error on top of this run's (σ√2 against σ).
        floor_obj = np.array([target.gap[0], target.gap[1], poses.floor.position[2]], dtype=float)

        above = self.frame.point(floor_obj + (part_height + cfg.adapted_clearance) * _UP)
        state = yield from move_to(ref, state, above + self._hold, q_s, speed=cfg.adapted_speed)
        state, hit = yield from move_until(ref, state, -cfg.adapted_descend_speed * self._R_obj[:, 2],
                                           self._floor_contact, part_height + cfg.adapted_clearance + 0.005)
        landed = float(self.frame.local(state.p)[2])
        if not hit or landed > floor_obj[2] + 0.5 * part_height:
            on_wall = landed > 0.5 * (target.part_top + target.wall_top)
            return state, False, (float(floor_obj[0]), float(floor_obj[1]), on_wall) if hit else None
        state, failure = yield from self._part_and_fulcrum(ref, state, cfg.adapted_rotate_speed_deg)
        return state, failure is None, None

    def _result(self, state: RobotState, success: bool, reason: Verdict | Failure,
                fell_back: Literal["", "search", "lever"], amplitude: float, poses: LeverPoses | None) -> LeverResult:
        t_end = self._t_verdict if self._t_verdict is not None else state.t
        t_action = min(self._t_action, t_end)
        return LeverResult(success=success, reason=reason, adapted=self.prior is not None, fell_back=fell_back,
                           researches=self._researches, duration_s=t_end - t_action,
                           total_s=t_end - self._t0, amplitude=amplitude, peak_m_x=self._peak_m_x,
                           poses=poses, phase_times=dict(self._phase_times),
                           trajectory=self._trace.array())

    # -- §2.2: gap, part and fulcrum ----------------------------------------------------------

    def _search(self, ref: Reference, state: RobotState,
                missed: tuple[float, float, bool] | None = None) -> SkillRun[tuple[RobotState, LeverPoses | Failure]]:
        """§2.2 from the nominal gap; or, after an adapted descent that ``missed`` the floor at
        ``(x, y)`` of the object frame on the wall's top (``True``) or the part's, from there
        (its touch-off has already corrected the height)."""
        cfg = self.config
        target = self.target
        gap = np.asarray(target.gap, dtype=float)
        xy = gap[:2].copy()
        x_bounds = [gap[0] - target.gap_width, gap[0] + target.gap_width]  # where the gap can be
        split = 0.5 * (target.part_top + target.wall_top)
        if missed is not None:
            xy[:] = missed[:2]
            self._researches += 1
            self._next_start(xy, x_bounds, missed[2])
        else:
            self._q_down = self.frame.grip(state.quat)
        self._grip(self._q_down)
        if cfg.touch_off and missed is None:
            touch = self._touch_point()
            touch[2] = gap[2] + cfg.approach_height
            state, landed = yield from self._descend(ref, state, np.asarray(touch), "approach")
            self._correct_height(landed)
            state = yield from move_to(ref, state, self.frame.point(touch), speed=0.1)
        while True:
            # A re-search starts just above the wall's top, not at the approach height: the tip
            # has just touched down next to the gap (about 4 s less per re-search).
            height = gap[2] + cfg.approach_height if not self._researches else target.wall_top + cfg.research_clearance
            start_obj = np.array([xy[0], xy[1], height])
            p_start = self.frame.point(start_obj)
            state, landed = yield from self._descend(ref, state, start_obj,
                                                        "research" if self._researches else "approach")
            if landed is not None and landed <= gap[2] + cfg.approach_height - cfg.d_z_min:
                break
            if self._researches >= cfg.max_researches:
                return state, "gap_not_found"
            self._researches += 1
            self._next_start(xy, x_bounds, None if landed is None else landed > split)
            self._phase_times.setdefault("research", state.t - self._t0)
        start = self.frame.pose_of(p_start, self._q_down)
        floor = self.frame.pose_of(state.p, state.quat)
        state, failure = yield from self._part_and_fulcrum(ref, state, cfg.rotate_speed_deg)
        if failure is not None:
            return state, failure
        return state, LeverPoses(start, floor, self.frame.pose_of(state.p, state.quat))

    def _part_and_fulcrum(self, ref: Reference, state: RobotState,
                          rotate_speed_deg: float) -> SkillRun[tuple[RobotState, Failure | None]]:
        """From the tip on the floor: slide to the part, turn until the blade leans on the
        fulcrum, end the press on the floor and let the arm settle. ``None``: ready to lever."""
        cfg = self.config
        self._phase(ref, state, "part_search")
        state, touched = yield from self._slide_to_part(ref, state)
        if not touched:
            return state, "part_not_found"
        self._phase(ref, state, "fulcrum_search")
        # Turn about the tip where it touched, without pushing it under the part: the reference
        # goes back onto the tip along x and y, and keeps pressing the floor as the slide left it.
        press = float(self._R_obj[:, 2] @ (ref.p_d - state.p - self._hold))
        self._on_tip(ref, state)
        ref.p_d += press * self._R_obj[:, 2]
        state, leaning = yield from self._turn_until_fulcrum(ref, state, rotate_speed_deg, cfg.fulcrum_angle_max_deg)
        if not leaning:
            return state, "fulcrum_not_found"
        self._on_tip(ref, state)  # the press on the floor ends (levering lifts the tip); the arm settles
        state = yield from hold(ref, state, cfg.release_settle, phase="release")
        return state, None

    def _descend(self, ref: Reference, state: RobotState, start_obj: FloatArray,
                 phase: str) -> SkillRun[tuple[RobotState, float | None]]:
        """To ``start_obj`` (object frame), the measured tip servoed onto it, the wrench tared,
        then down along −z until ``F_z > F_max``. Returns ``(state, landed)``: the height the
        tip stopped at (object frame z, m; ``None``: nothing was touched)."""
        cfg = self.config
        p_start = self.frame.point(start_obj)
        state = yield from move_to(ref, state, p_start, self._q_down, speed=0.1, phase=phase)
        state, _ = yield from settle_on(ref, state, p_start, cfg.position_tolerance, cfg.settle_time)
        state, _ = yield from tare(ref, state, cfg.tare_time, into=self.frame.tare, phase=None)
        np.subtract(ref.p_d, state.p, out=self._hold)
        self._t_action = min(self._t_action, state.t)
        self._phase(ref, state, "descend")
        state, hit = yield from move_until(ref, state, -cfg.descend_speed * self._R_obj[:, 2],
                                           self._floor_contact, cfg.approach_height + 0.01)
        return state, float(self.frame.local(state.p)[2]) if hit else None

    def _touch_point(self) -> FloatArray:
        """Where the touch-off lands: ``touch_inset`` beyond the gap's nominal +x side, on the
        part's nominal top (object frame, m)."""
        t = self.target
        return np.array([t.gap[0] + t.gap_width / 2 + self.config.touch_inset, t.gap[1], t.part_top])

    def _correct_height(self, landed: float | None) -> None:
        """Move the object frame along its z by a touch-off's landing height (object frame z, m)
        minus the part's nominal top, unless nothing was touched or the landing is more than
        ``touch_max_correction`` off (then it hit something else)."""
        if landed is not None and abs(landed - self.target.part_top) <= self.config.touch_max_correction:
            self.frame.shift(self._R_obj[:, 2] * (landed - self.target.part_top))

    def _on_tip(self, ref: Reference, state: RobotState) -> None:
        """Put the reference where it holds the tip still where it is: the tip plus the offset
        by which the reference led the tip when it was held still in free air before the
        descent (the arm's model gravity and stiction; ~2 mm on the ``franka`` profile). A
        reference put on the tip itself would let the arm spring away by that much."""
        np.add(state.p, self._hold, out=ref.p_d)

    def _next_start(self, xy: FloatArray, x_bounds: list[float], on_wall: bool | None) -> None:
        """The next start of the search after a descent from ``xy`` that stopped short (in place):
        eq. (25)'s draw, directed along x by where the descent landed (``on_wall``; ``None``:
        nothing touched) — see :meth:`_narrow`."""
        target = self.target
        sigma = self.config.research_sigma * target.gap_width / 2.0
        if on_wall is not None:
            self._narrow(x_bounds, float(xy[0]), on_wall)
        xy += self._rng.normal(0.0, sigma, 2)
        reflect_into(xy, np.asarray(target.gap[:2], dtype=float), target.gap_width)
        width = x_bounds[1] - x_bounds[0]
        xy[0] = 0.5 * (x_bounds[0] + x_bounds[1]) + self._rng.normal(0.0, min(sigma, width / 4.0))
        xy[0] = min(max(xy[0], x_bounds[0]), x_bounds[1])

    def _narrow(self, bounds: list[float], x: float, on_wall: bool) -> None:
        """Directed re-search along x: a descent that stopped short at ``x`` landed on the wall's
        top (the gap lies toward +x) or on the part's top (toward −x), told apart by the landing
        height against the nominal heights. The next start is drawn about the middle of what is
        left. If misreadings leave less than the blade's clearance, the bounds start over."""
        if on_wall:
            bounds[0] = max(bounds[0], x)
        else:
            bounds[1] = min(bounds[1], x)
        if bounds[1] - bounds[0] < 0.1 * self.target.gap_width:
            gap_x, w = self.target.gap[0], self.target.gap_width
            bounds[:] = [gap_x - w, gap_x + w]

    def _floor_contact(self, state: RobotState) -> bool:
        return bool(self.signals[1] > self.config.f_max)

    def _slide_to_part(self, ref: Reference, state: RobotState) -> SkillRun[tuple[RobotState, bool]]:
        """Slide the tip along the floor toward +x until ``F_x`` rises ``F_max`` above the slide's
        drag (the part's edge; :func:`~tactile_skills.skills.moves.guarded_move`: the joints'
        friction after the torque sensors reads as ~3 N of ``F_x`` on the ``franka`` profile).

        The tip is kept on the floor by force, not by position: eq. (27) applied along z,
        ``ż = k_Fz (F_z − F_slide)``, with the reference held between the one that holds the tip
        on the floor without pressing and ``slide_depth`` below it. A position reference a fixed
        clearance above the floor point fails on a real arm: after the impact of the descent,
        joint stiction holds the tip up to ~2 mm off its reference, and the tip then meets the
        part's edge face, or its top, instead of the edge from below. The bounds keep a tared
        ``F_z`` that is off by a newton or two (the configuration has changed since the tare,
        and the joints hold an unknown stiction torque) from lifting the tip or driving it down.
        Returns ``(state, touched)``.
        """
        cfg = self.config
        z_axis = self._R_obj[:, 2]
        self._on_tip(ref, state)  # release the impact; the force control presses the tip back down
        z_floor = float(z_axis @ ref.p_d)  # the reference that holds the tip on the floor without pressing
        ref.twist_d[:] = 0.0
        sig = self.signals

        def press(ref: Reference, state: RobotState) -> None:
            z_ref = float(z_axis @ ref.p_d)
            dz = cfg.k_fz * (float(sig[1]) - cfg.slide_force) * self.dt
            ref.p_d += min(max(dz, z_floor - cfg.slide_depth - z_ref), z_floor - z_ref) * z_axis

        t_slide = state.t + cfg.slide_settle
        while state.t < t_slide:
            press(ref, state)
            state = yield ref
        state, touched, _ = yield from guarded_move(ref, state, cfg.search_speed * self._R_obj[:, 0],
                                                    lambda _: float(sig[0]), cfg.f_max, cfg.search_distance,
                                                    cfg.slide_arm, cfg.slide_baseline, adjust=press)
        return state, touched

    def _turn_until_fulcrum(self, ref: Reference, state: RobotState, speed_deg: float,
                            max_deg: float) -> SkillRun[tuple[RobotState, bool]]:
        """Turn the reference about the lever axis through the tip at ``speed_deg`` (deg/s) until
        ``M_x − M̄_x < −M_max``; ``False`` if ``max_deg`` passed first.

        ``M̄_x`` is the mean of ``M_x`` over the first ``fulcrum_tare_deg`` of the turn: the
        joints' friction flips as they start to turn, and on a real arm that moves the
        estimated torque by as much as ``M_max`` (±0.46 N·m measured with the ``franka``
        sensing profile in free air), so the still tare before the descent is not its zero."""
        cfg = self.config
        q0 = ref.quat_d.copy()
        rate = math.radians(speed_deg)
        beta_max = math.radians(max_deg)
        beta_tare = math.radians(cfg.fulcrum_tare_deg)
        self._set_axis(q0)
        ref.twist_d[3:] = self._axis_O * rate
        t0 = state.t
        z_axis = self._R_obj[:, 2]
        z0 = float(z_axis @ state.p)
        base_sum, base_n = 0.0, 0
        while True:
            beta = rate * (state.t - t0)
            m_x = float(self.signals[2])
            if float(z_axis @ state.p) - z0 > cfg.fulcrum_rise:
                ref.twist_d[:] = 0.0
                return state, True
            if beta <= beta_tare or base_n == 0:
                base_sum += m_x
                base_n += 1
            elif m_x - base_sum / base_n < -cfg.m_max:
                ref.twist_d[:] = 0.0
                return state, True
            if beta > beta_max:
                ref.twist_d[:] = 0.0
                return state, False
            self._turn(ref, q0, beta)
            state = yield ref

    # -- §2.3: the sinusoidal levering with force control ----------------------------------

    def _set_axis(self, q: FloatArray) -> None:
        """The lever axis in ``O`` for TCP orientation ``q``."""
        mujoco.mju_rotVecQuat(self._axis_O, self._axis_tcp, q)

    def _turn(self, ref: Reference, q0: FloatArray, angle: float) -> None:
        """``quat_d = q0 ⊗ exp(angle · lever axis)`` (a turn about the TCP's lever axis)."""
        mujoco.mju_axisAngle2Quat(self._dq, self._axis_tcp, angle)
        mujoco.mju_mulQuat(ref.quat_d, q0, self._dq)

    def _lever(self, ref: Reference, state: RobotState, amplitude: float, t_c: float,
               max_cycles: int) -> SkillRun[tuple[RobotState, Verdict | None, float]]:
        """Eq. (26)–(29) from the current contact; returns the verdict (``None``: no success) and ``g + A``
        at the verdict. A torque drop ends the push in progress first: a part held by several
        latches may have let go of only the first."""
        cfg = self.config
        self._phase(ref, state, "lever")
        q_c = self._q_c
        q_c[:] = ref.quat_d
        self._set_axis(q_c)
        p_c = ref.p_d.copy()
        x_axis = self._R_obj[:, 0]
        alpha0 = self.lever_angle(state)
        detector = self._detector
        detector.reset(alpha0 - math.radians(cfg.delta_alpha_max_deg))
        omega = 2.0 * math.pi / t_c
        g_rate = cfg.offset_gain * amplitude / t_c
        k_f = cfg.k_f * cfg.cycle_time / t_c
        ref.stiffness[3:] = cfg.lever_stiffness
        dx = 0.0
        t0 = state.t
        t_end = max_cycles * t_c
        sig = self.signals
        verdict: Verdict | None = None
        reached = amplitude
        while True:
            t = state.t - t0
            m_x = float(sig[2])
            if verdict is None:
                self._peak_m_x = min(self._peak_m_x, m_x)
            s, c = math.sin(omega * t), math.cos(omega * t)
            phi = g_rate * t + amplitude * s
            phi_rate = g_rate + amplitude * omega * c
            alpha_rate = -float(self._axis_O @ state.twist[3:])
            sig[3] = phi
            if verdict is None:
                verdict = detector.update(m_x, phi_rate > 0.0, float(sig[4]), alpha_rate)
                sig[5] = detector.drop
                if verdict is not None:
                    self._t_verdict = state.t
                    reached = g_rate * t + amplitude
            if (verdict is not None and (verdict == "lever_angle" or phi_rate <= 0.0)) or t >= t_end:
                ref.stiffness[3:] = cfg.stiffness[3]
                return state, verdict, reached if verdict is not None else g_rate * t + amplitude
            dx += k_f * (cfg.f_d - float(sig[0])) * self.dt
            dx = min(max(dx, -cfg.x_travel_max), cfg.x_travel_max)
            np.multiply(x_axis, dx, out=ref.p_d)
            ref.p_d += p_c
            self._turn(ref, q_c, phi)
            state = yield ref

    def _retract(self, ref: Reference, state: RobotState) -> SkillRun[RobotState]:
        """Lift the blade straight out of the gap."""
        up = ref.p_d + self.config.approach_height * self._R_obj[:, 2]
        return (yield from move_to(ref, state, up, speed=0.05, phase="retract"))


# -- the skill memory ---------------------------------------------------------------------------


def recall(memory: SkillMemory, device_type: str) -> LeverPrior | None:
    """The :class:`LeverPrior` stored for ``device_type``, or ``None`` if it has not been learned."""
    try:
        record = memory.load(device_type, SKILL)
    except NotInMemoryError:
        return None
    poses = record.contact_poses
    if "amplitude_rad" not in record.parameters or not {"start", "floor", "contact"} <= poses.keys():
        return None
    return LeverPrior(float(record.parameters["amplitude_rad"]),
                      LeverPoses(poses["start"], poses["floor"], poses["contact"]))


def remember(memory: SkillMemory, device_type: str, result: LeverResult) -> None:
    """Record a run's outcome. A successful run that had to adapt (an initial run, or an adapted
    run that fell back) stores its amplitude ``g(t) + A`` — the largest seen for the type
    (§2.4) — its poses and its trajectory as the type's :class:`LeverPrior`."""
    memory.record_outcome(device_type, SKILL, result.success, result.duration_s,
                          {"reason": result.reason, "adapted": result.adapted, "fell_back": result.fell_back,
                           "researches": result.researches, "amplitude_deg": math.degrees(result.amplitude),
                           "peak_m_x": result.peak_m_x})
    if not result.success or result.poses is None or (result.adapted and not result.fell_back):
        return
    known = recall(memory, device_type)
    amplitude = max(result.amplitude, known.amplitude) if known is not None else result.amplitude
    p = result.poses
    memory.save(device_type, SKILL, {"amplitude_rad": amplitude, "amplitude_deg": math.degrees(amplitude)},
                contact_poses={"start": p.start, "floor": p.floor, "contact": p.contact},
                trajectories={"tcp_obj": result.trajectory})
