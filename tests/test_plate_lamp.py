"""The licence-plate lamp (seed A.3 §4.4): pins freed by pull plus twist, a push-turn-pull bayonet."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from tactile_skills.config import validate
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.mechanism_common import guide
from tactile_skills.experiments.plate_lamp import lamp_rig
from tactile_skills.geometry.rotations import quat_from_rotvec, quat_multiply
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.plate_lamp import PlateLamp, PlateLampMechanism

#: A soft hand for pushes that the socket blocks (N/m, N·m/rad).
SOFT = np.array([300.0, 300.0, 300.0, 5.0, 5.0, 5.0])
#: Turn allowed beyond the notch's free play when the soft hand twists the bulb against the
#: tooth (rad): the hand's 5 N·m/rad over the ~26° it lags press each pin on the tooth with ~90 N,
#: under which MuJoCo's hard contacts yield ~0.26 mm; 0.4 mm at the pins' 12 mm radius, a third
#: of the pin's radius, keeps the pin beside the tooth.
PIN_YIELD = 0.0004 / 0.012


def wrench(robot: MujocoRobot, force: tuple[float, float, float], torque: tuple[float, float, float],
           seconds: float = 0.5) -> None:
    """Hold the pose under impedance and push with a feed-forward wrench (O)."""
    state = robot.read()
    ctrl, ref = CartesianImpedance(), Reference.hold(state)
    ref.wrench_ff[:3], ref.wrench_ff[3:] = force, torque
    for _ in range(round(seconds / robot.dt)):
        robot.write(ctrl.torque(state, ref))
        state = robot.read()


@pytest.mark.parametrize(("force", "torque", "released"), [
    ((0.0, 0.0, 11.0), (0.0, 0.0, 0.0), False),
    ((0.0, 0.0, 0.0), (0.0, 3.0, 0.0), False),
    ((0.0, 0.0, 11.0), (0.0, 1.0, 0.0), True),
])
def test_side_pins_release_only_with_pull_and_twist(force: tuple[float, float, float],
                                                    torque: tuple[float, float, float], released: bool) -> None:
    robot, _, mech = lamp_rig()
    wrench(robot, force, torque)
    assert mech.cover_on() is not released


def bulb_in_hand() -> tuple[MujocoRobot, PlateLamp, PlateLampMechanism]:
    """The cover taken off (put aside by the simulator) and the robot holding the bulb."""
    robot, lamp, mech = lamp_rig()
    m, d = robot.model, robot.data
    mech.cover_grasp.open(d)
    for eq in mech.pins.ids:
        d.eq_active[eq] = 0
    adr = int(m.joint(f"{lamp.name}_cover_free").qposadr[0])
    d.qpos[adr:adr + 3] += (0.3, 0.3, 0.0)
    mujoco.mj_forward(m, d)
    grip = np.asarray(lamp.pos) + np.asarray(lamp.bulb_grip)
    q = robot.read().quat.copy()
    guide(robot, [(grip + np.array([0.0, 0.0, 0.02]), q), (grip, q)])
    mech.bulb_grasp.close(d)
    return robot, lamp, mech


def turn(q0: np.ndarray, deg: float) -> np.ndarray:
    return quat_multiply(quat_from_rotvec([0.0, 0.0, math.radians(deg)]), q0)


@pytest.mark.slow
def test_bayonet_needs_push_turn_pull_and_reassembles() -> None:
    robot, lamp, mech = bulb_in_hand()
    state = robot.read()
    p0, q0 = state.p.copy(), state.quat.copy()
    down = p0 - np.array([0.0, 0.0, 2.0 * lamp.push_depth])  # pressed against the slot's floor
    guide(robot, [(p0 + np.array([0.0, 0.0, 0.01]), q0)], SOFT)
    assert abs(mech.bulb_height()) < 0.001  # the notch holds it
    guide(robot, [(p0, turn(q0, lamp.turn_deg))], SOFT)
    assert mech.bulb_angle() < lamp.notch_play + PIN_YIELD  # no turn without the push: the tooth holds it
    assert mech.bulb_height() > 0.0  # nor did the turn press it down towards the horizontal leg
    guide(robot, [(p0, q0)])
    turned = turn(q0, lamp.turn_deg)
    guide(robot, [(down, q0), (down, turned), (p0 + np.array([0.0, 0.0, 0.03]), turned)])
    assert mech.bulb_out()
    guide(robot, [(down, turn(q0, lamp.turn_deg)), (down, q0), (p0, q0)])
    mech.bulb_grasp.open(robot.data)
    guide(robot, [(p0 + np.array([0.0, 0.0, 0.02]), q0)])
    assert mech.bulb_seated()


def test_bad_lamp_yaml_is_one_line() -> None:
    with pytest.raises(ConfigError) as err:
        validate(PlateLamp, {"type": "plate_lamp", "name": "l", "cover_size": [0.2, 0.04, 0.03]}, "lamp.yaml")
    assert "\n" not in str(err.value) and "cover" in str(err.value)
