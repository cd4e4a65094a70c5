"""Phase-by-phase integration with precisely located, exactly differentiable events.

A *phase* is a vector field ``f(x, args)`` with guard functions ``g(x, args) -> (k,)``; the
phase ends when a guard crosses zero in its direction.  The layer steps a fixed-step explicit
Runge–Kutta method, and when a guard changes sign inside a step it solves for the sub-step
``σ ∈ (0, h]`` at which ``g(Φ_σ(x_k)) = 0`` (``Φ_σ`` = one RK step of size σ) by a bracketed
Newton iteration, started from the root of the cubic Hermite interpolant of ``g`` over the
step (its values and rates ``ġ = ∇g·f`` at both ends: O(h⁴) accurate, so a few iterations
reach rounding, also for a guard that dips through zero early in the step and turns back).
The converged σ̄ (held constant, ``stop_gradient``) is the event time in value; its
derivatives are those of the exact root σ*(x_k, args) of

    G(σ*, x_k, args) = 0,      G(σ, x, a) = g(Φ_σ(x, a), a),

given by the implicit-function theorem, ``dσ* = −(G_x dx + G_a da)/G_σ``, as a ``custom_jvp``
rule whose partials are taken at σ* itself, so that differentiating the rule again gives the
second-order terms (``G_σσ``, ``G_σx``) and so on; the event state is ``Φ_σ*(x_k)``.
Forward-mode derivatives of the event time and state are then exact derivatives of the
discrete map to every order.

Everything is pure JAX: it works under ``jit``, ``vmap`` and ``jax.jacfwd`` (forward mode; the
loops are ``lax.while_loop`` so reverse mode is not supported).
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._status import Status
from ._tableau import TABLEAUS, Tableau, rk_step, rk_step_scan


@dataclasses.dataclass(frozen=True)
class Phase:
    """One continuous phase of a hybrid system.

    **Arguments:**

    - ``vector_field``: ``(x, args) -> ẋ``, autonomous.
    - ``guards``: ``(x, args) -> g`` with ``g`` of shape ``(k,)``; guard ``i`` fires when
      ``directions[i] * g_i`` passes from negative to non-negative (``-1``: downward zero
      crossing, ``+1``: upward, ``0``: either).  A guard that *starts* at zero therefore does not
      fire at once — it must first move to the "before" side.
    - ``directions``: tuple of ``k`` ints.
    - ``name``: for messages and plots.
    - ``dynamic_size``: optional; entries of the state past the first ``dynamic_size`` are
      *quadratures* — running integrals (an energy ledger, a cost) whose rates the vector
      field returns but on which no rate depends.  The RK stages then skip them (their stage
      values are never formed, only their b-weighted rates summed), with the same result:
      a running-biped stride with its 5-term energy ledger costs about what one without it
      does, instead of 2.2× (stages in a scan).
    """

    vector_field: Callable
    guards: Callable
    directions: tuple[int, ...]
    name: str = "phase"
    dynamic_size: int | None = None


@dataclasses.dataclass(frozen=True)
class PhaseOptions:
    """Numerical options of one phase integration (static: changing them recompiles).

    ``dt`` is the fixed RK step; ``max_time`` caps the phase duration (a lane that reaches it
    reports :attr:`Status.NO_EVENT`); ``tableau`` is a name from :data:`TABLEAUS` or a
    :class:`Tableau`; ``event_iterations`` bracketed-Newton iterations (each one RK step
    with its σ-derivative) locate the event from the Hermite start;
    ``scan_stages`` runs the RK stages in a ``lax.scan`` (traced once: much less to compile,
    somewhat slower to run) instead of unrolling them.  Unrolled stages run a running-biped
    stride + Jacobian ~1.5× faster for ~3× the compile time, so the library defaults keep
    the scan.  With jax/jaxlib 0.10.2 on CPU an unrolled ``jax.jit(solve_cycle)`` compiled
    with XLA's fusion emitters on (XLA's default; ~2,000 kernels) crashes the process when
    *reloaded* from the persistent compilation cache (see
    :func:`jaxgait.enable_compile_cache`): time unrolled stages with
    ``JAXGAIT_NO_COMPILE_CACHE=1`` (as ``benchmarks/bench_running.py`` does); with the
    emitters off (:func:`jaxgait.enable_fast_compile`) they should not be affected (not
    measured).
    """

    dt: float = 0.01
    max_time: float = 6.0
    tableau: str | Tableau = "rk4"
    event_iterations: int = 4
    scan_stages: bool = True

    def __post_init__(self):
        if not (self.dt > 0):
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if not (self.max_time > self.dt):
            raise ValueError(f"max_time must exceed dt, got max_time={self.max_time}, dt={self.dt}")
        if isinstance(self.tableau, str) and self.tableau not in TABLEAUS:
            raise ValueError(f"tableau must be one of {sorted(TABLEAUS)}, got {self.tableau!r}")
        if self.event_iterations < 1:
            raise ValueError("event_iterations must be >= 1")

    @property
    def rk(self) -> Tableau:
        return TABLEAUS[self.tableau] if isinstance(self.tableau, str) else self.tableau

    @property
    def max_steps(self) -> int:
        return int(-(-self.max_time // self.dt))


class PhaseSolution(eqx.Module):
    """Result of :func:`integrate_phase`.

    - ``x``: state at the event (or where integration stopped);
    - ``t``: phase duration up to the event;
    - ``event``: index of the guard that fired (``-1`` if none);
    - ``status``: :class:`Status` code (``OK`` if a guard fired);
    - ``num_steps``: full RK steps taken.
    """

    x: jax.Array
    t: jax.Array
    event: jax.Array
    status: jax.Array
    num_steps: jax.Array


class PhaseTrajectory(eqx.Module):
    """States at every fixed step of a phase (``NaN`` padded past the event), plus the event."""

    ts: jax.Array
    xs: jax.Array
    solution: PhaseSolution


def _crossed(g_prev, g_new, directions):
    d = jnp.asarray(directions, dtype=g_prev.dtype)
    up = (g_prev < 0) & (g_new >= 0)
    down = (g_prev > 0) & (g_new <= 0)
    return jnp.where(d > 0, up, jnp.where(d < 0, down, up | down))


def _hermite_root(phase, x_k, x_next, args, h, i, g0, g1, u):
    """Start of the event search: a root in ``[0, h]`` of the cubic Hermite interpolant of
    ``g_i`` over the step, from its values and rates ``ġ = ∇g·f`` at both ends (error
    O(h⁴), against O(h²) for the secant).  The cubic (cheap: scalars) is solved by Newton
    from the secant root ``u`` (a fraction of the step), safeguarded by bisection on its
    sign-change bracket, so a guard that dips through zero early in the step and turns back
    is still bracketed."""

    def rate(x):
        f = phase.vector_field(x, args)
        return jax.jvp(lambda y: phase.guards(y, args)[i], (x,), (f,))[1]

    # both ends in one vmap: the vector field is traced once, not twice
    d0, d1 = h * jax.vmap(rate)(jnp.stack([x_k, x_next]))

    def cubic(u):  # Hermite basis on [0, 1], and its derivative
        u2, u3 = u * u, u * u * u
        val = ((2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * d0 + (-2 * u3 + 3 * u2) * g1
               + (u3 - u2) * d1)
        der = ((6 * u2 - 6 * u) * (g0 - g1) + (3 * u2 - 4 * u + 1) * d0 + (3 * u2 - 2 * u) * d1)
        return val, der

    def iteration(_, carry):
        u, lo, hi = carry
        val, der = cubic(u)
        before = jnp.sign(val) == jnp.sign(g0)
        lo, hi = jnp.where(before, u, lo), jnp.where(before, hi, u)
        u_new = u - val / jnp.where(der != 0, der, 1.0)
        # (a root at the step's end may land a rounding error outside the bracket: clip)
        inside = (jnp.isfinite(u_new) & (u_new > lo - _ROUNDING) & (u_new < hi + _ROUNDING)
                  & (der != 0))
        u = jnp.where(val == 0, u, jnp.where(inside, jnp.clip(u_new, lo, hi), 0.5 * (lo + hi)))
        return u, lo, hi

    # a loop, not unrolled: the same arithmetic, traced once (the unrolled iterations were
    # ~8 % of a stride program's operations)
    u, _, _ = lax.fori_loop(0, _HERMITE_ITERATIONS, iteration,
                            (u, jnp.zeros_like(u), jnp.ones_like(u)))
    return h * jnp.where(jnp.isfinite(u), u, 0.5)


#: safeguarded Newton iterations on the (cheap, scalar) Hermite cubic of :func:`_hermite_root`
_HERMITE_ITERATIONS = 8
#: a Newton iterate on the cubic this close (relative to the step) outside the bracket is a
#: rounding error of a root at the bracket's end: clipped rather than bisected away
_ROUNDING = 1e-12


def _locate(phase, rk, x_k, args, h, i, g0, g1, iterations, s0):
    """Bracketed Newton for ``σ ∈ [0, h]`` with ``g_i(Φ_σ(x_k)) = 0`` from ``s0``; values
    only."""

    def G(s):
        return _guard_after(phase, rk, s, x_k, args, i)

    # bracket [lo, hi] with sign(G(lo)) = sign(g0), sign(G(hi)) = sign(g1)

    def body(_, carry):
        s, lo, hi = carry
        val, dval = jax.jvp(G, (s,), (jnp.ones_like(s),))
        same_as_lo = jnp.sign(val) == jnp.sign(g0)
        lo = jnp.where(same_as_lo, s, lo)
        hi = jnp.where(same_as_lo, hi, s)
        step = jnp.where(dval != 0, val / jnp.where(dval != 0, dval, 1.0), 0.0)
        s_new = s - step
        bad = (s_new < lo) | (s_new > hi) | ~jnp.isfinite(s_new) | (dval == 0)
        s_new = jnp.where(bad & (val != 0), 0.5 * (lo + hi), jnp.where(val == 0, s, s_new))
        return s_new, lo, hi

    s, _, _ = lax.fori_loop(0, iterations, body, (s0, jnp.zeros_like(h), h))
    return s


def _guard_after(phase, rk, s, x_k, args, i):
    """``G(σ, x_k, args) = g_i(Φ_σ(x_k, args), args)``: guard ``i`` after an RK step σ."""
    return phase.guards(rk_step_scan(phase.vector_field, rk, x_k, args, s, phase.dynamic_size),
                        args)[i]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _event_time(phase, rk, s_bar, x_k, args, i):
    """The event time σ*(x_k, args) within the step: in value the root σ̄ located on values
    (:func:`_locate`), in tangent the implicit-function theorem on ``G(σ*, x_k, args) = 0``
    (:func:`_event_time_jvp`)."""
    return s_bar


@_event_time.defjvp
def _event_time_jvp(phase, rk, primals, tangents):
    """``dσ* = −(G_x dx + G_a da) / G_σ`` with the partials taken at ``(σ*, x_k, args)``,
    σ* being :func:`_event_time` itself: differentiating this rule again differentiates σ*
    inside it by the same rule, so derivatives of every order are those of the exact root
    (the second order — ``G_σσ``, ``G_σx`` — is what derivatives of ∇S, McGeer 1989 eq 6,
    need)."""
    s_bar, x_k, args, i = primals
    _, dx, dargs, _ = tangents
    s = _event_time(phase, rk, s_bar, x_k, args, i)
    _, g_s = jax.jvp(lambda s: _guard_after(phase, rk, s, x_k, args, i), (s,),
                     (jnp.ones_like(s),))
    _, g_dir = jax.jvp(lambda x, a: _guard_after(phase, rk, s, x, a, i), (x_k, args),
                       (dx, dargs))
    return s, -g_dir / jnp.where(g_s != 0, g_s, 1.0)


def _event_state(phase, rk, x_k, args, s_bar, i):
    """Event time and state, ``(σ*, Φ_σ*(x_k, args))``, with exact forward-mode tangents of
    every order.

    σ̄ is the root located on values (``stop_gradient``); σ* equals it in value and carries the
    implicit-function derivative ``dσ* = −(∂G/∂(x, args))·d(x, args)/G_σ``; the event state is
    one RK step of length σ* from ``x_k``, so its tangent is ``Φ_x dx + Φ_a da + Φ_σ dσ*``
    (:func:`_event_state_jvp`).  A plain stride costs one RK step here; a first-order Jacobian
    adds two tangents of that step, ``Φ_σ`` (one direction) and ``Φ_x dx + Φ_a da`` (shared
    by ``G``'s partial and the state's tangent); higher orders follow by differentiating the
    rule.
    """
    return _event_state_at(phase, rk, lax.stop_gradient(s_bar), x_k, args, i)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _event_state_at(phase, rk, s_bar, x_k, args, i):
    return s_bar, rk_step_scan(phase.vector_field, rk, x_k, args, s_bar, phase.dynamic_size)


@_event_state_at.defjvp
def _event_state_jvp(phase, rk, primals, tangents):
    """The event's tangents from one RK step's two tangents at ``(σ*, x_k, args)``:
    ``y_σ = Φ_σ`` and ``y_d = Φ_x dx + Φ_a da``; then ``G_σ = ∇g·y_σ``, ``G_d = ∇g·y_d +
    g_a da``, ``dσ* = −G_d/G_σ`` and ``dy = y_d + y_σ dσ*``.  σ* inside the rule is
    :func:`_event_time`, whose own rule is the implicit-function theorem, so differentiating
    this rule again gives the exact root's derivatives of the next order (``G_σσ``, ``G_σx``
    — what derivatives of ∇S, McGeer 1989 eq 6, need)."""
    s_bar, x_k, args, i = primals
    _, dx, dargs, _ = tangents
    s = _event_time(phase, rk, s_bar, x_k, args, i)

    def step(s, x, a):
        return rk_step_scan(phase.vector_field, rk, x, a, s, phase.dynamic_size)

    def guard(y, a):
        return phase.guards(y, a)[i]

    y, y_s = jax.jvp(lambda s: step(s, x_k, args), (s,), (jnp.ones_like(s),))
    _, y_d = jax.jvp(lambda x, a: step(s, x, a), (x_k, args), (dx, dargs))
    _, g_s = jax.jvp(lambda y: guard(y, args), (y,), (y_s,))
    _, g_d = jax.jvp(guard, (y, args), (y_d, dargs))
    ds = -g_d / jnp.where(g_s != 0, g_s, 1.0)
    return (s, y), (ds, y_d + y_s * ds)


# jitted so that its trace is made once per (phase, options, shapes) and reused: every program
# that contains a stride (Newton steps, the queue, continuation, control, design, each test's
# own jit) otherwise re-traces the phase loops, their tangents and their batching, seconds of
# Python each (jit(stride_and_jacobian): 6-7 s of CPU per trace, 0.01 s once cached).  XLA
# inlines the call, so the compiled program is unchanged.
@functools.partial(jax.jit, static_argnames=("phase", "options", "record"))
def integrate_phase(phase: Phase, x0, args, options: PhaseOptions = PhaseOptions(), *,
                    record: bool = False, max_time=None, max_steps=None, dt=None):
    """Integrate one phase from ``x0`` until its first guard event.

    **Arguments:** ``phase`` (:class:`Phase`), ``x0`` state array, ``args`` any pytree passed
    to the vector field and guards, ``options`` (:class:`PhaseOptions`), ``record`` to also
    return every step (for plots; returns a :class:`PhaseTrajectory`), ``max_time`` an
    optional traced cap on the duration, below ``options.max_time`` (per lane under ``vmap``:
    a lane given 0 takes no step; the loop then ends with the slowest lane still running),
    ``max_steps`` an optional traced step budget for this call: a phase that has neither
    fired a guard nor reached ``max_time`` after ``max_steps`` steps pauses with status
    ``RUNNING``, ``x`` the state after its last step and ``t = max_steps·dt``.  Calling
    again from that ``x`` with ``max_time`` reduced by ``t`` continues the same fixed-step
    integration exactly (the method is one-step), so a batch can advance every lane a few
    steps at a time instead of waiting for its slowest lane.  ``dt``: an optional traced
    step replacing ``options.dt`` (per lane under ``vmap``; a resumed phase must keep the
    ``dt`` it started with); the step count then follows ``options.max_time / dt``.

    **Returns:** :class:`PhaseSolution` with the event state, the duration (exactly
    differentiable, event-time sensitivity included), the guard index and a status:
    ``OK`` when a guard fired, ``NO_EVENT`` when ``max_time`` was reached, ``NONFINITE`` when the
    state or a guard became non-finite, ``RUNNING`` when the step budget ran out first.

    Under ``vmap`` the loop runs until the slowest lane finishes; finished lanes are frozen.
    """
    rk = options.rk
    h = jnp.asarray(options.dt if dt is None else dt, dtype=jnp.result_type(x0, float))
    n_max = options.max_steps
    if dt is not None and record:
        raise ValueError("integrate_phase: record=True needs the static options.dt")
    directions = phase.directions
    g_init = phase.guards(x0, args)
    if g_init.ndim != 1 or g_init.shape[0] != len(directions):
        raise ValueError(
            f"phase {phase.name!r}: guards must return shape ({len(directions)},), "
            f"got {g_init.shape}")

    if max_time is None and dt is None:
        step_cap = n_max
    else:
        max_time = options.max_time if max_time is None else max_time
        cap = jnp.clip(jnp.asarray(max_time, h.dtype), 0.0, options.max_time)
        step_cap = jnp.ceil(cap / h - 1e-9).astype(jnp.int32)
    if max_steps is None:
        budget = step_cap
    else:
        if record:
            raise ValueError("integrate_phase: record=True does not take a step budget")
        budget = jnp.minimum(step_cap, jnp.asarray(max_steps, jnp.int32))

    def cond(carry):
        k, x, g, done, *_ = carry
        return (~done) & (k < budget)

    def body(carry):
        k, x, g, done, fired_mask, g_next, x_next, *rec = carry
        x_new = (rk_step_scan if options.scan_stages else rk_step)(
            phase.vector_field, rk, x, args, h, phase.dynamic_size)
        g_new = phase.guards(x_new, args)
        crossed = _crossed(g, g_new, directions)
        finite = jnp.all(jnp.isfinite(x_new)) & jnp.all(jnp.isfinite(g_new))
        stop = jnp.any(crossed) | ~finite
        x_out = jnp.where(stop, x, x_new)
        g_out = jnp.where(stop, g, g_new)
        k_out = jnp.where(stop, k, k + 1)
        out = [k_out, x_out, g_out, stop, crossed, g_new, x_new]
        if record:
            ts, xs = rec
            xs = xs.at[k + 1].set(jnp.where(stop, jnp.nan, x_new))
            out += [ts, xs]
        return tuple(out)

    zeros_mask = jnp.zeros(len(directions), dtype=bool)
    init = [jnp.asarray(0), x0, g_init, jnp.asarray(False), zeros_mask, g_init, x0]
    if record:
        xs = jnp.full((n_max + 1,) + x0.shape, jnp.nan, dtype=x0.dtype).at[0].set(x0)
        ts = jnp.arange(n_max + 1, dtype=h.dtype) * h
        init += [ts, xs]
    out = lax.while_loop(cond, body, tuple(init))
    k, x_k, g_k, stopped, crossed, g_next, x_next = out[:7]

    finite_state = jnp.all(jnp.isfinite(x_k))
    event_found = stopped & jnp.any(crossed) & jnp.all(jnp.isfinite(g_next))

    # Locate the crossed guard whose secant estimate comes first (values only; derivatives
    # come from the differentiated Newton steps of _event_state).
    xk_sg, args_sg = lax.stop_gradient(x_k), lax.stop_gradient(args)
    g0_sg, g1_sg = lax.stop_gradient(g_k), lax.stop_gradient(g_next)
    denom = jnp.where(g0_sg != g1_sg, g0_sg - g1_sg, 1.0)
    secant = jnp.where(crossed, jnp.clip(g0_sg / denom, 0.0, 1.0), jnp.inf)
    event = jnp.argmin(secant)
    h_sg = lax.stop_gradient(h)
    u_sec = jnp.where(jnp.isfinite(secant[event]), secant[event], 0.5)
    s0 = _hermite_root(phase, xk_sg, lax.stop_gradient(x_next), args_sg, h_sg, event,
                       g0_sg[event], g1_sg[event], u_sec)
    s_loc = _locate(phase, rk, xk_sg, args_sg, h_sg, event, g0_sg[event], g1_sg[event],
                    options.event_iterations, s0)
    s_bar = jnp.where(event_found, s_loc, 0.0)
    s_star, x_event = _event_state(phase, rk, x_k, args, s_bar, event)
    s_star = jnp.where(event_found, s_star, 0.0)
    x_end = jnp.where(event_found, x_event, x_k)
    t_end = k * h + s_star

    paused = finite_state & ~stopped & (k < step_cap)
    status = jnp.where(
        event_found, Status.OK,
        jnp.where(finite_state & ~stopped,
                  jnp.where(paused, Status.RUNNING, Status.NO_EVENT), Status.NONFINITE))
    status = jnp.where(event_found & ~jnp.all(jnp.isfinite(x_end)), Status.NONFINITE, status)
    sol = PhaseSolution(x=x_end, t=t_end, event=jnp.where(event_found, event, -1),
                        status=status.astype(jnp.int32), num_steps=k)
    if record:
        ts, xs = out[7], out[8]
        xs = xs.at[k + 1].set(jnp.where(event_found, x_end, jnp.nan))
        ts = ts.at[k + 1].set(jnp.where(event_found, t_end, jnp.nan))
        return PhaseTrajectory(ts=ts, xs=xs, solution=sol)
    return sol
