"""The motion primitives' kernels (:mod:`tactile_skills.motion.kernels`) against their numpy forms
(``tests/motion_oracles.py``), to 1e-10 relative to each quantity's size, on random states — phases,
frequencies, amplitudes, weights, covariances, poses — with non-finite entries drawn on top.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motion_oracles import NumpyAFO, NumpyCartesianDMP, NumpyPeriodicDMP, NumpyRLS
from tactile_skills.errors import ConfigError
from tactile_skills.motion.cartesian_dmp import CartesianDMP
from tactile_skills.motion.kernels import CARTESIAN_LAYOUT, cartesian_offsets
from tactile_skills.motion.oscillators import AdaptiveFrequencyOscillators
from tactile_skills.motion.periodic_dmp import PeriodicDMP, PeriodicLearningStep
from tactile_skills.motion.rls import RecursiveLeastSquares

TOL = 1e-10
NONFINITE = (np.nan, np.inf, -np.inf)
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy warns on the NaN cases


def assert_matches(actual: object, expected: object, what: str) -> None:
    """Same NaN and inf entries; finite entries within 1e-10 of the oracle, relative to its size."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(expected), err_msg=f"{what}: NaN entries")
    infinite = np.isinf(expected)
    np.testing.assert_array_equal(actual[infinite], expected[infinite], err_msg=f"{what}: inf entries")
    finite = np.isfinite(expected)
    scale = 1.0 + (np.abs(expected[finite]).max() if finite.any() else 0.0)
    np.testing.assert_allclose(actual[finite], expected[finite], rtol=0.0, atol=TOL * scale, err_msg=what)


def poison(rng: np.random.Generator, *arrays: np.ndarray) -> None:
    """One non-finite entry in one of ``arrays`` (the same index in each of a pair handed together)."""
    target = arrays[rng.integers(len(arrays))]
    target.flat[rng.integers(target.size)] = rng.choice(NONFINITE)


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# --- adaptive frequency oscillators -------------------------------------------------------------


def afo_pair(rng: np.random.Generator, m: int, n_fourier: int) -> tuple[AdaptiveFrequencyOscillators, NumpyAFO]:
    Omega0, mu, a = rng.uniform(0.5, 30.0), rng.uniform(0.1, 5.0), rng.uniform(1.0, 100.0)
    new = AdaptiveFrequencyOscillators(m, Omega0, n_fourier, mu, a)
    old = NumpyAFO(m, Omega0, n_fourier, mu, a)
    theta, phi = rng.uniform(-1e3, 1e3, m), rng.uniform(0.1, 50.0, m)
    coeffs = rng.normal(scale=0.1, size=(m, 2 * (n_fourier + 1)))
    for o in (new, old):
        o.theta[:] = theta
        o.phi[:] = phi
        o.alpha[:] = coeffs[:, : n_fourier + 1]
        o.beta[:] = coeffs[:, n_fourier + 1 :]
    return new, old


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), n_fourier=st.integers(1, 3),
       nonfinite=st.booleans(), ticks=st.integers(1, 4))
def test_afo_kernel_matches_the_numpy_update(seed: int, m: int, n_fourier: int, nonfinite: bool, ticks: int) -> None:
    rng = np.random.default_rng(seed)
    new, old = afo_pair(rng, m, n_fourier)
    rho, dt = rng.choice([0.0, 1.0, rng.uniform()]), rng.uniform(1e-4, 1e-2)
    for k in range(ticks):
        x = rng.normal(scale=0.1, size=m)
        if nonfinite and k == ticks - 1:
            poison(rng, x, new.phi)
            old.phi[:] = new.phi
        assert_matches(new.update(x, rho, dt), old.update(x, rho, dt), f"Omega at tick {k}")
        for name in ("theta", "phi", "x_hat", "error", "alpha", "beta"):
            assert_matches(getattr(new, name), getattr(old, name), f"{name} at tick {k}")


def test_afo_frequency_is_the_minimum_and_prediction_is_eq_27() -> None:
    rng = np.random.default_rng(5)
    new, old = afo_pair(rng, 3, 2)
    out_new, out_old = np.zeros(3), np.zeros(3)
    assert_matches(new.predict_into(out_new), old.predict_into(out_old), "x_hat")
    assert new.frequency == min(new.phi.tolist())


# --- periodic DMP, forcing target, RLS ----------------------------------------------------------


def dmp_pair(rng: np.random.Generator, m: int, n: int) -> tuple[PeriodicDMP, NumpyPeriodicDMP]:
    alpha_z, beta_z, h = rng.uniform(5.0, 40.0), rng.uniform(1.0, 10.0), rng.uniform(0.5, 3.0 * n)
    new, old = PeriodicDMP(m, n, alpha_z, beta_z, h), NumpyPeriodicDMP(m, n, alpha_z, beta_z, h)
    weights = rng.normal(scale=50.0, size=(n, m))
    goal, x, z = rng.normal(size=m), rng.normal(size=m), rng.normal(size=m)
    s = rng.uniform(0.0, 2.0 * math.pi)
    for o in (new, old):
        o.weights = weights
        o.goal[:] = goal
        o.x[:] = x
        o.z[:] = z
        o.s = s
    return new, old


def assert_dmps_match(new: PeriodicDMP, old: NumpyPeriodicDMP, when: str) -> None:
    for name in ("x", "dx", "ddx", "z", "psi", "weights"):
        assert_matches(getattr(new, name), getattr(old, name), f"{name} {when}")
    assert_matches(new.s, old.s, f"s {when}")


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), n=st.integers(1, 40), nonfinite=st.booleans(),
       ticks=st.integers(1, 4))
def test_periodic_dmp_step_kernel_matches_the_numpy_step(seed: int, m: int, n: int, nonfinite: bool,
                                                         ticks: int) -> None:
    rng = np.random.default_rng(seed)
    new, old = dmp_pair(rng, m, n)
    Omega, dt = rng.uniform(0.1, 50.0), rng.uniform(1e-4, 1e-2)
    if nonfinite:
        choice = rng.integers(3)
        if choice == 0:
            Omega = float(rng.choice(NONFINITE))
        else:
            target = (new.weights, new.goal)[choice - 1]
            target.flat[rng.integers(target.size)] = rng.choice(NONFINITE)
            old.weights[:] = new.weights  # in place: assigning validates finiteness
            old.goal[:] = new.goal
    for k in range(ticks):
        out = new.step(Omega, dt)
        expected = old.step(Omega, dt)
        for a, b, name in zip(out, expected, ("x_d", "dx_d", "ddx_d"), strict=True):
            assert_matches(a, b, f"{name} at tick {k}")
        assert_dmps_match(new, old, f"at tick {k}")


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), nonfinite=st.booleans())
def test_forcing_target_kernel_matches_numpy(seed: int, m: int, nonfinite: bool) -> None:
    rng = np.random.default_rng(seed)
    new, old = dmp_pair(rng, m, 5)
    x, dx, ddx = rng.normal(size=m), rng.normal(size=m), rng.normal(size=m)
    Omega = rng.uniform(0.1, 50.0)
    if nonfinite:
        poison(rng, x, dx, ddx)
    assert_matches(new.forcing_target_into(np.zeros(m), x, dx, ddx, Omega),
                   old.forcing_target_into(np.zeros(m), x, dx, ddx, Omega), "gamma_d")


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), n=st.integers(1, 40), nonfinite=st.booleans())
def test_rls_kernel_matches_the_numpy_update(seed: int, m: int, n: int, nonfinite: bool) -> None:
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, m))
    new, old = RecursiveLeastSquares(w.copy(), rng.uniform(0.9, 1.0)), NumpyRLS(w.copy(), 0.9995)
    old.forgetting = new.forgetting
    P = rng.uniform(1e-3, 10.0, size=(n, m))
    new.P[:] = P
    old.P[:] = P
    for k in range(3):
        psi, gamma_d, rho = np.exp(rng.uniform(-2.5, 2.5, n)), rng.normal(scale=20.0, size=m), rng.uniform()
        if nonfinite and k == 1:
            poison(rng, psi, gamma_d)
        new.update(psi, gamma_d, rho)
        old.update(psi, gamma_d, rho)
        assert_matches(new.P, old.P, f"P at update {k}")
        assert_matches(new.weights, old.weights, f"weights at update {k}")


def test_rls_updates_a_non_contiguous_view_in_place() -> None:
    dmp = PeriodicDMP(2, 4)
    rls = RecursiveLeastSquares(dmp.weights, forgetting=1.0)
    rls.update(np.ones(4), np.array([1.0, -2.0]), 0.0)
    assert not dmp.weights.flags.c_contiguous
    np.testing.assert_allclose(dmp.weights, [[0.5, -1.0]] * 4)
    np.testing.assert_array_equal(dmp.forcing._w[:, -1], 1.0)  # the column of ones is untouched


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 4), nonfinite=st.booleans(), ticks=st.integers(1, 5))
def test_the_fused_learning_step_matches_afo_dmp_target_and_rls_in_numpy(seed: int, m: int, nonfinite: bool,
                                                                          ticks: int) -> None:
    rng = np.random.default_rng(seed)
    n = 30
    dmp, odmp = dmp_pair(rng, m, n)
    afo, oafo = afo_pair(rng, m, 1)
    rls, orls = RecursiveLeastSquares(dmp.weights), NumpyRLS(odmp.weights)
    learn = PeriodicLearningStep(dmp, afo, rls)
    gamma_d = np.zeros(m)
    rho, dt = rng.choice([0.0, rng.uniform()]), 1e-3
    for k in range(ticks):
        x, dx, ddx = rng.normal(scale=0.1, size=m), rng.normal(size=m), rng.normal(scale=10.0, size=m)
        if nonfinite and k == ticks - 1:
            poison(rng, x, dx, ddx)
        Omega = oafo.update(x, rho, dt)
        odmp.step(Omega, dt)
        odmp.forcing_target_into(gamma_d, x, dx, ddx, Omega)
        orls.update(odmp.psi, gamma_d, rho)
        assert_matches(learn(x, dx, ddx, rho, dt), Omega, f"Omega at tick {k}")
        assert_matches(learn.gamma_d, gamma_d, f"gamma_d at tick {k}")
        assert_dmps_match(dmp, odmp, f"at tick {k}")
        assert_matches(rls.P, orls.P, f"P at tick {k}")
        for name in ("theta", "phi", "alpha", "beta"):
            assert_matches(getattr(afo, name), getattr(oafo, name), f"{name} at tick {k}")


def test_the_learning_step_refuses_an_rls_on_other_weights() -> None:
    dmp = PeriodicDMP(2)
    with pytest.raises(ConfigError):
        PeriodicLearningStep(dmp, AdaptiveFrequencyOscillators(2, 5.0), RecursiveLeastSquares(np.zeros((30, 2))))
    with pytest.raises(ConfigError):
        PeriodicLearningStep(dmp, AdaptiveFrequencyOscillators(3, 5.0), RecursiveLeastSquares(dmp.weights))


def test_the_learning_step_learns_a_demonstrated_rhythm() -> None:
    """Property (as ``test_rls.py`` checks the four calls): fed a 0.8 Hz motion, the fused step locks
    Ω onto it and its DMP reproduces the demonstrated amplitude (98.6 % with ``h = 75``)."""
    omega, dt = 2.0 * np.pi * 0.8, 1e-3
    s = omega * dt * np.arange(25_000)[:, None] + np.array([0.0, 1.0])
    x, dx, ddx = 0.1 * np.sin(s), 0.1 * omega * np.cos(s), -0.1 * omega**2 * np.sin(s)
    dmp = PeriodicDMP(2, h=75.0)
    afo = AdaptiveFrequencyOscillators(2, 0.95 * omega)
    learn = PeriodicLearningStep(dmp, afo, RecursiveLeastSquares(dmp.weights))
    for k in range(len(x)):
        Omega = learn(x[k], dx[k], ddx[k], 0.0, dt)
    assert Omega == afo.frequency == pytest.approx(omega, rel=1e-3)
    _, xr = dmp.rollout(omega, dt, 8.0)
    cycle = xr[-round(2.0 * np.pi / omega / dt) :]
    np.testing.assert_allclose(np.ptp(cycle, axis=0) / 0.2, 0.986, atol=0.01)


# --- Cartesian DMP --------------------------------------------------------------------------------


def cartesian_pair(rng: np.random.Generator, n: int) -> tuple[CartesianDMP, NumpyCartesianDMP]:
    args = (rng.normal(scale=200.0, size=(n, 6)), rng.uniform(0.2, 5.0), rng.normal(scale=0.3, size=3),
            rng.normal(scale=0.3, size=3), unit(rng.normal(size=4)), unit(rng.normal(size=4)),
            rng.uniform(5.0, 40.0))
    new, old = CartesianDMP(*args), NumpyCartesianDMP(*args)
    p, q, z = rng.normal(scale=0.3, size=3), unit(rng.normal(size=4)), rng.normal(scale=0.5, size=6)
    x = rng.uniform(0.0, 1.0)
    for o in (new, old):
        o.p[:] = p
        o.q[:] = q
        o.system.z[:] = z
        o.system.x = x
    return new, old


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), nonfinite=st.booleans(), ticks=st.integers(1, 4))
def test_cartesian_dmp_step_kernel_matches_the_numpy_step(seed: int, n: int, nonfinite: bool, ticks: int) -> None:
    rng = np.random.default_rng(seed)
    new, old = cartesian_pair(rng, n)
    dt = rng.uniform(1e-4, 1e-2)
    if nonfinite:
        target = rng.integers(4)
        if target == 0:
            poison(rng, new.goal_p)
            old.goal_p[:] = new.goal_p
        elif target == 1:
            poison(rng, new.system.z)
            old.system.z[:] = new.system.z
        elif target == 2:
            poison(rng, new.weights)
            old.weights[:] = new.weights
        else:
            poison(rng, new.goal_q)
            old.goal_q[:] = new.goal_q
    for k in range(ticks):
        out, expected = new.step(dt), old.step(dt)
        for a, b, name in zip(out, expected, ("p", "q", "v", "omega"), strict=True):
            assert_matches(a, b, f"{name} at tick {k}")
        for name in ("z", "acceleration", "psi"):
            assert_matches(getattr(new.system, name), getattr(old.system, name), f"{name} at tick {k}")
        assert_matches(new.system.x, old.system.x, f"phase at tick {k}")
        assert new.system.t == old.system.t


def test_the_cartesian_buffer_holds_the_transformation_system_state() -> None:
    rng = np.random.default_rng(2)
    dmp, _ = cartesian_pair(rng, 7)
    o = cartesian_offsets(7)
    assert [name for name, _ in CARTESIAN_LAYOUT] == [k for k in o if k != "end"]
    for name in ("z", "velocity", "acceleration", "psi", "centers", "widths"):
        assert np.shares_memory(getattr(dmp.system, name), dmp._buf), name
    dmp.goal_p = np.array([0.1, 0.2, 0.3])  # assignment copies into the packed buffer
    np.testing.assert_array_equal(dmp._buf[o["goal_p"]], [0.1, 0.2, 0.3])


def test_deep_copies_keep_their_views_on_their_own_buffers() -> None:
    rng = np.random.default_rng(4)
    cart, _ = cartesian_pair(rng, 5)
    twin = copy.deepcopy(cart)
    twin.step(1e-3)
    assert not np.array_equal(twin.p, cart.p)
    assert np.shares_memory(twin.system.z, twin._buf) and not np.shares_memory(twin._buf, cart._buf)
    dmp, _ = dmp_pair(rng, 2, 6)
    afo, _ = afo_pair(rng, 2, 1)
    for obj, step in ((dmp, lambda o: o.step(3.0, 1e-3)), (afo, lambda o: o.update(np.ones(2), 0.0, 1e-3))):
        twin = copy.deepcopy(obj)
        before = copy.deepcopy(obj)
        step(twin)
        for name in obj._VIEWS:
            np.testing.assert_array_equal(getattr(obj, name), getattr(before, name))  # the original is untouched
        assert any(not np.array_equal(getattr(twin, name), getattr(obj, name)) for name in obj._VIEWS)
