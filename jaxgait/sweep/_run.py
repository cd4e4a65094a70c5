"""Running a sweep: chunk by chunk through :func:`jaxgait.gait.find_cycle` into a zarr store,
resumable, with warm-started grids."""
from __future__ import annotations

import dataclasses
import json
import os
import types
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate
from .._status import Status, codes_of_kind
from ..gait import GaitModel, NewtonOptions, find_cycle
from ..gait._api import DRIVERS, _positive_int, batch_size, default_guesses
from ..gait._queue import WARM_TRIALS, _bucket, solve_queue
from . import _levels, _store
from ._define import SweepDefinition
from ._sharded import device_lanes, solve_sharded

#: Newton trials a multilevel grid's warm start gets before it counts as failed (``run_sweep``'s
#: ``warm_trials``).  Measured on the 100 × 100 atlas (``benchmarks/bench_sweep.py --study
#: restarts``; README, Sweeps): 3 / 4 / 6 / 8 / 10 / 12 trials gave 6.82 / 5.79 / 3.98 /
#: 3.73 / 3.65 / 3.67 trials per point and 7,459 / 8,374 / 9,424 / 9,639 / 9,699 / 9,672
#: cycles: a cubic guess that works can need 5–10 trials near a fold, and each one given
#: up costs a cold solve (~20 trials) that often finds another cycle.
GRID_WARM_TRIALS = 10

#: statuses whose numbers are a converged cycle (kind ok or flag): warm starts come from these
CONVERGED = codes_of_kind("ok") + codes_of_kind("flag")


def _check_names(model: GaitModel, d: SweepDefinition):
    allowed = tuple(model.param_names) + ((model.pinned_name,) if model.pinned_name else ())
    for name in d.names:
        if model.solved is not None and name == model.solved:
            raise ValueError(f"parameter {name!r} is solved for by {type(model).__name__} and "
                             f"cannot be swept; sweep one of {', '.join(allowed)}")
        if name not in allowed:
            raise ValueError(f"unknown parameter {name!r} for {type(model).__name__}; known: "
                             f"{', '.join(allowed)}")
    if len(set(d.names)) != len(d.names):
        raise ValueError(f"a parameter is swept twice: {d.names}")


def _jsonable(v):
    a = np.asarray(v)
    if a.dtype.kind in "biuf":
        return a.tolist()
    return repr(v)


def _identity(model, params, pinned, d, chunk, warm, retry, newton, driver):
    leaves = jax.tree_util.tree_flatten_with_path(params)[0]
    return {"definition": json.loads(d.to_json()),
            "model": f"{type(model).__module__}.{type(model).__qualname__}",
            "model_options": repr(model),
            "params": {jax.tree_util.keystr(k): _jsonable(v) for k, v in leaves},
            "pinned_value": pinned, "chunk": chunk, "warm_start": warm, "retry_cold": retry,
            "newton": dataclasses.asdict(newton), "driver": driver}


def _batch_params(model, params, d, pts):
    n = pts.shape[0]
    p = jax.tree.map(lambda a: np.broadcast_to(np.asarray(a, np.float64), (n,)).copy(), params)
    for j, name in enumerate(d.names):
        if name != model.pinned_name:
            p = model.set_param(p, name, pts[:, j].copy())
    return p


def _pinned_values(model, d, pts, pinned):
    if model.pinned is None:
        return None
    if model.pinned_name in d.names:
        return pts[:, d.names.index(model.pinned_name)].copy()
    return np.full(pts.shape[0], pinned)


def _scalar_outputs(model, stride, params) -> dict:
    """The model's family outputs (or every float scalar leaf of the stride outputs) that are
    one float per point."""
    fo = jax.vmap(model.family_outputs)(stride, jax.tree.map(jnp.asarray, params))
    if fo:
        items = list(fo.items())
    else:
        items = [(jax.tree_util.keystr(k), v)
                 for k, v in jax.tree_util.tree_flatten_with_path(stride)[0]]
    out = {}
    for k, v in items:
        v = np.asarray(v)
        if v.ndim == 1 and v.dtype.kind == "f":
            name = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in str(k)).strip("_")
            out[name or "output"] = v.astype(np.float64)
    return out


class _Interrupted(Exception):
    pass


def _solve(model, params, pv, guess, solved_guess, kw, size, partial=False):
    """``find_cycle`` on ``size`` problems at least (the rest: copies of the first, results
    dropped), so that every call of a sweep runs the same compiled executables.  An
    interrupted call raises ``_Interrupted`` (``partial``: returns what it solved, the rest
    with status ``INTERRUPTED``)."""
    n = guess.shape[0]
    if kw["driver"] == "queue" and size is None:
        return _solve_queue(model, params, pv, guess, solved_guess, kw, partial)
    size = size or 1
    if kw["driver"] == "sharded":
        size = device_lanes(max(size, n))
    pad = np.concatenate([np.arange(n), np.zeros(max(0, size - n), int)])
    if kw["driver"] == "sharded":
        x0 = guess[pad].copy()
        if pv is not None:  # the pinned entry of the guess is the point's pinned value
            x0[:, model.pinned] = pv[pad]
        s = solved_guess if model.solved is not None else np.zeros(n)
        sol = solve_sharded(model, x0, s[pad], _take(params, pad), kw["newton"])
        return jax.tree.map(lambda a: a[:n], sol)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="interrupted:")
        sol = find_cycle(model, _take(params, pad), None if pv is None else pv[pad],
                         guess=guess[pad],
                         solved_guess=solved_guess[pad] if model.solved is not None else None,
                         progress=False, **kw)
    sol = jax.tree.map(lambda a: np.asarray(a)[:n], sol)
    if not partial and np.any(sol.status == Status.INTERRUPTED):
        raise _Interrupted
    return sol


def _solve_queue(model, params, pv, guess, solved_guess, kw, partial, warm=None, info=None,
                 no_retry=None, warm_trials=WARM_TRIALS):
    """The work-queue driver on the whole batch with a fixed lane count (``kw``'s
    ``chunk_size``, default 64): a batch of any size runs the executables of every other
    (a few problems: idle lanes, not padded copies solved in full).  ``warm``: ``(x, solved,
    use)``, warm starts solved again from ``guess`` in the same pool if they fail
    (``solve_queue``'s ``warm_guess``)."""
    n = guess.shape[0]
    lanes = kw.get("chunk_size") or 64
    x0 = np.array(guess, np.float64)
    if model.pinned is not None:
        x0[:, model.pinned] = pv
    s = (np.asarray(solved_guess, np.float64) if model.solved is not None else np.zeros(n))
    pb = jax.tree.map(lambda a: np.broadcast_to(np.asarray(a, np.float64), (n,)), params)
    sol, _ = solve_queue(model, x0, s, pb, kw["newton"], chunk_size=lanes,
                         workers=max(1, min(kw.get("workers") or 1, n)), lanes=lanes,
                         warm_guess=warm, warm_trials=warm_trials, info=info,
                         no_retry=no_retry)
    sol = jax.tree.map(np.asarray, sol)
    if not partial and np.any(sol.status == Status.INTERRUPTED):
        raise _Interrupted
    return sol


def _lanes(driver, chunk, lanes, workers):
    """The lanes of ``find_cycle``'s calls on a chunk (as its drivers choose them)."""
    cap = 64 if lanes is None else lanes
    if driver == "while":
        return _bucket(chunk, cap)
    w = max(1, min(workers if workers is not None else min(os.cpu_count() or 1, 8), chunk))
    return _bucket(-(-chunk // w), cap)


def _take(tree, idx):
    return jax.tree.map(lambda a: a[idx], tree)


def _solve_chunk(model, g, d, pts, idx, params, pinned, warm, retry, row, kw, chunk):
    """Solve the points ``idx``: warm-started from the store's rows ``k − 1``, ``k − 2``
    (grid index along the first axis) where those converged."""
    p = _batch_params(model, params, d, pts[idx])
    pv = _pinned_values(model, d, pts[idx], pinned)
    g0, s0 = default_guesses(model, p, pv)
    guess, sguess = g0.copy(), s0.copy()
    start = np.zeros(len(idx), np.int32)
    if warm:
        k = idx // row
        v = pts[:, 0]
        i1, i2 = idx - row, idx - 2 * row
        x1, s1, st1 = _store.read_points(g, i1[k >= 1])
        ok1 = np.zeros(len(idx), bool)
        ok1[k >= 1] = np.isin(st1, CONVERGED) & (i1[k >= 1] < idx[0])
        ok2 = np.zeros(len(idx), bool)
        if np.any(k >= 2):
            _, _, st2 = _store.read_points(g, i2[k >= 2])
            ok2[k >= 2] = np.isin(st2, CONVERGED) & (i2[k >= 2] < idx[0])
        ok2 &= ok1
        X1 = np.zeros_like(guess)
        S1 = np.zeros(len(idx))
        X1[k >= 1], S1[k >= 1] = x1, s1
        guess[ok1], sguess[ok1] = X1[ok1], S1[ok1]
        start[ok1] = 1
        if np.any(ok2):
            x2, s2, _ = _store.read_points(g, i2[ok2])
            t = ((v[idx[ok2]] - v[i1[ok2]]) / (v[i1[ok2]] - v[i2[ok2]]))[:, None]
            guess[ok2] = X1[ok2] + t * (X1[ok2] - x2)
            sguess[ok2] = S1[ok2] + t[:, 0] * (S1[ok2] - s2)
            start[ok2] = 2
        if model.solved is None:
            sguess = s0
        bad = ~np.all(np.isfinite(guess), axis=1) | ~np.isfinite(sguess)
        guess[bad], sguess[bad], start[bad] = g0[bad], s0[bad], 0
    return _solve_guessed(model, p, pv, guess, sguess, g0, s0, start, kw, chunk,
                          warm and retry)


def _result(sol, iters, start):
    return {"state": sol.state, "solved": sol.solved, "residual": sol.residual,
            "max_magnitude": sol.modes.max_magnitude, "eigenvalues": sol.modes.eigenvalues,
            "mode_labels": sol.modes.labels.astype(np.int32),
            "status": sol.status.astype(np.int32), "iterations": iters,
            "gait": sol.gait.astype(np.int32), "start": start}


def _solve_guessed(model, p, pv, guess, sguess, g0, s0, start, kw, size, retry,
                   partial=False, retry_threads=1):
    """Solve from ``guess`` (``start`` > 0: a warm start) and, with ``retry``, the warm
    starts that did not converge again from the default guess ``g0``, ``s0``.  **Returns**
    ``(res, outputs)`` as stored (``partial``: see :func:`_solve`)."""
    start = start.copy()
    sol = _solve(model, p, pv, guess, sguess, kw, size, partial)
    iters = np.asarray(sol.iterations, np.int32).copy()
    if retry:
        again = (start > 0) & ~np.isin(sol.status, CONVERGED) & (sol.status
                                                                != Status.INTERRUPTED)
        if np.any(again) and retry_threads is None:  # as the first call
            cold = _solve(model, _take(p, again), None if pv is None else pv[again], g0[again],
                          s0[again], kw, size, partial)
        elif np.any(again):
            # one worker on the chunk's lane count: the executables already compiled
            lanes = (size if kw["driver"] == "sharded" else
                     _lanes(kw["driver"], size, kw.get("chunk_size"), kw.get("workers")))
            cold = _solve(model, _take(p, again), None if pv is None else pv[again], g0[again],
                          s0[again], dict(kw, workers=1, chunk_size=lanes), lanes, partial)
        if np.any(again):
            leaves, tdef = jax.tree.flatten(sol)
            leaves = [np.array(a) for a in leaves]
            for a, b in zip(leaves, jax.tree.leaves(cold)):
                a[again] = b
            sol = jax.tree.unflatten(tdef, leaves)
            iters[again] += np.asarray(cold.iterations, np.int32)
            start[again] = 3
    res = {"state": sol.state, "solved": sol.solved, "residual": sol.residual,
           "max_magnitude": sol.modes.max_magnitude, "eigenvalues": sol.modes.eigenvalues,
           "mode_labels": sol.modes.labels.astype(np.int32), "status": sol.status.astype(np.int32),
           "iterations": iters, "gait": sol.gait.astype(np.int32), "start": start}
    return res, _scalar_outputs(model, sol.stride, p)


def check_sweep(model: GaitModel, params, definition: SweepDefinition, path, *,
                pinned_value=None, chunk_size: int = 64, warm_start=None,
                coarse: int = _levels.COARSE, predictor: str = "cubic",
                retry_cold: bool = True, stop_hopeless=True,
                warm_trials: int = GRID_WARM_TRIALS, driver: str = "queue",
                newton: NewtonOptions = NewtonOptions(), threads=None, workers=None,
                scheduler=None, overwrite: bool = False):
    """Every refusal of :func:`run_sweep` (same arguments), before anything is computed or
    written: the arguments, the names swept, the store's path (writable; a store of another
    sweep there without ``overwrite``), the memory its set-up needs, every point's
    parameters through the model's checks.  **Returns** what ``run_sweep`` goes on with (a
    namespace: ``path``, ``chunk``, ``pts``, ``identity``, ``meta``, …); raises
    ``ValueError`` naming the problem."""
    from .. import __version__

    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if not isinstance(definition, SweepDefinition):
        raise ValueError("definition must be a SweepDefinition (jaxgait.sweep.grid, "
                         "latin_hypercube or random_sample)")
    if workers is not None and scheduler is not None:
        raise ValueError("give workers (an embedded LocalCluster) or scheduler (an existing "
                         "Dask cluster), not both")
    if workers is not None:
        workers = _positive_int("workers", workers)
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler):
        raise ValueError(f"scheduler must be a Dask scheduler address such as "
                         f"'tcp://host:8786', got {scheduler!r}")
    if threads is not None:
        threads = _positive_int("threads", threads)
    if driver not in DRIVERS + ("sharded",):
        raise ValueError(f"driver must be one of {DRIVERS + ('sharded',)}, got {driver!r}")
    _validate.model_params(model, params)  # a pytree of numbers with the model's names
    _check_names(model, definition)
    path = _store.check_path(path)
    _validate.writable_dir(path, "path")
    chunk = _positive_int("chunk_size", chunk_size)
    if batch_size(params) is not None:
        raise ValueError("params must be unbatched: the sweep definition gives the batch")
    is_grid = definition.kind == "grid"
    if warm_start is None:
        warm_start = is_grid and len(definition.names) >= 2
    if warm_start not in (False, True, "rows", "multilevel"):
        raise ValueError(f"warm_start must be 'multilevel' (or True), 'rows' or False, got "
                         f"{warm_start!r}")
    if warm_start and not is_grid:
        raise ValueError("warm_start needs a grid (samples have no neighbours to start from)")
    order = None if not warm_start else "rows" if warm_start == "rows" else "multilevel"
    coarse = _levels.check_coarse(coarse)
    if stop_hopeless not in (True, False, "propagate"):
        raise ValueError(f"stop_hopeless must be True, False or 'propagate', got "
                         f"{stop_hopeless!r}")
    warm_trials = _positive_int("warm_trials", warm_trials)
    if predictor not in ("cubic", "linear"):
        raise ValueError(f"predictor must be 'cubic' or 'linear', got {predictor!r}")
    row = int(np.prod(definition.shape[1:])) if is_grid else 1
    if order == "rows":
        chunk = min(chunk, row)
    if model.pinned is None:
        if pinned_value is not None:
            raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value "
                             "must be None")
        pinned = None
    else:
        pinned = float(_validate.pinned(model, model.default_pinned if pinned_value is None
                                        else pinned_value, batch=False))
    check_memory(model, params, definition)
    pts = definition.points()
    # the whole sweep's parameters through the model's checks, before anything is written
    model.validate(_batch_params(model, params, definition, pts))
    pv = _pinned_values(model, definition, pts, pinned)
    if pv is not None:
        lo, hi = model.pinned_range
        if np.any(pv <= lo) or np.any(pv >= hi):
            raise ValueError(f"{model.pinned_name} must lie in ({lo:g}, {hi:g}); the sweep "
                             f"reaches {pv.min():g} … {pv.max():g}")
    # (a rows-order store keeps warm_start: true, as before the multilevel order existed)
    identity = _identity(model, params, pinned, definition, chunk,
                         order if order == "multilevel" else bool(order), bool(retry_cold),
                         newton, driver)
    grid_index = None
    if order == "multilevel":
        identity["coarse"] = coarse
        if predictor != "linear":  # (stores of the multilinear guesses keep their identity)
            identity["predictor"] = predictor
        if stop_hopeless and retry_cold:
            identity["stop_hopeless"] = stop_hopeless
        identity["warm_trials"] = warm_trials
        grid_index, _ = _levels.level_order(definition.shape, coarse)
        pts = pts[grid_index]
    meta = {"definition": definition.to_json(), "jaxgait_version": __version__,
            "model": identity["model"], "state_names": list(model.state_names),
            "solved_name": model.solved, "pinned_name": model.pinned_name,
            "mode_names": list(model.mode_names), "gait_names": list(model.gait_names)}
    if not overwrite:
        _check_store(path, identity)
    return types.SimpleNamespace(
        path=path, chunk=chunk, warm_start=warm_start, order=order, coarse=coarse,
        warm_trials=warm_trials, threads=threads, row=row, pinned=pinned, pts=pts,
        identity=identity, grid_index=grid_index, meta=meta)


def _check_store(path, identity):
    """A store of another sweep at ``path`` (what ``_store.open_for_writing`` refuses without
    ``overwrite``), found before any work."""
    if not (os.path.isdir(path) and os.listdir(path)):
        return
    if not _store._is_sweep(path):
        raise ValueError(f"path {path!r} exists and is not a jaxgait sweep store (use "
                         "another path, or overwrite=True)")
    import zarr

    old = json.loads(zarr.open_group(path, mode="r").attrs["identity"])
    diff = sorted(k for k in set(old) | set(identity)
                  if json.dumps(old.get(k), sort_keys=True)
                  != json.dumps(identity.get(k), sort_keys=True))
    if diff:
        raise ValueError(f"the store at {path!r} holds a different sweep (differs in "
                         f"{', '.join(diff)}); use another path, or overwrite=True")


def setup_bytes(n_points: int, n_names: int, n_param_leaves: int) -> int:
    """Bytes of the arrays a sweep of ``n_points`` points over ``n_names`` names builds
    before its first chunk (:func:`check_sweep`): the points (and a grid's mesh), every
    point's parameters (``n_param_leaves`` float64 each), the pinned values, the store's
    order."""
    return 8 * int(n_points) * (3 * int(n_names) + int(n_param_leaves) + 2)


def check_memory(model: GaitModel, params, definition: SweepDefinition):
    """Refuse (``ValueError``, with the numbers) a sweep whose set-up
    (:func:`setup_bytes`) would not fit in the memory available now."""
    need = setup_bytes(definition.size, len(definition.names), len(jax.tree.leaves(params)))
    shape = " × ".join(str(k) for k in definition.shape)
    _validate.fits_in_memory(need, f"a sweep of {definition.size:,} points ({shape})",
                             "sweep fewer points, or split the sweep into several")


def run_sweep(model: GaitModel, params, definition: SweepDefinition, path, *,
              pinned_value=None, chunk_size: int = 64, warm_start: bool | str | None = None,
              coarse: int = _levels.COARSE, predictor: str = "cubic", retry_cold: bool = True,
              stop_hopeless: bool | str = True, warm_trials: int = GRID_WARM_TRIALS,
              driver: str = "queue",
              newton: NewtonOptions = NewtonOptions(), lanes: int | None = None,
              threads: int | None = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool | None = None, callback=None,
              overwrite: bool = False):
    """Solve the steady cycles of ``model`` at every point of ``definition`` into the zarr
    store at ``path``, chunk by chunk; **returns** the store as an :class:`xarray.Dataset`
    (:func:`open_sweep`).  Only converged points carry results (the rule of
    :class:`~jaxgait.gait.CycleSolution`): a failed point's state, solved parameter,
    eigenvalues, ``max_magnitude`` and outputs are NaN, its ``status`` says why.

    **Arguments:**

    - ``model``: any :class:`~jaxgait.gait.GaitModel`; ``params``: its parameters (unbatched),
      the base of every point (swept names overwritten); ``pinned_value``: the pinned
      coordinate's value where it is not swept (default ``model.default_pinned``).
    - ``definition``: :func:`grid`, :func:`latin_hypercube` or :func:`random_sample` over
      names from ``model.param_names`` and ``model.pinned_name``.
    - ``chunk_size``: points per chunk (one ``find_cycle`` call, one zarr chunk, the unit of
      resumption).
    - ``warm_start`` (grids only): ``"multilevel"`` (or ``True``; the default on grids of two
      or more axes): a coarse sub-grid (every ``coarse``-th index on each axis, a power of
      two) from the default guess, then each finer level (the spacing halved) as one big
      batch whose guesses are interpolated from the converged corners of the coarser cells
      (:mod:`jaxgait.sweep._levels`; the store holds the points level by level, its
      ``grid_index`` array maps them to the grid).  ``predictor="cubic"`` (default): a
      point whose tensor-product cubic stencil (:func:`~._levels.cell_stencil`: the cell's
      corners and their outer lattice neighbours, 4 per axis, fewer where the axis ends)
      converged everywhere starts from the cubic interpolation (O(h⁴) in the coarser
      spacing; ``start`` 6), the others from the multilinear one of the converged corners
      (``"linear"``: always the multilinear one, O(h²)).  ``"rows"``: the grid is solved in rows
      along its first axis; a point of row ``k`` starts from its row-``(k − 1)`` neighbour's
      cycle, extrapolated by a secant from row ``k − 2`` when both converged, else from the
      model's default guess; the chunk size is capped at the row length (the product of the
      other axes) so that every neighbour is solved first.  ``False``: every point from the
      default guess.  ``retry_cold``: a point whose warm start did not converge is solved
      again from the default guess (its iterations count both).  ``stop_hopeless``
      (multilevel, with ``retry_cold``, queue driver): not where a corner of its coarser
      cell was already solved from the default guess and failed (there the cold solve
      rarely converges: on the 100 × 100 atlas 86 of 440 such retries did, using 11,760
      trials); it keeps the warm solve's status after
      ``warm_trials`` trials (``start`` 7).  ``"propagate"``: a
      corner not solved again counts as failed cold too (fewer trials, fewer cycles:
      README, Sweeps).  ``warm_trials`` (multilevel, queue driver; default
      :data:`GRID_WARM_TRIALS`, 10): the Newton trials a warm start gets before it counts as
      failed (most cubic guesses converge in 2–3, but fewer than 10 trials gave up on enough
      slow ones to cost more trials and fewer cycles on the atlas).
    - ``driver``, ``newton``, ``lanes`` (``find_cycle``'s ``chunk_size``), ``threads``
      (``find_cycle``'s ``workers``: threads of its queue in each process; default the CPU
      count, at most 8, or 1 on Dask workers): as :func:`~jaxgait.gait.find_cycle`; or
      ``driver="sharded"``: each chunk's batch split over every local device with
      :mod:`jax.sharding` (the ``"while"`` kernel, one ``lax.while_loop`` per lane; the
      results equal those on one device).
    - ``workers``: solve the chunks on an embedded :class:`dask.distributed.LocalCluster` of
      ``workers`` processes (one thread each); ``scheduler``: on an existing Dask cluster
      (``"tcp://host:8786"``; the store's path must then be on a file system every worker
      sees).  Workers solve disjoint chunks and write them into the store themselves (the
      same chunk protocol: arrays first, the done flag last), so the store equals a
      single-process one and resumes the same way; each worker compiles the kernels once and
      shares JAX's persistent compilation cache directory when this process enabled it
      (:func:`jaxgait.enable_compile_cache`).  A warm-started grid's chunk waits for the
      chunks holding its sources: in the multilevel order every chunk of the coarser levels
      (the chunks of a level run in parallel; each chunk is one ``find_cycle`` call, so give
      large chunks), in the row order its neighbours' rows (for parallel rows give
      ``chunk_size`` at most the row length over the number of workers).  See :mod:`jaxgait.sweep._dask`.
    - ``progress``: a progress bar (points done, rate, time left; default: more than one
      chunk); ``callback(info)`` after each chunk is stored (``info``: ``chunk``,
      ``n_chunks``, ``points_done``, ``points``).
    - ``overwrite``: replace a store of another sweep at ``path``.

    A store that already holds this sweep (same definition, model, parameters and options) is
    resumed: finished chunks are kept, the rest computed, and the finished store equals that
    of an uninterrupted run.  Ctrl-C abandons the chunk in progress (on Dask: cancels the
    chunks not finished); the finished chunks stay in the store (a warning says how many
    points are done); so does a SIGTERM inside :func:`jaxgait.sigterm_as_interrupt`.  Every
    refusal (``ValueError``: :func:`check_sweep`) comes before anything is computed or
    written.
    """
    ok = check_sweep(model, params, definition, path, pinned_value=pinned_value,
                     chunk_size=chunk_size, warm_start=warm_start, coarse=coarse,
                     predictor=predictor, retry_cold=retry_cold, stop_hopeless=stop_hopeless,
                     warm_trials=warm_trials, driver=driver, newton=newton, threads=threads,
                     workers=workers, scheduler=scheduler, overwrite=overwrite)
    (path, chunk, warm_start, order, coarse, warm_trials, threads, row, pinned, pts, identity,
     grid_index, meta) = (ok.path, ok.chunk, ok.warm_start, ok.order, ok.coarse,
                          ok.warm_trials, ok.threads, ok.row, ok.pinned, ok.pts, ok.identity,
                          ok.grid_index, ok.meta)
    resuming = not overwrite and os.path.isdir(path) and bool(os.listdir(path))
    g = _store.open_for_writing(path, identity, meta, pts, definition.names, chunk,
                                model.state_size, overwrite, grid_index)
    n, n_chunks = pts.shape[0], -(-pts.shape[0] // chunk)
    done = np.zeros(n_chunks, bool)
    if resuming:  # every finished chunk checked; the damaged ones and those not done made
        # unwritten (flag, then files), so that they are computed as any chunk not done
        report = _store.check_for_resuming(g, path)
        if report.damaged or report.arrays:
            k = len(report.damaged)
            warnings.warn(_store.DamagedStoreWarning(
                f"{report.damage_words()}: " + (f"computing {k} chunk{'s' * (k != 1)} again"
                                                if k else "the definition's arrays rebuilt"),
                sorted(report.damaged)), stacklevel=2)
        _store.reset_unfinished(g, path, report, pts, definition.names, grid_index)
        done = report.done.copy()
    distributed = workers is not None or scheduler is not None
    if threads is None:
        threads = 1 if distributed else min(os.cpu_count() or 1, 8)
    kw = {"driver": driver, "newton": newton, "workers": threads}
    if lanes is not None:
        kw["chunk_size"] = lanes
    job = _Job(model, params, definition, pts, pinned, bool(warm_start), bool(retry_cold), row,
               kw, chunk, os.path.abspath(path), order, grid_index, coarse, predictor,
               stop_hopeless if retry_cold else False, warm_trials)
    from tqdm.auto import tqdm

    points_done = int(sum(job.points_in(c) for c in np.flatnonzero(done)))
    show = progress if progress is not None else n_chunks > 1
    bar = tqdm(total=n, initial=points_done, desc="sweep", unit="point", disable=not show,
               leave=False, smoothing=0.1)

    def finished(c):
        nonlocal points_done
        done[c] = True
        points_done += job.points_in(c)
        bar.update(job.points_in(c))
        if callback is not None:
            callback({"chunk": c, "n_chunks": n_chunks, "points_done": points_done,
                      "points": n})

    try:
        if distributed:
            from ._dask import run_chunks

            interrupted = not run_chunks(job, done, finished, workers=workers,
                                         scheduler=scheduler)
        elif order == "multilevel":
            interrupted = not _run_levels(job, g, done, finished)
        else:
            interrupted = not _run_serial(job, g, done, finished)
    finally:
        bar.close()
    if done.all():
        g = _store.reopen(path)
        g.attrs["complete"] = True
    if interrupted:
        warnings.warn(f"sweep interrupted: {points_done} of {n} points done and kept in "
                      f"{path!r}; run the same sweep again to resume", stacklevel=2)
    return _store.open_sweep(path)


def _run_serial(job, g, done, finished) -> bool:
    """The chunks not ``done`` in order, in this process; **returns** False if interrupted."""
    try:
        for c in range(len(done)):
            if done[c]:
                continue
            try:
                res, outs = job.solve(g, c)
            except _Interrupted:
                return False
            _store.write_chunk(g, c, job.chunk, res, outs)
            finished(c)
    except KeyboardInterrupt:
        return False
    return True


def _run_levels(job, g, done, finished) -> bool:
    """A multilevel grid in this process: level by level, the points of the chunks not
    ``done`` in batches of at most :data:`~._levels.LEVEL_BATCH`, each chunk written as soon
    as all its points are solved; **returns** False if interrupted (the chunks complete by
    then are written).  The writes run on a thread while the next batch is solved (on the
    100 × 100 atlas 157 chunk writes took 12 s of a 240 s run, between levels); the chunks
    complete at once (all of the finest level's, at its end) are written together
    (:func:`~._store.write_chunks`: arrays of every chunk, then their done flags); a chunk
    stays in ``local`` (where the guesses read it) until its write has ended."""
    from concurrent.futures import ThreadPoolExecutor

    local, pending = {}, {}
    pos = np.concatenate([job.indices(c) for c in np.flatnonzero(~done)] or [np.zeros(0, int)])
    writer = ThreadPoolExecutor(1, thread_name_prefix="jaxgait-sweep-write")

    batch = [0]

    def flush(wait=False):
        """Write the chunks complete now (on the writer thread); finish those written
        (``wait``: all), and wait for those of the batches before this one, so that a
        chunk is reported done (``finished``: progress, callback) one batch after it is
        complete at the latest."""
        ready = [c for c in sorted(local) if c not in pending and local[c]["have"].all()]
        if ready:  # one write of them all: each contiguous run one setitem per array
            f = writer.submit(_store.write_chunks, g, ready, job.chunk,
                              [local[c]["res"] for c in ready],
                              [local[c]["outs"] for c in ready])
            for c in ready:
                pending[c] = (batch[0], f)
        for c in sorted(pending):
            b, f = pending[c]
            if wait or b < batch[0] or f.done():
                pending.pop(c)
                f.result()
                del local[c]
                finished(c)
        batch[0] += 1

    try:
        try:
            for lev in np.unique(job.level[pos]):
                todo = pos[job.level[pos] == lev]
                for b in range(0, len(todo), _levels.LEVEL_BATCH):
                    ok = job.solve_points(g, todo[b:b + _levels.LEVEL_BATCH], local)
                    flush()
                    if not ok:
                        flush(wait=True)
                        return False
            flush(wait=True)
        except KeyboardInterrupt:
            flush(wait=True)
            return False
    except KeyboardInterrupt:  # (a callback's, while the rest were written)
        for _, f in pending.values():
            f.result()
        return False
    finally:
        writer.shutdown(wait=True)
    return True


@dataclasses.dataclass(eq=False)
class _Job:
    """Everything a process needs to solve a chunk of the sweep (pickled to Dask workers).
    ``pts``: the points in store order; ``order``: ``None`` (cold), ``"rows"`` or
    ``"multilevel"`` (then ``grid_index``: each stored point's C-order grid index, and
    ``coarse``: the coarse level's spacing; see :mod:`._levels`)."""

    model: GaitModel
    params: object
    definition: SweepDefinition
    pts: np.ndarray
    pinned: float | None
    warm: bool
    retry: bool
    row: int
    kw: dict
    chunk: int
    path: str
    order: str | None = None
    grid_index: np.ndarray | None = None
    coarse: int = _levels.COARSE
    predictor: str = "linear"
    stop_hopeless: bool | str = False
    warm_trials: int = GRID_WARM_TRIALS

    @property
    def _cold_starts(self):
        return (0, 3, 7) if self.stop_hopeless == "propagate" else (0, 3)

    def __post_init__(self):
        if self.order == "multilevel":
            shape = self.definition.shape
            self.level = _levels.grid_levels(shape, self.coarse)[0][self.grid_index]
            self.spacings = _levels.grid_levels(shape, self.coarse)[1]
            self.position = np.empty_like(self.grid_index)
            self.position[self.grid_index] = np.arange(len(self.grid_index))
            #: ``find_cycle`` calls padded to this many problems: every call the same lanes
            # (the queue: no padding, a fixed lane count instead; see _solve_queue)
            self.min_batch = {"sharded": self.chunk, "queue": None}.get(
                self.kw["driver"], self.kw.get("chunk_size") or 64)

    def indices(self, c) -> np.ndarray:
        return np.arange(c * self.chunk, min(self.pts.shape[0], (c + 1) * self.chunk))

    def points_in(self, c) -> int:
        return len(self.indices(c))

    def corners(self, idx):
        """Store positions and weights of the coarser-level cell corners of the stored points
        ``idx`` (all of one level ≥ 1)."""
        lev = int(self.level[idx[0]])
        c, w = _levels.cell_corners(self.definition.shape, self.definition.axes,
                                    self.grid_index[idx], lev, self.spacings)
        return self.position[c], w

    def needs(self, c) -> set:
        """The chunks holding chunk ``c``'s warm-start sources (rows k − 1, k − 2, or the
        corners of its points' coarser-level cells), other than ``c``."""
        if not self.warm:
            return set()
        idx = self.indices(c)
        if self.order == "multilevel":  # every coarser point (the nearest-point fallback)
            nb = np.flatnonzero(self.level < self.level[idx].max())
        else:
            nb = np.concatenate([idx - self.row, idx - 2 * self.row])
        return {int(j) for j in np.unique(nb[nb >= 0] // self.chunk)} - {int(c)}

    def solve(self, g, c):
        if self.order == "multilevel":
            local = {}
            if not self.solve_points(g, self.indices(c), local):
                raise _Interrupted
            return local[c]["res"], local[c]["outs"]
        return _solve_chunk(self.model, g, self.definition, self.pts, self.indices(c),
                            self.params, self.pinned, self.warm, self.retry, self.row, self.kw,
                            self.chunk)

    # -- the multilevel order ------------------------------------------------------------
    def _lookup(self, g, local, q, cold=False):
        """``(state, solved, converged)`` at stored positions ``q``: from ``local`` (chunks
        solved here, not yet written) or from the store's finished chunks; with ``cold``
        also ``cold_failed``: not converged from the default guess (``start`` 0, 3; and 7,
        not solved again, with ``stop_hopeless="propagate"``)."""
        x = np.full((q.size, self.model.state_size), np.nan)
        s = np.full(q.size, np.nan)
        ok = np.zeros(q.size, bool)
        cf = np.zeros(q.size, bool)
        c, r = q // self.chunk, q % self.chunk
        here = np.array([int(ci) in local and bool(local[int(ci)]["have"][ri])
                         for ci, ri in zip(c, r)], bool)
        for ci in np.unique(c[here]):
            m = here & (c == ci)
            e = local[int(ci)]["res"]
            x[m], s[m] = e["state"][r[m]], e["solved"][r[m]]
            ok[m] = np.isin(e["status"][r[m]], CONVERGED)
            cf[m] = ~ok[m] & np.isin(e["start"][r[m]], self._cold_starts)
        rest = ~here
        if rest.any():
            done = np.asarray(g["done"][:], bool)
            xs, ss, st, sd = _store.read_points(g, q[rest], start=True)
            fin = done[c[rest]]
            x[rest], s[rest] = xs, ss
            ok[rest] = fin & np.isin(st, CONVERGED)
            cf[rest] = fin & ~ok[rest] & np.isin(sd, self._cold_starts)
        return (x, s, ok, cf) if cold else (x, s, ok)

    def _nearest(self, g, local, idx, lev):
        """For points ``idx`` of level ``lev``: the nearest (in grid index over the axis
        lengths) converged point of the coarser levels.  **Returns** ``((state, solved) of
        the converged coarser points, index into them per point (−1: none))`` or
        ``(None, None)``."""
        from scipy.spatial import cKDTree

        coarser = np.flatnonzero(self.level < lev)
        x, s, ok = self._lookup(g, local, coarser)
        if not ok.any():
            return None, None
        shape = np.array(self.definition.shape)
        scale = 1.0 / np.maximum(shape - 1, 1)

        def coords(pos):
            return np.stack(np.unravel_index(self.grid_index[pos], tuple(shape)), 1) * scale

        _, j = cKDTree(coords(coarser[ok])).query(coords(idx))
        return (x[ok], s[ok]), np.asarray(j, int)

    def _cubic(self, g, local, sub, lev, guess, sguess, start):
        """Where every node of a point's cubic stencil (:func:`~._levels.cell_stencil`)
        converged: its guess from the stencil (``start`` 6), in place."""
        c, w = _levels.cell_stencil(self.definition.shape, self.definition.axes,
                                    self.grid_index[sub], lev, self.spacings)
        q = self.position[c]
        x, s, ok = self._lookup(g, local, q.ravel())
        x = x.reshape(q.shape + (-1,))
        s, ok = s.reshape(q.shape), ok.reshape(q.shape)
        use = np.all(ok | (w == 0), axis=1)
        if not use.any():
            return
        wu = w[use]
        guess[use] = np.einsum("mc,mcn->mn", wu, np.where((wu != 0)[..., None], x[use], 0.0))
        if self.model.solved is not None:
            sguess[use] = np.einsum("mc,mc->m", wu, np.where(wu != 0, s[use], 0.0))
        start[use] = 6

    def _keep(self, local, idx, res, outs):
        for ci in np.unique(idx // self.chunk):
            ci = int(ci)
            m = idx // self.chunk == ci
            r = idx[m] - ci * self.chunk
            if ci not in local:
                n = self.points_in(ci)
                local[ci] = {"have": np.zeros(n, bool), "outs": {},
                             "res": {k: np.zeros((n,) + v.shape[1:], v.dtype)
                                     for k, v in res.items()}}
            e = local[ci]
            for k, v in res.items():
                e["res"][k][r] = v[m]
            for k, v in outs.items():
                e["outs"].setdefault(k, np.full(len(e["have"]), np.nan))[r] = v[m]
            e["have"][r] = res["status"][m] != Status.INTERRUPTED

    def solve_points(self, g, idx, local) -> bool:
        """Solve the stored points ``idx`` level by level (one ``find_cycle`` batch per level,
        the guesses interpolated from the converged corners of the coarser-level cells),
        putting the results into ``local`` (chunk → results); **returns** False if
        interrupted (``local`` then holds the points solved)."""
        model = self.model
        for lev in np.unique(self.level[idx]):
            sub = idx[self.level[idx] == lev]
            pts = self.pts[sub]
            p = _batch_params(model, self.params, self.definition, pts)
            pv = _pinned_values(model, self.definition, pts, self.pinned)
            g0, s0 = default_guesses(model, p, pv)
            guess, sguess = g0.copy(), s0.copy()
            start = np.zeros(len(sub), np.int32)
            hopeless = np.zeros(len(sub), bool)
            if lev > 0 and self.warm:
                q, w = self.corners(sub)
                x, s, ok, cf = self._lookup(g, local, q.ravel(), cold=True)
                x = x.reshape(q.shape + (-1,))
                s, ok = s.reshape(q.shape), ok.reshape(q.shape)
                # a corner whose default-guess solve failed: no second, cold try here
                hopeless = np.any(cf.reshape(q.shape) & (w > 0), axis=1)
                wk = np.where(ok, w, 0.0)
                tot = wk.sum(1)
                has = tot > 0
                wn = wk[has] / tot[has, None]
                guess[has] = np.einsum("mc,mcn->mn", wn, np.where(ok[has, :, None],
                                                                   x[has], 0.0))
                if model.solved is not None:
                    sguess[has] = np.einsum("mc,mc->m", wn, np.where(ok[has], s[has], 0.0))
                full = np.all(ok | (w == 0), axis=1)
                start[has] = np.where(full[has], 4, 5)
                if self.predictor == "cubic":
                    self._cubic(g, local, sub, lev, guess, sguess, start)
                if not has.all():  # no converged corner: the nearest converged coarser point
                    near, src = self._nearest(g, local, sub[~has], lev)
                    if near is not None:
                        m = np.flatnonzero(~has)[src >= 0]
                        guess[m] = near[0][src[src >= 0]]
                        if model.solved is not None:
                            sguess[m] = near[1][src[src >= 0]]
                        start[m] = 1
                bad = ~np.all(np.isfinite(guess), axis=1) | ~np.isfinite(sguess)
                guess[bad], sguess[bad], start[bad] = g0[bad], s0[bad], 0
            if self.kw["driver"] == "queue" and self.retry and np.any(start > 0):
                # warm starts and their cold retries in one pool (no second call's tail)
                info = {}
                give_up = (hopeless & (start > 0)) if self.stop_hopeless else None
                sol = _solve_queue(model, p, pv, g0, s0, self.kw, True,
                                   warm=(guess, sguess, start > 0), info=info,
                                   no_retry=give_up, warm_trials=self.warm_trials)
                start = np.where(info["restarted"], 3, start).astype(np.int32)
                if give_up is not None:
                    start = np.where(give_up & ~np.isin(sol.status, CONVERGED)
                                     & (sol.status != Status.INTERRUPTED), 7,
                                     start).astype(np.int32)
                res = _result(sol, np.asarray(sol.iterations, np.int32).copy(), start)
                outs = _scalar_outputs(model, sol.stride, p)
            else:
                res, outs = _solve_guessed(model, p, pv, guess, sguess, g0, s0, start,
                                           self.kw, self.min_batch, self.retry, partial=True,
                                           retry_threads=None)
            self._keep(local, sub, res, outs)
            if np.any(res["status"] == Status.INTERRUPTED):
                return False
        return True
