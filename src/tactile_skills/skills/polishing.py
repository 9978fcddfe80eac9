"""Polishing a flat surface, taught by physical interaction (seed A.1, Algorithm 1, Experiments I–III).

The skill is Algorithm 1 of seed A.1 in the primitive skeleton of
:mod:`~tactile_skills.skills.primitives`:

* ``P1`` contact initiation: approach the start of the polishing motion, tare the wrench
  estimate there (still, in free air: a real arm's estimate is off by a few newtons,
  :mod:`tactile_skills.skills.tare`), then search along the surface normal with the force policy
  ``f_d`` active until the surface holds the tool (free motion, Experiment I: just move to the
  start); every force below is the tared one;
* ``P2`` manipulation: a periodic DMP drives the TCP's x and y in ``O`` at the AFO's frequency
  ``Ω``, the reference holds ``inset`` below the contact point along the normal, and the robot
  presses with ``f_d`` (5 N in Experiments II–III). The motion is learned online by
  :class:`~tactile_skills.motion.teaching.PeriodicMotionLearner` from the measured TCP motion,
  gated by ``1 − ρ_imp``: it adapts while a person's interaction has made the robot compliant
  (stiffness shaping, A.1 eq. (19)–(23)) and freezes when the robot is autonomous again;
* ``P3`` contact termination: release the force and lift off.

Transitions: ``P1 —contact/reached→ P2 —done→ P3 —done→ success``; ``P2 —contact_lost
(ρ_frc < 1)→ P1`` restores a lost contact; ``P1 —no_contact→ failure``.

The skill reads ``RobotState`` and the controller's shaping values ``ρ_imp``, ``ρ_frc`` (as
Algorithm 1's parameter server does); run it under
:class:`~tactile_skills.control.ufic.UnifiedForceImpedance` with energy impedance shaping
(``ImpedanceShapingConfig(form="energy", guard=False)``, A.1 has no stability guard), deviation
force shaping (A.1 eq. (9)) and ``task_frame="reference"``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, NonNegativeFloat, PositiveFloat

from tactile_skills.config import Config
from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, as_quat
from tactile_skills.motion.periodic_dmp import PeriodicDMP
from tactile_skills.motion.teaching import AfoGate, PeriodicMotionLearner
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.press import DOWN
from tactile_skills.skills.primitives import (
    FAILURE,
    SUCCESS,
    ContactInitiation,
    ContactTermination,
    ParameterServer,
    PeriodicManipulation,
    PrimitiveSequence,
    SequenceResult,
    ShapingSignals,
    TactilePrimitive,
)

NonNeg6 = tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat, NonNegativeFloat, NonNegativeFloat,
                NonNegativeFloat]


class PolishingConfig(Config):
    """Parameters of the polishing skill (seed A.1 values where the seed gives them).

    Attributes:
        contact: polish in contact (P1 searches the surface, P2 presses); False for Experiment I's
            free motion.
        f_d: desired normal force (N), A.1 Experiment II: 5 N.
        duration: total manipulation time before contact termination (s).
        stiffness: ``K_max`` of A.1 eq. (19) (N/m ×3, N·m/rad ×3).
        inset: depth of the P2 reference below the felt contact point (m).
        approach_height: height above the start at which the search begins (m).
        approach_speed: speed of the approach move (m/s).
        search_speed: speed of the guarded search for the surface (m/s).
        max_search: search length beyond the expected surface (m).
        contact_force: normal force that counts as contact (N, relative to the tare).
        tare_time: P1 averages the wrench estimate this long, still and in free air at the
            approach point, before the search (s); 0: no tare (raw forces). Contact only.
        retract_height: lift-off height of contact termination (m).
        blend_time: blend between primitives (s); also the time P2's motion takes to stop after a
            contact loss.
        ramp_time: time P2's motion takes to speed up when P2 is entered (s).
        forgetting: RLS forgetting factor ``λ`` (A.1: 0.9995).
        afo_coupling: AFO coupling ``a`` (A.1: 50); afo_mu: learning rate ``μ`` (A.1: 1 /s);
            n_fourier: Fourier components ``M`` (A.1: 1).
        afo_gate: where ``1 − ρ_imp`` enters eq. (24) (:mod:`~tactile_skills.motion.teaching`).
    """

    contact: bool = True
    f_d: NonNegativeFloat = 5.0
    duration: PositiveFloat = 20.0
    stiffness: NonNeg6 = (1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0)
    inset: NonNegativeFloat = Field(0.002, le=0.02)
    approach_height: NonNegativeFloat = 0.03
    approach_speed: PositiveFloat = 0.1
    search_speed: PositiveFloat = 0.01
    max_search: NonNegativeFloat = 0.08
    contact_force: PositiveFloat = 2.0
    tare_time: NonNegativeFloat = Field(0.2, le=5.0)
    retract_height: NonNegativeFloat = 0.05
    blend_time: NonNegativeFloat = 0.3
    ramp_time: NonNegativeFloat = 1.0
    forgetting: float = Field(0.9995, gt=0.0, le=1.0)
    afo_coupling: PositiveFloat = 50.0
    afo_mu: PositiveFloat = 1.0
    n_fourier: int = Field(1, ge=1, le=10)
    afo_gate: AfoGate = "coupling"


@dataclass
class PolishingResult:
    """What the skill ends with.

    Attributes:
        sequence: outcome, final event and the primitive visits.
        Omega: the learned frequency (rad/s).
        weights: the learned DMP weights ``ω`` ``(N, 2)`` (a copy).
        contact_losses: how often ``P2`` handed back to ``P1``.
    """

    sequence: SequenceResult
    Omega: float
    weights: FloatArray
    contact_losses: int

    @property
    def success(self) -> bool:
        return self.sequence.success


class PolishingSkill:
    """Algorithm 1 of seed A.1 (module docstring).

    Args:
        motion: the initial periodic motion of the TCP's x and y in ``O`` (m), a 2-D
            :class:`~tactile_skills.motion.periodic_dmp.PeriodicDMP` (e.g. from
            :func:`~tactile_skills.motion.teaching.closed_curve_dmp`); it is learned in place.
        Omega0: its frequency (rad/s), > 0.
        height: expected surface height (contact) or drawing height (free motion) in ``O`` (m).
        shaping: the controller's ``ρ_imp``, ``ρ_frc``.
        config: the parameters.
        quat: TCP orientation (default: pointing down).

    ``signals``: the active primitive's index, the blend weight, ``Ω`` (rad/s), the learning
    gate ``1 − ρ_imp`` and the estimated normal force relative to the tare (N).
    """

    name = "polishing"
    signal_names = ("primitive", "blend", "Omega", "learning_gate", "f_normal")

    def __init__(self, motion: PeriodicDMP, Omega0: float, height: float, shaping: ShapingSignals,
                 config: PolishingConfig | None = None, quat: ArrayLike = DOWN) -> None:
        if motion.n_dims != 2:
            raise ConfigError(f"the polishing motion must be 2-D (x, y in O), got {motion.n_dims} dimensions")
        if not np.isfinite(height):
            raise ConfigError(f"height must be a finite height in O (m), got {height!r}")
        self.config = cfg = config or PolishingConfig()
        self.shaping = shaping
        self.learner = PeriodicMotionLearner(motion, Omega0, n_fourier=cfg.n_fourier, mu=cfg.afo_mu,
                                             a=cfg.afo_coupling, forgetting=cfg.forgetting, afo_gate=cfg.afo_gate)
        start = np.array([motion.start[0], motion.start[1], height])
        self.server = ParameterServer(shaping=shaping, x_g=start, f_d=cfg.f_d if cfg.contact else 0.0)
        self.manipulation = PeriodicManipulation(self.server, self.learner, axes=(0, 1), duration=cfg.duration,
                                                 inset=cfg.inset, contact=cfg.contact, ramp_time=cfg.ramp_time,
                                                 stop_time=cfg.blend_time)
        primitives: list[TactilePrimitive] = [
            ContactInitiation(self.server, cfg.approach_height, cfg.approach_speed, cfg.search_speed,
                              cfg.max_search, cfg.contact_force, search=cfg.contact, quat=as_quat(quat),
                              tare_time=cfg.tare_time, inset=cfg.inset),
            self.manipulation,
            ContactTermination(self.server, cfg.retract_height),
        ]
        transitions = {("P1", "contact"): "P2", ("P1", "reached"): "P2", ("P1", "no_contact"): FAILURE,
                       ("P2", "contact_lost"): "P1", ("P2", "done"): "P3", ("P3", "done"): SUCCESS}
        self.sequence = PrimitiveSequence(self.name, primitives, transitions, blend_time=cfg.blend_time,
                                          stiffness=cfg.stiffness)
        self.signals = np.zeros(len(self.signal_names))

    def _update_signals(self, state: RobotState) -> None:
        sig = self.signals
        sig[:2] = self.sequence.signals
        sig[2] = self.learner.Omega
        sig[3] = 1.0 - self.shaping.rho_imp
        sig[4] = self.server.normal_force(state)

    def run(self, state: RobotState) -> SkillRun[PolishingResult]:
        gen = self.sequence.run(state)
        ref: Reference = next(gen)
        try:
            while True:
                self._update_signals(state)
                state = yield ref
                ref = gen.send(state)
        except StopIteration as done:
            seq: SequenceResult = done.value
        finally:
            gen.close()
        losses = sum(1 for (_, prev), (_, name) in itertools.pairwise(seq.visits) if name == "P1" and prev == "P2")
        return PolishingResult(seq, self.learner.Omega, self.learner.dmp.weights.copy(), losses)
