"""The work-queue driver: many cycle solves sharing worker threads, for any :class:`GaitModel`.

Every problem's Newton carry (:class:`~jaxgait.gait.NewtonState`) lives in host arrays.  A
worker takes ``lanes`` problems from a pool, advances their Newton trials (strides with
Jacobians) in one ``vmap``ped call of :func:`~jaxgait.gait.newton_step` and puts them back;
finished ones leave the pool and new ones join it, so no lane idles while others converge (a
vmapped ``while_loop`` runs every lane to the slowest one's iteration count).

A ``vmap``ped integration runs until its longest lane ends, so for a model with resumable
phases (:class:`ResumableStride`) each call advances *one phase* of its lanes by a per-lane
step budget (the steps that phase took in the lane's best stride, + 1; doubled each time it
runs out — the stride pauses and resumes exactly) and takes the lanes whose budgets make the
most of the call's steps useful (:func:`_densest`).  Models without phases run whole trials.
XLA releases the GIL, so the threads run on separate cores; the calling thread finishes
solved problems (:func:`~jaxgait.gait.newton_finish`) while they go on.

The pieces: :class:`_Pool` holds the host-side carries and the bookkeeping (``take`` a batch
of lanes, ``put`` the call's carries back, which problems are ``ready`` to finish); a
worker loop (:func:`_work`) calls the compiled step on what the pool gives it; the finisher
(:class:`_Finisher`) runs on the calling thread; :func:`solve_pool` wires them up from
:class:`QueueOptions` and a warm-start policy (:class:`~jaxgait.gait.WarmStart`) and
returns a :class:`QueueResult`.

Measured on the running biped (README, Performance): 10,000 random bipeds 61 s → 27–30 s on
2 cores from the pool, the phase split, the densest-window grouping and the coarse stage.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import threading
import time
from typing import NamedTuple

import equinox as eqx
import jax
import numpy as np

from .. import _deprecate
from .._compile import compiler_options
from .._exported import compile_program, model_key
from .._progress import progress_bar
from .._status import Status
from .._validate import positive_int as _positive_int
from ._model import hooks
from ._newton import CycleSolution, newton_finish, newton_init, newton_step
from ._problem import pack
from ._warm import WARM_TRIALS, WarmStart
#: step budget of a lane's call in a phase: the phase's steps in its best stride so far
#: (less those already taken) + 1, NEW_BUDGET in a first trial, doubled at each further call
#: in the same phase — so a call waits little for a lane whose trial runs longer than the
#: others, and that lane comes back with the long ones
NEW_BUDGET = 8
#: problems in the pool per worker call's worth of lanes
POOL_CALLS = 16


class _Executables:
    """``jit(vmap(·))`` of the Newton pieces, compiled once per (piece, lanes, model, options,
    phase) and shared by the threads of a solve.  Different programs compile at the same time
    in different threads (XLA compiles without the GIL: a solve's first call prefetches its
    programs in parallel, :func:`_prefetch`); a thread that asks for a program another is
    compiling waits for it.  Shared across drivers and calls: one compiled Jacobian per model."""

    def __init__(self):
        self._lock = threading.Lock()
        self._cache = {}

    @staticmethod
    def _key(name, lanes, model, newton, phases, options):
        return (name, lanes, model, newton, phases, tuple(sorted((options or {}).items())))

    def has(self, name, lanes, model, newton, phases=None) -> bool:
        """Whether the program is compiled or being compiled (options as ``get``'s)."""
        key = self._key(name, lanes, model, newton, phases, compiler_options(lanes))
        with self._lock:
            return key in self._cache

    def get(self, name, lanes, model, newton, example, phases=None, on_compile=None,
            solve_lanes=None):
        """``phases``: the step restricted to those phases with a per-lane step budget (a
        third argument); ``None``: whole trials.  ``on_compile(what)``, if given, is called
        (with words) before a compilation, ``on_compile(None)`` after it.  ``solve_lanes``:
        the main lane count of the solve the call belongs to (default ``lanes``), which sets
        the compiler options (:func:`jaxgait._compile.compiler_options`): a solve's small
        calls compile like its main ones, so that which problems fall into them (the pool's
        timing) changes no result, not even by rounding."""
        options = compiler_options(lanes if solve_lanes is None else solve_lanes)
        key = self._key(name, lanes, model, newton, phases, options)
        with self._lock:
            entry = self._cache.get(key)
            mine = entry is None
            if mine:
                entry = self._cache[key] = concurrent.futures.Future()
        if not mine:
            return entry.result()  # compiled, or being compiled by another thread
        try:
            if on_compile is not None:
                what = ("the finishing stage (eigenvalues, outputs)" if name == "finish"
                        else f"the Newton {name}" + (f" ({', '.join(phases)})" if phases
                                                     else ""))
                on_compile(f"compiling {what} …")
            if name == "step" and phases is None:
                fn = lambda c, p: newton_step(model, c, p, newton)  # noqa: E731
            elif name == "step":
                fn = lambda c, p, b: newton_step(model, c, p, newton, b, phases)  # noqa: E731
            else:
                fn = lambda c, p: newton_finish(model, c, p)  # noqa: E731
            program = compile_program(
                jax.vmap(fn), example, options,
                key_parts=("gait.queue", name, lanes, model_key(model), newton, phases))
        except BaseException as e:  # noqa: BLE001 - the next caller tries again
            with self._lock:
                del self._cache[key]
            entry.set_exception(e)
            raise
        entry.set_result(program)
        if on_compile is not None:
            on_compile(None)
        return program


EXECUTABLES = _Executables()


_INIT = {}
_INIT_LOCK = threading.Lock()


def _newton_init_one(model, x0, solved0, params):
    """:func:`newton_init` of one problem, compiled once per model and argument shapes
    (through the store of lowered programs: its trace is a whole stride's)."""
    example = (x0, solved0, params)
    leaves, tdef = jax.tree.flatten(example)
    key = (model, tdef, tuple((np.shape(a), np.result_type(a)) for a in leaves))
    with _INIT_LOCK:
        if key not in _INIT:
            _INIT[key] = compile_program(
                lambda x, s, p: newton_init(model, x, s, p), example, compiler_options(1),
                key_parts=("gait.newton_init", model_key(model)))
    return _INIT[key](*example)


#: lane counts of compiled calls: a batch of ``n`` problems runs in the smallest bucket
#: ``≥ n`` (capped by ``chunk_size``: ``chunk_size=1`` still solves one lane per call), its
#: spare lanes idle, so batches of different sizes share executables — each (piece, lanes)
#: is a compilation of 5–20 s on a 2-core CPU, and a vmapped call of a few lanes costs about
#: as much as one of 8.  A single problem runs in 2 lanes, with the pairs (a batch of 2–4
#: split over two workers), so it has no programs of its own.  (Powers of two, before:
#: batches of 1, 2, 3–4, 5–8 … each compiled their own.)  The queue's small calls use
#: lanes / 8, again a bucket.
LANE_BUCKETS = (2, 8, 64, 512, 4096)


def lane_bucket(n: int, chunk_size: int) -> int:
    """The lanes of a call for ``n`` problems: the smallest of :data:`LANE_BUCKETS` holding
    them (or ``n`` beyond the largest), at most ``chunk_size``, at least 1."""
    b = next((b for b in LANE_BUCKETS if b >= n), n)
    return max(1, min(b, chunk_size))


def _budget(expected, k, pauses):
    """Per-lane step budgets of a call (see ``NEW_BUDGET``); ``pauses``: the lane's calls
    so far in its current phase."""
    b = np.where(k > 0, np.ceil(expected) + 1, NEW_BUDGET) * 2.0 ** np.minimum(pauses, 6)
    return np.clip(b, 1, 1e6).astype(np.int32)


def _densest(cost, size):
    """Indices of ``size`` problems of similar cost: the window of the cost-sorted problems
    in which the most of the call's work is useful (Σ cost / (size × max cost) largest; a
    vmapped loop runs every lane for its costliest lane's steps)."""
    order = np.argsort(cost, kind="stable")
    if len(order) <= size:
        return order
    c = cost[order] + 1.0
    sums = np.convolve(c, np.ones(size), "valid")
    start = int(np.argmax(sums / c[size - 1:]))
    return order[start:start + size]


def _take(leaves, idx):
    return [a[idx] for a in leaves]


class _Marker:
    pass


def _leaf_index(tree, where):
    """Position of the leaf ``where(tree)`` in ``jax.tree.leaves(tree)``."""
    marked = eqx.tree_at(where, tree, replace_fn=lambda _: _Marker())
    leaves = jax.tree.leaves(marked, is_leaf=lambda a: isinstance(a, _Marker))
    return next(i for i, a in enumerate(leaves) if isinstance(a, _Marker))


@dataclasses.dataclass(frozen=True)
class QueueOptions:
    """How :func:`solve_pool` runs (none of it changes a result).

    - ``chunk_size``: the most lanes of a call (a positive integer);
    - ``workers``: worker threads sharing the pool (a positive integer);
    - ``lanes``: the lanes of a full call, or ``None`` (from the batch size, ``workers`` and
      ``chunk_size``: :func:`lane_bucket`); a caller solving batches of many sizes gives one
      value so that every batch runs the same executables (few problems: idle lanes);
    - ``show``: a progress bar, with the words ``desc``.
    """

    chunk_size: int = 64
    workers: int = 2
    lanes: int | None = None
    show: bool = False
    desc: str = "steady cycles"

    def __post_init__(self):
        _positive_int("chunk_size", self.chunk_size)
        _positive_int("workers", self.workers)
        if self.lanes is not None:
            _positive_int("lanes", self.lanes)

    def lanes_for(self, n: int) -> int:
        """The lanes of a full call for a batch of ``n`` problems."""
        if self.lanes is None:
            return lane_bucket(-(-n // self.workers), self.chunk_size)
        return int(self.lanes)


class QueueResult(eqx.Module):
    """What :func:`solve_pool` returns (numpy arrays, leading axis ``n``).

    - ``solution``: the :class:`~jaxgait.gait.CycleSolution`s; the problems never solved
      (interrupted) are NaN with status ``INTERRUPTED``;
    - ``done``: bool, the problems solved (converged or failed);
    - ``warm_started``: bool, the problems that started from a warm start (the caller's
      guess or a neighbour's cycle);
    - ``restarted``: bool, those whose warm start was abandoned and that were solved again
      from their own guess;
    - ``warm_end`` (n, 3): how each abandoned warm start ended — its Newton status, its
      stride's status (−1 both where it had not converged after the policy's ``trials``) —
      and its trials (−1 everywhere for a problem not restarted);
    - ``abandoned_trials``: the Newton trials of abandoned warm starts (included in
      ``solution.iterations`` where :attr:`WarmStart.counts_abandoned`).
    """

    solution: CycleSolution
    done: np.ndarray
    warm_started: np.ndarray
    restarted: np.ndarray
    warm_end: np.ndarray
    abandoned_trials: np.ndarray


class _Batch(NamedTuple):
    """Problems ``idx`` taken for one call of ``size`` lanes, advancing ``phases`` (``None``:
    whole trials) by per-lane step ``budget`` (``None``: whole trials)."""

    idx: np.ndarray
    size: int
    phases: tuple | None
    budget: np.ndarray | None


def _initial_carries(model, x0, solved0, p_leaves, p_def):
    """``(carry, template)``: the problems' Newton carries (a :class:`NewtonState` of host
    arrays, leading axis ``n``) with their guesses packed, and one problem's."""
    n = x0.shape[0]
    one = jax.tree.unflatten(p_def, [a[0] for a in p_leaves])
    template = jax.tree.map(np.asarray, _newton_init_one(model, x0[0], solved0[0], one))
    c_leaves, c_def = jax.tree.flatten(template)
    carry = jax.tree.unflatten(c_def, [np.array(np.broadcast_to(a, (n,) + a.shape))
                                       for a in c_leaves])
    pinned = x0[:, model.pinned] if model.pinned is not None else np.zeros(n)
    z0 = np.array(pack(model, x0, solved0, xp=np))  # a copy: the carry is written in place
    return eqx.tree_at(lambda c: (c.pinned, c.z), carry, (pinned.copy(), z0)), template


def _leaf_positions(it, carry, template, split):
    """Positions in the carry's leaves of the fields the pool reads, and (a list) of the
    phase durations of the best stride (empty if the model reports none)."""
    leaf = {name: _leaf_index(carry, lambda c, a=name: getattr(c, a))
            for name in ("done", "k", "z", "status", "coarse", "stride_status")}
    durations = []
    if it.phase_durations(template.outputs) is not None:
        for i in range(len(it.phases)):
            durations.append(_leaf_index(carry, lambda c, i=i: it.phase_durations(c.outputs)[i]))
    if split:
        leaf["stage"] = _leaf_index(carry, lambda c: it.stage(c.progress))
        leaf["t"] = _leaf_index(carry, lambda c: it.phase_time(c.progress))
    return leaf, durations


class _Pool:
    """The host side of a queue solve: every problem's Newton carry (as the leaves of a
    :class:`NewtonState` of host arrays) and bookkeeping — which problems are in the pool,
    taken by a worker, done, finished; per-problem step-budget pauses; warm starts.  Its
    methods hold its lock; a worker's call itself runs outside it."""

    def __init__(self, model, x0, solved0, params, lanes, workers, warm: WarmStart):
        it = hooks(hooks(model).for_iterations())  # the iteration model's optional members
        n = x0.shape[0]
        self.model, self.it, self.n, self.lanes, self.warm = model, it, n, lanes, warm
        self.n_phases = len(it.phases)
        # calls advance one phase of their lanes' trial strides by a step budget per lane,
        # then the lanes are regrouped; a single lane waits for nobody and runs whole trials
        self.split = lanes > 1 and self.n_phases > 1
        # calls with few problems waiting use a smaller bucket (shared with batches of that
        # size)
        self.small = max(b for b in LANE_BUCKETS if b <= lanes // 8) if lanes >= 64 else lanes
        p_leaves, self.p_def = jax.tree.flatten(jax.tree.map(np.asarray, params))
        self.p_leaves = [np.broadcast_to(a, (n,) + a.shape[1:]) for a in p_leaves]
        carry, template = _initial_carries(model, x0, solved0, self.p_leaves, self.p_def)
        self.c_def = jax.tree.structure(carry)
        self.leaf, self.durations = _leaf_positions(it, carry, template, self.split)
        pinned = np.asarray(carry.pinned)
        self.carry = jax.tree.leaves(carry)
        self.cold = [a.copy() for a in self.carry]
        self.pauses = np.zeros(n, np.int32)
        self.warm_now = np.zeros(n, bool)  # running from a warm start now
        self.warm_started = np.zeros(n, bool)
        self.spent = np.zeros(n, np.int64)  # trials of warm starts abandoned
        self.restarted = np.zeros(n, bool)
        self.warm_end = np.full((n, 3), -1, np.int64)
        self.usable = warm.usable_codes()
        first = warm.first_guess(model)
        if first is not None:
            use, zw = first
            self.carry[self.leaf["z"]][use] = zw
            self.warm_now[use] = self.warm_started[use] = True
        self.converged = np.zeros(n, bool)
        self.features = warm.features(self.p_leaves, pinned) if warm.neighbours else None
        self.dts = it.phase_dt()
        self.scale_coarse = hooks(model).coarse_dt_scale
        self.done = np.zeros(n, bool)
        self.taken = np.zeros(n, bool)
        self.in_pool = np.zeros(n, bool)
        self.finished = np.zeros(n, bool)
        self.next_new = 0
        # a large pool lets a worker find problems of similar cost (10,000 random running
        # bipeds on 2 cores: 72 s with 4× the lanes of all workers, 63 s with 16×, 61 s with
        # all at once), while problems still finish throughout (progress, interruption, warm
        # starts)
        self.pool_size = min(n, POOL_CALLS * workers * lanes)
        self.lock = threading.Lock()

    def _expected_steps(self, idx):
        """Steps left in the current phase of the trial stride (the whole stride when calls
        run whole trials), if it is like the best stride so far (0 before the first trial)."""
        carry, leaf = self.carry, self.leaf
        k = carry[leaf["k"]][idx]
        if not self.durations or not self.dts:
            return np.zeros(len(idx))
        scale = np.where(carry[leaf["coarse"]][idx], self.scale_coarse, 1.0)
        steps = [np.ceil(carry[d][idx] / (h * scale)) for d, h in zip(self.durations, self.dts)]
        if self.split:
            stage, t = carry[leaf["stage"]][idx], carry[leaf["t"]][idx]
            est = steps[0]
            for i in range(self.n_phases):
                left = steps[i] - t / (self.dts[i] * scale)
                est = np.where(stage == i + 1, left, est)
        else:
            est = sum(steps)
        return np.where((k > 0) & np.isfinite(est), np.maximum(est, 0.0), 0.0)

    def _join(self):
        """New problems into the pool while it has room (warm-started from their nearest
        converged neighbours where the policy says so)."""
        room = self.pool_size - int(self.in_pool.sum())
        if room > 0 and self.next_new < self.n:
            new = np.arange(self.next_new, min(self.n, self.next_new + room))
            self.in_pool[new] = True
            self.next_new = new[-1] + 1
            if self.warm.neighbours and self.converged.any():
                z = self.carry[self.leaf["z"]]
                z[new] = z[self.warm.nearest(self.features, new, np.nonzero(self.converged)[0])]
                self.warm_now[new] = self.warm_started[new] = True

    def take(self) -> _Batch | None:
        """A batch of problems for one call (``None``: none is free): of one phase, the one
        most problems wait for, and of similar cost (:func:`_densest`)."""
        carry, leaf = self.carry, self.leaf
        with self.lock:
            self._join()
            free = np.nonzero(self.in_pool & ~self.taken)[0]
            if len(free) == 0:
                return None
            phases = None
            if self.split:
                # one phase per call, the one with the most problems waiting for it
                ph = np.maximum(carry[leaf["stage"]][free], 1) - 1
                counts = np.bincount(ph, minlength=self.n_phases)
                which = int(np.argmax(counts))
                phases = (self.it.phases[which],)
                free = free[ph == which]
            size = self.lanes if len(free) > self.small else self.small
            # problems of similar cost travel together
            cost = self._expected_steps(free)
            budget = None
            if self.split:
                cost = budget = _budget(cost, carry[leaf["k"]][free], self.pauses[free])
            order = _densest(cost, size)
            idx = free[order]
            self.taken[idx] = True
            return _Batch(idx, size, phases, None if budget is None else budget[order])

    def arguments(self, batch: _Batch):
        """The call's arguments: carries and parameters padded to ``batch.size`` lanes (idle
        lanes: copies of the first, marked done so that they take no steps), and the step
        budgets when calls advance one phase."""
        idx, size = batch.idx, batch.size
        pad = np.concatenate([idx, np.full(size - len(idx), idx[0])])
        c_in = _take(self.carry, pad)
        if len(idx) < size:
            c_in[self.leaf["done"]][len(idx):] = True  # idle lanes take no steps
        args = (jax.tree.unflatten(self.c_def, c_in),
                jax.tree.unflatten(self.p_def, _take(self.p_leaves, pad)))
        if self.split:
            args += (np.concatenate([batch.budget, np.zeros(size - len(idx), np.int32)]),)
        return args

    def put(self, batch: _Batch, out):
        """Put a call's carries (leaves ``out``, ``len(batch.idx)`` lanes) back: count the
        pauses, abandon the warm starts the policy gives up on, mark the problems done."""
        carry, leaf, idx = self.carry, self.leaf, batch.idx
        with self.lock:
            if self.split:
                stage_before = carry[leaf["stage"]][idx].copy()
            for a, b in zip(carry, out):
                a[idx] = b
            if self.split:
                same = carry[leaf["stage"]][idx] == np.where(stage_before == 0, 1, stage_before)
                self.pauses[idx] = np.where(same, self.pauses[idx] + 1, 0)
            d = carry[leaf["done"]][idx]
            ok = (d & (carry[leaf["status"]][idx] == Status.OK)
                  & np.isin(carry[leaf["stride_status"]][idx], self.usable))
            restart, give_up = self.warm.abandon(idx, self.warm_now[idx], d, ok,
                                                 carry[leaf["k"]][idx])
            carry[leaf["done"]][idx[give_up]] = True
            self._restart(idx, restart, d)
            fin = (d & ~restart) | give_up
            self.converged[idx[fin & ok]] = True
            self.done[idx[fin]] = True
            self.in_pool[idx[fin]] = False
            self.taken[idx] = False

    def _restart(self, idx, restart, d):
        """Problems ``idx[restart]`` start afresh from their own guesses (their warm starts'
        ends recorded)."""
        carry, leaf = self.carry, self.leaf
        again = idx[restart]
        self.spent[again] += carry[leaf["k"]][again]
        self.restarted[again] = True
        fail = idx[restart & d]
        self.warm_end[fail, 0] = carry[leaf["status"]][fail]
        self.warm_end[fail, 1] = carry[leaf["stride_status"]][fail]
        self.warm_end[again, 2] = carry[leaf["k"]][again]
        for a, b in zip(carry, self.cold):
            a[again] = b[again]
        self.warm_now[again] = False

    def exhausted(self) -> bool:
        """No problem is left in the pool or waiting to join it."""
        with self.lock:
            return not self.in_pool.any() and self.next_new >= self.n

    def ready(self, at_least: int):
        """Up to ``lanes`` problems done and not yet finished, with their carries' leaves,
        marked finished; ``None`` if fewer than ``at_least`` are ready."""
        with self.lock:
            ready = np.nonzero(self.done & ~self.finished)[0][:self.lanes]
            if len(ready) < at_least:
                return None
            self.finished[ready] = True
            return ready, _take(self.carry, ready)

    def result(self, finisher) -> QueueResult:
        """The pool's :class:`QueueResult` from the finished parts of ``finisher``."""
        out = finisher.result(self.done, self.carry)
        if self.warm.counts_abandoned:
            its = np.asarray(out.iterations)
            out = eqx.tree_at(lambda c: c.iterations, out,
                              (its + self.spent).astype(its.dtype))
        return QueueResult(solution=out, done=self.done, warm_started=self.warm_started,
                           restarted=self.restarted, warm_end=self.warm_end,
                           abandoned_trials=self.spent)


def _work(pool: _Pool, newton, stop, errors, say):
    """A worker thread: take a batch, advance it one call of the Newton step, put it back,
    until the pool is exhausted or ``stop`` is set (an error is kept in ``errors``)."""
    try:
        while not stop.is_set():
            batch = pool.take()
            if batch is None:
                if pool.exhausted():
                    return
                time.sleep(0.002)  # the other worker holds the rest
                continue
            args = pool.arguments(batch)
            step = EXECUTABLES.get("step", batch.size, pool.model, newton, args, batch.phases,
                                   on_compile=say, solve_lanes=pool.lanes)
            m = len(batch.idx)
            pool.put(batch, [np.asarray(b)[:m] for b in jax.tree.leaves(step(*args))])
    except BaseException as e:  # noqa: BLE001 - re-raised in the calling thread
        errors.append(e)
        stop.set()


def _finish_some(pool: _Pool, finisher, at_least, bar, say) -> bool:
    """Finish a call's worth of solved problems if at least ``at_least`` are ready."""
    got = pool.ready(at_least)
    if got is None:
        return False
    finisher.run(*got, on_compile=say)
    bar.set_postfix_str(f"finished {int(pool.finished.sum())}/{pool.n}")
    return True


def _drive(pool: _Pool, finisher, threads, stop, bar, say, desc):
    """Run the workers to the end while the calling thread finishes solved problems (a full
    call's worth at a time); Ctrl-C stops after the calls in progress."""
    try:
        for t in threads:
            t.start()
        shown = 0
        while any(t.is_alive() for t in threads):
            if not _finish_some(pool, finisher, pool.lanes, bar, say):
                for t in threads:
                    t.join(0.05)
            now = int(pool.done.sum())
            if now > shown:
                bar.update(now - shown)
                shown = now
        bar.set_description(f"{desc} (finishing)")
        while _finish_some(pool, finisher, 1, bar, say):
            pass
    except KeyboardInterrupt:
        stop.set()
        for t in threads:
            t.join()
        while _finish_some(pool, finisher, 1, bar, say):
            pass
    finally:
        bar.close()


def _prefetch(pool: _Pool, finisher, newton, say):
    """Start compiling (or loading) the programs of the solve's full calls that are not yet
    compiled — the Newton step of each phase (or of whole trials) and the finishing stage —
    each in a thread of its own, so that they compile side by side instead of one after the
    other as the first calls reach them (a first solve of one biped on 2 cores: the three
    programs' compile times add up otherwise).  A failure surfaces in the call that needs
    the program.  **Returns** the threads (started, daemons)."""
    lanes, model, one = pool.lanes, pool.model, np.zeros(1, int)
    wanted = []
    for phases in ([(ph,) for ph in pool.it.phases] if pool.split else [None]):
        if not EXECUTABLES.has("step", lanes, model, newton, phases):
            budget = None if phases is None else np.zeros(1, np.int32)
            args = pool.arguments(_Batch(one, lanes, phases, budget))
            wanted.append(("step", newton, args, phases))
    if not EXECUTABLES.has("finish", lanes, model, None):
        wanted.append(("finish", None, finisher.example(pool.carry), None))

    def fetch(name, nw, args, phases):
        try:
            EXECUTABLES.get(name, lanes, model, nw, args, phases, on_compile=say)
        except BaseException:  # noqa: BLE001 - raised again where the program is needed
            pass

    threads = [threading.Thread(target=fetch, args=w, daemon=True,
                                name=f"jaxgait-compile-{w[0]}") for w in wanted]
    for t in threads:
        t.start()
    return threads


def solve_pool(model, x0, solved0, params, newton, options: QueueOptions = QueueOptions(),
               warm: WarmStart | None = None) -> QueueResult:
    """Solve ``n`` cycles (guesses ``x0`` (n, size), ``solved0`` (n,), batched ``params``)
    with ``options.workers`` threads sharing one pool of unsolved problems (module
    docstring), warm-started as ``warm`` (:class:`WarmStart`; default none) says: a warm
    start that fails, or has not converged after ``warm.trials`` trials, is solved again
    from ``x0``, ``solved0`` in the same pool.  Ctrl-C stops after the calls in progress.
    **Returns** :class:`QueueResult` (numpy arrays; the unsolved elements NaN with status
    ``INTERRUPTED``)."""
    warm = WarmStart() if warm is None else warm
    n = x0.shape[0]
    pool = _Pool(model, x0, solved0, params, options.lanes_for(n), options.workers, warm)
    stop, errors = threading.Event(), []
    bar = progress_bar(None, desc=options.desc, unit="cycle", disable=not options.show, total=n)

    def say(words):  # a first call's compilation takes 10–90 s: the bar says so
        bar.set_postfix_str(words or "")

    threads = [threading.Thread(target=_work, args=(pool, newton, stop, errors, say),
                                daemon=True) for _ in range(options.workers)]
    finisher = _Finisher(model, n, pool.c_def, pool.p_leaves, pool.p_def, pool.lanes)
    _prefetch(pool, finisher, newton, say)
    _drive(pool, finisher, threads, stop, bar, say, options.desc)
    if errors:
        raise errors[0]
    return pool.result(finisher)


def solve_queue(model, x0, solved0, params, newton, *, chunk_size=64, workers=2, show=False,
                warm_start=False, desc="steady cycles", lanes=None, warm_guess=None,
                warm_trials=WARM_TRIALS, info=None, no_retry=None):
    """Deprecated (one release): :func:`solve_pool` with :class:`QueueOptions` and a
    :class:`WarmStart` (``warm_start`` → ``neighbours``, ``warm_guess`` → ``guess``,
    ``warm_trials`` → ``trials``); ``info`` (a dict) receives ``restarted`` and
    ``warm_end`` when ``warm_guess`` is given.  **Returns** ``(CycleSolution, done)``."""
    _deprecate.warn("jaxgait.gait.solve_queue", "jaxgait.gait.solve_pool")
    res = solve_pool(model, x0, solved0, params, newton,
                     QueueOptions(chunk_size=chunk_size, workers=workers, lanes=lanes,
                                  show=show, desc=desc),
                     WarmStart(guess=warm_guess, neighbours=warm_start, trials=warm_trials,
                               no_retry=no_retry))
    if warm_guess is not None and info is not None:
        info["restarted"] = res.restarted
        info["warm_end"] = res.warm_end
    return res.solution, res.done


class _Finisher:
    """:func:`newton_finish` over solved lanes, ``lanes`` at a time, as they come (the main
    thread runs it while the workers go on stepping); lanes never solved (interrupted) are
    NaN with status ``INTERRUPTED``.  One finishing call at a time: two threads running this
    executable at once (it holds the LAPACK eigen-decomposition) deadlocked XLA:CPU once."""

    def __init__(self, model, n, c_def, p_leaves, p_def, lanes):
        self.model, self.n, self.c_def, self.p_leaves, self.p_def = model, n, c_def, p_leaves, p_def
        self.lanes = lanes
        self.parts = []

    def _arguments(self, idx, c_leaves):
        """The finishing call's arguments for problems ``idx`` with carries ``c_leaves``,
        padded to ``lanes`` (copies of the first)."""
        pad = np.concatenate([np.arange(len(idx)), np.zeros(self.lanes - len(idx), int)])
        return (jax.tree.unflatten(self.c_def, _take(c_leaves, pad)),
                jax.tree.unflatten(self.p_def, _take(self.p_leaves, idx[pad])))

    def example(self, carry):
        """Arguments of the finishing call's shapes (problem 0's carry ``carry``)."""
        return self._arguments(np.zeros(1, int), _take(carry, np.zeros(1, int)))

    def run(self, idx, c_leaves, on_compile=None):
        """Finish problems ``idx`` whose Newton carries (leaves) are ``c_leaves``."""
        c_tree, p_tree = self._arguments(idx, c_leaves)
        fin = EXECUTABLES.get("finish", self.lanes, self.model, None, (c_tree, p_tree),
                              on_compile=on_compile)
        self.parts.append((idx, jax.tree.map(lambda a: np.asarray(a)[: len(idx)],
                                             fin(c_tree, p_tree))))

    def result(self, done, template):
        n = self.n
        if not self.parts:  # nothing solved: shapes from one lane
            shape = jax.eval_shape(
                lambda c, p: newton_finish(self.model, c, p),
                jax.tree.unflatten(self.c_def, [a[0] for a in template]),
                jax.tree.unflatten(self.p_def, [a[0] for a in self.p_leaves]))
            out = jax.tree.map(lambda s: np.zeros((n,) + s.shape, s.dtype), shape)
        else:
            out = jax.tree.map(lambda a: np.zeros((n,) + a.shape[1:], a.dtype),
                               self.parts[0][1])
        o_leaves, o_def = jax.tree.flatten(out)
        for idx, part in self.parts:
            for a, b in zip(o_leaves, jax.tree.leaves(part)):
                a[idx] = b
        missing = ~done
        if missing.any():
            for a in o_leaves:
                a[missing] = np.nan if a.dtype.kind in "fc" else 0
        out = jax.tree.unflatten(o_def, o_leaves)
        if missing.any():
            status, gait = np.array(out.status), np.array(out.gait)
            status[missing] = int(Status.INTERRUPTED)
            gait[missing] = -1  # no cycle, no gait label
            out = eqx.tree_at(lambda s: (s.status, s.gait), out, (status, gait))
        return out
