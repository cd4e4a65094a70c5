"""Steady running cycles (McGeer 1989 eqs 3–5): the running biped's doors into the gait layer.

With θ_CT pinned (it sets the energy level, §4), the unknowns are the other four take-off
variables and the slope, ``z = (θ_FT, Ω_CT, Ω_FT, l̇_CT, γ)``, and the equations are
``S(x; γ) − x = 0``; the Newton iteration, its drivers and the stability analysis are the
generic ones of :mod:`jaxgait.gait`, applied to :class:`~jaxgait.running.RunningModel`.
"""
from __future__ import annotations

import jax.numpy as jnp

from .. import _deprecate
from ..gait import CycleSolution, NewtonOptions
from ..gait import solve_cycle as _gait_solve_cycle
from ..gait import stride_and_jacobian as _gait_stride_and_jacobian
from ._model import RunningModel
from ._params import RunningParams
from ._stride import DEFAULT_OPTIONS, StrideOptions

PI = jnp.pi
__all__ = ["CycleSolution", "NewtonOptions", "paper_guess", "solve_cycle", "stride_and_jacobian"]


def paper_guess(theta_ct, speed=1.0, ldot_c=1.0):
    """The paper's initial estimate (§4): θ_F = π − θ_C, Ω_C = −Ω_F = V, l̇_C ≈ 1, γ = 0.

    Returns ``(state, gamma)``.
    """
    theta_ct = jnp.asarray(theta_ct, dtype=jnp.float64)
    v = jnp.asarray(speed, dtype=jnp.float64)
    state = jnp.stack([theta_ct, PI - theta_ct, v, -v, jnp.asarray(ldot_c, jnp.float64)])
    return state, jnp.zeros(())


def stride_and_jacobian(x, params: RunningParams, options: StrideOptions = DEFAULT_OPTIONS):
    """Stride result and ∇S (5×5, or 6×6 with friction) together, one forward-mode pass."""
    _, res, _, jac = _gait_stride_and_jacobian(RunningModel(options), x, params)
    return res, jac


def solve_cycle(state0, gamma0, params: RunningParams, *,
                stride_options: StrideOptions = DEFAULT_OPTIONS,
                newton: NewtonOptions = NewtonOptions()) -> CycleSolution:
    """**Deprecated** (one release): use the gait layer's front door,
    ``jaxgait.gait.solve_cycle(RunningModel(stride_options), state0, gamma0, params,
    newton)``, which this calls (the same program, bit for bit).

    Newton solve of eq 5 from one initial guess for one parameter set (jit/vmap-able; the
    warning is emitted when called or traced).  ``state0[0]`` is θ_CT and stays pinned.  See
    :func:`jaxgait.running.find_cycle` for the batched, validated entry point."""
    _deprecate.warn("jaxgait.running.solve_cycle",
                    "jaxgait.gait.solve_cycle(RunningModel(stride_options), state0, gamma0, "
                    "params, newton)")
    return _gait_solve_cycle(RunningModel(stride_options), state0, gamma0, params, newton)
