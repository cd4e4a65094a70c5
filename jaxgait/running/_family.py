"""Families of steady running cycles and their root loci (figures 3–14, 18–23 of McGeer 1989).

The generic :mod:`continuation` package traces ``F(u, p) = 0``; this module hands it the
steady-cycle equations of eq 5 with one model parameter as ``p``:

- ``param = "theta_ct"`` (the speed control of figures 3, 5, 8): ``u = (θ_F, Ω_C, Ω_F, l̇_C, γ)``
  and θ_CT = p;
- ``param = "gamma"`` (slope): θ_CT is freed instead, ``u = (θ_C, θ_F, Ω_C, Ω_F, l̇_C)``;
- any other parameter (``K_hip``, ``K_leg``, ``d_leg``, ``d_hip``, ``R``, ``r_gyr``, ``c``,
  ``m_T``, ``w``, ``l_theta``, ``T_T``, ``mu``, ``m_f``): ``u = (θ_F, Ω_C, Ω_F, l̇_C, γ)`` at fixed
  θ_CT.  With ``constant_scissor=True`` (for ``r_gyr``, ``c``, ``m_T``, ``w``) ``K_hip`` is
  adjusted along the branch so that ω_sc (eq 64) keeps its starting value (§12.2–12.4).

The continuation itself, the extras (eigen-analysis from the corrector's Jacobian), the
bifurcation tests and the mode tracking are the gait layer's (:func:`jaxgait.gait.trace_family`);
this module adds the running biped's choices: its outputs along a branch, the end where the
flight phase vanishes, and the constant-scissor adjustment of K_hip.
The branch ends at the parameter bound, after ``max_steps``, or where the cycle stops being
physical: the status of the first rejected point (e.g. swing foot touching down before lift-off,
figure 4's failure; negative impulse; no take-off) is reported in words, as is a vanishing
flight phase.
"""
from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..gait import GaitFamily, trace_family as _gait_trace_family
from ..gait import family_problem as _gait_family_problem
from ..gait import track_modes as _gait_track_modes
from ._dynamics import scissor_frequency
from ._model import running_model
from ._params import PARAM_NAMES, RunningParams, default_params, validate
from ._stride import FRICTION_OPTIONS, StrideOptions

CONTINUABLE = ("theta_ct",) + tuple(PARAM_NAMES)
SCISSOR_PARAMS = ("r_gyr", "c", "m_T", "w")
from ._model import MIN_FLIGHT_TIME  # noqa: F401 - the end of a branch (figure 4)
__all__ = ["CONTINUABLE", "GaitFamily", "constant_scissor_k_hip", "family_problem",
           "trace_family", "track_modes"]


def _k_hip_for(omega_sc, p: RunningParams):
    """K_hip giving scissor frequency ``omega_sc`` (eq 64 solved for K_hip)."""
    return 0.5 * omega_sc**2 * p.m_leg * (p.r_gyr**2 + (1.0 - p.c) ** 2 + p.w**2)


def constant_scissor_k_hip(params: RunningParams, **changes):
    """K_hip that keeps ω_sc (eq 64) of ``params`` fixed after changing ``r_gyr``, ``c``,
    ``m_T`` or ``w`` (§12.2–12.4).  Works on batches."""
    bad = set(changes) - set(SCISSOR_PARAMS)
    if bad:
        raise ValueError(f"constant_scissor_k_hip changes only {SCISSOR_PARAMS}; got {sorted(bad)}")
    w_sc = scissor_frequency(params)
    return _k_hip_for(w_sc, params.replace(**changes))


@dataclasses.dataclass(frozen=True)
class ConstantScissor:
    """Adjustment along a branch: K_hip such that ω_sc (eq 64) keeps the base parameters'
    value (§12.2–12.4)."""

    def __call__(self, params: RunningParams, base: RunningParams) -> RunningParams:
        return params.replace(K_hip=_k_hip_for(scissor_frequency(base), params))


def track_modes(eigenvalues, eigenvectors, labels0):
    """:func:`jaxgait.gait.track_modes` without the permutations: ``(eigenvalues, labels)``."""
    z, lab, _ = _gait_track_modes(eigenvalues, eigenvectors, labels0)
    return z, lab


def _options(param, params, stride_options):
    if stride_options is not None:
        return stride_options
    return FRICTION_OPTIONS if param == "mu" else None


def family_problem(param: str, params: RunningParams | None = None, *, theta_ct: float = 0.45,
                   constant_scissor: bool = False, stride_options: StrideOptions | None = None):
    """The steady-cycle equations as a generic continuation problem.

    **Returns:** ``(F, args)`` with ``F(u, p, *args) = S(x; p) − x`` for
    ``continuation.trace(F, u0, p0, args=args, ...)`` or ``continuation.trace_batch`` (many
    branches at once).  ``u`` is ``(θ_F, Ω_C, Ω_F, l̇_C, [v_foot,] γ)`` (θ_CT pinned) or, for
    ``param="gamma"``, the take-off state.  Use :func:`trace_family` for the full analysis.
    """
    if param not in CONTINUABLE:
        raise ValueError(f"param must be one of {', '.join(CONTINUABLE)}; got {param!r}")
    params = default_params() if params is None else validate(params)
    model = running_model(params, _options(param, params, stride_options))
    return _gait_family_problem(model, param, params, theta_ct,
                                adjust=ConstantScissor() if constant_scissor else None)


def trace_family(param: str, p_from: float, p_to: float, params: RunningParams | None = None,
                 *, theta_ct: float = 0.45, start=None, constant_scissor: bool = False,
                 max_steps: int = 200, ds: float | None = None, ds_max: float | None = None,
                 stride_options: StrideOptions | None = None, progress: bool = False,
                 callback=None) -> GaitFamily:
    """Continue a steady running cycle in ``param`` from ``p_from`` towards ``p_to``.

    **Arguments:** ``param`` (one of :data:`CONTINUABLE`), the range, base ``params``
    (default biped), ``theta_ct`` (fixed unless it is the parameter), ``start`` (a converged
    :class:`CycleSolution` at ``p_from``; found by :func:`find_cycle` if omitted),
    ``constant_scissor`` (adjust K_hip to keep ω_sc, for r_gyr/c/m_T/w), ``max_steps``,
    ``ds`` (initial arclength step; default |p_to − p_from|/40), ``ds_max`` (largest step;
    default max(|p_to − p_from|/10, ds)), ``progress`` bar, and
    ``callback(branch_so_far)``.  Ctrl-C returns the family traced so far.

    **Returns:** :class:`~jaxgait.gait.GaitFamily`.  Raises ``ValueError`` for bad input and
    if no cycle is found at the start.
    """
    if param not in CONTINUABLE:
        raise ValueError(f"param must be one of {', '.join(CONTINUABLE)}; got {param!r}")
    if constant_scissor and param not in SCISSOR_PARAMS:
        raise ValueError(f"constant_scissor applies to {SCISSOR_PARAMS}, not {param!r}")
    if not (np.isfinite(p_from) and np.isfinite(p_to)) or p_from == p_to:
        raise ValueError(f"need finite p_from != p_to; got {p_from}, {p_to}")
    params = default_params() if params is None else validate(params)
    if param != "theta_ct":
        params = validate(params.replace(**{param: p_from}))
    model = running_model(params, _options(param, params, stride_options))
    return _gait_trace_family(model, param, p_from, p_to, params, pinned_value=theta_ct,
                              start=start, adjust=ConstantScissor() if constant_scissor else None,
                              max_steps=max_steps, ds=ds, ds_max=ds_max, progress=progress,
                              callback=callback)
