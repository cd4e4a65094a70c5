"""Period-one cycles of the exact walker (:mod:`._exact`) by the gait layer's Newton on the
models of :mod:`._model` (:class:`~jaxgait.walking.ExactWalker`, α0 pinned and γ solved;
:class:`~jaxgait.walking.ExactWalkerAtSlope`, γ given), with one implicit-function step so
that forward derivatives are exact.  (Apart from :mod:`._exact`, which the models import for
the stride map, so that neither module imports the other.)"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._status import Status, is_converged, nan_where
from ..gait import NewtonOptions, newton_init, newton_step, unpack
from ..hybrid import PhaseOptions
from ._exact import DEFAULT_OPTIONS, exact_step
from ._model import ExactWalker, ExactWalkerAtSlope, ExactWalkerParams
from ._params import WalkerParams, as_float_params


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
    nan = lambda a: nan_where(is_converged(status), a)  # noqa: E731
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
    p = as_float_params(params)
    prm = ExactWalkerParams(walker=p, gamma=jnp.asarray(gamma, float))
    return _solve_exact(ExactWalkerAtSlope(options), jnp.asarray(guess, float), 0.0, prm, tol,
                        _newton_options(iterations, tol))
