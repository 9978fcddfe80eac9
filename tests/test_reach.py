"""The reachability check (sim/reach.py): inverse kinematics over task points, refusing mazes and
devices the arm cannot serve before any physics runs."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.experiments.device_tasks import TASK_DEVICES
from tactile_skills.experiments.maze import check_maze_reach, maze_options
from tactile_skills.experiments.workcell import (
    LEVER_TOOL,
    PEG_TOOL,
    TABLE_TOP,
    check_device_reach,
    device_task_points,
)
from tactile_skills.robot.safety import SafetyLimits
from tactile_skills.sim.devices import DeviceFixture, device_types, load_exemplar
from tactile_skills.sim.devices.base import device_file
from tactile_skills.sim.reach import HEADROOM, POSITION_TOL, Reach, TaskPoint, check_scene
from tactile_skills.sim.scene import Scene, SceneConfig

#: A serpentine maze 11 cells wide (x, away from the robot) and 9 deep (y): at the default 5 cm
#: cell its first column lies 0.28 m in front of the base, where the elbow (joint 4) runs out of
#: fold; on physics it stops with ``joint_position_limit joint 4`` (and at 4.4 cm it runs through).
WIDE_MAZE = """\
###########
#S........#
#########.#
#.........#
#.#########
#.........#
#########.#
#G........#
###########
"""
FIT = re.compile(r"a cell size of ≤ (\d\.\d{3}) m fits$")


@pytest.fixture(scope="module")
def probe_reach() -> Reach:
    return Reach(Scene.from_config(SceneConfig.model_validate({"robot": {"tool": {"type": "probe"}}})))


def test_a_point_in_front_of_the_start_pose_is_reached(probe_reach: Reach) -> None:
    reach = probe_reach
    p0, quat = reach.tcp_pose(reach.q0)
    point = TaskPoint.of("ahead", p0 + np.array([0.08, -0.05, -0.1]), [quat])
    result = reach.check([point])[0]
    assert result.reachable and not result.joints_on_bound
    p, q = reach.tcp_pose(result.q)
    assert np.linalg.norm(p - point.position) < POSITION_TOL
    assert abs(float(q @ quat)) > np.cos(np.radians(0.5) / 2)
    assert np.all(result.q >= reach.lower) and np.all(result.q <= reach.upper)
    reach.require([point], "test")  # no error


def test_the_bounds_keep_the_safety_margin_and_headroom(probe_reach: Reach) -> None:
    margin = SafetyLimits().joint_margin + HEADROOM
    assert probe_reach.lower[3] == pytest.approx(-3.0718 + margin)
    assert probe_reach.upper[3] == pytest.approx(-0.0698 - margin)


def test_a_point_far_outside_is_refused_with_its_name(probe_reach: Reach) -> None:
    quat = probe_reach.start_quat
    near = TaskPoint.of("near", probe_reach.tcp_pose(probe_reach.q0)[0], [quat])
    far = TaskPoint.of("the far corner", (1.3, 0.4, 0.1), [quat])
    results = probe_reach.check([near, far])
    assert results[0].reachable and not results[1].reachable
    assert results[1].position_error > 0.2
    with pytest.raises(ConfigError) as err:
        probe_reach.require([near, far, TaskPoint.of("another", (0.0, 1.5, 0.1), [quat])], "fixture x")
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith("fixture x: the far corner at (1.300, 0.400, 0.100) m is out of the arm's reach "
                              "(tool pointing down, ")


@pytest.mark.parametrize("layout", sorted(p.stem for p in data_path("mazes").glob("*.txt")))
def test_the_packaged_mazes_fit(layout: str) -> None:
    check_maze_reach(layout, 0.05)


def test_a_maze_too_wide_is_refused_in_one_line_with_a_cell_size_that_fits(tmp_path: Path) -> None:
    path = tmp_path / "wide.txt"
    path.write_text(WIDE_MAZE)
    ctx = ExperimentContext(out_dir=tmp_path, options={"layout": str(path)})
    with pytest.raises(ConfigError) as err:
        maze_options(ctx, "seed_maze")
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"maze layout {path}: cells (3,1), (4,1), (5,1) are out of the arm's reach at cell "
                              "size 0.05 m (tool pointing down, joint 4 at its limit); ")
    match = FIT.search(message)
    assert match is not None, message
    fit = float(match.group(1))
    assert 0.035 <= fit < 0.05
    check_maze_reach(str(path), fit)  # the suggested size really fits
    assert maze_options(ExperimentContext(out_dir=tmp_path, options={"layout": str(path), "cell": str(fit)}),
                        "seed_maze") == (str(path), fit)
    with pytest.raises(ConfigError, match="out of the arm's reach"):
        check_maze_reach(str(path), fit + 0.003)


def _placements(kind: str) -> list[tuple[str, DeviceFixture]]:
    """Every packaged exemplar of ``kind`` at the corners of the experiments' placement range."""
    yaw = dict(TASK_DEVICES.values()).get(kind, 180.0)
    out = []
    for i in range(1, len(device_file(kind).exemplars) + 1):
        for dx, dy, dyaw in ((0.0, 0.0, 0.0), (-0.03, -0.05, -20.0), (0.03, 0.05, 20.0), (0.03, -0.05, 20.0)):
            fixture = load_exemplar(kind, i, name="dev", pos=(0.5 + dx, dy, TABLE_TOP), euler_deg=(0, 0, yaw + dyaw))
            out.append((f"{kind}#{i}", fixture))
    return out


@pytest.mark.parametrize("kind", device_types())
def test_the_task_points_of_the_packaged_devices_are_reached(kind: str) -> None:
    devices = _placements(kind)
    check_device_reach(devices, LEVER_TOOL if kind.startswith("hca") else PEG_TOOL)


def test_a_device_placed_where_the_tool_cannot_serve_it_is_refused() -> None:
    lid = load_exemplar("car_socket", 1, name="dev", pos=(0.5, 0.0, TABLE_TOP), euler_deg=(0, 0, 180))
    with pytest.raises(ConfigError, match=r"^car_socket#1 \(socket_lid at \(0\.500, 0\.000, 0\.040\) m, yaw 180°\): "
                       r"the tab at \(.*\) m is out of the arm's reach \(peg 20° below the horizontal, "
                       r"joints? .*6.* at (its|their) limits?\)$"):
        check_device_reach([("car_socket#1", lid)], PEG_TOOL)
    far = load_exemplar("hca_a", 1, name="dev", pos=(0.85, 0.0, TABLE_TOP), euler_deg=(0, 0, 180))
    with pytest.raises(ConfigError, match=r"^hca_a#1 .*: the gap at .* is out of the arm's reach"):
        check_device_reach([("hca_a#1", far)], LEVER_TOOL)


def test_a_scene_check_covers_mazes_and_devices() -> None:
    def scene(fixture: Mapping[str, object], tool: str) -> Scene:
        return Scene.from_config(SceneConfig.model_validate({"robot": {"tool": {"type": tool}},
                                                             "fixtures": [fixture]}))

    maze = {"type": "maze", "name": "maze", "layout": "seed_maze", "pos": [0.48, 0.0, 0.09]}
    check_scene(scene(maze, "probe"), device_task_points)
    with pytest.raises(ConfigError, match=r"^maze layout .*seed_maze\.txt: cells? .* out of the arm's reach at cell "
                       r"size 0\.05 m .*; a cell size of ≤ 0\.0\d\d m fits$"):
        check_scene(scene({**maze, "pos": [0.75, 0.0, 0.09]}, "probe"), device_task_points)
    hca = {"type": "hca", "name": "dev", "device_type": "hca_a", "exemplar": 1, "pos": [0.9, 0.0, 0.04],
           "euler_deg": [0, 0, 180]}
    check_scene(scene(hca, "lever_blade"))  # no callback: devices are not checked
    check_scene(Scene.from_yaml(data_path("scenes", "press_box.yaml")), device_task_points)  # nothing to reach
    with pytest.raises(ConfigError, match=r"^fixture dev \(hca\): the gap at"):
        check_scene(scene(hca, "lever_blade"), device_task_points)


def _never(*args: object, **kwargs: object) -> object:
    raise AssertionError("a run started although the reach check should have refused it")


@pytest.mark.parametrize("name", ["levering", "levering-demo", "lid", "rocking"])
def test_the_device_experiments_refuse_before_any_run(name: str, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import tactile_skills.experiments.device_tasks as device_tasks
    import tactile_skills.experiments.levering as levering
    from tactile_skills.experiments.base import get_experiment

    def too_far(fixture: object, rng: np.random.Generator, yaw_deg: float = 180.0) -> object:
        return fixture.model_copy(update={"name": "dev", "pos": (0.95, 0.0, TABLE_TOP),  # type: ignore[attr-defined]
                                          "euler_deg": (0.0, 0.0, yaw_deg)})

    for module in (levering, device_tasks):
        monkeypatch.setattr(module, "placed", too_far)
        monkeypatch.setattr(module, "parallel_map", _never)
    monkeypatch.setattr(levering, "run_lever_trial", _never)
    ctx = ExperimentContext(out_dir=tmp_path, quick=True, options={"count": "1"})
    with pytest.raises(ConfigError, match=r"\(.* at \(0\.950, 0\.000, 0\.040\) m, yaw .*\): the .* is out of the arm's "
                       r"reach"):
        get_experiment(name).run(ctx)


@pytest.mark.parametrize("name", ["maze", "maze-locked"])
def test_the_maze_experiments_refuse_before_any_run(name: str, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import tactile_skills.experiments.maze as maze
    from tactile_skills.experiments.base import get_experiment

    path = tmp_path / "wide.txt"
    locked = WIDE_MAZE.replace("#S.", "#SK", 1).replace("#G.", "#GL", 1)  # key on the way, gate before G
    path.write_text(locked if name == "maze-locked" else WIDE_MAZE)
    monkeypatch.setattr(maze, "build_rig", _never)
    ctx = ExperimentContext(out_dir=tmp_path, quick=True, options={"layout": str(path)})
    with pytest.raises(ConfigError, match=r"^maze layout .*: cells .* are out of the arm's reach"):
        get_experiment(name).run(ctx)
