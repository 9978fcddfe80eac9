"""Foundation demo: approach a box, find it by touch, press it with 10 N under impedance control.

:func:`press_once` is the press itself (also run by ``tactile experiment sensing`` per sensing
profile, with and without taring); :func:`press_box` is the experiment.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.data import data_path
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.profiles import SENSING_HELP, sensing_option
from tactile_skills.log.plots import save, shade_phases
from tactile_skills.log.recorder import Recorder, Recording
from tactile_skills.log.report import Comparison
from tactile_skills.robot.safety import SafetyLayer
from tactile_skills.robot.sensing import SensorConfig
from tactile_skills.sim.fixtures import Box
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.press import PressResult, PressSkill

FORCE = 10.0
SETTLE = 1.0
#: How long the press skill averages the free-motion baseline before descending (s).
TARE_TIME = 0.2


@dataclass
class PressOutcome:
    """One press of the box and its grading against the simulator's contact force.

    Attributes:
        recording: the tick-level log.
        skill_result: what the skill measured, ``None`` if it did not finish.
        summary: the run summary (status, stop reason, duration).
        realtime_factor: simulated seconds per wall second.
        top: box top height (m).
        settled: mask of the ticks from ``SETTLE`` s after the press began, ``(n,)``.
        f_true: simulator contact force on the tool along z (N), ``(n,)``.
        f_est: the robot's raw estimate ``O_F_ext_hat_K[z]`` (N), ``(n,)``.
        f_tared: the estimate minus the skill's free-motion baseline (N), ``(n,)``.
        f_ft: the flange F/T sensor's normal force (N), ``(n,)``.
    """

    recording: Recording
    skill_result: PressResult | None
    summary: dict[str, Any]
    realtime_factor: float
    top: float
    settled: np.ndarray
    f_true: np.ndarray
    f_est: np.ndarray
    f_tared: np.ndarray
    f_ft: np.ndarray

    def errors(self) -> dict[str, Any] | None:
        """Estimate − truth over the settled press (N, and relative to the true mean when the box
        pushed back at least 1 N; ``None`` when the press pushed air), raw and tared."""
        s = self.settled
        if not s.any():
            return None
        true = float(self.f_true[s].mean())

        def stats(est: np.ndarray) -> dict[str, float | None]:
            err = est[s] - self.f_true[s]
            return {"mean_n": float(est[s].mean()), "error_mean_n": float(err.mean()),
                    "error_max_n": float(np.abs(err).max()),
                    "error_mean_rel": float(abs(err.mean()) / true) if true >= 1.0 else None}

        return {"true_mean_n": true, "true_std_n": float(self.f_true[s].std()), "raw": stats(self.f_est),
                "tared": stats(self.f_tared)}


def press_once(scene: Scene, seed: int, *, sensors: SensorConfig | None = None, tare_time: float = TARE_TIME,
               press_time: float = 4.0, ctx: ExperimentContext | None = None) -> PressOutcome:
    """Press the box of ``scene`` with :data:`FORCE` newtons and grade the estimate on truth.

    The box height is known to ±1 cm (drawn from ``seed``); ``sensors`` overrides the scene's
    sensing; ``tare_time = 0`` presses on the raw estimate. With ``ctx`` the run is filmed.
    """
    config = scene.config
    robot = MujocoRobot(scene, seed=seed, sensors=sensors)
    if ctx is not None:
        ctx.film(robot)
    box = config.fixture("box")
    assert isinstance(box, Box)
    rng = np.random.default_rng(seed)
    top = np.array([box.pos[0], box.pos[1], box.pos[2] + box.size[2]])
    guess = top + np.array([0.0, 0.0, rng.uniform(-0.01, 0.01)])
    skill = PressSkill(guess, force=FORCE, press_time=press_time, measure_window=press_time - SETTLE,
                       tare_time=tare_time)
    controller = CartesianImpedance()
    recorder = Recorder(controller.signal_names, skill.signal_names)
    truth = ContactForceProbe(robot, ["tool"])
    recorder.add_probe("tool_contact", ("fx", "fy", "fz"), truth)
    result = loop.run(robot, skill, controller, max_duration=30.0, safety=SafetyLayer(config.safety),
                      recorder=recorder, metadata={"experiment": "press-box", "seed": str(seed)})
    rec = result.recording
    assert rec is not None
    t = rec.t
    press = rec.phases == "press"
    t_press = t[press][0] if press.any() else np.nan
    f_est = rec.signal("state.wrench_ext_O[2]")
    return PressOutcome(
        recording=rec, skill_result=result.skill_result, summary=result.summary(),
        realtime_factor=result.realtime_factor, top=float(top[2]), settled=press & (t >= t_press + SETTLE),
        f_true=rec.signal("truth.tool_contact.fz"), f_est=f_est, f_tared=f_est - skill.tare.baseline[2],
        f_ft=-rec.signal("state.wrench_ft_tcp[2]"),  # TCP z points down into the box
    )


@experiment("press-box", "Press a box with 10 N under Cartesian impedance control",
            "seed A.2 eq. (3), A.7 eq. (7)-(9) (impedance law); foundation demo",
            options={"scene": "a scene YAML file to press in (default: the packaged press_box.yaml)",
                     "sensing": SENSING_HELP})
def press_box(ctx: ExperimentContext) -> ExperimentOutput:
    """The arm approaches a box whose height it knows only to ±1 cm, holds still above it to tare
    its force estimate, descends until the tared estimated external force exceeds 2 N, then
    holds the contact pose and adds a 10 N feed-forward force. The contact force the
    simulator's solver applied (ground truth, used only for grading) is compared with the
    robot's Jacobian-based wrench estimate (raw and tared) and the flange F/T sensor.
    ``--set sensing=ideal|franka|harsh`` selects the force-sensing profile (default: the
    scene's)."""
    config = SceneConfig.from_yaml(ctx.option("scene", str(data_path("scenes", "press_box.yaml"))))
    sensors = sensing_option(ctx)
    ctx.progress("pressing", 0.1)
    out = press_once(Scene.from_config(config), ctx.seed, sensors=sensors, press_time=2.0 if ctx.quick else 4.0,
                     ctx=ctx)
    rec = out.recording
    ctx.save_log(rec, "press")
    t = rec.t
    settled = out.settled
    f_true, f_est, f_ft = out.f_true, out.f_est, out.f_ft
    pr = out.skill_result
    errors = out.errors()
    metrics: dict[str, Any] = {
        "run": out.summary,
        "realtime_factor": out.realtime_factor,
        "sensing_profile": (sensors or config.sensors).profile,
        "force_commanded_n": FORCE,
        "contact_force_true_n": {"mean": float(f_true[settled].mean()), "std": float(f_true[settled].std())}
        if settled.any() else None,
        "force_estimate_n": {"mean": float(f_est[settled].mean()), "std": float(f_est[settled].std())}
        if settled.any() else None,
        "ft_sensor_n": {"mean": float(f_ft[settled].mean()), "std": float(f_ft[settled].std())}
        if settled.any() else None,
        "estimate_error_max_n": float(np.abs(f_est[settled] - f_true[settled]).max()) if settled.any() else None,
        "tare_baseline_n": pr.baseline_z if pr else None,
        "tared_estimate_error_max_n": errors["tared"]["error_max_n"] if errors else None,
        "tared_estimate_error_mean_rel": errors["tared"]["error_mean_rel"] if errors else None,
        "contact_height_m": pr.contact_height if pr else None,
        "box_top_m": out.top,
    }
    ctx.progress("figures", 0.9)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    shade_phases(axes[0], t, rec.phases)
    axes[0].plot(t, f_true, label="contact force (simulator truth)", lw=1.2)
    axes[0].plot(t, f_est, label="estimate O_F_ext (Jacobian)", lw=1.0)
    axes[0].plot(t, out.f_tared, label="estimate, tared", lw=0.8, ls=":")
    axes[0].plot(t, f_ft, label="flange F/T sensor", lw=0.8, alpha=0.8)
    axes[0].axhline(FORCE, color="k", ls="--", lw=0.8, label="commanded 10 N")
    axes[0].set_ylabel("f_z (N)")
    axes[0].legend(fontsize=7, loc="upper left")
    shade_phases(axes[1], t, rec.phases)
    axes[1].plot(t, rec.signal("state.p[2]"), label="TCP z")
    axes[1].plot(t, rec.signal("reference.p_d[2]"), label="reference z", ls="--")
    axes[1].axhline(out.top, color="k", lw=0.6, label="box top")
    axes[1].set_ylabel("z (m)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=7)
    figures = [save(fig, ctx.path("press_force.png"))]
    m = metrics
    comparisons = []
    if settled.any() and errors is not None:
        comparisons = [
            Comparison("contact force after 1 s of pressing", f"{m['contact_force_true_n']['mean']:.3f} ± "
                       f"{m['contact_force_true_n']['std']:.3f} N", "~10 N measured at contact (A.2 IV, impedance)",
                       "target 10 ± 0.2 N; simulator contact force"),
            Comparison("|estimate − true contact force|, max after 1 s", f"{m['estimate_error_max_n']:.3f} N", "—",
                       f"raw estimate, sensing profile {m['sensing_profile']}; target ≤ 0.5 N with `ideal`; "
                       "the seed has no ground truth"),
            Comparison("|tared estimate − true|, mean / true",
                       "no contact force" if errors["tared"]["error_mean_rel"] is None
                       else f"{100 * errors['tared']['error_mean_rel']:.1f} %", "—",
                       "issue 13 target ≤ 10 % with the `franka` profile"),
        ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures)
