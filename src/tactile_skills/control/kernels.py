"""The compiled per-tick arithmetic of the torque laws (numba; rules in :mod:`tactile_skills.jit`).

The laws' classes (:mod:`~tactile_skills.control.impedance`, ...) are thin shells that import this
module when the first one is constructed and call one kernel per tick. Everything the kernels
call lives in this file, because numba's cache is invalidated only by a change of the kernel's
own file: the *helpers* here are the plain math of the docstrings, on named vectors, and the
*kernels* built by :func:`impedance_kernels` unpack the packed buffers of
:class:`~tactile_skills.robot.state.RobotState`, :class:`~tactile_skills.control.reference.Reference`
and the law's own :class:`~tactile_skills.packed.PackedRecord` into those vectors. The buffer
offsets are closure constants of the builder, so a change of a layout compiles anew.

Inputs are never checked here: a non-finite input gives a non-finite output (numpy's semantics),
which the safety layer stops on.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from tactile_skills.control.csf import CSFBuffer
from tactile_skills.control.energy_tank import TankBuffer
from tactile_skills.control.force import PIDBuffer
from tactile_skills.control.impedance import ImpedanceTerms
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import ShapingBuffer
from tactile_skills.control.ufic import UFICBuffer
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.jit import helper, kernel
from tactile_skills.packed import PackedRecord
from tactile_skills.robot.state import N_JOINTS, RobotState

_MIN_NORM = 1e-15  # MuJoCo's mjMINVAL: below it mju_normalize3 returns the x axis


@helper
def quat_mul(a: FloatArray, b: FloatArray) -> tuple[float, float, float, float]:
    """The Hamilton product ``a b`` (MuJoCo's ``mju_mulQuat``), as ``(w, x, y, z)``."""
    return (a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


@helper
def quat_mul_conj(a: FloatArray, b: FloatArray) -> tuple[float, float, float, float]:
    """``a b̄`` (``mju_mulQuat(a, mju_negQuat(b))``), as ``(w, x, y, z)``."""
    return (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3],
            -a[0] * b[1] + a[1] * b[0] - a[2] * b[3] + a[3] * b[2],
            -a[0] * b[2] + a[1] * b[3] + a[2] * b[0] - a[3] * b[1],
            -a[0] * b[3] - a[1] * b[2] + a[2] * b[1] + a[3] * b[0])


@helper
def quat_to_matrix(R: FloatArray, q: FloatArray) -> None:
    """``R`` ``(3, 3)`` of the unit quaternion ``q`` (MuJoCo's ``mju_quat2Mat``)."""
    if q[0] == 1.0 and q[1] == 0.0 and q[2] == 0.0 and q[3] == 0.0:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
        return
    q00, q01, q02, q03 = q[0] * q[0], q[0] * q[1], q[0] * q[2], q[0] * q[3]
    q11, q12, q13 = q[1] * q[1], q[1] * q[2], q[1] * q[3]
    q22, q23, q33 = q[2] * q[2], q[2] * q[3], q[3] * q[3]
    R[0, 0], R[1, 1], R[2, 2] = q00 + q11 - q22 - q33, q00 - q11 + q22 - q33, q00 - q11 - q22 + q33
    R[0, 1], R[0, 2] = 2.0 * (q12 - q03), 2.0 * (q13 + q02)
    R[1, 0], R[1, 2] = 2.0 * (q12 + q03), 2.0 * (q23 - q01)
    R[2, 0], R[2, 1] = 2.0 * (q13 - q02), 2.0 * (q23 + q01)


@helper
def rotation_error(e: FloatArray, q_d: FloatArray, q: FloatArray) -> None:
    """``e = 2 log(q_d q̄)`` (rad) on the shorter arc, as MuJoCo's ``mju_quat2Vel`` computes it.

    The product ``r = q_d q̄ = (w, v)`` is flipped to ``w ≥ 0``; then
    ``e = 2 atan2(‖v‖, w) v / ‖v‖`` (along the x axis for ``‖v‖`` below 1e-15).
    """
    w, x, y, z = quat_mul_conj(q_d, q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < _MIN_NORM:
        x, y, z = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / s
        x, y, z = x * inv, y * inv, z * inv
    angle = 2.0 * math.atan2(s, w)
    if angle > math.pi:
        angle -= 2.0 * math.pi
    e[0] = angle * x
    e[1] = angle * y
    e[2] = angle * z


@helper
def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` (``a`` unless ``b < a``: a NaN ``a`` stays), not IEEE's."""
    return b if b < a else a


@helper
def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` (``a`` unless ``b > a``)."""
    return b if b > a else a


@helper
def np_min(a: float, b: float) -> float:
    """numpy's ``minimum(a, b)``: NaN if either is."""
    return a if (a < b or a != a) else b


@helper
def np_max(a: float, b: float) -> float:
    """numpy's ``maximum(a, b)``: NaN if either is."""
    return a if (a > b or a != a) else b


@helper
def dot(a: FloatArray, b: FloatArray) -> float:
    """``aᵀ b`` over the length of ``a``."""
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


@helper
def impedance_wrench(w: FloatArray, e: FloatArray, ev: FloatArray, d: FloatArray, dw: FloatArray,
                     p: FloatArray, quat: FloatArray, twist: FloatArray, Lambda: FloatArray,
                     p_d: FloatArray, quat_d: FloatArray, twist_d: FloatArray, accel_d: FloatArray,
                     k: FloatArray, xi: FloatArray) -> None:
    """``w = K x̃ + D (ẋ_d − ẋ) + Λ ẍ_d`` with ``D_i = 2 ξ_i √(k_i Λ_ii)`` (seed A.2 eq. (3)).

    Also fills ``e = x̃ = [p_d − p; 2 log(q_d q̄)]``, ``ev = ẋ_d − ẋ``, ``d`` (the diagonal of
    ``D``) and ``dw = D (ẋ_d − ẋ)``.
    """
    for i in range(3):
        e[i] = p_d[i] - p[i]
    rotation_error(e[3:], quat_d, quat)
    for i in range(6):
        ev[i] = twist_d[i] - twist[i]
        d[i] = math.sqrt(k[i] * Lambda[i, i]) * xi[i] * 2.0
        dw[i] = d[i] * ev[i]
        inertial = 0.0
        for j in range(6):
            inertial += Lambda[i, j] * accel_d[j]
        w[i] = k[i] * e[i] + dw[i] + inertial


@helper
def ufic_impedance_wrench(w: FloatArray, e: FloatArray, ev: FloatArray, d: FloatArray, dw: FloatArray,
                          p: FloatArray, quat: FloatArray, twist: FloatArray, Lambda: FloatArray,
                          p_d: FloatArray, quat_d: FloatArray, twist_d: FloatArray, accel_d: FloatArray,
                          k: FloatArray, k_max: FloatArray, xi: FloatArray, rho_imp: float,
                          damping_floor: float) -> None:
    """UFIC's ``w = K_C x̃ + D_C (ẋ_d − ẋ) + Λ ẍ_d`` (seed A.2 eq. (3)) with the shaped stiffness
    ``k = K_C = ρ_imp K_max`` and the damping of :mod:`~tactile_skills.control.ufic`::

        D_C = diag(d),   d_i = 2 ξ_i max(√ρ_imp, c_D) √(K_max,i Λ_ii)

    (``c_D = damping_floor``; 1 is the seed's fixed ``D_C``, A.2 eq. (17)). Fills ``e``, ``ev``,
    ``d`` and ``dw`` as :func:`impedance_wrench` does; ``ρ_imp`` below 0 counts as 0.
    """
    scale = py_max(math.sqrt(py_max(rho_imp, 0.0)), damping_floor)
    for i in range(3):
        e[i] = p_d[i] - p[i]
    rotation_error(e[3:], quat_d, quat)
    for i in range(6):
        ev[i] = twist_d[i] - twist[i]
        d[i] = math.sqrt(k_max[i] * Lambda[i, i]) * xi[i] * 2.0 * scale
        dw[i] = d[i] * ev[i]
        inertial = 0.0
        for j in range(6):
            inertial += Lambda[i, j] * accel_d[j]
        w[i] = k[i] * e[i] + dw[i] + inertial


@helper
def joint_torque(tau: FloatArray, tau0: FloatArray, a: FloatArray, jbar_tau0: FloatArray, w: FloatArray,
                 q: FloatArray, dq: FloatArray, J: FloatArray, M_inv_JT: FloatArray, Lambda: FloatArray,
                 coriolis: FloatArray, q_null: FloatArray, k_null: float, nullspace: bool) -> None:
    """``τ = Jᵀ w + c(q, q̇) + (I − Jᵀ J̄ᵀ) τ₀`` with ``τ₀ = k_n (q_n − q) − 2√k_n q̇``.

    Computed as ``τ = Jᵀ (w − J̄ᵀ τ₀) + τ₀ + c`` with ``J̄ᵀ τ₀ = Λ a``, ``a = (M⁻¹Jᵀ)ᵀ τ₀``. Without
    the nullspace task (``nullspace`` off, or ``k_n`` not positive) ``τ₀``, ``a`` and ``J̄ᵀ τ₀`` are
    zero and ``M⁻¹Jᵀ``, ``Λ`` are not read.
    """
    n = q.shape[0]
    tau0[:] = 0.0
    a[:] = 0.0
    jbar_tau0[:] = 0.0
    if nullspace and k_null > 0.0:
        damping = 2.0 * math.sqrt(k_null)
        for j in range(n):
            tau0[j] = k_null * (q_null[j] - q[j]) - damping * dq[j]
        for i in range(6):
            for j in range(n):
                a[i] += M_inv_JT[j, i] * tau0[j]
        for i in range(6):
            for j in range(6):
                jbar_tau0[i] += Lambda[i, j] * a[j]
    for j in range(n):
        acc = 0.0
        for i in range(6):
            acc += J[i, j] * (w[i] - jbar_tau0[i])
        tau[j] = acc + tau0[j] + coriolis[j]


@helper
def cosine_step(u: float) -> float:
    """``1`` for ``u ≤ 0``, ``½ (1 + cos(π u))`` on ``(0, 1)``, ``0`` from 1 on: the seed's smooth switch."""
    if u <= 0.0:
        return 1.0
    if u >= 1.0:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * u))


@helper
def pre_contact_shaping(x_c_err_z: float, x_min: float, delta_pc: float) -> float:
    """``ρ_pc`` of seed A.2 eq. (13); ``x_c_err_z = x_c,z − x_z`` (m)."""
    return cosine_step((x_min - x_c_err_z) / delta_pc)


@helper
def contact_shaping(alignment: float, s_min: float, delta_c: float) -> float:
    """``ρ_c`` of seed A.2 eq. (14) of the alignment error (N·m): the seed's ``f_dᵀ (x_c − x)``;
    :func:`ufic_kernel` passes ``f_dᵀ (x − x_d)`` (:mod:`~tactile_skills.control.shaping`)."""
    return cosine_step((alignment - s_min) / delta_c)


@helper
def deviation_shaping(error_along_force: float, delta_frc: float) -> float:
    """Contact-loss shaping of seed A.1 eq. (9) / A.5 eq. (7); ``error_along_force = f̂_dᵀ (x_d − x)`` (m)."""
    if error_along_force >= 0.0:
        return 1.0
    return cosine_step(-error_along_force / delta_frc)


@helper
def shaping_h(S: float, metric: bool, s_t: float, s_max: float) -> float:
    """``h = 1 − S/S_t`` (metric form, seed A.2 eq. (5)) or ``(S_max − S)/S_max`` (energy, A.1 eq. (22))."""
    return 1.0 - S / s_t if metric else (s_max - S) / s_max


@helper
def shaping_step(rho: float, h: float, error_norm: float, dt: float, rho_min: float, rate: float, guard: bool,
                 guard_tolerance: float) -> float:
    """``ρ_imp`` after one tick of ``ρ̇_imp`` (seed A.2 eq. (7)–(8)), ``ρ = h ρ_imp + ρ_min``::

        ρ̇_imp = min{ρ, 0} if ρ_imp = 1;  ρ if 0 < ρ_imp < 1;  max{ρ, 0} if ρ_imp = 0

    and ``ρ̇_imp ≤ 0`` while ``|x̃| > guard_tolerance`` with the guard of eq. (17)–(19) on.
    """
    rho_dot = h * rho + rho_min
    if rho >= 1.0:
        rho_dot = py_min(rho_dot, 0.0)
    elif rho <= 0.0:
        rho_dot = py_max(rho_dot, 0.0)
    if guard and error_norm > guard_tolerance:
        rho_dot = py_min(rho_dot, 0.0)
    return py_min(py_max(rho + rate * rho_dot * dt, 0.0), 1.0)


@helper
def shaping_would_rise(rho: float, h: float, rho_min: float) -> bool:
    """Whether ``ρ̇_imp`` would be positive at ``h`` if the guard allowed it."""
    return rho < 1.0 and h * rho + rho_min > 0.0


@helper
def storage_energy(Lambda: FloatArray, ev: FloatArray, k: FloatArray, e: FloatArray) -> float:
    """``S = ½ ẋ̃ᵀ Λ ẋ̃ + ½ x̃ᵀ K_C x̃`` (J), seed A.1 eq. (11) with ``M_C = Λ``."""
    kinetic = 0.0
    potential = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            row += Lambda[i, j] * ev[j]
        kinetic += ev[i] * row
        potential += e[i] * (k[i] * e[i])
    return 0.5 * kinetic + 0.5 * potential


@helper
def force_pid(out: FloatArray, integral: FloatArray, error: FloatArray, prev_error: FloatArray,
              derivative: FloatArray, f_d: FloatArray, wrench_ext: FloatArray, kp: FloatArray, ki: FloatArray,
              kd: FloatArray, limit: FloatArray, dt: float, integrate: bool, use_derivative: bool, primed: bool,
              smoothing: float) -> bool:
    """One tick of the force PID (seed A.2 eq. (10)–(11)), all in the task frame::

        f̃ = f_d + F_ext,   f_frc^ee = f_d + K_p f̃ + K_i ∫ f̃ dt + K_d d/dt f̃

    ``K_i ∫ f̃`` clamped to ``±limit`` per axis and held while ``integrate`` is off; the derivative
    low-passed with ``smoothing = 1 − exp(−2π f_c dt)``. Returns whether the derivative is primed.
    """
    for i in range(6):
        error[i] = f_d[i] + wrench_ext[i]
        if integrate:
            integral[i] = np_max(np_min(integral[i] + ki[i] * error[i] * dt, limit[i]), -limit[i])
        out[i] = kp[i] * error[i] + f_d[i] + integral[i]
    if use_derivative:
        for i in range(6):
            if primed:
                derivative[i] += ((error[i] - prev_error[i]) / dt - derivative[i]) * smoothing
            out[i] += kd[i] * derivative[i]
            prev_error[i] = error[i]
        primed = True
    return primed


@helper
def energy_tank(energy: float, p_dissipated: float, p_force: float, dt: float, minimum: float,
                maximum: float) -> tuple[float, float]:
    """One tick of the discrete energy tank (seed A.6, :mod:`~tactile_skills.control.energy_tank`)::

        budget = T + dt P_in − T_min,  cost = dt P_out,  β = 1 if cost ≤ budget else max(budget, 0) / cost
        T ← min(T + dt P_in − β cost, T_max)

    with ``P_in = max(P_dissipated, 0)`` while ``T ≤ T_max`` (else 0). Returns ``(T, β)``.
    """
    refill = py_max(p_dissipated, 0.0) if energy <= maximum else 0.0
    budget = energy + dt * refill - minimum
    cost = dt * p_force
    scale = 1.0 if cost <= budget else py_max(budget, 0.0) / cost
    return py_min(energy + dt * refill - scale * cost, maximum), scale


@helper
def csf_follow(f: FloatArray, R: FloatArray, Lambda: FloatArray, v: FloatArray, v_d: float, probe: FloatArray,
               err: FloatArray, lag: float, dt: float, k: float, k_n: float, e_max: float) -> tuple[float, float]:
    """One part of the CSF law (seed A.3 eq. (7)–(9)) in the FS frame ``R = [t n b]``; ``f`` in ``O``::

        ė_t = v_d − tᵀ v (|e_t| ≤ e_max),   g = [k e_t + d_t (v_d − tᵀ v) + f_t;  f_n − d_n nᵀ v;  f_b − d_b bᵀ v]
        f = R g,   d_r = 2 √(rᵀ Λ r + k_r)

    with ``k_⊥ (nᵀ e, bᵀ e)`` added across the tangent when ``k_n > 0`` (``e`` the reference pose
    error). Returns the new lag ``e_t`` and the tangential speed ``tᵀ v``.
    """
    lam_t = lam_n = lam_b = 0.0
    for i in range(3):
        for m in range(3):
            lam_t += R[i, 0] * Lambda[i, m] * R[m, 0]
            lam_n += R[i, 1] * Lambda[i, m] * R[m, 1]
            lam_b += R[i, 2] * Lambda[i, m] * R[m, 2]
    v_t = R[0, 0] * v[0] + R[1, 0] * v[1] + R[2, 0] * v[2]
    v_n = R[0, 1] * v[0] + R[1, 1] * v[1] + R[2, 1] * v[2]
    v_b = R[0, 2] * v[0] + R[1, 2] * v[1] + R[2, 2] * v[2]
    lag = py_min(py_max(lag + (v_d - v_t) * dt, -e_max), e_max)
    g0 = k * lag + 2.0 * math.sqrt(lam_t + k) * (v_d - v_t) + probe[0]
    g1 = probe[1] - 2.0 * math.sqrt(lam_n + k_n) * v_n
    g2 = probe[2] - 2.0 * math.sqrt(lam_b + k_n) * v_b
    if k_n > 0.0:
        g1 += k_n * (R[0, 1] * err[0] + R[1, 1] * err[1] + R[2, 1] * err[2])
        g2 += k_n * (R[0, 2] * err[0] + R[1, 2] * err[1] + R[2, 2] * err[2])
    for i in range(3):
        f[i] = R[i, 0] * g0 + R[i, 1] * g1 + R[i, 2] * g2
    return lag, v_t


@helper
def csf_hold(f: FloatArray, v: FloatArray, v_d: FloatArray, Lambda: FloatArray, err: FloatArray, k: float) -> None:
    """A held CSF part: isotropic impedance about the reference, ``f_i = k e_i + 2 √(Λ_ii + k) (v_d,i − v_i)``."""
    for i in range(3):
        f[i] = k * err[i] + 2.0 * math.sqrt(Lambda[i, i] + k) * (v_d[i] - v[i])


def _offsets(record: type[PackedRecord]) -> dict[str, int]:
    return {name: record.span(name).start for name, _ in record.layout()}


class ImpedanceKernels(NamedTuple):
    """The compiled impedance law (:mod:`tactile_skills.control.impedance`), per tick:

    * ``wrench(x, Λ, r, k, o, w)``: :func:`impedance_wrench` into ``w`` for stiffness ``k``;
    * ``joint_torque(x, J, M⁻¹Jᵀ, Λ, c, r, w, nullspace, o)``: :func:`joint_torque` of ``w``;
    * ``torque(x, J, M⁻¹Jᵀ, Λ, c, r, nullspace, o)``: the whole law, ``w = K x̃ + D ẋ̃ + Λ ẍ_d +
      f_ff`` with the reference's stiffness, then its joint torque.

    ``x`` is ``RobotState.packed``, ``r`` ``Reference.packed``, ``o`` ``ImpedanceTerms.packed``
    (the results, ``tau`` among them), all contiguous; the matrices, ``c``, ``k`` and ``w`` may
    have any layout (the Franka backend's ``M⁻¹Jᵀ`` is Fortran-ordered).
    """

    wrench: Callable[..., None]
    joint_torque: Callable[..., None]
    torque: Callable[..., None]


@functools.cache
def impedance_kernels() -> ImpedanceKernels:
    """Compile (or load from the cache) the impedance kernels for the current buffer layouts."""
    s, r_, o_ = _offsets(RobotState), _offsets(Reference), _offsets(ImpedanceTerms)
    P, QUAT, TWIST, Q, DQ = s["p"], s["quat"], s["twist"], s["q"], s["dq"]
    P_D, QUAT_D, TWIST_D, ACCEL_D = r_["p_d"], r_["quat_d"], r_["twist_d"], r_["accel_d"]
    WRENCH_FF, STIFFNESS, XI = r_["wrench_ff"], r_["stiffness"], r_["damping_ratio"]
    Q_NULL, K_NULL = r_["q_null"], r_["nullspace_stiffness"]
    W, E, EV, D, DW = o_["wrench"], o_["pose_error"], o_["velocity_error"], o_["damping"], o_["damping_wrench"]
    TAU, TAU0, A, JBAR_TAU0 = o_["tau"], o_["tau0"], o_["a"], o_["jbar_tau0"]
    N = N_JOINTS

    @kernel("void(f8[::1], f8[:, :], f8[::1], f8[:], f8[::1], f8[:])")
    def wrench(x: FloatArray, Lam: FloatArray, r: FloatArray, k: FloatArray, o: FloatArray, w: FloatArray) -> None:
        impedance_wrench(w, o[E:E + 6], o[EV:EV + 6], o[D:D + 6], o[DW:DW + 6],
                         x[P:P + 3], x[QUAT:QUAT + 4], x[TWIST:TWIST + 6], Lam,
                         r[P_D:P_D + 3], r[QUAT_D:QUAT_D + 4], r[TWIST_D:TWIST_D + 6], r[ACCEL_D:ACCEL_D + 6],
                         k, r[XI:XI + 6])

    @kernel("void(f8[::1], f8[:, :], f8[:, :], f8[:, :], f8[:], f8[::1], f8[:], b1, f8[::1])")
    def torque_of(x: FloatArray, J: FloatArray, MinvJT: FloatArray, Lam: FloatArray, c: FloatArray,
                  r: FloatArray, w: FloatArray, nullspace: bool, o: FloatArray) -> None:
        joint_torque(o[TAU:TAU + N], o[TAU0:TAU0 + N], o[A:A + 6], o[JBAR_TAU0:JBAR_TAU0 + 6], w,
                     x[Q:Q + N], x[DQ:DQ + N], J, MinvJT, Lam, c, r[Q_NULL:Q_NULL + N], r[K_NULL], nullspace)

    @kernel("void(f8[::1], f8[:, :], f8[:, :], f8[:, :], f8[:], f8[::1], b1, f8[::1])")
    def torque(x: FloatArray, J: FloatArray, MinvJT: FloatArray, Lam: FloatArray, c: FloatArray,
               r: FloatArray, nullspace: bool, o: FloatArray) -> None:
        w = o[W:W + 6]
        impedance_wrench(w, o[E:E + 6], o[EV:EV + 6], o[D:D + 6], o[DW:DW + 6],
                         x[P:P + 3], x[QUAT:QUAT + 4], x[TWIST:TWIST + 6], Lam,
                         r[P_D:P_D + 3], r[QUAT_D:QUAT_D + 4], r[TWIST_D:TWIST_D + 6], r[ACCEL_D:ACCEL_D + 6],
                         r[STIFFNESS:STIFFNESS + 6], r[XI:XI + 6])
        for i in range(6):
            w[i] += r[WRENCH_FF + i]
        joint_torque(o[TAU:TAU + N], o[TAU0:TAU0 + N], o[A:A + 6], o[JBAR_TAU0:JBAR_TAU0 + 6], w,
                     x[Q:Q + N], x[DQ:DQ + N], J, MinvJT, Lam, c, r[Q_NULL:Q_NULL + N], r[K_NULL], nullspace)

    kernels = ImpedanceKernels(wrench, torque_of, torque)
    # One call of each on representative buffers, so nothing is left to do on the first tick.
    x, r, o = RobotState(), Reference(), ImpedanceTerms()
    w = np.zeros(6)
    kernels.wrench(x.packed, x.Lambda, r.packed, r.stiffness, o.packed, w)
    kernels.joint_torque(x.packed, x.J, x.M_inv_JT, x.Lambda, x.coriolis, r.packed, w, True, o.packed)
    kernels.torque(x.packed, x.J, x.M_inv_JT, x.Lambda, x.coriolis, r.packed, True, o.packed)
    return kernels


class ShapingKernels(NamedTuple):
    """The compiled ``ρ_imp`` dynamics (:class:`~tactile_skills.control.shaping.ImpedanceShaping`):
    ``metric(f_ext, x̃)``, ``energy(Λ, ẋ̃, k, x̃)``, ``would_rise(b, S)`` and ``step(b, S, |x̃|, dt)``
    (which updates ``ρ``, ``S`` and ``h`` in the buffer ``b`` and returns ``ρ``)."""

    metric: Callable[..., float]
    energy: Callable[..., float]
    would_rise: Callable[..., bool]
    step: Callable[..., float]


@functools.cache
def shaping_kernels() -> ShapingKernels:
    """Compile (or load) the kernels of :class:`~tactile_skills.control.shaping.ImpedanceShaping`."""
    b = _offsets(ShapingBuffer)
    METRIC, S_T, S_MAX, RHO_MIN, RATE = b["metric"], b["s_t"], b["s_max"], b["rho_min"], b["rate"]
    GUARD, GUARD_TOL, RHO, S, H = b["guard"], b["guard_tolerance"], b["rho"], b["S"], b["h"]

    @kernel("f8(f8[:], f8[:])")
    def metric(wrench_ext: FloatArray, pose_error: FloatArray) -> float:
        return abs(dot(wrench_ext, pose_error))

    @kernel("f8(f8[:, :], f8[:], f8[:], f8[:])")
    def energy(Lam: FloatArray, ev: FloatArray, k: FloatArray, e: FloatArray) -> float:
        return storage_energy(Lam, ev, k, e)

    @kernel("b1(f8[::1], f8)")
    def would_rise(sh: FloatArray, S_: float) -> bool:
        return shaping_would_rise(sh[RHO], shaping_h(S_, sh[METRIC] != 0.0, sh[S_T], sh[S_MAX]), sh[RHO_MIN])

    @kernel("f8(f8[::1], f8, f8, f8)")
    def step(sh: FloatArray, S_: float, error_norm: float, dt: float) -> float:
        sh[S] = S_
        sh[H] = shaping_h(S_, sh[METRIC] != 0.0, sh[S_T], sh[S_MAX])
        sh[RHO] = shaping_step(sh[RHO], sh[H], error_norm, dt, sh[RHO_MIN], sh[RATE], sh[GUARD] != 0.0, sh[GUARD_TOL])
        return sh[RHO]

    kernels = ShapingKernels(metric, energy, would_rise, step)
    v, buf = np.zeros(6), ShapingBuffer()
    kernels.metric(v, v)
    kernels.energy(np.eye(6), v, v, v)
    kernels.would_rise(buf.packed, 0.0)
    kernels.step(buf.packed, 0.0, 0.0, 0.001)
    return kernels


@functools.cache
def pid_kernel() -> Callable[..., None]:
    """Compile (or load) ``update(b, f_d, F_ext, dt, integrate)`` of :class:`~tactile_skills.control.force.ForcePID`:
    :func:`force_pid` on the gains and state of the buffer ``b`` (``output`` holds ``f_frc^ee``)."""
    b = _offsets(PIDBuffer)
    KP, KI, KD, LIMIT, CUTOFF, USE_D = b["kp"], b["ki"], b["kd"], b["limit"], b["cutoff_hz"], b["use_derivative"]
    INTEGRAL, ERROR, OUTPUT, PREV, DERIV, PRIMED = (b["integral"], b["error"], b["output"], b["prev_error"],
                                                    b["derivative"], b["primed"])

    @kernel("void(f8[::1], f8[:], f8[:], f8, b1)")
    def update(pid: FloatArray, f_d: FloatArray, wrench_ext: FloatArray, dt: float, integrate: bool) -> None:
        smoothing = 1.0 - math.exp(-2.0 * math.pi * pid[CUTOFF] * dt)
        primed = force_pid(pid[OUTPUT:OUTPUT + 6], pid[INTEGRAL:INTEGRAL + 6], pid[ERROR:ERROR + 6],
                           pid[PREV:PREV + 6], pid[DERIV:DERIV + 6], f_d, wrench_ext, pid[KP:KP + 6],
                           pid[KI:KI + 6], pid[KD:KD + 6], pid[LIMIT:LIMIT + 6], dt, integrate,
                           pid[USE_D] != 0.0, pid[PRIMED] != 0.0, smoothing)
        pid[PRIMED] = 1.0 if primed else 0.0

    v = np.zeros(6)
    update(PIDBuffer().packed, v, v, 0.001, True)
    return update


@functools.cache
def tank_kernel() -> Callable[..., float]:
    """Compile (or load) ``step(b, P_dissipated, P_force, dt) -> β`` of
    :class:`~tactile_skills.control.energy_tank.EnergyTank` (:func:`energy_tank` on the buffer ``b``)."""
    b = _offsets(TankBuffer)
    MINIMUM, MAXIMUM, ENERGY, SCALE = b["minimum"], b["maximum"], b["energy"], b["scale"]

    @kernel("f8(f8[::1], f8, f8, f8)")
    def step(tank: FloatArray, p_dissipated: float, p_force: float, dt: float) -> float:
        tank[ENERGY], tank[SCALE] = energy_tank(tank[ENERGY], p_dissipated, p_force, dt, tank[MINIMUM], tank[MAXIMUM])
        return tank[SCALE]

    step(TankBuffer().packed, 0.0, 0.0, 0.001)
    return step


@functools.cache
def ufic_kernel() -> Callable[..., None]:
    """Compile (or load) the whole tick of :class:`~tactile_skills.control.ufic.UnifiedForceImpedance`.

    ``torque(x, J, M⁻¹Jᵀ, Λ, R, c, r, eff, o, u, pid, sh, tank, nullspace)`` with ``R`` the TCP
    rotation, ``r`` the skill's reference, ``eff`` the effective reference it fills, ``o`` the
    impedance terms (``tau`` among them), ``u`` the controller's :class:`UFICBuffer` and the
    buffers of its PID, shaping and tank (unused ones are read as absent by ``u``'s flags).
    """
    s, r_, o_, u_ = _offsets(RobotState), _offsets(Reference), _offsets(ImpedanceTerms), _offsets(UFICBuffer)
    sh_, pid_, tk_ = _offsets(ShapingBuffer), _offsets(PIDBuffer), _offsets(TankBuffer)
    P, QUAT, TWIST, F_EXT, Q, DQ = s["p"], s["quat"], s["twist"], s["wrench_ext_O"], s["q"], s["dq"]
    P_D, QUAT_D, TWIST_D, ACCEL_D = r_["p_d"], r_["quat_d"], r_["twist_d"], r_["accel_d"]
    WRENCH_FF, WRENCH_D, QUAT_TASK, P_C = r_["wrench_ff"], r_["wrench_d"], r_["quat_task"], r_["p_contact"]
    STIFFNESS, XI, Q_NULL, K_NULL = r_["stiffness"], r_["damping_ratio"], r_["q_null"], r_["nullspace_stiffness"]
    E, EV, D, DW = o_["pose_error"], o_["velocity_error"], o_["damping"], o_["damping_wrench"]
    TAU, TAU0, A, JBAR_TAU0 = o_["tau"], o_["tau0"], o_["a"], o_["jbar_tau0"]
    DT, HAS_PID, HAS_SHAPING, HAS_TANK = u_["dt"], u_["has_pid"], u_["has_shaping"], u_["has_tank"]
    REANCHOR, REANCHOR_Q, THRESHOLD = u_["reanchor"], u_["reanchor_orientation"], u_["anchor_threshold"]
    FRAME_REF, FORM, X_MIN, DELTA_PC = u_["task_frame_reference"], u_["force_form"], u_["x_min"], u_["delta_pc"]
    S_MIN, DELTA_C, DELTA_FRC, DAMPING_FLOOR = u_["s_min"], u_["delta_c"], u_["delta_frc"], u_["damping_floor"]
    RHO_IMP, RHO_FRC, ERR_NORM, ANCHORED = u_["rho_imp"], u_["rho_frc"], u_["error_norm"], u_["anchored"]
    ANCHOR_P, ANCHOR_Q, K, W = u_["anchor_p"], u_["anchor_q"], u_["stiffness"], u_["wrench"]
    F_EXT_TASK, F_TASK, F_FRC, R9, SIG = u_["f_ext_task"], u_["f_task"], u_["f_frc"], u_["R"], u_["signals"]
    SH_METRIC, SH_S_T, SH_S_MAX, SH_RHO_MIN = sh_["metric"], sh_["s_t"], sh_["s_max"], sh_["rho_min"]
    SH_RATE, SH_GUARD, SH_TOL, SH_RHO, SH_S, SH_H = (sh_["rate"], sh_["guard"], sh_["guard_tolerance"], sh_["rho"],
                                                     sh_["S"], sh_["h"])
    KP, KI, KD, LIMIT, CUTOFF, USE_D = (pid_["kp"], pid_["ki"], pid_["kd"], pid_["limit"], pid_["cutoff_hz"],
                                        pid_["use_derivative"])
    INTEGRAL, ERROR, OUTPUT, PREV, DERIV, PRIMED = (pid_["integral"], pid_["error"], pid_["output"],
                                                    pid_["prev_error"], pid_["derivative"], pid_["primed"])
    T_MIN, T_MAX, T_ENERGY, T_SCALE = tk_["minimum"], tk_["maximum"], tk_["energy"], tk_["scale"]
    N = N_JOINTS

    @kernel("void(f8[::1], f8[:, :], f8[:, :], f8[:, :], f8[:, :], f8[:], f8[::1], f8[::1], f8[::1], f8[::1], "
            "f8[::1], f8[::1], f8[::1], b1)")
    def torque(x: FloatArray, J: FloatArray, MinvJT: FloatArray, Lam: FloatArray, R_tcp: FloatArray,
               c: FloatArray, r: FloatArray, eff: FloatArray, o: FloatArray, u: FloatArray, pid: FloatArray,
               sh: FloatArray, tank: FloatArray, nullspace: bool) -> None:
        p, quat, twist, f_ext = x[P:P + 3], x[QUAT:QUAT + 4], x[TWIST:TWIST + 6], x[F_EXT:F_EXT + 6]
        dt = u[DT]
        shaping = u[HAS_SHAPING] != 0.0
        # The effective reference x_d + δ: δ follows the robot while it is compliant (ρ_imp below the
        # threshold) or while the guard blocks a re-stiffening at x̃ ≠ 0 (last tick's S and |x̃|).
        eff[:] = r
        if u[REANCHOR] != 0.0:
            anchor = u[RHO_IMP] < u[THRESHOLD]
            if not anchor and shaping and sh[SH_GUARD] != 0.0:
                h = shaping_h(sh[SH_S], sh[SH_METRIC] != 0.0, sh[SH_S_T], sh[SH_S_MAX])
                anchor = shaping_would_rise(sh[SH_RHO], h, sh[SH_RHO_MIN]) and u[ERR_NORM] > sh[SH_TOL]
            if anchor:
                u[ANCHORED] = 1.0
                for i in range(3):
                    u[ANCHOR_P + i] = p[i] - r[P_D + i]
                if u[REANCHOR_Q] != 0.0:
                    u[ANCHOR_Q], u[ANCHOR_Q + 1], u[ANCHOR_Q + 2], u[ANCHOR_Q + 3] = quat_mul_conj(
                        quat, r[QUAT_D:QUAT_D + 4])
            if u[ANCHORED] != 0.0:
                for i in range(3):
                    eff[P_D + i] += u[ANCHOR_P + i]
                    eff[P_C + i] += u[ANCHOR_P + i]
                eff[QUAT_D], eff[QUAT_D + 1], eff[QUAT_D + 2], eff[QUAT_D + 3] = quat_mul(
                    u[ANCHOR_Q:ANCHOR_Q + 4], r[QUAT_D:QUAT_D + 4])
        # τ_imp's wrench at K_C = ρ_imp K_max with the floored D_C, then ρ_imp's dynamics on this tick's S.
        k, w, e = u[K:K + 6], u[W:W + 6], o[E:E + 6]
        ev, dw = o[EV:EV + 6], o[DW:DW + 6]
        for i in range(6):
            k[i] = eff[STIFFNESS + i] * u[RHO_IMP]
        ufic_impedance_wrench(w, e, ev, o[D:D + 6], dw, p, quat, twist, Lam,
                              eff[P_D:P_D + 3], eff[QUAT_D:QUAT_D + 4], eff[TWIST_D:TWIST_D + 6],
                              eff[ACCEL_D:ACCEL_D + 6], k, eff[STIFFNESS:STIFFNESS + 6], eff[XI:XI + 6],
                              u[RHO_IMP], u[DAMPING_FLOOR])
        if shaping:
            metric = sh[SH_METRIC] != 0.0
            S = abs(dot(f_ext, e)) if metric else storage_energy(Lam, ev, k, e)
            u[ERR_NORM] = math.sqrt(dot(e, e))
            sh[SH_S] = S
            sh[SH_H] = shaping_h(S, metric, sh[SH_S_T], sh[SH_S_MAX])
            sh[SH_RHO] = shaping_step(sh[SH_RHO], sh[SH_H], u[ERR_NORM], dt, sh[SH_RHO_MIN], sh[SH_RATE],
                                      sh[SH_GUARD] != 0.0, sh[SH_TOL])
            u[RHO_IMP] = sh[SH_RHO]
        for i in range(6):
            w[i] += eff[WRENCH_FF + i]
        # τ_frc = ρ_frc Jᵀ blockdiag(R, R) f_frc^ee, through the tank when there is one.
        rho_frc = rho_pc = rho_c = 0.0
        f_frc = u[F_FRC:F_FRC + 6]
        f_frc[:] = 0.0
        if u[HAS_PID] != 0.0:
            R = u[R9:R9 + 9].reshape((3, 3))
            if u[FRAME_REF] != 0.0:
                quat_to_matrix(R, eff[QUAT_TASK:QUAT_TASK + 4])
            else:
                R[:, :] = R_tcp
            f_ext_task, f_task, f_d = u[F_EXT_TASK:F_EXT_TASK + 6], u[F_TASK:F_TASK + 6], eff[WRENCH_D:WRENCH_D + 6]
            for b in range(0, 6, 3):
                for j in range(3):
                    f_ext_task[b + j] = f_ext[b] * R[0, j] + f_ext[b + 1] * R[1, j] + f_ext[b + 2] * R[2, j]
                    f_task[b + j] = f_d[b] * R[j, 0] + f_d[b + 1] * R[j, 1] + f_d[b + 2] * R[j, 2]
            form = u[FORM]
            if form == 0.0:  # none
                rho_frc = rho_pc = rho_c = 1.0
            elif form == 1.0:  # deviation
                norm = math.sqrt(dot(f_task[:3], f_task[:3]))
                along = dot(f_task[:3], e) / norm if norm > 0.0 else 0.0
                rho_frc, rho_pc, rho_c = deviation_shaping(along, u[DELTA_FRC]), 1.0, 1.0
            else:  # unified
                rho_pc = pre_contact_shaping(eff[P_C + 2] - p[2], u[X_MIN], u[DELTA_PC])
                # Departs from A.2 eq. (14): a = f_dᵀ (x − x_d) = −f_dᵀ x̃, not the printed
                # f_dᵀ x̃_c = f_dᵀ (x_c − x), so that force control fades in a free hole as the
                # seed's text reports (control/shaping.py module docstring).
                rho_c = contact_shaping(-dot(f_task[:3], e), u[S_MIN], u[DELTA_C])
                rho_frc = u[RHO_IMP] * rho_pc * rho_c
            smoothing = 1.0 - math.exp(-2.0 * math.pi * pid[CUTOFF] * dt)
            f_ee = pid[OUTPUT:OUTPUT + 6]
            primed = force_pid(f_ee, pid[INTEGRAL:INTEGRAL + 6], pid[ERROR:ERROR + 6], pid[PREV:PREV + 6],
                               pid[DERIV:DERIV + 6], f_d, f_ext_task, pid[KP:KP + 6], pid[KI:KI + 6],
                               pid[KD:KD + 6], pid[LIMIT:LIMIT + 6], dt, rho_frc > 1e-3, pid[USE_D] != 0.0,
                               pid[PRIMED] != 0.0, smoothing)
            pid[PRIMED] = 1.0 if primed else 0.0
            for b in range(0, 6, 3):
                for j in range(3):
                    f_frc[b + j] = f_ee[b] * R[j, 0] + f_ee[b + 1] * R[j, 1] + f_ee[b + 2] * R[j, 2]
            for i in range(6):
                f_frc[i] *= rho_frc
            if u[HAS_TANK] != 0.0:
                tank[T_ENERGY], tank[T_SCALE] = energy_tank(tank[T_ENERGY], dot(ev, dw), dot(twist, f_frc), dt,
                                                            tank[T_MIN], tank[T_MAX])
                for i in range(6):
                    f_frc[i] *= tank[T_SCALE]
            for i in range(6):
                w[i] += f_frc[i]
        u[RHO_FRC] = rho_frc
        sig = u[SIG:SIG + 12]
        sig[0], sig[1], sig[2], sig[3] = u[RHO_IMP], rho_frc, rho_pc, rho_c
        sig[4] = sh[SH_S] if shaping else 0.0
        sig[5] = tank[T_ENERGY] if u[HAS_TANK] != 0.0 else 0.0
        for i in range(3):
            sig[6 + i] = f_frc[i]
            sig[9 + i] = u[ANCHOR_P + i]
        joint_torque(o[TAU:TAU + N], o[TAU0:TAU0 + N], o[A:A + 6], o[JBAR_TAU0:JBAR_TAU0 + 6], w,
                     x[Q:Q + N], x[DQ:DQ + N], J, MinvJT, Lam, c, eff[Q_NULL:Q_NULL + N], eff[K_NULL], nullspace)

    x, r, eff = RobotState(), Reference(), Reference()
    u = UFICBuffer(has_pid=1.0, has_shaping=1.0, has_tank=1.0, reanchor=1.0)
    torque(x.packed, x.J, x.M_inv_JT, x.Lambda, x.R, x.coriolis, r.packed, eff.packed, ImpedanceTerms().packed,
           u.packed, PIDBuffer().packed, ShapingBuffer().packed, TankBuffer().packed, True)
    return torque


@functools.cache
def csf_kernel() -> Callable[..., None]:
    """Compile (or load) the law of :class:`~tactile_skills.control.csf.CSFController` per tick.

    ``torque(x, J, M⁻¹Jᵀ, Λ, c, r, R_p, R_o, o, cs, nullspace)``: with the FS frames ``R_p``,
    ``R_o`` of this tick, each part follows (:func:`csf_follow`) or holds (:func:`csf_hold`);
    the feed-forward wrench is added and :func:`joint_torque` maps the result (``tau`` in ``o``).
    ``cs`` is the controller's :class:`CSFBuffer` (``dt`` from its ``t_prev`` and the state's ``t``).
    """
    s, r_, o_, c_ = _offsets(RobotState), _offsets(Reference), _offsets(ImpedanceTerms), _offsets(CSFBuffer)
    T, P, QUAT, TWIST, Q, DQ = s["t"], s["p"], s["quat"], s["twist"], s["q"], s["dq"]
    P_D, QUAT_D, TWIST_D, WRENCH_FF, WRENCH_D = r_["p_d"], r_["quat_d"], r_["twist_d"], r_["wrench_ff"], r_["wrench_d"]
    Q_NULL, K_NULL = r_["q_null"], r_["nullspace_stiffness"]
    TAU, TAU0, A, JBAR_TAU0 = o_["tau"], o_["tau0"], o_["a"], o_["jbar_tau0"]
    FOLLOW_P, K_P, KN_P, EMAX_P = c_["follow_p"], c_["k_p"], c_["k_n_p"], c_["e_max_p"]
    FOLLOW_O, K_O, KN_O, EMAX_O = c_["follow_o"], c_["k_o"], c_["k_n_o"], c_["e_max_o"]
    T_PREV, LAG, SPEED, PROBE, W, ERR = c_["t_prev"], c_["lag"], c_["speed"], c_["probe"], c_["wrench"], c_["err"]
    N = N_JOINTS

    @kernel("void(f8[::1], f8[:, :], f8[:, :], f8[:, :], f8[:], f8[::1], f8[:, :], f8[:, :], f8[::1], f8[::1], b1)")
    def torque(x: FloatArray, J: FloatArray, MinvJT: FloatArray, Lam: FloatArray, c: FloatArray, r: FloatArray,
               R_p: FloatArray, R_o: FloatArray, o: FloatArray, cs: FloatArray, nullspace: bool) -> None:
        dt = x[T] - cs[T_PREV]
        cs[T_PREV] = x[T]
        v, w, err, probe = x[TWIST:TWIST + 6], cs[W:W + 6], cs[ERR:ERR + 3], cs[PROBE:PROBE + 6]
        v_d = r[TWIST_D:TWIST_D + 6]
        probe[:] = r[WRENCH_D:WRENCH_D + 6]
        # Translation: follow the constraint along t_p, or hold p_d.
        k, k_n = cs[K_P], cs[KN_P]
        if cs[FOLLOW_P] == 0.0 or k_n > 0.0:
            for i in range(3):
                err[i] = r[P_D + i] - x[P + i]
        if cs[FOLLOW_P] != 0.0:
            cs[LAG], cs[SPEED] = csf_follow(w[:3], R_p, Lam[:3, :3], v[:3], math.sqrt(dot(v_d[:3], v_d[:3])),
                                            probe[:3], err, cs[LAG], dt, k, k_n, cs[EMAX_P])
        else:
            csf_hold(w[:3], v[:3], v_d[:3], Lam[:3, :3], err, k)
        # Rotation: follow along t_o, or hold q_d.
        k, k_n = cs[K_O], cs[KN_O]
        if cs[FOLLOW_O] == 0.0 or k_n > 0.0:
            rotation_error(err, r[QUAT_D:QUAT_D + 4], x[QUAT:QUAT + 4])
        if cs[FOLLOW_O] != 0.0:
            cs[LAG + 1], cs[SPEED + 1] = csf_follow(w[3:], R_o, Lam[3:, 3:], v[3:], math.sqrt(dot(v_d[3:], v_d[3:])),
                                                    probe[3:], err, cs[LAG + 1], dt, k, k_n, cs[EMAX_O])
        else:
            csf_hold(w[3:], v[3:], v_d[3:], Lam[3:, 3:], err, k)
        for i in range(6):
            w[i] += r[WRENCH_FF + i]
        joint_torque(o[TAU:TAU + N], o[TAU0:TAU0 + N], o[A:A + 6], o[JBAR_TAU0:JBAR_TAU0 + 6], w,
                     x[Q:Q + N], x[DQ:DQ + N], J, MinvJT, Lam, c, r[Q_NULL:Q_NULL + N], r[K_NULL], nullspace)

    x, R = RobotState(), np.eye(3)
    torque(x.packed, x.J, x.M_inv_JT, x.Lambda, x.coriolis, Reference().packed, R, R, ImpedanceTerms().packed,
           CSFBuffer(k_p=1.0, k_o=1.0, e_max_p=1.0, e_max_o=1.0).packed, True)
    return torque
