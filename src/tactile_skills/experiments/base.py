"""What an experiment is, what it gets to work with, and what it hands back.

An experiment is a function ``run(ctx) -> ExperimentOutput`` registered with
:func:`experiment`. The runner (:mod:`tactile_skills.experiments.runner`) gives it an
:class:`ExperimentContext` — a staging folder, the ``--quick``/``--seed``/``--video`` choices,
a progress callback — and writes ``results.json`` and ``report.md`` from its output. Experiments
may read simulator ground truth to grade outcomes; the skills they run may not.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from tactile_skills.config import Config, validate
from tactile_skills.errors import ConfigError
from tactile_skills.log.recorder import Recording
from tactile_skills.log.report import Comparison
from tactile_skills.sim.mujoco_robot import MujocoRobot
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
    #: The option keys the experiment declared (``None``: not checked, for tests of helpers).
    declared: frozenset[str] | None = None

    def _given(self, key: str) -> str | None:
        """The value given for ``key``; reading a key the experiment did not declare is a bug."""
        if self.declared is not None and key not in self.declared:
            raise KeyError(f"the experiment reads --set {key} but does not declare it in @experiment(options=...)")
        return self.options.get(key)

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

    def has_option(self, key: str) -> bool:
        """Whether ``--set key=…`` was given."""
        return self._given(key) is not None

    def option(self, key: str, default: str) -> str:
        """The option ``key`` as given, else ``default``."""
        text = self._given(key)
        return default if text is None else text

    def float_option(self, key: str, default: float) -> float:
        """The option ``key`` as a finite number, or a one-line :class:`ConfigError` naming it."""
        text = self._given(key)
        if text is None:
            return default
        try:
            value = float(text)
        except ValueError:
            raise ConfigError(f"--set {key}={text}: {key} must be a number") from None
        if not math.isfinite(value):
            raise ConfigError(f"--set {key}={text}: {key} must be a finite number")
        return value

    def config_options(self, model: type[M], base: M, keys: tuple[str, ...]) -> M:
        """``base`` with the options among ``keys`` validated into it (one-line
        :class:`ConfigError` on a bad value)."""
        given = {k: v for k in keys if (v := self._given(k)) is not None}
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
    """A registered experiment.

    Attributes:
        options: the ``--set`` keys it takes, each with a one-line help text.
    """

    name: str
    title: str
    seed_reference: str
    description: str
    run: RunFn
    options: Mapping[str, str] = field(default_factory=dict)

    def check_options(self, given: Mapping[str, str]) -> None:
        """Refuse, in one line, any ``--set`` key this experiment does not take."""
        unknown = [k for k in given if k not in self.options]
        if not unknown:
            return
        takes = (f"it takes {', '.join(sorted(self.options))}" if self.options
                 else "it takes no --set options")
        raise ConfigError(f"--set {unknown[0]}: experiment {self.name!r} has no option {unknown[0]!r}; {takes}")


EXPERIMENTS: dict[str, Experiment] = {}


def experiment(name: str, title: str, seed_reference: str,
               options: Mapping[str, str] | None = None) -> Callable[[RunFn], RunFn]:
    """Decorator registering ``run(ctx)`` as experiment ``name``; its docstring is the description
    and ``options`` maps each ``--set`` key it reads to a one-line help text."""

    def register(fn: RunFn) -> RunFn:
        if name in EXPERIMENTS:
            raise ValueError(f"experiment {name!r} registered twice")
        EXPERIMENTS[name] = Experiment(name, title, seed_reference, inspect.cleandoc(fn.__doc__ or ""), fn,
                                       dict(options or {}))
        return fn

    return register


def get_experiment(name: str) -> Experiment:
    from tactile_skills.experiments import load_all

    load_all()
    if name not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {name!r}; known: {', '.join(sorted(EXPERIMENTS))}")
    return EXPERIMENTS[name]
