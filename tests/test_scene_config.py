"""Scene YAML: validation with one-line errors naming the field, and what a scene builds."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from tactile_skills.data import data_path
from tactile_skills.errors import ConfigError
from tactile_skills.sim.scene import Scene, SceneConfig


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("robot: {tool: {type: hammer}}", "robot.tool"),
        ("robot: {tool: {type: peg, diameter: -0.003}}", "diameter"),
        ("robot: {q0: [0, 0, 0, 0, 0, 0, 0]}", "joint 4"),
        ("robot: {q0: [0, 0, 0]}", "robot.q0"),
        ("fixtures: [{type: boxx, name: b}]", "unknown type 'boxx'; known: box, "),
        ("fixtures: [{type: box, name: b, size: [0.1, -1, 0.1]}]", "size.1"),
        ("fixtures: [{type: box, name: b}, {type: box, name: b}]", "repeated: b"),
        ("fixtures: [{name: b}]", "needs a 'type'"),
        ("safety: {tcp_speed_limit: 0}", "safety.tcp_speed_limit"),
        ("robott: {}", "robott"),
        ("physics: {cone: round}", "physics.cone"),
        ("sensors: {tau_ext_cutoff_hz: 5000}", "tau_ext_cutoff_hz"),
        ("robot:\n  tool: [\n", "line"),
    ],
)
def test_bad_scene_files_give_one_line_errors(tmp_path: Path, text: str, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        Scene.from_yaml(write(tmp_path, text))
    message = str(info.value)
    assert needle in message
    assert "\n" not in message
    assert str(tmp_path) in message


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match="no such file"):
        SceneConfig.from_yaml("/nonexistent/scene.yaml")


def test_packaged_scene_builds_with_its_fixtures_and_sensor() -> None:
    scene = Scene.from_yaml(data_path("scenes", "press_box.yaml"))
    assert {f.name for f in scene.config.fixtures} == {"table", "box"}
    assert scene.ft_sensor_adr is not None
    assert scene.model.body("box").id > 0
    assert scene.payload_mass > 0.7  # hand + fingers + probe


def test_an_empty_mapping_is_the_default_scene_and_an_empty_file_is_refused(tmp_path: Path) -> None:
    scene = Scene.from_yaml(write(tmp_path, "{}"))
    assert scene.config.fixtures == ()
    assert scene.config.robot.tool is None
    with pytest.raises(ConfigError, match=r"the file is empty; pass the path of an existing YAML file$"):
        Scene.from_yaml(write(tmp_path, "\n# nothing here\n"))


def test_free_box_has_a_joint(tmp_path: Path) -> None:
    scene = Scene.from_yaml(write(tmp_path, "fixtures: [{type: box, name: crate, fixed: false, mass: 0.5}]"))
    assert scene.model.nv == 9 + 6


@pytest.mark.parametrize("native", [True, False])
def test_physics_selects_the_convex_collider(native: bool) -> None:
    scene = Scene.from_config(SceneConfig.model_validate({"physics": {"native_ccd": native}}))
    disabled = bool(scene.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD))
    assert disabled is not native
