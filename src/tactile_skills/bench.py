"""``tactile bench``: what one control tick costs, measured in one process.

Three figures, on the contact scene of the press demo (``data/scenes/press_box.yaml``, the tool
resting on the box with 10 N):

* ``mj_step_us`` — one ``mujoco.mj_step`` alone (median), the physics floor;
* ``tick_us[controller]`` — the user code of one tick, ``robot.read()`` (state and model
  terms J, M, Λ, Coriolis, wrench estimate) plus ``controller.torque()``, median and p99 over
  ``n`` ticks; ``safety_us`` and ``loop_us`` (read + controller + safety + recording, i.e.
  everything but the physics) are reported beside it, and ``write_us``: ``robot.write()``,
  the physics step plus the robot-side sensor models that run after it (with a model-based
  sensing profile, the robot's own inverse dynamics, :mod:`tactile_skills.robot.sensing`);
* ``realtime_factor[controller]`` — simulated seconds per wall second of the whole loop
  (physics, controller, safety, recording) running the press demo in contact;
* ``read_us[controller]`` — the ``robot.read()`` part of ``tick_us`` (median, p99);
* ``textbook_us`` — a peer measured in the same run: the textbook numpy operational-space
  impedance law (:class:`TextbookImpedance`, the way mjctrl-style demos write it), reading the
  same MuJoCo Panda itself, median and p99;
* ``franka_map_us`` — :meth:`~tactile_skills.robot.franka.FrankaStateMap.fill`, the Franka
  backend's per-tick state mapping, on a synthetic libfranka state and model whose attributes
  and model calls return stored Python lists (pylibfranka builds them anew each tick, so this
  is our part of the mapping alone; ``benchmarks/franka_tick.py`` measures the whole tick
  against franky-sim);
* the motion primitives' steps and their peer libraries (:mod:`tactile_skills.motion.bench`);
* ``ratios`` — the figures the targets are written in, from this run only: each tick against
  the textbook law and against ``mj_step``, ``read()`` against ``mj_step`` and as a share of the
  tick, the safety layer's median (µs), and the motion steps against their peers (``None``
  where a peer is not installed);
* ``compile_s`` — the one-time cost of the compiled kernels (:mod:`tactile_skills.jit`) in a
  fresh process: ``import_numba``, ``cold`` (an empty cache: compiling) and ``cached`` (the same
  cache again: loading), in seconds, and ``cold_by_module``: the cold compile per kernel module.

Controllers and extra micro-benchmarks register themselves in :data:`TICK_CASES` and
:data:`EXTRA_BENCHES` so later modules add keys without editing this file's logic.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tactile_skills import loop
from tactile_skills.control.base import Controller
from tactile_skills.control.csf import CSFConfig, CSFController, CSFPart
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.control.ufic import seed_controller
from tactile_skills.data import data_path
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.log.recorder import Recorder
from tactile_skills.motion.bench import bench_motion
from tactile_skills.robot.safety import SafetyLayer
from tactile_skills.robot.state import N_JOINTS
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.skills.press import PressSkill


@dataclass(frozen=True)
class TickCase:
    """A controller to benchmark and how to set its reference on the contact scene.

    Attributes:
        make: builds a fresh controller.
        prepare: adjusts the hold reference in contact (e.g. a desired force for force laws).
    """

    make: Callable[[], Controller]
    prepare: Callable[[Reference], None] = lambda ref: None


def _press_reference(ref: Reference) -> None:
    ref.wrench_ff[2] = -10.0


def _force_reference(ref: Reference) -> None:
    ref.wrench_d[2] = 10.0
    ref.p_contact = ref.p_d


def _slide_reference(ref: Reference) -> None:
    ref.twist_d[0] = 0.03
    ref.wrench_ff[2] = -10.0
    ref.wrench_d[2] = 7.0


def _csf() -> Controller:
    return CSFController(CSFConfig(rotation=CSFPart(follow=False, stiffness=60.0, max_lag=0.05)))


TICK_CASES: dict[str, TickCase] = {
    "impedance": TickCase(CartesianImpedance, _press_reference),
    "ufic": TickCase(lambda: seed_controller("adaptive_ufic"), _force_reference),
    "csf": TickCase(_csf, _slide_reference),
}
#: Extra benchmarks: name -> function returning a JSON-able dict merged into the result.
EXTRA_BENCHES: dict[str, Callable[[int], dict[str, Any]]] = {"motion primitives": bench_motion}


def _stats(samples_ns: np.ndarray) -> dict[str, float]:
    us = samples_ns / 1e3
    return {"median": round(float(np.median(us)), 2), "p99": round(float(np.percentile(us, 99)), 2)}


def _press_demo(press_time: float) -> tuple[MujocoRobot, PressSkill]:
    scene = Scene.from_config(SceneConfig.from_yaml(data_path("scenes", "press_box.yaml")))
    box = scene.config.fixture("box")
    top = np.array([box.pos[0], box.pos[1], box.pos[2] + box.size[2]])  # type: ignore[attr-defined]
    return MujocoRobot(scene), PressSkill(top + np.array([0.0, 0.0, 0.01]), force=10.0, press_time=press_time,
                                          measure_window=press_time)


def contact_robot(settle: float = 0.3) -> tuple[MujocoRobot, Reference]:
    """The press scene after ``settle`` s of pressing the box with 10 N, and the reference then."""
    robot, skill = _press_demo(press_time=settle + 1.0)
    controller = CartesianImpedance()
    safety = SafetyLayer()
    state = robot.read()
    gen = skill.run(state)
    ref = next(gen)
    t_press = None
    while t_press is None or state.t < t_press + settle:
        tau, _ = safety.check(state, controller.torque(state, ref))
        robot.write(tau)
        state = robot.read()
        ref = gen.send(state)
        if t_press is None and ref.phase == "press":
            t_press = state.t
    gen.close()
    return robot, ref.copy()


def bench_mj_step(robot: MujocoRobot, n: int) -> float:
    d = mujoco.MjData(robot.model)
    mujoco.mj_copyData(d, robot.model, robot.data)
    samples = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        mujoco.mj_step(robot.model, d)
        samples[i] = clock() - t0
    return round(float(np.median(samples)) / 1e3, 2)


class TextbookImpedance:
    """The peer law: textbook numpy operational-space impedance control of the Panda's TCP.

    Written the way mjctrl-style demos write it, reading MuJoCo itself each tick::

        Λ = (J M⁻¹ Jᵀ)⁻¹,   τ = Jᵀ Λ (K e − D ẋ) + (I − Jᵀ J̄ᵀ) τ₀ + c(q, q̇),   J̄ = M⁻¹ Jᵀ Λ

    with ``e = [p_d − p; 2 log(q_d q̄)]``, ``ẋ = J q̇``, acceleration-level gains ``K`` and
    ``D = 2 ξ √K``, the posture task ``τ₀ = k_n (q_n − q) − 2 √k_n q̇`` and numpy's
    ``linalg.inv`` for both inverses (``pinv`` near a singularity). Gravity is compensated by
    the plant, as for our laws. Only the benchmark uses it.
    """

    def __init__(self, robot: MujocoRobot, ref: Reference, stiffness: float = 500.0, stiffness_rot: float = 250.0,
                 damping_ratio: float = 1.0) -> None:
        self.model, self.data, self.site = robot.model, robot.data, robot.scene.tcp_site
        self.p_d, self.quat_d, self.q_null = ref.p_d.copy(), ref.quat_d.copy(), ref.q_null.copy()
        self.kp = np.array([stiffness] * 3 + [stiffness_rot] * 3)
        self.kd = 2.0 * damping_ratio * np.sqrt(self.kp)
        self.kn = float(ref.nullspace_stiffness)
        nv = self.model.nv
        self.jac = np.zeros((6, nv))
        self.M_full = np.zeros((nv, nv))
        self.quat = np.zeros(4)
        self.quat_conj = np.zeros(4)
        self.quat_err = np.zeros(4)
        self.eye = np.eye(N_JOINTS)

    def torque(self) -> FloatArray:
        m, d, n = self.model, self.data, N_JOINTS
        mujoco.mj_jacSite(m, d, self.jac[:3], self.jac[3:], self.site)
        J = self.jac[:, :n]
        mujoco.mj_fullM(m, d, self.M_full)
        M_inv = np.linalg.inv(self.M_full[:n, :n])
        Lambda_inv = J @ M_inv @ J.T
        if abs(np.linalg.det(Lambda_inv)) >= 1e-2:
            Lambda = np.linalg.inv(Lambda_inv)
        else:
            Lambda = np.linalg.pinv(Lambda_inv, rcond=1e-2)
        q, dq = d.qpos[:n], d.qvel[:n]
        e = np.zeros(6)
        e[:3] = self.p_d - d.site_xpos[self.site]
        mujoco.mju_mat2Quat(self.quat, d.site_xmat[self.site])
        mujoco.mju_negQuat(self.quat_conj, self.quat)
        mujoco.mju_mulQuat(self.quat_err, self.quat_d, self.quat_conj)
        mujoco.mju_quat2Vel(e[3:], self.quat_err, 1.0)
        tau = J.T @ Lambda @ (self.kp * e - self.kd * (J @ dq))
        Jbar = M_inv @ J.T @ Lambda
        tau0 = self.kn * (self.q_null - q) - 2.0 * math.sqrt(self.kn) * dq
        tau += (self.eye - J.T @ Jbar.T) @ tau0
        tau += d.qfrc_bias[:n] - d.qfrc_gravcomp[:n]
        return tau


def bench_textbook(n: int) -> dict[str, float]:
    """The textbook law holding the contact pose of the press scene: its own reads and law per tick."""
    robot, ref = contact_robot()
    peer = TextbookImpedance(robot, ref)
    samples = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        tau = peer.torque()
        samples[i] = clock() - t0
        robot.write(tau)
    return _stats(samples)


#: Builds every compiled kernel (run in a fresh process by :func:`bench_compile`).
_COMPILE_SCRIPT = """
import json, time
t0 = time.perf_counter()
import numba  # noqa: F401
t1 = time.perf_counter()
from tactile_skills.bench import build_kernels
from tactile_skills.jit import COMPILE_SECONDS
t2 = time.perf_counter()
build_kernels()
print(json.dumps([t1 - t0, time.perf_counter() - t2, COMPILE_SECONDS]))
"""


def build_kernels() -> None:
    """Compile (or load) every kernel: one of each controller, the safety layer, both backends'
    state mappings and the motion primitives' steps."""
    from tactile_skills.motion import kernels as motion_kernels
    from tactile_skills.robot import state_kernels

    for case in TICK_CASES.values():
        case.make()
    SafetyLayer()
    state_kernels.mujoco_read_kernel()
    state_kernels.franka_fill_kernel()
    for build in (motion_kernels.afo_kernel, motion_kernels.periodic_dmp_kernels, motion_kernels.rls_kernel,
                  motion_kernels.periodic_learning_kernel, motion_kernels.cartesian_dmp_kernel):
        build()


def bench_compile() -> dict[str, Any]:
    """One-time kernel cost in fresh processes: numba's import, then building every kernel with an
    empty cache (``cold``: compiling) and again with that cache (``cached``: loading)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [json.loads(subprocess.run([sys.executable, "-c", _COMPILE_SCRIPT], env=env, check=True,
                                          capture_output=True, text=True).stdout.splitlines()[-1])
                for _ in range(2)]
    by_module: dict[str, float] = {}
    for name, seconds in runs[0][2].items():
        module = name.split(".<locals>")[0].rsplit(".", 1)[0]
        by_module[module] = round(by_module.get(module, 0.0) + seconds, 3)
    return {"import_numba": round(runs[0][0], 3), "cold": round(runs[0][1], 3), "cached": round(runs[1][1], 3),
            "cold_by_module": by_module}


def _synthetic_franka() -> tuple[Any, Any]:
    """A libfranka-like state and model of a Panda pose: lists, column-major matrices."""
    rng = np.random.default_rng(0)
    n = N_JOINTS
    T = np.eye(4)
    mujoco.mju_quat2Mat(T[:3, :3].reshape(-1), np.array([0.0, 1.0, 0.0, 0.0]))
    T[:3, 3] = [0.45, 0.0, 0.3]
    A = rng.normal(scale=0.4, size=(n, n))
    J, M, C = rng.normal(scale=0.5, size=(6, n)), A @ A.T + 0.1 * np.eye(n), rng.normal(size=n)
    flat = {"J": J.flatten(order="F").tolist(), "M": M.flatten(order="F").tolist(), "C": C.tolist()}
    state = types.SimpleNamespace(
        q=rng.uniform(-1.0, 1.0, n).tolist(), dq=rng.normal(scale=0.1, size=n).tolist(),
        tau_ext_hat_filtered=rng.normal(size=n).tolist(), O_F_ext_hat_K=rng.normal(size=6).tolist(),
        K_F_ext_hat_K=rng.normal(size=6).tolist(), O_T_EE=T.flatten(order="F").tolist(),
        time=types.SimpleNamespace(to_sec=lambda: 1.0))
    model = types.SimpleNamespace(zero_jacobian=lambda s: flat["J"], mass=lambda s: flat["M"],
                                  coriolis=lambda s: flat["C"])
    return state, model


def bench_franka_map(n: int) -> dict[str, float]:
    """:meth:`FrankaStateMap.fill` per tick on :func:`_synthetic_franka` (no libfranka needed)."""
    from tactile_skills.robot.franka import FrankaStateMap

    mapping = FrankaStateMap()
    state, model = _synthetic_franka()
    samples = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        mapping.fill(state, model)
        samples[i] = clock() - t0
    return _stats(samples)


def _ratio(a: dict[str, float] | None, b: dict[str, float] | None) -> float | None:
    """``a / b`` of two medians, or ``None`` when one is missing."""
    return None if a is None or b is None else round(a["median"] / b["median"], 3)


def _ratios(out: dict[str, Any]) -> dict[str, float | None]:
    """The target ratios of this run (medians)."""
    tick = {name: stats["median"] for name, stats in out["tick_us"].items()}
    ratios: dict[str, float | None] = {f"{name}_tick/mj_step": round(t / out["mj_step_us"], 3)
                                       for name, t in tick.items()}
    ratios["impedance_tick/textbook"] = round(tick["impedance"] / out["textbook_us"]["median"], 3)
    ratios["impedance_read/mj_step"] = round(out["read_us"]["impedance"]["median"] / out["mj_step_us"], 3)
    ratios["impedance_read/tick"] = round(out["read_us"]["impedance"]["median"] / tick["impedance"], 3)
    ratios["safety_median_us"] = out["safety_us"]["impedance"]["median"]
    peers = out.get("motion_peers", {})
    if "periodic_learning_step_us" in out:
        ratios["periodic_learning_step/pydmps_rhythmic_step"] = _ratio(out["periodic_learning_step_us"],
                                                                       peers.get("pydmps_rhythmic_step_us"))
    if "cartesian_dmp_step_us" in out:
        ratios["cartesian_dmp_step/movement_primitives_step"] = _ratio(
            out["cartesian_dmp_step_us"], peers.get("movement_primitives_cartesian_step_us"))
    return ratios


def bench_tick(case: TickCase, n: int) -> dict[str, Any]:
    robot, ref = contact_robot()
    case.prepare(ref)
    controller = case.make()
    safety = SafetyLayer()
    recorder = Recorder(controller.signal_names, capacity=n + 8)
    state = robot.read()
    controller.reset(state)
    safety.reset(state.tau_cmd)
    tick = np.empty(n, dtype=np.int64)
    read = np.empty(n, dtype=np.int64)
    safe = np.empty(n, dtype=np.int64)
    user = np.empty(n, dtype=np.int64)
    write = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        state = robot.read()
        read[i] = clock() - t0
        tau = controller.torque(state, ref)
        t1 = clock()
        out, _ = safety.check(state, tau)
        t2 = clock()
        recorder.record(state, ref, tau, out, controller.signals)
        t3 = clock()
        robot.write(out)
        write[i] = clock() - t3
        tick[i] = t1 - t0
        safe[i] = t2 - t1
        user[i] = t3 - t0
    return {"tick": _stats(tick), "read": _stats(read), "safety": _stats(safe), "loop": _stats(user),
            "write": _stats(write)}


def bench_realtime(case: TickCase, duration: float) -> float:
    """Simulated seconds per wall second of the press demo (approach, contact, 10 N press)."""
    robot, skill = _press_demo(press_time=duration)
    result = loop.run(robot, skill, case.make(), max_duration=duration + 10.0)
    return round(result.realtime_factor, 2)


def run_bench(n: int = 10000, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """All benchmarks; the shape of ``tactile bench --json``'s last line."""
    say = progress or (lambda msg: None)
    say("mj_step")
    robot, _ = contact_robot()
    out: dict[str, Any] = {"mj_step_us": bench_mj_step(robot, n), "tick_us": {}, "safety_us": {}, "loop_us": {},
                           "write_us": {}, "read_us": {}, "realtime_factor": {}, "ticks": n}
    say("textbook law")
    out["textbook_us"] = bench_textbook(n)
    for name, case in TICK_CASES.items():
        say(f"tick: {name}")
        ticks = bench_tick(case, n)
        out["tick_us"][name] = ticks["tick"]
        out["safety_us"][name] = ticks["safety"]
        out["loop_us"][name] = ticks["loop"]
        out["write_us"][name] = ticks["write"]
        out["read_us"][name] = ticks["read"]
        say(f"realtime factor: {name}")
        out["realtime_factor"][name] = bench_realtime(case, 3.0)
    say("franka state mapping")
    out["franka_map_us"] = bench_franka_map(n)
    for name, fn in EXTRA_BENCHES.items():
        say(name)
        out.update(fn(n))
    out["ratios"] = _ratios(out)
    say("compile cost")
    out["compile_s"] = bench_compile()
    return out
