"""The work queue's warm-start policy: where a problem's Newton iteration first starts, and
when that start is abandoned for the problem's own guess.

A *warm start* is a guess other than the problem's own (its ``x0``, ``solved0``): a caller's
(e.g. interpolated from solved neighbours in a sweep) or the cycle of the nearest problem of
the batch that has already converged.  A warm start that fails, or has not converged after
:attr:`WarmStart.trials` Newton trials, is a poor guess: the problem is solved again from
its own guess in the same pool (or, where the caller says so, ends there).  One frozen
:class:`WarmStart` describes the whole policy; the pool (:mod:`._queue`) asks it, and has no
branch of its own for either kind.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._status import Status, codes_of_kind
from .._validate import positive_int
from ._problem import pack

#: Newton trials a warm start (from a converged neighbour's cycle) gets before the set is
#: solved again from its own guess; warm starts that work converge in 3–5.
WARM_TRIALS = 6


@dataclasses.dataclass(frozen=True, eq=False)
class WarmStart:
    """Warm starts of a pool of ``n`` problems.

    - ``guess``: ``(x (n, size), solved (n,), use (n,) bool)`` or ``None``: the problems
      where ``use`` start from ``x``, ``solved`` (the caller's warm start);
    - ``neighbours``: a problem joining the pool after others have converged starts from
      its nearest converged neighbour's cycle (nearest in the parameters and the pinned
      coordinate that vary across the batch, each scaled to unit range);
    - ``trials``: the Newton trials a warm start gets (a positive integer);
    - ``no_retry``: ``None`` or bool ``(n,)``: warm starts that are *not* solved again from
      the problem's own guess: one that fails or has not converged after ``trials`` trials
      ends there (status: the warm solve's, e.g. max iterations) — a caller's early stop of
      problems whose cold solve is hopeless.

    With a caller's ``guess`` a converged cycle whose stride has a flag status (a cycle that
    exists, kind ``"flag"``) is kept, and the trials of abandoned warm starts count in the
    result's ``iterations``; without one (``neighbours`` only) a warm start is kept only
    where the stride's status is ``OK``, and ``iterations`` count the last start's trials.
    ``WarmStart()`` (the default): no warm starts.
    """

    guess: Any = None
    neighbours: bool = False
    trials: int = WARM_TRIALS
    no_retry: Any = None

    def __post_init__(self):
        positive_int("trials", self.trials)
        if self.guess is not None and len(self.guess) != 3:
            raise ValueError("guess must be (x, solved, use) or None")

    @property
    def counts_abandoned(self) -> bool:
        """Whether the trials of abandoned warm starts count in ``iterations``."""
        return self.guess is not None

    def usable_codes(self) -> tuple[int, ...]:
        """Stride statuses of a converged cycle that ends a warm start (read at the solve:
        models register their statuses when imported)."""
        if self.guess is None:
            return (int(Status.OK),)
        return codes_of_kind("ok") + codes_of_kind("flag")

    def first_guess(self, model):
        """``(use (n,) bool, z (use.sum(), unknowns))``: the problems that start from the
        caller's guess and their Newton unknowns; ``None`` when none does."""
        if self.guess is None:
            return None
        xw, sw, use = (np.asarray(v) for v in self.guess)
        use = np.asarray(use, bool)
        if not use.any():
            return None
        return use, np.array(pack(model, xw[use], sw[use], xp=np))

    @staticmethod
    def features(p_leaves, pinned):
        """Per-set coordinates for nearest-neighbour warm starts: the parameters (and the
        pinned coordinate) that vary across the batch, each scaled to unit range."""
        cols = [np.asarray(a, np.float64) for a in p_leaves if a.ndim == 1] + [pinned]
        cols = [c for c in cols if np.all(np.isfinite(c)) and np.ptp(c) > 0]
        if not cols:
            return np.zeros((pinned.shape[0], 1))
        return np.stack([(c - c.min()) / np.ptp(c) for c in cols], axis=1)

    @staticmethod
    def nearest(features, new, src):
        """For each problem of ``new``, the problem of ``src`` nearest in ``features``."""
        d2 = ((features[new, None, :] - features[None, src, :]) ** 2).sum(-1)
        return src[np.argmin(d2, axis=1)]

    def abandon(self, idx, warm, done, ok, trials):
        """After a call on problems ``idx`` (their ``warm`` flags, ``done`` flags, ``ok``:
        ended with a usable cycle, ``trials`` so far): the warm starts to abandon, those that
        ended without a usable cycle and those still running after :attr:`trials` trials.
        **Returns** ``(restart, give_up)``: masks over ``idx`` of the problems solved again
        from their own guess, and of those that end here (``no_retry``)."""
        restart = warm & ((done & ~ok) | (~done & (trials >= self.trials)))
        give_up = np.zeros(len(idx), bool)
        if self.no_retry is not None:
            give_up = restart & np.asarray(self.no_retry, bool)[idx]
        return restart & ~give_up, give_up
