"""The levering skill of seed A.7 §2.2–2.4 on simulated heat cost allocators.

Every phase must end on its own condition, measured by the robot (the recording's skill
signals), while the truth (latches, PCB) confirms what the skill concluded.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from tactile_skills import loop
from tactile_skills.config import validate
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.levering import LeverTrial, near_latches, run_lever_trial
from tactile_skills.experiments.workcell import VisionNoise, estimate_frame, workcell
from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import matrix_from_quat
from tactile_skills.log.recorder import Recording
from tactile_skills.sim.devices import Hca, HcaDevice, load_exemplar
from tactile_skills.skills.lever_detector import SuccessDetector
from tactile_skills.skills.levering import (
    LeverConfig,
    Levering,
    LeverPoses,
    LeverResult,
    LeverTarget,
    recall,
    remember,
)
from tactile_skills.store.memory import ContactPose, open_memory

PLACE = {"pos": (0.5, 0.0, 0.04), "euler_deg": (0.0, 0.0, 180.0)}
NO_NOISE = VisionNoise(position_std=0.0, height_std=0.0, yaw_std_deg=0.0)


def hca(device_type: str, exemplar: int) -> Hca:
    fx = load_exemplar(device_type, exemplar, name="dev").model_copy(update=PLACE)
    assert isinstance(fx, Hca)
    return fx


def lever(fx: Hca, offset_obj: tuple[float, float, float] = (0.0, 0.0, 0.0),
          config: LeverConfig | None = None) -> tuple[LeverResult, Recording, HcaDevice]:
    """One recorded initial run with the vision estimate shifted by ``offset_obj`` (m, object frame)."""
    robot, device = workcell(fx, {"type": "lever_blade"}, seed=0)
    assert isinstance(device, HcaDevice)
    truth = estimate_frame(fx, NO_NOISE, np.random.default_rng(0))
    frame = Pose(truth.p + truth.R @ np.asarray(offset_obj), truth.q)
    skill = Levering(LeverTarget(frame, fx.gap_centre, fx.gap, fx.pcb_top, fx.wall_top), config, dt=robot.dt)
    run = loop.run(robot, skill, CartesianImpedance(), max_duration=90.0)
    assert run.completed and run.skill_result is not None and run.recording is not None
    return run.skill_result, run.recording, device


def phase_end(rec: Recording, phase: str) -> int:
    """Index of the last tick of ``phase``."""
    return int(np.flatnonzero(rec.phases == phase)[-1])


@pytest.fixture(scope="module")
def initial_run() -> tuple[LeverResult, Recording, HcaDevice]:
    return lever(hca("hca_a", 1))


def test_each_search_phase_ends_on_its_contact(initial_run: tuple[LeverResult, Recording, HcaDevice]) -> None:
    result, rec, _ = initial_run
    cfg = LeverConfig()
    order = list(dict.fromkeys(rec.phases.tolist()))
    assert order[:6] == ["approach", "descend", "part_search", "fulcrum_search", "release", "lever"]
    d = phase_end(rec, "descend")
    assert rec.signal("skill.F_z")[d + 1] > cfg.f_max
    assert rec.signal("skill.F_z")[d - 200] < cfg.f_max  # no contact 0.2 s before
    assert rec.signal("state.p")[np.flatnonzero(rec.phases == "descend")[0], 2] - rec.signal("state.p")[d, 2] \
        >= cfg.d_z_min
    # The slide ends on F_x relative to its drag: the mean over 0.15 s once the tip has moved.
    slide = np.flatnonzero(rec.phases == "part_search")
    p = int(slide[-1])
    f_x = rec.signal("skill.F_x")
    x_obj = matrix_from_quat(initial_run[2].fixture.quat)[:, 0]
    x_tip = rec.signal("state.p")[slide] @ x_obj
    start = slide[0] + round(cfg.slide_settle * 1000)
    armed = int(slide[np.flatnonzero((np.arange(slide.size) >= start - slide[0])
                                     & (x_tip - x_tip[start - slide[0]] > cfg.slide_arm))[0]])
    drag = min(f_x[armed:armed + round(cfg.slide_baseline * 1000)].mean(), cfg.f_max)
    assert f_x[p + 1] - drag > cfg.f_max >= f_x[p - 50] - drag
    # The turn ends on the torque relative to its mean over the first degree, or on the tip's rise.
    turn = np.flatnonzero(rec.phases == "fulcrum_search")
    f = int(turn[-1])
    m_x = rec.signal("skill.M_x")
    baseline = m_x[turn[0]:turn[0] + round(cfg.fulcrum_tare_deg / cfg.rotate_speed_deg * 1000)].mean()
    rise = (rec.signal("state.p")[f + 1] - rec.signal("state.p")[turn[0]]) @ matrix_from_quat(
        initial_run[2].fixture.quat)[:, 2]
    assert m_x[f + 1] - baseline < -cfg.m_max or rise > cfg.fulcrum_rise
    assert m_x[f - 100] - baseline > -cfg.m_max  # not in contact 0.1 s before
    assert result.researches == 0 and result.poses is not None
    tilt = math.degrees(math.acos(-matrix_from_quat(result.poses.contact.quat)[2, 2]))
    assert 5.0 < tilt < cfg.fulcrum_angle_max_deg  # the blade leans on the wall's edge


def test_levering_ends_on_the_torque_drop_that_the_latches_cause(
        initial_run: tuple[LeverResult, Recording, HcaDevice]) -> None:
    result, rec, device = initial_run
    assert result.success and result.reason == "torque_drop"
    lever_ticks = np.flatnonzero(rec.phases == "lever")
    t_verdict = rec.t[0] + result.total_s
    k = int(np.searchsorted(rec.t, t_verdict))
    assert rec.signal("skill.drop")[k] > LeverConfig().m_max
    near = [lt for lt, n in zip(device.latches, near_latches(device), strict=True) if n]
    assert all(lt.released for lt in near)
    release = min(lt.release_time for lt in near if lt.release_time is not None)
    assert release <= t_verdict <= release + 0.1  # the verdict follows the first release
    assert rec.t[lever_ticks[0]] < t_verdict
    assert result.peak_m_x < -2 * LeverConfig().m_max
    assert math.degrees(result.amplitude) == pytest.approx(10.0, abs=0.5)  # g(t) + A, A = 10°


def test_the_detector_replayed_on_the_recorded_run_fires_where_the_skill_did(
        initial_run: tuple[LeverResult, Recording, HcaDevice]) -> None:
    result, rec, _ = initial_run
    cfg = LeverConfig()
    ticks = np.flatnonzero(rec.phases == "lever")
    det = SuccessDetector(cfg.m_max, cfg.window, 0.001, math.radians(cfg.alpha_rate_tol_deg))
    alpha = rec.signal("skill.alpha")[ticks]
    det.reset(float(alpha[0]) - math.radians(cfg.delta_alpha_max_deg))
    phi = rec.signal("skill.phi")[ticks]
    pushing = np.gradient(phi) > 0.0
    rate = np.gradient(alpha, 0.001)
    fired = next(i for i in range(ticks.size) if det.update(float(rec.signal("skill.M_x")[ticks[i]]),
                                                            bool(pushing[i]), float(alpha[i]), float(rate[i])))
    assert rec.t[ticks[fired]] == pytest.approx(rec.t[0] + result.total_s, abs=0.02)


def test_a_descent_onto_the_pcb_is_searched_again_with_eq_25() -> None:
    fx = hca("hca_a", 3)
    result, rec, device = lever(fx, offset_obj=(0.004, 0.0, 0.0))  # vision puts the gap over the PCB's edge
    assert result.researches >= 1 and "research" in rec.phases
    first = np.flatnonzero(rec.phases == "descend")[0]
    stop = first + int(np.argmax(rec.phases[first:] != "descend"))
    travel = rec.signal("state.p")[first, 2] - rec.signal("state.p")[stop, 2]
    assert travel < LeverConfig().d_z_min  # stopped on the PCB, short of the floor
    assert result.success and all(r for r, n in zip(device.released(), near_latches(device), strict=True) if n)


def test_without_a_part_the_search_gives_up_at_its_limit() -> None:
    fx = hca("hca_b", 1)
    # vision 10 cm off to the side: the tip lands on the bare table (no touch-off: there is no part to touch)
    cfg = LeverConfig(search_distance=0.006, touch_off=False)
    floor = fx.casing.floor_thickness
    result, rec, device = lever(fx, offset_obj=(0.0, 0.1, -floor), config=cfg)
    assert not result.success and result.reason == "part_not_found"
    x_obj = matrix_from_quat(fx.quat)[:, 0]
    # The tip slides the whole search distance (its reference leads it by the stiction deadband).
    travel = np.ptp(rec.signal("state.p")[rec.phases == "part_search"] @ x_obj)
    assert cfg.search_distance - 0.0005 < travel < cfg.search_distance + 0.001
    assert not any(device.released())


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("d_z_min", 0.03, "must be below approach_height"),
    ("stiffness", (1000.0, 500.0, 1000.0, 150.0, 150.0, 150.0), "equal within"),
    ("amplitude_deg", -1.0, "amplitude_deg"),
])
def test_bad_parameters_are_refused_in_one_line(field: str, value: Any, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        validate(LeverConfig, {field: value}, "levering")
    assert needle in str(info.value) and "\n" not in str(info.value)


@pytest.mark.slow
def test_learn_then_reuse_on_two_device_types(tmp_path: Any) -> None:
    # franka sensing, 0.5 mm vision: hca_b's blade has 0.5 mm of clearance each side, so at 1 mm an
    # adapted descent misses the gap about half the time and searches (the levering experiment
    # reports the 1 mm rates); this test is about the memory's prior taking the run straight in.
    noise = VisionNoise(position_std=0.0005, height_std=0.0005, yaw_std_deg=0.5)
    with open_memory(tmp_path / "memory.sqlite") as memory:
        for k, kind in enumerate(("hca_a", "hca_b")):
            fx = hca(kind, 2)
            initial = run_lever_trial(LeverTrial(fx, f"{kind}#2", None, noise, seed=10 + k))
            assert initial.levered and initial.verdict and initial.result is not None
            remember(memory, kind, initial.result)
            prior = recall(memory, kind)
            assert prior is not None and prior.amplitude == initial.result.amplitude
            adapted = run_lever_trial(LeverTrial(hca(kind, 4), f"{kind}#4", prior, noise, seed=20 + k))
            assert adapted.levered and adapted.verdict and adapted.result is not None
            assert adapted.result.adapted and not adapted.result.fell_back
            assert adapted.result.duration_s < initial.result.duration_s / 2
            remember(memory, kind, adapted.result)
            assert [o.success for o in memory.outcomes(kind, "levering")] == [True, True]
        assert recall(memory, "hca_c") is None


def test_the_memory_keeps_what_adapting_runs_learned(tmp_path: Any) -> None:
    def result(amplitude_deg: float, x: float, adapted: bool, fell_back: Any = "", success: bool = True) -> LeverResult:
        pose = ContactPose.of((x, 0.0, 0.002), (0.0, 1.0, 0.0, 0.0))
        return LeverResult(success, "torque_drop", adapted, fell_back, 0, 3.0, 6.0, math.radians(amplitude_deg),
                           -1.0, LeverPoses(pose, pose, pose), trajectory=np.zeros((4, 5)))

    with open_memory(tmp_path / "m.sqlite") as memory:
        assert recall(memory, "hca_x") is None
        remember(memory, "hca_x", result(10.2, -0.040, adapted=False))
        remember(memory, "hca_x", result(10.9, -0.041, adapted=True))  # went straight through: nothing new
        prior = recall(memory, "hca_x")
        assert prior is not None and math.degrees(prior.amplitude) == pytest.approx(10.2)
        assert prior.poses.contact.position[0] == pytest.approx(-0.040)
        remember(memory, "hca_x", result(12.5, -0.042, adapted=True, fell_back="lever"))  # had to adapt again
        remember(memory, "hca_x", result(11.0, -0.043, adapted=False))  # a smaller amplitude does not shrink it
        prior = recall(memory, "hca_x")
        assert prior is not None and math.degrees(prior.amplitude) == pytest.approx(12.5)
        assert prior.poses.contact.position[0] == pytest.approx(-0.043)
        remember(memory, "hca_x", result(20.0, -0.05, adapted=False, success=False))
        prior = recall(memory, "hca_x")
        assert prior is not None and math.degrees(prior.amplitude) == pytest.approx(12.5)
        assert [o.success for o in memory.outcomes("hca_x", "levering")] == [True, True, True, True, False]
