"""The ``tactile`` command line.

Every user error (bad file, unknown name, invalid value) ends with one line on stderr,
``error: ...``, and exit status 2; nothing is half-written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from pydantic import ValidationError
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from tactile_skills.cli_support import console, fail, output_file
from tactile_skills.config import describe_validation_error
from tactile_skills.errors import TactileError
from tactile_skills.skill_cli import app as skill_app
from tactile_skills.store.cli import app as memory_app

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Adaptive and learned contact-rich disassembly skills for a Franka Panda.")
scene_app = typer.Typer(no_args_is_help=True, help="Check and inspect scene files.")
app.add_typer(scene_app, name="scene")
app.add_typer(memory_app, name="memory")
app.add_typer(skill_app, name="skill")



def _parse_options(values: list[str]) -> dict[str, str]:
    options: dict[str, str] = {}
    for item in values:
        if "=" not in item:
            raise TactileError(f"--set {item!r}: write it as key=value, e.g. --set scene=my_scene.yaml")
        key, value = item.split("=", 1)
        options[key.strip()] = value.strip()
    return options


@app.command()
def experiment(
    name: Annotated[str | None, typer.Argument(help="experiment to run (see --list)")] = None,
    list_: Annotated[bool, typer.Option("--list", help="list the experiments and exit")] = False,
    quick: Annotated[bool, typer.Option("--quick", help="short variant (CI, smoke tests)")] = False,
    seed: Annotated[int, typer.Option("--seed", help="seed of every random choice")] = 0,
    out: Annotated[Path | None, typer.Option("--out", help="output folder (default: runs/NAME)")] = None,
    video: Annotated[bool, typer.Option("--video", help="render an MP4 offscreen (slow)")] = False,
    robot: Annotated[str, typer.Option("--robot", help="sim, or franka:<ip> for a real robot")] = "sim",
    set_: Annotated[list[str] | None, typer.Option("--set", help="experiment option key=value (repeatable)")] = None,
) -> None:
    """Run a reproduction of one of the seed's experiments and write its report folder."""
    from tactile_skills.experiments import load_all
    from tactile_skills.experiments.base import EXPERIMENTS
    from tactile_skills.experiments.runner import run_experiment

    try:
        load_all()
        if list_ or name is None:
            table = Table("experiment", "what it reproduces", "seed")
            for exp in sorted(EXPERIMENTS.values(), key=lambda e: e.name):
                table.add_row(exp.name, exp.title, exp.seed_reference)
            Console().print(table)
            return
        if robot != "sim":
            raise TactileError(f"--robot {robot!r}: experiment {name!r} grades its runs with simulator truth, so "
                               "it runs with --robot sim; run skills on a robot with: tactile skill ... --robot "
                               "franka:<ip>")
        options = _parse_options(set_ or [])
        target = out or Path("runs") / name
        with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=console,
                      transient=True) as bar:
            task = bar.add_task(name, total=1.0)

            def progress(message: str, fraction: float) -> None:
                bar.update(task, description=f"{name}: {message}", completed=fraction)

            folder = run_experiment(name, target, quick=quick, seed=seed, video=video, options=options,
                                    progress=progress)
        console.print(f"wrote {folder}/report.md and results.json", highlight=False)
    except TactileError as err:
        fail(err)


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("runs/demo"),
    quick: Annotated[bool, typer.Option("--quick")] = False,
    video: Annotated[bool, typer.Option("--video")] = False,
) -> None:
    """The main job: a stream of heat cost allocators levered with one skill memory (levering-demo)."""
    experiment(name="levering-demo", list_=False, quick=quick, seed=0, out=out, video=video, robot="sim", set_=None)


@app.command()
def plot(
    log: Annotated[Path, typer.Argument(help="an .mcap log written by a run")],
    signals: Annotated[str, typer.Option("--signals", help="comma-separated, e.g. state.p[2],reference.p_d[2]")] = "",
    out: Annotated[Path | None, typer.Option("--out", help="PNG to write (default: LOG with .png)")] = None,
    list_: Annotated[bool, typer.Option("--list", help="list the signals in the log")] = False,
) -> None:
    """Draw signals of a recorded run against time."""
    from tactile_skills.log.plots import plot_signals
    from tactile_skills.log.recorder import read_mcap

    try:
        recording = read_mcap(log)
        if list_:
            for name in recording.signal_names():
                typer.echo(name)
            return
        names = [s for s in (part.strip() for part in signals.split(",")) if s]
        if not names:
            raise TactileError("--signals is empty; name at least one, e.g. --signals state.p[2] (see --list)")
        for n in names:
            recording.signal(n)
        target = output_file(out or log.with_suffix(".png"), "--out")
        plot_signals(recording, names, target, title=log.name)
        console.print(f"wrote {target}", highlight=False)
    except TactileError as err:
        fail(err)


@app.command()
def bench(
    json_: Annotated[bool, typer.Option("--json", help="print one JSON object as the last line")] = False,
    ticks: Annotated[int, typer.Option("--ticks", min=1000, help="ticks per measurement")] = 10000,
) -> None:
    """Measure mj_step, each controller's tick and the loop's real-time factor."""
    from tactile_skills.bench import run_bench

    result = run_bench(ticks, progress=lambda msg: console.print(f"bench: {msg}", highlight=False))
    if json_:
        typer.echo(json.dumps(result))
        return
    table = Table("measure", "value")
    table.add_row("mj_step (µs, median)", f"{result['mj_step_us']}")
    table.add_row("textbook numpy law (µs, median / p99)",
                  f"{result['textbook_us']['median']} / {result['textbook_us']['p99']}")
    for name, stats in result["tick_us"].items():
        table.add_row(f"tick {name} (µs, median / p99)", f"{stats['median']} / {stats['p99']}")
        read = result["read_us"][name]
        table.add_row("  of which read() (µs, median / p99)", f"{read['median']} / {read['p99']}")
        table.add_row(f"real-time factor {name}", f"{result['realtime_factor'][name]}")
    for key, label in (("franka_map_us", "Franka state mapping"), ("periodic_learning_step_us",
                       "periodic DMP + AFO + RLS step"), ("cartesian_dmp_step_us", "Cartesian DMP step")):
        if key in result:
            table.add_row(f"{label} (µs, median / p99)", f"{result[key]['median']} / {result[key]['p99']}")
    for name, value in result["ratios"].items():
        table.add_row(f"ratio {name}", "—" if value is None else f"{value}")
    compile_s = result["compile_s"]
    table.add_row("kernels: compile / load from cache (s)", f"{compile_s['cold']} / {compile_s['cached']}")
    Console().print(table)


@scene_app.command("check")
def scene_check(path: Annotated[Path, typer.Argument(help="a scene YAML file")]) -> None:
    """Validate a scene file and compile it, check that the arm reaches its fixtures' task
    points (maze cells, device tool poses); print what it contains."""
    from tactile_skills.experiments.workcell import device_task_points
    from tactile_skills.sim.reach import check_scene
    from tactile_skills.sim.scene import Scene

    try:
        scene = Scene.from_yaml(path)
        check_scene(scene, device_task_points)
    except TactileError as err:
        fail(err)
        return
    cfg = scene.config
    tool = cfg.robot.tool.type if cfg.robot.tool else "none (bare hand)"
    typer.echo(f"{path}: ok — tool {tool}, {len(cfg.fixtures)} fixture(s): "
               f"{', '.join(f'{f.name} ({f.kind})' for f in cfg.fixtures) or 'none'}; "
               f"{scene.model.nbody} bodies, {scene.model.nv} dofs")


@scene_app.command("schema")
def scene_schema() -> None:
    """Print the JSON schema of scene files."""
    from tactile_skills.sim.scene import SceneConfig

    typer.echo(json.dumps(SceneConfig.model_json_schema(), indent=2))


def main() -> None:
    """Console entry point: every user error is one ``error:`` line and exit status 2.

    Click's usage errors (unknown command or option, a value of the wrong type or range) would
    print a usage block and a framed message; here they become the same one line as every other
    user error. Input errors that escape a command's own handler (a file the OS refuses, a
    value a library rejects while validating input) are named the same way; anything else is a
    bug and keeps its traceback.
    """
    try:
        code = app(standalone_mode=False)
    except typer.Abort:
        _error("interrupted")
    except typer.TyperException as err:  # click's usage errors, as typer vendors them
        format_message = getattr(err, "format_message", None)
        context = getattr(err, "ctx", None)
        where = f" (see: {context.command_path} --help)" if context is not None else ""
        _error(f"{format_message() if format_message else err}{where}")
    except TactileError as err:  # raised outside a command's own handler
        _error(str(err))
    except ValidationError as err:
        _error(describe_validation_error(err, err.title))
    except OSError as err:
        _error(f"{err.filename or 'a file'}: {err.strerror or err}")
    sys.exit(code if isinstance(code, int) else 0)


def _error(message: str) -> NoReturn:
    console.print(f"[red]error:[/red] {' '.join(message.split())}", highlight=False, soft_wrap=True)
    sys.exit(2)


if __name__ == "__main__":
    main()
