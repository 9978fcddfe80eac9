"""Robustness curves: every device skill and the press under vision error and force-sensing profiles.

A real cell sees its devices through a depth camera (1–3 mm, 1–3° of pose error) and senses
force through a Franka's model-based estimate (a few newtons of free-motion offset). This
experiment runs each skill over a grid of both and grades every run on the simulator's truth:

* ``levering`` — initial (adaptive, memory-less) runs on each HCA type, graded ``levered``;
* ``lid`` and ``rocking`` — graded by the hinge and latch, or the battery contacts;
* ``press`` — the press-box press; it takes no vision (the box height is known to ±1 cm), so
  it runs once per sensing profile. Success: the tared estimate of the settled contact force
  within 10 % of the true force; a false success: the skill reports a press the truth does
  not see (mean true force below 1 N).

Each cell of the grid is ``(skill, sensing profile, vision error in mm)``: the share of runs
that succeeded, and of false successes (the skill's verdict says done, the truth says not).
Devices are the packaged first exemplar and ``count`` randomised ones, each at a random pose;
the same devices, poses and seeds are used in every cell, so cells differ only by the
conditions. Nothing is tuned here: the report's seeds are the ones given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.device_tasks import TASK_DEVICES, DeviceTrial, run_device_trial
from tactile_skills.experiments.levering import HCA_TYPES, LeverTrial, run_lever_trial
from tactile_skills.experiments.parallel import parallel_map
from tactile_skills.experiments.press_box import press_once
from tactile_skills.experiments.workcell import (
    LEVER_TOOL,
    PEG_TOOL,
    check_device_reach,
    int_option,
    placed,
    vision_noise,
)
from tactile_skills.log.plots import save
from tactile_skills.log.report import Comparison
from tactile_skills.robot.sensing import PROFILES, sensor_profile
from tactile_skills.sim.devices import DeviceFixture, Hca, load_exemplar
from tactile_skills.sim.devices.generator import generate_exemplars
from tactile_skills.sim.scene import Scene, SceneConfig

SKILLS = ("levering", "lid", "rocking", "press")
VISION_MM = (0.2, 0.5, 1.0, 2.0, 3.0)
QUICK_VISION_MM = (1.0, 3.0)
QUICK_PROFILES = ("ideal", "franka")
#: The press's grade: tared estimate within this share of the true settled force.
PRESS_TOLERANCE = 0.10
#: Mean true contact force below which a reported press pressed nothing (N).
PRESS_CONTACT_MIN = 1.0


@dataclass(frozen=True)
class Cell:
    """One run of the grid: which skill on which device, under which conditions."""

    skill: str
    profile: str
    vision_mm: float | None
    label: str
    fixture: DeviceFixture | None
    seed: int


def run_cell(cell: Cell) -> dict[str, Any]:
    """Run one grid cell (module level so cells go to worker processes) and grade it on truth."""
    sensors = sensor_profile(cell.profile)
    if cell.skill == "press":
        scene = Scene.from_config(SceneConfig.from_yaml(data_path("scenes", "press_box.yaml")))
        out = press_once(scene, cell.seed, sensors=sensors)
        verdict = out.skill_result is not None
        true = float(np.mean(out.f_true[out.settled])) if out.settled.any() else 0.0
        est = float(np.mean(out.f_tared[out.settled])) if out.settled.any() else 0.0
        pressed = true >= PRESS_CONTACT_MIN
        success = verdict and pressed and abs(est - true) <= PRESS_TOLERANCE * true
        return {"success": bool(success), "verdict": verdict, "false_success": bool(verdict and not pressed),
                "detail": {"true_n": round(true, 3), "estimate_n": round(est, 3)}}
    assert cell.fixture is not None and cell.vision_mm is not None
    noise = vision_noise(cell.vision_mm)
    if cell.skill == "levering":
        assert isinstance(cell.fixture, Hca)
        lever = run_lever_trial(LeverTrial(cell.fixture, cell.label, None, noise, cell.seed, sensors=sensors))
        return {"success": lever.levered, "verdict": lever.verdict, "false_success": lever.false_success,
                "detail": {"reason": lever.result.reason if lever.result else lever.status}}
    device = run_device_trial(DeviceTrial(cell.skill, cell.fixture, cell.label, noise, cell.seed, sensors=sensors))
    return {"success": device.success, "verdict": device.verdict, "false_success": device.false_success,
            "detail": {"status": device.status}}


def _floats(ctx: ExperimentContext, key: str, default: Sequence[float]) -> list[float]:
    raw = ctx.option(key, ",".join(f"{v:g}" for v in default))
    try:
        values = [float(v) for v in raw.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--set {key}={raw}: give millimetres separated by commas, e.g. 0.5,1,2") from None
    if not values:
        raise ConfigError(f"--set {key}={raw}: give at least one value")
    return values


def _names(ctx: ExperimentContext, key: str, default: Sequence[str], known: Sequence[str]) -> list[str]:
    raw = ctx.option(key, ",".join(default))
    names = [v.strip() for v in raw.split(",") if v.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ConfigError(f"--set {key}={raw}: choose among {', '.join(known)}")
    return names


def _devices(skill: str, count: int, seed: int, quick: bool) -> list[tuple[str, DeviceFixture]]:
    """The devices a skill runs on in every cell: packaged exemplar 1 and ``count`` randomised,
    of every HCA type for levering (only the first with ``--quick``), each at a random pose."""
    rng = np.random.default_rng([seed, SKILLS.index(skill)])
    kinds = (HCA_TYPES[:1] if quick else HCA_TYPES) if skill == "levering" else (TASK_DEVICES[skill][0],)
    yaw = 180.0 if skill == "levering" else TASK_DEVICES[skill][1]
    out: list[tuple[str, DeviceFixture]] = []
    for kind in kinds:
        fixtures = [(f"{kind}#1", load_exemplar(kind, 1, name="dev"))]
        fixtures += [(f"{kind}~{i}", f) for i, f in enumerate(generate_exemplars(kind, count, seed, name="dev"))]
        out += [(label, placed(f, rng, yaw)) for label, f in fixtures]
    return out


def _grid(ctx: ExperimentContext) -> list[Cell]:
    skills = _names(ctx, "skills", SKILLS, SKILLS)
    profiles = _names(ctx, "sensing", QUICK_PROFILES if ctx.quick else tuple(PROFILES), tuple(PROFILES))
    vision = _floats(ctx, "vision", QUICK_VISION_MM if ctx.quick else VISION_MM)
    for mm in vision:
        vision_noise(mm, f"--set vision={mm:g}")
    count = int_option(ctx, "count", 0 if ctx.quick else 4)
    cells: list[Cell] = []
    for skill in skills:
        if skill == "press":
            cells += [Cell("press", p, None, f"press~{i}", None, ctx.seed * 1009 + i)
                      for p in profiles for i in range(1 + count)]
            continue
        devices = _devices(skill, count, ctx.seed, ctx.quick)
        check_device_reach(devices, LEVER_TOOL if skill == "levering" else PEG_TOOL)
        cells += [Cell(skill, p, mm, label, f, ctx.seed * 7919 + i)
                  for p in profiles for mm in vision for i, (label, f) in enumerate(devices)]
    return cells


def _table(cells: Sequence[Cell], graded: Sequence[dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """``{skill: {profile: {vision: {runs, success_rate, false_success_rate}}}}`` (vision ``any`` for the press)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for cell, g in zip(cells, graded, strict=True):
        vision = "any" if cell.vision_mm is None else f"{cell.vision_mm:g}"
        groups.setdefault((cell.skill, cell.profile, vision), []).append(g)
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for (skill, profile, vision), runs in groups.items():
        table.setdefault(skill, {}).setdefault(profile, {})[vision] = {
            "runs": len(runs),
            "success_rate": sum(r["success"] for r in runs) / len(runs),
            "false_success_rate": sum(r["false_success"] for r in runs) / len(runs),
        }
    return table


def _figure(table: dict[str, dict[str, dict[str, Any]]], path: Any) -> Any:
    skills = list(table)
    fig, axes = plt.subplots(1, len(skills), figsize=(3.4 * len(skills), 3.0), squeeze=False)
    for ax, skill in zip(axes[0], skills, strict=True):
        for k, (profile, by_vision) in enumerate(table[skill].items()):
            color = f"C{k}"
            if "any" in by_vision:  # the press: one value per profile
                ax.axhline(by_vision["any"]["success_rate"], color=color, label=f"{profile} success")
                ax.axhline(by_vision["any"]["false_success_rate"], color=color, ls="--")
                continue
            xs = sorted(by_vision, key=float)
            ax.plot([float(x) for x in xs], [by_vision[x]["success_rate"] for x in xs], "o-", color=color,
                    label=f"{profile} success")
            ax.plot([float(x) for x in xs], [by_vision[x]["false_success_rate"] for x in xs], "x--", color=color,
                    label=f"{profile} false success")
        ax.set_title(skill, fontsize=9)
        ax.set_xlabel("vision error (mm, °; 1 σ)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of runs")
    axes[0][-1].legend(fontsize=6)
    return save(fig, path)


@experiment("robustness", "Success and false success of every device skill under vision error and sensing profiles",
            "seed A.7 §2.2–2.3, 5.3, 5.4; A.2 eq. (3) (the press); real-cell conditions",
            options={"skills": f"comma-separated among {', '.join(SKILLS)} (default all)",
                     "sensing": f"profiles, comma-separated among {', '.join(PROFILES)} "
                                f"(default all; --quick {','.join(QUICK_PROFILES)})",
                     "vision": "vision errors in mm (and °), comma-separated (default 0.2,0.5,1,2,3; --quick 1,3)",
                     "count": "randomised exemplars per device type besides the packaged one (default 4, --quick 0)"})
def robustness(ctx: ExperimentContext) -> ExperimentOutput:
    """Levering (every HCA type), lid opening, battery rocking and the press, each over vision
    errors 0.2 / 0.5 / 1 / 2 / 3 mm and the ideal, franka and harsh force-sensing profiles; every
    run graded on the simulator's truth, false successes counted. ``--quick`` runs levering on
    one HCA type at 1 and 3 mm with the ideal and franka profiles, one device each."""
    cells = _grid(ctx)
    ctx.progress(f"{len(cells)} runs", 0.05)
    graded = parallel_map(run_cell, cells)
    table = _table(cells, graded)
    figure = _figure(table, ctx.path("robustness.png"))
    rows = [Comparison(f"{skill}, {profile}",
                       "; ".join(f"{v} mm: {c['success_rate']:.0%} ok, {c['false_success_rate']:.0%} false"
                                 if v != "any" else f"{c['success_rate']:.0%} ok, {c['false_success_rate']:.0%} false"
                                 for v, c in by_vision.items()),
                       "targets: ≥ 95 % at 1 mm, ≥ 90 % at 2 mm, ≤ 1 % false successes")
            for skill, by_profile in table.items() for profile, by_vision in by_profile.items()]
    runs = [{"skill": c.skill, "profile": c.profile, "vision_mm": c.vision_mm, "device": c.label, "seed": c.seed, **g}
            for c, g in zip(cells, graded, strict=True)]
    return ExperimentOutput(
        metrics={"grid": table, "runs": runs},
        comparisons=rows,
        figures=[figure],
        notes=["Vision error: x, y, z position and yaw, each 1 σ at the value shown (mm and degrees).",
               "Sensing profiles: robot/sensing.py (ideal: exact model; franka: a few newtons of free-motion "
               "error; harsh: about twice that). `tactile experiment sensing` measures them.",
               "Levering runs are initial (memory-less) runs; the adapted runs of `levering` are not in this grid.",
               "Soft displacement (seed A.2 Exp. 2) is not in this grid yet."],
    )
