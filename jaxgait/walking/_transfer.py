"""Support transfer (heel strike) and toe-off impulse coupling.

McGeer 1988 §6, §13, appendices C, D, F, G.

**Leg angles (eqs 9–13).**  At transfer the landing leg's angle is ``−α`` and the trailing leg's
``Δθ_F`` satisfies ``(l_F − R) cos Δθ_F = (l_C − R) cos α`` (eq 9): ``Δθ_k = λ α_k`` with
``λ = [−1, Δθ_F/α]`` (eqs 10–11).  With a leg-length change (§12) the landing leg is
``l_C = 1 + Δl`` and the trailing leg ``l_F = 1``.

**Speeds (eq 14, appendices C–D).**  The impact is impulsive and inelastic at the landing foot.
Angular momentum is conserved for the whole system about the new contact point, for the trailing
leg about the hip and (swaying torso) for the torso about the hip; with a perfectly stabilised
torso a rotational impulse between torso and new stance leg keeps ``Ω_T = 0`` (appendix D), so
only the first two hold.  Rather than transcribing eqs 92–97 (whose eq 95 carries a typo), the
pre- and post-transfer momentum matrices ``M⁻`` and ``M⁺`` are built from the exact mass-centre
positions of :mod:`._bodies`, evaluated at the transfer configuration; the tests check them
against the paper's formulas.  Then ``Ω⁺ = Λ Ω(τ_k)`` with ``Λ = M⁺⁻¹ M⁻`` (eq 100; the flip
``F`` is folded in because ``M⁻`` here acts on the pre-transfer indexing).

**Toe-off impulse (eqs 32–35, 118–120).**  An impulse ``P = [P_normal, P_forward]`` on the
trailing foot's centre of curvature ``a`` right after transfer changes the speeds by
``ΔΩ = M⁻¹ G_aᵀ P = Γ_a P`` (eq 35), ``G_a = ∂V_a/∂Ω`` in the same [normal, forward] order.
The work it does is ``E = Pᵀ G_a (Ω⁻ + ½ Γ_a P)`` (eq 118); for a push of given energy ``E`` at
angle ``ε`` to the trailing leg, ``P = P p`` with ``p = [cos(α_F + ε), sin(α_F + ε)]`` (eq 120,
``α_F`` the trailing leg's angle, ``= α`` with matched legs) and ``P`` the positive root of
that quadratic.
"""
from __future__ import annotations

import jax.numpy as jnp

from . import _bodies
from ._linear import check_torso
from ._params import WalkerParams


def _f(x):
    return jnp.asarray(x, dtype=float)


def trailing_angle(p: WalkerParams, alpha):
    """``Δθ_F`` of the trailing leg at the start of a step (eq 9), landing leg ``1 + Δl``."""
    R, dl = _f(p.R), _f(p.delta_l)
    ratio = (1.0 + dl - R) / (1.0 - R)
    return jnp.arccos(jnp.clip(ratio * jnp.cos(alpha), -1.0, 1.0))


def start_angles(p: WalkerParams, alpha):
    """``Δθ_k = λ α_k = [−α, Δθ_F]`` (eqs 10–11) for the legs."""
    return jnp.stack([-alpha, trailing_angle(p, alpha)])


def heel_strike_residual(p: WalkerParams, dtheta):
    """Zero at heel strike: ``Δθ_C − Δθ_F'(α')`` with ``α' = −Δθ_F`` (the end-of-step form of
    eq 13, ``Δθ(τ_k) = F λ α_{k+1}``); with matched legs simply ``Δθ_C + Δθ_F``.

    It passes from negative to positive at heel strike once the swing leg is ahead.
    """
    alpha_next = -dtheta[1]
    return dtheta[0] - trailing_angle(p, alpha_next)


def _pre_post(p: WalkerParams, q_old):
    """Pre-/post-transfer coordinates and lengths given the pre-transfer ``q_old`` (3,)."""
    l_stance_old, l_swing_old = 1.0, 1.0 + _f(p.delta_l)
    q_new = jnp.stack([q_old[1] - jnp.pi, q_old[0] + jnp.pi, q_old[2]])
    return (l_stance_old, l_swing_old), q_new, (l_swing_old, l_stance_old)


def transfer_matrices(p: WalkerParams, q_old, torso: str = "stabilised"):
    """``(M⁺, M⁻, q_new)``: momentum matrices after/before transfer (appendices C–D).

    ``q_old = (θ_C, θ_F, θ_T)`` just before heel strike (pre-transfer indexing).  ``M⁻`` acts on
    the pre-transfer speeds, ``M⁺`` on the post-transfer ones; ``n×n`` with ``n = 2`` for the
    stabilised torso (``Ω_T = 0``) and 3 for the swaying torso.
    """
    check_torso(torso)
    lengths_old, q_new, lengths_new = _pre_post(p, q_old)
    R = _f(p.R)
    _, _, foot_old = _bodies.key_points(p, q_old, lengths_old)
    contact = foot_old - jnp.stack([jnp.zeros_like(R), R])
    rows_pre = _bodies.angular_momentum_rows(p, q_old, lengths_old, contact, trailing=0)
    fc_new, _, _ = _bodies.key_points(p, q_new, lengths_new)
    contact_new = fc_new - jnp.stack([jnp.zeros_like(R), R])
    rows_post = _bodies.angular_momentum_rows(p, q_new, lengths_new, contact_new, trailing=1)
    n = 2 if torso == "stabilised" else 3
    return rows_post[:n, :n], rows_pre[:n, :n], q_new


def transfer_matrix(p: WalkerParams, q_old, torso: str = "stabilised"):
    """``Λ`` with ``Ω⁺ = Λ Ω⁻`` (eqs 14, 100, 102), ``Ω⁻`` in pre-transfer indexing."""
    M_plus, M_minus, _ = transfer_matrices(p, q_old, torso)
    return jnp.linalg.solve(M_plus, M_minus)


def end_configuration(p: WalkerParams, alpha_next, theta_T=None):
    """Pre-transfer ``q_old`` at the end of a step that lands at ``α_{k+1}`` (eq 13)."""
    theta_T = _f(p.theta_T) if theta_T is None else theta_T
    dth = start_angles(p, alpha_next)  # start-of-step angles of the next step
    # pre-transfer: old stance = next trailing leg, old swing = next landing leg
    return jnp.stack([dth[1], jnp.pi + dth[0], theta_T])


def transfer_matrix_at(p: WalkerParams, alpha_next, theta_T=None, torso="stabilised"):
    """``Λ(α_{k+1})`` for the linearised model (eq 14), at the exact transfer configuration."""
    return transfer_matrix(p, end_configuration(p, alpha_next, theta_T), torso)


def start_configuration(p: WalkerParams, alpha, theta_T=None):
    """Exact coordinates ``q = (θ_C, θ_F, θ_T)`` at the start of a step with angle ``α``."""
    theta_T = _f(p.theta_T) if theta_T is None else theta_T
    dth = start_angles(p, alpha)
    return jnp.stack([dth[0], jnp.pi + dth[1], theta_T])


def _start_lengths(p):
    return (1.0 + _f(p.delta_l), 1.0)


def reduced_mass_matrix(p: WalkerParams, q, torso="stabilised", lengths=(1.0, 1.0)):
    """Exact ``M(q)``: eq 78 (swaying, 3×3) or eq 89 (stabilised, 2×2, rows stance+torso)."""
    M = _bodies.mass_matrix(p, q, lengths)
    if check_torso(torso) == "stabilised":
        return _bodies.STABILISED_ROWS @ M[:, :2]
    return M


def impulse_coupling(p: WalkerParams, alpha, theta_T=None, torso: str = "stabilised"):
    """``(Γ_a, G_a)`` at the start of a step (eqs 34–35): ``ΔΩ = Γ_a P``, ``V_a = G_a Ω``.

    ``a`` is the trailing foot's centre of curvature (§16); rows of ``G_a`` and components of
    ``P`` are ``[normal, forward]``.
    """
    q = start_configuration(p, alpha, theta_T)
    lengths = _start_lengths(p)
    G3 = _jacobian_foot(p, q, lengths)  # (2, 3) rows [normal, forward]
    M = _bodies.mass_matrix(p, q, lengths)
    if check_torso(torso) == "stabilised":
        rows = _bodies.STABILISED_ROWS
        Gamma = jnp.linalg.solve(rows @ M[:, :2], rows @ G3.T)
        return Gamma, G3[:, :2]
    return jnp.linalg.solve(M, G3.T), G3


def _jacobian_foot(p, q, lengths):
    import jax

    foot = lambda qq: _bodies.key_points(p, qq, lengths)[2]
    J = jax.jacfwd(foot)(q)  # rows [x (forward), y (normal)]
    return jnp.stack([J[1], J[0]])


def impulse_energy(P, G_a, Gamma, omega_minus):
    """Work done by the toe-off impulse, ``E = Pᵀ G_a (Ω⁻ + ½ Γ_a P)`` (eqs 32, 118)."""
    return P @ (G_a @ (omega_minus + 0.5 * (Gamma @ P)))


def impulse_from_energy(energy, epsilon, alpha_trailing, G_a, Gamma, omega_minus):
    """``P`` delivering energy ``E`` at angle ``ε`` to the trailing leg (eqs 118–120).

    Solves ``½ a P² + b P − E = 0`` with ``a = pᵀ G_a Γ_a p > 0``, ``b = pᵀ G_a Ω⁻`` for the
    root that is continuous through ``E = 0`` (``P = 0`` there; ``E < 0`` gives a pull,
    ``P < 0``, and ``NaN`` if no real root exists).
    """
    direction = jnp.stack([jnp.cos(alpha_trailing + epsilon), jnp.sin(alpha_trailing + epsilon)])
    a = direction @ (G_a @ (Gamma @ direction))
    b = direction @ (G_a @ omega_minus)
    disc = b ** 2 + 2.0 * a * energy
    magnitude = (-b + jnp.sqrt(disc)) / a
    # the stable form for small E: 2E / (b + sqrt(b² + 2aE))
    magnitude = jnp.where(b > 0, 2.0 * energy / (b + jnp.sqrt(disc)), magnitude)
    return magnitude * direction


def impulse_direction_angle(P, alpha_trailing):
    """``ε`` of an impulse ``P = [P_normal, P_forward]`` relative to the trailing leg (eq 120)."""
    return jnp.arctan2(P[1], P[0]) - alpha_trailing


def reaction_matrix(p: WalkerParams, alpha, theta_T=None, torso: str = "stabilised"):
    """``(Σ m_i G_i) Γ_a − I`` of eq 127 ([normal, forward] order): the stance-foot reaction
    impulse ``P_C`` per unit toe-off impulse (appendix G)."""
    import jax

    q = start_configuration(p, alpha, theta_T)
    lengths = _start_lengths(p)
    Jm = jax.jacfwd(lambda qq: _bodies.masses(p) @ _bodies.positions(p, qq, lengths))(q)
    Jm = jnp.stack([Jm[1], Jm[0]])  # momentum Jacobian, rows [normal, forward]
    Gamma, _ = impulse_coupling(p, alpha, theta_T, torso)
    n = Gamma.shape[0]
    return Jm[:, :n] @ Gamma - jnp.eye(2)


def minimum_impulse_time(p: WalkerParams, P, alpha, gamma, theta_T=None,
                         torso: str = "stabilised"):
    """Appendix G (eqs 125–129): the shortest push ``τ_P`` keeping the stance foot loaded.

    The reaction impulse on the stance foot is ``P_C = [(Σ m G) Γ_a − I] P``; spread over
    ``τ_P`` it must not exceed the normal weight, ``cos γ + P_C,normal/τ_P > 0``, so
    ``τ_P > −P_C,normal / cos γ`` (zero if the reaction pushes down).  Returns ``(τ_P, P_C)``.
    """
    P_C = reaction_matrix(p, alpha, theta_T, torso) @ P
    return jnp.maximum(-P_C[0] / jnp.cos(gamma), 0.0), P_C
