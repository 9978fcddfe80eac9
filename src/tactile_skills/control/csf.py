"""Constraint-space following (CSF) control, the lowest level of seed A.3 (§3.2, eq. (1)–(9)).

The robot is stiff along the direction in which it moves and compliant across it, so the
environment's constraints steer the motion. Every tick the controller

1. updates the modified Frenet–Serret frames ``R_p = [t_p n_p b_p]`` (translation, seed A.3
   eq. (1), (3)) and ``R_o = [t_o n_o b_o]`` (rotation, eq. (2), (4)) from the *measured* TCP
   pose with the variable-rate tangent filters of :mod:`tactile_skills.geometry.frenet`;
2. computes the task command of eq. (7)–(8) in those frames::

       f_c = R_p K_p R_pᵀ e_p + R_p D_p R_pᵀ (ṗ_d − ṗ)
       m_c = R_o K_o R_oᵀ e_o + R_o D_o R_oᵀ (ω_d − ω)

   with the desired velocity along the tangent only, ``ṗ_d = v_d t_p`` and ``ω_d t_o`` (the seed
   writes the damping on ``−ṗ``: the same at ``v_d = 0``), and ``K = diag(k_t, k_⊥, k_⊥)`` —
   seed A.3 §4: ``k_t`` = 2000 N/m and 60 N·m/rad along the tangent, ``k_⊥ = 0`` along normal
   and binormal (equal there, so by Lemma 1 the choice of ``n`` and ``b`` does not matter);
3. adds the probing wrench ``[f_s; m_s]`` of eq. (6), given in the FS frames, and the
   reference's feed-forward wrench in ``O``;
4. maps the wrench to joint torques with the nullspace posture task and the Coriolis term of
   :meth:`CartesianImpedance.joint_torque <tactile_skills.control.impedance.CartesianImpedance.joint_torque>`
   (eq. (6): ``u = Jᵀ([f_c; m_c] + [f_s; m_s]) + g + N ρ̇₀``; gravity ``g`` is compensated by the
   backend).

**Reference advance.** Along the tangent the error is not taken from a stored reference pose
(which the environment would make meaningless after the first turn) but from a scalar *lag*
``e_t``, the distance the reference runs ahead of the robot along its own path::

    ė_t = v_d − t_pᵀ ṗ,   |e_t| ≤ e_max,   e_p = e_t t_p  (+ transverse part, see below)

``v_d = ‖ref.twist_d[:3]‖`` is the desired speed along the constraint, so the robot moves at
``v_d`` wherever the constraint leads, and where it cannot move (a stall) the push along the
tangent saturates at ``k_t e_max`` instead of winding up. The rotation has the same lag, with
``ω_d = ‖ref.twist_d[3:]‖``. Before any motion is seen, the tangent is the direction of
``ref.twist_d``. With :attr:`CSFController.guided` set, the tangents stay on that direction
whatever the robot does: the pure push in a search direction that starts a probe (seed A.3
§3.3.3 footnote 3, "we can apply a suitable wrench at the robot's tip so that the robot attempts
to move in the given direction"), before the constraint takes over.

**Tangent samples.** The filters of eq. (3)/(4) see a new sample whenever the pose has moved
``sample_distance`` (translation) or ``sample_angle`` (rotation) since the last one, not every
tick, so the delay ``w`` spans a path length rather than a time. The seed's observation that
"the main problem for tangent estimation is not the sensor noise but the compliance of the
tool and the tolerances of the environment, which allow small motions in other directions"
is what this addresses: a probing force perpendicular to a tangent that follows every
sideways millimetre turns the tangent with the motion it causes, and the robot curls round in
the play of the constraint instead of reaching the wall; spaced samples tilt the tangent by
the play over ``w`` samples only. Standing still (a stall) produces no samples: the tangent is
held.

**Turn guard.** Following a constraint never reverses the motion from one sample to the next:
when the robot bounces off an obstacle, or is pushed back by it, the measured motion points
backwards and eq. (3)/(4) would make the controller drive back the way it came. A new tangent
that turns by more than ``max_turn_deg`` (100°) from the previous one is therefore rejected and
the previous frame is held, so the push keeps its direction until the robot moves forward again
(or the caller sees a stall). Turns along the constraint, even a sharp 90° corner, pass.

**Transverse part.** With ``k_⊥ > 0`` the normal and binormal components of the reference's
pose error (``ref.p_d − p``, ``2 log(q_d q̄)``) are added; with the seed's ``k_⊥ = 0`` the
reference pose plays no role in a following part.

**Held parts.** A part configured with ``follow=False`` is an ordinary impedance about the
reference pose with isotropic stiffness, e.g. the stylus orientation in the maze (the seed keeps
the maze planar and tests no orientations).

**Damping, eq. (9).** The seed writes ``D = 2√(B_θ + K)`` elementwise, with ``B_θ`` the desired
(motor) inertia. The inertia an FS axis ``r`` actually feels is the task-space inertia
``λ_r = rᵀ Λ r``, so each damping is ``d_r = 2√(λ_r + k_r)`` (SI numbers, as the seed writes
it). Unlike the critical-damping form ``2√(λ k)`` it keeps a damping ``2√λ_r`` in the compliant
directions, which is what stops the probing force from accelerating the robot freely when a
side branch opens. Along the tangent it gives ζ = √((λ + k)/(λ k)) ≈ 0.3–0.7 for the Panda's
2–13 kg.

**Eq. (5)** (``ρ_c = B B_θ⁻¹ u + (I − B B_θ⁻¹) ρ``, motor-inertia shaping of flexible joints
from the motor-side torque measurement) does not apply to libfranka's torque interface: the
Franka firmware takes the link-side torque command ``u`` and does the joint torque control
itself, so ``u`` of eq. (6) is what this controller returns.

Per tick: the tangent sampling of the FS frames in Python (a few comparisons, a filter update
only when a sample spacing has been covered), then the law itself as one compiled kernel
(:func:`tactile_skills.control.kernels.csf_kernel`).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from tactile_skills.config import Config
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.geometry.frenet import FrenetConfig, FrenetFrames, ModifiedFrenetFrame, TangentFilterConfig
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.packed import Packed, PackedRecord, PackedScalar
from tactile_skills.robot.state import RobotState

#: Seed A.3 §4: CSF gain along the tangent, translation (N/m) and rotation (N·m/rad).
SEED_TANGENT_STIFFNESS = (2000.0, 60.0)

_X_AXIS = (1.0, 0.0, 0.0)


class CSFPart(Config):
    """The law for one part of the motion, translation or rotation.

    Attributes:
        follow: True: the CSF law along the FS tangent (module docstring); False: hold the
            reference pose with ``stiffness`` on every axis.
        stiffness: ``k_t`` along the tangent when following, the isotropic stiffness when
            holding (N/m or N·m/rad).
        transverse_stiffness: ``k_⊥`` along normal and binormal while following (seed: 0).
        max_lag: saturation ``e_max`` of the tangential lag (m or rad): the push against a stall
            is at most ``k_t e_max``. Not given in the seed.
    """

    follow: bool = True
    stiffness: float = Field(gt=0.0)
    transverse_stiffness: float = Field(0.0, ge=0.0)
    max_lag: float = Field(gt=0.0)


class CSFConfig(Config):
    """Parameters of :class:`CSFController`; defaults are the seed's gains (A.3 §4).

    ``max_lag`` 5 mm (10 N at 2000 N/m) and 0.05 rad (3 N·m at 60 N·m/rad) are ours, and so are
    the sampling of the tangent filters (``sample_distance`` m, ``sample_angle`` rad, with
    thresholds ``ε`` of ¾ of a sample spacing; see *Tangent samples*) and ``max_turn_deg``: a
    tangent estimate that turns by more than this from one sample to the next is rejected and
    the previous frame held (*turn guard*). The seed's delay ``w = 5`` is kept.
    """

    translation: CSFPart = CSFPart(stiffness=SEED_TANGENT_STIFFNESS[0], max_lag=0.005)
    rotation: CSFPart = CSFPart(stiffness=SEED_TANGENT_STIFFNESS[1], max_lag=0.05)
    sample_distance: float = Field(0.002, gt=0.0)
    sample_angle: float = Field(0.02, gt=0.0)
    frenet: FrenetConfig = FrenetConfig(
        position=TangentFilterConfig(epsilon=0.0015, min_motion=0.001),
        orientation=TangentFilterConfig(epsilon=0.015, min_motion=0.01),
    )
    max_turn_deg: float = Field(100.0, gt=0.0, le=180.0)


class CSFBuffer(PackedRecord):
    """One CSF controller's gains, state and per-tick terms, as its kernel reads them.

    Per part (``_p`` translation, ``_o`` rotation): ``follow`` (1.0 or 0.0), ``k``, ``k_n``
    (transverse) and ``e_max``. State: ``t_prev`` (s), the lags and tangential speeds. Per
    tick: the probing wrench ``probe`` (FS frames), the commanded task ``wrench`` (``O``) and
    the reference pose error ``err`` of the part being computed.
    """

    follow_p = PackedScalar(1.0)
    k_p = PackedScalar()
    k_n_p = PackedScalar()
    e_max_p = PackedScalar()
    follow_o = PackedScalar(1.0)
    k_o = PackedScalar()
    k_n_o = PackedScalar()
    e_max_o = PackedScalar()
    t_prev = PackedScalar()
    lag = Packed(2)
    speed = Packed(2)
    probe = Packed(6)
    wrench = Packed(6)
    err = Packed(3)


class CSFController:
    """The CSF law of the module docstring, under the tick contract.

    What it takes from the :class:`~tactile_skills.control.reference.Reference` each tick:

    * ``twist_d`` — desired speed along the constraint (its norms, m/s and rad/s) and, before
      any motion, the direction to push in (``O``);
    * ``wrench_d`` — the probing wrench ``[f_s; m_s]`` (N, N·m) in the FS frames: ``f_s`` in
      ``[t_p n_p b_p]``, ``m_s`` in ``[t_o n_o b_o]`` (seed A.3 eq. (6)); a held part ignores
      its half;
    * ``wrench_ff`` — a wrench in ``O`` added as is (e.g. pressing a stylus on a plate);
    * ``p_d``, ``quat_d`` — the pose of held parts and of the transverse stiffness;
    * ``q_null``, ``nullspace_stiffness`` — the nullspace posture.

    ``stiffness`` and ``damping_ratio`` of the reference are not used: the gains are the CSF's.

    ``signals``: the FS tangents ``t_p``, ``t_o``, the speeds along them, the lags, the probing
    wrench in ``O``, the commanded task wrench in ``O`` and whether each tangent filter is in
    its smoothed mode.

    Args:
        config: gains, lag limits and tangent filters (seed defaults).
        nullspace: add the nullspace posture task.
    """

    name = "csf"
    #: True: the tangents stay on the direction of ``ref.twist_d`` (no estimation, see the module
    #: docstring); set it before a run, it holds until changed.
    guided = False
    signal_names = (
        "t_p_x", "t_p_y", "t_p_z", "speed_t", "lag_p",
        "t_o_x", "t_o_y", "t_o_z", "omega_t", "lag_o",
        "f_s_x", "f_s_y", "f_s_z", "m_s_x", "m_s_y", "m_s_z",
        "f_cmd_x", "f_cmd_y", "f_cmd_z", "m_cmd_x", "m_cmd_y", "m_cmd_z",
        "filtered_p", "filtered_o",
    )

    def __init__(self, config: CSFConfig | None = None, nullspace: bool = True) -> None:
        from tactile_skills.control.kernels import csf_kernel  # numba: only once a law is built

        self.config = cfg = config or CSFConfig()
        self._torque = csf_kernel()
        self.impedance = CartesianImpedance(nullspace)
        self.frames = FrenetFrames(self.config.frenet)
        tr, rot = cfg.translation, cfg.rotation
        self.buffer = b = CSFBuffer(follow_p=float(tr.follow), k_p=tr.stiffness, k_n_p=tr.transverse_stiffness,
                                    e_max_p=tr.max_lag, follow_o=float(rot.follow), k_o=rot.stiffness,
                                    k_n_o=rot.transverse_stiffness, e_max_o=rot.max_lag)
        self._buf = b.packed
        #: tangential lags ``e_t`` (m) and (rad) of the last tick
        self.lag = b.lag
        #: speeds along the tangents ``t_pᵀ ṗ`` (m/s) and ``t_oᵀ ω`` (rad/s) of the last tick
        self.speed = b.speed
        self._started = False
        self._cos_turn = math.cos(math.radians(self.config.max_turn_deg))
        self._sampled_p = np.zeros(3)
        self._sampled_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._wrench = b.wrench
        self._probe = b.probe
        self._signals = np.zeros(len(self.signal_names))
        self._imp_buf, self._tau = self.impedance.terms.packed, self.impedance.terms.tau

    @property
    def signals(self) -> FloatArray:
        """The logged internals of the last tick (computed when read: the loop reads them only
        while recording)."""
        s = self._signals
        f = self.frames
        s[0:3] = f.R_p[:, 0]
        s[3:5] = (self.speed[0], self.lag[0])
        s[5:8] = f.R_o[:, 0]
        s[8:10] = (self.speed[1], self.lag[1])
        probe = self._probe
        s[10:13] = f.R_p @ probe[:3] if self.config.translation.follow else 0.0
        s[13:16] = f.R_o @ probe[3:] if self.config.rotation.follow else 0.0
        s[16:22] = self._wrench
        s[22:24] = (f.position.rule.filtered, f.orientation.rule.filtered)
        return s

    def reset(self, state: RobotState) -> None:
        """Start a new path at ``state``; the first :meth:`torque` seeds the tangents."""
        self.impedance.reset(state)
        self.lag[:] = 0.0
        self.speed[:] = 0.0
        self._started = False
        self.buffer.t_prev = state.t

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        twist = ref.twist_d
        if self._started:
            if not self.guided:
                self._sample(state.p, state.quat)
        else:
            self.frames.reset(state.p, state.quat, _direction(twist[:3]), _direction(twist[3:]))
            self._sampled_p[:] = state.p
            self._sampled_q[:] = state.quat
            self._started = True
        f = self.frames
        self._torque(state.packed, state.J, state.M_inv_JT, state.Lambda, state.coriolis, ref.packed, f.R_p, f.R_o,
                     self._imp_buf, self._buf, self.impedance.nullspace)
        return self._tau

    def _sample(self, p: FloatArray, q: FloatArray) -> None:
        """Feed the tangent filters a sample of each part that moved a sample spacing (turn-guarded)."""
        f = self.frames
        x0, x1, x2 = p.tolist()
        s0, s1, s2 = self._sampled_p.tolist()
        d0, d1, d2 = x0 - s0, x1 - s1, x2 - s2
        if d0 * d0 + d1 * d1 + d2 * d2 >= self.config.sample_distance ** 2:
            self._sampled_p[:] = p
            _guarded(f.frame_p, f.position.update(p), self._cos_turn)
        w0, w1, w2, w3 = q.tolist()
        r0, r1, r2, r3 = self._sampled_q.tolist()
        if 2.0 * math.acos(min(abs(w0 * r0 + w1 * r1 + w2 * r2 + w3 * r3), 1.0)) >= self.config.sample_angle:
            self._sampled_q[:] = q
            _guarded(f.frame_o, f.orientation.update(q), self._cos_turn)


def _guarded(frame: ModifiedFrenetFrame, tangent: FloatArray, cos_turn: float) -> None:
    """Carry ``frame`` onto ``tangent`` unless it turns from the frame's tangent by more than the guard."""
    x, y, z = tangent.tolist()
    R = frame.R
    if x * R[0, 0] + y * R[1, 0] + z * R[2, 0] >= cos_turn:
        frame.update(tangent)


def _norm(v: list[float]) -> float:
    x, y, z = v
    return math.sqrt(x * x + y * y + z * z)


def _direction(v: FloatArray) -> tuple[float, float, float]:
    """``v`` normalised, or the x axis for a zero vector (no direction given)."""
    x, y, z = v.tolist()
    n = _norm([x, y, z])
    if n < 1e-12:
        return _X_AXIS
    return (x / n, y / n, z / n)
