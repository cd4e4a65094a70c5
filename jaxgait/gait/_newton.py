"""Steady cycles by a damped Newton iteration with exact Jacobians, for any :class:`GaitModel`.

The equations are ``S(x; p) − x = 0`` over the unknowns ``z = (x[free], p_solved)``
(:mod:`._problem`); for McGeer's runner these are 1989 eqs 3–5 with θ_CT pinned and γ solved.
Each trial evaluates the stride and its forward-mode Jacobian with respect to ``z`` in one
``jax.jacfwd`` (one tangent per unknown; event-time sensitivities come from the hybrid layer).
At convergence one more stride, forward-mode in the pinned coordinate, completes ∇S for the
stability analysis (1989 eq 6).

The iteration is written as ``init / step / finish`` (as optimistix's solvers are), so that
drivers can run it as one vmapped ``lax.while_loop`` (:func:`jaxgait.gait.solve_cycle`) or
step it from the host over a pool of problems (the work-queue driver).  A trial that makes the
stride fail, or does not lower the residual, halves the step (up to ``max_halvings`` times in
a row).  Models with resumable strides (:class:`~jaxgait.gait.ResumableStride`) may be
advanced a budget of RK steps at a time: the stride's progress is carried with its Jacobian
and re-injected, so a paused trial resumes exactly.  Models with a coarse map
(``coarse_dt_scale``) bring a poor guess within ``coarse_tol`` on it first.
"""
from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._linalg import solve_small
from .._status import Status, check_throw, is_converged, is_fatal, is_flag
from .._status import nan_where as _nan_where
from ._model import GaitModel, hooks
from ._problem import full_jacobian, newton_matrix, pack, solved_value, unpack
from ._stability import Modes, modes


@dataclasses.dataclass(frozen=True)
class NewtonOptions:
    """Newton options (static).  ``tol`` is on max|S(x) − x|; ``max_iterations`` counts
    stride evaluations (trials); ``max_halvings`` consecutive step halvings are allowed."""

    tol: float = 1e-10
    max_iterations: int = 25
    max_halvings: int = 6
    #: a trial stride whose phase would last longer than ``trial_time_factor`` × that of the
    #: best point so far + ``trial_time_margin`` is stopped there and counts as failed (its
    #: step is halved): wild trials would otherwise hold every lane of a batch to the
    #: phase's time limit.  The guess itself gets the full limit.  (Models that report
    #: :meth:`~jaxgait.gait.ResumableStride.phase_durations` only.)
    trial_time_factor: float = 2.0
    trial_time_margin: float = 0.5
    #: coarse stage for a poor guess (residual ≥ ``coarse_tol``) on models with a
    #: ``coarse_dt_scale`` > 1: the trials after the guess use the coarse map until an
    #: accepted trial's residual is below ``coarse_tol``, then the fine map to ``tol`` —
    #: so the cycle, ∇S and the residual reported are those of the fine map.
    coarse_tol: float = 1e-3

    def __post_init__(self):
        if not (self.tol > 0):
            raise ValueError(f"tol must be > 0, got {self.tol}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ValueError(f"max_iterations must be a positive integer, got "
                             f"{self.max_iterations!r}")
        if not (self.coarse_tol > self.tol):
            raise ValueError(f"coarse_tol must exceed tol ({self.tol}), got {self.coarse_tol}")


class CycleSolution(eqx.Module):
    """A steady cycle (or a failed solve, with a status saying why).

    - ``state``: the cycle's state (take-off state for the runner);
    - ``solved``: the solved parameter (γ for McGeer's models; NaN if the model has none),
      also readable as ``gamma``;
    - ``jacobian``: ∇S at the cycle (n × n); ``dS_dsolved``: ∂S/∂p_solved (also
      ``dS_dgamma``);
    - ``stride``: the model's stride outputs at the cycle (for the runner a
      :class:`~jaxgait.running.StrideResult`: τ0, τ_c, τ_b, s, V, impulse …);
    - ``residual``: max|S(x) − x| (of the last iterate); ``iterations`` (stride evaluations);
      ``status``;
    - ``modes``: eigen-analysis of ∇S (:class:`Modes`);
    - ``gait``: which of the model's ``gait_names`` the cycle is (−1 if it did not converge);
    - ``last_iterate``, ``last_solved``: the Newton iteration's last (best) point, state and
      solved parameter (e.g. to start another solve from; equal to ``state``, ``solved`` for
      a converged cycle; NaN for an element never computed).

    **Only converged elements carry results.**  Where ``status`` is of kind ``"ok"`` or
    ``"flag"`` (converged; a flag, e.g. the runner's swing-foot clearance or another gait,
    means valid numbers of a cycle that is not physical) every field is the cycle's.  Where
    it is ``"fatal"`` or ``"pending"`` (no cycle: max iterations, non-finite, fell,
    interrupted …) the results are NaN — ``state``, ``solved``, ``jacobian``,
    ``dS_dsolved``, the float outputs of ``stride``, ``modes.eigenvalues`` and
    ``modes.eigenvectors`` (so ``modes.max_magnitude``) — and the iteration's last point is
    in ``last_iterate``/``last_solved`` only; ``residual``, ``iterations``, the integer
    fields and ``status`` are kept (:func:`mask_failed`).  Families, sweeps, surveys, designs
    and the command line's JSON follow the same rule.
    """

    state: jax.Array
    solved: jax.Array
    jacobian: jax.Array
    dS_dsolved: jax.Array
    stride: object
    residual: jax.Array
    iterations: jax.Array
    status: jax.Array
    modes: Modes
    gait: jax.Array
    last_iterate: jax.Array
    last_solved: jax.Array

    @property
    def gamma(self):
        return self.solved

    @property
    def dS_dgamma(self):
        return self.dS_dsolved


def mask_failed(sol: CycleSolution) -> CycleSolution:
    """``sol`` with the results of its failed elements NaN (:class:`CycleSolution`: "only
    converged elements carry results"), unbatched or batched (any leading axes of
    ``status``).  A ``jnp.where`` per result field, applied once where a solution is built
    (:func:`newton_finish`), not in the Newton iteration.

    **Arguments:** ``sol``: a :class:`CycleSolution` whose ``last_iterate``/``last_solved``
    hold the iteration's last point.

    **Returns:** the :class:`CycleSolution` with ``state``, ``solved``, ``jacobian``,
    ``dS_dsolved``, the float leaves of ``stride`` and ``modes.eigenvalues``/``eigenvectors``
    NaN where :func:`~jaxgait._status.is_converged` of ``status`` is False.
    """
    keep = is_converged(sol.status)
    nan = lambda a: _nan_where(keep, a)  # noqa: E731
    return eqx.tree_at(
        lambda s: (s.state, s.solved, s.jacobian, s.dS_dsolved, s.stride, s.modes.eigenvalues,
                   s.modes.eigenvectors), sol,
        (nan(sol.state), nan(sol.solved), nan(sol.jacobian), nan(sol.dS_dsolved),
         jax.tree.map(nan, sol.stride), nan(sol.modes.eigenvalues),
         nan(sol.modes.eigenvectors)))


class NewtonState(eqx.Module):
    """Carry of the damped Newton iteration of one cycle solve (see :func:`newton_step`).

    ``pinned``: the pinned coordinate's value; ``z`` the best point so far, ``score`` its
    max|S(x) − x|, ``step`` the Newton step from it, ``lam`` the damping of the next trial,
    ``outputs``/``stride_status``/``jac`` the stride outputs, status and ∂S/∂z at ``z``;
    ``k`` counts trials; ``progress``/``progress_jac`` the trial stride in progress (paused by
    a step budget) and the Jacobians of its float leaves; ``coarse``: the trials still use
    the coarse map.
    """

    pinned: jax.Array
    z: jax.Array
    score: jax.Array
    step: jax.Array
    lam: jax.Array
    halvings: jax.Array
    k: jax.Array
    outputs: object
    stride_status: jax.Array
    jac: jax.Array
    done: jax.Array
    status: jax.Array
    progress: object
    progress_jac: tuple
    coarse: jax.Array


def _is_float(a):
    return jnp.issubdtype(jnp.asarray(a).dtype, jnp.inexact)


def _floats(tree) -> tuple:
    return tuple(a for a in jax.tree.leaves(tree) if _is_float(a))


def _with_floats(tree, values):
    leaves, treedef = jax.tree.flatten(tree)
    it = iter(values)
    return jax.tree.unflatten(treedef, [next(it) if _is_float(a) else a for a in leaves])


def _fresh_progress(model: GaitModel, cols: int):
    """A stride not started, and zero Jacobians (``cols`` columns) of its float leaves."""
    prog = hooks(model).stride_start()
    return prog, tuple(jnp.zeros(jnp.shape(a) + (cols,)) for a in _floats(prog))


def evaluate(model: GaitModel, z, pinned_value, params, *, progress=None, progress_jac=None,
             max_steps=None, phases=None, dt_scale=None, max_time=None):
    """Stride at the unknowns ``z`` and its Jacobian ∂S/∂z, one forward-mode pass.

    **Returns** ``(progress, x⁺, outputs, status, J)``; with ``progress``/``progress_jac`` (a
    paused stride and the Jacobians of its float leaves w.r.t. ``z``) the stride resumes from
    there — each float leaf enters as ``a + J·(v − v)`` (value ``a``, tangent ``J``), so forward
    mode carries the derivatives across the pause exactly — and the progress's Jacobians come
    back as a sixth element.
    """
    resume = progress is not None
    f = _stride_at(model, pinned_value, params, progress, progress_jac, max_steps=max_steps,
                   phases=phases, dt_scale=dt_scale, max_time=max_time)
    jac, (prog, xn, out, st) = jax.jacfwd(f, has_aux=True)(z)
    if resume:
        return prog, xn, out, st, jac[0], jac[1]
    return prog, xn, out, st, jac


def _stride_at(model, pinned_value, params, progress=None, progress_jac=None, **advance):
    """``v ↦ (x⁺ [, progress floats]), (progress, x⁺, outputs, status)``: the stride at the
    unknowns ``v`` (resumed from ``progress`` if given), the function :func:`evaluate`
    differentiates."""
    resume = progress is not None
    if not resume:
        progress = hooks(model).stride_start()

    def f(v):
        prog = progress
        if resume:
            dv = v - lax.stop_gradient(v)
            prog = _with_floats(progress, [a + jnp.tensordot(j, dv, axes=1)
                                           for a, j in zip(_floats(progress), progress_jac)])
        x, prm = unpack(model, v, pinned_value, params)
        prog, (xn, out, st) = hooks(model).advance(x, prm, prog, **advance)
        return ((xn, _floats(prog)) if resume else xn), (prog, xn, out, st)

    return f


def evaluate_shapes(model: GaitModel, z, pinned_value, params):
    """The shapes of :func:`evaluate`'s results (no progress), from the stride's *values*
    alone: ∂S/∂z is ``x⁺``'s shape by ``z``'s.  Tracing the stride without its forward-mode
    Jacobian costs about a third of tracing it with (measured: 1.4 s against 3.6 s for the
    running biped's first trace), and a first solve waits for these shapes before it can
    start compiling anything."""
    _, (prog, xn, out, st) = jax.eval_shape(_stride_at(model, pinned_value, params), z)
    jac = jax.ShapeDtypeStruct(tuple(xn.shape) + tuple(jnp.shape(z)), xn.dtype)
    return prog, xn, out, st, jac


def stride_and_jacobian(model: GaitModel, x, params):
    """``(x⁺, outputs, status, ∇S)`` for one state: the stride and its full Jacobian (n × n)
    in one forward-mode pass (the model's own stride, not the iteration variant)."""
    x = jnp.asarray(x, jnp.float64)

    def f(v):
        xn, out, st = model.stride(v, params)
        return xn, (xn, out, st)

    jac, (xn, out, st) = jax.jacfwd(f, has_aux=True)(x)
    return xn, out, st, jac


def _score(xn, status, x):
    r = xn - x
    bad = is_fatal(status) | ~jnp.all(jnp.isfinite(r))
    return jnp.where(bad, jnp.inf, jnp.max(jnp.abs(r))), r


def newton_init(model: GaitModel, x0, solved0, params) -> NewtonState:
    """Initial :class:`NewtonState` from a guess ``x0`` (its pinned entry is held) and the
    solved parameter's guess ``solved0`` (ignored if the model solves none)."""
    x0 = jnp.asarray(x0, jnp.float64)
    n = model.state_size
    if x0.shape != (n,):
        raise ValueError(f"the guess must have shape ({n},) for {type(model).__name__} "
                         f"(state {', '.join(model.state_names)}), got {x0.shape}")
    it = hooks(model).for_iterations()
    pinned = x0[model.pinned] if model.pinned is not None else jnp.zeros(())
    z0 = pack(model, x0, 0.0 if solved0 is None else solved0)
    shapes = evaluate_shapes(it, z0, pinned, params)
    zeros = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)
    prog, prog_jac = _fresh_progress(it, z0.shape[0])
    return NewtonState(
        pinned=pinned, z=z0, score=jnp.asarray(jnp.inf), step=jnp.zeros(z0.shape[0]),
        lam=jnp.asarray(1.0), halvings=jnp.asarray(0), k=jnp.asarray(0), outputs=zeros[2],
        stride_status=zeros[3].astype(jnp.int32), jac=zeros[4], done=jnp.asarray(False),
        status=jnp.asarray(Status.MAX_ITERATIONS, jnp.int32), progress=prog,
        progress_jac=prog_jac, coarse=jnp.asarray(False))


def newton_step(model: GaitModel, c: NewtonState, params, newton: NewtonOptions = NewtonOptions(),
                max_steps=None, phases=None) -> NewtonState:
    """One trial of the damped Newton iteration (one stride + Jacobian), or with a step budget
    ``max_steps`` (traced) the next ``max_steps`` RK steps of each phase of it.

    The first trial evaluates the guess itself; later ones try ``z + λ·step``.  A trial is
    accepted when it lowers the residual (a failed stride scores +inf and never does); a
    rejected one halves λ.  On a model with a coarse map, a guess whose residual is
    ``newton.coarse_tol`` or more is followed by coarse trials until an accepted one is below
    ``coarse_tol``; that point's best residual is then raised to ``coarse_tol`` (the fine
    map's residual there is of the order of the coarse map's discretisation error) and the
    fine trials go on; only a fine trial can converge.  A lane that is ``done`` is returned
    unchanged, so the step applies to a batch whose lanes finish at different times; a lane
    whose trial has not finished within the budget keeps it in ``progress`` for the next
    call.  ``phases`` (static) restricts the call to those phases of the trial strides.
    """
    it = hooks(model).for_iterations()
    z_try = c.z + c.lam * c.step
    x, _ = unpack(model, z_try, c.pinned, params)
    first = c.k == 0

    def cap(tau):
        t = newton.trial_time_factor * tau + newton.trial_time_margin
        return jnp.where(c.done, 0.0, jnp.where(first | ~jnp.isfinite(t), jnp.inf, t))

    h, h_it = hooks(model), hooks(it)
    durations = h_it.phase_durations(c.outputs)
    max_time = None if durations is None else tuple(cap(d) for d in durations)
    two_stage = h.coarse_dt_scale != 1.0
    coarse = c.coarse & two_stage
    dt_scale = jnp.where(coarse, h.coarse_dt_scale, 1.0) if two_stage else None
    prog, xn, out, st, jac, prog_jac = evaluate(
        it, z_try, c.pinned, params, progress=c.progress, progress_jac=c.progress_jac,
        max_steps=max_steps, phases=phases, dt_scale=dt_scale, max_time=max_time)
    running = (h_it.stage(prog) != len(h_it.phases) + 1) & ~c.done
    score, r = _score(xn, st, x)
    step = solve_small(newton_matrix(model, jac), -r)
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
    fresh, fresh_jac = _fresh_progress(it, c.z.shape[0])
    ended = NewtonState(
        pinned=c.pinned, z=keep(z_try, c.z), score=new_score, step=new_step,
        lam=jnp.where(accept, 1.0, jnp.where(c.done, c.lam, 0.5 * c.lam)),
        halvings=halvings, k=k, outputs=jax.tree.map(keep, out, c.outputs),
        stride_status=keep(st, c.stride_status).astype(jnp.int32), jac=keep(jac, c.jac),
        done=c.done | converged | singular | out_of_iter | failed_start,
        status=jnp.where(c.done, c.status, status).astype(jnp.int32),
        progress=fresh, progress_jac=fresh_jac, coarse=(coarse & ~switch) | poor_guess)
    paused = eqx.tree_at(lambda s: (s.progress, s.progress_jac), c, (prog, prog_jac))
    return jax.tree.map(lambda a, b: jnp.where(running, a, b), paused, ended)


def newton_finish(model: GaitModel, c: NewtonState, params) -> CycleSolution:
    """Turn a finished :class:`NewtonState` into a :class:`CycleSolution`.

    The stride is re-evaluated once at the cycle with the model itself (not its iteration
    variant), forward-mode in the direction of the pinned coordinate: that gives ∇S its
    pinned column (the iterations differentiate only w.r.t. ``z``) and the full outputs (e.g.
    the energy ledger).  Then the model's :meth:`~GaitModel.finish`, the statuses (a failed
    first stride reports that stride's failure; a model flag is attached only to a converged
    cycle) and the eigen-analysis of ∇S.
    """
    x, prm = unpack(model, c.z, c.pinned, params)
    if model.pinned is not None:
        k = model.pinned

        def f(v):
            xn, out, st = model.stride(x.at[k].set(v), prm)
            return xn, (out, st)

        _, col, (out, st) = jax.jvp(f, (x[k],), (jnp.ones_like(x[k]),), has_aux=True)
    else:
        col = None
        if hooks(model).for_iterations() == model:
            out, st = c.outputs, c.stride_status
        else:
            _, out, st = model.stride(x, prm)
    jac, dsds = full_jacobian(model, c.jac, col)
    solved = solved_value(model, c.z)
    status = c.status
    x, solved, status = model.finish(x, solved, out, status)
    # an initial guess whose first stride already fails reports that stride's failure
    status = jnp.where(~jnp.isfinite(c.score),
                       jnp.where(is_fatal(c.stride_status), c.stride_status, Status.NONFINITE),
                       status)
    # a converged cycle with a flagged stride (valid numbers, not physical) takes the flag;
    # a flag is never attached to a cycle that did not converge
    status = jnp.where((status == Status.OK) & is_flag(st), st, status)
    ok_jac = jnp.all(jnp.isfinite(jac)) & jnp.all(jnp.isfinite(dsds))
    m = modes(model, jnp.where(ok_jac, jac, jnp.eye(jac.shape[0])), jnp.where(ok_jac, dsds, 1.0))
    converged = is_converged(status)
    gait = jnp.where(converged, hooks(model).classify(x, solved, out), -1).astype(jnp.int32)
    # only converged elements carry results: a failure's numbers are NaN, its last iterate
    # kept apart (on the finished cycle, outside the Newton loop)
    return mask_failed(CycleSolution(
        state=x, solved=solved, jacobian=jac, dS_dsolved=dsds, stride=out, residual=c.score,
        iterations=c.k, status=status.astype(jnp.int32), modes=m, gait=gait, last_iterate=x,
        last_solved=jnp.asarray(solved, x.dtype)))


def solve_cycle(model: GaitModel, x0, solved0, params,
                newton: NewtonOptions = NewtonOptions(), *, throw: bool = False) -> CycleSolution:
    """Newton solve from one guess for one parameter set, as one ``lax.while_loop`` of
    :func:`newton_step` (jit/vmap-able; the ``"while"`` driver vmaps it).  Under ``vmap`` every
    lane runs until the slowest has converged; the work-queue driver avoids that.
    ``throw``: raise :class:`~jaxgait.SolveError` naming the status in words if the solve did
    not give a clean cycle (``status`` not OK; eager calls only, as ``find_cycle``'s)."""
    c0 = newton_init(model, x0, solved0, params)
    out = lax.while_loop(lambda c: ~c.done, lambda c: newton_step(model, c, params, newton), c0)
    sol = newton_finish(model, out, params)
    check_throw(sol.status, throw, "cycle solve")
    return sol
