"""The real-robot backend of the :class:`~tactile_skills.robot.state.Robot` interface: a Franka
arm in torque control through ``pylibfranka`` (the optional extra ``tactile-skills[franka]``).

One tick is libfranka's active-control pair: :meth:`FrankaRobot.read` blocks in ``readOnce()``
for the next 1 kHz robot state and refills one :class:`RobotState`; :meth:`FrankaRobot.write`
shapes the torque through the :class:`~tactile_skills.robot.safety.SafetyLayer` of the
configured limits (NaN never leaves, ±87/12 N·m saturation, 1 N·m per tick rate limit) and
sends it with ``writeOnce(Torques(τ))``. The robot adds gravity itself; nothing here adds it.

Frames and mapping (libfranka arrays are column-major):

* ``O_T_EE`` (4×4), the model's zero Jacobian (6×7, rows ``[v; ω]`` in ``O``) and mass matrix
  (7×7) arrive column-major and are reshaped accordingly; the TCP quaternion is (w, x, y, z).
* TCP = Franka ``EE`` = Franka ``K``: the backend sets ``EE_T_K`` to identity, so the pose, the
  Jacobian and the estimated wrench all refer to one point. :attr:`FrankaConfig.tcp` sets the
  flange-to-TCP transform ``F_T_EE`` (sent as ``NE_T_EE = F_T_NE⁻¹ F_T_EE``); without it the
  end effector configured in Desk is the TCP.
* ``M⁻¹Jᵀ`` and ``Λ = (J M⁻¹ Jᵀ)⁻¹`` are Cholesky solves in the state-mapping kernel
  (:func:`~tactile_skills.robot.state_kernels.franka_fill_kernel`, as the MuJoCo backend's), with
  the pseudo-inverse fallback of :mod:`tactile_skills.robot.dynamics` at a singular pose;
  Coriolis ``C(q, q̇) q̇`` from the libfranka model.

Sign of the external torque and wrench. libfranka documents ``O_F_ext_hat_K`` and
``K_F_ext_hat_K`` with "forces applied by the robot to the environment are positive, while
forces applied by the environment on the robot are negative" (``include/franka/robot_state.h``),
and a real Panda confirms it: pulling the gripper down along +z of K reads a negative z force
(frankarobotics/libfranka issue #26). ``tau_ext_hat_filtered`` is "the error between tau_J and
the expected torques", the joint-space counterpart ``O_F_ext_hat_K`` is estimated from, so it
carries the same sign: in a static contact ``τ_J = g − Jᵀ F_env``. This project's external
wrench and torque are what the ENVIRONMENT exerts on the tool
(:mod:`tactile_skills.geometry.frames`), so all three are negated: pressing down onto a table
gives ``wrench_ext_O[2] > 0``.

Not read: ``gripper_width`` stays 0 (the Franka Hand is a separate connection) and
``wrench_ft_tcp`` NaN (no flange F/T sensor). :class:`~tactile_skills.robot.safety.SafetyLayer`
checks the Panda's joint limits; the robot's own reflexes (collision thresholds, joint and
Cartesian limits) stay active underneath.

franky-sim (the libfranka-protocol simulator the end-to-end tests run against) reports
``O_F_ext_hat_K = K_F_ext_hat_K = 0`` always and fills ``tau_ext_hat_filtered`` with the total
applied joint torque including gravity, so in that simulator ``wrench_ext_*`` is zero and
``tau_ext`` carries no contact information; it also never raises reflexes or timing violations.

Robot errors never escape as tracebacks from the tick: a reflex, a communication-constraints
violation or a lost connection is latched as :attr:`FrankaRobot.fault` (a :class:`RobotFault`)
with a one-line :attr:`FrankaRobot.fault_detail`; :attr:`FrankaRobot.safety` (pass it to
:func:`tactile_skills.loop.run`) turns it into a named stop of the run. After a fault
:meth:`~FrankaRobot.read` returns the last state at once with ``t`` advanced by ``dt``, so a loop
bounded in robot time still ends, and :meth:`~FrankaRobot.write` sends nothing.

:meth:`FrankaRobot.tick_timing` reports the time our code takes per tick, from ``readOnce``
returning to ``writeOnce`` returning (state mapping, skill, controller, safety, send), without
the blocking wait for the next state: wall-clock time (what the 1 kHz deadline sees) and this
thread's CPU time (``CLOCK_THREAD_CPUTIME_ID``: the work itself, without the time the scheduler
gave other processes — on a shared machine, e.g. a simulator on the same cores, the two differ).
"""

from __future__ import annotations

import importlib
import math
import struct
import time
from dataclasses import dataclass
from enum import StrEnum
from types import ModuleType, TracebackType
from typing import Any

import numpy as np
from pydantic import Field, NonNegativeFloat, NonNegativeInt, PositiveFloat, model_validator

from tactile_skills.config import Config
from tactile_skills.errors import RobotConnectionError
from tactile_skills.geometry.frames import Pose
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.cpu_latency import CpuLatencyRequest
from tactile_skills.robot.dynamics import mass_inverse_jacobian_into, task_space_inertia_into
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits, StopReason, Workspace
from tactile_skills.robot.state import N_JOINTS, RobotState, model_term_offsets

INSTALL_HINT = "pip install 'tactile-skills[franka]'"

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
Vec6 = tuple[float, float, float, float, float, float]
Vec7 = tuple[float, float, float, float, float, float, float]
Vec9 = tuple[float, float, float, float, float, float, float, float, float]

_IDENTITY_4x4 = [float(v) for v in np.eye(4).flatten(order="F")]
_TIMING_WINDOW = 1 << 16
# control_command_success_rate is a window over the last 100 commands.
_RATE_WINDOW = 100


# libfranka's per-tick lists, packed as doubles: q, dq, tau_ext_hat_filtered (7 each) and the
# two external wrenches (6 each) straight into RobotState's buffer; O_T_EE (16), the zero
# Jacobian (42), the mass matrix (49) and Coriolis (7), all column-major, into a raw buffer that
# the state-mapping kernel reads (robot/state_kernels.py, franka_fill_kernel).
_JOINTS_PACK = struct.Struct(f"{3 * N_JOINTS}d")
_JOINTS_OFFSET = 8 * RobotState.span("q", "dq", "tau_ext").start
_WRENCH_PACK = struct.Struct("12d")
_WRENCH_OFFSET = 8 * RobotState.span("wrench_ext_O", "wrench_ext_tcp").start
_RAW_END = 16 + 6 * N_JOINTS + N_JOINTS**2 + N_JOINTS
_MODEL_PACK = struct.Struct(f"{_RAW_END}d")


class CollisionThresholds(Config):
    """libfranka ``setCollisionBehavior``: above a lower threshold the robot flags contact, above
    an upper one it stops with a reflex. No defaults: choose them for the task on hardware.

    Attributes:
        lower_torque, upper_torque: per joint (N·m).
        lower_force, upper_force: per Cartesian axis of the wrench at K (N ×3, N·m ×3).
    """

    lower_torque: Vec7
    upper_torque: Vec7
    lower_force: Vec6
    upper_force: Vec6

    @model_validator(mode="after")
    def _ordered(self) -> CollisionThresholds:
        for kind in ("torque", "force"):
            lower, upper = getattr(self, f"lower_{kind}"), getattr(self, f"upper_{kind}")
            if any(lo <= 0.0 or lo > hi for lo, hi in zip(lower, upper, strict=True)):
                raise ValueError(f"collision {kind} thresholds must satisfy 0 < lower <= upper on every axis")
        return self


class Payload(Config):
    """The load carried beyond the end effector configured in Desk (libfranka ``setLoad``).

    Attributes:
        mass: kg (the FR3 and Panda carry at most 3 kg).
        com: centre of mass in the flange frame (m).
        inertia: inertia about the centre of mass in flange axes (kg·m²), the 3×3 matrix's nine
            entries (symmetric, so row and column order agree).
    """

    mass: NonNegativeFloat = Field(0.0, le=3.0)
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: Vec9 = (0.0,) * 9


class TcpConfig(Config):
    """The TCP in the flange frame, Franka ``F_T_EE``: position (m) and orientation (w, x, y, z)."""

    position: Vec3
    quat: Vec4 = (1.0, 0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _unit(self) -> TcpConfig:
        if not math.isclose(math.hypot(*self.quat), 1.0, abs_tol=1e-6):
            raise ValueError("tcp.quat must be a unit quaternion (w, x, y, z)")
        return self

    def matrix(self) -> FloatArray:
        """The homogeneous 4×4 ``F_T_EE``."""
        return Pose.from_arrays(self.position, self.quat).as_matrix()


class FrankaConfig(Config):
    """How to connect to and guard a Franka. Refuses to validate without explicit collision
    thresholds, a workspace box and a TCP speed limit.

    Attributes:
        host: the robot's (FCI) address.
        collision: collision and contact thresholds sent before control starts.
        workspace: box in ``O`` the TCP must stay in (m).
        tcp_speed_limit: TCP translational speed that stops the run (m/s).
        tcp_angular_speed_limit: TCP angular speed that stops the run (rad/s).
        load: payload beyond the Desk end effector, sent before control starts.
        tcp: flange-to-TCP transform; ``None`` keeps the end effector configured in Desk.
        realtime: require a real-time kernel (libfranka ``kEnforce``); ``False`` only for
            simulators.
        dry_run: connect, read and run everything but send zero torque.
        cpu_latency_us: while connected, hold a Linux PM QoS request that keeps every CPU's
            wake-up latency at most this many µs (:mod:`tactile_skills.robot.cpu_latency`), so
            the idle time between ticks does not put the control CPU to sleep; ``None`` leaves
            the CPUs' power management alone. Needs write access to ``/dev/cpu_dma_latency``
            (root); without it control runs and a warning says so.
    """

    host: str = Field(min_length=1)
    collision: CollisionThresholds
    workspace: Workspace
    tcp_speed_limit: PositiveFloat = Field(le=3.0)
    tcp_angular_speed_limit: PositiveFloat = Field(2.5, le=10.0)
    load: Payload = Payload()
    tcp: TcpConfig | None = None
    realtime: bool = True
    dry_run: bool = False
    cpu_latency_us: NonNegativeInt | None = Field(0, le=1000)

    def safety_limits(self) -> SafetyLimits:
        """The per-tick limits of this robot (Franka torque and rate limits, these speeds and box)."""
        return SafetyLimits(
            tcp_speed_limit=self.tcp_speed_limit,
            tcp_angular_speed_limit=self.tcp_angular_speed_limit,
            workspace=self.workspace,
        )


class RobotFault(StrEnum):
    """Why the robot itself ended torque control."""

    REFLEX = "robot_reflex"
    COMMUNICATION = "communication_constraints_violation"
    CONNECTION_LOST = "connection_lost"
    ERROR = "robot_error"


@dataclass(frozen=True)
class TickTiming:
    """Per-tick time of our code (µs) over the last ``ticks`` ticks (at most 65536): wall clock
    (``median_us``, ``p99_us``, ``max_us``) and the thread's CPU time (``cpu_*``)."""

    ticks: int
    median_us: float
    p99_us: float
    max_us: float
    cpu_median_us: float = 0.0
    cpu_p99_us: float = 0.0


class FrankaSafety(SafetyLayer):
    """The safety layer of a :class:`FrankaRobot`: its limits, plus the robot's own faults as stops.

    A torque it approved on the current tick goes out unchecked again by
    :meth:`FrankaRobot.write`; any other torque is checked there.
    """

    def __init__(self, robot: FrankaRobot, limits: SafetyLimits) -> None:
        super().__init__(limits)
        self._robot = robot
        self._approved_tick = -1

    def check(  # type: ignore[override]  # RobotFault extends StopReason with the robot's stops
        self, state: RobotState, tau: FloatArray
    ) -> tuple[FloatArray, StopReason | RobotFault | None]:
        fault = self._robot.fault
        if fault is not None:
            self.detail = self._robot.fault_detail
            return self._prev, fault
        out, stop = super().check(state, tau)
        self._approved_tick = self._robot.ticks if stop is None else -1
        return out, stop

    def approved(self, tau: FloatArray) -> bool:
        """Whether ``tau`` is the torque this layer returned as safe on the current tick."""
        return tau is self._out and self._approved_tick == self._robot.ticks


def import_pylibfranka() -> ModuleType:
    """``pylibfranka``, or a one-line :class:`RobotConnectionError` saying how to install it."""
    try:
        return importlib.import_module("pylibfranka")
    except ImportError:
        raise RobotConnectionError(f"the Franka backend needs pylibfranka: {INSTALL_HINT}") from None


def first_line(error: BaseException) -> str:
    """The first sentence of a libfranka message (they run on with advice and URLs)."""
    text = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return text.split(". ")[0].rstrip(".")


def classify_fault(error: BaseException, network_error: type[BaseException]) -> RobotFault:
    """Name the fault behind a libfranka exception raised during torque control."""
    if isinstance(error, network_error):
        return RobotFault.CONNECTION_LOST
    text = str(error)
    if "communication_constraints_violation" in text:
        return RobotFault.COMMUNICATION
    if "reflex" in text.lower():
        return RobotFault.REFLEX
    return RobotFault.ERROR


def col_major_into(out: FloatArray, flat: Any) -> FloatArray:
    """Fill the C-ordered matrix ``out`` from libfranka's column-major flat array."""
    out.T.flat[:] = flat
    return out


class FrankaStateMap:
    """libfranka's robot state and model terms → one :class:`RobotState`, refilled in place.

    Per tick: three ``struct`` packs of libfranka's lists (``q``, ``q̇``, ``tau_ext_hat_filtered``,
    the two external wrenches; ``O_T_EE``, zero Jacobian, mass matrix, Coriolis) straight into
    float buffers, then one kernel (:func:`~tactile_skills.robot.state_kernels.franka_fill_kernel`:
    the sign flip of the external torque and wrenches, column-major → C order into ``R``, ``p``,
    ``J``, ``M``, ``coriolis``, and the quaternion, ``ẋ = J q̇``, ``M⁻¹Jᵀ`` and
    ``Λ = (J M⁻¹ Jᵀ)⁻¹`` by Cholesky solves). Where ``M`` or ``J M⁻¹Jᵀ`` is not positive definite
    the kernel says so and LAPACK with the pseudo-inverse fallback of
    :mod:`tactile_skills.robot.dynamics` takes over. ``t`` counts from the first state (s).
    """

    def __init__(self) -> None:
        from tactile_skills.robot.state_kernels import FRANKA_WORK_SIZE, franka_fill_kernel

        self.state = st = RobotState()
        self._raw = np.zeros(_RAW_END)
        self._terms = np.zeros(model_term_offsets()["end"])
        st.bind_model_terms(self._terms)
        self._work = np.zeros(FRANKA_WORK_SIZE)
        self._kernel = franka_fill_kernel()
        self._A = np.zeros((6, 6))
        self._state_bytes, self._raw_bytes = st.packed.data, self._raw.data
        self.t_origin: float | None = None

    def fill(self, s: Any, model: Any) -> RobotState:
        """Map the libfranka state ``s`` with the libfranka ``model``; returns :attr:`state`."""
        st = self.state
        now = s.time.to_sec()
        if self.t_origin is None:
            self.t_origin = now
        st.t = now - self.t_origin
        buf = self._state_bytes
        _JOINTS_PACK.pack_into(buf, _JOINTS_OFFSET, *s.q, *s.dq, *s.tau_ext_hat_filtered)
        _WRENCH_PACK.pack_into(buf, _WRENCH_OFFSET, *s.O_F_ext_hat_K, *s.K_F_ext_hat_K)
        _MODEL_PACK.pack_into(self._raw_bytes, 0, *s.O_T_EE, *model.zero_jacobian(s), *model.mass(s),
                              *model.coriolis(s))
        flags = self._kernel(st.packed, self._terms, self._raw, self._work)
        if flags:
            self._fallback(flags)
        return st

    def _fallback(self, flags: int) -> None:
        from tactile_skills.robot.state_kernels import MASS_NOT_PD

        st = self.state
        if flags & MASS_NOT_PD:
            st.M_inv_JT[:] = mass_inverse_jacobian_into(np.zeros((N_JOINTS, 6), order="F"), st.M, st.J)
        task_space_inertia_into(st.Lambda, st.J, st.M_inv_JT, self._A)


class FrankaRobot:
    """A Franka arm in 1 kHz torque control; see the module docstring.

    Connects, applies the configured collision thresholds, load, stiffness frame and TCP, loads
    the libfranka model and starts torque control. Use as a context manager or call
    :meth:`close`.

    Raises:
        RobotConnectionError: pylibfranka is missing, no robot answers, the robot runs another
            protocol version, the kernel is not real-time with ``realtime=True``, or the robot
            refuses the configuration.
    """

    def __init__(self, config: FrankaConfig) -> None:
        pf = import_pylibfranka()
        self.config = config
        self._pf = pf
        self._errors: tuple[type[BaseException], ...] = (RuntimeError, pf.FrankaException)
        self._map = FrankaStateMap()
        self.state = self._map.state
        self.safety = FrankaSafety(self, config.safety_limits())
        self.fault: StopReason | RobotFault | None = None
        self.fault_detail = ""
        #: The torque write() shaped on the last tick (equal to what was sent unless dry_run).
        self.intended_torque = np.zeros(N_JOINTS)
        #: control_command_success_rate of the last state, and its minimum once the robot's
        #: 100-command window is full.
        self.success_rate = 0.0
        self.min_success_rate = 1.0
        self._zero = np.zeros(N_JOINTS)
        self._tick_ns = np.zeros(_TIMING_WINDOW, dtype=np.int64)
        self._ticks = 0
        self._tick_start = 0
        self._tick_cpu = np.zeros(_TIMING_WINDOW, dtype=np.int64)
        self._tick_cpu_start = 0
        self._pending = False
        rt = pf.RealtimeConfig.kEnforce if config.realtime else pf.RealtimeConfig.kIgnore
        self._latency = None if config.cpu_latency_us is None else CpuLatencyRequest(config.cpu_latency_us)
        try:
            self._robot = pf.Robot(config.host, rt)
            self._configure()
            self._model = self._robot.load_model()
            self._control = self._robot.start_torque_control()
        except pf.RealtimeException as e:
            self._release_latency()
            raise RobotConnectionError(
                f"Franka at {config.host}: {first_line(e)}; set realtime: false only for a simulator"
            ) from None
        except self._errors as e:
            self._release_latency()
            raise RobotConnectionError(f"Franka at {config.host}: {first_line(e)}") from None
        self._cmd = pf.Torques([0.0] * N_JOINTS)

    @property
    def dt(self) -> float:
        return 0.001

    def _configure(self) -> None:
        cfg, r = self.config, self._robot
        c = cfg.collision
        r.set_collision_behavior(list(c.lower_torque), list(c.upper_torque), list(c.lower_force),
                                 list(c.upper_force))
        r.set_load(cfg.load.mass, list(cfg.load.com), list(cfg.load.inertia))
        r.set_K(_IDENTITY_4x4)
        if cfg.tcp is not None:
            F_T_NE = col_major_into(np.zeros((4, 4)), r.read_once().F_T_NE)
            NE_T_EE = np.linalg.solve(F_T_NE, cfg.tcp.matrix())
            r.set_EE([float(v) for v in NE_T_EE.flatten(order="F")])
        s = r.read_once()
        if not np.allclose(s.EE_T_K, _IDENTITY_4x4, atol=1e-6):
            raise RobotConnectionError(f"Franka at {cfg.host}: the robot did not accept EE_T_K = identity")
        if cfg.tcp is not None:
            F_T_EE = col_major_into(np.zeros((4, 4)), s.F_T_EE)
            if not np.allclose(F_T_EE, cfg.tcp.matrix(), atol=1e-5):
                raise RobotConnectionError(f"Franka at {cfg.host}: the robot did not accept the configured TCP")

    def read(self) -> RobotState:
        if self.fault is not None or self._control is None:
            self.state.t = self.state.t + self.dt
            return self.state
        try:
            s, _ = self._control.readOnce()
        except self._errors as e:
            self._latch_error(e)
            return self.read()
        self._tick_start = time.perf_counter_ns()
        self._tick_cpu_start = time.thread_time_ns()
        self._pending = True
        self._fill(s)
        return self.state

    def _fill(self, s: Any) -> None:
        """Map one libfranka state into :attr:`state` (:meth:`FrankaStateMap.fill`) and track the
        command success rate."""
        self._map.fill(s, self._model)
        self.success_rate = s.control_command_success_rate
        if self._ticks >= _RATE_WINDOW:
            self.min_success_rate = min(self.min_success_rate, self.success_rate)

    def write(self, tau: FloatArray) -> None:
        if self.fault is not None or self._control is None:
            return
        safe, stop = (tau, None) if self.safety.approved(tau) else self.safety.check(self.state, tau)
        if stop is not None:
            self._latch(stop, self.safety.detail)
            self._finish(safe)
            return
        self.intended_torque[:] = safe
        sent = self._zero if self.config.dry_run else safe
        self._cmd.tau_J = sent.tolist()
        try:
            self._control.writeOnce(self._cmd)
        except self._errors as e:
            self._latch_error(e)
            return
        self._pending = False
        self.state.tau_cmd[:] = sent
        i = self._ticks % _TIMING_WINDOW
        self._tick_ns[i] = time.perf_counter_ns() - self._tick_start
        self._tick_cpu[i] = time.thread_time_ns() - self._tick_cpu_start
        self._ticks += 1

    @property
    def ticks(self) -> int:
        """Torque commands sent since control started."""
        return self._ticks

    def tick_timing(self, since: int = 0) -> TickTiming:
        """Median, 99th percentile and maximum of our per-tick time over the ticks numbered
        ``since`` and later (0: all) still in the window of the last 65536; zeros if none."""
        first = max(since, self._ticks - _TIMING_WINDOW, 0)
        n = self._ticks - first
        if n <= 0:
            return TickTiming(0, 0.0, 0.0, 0.0)
        idx = np.arange(first, self._ticks) % _TIMING_WINDOW
        us, cpu = self._tick_ns[idx] / 1000.0, self._tick_cpu[idx] / 1000.0
        return TickTiming(n, float(np.median(us)), float(np.percentile(us, 99)), float(us.max()),
                          float(np.median(cpu)), float(np.percentile(cpu, 99)))

    def close(self) -> None:
        """Finish torque control holding the last torque; the robot then holds its pose itself.

        After a fault there is nothing left to finish: recover the robot (Desk or
        ``automatic_error_recovery``) before connecting again.
        """
        if self._control is not None and self.fault is None:
            self._finish(self.state.tau_cmd)
        self._control = None
        self._model = None
        self._robot = None
        self._release_latency()

    @property
    def cpu_latency_held(self) -> bool:
        """Whether the CPU latency request of :attr:`FrankaConfig.cpu_latency_us` is held."""
        return self._latency is not None and self._latency.held

    def _release_latency(self) -> None:
        if self._latency is not None:
            self._latency.release()

    def _finish(self, tau: FloatArray) -> None:
        """End the motion: one last command with ``motion_finished`` set."""
        control, self._control = self._control, None
        try:
            if not self._pending:
                control.readOnce()
            self._cmd.tau_J = [float(v) for v in tau]
            self._cmd.motion_finished = True
            control.writeOnce(self._cmd)
        except self._errors as e:
            if self.fault is None:
                self._latch_error(e)
        self._pending = False

    def _latch(self, fault: StopReason | RobotFault, detail: str) -> None:
        self.fault = fault
        self.fault_detail = detail

    def _latch_error(self, error: BaseException) -> None:
        detail = f"{first_line(error)} (control_command_success_rate {self.success_rate:.2f})"
        self._latch(classify_fault(error, self._pf.NetworkException), detail)

    def __enter__(self) -> FrankaRobot:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
