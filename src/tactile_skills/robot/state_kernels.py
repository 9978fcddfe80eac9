"""The compiled per-tick state mapping of the robot backends (numba; rules in :mod:`tactile_skills.jit`).

Each backend turns what its robot reports into one :class:`~tactile_skills.robot.state.RobotState`
every tick. The arithmetic after the raw numbers have arrived — copies, the TCP quaternion, the
twist, ``M⁻¹Jᵀ``, ``Λ`` and the wrench estimate — is one kernel per backend over the state's packed
buffer and the backend's model-term buffer (:data:`~tactile_skills.robot.state.MODEL_TERMS`,
bound to the state by :meth:`~tactile_skills.robot.state.RobotState.bind_model_terms`). Both
kernels compute, in the conventions of :mod:`tactile_skills.geometry.frames` (units SI,
6-vectors ``[linear; angular]``)::

    q_TCP = mat2quat(R)                      (MuJoCo's mju_mat2Quat, (w, x, y, z))
    ẋ = J q̇                                  (6,)
    M⁻¹Jᵀ = (L Lᵀ)⁻¹ Jᵀ,  M = L Lᵀ           (7, 6); Cholesky of the joint-space inertia
    Λ = (J M⁻¹ Jᵀ)⁻¹                         (6, 6) kg, kg·m, kg·m²  (seed A.2 eq. (3))

and the MuJoCo kernel also the wrench estimate of Franka's ``O_F_ext_hat_K`` from the external
joint torque (:mod:`tactile_skills.sim.mujoco_robot`)::

    F_ext,O = J̄ᵀ τ_ext = Λ (M⁻¹Jᵀ)ᵀ τ_ext,   F_ext,K = blockdiag(Rᵀ, Rᵀ) F_ext,O      (N, N·m)

A matrix that is not positive definite (a singular pose, a NaN) makes a kernel return a flag
instead of an inverse; the backend then takes the pseudo-inverse in numpy, as
:mod:`tactile_skills.robot.dynamics` does, so such a state stays finite where it was before.
The numpy forms these kernels replace are the test oracles of ``tests/test_state_kernels.py``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.jit import helper, kernel
from tactile_skills.robot.state import N_JOINTS, RobotState, model_term_offsets

_MIN_VAL = 1e-15  # MuJoCo's mjMINVAL

#: Flags a kernel returns: which inverse it could not compute (the backend's numpy fallback).
MASS_NOT_PD = 1
LAMBDA_NOT_PD = 2
#: Length of the Franka kernel's work buffer: ``J M⁻¹Jᵀ``, its Cholesky factor, that of ``M``.
FRANKA_WORK_SIZE = 72 + N_JOINTS * N_JOINTS + N_JOINTS


@helper
def normalize4(q: FloatArray) -> None:
    """``q ← q / ‖q‖`` as MuJoCo's ``mju_normalize4``: ``(1, 0, 0, 0)`` below 1e-15, unchanged within 1e-15 of 1."""
    norm = math.sqrt((q[0] * q[0] + q[1] * q[1]) + (q[2] * q[2] + q[3] * q[3]))
    if norm < _MIN_VAL:
        q[0], q[1], q[2], q[3] = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1.0) > _MIN_VAL:
        inv = 1.0 / norm
        for i in range(4):
            q[i] *= inv


@helper
def mat2quat(q: FloatArray, m: FloatArray) -> None:
    """The unit quaternion ``q`` (w, x, y, z) of the row-major rotation ``m`` ``(9,)`` (MuJoCo's
    ``mju_mat2Quat``: the largest of ``|w|, |x|, |y|, |z|`` from the diagonal, the rest from the
    off-diagonal terms, then normalised)."""
    if m[0] + m[4] + m[8] > 0.0:
        q[0] = 0.5 * math.sqrt(1.0 + m[0] + m[4] + m[8])
        q[1] = 0.25 * (m[7] - m[5]) / q[0]
        q[2] = 0.25 * (m[2] - m[6]) / q[0]
        q[3] = 0.25 * (m[3] - m[1]) / q[0]
    elif m[0] > m[4] and m[0] > m[8]:
        q[1] = 0.5 * math.sqrt(1.0 + m[0] - m[4] - m[8])
        q[0] = 0.25 * (m[7] - m[5]) / q[1]
        q[2] = 0.25 * (m[1] + m[3]) / q[1]
        q[3] = 0.25 * (m[2] + m[6]) / q[1]
    elif m[4] > m[8]:
        q[2] = 0.5 * math.sqrt(1.0 - m[0] + m[4] - m[8])
        q[0] = 0.25 * (m[2] - m[6]) / q[2]
        q[1] = 0.25 * (m[1] + m[3]) / q[2]
        q[3] = 0.25 * (m[5] + m[7]) / q[2]
    else:
        q[3] = 0.5 * math.sqrt(1.0 - m[0] - m[4] + m[8])
        q[0] = 0.25 * (m[3] - m[1]) / q[3]
        q[1] = 0.25 * (m[2] + m[6]) / q[3]
        q[2] = 0.25 * (m[5] + m[7]) / q[3]
    normalize4(q)


@helper
def cholesky(L: FloatArray, inv_diag: FloatArray, A: FloatArray, n: int) -> bool:
    """``A = L Lᵀ`` for the leading ``n × n`` block of ``A`` (its lower triangle is read) into ``L``,
    and ``inv_diag[i] = 1 / L_ii``.

    Returns False as soon as a pivot is not positive (or NaN): ``A`` is not positive definite,
    as LAPACK ``dpotrf`` reports with ``info > 0``.
    """
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        inv = 1.0 / d
        inv_diag[j] = inv
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t * inv
    return True


@helper
def cholesky_solve(X: FloatArray, L: FloatArray, inv_diag: FloatArray, n: int) -> None:
    """``X ← (L Lᵀ)⁻¹ X`` for ``X`` ``(n, 6)``: forward, then back substitution, the six columns at once."""
    for i in range(n):
        for k in range(i):
            lik = L[i, k]
            for c in range(6):
                X[i, c] -= lik * X[k, c]
        d = inv_diag[i]
        for c in range(6):
            X[i, c] *= d
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            lki = L[k, i]
            for c in range(6):
                X[i, c] -= lki * X[k, c]
        d = inv_diag[i]
        for c in range(6):
            X[i, c] *= d


@helper
def task_inertia(Lambda: FloatArray, A: FloatArray, L6: FloatArray, inv_diag: FloatArray, J: FloatArray,
                 MinvJT: FloatArray) -> bool:
    """``Λ = (J M⁻¹Jᵀ)⁻¹`` (``A`` ← ``J M⁻¹Jᵀ``, ``L6`` its Cholesky factor); False when ``A`` is not
    positive definite (``Λ`` is then left as it was)."""
    n = J.shape[1]
    for i in range(6):
        for k in range(6):
            A[i, k] = 0.0
        for j in range(n):
            jij = J[i, j]
            for k in range(6):
                A[i, k] += jij * MinvJT[j, k]
    if not cholesky(L6, inv_diag, A, 6):
        return False
    for i in range(6):
        for k in range(6):
            Lambda[i, k] = 1.0 if i == k else 0.0
    cholesky_solve(Lambda, L6, inv_diag, 6)
    return True


@helper
def jacobian_times(out: FloatArray, J: FloatArray, v: FloatArray) -> None:
    """``out = J v`` for ``J`` ``(6, n)``."""
    for i in range(6):
        acc = 0.0
        for j in range(v.shape[0]):
            acc += J[i, j] * v[j]
        out[i] = acc


@helper
def external_wrench(w_O: FloatArray, w_K: FloatArray, Lambda: FloatArray, MinvJT: FloatArray, R: FloatArray,
                    tau_ext: FloatArray) -> None:
    """``F_O = Λ (M⁻¹Jᵀ)ᵀ τ_ext`` and ``F_K = blockdiag(Rᵀ, Rᵀ) F_O``."""
    n = tau_ext.shape[0]
    a0 = a1 = a2 = a3 = a4 = a5 = 0.0
    for j in range(n):
        t = tau_ext[j]
        a0 += MinvJT[j, 0] * t
        a1 += MinvJT[j, 1] * t
        a2 += MinvJT[j, 2] * t
        a3 += MinvJT[j, 3] * t
        a4 += MinvJT[j, 4] * t
        a5 += MinvJT[j, 5] * t
    for i in range(6):
        w_O[i] = Lambda[i, 0] * a0 + Lambda[i, 1] * a1 + Lambda[i, 2] * a2 + Lambda[i, 3] * a3 \
            + Lambda[i, 4] * a4 + Lambda[i, 5] * a5
    for b in range(0, 6, 3):
        for j in range(3):
            w_K[b + j] = w_O[b] * R[0, j] + w_O[b + 1] * R[1, j] + w_O[b + 2] * R[2, j]


def _offsets() -> dict[str, int]:
    return {name: RobotState.span(name).start for name, _ in RobotState.layout()}


def mujoco_work_size(nv: int, nt: int) -> int:
    """Length of the work buffer of :func:`mujoco_read_kernel` for ``nv`` dofs, ``nt`` in the robot's tree."""
    return 6 * nv + nv * nv + nt * nt + 6 * nt + 36 + 36 + max(nt, 6)


@functools.cache
def mujoco_read_kernel() -> Callable[..., int]:
    """Compile (or load) ``read(x, terms, work, qpos, qvel, xpos, xmat, bias, gravcomp, tau_ext, ft,
    tcp_offset, t, nt, finger0, finger1, has_ft) -> flags`` of the MuJoCo backend.

    Inputs, MuJoCo's after ``mj_step1`` (views bound once): ``qpos``, ``qvel``, ``qfrc_bias``,
    ``qfrc_gravcomp`` (whole), the TCP site's ``xpos`` ``(3,)`` and ``xmat`` ``(9,)``; ``work``
    starts with ``mj_jacSite``'s ``[jacp; jacr]`` ``(6, nv)`` and ``mj_fullM``'s ``M`` ``(nv, nv)``
    (see :func:`mujoco_work_size`), ``nt`` the dofs of the robot's kinematic tree (the first ones;
    ``M`` is block diagonal over trees and the TCP Jacobian is zero outside the robot's, so
    ``M⁻¹Jᵀ`` of that block is the whole plant's). ``tau_ext`` ``(7,)`` and ``ft`` ``(6,)`` are the
    sensor models' outputs, ``tcp_offset`` the flange→TCP vector in the flange frame (m).

    Fills ``x`` (``RobotState.packed``: ``t``, ``q``, ``q̇``, ``τ_ext``, ``p``, quaternion, twist,
    both external wrenches, the gripper opening ``qpos[finger0] + qpos[finger1]`` and, with
    ``has_ft``, the F/T wrench at the TCP ``[f; m − c × f]``) and ``terms``
    (:data:`~tactile_skills.robot.state.MODEL_TERMS`, with ``c = qfrc_bias − qfrc_gravcomp``).
    Returns 0, or :data:`LAMBDA_NOT_PD` / :data:`MASS_NOT_PD` with the wrenches (and for the
    latter ``M⁻¹Jᵀ`` and ``Λ``) left for the backend's fallback.
    """
    s, m = _offsets(), model_term_offsets()
    T, Q, DQ, TAU, P, QUAT, TWIST = s["t"], s["q"], s["dq"], s["tau_ext"], s["p"], s["quat"], s["twist"]
    W_O, W_K, GRIP, W_FT = s["wrench_ext_O"], s["wrench_ext_tcp"], s["gripper_width"], s["wrench_ft_tcp"]
    R_, J_, M_, MJ_, L_, C_ = m["R"], m["J"], m["M"], m["M_inv_JT"], m["Lambda"], m["coriolis"]
    N = N_JOINTS

    @kernel("i8(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], "
            "f8[::1], f8[::1], f8, i8, i8, i8, b1)")
    def read(x: FloatArray, terms: FloatArray, work: FloatArray, qpos: FloatArray, qvel: FloatArray,
             xpos: FloatArray, xmat: FloatArray, bias: FloatArray, gravcomp: FloatArray, tau_ext: FloatArray,
             ft: FloatArray, tcp_offset: FloatArray, t: float, nt: int, finger0: int, finger1: int,
             has_ft: bool) -> int:
        nv = qvel.shape[0]
        o = 0
        J_full = work[o:o + 6 * nv].reshape((6, nv))
        o += 6 * nv
        M_full = work[o:o + nv * nv].reshape((nv, nv))
        o += nv * nv
        L = work[o:o + nt * nt].reshape((nt, nt))
        o += nt * nt
        X = work[o:o + nt * 6].reshape((nt, 6))
        o += nt * 6
        A = work[o:o + 36].reshape((6, 6))
        L6 = work[o + 36:o + 72].reshape((6, 6))
        inv_diag = work[o + 72:o + 72 + nt]
        R = terms[R_:R_ + 9].reshape((3, 3))
        J = terms[J_:J_ + 6 * N].reshape((6, N))
        M = terms[M_:M_ + N * N].reshape((N, N))
        MinvJT = terms[MJ_:MJ_ + 6 * N].reshape((N, 6))
        Lam = terms[L_:L_ + 36].reshape((6, 6))
        x[T] = t
        for j in range(N):
            x[Q + j] = qpos[j]
            x[DQ + j] = qvel[j]
            x[TAU + j] = tau_ext[j]
            terms[C_ + j] = bias[j] - gravcomp[j]
        for i in range(3):
            x[P + i] = xpos[i]
        for i in range(9):
            terms[R_ + i] = xmat[i]
        mat2quat(x[QUAT:QUAT + 4], xmat)
        for i in range(6):
            for j in range(N):
                J[i, j] = J_full[i, j]
        for i in range(N):
            for j in range(N):
                M[i, j] = M_full[i, j]
        x[GRIP] = qpos[finger0] + qpos[finger1]
        if has_ft:
            f, c = ft[:3], tcp_offset
            x[W_FT], x[W_FT + 1], x[W_FT + 2] = f[0], f[1], f[2]
            x[W_FT + 3] = ft[3] - (c[1] * f[2] - c[2] * f[1])
            x[W_FT + 4] = ft[4] - (c[2] * f[0] - c[0] * f[2])
            x[W_FT + 5] = ft[5] - (c[0] * f[1] - c[1] * f[0])
        jacobian_times(x[TWIST:TWIST + 6], J, x[DQ:DQ + N])
        # M⁻¹Jᵀ of the robot's tree block: X = (L Lᵀ)⁻¹ J_fullᵀ, its first 7 rows.
        if not cholesky(L, inv_diag, M_full, nt):
            return MASS_NOT_PD
        for i in range(nt):
            for k in range(6):
                X[i, k] = J_full[k, i]
        cholesky_solve(X, L, inv_diag, nt)
        for i in range(N):
            for k in range(6):
                MinvJT[i, k] = X[i, k]
        if not task_inertia(Lam, A, L6, inv_diag, J, MinvJT):
            return LAMBDA_NOT_PD
        external_wrench(x[W_O:W_O + 6], x[W_K:W_K + 6], Lam, MinvJT, R, x[TAU:TAU + N])
        return 0

    nv, nt = N + 2, N + 2
    work = np.zeros(mujoco_work_size(nv, nt))
    work[6 * nv:6 * nv + nv * nv] = np.eye(nv).reshape(-1)
    read(RobotState().packed, np.zeros(m["end"]), work, np.zeros(nv), np.zeros(nv), np.zeros(3),
         np.eye(3).reshape(-1), np.zeros(nv), np.zeros(nv), np.zeros(N), np.zeros(6), np.zeros(3), 0.0, nt, N,
         N + 1, True)
    return read


@functools.cache
def franka_fill_kernel() -> Callable[..., int]:
    """Compile (or load) ``fill(x, terms, raw, work) -> flags`` of the Franka backend.

    ``raw`` holds libfranka's column-major ``O_T_EE`` (16), zero Jacobian (6 × 7), mass matrix
    (7 × 7) and Coriolis (7) as packed from the robot state; ``x`` (``RobotState.packed``) already
    holds ``q``, ``q̇`` and libfranka's ``tau_ext_hat_filtered``, ``O_F_ext_hat_K``,
    ``K_F_ext_hat_K`` (the robot's sign: positive for what the robot applies). The kernel negates
    those three (this project's sign: what the environment exerts), takes ``R``, ``p``, ``J``,
    ``M`` and ``c`` into C order, and computes the quaternion, ``ẋ = J q̇``, ``M⁻¹Jᵀ`` and ``Λ``
    (module docstring). ``work`` ``(3 · 36 + 49,)`` is scratch. Returns 0, :data:`MASS_NOT_PD`
    (``M⁻¹Jᵀ`` and ``Λ`` left to the fallback) or :data:`LAMBDA_NOT_PD` (``Λ`` left).
    """
    s, m = _offsets(), model_term_offsets()
    DQ, TAU, P, QUAT, TWIST, W_O = s["dq"], s["tau_ext"], s["p"], s["quat"], s["twist"], s["wrench_ext_O"]
    assert s["wrench_ext_tcp"] == W_O + 6, "the two wrenches must follow each other in RobotState"
    R_, J_, M_, MJ_, L_, C_ = m["R"], m["J"], m["M"], m["M_inv_JT"], m["Lambda"], m["coriolis"]
    N = N_JOINTS
    RAW_T, RAW_J, RAW_M, RAW_C = 0, 16, 16 + 6 * N, 16 + 6 * N + N * N

    @kernel("i8(f8[::1], f8[::1], f8[::1], f8[::1])")
    def fill(x: FloatArray, terms: FloatArray, raw: FloatArray, work: FloatArray) -> int:
        for i in range(N):
            x[TAU + i] = -x[TAU + i]
        for i in range(12):
            x[W_O + i] = -x[W_O + i]
        R = terms[R_:R_ + 9].reshape((3, 3))
        J = terms[J_:J_ + 6 * N].reshape((6, N))
        M = terms[M_:M_ + N * N].reshape((N, N))
        MinvJT = terms[MJ_:MJ_ + 6 * N].reshape((N, 6))
        Lam = terms[L_:L_ + 36].reshape((6, 6))
        A = work[0:36].reshape((6, 6))
        L6 = work[36:72].reshape((6, 6))
        L = work[72:72 + N * N].reshape((N, N))
        inv_diag = work[72 + N * N:72 + N * N + N]
        for i in range(3):
            for j in range(3):
                R[i, j] = raw[RAW_T + 4 * j + i]
            x[P + i] = raw[RAW_T + 12 + i]
        mat2quat(x[QUAT:QUAT + 4], terms[R_:R_ + 9])
        for i in range(6):
            for j in range(N):
                J[i, j] = raw[RAW_J + 6 * j + i]
        for i in range(N):
            for j in range(N):
                M[i, j] = raw[RAW_M + N * j + i]
            terms[C_ + i] = raw[RAW_C + i]
        jacobian_times(x[TWIST:TWIST + 6], J, x[DQ:DQ + N])
        # libfranka's M is symmetric; its upper triangle is read, as LAPACK dposv did before.
        if not cholesky(L, inv_diag, M.T, N):
            return MASS_NOT_PD
        for i in range(N):
            for k in range(6):
                MinvJT[i, k] = J[k, i]
        cholesky_solve(MinvJT, L, inv_diag, N)
        if not task_inertia(Lam, A, L6, inv_diag, J, MinvJT):
            return LAMBDA_NOT_PD
        return 0

    terms, raw = np.zeros(m["end"]), np.zeros(RAW_C + N)
    raw[RAW_M:RAW_C] = np.eye(N).reshape(-1)
    fill(RobotState().packed, terms, raw, np.zeros(FRANKA_WORK_SIZE))
    return fill
