"""Run a registered experiment into a folder: results.json, report.md, figures, logs, video.

The run writes into a hidden staging folder beside ``out`` and only renames it to ``out`` when
everything succeeded, so a failed or interrupted run never leaves a half-written folder (an
existing ``out`` is replaced only on success).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from tactile_skills import __version__
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext, Progress, get_experiment
from tactile_skills.log.report import render_report
from tactile_skills.sim.video import VideoRecorder


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if np.isfinite(f) else None
    return value


#: Largest ``--seed``: every generator the experiments seed (numpy, MuJoCo noise, workers) takes it.
MAX_SEED = 2**32 - 1


def _staging_folder(out: Path) -> Path:
    """Make the hidden staging folder beside ``out``, or say in one line why ``out`` cannot be written."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: is a file; name a folder to write the results into")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = out.parent / f".{out.name}.partial-{os.getpid()}"
        if staging.exists():
            shutil.rmtree(staging)
        staging.mkdir()
    except OSError as err:
        raise ConfigError(f"--out {out}: cannot make the folder ({err.strerror or err}); "
                          "name a folder whose parent you can write") from None
    return staging


def run_experiment(name: str, out: str | Path, *, quick: bool = False, seed: int = 0, video: bool = False,
                   options: dict[str, str] | None = None, progress: Progress | None = None) -> Path:
    """Run experiment ``name`` and write its folder ``out``; return the folder.

    Raises:
        ConfigError: (one line, before anything runs) an unknown experiment or ``--set`` key, a
            seed outside ``0 … 2³² − 1``, or an ``out`` that cannot become a folder.
    """
    exp = get_experiment(name)
    exp.check_options(options or {})
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"--seed {seed}: give a whole number from 0 to {MAX_SEED}")
    out = Path(out).resolve()
    staging = _staging_folder(out)
    recorder = None
    try:
        recorder = VideoRecorder(staging / "video.mp4") if video else None
        ctx = ExperimentContext(out_dir=staging, quick=quick, seed=seed, video=recorder,
                                options=dict(options or {}), declared=frozenset(exp.options),
                                **({"progress": progress} if progress else {}))
        output = exp.run(ctx)
        if recorder is not None:
            recorder.close()
            recorder = None
        metrics = _jsonable(output.metrics)
        results = {**metrics, "meta": {"experiment": name, "quick": quick, "seed": seed, "version": __version__,
                                       "seed_reference": exp.seed_reference}}
        (staging / "results.json").write_text(json.dumps(results, indent=2) + "\n")
        figures = [staging / f.relative_to(staging) if f.is_relative_to(staging) else f for f in output.figures]
        report = render_report(exp.title, exp.description + f"\n\nSeed reference: {exp.seed_reference}.",
                               output.comparisons, figures, metrics, output.notes, staging)
        (staging / "report.md").write_text(report)
        if out.exists():
            shutil.rmtree(out)
        staging.rename(out)
        return out
    except BaseException:
        if recorder is not None:
            recorder.close()
        shutil.rmtree(staging, ignore_errors=True)
        raise
