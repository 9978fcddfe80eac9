"""Foundation demo: approach a box, find it by touch, press it with 10 N under impedance control."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.data import data_path
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.log.plots import save, shade_phases
from tactile_skills.log.recorder import Recorder
from tactile_skills.log.report import Comparison
from tactile_skills.robot.mujoco_robot import MujocoRobot
from tactile_skills.robot.safety import SafetyLayer
from tactile_skills.sim.fixtures import Box
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.press import PressSkill

FORCE = 10.0
SETTLE = 1.0


@experiment("press-box", "Press a box with 10 N under Cartesian impedance control",
            "seed A.2 eq. (3), A.7 eq. (7)-(9) (impedance law); foundation demo",
            options={"scene": "a scene YAML file to press in (default: the packaged press_box.yaml)"})
def press_box(ctx: ExperimentContext) -> ExperimentOutput:
    """The arm approaches a box whose height it knows only to ±1 cm, descends until its estimated
    external force exceeds 2 N, then holds the contact pose and adds a 10 N feed-forward force.
    The contact force the simulator's solver applied (ground truth, used only for grading) is
    compared with the robot's Jacobian-based wrench estimate and the flange F/T sensor."""
    config = SceneConfig.from_yaml(ctx.option("scene", str(data_path("scenes", "press_box.yaml"))))
    scene = Scene.from_config(config)
    robot = MujocoRobot(scene, seed=ctx.seed)
    ctx.film(robot)
    box = config.fixture("box")
    assert isinstance(box, Box)
    rng = np.random.default_rng(ctx.seed)
    top = np.array([box.pos[0], box.pos[1], box.pos[2] + box.size[2]])
    guess = top + np.array([0.0, 0.0, rng.uniform(-0.01, 0.01)])
    press_time = 2.0 if ctx.quick else 4.0
    skill = PressSkill(guess, force=FORCE, press_time=press_time, measure_window=press_time - SETTLE)
    controller = CartesianImpedance()
    recorder = Recorder(controller.signal_names, skill.signal_names)
    truth = ContactForceProbe(robot, ["tool"])
    recorder.add_probe("tool_contact", ("fx", "fy", "fz"), truth)
    ctx.progress("pressing", 0.1)
    result = loop.run(robot, skill, controller, max_duration=30.0, safety=SafetyLayer(config.safety),
                      recorder=recorder, metadata={"experiment": "press-box", "seed": str(ctx.seed)})
    rec = result.recording
    assert rec is not None
    ctx.save_log(rec, "press")
    t = rec.t
    press = rec.phases == "press"
    t_press = t[press][0] if press.any() else np.nan
    settled = press & (t >= t_press + SETTLE)
    f_true = rec.signal("truth.tool_contact.fz")
    f_est = rec.signal("state.wrench_ext_O[2]")
    f_ft = -rec.signal("state.wrench_ft_tcp[2]")  # TCP z points down into the box
    pr = result.skill_result
    metrics: dict[str, Any] = {
        "run": result.summary(),
        "realtime_factor": result.realtime_factor,
        "force_commanded_n": FORCE,
        "contact_force_true_n": {"mean": float(f_true[settled].mean()), "std": float(f_true[settled].std())}
        if settled.any() else None,
        "force_estimate_n": {"mean": float(f_est[settled].mean()), "std": float(f_est[settled].std())}
        if settled.any() else None,
        "ft_sensor_n": {"mean": float(f_ft[settled].mean()), "std": float(f_ft[settled].std())}
        if settled.any() else None,
        "estimate_error_max_n": float(np.abs(f_est[settled] - f_true[settled]).max()) if settled.any() else None,
        "contact_height_m": pr.contact_height if pr else None,
        "box_top_m": float(top[2]),
    }
    ctx.progress("figures", 0.9)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    shade_phases(axes[0], t, rec.phases)
    axes[0].plot(t, f_true, label="contact force (simulator truth)", lw=1.2)
    axes[0].plot(t, f_est, label="estimate O_F_ext (Jacobian)", lw=1.0)
    axes[0].plot(t, f_ft, label="flange F/T sensor", lw=0.8, alpha=0.8)
    axes[0].axhline(FORCE, color="k", ls="--", lw=0.8, label="commanded 10 N")
    axes[0].set_ylabel("f_z (N)")
    axes[0].legend(fontsize=7, loc="upper left")
    shade_phases(axes[1], t, rec.phases)
    axes[1].plot(t, rec.signal("state.p[2]"), label="TCP z")
    axes[1].plot(t, rec.signal("reference.p_d[2]"), label="reference z", ls="--")
    axes[1].axhline(top[2], color="k", lw=0.6, label="box top")
    axes[1].set_ylabel("z (m)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=7)
    figures = [save(fig, ctx.path("press_force.png"))]
    m = metrics
    comparisons = []
    if settled.any():
        comparisons = [
            Comparison("contact force after 1 s of pressing", f"{m['contact_force_true_n']['mean']:.3f} ± "
                       f"{m['contact_force_true_n']['std']:.3f} N", "~10 N measured at contact (A.2 IV, impedance)",
                       "target 10 ± 0.2 N; simulator contact force"),
            Comparison("|estimate − true contact force|, max after 1 s", f"{m['estimate_error_max_n']:.3f} N", "—",
                       "target ≤ 0.5 N; the seed has no ground truth"),
        ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures)
