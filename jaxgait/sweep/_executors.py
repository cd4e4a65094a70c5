"""The executors of a sweep: how the chunks of a :class:`~._job._Job` not yet done are solved
and stored, behind one interface (:class:`SweepExecutor`).  The plan
(:func:`~jaxgait.sweep.plan_sweep`) names its executor; :func:`~jaxgait.sweep.execute_sweep`
opens the store, builds the job and hands both to the executor's :meth:`~SweepExecutor.run`.

- :class:`SerialExecutor`: the chunks in order, in this process (a cold sweep, or a grid in
  the row order); with ``driver="sharded"`` each chunk's batch is split over every local
  device (:mod:`._sharded`: a driver inside the chunk's solve, under this executor).
- :class:`LevelsExecutor`: a multilevel grid in this process, level by level, the writes on
  a thread while the next batch is solved.
- :class:`~._dask.DaskExecutor`: on a :mod:`dask.distributed` cluster (an embedded
  ``LocalCluster``, or a running one by address), each worker writing its own chunks.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from . import _levels, _store
from ._job import _Interrupted


@runtime_checkable
class SweepExecutor(Protocol):
    """What solves a sweep's chunks.  ``run(job, g, done, finished)``: solve and store (by
    the store's chunk protocol: arrays first, the ``done`` flag last) every chunk ``c`` with
    ``done[c]`` False, calling ``finished(c)`` in this process as each is stored; ``g``: the
    store's zarr group opened for writing (an executor in other processes reopens the store
    at ``job.path``).  **Returns** False if interrupted (Ctrl-C, or a solve interrupted):
    the chunks stored by then are kept.  ``name``: one word for the plan's summary."""

    name: str

    def run(self, job, g, done: np.ndarray, finished: Callable[[int], None]) -> bool: ...

    def describe(self) -> str:
        """Where the chunks are solved, in words (the plan's summary)."""
        ...


@dataclasses.dataclass(frozen=True)
class SerialExecutor:
    """The chunks not done in order, in this process, each written as it is solved."""

    name: str = dataclasses.field(default="serial", init=False)

    def describe(self) -> str:
        return "this process, chunk by chunk"

    def run(self, job, g, done, finished) -> bool:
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


@dataclasses.dataclass(frozen=True)
class LevelsExecutor:
    """A multilevel grid in this process: level by level, the points of the chunks not done
    in batches of at most :data:`~._levels.LEVEL_BATCH`, each chunk written as soon as all
    its points are solved.  The writes run on a thread while the next batch is solved (on
    the 100 × 100 atlas 157 chunk writes took 12 s of a 240 s run, between levels); the
    chunks complete at once (all of the finest level's, at its end) are written together
    (:func:`~._store.write_chunks`: arrays of every chunk, then their done flags); a chunk
    stays in ``local`` (where the guesses read it) until its write has ended."""

    name: str = dataclasses.field(default="levels", init=False)

    def describe(self) -> str:
        return "this process, level by level (writes on a thread)"

    def run(self, job, g, done, finished) -> bool:
        from concurrent.futures import ThreadPoolExecutor

        writer = ThreadPoolExecutor(1, thread_name_prefix="jaxgait-sweep-write")
        w = _Writes(job, g, writer, finished)
        try:
            try:
                return w.levels(done)
            except KeyboardInterrupt:  # (a callback's, while the rest were written)
                for _, f in w.pending.values():
                    f.result()
                return False
        finally:
            writer.shutdown(wait=True)


class _Writes:
    """The state of a :class:`LevelsExecutor` run: the chunks solved here (``local``) and
    those being written (``pending``: chunk → (batch, future))."""

    def __init__(self, job, g, writer, finished):
        self.job, self.g, self.writer, self.finished = job, g, writer, finished
        self.local, self.pending, self.batch = {}, {}, 0

    def levels(self, done) -> bool:
        job = self.job
        pos = np.concatenate([job.indices(c) for c in np.flatnonzero(~done)]
                             or [np.zeros(0, int)])
        try:
            for lev in np.unique(job.level[pos]):
                todo = pos[job.level[pos] == lev]
                for b in range(0, len(todo), _levels.LEVEL_BATCH):
                    ok = job.solve_points(self.g, todo[b:b + _levels.LEVEL_BATCH], self.local)
                    self.flush()
                    if not ok:
                        self.flush(wait=True)
                        return False
            self.flush(wait=True)
        except KeyboardInterrupt:
            self.flush(wait=True)
            return False
        return True

    def flush(self, wait=False):
        """Write the chunks complete now (on the writer thread); finish those written
        (``wait``: all), and wait for those of the batches before this one, so that a chunk
        is reported done (``finished``: progress, callback) one batch after it is complete
        at the latest."""
        local, pending = self.local, self.pending
        ready = [c for c in sorted(local) if c not in pending and local[c]["have"].all()]
        if ready:  # one write of them all: each contiguous run one setitem per array
            f = self.writer.submit(_store.write_chunks, self.g, ready, self.job.chunk,
                                   [local[c]["res"] for c in ready],
                                   [local[c]["outs"] for c in ready])
            for c in ready:
                pending[c] = (self.batch, f)
        for c in sorted(pending):
            b, f = pending[c]
            if wait or b < self.batch or f.done():
                pending.pop(c)
                f.result()
                del local[c]
                self.finished(c)
        self.batch += 1
