"""Seed 5.3–5.4: opening a car socket's lid (``lid``) and rocking a smoke detector's battery loose
(``rocking``), over packaged and randomised exemplars at random poses.

The workcell, the vision error and the device reach check are
:mod:`tactile_skills.experiments.workcell`'s. Grading reads the simulator's ground truth (hinge
angle and latch, battery contacts); a verdict of success the truth does not confirm counts as
a *false success*.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.parallel import parallel_map
from tactile_skills.experiments.profiles import SENSING_HELP, sensing_option
from tactile_skills.experiments.workcell import (
    DEVICE,
    MAX_RUN_S,
    NOISE_HELP,
    PEG_TOOL,
    VisionNoise,
    check_device_reach,
    estimate_frame,
    int_option,
    mean_std,
    noise_option,
    placed,
    workcell,
)
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.log.plots import save
from tactile_skills.log.report import Comparison
from tactile_skills.robot.sensing import SensorConfig
from tactile_skills.sim.devices import (
    DeviceFixture,
    SmokeDetector,
    SmokeDetectorDevice,
    SocketLid,
    SocketLidDevice,
    load_exemplar,
)
from tactile_skills.sim.devices.base import device_file, nominal_fixture
from tactile_skills.sim.devices.generator import generate_exemplars
from tactile_skills.skills.lid import LidOpening, LidResult, LidTarget
from tactile_skills.skills.rocking import Rocking, RockResult, RockTarget


@dataclass(frozen=True)
class DeviceTrial:
    """One lid-opening or rocking run.

    Attributes:
        task: ``lid`` (a ``socket_lid`` device) or ``rocking`` (a ``smoke_detector``).
        fixture: the device, already placed.
        label: its name in the results.
        noise: the vision error.
        seed: seed of the vision error and the sensor noise.
        log: write the tick log there (MCAP), or ``None``.
        sensors: the robot's force-sensing profile (``None``: the scene default).
    """

    task: str
    fixture: DeviceFixture
    label: str
    noise: VisionNoise
    seed: int
    log: str | None = None
    sensors: SensorConfig | None = None


@dataclass
class DeviceOutcome:
    """A graded lid or rocking run; ``trace`` holds t (s), then the skill's signals, then the
    truth sample (hinge angle in rad, or battery displacement in m), at 100 Hz."""

    task: str
    label: str
    status: str
    success: bool
    verdict: bool
    duration_s: float | None
    truth: dict[str, Any]
    skill: dict[str, Any]
    trace: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def false_success(self) -> bool:
        return self.verdict and not self.success

    def summary(self) -> dict[str, Any]:
        return {"device": self.label, "status": self.status, "success": self.success, "verdict": self.verdict,
                "false_success": self.false_success, "duration_s": self.duration_s, **self.truth, **self.skill}


def run_device_trial(trial: DeviceTrial) -> DeviceOutcome:
    """Run and grade one lid or rocking run (module level for worker processes).

    Lid: the latch released and the lid swung open ≥ :data:`LID_OPEN_DEG` (truth). Rocking:
    both spring contacts gone (``battery_free``)."""
    rng = np.random.default_rng(trial.seed)
    fx = trial.fixture
    robot, device = workcell(fx, PEG_TOOL, trial.seed, trial.sensors)
    frame = estimate_frame(fx, trial.noise, rng)
    skill: LidOpening | Rocking
    if isinstance(fx, SocketLid) and isinstance(device, SocketLidDevice):
        lid = nominal_fixture(fx)
        assert isinstance(lid, SocketLid)
        skill = LidOpening(LidTarget(frame, lid.tab_point, lid.tab_length, lid.hinge), dt=robot.dt)
        probe = device.hinge_angle
    elif isinstance(fx, SmokeDetector) and isinstance(device, SmokeDetectorDevice):
        nd = nominal_fixture(fx)
        assert isinstance(nd, SmokeDetector)
        skill = Rocking(RockTarget(frame, nd.battery_centre, nd.battery_diameter / 2, nd.battery_length), dt=robot.dt)
        probe = device.battery_displacement
    else:
        raise ConfigError(f"{trial.label}: task {trial.task!r} needs a socket_lid or smoke_detector device")
    rows: list[list[float]] = []

    def sample(state: Any) -> None:
        if round(state.t * 1000) % 10 == 0:
            rows.append([state.t, *skill.signals, probe()])

    run = loop.run(robot, skill, CartesianImpedance(), max_duration=MAX_RUN_S, record=trial.log is not None,
                   on_tick=sample, metadata={"device": trial.label})
    if trial.log and run.recording is not None:
        run.recording.write_mcap(trial.log)
    result = run.skill_result
    assert result is None or isinstance(result, LidResult | RockResult)
    trace = np.array(rows)
    status = run.status if run.stop_reason is None else f"{run.status}: {run.stop_reason}"
    if isinstance(device, SocketLidDevice):
        angle = float(trace[:, -1].max()) if trace.size else 0.0
        truth: dict[str, Any] = {"latch_released": device.all_released(), "max_hinge_angle_deg": math.degrees(angle)}
        success = device.all_released() and math.degrees(angle) >= LID_OPEN_DEG
    else:
        assert isinstance(device, SmokeDetectorDevice)
        truth = {"battery_free": device.battery_free(), "contacts_released": device.released(),
                 "damage": device.damage(), "battery_displacement_mm": 1000 * device.battery_displacement()}
        success = device.battery_free()
    skill_info = {} if result is None else {k: v for k, v in vars(result).items() if k not in ("success",)}
    return DeviceOutcome(trial.task, trial.label, status, success, bool(result is not None and result.success),
                         result.duration_s if result is not None else None, truth, skill_info, trace)


#: Opening of the lid (deg) that, with its latch released, counts as opened.
LID_OPEN_DEG = 30.0
#: Per task: the packaged device type and the yaw it is presented at (deg).
TASK_DEVICES = {"lid": ("car_socket", -90.0), "rocking": ("smoke_detector", 0.0)}


def device_trials(ctx: ExperimentContext, task: str, noise: VisionNoise) -> list[DeviceTrial]:
    """The packaged exemplars and --set count=N (default 20, quick 1) randomised ones, placed."""
    kind, yaw = TASK_DEVICES[task]
    count = int_option(ctx, "count", 1 if ctx.quick else 20)
    packaged = (1,) if ctx.quick else range(1, len(device_file(kind).exemplars) + 1)
    fixtures = [(f"{kind}#{i}", load_exemplar(kind, i, name=DEVICE)) for i in packaged]
    fixtures += [(f"{kind}~{i}", f) for i, f in enumerate(generate_exemplars(kind, count, ctx.seed, name=DEVICE))]
    rng = np.random.default_rng(ctx.seed)
    sensors = sensing_option(ctx)
    return [DeviceTrial(task, placed(f, rng, yaw), label, noise, seed=ctx.seed * 7919 + i, sensors=sensors,
                        log=str(ctx.path(f"logs/{label}.mcap")) if i == 0 else None)
            for i, (label, f) in enumerate(fixtures)]


def device_stats(outcomes: Sequence[DeviceOutcome], randomised: bool = False) -> dict[str, Any]:
    runs = [o for o in outcomes if "~" in o.label] if randomised else list(outcomes)
    return {
        "runs": len(runs),
        "success_rate": float(np.mean([o.success for o in runs])) if runs else None,
        "false_success_rate": float(np.mean([o.false_success for o in runs])) if runs else None,
        "duration_s": mean_std([o.duration_s for o in runs if o.success and o.duration_s is not None]),
        "peak_force_n": mean_std([float(o.skill["peak_force"]) for o in runs if "peak_force" in o.skill]),
    }


def device_figure(outcomes: Sequence[DeviceOutcome], columns: tuple[str, ...], truth: str, scale: float,
                  path: Path, title: str) -> Path:
    """The skill's force signals and the truth sample of the first few runs against time."""
    shown = [o for o in outcomes if o.trace.size][:4]
    fig, axes = plt.subplots(2, len(shown), figsize=(4.2 * len(shown), 5.2), squeeze=False, sharex="col")
    for k, o in enumerate(shown):
        t = o.trace[:, 0] - o.trace[0, 0]
        for i, name in enumerate(columns):
            axes[0, k].plot(t, o.trace[:, 1 + i], lw=0.9, label=name)
        axes[0, k].set_title(f"{o.label}: {'success' if o.success else 'failure'}", fontsize=9)
        axes[0, k].set_ylabel("N")
        axes[0, k].legend(fontsize=7)
        axes[1, k].plot(t, scale * o.trace[:, -1], lw=1.0, color="k")
        axes[1, k].set_ylabel(truth)
        axes[1, k].set_xlabel("t (s)")
        for ax in axes[:, k]:
            ax.grid(alpha=0.3)
    fig.suptitle(title)
    return save(fig, path)


def _device_experiment(ctx: ExperimentContext, task: str) -> tuple[list[DeviceOutcome], dict[str, Any]]:
    noise = noise_option(ctx)
    trials = device_trials(ctx, task, noise)
    check_device_reach([(t.label, t.fixture) for t in trials], PEG_TOOL)
    ctx.progress(f"{task} runs", 0.1)
    outcomes = parallel_map(run_device_trial, trials)
    metrics = {**device_stats(outcomes), "randomised": device_stats(outcomes, randomised=True),
               "noise": noise.model_dump(), "trials": [o.summary() for o in outcomes]}
    return outcomes, metrics


def _rate_row(name: str, m: dict[str, Any], seed: str) -> Comparison:
    d = m["duration_s"]
    ours = (f"{100 * (m['success_rate'] or 0):.0f} % of {m['runs']}, false successes "
            f"{100 * (m['false_success_rate'] or 0):.0f} %"
            + (f", {d['mean']:.1f} ± {d['std']:.1f} s" if d["mean"] is not None else ""))
    return Comparison(name, ours, seed, "target ≥ 95 % over 20 randomised exemplars")


@experiment("lid", "Opening a car socket's lid by levering with a peg", "seed 5.4, Fig. 6",
            options={"sensing": SENSING_HELP, "count": "randomised exemplars (default 20, --quick 1)",
                     "noise": NOISE_HELP})
def lid(ctx: ExperimentContext) -> ExperimentOutput:
    """The packaged car-socket exemplars and --set count=N (default 20) randomised ones: the peg
    starts without contact, establishes it under force control, stops force control when the
    contact is lost and restarts it when it is sensed again, and levers the lid's tab up with
    growing force impulses until the latch gives way; then it swings the lid open. Graded by the
    latch and the lid's hinge angle (≥ 30°)."""
    outcomes, metrics = _device_experiment(ctx, "lid")
    figures = [device_figure(outcomes, ("F_n", "F_d"), "hinge angle (deg)", 180.0 / math.pi,
                             ctx.path("lid_forces.png"), "seed 5.4: contact force, desired force, lid angle")]
    comparisons = [_rate_row("lid opened (all)", metrics, "lid opened (qualitative)"),
                   _rate_row("lid opened (randomised)", metrics["randomised"], "—")]
    notes = ["The peg lies 20° below horizontal under the tab; force control is velocity-resolved "
             "(A.7 eq. (27)–(28)) along the socket axis with the growing periodic force pattern of A.7 eq. (26). "
             "Sockets are presented with their tab pointing along the robot's −y (yaw −90° ± 20°): with the tab toward "
             "the robot the wrist runs into joint 6's limit, away from it the arm is stretched and cannot track."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)


@experiment("rocking", "Removing a smoke detector's battery by rocking it loose", "seed 5.3, Fig. 5",
            options={"sensing": SENSING_HELP, "count": "randomised exemplars (default 20, --quick 1)",
                     "noise": NOISE_HELP})
def rocking(ctx: ExperimentContext) -> ExperimentOutput:
    """The packaged smoke-detector exemplars and --set count=N (default 20) randomised ones: the
    peg pushes the battery back and forth at its axis' height with impulses growing by 3 N, and
    stops when a push meets no opposing force at the middle and at both ends. Graded by the
    battery's spring contacts (both released)."""
    outcomes, metrics = _device_experiment(ctx, "rocking")
    figures = [device_figure(outcomes, ("F_n", "F_cmd"), "battery displacement (mm)", 1000.0,
                             ctx.path("rocking_forces.png"), "seed 5.3: measured and commanded push, battery")]
    comparisons = [_rate_row("battery freed (all)", metrics, "battery removed (qualitative)"),
                   _rate_row("battery freed (randomised)", metrics["randomised"], "—")]
    notes = ["The spring contacts are point (ball-joint) constraints: a battery held by one contact swings freely "
             "about it, so freedom at the middle is confirmed by pushes at both ends (at the held end the push "
             "loads the last contact directly)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)
