"""Press a surface with a commanded force under impedance control (the first demo skill).

Phases: ``approach`` (move above the target), ``tare`` (hold still above it and capture the
free-motion baseline of the wrench estimate, :mod:`tactile_skills.skills.tare`), ``descend``
(guarded move down until the tared contact force exceeds ``contact_threshold``), ``press``
(hold the contact pose and add the feed-forward wrench ``f_ff = [0, 0, −(force + F̂_z,0)]``;
with the reference at the contact point the impedance spring adds only what the surface
yields), ``retract``.

The skill reads only the robot's estimated external wrench; it knows the surface height only
roughly (``target`` may be off by centimetres along z). Taring is what an integrator does on a
real Franka, whose estimate is off by a few newtons in free motion: contact is detected and the
press force measured relative to the baseline, ``F̃_z = F̂_z − F̂_z,0``. The baseline is also
what the press must add to its feed-forward: in free motion the estimate reads the robot's
gravity model error ``ĝ − g`` (mapped to the TCP) as an apparent external force, which the
impedance spring holds as a small sag; once the reference is put at the contact point that
error acts on the surface, so ``f_ff = −force`` would press with ``force − F̂_z,0``. With
``f_ff,z = −(force + F̂_z,0)`` the surface gets ``force`` and the tared estimate reads it.
``tare_time=0`` reads the raw estimate and feeds forward ``−force`` (the behaviour before
taring; ``tactile experiment sensing`` compares).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, as_quat
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to, move_until
from tactile_skills.skills.tare import WrenchTare, tare

#: TCP pointing straight down (tool z along −z of O).
DOWN = np.array([0.0, 1.0, 0.0, 0.0])


@dataclass
class PressResult:
    """What the press measured.

    Attributes:
        contacted: whether contact was found before ``max_descent``.
        contact_height: TCP height at first contact (m).
        force_mean: mean tared estimated normal force over the last ``measure_window`` s of the
            press (N); the raw estimate's mean is ``force_mean + baseline_z``.
        force_std: its standard deviation (N).
        baseline_z: the free-motion baseline ``F̂_z,0`` subtracted (N); 0 without taring.
    """

    contacted: bool
    contact_height: float
    force_mean: float
    force_std: float
    baseline_z: float = 0.0


class PressSkill:
    """Approach, find the surface by touch, press with ``force`` newtons, retract.

    Args:
        target: approximate surface point in ``O`` (m), ``(3,)``.
        force: commanded normal force (N), > 0.
        press_time: how long to press (s).
        approach_height: start height above ``target`` (m).
        descend_speed: guarded-move speed (m/s).
        contact_threshold: estimated force that signals contact (N).
        max_descent: how far below the start to search (m).
        measure_window: trailing window of the press over which the force is averaged (s).
        stiffness: Cartesian stiffness during the press (default: seed A.2 Table I).
        tare_time: how long to average the free-motion baseline above the target (s), after
            the 0.3 s settle hold; 0 reads the raw estimate (no taring).
    """

    name = "press"
    signal_names = ("f_measured_z",)

    def __init__(self, target: ArrayLike, force: float = 10.0, press_time: float = 2.0,
                 approach_height: float = 0.05, descend_speed: float = 0.02, contact_threshold: float = 2.0,
                 max_descent: float = 0.12, measure_window: float = 1.0, stiffness: ArrayLike | None = None,
                 quat: ArrayLike = DOWN, tare_time: float = 0.2) -> None:
        if not force > 0.0:
            raise ConfigError(f"press force must be > 0 N, got {force}")
        if not 0.0 < measure_window <= press_time:
            raise ConfigError(f"measure_window must be in (0, press_time={press_time}] s, got {measure_window}")
        if not 0.0 < contact_threshold < force:
            raise ConfigError(f"contact_threshold must be in (0, force={force}) N, got {contact_threshold}")
        if not tare_time >= 0.0:
            raise ConfigError(f"tare_time must be >= 0 s, got {tare_time}")
        self.target = np.asarray(target, dtype=float).reshape(3)
        self.force = float(force)
        self.press_time = float(press_time)
        self.approach_height = float(approach_height)
        self.descend_speed = float(descend_speed)
        self.contact_threshold = float(contact_threshold)
        self.max_descent = float(max_descent)
        self.measure_window = float(measure_window)
        self.stiffness = None if stiffness is None else np.asarray(stiffness, dtype=float)
        self.quat = as_quat(quat)
        self.tare_time = float(tare_time)
        #: The baseline of the current run (zero until captured, and without taring).
        self.tare = WrenchTare("wrench_ext_O")
        self.signals = np.zeros(1)

    def _contact(self, state: RobotState) -> bool:
        return self.tare.component(state, 2) > self.contact_threshold

    def run(self, state: RobotState) -> SkillRun[PressResult]:
        ref = Reference.hold(state, self.stiffness, phase="approach")
        above = self.target + np.array([0.0, 0.0, self.approach_height])
        state = yield from move_to(ref, state, above, self.quat, speed=0.15)
        state = yield from hold(ref, state, 0.3)
        self.tare.clear()
        if self.tare_time > 0.0:
            state, _ = yield from tare(ref, state, self.tare_time, settle=0.0, into=self.tare)
        state, contacted = yield from move_until(
            ref, state, np.array([0.0, 0.0, -self.descend_speed]), self._contact, self.max_descent, phase="descend"
        )
        if not contacted:
            return PressResult(False, float("nan"), 0.0, 0.0)
        contact_height = float(state.p[2])
        ref.p_d[:] = state.p
        # The baseline is the model's gravity error seen as a force at the TCP: feed it forward
        # so the tared force, not the raw one, is what the surface gets (module docstring).
        ref.wrench_ff[2] = -(self.force + self.tare.baseline[2])
        ref.phase = "press"
        forces: list[float] = []
        t_end = state.t + self.press_time
        t_measure = t_end - self.measure_window
        while state.t < t_end:
            fz = self.tare.component(state, 2)
            self.signals[0] = fz
            if state.t >= t_measure:
                forces.append(fz)
            state = yield ref
        ref.wrench_ff[:] = 0.0
        yield from move_to(ref, state, above, speed=0.1, phase="retract")
        f: FloatArray = np.asarray(forces)
        return PressResult(True, contact_height, float(f.mean()), float(f.std()), float(self.tare.baseline[2]))
