"""The levering success test of seed A.7 eq. (29), sample by sample."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

Verdict = Literal["torque_drop", "lever_angle"]


class SuccessDetector:
    """Seed A.7 eq. (29) and the loose-part condition, sample by sample.

    The resisting torque ``R = −M_x`` is kept over the sliding window ``W = {t_k − t_w … t_k}``,
    restricted to the current push: it empties whenever the commanded stroke turns toward the
    part (``pushing`` rises), and stops counting ``grace`` seconds after the stroke turned back.
    Success is declared when

    * ``max_W R − R(t_k) > M_max`` while the lever angle decreases (``α̇ < −rate_tol``, the lever
      moving into the part) — eq. (29) with the minimum taken after the maximum: a sharp drop
      shortly after a peak (seed 5.2). A push's own rise (the maximum after the minimum), the
      return stroke (α increasing) and the unloading at the top of a stroke against a part that
      still holds (α not decreasing) do not count; a part that gives way lets the loaded lever
      spring forward, so a release at the top of a stroke (within ``grace``) still counts; or
    * the lever angle passes ``α_max`` (``α < α_max``): the part was loose and never resisted.

    Args:
        m_max: ``M_max`` (N·m).
        window: ``t_w`` (s).
        dt: sample period (s).
        rate_tol: how fast the lever angle must fall to count as decreasing (rad/s).
        grace: how long after a push the window still counts (s).

    Attributes:
        drop: ``max_W R − R(t_k)`` of the last sample (N·m).
    """

    def __init__(self, m_max: float, window: float, dt: float, rate_tol: float, grace: float = 0.25) -> None:
        self.m_max = float(m_max)
        self.rate_tol = float(rate_tol)
        self._buf = np.full(max(1, round(window / dt)), -np.inf)
        self._grace = max(0, round(grace / dt))
        self._k = 0
        self._since_push = 0
        self._pushing = False
        self.alpha_max = -math.inf
        self.drop = 0.0

    def reset(self, alpha_max: float) -> None:
        """Start a levering action whose loose-part angle is ``alpha_max`` (rad)."""
        self._buf.fill(-np.inf)
        self._pushing = False
        self._since_push = 0
        self.alpha_max = float(alpha_max)
        self.drop = 0.0

    def update(self, m_x: float, pushing: bool, alpha: float, alpha_rate: float) -> Verdict | None:
        """Feed one sample.

        Args:
            m_x: ``M_x`` (N·m).
            pushing: the commanded stroke goes toward the part (``φ̇ > 0``).
            alpha: the measured lever angle ``α`` (rad).
            alpha_rate: its rate ``α̇`` (rad/s).
        """
        if alpha < self.alpha_max:
            return "lever_angle"
        if pushing and not self._pushing:
            self._buf.fill(-np.inf)
        self._pushing = pushing
        self._since_push = 0 if pushing else self._since_push + 1
        if self._since_push > self._grace:
            self.drop = 0.0
            return None
        resist = -m_x
        self._buf[self._k] = resist
        self._k = (self._k + 1) % self._buf.size
        self.drop = float(self._buf.max()) - resist
        return "torque_drop" if self.drop > self.m_max and alpha_rate < -self.rate_tol else None


