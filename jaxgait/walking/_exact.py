"""The exact walker: McGeer's biped with full nonlinear stance dynamics (beyond the paper).

Same machine as the linearised model — legs with round feet of radius ``R``, mass centres ``c``
up and ``w`` forward, radius of gyration ``r_gyr``, hip mass ``m_H``, optionally a perfectly
stabilised torso and constant stance/hip torques — but the stance phase obeys the exact
Lagrangian equations ``M(q) q̈ + bias(q, q̇) = Q_g(q, γ) + T`` of :mod:`._bodies` (every term by
automatic differentiation of the mass-centre positions), integrated with
:func:`jaxgait.hybrid.integrate_phase`, with heel strike as an event and the same impulsive
support transfer (angular momentum about the new contact point and of the trailing leg about the
hip) evaluated at the exact event configuration.  Comparing it with :mod:`._cycle` measures the
error of the paper's linearisation about legs-vertical.

**Heel-strike guard.**  With matched legs the swing foot's height above the surface is
``(1 − R)(cos θ_C + cos θ_F) = −2(1 − R) sin(s/2) sin(ψ/2)`` with ``s = θ_C + θ_F − π`` (zero when
the legs are symmetric: heel strike) and ``ψ = θ_C − θ_F + π`` (zero when they are parallel: the
rigid swing foot scuffing through the surface near mid-stance, which is ignored as in the paper
and in the "simplest walking model").  The guard is ``s`` once the swing leg is ahead (``ψ > 0``)
and ``|s|`` before; it fires on an upward crossing, i.e. the foot coming down onto the ground
ahead of the stance foot.  Two more guards report a fall (``|θ_C| > 1.2``).

**The simplest walking model.**  Point feet, all leg mass at the feet and no leg inertia
(``R = c = r_gyr = w = 0``), and ``m_H = 1/(1 + 2β)`` with ``β = m/M → 0`` reduce the equations
to Garcia et al. (1998): ``θ̈ = sin(θ − γ)``, ``φ̈ = θ̈ + θ̇² sin φ − cos(θ − γ) sin φ`` with
``θ = −θ_C`` and ``φ = θ_F − π − θ_C``; see :func:`simplest_walker_params`.  Leg-length change
(``delta_l``) and the swaying torso are not modelled here.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._status import Status
from ._status import WalkingStatus
from ..hybrid import Phase, PhaseOptions, integrate_phase
from . import _bodies, _transfer
from ._cycle import _linear_cycle_core, _newton
from ._params import WalkerParams, as_float_params

_FALL_ANGLE = 1.2
DEFAULT_OPTIONS = PhaseOptions(dt=0.01, max_time=12.0, tableau="rk4", event_iterations=8)


def simplest_walker_params(beta: float = 1e-6) -> WalkerParams:
    """Parameters reducing the biped to Garcia et al.'s simplest walking model.

    ``R = 0`` (point feet), ``c = 0`` and ``r_gyr = 0`` (each leg a point mass ``m`` at its foot),
    ``w = 0``, and a hip mass ``M`` with ``β = m/M``: in the paper's units (total mass 1)
    ``m_H = 1/(1 + 2β)``.  As ``β → 0`` the equations become Garcia's (time unit ``sqrt(l/g)``).
    """
    return WalkerParams(R=0.0, r_gyr=0.0, c=0.0, w=0.0, m_H=1.0 / (1.0 + 2.0 * beta))


def _q3(p, x):
    return jnp.stack([x[0], x[1], jnp.asarray(p.theta_T, float)])


def accelerations(p: WalkerParams, q, v, gamma):
    """Exact stance accelerations ``q̈`` (2,) for legs (+ perfectly stabilised torso)."""
    q3 = jnp.stack([q[0], q[1], jnp.asarray(p.theta_T, float)])
    v3 = jnp.concatenate([v, jnp.zeros(1)])
    M = _bodies.mass_matrix(p, q3)
    rhs = (_bodies.gravity_forces(p, q3, gamma) + _bodies.applied_torques(p)
           - _bodies.bias_forces(p, q3, v3))
    rows = _bodies.STABILISED_ROWS
    return jnp.linalg.solve(rows @ M[:, :2], rows @ rhs)


def _vector_field(x, args):
    p, gamma = args
    return jnp.concatenate([x[2:], accelerations(p, x[:2], x[2:], gamma)])


def _guards(x, args):
    s = x[0] + x[1] - jnp.pi
    psi = x[0] - x[1] + jnp.pi
    heel = jnp.where(psi > 0, s, jnp.abs(s))
    return jnp.stack([heel, x[0] - _FALL_ANGLE, -_FALL_ANGLE - x[0]])


STANCE_PHASE = Phase(vector_field=_vector_field, guards=_guards, directions=(1, 1, 1),
                     name="exact stance")


def mechanical_energy(p: WalkerParams, x, gamma):
    """Kinetic plus potential energy of state ``x = (θ_C, θ_F, Ω_C, Ω_F)`` (stabilised torso)."""
    q3 = _q3(p, x)
    v3 = jnp.concatenate([x[2:], jnp.zeros(1)])
    return _bodies.kinetic_energy(p, q3, v3) + _bodies.potential_energy(p, q3, gamma)


class ExactStep(eqx.Module):
    """One exact step: next ``state = (α, Ω_C, Ω_F)``, period ``tau``, the pre-transfer state
    ``x_minus`` (θ_C, θ_F, Ω_C, Ω_F), and a ``status`` (``OK``, ``FELL``, ``NO_EVENT``, …)."""

    state: jax.Array
    tau: jax.Array
    x_minus: jax.Array
    status: jax.Array


def exact_step(params: WalkerParams, state, gamma, *, impulse=None,
               options: PhaseOptions = DEFAULT_OPTIONS) -> ExactStep:
    """The exact S-to-S map: start ``(α_k, Ω_k)`` just after transfer → ``(α_{k+1}, Ω_{k+1})``.

    Optional constant toe-off impulse ``[normal, forward]`` at the trailing foot centre (eq 35).
    Forward-mode differentiable (event time included); vmappable.  ``params.delta_l`` must be 0.
    """
    p = as_float_params(params)
    state = jnp.asarray(state, float)
    alpha, omega = state[0], state[1:3]
    if impulse is not None:
        Gamma, _ = _transfer.impulse_coupling(p, alpha, None, "stabilised")
        omega = omega + Gamma @ jnp.asarray(impulse, float)
    x0 = jnp.concatenate([jnp.stack([-alpha, jnp.pi + alpha]), omega])
    sol = integrate_phase(STANCE_PHASE, x0, (p, jnp.asarray(gamma, float)), options)
    x = sol.x
    q_old = _q3(p, x)
    Lam = _transfer.transfer_matrix(p, q_old, "stabilised")
    new_state = jnp.concatenate([x[0][None], Lam @ x[2:]])
    status = jnp.where(sol.status != Status.OK, sol.status,
                       jnp.where(sol.event == 0, Status.OK, WalkingStatus.FELL))
    return ExactStep(state=new_state, tau=sol.t, x_minus=x, status=status.astype(jnp.int32))


class ExactCycle(eqx.Module):
    """A period-one cycle of the exact walker: ``alpha0, tau0, gamma, omega`` (start-of-step
    speeds), ``S`` (rows ``α, Ω_C, Ω_F, τ`` by columns ``α, Ω_C, Ω_F``), ``eigenvalues`` of its
    state block, ``max_abs_z``, ``residual`` (max-norm of the fixed-point equations) and
    ``status``."""

    alpha0: jax.Array
    tau0: jax.Array
    gamma: jax.Array
    omega: jax.Array
    S: jax.Array
    eigenvalues: jax.Array
    max_abs_z: jax.Array
    residual: jax.Array
    status: jax.Array


def _cycle_result(p, alpha0, gamma, omega, r_bar, options, tol):
    z0 = jnp.concatenate([jnp.asarray(alpha0, float)[None], omega])

    def fmap(z):
        out = exact_step(p, z, gamma, options=options)
        return jnp.concatenate([out.state, out.tau[None]]), (out.status, out.tau)

    S, (step_status, tau) = jax.jacfwd(fmap, has_aux=True)(z0)
    eig = jnp.linalg.eigvals(S[:3, :3])
    resid = jnp.max(jnp.abs(r_bar))
    status = jnp.where(step_status != Status.OK, step_status,
                       jnp.where(resid < tol, Status.OK, Status.MAX_ITERATIONS))
    status = jnp.where(jnp.isfinite(resid), status, Status.NONFINITE)
    return ExactCycle(alpha0=jnp.asarray(alpha0, float), tau0=tau, gamma=gamma, omega=omega,
                      S=S, eigenvalues=eig, max_abs_z=jnp.max(jnp.abs(eig)), residual=resid,
                      status=status.astype(jnp.int32))


def exact_steady_cycle(params: WalkerParams, alpha0, *, guess=None,
                       options: PhaseOptions = DEFAULT_OPTIONS, iterations: int = 8,
                       tol: float = 1e-9) -> ExactCycle:
    """Period-one cycle of the exact walker with step angle ``α0``: solve for ``(γ, Ω0)``.

    Newton on ``step(α0, Ω0; γ) = (α0, Ω0)`` with Jacobians by ``jax.jacfwd`` through the
    event-located integration, started from the linearised cycle (or ``guess = (γ, Ω_C, Ω_F)``).
    The converged point passes through one implicit-function step, so forward derivatives with
    respect to ``params`` and ``α0`` are exact.  ``params.delta_l`` must be 0.
    """
    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    if guess is None:
        _, gamma_lin, omega_lin, _, _ = _linear_cycle_core(p, alpha0, jnp.zeros(2))
        guess = jnp.concatenate([gamma_lin[None], omega_lin])

    def fun(u, args):
        p_, a_ = args
        out = exact_step(p_, jnp.concatenate([a_[None], u[1:]]), u[0], options=options)
        return out.state - jnp.concatenate([a_[None], u[1:]])

    u, r_bar = _newton(fun, jnp.asarray(guess, float), (p, alpha0), iterations)
    return _cycle_result(p, alpha0, u[0], u[1:], r_bar, options, tol)


def exact_steady_cycle_at_slope(params: WalkerParams, gamma, guess, *,
                                options: PhaseOptions = DEFAULT_OPTIONS, iterations: int = 10,
                                tol: float = 1e-9) -> ExactCycle:
    """Period-one cycle of the exact walker on slope ``γ``: solve for ``(α0, Ω0)`` from
    ``guess = (α0, Ω_C, Ω_F)`` (e.g. a linearised cycle)."""
    p = as_float_params(params)
    gamma = jnp.asarray(gamma, float)

    def fun(z, args):
        p_, g_ = args
        return exact_step(p_, z, g_, options=options).state - z

    z, r_bar = _newton(fun, jnp.asarray(guess, float), (p, gamma), iterations)
    return _cycle_result(p, z[0], gamma, z[1:], r_bar, options, tol)
