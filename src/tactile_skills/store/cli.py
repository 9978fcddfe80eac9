"""``tactile memory ...``: look into, export, import and prune the skill memory.

The database is ``--db PATH`` (or an ``sqlite:///`` URL), else ``$TACTILE_MEMORY``, else
``~/.local/share/tactile-skills/memory.sqlite``. Every user error ends with one line on stderr,
``error: ...``, and exit status 2.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from tactile_skills.cli_support import console, fail
from tactile_skills.config import read_text
from tactile_skills.errors import TactileError
from tactile_skills.store.memory import SkillMemory, default_memory_path, open_memory

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Inspect, export, import and prune the skill memory.")

DbOption = Annotated[str | None, typer.Option(
    "--db", help="memory file or sqlite:/// URL (default: $TACTILE_MEMORY, else "
                 "~/.local/share/tactile-skills/memory.sqlite)")]



def _open(db: str | None, create: bool = False) -> SkillMemory:
    return open_memory(db if db is not None else default_memory_path(), create=create)


def _when(stamp: object) -> str:
    return "—" if stamp is None else f"{stamp:%Y-%m-%d %H:%M:%S}"


@app.command("list")
def list_(
    db: DbOption = None,
    device_type: Annotated[str | None, typer.Option("--device-type", help="only this device type")] = None,
) -> None:
    """List the stored skills and graphs."""
    try:
        with _open(db) as memory:
            summaries = memory.summaries(device_type)
            graphs = memory.graphs(device_type)
    except TactileError as err:
        fail(err)
        return
    out = Console()
    table = Table("device type", "skill", "attempts", "success rate", "updated (UTC)")
    for s in summaries:
        rate = s.stats.success_rate
        table.add_row(s.device_type, s.skill, str(s.stats.attempts), "—" if rate is None else f"{rate:.0%}",
                      _when(s.updated_at))
    out.print(table)
    if graphs:
        gtable = Table("graph", "device type", "updated (UTC)")
        for g in graphs:
            gtable.add_row(g.name, g.device_type or "—", _when(g.updated_at))
        out.print(gtable)


@app.command()
def show(
    device_type: Annotated[str, typer.Argument(help="device type, e.g. hca_a")],
    skill: Annotated[str, typer.Argument(help="skill, e.g. levering")],
    db: DbOption = None,
) -> None:
    """Show what a skill learned on a device type: parameters, poses, trajectories, statistics."""
    try:
        with _open(db) as memory:
            rec = memory.load(device_type, skill)
    except TactileError as err:
        fail(err)
        return
    s = rec.stats
    rate = "—" if s.success_rate is None else f"{s.success_rate:.0%}"
    mean = "—" if s.mean_duration_s is None else f"{s.mean_duration_s:.2f} s"
    lines = [
        f"{rec.device_type} / {rec.skill}  (created {_when(rec.created_at)}, updated {_when(rec.updated_at)} UTC)",
        f"attempts {s.attempts}, successes {s.successes} ({rate}), mean duration {mean}, "
        f"last attempt {_when(s.last_attempt)}",
        "parameters:",
        json.dumps(rec.parameters, indent=2, sort_keys=True),
        "contact poses (object frame; m, quaternion w x y z):",
        *(f"  {k}: p = {list(p.position)}, q = {list(p.quat)}" for k, p in sorted(rec.contact_poses.items())),
        "trajectories:",
        *(f"  {k}: shape {list(a.shape)}, {a.dtype}" for k, a in sorted(rec.trajectories.items())),
    ]
    typer.echo("\n".join(lines))


@app.command()
def export(
    out: Annotated[Path, typer.Argument(help="JSON file to write, or - for standard output")],
    db: DbOption = None,
    device_type: Annotated[str | None, typer.Option("--device-type", help="only this device type")] = None,
) -> None:
    """Write the memory (or one device type of it) as a JSON export document."""
    try:
        with _open(db) as memory:
            text = json.dumps(memory.export(device_type), indent=1)
        if str(out) == "-":
            sys.stdout.write(text + "\n")
            return
        _write_atomically(out, text)
    except TactileError as err:
        fail(err)
        return
    except OSError as err:
        fail(TactileError(f"{out}: cannot write ({err.strerror})"))
        return
    console.print(f"wrote {out}", highlight=False)


@app.command("import")
def import_(
    path: Annotated[Path, typer.Argument(help="an export document (JSON)")],
    db: DbOption = None,
) -> None:
    """Load an export document into the memory (entries with the same key are replaced)."""
    try:
        document = _read_document(path)
        with _open(db, create=True) as memory:
            n_skills, n_graphs = memory.import_document(document)
    except TactileError as err:
        fail(err)
        return
    console.print(f"imported {n_skills} skill(s) and {n_graphs} graph(s) from {path}", highlight=False)


@app.command()
def forget(
    device_type: Annotated[str, typer.Argument(help="device type")],
    skill: Annotated[str | None, typer.Argument(help="skill; omit to forget everything about the device type")] = None,
    db: DbOption = None,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="do not ask for confirmation")] = False,
) -> None:
    """Delete a skill of a device type, or everything about a device type."""
    what = f"skill {skill!r} of {device_type!r}" if skill else f"everything about {device_type!r}"
    try:
        with _open(db) as memory:
            if not yes:
                typer.confirm(f"forget {what}?", abort=True)
            n = memory.forget(device_type, skill)
    except TactileError as err:
        fail(err)
        return
    console.print(f"forgot {what} ({n} entr{'y' if n == 1 else 'ies'})", highlight=False)


def _read_document(path: Path) -> object:
    """Parse a JSON export document, with one-line errors for a missing or malformed file."""
    text = read_text(path, "an export written by `tactile memory export`")
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise TactileError(f"{path}: not a JSON export document ({err})") from None


def _write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
