"""The object frame of a device as vision estimates it, and the robot's sensing re-expressed in
it (seed A.7 eq. (1)–(5)); shared by the device skills (levering, lid, rocking)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import FloatArray, quat_conjugate, quat_from_rotvec, quat_multiply
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.tare import WrenchTare
from tactile_skills.store.memory import ContactPose

#: TCP orientations in the object frame with the blade straight down its gap: π about object x
#: (TCP x = object x), and the same turned by π about the blade (TCP x = −object x).
DOWN_OBJ: tuple[FloatArray, FloatArray] = (np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 0.0]))


class ObjectFrame:
    """An estimated object frame and the robot's sensing re-expressed in it (seed A.7 eq. (1)–(5)).

    Args:
        pose: the (vision) estimate of the object frame in ``O``.
        wrench_source: ``estimate`` — the robot's Jacobian estimate ``K_F_ext_hat_K`` — or
            ``ft_sensor``, the flange F/T sensor (both at the TCP, in the TCP frame).

    Attributes:
        p, q, R: the frame's origin (m), orientation (w, x, y, z) and rotation matrix in ``O``.
        tare: the baseline of the TCP wrench (:class:`~tactile_skills.skills.tare.WrenchTare`);
            every reading below is relative to it. It is zero (raw readings) until a skill
            captures it with :func:`~tactile_skills.skills.tare.tare` in free motion before a
            contact phase — a real arm's estimate is off by a few newtons there.
    """

    def __init__(self, pose: Pose, wrench_source: Literal["estimate", "ft_sensor"] = "estimate") -> None:
        self.pose = pose
        self.p = np.array(pose.p, dtype=float)  # a copy: shift() moves it
        self.q = np.asarray(pose.q, dtype=float)
        self.R = pose.R
        self.ft = wrench_source == "ft_sensor"
        self.tare = WrenchTare("wrench_ft_tcp" if self.ft else "wrench_ext_tcp")
        self._f = np.zeros(3)
        self._f_obj = np.zeros(3)
        self._d = np.zeros(3)

    def wrench_tcp(self, state: RobotState) -> FloatArray:
        """The environment's wrench on the tool at the TCP relative to :attr:`tare`, TCP frame
        (N, N·m), ``(6,)``; a reused buffer."""
        return self.tare.wrench(state)

    def force(self, state: RobotState) -> FloatArray:
        """The environment's force on the tool in the object frame (N), ``(3,)``; a reused buffer.
        Eq. (1)–(2): ``f_obj = R_objᵀ R_tcp f_tcp``."""
        np.dot(state.R, self.wrench_tcp(state)[:3], out=self._f)
        return np.dot(self.R.T, self._f, out=self._f_obj)

    def shift(self, offset: ArrayLike) -> None:
        """Move the frame's origin by ``offset`` (m, ``(3,)`` in ``O``): a correction from a touch."""
        self.p += np.asarray(offset, dtype=float)
        self.pose = Pose(self.p.copy(), self.q)

    def local(self, p: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """A point of ``O`` in the object frame (m), ``(3,)``; ``out`` may alias ``p``."""
        out = np.empty(3) if out is None else out
        np.subtract(p, self.p, out=self._d)
        return np.dot(self.R.T, self._d, out=out)

    def point(self, p_obj: ArrayLike) -> FloatArray:
        """A point of the object frame in ``O`` (m), eq. (5)."""
        return self.pose.apply(np.asarray(p_obj, dtype=float))

    def orientation(self, q_obj: ArrayLike) -> FloatArray:
        """An orientation given in the object frame, in ``O``."""
        return quat_multiply(self.q, np.asarray(q_obj, dtype=float))

    def pose_of(self, p: FloatArray, quat: FloatArray) -> ContactPose:
        """A TCP pose in ``O`` as a :class:`ContactPose` in the object frame."""
        return ContactPose.of(self.local(p), quat_multiply(quat_conjugate(self.q), quat))

    def grip(self, quat_now: FloatArray, turn: float = 0.0) -> FloatArray:
        """The tool straight down the object's −z with TCP x = ±object x — of the two, the one
        nearer ``quat_now`` — its tip then turned by ``turn`` (rad) toward −x of the object."""
        options = [self.orientation(quat_multiply(q, quat_from_rotvec([0.0, sign * turn, 0.0])))
                   for q, sign in zip(DOWN_OBJ, (-1.0, 1.0), strict=True)]
        return max(options, key=lambda q: abs(float(q @ quat_now)))

    def from_pose(self, pose: ContactPose) -> tuple[FloatArray, FloatArray]:
        """A :class:`ContactPose` of the object frame as position and orientation in ``O``."""
        return self.point(pose.position), self.orientation(pose.quat)


