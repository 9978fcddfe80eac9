"""Cartesian DMP: the edge ``a = {w, g, τ}`` of the task graph (seed A.3 §3.3.1 eq. (11)).

Position and orientation share one phase ``x`` (Ude et al. 2014, "Orientation in Cartesian
space dynamic movement primitives"), all vectors in the base frame::

    τ ẋ = −α_x x
    τ ż = α_z (β_z (g_p − p) − z) + f_p(x),          τ ṗ = z
    τ η̇ = α_z (β_z 2 log(g_q * q̄) − η) + f_o(x),    τ q̇ = ½ η * q
    f_p, f_o = x Σ_i w_i ψ_i(x) / Σ_i ψ_i(x)

* ``p`` position (m) ``(3,)``, ``v = ṗ = z/τ`` (m/s); ``q`` unit quaternion ``(w, x, y, z)``,
  ``ω = η/τ`` angular velocity (rad/s); ``2 log(g_q * q̄)`` the rotation vector from ``q`` to
  the goal (:func:`~tactile_skills.geometry.rotations.rotation_error`, shorter arc);
* ``w`` weights ``(N, 6)``: columns 0–2 position, 3–5 orientation;
* ``τ`` temporal scaling (s), the demonstration's duration by default (seed A.3 eq. (11));
  the phase, bases, gains and integration are those of
  :class:`~tactile_skills.motion.discrete_dmp.TransformationSystem`.

The position part is three discrete DMPs sharing the phase. The orientation update is
``q ← exp(ω dt / 2) * q`` (:func:`~tactile_skills.geometry.rotations.quat_exp` convention),
renormalised every step, so ``q`` stays a unit quaternion. As in
:mod:`tactile_skills.motion.discrete_dmp` the forcing terms are scaled by the phase only; Ude et
al. also multiply ``f_o`` by ``diag(2 log(g_q * q̄_0))``, which vanishes for rotations that
return to their start.

Fitting: from samples ``(t, p, q)``, ``v`` and ``ω`` by finite differences (``ω`` from
``2 log(q_{k+1} * q̄_k)``), accelerations likewise, and
``f_d = τ² [v̇; ω̇] − α_z (β_z [g_p − p; 2 log(g_q * q̄)] − τ [v; ω])``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.geometry.rotations import IDENTITY_QUAT, FloatArray, as_quat, rotation_error
from tactile_skills.motion.discrete_dmp import ALPHA_Z, PhasePrimitive, TransformationSystem
from tactile_skills.motion.forcing import PackedViews, deepcopy_rebound, require_array, require_positive, require_times

#: samples per τ of the rollout that :meth:`CartesianDMP.reversed` refits
REVERSE_SAMPLES = 1000


def continuous_quats(q: ArrayLike) -> FloatArray:
    """Unit quaternions ``(T, 4)`` with signs flipped so neighbours lie in one hemisphere."""
    q = as_quat(q)
    flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0.0
    sign = np.cumprod(np.where(flips, -1.0, 1.0))
    return np.concatenate((q[:1], q[1:] * sign[:, None]))


class CartesianDMP(PackedViews, PhasePrimitive):
    """The Cartesian DMP of the module docstring; one step is one compiled kernel
    (:func:`tactile_skills.motion.kernels.cartesian_dmp_step`).

    Args:
        weights: ``w`` ``(N, 6)``.
        tau: temporal scaling (s) used by :meth:`reset` when none is given, > 0.
        start_p, goal_p: start and goal positions (m) ``(3,)``.
        start_q, goal_q: start and goal orientations ``(4,)`` (w, x, y, z), normalised.
        alpha_z, beta_z, alpha_x: gains, > 0 (defaults of the discrete DMP).

    Attributes:
        p, q, v, omega: the state after the last step (reused buffers).
        The arrays (and the transformation system's ``z``, velocity, acceleration, ``ψ``, centres
        and widths) are views of one packed buffer
        (:data:`~tactile_skills.motion.kernels.CARTESIAN_LAYOUT`): change them in place.
    """

    p: FloatArray
    q: FloatArray
    goal_p: FloatArray
    goal_q: FloatArray
    start_p: FloatArray
    start_q: FloatArray
    v: FloatArray
    omega: FloatArray
    centers: FloatArray
    widths: FloatArray
    _VIEWS = frozenset({"p", "q", "goal_p", "goal_q", "start_p", "start_q", "v", "omega", "centers", "widths"})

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
        from tactile_skills.motion.kernels import cartesian_dmp_kernel, cartesian_offsets

        w = require_array("weights", weights, (None, 6))
        self.system = TransformationSystem(w.shape[0], 6, alpha_z, beta_z, alpha_x)
        self.system.forcing.weights = w
        self.tau = require_positive("tau", tau)
        self._slices = cartesian_offsets(w.shape[0])
        self._buf = np.zeros(self._slices["end"].stop)
        centers, widths = self.system.centers, self.system.widths
        self._bind()
        self.centers[:] = centers
        self.widths[:] = widths
        self.start_p[:] = require_array("start_p", start_p, (3,))
        self.goal_p[:] = require_array("goal_p", goal_p, (3,))
        self.start_q[:] = as_quat(require_array("start_q", start_q, (4,)))
        self.goal_q[:] = as_quat(require_array("goal_q", goal_q, (4,)))
        self._step = cartesian_dmp_kernel()
        self.reset()

    def _bind(self) -> None:
        b, o, sys = self._buf, self._slices, self.system
        self._set_views(p=b[o["p"]], q=b[o["q"]], goal_p=b[o["goal_p"]], goal_q=b[o["goal_q"]],
                        start_p=b[o["start_p"]], start_q=b[o["start_q"]], centers=b[o["centers"]],
                        widths=b[o["widths"]], v=b[o["velocity"]][:3], omega=b[o["velocity"]][3:])
        # The transformation system keeps its state in this buffer too: it updates it in place.
        sys.z, sys.velocity, sys.acceleration = b[o["z"]], b[o["velocity"]], b[o["acceleration"]]
        sys.psi, sys.centers, sys.widths = b[o["psi"]], self.centers, self.widths

    def __deepcopy__(self, memo: dict[int, Any]) -> CartesianDMP:
        return deepcopy_rebound(self, memo)

    @classmethod
    def fit(cls, t: np.ndarray, p: np.ndarray, q: np.ndarray, n_basis: int = 30) -> CartesianDMP:
        """DMP of a demonstration: times ``t`` ``(T,)`` (s), ``p`` ``(T, 3)`` (m), ``q`` ``(T, 4)``.

        ``τ = t[-1] − t[0]``; start and goal are the first and last samples.
        """
        t = require_times(t)
        p = require_array("p", p, (t.size, 3))
        q = continuous_quats(require_array("q", q, (t.size, 4)))
        dmp = cls(np.zeros((n_basis, 6)), t[-1] - t[0], p[0], p[-1], q[0], q[-1])
        increments = rotation_error(q[1:], q[:-1])
        turned = np.concatenate((np.zeros((1, 3)), np.cumsum(increments, axis=0)))
        vel = np.gradient(np.hstack((p, turned)), t, axis=0)
        error = np.hstack((dmp.goal_p - p, rotation_error(dmp.goal_q, q)))
        dmp.system.fit(t, error, vel, np.gradient(vel, t, axis=0), dmp.tau)
        return dmp

    def reset(self, p0: ArrayLike | None = None, q0: ArrayLike | None = None, tau: float | None = None) -> None:
        """Start a run at ``p0``, ``q0`` (default the start) with ``tau`` (default :attr:`tau`)."""
        self.p[:] = self.start_p if p0 is None else require_array("p0", p0, (3,))
        self.q[:] = self.start_q if q0 is None else as_quat(require_array("q0", q0, (4,)))
        self.system.reset(self.tau if tau is None else tau)

    def step(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance by ``dt`` (s): ``p (3,)``, ``q (4,)``, ``v (3,)``, ``omega (3,)`` (buffers)."""
        sys = self.system
        sys.x = self._step(self._buf, sys.forcing._w, sys.x, sys.tau, sys.alpha_z, sys.beta_z, sys.alpha_x, dt)
        sys.t += dt
        return self.p, self.q, self.v, self.omega

    def rollout(self, dt: float, tau: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A run from the start until ``t ≥ τ``: ``t (T,)`` (s), ``p (T, 3)``, ``q (T, 4)``."""

        def initial() -> tuple[FloatArray, ...]:
            self.reset(tau=tau)
            return self.p, self.q

        samples = self._run(initial, self.step, dt)
        ps = np.array([s[0] for s in samples])
        return np.arange(len(ps), dtype=np.float64) * dt, ps, np.array([s[1] for s in samples])

    def reversed(self) -> CartesianDMP:
        """The DMP of the time-reversed motion: from the goal back to the start, same ``τ``.

        Refits a rollout of this DMP (``REVERSE_SAMPLES`` steps per ``τ``) played backwards;
        start and goal are this DMP's goal and start exactly.
        """
        twin = CartesianDMP.from_dict(self.to_dict())
        t, p, q = twin.rollout(self.tau / REVERSE_SAMPLES)
        back = CartesianDMP.fit(t[-1] - t[::-1], p[::-1], q[::-1], self.n_basis)
        back.tau = self.tau
        back.start_p[:] = self.goal_p
        back.start_q[:] = self.goal_q
        back.goal_p[:] = self.start_p
        back.goal_q[:] = self.start_q
        return back

    def to_dict(self) -> dict[str, Any]:
        """JSON-able parameters; :meth:`from_dict` restores the DMP."""
        return {
            **self.system.to_dict(),
            "tau": self.tau,
            "start_p": self.start_p.tolist(),
            "goal_p": self.goal_p.tolist(),
            "start_q": self.start_q.tolist(),
            "goal_q": self.goal_q.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CartesianDMP:
        """Inverse of :meth:`to_dict`."""
        return cls(
            d["weights"],
            d["tau"],
            d["start_p"],
            d["goal_p"],
            d["start_q"],
            d["goal_q"],
            d["alpha_z"],
            d["beta_z"],
            d["alpha_x"],
        )
