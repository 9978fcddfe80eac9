"""Taring: the estimated wrench relative to a baseline captured in free motion before contact.

A real Franka reports ``O_F_ext_hat_K`` with an offset of a few newtons even in free motion
(its model is not the arm's, friction after the torque sensors is unobservable, the sensors
drift; :mod:`tactile_skills.robot.sensing`). The offset changes with the configuration but
little over the few millimetres between "just above the surface" and "in contact", so an
integrator tares: hold still just before the contact phase, average the estimate, and read
every later force relative to that baseline,

    F̃ = F̂ − F̂₀,        F̂₀ = (1/N) Σ_{k ∈ tare window} F̂_k        (N, N·m; ``(6,)``)

:class:`WrenchTare` is the baseline and the subtraction; :func:`tare` is the sub-skill that
holds the reference and captures it. Contact and release are then detected on ``F̃``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from tactile_skills.control.reference import Reference
from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.robot.state import RobotState
from tactile_skills.skills.base import SkillRun

WrenchSignal = Literal["wrench_ext_O", "wrench_ext_tcp", "wrench_ft_tcp"]


class WrenchTare:
    """A baseline of one of the state's wrench signals and the tared reading.

    Before any sample is added the baseline is zero, so an untared reading is the raw one.

    Args:
        signal: which :class:`~tactile_skills.robot.state.RobotState` wrench to tare: the
            Jacobian estimate in ``O`` (default) or in the TCP frame, or the flange F/T sensor.
    """

    def __init__(self, signal: WrenchSignal = "wrench_ext_O") -> None:
        self.signal: WrenchSignal = signal
        #: The captured baseline ``F̂₀`` ``[f; m]`` (N, N·m), ``(6,)``.
        self.baseline = np.zeros(6)
        self._sum = np.zeros(6)
        self._n = 0
        self._out = np.zeros(6)

    @property
    def samples(self) -> int:
        """How many ticks the baseline averages."""
        return self._n

    def clear(self) -> None:
        """Forget the baseline (start a new capture)."""
        self.baseline[:] = 0.0
        self._sum[:] = 0.0
        self._n = 0

    def add(self, state: RobotState) -> None:
        """Add one tick's reading to the baseline (the running mean)."""
        self._sum += getattr(state, self.signal)
        self._n += 1
        np.divide(self._sum, self._n, out=self.baseline)

    def wrench(self, state: RobotState) -> FloatArray:
        """The tared wrench ``F̂ − F̂₀`` of this tick, ``(6,)`` (a reused buffer)."""
        return np.subtract(getattr(state, self.signal), self.baseline, out=self._out)

    def component(self, state: RobotState, i: int) -> float:
        """One component of the tared wrench (``i`` = 0…5: fx, fy, fz, mx, my, mz)."""
        return float(getattr(state, self.signal)[i] - self.baseline[i])


def tare(ref: Reference, state: RobotState, duration: float, settle: float = 0.1,
         into: WrenchTare | None = None, phase: str | None = "tare") -> SkillRun[tuple[RobotState, WrenchTare]]:
    """Hold the reference still, let the arm settle for ``settle`` s, then average the wrench
    estimate over ``duration`` s into a (new or given, cleared) :class:`WrenchTare`.

    Call it in free motion just before a contact phase. Returns ``(state, tare)``: the last
    state and the tare.
    """
    if duration <= 0.0:
        raise ValueError(f"tare duration must be > 0 s, got {duration}")
    t = into if into is not None else WrenchTare()
    t.clear()
    if phase is not None:
        ref.phase = phase
    t_start = state.t + settle
    t_end = t_start + duration
    while state.t < t_end:
        if state.t >= t_start:
            t.add(state)
        state = yield ref
    return state, t
