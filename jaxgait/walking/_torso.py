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
import numpy as np

from . import _linear
from ._cycle import (_PULSES, WalkingCycle, _blocks, _cycle_residual_from_D, _finish, _newton,
                     cycle_residual, linear_steady_cycle)
from ._params import WalkerParams, _check_range, as_float_params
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



def swaying_impulse_for_cycle(params: WalkerParams, alpha0, tau0, gamma, *, theta_T0=None,
                              pulse: str = "energy", stability: bool = True,
                              iterations: int = 12) -> WalkingCycle:
    """The swaying-torso counterpart of :func:`impulse_for_cycle`: the toe-off impulse ``P0``
    and start-of-step torso angle ``θ_T0`` making ``(α0, τ0)`` a steady cycle on slope ``γ``
    with the torso swaying under the PD law of eq 49 about its set point ``θ_T* =
    params.theta_T`` (§22: "specify ``Δθ0``, ``τ0`` and ``γ``, and solve for ``P0``").

    Eq 67 (the swaying form of eq 41/46) is three equations; with the legs' start angles
    (``α0``, eqs 10–11), ``τ0``, ``γ`` and ``θ_T*`` given, its unknowns here are ``P0``
    (2, entering linearly through ``D_θΩ [I − Λ_T D_ΩΩ]⁻¹ Γ_a P0``) and ``θ_T0`` (1,
    nonlinear: it sets the torso's start angle and ``Λ_T``, ``Γ_a`` of eqs 61–63); the torso's
    start rate is part of ``Ω0``, which eq 66 then gives.  They are solved together by Newton
    (``iterations`` steps, values only, then one implicit-function step so forward-mode
    derivatives are exact) from ``θ_T0 = θ_T*`` and the stabilised torso's ``P0``
    (:func:`impulse_for_cycle` with the torso held at ``θ_T*``).  With a stiff, fast torso
    (large ``omega_T``) the result tends to :func:`impulse_for_cycle`'s.  Figure 22's uphill
    branch holds ``θ_T* + γ`` fixed (the set point vertical) and ``τ0`` at the vertical cycle's,
    as figure 19's does with eq 47 for the stabilised torso (§18).

    **Arguments:**

    - ``params``: :class:`WalkerParams` (torso fields ``m_T, c_T, r_gyr_T, theta_T, omega_T,
      zeta_T``).
    - ``alpha0``: step angle, in ``(0, 1)``; ``tau0``: step period, positive; ``gamma``: slope.
    - ``theta_T0``: Newton's starting torso angle (default ``params.theta_T``).
    - ``pulse``: stability with constant energy and angle (``"energy"``, default: ``S_e``,
      ``B`` of eq 68) or constant ``P`` (``"impulse"``).
    - ``stability``: compute ``S`` by the nonlinear S-to-S map at the cycle, which must also
      return the cycle (else ``MAX_ITERATIONS``) (static; ``False`` compiles faster).
    - ``iterations``: Newton steps (static, at least 1).

    **Returns:** :class:`WalkingCycle` with ``tau0``, ``gamma`` as given and ``impulse``,
    ``theta_T0``, ``omega`` (eq 66), ``energy`` (eq 32), ``epsilon`` solved; ``NaN`` unless
    ``status == OK`` (residual of eq 67 below 1e-8).  Vmappable.
    """
    if pulse not in _PULSES:
        raise ValueError(f"pulse must be one of {_PULSES}, got {pulse!r}")
    if not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    _check_range("alpha0", alpha0, 0.0, 1.0, False, False, owner="")
    _check_range("tau0", tau0, 0.0, np.inf, False, False, owner="")
    _check_range("gamma", gamma, -np.inf, np.inf, False, False, owner="")
    if theta_T0 is not None:
        _check_range("theta_T0", theta_T0, -1.5, 1.5, False, False, owner="")
    torso = "swaying"
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    tau0 = jnp.asarray(tau0, float)
    gamma = jnp.asarray(gamma, float)
    theta_start = jnp.asarray(p.theta_T if theta_T0 is None else theta_T0, float)
    P_start = impulse_for_cycle(p.replace(theta_T=theta_start), alpha0, tau0, gamma)
    D = _linear.transition_matrix(p, tau0, torso)

    def fun(x, args):
        p_, a_, D_, g_ = args
        return _cycle_residual_from_D(p_, a_, D_, g_, x[:2], x[2], torso)[0]  # eq 67

    x, r_bar = _newton(fun, jnp.concatenate([P_start, theta_start[None]]),
                       (p, alpha0, D, gamma), iterations=iterations)
    P0, th0 = x[:2], x[2]
    r, omega0 = _cycle_residual_from_D(p, alpha0, D, gamma, P0, th0, torso)  # eq 66
    resid = jnp.maximum(jnp.max(jnp.abs(r_bar)), jnp.max(jnp.abs(r)))
    resid = jnp.where(jnp.isfinite(resid), resid, jnp.inf)
    found = jnp.all(jnp.isfinite(x))
    return _finish(p, alpha0, tau0, gamma, omega0, th0, P0, found, resid, torso, pulse,
                   stability=stability)

