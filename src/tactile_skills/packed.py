"""Records whose numeric fields live in one contiguous float buffer.

The 1 kHz loop copies, checks and logs the robot state and the reference every tick. Keeping
all their numeric fields in one buffer turns "is every value finite?" into one sum and "log
this tick" into one row copy.

A vector field declared with :class:`Packed` is a numpy view into the buffer stored on the
instance, so reading it costs a plain attribute lookup; assigning to it copies into the buffer
(``__setattr__`` guards it), so the view never goes stale. A scalar field declared with
:class:`PackedScalar` reads and writes as ``float``.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from tactile_skills.geometry.rotations import FloatArray

Default = float | Callable[[], FloatArray]


class Packed:
    """A vector field of length ``size`` of a :class:`PackedRecord`."""

    def __init__(self, size: int, default: Default = 0.0) -> None:
        self.size = size
        self.default = default
        self.name = ""
        self.slice = slice(0, 0)

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: PackedRecord | None, objtype: type | None = None) -> Any:
        """The view (normally found in the instance dict first; this is the typed fallback)."""
        if obj is None:
            return self
        return obj._buf[self.slice]


class PackedScalar(Packed):
    """A scalar field of a :class:`PackedRecord`, read and written as ``float``."""

    def __init__(self, default: float = 0.0) -> None:
        super().__init__(1, default)

    def __get__(self, obj: PackedRecord | None, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        return float(obj._buf[self.slice.start])

    def __set__(self, obj: PackedRecord, value: float) -> None:
        obj._buf[self.slice.start] = value


class PackedRecord:
    """Base class: lays the :class:`Packed` fields of a subclass out in one buffer."""

    _fields: ClassVar[tuple[Packed, ...]] = ()
    _vector_names: ClassVar[frozenset[str]] = frozenset()
    _width: ClassVar[int] = 0
    _buf: FloatArray

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        fields = [v for v in cls.__dict__.values() if isinstance(v, Packed)]
        start = 0
        for f in fields:
            f.slice = slice(start, start + f.size)
            start += f.size
        cls._fields = tuple(fields)
        cls._vector_names = frozenset(f.name for f in fields if not isinstance(f, PackedScalar))
        cls._width = start

    def __init__(self, **values: Any) -> None:
        buf = np.zeros(self._width)
        object.__setattr__(self, "_buf", buf)
        for f in self._fields:
            default = f.default
            buf[f.slice] = default() if callable(default) else default
            if f.name in self._vector_names:
                object.__setattr__(self, f.name, buf[f.slice])
        for name, value in values.items():
            if not any(f.name == name for f in self._fields):
                raise TypeError(f"{type(self).__name__} has no packed field {name!r}")
            setattr(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self._vector_names:
            self.__dict__[name][...] = value
        else:
            object.__setattr__(self, name, value)

    def __deepcopy__(self, memo: dict[int, Any]) -> PackedRecord:
        out = type(self).__new__(type(self))
        buf = self._buf.copy()
        object.__setattr__(out, "_buf", buf)
        for name, value in self.__dict__.items():
            if name == "_buf":
                continue
            if name in self._vector_names:
                sl = next(f.slice for f in self._fields if f.name == name)
                object.__setattr__(out, name, buf[sl])
            else:
                object.__setattr__(out, name, copy.deepcopy(value, memo))
        return out

    @classmethod
    def layout(cls) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of each packed field in buffer order."""
        return tuple((f.name, f.size) for f in cls._fields)

    @classmethod
    def span(cls, *names: str) -> slice:
        """The buffer slice covering the fields ``names``, which must follow each other in this
        order (so one vector operation or one ``struct`` pack covers them all)."""
        slices = {f.name: f.slice for f in cls._fields}
        missing = [n for n in names if n not in slices]
        if missing or not names:
            raise ValueError(f"{cls.__name__} has no packed fields {missing or list(names)}")
        parts = [slices[n] for n in names]
        if any(a.stop != b.start for a, b in itertools.pairwise(parts)):
            raise ValueError(f"{cls.__name__} fields {names} do not follow each other in the packed buffer")
        return slice(parts[0].start, parts[-1].stop)

    @property
    def packed(self) -> FloatArray:
        """The buffer holding every packed field, in :meth:`layout` order."""
        return self._buf
