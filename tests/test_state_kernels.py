"""The backends' state-mapping kernels (:mod:`tactile_skills.robot.state_kernels`) against their
numpy forms (``tests/state_oracles.py``), to 1e-10 relative to each quantity's size.

The MuJoCo backend is driven at random and singular Panda configurations, with and without a
tool and a flange F/T sensor, with random (and non-finite) sensor outputs; the Franka kernel
gets random libfranka states: positive definite and rank-deficient model terms and non-finite
entries.
"""

from __future__ import annotations

import functools
import struct

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_robot
from state_oracles import NumpyMujocoRead, numpy_franka_fill
from tactile_skills.robot.state import JOINT_LOWER, JOINT_UPPER, MODEL_TERMS, N_JOINTS, RobotState, model_term_offsets
from tactile_skills.robot.state_kernels import (
    FRANKA_WORK_SIZE,
    LAMBDA_NOT_PD,
    MASS_NOT_PD,
    franka_fill_kernel,
    mat2quat,
)
from tactile_skills.sim.mujoco_robot import MujocoRobot

TOL = 1e-10
SINGULAR_Q = (np.zeros(7), np.array([0.0, 0.3, 0.0, -0.0698, 0.0, 0.0, 0.0]),
              np.array([0.5, -0.4, 0.2, -2.0, 0.0, 0.0, 0.3]))
NONFINITE = (np.nan, np.inf, -np.inf)


def assert_matches(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    """Same NaN and inf entries; finite entries within 1e-10 of the oracle, relative to its size."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(expected), err_msg=f"{what}: NaN entries")
    infinite = np.isinf(expected)
    np.testing.assert_array_equal(actual[infinite], expected[infinite], err_msg=f"{what}: inf entries")
    finite = np.isfinite(expected)
    scale = 1.0 + (np.abs(expected[finite]).max() if finite.any() else 0.0)
    np.testing.assert_allclose(actual[finite], expected[finite], rtol=0.0, atol=TOL * scale, err_msg=what)


def assert_states_match(actual: RobotState, expected: RobotState) -> None:
    for name, _ in RobotState.layout():
        sl = RobotState.span(name)
        assert_matches(actual.packed[sl], expected.packed[sl], name)
    for name, _ in MODEL_TERMS:
        assert_matches(getattr(actual, name), getattr(expected, name), name)


@functools.cache
def robot(variant: str) -> MujocoRobot:
    if variant == "tool":
        return make_robot(tool={"type": "probe"}, ft_sensor=True)
    if variant == "ft":
        return make_robot(fixtures=[], ft_sensor=True)
    return make_robot(fixtures=[])


@functools.cache
def oracle(variant: str) -> NumpyMujocoRead:
    return NumpyMujocoRead(robot(variant))


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the non-finite sensor cases
@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), variant=st.sampled_from(["bare", "ft", "tool"]),
       singular=st.booleans(), nonfinite=st.sampled_from([None, "tau_ext", "ft"]))
def test_mujoco_read_kernel_matches_the_numpy_mapping(seed: int, variant: str, singular: bool,
                                                      nonfinite: str | None) -> None:
    rng = np.random.default_rng(seed)
    r = robot(variant)
    q = SINGULAR_Q[rng.integers(len(SINGULAR_Q))] if singular else rng.uniform(JOINT_LOWER, JOINT_UPPER)
    r.reset(q, gripper_width=rng.uniform(0.0, 0.08))
    r.data.qvel[:N_JOINTS] = rng.normal(scale=0.5, size=N_JOINTS)
    mujoco.mj_forward(r.model, r.data)
    r._tau_sensor.value[:] = rng.normal(scale=5.0, size=N_JOINTS)
    r._ft_sensor.value[:] = rng.normal(scale=5.0, size=6)
    if nonfinite == "tau_ext":
        r._tau_sensor.value[rng.integers(N_JOINTS)] = rng.choice(NONFINITE)
    elif nonfinite == "ft":
        r._ft_sensor.value[rng.integers(6)] = rng.choice(NONFINITE)
    expected = oracle(variant).read().copy()
    assert_states_match(r.read(), expected)


def test_read_fills_the_state_in_place_through_views_of_one_buffer() -> None:
    r = robot("bare")
    st_ = r.read()
    assert r.read() is st_
    for name, _ in MODEL_TERMS:
        assert np.shares_memory(getattr(st_, name), r._terms), name
    copy = st_.copy()
    r.reset(np.array([0.3, -0.2, 0.1, -2.0, 0.0, 1.8, 0.5]))
    r.read()
    assert not np.array_equal(copy.J, st_.J)  # the copy kept its own model terms


def test_read_falls_back_to_numpy_where_the_inertia_is_not_positive_definite() -> None:
    r = robot("bare")
    r.reset(np.array([0.2, -0.3, 0.1, -2.2, 0.1, 2.0, 0.8]))
    expected = oracle("bare").read().copy()
    r.read()
    r._read_fallback(MASS_NOT_PD | LAMBDA_NOT_PD)  # what read() does on either flag
    actual = r.state
    for name in ("M_inv_JT", "Lambda"):
        assert_matches(getattr(actual, name), getattr(expected, name), name)
    assert_matches(actual.wrench_ext_O, expected.wrench_ext_O, "wrench_ext_O")


@settings(max_examples=200, deadline=None)
@given(m=st.lists(st.floats(-2.0, 2.0), min_size=9, max_size=9),
       bad=st.sampled_from([None, *NONFINITE]), at=st.integers(0, 8))
def test_mat2quat_is_mujocos(m: list[float], bad: float | None, at: int) -> None:
    mat = np.array(m)
    if bad is not None:
        mat[at] = bad
    expected = np.zeros(4)
    mujoco.mju_mat2Quat(expected, mat)
    actual = np.zeros(4)
    mat2quat.py_func(actual, mat)  # the helper's source, as the kernels compile it
    assert_matches(actual, expected, "quat")


# --- the Franka backend -------------------------------------------------------------------------

_N = N_JOINTS
_RAW = 16 + 6 * _N + _N * _N + _N


def franka_inputs(rng: np.random.Generator, kind: str) -> tuple[RobotState, np.ndarray]:
    """A state holding libfranka's packed lists and the raw model buffer, as ``FrankaRobot._fill`` packs them."""
    st_ = RobotState()
    st_.q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
    st_.dq = rng.normal(scale=0.5, size=_N)
    st_.tau_ext = rng.normal(size=_N)
    st_.wrench_ext_O = rng.normal(size=6)
    st_.wrench_ext_tcp = rng.normal(size=6)
    T = np.eye(4)
    quat = rng.normal(size=4)
    mujoco.mju_quat2Mat(T[:3, :3].reshape(-1), quat / np.linalg.norm(quat))
    T[:3, :3] = T[:3, :3].copy()
    T[:3, 3] = rng.uniform(-0.8, 0.8, 3)
    J = rng.normal(scale=0.5, size=(6, _N))
    A = rng.normal(scale=0.4, size=(_N, _N))
    M = A @ A.T + 0.05 * np.eye(_N)
    if kind == "singular":
        J[rng.integers(6)] = 0.0  # a rank-5 Jacobian: J M⁻¹ Jᵀ has a zero pivot
    elif kind == "indefinite":
        M[rng.integers(_N), rng.integers(_N)] -= 50.0  # not a mass matrix: M is not positive definite
        M = 0.5 * (M + M.T)
    raw = np.concatenate([T.flatten(order="F"), J.flatten(order="F"), M.flatten(order="F"), rng.normal(size=_N)])
    if kind == "nonfinite":
        target = rng.integers(3)
        bad = rng.choice(NONFINITE)
        if target == 0:
            st_.packed[rng.integers(1, RobotState.span("q", "dq", "tau_ext").stop)] = bad
        elif target == 1:
            st_.wrench_ext_O[rng.integers(6)] = bad
        else:
            raw[rng.integers(16, _RAW)] = bad  # J, M or Coriolis
    return st_, raw


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["regular", "singular", "indefinite", "nonfinite"]))
def test_franka_fill_kernel_matches_the_numpy_mapping(seed: int, kind: str) -> None:
    rng = np.random.default_rng(seed)
    expected, raw = franka_inputs(rng, kind)
    actual = expected.copy()
    terms = np.zeros(model_term_offsets()["end"])
    actual.bind_model_terms(terms)
    try:
        numpy_franka_fill(expected, raw)
    except np.linalg.LinAlgError:
        # numpy cannot take the pseudo-inverse of a non-finite matrix; the backend's fallback
        # (the same numpy calls) raises the same way, after the kernel flagged it
        flags = franka_fill_kernel()(actual.packed, terms, raw.copy(), np.zeros(FRANKA_WORK_SIZE))
        assert flags != 0
        return
    flags = franka_fill_kernel()(actual.packed, terms, raw, np.zeros(FRANKA_WORK_SIZE))
    if flags:  # FrankaStateMap._fallback
        from tactile_skills.robot.dynamics import mass_inverse_jacobian_into, task_space_inertia_into

        if flags & MASS_NOT_PD:
            actual.M_inv_JT[:] = mass_inverse_jacobian_into(np.zeros((_N, 6), order="F"), actual.M, actual.J)
        task_space_inertia_into(actual.Lambda, actual.J, actual.M_inv_JT, np.zeros((6, 6)))
    assert_states_match(actual, expected)


def test_franka_flags_name_the_inverse_that_failed() -> None:
    rng = np.random.default_rng(3)
    for kind, flag in (("regular", 0), ("singular", LAMBDA_NOT_PD), ("indefinite", MASS_NOT_PD)):
        st_, raw = franka_inputs(rng, kind)
        terms = np.zeros(model_term_offsets()["end"])
        assert franka_fill_kernel()(st_.packed, terms, raw, np.zeros(FRANKA_WORK_SIZE)) == flag, kind


def test_the_franka_packs_and_the_kernel_offsets_agree() -> None:
    """The kernel reads the wrenches as one 12-vector and ``q, dq, tau_ext`` where ``_fill`` packs them."""
    from tactile_skills.robot import franka

    assert 8 * RobotState.span("q").start == franka._JOINTS_OFFSET
    assert 8 * RobotState.span("wrench_ext_O").start == franka._WRENCH_OFFSET
    assert RobotState.span("wrench_ext_O", "wrench_ext_tcp").stop - RobotState.span("wrench_ext_O").start == 12
    assert franka._MODEL_PACK.size == 8 * _RAW
    assert struct.calcsize(f"{_RAW}d") == franka._MODEL_PACK.size


@pytest.mark.parametrize("variant", ["bare", "tool"])
def test_the_robot_tree_block_is_the_whole_plant_inverse(variant: str) -> None:
    """``M⁻¹Jᵀ`` from the robot's tree block equals MuJoCo's solve over every dof of the scene."""
    r = robot(variant)
    r.reset()
    st_ = r.read()
    full = np.zeros((6, r.model.nv))
    mujoco.mj_solveM(r.model, r.data, full, r._J_full)
    assert_matches(st_.M_inv_JT, full[:, :N_JOINTS].T, "M_inv_JT")
    assert r._tree_dofs <= r.model.nv


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["regular", "singular", "indefinite"]))
def test_franka_state_map_matches_the_old_fill_on_libfranka_lists(seed: int, kind: str) -> None:
    """The whole per-tick mapping from pylibfranka-like lists: :class:`FrankaStateMap` against the
    verbatim old ``FrankaRobot._fill`` (:class:`state_oracles.NumpyFrankaMap`)."""
    import types

    from state_oracles import NumpyFrankaMap
    from tactile_skills.robot.franka import FrankaStateMap

    rng = np.random.default_rng(seed)
    st_, raw = franka_inputs(rng, kind)
    n = _N
    lists = {"J": raw[16:16 + 6 * n].tolist(), "M": raw[16 + 6 * n:16 + 6 * n + n * n].tolist(),
             "C": raw[16 + 6 * n + n * n:].tolist()}
    state = types.SimpleNamespace(q=st_.q.tolist(), dq=st_.dq.tolist(), tau_ext_hat_filtered=st_.tau_ext.tolist(),
                                  O_F_ext_hat_K=st_.wrench_ext_O.tolist(), K_F_ext_hat_K=st_.wrench_ext_tcp.tolist(),
                                  O_T_EE=raw[:16].tolist(), time=types.SimpleNamespace(to_sec=lambda: 2.5))
    model = types.SimpleNamespace(zero_jacobian=lambda s: lists["J"], mass=lambda s: lists["M"],
                                  coriolis=lambda s: lists["C"])
    assert_states_match(FrankaStateMap().fill(state, model), NumpyFrankaMap().fill(state, model))
