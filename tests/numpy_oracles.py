"""The numpy forms of the compiled laws, kept only as the oracles of ``tests/test_kernels.py``.

Each class is the law as it was written before its kernel (:mod:`tactile_skills.control.kernels`,
:func:`tactile_skills.robot.safety.safety_kernel`): a chain of small in-place numpy, MuJoCo and
Python-float calls, line by line the docstring's equation — the Cartesian impedance law, the safety
layer (its vectorised common path and its named checks), the shaping functions and ``ρ_imp``
dynamics, the force PID, the energy tank, UFIC and CSF. Not imported by the package.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tactile_skills.control.csf import CSFConfig, CSFController, CSFPart, _direction, _guarded, _norm
from tactile_skills.control.energy_tank import EnergyTankConfig
from tactile_skills.control.force import ForcePIDConfig
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import ImpedanceShapingConfig
from tactile_skills.control.ufic import UFICConfig
from tactile_skills.geometry.frenet import FrenetFrames
from tactile_skills.geometry.rotations import FloatArray, rotation_error_into
from tactile_skills.robot.safety import SafetyLimits, StopReason
from tactile_skills.robot.state import JOINT_LOWER, JOINT_UPPER, N_JOINTS, RobotState

#: The bound of an entry without a limit in :meth:`NumpySafetyLayer._within_limits`.
_UNLIMITED = 1e300


class NumpyImpedance:
    """The Cartesian impedance law as numpy calls (``tactile_skills.control.impedance`` before its kernels)."""

    def __init__(self, nullspace: bool = True) -> None:
        self.nullspace = nullspace
        self.signals = np.zeros(6)
        #: pose error x̃ of the last tick (m, rad), ``(6,)``.
        self.pose_error = np.zeros(6)
        #: velocity error ẋ_d − ẋ of the last tick, ``(6,)``.
        self.velocity_error = np.zeros(6)
        #: diagonal of the damping ``D`` of the last tick (N·s/m, N·m·s/rad), ``(6,)``.
        self.damping = np.zeros(6)
        #: damping wrench ``D (ẋ_d − ẋ)`` of the last tick, ``(6,)``.
        self.damping_wrench = np.zeros(6)
        self._w_null = np.zeros(6)
        self._tmp6 = np.zeros(6)
        self._scratch = np.zeros(8)
        self._tau = np.zeros(N_JOINTS)
        self._tau0 = np.zeros(N_JOINTS)
        self._tmp7 = np.zeros(N_JOINTS)

    def reset(self, state: RobotState) -> None:
        self.pose_error[:] = 0.0
        self.velocity_error[:] = 0.0

    def impedance_wrench(self, state: RobotState, ref: Reference, stiffness: FloatArray, out: FloatArray) -> FloatArray:
        """``K x̃ + D (ẋ_d − ẋ) + Λ ẍ_d`` for the given stiffness ``(6,)``, into ``out``.

        Also refreshes :attr:`pose_error` and :attr:`velocity_error`.
        """
        e = self.pose_error
        np.subtract(ref.p_d, state.p, out=e[:3])
        rotation_error_into(e[3:], ref.quat_d, state.quat, self._scratch)
        np.subtract(ref.twist_d, state.twist, out=self.velocity_error)
        d = self.damping
        np.multiply(stiffness, state.Lambda.diagonal(), out=d)
        np.sqrt(d, out=d)
        d *= ref.damping_ratio
        d *= 2.0
        np.multiply(stiffness, e, out=out)
        np.multiply(d, self.velocity_error, out=self.damping_wrench)
        out += self.damping_wrench
        np.dot(state.Lambda, ref.accel_d, out=self._tmp6)
        out += self._tmp6
        return out

    def joint_torque(self, state: RobotState, ref: Reference, wrench: FloatArray) -> FloatArray:
        """``Jᵀ wrench + c(q, q̇) + (I − Jᵀ J̄ᵀ) τ₀`` into the controller's buffer.

        The nullspace term is folded into the task wrench, ``Jᵀ (wrench − Λ (M⁻¹Jᵀ)ᵀ τ₀) + τ₀``,
        which saves two matrix products per tick. ``wrench`` is not modified.
        """
        tau = self._tau
        k = ref.nullspace_stiffness
        if self.nullspace and k > 0.0:
            t0 = self._tau0
            np.subtract(ref.q_null, state.q, out=t0)
            t0 *= k
            np.multiply(state.dq, 2.0 * math.sqrt(k), out=self._tmp7)
            t0 -= self._tmp7
            np.dot(state.M_inv_JT.T, t0, out=self._tmp6)
            np.dot(state.Lambda, self._tmp6, out=self._w_null)
            np.subtract(wrench, self._w_null, out=self._w_null)
            np.dot(state.J.T, self._w_null, out=tau)
            tau += t0
        else:
            np.dot(state.J.T, wrench, out=tau)
        tau += state.coriolis
        return tau

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        w = self.impedance_wrench(state, ref, ref.stiffness, self.signals)
        w += ref.wrench_ff
        return self.joint_torque(state, ref, w)


class NumpySafetyLayer:
    """The safety layer as numpy calls (``tactile_skills.robot.safety`` before its kernel): a vectorised
    common path (:meth:`_within_limits`) and the named checks (:meth:`_stop_reason`)."""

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


def cosine_step(u: float) -> float:
    """``1`` for ``u ≤ 0``, ``½ (1 + cos(π u))`` on ``(0, 1]``, ``0`` beyond: the seed's smooth switch."""
    if u <= 0.0:
        return 1.0
    if u >= 1.0:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * u))


def pre_contact_shaping(x_c_err_z: float, x_min: float, delta_pc: float) -> float:
    """``ρ_pc`` of A.2 eq. (13); ``x_c_err_z = x_c,z − x_z`` (m)."""
    return cosine_step((x_min - x_c_err_z) / delta_pc)


def contact_shaping(alignment: float, s_min: float, delta_c: float) -> float:
    """``ρ_c`` of A.2 eq. (14) of the alignment error (N·m): the seed prints ``f_dᵀ (x_c − x)``,
    UFIC passes ``f_dᵀ (x − x_d)`` (``tactile_skills.control.shaping``)."""
    return cosine_step((alignment - s_min) / delta_c)


def deviation_shaping(error_along_force: float, delta_frc: float) -> float:
    """Contact-loss shaping of A.1 eq. (9) / A.5 eq. (7); ``error_along_force = f̂_dᵀ (x_d − x)`` (m)."""
    if error_along_force >= 0.0:
        return 1.0
    return cosine_step(-error_along_force / delta_frc)


class NumpyShaping:
    """The ``ρ_imp`` dynamics of the module docstring, advanced once per tick.

    Attributes:
        rho: the current ``ρ_imp`` ∈ [0, 1].
        S: the last metric/energy value.
        h: the last ``h``.
    """

    def __init__(self, config: ImpedanceShapingConfig | None = None) -> None:
        self.config = config or ImpedanceShapingConfig()
        self.rho = self.config.rho0
        self.S = 0.0
        self.h = 1.0
        self._tmp = np.zeros(6)

    def reset(self) -> None:
        self.rho = self.config.rho0
        self.S = 0.0
        self.h = 1.0

    def metric(self, wrench_ext: FloatArray, pose_error: FloatArray) -> float:
        """``S = |f_extᵀ x̃|`` (N·m), A.2 eq. (4)."""
        return abs(float(np.dot(wrench_ext, pose_error)))

    def energy(self, Lambda: FloatArray, velocity_error: FloatArray, stiffness: FloatArray,
               pose_error: FloatArray) -> float:
        """``S = ½ ẋ̃ᵀ Λ ẋ̃ + ½ x̃ᵀ K_C x̃`` (J), A.1 eq. (11) with ``M_C = Λ``."""
        np.dot(Lambda, velocity_error, out=self._tmp)
        kinetic = float(np.dot(velocity_error, self._tmp))
        np.multiply(stiffness, pose_error, out=self._tmp)
        return 0.5 * kinetic + 0.5 * float(np.dot(pose_error, self._tmp))

    def would_rise(self, S: float) -> bool:
        """Whether the dynamics would raise ``ρ_imp`` for metric ``S`` if the guard allowed it."""
        cfg = self.config
        h = 1.0 - S / cfg.s_t if cfg.form == "metric" else (cfg.s_max - S) / cfg.s_max
        return self.rho < 1.0 and h * self.rho + cfg.rho_min > 0.0

    def step(self, S: float, error_norm: float, dt: float) -> float:
        """Advance ``ρ_imp`` by one tick given the metric ``S`` and ``|x̃|``; return it."""
        cfg = self.config
        self.S = S
        self.h = 1.0 - S / cfg.s_t if cfg.form == "metric" else (cfg.s_max - S) / cfg.s_max
        rho_dot = self.h * self.rho + cfg.rho_min
        if self.rho >= 1.0:
            rho_dot = min(rho_dot, 0.0)
        elif self.rho <= 0.0:
            rho_dot = max(rho_dot, 0.0)
        if cfg.guard and error_norm > cfg.guard_tolerance:
            rho_dot = min(rho_dot, 0.0)
        self.rho = min(max(self.rho + cfg.rate * rho_dot * dt, 0.0), 1.0)
        return self.rho


class NumpyPID:
    """The PID of the module docstring; ``update`` returns ``f_frc^ee`` in the task frame."""

    def __init__(self, config: ForcePIDConfig | None = None) -> None:
        self.config = config or ForcePIDConfig()
        c = self.config
        self.kp = np.asarray(c.kp, dtype=float)
        self.ki = np.asarray(c.ki, dtype=float)
        self.kd = np.asarray(c.kd, dtype=float)
        self.limit = np.asarray(c.integral_limit, dtype=float)
        self.use_derivative = bool(self.kd.any())
        #: the integral term ``K_i ∫ f̃`` (N, N·m), ``(6,)``.
        self.integral = np.zeros(6)
        self.error = np.zeros(6)
        self.output = np.zeros(6)
        self._prev_error = np.zeros(6)
        self._derivative = np.zeros(6)
        self._tmp = np.zeros(6)
        self._primed = False

    def reset(self) -> None:
        self.integral[:] = 0.0
        self._derivative[:] = 0.0
        self._primed = False

    def update(self, f_d: FloatArray, wrench_ext: FloatArray, dt: float, integrate: bool = True) -> FloatArray:
        """One tick: ``f_d`` and ``wrench_ext`` in the task frame; returns ``f_frc^ee`` (a reused buffer)."""
        e = self.error
        np.add(f_d, wrench_ext, out=e)
        if integrate:
            np.multiply(self.ki, e, out=self._tmp)
            self._tmp *= dt
            self.integral += self._tmp
            np.minimum(self.integral, self.limit, out=self.integral)
            np.maximum(self.integral, -self.limit, out=self.integral)
        out = self.output
        np.multiply(self.kp, e, out=out)
        out += f_d
        out += self.integral
        if self.use_derivative:
            if self._primed:
                a = 1.0 - math.exp(-2.0 * math.pi * self.config.derivative_cutoff_hz * dt)
                np.subtract(e, self._prev_error, out=self._tmp)
                self._tmp /= dt
                self._tmp -= self._derivative
                self._tmp *= a
                self._derivative += self._tmp
            np.multiply(self.kd, self._derivative, out=self._tmp)
            out += self._tmp
            self._prev_error[:] = e
            self._primed = True
        return out


class NumpyTank:
    """The discrete energy tank of the module docstring.

    Attributes:
        energy: current tank energy ``T`` (J).
        scale: the factor ``β`` applied to the force term on the last tick.
    """

    def __init__(self, config: EnergyTankConfig | None = None) -> None:
        self.config = config or EnergyTankConfig()
        self.energy = self.config.initial
        self.scale = 1.0

    def reset(self) -> None:
        self.energy = self.config.initial
        self.scale = 1.0

    def step(self, p_dissipated: float, p_force: float, dt: float) -> float:
        """Book one tick; return the scale ``β ∈ [0, 1]`` to apply to the force term.

        Args:
            p_dissipated: ``ẋᵀ D ẋ`` (W), ≥ 0.
            p_force: ``ẋᵀ f_frc`` (W), the power the unscaled force term would inject.
            dt: tick length (s).
        """
        cfg = self.config
        refill = max(p_dissipated, 0.0) if self.energy <= cfg.maximum else 0.0
        budget = self.energy + dt * refill - cfg.minimum
        cost = dt * p_force
        if cost <= budget:
            self.scale = 1.0
        else:
            self.scale = max(budget, 0.0) / cost
        # Energy above T_max (returned by the environment) is dropped, i.e. dissipated: passive.
        self.energy = min(self.energy + dt * refill - self.scale * cost, cfg.maximum)
        return self.scale


class NumpyUFIC:
    """The unified force-impedance law of the module docstring.

    ``signals``: ``rho_imp, rho_frc, rho_pc, rho_c, S, tank_energy, f_frc_x, f_frc_y, f_frc_z,
    anchor_x, anchor_y, anchor_z`` (force in ``O``, anchor offset ``δ`` in m).
    """

    signal_names = ("rho_imp", "rho_frc", "rho_pc", "rho_c", "S", "tank_energy", "f_frc_x", "f_frc_y", "f_frc_z",
                    "anchor_x", "anchor_y", "anchor_z")

    def __init__(self, config: UFICConfig | None = None, name: str = "ufic", dt: float = 0.001) -> None:
        self.config = config or UFICConfig()
        self.name = name
        self.dt = dt
        cfg = self.config
        self.impedance = NumpyImpedance()
        self.pid = NumpyPID(cfg.force) if cfg.force is not None else None
        self.shaping = NumpyShaping(cfg.impedance_shaping) if cfg.impedance_shaping is not None else None
        self.tank = NumpyTank(cfg.tank) if cfg.tank is not None else None
        self.signals = np.zeros(len(self.signal_names))
        self.rho_imp = 1.0
        self.rho_frc = 1.0
        self._eff = Reference()
        self._anchor_p = np.zeros(3)
        self._anchor_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._anchored = False
        self._stiffness = np.zeros(6)
        self._wrench = np.zeros(6)
        self._f_task = np.zeros(6)
        self._f_ext_task = np.zeros(6)
        self._f_frc = np.zeros(6)
        self._R = np.eye(3)
        self._qtmp = np.zeros(4)
        self._error_norm = 0.0
        self._f_ext_task_23 = self._f_ext_task.reshape(2, 3)
        self._f_task_23 = self._f_task.reshape(2, 3)
        self._f_frc_23 = self._f_frc.reshape(2, 3)
        self._wrench_d_23 = self._eff.wrench_d.reshape(2, 3)
        self._state_seen: RobotState | None = None
        self._w_ext_23 = np.zeros((2, 3))

    def reset(self, state: RobotState) -> None:
        self.impedance.reset(state)
        if self.pid is not None:
            self.pid.reset()
        if self.shaping is not None:
            self.shaping.reset()
        if self.tank is not None:
            self.tank.reset()
        self.rho_imp = self.shaping.rho if self.shaping is not None else 1.0
        self.rho_frc = 1.0
        self._anchor_p[:] = 0.0
        self._anchor_q[:] = (1.0, 0.0, 0.0, 0.0)
        self._anchored = False

    def _wants_anchor(self, state: RobotState, ref: Reference) -> bool:
        """Below the anchor threshold, or ready to re-stiffen but blocked by the guard (last tick's S)."""
        if self.rho_imp < self.config.anchor_threshold:
            return True
        s = self.shaping
        return (s is not None and s.config.guard and s.would_rise(s.S)
                and self._error_norm > s.config.guard_tolerance)

    def _effective_reference(self, state: RobotState, ref: Reference) -> Reference:
        eff = self._eff
        eff.packed[:] = ref.packed
        if not self.config.reanchor:
            return eff
        if self._wants_anchor(state, ref):
            self._anchored = True
            np.subtract(state.p, ref.p_d, out=self._anchor_p)
            if self.config.reanchor_orientation:
                mujoco.mju_negQuat(self._qtmp, ref.quat_d)
                mujoco.mju_mulQuat(self._anchor_q, state.quat, self._qtmp)
        if not self._anchored:  # no offset yet: the reference as given
            return eff
        np.add(eff.p_d, self._anchor_p, out=eff.p_d)
        np.add(eff.p_contact, self._anchor_p, out=eff.p_contact)
        mujoco.mju_mulQuat(eff.quat_d, self._anchor_q, ref.quat_d)
        return eff

    def _task_rotation(self, state: RobotState, ref: Reference) -> FloatArray:
        if self.config.task_frame == "tcp":
            return state.R
        mujoco.mju_quat2Mat(self._R.reshape(9), ref.quat_task)
        return self._R

    def _force_shaping(self, state: RobotState, ref: Reference, f_d_base: FloatArray) -> tuple[float, float, float]:
        cfg = self.config.force_shaping
        if cfg.form == "none":
            return 1.0, 1.0, 1.0
        if cfg.form == "deviation":
            norm = math.sqrt(float(np.dot(f_d_base[:3], f_d_base[:3])))
            along = float(np.dot(f_d_base[:3], self.impedance.pose_error[:3])) / norm if norm > 0 else 0.0
            return deviation_shaping(along, cfg.delta_frc), 1.0, 1.0
        rho_pc = pre_contact_shaping(ref.p_contact[2] - state.p[2], cfg.x_min, cfg.delta_pc)
        alignment = -float(np.dot(f_d_base[:3], self.impedance.pose_error[:3]))  # f_dᵀ (x − x_d), not eq. (14)'s
        rho_c = contact_shaping(alignment, cfg.s_min, cfg.delta_c)
        return self.rho_imp * rho_pc * rho_c, rho_pc, rho_c

    def _impedance_wrench(self, state: RobotState, ref: Reference, k: FloatArray, out: FloatArray) -> FloatArray:
        """``K_C x̃ + D_C (ẋ_d − ẋ) + Λ ẍ_d`` with ``K_C = k`` and the floored damping
        ``d_i = 2 ξ_i max(√ρ_imp, c_D) √(K_max,i Λ_ii)`` (``K_max = ref.stiffness``), into ``out``;
        refreshes the impedance's ``pose_error``, ``velocity_error``, ``damping``, ``damping_wrench``."""
        imp = self.impedance
        e = imp.pose_error
        np.subtract(ref.p_d, state.p, out=e[:3])
        rotation_error_into(e[3:], ref.quat_d, state.quat, imp._scratch)
        np.subtract(ref.twist_d, state.twist, out=imp.velocity_error)
        scale = max(math.sqrt(max(self.rho_imp, 0.0)), self.config.damping_floor)
        d = imp.damping
        np.multiply(ref.stiffness, state.Lambda.diagonal(), out=d)
        np.sqrt(d, out=d)
        d *= ref.damping_ratio
        d *= 2.0
        d *= scale
        np.multiply(k, e, out=out)
        np.multiply(d, imp.velocity_error, out=imp.damping_wrench)
        out += imp.damping_wrench
        np.dot(state.Lambda, ref.accel_d, out=imp._tmp6)
        out += imp._tmp6
        return out

    def torque(self, state: RobotState, ref: Reference) -> FloatArray:
        eff = self._effective_reference(state, ref)
        imp = self.impedance
        k = self._stiffness
        np.multiply(eff.stiffness, self.rho_imp, out=k)
        w = self._impedance_wrench(state, eff, k, self._wrench)
        if self.shaping is not None:
            s = self.shaping
            if s.config.form == "metric":
                S = s.metric(state.wrench_ext_O, imp.pose_error)
            else:
                S = s.energy(state.Lambda, imp.velocity_error, k, imp.pose_error)
            e = imp.pose_error
            self._error_norm = math.sqrt(float(np.dot(e, e)))
            self.rho_imp = s.step(S, self._error_norm, self.dt)
        w += eff.wrench_ff
        rho_frc = rho_pc = rho_c = 0.0
        f_frc = self._f_frc
        f_frc[:] = 0.0
        if self.pid is not None:
            R = self._task_rotation(state, eff)
            # F_ext in the task frame, and f_d rotated to O for the shaping functions.
            if state is not self._state_seen:  # views of the backend's reused state object
                self._state_seen = state
                self._w_ext_23 = state.wrench_ext_O.reshape(2, 3)
            np.matmul(self._w_ext_23, R, out=self._f_ext_task_23)
            np.matmul(self._wrench_d_23, R.T, out=self._f_task_23)
            rho_frc, rho_pc, rho_c = self._force_shaping(state, eff, self._f_task)
            f_ee = self.pid.update(eff.wrench_d, self._f_ext_task, self.dt, integrate=rho_frc > 1e-3)
            np.matmul(f_ee.reshape(2, 3), R.T, out=self._f_frc_23)
            f_frc *= rho_frc
            if self.tank is not None:
                p_diss = float(np.dot(imp.velocity_error, imp.damping_wrench))
                beta = self.tank.step(p_diss, float(np.dot(state.twist, f_frc)), self.dt)
                f_frc *= beta
            w += f_frc
        self.rho_frc = rho_frc
        sig = self.signals
        sig[0] = self.rho_imp
        sig[1] = rho_frc
        sig[2] = rho_pc
        sig[3] = rho_c
        sig[4] = self.shaping.S if self.shaping is not None else 0.0
        sig[5] = self.tank.energy if self.tank is not None else 0.0
        sig[6:9] = f_frc[:3]
        sig[9:12] = self._anchor_p
        return imp.joint_torque(state, eff, w)


class NumpyCSF:
    """The numpy form of :class:`~tactile_skills.control.csf.CSFController` (same API, same
    signals), kept as the oracle of its kernel."""

    name = CSFController.name
    guided = False
    signal_names = CSFController.signal_names

    def __init__(self, config: CSFConfig | None = None, nullspace: bool = True) -> None:
        self.config = config or CSFConfig()
        self.impedance = NumpyImpedance(nullspace)
        self.frames = FrenetFrames(self.config.frenet)
        #: tangential lags ``e_t`` (m) and (rad) of the last tick
        self.lag = [0.0, 0.0]
        #: speeds along the tangents ``t_pᵀ ṗ`` (m/s) and ``t_oᵀ ω`` (rad/s) of the last tick
        self.speed = [0.0, 0.0]
        self._started = False
        self._t_prev = 0.0
        self._cos_turn = math.cos(math.radians(self.config.max_turn_deg))
        self._sampled_p = np.zeros(3)
        self._sampled_q = np.array([1.0, 0.0, 0.0, 0.0])
        self._wrench = np.zeros(6)
        self._probe = [0.0] * 6
        self._err = np.zeros(3)
        self._lam3 = np.zeros(3)
        self._t33 = np.zeros((3, 3))
        self._scratch = np.zeros(8)
        self._signals = np.zeros(len(self.signal_names))
        cfg = self.config
        self._need_err = (not cfg.translation.follow or cfg.translation.transverse_stiffness > 0.0,
                          not cfg.rotation.follow or cfg.rotation.transverse_stiffness > 0.0)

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
        self.lag[:] = (0.0, 0.0)
        self.speed[:] = (0.0, 0.0)
        self._started = False
        self._t_prev = state.t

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
        dt = state.t - self._t_prev
        self._t_prev = state.t
        cfg = self.config
        tw = twist.tolist()
        vel = state.twist.tolist()
        probe = ref.wrench_d.tolist()
        self._probe = probe
        lam = state.Lambda
        diag = lam.diagonal().tolist()
        err = self._err
        if self._need_err[0]:
            np.subtract(ref.p_d, state.p, out=err)
        part = cfg.translation
        if part.follow:
            lin = self._follow(0, part, self.frames.R_p, vel[:3], lam[:3, :3], _norm(tw[:3]), probe[:3], dt)
        else:
            lin = _hold(part, vel[:3], tw[:3], diag[:3], err.tolist())
        if self._need_err[1]:
            rotation_error_into(err, ref.quat_d, state.quat, self._scratch)
        part = cfg.rotation
        if part.follow:
            ang = self._follow(1, part, self.frames.R_o, vel[3:], lam[3:, 3:], _norm(tw[3:]), probe[3:], dt)
        else:
            ang = _hold(part, vel[3:], tw[3:], diag[3:], err.tolist())
        w = self._wrench
        w[:] = (*lin, *ang)
        w += ref.wrench_ff
        return self.impedance.joint_torque(state, ref, w)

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

    def _follow(self, i: int, part: CSFPart, R: FloatArray, v: list[float], lam: FloatArray, v_d: float,
                probe: list[float], dt: float) -> tuple[float, float, float]:
        """Eq. (7)/(8) with the lag of the module docstring for part ``i`` (0 translation, 1 rotation).

        ``R`` the FS frame, ``v`` the measured velocity, ``lam`` the part's block of ``Λ``,
        ``v_d`` the desired speed, ``probe`` the probing wrench in the FS frame. Returns the
        part's task wrench in ``O``; ``self._err`` holds the reference pose error if needed.
        """
        t33 = self._t33
        np.dot(lam, R, out=t33)
        np.multiply(t33, R, out=t33)
        np.add.reduce(t33, axis=0, out=self._lam3)
        l_t, l_n, l_b = self._lam3.tolist()
        (t0, n0, b0), (t1, n1, b1), (t2, n2, b2) = R.tolist()
        v0, v1, v2 = v
        v_t = t0 * v0 + t1 * v1 + t2 * v2
        v_n = n0 * v0 + n1 * v1 + n2 * v2
        v_b = b0 * v0 + b1 * v1 + b2 * v2
        k = part.stiffness
        k_n = part.transverse_stiffness
        e_max = part.max_lag
        lag = min(max(self.lag[i] + (v_d - v_t) * dt, -e_max), e_max)
        self.lag[i] = lag
        self.speed[i] = v_t
        f_t, f_n, f_b = probe
        g0 = k * lag + 2.0 * math.sqrt(l_t + k) * (v_d - v_t) + f_t
        g1 = f_n - 2.0 * math.sqrt(l_n + k_n) * v_n
        g2 = f_b - 2.0 * math.sqrt(l_b + k_n) * v_b
        if k_n > 0.0:
            e0, e1, e2 = self._err.tolist()
            g1 += k_n * (n0 * e0 + n1 * e1 + n2 * e2)
            g2 += k_n * (b0 * e0 + b1 * e1 + b2 * e2)
        return (t0 * g0 + n0 * g1 + b0 * g2, t1 * g0 + n1 * g1 + b1 * g2, t2 * g0 + n2 * g1 + b2 * g2)


def _hold(part: CSFPart, v: list[float], v_d: list[float], lam: list[float], err: list[float]
          ) -> tuple[float, float, float]:
    """Isotropic impedance about the reference pose: ``k e + d (v_d − v)``, ``d_i = 2√(Λ_ii + k)``."""
    k = part.stiffness
    return (k * err[0] + 2.0 * math.sqrt(lam[0] + k) * (v_d[0] - v[0]),
            k * err[1] + 2.0 * math.sqrt(lam[1] + k) * (v_d[1] - v[1]),
            k * err[2] + 2.0 * math.sqrt(lam[2] + k) * (v_d[2] - v[2]))
