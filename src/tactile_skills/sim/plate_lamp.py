"""A car licence-plate lamp: a clipped cover over a bayonet bulb (seed A.3 §4.4, Fig. 12).

Fixture frame (``pos``/``euler_deg``): origin at the centre of the base's underside, +z up
(out of the lamp), +x along the lamp's length. Bodies (``<n>`` is the fixture name):

* ``<n>`` (fixed): the base block (``base_size``), the bayonet socket's slot walls inside it,
  and a tray beside it (``tray_offset`` along x) where the cover is put down;
* ``<n>_cover`` (free, a top-level body): a shell (top plate and four walls) standing on the base over the bulb.
  Its frame is the centre of its top face, site ``<n>_cover_grip``: where the robot holds it
  (a ``weld`` grasp ``<n>_cover_grasp``, :func:`~tactile_skills.sim.grasp.add_grasp`);
* ``<n>_bulb`` on a slide ``<n>_bulb_z`` (0 seated, + out) and a hinge ``<n>_bulb_turn``
  (about +z, 0 locked) on the socket axis, with two pins; its top, site ``<n>_bulb_grip``, is
  where the robot holds it (``weld`` grasp ``<n>_bulb_grasp``);
* ``<n>_plunger`` on a slide below the bulb: the socket's spring (``spring_stiffness``,
  preloaded by ``spring_preload``) pushes the bulb up while they touch and stays behind when
  the bulb is pulled out. The bulb's contacts in the socket give its slide dry friction
  (``bulb_friction``, above the spring's force), so a pushed-in bulb stays in while it is turned.

The side pins (:class:`SidePins`): two ``connect`` equalities (built with
:func:`~tactile_skills.sim.devices.latch.add_latch`) hold the cover's ±x walls to the base.
Each step the mechanism reads their opening loads ``L₊, L₋`` (N, along the base's +z, as a
:class:`~tactile_skills.sim.devices.latch.Latch` does); the clip lets go of both when the net pull
(``L₊ + L₋`` less the cover's contact force on the base) exceeds ``release_force`` *and*
the twist ``a |L₋ − L₊|`` about y (``a`` the pins' half spacing) exceeds ``release_torque``,
for ``PERSISTENCE`` seconds — a force along z plus a torque about y, as the seed's cover
needs; either alone holds. Pressed back onto its seat
(within ``seat_tolerance`` of the seated pose and ``seat_force`` into the base) the cover
clips on again (assembly).

The bayonet (J-slot) is geometry: per pin, blocks at the pin's radius leave free the *notch*
(locked angle, from the seated height down to the slot's bottom), the *horizontal leg* at the
bottom (``push_depth`` below the seat) over ``turn_deg``, and the *entry leg* up from its open
end to the base's top. So the bulb comes out by *push* (down to the leg), *turn* (about +z by
``turn_deg``), *pull*; pushing while turned only reaches the bottom again. The bulb stays on
its joints when out (it is not released into free flight): the seed's robot aligns it by its
compliance, ours is aligned by the socket's axis.

Ground truth (:class:`PlateLampMechanism`): cover clipped and seated, cover pose; bulb height
and angle, seated in its notch, out.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
from pydantic import Field, PositiveFloat, model_validator

from tactile_skills.geometry.rotations import (
    matrix_from_quat,
    quat_conjugate,
    quat_multiply,
    rotation_error,
)
from tactile_skills.sim.devices.base import harden_contacts
from tactile_skills.sim.devices.latch import PERSISTENCE, add_latch, equality_rows
from tactile_skills.sim.fixtures import Fixture, Size3, add_box_geom, register_fixture
from tactile_skills.sim.grasp import Grasp, add_grasp, set_dry_friction

if TYPE_CHECKING:
    from tactile_skills.sim.devices.base import SimHandle

_BASE_RGBA = (0.15, 0.15, 0.16, 1.0)
_COVER_RGBA = (0.9, 0.9, 0.95, 0.45)
_BULB_RGBA = (1.0, 0.95, 0.7, 1.0)
_PIN_RGBA = (0.75, 0.6, 0.3, 1.0)
#: Wall thickness of the cover shell (m).
_SHELL = 0.002
#: Pin radius (m) and the slot's clearance around it (m).
_PIN = 0.0012
_SLOT_CLEARANCE = 0.0016
#: Radial thickness of the slot-wall blocks (m).
_WALL_DEPTH = 0.004
#: Bulb: radius of the glass (m), pin centre radius (m), glass height above the seat (m).
_BULB_RADIUS = 0.009
_PIN_RADIUS = 0.012
_GLASS = 0.022
#: Reflected inertia of the bulb's and the plunger's slides (kg): MuJoCo's soft constraints
#: act through the effective mass, and a 5 g bulb would sink millimetres into its stops.
_ARMATURE_SLIDE = 0.05
#: Reflected inertia of the cover's free joint (kg, kg·m²) and of the bulb's turn (kg·m²), for the
#: same reason: the grasps' welds and the side pins act through the parts' rotational inertia
#: (~1e-5 kg·m² for the 20 g shell, less for the bulb), so without it they would yield ~0.5 rad
#: under a fraction of a newton-metre.
_ARMATURE_COVER = 0.005
_ARMATURE_TURN = 0.005
#: Joint-limit solver parameters of the socket's stops: stiff (time constant s, damping ratio).
_LIMIT_SOLREF = (0.002, 1.0)


@register_fixture
class PlateLamp(Fixture):
    """The licence-plate lamp of the module docstring. Lengths in m, forces in N, torques in N·m."""

    type: Literal["plate_lamp"] = "plate_lamp"
    base_size: Size3 = Field((0.1, 0.05, 0.03), description="base block: length, width, height (m)")
    cover_size: Size3 = Field((0.08, 0.04, 0.03), description="cover shell: length, width, height (m)")
    cover_mass: PositiveFloat = Field(0.02, le=1.0, description="(kg)")
    release_force: PositiveFloat = Field(6.0, le=200.0, description="pull that, with the twist, frees the clip (N)")
    release_torque: PositiveFloat = Field(0.15, le=20.0,
                                          description="twist about y that, with the pull, frees it (N·m)")
    seat_force: PositiveFloat = Field(2.0, le=100.0, description="press that clips the cover back on (N)")
    seat_tolerance: PositiveFloat = Field(0.002, le=0.01, description="seated-pose distance that clips on (m)")
    push_depth: PositiveFloat = Field(0.006, ge=0.004, le=0.02, description="seat to the slot's bottom (m)")
    turn_deg: PositiveFloat = Field(30.0, ge=15.0, le=60.0, description="turn from locked to open (deg)")
    spring_stiffness: PositiveFloat = Field(150.0, le=5000.0, description="socket spring (N/m)")
    spring_preload: PositiveFloat = Field(0.005, le=0.03, description="spring compression when seated (m)")
    bulb_friction: PositiveFloat = Field(2.5, le=50.0, description="friction of the bulb in its socket (N)")
    tray_offset: float = Field(0.13, ge=0.08, le=0.5, description="tray centre from the lamp's along +x (m)")

    @model_validator(mode="after")
    def _fits(self) -> PlateLamp:
        bl, bw, bh = self.base_size
        cl, cw, _ = self.cover_size
        if cl > bl or cw > bw:
            raise ValueError(f"the cover {list(self.cover_size)} must fit on the base {list(self.base_size)}")
        if min(cw, bw) - 2 * _SHELL < 2 * (_PIN_RADIUS + _WALL_DEPTH):
            raise ValueError(f"the socket (Ø {2 * (_PIN_RADIUS + _WALL_DEPTH)} m) does not fit a cover {cw} m wide")
        if self.seat_height - self.push_depth - 3 * _PIN < 0.004:
            raise ValueError(f"push_depth {self.push_depth} m does not fit in a base {bh} m high")
        return self

    # -- geometry ---------------------------------------------------------------------------

    @property
    def pin_spacing(self) -> float:
        """Distance of each side pin from the cover's centre along x (m)."""
        return self.cover_size[0] / 2 - _SHELL / 2

    @property
    def seat_height(self) -> float:
        """Fixture z of the pins' centres with the bulb seated (m): the top of the notch."""
        return self.base_size[2] - 0.008

    @property
    def notch_play(self) -> float:
        """The bulb's free turn in its notch (rad): the pin (radius ``ρ``, centre at ``r``) has
        ``c/2`` of the slot clearance to the tooth's face, a plane at ``r sin(−θ_m) + ρ + c/2``
        along the tangent of the slot's mid angle ``θ_m = turn_deg / 2`` (:meth:`_slot_walls`),
        so it touches the tooth at ``θ = θ_m + asin(sin(−θ_m) + c / (2 r))``."""
        mid = math.radians(self.turn_deg) / 2
        return mid + math.asin(math.sin(-mid) + _SLOT_CLEARANCE / (2 * _PIN_RADIUS))

    @property
    def cover_grip(self) -> tuple[float, float, float]:
        """The cover's grip (top centre) in the fixture frame (m)."""
        return (0.0, 0.0, self.base_size[2] + self.cover_size[2])

    @property
    def bulb_grip(self) -> tuple[float, float, float]:
        """The bulb's grip (top) in the fixture frame with the bulb seated (m)."""
        return (0.0, 0.0, self.base_size[2] + _GLASS)

    @property
    def tray_top(self) -> tuple[float, float, float]:
        """Centre of the tray's top face (m, fixture frame)."""
        return (self.tray_offset, 0.0, self.base_size[2])

    # -- build ------------------------------------------------------------------------------

    def build(self, spec: mujoco.MjSpec) -> None:
        n = self.name
        bl, bw, bh = self.base_size
        body = spec.worldbody.add_body(name=n, pos=list(self.pos), quat=self.quat)
        body.add_site(name=f"{n}_frame", pos=[0, 0, 0], size=[0.003, 0, 0])
        # the base around a socket bore: four blocks, so the bulb and its slot walls fit inside
        bore = _PIN_RADIUS + _WALL_DEPTH
        for sign in (1.0, -1.0):
            add_box_geom(body, f"{n}_base_x{int(sign)}", ((bl / 2 - bore), bw, bh),
                         (sign * (bore + bl / 2) / 2, 0, bh / 2), _BASE_RGBA, 0.5)
            add_box_geom(body, f"{n}_base_y{int(sign)}", (2 * bore, (bw / 2 - bore), bh),
                         (0, sign * (bore + bw / 2) / 2, bh / 2), _BASE_RGBA, 0.5)
        add_box_geom(body, f"{n}_socket_floor", (2 * bore, 2 * bore, 0.004), (0, 0, 0.002), _BASE_RGBA, 0.5)
        for k, (center, size, yaw) in enumerate(self._slot_walls()):
            geom = add_box_geom(body, f"{n}_slot{k}", size, center, _BASE_RGBA, 0.2)
            geom.quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        tray = add_box_geom(body, f"{n}_tray", (0.1, 0.08, bh), (self.tray_offset, 0, bh / 2), _BASE_RGBA, 0.8)
        tray.rgba = [0.3, 0.3, 0.32, 1.0]
        harden_contacts(body)
        self._build_cover(spec, body)
        self._build_bulb(spec, body)

    def _build_cover(self, spec: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        n = self.name
        cl, cw, ch = self.cover_size
        world = np.asarray(self.pos) + matrix_from_quat(self.quat) @ np.asarray(self.cover_grip)
        cover = spec.worldbody.add_body(name=f"{n}_cover", pos=world.tolist(), quat=self.quat)
        free = cover.add_freejoint(name=f"{n}_cover_free")
        free.armature = _ARMATURE_COVER
        m = self.cover_mass
        add_box_geom(cover, f"{n}_cover_top", (cl, cw, _SHELL), (0, 0, -_SHELL / 2), _COVER_RGBA, 0.6, m / 3)
        for sign in (1.0, -1.0):
            add_box_geom(cover, f"{n}_cover_x{int(sign)}", (_SHELL, cw, ch - _SHELL),
                         (sign * (cl - _SHELL) / 2, 0, -(ch + _SHELL) / 2), _COVER_RGBA, 0.6, m / 6)
            add_box_geom(cover, f"{n}_cover_y{int(sign)}", (cl - 2 * _SHELL, _SHELL, ch - _SHELL),
                         (0, sign * (cw - _SHELL) / 2, -(ch + _SHELL) / 2), _COVER_RGBA, 0.6, m / 6)
        cover.add_site(name=f"{n}_cover_grip", pos=[0, 0, 0], size=[0.003, 0, 0], rgba=[1, 0, 0, 1])
        for sign, tag in ((1.0, "p"), (-1.0, "m")):
            add_latch(spec, f"{n}_pin_{tag}", f"{n}_cover", n, (sign * self.pin_spacing, 0.0, -ch))
        harden_contacts(cover)
        spec.add_exclude(bodyname1=f"{n}_cover", bodyname2=f"{n}_bulb")
        add_grasp(spec, f"{n}_cover_grasp", f"{n}_cover", (0.0, 0.0, 0.0), "weld")

    def _build_bulb(self, spec: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        n = self.name
        zs = self.seat_height
        bulb = body.add_body(name=f"{n}_bulb", pos=[0.0, 0.0, zs])
        slide = bulb.add_joint(name=f"{n}_bulb_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        slide.range = [-self.push_depth - 0.001, self.base_size[2] + 0.04 - zs]
        slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        slide.damping = [0.5, 0.0, 0.0]
        slide.armature = _ARMATURE_SLIDE
        slide.solref_limit = list(_LIMIT_SOLREF)
        set_dry_friction(slide, self.bulb_friction)
        turn = bulb.add_joint(name=f"{n}_bulb_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
        turn.range = [-math.radians(5.0), math.radians(self.turn_deg + 5.0)]
        turn.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        turn.damping = [0.005, 0.0, 0.0]
        turn.armature = _ARMATURE_TURN
        turn.solref_limit = list(_LIMIT_SOLREF)
        glass_top = self.base_size[2] + _GLASS - zs
        base_len = 0.004
        cap = bulb.add_geom(name=f"{n}_bulb_base", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                            size=[_BULB_RADIUS, base_len / 2, 0], pos=[0, 0, -base_len / 2], rgba=list(_PIN_RGBA))
        cap.mass = 0.002
        glass = bulb.add_geom(name=f"{n}_bulb_glass", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                              size=[0.006, (glass_top - 0.012) / 2, 0], pos=[0, 0, (glass_top + 0.0) / 2],
                              rgba=list(_BULB_RGBA))
        glass.contype = 0
        glass.conaffinity = 0
        glass.mass = 0.003
        for sign in (1.0, -1.0):
            pin = bulb.add_geom(name=f"{n}_bulb_pin{int(sign)}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                                size=[_PIN, 0, 0], pos=[sign * _PIN_RADIUS, 0, 0], rgba=list(_PIN_RGBA))
            pin.mass = 0.0005
        bulb.add_site(name=f"{n}_bulb_grip", pos=[0, 0, glass_top], size=[0.002, 0, 0], rgba=[1, 0, 0, 1])
        plunger = body.add_body(name=f"{n}_plunger", pos=[0.0, 0.0, zs - base_len])
        plunger.gravcomp = 1.0
        ps = plunger.add_joint(name=f"{n}_plunger_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        ps.range = [-self.push_depth - 0.002, 0.0]
        ps.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        ps.stiffness = [self.spring_stiffness, 0.0, 0.0]
        ps.springref = self.spring_preload
        ps.damping = [0.2, 0.0, 0.0]
        ps.armature = _ARMATURE_SLIDE
        ps.solref_limit = list(_LIMIT_SOLREF)
        add_box_geom(plunger, f"{n}_plunger_pad", (0.008, 0.008, 0.002), (0, 0, -0.001), _PIN_RGBA, 0.3, 0.001)
        harden_contacts(bulb, plunger)
        add_grasp(spec, f"{n}_bulb_grasp", f"{n}_bulb", (0.0, 0.0, glass_top), "weld")

    def _slot_walls(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float], float]]:
        """``(centre, size, yaw)`` of the J-slot blocks of both pins, in the fixture frame.

        Each block lies in the plane tangent to the pins' circle at the slot's mid angle, so a
        pin (radius :data:`_PIN_RADIUS`, turning ±``turn_deg``/2 about it) stays inside the
        blocks' radial depth. Slot coordinates: ``s`` along the tangent (the pin at angle θ is
        at ``r sin(θ − θ_m)``), ``z`` the pin centre's height.
        """
        r, h = _PIN_RADIUS, _PIN + _SLOT_CLEARANCE / 2
        mid = math.radians(self.turn_deg) / 2
        s0, s1 = r * math.sin(-mid), r * math.sin(mid)
        z_seat = self.seat_height
        z_bot = z_seat - self.push_depth
        z_top = self.base_size[2]
        m = 0.003
        z_lo = z_bot - h - m
        rects = [
            (s0 - h - m, s0 - h, z_lo, z_top),              # beside the notch
            (s1 + h, s1 + h + m, z_lo, z_top),              # beside the entry leg
            (s0 - h, s1 + h, z_lo, z_bot - h),              # under the horizontal leg
            (s0 - h, s0 + h, z_seat + h, z_top),            # over the notch
            (s0 + h, s1 - h, z_bot + h, z_top),             # the tooth between notch and entry leg
        ]
        walls = []
        for k in range(2):
            yaw = mid + k * math.pi
            c, s = math.cos(yaw), math.sin(yaw)
            for a, b, lo, hi in rects:
                sc = (a + b) / 2
                x, y = r * c - sc * s, r * s + sc * c
                walls.append(((x, y, (lo + hi) / 2), (_WALL_DEPTH, b - a, hi - lo), yaw))
        return walls

    def attach(self, sim: SimHandle) -> PlateLampMechanism:
        """Create the lamp's runtime for a compiled scene and add it to ``sim``'s mechanisms."""
        mech = PlateLampMechanism(self, sim.model, sim.data)
        sim.add_mechanism(mech)
        return mech


class SidePins:
    """The cover's clip: two side pins freed by a pull plus a twist (module docstring).

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism`. Whether the pins hold is
    ``data.eq_active`` itself, so a restored simulator snapshot restores the clip too.

    Attributes:
        pull: the net pull on the cover of the last step (N): ``L₊ + L₋`` less the cover's
            contact force on the base (a twist that presses one edge down pulls nothing).
        twist: ``a |L₋ − L₊|`` of the last step (N·m).
    """

    def __init__(self, lamp: PlateLamp, model: mujoco.MjModel) -> None:
        n = lamp.name
        self.lamp = lamp
        self.ids = [int(model.equality(f"{n}_pin_{tag}").id) for tag in ("p", "m")]
        self.cover = int(model.body(f"{n}_cover").id)
        self.base = int(model.body(n).id)
        self._seat_pos = np.asarray(lamp.cover_grip, dtype=float)
        self.pull = 0.0
        self.twist = 0.0
        self._f6 = np.zeros(6)
        self._above_since: float | None = None

    def holding(self, data: mujoco.MjData) -> bool:
        return bool(data.eq_active[self.ids[0]] and data.eq_active[self.ids[1]])

    def seat_error(self, data: mujoco.MjData) -> tuple[float, float]:
        """Distance (m) and angle (rad) of the cover from its seated pose on the base."""
        R = data.xmat[self.base].reshape(3, 3)
        pos = R.T @ (data.xpos[self.cover] - data.xpos[self.base])
        rel = quat_multiply(quat_conjugate(data.xquat[self.base]), data.xquat[self.cover])
        return float(np.linalg.norm(pos - self._seat_pos)), float(np.linalg.norm(rotation_error(rel, [1, 0, 0, 0])))

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do before the step: the pins act through their constraints."""

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if not self.holding(data):
            self.pull = self.twist = 0.0
            self._reseat(model, data)
            return
        up = data.xmat[self.base].reshape(3, 3)[:, 2]
        loads = []
        for eq in self.ids:
            rows = equality_rows(data, eq)
            loads.append(-float(data.efc_force[rows] @ up) if rows.stop - rows.start == 3 else 0.0)
        self.pull = loads[0] + loads[1] - self.press(model, data)
        self.twist = self.lamp.pin_spacing * abs(loads[1] - loads[0])
        t = float(data.time)
        if self.pull < self.lamp.release_force or self.twist < self.lamp.release_torque:
            self._above_since = None
            return
        if self._above_since is None or self._above_since > t:
            self._above_since = t
        if t - self._above_since >= PERSISTENCE - 1e-9:
            for eq in self.ids:
                data.eq_active[eq] = 0
            self._above_since = None

    def _reseat(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Clip the cover on again when it is pressed onto its seat."""
        distance, angle = self.seat_error(data)
        if distance > self.lamp.seat_tolerance or angle > 10.0 * self.lamp.seat_tolerance:
            return
        if self.press(model, data) >= self.lamp.seat_force:
            for eq in self.ids:
                data.eq_active[eq] = 1

    def press(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """Total normal contact force between the cover and the base (N)."""
        total = 0.0
        for i in range(data.ncon):
            con = data.contact[i]
            bodies = (int(model.geom_bodyid[con.geom1]), int(model.geom_bodyid[con.geom2]))
            if con.efc_address >= 0 and self.cover in bodies and self.base in bodies:
                mujoco.mj_contactForce(model, data, i, self._f6)
                total += float(self._f6[0])
        return total


class PlateLampMechanism:
    """The runtime of a :class:`PlateLamp`: the side pins and the ground truth for grading.

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism`; the robot never sees it.
    """

    def __init__(self, lamp: PlateLamp, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        n = lamp.name
        self.lamp = lamp
        self.model = model
        self.data = data
        self.pins = SidePins(lamp, model)
        self.cover_grasp = Grasp(model, f"{n}_cover_grasp")
        self.bulb_grasp = Grasp(model, f"{n}_bulb_grasp")
        self._z = int(model.joint(f"{n}_bulb_z").qposadr[0])
        self._turn = int(model.joint(f"{n}_bulb_turn").qposadr[0])
        self.bulb_site = model.site(f"{n}_bulb_grip").id

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.pins.before_step(model, data)

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.pins.after_step(model, data)

    def bulb_height(self) -> float:
        """Bulb slide (m): 0 seated in the notch, negative pushed in, positive pulled out."""
        return float(self.data.qpos[self._z])

    def bulb_angle(self) -> float:
        """Bulb turn (rad): 0 locked, ``turn_deg`` open."""
        return float(self.data.qpos[self._turn])

    def bulb_out(self) -> bool:
        """The pins have left the socket (above the entry leg's top)."""
        return self.bulb_height() > self.lamp.base_size[2] - self.lamp.seat_height + 2 * _PIN

    def bulb_seated(self) -> bool:
        """The pins sit in their notches: at the locked angle and above the horizontal leg, so
        the bayonet holds the bulb (it can neither turn nor come out)."""
        above_leg = -self.lamp.push_depth + 2.0 * (_PIN + _SLOT_CLEARANCE / 2)
        return self.bulb_height() > above_leg and abs(self.bulb_angle()) <= math.radians(3.0)

    def cover_on(self) -> bool:
        """The side pins hold the cover."""
        return self.pins.holding(self.data)

    def truth(self) -> dict[str, Any]:
        distance, angle = self.pins.seat_error(self.data)
        return {"cover_on": self.cover_on(), "cover_seat_error_m": distance,
                "cover_seat_error_deg": math.degrees(angle),
                "bulb_height_m": self.bulb_height(), "bulb_angle_deg": math.degrees(self.bulb_angle()),
                "bulb_seated": self.bulb_seated(), "bulb_out": self.bulb_out()}
