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
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from tactile_skills.config import Config
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.state import (
    JOINT_LOWER,
    JOINT_UPPER,
    JOINT_VELOCITY_LIMITS,
    TORQUE_LIMITS,
    RobotState,
)

Vec7 = tuple[float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]


#: The bound of an entry without a limit in :meth:`SafetyLayer._within_limits`.
_UNLIMITED = 1e300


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


class SafetyLayer:
    """Applies :class:`SafetyLimits` each tick; see the module docstring for the stops."""

    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        lim = self.limits
        self._tau_max = np.asarray(lim.torque_limits, dtype=float)
        self._rate = float(lim.torque_rate_limit)
        self._v2 = lim.tcp_speed_limit**2
        self._w2 = lim.tcp_angular_speed_limit**2
        self._q_lo = JOINT_LOWER + lim.joint_margin
        self._q_hi = JOINT_UPPER - lim.joint_margin
        self._dq_max = np.asarray(lim.joint_velocity_limits, dtype=float)
        self._f2 = None if lim.external_force_limit is None else lim.external_force_limit**2
        ws = lim.workspace
        self._ws = None if ws is None else (np.asarray(ws.lower), np.asarray(ws.upper))
        self._prev = np.zeros(7)
        self._delta = np.zeros(7)
        self._out = np.zeros(7)
        self._scratch = np.zeros(7)
        self._init_margins()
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
        out = self._out
        if self._within_limits(state, tau):
            out[:] = tau
            self._prev[:] = tau
            return out, None
        reason = self._stop_reason(state, tau)
        if reason is not None:
            out[:] = self._prev
            return out, reason
        delta = self._delta
        np.subtract(tau, self._prev, out=delta)
        if delta.max() > self._rate or delta.min() < -self._rate:
            np.minimum(delta, self._rate, out=delta)
            np.maximum(delta, -self._rate, out=delta)
            self.rate_limited_ticks += 1
        np.add(self._prev, delta, out=out)
        np.subtract(self._tau_max, out, out=delta)
        if delta.min() < 0.0:
            np.minimum(out, self._tau_max, out=out)
            self.saturated_ticks += 1
        np.add(self._tau_max, out, out=delta)
        if delta.min() < 0.0:
            np.maximum(out, -self._tau_max, out=out)
            self.saturated_ticks += 1
        self._prev[:] = out
        return out, None

    def _init_margins(self) -> None:
        """Lay out the margin vector of :meth:`_within_limits`.

        ``g`` gathers every always-finite state entry (q, dq and p first), then ``τ − τ_prev``
        and ``τ``; ``|g − centre| − half`` is ``<= 0`` exactly when q, dq, p, Δτ and τ are inside
        their limits (joint range minus margin, velocity limit, workspace box, rate limit,
        torque limit), and about ``−1e300`` for entries without a limit unless they are inf or NaN (a finite bound, so
        no ``inf − inf`` arises). Three
        more entries hold ``|v|² − v_max²``, ``|ω|² − ω_max²`` and ``|f|² − f_max²``.
        """
        fields = {f.name: f.slice for f in RobotState._fields}
        first = [fields["q"], fields["dq"], fields["p"]]
        limited = np.concatenate([np.arange(sl.start, sl.stop) for sl in first])
        rest = np.setdiff1d(np.arange(RobotState.N_CORE), limited)
        self._gather = np.concatenate([limited, rest])
        n_state, n = len(self._gather), len(self._gather) + 14
        centre, half = np.zeros(n), np.full(n, _UNLIMITED)
        centre[:7], half[:7] = (self._q_lo + self._q_hi) / 2, (self._q_hi - self._q_lo) / 2
        half[7:14] = self._dq_max
        if self._ws is not None:
            centre[14:17], half[14:17] = (self._ws[0] + self._ws[1]) / 2, (self._ws[1] - self._ws[0]) / 2
        half[n_state : n_state + 7] = self._rate
        half[n_state + 7 :] = self._tau_max
        self._centre, self._half = centre, half
        self._g = np.zeros(n)
        self._g_state = self._g[:n_state]
        self._g_delta, self._g_tau = self._g[n_state : n_state + 7], self._g[n_state + 7 :]
        self._margin = np.zeros(n + 3)
        self._margin_g, self._margin_norms = self._margin[:n], self._margin[n:]
        start = RobotState.span("twist", "wrench_ext_O").start
        self._speed = slice(start, start + 9)  # v, ω and the force of wrench_ext_O
        self._squares = np.zeros(9)
        self._norm_starts = np.array([0, 3, 6])
        f2 = _UNLIMITED if self._f2 is None else self._f2
        self._norm_limits = np.array([self._v2, self._w2, f2])

    def _within_limits(self, state: RobotState, tau: FloatArray) -> bool:
        """The common path of :meth:`check`: ~12 vector operations that decide whether nothing
        stops, clips or is non-finite this tick (``False`` sends the tick to the full checks)."""
        g, buf = self._g, state.packed
        buf.take(self._gather, out=self._g_state)
        np.subtract(tau, self._prev, out=self._g_delta)
        self._g_tau[:] = tau
        np.subtract(g, self._centre, out=g)
        np.abs(g, out=g)
        np.subtract(g, self._half, out=self._margin_g)
        v = buf[self._speed]
        np.multiply(v, v, out=self._squares)
        np.add.reduceat(self._squares, self._norm_starts, out=self._margin_norms)
        self._margin_norms -= self._norm_limits
        return bool(np.maximum.reduce(self._margin) <= 0.0)

    def _stop_reason(self, state: RobotState, tau: FloatArray) -> StopReason | None:
        if not state.is_finite():
            self.detail = "robot state holds NaN or inf"
            return StopReason.STATE_NONFINITE
        if not math.isfinite(float(tau.sum())):
            self.detail = f"controller torque {np.array2string(tau, precision=3)}"
            return StopReason.TORQUE_NONFINITE
        v = state.twist
        v2 = float(np.dot(v[:3], v[:3]))
        if v2 > self._v2:
            self.detail = f"TCP speed {math.sqrt(v2):.3f} m/s > {self.limits.tcp_speed_limit} m/s"
            return StopReason.TCP_SPEED
        w2 = float(np.dot(v[3:], v[3:]))
        if w2 > self._w2:
            self.detail = f"TCP angular speed {math.sqrt(w2):.3f} rad/s > {self.limits.tcp_angular_speed_limit} rad/s"
            return StopReason.TCP_ROTATION_SPEED
        q, s = state.q, self._scratch
        np.subtract(q, self._q_lo, out=s)
        low = s.min() < 0.0
        np.subtract(self._q_hi, q, out=s)
        if low or s.min() < 0.0:
            j = int(np.argmax(np.maximum(self._q_lo - q, q - self._q_hi)))
            self.detail = f"joint {j + 1} at {q[j]:.4f} rad, within {self.limits.joint_margin} rad of its limit"
            return StopReason.JOINT_POSITION
        np.abs(state.dq, out=s)
        s -= self._dq_max
        if s.max() > 0.0:
            j = int(np.argmax(s))
            self.detail = f"joint {j + 1} at {state.dq[j]:.3f} rad/s > {self._dq_max[j]} rad/s"
            return StopReason.JOINT_VELOCITY
        if self._f2 is not None:
            f = state.wrench_ext_O
            f2 = float(np.dot(f[:3], f[:3]))
            if f2 > self._f2:
                self.detail = f"external force {math.sqrt(f2):.1f} N > {self.limits.external_force_limit} N"
                return StopReason.CARTESIAN_REFLEX
        if self._ws is not None and (np.any(state.p < self._ws[0]) or np.any(state.p > self._ws[1])):
            self.detail = f"TCP at {np.array2string(state.p, precision=3)} outside the workspace box"
            return StopReason.WORKSPACE
        return None
