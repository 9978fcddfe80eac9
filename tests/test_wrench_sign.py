"""The external wrench: sign (environment on tool, at the TCP), frames, and accuracy against physics."""

from __future__ import annotations

import mujoco
import numpy as np

from conftest import BOX_TOP, make_robot
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.log.recorder import Recorder
from tactile_skills.sim.truth import ContactForceProbe
from tactile_skills.skills.press import PressSkill


def test_pressing_down_gives_positive_z_and_matches_the_contact_force() -> None:
    # Sign convention and estimate-equals-contact-force within 0.5 N: a property of the exact
    # model, so the ideal profile (franka's free-motion offset alone is a few newtons).
    robot = make_robot(tool={"type": "probe"}, ft_sensor=True, sensors={"profile": "ideal"})
    controller = CartesianImpedance()
    skill = PressSkill([0.5, 0.0, BOX_TOP + 0.01], force=10.0, press_time=2.0, measure_window=1.0)
    recorder = Recorder(controller.signal_names, skill.signal_names)
    recorder.add_probe("contact", ("fx", "fy", "fz"), ContactForceProbe(robot, ["tool"]))
    result = loop.run(robot, skill, controller, max_duration=20.0, recorder=recorder)
    assert result.completed, result.detail
    rec = result.recording
    assert rec is not None
    pressing = rec.phases == "press"
    t = rec.t
    settled = pressing & (t > t[pressing][0] + 1.0)
    true_f = np.c_[rec.signal("truth.contact.fx"), rec.signal("truth.contact.fy"), rec.signal("truth.contact.fz")]
    est = rec.signal("state.wrench_ext_O")
    # Sign: the box pushes the tool up, so F_ext,z > 0 in O.
    assert true_f[settled, 2].mean() > 9.0
    assert est[settled, 2].mean() > 9.0
    # The estimate through the Jacobian agrees with the solver's contact force within 0.5 N.
    assert np.abs(est[settled, :3] - true_f[settled]).max() < 0.5
    # The commanded 10 N reaches the box within 0.2 N after 1 s.
    assert abs(true_f[settled, 2].mean() - 10.0) < 0.2
    # In the TCP frame (z pointing down into the box) the same force is negative z.
    assert rec.signal("state.wrench_ext_tcp[2]")[settled].mean() < -9.0
    # The flange F/T sensor, compensated for the payload and moved to the TCP, agrees.
    ft_z = rec.signal("state.wrench_ft_tcp[2]")[settled]
    assert np.abs(ft_z - rec.signal("state.wrench_ext_tcp[2]")[settled]).max() < 0.6
    assert skill.force - 0.2 < result.skill_result.force_mean < skill.force + 0.2


def test_an_applied_push_is_measured_with_its_sign_and_lever_arm() -> None:
    """A 5 N push along +x at the TCP reads F_ext = (+5, 0, 0) with no moment at the TCP."""
    # Sign and lever arm to 0.05 N / 0.02 N·m: checks the Jacobian mapping, so the exact,
    # noise-free model (the franka profile's model error and friction would read several N).
    robot = make_robot(tool={"type": "probe"}, fixtures=[], sensors={"profile": "ideal", "tau_ext_noise_std": 0.0})
    tool = robot.model.body("tool").id

    class Push:
        def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
            data.xfrc_applied[tool] = 0.0
            force = np.array([5.0, 0.0, 0.0])
            tcp = data.site_xpos[robot.scene.tcp_site]
            com = data.xipos[tool]
            data.xfrc_applied[tool, :3] = force
            data.xfrc_applied[tool, 3:] = np.cross(tcp - com, force)  # the push acts at the TCP

        def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
            pass

    robot.add_mechanism(Push())
    controller = CartesianImpedance()
    state = robot.read()
    from tactile_skills.control.reference import Reference

    ref = Reference.hold(state)
    for _ in range(1500):
        robot.write(controller.torque(state, ref))
        state = robot.read()
    np.testing.assert_allclose(state.wrench_ext_O[:3], [5.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(state.wrench_ext_O[3:], 0.0, atol=0.02)
    # The impedance spring balances it: the TCP moved along +x by about F/K = 5 mm.
    assert 0.003 < state.p[0] - ref.p_d[0] < 0.007
