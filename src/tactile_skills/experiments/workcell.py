"""The device workcell shared by the device experiments (levering, lid opening, rocking).

Every trial builds its own workcell — a table, the Panda with its tool, one device from
:mod:`tactile_skills.sim.devices` placed at a random pose — and hands the skill only what a
vision system would: the device's pose with noise (:class:`VisionNoise`) and the device type's
nominal dimensions. Before any run, :func:`check_device_reach` refuses placements whose task
points the arm cannot reach. The options every device experiment shares (``count``, ``noise``)
are read here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np
from pydantic import Field, NonNegativeFloat

from tactile_skills.config import Config, validate
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import quat_from_euler, quat_multiply
from tactile_skills.robot.sensing import SensorConfig
from tactile_skills.sim.devices import (
    Device,
    DeviceFixture,
    Hca,
    SmokeDetector,
    SocketLid,
)
from tactile_skills.sim.devices.base import nominal_fixture
from tactile_skills.sim.fixtures import Fixture
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.reach import Reach, TaskPoint
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.skills.lid import LidConfig
from tactile_skills.skills.object_frame import ObjectFrame

TABLE = {"type": "table", "name": "table", "pos": [0.55, 0.0, 0.0], "size": [0.6, 0.9, 0.04]}
TABLE_TOP = 0.04
DEVICE = "dev"
#: The tools of the levering runs and of the lid and rocking runs.
LEVER_TOOL: dict[str, Any] = {"type": "lever_blade"}
PEG_TOOL: dict[str, Any] = {"type": "peg"}
#: The force-sensing profile of the workcell: a real Franka's (:mod:`tactile_skills.robot.sensing`).
CELL_SENSING = "franka"
#: Robot time after which a device run is cut off (s).
MAX_RUN_S = 150.0
D = TypeVar("D", bound=DeviceFixture)


class VisionNoise(Config):
    """Error of the vision estimate of a device's pose (1 σ, drawn per run).

    Attributes:
        position_std: along each horizontal axis (m).
        height_std: along z (m).
        yaw_std_deg: about the vertical (deg).
    """

    position_std: NonNegativeFloat = Field(0.001, le=0.01)
    height_std: NonNegativeFloat = Field(0.001, le=0.01)
    yaw_std_deg: NonNegativeFloat = Field(1.0, le=10.0)


def placed(fixture: D, rng: np.random.Generator, yaw_deg: float = 180.0) -> D:
    """The device at a random pose on the table: ±3 cm, ±5 cm and ±20° around (0.5, 0) m and
    ``yaw_deg``. HCAs come with their gap away from the robot (yaw 180°), so the lever's top
    leans toward the robot, where the wrist has room."""
    pos = (0.5 + float(rng.uniform(-0.03, 0.03)), float(rng.uniform(-0.05, 0.05)), TABLE_TOP)
    yaw = yaw_deg + float(rng.uniform(-20, 20))
    return fixture.model_copy(update={"name": DEVICE, "pos": pos, "euler_deg": (0.0, 0.0, yaw)})


def estimate_frame(fixture: DeviceFixture, noise: VisionNoise, rng: np.random.Generator) -> Pose:
    """The device's object frame as vision sees it: the true pose with :class:`VisionNoise`."""
    error = rng.normal(0.0, 1.0, 3) * [noise.position_std, noise.position_std, noise.height_std]
    yaw = quat_from_euler("z", float(rng.normal(0.0, noise.yaw_std_deg)), degrees=True)
    return Pose(np.asarray(fixture.pos) + error, quat_multiply(yaw, fixture.quat))


def workcell(fixture: DeviceFixture, tool: dict[str, Any], seed: int,
             sensors: SensorConfig | None = None) -> tuple[MujocoRobot, Device]:
    """A robot holding ``tool`` in front of ``fixture``, with the device's runtime attached;
    ``sensors`` is its force-sensing profile (``None``: :data:`CELL_SENSING`)."""
    config = SceneConfig.model_validate({"robot": {"tool": tool}, "fixtures": [TABLE, fixture],
                                         "sensors": {"profile": CELL_SENSING}})
    robot = MujocoRobot(Scene.from_config(config), seed=seed, sensors=sensors)
    return robot, fixture.attach(robot)


def device_task_points(fixture: Fixture, reach: Reach) -> list[TaskPoint]:
    """Where the skill of a device puts its tool tip, held as that skill holds it — the grip of
    :meth:`~tactile_skills.skills.levering.ObjectFrame.grip` nearer the start posture's
    (``reach.start_quat``) — at the fixture's placed pose (m, in ``O``): an HCA's gap (levering,
    blade straight down), a socket lid's tab (lid opening, peg ``LidConfig.tilt_deg`` below the
    horizontal), a smoke detector's battery flanks at its axis (rocking, peg straight down);
    nothing for other fixtures. Devices are planned with their type's nominal dimensions, as a
    cell would from CAD (:func:`~tactile_skills.sim.devices.base.nominal_fixture`)."""
    if isinstance(fixture, DeviceFixture):
        fixture = nominal_fixture(fixture)
    frame = ObjectFrame(Pose(np.asarray(fixture.pos, dtype=float), np.asarray(fixture.quat)))
    start = reach.start_quat
    if isinstance(fixture, Hca):
        return [TaskPoint.of("the gap", frame.point(fixture.gap_centre), [frame.grip(start)],
                             "blade straight down the gap")]
    if isinstance(fixture, SocketLid):
        tilt = LidConfig().tilt_deg
        quat = frame.grip(start, math.pi / 2 - math.radians(tilt))
        return [TaskPoint.of("the tab", frame.point(fixture.tab_point), [quat], f"peg {tilt:g}° below the horizontal")]
    if isinstance(fixture, SmokeDetector):
        centre, r = np.asarray(fixture.battery_centre), fixture.battery_diameter / 2
        return [TaskPoint.of(f"the battery's {side} flank", frame.point(centre + np.array([sign * r, 0.0, 0.0])),
                             [frame.grip(start)], "peg pointing down")
                for sign, side in ((-1.0, "−x"), (1.0, "+x"))]
    return []


def check_device_reach(devices: Sequence[tuple[str, DeviceFixture]], tool: dict[str, Any]) -> None:
    """Refuse, before any run, devices whose task points (:func:`device_task_points`) the robot
    holding ``tool`` cannot reach: a one-line :class:`ConfigError` naming the device, its placed
    pose and the first point out of reach."""
    reach = Reach(Scene.from_config(SceneConfig.model_validate({"robot": {"tool": tool}})))
    for label, fx in devices:
        where = ", ".join(f"{v:.3f}" for v in fx.pos)
        reach.require(device_task_points(fx, reach), f"{label} ({fx.kind} at ({where}) m, yaw {fx.euler_deg[2]:.0f}°)")


def mean_std(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray(values, dtype=float)
    return {"mean": float(v.mean()) if v.size else None, "std": float(v.std()) if v.size else None}


# -- one levering run ---------------------------------------------------------------------------


def int_option(ctx: ExperimentContext, key: str, default: int) -> int:
    """The option ``key`` as a whole number ≥ 0, or a one-line :class:`ConfigError`."""
    raw = ctx.option(key, str(default))
    try:
        value = int(raw)
    except ValueError:
        raise ConfigError(f"--set {key}={raw}: give a whole number") from None
    if value < 0:
        raise ConfigError(f"--set {key}={raw}: must be ≥ 0")
    return value


#: Help text of the ``--set noise=`` option shared by the device experiments.
NOISE_HELP = "vision pose error in mm (and degrees), 1 σ; default 1"


def noise_option(ctx: ExperimentContext) -> VisionNoise:
    """The ``--set noise=MM`` vision error: MM mm along x, y and z and MM degrees of yaw (1 σ)."""
    raw = ctx.option("noise", "1")
    try:
        mm = float(raw)
    except ValueError:
        raise ConfigError(f"--set noise={raw}: give the vision position error in mm, e.g. 0.5") from None
    return vision_noise(mm, f"--set noise={raw}")


def vision_noise(mm: float, source: str = "vision error") -> VisionNoise:
    """A vision error of ``mm`` millimetres along x, y and z and ``mm`` degrees of yaw (1 σ),
    the one-number scale every device experiment uses (one-line :class:`ConfigError` if out of range)."""
    return validate(VisionNoise, {"position_std": mm / 1000, "height_std": mm / 1000, "yaw_std_deg": mm}, source)
