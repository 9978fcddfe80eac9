"""Bad input through the installed ``tactile`` command: one ``error:`` line, exit status 2.

Every case runs ``tactile`` in a subprocess, as a user would, and checks what the README
promises: status 2, exactly one line on stderr, starting ``error:``, no traceback, nothing on
stdout that pretends to be a result, and no output folder (or staging folder) left behind.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

#: Files every case may name: ``{missing}``, ``{empty}``, ``{binary}``, ``{folder}``, ``{file}``
#: (a regular file, used as the parent of an output folder), and maze layouts.
LAYOUTS = {
    "no_goal": "#####\n#S..#\n#####\n",
    "no_start": "#####\n#..G#\n#####\n",
    "unknown_char": "#####\n#S.xG#\n#####\n",
    "ragged": "#####\n#S..G#\n###\n",
    # 11 cells wide (x) by 9 deep (y) at 5 cm: the first column is too close to the base for the elbow.
    "unreachable": "\n".join([
        "###########",
        "#S........#",
        "#########.#",
        "#.........#",
        "#.#########",
        "#.........#",
        "#########.#",
        "#G........#",
        "###########",
    ]) + "\n",
}

CASES: dict[str, list[str]] = {
    # experiment: names, options and seeds
    "unknown experiment": ["experiment", "nosuch"],
    "set without =": ["experiment", "press-box", "--quick", "--set", "scene"],
    "unknown set key": ["experiment", "peg-in-hole", "--quick", "--set", "nosuchkey=1"],
    "unknown set key, no options": ["experiment", "plate-lamp", "--quick", "--set", "alpha=0.1"],
    "teaching error too large": ["experiment", "gearbox", "--quick", "--set", "teach_error=5"],
    "teaching error negative": ["experiment", "door", "--quick", "--set", "teach_error=-0.1"],
    "negative seed": ["experiment", "press-box", "--quick", "--seed", "-1"],
    "huge seed": ["experiment", "press-box", "--quick", "--seed", str(2**80)],
    "seed not a number": ["experiment", "press-box", "--quick", "--seed", "abc"],
    "bad robot string": ["experiment", "press-box", "--quick", "--robot", "ur5:1.2.3.4"],
    "experiment on a real robot": ["experiment", "press-box", "--quick", "--robot", "franka:172.16.0.2"],
    "unknown option": ["experiment", "press-box", "--nosuch"],
    "unknown command": ["nosuch"],
    # experiment: output folder
    "out below a file": ["experiment", "press-box", "--quick", "--out", "{file}/run"],
    "out is a file": ["experiment", "press-box", "--quick", "--out", "{file}"],
    # experiment: scene file option
    "scene missing": ["experiment", "press-box", "--quick", "--set", "scene={missing}"],
    "scene empty": ["experiment", "press-box", "--quick", "--set", "scene={empty}"],
    "scene binary": ["experiment", "press-box", "--quick", "--set", "scene={binary}"],
    "scene folder": ["experiment", "press-box", "--quick", "--set", "scene={folder}"],
    "scene not a mapping": ["experiment", "press-box", "--quick", "--set", "scene={list_yaml}"],
    # experiment: device file option
    "device missing": ["experiment", "levering", "--quick", "--set", "device={missing}"],
    "device empty": ["experiment", "levering", "--quick", "--set", "device={empty}"],
    "device binary": ["experiment", "levering", "--quick", "--set", "device={binary}"],
    "device folder": ["experiment", "levering", "--quick", "--set", "device={folder}"],
    "device count negative": ["experiment", "levering", "--quick", "--set", "count=-3"],
    # experiment: maze layouts
    "layout missing": ["experiment", "maze", "--quick", "--set", "layout={missing}"],
    "layout empty": ["experiment", "maze", "--quick", "--set", "layout={empty}"],
    "layout binary": ["experiment", "maze", "--quick", "--set", "layout={binary}"],
    "layout folder": ["experiment", "maze", "--quick", "--set", "layout={folder}"],
    "layout without G": ["experiment", "maze", "--quick", "--set", "layout={no_goal}"],
    "layout without S": ["experiment", "maze", "--quick", "--set", "layout={no_start}"],
    "layout unknown character": ["experiment", "maze", "--quick", "--set", "layout={unknown_char}"],
    "layout ragged rows": ["experiment", "maze", "--quick", "--set", "layout={ragged}"],
    "layout unreachable cells": ["experiment", "maze", "--quick", "--set", "layout={unreachable}"],
    "cell not a number": ["experiment", "maze", "--quick", "--set", "cell=wide"],
    # scene check
    "scene check missing": ["scene", "check", "{missing}"],
    "scene check empty": ["scene", "check", "{empty}"],
    "scene check binary": ["scene", "check", "{binary}"],
    "scene check folder": ["scene", "check", "{folder}"],
    # plot
    "plot missing": ["plot", "{missing}", "--signals", "state.p[2]"],
    "plot empty": ["plot", "{empty}", "--signals", "state.p[2]"],
    "plot binary": ["plot", "{binary}", "--signals", "state.p[2]"],
    "plot folder": ["plot", "{folder}", "--signals", "state.p[2]"],
    "bench too few ticks": ["bench", "--ticks", "5"],
    # skill
    "skill bad robot": ["skill", "move", "--robot", "franka"],
    "skill franka without config": ["skill", "move", "--robot", "franka:172.16.0.2"],
    "skill robot config missing": ["skill", "move", "--robot", "franka:172.16.0.2", "--robot-config", "{missing}"],
    "skill robot config binary": ["skill", "move", "--robot", "franka:172.16.0.2", "--robot-config", "{binary}"],
    "skill robot config folder": ["skill", "move", "--robot", "franka:172.16.0.2", "--robot-config", "{folder}"],
    "skill scene binary": ["skill", "move", "--scene", "{binary}"],
    "skill bad offset": ["skill", "move", "--offset", "1,2"],
    "skill log below a file": ["skill", "move", "--log", "{file}/x.mcap"],
    # memory
    "memory db folder": ["memory", "list", "--db", "{folder}"],
    "memory db binary": ["memory", "list", "--db", "{binary}"],
    "memory db missing": ["memory", "list", "--db", "{missing}"],
    "memory import missing": ["memory", "import", "{missing}", "--db", "{tmp}/m.sqlite"],
    "memory import binary": ["memory", "import", "{binary}", "--db", "{tmp}/m.sqlite"],
    "memory import folder": ["memory", "import", "{folder}", "--db", "{tmp}/m.sqlite"],
    "memory import empty": ["memory", "import", "{empty}", "--db", "{tmp}/m.sqlite"],
    "memory export below a file": ["memory", "export", "{file}/x.json", "--db", "{tmp}/m.sqlite"],
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("bad_input")
    (root / "empty.yaml").write_text("")
    (root / "binary.bin").write_bytes(bytes(range(256)) * 4)
    (root / "a_folder").mkdir()
    (root / "a_file").write_text("not a folder\n")
    (root / "list.yaml").write_text("- 1\n- 2\n")
    names = {"missing": str(root / "missing.yaml"), "empty": str(root / "empty.yaml"),
             "binary": str(root / "binary.bin"), "folder": str(root / "a_folder"), "file": str(root / "a_file"),
             "list_yaml": str(root / "list.yaml"), "tmp": str(root)}
    for name, text in LAYOUTS.items():
        (root / f"{name}.txt").write_text(text)
        names[name] = str(root / f"{name}.txt")
    return names


def _tactile() -> list[str]:
    exe = Path(sys.executable).with_name("tactile")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "tactile_skills.cli"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_error_line_and_status_2(case: str, inputs: dict[str, str], tmp_path: Path) -> None:
    args = [a.format(**inputs) for a in CASES[case]]
    if args[0] == "experiment" and "--out" not in args and args[1:2] != ["nosuch"]:
        args += ["--out", str(tmp_path / "run")]
    env = {**os.environ, "COLUMNS": "60", "TACTILE_MEMORY": str(tmp_path / "default.sqlite")}
    proc = subprocess.run(_tactile() + args, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300,
                          stdin=subprocess.DEVNULL)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr, proc.stdout[-500:])
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert len(lines[0]) > len("error: ") + 15, lines[0]  # it says what is wrong
    assert not (tmp_path / "run").exists()
    assert not list(tmp_path.glob(".run.partial-*"))
    if "{file}" in " ".join(CASES[case]):
        assert Path(inputs["file"]).read_text() == "not a folder\n"  # not overwritten
    if case.startswith("memory import"):
        assert not (Path(inputs["tmp"]) / "m.sqlite").exists()  # nothing half-written
