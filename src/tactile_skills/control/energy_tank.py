"""An energy tank that keeps the force part of unified force-impedance control passive (seed A.6).

Seed A.6 eq. (11)–(16) augments the controller with a tank state ``x_t`` of energy
``T = ½ x_t²``: the impedance damping refills it (``ζ = 1`` while ``T ≤ T_max``, eq. (12)),
the non-passive force terms are paid from it, and when ``T`` reaches ``T_min`` the force
controller is detached (``η = 0``, eq. (14)).

We implement the same energy balance directly in discrete time, per tick of length ``dt``::

    P_in   = ζ ẋᵀ D ẋ                 (damping dissipation, refills the tank)
    P_out  = ẋᵀ f_frc                 (power the force term injects into the robot)
    β      = 1                         if T + dt (P_in − P_out) ≥ T_min
           = (T + dt P_in − T_min) / (dt P_out)  otherwise (scale the force so T lands on T_min)
    T     ← T + dt (P_in − β P_out),  f_frc ← β f_frc

which is exactly what the continuous ``x_t`` dynamics integrate, but with the ``η`` switch
evaluated on the energy the tick is about to spend, so ``T`` can never drop below ``T_min``
even by one sample (the continuous switch of eq. (14) can overshoot in discrete time). Energy
returned by the environment (``P_out < 0``) flows back into the tank; ``T`` is capped at
``T_max`` (damping stops refilling it, ``ζ = 0``, and returned energy above ``T_max`` is dissipated).
"""

from __future__ import annotations

from pydantic import PositiveFloat, model_validator

from tactile_skills.config import Config
from tactile_skills.packed import PackedRecord, PackedScalar


class EnergyTankConfig(Config):
    """Tank limits (J). The seed gives no values; these suit the 10 N tasks of A.2 and A.6.

    Attributes:
        initial: ``T(0)``.
        minimum: ``T_min``, the energy the tank never goes below.
        maximum: ``T_max``, above which damping no longer refills it.
    """

    initial: PositiveFloat = 2.0
    minimum: PositiveFloat = 0.1
    maximum: PositiveFloat = 5.0

    @model_validator(mode="after")
    def _ordered(self) -> EnergyTankConfig:
        if not self.minimum < self.initial <= self.maximum:
            raise ValueError(
                f"energy tank needs minimum < initial <= maximum, got {self.minimum}, {self.initial}, {self.maximum}"
            )
        return self


class TankBuffer(PackedRecord):
    """The tank as the kernels read it: its limits, then ``energy`` and ``scale``."""

    minimum = PackedScalar(0.1)
    maximum = PackedScalar(5.0)
    energy = PackedScalar(2.0)
    scale = PackedScalar(1.0)


class EnergyTank:
    """The discrete energy tank of the module docstring.

    A thin shell over the kernel of :mod:`tactile_skills.control.kernels`; the state lives in
    :attr:`buffer` (which :class:`~tactile_skills.control.ufic.UnifiedForceImpedance` advances in
    its own kernel).

    Attributes:
        energy: current tank energy ``T`` (J).
        scale: the factor ``β`` applied to the force term on the last tick.
    """

    def __init__(self, config: EnergyTankConfig | None = None) -> None:
        from tactile_skills.control.kernels import tank_kernel  # numba: only once a law is built

        self.config = config or EnergyTankConfig()
        self._step = tank_kernel()
        self.buffer = TankBuffer(minimum=self.config.minimum, maximum=self.config.maximum)
        self._buf = self.buffer.packed
        self.reset()

    @property
    def energy(self) -> float:
        return self.buffer.energy

    @property
    def scale(self) -> float:
        return self.buffer.scale

    def reset(self) -> None:
        self.buffer.energy = self.config.initial
        self.buffer.scale = 1.0

    def step(self, p_dissipated: float, p_force: float, dt: float) -> float:
        """Book one tick; return the scale ``β ∈ [0, 1]`` to apply to the force term.

        Args:
            p_dissipated: ``ẋᵀ D ẋ`` (W), ≥ 0.
            p_force: ``ẋᵀ f_frc`` (W), the power the unscaled force term would inject.
            dt: tick length (s).
        """
        return float(self._step(self._buf, p_dissipated, p_force, dt))
