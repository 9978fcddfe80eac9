"""The compiled per-tick steps of the motion primitives (numba; rules in :mod:`tactile_skills.jit`).

The classes of :mod:`~tactile_skills.motion.oscillators`, :mod:`~tactile_skills.motion.periodic_dmp`,
:mod:`~tactile_skills.motion.rls` and :mod:`~tactile_skills.motion.cartesian_dmp` keep their numeric
state in a few packed arrays (named rows of one 2-D array, so the dimensions travel with the
shapes and no per-size compile is needed) and import this module when the first one is
constructed. Each kernel is the plain math of its class's docstring, cited below; everything it
calls is a helper of this file. Inputs are never checked: a non-finite input gives a non-finite
output, as the numpy forms did (``tests/motion_oracles.py``).

Packed arrays (``m`` dimensions, ``N`` basis functions, ``M`` Fourier components, ``k = M + 1``):

* AFO ``rows`` ``(4, m)``: ``θ`` (rad), ``φ`` (rad/s), ``x̂``, ``e``; ``coeffs`` ``(m, 2k)``:
  ``[α | β]`` (units of ``x``);
* periodic DMP ``par`` ``(4,)``: ``s`` (rad), ``α_z``, ``β_z``, ``h``; ``rows`` ``(6, m)``: ``x_g``,
  ``x_0``, ``z``, ``x_d``, ``ẋ_d``, ``ẍ_d``; ``basis`` ``(2, N)``: ``ψ``, centres ``c``;
  ``w`` ``(N, m + 1)``: ``[ω | 1]`` (:class:`~tactile_skills.motion.forcing.ForcingTerm`);
* RLS ``P`` ``(N, m)`` and the weights ``ω`` ``(N, m)`` (a view of the DMP's ``w``);
* Cartesian DMP ``buf`` ``(44 + 3N,)``: see :data:`CARTESIAN_LAYOUT`; ``w`` ``(N, 7)``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from tactile_skills.geometry.rotations import FloatArray
from tactile_skills.jit import helper, kernel

_TWO_PI = 2.0 * math.pi
_MIN_VAL = 1e-15  # MuJoCo's mjMINVAL

#: Fields of the Cartesian DMP's packed buffer, in order: name, size (``N`` for the basis ones).
CARTESIAN_LAYOUT: tuple[tuple[str, int | None], ...] = (
    ("p", 3), ("q", 4), ("goal_p", 3), ("goal_q", 4), ("start_p", 3), ("start_q", 4),
    ("z", 6), ("velocity", 6), ("acceleration", 6), ("error", 6),
    ("psi", None), ("centers", None), ("widths", None),
)


def cartesian_offsets(n_basis: int) -> dict[str, slice]:
    """The slice of each :data:`CARTESIAN_LAYOUT` field for ``n_basis`` basis functions; ``"end"`` the size."""
    out, start = {}, 0
    for name, size in CARTESIAN_LAYOUT:
        n = n_basis if size is None else size
        out[name] = slice(start, start + n)
        start += n
    out["end"] = slice(start, start)
    return out


# --- helpers: the equations -----------------------------------------------------------------------


@helper
def py_min_of(v: FloatArray) -> float:
    """Python's ``min(v.tolist())``: the first entry unless a later one is smaller (a NaN first stays)."""
    out = v[0]
    for i in range(1, v.shape[0]):
        if v[i] < out:
            out = v[i]
    return out


@helper
def afo_update(rows: FloatArray, coeffs: FloatArray, x: FloatArray, rho_imp: float, dt: float, mu: float,
               a: float) -> float:
    """One Euler step of the oscillators (seed A.1 eq. (24)–(28)), per coordinate ``i``::

        x̂_i = Σ_c α_ic cos(c θ_i) + β_ic sin(c θ_i),   e_i = x_i − x̂_i              (26)–(27)
        θ_i ← θ_i + dt (1 − ρ) (φ_i − a e_i sin θ_i),   φ_i ← φ_i − dt (1 − ρ) a e_i sin θ_i  (24)–(25)
        α_ic ← α_ic + dt (1 − ρ) μ cos(c θ_i) e_i,      β_ic ← β_ic + dt (1 − ρ) μ sin(c θ_i) e_i  (28)

    with the harmonics of the old phase; returns ``Ω = min_i φ_i`` (rad/s).
    """
    m = rows.shape[1]
    k = coeffs.shape[1] // 2
    gate = 1.0 - rho_imp
    g_a = gate * a * dt
    g_phi = gate * dt
    g_mu = gate * mu * dt
    for i in range(m):
        theta = rows[0, i]
        pred = 0.0
        for c in range(k):
            pred += coeffs[i, c] * math.cos(c * theta)
        for c in range(k):
            pred += coeffs[i, k + c] * math.sin(c * theta)
        rows[2, i] = pred
        e = x[i] - pred
        rows[3, i] = e
        coupling = e * math.sin(theta) * g_a
        rows[0, i] = theta + rows[1, i] * g_phi - coupling
        rows[1, i] -= coupling
        for c in range(k):
            coeffs[i, c] += math.cos(c * theta) * e * g_mu
            coeffs[i, k + c] += math.sin(c * theta) * e * g_mu
    return py_min_of(rows[1])


@helper
def forcing_value(out: FloatArray, psi: FloatArray, w: FloatArray, scale: float) -> None:
    """``f = σ Σ_i ω_i ψ_i / Σ_i ψ_i`` (seed A.1 eq. (32)) into ``out`` ``(m,)``; ``w = [ω | 1]``."""
    m = w.shape[1] - 1
    total = 0.0
    for j in range(m):
        out[j] = 0.0
    for i in range(psi.shape[0]):
        p = psi[i]
        for j in range(m):
            out[j] += p * w[i, j]
        total += p * w[i, m]
    factor = scale / total
    for j in range(m):
        out[j] *= factor


@helper
def periodic_dmp_step(par: FloatArray, rows: FloatArray, basis: FloatArray, w: FloatArray, gamma: FloatArray,
                      Omega: float, dt: float) -> None:
    """One semi-implicit Euler step of the periodic DMP (seed A.1 eq. (29)–(33)) at ``Ω`` (rad/s)::

        ψ_i = exp(h cos(s − c_i)),   γ = Σ ω_i ψ_i / Σ ψ_i                       (32)–(33)
        ż = Ω (α_z (β_z (x_g − x_d) − z) + γ),   z ← z + dt ż,   ẍ_d = Ω ż          (30)
        ẋ_d = Ω z,   x_d ← x_d + dt ẋ_d,   s ← (s + Ω dt) mod 2π                   (29), (31)

    ``gamma`` ``(m,)`` receives ``γ``; ``ψ`` (``basis[0]``) stays that of the phase the step started from.
    """
    s, alpha_z, beta_z, h = par[0], par[1], par[2], par[3]
    psi, centers = basis[0], basis[1]
    for i in range(psi.shape[0]):
        psi[i] = math.exp(h * math.cos(s - centers[i]))
    forcing_value(gamma, psi, w, 1.0)
    ab = alpha_z * beta_z
    for j in range(rows.shape[1]):
        dz = ((rows[0, j] - rows[3, j]) * ab - rows[2, j] * alpha_z + gamma[j]) * Omega
        rows[2, j] += dz * dt
        rows[5, j] = dz * Omega
        rows[4, j] = rows[2, j] * Omega
        rows[3, j] += rows[4, j] * dt
    par[0] = (s + Omega * dt) % _TWO_PI


@helper
def forcing_target(out: FloatArray, goal: FloatArray, x: FloatArray, dx: FloatArray, ddx: FloatArray,
                   Omega: float, alpha_z: float, beta_z: float) -> None:
    """``γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)``, the inverse of (30)–(31), into ``out`` ``(m,)``."""
    nab = -alpha_z * beta_z
    a_over = alpha_z / Omega
    inv_sq = 1.0 / (Omega * Omega)
    for j in range(out.shape[0]):
        out[j] = (goal[j] - x[j]) * nab + dx[j] * a_over + ddx[j] * inv_sq


@helper
def rls_update(P: FloatArray, weights: FloatArray, psi: FloatArray, gamma_d: FloatArray, rho_imp: float,
               forgetting: float) -> None:
    """The locally weighted RLS update (seed A.1 eq. (34)–(37), :mod:`~tactile_skills.motion.rls`)::

        P_ij ← P_ij / (λ + ψ_i P_ij),   ω_ij ← ω_ij + (1 − ρ) ψ_i P_ij (γ_d,j − ω_ij)
    """
    gate = 1.0 - rho_imp
    for i in range(P.shape[0]):
        p_i = psi[i]
        for j in range(P.shape[1]):
            P[i, j] = P[i, j] / (P[i, j] * p_i + forgetting)
            weights[i, j] += (gamma_d[j] - weights[i, j]) * (P[i, j] * p_i * gate)


@helper
def quat_mul_into(out: FloatArray, a0: float, a1: float, a2: float, a3: float, b: FloatArray) -> None:
    """``out = a b`` (Hamilton product, (w, x, y, z)); ``out`` may be ``b``."""
    w = a0 * b[0] - a1 * b[1] - a2 * b[2] - a3 * b[3]
    x = a0 * b[1] + a1 * b[0] + a2 * b[3] - a3 * b[2]
    y = a0 * b[2] - a1 * b[3] + a2 * b[0] + a3 * b[1]
    z = a0 * b[3] + a1 * b[2] - a2 * b[1] + a3 * b[0]
    out[0], out[1], out[2], out[3] = w, x, y, z


@helper
def normalize4(q: FloatArray) -> None:
    """``q ← q / ‖q‖`` (MuJoCo's ``mju_normalize4``: ``(1, 0, 0, 0)`` below 1e-15, unchanged within 1e-15 of 1)."""
    norm = math.sqrt((q[0] * q[0] + q[1] * q[1]) + (q[2] * q[2] + q[3] * q[3]))
    if norm < _MIN_VAL:
        q[0], q[1], q[2], q[3] = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1.0) > _MIN_VAL:
        inv = 1.0 / norm
        for i in range(4):
            q[i] *= inv


@helper
def rotation_error(e: FloatArray, q_d: FloatArray, q: FloatArray) -> None:
    """``e = 2 log(q_d q̄)`` (rad) on the shorter arc (MuJoCo's ``mju_quat2Vel`` of ``±q_d q̄``)."""
    w = q_d[0] * q[0] + q_d[1] * q[1] + q_d[2] * q[2] + q_d[3] * q[3]
    x = -q_d[0] * q[1] + q_d[1] * q[0] - q_d[2] * q[3] + q_d[3] * q[2]
    y = -q_d[0] * q[2] + q_d[1] * q[3] + q_d[2] * q[0] - q_d[3] * q[1]
    z = -q_d[0] * q[3] - q_d[1] * q[2] + q_d[2] * q[1] + q_d[3] * q[0]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < _MIN_VAL:
        x, y, z = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / s
        x, y, z = x * inv, y * inv, z * inv
    angle = 2.0 * math.atan2(s, w)
    if angle > math.pi:
        angle -= _TWO_PI
    e[0] = x * angle
    e[1] = y * angle
    e[2] = z * angle


@helper
def integrate_quat(q: FloatArray, omega: FloatArray, dt: float) -> None:
    """``q ← exp(ω dt / 2) q``, renormalised (``mju_quatIntegrate`` of the identity, then ``mju_mulQuat``)."""
    norm = math.sqrt(omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2])
    if norm < _MIN_VAL:
        ux, uy, uz = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / norm
        ux, uy, uz = omega[0] * inv, omega[1] * inv, omega[2] * inv
    angle = dt * norm
    if angle != 0.0:
        s = math.sin(angle * 0.5)
        quat_mul_into(q, math.cos(angle * 0.5), ux * s, uy * s, uz * s, q)
    normalize4(q)


@helper
def cartesian_dmp_step(b: FloatArray, w: FloatArray, x: float, tau: float, alpha_z: float, beta_z: float,
                       alpha_x: float, dt: float, o_p: int, o_q: int, o_gp: int, o_gq: int, o_z: int, o_v: int,
                       o_a: int, o_e: int, o_psi: int, o_c: int, o_h: int) -> float:
    """One step of the Cartesian DMP (seed A.3 eq. (11), :mod:`~tactile_skills.motion.cartesian_dmp`)::

        e = [g_p − p;  2 log(g_q q̄)],   ψ_i = exp(−h_i (x − c_i)²),   f = x Σ w_i ψ_i / Σ ψ_i
        ż = (α_z (β_z e − z) + f) / τ,   z ← z + dt ż,   [v; ω] = z / τ,   ÿ = ż / τ
        p ← p + dt v,   q ← exp(ω dt / 2) q (renormalised),   x ← x exp(−α_x dt / τ)

    on the offsets ``o_*`` of :data:`CARTESIAN_LAYOUT` in ``b``; returns the new phase ``x``.
    """
    n = w.shape[0]
    e, z, vel, acc = b[o_e:o_e + 6], b[o_z:o_z + 6], b[o_v:o_v + 6], b[o_a:o_a + 6]
    psi, centers, widths = b[o_psi:o_psi + n], b[o_c:o_c + n], b[o_h:o_h + n]
    for i in range(3):
        e[i] = b[o_gp + i] - b[o_p + i]
    rotation_error(e[3:], b[o_gq:o_gq + 4], b[o_q:o_q + 4])
    for i in range(n):
        d = x - centers[i]
        psi[i] = math.exp(-(d * d * widths[i]))
    forcing_value(acc, psi, w, x)
    rate = 1.0 / tau
    ab = alpha_z * beta_z
    for j in range(6):
        dz = (e[j] * ab - z[j] * alpha_z + acc[j]) * rate
        z[j] += dz * dt
        acc[j] = dz * rate
        vel[j] = z[j] * rate
    for i in range(3):
        b[o_p + i] += vel[i] * dt
    integrate_quat(b[o_q:o_q + 4], vel[3:], dt)
    return x * math.exp(-alpha_x * dt * rate)


# --- kernels ----------------------------------------------------------------------------------------


@functools.cache
def afo_kernel() -> Callable[..., float]:
    """Compile (or load) ``update(rows, coeffs, x, ρ_imp, dt, μ, a) -> Ω`` (:func:`afo_update`)."""

    @kernel("f8(f8[:, ::1], f8[:, ::1], f8[:], f8, f8, f8, f8)")
    def update(rows: FloatArray, coeffs: FloatArray, x: FloatArray, rho_imp: float, dt: float, mu: float,
               a: float) -> float:
        return afo_update(rows, coeffs, x, rho_imp, dt, mu, a)

    update(np.ones((4, 1)), np.zeros((1, 4)), np.zeros(1), 0.0, 0.001, 1.0, 1.0)
    return update


@functools.cache
def periodic_dmp_kernels() -> tuple[Callable[..., None], Callable[..., None]]:
    """Compile (or load) ``step(par, rows, basis, w, γ, Ω, dt)`` (:func:`periodic_dmp_step`) and
    ``target(out, goal, x, ẋ, ẍ, Ω, α_z, β_z)`` (:func:`forcing_target`)."""

    @kernel("void(f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8, f8)")
    def step(par: FloatArray, rows: FloatArray, basis: FloatArray, w: FloatArray, gamma: FloatArray, Omega: float,
             dt: float) -> None:
        periodic_dmp_step(par, rows, basis, w, gamma, Omega, dt)

    @kernel("void(f8[:], f8[::1], f8[:], f8[:], f8[:], f8, f8, f8)")
    def target(out: FloatArray, goal: FloatArray, x: FloatArray, dx: FloatArray, ddx: FloatArray, Omega: float,
               alpha_z: float, beta_z: float) -> None:
        forcing_target(out, goal, x, dx, ddx, Omega, alpha_z, beta_z)

    v = np.zeros(1)
    step(np.array([0.0, 20.0, 5.0, 2.5]), np.zeros((6, 1)), np.zeros((2, 1)), np.ones((1, 2)), v, 1.0, 0.001)
    target(v, v, v, v, v, 1.0, 20.0, 5.0)
    return step, target


@functools.cache
def rls_kernel() -> Callable[..., None]:
    """Compile (or load) ``update(P, ω, ψ, γ_d, ρ_imp, λ)`` (:func:`rls_update`; ``ω`` may be a view)."""

    @kernel("void(f8[:, ::1], f8[:, :], f8[:], f8[:], f8, f8)")
    def update(P: FloatArray, weights: FloatArray, psi: FloatArray, gamma_d: FloatArray, rho_imp: float,
               forgetting: float) -> None:
        rls_update(P, weights, psi, gamma_d, rho_imp, forgetting)

    update(np.ones((1, 1)), np.zeros((1, 1)), np.ones(1), np.zeros(1), 0.0, 0.9995)
    return update


@functools.cache
def periodic_learning_kernel() -> Callable[..., float]:
    """Compile (or load) one online-learning tick of the manipulation primitive (seed A.1 III-C),
    ``learn(afo_rows, afo_coeffs, afo_par, dmp_par, dmp_rows, dmp_basis, w, γ, P, ω, λ, x, ẋ, ẍ, γ_d,
    ρ_imp, dt) -> Ω``::

        Ω = AFO(x, ρ_imp, dt)                   (24)–(28), :func:`afo_update` (``afo_par = [μ, a]``)
        DMP step at Ω                           (29)–(33), :func:`periodic_dmp_step`
        γ_d = ẍ/Ω² − α_z (β_z (x_g − x) − ẋ/Ω)   the forcing target of the measured sample
        RLS(ψ, γ_d, ρ_imp)                      (34)–(37), :func:`rls_update`, with the step's ψ
    """

    @kernel("f8(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], "
            "f8[:, ::1], f8[:, :], f8, f8[:], f8[:], f8[:], f8[::1], f8, f8)")
    def learn(afo_rows: FloatArray, afo_coeffs: FloatArray, afo_par: FloatArray, dmp_par: FloatArray,
              dmp_rows: FloatArray, dmp_basis: FloatArray, w: FloatArray, gamma: FloatArray, P: FloatArray,
              weights: FloatArray, forgetting: float, x: FloatArray, dx: FloatArray, ddx: FloatArray,
              gamma_d: FloatArray, rho_imp: float, dt: float) -> float:
        Omega = afo_update(afo_rows, afo_coeffs, x, rho_imp, dt, afo_par[0], afo_par[1])
        periodic_dmp_step(dmp_par, dmp_rows, dmp_basis, w, gamma, Omega, dt)
        forcing_target(gamma_d, dmp_rows[0], x, dx, ddx, Omega, dmp_par[1], dmp_par[2])
        rls_update(P, weights, dmp_basis[0], gamma_d, rho_imp, forgetting)
        return Omega

    w = np.ones((1, 2))
    v = np.zeros(1)
    learn(np.ones((4, 1)), np.zeros((1, 4)), np.ones(2), np.array([0.0, 20.0, 5.0, 2.5]), np.zeros((6, 1)),
          np.zeros((2, 1)), w, v, np.ones((1, 1)), w[:, :1], 0.9995, v, v, v, v, 0.0, 0.001)
    return learn


@functools.cache
def cartesian_dmp_kernel() -> Callable[..., float]:
    """Compile (or load) ``step(b, w, x, τ, α_z, β_z, α_x, dt) -> x`` (:func:`cartesian_dmp_step`
    on the packed buffer ``b`` of :data:`CARTESIAN_LAYOUT`, ``N = w.shape[0]``)."""
    o = cartesian_offsets(0)
    P, Q, GP, GQ, Z, V, A, E = (o[k].start for k in ("p", "q", "goal_p", "goal_q", "z", "velocity",
                                                     "acceleration", "error"))
    BASIS = o["psi"].start

    @kernel("f8(f8[::1], f8[:, ::1], f8, f8, f8, f8, f8, f8)")
    def step(b: FloatArray, w: FloatArray, x: float, tau: float, alpha_z: float, beta_z: float, alpha_x: float,
             dt: float) -> float:
        n = w.shape[0]
        return cartesian_dmp_step(b, w, x, tau, alpha_z, beta_z, alpha_x, dt, P, Q, GP, GQ, Z, V, A, E, BASIS,
                                  BASIS + n, BASIS + 2 * n)

    b = np.zeros(cartesian_offsets(1)["end"].stop)
    b[Q] = b[GQ] = 1.0
    step(b, np.ones((1, 7)), 1.0, 1.0, 25.0, 6.25, 8.0, 0.001)
    return step
