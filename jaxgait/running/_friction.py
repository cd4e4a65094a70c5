"""Finite friction: stance with sticking and Coulomb slipping (McGeer 1989 §11, appendices D, E).

With a finite friction coefficient μ the stance foot may slide.  The stance chart
``(y_c, θ_C, θ_F, l_C)`` already carries the foot position, so one chart serves every
boundary condition of Table 7:

- **stick** (``mode = 0``): rolling, ``ẏ_c = R Ω_C`` — the zero-slip equations (eq 80);
- **slip** (``mode = s = ±1``, forward/backward): ``F_y = −s μ F_x`` (27) with the normal force
  from the axial balance of the massless lower leg, ``F_x = F_leg/(cos θ_C − s μ sin θ_C)``
  (eq 30 with the sign of the friction force), entering as a generalised force on ``y_c`` and
  ``θ_C`` (the tangential force acts at the contact point, whose virtual displacement is
  ``δy_c − R δθ_C``); 4 degrees of freedom (eq 81 with 83–84).

Switching functions (Table 7): stick → slip when ``μ F_x − |F_y| = 0``; slip → stick or
reversed slip when ``v_foot = ẏ_c − R Ω_C = 0`` (86), sticking if ``|F_y/F_x| ≤ μ`` for the
stick solution there, otherwise slipping the other way (``s = −sgn F_y``); take-off when
``F_leg = 0``.  Each sub-phase is an ``integrate_phase`` call with its own guards, so every
switch is located by Newton with the exact IFT tangent — any number of switches (up to
``max_switches``) per stance.  The landing (``_contact.Coulomb.land``) has no impulse
unless the foot lands against a jammed slip direction.

A slip that starts with the foot at rest (after a stop, or at a stick → slip switch) has a
slip-end guard that starts at zero; the guard is then ``s (v_foot − v_start)/τ`` (τ: time in
the sub-phase, a clock appended to the state), which has the zero of ``v_foot − v_start`` but
starts positive (its limit ``s v̇_foot(0) > 0``), so a slip that stops again within one RK
step is still detected (with ``s v_foot`` the step's start value 0 is not on the guard's
"before" side and the reversal was missed: the foot then went on "slipping" with the
friction force pushing it along, doing positive work).  A slip direction whose normal-force
denominator ``cos θ_C − s μ sin θ_C`` is not positive where the slip starts has no solution
and ends the stance with ``FRICTION_JAM`` (before, only a denominator crossing zero during a
slip was caught).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from .. import _small as sm
from .._status import Status
from ._status import RunningStatus
from ..hybrid import Phase, PhaseOptions, integrate_phase
from . import _dynamics as dyn

#: μ above this is clipped to it (μ = inf: the limit of finite friction; see ``_contact``)
MU_CAP = 1e8
#: a foot slower than this (|v_foot|) at the start of a stance counts as at rest: its mode is
#: then chosen from the sticking force (stick inside the friction cone, else slip)
REST_SPEED = 1e-12
#: codes of the slip sequence: index = mode + 1 → letter
SLIP_LETTERS = {-1: "B", 0: "S", 1: "F"}


def _mu(p):
    return jnp.minimum(p.mu, MU_CAP)


def slip_denominator(theta_c, p, s):
    """``cos θ_C − s μ sin θ_C``: the normal force while slipping in direction ``s`` is
    ``F_x = F_leg / (this)`` (eq 30); sliding has no solution where it is ≤ 0 (a jam)."""
    return jnp.cos(theta_c) - s * _mu(p) * jnp.sin(theta_c)


def slip_accelerations(q, qd, p, s):
    """Accelerations while slipping in direction ``s`` (±1) and the contact force (F_x, F_y)."""
    ql, qdl = sm.from_array(q), sm.from_array(qd)
    phi, bias = dyn.stance_chart_list(ql, qdl, p)
    qf, qdf = dyn._stance_flight_state(ql, qdl, phi, p)
    M, b, Q = dyn.flight_terms_list(qf, qdf, p)
    f_leg = dyn.leg_force(q[1], q[3], qd[3], p)
    th = q[1]
    mu = _mu(p)
    denom = jnp.cos(th) - s * mu * jnp.sin(th)
    f_x = f_leg / denom
    f_y = -s * mu * f_x
    phit = sm.transpose(phi)
    Ms = sm.congruence(phi, M)
    force = [sm.sub(sm.sub(qq, bb), mb) for qq, bb, mb in zip(Q, b, sm.matvec(M, bias))]
    rhs = [sm.add(x, y) for x, y in zip(sm.matvec(phit, force),
                                        [f_y, p.T_T - p.R * f_y, sm.ZERO, f_leg])]
    qdd = sm.solve_spd(Ms, rhs)
    return sm.to_array(qdd, q[0]), f_x, f_y, denom


def stick_contact(x, p):
    """(F_x, F_y) of the sticking solution at stance state ``x``."""
    return dyn.contact_force(x, p)


def _direction(mode):
    return jnp.where(mode > 0, 1.0, -1.0)


@jax.jit  # traced once per process (see the note above flight_vector_field in _dynamics)
def _mode_accelerations(x, p, mode):
    q, qd = x[0:4], x[4:8]
    qdd_stick, _, _, _, _, _, _ = dyn._stance_rolling(sm.from_array(q), sm.from_array(qd), p)
    qdd_stick = sm.to_array(qdd_stick, q[0])
    qdd_slip, f_x, f_y, _ = slip_accelerations(q, qd, p, _direction(mode))
    sliding = mode != 0
    return jnp.where(sliding, qdd_slip, qdd_stick), f_y, sliding


def _mode_vector_field(x, args):
    """Stick/slip stance without the ledger; state ``(chart (8), clock)``."""
    p, mode = args[0], args[1]
    qdd, _, _ = _mode_accelerations(x, p, mode)
    return jnp.concatenate([x[4:8], qdd, jnp.ones((1,), x.dtype)])


def _mode_vector_field_ledger(x, args):
    """Stick/slip stance with the ledger; state ``(chart (8), ledger (5), clock)``."""
    p, mode = args[0], args[1]
    qd = x[4:8]
    qdd, f_y, sliding = _mode_accelerations(x, p, mode)
    v_foot = qd[0] - p.R * qd[1]
    powers = dyn.stance_powers(x, p)
    powers = powers.at[4].set(jnp.where(sliding, f_y * v_foot, 0.0))
    return jnp.concatenate([qd, qdd, powers, jnp.ones((1,), x.dtype)])


def _mode_guards(x, args):
    """[take-off, hip on the ground, leg on its foot, stick → slip, slip end, jam].

    ``args = (p, mode, rest, v_start, a0)``: a slip that starts at rest (``rest``) ends where
    ``s (v_foot − v_start)/τ`` crosses zero (τ = the clock, ``x[-1]``), a guard that starts
    at ``a0 > 0`` (its limit, s v̇_foot at the start) instead of at zero."""
    p, mode, rest, v_start, a0 = args
    q, qd = x[0:4], x[4:8]
    base = dyn.stance_guards(x, p)
    f_x, f_y = stick_contact(x, p)
    sliding = mode != 0
    s = _direction(mode)
    v_foot = qd[0] - p.R * qd[1]
    tau = x[-1]
    denom = slip_denominator(q[1], p, s)
    one = jnp.ones_like(v_foot)
    g_stick_slip = jnp.where(sliding, one, _mu(p) * f_x - jnp.abs(f_y))
    g_rest = jnp.where(tau > 0, s * (v_foot - v_start) / jnp.where(tau > 0, tau, 1.0), a0)
    g_slip_end = jnp.where(sliding, jnp.where(rest, g_rest, s * v_foot), one)
    g_jam = jnp.where(sliding, denom, one)
    return jnp.concatenate([base, jnp.stack([g_stick_slip, g_slip_end, g_jam])])


# the ledger (and the clock): quadratures (dynamic_size=8)
STANCE_FRICTION = Phase(_mode_vector_field_ledger, _mode_guards, (-1, -1, -1, -1, -1, -1),
                        "stance (stick/slip)", dynamic_size=8)
STANCE_FRICTION_PLAIN = Phase(_mode_vector_field, _mode_guards, (-1, -1, -1, -1, -1, -1),
                              "stance (stick/slip)", dynamic_size=8)


def stance_phase(ledger: bool) -> Phase:
    """The stick/slip stance phase with or without the energy ledger (both with the clock)."""
    return STANCE_FRICTION if ledger else STANCE_FRICTION_PLAIN


#: a slip sub-phase heading for a jam steps at most this fraction of the predicted time to it
JAM_STEP_FRACTION = 0.25
#: … and at least this fraction of the phase step (max_time / step stays within int32)
JAM_STEP_FLOOR = 1e-6


def _mode_after_stop(x, p):
    """Mode when the foot is at rest: stick if the sticking force is inside the cone."""
    f_x, f_y = stick_contact(x, p)
    inside = jnp.abs(f_y) <= _mu(p) * f_x
    return jnp.where(inside, 0, jnp.where(f_y > 0, -1, 1)).astype(jnp.int32)


def _slip_start(x, p, mode, dt):
    """A sub-phase starting at ``x`` in ``mode``: its guard arguments ``(rest, v_start, a0)``,
    whether a slip in ``mode`` jams there, and its RK step.

    The step is ``dt``, except for a slip that starts near a jam: there the normal force
    ``F_leg/(cos θ_C − s μ sin θ_C)`` varies on the time scale ``T = denominator / |its
    rate|``, and the step is at most ``JAM_STEP_FRACTION·T`` (at least ``JAM_STEP_FLOOR·dt``),
    so that no RK stage samples the slip equations across their singularity.  For μ just
    below cot θ_CT both ends of the stance slip with a denominator near zero: the landing's
    backward slip starts next to the jam angle −atan(1/μ) (moving away from it, within a
    boundary layer of width ~T where F_x rises from 0 to its plateau), and the forward slip
    before take-off heads for the jam angle atan(1/μ) just past θ_CT; full steps (0.01 ≫ T) there
    gave garbage strides (friction doing positive work)."""
    q, qd = x[0:4], x[4:8]
    s = _direction(mode)
    v = qd[0] - p.R * qd[1]
    qdd, _, _, denom = slip_accelerations(q, qd, p, s)
    a0 = s * (qdd[0] - p.R * qdd[1])
    sliding = mode != 0
    rest = jnp.abs(v) <= REST_SPEED
    # a0 only needs the right sign at τ = 0 (at a stick → slip switch s v̇ = 0 and v grows
    # quadratically, so the guard is positive just after the start)
    a0 = jnp.where(a0 > 0, a0, 1.0)
    rate = -(jnp.sin(q[1]) + s * _mu(p) * jnp.cos(q[1])) * qd[1]  # d(denominator)/dt
    to_jam = denom / jnp.maximum(jnp.abs(rate), 1e-300)
    step = jnp.where(sliding & (denom > 0),
                     jnp.clip(JAM_STEP_FRACTION * to_jam, JAM_STEP_FLOOR * dt, dt), dt)
    return (rest, v, a0), sliding & (denom <= 0.0), step


def friction_stance(xs, p, options: PhaseOptions, max_switches: int = 8, max_time=None,
                    dt=None, *, ledger: bool):
    """Integrate a stance with stick/slip switching from stance state ``xs`` (8 chart
    variables, then the 5 ledger accumulators if ``ledger``); ``max_time`` optionally caps
    the whole stance (traced); ``dt`` optionally replaces ``options.dt`` (traced).

    **Returns:** ``(x_end, t, status, sequence)`` where ``sequence`` is an int array of
    ``max_switches + 1`` modes (−1 B, 0 S, +1 F; 2 = unused) in the order they occurred.
    """
    phase = stance_phase(ledger)
    dt = jnp.asarray(options.dt if dt is None else dt, xs.dtype)
    v0 = xs[4] - p.R * xs[5]
    mode0 = jnp.where(jnp.abs(v0) > REST_SPEED, jnp.where(v0 > 0, 1, -1),
                      _mode_after_stop(xs, p)).astype(jnp.int32)
    seq0 = jnp.full((max_switches + 1,), 2, dtype=jnp.int32).at[0].set(mode0)
    xs = jnp.concatenate([xs, jnp.zeros((1,), xs.dtype)])  # the sub-phase clock
    start0, jam0, step0 = _slip_start(xs, p, mode0, dt)

    def cond(c):
        return ~c["done"]

    def body(c):
        sol = integrate_phase(phase, c["x"], (p, c["mode"]) + c["start"], options,
                              max_time=None if max_time is None else max_time - c["t"],
                              dt=c["step"])
        ev = sol.event
        t = c["t"] + sol.t
        x = sol.x.at[-1].set(0.0)
        ok = sol.status == Status.OK
        takeoff = ok & (ev == 0)
        fell = ok & ((ev == 1) | (ev == 2))
        jam = ok & (ev == 5)
        to_slip = ok & (ev == 3)
        f_x, f_y = stick_contact(x, p)
        slip_dir = jnp.where(f_y > 0, -1, 1).astype(jnp.int32)
        new_mode = jnp.where(to_slip, slip_dir, _mode_after_stop(x, p))
        start, jam_next, step = _slip_start(x, p, new_mode, dt)
        k = c["k"] + 1
        switching = ok & ~takeoff & ~fell & ~jam
        jam = jam | (switching & jam_next)
        switching = switching & ~jam_next
        status = jnp.where(
            ~ok, jnp.where(sol.status == Status.NO_EVENT, RunningStatus.NO_TAKEOFF, sol.status),
            jnp.where(takeoff, Status.OK, jnp.where(fell, RunningStatus.FELL,
                      jnp.where(jam, RunningStatus.FRICTION_JAM, RunningStatus.MAX_SWITCHES))))
        done = ~switching | (k > max_switches)
        seq = jnp.where(switching & (k <= max_switches),
                        c["seq"].at[jnp.minimum(k, max_switches)].set(new_mode), c["seq"])
        return dict(x=x, t=t, mode=jnp.where(switching, new_mode, c["mode"]), k=k,
                    done=done, status=status.astype(jnp.int32), seq=seq,
                    start=jax.tree.map(lambda a, b: jnp.where(switching, a, b), start,
                                       c["start"]),
                    step=jnp.where(switching, step, c["step"]))

    init = dict(x=xs, t=jnp.zeros((), xs.dtype), mode=mode0, k=jnp.asarray(0),
                done=jam0, status=jnp.where(jam0, RunningStatus.FRICTION_JAM,
                                            Status.OK).astype(jnp.int32),
                seq=seq0, start=start0, step=step0)
    out = lax.while_loop(cond, body, init)
    return out["x"][:-1], out["t"], out["status"], out["seq"]


def slip_sequence_string(seq) -> str:
    """``"F B F S B"``-style string from a mode sequence array (host side)."""
    import numpy as np

    return " ".join(SLIP_LETTERS[int(m)] for m in np.asarray(seq).ravel() if int(m) != 2)
