"""JSON-ready reports and continuation hooks for the CLI (``jaxgait cycle/locus --model walking``).

- :func:`walking_parameter_names` — the names :func:`walking_cycle_report` accepts.
- :func:`walking_cycle_report` — one steady cycle (linearised stance, or the exact walker) as a
  dict of plain Python numbers.
- :func:`walking_fixed_point_residual` / :func:`walking_locus_problem` — the steady-cycle
  condition as ``F(u, p) = 0`` for ``continuation.trace``: ``u = (α0, τ0)``, ``p`` a scalar
  parameter (default the slope ``γ``), forward-mode differentiable, no loops inside.
"""
from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import _compile
from .._status import Status, status_word
from ._cycle import cycle_residual, linear_steady_cycle
from ._params import PARAMETER_NAMES, WalkerParams

_EXTRA = ("alpha0",)


def walking_parameter_names() -> list[str]:
    """Names accepted in ``overrides``: ``alpha0`` (step angle, default 0.3) and every field of
    :class:`WalkerParams`."""
    return list(_EXTRA) + list(PARAMETER_NAMES)


def _params_from(overrides: dict):
    unknown = sorted(set(overrides) - set(walking_parameter_names()))
    if unknown:
        raise ValueError(f"unknown walking parameter(s) {unknown}; "
                         f"known: {walking_parameter_names()}")
    values = {}
    for k, v in overrides.items():
        try:
            values[k] = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"walking parameter {k!r} must be a number, got {v!r}") from None
    alpha0 = values.pop("alpha0", 0.3)
    if not (0.0 < alpha0 < 1.0):
        raise ValueError(f"alpha0 must lie in (0, 1), got {alpha0!r}")
    return WalkerParams(**values), alpha0


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


@functools.cache
def _jit():
    # one cycle per call: compiled as the library compiles its single-problem programs
    # (jaxgait._compile: fusion emitters and LLVM optimisation off; the report's solve takes
    # milliseconds, its compile seconds), built at first use (the options ask for the backend)
    return _compile.jit(lambda p, a: linear_steady_cycle(p, a), lanes=1)


def _jit_linear(p, alpha0):
    # α0 as a float64 array (not a weakly typed Python float), so that every caller — the
    # reports, the locus and the tests' shared fixture — uses one compiled solve
    return _jit()(p, jnp.asarray(alpha0, jnp.float64))


def walking_cycle_report(overrides: dict, exact: bool = False) -> dict:
    """Steady walking cycle as a JSON-ready dict.

    **Arguments:** ``overrides``: ``{name: value}`` for names in
    :func:`walking_parameter_names` (the rest default); ``exact``: use the exact nonlinear walker
    (``delta_l`` must then be 0; the torso, if any, is perfectly stabilised).

    **Returns:** ``{"status": word ("converged" on success), "alpha0", "tau0", "omega": [Ω_C,
    Ω_F], "gamma", "eigenvalues": [[re, im], …], "max_abs_z", "omega_F", "model", "params":
    {...}}``; non-finite numbers become ``None``.  The exact cycle comes from
    :func:`jaxgait.gait.find_cycle` on :class:`~jaxgait.walking.ExactWalker` started from the
    linearised cycle (without one, the report carries the linearised solve's status); its
    eigenvalues are listed speed mode first, then the swing modes (``omega_F`` is ``None``).

    **Raises:** ``ValueError`` for an unknown name, a non-numeric value or a value out of range.
    """
    params, alpha0 = _params_from(dict(overrides))
    if exact and float(params.delta_l) != 0.0:
        raise ValueError("the exact walker does not model delta_l; use exact=False")
    fp = jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), params)
    if exact:
        # the gait layer on the ExactWalker model (α0 pinned, γ solved), from the linearised
        # cycle (the model's default guess, here by the linear report's compiled solve)
        from ..gait import find_cycle
        from ._model import ExactWalker, ExactWalkerParams

        lin = _jit_linear(fp, alpha0)
        if int(lin.status) != Status.OK:  # no starting point: report why
            nan = np.full(2, np.nan)
            status, gamma, tau0, omega, eig = lin.status, np.nan, np.nan, nan, nan + 0j
            max_abs_z = np.nan
        else:
            c = find_cycle(ExactWalker(), ExactWalkerParams(walker=fp), alpha0,
                           guess=np.concatenate([[alpha0], np.asarray(lin.omega)]),
                           solved_guess=float(lin.gamma), progress=False)
            status, gamma, tau0, omega = c.status, c.gamma, c.stride.tau, c.state[1:]
            eig, max_abs_z = c.modes.eigenvalues, c.modes.max_magnitude
        omega_F = float("nan")
    else:
        c = _jit_linear(fp, alpha0)
        status, gamma, tau0, omega = c.status, c.gamma, c.tau0, c.omega
        eig, max_abs_z, omega_F = c.eigenvalues, c.max_abs_z, float(c.omega_F)
    eig = np.asarray(eig)
    return {
        "status": status_word(int(status)),
        "model": "exact" if exact else "linearised",
        "alpha0": float(alpha0),
        "tau0": _num(tau0),
        "omega": [_num(v) for v in np.asarray(omega)],
        "gamma": _num(gamma),
        "eigenvalues": [[_num(z.real), _num(z.imag)] for z in eig],
        "max_abs_z": _num(max_abs_z),
        "omega_F": _num(omega_F),
        "params": {k: float(getattr(params, k)) for k in PARAMETER_NAMES},
    }


def walking_fixed_point_residual(u, p, *, param: str = "gamma",
                                 params: WalkerParams = WalkerParams(), gamma=0.0):
    """Steady-cycle condition (eq 21/41) as ``F(u, p)`` for continuation.

    ``u = (α0, τ0)``; ``p`` is the value of ``param`` — ``"gamma"`` (the slope) or any field of
    :class:`WalkerParams` (then the slope is the fixed ``gamma``).  Returns the 2-vector of eq 21;
    smooth (matrix exponentials and solves only), so ``jax.jacfwd`` gives exact Jacobians.

    Wiring ``jaxgait locus --model walking --param gamma``::

        F, u0, p0 = walking_locus_problem("gamma", {"R": 0.4})
        branch = continuation.trace(F, u0, p0, ...)

    The branch carries ``α0`` and ``τ0`` along the slope; stability along it comes from
    :func:`linear_steady_cycle` at each ``α0`` (with that branch's parameters).
    """
    u = jnp.asarray(u, float)
    if param == "gamma":
        g, q = p, params
    else:
        if param not in PARAMETER_NAMES:
            raise ValueError(f"unknown walking parameter {param!r}; known: "
                             f"{['gamma'] + list(PARAMETER_NAMES)}")
        g, q = gamma, params.replace(**{param: p})
    return cycle_residual(q, u[0], u[1], g)[0]


def walking_locus_problem(param: str = "gamma", overrides: dict | None = None):
    """``(F, u0, p0)`` for ``continuation.trace``: ``F(u, p)`` of
    :func:`walking_fixed_point_residual` with the other parameters from ``overrides`` (which may
    include ``alpha0``, the starting step angle, default 0.3), and a starting point on the
    synthetic-wheel-like branch from :func:`linear_steady_cycle`.  ``ValueError`` if that has no
    cycle.
    """
    params, alpha0 = _params_from(dict(overrides or {}))
    if param != "gamma" and param not in PARAMETER_NAMES:
        raise ValueError(f"unknown walking parameter {param!r}; known: "
                         f"{['gamma'] + list(PARAMETER_NAMES)}")
    c = _jit_linear(jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), params), alpha0)
    if int(c.status) != Status.OK:
        raise ValueError(f"no steady walking cycle at the starting point: {status_word(c.status)}")
    gamma = float(c.gamma)
    u0 = jnp.array([alpha0, float(c.tau0)])
    p0 = gamma if param == "gamma" else float(getattr(params, param))

    def F(u, p):
        return walking_fixed_point_residual(u, p, param=param, params=params, gamma=gamma)

    return F, u0, jnp.asarray(p0)
