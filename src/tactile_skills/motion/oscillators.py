"""Adaptive frequency oscillators with Fourier prediction (seed A.1 III-C.1, eq. (24)–(28)).

One phase oscillator per task coordinate, ``m`` in all, learns the frequency of the measured
motion ``x`` ``(m,)`` while the stiffness shaping ``ρ_imp ∈ [0, 1]`` lets it learn::

    θ̇ = (1 − ρ_imp) (φ − a E sin θ)                                   (24)
    φ̇ = −(1 − ρ_imp) a E sin θ                                        (25)
    E = diag(x − x̂)                                                   (26)
    x̂_i = Σ_{c=0..M} (α_{i,c} cos(c θ_i) + β_{i,c} sin(c θ_i))         (27)
    α̇_{i,c} = (1 − ρ_imp) μ cos(c θ_i) e_i,
    β̇_{i,c} = (1 − ρ_imp) μ sin(c θ_i) e_i                            (28)

* ``θ`` phases (rad) ``(m,)``, ``θ₀ = 2π``; ``φ`` frequencies (rad/s) ``(m,)``, ``φ₀`` given;
* ``α, β`` Fourier amplitudes ``(m, M + 1)`` (units of ``x``), zero at start;
* ``e_i`` the prediction error; ``a`` the coupling (1/(s·unit of x)), ``μ`` the learning rate
  (1/s); seed values ``M = 1``, ``μ = 1``, ``a = 50``.

The frequency handed to the periodic DMP is ``Ω = min_i φ_i`` (seed, after eq. (28)),
:attr:`AdaptiveFrequencyOscillators.frequency`.
Integration is explicit Euler. The gate is applied exactly as printed, also to the free
running term ``φ`` of (24): with ``ρ_imp = 1`` nothing moves, not even the phase; with a
constant ``0 < ρ_imp < 1`` the oscillator runs in the slowed time ``(1 − ρ_imp) t`` and so
locks at ``φ = ω / (1 − ρ_imp)`` for an input of frequency ``ω``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.motion.forcing import PackedViews, deepcopy_rebound, require_count, require_positive


class AdaptiveFrequencyOscillators(PackedViews):
    """The oscillators of the module docstring; one tick is one compiled kernel
    (:func:`tactile_skills.motion.kernels.afo_update`).

    Args:
        n_dims: number of task coordinates ``m`` (≥ 1).
        Omega0: initial frequency ``φ₀`` (rad/s), > 0, for every coordinate.
        n_fourier: number of Fourier components ``M`` (≥ 1).
        mu: learning rate ``μ`` (1/s), > 0.
        a: coupling ``a``, > 0.
        theta0: initial phase ``θ₀`` (rad).

    Attributes:
        theta, phi: ``θ``, ``φ`` ``(m,)``; alpha, beta: views ``(m, M + 1)`` of the amplitudes;
        x_hat: prediction ``x̂`` ``(m,)`` of the last update; error: ``e = x − x̂`` ``(m,)``.
        All are views of two packed arrays (rows ``[θ; φ; x̂; e]`` ``(4, m)`` and ``[α | β]``
        ``(m, 2(M + 1))``): change them in place.
    """

    theta: FloatArray
    phi: FloatArray
    x_hat: FloatArray
    error: FloatArray
    alpha: FloatArray
    beta: FloatArray
    _VIEWS = frozenset({"theta", "phi", "x_hat", "error", "alpha", "beta"})

    def __init__(
        self,
        n_dims: int,
        Omega0: float,
        n_fourier: int = 1,
        mu: float = 1.0,
        a: float = 50.0,
        theta0: float = 2.0 * math.pi,
    ) -> None:
        from tactile_skills.motion.kernels import afo_kernel

        self.n_dims = require_count("n_dims", n_dims)
        self.n_fourier = require_count("n_fourier", n_fourier)
        self.mu = require_positive("mu", mu)
        self.a = require_positive("a", a)
        k = self.n_fourier + 1
        self._rows = np.zeros((4, self.n_dims))
        self._coeffs = np.zeros((self.n_dims, 2 * k))
        self._bind()
        self.theta[:] = float(theta0)
        self.phi[:] = require_positive("Omega0", Omega0)
        self._update = afo_kernel()

    def _bind(self) -> None:
        k = self.n_fourier + 1
        theta, phi, x_hat, error = self._rows
        self._set_views(theta=theta, phi=phi, x_hat=x_hat, error=error, alpha=self._coeffs[:, :k],
                        beta=self._coeffs[:, k:])

    def __deepcopy__(self, memo: dict[int, Any]) -> AdaptiveFrequencyOscillators:
        return deepcopy_rebound(self, memo)

    @property
    def frequency(self) -> float:
        """``Ω = min_i φ_i`` (rad/s), the frequency of the motion generator."""
        return min(self.phi.tolist())

    def predict_into(self, out: FloatArray) -> FloatArray:
        """``x̂`` (27) at the current phases into ``out`` ``(m,)``."""
        k = self.n_fourier + 1
        c = np.arange(k) * self.theta[:, None]
        np.sum(self.alpha * np.cos(c) + self.beta * np.sin(c), axis=1, out=out)
        return out

    def update(self, x: FloatArray, rho_imp: float, dt: float) -> float:
        """One Euler step of (24)–(28) for the measured ``x`` ``(m,)``; returns ``Ω``.

        ``rho_imp`` is the stiffness shaping of seed A.1 eq. (20), in [0, 1]; ``dt`` in s.
        ``x`` must be a float64 array ``(m,)`` (any stride).
        """
        return self._update(self._rows, self._coeffs, x, rho_imp, dt, self.mu, self.a)
