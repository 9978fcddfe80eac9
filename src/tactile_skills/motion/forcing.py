"""The pieces every DMP of this package shares: basis functions, forcing term, attractor.

Transformation system, per dimension, of the periodic DMP (seed A.1 eq. (30)–(31)) and of the
discrete DMP (Ijspeert et al. 2013, with ``Ω = 1/τ``)::

    ż = Ω (α_z (β_z e − z) + f),   ẋ = Ω z   ⇔   ẍ = Ω² (α_z (β_z e − ẋ/Ω) + f)

with ``e = x_g − x`` the distance to the attractor (for orientation ``2 log(g * q̄)``, rad) and
``Ω`` the rate (rad/s for the periodic DMP, 1/s for the discrete one). Its inverse gives the
forcing target of a demonstration ``(x, ẋ, ẍ)``::

    f_d = ẍ / Ω² − α_z (β_z e − ẋ / Ω)

Forcing term (seed A.1 eq. (32)) with activations ``ψ (N,)``, weights ``ω (N, m)`` — row ``i``
is the seed's weight vector ``ω_i ∈ R^m`` — and a scale ``σ`` (1 for the periodic DMP, the
phase ``x`` for the discrete one)::

    f = σ Σ_i ω_i ψ_i / Σ_i ψ_i

Basis functions:

* periodic (seed A.1 eq. (33)): ``ψ_i(s) = exp(h cos(s − c_i))``, ``c_i = 2π (i − 1) / N``;
* discrete: ``ψ_i(x) = exp(−h_i (x − c_i)²)``, ``c_i = exp(−α_x (i − 1) / (N − 1))`` (equally
  spaced in time), ``h_i = 1 / (c_{i+1} − c_i)²`` (``h_N = h_{N−1}``).

Batch fitting minimises ``Σ_t ‖σ_t Σ_i ω_i ψ_i(t) / Σ_i ψ_i(t) − f_d(t)‖² + r ‖ω‖²`` with a
ridge ``r`` relative to the mean feature energy, which keeps the heavily overlapping bases of
the seed's parameters well conditioned.
"""

from __future__ import annotations

import copy
import math
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray

#: ridge of the batch fit, relative to the mean squared feature
RIDGE = 1e-10


class PackedViews:
    """Mixin of a primitive whose public arrays are views of its packed arrays (the kernels' buffers).

    Assigning to one of the names in ``_VIEWS`` copies into the view, as for the fields of a
    :class:`~tactile_skills.packed.PackedRecord`, so the view never goes stale; reading is a plain
    attribute lookup. :meth:`_set_views` (re)binds the views themselves.
    """

    _VIEWS: ClassVar[frozenset[str]] = frozenset()

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self._VIEWS and name in self.__dict__:
            self.__dict__[name][...] = value
        else:
            object.__setattr__(self, name, value)

    def _set_views(self, **views: FloatArray) -> None:
        self.__dict__.update(views)


class Rebindable(Protocol):
    def _bind(self) -> None: ...


R = TypeVar("R", bound=Rebindable)


def deepcopy_rebound(obj: R, memo: dict[int, Any]) -> R:
    """``copy.deepcopy`` of an object whose public arrays are views of its packed arrays.

    A plain deep copy would copy each view on its own, cutting it off from the packed array the
    kernel writes; this copies the instance dict (compiled kernels and other callables are
    shared, not copied), then lets ``obj._bind()`` make the copy's views again.
    """
    cls = type(obj)
    new = cls.__new__(cls)
    memo[id(obj)] = new
    for key, value in obj.__dict__.items():
        new.__dict__[key] = value if callable(value) else copy.deepcopy(value, memo)
    new._bind()
    return new


def require_count(name: str, value: int) -> int:
    """``value`` as an int ≥ 1, else a one-line :class:`ConfigError` (a ValueError)."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def require_positive(name: str, value: float) -> float:
    """``value`` as a finite float > 0, else a one-line :class:`ConfigError`."""
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def require_array(name: str, value: ArrayLike, shape: tuple[int | None, ...]) -> FloatArray:
    """``value`` as a finite float array of ``shape`` (``None`` = any length), else ConfigError."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != len(shape) or any(n is not None and n != k for n, k in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ")"
        raise ConfigError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite (no NaN or inf)")
    return arr


def require_times(value: ArrayLike) -> FloatArray:
    """Sample times ``t`` (s) ``(T,)``: finite, ``T ≥ 3``, strictly increasing, else ConfigError."""
    t = require_array("t", value, (None,))
    if t.size < 3 or not np.all(np.diff(t) > 0.0):
        raise ConfigError(f"t must hold at least 3 strictly increasing sample times, got {t.size}")
    return t


def periodic_centers(n_basis: int) -> FloatArray:
    """Centres ``c_i = 2π (i − 1) / N`` (rad) of the periodic basis, ``(N,)``."""
    return 2.0 * np.pi * np.arange(n_basis) / n_basis


def von_mises_basis(s: ArrayLike, centers: FloatArray, h: float, out: FloatArray | None = None) -> FloatArray:
    """``ψ_i(s) = exp(h cos(s − c_i))``: ``(N,)`` for a phase ``s``, ``(T, N)`` for ``s`` ``(T, 1)``."""
    out = np.subtract(s, centers, out=out)
    np.cos(out, out=out)
    out *= h
    return np.exp(out, out=out)


def gaussian_centers(n_basis: int, alpha_x: float) -> tuple[FloatArray, FloatArray]:
    """Centres ``c_i`` and widths ``h_i`` of the discrete basis, both ``(N,)``."""
    centers = np.exp(-alpha_x * np.linspace(0.0, 1.0, n_basis))
    if n_basis == 1:
        return centers, np.ones(1)
    widths = 1.0 / np.diff(centers) ** 2
    return centers, np.append(widths, widths[-1])


def gaussian_basis(x: ArrayLike, centers: FloatArray, widths: FloatArray, out: FloatArray | None = None) -> FloatArray:
    """``ψ_i(x) = exp(−h_i (x − c_i)²)``: ``(N,)`` for a phase ``x``, ``(T, N)`` for ``x`` ``(T, 1)``."""
    out = np.subtract(x, centers, out=out)
    np.multiply(out, out, out=out)
    out *= widths
    np.negative(out, out=out)
    return np.exp(out, out=out)


def forcing_target_into(
    out: FloatArray,
    error: FloatArray,
    dx: FloatArray,
    ddx: FloatArray,
    rate: float,
    alpha_z: float,
    beta_z: float,
    scratch: FloatArray,
) -> FloatArray:
    """``f_d = ẍ/Ω² − α_z (β_z e − ẋ/Ω)`` into ``out``; all arrays ``(m,)`` or ``(T, m)``."""
    np.multiply(error, -alpha_z * beta_z, out=out)
    np.multiply(dx, alpha_z / rate, out=scratch)
    out += scratch
    np.multiply(ddx, 1.0 / (rate * rate), out=scratch)
    out += scratch
    return out


def forcing_target(
    error: FloatArray, dx: FloatArray, ddx: FloatArray, rate: float, alpha_z: float, beta_z: float
) -> FloatArray:
    """:func:`forcing_target_into` into a new array shaped like ``error``."""
    out = np.empty_like(error)
    return forcing_target_into(out, error, dx, ddx, rate, alpha_z, beta_z, np.empty_like(error))


class ForcingTerm:
    """``f = σ Σ ω_i ψ_i / Σ ψ_i`` (seed A.1 eq. (32)) for ``m`` dimensions and ``N`` bases.

    The weights live in an ``(N, m + 1)`` buffer whose last column is ones, so one ``dot``
    yields both the weighted sum and ``Σ ψ_i``. :attr:`weights` is a view of it: update it in
    place (as :class:`~tactile_skills.motion.rls.RecursiveLeastSquares` does) or assign to it.
    """

    def __init__(self, n_basis: int, n_dims: int) -> None:
        self.n_basis = require_count("n_basis", n_basis)
        self.n_dims = require_count("n_dims", n_dims)
        self._w = np.zeros((self.n_basis, self.n_dims + 1))
        self._w[:, -1] = 1.0
        self._sums = np.zeros(self.n_dims + 1)

    @property
    def weights(self) -> FloatArray:
        """ω, ``(N, m)``: a view, writable in place."""
        return self._w[:, :-1]

    @weights.setter
    def weights(self, value: ArrayLike) -> None:
        self._w[:, :-1] = require_array("weights", value, (self.n_basis, self.n_dims))

    def evaluate_into(self, psi: FloatArray, scale: float, out: FloatArray) -> FloatArray:
        """Write ``f`` for activations ``psi`` ``(N,)`` into ``out`` ``(m,)``; no allocation."""
        sums = self._sums
        np.dot(psi, self._w, out=sums)
        return np.multiply(sums[:-1], scale / sums[-1], out=out)

    def fit(self, psi: FloatArray, target: FloatArray, scale: ArrayLike = 1.0) -> None:
        """Batch ridge least squares of ω to the forcing target ``(T, m)`` (module docstring)."""
        features = psi * (np.asarray(scale, dtype=float) / psi.sum(axis=1))[..., None]
        gram = features.T @ features
        ridge = RIDGE * max(float(np.trace(gram)) / self.n_basis, 1e-300)
        gram[np.diag_indices_from(gram)] += ridge
        self.weights = np.linalg.solve(gram, features.T @ target)


def transformation_rate_into(
    out: FloatArray,
    error: FloatArray,
    z: FloatArray,
    forcing: FloatArray,
    rate: float,
    alpha_z: float,
    beta_z: float,
    scratch: FloatArray,
) -> FloatArray:
    """``ż = Ω (α_z (β_z e − z) + f)`` into ``out`` ``(m,)``, using ``scratch`` ``(m,)``."""
    np.multiply(error, alpha_z * beta_z, out=out)
    np.multiply(z, alpha_z, out=scratch)
    out -= scratch
    out += forcing
    out *= rate
    return out
