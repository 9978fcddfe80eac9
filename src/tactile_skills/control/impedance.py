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

from typing import TYPE_CHECKING

from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord
from tactile_skills.robot.state import N_JOINTS, RobotState

if TYPE_CHECKING:
    from tactile_skills.control.kernels import ImpedanceKernels


class ImpedanceTerms(PackedRecord):
    """The results of one impedance tick, in the one buffer the kernels write.

    Attributes:
        wrench: the commanded task wrench (the controller's ``signals``), ``(6,)``.
        pose_error: ``x̃`` (m, rad), ``(6,)``.
        velocity_error: ``ẋ_d − ẋ``, ``(6,)``.
        damping: the diagonal of ``D`` (N·s/m, N·m·s/rad), ``(6,)``.
        damping_wrench: ``D (ẋ_d − ẋ)``, ``(6,)``.
        tau: the joint torque (N·m), ``(7,)``.
        tau0: the posture torque ``τ₀`` before the projection, ``(7,)``.
        a: ``(M⁻¹Jᵀ)ᵀ τ₀``, ``(6,)``.
        jbar_tau0: ``J̄ᵀ τ₀ = Λ a``, the part of ``τ₀`` the projection removes, ``(6,)``.
    """

    wrench = Packed(6)
    pose_error = Packed(6)
    velocity_error = Packed(6)
    damping = Packed(6)
    damping_wrench = Packed(6)
    tau = Packed(N_JOINTS)
    tau0 = Packed(N_JOINTS)
    a = Packed(6)
    jbar_tau0 = Packed(6)


class CartesianImpedance:
    """The impedance law of the module docstring. ``signals``: the commanded task wrench.

    A thin shell over the compiled kernels of :mod:`tactile_skills.control.kernels` (compiled,
    or loaded from numba's cache, when the first controller is constructed).
    """

    name = "impedance"
    signal_names = ("f_cmd_x", "f_cmd_y", "f_cmd_z", "m_cmd_x", "m_cmd_y", "m_cmd_z")

    def __init__(self, nullspace: bool = True) -> None:
        from tactile_skills.control.kernels import impedance_kernels  # numba: only once a law is built

        self._kernels: ImpedanceKernels = impedance_kernels()
        self.nullspace = nullspace
        self.terms = ImpedanceTerms()
        self._buf = self.terms.packed
        self.signals = self.terms.wrench
        #: pose error x̃ of the last tick (m, rad), ``(6,)``.
        self.pose_error = self.terms.pose_error
        #: velocity error ẋ_d − ẋ of the last tick, ``(6,)``.
        self.velocity_error = self.terms.velocity_error
        #: diagonal of the damping ``D`` of the last tick (N·s/m, N·m·s/rad), ``(6,)``.
        self.damping = self.terms.damping
        #: damping wrench ``D (ẋ_d − ẋ)`` of the last tick, ``(6,)``.
        self.damping_wrench = self.terms.damping_wrench
        self._tau = self.terms.tau

    def reset(self, state: RobotState) -> None:
        self.pose_error[:] = 0.0
        self.velocity_error[:] = 0.0

    def impedance_wrench(self, state: RobotState, ref: Reference, stiffness: FloatArray, out: FloatArray) -> FloatArray:
        """``K x̃ + D (ẋ_d − ẋ) + Λ ẍ_d`` for the given stiffness ``(6,)``, into ``out``.

        Also refreshes :attr:`pose_error`, :attr:`velocity_error`, :attr:`damping` and
        :attr:`damping_wrench`. ``stiffness`` and ``out`` are contiguous float arrays.
        """
        self._kernels.wrench(state.packed, state.Lambda, ref.packed, stiffness, self._buf, out)
        return out

    def joint_torque(self, state: RobotState, ref: Reference, wrench: FloatArray) -> FloatArray:
        """``Jᵀ wrench + c(q, q̇) + (I − Jᵀ J̄ᵀ) τ₀`` into the controller's buffer.

        The nullspace term is folded into the task wrench, ``Jᵀ (wrench − Λ (M⁻¹Jᵀ)ᵀ τ₀) + τ₀``,
        which saves two matrix products per tick. ``wrench`` (contiguous) is not modified.
        """
        self._kernels.joint_torque(state.packed, state.J, state.M_inv_JT, state.Lambda, state.coriolis,
                                   ref.packed, wrench, self.nullspace, self._buf)
        return self._tau

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        self._kernels.torque(state.packed, state.J, state.M_inv_JT, state.Lambda, state.coriolis,
                             ref.packed, self.nullspace, self._buf)
        return self._tau
