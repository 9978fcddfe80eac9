"""The door (seed A.3 §4.2, Fig. 8): latch and hook block it by contact; lifting the handle turns the hook up,
where it stays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile_skills.config import validate
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.door import DoorRig, door_rig
from tactile_skills.experiments.mechanism_common import guide
from tactile_skills.sim.door import Door

#: A soft hand for the scripted pushes (N/m, N·m/rad): at most ~30 N against a locked door.
SOFT = np.array([300.0, 300.0, 300.0, 30.0, 30.0, 30.0])


def press_and_pull(rig: DoorRig, pull_deg: float = 25.0) -> float:
    """Press the handle down, pull the door toward the robot; return the door angle (deg)."""
    door = rig.door
    down = -math.radians(door.handle_down_deg + 5.0)
    guide(rig.robot, [(door.grip_world(0.0, down), None)], SOFT)
    guide(rig.robot, [(door.grip_world(math.radians(pull_deg), down), None)], SOFT)
    return math.degrees(rig.mech.door_angle())


def lift(rig: DoorRig) -> None:
    """Lift the handle to its upper stop and let it come back to horizontal."""
    door = rig.door
    guide(rig.robot, [(door.grip_world(0.0, math.radians(door.handle_up_deg + 5.0)), None),
                      (door.grip_world(0.0, 0.0), None)], SOFT)


@pytest.mark.slow
def test_locked_door_opens_only_after_the_hook_is_thrown() -> None:
    rig = door_rig(locked=True)
    assert rig.mech.locked()
    assert press_and_pull(rig) < 1.0
    guide(rig.robot, [(rig.door.grip_world(0.0, 0.0), None)], SOFT)
    lift(rig)
    assert not rig.mech.locked()
    assert press_and_pull(rig) > 15.0


@pytest.mark.slow
def test_the_hook_stays_up_whatever_the_handle_does_next() -> None:
    rig = door_rig(locked=True)
    lift(rig)
    lift(rig)  # a second lift does not lock it again (no push-push cam)
    assert not rig.mech.locked() and not rig.mech.lock_set
    assert press_and_pull(rig) > 15.0
    rig.explorer.reset()
    rig.mech.set_lock(True)  # a reset puts the detent back with the hook
    assert rig.mech.locked() and press_and_pull(rig) < 1.0


@pytest.mark.slow
def test_pull_with_the_handle_horizontal_is_held_by_the_latch() -> None:
    rig = door_rig(locked=False)
    guide(rig.robot, [(rig.door.grip_world(math.radians(25.0), 0.0), None)], SOFT)
    assert math.degrees(rig.mech.door_angle()) < 1.0


def test_grip_geometry_and_goal_angle() -> None:
    door = Door(name="d", pos=(0.5, -0.3, 0.0))
    assert door.opening_angle(door.grip_world(math.radians(20.0), -math.radians(door.handle_down_deg))) == (
        pytest.approx(math.radians(20.0)))
    assert np.allclose(door.grip_world(), np.asarray(door.pos) + np.asarray(door.grip))
    assert 10.0 < door.latch_release_deg < door.handle_down_deg


def test_bad_door_yaml_is_one_line() -> None:
    with pytest.raises(ConfigError) as err:
        validate(Door, {"type": "door", "name": "d", "handle_height": 0.02}, "door.yaml")
    assert "\n" not in str(err.value) and "handle_height" in str(err.value)
