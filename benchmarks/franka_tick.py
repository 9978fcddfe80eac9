"""Per-tick time of our code on the pylibfranka backend, against franky-sim on loopback.

Usage: ``python benchmarks/franka_tick.py [--pin] [--no-cpu-latency]``. Starts franky-sim the
way the end-to-end tests do (``tests/test_franka_e2e.py``: its own venv, a fresh server on a
free loopback address), runs a Cartesian impedance move and hold through :class:`FrankaRobot`
and prints :meth:`FrankaRobot.tick_timing` (wall-clock and thread CPU time, µs) as JSON.

``--pin`` puts the simulator on CPU 1 and this process on CPU 0 (on a real setup the robot is
another machine and the control thread has its core to itself). ``--no-cpu-latency`` runs
without the PM QoS CPU latency request (``FrankaConfig.cpu_latency_us = None``).

``replay`` repeats the same run on the states recorded live, through the same
``FrankaRobot`` code and the real libfranka model, but without waiting for the network and
without sending: the time of the same work with warm caches. The difference to the live figure
is what the millisecond of waiting costs on this machine (the simulator works on the other core
meanwhile). ``replay_numpy_map`` replays them once more with the state mapping as it was before
its kernel (``tests/state_oracles.py``, ``NumpyFrankaMap``), so ``replay`` against it is the
kernel's before/after in one run. Needs the ``franka`` extra.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

# the franky-sim launcher and its venv are the end-to-end tests' (tests/test_franka_e2e.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import test_franka_e2e as e2e
from state_oracles import NumpyFrankaMap
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.robot.franka import FrankaRobot, TickTiming


class Recorded:
    """Wraps libfranka's active control: passes every call on and keeps the states read."""

    def __init__(self, control: Any) -> None:
        self.control = control
        self.states: list[Any] = []

    def readOnce(self) -> tuple[Any, Any]:
        s, period = self.control.readOnce()
        self.states.append(s)
        return s, period

    def writeOnce(self, cmd: Any) -> None:
        self.control.writeOnce(cmd)


class Replay:
    """Serves recorded states at once and sends nothing."""

    def __init__(self, states: list[Any]) -> None:
        self.states = iter(states)

    def readOnce(self) -> tuple[Any, None]:
        return next(self.states), None

    def writeOnce(self, cmd: Any) -> None:
        pass


def figures(t: TickTiming) -> dict[str, float]:
    return {"median_us": round(t.median_us, 1), "p99_us": round(t.p99_us, 1), "max_us": round(t.max_us, 1),
            "cpu_median_us": round(t.cpu_median_us, 1), "cpu_p99_us": round(t.cpu_p99_us, 1)}


def run_moves(robot: FrankaRobot) -> bool:
    skill = e2e.Moves((0.03, -0.04, -0.03), (0.0, 0.0, 0.0), hold_s=2.0, k=3000.0)
    return loop.run(robot, skill, CartesianImpedance(), max_duration=20.0, safety=robot.safety).completed


def main(pin: bool, cpu_latency: bool) -> dict[str, object]:
    changes = {} if cpu_latency else {"cpu_latency_us": None}
    with tempfile.TemporaryDirectory() as tmp, e2e.franky_sim(e2e.VENV / "bin" / "python", Path(tmp)) as sim:
        if pin:
            subprocess.run(["taskset", "-a", "-p", "2", str(sim.proc.pid)], check=True, capture_output=True)
            os.sched_setaffinity(0, {0})
        with FrankaRobot(e2e.franka_config(sim.host, **changes)) as robot:
            control = robot._control
            robot._control = recorded = Recorded(control)
            completed = run_moves(robot)
            live = robot.tick_timing()
            robot._control = Replay(recorded.states)
            run_moves(robot)
            replay = robot.tick_timing(since=live.ticks)
            # the same replay with the mapping before its kernel (its own state object)
            new_map, new_state = robot._map, robot.state
            old_map = NumpyFrankaMap()
            old_map._t_origin = new_map.t_origin
            robot._map, robot.state = old_map, old_map.state  # type: ignore[assignment]
            robot._control = Replay(recorded.states)
            since = robot.ticks
            run_moves(robot)
            replay_numpy = robot.tick_timing(since=since)
            robot._map, robot.state = new_map, new_state
            robot._control = control
            out: dict[str, object] = {"pinned": pin, "cpu_latency_held": robot.cpu_latency_held,
                                      "completed": completed, "ticks": live.ticks, "live": figures(live),
                                      "replay": figures(replay), "replay_numpy_map": figures(replay_numpy),
                                      "min_control_command_success_rate": robot.min_success_rate}
    return out


if __name__ == "__main__":
    print(json.dumps(main("--pin" in sys.argv, "--no-cpu-latency" not in sys.argv)))
