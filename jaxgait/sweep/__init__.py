"""Parameter sweeps at scale: grids, Latin hypercubes and random samples over any
:class:`~jaxgait.gait.GaitModel`'s parameters (and its pinned coordinate), solved chunk by
chunk through :func:`jaxgait.gait.find_cycle` into a resumable **zarr** store, read back as an
:mod:`xarray` Dataset whose dimensions are the swept parameters.

    from jaxgait import sweep
    d = sweep.grid(K_hip=np.linspace(0.05, 0.5, 20), theta_ct=np.linspace(0.3, 0.7, 20))
    ds = sweep.run_sweep(model, params, d, "atlas.zarr")   # resumes if interrupted
    ds = sweep.open_sweep("atlas.zarr")
    sweep.plot_atlas(ds).savefig("atlas.png")                # max |z|, failures labelled

Grids of two or more axes are warm-started in a multilevel order: a coarse sub-grid from
the default guess, then each finer level as one batch whose guesses are interpolated from the
converged corners of its coarser cells (:mod:`jaxgait.sweep._levels`; ``warm_start="rows"``:
the older row-by-row secant order).  ``open_sweep(path, lazy=True)`` opens a store larger
than memory as dask arrays.  Every chunk of a store carries a checksum: ``open_sweep`` and
``verify_sweep(path)`` report damaged chunks by index (their points read as ``damaged``,
never as numbers), and running the same sweep again computes them again.
``bifurcation_curves(model, params, ds)`` traces the flip and fold curves through an atlas
(continuation's two-parameter tracing) for ``plot_atlas``.
``run_sweep(..., workers=N)`` or ``scheduler="tcp://…"`` solves the chunks on Dask workers
(:mod:`jaxgait.sweep._dask`).  ``run_sweep`` is :func:`plan_sweep` (every refusal, before
anything is computed: a :class:`SweepPlan` — points, chunks, memory, store, executor; the
options as one :class:`SweepOptions`) then :func:`execute_sweep` (the plan's
:class:`SweepExecutor`: :class:`SerialExecutor`, :class:`LevelsExecutor` or
:class:`DaskExecutor`).  A store's own metadata (its ``zarr.json`` files) carries digests
too: damage there is a :class:`DamagedMetadataError` naming the file.  How each point's
solve started is its ``start`` code,
:class:`StartCode` (words: :data:`START_NAMES`); :data:`CONVERGED` lists the statuses whose
numbers are a converged cycle; :func:`grid_levels`, :func:`cell_corners` and
:func:`cell_stencil` are the multilevel order's geometry (for studies of its predictors).
"""
from .._deprecate import module_getattr as _module_getattr
from ._bifurcation import BifurcationCurve as BifurcationCurve
from ._bifurcation import bifurcation_curves as bifurcation_curves
from ._define import SweepDefinition as SweepDefinition
from ._define import grid as grid
from ._define import latin_hypercube as latin_hypercube
from ._define import random_sample as random_sample
from ._plot import plot_atlas as plot_atlas
from ._job import CONVERGED as CONVERGED
from ._levels import cell_corners as cell_corners
from ._levels import cell_stencil as cell_stencil
from ._levels import grid_levels as grid_levels
from ._dask import DaskExecutor as DaskExecutor
from ._executors import LevelsExecutor as LevelsExecutor
from ._executors import SerialExecutor as SerialExecutor
from ._executors import SweepExecutor as SweepExecutor
from ._plan import SweepOptions as SweepOptions
from ._plan import SweepPlan as SweepPlan
from ._plan import plan_sweep as plan_sweep
from ._plan import _check_names as check_names
from ._run import execute_sweep as execute_sweep
from ._run import run_sweep as run_sweep
from ._store import check_path as check_store_path
from ._store import DamagedMetadataError as DamagedMetadataError
from ._store import START_NAMES as START_NAMES
from ._store import DamagedStoreWarning as DamagedStoreWarning
from ._store import StoreReport as StoreReport
from ._store import StartCode as StartCode
from ._store import StoreStatus as StoreStatus
from ._store import open_sweep as open_sweep
from ._store import verify_sweep as verify_sweep

#: old names kept one release (they warn): ``check_sweep`` → ``plan_sweep`` (the same
#: arguments; it returns the :class:`SweepPlan`, whose attributes include the old namespace's)
__getattr__ = _module_getattr(__name__, {
    "check_sweep": (plan_sweep, "jaxgait.sweep.plan_sweep")})
