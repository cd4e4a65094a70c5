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

Measured on the running biped (README, Performance): 10,000 random bipeds 61 s → 27–30 s on
2 cores from the pool, the phase split, the densest-window grouping and the coarse stage.
"""
from __future__ import annotations

import functools
import threading
import time

import equinox as eqx
import jax
import numpy as np

from .._compile import compiler_options
from .._compile import jit as _jit
from .._exported import compile_program, model_key
from .._progress import progress_bar
from .._status import Status, codes_of_kind
from ._model import hooks
from ._newton import newton_finish, newton_init, newton_step
from ._problem import pack

#: Newton trials a warm start (from a converged neighbour's cycle) gets before the set is
#: solved again from its own guess; warm starts that work converge in 3–5.
WARM_TRIALS = 6
#: step budget of a lane's call in a phase: the phase's steps in its best stride so far
#: (less those already taken) + 1, NEW_BUDGET in a first trial, doubled at each further call
#: in the same phase — so a call waits little for a lane whose trial runs longer than the
#: others, and that lane comes back with the long ones
NEW_BUDGET = 8
#: problems in the pool per worker call's worth of lanes
POOL_CALLS = 16


class _Executables:
    """``jit(vmap(·))`` of the Newton pieces, compiled once per (piece, lanes, model, options,
    phase) and shared by the worker threads (a lock keeps two threads from compiling the same
    one).  Shared across drivers and calls: one compiled Jacobian per model."""

    def __init__(self):
        self._lock = threading.Lock()
        self._cache = {}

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
        key = (name, lanes, model, newton, phases, tuple(sorted((options or {}).items())))
        with self._lock:
            if key not in self._cache:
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
                self._cache[key] = compile_program(
                    jax.vmap(fn), example, options,
                    key_parts=("gait.queue", name, lanes, model_key(model), newton, phases))
                if on_compile is not None:
                    on_compile(None)
            return self._cache[key]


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


def _features(p_leaves, pinned):
    """Per-set coordinates for nearest-neighbour warm starts: the parameters (and the pinned
    coordinate) that vary across the batch, each scaled to unit range."""
    cols = [np.asarray(a, np.float64) for a in p_leaves if a.ndim == 1] + [pinned]
    cols = [c for c in cols if np.all(np.isfinite(c)) and np.ptp(c) > 0]
    if not cols:
        return np.zeros((pinned.shape[0], 1))
    return np.stack([(c - c.min()) / np.ptp(c) for c in cols], axis=1)


def solve_queue(model, x0, solved0, params, newton, *, chunk_size=64, workers=2, show=False,
                warm_start=False, desc="steady cycles", lanes=None, warm_guess=None,
                warm_trials=WARM_TRIALS, info=None, no_retry=None):
    """Solve ``n`` cycles (guesses ``x0`` (n, size), ``solved0`` (n,), batched ``params``)
    with ``workers`` threads sharing one pool of unsolved problems.  With ``warm_start`` a
    problem joining the pool starts from its nearest converged neighbour's cycle (and from its
    own guess again if that fails, or has not converged after :data:`WARM_TRIALS` trials).
    Ctrl-C stops after the calls in progress.  ``lanes``: the lanes of a full call (default:
    from ``n``, ``workers`` and ``chunk_size``); a caller solving batches of many sizes gives
    one value so that every batch runs the same executables (few problems: idle lanes).
    ``warm_guess``: ``(x, solved, use)`` — the problems where ``use`` start from ``x``,
    ``solved`` instead (a caller's warm start, e.g. interpolated from solved neighbours) and
    are solved again from ``x0``, ``solved0`` if that fails or has not converged after
    ``warm_trials`` trials (as ``warm_start``'s; a converged cycle whose stride has a flag
    status is kept), in the same pool; their ``iterations``
    count the warm trials too, and ``info["restarted"]`` (if ``info`` is a dict) marks them
    (``info["warm_end"]`` (n, 3): how each abandoned warm start ended — its Newton status,
    its stride's status, −1 both where it had not converged after ``warm_trials`` trials —
    and its trials).
    ``no_retry`` (bool (n,)): warm starts that are *not* solved again: one that fails or has
    not converged after ``warm_trials`` trials ends there (status: the warm solve's, e.g.
    max iterations) — a caller's early stop of problems whose cold solve is hopeless.
    **Returns** ``(CycleSolution of numpy arrays, done)``; the unsolved elements are NaN with
    status ``INTERRUPTED``."""
    it = hooks(model).for_iterations()
    h_it = hooks(it)
    n = x0.shape[0]
    lanes = lane_bucket(-(-n // workers), chunk_size) if lanes is None else int(lanes)
    n_phases = len(h_it.phases)
    # calls advance one phase of their lanes' trial strides by a step budget per lane, then
    # the lanes are regrouped; a single lane waits for nobody and runs whole trials
    split = lanes > 1 and n_phases > 1
    pauses = np.zeros(n, np.int32)
    # calls with few problems waiting use a smaller bucket (shared with batches of that size)
    small = max(b for b in LANE_BUCKETS if b <= lanes // 8) if lanes >= 64 else lanes
    p_leaves, p_def = jax.tree.flatten(jax.tree.map(np.asarray, params))
    p_leaves = [np.broadcast_to(a, (n,) + a.shape[1:]) for a in p_leaves]
    one = jax.tree.unflatten(p_def, [a[0] for a in p_leaves])
    template = jax.tree.map(np.asarray, _newton_init_one(model, x0[0], solved0[0], one))
    c_leaves, c_def = jax.tree.flatten(template)
    carry = jax.tree.unflatten(c_def, [np.array(np.broadcast_to(a, (n,) + a.shape))
                                       for a in c_leaves])
    pinned = x0[:, model.pinned] if model.pinned is not None else np.zeros(n)
    z0 = np.array(jax.vmap(lambda x, s: pack(model, x, s))(x0, solved0))
    carry = eqx.tree_at(lambda c: (c.pinned, c.z), carry, (pinned.copy(), z0))
    leaf = {name: _leaf_index(carry, lambda c, a=name: getattr(c, a))
            for name in ("done", "k", "z", "status", "coarse", "stride_status")}
    durations = []
    if h_it.phase_durations(template.outputs) is not None:
        for i in range(n_phases):
            durations.append(_leaf_index(carry,
                                         lambda c, i=i: h_it.phase_durations(c.outputs)[i]))
    if split:
        leaf["stage"] = _leaf_index(carry, lambda c: h_it.stage(c.progress))
        leaf["t"] = _leaf_index(carry, lambda c: h_it.phase_time(c.progress))
    carry = jax.tree.leaves(carry)
    cold = [a.copy() for a in carry]
    warm = np.zeros(n, bool)
    spent = np.zeros(n, np.int64)  # trials of warm starts abandoned (warm_guess only)
    # stride statuses of a usable warm-started cycle: ok, or a flag (a cycle that exists);
    # read now, as models register their statuses when imported
    usable = codes_of_kind("ok") + codes_of_kind("flag")
    restarted = np.zeros(n, bool)
    # how each abandoned warm start ended: its Newton status, its best stride's status
    # (−1 both: not converged after warm_trials trials), its trials
    warm_end = np.full((n, 3), -1, np.int64)
    if warm_guess is not None:
        xw, sw, use = (np.asarray(v) for v in warm_guess)
        use = np.asarray(use, bool)
        if use.any():
            zw = np.array(jax.vmap(lambda x, s: pack(model, x, s))(xw[use], sw[use]))
            carry[leaf["z"]][use] = zw
            warm[use] = True
    converged = np.zeros(n, bool)
    features = _features(p_leaves, pinned) if warm_start else None
    dts = h_it.phase_dt()
    scale_coarse = hooks(model).coarse_dt_scale

    done = np.zeros(n, bool)
    taken = np.zeros(n, bool)
    in_pool = np.zeros(n, bool)
    next_new = [0]
    # a large pool lets a worker find problems of similar cost (10,000 random running bipeds
    # on 2 cores: 72 s with 4× the lanes of all workers, 63 s with 16×, 61 s with all at
    # once), while problems still finish throughout (progress, interruption, warm starts)
    pool_size = min(n, POOL_CALLS * workers * lanes)
    lock = threading.Lock()
    stop = threading.Event()
    errors = []

    def expected_steps(idx):
        """Steps left in the current phase of the trial stride (the whole stride when calls
        run whole trials), if it is like the best stride so far (0 before the first trial)."""
        k = carry[leaf["k"]][idx]
        if not durations or not dts:
            return np.zeros(len(idx))
        scale = np.where(carry[leaf["coarse"]][idx], scale_coarse, 1.0)
        steps = [np.ceil(carry[d][idx] / (h * scale)) for d, h in zip(durations, dts)]
        if split:
            stage, t = carry[leaf["stage"]][idx], carry[leaf["t"]][idx]
            est = steps[0]
            for i in range(n_phases):
                left = steps[i] - t / (dts[i] * scale)
                est = np.where(stage == i + 1, left, est)
        else:
            est = sum(steps)
        return np.where((k > 0) & np.isfinite(est), np.maximum(est, 0.0), 0.0)

    def take():
        with lock:
            room = pool_size - int(in_pool.sum())
            if room > 0 and next_new[0] < n:
                new = np.arange(next_new[0], min(n, next_new[0] + room))
                in_pool[new] = True
                next_new[0] = new[-1] + 1
                if warm_start and converged.any():
                    src = np.nonzero(converged)[0]
                    d2 = ((features[new, None, :] - features[None, src, :]) ** 2).sum(-1)
                    carry[leaf["z"]][new] = carry[leaf["z"]][src[np.argmin(d2, axis=1)]]
                    warm[new] = True
            free = np.nonzero(in_pool & ~taken)[0]
            if len(free) == 0:
                return None
            phases = None
            if split:
                # one phase per call, the one with the most problems waiting for it
                ph = np.maximum(carry[leaf["stage"]][free], 1) - 1
                counts = np.bincount(ph, minlength=n_phases)
                which = int(np.argmax(counts))
                phases = (h_it.phases[which],)
                free = free[ph == which]
            size = lanes if len(free) > small else small
            # problems of similar cost travel together
            cost = expected_steps(free)
            budget = None
            if split:
                cost = budget = _budget(cost, carry[leaf["k"]][free], pauses[free])
            order = _densest(cost, size)
            idx = free[order]
            taken[idx] = True
            return idx, size, phases, None if budget is None else budget[order]

    def work():
        try:
            while not stop.is_set():
                got = take()
                if got is None:
                    with lock:
                        if not in_pool.any() and next_new[0] >= n:
                            return
                    time.sleep(0.002)  # the other worker holds the rest
                    continue
                idx, size, phases, budget = got
                pad = np.concatenate([idx, np.full(size - len(idx), idx[0])])
                c_in = _take(carry, pad)
                if len(idx) < size:
                    c_in[leaf["done"]][len(idx):] = True  # idle lanes take no steps
                c_tree = jax.tree.unflatten(c_def, c_in)
                p_tree = jax.tree.unflatten(p_def, _take(p_leaves, pad))
                args = (c_tree, p_tree)
                if split:
                    args += (np.concatenate([budget, np.zeros(size - len(idx), np.int32)]),)
                step = EXECUTABLES.get("step", size, model, newton, args, phases,
                                       on_compile=say, solve_lanes=lanes)
                m = len(idx)
                out = [np.asarray(b)[:m] for b in jax.tree.leaves(step(*args))]

                with lock:
                    if split:
                        stage_before = carry[leaf["stage"]][idx].copy()
                    for a, b in zip(carry, out):
                        a[idx] = b
                    if split:
                        same = carry[leaf["stage"]][idx] == np.where(stage_before == 0, 1,
                                                                     stage_before)
                        pauses[idx] = np.where(same, pauses[idx] + 1, 0)
                    d = carry[leaf["done"]][idx]
                    ok = (d & (carry[leaf["status"]][idx] == Status.OK)
                          & (carry[leaf["stride_status"]][idx] == Status.OK))
                    # a neighbour's cycle that fails, or has not converged within
                    # WARM_TRIALS trials, is a poor guess: start afresh from the set's own
                    if warm_guess is not None:  # a cycle with a flag (kind "flag") is one
                        ok = (d & (carry[leaf["status"]][idx] == Status.OK)
                              & np.isin(carry[leaf["stride_status"]][idx], usable))
                    restart = warm[idx] & ((d & ~ok) | (~d & (carry[leaf["k"]][idx]
                                                               >= warm_trials)))
                    give_up = np.zeros(len(idx), bool)
                    if no_retry is not None:
                        give_up = restart & no_retry[idx]
                        restart = restart & ~give_up
                        carry[leaf["done"]][idx[give_up]] = True
                    again = idx[restart]
                    if warm_guess is not None:
                        spent[again] += carry[leaf["k"]][again]
                        restarted[again] = True
                        fail = restart & d
                        warm_end[idx[fail], 0] = carry[leaf["status"]][idx[fail]]
                        warm_end[idx[fail], 1] = carry[leaf["stride_status"]][idx[fail]]
                        warm_end[again, 2] = carry[leaf["k"]][again]
                    for a, b in zip(carry, cold):
                        a[again] = b[again]
                    warm[again] = False
                    fin = (d & ~restart) | give_up
                    converged[idx[fin & ok]] = True
                    done[idx[fin]] = True
                    in_pool[idx[fin]] = False
                    taken[idx] = False
        except BaseException as e:  # noqa: BLE001 - re-raised in the calling thread
            errors.append(e)
            stop.set()

    threads = [threading.Thread(target=work, daemon=True) for _ in range(workers)]
    bar = progress_bar(None, desc=desc, unit="cycle", disable=not show, total=n)

    def say(words):  # a first call's compilation takes 10–90 s: the bar says so
        bar.set_postfix_str(words or "")
    finisher = _Finisher(model, n, c_def, p_leaves, p_def, lanes)
    finished = np.zeros(n, bool)

    def finish_some(at_least):
        with lock:
            ready = np.nonzero(done & ~finished)[0][:lanes]
            if len(ready) < at_least:
                return False
            finished[ready] = True
            c_in = _take(carry, ready)
        finisher.run(ready, c_in, on_compile=say)
        bar.set_postfix_str(f"finished {int(finished.sum())}/{n}")
        return True

    try:
        for t in threads:
            t.start()
        shown = 0
        while any(t.is_alive() for t in threads):
            # finish solved problems while the workers go on (a full call's worth at a time)
            if not finish_some(lanes):
                for t in threads:
                    t.join(0.05)
            now = int(done.sum())
            if now > shown:
                bar.update(now - shown)
                shown = now
        bar.set_description(f"{desc} (finishing)")
        while finish_some(1):
            pass
    except KeyboardInterrupt:
        stop.set()
        for t in threads:
            t.join()
        while finish_some(1):
            pass
    finally:
        bar.close()
    if errors:
        raise errors[0]
    out = finisher.result(done, carry)
    if warm_guess is not None:
        out = eqx.tree_at(lambda c: c.iterations, out,
                          (np.asarray(out.iterations) + spent).astype(
                              np.asarray(out.iterations).dtype))
        if info is not None:
            info["restarted"] = restarted
            info["warm_end"] = warm_end
    return out, done


class _Finisher:
    """:func:`newton_finish` over solved lanes, ``lanes`` at a time, as they come (the main
    thread runs it while the workers go on stepping); lanes never solved (interrupted) are
    NaN with status ``INTERRUPTED``.  One finishing call at a time: two threads running this
    executable at once (it holds the LAPACK eigen-decomposition) deadlocked XLA:CPU once."""

    def __init__(self, model, n, c_def, p_leaves, p_def, lanes):
        self.model, self.n, self.c_def, self.p_leaves, self.p_def = model, n, c_def, p_leaves, p_def
        self.lanes = lanes
        self.parts = []

    def run(self, idx, c_leaves, on_compile=None):
        """Finish problems ``idx`` whose Newton carries (leaves) are ``c_leaves``."""
        lanes = self.lanes
        pad = np.concatenate([np.arange(len(idx)), np.zeros(lanes - len(idx), int)])
        c_tree = jax.tree.unflatten(self.c_def, _take(c_leaves, pad))
        p_tree = jax.tree.unflatten(self.p_def, _take(self.p_leaves, idx[pad]))
        fin = EXECUTABLES.get("finish", lanes, self.model, None, (c_tree, p_tree),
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
