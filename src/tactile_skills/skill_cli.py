"""``tactile skill ...``: run one skill on a chosen robot — the simulator or a real Franka.

``--robot sim`` (default) builds the MuJoCo workcell from ``--scene`` (default: the press demo
scene); ``--robot franka:<ip>`` connects through pylibfranka with the limits of
``--robot-config FILE`` (a :class:`~tactile_skills.robot.franka.FrankaConfig` YAML: collision
thresholds, workspace box and speed limit are required; ``host`` comes from ``--robot``).
The same skill and controller code runs on both.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from tactile_skills import loop
from tactile_skills.cli_support import fail, output_file
from tactile_skills.config import read_yaml, validate
from tactile_skills.control.base import Controller
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError, TactileError
from tactile_skills.robot.safety import SafetyLayer
from tactile_skills.robot.state import Robot, RobotState
from tactile_skills.skills.base import Skill, SkillRun
from tactile_skills.skills.moves import hold, move_to
from tactile_skills.skills.press import PressSkill

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Run one skill on the simulator or a real Franka.")

RobotOption = Annotated[str, typer.Option("--robot", help="sim, or franka:<ip> for a Franka (pylibfranka)")]
ConfigOption = Annotated[Path | None, typer.Option("--robot-config", help="FrankaConfig YAML (required for franka)")]
SceneOption = Annotated[Path | None, typer.Option("--scene", help="scene YAML for --robot sim")]
LogOption = Annotated[Path | None, typer.Option("--log", help="write the tick log (MCAP) here")]


@contextmanager
def open_robot(spec: str, robot_config: Path | None, scene: Path | None) -> Iterator[tuple[Robot, SafetyLayer]]:
    """The robot named by ``spec`` and the safety layer to run it with; closed on exit."""
    if spec == "sim":
        from tactile_skills.sim.mujoco_robot import MujocoRobot
        from tactile_skills.sim.scene import Scene

        sim_scene = Scene.from_yaml(scene or data_path("scenes", "press_box.yaml"))
        robot = MujocoRobot(sim_scene)
        try:
            yield robot, SafetyLayer(sim_scene.config.safety)
        finally:
            robot.close()
        return
    kind, _, host = spec.partition(":")
    if kind != "franka" or not host:
        raise ConfigError(f"--robot {spec!r}: write sim or franka:<ip>, e.g. --robot franka:172.16.0.2")
    if robot_config is None:
        raise ConfigError("--robot franka:... needs --robot-config FILE with collision thresholds, workspace "
                          "and tcp_speed_limit (see docs/franka.md)")
    from tactile_skills.robot.franka import FrankaConfig, FrankaRobot

    data = read_yaml(robot_config, "a FrankaConfig YAML file")
    if not isinstance(data, dict):
        raise ConfigError(f"{robot_config}: expected a mapping of FrankaConfig fields")
    config = validate(FrankaConfig, {**data, "host": host}, str(robot_config))
    with FrankaRobot(config) as franka:
        yield franka, franka.safety


class MoveBy:
    """Move the TCP by ``offset`` (m, in O) with a minimum-jerk reference, then hold."""

    name = "move"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def __init__(self, offset: np.ndarray, stiffness: float, speed: float, hold_s: float) -> None:
        self.offset = offset
        self.stiffness = np.array([stiffness] * 3 + [150.0] * 3)
        self.speed = speed
        self.hold_s = hold_s

    def run(self, state: RobotState) -> SkillRun[dict[str, Any]]:
        ref = Reference.hold(state, self.stiffness, phase="move")
        start = state.p.copy()
        state = yield from move_to(ref, state, start + self.offset, speed=self.speed)
        state = yield from hold(ref, state, self.hold_s, phase="hold")
        return {"moved_m": (state.p - start).round(5).tolist(), "error_m": float(np.linalg.norm(ref.p_d - state.p))}


def _run(spec: str, robot_config: Path | None, scene: Path | None, log: Path | None, skill: Skill[Any],
         controller: Controller, max_duration: float) -> None:
    try:
        if log is not None:
            output_file(log, "--log")
        with open_robot(spec, robot_config, scene) as (robot, safety):
            result = loop.run(robot, skill, controller, max_duration=max_duration, safety=safety,
                              metadata={"robot": spec, "skill": skill.name})
            timing = getattr(robot, "tick_timing", None)
    except TactileError as err:
        fail(err)
    if log is not None and result.recording is not None:
        result.recording.write_mcap(log)
    summary = result.summary()
    typer.echo(f"{skill.name} on {spec}: {summary['status']}"
               + (f" ({summary['stop_reason']}: {summary['detail']})" if summary["stop_reason"] else ""))
    if result.skill_result is not None:
        typer.echo(f"result: {result.skill_result}")
    if timing is not None:
        t = timing()
        typer.echo(f"our code per tick: median {t.median_us:.0f} µs, p99 {t.p99_us:.0f} µs over {t.ticks} ticks "
                   f"(CPU time: median {t.cpu_median_us:.0f} µs, p99 {t.cpu_p99_us:.0f} µs)")
    if not result.completed:
        raise typer.Exit(1)


@app.command()
def move(
    offset: Annotated[str, typer.Option("--offset", help="dx,dy,dz in metres (base frame)")] = "0.03,0,0",
    stiffness: Annotated[float, typer.Option("--stiffness", min=0.0, max=5000.0, help="N/m")] = 1000.0,
    speed: Annotated[float, typer.Option("--speed", min=0.001, max=0.3, help="m/s")] = 0.05,
    hold_s: Annotated[float, typer.Option("--hold", min=0.0, help="hold after the move (s)")] = 1.0,
    robot: RobotOption = "sim", robot_config: ConfigOption = None, scene: SceneOption = None, log: LogOption = None,
) -> None:
    """Move the TCP by an offset under Cartesian impedance control and hold."""
    try:
        parts = [float(v) for v in offset.split(",")]
        if len(parts) != 3:
            raise ValueError
    except ValueError:
        fail(ConfigError(f"--offset {offset!r}: write three numbers in metres, e.g. --offset 0.03,-0.02,0"))
    _run(robot, robot_config, scene, log, MoveBy(np.array(parts), stiffness, speed, hold_s), CartesianImpedance(),
         max_duration=60.0)


@app.command()
def press(
    target: Annotated[str, typer.Option("--target", help="x,y,z of the surface (m), roughly")] = "0.5,0,0.1",
    force: Annotated[float, typer.Option("--force", min=0.5, max=40.0, help="N")] = 10.0,
    seconds: Annotated[float, typer.Option("--seconds", min=0.5, help="press duration (s)")] = 2.0,
    robot: RobotOption = "sim", robot_config: ConfigOption = None, scene: SceneOption = None, log: LogOption = None,
) -> None:
    """Find a surface by touch and press it with a force under impedance control."""
    try:
        point = np.array([float(v) for v in target.split(",")])
        if point.shape != (3,):
            raise ValueError
    except ValueError:
        fail(ConfigError(f"--target {target!r}: write x,y,z in metres, e.g. --target 0.5,0,0.1"))
    skill = PressSkill(point, force=force, press_time=seconds, measure_window=min(1.0, seconds))
    _run(robot, robot_config, scene, log, skill, CartesianImpedance(), max_duration=60.0)
