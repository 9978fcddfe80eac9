"""A door with a lever handle, a latch and a hook lock (seed A.3 §4.2, Fig. 8).

The door
--------
Fixture frame (``pos``/``euler_deg``): origin on the hinge axis at its foot, +z up the hinge
axis, +y from the hinge across the closed leaf to its free edge, +x the leaf's normal pointing
*away* from the robot; the door opens toward −x (toward the robot) by turning about +z.

Bodies (``<n>`` is the fixture name):

* ``<n>`` (fixed): the jamb post beyond the free edge with two *keepers*, blocks in front of
  the leaf's edge that the tongues hook behind;
* ``<n>_leaf`` on the hinge ``<n>_hinge`` (angle θ, 0 closed … ``open_limit_deg``, a door
  stop) with a door closer: a spring ``hinge_stiffness`` preloaded to ``hinge_preload`` when
  closed, so an unlatched door does not drift open under the compliant robot;
* ``<n>_handle`` on the leaf, hinge ``<n>_handle`` about the leaf normal at the pivot, which
  sits ``handle_inset`` from the free edge at ``handle_height``. Angle φ: positive lifts the
  grip, which lies ``lever_length`` from the pivot toward the hinge and ``standoff`` in front
  of the leaf (site ``<n>_grip``). Range ``−handle_down_deg … handle_up_deg``, balanced
  (gravity compensated), with dry friction ``handle_friction`` (it stays where the robot leaves
  it, and a pull on a door that is free to swing turns the door rather than the handle) and an
  optional return spring ``handle_stiffness`` to φ = 0. The handle carries the *latch tongue*,
  a bar from the pivot through the leaf's edge into the jamb (so it moves opposite to the grip);
* ``<n>_hook`` on the leaf, hinge ``<n>_hook`` coaxial with the handle. Angle ψ: 0 locked,
  ``hook_unlocked_deg`` unlocked (range 0 … ``hook_unlocked_deg + 4°``). Its *hook tongue*
  runs beside the latch tongue.

Locking, by contact: the door cannot turn while either tongue is behind its keeper. The latch
keeper catches the latch tongue for every handle angle above ``latch_release_deg`` below
horizontal (pressing the handle down releases the latch, lifting it does not); the hook keeper
catches the hook tongue while ψ is below about half of ``hook_unlocked_deg``.

Throwing the hook (seed A.3 §4.2, Fig. 8a: "it was first necessary to turn the hook up to
unlock it before proceeding with the ordinary door-opening procedure"): a full lift of the
handle (to within ``throw_margin_deg`` of its upper stop, position D) turns the hook up, where a
detent holds it for the rest of the episode whatever the handle does next. The detent is the
mechanism :class:`DoorMechanism`: it switches, once, the set point of a spring
(``hook_stiffness``, damped) that drives the hook, which then moves by the physics. So a locked
door opens with *up (D, throw the hook), down (A, then B: release the latch), pull (C)*, an
unlocked one with *down, pull*; pulling with the handle down stays put while the door is locked
(seed A.3 §4.2: "the system applying action 1 remains in the same position B"). Whether the door
is locked is hidden in the pose at A and B, but it changes only one way, at D, so a learner whose
state holds the previous pose (eq. (10), κ = 1) sees a failed pull as the state (B, B).

``locked`` sets the hook's initial angle (through the joint's ``ref``, so the simulator's reset
state is that lock state); :meth:`DoorMechanism.set_lock` changes it after a reset.

The robot holds the handle through a ``connect`` grasp (:mod:`tactile_skills.sim.grasp`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.sim.fixtures import Fixture, add_box_geom, register_fixture
from tactile_skills.sim.grasp import Grasp, add_grasp, set_dry_friction

if TYPE_CHECKING:
    from tactile_skills.sim.devices.base import SimHandle

_WOOD_RGBA = (0.62, 0.45, 0.3, 1.0)
_FRAME_RGBA = (0.85, 0.85, 0.82, 1.0)
_STEEL_RGBA = (0.7, 0.7, 0.74, 1.0)
_BRASS_RGBA = (0.8, 0.65, 0.25, 1.0)


@register_fixture
class Door(Fixture):
    """A lever-handle door with a latch and a hook lock; model and frames in the module docstring.

    Defaults: a 0.5 × 0.6 m leaf of 2 kg, the handle pivot 6 cm from the free edge at 0.3 m, a
    14 cm lever 9 cm in front of the leaf, balanced, with friction and without a return spring
    (the robot is compliant across its motion, seed A.3 §4: a sprung handle would creep back
    while a direction is tested or the door is pulled, and the latch would catch again), locked.
    """

    type: Literal["door"] = "door"
    width: PositiveFloat = Field(0.5, le=1.2, description="leaf width, hinge axis to free edge (m)")
    height: PositiveFloat = Field(0.6, le=2.5, description="leaf height (m)")
    thickness: PositiveFloat = Field(0.04, ge=0.03, le=0.08, description="leaf thickness (m)")
    bottom: NonNegativeFloat = Field(0.05, le=1.0, description="leaf bottom edge above the origin (m)")
    mass: PositiveFloat = Field(2.0, le=50.0, description="leaf mass (kg)")
    hinge_stiffness: NonNegativeFloat = Field(1.5, le=50.0, description="door closer spring (N·m/rad)")
    hinge_preload: NonNegativeFloat = Field(0.45, le=50.0, description="door closer torque when closed (N·m)")
    hinge_damping: NonNegativeFloat = Field(0.5, le=50.0, description="(N·m·s/rad)")
    open_limit_deg: PositiveFloat = Field(100.0, le=170.0, description="hinge range (deg)")
    handle_height: PositiveFloat = Field(0.3, le=2.0, description="handle pivot above the origin (m)")
    handle_inset: PositiveFloat = Field(0.06, ge=0.03, le=0.2, description="pivot to free edge (m)")
    lever_length: PositiveFloat = Field(0.14, ge=0.04, le=0.25, description="pivot to grip (m)")
    standoff: PositiveFloat = Field(0.09, ge=0.03, le=0.2, description="grip in front of the leaf (m)")
    handle_down_deg: PositiveFloat = Field(40.0, ge=20.0, le=80.0, description="handle range down (deg)")
    handle_up_deg: PositiveFloat = Field(30.0, ge=20.0, le=60.0, description="handle range up (deg)")
    handle_stiffness: NonNegativeFloat = Field(0.0, le=20.0, description="return spring (N·m/rad)")
    handle_damping: NonNegativeFloat = Field(0.3, le=5.0, description="(N·m·s/rad)")
    handle_friction: NonNegativeFloat = Field(0.6, le=5.0, description="dry friction of the handle (N·m)")
    hook_unlocked_deg: PositiveFloat = Field(26.0, ge=20.0, le=50.0, description="hook angle when unlocked (deg)")
    hook_stiffness: PositiveFloat = Field(0.5, le=10.0, description="spring driving the hook (N·m/rad)")
    throw_margin_deg: PositiveFloat = Field(4.0, ge=1.0, le=15.0, validate_default=True,
                                            description="lift to this close to the upper stop throws the hook (deg)")
    locked: bool = Field(True, description="the hook's initial state")

    @model_validator(mode="after")
    def _fits(self) -> Door:
        if not self.bottom + 0.06 <= self.handle_height <= self.bottom + self.height - 0.06:
            raise ValueError(f"handle_height {self.handle_height} m must lie 6 cm inside the leaf "
                             f"({self.bottom} … {self.bottom + self.height} m)")
        if self.handle_inset + self.lever_length + 0.03 > self.width:
            raise ValueError(f"handle_inset + lever_length ({self.handle_inset + self.lever_length} m) leaves "
                             f"no room on a {self.width} m leaf")
        if self.hinge_preload > 0.0 and self.hinge_stiffness == 0.0:
            raise ValueError("hinge_preload needs a hinge_stiffness > 0 (the preload is the closer spring's)")
        if self.throw_margin_deg >= self.handle_up_deg / 2:
            raise ValueError(f"throw_margin_deg {self.throw_margin_deg} must be below half of handle_up_deg "
                             f"{self.handle_up_deg}: the hook is thrown by a full lift")
        return self

    # -- geometry (part of the task definition: what the robot's task designer knows) ----

    @property
    def pivot(self) -> tuple[float, float, float]:
        """Handle pivot in the leaf frame (m)."""
        return (0.0, self.width - self.handle_inset, self.handle_height)

    @property
    def grip(self) -> tuple[float, float, float]:
        """Grip point of the horizontal handle in the leaf frame (m): the grasp point."""
        return (-self.thickness / 2 - self.standoff, self.pivot[1] - self.lever_length, self.handle_height)

    def grip_world(self, door_angle: float = 0.0, handle_angle: float = 0.0) -> FloatArray:
        """World position (m) of the grip with the door at ``door_angle`` and the handle at
        ``handle_angle`` (rad, positive up)."""
        x, y_p, z_p = self.grip[0], self.pivot[1], self.pivot[2]
        leaf = np.array([x, y_p - self.lever_length * math.cos(handle_angle),
                         z_p + self.lever_length * math.sin(handle_angle)])
        c, s = math.cos(door_angle), math.sin(door_angle)
        turned = np.array([c * leaf[0] - s * leaf[1], s * leaf[0] + c * leaf[1], leaf[2]])
        return np.asarray(self.pos) + matrix_from_quat(self.quat) @ turned

    def opening_angle(self, p_world: FloatArray) -> float:
        """The door angle (rad) a grip at ``p_world`` corresponds to, with the handle pressed
        down: the task's goal test on the measured TCP position (grading uses the hinge)."""
        R = matrix_from_quat(self.quat)
        local = R.T @ (np.asarray(p_world, dtype=float) - np.asarray(self.pos))
        down = R.T @ (self.grip_world(0.0, -math.radians(self.handle_down_deg)) - np.asarray(self.pos))
        return math.atan2(local[1], local[0]) - math.atan2(down[1], down[0])

    @property
    def latch_release_deg(self) -> float:
        """Handle angle below horizontal (deg) beyond which the latch tongue clears both keepers."""
        clear = _KEEPER_TOP_HOOK + _TONGUE / 2
        return math.degrees(math.atan2(clear, self.handle_inset + _KEEPER_GAP))

    # -- build ------------------------------------------------------------------------------

    def build(self, spec: mujoco.MjSpec) -> None:
        n, t, w = self.name, self.thickness, self.width
        yp, zp = self.pivot[1], self.pivot[2]
        frame = spec.worldbody.add_body(name=n, pos=list(self.pos), quat=self.quat)
        frame.add_site(name=f"{n}_frame", pos=[0, 0, 0], size=[0.004, 0, 0])
        post_y = w + _KEEPER_GAP + _KEEPER_DEPTH
        add_box_geom(frame, f"{n}_post", (0.06, 0.04, self.height), (-t / 2 + 0.01, post_y + 0.02,
                     self.bottom + self.height / 2), _FRAME_RGBA, 0.5)
        keeper_y = w + _KEEPER_GAP + _KEEPER_DEPTH / 2
        # hook keeper in front of the hook tongue, latch keeper between the two tongue planes
        hook_x, latch_x = _planes(t)
        add_box_geom(frame, f"{n}_hook_keeper", (0.02, _KEEPER_DEPTH, 2 * _KEEPER_TOP_HOOK),
                     (hook_x - _TONGUE / 2 - 0.001 - 0.01, keeper_y, zp), _STEEL_RGBA, 0.3)
        latch_keeper_x = (hook_x + latch_x) / 2
        add_box_geom(frame, f"{n}_latch_keeper", (latch_x - hook_x - _TONGUE - 0.002, _KEEPER_DEPTH,
                     _KEEPER_TOP_LATCH + _KEEPER_BOTTOM_LATCH),
                     (latch_keeper_x, keeper_y, zp + (_KEEPER_TOP_LATCH - _KEEPER_BOTTOM_LATCH) / 2),
                     _STEEL_RGBA, 0.3)

        leaf = frame.add_body(name=f"{n}_leaf")
        hinge = leaf.add_joint(name=f"{n}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
        _limit(hinge, 0.0, math.radians(self.open_limit_deg), self.hinge_stiffness, self.hinge_damping)
        if self.hinge_stiffness > 0.0:
            hinge.springref = -self.hinge_preload / self.hinge_stiffness
        add_box_geom(leaf, f"{n}_panel", (t, w - _HINGE_GAP, self.height),
                     (0, (w + _HINGE_GAP) / 2, self.bottom + self.height / 2), _WOOD_RGBA, 0.5, self.mass)

        handle = leaf.add_body(name=f"{n}_handle", pos=[0.0, yp, zp])
        handle.gravcomp = 1.0
        joint = handle.add_joint(name=f"{n}_handle", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0])
        _limit(joint, -math.radians(self.handle_down_deg), math.radians(self.handle_up_deg),
               self.handle_stiffness, self.handle_damping)
        set_dry_friction(joint, self.handle_friction)
        tongue_len = self.handle_inset + _TONGUE_REACH
        add_box_geom(handle, f"{n}_latch_tongue", (_TONGUE, tongue_len, _TONGUE), (latch_x, tongue_len / 2, 0),
                     _BRASS_RGBA, 0.2, 0.02)
        gx = self.grip[0]
        stem = handle.add_geom(name=f"{n}_stem", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                               size=[0.008, (-t / 2 - gx) / 2, 0], pos=[(gx - t / 2) / 2, 0, 0],
                               quat=[math.sqrt(0.5), 0, math.sqrt(0.5), 0], rgba=list(_STEEL_RGBA))
        stem.mass = 0.05
        add_box_geom(handle, f"{n}_lever", (0.02, self.lever_length + 0.03, 0.016),
                     (gx, -(self.lever_length + 0.03) / 2 + 0.01, 0), _STEEL_RGBA, 0.6, 0.1)
        handle.add_site(name=f"{n}_grip", pos=[gx, -self.lever_length, 0.0], size=[0.005, 0, 0], rgba=[1, 0, 0, 1])

        unlocked = math.radians(self.hook_unlocked_deg)
        psi0 = 0.0 if self.locked else unlocked
        hook = leaf.add_body(name=f"{n}_hook", pos=[0.0, yp, zp], quat=_about_minus_x(psi0))
        hj = hook.add_joint(name=f"{n}_hook", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0])
        hj.ref = psi0
        _limit(hj, 0.0, unlocked + math.radians(_HOOK_OVERTRAVEL_DEG), 0.0, _HOOK_DAMPING)
        hook_len = tongue_len - _HOOK_START
        add_box_geom(hook, f"{n}_hook_tongue", (_TONGUE, hook_len, _TONGUE),
                     (hook_x, _HOOK_START + hook_len / 2, 0), _STEEL_RGBA, 0.2, 0.02)
        add_grasp(spec, f"{n}_grasp", f"{n}_handle", (gx, -self.lever_length, 0.0), "connect")

    def attach(self, sim: SimHandle) -> DoorMechanism:
        """Create the door's runtime for a compiled scene and add it to ``sim``'s mechanisms."""
        mech = DoorMechanism(self, sim.model, sim.data)
        sim.add_mechanism(mech)
        return mech


#: Tongue cross-section (m).
_TONGUE = 0.006
#: How far the tongues reach beyond the leaf's free edge (m).
_TONGUE_REACH = 0.018
#: Gap between the free edge and the keepers (m), and the keepers' depth along y (m).
_KEEPER_GAP = 0.002
_KEEPER_DEPTH = 0.028
#: Half-height of the hook keeper about the pivot height (m).
_KEEPER_TOP_HOOK = 0.012
#: Latch keeper top above and bottom below the pivot height (m): it catches a lifted handle too.
_KEEPER_TOP_LATCH = 0.008
_KEEPER_BOTTOM_LATCH = 0.045
#: The hook tongue starts this far from the pivot (m), clear of the handle's hub.
_HOOK_START = 0.004
_HOOK_OVERTRAVEL_DEG = 4.0
#: Damping of the hook (N·m·s/rad): the detent's spring throws it in about 0.1 s.
_HOOK_DAMPING = 0.01
#: Gap between the hinge axis and the leaf (m).
_HINGE_GAP = 0.005


def _planes(thickness: float) -> tuple[float, float]:
    """Leaf-frame x of the hook tongue's and the latch tongue's mid-planes (m)."""
    return -thickness / 4, thickness / 4 - 0.003


def _about_minus_x(angle: float) -> list[float]:
    return [math.cos(angle / 2), -math.sin(angle / 2), 0.0, 0.0]


def _limit(joint: mujoco.MjsJoint, lo: float, hi: float, stiffness: float, damping: float) -> None:
    joint.range = [lo, hi]
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.stiffness = [stiffness, 0.0, 0.0]
    joint.damping = [damping, 0.0, 0.0]
    joint.armature = 1e-4


class DoorMechanism:
    """The runtime of a :class:`Door`: the hook's detent and the ground truth for grading.

    A :class:`~tactile_skills.sim.mujoco_robot.Mechanism`; the robot never sees it. The detent's
    state is the hook's set point (:attr:`lock_set`): True until a full lift of the handle, False
    from then on. It is not part of MuJoCo's state, so after a reset or a restored snapshot
    :meth:`set_lock` puts it (and the hook) right.
    """

    def __init__(self, door: Door, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        n = door.name
        self.door = door
        self.model = model
        self.data = data
        self.grasp = Grasp(model, f"{n}_grasp")
        self._hinge = int(model.joint(f"{n}_hinge").qposadr[0])
        self._handle = int(model.joint(f"{n}_handle").qposadr[0])
        hook = model.joint(f"{n}_hook")
        self._hook = int(hook.qposadr[0])
        self._hook_dof = int(hook.dofadr[0])
        self._unlocked = math.radians(door.hook_unlocked_deg)
        self._throw = math.radians(door.handle_up_deg - door.throw_margin_deg)
        self.grip_site = model.site(f"{n}_grip").id
        self.lock_set = door.locked

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if self.lock_set and float(data.qpos[self._handle]) >= self._throw:
            self.lock_set = False
        target = 0.0 if self.lock_set else self._unlocked
        data.qfrc_applied[self._hook_dof] = -self.door.hook_stiffness * (float(data.qpos[self._hook]) - target)

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do after the step."""

    def set_lock(self, lock_set: bool) -> None:
        """Set the detent and put the hook where it belongs (after a reset or restore, before a run)."""
        self.lock_set = lock_set
        self.data.qpos[self._hook] = 0.0 if lock_set else self._unlocked
        self.data.qvel[self._hook_dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def door_angle(self) -> float:
        """Opening angle θ (rad)."""
        return float(self.data.qpos[self._hinge])

    def handle_angle(self) -> float:
        """Handle angle φ (rad, positive up)."""
        return float(self.data.qpos[self._handle])

    def hook_angle(self) -> float:
        """Hook angle ψ (rad, 0 locked)."""
        return float(self.data.qpos[self._hook])

    def locked(self) -> bool:
        """True while the hook is in the keeper's reach (physically locked)."""
        return self.hook_angle() < self._unlocked / 2

    def truth(self) -> dict[str, Any]:
        return {"door_angle_deg": math.degrees(self.door_angle()),
                "handle_angle_deg": math.degrees(self.handle_angle()),
                "hook_angle_deg": math.degrees(self.hook_angle()), "locked": self.locked()}
