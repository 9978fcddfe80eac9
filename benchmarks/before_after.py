"""Before and after the state-mapping and motion kernels, measured in one process, interleaved.

Usage: ``python benchmarks/before_after.py [ticks]`` (default 10000 per figure). "Before" is the
numpy form each kernel replaced, kept as the test oracle (``tests/state_oracles.py``,
``tests/motion_oracles.py``); "after" is the package's code. Each pair is measured in alternating
blocks of ``ticks / 10`` so that the machine's speed, which drifts by up to 2× over an hour,
affects both alike; the ratios are what carry over. Printed as one JSON object:

* ``mj_step_us``, ``textbook_us``: the physics floor and the textbook numpy impedance law (the
  peer of ``tactile bench``) in this run;
* ``read_us``, ``impedance_tick_us`` (read + the impedance law, as ``tactile bench``'s tick):
  the MuJoCo backend on the press scene in contact, ``write()`` between ticks, untimed;
* ``franka_map_us``: the Franka backend's mapping of a synthetic libfranka state (lists);
* ``periodic_learning_step_us``: AFO + periodic DMP + RLS, 3 dimensions, N = 30 (after: the fused
  kernel; ``after_calls``: the four calls, one kernel each);
* ``cartesian_dmp_step_us``: one Cartesian DMP step, N = 30;
* ``ratios``: after/before of each, and the impedance tick against the textbook law and ``mj_step``.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from motion_oracles import NumpyAFO, NumpyCartesianDMP, NumpyPeriodicDMP, NumpyRLS
from state_oracles import NumpyFrankaMap, NumpyMujocoRead
from tactile_skills.bench import (
    TICK_CASES,
    _synthetic_franka,
    bench_mj_step,
    bench_textbook,
    contact_robot,
)
from tactile_skills.motion.bench import DT, _cartesian_demo, _periodic_demo
from tactile_skills.motion.cartesian_dmp import CartesianDMP
from tactile_skills.motion.oscillators import AdaptiveFrequencyOscillators
from tactile_skills.motion.periodic_dmp import PeriodicDMP, PeriodicLearningStep
from tactile_skills.motion.rls import RecursiveLeastSquares
from tactile_skills.robot.franka import FrankaStateMap

Tick = Callable[[], int]
BLOCKS = 10
clock = time.perf_counter_ns


def stats(ns: list[int]) -> dict[str, float]:
    us = np.asarray(ns[len(ns) // 20:], dtype=float) / 1e3  # the first 5 % warm up
    return {"median": round(float(np.median(us)), 2), "p99": round(float(np.percentile(us, 99)), 2)}


def interleaved(cases: dict[str, Tick], n: int) -> dict[str, dict[str, float]]:
    """Each case's per-tick ns, measured in alternating blocks of ``n / BLOCKS`` ticks."""
    samples: dict[str, list[int]] = {name: [] for name in cases}
    for _ in range(BLOCKS):
        for name, tick in cases.items():
            samples[name].extend(tick() for _ in range(n // BLOCKS))
    return {name: stats(ns) for name, ns in samples.items()}


def mujoco_ticks(numpy_read: bool) -> tuple[Tick, Tick]:
    """``read()`` alone and read + impedance law, on the press scene in contact (write untimed)."""
    robot, ref = contact_robot()
    TICK_CASES["impedance"].prepare(ref)
    controller = TICK_CASES["impedance"].make()
    read = NumpyMujocoRead(robot).read if numpy_read else robot.read
    controller.reset(read())
    last = {"read": 0}

    def tick() -> int:
        t0 = clock()
        state = read()
        t1 = clock()
        tau = controller.torque(state, ref)
        t2 = clock()
        robot.write(tau)
        last["read"] = t1 - t0
        return t2 - t0

    return tick, lambda: last["read"]


def periodic_ticks() -> dict[str, Tick]:
    x, dx, ddx = _periodic_demo(200_000)
    k = {"before": 0, "after": 0, "after_calls": 0}
    odmp, oafo = NumpyPeriodicDMP(3), NumpyAFO(3, 0.8 * 2.0 * np.pi)
    orls, gamma_o = NumpyRLS(odmp.weights), np.zeros(3)
    dmp, afo = PeriodicDMP(3), AdaptiveFrequencyOscillators(3, 0.8 * 2.0 * np.pi)
    learn = PeriodicLearningStep(dmp, afo, RecursiveLeastSquares(dmp.weights))
    dmp2, afo2 = PeriodicDMP(3), AdaptiveFrequencyOscillators(3, 0.8 * 2.0 * np.pi)
    rls2, gamma2 = RecursiveLeastSquares(dmp2.weights), np.zeros(3)

    def four_calls(key: str, afo: Any, dmp: Any, rls: Any, gamma: np.ndarray) -> Tick:
        """The step as the learner makes it: oscillator, DMP, forcing target, RLS."""

        def tick() -> int:
            i = k[key] = (k[key] + 1) % len(x)
            t0 = clock()
            Omega = afo.update(x[i], 0.0, DT)
            dmp.step(Omega, DT)
            dmp.forcing_target_into(gamma, x[i], dx[i], ddx[i], Omega)
            rls.update(dmp.psi, gamma, 0.0)
            return clock() - t0

        return tick

    def after() -> int:
        i = k["after"] = (k["after"] + 1) % len(x)
        t0 = clock()
        learn(x[i], dx[i], ddx[i], 0.0, DT)
        return clock() - t0

    before = four_calls("before", oafo, odmp, orls, gamma_o)
    after_calls = four_calls("after_calls", afo2, dmp2, rls2, gamma2)
    return {"before": before, "after": after, "after_calls": after_calls}


def cartesian_ticks() -> dict[str, Tick]:
    new = CartesianDMP.fit(*_cartesian_demo())
    d = new.to_dict()
    old = NumpyCartesianDMP(d["weights"], d["tau"], d["start_p"], d["goal_p"], d["start_q"], d["goal_q"],
                            d["alpha_z"], d["beta_z"], d["alpha_x"])

    def ticker(dmp: Any) -> Tick:
        def tick() -> int:
            if dmp.done:
                dmp.reset()
            t0 = clock()
            dmp.step(DT)
            return clock() - t0
        return tick

    return {"before": ticker(old), "after": ticker(new)}


def franka_ticks() -> dict[str, Tick]:
    state, model = _synthetic_franka()

    def ticker(mapping: Any) -> Tick:
        def tick() -> int:
            t0 = clock()
            mapping.fill(state, model)
            return clock() - t0
        return tick

    return {"before": ticker(NumpyFrankaMap()), "after": ticker(FrankaStateMap())}


def ratio(a: dict[str, float], b: dict[str, float]) -> float:
    return round(a["median"] / b["median"], 3)


def main(n: int) -> dict[str, Any]:
    robot, _ = contact_robot()
    out: dict[str, Any] = {"ticks": n, "mj_step_us": bench_mj_step(robot, n), "textbook_us": bench_textbook(n)}
    before_tick, before_read = mujoco_ticks(numpy_read=True)
    after_tick, after_read = mujoco_ticks(numpy_read=False)
    reads: dict[str, list[int]] = {"before": [], "after": []}

    def recording(tick: Tick, read: Tick, name: str) -> Tick:
        def run() -> int:
            ns = tick()
            reads[name].append(read())
            return ns
        return run

    out["impedance_tick_us"] = interleaved({"before": recording(before_tick, before_read, "before"),
                                            "after": recording(after_tick, after_read, "after")}, n)
    out["read_us"] = {name: stats(ns) for name, ns in reads.items()}
    out["franka_map_us"] = interleaved(franka_ticks(), n)
    out["periodic_learning_step_us"] = interleaved(periodic_ticks(), n)
    out["cartesian_dmp_step_us"] = interleaved(cartesian_ticks(), n)
    tick, mj, text = out["impedance_tick_us"], {"median": out["mj_step_us"]}, out["textbook_us"]
    out["ratios"] = {
        **{f"{key}: after/before": ratio(out[key]["after"], out[key]["before"])
           for key in ("read_us", "impedance_tick_us", "franka_map_us", "periodic_learning_step_us",
                       "cartesian_dmp_step_us")},
        "periodic_learning_calls: after/before": ratio(out["periodic_learning_step_us"]["after_calls"],
                                                       out["periodic_learning_step_us"]["before"]),
        "impedance_tick/textbook: before": ratio(tick["before"], text),
        "impedance_tick/textbook: after": ratio(tick["after"], text),
        "impedance_tick/mj_step: before": ratio(tick["before"], mj),
        "impedance_tick/mj_step: after": ratio(tick["after"], mj),
    }
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 10000), indent=2))
