"""Per-step cost of the motion primitives, in microseconds (median and 99th percentile).

* ``periodic_learning_step_us``: one online-learning tick of the manipulation primitive for
  3 dimensions and N = 30 — an AFO update (seed A.1 eq. (24)–(28)), a periodic-DMP step
  (eq. (29)–(33)) at the resulting Ω and an RLS update (eq. (34)–(37)) from the measured
  sample — as the one kernel of :class:`~tactile_skills.motion.periodic_dmp.PeriodicLearningStep`;
  ``periodic_learning_calls_us`` is the same tick as the four calls ``afo.update``, ``dmp.step``,
  ``dmp.forcing_target_into``, ``rls.update`` (one kernel each);
* ``cartesian_dmp_step_us``: one :meth:`CartesianDMP.step` (N = 30), restarted when done;
* ``motion_peers``: the same steps of the peer libraries, measured in the same run when they
  are installed — ``pydmps_rhythmic_step_us`` (``pydmps.dmp_rhythmic.DMPs_rhythmic.step``, 3
  dimensions, 30 basis functions, dt = 1 ms) and ``movement_primitives_cartesian_step_us``
  (``movement_primitives.dmp.CartesianDMP.step`` fitted to the same demonstration, 30 weights per
  dimension, dt = 1 ms) — else ``None`` with the reason in ``motion_peers["missing"]``.

Each tick is timed with ``time.perf_counter_ns`` after a warm-up. ``tactile bench`` reports all.
"""

from __future__ import annotations

import importlib.util
import time
from typing import Any

import numpy as np

from tactile_skills.geometry.rotations import quat_from_rotvec
from tactile_skills.motion.cartesian_dmp import CartesianDMP
from tactile_skills.motion.oscillators import AdaptiveFrequencyOscillators
from tactile_skills.motion.periodic_dmp import PeriodicDMP, PeriodicLearningStep
from tactile_skills.motion.rls import RecursiveLeastSquares

DT = 1e-3
WARMUP = 500


def _stats(ns: np.ndarray) -> dict[str, float]:
    us = ns[WARMUP:] / 1e3
    return {"median": round(float(np.median(us)), 3), "p99": round(float(np.percentile(us, 99)), 3)}


def _periodic_demo(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    omega = 2.0 * np.pi
    t = DT * np.arange(n)
    phase = omega * t[:, None] + np.array([0.0, 0.5 * np.pi, 1.0])
    x = 0.05 * np.sin(phase)
    return x, 0.05 * omega * np.cos(phase), -(omega**2) * x


def _bench_periodic(n: int, fused: bool) -> dict[str, float]:
    x, dx, ddx = _periodic_demo(n)
    dmp = PeriodicDMP(3)
    afo = AdaptiveFrequencyOscillators(3, 0.8 * 2.0 * np.pi)
    rls = RecursiveLeastSquares(dmp.weights)
    learn = PeriodicLearningStep(dmp, afo, rls)
    gamma_d = np.zeros(3)
    rho_imp = 0.0
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        xk, dxk, ddxk = x[k], dx[k], ddx[k]
        if fused:
            start = clock()
            learn(xk, dxk, ddxk, rho_imp, DT)
        else:
            start = clock()
            Omega = afo.update(xk, rho_imp, DT)
            dmp.step(Omega, DT)
            dmp.forcing_target_into(gamma_d, xk, dxk, ddxk, Omega)
            rls.update(dmp.psi, gamma_d, rho_imp)
        ns[k] = clock() - start
    return _stats(ns)


def _cartesian_demo() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 2.0, 2001)
    s = 0.5 - 0.5 * np.cos(np.pi * t / 2.0)
    p = np.stack((0.4 + 0.1 * s, 0.05 * np.sin(np.pi * s), 0.3 - 0.08 * s), axis=1)
    q = quat_from_rotvec(np.stack((0.6 * s, 0.3 * np.sin(np.pi * s), -0.4 * s), axis=1))
    return t, p, q


def _bench_cartesian(n: int) -> dict[str, float]:
    dmp = CartesianDMP.fit(*_cartesian_demo())
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        if dmp.done:
            dmp.reset()
        start = clock()
        dmp.step(DT)
        ns[k] = clock() - start
    return _stats(ns)


def _bench_pydmps(n: int) -> dict[str, float]:
    """``DMPs_rhythmic.step`` of pydmps (3 dimensions, 30 basis functions, dt = 1 ms)."""
    from pydmps.dmp_rhythmic import DMPs_rhythmic

    x, _, _ = _periodic_demo(1000)
    dmp = DMPs_rhythmic(n_dmps=3, n_bfs=30, dt=DT)
    dmp.imitate_path(y_des=x.T)
    dmp.reset_state()
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        start = clock()
        dmp.step()
        ns[k] = clock() - start
    return _stats(ns)


def _bench_movement_primitives(n: int) -> dict[str, float]:
    """``CartesianDMP.step`` of movement_primitives fitted to the same demonstration (dt = 1 ms)."""
    from movement_primitives.dmp import CartesianDMP as PeerCartesianDMP

    t, p, q = _cartesian_demo()
    Y = np.hstack((p, q))
    dmp = PeerCartesianDMP(execution_time=float(t[-1]), dt=DT, n_weights_per_dim=30, int_dt=DT)
    dmp.imitate(t, Y)
    dmp.configure(start_y=Y[0], goal_y=Y[-1])
    y, yd = Y[0].copy(), np.zeros(6)
    ns = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        if k % (t.size - 1) == 0:
            dmp.reset()
            y, yd = Y[0].copy(), np.zeros(6)
        start = clock()
        y, yd = dmp.step(y, yd)
        ns[k] = clock() - start
    return _stats(ns)


#: The peer libraries: result key -> (import name, benchmark).
PEERS = {
    "pydmps_rhythmic_step_us": ("pydmps", _bench_pydmps),
    "movement_primitives_cartesian_step_us": ("movement_primitives", _bench_movement_primitives),
}


def bench_peers(n: int) -> dict[str, Any]:
    """Each peer's step where its library is installed, else ``None`` (``missing`` names them)."""
    out: dict[str, Any] = {"missing": {}}
    for key, (module, fn) in PEERS.items():
        if importlib.util.find_spec(module) is None:
            out[key] = None
            out["missing"][key] = f"{module} is not installed"
            continue
        try:
            out[key] = fn(n)
        except Exception as err:  # a peer's API change must not end the benchmark
            out[key] = None
            out["missing"][key] = f"{module} failed: {type(err).__name__}: {err}"
    return out


def bench_motion(n: int = 10000) -> dict[str, Any]:
    """``{"periodic_learning_step_us": {"median", "p99"}, "periodic_learning_calls_us", "cartesian_dmp_step_us",
    "motion_peers"}``."""
    n = max(int(n), WARMUP + 100)
    return {
        "periodic_learning_step_us": _bench_periodic(n, fused=True),
        "periodic_learning_calls_us": _bench_periodic(n, fused=False),
        "cartesian_dmp_step_us": _bench_cartesian(n),
        "motion_peers": bench_peers(n),
    }
