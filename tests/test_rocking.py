"""Rocking a smoke detector's battery loose (seed 5.3): growing impulses, stop when it moves freely."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.experiments.device_tasks import DeviceTrial, run_device_trial
from tactile_skills.experiments.workcell import VisionNoise, estimate_frame, workcell
from tactile_skills.geometry.frames import Pose
from tactile_skills.sim.devices import SmokeDetector, SmokeDetectorDevice, load_exemplar
from tactile_skills.skills.rocking import RockConfig, Rocking, RockResult, RockTarget

PLACE = {"name": "dev", "pos": (0.5, 0.0, 0.04), "euler_deg": (0.0, 0.0, 0.0)}


def detector(exemplar: int) -> SmokeDetector:
    fx = load_exemplar("smoke_detector", exemplar).model_copy(update=PLACE)
    assert isinstance(fx, SmokeDetector)
    return fx


def test_growing_impulses_rock_the_battery_free() -> None:
    out = run_device_trial(DeviceTrial("rocking", detector(3), "smoke_detector#3", VisionNoise(), seed=2))
    assert out.status == "completed" and out.verdict and out.success
    assert out.truth["battery_free"] and all(out.truth["contacts_released"])
    cfg = RockConfig()
    f_cmd, side = out.trace[:, 2], out.trace[:, 4]
    on = f_cmd > 0.05
    starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    ends = np.flatnonzero(on & ~np.r_[on[1:], False])
    peaks = np.array([f_cmd[a:b + 1].max() for a, b in zip(starts, ends, strict=True)])
    sides = side[starts]
    middle = 1 + int(np.argmax(np.r_[sides[1:] == sides[:-1], True]))  # until the ends, pushed from one side
    assert middle >= 2 and peaks[0] == pytest.approx(cfg.f_start, rel=0.02)
    np.testing.assert_allclose(np.diff(peaks[:-1]), cfg.f_step, atol=0.3)  # growing impulses (the last may stop
    assert peaks[-1] <= peaks[-2] + cfg.f_step + 0.3                       # early: the battery moved freely) …
    assert np.all(sides[1:middle] == -sides[:middle - 1])  # … pushed back and forth
    assert out.skill["impulses"] == len(peaks) and out.skill["peak_force"] > cfg.f_start


def test_a_battery_that_is_not_there_is_lost_not_freed() -> None:
    fx = detector(1)
    robot, device = workcell(fx, {"type": "peg"}, seed=0)
    assert isinstance(device, SmokeDetectorDevice)
    truth = estimate_frame(fx, VisionNoise(position_std=0.0, height_std=0.0, yaw_std_deg=0.0), np.random.default_rng(0))
    frame = Pose(truth.p + truth.R @ np.array([0.0, 0.04, 0.0]), truth.q)  # vision 4 cm off along the battery
    skill = Rocking(RockTarget(frame, fx.battery_centre, fx.battery_diameter / 2, fx.battery_length), dt=robot.dt)
    run = loop.run(robot, skill, CartesianImpedance(), max_duration=30.0, record=False)
    result = run.skill_result
    assert isinstance(result, RockResult)
    assert not result.success and result.reason == "lost" and result.impulses == 0
    assert not any(device.released()) and device.damage() == [0.0, 0.0]
