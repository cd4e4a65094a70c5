"""Energy input and step-to-step control: stepping stones (McGeer 1988 §10–12).

- Constant stance torque ``T_C`` and hip torque ``T_H`` (eqs 27–28), the mass offset ``w`` and the
  leg-length change ``Δl`` (§12) are fields of :class:`WalkerParams` and enter
  :func:`linear_steady_cycle` through ``Δθ_SE`` (torques, ``w``) and through eqs 9 and 14
  (``Δl``).
  :func:`level_walking_torque` trims ``T_C`` for a chosen slope.
- Stepping-stone control (§11, eqs 29–30): for a desired next step ``α_{k+1}`` at the fixed period
  ``τ0``, eq 15 is solved for the equilibrium ``Δθ_SEk`` that lands there,

      Δθ_SEk = [I − D_θθ]⁻¹ [F λ α_{k+1} − D_θθ λ α_k − D_θΩ Ω_k],                (29)

  and since ``Δθ_SE`` is linear in the torques, ``[ΔT_C, ΔT_H]`` follow from eq 30.
  :func:`stepping_stone_walk` walks across randomly spaced stones (figure 12), with either the
  linearised walker (a perfect model: placement exact) or the exact walker as the plant (placement
  then limited by the linearisation's accuracy).
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import _exact, _linear, _transfer
from ._cycle import _blocks, _flip, step_to_step
from ._params import WalkerParams, _concrete, as_float_params


def level_walking_torque(params: WalkerParams, alpha0, gamma=0.0, *, n_scan: int = 48):
    """The stance torque ``T_C`` giving a steady cycle with step ``α0`` on slope ``γ``.

    Eq 21 is affine in ``T_C`` as it is in ``γ`` (both enter only through ``Δθ_SE``), so the
    same elimination as :func:`linear_steady_cycle` applies with ``T_C`` as the unknown: the
    synthetic-wheel-like root in ``τ0``.  This is the trim of figure 12 (``α0 = 0.25, γ = 0``).
    Returns ``(T_C, τ0, found)``.
    """
    from ._cycle import _cycle_residual_from_D, _solve_affine_cycle

    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    gamma = jnp.asarray(gamma, float)

    def res(D, u):
        q = eqx.tree_at(lambda x: x.T_C, p, p.T_C + u)
        return _cycle_residual_from_D(q, alpha0, D, gamma, None, None, "stabilised")[0]

    A = _linear.system_matrix(p, "stabilised")
    tau0, dT, _, found = _solve_affine_cycle(res, A, _linear.swing_frequency(p), n_scan)
    return p.T_C + dT, tau0, found


def length_change_estimate(alpha0, gamma, gamma_P):
    """§12's energy estimate ``Δl/l ≈ −2 α0 (γ_P − γ)`` of the leg-length change needed to walk
    on slope ``γ`` (``γ_P``: the passive slope)."""
    return -2.0 * alpha0 * (gamma_P - gamma)


def step_length(params: WalkerParams, alpha0):
    """Distance walked per step of a steady cycle with step angle ``α0``, leg-length change
    included (§12): footfall to footfall along the surface.

    At support transfer the landing leg (``1 + Δl``) is at ``−α0`` and the trailing leg (``1``)
    at ``Δθ_F`` of eq 9, both foot centres at height ``R``, so the new contact lies
    ``(1 + Δl − R) sin α0 + (1 − R) sin Δθ_F`` ahead of the old; during the step the stance
    foot rolls ``R (α0 + Δθ_F)`` (it turns from ``−α0`` to ``Δθ_F``).  With ``Δl = 0`` this is
    :func:`stone_gap` ``(α0, α0)``.  Figure 13 holds it fixed while ``Δl`` varies
    (:func:`alpha_for_step_length`).
    """
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    theta_F = _transfer.trailing_angle(p, alpha0)
    return (p.R * (alpha0 + theta_F) + (1.0 + p.delta_l - p.R) * jnp.sin(alpha0)
            + (1.0 - p.R) * jnp.sin(theta_F))


def alpha_for_step_length(params: WalkerParams, length, guess=0.3, *, iterations: int = 12):
    """The step angle ``α0`` whose steady step covers ``length`` (:func:`step_length`) with
    the leg-length change ``params.delta_l``: Newton from ``guess`` (``iterations`` steps, the
    slope by ``jax.jvp``).  Figure 13's ``α0`` "varied with ``Δl`` so that the same stride
    length is used on all slopes" (§12).  ``length`` must be positive."""
    if _concrete(length) and not np.all(np.asarray(length, dtype=float) > 0):
        raise ValueError(f"length must be positive, got {length!r}")
    p = as_float_params(params)
    length = jnp.asarray(length, float)

    def body(_, a):
        f, df = jax.jvp(lambda x: step_length(p, x), (a,), (jnp.ones_like(a),))
        return a - (f - length) / df

    return lax.fori_loop(0, iterations, body, jnp.asarray(guess, float))


def torque_sensitivity(params: WalkerParams):
    """``[∂Δθ_SE/∂T_C | ∂Δθ_SE/∂T_H] = K⁻¹ [[1, 1], [0, −1]]`` (the matrix inverted in eq 30)."""
    K = _linear.stiffness(as_float_params(params), "stabilised")
    return jnp.linalg.solve(K, jnp.array([[1.0, 1.0], [0.0, -1.0]]))


def stepping_stone_torques(params: WalkerParams, state, alpha_next, tau, gamma):
    """``(ΔT_C, ΔT_H)`` landing the next step at ``α_{k+1}`` after period ``τ`` (eqs 29–30).

    ``state = (α_k, Ω_C, Ω_F)``; the torques are increments on ``params.T_C, params.T_H``.
    """
    p = as_float_params(params)
    state = jnp.asarray(state, float)
    alpha, omega = state[0], state[1:3]
    Dtt, DtO, _, _ = _blocks(_linear.transition_matrix(p, tau, "stabilised"), 2)
    lam_k = _transfer.start_angles(p, alpha)
    lam_next = _transfer.start_angles(p, alpha_next)
    SE_k = jnp.linalg.solve(jnp.eye(2) - Dtt,
                            _flip(2) @ lam_next - Dtt @ lam_k - DtO @ omega)  # eq 29
    SE_0 = _linear.static_equilibrium(p, gamma, "stabilised")
    return jnp.linalg.solve(torque_sensitivity(p), SE_k - SE_0)  # eq 30


def stone_gap(params: WalkerParams, alpha_k, alpha_next):
    """Distance between successive footfalls (contact points) when a step starting at ``α_k``
    lands at ``α_{k+1}``: the stance foot rolls ``R(α_k + α_{k+1})`` and the swing foot lands
    ``2(1 − R) sin α_{k+1}`` ahead of the stance contact (matched legs)."""
    R = jnp.asarray(params.R, float)
    return R * (alpha_k + alpha_next) + 2.0 * (1.0 - R) * jnp.sin(alpha_next)


def _alpha_for_gap(params, alpha_k, gap, guess):
    R = jnp.asarray(params.R, float)

    def body(_, a):
        f = stone_gap(params, alpha_k, a) - gap
        df = R + 2.0 * (1.0 - R) * jnp.cos(a)
        return a - f / df

    return lax.fori_loop(0, 12, body, guess)


class SteppingStoneWalk(eqx.Module):
    """A walk across stepping stones (figure 12).

    ``stones``: positions of the stones (``stones[0] = 0`` is the first footfall);
    ``footfalls``: where each foot actually landed; ``alpha_target``: step angles aimed for;
    ``alpha``: step angles achieved; ``tau``: step periods; ``delta_T_C``, ``delta_T_H``: the
    control increments (eq 30); ``placement_error``: ``footfalls − stones``; ``status`` per step.
    """

    stones: jax.Array
    footfalls: jax.Array
    alpha_target: jax.Array
    alpha: jax.Array
    tau: jax.Array
    delta_T_C: jax.Array
    delta_T_H: jax.Array
    placement_error: jax.Array
    status: jax.Array


def random_stones(params: WalkerParams, alpha0, num_steps: int, spread: float = 0.03,
                  seed: int = 0):
    """Stone positions spaced like steps of angle ``α0 + spread·ξ`` (``ξ`` standard normal,
    clipped to ±2; NumPy ``default_rng(seed)``: deterministic).  ``num_steps + 1`` positions."""
    rng = np.random.default_rng(seed)
    alphas = alpha0 + spread * np.clip(rng.standard_normal(num_steps), -2.0, 2.0)
    alphas = np.concatenate([[alpha0], alphas])
    gaps = [float(stone_gap(params, alphas[k], alphas[k + 1])) for k in range(num_steps)]
    return jnp.asarray(np.concatenate([[0.0], np.cumsum(gaps)]))


def stepping_stone_walk(params: WalkerParams, alpha0, stones, *, plant: str = "linear",
                        control: bool = True, options=_exact.DEFAULT_OPTIONS) -> SteppingStoneWalk:
    """Walk across ``stones`` with eqs 29–30 choosing ``ΔT_C, ΔT_H`` each step (§11, figure 12).

    Named ``stepping_stone_walk`` (``walking.stepping_stones`` until this release, kept one
    release as a deprecated alias, as ``SteppingStones`` for :class:`SteppingStoneWalk`)
    because it is not :func:`jaxgait.control.stepping_stones`: that one places the next foot
    by Newton on a model's landing-to-landing map (the runner's, McGeer 1989 §9) on the host;
    this is the walker's closed-form controller of 1988 eqs 29–30 on its linearised S-to-S
    map, one ``lax.scan`` (jit/vmap-able), with the linear or exact walker as the plant.

    The nominal gait is the steady cycle at ``α0`` with ``params``, on the slope that cycle needs
    (trim ``T_C`` first, e.g. by :func:`level_walking_torque`, for level ground); the step period
    is held at its ``τ0``.  At each footfall the controller aims at the next stone from where the foot actually
    landed, solving the gap for ``α_{k+1}`` and then eq 29–30 for the torques.

    **Arguments:** ``plant``: ``"linear"`` (the S-to-S map of the controller's own model) or
    ``"exact"`` (the nonlinear walker); ``control`` scales the increments (``True``/1: eq 30; ``False``/0 holds
    the nominal torques, for comparison; may be traced).  **Returns:** :class:`SteppingStoneWalk`.
    """
    if plant not in ("linear", "exact"):
        raise ValueError(f"plant must be 'linear' or 'exact', got {plant!r}")
    from ._cycle import _linear_cycle_core

    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    stones = jnp.asarray(stones, float)
    gain = jnp.asarray(control, float)
    # nominal cycle of the controller's model (eq 21: τ0 and the slope γ for this α0)
    tau0, gamma_nom, omega0, _, _ = _linear_cycle_core(p, alpha0, jnp.zeros(2))
    z0 = jnp.concatenate([alpha0[None], omega0])

    def body(carry, next_stone):
        z, x_foot = carry
        target = _alpha_for_gap(p, z[0], next_stone - x_foot, z[0])
        dT = stepping_stone_torques(p, z, target, tau0, gamma_nom)
        dT = gain * dT
        q = eqx.tree_at(lambda t: (t.T_C, t.T_H), p, (p.T_C + dT[0], p.T_H + dT[1]))
        if plant == "linear":
            out = step_to_step(q, z, gamma_nom)
        else:
            out = _exact.exact_step(q, z, gamma_nom, options=options)
        z_new = out.state
        x_new = x_foot + stone_gap(p, z[0], z_new[0])
        return (z_new, x_new), (target, z_new[0], out.tau, dT, x_new, out.status)

    _, (target, alpha, tau, dT, feet, status) = lax.scan(body, (z0, stones[0]), stones[1:])
    return SteppingStoneWalk(stones=stones, footfalls=jnp.concatenate([stones[:1], feet]),
                          alpha_target=target, alpha=alpha, tau=tau, delta_T_C=dT[:, 0],
                          delta_T_H=dT[:, 1], placement_error=feet - stones[1:],
                          status=status)
