"""Removing a battery from its PCB by rocking it loose (seed 5.3).

"The battery needs to be pushed back and forth with gradually increasing force impulses ...
the forces are monitored, and the motion is stopped when the object is freely moving (no
opposing force)." The tool is the peg (:class:`~tactile_skills.sim.tools.PegTool`) held
straight down; its side pushes the battery's flank at the height of the battery's axis, so the
push goes through the axis (no roll) into the contacts that hold it. Frames as in
:mod:`tactile_skills.skills.levering`: the estimated object frame of the device
(``docs/devices.md``: x across the battery — the rocking direction — y along its axis, z up),
known from vision only (:class:`RockTarget`).

Algorithm
---------
Alternating sides ``s = −1, +1, −1, …`` (the side of the battery the peg pushes from):

1. *Hop* over the battery to side ``s`` (up, across, down), ``standoff`` from its flank, at
   the push height.
2. *Touch*: the wrench tared in free air beside the battery, a guarded move toward it until
   the contact force ``F_n`` (the battery pushing the peg back, along the push direction
   ``d = −s x``) rises ``f_contact`` above the move's own drag (the joints' friction reads as
   a force opposing any motion on a real arm; :func:`~tactile_skills.skills.moves.guarded_move`).
3. *Impulse* ``k``: the reference holds the touch point while a feed-forward force along ``d``
   (seed A.7 eq. (9)) rises and falls as a half sine of peak ``F_k = f_start + k · f_step``
   over ``impulse_time`` — the gradually increasing impulses.
4. *Free*: if during an impulse the peg travels more than ``free_travel`` past the touch point
   while ``F_n`` stays below ``free_ratio`` of the commanded force, nothing opposes the push
   any more: the battery moves freely. Otherwise the peg backs off and the next impulse comes
   from the other side.
5. *Both ends*: a battery still held by one contact swings freely about it, so after the
   middle moved freely each end is pushed too (from the side the battery moved away from,
   impulses growing on; at a held end the push loads the last contact directly, which a small
   push would only swing about): the motion stops, with the verdict, when neither end opposes
   a push.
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
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import guarded_move, move_to
from tactile_skills.skills.object_frame import ObjectFrame
from tactile_skills.skills.tare import tare

RockReason = Literal["free", "lost", "no_release"]


class RockConfig(Config):
    """Parameters of the rocking skill (seed 5.3 gives none).

    Attributes:
        peg_radius: radius of the peg (m).
        push_below_axis: the tip goes this far below the battery's axis (m), so the peg's side
            touches the flank at the axis' height.
        standoff: gap to the flank before each touch (m).
        hop_clearance: height above the battery's top when crossing it (m).
        touch_speed: speed of the guarded touch (m/s).
        f_contact: contact force that ends the touch (N).
        f_start: peak of the first impulse (N).
        f_step: growth of the peak from one impulse to the next (N).
        f_max: largest impulse (N).
        impulse_time: duration of one impulse (s).
        free_travel: travel past the touch point that, with no opposing force, means free (m).
        free_ratio: "no opposing force": ``F_n`` below this fraction of the commanded force.
        end_margin: the ends are pushed this far inside the battery's ends (m).
        end_reach: extra reach of the touch at the ends, where the battery may have swung away (m).
        max_impulses: impulses before giving up.
        stiffness: Cartesian stiffness (N/m ×3, N·m/rad ×3), isotropic per block.
        tare_time: the wrench estimate is averaged this long, still and in free air, before each
            contact, as the baseline the contact forces are read against (s): a real arm's
            estimate is off by a few newtons (:mod:`tactile_skills.skills.tare`).
    """

    peg_radius: PositiveFloat = Field(0.0015, le=0.02)
    push_below_axis: float = Field(0.003, ge=0.0, le=0.02)
    standoff: PositiveFloat = Field(0.004, le=0.03)
    hop_clearance: PositiveFloat = Field(0.005, le=0.05)
    touch_speed: PositiveFloat = Field(0.01, le=0.05)
    f_contact: PositiveFloat = Field(1.0, le=20.0)
    f_start: PositiveFloat = Field(6.0, le=100.0)
    f_step: PositiveFloat = Field(3.0, le=50.0)
    f_max: PositiveFloat = Field(80.0, le=200.0)
    impulse_time: PositiveFloat = Field(0.3, le=5.0)
    free_travel: PositiveFloat = Field(0.003, le=0.05)
    free_ratio: float = Field(0.3, gt=0.0, lt=1.0)
    end_margin: PositiveFloat = Field(0.002, le=0.05)
    end_reach: PositiveFloat = Field(0.01, le=0.05)
    max_impulses: PositiveInt = Field(40, le=500)
    stiffness: tuple[float, float, float, float, float, float] = (1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0)
    tare_time: PositiveFloat = Field(0.2, le=5.0)


@dataclass(frozen=True)
class RockTarget:
    """The vision estimate of the device: ``frame`` (object frame in ``O``), the battery's centre
    ``battery`` in the object frame (m; its axis is the object's y), its ``radius`` and
    ``length`` (m)."""

    frame: Pose
    battery: tuple[float, float, float]
    radius: float
    length: float


@dataclass
class RockResult:
    """The skill's own account: verdict, reason, time to the verdict (s), impulses given, the
    peak commanded force of the last impulse (N) and the largest ``F_n`` measured (N)."""

    success: bool
    reason: RockReason
    duration_s: float
    impulses: int
    last_impulse: float
    peak_force: float


@dataclass(frozen=True)
class _Rocked:
    """Where rocking at one place ended: the side pushed from, impulses so far, the peak
    ``F_n`` (N), whether the battery moved freely, whether it was lost (no touch), the peak
    commanded in the last impulse (N)."""

    side: float
    impulses: int
    peak: float
    free: bool
    lost: bool = False
    last_force: float = 0.0


class Rocking:
    """The rocking skill of the module docstring.

    Args:
        target: the vision estimate of the device.
        config: the parameters.
        dt: control period (s).
    """

    name = "rocking"
    #: ``F_n``, ``F_cmd`` (N) and ``travel`` (m) during impulses (0 between them), ``side`` pushed from.
    signal_names = ("F_n", "F_cmd", "travel", "side")

    def __init__(self, target: RockTarget, config: RockConfig | None = None, dt: float = 0.001) -> None:
        self.target = target
        self.config = config or RockConfig()
        self.dt = dt
        self.frame = ObjectFrame(target.frame)
        self.signals = np.zeros(len(self.signal_names))
        self._d = np.zeros(3)
        self._dp = np.zeros(3)
        self._side = -1.0
        self._quat = np.array([0.0, 1.0, 0.0, 0.0])

    def _f_n(self, state: RobotState) -> float:
        """The battery pushing the peg back toward its side ``s`` (N)."""
        return self._side * float(self.frame.force(state)[0])

    def run(self, state: RobotState) -> SkillRun[RockResult]:
        cfg = self.config
        t0 = state.t
        ref = Reference.hold(state, np.asarray(cfg.stiffness), phase="approach")
        self._quat = self.frame.grip(state.quat)
        centre = np.asarray(self.target.battery, dtype=float)
        state, rock = yield from self._rock(ref, state, float(centre[1]), _Rocked(-1.0, 0, 0.0, False), True)
        ends = [float(centre[1]) + e * (self.target.length / 2 - cfg.end_margin) for e in (-1.0, 1.0)]
        for y in ends if rock.free else []:
            state, rock = yield from self._rock(ref, state, y, rock, False)
            if not rock.free:
                break
        reason: RockReason = "free" if rock.free else ("lost" if rock.lost else "no_release")
        result = RockResult(rock.free, reason, state.t - t0, rock.impulses, rock.last_force, rock.peak)
        ref.phase = "retract"
        yield from move_to(ref, state, ref.p_d + (self.target.radius + cfg.hop_clearance) * self.frame.R[:, 2],
                           speed=0.05)
        return result

    def _force(self, k: int) -> float:
        """Peak of impulse ``k`` (N)."""
        cfg = self.config
        return min(cfg.f_start + max(k, 0) * cfg.f_step, cfg.f_max)

    def _rock(self, ref: Reference, state: RobotState, y: float, before: _Rocked,
              middle: bool) -> SkillRun[tuple[RobotState, _Rocked]]:
        """Impulses at ``y`` along the battery until it moves freely there.

        At the middle the impulses alternate sides; at an end (``middle`` false, after the
        battery moved freely at the middle) they come from the side it moved away from, and
        no battery within reach counts as free too: nothing opposes the push there."""
        cfg = self.config
        centre = np.asarray(self.target.battery, dtype=float)
        r = self.target.radius
        offset = r + cfg.peg_radius + cfg.standoff
        push_z = centre[2] - cfg.push_below_axis
        hop_z = centre[2] + r + cfg.hop_clearance
        reach = cfg.standoff + 2 * cfg.peg_radius + (0.0 if middle else cfg.end_reach)
        side, k, peak = before.side, before.impulses, before.peak
        while k < cfg.max_impulses:
            side_x = centre[0] + side * offset
            ref.phase = "hop"
            up = self.frame.local(ref.p_d)
            up[2] = max(up[2], hop_z)
            state = yield from move_to(ref, state, self.frame.point(up), self._quat, speed=0.08)
            state = yield from move_to(ref, state, self.frame.point([side_x, y, hop_z]), speed=0.08)
            state = yield from move_to(ref, state, self.frame.point([side_x, y, push_z]), speed=0.05)
            state, _ = yield from tare(ref, state, cfg.tare_time, into=self.frame.tare)
            np.multiply(self.frame.R[:, 0], -side, out=self._d)
            self._side = self.signals[3] = side
            state, touched, _ = yield from guarded_move(ref, state, cfg.touch_speed * self._d, self._f_n,
                                                        cfg.f_contact, reach, phase="touch")
            if not touched:
                return state, _Rocked(side, k, peak, not middle, middle, before.last_force)
            force = self._force(k)
            state, free, f_peak = yield from self._impulse(ref, state, force)
            k += 1
            peak = max(peak, f_peak)
            if free:
                return state, _Rocked(side, k, peak, True, last_force=force)
            state = yield from move_to(ref, state, ref.p_d - cfg.standoff * self._d, speed=0.05, phase="back_off")
            if middle:
                side = -side
        return state, _Rocked(side, k, peak, False, last_force=self._force(k - 1))

    def _impulse(self, ref: Reference, state: RobotState, force: float) -> SkillRun[tuple[RobotState, bool, float]]:
        """One half-sine impulse of peak ``force`` along ``d``; returns ``(state, free, peak F_n)``."""
        cfg = self.config
        ref.phase = "impulse"
        p_touch: FloatArray = state.p.copy()
        ref.p_d[:] = p_touch
        t0 = state.t
        peak = 0.0
        sig = self.signals
        free = False
        while state.t - t0 < cfg.impulse_time:
            f_cmd = force * math.sin(math.pi * (state.t - t0) / cfg.impulse_time)
            f_n = self._f_n(state)
            np.subtract(state.p, p_touch, out=self._dp)
            travel = float(self._d @ self._dp)
            peak = max(peak, f_n)
            sig[0], sig[1], sig[2] = f_n, f_cmd, travel
            free = travel > cfg.free_travel and f_n < cfg.free_ratio * f_cmd
            if free:
                break
            np.multiply(self._d, f_cmd, out=ref.wrench_ff[:3])
            state = yield ref
        ref.wrench_ff[:] = 0.0
        ref.p_d[:] = state.p
        sig[:3] = 0.0
        return state, free, peak
