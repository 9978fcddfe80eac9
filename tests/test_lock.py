"""The lock in requirements/ agrees with pyproject.toml (a stale lock fails here, not on a user's machine)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9._-]+)==([^\s;\\]+)")
DEV_EXTRAS = ("dev", "video", "franka")


def pins(name: str) -> dict[str, str]:
    """``{package: version}`` of a lock file; every pin carries at least one hash."""
    text = (ROOT / "requirements" / name).read_text()
    found: dict[str, str] = {}
    for block in re.split(r"\n(?=\S)", text):
        match = PIN.match(block)
        if match is None:
            continue
        assert "--hash=sha256:" in block, f"{name}: {match.group(1)} is pinned without a hash"
        found[canonicalize_name(match.group(1))] = match.group(2)
    return found


def requirements(extras: tuple[str, ...]) -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in extras:
        reqs += [Requirement(r) for r in project["optional-dependencies"][extra]]
    return reqs


@pytest.mark.parametrize(("lock", "extras"), [("base.txt", ()), ("dev.txt", DEV_EXTRAS)])
def test_every_requirement_is_pinned_at_a_version_it_allows(lock: str, extras: tuple[str, ...]) -> None:
    locked = pins(lock)
    for req in requirements(extras):
        if req.marker is not None and not req.marker.evaluate():
            continue
        name = canonicalize_name(req.name)
        assert name in locked, f"{lock} does not pin {req.name}: run `make lock`"
        assert req.specifier.contains(locked[name], prereleases=True), (
            f"{lock} pins {req.name}=={locked[name]}, outside {req} in pyproject.toml: run `make lock`")


def test_the_test_lock_extends_the_demo_lock_with_the_same_versions() -> None:
    base, dev = pins("base.txt"), pins("dev.txt")
    assert {"mujoco", "numpy", "pip", "setuptools"} <= base.keys()
    assert {k: dev.get(k) for k in base} == base
