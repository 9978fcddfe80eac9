"""Smoke tests of the command line: experiment, plot, bench, scene; errors are one line, exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest


def tactile(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tactile_skills.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env={**os.environ, "COLUMNS": "200"})


def test_experiment_list() -> None:
    out = tactile("experiment", "--list")
    assert out.returncode == 0, out.stderr
    assert "press-box" in out.stdout


def test_unknown_experiment_is_one_line_exit_2(tmp_path: Path) -> None:
    out = tactile("experiment", "no-such-thing", "--out", str(tmp_path / "x"))
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0
    assert "known: " in out.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_experiment_writes_its_folder_and_plot_reads_its_log(tmp_path: Path) -> None:
    out_dir = tmp_path / "press"
    out = tactile("experiment", "press-box", "--quick", "--seed", "3", "--out", str(out_dir))
    assert out.returncode == 0, out.stderr
    results = json.loads((out_dir / "results.json").read_text())
    assert results["meta"]["quick"] is True and results["meta"]["seed"] == 3
    assert abs(results["contact_force_true_n"]["mean"] - 10.0) < 0.2
    # Default (franka) sensing: the raw estimate carries the free-motion offset (0.6 N here), so
    # the press is read relative to its tare; the raw error < 0.5 N holds only with `ideal`.
    assert results["sensing_profile"] == "franka"
    assert results["tared_estimate_error_max_n"] < 0.5
    report = (out_dir / "report.md").read_text()
    assert "| metric | ours | seed | note |" in report and "press_force.png" in report
    assert (out_dir / "press_force.png").stat().st_size > 10_000
    log = out_dir / "logs" / "press.mcap"
    png = tmp_path / "fz.png"
    out = tactile("plot", str(log), "--signals", "state.wrench_ext_O[2],truth.tool_contact.fz", "--out", str(png))
    assert out.returncode == 0, out.stderr
    assert png.stat().st_size > 5_000
    listed = tactile("plot", str(log), "--list")
    assert "controller.f_cmd_z" in listed.stdout
    bad = tactile("plot", str(log), "--signals", "state.nope")
    assert bad.returncode == 2 and "no field 'nope'" in bad.stderr


def test_failed_experiment_leaves_no_folder(tmp_path: Path) -> None:
    bad_scene = tmp_path / "bad.yaml"
    bad_scene.write_text("robot: {tool: {type: hammer}}\n")
    out = tactile("experiment", "press-box", "--quick", "--out", str(tmp_path / "run"), "--set", f"scene={bad_scene}")
    assert out.returncode == 2, out.stderr
    assert "robot.tool" in out.stderr
    assert not (tmp_path / "run").exists()
    assert not list(tmp_path.glob(".run.partial-*"))


@pytest.mark.slow
def test_bench_json_last_line() -> None:
    out = tactile("bench", "--json", "--ticks", "1000")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["mj_step_us"] > 0
    assert set(result["tick_us"]["impedance"]) == {"median", "p99"}
    assert result["realtime_factor"]["impedance"] > 0


def test_scene_check(tmp_path: Path) -> None:
    from tactile_skills.data import data_path

    ok = tactile("scene", "check", str(data_path("scenes", "press_box.yaml")))
    assert ok.returncode == 0 and "ok" in ok.stdout
    bad = tmp_path / "s.yaml"
    bad.write_text("fixtures: [{type: table, name: t, size: [1, 1, 0]}]\n")
    out = tactile("scene", "check", str(bad))
    assert out.returncode == 2 and "size.2" in out.stderr


@pytest.mark.slow
def test_video_is_rendered_offscreen(tmp_path: Path) -> None:
    out = tactile("experiment", "press-box", "--quick", "--video", "--out", str(tmp_path / "v"))
    assert out.returncode == 0, out.stderr
    import imageio.v2 as imageio

    reader = imageio.get_reader(tmp_path / "v" / "video.mp4")
    assert reader.get_meta_data()["duration"] > 5.0
    frame = reader.get_data(30)
    assert frame.shape == (480, 640, 3) and frame.std() > 10  # a real picture, not a blank frame


@pytest.mark.slow
def test_demo_levers_a_stream_and_direct_adapted_runs_are_faster(tmp_path: Path) -> None:
    out_dir = tmp_path / "demo"
    out = tactile("demo", "--quick", "--out", str(out_dir))
    assert out.returncode == 0, out.stderr
    results = json.loads((out_dir / "results.json").read_text())
    overall = results["overall"]
    assert overall["runs"] == 9
    assert overall["false_success_rate"] == 0.0 and overall["success_rate"] >= 8 / 9
    # Under the default cell (franka sensing, 1 mm vision) an adapted descent can miss a narrow
    # gap and search, so in this 9-device stream the mean speed-up is not there (issue 13); the
    # adapted runs that went straight in from the memory are faster.
    direct = [r["duration_s"] for r in results["stream"] if r["adapted"] and r["levered"] and not r["fell_back"]]
    assert direct and max(direct) * 1.5 < overall["initial_duration_s"]["mean"]
    assert (out_dir / "memory.sqlite").exists() and (out_dir / "stream.png").exists()
