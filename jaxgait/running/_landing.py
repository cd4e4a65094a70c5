"""The landing-to-landing stride function of the running biped (McGeer 1989, end of §9).

The stride function S of eq 1 maps take-off to take-off: flight, then stance.  For foot
placement the paper suggests the other cut: "adjust l_θ or T_T during stance to control the
point of landing after the subsequent flight phase … linearise a *landing-to-landing* stride
function with respect to the state and control variables".  Here that map is

    y_{n+1}, D_n = L(y_n; p_n)

with ``y = (θ_C, θ_F, Ω_C, Ω_F, l̇_C)`` the state of the new stance leg just *after* the
landing impulse (appendix F, zero slip: the foot rolls, ``ẏ_c = R Ω_C``), the stance leg at
its relaxed length ``l_zf = 1 + l_θ θ_C`` (eq 16) — the mirror image of the take-off state
of eq 1, whose leg length follows from ``F_leg = 0`` — and ``D_n`` the distance along the
ground from this touchdown's contact point to the next one's.  One map: stance (eq 80) →
take-off (F_leg = 0) → flight (eqs 62–63) → foot strike → landing impulse (eqs 88–90) →
relabelling (the new stance leg is C).  The parameters ``p_n`` (the controls ``l_θ``, ``T_T``
among them) hold from this touchdown to the next, impulse included.  As in eq 1 and eq 22,
where the take-off state's leg length follows from the stride's own ``l_θ``, a change of
``l_θ`` between strides moves the hip along the stance leg by ``Δl_θ θ_C`` at the section.

On a steady cycle of S, ``L``'s fixed point is the cycle's post-impulse landing state
(:func:`takeoff_to_landing` of the cycle's take-off state) and ``D`` equals the stride ``s``.
Zero-slip contact only (with finite friction a foot may land sliding, and the landing state
would need ``v_foot``).
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._status import Status
from ..hybrid import integrate_phase
from . import _dynamics as dyn
from ._contact import FLIGHT_PLAIN, STANCE_PLAIN, landing, phase_status
from ._params import RunningParams
from ._status import RunningStatus
from ._stride import (DEFAULT_OPTIONS, DIVERGENCE_BOUND, NEGATIVE_IMPULSE_TOL,
                      SWING_CLEARANCE_TOL, StrideOptions, stance_to_flight, takeoff_to_stance)

__all__ = ["LandingStride", "landing_stride", "takeoff_to_landing", "landing_chart"]


class LandingStride(eqx.Module):
    """Outputs of one landing-to-landing stride (a leading batch axis under ``vmap``).

    - ``state``: the next landing state (after its impulse, relabelled: the new stance leg
      is C), ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)``;
    - ``step``: ``D``, touchdown contact point to the next touchdown contact point, along the
      ground (for ``R = 0`` the distance between the footprints);
    - ``tau``, ``tau_c``, ``tau_b``: landing-to-landing time, stance time, flight time;
    - ``takeoff_state``: the take-off state in between (the state of eq 1);
    - ``impulse``: the next landing's impulse, signed (negative: the ground would pull);
    - ``status``: a :class:`~jaxgait.Status` / :class:`~jaxgait.running.RunningStatus`
      code (failures of the phases, non-finite or diverged numbers; the flags
      ``SWING_CLEARANCE`` at take-off and ``NEGATIVE_IMPULSE`` at the next landing).
    """

    state: jax.Array
    step: jax.Array
    tau: jax.Array
    tau_c: jax.Array
    tau_b: jax.Array
    takeoff_state: jax.Array
    impulse: jax.Array
    status: jax.Array


def _check(y, p, options):
    if options.friction:
        raise ValueError("landing_stride is the zero-slip map (the landing state has no "
                         "v_foot); use StrideOptions with contact=ZeroSlip()")
    if jnp.ndim(y) != 1 or jnp.shape(y)[0] != 5:
        raise ValueError(f"the landing state has shape (5,) (θ_C, θ_F, Ω_C, Ω_F, l̇_C), got "
                         f"shape {jnp.shape(y)}; vmap for a batch")
    batched = [n for n in ("K_leg", "l_theta", "T_T") if jnp.ndim(getattr(p, n)) > 0]
    if batched:
        raise ValueError(f"landing_stride takes one parameter set ({batched[0]} is batched); "
                         "use jax.vmap")


def landing_chart(y, p: RunningParams):
    """Landing state → stance-chart state ``(y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C)``:
    ``l_C = l_zf(θ_C)`` (eq 16), ``y_c = R θ_C`` (origin at the midstance contact point,
    eq 66), rolling ``ẏ_c = R Ω_C``."""
    th_c, th_f, om_c, om_f, ld = y[0], y[1], y[2], y[3], y[4]
    return jnp.stack([p.R * th_c, th_c, th_f, dyn.leg_free_length(th_c, p), p.R * om_c,
                      om_c, om_f, ld])


def _flight_and_landing(xf0, p, options):
    fl = integrate_phase(FLIGHT_PLAIN, xf0, p, options.flight)
    xs_l, impulse, _, _ = landing(fl.x, p)
    return fl, xs_l, impulse


def _next_landing_state(xs_l):
    return jnp.stack([xs_l[1], xs_l[2], xs_l[5], xs_l[6], xs_l[7]])


def landing_stride(y, params: RunningParams, options: StrideOptions = DEFAULT_OPTIONS, *,
                   flight_params: RunningParams | None = None) -> LandingStride:
    """The landing-to-landing stride ``L`` (module docstring) for one landing state ``y``
    and one parameter set.  Pure and jittable; ``jax.jacfwd`` it in ``y`` and in any float
    parameter (the controls ``l_theta``, ``T_T``) for exact derivatives, event-time
    sensitivities of take-off and foot strike included.  ``flight_params``: other
    parameters for the flight and the next landing (default ``params``): controls that act
    in stance only (§9: "adjust l_θ or T_T during stance"), the landing leg's relaxed
    length then that of ``flight_params``.

    **Returns:** :class:`LandingStride`.
    """
    p = params
    y = jnp.asarray(y, jnp.float64)
    _check(y, p, options)
    xs0 = landing_chart(y, p)
    st = integrate_phase(STANCE_PLAIN, xs0, p, options.stance)
    st_status = phase_status(st, RunningStatus.NO_TAKEOFF)
    x_to = options.contact.takeoff_state(st.x, p)
    xf0 = stance_to_flight(st.x, p)
    clearance = dyn.swing_foot_height(xf0, p if flight_params is None else flight_params)
    pf = p if flight_params is None else flight_params
    fl, xs_l, impulse = _flight_and_landing(xf0, pf, options)
    fl_status = phase_status(fl, RunningStatus.NO_LANDING)
    # contact points: y_c at this touchdown (R θ_C) and at the next (the landing chart's y_c,
    # in the same frame: the stance chart's y continues into flight)
    step = xs_l[0] - p.R * y[0]
    y_next = _next_landing_state(xs_l)
    outputs = (y_next, step, st.t, fl.t, x_to, impulse)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(o)) for o in outputs]))
    bounded = jnp.all(jnp.stack([jnp.all(jnp.abs(o) <= DIVERGENCE_BOUND) for o in outputs]))
    status = jnp.asarray(Status.OK, jnp.int32)
    status = jnp.where(impulse < NEGATIVE_IMPULSE_TOL, RunningStatus.NEGATIVE_IMPULSE, status)
    status = jnp.where(clearance < -SWING_CLEARANCE_TOL, RunningStatus.SWING_CLEARANCE, status)
    status = jnp.where(~bounded, Status.DIVERGED, status)
    status = jnp.where(~finite, Status.NONFINITE, status)
    status = jnp.where(fl_status != Status.OK, fl_status, status)
    status = jnp.where(st_status != Status.OK, st_status, status)
    return LandingStride(state=y_next, step=step, tau=st.t + fl.t, tau_c=st.t, tau_b=fl.t,
                         takeoff_state=x_to, impulse=impulse, status=status.astype(jnp.int32))


def takeoff_to_landing(x, params: RunningParams, options: StrideOptions = DEFAULT_OPTIONS):
    """The flight from take-off state ``x`` (eq 1's state) to the next landing:
    ``(y, distance, status)`` — the landing state after the impulse (relabelled), the
    distance along the ground from the take-off leg's midstance contact point to the new
    contact point, and the flight's status (a failure, or the ``NEGATIVE_IMPULSE`` flag)."""
    p = params
    x = jnp.asarray(x, jnp.float64)
    if options.friction or jnp.ndim(x) != 1 or jnp.shape(x)[0] != 5:
        raise ValueError("takeoff_to_landing takes one zero-slip take-off state of shape (5,)")
    xf0 = stance_to_flight(takeoff_to_stance(x, p), p)
    fl, xs_l, impulse = _flight_and_landing(xf0, p, options)
    status = phase_status(fl, RunningStatus.NO_LANDING)
    status = jnp.where((status == Status.OK) & (impulse < NEGATIVE_IMPULSE_TOL),
                       RunningStatus.NEGATIVE_IMPULSE, status)
    return _next_landing_state(xs_l), xs_l[0], status.astype(jnp.int32)
