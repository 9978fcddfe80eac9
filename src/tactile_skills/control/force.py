"""PID force control in the task frame (seed A.2 eq. (9)–(11), A.5 eq. (4)–(6), A.6 eq. (5)).

::

    f̃       = f_d + F_ext                        (A.2 eq. (11))
    f_frc^ee = f_d + K_p f̃ + K_i ∫ f̃ dt + K_d d/dt f̃   (A.2 eq. (10))
    f_frc   = blockdiag(R, R) f_frc^ee           (rotated into O)

``f_d`` is the wrench the robot should exert on the environment and ``F_ext`` the wrench the
environment exerts on the tool, both in the task frame, so ``f̃ = 0`` in a steady contact. The
task frame is the TCP frame (the seed's ``ee`` frame) unless the reference says otherwise.

Anti-windup: the integral term ``K_i ∫ f̃`` is clamped per axis to ``±integral_limit``, and
integration pauses while the caller says so (the force controller is shaped off, or the
safety layer saturates). The derivative acts on the measured wrench through a first-order
filter (``derivative_cutoff_hz``); the seed's ``K_d = 0``.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from tactile_skills.config import Config
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord, PackedScalar

Vec6 = tuple[float, float, float, float, float, float]
NonNeg6 = tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat, NonNegativeFloat, NonNegativeFloat,
                NonNegativeFloat]


class ForcePIDConfig(Config):
    """Force PID gains (seed A.2 Table I: ``K_p = 2 I``, ``K_i = 1 I`` (1/s), ``K_d = 0``).

    Attributes:
        kp, ki, kd: diagonal gains per task axis (dimensionless, 1/s, s).
        integral_limit: bound of ``|K_i ∫ f̃|`` per axis (N, N·m).
        derivative_cutoff_hz: low-pass of the derivative term (Hz).
    """

    kp: NonNeg6 = (2.0,) * 6
    ki: NonNeg6 = (1.0,) * 6
    kd: NonNeg6 = (0.0,) * 6
    integral_limit: NonNeg6 = (10.0, 10.0, 10.0, 1.0, 1.0, 1.0)
    derivative_cutoff_hz: PositiveFloat = Field(50.0, le=500.0)


class PIDBuffer(PackedRecord):
    """The force PID as the kernels read it: gains, then the state (``primed`` 1.0 or 0.0)."""

    kp = Packed(6)
    ki = Packed(6)
    kd = Packed(6)
    limit = Packed(6)
    cutoff_hz = PackedScalar(50.0)
    use_derivative = PackedScalar()
    integral = Packed(6)
    error = Packed(6)
    output = Packed(6)
    prev_error = Packed(6)
    derivative = Packed(6)
    primed = PackedScalar()


class ForcePID:
    """The PID of the module docstring; ``update`` returns ``f_frc^ee`` in the task frame.

    A thin shell over the kernel of :mod:`tactile_skills.control.kernels`; gains and state live in
    :attr:`buffer` (which :class:`~tactile_skills.control.ufic.UnifiedForceImpedance` advances in
    its own kernel).
    """

    def __init__(self, config: ForcePIDConfig | None = None) -> None:
        from tactile_skills.control.kernels import pid_kernel  # numba: only once a law is built

        self.config = c = config or ForcePIDConfig()
        self._update = pid_kernel()
        b = self.buffer = PIDBuffer(kp=c.kp, ki=c.ki, kd=c.kd, limit=c.integral_limit,
                                    cutoff_hz=c.derivative_cutoff_hz, use_derivative=float(any(c.kd)))
        self._buf = b.packed
        self.kp, self.ki, self.kd, self.limit = b.kp, b.ki, b.kd, b.limit
        #: the integral term ``K_i ∫ f̃`` (N, N·m), ``(6,)``.
        self.integral = b.integral
        self.error = b.error
        self.output = b.output

    @property
    def use_derivative(self) -> bool:
        """Whether the derivative term runs (any ``kd`` non-zero at construction)."""
        return self.buffer.use_derivative != 0.0

    @use_derivative.setter
    def use_derivative(self, value: bool) -> None:
        self.buffer.use_derivative = float(value)

    def reset(self) -> None:
        b = self.buffer
        b.integral[:] = 0.0
        b.derivative[:] = 0.0
        b.primed = 0.0

    def update(self, f_d: FloatArray, wrench_ext: FloatArray, dt: float, integrate: bool = True) -> FloatArray:
        """One tick: ``f_d`` and ``wrench_ext`` in the task frame; returns ``f_frc^ee`` (a reused buffer)."""
        try:
            self._update(self._buf, f_d, wrench_ext, dt, integrate)
        except TypeError:  # not float64 arrays: convert once, the kernel takes only those
            self._update(self._buf, np.asarray(f_d, dtype=np.float64), np.asarray(wrench_ext, dtype=np.float64),
                         dt, integrate)
        return self.output
