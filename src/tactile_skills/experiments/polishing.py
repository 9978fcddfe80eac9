"""Seed A.1 Experiments I–III: polishing taught by physical interaction, and contact loss.

Every run is :class:`~tactile_skills.skills.polishing.PolishingSkill` (Algorithm 1: P1 → P2 → P3)
under :class:`~tactile_skills.control.ufic.UnifiedForceImpedance` with the energy stiffness
shaping of A.1 eq. (19)–(23). A simulated person (:class:`~tactile_skills.sim.human.SimulatedHand`,
a 1000 N/m hand holding the robot's flange) moves along their own path; the robot feels them
only as an external force. Simulator truth (the person's path, the plate height, the contact
force) is used only to grade.

Deviations from the seed's printed numbers, measured (notes of each report):

* ``S_max`` is the seed's value × 10⁻² (14 J → 0.14 J, 2 J → 0.02 J). The energy a person must
  store to exceed ``S_max`` is ``F x̃ / 2``: 14 J needs e.g. 60 N over 0.47 m — beyond a hand on a
  Panda (a 117 N push at the flange saturated the wrist torques here and stopped the run) — and
  then ``ρ_imp`` only sags where ``S`` stays near ``S_max`` instead of dropping to 0 as the seed
  reports. The scaled values stay above the energy the robot stores on its own (autonomous
  polishing ≤ 6 mJ, free circle ≤ 20 mJ) and are exceeded by a 10–20 N push.
  ``--set s_max=14`` runs the printed value.
* ``h = 2.5 N`` instead of 2.5 (:func:`~tactile_skills.motion.teaching.kernel_width`); ``--set h=2.5``.
* the AFO gate on the coupling only (:mod:`~tactile_skills.motion.teaching`); ``--set afo_gate=printed``.
* force control along the normal is the seed's constant force policy ``f_d`` plus a slow integral
  (``K_p = 0``, ``K_i = 1 /s`` on z only): the simulated sliding contact hops at ~60 Hz (see the
  Exp. III notes), which a proportional force feedback turns into 20 N steps per tick.

**Energy bound respected** (results key ``energy_bound_respected``). Eq. (20)–(22) lower the
stiffness whenever ``h ρ_imp + ρ_min < 0``, i.e. whenever ``S`` exceeds
``S_bound = S_max (1 + ρ_min / ρ_imp)`` — ``S_max (1 + ρ_min)`` for a stiff robot, growing by the
allowance of ``ρ_min`` (the term that lets a loose robot re-stiffen) as the stiffness is shed;
eq. (23) calls the robot "fully loose" while ``S > S_max``. So ``S`` may exceed ``S_max`` only
while the stiffness is being shed or has been shed to the floor where ``h ρ_imp + ρ_min = 0``.
The bound is respected when, over the whole run, (a) ``ρ_imp`` falls on every tick ``S`` is
above ``S_bound`` (or is already 0) — the controller obeys the rule; a robot without shaping, or
with a stiffness that ignores ``S``, fails here — and (b) ``S < S_max`` from :data:`TRANSIENT_S`
after the person let go: the excursion was transient and the robot is autonomous within its
bound again. While the robot is loose, ``S`` may stay above ``S_max``: what remains is the
kinetic energy of the velocity error the person imposes, on which no stiffness acts. Reported
with the verdict: ``max_s_j``, ``time_above_s_max_s``, the largest ``S`` while stiff
(``ρ_imp ≥`` :data:`STIFF`) and the longest time a stiff robot stayed above ``S_bound`` — how
promptly it yielded, which by eq. (20)–(22) takes longer the smaller the excess.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import mujoco
import numpy as np

from tactile_skills import loop
from tactile_skills.control.force import ForcePIDConfig
from tactile_skills.control.shaping import ForceShapingConfig, ImpedanceShapingConfig
from tactile_skills.control.ufic import UFICConfig, UnifiedForceImpedance
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.log.plots import save, shade_phases
from tactile_skills.log.recorder import Recorder, Recording
from tactile_skills.log.report import Comparison
from tactile_skills.motion.interpolation import min_jerk
from tactile_skills.motion.teaching import closed_curve_dmp
from tactile_skills.robot.safety import SafetyLayer, SafetyLimits
from tactile_skills.sim.human import SimulatedHand
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.scene import Scene, SceneConfig
from tactile_skills.sim.surfaces import MovingPlate, PlateMotion
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.polishing import PolishingConfig, PolishingResult, PolishingSkill

TWO_PI = 2.0 * math.pi
#: Scale of the seed's S_max values (module docstring).
S_MAX_SCALE = 1e-2
#: Time after the release from which S must stay below S_max (s).
TRANSIENT_S = 1.0
#: ρ_imp from which the robot counts as stiff in the reported statistics.
STIFF = 0.9
#: The person (:class:`GrippingHand`): a firm grip, about critically damped on the arm's ~3 kg.
HAND_STIFFNESS = 1000.0
HAND_DAMPING = 80.0
HAND_MAX_FORCE = 80.0
#: Free motion (Exp. I): K_max, circle centre/radius/height, start frequency.
FREE_STIFFNESS = (1000.0, 1000.0, 1000.0, 150.0, 150.0, 150.0)
FREE_CENTER = (0.45, 0.0)
FREE_RADIUS = 0.1
FREE_HEIGHT = 0.35
#: Polishing (Exp. II, III): stiff in the plane, soft along the force axis (A.1 eq. (9) geometry).
POLISH_STIFFNESS = (3000.0, 3000.0, 100.0, 150.0, 150.0, 150.0)
POLISH_CENTER = (0.5, 0.0)
POLISH_RADIUS = 0.05
SURFACE_HEIGHT = 0.15
FRICTION = 0.3
F_D = 5.0
DELTA_FRC = 0.002
#: Window of the truth contact-force mean that grades "contact restored" (s).
RESTORED_WINDOW = 0.5
#: The seed's constant force policy plus a slow integral along z only (module docstring).
POLISH_PID = ForcePIDConfig(kp=(0.0,) * 6, ki=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
                            integral_limit=(0.5, 0.5, 0.5, 0.5, 0.5, 0.5))


def hz(omega: float) -> float:
    return omega / TWO_PI


# --------------------------------------------------------------------------------------------
# the person


@dataclass(frozen=True)
class PersonMotion:
    """The person's hand traces an ellipse about ``center`` (m, in O's xy) at a changing rate.

    ``keys`` are ``(t, rate, a, b)``: time since the grab (s), angular rate (rad/s) and the
    semi-axes along x and y (m), interpolated linearly between keys and held after the last.
    The hand starts at the phase of the grasp point on the first ellipse and stays at its height.
    """

    center: tuple[float, float]
    keys: tuple[tuple[float, float, float, float], ...]

    def _column(self, i: int) -> FloatArray:
        return np.array([k[i] for k in self.keys])

    def rate(self, t: float) -> float:
        return float(np.interp(t, self._column(0), self._column(1)))

    def axes(self, t: float) -> tuple[float, float]:
        times = self._column(0)
        return float(np.interp(t, times, self._column(2))), float(np.interp(t, times, self._column(3)))

    def phase_advance(self, t: float) -> float:
        """``∫₀ᵗ rate`` (rad) of the piecewise-linear rate."""
        if t <= 0.0:
            return 0.0
        times, rates = self._column(0), self._column(1)
        grid = np.r_[0.0, times[(times > 0.0) & (times < t)], t]
        values: FloatArray = np.asarray(np.interp(grid, times, rates))
        return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(grid)))

    def path(self) -> Callable[[float, FloatArray], FloatArray]:
        """A :data:`~tactile_skills.sim.human.HandPath` of this motion."""
        c = np.array(self.center)
        a0, b0 = self.axes(0.0)
        start: dict[str, float] = {}

        def hand(t: float, grasp: FloatArray) -> FloatArray:
            if not start:
                start["phase"] = math.atan2((grasp[1] - c[1]) / b0, (grasp[0] - c[0]) / a0)
                start["z"] = float(grasp[2])
            a, b = self.axes(t)
            phase = start["phase"] + self.phase_advance(t)
            return np.array([c[0] + a * math.cos(phase), c[1] + b * math.sin(phase), start["z"]])

        return hand

    def final_path(self, n: int = 720) -> FloatArray:
        """The ellipse of the last key, ``(n, 2)`` (m)."""
        _, _, a, b = self.keys[-1]
        th = np.linspace(0.0, TWO_PI, n, endpoint=False)
        return np.c_[self.center[0] + a * np.cos(th), self.center[1] + b * np.sin(th)]


class GrippingHand(SimulatedHand):
    """A :class:`~tactile_skills.sim.human.SimulatedHand` that moves with its grip and lets go gradually.

    Three refinements of the hand model, all sim-side physics: the damping acts on the velocity
    of the tool *relative to the hand*, ``F = K_h (p_hand − p) + D_h (ṗ_hand − ṗ)`` (a person's
    arm damps the difference, it does not drag the tool at their own pace); while held, a
    rotational spring-damper ``τ = k_r θ − d_r ω`` (``θ`` the rotation back to the orientation at
    the grasp, ``ω`` the body's angular velocity, both in ``O``) keeps the tool's orientation — a
    person guiding a polishing disc keeps it flat, where a robot made fully compliant by stiffness
    shaping (``K_C = ρ_imp K_max`` on all six axes) would let it tip over; and over the last
    ``letting_go`` s before ``t_release`` force and torque fade out (minimum jerk), as a person
    relaxes their grip rather than snatching the hand away.
    """

    def __init__(self, *args: Any, grip_stiffness: float = 20.0, grip_damping: float = 1.0,
                 letting_go: float = 1.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.grip_stiffness = grip_stiffness
        self.grip_damping = grip_damping
        self.letting_go = letting_go
        self._quat0: FloatArray | None = None
        self._hand_prev = np.full(3, np.nan)
        self._rot = np.zeros(3)
        self._vel = np.zeros(6)

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        super().before_step(model, data)
        if not self.t_grab <= data.time < self.t_release:
            self._hand_prev[:] = np.nan
            return
        if np.all(np.isfinite(self._hand_prev)):
            follow = self.damping / model.opt.timestep * (self.hand - self._hand_prev)
            self.force += follow
            data.xfrc_applied[self.body, :3] += follow
            data.xfrc_applied[self.body, 3:] += np.cross(data.site_xpos[self.site] - data.xipos[self.body], follow)
        self._hand_prev[:] = self.hand
        quat = data.xquat[self.body]
        if self._quat0 is None:
            self._quat0 = quat.copy()
        mujoco.mju_subQuat(self._rot, self._quat0, quat)
        R = data.xmat[self.body].reshape(3, 3)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, self.body, self._vel, 0)
        data.xfrc_applied[self.body, 3:] += self.grip_stiffness * (R @ self._rot) - self.grip_damping * self._vel[:3]
        grip = 1.0 - min_jerk((data.time - (self.t_release - self.letting_go)) / self.letting_go)[0]
        data.xfrc_applied[self.body] *= grip
        self.force *= grip


# --------------------------------------------------------------------------------------------
# grading


def energy_bound(t: FloatArray, energy: FloatArray, rho_imp: FloatArray, s_max: float, rho_min: float,
                 t_release: float | None) -> dict[str, Any]:
    """The ``energy bound respected`` verdict of the module docstring, with its evidence.

    ``energy`` is the logged ``S`` (J), ``rho_imp`` the logged ``ρ_imp`` and ``t_release`` when
    the person let go (None: nobody interacted).
    """
    rho_prev = np.r_[rho_imp[0], rho_imp[:-1]]  # the ρ_imp the tick's S and step started from
    bound = s_max * (1.0 + rho_min / np.maximum(rho_prev, 1e-9))
    above = energy > bound * (1.0 + 1e-6)
    falls = (rho_imp < rho_prev) | (rho_prev <= 0.0)
    rule_kept = bool(np.all(falls[above]))
    stiff_above = above & (rho_prev >= STIFF)
    edges = np.flatnonzero(np.diff(np.r_[0, stiff_above.astype(int), 0]))
    lengths = [float(t[min(e, len(t) - 1)] - t[s]) for s, e in zip(edges[::2], edges[1::2], strict=True)]
    longest = max(lengths, default=0.0)
    after = t >= (t_release if t_release is not None else math.inf) + TRANSIENT_S
    settled = bool(np.all(energy[after] < s_max))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return {
        "respected": bool(rule_kept and settled),
        "s_max_j": s_max,
        "max_s_j": float(energy.max()),
        "max_s_while_stiff_j": float(energy[rho_imp >= STIFF].max()) if np.any(rho_imp >= STIFF) else None,
        "time_above_s_max_s": float(np.sum(energy > s_max) * dt),
        "stiffness_falls_above_bound": rule_kept,
        "longest_stiff_excursion_s": longest,
        "below_s_max_after_release": settled,
    }


def motion_frequency(t: FloatArray, x: FloatArray) -> float:
    """Mean frequency (rad/s) of a periodic signal from its upward mean crossings (NaN if < 2)."""
    v = x - x.mean()
    k = np.flatnonzero((v[:-1] < 0.0) & (v[1:] >= 0.0))
    if k.size < 2:
        return math.nan
    crossings = t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])
    return TWO_PI / float(np.mean(np.diff(crossings)))


def _nearest(a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from each point of ``a`` ``(n, 2)`` to the nearest point of ``b`` ``(m, 2)``."""
    out = np.empty(len(a))
    for i in range(0, len(a), 512):
        d = a[i:i + 512, None, :] - b[None, :, :]
        out[i:i + 512] = np.sqrt((d * d).sum(axis=2).min(axis=1))
    return out


def path_distance(reproduced: FloatArray, taught: FloatArray) -> float:
    """Symmetric RMS nearest-point distance between two paths ``(n, 2)`` (m)."""
    d = np.r_[_nearest(reproduced, taught), _nearest(taught, reproduced)]
    return float(np.sqrt(np.mean(d * d)))


def path_size(path: FloatArray) -> float:
    """Largest extent of a path (m): the greatest distance between two of its points."""
    return float(np.sqrt(((path[:, None, :] - path[None, :, :]) ** 2).sum(axis=2).max()))


# --------------------------------------------------------------------------------------------
# runs


@dataclass
class Run:
    """One experiment run and what its grading needs."""

    recording: Recording
    result: PolishingResult | None
    status: str
    detail: str
    wall_s: float
    hand_force: FloatArray
    hand_pos: FloatArray


def _controller(s_max: float, contact: bool) -> UnifiedForceImpedance:
    shaping = ImpedanceShapingConfig(form="energy", s_max=s_max, guard=False)
    if not contact:
        return UnifiedForceImpedance(UFICConfig(force=None, impedance_shaping=shaping), name="ufic_energy")
    return UnifiedForceImpedance(UFICConfig(force=POLISH_PID, impedance_shaping=shaping,
                                            force_shaping=ForceShapingConfig(form="deviation", delta_frc=DELTA_FRC),
                                            task_frame="reference"), name="ufic_energy")


def _scene(fixtures: list[dict[str, Any]]) -> Scene:
    return Scene.from_config(SceneConfig.model_validate({
        "robot": {"tool": {"type": "polishing_disc", "friction": FRICTION}}, "fixtures": fixtures}))


def _circle(center: tuple[float, float], radius: float, Omega: float, h: float | None) -> Any:
    th = np.linspace(0.0, TWO_PI, 240, endpoint=False)
    return closed_curve_dmp(np.c_[center[0] + radius * np.cos(th), center[1] + radius * np.sin(th)], Omega, h=h)


def _run(ctx: ExperimentContext, robot: MujocoRobot, skill: PolishingSkill, controller: UnifiedForceImpedance,
         name: str, max_duration: float, hand: SimulatedHand | None = None) -> Run:
    recorder = Recorder(controller.signal_names, skill.signal_names)
    recorder.add_probe("tool_contact", ("fx", "fy", "fz"), ContactForceProbe(robot, ["tool"]))
    forces: list[float] = []
    hands: list[FloatArray] = []

    def on_tick(_: Any) -> None:
        if hand is not None:
            forces.append(float(np.linalg.norm(hand.force)))
            hands.append(hand.hand.copy())

    ctx.film(robot)
    result = loop.run(robot, skill, controller, max_duration=max_duration, safety=SafetyLayer(SafetyLimits()),
                      recorder=recorder, on_tick=on_tick, metadata={"experiment": name, "seed": str(ctx.seed)})
    rec = result.recording
    assert rec is not None
    ctx.save_log(rec, name)
    n = len(rec.t)
    hand_force = np.zeros(n)
    hand_pos = np.full((n, 3), np.nan)
    k = min(n, len(forces))
    if k:
        hand_force[:k] = forces[:k]
        hand_pos[:k] = hands[:k]
    return Run(rec, result.skill_result, result.status, result.detail, result.wall_time_s, hand_force, hand_pos)


def _person(robot: MujocoRobot, person: PersonMotion, body: str, site: str, t_grab: float,
            t_release: float) -> GrippingHand:
    """The person's hand on ``body`` at ``site`` from ``t_grab`` to ``t_release``, added to the robot."""
    hand = GrippingHand(robot.model, body, person.path(), t_grab, t_release, stiffness=HAND_STIFFNESS,
                        damping=HAND_DAMPING, max_force=HAND_MAX_FORCE, site=site)
    robot.add_mechanism(hand)
    return hand


def _summary(run: Run) -> dict[str, Any]:
    res = run.result
    return {"status": run.status, "detail": run.detail, "wall_time_s": round(run.wall_s, 2),
            "skill_success": bool(res.success) if res else False,
            "primitives": [(round(t, 3), p) for t, p in res.sequence.visits] if res else []}


#: Help texts of the polishing experiments' ``--set s_max=`` and ``--set h=`` options.
S_MAX_HELP = "the energy bound S_max in J (default: the seed's value scaled by 1e-2; see the notes)"
WIDTH_HELP = "kernel width h of the DMP basis functions (default 2.5 N; --set h=2.5 is the printed value)"


def _width(ctx: ExperimentContext) -> float | None:
    """The ``--set h=`` kernel width, or ``None`` for the default."""
    return ctx.float_option("h", 0.0) if ctx.has_option("h") else None


# --------------------------------------------------------------------------------------------
# Experiment I


@experiment("polishing-teach-free", "Teaching the speed of a free-motion circle (seed A.1 Experiment I)",
            "seed A.1 IV-A, V, Fig. 5; eq. (19)-(28)",
            options={"s_max": S_MAX_HELP, "h": WIDTH_HELP,
                     "afo_gate": "what the AFO gate 1 - ρ_imp acts on: coupling (default) or printed (eq. (24))",
                     "afo_coupling": "coupling gain of the adaptive frequency oscillator (default 50)"})
def polishing_teach_free(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot draws a circle (r = 0.1 m, 0.4 Hz) in free motion, autonomously (ρ_imp = 1,
    K_max = 1000 N/m). A person grabs the flange, slows the motion to 0.25 Hz, then speeds it up to
    0.5 Hz and lets go. The energy stiffness shaping (S_max = 0.14 J, see the module notes) makes
    the robot compliant while the person interacts, the AFO and RLS learn the person's motion gated
    by 1 − ρ_imp, and the robot continues at the taught speed. Graded: the learned Ω after the
    release against the person's last frequency, the frequency of the robot's motion, and the
    energy bound."""
    quick = ctx.quick
    s_max = ctx.float_option("s_max", 14.0 * S_MAX_SCALE)
    gate = ctx.option("afo_gate", "coupling")
    Omega0, slow, fast = TWO_PI * 0.4, TWO_PI * 0.25, TWO_PI * 0.5
    t_grab, ramp = 8.0, 3.0
    t_slow, t_fast, t_after = (8.0, 11.0, 10.0) if quick else (12.0, 20.0, 20.0)
    r = FREE_RADIUS
    keys = ((0.0, Omega0, r, r), (ramp, slow, r, r), (ramp + t_slow, slow, r, r), (2 * ramp + t_slow, fast, r, r))
    t_release = t_grab + 2 * ramp + t_slow + t_fast
    person = PersonMotion(FREE_CENTER, keys)
    robot = MujocoRobot(_scene([]), seed=ctx.seed)
    controller = _controller(s_max, contact=False)
    dmp = _circle(FREE_CENTER, FREE_RADIUS, Omega0, _width(ctx))
    p2_time = t_release + t_after - 3.0
    config = PolishingConfig(contact=False, duration=p2_time, stiffness=FREE_STIFFNESS, afo_gate=gate,
                             afo_coupling=ctx.float_option("afo_coupling", 50.0))
    skill = PolishingSkill(dmp, Omega0, FREE_HEIGHT, controller, config)
    ctx.progress("free-motion teaching", 0.1)
    hand = _person(robot, person, "hand", "flange", t_grab, t_release)
    run = _run(ctx, robot, skill, controller, "teach_free", t_release + t_after + 5.0, hand)
    rec = run.recording
    t = rec.t
    Omega = rec.signal("skill.Omega")
    rho = rec.signal("controller.rho_imp")
    S = rec.signal("controller.S")
    x = rec.signal("state.p")
    person_rate = np.array([person.rate(max(tt - t_grab, 0.0)) if tt >= t_grab else Omega0 for tt in t])
    window = (t >= t_release + 3.0) & (rec.phases == "P2")
    learned = float(Omega[window].mean()) if window.any() else math.nan
    moving = float(motion_frequency(t[window], x[window, 0])) if window.any() else math.nan
    bound = energy_bound(t, S, rho, s_max, controller.config.impedance_shaping.rho_min,  # type: ignore[union-attr]
                         t_release)
    metrics: dict[str, Any] = {
        "frequency_error": abs(learned - fast) / fast,
        "energy_bound_respected": bound["respected"],
        "energy": bound,
        "person_frequency_hz": hz(fast),
        "learned_frequency_hz": hz(learned),
        "robot_motion_frequency_hz": hz(moving),
        "motion_frequency_error": abs(moving - fast) / fast,
        "initial_frequency_hz": hz(Omega0),
        "rho_imp_min": float(rho.min()),
        "hand_force_max_n": float(run.hand_force.max()),
        "s_max_j": s_max,
        "afo_gate": gate,
        "run": _summary(run),
    }
    figures = [_figure_free(ctx.path("teach_free.png"), rec, person_rate, run.hand_pos, s_max, t_grab, t_release)]
    m = metrics
    comparisons = [
        Comparison("learned Ω after the person let go", f"{m['learned_frequency_hz']:.3f} Hz vs the person's "
                   f"{m['person_frequency_hz']:.3f} Hz ({100 * m['frequency_error']:.1f} %)",
                   "Ω adapted to the guided motion (Fig. 5b)", "target ≤ 5 %"),
        Comparison("robot's own motion after release", f"{m['robot_motion_frequency_hz']:.3f} Hz "
                   f"({100 * m['motion_frequency_error']:.1f} %)", "continues the taught motion"),
        Comparison("ρ_imp during the interaction", f"min {m['rho_imp_min']:.3f}", "falls from 1 to 0 (Fig. 5c)"),
        Comparison("energy bound", f"{'respected' if bound['respected'] else 'violated'}; max S "
                   f"{bound['max_s_j']:.3f} J, stiff above the bound for {bound['longest_stiff_excursion_s']:.2f} s",
                   "S_max = 14 J (Fig. 5a)", f"S_max = {s_max:g} J here (scaled, module docstring)"),
    ]
    notes = [*_common_notes(), f"The person's hand force peaked at {m['hand_force_max_n']:.1f} N."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


def _figure_free(path: Path, rec: Recording, person_rate: FloatArray, hand: FloatArray, s_max: float,
                 t_grab: float, t_release: float) -> Path:
    t = rec.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 9.5), sharex=True)
    ax[0].plot(t, rec.signal("controller.S"), lw=0.9, label="S")
    ax[0].axhline(s_max, color="r", ls="--", lw=0.8, label="S_max")
    ax[0].set_ylabel("S (J)")
    ax[1].plot(t, rec.signal("skill.Omega") / TWO_PI, label="Ω learned")
    ax[1].plot(t, person_rate / TWO_PI, ls="--", label="person's frequency")
    ax[1].set_ylabel("frequency (Hz)")
    ax[2].plot(t, rec.signal("controller.rho_imp"), label="ρ_imp")
    ax[2].set_ylabel("ρ_imp")
    ax[3].plot(t, rec.signal("reference.p_d")[:, 0], lw=0.9, label="x_d")
    ax[3].plot(t, rec.signal("state.p")[:, 0], lw=0.9, label="x")
    ax[3].plot(t, hand[:, 0], lw=0.7, ls=":", label="person's hand")
    ax[3].set_ylabel("x (m)")
    ax[3].set_xlabel("t (s)")
    _decorate(ax, rec, (t_grab, t_release))
    fig.suptitle("seed A.1 Fig. 5: free-motion teaching (grey: the person guides the robot)")
    return save(fig, path)


# --------------------------------------------------------------------------------------------
# Experiment II


@experiment("polishing-teach-contact", "Teaching the shape and speed of polishing in contact (seed A.1 Experiment II)",
            "seed A.1 IV-B, V, Fig. 6; Algorithm 1", options={"s_max": S_MAX_HELP, "h": WIDTH_HELP})
def polishing_teach_contact(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot runs Algorithm 1 on a table: P1 finds the surface, P2 polishes a circle
    (r = 0.05 m, 0.3 Hz) pressing f_d = 5 N. A person grabs the tool and guides it along an
    ellipse (0.08 × 0.035 m) at 0.45 Hz, then lets go; S_max = 0.02 J (module notes). The robot
    keeps polishing the taught motion, then P3 lifts off. Graded: the RMS distance between the path
    the robot polishes after the release and the person's path, relative to that path's size; the
    frequency; the energy bound; that contact was kept (ρ_frc = 1) while polishing."""
    quick = ctx.quick
    s_max = ctx.float_option("s_max", 2.0 * S_MAX_SCALE)
    Omega0, taught = TWO_PI * 0.3, TWO_PI * 0.45
    a, b = 0.08, 0.035
    t_grab = 12.0
    t_teach, t_after = (18.0, 12.0) if quick else (24.0, 20.0)
    person = PersonMotion(POLISH_CENTER, ((0.0, Omega0, POLISH_RADIUS, POLISH_RADIUS), (3.0, taught, a, b)))
    t_release = t_grab + t_teach
    table = {"type": "table", "name": "table", "pos": [0.5, 0.0, SURFACE_HEIGHT - 0.04], "size": [0.4, 0.5, 0.04],
             "friction": FRICTION}
    robot = MujocoRobot(_scene([table]), seed=ctx.seed)
    controller = _controller(s_max, contact=True)
    dmp = _circle(POLISH_CENTER, POLISH_RADIUS, Omega0, _width(ctx))
    p2_time = t_release + t_after - 5.5
    config = PolishingConfig(contact=True, f_d=F_D, duration=p2_time, stiffness=POLISH_STIFFNESS, approach_height=0.015)
    skill = PolishingSkill(dmp, Omega0, SURFACE_HEIGHT, controller, config)
    ctx.progress("polishing with teaching", 0.1)
    hand = _person(robot, person, "tool", "tcp", t_grab, t_release)
    run = _run(ctx, robot, skill, controller, "teach_contact", t_release + t_after + 10.0, hand)
    rec = run.recording
    t = rec.t
    p = rec.signal("state.p")
    rho = rec.signal("controller.rho_imp")
    S = rec.signal("controller.S")
    period = TWO_PI / taught
    window = (t >= t_release + 2 * period) & (rec.phases == "P2")
    taught_path = person.final_path()
    reproduced = p[window, :2][::5]
    last_taught = (t >= t_release - period) & (t < t_release)
    size = path_size(taught_path)
    shape = path_distance(reproduced, taught_path) if window.any() else math.nan
    shape_vs_demo = path_distance(reproduced, p[last_taught, :2][::5]) if window.any() else math.nan
    learned = float(rec.signal("skill.Omega")[window].mean()) if window.any() else math.nan
    bound = energy_bound(t, S, rho, s_max, controller.config.impedance_shaping.rho_min,  # type: ignore[union-attr]
                         t_release)
    in_p2 = rec.phases == "P2"
    autonomous = in_p2 & ((t < t_grab) | (t > t_release + 2 * period))
    metrics: dict[str, Any] = {
        "shape_error": shape / size,
        "energy_bound_respected": bound["respected"],
        "energy": bound,
        "shape_error_mm": 1000 * shape,
        "taught_path_size_m": size,
        "shape_error_vs_demonstration": shape_vs_demo / size,
        "frequency_error": abs(learned - taught) / taught,
        "learned_frequency_hz": hz(learned),
        "person_frequency_hz": hz(taught),
        "rho_imp_min": float(rho.min()),
        "rho_imp_min_autonomous": float(rho[autonomous].min()) if autonomous.any() else None,
        "contact_kept": bool(np.all(rec.signal("controller.rho_frc")[in_p2] >= 1.0)) if in_p2.any() else False,
        "contact_losses": run.result.contact_losses if run.result else None,
        "hand_force_max_n": float(run.hand_force.max()),
        "s_max_j": s_max,
        "kernel_width_h": float(dmp.h),
        "run": _summary(run),
    }
    figures = [_figure_contact(ctx.path("teach_contact.png"), rec, run.hand_pos, s_max, t_grab, t_release,
                               person, window)]
    m = metrics
    comparisons = [
        Comparison("shape error after teaching", f"{100 * m['shape_error']:.1f} % of the path size "
                   f"({m['shape_error_mm']:.1f} mm RMS)", "the person changes the shape (Fig. 6c, d)", "target ≤ 10 %"),
        Comparison("learned frequency", f"{m['learned_frequency_hz']:.3f} Hz vs {m['person_frequency_hz']:.3f} Hz "
                   f"({100 * m['frequency_error']:.1f} %)", "the person changes the frequency"),
        Comparison("energy bound", f"{'respected' if bound['respected'] else 'violated'}; max S "
                   f"{bound['max_s_j']:.3f} J", "S_max = 2 J (Fig. 6a)", f"S_max = {s_max:g} J here (scaled)"),
        Comparison("Algorithm 1", " → ".join(p for _, p in m["run"]["primitives"]) + (
            " → success" if m["run"]["skill_success"] else ""), "P1 → P2 (taught) → P3"),
    ]
    notes = [
        *_common_notes(),
        f"The person's hand force peaked at {m['hand_force_max_n']:.1f} N; ρ_imp reached {m['rho_imp_min']:.3f}.",
        f"Kernel width h = {m['kernel_width_h']:g} (--set h=2.5 for the printed value).",
    ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


def _figure_contact(path: Path, rec: Recording, hand: FloatArray, s_max: float, t_grab: float, t_release: float,
                    person: PersonMotion, window: np.ndarray) -> Path:
    t = rec.t
    p = rec.signal("state.p")
    pd = rec.signal("reference.p_d")
    fig = plt.figure(figsize=(12, 9))
    grid = fig.add_gridspec(4, 2, width_ratios=(2.2, 1.0))
    ax = [fig.add_subplot(grid[i, 0]) for i in range(4)]
    ax[0].plot(t, rec.signal("controller.S"), lw=0.8, label="S")
    ax[0].axhline(s_max, color="r", ls="--", lw=0.8, label="S_max")
    ax[0].set_ylabel("S (J)")
    ax[1].plot(t, rec.signal("controller.rho_imp"), label="ρ_imp")
    ax[1].plot(t, rec.signal("controller.rho_frc"), lw=0.8, label="ρ_frc")
    ax[1].set_ylabel("shaping")
    for k, (axis, label) in enumerate(((ax[2], "x"), (ax[3], "y"))):
        axis.plot(t, pd[:, k], lw=0.8, label=f"{label}_d")
        axis.plot(t, p[:, k], lw=0.8, label=label)
        axis.plot(t, hand[:, k], lw=0.7, ls=":", label="person's hand")
        axis.set_ylabel(f"{label} (m)")
    ax[3].set_xlabel("t (s)")
    _decorate(ax, rec, (t_grab, t_release))
    xy = fig.add_subplot(grid[:, 1])
    before = (rec.phases == "P2") & (t < t_grab)
    xy.plot(p[before, 0], p[before, 1], lw=0.8, label="polished before")
    taught = person.final_path()
    closed = np.vstack((taught, taught[:1]))
    xy.plot(closed[:, 0], closed[:, 1], "k--", lw=1.0, label="person's path")
    xy.plot(p[window, 0], p[window, 1], lw=0.8, label="polished after release")
    xy.set_aspect("equal")
    xy.set_xlabel("x (m)")
    xy.set_ylabel("y (m)")
    xy.legend(fontsize=7)
    xy.grid(alpha=0.3)
    fig.suptitle("seed A.1 Fig. 6: teaching in contact (grey: the person guides the robot)")
    return save(fig, path)


# --------------------------------------------------------------------------------------------
# Experiment III


@experiment("contact-loss", "Contact loss and restoration while polishing (seed A.1 Experiment III)",
            "seed A.1 IV-C, V, Fig. 7; eq. (9)", options={"s_max": S_MAX_HELP, "h": WIDTH_HELP})
def contact_loss(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot polishes a plate (f_d = 5 N, nobody interacts). The plate drops away by 15 mm
    within 0.3 s: the tool falls below its reference, force shaping ρ_frc (A.1 eq. (9),
    δ_frc = 2 mm) fades the force to zero, P2 hands over to P1 (Algorithm 1: ρ_frc < 1), which
    searches along the normal and restores contact at the new height; P2 resumes. The plate later
    rises back (the reference follows it up); the full run drops it twice. Graded: the largest
    per-tick step of the applied force f_frc,z, and that P2 and contact (5 N ± 1 N, truth, 0.5 s
    mean) returned after every drop."""
    quick = ctx.quick
    s_max = ctx.float_option("s_max", 2.0 * S_MAX_SCALE)
    drop, drop_time, rise_time = 0.015, 0.3, 1.0
    drops = [10.0] if quick else [10.0, 24.0]
    legs = [leg for t0 in drops for leg in ((t0, -drop, drop_time), (t0 + 8.0, drop, rise_time))]
    end = drops[-1] + 14.0
    plate_cfg = MovingPlate(name="plate", pos=(0.5, 0.0, SURFACE_HEIGHT - 0.02), size=(0.35, 0.35, 0.02),
                            friction=FRICTION)
    robot = MujocoRobot(_scene([plate_cfg.model_dump()]), seed=ctx.seed)
    motion = PlateMotion(robot.model, "plate", legs)
    robot.add_mechanism(motion)
    controller = _controller(s_max, contact=True)
    Omega0 = TWO_PI * 0.3
    dmp = _circle(POLISH_CENTER, POLISH_RADIUS, Omega0, _width(ctx))
    config = PolishingConfig(contact=True, f_d=F_D, duration=end - 6.0, stiffness=POLISH_STIFFNESS,
                             approach_height=0.015)
    skill = PolishingSkill(dmp, Omega0, SURFACE_HEIGHT, controller, config)
    ctx.progress("polishing a plate that drops away", 0.1)
    run = _run(ctx, robot, skill, controller, "contact_loss", end + 10.0)
    rec = run.recording
    t = rec.t
    dt = float(t[1] - t[0])
    f_frc = rec.signal("controller.f_frc_z")
    rho_frc = rec.signal("controller.rho_frc")
    rho_imp = rec.signal("controller.rho_imp")
    fz_true = rec.signal("truth.tool_contact.fz")
    k = max(round(0.05 / dt), 1)
    fz_mean = np.convolve(fz_true, np.ones(k) / k, mode="same")
    k_level = max(round(RESTORED_WINDOW / dt), 1)
    fz_level = np.convolve(fz_true, np.ones(k_level) / k_level, mode="same")
    phases = rec.phases
    first_p2 = np.flatnonzero(phases == "P2")
    start = int(first_p2[0]) if first_p2.size else len(t) - 1
    p3 = np.flatnonzero(phases == "P3")
    stop = int(p3[0]) if p3.size else len(t)
    steps = np.abs(np.diff(f_frc[start:stop]))
    polishing = (phases == "P2") & (t > t[start] + 1.0) & (t < drops[0])
    restored: list[dict[str, Any]] = []
    for t0 in drops:
        after = (t > t0) & (t < t0 + 8.0)
        back_p2 = after & (phases == "P2") & (t > t0 + drop_time)
        ok = back_p2 & (np.abs(fz_level - F_D) < 1.0)
        t_back = float(t[np.flatnonzero(ok)[0]] - t0) if ok.any() else None
        loss = after & (t < t0 + 3.0)
        restored.append({"drop_at_s": t0, "restored_after_s": t_back,
                         "rho_frc_min": float(rho_frc[loss].min()),
                         "applied_force_min_n": float(np.abs(f_frc[loss]).min()),
                         "went_to_p1": bool(np.any(after & (phases == "P1")))})
    bound = energy_bound(t, rec.signal("controller.S"), rho_imp, s_max,
                         controller.config.impedance_shaping.rho_min, None)  # type: ignore[union-attr]
    metrics: dict[str, Any] = {
        "max_force_step_n": float(steps.max()) if steps.size else math.nan,
        "contact_restored": bool(all(r["restored_after_s"] is not None and r["went_to_p1"] for r in restored)),
        "drops": restored,
        "rho_imp_min": float(rho_imp[start:stop].min()) if stop > start else None,
        "energy_bound_respected": bound["respected"],
        "energy": bound,
        "truth_contact_step_max_n": float(np.abs(np.diff(fz_true[start:stop])).max()) if stop > start + 1 else None,
        "truth_contact_step_max_50ms_mean_n": float(np.abs(np.diff(fz_mean[start:stop])).max())
        if stop > start + 1 else None,
        "truth_contact_zero_fraction_polishing": float(np.mean(fz_true[start:stop] < 0.1)) if stop > start else None,
        "contact_force_mean_n": float(fz_true[polishing].mean()) if polishing.any() else None,
        "estimated_force_mean_n": float(rec.signal("state.wrench_ext_O")[polishing, 2].mean())
        if polishing.any() else None,
        "contact_losses": run.result.contact_losses if run.result else None,
        "run": _summary(run),
    }
    heights = np.array([SURFACE_HEIGHT + motion.offset_at(tt) for tt in t])
    figures = [_figure_loss(ctx.path("contact_loss.png"), rec, fz_mean, heights)]
    m = metrics
    worst = max((r["rho_frc_min"] for r in restored), default=math.nan)
    comparisons = [
        Comparison("largest step of f_frc,z per tick", f"{m['max_force_step_n']:.3f} N",
                   "smooth 5 N → 0 N → 5 N (Fig. 7b)", "target ≤ 0.5 N"),
        Comparison("ρ_frc during the loss", f"min {worst:.3f}", "1 → 0 → 1 (Fig. 7a)"),
        Comparison("contact restored", ", ".join(f"{r['restored_after_s']:.2f} s after the drop"
                                                 if r["restored_after_s"] is not None else "no" for r in restored),
                   "restored automatically"),
        Comparison("ρ_imp while polishing", f"min {m['rho_imp_min']:.3f}", "1 (autonomous)"),
    ]
    notes = [
        *_common_notes(),
        "The truth contact force of the sliding disc hops at about 60 Hz in this simulation (zero on "
        f"{100 * (m['truth_contact_zero_fraction_polishing'] or 0):.0f} % of the polishing ticks; "
        f"per-tick steps up to {m['truth_contact_step_max_n']:.1f} N). It does so with any friction > 0, "
        "with the arm passive and a lateral push, for every solver setting tried; a static press is "
        "steady. The grading therefore uses the controller's applied force f_frc,z (the seed's Fig. 7b "
        "signal) and a 50 ms mean of the truth force.",
    ]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


def _figure_loss(path: Path, rec: Recording, fz_mean: FloatArray, heights: FloatArray) -> Path:
    t = rec.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 9.5), sharex=True)
    ax[0].plot(t, rec.signal("controller.rho_imp"), label="ρ_imp")
    ax[0].plot(t, rec.signal("controller.rho_frc"), label="ρ_frc")
    ax[0].set_ylabel("shaping")
    ax[1].plot(t, -rec.signal("controller.f_frc_z"), label="applied force −f_frc,z")
    ax[1].plot(t, fz_mean, lw=0.8, label="contact force (truth, 50 ms mean)")
    ax[1].set_ylabel("force (N)")
    ax[2].plot(t, rec.signal("reference.p_d")[:, 2], label="z_d")
    ax[2].plot(t, rec.signal("state.p")[:, 2], label="z")
    ax[2].plot(t, heights, "k:", lw=0.8, label="plate top (truth)")
    ax[2].set_ylabel("z (m)")
    ax[3].plot(t, rec.signal("reference.p_d")[:, 0], lw=0.8, label="x_d")
    ax[3].plot(t, rec.signal("state.p")[:, 0], lw=0.8, label="x")
    ax[3].set_ylabel("x (m)")
    ax[3].set_xlabel("t (s)")
    _decorate(ax, rec, None)
    fig.suptitle("seed A.1 Fig. 7: contact loss and restoration")
    return save(fig, path)


def _decorate(axes: Any, rec: Recording, held: tuple[float, float] | None) -> None:
    """Phase shading, the person's interaction (grey), legend and grid on every axis."""
    for a in axes:
        shade_phases(a, rec.t, rec.phases)
        if held is not None:
            a.axvspan(held[0], held[1], color="0.5", alpha=0.12)
        a.legend(fontsize=7, loc="upper right")
        a.grid(alpha=0.3)


def _common_notes() -> list[str]:
    return [
        "S_max is the seed's value × 1e-2: with the printed joules a person must store F·x̃/2 = 14 J (e.g. "
        "60 N over 0.47 m), beyond what a hand can do to a Panda; see the module docstring "
        "(--set s_max=... overrides).",
        "Energy bound respected: ρ_imp falls on every tick S > S_max (1 + ρ_min/ρ_imp) (the level above which "
        f"eq. (20)-(22) lower the stiffness), and S < S_max from {TRANSIENT_S:g} s after the person let go; "
        "while the robot is loose S may stay above S_max (the kinetic energy of the velocity error the person "
        "imposes).",
    ]
