"""Opening a latched lid by levering its tab up with a peg (seed 5.4).

The peg (:class:`~tactile_skills.sim.tools.PegTool`) is held inclined by ``tilt`` below the
horizontal, its tip pointing from the tab toward the hinge, so its side can go under the lid's
tab and push it up, the contact force perpendicular to the tool (seed 5.4). Frames as in
:mod:`tactile_skills.skills.levering`: everything is in the estimated object frame of the
device (``docs/devices.md``: +z along the socket axis, +x from the hinge toward the tab), which
the skill knows from vision only (:class:`LidTarget`); forces come from the robot's estimate.
``F_n`` is the tab pushing the peg down, ``−(R_objᵀ f_ext)_z`` (N).

Algorithm
---------
1. Approach without contact: the tip ``standoff`` beyond the tab's end, ``clearance`` below
   the tab's underside; slide in under the tab (no contact is expected).
2. Contact, then force control (seed 5.4: "start with force control"). Departure: the tip first
   moves up at ``seek_speed`` until ``F_n`` rises ``f_contact`` above the move's own drag
   (:func:`~tactile_skills.skills.moves.guarded_move`). On a real arm the joints' friction
   after the torque sensors reads as ``F_n`` of a few newtons while the tip moves up, which a
   force-controlled approach takes for the tab (on the ``franka`` profile it pressed on thin air
   and reported the lid released); every ``F_n`` below is read less that drag. In contact,
   velocity-resolved force control along +z of the object, as seed A.7 eq. (27)–(28),
   ``ż = k_F (F_d(t) − F_n)``, presses the tab. While in contact the desired force
   follows the periodic pattern of A.7 eq. (26), ``F_d(t) = F₀ + g(t) + A_F sin(2π t/t_c)``,
   ``g(t) = offset_gain · A_F t / t_c``: force impulses that grow each cycle, because the force
   the latch needs is not known.
   No contact within ``seek_distance`` (before any contact): vision put the tip beyond the
   tab's end; it goes back down, in toward the hinge by ``seek_step``, and seeks again (not in
   the seed), up to ``max_seeks`` times.
3. Contact lost (``F_n < f_lost`` for ``lost_time``, or no contact within ``seek_distance``):
   force control stops and the reference holds the robot where it is. If the tip rose more than
   ``release_rise`` above the contact while pressing, the latch gave way and the lid is free
   (the verdict). Otherwise the tip moves back to the last contact point without force control
   and force control restarts there: it presses again when contact is sensed — or, if nothing
   resists any more after the tab had been pressed with ``f_release``, the latch gave way.
4. Open: the tip follows the tab along its arc about the estimated hinge to ``open_angle``,
   then backs out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, PositiveFloat, PositiveInt

from tactile_skills.config import Config
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import FloatArray, quat_from_rotvec
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import guarded_move, hold, move_to, settle_on
from tactile_skills.skills.object_frame import ObjectFrame
from tactile_skills.skills.tare import tare

LidReason = Literal["released", "no_contact", "no_release"]
_Z = np.array([0.0, 0.0, 1.0])


class LidConfig(Config):
    """Parameters of the lid skill (seed 5.4; the force pattern is seed A.7 eq. (26)–(28)).

    Attributes:
        tilt_deg: inclination of the peg below the horizontal (deg).
        peg_radius: radius of the peg (m).
        standoff: start of the slide in, beyond the tab's end (m).
        clearance: gap between the peg and the tab's underside before contact (m).
        f_contact: contact is sensed above this ``F_n`` (N).
        f_lost: contact is lost below this ``F_n`` (N) …
        lost_time: … for this long (s).
        seek_distance, seek_speed: travel (m) and speed (m/s) of the move up to the tab before
            it gives up without contact.
        position_tolerance, settle_time: under the tab the measured tip is servoed onto its
            point (:func:`~tactile_skills.skills.moves.settle_on`) to ``position_tolerance`` (m)
            for at most ``settle_time`` (s): an impedance-controlled arm stops up to ~2 mm short
            of its reference (``franka`` sensing profile), which is most of the tab.
        seek_step, max_seeks: after a move up that met nothing, the tip goes back down and in
            toward the hinge by ``seek_step`` (m) more each time, up to ``max_seeks`` times (a
            vision error along x puts it beyond the tab's end).
        f_start: ``F₀`` (N).
        force_amplitude: ``A_F`` (N).
        cycle_time: ``t_c`` (s).
        offset_gain: growth of ``g(t)`` per cycle, as a fraction of ``A_F``.
        f_max: bound of ``F_d`` (N).
        k_f: ``k_F`` of the velocity-resolved force control (m/(N·s)).
        speed_max: bound of the force-controlled speed (m/s).
        release_rise: rise of the tip above the contact that means the latch gave way (m).
        f_release: a tab pressed this hard (above the approach's drag) that then offers no contact has
            let go (N).
        open_angle_deg: how far the skill swings the lid open (deg).
        max_contacts: episodes of force control (restarts) before giving up.
        max_press_time: pressing time without release before giving up (s).
        stiffness: Cartesian stiffness (N/m ×3, N·m/rad ×3), isotropic per block.
        tare_time: the wrench estimate is averaged this long, still and in free air, before each
            contact, as the baseline the contact forces are read against (s): a real arm's
            estimate is off by a few newtons (:mod:`tactile_skills.skills.tare`).
    """

    tilt_deg: float = Field(20.0, ge=0.0, le=60.0)
    peg_radius: PositiveFloat = Field(0.0015, le=0.02)
    standoff: PositiveFloat = Field(0.008, le=0.05)
    clearance: PositiveFloat = Field(0.0015, le=0.01)
    f_contact: PositiveFloat = Field(1.0, le=20.0)
    f_lost: PositiveFloat = Field(0.3, le=20.0)
    lost_time: PositiveFloat = Field(0.05, le=2.0)
    seek_distance: PositiveFloat = Field(0.006, le=0.05)
    seek_speed: PositiveFloat = Field(0.005, le=0.05)
    seek_step: PositiveFloat = Field(0.002, le=0.02)
    position_tolerance: PositiveFloat = Field(0.0002, le=0.005)
    settle_time: PositiveFloat = Field(1.5, le=10.0)
    max_seeks: int = Field(3, ge=0, le=20)
    f_start: PositiveFloat = Field(2.0, le=50.0)
    force_amplitude: float = Field(1.5, ge=0.0, le=50.0)
    cycle_time: PositiveFloat = Field(1.0, le=30.0)
    offset_gain: float = Field(0.5, ge=0.0, le=5.0)
    f_max: PositiveFloat = Field(25.0, le=100.0)
    k_f: PositiveFloat = Field(0.008, le=0.1)
    speed_max: PositiveFloat = Field(0.05, le=0.2)
    release_rise: PositiveFloat = Field(0.002, le=0.02)
    f_release: PositiveFloat = Field(2.0, le=50.0)
    open_angle_deg: PositiveFloat = Field(60.0, le=120.0)
    max_contacts: PositiveInt = Field(6, le=100)
    max_press_time: PositiveFloat = Field(20.0, le=300.0)
    stiffness: tuple[float, float, float, float, float, float] = (1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0)
    tare_time: PositiveFloat = Field(0.2, le=5.0)


@dataclass(frozen=True)
class LidTarget:
    """The vision estimate of the device: ``frame`` (object frame in ``O``), and in the object
    frame the middle of the tab's underside ``tab``, the tab's length ``tab_length`` (m) and a
    point of the hinge axis ``hinge`` (the axis is the object's y)."""

    frame: Pose
    tab: tuple[float, float, float]
    tab_length: float
    hinge: tuple[float, float, float]


@dataclass
class LidResult:
    """The skill's own account: verdict, reason, time to the verdict (s), contacts made, the
    largest ``F_n`` (N) and the rise of the tip at the release (m)."""

    success: bool
    reason: LidReason
    duration_s: float
    contacts: int
    peak_force: float
    rise: float


@dataclass(frozen=True)
class _Pressed:
    """One episode of force control: whether contact came, the tip's rise above the contact
    when it went (m), the pressing time (s), the contact point in ``O`` (m) and the peak ``F_n`` (N)."""

    touched: bool
    rise: float
    time: float
    point: FloatArray
    peak: float


class LidOpening:
    """The lid skill of the module docstring.

    Args:
        target: the vision estimate of the socket.
        config: the parameters.
        dt: control period (s).
    """

    name = "lid_opening"
    signal_names = ("F_n", "F_d", "force_control", "rise")

    def __init__(self, target: LidTarget, config: LidConfig | None = None, dt: float = 0.001) -> None:
        self.target = target
        self.config = config or LidConfig()
        self.dt = dt
        self.frame = ObjectFrame(target.frame)
        self.signals = np.zeros(len(self.signal_names))
        self._z = self.frame.R[:, 2]
        self._step = np.zeros(3)

    def _f_n(self, state: RobotState) -> float:
        return -float(self.frame.force(state)[2])

    def run(self, state: RobotState) -> SkillRun[LidResult]:
        cfg = self.config
        t0 = state.t
        ref = Reference.hold(state, np.asarray(cfg.stiffness), phase="approach")
        tab = np.asarray(self.target.tab, dtype=float)
        under = tab - np.array([0.0, 0.0, cfg.peg_radius + cfg.clearance])
        outside = under + np.array([self.target.tab_length / 2 + cfg.standoff, 0.0, 0.0])
        quat = self.frame.grip(state.quat, math.pi / 2 - math.radians(cfg.tilt_deg))
        above = outside + np.array([0.0, 0.0, 0.02])
        state = yield from move_to(ref, state, self.frame.point(above), quat, speed=0.1)
        state = yield from move_to(ref, state, self.frame.point(outside), speed=0.05)
        state, _ = yield from tare(ref, state, cfg.tare_time, into=self.frame.tare)
        state = yield from move_to(ref, state, self.frame.point(under), speed=0.02, phase="slide_in")
        state, _ = yield from settle_on(ref, state, self.frame.point(under), cfg.position_tolerance, cfg.settle_time)
        contacts, peak, rise = 0, 0.0, 0.0
        p_contact = self.frame.point(under)
        t_press = 0.0
        reason: LidReason = "no_release"
        seeks = 0
        for _ in range(cfg.max_contacts + cfg.max_seeks):
            state, pressed = yield from self._force_control(ref, state, t_press)
            if not pressed.touched and contacts == 0 and seeks < cfg.max_seeks:
                # Nothing above: vision put the tip beyond the tab's end. Back down under the
                # tab's nominal height and in toward the hinge by a step, and seek again.
                seeks += 1
                ref.phase = "seek"
                retry = under - np.array([seeks * cfg.seek_step, 0.0, 0.0])
                state = yield from move_to(ref, state, self.frame.point(retry - cfg.clearance * _Z),
                                           speed=0.02)
                state = yield from move_to(ref, state, self.frame.point(retry), speed=0.02)
                state, _ = yield from settle_on(ref, state, self.frame.point(retry), cfg.position_tolerance,
                                                cfg.settle_time)
                continue
            t_press += pressed.time
            peak, rise = max(peak, pressed.peak), max(rise, pressed.rise)
            if pressed.touched:
                contacts += 1
                p_contact = pressed.point
            if rise > cfg.release_rise or (not pressed.touched and peak >= cfg.f_release):
                reason = "released"
                break
            if not pressed.touched or t_press >= cfg.max_press_time:
                reason = "no_contact" if peak < cfg.f_release else "no_release"
                break
            ref.phase = "recontact"
            state = yield from move_to(ref, state, p_contact - 0.5 * cfg.clearance * self._z, speed=0.01)
        result = LidResult(reason == "released", reason, state.t - t0, contacts, peak, rise)
        if result.success:
            state = yield from self._open(ref, state)
        yield from move_to(ref, state, ref.p_d + self.frame.R @ np.array([cfg.standoff + self.target.tab_length,
                                                                          0.0, 0.0]), speed=0.03, phase="retract")
        return result

    def _force_control(self, ref: Reference, state: RobotState,
                       t_pressed: float) -> SkillRun[tuple[RobotState, _Pressed]]:
        """Velocity-resolved force control along +z until contact is lost or never comes; the
        force pattern continues from ``t_pressed`` (s) of earlier pressing."""
        cfg = self.config
        sig = self.signals
        sig[2] = 1.0
        z = self._z
        state, touched, drag = yield from guarded_move(ref, state, cfg.seek_speed * z, self._f_n, cfg.f_contact,
                                                       cfg.seek_distance, phase="force_control")
        p_touch = state.p.copy()
        if not touched:
            ref.p_d[:] = state.p
            sig[2] = sig[3] = 0.0
            return state, _Pressed(False, 0.0, 0.0, p_touch, 0.0)
        t_touch, z_touch, t_lost, peak = state.t, float(z @ state.p), 0.0, 0.0
        g_rate = cfg.offset_gain * cfg.force_amplitude / cfg.cycle_time
        omega = 2.0 * math.pi / cfg.cycle_time
        while True:
            f_n = self._f_n(state) - drag  # the tab's force: the joints' friction read as drag is not
            height = float(z @ state.p)
            t = state.t - t_touch + t_pressed
            f_d = min(cfg.f_start + g_rate * t + cfg.force_amplitude * math.sin(omega * t), cfg.f_max)
            peak = max(peak, f_n)
            t_lost = t_lost + self.dt if f_n < cfg.f_lost else 0.0
            # A tip that has risen ``release_rise`` while pressing has the latch behind it; the
            # force control stops there rather than chase a drag that grows with the speed.
            if t_lost >= cfg.lost_time or t >= cfg.max_press_time or height - z_touch > cfg.release_rise:
                ref.p_d[:] = state.p
                sig[2] = 0.0
                rise = height - z_touch
                sig[3] = rise
                return state, _Pressed(True, rise, t - t_pressed, p_touch, peak)
            speed = min(max(cfg.k_f * (f_d - f_n), -cfg.speed_max), cfg.speed_max)
            np.multiply(z, speed * self.dt, out=self._step)
            ref.p_d += self._step
            sig[0], sig[1] = f_n, f_d
            state = yield ref

    def _open(self, ref: Reference, state: RobotState) -> SkillRun[RobotState]:
        """Swing the tip along the tab's arc about the estimated hinge (the object's y axis)."""
        hinge = self.frame.point(self.target.hinge)
        arm = ref.p_d - hinge
        y = self.frame.R[:, 1]
        for angle in np.linspace(0.0, math.radians(self.config.open_angle_deg), 4)[1:]:
            turn = Pose(np.zeros(3), quat_from_rotvec(-angle * y)).R
            state = yield from move_to(ref, state, hinge + turn @ arm, speed=0.04, phase="open")
        return (yield from hold(ref, state, 0.3))
