"""What an experiment is, what it gets to work with, and what it hands back.

An experiment is a function ``run(ctx) -> ExperimentOutput`` registered with
:func:`experiment`. The runner (:mod:`tactile_skills.experiments.runner`) gives it an
:class:`ExperimentContext` — a staging folder, the ``--quick``/``--seed``/``--video`` choices,
a progress callback — and writes ``results.json`` and ``report.md`` from its output. Experiments
may read simulator ground truth to grade outcomes; the skills they run may not.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from tactile_skills.config import Config, validate
from tactile_skills.errors import ConfigError
from tactile_skills.log.recorder import Recording
from tactile_skills.log.report import Comparison
from tactile_skills.robot.mujoco_robot import MujocoRobot
from tactile_skills.sim.video import VideoRecorder

Progress = Callable[[str, float], None]
M = TypeVar("M", bound=Config)


def _no_progress(message: str, fraction: float) -> None:
    """Default progress sink: report nothing."""


@dataclass
class ExperimentContext:
    """Everything an experiment run may use.

    Attributes:
        out_dir: the (staging) output folder; write figures and logs below it.
        quick: run the short variant (CI and smoke tests).
        seed: seed of every random choice of the run.
        video: the video being recorded, if ``--video`` was given.
        progress: ``progress(message, fraction_done)``.
        options: experiment-specific options from the command line (``--set key=value``).
    """

    out_dir: Path
    quick: bool = False
    seed: int = 0
    video: VideoRecorder | None = None
    progress: Progress = _no_progress
    options: dict[str, str] = field(default_factory=dict)

    def path(self, name: str) -> Path:
        """A path inside the output folder (parent folders created)."""
        p = self.out_dir / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def save_log(self, recording: Recording, name: str) -> Path:
        """Write a run's recording to ``logs/<name>.mcap``."""
        return recording.write_mcap(self.path(f"logs/{name}.mcap"))

    def film(self, robot: MujocoRobot) -> None:
        """Add this robot's run to the video, if one is being recorded."""
        if self.video is not None:
            self.video.attach(robot)

    def option(self, key: str, default: str) -> str:
        return self.options.get(key, default)

    def float_option(self, key: str, default: float) -> float:
        """The option ``key`` as a number, or a one-line :class:`ConfigError` naming it."""
        text = self.options.get(key)
        if text is None:
            return default
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"--set {key}={text}: {key} must be a number") from None

    def config_options(self, model: type[M], base: M, keys: tuple[str, ...]) -> M:
        """``base`` with the options among ``keys`` validated into it (one-line
        :class:`ConfigError` on a bad value)."""
        given = {k: self.options[k] for k in keys if k in self.options}
        return validate(model, {**base.model_dump(), **given}, "--set")


@dataclass
class ExperimentOutput:
    """What an experiment hands back to the runner.

    Attributes:
        metrics: the JSON-able numbers written to ``results.json``.
        comparisons: rows of the ours-versus-seed table of the report.
        figures: PNG files (inside ``ctx.out_dir``) shown in the report.
        notes: free-text remarks for the report (deviations, observations).
    """

    metrics: dict[str, Any]
    comparisons: list[Comparison] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


RunFn = Callable[[ExperimentContext], ExperimentOutput]


@dataclass(frozen=True)
class Experiment:
    """A registered experiment."""

    name: str
    title: str
    seed_reference: str
    description: str
    run: RunFn


EXPERIMENTS: dict[str, Experiment] = {}


def experiment(name: str, title: str, seed_reference: str) -> Callable[[RunFn], RunFn]:
    """Decorator registering ``run(ctx)`` as experiment ``name``; its docstring is the description."""

    def register(fn: RunFn) -> RunFn:
        if name in EXPERIMENTS:
            raise ValueError(f"experiment {name!r} registered twice")
        EXPERIMENTS[name] = Experiment(name, title, seed_reference, inspect.cleandoc(fn.__doc__ or ""), fn)
        return fn

    return register


def get_experiment(name: str) -> Experiment:
    from tactile_skills.experiments import load_all

    load_all()
    if name not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {name!r}; known: {', '.join(sorted(EXPERIMENTS))}")
    return EXPERIMENTS[name]
