"""The levering success detector (seed A.7 eq. (29) and the loose-part angle) on synthetic traces.

Each trace is a sampled levering action: the commanded angle φ(t) = g(t) + A sin(2πt/t_c) of
eq. (26) decides when a push is on (φ̇ > 0), the lever angle α(t) = α₀ − φ_actual(t) and the
torque M_x(t) are made up to show one behaviour each.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile_skills.skills.lever_detector import SuccessDetector

DT = 0.001
M_MAX = 0.25
T_C = 3.0
A = math.radians(10.0)
ALPHA0 = math.radians(80.0)
ALPHA_MAX = ALPHA0 - math.radians(8.0)
RATE_TOL = math.radians(2.0)


def commanded(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """φ(t) and φ̇(t) of eq. (26) with g(t) = 0.1 A t / t_c."""
    g = 0.1 * A / T_C
    w = 2 * math.pi / T_C
    return g * t + A * np.sin(w * t), g + A * w * np.cos(w * t)


def replay(m_x: np.ndarray, pushing: np.ndarray, alpha: np.ndarray,
           rate_noise: np.ndarray | None = None) -> tuple[str | None, int]:
    """Feed a trace sample by sample; return the first verdict and its index (or ``None, -1``).
    The lever's rate is the derivative of ``alpha`` (plus ``rate_noise``, rad/s), as the robot
    measures it from its joint velocities."""
    det = SuccessDetector(M_MAX, 1.5, DT, RATE_TOL)
    det.reset(ALPHA_MAX)
    rate = np.gradient(alpha, DT) + (0.0 if rate_noise is None else rate_noise)
    for k in range(len(m_x)):
        verdict = det.update(float(m_x[k]), bool(pushing[k]), float(alpha[k]), float(rate[k]))
        if verdict is not None:
            return verdict, k
    return None, -1


def held_part(t: np.ndarray, k_lever: float = 20.0, play: float = math.radians(3.0)) -> tuple[np.ndarray, ...]:
    """A part that never lets go: the lever turns freely up to ``play`` past contact, then the
    torque grows with the lagging spring (``M_x = −k (φ − play)``) and falls as the push returns."""
    phi, phi_rate = commanded(t)
    turned = np.minimum(np.maximum(phi, 0.0), play)
    m_x = -0.05 - k_lever * np.maximum(phi - play, 0.0)
    return m_x, phi_rate > 0, ALPHA0 - turned


def test_noise_and_the_sinusoid_of_a_held_part_are_no_success(rng: np.random.Generator) -> None:
    t = np.arange(0.0, 4 * T_C, DT)
    m_x, pushing, alpha = held_part(t)
    noisy = m_x + rng.normal(0.0, 0.02, t.size)  # σ of M_x the simulated robot estimates at rest: 0.019 N·m
    assert np.ptp(noisy) > 5 * M_MAX  # each push swings far more than M_max: eq. (29) as plain max − min would fire
    rate_noise = rng.normal(0.0, math.radians(0.5), t.size)
    assert replay(noisy, pushing, alpha + rng.normal(0.0, 1e-6, t.size), rate_noise) == (None, -1)


def test_a_sharp_drop_while_the_lever_advances_is_success(rng: np.random.Generator) -> None:
    t = np.arange(0.0, 2 * T_C, DT)
    m_x, pushing, alpha = held_part(t)
    k = int(0.6 / DT)  # the latch lets go 0.6 s into the first push
    m_x[k:] = -0.05
    spring_back = np.minimum((t[k:] - t[k]) * math.radians(40.0), math.radians(4.0))
    alpha[k:] = alpha[k] - spring_back
    verdict, at = replay(m_x + rng.normal(0.0, 0.02, t.size), pushing, alpha)
    assert verdict == "torque_drop" and k <= at < k + 20


def test_a_release_at_the_top_of_a_push_still_counts() -> None:
    t = np.arange(0.0, 2 * T_C, DT)
    m_x, pushing, alpha = held_part(t)
    k = int((T_C / 4 + 0.02) / DT)  # just after φ̇ turned negative: the return stroke has begun
    assert not pushing[k]
    m_x[k:] = -0.05
    alpha[k:] = alpha[k] - np.minimum((t[k:] - t[k]) * math.radians(40.0), math.radians(4.0))
    verdict, at = replay(m_x, pushing, alpha)
    assert verdict == "torque_drop" and k <= at < k + 20


def test_a_drop_while_the_lever_angle_increases_does_not_count() -> None:
    t = np.arange(0.0, 2 * T_C, DT)
    m_x, pushing, alpha = held_part(t)
    k = int(0.6 / DT)
    m_x[k:] = -0.05
    alpha[k:] = alpha[k] + np.minimum((t[k:] - t[k]) * math.radians(40.0), math.radians(2.0))  # lever pulled back
    assert replay(m_x, pushing, alpha) == (None, -1)


@pytest.mark.parametrize("start", [0.7 * T_C, 0.75 * T_C])
def test_a_peak_of_an_earlier_push_does_not_count(start: float) -> None:
    t = np.arange(0.0, 2 * T_C, DT)
    m_x, pushing, alpha = held_part(t)
    # The lever jumps forward at the end of the return stroke and at the start of the next push
    # while the torque is low and the first push's peak lies within t_w = 1.5 s = t_c / 2.
    late = (t >= start) & (t < start + 0.2)
    alpha[late] -= np.linspace(0.0, math.radians(2.0), int(late.sum()))
    alpha[t >= start + 0.2] -= math.radians(2.0)
    assert replay(m_x, pushing, alpha) == (None, -1)


@pytest.mark.parametrize("turn_deg", [7.0, 9.0])
def test_a_loose_part_ends_at_alpha_max(turn_deg: float) -> None:
    t = np.arange(0.0, T_C, DT)
    phi, phi_rate = commanded(t)
    m_x = np.full(t.size, -0.03)  # nothing resists: the lever follows the command
    verdict, at = replay(m_x, phi_rate > 0, ALPHA0 - np.minimum(phi, math.radians(turn_deg)))
    if turn_deg < 8.0:
        assert verdict is None
    else:
        assert verdict == "lever_angle" and phi[at] == pytest.approx(math.radians(8.0), abs=math.radians(0.05))
