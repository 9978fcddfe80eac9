"""Simulator ground truth for grading runs and for tests — never for skills.

:class:`ContactForceProbe` sums the contact forces MuJoCo's solver applied between two sets of
bodies; experiments record it on ``/ground_truth/...`` to check the robot's force estimate and
to grade outcomes.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from tactile_skills.geometry.rotations import FloatArray

if TYPE_CHECKING:
    from tactile_skills.sim.mujoco_robot import MujocoRobot


class ContactForceProbe:
    """Total contact force (N, in ``O``) that bodies ``others`` exert on bodies ``subject``.

    The probe is a mechanism of ``robot``: it sums the contact forces right after ``mj_step2``,
    where the contact list and the solver's ``efc_force`` belong to the same step. Read later —
    after the ``mj_step1`` that ends :meth:`MujocoRobot.write` — the contact list is already that
    of the next state while ``efc_force`` is not, and a changing multi-contact (a peg on a
    chamfer) gives forces of kilonewtons. Calling the probe returns the force of the last step.

    Args:
        robot: the simulated robot whose physics the probe samples; the probe registers itself.
        subject: names of the bodies the force acts on (e.g. ``["tool"]``).
        others: names of the bodies pushing on them; empty means anything else.
    """

    def __init__(self, robot: MujocoRobot, subject: Iterable[str], others: Iterable[str] = ()) -> None:
        model = robot.model
        self._subject = {model.body(n).id for n in subject}
        self._others = {model.body(n).id for n in others}
        self._f6 = np.zeros(6)
        self.force = np.zeros(3)
        robot.add_mechanism(self)

    def __call__(self) -> FloatArray:
        return self.force

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to apply: the probe only reads."""

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Sum the contact forces of the step just solved into :attr:`force`."""
        self.force[:] = 0.0
        for i in range(data.ncon):
            con = data.contact[i]
            if con.efc_address < 0:  # excluded or beyond the margin: no force
                continue
            b1 = int(model.geom_bodyid[con.geom1])
            b2 = int(model.geom_bodyid[con.geom2])
            if b1 in self._subject and (not self._others or b2 in self._others):
                sign = -1.0  # MuJoCo's contact force acts on geom2 from geom1 along the normal
            elif b2 in self._subject and (not self._others or b1 in self._others):
                sign = 1.0
            else:
                continue
            mujoco.mj_contactForce(model, data, i, self._f6)
            frame = con.frame.reshape(3, 3)
            self.force += sign * (frame.T @ self._f6[:3])
