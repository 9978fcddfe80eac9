"""Shaping functions of unified force-impedance control (seed A.1, A.2, A.5).

**Force shaping** weights the force controller, ``ρ_frc ∈ [0, 1]``:

* pre-contact shaping ``ρ_pc`` (A.2 eq. (13)) of the distance to the expected contact surface
  ``x̃_c,z = x_c,z − x_z`` (m, base z up, negative while the tool is still above it)::

      ρ_pc = 1                                              x_min ≤ x̃_c,z
           = ½ (1 + cos(π (x_min − x̃_c,z) / δ_pc))          x_min − δ_pc ≤ x̃_c,z < x_min
           = 0                                              otherwise

* contact shaping ``ρ_c`` (A.2 eq. (14)) of the tool alignment error ``a`` (N·m)::

      ρ_c = 1                                  a ≤ S_min
          = ½ (1 + cos(π (a − S_min) / δ_c))   S_min < a ≤ S_min + δ_c
          = 0                                  otherwise

  Eq. (14) writes ``a = f_dᵀ x̃_c`` with ``x̃_c = x_c − x`` of eq. (13), i.e.
  ``a = f_dᵀ (x_c − x)``; the text calls it "the tool alignment error ``f_dᵀ x̃``" and says force
  control fades "when the peg enters the hole without obstruction, as there is no contact to
  maintain" (A.2 IV, Exp. 1). The printed ``f_dᵀ (x_c − x)`` cannot do that: with ``f_d`` pointing
  into the hole it is negative everywhere below ``x_c``, so ``ρ_c = 1`` all the way down an
  unobstructed hole, and positive above ``x_c``, where it switches force control off over the
  approach that ``ρ_pc`` ramps it on. **The controller departs from eq. (14)** and, following the
  text, passes the pose error ``x̃ = x_d − x`` with the sign that makes the reported behaviour
  happen: ``a = −f_dᵀ x̃ = f_dᵀ (x − x_d)`` (translation only, ``f_d`` the force the robot exerts,
  rotated to ``O``; with re-anchoring ``x_d`` is the effective reference). It is positive when the
  force term has pulled the tool ahead of its impedance reference along the desired force —
  nothing resists, so there is no contact to maintain — and negative while a surface holds the
  tool back. :func:`contact_shaping` itself is eq. (14) of whatever alignment it is given.
  Measured on ``Trial("adaptive_ufic", duration=16.0)`` of
  :mod:`~tactile_skills.experiments.peg_in_hole` (ideal sensing): with this argument the peg is
  inserted in 11.2 s at a 12.0 N peak; with the printed ``f_dᵀ (x_c − x)`` the run stops on the
  25 N Cartesian reflex (30.5 N) about 1 s into the insertion.
* the unified product ``ρ_frc = ρ_imp ρ_pc ρ_c`` (A.2 eq. (12));
* the deviation form (A.1 eq. (9), A.5 eq. (7)) for contact loss, of the pose error along the
  desired force ``e = f̂_dᵀ x̃``, ``x̃ = x_d − x``: 1 while ``e ≥ 0`` (the reference lies inside
  the surface), ``½ (1 + cos(π |e| / δ_frc))`` for ``0 < −e ≤ δ_frc``, 0 beyond.

**Impedance shaping** ``ρ_imp`` scales the stiffness, ``K_C = ρ_imp K_max`` (A.2 eq. (6),
A.1 eq. (19)), through the first-order dynamics of A.2 eq. (7)–(8) / A.1 eq. (20)–(21)::

    ρ = h ρ_imp + ρ_min
    ρ̇_imp = min{ρ, 0} if ρ_imp = 1;   ρ if 0 < ρ_imp < 1;   max{ρ, 0} if ρ_imp = 0

with either metric

* ``h = 1 − S/S_t``, ``S = |f_extᵀ x̃|`` (A.2 eq. (4)–(5), "metric" form), or
* ``h = (S_max − S)/S_max``, ``S = ½ ẋ̃ᵀ M_C ẋ̃ + ½ x̃ᵀ K_C x̃`` (A.1 eq. (11), (22), "energy" form).

The seed gives the dynamics without a rate constant (1/s implied) and no value for ``ρ_min``;
we expose ``rate`` (default 1 /s) and use ``ρ_min = 0.02``.

Units of Table I (seed A.2): ``S_t = 1.0``, ``δ_c = 0.5`` and ``S_min = 0.002`` are printed in
N·m, but the products they bound, ``f_extᵀ x̃`` and ``f_dᵀ x̃``, only reach these values with
pose errors of centimetres to metres at the experiment's 10 N — in simulation the stiffness then
yields only after 22 N at the bottom of the hole, against the seed's report that the adaptive
controller "stops due to the low stiffness" there. The values behave as reported when the pose
error is in millimetres (the unit of the seed's plots), so our SI defaults are the printed
numbers read as N·mm: ``S_t = 0.001``, ``δ_c = 0.0005``, ``S_min = 2e-6`` N·m. The stability guard of A.2
eq. (17)–(19) — the stiffness may only decrease while the motion error is non-zero — is
enforced when ``guard`` is on: ``ρ̇_imp ≤ 0`` whenever ``|x̃|`` exceeds ``guard_tolerance``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, field_validator

from tactile_skills.config import Config
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import PackedRecord, PackedScalar

# The math lives in the compiled helpers of tactile_skills.control.kernels (imported on first use,
# so importing this module does not load numba); these functions call them.


def cosine_step(u: float) -> float:
    """``1`` for ``u ≤ 0``, ``½ (1 + cos(π u))`` on ``(0, 1]``, ``0`` beyond: the seed's smooth switch."""
    from tactile_skills.control import kernels

    return float(kernels.cosine_step(float(u)))


def pre_contact_shaping(x_c_err_z: float, x_min: float, delta_pc: float) -> float:
    """``ρ_pc`` of A.2 eq. (13); ``x_c_err_z = x_c,z − x_z`` (m)."""
    from tactile_skills.control import kernels

    return float(kernels.pre_contact_shaping(float(x_c_err_z), float(x_min), float(delta_pc)))


def contact_shaping(alignment: float, s_min: float, delta_c: float) -> float:
    """``ρ_c`` of A.2 eq. (14) of the tool alignment error ``alignment`` (N·m).

    Eq. (14) prints ``alignment = f_dᵀ x̃_c = f_dᵀ (x_c − x)``; the unified controller passes
    ``f_dᵀ (x − x_d)`` instead (its departure from the seed, module docstring).
    """
    from tactile_skills.control import kernels

    return float(kernels.contact_shaping(float(alignment), float(s_min), float(delta_c)))


def deviation_shaping(error_along_force: float, delta_frc: float) -> float:
    """Contact-loss shaping of A.1 eq. (9) / A.5 eq. (7); ``error_along_force = f̂_dᵀ (x_d − x)`` (m)."""
    from tactile_skills.control import kernels

    return float(kernels.deviation_shaping(float(error_along_force), float(delta_frc)))


class ImpedanceShapingConfig(Config):
    """Parameters of the ``ρ_imp`` dynamics (defaults: seed A.2 Table I and A.1 IV).

    Attributes:
        form: ``metric`` (A.2, threshold ``s_t``) or ``energy`` (A.1, bound ``s_max``).
        s_t: metric threshold ``S_t`` (N·m), A.2 Table I: 1.0 read as N·mm (module docstring).
        s_max: energy bound ``S_max`` (J), A.1 Experiment I: 14 J (II: 2 J).
        rho_min: the constant ``ρ_min`` of eq. (8)/(21), in (0, 1).
        rate: rate constant of the dynamics (1/s); the seed's equations imply 1.
        rho0: initial ``ρ_imp``: 1, the stiff start of every seed experiment (A.1 Exp. I and
            III, A.2 Exp. 1), not the ``ρ_imp(0) = 0`` printed with A.1 eq. (20) and A.2 eq. (7);
            see :mod:`tactile_skills.control.ufic`. 0 runs the printed value.
        guard: enforce the stability guard of A.2 eq. (17)–(19).
        guard_tolerance: pose-error norm (m and rad combined) below which ``x̃`` counts as zero.
    """

    form: Literal["metric", "energy"] = "metric"
    s_t: PositiveFloat = 0.001
    s_max: PositiveFloat = 14.0
    rho_min: float = 0.02
    rate: PositiveFloat = Field(1.0, le=1000.0)
    rho0: float = Field(1.0, ge=0.0, le=1.0)
    guard: bool = True
    guard_tolerance: NonNegativeFloat = 1e-3

    @field_validator("rho_min")
    @classmethod
    def _open_unit(cls, v: float) -> float:
        if not 0.0 < v < 1.0:
            raise ValueError(f"rho_min must lie in (0, 1), got {v}")
        return v


class ShapingBuffer(PackedRecord):
    """The ``ρ_imp`` dynamics as the kernels read them: the configuration, then the state.

    ``metric`` and ``guard`` are 1.0 or 0.0.
    """

    metric = PackedScalar(1.0)
    s_t = PackedScalar(0.001)
    s_max = PackedScalar(14.0)
    rho_min = PackedScalar(0.02)
    rate = PackedScalar(1.0)
    guard = PackedScalar(1.0)
    guard_tolerance = PackedScalar(1e-3)
    rho = PackedScalar(1.0)
    S = PackedScalar()
    h = PackedScalar(1.0)

    @classmethod
    def of(cls, cfg: ImpedanceShapingConfig) -> ShapingBuffer:
        return cls(metric=float(cfg.form == "metric"), s_t=cfg.s_t, s_max=cfg.s_max, rho_min=cfg.rho_min,
                   rate=cfg.rate, guard=float(cfg.guard), guard_tolerance=cfg.guard_tolerance, rho=cfg.rho0)


class ImpedanceShaping:
    """The ``ρ_imp`` dynamics of the module docstring, advanced once per tick.

    A thin shell over the kernels of :mod:`tactile_skills.control.kernels`; its state lives in
    :attr:`buffer` (which :class:`~tactile_skills.control.ufic.UnifiedForceImpedance` advances in
    its own kernel).

    Attributes:
        rho: the current ``ρ_imp`` ∈ [0, 1].
        S: the last metric/energy value.
        h: the last ``h``.
    """

    def __init__(self, config: ImpedanceShapingConfig | None = None) -> None:
        from tactile_skills.control.kernels import shaping_kernels  # numba: only once a law is built

        self.config = config or ImpedanceShapingConfig()
        self._kernels = shaping_kernels()
        self.buffer = ShapingBuffer.of(self.config)
        self._buf = self.buffer.packed

    @property
    def rho(self) -> float:
        return self.buffer.rho

    @rho.setter
    def rho(self, value: float) -> None:
        self.buffer.rho = value

    @property
    def S(self) -> float:
        return self.buffer.S

    @property
    def h(self) -> float:
        return self.buffer.h

    def reset(self) -> None:
        self.buffer.rho = self.config.rho0
        self.buffer.S = 0.0
        self.buffer.h = 1.0

    def metric(self, wrench_ext: FloatArray, pose_error: FloatArray) -> float:
        """``S = |f_extᵀ x̃|`` (N·m), A.2 eq. (4)."""
        return float(self._kernels.metric(wrench_ext, pose_error))

    def energy(self, Lambda: FloatArray, velocity_error: FloatArray, stiffness: FloatArray,
               pose_error: FloatArray) -> float:
        """``S = ½ ẋ̃ᵀ Λ ẋ̃ + ½ x̃ᵀ K_C x̃`` (J), A.1 eq. (11) with ``M_C = Λ``."""
        return float(self._kernels.energy(Lambda, velocity_error, stiffness, pose_error))

    def would_rise(self, S: float) -> bool:
        """Whether the dynamics would raise ``ρ_imp`` for metric ``S`` if the guard allowed it."""
        return bool(self._kernels.would_rise(self._buf, S))

    def step(self, S: float, error_norm: float, dt: float) -> float:
        """Advance ``ρ_imp`` by one tick given the metric ``S`` and ``|x̃|``; return it."""
        return float(self._kernels.step(self._buf, S, error_norm, dt))


class ForceShapingConfig(Config):
    """Parameters of the force shaping functions (defaults: seed A.2 Table I).

    Attributes:
        form: ``unified`` (ρ_frc = ρ_imp ρ_pc ρ_c, A.2 eq. (12)–(14)), ``deviation``
            (A.1 eq. (9) / A.5 eq. (7)), or ``none`` (ρ_frc = 1).
        x_min: ``x_min`` of eq. (13) (m): −0.001.
        delta_pc: ``δ_pc`` of eq. (13) (m): 0.002.
        s_min: ``S_min`` of eq. (14) (N·m): 0.002 N·mm.
        delta_c: ``δ_c`` of eq. (14) (N·m): 0.5 N·mm.
        delta_frc: ``δ_frc`` of the deviation form (m).
    """

    form: Literal["unified", "deviation", "none"] = "unified"
    x_min: float = -0.001
    delta_pc: PositiveFloat = 0.002
    s_min: float = 2e-6
    delta_c: PositiveFloat = 0.0005
    delta_frc: PositiveFloat = 0.01
