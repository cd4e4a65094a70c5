"""The front door of the gait layer: validated, batched steady cycles for any model."""
from __future__ import annotations

import dataclasses
import os
import warnings
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._compile import compiler_options
from .._exported import compile_program, model_key
from .._compile import jit as _jit
from .._progress import progress_bar
from .._status import Status, check_throw
from .._validate import batch_size
from .._validate import broadcast_params as _broadcast_params
from .._validate import positive_int as _positive_int
from ._model import GaitModel, hooks
from ._newton import CycleSolution, NewtonOptions, solve_cycle
from ._queue import QueueOptions, lane_bucket, solve_pool
from ._warm import WarmStart

DRIVERS = ("queue", "while")


_GUESS = {}


def default_guesses(model: GaitModel, params, pinned_value=None):
    """``model.default_guess`` over a batch: ``(x0 (B, n), solved0 (B,))`` as numpy arrays.

    ``params`` with a leading batch axis ``(B,)`` on any fields (the others broadcast),
    ``pinned_value`` a scalar or ``(B,)`` (ignored for a model without a pinned coordinate).
    The guesses are computed by one ``jit(vmap(default_guess))`` per model in calls of a lane
    bucket (:data:`~jaxgait.gait._queue.LANE_BUCKETS`: 2, 8 or 64 lanes, padded), so a
    guess that is itself a computation (the walker's linearised cycle: ~20 s to compile)
    compiles at most three times per model, whatever the batch sizes — not once per batch
    size.
    """
    sizes = {np.shape(a)[0] for a in jax.tree.leaves(params) if np.ndim(a) == 1}
    if model.pinned is not None and pinned_value is not None and np.ndim(pinned_value) == 1:
        sizes.add(np.shape(pinned_value)[0])
    n = max(sizes) if sizes else 1
    pb = _broadcast_params(params, n)
    pinned = model.pinned is not None
    pv = np.broadcast_to(np.asarray(model.default_pinned if pinned_value is None
                                    else pinned_value, np.float64) if pinned else 0.0, (n,))
    if model not in _GUESS:
        if pinned:
            fn = jax.vmap(lambda p, v: model.default_guess(p, v))
        else:
            fn = jax.vmap(lambda p, v: model.default_guess(p))
        # run once per batch: compiled as a small program (compile time is what it costs)
        _GUESS[model] = _jit(fn, lanes=1)
    fn = _GUESS[model]
    lanes = lane_bucket(n, 64)
    xs, ss = [], []
    for start in range(0, n, lanes):
        idx = np.arange(start, min(n, start + lanes))
        pad = np.concatenate([idx, np.full(lanes - len(idx), idx[0])])
        x, s = fn(jax.tree.map(lambda a: jnp.asarray(a[pad]), pb), jnp.asarray(pv[pad]))
        xs.append(np.asarray(x, np.float64)[:len(idx)])
        ss.append(np.asarray(s, np.float64)[:len(idx)])
    return np.concatenate(xs), np.concatenate(ss)


def find_cycle(model: GaitModel, params, pinned_value=None, *, guess=None, solved_guess=None,
               driver: str = "queue", newton: NewtonOptions = NewtonOptions(),
               chunk_size: int = 64, workers: int | None = None, warm_start: bool = False,
               progress: bool | None = None, throw: bool = False,
               gaits=None) -> CycleSolution:
    """Steady cycles of ``model`` for one parameter set or a batch of them.

    **Arguments:**

    - ``model``: a :class:`GaitModel`; ``params``: its parameters, unbatched or with a
      leading batch axis ``(B,)`` on any fields.
    - ``pinned_value``: the pinned coordinate's value (scalar or ``(B,)``; e.g. θ_CT); default
      ``model.default_pinned``, or the guess's entry when a ``guess`` is given.
    - ``guess``: initial state(s) ``(n,)`` or ``(B, n)`` (its pinned entry is replaced by
      ``pinned_value``); ``solved_guess``: the solved parameter's guess (scalar or ``(B,)``).
      Default: ``model.default_guess``.
    - ``driver``: ``"queue"`` (worker threads over a pool of problems; finished lanes take new
      problems, so a batch is not held to its slowest member) or ``"while"`` (one vmapped
      ``lax.while_loop`` per chunk of ``chunk_size``: simple, every lane runs to the slowest
      lane's iteration count).
    - ``newton``: :class:`NewtonOptions`; ``chunk_size``: lanes per call (at most);
      ``workers``: threads of the queue (default: the CPU count, at most 8).
    - ``warm_start``: queue only; a set that starts after others have converged starts from
      its nearest converged neighbour's cycle (so its result depends on the batch; off by
      default).
    - ``progress``: a progress bar (default: for more than one set).
    - ``throw``: raise :class:`~jaxgait.SolveError` with the status message if any element
      did not converge (as optimistix's ``throw=True``); off: read ``status`` per element.
    - ``gaits``: names from the model's ``gait_names`` (:class:`GaitKinds`) to keep (e.g.
      ``("forward running",)``); a converged cycle of another gait gets the flag
      ``Status.OTHER_GAIT`` (its numbers and its ``gait`` label are kept).  Default: every
      gait.

    **Returns:** :class:`CycleSolution`, with a leading batch axis if any input was batched
    (a batch of one is a batch).  Ctrl-C stops after the calls in progress and returns every
    cycle already solved, the rest marked ``INTERRUPTED`` (with a warning).
    """
    problems = _check_inputs(model, params, pinned_value, guess, solved_guess, driver,
                             chunk_size, gaits)
    n = problems.n
    show = progress if progress is not None else n > 1
    out, done = _dispatch(model, problems, driver, newton, problems.chunk_size, workers,
                          warm_start, show)
    if not done.all():
        warnings.warn(f"interrupted: {int(done.sum())} of {n} cycles computed; the rest are "
                      "marked 'interrupted'", stacklevel=2)
    if problems.gaits is not None:
        keep = np.isin(np.asarray(out.gait),
                       [hooks(model).gait_names.index(g) for g in problems.gaits])
        st = np.array(out.status)
        st[(st == Status.OK) & ~keep] = int(Status.OTHER_GAIT)
        out = eqx.tree_at(lambda c: c.status, out, st)
    if not problems.batched:
        # on the host arrays: indexing a device array compiles a program per leaf
        out = jax.tree.map(lambda a: a[0], out)
    out = jax.device_put(out)  # device arrays (jnp.asarray would compile a program per leaf)
    check_throw(out.status, throw, "cycle solve")
    return out


@dataclasses.dataclass(frozen=True)
class _Problems:
    """``find_cycle``'s checked inputs: ``n`` problems (``batched``: whether any input had a
    batch axis) with parameters ``params`` broadcast to ``(n,)``, guesses ``x0`` (n, size)
    (pinned entry set) and ``solved0`` (n,); ``chunk_size`` and ``gaits`` checked."""

    n: int
    batched: bool
    params: Any
    x0: np.ndarray
    solved0: np.ndarray
    chunk_size: int
    gaits: tuple | None


def _check_inputs(model, params, pinned_value, guess, solved_guess, driver, chunk_size,
                  gaits) -> _Problems:
    """``find_cycle``'s checks (``ValueError`` naming the input and its allowed values) and
    its problems' guesses."""
    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if driver not in DRIVERS:
        raise ValueError(f"driver must be one of {DRIVERS}, got {driver!r}")
    from .._validate import cycle_inputs, model_params  # TypeError/ValueError naming the input

    params = model_params(model, params)
    pinned_value, guess, solved_guess = cycle_inputs(model, params, pinned_value, guess,
                                                     solved_guess)
    chunk_size = _positive_int("chunk_size", chunk_size)
    if gaits is not None:
        gaits = (gaits,) if isinstance(gaits, str) else tuple(gaits)
        names = hooks(model).gait_names
        unknown = [g for g in gaits if g not in names]
        if unknown or not gaits:
            raise ValueError(f"gaits must name some of {names}, got {gaits!r}")
    sizes = {}
    bp = batch_size(params)
    if bp is not None:
        sizes["params"] = bp
    pv = _check_pinned(model, pinned_value, sizes)
    _check_guesses(model, guess, solved_guess, sizes)
    batched = bool(sizes)
    n = max(sizes.values()) if sizes else 1
    wrong = {k: v for k, v in sizes.items() if v not in (1, n)}
    if wrong:
        raise ValueError(f"batch sizes disagree: {sizes}")
    pb = _broadcast_params(params, n)
    x0, solved0 = _starts(model, pb, n, pv, guess, solved_guess)
    return _Problems(n, batched, pb, x0, solved0, chunk_size, gaits)


def _check_pinned(model, pinned_value, sizes):
    """The pinned values as an array (``None`` if not given), their batch size into
    ``sizes``."""
    if pinned_value is None:
        return None
    if model.pinned is None:
        raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value "
                         "must be None")
    pv = np.asarray(pinned_value, dtype=np.float64)
    if pv.ndim > 1 or pv.size == 0:
        raise ValueError(f"{model.pinned_name} must be a scalar or a non-empty 1-D array, "
                         f"got shape {pv.shape}")
    if pv.ndim == 1:
        sizes[model.pinned_name] = pv.shape[0]
    lo, hi = model.pinned_range
    if np.any(~np.isfinite(pv)) or np.any(pv <= lo) or np.any(pv >= hi):
        raise ValueError(f"{model.pinned_name} must lie in ({lo:g}, {hi:g}); got "
                         f"{np.ravel(pv)[:5].tolist()}")
    return pv


def _check_guesses(model, guess, solved_guess, sizes):
    """Checks of the guess and the solved parameter's guess, their batch sizes into
    ``sizes``."""
    n_state = model.state_size
    if guess is not None:
        g_arr = np.asarray(guess, np.float64)
        if g_arr.ndim not in (1, 2) or g_arr.shape[-1] != n_state:
            raise ValueError(f"guess must have shape ({n_state},) or (B, {n_state}) "
                             f"({', '.join(model.state_names)}), got {g_arr.shape}")
        if not np.all(np.isfinite(g_arr)):
            raise ValueError("guess must be finite")
        if g_arr.ndim == 2:
            sizes["guess"] = g_arr.shape[0]
    if solved_guess is not None:
        if model.solved is None:
            raise ValueError(f"{type(model).__name__} solves no parameter; solved_guess must "
                             "be None")
        sg = np.asarray(solved_guess, np.float64)
        name = f"{model.solved}_guess"
        if sg.ndim > 1 or sg.size == 0:
            raise ValueError(f"{name} must be a scalar or a non-empty 1-D array, got shape "
                             f"{sg.shape}")
        if not np.all(np.isfinite(sg)):
            raise ValueError(f"{name} must be finite")
        if sg.ndim == 1:
            sizes[name] = sg.shape[0]


def _starts(model, pb, n, pv, guess, solved_guess):
    """``(x0 (n, size), solved0 (n,))``: the guesses (the model's default where none is
    given), the pinned entry set to the pinned value (default: the guess's, else the
    model's default)."""
    n_state = model.state_size
    if pv is None and model.pinned is not None:
        pv = (np.broadcast_to(np.asarray(guess, np.float64), (n, n_state))[:, model.pinned]
              if guess is not None else np.full(n, model.default_pinned))
    pv = np.broadcast_to(np.asarray(pv if model.pinned is not None else 0.0, np.float64), (n,))
    if guess is None:
        g, s = default_guesses(model, pb, pv)
    else:
        g = np.array(np.broadcast_to(np.asarray(guess, np.float64), (n, n_state)))
        s = np.zeros(n)
    if model.pinned is not None:
        g[:, model.pinned] = pv
    if solved_guess is not None:
        s = np.array(np.broadcast_to(np.asarray(solved_guess, np.float64), (n,)))
    elif model.solved is None:
        s = np.zeros(n)
    return g, s


def _dispatch(model, problems: _Problems, driver, newton, chunk_size, workers, warm_start,
              show):
    """Run ``driver`` on the problems: **returns** ``(CycleSolution of numpy arrays,
    done)``."""
    g, s, pb, n = problems.x0, problems.solved0, problems.params, problems.n
    if driver == "queue":
        if workers is None:
            workers = min(os.cpu_count() or 1, 8)
        workers = max(1, min(_positive_int("workers", workers), n))
        res = solve_pool(model, g, s, pb, newton,
                         QueueOptions(chunk_size=chunk_size, workers=workers, show=show),
                         WarmStart(neighbours=True) if warm_start else None)
        return res.solution, res.done
    if warm_start:
        raise ValueError("warm_start needs driver='queue'")
    return solve_while(model, g, s, pb, newton, chunk_size=chunk_size, show=show)


_WHILE = {}


def _while_executable(model, newton, lanes, example):
    key = (model, newton, lanes)
    if key not in _WHILE:
        fn = jax.vmap(lambda x, s, p: solve_cycle(model, x, s, p, newton))
        _WHILE[key] = compile_program(fn, example, compiler_options(lanes),
                                      key_parts=("gait.while", model_key(model), newton, lanes))
    return _WHILE[key]


def solve_while(model, x0, solved0, params, newton, *, chunk_size=64, show=False):
    """The ``"while"`` driver: chunks of ``chunk_size`` lanes, each one vmapped
    ``lax.while_loop`` Newton solve (:func:`~jaxgait.gait.solve_cycle`).  Ctrl-C stops
    between chunks.  **Returns** ``(CycleSolution of numpy arrays, done)``."""
    n = x0.shape[0]
    lanes = lane_bucket(n, chunk_size)
    p_leaves, p_def = jax.tree.flatten(params)
    parts, done = [], np.zeros(n, bool)
    bar = progress_bar(None, desc="steady cycles", unit="cycle", disable=not show, total=n)
    try:
        for start in range(0, n, lanes):
            idx = np.arange(start, min(n, start + lanes))
            pad = np.concatenate([idx, np.full(lanes - len(idx), idx[0])])
            args = (x0[pad], solved0[pad], jax.tree.unflatten(p_def, [a[pad] for a in p_leaves]))
            fn = _while_executable(model, newton, lanes, args)
            parts.append((idx, jax.tree.map(lambda a: np.asarray(a)[: len(idx)], fn(*args))))
            done[idx] = True
            bar.update(len(idx))
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
    if not parts:
        one = jax.tree.unflatten(p_def, [a[0] for a in p_leaves])
        shape = jax.eval_shape(lambda: solve_cycle(model, x0[0], solved0[0], one, newton))
        out = jax.tree.map(lambda s: np.zeros((n,) + s.shape, s.dtype), shape)
    else:
        out = jax.tree.map(lambda a: np.zeros((n,) + a.shape[1:], a.dtype), parts[0][1])
    leaves, odef = jax.tree.flatten(out)
    for idx, part in parts:
        for a, b in zip(leaves, jax.tree.leaves(part)):
            a[idx] = b
    for a in leaves:
        if a.dtype.kind in "fc":
            a[~done] = np.nan
    out = jax.tree.unflatten(odef, leaves)
    if not done.all():
        st, gait = np.array(out.status), np.array(out.gait)
        st[~done] = int(Status.INTERRUPTED)
        gait[~done] = -1  # no cycle, no gait label
        out = eqx.tree_at(lambda c: (c.status, c.gait), out, (st, gait))
    return out, done

