"""Kernel compilation (:mod:`tactile_skills.jit`): cached where a directory is writable, never an error.

Each case runs a fresh interpreter on a small kernel module placed in a folder whose
``__pycache__`` cannot be created (a file of that name is in the way, as good as a read-only
install even for root), with the cache directories of the case.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

MODULE = '''
from tactile_skills.jit import kernel


@kernel("f8(f8[::1])")
def total(x):
    s = 0.0
    for v in x:
        s += v
    return s
'''

SCRIPT = '''
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import tiny_kernels
from tactile_skills import jit
print(json.dumps({"value": tiny_kernels.total(np.arange(4.0)), "uncached": jit.UNCACHED,
                  "hits": jit.cache_hits(tiny_kernels.total), "seconds": list(jit.COMPILE_SECONDS.values())}))
'''


def run_kernel(folder: Path, env_changes: dict[str, str | None]) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    for key, value in env_changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(folder)], env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


@pytest.fixture
def read_only_module(tmp_path: Path) -> Path:
    folder = tmp_path / "site"
    folder.mkdir()
    (folder / "tiny_kernels.py").write_text(MODULE)
    (folder / "__pycache__").write_text("not a directory")  # numba's in-tree cache cannot live here
    return folder


def test_without_any_writable_cache_directory_the_kernel_compiles_uncached(read_only_module: Path,
                                                                          tmp_path: Path) -> None:
    blocked = tmp_path / "no-cache-here"
    blocked.write_text("a file, so no cache directory can be made below it")
    result = run_kernel(read_only_module, {"XDG_CACHE_HOME": str(blocked), "HOME": str(blocked)})
    assert result["value"] == 6.0
    assert result["uncached"] == ["tiny_kernels.total"]
    assert result["hits"] == 0


def test_numba_cache_dir_holds_the_cache_of_a_read_only_install(read_only_module: Path, tmp_path: Path) -> None:
    cache = tmp_path / "numba-cache"
    first = run_kernel(read_only_module, {"NUMBA_CACHE_DIR": str(cache)})
    assert (first["value"], first["uncached"], first["hits"]) == (6.0, [], 0)
    assert any(cache.rglob("*.nbi")), "the compiled kernel was not written to NUMBA_CACHE_DIR"
    second = run_kernel(read_only_module, {"NUMBA_CACHE_DIR": str(cache)})
    assert (second["value"], second["hits"]) == (6.0, 1)  # loaded, not compiled


def test_the_user_cache_directory_is_the_fallback(read_only_module: Path, tmp_path: Path) -> None:
    user_cache = tmp_path / "xdg"
    env = {"XDG_CACHE_HOME": str(user_cache), "NUMBA_CACHE_DIR": None}
    assert run_kernel(read_only_module, env)["hits"] == 0
    assert any((user_cache / "numba").rglob("*.nbi"))
    assert run_kernel(read_only_module, env)["hits"] == 1


IMPORT_SCRIPT = '''
import json, sys
import tactile_skills.bench, tactile_skills.cli, tactile_skills.motion.teaching
import tactile_skills.motion.cartesian_dmp, tactile_skills.robot.franka, tactile_skills.sim.mujoco_robot
before = "numba" in sys.modules
from tactile_skills.motion.cartesian_dmp import CartesianDMP
CartesianDMP([[0.0] * 6] * 3, 1.0, [0.0] * 3, [0.1] * 3)
print(json.dumps({"before": before, "after": "numba" in sys.modules}))
'''


def test_importing_the_backends_and_motion_modules_does_not_load_numba() -> None:
    """The state-mapping and motion kernels load with the first object that uses them, not on import."""
    out = subprocess.run([sys.executable, "-c", IMPORT_SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == {"before": False, "after": True}
