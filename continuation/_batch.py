"""Many branches at once: one vmapped corrector call per sweep, each branch adapting on its own."""
from __future__ import annotations

from typing import Callable

import jax
import numpy as np

from . import _checks
from ._branch import Branch
from ._events import as_test_functions
from ._options import ContinuationOptions, resolve
from ._palc import Problem, Tracer, corrector, index_out, start_inputs, to_host, validate


def trace_batch(
    f: Callable,
    u0s,
    p0s,
    *,
    p_min,
    p_max,
    direction=1,
    options: ContinuationOptions | None = None,
    extras_fn: Callable | None = None,
    test_functions: dict | None = None,
    status_fn: Callable | None = None,
    callback: Callable | None = None,
    q=None,
    args: tuple = (),
    regime_fn: Callable | None = None,
    **deprecated,
) -> list[Branch]:
    """Trace ``B`` branches together with the corrector ``vmap``-ped over branches.

    Every branch keeps its own step length and stops on its own; finished branches are masked
    (their last state is carried along and their outputs ignored).  Each branch takes exactly
    the decisions :func:`trace` would take, so the results agree with one-at-a-time tracing to
    rounding.  Special-point location and the final bound point use the unbatched corrector.

    **Arguments:**

    - `f`: ``f(u, p, *args)`` or, with `q`, ``f(u, p, q_b, *args)``.
    - `u0s`: start states, shape ``(B, n)``; `p0s`: start parameters, shape ``(B,)``.
    - `q`: optional secondary parameter batch (pytree with leading axis ``B``); branch ``b``
      uses ``q_b``, which is also passed to `extras_fn` and the test functions after ``p``/
      ``extras``.
    - `p_min`, `p_max`, `direction`: scalars or shape ``(B,)``.
    - `options`: a :class:`ContinuationOptions`, shared by every branch (its fields given as
      keywords still work for one release, with a ``DeprecationWarning``, as in
      :func:`trace`); ``options.progress`` counts the branches finished.
    - `callback`: ``callback(list_of_branches_so_far)`` after each sweep that accepted a step.
    - the other arguments are as in :func:`trace` (`status_fn` and `regime_fn` are called per
      branch).

    **Returns:** list of ``B`` :class:`Branch`.  A branch whose start cannot be corrected gets a
    single uncorrected point and ``stop_reason = "initial_correction_failed"`` (no exception).
    """
    options = resolve(options, deprecated, "trace_batch")
    args = tuple(args)
    u0s = np.asarray(u0s, dtype=np.float64)
    if u0s.ndim != 2 or u0s.shape[0] < 1:
        raise ValueError(f"u0s must have shape (B, n) with B >= 1, got {u0s.shape}")
    nb = u0s.shape[0]
    p0s = np.asarray(p0s, dtype=np.float64)
    if p0s.shape != (nb,):
        raise ValueError(f"p0s must have shape (B,) = ({nb},), got {p0s.shape}")
    p_mins = np.broadcast_to(np.asarray(p_min, dtype=np.float64), (nb,))
    p_maxs = np.broadcast_to(np.asarray(p_max, dtype=np.float64), (nb,))
    dirs = np.broadcast_to(np.asarray(direction), (nb,))
    if q is not None:
        leaves = jax.tree_util.tree_leaves(q)
        if not leaves or any(np.shape(leaf)[:1] != (nb,) for leaf in leaves):
            raise ValueError(f"q must be a pytree of arrays with leading axis B = {nb}")
        bargs = (jax.tree_util.tree_map(np.asarray, q),)
    else:
        bargs = ()

    def bargs_of(i):
        return tuple(jax.tree_util.tree_map(lambda a: a[i], bargs))

    settings, starts = [], []
    for i in range(nb):
        u0, p0, st, d = validate(
            f, u0s[i], p0s[i], bargs_of(i) + args, options=options, p_min=p_mins[i],
            p_max=p_maxs[i], direction=_checks.direction(dirs[i].item(), f"direction[{i}]"),
            status_fn=status_fn, callback=callback, u0_name=f"u0s[{i}]", p0_name=f"p0s[{i}]",
        )
        settings.append(st)
        starts.append(start_inputs(u0, p0, d))

    problem = Problem(f, extras_fn, as_test_functions(test_functions), int(options.max_newton))
    tol = np.float64(settings[0].newton_tol)
    start_b = corrector(problem, True, True)
    step_b = corrector(problem, False, True)
    step_1 = corrector(problem, False)

    def stack(rows):
        return tuple(np.stack([np.asarray(r[k]) for r in rows]) for k in range(4))

    first = to_host(start_b(*stack(starts), tol, bargs, args))
    tracers: list[Tracer | None] = []
    failed: dict[int, Branch] = {}
    for i in range(nb):
        out = index_out(first, i)
        if not bool(out["converged"]):
            failed[i] = _failed_branch(starts[i][0], float(out["residual"]))
            tracers.append(None)
            continue

        def point_fn(x0, c, b, t_ref, _i=i):
            return to_host(step_1(x0, c, b, t_ref, tol, bargs_of(_i), args))

        tr = Tracer(out, settings[i], problem.tests, point_fn, status_fn, regime_fn)
        if not tr._ok(out):
            tr.stop("left_domain", "status_fn rejects the corrected start point")
        tracers.append(tr)

    bar = None
    if options.progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=nb, desc="branches finished", unit="branch")
    try:
        proposals = [tr.proposal() if tr is not None else starts[i] for i, tr in enumerate(tracers)]
        while any(tr is not None and not tr.done for tr in tracers):
            out_b = to_host(step_b(*stack(proposals), tol, bargs, args))
            any_accepted = False
            for i, tr in enumerate(tracers):
                if tr is None or tr.done:
                    continue
                any_accepted |= tr.consume(index_out(out_b, i))
                if tr.done:
                    if bar is not None:
                        bar.update(1)
                else:
                    proposals[i] = tr.proposal()
            if callback is not None and any_accepted:
                callback(_collect(tracers, failed))
    except KeyboardInterrupt:
        for tr in tracers:
            if tr is not None and not tr.done:
                tr.stop("interrupted", "interrupted by KeyboardInterrupt")
    finally:
        if bar is not None:
            bar.close()
    return _collect(tracers, failed)


def _collect(tracers, failed) -> list[Branch]:
    return [failed[i] if tr is None else tr.branch() for i, tr in enumerate(tracers)]


def _failed_branch(x0: np.ndarray, residual: float) -> Branch:
    n1 = x0.shape[0]
    return Branch(
        u=x0[None, :-1].copy(),
        p=x0[None, -1:].copy(),
        tangents=np.full((1, n1), np.nan),
        ds=np.zeros(1),
        newton_iterations=np.zeros(1, dtype=np.int64),
        extras=None,
        test_values={},
        special_points=[],
        stop_reason="initial_correction_failed",
        message=f"could not correct the start point at p0={float(x0[-1])!r} "
        f"(last residual {residual!r}); the point stored is the uncorrected guess",
    )
