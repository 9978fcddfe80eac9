"""Shared test setup: the offline Menagerie copy, headless rendering, common scenes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# Property tests draw the same examples on every run, so CI results are reproducible.
settings.register_profile("reproducible", derandomize=True, deadline=None)
settings.load_profile("reproducible")

_SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "menagerie"
if "MENAGERIE_ROOT" not in os.environ and _SHARED.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(_SHARED)
os.environ.setdefault("MUJOCO_GL", "egl")

from tactile_skills.sim.mujoco_robot import MujocoRobot  # noqa: E402
from tactile_skills.sim.scene import Scene, SceneConfig  # noqa: E402

TABLE_AND_BOX = [
    {"type": "table", "name": "table", "pos": [0.55, 0.0, 0.0], "size": [0.6, 0.9, 0.04]},
    {"type": "box", "name": "box", "pos": [0.5, 0.0, 0.04], "size": [0.12, 0.12, 0.06]},
]
BOX_TOP = 0.1


def make_robot(tool: dict | None = None, fixtures: list | None = None, ft_sensor: bool = False,
               sensors: dict | None = None, seed: int = 0, **robot: object) -> MujocoRobot:
    cfg = SceneConfig.model_validate({
        "robot": {"tool": tool, "ft_sensor": ft_sensor, **robot},
        "sensors": sensors or {},
        "fixtures": TABLE_AND_BOX if fixtures is None else fixtures,
    })
    return MujocoRobot(Scene.from_config(cfg), seed=seed)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
