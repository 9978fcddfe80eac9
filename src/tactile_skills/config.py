"""Typed, validated configuration loaded from YAML files a user can write.

Every configuration object is a pydantic model with ``extra="forbid"``, so a misspelt key is an
error, and its defaults are the seed's values (each model's docstring cites them). Validation
errors become one-line :class:`~tactile_skills.errors.ConfigError` messages that name the file,
the field and what would be accepted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from tactile_skills.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class Config(BaseModel):
    """Base class of every validated configuration: unknown keys are rejected, frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=False)


def describe_validation_error(err: ValidationError, source: str) -> str:
    """One line naming the first offending field, the problem and the offending input."""
    first = err.errors()[0]
    loc = ".".join(str(part) for part in first["loc"])
    raised = first.get("ctx", {}).get("error") if first["type"] == "value_error" else None
    extra = f"; {len(err.errors()) - 1} more problem(s)" if len(err.errors()) > 1 else ""
    if raised is not None:  # a model's own check: its message already names the value
        return f"{source}: {loc + ': ' if loc else ''}{raised}{extra}"
    message = first["msg"]
    shown = repr(first.get("input"))
    shown = f" (got {shown})" if len(shown) <= 60 and "got " not in message else ""
    return f"{source}: {loc or '(top level)'}: {message}{shown}{extra}"


def validate(model: type[M], data: Any, source: str) -> M:
    """Validate ``data`` against ``model``, raising a one-line :class:`ConfigError`."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(describe_validation_error(err, source)) from None


def read_text(path: str | Path, what: str = "an existing YAML file") -> str:
    """The UTF-8 text of the file ``path``, or a one-line :class:`ConfigError` saying why not.

    ``what`` names what the file should be (``"a maze layout (.txt)"``) for the message. A
    missing path, a folder, an unreadable, empty or non-text (binary) file are each named.
    """
    p = Path(path)
    hint = f"pass the path of {what}"
    if not p.exists():
        raise ConfigError(f"{p}: no such file; {hint}")
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, not a file; {hint}")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{p}: cannot be read ({err.strerror or err}); {hint}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: is not a text (UTF-8) file; {hint}") from None
    if not text.strip():
        raise ConfigError(f"{p}: the file is empty; {hint}")
    return text


def read_yaml(path: str | Path, what: str = "an existing YAML file") -> Any:
    """Parse a YAML file, raising :class:`ConfigError` for a missing, unreadable, malformed or
    empty file (one holding only comments counts as empty; write ``{}`` for all defaults)."""
    p = Path(path)
    text = read_text(p, what)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "malformed YAML"
        raise ConfigError(f"{p}:{where}: {problem}") from None
    if data is None:
        raise ConfigError(f"{p}: the file is empty; pass the path of {what}")
    return data


def load_yaml(model: type[M], path: str | Path) -> M:
    """Read ``path`` and validate it against ``model``."""
    return validate(model, read_yaml(path), str(path))
