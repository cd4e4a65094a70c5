"""The host-side multi-start driver under :func:`~jaxgait.design.optimise` and
:func:`~jaxgait.design.identify`.

Both run ``N`` starts as the lanes of one compiled batch (``vmap``: one program serves every
start and every iteration) and share one skeleton, written here once:

- the starts: a Latin hypercube of the box from a seed, or given designs
  (:func:`initial_designs`);
- lanes whose first cycle fails are *cloned* from the first live lane, so the batch keeps its
  compiled shape and no Newton work is wasted on them (:func:`clone_dead_lanes`); the caller
  leaves them out of (or blanks them in) its result;
- a trial step is accepted lane by lane: a refused lane keeps everything it had
  (:func:`where_lanes`);
- the loop (:func:`run`): a progress bar, a stop when no lane moves (the solver's
  ``terminate``) or after a wall-time budget, the history saved after the steps the solver
  names and at the end, and Ctrl-C (or a SIGTERM turned into one by
  :func:`jaxgait.sigterm_as_interrupt`) ending the loop after the current step with what was
  computed.

A solver is any object with the four methods of :class:`MultistartSolver` (``init`` is the
caller's business: it builds the first state).  The state is the solver's own (host arrays);
the driver never looks inside it.
"""
from __future__ import annotations

import dataclasses
import enum
import time
from typing import Any, Callable, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from .._progress import progress_bar
from .._status import status_word


class MultistartSolver(Protocol):
    """What :func:`run` drives: one batched step of every lane and the result of a state."""

    def terminate(self, state) -> bool:
        """``True`` when no lane can move (the loop stops before the next step)."""

    def step(self, state, k: int) -> tuple[Any, Any]:
        """Step ``k`` (0-based) of every moving lane: ``(new state, info)``; ``info`` is
        handed to :meth:`postfix` (only when the progress bar is shown)."""

    def save_after(self, k: int) -> bool:
        """Whether the history is saved after step ``k``."""

    def result(self, state):
        """The result of ``state`` (an object with ``save(path)``)."""

    def postfix(self, state, info) -> dict:
        """The progress bar's postfix after a step."""


@dataclasses.dataclass(frozen=True)
class MultistartOptions:
    """How :func:`run` drives a solver.

    - ``steps``: the most steps (an integer ≥ 0);
    - ``history``: a path (``.npz`` and ``.json`` written by the result's ``save``) or
      ``None``; saved after every step the solver's ``save_after`` names and at the end;
    - ``progress``: show a progress bar (``desc``, ``unit`` its words);
    - ``max_seconds``: stop after this wall time (≥ 0 seconds), counted from the ``started`` time
      given to :func:`run`; ``None``: no limit.
    """

    steps: int
    history: str | None = None
    progress: bool = True
    desc: str = "steps"
    unit: str = "step"
    max_seconds: float | None = None

    def __post_init__(self):
        if not isinstance(self.steps, (int, np.integer)) or self.steps < 0:
            raise ValueError(f"steps must be a non-negative integer, got {self.steps!r}")
        if self.max_seconds is not None and not (self.max_seconds >= 0):
            raise ValueError(f"max_seconds must be >= 0 or None, got {self.max_seconds!r}")


class Stop(enum.Enum):
    """Why :func:`run` ended."""

    STEPS = "steps used up"
    TERMINATED = "no lane moves"
    TIME = "max_seconds reached"
    INTERRUPTED = "interrupted"


@dataclasses.dataclass(frozen=True)
class MultistartRun:
    """What :func:`run` returns: the solver's ``result`` of the last state, the ``state``
    itself, the steps done and why the loop ended."""

    result: Any
    state: Any
    steps_done: int
    stop: Stop


def initial_designs(space, starts, seed: int):
    """``(theta0 (N, d), u (N, d))``: ``starts`` designs — a Latin hypercube of ``space``'s
    box from ``seed`` for an integer, else the given array (N, d) of physical values — and
    their unconstrained coordinates."""
    if isinstance(starts, (int, np.integer)):
        theta0 = space.sample(int(starts), seed)
    else:
        theta0 = np.asarray(starts, np.float64)
        if theta0.ndim != 2 or theta0.shape[1] != space.size:
            raise ValueError(f"starts must be an int or an array (N, {space.size}) of "
                             f"{space.names}, got shape {theta0.shape}")
    return theta0, space.unconstrained(theta0)


def clone_dead_lanes(alive: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Lane indices (N,) that make every dead lane (``alive`` False) a copy of the first live
    one, live lanes themselves; ``ValueError`` if none is alive (``status``: the first
    cycles' status codes, the first start's named in the message)."""
    alive = np.asarray(alive, bool)
    if not alive.any():
        raise ValueError(f"none of the {alive.size} starts has a cycle from the model's default "
                         f"guess (first: {status_word(int(status[0]))}); narrow the bounds")
    return np.where(alive, np.arange(alive.size), np.flatnonzero(alive)[0])


def where_lanes(mask: np.ndarray, new, old):
    """Per lane (leading axis), ``new`` where ``mask`` else ``old``, over matching pytrees
    (dicts of arrays, optimiser states); JAX leaves stay JAX arrays."""
    mask = np.asarray(mask, bool)

    def pick(a, b):
        m = mask.reshape((-1,) + (1,) * (np.ndim(a) - 1))
        if isinstance(a, jax.Array) or isinstance(b, jax.Array):
            return jnp.where(m, a, b)
        return np.where(m, np.asarray(a), b)

    return jax.tree.map(pick, new, old)


def run(solver: MultistartSolver, state, options: MultistartOptions, *,
        started: float | None = None, bar: Callable = progress_bar) -> MultistartRun:
    """Drive ``solver`` from ``state`` (module docstring): at most ``options.steps`` steps,
    each preceded by the stops (``terminate``, the wall-time budget from ``started``, a
    ``time.perf_counter()`` value, default now) and followed by the history save the solver
    asks for; at the end the result is saved once more.  A ``KeyboardInterrupt`` during a
    step ends the loop with the state before that step.  ``bar``: the progress-bar factory
    (:func:`jaxgait._progress.progress_bar`'s signature).  **Returns** :class:`MultistartRun`.
    """
    started = time.perf_counter() if started is None else started
    show = bool(options.progress)
    steps = bar(range(options.steps), desc=options.desc, unit=options.unit, disable=not show)
    done, stop = 0, Stop.STEPS
    try:
        for k in steps:
            if solver.terminate(state):
                stop = Stop.TERMINATED
                break
            if (options.max_seconds is not None
                    and time.perf_counter() - started > options.max_seconds):
                stop = Stop.TIME
                break
            state, info = solver.step(state, k)
            done = k + 1
            if options.history and solver.save_after(k):
                solver.result(state).save(options.history)
            if show:
                steps.set_postfix(**solver.postfix(state, info))
    except KeyboardInterrupt:
        stop = Stop.INTERRUPTED
    finally:
        steps.close()
    res = solver.result(state)
    if options.history:
        res.save(options.history)
    return MultistartRun(result=res, state=state, steps_done=done, stop=stop)
