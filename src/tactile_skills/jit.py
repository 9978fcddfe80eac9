"""Compiled kernels of the 1 kHz tick (numba), and what compiling them cost.

A *kernel* is the per-tick arithmetic of one law as one compiled function over the packed
state and reference buffers (:mod:`tactile_skills.packed`); the Python class of the law is a
thin shell that calls it. Rules every kernel module follows:

* **Compiled before the first tick.** :func:`kernel` compiles for its explicit signature when
  it is applied, and kernel modules are imported by the classes that use them when the first
  one is constructed (so ``import tactile_skills`` and the command line do not pay for numba).
  A call with other types raises ``TypeError`` instead of compiling in the middle of a run.
* **Cached where it can be.** ``cache=True`` stores the machine code in the ``__pycache__``
  next to the source; when that is not writable (a read-only install) numba uses
  ``$NUMBA_CACHE_DIR`` if set, else the user cache directory (``~/.cache/numba``), and when no
  directory is writable it refuses to cache: the kernel is then compiled without a cache (each
  process pays the compile) and listed in :data:`UNCACHED`, never an error.
* **Invalidation is by the kernel's own source file only.** numba recompiles when that file
  changes, but not when a called function in another file or a module global changes. So a
  kernel calls only :func:`helper` functions of its own file, and constants from other modules
  (the offsets of the packed buffers) enter through the closure of a builder function, whose
  values are part of the cache key.
* **numpy's floating-point semantics** (``error_model="numpy"``): ``x / 0`` is inf or NaN
  as in numpy, never an exception, so a non-finite input reaches the safety layer as it did.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

#: Seconds spent compiling (or loading from the cache) each kernel in this process, by name.
COMPILE_SECONDS: dict[str, float] = {}
#: Kernels compiled without a cache because no cache directory was writable.
UNCACHED: list[str] = []

_OPTIONS: dict[str, Any] = {"error_model": "numpy", "nogil": True}


def kernel(signature: str) -> Callable[[F], F]:
    """Compile ``fn`` now for ``signature`` (numba ``njit``, cached; see the module docstring)."""

    def compile_now(fn: F) -> F:
        from numba import njit

        name = f"{fn.__module__}.{fn.__qualname__}"
        start = time.perf_counter()
        try:
            compiled = njit(signature, cache=True, **_OPTIONS)(fn)
        except RuntimeError as err:  # "cannot cache function ...: no locator available"
            if "cannot cache" not in str(err):
                raise
            UNCACHED.append(name)
            compiled = njit(signature, cache=False, **_OPTIONS)(fn)
        COMPILE_SECONDS[name] = time.perf_counter() - start
        return cast(F, compiled)

    return compile_now


def helper(fn: F) -> F:
    """A function kernels of the same file call; compiled into them, not called from Python."""
    from numba import njit

    return cast(F, njit(**_OPTIONS)(fn))


def cache_hits(fn: Callable[..., Any]) -> int:
    """How many signatures of the kernel ``fn`` this process loaded from the cache."""
    stats = getattr(fn, "stats", None)
    return 0 if stats is None else sum(stats.cache_hits.values())
