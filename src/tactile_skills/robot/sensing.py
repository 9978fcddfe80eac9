"""Sensor models: how a simulated robot's force sensing deviates from the physics.

A real Franka estimates the external joint torque ``τ_ext`` from its link-side joint torque
sensors ``τ_J`` and its *own* dynamic model, low-pass filters it (``tau_ext_hat_filtered``) and
maps it through the Jacobian to the TCP wrench ``O_F_ext_hat_K``. The MuJoCo backend
(:class:`~tactile_skills.sim.mujoco_robot.MujocoRobot`) reproduces that chain, with the
errors a real arm has, in three places:

**1. The robot's model is not the plant** (:class:`ModelBasedEstimate`). The robot computes

    τ̂_ext = M̂(q) q̈ + ĉ(q, q̇) + ĝ(q) − d̂(q̇) − τ_J,        τ_J = τ_d + ĝ(q)          (N·m, (7,))

with a second, perturbed copy of the robot's MuJoCo model (masses, centres of mass and
inertias off by :attr:`SensorConfig.model_mass_spread` etc., drawn once per robot from its
seed): Franka ships one model averaged over many arms, and the end-effector load the user
enters is never exact. ``d̂`` is the joint damping the model knows (Menagerie's). The same
``ĝ`` is what the robot adds to the commanded torque as gravity compensation, so the plant
is held up by ``ĝ``, not by its true gravity ``g``: the arm sags under a compliant controller
by ``ĝ − g``, as a real one does. In free motion the estimate therefore reads

    τ̂_ext − τ_ext = (M̂ − M) q̈ + (ĉ − c) + (ĝ − g) + τ_f        (τ_f: unmodelled friction)

and mapped to the TCP that is a force offset of a few newtons that changes with the
configuration (``ĝ − g`` dominates; ``(M̂ − M) q̈`` matters only in fast moves). A real Franka
uses a momentum observer rather than ``q̈``; with a 100 Hz observer gain that is the same
estimate seen through the low-pass below.

**2. Joint friction the model does not know** (:func:`apply_joint_friction`, on the plant).
Which friction reaches ``τ̂_ext`` depends on where it acts relative to the torque sensor:

* gear and motor friction (the harmonic drive, the largest part) acts *before* the link-side
  sensor. The Franka's inner torque loop closes on ``τ_J``, so this friction is compensated by
  the motor and neither moves the link nor appears in ``τ̂_ext``; it is not modelled.
* friction *after* the sensor (output bearing, seals, cable drag) acts on the link in parallel
  with the sensor: the link feels it, ``τ_J`` does not, so it is unobservable and enters
  ``τ̂_ext`` one to one as an apparent external torque opposing the motion. This is the
  friction identified from ``τ_J`` data of real Pandas (Gaz et al. 2019, ~0.1–1 N·m). The
  plant gets it as MuJoCo joint ``frictionloss`` (dry Coulomb friction ``F_c``; a soft
  constraint, so at rest it *sticks*: it holds any torque up to ``F_c`` — stiction — and
  the estimate then carries an unknown torque in ``[−F_c, F_c]`` set by how the joint came to
  rest) plus viscous damping ``F_v q̇`` beyond the model's.

**3. The sensor electronics** (:class:`NoisyFilteredSignal`): a per-joint offset drawn once
per robot (:attr:`SensorConfig.tau_ext_offset_std`) plus a constant configured bias, a slow
Ornstein–Uhlenbeck drift (temperature), 1 kHz white noise and the first-order low-pass of
``tau_ext_hat_filtered``. The same signal model serves the optional flange F/T sensor.

Named profiles (:func:`sensor_profile`): ``ideal`` is the exact model with 0.02 N·m noise and
a 100 Hz low-pass (the behaviour before the model errors existed), ``franka`` gives the
free-motion ``O_F_ext_hat_K`` error Franka users report (a few newtons, configuration
dependent; ``tactile experiment sensing`` measures it), ``harsh`` about twice that. A scene
selects one with ``sensors: franka`` or ``sensors: {profile: franka, ...overrides}``.

Noise is drawn in blocks from a seeded generator so that a tick draws no new arrays.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import mujoco
import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, ValidationError, model_validator

from tactile_skills.config import Config, describe_validation_error
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray

Vec7 = tuple[float, float, float, float, float, float, float]
ProfileName = Literal["ideal", "franka", "harsh"]

#: Each named profile's settings; a field it does not name keeps :class:`SensorConfig`'s
#: default (the ``ideal`` value).
PROFILES: dict[str, dict[str, Any]] = {
    "ideal": {},
    # Chosen so that the free-motion |O_F_ext_hat_K| over the workspace is a few newtons and
    # varies with the configuration (franka_ros#404); measured by `tactile experiment sensing`.
    "franka": {
        "model_mass_spread": 0.05,
        "model_com_spread": 0.006,
        "model_inertia_spread": 0.1,
        "friction_coulomb": (0.15, 0.15, 0.12, 0.12, 0.06, 0.06, 0.03),
        "friction_viscous": (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05),
        "tau_ext_offset_std": 0.1,
        "tau_ext_drift_std": 0.05,
        "tau_ext_drift_time": 300.0,
    },
    # About twice the franka errors: a worn arm, a badly entered load, a cold start.
    "harsh": {
        "tau_ext_noise_std": 0.05,
        "model_mass_spread": 0.1,
        "model_com_spread": 0.012,
        "model_inertia_spread": 0.2,
        "friction_coulomb": (0.3, 0.3, 0.24, 0.24, 0.12, 0.12, 0.06),
        "friction_viscous": (0.2, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1),
        "tau_ext_offset_std": 0.2,
        "tau_ext_drift_std": 0.1,
        "tau_ext_drift_time": 120.0,
    },
}
#: The profile a scene gets when its ``sensors:`` section names none. The device workcell
#: (levering, lid, rocking) and the press scene name ``franka``; the other scenes stay
#: ``ideal`` until their skills cope with it (peg-in-hole, polishing and the mechanisms do not yet).
DEFAULT_PROFILE: ProfileName = "ideal"


class SensorConfig(Config):
    """Model error, friction, offsets, noise and bandwidth of the simulated force sensing.

    A ``sensors:`` section starts from the profile it names (``profile``, default
    :data:`DEFAULT_PROFILE`) and overrides the fields it sets; a bare string selects a profile.

    Attributes:
        profile: the named profile the other fields start from.
        tau_ext_noise_std: white noise on each joint's external torque (N·m, 1 σ, per 1 ms tick).
        tau_ext_bias: constant offset per joint (N·m), ``(7,)``.
        tau_ext_offset_std: per-joint offset drawn once per robot from its seed (N·m, 1 σ).
        tau_ext_drift_std: stationary 1 σ of the Ornstein–Uhlenbeck drift of each joint (N·m).
        tau_ext_drift_time: its correlation time ``T_d`` (s); over ``Δt ≪ T_d`` the drift
            changes by ``σ_d √(2 Δt / T_d)``.
        tau_ext_cutoff_hz: first-order low-pass cutoff of ``tau_ext`` (Hz).
        model_mass_spread: relative 1 σ difference of each robot body's mass between the
            robot's model and the plant (links, hand, fingers, tool).
        model_com_spread: 1 σ difference of each body's centre of mass, per axis (m).
        model_inertia_spread: relative 1 σ difference of each body's rotational inertia (one
            factor per body, so the inertia stays physical).
        friction_coulomb: unmodelled dry friction (and stiction) level per joint ``F_c`` (N·m).
        friction_viscous: unmodelled viscous friction per joint ``F_v`` (N·m·s/rad).
        ft_force_noise_std: F/T sensor force noise (N, 1 σ).
        ft_torque_noise_std: F/T sensor torque noise (N·m, 1 σ).
        ft_bias: F/T sensor offset ``[f; m]`` in the flange frame (N, N·m), ``(6,)``.
        ft_cutoff_hz: F/T sensor low-pass cutoff (Hz).
    """

    profile: ProfileName = DEFAULT_PROFILE
    tau_ext_noise_std: NonNegativeFloat = 0.02
    tau_ext_bias: Vec7 = (0.0,) * 7
    tau_ext_offset_std: NonNegativeFloat = 0.0
    tau_ext_drift_std: NonNegativeFloat = 0.0
    tau_ext_drift_time: PositiveFloat = 300.0
    tau_ext_cutoff_hz: PositiveFloat = Field(100.0, le=500.0)
    model_mass_spread: float = Field(0.0, ge=0.0, le=0.3)
    model_com_spread: float = Field(0.0, ge=0.0, le=0.05)
    model_inertia_spread: float = Field(0.0, ge=0.0, le=0.3)
    friction_coulomb: Vec7 = (0.0,) * 7
    friction_viscous: Vec7 = (0.0,) * 7
    ft_force_noise_std: NonNegativeFloat = 0.05
    ft_torque_noise_std: NonNegativeFloat = 0.002
    ft_bias: tuple[float, float, float, float, float, float] = (0.0,) * 6
    ft_cutoff_hz: PositiveFloat = Field(200.0, le=500.0)

    @model_validator(mode="before")
    @classmethod
    def _start_from_profile(cls, raw: Any) -> Any:
        if isinstance(raw, str):
            raw = {"profile": raw}
        if not isinstance(raw, dict):
            return raw
        name = raw.get("profile", DEFAULT_PROFILE)
        if name not in PROFILES:
            raise ValueError(f"unknown sensing profile {name!r}; known: {', '.join(PROFILES)}")
        return {**PROFILES[name], **raw, "profile": name}

    @model_validator(mode="after")
    def _friction_non_negative(self) -> SensorConfig:
        for field in ("friction_coulomb", "friction_viscous"):
            if min(getattr(self, field)) < 0.0:
                raise ValueError(f"{field} must be >= 0 on every joint, got {getattr(self, field)}")
        return self

    @property
    def estimates_from_model(self) -> bool:
        """Whether ``τ_ext`` is estimated from the robot's own model (:class:`ModelBasedEstimate`):
        when that model differs from the plant or the plant has friction it does not know.
        Otherwise it is the physics' external torque, computed directly (the ``ideal`` path)."""
        return max(self.model_mass_spread, self.model_com_spread, self.model_inertia_spread) > 0.0 or self.has_friction

    @property
    def has_friction(self) -> bool:
        """Whether the plant has unmodelled joint friction."""
        return max(*self.friction_coulomb, *self.friction_viscous) > 0.0


def sensor_profile(name: str, **overrides: Any) -> SensorConfig:
    """The named sensing profile (``ideal``, ``franka``, ``harsh``), with optional field overrides.

    Raises:
        ConfigError: one line naming an unknown profile and the known ones, or a bad override.
    """
    if name not in PROFILES:
        raise ConfigError(f"unknown sensing profile {name!r}; known: {', '.join(PROFILES)}")
    try:
        return SensorConfig.model_validate({"profile": name, **overrides})
    except ValidationError as err:
        raise ConfigError(describe_validation_error(err, f"sensing profile {name}")) from None


class NoisyFilteredSignal:
    """``y ← y + a (x + b + w + n − y)``: bias ``b``, drift ``w``, white noise ``n``, low-pass.

    ``a = 1 − exp(−2π f_c dt)`` is the exact discretisation of a first-order filter with
    cutoff ``f_c`` (Hz) sampled every ``dt`` (s). The first sample initialises the filter.
    The drift is an Ornstein–Uhlenbeck process per channel, discretised exactly:
    ``w ← φ w + σ_d √(1 − φ²) ξ`` with ``φ = exp(−dt / T_d)``, stationary 1 σ ``σ_d``; it starts
    from a draw of its stationary distribution and keeps running across :meth:`reset` (it is
    the sensor's, not the run's). With ``drift_std = 0`` no drift numbers are drawn, so the
    noise sequence of a seed is the same as without drift.

    Args:
        dim: number of channels.
        noise_std: white noise 1 σ per channel (scalar or ``(dim,)``).
        bias: constant offset per channel (scalar or ``(dim,)``).
        cutoff_hz: low-pass cutoff (Hz).
        dt: sample period (s).
        rng: the generator of the white noise.
        drift_std: stationary 1 σ of the drift (scalar or ``(dim,)``).
        drift_time: drift correlation time ``T_d`` (s).
        drift_rng: the generator of the drift (default: ``rng``).
    """

    BLOCK = 1024

    def __init__(self, dim: int, noise_std: FloatArray, bias: FloatArray, cutoff_hz: float, dt: float,
                 rng: np.random.Generator, drift_std: FloatArray | float = 0.0, drift_time: float = 300.0,
                 drift_rng: np.random.Generator | None = None) -> None:
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self.noise_std = np.broadcast_to(np.asarray(noise_std, dtype=float), (dim,)).copy()
        self.bias = np.broadcast_to(np.asarray(bias, dtype=float), (dim,)).copy()
        self.drift_std = np.broadcast_to(np.asarray(drift_std, dtype=float), (dim,)).copy()
        self.value = np.zeros(dim)
        self._rng = rng
        self._offsets = np.empty((self.BLOCK, dim))
        self._k = self.BLOCK
        self._scratch = np.empty(dim)
        self._primed = False
        self._drifts = bool(np.any(self.drift_std > 0.0))
        self._drift_rng = drift_rng or rng
        self._phi = math.exp(-dt / drift_time)
        #: The drift's current value per channel (N·m or the signal's unit).
        self.drift = np.zeros(dim)
        self._drift_steps = np.empty((self.BLOCK, dim)) if self._drifts else self._offsets
        if self._drifts:
            self.drift[:] = self._drift_rng.standard_normal(dim) * self.drift_std

    def update(self, x: FloatArray) -> FloatArray:
        """Feed one physics sample ``x``; return the filtered measurement (a reused buffer)."""
        if self._k == self.BLOCK:
            self._rng.standard_normal(out=self._offsets)
            self._offsets *= self.noise_std
            self._offsets += self.bias
            if self._drifts:
                self._drift_rng.standard_normal(out=self._drift_steps)
                self._drift_steps *= self.drift_std * math.sqrt(1.0 - self._phi**2)
            self._k = 0
        s = self._scratch
        np.add(x, self._offsets[self._k], out=s)
        if self._drifts:
            self.drift *= self._phi
            self.drift += self._drift_steps[self._k]
            s += self.drift
        self._k += 1
        if not self._primed:
            self.value[:] = s
            self._primed = True
            return self.value
        s -= self.value
        s *= self.alpha
        self.value += s
        return self.value

    def reset(self) -> None:
        self.value[:] = 0.0
        self._primed = False


def apply_joint_friction(model: mujoco.MjModel, dofs: np.ndarray, config: SensorConfig,
                         nominal_damping: FloatArray) -> None:
    """Give the plant's joints ``dofs`` the unmodelled friction of ``config`` (in place).

    Dry friction ``F_c`` becomes MuJoCo's joint ``frictionloss`` (a friction-cone constraint:
    it sticks below ``F_c`` and slides at ``F_c`` against the motion); its constraint time
    constant is set to 4 ms (twice the step rule of thumb, 2 × 2 ms) so that a stuck joint
    creeps by less than ~0.1 mrad/s. Viscous friction adds ``F_v`` to the damping the model
    knows (``nominal_damping``, N·m·s/rad, ``(7,)``).
    """
    model.dof_frictionloss[dofs] = config.friction_coulomb
    model.dof_damping[dofs] = np.asarray(nominal_damping) + np.asarray(config.friction_viscous)
    if config.has_friction:
        model.dof_solref[dofs] = (0.004, 1.0)


def perturb_inertials(model: mujoco.MjModel, bodies: np.ndarray, config: SensorConfig,
                      rng: np.random.Generator) -> None:
    """Draw the robot model's inertial errors into ``model`` (in place) for the bodies ``bodies``.

    Per body: mass ``m (1 + σ_m ξ)``, centre of mass ``c + σ_c ξ₃`` (m, body frame), principal
    inertia ``I (1 + σ_I ξ)`` (one factor, so the triangle inequality still holds), each factor
    kept ≥ 0.2. Derived constants (subtree masses) are recomputed.
    """
    n = len(bodies)
    mass = 1.0 + config.model_mass_spread * rng.standard_normal(n)
    com = config.model_com_spread * rng.standard_normal((n, 3))
    inertia = 1.0 + config.model_inertia_spread * rng.standard_normal(n)
    model.body_mass[bodies] *= np.maximum(mass, 0.2)
    model.body_ipos[bodies] += com
    model.body_inertia[bodies] *= np.maximum(inertia, 0.2)[:, None]
    mujoco.mj_setConst(model, mujoco.MjData(model))


class ModelBasedEstimate:
    """The robot-side ``τ̂_ext`` of a simulated arm computed from its own (perturbed) model.

    Equation (module docstring, N·m, ``(7,)``):
    ``τ̂_ext = RNE_model(q, q̇, q̈) + I_a q̈ − d̂(q̇) − (τ_actuator + g_plant)``, where RNE is
    MuJoCo's recursive Newton–Euler on the robot's model (without rotor inertia, hence the
    armature term ``I_a q̈``), and ``τ_actuator + g_plant = τ_d + ĝ`` is the link-side torque
    the joints delivered. With a model equal to the plant and no friction this is exactly the
    physics' external torque (``tests/test_sensing.py``).

    Per tick, allocation-free (views of both MjData buffers are bound once): :meth:`gravity_error_into`
    before the physics step (kinematics of the robot's model at the current state, ``ĝ − g``),
    :meth:`external_torque_into` after it (one RNE with the step's ``q̈``); about 10 µs together.

    Args:
        model: the robot's model (arm + hand + tool, no fixtures), already perturbed; its
            ``nq``/``nv`` coordinates are the plant's first ones (arm, then fingers).
        plant: the plant's MjData (kept for the whole life of the estimate).
        n_joints: the arm joints (the first ``n_joints`` dofs).
    """

    def __init__(self, model: mujoco.MjModel, plant: mujoco.MjData, n_joints: int) -> None:
        self.model = model
        self.data = d = mujoco.MjData(model)
        n, nq, nv = n_joints, model.nq, model.nv
        self._rne = np.zeros(nv)
        self._rne_arm = self._rne[:n]
        self._armature = model.dof_armature[:n].copy()
        self._q, self._dq, self._ddq = d.qpos, d.qvel, d.qacc
        self._ddq_arm = d.qacc[:n]
        self._g_model = d.qfrc_gravcomp[:n]
        self._damper = d.qfrc_damper[:n]
        self._plant_q, self._plant_dq, self._plant_ddq = plant.qpos[:nq], plant.qvel[:nv], plant.qacc[:nv]
        self._plant_g = plant.qfrc_gravcomp[:n]
        self._plant_act = plant.qfrc_actuator[:n]

    def gravity_error_into(self, out: FloatArray) -> FloatArray:
        """Evaluate the robot's model at the plant's current state; write ``ĝ − g`` into ``out``.

        ``g`` is the plant's gravity (what ``gravcomp`` applies), ``ĝ`` the robot's model's,
        both (N·m, ``(7,)``); the backend adds ``out`` to the motor torque so the plant is held
        by ``ĝ``.
        """
        m, d = self.model, self.data
        self._q[:] = self._plant_q
        self._dq[:] = self._plant_dq
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_passive(m, d)
        return np.subtract(self._g_model, self._plant_g, out=out)

    def external_torque_into(self, out: FloatArray) -> FloatArray:
        """After the step that :meth:`gravity_error_into` prepared, write ``τ̂_ext`` (N·m, ``(7,)``)."""
        self._ddq[:] = self._plant_ddq
        mujoco.mj_rne(self.model, self.data, 1, self._rne)
        np.multiply(self._armature, self._ddq_arm, out=out)
        out += self._rne_arm
        out -= self._damper
        out -= self._plant_act
        out -= self._plant_g
        return out
