"""Tick recording: MCAP round trip, schema, and signal addressing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import make_robot
from tactile_skills import loop
from tactile_skills.control.impedance import CartesianImpedance
from tactile_skills.errors import ConfigError
from tactile_skills.log.recorder import read_mcap
from tactile_skills.skills.press import PressSkill


@pytest.fixture(scope="module")
def recording():
    robot = make_robot(tool={"type": "probe"})
    result = loop.run(robot, PressSkill([0.5, 0, 0.11], press_time=0.5, measure_window=0.5),
                      CartesianImpedance(), max_duration=15.0, metadata={"test": "yes"})
    assert result.completed
    return result.recording


def test_round_trip_through_mcap(recording, tmp_path: Path) -> None:
    path = recording.write_mcap(tmp_path / "run.mcap")
    back = read_mcap(path)
    assert len(back) == len(recording)
    for name in ("state.p", "state.wrench_ext_O", "command.tau", "reference.stiffness", "controller.f_cmd_z",
                 "skill.f_measured_z"):
        np.testing.assert_allclose(back.signal(name), recording.signal(name))
    assert list(back.phases) == list(recording.phases)
    assert back.metadata["test"] == "yes"
    assert np.isnan(back.signal("state.wrench_ft_tcp")).all()  # no sensor mounted: NaN survives as null


def test_one_tick_topic_with_a_json_schema(recording, tmp_path: Path) -> None:
    import json

    path = recording.write_mcap(tmp_path / "run.mcap")
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert [c.topic for c in summary.channels.values()] == ["/tick"]
    assert summary.statistics.message_count == len(recording)
    (schema,) = summary.schemas.values()
    assert schema.encoding == "jsonschema"
    props = json.loads(schema.data)["properties"]
    assert {"state", "command", "reference", "controller", "skill", "phase"} <= set(props)
    assert props["state"]["properties"]["q"]["maxItems"] == 7


def test_phases_are_recorded_in_order(recording) -> None:
    order = list(dict.fromkeys(recording.phases))
    assert order == ["approach", "tare", "descend", "press", "retract"]


@pytest.mark.parametrize(("name", "needle"), [("state.nope", "no field"), ("nope.p", "no channel"),
                                              ("state.p[9]", "out of range"), ("garbage", "channel.field")])
def test_bad_signal_names(recording, name: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[")):
        recording.signal(name)


def test_unreadable_log(tmp_path: Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(ConfigError, match="not a readable MCAP"):
        read_mcap(bad)
