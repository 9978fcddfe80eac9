"""End to end: :class:`FrankaRobot` over the real libfranka protocol against franky-sim.

franky-sim (an FR3 with a hand in MuJoCo behind a libfranka-protocol server) lives in its own
venv, created on first use and cached at ``$TACTILE_FRANKY_VENV`` (default
``/tmp/tactile-franky-venv``). Each test starts a fresh server on a loopback address (the
simulator keeps its state between connections), through franky-sim's own ``SimulationServer``
exactly as its ``franky-sim`` command does, plus a post-step hook that logs MuJoCo's ground
truth (the TCP and the contact force on an optional table) so the checks do not rest on what
the backend itself reports. The only skip: the package registry cannot be reached to install
franky-sim.
"""

from __future__ import annotations

import json
import os
import random
import select
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tactile_skills import loop
from tactile_skills.config import validate
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.robot.franka import FrankaConfig, FrankaRobot
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun
from tactile_skills.skills.moves import hold, move_to

pytestmark = pytest.mark.slow

FRANKY_SIM_VERSION = "1.0.4"
FRANKY_SIM = f"franky-sim=={FRANKY_SIM_VERSION}"
VENV = Path(os.environ.get("TACTILE_FRANKY_VENV", "/tmp/tactile-franky-venv"))
INSTALL_TIMEOUT_S = 900
START_TIMEOUT_S = 60
#: TCP height of franky-sim's start pose q = (0, 0, 0, -1.57, 0, 1.57, 0.785) (m).
START_HEIGHT = 0.521

LAUNCHER = textwrap.dedent("""
    import argparse, json
    import xml.etree.ElementTree as ET

    import mujoco
    import numpy as np
    import franky_sim
    from franky_sim.mujoco_simulator import MujocoSimulator

    ap = argparse.ArgumentParser()
    ap.add_argument("--hostname", required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--table-top", type=float)
    args = ap.parse_args()
    TCP_IN_HAND = np.array([0.0, 0.0, 0.1034])  # franky-sim's TCP: 0.1034 m along the hand's z

    sim = MujocoSimulator()
    sim.add_robot()
    if args.table_top is not None:
        table = ET.SubElement(sim.worldbody, "body", name="table", pos=f"0.55 0 {args.table_top - 0.05}")
        ET.SubElement(table, "geom", name="table_top", type="box", size="0.2 0.2 0.05")
    out = open(args.truth, "w", buffering=1)
    ids = {}
    force = np.zeros(6)

    def log(s):
        m, d = s.model, s.data
        if not ids:
            ids["hand"] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot0_hand")
            ids["table"] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
        if round(d.time * 1000) % 10:
            return
        tcp = d.xpos[ids["hand"]] + d.xmat[ids["hand"]].reshape(3, 3) @ TCP_IN_HAND
        fz = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if ids["table"] >= 0 and ids["table"] in (c.geom1, c.geom2):
                mujoco.mj_contactForce(m, d, i, force)
                fz += (c.frame.reshape(3, 3).T @ force[:3])[2]
        out.write(json.dumps({"t": round(d.time, 3), "tcp": tcp.tolist(), "table_fz": abs(fz)}) + "\\n")

    sim.register_post_step_callback(log)
    with sim, franky_sim.SimulationServer(sim, hostname_candidates=[args.hostname]) as server:
        print("ready", flush=True)
        server.run_forever()
""")


def _has_franky(python: Path) -> bool:
    if not python.exists():
        return False
    check = f"import importlib.metadata as m, franky_sim; assert m.version('franky-sim') == '{FRANKY_SIM_VERSION}'"
    return subprocess.run([python, "-c", check], capture_output=True, timeout=120).returncode == 0


@pytest.fixture(scope="session")
def franky_python() -> Path:
    """The interpreter of the cached franky-sim venv, installed from the registry if missing."""
    python = VENV / "bin" / "python"
    if _has_franky(python):
        return python
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(VENV)], check=True, timeout=300)
    pip = [str(python), "-m", "pip", "--disable-pip-version-check"]
    done = subprocess.run([*pip, "install", "-q", FRANKY_SIM], capture_output=True, text=True,
                          timeout=INSTALL_TIMEOUT_S)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        index = subprocess.run([*pip, "index", "versions", "franky-sim"], capture_output=True, timeout=300)
        if index.returncode != 0:
            pytest.skip(f"package registry unreachable, cannot install {FRANKY_SIM}: {tail[0]}")
        pytest.fail(f"pip install {FRANKY_SIM} into {VENV} failed: {tail[0]}")
    assert _has_franky(python), f"{FRANKY_SIM} installed into {VENV} but does not import"
    return python


@dataclass
class Sim:
    host: str
    truth_file: Path
    proc: subprocess.Popen[str]

    def truth(self) -> dict[str, Any]:
        """MuJoCo's latest logged ground truth (every 10 ms): ``t``, ``tcp`` (m), ``table_fz`` (N)."""
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            lines = [ln for ln in self.truth_file.read_text().splitlines() if ln.endswith("}")]
            if lines:
                return json.loads(lines[-1])
            time.sleep(0.01)
        raise AssertionError("franky-sim logged no ground truth within 2 s")


def free_loopback_address() -> str:
    for _ in range(20):
        host = f"127.{random.randint(1, 254)}.{random.randint(1, 254)}.{random.randint(2, 254)}"
        with socket.socket() as s:
            try:
                s.bind((host, 1337))
            except OSError:
                continue
            return host
    raise RuntimeError("no free loopback address for port 1337")


@contextmanager
def franky_sim(python: Path, tmp_path: Path, table_top: float | None = None) -> Iterator[Sim]:
    """A fresh franky-sim server, ready to accept a connection, stopped on exit."""
    host, truth = free_loopback_address(), tmp_path / "truth.jsonl"
    cmd = [str(python), "-c", LAUNCHER, "--hostname", host, "--truth", str(truth)]
    if table_top is not None:
        cmd += ["--table-top", str(table_top)]
    log = (tmp_path / "franky-sim.log").open("w")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True)
    sim = Sim(host, truth, proc)
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
        line = proc.stdout.readline().strip() if ready else ""
        if line != "ready":
            proc.kill()
            log.flush()
            pytest.fail(f"franky-sim did not start within {START_TIMEOUT_S} s: "
                        f"{(tmp_path / 'franky-sim.log').read_text().strip()[-500:]}")
        yield sim
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        log.close()


def franka_config(host: str, **changes: Any) -> FrankaConfig:
    return validate(FrankaConfig, {
        "host": host,
        "realtime": False,  # franky-sim runs on an ordinary kernel
        "collision": {"lower_torque": [20.0] * 7, "upper_torque": [40.0] * 7,
                      "lower_force": [20.0] * 6, "upper_force": [40.0] * 6},
        "workspace": {"lower": [0.2, -0.4, 0.1], "upper": [0.9, 0.4, 0.8]},
        "tcp_speed_limit": 0.3,
        **changes,
    }, "e2e")


class Moves:
    """Minimum-jerk moves of the reference through ``offsets`` from the start pose, then a hold,
    at translational stiffness ``k`` (N/m)."""

    name = "moves"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def __init__(self, *offsets: tuple[float, float, float], hold_s: float = 1.0, k: float = 1000.0) -> None:
        self.offsets = [np.asarray(o, dtype=float) for o in offsets]
        self.hold_s = hold_s
        self.stiffness = np.array([k, k, k, 150.0, 150.0, 150.0])
        self.start = np.zeros(3)

    def run(self, state: RobotState) -> SkillRun[RobotState]:
        ref = Reference.hold(state, self.stiffness)
        self.start = state.p.copy()
        for offset in self.offsets:
            state = yield from move_to(ref, state, self.start + offset, speed=0.05)
        state = yield from hold(ref, state, self.hold_s)
        return state.copy()


def assert_timing(robot: FrankaRobot) -> None:
    timing = robot.tick_timing()
    print(f"\nper-tick time of our code: median {timing.median_us:.0f} µs, p99 {timing.p99_us:.0f} µs, "
          f"max {timing.max_us:.0f} µs over {timing.ticks} ticks; CPU time median {timing.cpu_median_us:.0f} µs, "
          f"p99 {timing.cpu_p99_us:.0f} µs")
    assert timing.ticks > 1000
    # The targets are median <= 100 µs and p99 <= 250 µs; these bounds leave room for a shared
    # 2-core machine that also runs the simulator, but fail on a tick that misses the 1 ms period.
    assert timing.median_us < 500 and timing.p99_us < 1000


def test_zero_torque_hold_stays_put(franky_python: Path, tmp_path: Path) -> None:
    with franky_sim(franky_python, tmp_path) as sim, FrankaRobot(franka_config(sim.host)) as robot:
        state = robot.read()
        p0, truth0 = state.p.copy(), np.asarray(sim.truth()["tcp"])
        np.testing.assert_allclose(p0, truth0, atol=1e-3)  # O_T_EE read column-major
        assert abs(p0[2] - START_HEIGHT) < 0.005
        for _ in range(2000):
            robot.write(np.zeros(7))
            state = robot.read()
        assert robot.fault is None, robot.fault_detail
        truth1 = np.asarray(sim.truth()["tcp"])
        assert np.linalg.norm(truth1 - truth0) < 0.002  # gravity compensated by the robot
        assert np.linalg.norm(state.p - p0) < 0.002
        # Robot time (s) from the first state: 2000 cycles of 1 ms, plus any periods the
        # simulator ran on while this shared 2-core machine was late (a wall-clock effect, so
        # it is bounded loosely here and measured in benchmarks/franka_tick.py); the bound
        # still catches a time base in ms or ticks, or a run that lost a quarter of its cycles.
        assert 1.999 <= state.t < 2.5
        assert robot.success_rate == 1.0
        np.testing.assert_array_equal(state.tau_cmd, np.zeros(7))


def test_cartesian_impedance_move(franky_python: Path, tmp_path: Path) -> None:
    offset = np.array([0.03, -0.04, -0.03])
    with franky_sim(franky_python, tmp_path) as sim, FrankaRobot(franka_config(sim.host)) as robot:
        truth0 = np.asarray(sim.truth()["tcp"])
        skill = Moves(tuple(offset), k=3000.0)
        result = loop.run(robot, skill, CartesianImpedance(), max_duration=10.0, safety=robot.safety)
        truth1 = np.asarray(sim.truth()["tcp"])
        assert result.completed, result.summary()
        assert robot.fault is None
        moved = truth1 - truth0
        print(f"\ncommanded {offset}, MuJoCo TCP moved {np.round(moved, 4)}")
        # franky-sim's joints have dry friction (frictionloss 0.25-1.14 N·m): the impedance spring
        # settles once k·error is below it, a few newtons at the TCP, ~2 mm at 3000 N/m.
        np.testing.assert_allclose(moved, offset, atol=0.0035)
        final = result.skill_result
        assert final is not None
        np.testing.assert_allclose(final.p - skill.start, moved, atol=0.001)
        assert_timing(robot)


def test_press_on_a_table(franky_python: Path, tmp_path: Path) -> None:
    """Press the fingertips onto a table with the reference 2 cm below the surface.

    franky-sim estimates no external wrench (``O_F_ext_hat_K`` is always zero), so the press is
    checked against MuJoCo's contact force: it must balance the impedance spring.
    """
    table_top = START_HEIGHT - 0.10
    depth = 0.02
    with franky_sim(franky_python, tmp_path, table_top=table_top) as sim, \
            FrankaRobot(franka_config(sim.host)) as robot:
        start_z = robot.read().p[2]
        down = table_top - depth - start_z
        result = loop.run(robot, Moves((0.0, 0.0, down + 0.05), (0.0, 0.0, down), hold_s=1.5),
                          CartesianImpedance(), max_duration=15.0, safety=robot.safety)
        truth = sim.truth()
        assert result.completed, result.summary()
        ref_z = start_z + down
        tcp_z = truth["tcp"][2]
        spring = 1000.0 * (tcp_z - ref_z)  # the reference's z stiffness, N/m
        print(f"\nMuJoCo: TCP {tcp_z - table_top:+.4f} m over the table, contact force {truth['table_fz']:.1f} N, "
              f"spring {spring:.1f} N")
        assert table_top < tcp_z < table_top + 0.02  # resting on the table, not through it
        assert truth["table_fz"] > 5.0
        assert truth["table_fz"] == pytest.approx(spring, rel=0.2, abs=2.0)
        assert abs(result.skill_result.p[2] - tcp_z) < 0.001


def test_dry_run_sends_zero_torque(franky_python: Path, tmp_path: Path) -> None:
    with franky_sim(franky_python, tmp_path) as sim, FrankaRobot(franka_config(sim.host, dry_run=True)) as robot:
        truth0 = np.asarray(sim.truth()["tcp"])
        result = loop.run(robot, Moves((0.0, 0.05, 0.0), hold_s=0.2), CartesianImpedance(), max_duration=5.0,
                          safety=robot.safety)
        truth1 = np.asarray(sim.truth()["tcp"])
        assert result.completed, result.summary()
        assert np.linalg.norm(truth1 - truth0) < 0.002  # the arm floated, it did not follow the move
        assert np.abs(robot.intended_torque).max() > 1.0  # what it would have sent
        np.testing.assert_array_equal(robot.state.tau_cmd, np.zeros(7))


def test_losing_the_server_is_a_named_stop(franky_python: Path, tmp_path: Path) -> None:
    with franky_sim(franky_python, tmp_path) as sim, FrankaRobot(franka_config(sim.host)) as robot:
        def kill_at_half_a_second(state: RobotState) -> None:
            if state.t >= 0.5 and sim.proc.poll() is None:
                sim.proc.kill()

        result = loop.run(robot, Moves(hold_s=5.0), CartesianImpedance(), max_duration=10.0,
                          safety=robot.safety, on_tick=kill_at_half_a_second, record=False)
        assert (result.status, result.stop_reason) == ("stopped", "connection_lost")
        assert result.detail.startswith("libfranka: UDP receive: Timeout")
        assert 0.5 <= result.wall_time_s < 3.0


def test_cli_drives_the_protocol_simulator(franky_python: Path, tmp_path: Path) -> None:
    """``tactile skill move --robot franka:<ip>`` moves franky-sim's arm through pylibfranka."""
    import subprocess
    import sys

    import yaml

    config = tmp_path / "franka.yaml"
    data = franka_config("unused").model_dump(exclude={"host"})
    config.write_text(yaml.safe_dump(data))
    with franky_sim(franky_python, tmp_path) as sim:
        truth0 = np.asarray(sim.truth()["tcp"])
        out = subprocess.run([sys.executable, "-m", "tactile_skills.cli", "skill", "move", "--robot",
                              f"franka:{sim.host}", "--robot-config", str(config), "--offset", "0.03,0,-0.02",
                              "--stiffness", "3000", "--hold", "0.5"], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "our code per tick" in out.stdout
        moved = np.asarray(sim.truth()["tcp"]) - truth0
    np.testing.assert_allclose(moved, [0.03, 0.0, -0.02], atol=0.0035)


def test_cli_refuses_a_franka_without_config() -> None:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "tactile_skills.cli", "skill", "move", "--robot", "franka:127.0.0.1"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--robot-config" in out.stderr and out.stderr.count("\n") == 1
