"""How wrong the robot's force estimate is, per sensing profile: free motion and the press.

A real Franka's ``O_F_ext_hat_K`` reads a few newtons in free motion, varying with the
configuration (franka_ros#404). This experiment measures the simulated arm's error under each
sensing profile of :mod:`tactile_skills.robot.sensing`:

* **free motion**: the arm sweeps a grid of TCP poses over the workspace (moving between them
  with a minimum-jerk law, holding at each); nothing touches it, so the whole estimate is error.
  ``|F̂|`` (the force part of ``O_F_ext_hat_K``) is summarised at rest and while moving, over
  several robots (each with its own model errors and offsets drawn from its seed);
* **the press-box press** (:func:`tactile_skills.experiments.press_box.press_once`): the
  estimated contact force against the simulator's (truth, used only here), pressing on the raw
  estimate and after taring (:mod:`tactile_skills.skills.tare`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.press_box import TARE_TIME, press_once
from tactile_skills.geometry.rotations import FloatArray, quat_from_euler, quat_multiply
from tactile_skills.log.plots import save
from tactile_skills.log.report import Comparison
from tactile_skills.robot.safety import SafetyLayer
from tactile_skills.robot.sensing import PROFILES, sensor_profile
from tactile_skills.robot.state import RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to
from tactile_skills.skills.press import DOWN

#: Seconds held at each pose, and the trailing part of it graded "at rest".
HOLD = 0.6
AT_REST = 0.4
SPEED = 0.25
#: What Franka users report for the free-motion estimate (franka_ros#404, a maintainer's reply).
REPORTED = "a few N in free motion, configuration dependent (franka_ros#404)"


def workspace_poses(quick: bool) -> list[tuple[FloatArray, FloatArray]]:
    """TCP poses of the sweep: a serpentine grid over x, y, z in front of the robot (the
    workspace a press or a lever works in, away from the stretched-out singularity where any
    torque error maps to hundreds of newtons), the TCP pointing down, every other pose tilted
    by 20° about O's x or y axis. Quick: 4 poses."""
    if quick:
        grid = [(0.4, -0.2, 0.25), (0.55, -0.15, 0.4), (0.55, 0.15, 0.25), (0.4, 0.2, 0.4)]
    else:
        grid = []
        for iz, z in enumerate((0.2, 0.4)):
            for ix, x in enumerate((0.35, 0.45, 0.55) if iz == 0 else (0.55, 0.45, 0.35)):
                ys = (-0.2, 0.0, 0.2) if (ix + iz) % 2 == 0 else (0.2, 0.0, -0.2)
                grid += [(x, y, z) for y in ys]
    tilts = [quat_from_euler("xy", (20.0, 0.0), degrees=True), quat_from_euler("xy", (0.0, -20.0), degrees=True)]
    poses = []
    for i, p in enumerate(grid):
        quat = DOWN if i % 2 == 0 else quat_multiply(tilts[(i // 2) % 2], DOWN)
        poses.append((np.array(p), np.asarray(quat)))
    return poses


class FreeMotionSweep:
    """Move through ``poses`` and hold at each: phases ``move`` and ``hold:<i>``. Returns nothing."""

    name = "free-motion-sweep"
    signal_names: tuple[str, ...] = ()

    def __init__(self, poses: list[tuple[FloatArray, FloatArray]], speed: float = SPEED,
                 hold_time: float = HOLD) -> None:
        self.poses = poses
        self.speed = speed
        self.hold_time = hold_time
        self.signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = Reference.hold(state, phase="move")
        for i, (p, quat) in enumerate(self.poses):
            state = yield from move_to(ref, state, p, quat, speed=self.speed, phase="move")
            state = yield from hold(ref, state, self.hold_time, phase=f"hold:{i}")


@dataclass
class SweepResult:
    """Free-motion ``|F̂|`` of one robot (N): ``at_rest`` and ``moving`` tick samples, the
    at-rest mean per pose ``(n_poses,)``, and the largest true contact force seen (N)."""

    at_rest: FloatArray
    moving: FloatArray
    per_pose: FloatArray
    true_contact_max: float
    status: str


def sweep(scene: Scene, seed: int, profile: str, poses: list[tuple[FloatArray, FloatArray]]) -> SweepResult:
    """Run the free-motion sweep on one robot with the sensing ``profile``."""
    robot = MujocoRobot(scene, seed=seed, sensors=sensor_profile(profile))
    truth = ContactForceProbe(robot, ["tool", "hand", "left_finger", "right_finger"])
    seen = [0.0]

    def probe(_: RobotState) -> None:
        seen[0] = max(seen[0], float(np.linalg.norm(truth())))

    result = loop.run(robot, FreeMotionSweep(poses), CartesianImpedance(), max_duration=20.0 * len(poses) + 10.0,
                      safety=SafetyLayer(scene.config.safety), on_tick=probe)
    rec = result.recording
    assert rec is not None
    force = np.linalg.norm(rec.signal("state.wrench_ext_O")[:, :3], axis=1)
    t, phases = rec.t, rec.phases
    moving = (phases == "move") & (t > 0.3)  # past the first filter/settling transient
    at_rest = np.zeros(len(t), dtype=bool)
    per_pose = np.full(len(poses), np.nan)
    for i in range(len(poses)):
        mask = phases == f"hold:{i}"
        if mask.any():
            mask &= t >= t[mask][-1] - AT_REST
            at_rest |= mask
            per_pose[i] = force[mask].mean()
    return SweepResult(force[at_rest], force[moving], per_pose, seen[0], result.status)


def _stats(x: FloatArray) -> dict[str, float] | None:
    if x.size == 0:
        return None
    return {"mean": float(x.mean()), "p95": float(np.percentile(x, 95)), "max": float(x.max())}


def _profiles(ctx: ExperimentContext) -> list[str]:
    names = [n.strip() for n in ctx.option("profiles", ",".join(PROFILES)).split(",") if n.strip()]
    for n in names:
        if n not in PROFILES:
            raise ConfigError(f"--set profiles={ctx.option('profiles', '')}: unknown sensing profile {n!r}; "
                              f"known: {', '.join(PROFILES)}")
    if not names:
        raise ConfigError(f"--set profiles: name at least one of {', '.join(PROFILES)}")
    return names


def _percent(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _robots(ctx: ExperimentContext) -> int:
    text = ctx.option("robots", "1" if ctx.quick else "3")
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(f"--set robots={text}: give a whole number of robots, at least 1")
    return int(text)


def _press(scene: Scene, seed: int, profile: str, tare_time: float, press_time: float) -> dict[str, Any]:
    """One press graded on truth: what the skill reads (raw without taring, tared with it) − truth."""
    out = press_once(scene, seed, sensors=sensor_profile(profile), tare_time=tare_time, press_time=press_time)
    errors = out.errors()
    pr = out.skill_result
    return {
        "seed": seed, "status": out.summary.get("status"), "contacted": bool(pr.contacted) if pr else False,
        "baseline_z_n": pr.baseline_z if pr else None,
        "true_mean_n": errors["true_mean_n"] if errors else None,
        "estimate": (errors["tared"] if tare_time > 0 else errors["raw"]) if errors else None,
    }


def _press_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The worst robot: largest |mean error| (N) and relative error, and presses that found no box."""
    graded = [r["estimate"] for r in runs if r["estimate"] is not None]
    return {
        "error_mean_abs_max_n": max((abs(e["error_mean_n"]) for e in graded), default=None),
        # Relative to the true force, over the presses that touched the box.
        "error_mean_rel_max": max((e["error_mean_rel"] for e in graded if e["error_mean_rel"] is not None),
                                  default=None),
        "error_max_n": max((e["error_max_n"] for e in graded), default=None),
        # A press whose box pushed back less than 1 N: the estimate's offset was taken for contact.
        "pressed_air": sum(1 for r in runs if r["true_mean_n"] is None or r["true_mean_n"] < 1.0),
        "runs": runs,
    }


@experiment("sensing", "Force-sensing error per profile: free-motion O_F_ext_hat_K over the workspace, and the press",
            "issue 13 item 1; franka_ros#404 (a few N of free-motion error on a real Franka)",
            options={"profiles": f"comma-separated sensing profiles to measure (default: {','.join(PROFILES)})",
                     "robots": "robots (seeds) per profile in the free-motion sweep (default: 1 quick, 3 full)"})
def sensing(ctx: ExperimentContext) -> ExperimentOutput:
    """For each sensing profile (``ideal``, ``franka``, ``harsh``), the arm sweeps a grid of TCP
    poses over the workspace in free motion (18 poses, 4 with ``--quick``), on several robots
    whose model errors and joint offsets are drawn from consecutive seeds; everything its
    external-force estimate ``O_F_ext_hat_K`` reads there is error (mean, 95th percentile and
    maximum of ``|F̂|``, at rest and moving). Beside it, each robot presses the press-box box
    with 10 N once on the raw estimate and once after taring the estimate in free motion just
    above the box: the estimated contact force against the simulator's contact force (truth,
    used only for grading); the worst robot is reported."""
    profiles = _profiles(ctx)
    robots = _robots(ctx)
    poses = workspace_poses(ctx.quick)
    scene = Scene.from_config(SceneConfig.from_yaml(data_path("scenes", "press_box.yaml")))
    press_time = 1.5 if ctx.quick else 4.0  # graded from 1 s after the press began
    seeds = [ctx.seed + r for r in range(robots)]
    per_profile: dict[str, Any] = {}
    sweeps: dict[str, list[SweepResult]] = {}
    steps = len(profiles) * robots * 3
    done = 0
    for name in profiles:
        runs: list[SweepResult] = []
        presses: dict[str, list[dict[str, Any]]] = {"untared": [], "tared": []}
        for seed in seeds:
            ctx.progress(f"{name}: robot {seed}, free-motion sweep", done / steps)
            runs.append(sweep(scene, seed, name, poses))
            for label, tare_time in (("untared", 0.0), ("tared", TARE_TIME)):
                ctx.progress(f"{name}: robot {seed}, press {label}", (done + 1) / steps)
                presses[label].append(_press(scene, seed, name, tare_time, press_time))
            done += 3
        sweeps[name] = runs
        at_rest = np.concatenate([s.at_rest for s in runs])
        moving = np.concatenate([s.moving for s in runs])
        per_profile[name] = {
            "free_motion_n": {
                "all": _stats(np.concatenate([at_rest, moving])), "at_rest": _stats(at_rest), "moving": _stats(moving),
                "per_robot": [{"seed": seed, "at_rest": _stats(s.at_rest), "moving": _stats(s.moving),
                               "status": s.status} for seed, s in zip(seeds, runs, strict=True)],
                "per_pose_at_rest_mean": [[float(v) for v in s.per_pose] for s in runs],
                "true_contact_max_n": max(s.true_contact_max for s in runs),
            },
            "press": {label: _press_summary(r) for label, r in presses.items()},
        }
    metrics: dict[str, Any] = {"profiles": per_profile, "poses": len(poses), "robots_per_profile": robots,
                               "seeds": seeds, "press_force_n": 10.0, "tare_time_s": TARE_TIME}
    ctx.progress("figures", 0.95)
    figures = [_figure(ctx, profiles, sweeps, per_profile)]
    comparisons = []
    for name in profiles:
        fm = per_profile[name]["free_motion_n"]["all"]
        comparisons.append(Comparison(
            f"`{name}`: free-motion |O_F_ext_hat_K| mean / p95 / max",
            f"{fm['mean']:.2f} / {fm['p95']:.2f} / {fm['max']:.2f} N" if fm else "—",
            REPORTED if name == "franka" else "—",
            f"{len(poses)} poses × {robots} robot(s), at rest and moving"))
        for label in ("untared", "tared"):
            e = per_profile[name]["press"][label]
            comparisons.append(Comparison(
                f"`{name}`: press, |estimate − truth| ({label}), worst of {robots} robot(s)",
                f"{e['error_mean_abs_max_n']:.2f} N ({_percent(e['error_mean_rel_max'])} of the true force where the "
                f"box was touched), peak {e['error_max_n']:.2f} N; pressed air {e['pressed_air']}×"
                if e["error_mean_abs_max_n"] is not None else "no settled press",
                "≤ 10 % after taring with `franka` (issue 13)" if label == "tared" else "—",
                "mean over the settled press; truth is the simulator's contact force"))
    notes = [
        "Free motion: nothing touches the arm (largest true contact force "
        + ", ".join(f"{n} {per_profile[n]['free_motion_n']['true_contact_max_n']:.2g} N" for n in profiles)
        + "), so |F̂| is all estimation error: the robot's model differs from the plant's "
        "(gravity error ĝ − g), unmodelled joint friction (sticking at rest, sliding while moving), offsets, "
        "drift and noise.",
        "\"Pressed air\": without taring, a free-motion offset above the 2 N contact threshold is taken for "
        "contact, and the press pushes nothing.",
    ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


def _figure(ctx: ExperimentContext, profiles: list[str], sweeps: dict[str, list[SweepResult]],
            per_profile: dict[str, Any]) -> Any:
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    data = [np.concatenate([s.at_rest for s in sweeps[n]]) for n in profiles]
    moving = [np.concatenate([s.moving for s in sweeps[n]]) for n in profiles]
    pos = np.arange(len(profiles))
    axes[0].boxplot(data, positions=pos - 0.18, widths=0.3, showfliers=False)
    axes[0].boxplot(moving, positions=pos + 0.18, widths=0.3, showfliers=False)
    axes[0].set_xticks(pos, profiles)
    axes[0].set_ylabel("free-motion |F̂| (N)")
    axes[0].set_title("at rest (left) / moving (right)", fontsize=9)
    for n in profiles:
        for r, s in enumerate(sweeps[n]):
            axes[1].plot(s.per_pose, marker="o", ms=3, lw=0.8, label=n if r == 0 else None)
    axes[1].set_xlabel("pose of the sweep")
    axes[1].set_ylabel("|F̂| at rest (N)")
    axes[1].legend(fontsize=7)
    for k, label in enumerate(("untared", "tared")):
        vals = [per_profile[n]["press"][label]["error_mean_abs_max_n"] for n in profiles]
        axes[2].bar(pos + (k - 0.5) * 0.35, [np.nan if v is None else v for v in vals], width=0.35, label=label)
    axes[2].axhline(1.0, color="k", ls="--", lw=0.8, label="10 % of 10 N")
    axes[2].set_xticks(pos, profiles)
    axes[2].set_ylabel("press: worst |mean estimate − truth| (N)")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, ctx.path("sensing.png"))
