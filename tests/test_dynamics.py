"""The task-space terms shared by the backends: ``M⁻¹Jᵀ`` and ``Λ = (J M⁻¹ Jᵀ)⁻¹``."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tactile_skills.robot.dynamics import mass_inverse_jacobian_into, task_space_inertia_into


def random_inertia_and_jacobian(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(7, 7))
    return A @ A.T + 0.1 * np.eye(7), rng.normal(size=(6, 7))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_solves_match_the_explicit_inverses_in_the_callers_buffers(seed: int) -> None:
    M, J = random_inertia_and_jacobian(seed)
    M_before, J_before = M.copy(), J.copy()
    MiJt, Lam, scratch = np.zeros((7, 6), order="F"), np.zeros((6, 6)), np.zeros((6, 6))
    assert mass_inverse_jacobian_into(MiJt, M, J) is MiJt
    assert task_space_inertia_into(Lam, J, MiJt, scratch) is Lam
    np.testing.assert_allclose(MiJt, np.linalg.solve(M, J.T), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(Lam, np.linalg.inv(J @ np.linalg.solve(M, J.T)), rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(M, M_before)  # inputs untouched
    np.testing.assert_array_equal(J, J_before)


def test_a_singular_pose_falls_back_to_the_pseudo_inverse() -> None:
    M, J = random_inertia_and_jacobian(1)
    J[5] = J[4]  # two task directions the joints cannot tell apart
    MiJt, Lam = np.zeros((7, 6), order="F"), np.zeros((6, 6))
    mass_inverse_jacobian_into(MiJt, M, J)
    task_space_inertia_into(Lam, J, MiJt, np.zeros((6, 6)))
    assert np.all(np.isfinite(Lam))
    np.testing.assert_allclose(Lam, np.linalg.pinv(J @ np.linalg.solve(M, J.T), rcond=1e-8), rtol=1e-6, atol=1e-6)
