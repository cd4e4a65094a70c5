"""Many branches at once on a work pool of Newton iterations, each branch adapting on its own."""
from __future__ import annotations

import dataclasses
import threading
from typing import Callable

import jax
import numpy as np

from . import _checks
from ._branch import Branch
from ._events import as_test_functions
from ._options import ContinuationOptions, resolve
from ._palc import Problem, Tracer, corrector, start_inputs, to_host, validate
from ._pool import FirstCalls, Pool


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
    workers: int | None = None,
    **deprecated,
) -> list[Branch]:
    """Trace ``B`` branches together on a work pool of Newton iterations.

    Each branch's current corrector problem (its start, then its next step) is a lane of a
    pool; every round runs one bordered Newton iteration on all active lanes in one
    ``vmap``-ped call (packed into a few lane counts, ``8, 64, 512, …`` capped at ``B`` — at
    the largest group's size with `workers` — so that the compiled programs are few and a
    small remainder runs a small program).  A lane whose
    Newton stops — by the one-branch corrector's rules: converged, not finite, or
    ``max_newton`` iterations — is finished (tangent, extras, test values) and handed to its
    branch, whose next proposal joins the pool at once; a finished branch leaves.  So no branch
    waits for another's Newton count or length.  Every branch keeps its own step length and
    stops on its own, taking exactly the decisions :func:`trace` would take, so the results
    agree with one-at-a-time tracing to rounding (vmapped and unbatched linear algebra differ
    in the last bits).  Special-point location and the final bound point use the unbatched
    corrector.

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
    - `callback`: ``callback(list_of_branches_so_far)`` (all ``B``) after each round of the
      pool in which a step was accepted, once every start has been corrected (called by the
      calling thread).
    - `workers`: threads, each driving the pool of one group of branches (branch ``i`` in
      group ``i % workers``; XLA releases the GIL, so on a CPU the groups' calls run on
      separate cores); an integer ``>= 1`` (at most ``B`` used), default ``None``: 2 where
      ``B >= 16`` and the machine has 2 cores, else 1.  The results do not depend on the
      threads' timing (a group's rounds depend only on its branches), but do depend on the
      grouping to rounding, as on the lane counts.
    - the other arguments are as in :func:`trace` (`status_fn` and `regime_fn` are called per
      branch).

    **Returns:** list of ``B`` :class:`Branch`.  A branch whose start cannot be corrected gets a
    single uncorrected point and ``stop_reason = "initial_correction_failed"`` (no exception).
    Ctrl-C returns the branches so far, the unfinished ones with ``stop_reason =
    "interrupted"`` (a start not yet corrected then keeps its single uncorrected point).
    """
    options = resolve(options, deprecated, "trace_batch")
    args = tuple(args)
    settings, starts, bargs = _inputs(f, u0s, p0s, p_min, p_max, direction, q, args, options,
                                      status_fn, callback, regime_fn)
    problem = Problem(f, extras_fn, as_test_functions(test_functions), int(options.max_newton))
    run = _Run(problem, np.float64(settings[0].newton_tol), settings, starts, bargs, args,
               status_fn, regime_fn, callback, _checks.workers(workers, len(starts)))
    bar = _branches_bar(len(starts)) if options.progress else None
    try:
        run.run(bar)
    except KeyboardInterrupt:
        run.interrupt()
    finally:
        if bar is not None:
            bar.close()
    return run.branches()


def _branches_bar(total: int):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="branches finished", unit="branch")


def _inputs(f, u0s, p0s, p_min, p_max, direction, q, args, options, status_fn, callback,
            regime_fn):
    """Checked inputs: **returns** ``(settings, starts, bargs)`` — per branch its
    :class:`Settings` and start corrector inputs, and the batched arguments ``(q,)`` or ``()``."""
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
    settings, starts = [], []
    for i in range(nb):
        u0, p0, st, d = validate(
            f, u0s[i], p0s[i], _row(bargs, i) + args, options=options, p_min=p_mins[i],
            p_max=p_maxs[i], direction=_checks.direction(dirs[i].item(), f"direction[{i}]"),
            status_fn=status_fn, callback=callback, u0_name=f"u0s[{i}]", p0_name=f"p0s[{i}]",
        )
        settings.append(st)
        starts.append(start_inputs(u0, p0, d))
    if regime_fn is not None and not callable(regime_fn):
        raise ValueError(f"regime_fn must be callable regime_fn(u, p, extras), got {regime_fn!r}")
    return settings, starts, bargs


def _row(bargs: tuple, i: int) -> tuple:
    return tuple(jax.tree_util.tree_map(lambda a: a[i], bargs))


class _Run:
    """The branches of one ``trace_batch`` call around its pools: each branch's start and then
    its steps join its group's :class:`Pool`; a finished corrector goes to the branch's
    :class:`Tracer` (exactly :func:`trace`'s decisions), whose next proposal joins at once.

    The branches are split into ``workers`` interleaved groups (branch ``i`` in group ``i %
    workers``), each group's pool driven by its own thread (the first by the calling thread:
    XLA releases the GIL, so the groups' calls run on separate cores).  A group's rounds
    depend only on its own branches, so the results do not depend on the threads' timing.
    The callback, the progress bar and Ctrl-C are the calling thread's."""

    def __init__(self, problem, tol, settings, starts, bargs, args, status_fn, regime_fn,
                 callback, workers: int = 1):
        self.step_1, self.tol = corrector(problem, False), tol
        self.settings, self.starts, self.bargs, self.args = settings, starts, bargs, args
        self.tests, self.status_fn, self.regime_fn = problem.tests, status_fn, regime_fn
        self.callback = callback
        self.groups = [list(range(w, len(starts), workers)) for w in range(workers)]
        first = FirstCalls()
        cap = len(self.groups[0])  # the largest group: the groups' calls share lane counts
        self.pools = [Pool(problem, tol, bargs, args, cap, first) for _ in self.groups]
        self.tracers: list[Tracer | None] = [None] * len(starts)
        self.ended: dict[int, Branch] = {}  # branches with no tracer: failed or cut starts
        self.report = False  # a step accepted since the last callback
        self.lock = threading.Lock()  # the bar and `report`, shared by the threads
        self.stopping = False  # set by the calling thread: the workers stop after a round
        self.errors: list[BaseException] = []

    @property
    def pool(self) -> Pool:
        """The first group's pool (the only one with ``workers = 1``)."""
        return self.pools[0]

    def run(self, bar=None) -> None:
        for pool, group in zip(self.pools, self.groups):
            for i in group:
                pool.add(i, *self.starts[i], use_svd=True)
        threads = [threading.Thread(target=self._worker, args=(pool, bar), daemon=True)
                   for pool in self.pools[1:]]
        for t in threads:
            t.start()
        try:
            self._drain(self.pools[0], bar, main=True)
            while any(t.is_alive() for t in threads):
                for t in threads:
                    t.join(timeout=0.05)
                self._report()
            if self.errors:
                raise self.errors[0]
            self._report()
        finally:
            self.stopping = True
            for t in threads:
                t.join()

    def _worker(self, pool: Pool, bar) -> None:
        try:
            self._drain(pool, bar, main=False)
        except BaseException as exc:  # noqa: BLE001 - re-raised by the calling thread
            self.errors.append(exc)

    def _drain(self, pool: Pool, bar, main: bool) -> None:
        """Rounds of `pool` until its lanes are done (or the calling thread stops them)."""
        while pool.lanes and not self.stopping and not self.errors:
            accepted = False
            for i, out in pool.round():
                if self.tracers[i] is None:
                    self._start(i, out)
                else:
                    accepted |= self.tracers[i].consume(out)
                tr = self.tracers[i]
                if tr is not None and not tr.done:
                    pool.add(i, *tr.proposal(), use_svd=False)
                elif bar is not None:
                    with self.lock:
                        bar.update(1)
            with self.lock:
                self.report |= accepted
            if main:
                self._report()

    def _report(self) -> None:
        """The callback (calling thread only), after a step accepted since the last one."""
        if self.callback is None or not self.report or not self._started():
            return
        with self.lock:
            self.report = False
        self.callback(self.branches())

    def _started(self) -> bool:
        return all(tr is not None or i in self.ended for i, tr in enumerate(self.tracers))

    def _start(self, i: int, out: dict) -> None:
        if not bool(out["converged"]):
            self.ended[i] = _failed_branch(self.starts[i][0], float(out["residual"]))
            return

        def point_fn(x0, c, b, t_ref, _i=i):
            return to_host(self.step_1(x0, c, b, t_ref, self.tol, _row(self.bargs, _i),
                                       self.args))

        tr = Tracer(out, self.settings[i], self.tests, point_fn, self.status_fn, self.regime_fn)
        if not tr._ok(out):
            tr.stop("left_domain", "status_fn rejects the corrected start point")
        self.tracers[i] = tr

    def interrupt(self) -> None:
        """Ctrl-C: every unfinished branch stops with ``"interrupted"`` (its points so far; a
        start not yet corrected keeps its uncorrected guess, as a failed start)."""
        for i, tr in enumerate(self.tracers):
            if tr is not None and not tr.done:
                tr.stop("interrupted", "interrupted by KeyboardInterrupt")
            elif tr is None and i not in self.ended:
                br = _failed_branch(self.starts[i][0], float("nan"))
                self.ended[i] = dataclasses.replace(
                    br, stop_reason="interrupted",
                    message="interrupted by KeyboardInterrupt before the start point was "
                            "corrected; the point stored is the uncorrected guess")

    def branches(self) -> list[Branch]:
        """The branches so far (every start corrected, failed or interrupted)."""
        return [self.ended[i] if tr is None else tr.branch() for i, tr in enumerate(self.tracers)]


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
