"""The safety layer between every controller and the robot, mirroring Franka's reflexes.

Each tick :meth:`SafetyLayer.check` either returns a torque that is safe to send — saturated to
the joint torque limits and rate-limited to ``torque_rate_limit`` N·m per tick (libfranka's
``limitRate`` with ``kMaxTorqueRate`` = 1000 N·m/s) — or names why the run must stop:

========================  ==================================================================
``state_nonfinite``       the robot state holds NaN or inf
``torque_nonfinite``      the controller produced NaN or inf
``tcp_speed_limit``       TCP translational speed above ``tcp_speed_limit`` (Franka's
                          Cartesian velocity reflex; seed A.2 reports ~150 mm/s for its
                          force-control run)
``tcp_rotation_speed``    TCP angular speed above ``tcp_angular_speed_limit``
``joint_position_limit``  a joint within ``joint_margin`` of its limit
``joint_velocity_limit``  a joint faster than its velocity limit
``workspace_limit``       the TCP left the configured workspace box
``cartesian_reflex``      the estimated external force exceeds ``external_force_limit``
                          (Franka's collision/Cartesian reflex thresholds)
========================  ==================================================================

Saturation and rate limiting are not stops; they are counted so a run can report them.

The checks run as one compiled kernel (:func:`safety_kernel`, numba, see :mod:`tactile_skills.jit`)
built when the first layer is constructed; only a stop goes back to Python, to word its detail.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from enum import StrEnum

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from tactile_skills.config import Config
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.jit import kernel
from tactile_skills.packed import Packed, PackedRecord, PackedScalar
from tactile_skills.robot.state import (
    JOINT_LOWER,
    JOINT_UPPER,
    JOINT_VELOCITY_LIMITS,
    N_JOINTS,
    TORQUE_LIMITS,
    RobotState,
)

Vec7 = tuple[float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]


class StopReason(StrEnum):
    """Why the safety layer stopped a run."""

    STATE_NONFINITE = "state_nonfinite"
    TORQUE_NONFINITE = "torque_nonfinite"
    TCP_SPEED = "tcp_speed_limit"
    TCP_ROTATION_SPEED = "tcp_rotation_speed"
    JOINT_POSITION = "joint_position_limit"
    JOINT_VELOCITY = "joint_velocity_limit"
    WORKSPACE = "workspace_limit"
    CARTESIAN_REFLEX = "cartesian_reflex"


class Workspace(Config):
    """An axis-aligned box in ``O`` the TCP must stay inside (m)."""

    lower: Vec3
    upper: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> Workspace:
        if any(lo >= hi for lo, hi in zip(self.lower, self.upper, strict=True)):
            raise ValueError("workspace.lower must be below workspace.upper on every axis")
        return self


class SafetyLimits(Config):
    """Limits enforced every tick. Defaults are the Franka Panda's.

    Attributes:
        torque_limits: |τ| per joint (N·m).
        torque_rate_limit: |Δτ| per tick (N·m); 1 N·m per 1 ms tick as in libfranka.
        tcp_speed_limit: TCP translational speed (m/s) that stops the run.
        tcp_angular_speed_limit: TCP angular speed (rad/s) that stops the run.
        joint_margin: distance to a joint limit (rad) that stops the run.
        joint_velocity_limits: |dq| per joint (rad/s).
        workspace: optional box the TCP must stay in.
        external_force_limit: |F_ext| (N, translational, from the robot's estimate) that
            triggers the Cartesian reflex; ``None`` disables it.
    """

    torque_limits: Vec7 = tuple(float(v) for v in TORQUE_LIMITS)  # type: ignore[assignment]
    torque_rate_limit: PositiveFloat = 1.0
    tcp_speed_limit: PositiveFloat = Field(0.5, le=3.0)
    tcp_angular_speed_limit: PositiveFloat = Field(2.5, le=10.0)
    joint_margin: NonNegativeFloat = Field(0.01, le=0.5)
    joint_velocity_limits: Vec7 = tuple(float(v) for v in JOINT_VELOCITY_LIMITS)  # type: ignore[assignment]
    workspace: Workspace | None = None
    external_force_limit: PositiveFloat | None = None

    @model_validator(mode="after")
    def _positive(self) -> SafetyLimits:
        for field in ("torque_limits", "joint_velocity_limits"):
            if any(v <= 0 for v in getattr(self, field)):
                raise ValueError(f"{field} must be positive for every joint")
        return self


class SafetyBounds(PackedRecord):
    """The limits of :class:`SafetyLimits` as the kernel reads them, in one buffer.

    A missing limit is an infinite bound (no finite value passes it; non-finite states stop
    before any bound is compared).
    """

    tau_max = Packed(N_JOINTS)
    rate = PackedScalar()
    v2_max = PackedScalar()
    w2_max = PackedScalar()
    f2_max = PackedScalar(math.inf)
    q_lo = Packed(N_JOINTS)
    q_hi = Packed(N_JOINTS)
    dq_max = Packed(N_JOINTS)
    ws_lo = Packed(3, -math.inf)
    ws_hi = Packed(3, math.inf)


#: The stop reasons in the order the kernel checks them; its code ``-(16 (i + 1) + joint)`` names ``_STOPS[i]``.
_STOPS = (StopReason.STATE_NONFINITE, StopReason.TORQUE_NONFINITE, StopReason.TCP_SPEED,
          StopReason.TCP_ROTATION_SPEED, StopReason.JOINT_POSITION, StopReason.JOINT_VELOCITY,
          StopReason.CARTESIAN_REFLEX, StopReason.WORKSPACE)
#: The kernel's code for a torque that is not a 7-vector.
_BAD_SHAPE = -1


@functools.cache
def safety_kernel() -> Callable[[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray], int]:
    """Compile (or load) the checks of :meth:`SafetyLayer.check` for the current state layout.

    ``code = check(x, tau, prev, bounds, out)`` with ``x`` the state's packed buffer, ``bounds``
    :class:`SafetyBounds`' buffer, ``prev`` the torque sent last tick. A pass writes the safe
    torque into ``out`` and ``prev`` and returns ``rate_limited + 2 · saturations`` (0 … 5; the
    upper and the lower torque limit count once each); a stop writes ``prev`` into ``out`` and
    returns ``-(16 (i + 1) + j)`` for ``_STOPS[i]`` at joint ``j`` (0 when no joint is named).
    """
    fields = {f.name: f.slice.start for f in RobotState._fields}
    Q, DQ, P, TWIST, F_EXT = fields["q"], fields["dq"], fields["p"], fields["twist"], fields["wrench_ext_O"]
    N_CORE, N = RobotState.N_CORE, N_JOINTS
    b = {f.name: f.slice.start for f in SafetyBounds._fields}
    TAU_MAX, RATE, V2, W2, F2 = b["tau_max"], b["rate"], b["v2_max"], b["w2_max"], b["f2_max"]
    Q_LO, Q_HI, DQ_MAX, WS_LO, WS_HI = b["q_lo"], b["q_hi"], b["dq_max"], b["ws_lo"], b["ws_hi"]

    @kernel("int64(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])")
    def check(x: FloatArray, tau: FloatArray, prev: FloatArray, lim: FloatArray, out: FloatArray) -> int:
        if tau.shape[0] != N:
            return _BAD_SHAPE
        # The stops, in the order of _STOPS; `joint` names the worst joint of a joint stop.
        stop, joint = 0, 0
        for i in range(N_CORE):
            if not math.isfinite(x[i]):
                stop = 1
        if stop == 0:
            for j in range(N):
                if not math.isfinite(tau[j]):
                    stop = 2
        if stop == 0:
            v, w = x[TWIST:TWIST + 3], x[TWIST + 3:TWIST + 6]
            if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > lim[V2]:
                stop = 3
            elif w[0] * w[0] + w[1] * w[1] + w[2] * w[2] > lim[W2]:
                stop = 4
        if stop == 0:  # q outside [q_lo, q_hi]: name the joint furthest out
            worst = -math.inf
            for j in range(N):
                q, lo, hi = x[Q + j], lim[Q_LO + j], lim[Q_HI + j]
                if q < lo or q > hi:
                    stop = 5
                if max(lo - q, q - hi) > worst:
                    worst, joint = max(lo - q, q - hi), j
        if stop == 0:  # |dq| above its limit: name the joint furthest above
            worst, joint = -math.inf, 0
            for j in range(N):
                if abs(x[DQ + j]) - lim[DQ_MAX + j] > worst:
                    worst, joint = abs(x[DQ + j]) - lim[DQ_MAX + j], j
            if worst > 0.0:
                stop = 6
        if stop == 0:
            joint = 0
            f = x[F_EXT:F_EXT + 3]
            if f[0] * f[0] + f[1] * f[1] + f[2] * f[2] > lim[F2]:
                stop = 7
        if stop == 0:
            for i in range(3):
                if x[P + i] < lim[WS_LO + i] or x[P + i] > lim[WS_HI + i]:
                    stop = 8
        if stop != 0:
            for j in range(N):
                out[j] = prev[j]
            return -(16 * stop + joint)
        # Rate limit |τ − τ_prev| ≤ rate, then saturate |τ| ≤ τ_max; a torque inside both passes as it is.
        rate = lim[RATE]
        rate_limited, inside = False, True
        for j in range(N):
            if abs(tau[j] - prev[j]) > rate:
                rate_limited = True
            if abs(tau[j]) > lim[TAU_MAX + j]:
                inside = False
        if inside and not rate_limited:
            for j in range(N):
                out[j] = prev[j] = tau[j]
            return 0
        above = below = 0
        for j in range(N):
            delta = tau[j] - prev[j]
            if rate_limited:
                delta = min(max(delta, -rate), rate)
            t, t_max = prev[j] + delta, lim[TAU_MAX + j]
            if t > t_max:
                t, above = t_max, 1
            elif t < -t_max:
                t, below = -t_max, 1
            out[j] = prev[j] = t
        return int(rate_limited) + 2 * (above + below)

    # A warm-up call on representative buffers: nothing is left to do on the first tick.
    check(RobotState().packed, np.zeros(N), np.zeros(N), SafetyBounds().packed, np.zeros(N))
    return check


class SafetyLayer:
    """Applies :class:`SafetyLimits` each tick; see the module docstring for the stops."""

    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        lim = self.limits
        self._check = safety_kernel()
        self._tau_max = np.asarray(lim.torque_limits, dtype=float)
        self._q_lo = JOINT_LOWER + lim.joint_margin
        self._q_hi = JOINT_UPPER - lim.joint_margin
        self._dq_max = np.asarray(lim.joint_velocity_limits, dtype=float)
        ws = lim.workspace
        b = self.bounds = SafetyBounds(tau_max=self._tau_max, rate=float(lim.torque_rate_limit),
                                       v2_max=lim.tcp_speed_limit**2, w2_max=lim.tcp_angular_speed_limit**2,
                                       q_lo=self._q_lo, q_hi=self._q_hi, dq_max=self._dq_max)
        if lim.external_force_limit is not None:
            b.f2_max = lim.external_force_limit**2
        if ws is not None:
            b.ws_lo, b.ws_hi = ws.lower, ws.upper
        self._bounds = b.packed
        self._prev = np.zeros(N_JOINTS)
        self._out = np.zeros(N_JOINTS)
        self.saturated_ticks = 0
        self.rate_limited_ticks = 0
        self.detail = ""

    def reset(self, tau_prev: FloatArray | None = None) -> None:
        """Start a run; ``tau_prev`` is the torque last sent (zero for a fresh start)."""
        self._prev[:] = 0.0 if tau_prev is None else tau_prev
        self.saturated_ticks = 0
        self.rate_limited_ticks = 0
        self.detail = ""

    def check(self, state: RobotState, tau: FloatArray) -> tuple[FloatArray, StopReason | None]:
        """Return ``(safe_tau, None)`` or ``(last safe torque, reason)`` for a stop.

        ``safe_tau`` is an internal buffer, valid until the next call.
        """
        try:
            code = self._check(state.packed, tau, self._prev, self._bounds, self._out)
        except TypeError:  # not a contiguous float64 array: convert once, the kernel takes only those
            code = self._check(state.packed, np.ascontiguousarray(tau, dtype=np.float64), self._prev,
                               self._bounds, self._out)
        if code == 0:
            return self._out, None
        if code > 0:
            self.rate_limited_ticks += code & 1
            self.saturated_ticks += code >> 1
            return self._out, None
        if code == _BAD_SHAPE:
            raise ValueError(f"the torque must have {N_JOINTS} entries, got shape {np.shape(tau)}")
        reason = _STOPS[-code // 16 - 1]
        self.detail = self._detail(reason, -code % 16, state, np.asarray(tau))
        return self._out, reason

    def _detail(self, reason: StopReason, j: int, state: RobotState, tau: FloatArray) -> str:
        """The one line that says why ``reason`` stopped the run (joint ``j`` where one is named)."""
        lim = self.limits
        v = state.twist
        if reason is StopReason.STATE_NONFINITE:
            return "robot state holds NaN or inf"
        if reason is StopReason.TORQUE_NONFINITE:
            return f"controller torque {np.array2string(tau, precision=3)}"
        if reason is StopReason.TCP_SPEED:
            return f"TCP speed {math.sqrt(float(np.dot(v[:3], v[:3]))):.3f} m/s > {lim.tcp_speed_limit} m/s"
        if reason is StopReason.TCP_ROTATION_SPEED:
            speed = math.sqrt(float(np.dot(v[3:], v[3:])))
            return f"TCP angular speed {speed:.3f} rad/s > {lim.tcp_angular_speed_limit} rad/s"
        if reason is StopReason.JOINT_POSITION:
            return f"joint {j + 1} at {state.q[j]:.4f} rad, within {lim.joint_margin} rad of its limit"
        if reason is StopReason.JOINT_VELOCITY:
            return f"joint {j + 1} at {state.dq[j]:.3f} rad/s > {self._dq_max[j]} rad/s"
        if reason is StopReason.CARTESIAN_REFLEX:
            f = state.wrench_ext_O
            return f"external force {math.sqrt(float(np.dot(f[:3], f[:3]))):.1f} N > {lim.external_force_limit} N"
        return f"TCP at {np.array2string(state.p, precision=3)} outside the workspace box"
