"""Per-tick time of our code on the pylibfranka backend, against franky-sim on loopback.

Usage: ``python benchmarks/franka_tick.py [--pin]``. Starts franky-sim the way the end-to-end
tests do (``tests/test_franka_e2e.py``: its own venv, a fresh server on a free loopback address),
runs a Cartesian impedance move and hold through :class:`FrankaRobot` and prints
:meth:`FrankaRobot.tick_timing` (wall-clock and thread CPU time, µs) as JSON. ``--pin`` puts the
simulator on CPU 1 and this process on CPU 0. Needs the ``franka`` extra.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# the franky-sim launcher and its venv are the end-to-end tests' (tests/test_franka_e2e.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import test_franka_e2e as e2e
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.robot.franka import FrankaRobot


def main(pin: bool) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp, e2e.franky_sim(e2e.VENV / "bin" / "python", Path(tmp)) as sim:
        if pin:
            subprocess.run(["taskset", "-a", "-p", "2", str(sim.proc.pid)], check=True, capture_output=True)
            os.sched_setaffinity(0, {0})
        with FrankaRobot(e2e.franka_config(sim.host)) as robot:
            skill = e2e.Moves((0.03, -0.04, -0.03), (0.0, 0.0, 0.0), hold_s=2.0, k=3000.0)
            result = loop.run(robot, skill, CartesianImpedance(), max_duration=20.0, safety=robot.safety)
            t = robot.tick_timing()
            return {"pinned": pin, "completed": result.completed, "ticks": t.ticks,
                    "median_us": round(t.median_us, 1), "p99_us": round(t.p99_us, 1), "max_us": round(t.max_us, 1),
                    "cpu_median_us": round(t.cpu_median_us, 1), "cpu_p99_us": round(t.cpu_p99_us, 1),
                    "min_control_command_success_rate": robot.min_success_rate}


if __name__ == "__main__":
    print(json.dumps(main("--pin" in sys.argv)))
