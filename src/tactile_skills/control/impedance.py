"""Cartesian impedance control with 6-D variable stiffness, the base of every torque law here.

The law (seed A.2 eq. (3), A.6 eq. (4), A.7 eq. (7)–(9)), all Cartesian quantities in ``O``::

    τ = Jᵀ (K x̃ + D (ẋ_d − ẋ) + Λ ẍ_d + f_ff) + c(q, q̇) + (I − Jᵀ J̄ᵀ) τ₀

with

* ``x̃ = [p_d − p; 2 log(q_d q̄)]`` the pose error (m, rad), ``(6,)``;
* ``K = diag(k)`` the stiffness of the reference (N/m, N·m/rad), changeable every tick;
* ``D = diag(2 ξ_i √(k_i Λ_ii))`` — damping from the damping ratio ``ξ`` and the task-space
  inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` (diagonal approximation of the factorisation design);
* ``Λ ẍ_d`` the inertial feed-forward (seed: ``M_C ẍ_d``);
* ``f_ff`` the feed-forward wrench the robot exerts (N, N·m);
* ``c(q, q̇) = C(q, q̇) q̇`` the joint-space Coriolis/centrifugal torque, which the seed writes
  ``Jᵀ C_C ẋ_d``; the two agree when ``ẋ = ẋ_d`` and the joint form also cancels the
  Coriolis coupling of the nullspace motion;
* ``τ₀ = k_n (q_n − q) − 2√k_n q̇`` a joint-space posture task projected into the nullspace with
  the dynamically consistent ``J̄ᵀ = Λ J M⁻¹``.

Gravity is not added: the backend compensates it.
"""

from __future__ import annotations

import math

import numpy as np

from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray, rotation_error_into
from tactile_skills.robot.state import N_JOINTS, RobotState


class CartesianImpedance:
    """The impedance law of the module docstring. ``signals``: the commanded task wrench."""

    name = "impedance"
    signal_names = ("f_cmd_x", "f_cmd_y", "f_cmd_z", "m_cmd_x", "m_cmd_y", "m_cmd_z")

    def __init__(self, nullspace: bool = True) -> None:
        self.nullspace = nullspace
        self.signals = np.zeros(6)
        #: pose error x̃ of the last tick (m, rad), ``(6,)``.
        self.pose_error = np.zeros(6)
        #: velocity error ẋ_d − ẋ of the last tick, ``(6,)``.
        self.velocity_error = np.zeros(6)
        #: diagonal of the damping ``D`` of the last tick (N·s/m, N·m·s/rad), ``(6,)``.
        self.damping = np.zeros(6)
        #: damping wrench ``D (ẋ_d − ẋ)`` of the last tick, ``(6,)``.
        self.damping_wrench = np.zeros(6)
        self._w_null = np.zeros(6)
        self._tmp6 = np.zeros(6)
        self._scratch = np.zeros(8)
        self._tau = np.zeros(N_JOINTS)
        self._tau0 = np.zeros(N_JOINTS)
        self._tmp7 = np.zeros(N_JOINTS)

    def reset(self, state: RobotState) -> None:
        self.pose_error[:] = 0.0
        self.velocity_error[:] = 0.0

    def impedance_wrench(self, state: RobotState, ref: Reference, stiffness: FloatArray, out: FloatArray) -> FloatArray:
        """``K x̃ + D (ẋ_d − ẋ) + Λ ẍ_d`` for the given stiffness ``(6,)``, into ``out``.

        Also refreshes :attr:`pose_error` and :attr:`velocity_error`.
        """
        e = self.pose_error
        np.subtract(ref.p_d, state.p, out=e[:3])
        rotation_error_into(e[3:], ref.quat_d, state.quat, self._scratch)
        np.subtract(ref.twist_d, state.twist, out=self.velocity_error)
        d = self.damping
        np.multiply(stiffness, state.Lambda.diagonal(), out=d)
        np.sqrt(d, out=d)
        d *= ref.damping_ratio
        d *= 2.0
        np.multiply(stiffness, e, out=out)
        np.multiply(d, self.velocity_error, out=self.damping_wrench)
        out += self.damping_wrench
        np.dot(state.Lambda, ref.accel_d, out=self._tmp6)
        out += self._tmp6
        return out

    def joint_torque(self, state: RobotState, ref: Reference, wrench: FloatArray) -> FloatArray:
        """``Jᵀ wrench + c(q, q̇) + (I − Jᵀ J̄ᵀ) τ₀`` into the controller's buffer.

        The nullspace term is folded into the task wrench, ``Jᵀ (wrench − Λ (M⁻¹Jᵀ)ᵀ τ₀) + τ₀``,
        which saves two matrix products per tick. ``wrench`` is not modified.
        """
        tau = self._tau
        k = ref.nullspace_stiffness
        if self.nullspace and k > 0.0:
            t0 = self._tau0
            np.subtract(ref.q_null, state.q, out=t0)
            t0 *= k
            np.multiply(state.dq, 2.0 * math.sqrt(k), out=self._tmp7)
            t0 -= self._tmp7
            np.dot(state.M_inv_JT.T, t0, out=self._tmp6)
            np.dot(state.Lambda, self._tmp6, out=self._w_null)
            np.subtract(wrench, self._w_null, out=self._w_null)
            np.dot(state.J.T, self._w_null, out=tau)
            tau += t0
        else:
            np.dot(state.J.T, wrench, out=tau)
        tau += state.coriolis
        return tau

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        w = self.impedance_wrench(state, ref, ref.stiffness, self.signals)
        w += ref.wrench_ff
        return self.joint_torque(state, ref, w)
