"""Peg insertion: the touch search's geometry, its configuration errors, and soft displacement on physics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactile_skills.config import validate
from tactile_skills.errors import ConfigError
from tactile_skills.experiments.base import ExperimentContext
from tactile_skills.experiments.peg_in_hole import _displacement_trial, peg_scene, run_trial, soft_displacement
from tactile_skills.geometry.rotations import matrix_from_quat, quat_from_euler, quat_multiply
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.insertion import PegInsertion, TouchSearchConfig, ellipse_lattice, lowest_point_height
from tactile_skills.skills.press import DOWN

HOLE = (0.45, 0.0, 0.13)


@given(st.floats(0.002, 0.03), st.floats(0.0005, 0.003), st.floats(0.0005, 0.003), st.floats(-math.pi, math.pi),
       st.floats(0.0, 1.0), st.floats(-math.pi, math.pi))
@settings(max_examples=60, deadline=None)
def test_lattice_ellipses_cover_the_disc(radius: float, along: float, across: float, direction: float,
                                         r_frac: float, phi: float) -> None:
    """Every point of the searched disc lies inside the ellipse of some lattice point."""
    pts = ellipse_lattice(radius, along, across, direction)
    p = radius * math.sqrt(r_frac) * np.array([math.cos(phi), math.sin(phi)])
    d = p - pts
    u = d @ np.array([math.cos(direction), math.sin(direction)])
    v = d @ np.array([-math.sin(direction), math.cos(direction)])
    assert ((u / along) ** 2 + (v / across) ** 2).min() <= 1.0 + 1e-9


def test_lattice_spirals_outward_from_the_estimate() -> None:
    pts = ellipse_lattice(0.015, 0.0015, 0.0011, 0.0)
    r = np.linalg.norm(pts, axis=1)
    assert r[0] == 0.0
    # Outward: no touch comes back more than one annulus inside the farthest one so far, so a hole at
    # distance d is found after the touches within about d; consecutive touches are mostly neighbours.
    width = math.sqrt(3.0) * 0.0015
    assert np.all(r >= np.maximum.accumulate(r) - width)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps.mean() < 1.2 * width and steps.max() < 3.0 * width


def test_lattice_refuses_empty_shapes() -> None:
    with pytest.raises(ConfigError, match="> 0"):
        ellipse_lattice(0.01, 0.0, 0.001, 0.0)


@given(st.floats(-40.0, 40.0), st.floats(-40.0, 40.0), st.floats(-180.0, 180.0))
@settings(max_examples=50, deadline=None)
def test_lowest_point_height_matches_the_rim(rx: float, ry: float, rz: float) -> None:
    """The closed form equals the minimum over the rim of the end face."""
    state = RobotState()
    q = quat_multiply(quat_from_euler("xyz", [rx, ry, rz], degrees=True), DOWN)
    state.R[:] = matrix_from_quat(q)
    state.p = np.array([0.1, 0.2, 0.3])
    phi = np.linspace(0.0, 2.0 * math.pi, 3601)
    rim = 0.3 + 0.0015 * (np.cos(phi) * state.R[2, 0] + np.sin(phi) * state.R[2, 1])
    assert lowest_point_height(state, 0.0015) == pytest.approx(rim.min(), abs=1e-9)


def test_block_top_is_closed_outside_the_chamfer() -> None:
    """Rays cast down on a 0.2 mm grid around the hole meet the top everywhere beyond the chamfer's rim
    (2.05 mm) and fall into the hole inside the bore: the search may trust a drop to mean the hole."""
    model = peg_scene((HOLE,)).model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = np.zeros(1, np.int32)
    down = np.array([0.0, 0.0, -1.0])
    for x in np.arange(-0.012, 0.0121, 0.0002):
        for y in np.arange(-0.012, 0.0121, 0.0002):
            r = math.hypot(x, y)
            depth = mujoco.mj_ray(model, data, np.array([HOLE[0] + x, HOLE[1] + y, HOLE[2] + 0.01]), down, None, 1,
                                  -1, geom) - 0.01
            if r > 0.00206:
                assert depth == pytest.approx(0.0, abs=1e-6), (x, y)
            elif r < 0.0015:
                assert depth > 0.019, (x, y)


@pytest.mark.parametrize("direction", [0.0, 90.0, 225.0])
def test_tilted_peg_lowers_its_rim_toward_the_tilt_direction(direction: float) -> None:
    skill = PegInsertion(HOLE, strategy="search", search=TouchSearchConfig(tilt_direction_deg=direction))
    R = matrix_from_quat(skill.tilted_quat)
    lowest = -(R[2, 0] * R[:, 0] + R[2, 1] * R[:, 1])
    lowest /= np.linalg.norm(lowest)
    a = math.radians(direction)
    assert lowest[:2] @ np.array([math.cos(a), math.sin(a)]) == pytest.approx(math.cos(math.radians(20.0)), abs=1e-6)
    assert float(np.degrees(np.arccos(-R[2, 2]))) == pytest.approx(20.0, abs=1e-6)  # tilted from straight down


def test_bad_strategy_and_search_options_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match="known: seed, search"):
        PegInsertion(HOLE, strategy="spiral")
    with pytest.raises(ConfigError, match="tilt_deg"):
        validate(TouchSearchConfig, {"tilt_deg": 0.0}, "search")
    with pytest.raises(ConfigError, match="out of reach of the touch spring"):
        PegInsertion(HOLE, strategy="search", stiffness=(1000, 1000, 100, 150, 150, 150))
    PegInsertion(HOLE, strategy="seed", stiffness=(1000, 1000, 0, 150, 150, 150))  # the seed's force controller


@pytest.mark.parametrize(("key", "value", "match"), [("strategy", "spiral", "use one of seed, search"),
                                                     ("displacements", "3,x", "millimetres"),
                                                     ("displacements", "-3", "≥ 0"),
                                                     ("direction", "north", "degrees")])
def test_experiment_options_are_checked(tmp_path: object, key: str, value: str, match: str) -> None:
    ctx = ExperimentContext(out_dir=tmp_path, quick=True, options={key: value})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=match) as err:
        soft_displacement(ctx)
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_search_finds_a_hole_9_mm_away_in_an_unknown_direction() -> None:
    """Soft displacement with the touch search: 9 mm in a direction the skill is not told, with a
    hole-pose error; graded from simulator truth."""
    trial = _displacement_trial(9.0, 212.0, "search", 30.0, extra_error=(2e-4, -1.5e-4, 0.0), tilt=(0.3, -0.4))
    assert trial.wiggle_axis == (0.0, 1.0, 0.0)  # no hint of the direction to the hole
    result = run_trial(trial)
    assert result.success, result.failure
    assert result.skill_verdict and result.failure is None
    assert result.peak_force_n <= 15.0
    assert result.touches > 10  # it had to search


@pytest.mark.slow
def test_search_rejects_an_edge_of_the_block_and_finds_the_hole() -> None:
    """21 mm from the hole the estimate lies 19 mm from the block's edge (80 mm block): the outward
    search meets the edge first, where a peg overhanging the corner drops as on the chamfer. It must
    not insert beside the block (without the check it did, and claimed the bottom) but go on and
    insert into the hole; graded from simulator truth."""
    result = run_trial(_displacement_trial(21.0, 90.0, "search", 30.0))
    assert result.success, result.failure
    assert result.skill_verdict and result.failure is None


@pytest.mark.slow
def test_search_survives_the_flat_touch_on_the_chamfer_rim() -> None:
    """Random start 4 of ``soft-displacement`` (seed 0): 9.23 mm toward 138.1° with a hole-pose error.
    Its 84th touch rests the flat peg face on the chamfer's rim, where MuJoCo's native convex collider
    once produced a 2.7 mm deep horizontal phantom contact that tripped the force reflex (peak 20.3 N);
    on the scene's libccd collisions the search goes on and inserts. Graded from simulator truth."""
    trial = _displacement_trial(9.230776672218807, 138.12391953427803, "search", 40.0,
                                extra_error=(2.983259614735266e-4, 2.88501203265738e-4, 0.0),
                                tilt=(0.1855419844806947, 0.1504592762678163))
    result = run_trial(trial)
    assert result.success, result.failure
    assert result.skill_verdict and result.failure is None and result.stop_reason is None
    assert result.peak_force_n <= 15.0
    assert result.touches > 84  # it got past the touch that used to end the run
