"""The exact walker: McGeer's biped with full nonlinear stance dynamics (beyond the paper).

Same machine as the linearised model — legs with round feet of radius ``R``, mass centres ``c``
up and ``w`` forward, radius of gyration ``r_gyr``, hip mass ``m_H``, optionally a perfectly
stabilised torso and constant stance/hip torques — but the stance phase obeys the exact
Lagrangian equations ``M(q) q̈ + bias(q, q̇) = Q_g(q, γ) + T`` of :mod:`._bodies` (every term
from the derivatives of the mass-centre positions, written out in :func:`accelerations` and
checked against automatic differentiation of the positions), integrated with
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
from jax import lax

from .._status import Status, is_converged
from ..gait import NewtonOptions, newton_init, newton_step, unpack
from ..gait._newton import _nan_where
from ._status import WalkingStatus
from ..hybrid import Phase, PhaseOptions, integrate_phase
from . import _bodies, _transfer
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


def _position_derivatives(p: WalkerParams, q, v):
    """Jacobian ``J = ∂r/∂q`` (4, 2, 3) of the mass-centre positions of
    :func:`._bodies.positions` (stance leg, swing leg, hip, torso; ``q = (θ_C, θ_F, θ_T)``)
    and their second derivatives along the stance/swing speeds ``r''[v, v]`` (4, 2), the torso
    held (``θ̇_T = 0``).  Written out: each position is a sum of terms ``a·e(θ) + b·n(θ)`` in
    one angle each, with ``e' = n``, ``n' = −e`` (and the rolling foot centre ``(Rθ_C, R)``);
    the tests check them against ``jax`` differentiation of the positions."""
    R, c, w, c_T = (jnp.asarray(a, float) for a in (p.R, p.c, p.w, p.c_T))
    e0, n0 = _bodies.unit(q[0]), _bodies.perp(q[0])
    e1, n1 = _bodies.unit(q[1]), _bodies.perp(q[1])
    n2 = _bodies.perp(jnp.asarray(p.theta_T, float))
    rho = jnp.stack([R, jnp.zeros_like(R)])  # d(foot centre)/dθ_C
    o = jnp.zeros(2)
    j_hip = rho + (1 - R) * n0
    J = jnp.stack([jnp.stack([rho + (c - R) * n0 - w * e0, o, o], -1),
                   jnp.stack([j_hip, (1 - c) * n1 + w * e1, o], -1),
                   jnp.stack([j_hip, o, o], -1),
                   jnp.stack([j_hip, o, c_T * n2], -1)])
    a_hip = -(1 - R) * v[0] ** 2 * e0
    acc0 = jnp.stack([-v[0] ** 2 * ((c - R) * e0 + w * n0),
                      a_hip + v[1] ** 2 * (w * n1 - (1 - c) * e1), a_hip, a_hip])
    return J, acc0


def accelerations(p: WalkerParams, q, v, gamma):
    """Exact stance accelerations ``q̈`` (2,) for legs (+ perfectly stabilised torso).

    ``M q̈ = Q_g + T − bias`` with ``M = Σ m JᵀJ + diag(I)``, ``Q_g = Σ m Jᵀ g`` and
    ``bias = Σ m Jᵀ r''[q̇, q̇]`` — the expressions of :mod:`._bodies`, from the position
    derivatives of :func:`_position_derivatives` (hand-written: tracing and compiling the
    stance integration is about half as long as with three ``jax.jacfwd`` of the positions;
    the tests compare with :func:`._bodies.mass_matrix` and friends), the torso row folded in
    by :data:`._bodies.STABILISED_ROWS`.
    """
    J, acc0 = _position_derivatives(p, q, v)
    m = _bodies.masses(p)
    M = jnp.einsum("i,ika,ikb->ab", m, J, J) + jnp.diag(_bodies.body_inertias(p))
    g = jnp.stack([jnp.sin(gamma), -jnp.cos(gamma)])
    rhs = (jnp.einsum("i,ika,k->a", m, J, g) + _bodies.applied_torques(p)
           - jnp.einsum("i,ika,ik->a", m, J, acc0))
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
    state block, ``max_abs_z``, ``residual`` (max-norm of the fixed-point equations at the last
    Newton iterate) and ``status``.  Only a converged cycle carries results (as
    :class:`~jaxgait.gait.CycleSolution`): where ``status`` is not OK the solved numbers are
    NaN."""

    alpha0: jax.Array
    tau0: jax.Array
    gamma: jax.Array
    omega: jax.Array
    S: jax.Array
    eigenvalues: jax.Array
    max_abs_z: jax.Array
    residual: jax.Array
    status: jax.Array


def _newton_options(iterations, tol):
    # ``iterations`` Newton steps after evaluating the guess (iterations + 1 trials, at most
    # what the fixed-count Newton this replaced always took).  The iteration aims at 1e-14
    # (the exact map's Newton residuals reach ~1e-15), so that ∇S, evaluated at the last
    # iterate, is that of the cycle to rounding even where the Newton matrix is
    # ill-conditioned (near the simplest walker); ``tol`` alone decides success
    t = min(float(tol), 1e-14)
    return NewtonOptions(tol=t, max_iterations=int(iterations) + 1, coarse_tol=max(1e-3, 10 * t))


def _solve_exact(model, x0, solved0, params, tol, newton: NewtonOptions) -> ExactCycle:
    """An :class:`ExactCycle` by the gait layer's damped Newton on ``model`` (an
    :class:`~jaxgait.walking.ExactWalker` or :class:`~jaxgait.walking.ExactWalkerAtSlope`),
    then one implicit-function step.

    The iteration (:func:`~jaxgait.gait.newton_init` / :func:`~jaxgait.gait.newton_step` in a
    ``lax.while_loop``, as :func:`~jaxgait.gait.solve_cycle` runs them) sees its arguments
    through ``stop_gradient``.  At its last iterate ``z̄`` one ``jax.jacfwd`` of the step with
    respect to the state and the slope gives ``S`` (rows α, Ω_C, Ω_F, τ), ``h = ∂/∂γ`` and the
    residual ``r = step(x̄) − x̄`` with the live ``params`` and pinned value; then
    ``z = z̄ − J̄⁻¹ r`` (``J̄`` the Newton matrix from ``S`` and ``h``, held constant) is zero in
    value (to the converged residual) and exact in tangent, and ``τ0`` follows to first order
    (``τ̄ + S_τ·Δx + h_τ·Δγ``), so forward derivatives of ``(α0, Ω0, γ, τ0)`` are exact.
    ``S`` itself is that at ``z̄`` (its derivatives lack the second-order terms).  A solve
    that did not converge (residual ≥ ``tol``) returns NaN for the unknowns and all that is
    evaluated at them (``tau0``, ``omega``, ``S``, ``eigenvalues``, ``max_abs_z``; ``gamma``
    or ``alpha0``, whichever is solved), with its ``residual`` and ``status``.
    """
    sg = lax.stop_gradient
    x0 = jnp.asarray(x0, float)
    c = newton_init(model, sg(x0), sg(solved0), sg(params))
    params_sg = sg(params)
    c = lax.while_loop(lambda c: ~c.done, lambda c: newton_step(model, c, params_sg, newton), c)
    pinned = x0[model.pinned] if model.pinned is not None else jnp.zeros(())
    x_bar, prm = unpack(model, c.z, pinned, params)
    g_bar = jnp.asarray(prm.gamma, float)
    n = model.state_size

    def fmap(x, g):
        out = exact_step(prm.walker, x, g, options=model.options)
        return jnp.concatenate([out.state, out.tau[None]]), (out.state, out.tau, out.status)

    (S, h), (xn, tau_bar, step_status) = jax.jacfwd(fmap, argnums=(0, 1), has_aux=True)(
        x_bar, g_bar)
    J = (S[:n] - jnp.eye(n))[:, jnp.asarray(model.free, int)]
    if model.solved is not None:
        J = jnp.concatenate([J, h[:n, None]], axis=1)
    resid = c.score
    converged = resid < tol
    dz = -jnp.linalg.solve(sg(J), xn - x_bar)
    z = c.z + jnp.where(converged, dz, 0.0)
    x, prm = unpack(model, z, pinned, params)
    gamma = jnp.asarray(prm.gamma, float)
    tau = tau_bar + S[n] @ (x - x_bar) + h[n] * (gamma - g_bar)
    eig = jnp.linalg.eigvals(S[:n])
    # a failed first stride reports its own failure; otherwise the Newton's verdict on ``tol``
    not_ok = jnp.where(~jnp.isfinite(resid), Status.NONFINITE,
                       jnp.where(c.status != Status.OK, c.status, Status.MAX_ITERATIONS))
    status = jnp.where(step_status != Status.OK, step_status,
                       jnp.where(converged, Status.OK, not_ok))
    # only a converged cycle carries results (as the gait layer's CycleSolution): the solved
    # unknowns and everything evaluated at them are NaN for a failure; the given α0 (or γ)
    # and the residual are kept
    nan = lambda a: _nan_where(is_converged(status), a)  # noqa: E731
    return ExactCycle(alpha0=x[0] if model.pinned is not None else nan(x[0]), tau0=nan(tau),
                      gamma=nan(gamma) if model.solved is not None else gamma,
                      omega=nan(x[1:]), S=nan(S), eigenvalues=nan(eig),
                      max_abs_z=nan(jnp.max(jnp.abs(eig))), residual=resid,
                      status=status.astype(jnp.int32))


def exact_steady_cycle(params: WalkerParams, alpha0, *, guess=None,
                       options: PhaseOptions = DEFAULT_OPTIONS, iterations: int = 8,
                       tol: float = 1e-9) -> ExactCycle:
    """Period-one cycle of the exact walker with step angle ``α0``: solve for ``(γ, Ω0)``.

    The gait layer's damped Newton on :class:`~jaxgait.walking.ExactWalker` (α0 pinned, γ
    solved: ``step(α0, Ω0; γ) = (α0, Ω0)``, Jacobians by ``jax.jacfwd`` through the
    event-located integration), at most ``iterations`` Newton steps, started from the
    linearised cycle (or ``guess = (γ, Ω_C, Ω_F)``); converged (``status`` OK) when
    max|step − state| < ``tol`` (``residual``, at the last iterate).  The converged point passes
    through one implicit-function step, so forward derivatives of ``(γ, Ω0, τ0)`` with respect
    to ``params`` and ``α0`` are exact.  ``S`` and the eigenvalues are evaluated at the last
    iterate: their derivatives hold ``(Ω0, γ)`` at its values (no second-order terms).  Jittable and
    vmappable; for batches :func:`jaxgait.gait.find_cycle` on ``ExactWalker()`` runs the same
    iteration through its drivers.  ``params.delta_l`` must be 0.
    """
    from ._model import ExactWalker, ExactWalkerParams

    p = as_float_params(params)
    alpha0 = jnp.asarray(alpha0, float)
    model = ExactWalker(options)
    prm = ExactWalkerParams(walker=p, gamma=jnp.zeros(()))
    if guess is None:
        x0, gamma0 = model.default_guess(prm, alpha0)
    else:
        guess = jnp.asarray(guess, float)
        x0, gamma0 = jnp.concatenate([alpha0[None], guess[1:]]), guess[0]
    return _solve_exact(model, x0, gamma0, prm, tol, _newton_options(iterations, tol))


def exact_steady_cycle_at_slope(params: WalkerParams, gamma, guess, *,
                                options: PhaseOptions = DEFAULT_OPTIONS, iterations: int = 10,
                                tol: float = 1e-9) -> ExactCycle:
    """Period-one cycle of the exact walker on slope ``γ``: solve for ``(α0, Ω0)`` from
    ``guess = (α0, Ω_C, Ω_F)`` (e.g. a linearised cycle), by the gait layer's Newton on
    :class:`~jaxgait.walking.ExactWalkerAtSlope` (nothing pinned, nothing solved) and one
    implicit-function step (forward derivatives with respect to ``params`` and ``γ`` exact)."""
    from ._model import ExactWalkerAtSlope, ExactWalkerParams

    p = as_float_params(params)
    prm = ExactWalkerParams(walker=p, gamma=jnp.asarray(gamma, float))
    return _solve_exact(ExactWalkerAtSlope(options), jnp.asarray(guess, float), 0.0, prm, tol,
                        _newton_options(iterations, tol))
