"""Device models in the workcell: HCA, car-socket lid, smoke detector; exemplars and the generator.

Every signal here comes out of the physics: forces are applied with ``xfrc_applied`` and the
latches let go because MuJoCo's constraint forces exceed their strength.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import make_robot
from tactile_skills.errors import ConfigError
from tactile_skills.sim.devices import (
    Device,
    DeviceFixture,
    Hca,
    HcaDevice,
    SmokeDetectorDevice,
    SocketLidDevice,
    device_types,
    exemplar_params,
    generator,
    load_exemplar,
)
from tactile_skills.sim.devices.base import device_file, nominal_fixture
from tactile_skills.sim.devices.generator import Variation, generate_exemplars
from tactile_skills.sim.fixtures import Fixture
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene

TABLE = {"type": "table", "name": "table", "pos": [0.55, 0.0, 0.0], "size": [0.6, 0.9, 0.04]}
ON_TABLE = (0.5, 0.0, 0.04)
G = 9.81
ALL_EXEMPLARS = [(t, i) for t in device_types() for i in range(1, len(device_file(t).exemplars) + 1)]


def workcell(device: Fixture | dict, tool: dict | None = None) -> tuple[MujocoRobot, Device]:
    robot = make_robot(tool=tool, fixtures=[TABLE, device])
    fixture = robot.scene.config.fixtures[1]
    assert isinstance(fixture, DeviceFixture)
    return robot, fixture.attach(robot)


def step(robot: MujocoRobot, seconds: float, wrench_on: tuple[int, np.ndarray, np.ndarray] | None = None) -> None:
    """Run with zero arm torque; ``wrench_on = (body, force, point)`` applies a force (N, world) at a point."""
    d = robot.data
    for _ in range(round(seconds / robot.dt)):
        robot.read()
        d.xfrc_applied[:] = 0.0
        if wrench_on is not None:
            body, force, point = wrench_on
            d.xfrc_applied[body, :3] = force
            d.xfrc_applied[body, 3:] = np.cross(point - d.xipos[body], force)
        robot.write(np.zeros(7))


def test_packaged_types_and_exemplars() -> None:
    types = device_types()
    assert {"hca_a", "hca_b", "hca_c", "car_socket", "smoke_detector"} <= set(types)
    hcas = [t for t in types if device_file(t).type == "hca"]
    assert len(hcas) >= 3 and all(len(device_file(t).exemplars) >= 5 for t in hcas)
    geometries = {(exemplar_params(t, 1)["casing"]["length"], exemplar_params(t, 1)["gap"]) for t in hcas}
    assert len(geometries) == len(hcas)  # different geometry per type
    for t in hcas:  # exemplars span good to worn: weaker latches down the list
        held = [sum(s * (1 - w) for s, w in zip(f.latch_strengths(), f.latch_wears(), strict=True))
                for f in (load_exemplar(t, i) for i in range(1, 6))]
        assert held == sorted(held, reverse=True) and held[-1] < 0.5 * held[0]


@pytest.mark.parametrize(("device_type", "exemplar"), ALL_EXEMPLARS)
def test_every_exemplar_builds_with_the_panda_and_rests_latched(device_type: str, exemplar: int) -> None:
    robot, device = workcell(load_exemplar(device_type, exemplar, name="dev", pos=ON_TABLE, euler_deg=(0, 0, 20)))
    assert robot.scene.model.body("dev").id > 0 and robot.scene.model.site("dev_frame").id >= 0
    step(robot, 0.5)
    assert not any(device.released())
    if isinstance(device, HcaDevice):
        assert device.pcb_displacement() < 2e-4
    elif isinstance(device, SmokeDetectorDevice):
        assert device.battery_displacement() < 2e-4 and device.damage() == [device.fixture.latch_wear] * 2
    else:
        assert isinstance(device, SocketLidDevice) and abs(device.hinge_angle()) < np.radians(0.5)
    json.dumps(device.truth())


def test_hca_object_frame_and_sites() -> None:
    fx = load_exemplar("hca_a", 1, name="hca", pos=ON_TABLE, euler_deg=(0, 0, 90))
    robot, device = workcell(fx)
    m, d = robot.model, robot.data
    R = d.site_xmat[m.site("hca_frame").id].reshape(3, 3)
    gap, fulcrum = d.site_xpos[m.site("hca_gap").id], d.site_xpos[m.site("hca_fulcrum").id]
    pcb = d.xpos[m.body("hca_pcb").id]
    x_axis = R[:, 0]
    np.testing.assert_allclose(x_axis, [0, 1, 0], atol=1e-9)  # object x follows the fixture's yaw
    assert (pcb - gap) @ x_axis > 0  # +x points from the gap toward the PCB
    assert fulcrum[2] - gap[2] == pytest.approx(fx.casing.wall_height)
    assert (gap - fulcrum) @ x_axis == pytest.approx(fx.gap / 2)
    pos, _ = device.pcb_pose()
    np.testing.assert_allclose(pos, fx.pcb_centre, atol=2e-4)


@pytest.mark.parametrize("exemplar", [1, 5])
def test_pcb_stays_until_pulled_with_more_than_its_latches_hold(exemplar: int) -> None:
    fx = load_exemplar("hca_a", exemplar, name="hca", pos=ON_TABLE)
    assert isinstance(fx, Hca)
    robot, device = workcell(fx)
    assert isinstance(device, HcaDevice)
    hold = sum(s * (1 - w) for s, w in zip(fx.latch_strengths(), fx.latch_wears(), strict=True))
    weight = fx.pcb.mass * G
    pcb = device.pcb_body

    def pull(force: float, seconds: float) -> None:
        step(robot, seconds, (pcb, np.array([0.0, 0.0, force]), robot.data.xipos[pcb].copy()))

    step(robot, 0.3)
    pull(0.9 * hold + weight, 0.3)
    assert not any(device.released()) and device.pcb_displacement() < 1e-3
    pull(1.1 * hold + weight, 0.02)
    assert device.pcb_free()
    assert all(ld >= s * (1 - w) for ld, s, w in zip([lt.release_load for lt in device.latches],
                                                     fx.latch_strengths(), fx.latch_wears(), strict=True))
    pull(2.0 * weight, 0.6)  # a gentle lift now takes it out
    assert device.pcb_out()
    robot.reset()
    step(robot, 0.05)
    assert not any(device.released()) and device.pcb_displacement() < 2e-4


def test_lifting_the_gap_edge_opens_the_near_latches_first() -> None:
    fx = load_exemplar("hca_a", 1, name="hca", pos=ON_TABLE)
    assert isinstance(fx, Hca)
    robot, device = workcell(fx)
    assert isinstance(device, HcaDevice)
    pcb = device.pcb_body
    step(robot, 0.2)
    force = 0.0
    while not any(device.released()):
        force += 0.05
        edge = robot.data.xpos[pcb] + robot.data.xmat[pcb].reshape(3, 3) @ [-fx.pcb.length / 2, 0, 0]
        step(robot, 0.001, (pcb, np.array([0.0, 0.0, force]), edge))
    near = [lt.edge in ("left", "right") and lt.offset < 0 for lt in fx.latches]
    assert device.released() == near
    # The lever's advantage over the far latches: less than the pull-out force of all four.
    assert force < 0.5 * sum(fx.latch_strengths())


def test_lid_stays_closed_until_its_latch_lets_go_then_swings() -> None:
    robot, device = workcell({"type": "socket_lid", "name": "sock", "pos": list(ON_TABLE)}, tool={"type": "peg"})
    assert isinstance(device, SocketLidDevice)
    tab = robot.model.site("sock_tab").id
    lid = device.lid_body
    step(robot, 0.2)
    force, angles = 0.0, []
    while not device.all_released():
        force += 0.01  # 10 N/s under the tab
        step(robot, 0.001, (lid, np.array([0.0, 0.0, force]), robot.data.site_xpos[tab].copy()))
        angles.append(device.hinge_angle())
        assert force < 20.0
    assert max(angles) < np.radians(0.5)  # closed while latched
    assert device.latches[0].release_load == pytest.approx(device.fixture.latch_strength, rel=0.05)
    step(robot, 0.5, (lid, np.array([0.0, 0.0, 0.05]), robot.data.site_xpos[tab].copy()))
    assert device.hinge_angle() > np.radians(10)  # a light push now swings it open
    step(robot, 1.5)
    assert device.hinge_angle() < np.radians(2)  # and its spring closes it again, unlatched


def test_smoke_detector_contacts_fatigue_only_above_the_threshold() -> None:
    robot, device = workcell({"type": "smoke_detector", "name": "sd", "pos": list(ON_TABLE)})
    assert isinstance(device, SmokeDetectorDevice)
    fx = device.fixture
    battery = device.battery_body

    def rock(amplitude: float, periods: int, hz: float = 2.0) -> None:
        for i in range(round(periods / hz / robot.dt)):
            f = amplitude * np.sin(2 * np.pi * hz * i * robot.dt)
            step(robot, robot.dt, (battery, np.array([f, 0.0, 0.0]), robot.data.xipos[battery].copy()))

    step(robot, 0.2)
    rock(1.8 * fx.fatigue_threshold, 3)  # each contact carries ~0.9 F_th
    assert device.damage() == [0.0, 0.0] and [c.cycles for c in device.contacts] == [0, 0]
    amplitude = 4.0 * fx.fatigue_threshold  # ~2 F_th per contact
    rock(amplitude, 4)
    cycles = [c.cycles for c in device.contacts]
    assert cycles == [8, 8]  # a push each way per period
    per_cycle = device.contacts[0].cycle_damage(amplitude / 2)
    np.testing.assert_allclose(device.damage(), 8 * per_cycle, rtol=0.15)
    assert not device.battery_free()
    rock(1.6 * fx.latch_strength, 3)
    assert device.battery_free()
    rock(1.0, 2)
    assert device.battery_displacement() > 0.005  # nothing holds it any more


YAML_ERRORS = [
    ("{type: hca, name: h, pcb: {width: 0.05}}", "pcb.width 0.05 m is wider than the casing"),
    ("{type: hca, name: h, gap: 0.001}", "gap 0.001 m is narrower than the 0.002 m lever blade"),
    ("{type: hca, name: h, gap: 0.02}", "exceed the interior length"),
    ("{type: hca, name: h, latch_strength: -3}", "latch_strength"),
    ("{type: hca, name: h, latch_wear: 1.5}", "latch_wear"),
    ("{type: hca, name: h, latches: [{edge: left, strength: -1}]}", "latches.0.strength"),
    ("{type: hca, name: h, latches: [{edge: left, offset: 0.06}]}", "latches.0.offset 0.06 m is off the PCB's left"),
    ("{type: hca, name: h, latches: [{edge: top}]}", "latches.0.edge"),
    ("{type: hca, name: h, latches: []}", "latches"),
    ("{type: hca, name: h, casing: {wall_height: 0.004}}", "casing.wall_height"),
    ("{type: hca, name: h, pcb: {overhang: 0.1}}", "pcb.overhang"),
    ("{type: hca, name: h, device_type: nope, exemplar: 1}", "'nope' has no packaged exemplars; known: car_socket"),
    ("{type: hca, name: h, device_type: hca_a, exemplar: 9}", "choose 1 … 5"),
    ("{type: hca, name: h, exemplar: 1}", "name the device_type"),
    ("{type: socket_lid, name: s, device_type: hca_a, exemplar: 1}", "'hca_a' is a 'hca' device"),
    ("{type: socket_lid, name: s, protrusion: 0.002}", "no room under the tab"),
    ("{type: socket_lid, name: s, lid_radius: 0.01}", "does not cover the socket"),
    ("{type: smoke_detector, name: s, fatigue_threshold: 30}", "must be below latch_strength"),
    ("{type: smoke_detector, name: s, battery_xy: [0.03, 0]}", "does not fit on the PCB"),
]


@pytest.mark.parametrize(("fixture", "needle"), YAML_ERRORS)
def test_impossible_devices_give_one_line_errors(tmp_path: Path, fixture: str, needle: str) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text(f"fixtures:\n  - {fixture}\n")
    with pytest.raises(ConfigError) as info:
        Scene.from_yaml(path)
    message = str(info.value)
    assert needle in message and "\n" not in message and str(path) in message


def test_a_scene_file_names_an_exemplar_and_overrides_it(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text("fixtures:\n  - {type: hca, name: hca, pos: [0.5, 0, 0.04], device_type: hca_b, exemplar: 4,\n"
                    "     gap: 0.0035, pcb: {mass: 0.03}}\n")
    fx = Scene.from_yaml(path).config.fixture("hca")
    assert isinstance(fx, Hca)
    nominal = exemplar_params("hca_b", 4)
    assert fx.exemplar == 4 and fx.device_type == "hca_b"
    assert fx.gap == 0.0035 and fx.pcb.mass == 0.03
    assert fx.pcb.length == nominal["pcb"]["length"] and fx.latch_wear == nominal["latch_wear"]


def test_generator_is_reproducible_and_scatters_around_the_nominal() -> None:
    a = generate_exemplars("hca_a", 40, seed=3)
    assert a == generate_exemplars("hca_a", 40, seed=3)
    assert a[:5] == generate_exemplars("hca_a", 5, seed=3)
    assert a != generate_exemplars("hca_a", 40, seed=4)
    nominal = exemplar_params("hca_a", 1)
    gaps = np.array([f.gap for f in a if isinstance(f, Hca)])
    assert abs(gaps.mean() - nominal["gap"]) < 1e-4 and 5e-5 < gaps.std() < 4e-4
    wear = np.array([f.latch_wear for f in a])
    v = Variation()
    assert abs(wear.mean() - v.wear_alpha / (v.wear_alpha + v.wear_beta)) < 0.12
    strengths = np.array([f.latch_strength for f in a])
    assert abs(np.log(strengths / nominal["latch_strength"]).std() - v.strength_cv) < 0.06
    worn = max(a, key=lambda f: f.latch_wear)
    robot, device = workcell(worn.model_copy(update={"pos": ON_TABLE}))
    step(robot, 0.2)
    assert not any(device.released())


def test_generator_redraws_impossible_devices(monkeypatch: pytest.MonkeyPatch) -> None:
    wide = Variation(tolerance=0.002)  # hca_b: a 3 mm gap for a 2 mm blade, 3 mm of spare length
    devices = generate_exemplars("hca_b", 30, seed=0, variation=wide)
    assert len(devices) == 30 and min(f.gap for f in devices if isinstance(f, Hca)) >= 0.002
    with pytest.raises(ConfigError, match="known: "):
        generate_exemplars("no_such_device", 3, seed=0)
    monkeypatch.setattr(generator, "MAX_DRAWS", 0)
    with pytest.raises(ConfigError, match="impossible devices"):
        generate_exemplars("hca_b", 1, seed=0)


def test_mechanisms_run_without_a_robot() -> None:
    """A device's runtime is an ordinary Mechanism: it also steps with bare MuJoCo calls."""
    fx = load_exemplar("car_socket", 2, name="sock", pos=ON_TABLE)
    robot = make_robot(fixtures=[TABLE, fx])
    model, data = robot.model, robot.data
    device = fx.device(model, data)
    lid = model.body("sock_lid").id
    data.xfrc_applied[lid, 2] = 30.0
    for _ in range(50):
        device.before_step(model, data)
        mujoco.mj_step(model, data)
        device.after_step(model, data)
    assert device.all_released()


@pytest.mark.parametrize("device_type", ["hca_a", "car_socket", "smoke_detector"])
def test_the_nominal_fixture_has_the_types_cad_dimensions_at_the_exemplars_placement(device_type: str) -> None:
    exemplar = generate_exemplars(device_type, 1, seed=5, name="dev", pos=(0.5, 0.1, 0.02), euler_deg=(0, 0, 30))[0]
    nominal = nominal_fixture(exemplar)
    raw = device_file(device_type).nominal
    dims = [k for k in ("gap_centre", "gap", "tab_point", "tab_length", "battery_diameter", "battery_length")
            if k in raw]
    assert dims
    for key in dims:
        np.testing.assert_allclose(getattr(nominal, key), raw[key])  # the CAD value ...
    assert any(not np.allclose(getattr(exemplar, k), raw[k]) for k in dims)  # ... not the exemplar's
    assert (nominal.name, nominal.pos, nominal.euler_deg, nominal.device_type) == (
        exemplar.name, exemplar.pos, exemplar.euler_deg, device_type)
    unknown = exemplar.model_copy(update={"device_type": "my_own_type"})
    assert nominal_fixture(unknown) is unknown  # a type the package does not know describes itself
