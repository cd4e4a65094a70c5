"""Stance dynamics linearised about legs-vertical, solved by transition matrices.

McGeer 1988 §5 and appendices A, B, E.  With ``Δθ`` the shift from the reference posture
``θ_C = 0, θ_F = π (, θ_T = 0)``, the linearised stance equations are (eq 4–5, 87, 56)

    M0 Ω̇ + C Ω + K (Δθ − Δθ_SE) = 0,

and in first-order form ``d/dτ [Δθ − Δθ_SE; Ω] = A [Δθ − Δθ_SE; Ω]`` with (eq 115, *corrected*:
the two lower blocks are printed swapped)

    A = [[0, I], [−M0⁻¹ K, −M0⁻¹ C]],

whose solution is the transition matrix ``D(τ) = expm(A τ)`` (eq 116, computed with
``jax.scipy.linalg.expm`` rather than an eigen-decomposition), split into the blocks
``D_θθ, D_θΩ, D_Ωθ, D_ΩΩ`` of eqs 7–8; ``∂D/∂τ = A D`` (eq 117).

Two torso models share the code (a static ``torso`` argument):

- ``"stabilised"`` (§18, appendix B; with ``m_T = 0`` this *is* the legs-only biped): 2×2,
  inertia matrix eq 89, ``C = 0``, and ``Δθ_SE = Δθ_W + b γ + a_T θ_T + K⁻¹ ΔT`` (eqs 6, 45,
  85, 90, 91, with the torques of eqs 27–28);
- ``"swaying"`` (§19, appendix A): 3×3, inertia matrix eq 78 at the reference posture, the PD
  torso law of eq 49 giving the damping matrix ``C_T`` (57), stiffness ``K_T*`` (58) and
  equilibrium ``Δθ_SE*`` (59); the gains follow from ``ω_T, ζ_T`` by eqs 50–51.

**Sign conventions and errata.**  ``K`` is ``−∂T_g/∂θ``: the opposite sign to eq 84 as printed
(as printed the swing leg would be statically unstable).  The paper's per-role offsets are
``w_C = w`` and ``w_F = −w`` for a physical leg whose mass centre is ``w`` forward of its axis.
Eq 51 as printed multiplies by ``m_T(c_T² + r_gyr_T²)``; the closed-loop equation
``I θ̈ + k_T τ_T θ̇ + (k_T − m_T c_T) θ = 0`` gives ``ζ_T = k_T τ_T / (2 ω_T m_T (c_T² + r_gyr_T²))``,
which is used here.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax.scipy.linalg import expm

from ._params import WalkerParams

TORSO_MODELS = ("stabilised", "swaying")


def check_torso(torso: str) -> str:
    if torso not in TORSO_MODELS:
        raise ValueError(f"torso must be one of {TORSO_MODELS}, got {torso!r}")
    return torso


def num_coordinates(torso: str) -> int:
    """2 (legs; stabilised torso) or 3 (swaying torso)."""
    return 2 if check_torso(torso) == "stabilised" else 3


def _f(x):
    return jnp.asarray(x, dtype=float)


def _terms(p: WalkerParams):
    m_leg = p.m_leg
    R, r, c, w = _f(p.R), _f(p.r_gyr), _f(p.c), _f(p.w)
    m_H, m_T, c_T, r_T = _f(p.m_H), _f(p.m_T), _f(p.c_T), _f(p.r_gyr_T)
    return m_leg, R, r, c, w, m_H, m_T, c_T, r_T


def torso_gains(p: WalkerParams):
    """``(k_T, τ_T)`` of the PD law (49) from ``ω_T, ζ_T`` (eq 50; eq 51 corrected)."""
    _, _, _, _, _, _, m_T, c_T, r_T = _terms(p)
    inertia = m_T * (c_T ** 2 + r_T ** 2)
    k_T = inertia * _f(p.omega_T) ** 2 + m_T * c_T
    tau_T = 2.0 * _f(p.zeta_T) * _f(p.omega_T) * inertia / k_T
    return k_T, tau_T


def reference_inertia(p: WalkerParams, torso: str = "stabilised"):
    """``M0``: the inertia matrix at legs-vertical (eqs 75–78 at ``θ_C = θ_T = 0, θ_F = π``;
    reduced to eq 89 for the stabilised torso)."""
    m_leg, R, r, c, w, m_H, m_T, c_T, r_T = _terms(p)
    l = 1.0
    I_C = m_leg * (r ** 2 + c ** 2 + w ** 2) + (m_leg + m_T + m_H) * l ** 2  # eq 75
    I_F = m_leg * (r ** 2 + (l - c) ** 2 + w ** 2)  # eq 76
    I_FC = -m_leg * l * (l - c)  # eq 77 at cos(θ_F − θ_C) = cos θ_F = −1
    I_TC = m_T * c_T * l
    I_T = m_T * (r_T ** 2 + c_T ** 2)
    if check_torso(torso) == "stabilised":
        return jnp.stack([jnp.stack([I_C + I_TC, I_FC]), jnp.stack([I_FC, I_F])])  # eq 89
    zero = jnp.zeros_like(I_C)
    return jnp.stack([jnp.stack([I_C, I_FC, I_TC]), jnp.stack([I_FC, I_F, zero]),
                      jnp.stack([I_TC, zero, I_T])])  # eq 78


def _gravity_linearisation(p: WalkerParams):
    """3-vectors/diagonal of the linearised gravity torque ``T_g ≈ T_0 + T_γ γ + T_θT θ_T − k Δθ``.

    From eqs 80–83: ``k`` is the diagonal of ``K_T`` (corrected sign), ``T_0`` the offset term
    (eq 85's vector), ``T_γ`` the slope term (eq 86's vector).
    """
    m_leg, R, r, c, w, m_H, m_T, c_T, r_T = _terms(p)
    l, g = 1.0, 1.0
    k = g * jnp.stack([-(m_leg * (c - R) + (m_leg + m_T + m_H) * (l - R)),
                       m_leg * (l - c), -m_T * c_T])
    T0 = g * jnp.stack([m_leg * w, m_leg * w, jnp.zeros_like(w)])  # w_C = w, w_F = −w
    Tg = g * jnp.stack([m_leg * c + (m_leg + m_T + m_H) * l, -m_leg * (l - c), m_T * c_T])
    return k, T0, Tg


def stiffness(p: WalkerParams, torso: str = "stabilised"):
    """Stance stiffness ``K`` (eq 84 with the sign corrected; ``K_T*`` of eq 58 when swaying)."""
    k, _, _ = _gravity_linearisation(p)
    if check_torso(torso) == "stabilised":
        return jnp.diag(k[:2])
    k_T, _ = torso_gains(p)
    pd = jnp.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return jnp.diag(k) + k_T * pd


def damping(p: WalkerParams, torso: str = "stabilised"):
    """Stance damping ``C`` (zero; ``C_T`` of eq 57 when swaying)."""
    if check_torso(torso) == "stabilised":
        return jnp.zeros((2, 2))
    k_T, tau_T = torso_gains(p)
    pd = jnp.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return k_T * tau_T * pd


def equilibrium_terms(p: WalkerParams, torso: str = "stabilised"):
    """``(Δθ_W, b, a_T, Δθ_T)`` with ``Δθ_SE = Δθ_W + b γ + a_T θ_T + Δθ_T`` (eqs 6, 45, 60).

    ``Δθ_T`` is the shift due to the constant torques ``T_C, T_H`` (eqs 27–28).  For the swaying
    torso ``θ_T`` is the set point ``θ_T*`` and the terms are those of eq 60.
    """
    k, T0, Tg = _gravity_linearisation(p)
    T_C, T_H = _f(p.T_C), _f(p.T_H)
    dT = jnp.stack([T_C + T_H, -T_H, jnp.zeros_like(T_C)])
    m_T, c_T = _f(p.m_T), _f(p.c_T)
    if check_torso(torso) == "stabilised":
        K = jnp.diag(k[:2])
        rows = jnp.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]])  # stance + torso, swing (eq 88)
        solve = lambda v: jnp.linalg.solve(K, rows @ v)
        a_T = jnp.linalg.solve(K, jnp.stack([m_T * c_T, jnp.zeros_like(c_T)]))  # eq 91
        return solve(T0), solve(Tg), a_T, solve(dT)  # eqs 85, 90, 91
    k_T, _ = torso_gains(p)
    Kstar = stiffness(p, torso)
    solve = lambda v: jnp.linalg.solve(Kstar, v)
    a_T = solve(k_T * jnp.array([-1.0, 0.0, 1.0]))
    return solve(T0), solve(Tg), a_T, solve(dT)  # eq 59–60


def static_equilibrium(p: WalkerParams, gamma, torso: str = "stabilised"):
    """``Δθ_SE`` (eq 6 / 45 / 60) for slope ``γ`` (torso angle or set point ``p.theta_T``)."""
    W, b, a_T, dT = equilibrium_terms(p, torso)
    return W + b * gamma + a_T * _f(p.theta_T) + dT


def system_matrix(p: WalkerParams, torso: str = "stabilised"):
    """``A`` of eq 115 (lower blocks in the corrected order ``[−M0⁻¹K, −M0⁻¹C]``)."""
    n = num_coordinates(torso)
    M0 = reference_inertia(p, torso)
    lower = -jnp.linalg.solve(M0, jnp.concatenate([stiffness(p, torso), damping(p, torso)],
                                                 axis=1))
    upper = jnp.concatenate([jnp.zeros((n, n)), jnp.eye(n)], axis=1)
    return jnp.concatenate([upper, lower], axis=0)


def transition_matrix(p: WalkerParams, tau, torso: str = "stabilised"):
    """``D(τ) = expm(A τ)`` (eq 116), ``(2n, 2n)``: blocks ``[[D_θθ, D_θΩ], [D_Ωθ, D_ΩΩ]]``."""
    return expm(system_matrix(p, torso) * tau)


def swing_frequency(p: WalkerParams, torso: str = "stabilised"):
    """``ω_F``: frequency of the swing mode of the coupled linearised stance equations.

    The legs-only (or stabilised-torso) ``−M0⁻¹K`` has one positive eigenvalue (the toppling
    stance mode) and one negative, ``−ω_F²``.  For the swaying torso the stabilised-torso value
    is returned (the torso held), which is how the paper quotes ``ω_F`` (§26).
    """
    del torso
    M0 = reference_inertia(p, "stabilised")
    K = stiffness(p, "stabilised")
    # eigenvalues of the 2x2 matrix −M0⁻¹K in closed form (real for these systems)
    B = -jnp.linalg.solve(M0, K)
    tr = B[0, 0] + B[1, 1]
    det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
    disc = jnp.sqrt(jnp.maximum(tr ** 2 - 4.0 * det, 0.0))
    lam_min = 0.5 * (tr - disc)
    return jnp.sqrt(jnp.maximum(-lam_min, 0.0))
