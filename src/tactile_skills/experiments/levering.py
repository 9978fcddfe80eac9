"""Seed A.7 and 5.2: adaptive levering of HCAs and learn-then-reuse (``levering``, ``levering-demo``).

The workcell, the vision error and the device reach check are
:mod:`tactile_skills.experiments.workcell`'s. Grading reads the simulator's ground truth
(latches, PCB pose); every run reports the skill's own verdict beside it, and a verdict of
success the truth does not confirm counts as a *false success*.

HCA grading (``levered``): every latch on the gap half of the PCB (hook anchor at x < 0 in
the PCB frame) has let go and the PCB's gap-side edge rose at least :data:`LIFT_MIN` — the
lever's job. On ``hca_b`` the far latches stay (they are the hinge the PCB swings about) and
on worn ``hca_a`` exemplars the far pair may too; ``pcb_free`` (all latches gone) is reported
beside. ``pcb_out()`` (all of the PCB above the walls) is reported too: levering only frees
the PCB, it does not carry it out of the casing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills import loop
from tactile_skills.config import read_yaml, validate
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.parallel import parallel_map
from tactile_skills.experiments.profiles import SENSING_HELP, sensing_option
from tactile_skills.experiments.workcell import (
    DEVICE,
    LEVER_TOOL,
    MAX_RUN_S,
    NOISE_HELP,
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
    Hca,
    HcaDevice,
    load_exemplar,
)
from tactile_skills.sim.devices.base import DeviceFile, device_file, merge, nominal_fixture
from tactile_skills.sim.devices.generator import generate_exemplars
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.skills.levering import (
    LeverConfig,
    Levering,
    LeverPrior,
    LeverResult,
    LeverTarget,
    recall,
    remember,
)
from tactile_skills.store.memory import open_memory

HCA_TYPES = ("hca_a", "hca_b", "hca_c")
#: Rise of the PCB's gap-side edge that, with the gap-side latches gone, counts as levered (m).
LIFT_MIN = 0.0005


@dataclass(frozen=True)
class LeverTrial:
    """One levering run on one HCA.

    Attributes:
        fixture: the device, already placed.
        label: its name in the results (e.g. ``hca_a#3``).
        prior: what the memory holds for its type (``None``: the initial, adaptive run).
        noise: the vision error.
        seed: seed of the vision error, the sensor noise and the re-search.
        config: the skill's parameters.
        log: write the tick log there (MCAP), or ``None``.
        sensors: the robot's force-sensing profile (``None``: the scene default).
        nominal: the type's nominal (CAD) device the skill is told about; ``None``: the packaged
            type's (:func:`~tactile_skills.sim.devices.base.nominal_fixture`). The exemplar's own
            dimensions are truth and only grade.
    """

    fixture: Hca
    label: str
    prior: LeverPrior | None
    noise: VisionNoise
    seed: int
    config: LeverConfig = field(default_factory=LeverConfig)
    log: str | None = None
    sensors: SensorConfig | None = None
    nominal: Hca | None = None


@dataclass
class LeverOutcome:
    """A graded levering run: the truth beside the skill's own account.

    ``torque`` is ``M_x`` (N·m) at 100 Hz from the start of the levering action to the verdict
    (``torque_t``, s); ``result`` is the skill's result (``None`` if the run did not complete);
    ``max_lift_m`` the highest rise of the PCB's gap-side edge (m, sampled at 100 Hz).
    """

    label: str
    device_type: str
    adapted: bool
    status: str
    levered: bool
    verdict: bool
    near_released: bool
    pcb_free: bool
    pcb_out: bool
    max_lift_m: float
    result: LeverResult | None
    torque_t: FloatArray = field(default_factory=lambda: np.zeros(0))
    torque: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def false_success(self) -> bool:
        return self.verdict and not self.levered

    def summary(self) -> dict[str, Any]:
        r = self.result
        return {
            "device": self.label, "device_type": self.device_type, "adapted": self.adapted, "status": self.status,
            "levered": self.levered, "verdict": self.verdict, "false_success": self.false_success,
            "near_latches_released": self.near_released, "pcb_free": self.pcb_free, "pcb_out": self.pcb_out,
            "max_edge_lift_mm": round(1000 * self.max_lift_m, 3),
            "reason": r.reason if r else None, "fell_back": r.fell_back if r else None,
            "duration_s": round(r.duration_s, 3) if r else None, "total_s": round(r.total_s, 3) if r else None,
            "researches": r.researches if r else None,
            "amplitude_deg": round(math.degrees(r.amplitude), 3) if r else None,
            "peak_m_x_nm": round(r.peak_m_x, 4) if r else None,
        }


def near_latches(device: HcaDevice) -> list[bool]:
    """Per latch of the HCA: is its hook on the gap half of the PCB."""
    fx = device.fixture
    return [fx.latch_anchor(latch)[0] < 0.0 for latch in fx.latches]


class _Sampler:
    """Every ``every`` ticks: the time, the skill's ``M_x`` and the PCB's edge lift (truth)."""

    def __init__(self, skill: Levering, device: HcaDevice, every: int = 10) -> None:
        self.skill = skill
        self.device = device
        self.every = every
        self.rows: list[tuple[float, float, float]] = []
        self._k = 0

    def __call__(self, state: Any) -> None:
        self._k += 1
        if self._k % self.every == 0:
            self.rows.append((state.t, float(self.skill.signals[2]), self.device.pcb_edge_lift()))


def run_lever_trial(trial: LeverTrial, film: Callable[[MujocoRobot], None] | None = None) -> LeverOutcome:
    """Run and grade one levering run (module level so runs can go to worker processes);
    ``film`` gets the robot before the run (``ExperimentContext.film``)."""
    rng = np.random.default_rng(trial.seed)
    robot, device = workcell(trial.fixture, LEVER_TOOL, trial.seed, trial.sensors)
    assert isinstance(device, HcaDevice)
    if film is not None:
        film(robot)
    fx = trial.fixture
    nominal = trial.nominal or nominal_fixture(fx)
    assert isinstance(nominal, Hca)
    target = LeverTarget(estimate_frame(fx, trial.noise, rng), nominal.gap_centre, nominal.gap,
                         nominal.pcb_top, nominal.wall_top)
    skill = Levering(target, trial.config, trial.prior, seed=trial.seed, dt=robot.dt)
    controller = CartesianImpedance()
    sampler = _Sampler(skill, device)
    t0 = robot.read().t
    run = loop.run(robot, skill, controller, max_duration=MAX_RUN_S, record=trial.log is not None, on_tick=sampler,
                   metadata={"device": trial.label, "adapted": str(trial.prior is not None)})
    if trial.log and run.recording is not None:
        run.recording.write_mcap(trial.log)
    result = run.skill_result
    rows = np.array(sampler.rows).reshape(-1, 3)
    lift = float(rows[:, 2].max()) if rows.size else 0.0
    near = [r for r, n in zip(device.released(), near_latches(device), strict=True) if n]
    torque_t, torque = np.zeros(0), np.zeros(0)
    if result is not None:
        t = rows[:, 0] - t0
        t_action = result.total_s - result.duration_s
        window = (t >= t_action) & (t <= result.total_s)
        torque_t, torque = t[window] - t_action, rows[window, 1]
    return LeverOutcome(label=trial.label, device_type=fx.device_type, adapted=trial.prior is not None,
                        status=run.status if run.stop_reason is None else f"{run.status}: {run.stop_reason}",
                        levered=all(near) and lift >= LIFT_MIN, verdict=bool(result is not None and result.success),
                        near_released=all(near), pcb_free=device.pcb_free(), pcb_out=device.pcb_out(),
                        max_lift_m=lift, result=result, torque_t=torque_t, torque=torque)


def type_stats(outcomes: Sequence[LeverOutcome]) -> dict[str, Any]:
    """Success, false successes, durations and the speed-up of one device type's runs."""
    initial = [o for o in outcomes if not o.adapted]
    adapted = [o for o in outcomes if o.adapted]
    d_initial = [o.result.duration_s for o in initial if o.levered and o.result]
    d_adapted = [o.result.duration_s for o in adapted if o.levered and o.result]
    init, adap = mean_std(d_initial), mean_std(d_adapted)
    speedup = init["mean"] / adap["mean"] if init["mean"] and adap["mean"] else None
    cv = adap["std"] / adap["mean"] if adap["mean"] and adap["std"] is not None else None
    results = [o.result for o in outcomes if o.result]
    return {
        "runs": len(outcomes),
        "success_rate": float(np.mean([o.levered for o in outcomes])) if outcomes else None,
        "false_success_rate": float(np.mean([o.false_success for o in outcomes])) if outcomes else None,
        "initial_success_rate": float(np.mean([o.levered for o in initial])) if initial else None,
        "adapted_success_rate": float(np.mean([o.levered for o in adapted])) if adapted else None,
        "pcb_free_rate": float(np.mean([o.pcb_free for o in outcomes])) if outcomes else None,
        "pcb_out_rate": float(np.mean([o.pcb_out for o in outcomes])) if outcomes else None,
        "initial_duration_s": init,
        "adapted_duration_s": adap,
        "speedup": speedup,
        "adapted_duration_cv": cv,
        "adapted_fell_back": sum(bool(o.result and o.result.fell_back) for o in adapted),
        "researches": {"initial_mean": float(np.mean([o.result.researches for o in initial if o.result]))
                       if initial else None, "total": sum(r.researches for r in results)},
        "peak_m_x_nm": mean_std([r.peak_m_x for r in results]),
        "amplitude_deg": mean_std([math.degrees(r.amplitude) for r in results]),
    }


# -- figures -------------------------------------------------------------------------------------


def torque_figure(outcomes: Sequence[LeverOutcome], path: Path, title: str) -> Path:
    """Seed A.7 Fig. 4: ``M_x`` over the normalised duration of each initial run, one panel per type."""
    types = sorted({o.device_type for o in outcomes})
    fig, axes = plt.subplots(1, len(types), figsize=(4.2 * len(types), 3.4), squeeze=False)
    for ax, kind in zip(axes[0], types, strict=True):
        runs = [o for o in outcomes if o.device_type == kind and not o.adapted and o.torque.size > 1]
        for o in runs:
            ax.plot(o.torque_t / o.torque_t[-1], o.torque, lw=0.9, label=o.label)
        ax.set_title(kind, fontsize=9)
        ax.set_xlabel("normalised time")
        ax.grid(alpha=0.3)
        if len(runs) <= 8:
            ax.legend(fontsize=6)
    axes[0, 0].set_ylabel("M_x (N·m)")
    fig.suptitle(title)
    return save(fig, path)


def adaptation_figure(outcomes: Sequence[LeverOutcome], stats: dict[str, dict[str, Any]], path: Path) -> Path:
    """Seed A.7 Fig. 5: initial vs adapted TCP trajectory (object frame) per type, and durations."""
    types = sorted(stats)
    fig, axes = plt.subplots(1, len(types) + 1, figsize=(4.0 * (len(types) + 1), 3.5), squeeze=False)
    for ax, kind in zip(axes[0][:-1], types, strict=True):
        for adapted, style in ((False, "-"), (True, "--")):
            run = next((o for o in outcomes if o.device_type == kind and o.adapted == adapted and o.result
                        and o.levered), None)
            if run is None or run.result is None:
                continue
            tr = run.result.trajectory
            name = "adapted" if adapted else "initial"
            ax.plot(tr[:, 0], 1000 * (tr[:, 1] - tr[0, 1]), style, lw=1, color="C0", label=f"x − x₀ ({name})")
            ax.plot(tr[:, 0], 1000 * tr[:, 3], style, lw=1, color="C1", label=f"z ({name})")
            ax.plot(tr[:, 0], np.degrees(tr[:, 4]) - 90.0, style, lw=1, color="C2", label=f"α − 90° ({name}, deg)")
        ax.set_title(f"{kind}: TCP in the object frame", fontsize=9)
        ax.set_xlabel("t from the start of levering (s)")
        ax.set_ylabel("mm, deg")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    ax = axes[0, -1]
    x = np.arange(len(types))
    for k, (key, name) in enumerate((("initial_duration_s", "initial"), ("adapted_duration_s", "adapted"))):
        means = [stats[t][key]["mean"] or 0.0 for t in types]
        stds = [stats[t][key]["std"] or 0.0 for t in types]
        ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=stds, capsize=3, label=name)
    ax.set_xticks(x, types)
    ax.set_ylabel("duration (s), mean ± std")
    ax.set_title("levering duration", fontsize=9)
    ax.legend(fontsize=7)
    return save(fig, path)


# -- the levering experiment --------------------------------------------------------------------


def _user_devices(path: str) -> tuple[Hca, list[Hca]]:
    """The nominal device and the HCA exemplars of a user's device file: a packaged-style file
    (``nominal`` and ``exemplars``) or one fixture mapping (``type: hca`` and its parameters,
    which is then also the nominal device)."""
    raw = read_yaml(path, "a device YAML file")
    if isinstance(raw, dict) and "nominal" in raw:
        f = validate(DeviceFile, raw, path)
        device_type = Path(path).stem
        raws = [{"type": f.type, **merge(f.nominal, {k: v for k, v in e.items() if k != "condition"}),
                 "device_type": device_type} for e in f.exemplars]
        nominal_raw: Any = {"type": f.type, **f.nominal, "device_type": device_type}
    else:
        raws = [raw]
        nominal_raw = raw
    devices = []
    for i, item in enumerate([nominal_raw, *raws]):
        if not isinstance(item, dict) or item.get("type") != "hca":
            raise ConfigError(f"{path}: device {i} must be an HCA (type: hca) to be levered")
        devices.append(validate(Hca, {"name": DEVICE, **item}, f"{path} " + (f"device {i}" if i else "nominal")))
    return devices[0], devices[1:]


def _devices(ctx: ExperimentContext) -> tuple[dict[str, list[tuple[str, Hca]]], dict[str, Hca]]:
    """The devices to lever, per type: a user's file, or packaged and randomised exemplars; and
    the nominal device of a user's type (packaged types have theirs in the package)."""
    if ctx.has_option("device"):
        nominal, devices = _user_devices(ctx.option("device", ""))
        return ({nominal.device_type: [(f"{d.device_type}#{i + 1}", d) for i, d in enumerate(devices)]},
                {nominal.device_type: nominal})
    count = int_option(ctx, "count", 1 if ctx.quick else 34)
    types = [t for t in ctx.option("types", ",".join(HCA_TYPES)).split(",") if t]
    out: dict[str, list[tuple[str, Hca]]] = {}
    for kind in types:
        if device_file(kind).type != "hca":
            raise ConfigError(f"--set types: {kind!r} is not an HCA type; levering takes {', '.join(HCA_TYPES)}")
        packaged = (1,) if ctx.quick else range(1, len(device_file(kind).exemplars) + 1)
        fixtures: list[tuple[str, Any]] = [(f"{kind}#{i}", load_exemplar(kind, i, name=DEVICE)) for i in packaged]
        fixtures += [(f"{kind}~{i}", f) for i, f in enumerate(generate_exemplars(kind, count, ctx.seed, name=DEVICE))]
        out[kind] = [(label, f) for label, f in fixtures if isinstance(f, Hca)]
    return out, {}


def learn_then_reuse(ctx: ExperimentContext, devices: dict[str, list[tuple[str, Hca]]], noise: VisionNoise,
                     logs: bool = True, nominal: Mapping[str, Hca] | None = None,
                     ) -> tuple[list[LeverOutcome], list[LeverOutcome]]:
    """Every device's initial run; the type's memory from its first levered device; every
    device's adapted run from that memory. Returns the initial and the adapted outcomes; with
    ``logs`` the tick logs of each type's first device go to ``logs/``. ``nominal`` gives the
    nominal device of types the package does not know."""
    nominal = nominal or {}
    rng = np.random.default_rng(ctx.seed)
    order = [(kind, label, placed(f, rng)) for kind, items in devices.items() for label, f in items]
    check_device_reach([(label, f) for _, label, f in order], LEVER_TOOL)
    first = {kind: items[0][0] for kind, items in devices.items()}

    def trials(priors: dict[str, LeverPrior], adapted: bool) -> list[LeverTrial]:
        tag = "adapted" if adapted else "initial"
        return [LeverTrial(f, label, priors[kind] if adapted else None, noise,
                           seed=2 * (ctx.seed * 10007 + i) + adapted,
                           log=str(ctx.path(f"logs/{label}_{tag}.mcap")) if label == first[kind] and logs else None,
                           nominal=nominal.get(kind), sensors=sensing_option(ctx))
                for i, (kind, label, f) in enumerate(order) if not adapted or kind in priors]

    ctx.progress("initial runs", 0.1)
    initial = parallel_map(run_lever_trial, trials({}, False))
    memory = open_memory(ctx.path("memory.sqlite"))
    priors: dict[str, LeverPrior] = {}
    with memory:
        for o in initial:
            if o.result is not None:
                remember(memory, o.device_type, o.result)
            if o.device_type not in priors and (prior := recall(memory, o.device_type)) is not None:
                priors[o.device_type] = prior
        ctx.progress("adapted runs", 0.55)
        adapted = parallel_map(run_lever_trial, trials(priors, True))
        for o in adapted:
            if o.result is not None:
                memory.record_outcome(o.device_type, "levering", o.result.success, o.result.duration_s,
                                      {"adapted": True, "reason": o.result.reason})
    return initial, adapted


@experiment("levering", "Adaptive levering of PCBs from heat cost allocators, learned then reused",
            "seed A.7 §2.2–2.4, Fig. 4–5; seed 5.2",
            options={"sensing": SENSING_HELP, "device": "a device YAML file to lever instead of the packaged types",
                     "types": "comma-separated HCA types (default: every packaged one)",
                     "count": "randomised exemplars per type (default 34, --quick 1)",
                     "noise": NOISE_HELP})
def levering(ctx: ExperimentContext) -> ExperimentOutput:
    """Every packaged exemplar of the three HCA types and --set count=N randomised exemplars per
    type (default 34; --set types=hca_a,hca_b, --set device=FILE for a user's HCA file) are levered
    twice from a noisy vision estimate (--set noise=<σ in mm and deg>, default 1): first by the
    adaptive skill (contact search of §2.2, sinusoid with growing amplitude of §2.3), then — with
    the skill memory learned on the type's first device — by the adapted skill (§2.4: straight
    to the recorded contact, recorded amplitude, t_c = 1.5 s). Graded from the simulator's latches
    and PCB pose."""
    devices, nominal = _devices(ctx)
    noise = noise_option(ctx)
    initial, adapted = learn_then_reuse(ctx, devices, noise, nominal=nominal)
    outcomes = initial + adapted
    stats = {kind: type_stats([o for o in outcomes if o.device_type == kind]) for kind in devices}
    overall = type_stats(outcomes)
    ctx.progress("figures", 0.95)
    figures = [torque_figure(initial, ctx.path("torque_per_type.png"), "seed A.7 Fig. 4: M_x while levering"),
               adaptation_figure(outcomes, stats, ctx.path("initial_vs_adapted.png"))]
    comparisons = [Comparison("devices levered", f"{len(initial)} devices of {len(devices)} types, "
                              f"{100 * overall['success_rate']:.1f} % of {len(outcomes)} runs",
                              "5 exemplars of 2 types, all levered", "truth: gap-side latches released + edge lift")]
    comparisons += [_type_row(kind, s) for kind, s in stats.items()]
    comparisons.append(Comparison("false successes", f"{sum(o.false_success for o in outcomes)} of {len(outcomes)} "
                                  f"({100 * overall['false_success_rate']:.1f} %)", "—", "target ≤ 2 %"))
    metrics = {"types": stats, "overall": overall, "noise": noise.model_dump(),
               "runs": [o.summary() for o in outcomes]}
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=NOTES)


def _type_row(kind: str, s: dict[str, Any]) -> Comparison:
    i, a = s["initial_duration_s"], s["adapted_duration_s"]
    ours = (f"success {100 * s['success_rate']:.0f} %; initial {i['mean']:.2f} ± {i['std']:.2f} s, adapted "
            f"{a['mean']:.2f} ± {a['std']:.2f} s (×{s['speedup']:.2f}, CV {100 * s['adapted_duration_cv']:.1f} %); "
            f"peak M_x {s['peak_m_x_nm']['mean']:.2f} N·m" if i["mean"] and a["mean"] else
            f"success {100 * (s['success_rate'] or 0):.0f} %")
    return Comparison(kind, ours, "adapted runs faster and deterministic (A.7 Fig. 5c)",
                      "duration from the tip above the gap to the verdict")


NOTES = [
    "Controller: the Cartesian impedance law with feed-forward of A.7 eq. (7)–(9) "
    "(control/impedance.py). Seed 5.2 names the stiffness-adaptive UFIC, but its metric shaping "
    "drops the stiffness and re-anchors at contact, so the +x part search never builds F_x > F_max "
    "(tried with seed_controller('adaptive_ufic') on hca_a and hca_b: part_not_found on both).",
    "The lever axis (the seed's tool x axis, parallel to the fulcrum edge) is the blade's TCP y axis: "
    "the blade's 2 mm thickness is along TCP x and must cross the 3–5 mm gap.",
    "α_max: A.7's lever lies nearly flat, so α_max = 0° (horizontal) is reached after a few degrees; "
    "our blade stands ~75–82° steep in its gap, so the loose-part angle is α₀ − 8°.",
    "Eq. (29) is evaluated as a drop after a peak (max over the window minus the current value) while the "
    "measured lever angle decreases, over a window that restarts with every push; see SuccessDetector.",
    "Adapted runs reach the recorded contact in two moves (down the gap to the recorded floor point, then "
    "into the contact, 0.5 mm short of it) and a short turn at 10°/s until the blade leans on the fulcrum: the "
    "straight line from the start to the contact cuts through the PCB's edge, and another exemplar of the type "
    "may have its wall a little further (tolerances, the vision error of both runs).",
    "Vision error: 0.2 mm / 0.2° (1 σ) per run by default (--set noise). hca_b's 3 mm gap leaves the 2 mm blade "
    "±0.5 mm: an adapted run whose estimate is further off stops on the wall or the PCB and searches (§2.2) "
    "instead, which is what makes its durations spread.",
    "Grading: levering frees the PCB's gap side; it does not carry the PCB out of the casing (pcb_out stays "
    "false), and where the far latches are strong they stay and act as a hinge (pcb_free is reported beside).",
]


# -- the demo: a stream of HCAs through one skill memory ---------------------------------------


def stream_figure(outcomes: Sequence[LeverOutcome], path: Path) -> Path:
    """Durations along the stream (learned runs hatched) and ``M_x`` of learned vs adapted runs."""
    types = sorted({o.device_type for o in outcomes})
    colour = {t: f"C{i}" for i, t in enumerate(types)}
    fig, axes = plt.subplots(1, 1 + len(types), figsize=(5.5 + 3.6 * len(types), 3.5), squeeze=False)
    ax = axes[0, 0]
    for i, o in enumerate(outcomes):
        d = o.result.duration_s if o.result else 0.0
        ax.bar(i, d, color=colour[o.device_type], hatch=None if o.adapted else "//", edgecolor="k", lw=0.3,
               alpha=1.0 if o.levered else 0.3)
    for t in types:
        ax.bar(0, 0, color=colour[t], label=t)
    ax.set_xlabel("device in the stream (hatched: learned, faded: not levered)")
    ax.set_ylabel("levering duration (s)")
    ax.legend(fontsize=7)
    for ax, kind in zip(axes[0][1:], types, strict=True):
        for o in outcomes:
            if o.device_type == kind and o.torque.size > 1:
                ax.plot(o.torque_t, o.torque, lw=1.4 if not o.adapted else 0.7, color="k" if not o.adapted else
                        colour[kind], alpha=1.0 if not o.adapted else 0.5)
        ax.set_title(f"{kind}: M_x (black: learned run)", fontsize=9)
        ax.set_xlabel("t from the start of levering (s)")
        ax.set_ylabel("M_x (N·m)")
        ax.grid(alpha=0.3)
    return save(fig, path)


@experiment("levering-demo", "A stream of heat cost allocators disassembled with one skill memory",
            "seed A.7 §2.4, Fig. 5c; seed 5.2",
            options={"sensing": SENSING_HELP, "count": "devices in the stream (default 30, --quick 9)",
                     "noise": NOISE_HELP,
                     "cells": "workcells levering in parallel (default 2)"})
def levering_demo(ctx: ExperimentContext) -> ExperimentOutput:
    """--set count=N (default 30, quick 9) heat cost allocators of the three types, randomised in
    size, latch strength and wear and shuffled, arrive at the workcell one after another, two
    at a time (two cells sharing one skill memory, memory.sqlite). The first of each type is
    levered by the adaptive skill and its amplitude and contact poses are stored; every later
    one of that type is levered straight from the memory, faster. Vision error: --set noise;
    --video films the first device."""
    count = int_option(ctx, "count", 9 if ctx.quick else 30)
    noise = noise_option(ctx)
    rng = np.random.default_rng(ctx.seed)
    pool = [(f"{kind}~{i}", f) for kind in HCA_TYPES
            for i, f in enumerate(generate_exemplars(kind, math.ceil(count / len(HCA_TYPES)), ctx.seed, name=DEVICE))]
    order = rng.permutation(len(pool))[:count]
    stream = [(pool[i][0], placed(pool[i][1], rng)) for i in order]
    check_device_reach(stream, LEVER_TOOL)
    workers = max(1, int_option(ctx, "cells", 2))
    outcomes: list[LeverOutcome] = []
    with open_memory(ctx.path("memory.sqlite")) as memory:
        for start in range(0, len(stream), workers):
            ctx.progress(f"devices {start + 1}–{min(start + workers, len(stream))} of {len(stream)}",
                         0.05 + 0.85 * start / len(stream))
            trials = []
            for i, (label, fixture) in enumerate(stream[start:start + workers], start):
                assert isinstance(fixture, Hca)
                trials.append(LeverTrial(fixture, label, recall(memory, fixture.device_type), noise,
                                         seed=ctx.seed * 7919 + i,
                                         log=str(ctx.path(f"logs/{i:02d}_{label}.mcap")) if i < 2 else None,
                                         sensors=sensing_option(ctx)))
            filmed = [run_lever_trial(trials.pop(0), ctx.film)] if ctx.video is not None and start == 0 else []
            for o in filmed + parallel_map(run_lever_trial, trials, workers):
                if o.result is not None:
                    remember(memory, o.device_type, o.result)
                outcomes.append(o)
    stats = {kind: type_stats([o for o in outcomes if o.device_type == kind]) for kind in HCA_TYPES}
    overall = type_stats(outcomes)
    figures = [stream_figure(outcomes, ctx.path("stream.png")),
               adaptation_figure(outcomes, stats, ctx.path("learned_vs_adapted.png"))]
    comparisons = [Comparison("devices levered", f"{sum(o.levered for o in outcomes)} of {len(outcomes)}, "
                              f"{sum(o.false_success for o in outcomes)} false successes",
                              "5 exemplars of 2 types, all levered", "truth: gap-side latches released + edge lift")]
    comparisons += [_type_row(kind, s) for kind, s in stats.items() if s["runs"]]
    metrics = {"types": stats, "overall": overall, "noise": noise.model_dump(),
               "stream": [o.summary() for o in outcomes]}
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=NOTES)
