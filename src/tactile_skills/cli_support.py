"""What every ``tactile`` sub-command shares: the stderr console and the one-line failure."""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn

import typer
from rich.console import Console

from tactile_skills.errors import ConfigError

console = Console(stderr=True)


def output_file(path: Path, option: str) -> Path:
    """``path`` checked, before any work, as a file a command can write: its folder exists or
    can be made, and ``path`` itself is not a folder; else a one-line :class:`ConfigError`
    naming ``option``."""
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; name a file to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"{option} {path}: cannot make its folder ({err.strerror or err}); "
                          "name a file in a folder you can write") from None
    return path


def fail(err: Exception) -> NoReturn:
    """Print ``error: <message>`` on one line and exit with status 2."""
    console.print(f"[red]error:[/red] {err}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)
