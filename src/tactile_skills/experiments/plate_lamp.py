"""Seed A.3 §4.4: a licence-plate lamp, disassembly learned and assembly by the reversed graph — ``plate-lamp``.

The robot holds the cover of the lamp (:mod:`tactile_skills.sim.plate_lamp`): the cover's and the
bulb's disassembly graphs; between them the operator's moves (scripted, reported as
human-demonstrated); Q-learning of the bulb's sequence on its graph, which the disassembly
executes; then assembly by the reversed plans (replayed stiffer, :data:`ASSEMBLY_STIFFNESS`, and
ended by a press) and the reversed operator moves, graded by the clip and the bulb's notch.

What the robot is told: nothing about the lamp's states. Each part's goal is a lift above where
the robot measured the part at the start (:data:`COVER_LIFT`, :data:`BULB_LIFT`); the operator's
moves are the person's (they take the cover to the tray and the robot to the bulb). The rig,
the Q-learning statistics and the figures are shared with the other mechanisms
(:mod:`~tactile_skills.experiments.mechanism_common`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from tactile_skills.control.csf import CSFController
from tactile_skills.experiments.base import ExperimentContext, ExperimentOutput, experiment
from tactile_skills.experiments.mechanism_common import (
    CONSTANT_REWARD,
    SEEDS,
    build_robot,
    fmt,
    graph_figure,
    guide,
    learn_graph_task,
    stats,
)
from tactile_skills.geometry.rotations import FloatArray, matrix_from_quat
from tactile_skills.learning.discovery import DiscoveryConfig, discover
from tactile_skills.learning.graph import EdgeKey, TaskGraph, Trajectory
from tactile_skills.learning.physical import ConstraintExplorer, ExplorerConfig, GoalPredicate
from tactile_skills.learning.qlearning import GraphEnvironment, QLearningConfig, shortest_path_plan
from tactile_skills.log.report import Comparison
from tactile_skills.sim.mujoco_robot import MujocoRobot
from tactile_skills.sim.plate_lamp import PlateLamp, PlateLampMechanism

#: Cover: pull, tilt about ±y, and pull while tilting (seed A.3 §4.4: "a force in the z direction
#: and a torque around the y axis").
COVER_DIRECTIONS = ((0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, -1.0, 0.0),
                    (0.0, 0.0, 1.0, 0.0, 1.0, 0.0), (0.0, 0.0, 1.0, 0.0, -1.0, 0.0))
#: Bulb: push, pull, turn both ways about z (seed A.3 §4.4).
BULB_DIRECTIONS = ((0.0, 0.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
                   (0.0, 0.0, 0.0, 0.0, 0.0, -1.0))
COVER_LIFT = 0.01
BULB_LIFT = 0.025
COVER_DISCOVERY = DiscoveryConfig(path_tolerance=0.004, node_tolerance=0.008, min_divergence=0.008,
                                  rotation_scale=0.02, explore_goal=False)
BULB_DISCOVERY = DiscoveryConfig(path_tolerance=0.0015, node_tolerance=0.0025, min_divergence=0.003,
                                 rotation_scale=0.02, explore_goal=False)
BULB_EXPLORER = ExplorerConfig(speed=0.02, angular_speed=0.3, start_distance=0.003, start_angle=0.25, start_time=1.2,
                               stall_distance=0.0008, sample_distance=0.0008, sample_angle=0.02)
#: Q-learning episodes of the bulb's sequence.
BULB_EPISODES = 12
#: True key states: cover seated, cover off; bulb locked, pushed in, turned, out.
LAMP_NODES_TRUE = {"cover": 2, "bulb": 4}
#: Press that clips the cover back on at the end of the assembly (m below the seated pose).
SEAT_PRESS = 0.003
#: Replay stiffness of the assembly (N/m ×3, N·m/rad ×3), double the discovery's translational
#: 1500 N/m (still within the Panda's Cartesian impedance). Pressing the bulb back down its entry
#: leg works against the socket's spring and the bulb's friction (~4 N): at 1500 N/m the replay
#: leaves the pins ~1.2 mm above the horizontal leg, where the tooth blocks the turn back.
ASSEMBLY_STIFFNESS = (3000.0, 3000.0, 3000.0, 60.0, 60.0, 60.0)
#: Stiffness of the final press (N/m ×3, N·m/rad ×3) and how long it is held (s): soft in
#: orientation, so that the cover, re-grasped from the tray with a slightly different hold, is
#: turned flat by the base.
SEAT_PRESS_STIFFNESS = (3000.0, 3000.0, 3000.0, 2.0, 2.0, 2.0)
SEAT_PRESS_HOLD = 1.0


def lamp_rig() -> tuple[MujocoRobot, PlateLamp, PlateLampMechanism]:
    lamp = PlateLamp(name="lamp")
    robot, fixture = build_robot(lamp, lamp.cover_grip)
    mech = fixture.attach(robot)
    robot.read()
    mech.cover_grasp.close(robot.data)
    return robot, fixture, mech


def _lifted(z0: float, lift: float) -> GoalPredicate:
    def goal(p: FloatArray, q: FloatArray) -> bool:
        return float(p[2]) >= z0 + lift

    return goal


def _world(lamp: PlateLamp, local: Sequence[float]) -> FloatArray:
    return np.asarray(lamp.pos) + matrix_from_quat(lamp.quat) @ np.asarray(local, dtype=float)


def _reversed(graph: TaskGraph, plan: Sequence[EdgeKey]) -> list[Trajectory]:
    """The trajectories of a disassembly plan start → goal, reversed: goal → start (assembly)."""
    return [graph.edge(k).trajectory.reversed() for k in reversed(plan)]


@experiment("plate-lamp", "Licence-plate lamp: disassembly learned, assembly by the reversed graph",
            "seed A.3 §4.4, Fig. 12")
def plate_lamp_experiment(ctx: ExperimentContext) -> ExperimentOutput:
    """The robot holds the cover of a licence-plate lamp, clipped by two side pins that let go only
    under a pull plus a twist, and discovers the cover's removal; the operator (scripted,
    human-demonstrated) puts the cover on a tray and guides the robot to the bayonet bulb, whose
    graph (push, turn, pull; a push while turned leads back) the robot discovers. Q-learning on the
    graph finds the bulb's sequence (constant reward; the seed's 20/k is reported beside it), and
    the learned plan removes the bulb. Assembly executes the reversed bulb plan, the reversed
    operator moves and the reversed cover removal with a final press; the truth grades the clip
    and the bulb's notch."""
    robot, lamp, mech = lamp_rig()
    demos: list[dict[str, Any]] = []
    z0 = robot.read().p[2]
    ctx.progress("discovering the cover's removal", 0.05)
    cover_ex = ConstraintExplorer(robot, CSFController(), _lifted(z0, COVER_LIFT))
    cover = discover(cover_ex, COVER_DIRECTIONS, [(0.0,) * 6], COVER_DISCOVERY)
    if cover.graph.goal is None:
        raise RuntimeError("the cover did not come off during the discovery")
    cover_plan = shortest_path_plan(cover.graph)
    cover_back = _reversed(cover.graph, cover_plan)
    cover_ex.reset()
    for key in cover_plan:
        cover_ex.execute(cover.graph.edge(key).trajectory)
    cover_off = not mech.cover_on()
    ctx.progress("operator: cover to the tray, robot to the bulb", 0.3)
    p_off, q_off = cover_ex.pose()
    # set down onto the tray (pressed 1 mm into it), so that letting go does not drop the cover and
    # the robot takes it back with the hold it had
    tray = _world(lamp, lamp.tray_top) + np.array([0.0, 0.0, lamp.cover_size[2] - 0.001])
    t = guide(robot, [(p_off + np.array([0.0, 0.0, 0.03]), None), (tray + np.array([0.0, 0.0, 0.03]), q_off),
                      (tray, q_off)])
    mech.cover_grasp.open(robot.data)
    p_tray, q_tray = robot.read().p.copy(), robot.read().quat.copy()
    bulb_grip = _world(lamp, lamp.bulb_grip)
    t += guide(robot, [(p_tray + np.array([0.0, 0.0, 0.05]), None), (bulb_grip + np.array([0.0, 0.0, 0.04]), q_off),
                       (bulb_grip, q_off)])
    mech.bulb_grasp.close(robot.data)
    demos.append({"transition": "cover to the tray, robot to the bulb", "robot_time_s": t})
    ctx.progress("discovering the bulb's bayonet", 0.45)
    zb = robot.read().p[2]
    bulb_ex = ConstraintExplorer(robot, CSFController(), _lifted(zb, BULB_LIFT), BULB_EXPLORER)
    bulb = discover(bulb_ex, BULB_DIRECTIONS, [(0.0,) * 6], BULB_DISCOVERY)
    if bulb.graph.goal is None:
        raise RuntimeError("the bulb did not come out during the discovery")
    ctx.progress("Q-learning the bulb's sequence", 0.6)
    optimal = len(shortest_path_plan(bulb.graph))
    env = GraphEnvironment(bulb.graph)
    seed_reward = learn_graph_task(env, QLearningConfig(), optimal, BULB_EPISODES)
    held = learn_graph_task(env, CONSTANT_REWARD, optimal, BULB_EPISODES)
    if held.plan is None:
        raise RuntimeError(f"Q-learning found no decided bulb sequence in {BULB_EPISODES} episodes")
    bulb_plan = held.plan
    bulb_back = _reversed(bulb.graph, bulb_plan)
    bulb_ex.reset()
    for key in bulb_plan:
        bulb_ex.execute(bulb.graph.edge(key).trajectory)
    bulb_out = mech.bulb_out()
    disassembled = cover_off and bulb_out
    ctx.progress("assembly by the reversed graph", 0.75)
    for explorer in (cover_ex, bulb_ex):
        explorer.config = explorer.config.model_copy(update={"follow_stiffness": ASSEMBLY_STIFFNESS})
    for trajectory in bulb_back:
        bulb_ex.execute(trajectory)
    mech.bulb_grasp.open(robot.data)
    p_bulb, _ = bulb_ex.pose()
    t = guide(robot, [(p_bulb + np.array([0.0, 0.0, 0.04]), None), (p_tray + np.array([0.0, 0.0, 0.03]), q_tray),
                      (p_tray, q_tray)])
    mech.cover_grasp.close(robot.data)
    t += guide(robot, [(p_tray + np.array([0.0, 0.0, 0.03]), None), (p_off, q_off)])
    demos.append({"transition": "robot to the cover on the tray, cover back over the base", "robot_time_s": t})
    for trajectory in cover_back:
        cover_ex.execute(trajectory)
    # the press: from where the reversed removal ended to below the seated pose the robot measured
    # at the start of the discovery, soft in orientation so that the base aligns the cover
    cover_ex.config = cover_ex.config.model_copy(update={"follow_stiffness": SEAT_PRESS_STIFFNESS,
                                                         "settle_time": SEAT_PRESS_HOLD})
    p_end, q_end = cover_ex.pose()
    seated = cover.graph.state(cast(int, cover.graph.start))
    cover_ex.execute(Trajectory(np.array([0.0, 1.0]),
                                np.vstack((p_end, seated.position - [0.0, 0.0, SEAT_PRESS])),
                                np.vstack((q_end, seated.orientation))))
    mech.cover_grasp.open(robot.data)
    guide(robot, [(robot.read().p + np.array([0.0, 0.0, 0.03]), None)])
    truth = mech.truth()
    assembled = bool(truth["cover_on"] and truth["bulb_seated"])
    nodes_found = len(cover.graph) + len(bulb.graph)
    c = stats(held.converged)
    metrics: dict[str, Any] = {
        "nodes_found": nodes_found,
        "nodes_true": sum(LAMP_NODES_TRUE.values()),
        "nodes": {"cover": {"found": len(cover.graph), "true": LAMP_NODES_TRUE["cover"]},
                  "bulb": {"found": len(bulb.graph), "true": LAMP_NODES_TRUE["bulb"]}},
        "exploration_time_s": cover.exploration_time_s + bulb.exploration_time_s,
        "episodes_to_converge": {**c, "per_seed": held.converged, "optimal_steps": optimal,
                                 "reward": "constant 20 (the seed's 20/k: seed_reward_episodes_to_converge)"},
        "seed_reward_episodes_to_converge": {**stats(seed_reward.converged), "per_seed": seed_reward.converged},
        "episodes": BULB_EPISODES,
        "bulb_plan": [list(k) for k in bulb_plan],
        "disassembly_success": disassembled,
        "assembly_success": assembled,
        "truth_after_assembly": truth,
        "human_demonstrated": demos,
        "safety_stops": cover_ex.safety_stops + bulb_ex.safety_stops,
    }
    figures = [
        graph_figure(ctx, cover, (0, 2), "cover removal (x-z)", "lamp_cover_graph.png"),
        graph_figure(ctx, bulb, (0, 2), "bulb removal (x-z; turns are drawn in place)", "lamp_bulb_graph.png"),
    ]
    comparisons = [
        Comparison("disassembly graph found", f"cover {len(cover.graph)}, bulb {len(bulb.graph)} nodes",
                   "trivial cover graph; bulb push-turn-pull with one decision (Fig. 12)", ""),
        Comparison("assembly by the reversed graph", "succeeds" if assembled else "fails", "succeeds",
                   "graded by the simulator: cover clipped, bulb in its notch"),
        Comparison("Q-learning episodes for the bulb, r = 20 / r = 20/k",
                   f"{fmt(c)} / {fmt(stats(seed_reward.converged))}", "—",
                   f"first episode after which the decided greedy plan stays shortest, {SEEDS} seeds"),
    ]
    notes = ["Human-demonstrated transitions (seed Fig. 12 violet states) are scripted impedance moves: "
             + "; ".join(d["transition"] for d in demos) + ".",
             "The bulb stays on the socket's axis (slide and hinge joints); the seed's robot aligned it by compliance.",
             f"Assembly replays run at {ASSEMBLY_STIFFNESS[0]:g} N/m (the discovery's: "
             f"{ExplorerConfig().follow_stiffness[0]:g} N/m) and the cover is pressed {SEAT_PRESS * 1e3:g} mm "
             f"below its seat for {SEAT_PRESS_HOLD:g} s, soft in orientation (not in the seed)."]
    return ExperimentOutput(metrics=metrics, comparisons=comparisons, figures=figures, notes=notes)

