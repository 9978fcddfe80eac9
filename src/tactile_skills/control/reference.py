"""The reference a skill hands the controller each tick.

A :class:`Reference` is mutable and meant to be reused: a skill creates one (usually with
:meth:`Reference.hold`) and changes its fields every tick, so the loop allocates nothing.
Every vector is in the base frame ``O`` unless its name says otherwise.

Defaults are the seed's (A.2 Table I): ``K = diag(1000, 1000, 1000, 150, 150, 150)`` (N/m,
N·m/rad) and damping ratios ``ξ = (0.7, 0.7, 0.7, 1, 1, 1)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord, PackedScalar
from tactile_skills.robot.state import RobotState

#: Seed A.2 Table I, ``K_x,imp``: translational (N/m) and rotational (N·m/rad) stiffness.
SEED_STIFFNESS: FloatArray = np.array([1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0])
#: Seed A.2 Table I, ``ξ``.
SEED_DAMPING_RATIO: FloatArray = np.array([0.7, 0.7, 0.7, 1.0, 1.0, 1.0])


class Reference(PackedRecord):
    """Desired motion, wrench and impedance for one tick.

    Vector fields are views into one buffer (:mod:`tactile_skills.packed`): change them in place
    or assign (assignment copies).

    Attributes:
        p_d: desired TCP position in ``O`` (m), ``(3,)``.
        quat_d: desired TCP orientation in ``O`` (w, x, y, z), ``(4,)``.
        twist_d: desired TCP twist ``[v; ω]`` in ``O`` (m/s, rad/s), ``(6,)``.
        accel_d: desired TCP acceleration in ``O`` (m/s², rad/s²), ``(6,)``.
        wrench_ff: feed-forward wrench the robot exerts on the environment, in ``O`` (N, N·m).
        wrench_d: desired contact wrench the robot exerts, in the task frame (N, N·m), for force
            control; seed A.2 writes it ``f_d^ee``.
        quat_task: orientation of the task frame in ``O``; default: identity.
        p_contact: expected contact point in ``O`` (m), for pre-contact and contact shaping
            (seed A.2 ``x_c``).
        stiffness: diagonal Cartesian stiffness ``K`` (N/m ×3, N·m/rad ×3), in ``O``, ``>= 0``.
        damping_ratio: diagonal damping ratio ``ξ``, ``>= 0``.
        q_null: nullspace posture (rad), ``(7,)``.
        nullspace_stiffness: joint stiffness of the nullspace posture task (N·m/rad).
        phase: the skill phase label, logged each tick (not packed).
    """

    p_d = Packed(3)
    quat_d = Packed(4, lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    twist_d = Packed(6)
    accel_d = Packed(6)
    wrench_ff = Packed(6)
    wrench_d = Packed(6)
    quat_task = Packed(4, lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    p_contact = Packed(3)
    stiffness = Packed(6, lambda: SEED_STIFFNESS.copy())
    damping_ratio = Packed(6, lambda: SEED_DAMPING_RATIO.copy())
    q_null = Packed(7)
    nullspace_stiffness = PackedScalar(10.0)

    def __init__(self, phase: str = "", **values: Any) -> None:
        super().__init__(**values)
        self.phase = phase

    @staticmethod
    def hold(state: RobotState, stiffness: FloatArray | None = None, phase: str = "hold") -> Reference:
        """A reference that holds the current pose and posture with the seed's impedance."""
        ref = Reference(phase=phase, p_d=state.p, quat_d=state.quat, q_null=state.q)
        if stiffness is not None:
            ref.stiffness = stiffness
        return ref

    def copy(self) -> Reference:
        out = Reference(phase=self.phase)
        out.packed[:] = self.packed
        return out

    def problem(self) -> str | None:
        """Name the first invalid field (non-finite value, negative gain), or ``None``.

        One sum and one minimum per tick when the reference is valid.
        """
        if not math.isfinite(float(np.add.reduce(self._buf))):
            for name, _ in self.layout():
                value = getattr(self, name)
                if not np.all(np.isfinite(value)):
                    return f"reference.{name} is not finite: {value}"
        if np.minimum.reduce(self._buf[_GAINS]) < 0.0 or self.nullspace_stiffness < 0.0:
            for name in ("stiffness", "damping_ratio", "nullspace_stiffness"):
                value = getattr(self, name)
                if np.min(value) < 0.0:
                    where = "" if isinstance(value, float) else " on every axis"
                    return f"reference.{name} must be >= 0{where}, got {value}"
        return None


#: The buffer entries of ``stiffness`` and ``damping_ratio`` (adjacent), checked in one minimum.
_GAINS = Reference.span("stiffness", "damping_ratio")
