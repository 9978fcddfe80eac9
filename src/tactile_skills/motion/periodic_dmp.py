"""Periodic DMP: the motion generator of the manipulation primitive P₂ (seed A.1 III-C.2).

For ``m`` dimensions at once (seed A.1 eq. (29)–(33))::

    ṡ = Ω                                            (29)
    ż = Ω (α_z (β_z (x_g − x_d) − z) + γ(s))         (30)
    ẋ_d = Ω z                                        (31)
    γ(s) = Σ_i ω_i ψ_i(s) / Σ_i ψ_i(s)               (32)
    ψ_i(s) = exp(h cos(s − c_i)),  c_i = 2π (i − 1) / N     (33)

* ``s`` phase (rad, kept in [0, 2π)), ``Ω`` frequency (rad/s), set every step (from
  :class:`~tactile_skills.motion.oscillators.AdaptiveFrequencyOscillators`);
* ``x_d`` desired position ``(m,)`` (m or rad), ``x_g`` the attractor ``(m,)``, ``z`` ``(m,)``;
* ``ω`` weights ``(N, m)``: row ``i`` is the seed's ``ω_i ∈ R^m`` (the seed writes the matrix
  as ``m × N``); defaults ``N = 30``, ``α_z = 20``, ``β_z = 5``, ``h = 2.5``.

Integration is Euler with the seed's initial values ``s = 0``, ``x = x_0``, ``z = 0``; ``z`` is
advanced first and ``x_d`` with the new ``z`` (semi-implicit Euler).
Because ``z`` is the state, a change of ``Ω`` rescales the speed at once and leaves the path:
two runs with the same ``Ω dt`` produce the same samples.

Batch learning (:meth:`PeriodicDMP.fit`) inverts (30)–(31) on a demonstration ``x(t)``
sampled over whole periods, ``γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)`` at ``s = Ω t``, and
solves the least-squares problem of
:class:`~tactile_skills.motion.forcing.ForcingTerm`. Online learning is
:class:`~tactile_skills.motion.rls.RecursiveLeastSquares` on :attr:`PeriodicDMP.weights`;
:class:`PeriodicLearningStep` runs the oscillators, one DMP step and the RLS update of a tick as
one compiled kernel (:mod:`tactile_skills.motion.kernels`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.motion.forcing import (
    ForcingTerm,
    PackedViews,
    deepcopy_rebound,
    forcing_target,
    periodic_centers,
    require_array,
    require_positive,
    require_times,
    von_mises_basis,
)
from tactile_skills.motion.oscillators import AdaptiveFrequencyOscillators
from tactile_skills.motion.rls import RecursiveLeastSquares

TWO_PI = 2.0 * math.pi


class PeriodicDMP(PackedViews):
    """The periodic DMP of the module docstring for ``n_dims`` dimensions; one step is one
    compiled kernel (:func:`tactile_skills.motion.kernels.periodic_dmp_step`).

    Args:
        n_dims: number of dimensions ``m`` (≥ 1).
        n_basis: number of basis functions ``N`` (≥ 1).
        alpha_z, beta_z: gains of (30), > 0.
        h: basis width of (33), > 0.

    Attributes:
        goal: the attractor ``x_g`` ``(m,)``; :attr:`start`: ``x_0`` of :meth:`reset`.
        s: phase (rad); x, dx, ddx: ``x_d, ẋ_d, ẍ_d`` of the last step, reused buffers.
        psi: activations ``ψ_i(s)`` ``(N,)`` at the phase the last step started from — the
            regressors the RLS update pairs with the sample measured at that step.
        The arrays are views of packed arrays (rows ``[x_g; x_0; z; x_d; ẋ_d; ẍ_d]`` ``(6, m)``,
        ``[ψ; c]`` ``(2, N)``, and ``[s, α_z, β_z, h]``): change them in place.
    """

    goal: FloatArray
    start: FloatArray
    z: FloatArray
    x: FloatArray
    dx: FloatArray
    ddx: FloatArray
    psi: FloatArray
    centers: FloatArray
    _VIEWS = frozenset({"goal", "start", "z", "x", "dx", "ddx", "psi", "centers"})

    def __init__(
        self,
        n_dims: int,
        n_basis: int = 30,
        alpha_z: float = 20.0,
        beta_z: float = 5.0,
        h: float = 2.5,
    ) -> None:
        from tactile_skills.motion.kernels import periodic_dmp_kernels

        self.forcing = ForcingTerm(n_basis, n_dims)
        self.n_dims = self.forcing.n_dims
        self.n_basis = self.forcing.n_basis
        self._par = np.array([0.0, require_positive("alpha_z", alpha_z), require_positive("beta_z", beta_z),
                              require_positive("h", h)])
        self._rows = np.zeros((6, self.n_dims))
        self._basis = np.zeros((2, self.n_basis))
        self._gamma = np.zeros(self.n_dims)
        self._bind()
        self.centers[:] = periodic_centers(self.n_basis)
        self._step, self._target = periodic_dmp_kernels()
        self.reset()

    def _bind(self) -> None:
        goal, start, z, x, dx, ddx = self._rows
        self._set_views(goal=goal, start=start, z=z, x=x, dx=dx, ddx=ddx, psi=self._basis[0], centers=self._basis[1])

    def __deepcopy__(self, memo: dict[int, Any]) -> PeriodicDMP:
        return deepcopy_rebound(self, memo)

    @property
    def s(self) -> float:
        """Phase ``s`` (rad), in [0, 2π)."""
        return float(self._par[0])

    @s.setter
    def s(self, value: float) -> None:
        self._par[0] = value

    @property
    def alpha_z(self) -> float:
        return float(self._par[1])

    @property
    def beta_z(self) -> float:
        return float(self._par[2])

    @property
    def h(self) -> float:
        return float(self._par[3])

    @property
    def weights(self) -> FloatArray:
        """ω ``(N, m)``, a view: in-place updates change the motion."""
        return self.forcing.weights

    @weights.setter
    def weights(self, value: ArrayLike) -> None:
        self.forcing.weights = value

    @classmethod
    def fit(
        cls,
        t: ArrayLike,
        x: ArrayLike,
        Omega: float,
        goal: ArrayLike | None = None,
        n_basis: int = 30,
        alpha_z: float = 20.0,
        beta_z: float = 5.0,
        h: float = 2.5,
    ) -> PeriodicDMP:
        """Batch least-squares DMP of a demonstration.

        Args:
            t: sample times (s), ``(T,)``, strictly increasing, ideally whole periods.
            x: demonstrated positions ``(T, m)``.
            Omega: frequency of the demonstration (rad/s), > 0.
            goal: the attractor ``x_g`` ``(m,)``; default the mean of ``x``.

        The fitted DMP starts (:attr:`start`) at the first sample.
        """
        t = require_times(t)
        x = require_array("x", x, (t.size, None))
        Omega = require_positive("Omega", Omega)
        dmp = cls(x.shape[1], n_basis, alpha_z, beta_z, h)
        dmp.goal[:] = x.mean(axis=0) if goal is None else require_array("goal", goal, (x.shape[1],))
        dmp.start[:] = x[0]
        dx = np.gradient(x, t, axis=0)
        ddx = np.gradient(dx, t, axis=0)
        target = forcing_target(dmp.goal - x, dx, ddx, Omega, dmp.alpha_z, dmp.beta_z)
        dmp.forcing.fit(von_mises_basis(Omega * (t - t[0])[:, None], dmp.centers, dmp.h), target)
        dmp.reset()
        return dmp

    def reset(self, x0: ArrayLike | None = None, s0: float = 0.0) -> None:
        """Initial values ``s = s0``, ``x_d = x0`` (default :attr:`start`), ``z = 0``."""
        self.x[:] = self.start if x0 is None else require_array("x0", x0, (self.n_dims,))
        self.s = float(s0) % TWO_PI
        self.z[:] = 0.0
        self.dx[:] = 0.0
        self.ddx[:] = 0.0

    def forcing_target_into(
        self, out: FloatArray, x: FloatArray, dx: FloatArray, ddx: FloatArray, Omega: float
    ) -> FloatArray:
        """``γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)`` of one sample into ``out`` ``(m,)`` (float64 arrays)."""
        self._target(out, self.goal, x, dx, ddx, Omega, self._par[1], self._par[2])
        return out

    def step(self, Omega: float, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance by ``dt`` (s) at frequency ``Omega`` (rad/s): ``(x_d, ẋ_d, ẍ_d)`` buffers."""
        self._step(self._par, self._rows, self._basis, self.forcing._w, self._gamma, Omega, dt)
        return self.x, self.dx, self.ddx

    def rollout(self, Omega: float, dt: float, duration: float) -> tuple[FloatArray, FloatArray]:
        """:meth:`reset`, then ``duration`` (s) at constant ``Omega``: ``t (T,)``, ``x (T, m)``."""
        require_positive("dt", dt)
        n = round(require_positive("duration", duration) / dt)
        self.reset()
        xs = np.empty((n + 1, self.n_dims))
        xs[0] = self.x
        for k in range(1, n + 1):
            xs[k] = self.step(Omega, dt)[0]
        return np.arange(n + 1, dtype=np.float64) * dt, xs


class PeriodicLearningStep:
    """One online-learning tick of the manipulation primitive P₂ (seed A.1 III-C) as one kernel
    (:func:`tactile_skills.motion.kernels.periodic_learning_kernel`)::

        Ω = AFO(x, ρ_imp, dt)                      eq. (24)–(28), Ω = min_i φ_i (rad/s)
        (x_d, ẋ_d, ẍ_d) = DMP step at Ω            eq. (29)–(33)
        γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)     the forcing target of the measured sample
        RLS(ψ, γ_d, ρ_imp)                          eq. (34)–(37), ψ at the phase the step started from

    the same as ``afo.update``, ``dmp.step``, ``dmp.forcing_target_into`` and ``rls.update`` in a
    row, on the same objects (which stay usable on their own).

    Args:
        dmp, afo, rls: the three learners, for the same ``m``; ``rls`` must update ``dmp.weights``
            in place (``RecursiveLeastSquares(dmp.weights)``).

    Attributes:
        gamma_d: the forcing target of the last sample ``(m,)``.
    """

    def __init__(self, dmp: PeriodicDMP, afo: AdaptiveFrequencyOscillators, rls: RecursiveLeastSquares) -> None:
        from tactile_skills.motion.kernels import periodic_learning_kernel

        if afo.n_dims != dmp.n_dims or not np.shares_memory(rls.weights, dmp.forcing._w) \
                or rls.weights.shape != dmp.weights.shape:
            raise ConfigError("the learning step needs an AFO of the DMP's dimensions and an RLS on dmp.weights")
        self.dmp, self.afo, self.rls = dmp, afo, rls
        self.gamma_d = np.zeros(dmp.n_dims)
        self._afo_par = np.zeros(2)
        self._learn = periodic_learning_kernel()

    def __call__(self, x: FloatArray, dx: FloatArray, ddx: FloatArray, rho_imp: float, dt: float) -> float:
        """Learn from the measured ``x, ẋ, ẍ`` ``(m,)`` (float64) gated by ``1 − ρ_imp``; advance the DMP
        by ``dt`` (s). Returns ``Ω`` (rad/s); the DMP's ``x, dx, ddx`` hold ``x_d, ẋ_d, ẍ_d``."""
        afo, dmp, rls, par = self.afo, self.dmp, self.rls, self._afo_par
        par[0], par[1] = afo.mu, afo.a
        return self._learn(afo._rows, afo._coeffs, par, dmp._par, dmp._rows, dmp._basis, dmp.forcing._w, dmp._gamma,
                           rls.P, rls.weights, rls.forgetting, x, dx, ddx, self.gamma_d, rho_imp, dt)
