"""Scenes: the Panda, its tool and the fixtures of a workcell, built with ``mujoco.MjSpec``.

A scene comes from a :class:`SceneConfig`, usually read from a YAML file (schema in
``docs/scene_schema.md``)::

    robot:
      q0: [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785]   # initial joints (rad)
      tool: {type: peg, diameter: 0.003, length: 0.02}
      ft_sensor: true
    physics: {cone: elliptic, impratio: 10}
    fixtures:
      - {type: table, name: table, pos: [0.5, 0, 0], size: [0.8, 1.2, 0.04]}
      - {type: box, name: box, pos: [0.5, 0, 0.04], size: [0.12, 0.12, 0.06]}

The world frame is the robot base frame ``O``: the robot stands at the origin on a floor at
``z = 0``.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from pydantic import (
    Field,
    PositiveFloat,
    PositiveInt,
    SerializeAsAny,
    ValidationError,
    field_validator,
    model_validator,
)

from tactile_skills.config import Config, describe_validation_error, load_yaml
from tactile_skills.errors import ConfigError
from tactile_skills.robot.safety import SafetyLimits
from tactile_skills.robot.sensing import SensorConfig, apply_joint_friction
from tactile_skills.robot.state import JOINT_LOWER, JOINT_UPPER
from tactile_skills.sim.fixtures import FIXTURE_TYPES, Fixture, load_fixture_types
from tactile_skills.sim.panda import ARM_ACTUATORS, ARM_JOINTS, FLANGE_SITE, GRIPPER_ACTUATOR, panda_spec
from tactile_skills.sim.tools import TCP_SITE, ToolConfig, mount_bare_tcp, mount_tool

Vec7 = tuple[float, float, float, float, float, float, float]
#: A comfortable start with the TCP pointing straight down, ~0.45 m in front of the base.
READY_Q: Vec7 = (0.0, -0.35, 0.0, -2.4, 0.0, 2.05, 0.785398)
FT_FORCE_SENSOR = "ft_force"
FT_TORQUE_SENSOR = "ft_torque"


class RobotConfig(Config):
    """The robot part of a scene.

    Attributes:
        q0: initial joint configuration (rad), inside the Franka joint limits.
        tool: the mounted tool, or ``null`` for the bare hand (TCP 0.1034 m from the flange).
        ft_sensor: mount a 6-axis F/T sensor at the flange.
        gripper_width: finger opening (m); default: the tool's grip width, or open (0.08 m).
    """

    q0: Vec7 = READY_Q
    tool: ToolConfig | None = None
    ft_sensor: bool = False
    gripper_width: float | None = Field(None, ge=0.0, le=0.08)

    @field_validator("q0")
    @classmethod
    def _inside_limits(cls, q0: Vec7) -> Vec7:
        q = np.asarray(q0)
        bad = np.flatnonzero((q < JOINT_LOWER) | (q > JOINT_UPPER))
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"joint {j + 1} = {q[j]} rad is outside its limits [{JOINT_LOWER[j]}, {JOINT_UPPER[j]}]"
            )
        return q0


class PhysicsConfig(Config):
    """Solver settings. The time step is fixed at 1 ms (the Franka control rate).

    ``native_ccd``: MuJoCo's own convex collider (its default); ``False`` selects libccd, which
    the peg-in-hole scenes need (a phantom contact on the chamfer, see
    :func:`tactile_skills.experiments.peg_in_hole.peg_scene`).
    """

    cone: Literal["pyramidal", "elliptic"] = "elliptic"
    impratio: PositiveFloat = Field(1.0, le=100.0)
    iterations: PositiveInt = Field(100, le=1000)
    noslip_iterations: int = Field(0, ge=0, le=100)
    native_ccd: bool = True


class SceneConfig(Config):
    """A whole scene: robot, physics, fixtures, and the sensing and safety it runs with."""

    robot: RobotConfig = RobotConfig()
    physics: PhysicsConfig = PhysicsConfig()
    sensors: SensorConfig = SensorConfig()
    safety: SafetyLimits = SafetyLimits()
    fixtures: tuple[SerializeAsAny[Fixture], ...] = ()

    @field_validator("fixtures", mode="before")
    @classmethod
    def _dispatch(cls, raw: Any) -> tuple[Fixture, ...]:
        if raw is None:
            return ()
        load_fixture_types()
        if not isinstance(raw, list | tuple):
            raise ValueError("fixtures must be a list of fixture mappings")
        out: list[Fixture] = []
        for i, item in enumerate(raw):
            if isinstance(item, Fixture):
                out.append(item)
                continue
            if not isinstance(item, dict) or "type" not in item:
                raise ValueError(f"fixture {i} needs a 'type' (one of: {', '.join(sorted(FIXTURE_TYPES))})")
            kind = item["type"]
            if kind not in FIXTURE_TYPES:
                raise ValueError(
                    f"fixture {i}: unknown type {kind!r}; known: {', '.join(sorted(FIXTURE_TYPES))}"
                )
            try:
                out.append(FIXTURE_TYPES[kind].model_validate(item))
            except ValidationError as err:
                raise ValueError(describe_validation_error(err, f"fixture {i} ({item.get('name', kind)})")) from None
        return tuple(out)

    @model_validator(mode="after")
    def _unique_names(self) -> SceneConfig:
        names = [f.name for f in self.fixtures]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"fixture names must be unique; repeated: {', '.join(sorted(dup))}")
        return self

    def fixture(self, name: str) -> Fixture:
        for f in self.fixtures:
            if f.name == name:
                return f
        raise KeyError(f"no fixture named {name!r}; have: {', '.join(f.name for f in self.fixtures)}")

    @staticmethod
    def from_yaml(path: str | Path) -> SceneConfig:
        return load_yaml(SceneConfig, path)


@dataclass
class Scene:
    """A compiled scene and the indices the robot backend needs.

    Attributes:
        config: what it was built from.
        spec: the MjSpec (kept so devices can be inspected or recompiled).
        model: the compiled ``MjModel``.
        arm_qpos: qpos addresses of the seven arm joints.
        arm_dof: dof addresses of the seven arm joints.
        arm_actuators: actuator ids of the seven torque motors.
        gripper_actuator: actuator id of the gripper.
        finger_qpos: qpos addresses of the two finger joints.
        tcp_site: site id of the TCP.
        flange_site: site id of the flange.
        ft_sensor_adr: sensordata address of the F/T force (3) then torque (3), or ``None``.
        payload_mass: mass below the flange (hand, fingers, tool) (kg), for F/T compensation.
        payload_com_flange: its centre of mass in the flange frame (m), ``(3,)``.
    """

    config: SceneConfig
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_actuators: np.ndarray
    gripper_actuator: int
    finger_qpos: np.ndarray
    tcp_site: int
    flange_site: int
    ft_sensor_adr: int | None
    payload_mass: float
    payload_com_flange: np.ndarray

    @staticmethod
    def from_config(config: SceneConfig) -> Scene:
        spec = build_spec(config)
        try:
            model = spec.compile()
        except ValueError as err:
            detail = " ".join(str(err).split())
            raise ConfigError(f"the scene does not compile in MuJoCo: {detail}") from None
        scene = Scene._index(config, spec, model)
        # The plant's unmodelled joint friction belongs to the arm (robot/sensing.py).
        apply_joint_friction(model, scene.arm_dof, config.sensors, model.dof_damping[scene.arm_dof].copy())
        return scene

    @staticmethod
    def from_yaml(path: str | Path) -> Scene:
        return Scene.from_config(SceneConfig.from_yaml(path))

    @staticmethod
    def _index(config: SceneConfig, spec: mujoco.MjSpec, model: mujoco.MjModel) -> Scene:
        obj = mujoco.mjtObj
        joints = [model.joint(n) for n in ARM_JOINTS]
        fingers = [model.joint(n) for n in ("finger_joint1", "finger_joint2")]
        ft_adr = None
        if config.robot.ft_sensor:
            ft_adr = int(model.sensor_adr[mujoco.mj_name2id(model, obj.mjOBJ_SENSOR, FT_FORCE_SENSOR)])
        hand = model.body("hand").id
        mass, com = _subtree_mass_com(model, hand)
        return Scene(
            config=config,
            spec=spec,
            model=model,
            arm_qpos=np.array([int(j.qposadr[0]) for j in joints]),
            arm_dof=np.array([int(j.dofadr[0]) for j in joints]),
            arm_actuators=np.array([model.actuator(n).id for n in ARM_ACTUATORS]),
            gripper_actuator=model.actuator(GRIPPER_ACTUATOR).id,
            finger_qpos=np.array([int(j.qposadr[0]) for j in fingers]),
            tcp_site=model.site(TCP_SITE).id,
            flange_site=model.site(FLANGE_SITE).id,
            ft_sensor_adr=ft_adr,
            payload_mass=mass,
            payload_com_flange=com,
        )


def robot_spec(robot: RobotConfig) -> mujoco.MjSpec:
    """The Panda with the scene's tool (or bare TCP) mounted: the robot part of a scene."""
    spec = panda_spec()
    if robot.tool is None:
        mount_bare_tcp(spec)
    else:
        mount_tool(spec, robot.tool)
    return spec


def robot_model(robot: RobotConfig) -> mujoco.MjModel:
    """A fresh copy of the robot's own dynamic model: arm, hand, fingers and tool, no fixtures.

    The nominal parameters (Menagerie's, the tool's geometry) without mesh geoms: the model
    serves dynamics only (:class:`~tactile_skills.robot.sensing.ModelBasedEstimate`), and
    without 400 k mesh vertices a copy takes ~2 ms instead of 30 ms. Its ``qpos``/``qvel``
    are the scene's first nine (arm, then the two fingers).
    """
    return copy.copy(_robot_model(RobotConfig(tool=robot.tool)))


@functools.lru_cache(maxsize=16)
def _robot_model(robot: RobotConfig) -> mujoco.MjModel:
    spec = robot_spec(robot)
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec.compile()


def build_spec(config: SceneConfig) -> mujoco.MjSpec:
    """Assemble the MjSpec of a scene: Panda + tool + sensor + floor + fixtures."""
    spec = robot_spec(config.robot)
    opt = spec.option
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if config.physics.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.impratio = config.physics.impratio
    opt.iterations = config.physics.iterations
    opt.noslip_iterations = config.physics.noslip_iterations
    if not config.physics.native_ccd:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)
    if config.robot.ft_sensor:
        sensor = mujoco.mjtSensor
        site = mujoco.mjtObj.mjOBJ_SITE
        spec.add_sensor(name=FT_FORCE_SENSOR, type=sensor.mjSENS_FORCE, objtype=site, objname=FLANGE_SITE)
        spec.add_sensor(name=FT_TORQUE_SENSOR, type=sensor.mjSENS_TORQUE, objtype=site, objname=FLANGE_SITE)
    _add_environment(spec)
    for fixture in config.fixtures:
        fixture.build(spec)
    return spec


def _add_environment(spec: mujoco.MjSpec) -> None:
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=300, height=300,
                           rgb1=[0.82, 0.84, 0.86], rgb2=[0.72, 0.74, 0.76])
    spec.add_material(name="grid", textures=["", tex.name], texrepeat=[8, 8], reflectance=0.0)
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05],
                                    material="grid")
    floor.friction = [0.8, 0.005, 0.0001]
    spec.worldbody.add_light(name="key", pos=[0.8, -0.6, 2.0], dir=[-0.3, 0.3, -1.0], castshadow=False)
    spec.worldbody.add_camera(name="overview", pos=[1.45, -1.0, 0.95], xyaxes=[0.6, 0.8, 0, -0.3, 0.22, 0.93])


def _subtree_mass_com(model: mujoco.MjModel, root: int) -> tuple[float, np.ndarray]:
    """Mass and centre of mass (in ``root``'s frame) of the bodies below and including ``root``."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ids = [b for b in range(model.nbody) if _descends(model, b, root)]
    masses = model.body_mass[ids]
    total = float(masses.sum())
    com_world = (data.xipos[ids] * masses[:, None]).sum(axis=0) / total
    R = data.xmat[root].reshape(3, 3)
    return total, R.T @ (com_world - data.xpos[root])


def _descends(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body != root and body != 0:
        body = int(model.body_parentid[body])
    return body == root
