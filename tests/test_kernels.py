"""The compiled kernels against their numpy oracles (``tests/numpy_oracles.py``), to 1e-10.

Random states come from two sources: synthetic model terms (a random Jacobian and inertia,
rank-deficient for singular poses) and the MuJoCo Panda itself at random and singular joint
configurations; references, gains and non-finite entries are drawn on top.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import numpy_oracles
from conftest import make_robot
from numpy_oracles import NumpyCSF, NumpyImpedance, NumpyPID, NumpySafetyLayer, NumpyShaping, NumpyTank, NumpyUFIC
from tactile_skills.control import shaping
from tactile_skills.control.csf import CSFConfig, CSFController, CSFPart
from tactile_skills.control.energy_tank import EnergyTank, EnergyTankConfig
from tactile_skills.control.force import ForcePID, ForcePIDConfig
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import ForceShapingConfig, ImpedanceShaping, ImpedanceShapingConfig
from tactile_skills.control.ufic import UFICConfig, UnifiedForceImpedance
from tactile_skills.robot.dynamics import mass_inverse_jacobian_into, task_space_inertia_into
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits, StopReason, Workspace
from tactile_skills.robot.state import JOINT_LOWER, JOINT_UPPER, N_JOINTS, RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot

TOL = 1e-10
#: Singular configurations of the Panda: stretched straight up, and wrist axes aligned.
SINGULAR_Q = (np.zeros(7), np.array([0.0, 0.3, 0.0, -0.0698, 0.0, 0.0, 0.0]),
              np.array([0.5, -0.4, 0.2, -2.0, 0.0, 0.0, 0.3]))


def assert_matches(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    """Same NaN and inf entries; finite entries within 1e-10 of the oracle, relative to its size."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(expected), err_msg=f"{what}: NaN entries")
    finite = np.isfinite(expected)
    np.testing.assert_array_equal(actual[~finite & ~np.isnan(expected)], expected[~finite & ~np.isnan(expected)],
                                  err_msg=f"{what}: inf entries")
    scale = 1.0 + (np.abs(expected[finite]).max() if finite.any() else 0.0)
    np.testing.assert_allclose(actual[finite], expected[finite], rtol=0.0, atol=TOL * scale, err_msg=what)


@functools.cache
def panda() -> MujocoRobot:
    return make_robot(fixtures=[])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def random_state(rng: np.random.Generator, source: str) -> RobotState:
    """A state with consistent model terms: ``synthetic``, ``singular`` (rank-5 Jacobian) or ``panda``."""
    if source == "panda":
        robot = panda()
        q = SINGULAR_Q[rng.integers(len(SINGULAR_Q))] if rng.uniform() < 0.4 else rng.uniform(JOINT_LOWER, JOINT_UPPER)
        robot.reset(q)
        robot.data.qvel[:N_JOINTS] = rng.normal(scale=0.5, size=N_JOINTS)
        state = robot.read().copy()
        state.twist = state.J @ state.dq
        return state
    state = RobotState()
    state.q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
    state.dq = rng.normal(scale=0.5, size=N_JOINTS)
    state.p = rng.uniform(-0.8, 0.8, 3)
    state.quat = _unit(rng.normal(size=4))
    J = rng.normal(scale=0.5, size=(6, N_JOINTS))
    if source == "singular":
        J[rng.integers(6)] = rng.normal() * J[rng.integers(6)]  # one row a multiple of another (or zero)
    A = rng.normal(scale=0.4, size=(N_JOINTS, N_JOINTS))
    state.M = A @ A.T + 0.05 * np.eye(N_JOINTS)
    state.J = J
    M_inv_JT = np.zeros((N_JOINTS, 6), order="F")
    mass_inverse_jacobian_into(M_inv_JT, state.M.copy(), J)
    state.M_inv_JT = M_inv_JT
    if source == "singular":  # what task_space_inertia_into falls back to where J M⁻¹ Jᵀ is singular
        state.Lambda = np.linalg.pinv(J @ state.M_inv_JT, rcond=1e-8)
    else:
        task_space_inertia_into(state.Lambda, J, state.M_inv_JT, np.zeros((6, 6)))
    state.twist = J @ state.dq
    state.coriolis = rng.normal(scale=2.0, size=N_JOINTS)
    state.wrench_ext_O = rng.normal(scale=5.0, size=6)
    return state


def random_reference(rng: np.random.Generator, state: RobotState) -> Reference:
    ref = Reference.hold(state)
    ref.p_d = state.p + rng.normal(scale=0.05, size=3)
    ref.quat_d = _unit(rng.normal(size=4)) if rng.uniform() < 0.5 else _unit(state.quat + rng.normal(scale=0.1, size=4))
    ref.twist_d = rng.normal(scale=0.1, size=6)
    ref.accel_d = rng.normal(scale=0.5, size=6)
    ref.wrench_ff = rng.normal(scale=5.0, size=6)
    ref.stiffness = rng.uniform(0.0, 3000.0, 6) * (rng.uniform(size=6) > 0.2)
    ref.damping_ratio = rng.uniform(0.0, 2.0, 6)
    ref.q_null = state.q + rng.normal(scale=0.3, size=N_JOINTS)
    ref.nullspace_stiffness = float(rng.choice([0.0, -1.0, 10.0, rng.uniform(0.0, 100.0)]))
    return ref


def poison(rng: np.random.Generator, state: RobotState, ref: Reference) -> None:
    """Put NaN or ±inf into one entry of the state's buffer, a model matrix or the reference."""
    bad = float(rng.choice([np.nan, np.inf, -np.inf]))
    target = [state.packed, state.J.reshape(-1), state.M_inv_JT.reshape(-1), state.Lambda.reshape(-1),
              state.coriolis, ref.packed][rng.integers(6)]
    target[rng.integers(target.size)] = bad


SOURCES = st.sampled_from(["synthetic", "singular", "panda"])


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), source=SOURCES, nonfinite=st.booleans(), nullspace=st.booleans())
def test_impedance_kernel_matches_the_numpy_law(seed: int, source: str, nonfinite: bool, nullspace: bool) -> None:
    rng = np.random.default_rng(seed)
    state = random_state(rng, source)
    ref = random_reference(rng, state)
    if nonfinite:
        poison(rng, state, ref)
    law, oracle = CartesianImpedance(nullspace), NumpyImpedance(nullspace)
    with np.errstate(all="ignore"):
        expected = oracle.torque(state, ref).copy()
        tau = law.torque(state, ref)
        assert tau is law.torque(state, ref)  # the same reused buffer every tick
        assert_matches(tau, expected, "tau")
        for name in ("signals", "pose_error", "velocity_error", "damping", "damping_wrench"):
            assert_matches(getattr(law, name), getattr(oracle, name), name)
        # The two halves on their own: another stiffness into a caller's buffer, another wrench.
        k = rng.uniform(0.0, 2000.0, 6)
        out, out_oracle = np.zeros(6), np.zeros(6)
        assert law.impedance_wrench(state, ref, k, out) is out
        assert_matches(out, oracle.impedance_wrench(state, ref, k, out_oracle), "impedance_wrench")
        w = rng.normal(scale=10.0, size=6)
        w_before = w.copy()
        assert_matches(law.joint_torque(state, ref, w), oracle.joint_torque(state, ref, w), "joint_torque")
        np.testing.assert_array_equal(w, w_before)


def test_kernels_are_exercised_with_non_trivial_terms() -> None:
    """The property test above compares something: on a Panda state every term is non-zero."""
    rng = np.random.default_rng(3)
    robot = panda()
    robot.reset(np.array([0.1, -0.35, 0.2, -2.4, 0.1, 2.05, 0.785]))
    robot.data.qvel[:N_JOINTS] = rng.normal(scale=0.5, size=N_JOINTS)
    state = robot.read()
    state.twist = state.J @ state.dq
    ref = random_reference(rng, state)
    ref.stiffness = 1000.0
    ref.nullspace_stiffness = 20.0
    law = CartesianImpedance()
    law.torque(state, ref)
    for name in ("signals", "pose_error", "velocity_error", "damping", "damping_wrench"):
        assert np.all(np.abs(getattr(law, name)) > 0.0), name
    assert np.linalg.norm(law.terms.jbar_tau0) > 0.0
    with_null = law.torque(state, ref).copy()
    without = CartesianImpedance(nullspace=False).torque(state, ref)
    # The posture torque lives in the dynamically consistent nullspace: J̄ᵀ (τ − τ_no-null) = 0.
    np.testing.assert_allclose(state.Lambda @ state.M_inv_JT.T @ (with_null - without), 0.0, atol=1e-8)


def test_a_wrong_array_type_fails_loudly_instead_of_compiling() -> None:
    state, ref = RobotState(), Reference()
    with pytest.raises(TypeError):
        CartesianImpedance().impedance_wrench(state, ref, ref.stiffness, np.zeros(6, dtype=np.float32))


class FullChecks(NumpySafetyLayer):
    """The oracle without its vectorised common path: every tick takes the named checks."""

    def _within_limits(self, state: RobotState, tau: np.ndarray) -> bool:
        return False


def random_limits(rng: np.random.Generator) -> SafetyLimits:
    ws = Workspace(lower=(-0.5, -0.5, 0.0), upper=(0.8, 0.5, 1.0)) if rng.uniform() < 0.7 else None
    return SafetyLimits(tcp_speed_limit=float(rng.uniform(0.2, 1.0)), tcp_angular_speed_limit=float(rng.uniform(1, 3)),
                        joint_margin=float(rng.uniform(0.0, 0.05)), torque_rate_limit=float(rng.uniform(0.5, 2.0)),
                        workspace=ws, external_force_limit=float(rng.uniform(10, 40)) if rng.uniform() < 0.7 else None)


def random_safety_state(rng: np.random.Generator, limits: SafetyLimits, spread: float) -> RobotState:
    """A state around every limit: inside (spread < 1), about at the bounds (1), beyond (> 1)."""
    state = RobotState()
    lo, hi = JOINT_LOWER + limits.joint_margin, JOINT_UPPER - limits.joint_margin
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    state.q = mid + spread * half * rng.uniform(-1.0, 1.0, 7)
    state.dq = spread * np.asarray(limits.joint_velocity_limits) * rng.uniform(-1.0, 1.0, 7)
    state.p = np.array([0.15, 0.0, 0.5]) + spread * np.array([0.65, 0.5, 0.5]) * rng.uniform(-1.0, 1.0, 3)
    state.twist = spread * rng.uniform(-0.3, 0.3, 6)
    state.wrench_ext_O = spread * rng.uniform(-20.0, 20.0, 6)
    state.tau_ext = rng.normal(size=7)
    return state


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.0, 0.5, 1.0, 1.05, 1.5]))
def test_safety_kernel_decides_like_the_numpy_layer(seed: int, spread: float) -> None:
    """Ten ticks of random states and torques around every limit (and non-finite entries): the
    same stop, detail, counters and (to 1e-10) torque as the numpy layer, its full checks too."""
    rng = np.random.default_rng(seed)
    limits = random_limits(rng)
    layer, oracle, full = SafetyLayer(limits), NumpySafetyLayer(limits), FullChecks(limits)
    tau_max = np.asarray(limits.torque_limits)
    prev = rng.uniform(-5.0, 5.0, 7) if rng.uniform() < 0.5 else rng.uniform(-1.0, 1.0, 7) * tau_max
    for each in (layer, oracle, full):
        each.reset(prev)
    for _ in range(10):
        state = random_safety_state(rng, limits, spread)
        tau = prev + spread * rng.uniform(-2.5, 2.5, 7) + (rng.uniform() < 0.3) * rng.uniform(-1.5, 1.5, 7) * tau_max
        if rng.uniform() < 0.1:
            tau[rng.integers(7)] = rng.choice([np.nan, np.inf])
        if rng.uniform() < 0.1:
            state.packed[rng.integers(RobotState.N_CORE)] = rng.choice([np.nan, -np.inf])
        got, stop = layer.check(state, tau)
        for reference in (oracle, full):
            want, want_stop = reference.check(state, tau)
            assert stop == want_stop
            assert layer.detail == reference.detail
            np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL * 100.0)
            assert (layer.saturated_ticks, layer.rate_limited_ticks) == (reference.saturated_ticks,
                                                                         reference.rate_limited_ticks)
        prev = got.copy()


def test_each_stop_and_its_joint_is_named() -> None:
    """Every stop of the kernel, with the joint it names, as the numpy layer words it."""
    limits = SafetyLimits(workspace=Workspace(lower=(-0.5, -0.5, 0.0), upper=(0.8, 0.5, 1.0)),
                          external_force_limit=30.0)

    def at_rest() -> RobotState:
        state = RobotState()
        state.q = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785)
        state.p = (0.4, 0.0, 0.4)
        return state

    cases = {
        StopReason.TCP_SPEED: lambda s: s.twist.__setitem__(0, 0.6),
        StopReason.TCP_ROTATION_SPEED: lambda s: s.twist.__setitem__(5, -2.6),
        StopReason.JOINT_POSITION: lambda s: s.q.__setitem__(3, JOINT_UPPER[3]),
        StopReason.JOINT_VELOCITY: lambda s: s.dq.__setitem__(slice(5, 7), (2.62, -2.7)),
        StopReason.CARTESIAN_REFLEX: lambda s: s.wrench_ext_O.__setitem__(2, 31.0),
        StopReason.WORKSPACE: lambda s: s.p.__setitem__(2, -0.01),
        StopReason.STATE_NONFINITE: lambda s: s.wrench_ext_tcp.__setitem__(4, math.nan),
    }
    for reason, edit in cases.items():
        state = at_rest()
        edit(state)
        layer, oracle = SafetyLayer(limits), NumpySafetyLayer(limits)
        layer.reset(np.full(7, 0.5))
        out, stop = layer.check(state, np.ones(7))
        assert stop == reason
        assert oracle.check(state, np.ones(7))[1] == reason
        assert layer.detail == oracle.detail
        np.testing.assert_array_equal(out, np.full(7, 0.5))  # the last safe torque, held
    layer = SafetyLayer(limits)
    state = at_rest()
    cases[StopReason.JOINT_POSITION](state)
    layer.check(state, np.zeros(7))
    assert layer.detail.startswith("joint 4 at -0.0698 rad")
    state = at_rest()
    cases[StopReason.JOINT_VELOCITY](state)
    layer.check(state, np.zeros(7))
    assert layer.detail.startswith("joint 7 at -2.700 rad/s")  # the joint furthest above its limit
    # Ties name the first joint, as numpy's argmax does (joints 1 and 3 share their limits, 1 and 2 too).
    state = at_rest()
    state.q[[0, 2]] = JOINT_UPPER[0] + 0.1
    layer.check(state, np.zeros(7))
    assert layer.detail.startswith("joint 1 at 2.9973 rad")
    state = at_rest()
    state.dq[[0, 1]] = -2.3
    layer.check(state, np.zeros(7))
    assert layer.detail.startswith("joint 1 at -2.300 rad/s")


def test_saturation_of_both_signs_counts_twice() -> None:
    layer = SafetyLayer(SafetyLimits(torque_rate_limit=100.0))
    state = RobotState()
    state.q = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785)
    out, stop = layer.check(state, np.array([90.0, -90.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert stop is None
    np.testing.assert_array_equal(out, [87.0, -87.0, 0, 0, 0, 0, 0])
    assert (layer.saturated_ticks, layer.rate_limited_ticks) == (2, 0)


def test_a_torque_of_another_type_or_shape() -> None:
    layer = SafetyLayer()
    state = RobotState()
    state.q = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785)
    out, stop = layer.check(state, [0.5, 0, 0, 0, 0, 0, 1])  # a list: converted, then checked
    assert stop is None
    np.testing.assert_array_equal(out, [0.5, 0, 0, 0, 0, 0, 1])
    with pytest.raises(ValueError, match="7 entries"):
        layer.check(state, np.zeros(6))


def random_ufic_config(rng: np.random.Generator) -> UFICConfig:
    """Every part present or absent, every form, random gains and thresholds."""
    def pick(p: float) -> bool:
        return bool(rng.uniform() < p)

    force = ForcePIDConfig(kp=tuple(rng.uniform(0, 3, 6)), ki=tuple(rng.uniform(0, 2, 6)),
                           kd=tuple(rng.uniform(0, 0.05, 6) * pick(0.5)), integral_limit=tuple(rng.uniform(0, 10, 6)),
                           derivative_cutoff_hz=float(rng.uniform(5, 200))) if pick(0.8) else None
    shaping = ImpedanceShapingConfig(
        form=str(rng.choice(["metric", "energy"])), s_t=float(rng.choice([0.001, 0.3, 3.0])),
        s_max=float(rng.choice([0.05, 2.0, 14.0])), rho_min=float(rng.uniform(0.01, 0.2)),
        rate=float(rng.choice([1.0, 50.0])), rho0=float(rng.choice([0.0, 0.5, 1.0])), guard=pick(0.7),
        guard_tolerance=float(rng.choice([1e-3, 0.1]))) if pick(0.7) else None
    forms = ForceShapingConfig(form=str(rng.choice(["none", "deviation", "unified"])),
                               x_min=float(rng.uniform(-0.01, 0)),
                               delta_pc=float(rng.uniform(0.001, 0.05)), s_min=float(rng.uniform(-0.1, 0.1)),
                               delta_c=float(rng.uniform(0.01, 1.0)), delta_frc=float(rng.uniform(0.001, 0.1)))
    tank = EnergyTankConfig(initial=float(rng.uniform(0.2, 5.0)), minimum=0.1, maximum=5.0) if pick(0.5) else None
    return UFICConfig(force=force, impedance_shaping=shaping, force_shaping=forms, tank=tank, reanchor=pick(0.6),
                      reanchor_orientation=pick(0.6), anchor_threshold=float(rng.choice([0.05, 0.5, 0.99])),
                      task_frame=str(rng.choice(["tcp", "reference"])),
                      damping_floor=float(rng.choice([1.0, 0.0, rng.uniform(0.0, 1.0)])))


def ufic_outputs(c) -> dict[str, np.ndarray]:
    out = {"signals": c.signals, "rho": np.array([c.rho_imp, c.rho_frc])}
    for name in ("pose_error", "velocity_error", "damping", "damping_wrench"):
        out[name] = getattr(c.impedance, name)
    if c.pid is not None:
        out["pid"] = np.r_[c.pid.integral, c.pid.error, c.pid.output]
    if c.shaping is not None:
        out["shaping"] = np.array([c.shaping.rho, c.shaping.S, c.shaping.h])
    if c.tank is not None:
        out["tank"] = np.array([c.tank.energy, c.tank.scale])
    return out


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), source=SOURCES, nonfinite=st.sampled_from([False, False, False, True]))
def test_ufic_kernel_matches_the_numpy_law(seed: int, source: str, nonfinite: bool) -> None:
    """Twenty ticks of a random configuration on a moving state (its integrators, shaping, tank
    and anchor evolving): torque, signals and every part's state as the numpy law, to 1e-10."""
    rng = np.random.default_rng(seed)
    cfg = random_ufic_config(rng)
    law, oracle = UnifiedForceImpedance(cfg, dt=0.001), NumpyUFIC(cfg, dt=0.001)
    state = random_state(rng, source)
    ref = random_reference(rng, state)
    ref.wrench_d = rng.normal(scale=8.0, size=6)
    ref.quat_task = _unit(rng.normal(size=4)) if rng.uniform() < 0.7 else (1.0, 0.0, 0.0, 0.0)
    ref.p_contact = state.p + rng.normal(scale=0.005, size=3)
    law.reset(state)
    oracle.reset(state)
    poisoned_at = int(rng.integers(20)) if nonfinite else -1
    with np.errstate(all="ignore"):
        for tick in range(20):
            if tick == poisoned_at:
                poison(rng, state, ref)
            tau = law.torque(state, ref)
            expected = oracle.torque(state, ref).copy()
            assert_matches(tau, expected, f"tau at tick {tick}")
            got, want = ufic_outputs(law), ufic_outputs(oracle)
            for name in want:
                assert_matches(got[name], want[name], f"{name} at tick {tick}")
            state.p += rng.normal(scale=2e-4, size=3)
            state.twist += rng.normal(scale=5e-3, size=6)
            state.wrench_ext_O += rng.normal(scale=0.5, size=6)
            state.quat = _unit(state.quat + rng.normal(scale=1e-3, size=4))


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_shaping_pid_and_tank_kernels_match_their_numpy_forms(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cfg = random_ufic_config(rng)
    shaping_cfg = cfg.impedance_shaping or ImpedanceShapingConfig()
    pid_cfg, tank_cfg = cfg.force or ForcePIDConfig(), cfg.tank or EnergyTankConfig()
    pairs = ((ImpedanceShaping(shaping_cfg), NumpyShaping(shaping_cfg)), (ForcePID(pid_cfg), NumpyPID(pid_cfg)),
             (EnergyTank(tank_cfg), NumpyTank(tank_cfg)))
    (sh, sh_o), (pid, pid_o), (tank, tank_o) = pairs
    for _ in range(30):
        S, err = float(rng.choice([0.0, rng.uniform(0, 0.01), rng.uniform(0, 20)])), float(rng.uniform(0, 0.01))
        assert sh.would_rise(S) == sh_o.would_rise(S)
        assert_matches(np.array([sh.step(S, err, 0.001), sh.S, sh.h]), np.array([sh_o.step(S, err, 0.001), sh_o.S,
                                                                                  sh_o.h]), "shaping")
        f_d, w = rng.normal(scale=10, size=6), rng.normal(scale=10, size=6)
        integrate = bool(rng.uniform() < 0.8)
        assert_matches(pid.update(f_d, w, 0.001, integrate), pid_o.update(f_d, w, 0.001, integrate).copy(), "pid")
        assert_matches(pid.integral, pid_o.integral, "pid integral")
        p_diss, p_force = float(rng.uniform(0, 200)), float(rng.uniform(-500, 500))
        assert tank.step(p_diss, p_force, 0.001) == pytest.approx(tank_o.step(p_diss, p_force, 0.001), abs=TOL)
        assert tank.energy == pytest.approx(tank_o.energy, abs=TOL)
        Lam = rng.normal(size=(6, 6))
        v, k, e = rng.normal(size=6), rng.uniform(0, 1000, 6), rng.normal(scale=0.01, size=6)
        assert sh.metric(w, e) == pytest.approx(sh_o.metric(w, e), rel=TOL, abs=TOL)
        assert sh.energy(Lam @ Lam.T, v, k, e) == pytest.approx(sh_o.energy(Lam @ Lam.T, v, k, e), rel=TOL, abs=TOL)
    for pid_ in (pid, pid_o):
        pid_.reset()
    assert_matches(pid.update(f_d, w, 0.001), pid_o.update(f_d, w, 0.001).copy(), "pid after reset")


@given(u=st.floats(-3, 3) | st.sampled_from([0.0, 1.0, math.nan, math.inf]),
       x=st.floats(-0.01, 0.01), d=st.floats(1e-4, 1.0))
def test_shaping_functions_match_their_python_forms(u: float, x: float, d: float) -> None:
    pairs = ((shaping.cosine_step(u), numpy_oracles.cosine_step(u)),
             (shaping.pre_contact_shaping(x, -0.001, d), numpy_oracles.pre_contact_shaping(x, -0.001, d)),
             (shaping.contact_shaping(u, 2e-6, d), numpy_oracles.contact_shaping(u, 2e-6, d)),
             (shaping.deviation_shaping(x, d), numpy_oracles.deviation_shaping(x, d)))
    for got, want in pairs:
        assert_matches(np.array([got]), np.array([want]), "shaping function")


def random_csf_config(rng: np.random.Generator) -> CSFConfig:
    def part(k: float, lag: float) -> CSFPart:
        return CSFPart(follow=bool(rng.uniform() < 0.7), stiffness=float(rng.uniform(0.1, 2) * k),
                       transverse_stiffness=float(rng.choice([0.0, rng.uniform(0, 0.5) * k])),
                       max_lag=float(rng.uniform(0.2, 2) * lag))

    return CSFConfig(translation=part(2000.0, 0.005), rotation=part(60.0, 0.05),
                     sample_distance=float(rng.uniform(2e-4, 3e-3)), sample_angle=float(rng.uniform(2e-3, 0.03)),
                     max_turn_deg=float(rng.uniform(60, 180)))


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), source=SOURCES, nonfinite=st.sampled_from([False, False, False, True]),
       guided=st.booleans())
def test_csf_kernel_matches_the_numpy_law(seed: int, source: str, nonfinite: bool, guided: bool) -> None:
    """Sixty ticks along a random curved path (the FS frames resampling, the lags running):
    torque, lags, speeds and signals as the numpy law, to 1e-10."""
    rng = np.random.default_rng(seed)
    cfg = random_csf_config(rng)
    law, oracle = CSFController(cfg), NumpyCSF(cfg)
    law.guided = oracle.guided = guided
    state = random_state(rng, source)
    ref = random_reference(rng, state)
    ref.twist_d = rng.normal(scale=0.05, size=6) * (rng.uniform(size=6) < 0.8)
    ref.wrench_d = rng.normal(scale=5.0, size=6)
    state.t = 0.0
    law.reset(state)
    oracle.reset(state)
    velocity, spin = rng.normal(scale=0.05, size=3), rng.normal(scale=0.3, size=3)
    poisoned_at = int(rng.integers(60)) if nonfinite else -1
    with np.errstate(all="ignore"):
        for tick in range(60):
            if tick == poisoned_at:
                poison(rng, state, ref)
            tau = law.torque(state, ref)
            try:
                expected = oracle.torque(state, ref)
            except ValueError:  # math.sqrt of a NaN/negative inertia: the numpy law raised mid-run
                assert not np.all(np.isfinite(tau))  # the kernel's NaN goes to the safety layer instead
                return
            assert_matches(tau, expected, f"tau at tick {tick}")
            assert_matches(law.lag, np.array(oracle.lag), "lag")
            assert_matches(law.speed, np.array(oracle.speed), "speed")
            assert_matches(law.signals, oracle.signals, "signals")
            velocity += rng.normal(scale=0.01, size=3)
            spin += rng.normal(scale=0.05, size=3)
            state.t += 0.001
            state.p += 0.001 * velocity
            state.twist = np.r_[velocity, spin] + rng.normal(scale=1e-3, size=6)
            w, x, y, z = state.quat
            state.quat = _unit(state.quat + 0.0005 * np.array([-x * spin[0] - y * spin[1] - z * spin[2],
                                                               w * spin[0], w * spin[1], w * spin[2]]))
