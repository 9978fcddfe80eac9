"""Reproductions of the seed's experiments, one module each, registered by name."""

from __future__ import annotations

import importlib

#: Experiment modules, imported on demand so the CLI starts fast.
MODULES = ("press_box", "peg_in_hole", "polishing", "maze", "levering", "device_tasks", "door", "gearbox",
           "plate_lamp", "sensing", "robustness")


def load_all() -> None:
    """Import every experiment module so its experiments are registered."""
    for module in MODULES:
        importlib.import_module(f"tactile_skills.experiments.{module}")
