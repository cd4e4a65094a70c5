"""A sweep's plan: every refusal of :func:`~jaxgait.sweep.run_sweep` and everything it goes on
with, computed before anything is solved or written (:func:`plan_sweep` → :class:`SweepPlan`).

The plan holds the checked arguments (:class:`SweepOptions`), the points in store order, the
store's identity and metadata, the chunking, the memory the set-up needs, what the store on
disk holds (new, resumed, overwritten) and the executor that will solve the chunks
(:mod:`._executors`, :mod:`._dask`).  :func:`~jaxgait.sweep.execute_sweep` carries it out."""
from __future__ import annotations

import dataclasses
import json
import os

import jax
import numpy as np

from .. import _validate
from .._validate import positive_int as _positive_int
from .._version import __version__
from ..gait import DRIVERS, GaitModel, NewtonOptions, batch_size, hooks
from . import _levels, _store
from ._dask import DaskExecutor
from ._define import SweepDefinition
from ._executors import LevelsExecutor, SerialExecutor, SweepExecutor
from ._job import GRID_WARM_TRIALS, _batch_params, _pinned_values

__all__ = ["SweepOptions", "SweepPlan", "plan_sweep", "setup_bytes"]


@dataclasses.dataclass(frozen=True)
class SweepOptions:
    """The options of a sweep (:func:`plan_sweep`; :func:`~jaxgait.sweep.run_sweep` takes
    them as keywords).  Checked by :func:`plan_sweep` (``ValueError`` naming the option), not
    here.

    - ``pinned_value``: the pinned coordinate's value where it is not swept (default
      ``model.default_pinned``).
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
      ``chunk_size`` at most the row length over the number of workers).  The executor:
      :class:`~jaxgait.sweep.DaskExecutor` (:mod:`jaxgait.sweep._dask`).
    - ``overwrite``: replace a store of another sweep at ``path``.
    """

    pinned_value: float | None = None
    chunk_size: int = 64
    warm_start: bool | str | None = None
    coarse: int = _levels.COARSE
    predictor: str = "cubic"
    retry_cold: bool = True
    stop_hopeless: bool | str = True
    warm_trials: int = GRID_WARM_TRIALS
    driver: str = "queue"
    newton: NewtonOptions = NewtonOptions()
    lanes: int | None = None
    threads: int | None = None
    workers: int | None = None
    scheduler: str | None = None
    overwrite: bool = False


@dataclasses.dataclass(frozen=True, eq=False)
class SweepPlan:
    """A checked sweep (:func:`plan_sweep`), ready for :func:`~jaxgait.sweep.execute_sweep`.

    - ``model``, ``params``, ``definition``, ``path``, ``options`` (:class:`SweepOptions` as
      given);
    - resolved: ``chunk`` (points per chunk; capped at the row length in the row order),
      ``warm_start`` (the option, its default resolved), ``order`` (``None`` cold,
      ``"rows"``, ``"multilevel"``), ``coarse``, ``warm_trials``, ``threads`` (the queue's
      threads per process), ``row`` (a grid's row length), ``pinned`` (the pinned value
      where not swept);
    - ``pts``: the points in store order (``grid_index``: each one's C-order grid index, for
      a multilevel grid); ``identity`` (compared on resuming) and ``meta``: the store's
      attributes;
    - ``store``: what the path holds: ``"new"`` (nothing, or an empty directory),
      ``"resume"`` (a store of this same sweep: its finished chunks are kept) or
      ``"overwrite"`` (something else, replaced: ``overwrite=True``);
    - ``setup_bytes``: the memory of the set-up (:func:`setup_bytes`); ``executor``: the
      :class:`~jaxgait.sweep.SweepExecutor` that solves the chunks.

    ``n_points``, ``n_chunks``, :meth:`summary` (JSON) and :meth:`words` (one line) are
    derived from these."""

    model: GaitModel
    params: object
    definition: SweepDefinition
    path: str
    options: SweepOptions
    chunk: int
    warm_start: bool | str
    order: str | None
    coarse: int
    warm_trials: int
    threads: int
    row: int
    pinned: float | None
    pts: np.ndarray
    identity: dict
    grid_index: np.ndarray | None
    meta: dict
    store: str
    setup_bytes: int
    executor: SweepExecutor

    @property
    def n_points(self) -> int:
        return int(self.pts.shape[0])

    @property
    def n_chunks(self) -> int:
        return -(-self.n_points // self.chunk)

    def summary(self) -> dict:
        """The plan as JSON-able values: points, chunks, memory, store, executor."""
        return {"points": self.n_points, "shape": list(self.definition.shape),
                "names": list(self.definition.names), "chunks": self.n_chunks,
                "chunk_size": self.chunk, "order": self.order or "cold",
                "setup_bytes": self.setup_bytes, "store": self.path,
                "store_action": self.store, "executor": self.executor.name,
                "executor_words": self.executor.describe()}

    def words(self) -> str:
        """The plan in one line (``jaxgait sweep`` prints it as the work starts)."""
        what = {"new": "new store", "resume": "resuming the store",
                "overwrite": "replacing what is"}[self.store]
        order = self.order or "cold"
        return (f"{self.n_points:,} points in {self.n_chunks:,} chunks of {self.chunk} "
                f"({order}), set-up {_validate.format_bytes(self.setup_bytes)}; {what} at "
                f"{self.path}; executor: {self.executor.describe()}")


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


def setup_bytes(n_points: int, n_names: int, n_param_leaves: int) -> int:
    """Bytes of the arrays a sweep of ``n_points`` points over ``n_names`` names builds
    before its first chunk (:func:`plan_sweep`): the points (and a grid's mesh), every
    point's parameters (``n_param_leaves`` float64 each), the pinned values, the store's
    order."""
    return 8 * int(n_points) * (3 * int(n_names) + int(n_param_leaves) + 2)


def check_memory(model: GaitModel, params, definition: SweepDefinition) -> int:
    """Refuse (``ValueError``, with the numbers) a sweep whose set-up
    (:func:`setup_bytes`) would not fit in the memory available now; **returns** its
    bytes."""
    need = setup_bytes(definition.size, len(definition.names), len(jax.tree.leaves(params)))
    shape = " × ".join(str(k) for k in definition.shape)
    _validate.fits_in_memory(need, f"a sweep of {definition.size:,} points ({shape})",
                             "sweep fewer points, or split the sweep into several")
    return need


def _options(options, keywords) -> SweepOptions:
    if options is None:
        return SweepOptions(**keywords)
    if not isinstance(options, SweepOptions):
        raise ValueError(f"options must be a SweepOptions, got {type(options).__name__}")
    return dataclasses.replace(options, **keywords) if keywords else options


def _check_where(model, definition, o: SweepOptions):
    """The model, the definition and where the chunks are solved (workers, scheduler,
    threads, driver)."""
    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if not isinstance(definition, SweepDefinition):
        raise ValueError("definition must be a SweepDefinition (jaxgait.sweep.grid, "
                         "latin_hypercube or random_sample)")
    if o.workers is not None and o.scheduler is not None:
        raise ValueError("give workers (an embedded LocalCluster) or scheduler (an existing "
                         "Dask cluster), not both")
    workers = None if o.workers is None else _positive_int("workers", o.workers)
    if o.scheduler is not None and not (isinstance(o.scheduler, str) and o.scheduler):
        raise ValueError(f"scheduler must be a Dask scheduler address such as "
                         f"'tcp://host:8786', got {o.scheduler!r}")
    threads = None if o.threads is None else _positive_int("threads", o.threads)
    if o.driver not in DRIVERS + ("sharded",):
        raise ValueError(f"driver must be one of {DRIVERS + ('sharded',)}, got {o.driver!r}")
    return workers, threads


def _check_order(definition, o: SweepOptions):
    """The warm-start order and its options: **returns** ``(warm_start, order, coarse,
    warm_trials)``."""
    is_grid = definition.kind == "grid"
    warm_start = o.warm_start
    if warm_start is None:
        warm_start = is_grid and len(definition.names) >= 2
    if warm_start not in (False, True, "rows", "multilevel"):
        raise ValueError(f"warm_start must be 'multilevel' (or True), 'rows' or False, got "
                         f"{warm_start!r}")
    if warm_start and not is_grid:
        raise ValueError("warm_start needs a grid (samples have no neighbours to start from)")
    order = None if not warm_start else "rows" if warm_start == "rows" else "multilevel"
    coarse = _levels.check_coarse(o.coarse)
    if o.stop_hopeless not in (True, False, "propagate"):
        raise ValueError(f"stop_hopeless must be True, False or 'propagate', got "
                         f"{o.stop_hopeless!r}")
    warm_trials = _positive_int("warm_trials", o.warm_trials)
    if o.predictor not in ("cubic", "linear"):
        raise ValueError(f"predictor must be 'cubic' or 'linear', got {o.predictor!r}")
    return warm_start, order, coarse, warm_trials


def _check_pinned(model, pinned_value):
    if model.pinned is None:
        if pinned_value is not None:
            raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value "
                             "must be None")
        return None
    return float(_validate.pinned(model, model.default_pinned if pinned_value is None
                                  else pinned_value, batch=False))


def _check_points(model, params, definition, pinned):
    """Every point's parameters through the model's checks (and the pinned coordinate in its
    range), before anything is written; **returns** the points (definition order)."""
    pts = definition.points()
    model.validate(_batch_params(model, params, definition, pts))
    pv = _pinned_values(model, definition, pts, pinned)
    if pv is not None:
        lo, hi = model.pinned_range
        if np.any(pv <= lo) or np.any(pv >= hi):
            raise ValueError(f"{model.pinned_name} must lie in ({lo:g}, {hi:g}); the sweep "
                             f"reaches {pv.min():g} … {pv.max():g}")
    return pts


def _identity_of(model, params, pinned, definition, chunk, order, coarse, warm_trials,
                 o: SweepOptions) -> dict:
    # (a rows-order store keeps warm_start: true, as before the multilevel order existed)
    identity = _identity(model, params, pinned, definition, chunk,
                         order if order == "multilevel" else bool(order), bool(o.retry_cold),
                         o.newton, o.driver)
    if order == "multilevel":
        identity["coarse"] = coarse
        if o.predictor != "linear":  # (stores of the multilinear guesses keep their identity)
            identity["predictor"] = o.predictor
        if o.stop_hopeless and o.retry_cold:
            identity["stop_hopeless"] = o.stop_hopeless
        identity["warm_trials"] = warm_trials
    return identity


def _meta(model, definition, identity) -> dict:
    return {"definition": definition.to_json(), "jaxgait_version": __version__,
            "model": identity["model"], "state_names": list(model.state_names),
            "solved_name": model.solved, "pinned_name": model.pinned_name,
            "mode_names": list(model.mode_names), "gait_names": list(hooks(model).gait_names)}


def _store_action(path, identity, overwrite) -> str:
    """What the path holds (:attr:`SweepPlan.store`); a store that cannot be resumed (another
    sweep's, damaged metadata, format 1) refused here without ``overwrite``."""
    if not (os.path.isdir(path) and os.listdir(path)):
        return "new"
    if overwrite:
        return "overwrite"
    _store.check_resumable(path, identity)
    return "resume"


def _executor(order, workers, scheduler) -> SweepExecutor:
    if workers is not None or scheduler is not None:
        return DaskExecutor(workers=workers, scheduler=scheduler)
    return LevelsExecutor() if order == "multilevel" else SerialExecutor()


def plan_sweep(model: GaitModel, params, definition: SweepDefinition, path,
               options: SweepOptions | None = None, **keywords) -> SweepPlan:
    """Every refusal of :func:`~jaxgait.sweep.run_sweep` (same arguments: ``options`` a
    :class:`SweepOptions`, or its fields as keywords; both: the keywords replace those
    fields), before anything is computed or written: the arguments, the names swept, the
    store's path (writable; a store of another sweep there without ``overwrite``, or one
    that cannot be resumed: written before checksums, its metadata damaged), the memory its
    set-up needs, every point's parameters through the model's checks.

    **Returns** the :class:`SweepPlan` (what ``run_sweep`` goes on with:
    :func:`~jaxgait.sweep.execute_sweep` carries it out); raises ``ValueError`` naming the
    problem (a ``TypeError`` for an unknown keyword)."""
    o = _options(options, keywords)
    workers, threads = _check_where(model, definition, o)
    _validate.model_params(model, params)  # a pytree of numbers with the model's names
    _check_names(model, definition)
    path = _store.check_path(path)
    _validate.writable_dir(path, "path")
    chunk = _positive_int("chunk_size", o.chunk_size)
    if batch_size(params) is not None:
        raise ValueError("params must be unbatched: the sweep definition gives the batch")
    warm_start, order, coarse, warm_trials = _check_order(definition, o)
    row = int(np.prod(definition.shape[1:])) if definition.kind == "grid" else 1
    if order == "rows":
        chunk = min(chunk, row)
    pinned = _check_pinned(model, o.pinned_value)
    need = check_memory(model, params, definition)
    pts = _check_points(model, params, definition, pinned)
    identity = _identity_of(model, params, pinned, definition, chunk, order, coarse,
                            warm_trials, o)
    grid_index = None
    if order == "multilevel":
        grid_index, _ = _levels.level_order(definition.shape, coarse)
        pts = pts[grid_index]
    distributed = workers is not None or o.scheduler is not None
    if threads is None:
        threads = 1 if distributed else min(os.cpu_count() or 1, 8)
    return SweepPlan(
        model=model, params=params, definition=definition, path=path, options=o, chunk=chunk,
        warm_start=warm_start, order=order, coarse=coarse, warm_trials=warm_trials,
        threads=threads, row=row, pinned=pinned, pts=pts, identity=identity,
        grid_index=grid_index, meta=_meta(model, definition, identity),
        store=_store_action(path, identity, o.overwrite), setup_bytes=need,
        executor=_executor(order, workers, o.scheduler))
