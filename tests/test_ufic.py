"""Unified force-impedance control on physics: force regulation, shaping, passivity, insertion."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import BOX_TOP, make_robot
from tactile_skills import loop
from tactile_skills.config import validate
from tactile_skills.control.energy_tank import EnergyTankConfig
from tactile_skills.control.force import ForcePID, ForcePIDConfig
from tactile_skills.control.reference import Reference
from tactile_skills.control.shaping import ForceShapingConfig, ImpedanceShapingConfig
from tactile_skills.control.ufic import UFICConfig, UnifiedForceImpedance, seed_controller
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.peg_in_hole import Trial, run_trial
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import move_to
from tactile_skills.skills.press import DOWN


class PressByForce:
    """Move above the box, then hold a reference 5 mm above it and let force control press."""

    name = "press_by_force"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def __init__(self, force: float, duration: float) -> None:
        self.force = force
        self.duration = duration

    def run(self, state: RobotState) -> SkillRun[float]:
        ref = Reference.hold(state)
        state = yield from move_to(ref, state, np.array([0.5, 0.0, BOX_TOP + 0.008]), DOWN, speed=0.1)
        ref.stiffness[2] = 0.0  # the force axis: force control only
        ref.wrench_d[2] = self.force
        t0 = state.t
        forces = []
        while state.t - t0 < self.duration:
            if state.t - t0 > self.duration - 1.0:
                forces.append(float(state.wrench_ext_O[2]))
            state = yield ref
        return float(np.mean(forces))


def test_force_control_settles_on_a_flat_surface() -> None:
    robot = make_robot(tool={"type": "probe"})
    result = loop.run(robot, PressByForce(8.0, 4.0), seed_controller("force_impedance"), max_duration=15.0)
    assert result.completed, result.detail
    assert result.skill_result == pytest.approx(8.0, abs=0.3)


def test_force_pid_integral_is_clamped() -> None:
    pid = ForcePID(ForcePIDConfig(integral_limit=(1.0,) * 6))
    f_d = np.array([0, 0, 10.0, 0, 0, 0])
    for _ in range(10000):
        pid.update(f_d, np.zeros(6), 0.001)
    assert pid.integral[2] == pytest.approx(1.0)
    assert pid.output[2] == pytest.approx(10.0 + 2.0 * 10.0 + 1.0)
    before = pid.integral.copy()
    pid.update(f_d, np.zeros(6), 0.001, integrate=False)
    np.testing.assert_array_equal(pid.integral, before)


def test_tank_energy_is_logged_and_bounded_during_a_press() -> None:
    cfg = UFICConfig(tank=EnergyTankConfig(initial=0.3, minimum=0.1, maximum=1.0))
    controller = UnifiedForceImpedance(cfg, name="ufic_tank")
    robot = make_robot(tool={"type": "probe"})
    result = loop.run(robot, PressByForce(8.0, 2.0), controller, max_duration=15.0)
    energy = result.recording.signal("controller.tank_energy")
    assert energy.min() >= 0.1 - 1e-9
    assert energy.max() <= 1.0 + 1e-9
    assert np.ptp(energy) > 1e-3  # the tank really works during the press


def test_rho_imp_starts_stiff_unless_rho0_says_otherwise() -> None:
    """ρ_imp(0) = 1 (the seed's experiments start stiff), not the ρ_imp(0) = 0 printed with
    A.1 eq. (20) / A.2 eq. (7); ``rho0 = 0`` runs the printed value (control/ufic.py)."""
    state = RobotState()
    for cfg, rho0 in ((UFICConfig(), 1.0), (UFICConfig(impedance_shaping=ImpedanceShapingConfig()), 1.0),
                      (UFICConfig(impedance_shaping=ImpedanceShapingConfig(rho0=0.0)), 0.0)):
        controller = UnifiedForceImpedance(cfg)
        assert controller.rho_imp == rho0
        controller.rho_imp = 0.5
        controller.reset(state)
        assert controller.rho_imp == rho0


def test_damping_floor_must_lie_in_the_unit_interval() -> None:
    for bad in (-0.1, 1.5):
        with pytest.raises(ConfigError, match="damping_floor"):
            validate(UFICConfig, {"damping_floor": bad}, "ufic")


def test_unknown_seed_controller() -> None:
    with pytest.raises(ConfigError, match="known: impedance"):
        seed_controller("pid")


def test_adaptive_controller_gets_compliant_when_pushed_and_recovers() -> None:
    """A 20 N push on a free-space hold: S = |f_extᵀ x̃| exceeds S_t, ρ_imp falls, then recovers."""
    robot = make_robot(fixtures=[], sensors={"tau_ext_noise_std": 0.0})
    controller = UnifiedForceImpedance(UFICConfig(force=None, impedance_shaping=ImpedanceShapingConfig(),
                                                  reanchor=True))
    state = robot.read()
    ref = Reference.hold(state)
    hand = robot.model.body("hand").id
    rho = []
    for k in range(6000):
        robot.data.xfrc_applied[hand, :3] = [0.0, 20.0, 0.0] if 500 <= k < 1500 else 0.0
        robot.write(controller.torque(state, ref))
        state = robot.read()
        rho.append(controller.rho_imp)
    rho_arr = np.array(rho)
    assert rho_arr[:500].min() == 1.0
    assert rho_arr[500:1500].min() < 0.1  # compliant while pushed
    assert rho_arr[-1] > 0.95  # stiff again afterwards, from the re-anchored pose
    assert abs(state.p[1] - ref.p_d[1]) > 0.01  # it stays where the push left it


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["impedance", "force", "force_impedance", "adaptive_ufic"])
def test_quick_insertion_per_controller(controller: str) -> None:
    """Each seed controller on the peg-in-hole scene, graded from ground truth (seed A.2 Exp. 1)."""
    result = run_trial(Trial(controller, duration=16.0))
    if controller == "adaptive_ufic":
        assert result.success and result.failure is None
        assert result.peak_force_n < 15.0
        assert result.time_s is not None and 9.0 < result.time_s < 14.0
    elif controller == "impedance":
        assert result.success  # inserted; at 16 s the reference has not yet pushed it into the reflex
        assert result.time_s is not None and 9.0 < result.time_s < 14.0
    else:
        assert not result.success and result.stop_reason in ("cartesian_reflex", "tcp_speed_limit")


def test_force_shaping_form_deviation_fades_after_contact_loss() -> None:
    controller = UnifiedForceImpedance(UFICConfig(force_shaping=ForceShapingConfig(form="deviation", delta_frc=0.01)))
    robot = make_robot(fixtures=[])
    state = robot.read()
    ref = Reference.hold(state)
    ref.wrench_d[2] = 5.0  # push along TCP z (down)
    ref.p_d[2] = state.p[2] + 0.005  # the reference is 5 mm *above*: the tool has passed it along f_d
    controller.torque(state, ref)
    assert controller.rho_frc == pytest.approx(0.5, abs=1e-6)
