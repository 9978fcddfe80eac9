"""A manual gearbox: a gear lever in an H-gate with five gears and reverse (seed A.3 §4.3, Fig. 10).

Fixture frame (``pos``/``euler_deg``): origin at the centre of the gate (neutral, in the 3–4
plane) at the height of the lever's pin, +x forward (toward gears 1, 3, 5), +y to the right
(from the 1–2 plane toward the 5–R plane), +z up.

The lever ``<n>_lever`` is a body on three slide joints ``<n>_x``, ``<n>_y``, ``<n>_z`` (the
small-angle motion of a knob on a pivoting stick). Its pin, a sphere at the frame origin,
runs in the gate: blocks on the fixed body ``<n>`` leave free only

* the neutral lane ``x = 0`` from ``y = −plane_spacing`` to ``+plane_spacing``;
* three slots along x, at ``y = −s`` (1 forward, 2 back), ``0`` (3, 4) and ``+s`` (5, R), each
  ending at ``x = ±throw``.

Reverse (``x = −throw, y = +s``) is behind a lockout: a wall across the R slot just past the
lane that hangs down only to ``lockout_clearance`` below the pin's top, so the pin passes it
only while the lever is pressed down (a spring on ``<n>_z`` lifts it back to its stop, ``z =
0``). A ramp on the wall's reverse side presses the pin down as it leaves reverse, so only the
way *into* reverse needs the press: the robot must push in a third direction, −z (seed A.3
§4.3: "search with an additional force in the negative binormal direction … ended in the
reverse gear").

Spring detents (:class:`~tactile_skills.sim.grasp.Detent`) on ``<n>_x`` hold the lever in
neutral and in the gears (``detent_force`` peak, ``detent_width`` capture), as synchroniser
detents do; ``<n>_x`` and ``<n>_y`` have a little friction. The knob's top (site ``<n>_knob``)
is where the robot holds the lever: a ``connect`` grasp (``<n>_grasp``,
:func:`~tactile_skills.sim.grasp.add_grasp`), so the robot stays compliant in orientation.

Ground truth (:class:`GearboxMechanism`): the lever's position and the engaged gear.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.sim.fixtures import Fixture, add_box_geom, register_fixture
from tactile_skills.sim.grasp import Detent, Grasp, add_grasp, set_dry_friction

if TYPE_CHECKING:
    from tactile_skills.sim.devices.base import SimHandle

#: Gear names in the order of :attr:`Gearbox.gear_positions`.
GEARS = ("1", "2", "3", "4", "5", "R")
_GATE_RGBA = (0.25, 0.25, 0.27, 1.0)
_LOCKOUT_RGBA = (0.7, 0.2, 0.15, 1.0)
_KNOB_RGBA = (0.08, 0.08, 0.08, 1.0)
#: Height of the gate walls above and below the pin centre (m): they block the pressed pin too.
_WALL_TOP = 0.012
_WALL_BOTTOM = 0.03
#: Thickness of the lockout wall along x (m), and the ramp behind it on the reverse side (m).
_LOCKOUT_THICKNESS = 0.006
_RAMP_LENGTH = 0.016
_RAMP_THICKNESS = 0.004


@register_fixture
class Gearbox(Fixture):
    """The H-gate gearbox of the module docstring. Lengths in metres, forces in newtons.

    Defaults: 60 mm throw, 50 mm plane spacing, a Ø 10 mm pin in 13 mm slots, 3 N detents, a
    250 N/m lift spring preloaded to 1.25 N, reverse behind a lockout 8 mm deep.
    """

    type: Literal["gearbox"] = "gearbox"
    throw: PositiveFloat = Field(0.06, ge=0.02, le=0.1, description="neutral to a gear along x (m)")
    plane_spacing: PositiveFloat = Field(0.05, ge=0.02, le=0.1, description="between slots along y (m)")
    pin_radius: PositiveFloat = Field(0.005, ge=0.002, le=0.01, description="(m)")
    clearance: PositiveFloat = Field(0.0015, le=0.005, description="slot width minus pin diameter (m)")
    knob_height: PositiveFloat = Field(0.12, ge=0.05, le=0.3, description="knob top above the pin (m)")
    mass: PositiveFloat = Field(0.3, le=3.0, description="lever mass (kg)")
    friction: NonNegativeFloat = Field(0.5, le=10.0, description="friction of the x and y slides (N)")
    damping: NonNegativeFloat = Field(2.0, le=50.0, description="damping of the slides (N·s/m)")
    detent_force: NonNegativeFloat = Field(3.0, le=30.0, description="peak detent force (N)")
    detent_width: PositiveFloat = Field(0.008, le=0.03, validate_default=True, description="capture range (m)")
    lift_stiffness: PositiveFloat = Field(250.0, le=5000.0, description="spring lifting the lever (N/m)")
    lift_preload: PositiveFloat = Field(0.005, le=0.03, description="spring compression at rest (m)")
    press_depth: PositiveFloat = Field(0.014, ge=0.008, le=0.03, description="how far the lever can be pressed (m)")
    lockout_clearance: PositiveFloat = Field(0.008, ge=0.004, le=0.02, validate_default=True,
                                             description="wall bottom below the pin's top (m)")

    @model_validator(mode="after")
    def _fits(self) -> Gearbox:
        half = self.slot_half_width
        if 2 * half + 0.004 > min(self.throw, self.plane_spacing):
            raise ValueError(f"slots {2 * half} m wide do not fit a throw of {self.throw} m and a plane "
                             f"spacing of {self.plane_spacing} m")
        if 2 * self.detent_width > self.throw:
            raise ValueError(f"detent_width {self.detent_width} m overlaps neutral and the gears "
                             f"(throw {self.throw} m)")
        if self.lockout_clearance >= self.press_depth - 0.002:
            raise ValueError(f"lockout_clearance {self.lockout_clearance} m needs a press_depth above it by 2 mm, "
                             f"got {self.press_depth} m")
        if self.lockout_clearance >= 2 * self.pin_radius:
            raise ValueError(f"lockout_clearance {self.lockout_clearance} m is not below the pin "
                             f"(diameter {2 * self.pin_radius} m): the wall would not stop it")
        return self

    @property
    def slot_half_width(self) -> float:
        return self.pin_radius + self.clearance / 2

    @property
    def gear_positions(self) -> dict[str, tuple[float, float]]:
        """Pin position ``(x, y)`` (m, fixture frame) of every gear: the semantic map of §4.3."""
        d, s = self.throw, self.plane_spacing
        return {"1": (d, -s), "2": (-d, -s), "3": (d, 0.0), "4": (-d, 0.0), "5": (d, s), "R": (-d, s)}

    @property
    def neutral_positions(self) -> dict[str, tuple[float, float]]:
        """The three junctions of the neutral lane with the slots (m, fixture frame)."""
        s = self.plane_spacing
        return {"N12": (0.0, -s), "N34": (0.0, 0.0), "N5R": (0.0, s)}

    def knob_world(self, x: float, y: float, z: float = 0.0) -> FloatArray:
        """World position (m) of the knob top with the pin at ``(x, y, z)`` (fixture frame)."""
        local = np.array([x, y, z + self.knob_height])
        return np.asarray(self.pos) + matrix_from_quat(self.quat) @ local

    def build(self, spec: mujoco.MjSpec) -> None:
        n = self.name
        body = spec.worldbody.add_body(name=n, pos=list(self.pos), quat=self.quat)
        body.add_site(name=f"{n}_frame", pos=[0, 0, 0], size=[0.004, 0, 0])
        for i, (center, size) in enumerate(self._walls()):
            add_box_geom(body, f"{n}_gate{i}", size, center, _GATE_RGBA, 0.2)
        h, d, s = self.slot_half_width, self.throw, self.plane_spacing
        lock_top = _WALL_TOP
        lock_bottom = self.pin_radius - self.lockout_clearance
        add_box_geom(body, f"{n}_lockout", (_LOCKOUT_THICKNESS, 2 * h + 0.002, lock_top - lock_bottom),
                     (-h - _LOCKOUT_THICKNESS / 2, s, (lock_top + lock_bottom) / 2), _LOCKOUT_RGBA, 0.2)
        # the ramp on the reverse side: leaving reverse presses the lever under the wall by itself
        x_b, z_b = -h - _LOCKOUT_THICKNESS, lock_bottom
        x_a, z_a = x_b - _RAMP_LENGTH, self.pin_radius + 0.0005
        length = float(np.hypot(x_b - x_a, z_b - z_a))
        pitch = float(np.arctan2(z_a - z_b, x_b - x_a))
        normal = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
        mid = np.array([(x_a + x_b) / 2, s, (z_a + z_b) / 2]) + normal * _RAMP_THICKNESS / 2
        ramp = add_box_geom(body, f"{n}_lockout_ramp", (length, 2 * h + 0.002, _RAMP_THICKNESS), mid,
                            _LOCKOUT_RGBA, 0.2)
        ramp.quat = [float(np.cos(pitch / 2)), 0.0, float(np.sin(pitch / 2)), 0.0]
        lever = body.add_body(name=f"{n}_lever")
        lever.gravcomp = 1.0  # the stick's pivot carries the lever's weight
        reach = (d + h + 0.002, s + h + 0.002)
        for axis, name, lo, hi in ((0, "x", -reach[0], reach[0]), (1, "y", -reach[1], reach[1]),
                                   (2, "z", -self.press_depth, 0.0)):
            joint = lever.add_joint(name=f"{n}_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE,
                                    axis=[1.0 if k == axis else 0.0 for k in range(3)])
            joint.range = [lo, hi]
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.damping = [self.damping, 0.0, 0.0]
            joint.armature = 0.01
            if name == "z":
                joint.stiffness = [self.lift_stiffness, 0.0, 0.0]
                joint.springref = self.lift_preload
            else:
                set_dry_friction(joint, self.friction)
        pin = lever.add_geom(name=f"{n}_pin", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.pin_radius, 0, 0],
                             rgba=list(_KNOB_RGBA))
        pin.friction = [0.2, 0.005, 0.0001]
        pin.mass = 0.2 * self.mass
        stick = lever.add_geom(name=f"{n}_stick", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                               size=[0.004, self.knob_height / 2, 0], pos=[0, 0, self.knob_height / 2],
                               rgba=list(_KNOB_RGBA))
        stick.contype = 0
        stick.conaffinity = 0
        stick.mass = 0.3 * self.mass
        knob = lever.add_geom(name=f"{n}_knob_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.018, 0, 0],
                              pos=[0, 0, self.knob_height - 0.018], rgba=list(_KNOB_RGBA))
        knob.contype = 0
        knob.conaffinity = 0
        knob.mass = 0.5 * self.mass
        lever.add_site(name=f"{n}_knob", pos=[0, 0, self.knob_height], size=[0.005, 0, 0], rgba=[1, 0, 0, 1])
        add_grasp(spec, f"{n}_grasp", f"{n}_lever", (0.0, 0.0, self.knob_height), "connect")

    def _walls(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """``(centre, size)`` of the gate blocks: everything around the lane and the slots."""
        h, d, s = self.slot_half_width, self.throw, self.plane_spacing
        m = 0.01
        z_c, z_h = (_WALL_TOP - _WALL_BOTTOM) / 2, _WALL_TOP + _WALL_BOTTOM
        x_end, y_end = d + h, s + h
        out: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = []
        for sign in (1.0, -1.0):
            # end caps beyond the slot ends, and the outer walls beside the 1-2 and 5-R slots
            out.append(((sign * (x_end + m / 2), 0.0, z_c), (m, 2 * (y_end + m), z_h)))
            out.append(((0.0, sign * (y_end + m / 2), z_c), (2 * x_end, m, z_h)))
            # between the slots, in front of and behind the lane
            for y_lo, y_hi in ((-s + h, -h), (h, s - h)):
                out.append(((sign * (h + x_end) / 2, (y_lo + y_hi) / 2, z_c), (x_end - h, y_hi - y_lo, z_h)))
        return out

    def attach(self, sim: SimHandle) -> GearboxMechanism:
        """Create the gearbox's runtime for a compiled scene and add it to ``sim``'s mechanisms."""
        mech = GearboxMechanism(self, sim.model, sim.data)
        sim.add_mechanism(mech)
        return mech


class GearboxMechanism:
    """The runtime of a :class:`Gearbox`: the detents and the ground truth for grading.

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism`; the robot never sees it.
    """

    def __init__(self, gearbox: Gearbox, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        n = gearbox.name
        self.gearbox = gearbox
        self.model = model
        self.data = data
        self.grasp = Grasp(model, f"{n}_grasp")
        d = gearbox.throw
        self.detent = Detent(model, f"{n}_x", (-d, 0.0, d), gearbox.detent_width, gearbox.detent_force)
        self._q = [int(model.joint(f"{n}_{a}").qposadr[0]) for a in "xyz"]
        self.knob_site = model.site(f"{n}_knob").id

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.detent.before_step(model, data)

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do after the step."""

    def set_lever(self, x: float, y: float) -> None:
        """Put the pin at ``(x, y)`` (fixture frame, m) at rest (after a reset, before a run)."""
        self.data.qpos[self._q[0]] = x
        self.data.qpos[self._q[1]] = y
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def pin(self) -> FloatArray:
        """The pin's position ``(x, y, z)`` in the fixture frame (m)."""
        return np.array([float(self.data.qpos[q]) for q in self._q])

    def gear(self, tolerance: float = 0.01) -> str | None:
        """The engaged gear (pin within ``tolerance`` m of its slot end), or None."""
        x, y, _ = self.pin()
        for name, (gx, gy) in self.gearbox.gear_positions.items():
            if abs(x - gx) <= tolerance and abs(y - gy) <= tolerance:
                return name
        return None

    def truth(self) -> dict[str, Any]:
        return {"pin_m": self.pin().tolist(), "gear": self.gear()}
