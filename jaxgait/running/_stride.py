"""The stride function S of McGeer 1989 (eq 1): take-off state → next take-off state.

One stride is: take-off (stance leg C leaves the ground, F_leg = 0) → flight (eqs 62–63) until
the swing foot strikes at its relaxed length → landing impulse normal to the new stance leg
(appendix F, eqs 88–90) and relabelling (the new stance leg is called C) → zero-slip stance
(eq 80) until the leg force vanishes again.  The take-off state is

    x = (θ_C, θ_F, Ω_C, Ω_F, l̇_C)          (§4, items 1–3; v_foot = 0 without slip)

and the stance leg's length at take-off follows from F_leg = 0 (eq 31).

The contact model (landing, stance, take-off state) is a strategy,
``StrideOptions(contact=...)``: :class:`~jaxgait.running.ZeroSlip` (the default, above) or
:class:`~jaxgait.running.Coulomb` (finite friction, §11: 6 take-off variables with
``v_foot``); see ``_contact.py``.
"""
from __future__ import annotations

import dataclasses

import equinox as eqx
import numpy as np
import jax
import jax.numpy as jnp

from .._status import Status
from ._status import RunningStatus
from ..hybrid import Phase, PhaseOptions, PhaseSolution, integrate_phase
from . import _dynamics as dyn
from ._contact import (FLIGHT_LEDGER, FLIGHT_PLAIN, STANCE_LEDGER,  # noqa: F401
                       STANCE_PLAIN, STATE_NAMES, Coulomb, ZeroSlip, flight_phase, landing,
                       landing_no_impulse, phase_status as _phase_status, relabel,
                       strike_configuration)
from ._params import RunningParams

PI = jnp.pi
STATE_SYMBOLS = ("θ_CT", "θ_FT", "Ω_CT", "Ω_FT", "l̇_CT")

# Phase states carry the energy-ledger accumulators (dyn.LEDGER_TERMS) after the 8 chart
# variables when StrideOptions.ledger is set, so the per-stride energy balance is integrated
# with the motion itself: the stride picks the phase variant from the options
# (``_contact.flight_phase(ledger)``, the contact model's stance).
N_LEDGER = len(dyn.LEDGER_TERMS)

#: for callers outside the stride map (stride_trajectory, tests, benchmarks): phases that
#: accept a chart state with (13) or without (8) the ledger — the one place left where the
#: ledger follows from the state's length; the stride itself uses FLIGHT_LEDGER/FLIGHT_PLAIN
#: and STANCE_LEDGER/STANCE_PLAIN (same vector fields)
FLIGHT = Phase(dyn.flight_vector_field_ledger, dyn.flight_guards, dyn.FLIGHT_DIRECTIONS,
               "flight", dynamic_size=8)
STANCE = Phase(dyn.stance_vector_field_ledger, dyn.stance_guards, dyn.STANCE_DIRECTIONS,
               "stance", dynamic_size=8)

#: the swing foot counts as below the ground at take-off (the ``SWING_CLEARANCE`` flag) only
#: when its height is below −SWING_CLEARANCE_TOL (in leg lengths, l = 1).  Legs along one line
#: (the hop in place, θ_F = θ_C + π) put it exactly on the ground, where the height computed is
#: rounding (±1e-14 at the Table 1 biped); 1e-9 is far above rounding (≤ 1e-13 for |θ| < 10)
#: and far below any clearance that matters physically (the smallest feet, R, are ~1e-2).
SWING_CLEARANCE_TOL = 1e-9

#: the sane region of a stride: every output (take-off and landing state, times, s, V,
#: impulse, energies) within ±DIVERGENCE_BOUND (units of leg length, body mass and g; a
#: running cycle's entries are O(1), those of the wildest fuzzed cycles O(10²)).  A stride
#: whose explicit fixed-step integration blew up (1e97 … 1e274 within one RK step on stiff
#: or collapsing legs) lands outside it and fails with ``Status.DIVERGED``, like a
#: non-finite one fails with ``Status.NONFINITE`` — never with a flag.
DIVERGENCE_BOUND = 1e6

#: below this (signed) landing impulse the ground would have to pull.  Conservative cycles have
#: zero impulse in theory; the allowance covers integration error (~1e-9 at the defaults,
#: growing for stiff hips, K_hip ≳ 0.5).
NEGATIVE_IMPULSE_TOL = -1e-6


@dataclasses.dataclass(frozen=True)
class StrideOptions:
    """Numerical options of the stride map (static; changing them recompiles).

    The defaults (fixed-step 8th-order Dormand–Prince, ``dt = 0.05`` in flight and in
    stance) were chosen by measurement against a tight reference
    (``benchmarks/bench_accuracy.py``): about 2e-10 stride error at 10 < K_leg < 40, against
    8e-7 for classical RK4 at ``dt = 0.01`` and 4e-8 for Tsit5 at ``dt = 0.02``, at similar
    cost per stride.  The stages run in a ``lax.scan`` (the :class:`PhaseOptions` default):
    unrolled stages (``scan_stages=False``) run a lone stride + Jacobian ~1.5× faster but
    not the cycle queue (both cores busy), for ~3× the compile time, and with jax 0.10.2
    an unrolled executable compiled with XLA's CPU fusion emitters on crashes when reloaded
    from the persistent compilation cache (:func:`jaxgait.enable_compile_cache`).
    """

    #: 3 event iterations from the hybrid layer's Hermite start: on 2,048 random trial
    #: strides, events within 3e-15 and ∇S within 8e-13 of 12 iterations (the secant start
    #: with 4 iterations, before: 1e-12 and 8e-5, from guards that dip within a step)
    flight: PhaseOptions = PhaseOptions(dt=0.05, max_time=6.0, tableau="dopri8",
                                        event_iterations=3)
    stance: PhaseOptions = PhaseOptions(dt=0.05, max_time=4.0, tableau="dopri8",
                                        event_iterations=3)
    #: the contact model (landing, stance, take-off state): :class:`ZeroSlip` (rolling,
    #: impulsive landing; 5 take-off variables) or :class:`Coulomb` (finite friction, §11:
    #: stick/slip stance, 6 take-off variables with v_foot)
    contact: ZeroSlip | Coulomb = ZeroSlip()
    #: integrate the energy ledger with the motion (5 extra states); without it the ledger
    #: entries of :attr:`StrideResult.energy` are NaN.  Newton iterations of
    #: :func:`~jaxgait.running.find_cycle` run without it and re-evaluate the converged
    #: stride with it.
    ledger: bool = True
    #: the RK steps × ``coarse_dt_scale`` still give a usable approximate stride map (at 2:
    #: ~1e-7 from the cycles at the default steps, for about half the cost), which Newton
    #: uses to bring a poor guess close (:attr:`NewtonOptions.coarse_tol`); 1: no coarse
    #: stage (the friction model: its slip phases are stiff, and at μ = 0.3 Newton did not
    #: converge with the coarse steps).  Set 1 when the phases' own steps are already
    #: coarse (RK4 at dt = 0.2 / 0.1 doubled no longer converges: see tests/running/test_fuzz.py)
    coarse_dt_scale: float = 2.0

    def __post_init__(self):
        if not (self.coarse_dt_scale >= 1.0):
            raise ValueError(f"coarse_dt_scale must be >= 1, got {self.coarse_dt_scale}")
        if not isinstance(self.contact, (ZeroSlip, Coulomb)):
            raise ValueError(f"contact must be ZeroSlip() or Coulomb(), got {self.contact!r}")

    @property
    def state_size(self) -> int:
        """Take-off variables of the contact model (5 zero-slip, 6 Coulomb)."""
        return self.contact.state_size

    @property
    def friction(self) -> bool:
        """Whether the contact model is the finite-friction one (:class:`Coulomb`)."""
        return isinstance(self.contact, Coulomb)

    @property
    def max_switches(self) -> int:
        """Stick/slip switches allowed per stance (:attr:`Coulomb.max_switches`; 0 zero-slip)."""
        return getattr(self.contact, "max_switches", 0)


DEFAULT_OPTIONS = StrideOptions()

#: options of the finite-friction model: slipping stance can be stiff near the friction cone's
#: jam (cos θ ∓ μ sin θ → 0) and its switching functions sharply curved (appendix E.1), so the
#: stance step is 0.01 and events get 12 Newton iterations (energy ledger then closes to
#: ~1e-13 at μ = 0.3 … 2; with dt = 0.05 it did not at μ = 2).
FRICTION_OPTIONS = StrideOptions(
    stance=PhaseOptions(dt=0.01, max_time=4.0, tableau="dopri8", event_iterations=12),
    contact=Coulomb(), coarse_dt_scale=1.0)


def options_for(params) -> StrideOptions:
    """Default options for ``params``: the zero-slip model if every μ is infinite, else the
    finite-friction model."""
    mu = np.asarray(params.mu)
    return DEFAULT_OPTIONS if np.all(np.isinf(mu)) else FRICTION_OPTIONS


class StrideResult(eqx.Module):
    """Outputs of one stride (all arrays; a leading batch axis under ``vmap``).

    - ``state``: next take-off state, relabelled so the new stance leg is C;
    - ``tau0, tau_c, tau_b``: step period, stance time, flight time;
    - ``s``: take-off→take-off translation of the hip along the ground; ``speed = s/τ0``;
    - ``impulse``: landing impulse, signed magnitude (``|P|·sgn P_x``: negative = the ground
      would have to pull);
    - ``impulse_loss``: kinetic energy removed by the landing impulse;
    - ``energy_change``: E(next take-off) − E(take-off), energies measured in each take-off's
      own frame (so on a slope it includes the gravity work ``s sin γ``);
    - ``gravity_work``: ``D sin γ``, D = distance between successive midstance contact points
      (equal to ``s`` on a cycle);
    - ``energy``: the per-stride ledger, a dict of work done on the biped by ``gravity``,
      ``hip_damping``, ``leg_damping``, ``thrust`` (l_θ ramp, eq 16), ``torso_torque`` (T_T),
      ``landing_impulse`` (−impulse_loss), ``takeoff_spring`` (leg-spring energy left at
      take-off, lost with the massless foot), whose sum equals ``energy_change`` to integration
      tolerance; plus ``foot_mass`` = −½ m_f l̇_CT² (eq 10, an estimate *not* fed back into the
      dynamics, where the feet are massless) and ``closure`` = energy_change − Σ (ledger);
    - ``landing_state``: ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)`` of the new stance leg just before the
      impulse (time-reversal symmetry: it mirrors the take-off state), and the foot's
      tangential speed ``v_foot`` with the :class:`Coulomb` contact;
    - ``slip_sequence``: stance boundary conditions in order (−1 backward slip, 0 stick,
      +1 forward slip, 2 unused); :func:`slip_sequence_string` turns it into ``"F B S"``;
    - ``status``: :class:`~jaxgait.Status` code.
    """

    state: jax.Array
    tau0: jax.Array
    tau_c: jax.Array
    tau_b: jax.Array
    s: jax.Array
    speed: jax.Array
    impulse: jax.Array
    impulse_loss: jax.Array
    energy_change: jax.Array
    gravity_work: jax.Array
    energy: dict
    landing_state: jax.Array
    slip_sequence: jax.Array
    status: jax.Array


def takeoff_to_stance(x, p: RunningParams):
    """Take-off state → stance-chart state ``(y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C)``.

    ``l_C`` solves ``F_leg = 0`` (31); ``y_c = R θ_C`` puts the origin at the midstance contact
    point (66); rolling gives ``ẏ_c = R Ω_C``.
    """
    th_c, th_f, om_c, om_f, ld = x[0], x[1], x[2], x[3], x[4]
    v_foot = x[5] if x.shape[0] > 5 else jnp.zeros_like(ld)
    l_c = dyn.leg_free_length(th_c, p) - p.d_leg * ld / p.K_leg
    return jnp.stack([p.R * th_c, th_c, th_f, l_c, p.R * om_c + v_foot, om_c, om_f, ld])


def stance_to_flight(xs, p):
    """Stance-chart state → flight-chart state (same instant, same labels)."""
    q, qd = xs[:4], xs[4:8]
    (r_h, th_c, th_f), (v_h, om_c, om_f) = jax.jvp(lambda q_: dyn.chart_stance(q_, p), (q,), (qd,))
    return jnp.concatenate([r_h, jnp.stack([th_c, th_f]), v_h, jnp.stack([om_c, om_f])])


def stance_to_takeoff(xs, p, friction: bool = False):
    """Stance-chart state at take-off → take-off state ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)``
    (and ``v_foot = ẏ_c − R Ω_C`` with friction): ``takeoff_state`` of the contact model."""
    return (Coulomb() if friction else ZeroSlip()).takeoff_state(xs, p)


def _with_ledger(x, acc):
    return jnp.concatenate([x, acc])


def _takeoff_energy(x, p):
    return dyn.stance_energy(takeoff_to_stance(x, p), p)


class StrideProgress(eqx.Module):
    """A stride paused by a step budget (see :func:`advance_stride`).

    - ``stage``: 0 not started, 1 in flight, 2 in stance, 3 finished;
    - ``y``: state of the current phase after its last full step (chart state + ledger);
    - ``t``: time spent in the current phase so far;
    - ``tau_b``, ``flight_status``: the flight's duration and outcome (known from landing on);
    - ``impulse``, ``impulse_loss``, ``landing_state``, ``shift``: the landing's outputs
      (``shift``: midstance contact point of the new stance leg, y_c − R θ_C at landing).

    The float fields are differentiable functions of the stride's inputs: a caller that
    needs derivatives across pauses carries their Jacobians and re-injects them (as
    :func:`jaxgait.running.newton_step` does).
    """

    stage: jax.Array
    y: jax.Array
    t: jax.Array
    tau_b: jax.Array
    flight_status: jax.Array
    impulse: jax.Array
    impulse_loss: jax.Array
    landing_state: jax.Array
    shift: jax.Array

    FLOAT_FIELDS = ("y", "t", "tau_b", "impulse", "impulse_loss", "landing_state", "shift")

    def floats(self) -> tuple:
        return tuple(getattr(self, f) for f in self.FLOAT_FIELDS)

    def with_floats(self, values) -> "StrideProgress":
        return eqx.tree_at(lambda q: q.floats(), self, tuple(values))


def stride_start(options: StrideOptions = DEFAULT_OPTIONS) -> StrideProgress:
    """A :class:`StrideProgress` for a stride that has not started (stage 0)."""
    f = jnp.float64
    zero = jnp.zeros((), f)
    return StrideProgress(
        stage=jnp.asarray(0, jnp.int32),
        y=jnp.zeros(8 + (N_LEDGER if options.ledger else 0), f), t=zero, tau_b=zero,
        flight_status=jnp.asarray(Status.OK, jnp.int32), impulse=zero, impulse_loss=zero,
        landing_state=jnp.zeros(options.state_size, f), shift=zero)


def _not_run(x):
    """Stand-in for a phase this call does not integrate: paused where it was."""
    return PhaseSolution(x=x, t=jnp.zeros(()), event=jnp.asarray(-1),
                         status=jnp.asarray(Status.RUNNING, jnp.int32),
                         num_steps=jnp.asarray(0))


def _check_unbatched(x, params):
    """``stride`` is the map of one state and one parameter set; a batch is ``vmap``'s job
    (shapes are static, so this holds under ``jit``/``vmap`` too, at trace time)."""
    batched = {f.name: jnp.shape(getattr(params, f.name)) for f in dataclasses.fields(params)
               if jnp.ndim(getattr(params, f.name)) > 0}
    if batched:
        name, shape = next(iter(batched.items()))
        raise ValueError(
            f"stride takes one parameter set, but params are a batch ({name} has shape "
            f"{shape}); use jax.vmap, e.g. jax.vmap(stride)(xs, params) for one state per set "
            f"or jax.vmap(stride, in_axes=(None, 0))(x, params)")
    if x.ndim != 1:
        raise ValueError(
            f"stride takes one take-off state of shape (n,), got shape {x.shape}; for a batch "
            f"of states use jax.vmap, e.g. jax.vmap(stride, in_axes=(0, None))(xs, params)")


def stride(x, params: RunningParams, options: StrideOptions = DEFAULT_OPTIONS, *,
           max_time=None) -> StrideResult:
    """The stride function S (eq 1) for one take-off state and one parameter set.

    Pure and jittable; ``vmap`` it over states and/or parameters, ``jax.jacfwd`` it for ∇S
    (eq 2) — the event-time sensitivities of foot strike and take-off are included exactly.

    **Arguments:** ``x`` take-off state ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)``; ``params``
    (:class:`RunningParams`, unbatched); ``options`` (:class:`StrideOptions`);
    ``max_time``: optional traced caps ``(flight, stance)`` on the phase durations, below
    the options' (a phase that reaches its cap fails with ``NO_LANDING``/``NO_TAKEOFF``).

    **Returns:** :class:`StrideResult`.  Failures (no landing, no take-off, fell, non-finite,
    diverged: an output beyond ±:data:`DIVERGENCE_BOUND`) are reported in ``status``; a
    stride without failure whose swing foot starts below the ground (by more than
    :data:`SWING_CLEARANCE_TOL`) is flagged ``SWING_CLEARANCE``, and one whose landing
    impulse is negative ``NEGATIVE_IMPULSE``, while the numbers stay valid.
    """
    return advance_stride(x, params, options, stride_start(options), max_time=max_time)[1]


def advance_stride(x, params: RunningParams, options: StrideOptions, progress: StrideProgress,
                   *, max_time=None, max_steps=None, phases=("flight", "stance"),
                   dt_scale=None) -> tuple[StrideProgress, StrideResult]:
    """Advance the stride from take-off state ``x`` by at most ``max_steps`` RK steps per
    phase (traced; ``None``: to its end), starting from ``progress`` (:func:`stride_start`
    for a new stride), in the ``phases`` named (static): with ``("flight",)`` a stride
    stops after its landing impulse (stage 2), with ``("stance",)`` only strides already in
    stance advance.

    Take-off → flight (eqs 62–63) → landing impulse (appendix F) → stance (eq 80) →
    take-off.  A phase that runs out of steps pauses (:func:`~jaxgait.hybrid.integrate_phase`
    with a step budget) and the next call resumes it, continuing the same fixed-step
    integration exactly.  So a batch of strides can advance a few steps per call and lanes
    that finish early take new work instead of waiting for the batch's longest stride.  (The
    friction model's stance, with its stick/slip switches, runs to its end in one call.)
    ``dt_scale`` (traced, per lane under ``vmap``) multiplies both phases' RK steps: a
    coarser, cheaper stride map for the early iterations of a Newton solve (a stride must
    keep one ``dt_scale`` from start to end).

    **Returns:** ``(progress, result)``; ``result`` is final where ``progress.stage == 3``
    (elsewhere its ``status`` is ``RUNNING``).
    """
    p = params
    x = jnp.asarray(x, dtype=jnp.float64)
    _check_unbatched(x, p)
    contact = options.contact
    contact.check(x, p)
    xs0 = takeoff_to_stance(x, p)
    xf0 = stance_to_flight(xs0, p)
    clearance = dyn.swing_foot_height(xf0, p)
    zeros = jnp.zeros(N_LEDGER if options.ledger else 0, dtype=x.dtype)
    # the caps bound each phase's *total* duration: clip them to the options' limits before
    # the time already spent is taken off (integrate_phase clips only what it is given, so an
    # infinite cap resumed after a pause would get the full limit again: a batch, whose
    # strides pause, then ran phases longer than a lone stride, which does not)
    cap_fl, cap_st = (options.flight.max_time, options.stance.max_time)
    if max_time is not None:
        cap_fl = jnp.minimum(max_time[0], cap_fl)
        cap_st = jnp.minimum(max_time[1], cap_st)
    stage = progress.stage
    dt_fl, dt_st = ((None, None) if dt_scale is None else
                    (options.flight.dt * dt_scale, options.stance.dt * dt_scale))

    # flight (stages 0–1)
    start = stage == 0
    in_flight = stage <= 1
    y_fl = jnp.where(start, _with_ledger(xf0, zeros), progress.y)
    t_fl = jnp.where(start, 0.0, progress.t)
    if "flight" in phases:
        fl = integrate_phase(flight_phase(options.ledger), y_fl, p, options.flight,
                             max_time=jnp.where(in_flight, cap_fl - t_fl, 0.0),
                             max_steps=max_steps, dt=dt_fl)
    else:
        fl = _not_run(y_fl)
    flying = in_flight & (fl.status == Status.RUNNING)
    landed = in_flight & ~flying
    flight_status = jnp.where(in_flight, _phase_status(fl, RunningStatus.NO_LANDING),
                              progress.flight_status)
    tau_b = jnp.where(in_flight, t_fl + fl.t, progress.tau_b)
    xs_l, imp_l, loss_l, ls_l = contact.land(fl.x, p)
    impulse = jnp.where(landed, imp_l, progress.impulse)
    loss = jnp.where(landed, loss_l, progress.impulse_loss)
    landing_state = jnp.where(landed, ls_l, progress.landing_state)
    shift = jnp.where(landed, xs_l[0] - p.R * xs_l[1], progress.shift)

    # stance (stage 2, or just landed).  It also follows a failed flight (a lane of a batch
    # cannot skip it); the stride's status then reports the flight's failure
    in_stance = landed | (stage == 2)
    y_st = jnp.where(landed, _with_ledger(xs_l, fl.x[8:]), progress.y)
    t_st = jnp.where(landed, 0.0, progress.t)
    cap_left = jnp.where(in_stance, cap_st - t_st, 0.0)
    if "stance" not in phases:
        x_end, t_seg, st_status = y_st, jnp.zeros_like(t_st), jnp.asarray(Status.RUNNING)
        seq = jnp.zeros((contact.sequence_size,), jnp.int32)
    else:
        x_end, t_seg, st_status, seq = contact.stance(
            y_st, p, options.stance, ledger=options.ledger, max_time=cap_left,
            max_steps=max_steps, dt=dt_st)
    standing = in_stance & (st_status == Status.RUNNING)
    finished = ~flying & ~standing
    tau_c = t_st + t_seg
    new_progress = StrideProgress(
        stage=jnp.where(flying, 1, jnp.where(standing, 2, 3)).astype(jnp.int32),
        y=jnp.where(flying, fl.x, x_end), t=jnp.where(flying, t_fl + fl.t, tau_c),
        tau_b=tau_b, flight_status=flight_status.astype(jnp.int32), impulse=impulse,
        impulse_loss=loss, landing_state=landing_state, shift=shift)

    x_next = contact.takeoff_state(x_end, p)
    hip_y0 = xf0[1]
    hip_y1 = stance_to_flight(x_end, p)[1]
    # the flight chart's y continues into stance (y_c is in the same frame)
    s = hip_y1 - hip_y0
    tau0 = tau_b + tau_c
    e0 = _takeoff_energy(x, p)
    e1 = _takeoff_energy(x_next, p)
    # successive midstance contact points: 0 and y_c − R θ_C at landing (eq 66's origin)
    gravity_work = shift * jnp.sin(p.gamma)
    acc = x_end[8:] if options.ledger else jnp.full(N_LEDGER, jnp.nan, dtype=x.dtype)
    spring0 = 0.5 * p.K_leg * (xs0[3] - dyn.leg_free_length(xs0[1], p)) ** 2
    energy = {
        "gravity": gravity_work,
        **{name: acc[i] for i, name in enumerate(dyn.LEDGER_TERMS)},
        "landing_impulse": -loss,
        "takeoff_spring": -spring0,
    }
    total = sum(energy.values())
    energy["closure"] = (e1 - e0) - total
    energy["foot_mass"] = -0.5 * p.m_f * x[4] ** 2

    # statuses, born here in order of precedence: a phase's failure; then, for a stride whose
    # phases succeeded, non-finite or diverged numbers (fatal); only then the flags (the
    # numbers are valid, the stride is not physical), swing clearance before negative impulse
    ledger_terms = energy if options.ledger else {}
    outputs = (x_next, tau0, tau_c, tau_b, s, s / tau0, impulse, loss, e1 - e0,
               landing_state, *ledger_terms.values())
    flat = jnp.concatenate([jnp.ravel(o) for o in outputs])
    finite = jnp.all(jnp.isfinite(flat))
    bounded = jnp.all(jnp.abs(flat) <= DIVERGENCE_BOUND)
    status = jnp.asarray(Status.OK, dtype=jnp.int32)
    status = jnp.where(impulse < NEGATIVE_IMPULSE_TOL, RunningStatus.NEGATIVE_IMPULSE, status)
    status = jnp.where(clearance < -SWING_CLEARANCE_TOL, RunningStatus.SWING_CLEARANCE, status)
    status = jnp.where(~bounded, Status.DIVERGED, status)
    status = jnp.where(~finite, Status.NONFINITE, status)
    status = jnp.where(st_status != Status.OK, st_status, status)
    status = jnp.where(flight_status != Status.OK, flight_status, status)
    status = jnp.where(finished, status, Status.RUNNING)
    return new_progress, StrideResult(
        state=x_next, tau0=tau0, tau_c=tau_c, tau_b=tau_b, s=s, speed=s / tau0,
        impulse=impulse, impulse_loss=loss, energy_change=e1 - e0, gravity_work=gravity_work,
        energy=energy, landing_state=landing_state, slip_sequence=seq,
        status=status.astype(jnp.int32))
