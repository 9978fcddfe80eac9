"""A physical planar maze for the stylus (seed A.3 §4.1, Fig. 6), built from a layout file.

Fixture type ``maze``::

    - {type: maze, name: maze, layout: seed_maze_locked, cell_size: 0.05, pos: [0.48, 0.0, 0.09]}

``layout`` is a :class:`~tactile_skills.sim.maze_layout.MazeLayout` file: a path, or the name of
a packaged maze (``seed_maze``, ``seed_maze_locked``, ``locked_long_dead_end``: the key at the
end of a long dead end on the other branch from the gate, beyond any small κ). The fixture frame
is the centre of the floor plate's underside (like ``box`` and ``table``, ``pos`` z is the height it stands on); the
grid lies on the plate's top face, centred, with its rows along ``O``'s x axis (so
``euler_deg`` must be zero: the layout's cells are axis-aligned with the base frame).

Geometry, all static:

* a floor plate of ``plate_thickness`` under the whole grid (low ``friction``, the stylus slides
  on it);
* the wall cells as few boxes (:meth:`MazeLayout.wall_rectangles`) of ``wall_height``, each
  grown by ``(cell_size − corridor_width)/2`` so every corridor is ``corridor_width`` wide and
  stays centred on the cell centres: the play of the stylus tip (radius ``r``) across a corridor
  is ``corridor_width − 2 r``;
* for a locked maze, the **gate**: a box filling the gate cell (body ``<name>_gate``), and the
  **key**: a floor tile flush with the plate in the key cell (body ``<name>_key``) with a touch
  sensor ``<name>_key_touch`` over its top face.

:class:`MazeGate` (a :class:`~tactile_skills.sim.mujoco_robot.Mechanism`) opens the gate when
the touch sensor feels the stylus pressing on the key tile — a contact force from the physics,
not a message from the learner — by switching the gate's collisions off (it turns translucent).
It stays open until the simulation is reset (time runs backwards) or :meth:`MazeGate.set_locked`
says otherwise. Sites ``<name>_start``, ``<name>_goal`` (and ``<name>_key``) mark the cell
centres on the floor for grading.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal

import mujoco
import numpy as np
from pydantic import Field, PositiveFloat, model_validator

from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.sim.fixtures import Fixture, add_box_geom, register_fixture
from tactile_skills.sim.maze_layout import Cell, MazeLayout

if TYPE_CHECKING:
    from tactile_skills.sim.mujoco_robot import MujocoRobot

_PLATE_RGBA = (0.85, 0.85, 0.8, 1.0)
_WALL_RGBA = (0.25, 0.35, 0.55, 1.0)
_GATE_RGBA = (0.8, 0.2, 0.15, 1.0)
_OPEN_GATE_RGBA = (0.8, 0.2, 0.15, 0.12)
_KEY_RGBA = (0.95, 0.75, 0.1, 1.0)
#: Force (N) on the key tile that counts as the stylus visiting the key cell.
KEY_FORCE = 0.2


def resolve_layout(layout: str) -> Path:
    """The file of ``layout``: an existing path, or a packaged maze name (with or without .txt)."""
    path = Path(layout)
    if path.is_file():
        return path
    name = layout if layout.endswith(".txt") else f"{layout}.txt"
    packaged = data_path("mazes", name)
    if packaged.is_file():
        return packaged
    known = ", ".join(sorted(p.stem for p in data_path("mazes").glob("*.txt")))
    raise ConfigError(f"maze layout {layout!r}: no such file and no packaged maze of that name (packaged: {known})")


@register_fixture
class Maze(Fixture):
    """A maze on a floor plate; see the module docstring.

    Attributes:
        layout: layout file or packaged maze name.
        cell_size: edge of a grid cell (m).
        corridor_width: free width of the corridors (m): the stylus tip's diameter plus the play
            across (12 mm: a 10 mm tip with 2 mm of play; wide corridors let the probing force
            swing the tip about before it finds a wall).
        wall_height: height of the walls and the gate above the plate (m).
        plate_thickness: thickness of the floor plate (m).
        friction: sliding friction of plate, walls and gate.
    """

    type: Literal["maze"] = "maze"
    layout: str = "seed_maze"
    cell_size: PositiveFloat = Field(0.05, le=0.2)
    corridor_width: PositiveFloat = Field(0.012, le=0.2)
    wall_height: PositiveFloat = Field(0.015, le=0.1)
    plate_thickness: PositiveFloat = Field(0.01, le=0.1)
    friction: PositiveFloat = Field(0.15, le=2.0)

    @model_validator(mode="after")
    def _valid(self) -> Maze:
        if any(self.euler_deg):
            raise ValueError("a maze is axis-aligned with the base frame: euler_deg must be [0, 0, 0]")
        if self.corridor_width >= self.cell_size:
            raise ValueError(f"corridor_width {self.corridor_width} m must be below cell_size {self.cell_size} m")
        self.maze_layout()
        return self

    @property
    def floor_height(self) -> float:
        """Height (m) of the plate's top face in ``O``: where the stylus rides."""
        return self.pos[2] + self.plate_thickness

    def maze_layout(self) -> MazeLayout:
        """The layout with its cells placed in ``O`` (x, y in metres)."""
        probe = MazeLayout.load(resolve_layout(self.layout), self.cell_size)
        w, h = probe.size
        return MazeLayout.load(resolve_layout(self.layout), self.cell_size,
                               (self.pos[0] - w / 2.0, self.pos[1] - h / 2.0))

    def cell_point(self, layout: MazeLayout, cell: Cell) -> FloatArray:
        """Centre of ``cell`` on the floor plate, in ``O`` (m), ``(3,)``."""
        return np.array([*layout.center(cell), self.floor_height])

    def build(self, spec: mujoco.MjSpec) -> None:
        layout = self.maze_layout()
        body = spec.worldbody.add_body(name=self.name, pos=list(self.pos))
        w, h = layout.size
        t = self.plate_thickness
        add_box_geom(body, f"{self.name}_plate", (w, h, t), (0.0, 0.0, t / 2), _PLATE_RGBA, self.friction)
        grow = (self.cell_size - self.corridor_width) / 2.0
        x_lo, y_lo = layout.origin
        x_hi, y_hi = x_lo + w, y_lo + h
        for i, r in enumerate(layout.wall_rectangles()):
            x0, x1 = max(r.x_min - grow, x_lo), min(r.x_max + grow, x_hi)
            y0, y1 = max(r.y_min - grow, y_lo), min(r.y_max + grow, y_hi)
            add_box_geom(body, f"{self.name}_wall{i}", (x1 - x0, y1 - y0, self.wall_height),
                         self._local((x0 + x1) / 2, (y0 + y1) / 2, t + self.wall_height / 2), _WALL_RGBA,
                         self.friction)
        c = self.cell_size
        if layout.gate is not None and layout.key is not None:
            gx, gy = layout.center(layout.gate)
            gate = body.add_body(name=f"{self.name}_gate")
            add_box_geom(gate, f"{self.name}_gate", (c, c, self.wall_height),
                         self._local(gx, gy, t + self.wall_height / 2), _GATE_RGBA, self.friction)
            kx, ky = layout.center(layout.key)
            key = body.add_body(name=f"{self.name}_key")
            add_box_geom(key, f"{self.name}_key_tile", (c, c, t / 2), self._local(kx, ky, 0.75 * t), _KEY_RGBA,
                         self.friction)
            key.add_site(name=f"{self.name}_key_zone", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=[c / 2, c / 2, 0.004], pos=self._local(kx, ky, t), rgba=[1, 1, 0, 0])
            spec.add_sensor(name=f"{self.name}_key_touch", type=mujoco.mjtSensor.mjSENS_TOUCH,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{self.name}_key_zone")
        for label, cell in (("start", layout.start), ("goal", layout.goal), ("key", layout.key)):
            if cell is not None:
                x, y = layout.center(cell)
                body.add_site(name=f"{self.name}_{label}", pos=self._local(x, y, t), size=[0.003, 0, 0])

    def _local(self, x: float, y: float, z: float) -> list[float]:
        """World ``(x, y)`` and plate-frame height ``z`` as a position in the fixture body."""
        return [x - self.pos[0], y - self.pos[1], z]


class MazeGate:
    """The lock of a maze: the gate opens once the stylus has pressed on the key tile.

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism` for grading and for the world's
    physics; skills never see it.

    Args:
        model, data: the compiled scene.
        name: the maze fixture's name.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, name: str) -> None:
        self.model = model
        self.gate = model.geom(f"{name}_gate").id
        self._touch = int(model.sensor_adr[model.sensor(f"{name}_key_touch").id])
        self._contype = int(model.geom_contype[self.gate])
        self._conaffinity = int(model.geom_conaffinity[self.gate])
        self.locked = True
        #: simulated time (s) at which the key was pressed, None while locked
        self.unlocked_at: float | None = None
        self._t = float(data.time)

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do before the step."""

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if data.time < self._t:
            self.set_locked(True, data)
        self._t = float(data.time)
        if self.locked and data.sensordata[self._touch] > KEY_FORCE:
            self.set_locked(False, data)

    def set_locked(self, locked: bool, data: mujoco.MjData) -> None:
        """Close or open the gate now (e.g. after restoring a snapshot of the simulation)."""
        m, g = self.model, self.gate
        self.locked = locked
        self.unlocked_at = None if locked else float(data.time)
        self._t = float(data.time)
        m.geom_contype[g] = self._contype if locked else 0
        m.geom_conaffinity[g] = self._conaffinity if locked else 0
        m.geom_rgba[g] = _GATE_RGBA if locked else _OPEN_GATE_RGBA


def attach_gate(robot: MujocoRobot, maze: Maze) -> MazeGate | None:
    """Add the gate mechanism of ``maze`` to ``robot`` (None for a maze without a lock)."""
    if maze.maze_layout().gate is None:
        return None
    gate = MazeGate(robot.model, robot.data, maze.name)
    robot.add_mechanism(gate)
    return gate
