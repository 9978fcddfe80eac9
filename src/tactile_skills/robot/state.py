"""What a robot reports each tick, and the one interface every backend implements.

:class:`RobotState` holds exactly what a real Franka reports through libfranka (joint state,
estimated external torques and wrench, the TCP pose) plus the model terms a torque controller
needs (Jacobian, joint-space and task-space inertia, Coriolis), all in the conventions of
:mod:`tactile_skills.geometry.frames`. No field carries simulator ground truth.

Backends refill the arrays of one state object in place every tick so the 1 kHz loop
allocates nothing; call :meth:`RobotState.copy` to keep a state beyond the tick.
"""

from __future__ import annotations

import copy
import math
from typing import Protocol

import numpy as np

from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord, PackedScalar

N_JOINTS = 7

#: Franka Emika Panda joint torque limits (N·m), libfranka ``kMaxTorque``.
TORQUE_LIMITS: FloatArray = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
#: Franka joint position limits (rad), lower and upper.
JOINT_LOWER: FloatArray = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
JOINT_UPPER: FloatArray = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
#: Franka joint velocity limits (rad/s).
JOINT_VELOCITY_LIMITS: FloatArray = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])

#: The model terms of a :class:`RobotState` a backend keeps in one buffer of its own, in this order
#: (name, shape): what its state-mapping kernel (:mod:`tactile_skills.robot.state_kernels`) fills.
MODEL_TERMS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("R", (3, 3)),
    ("J", (6, N_JOINTS)),
    ("M", (N_JOINTS, N_JOINTS)),
    ("M_inv_JT", (N_JOINTS, 6)),
    ("Lambda", (6, 6)),
    ("coriolis", (N_JOINTS,)),
)


def model_term_offsets() -> dict[str, int]:
    """Start of each :data:`MODEL_TERMS` entry in the buffer (C order within a term); ``"end"`` its size."""
    offsets, start = {}, 0
    for name, shape in MODEL_TERMS:
        offsets[name] = start
        start += math.prod(shape)
    offsets["end"] = start
    return offsets


class RobotState(PackedRecord):
    """One tick of robot feedback. Units SI; 6-vectors are ``[linear; angular]``.

    Vector fields are views into one buffer (:mod:`tactile_skills.packed`); matrices are plain
    arrays, which a backend binds as views of its own model-term buffer
    (:meth:`bind_model_terms`, so its state-mapping kernel refills them in place). Assigning to a
    vector field copies into the state.

    Attributes:
        t: time since the start of the run (s).
        q: joint positions (rad), ``(7,)``.
        dq: joint velocities (rad/s), ``(7,)``.
        tau_ext: estimated external joint torque (N·m), ``(7,)``: the torque the environment
            exerts on the joints (Franka ``tau_ext_hat_filtered``).
        p: TCP position in ``O`` (m), ``(3,)``.
        quat: TCP orientation in ``O``, (w, x, y, z), ``(4,)``.
        twist: TCP twist ``[v; ω]`` in ``O`` (m/s, rad/s), ``(6,)``.
        wrench_ext_O: external wrench on the tool at the TCP, expressed in ``O``
            (Franka ``O_F_ext_hat_K``, estimated from ``tau_ext`` through the Jacobian), ``(6,)``.
        wrench_ext_tcp: the same wrench expressed in the TCP frame (Franka ``K_F_ext_hat_K``).
        gripper_width: opening between the fingers (m).
        wrench_ft_tcp: the flange F/T sensor's wrench (payload gravity compensated), moved to
            the TCP and expressed in the TCP frame, ``(6,)``; NaN when no sensor is mounted.
        tau_cmd: the torque commanded on the previous tick, after the safety layer (N·m).
        R: TCP rotation matrix in ``O``, ``(3, 3)``.
        J: TCP Jacobian in ``O`` mapping ``dq`` to ``twist``, ``(6, 7)``.
        M: joint-space inertia (kg·m²) including rotor inertia, ``(7, 7)``.
        M_inv_JT: ``M⁻¹ Jᵀ``, ``(7, 6)``.
        Lambda: task-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹``, ``(6, 6)``.
        coriolis: Coriolis and centrifugal joint torque ``C(q, dq) dq`` (N·m), ``(7,)``.
    """

    t = PackedScalar()
    q = Packed(N_JOINTS)
    dq = Packed(N_JOINTS)
    tau_ext = Packed(N_JOINTS)
    p = Packed(3)
    quat = Packed(4, lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    twist = Packed(6)
    wrench_ext_O = Packed(6)
    wrench_ext_tcp = Packed(6)
    gripper_width = PackedScalar()
    wrench_ft_tcp = Packed(6, lambda: np.full(6, np.nan))

    #: Number of leading buffer entries that must always be finite (all but ``wrench_ft_tcp``).
    N_CORE = 1 + 3 * N_JOINTS + 3 + 4 + 3 * 6 + 1

    def __init__(self) -> None:
        super().__init__()
        self.tau_cmd = np.zeros(N_JOINTS)
        self.R = np.eye(3)
        self.J = np.zeros((6, N_JOINTS))
        self.M = np.eye(N_JOINTS)
        self.M_inv_JT = np.zeros((N_JOINTS, 6))
        self.Lambda = np.eye(6)
        self.coriolis = np.zeros(N_JOINTS)

    def bind_model_terms(self, buf: FloatArray) -> None:
        """Make ``R``, ``J``, ``M``, ``M_inv_JT``, ``Lambda`` and ``coriolis`` C-ordered views of
        ``buf`` (float64, at least ``model_term_offsets()["end"]`` long, laid out as
        :data:`MODEL_TERMS`), so one kernel argument refills them all. :meth:`copy` gives
        independent arrays again."""
        offsets = model_term_offsets()
        for name, shape in MODEL_TERMS:
            start = offsets[name]
            object.__setattr__(self, name, buf[start:start + math.prod(shape)].reshape(shape))

    def copy(self) -> RobotState:
        """A deep copy that later ticks will not overwrite."""
        return copy.deepcopy(self)

    def is_finite(self) -> bool:
        """True when every always-present field (all but the optional F/T wrench) is finite."""
        return math.isfinite(float(self.packed[: self.N_CORE].sum()))

    @property
    def has_ft_sensor(self) -> bool:
        return bool(np.all(np.isfinite(self.wrench_ft_tcp)))


class Robot(Protocol):
    """The one robot interface. The MuJoCo and the Franka backends implement it.

    The tick contract: ``read()`` returns the state for the current instant, then exactly one
    ``write(tau)`` sends the commanded joint torque for this tick. ``tau`` excludes gravity: as
    on a real Franka, the backend compensates gravity itself.
    """

    @property
    def dt(self) -> float:
        """Control period (s); 0.001 at 1 kHz."""
        ...

    def read(self) -> RobotState:
        """Block until the next state is available and return it (refilled in place)."""
        ...

    def write(self, tau: FloatArray) -> None:
        """Command joint torques ``(7,)`` (N·m, without gravity) for this tick."""
        ...

    def close(self) -> None:
        """End torque control; the robot holds still (brakes on hardware)."""
        ...
