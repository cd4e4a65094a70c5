"""The walker's one scalar root finder: Newton's method kept inside a sign-change bracket.

Used for the heel-strike time of the S-to-S map (:func:`~jaxgait.walking.step_to_step`), the
step period of the linearised cycle (the scan of ``a × B = 0`` in ``τ``) and the synthetic
wheel's ``ω_F τ0`` (McGeer 1988 eq 3).
"""
from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
from jax import lax


def below_zero(value):
    """The default side test of :func:`bracketed_newton`: ``lo`` is where ``f < 0``."""
    return value < 0


def bracketed_newton(value_and_slope: Callable, lo, hi, iterations: int, *,
                     on_lo_side: Callable = below_zero):
    """A root of the scalar ``f`` in the bracket ``[lo, hi]`` (``f`` changes sign across it),
    by a fixed count of safeguarded Newton steps; values only (no derivative is taken through
    the iteration: callers add one implicit-function step where they need tangents).

    From the midpoint, each step evaluates ``(f(t), f'(t)) = value_and_slope(t)``, moves the
    end on ``t``'s side to ``t`` (``on_lo_side(f(t))``: the side of ``lo``; default
    ``f(t) < 0``), and takes the Newton step ``t − f/f'`` (``f' = 0`` read as 1); a step that
    leaves the open bracket or is not finite is replaced by the bracket's midpoint, so the
    iteration never leaves the bracket and converges quadratically once Newton is inside.

    **Arguments:** ``value_and_slope(t) -> (f, f')`` traceable; ``lo``, ``hi`` scalars;
    ``iterations`` (static) the number of steps.  **Returns** the last iterate.
    """

    def body(_, carry):
        t, lo, hi = carry
        val, dval = value_and_slope(t)
        lo_side = on_lo_side(val)
        lo = jnp.where(lo_side, t, lo)
        hi = jnp.where(lo_side, hi, t)
        t_new = t - val / jnp.where(dval != 0, dval, 1.0)
        bad = (t_new <= lo) | (t_new >= hi) | ~jnp.isfinite(t_new)
        return jnp.where(bad, 0.5 * (lo + hi), t_new), lo, hi

    t, _, _ = lax.fori_loop(0, iterations, body, (0.5 * (lo + hi), lo, hi))
    return t
