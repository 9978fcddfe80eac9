"""``--set key=value`` options of experiments: validated, with one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.learning.qlearning import QLearningConfig


def test_options_are_validated_into_a_config_and_bad_values_fail_in_one_line(tmp_path: Path) -> None:
    ctx = ExperimentContext(out_dir=tmp_path, options={"alpha": "0.2", "epsilon": "x", "traces": "peng"})
    base = QLearningConfig(kappa=3)
    config = ctx.config_options(QLearningConfig, base, ("alpha",))
    assert (config.alpha, config.kappa) == (0.2, 3)  # the option over the experiment's base
    with pytest.raises(ConfigError, match=r"^--set: epsilon: Input should be a valid number"):
        ctx.config_options(QLearningConfig, base, ("alpha", "epsilon"))
    with pytest.raises(ConfigError, match=r"^--set: traces: Input should be 'watkins' or 'naive'"):
        ctx.config_options(QLearningConfig, base, ("traces",))


def test_a_numeric_option_names_itself_when_it_is_not_a_number(tmp_path: Path) -> None:
    ctx = ExperimentContext(out_dir=tmp_path, options={"cell": "wide", "s_max": "2.5"})
    with pytest.raises(ConfigError, match=r"^--set cell=wide: cell must be a number$"):
        ctx.float_option("cell", 0.05)
    assert ctx.float_option("s_max", 1.0) == 2.5
    assert ctx.float_option("missing", 0.05) == 0.05
