"""Steady running cycles (McGeer 1989 eqs 3–5) by Newton's method with exact Jacobians.

With θ_CT pinned (it sets the energy level, §4), the unknowns are the other four take-off
variables and the slope, ``z = (θ_FT, Ω_CT, Ω_FT, l̇_CT, γ)``, and the equations are
``S(x; γ) − x = 0``.  Each Newton iteration evaluates the stride and its forward-mode
Jacobian with respect to z in one ``jax.jacfwd`` (5 tangents); at convergence one more
stride, forward-mode in the pinned θ_C, completes ∇S (eq 2) for the stability analysis
(eq 6).  A poor guess is first brought close on a coarser (cheaper) stride map, then
converged on the fine one (:class:`NewtonOptions`, :func:`newton_step`).

A step that makes the stride fail, or increases the residual, is halved and retried (up to
``max_halvings`` times in a row).  Everything is a ``lax.while_loop``: the solve ``vmap``s over
parameter sets and initial guesses, each element carrying its own status.
"""
from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._linalg import solve_small
from .._status import Status, is_fatal
from ._status import RunningStatus
from ._params import RunningParams
from ._stability import Modes, modes
from ._stride import (DEFAULT_OPTIONS, StrideOptions, StrideProgress, StrideResult,
                      advance_stride, stride, stride_start)

PI = jnp.pi


@dataclasses.dataclass(frozen=True)
class NewtonOptions:
    """Newton options (static).  ``tol`` is on max|S(x) − x|; ``max_iterations`` counts
    Jacobian evaluations; ``max_halvings`` consecutive step halvings are allowed."""

    tol: float = 1e-10
    max_iterations: int = 25
    max_halvings: int = 6
    #: a trial stride whose flight (stance) would last longer than ``trial_time_factor`` ×
    #: that of the best point so far + ``trial_time_margin`` is stopped there and counts as
    #: failed (its step is halved): wild trials would otherwise hold every lane of a batch
    #: to the phase's ``max_time``.  The guess itself gets the full ``max_time``.
    trial_time_factor: float = 2.0
    trial_time_margin: float = 0.5
    #: coarse stage for a poor guess (residual ≥ ``coarse_tol``): the trials after the
    #: guess integrate with the RK steps × :attr:`StrideOptions.coarse_dt_scale` (about
    #: half the cost per stride at 2) until an accepted trial's residual is below
    #: ``coarse_tol``; the iteration then goes on with the stride options' own steps to
    #: ``tol``, so the cycle, ∇S and the residual reported are those of the fine stride map.
    coarse_tol: float = 1e-3

    def __post_init__(self):
        if not (self.coarse_tol > self.tol):
            raise ValueError(f"coarse_tol must exceed tol ({self.tol}), got {self.coarse_tol}")


class CycleSolution(eqx.Module):
    """A steady running cycle (or the best attempt, with a status saying why it failed).

    - ``state``: take-off state ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)`` of the cycle;
    - ``gamma``: the slope that sustains it (0 for conservative cycles, eq 7: SR = γ);
    - ``jacobian``: ∇S at the cycle (eq 2), 5×5; ``dS_dgamma``: ∂S/∂γ;
    - ``stride``: the :class:`StrideResult` of the cycle (τ0, τ_c, τ_b, s, V, impulse …);
    - ``residual``: max|S(x) − x|; ``iterations``; ``status``;
    - ``modes``: eigen-analysis of ∇S with speed/swing/totter labels (:class:`Modes`).
    """

    state: jax.Array
    gamma: jax.Array
    jacobian: jax.Array
    dS_dgamma: jax.Array
    stride: StrideResult
    residual: jax.Array
    iterations: jax.Array
    status: jax.Array
    modes: Modes


def paper_guess(theta_ct, speed=1.0, ldot_c=1.0):
    """The paper's initial estimate (§4): θ_F = π − θ_C, Ω_C = −Ω_F = V, l̇_C ≈ 1, γ = 0.

    Returns ``(state, gamma)``.
    """
    theta_ct = jnp.asarray(theta_ct, dtype=jnp.float64)
    v = jnp.asarray(speed, dtype=jnp.float64)
    state = jnp.stack([theta_ct, PI - theta_ct, v, -v, jnp.asarray(ldot_c, jnp.float64)])
    return state, jnp.zeros(())


def _evaluate(x, gamma, params, options, max_time=None, progress=None, progress_jac=None,
              max_steps=None, phases=("flight", "stance"), dt_scale=None, pinned=False):
    """Stride and its Jacobian w.r.t. (x, γ): returns (StrideResult, J (5×6)); with
    ``pinned`` w.r.t. (x[1:], γ) only (θ_C pinned, as Newton needs: 5×5, one tangent less).

    With ``progress`` (a paused stride, :class:`StrideProgress`) and ``progress_jac`` (the
    Jacobians of its float fields w.r.t. the same variables), the stride resumes from
    there: each float field enters as ``a + J·(v − v)`` (value ``a``, tangent ``J``), so
    forward mode carries the derivatives across the pause exactly.  Then also returns the new progress
    and its Jacobians: ``(StrideResult, J, progress, progress_jac)``.
    """
    head, free = (x[:1], x[1:]) if pinned else (x[:0], x)
    resume = progress is not None
    if not resume:
        progress = stride_start(options)

    def f(v):
        prog = progress
        if resume:
            dv = v - lax.stop_gradient(v)
            prog = prog.with_floats(a + jnp.tensordot(j, dv, axes=1)
                                    for a, j in zip(progress.floats(), progress_jac))
        xv = jnp.concatenate([head, v[:-1]])
        prog, r = advance_stride(xv, params.replace(gamma=v[-1]), options, prog,
                                 max_time=max_time, max_steps=max_steps, phases=phases,
                                 dt_scale=dt_scale)
        # (the progress's tangents only when the caller resumes strides: fewer outputs)
        return (r.state, prog.floats()) if resume else r.state, (r, prog)

    jac, (res, prog) = jax.jacfwd(f, has_aux=True)(jnp.concatenate([free, gamma[None]]))
    if resume:
        return res, jac[0], prog, jac[1]
    return res, jac


def stride_and_jacobian(x, params: RunningParams, options: StrideOptions = DEFAULT_OPTIONS):
    """Stride result and ∇S (5×5, or 6×6 with friction) together, one forward-mode pass."""
    x = jnp.asarray(x, jnp.float64)
    res, jac = _evaluate(x, jnp.asarray(params.gamma, jnp.float64), params, options)
    return res, jac[:, : x.shape[0]]


def _score(res, x):
    r = res.state - x
    bad = is_fatal(res.status) | ~jnp.all(jnp.isfinite(r))
    return jnp.where(bad, jnp.inf, jnp.max(jnp.abs(r))), r


def _iteration_options(options: StrideOptions) -> StrideOptions:
    """Newton iterates without the energy ledger (it does not feed back into the motion);
    :func:`newton_finish` re-evaluates the converged stride with it."""
    return dataclasses.replace(options, ledger=False)


def _unpack(z, theta_ct, n):
    return jnp.concatenate([theta_ct[None], z[: n - 1]]), z[n - 1]


class NewtonState(eqx.Module):
    """Carry of the damped Newton iteration of one cycle solve (see :func:`newton_step`).

    ``z = (θ_F, Ω_C, Ω_F, l̇_C, [v_foot,] γ)`` is the best point so far, ``score`` its
    max|S(x) − x|, ``step`` the Newton step from it, ``lam`` the damping of the next trial,
    ``res``/``jac`` the stride and ∂S/∂z at ``z`` (∇S without its θ_C column, which
    :func:`newton_finish` adds); ``k`` counts evaluations;
    ``progress``/``progress_jac`` the trial stride in progress (paused by a step budget)
    and the Jacobians of its float fields; ``coarse``: the trials still use the coarse
    steps (:attr:`StrideOptions.coarse_dt_scale`).
    """

    theta_ct: jax.Array
    z: jax.Array
    score: jax.Array
    step: jax.Array
    lam: jax.Array
    halvings: jax.Array
    k: jax.Array
    res: StrideResult
    jac: jax.Array
    done: jax.Array
    status: jax.Array
    progress: StrideProgress
    progress_jac: tuple
    coarse: jax.Array


def _fresh_progress(options, cols):
    """A stride not started, and zero Jacobians (``cols`` columns) of its float fields."""
    prog = stride_start(options)
    return prog, tuple(jnp.zeros(a.shape + (cols,)) for a in prog.floats())


def newton_init(state0, gamma0, params: RunningParams,
                stride_options: StrideOptions = DEFAULT_OPTIONS) -> NewtonState:
    """Initial :class:`NewtonState` from a guess ``state0`` (``state0[0]`` = θ_CT, pinned)."""
    state0 = jnp.asarray(state0, jnp.float64)
    gamma0 = jnp.asarray(gamma0, jnp.float64)
    n = stride_options.state_size
    if state0.shape != (n,):
        raise ValueError(f"state0 must have shape ({n},) for these stride options, "
                         f"got {state0.shape}")
    opts = _iteration_options(stride_options)
    res_shape = jax.eval_shape(lambda: _evaluate(state0, gamma0, params, opts, pinned=True))
    zeros = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), res_shape)
    prog, prog_jac = _fresh_progress(opts, n)  # n columns: ∂/∂z
    return NewtonState(
        theta_ct=state0[0], z=jnp.concatenate([state0[1:n], gamma0[None]]),
        score=jnp.asarray(jnp.inf), step=jnp.zeros(n), lam=jnp.asarray(1.0),
        halvings=jnp.asarray(0), k=jnp.asarray(0), res=zeros[0], jac=zeros[1],
        done=jnp.asarray(False), status=jnp.asarray(Status.MAX_ITERATIONS, jnp.int32),
        progress=prog, progress_jac=prog_jac, coarse=jnp.asarray(False))


def newton_step(c: NewtonState, params: RunningParams,
                stride_options: StrideOptions = DEFAULT_OPTIONS,
                newton: NewtonOptions = NewtonOptions(), max_steps=None,
                phases=("flight", "stance")) -> NewtonState:
    """One trial of the damped Newton iteration on eq 5 (one stride + Jacobian), or with a
    step budget ``max_steps`` (traced) the next ``max_steps`` RK steps of each phase of it.

    The first trial evaluates the guess itself; later ones try ``z + λ·step``.  A trial is
    accepted when it lowers the residual (a failed stride scores +inf and never does); a
    rejected one halves λ.  If the guess's residual is ``newton.coarse_tol`` or more, the
    next trials use the coarse stride map (RK steps × ``stride_options.coarse_dt_scale``);
    the first accepted coarse trial with a residual below ``coarse_tol`` switches the lane
    back to the fine map, and its best residual is raised to ``coarse_tol`` (the fine
    map's residual at the coarse cycle is of the order of the coarse map's discretisation
    error, not comparable with the coarse residual).  Only a fine trial can converge.  A
    lane that is ``done`` is returned unchanged, so the step can be
    applied to a batch whose lanes finish at different times; a lane whose trial stride
    has not finished within the budget keeps it in ``progress`` for the next call (so a
    batch advances every lane a few steps per call instead of waiting for its longest
    stride).  ``max_steps=None`` finishes every trial in one call; ``phases`` (static)
    restricts the call to the flight or the stance of the trial strides (see
    :func:`~jaxgait.running.advance_stride`), so that lanes in the same phase can be
    batched together.
    """
    n = stride_options.state_size
    opts = _iteration_options(stride_options)
    z_try = c.z + c.lam * c.step
    x, g = _unpack(z_try, c.theta_ct, n)
    first = c.k == 0

    def cap(tau):
        t = newton.trial_time_factor * tau + newton.trial_time_margin
        return jnp.where(c.done, 0.0, jnp.where(first | ~jnp.isfinite(t), jnp.inf, t))

    two_stage = stride_options.coarse_dt_scale != 1.0
    coarse = c.coarse & two_stage
    dt_scale = jnp.where(coarse, stride_options.coarse_dt_scale, 1.0) if two_stage else None
    res, jac, prog, prog_jac = _evaluate(x, g, params, opts, (cap(c.res.tau_b), cap(c.res.tau_c)),
                                         c.progress, c.progress_jac, max_steps, phases,
                                         dt_scale, pinned=True)
    running = (prog.stage != 3) & ~c.done
    score, r = _score(res, x)
    # Newton matrix for z = (θ_F, Ω_C, Ω_F, l̇_C, [v_foot,] γ): ∂(S − x)/∂z (jac = ∂S/∂z)
    jz = jac - jnp.concatenate([jnp.eye(n)[:, 1:n], jnp.zeros((n, 1))], axis=1)
    step = solve_small(jz, -r)
    accept = ((score < c.score) | first) & ~c.done
    keep = lambda a, b: jnp.where(accept, a, b)  # noqa: E731
    k = jnp.where(c.done, c.k, c.k + 1)
    halvings = jnp.where(accept, 0, jnp.where(c.done, c.halvings, c.halvings + 1))
    switch = coarse & accept & (score < newton.coarse_tol)
    poor_guess = two_stage & first & accept & (score >= newton.coarse_tol)
    new_score = jnp.where(switch, newton.coarse_tol, keep(score, c.score))
    new_step = keep(step, c.step)
    converged = new_score < newton.tol
    failed_start = first & ~jnp.isfinite(score)
    singular = ~jnp.all(jnp.isfinite(new_step)) & ~converged & ~failed_start
    out_of_iter = (k >= newton.max_iterations) | (halvings > newton.max_halvings)
    status = jnp.where(converged, Status.OK,
                       jnp.where(singular, Status.SINGULAR, Status.MAX_ITERATIONS))
    fresh, fresh_jac = _fresh_progress(opts, n)
    ended = NewtonState(
        theta_ct=c.theta_ct, z=keep(z_try, c.z), score=new_score, step=new_step,
        lam=jnp.where(accept, 1.0, jnp.where(c.done, c.lam, 0.5 * c.lam)),
        halvings=halvings, k=k, res=jax.tree.map(keep, res, c.res), jac=keep(jac, c.jac),
        done=c.done | converged | singular | out_of_iter | failed_start,
        status=jnp.where(c.done, c.status, status).astype(jnp.int32),
        progress=fresh, progress_jac=fresh_jac, coarse=(coarse & ~switch) | poor_guess)
    paused = eqx.tree_at(lambda s: (s.progress, s.progress_jac), c, (prog, prog_jac))
    return jax.tree.map(lambda a, b: jnp.where(running, a, b), paused, ended)


def newton_finish(c: NewtonState, params: RunningParams,
                  stride_options: StrideOptions = DEFAULT_OPTIONS) -> CycleSolution:
    """Turn a finished :class:`NewtonState` into a :class:`CycleSolution`: slope wrapped to
    (−π, π], statuses of unphysical cycles, the eigen-analysis of ∇S (eq 6).  The stride is
    re-evaluated once at the cycle, forward-mode in the direction of the pinned θ_C: that
    gives ∇S its first column (the iterations differentiate only w.r.t. z) and, if the
    options keep one, the energy ledger."""
    n = stride_options.state_size
    x, g = _unpack(c.z, c.theta_ct, n)
    prm = params.replace(gamma=g)

    def f(th):
        r = stride(x.at[0].set(th), prm, stride_options)
        return r.state, r

    _, col0, full = jax.jvp(f, (x[0],), (jnp.ones_like(x[0]),), has_aux=True)
    res = c.res
    if stride_options.ledger:
        res = eqx.tree_at(lambda r: r.energy, res, full.energy)
    # the slope is an angle: report it in (−π, π]; |γ| ≥ π/2 is not a slope at all
    g = jnp.mod(g + PI, 2 * PI) - PI
    g = jnp.where(g == -PI, PI, g)
    status = c.status
    status = jnp.where((status == Status.OK) & (jnp.abs(g) >= PI / 2), Status.NO_CYCLE, status)
    # an initial guess whose first stride already fails reports that stride's failure
    status = jnp.where(~jnp.isfinite(c.score),
                       jnp.where(res.status == Status.OK, Status.NONFINITE, res.status), status)
    # a converged cycle whose swing foot cannot clear at take-off, or whose landing impulse
    # needs the ground to pull, is not a physical cycle
    flagged = (res.status == RunningStatus.NEGATIVE_IMPULSE) | (res.status == RunningStatus.SWING_CLEARANCE)
    status = jnp.where((status == Status.OK) & flagged, res.status, status)
    jac = jnp.concatenate([col0[:, None], c.jac[:, : n - 1]], axis=1)
    dsdg = c.jac[:, n - 1]
    ok_jac = jnp.all(jnp.isfinite(jac)) & jnp.all(jnp.isfinite(dsdg))
    m = modes(jnp.where(ok_jac, jac, jnp.eye(n)), jnp.where(ok_jac, dsdg, 1.0))
    return CycleSolution(state=x, gamma=g, jacobian=jac, dS_dgamma=dsdg, stride=res,
                         residual=c.score, iterations=c.k, status=status.astype(jnp.int32),
                         modes=m)


def solve_cycle(state0, gamma0, params: RunningParams, *,
                stride_options: StrideOptions = DEFAULT_OPTIONS,
                newton: NewtonOptions = NewtonOptions()) -> CycleSolution:
    """Newton solve of eq 5 from one initial guess for one parameter set (jit/vmap-able).

    ``state0[0]`` is θ_CT and stays pinned.  A ``lax.while_loop`` of :func:`newton_step`
    from :func:`newton_init`, then :func:`newton_finish`.  See
    :func:`jaxgait.running.find_cycle` for the batched, validated entry point (which drives
    the same step from the host so that finished lanes make room for new ones).
    """
    c0 = newton_init(state0, gamma0, params, stride_options)
    out = lax.while_loop(lambda c: ~c.done,
                         lambda c: newton_step(c, params, stride_options, newton), c0)
    return newton_finish(out, params, stride_options)
