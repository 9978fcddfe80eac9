"""Holding a part, and joint models shared by the mechanisms (seed A.3 §4.2–4.4).

The grasp
---------
The robot holds a part through a MuJoCo equality between the part (``body1``) and the Panda
hand (``body2``), built inactive by :func:`add_grasp` and switched by :class:`Grasp`:

* ``connect`` — a ball joint at the grasp point: position held, orientation free (a soft hand,
  used for the door handle and the gear lever: the robot stays compliant in orientation, seed
  A.3 §4.3);
* ``weld`` — a rigid grasp (a two-finger gripper holding a lamp cover or a bulb, §4.4).

:meth:`Grasp.close` first writes the current relative pose of hand and part into the
equality's data, so closing the grasp never pulls the part, then activates it;
:meth:`Grasp.open` deactivates it. Contacts between the hand, its fingers and the part are
excluded (the grasp is the only interaction). The experiment switches grasps — a
human-demonstrated or taught action, never a skill's.

Joint models
------------
:func:`set_dry_friction` gives a joint dry friction that holds without creeping;
:class:`Detent` is a ball-and-spring plunger in grooves on a one-degree-of-freedom joint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

from tactile_skills.geometry.rotations import matrix_from_quat, quat_conjugate, quat_multiply
from tactile_skills.sim.panda import FINGER_BODIES, HAND_BODY

GraspKind = Literal["connect", "weld"]
#: Equality solver parameters of a grasp: a stiff, critically damped hold (time constant s).
GRASP_SOLREF = (0.004, 1.0)


def add_grasp(spec: mujoco.MjSpec, name: str, part: str, anchor_part: Sequence[float], kind: GraspKind,
              ) -> mujoco.MjsEquality:
    """Add an inactive grasp equality between ``part`` and the Panda hand (module docstring).

    Args:
        spec: the scene being built (the robot's bodies must already be in it).
        name: equality name.
        part: the grasped body.
        anchor_part: the grasp point in the part's frame (m); for ``connect`` the ball joint.
        kind: ``connect`` or ``weld``.
    """
    eq_type = mujoco.mjtEq.mjEQ_CONNECT if kind == "connect" else mujoco.mjtEq.mjEQ_WELD
    anchor = [float(v) for v in anchor_part]
    # connect: anchor in body1, anchor in body2 (set at closing); weld: anchor in body2 (zero),
    # relative pose (set at closing), torque scale 1.
    data = anchor + [0.0] * 9 if kind == "connect" else [0.0] * 10 + [1.0, 0.0]
    eq = spec.add_equality(type=eq_type, name=name, name1=part, name2=HAND_BODY,
                           objtype=mujoco.mjtObj.mjOBJ_BODY, data=data)
    eq.active = False
    eq.solref = list(GRASP_SOLREF)
    for robot_body in (HAND_BODY, *FINGER_BODIES):
        spec.add_exclude(bodyname1=robot_body, bodyname2=part)
    return eq


class Grasp:
    """Switch a grasp built by :func:`add_grasp` (see the module docstring).

    Args:
        model: the compiled scene.
        equality: the grasp equality's name.
    """

    def __init__(self, model: mujoco.MjModel, equality: str) -> None:
        eq = model.equality(equality)
        self.name = equality
        self.id = int(eq.id)
        self.kind: GraspKind = "connect" if int(model.eq_type[self.id]) == mujoco.mjtEq.mjEQ_CONNECT else "weld"
        self.part = int(model.eq_obj1id[self.id])
        self.hand = int(model.eq_obj2id[self.id])
        self._model = model

    def held(self, data: mujoco.MjData) -> bool:
        return bool(data.eq_active[self.id])

    def close(self, data: mujoco.MjData) -> None:
        """Hold the part where it is relative to the hand (needs current kinematics)."""
        p1, p2 = data.xpos[self.part], data.xpos[self.hand]
        q1, q2 = data.xquat[self.part], data.xquat[self.hand]
        eq = self._model.eq_data[self.id]
        if self.kind == "connect":
            point = p1 + matrix_from_quat(q1) @ eq[0:3]
            eq[3:6] = matrix_from_quat(q2).T @ (point - p2)
        else:
            eq[0:3] = 0.0
            eq[3:6] = matrix_from_quat(q1).T @ (p2 - p1)
            eq[6:10] = quat_multiply(quat_conjugate(q1), q2)
        data.eq_active[self.id] = 1

    def open(self, data: mujoco.MjData) -> None:
        """Let go of the part."""
        data.eq_active[self.id] = 0


#: Solver parameters of dry joint friction: MuJoCo's soft defaults let a light part creep
#: under a load below its friction (a 0.2 kg handle: 14° in a second at 2/3 of the friction);
#: these hold it to a fraction of a degree.
DRY_FRICTION_SOLREF = (0.004, 1.0)
DRY_FRICTION_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)


def set_dry_friction(joint: mujoco.MjsJoint, friction: float) -> None:
    """Give ``joint`` dry friction ``friction`` (N or N·m) that holds without creeping."""
    joint.frictionloss = friction
    joint.solref_friction = list(DRY_FRICTION_SOLREF)
    joint.solimp_friction = list(DRY_FRICTION_SOLIMP)


class Detent:
    """Spring detents on a one-degree-of-freedom joint (a ball-and-spring plunger in grooves).

    Within ``width`` of a well ``w`` the joint feels ``f = −amplitude · sin(π (q − w) / width)``
    (N for a slide, N·m for a hinge; through ``qfrc_applied``), zero farther away: a restoring
    force that peaks at ``width / 2`` from the well and must be overcome to leave it. A
    :class:`~tactile_skills.sim.mujoco_robot.Mechanism`.

    Args:
        model: the compiled scene.
        joint: name of a hinge or slide joint.
        wells: the detent positions (rad or m).
        width: capture half-width (rad or m), > 0; wells must be at least ``2 width`` apart.
        amplitude: peak detent force (N or N·m), ≥ 0.
    """

    def __init__(self, model: mujoco.MjModel, joint: str, wells: Sequence[float], width: float,
                 amplitude: float) -> None:
        jnt = model.joint(joint)
        self.qpos = int(jnt.qposadr[0])
        self.dof = int(jnt.dofadr[0])
        self.wells = np.sort(np.asarray(wells, dtype=float))
        if width <= 0.0 or amplitude < 0.0:
            raise ValueError(f"detent on {joint!r}: width must be > 0 and amplitude ≥ 0, got {width}, {amplitude}")
        if self.wells.size > 1 and float(np.min(np.diff(self.wells))) < 2.0 * width:
            raise ValueError(f"detent on {joint!r}: wells closer than twice the width {width}")
        self.width = float(width)
        self.amplitude = float(amplitude)
        self.force = 0.0

    def well(self, q: float) -> float | None:
        """The well whose capture range holds ``q``, or None."""
        i = int(np.argmin(np.abs(self.wells - q)))
        return float(self.wells[i]) if abs(q - self.wells[i]) < self.width else None

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        q = float(data.qpos[self.qpos])
        w = self.well(q)
        self.force = 0.0 if w is None else -self.amplitude * math.sin(math.pi * (q - w) / self.width)
        data.qfrc_applied[self.dof] = self.force

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do after the step."""
