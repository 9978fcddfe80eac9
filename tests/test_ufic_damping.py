"""UFIC's damping floor and the seed's storage function (seed A.1 eq. (10)–(14), A.2 eq. (16)–(19)).

The damping ``d_i = 2 ξ_i max(√ρ_imp, c_D) √(K_max,i Λ_ii)`` (:mod:`tactile_skills.control.ufic`)
stays positive definite as the stiffness ``K_C = ρ_imp K_max`` is shed, as the seed's fixed ``D_C``
does. Checked here:

* on the simulated Panda: a loose robot (``ρ_imp = 0``, no stiffness) that was pushed comes to
  rest, its kinetic energy ``½ q̇ᵀ M q̇`` falling on every tick; with ``c_D = 0`` (the damping
  vanishing with the stiffness) it keeps most of it;
* the storage function of A.1 eq. (11) / A.2 eq. (16), ``S = ½ ẋ̃ᵀ M_C ẋ̃ + ½ x̃ᵀ K_C x̃``, plus the
  energy ``T`` of the tank (A.6) when the force term runs through one, never grows without input
  (``f_ext = 0``, ``ẋ_d = ẍ_d = 0``, no feed-forward): pointwise on random states, from the
  commanded wrench and the closed loop ``M_C ẍ = f`` of A.1 eq. (13) / A.2 eq. (15) with a constant
  ``M_C`` (A.2 eq. (17)), and, without the force term, along random trajectories of that loop
  sampled at 1 kHz.

Growth is allowed only where the seed allows it: ``½ x̃ᵀ K̇_C x̃ = ½ ρ̇_imp x̃ᵀ K_max x̃`` while the
guard of A.2 eq. (17)–(19) lets ``ρ_imp`` rise, i.e. while ``|x̃|`` is within its tolerance.
The rotational stiffness is isotropic, as in A.2 Table I: then ``½ k |e|²`` with
``e = 2 log(q_d q̄)`` is the potential of the torque ``k e`` (for an anisotropic diagonal it is
not, and ``S`` is not a storage function of the rotation).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_robot
from tactile_skills.control.energy_tank import EnergyTankConfig
from tactile_skills.control.force import ForcePIDConfig
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import ForceShapingConfig, ImpedanceShapingConfig
from tactile_skills.control.ufic import UFICConfig, UnifiedForceImpedance
from tactile_skills.robot.state import N_JOINTS, RobotState

DT = 0.001


# --------------------------------------------------------------------------------------------
# (a) free motion of the simulated arm at ρ_imp = 0


def _pushed_then_released(damping_floor: float) -> np.ndarray:
    """Kinetic energy ``½ q̇ᵀ M q̇`` (J) per tick after a 0.15 s push on a loose (``ρ_imp = 0``) arm.

    The ``ideal`` sensing profile: with a model error (``franka``) the backend's gravity
    compensation leaves a residual force that nothing stiff holds at ``K_C = 0``, and the arm
    drifts at the steady speed that force and ``D_C`` set instead of coming to rest.
    """
    robot = make_robot(fixtures=[], sensors={"profile": "ideal", "tau_ext_noise_std": 0.0})
    controller = UnifiedForceImpedance(UFICConfig(force=None, damping_floor=damping_floor))
    state = robot.read()
    ref = Reference.hold(state)  # x_d fixed, ẋ_d = ẍ_d = 0; the seed's K_max and ξ
    controller.rho_imp = 0.0  # no shaping: it stays 0, K_C = 0
    hand = robot.model.body("hand").id
    energy = []
    for k in range(1500):
        robot.data.xfrc_applied[hand, :3] = (0.0, 20.0, 10.0) if k < 150 else 0.0
        robot.write(controller.torque(state, ref))
        state = robot.read()
        energy.append(0.5 * state.dq @ state.M @ state.dq)
    assert controller.rho_imp == 0.0 and np.all(controller.buffer.stiffness == 0.0)
    return np.array(energy[150:])  # from the release on


def test_a_loose_arm_comes_to_rest_after_a_push() -> None:
    ke = _pushed_then_released(damping_floor=1.0)
    assert ke[0] > 0.05  # the push set it moving
    # Falls on every tick, within the noise of the simulation (nothing else acts on it).
    np.testing.assert_array_less(np.diff(ke), 1e-3 * ke[:-1] + 1e-12)
    assert ke[300] < 1e-3 * ke[0]  # 0.3 s after the release
    assert ke[-1] < 1e-6 * ke[0]  # and toward zero


def test_without_the_floor_the_loose_arm_keeps_moving() -> None:
    """``c_D = 0``: the damping vanishes with the stiffness; only the joints' own damping and the
    nullspace task act, and 1 s after the release most of the energy is still there."""
    ke = _pushed_then_released(damping_floor=0.0)
    assert ke[1000] > 0.3 * ke[0]


# --------------------------------------------------------------------------------------------
# (b) the storage function


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _random_config(rng: np.random.Generator, tank: bool | None = None) -> UFICConfig:
    """Shaping (either metric, with the guard) or none; the force term only through a tank
    (``tank``: always, never, or at random)."""
    shaping = None
    if rng.uniform() < 0.7:
        shaping = ImpedanceShapingConfig(form=str(rng.choice(["metric", "energy"])),
                                         s_max=float(rng.choice([0.05, 2.0])), rate=float(rng.choice([1.0, 50.0])),
                                         rho0=float(rng.choice([0.0, rng.uniform(), 1.0])), guard=True,
                                         guard_tolerance=float(rng.choice([1e-3, 1e-2])))
    tank = bool(rng.uniform() < 0.5) if tank is None else tank
    return UFICConfig(
        force=ForcePIDConfig(kp=tuple(rng.uniform(0, 2, 6)), ki=tuple(rng.uniform(0, 1, 6))) if tank else None,
        impedance_shaping=shaping,
        force_shaping=ForceShapingConfig(form=str(rng.choice(["none", "deviation", "unified"]))),
        tank=EnergyTankConfig(initial=float(rng.uniform(0.2, 2.0)), minimum=0.1, maximum=2.0) if tank else None,
        damping_floor=float(rng.choice([1.0, rng.uniform(0.05, 1.0)])))


def _task_space_plant(rng: np.random.Generator) -> RobotState:
    """A state whose joints are the task coordinates: ``J = [I₆ 0]``, ``M = blockdiag(Λ, 1)``."""
    state = RobotState()
    A = rng.normal(scale=0.5, size=(6, 6))
    Lam = A @ A.T + np.diag(rng.uniform(0.5, 3.0, 6))
    M = np.eye(N_JOINTS)
    M[:6, :6] = Lam
    J = np.zeros((6, N_JOINTS))
    J[:, :6] = np.eye(6)
    state.M, state.J, state.Lambda = M, J, Lam
    state.M_inv_JT = np.asfortranarray(np.linalg.solve(M, J.T))
    state.coriolis = np.zeros(N_JOINTS)
    state.wrench_ext_O = np.zeros(6)  # no input
    state.p = rng.uniform(-0.5, 0.5, 3)
    state.quat = _unit(rng.normal(size=4))
    return state


def _reference(rng: np.random.Generator, state: RobotState, near: bool) -> Reference:
    """A fixed set-point (``ẋ_d = ẍ_d = 0``, no feed-forward) with isotropic rotational stiffness."""
    ref = Reference.hold(state)
    spread = (1e-4, 1e-3) if near else (0.05, 0.4)  # |x̃| within the guard's tolerance, or beyond
    ref.p_d = state.p + rng.normal(scale=spread[0] if near else spread[0] / 2, size=3)
    axis_angle = rng.normal(scale=spread[1] / 2, size=3)
    dq = np.zeros(4)
    mujoco.mju_axisAngle2Quat(dq, _unit(axis_angle), float(np.linalg.norm(axis_angle)))
    quat_d = np.zeros(4)
    mujoco.mju_mulQuat(quat_d, dq, state.quat)
    ref.quat_d = quat_d
    ref.stiffness = np.r_[rng.uniform(50.0, 3000.0, 3), np.full(3, rng.uniform(5.0, 300.0))]
    ref.damping_ratio = rng.uniform(0.3, 1.5, 6)
    ref.wrench_d = rng.normal(scale=5.0, size=6)
    ref.p_contact = state.p + rng.normal(scale=0.003, size=3)
    ref.nullspace_stiffness = 0.0
    return ref


def _elastic(state_p: np.ndarray, state_quat: np.ndarray, ref: Reference, k: np.ndarray) -> float:
    """``½ x̃ᵀ K x̃`` with ``x̃ = [p_d − p; 2 log(q_d q̄)]`` (J)."""
    e = np.zeros(6)
    e[:3] = ref.p_d - state_p
    r, qc = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(qc, state_quat)
    mujoco.mju_mulQuat(r, ref.quat_d, qc)
    mujoco.mju_quat2Vel(e[3:], r, 1.0)
    return 0.5 * float(e @ (k * e))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), near=st.booleans())
def test_storage_rate_is_the_damping_loss_plus_the_seeds_stiffening_term(seed: int, near: bool) -> None:
    """Pointwise, for random states and ticks: with ``M_C ẍ = f`` (``f`` the commanded wrench)
    ``Ṡ + Ṫ = ẋᵀ f − ẋᵀ K_C x̃ + ½ ρ̇_imp x̃ᵀ K_max x̃ + Ṫ`` is at most the seed's stiffening term,
    which the guard allows only at ``|x̃|`` within tolerance; without the tank it is the damping
    loss ``−ẋᵀ D_C ẋ`` with ``D_C`` at least ``c_D`` times the full stiffness' damping."""
    rng = np.random.default_rng(seed)
    cfg = _random_config(rng)
    law = UnifiedForceImpedance(cfg, dt=DT)
    state = _task_space_plant(rng)
    ref = _reference(rng, state, near)
    law.reset(state)
    for _ in range(5):
        state.twist = rng.normal(scale=0.2, size=6) * (rng.uniform(size=6) > 0.1)
        law.rho_imp = float(rng.choice([0.0, rng.uniform(), 1.0]))
        if law.shaping is not None:
            law.shaping.rho = law.rho_imp
        rho, tank = law.rho_imp, law.tank.energy if law.tank is not None else 0.0
        law.torque(state, ref)
        f, e, k = law.buffer.wrench, law.impedance.pose_error, law.buffer.stiffness
        np.testing.assert_allclose(k, rho * ref.stiffness)  # K_C = ρ_imp K_max of this tick
        rho_dot = (law.rho_imp - rho) / DT
        if law.shaping is not None and np.linalg.norm(e) > law.shaping.config.guard_tolerance:
            assert rho_dot <= 0.0  # A.2 eq. (17)-(19): K_C may only fall while x̃ ≠ 0
        stiffening = 0.5 * rho_dot * float(e @ (ref.stiffness * e))
        tank_dot = ((law.tank.energy if law.tank is not None else 0.0) - tank) / DT
        v = state.twist
        storage_dot = float(v @ f) - float(v @ (k * e)) + stiffening
        scale = 1.0 + float(np.abs(v) @ np.abs(f)) + abs(stiffening) + abs(tank_dot)
        assert storage_dot + tank_dot <= max(stiffening, 0.0) + 1e-9 * scale
        # The damping of the kernel: d ≥ c_D · 2 ξ √(K_max Λ_ii), the full stiffness' at c_D = 1.
        full = 2.0 * ref.damping_ratio * np.sqrt(ref.stiffness * np.diag(state.Lambda))
        floor = max(math.sqrt(rho), cfg.damping_floor)
        np.testing.assert_allclose(law.impedance.damping, floor * full, rtol=1e-12)
        if law.tank is None:  # no force term: exactly the damping loss, negative for ẋ ≠ 0
            loss = float(v @ (law.impedance.damping * v))
            assert storage_dot == pytest.approx(-loss + stiffening, rel=1e-9, abs=1e-9 * scale)
            assert loss >= cfg.damping_floor * float(v @ (full * v)) * (1 - 1e-12)


def _storage(state: RobotState, ref: Reference, law: UnifiedForceImpedance) -> float:
    """``S + T``: ``½ ẋᵀ Λ ẋ + ½ x̃ᵀ (ρ_imp K_max) x̃`` (A.1 eq. (11)) plus the tank energy (J)."""
    kinetic = 0.5 * float(state.twist @ state.Lambda @ state.twist)
    tank = law.tank.energy if law.tank is not None else 0.0
    return kinetic + _elastic(state.p, state.quat, ref, law.rho_imp * ref.stiffness) + tank


def _integrate_world(quat: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """``exp(ω dt) q`` for ``ω`` in ``O`` (rad/s)."""
    dq = np.zeros(4)
    angle = float(np.linalg.norm(omega)) * dt
    if angle == 0.0:
        return quat
    mujoco.mju_axisAngle2Quat(dq, omega / np.linalg.norm(omega), angle)
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, dq, quat)
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_storage_never_grows_along_random_trajectories(seed: int) -> None:
    """1 s of the closed loop ``Λ ẍ = f`` from a random state, the law sampled at 1 kHz and held
    in between: ``S`` grows on no tick (the held damping and spring forces' sampling terms,
    ``−½ dt² ẍᵀ D_C ẋ`` and ``½ Δxᵀ K_C Δx``, stay below the damping loss ``dt ẋᵀ D_C ẋ``) and
    has fallen by the end. The force term and its tank are left out here: the sampled tank books
    the force's power at the sample, ``dt ẋᵀ f_frc``, while the held force does up to
    ``½ dt² f_frcᵀ Λ⁻¹ f_frc`` more work per tick on a free body, so ``S + T`` is checked
    pointwise only (the test above)."""
    rng = np.random.default_rng(seed)
    cfg = _random_config(rng, tank=False)
    law = UnifiedForceImpedance(cfg, dt=DT)
    state = _task_space_plant(rng)
    ref = _reference(rng, state, near=False)
    state.twist = rng.normal(scale=0.2, size=6)
    law.reset(state)
    start = law.rho_imp = float(rng.choice([0.0, rng.uniform(), 1.0]))
    if law.shaping is not None:
        law.shaping.rho = start
    W = [_storage(state, ref, law)]
    allowance = [0.0]
    for _ in range(1000):
        rho = law.rho_imp
        law.torque(state, ref)
        wrench = law.buffer.wrench.copy()
        a = np.linalg.solve(state.Lambda, wrench)
        v = state.twist.copy()
        state.p = state.p + v[:3] * DT + 0.5 * a[:3] * DT**2
        state.quat = _integrate_world(state.quat, v[3:] + 0.5 * a[3:] * DT, DT)
        state.twist = v + a * DT
        W.append(_storage(state, ref, law))
        # The seed's ½ ρ̇ x̃ᵀ K_max x̃, allowed while the guard lets ρ_imp rise (|x̃| within tolerance).
        grown = max(law.rho_imp - rho, 0.0)
        allowance.append(allowance[-1] + grown * _elastic(state.p, state.quat, ref, ref.stiffness))
    W_arr, allow = np.array(W), np.array(allowance)
    growth = np.diff(W_arr - allow)
    assert growth.max() <= 1e-9 * W_arr[0], (growth.max(), W_arr[0])  # on no tick, up to rounding
    assert W_arr[-1] - allow[-1] < 0.9 * W_arr[0]
