"""The Franka backend without a robot: state mapping, signs, torque shaping, faults, config.

Most tests drive :class:`FrankaRobot` through a scripted stand-in for ``pylibfranka`` with the
same calls and exception types; the last ones use the real library against loopback addresses
where nothing, or a fake server of the wrong protocol version, answers.
"""

from __future__ import annotations

import math
import struct
import subprocess
import sys
import textwrap
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tactile_skills import loop
from tactile_skills.config import load_yaml, validate
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.control.reference import Reference
from tactile_skills.errors import ConfigError, RobotConnectionError
from tactile_skills.geometry.rotations import quat_from_rotvec
from tactile_skills.robot.cpu_latency import CpuLatencyRequest
from tactile_skills.robot.franka import FrankaConfig, FrankaRobot, RobotFault
from tactile_skills.robot.safety import StopReason
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun

CONFIG: dict[str, Any] = {
    "host": "robot.test",
    "collision": {
        "lower_torque": [20.0] * 7,
        "upper_torque": [40.0] * 7,
        "lower_force": [20.0] * 6,
        "upper_force": [40.0] * 6,
    },
    "workspace": {"lower": [-1.0, -1.0, -0.5], "upper": [1.0, 1.0, 1.5]},
    "tcp_speed_limit": 0.3,
    "realtime": False,
}

REFLEX = 'libfranka: Move command aborted: motion aborted by reflex! ["cartesian_reflex"]'
COMM = 'libfranka: Move command aborted: motion aborted by reflex! ["communication_constraints_violation"]'


def config(**changes: Any) -> FrankaConfig:
    return validate(FrankaConfig, {**CONFIG, **changes}, "test")


def col_major(a: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(a).flatten(order="F")]


# --- a scripted stand-in for pylibfranka ---------------------------------------------------


class FakeState:
    """What ``readOnce`` returns: lists, column-major matrices, like pylibfranka."""

    def __init__(self, t: float = 0.0) -> None:
        self.q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]
        self.dq = [0.0] * 7
        self.O_T_EE = col_major(np.eye(4))
        self.F_T_NE = col_major(np.eye(4))
        self.F_T_EE = col_major(np.eye(4))
        self.EE_T_K = col_major(np.eye(4))
        self.tau_ext_hat_filtered = [0.0] * 7
        self.O_F_ext_hat_K = [0.0] * 6
        self.K_F_ext_hat_K = [0.0] * 6
        self.control_command_success_rate = 1.0
        self.time = types.SimpleNamespace(to_sec=lambda: t)
        # what the fake model answers for this state
        self.J = np.hstack([np.eye(6), np.full((6, 1), 0.1)])
        self.M = np.eye(7)
        self.C = np.zeros(7)


class FakeModel:
    def zero_jacobian(self, s: FakeState) -> list[float]:
        return col_major(s.J)

    def mass(self, s: FakeState) -> list[float]:
        return col_major(s.M)

    def coriolis(self, s: FakeState) -> list[float]:
        return [float(v) for v in s.C]


class FakeTorques:
    def __init__(self, tau: list[float]) -> None:
        self.tau_J = list(tau)
        self.motion_finished = False


class FakeControl:
    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot
        self.sent: list[tuple[list[float], bool]] = []
        self.reads = 0

    def readOnce(self) -> tuple[Any, Any]:
        self.reads += 1
        step = self.robot.script(self.reads)
        if isinstance(step, BaseException):
            raise step
        return step, types.SimpleNamespace(to_sec=lambda: 0.001)

    def writeOnce(self, cmd: FakeTorques) -> None:
        self.sent.append((list(cmd.tau_J), cmd.motion_finished))


class FakeRobot:
    def __init__(self, host: str, realtime: int) -> None:
        fake = sys.modules["pylibfranka"]
        if fake.connect_error is not None:
            raise fake.connect_error
        fake.robots.append(self)
        self.host, self.realtime = host, realtime
        self.calls: dict[str, tuple[Any, ...]] = {}
        self.idle = FakeState()
        self.idle.F_T_NE = self.idle.F_T_EE = list(fake.F_T_NE)
        self.script: Callable[[int], Any] = fake.script
        self.control: FakeControl | None = None

    def set_collision_behavior(self, *args: Any) -> None:
        self.calls["collision"] = args

    def set_load(self, *args: Any) -> None:
        self.calls["load"] = args

    def set_K(self, EE_T_K: list[float]) -> None:
        self.calls["K"] = (EE_T_K,)
        self.idle.EE_T_K = list(EE_T_K)

    def set_EE(self, NE_T_EE: list[float]) -> None:
        self.calls["EE"] = (NE_T_EE,)
        F_T_NE = np.reshape(self.idle.F_T_NE, (4, 4), order="F")
        self.idle.F_T_EE = col_major(F_T_NE @ np.reshape(NE_T_EE, (4, 4), order="F"))

    def read_once(self) -> FakeState:
        return self.idle

    def load_model(self) -> FakeModel:
        return FakeModel()

    def start_torque_control(self) -> FakeControl:
        self.control = FakeControl(self)
        return self.control


def fake_pylibfranka() -> types.ModuleType:
    mod = types.ModuleType("pylibfranka")
    for name, base in [("NetworkException", RuntimeError), ("ControlException", RuntimeError),
                       ("CommandException", RuntimeError), ("RealtimeException", RuntimeError),
                       ("FrankaException", Exception)]:
        setattr(mod, name, type(name, (base,), {}))
    mod.__dict__.update(
        RealtimeConfig=types.SimpleNamespace(kEnforce=0, kIgnore=1),
        Robot=FakeRobot,
        Torques=FakeTorques,
        robots=[],
        connect_error=None,
        F_T_NE=col_major(np.eye(4)),
        script=lambda i: FakeState(t=0.001 * i),
    )
    return mod


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    mod = fake_pylibfranka()
    monkeypatch.setitem(sys.modules, "pylibfranka", mod)
    return mod


class Hold:
    name = "hold"
    signal_names: tuple[str, ...] = ()
    signals = np.zeros(0)

    def run(self, state: RobotState) -> SkillRun[None]:
        ref = Reference.hold(state)
        while True:
            state = yield ref


# --- configuration --------------------------------------------------------------------------


@pytest.mark.parametrize("missing", ["collision", "workspace", "tcp_speed_limit"])
def test_config_refuses_to_start_without_explicit_limits(missing: str) -> None:
    data = {k: v for k, v in CONFIG.items() if k != missing}
    with pytest.raises(ConfigError, match=rf"^franka.yaml: {missing}: Field required"):
        validate(FrankaConfig, data, "franka.yaml")


def test_config_rejects_inverted_collision_thresholds() -> None:
    bad = {**CONFIG["collision"], "upper_force": [10.0] * 6}
    with pytest.raises(ConfigError, match="0 < lower <= upper"):
        validate(FrankaConfig, {**CONFIG, "collision": bad}, "franka.yaml")


def test_config_loads_from_yaml_and_builds_the_safety_limits(tmp_path) -> None:
    path = tmp_path / "franka.yaml"
    path.write_text(yaml.safe_dump({**CONFIG, "tcp": {"position": [0.0, 0.0, 0.2]}}))
    cfg = load_yaml(FrankaConfig, path)
    limits = cfg.safety_limits()
    assert limits.tcp_speed_limit == 0.3 and limits.workspace == cfg.workspace
    assert limits.torque_limits == (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    assert limits.torque_rate_limit == 1.0
    assert cfg.realtime is False and cfg.dry_run is False


# --- connection ------------------------------------------------------------------------------


def test_missing_pylibfranka_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pylibfranka", None)
    with pytest.raises(RobotConnectionError) as err:
        FrankaRobot(config())
    assert str(err.value) == "the Franka backend needs pylibfranka: pip install 'tactile-skills[franka]'"


def test_connection_errors_are_one_line(fake: types.ModuleType) -> None:
    fake.connect_error = fake.NetworkException(
        "libfranka: Connection to FCI refused. Please install FCI feature or enable FCI mode in Desk.")
    with pytest.raises(RobotConnectionError) as err:
        FrankaRobot(config())
    assert str(err.value) == "Franka at robot.test: libfranka: Connection to FCI refused"
    fake.connect_error = fake.RealtimeException("libfranka: Running kernel does not have realtime capabilities.")
    with pytest.raises(RobotConnectionError, match=r"set realtime: false only for a simulator$"):
        FrankaRobot(config(realtime=True))


def test_connect_sends_the_configuration(fake: types.ModuleType) -> None:
    hand = np.eye(4)
    hand[:3, :3] = [[math.sqrt(0.5), math.sqrt(0.5), 0], [-math.sqrt(0.5), math.sqrt(0.5), 0], [0, 0, 1]]
    hand[2, 3] = 0.1034
    fake.F_T_NE = col_major(hand)
    load = {"mass": 0.4, "com": [0.0, 0.01, 0.05], "inertia": [1e-3, 0, 0, 0, 2e-3, 0, 0, 0, 3e-3]}
    tcp = {"position": [0.0, 0.0, 0.2], "quat": list(quat_from_rotvec([0.0, 0.0, -math.pi / 4]))}
    robot = FrankaRobot(config(load=load, tcp=tcp))
    r = fake.robots[0]
    assert r.realtime == fake.RealtimeConfig.kIgnore
    assert r.calls["collision"] == ([20.0] * 7, [40.0] * 7, [20.0] * 6, [40.0] * 6)
    assert r.calls["load"] == (0.4, [0.0, 0.01, 0.05], load["inertia"])
    assert r.calls["K"] == (col_major(np.eye(4)),)
    F_T_EE = robot.config.tcp.matrix()
    NE_T_EE = np.reshape(r.calls["EE"][0], (4, 4), order="F")
    np.testing.assert_allclose(hand @ NE_T_EE, F_T_EE, atol=1e-12)
    np.testing.assert_allclose(F_T_EE[:3, 3], [0.0, 0.0, 0.2])


# --- state mapping ---------------------------------------------------------------------------


def mapped_state(fake: types.ModuleType, s: FakeState) -> RobotState:
    fake.script = lambda i: s
    return FrankaRobot(config()).read()


def test_column_major_arrays_and_quaternion_order(fake: types.ModuleType) -> None:
    rng = np.random.default_rng(3)
    s = FakeState(t=12.5)
    rotvec = np.array([0.3, -0.5, 0.9])
    quat = quat_from_rotvec(rotvec)  # (w, x, y, z), w >= 0
    T = np.eye(4)
    w, x, y, z = quat
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = [0.45, -0.12, 0.33]
    s.O_T_EE = col_major(T)
    s.J = rng.normal(size=(6, 7))
    A = rng.normal(size=(7, 7))
    s.M = A @ A.T + 7 * np.eye(7)
    s.C = rng.normal(size=7)
    s.dq = list(rng.normal(size=7))
    st = mapped_state(fake, s)
    assert st.t == 0.0  # time counts from the first state
    np.testing.assert_allclose(st.p, [0.45, -0.12, 0.33])
    np.testing.assert_allclose(st.R, T[:3, :3], atol=1e-15)
    np.testing.assert_allclose(st.quat, quat, atol=1e-12)
    np.testing.assert_array_equal(st.J, s.J)
    np.testing.assert_array_equal(st.M, s.M)
    np.testing.assert_array_equal(st.coriolis, s.C)
    np.testing.assert_allclose(st.twist, s.J @ s.dq)
    np.testing.assert_allclose(st.M_inv_JT, np.linalg.solve(s.M, s.J.T))
    np.testing.assert_allclose(st.Lambda, np.linalg.inv(s.J @ np.linalg.solve(s.M, s.J.T)), rtol=1e-9)


def test_external_wrench_and_torque_are_what_the_environment_exerts(fake: types.ModuleType) -> None:
    # Franka reports the wrench the robot applies: pressing down on a table reads F_z < 0.
    s = FakeState()
    s.O_F_ext_hat_K = [0.5, 0.0, -12.0, 0.0, 0.3, 0.0]
    s.K_F_ext_hat_K = [-0.5, 0.0, 12.0, 0.0, 0.3, 0.0]
    s.tau_ext_hat_filtered = [0.0, 1.5, 0.0, -2.0, 0.0, 0.7, 0.0]
    st = mapped_state(fake, s)
    np.testing.assert_array_equal(st.wrench_ext_O, [-0.5, 0.0, 12.0, 0.0, -0.3, 0.0])
    np.testing.assert_array_equal(st.wrench_ext_tcp, [0.5, 0.0, -12.0, 0.0, -0.3, 0.0])
    np.testing.assert_array_equal(st.tau_ext, [0.0, -1.5, 0.0, 2.0, 0.0, -0.7, 0.0])
    assert st.wrench_ext_O[2] > 0  # the table pushes up, frames.py's convention


# --- torque shaping --------------------------------------------------------------------------


def test_write_saturates_and_rate_limits(fake: types.ModuleType) -> None:
    robot = FrankaRobot(config())
    big = np.array([100.0, -100.0, 0.5, 0.0, 30.0, -30.0, 0.0])
    for _ in range(120):
        robot.read()
        robot.write(big)
    sent = np.array([tau for tau, _ in fake.robots[0].control.sent])
    steps = np.diff(np.vstack([np.zeros(7), sent]), axis=0)
    assert np.abs(steps).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(sent[-1], [87.0, -87.0, 0.5, 0.0, 12.0, -12.0, 0.0])
    np.testing.assert_array_equal(robot.state.tau_cmd, sent[-1])
    assert robot.fault is None


def test_nan_torque_is_never_sent(fake: types.ModuleType) -> None:
    robot = FrankaRobot(config())
    robot.read()
    robot.write(np.full(7, 0.5))
    robot.read()
    robot.write(np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]))
    sent = fake.robots[0].control.sent
    assert all(np.all(np.isfinite(tau)) for tau, _ in sent)
    assert sent[-1] == ([0.5] * 7, True)  # motion finished holding the last safe torque
    assert robot.fault == StopReason.TORQUE_NONFINITE
    n = len(sent)
    robot.read()
    robot.write(np.zeros(7))
    assert len(sent) == n  # nothing more after the stop


def test_dry_run_reads_but_sends_zero_torque(fake: types.ModuleType) -> None:
    robot = FrankaRobot(config(dry_run=True))
    for _ in range(5):
        robot.read()
        robot.write(np.full(7, 3.0))
    sent = np.array([tau for tau, _ in fake.robots[0].control.sent])
    assert np.all(sent == 0.0)
    np.testing.assert_array_equal(robot.intended_torque, np.full(7, 3.0))  # rate-limited from 0 by 1/tick
    np.testing.assert_array_equal(robot.state.tau_cmd, np.zeros(7))
    robot.close()
    assert fake.robots[0].control.sent[-1] == ([0.0] * 7, True)


def test_close_finishes_the_motion_with_the_last_torque(fake: types.ModuleType) -> None:
    with FrankaRobot(config()) as robot:
        for _ in range(3):
            robot.read()
            robot.write(np.full(7, 0.25))
        robot.read()
    sent = fake.robots[0].control.sent
    assert sent[-1] == ([0.25] * 7, True)
    assert [finished for _, finished in sent].count(True) == 1


# --- robot faults become named stops ---------------------------------------------------------


@pytest.mark.parametrize(
    ("error", "reason", "detail"),
    [
        ("ControlException", RobotFault.REFLEX, REFLEX),
        ("ControlException", RobotFault.COMMUNICATION, COMM),
        ("NetworkException", RobotFault.CONNECTION_LOST, "libfranka: UDP receive: Timeout"),
        ("CommandException", RobotFault.ERROR, "libfranka: Move command rejected: command not possible"),
    ],
)
def test_robot_faults_stop_the_run_by_name(fake: types.ModuleType, error: str, reason: RobotFault,
                                          detail: str) -> None:
    exc = getattr(fake, error)(detail + "\ncontrol_command_success_rate: 0.91")
    fake.script = lambda i: exc if i == 50 else FakeState(t=0.001 * i)
    robot = FrankaRobot(config())
    result = loop.run(robot, Hold(), CartesianImpedance(), max_duration=5.0, safety=robot.safety, record=False)
    expected = f"{detail} (control_command_success_rate 1.00)"
    assert (result.status, result.stop_reason, result.detail) == ("stopped", reason.value, expected)
    assert result.ticks == 49  # one command for each of the 49 states before the failing read
    sent = len(fake.robots[0].control.sent)
    robot.close()  # nothing is written to a control session the robot ended
    assert len(fake.robots[0].control.sent) == sent


def test_a_fault_without_the_robot_safety_layer_still_ends_the_loop(fake: types.ModuleType) -> None:
    fake.script = lambda i: fake.NetworkException("libfranka: UDP receive: Timeout") if i > 10 else FakeState(0.001 * i)
    robot = FrankaRobot(config())
    result = loop.run(robot, Hold(), CartesianImpedance(), max_duration=0.5, record=False)
    # The loop reads the backend's fault itself, so the run ends at once with its name.
    assert result.status == "stopped" and result.stop_reason == RobotFault.CONNECTION_LOST.value
    assert robot.fault == RobotFault.CONNECTION_LOST
    assert len(fake.robots[0].control.sent) == 10  # nothing after the 10th state


def test_tick_timing_and_success_rate(fake: types.ModuleType) -> None:
    rates = iter([0.5] * 100 + [0.97] * 50)

    def script(i: int) -> FakeState:
        s = FakeState(0.001 * i)
        s.control_command_success_rate = next(rates)
        return s

    fake.script = script
    robot = FrankaRobot(config())
    assert robot.tick_timing().ticks == 0
    for _ in range(150):
        robot.read()
        robot.write(np.zeros(7))
    timing = robot.tick_timing()
    assert timing.ticks == 150 and 0.0 < timing.median_us <= timing.p99_us <= timing.max_us
    assert 0.0 < timing.cpu_median_us <= timing.cpu_p99_us
    assert robot.success_rate == 0.97 and robot.min_success_rate == 0.97


# --- the real pylibfranka on loopback --------------------------------------------------------

# A server that answers libfranka's Connect with "incompatible library version" (status 1).
WRONG_VERSION_SERVER = textwrap.dedent("""
    import socket, struct, sys
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind((sys.argv[1], 1337))
    s.listen(1)
    print("ready", flush=True)
    c, _ = s.accept()
    command, command_id, size = struct.unpack("<III", c.recv(12))
    c.recv(size - 12)
    c.sendall(struct.pack("<III", command, command_id, 12 + 8) + struct.pack("<BH5x", 1, 3))
    c.recv(1)
""")


@pytest.fixture
def real_pylibfranka() -> types.ModuleType:
    try:
        import pylibfranka
    except ImportError:
        pytest.fail("pylibfranka is not installed: pip install -e '.[franka]'")
    return pylibfranka


def loopback_address(seed: int) -> str:
    return f"127.{61 + seed}.{int(time.time() * 1000) % 250 + 1}.{seed + 2}"


def test_no_server_answering(real_pylibfranka: types.ModuleType) -> None:
    start = time.monotonic()
    with pytest.raises(RobotConnectionError) as err:
        FrankaRobot(config(host=(host := loopback_address(0))))
    assert str(err.value) == f"Franka at {host}: libfranka: Connection to FCI refused"
    assert time.monotonic() - start < 5.0


def test_wrong_protocol_version(real_pylibfranka: types.ModuleType) -> None:
    host = loopback_address(1)
    server = subprocess.Popen([sys.executable, "-c", WRONG_VERSION_SERVER, host], stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout is not None and server.stdout.readline().strip() == "ready"
        with pytest.raises(RobotConnectionError) as err:
            FrankaRobot(config(host=host))
    finally:
        server.kill()
        server.wait(timeout=10)
    assert str(err.value) == (
        f"Franka at {host}: libfranka: Incompatible library version (server version: 3, library version: 10)"
    )


def test_cpu_latency_request_writes_the_bound_and_releases(tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    request = CpuLatencyRequest(0, device=str(device))
    assert request.held
    assert struct.unpack("i", device.read_bytes()) == (0,)
    request.release()
    request.release()
    assert not request.held


def test_cpu_latency_request_without_the_device_warns_and_holds_nothing(tmp_path: Path,
                                                                         caplog: pytest.LogCaptureFixture) -> None:
    request = CpuLatencyRequest(0, device=str(tmp_path / "missing"))
    assert not request.held
    assert "cannot hold a CPU latency of 0 µs" in caplog.text
    with pytest.raises(ValueError, match="CPU latency must be >= 0"):
        CpuLatencyRequest(-1)


def test_robot_holds_the_cpu_latency_only_while_connected(fake: types.ModuleType, monkeypatch: pytest.MonkeyPatch,
                                                           tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    monkeypatch.setattr("tactile_skills.robot.cpu_latency.PM_QOS_DEVICE", str(device))
    robot = FrankaRobot(config(cpu_latency_us=20))
    assert robot.cpu_latency_held and struct.unpack("i", device.read_bytes()) == (20,)
    robot.close()
    assert not robot.cpu_latency_held
    assert not FrankaRobot(config(cpu_latency_us=None)).cpu_latency_held
