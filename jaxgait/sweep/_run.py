"""Running a sweep: a :class:`~._plan.SweepPlan` carried out chunk by chunk through
:func:`jaxgait.gait.find_cycle` into a zarr store, resumable, with warm-started grids, by the
plan's executor (:mod:`._executors`, :mod:`._dask`)."""
from __future__ import annotations

import os
import warnings

import numpy as np

from ..gait import GaitModel, NewtonOptions
from . import _levels, _store
from ._define import SweepDefinition
from ._job import GRID_WARM_TRIALS, _Job
from ._plan import SweepOptions, SweepPlan, plan_sweep

__all__ = ["execute_sweep", "run_sweep"]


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
    - the options, each explained at :class:`SweepOptions` (``plan_sweep`` takes them as one):
      ``chunk_size`` (points per chunk: one ``find_cycle`` call, one zarr chunk, the unit of
      resumption), ``warm_start`` (grids: ``"multilevel"``, the default on two or more
      axes; ``"rows"``; ``False``) with ``coarse``, ``predictor``, ``retry_cold``,
      ``stop_hopeless`` and ``warm_trials``; ``driver``, ``newton``, ``lanes``, ``threads``
      (as :func:`~jaxgait.gait.find_cycle`; ``driver="sharded"``: each chunk over every
      local device); ``workers`` or ``scheduler`` (the chunks on Dask); ``overwrite``.
    - ``progress``: a progress bar (points done, rate, time left; default: more than one
      chunk); ``callback(info)`` after each chunk is stored (``info``: ``chunk``,
      ``n_chunks``, ``points_done``, ``points``).

    A store that already holds this sweep (same definition, model, parameters and options) is
    resumed: finished chunks are kept, the rest computed, and the finished store equals that
    of an uninterrupted run.  Ctrl-C abandons the chunk in progress (on Dask: cancels the
    chunks not finished); the finished chunks stay in the store (a warning says how many
    points are done); so does a SIGTERM inside :func:`jaxgait.sigterm_as_interrupt`.  Every
    refusal (``ValueError``: :func:`plan_sweep`) comes before anything is computed or
    written.  ``run_sweep`` is :func:`plan_sweep` (the same arguments; the options as one
    :class:`SweepOptions`) then :func:`execute_sweep` (the plan's executor: this process
    chunk by chunk, level by level, or Dask).
    """
    plan = plan_sweep(model, params, definition, path, SweepOptions(
        pinned_value=pinned_value, chunk_size=chunk_size, warm_start=warm_start, coarse=coarse,
        predictor=predictor, retry_cold=retry_cold, stop_hopeless=stop_hopeless,
        warm_trials=warm_trials, driver=driver, newton=newton, lanes=lanes, threads=threads,
        workers=workers, scheduler=scheduler, overwrite=overwrite))
    return _execute(plan, progress, callback)


def execute_sweep(plan: SweepPlan, *, progress: bool | None = None, callback=None):
    """Carry out the :class:`SweepPlan` ``plan`` (:func:`plan_sweep`): open (create, or
    resume) its store, solve the chunks not done by the plan's executor, and **return** the
    store as an :class:`xarray.Dataset` (:func:`open_sweep`).  ``progress``, ``callback``:
    as :func:`run_sweep`.  Executed again, a plan resumes its store (a finished one is read
    back, nothing computed; with ``overwrite`` it is computed again)."""
    if not isinstance(plan, SweepPlan):
        raise ValueError(f"plan must be a SweepPlan (jaxgait.sweep.plan_sweep), got "
                         f"{type(plan).__name__}")
    return _execute(plan, progress, callback)


def _execute(plan: SweepPlan, progress, callback):
    """:func:`execute_sweep` (its warnings point at the caller of ``execute_sweep`` or
    ``run_sweep``)."""
    g, done = _open_store(plan)
    job = _job_of(plan)
    bar = _Progress(job, done, progress, callback)
    try:
        interrupted = not plan.executor.run(job, g, done, bar.finished)
    finally:
        bar.close()
    if done.all():
        _store.mark_complete(plan.path)
    if interrupted:
        warnings.warn(f"sweep interrupted: {bar.points_done} of {plan.n_points} points done "
                      f"and kept in {plan.path!r}; run the same sweep again to resume",
                      stacklevel=3)
    return _store.open_sweep(plan.path)


def _open_store(plan: SweepPlan):
    """The plan's store opened for writing (created, or resumed: every finished chunk
    checked, the damaged ones and those not done made unwritten, flag then files, so that
    they are computed as any chunk not done); **returns** ``(group, done per chunk)``."""
    o, path = plan.options, plan.path
    resuming = not o.overwrite and os.path.isdir(path) and bool(os.listdir(path))
    g = _store.open_for_writing(path, plan.identity, plan.meta, plan.pts,
                                plan.definition.names, plan.chunk, plan.model.state_size,
                                o.overwrite, plan.grid_index)
    done = np.zeros(plan.n_chunks, bool)
    if resuming:
        report = _store.check_for_resuming(g, path)
        if report.damaged or report.arrays:
            k = len(report.damaged)
            warnings.warn(_store.DamagedStoreWarning(
                f"{report.damage_words()}: " + (f"computing {k} chunk{'s' * (k != 1)} again"
                                                if k else "the definition's arrays rebuilt"),
                sorted(report.damaged)), stacklevel=4)
        _store.reset_unfinished(g, path, report, plan.pts, plan.definition.names,
                                plan.grid_index)
        done = report.done.copy()
    return g, done


def _job_of(plan: SweepPlan) -> _Job:
    """The job of the plan: what every executor (and each Dask worker) solves chunks by."""
    o = plan.options
    kw = {"driver": o.driver, "newton": o.newton, "workers": plan.threads}
    if o.lanes is not None:
        kw["chunk_size"] = o.lanes
    return _Job(plan.model, plan.params, plan.definition, plan.pts, plan.pinned,
                bool(plan.warm_start), bool(o.retry_cold), plan.row, kw, plan.chunk,
                os.path.abspath(plan.path), plan.order, plan.grid_index, plan.coarse,
                o.predictor, o.stop_hopeless if o.retry_cold else False, plan.warm_trials)


class _Progress:
    """The progress bar (points done, rate, time left; default: more than one chunk) and
    ``callback(info)`` after each chunk is stored: :meth:`finished` marks chunk ``c`` done."""

    def __init__(self, job, done, progress, callback):
        from tqdm.auto import tqdm

        self.job, self.done, self.callback = job, done, callback
        self.n = job.pts.shape[0]
        self.points_done = int(sum(job.points_in(c) for c in np.flatnonzero(done)))
        show = progress if progress is not None else len(done) > 1
        self.bar = tqdm(total=self.n, initial=self.points_done, desc="sweep", unit="point",
                        disable=not show, leave=False, smoothing=0.1)

    def finished(self, c):
        self.done[c] = True
        self.points_done += self.job.points_in(c)
        self.bar.update(self.job.points_in(c))
        if self.callback is not None:
            self.callback({"chunk": c, "n_chunks": len(self.done),
                           "points_done": self.points_done, "points": self.n})

    def close(self):
        self.bar.close()
