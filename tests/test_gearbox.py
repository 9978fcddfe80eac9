"""The gearbox (seed A.3 §4.3): the gate constrains the knob, detents hold the gears, reverse needs a press."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_skills.config import validate
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.gearbox import gear_rig
from tactile_skills.experiments.mechanism_common import guide
from tactile_skills.sim.gearbox import Gearbox

SOFT = np.array([400.0, 400.0, 400.0, 30.0, 30.0, 30.0])


def knob(gb: Gearbox, x: float, y: float, z: float = 0.0) -> tuple[np.ndarray, None]:
    return gb.knob_world(x, y, z), None


@pytest.mark.slow
def test_reverse_needs_the_press_and_is_left_without_it() -> None:
    rig = gear_rig()
    robot, gb, mech = rig.robot, rig.gearbox, rig.mech
    d, s = gb.throw, gb.plane_spacing
    guide(robot, [knob(gb, 0.0, 0.0), knob(gb, 0.0, s), knob(gb, -d, s)], SOFT)
    assert mech.gear() is None and mech.pin()[0] > -0.01  # stopped by the lockout
    guide(robot, [knob(gb, -d, s, -2.0 * gb.press_depth)], SOFT)  # press down while pushing
    assert mech.gear() == "R"
    guide(robot, [knob(gb, 0.0, s), knob(gb, d, s)], SOFT)  # out over the ramp, no press
    assert mech.gear() == "5"


@pytest.mark.slow
def test_the_gate_blocks_the_lane_inside_a_slot() -> None:
    rig = gear_rig()
    robot, gb, mech = rig.robot, rig.gearbox, rig.mech
    guide(robot, [knob(gb, gb.throw, gb.plane_spacing)], SOFT)  # straight from 3 toward 5
    assert mech.gear() == "3"


@pytest.mark.slow
def test_detents_hold_a_gear_against_a_small_push() -> None:
    rig = gear_rig()
    robot, gb, mech = rig.robot, rig.gearbox, rig.mech
    small = 0.6 * gb.detent_force / SOFT[0]
    guide(robot, [(gb.knob_world(gb.throw - small, 0.0), None)], SOFT)
    assert abs(mech.pin()[0] - gb.throw) < 0.003
    guide(robot, [knob(gb, 0.0, 0.0)], SOFT)
    assert abs(mech.pin()[0]) < 0.004 and mech.gear() is None


def test_gear_map_and_bad_yaml() -> None:
    gb = Gearbox(name="g")
    assert set(gb.gear_positions) == {"1", "2", "3", "4", "5", "R"}
    assert gb.gear_positions["R"] == (-gb.throw, gb.plane_spacing)
    with pytest.raises(ConfigError) as err:
        validate(Gearbox, {"type": "gearbox", "name": "g", "lockout_clearance": 0.013}, "gearbox.yaml")
    assert "\n" not in str(err.value)
