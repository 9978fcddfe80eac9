"""The MuJoCo backend of the :class:`~tactile_skills.robot.state.Robot` interface.

One control tick is one 1 ms physics step, split the way MuJoCo intends for feedback control:
``mj_step1`` (kinematics, inertia, bias forces for the current state) runs at the end of the
previous :meth:`MujocoRobot.write`, :meth:`MujocoRobot.read` turns its results into a
:class:`RobotState` without further physics calls, and :meth:`MujocoRobot.write` sets the motor
torques and runs ``mj_step2`` (actuation, contacts, integration).

What the state contains is what a real Franka reports: the external joint torque comes from the
physics (contact and applied forces projected on the arm joints, one tick old, as a real
estimate is) through the sensor model of :mod:`tactile_skills.robot.sensing` — exactly, or,
when the profile has model errors, estimated from the robot's own perturbed model against the
plant's motion and torques, with unmodelled joint friction, offsets and drift; the TCP wrench is
estimated from it through the Jacobian, ``F_ext = J̄ᵀ τ_ext`` with the dynamically consistent
inverse ``J̄ᵀ = Λ J M⁻¹``, as Franka's ``O_F_ext_hat_K``. The skill never sees contacts.

Gravity of the robot and its tool is compensated by MuJoCo (``gravcomp``), not by controllers.
Sim-side processes — a person pushing the robot, a latch that breaks, a camera — plug in as
:class:`Mechanism` objects that run before and after each physics step. Experiments may read
``model`` and ``data`` to grade an outcome; skills get only :class:`RobotState`.
"""

from __future__ import annotations

import copy
from typing import Protocol

import mujoco
import numpy as np

from tactile_skills.geometry.frames import cross_into
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.dynamics import task_space_inertia_into
from tactile_skills.robot.sensing import (
    ModelBasedEstimate,
    NoisyFilteredSignal,
    SensorConfig,
    apply_joint_friction,
    perturb_inertials,
)
from tactile_skills.robot.state import N_JOINTS, RobotState, model_term_offsets
from tactile_skills.sim.panda import GRIPPER_CTRL_PER_M, ROBOT_BODIES
from tactile_skills.sim.scene import Scene, robot_model
from tactile_skills.sim.tools import TOOL_BODY

_GRAVITY = np.array([0.0, 0.0, -9.81])

#: MuJoCo's warnings for a state it found NaN, inf or huge and reset. Which one fires depends on
#: the version and integrator: with ``implicitfast``, MuJoCo 4.0 flags the acceleration in
#: ``mj_step2`` while 4.1 integrates it and flags the position in the next ``mj_step1``.
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


class Mechanism(Protocol):
    """A sim-side process stepped with the physics (never seen by skills)."""

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Called after the controls are set, before ``mj_step2``: apply forces, set targets."""
        ...

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Called after ``mj_step2``: read constraint forces, switch constraints, record."""
        ...


class MujocoRobot:
    """A simulated Franka Panda at 1 kHz; see the module docstring for the tick split.

    Args:
        scene: the compiled scene (robot, tool, fixtures).
        seed: seed of the sensor noise and, through a second stream, of this robot's model
            errors and joint offsets (drawn once here).
        sensors: sensor model; defaults to ``scene.config.sensors``. When its joint friction
            differs from the scene's, the robot gets its own copy of the plant model with it.
    """

    def __init__(self, scene: Scene, seed: int = 0, sensors: SensorConfig | None = None) -> None:
        if not np.array_equal(scene.arm_dof, np.arange(N_JOINTS)) or not np.array_equal(
            scene.arm_qpos, np.arange(N_JOINTS)
        ):
            raise ValueError("the Panda must be the first kinematic tree of the scene")
        self.scene = scene
        self.sensors = sensors or scene.config.sensors
        self.model = scene.model
        built = scene.config.sensors
        if (self.sensors.friction_coulomb, self.sensors.friction_viscous) != (
            built.friction_coulomb, built.friction_viscous
        ):
            self.model = copy.copy(scene.model)
            nominal = scene.model.dof_damping[scene.arm_dof] - np.asarray(built.friction_viscous)
            apply_joint_friction(self.model, scene.arm_dof, self.sensors, nominal)
        self.data = mujoco.MjData(self.model)
        self.mechanisms: list[Mechanism] = []
        #: Why the simulation cannot go on (``simulation_unstable``), or ``None``; the loop stops on it.
        self.fault: str | None = None
        self.fault_detail = ""
        self.state = RobotState()
        self._bind_read_buffers()
        self._tau_true = np.zeros(N_JOINTS)
        self._ft_raw = np.zeros(6)
        self._w = np.zeros(6)
        self._c3 = np.zeros(3)
        self._rng = np.random.default_rng(seed)
        s = self.sensors
        # This robot's individual errors come from their own stream, so the noise of a seed is
        # the same with and without them.
        errors_rng = np.random.default_rng([seed, 13])
        self.estimator: ModelBasedEstimate | None = None
        if s.estimates_from_model:
            own = robot_model(scene.config.robot)
            if own.nq != N_JOINTS + 2 or not np.array_equal(scene.finger_qpos, [N_JOINTS, N_JOINTS + 1]):
                raise ValueError("the robot's own model must be the scene's first coordinates (arm, fingers)")
            names = [*ROBOT_BODIES, *([TOOL_BODY] if scene.config.robot.tool is not None else [])]
            perturb_inertials(own, np.array([own.body(b).id for b in names]), s, errors_rng)
            self.estimator = ModelBasedEstimate(own, self.data, N_JOINTS)
        self._gravity_error = np.zeros(N_JOINTS)
        #: This robot's constant joint-torque offset (N·m), ``(7,)``: configured bias + its draw.
        self.tau_ext_offset = np.asarray(s.tau_ext_bias) + s.tau_ext_offset_std * errors_rng.standard_normal(N_JOINTS)
        self._tau_sensor = NoisyFilteredSignal(
            N_JOINTS, np.full(N_JOINTS, s.tau_ext_noise_std), self.tau_ext_offset, s.tau_ext_cutoff_hz,
            self.dt, self._rng, drift_std=s.tau_ext_drift_std, drift_time=s.tau_ext_drift_time,
            drift_rng=errors_rng,
        )
        ft_std = np.r_[np.full(3, s.ft_force_noise_std), np.full(3, s.ft_torque_noise_std)]
        self._ft_sensor = NoisyFilteredSignal(6, ft_std, np.asarray(s.ft_bias), s.ft_cutoff_hz, self.dt, self._rng)
        self._payload_weight = scene.payload_mass * _GRAVITY
        self._tcp_offset_flange = np.zeros(3)
        self.reset()

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        return float(self.data.time)

    def add_mechanism(self, mechanism: Mechanism) -> None:
        self.mechanisms.append(mechanism)

    def reset(self, q0: FloatArray | None = None, gripper_width: float | None = None) -> None:
        """Put the robot at ``q0`` (default: the scene's) at rest and clear the sensors."""
        m, d = self.model, self.data
        cfg = self.scene.config.robot
        mujoco.mj_resetData(m, d)
        d.qpos[: N_JOINTS] = cfg.q0 if q0 is None else q0
        width = gripper_width if gripper_width is not None else cfg.gripper_width
        if width is None:
            width = cfg.tool.grip_width if cfg.tool is not None else 0.08
        d.qpos[self.scene.finger_qpos] = width / 2
        d.ctrl[self.scene.gripper_actuator] = width * GRIPPER_CTRL_PER_M
        mujoco.mj_forward(m, d)
        self.fault = None
        self.fault_detail = ""
        self._instabilities = self._instability_count()
        self._tau_true[:] = 0.0
        self._tau_sensor.reset()
        self._tau_sensor.update(self._tau_true)
        self._ft_sensor.reset()
        self.state.tau_cmd[:] = 0.0
        if self.scene.ft_sensor_adr is not None:
            self._read_ft_physics()
            self._ft_sensor.update(self._ft_raw)
        R_flange = d.site_xmat[self.scene.flange_site].reshape(3, 3)
        self._tcp_offset_flange = R_flange.T @ (d.site_xpos[self.scene.tcp_site] - d.site_xpos[self.scene.flange_site])

    def set_gripper(self, width: float) -> None:
        """Command the finger opening (m, 0 … 0.08); the position servo moves the fingers."""
        self.data.ctrl[self.scene.gripper_actuator] = float(np.clip(width, 0.0, 0.08)) * GRIPPER_CTRL_PER_M

    def _bind_read_buffers(self) -> None:
        """The buffers :meth:`read` fills, allocated once: the state's model terms in one buffer,
        MuJoCo's outputs as views, the work buffer of the kernel (MuJoCo writes the Jacobian and
        the dense inertia into it), and the kernel itself (compiled or loaded from the cache)."""
        from tactile_skills.robot.state_kernels import mujoco_read_kernel, mujoco_work_size

        m, d, st = self.model, self.data, self.state
        nv = m.nv
        # The robot's kinematic tree: the dofs whose bodies share the arm's root (arm, fingers).
        root = m.body_rootid[m.dof_bodyid[0]]
        tree = np.flatnonzero(m.body_rootid[m.dof_bodyid] == root)
        if not np.array_equal(tree, np.arange(tree.size)):
            raise ValueError("the robot's dofs must be the scene's first ones")
        self._tree_dofs = int(tree.size)
        self._terms = np.zeros(model_term_offsets()["end"])
        st.bind_model_terms(self._terms)
        self._work = np.zeros(mujoco_work_size(nv, self._tree_dofs))
        self._J_full = self._work[: 6 * nv].reshape(6, nv)
        self._jacp = self._J_full[:3]
        self._jacr = self._J_full[3:]
        self._M_full = self._work[6 * nv : 6 * nv + nv * nv].reshape(nv, nv)
        self._MinvJT_full = np.zeros((6, nv))
        self._A = np.zeros((6, 6))
        site = self.scene.tcp_site
        self._mj_views = (d.qpos, d.qvel, d.site_xpos[site], d.site_xmat[site], d.qfrc_bias, d.qfrc_gravcomp)
        self._fingers = (int(self.scene.finger_qpos[0]), int(self.scene.finger_qpos[1]))
        self._read_kernel = mujoco_read_kernel()

    def read(self) -> RobotState:
        """The state after the last ``mj_step1``: two MuJoCo calls (``mj_jacSite``, ``mj_fullM``)
        and one kernel (:func:`~tactile_skills.robot.state_kernels.mujoco_read_kernel`: copies,
        quaternion, twist, ``M⁻¹Jᵀ``, ``Λ``, Coriolis and the wrench estimate
        ``F_ext = Λ (M⁻¹Jᵀ)ᵀ τ_ext``, all in place)."""
        m, d = self.model, self.data
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.scene.tcp_site)
        mujoco.mj_fullM(m, d, self._M_full)
        qpos, qvel, xpos, xmat, bias, gravcomp = self._mj_views
        has_ft = self.scene.ft_sensor_adr is not None
        flags = self._read_kernel(self.state.packed, self._terms, self._work, qpos, qvel, xpos, xmat, bias,
                                  gravcomp, self._tau_sensor.value, self._ft_sensor.value, self._tcp_offset_flange,
                                  d.time, self._tree_dofs, self._fingers[0], self._fingers[1], has_ft)
        if flags:
            self._read_fallback(flags)
        return self.state

    def _read_fallback(self, flags: int) -> None:
        """What :meth:`read` does in numpy when the kernel found ``M`` or ``J M⁻¹Jᵀ`` not positive
        definite (a singular pose, a NaN): MuJoCo's own solve for ``M⁻¹Jᵀ``, the pseudo-inverse for
        ``Λ`` (:func:`~tactile_skills.robot.dynamics.task_space_inertia_into`), then the wrenches."""
        from tactile_skills.robot.state_kernels import MASS_NOT_PD

        st, n = self.state, N_JOINTS
        if flags & MASS_NOT_PD:
            mujoco.mj_solveM(self.model, self.data, self._MinvJT_full, self._J_full)
            st.M_inv_JT[:] = self._MinvJT_full[:, :n].T
        task_space_inertia_into(st.Lambda, st.J, st.M_inv_JT, self._A)
        np.dot(st.M_inv_JT.T, st.tau_ext, out=self._w)
        np.dot(st.Lambda, self._w, out=st.wrench_ext_O)
        np.matmul(st.wrench_ext_O.reshape(2, 3), st.R, out=st.wrench_ext_tcp.reshape(2, 3))

    def write(self, tau: FloatArray) -> None:
        m, d = self.model, self.data
        n = N_JOINTS
        d.ctrl[:n] = tau
        self.state.tau_cmd[:] = tau
        est = self.estimator
        if est is not None:
            # The robot compensates gravity with its own model ĝ; the plant's gravcomp applies
            # its true g, so the motors add ĝ − g (robot/sensing.py, part 1).
            d.ctrl[:n] += est.gravity_error_into(self._gravity_error)
        for mech in self.mechanisms:
            mech.before_step(m, d)
        t_step = d.time
        mujoco.mj_step2(m, d)
        # The sensor models (the robot's own estimation electronics) run here, on the robot side.
        t = self._tau_true
        if est is not None:
            est.external_torque_into(t)
        else:
            # External joint torque the physics produced this step: contacts and constraints,
            # qfrc_applied and xfrc_applied (qfrc_smooth - passive - actuator + bias = applied + xfrc).
            t[:] = d.qfrc_constraint[:n]
            t += d.qfrc_smooth[:n]
            t -= d.qfrc_passive[:n]
            t -= d.qfrc_actuator[:n]
            t += d.qfrc_bias[:n]
        self._tau_sensor.update(t)
        if self.scene.ft_sensor_adr is not None:
            self._read_ft_physics()
            self._ft_sensor.update(self._ft_raw)
        for mech in self.mechanisms:
            mech.after_step(m, d)
        mujoco.mj_step1(m, d)
        bad = self._instability_count()
        if bad != self._instabilities:  # MuJoCo found a NaN/inf state in mj_step2 or mj_step1 and reset it
            self._instabilities = bad
            self.fault = "simulation_unstable"
            self.fault_detail = (
                f"MuJoCo reported a NaN/inf acceleration, velocity or position in the step from t = {t_step:.3f} s "
                "and reset the state"
            )

    def _instability_count(self) -> int:
        """How often MuJoCo has reset an unstable state since ``mj_resetData`` (all versions)."""
        warning = self.data.warning
        return sum(int(warning[w].number) for w in _INSTABILITY_WARNINGS)

    def close(self) -> None:
        """Nothing to release in simulation; the arm keeps its last torque until reset."""

    def _read_ft_physics(self) -> None:
        """Payload-compensated F/T wrench on the tool at the flange, in the flange frame."""
        adr = self.scene.ft_sensor_adr
        assert adr is not None
        d = self.data
        raw = d.sensordata[adr : adr + 6]
        R_flange = d.site_xmat[self.scene.flange_site].reshape(3, 3)
        g_local = R_flange.T @ self._payload_weight
        # MuJoCo reports the force the parent (link7) exerts on the child subtree, in the site
        # frame (tests/test_wrench_sign.py). Static balance of the payload:
        # F_env = -F_sensor - m g and M_env = -M_sensor - c × m g (about the flange).
        self._ft_raw[:3] = -raw[:3] - g_local
        self._ft_raw[3:] = -raw[3:] - cross_into(self._c3, self.scene.payload_com_flange, g_local)
