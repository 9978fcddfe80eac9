"""A work surface that drops away and comes back, for the contact-loss experiment (seed A.1 Experiment III).

:class:`MovingPlate` is a rigid slab on a MuJoCo *mocap* body: the physics treats it as an
immovable obstacle the robot presses on, while :class:`PlateMotion` (a sim-side
:class:`~tactile_skills.sim.mujoco_robot.Mechanism`) moves it along ``z`` with minimum-jerk
legs — the surface under a polishing tool is lowered (contact is lost) and raised again. The
robot learns of it only through its own force and position sensing.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Literal

import mujoco
from pydantic import Field, PositiveFloat

from tactile_skills.errors import ConfigError
from tactile_skills.motion.interpolation import min_jerk
from tactile_skills.sim.fixtures import Fixture, Size3, add_box_geom, register_fixture


@register_fixture
class MovingPlate(Fixture):
    """A slab the simulation can move; ``pos`` is the centre of its underside, ``top`` its top height."""

    type: Literal["moving_plate"] = "moving_plate"
    size: Size3 = Field((0.4, 0.4, 0.02), description="length, width, thickness (m)")
    friction: PositiveFloat = 0.3

    def build(self, spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name=self.name, pos=list(self.pos), quat=self.quat)
        body.mocap = True
        add_box_geom(body, f"{self.name}_top", self.size, (0, 0, self.size[2] / 2), (0.7, 0.72, 0.75, 1.0),
                     self.friction)

    @property
    def top(self) -> float:
        return self.pos[2] + self.size[2]


class PlateMotion:
    """Moves a :class:`MovingPlate` along ``z``: leg ``k`` starts at ``legs[k][0]`` s and shifts it by
    ``legs[k][1]`` m over ``legs[k][2]`` s (minimum jerk). Legs must not overlap.

    Attributes:
        offset: the plate's current displacement from its built height (m).
    """

    def __init__(self, model: mujoco.MjModel, plate: str, legs: Sequence[tuple[float, float, float]]) -> None:
        body = model.body(plate)
        mocap = int(model.body_mocapid[body.id])
        if mocap < 0:
            raise ConfigError(f"body {plate!r} is not a moving_plate (no mocap body)")
        ordered = sorted(legs)
        for (t0, _, d0), (t1, _, _) in itertools.pairwise(ordered):
            if t0 + d0 > t1:
                raise ConfigError(f"plate motion legs overlap: the leg at {t0} s runs past {t1} s")
        if any(d <= 0.0 for _, _, d in ordered):
            raise ConfigError("every plate motion leg needs a duration > 0 s")
        self.mocap = mocap
        self.z0 = float(model.body_pos[body.id][2])
        self.legs = ordered
        self.offset = 0.0

    def offset_at(self, t: float) -> float:
        """The plate's displacement (m) at time ``t`` (s)."""
        z = 0.0
        for t0, dz, duration in self.legs:
            if t >= t0:
                z += dz * min_jerk((t - t0) / duration)[0]
        return z

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.offset = self.offset_at(data.time)
        data.mocap_pos[self.mocap, 2] = self.z0 + self.offset

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do after the step."""

