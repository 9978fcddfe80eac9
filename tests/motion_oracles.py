"""The numpy forms of the motion primitives' per-tick steps, kept only as oracles of
``tests/test_motion_kernels.py``.

Each class is the primitive as it was written before its kernel (:mod:`tactile_skills.motion.kernels`),
line by line the docstring's equations as in-place numpy and MuJoCo calls: the adaptive
frequency oscillators (seed A.1 eq. (24)–(28)), the periodic DMP step and forcing target
(eq. (29)–(33)), the RLS update (eq. (34)–(37)) and the Cartesian DMP step (seed A.3 eq. (11)).
Batch fitting and rollouts are not per-tick and stay with the package's classes. Not imported by
the package.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import IDENTITY_QUAT, FloatArray, as_quat, rotation_error_into
from tactile_skills.motion.discrete_dmp import ALPHA_Z, PhasePrimitive, TransformationSystem
from tactile_skills.motion.forcing import (
    ForcingTerm,
    forcing_target_into,
    periodic_centers,
    require_array,
    require_count,
    require_positive,
    transformation_rate_into,
    von_mises_basis,
)
from tactile_skills.motion.rls import require_forgetting

TWO_PI = 2.0 * math.pi


class NumpyAFO:
    """The oscillators of the module docstring.

    Args:
        n_dims: number of task coordinates ``m`` (≥ 1).
        Omega0: initial frequency ``φ₀`` (rad/s), > 0, for every coordinate.
        n_fourier: number of Fourier components ``M`` (≥ 1).
        mu: learning rate ``μ`` (1/s), > 0.
        a: coupling ``a``, > 0.
        theta0: initial phase ``θ₀`` (rad).

    Attributes:
        theta, phi: ``θ``, ``φ`` ``(m,)``; alpha, beta: views ``(m, M + 1)`` of the amplitudes;
        x_hat: prediction ``x̂`` ``(m,)`` of the last update.
    """

    def __init__(
        self,
        n_dims: int,
        Omega0: float,
        n_fourier: int = 1,
        mu: float = 1.0,
        a: float = 50.0,
        theta0: float = 2.0 * math.pi,
    ) -> None:
        self.n_dims = require_count("n_dims", n_dims)
        self.n_fourier = require_count("n_fourier", n_fourier)
        self.mu = require_positive("mu", mu)
        self.a = require_positive("a", a)
        self.theta = np.full(self.n_dims, float(theta0))
        self.phi = np.full(self.n_dims, require_positive("Omega0", Omega0))
        k = self.n_fourier + 1
        # [cos(cθ) | sin(cθ)] as sin(cθ + offset); amplitudes [α | β] side by side
        self._harmonics = np.tile(np.arange(k, dtype=float), 2)
        self._offsets = np.concatenate((np.full(k, 0.5 * math.pi), np.zeros(k)))
        self._coeffs = np.zeros((self.n_dims, 2 * k))
        self.alpha = self._coeffs[:, :k]
        self.beta = self._coeffs[:, k:]
        self._trig = np.zeros((self.n_dims, 2 * k))
        self._sin_theta = self._trig[:, k + 1]
        self._prod = np.zeros((self.n_dims, 2 * k))
        self._ones = np.ones(2 * k)
        self.x_hat = np.zeros(self.n_dims)
        self.error = np.zeros(self.n_dims)
        self._theta_col = self.theta[:, None]
        self._error_col = self.error[:, None]
        self._coupling = np.zeros(self.n_dims)
        self._tmp = np.zeros(self.n_dims)

    @property
    def frequency(self) -> float:
        """``Ω = min_i φ_i`` (rad/s), the frequency of the motion generator."""
        return min(self.phi.tolist())

    def predict_into(self, out: FloatArray) -> FloatArray:
        """``x̂`` (27) at the current phases into ``out`` ``(m,)``; refreshes the harmonics."""
        trig = self._trig
        np.multiply(self._theta_col, self._harmonics, out=trig)
        trig += self._offsets
        np.sin(trig, out=trig)
        np.multiply(self._coeffs, trig, out=self._prod)
        return np.dot(self._prod, self._ones, out=out)

    def update(self, x: FloatArray, rho_imp: float, dt: float) -> float:
        """One Euler step of (24)–(28) for the measured ``x`` ``(m,)``; returns ``Ω``.

        ``rho_imp`` is the stiffness shaping of seed A.1 eq. (20), in [0, 1]; ``dt`` in s.
        """
        gate = 1.0 - rho_imp
        e = self.error
        np.subtract(x, self.predict_into(self.x_hat), out=e)
        np.multiply(e, self._sin_theta, out=self._coupling)
        self._coupling *= gate * self.a * dt
        np.multiply(self.phi, gate * dt, out=self._tmp)
        self.theta += self._tmp
        self.theta -= self._coupling
        self.phi -= self._coupling
        np.multiply(self._trig, self._error_col, out=self._prod)
        self._prod *= gate * self.mu * dt
        self._coeffs += self._prod
        return self.frequency


class NumpyPeriodicDMP:
    """The periodic DMP of the module docstring for ``n_dims`` dimensions.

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
    """

    def __init__(
        self,
        n_dims: int,
        n_basis: int = 30,
        alpha_z: float = 20.0,
        beta_z: float = 5.0,
        h: float = 2.5,
    ) -> None:
        self.forcing = ForcingTerm(n_basis, n_dims)
        self.n_dims = self.forcing.n_dims
        self.n_basis = self.forcing.n_basis
        self.alpha_z = require_positive("alpha_z", alpha_z)
        self.beta_z = require_positive("beta_z", beta_z)
        self.h = require_positive("h", h)
        self.centers = periodic_centers(self.n_basis)
        self.goal = np.zeros(self.n_dims)
        self.start = np.zeros(self.n_dims)
        self.s = 0.0
        self.z = np.zeros(self.n_dims)
        self.x = np.zeros(self.n_dims)
        self.dx = np.zeros(self.n_dims)
        self.ddx = np.zeros(self.n_dims)
        self.psi = np.zeros(self.n_basis)
        self._gamma = np.zeros(self.n_dims)
        self._error = np.zeros(self.n_dims)
        self._target_error = np.zeros(self.n_dims)
        self._tmp = np.zeros(self.n_dims)
        self.reset()

    @property
    def weights(self) -> FloatArray:
        """ω ``(N, m)``, a view: in-place updates change the motion."""
        return self.forcing.weights

    @weights.setter
    def weights(self, value: ArrayLike) -> None:
        self.forcing.weights = value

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
        """``γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)`` of one sample into ``out`` ``(m,)``."""
        np.subtract(self.goal, x, out=self._target_error)
        return forcing_target_into(out, self._target_error, dx, ddx, Omega, self.alpha_z, self.beta_z, self._tmp)

    def step(self, Omega: float, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance by ``dt`` (s) at frequency ``Omega`` (rad/s): ``(x_d, ẋ_d, ẍ_d)`` buffers."""
        psi = von_mises_basis(self.s, self.centers, self.h, out=self.psi)
        gamma = self.forcing.evaluate_into(psi, 1.0, self._gamma)
        np.subtract(self.goal, self.x, out=self._error)
        dz = transformation_rate_into(self.ddx, self._error, self.z, gamma, Omega, self.alpha_z, self.beta_z, self._tmp)
        np.multiply(dz, dt, out=self._tmp)
        self.z += self._tmp
        dz *= Omega
        np.multiply(self.z, Omega, out=self.dx)
        np.multiply(self.dx, dt, out=self._tmp)
        self.x += self._tmp
        self.s = (self.s + Omega * dt) % TWO_PI
        return self.x, self.dx, self.ddx


class NumpyRLS:
    """The update (34)–(37) of the module docstring, in place on a weight array.

    Args:
        weights: ``ω`` ``(N, m)``, updated in place — pass ``PeriodicDMP.weights``.
        forgetting: ``λ`` in (0, 1].
        p0: initial inverse covariance ``P(0)`` (37), > 0.

    Attributes:
        P: inverse covariances ``(N, m)``.
    """

    def __init__(self, weights: FloatArray, forgetting: float = 0.9995, p0: float = 1.0) -> None:
        if not isinstance(weights, np.ndarray) or weights.ndim != 2 or weights.dtype != np.float64:
            raise ConfigError("weights must be a float64 array of shape (N, m), updated in place")
        self.weights = weights
        self.forgetting = require_forgetting(forgetting)
        self.P = np.full(weights.shape, require_positive("p0", p0))
        self._gain = np.zeros(weights.shape)
        self._error = np.zeros(weights.shape)

    def update(self, psi: FloatArray, gamma_d: FloatArray, rho_imp: float) -> None:
        """One update from activations ``psi`` ``(N,)`` and target ``gamma_d`` ``(m,)``.

        ``rho_imp`` in [0, 1] gates the weight change (36).
        """
        psi_col = psi.reshape(-1, 1)
        gain = self._gain
        np.multiply(self.P, psi_col, out=gain)
        gain += self.forgetting
        self.P /= gain
        np.multiply(self.P, psi_col, out=gain)
        gain *= 1.0 - rho_imp
        e = self._error
        np.subtract(gamma_d, self.weights, out=e)
        e *= gain
        self.weights += e


class NumpyCartesianDMP(PhasePrimitive):
    """The Cartesian DMP of the module docstring.

    Args:
        weights: ``w`` ``(N, 6)``.
        tau: temporal scaling (s) used by :meth:`reset` when none is given, > 0.
        start_p, goal_p: start and goal positions (m) ``(3,)``.
        start_q, goal_q: start and goal orientations ``(4,)`` (w, x, y, z), normalised.
        alpha_z, beta_z, alpha_x: gains, > 0 (defaults of the discrete DMP).

    Attributes:
        p, q, v, omega: the state after the last step (reused buffers).
    """

    def __init__(
        self,
        weights: ArrayLike,
        tau: float,
        start_p: ArrayLike,
        goal_p: ArrayLike,
        start_q: ArrayLike = IDENTITY_QUAT,
        goal_q: ArrayLike = IDENTITY_QUAT,
        alpha_z: float = ALPHA_Z,
        beta_z: float | None = None,
        alpha_x: float | None = None,
    ) -> None:
        w = require_array("weights", weights, (None, 6))
        self.system = TransformationSystem(w.shape[0], 6, alpha_z, beta_z, alpha_x)
        self.system.forcing.weights = w
        self.tau = require_positive("tau", tau)
        self.start_p = require_array("start_p", start_p, (3,)).copy()
        self.goal_p = require_array("goal_p", goal_p, (3,)).copy()
        self.start_q = as_quat(require_array("start_q", start_q, (4,)))
        self.goal_q = as_quat(require_array("goal_q", goal_q, (4,)))
        self.p = self.start_p.copy()
        self.q = self.start_q.copy()
        self.v = self.system.velocity[:3]
        self.omega = self.system.velocity[3:]
        self._error = np.zeros(6)
        self._error_p = self._error[:3]
        self._error_o = self._error[3:]
        self._tmp = np.zeros(3)
        self._scratch = np.zeros(8)
        self._dq = np.zeros(4)
        self.reset()

    def reset(self, p0: ArrayLike | None = None, q0: ArrayLike | None = None, tau: float | None = None) -> None:
        """Start a run at ``p0``, ``q0`` (default the start) with ``tau`` (default :attr:`tau`)."""
        self.p[:] = self.start_p if p0 is None else require_array("p0", p0, (3,))
        self.q[:] = self.start_q if q0 is None else as_quat(require_array("q0", q0, (4,)))
        self.system.reset(self.tau if tau is None else tau)

    def step(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` (s): ``p (3,)``, ``q (4,)``, ``v (3,)``, ``omega (3,)`` (buffers)."""
        np.subtract(self.goal_p, self.p, out=self._error_p)
        rotation_error_into(self._error_o, self.goal_q, self.q, self._scratch)
        self.system.advance(self._error, dt)
        np.multiply(self.v, dt, out=self._tmp)
        self.p += self._tmp
        dq = self._dq
        dq[:] = IDENTITY_QUAT
        mujoco.mju_quatIntegrate(dq, self.omega, dt)
        mujoco.mju_mulQuat(self.q, dq, self.q)
        mujoco.mju_normalize4(self.q)
        return self.p, self.q, self.v, self.omega
