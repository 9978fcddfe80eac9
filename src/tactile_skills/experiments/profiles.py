"""Options every experiment that runs the simulated arm can take: the force-sensing profile."""

from __future__ import annotations

from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.robot.sensing import PROFILES, SensorConfig, sensor_profile

#: Help text of the ``sensing`` option, for ``@experiment(options={"sensing": SENSING_HELP})``.
SENSING_HELP = f"force-sensing profile of the simulated arm: {', '.join(PROFILES)} (default: the scene's)"


def sensing_option(ctx: ExperimentContext) -> SensorConfig | None:
    """The profile of ``--set sensing=NAME``, or ``None`` (keep the scene's ``sensors:``).

    An experiment that does not declare the option gets ``None``: the runner refuses the key
    before the run, so there is nothing to read. An unknown name is a one-line ConfigError.
    """
    if ctx.declared is not None and "sensing" not in ctx.declared:
        return None
    name = ctx.option("sensing", "")
    return sensor_profile(name) if name else None
