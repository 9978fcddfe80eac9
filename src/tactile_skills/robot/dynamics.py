"""Task-space dynamics terms every robot backend derives the same way from ``J`` and ``M``.

Both solves go through LAPACK ``dposv`` (Cholesky factorisation and solve in one call) writing
into the caller's buffers, so a tick allocates nothing here; at a singular pose, where the
matrix is not positive definite, they fall back to the pseudo-inverse and stay finite.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from tactile_skills.geometry.rotations import FloatArray

_I6 = np.eye(6)


def mass_inverse_jacobian_into(out: FloatArray, M: FloatArray, J: FloatArray) -> FloatArray:
    """Write ``M⁻¹ Jᵀ`` into ``out`` and return it.

    Args:
        out: the ``(7, 6)`` result, Fortran-ordered (LAPACK solves into it in place;
            ``np.zeros((7, 6), order="F")``).
        M: the joint-space inertia ``(7, 7)`` (kg·m²), symmetric positive definite.
        J: the TCP Jacobian ``(6, 7)``.
    """
    out[:] = J.T
    _, _, info = lapack.dposv(M, out, overwrite_b=1)
    if info != 0:
        out[:] = np.linalg.pinv(M) @ J.T
    return out


def task_space_inertia_into(out: FloatArray, J: FloatArray, M_inv_JT: FloatArray, scratch: FloatArray) -> FloatArray:
    """Write the task-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` into ``out`` and return it.

    Args:
        out: the ``(6, 6)`` result buffer, C-ordered (kg, kg·m, kg·m²); ``Λ`` is symmetric, so
            LAPACK solves into its transpose in place.
        J: the TCP Jacobian in ``O``, ``(6, 7)``, rows ``[v; ω]``.
        M_inv_JT: ``M⁻¹ Jᵀ``, ``(7, 6)``.
        scratch: a ``(6, 6)`` C-ordered work buffer, overwritten.
    """
    np.dot(J, M_inv_JT, out=scratch)
    out[:] = _I6
    _, _, info = lapack.dposv(scratch.T, out.T, overwrite_a=1, overwrite_b=1)
    if info != 0:
        out[:] = np.linalg.pinv(J @ M_inv_JT, rcond=1e-8)
    return out
