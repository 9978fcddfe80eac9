"""Unified force-impedance control with stiffness and force shaping (seed A.1, A.2, A.5, A.6).

The torque law of seed A.2 eq. (2) (gravity is compensated by the backend)::

    τ = τ_imp + τ_ff + τ_frc
    τ_imp = Jᵀ (K_C x̃ + D_C ẋ̃ + Λ ẍ_d) + c(q, q̇) + τ_null,   K_C = ρ_imp K_max   (eq. (3), (6))
    τ_ff  = Jᵀ f_ff                                                                (eq. (20))
    τ_frc = ρ_frc Jᵀ blockdiag(R, R) f_frc^ee                                       (eq. (9)–(11))

with the impedance law of :mod:`~tactile_skills.control.impedance` (``K_max`` is the
reference's stiffness) but the damping below, the force PID of
:mod:`~tactile_skills.control.force` on the reference's ``wrench_d`` (task frame), ``ρ_imp``
and ``ρ_frc`` from :mod:`~tactile_skills.control.shaping`, and optionally the energy tank of
:mod:`~tactile_skills.control.energy_tank` on the force term.

**Damping** ``D_C``. The seed keeps one positive-definite diagonal ``D_C`` while
``K_C = ρ_imp K_max`` varies (A.2 eq. (3), (6); A.1 eq. (10), (19)), and its passivity argument
rests on it: with the storage function ``S = ½ ẋ̃ᵀ M_C ẋ̃ + ½ x̃ᵀ K_C x̃`` (A.1 eq. (11),
A.2 eq. (16)) the closed loop gives ``Ṡ = −ẋ̃ᵀ D_C ẋ̃ + ½ x̃ᵀ K̇_C x̃`` without input (A.2 eq. (17),
``f_ext = 0`` and a constant ``M_C``; A.1 eq. (12)–(14), "the positive-definiteness of the
damping matrix ``D_C``"), for every ``ρ_imp`` including 0, "fully loose" (A.1 eq. (23)). The
seed prints no formula for ``D_C``; A.2 Table I gives the damping ratio ``ξ`` beside ``K_max``.
We design ``D_C`` from them::

    D_C = diag(d),   d_i = 2 ξ_i max(√ρ_imp, c_D) √(K_max,i Λ_ii),   i = 1 … 6

``d`` ``(6,)`` in N·s/m (translation) and N·m·s/rad (rotation); ``ξ`` ``(6,)`` (the reference's
``damping_ratio``, dimensionless), ``K_max`` ``(6,)`` (its ``stiffness``, N/m and N·m/rad),
``Λ_ii`` the diagonal of the task-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` (kg, kg·m², the seed's
``M_C``), ``ρ_imp ∈ [0, 1]`` and the floor ``c_D`` = :attr:`UFICConfig.damping_floor` ∈ [0, 1]
(dimensionless). The default ``c_D = 1`` is the seed's fixed ``D_C = 2 ξ √(K_max Λ)``: the damping
of the full stiffness at every ``ρ_imp``, so a robot that sheds its stiffness keeps damping its
motion (over-damped by ``1/√ρ_imp`` relative to ``K_C``). ``0 < c_D < 1`` keeps at least ``c_D``
times that damping and follows the shaped stiffness above it (``2 ξ √(K_C Λ)`` for
``ρ_imp ≥ c_D²``); ``c_D = 0`` is the earlier ``D = 2 ξ √(ρ_imp K_max Λ)``, which vanishes with
the stiffness (not the seed's). Where the reference sets ``K_max,i = 0`` (pure force control along
that axis, the ``force`` controller of :func:`seed_controller`) ``d_i = 0`` as before. ``Λ_ii``
changes with the configuration, so ``D_C`` is constant in ``ρ_imp`` but not in ``q``; any
positive-definite ``D_C(q)`` keeps ``−ẋ̃ᵀ D_C ẋ̃ ≤ 0`` in eq. (17).

**Initial stiffness** ``ρ_imp(0) = 1``. A.1 eq. (20) and A.2 eq. (7) print ``ρ_imp(0) = 0`` with
the dynamics, but every experiment of the seed starts stiff: A.1 Exp. I "the robot starts to
perform a circular motion autonomously ``ρ_imp = 1``", A.1 V on Exp. III "the robot is fully
autonomous during the force regulation, as can be seen from the fact that ``ρ_imp = 1``", A.2 IV
on Exp. 1 "if there is no contact, the controller acts as pure impedance control", and A.1
Algorithm 1 adapts the motion while ``ρ_imp < 1``, which from 0 would start
the learning before any person touched the robot. From 0, eq. (7)–(8) at ``h = 1`` need
``ln(1 + 1/ρ_min) ≈ 3.9 s`` (``ρ_min = 0.02``, rate 1 /s) to reach 1, with the guard of A.2
eq. (17)–(19) holding ``ρ_imp`` wherever the moving reference leaves ``x̃ ≠ 0``. Measured
with ``rho0 = 0`` (ideal sensing): the adaptive peg-in-hole trial of
:mod:`~tactile_skills.experiments.peg_in_hole` (``Trial("adaptive_ufic", duration=16.0)``) and
the 9 mm soft-displacement search no longer reach the bottom of the hole, and the quick
``polishing-teach-free`` run yields no learned frequency. So ``ρ_imp`` starts at :attr:`ImpedanceShapingConfig.rho0
<tactile_skills.control.shaping.ImpedanceShapingConfig.rho0>` = 1 (``rho0 = 0`` runs the printed
value), and is 1 throughout without impedance shaping (``K_C = K_max``: the seed's impedance and
force-impedance controllers).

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
(:func:`seed_controller`). One tick is one compiled kernel (:func:`tactile_skills.control.kernels.ufic_kernel`)
over the buffers of the controller and of its parts.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from tactile_skills.config import Config
from tactile_skills.control.energy_tank import EnergyTank, EnergyTankConfig, TankBuffer
from tactile_skills.control.force import ForcePID, ForcePIDConfig, PIDBuffer
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import (
    ForceShapingConfig,
    ImpedanceShaping,
    ImpedanceShapingConfig,
    ShapingBuffer,
)
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord, PackedScalar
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
        damping_floor: ``c_D`` of the damping ``d_i = 2 ξ_i max(√ρ_imp, c_D) √(K_max,i Λ_ii)``
            (module docstring), dimensionless in [0, 1]: 1 (default) is the seed's fixed ``D_C``
            (A.2 eq. (3), (17)), 0 lets the damping vanish with the stiffness.
    """

    force: ForcePIDConfig | None = ForcePIDConfig()
    impedance_shaping: ImpedanceShapingConfig | None = None
    force_shaping: ForceShapingConfig = ForceShapingConfig(form="none")
    tank: EnergyTankConfig | None = None
    reanchor: bool = False
    reanchor_orientation: bool = True
    anchor_threshold: float = Field(0.05, ge=0.0, le=1.0)
    task_frame: Literal["tcp", "reference"] = "tcp"
    damping_floor: float = Field(1.0, ge=0.0, le=1.0)


#: ``UFICConfig.force_shaping.form`` as the kernel reads it.
FORCE_FORMS = ("none", "deviation", "unified")


class UFICBuffer(PackedRecord):
    """One controller's configuration, state and per-tick terms, as its kernel reads them.

    Flags are 1.0 or 0.0; ``force_form`` indexes :data:`FORCE_FORMS`; ``damping_floor`` is
    ``c_D`` of the module docstring. State: ``rho_imp`` (1 before the first tick unless the
    shaping's ``rho0`` says otherwise, see the module docstring), ``rho_frc``, ``error_norm``
    (``|x̃|`` of the last tick), ``anchored`` and the anchor offset ``anchor_p`` (m), ``anchor_q``.
    Per tick: the shaped stiffness, the task wrench, ``F_ext`` and ``f_d`` in the task frame and in
    ``O``, the force term ``f_frc`` in ``O``, the task rotation ``R`` (row-major) and the logged
    ``signals``.
    """

    dt = PackedScalar(0.001)
    has_pid = PackedScalar()
    has_shaping = PackedScalar()
    has_tank = PackedScalar()
    reanchor = PackedScalar()
    reanchor_orientation = PackedScalar(1.0)
    anchor_threshold = PackedScalar(0.05)
    task_frame_reference = PackedScalar()
    force_form = PackedScalar()
    x_min = PackedScalar(-0.001)
    delta_pc = PackedScalar(0.002)
    s_min = PackedScalar(2e-6)
    delta_c = PackedScalar(0.0005)
    delta_frc = PackedScalar(0.01)
    damping_floor = PackedScalar(1.0)
    rho_imp = PackedScalar(1.0)  # ρ_imp(0) = 1, not the seed's printed 0: see the module docstring
    rho_frc = PackedScalar(1.0)
    error_norm = PackedScalar()
    anchored = PackedScalar()
    anchor_p = Packed(3)
    anchor_q = Packed(4, lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    stiffness = Packed(6)
    wrench = Packed(6)
    f_ext_task = Packed(6)
    f_task = Packed(6)
    f_frc = Packed(6)
    R = Packed(9)
    signals = Packed(12)


class UnifiedForceImpedance:
    """The unified force-impedance law of the module docstring.

    ``signals``: ``rho_imp, rho_frc, rho_pc, rho_c, S, tank_energy, f_frc_x, f_frc_y, f_frc_z,
    anchor_x, anchor_y, anchor_z`` (force in ``O``, anchor offset ``δ`` in m).

    A thin shell: :meth:`torque` is one call of the compiled kernel on :attr:`buffer` and the
    buffers of :attr:`impedance`, :attr:`pid`, :attr:`shaping` and :attr:`tank` (compiled, or
    loaded from numba's cache, when the first controller is constructed).
    """

    signal_names = ("rho_imp", "rho_frc", "rho_pc", "rho_c", "S", "tank_energy", "f_frc_x", "f_frc_y", "f_frc_z",
                    "anchor_x", "anchor_y", "anchor_z")

    def __init__(self, config: UFICConfig | None = None, name: str = "ufic", dt: float = 0.001) -> None:
        from tactile_skills.control.kernels import ufic_kernel  # numba: only once a law is built

        self.config = config or UFICConfig()
        self.name = name
        self.dt = dt
        cfg = self.config
        self._torque = ufic_kernel()
        self.impedance = CartesianImpedance()
        self.pid = ForcePID(cfg.force) if cfg.force is not None else None
        self.shaping = ImpedanceShaping(cfg.impedance_shaping) if cfg.impedance_shaping is not None else None
        self.tank = EnergyTank(cfg.tank) if cfg.tank is not None else None
        fs = cfg.force_shaping
        self.buffer = UFICBuffer(
            dt=dt, has_pid=float(self.pid is not None), has_shaping=float(self.shaping is not None),
            has_tank=float(self.tank is not None), reanchor=float(cfg.reanchor),
            reanchor_orientation=float(cfg.reanchor_orientation), anchor_threshold=cfg.anchor_threshold,
            task_frame_reference=float(cfg.task_frame == "reference"), force_form=float(FORCE_FORMS.index(fs.form)),
            x_min=fs.x_min, delta_pc=fs.delta_pc, s_min=fs.s_min, delta_c=fs.delta_c, delta_frc=fs.delta_frc,
            damping_floor=cfg.damping_floor)
        self._buf = self.buffer.packed
        self.signals = self.buffer.signals
        self._eff = Reference()
        self._eff_buf = self._eff.packed
        self._imp_buf, self._tau = self.impedance.terms.packed, self.impedance.terms.tau
        # Parts that are absent get a buffer the kernel does not read (its flags say so).
        self._pid_buf = (self.pid.buffer if self.pid is not None else PIDBuffer()).packed
        self._shaping_buf = (self.shaping.buffer if self.shaping is not None else ShapingBuffer()).packed
        self._tank_buf = (self.tank.buffer if self.tank is not None else TankBuffer()).packed
        # ρ_imp(0): the shaping's rho0 (default 1), or 1 (K_C = K_max) without shaping — not the
        # seed's printed ρ_imp(0) = 0 (A.1 eq. (20), A.2 eq. (7)); see the module docstring.
        self.buffer.rho_imp = self.shaping.rho if self.shaping is not None else 1.0

    @property
    def rho_imp(self) -> float:
        """``ρ_imp`` after the last tick (the next tick starts from it)."""
        return self.buffer.rho_imp

    @rho_imp.setter
    def rho_imp(self, value: float) -> None:
        self.buffer.rho_imp = value

    @property
    def rho_frc(self) -> float:
        """``ρ_frc`` of the last tick (0 without force control)."""
        return self.buffer.rho_frc

    @rho_frc.setter
    def rho_frc(self, value: float) -> None:
        self.buffer.rho_frc = value

    def reset(self, state: RobotState) -> None:
        self.impedance.reset(state)
        if self.pid is not None:
            self.pid.reset()
        if self.shaping is not None:
            self.shaping.reset()
        if self.tank is not None:
            self.tank.reset()
        b = self.buffer
        b.rho_imp = self.shaping.rho if self.shaping is not None else 1.0  # ρ_imp(0), as in __init__
        b.rho_frc = 1.0
        b.anchor_p = 0.0
        b.anchor_q = (1.0, 0.0, 0.0, 0.0)
        b.anchored = 0.0

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        self._torque(state.packed, state.J, state.M_inv_JT, state.Lambda, state.R, state.coriolis, ref.packed,
                     self._eff_buf, self._imp_buf, self._buf, self._pid_buf, self._shaping_buf, self._tank_buf,
                     self.impedance.nullspace)
        return self._tau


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
