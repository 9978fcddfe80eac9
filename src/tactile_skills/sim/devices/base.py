"""What every device model shares: its fixture fields, packaged exemplars and its runtime.

A *device* is a fixture (a :class:`DeviceFixture` subclass, built into the scene like a table)
plus, once the scene is compiled, a :class:`Device`: the sim-side mechanism that steps its
latches with the physics and the ground-truth probes an experiment grades a run with. Attach
it with ``fixture.attach(robot)`` (one fixture) or :func:`attach_devices` (all of a scene).

Every device fixture has

* ``device_type`` — the name its exemplars are packaged under and the key of the skill memory;
* ``latch_strength`` (N) and ``latch_wear`` (0 … 1) — the strength of a new latch and the
  device's wear (:mod:`tactile_skills.sim.devices.latch`);
* ``exemplar`` — optional: take every other parameter from exemplar ``exemplar`` (1, 2, …) of
  the packaged file ``data/devices/<device_type>.yaml``; keys given next to it override the
  file's values (mappings merge key by key).

A packaged device file (schema in ``docs/devices.md``)::

    type: hca                      # the fixture type
    description: one line
    nominal: {...}                 # the fixture parameters of the type (no name or pose)
    exemplars:                     # each a patch over nominal, merged key by key
      - {condition: good, latch_strength: 24.0}
      - {condition: worn, latch_strength: 22.0, latch_wear: 0.7}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cache
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import mujoco
import numpy as np
from pydantic import Field, PositiveFloat, PositiveInt, model_validator

from tactile_skills.config import Config, read_yaml, validate
from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat, quat_conjugate, quat_multiply
from tactile_skills.sim.devices.latch import Latch
from tactile_skills.sim.fixtures import FIXTURE_TYPES, Fixture

if TYPE_CHECKING:
    from tactile_skills.sim.scene import Scene

#: Folder of the packaged device files inside ``tactile_skills.data``.
DEVICE_DIR = "devices"


class SimHandle(Protocol):
    """What a device needs of a simulated robot (:class:`~tactile_skills.sim.mujoco_robot.MujocoRobot`)."""

    scene: Scene
    model: mujoco.MjModel
    data: mujoco.MjData

    def add_mechanism(self, mechanism: Any) -> None: ...


class DeviceFile(Config):
    """A packaged device file: the nominal parameters of a device type and its exemplars."""

    type: str
    description: str
    nominal: dict[str, Any]
    exemplars: list[dict[str, Any]] = Field(min_length=1)


#: Contact parameters of device geoms (``solref``: time constant s, damping ratio; ``solimp``).
#: Stiffer than MuJoCo's default (20 ms), so a light part pressed by the robot (a 25 g PCB
#: under a lever's tip) does not sink millimetres into the tool; priority 1 makes them win
#: over the tool's defaults.
HARD_SOLREF = (0.004, 1.0)
HARD_SOLIMP = (0.95, 0.99, 0.0005, 0.5, 2.0)


def harden_contacts(*bodies: mujoco.MjsBody) -> None:
    """Give every geom of ``bodies`` the hard contact parameters above."""
    for body in bodies:
        for geom in body.geoms:
            geom.priority = 1
            geom.solref = list(HARD_SOLREF)
            geom.solimp = list(HARD_SOLIMP)


def device_types() -> list[str]:
    """The packaged device types (the names of ``data/devices/*.yaml``)."""
    return sorted(p.stem for p in data_path(DEVICE_DIR).glob("*.yaml"))


@cache
def device_file(device_type: str) -> DeviceFile:
    """Read and validate the packaged file of ``device_type``."""
    if device_type not in device_types():
        raise ConfigError(f"device_type {device_type!r} has no packaged exemplars; known: {', '.join(device_types())}")
    path = data_path(DEVICE_DIR, f"{device_type}.yaml")
    return validate(DeviceFile, read_yaml(path), str(path))


def merge(base: Mapping[str, Any], patch: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``patch``; nested mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in patch.items():
        old = out.get(key)
        out[key] = merge(old, value) if isinstance(old, Mapping) and isinstance(value, Mapping) else value
    return out


def exemplar_params(device_type: str, exemplar: int) -> dict[str, Any]:
    """The fixture parameters of exemplar ``exemplar`` (1-based) of a packaged device type."""
    f = device_file(device_type)
    if not 1 <= exemplar <= len(f.exemplars):
        raise ConfigError(f"exemplar {exemplar} of {device_type!r} does not exist; choose 1 … {len(f.exemplars)}")
    patch = {k: v for k, v in f.exemplars[exemplar - 1].items() if k != "condition"}
    return {"type": f.type, **merge(f.nominal, patch), "device_type": device_type}


def load_exemplar(device_type: str, exemplar: int, name: str = "device", **placement: Any) -> DeviceFixture:
    """The fixture of a packaged exemplar, named ``name`` and placed by ``pos``/``euler_deg``."""
    cls = FIXTURE_TYPES[device_file(device_type).type]
    fixture = validate(cls, {"device_type": device_type, "exemplar": exemplar, "name": name, **placement},
                       f"{device_type} exemplar {exemplar}")
    assert isinstance(fixture, DeviceFixture)
    return fixture


def nominal_fixture(fixture: DeviceFixture) -> DeviceFixture:
    """What a cell knows of ``fixture`` before touching it: its type's nominal (CAD) parameters,
    at the fixture's name and placement. Skills get their dimensions from this, never from the
    exemplar (whose tolerances and wear are the simulator's truth). A fixture whose
    ``device_type`` the package does not know is its own nominal: its file is the type's description."""
    if fixture.device_type not in device_types():
        return fixture
    f = device_file(fixture.device_type)
    cls = FIXTURE_TYPES[f.type]
    placement = {"name": fixture.name, "pos": fixture.pos, "euler_deg": fixture.euler_deg}
    nominal = validate(cls, {"type": f.type, **f.nominal, "device_type": fixture.device_type, **placement},
                       f"{fixture.device_type} nominal")
    assert isinstance(nominal, DeviceFixture)
    return nominal


class DeviceFixture(Fixture):
    """Fields and behaviour shared by the device fixtures (see the module docstring)."""

    #: Dotted paths of the dimensions the exemplar generator varies by the moulding tolerance.
    TOLERANCED: ClassVar[tuple[str, ...]] = ()

    device_type: str = Field("device", pattern=r"^[a-z][a-z0-9_]*$",
                             description="device type: packaged exemplar file and skill-memory key")
    exemplar: PositiveInt | None = Field(None, description="packaged exemplar the parameters come from")
    latch_strength: PositiveFloat = Field(20.0, le=1000.0, description="release load of a new latch (N)")
    latch_wear: float = Field(0.0, ge=0.0, le=1.0, description="wear of the latches, 0 new … 1 worn out")

    @model_validator(mode="before")
    @classmethod
    def _from_exemplar(cls, raw: Any) -> Any:
        if not isinstance(raw, Mapping) or raw.get("exemplar") is None:
            return raw
        kind = cls.model_fields["type"].default
        device_type, exemplar = raw.get("device_type"), raw["exemplar"]
        if not isinstance(device_type, str):
            raise ValueError("exemplar: name the device_type its packaged file is called after")
        if not isinstance(exemplar, int) or isinstance(exemplar, bool):
            raise ValueError(f"exemplar must be a whole number ≥ 1, got {exemplar!r}")
        params = exemplar_params(device_type, exemplar)
        if params["type"] != kind:
            raise ValueError(f"exemplar: {device_type!r} is a {params['type']!r} device, not {kind!r}")
        return merge(params, raw)

    def to_world(self, local: Sequence[float]) -> list[float]:
        """A point of the fixture frame (m) in the world frame, e.g. to place a free body."""
        p = np.asarray(self.pos) + matrix_from_quat(self.quat) @ np.asarray(local, dtype=float)
        return [float(v) for v in p]

    def attach(self, sim: SimHandle) -> Device:
        """Create this device's runtime for a compiled scene and add it to ``sim``'s mechanisms."""
        device = self.device(sim.model, sim.data)
        sim.add_mechanism(device)
        return device

    def device(self, model: mujoco.MjModel, data: mujoco.MjData) -> Device:
        """The runtime of this device in a compiled scene (not yet stepped by anything)."""
        raise NotImplementedError


class Device:
    """The runtime of a device: steps its latches and answers ground-truth questions.

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism`; subclasses add the probes of their
    device (PCB pose, hinge angle, ...). For grading only: skills never see it.

    Args:
        fixture: the device's configuration.
        model, data: the simulation it lives in.
        latches: its latch mechanisms.
    """

    def __init__(self, fixture: DeviceFixture, model: mujoco.MjModel, data: mujoco.MjData,
                 latches: Sequence[Latch]) -> None:
        self.fixture = fixture
        self.model = model
        self.data = data
        self.latches = list(latches)
        self.frame_body = model.body(fixture.name).id

    def body_pose(self, body: int) -> tuple[FloatArray, FloatArray]:
        """Position (m) and orientation (w, x, y, z) of ``body`` in the device's frame."""
        d, f = self.data, self.frame_body
        pos = d.xmat[f].reshape(3, 3).T @ (d.xpos[body] - d.xpos[f])
        return pos, quat_multiply(quat_conjugate(d.xquat[f]), d.xquat[body])

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        for latch in self.latches:
            latch.before_step(model, data)

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        for latch in self.latches:
            latch.after_step(model, data)

    def released(self) -> list[bool]:
        """Per latch: has it let go."""
        return [latch.released for latch in self.latches]

    def all_released(self) -> bool:
        return all(latch.released for latch in self.latches)

    def truth(self) -> dict[str, Any]:
        """A JSON-able summary of the device's state for ``results.json``."""
        return {
            "device_type": self.fixture.device_type,
            "exemplar": self.fixture.exemplar,
            "latches": [
                {"name": latch.name, "released": latch.released, "release_time_s": latch.release_time,
                 "release_load_n": latch.release_load, "peak_load_n": latch.peak_load,
                 "strength_n": latch.strength, "wear": latch.wear}
                for latch in self.latches
            ],
        }


def attach_devices(sim: SimHandle) -> dict[str, Device]:
    """Attach the runtime of every device fixture of ``sim``'s scene; keyed by fixture name."""
    return {f.name: f.attach(sim) for f in sim.scene.config.fixtures if isinstance(f, DeviceFixture)}
