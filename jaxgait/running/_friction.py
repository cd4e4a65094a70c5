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
``max_switches``) per stance.  Landing has no impulse: the foot simply starts to slide
(or sticks if it lands without tangential speed).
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

#: μ above this is treated as sticking always (μ = inf is the zero-slip model)
MU_CAP = 1e8
#: codes of the slip sequence: index = mode + 1 → letter
SLIP_LETTERS = {-1: "B", 0: "S", 1: "F"}


def _mu(p):
    return jnp.minimum(p.mu, MU_CAP)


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


def _mode_vector_field(x, args):
    p, mode = args
    q, qd = x[0:4], x[4:8]
    qdd_stick, _, _, _, _, _, _ = dyn._stance_rolling(sm.from_array(q), sm.from_array(qd), p)
    qdd_stick = sm.to_array(qdd_stick, q[0])
    s = jnp.where(mode > 0, 1.0, -1.0)
    qdd_slip, f_x, f_y, _ = slip_accelerations(q, qd, p, s)
    sliding = mode != 0
    qdd = jnp.where(sliding, qdd_slip, qdd_stick)
    if x.shape[0] == 8:  # no energy ledger
        return jnp.concatenate([qd, qdd])
    v_foot = qd[0] - p.R * qd[1]
    powers = dyn.stance_powers(x, p)
    powers = powers.at[4].set(jnp.where(sliding, f_y * v_foot, 0.0))
    return jnp.concatenate([qd, qdd, powers])


def _mode_guards(x, args):
    p, mode = args
    q, qd = x[0:4], x[4:8]
    base = dyn.stance_guards(x, p)
    f_x, f_y = stick_contact(x, p)
    sliding = mode != 0
    s = jnp.where(mode > 0, 1.0, -1.0)
    v_foot = qd[0] - p.R * qd[1]
    denom = jnp.cos(q[1]) - s * _mu(p) * jnp.sin(q[1])
    one = jnp.ones_like(v_foot)
    g_stick_slip = jnp.where(sliding, one, _mu(p) * f_x - jnp.abs(f_y))
    g_slip_end = jnp.where(sliding, s * v_foot, one)
    g_jam = jnp.where(sliding, denom, one)
    return jnp.concatenate([base, jnp.stack([g_stick_slip, g_slip_end, g_jam])])


STANCE_FRICTION = Phase(_mode_vector_field, _mode_guards, (-1, -1, -1, -1, -1, -1),
                        "stance (stick/slip)", dynamic_size=8)  # the ledger: quadratures


def _mode_after_stop(x, p):
    """Mode when the foot is at rest: stick if the sticking force is inside the cone."""
    f_x, f_y = stick_contact(x, p)
    inside = jnp.abs(f_y) <= _mu(p) * f_x
    return jnp.where(inside, 0, jnp.where(f_y > 0, -1, 1)).astype(jnp.int32)


def landing_no_impulse(xf, p):
    """Foot strike with finite friction: no impulse, the velocities carry over (4×4 chart
    Jacobian inverted); returns the stance state and the foot's initial slip rate."""
    from .._linalg import solve_small
    from ._stride import strike_configuration

    _, qd_f, q_s, phi = strike_configuration(xf, p)
    th_c, th_f = q_s[1], q_s[2]
    qd_s = solve_small(phi, qd_f)
    landing_state = jnp.stack([th_c, th_f, qd_s[1], qd_s[2], qd_s[3], qd_s[0] - p.R * qd_s[1]])
    return jnp.concatenate([q_s, qd_s]), landing_state


def friction_stance(xs, p, options: PhaseOptions, max_switches: int = 8, max_time=None,
                    dt=None):
    """Integrate a stance with stick/slip switching from stance state ``xs`` (with or without
    the ledger); ``max_time`` optionally caps the whole stance (traced); ``dt`` optionally
    replaces ``options.dt`` (traced).

    **Returns:** ``(x_end, t, status, sequence)`` where ``sequence`` is an int array of
    ``max_switches + 1`` modes (−1 B, 0 S, +1 F; 2 = unused) in the order they occurred.
    """
    v0 = xs[4] - p.R * xs[5]
    mode0 = jnp.where(jnp.abs(v0) > 1e-12, jnp.where(v0 > 0, 1, -1),
                      _mode_after_stop(xs, p)).astype(jnp.int32)
    seq0 = jnp.full((max_switches + 1,), 2, dtype=jnp.int32).at[0].set(mode0)

    def cond(c):
        return ~c["done"]

    def body(c):
        sol = integrate_phase(STANCE_FRICTION, c["x"], (p, c["mode"]), options,
                              max_time=None if max_time is None else max_time - c["t"], dt=dt)
        ev = sol.event
        t = c["t"] + sol.t
        x = sol.x
        ok = sol.status == Status.OK
        takeoff = ok & (ev == 0)
        fell = ok & ((ev == 1) | (ev == 2))
        jam = ok & (ev == 5)
        to_slip = ok & (ev == 3)
        f_x, f_y = stick_contact(x, p)
        slip_dir = jnp.where(f_y > 0, -1, 1).astype(jnp.int32)
        new_mode = jnp.where(to_slip, slip_dir, _mode_after_stop(x, p))
        k = c["k"] + 1
        switching = ok & ~takeoff & ~fell & ~jam
        status = jnp.where(
            ~ok, jnp.where(sol.status == Status.NO_EVENT, RunningStatus.NO_TAKEOFF, sol.status),
            jnp.where(takeoff, Status.OK, jnp.where(fell, RunningStatus.FELL,
                      jnp.where(jam, RunningStatus.FRICTION_JAM, RunningStatus.MAX_SWITCHES))))
        done = ~switching | (k > max_switches)
        seq = jnp.where(switching & (k <= max_switches),
                        c["seq"].at[jnp.minimum(k, max_switches)].set(new_mode), c["seq"])
        return dict(x=x, t=t, mode=jnp.where(switching, new_mode, c["mode"]), k=k,
                    done=done, status=status.astype(jnp.int32), seq=seq)

    init = dict(x=xs, t=jnp.zeros((), xs.dtype), mode=mode0, k=jnp.asarray(0),
                done=jnp.asarray(False), status=jnp.asarray(Status.OK, jnp.int32), seq=seq0)
    out = lax.while_loop(cond, body, init)
    return out["x"], out["t"], out["status"], out["seq"]


def slip_sequence_string(seq) -> str:
    """``"F B F S B"``-style string from a mode sequence array (host side)."""
    import numpy as np

    return " ".join(SLIP_LETTERS[int(m)] for m in np.asarray(seq).ravel() if int(m) != 2)
