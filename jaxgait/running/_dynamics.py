"""Equations of motion of the running biped, derived from its Lagrangian by autodiff.

The biped (McGeer 1989 figure 1) is three rigid bodies: a point mass ``m_T`` at the hip and
two legs of mass ``m_leg = (1 − m_T)/2`` with radius of gyration ``r_gyr`` about their mass
centres.  All mass is above the leg springs, so the feet are massless.  A *chart* maps the
generalised coordinates ``q`` of a phase to the hip position and the two leg angles; the body
positions follow from appendix A's vectors (eqs 59–61).  From the positions ``p_i(q)``
autodiff gives, with ``J_i = ∂p_i/∂q`` and ``h_i = (∂²p_i/∂q²)[q̇, q̇]``,

    M(q) = Σ m_i J_iᵀ J_i + Σ I_j J_θjᵀ J_θj,     b(q, q̇) = Σ m_i J_iᵀ h_i,
    M q̈ + b = Q_gravity + Q_hip + Q_leg + Q_T + Aᵀ λ,

i.e. the projected Newton–Euler (Kane) form of Lagrange's equations.  In the flight chart
``q = (x_H, y_H, θ_C, θ_F)`` this is eqs 62–63; in the stance chart
``q = (y_c, θ_C, θ_F, l_C)`` (``y_c``: foot-centre position along the ground, ``l_C``: stance
leg length) with the rolling constraint ``A q̇ = ẏ_c − R Ω_C = 0`` it is eq 80, the multiplier
``λ`` being the tangential contact force ``F_y``.  The leg force (31) with the thrust ramp (16)
acts on ``l_C`` alone; the torso torque ``T_T`` (§8.1) on the stance leg alone; the hip spring
and damper (57) on the scissor angle ``θ_F − θ_C − π``.

Axes (fig. 1): ``x`` normal to the ground (up), ``y`` along it (forward = downhill);
gravity ``g = (−cos γ, sin γ)`` (58).  Tests check these equations against the appendix's
hand-derived eqs 63 and 80 at random states.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import _small as sm
from ._params import RunningParams

PI = jnp.pi



def gravity(p: RunningParams):
    """Gravity vector (58) in (x: surface normal, y: downhill) axes, ``g = 1``."""
    return jnp.stack([-jnp.cos(p.gamma), jnp.sin(p.gamma)])


def _unit(a):
    return jnp.stack([jnp.cos(a), jnp.sin(a)])


def _perp(u):
    return jnp.stack([-u[1], u[0]])


def leg_cm_offset(u, p: RunningParams):
    """Hip → leg mass-centre vector for a leg whose hip→foot unit vector is ``u``.

    ``(l_0 − c) u`` along the axis plus ``w`` forward of it (same side for both legs, so a
    physical leg keeps its offset when the roles exchange; eq 59 for the stance leg, eq 60
    with the sign of ``w`` corrected for the swing leg).
    """
    return (1.0 - p.c) * u - p.w * _perp(u)


def r_hc(theta_c, p):
    """Eq 59: hip → stance-leg mass centre."""
    return leg_cm_offset(-_unit(theta_c), p)


def r_hf(theta_f, p):
    """Eq 60 (w sign per physical leg): hip → swing-leg mass centre."""
    return leg_cm_offset(_unit(theta_f), p)


def chart_flight(q, p):
    """Flight coordinates ``(x_H, y_H, θ_C, θ_F)`` → (hip position, θ_C, θ_F)."""
    return q[0:2], q[2], q[3]


def chart_stance(q, p):
    """Stance coordinates ``(y_c, θ_C, θ_F, l_C)`` → (hip position, θ_C, θ_F).

    The foot centre is at height ``R`` above the contact point and ``r_PH`` (61) runs from the
    contact point to the hip: ``r_H = (R, y_c) + (l_C − R)(cos θ_C, sin θ_C)``.
    """
    y_c, th_c, th_f, l_c = q[0], q[1], q[2], q[3]
    r_h = jnp.stack([p.R + (l_c - p.R) * jnp.cos(th_c), y_c + (l_c - p.R) * jnp.sin(th_c)])
    return r_h, th_c, th_f


def _configuration(chart, q, p):
    r_h, th_c, th_f = chart(q, p)
    pos = jnp.stack([r_h, r_h + r_hc(th_c, p), r_h + r_hf(th_f, p)])
    return pos, jnp.stack([th_c, th_f])


def _masses(p):
    return jnp.stack([p.m_T, p.m_leg, p.m_leg])


class LagrangianReference:
    """Lagrangian terms of one chart by autodiff of the body positions (reference form).

    Slow to compile inside the integrators, so the hot path uses the closed-form
    :func:`flight_terms` / :func:`stance_terms`; tests check the two agree.
    """

    def __init__(self, chart, q, qd, p: RunningParams):
        f = lambda q_: _configuration(chart, q_, p)  # noqa: E731
        (pos, ang), (vel, angv) = jax.jvp(f, (q,), (qd,))
        jpos, jang = jax.jacfwd(f)(q)  # (3, 2, n), (2, n)
        vel_fn = lambda q_: jax.jvp(f, (q_,), (qd,))[1]  # noqa: E731
        _, (hpos, hang) = jax.jvp(vel_fn, (q,), (qd,))
        m = _masses(p)
        inertia = p.m_leg * p.r_gyr**2
        self.M = jnp.einsum("i,ikn,ikm->nm", m, jpos, jpos) + inertia * jang.T @ jang
        self.b = jnp.einsum("i,ikn,ik->n", m, jpos, hpos) + inertia * jang.T @ hang
        self.pos, self.vel, self.ang, self.angv = pos, vel, ang, angv
        self.jpos, self.jang = jpos, jang
        self.m, self.inertia, self.p = m, inertia, p

    @property
    def r_cm(self):
        return self.m @ self.pos

    @property
    def v_cm(self):
        return self.m @ self.vel

    def hip_torque(self):
        """Eq 57 (scissor angle from legs-parallel): ``K_hip(θ_F−θ_C−π) + d_hip(Ω_F−Ω_C)``."""
        p = self.p
        delta = self.ang[1] - self.ang[0] - PI
        return p.K_hip * delta + p.d_hip * (self.angv[1] - self.angv[0])

    def forces(self, stance: bool):
        """Generalised forces of gravity, the hip spring/damper and (in stance) ``T_T``."""
        p = self.p
        q_g = jnp.einsum("i,ikn,k->n", self.m, self.jpos, gravity(p))
        t_hip = self.hip_torque()
        t_c = t_hip + (p.T_T if stance else 0.0)
        return q_g + self.jang.T @ jnp.stack([t_c, -t_hip])

    def kinetic_energy(self, qd):
        return 0.5 * qd @ self.M @ qd

    def potential_energy(self):
        """Gravity (relative to the chart origin) plus hip spring."""
        p = self.p
        delta = self.ang[1] - self.ang[0] - PI
        return -(self.m @ (self.pos @ gravity(p))) + 0.5 * p.K_hip * delta**2


def leg_free_length(theta_c, p):
    """Eq 16: relaxed stance-spring length ``l_zf = l_0 + l_θ θ_C``."""
    return 1.0 + p.l_theta * theta_c


def leg_force(theta_c, l_c, ldot_c, p):
    """Eq 31: ``F_leg = K_leg (l_zf − l_C) − d_leg l̇_C``."""
    return p.K_leg * (leg_free_length(theta_c, p) - l_c) - p.d_leg * ldot_c


def _split(x):
    n = x.shape[0] // 2
    return x[:n], x[n:]



# ---------------------------------------------------------------- closed-form terms (hot path)
def _rot90(v):
    return jnp.stack([-v[1], v[0]])


def _legs(th_c, th_f, p):
    """Scalar lists: r_HC, r_HF (eqs 59–60, w per physical leg) and their θ-derivatives."""
    a = 1.0 - p.c
    cc, sc, cf, sf = jnp.cos(th_c), jnp.sin(th_c), jnp.cos(th_f), jnp.sin(th_f)
    rc = [-a * cc - p.w * sc, -a * sc + p.w * cc]
    rf = [a * cf + p.w * sf, a * sf - p.w * cf]
    dc = [-rc[1], rc[0]]
    df = [-rf[1], rf[0]]
    return rc, rf, dc, df


def flight_terms_list(q, qd, p):
    """Closed-form ``(M, b, Q)`` in the flight chart as scalar lists (see :func:`flight_terms`)."""
    th_c, th_f = q[2], q[3]
    om_c, om_f = qd[2], qd[3]
    m = p.m_leg
    rc, rf, dc, df = _legs(th_c, th_f, p)
    inertia = m * (p.r_gyr**2 + (1.0 - p.c) ** 2 + p.w**2)
    M = [
        [sm.ONE, sm.ZERO, m * dc[0], m * df[0]],
        [sm.ZERO, sm.ONE, m * dc[1], m * df[1]],
        [m * dc[0], m * dc[1], inertia, sm.ZERO],
        [m * df[0], m * df[1], sm.ZERO, inertia],
    ]
    wc, wf = om_c**2, om_f**2
    b = [-m * (rc[0] * wc + rf[0] * wf), -m * (rc[1] * wc + rf[1] * wf), sm.ZERO, sm.ZERO]
    g = [-jnp.cos(p.gamma), jnp.sin(p.gamma)]
    t_hip = p.K_hip * (th_f - th_c - PI) + p.d_hip * (om_f - om_c)
    Q = [g[0], g[1], m * (dc[0] * g[0] + dc[1] * g[1]) + t_hip,
         m * (df[0] * g[0] + df[1] * g[1]) - t_hip]
    return M, b, Q


def flight_terms(q, qd, p):
    """Closed-form ``(M, b, Q)`` in the flight chart ``(x_H, y_H, θ_C, θ_F)``.

    Each leg's mass-centre offset rotates rigidly with its angle, so ``∂r/∂θ = J r`` (J: +90°)
    and ``∂²r/∂θ² = −r``; with unit total mass:
    ``M = [[I₂, m dC, m dF], [·, m(r_gyr²+|r_HC|²), 0], [·, 0, m(r_gyr²+|r_HF|²)]]``,
    ``b = [−m (r_HC Ω_C² + r_HF Ω_F²), 0, 0]`` (cf. eqs 62–63 in hip coordinates).
    """
    M, b, Q = flight_terms_list(sm.from_array(q), sm.from_array(qd), p)
    like = q[0]
    return (jnp.stack([sm.to_array(r, like) for r in M]), sm.to_array(b, like),
            sm.to_array(Q, like))


def stance_chart_list(q, qd, p):
    """``Φ = ∂(x_H, y_H, θ_C, θ_F)/∂(y_c, θ_C, θ_F, l_C)`` and the bias ``Φ̇ q̇`` (lists)."""
    th, l = q[1], q[3]
    thd, ld = qd[1], qd[3]
    e = [jnp.cos(th), jnp.sin(th)]
    ep = [-e[1], e[0]]
    arm = l - p.R
    Z, O = sm.ZERO, sm.ONE
    phi = [[Z, arm * ep[0], Z, e[0]], [O, arm * ep[1], Z, e[1]], [Z, O, Z, Z], [Z, Z, O, Z]]
    w2 = thd**2
    bias = [-arm * e[0] * w2 + 2.0 * ld * thd * ep[0],
            -arm * e[1] * w2 + 2.0 * ld * thd * ep[1], Z, Z]
    return phi, bias


def stance_chart_jacobian(q, qd, p):
    """Array form of :func:`stance_chart_list`."""
    phi, bias = stance_chart_list(sm.from_array(q), sm.from_array(qd), p)
    like = q[0]
    return jnp.stack([sm.to_array(r, like) for r in phi]), sm.to_array(bias, like)


def _stance_flight_state(q, qd, phi, p):
    r_h0 = p.R + (q[3] - p.R) * jnp.cos(q[1])
    r_h1 = q[0] + (q[3] - p.R) * jnp.sin(q[1])
    return [r_h0, r_h1, q[1], q[2]], sm.matvec(phi, qd)


def stance_terms(q, qd, p):
    """Closed-form ``(M_s, b_s, Q_s, F_leg)`` in the stance chart by projecting the flight
    terms: ``M_s = Φᵀ M Φ``, ``b_s = Φᵀ (M Φ̇q̇ + b)``, ``Q_s = Φᵀ Q + T_T e_θC + F_leg e_l``."""
    ql, qdl = sm.from_array(q), sm.from_array(qd)
    phi, bias = stance_chart_list(ql, qdl, p)
    qf, qdf = _stance_flight_state(ql, qdl, phi, p)
    M, b, Q = flight_terms_list(qf, qdf, p)
    f_leg = leg_force(q[1], q[3], qd[3], p)
    phit = sm.transpose(phi)
    Ms = sm.congruence(phi, M)
    bs = sm.matvec(phit, [sm.add(x, y) for x, y in zip(sm.matvec(M, bias), b)])
    Qs = [sm.add(x, y) for x, y in zip(sm.matvec(phit, Q), [sm.ZERO, p.T_T, sm.ZERO, f_leg])]
    like = q[0]
    return (jnp.stack([sm.to_array(r, like) for r in Ms]), sm.to_array(bs, like),
            sm.to_array(Qs, like), f_leg)


def flight_state_energy(q, qd, p):
    """Kinetic + gravitational (relative to the chart origin) + hip-spring energy."""
    M, _, _ = flight_terms(q, qd, p)
    r_cm = q[0:2] + p.m_leg * (r_hc(q[2], p) + r_hf(q[3], p))
    delta = q[3] - q[2] - PI
    return 0.5 * qd @ M @ qd - r_cm @ gravity(p) + 0.5 * p.K_hip * delta**2


def mass_centre_velocity(q, qd, p):
    """``V_CM`` in the flight chart (unit total mass)."""
    rc, rf = r_hc(q[2], p), r_hf(q[3], p)
    return qd[0:2] + p.m_leg * (_rot90(rc) * qd[2] + _rot90(rf) * qd[3])


def _split(x):
    """Positions and velocities of a chart state (4 + 4; energy accumulators may follow)."""
    return x[0:4], x[4:8]


# ---------------------------------------------------------------- flight (appendix B)
def flight_accelerations(q, qd, p):
    M, b, Q = flight_terms_list(sm.from_array(q), sm.from_array(qd), p)
    return sm.to_array(sm.solve_spd(M, [sm.sub(x, y) for x, y in zip(Q, b)]), q[0])


# The vector fields (and the friction model's stance accelerations) are jitted: each is traced
# once per process and argument types, and every program that contains a stride reuses that
# trace (jvp and vmap transform the stored jaxpr) instead of re-tracing thousands of scalar
# operations at each call site.  Measured (process CPU, 2-core machine): tracing
# jit(solve_cycle) 8.5 → 4.9 s, with friction 14.3 → 7.9 s, vmapped with friction 33.8 →
# 17.2 s; XLA inlines the calls (compile time unchanged) and the Table 1 cycle is bitwise equal.
@jax.jit
def flight_vector_field(x, p):
    """Eqs 62–63 in first-order form, state ``(x_H, y_H, θ_C, θ_F, ẋ_H, ẏ_H, Ω_C, Ω_F)``."""
    q, qd = _split(x)
    return jnp.concatenate([qd, flight_accelerations(q, qd, p)])


def swing_foot_height(x, p):
    """Height of the swing foot's lowest point above the ground, leg at its relaxed length.

    The swing foot strikes at ``l_zf`` of its new role (θ_C' = θ_F − π in eq 16); this is the
    flight→stance switching function of Table 7.
    """
    x_h, th_f = x[0], x[3]
    l_land = leg_free_length(th_f - PI, p)
    return x_h + (l_land - p.R) * jnp.cos(th_f) - p.R


def flight_guards(x, p):
    """Flight guards: [swing-foot strike (↓), hip reaches the ground (↓)]."""
    return jnp.stack([swing_foot_height(x, p), x[0]])


FLIGHT_DIRECTIONS = (-1, -1)


# ---------------------------------------------------------------- stance (appendix C)
def _constraint_row(p):
    return jnp.stack([jnp.ones_like(p.R), -p.R, jnp.zeros_like(p.R), jnp.zeros_like(p.R)])


def rolling_basis_list(p):
    """``T`` with ``q̇ = T (Ω_C, Ω_F, l̇_C)`` on the rolling constraint ``ẏ_c = R Ω_C``."""
    Z, O = sm.ZERO, sm.ONE
    return [[p.R, Z, Z], [O, Z, Z], [Z, O, Z], [Z, Z, O]]


def rolling_basis(p):
    like = p.R
    return jnp.stack([sm.to_array(r, like) for r in rolling_basis_list(p)])


def _stance_rolling(ql, qdl, p):
    """Reduced zero-slip stance accelerations (lists) and the flight-chart pieces."""
    phi, bias = stance_chart_list(ql, qdl, p)
    qf, qdf = _stance_flight_state(ql, qdl, phi, p)
    M, b, Q = flight_terms_list(qf, qdf, p)
    f_leg = leg_force(ql[1], ql[3], qdl[3], p)
    T = rolling_basis_list(p)
    pt = sm.matmul(phi, T)  # ∂(flight coords)/∂(θ_C, θ_F, l_C) on the constraint
    force = [sm.sub(sm.sub(qq, bb), mb) for qq, bb, mb in zip(Q, b, sm.matvec(M, bias))]
    rhs = [sm.add(x, y) for x, y in zip(sm.matvec(sm.transpose(pt), force), [p.T_T, sm.ZERO, f_leg])]
    u_dd = sm.solve_spd(sm.congruence(pt, M), rhs)
    qdd = sm.matvec(T, u_dd)
    return qdd, phi, bias, M, b, Q, f_leg


@jax.jit
def stance_solve(q, qd, p):
    """Zero-slip stance: accelerations and the tangential contact force ``F_y = λ``.

    Eq 80: on the rolling constraint ``A q̇ = ẏ_c − R Ω_C = 0`` the reduced equations are
    ``(TᵀM_sT) ü = Tᵀ(Q_s − b_s)`` with ``q̈ = T ü`` (a 3×3 SPD solve).  The multiplier is the
    along-ground force, i.e. the hip-``y`` row of the flight-chart equations,
    ``F_y = (M (Φq̈ + Φ̇q̇) + b − Q)_y`` (eq 41).
    """
    ql, qdl = sm.from_array(q), sm.from_array(qd)
    qdd, phi, bias, M, b, Q, f_leg = _stance_rolling(ql, qdl, p)
    acc_f = [sm.add(x, y) for x, y in zip(sm.matvec(phi, qdd), bias)]
    lam = sm.sub(sm.add(sm.dot(M[1], acc_f), b[1]), Q[1])
    return sm.to_array(qdd, q[0]), lam, f_leg


@jax.jit
def stance_vector_field(x, p):
    """Eq 80 in first-order form, state ``(y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C)``."""
    q, qd = _split(x)
    qdd, *_ = _stance_rolling(sm.from_array(q), sm.from_array(qd), p)
    return jnp.concatenate([qd, sm.to_array(qdd, q[0])])


def contact_force(x, p):
    """Contact force ``(F_x, F_y)`` during zero-slip stance (per unit total mass).

    ``F_y`` is the constraint multiplier; ``F_x`` follows from the axial balance of the
    massless lower leg, ``F_c · x̂_C = F_leg`` (cf. eqs 28–30).
    """
    q, qd = _split(x)
    _, f_y, f_leg = stance_solve(q, qd, p)
    th = q[1]
    f_x = (f_leg - f_y * jnp.sin(th)) / jnp.cos(th)
    return jnp.stack([f_x, f_y])


def stance_guards(x, p):
    """Stance guards: [leg force vanishes (take-off, ↓), hip height (↓), l_C − R (↓)]."""
    q, qd = _split(x)
    f_leg = leg_force(q[1], q[3], qd[3], p)
    r_h, _, _ = chart_stance(q, p)
    return jnp.stack([f_leg, r_h[0], q[3] - p.R])


STANCE_DIRECTIONS = (-1, -1, -1)


# ---------------------------------------------------------------- energy
def flight_energy(x, p):
    """Mechanical energy in flight (kinetic + gravity + hip spring)."""
    q, qd = _split(x)
    return flight_state_energy(q, qd, p)


def stance_energy(x, p):
    """Mechanical energy in stance, including the leg spring ``½ K_leg (l_C − l_zf)²``."""
    q, qd = _split(x)
    phi, _ = stance_chart_jacobian(q, qd, p)
    r_h, th_c, th_f = chart_stance(q, p)
    qf = jnp.concatenate([r_h, jnp.stack([th_c, th_f])])
    spring = 0.5 * p.K_leg * (q[3] - leg_free_length(q[1], p)) ** 2
    return flight_state_energy(qf, phi @ qd, p) + spring


def scissor_frequency(p: RunningParams):
    """Eq 64: ``ω_sc = sqrt(2 K_hip / (m_leg (r_gyr² + |r_HC|²)))`` about legs-parallel."""
    r2 = (1.0 - p.c) ** 2 + p.w**2
    return jnp.sqrt(2.0 * p.K_hip / (p.m_leg * (p.r_gyr**2 + r2)))


# ---------------------------------------------------------------- energy ledger (powers)
#: names of the power accumulators appended to the phase states (in this order)
LEDGER_TERMS = ("hip_damping", "leg_damping", "thrust", "torso_torque", "friction")


def flight_powers(x, p):
    """Rates of the ledger terms in flight: only the hip damper, ``−d_hip (Ω_F − Ω_C)²``."""
    rel = x[7] - x[6]
    zero = jnp.zeros_like(rel)
    return jnp.stack([-p.d_hip * rel**2, zero, zero, zero, zero])


def stance_powers(x, p):
    """Rates of the ledger terms in stance (work done *on* the biped, per unit time).

    With ``E = T + V_g + V_hip + ½K_leg(l_C − l_zf)²``, ``dE/dt`` is the sum of: the hip damper
    ``−d_hip(Ω_F − Ω_C)²``; the leg damper ``−d_leg l̇_C²`` (31); the thrust ramp (16), which moves
    the spring's free end by ``l_θ dθ_C`` against the spring force, ``K_leg(l_zf − l_C) l_θ Ω_C``;
    and the torso torque ``T_T Ω_C`` (§8.1).
    """
    th, l, om_c, om_f, ld = x[1], x[3], x[5], x[6], x[7]
    spring = p.K_leg * (leg_free_length(th, p) - l)
    return jnp.stack([-p.d_hip * (om_f - om_c) ** 2, -p.d_leg * ld**2,
                      spring * p.l_theta * om_c, p.T_T * om_c, jnp.zeros_like(ld)])


def flight_vector_field_ledger(x, p):
    """Flight vector field with the ledger accumulators appended (state length 13; a plain
    8-long chart state is also accepted and gets the plain vector field)."""
    if x.shape[0] == 8:
        return flight_vector_field(x, p)
    return jnp.concatenate([flight_vector_field(x, p), flight_powers(x, p)])


def stance_vector_field_ledger(x, p):
    """Stance vector field with the ledger accumulators appended (state length 13; a plain
    8-long chart state is also accepted and gets the plain vector field)."""
    if x.shape[0] == 8:
        return stance_vector_field(x, p)
    return jnp.concatenate([stance_vector_field(x, p), stance_powers(x, p)])
