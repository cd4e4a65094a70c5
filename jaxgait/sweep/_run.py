"""Running a sweep: chunk by chunk through :func:`jaxgait.gait.find_cycle` into a zarr store,
resumable, with warm-started grids."""
from __future__ import annotations

import dataclasses
import json
import os
import types
import warnings

import jax
import numpy as np

from .. import _validate
from .._validate import positive_int as _positive_int
from .._version import __version__
from ..gait import DRIVERS, GaitModel, NewtonOptions, batch_size, hooks
from . import _levels, _store
from ._define import SweepDefinition
from ._job import CONVERGED, GRID_WARM_TRIALS, _batch_params, _Interrupted, _Job, _pinned_values

__all__ = ["CONVERGED", "GRID_WARM_TRIALS", "check_sweep", "run_sweep", "setup_bytes"]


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
            "mode_names": list(model.mode_names), "gait_names": list(hooks(model).gait_names)}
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

