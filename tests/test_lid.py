"""Opening the car socket's lid with the peg (seed 5.4): force control, contact loss, the hinge."""

from __future__ import annotations

import math

import numpy as np

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.experiments.device_tasks import DeviceTrial, run_device_trial
from tactile_skills.experiments.workcell import VisionNoise, estimate_frame, workcell
from tactile_skills.geometry.frames import Pose
from tactile_skills.sim.devices import SocketLid, SocketLidDevice, load_exemplar
from tactile_skills.skills.lid import LidConfig, LidOpening, LidResult, LidTarget

PLACE = {"name": "dev", "pos": (0.5, 0.0, 0.04), "euler_deg": (0.0, 0.0, -90.0)}


def socket(exemplar: int) -> SocketLid:
    fx = load_exemplar("car_socket", exemplar).model_copy(update=PLACE)
    assert isinstance(fx, SocketLid)
    return fx


def test_the_lid_is_levered_open_and_the_hinge_confirms_it() -> None:
    # franka sensing with 0.5 mm vision: this seed's 1 mm draw is 2.6 mm off along x, past most of
    # the 5 mm tab, where the opening slips off it (the lid experiment reports the 1 mm rates).
    half_mm = VisionNoise(position_std=0.0005, height_std=0.0005, yaw_std_deg=0.5)
    out = run_device_trial(DeviceTrial("lid", socket(1), "car_socket#1", half_mm, seed=3))
    assert out.status == "completed" and out.verdict and out.success
    assert out.truth["latch_released"] and out.truth["max_hinge_angle_deg"] >= 30.0
    f_n, f_d = out.trace[:, 1], out.trace[:, 2]
    pressing = out.trace[:, 3] > 0.5
    assert f_n[pressing].max() >= 0.8 * socket(1).latch_strength  # the impulses grew to what the latch needed
    assert f_d[pressing].max() < LidConfig().f_max
    cfg = LidConfig()  # the verdict: the tip rose with the tab, or the pressed tab offered no contact after
    skill = out.skill
    assert skill["contacts"] >= 1 and (skill["rise"] > cfg.release_rise or skill["peak_force"] >= cfg.f_release)


def test_force_control_without_contact_stops_and_leaves_the_lid_closed() -> None:
    fx = socket(2)
    robot, device = workcell(fx, {"type": "peg"}, seed=0)
    assert isinstance(device, SocketLidDevice)
    truth = estimate_frame(fx, VisionNoise(position_std=0.0, height_std=0.0, yaw_std_deg=0.0), np.random.default_rng(0))
    frame = Pose(truth.p + np.array([0.0, 0.0, 0.01]), truth.q)  # vision 10 mm too high: the peg passes over the lid
    skill = LidOpening(LidTarget(frame, fx.tab_point, fx.tab_length, fx.hinge), dt=robot.dt)
    angles: list[float] = []
    run = loop.run(robot, skill, CartesianImpedance(), max_duration=40.0, on_tick=lambda s: angles.append(
        device.hinge_angle()))
    result = run.skill_result
    assert isinstance(result, LidResult) and run.recording is not None
    assert not result.success and result.reason == "no_contact" and result.contacts == 0
    rec = run.recording
    active = rec.signal("skill.force_control") > 0.5
    starts = np.flatnonzero(active[1:] & ~active[:-1]) + 1
    ends = np.flatnonzero(active[:-1] & ~active[1:]) + 1
    cfg = LidConfig()
    assert starts.size == ends.size == cfg.max_seeks + 1  # a first move up, then a seek per step in
    z = rec.signal("state.p")[:, 2]
    z_ref = rec.signal("reference.p_d")[:, 2]
    for a, b in zip(starts, ends, strict=True):  # the tip of each move up gave up after its seek distance
        assert cfg.seek_distance - 0.0005 <= z[b] - z[a] < cfg.seek_distance + 0.001
    x_tip = rec.signal("state.p")[starts] @ truth.R[:, 0]  # the tip is servoed onto each start
    np.testing.assert_allclose(np.diff(x_tip), -cfg.seek_step, atol=2 * cfg.position_tolerance)  # in toward the hinge
    stop = int(ends[-1])
    assert abs(z_ref[stop + 100] - z_ref[stop]) < 1e-4  # and held
    assert max(angles) < math.radians(1.0) and not device.all_released()
