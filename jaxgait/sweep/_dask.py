"""A sweep's chunks solved on a :mod:`dask.distributed` cluster.

The client (the process calling :func:`~jaxgait.sweep.run_sweep`) creates the store, then
submits one task per chunk not yet done; each task runs on a worker process, solves its
chunk with the same code as a single-process sweep and writes it into the store itself, by
the same protocol (the chunk's arrays first, its ``done`` flag last).  So workers on several
machines fill one store on a shared file system, a store filled by Dask equals one filled by
one process, and either can resume the other.

- **Embedded or existing cluster**: ``workers=N`` starts a
  :class:`~dask.distributed.LocalCluster` of ``N`` processes with one thread each (closed
  again at the end); ``scheduler="tcp://host:8786"`` connects to a running scheduler
  (``dask scheduler`` / ``dask worker`` on the machines; see the README).
- **One compiled kernel per worker**: the sweep's description (:class:`~._job._Job`: model,
  parameters, points, options) is scattered to every worker once and kept per process, so
  all chunks of a worker run the executables its first chunk compiled.  When this process
  enabled JAX's persistent compilation cache (:func:`jaxgait.enable_compile_cache`) the
  workers use the same directory: workers that start together all compile, later workers
  and later sweeps load from it.
- **Warm-started grids**: a chunk's task depends on the tasks of the chunks that hold its
  warm-start sources (it reads them from the store when it starts): in the multilevel
  order every chunk of the coarser levels (a point without a converged corner starts from
  the nearest converged coarser point), so the chunks of one level run in parallel; in the
  row order the chunks of rows k − 1 and k − 2, so the chunks of one row run in parallel.
  A chunk straddling two levels solves its own points level by level.
- **Progress and Ctrl-C**: the client's progress bar and ``callback`` advance as tasks
  complete; Ctrl-C cancels the tasks not finished (an embedded cluster is shut down, so a
  chunk being written may be left without its flag, and is recomputed on resuming).
- **Stride outputs**: the first writer of an output array creates it under a
  :class:`distributed.Lock` (the only write that is not to a chunk of its own).
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging

from . import _store
from ._job import _Interrupted

#: per worker process: the job of the sweep being solved (key → job), so that its model
#: object — and with it every jitted executable — is the same for all chunks
_JOBS: dict = {}


def _cache_dir():
    import jax

    return jax.config.jax_compilation_cache_dir or None


def _worker_chunk(job, key, cache_dir, c, *needs):
    """Solve chunk ``c`` on a Dask worker and write it into the store; **returns** ``c``.
    ``needs``: the results of the chunks holding its warm-start neighbours (only waited for)."""
    from distributed import Lock

    held = _JOBS.get(key)
    if held is None:
        if cache_dir:
            from .._config import enable_compile_cache

            enable_compile_cache(cache_dir)
        _JOBS.clear()
        _JOBS[key] = held = job
    g = _store.reopen(held.path)
    res, outs = held.solve(g, c)
    _store.write_chunk(g, c, held.chunk, res, outs, lock=Lock(f"jaxgait-sweep-outputs-{key}"))
    return c


def _client(workers, scheduler):
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ValueError(f"scheduler {scheduler!r}: cannot connect ({e})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_chunks(job, done, finished, *, workers=None, scheduler=None) -> bool:
    """Solve the chunks not ``done`` on Dask (``finished(c)`` as each is stored); **returns**
    False if interrupted (Ctrl-C or a worker's solve interrupted)."""
    from distributed import as_completed

    key = hashlib.sha1(f"{job.path}|{_store.reopen(job.path).attrs['identity']}"
                       .encode()).hexdigest()[:16]
    client, cluster = _client(workers, scheduler)
    futures = {}
    try:
        shared = client.scatter(job, broadcast=True)
        cache = _cache_dir()
        for c in range(len(done)):
            if done[c]:
                continue
            needs = [futures[j] for j in sorted(job.needs(c)) if j in futures]
            futures[c] = client.submit(_worker_chunk, shared, key, cache, c, *needs,
                                       pure=False, retries=0)
        for f in as_completed(list(futures.values())):
            if f.status == "error":
                if isinstance(f.exception(), _Interrupted):
                    client.cancel(list(futures.values()))
                    return False
                f.result()  # raises the worker's exception here
            finished(f.result())
    except KeyboardInterrupt:
        client.cancel(list(futures.values()))
        return False
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return True


@dataclasses.dataclass(frozen=True)
class DaskExecutor:
    """A :class:`~._executors.SweepExecutor` on Dask: ``workers`` processes of an embedded
    :class:`~distributed.LocalCluster` (one thread each; closed at the end), or the running
    cluster at ``scheduler`` (``"tcp://host:8786"``; the store's path must then be on a file
    system every worker sees).  Each worker reopens the store at ``job.path`` and writes its
    own chunks (:func:`run_chunks`)."""

    workers: int | None = None
    scheduler: str | None = None
    name: str = dataclasses.field(default="dask", init=False)

    def run(self, job, g, done, finished) -> bool:
        return run_chunks(job, done, finished, workers=self.workers, scheduler=self.scheduler)

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask cluster at {self.scheduler}"
        return f"dask LocalCluster of {self.workers} worker{'s' * (self.workers != 1)}"
