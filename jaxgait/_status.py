"""Status codes carried by every result, born where a failure happens.

Inside ``jit``/``vmap`` nothing can raise, so each stride, phase and cycle result carries an
integer ``status`` per element.  :func:`status_message` turns a code into words for people;
the CLI prints those words, never the integer.
"""
from __future__ import annotations

import enum

import numpy as np


class Status(enum.IntEnum):
    """Per-element outcome of a phase, a stride or a steady-cycle solve."""

    OK = 0  #: stride completed normally / cycle converged
    NO_LANDING = 1  #: the swing foot did not strike within the flight time limit
    NO_TAKEOFF = 2  #: the leg force did not vanish within the stance time limit
    FELL = 3  #: the hip reached the ground (or the stance leg bottomed out on its foot)
    SWING_CLEARANCE = 4  #: the swing foot is below the ground at take-off (cannot clear)
    NEGATIVE_IMPULSE = 5  #: the landing impulse would need the ground to pull on the foot
    MAX_ITERATIONS = 6  #: Newton / corrector iterations exhausted without convergence
    NONFINITE = 7  #: a NaN or infinity appeared
    SINGULAR = 8  #: a linear system in the solve was singular
    NO_EVENT = 9  #: generic hybrid layer: no terminal event within the phase time limit
    FRICTION_JAM = 10  #: slipping contact force has no solution (cos θ ∓ μ sin θ ≤ 0)
    MAX_SWITCHES = 11  #: too many stick/slip switches in one stance
    NO_CYCLE = 12  #: a model-level solve established that no cycle exists
    INTERRUPTED = 13  #: not computed: the run was interrupted before this element
    RUNNING = 14  #: a phase or stride paused by its step budget, to be resumed by the caller


_MESSAGES = {
    Status.OK: "converged",
    Status.NO_LANDING: "no landing: the swing foot did not strike the ground within the flight time "
    "limit (try a larger max_flight_time, or a less energetic initial guess)",
    Status.NO_TAKEOFF: "no take-off: the leg force did not vanish within the stance time limit",
    Status.FELL: "fell: the hip reached the ground or the stance leg collapsed onto its foot",
    Status.SWING_CLEARANCE: "swing foot touches down before lift-off: the swing foot is below the "
    "ground at take-off (the failure of the paper's figure 4)",
    Status.NEGATIVE_IMPULSE: "negative impulse: stopping the landing foot would need the ground to "
    "pull on it (physically impossible; see §7.3 and §11 of McGeer 1989)",
    Status.MAX_ITERATIONS: "max iterations: Newton did not converge (try another initial guess)",
    Status.NONFINITE: "non-finite: a NaN or infinity appeared in the computation",
    Status.SINGULAR: "singular: the Newton/linear system was singular",
    Status.NO_EVENT: "no event: no terminal guard fired within the phase time limit",
    Status.FRICTION_JAM: "friction jam: the slipping contact force has no solution "
    "(cos θ_C ∓ μ sin θ_C ≤ 0)",
    Status.MAX_SWITCHES: "too many stick/slip switches within one stance",
    Status.NO_CYCLE: "no cycle exists for these parameters",
    Status.INTERRUPTED: "interrupted: the run was stopped before this element was computed",
    Status.RUNNING: "running: the integration was paused by its step budget (resume it)",
}

#: codes after which the numbers of a stride cannot be trusted.  SWING_CLEARANCE and
#: NEGATIVE_IMPULSE are *flags*: the stride map is still smooth and well defined there (Newton
#: may pass through such states), but a cycle that ends with one is not physical.
FATAL_STRIDE = (
    Status.NO_LANDING,
    Status.NO_TAKEOFF,
    Status.FELL,
    Status.NONFINITE,
    Status.NO_EVENT,
    Status.FRICTION_JAM,
    Status.MAX_SWITCHES,
)


def status_word(code) -> str:
    """Short word(s) for a status code, e.g. ``"converged"`` or ``"no landing"``."""
    code = Status(int(code))
    return _MESSAGES[code].split(":")[0]


def status_message(code) -> str:
    """The full sentence for a status code, written as advice where possible."""
    return _MESSAGES[Status(int(code))]


def status_words(codes) -> list[str]:
    """Vectorised :func:`status_word` over an array of codes (any shape, flattened)."""
    return [status_word(c) for c in np.asarray(codes).ravel()]


def is_fatal(code):
    """Boolean array: True where a stride status means its numbers cannot be used."""
    import jax.numpy as jnp

    code = jnp.asarray(code)
    out = jnp.zeros(code.shape, dtype=bool)
    for c in FATAL_STRIDE:
        out = out | (code == int(c))
    return out
