"""The job of a sweep: everything one process needs to solve a chunk of it (:class:`_Job`,
pickled to Dask workers by :mod:`._dask`), and the chunk solves it runs.

The plan (:func:`~jaxgait.sweep.plan_sweep`, :mod:`._plan`) checks the arguments and names an
executor; :func:`~jaxgait.sweep.execute_sweep` (:mod:`._run`) opens the store and builds a job;
the executors (this process: :mod:`._executors`; Dask: :mod:`._dask`) import the job from here,
so none imports another."""
from __future__ import annotations

import dataclasses
import os
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._status import Status, codes_of_kind
from ..gait import (GaitModel, QueueOptions, WarmStart, default_guesses, find_cycle, hooks,
                    lane_bucket, solve_pool)
from . import _levels, _store
from ._define import SweepDefinition
from ._sharded import device_lanes, solve_sharded
from ._store import StartCode

#: Newton trials a multilevel grid's warm start gets before it counts as failed (``run_sweep``'s
#: ``warm_trials``).  Measured on the 100 × 100 atlas (``benchmarks/bench_sweep.py --study
#: restarts``; README, Sweeps): 3 / 4 / 6 / 8 / 10 / 12 trials gave 6.82 / 5.79 / 3.98 /
#: 3.73 / 3.65 / 3.67 trials per point and 7,459 / 8,374 / 9,424 / 9,639 / 9,699 / 9,672
#: cycles: a cubic guess that works can need 5–10 trials near a fold, and each one given
#: up costs a cold solve (~20 trials) that often finds another cycle.
GRID_WARM_TRIALS = 10

#: statuses whose numbers are a converged cycle (kind ok or flag): warm starts come from these
#: (public as ``jaxgait.sweep.CONVERGED``)
CONVERGED = codes_of_kind("ok") + codes_of_kind("flag")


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
    fo = jax.vmap(hooks(model).family_outputs)(stride, jax.tree.map(jnp.asarray, params))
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
        return _solve_queue(model, params, pv, guess, solved_guess, kw, partial).solution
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


def _solve_queue(model, params, pv, guess, solved_guess, kw, partial, warm=None):
    """The work-queue driver on the whole batch with a fixed lane count (``kw``'s
    ``chunk_size``, default 64): a batch of any size runs the executables of every other
    (a few problems: idle lanes, not padded copies solved in full).  ``warm``: a
    :class:`~jaxgait.gait.WarmStart` (e.g. a caller's guesses, solved again from ``guess``
    in the same pool if they fail).  **Returns** the pool's
    :class:`~jaxgait.gait.QueueResult` (its ``solution`` of numpy arrays)."""
    n = guess.shape[0]
    lanes = kw.get("chunk_size") or 64
    x0 = np.array(guess, np.float64)
    if model.pinned is not None:
        x0[:, model.pinned] = pv
    s = (np.asarray(solved_guess, np.float64) if model.solved is not None else np.zeros(n))
    pb = jax.tree.map(lambda a: np.broadcast_to(np.asarray(a, np.float64), (n,)), params)
    options = QueueOptions(chunk_size=lanes, workers=max(1, min(kw.get("workers") or 1, n)),
                           lanes=lanes)
    res = solve_pool(model, x0, s, pb, kw["newton"], options, warm)
    sol = jax.tree.map(np.asarray, res.solution)
    if not partial and np.any(sol.status == Status.INTERRUPTED):
        raise _Interrupted
    return eqx.tree_at(lambda r: r.solution, res, sol)


def _lanes(driver, chunk, lanes, workers):
    """The lanes of ``find_cycle``'s calls on a chunk (as its drivers choose them)."""
    cap = 64 if lanes is None else lanes
    if driver == "while":
        return lane_bucket(chunk, cap)
    w = max(1, min(workers if workers is not None else min(os.cpu_count() or 1, 8), chunk))
    return lane_bucket(-(-chunk // w), cap)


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
        start[ok1] = StartCode.NEIGHBOUR
        if np.any(ok2):
            x2, s2, _ = _store.read_points(g, i2[ok2])
            t = ((v[idx[ok2]] - v[i1[ok2]]) / (v[i1[ok2]] - v[i2[ok2]]))[:, None]
            guess[ok2] = X1[ok2] + t * (X1[ok2] - x2)
            sguess[ok2] = S1[ok2] + t[:, 0] * (S1[ok2] - s2)
            start[ok2] = StartCode.SECANT
        if model.solved is None:
            sguess = s0
        bad = ~np.all(np.isfinite(guess), axis=1) | ~np.isfinite(sguess)
        guess[bad], sguess[bad], start[bad] = g0[bad], s0[bad], StartCode.DEFAULT_GUESS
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
            start[again] = StartCode.COLD_RETRY
    res = {"state": sol.state, "solved": sol.solved, "residual": sol.residual,
           "max_magnitude": sol.modes.max_magnitude, "eigenvalues": sol.modes.eigenvalues,
           "mode_labels": sol.modes.labels.astype(np.int32), "status": sol.status.astype(np.int32),
           "iterations": iters, "gait": sol.gait.astype(np.int32), "start": start}
    return res, _scalar_outputs(model, sol.stride, p)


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
        cold = (StartCode.DEFAULT_GUESS, StartCode.COLD_RETRY)
        return cold + (StartCode.GAVE_UP,) if self.stop_hopeless == "propagate" else cold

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
        start[use] = StartCode.CUBIC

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
                start[has] = np.where(full[has], StartCode.INTERPOLATED,
                                      StartCode.INTERPOLATED_PARTIAL)
                if self.predictor == "cubic":
                    self._cubic(g, local, sub, lev, guess, sguess, start)
                if not has.all():  # no converged corner: the nearest converged coarser point
                    near, src = self._nearest(g, local, sub[~has], lev)
                    if near is not None:
                        m = np.flatnonzero(~has)[src >= 0]
                        guess[m] = near[0][src[src >= 0]]
                        if model.solved is not None:
                            sguess[m] = near[1][src[src >= 0]]
                        start[m] = StartCode.NEIGHBOUR
                bad = ~np.all(np.isfinite(guess), axis=1) | ~np.isfinite(sguess)
                guess[bad], sguess[bad], start[bad] = g0[bad], s0[bad], StartCode.DEFAULT_GUESS
            if self.kw["driver"] == "queue" and self.retry and np.any(start > 0):
                # warm starts and their cold retries in one pool (no second call's tail)
                give_up = (hopeless & (start > 0)) if self.stop_hopeless else None
                warm = WarmStart(guess=(guess, sguess, start > 0), trials=self.warm_trials,
                                 no_retry=give_up)
                pooled = _solve_queue(model, p, pv, g0, s0, self.kw, True, warm=warm)
                sol = pooled.solution
                start = np.where(pooled.restarted, StartCode.COLD_RETRY, start).astype(np.int32)
                if give_up is not None:
                    start = np.where(give_up & ~np.isin(sol.status, CONVERGED)
                                     & (sol.status != Status.INTERRUPTED), StartCode.GAVE_UP,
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
