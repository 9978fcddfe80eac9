"""The force-sensing model: profiles, the robot's own-model estimate, friction, offsets, drift, taring."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import make_robot
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.robot.sensing import (
    DEFAULT_PROFILE,
    PROFILES,
    ModelBasedEstimate,
    NoisyFilteredSignal,
    SensorConfig,
    sensor_profile,
)
from tactile_skills.robot.state import N_JOINTS, RobotState
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig, robot_model
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold
from tactile_skills.skills.tare import WrenchTare, tare

FREE: list = []


def physics_external_torque(d: mujoco.MjData) -> np.ndarray:
    """The exact external joint torque of the last step (the ``ideal`` path's formula)."""
    n = N_JOINTS
    return (d.qfrc_constraint[:n] + d.qfrc_smooth[:n] - d.qfrc_passive[:n] - d.qfrc_actuator[:n]
            + d.qfrc_bias[:n])


class Push:
    """A time-varying force on the tool (a person, an obstacle), through ``xfrc_applied``."""

    def __init__(self, body: int) -> None:
        self.body = body

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        data.xfrc_applied[self.body, :3] = [3.0 * np.sin(5.0 * data.time), 1.0, -4.0]

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        pass


def joint_hold(robot: MujocoRobot, q_d: np.ndarray, dq_d: np.ndarray | None = None, kp: float = 300.0,
               kd: float = 30.0, free: tuple[int, ...] = ()) -> np.ndarray:
    """A joint PD torque towards ``q_d`` (gravity is the backend's); joints in ``free`` get 0."""
    d = robot.data
    tau = kp * (q_d - d.qpos[:N_JOINTS]) + kd * ((0.0 if dq_d is None else dq_d) - d.qvel[:N_JOINTS])
    tau[list(free)] = 0.0
    return tau


# --- profiles and configuration ---------------------------------------------------------------


def test_the_default_profile_is_a_named_profile_and_ideal_is_the_old_configuration() -> None:
    assert SensorConfig() == sensor_profile(DEFAULT_PROFILE)
    ideal = sensor_profile("ideal")
    assert ideal.tau_ext_noise_std == 0.02 and ideal.tau_ext_cutoff_hz == 100.0
    assert ideal.tau_ext_bias == (0.0,) * 7 and ideal.tau_ext_offset_std == 0.0 and ideal.tau_ext_drift_std == 0.0
    assert not ideal.estimates_from_model and not ideal.has_friction
    franka = sensor_profile("franka")
    assert franka.estimates_from_model and franka.has_friction
    harsh = sensor_profile("harsh")
    assert harsh.model_mass_spread > franka.model_mass_spread and max(harsh.friction_coulomb) > max(
        franka.friction_coulomb)


def test_an_unknown_profile_is_a_one_line_config_error_naming_the_known_ones() -> None:
    with pytest.raises(ConfigError) as info:
        sensor_profile("frank")
    message = str(info.value)
    assert "'frank'" in message and "known: " + ", ".join(PROFILES) in message
    assert "\n" not in message


def test_a_bad_override_of_a_profile_is_a_one_line_config_error() -> None:
    with pytest.raises(ConfigError, match="tau_ext_cutoff_hz") as info:
        sensor_profile("franka", tau_ext_cutoff_hz=5000)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "profile", "check"),
    [
        ("sensors: franka", "franka", {"model_mass_spread": PROFILES["franka"]["model_mass_spread"]}),
        ("sensors: {profile: harsh, tau_ext_noise_std: 0.01}", "harsh",
         {"tau_ext_noise_std": 0.01, "friction_coulomb": PROFILES["harsh"]["friction_coulomb"]}),
        ("sensors: {tau_ext_noise_std: 0.0}", DEFAULT_PROFILE, {"tau_ext_noise_std": 0.0}),
        ("sensors: ideal", "ideal", {"tau_ext_offset_std": 0.0}),
    ],
)
def test_profiles_load_from_scene_files(tmp_path: Path, text: str, profile: str, check: dict) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    scene = Scene.from_yaml(path)
    sensors = scene.config.sensors
    assert sensors.profile == profile
    for key, value in check.items():
        assert getattr(sensors, key) == value
    # The plant's joints carry the profile's unmodelled friction, and only that.
    np.testing.assert_array_equal(scene.model.dof_frictionloss[scene.arm_dof], sensors.friction_coulomb)
    np.testing.assert_allclose(scene.model.dof_damping[scene.arm_dof], 1.0 + np.asarray(sensors.friction_viscous))


def test_an_unknown_profile_in_a_scene_file_names_the_file_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text("sensors: {profile: frank}")
    with pytest.raises(ConfigError) as info:
        Scene.from_yaml(path)
    message = str(info.value)
    assert str(path) in message and "unknown sensing profile 'frank'" in message and "\n" not in message


def test_a_robot_with_other_friction_than_its_scene_gets_its_own_plant() -> None:
    scene = Scene.from_config(SceneConfig(sensors=sensor_profile("ideal")))
    robot = MujocoRobot(scene, sensors=sensor_profile("franka"))
    assert robot.model is not scene.model
    np.testing.assert_array_equal(robot.model.dof_frictionloss[:N_JOINTS], PROFILES["franka"]["friction_coulomb"])
    np.testing.assert_array_equal(scene.model.dof_frictionloss, 0.0)  # the scene's plant is untouched
    franka_scene = Scene.from_config(SceneConfig(sensors=sensor_profile("franka")))
    back = MujocoRobot(franka_scene, sensors=sensor_profile("ideal"))
    np.testing.assert_array_equal(back.model.dof_frictionloss, 0.0)
    np.testing.assert_allclose(back.model.dof_damping[:N_JOINTS], 1.0)


# --- ideal: exactly the physics, noise and filter of before ----------------------------------


def test_ideal_is_the_physics_external_torque_through_the_seeded_noise_and_filter() -> None:
    robot = make_robot(tool={"type": "probe"}, fixtures=FREE, seed=3, sensors={"profile": "ideal"})
    assert robot.estimator is None and robot.model.dof_frictionloss.max() == 0.0
    robot.add_mechanism(Push(robot.model.body("tool").id))
    # The same chain, built independently: physics torque + N(0, 0.02) from the seed, 100 Hz.
    rng = np.random.default_rng(3)
    mirror = NoisyFilteredSignal(N_JOINTS, np.full(N_JOINTS, 0.02), np.zeros(N_JOINTS), 100.0, 0.001, rng)
    mirror.update(np.zeros(N_JOINTS))

    class Mirror:  # right after the physics step, where the robot's sensor model samples it
        def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
            pass

        def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
            mirror.update(physics_external_torque(data))

    robot.add_mechanism(Mirror())
    controller = CartesianImpedance()
    state = robot.read()
    ref = Reference.hold(state)
    for k in range(600):
        ref.p_d[2] = 0.3 + 0.03 * np.sin(0.004 * k)
        robot.write(controller.torque(state, ref))
        state = robot.read()
        np.testing.assert_array_equal(state.tau_ext, mirror.value)
    assert np.abs(state.tau_ext).max() > 0.5  # the push is measured


def test_the_own_model_estimate_without_errors_is_the_physics_one() -> None:
    """τ̂ = RNE_model(q, q̇, q̈) + I_a q̈ − d̂ − τ_J equals the physics' external torque exactly
    when the model is the plant's: the equation and its bookkeeping are right."""
    robot = make_robot(tool={"type": "probe"}, fixtures=FREE, sensors={"profile": "ideal", "tau_ext_noise_std": 0.0})
    robot.add_mechanism(Push(robot.model.body("tool").id))
    est = ModelBasedEstimate(robot_model(robot.scene.config.robot), robot.data, N_JOINTS)
    g_err = np.zeros(N_JOINTS)
    tau_hat = np.zeros(N_JOINTS)
    m, d = robot.model, robot.data
    q0 = d.qpos[:N_JOINTS].copy()
    for k in range(800):
        q_d = q0 + 0.3 * np.sin(0.003 * k)  # every joint moves, accelerating and decelerating
        d.ctrl[:N_JOINTS] = joint_hold(robot, q_d)
        est.gravity_error_into(g_err)
        assert np.abs(g_err).max() < 1e-9
        mujoco.mj_step2(m, d)
        est.external_torque_into(tau_hat)
        np.testing.assert_allclose(tau_hat, physics_external_torque(d), atol=1e-8)
        mujoco.mj_step1(m, d)
    assert np.abs(d.qvel[:N_JOINTS]).max() > 0.2


# --- model errors ------------------------------------------------------------------------------


def _gravity_errors(spread: float, seeds: range, q: np.ndarray | None = None) -> np.ndarray:
    scene = Scene.from_config(SceneConfig(robot={"tool": {"type": "probe"}}))
    out = []
    for seed in seeds:
        robot = MujocoRobot(scene, seed=seed, sensors=sensor_profile("ideal", model_mass_spread=spread))
        robot.reset(q)
        if robot.estimator is None:  # no spread: the exact path, no model of its own
            out.append(np.zeros(N_JOINTS))
            continue
        out.append(robot.estimator.gravity_error_into(np.zeros(N_JOINTS)).copy())
    return np.array(out)


def test_the_gravity_error_of_the_robot_model_scales_with_the_mass_spread() -> None:
    small = _gravity_errors(0.03, range(40))
    large = _gravity_errors(0.06, range(40))
    rms_small = np.sqrt((small**2).mean(axis=0))
    rms_large = np.sqrt((large**2).mean(axis=0))
    # Joint 2 carries the arm's weight: a 3 % spread of the link masses is ~0.1–1 N·m there.
    assert 0.1 < rms_small[1] < 1.5
    ratio = rms_large[1:4] / rms_small[1:4]
    assert np.all((ratio > 1.6) & (ratio < 2.4))  # the same draws scaled: linear in the spread
    assert np.abs(_gravity_errors(1e-12, range(2))).max() < 1e-9


def test_the_model_error_depends_on_the_configuration_and_is_drawn_per_robot() -> None:
    q_a = np.array([0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785])
    q_b = np.array([0.6, 0.3, -0.4, -1.6, 0.3, 1.8, 0.0])
    a = _gravity_errors(0.05, range(3), q_a)
    b = _gravity_errors(0.05, range(3), q_b)
    assert np.abs(a - b).max() > 0.1  # another pose, another offset
    assert np.abs(a[0] - a[1]).max() > 0.05  # another robot, other errors
    np.testing.assert_array_equal(a[0], _gravity_errors(0.05, range(1), q_a)[0])  # the seed fixes them


# --- joint friction ----------------------------------------------------------------------------

FRICTION = {"profile": "ideal", "tau_ext_noise_std": 0.0, "friction_coulomb": (0.5,) * 7,
            "friction_viscous": (0.4,) * 7}


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_unmodelled_friction_opposes_the_velocity_in_the_estimate(direction: float) -> None:
    """Joint 1 turns at ±0.4 rad/s: its estimate reads −(F_c + F_v q̇) sign-wise against q̇."""
    robot = make_robot(fixtures=FREE, sensors=FRICTION)
    assert robot.estimator is not None
    d = robot.data
    q0 = d.qpos[:N_JOINTS].copy()
    speed = 0.4 * direction
    readings, speeds = [], []
    for k in range(1200):
        t = 0.001 * k
        q_d, dq_d = q0.copy(), np.zeros(N_JOINTS)
        q_d[0] += speed * t
        dq_d[0] = speed
        robot.write(joint_hold(robot, q_d, dq_d))
        state = robot.read()
        if t > 0.6:
            readings.append(state.tau_ext[0])
            speeds.append(state.dq[0])
    tau, dq = np.array(readings), np.array(speeds)
    assert np.all(np.sign(dq) == direction)
    assert np.all(np.sign(tau) == -direction)
    np.testing.assert_allclose(tau, -(0.5 * direction + 0.4 * dq), atol=0.03)


def test_stiction_holds_a_joint_below_the_friction_level_and_the_estimate_reads_it() -> None:
    """At rest, 0.3 N·m on joint 1 (below F_c = 0.5 N·m) does not turn it; the friction that
    holds it reads as an external −0.3 N·m. 0.8 N·m breaks it loose, and it then reads −F_c − F_v q̇."""
    robot = make_robot(fixtures=FREE, sensors=FRICTION)
    d = robot.data
    q0 = d.qpos[:N_JOINTS].copy()

    def push(torque: float, ticks: int) -> tuple[np.ndarray, RobotState]:
        for _ in range(ticks):
            tau = joint_hold(robot, q0, free=(0,))
            tau[0] = torque
            robot.write(tau)
            state = robot.read()
        return d.qpos[:N_JOINTS].copy(), state

    q_start = d.qpos[0]
    q, state = push(0.3, 500)
    assert abs(q[0] - q_start) < 2e-4  # stuck: less than 0.2 mrad in 0.5 s
    assert abs(state.dq[0]) < 1e-3
    assert state.tau_ext[0] == pytest.approx(-0.3, abs=0.02)
    q, state = push(0.8, 400)
    assert q[0] - q_start > 0.01 and state.dq[0] > 0.05  # slides
    assert state.tau_ext[0] == pytest.approx(-(0.5 + 0.4 * state.dq[0]), abs=0.03)


# --- offsets, drift, noise ---------------------------------------------------------------------


def test_the_joint_offset_is_drawn_per_robot_with_its_configured_spread_and_shows_at_rest() -> None:
    scene = Scene.from_config(SceneConfig())
    sensors = sensor_profile("ideal", tau_ext_offset_std=0.2, tau_ext_bias=(0.1, 0, 0, 0, 0, 0, -0.1))
    offsets = np.array([MujocoRobot(scene, seed=s, sensors=sensors).tau_ext_offset for s in range(150)])
    assert np.std(offsets - sensors.tau_ext_bias, axis=0).mean() == pytest.approx(0.2, rel=0.1)
    assert np.mean(offsets[:, 0]) == pytest.approx(0.1, abs=0.05)
    robot = MujocoRobot(scene, seed=7, sensors=sensors)
    controller = CartesianImpedance()
    state = robot.read()
    ref = Reference.hold(state)
    taus = []
    for k in range(1000):
        robot.write(controller.torque(state, ref))
        state = robot.read()
        if k > 200:
            taus.append(state.tau_ext.copy())
    # Nothing touches the arm and the model is exact: the estimate at rest is the offset.
    np.testing.assert_allclose(np.mean(taus, axis=0), robot.tau_ext_offset, atol=0.01)


def test_the_drift_is_an_ornstein_uhlenbeck_process_with_the_configured_rate() -> None:
    sigma, t_d, dt, channels = 0.05, 20.0, 0.001, 4000
    sig = NoisyFilteredSignal(channels, 0.0, 0.0, 500.0, dt, np.random.default_rng(0), drift_std=sigma,
                              drift_time=t_d)
    zero = np.zeros(channels)
    start = sig.drift.copy()
    assert np.std(start) == pytest.approx(sigma, rel=0.05)  # starts stationary
    for _ in range(1000):  # 1 s
        sig.update(zero)
    step = sig.drift - start
    # Var(w(t + Δ) − w(t)) = 2 σ² (1 − exp(−Δ / T_d)): ≈ σ √(2 Δ / T_d) for Δ ≪ T_d.
    assert np.std(step) == pytest.approx(sigma * np.sqrt(2.0 * (1.0 - np.exp(-1.0 / t_d))), rel=0.06)
    assert np.std(sig.drift) == pytest.approx(sigma, rel=0.06)  # and stays stationary
    np.testing.assert_allclose(sig.value, sig.drift, atol=1e-3)  # the signal carries it


def test_without_drift_the_noise_of_a_seed_is_unchanged() -> None:
    a = NoisyFilteredSignal(7, 0.02, 0.0, 100.0, 0.001, np.random.default_rng(5))
    b = NoisyFilteredSignal(7, 0.02, 0.0, 100.0, 0.001, np.random.default_rng(5), drift_std=0.0,
                            drift_rng=np.random.default_rng(9))
    x = np.ones(7)
    for _ in range(2100):
        np.testing.assert_array_equal(a.update(x), b.update(x))


def test_the_noise_level_follows_the_configuration() -> None:
    sig = NoisyFilteredSignal(2000, 0.05, 0.0, 500.0, 0.001, np.random.default_rng(1))
    sig.update(np.zeros(2000))
    # A 500 Hz first-order filter at 1 kHz passes white noise of σ with σ √(a / (2 − a)).
    a = sig.alpha
    values = [sig.update(np.zeros(2000)).copy() for _ in range(50)]
    assert np.std(values) == pytest.approx(0.05 * np.sqrt(a / (2.0 - a)), rel=0.05)


# --- taring ------------------------------------------------------------------------------------


def test_a_tare_subtracts_the_mean_of_its_window() -> None:
    state = RobotState()
    t = WrenchTare()
    state.wrench_ext_O[:] = [9.0, 0, 0, 0, 0, 0]
    assert t.component(state, 0) == 9.0  # no baseline yet: the raw reading
    for v in (1.0, 2.0, 3.0):
        state.wrench_ext_O[:] = [v, -v, 2.0, 0, 0, 0.5]
        t.add(state)
    np.testing.assert_allclose(t.baseline, [2.0, -2.0, 2.0, 0, 0, 0.5])
    state.wrench_ext_O[:] = [12.0, -2.0, 2.0, 0, 0, 0.5]
    np.testing.assert_allclose(t.wrench(state), [10.0, 0, 0, 0, 0, 0])
    assert t.samples == 3
    t.clear()
    assert t.samples == 0 and not t.baseline.any()
    t_ft = WrenchTare("wrench_ft_tcp")
    state.wrench_ft_tcp[:] = 1.5
    t_ft.add(state)
    assert t_ft.component(state, 4) == 0.0


class TareThenHold:
    """Tare in free motion, then keep holding: returns the tare; the tared force is a signal."""

    name = "tare-then-hold"
    signal_names = ("f_tared",)

    def __init__(self) -> None:
        self.signals = np.zeros(1)

    def run(self, state: RobotState) -> SkillRun[WrenchTare]:
        ref = Reference.hold(state)
        state = yield from hold(ref, state, 0.3)
        state, t = yield from tare(ref, state, 0.2, settle=0.0)
        ref.phase = "after"
        for _ in range(500):
            self.signals[0] = float(np.linalg.norm(t.wrench(state)[:3]))
            state = yield ref
        return t


def test_taring_removes_the_free_motion_offset_of_the_franka_profile() -> None:
    robot = make_robot(tool={"type": "probe"}, fixtures=FREE, sensors={"profile": "franka"}, seed=1)
    result = loop.run(robot, TareThenHold(), CartesianImpedance(), max_duration=5.0)
    assert result.completed
    rec = result.recording
    assert rec is not None
    after = rec.phases == "after"
    raw = np.linalg.norm(rec.signal("state.wrench_ext_O")[after, :3], axis=1)
    tared = rec.signal("skill.f_tared")[after]
    assert raw.mean() > 1.0  # a franka arm at rest reads a newton or more
    assert tared.mean() < 0.15 and tared.max() < 0.4  # the tare takes it out (left: noise and drift)
    assert result.skill_result is not None
    assert np.linalg.norm(result.skill_result.baseline[:3]) == pytest.approx(raw.mean(), abs=0.15)


@pytest.mark.slow
def test_the_tared_press_estimate_is_within_ten_percent_of_truth_with_the_franka_profile() -> None:
    from tactile_skills.data import data_path
    from tactile_skills.experiments.press_box import press_once

    scene = Scene.from_yaml(data_path("scenes", "press_box.yaml"))
    for seed in (1, 2):  # seed 1: the raw estimate reads ~3 N in free motion above the box
        tared = press_once(scene, seed, sensors=sensor_profile("franka"), press_time=2.0).errors()
        assert tared is not None
        assert tared["tared"]["error_mean_rel"] < 0.10
        assert tared["tared"]["error_max_n"] < 1.0
    raw = press_once(scene, 1, sensors=sensor_profile("franka"), tare_time=0.0, press_time=2.0).errors()
    assert raw is not None
    # Untared, the free-motion offset is read as contact: the "press" pushes air.
    assert raw["true_mean_n"] < 1.0 and raw["raw"]["mean_n"] > 2.0


@pytest.mark.slow
def test_the_free_motion_error_of_the_franka_profile_is_a_few_newtons_and_depends_on_the_pose() -> None:
    from tactile_skills.data import data_path
    from tactile_skills.experiments.sensing import sweep, workspace_poses

    scene = Scene.from_yaml(data_path("scenes", "press_box.yaml"))
    result = sweep(scene, 0, "franka", workspace_poses(quick=True))
    assert result.status == "completed" and result.true_contact_max == 0.0
    both = np.concatenate([result.at_rest, result.moving])
    assert 0.7 < both.mean() < 5.0
    assert np.percentile(both, 95) < 10.0
    assert result.per_pose.max() > 1.5 * result.per_pose.min()
    ideal = sweep(scene, 0, "ideal", workspace_poses(quick=True))
    assert np.concatenate([ideal.at_rest, ideal.moving]).mean() < 0.2


def test_the_sensing_experiment_refuses_an_unknown_profile_in_one_line(tmp_path: Path) -> None:
    from tactile_skills.experiments.runner import run_experiment

    with pytest.raises(ConfigError) as info:
        run_experiment("sensing", tmp_path / "run", quick=True, options={"profiles": "ideal,frank"})
    assert "unknown sensing profile 'frank'" in str(info.value) and "\n" not in str(info.value)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_the_sensing_experiment_reports_free_motion_and_press_errors_per_profile(tmp_path: Path) -> None:
    import json

    from tactile_skills.experiments.runner import run_experiment

    out = run_experiment("sensing", tmp_path / "run", quick=True, seed=1, options={"profiles": "ideal,franka"})
    results = json.loads((out / "results.json").read_text())
    ideal, franka = results["profiles"]["ideal"], results["profiles"]["franka"]
    assert ideal["free_motion_n"]["all"]["p95"] < 0.3
    assert 0.7 < franka["free_motion_n"]["all"]["mean"] < 5.0
    assert franka["press"]["tared"]["error_mean_rel_max"] < 0.10
    assert franka["press"]["tared"]["pressed_air"] == 0
    # Robot 1's free-motion offset (~3 N up) exceeds the 2 N threshold: untared, it presses air.
    assert franka["press"]["untared"]["pressed_air"] == 1
    assert (out / "sensing.png").stat().st_size > 10_000
    assert "`franka`: free-motion" in (out / "report.md").read_text()
