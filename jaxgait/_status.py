"""Status codes carried by every result, born where a failure happens.

Inside ``jit``/``vmap`` nothing can raise, so each phase, stride and cycle result carries an
integer ``status`` per element.  The codes come from several enumerations, each defined where
its failures are born, and all registered in one table so that any code can be printed:

- :class:`Status` (here): the generic codes of the hybrid layer (``NO_EVENT``, ``RUNNING``) and
  of the solvers (``MAX_ITERATIONS``, ``SINGULAR``, ``NO_CYCLE``, ``DIVERGED`` …);
- a model's own codes (``jaxgait.running.RunningStatus``: no landing, swing clearance …;
  ``jaxgait.walking.WalkingStatus``), registered by the model with :func:`register_status`.
  A model of a user's own registers codes from 100 up.

Every code has a *kind*: ``"ok"``, ``"flag"`` (the stride map is smooth and the numbers valid,
but a cycle ending there is not physical — only ever attached to a converged cycle),
``"fatal"`` (the numbers of the stride cannot be used) or ``"pending"`` (paused, not run).
:func:`status_message` turns a code into words for people; the CLI prints those words, never
the integer.
"""
from __future__ import annotations

import dataclasses
import enum

import jax.numpy as jnp
import numpy as np


class Status(enum.IntEnum):
    """Generic per-element outcomes (hybrid layer and solvers)."""

    OK = 0  #: stride completed normally / cycle converged
    MAX_ITERATIONS = 6  #: Newton / corrector iterations exhausted without convergence
    NONFINITE = 7  #: a NaN or infinity appeared
    SINGULAR = 8  #: a linear system in the solve was singular
    NO_EVENT = 9  #: hybrid layer: no terminal event within the phase time limit
    NO_CYCLE = 12  #: a model-level solve established that no cycle exists
    INTERRUPTED = 13  #: not computed: the run was interrupted before this element
    RUNNING = 14  #: a phase or stride paused by its step budget, to be resumed by the caller
    DIVERGED = 15  #: the state or an event time left the model's sane region (blew up)
    OTHER_GAIT = 16  #: flag: converged, but to a gait the caller did not ask for


@dataclasses.dataclass(frozen=True)
class StatusInfo:
    """What a registered code means: its enum ``member``, ``message`` and ``kind``."""

    member: enum.IntEnum
    message: str
    kind: str

    @property
    def word(self) -> str:
        return self.message.split(":")[0]


_REGISTRY: dict[int, StatusInfo] = {}
_KINDS = ("ok", "flag", "fatal", "pending")


def register_status(enum_cls, messages: dict, kinds: dict | None = None):
    """Register the codes of ``enum_cls`` (an ``IntEnum``) with their ``messages`` (one per
    member: ``"word(s): advice"``) and ``kinds`` (default ``"fatal"``).  Raises ``ValueError``
    if a code is already taken by another member.  Returns ``enum_cls``."""
    kinds = kinds or {}
    for member in enum_cls:
        if member not in messages:
            raise ValueError(f"no message for {enum_cls.__name__}.{member.name}")
        kind = kinds.get(member, "fatal")
        if kind not in _KINDS:
            raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
        old = _REGISTRY.get(int(member))
        # the same enum defined again (a notebook cell or a script run twice) re-registers
        same = old is not None and (type(old.member).__name__, old.member.name) == (
            enum_cls.__name__, member.name)
        if old is not None and old.member is not member and not same:
            raise ValueError(f"status code {int(member)} of {enum_cls.__name__}.{member.name} "
                             f"is taken by {type(old.member).__name__}.{old.member.name}")
        _REGISTRY[int(member)] = StatusInfo(member, messages[member], kind)
    return enum_cls


register_status(Status, {
    Status.OK: "converged",
    Status.MAX_ITERATIONS: "max iterations: Newton did not converge (try another initial "
    "guess, or a parameter set nearer a known cycle)",
    Status.NONFINITE: "non-finite: a NaN or infinity appeared in the computation",
    Status.SINGULAR: "singular: the Newton/linear system was singular (the guess may sit on a "
    "degenerate family; try another guess)",
    Status.NO_EVENT: "no event: no terminal guard fired within the phase time limit",
    Status.NO_CYCLE: "no cycle exists for these parameters",
    Status.INTERRUPTED: "interrupted: the run was stopped before this element was computed",
    Status.RUNNING: "running: the integration was paused by its step budget (resume it)",
    Status.DIVERGED: "diverged: the state left the model's sane region (it blew up within a "
    "step; try smaller steps or a gentler guess)",
    Status.OTHER_GAIT: "other gait: converged to a cycle of a gait that was not asked for "
    "(see the solution's gait label; widen gaits= or try another guess)",
}, {Status.OK: "ok", Status.RUNNING: "pending", Status.INTERRUPTED: "fatal",
    Status.OTHER_GAIT: "flag"})


def status_info(code) -> StatusInfo:
    """The :class:`StatusInfo` of a code (``ValueError`` for an unregistered one)."""
    try:
        return _REGISTRY[int(code)]
    except KeyError:
        raise ValueError(f"unknown status code {int(code)}") from None


def status_word(code) -> str:
    """Short word(s) for a status code, e.g. ``"converged"`` or ``"no landing"``."""
    return status_info(code).message.split(":")[0]


def status_message(code) -> str:
    """The full sentence for a status code, written as advice where possible."""
    return status_info(code).message


def status_words(codes) -> list[str]:
    """Vectorised :func:`status_word` over an array of codes (any shape, flattened)."""
    return [status_word(c) for c in np.asarray(codes).ravel()]


def status_kind(code) -> str:
    """``"ok"``, ``"flag"``, ``"fatal"`` or ``"pending"``."""
    return status_info(code).kind


def all_statuses() -> list[StatusInfo]:
    """Every registered status, ordered by code (for documentation and ``--help``)."""
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def codes_of_kind(kind: str) -> tuple[int, ...]:
    return tuple(k for k, v in sorted(_REGISTRY.items()) if v.kind == kind)


def is_fatal(code):
    """Boolean array (traceable): True where a stride status means its numbers cannot be used
    (every registered code of kind ``"fatal"``, plus codes nobody registered)."""
    import jax.numpy as jnp

    code = jnp.asarray(code)
    usable = jnp.zeros(code.shape, dtype=bool)
    for c in codes_of_kind("ok") + codes_of_kind("flag") + codes_of_kind("pending"):
        usable = usable | (code == c)
    return ~usable


def is_flag(code):
    """Boolean array (traceable): True where the status is a flag (valid numbers, not physical)."""
    import jax.numpy as jnp

    code = jnp.asarray(code)
    out = jnp.zeros(code.shape, dtype=bool)
    for c in codes_of_kind("flag"):
        out = out | (code == c)
    return out


def is_converged(code):
    """Boolean array (traceable): True where a *cycle* status says the numbers are a cycle's
    (kind ``"ok"``, or ``"flag"``: converged, valid numbers, not physical); False for a
    failure (``"fatal"``), a paused or interrupted solve (``"pending"``) and unregistered
    codes.  The results of the elements where it is False are NaN
    (:func:`jaxgait.gait.mask_failed`)."""
    import jax.numpy as jnp

    code = jnp.asarray(code)
    out = jnp.zeros(code.shape, dtype=bool)
    for c in codes_of_kind("ok") + codes_of_kind("flag"):
        out = out | (code == c)
    return out


class SolveError(RuntimeError):
    """Raised by a front door called with ``throw=True`` when an element did not succeed."""

    def __init__(self, codes, what: str = "solve"):
        codes = np.atleast_1d(np.asarray(codes))
        bad = codes[codes != Status.OK]
        words = sorted({status_word(c) for c in bad})
        first = status_message(bad[0]) if bad.size else ""
        super().__init__(f"{what} failed for {bad.size} of {codes.size} element(s) "
                         f"({', '.join(words)}): {first}")
        self.codes = codes


def check_throw(codes, throw: bool, what: str = "solve"):
    """Raise :class:`SolveError` if ``throw`` and any code is not ``OK`` (host side only: with
    traced codes, under ``jit``/``vmap``/``grad``, ``throw=True`` is a ``ValueError``)."""
    if throw:
        import jax

        if any(isinstance(c, jax.core.Tracer) for c in jax.tree.leaves(codes)):
            raise ValueError(f"throw=True needs concrete results: call the {what} outside "
                             "jit/vmap/grad (inside, read the result's status instead)")
        codes = np.asarray(codes)
        if np.any(codes != Status.OK):
            raise SolveError(codes, what)


def nan_where(keep, a):
    """``a`` where ``keep`` (broadcast over ``a``'s trailing axes), NaN elsewhere; integer and
    boolean leaves unchanged."""
    if not jnp.issubdtype(jnp.result_type(a), jnp.inexact):
        return a
    keep = jnp.reshape(keep, jnp.shape(keep) + (1,) * (jnp.ndim(a) - jnp.ndim(keep)))
    return jnp.where(keep, a, jnp.nan)
