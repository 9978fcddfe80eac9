"""Seed A.2 reference experiments: peg-in-hole with four controllers, soft displacement, HRI re-contact.

Each trial builds its own scene (a Panda holding a Ø 3 mm × 20 mm peg above a block with a
20 mm deep hole, 0.1 mm clearance, 0.5 mm chamfer), runs :class:`PegInsertion` under one of
the seed's controllers, and is graded from simulator truth: the peg tip within 1 mm of the hole
bottom and at rest when the run ends (or when a safety stop ends it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.reference import SEED_STIFFNESS
from tactile_skills.control.ufic import SEED_CONTROLLERS, seed_controller
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.parallel import parallel_map
from tactile_skills.geometry.rotations import quat_from_euler, quat_multiply
from tactile_skills.log.plots import save, task_phase_plot
from tactile_skills.log.recorder import Recorder
from tactile_skills.log.report import Comparison
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits
from tactile_skills.sim.human import HandPath, SimulatedHand, waypoint_path
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.insertion import STRATEGIES, PegInsertion, TouchSearchConfig
from tactile_skills.skills.press import DOWN

HOLE_A = (0.45, 0.0, 0.13)
HOLE_B = (0.45, -0.07, 0.13)
#: Table I stiffness per controller: K_x,imp / K_x,afc, and K_x,fc with the low insertion stiffness.
STIFFNESS = {
    "impedance": tuple(SEED_STIFFNESS),
    "force": (1000.0, 1000.0, 0.0, 150.0, 150.0, 150.0),
    "force_impedance": (1000.0, 1000.0, 100.0, 150.0, 150.0, 150.0),
    "adaptive_ufic": tuple(SEED_STIFFNESS),
}
#: The seed's Franka stops at ~150 mm/s (A.2 IV); the force reflex makes the impedance run stop at the bottom.
SEED_SAFETY = SafetyLimits(tcp_speed_limit=0.15, external_force_limit=25.0)
#: Hand guiding (Exp. 3): ISO/TS 15066 hand-guiding speed, no force reflex while a person pushes.
HRI_SAFETY = SafetyLimits(tcp_speed_limit=0.25)
#: Longest a touch search may take (s): the 25 mm disc of the default search takes ~160 s to cover.
SEARCH_BUDGET = 240.0
SEED_RESULTS = {
    "impedance": "inserts after ~13 s, then a Cartesian reflex at the bottom",
    "force": "fails within 0.2 s: speed reflex (~150 mm/s)",
    "force_impedance": "short force overshoot (0.05 s), cannot close the phase loop (no end condition)",
    "adaptive_ufic": "inserts and stops at the bottom due to the low stiffness",
}


@dataclass(frozen=True)
class Trial:
    """One insertion run.

    Attributes:
        controller: one of :data:`~tactile_skills.control.ufic.SEED_CONTROLLERS`.
        estimate_error: error of the hole estimate the skill gets (m, in O), ``(3,)``.
        tilt_deg: tool orientation error about x and y of O (degrees).
        wiggle_axis: direction of the wiggle in O (unit); its first push is ``−axis``.
        duration: insertion phase length (s).
        safety: the safety limits.
        holes: positions of the hole blocks (the first is the target).
        human: a person grabs the tool and moves it to the second hole (Experiment 3).
        log: write the tick log there (MCAP), or None.
        keep_trace: return the traces for figures.
        strategy: the insertion strategy, ``seed`` or ``search``.
        search: parameters of the ``search`` strategy.
    """

    controller: str
    estimate_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tilt_deg: tuple[float, float] = (0.0, 0.0)
    wiggle_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    duration: float = 25.0
    safety: SafetyLimits = SEED_SAFETY
    holes: tuple[tuple[float, float, float], ...] = (HOLE_A,)
    human: bool = False
    log: str | None = None
    keep_trace: bool = False
    strategy: str = "seed"
    search: TouchSearchConfig = field(default_factory=TouchSearchConfig)


@dataclass
class TrialResult:
    """Grading of one trial (truth) beside what the skill measured."""

    success: bool
    time_s: float | None
    peak_force_n: float
    failure: str | None
    skill_verdict: bool
    stop_reason: str | None
    hole_reached: int | None
    touches: int = 0
    trace: dict[str, np.ndarray] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {"success": self.success, "time_s": self.time_s, "peak_force_n": round(self.peak_force_n, 3),
                "failure": self.failure, "skill_verdict": self.skill_verdict, "stop_reason": self.stop_reason,
                "touches": self.touches}


def peg_scene(holes: tuple[tuple[float, float, float], ...]) -> Scene:
    """The Panda with the peg over a table carrying one hole block (80 × 80 mm) per hole mouth.

    The convex collisions run on libccd (``physics.native_ccd: false``). With the native
    GJK/EPA and multi-contact (MuJoCo 4.0.1), the flat peg face resting on the rim of the chamfer
    in one of the 50 random starts of ``soft-displacement`` got a phantom contact with a 45°
    chamfer stave, 2.7 mm deep and horizontal; its ~45 N lateral kick tripped the 25 N force
    reflex within two ticks. libccd gives the same resting patch (43 contacts, ≤ 0.015 mm deep)
    without it (tests/test_insertion.py).
    """
    fixtures: list[dict[str, Any]] = [{"type": "table", "name": "table", "pos": [0.5, 0.0, 0.06],
                                       "size": [0.5, 0.6, 0.04]}]
    fixtures += [{"type": "hole_block", "name": f"hole{i}", "pos": list(p), "clearance": 0.0001}
                 for i, p in enumerate(holes)]
    config = {"robot": {"tool": {"type": "peg"}}, "physics": {"native_ccd": False}, "fixtures": fixtures}
    return Scene.from_config(SceneConfig.model_validate(config))


def _human_path(hole_b: np.ndarray) -> HandPath:
    """Lift the peg tip 30 mm, carry it over the second hole, lower it to 1 mm above its mouth."""

    def plan(start: np.ndarray) -> list[np.ndarray]:
        up = start + np.array([0.0, 0.0, 0.03])
        over = np.array([hole_b[0], hole_b[1], up[2]])
        return [up, over, hole_b + np.array([0.0, 0.0, 0.001])]

    return waypoint_path(plan, (1.2, 2.0, 1.5))


def run_trial(trial: Trial) -> TrialResult:
    """Run and grade one trial (module level so trials can run in worker processes)."""
    scene = peg_scene(trial.holes)
    robot = MujocoRobot(scene)
    target = np.array(trial.holes[0])
    quat = quat_multiply(quat_from_euler("xyz", [trial.tilt_deg[0], trial.tilt_deg[1], 0.0], degrees=True), DOWN)
    skill = PegInsertion(target + np.array(trial.estimate_error), duration=trial.duration,
                         stiffness=STIFFNESS[trial.controller], wiggle_axis=trial.wiggle_axis, quat=quat,
                         strategy=trial.strategy, search=trial.search)
    controller = seed_controller(trial.controller, dt=robot.dt)
    recorder = Recorder(controller.signal_names, skill.signal_names)
    recorder.add_probe("peg_contact", ("fx", "fy", "fz"), ContactForceProbe(robot, ["tool"]))
    if trial.human:
        hand = SimulatedHand(robot.model, "tool", _human_path(np.array(trial.holes[1])), t_grab=0.0, t_release=0.0)
        robot.add_mechanism(hand)
    budget = trial.duration + (trial.search.insert_duration if trial.strategy == "search" else 0.0) + 20.0
    result = loop.run(robot, _Timed(skill, trial, robot), controller, max_duration=budget,
                      safety=SafetyLayer(trial.safety), recorder=recorder)
    rec = result.recording
    assert rec is not None
    if trial.log:
        rec.write_mcap(trial.log)
    tip = robot.data.site_xpos[scene.tcp_site]
    speed = _rest_speed(rec)
    hole_reached = None
    for i in range(len(trial.holes)):
        bottom = robot.data.site_xpos[scene.model.site(f"hole{i}_bottom").id]
        if abs(tip[2] - bottom[2]) < 0.001 and np.linalg.norm(tip[:2] - bottom[:2]) < 0.001:
            hole_reached = i
    goal = 1 if trial.human else 0
    at_bottom = hole_reached == goal and speed < 0.002
    insert = rec.phases != "approach"
    fz_true = rec.signal("truth.peg_contact.fz")[insert]
    peak = float(np.nanmax(np.abs(rec.signal("state.wrench_ext_O")[insert][:, 2]))) if insert.any() else 0.0
    t_bottom = _bottom_time(rec, skill)
    verdict = not math.isnan(t_bottom)
    if result.status == "stopped":
        failure: str | None = f"{result.stop_reason}: {result.detail}"
        success = at_bottom or (hole_reached == goal and result.stop_reason == "cartesian_reflex")
    else:
        success = at_bottom
        failure = None if success else "did not reach the bottom of the hole"
    if result.status == "stopped" and success:
        failure = f"reached the bottom, then {result.stop_reason} ({result.detail})"
    trace: dict[str, np.ndarray] = {}
    if trial.keep_trace and insert.any():
        t = rec.t[insert]
        trace = {
            "t": t - t[0],
            "p": rec.signal("state.p")[insert] - rec.signal("state.p")[insert][0],
            "fz_task": -rec.signal("state.wrench_ext_tcp[2]")[insert],
            "vz": -rec.signal("state.twist[2]")[insert],
            "fz_true": fz_true,
            "rho_imp": rec.signal("controller.rho_imp")[insert],
            "rho_frc": rec.signal("controller.rho_frc")[insert],
        }
    return TrialResult(success=bool(success), time_s=None if math.isnan(t_bottom) else round(float(t_bottom), 3),
                       peak_force_n=peak, failure=failure, skill_verdict=verdict, stop_reason=result.stop_reason,
                       hole_reached=hole_reached, touches=int(rec.signal("skill.touches")[-1]), trace=trace)


def _rest_speed(rec: Any, window: float = 0.5) -> float:
    """Mean TCP speed over the last ``window`` s of the run (m/s): the peg at the bottom keeps
    trembling under the wiggle and the contact, so one tick's speed is no measure of rest."""
    recent = rec.t >= rec.t[-1] - window
    return float(np.mean(np.linalg.norm(rec.signal("state.twist")[recent][:, :3], axis=1)))


def _bottom_time(rec: Any, skill: PegInsertion) -> float:
    """First time (s into the insertion) the skill's measured travel reached the bottom at rest, or NaN
    (also when the travel ever went deeper than the hole: see ``InsertionResult.rested_at_depth``)."""
    insert = rec.phases != "approach"
    if not insert.any():
        return math.nan
    travel = rec.signal("skill.travel")[insert]
    if travel.max() > skill.depth + skill.start_height + skill.depth_tolerance:
        return math.nan
    vz = rec.signal("state.twist[2]")[insert]
    at_rest = (travel >= skill.depth + skill.start_height - skill.depth_tolerance) & (np.abs(vz) < skill.rest_speed)
    hits = np.flatnonzero(at_rest)
    return float(rec.t[insert][hits[0]] - rec.t[insert][0]) if hits.size else math.nan


class _Timed:
    """Wraps the insertion skill to time the person's grab relative to the insertion phase."""

    def __init__(self, skill: PegInsertion, trial: Trial, robot: MujocoRobot) -> None:
        self.skill = skill
        self.trial = trial
        self.robot = robot
        self.name = skill.name
        self.signal_names = skill.signal_names
        self.signals = skill.signals

    def run(self, state: Any) -> Any:
        gen = self.skill.run(state)
        ref = next(gen)
        armed = False
        while True:
            if self.trial.human and not armed and ref.phase == "insert":
                for mech in self.robot.mechanisms:
                    if isinstance(mech, SimulatedHand):
                        mech.t_grab = state.t + 6.0
                        mech.t_release = mech.t_grab + 4.7
                armed = True
            state = yield ref
            try:
                ref = gen.send(state)
            except StopIteration as done:
                return done.value


def _trace_figure(results: dict[str, TrialResult], path: Path, title: str) -> Path:
    names = list(results)
    fig, axes = plt.subplots(len(names), 3, figsize=(13, 2.8 * len(names)), squeeze=False)
    for row, name in enumerate(names):
        tr = results[name].trace
        if not tr:
            continue
        ax = axes[row]
        for i, label in enumerate("xyz"):
            ax[0].plot(tr["t"], 1000 * tr["p"][:, i], label=label, lw=1)
        ax[0].set_ylabel(f"{name}\nposition (mm)")
        ax[0].legend(fontsize=7)
        ax[1].plot(tr["t"], tr["fz_task"], lw=1, label="f_ext,z (task, robot estimate)")
        ax[1].plot(tr["t"], tr["fz_true"], lw=0.8, alpha=0.7, label="contact force (truth)")
        ax[1].set_ylabel("force (N)")
        ax[1].legend(fontsize=7)
        task_phase_plot(ax[2], tr["vz"], tr["fz_task"], title=f"{name}: task phase plot")
        for a in ax[:2]:
            a.set_xlabel("t (s)")
            a.grid(alpha=0.3)
    fig.suptitle(title)
    return save(fig, path)


#: Help text of the ``--set strategy=`` option.
STRATEGY_HELP = "seed (the seed's insertion) or search (touch search, then insertion)"


def _strategy(ctx: ExperimentContext, default: str) -> str:
    """The ``--set strategy=`` option: ``seed`` or ``search`` (see :mod:`tactile_skills.skills.insertion`)."""
    value = ctx.option("strategy", default)
    if value not in STRATEGIES:
        raise ConfigError(f"--set strategy={value}: use one of {', '.join(STRATEGIES)}")
    return value


def _millimetres(ctx: ExperimentContext, key: str, default: str) -> list[float]:
    """A comma-separated list of non-negative displacements in mm from ``--set key=…``."""
    raw = ctx.option(key, default)
    try:
        values = [float(v) for v in raw.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--set {key}={raw}: give millimetres separated by commas, e.g. 0,3,9,15") from None
    if any(not math.isfinite(v) or v < 0 for v in values):
        raise ConfigError(f"--set {key}={raw}: displacements must be finite and ≥ 0 mm")
    return values


def _verdict(r: TrialResult) -> str:
    ours = ("success" if r.success else "failure") + (f" at {r.time_s} s" if r.time_s is not None else "")
    return ours + f"; peak {r.peak_force_n:.1f} N" + (f"; {r.failure}" if r.failure else "")


@experiment("peg-in-hole", "Peg-in-hole with four controllers (seed A.2 Experiment 1)",
            "seed A.2 III-A, Fig. 5, Table I", options={"strategy": STRATEGY_HELP + "; default seed"})
def peg_in_hole(ctx: ExperimentContext) -> ExperimentOutput:
    """The four controllers of seed A.2 start 2 mm above the hole with the wiggle feed-forward
    f_ff = [0, −3 cos(2π·3 t), 0, 0, 0, 0] N and a reference descending at 2 mm/s for 25 s, with
    the seed's Table I parameters (K_x,imp = K_x,afc, K_x,fc; f_d = 10 N; K_p = 2, K_i = 1) and a
    150 mm/s speed reflex. Success: the peg tip at the bottom of the hole and at rest (truth).
    --set strategy=search runs the adaptive controller with the touch search (it first touches the
    surface, then inserts with its own f_d and rotational stiffness); the other three always run
    the seed's insertion, which is what they are compared on."""
    strategy = _strategy(ctx, "seed")
    trials = {name: Trial(name, log=str(ctx.path(f"logs/{name}.mcap")), keep_trace=True,
                          strategy=strategy if name == "adaptive_ufic" else "seed",
                          duration=SEARCH_BUDGET if strategy == "search" and name == "adaptive_ufic" else 25.0)
              for name in SEED_CONTROLLERS}
    ctx.progress("four controllers", 0.1)
    results = dict(zip(trials, parallel_map(run_trial, list(trials.values())), strict=True))
    figures = [_trace_figure(results, ctx.path("peg_in_hole.png"), "seed A.2 Fig. 5: position, force, task phase")]
    comparisons = [Comparison(name, _verdict(r), SEED_RESULTS[name]) for name, r in results.items()]
    notes = [
        "Table I's S_t, δ_c and S_min are used as N·mm (see control/shaping.py): with the printed N·m "
        "the adaptive controller's stiffness yields only after 22 N at the hole bottom.",
        "Force control (K_z = 0) and force-impedance control push 3·f_d = 30 N in free space (K_p = 2); "
        "in simulation the peg reaches the surface or chamfer at ~0.1 m/s within 40 ms and the impact "
        "exceeds the 25 N force reflex before the 150 mm/s speed reflex can trip.",
    ]
    return ExperimentOutput(metrics={"strategy": strategy,
                                     "controllers": {k: v.summary() for k, v in results.items()}},
                            comparisons=comparisons, figures=figures, notes=notes)


def _displacement_trial(d_mm: float, angle_deg: float, strategy: str, duration: float,
                        extra_error: tuple[float, float, float] = (0.0, 0.0, 0.0),
                        tilt: tuple[float, float] = (0.0, 0.0),
                        log: str | None = None, trace: bool = False) -> Trial:
    """The adaptive controller started ``d_mm`` from the hole, the hole lying toward ``angle_deg + 180°``.

    ``seed``: the wiggle's first push points toward the hole (seed A.2 Experiment 2). ``search``
    gets no direction: its wiggle keeps the seed's y axis.
    """
    a = math.radians(angle_deg)
    axis = (math.cos(a), math.sin(a), 0.0)
    err = (d_mm / 1000 * axis[0] + extra_error[0], d_mm / 1000 * axis[1] + extra_error[1], extra_error[2])
    wiggle = axis if strategy == "seed" else (0.0, 1.0, 0.0)
    return Trial("adaptive_ufic", estimate_error=err, tilt_deg=tilt, wiggle_axis=wiggle,
                 duration=SEARCH_BUDGET if strategy == "search" else duration, log=log, keep_trace=trace,
                 strategy=strategy)


def _max_successful(*groups: dict[str, TrialResult]) -> float:
    return max([0.0, *(float(k) for g in groups for k, r in g.items() if r.success)])


@experiment("soft-displacement", "Soft displacement of adaptive UFIC (seed A.2 Experiment 2)", "seed A.2 III-A, Fig. 6",
            options={"strategy": STRATEGY_HELP + "; default search",
                     "displacements": "start displacements in mm, comma-separated (default 0,3,9,15)",
                     "sweep": "displacements in mm of the largest-displacement sweep (default 1,2,3,5,7,12,18,21,25)",
                     "direction": "direction of the displacement in degrees (default 90)"})
def soft_displacement(ctx: ExperimentContext) -> ExperimentOutput:
    """The adaptive unified force-impedance controller starts displaced from the hole axis by
    0, 3, 9 and 15 mm (--set displacements=0,3,9,15 in mm, --set direction=<degrees in the xy plane,
    90 = +y as in the seed>); then a sweep of growing displacements (--set sweep=…) finds the
    largest that still succeeds, and randomised starts (random direction up to 15 mm plus a
    ±0.3 mm / ±0.5° hole-pose error) measure the success rate. --set strategy=search (default)
    runs the touch search, which is told no direction, and also runs the seed's strategy (the
    wiggle pointing toward the hole) on the named displacements side by side; --set strategy=seed
    runs the seed's strategy throughout."""
    strategy = _strategy(ctx, "search")
    displacements = _millimetres(ctx, "displacements", "0,9" if ctx.quick else "0,3,9,15")
    sweep_values = _millimetres(ctx, "sweep", "" if ctx.quick else "1,2,3,5,7,12,18,21,25")
    raw_direction = ctx.option("direction", "90")
    try:
        direction = float(raw_direction)
    except ValueError:
        raise ConfigError(f"--set direction={raw_direction}: give degrees in the xy plane, e.g. 90") from None
    duration = 30.0 if ctx.quick else 40.0
    runs = [strategy] + (["seed"] if strategy == "search" else [])
    named_trials = {(s, f"{d:g}"): _displacement_trial(d, direction, s, duration, trace=True,
                                                       log=str(ctx.path(f"logs/{s}_{d:g}mm.mcap")))
                    for s in runs for d in displacements}
    rng = np.random.default_rng(ctx.seed)
    n_random = 2 if ctx.quick else 50
    # Per start: displacement (mm), direction (deg), hole-estimate error x, y (m), tool tilt x, y (deg).
    draws = [(rng.uniform(0, 15), rng.uniform(0, 360), rng.uniform(-3e-4, 3e-4), rng.uniform(-3e-4, 3e-4),
              rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)) for _ in range(n_random)]
    starts = [(float(d), float(angle)) for d, angle, *_ in draws]
    random_trials = [_displacement_trial(float(d), float(angle), strategy, duration,
                                         extra_error=(float(ex), float(ey), 0.0), tilt=(float(tx), float(ty)))
                     for d, angle, ex, ey, tx, ty in draws]
    sweep_trials = [_displacement_trial(d, direction, strategy, duration) for d in sweep_values]
    ctx.progress(f"{len(named_trials)} named, {len(sweep_trials)} sweep and {n_random} randomised starts", 0.05)
    every = parallel_map(run_trial, [*named_trials.values(), *sweep_trials, *random_trials])
    named_runs = dict(zip(named_trials, every[:len(named_trials)], strict=True))
    sweep = dict(zip((f"{d:g}" for d in sweep_values), every[len(named_trials):len(named_trials) + len(sweep_trials)],
                     strict=True))
    randoms = every[len(named_trials) + len(sweep_trials):]
    results = {k: r for (s, k), r in named_runs.items() if s == strategy}
    max_ok = _max_successful(results, sweep)
    figures = [_trace_figure(results, ctx.path("soft_displacement.png"),
                             f"seed A.2 Fig. 6: soft displacement ({strategy} strategy)")]
    rate = float(np.mean([r.success for r in randoms])) if randoms else 0.0
    times = [r.time_s for r in randoms if r.success and r.time_s is not None]
    metrics: dict[str, Any] = {
        "strategy": strategy,
        "displacements": {k: v.summary() for k, v in results.items()},
        "max_successful_displacement_mm": max_ok,
        "sweep": {k: v.summary() for k, v in sweep.items()},
        "random_starts": {"n": n_random, "success_rate": rate,
                          "peak_force_n_max": float(max(r.peak_force_n for r in randoms)) if randoms else None,
                          "time_s_mean": float(np.mean(times)) if times else None,
                          "time_s_max": float(max(times)) if times else None,
                          "false_successes": int(sum(r.skill_verdict and not r.success for r in randoms)),
                          "failures": [r.failure for r in randoms if not r.success],
                          "runs": [{"displacement_mm": round(d, 2), "direction_deg": round(angle, 1),
                                    "success": r.success, "time_s": r.time_s, "peak_force_n": round(r.peak_force_n, 3),
                                    "failure": r.failure} for (d, angle), r in zip(starts, randoms, strict=True)]},
    }
    comparisons = [Comparison(f"{k} mm ({strategy})", _verdict(v), "success") for k, v in results.items()]
    if strategy == "search":
        seed_runs = {k: r for (s, k), r in named_runs.items() if s == "seed"}
        metrics["seed_strategy"] = {"displacements": {k: v.summary() for k, v in seed_runs.items()},
                                    "max_successful_displacement_mm": _max_successful(seed_runs)}
        comparisons += [Comparison(f"{k} mm (seed strategy)", _verdict(v), "success") for k, v in seed_runs.items()]
        figures.append(_trace_figure(seed_runs, ctx.path("soft_displacement_seed.png"),
                                     "seed A.2 Fig. 6: soft displacement (seed strategy)"))
    comparisons.append(Comparison("largest successful displacement", f"{max_ok:g} mm",
                                  "15 mm (the largest the seed tested: 0, 3, 9, 15 mm along y)"))
    comparisons.append(Comparison(f"success over {n_random} random starts ≤ 15 mm", f"{100 * rate:.0f} %", "—",
                                  "random direction and hole-pose error; target ≥ 95 %"))
    notes = [
        "Seed strategy: a flat peg pressed on the block drops into the 0.5 mm chamfer only when its axis "
        "passes within ≈ 0.45 mm of the hole's; the symmetric wiggle carries it no net distance, and once "
        "ρ_imp falls (K = ρ_imp K_max, D ∝ √K) the nearly free arm drifts.",
        "Search strategy (skills/insertion.py): touches, never slides — dragged over the surface with "
        "μ = 0.6 the peg chatters (estimated force peaks 6–18 N at 5–10 mm/s) and catches the hole only "
        "within ±0.3 mm of its path. Coarse touches with the peg tilted 20° (capture ellipse ≈ 3.6 × 2.6 mm), "
        "fine touches upright, then the seed's insertion with f_d = 5 N and 5 N·m/rad rotational stiffness "
        "(Table I's 10 N and 150 N·m/rad wedge a peg tilted 0.5° in the 0.1 mm fit).",
    ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


@experiment("hri-recontact", "A person moves the robot to a second hole (seed A.2 Experiment 3)",
            "seed A.2 III-A, Fig. 7", options={"strategy": STRATEGY_HELP + "; default seed"})
def hri_recontact(ctx: ExperimentContext) -> ExperimentOutput:
    """While the adaptive controller inserts into the first hole, a simulated person grabs the tool
    (a 400 N/m spring-damper hand acting through the physics), pulls the peg out, carries it 70 mm
    to a second hole and lets go 1 mm above its mouth. The stiffness drops while the person pushes;
    afterwards the controller re-anchors and the peg is inserted into the second hole.
    --set strategy=search starts the insertion with the touch search (seed: the seed's insertion)."""
    strategy = _strategy(ctx, "seed")
    trial = Trial("adaptive_ufic", holes=(HOLE_A, HOLE_B), human=True, safety=HRI_SAFETY,
                  duration=SEARCH_BUDGET if strategy == "search" else 36.0, strategy=strategy,
                  search=TouchSearchConfig(insert_duration=30.0), log=str(ctx.path("logs/hri.mcap")), keep_trace=True)
    ctx.progress("hand guiding", 0.2)
    result = run_trial(trial)
    figures = [_trace_figure({"adaptive_ufic": result}, ctx.path("hri_recontact.png"),
                             "seed A.2 Fig. 7: HRI re-contact")]
    tr = result.trace
    metrics = {**result.summary(), "strategy": strategy, "hole_reached": result.hole_reached,
               "min_rho_imp": float(tr["rho_imp"].min()) if tr else None}
    inserted = "yes" if result.success else f"no ({result.failure})"
    comparisons = [Comparison("peg inserted into the second hole", inserted, "yes"),
                   Comparison("stiffness during the push (min ρ_imp)", f"{metrics['min_rho_imp']:.2f}" if tr else "—",
                              "drops (compliant)")]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures)
