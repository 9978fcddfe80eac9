"""Recursive least squares of the periodic-DMP weights (seed A.1 eq. (34)–(37)).

Per basis function ``i`` and dimension ``j``, with the activation ``ψ_i = ψ_i(s)`` of seed A.1
eq. (33) at the DMP phase ``s`` and forgetting factor ``λ`` (seed value 0.9995)::

    ω_i(t+1) = ω_i(t) + ψ_i diag(P_i(t+1)) e_{r_i}(t)                          (34)
    P_{j,i}(t+1) = (1/λ) (P_{j,i}(t) − P_{j,i}(t)² / (λ/ψ_i + P_{j,i}(t)))     (35)
    e_{r_i}(t) = (1 − ρ_imp) (γ_d(t) − ω_i(t))                                  (36)
    P_{j,i}(0) = 1                                                              (37)

* ``ω`` weights ``(N, m)`` — row ``i`` is ``ω_i ∈ R^m``; ``P`` the inverse covariances
  ``(N, m)``, element ``[i, j] = P_{j,i}``;
* ``γ_d(t)`` ``(m,)`` the forcing value the demonstrated sample ``(x, ẋ, ẍ)`` asks for at ``s``,
  ``γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)``
  (:meth:`~tactile_skills.motion.periodic_dmp.PeriodicDMP.forcing_target_into`);
* ``ρ_imp ∈ [0, 1]`` the stiffness shaping (seed A.1 eq. (20)): at 1 the weights stay put.

This is the locally weighted RLS of Gams et al. (2009) / Schaal & Atkeson: each ``ω_i``
converges to the ``ψ_i``-weighted, exponentially forgotten mean of ``γ_d``
(:func:`batch_weights` is that solution in closed form, exact for ``ρ_imp = 0``).

Where this deviates from the printed equations, and why:

* ``γ_d`` in (36) is read as the *forcing target* above, not as "the desired trajectory shape"
  (a position), as the seed's wording has it: ``ω_i`` are values of the forcing term ``γ(s)``
  of eq. (32), so the error of (36) must compare like with like — the standard form
  ``e_r = f_d(s) − ω_i`` of Gams et al.
* (35) is evaluated in the algebraically identical form ``P(t+1) = P(t) / (λ + ψ_i P(t))``,
  which needs no division by ``ψ_i`` and so stays defined where an activation underflows to 0.
* ``P`` is updated by (35) whatever ``ρ_imp`` is (only (34) is gated, through (36)), exactly as
  printed; with ``λ < 1`` it settles at ``P ≈ (1 − λ)/ψ_i`` instead of winding up.

Note on the seed's basis width: with ``N = 30`` and ``h = 2.5`` the kernels of (33) are so wide
that the locally weighted fixed point smooths the forcing term strongly (a first harmonic of
``γ_d`` is reproduced at about 59 % of its amplitude, a second at 15 %), whereas the global
batch fit of :meth:`PeriodicDMP.fit` reproduces them. A larger ``h`` (e.g. ``2.5 N``) makes
the online estimate follow the demonstration closely.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.motion.forcing import require_array, require_positive


def require_forgetting(value: float) -> float:
    """``λ`` in (0, 1], else a one-line :class:`ConfigError`."""
    if not 0.0 < value <= 1.0:
        raise ConfigError(f"forgetting factor lambda must be in (0, 1], got {value!r}")
    return float(value)


class RecursiveLeastSquares:
    """The update (34)–(37) of the module docstring, in place on a weight array; one update is one
    compiled kernel (:func:`tactile_skills.motion.kernels.rls_update`).

    Args:
        weights: ``ω`` ``(N, m)``, updated in place — pass ``PeriodicDMP.weights``.
        forgetting: ``λ`` in (0, 1].
        p0: initial inverse covariance ``P(0)`` (37), > 0.

    Attributes:
        P: inverse covariances ``(N, m)``.
    """

    def __init__(self, weights: FloatArray, forgetting: float = 0.9995, p0: float = 1.0) -> None:
        from tactile_skills.motion.kernels import rls_kernel

        if not isinstance(weights, np.ndarray) or weights.ndim != 2 or weights.dtype != np.float64:
            raise ConfigError("weights must be a float64 array of shape (N, m), updated in place")
        self.weights = weights
        self.forgetting = require_forgetting(forgetting)
        self.P = np.full(weights.shape, require_positive("p0", p0))
        self._update = rls_kernel()

    def update(self, psi: FloatArray, gamma_d: FloatArray, rho_imp: float) -> None:
        """One update from activations ``psi`` ``(N,)`` and target ``gamma_d`` ``(m,)`` (float64).

        ``rho_imp`` in [0, 1] gates the weight change (36).
        """
        self._update(self.P, self.weights, psi, gamma_d, rho_imp, self.forgetting)


def batch_weights(psi: ArrayLike, gamma_d: ArrayLike, forgetting: float = 0.9995, p0: float = 1.0) -> FloatArray:
    """The weights ``(N, m)`` that :class:`RecursiveLeastSquares` reaches from ``ω = 0``.

    The minimiser of ``λ^T ω_i² / P(0) + Σ_t λ^{T−t} ψ_i(t) (γ_d(t) − ω_i)²`` per ``i`` and
    dimension, for activations ``psi`` ``(T, N)`` and targets ``gamma_d`` ``(T, m)``::

        ω_i = Σ_t λ^{T−t} ψ_i(t) γ_d(t) / (λ^T / P(0) + Σ_t λ^{T−t} ψ_i(t))
    """
    psi = require_array("psi", psi, (None, None))
    gamma_d = require_array("gamma_d", gamma_d, (psi.shape[0], None))
    lam = require_forgetting(forgetting)
    n = psi.shape[0]
    decay = lam ** np.arange(n - 1, -1, -1, dtype=float)
    weighted = psi * decay[:, None]
    prior = lam**n / require_positive("p0", p0)
    return (weighted.T @ gamma_d) / (prior + weighted.sum(axis=0))[:, None]
