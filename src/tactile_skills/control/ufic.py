"""Unified force-impedance control with stiffness and force shaping (seed A.1, A.2, A.5, A.6).

The torque law of seed A.2 eq. (2) (gravity is compensated by the backend)::

    τ = τ_imp + τ_ff + τ_frc
    τ_imp = Jᵀ (K_C x̃ + D_C ẋ̃ + Λ ẍ_d) + c(q, q̇) + τ_null,   K_C = ρ_imp K_max   (eq. (3), (6))
    τ_ff  = Jᵀ f_ff                                                                (eq. (20))
    τ_frc = ρ_frc Jᵀ blockdiag(R, R) f_frc^ee                                       (eq. (9)–(11))

with the impedance law of :mod:`~tactile_skills.control.impedance` (``K_max`` is the
reference's stiffness), the force PID of :mod:`~tactile_skills.control.force` on the
reference's ``wrench_d`` (task frame), ``ρ_imp`` and ``ρ_frc`` from
:mod:`~tactile_skills.control.shaping`, and optionally the energy tank of
:mod:`~tactile_skills.control.energy_tank` on the force term.

Re-anchoring (seed A.2 II-B and Experiment 2): "when the robot is fully compliant it becomes
adjustable to the environment; after reaching its maximum stiffness ... it restarts the
desired motion from its current configuration". With ``reanchor`` on, the controller keeps an
offset ``δ`` so that the effective reference is ``x_d + δ`` (and the expected contact point
``x_c + δ``); ``δ`` is reset to put the reference on the robot (``x̃ = 0``) while ``ρ_imp`` is
below ``anchor_threshold`` (the robot is adjustable), and whenever the interaction has ended
(the shaping dynamics would raise ``ρ_imp``) but the stability guard forbids it because
``x̃ ≠ 0`` — the guard of A.2 eq. (17)–(19) lets the stiffness rise only at zero error, and the
re-anchoring is what makes the error zero. The skill's motion then continues from where the
environment put the tool.

The four controllers of seed A.2 Experiment 1 are configurations of this class
(:func:`seed_controller`).
"""

from __future__ import annotations

import math
from typing import Literal

import mujoco
import numpy as np
from pydantic import Field

from tactile_skills.config import Config
from tactile_skills.control.energy_tank import EnergyTank, EnergyTankConfig
from tactile_skills.control.force import ForcePID, ForcePIDConfig
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import (
    ForceShapingConfig,
    ImpedanceShaping,
    ImpedanceShapingConfig,
    contact_shaping,
    deviation_shaping,
    pre_contact_shaping,
)
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.state import RobotState

SEED_CONTROLLERS = ("impedance", "force", "force_impedance", "adaptive_ufic")


class UFICConfig(Config):
    """What the unified controller includes.

    Attributes:
        force: the force PID, or ``None`` for no force control (pure impedance).
        impedance_shaping: the ``ρ_imp`` dynamics, or ``None`` for ``ρ_imp ≡ 1``.
        force_shaping: the ``ρ_frc`` function.
        tank: an energy tank on the force term, or ``None``.
        reanchor: follow the robot with the reference while compliant (see module docstring).
        reanchor_orientation: re-anchor the orientation too (otherwise only the position).
        anchor_threshold: ``ρ_imp`` below which the reference follows the robot.
        task_frame: ``tcp`` (the seed's ee frame) or ``reference`` (``ref.quat_task``).
    """

    force: ForcePIDConfig | None = ForcePIDConfig()
    impedance_shaping: ImpedanceShapingConfig | None = None
    force_shaping: ForceShapingConfig = ForceShapingConfig(form="none")
    tank: EnergyTankConfig | None = None
    reanchor: bool = False
    reanchor_orientation: bool = True
    anchor_threshold: float = Field(0.05, ge=0.0, le=1.0)
    task_frame: Literal["tcp", "reference"] = "tcp"


class UnifiedForceImpedance:
    """The unified force-impedance law of the module docstring.

    ``signals``: ``rho_imp, rho_frc, rho_pc, rho_c, S, tank_energy, f_frc_x, f_frc_y, f_frc_z,
    anchor_x, anchor_y, anchor_z`` (force in ``O``, anchor offset ``δ`` in m).
    """

    signal_names = ("rho_imp", "rho_frc", "rho_pc", "rho_c", "S", "tank_energy", "f_frc_x", "f_frc_y", "f_frc_z",
                    "anchor_x", "anchor_y", "anchor_z")

    def __init__(self, config: UFICConfig | None = None, name: str = "ufic", dt: float = 0.001) -> None:
        self.config = config or UFICConfig()
        self.name = name
        self.dt = dt
        cfg = self.config
        self.impedance = CartesianImpedance()
        self.pid = ForcePID(cfg.force) if cfg.force is not None else None
        self.shaping = ImpedanceShaping(cfg.impedance_shaping) if cfg.impedance_shaping is not None else None
        self.tank = EnergyTank(cfg.tank) if cfg.tank is not None else None
        self.signals = np.zeros(len(self.signal_names))
        self.rho_imp = 1.0
        self.rho_frc = 1.0
        self._eff = Reference()
        self._anchor_p = np.zeros(3)
        self._anchor_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._anchored = False
        self._stiffness = np.zeros(6)
        self._wrench = np.zeros(6)
        self._f_task = np.zeros(6)
        self._f_ext_task = np.zeros(6)
        self._f_frc = np.zeros(6)
        self._R = np.eye(3)
        self._qtmp = np.zeros(4)
        self._error_norm = 0.0
        self._f_ext_task_23 = self._f_ext_task.reshape(2, 3)
        self._f_task_23 = self._f_task.reshape(2, 3)
        self._f_frc_23 = self._f_frc.reshape(2, 3)
        self._wrench_d_23 = self._eff.wrench_d.reshape(2, 3)
        self._state_seen: RobotState | None = None
        self._w_ext_23 = np.zeros((2, 3))

    def reset(self, state: RobotState) -> None:
        self.impedance.reset(state)
        if self.pid is not None:
            self.pid.reset()
        if self.shaping is not None:
            self.shaping.reset()
        if self.tank is not None:
            self.tank.reset()
        self.rho_imp = self.shaping.rho if self.shaping is not None else 1.0
        self.rho_frc = 1.0
        self._anchor_p[:] = 0.0
        self._anchor_q[:] = (1.0, 0.0, 0.0, 0.0)
        self._anchored = False

    def _wants_anchor(self, state: RobotState, ref: Reference) -> bool:
        """Below the anchor threshold, or ready to re-stiffen but blocked by the guard (last tick's S)."""
        if self.rho_imp < self.config.anchor_threshold:
            return True
        s = self.shaping
        return (s is not None and s.config.guard and s.would_rise(s.S)
                and self._error_norm > s.config.guard_tolerance)

    def _effective_reference(self, state: RobotState, ref: Reference) -> Reference:
        eff = self._eff
        eff.packed[:] = ref.packed
        if not self.config.reanchor:
            return eff
        if self._wants_anchor(state, ref):
            self._anchored = True
            np.subtract(state.p, ref.p_d, out=self._anchor_p)
            if self.config.reanchor_orientation:
                mujoco.mju_negQuat(self._qtmp, ref.quat_d)
                mujoco.mju_mulQuat(self._anchor_q, state.quat, self._qtmp)
        if not self._anchored:  # no offset yet: the reference as given
            return eff
        np.add(eff.p_d, self._anchor_p, out=eff.p_d)
        np.add(eff.p_contact, self._anchor_p, out=eff.p_contact)
        mujoco.mju_mulQuat(eff.quat_d, self._anchor_q, ref.quat_d)
        return eff

    def _task_rotation(self, state: RobotState, ref: Reference) -> FloatArray:
        if self.config.task_frame == "tcp":
            return state.R
        mujoco.mju_quat2Mat(self._R.reshape(9), ref.quat_task)
        return self._R

    def _force_shaping(self, state: RobotState, ref: Reference, f_d_base: FloatArray) -> tuple[float, float, float]:
        cfg = self.config.force_shaping
        if cfg.form == "none":
            return 1.0, 1.0, 1.0
        if cfg.form == "deviation":
            norm = math.sqrt(float(np.dot(f_d_base[:3], f_d_base[:3])))
            along = float(np.dot(f_d_base[:3], self.impedance.pose_error[:3])) / norm if norm > 0 else 0.0
            return deviation_shaping(along, cfg.delta_frc), 1.0, 1.0
        rho_pc = pre_contact_shaping(ref.p_contact[2] - state.p[2], cfg.x_min, cfg.delta_pc)
        alignment = -float(np.dot(f_d_base[:3], self.impedance.pose_error[:3]))
        rho_c = contact_shaping(alignment, cfg.s_min, cfg.delta_c)
        return self.rho_imp * rho_pc * rho_c, rho_pc, rho_c

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        eff = self._effective_reference(state, ref)
        imp = self.impedance
        k = self._stiffness
        np.multiply(eff.stiffness, self.rho_imp, out=k)
        w = imp.impedance_wrench(state, eff, k, self._wrench)
        if self.shaping is not None:
            s = self.shaping
            if s.config.form == "metric":
                S = s.metric(state.wrench_ext_O, imp.pose_error)
            else:
                S = s.energy(state.Lambda, imp.velocity_error, k, imp.pose_error)
            e = imp.pose_error
            self._error_norm = math.sqrt(float(np.dot(e, e)))
            self.rho_imp = s.step(S, self._error_norm, self.dt)
        w += eff.wrench_ff
        rho_frc = rho_pc = rho_c = 0.0
        f_frc = self._f_frc
        f_frc[:] = 0.0
        if self.pid is not None:
            R = self._task_rotation(state, eff)
            # F_ext in the task frame, and f_d rotated to O for the shaping functions.
            if state is not self._state_seen:  # views of the backend's reused state object
                self._state_seen = state
                self._w_ext_23 = state.wrench_ext_O.reshape(2, 3)
            np.matmul(self._w_ext_23, R, out=self._f_ext_task_23)
            np.matmul(self._wrench_d_23, R.T, out=self._f_task_23)
            rho_frc, rho_pc, rho_c = self._force_shaping(state, eff, self._f_task)
            f_ee = self.pid.update(eff.wrench_d, self._f_ext_task, self.dt, integrate=rho_frc > 1e-3)
            np.matmul(f_ee.reshape(2, 3), R.T, out=self._f_frc_23)
            f_frc *= rho_frc
            if self.tank is not None:
                p_diss = float(np.dot(imp.velocity_error, imp.damping_wrench))
                beta = self.tank.step(p_diss, float(np.dot(state.twist, f_frc)), self.dt)
                f_frc *= beta
            w += f_frc
        self.rho_frc = rho_frc
        sig = self.signals
        sig[0] = self.rho_imp
        sig[1] = rho_frc
        sig[2] = rho_pc
        sig[3] = rho_c
        sig[4] = self.shaping.S if self.shaping is not None else 0.0
        sig[5] = self.tank.energy if self.tank is not None else 0.0
        sig[6:9] = f_frc[:3]
        sig[9:12] = self._anchor_p
        return imp.joint_torque(state, eff, w)


def seed_controller(kind: str, dt: float = 0.001, tank: bool = False) -> UnifiedForceImpedance:
    """The controllers compared in seed A.2 Experiment 1, with the Table I parameters.

    * ``impedance``: no force control, constant stiffness.
    * ``force``: the force PID on ``f_d``; the skill commands zero stiffness along the
      force axis (pure force control there).
    * ``force_impedance``: the force PID plus impedance with the low insertion stiffness
      ``K_x,fc`` of Table I; no shaping.
    * ``adaptive_ufic``: metric impedance shaping (``S_t`` of Table I), unified force shaping
      ``ρ_frc = ρ_imp ρ_pc ρ_c`` and re-anchoring.

    The stiffness itself comes from the skill's reference (the experiments set Table I's).
    """
    if kind == "impedance":
        return UnifiedForceImpedance(UFICConfig(force=None), name=kind, dt=dt)
    tank_cfg = EnergyTankConfig() if tank else None
    if kind in ("force", "force_impedance"):
        return UnifiedForceImpedance(UFICConfig(tank=tank_cfg), name=kind, dt=dt)
    if kind == "adaptive_ufic":
        return UnifiedForceImpedance(
            UFICConfig(impedance_shaping=ImpedanceShapingConfig(form="metric"),
                       force_shaping=ForceShapingConfig(form="unified"), tank=tank_cfg, reanchor=True),
            name=kind, dt=dt)
    raise ConfigError(f"unknown seed controller {kind!r}; known: {', '.join(SEED_CONTROLLERS)}")
