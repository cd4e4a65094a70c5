"""Torso: perfectly stabilised (§18, appendices B, D) and swaying under PD control (§19–24).

Both models run through :func:`linear_steady_cycle` / :func:`step_to_step` with
``torso="stabilised"`` (the torso held at ``params.theta_T`` relative to the surface normal;
inertia matrix eq 89, equilibrium eq 45 with ``a_T`` of eq 91, transfer eqs 102–103) or
``torso="swaying"`` (3×3 stance equations 56–60 with the PD law 49, 5th-order S-to-S map 64–65,
transfer eq 100, steady cycle 66–67 solved for ``(τ0, γ, θ_T0)``).  This module adds the
torso-specific pieces.
"""
from __future__ import annotations

import jax.numpy as jnp

from . import _linear
from ._cycle import WalkingCycle, _blocks, _finish, _newton, cycle_residual, linear_steady_cycle
from ._params import WalkerParams, as_float_params
from ._transfer import impulse_coupling, transfer_matrix_at

torso_gains = _linear.torso_gains


def torso_steady_state(params: WalkerParams, gamma):
    """Steady torso angle and control torque of the PD law with legs planted (eqs 52–53):
    ``θ_TSS = θ_T* + c_T (θ_T* + γ) / (ω_T² (c_T² + r_gyr_T²))``, ``T_CTSS = k_T (θ_T* − θ_TSS)``.
    """
    p = as_float_params(params)
    k_T, _ = torso_gains(p)
    theta_ss = p.theta_T + p.c_T * (p.theta_T + gamma) / (p.omega_T ** 2 * (p.c_T ** 2
                                                                            + p.r_gyr_T ** 2))
    return theta_ss, k_T * (p.theta_T - theta_ss)


def impulse_for_cycle(params: WalkerParams, alpha0, tau0, gamma):
    """Toe-off impulse ``P0`` making ``(α0, τ0)`` a steady cycle on slope ``γ`` (eq 41/46 solved
    for ``P0``, which enters linearly): ``P0 = −[D_θΩ (I − Λ D_ΩΩ)⁻¹ Γ_a]⁻¹ r(P0 = 0)``.

    With the torso angle fixed relative to the surface this is exactly eq 42; with a torso held
    vertical (``params.theta_T = −γ``) it is the exact form of eq 47, whose printed version
    assumes ``Λ`` and ``Γ_a`` do not depend on the torso angle.  Stabilised torso.
    """
    p = as_float_params(params)
    r0, _ = cycle_residual(p, alpha0, tau0, gamma)
    Lam = transfer_matrix_at(p, alpha0, None, "stabilised")
    Gamma, _ = impulse_coupling(p, alpha0, None, "stabilised")
    _, DtO, _, DOO = _blocks(_linear.transition_matrix(p, tau0, "stabilised"), 2)
    coupling = DtO @ jnp.linalg.solve(jnp.eye(2) - Lam @ DOO, Gamma)
    return -jnp.linalg.solve(coupling, r0)


def vertical_torso_cycle(params: WalkerParams, alpha0, *, guess=None) -> WalkingCycle:
    """Passive cycle with the torso held *vertical*, ``θ_T = −γ`` (§18): Newton on ``(τ0, γ)``
    of eq 46 from the cycle with the torso at ``params.theta_T``; ``params.theta_T`` is ignored
    in the result (it is replaced by ``−γ``)."""
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    if guess is None:
        g = linear_steady_cycle(p, alpha0, stability=False)
        guess = jnp.stack([g.tau0, g.gamma])

    def fun(x, args):
        p_, a_ = args
        q = p_.replace(theta_T=-x[1])
        return cycle_residual(q, a_, x[0], x[1])[0]

    x, r = _newton(fun, guess, (p, alpha0), iterations=12)
    q = p.replace(theta_T=-x[1])
    _, omega0 = cycle_residual(q, alpha0, x[0], x[1])
    return _finish(q, alpha0, x[0], x[1], omega0, -x[1], jnp.zeros(2), jnp.isfinite(x[0]),
                   jnp.max(jnp.abs(r)), "stabilised", "impulse")

