"""Validated, batched entry points for the running biped (the library's front door)."""
from __future__ import annotations

import functools
import math
import os
import threading
import time
import warnings

import equinox as eqx

import jax
import jax.numpy as jnp
import numpy as np

from .._progress import progress_bar
from .._status import Status
from ..hybrid import integrate_phase
from . import _dynamics as dyn
from ._cycle import CycleSolution, NewtonOptions, newton_finish, newton_init, newton_step
from ._params import PARAM_NAMES, RunningParams, default_params, validate
from ._stride import (DEFAULT_OPTIONS, FLIGHT, N_LEDGER, STANCE, StrideOptions, landing,
                      options_for, stance_to_flight,
                      stance_to_takeoff, takeoff_to_stance)

#: default initial estimate (§4 form: θ_F = π − θ_C, Ω_C = −Ω_F = V, γ = 0).  V = 1.6 and
#: l̇_C = 0.8 converged to the half-scissor cycle most often in a survey of 200 random bipeds
#: (10 < K_leg < 40, 0.1 < K_hip < 0.5, 0.3 < θ_CT < 0.6); the paper's l̇_C ≈ 1 also works
#: for the default biped but falls over more often elsewhere.
DEFAULT_GUESS_SPEED = 1.6
DEFAULT_GUESS_LDOT = 0.8


def _as_batch(params: RunningParams) -> tuple[RunningParams, bool]:
    shape = params.batch_shape
    if len(shape) == 0:
        return jax.tree.map(lambda a: jnp.asarray(a)[None], params), False
    if len(shape) != 1:
        raise ValueError(f"params must be unbatched or have one leading batch axis; got {shape}")
    return params, True


def _bucket(n: int, chunk_size: int) -> int:
    b = 1
    while b < n:
        b *= 2
    return min(b, chunk_size)


def find_cycle(params: RunningParams | None = None, theta_ct=0.45, *, guess=None,
               gamma_guess=0.0, speed_guess: float = DEFAULT_GUESS_SPEED,
               ldot_guess: float = DEFAULT_GUESS_LDOT,
               stride_options: StrideOptions | None = None,
               newton: NewtonOptions = NewtonOptions(), chunk_size: int = 64,
               workers: int | None = None, warm_start: bool = False,
               progress: bool | None = None) -> CycleSolution:
    """Steady running cycles (eqs 3–5) for one parameter set or a batch of them.

    **Arguments:**

    - ``params``: :class:`RunningParams`, unbatched or with a leading batch axis ``(B,)``
      (default: the Table 1 biped).
    - ``theta_ct``: take-off stance angle θ_CT, pinned (scalar or ``(B,)``), in (0, π/2).
    - ``guess``: initial take-off state(s) ``(5,)`` or ``(B, 5)``; its θ_C entry is replaced
      by ``theta_ct``.  Default: the paper's estimate θ_F = π − θ_C, Ω_C = −Ω_F =
      ``speed_guess``, l̇_C = ``ldot_guess``, γ = ``gamma_guess``.
    - ``stride_options``, ``newton``: numerical options (default: the zero-slip model when
      every ``mu`` is infinite, else the finite-friction model with 6 take-off variables
      ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C, v_foot)``).
    - ``chunk_size``: lanes per worker (at most; small batches round up to a power of two;
      on 2 cores 64 lanes solved 3,000 random bipeds 14 % faster than 128, 256 was slower).
      Each worker advances the Newton trial strides (with Jacobians) of all its lanes by
      one phase at a time, a few steps per lane; a lane that finishes takes the next
      unsolved set, so the batch is never held to its slowest member.  One compiled
      function per lane count and phase is reused.
    - ``workers``: threads, each with its own lanes (default: the CPU count, at most 8).
    - ``warm_start``: for sweeps.  A set that starts after others have converged starts
      from the cycle of its nearest converged neighbour (distance over the parameters and
      θ_CT that vary in the batch, each scaled by its range) instead of ``guess``; if that
      fails (or has not converged after ``WARM_TRIALS`` = 6 Newton trials) it is solved
      again from ``guess``.  Fewer Newton iterations, but each result
      then depends on the batch it was solved in (a neighbour's family may be found where
      ``guess`` would have found another), so the default is off.
    - ``progress``: show a progress bar (default: for more than one set).

    **Returns:** :class:`CycleSolution` with a leading batch axis if ``params`` (or
    ``theta_ct``/``guess``) was batched.  Read ``status`` per element (:class:`Status`;
    ``OK`` = converged to a physical cycle).  Ctrl-C stops after the Newton trial in progress
    and returns every cycle already solved, the rest marked ``INTERRUPTED``.
    """
    params = default_params() if params is None else validate(params)
    if stride_options is None:
        stride_options = options_for(params)
    n_state = stride_options.state_size
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    theta = np.asarray(theta_ct, dtype=np.float64)
    if np.any(~np.isfinite(theta)) or np.any(theta <= 0) or np.any(theta >= math.pi / 2):
        raise ValueError(f"theta_ct must lie in (0, π/2); got {np.ravel(theta)[:5].tolist()}")
    pb, batched = _as_batch(params)
    n = pb.batch_shape[0]
    sizes = {n} if batched else set()
    if theta.ndim:
        sizes.add(theta.shape[0])
    if guess is not None and np.ndim(guess) == 2:
        sizes.add(np.shape(guess)[0])
    big = max(sizes) if sizes else 1
    if any(s not in (1, big) for s in sizes):
        raise ValueError(f"batch sizes of params, theta_ct and guess disagree: {sorted(sizes)}")
    if n == 1 and big > 1:
        pb = jax.tree.map(lambda a: jnp.broadcast_to(a, (big,)), pb)
        n = big
    batched = batched or big > 1
    theta = np.broadcast_to(theta, (n,))
    if guess is None:
        cols = [theta, np.pi - theta, np.full(n, speed_guess), np.full(n, -speed_guess),
                np.full(n, ldot_guess)] + ([np.zeros(n)] if n_state == 6 else [])
        g = np.stack(cols, axis=1)
    else:
        guess = np.asarray(guess, np.float64)
        if guess.shape[-1] != n_state:
            raise ValueError(f"guess must have {n_state} entries per set for these options, "
                             f"got shape {guess.shape}")
        g = np.array(np.broadcast_to(guess, (n, n_state)))
        if not np.all(np.isfinite(g)):
            raise ValueError("guess must be finite")
        g[:, 0] = theta
    gam = np.broadcast_to(np.asarray(gamma_guess, np.float64), (n,))

    if workers is None:
        workers = min(os.cpu_count() or 1, 8)
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    workers = max(1, min(workers, n))
    show = progress if progress is not None else n > 1
    out, done = _solve_queue(g, gam, pb, stride_options, newton, chunk_size, workers, show,
                             warm_start)
    if not done.all():
        warnings.warn(f"interrupted: {int(done.sum())} of {n} cycles computed; the rest are "
                      "marked 'interrupted'", stacklevel=2)
    out = jax.tree.map(jnp.asarray, out)
    if not batched:
        out = jax.tree.map(lambda a: a[0], out)
    return out


# ------------------------------------------------------------------ the work-queue driver
class _Executables:
    """``jit(vmap(·))`` of the Newton pieces, compiled once per (piece, lanes, options) and
    shared by the worker threads (a lock keeps two threads from compiling the same one)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._cache = {}

    def get(self, name, lanes, stride_options, newton, example, phases=None):
        """``phases``: the step restricted to those phases with a per-lane step budget (a
        third argument); ``None``: whole trials."""
        key = (name, lanes, stride_options, newton, phases)
        with self._lock:
            if key not in self._cache:
                if name == "step" and phases is None:
                    fn = lambda c, p: newton_step(c, p, stride_options, newton)  # noqa: E731
                elif name == "step":
                    fn = lambda c, p, b: newton_step(c, p, stride_options, newton,  # noqa: E731
                                                     b, phases)
                else:
                    fn = lambda c, p: newton_finish(c, p, stride_options)  # noqa: E731
                self._cache[key] = jax.jit(jax.vmap(fn)).lower(*example).compile()
            return self._cache[key]


_EXECUTABLES = _Executables()
#: Newton trials a warm start (from a converged neighbour's cycle) gets before the set is
#: solved again from its own guess; warm starts that work converge in 3–5.
WARM_TRIALS = 6
FLIGHT_ONLY, STANCE_ONLY = ("flight",), ("stance",)
#: step budget of a lane's call in a phase: the phase's steps in its best stride so far
#: (less those already taken) + 1, NEW_BUDGET in a first trial, doubled at each further call
#: in the same phase — so a call waits little for a lane whose trial runs longer than the
#: others, and that lane comes back with the long ones
NEW_BUDGET = 8
#: problems in the pool per worker call's worth of lanes (see ``_solve_queue``)
POOL_CALLS = 16


def _budget(expected, k, pauses):
    """Per-lane step budgets of a call (see ``NEW_BUDGET``); ``pauses``: the lane's calls
    so far in its current phase."""
    b = np.where(k > 0, np.ceil(expected) + 1, NEW_BUDGET) * 2.0 ** np.minimum(pauses, 6)
    return np.clip(b, 1, 1e6).astype(np.int32)


#: jitted so that its shape inference (a trace of the stride + Jacobian) runs once per options
_newton_init = jax.jit(newton_init, static_argnames=("stride_options",))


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


def _solve_queue(g, gam, pb, stride_options, newton, chunk_size, workers, show,
                 warm_start=False):
    """Solve ``n`` cycles with ``workers`` threads sharing one pool of unsolved problems.

    Every problem's Newton carry lives in host arrays.  A worker takes ``lanes`` problems
    from the pool, advances their Newton trial strides (with Jacobians) in one ``vmap``ped
    call of :func:`newton_step` and puts them back; finished ones leave the pool and new
    ones join it, so no lane idles while others converge.  A ``vmap``ped integration runs
    until its longest lane ends, so each call advances *one phase* (flight or stance) of its
    lanes by a per-lane step budget (the steps that phase took in the lane's best stride,
    + 1; doubled each time it runs out — the stride pauses and resumes exactly, see
    :func:`~jaxgait.running.advance_stride`), and takes the lanes whose budgets make the
    most of the call's steps useful (:func:`_densest`).  Calls shrink to an eighth of the
    lanes when the pool runs low; a single lane runs whole trials.  XLA releases the GIL, so
    the threads run on separate cores; the calling thread finishes solved problems
    (:func:`newton_finish`: ledger, eigenvalues) while they go on.  With ``warm_start`` a
    problem joining the pool starts from its nearest converged neighbour's cycle (and from
    its own guess again if that fails).  **Returns** ``(CycleSolution of numpy arrays,
    done)``.
    """
    n = g.shape[0]
    lanes = _bucket(-(-n // workers), chunk_size)
    # calls advance one phase of their lanes' trial strides by a step budget per lane, then
    # the lanes are regrouped; a single lane waits for nobody and runs whole trials
    split = lanes > 1
    pauses = np.zeros(n, np.int32)
    small = lanes // 8 if lanes >= 64 else lanes
    p_leaves, p_def = jax.tree.flatten(jax.tree.map(np.asarray, pb))
    p_leaves = [np.broadcast_to(a, (n,) + a.shape[1:]) for a in p_leaves]
    one = jax.tree.unflatten(p_def, [a[0] for a in p_leaves])
    template = jax.tree.map(np.asarray, _newton_init(g[0], gam[0], one, stride_options))
    c_leaves, c_def = jax.tree.flatten(template)
    carry = jax.tree.unflatten(c_def, [np.array(np.broadcast_to(a, (n,) + a.shape))
                                       for a in c_leaves])
    carry = eqx.tree_at(lambda c: (c.theta_ct, c.z), carry,
                        (g[:, 0].copy(), np.concatenate([g[:, 1:], gam[:, None]], axis=1)))
    leaf = {name: _leaf_index(carry, lambda c, a=name: getattr(c, a))
            for name in ("done", "k", "z", "status")}
    leaf["res_status"] = _leaf_index(carry, lambda c: c.res.status)
    leaf["tau_b"] = _leaf_index(carry, lambda c: c.res.tau_b)
    leaf["tau_c"] = _leaf_index(carry, lambda c: c.res.tau_c)
    leaf["stage"] = _leaf_index(carry, lambda c: c.progress.stage)
    leaf["t"] = _leaf_index(carry, lambda c: c.progress.t)
    leaf["coarse"] = _leaf_index(carry, lambda c: c.coarse)
    carry = jax.tree.leaves(carry)
    cold = [a.copy() for a in carry]
    warm = np.zeros(n, bool)
    converged = np.zeros(n, bool)
    features = _features(p_leaves, g[:, 0]) if warm_start else None
    dt_fl, dt_st = stride_options.flight.dt, stride_options.stance.dt

    done = np.zeros(n, bool)
    taken = np.zeros(n, bool)
    in_pool = np.zeros(n, bool)
    next_new = [0]
    # a large pool lets a worker find problems of similar cost (10,000 random bipeds on 2
    # cores: 72 s with 4× the lanes of all workers, 63 s with 16×, 61 s with all at once),
    # while problems still finish throughout (progress, interruption, warm starts)
    pool_size = min(n, POOL_CALLS * workers * lanes)
    lock = threading.Lock()
    stop = threading.Event()
    errors = []

    def expected_steps(idx):
        """Steps left in the current phase of the trial stride (the whole stride when
        calls run whole trials), if it is like the best stride so far (0 before the first
        trial)."""
        k = carry[leaf["k"]][idx]
        # the best stride's phase durations, in steps of the trial's own dt (coarse or fine)
        scale = np.where(carry[leaf["coarse"]][idx], stride_options.coarse_dt_scale, 1.0)
        h_fl, h_st = dt_fl * scale, dt_st * scale
        fl = np.ceil(carry[leaf["tau_b"]][idx] / h_fl)
        st = np.ceil(carry[leaf["tau_c"]][idx] / h_st)
        if split:
            stage, t = carry[leaf["stage"]][idx], carry[leaf["t"]][idx]
            est = np.where(stage == 2, st - t / h_st, np.where(stage == 1, fl - t / h_fl, fl))
        else:
            est = fl + st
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
                # one phase per call, the one with more problems waiting for it
                stance = carry[leaf["stage"]][free] == 2
                phases = STANCE_ONLY if 2 * stance.sum() > len(free) else FLIGHT_ONLY
                free = free[stance] if phases == STANCE_ONLY else free[~stance]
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
                step = _EXECUTABLES.get("step", size, stride_options, newton, args, phases)
                m = len(idx)
                out = [np.asarray(b)[:m] for b in jax.tree.leaves(step(*args))]

                with lock:
                    stage_before = carry[leaf["stage"]][idx].copy()
                    for a, b in zip(carry, out):
                        a[idx] = b
                    same = carry[leaf["stage"]][idx] == np.where(stage_before == 0, 1,
                                                                 stage_before)
                    pauses[idx] = np.where(same, pauses[idx] + 1, 0)
                    d = carry[leaf["done"]][idx]
                    ok = (d & (carry[leaf["status"]][idx] == Status.OK)
                          & (carry[leaf["res_status"]][idx] == Status.OK))
                    # a neighbour's cycle that fails, or has not converged within
                    # WARM_TRIALS trials, is a poor guess: start afresh from the set's own
                    restart = warm[idx] & ((d & ~ok) | (~d & (carry[leaf["k"]][idx]
                                                               >= WARM_TRIALS)))
                    again = idx[restart]
                    for a, b in zip(carry, cold):
                        a[again] = b[again]
                    warm[again] = False
                    fin = d & ~restart
                    converged[idx[fin & ok]] = True
                    done[idx[fin]] = True
                    in_pool[idx[fin]] = False
                    taken[idx] = False
        except BaseException as e:  # noqa: BLE001 - re-raised in the calling thread
            errors.append(e)
            stop.set()

    threads = [threading.Thread(target=work, daemon=True) for _ in range(workers)]
    bar = progress_bar(None, desc="steady cycles", unit="cycle", disable=not show, total=n)
    finisher = _Finisher(n, c_def, p_leaves, p_def, stride_options, lanes)
    finished = np.zeros(n, bool)

    def finish_some(at_least):
        with lock:
            ready = np.nonzero(done & ~finished)[0][:lanes]
            if len(ready) < at_least:
                return False
            finished[ready] = True
            c_in = _take(carry, ready)
        finisher.run(ready, c_in)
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
    return finisher.result(done, carry), done


def _features(p_leaves, theta):
    """Per-set coordinates for nearest-neighbour warm starts: the parameters (and θ_CT)
    that vary across the batch, each scaled to unit range."""
    cols = [np.asarray(a, np.float64) for a in p_leaves if a.ndim == 1] + [theta]
    cols = [c for c in cols if np.all(np.isfinite(c)) and np.ptp(c) > 0]
    if not cols:
        return np.zeros((theta.shape[0], 1))
    return np.stack([(c - c.min()) / np.ptp(c) for c in cols], axis=1)


def _leaf_index(tree, where):
    """Position of the leaf ``where(tree)`` in ``jax.tree.leaves(tree)``."""
    marked = eqx.tree_at(where, tree, replace_fn=lambda _: _Marker())
    leaves = jax.tree.leaves(marked, is_leaf=lambda a: isinstance(a, _Marker))
    return next(i for i, a in enumerate(leaves) if isinstance(a, _Marker))


class _Marker:
    pass


class _Finisher:
    """:func:`newton_finish` over solved lanes, ``lanes`` at a time, as they come (the main
    thread runs it while the workers go on stepping); lanes never solved (interrupted) are
    NaN with status ``INTERRUPTED``.  One finishing call at a time: two threads running this
    executable at once (it holds the LAPACK eigen-decomposition) deadlocked XLA:CPU once."""

    def __init__(self, n, c_def, p_leaves, p_def, stride_options, lanes):
        self.n, self.c_def, self.p_leaves, self.p_def = n, c_def, p_leaves, p_def
        self.stride_options, self.lanes = stride_options, lanes
        self.parts = []

    def run(self, idx, c_leaves):
        """Finish problems ``idx`` whose Newton carries (leaves) are ``c_leaves``."""
        lanes = self.lanes
        pad = np.concatenate([np.arange(len(idx)), np.zeros(lanes - len(idx), int)])
        c_tree = jax.tree.unflatten(self.c_def, _take(c_leaves, pad))
        p_tree = jax.tree.unflatten(self.p_def, _take(self.p_leaves, idx[pad]))
        fin = _EXECUTABLES.get("finish", lanes, self.stride_options, None, (c_tree, p_tree))
        self.parts.append((idx, jax.tree.map(lambda a: np.asarray(a)[: len(idx)],
                                             fin(c_tree, p_tree))))

    def result(self, done, template):
        n = self.n
        if not self.parts:  # nothing solved: shapes from one lane
            shape = jax.eval_shape(
                lambda c, p: newton_finish(c, p, self.stride_options),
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
            status = np.array(out.status)
            status[missing] = int(Status.INTERRUPTED)
            out = eqx.tree_at(lambda s: s.status, out, status)
        return out


class CycleTrajectory:
    """Time histories of one stride for plotting (figure 2): flight then stance.

    Attributes (NumPy): ``t``; ``theta_c``, ``theta_f`` (in the labels of the stride's
    *first* take-off, so the curves are continuous), ``l_c`` (length of the leg in contact,
    NaN in flight), ``hip`` (x, y), ``phase`` ("flight"/"stance"), ``tau_b`` and ``tau0``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


@functools.partial(jax.jit, static_argnames=("options",))
def _record(x, params, options):
    xs0 = takeoff_to_stance(x, params)
    xf0 = stance_to_flight(xs0, params)
    acc = jnp.zeros(N_LEDGER, dtype=xf0.dtype)
    fl = integrate_phase(FLIGHT, jnp.concatenate([xf0, acc]), params, options.flight,
                         record=True)
    xs_land, *_ = landing(fl.solution.x, params)
    st = integrate_phase(STANCE, jnp.concatenate([xs_land, fl.solution.x[8:]]), params,
                         options.stance, record=True)
    return fl, st


def stride_trajectory(state, params: RunningParams | None = None, *, samples_per_step: int = 4,
                      options: StrideOptions = DEFAULT_OPTIONS) -> CycleTrajectory:
    """Record one stride from take-off ``state`` for plotting (one parameter set).

    The fixed integration steps are refined by re-integrating each step at
    ``samples_per_step`` sub-steps on the host for smooth curves.
    """
    params = default_params() if params is None else validate(params)
    fl, st = _record(jnp.asarray(state, jnp.float64), params, options)

    def dense(traj, phase):
        ts = np.asarray(traj.ts)
        xs = np.asarray(traj.xs)
        keep = np.isfinite(ts) & np.all(np.isfinite(xs), axis=1)
        ts, xs = ts[keep], xs[keep]
        out_t, out_x = [ts[0]], [xs[0]]
        from ..hybrid._tableau import rk_step
        step = jax.jit(lambda x, h: rk_step(phase.vector_field, options.flight.rk if phase is FLIGHT
                                            else options.stance.rk, x, params, h,
                                            phase.dynamic_size))
        for k in range(len(ts) - 1):
            h = (ts[k + 1] - ts[k]) / samples_per_step
            x = xs[k]
            for j in range(1, samples_per_step + 1):
                x = np.asarray(step(jnp.asarray(x), h))
                out_t.append(ts[k] + j * h)
                out_x.append(x)
        return np.asarray(out_t), np.asarray(out_x)

    tf, xf = dense(fl, FLIGHT)
    ts_, xs_ = dense(st, STANCE)
    tau_b = float(fl.solution.t)
    # stance is in the new labels: new C = old F; map back to old labels for continuity
    th_c_st = xs_[:, 2] - np.pi  # old C = new F  (θ_C_old = θ_F_new − π)
    th_f_st = xs_[:, 1] + np.pi  # old F = new C  (θ_F_old = θ_C_new + π)
    hip_st = np.stack([params.R + (xs_[:, 3] - params.R) * np.cos(xs_[:, 1]),
                       xs_[:, 0] + (xs_[:, 3] - params.R) * np.sin(xs_[:, 1])], axis=1)
    return CycleTrajectory(
        t=np.concatenate([tf, tau_b + ts_]),
        theta_c=np.concatenate([xf[:, 2], th_c_st]),
        theta_f=np.concatenate([xf[:, 3], th_f_st]),
        stance_theta=np.concatenate([np.full(len(tf), np.nan), xs_[:, 1]]),
        l_c=np.concatenate([np.full(len(tf), np.nan), xs_[:, 3]]),
        hip=np.concatenate([xf[:, 0:2], hip_st]),
        phase=np.array(["flight"] * len(tf) + ["stance"] * len(ts_)),
        tau_b=tau_b, tau0=tau_b + float(st.solution.t),
        swing_theta=np.concatenate([np.full(len(tf), np.nan), xs_[:, 2]]),
        params=params, takeoff=np.asarray(state),
    )
