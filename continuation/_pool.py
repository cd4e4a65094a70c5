"""The corrector of many branches as a work pool: one bordered Newton iteration per round.

``trace_batch``'s corrector problems (one per branch: its start, then its next step) live in
host-side *lanes*.  Each :meth:`Pool.round` runs one :func:`~._palc.newton_iteration` on every
active lane in one ``vmap``-ped call; a lane whose Newton stops (converged, not finite, or
``max_newton`` iterations: the stopping rules of the one-branch corrector's while loop) leaves
the pool, is finished (:func:`~._palc.finish_point`: tangent, extras, test values; one vmapped
call over the stopped lanes) and handed back, and its branch's next problem can join at once.
So no lane waits for the slowest one's Newton count, and finished branches cost nothing (a
vmapped ``while_loop`` runs every lane to the slowest lane's iteration count).

Calls are packed into few lane counts (:data:`BUCKETS`, capped at the batch size), so the
programs compiled are one per bucket and piece, and a small remainder runs a small program.
"""
from __future__ import annotations

import dataclasses
import functools
import threading
from typing import Callable

import jax
import numpy as np

from ._palc import Problem, finish_point, jit_program, newton_iteration

#: lane counts of the pool's calls: ``n`` active lanes run in the smallest bucket ``>= n``,
#: at most the batch size (spare lanes repeat an active one and are ignored), so a batch of
#: at most 8 branches compiles one program per piece.  Each bucket is a compilation of both
#: pieces, so the ladder is coarse (a vmapped call of a few lanes costs about as much as one
#: of 8, as in the gait layer's work queue).
BUCKETS = (8, 64, 512, 4096)


def bucket(n: int, cap: int) -> int:
    """The lanes of a call for ``n >= 1`` active lanes: the smallest of :data:`BUCKETS` that
    holds them (``n`` beyond the largest), at most ``cap`` (``cap >= n``)."""
    return min(next((b for b in BUCKETS if b >= n), n), cap)


def _iterate_impl(problem, x, c, b, prev_small, tol, bargs, sargs):
    return newton_iteration(problem, x, c, b, prev_small, tol, tuple(bargs) + tuple(sargs))


def _finish_impl(problem, x, jac, k, conv, res, t_ref, use_svd, bargs, sargs):
    return finish_point(problem, x, jac, k, conv, res, t_ref, use_svd,
                        tuple(bargs) + tuple(sargs))


@functools.lru_cache(maxsize=128)
def programs(problem: Problem) -> tuple[Callable, Callable]:
    """``(iterate, finish)``: ``jit(vmap(·))`` of one Newton iteration and of the finish, for
    `problem` (cached; ``jit`` compiles one program per lane count), compiled as the
    residual asks (:func:`~._palc.jit_program`) with ``batched=True`` for every bucket, so
    that which bucket a lane runs in changes nothing but rounding."""
    iterate = jax.vmap(functools.partial(_iterate_impl, problem),
                       in_axes=(0, 0, 0, 0, None, 0, None))
    finish = jax.vmap(functools.partial(_finish_impl, problem),
                      in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None))
    return (jit_program(problem, iterate, "pool_iterate", True),
            jit_program(problem, finish, "pool_finish", True))


class FirstCalls:
    """The first call of each program (piece and lane count) of pools that run in several
    threads, one at a time: a first call compiles, and two threads compiling one program at
    once would both compile it.  Later calls run concurrently (XLA releases the GIL)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.seen: set = set()

    def call(self, key, fn: Callable, *args):
        if key in self.seen:
            return fn(*args)
        with self.lock:
            out = jax.block_until_ready(fn(*args))
            self.seen.add(key)
        return out


@dataclasses.dataclass
class Lane:
    """One branch's corrector problem ``[F(x) = 0; c . x = b]`` from ``x`` and its Newton
    carry (the one-branch corrector's while-loop state)."""

    branch: int
    x: np.ndarray
    c: np.ndarray
    b: np.float64
    t_ref: np.ndarray
    use_svd: bool
    k: int = 0
    prev_small: bool = False
    jac: np.ndarray | None = None
    conv: bool = False
    bad: bool = False
    res: float = np.inf


class Pool:
    """The active lanes of ``trace_batch`` and the compiled pieces they run.

    ``bargs``: the per-branch arguments (pytree of arrays with leading axis = branches);
    ``sargs``: the shared ones; ``cap``: the largest call (the branches of the largest group
    of ``trace_batch``'s workers: all of them with one).
    ``calls`` records the lane count of every call made (``("iterate" | "finish", lanes,
    active)``), for tests and benchmarks.
    """

    def __init__(self, problem: Problem, tol, bargs: tuple, sargs: tuple, cap: int,
                 first_calls: "FirstCalls | None" = None):
        self.max_newton = problem.max_newton
        self.iterate, self.finish = programs(problem)
        self.tol = np.float64(tol)
        self.bargs, self.sargs, self.cap = bargs, sargs, int(cap)
        self.lanes: list[Lane] = []
        self.calls: list[tuple[str, int, int]] = []
        self.first_calls = FirstCalls() if first_calls is None else first_calls

    def _call(self, name: str, size: int, fn: Callable, *args):
        return jax.device_get(self.first_calls.call((name, size), fn, *args))

    def add(self, branch: int, x0, c, b, t_ref, use_svd: bool) -> None:
        """A corrector problem of `branch` joins (at most one per branch at a time)."""
        self.lanes.append(Lane(branch, np.asarray(x0, np.float64), np.asarray(c, np.float64),
                               np.float64(b), np.asarray(t_ref, np.float64), bool(use_svd)))

    def _padded(self, lanes: list[Lane], name: str):
        size = bucket(len(lanes), self.cap)
        self.calls.append((name, size, len(lanes)))
        rows = lanes + [lanes[0]] * (size - len(lanes))
        idx = np.array([ln.branch for ln in rows])
        bargs = tuple(jax.tree_util.tree_map(lambda a: a[idx], self.bargs))
        return rows, bargs

    def round(self) -> list[tuple[int, dict]]:
        """One Newton iteration on every active lane; **returns** ``(branch, output)`` of the
        lanes that stopped, finished (outputs as the one-branch corrector's, on the host), in
        the order they joined."""
        if not self.lanes:
            return []
        rows, bargs = self._padded(self.lanes, "iterate")
        out = self._call(
            "iterate", len(rows), self.iterate,
            np.stack([ln.x for ln in rows]), np.stack([ln.c for ln in rows]),
            np.array([ln.b for ln in rows]), np.array([ln.prev_small for ln in rows]),
            self.tol, bargs, self.sargs)
        x_new, jac, conv, bad, res, small = out
        stopped, active = [], []
        for j, ln in enumerate(self.lanes):
            ln.x, ln.jac, ln.conv, ln.bad = x_new[j], jac[j], bool(conv[j]), bool(bad[j])
            ln.res, ln.prev_small, ln.k = res[j], bool(small[j]), ln.k + 1
            done = ln.conv or ln.bad or ln.k >= self.max_newton
            (stopped if done else active).append(ln)
        self.lanes = active
        return self._finish(stopped) if stopped else []

    def _finish(self, lanes: list[Lane]) -> list[tuple[int, dict]]:
        rows, bargs = self._padded(lanes, "finish")
        out = self._call(
            "finish", len(rows), self.finish,
            np.stack([ln.x for ln in rows]), np.stack([ln.jac for ln in rows]),
            np.array([ln.k for ln in rows], np.int32), np.array([ln.conv for ln in rows]),
            np.array([ln.res for ln in rows]), np.stack([ln.t_ref for ln in rows]),
            np.array([ln.use_svd for ln in rows]), bargs, self.sargs)
        return [(ln.branch, jax.tree_util.tree_map(lambda a, _j=j: a[_j], out))
                for j, ln in enumerate(lanes)]
