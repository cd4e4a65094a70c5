"""Step-to-step equations, steady walking cycle and its stability (linearised stance).

McGeer 1988 §7–9, §14–16, §21–23, appendices E–F.

**Nonlinear S-to-S map (eqs 15–16, 38–39, 64–65).**  From the start-of-step state
``z_k = (α_k, Ω_k)`` (swaying torso: ``(α_k, θ_T,k, Ω_k)``), the toe-off impulse adds
``Γ_a P`` to the speeds, the linear stance equations carry the state to time ``τ`` by
``D(τ)`` (eqs 7–8, 36–37), and the step ends at heel strike, ``Δθ(τ_k) = F λ α_{k+1}``
(eq 13).  Heel strike is the first time the residual of :func:`heel_strike_residual` passes from
negative to positive *with the swing leg ahead of the stance leg* — near mid-stance the rigid
swing foot dips through the ground at legs-parallel, a scuff the paper (and this code) ignores.
The time is bracketed on a grid of ``D(Δτ)`` powers, refined by Newton, and passed through one
implicit-function-theorem step so that ``jax.jacfwd`` sees the exact derivative ``∂τ_k``.
Speeds then jump by ``Λ(α_{k+1})`` (eq 14).

**Steady cycle (eqs 19–21, 40–41).**  With ``α0`` given, eq 41

    0 = [D' − F] λ α0 − [D' − I] Δθ_SE(γ) + D_θΩ [I − Λ D_ΩΩ]⁻¹ Γ_a P0,
    D' = D_θθ + D_θΩ [I − Λ D_ΩΩ]⁻¹ Λ D_Ωθ                          (eq 20)

is two equations, affine in ``γ`` and nonlinear in ``τ0``.  Eliminating ``γ`` leaves one scalar
equation in ``τ0``; it has two roots or none (§8).  The synthetic-wheel-like root, the larger,
with ``π < ω_F τ0 < 3π/2`` (``ω_F`` the swing-mode frequency of the coupled linearised stance
equations) is bracketed by a scan of that window and refined by Newton; without a sign change in
the window the result carries :attr:`Status.NO_CYCLE`.

**Stability (eqs 22–26, 43–44, 68).**  ``S`` is the Jacobian of the S-to-S map at the fixed point,
rows ``(Δα_{k+1}, ΔΩ_{k+1}, Δτ_k)`` by columns ``(Δα_k, ΔΩ_k)``, and ``h = ∂/∂γ`` — computed by
``jax.jacfwd`` through the map rather than by appendix E's hand linearisation.
:func:`implicit_stability_matrix` computes the same ``S`` the paper's way, from the gradient of the
implicit function ``f`` of eqs 22–25/104, as an independent route.  With constant-energy pulsing
(appendix F) the impulse is recomputed each step from ``(E, ε)``, giving ``S_e`` and ``B``.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.scipy.linalg import expm

from .._status import Status
from . import _linear, _transfer
from ._params import WalkerParams, _concrete, as_float_params
from ._roots import bracketed_newton

_PULSES = ("impulse", "energy")


def _flip(n):
    F = jnp.eye(n)[jnp.array([1, 0] + list(range(2, n)))]
    return F  # eq 12 / eq 62


def state_size(torso: str) -> int:
    """3 (``α, Ω_C, Ω_F``) or 5 (``α, θ_T, Ω_C, Ω_F, Ω_T``)."""
    return 3 if _linear.check_torso(torso) == "stabilised" else 5


def _unpack(p, z, torso):
    if torso == "stabilised":
        return z[0], jnp.asarray(p.theta_T, float), z[1:3]
    return z[0], z[1], z[2:5]


def _pack(alpha, theta_T, omega, torso):
    if torso == "stabilised":
        return jnp.concatenate([alpha[None], omega])
    return jnp.concatenate([alpha[None], theta_T[None], omega])


def _start_dtheta(p, alpha, theta_T, torso):
    legs = _transfer.start_angles(p, alpha)
    if torso == "stabilised":
        return legs
    return jnp.concatenate([legs, theta_T[None]])


# ----------------------------------------------------------------------------------------
# the S-to-S map
# ----------------------------------------------------------------------------------------
class StepResult(eqx.Module):
    """One step of the S-to-S map: ``state`` at the start of step ``k+1``, step period ``tau``,
    the impulse ``P`` applied at the start of step ``k`` and a ``status`` code."""

    state: jax.Array
    tau: jax.Array
    impulse: jax.Array
    status: jax.Array


def _impulse(p, z, gamma, impulse, energy, epsilon, torso):
    alpha, theta_T, omega = _unpack(p, z, torso)
    Gamma, G_a = _transfer.impulse_coupling(p, alpha, theta_T, torso)
    if energy is None:
        P = jnp.zeros(2) if impulse is None else jnp.asarray(impulse, float)
    else:
        alpha_F = _transfer.trailing_angle(p, alpha)
        P = _transfer.impulse_from_energy(energy, epsilon, alpha_F, G_a, Gamma, omega)
    return P, Gamma


def _heel_strike_value(p, A, x0, SE, tau, n):
    """``(h, dh/dτ, x)`` at time ``τ``: one matrix exponential, the rate from ``ẋ = A x``."""
    x = expm(A * tau) @ x0
    h, dh = jax.jvp(lambda d: _transfer.heel_strike_residual(p, d), (x[:n] + SE,),
                    ((A @ x)[:n],))
    return h, dh, x


def _find_heel_strike(p, A, x0, SE, tau_max, n, n_grid, newton_iterations=30):
    """Bracket the first armed upward crossing on a grid, refine by bracketed Newton."""
    dt = tau_max / n_grid
    D1 = expm(A * dt)

    def scan_body(x, _):
        x_new = D1 @ x
        return x_new, x_new

    _, xs = lax.scan(scan_body, x0, None, length=n_grid)
    xs = jnp.concatenate([x0[None], xs], axis=0)
    dth = xs[:, :n] + SE[None, :]
    h = jax.vmap(lambda d: _transfer.heel_strike_residual(p, d))(dth)
    psi = dth[:, 0] - dth[:, 1]
    g = jnp.where(psi > 0, h, jnp.abs(h))
    crossed = (g[:-1] < 0) & (g[1:] >= 0)
    found = jnp.any(crossed)
    j = jnp.argmax(crossed)
    lo, hi = j * dt, (j + 1) * dt
    t = bracketed_newton(lambda t: _heel_strike_value(p, A, x0, SE, t, n)[:2], lo, hi,
                         newton_iterations)
    return t, found


def step_to_step(params: WalkerParams, state, gamma, *, impulse=None, energy=None,
                 epsilon=None, torso: str = "stabilised", n_grid: int = 96) -> StepResult:
    """The nonlinear S-to-S map of the linearised-stance walker (eqs 15–16, 38–39, 64–65).

    **Arguments:**

    - ``params``: :class:`WalkerParams`.
    - ``state``: ``(α_k, Ω_C, Ω_F)`` (swaying torso: ``(α_k, θ_T, Ω_C, Ω_F, Ω_T)``) just after
      support transfer, before any toe-off impulse.
    - ``gamma``: slope.
    - ``impulse``: a fixed toe-off impulse ``[P_normal, P_forward]`` (default none), *or*
      ``energy`` and ``epsilon``: constant-energy pulsing (appendix F), the impulse recomputed
      from the state.
    - ``torso``: ``"stabilised"`` (also legs-only) or ``"swaying"`` (static).
    - ``n_grid``: grid points bracketing heel strike over ``0 < ω_F τ < 2π`` (static).

    **Returns:** :class:`StepResult`; ``status`` is ``OK``, or ``NO_EVENT`` when no heel strike
    occurs within ``ω_F τ < 2π``, or ``NONFINITE``.  Differentiable by ``jax.jacfwd`` (exact
    step-time sensitivity); vmappable.
    """
    torso = _linear.check_torso(torso)
    p = as_float_params(params)
    state = jnp.asarray(state, float)
    gamma = jnp.asarray(gamma, float)
    n = _linear.num_coordinates(torso)
    alpha, theta_T, omega = _unpack(p, state, torso)
    P, Gamma = _impulse(p, state, gamma, impulse, energy, epsilon, torso)
    SE = _linear.static_equilibrium(p, gamma, torso)
    dth = _start_dtheta(p, alpha, theta_T, torso)
    x0 = jnp.concatenate([dth - SE, omega + Gamma @ P])
    A = _linear.system_matrix(p, torso)
    tau_max = 2.0 * jnp.pi / lax.stop_gradient(_linear.swing_frequency(p, torso))
    sg = lax.stop_gradient
    t_bar, found = _find_heel_strike(sg(p), sg(A), sg(x0), sg(SE), tau_max, n, n_grid)
    # implicit-function step: exact forward derivative of the event time
    h_bar, dval, x_bar = _heel_strike_value(p, A, x0, SE, t_bar, n)
    dval = sg(dval)
    dtau = -h_bar / jnp.where(dval != 0, dval, 1.0)  # zero in value, exact in tangent
    tau = t_bar + dtau
    x_end = x_bar + dtau * (A @ x_bar)  # expm(A τ) x0 to first order in the (zero) dtau
    dth_end = x_end[:n] + SE
    alpha_next = -dth_end[1]
    theta_T_next = dth_end[2] if torso == "swaying" else theta_T
    Lam = _transfer.transfer_matrix_at(p, alpha_next, theta_T_next, torso)
    omega_next = Lam @ x_end[n:]
    new_state = _pack(alpha_next, theta_T_next, omega_next, torso)
    finite = jnp.all(jnp.isfinite(new_state)) & jnp.isfinite(tau)
    status = jnp.where(found, jnp.where(finite, Status.OK, Status.NONFINITE), Status.NO_EVENT)
    return StepResult(state=new_state, tau=tau, impulse=P, status=status.astype(jnp.int32))


# ----------------------------------------------------------------------------------------
# steady cycle
# ----------------------------------------------------------------------------------------
def _blocks(D, n):
    return D[:n, :n], D[:n, n:], D[n:, :n], D[n:, n:]


def cycle_residual(params: WalkerParams, alpha0, tau0, gamma, impulse=None, *,
                   theta_T0=None, torso: str = "stabilised"):
    """Residual of the steady-cycle condition, eq 41 (eq 21 with ``P0 = 0``; eq 67 swaying).

    Returns ``(r, Ω0)``: ``r`` (n,) vanishes on a steady cycle and ``Ω0`` is eq 40 (the
    start-of-step speeds before the impulse).  Pure closed form (matrix exponential and linear
    solves), so it is smooth in every argument and safe for forward-mode continuation.
    ``theta_T0`` is the start-of-step torso angle (swaying torso only).
    """
    torso = _linear.check_torso(torso)
    p = as_float_params(params)
    D = _linear.transition_matrix(p, tau0, torso)
    return _cycle_residual_from_D(p, alpha0, D, gamma, impulse, theta_T0, torso)


def _cycle_residual_from_D(p, alpha0, D, gamma, impulse, theta_T0, torso):
    n = _linear.num_coordinates(torso)
    P0 = jnp.zeros(2) if impulse is None else jnp.asarray(impulse, float)
    theta_T = jnp.asarray(p.theta_T if theta_T0 is None else theta_T0, float)
    dth0 = _start_dtheta(p, jnp.asarray(alpha0, float), theta_T, torso)
    Lam = _transfer.transfer_matrix_at(p, alpha0, theta_T, torso)
    Gamma, _ = _transfer.impulse_coupling(p, alpha0, theta_T, torso)
    Dtt, DtO, DOt, DOO = _blocks(D, n)
    SE = _linear.static_equilibrium(p, gamma, torso)
    X = jnp.eye(n) - Lam @ DOO
    omega0 = jnp.linalg.solve(X, Lam @ (DOt @ (dth0 - SE) + DOO @ (Gamma @ P0)))  # eq 40
    Dprime = Dtt + DtO @ jnp.linalg.solve(X, Lam @ DOt)  # eq 20
    F = _flip(n)
    I = jnp.eye(n)
    r = (Dprime - F) @ dth0 - (Dprime - I) @ SE + DtO @ jnp.linalg.solve(X, Gamma @ P0)
    return r, omega0


class WalkingCycle(eqx.Module):
    """A steady walking cycle of the linearised-stance walker and its S-to-S stability.

    - ``alpha0, tau0, gamma``: step angle, step period, slope;
    - ``omega``: start-of-step speeds ``Ω0`` (eq 19/40), before the toe-off impulse;
    - ``theta_T0``: start-of-step torso angle (swaying torso; the fixed angle otherwise);
    - ``impulse``: ``P0 = [normal, forward]``; ``energy``, ``epsilon``: its work ``E`` (eq 32) and
      angle ``ε`` to the trailing leg (eq 120);
    - ``omega_F``: swing-mode frequency; ``omega_F * tau0`` is the paper's cycle index;
    - ``S``: stability matrix, rows ``(α_{k+1}, [θ_T,] Ω_{k+1}, τ_k)`` by columns of the state;
      ``h``: ``∂/∂γ`` (eq 26); ``control``: ``∂/∂P`` (``L`` of eq 43) or ``∂/∂(E, ε)`` (``B``
      of eq 44) per the ``pulse`` option;
    - ``eigenvalues``: of the state block of ``S`` (complex); ``max_abs_z``: the largest modulus;
    - ``status``: :class:`Status` code — ``OK``, ``NO_CYCLE``, ``MAX_ITERATIONS``, ``NONFINITE``.
    """

    alpha0: jax.Array
    tau0: jax.Array
    gamma: jax.Array
    omega: jax.Array
    theta_T0: jax.Array
    impulse: jax.Array
    energy: jax.Array
    epsilon: jax.Array
    omega_F: jax.Array
    S: jax.Array
    h: jax.Array
    control: jax.Array
    eigenvalues: jax.Array
    max_abs_z: jax.Array
    status: jax.Array


def _tau_scan(res, A, n_grid_lo, n_grid_hi, n_scan, newton_iterations=40):
    """Synthetic-wheel-like root ``τ`` of the scalar equation left by eliminating ``u`` from the
    affine residual ``res(D, u) = a + B u`` (2 equations, ``D = expm(A τ)``): ``a × B = 0``.

    Scans ``τ`` over ``[n_grid_lo, n_grid_hi]`` (``π/ω_F`` to ``3π/(2ω_F)``), takes the sign
    change at the largest ``τ`` and refines it by bracketed Newton (``dD/dτ = A D``).
    Returns ``(τ, found)``; values only.
    """

    def phi_of_D(D):
        a = res(D, 0.0)
        B = res(D, 1.0) - a
        return a[0] * B[1] - a[1] * B[0]

    def phi(tau):
        D = expm(A * tau)
        return jax.jvp(phi_of_D, (D,), (A @ D,))

    grid = jnp.linspace(n_grid_lo, n_grid_hi, n_scan)
    vals = jax.vmap(lambda t: phi_of_D(expm(A * t)))(grid)
    change = jnp.sign(vals[:-1]) * jnp.sign(vals[1:]) <= 0
    change = change & jnp.isfinite(vals[:-1]) & jnp.isfinite(vals[1:])
    found = jnp.any(change)
    j = (n_scan - 2) - jnp.argmax(change[::-1])  # the largest-τ sign change
    lo, hi = grid[j], grid[j + 1]
    s_lo = jnp.sign(vals[j])
    t = bracketed_newton(phi, lo, hi, newton_iterations,
                         on_lo_side=lambda val: jnp.sign(val) == s_lo)
    return t, found


def _solve_affine_cycle(res, A, omega_F, n_scan):
    """``(τ, u, D(τ), found)`` with ``res(D(τ), u) = 0``, ``D(τ) = expm(A τ)``: scan + Newton
    on values, then one implicit-function step so forward derivatives (through ``res``'s
    closure and ``A``) are exact."""
    sg = lax.stop_gradient
    t_bar, found = _tau_scan(lambda D, u: sg(res(D, u)), sg(A), sg(jnp.pi / omega_F),
                             sg(1.5 * jnp.pi / omega_F), n_scan)

    def phi_of_D(D):
        a = res(D, 0.0)
        B = res(D, 1.0) - a
        return a[0] * B[1] - a[1] * B[0]

    D_bar = expm(A * t_bar)
    phi_bar, dphi = jax.jvp(phi_of_D, (D_bar,), (A @ D_bar,))
    dphi = sg(dphi)
    dtau = -phi_bar / jnp.where(dphi != 0, dphi, 1.0)  # zero in value, exact in tangent
    D = D_bar + dtau * (A @ D_bar)
    a = res(D, 0.0)
    B = res(D, 1.0) - a
    u = -(a @ B) / (B @ B)  # least squares in u of the affine residual a + B u
    return t_bar + dtau, u, D, found


def _newton(fun, x0, args, iterations=30):
    """Newton on ``fun(x, args) = 0`` with values only, then one implicit-function step so that
    forward-mode derivatives with respect to ``args`` are exact (optimistix's ImplicitAdjoint).

    Returns ``(x, r)`` with ``r`` the residual at the last Newton iterate.
    """
    sg = lax.stop_gradient
    args_sg = sg(args)
    value_and_jac = jax.jacfwd(lambda x: (fun(x, args_sg),) * 2, has_aux=True)

    def body(_, carry):
        x, r, J = carry
        dx = jnp.linalg.solve(J, r)
        x = jnp.where(jnp.all(jnp.isfinite(dx)), x - dx, x)
        J, r = value_and_jac(x)
        return x, r, J

    x1 = sg(jnp.asarray(x0, float))
    n = x1.shape[0]
    # the first pass only evaluates (r = 0, J = I): one traced copy of the Jacobian
    x_bar, r_bar, J_bar = lax.fori_loop(0, iterations + 1, body,
                                        (x1, jnp.zeros(n), jnp.eye(n)))
    x = x_bar - jnp.linalg.solve(sg(J_bar), fun(x_bar, args))
    return x, r_bar


def _stability(p, cycle_state, gamma, P0, E0, eps0, pulse, torso):
    """``S``, ``h`` and the control matrix by ``jax.jacfwd`` of the S-to-S map."""

    def fmap(z, gam, u):
        if pulse == "energy":
            out = step_to_step(p, z, gam, energy=u[0], epsilon=u[1], torso=torso)
        else:
            out = step_to_step(p, z, gam, impulse=u, torso=torso)
        return jnp.concatenate([out.state, out.tau[None]]), out.status

    u0 = jnp.stack([E0, eps0]) if pulse == "energy" else P0
    (S, h, C), (value, status) = jax.jacfwd(
        lambda z, g, u: (lambda o: (o[0], o))(fmap(z, g, u)), argnums=(0, 1, 2),
        has_aux=True)(cycle_state, gamma, u0)
    return S, h, C, value, status


def _finish(p, alpha0, tau0, gamma, omega0, theta_T0, P0, found, resid, torso, pulse,
            E0=None, eps0=None, stability=True):
    n_state = state_size(torso)
    Gamma, G_a = _transfer.impulse_coupling(p, alpha0, theta_T0, torso)
    energy = _transfer.impulse_energy(P0, G_a, Gamma, omega0)
    alpha_F = _transfer.trailing_angle(p, alpha0)
    epsilon = jnp.where(jnp.any(P0 != 0), _transfer.impulse_direction_angle(P0, alpha_F),
                        jnp.nan)
    E_use = energy if E0 is None else E0
    eps_use = epsilon if eps0 is None else eps0
    z0 = _pack(jnp.asarray(alpha0, float), theta_T0, omega0, torso)
    if stability:
        S, h, C, value, map_status = _stability(p, z0, gamma, P0, E_use, eps_use, pulse, torso)
        eig = jnp.linalg.eigvals(S[:n_state, :n_state])
        # the map must reproduce the cycle (else the first heel strike is not the cycle's)
        map_ok = (map_status == Status.OK) & (jnp.max(jnp.abs(value[:n_state] - z0)) < 1e-6) & (
            jnp.abs(value[n_state] - tau0) < 1e-6)
    else:
        S = jnp.full((n_state + 1, n_state), jnp.nan)
        h = jnp.full((n_state + 1,), jnp.nan)
        C = jnp.full((n_state + 1, 2), jnp.nan)
        eig = jnp.full((n_state,), jnp.nan + 0j)
        map_ok = jnp.asarray(True)
    finite = jnp.isfinite(tau0) & jnp.all(jnp.isfinite(omega0)) & jnp.isfinite(gamma)
    status = jnp.where(
        ~found, Status.NO_CYCLE,
        jnp.where(~finite, Status.NONFINITE,
                  jnp.where((resid > 1e-8) | ~map_ok, Status.MAX_ITERATIONS, Status.OK)))
    bad = status != Status.OK
    nan = lambda x: jnp.where(bad, jnp.nan, x)
    return WalkingCycle(
        alpha0=jnp.asarray(alpha0, float), tau0=nan(tau0), gamma=nan(gamma), omega=nan(omega0),
        theta_T0=theta_T0, impulse=P0, energy=nan(E_use), epsilon=eps_use,
        omega_F=_linear.swing_frequency(p, torso), S=nan(S), h=nan(h), control=nan(C),
        eigenvalues=jnp.where(bad, jnp.nan, eig), max_abs_z=nan(jnp.max(jnp.abs(eig))),
        status=status.astype(jnp.int32))


def _linear_cycle_core(p, alpha0, P0, n_scan=48):
    """``(τ0, γ, Ω0, found, residual)`` of the legs / stabilised-torso cycle (eqs 19–21, 40–41)."""
    torso = "stabilised"
    res = lambda D, g: _cycle_residual_from_D(p, alpha0, D, g, P0, None, torso)[0]
    A = _linear.system_matrix(p, torso)
    tau0, gamma, D, found = _solve_affine_cycle(res, A, _linear.swing_frequency(p), n_scan)
    r, omega0 = _cycle_residual_from_D(p, alpha0, D, gamma, P0, None, torso)
    return tau0, gamma, omega0, found, jnp.max(jnp.abs(r))


def linear_steady_cycle(params: WalkerParams, alpha0, *, impulse=None,
                        torso: str = "stabilised", pulse: str = "impulse", n_scan: int = 48,
                        stability: bool = True) -> WalkingCycle:
    """Steady walking cycle of the **linearised** walker for step angle ``α0`` (eqs 19–21;
    with a toe-off impulse 40–41; swaying torso 66–67), and its linearised S-to-S stability
    (eqs 22–26, 43–44, 68).

    Named ``linear_steady_cycle`` (``walking.steady_cycle`` until this release, kept one
    release as a deprecated alias) because it is not the gait layer's concept
    (:func:`jaxgait.gait.steady_cycle`, the differentiable cycle of any
    :class:`~jaxgait.gait.GaitModel` by Newton on ``S(x; p) − x = 0``): it solves the
    paper's linearised stance in closed form (eq 21 eliminated to a scalar root in ``τ0``,
    scanned then bracketed), returns the walker's own :class:`WalkingCycle` (``τ0``, ``Ω0``,
    the S-to-S matrices ``S``/``L`` or ``S_e``/``B``) and has options (``impulse``,
    ``torso``, ``pulse``) no stride map carries.  The exact walker's cycle *is* the gait
    layer's: ``gait.steady_cycle(ExactWalker(), …)`` (or :func:`exact_steady_cycle`).

    **Arguments:**

    - ``params``: :class:`WalkerParams` (torques ``T_C, T_H``, ``Δl``, ``w``, torso…).
    - ``alpha0``: step angle (the landing leg is at ``−α0``).
    - ``impulse``: constant toe-off impulse ``P0 = [normal, forward]`` (default zero).
    - ``torso``: ``"stabilised"`` (default; legs-only when ``m_T = 0``) or ``"swaying"``.
    - ``pulse``: ``"impulse"`` — stability with ``P`` constant step to step (``S``, ``L``);
      ``"energy"`` — with constant energy and angle (``S_e``, ``B``, appendix F).
    - ``n_scan``: grid points scanning ``π < ω_F τ0 < 3π/2`` (static).
    - ``stability``: compute ``S`` and its eigenvalues (static; ``False`` compiles faster and
      leaves them ``NaN``).

    **Returns:** :class:`WalkingCycle`.  The slope ``γ`` and ``τ0`` are solved for; values are
    ``NaN`` unless ``status == OK``.  Forward-mode derivatives with respect to ``params`` and
    ``α0`` are exact (implicit function theorem).  Vmappable over ``params`` / ``α0``.

    For the swaying torso the unknowns are ``(τ0, γ, θ_T0)`` (eq 67 is three equations), solved by
    Newton from the stabilised-torso cycle with the torso at its set point.
    """
    torso = _linear.check_torso(torso)
    if pulse not in _PULSES:
        raise ValueError(f"pulse must be one of {_PULSES}, got {pulse!r}")
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    P0 = jnp.zeros(2) if impulse is None else jnp.asarray(impulse, float)
    if torso == "stabilised":
        tau0, gamma, omega0, found, resid = _linear_cycle_core(p, alpha0, P0, n_scan)
        theta_T0 = jnp.asarray(p.theta_T, float)
        return _finish(p, alpha0, tau0, gamma, omega0, theta_T0, P0, found, resid, torso, pulse,
                       stability=stability)
    # swaying torso: Newton on (τ0, γ, θ_T0) from the stabilised solution
    guess = linear_steady_cycle(params, alpha0, impulse=impulse, torso="stabilised",
                                stability=False)
    x0 = jnp.stack([guess.tau0, guess.gamma, jnp.asarray(p.theta_T, float)])

    def fun(x, args):
        p_, a_, P_ = args
        r, _ = cycle_residual(p_, a_, x[0], x[1], P_, theta_T0=x[2], torso="swaying")
        return r

    x, r_bar = _newton(fun, x0, (p, alpha0, P0))
    tau0, gamma, theta_T0 = x[0], x[1], x[2]
    _, omega0 = cycle_residual(p, alpha0, tau0, gamma, P0, theta_T0=theta_T0, torso=torso)
    resid = jnp.max(jnp.abs(r_bar))
    in_window = (guess.status == Status.OK)
    resid = jnp.where(jnp.isfinite(resid), resid, jnp.inf)
    return _finish(p, alpha0, tau0, gamma, omega0, theta_T0, P0, in_window, resid, torso, pulse,
                   stability=stability)


def slope_independent_impulse(params: WalkerParams, alpha0, gamma, *,
                              torso: str = "stabilised", pulse: str = "energy"):
    """The toe-off impulse of eq 42 (eq 47 with a stabilised torso) and the resulting cycle.

    ``P0 = [D_θΩ [I − Λ D_ΩΩ]⁻¹ Γ_a]⁻¹ [D' − I] (b + a_T·∂θ_T/∂γ) (γ − γ_P)`` cancels the slope
    term of eq 41, so the passive ``(α0, τ0)`` (slope ``γ_P``) stay a cycle on slope ``γ``; only
    ``Ω0`` changes (eq 40).  The torso angle is ``params.theta_T`` (held relative to the surface;
    for eq 47, where the torso stays vertical, pass ``theta_T = −γ`` and note the passive cycle
    is then computed at that torso angle).  Applied at the trailing foot's centre of curvature.

    **Returns:** ``(cycle, passive)``: the powered :class:`WalkingCycle` (``impulse``, ``energy``,
    ``epsilon`` filled; stability per ``pulse``, by default constant-energy ``S_e``) and the
    passive cycle at ``γ_P`` (without its stability matrix).
    """
    torso = _linear.check_torso(torso)
    if torso != "stabilised":
        raise ValueError("slope_independent_impulse supports torso='stabilised' only")
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    gamma = jnp.asarray(gamma, float)
    passive = linear_steady_cycle(p, alpha0, torso=torso, pulse="impulse", stability=False)
    tau0, gamma_P = passive.tau0, passive.gamma
    n = 2
    Lam = _transfer.transfer_matrix_at(p, alpha0, None, torso)
    Gamma, _ = _transfer.impulse_coupling(p, alpha0, None, torso)
    Dtt, DtO, DOt, DOO = _blocks(_linear.transition_matrix(p, tau0, torso), n)
    X = jnp.eye(n) - Lam @ DOO
    Dprime = Dtt + DtO @ jnp.linalg.solve(X, Lam @ DOt)
    _, b, _, _ = _linear.equilibrium_terms(p, torso)
    coupling = DtO @ jnp.linalg.solve(X, Gamma)
    P0 = jnp.linalg.solve(coupling, (Dprime - jnp.eye(n)) @ b * (gamma - gamma_P))  # eq 42
    r, omega0 = cycle_residual(p, alpha0, tau0, gamma, P0, torso=torso)
    resid = jnp.max(jnp.abs(r))
    found = passive.status == Status.OK
    return _finish(p, alpha0, tau0, gamma, omega0, jnp.asarray(p.theta_T, float), P0, found,
                   resid, torso, pulse), passive


def fixed_angle_impulse(params: WalkerParams, alpha0, gamma, epsilon=0.0, *,
                        pulse: str = "energy", n_scan: int = 48,
                        stability: bool = True) -> WalkingCycle:
    """The cycle with the toe-off impulse at a *fixed* angle ``ε`` to the trailing leg (§16,
    figure 17: ``ε = 0``, the actuator exactly parallel to the leg), on slope ``γ``.

    The impulse is ``P0 = P p`` with ``p = [cos(α_F + ε), sin(α_F + ε)]`` (eq 120, ``α_F`` the
    trailing leg's angle at the start of the step, eq 9) and only its magnitude ``P`` free.
    Eq 41 at the given ``(α0, γ)`` is then two equations affine in ``P``, solved for ``(τ0, P)``
    as :func:`linear_steady_cycle` solves eq 21 for ``(τ0, γ)``: ``P`` eliminated, the remaining
    scalar root in ``τ0`` scanned over ``π < ω_F τ0 < 3π/2`` (the largest) and refined.  Unlike
    eq 42 (:func:`slope_independent_impulse`, whose ``ε`` cancels the slope term so ``τ0`` stays
    the passive one), ``τ0`` now changes with ``γ``; with ``ε`` set to eq 42's angle the two
    coincide.  Legs / stabilised torso (``params.theta_T`` held).

    Near eq 42's angle on steep climbs a second held-angle cycle meets this one (a double root
    in ``τ0``; for the default walker at ``α0 = 0.3`` near ``γ ≈ −0.09``): there ``∂τ0/∂ε``
    grows without bound, the solve loses accuracy and may report ``MAX_ITERATIONS``.

    **Arguments:**

    - ``params``: :class:`WalkerParams`.
    - ``alpha0``: step angle; ``gamma``: slope (uphill ``γ < γ_P`` needs a push, ``P > 0``).
    - ``epsilon``: the impulse's angle to the trailing leg, in ``(−π/2, π/2)`` (positive
      forward); default 0.
    - ``pulse``: stability with constant energy and angle (``"energy"``, default: ``S_e`` and
      ``B`` of eq 44, the spring-driven piston of §15) or constant ``P`` (``"impulse"``).
    - ``n_scan``: grid points of the ``τ0`` scan (static).
    - ``stability``: compute ``S`` and its eigenvalues (static; ``False`` compiles faster and
      leaves them ``NaN``).

    **Returns:** :class:`WalkingCycle` (``impulse``, ``energy`` (eq 32) and ``epsilon`` filled;
    ``NaN`` unless ``status == OK``).  Forward-mode derivatives are exact; vmappable.
    """
    if pulse not in _PULSES:
        raise ValueError(f"pulse must be one of {_PULSES}, got {pulse!r}")
    if _concrete(epsilon):
        e = np.asarray(epsilon, dtype=float)
        if not np.all(np.isfinite(e) & (np.abs(e) < 0.5 * np.pi)):
            raise ValueError(f"epsilon must lie in (-pi/2, pi/2), got {epsilon!r}")
    torso = "stabilised"
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    gamma = jnp.asarray(gamma, float)
    epsilon = jnp.asarray(epsilon, float)
    angle = _transfer.trailing_angle(p, alpha0) + epsilon
    direction = jnp.stack([jnp.cos(angle), jnp.sin(angle)])
    res = lambda D, u: _cycle_residual_from_D(p, alpha0, D, gamma, u * direction, None,
                                              torso)[0]
    A = _linear.system_matrix(p, torso)
    tau0, P, D, found = _solve_affine_cycle(res, A, _linear.swing_frequency(p, torso), n_scan)
    P0 = P * direction
    r, omega0 = _cycle_residual_from_D(p, alpha0, D, gamma, P0, None, torso)
    return _finish(p, alpha0, tau0, gamma, omega0, jnp.asarray(p.theta_T, float), P0, found,
                   jnp.max(jnp.abs(r)), torso, pulse, eps0=epsilon, stability=stability)


# ----------------------------------------------------------------------------------------
# the paper's route to S: gradients of the implicit S-to-S function f (eqs 22–25, 104)
# ----------------------------------------------------------------------------------------
def step_function(params: WalkerParams, tau, state_next, state, gamma, impulse=None, *,
                  torso: str = "stabilised"):
    """``f(τ_k, z_{k+1}, z_k, γ)`` of eqs 22 / 104: zero when ``z_{k+1}`` follows ``z_k``."""
    torso = _linear.check_torso(torso)
    p = as_float_params(params)
    n = _linear.num_coordinates(torso)
    P = jnp.zeros(2) if impulse is None else jnp.asarray(impulse, float)
    a_k, th_k, om_k = _unpack(p, state, torso)
    a_n, th_n, om_n = _unpack(p, state_next, torso)
    dth_k = _start_dtheta(p, a_k, th_k, torso)
    dth_n = _start_dtheta(p, a_n, th_n, torso)
    Gamma, _ = _transfer.impulse_coupling(p, a_k, th_k, torso)
    Lam = _transfer.transfer_matrix_at(p, a_n, th_n, torso)
    Dtt, DtO, DOt, DOO = _blocks(_linear.transition_matrix(p, tau, torso), n)
    SE = _linear.static_equilibrium(p, gamma, torso)
    om = om_k + Gamma @ P
    top = _flip(n) @ (Dtt @ (dth_k - SE) + DtO @ om + SE) - dth_n
    bottom = Lam @ (DOt @ (dth_k - SE) + DOO @ om) - om_n
    return jnp.concatenate([top, bottom])


def implicit_stability_matrix(params: WalkerParams, cycle: WalkingCycle, *,
                              torso: str = "stabilised"):
    """``(S, h)`` of eq 26 from ``∇f`` (eq 25): ``S = −[∂f/∂(z_{k+1}, τ_k)]⁻¹ ∂f/∂z_k``.

    Independent of the heel-strike search of :func:`step_to_step`; constant impulse.
    """
    p = as_float_params(params)
    z0 = _pack(cycle.alpha0, cycle.theta_T0, cycle.omega, torso)
    f = lambda tau, zn, zk, g: step_function(p, tau, zn, zk, g, cycle.impulse, torso=torso)
    df_dtau, df_dzn, df_dzk, df_dg = jax.jacfwd(f, argnums=(0, 1, 2, 3))(
        cycle.tau0, z0, z0, cycle.gamma)
    lhs = jnp.concatenate([df_dzn, df_dtau[:, None]], axis=1)
    S = -jnp.linalg.solve(lhs, df_dzk)
    h = -jnp.linalg.solve(lhs, df_dg)
    return S, h
