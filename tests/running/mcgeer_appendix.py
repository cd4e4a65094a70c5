"""McGeer 1989 appendices A–C and F written out literally, in plain NumPy (no JAX, no jaxgait).

This is the independent reference that the library's equations of motion are tested against.
Every function follows the printed equations, with the corrections listed in the seeds README
(and re-derived in the comments below):

* eq 57: the hip spring acts on the scissor angle from legs-parallel,
  ``T_hip = K_hip (θ_F − θ_C − π) + d_hip (Ω_F − Ω_C)``;
* eq 60: ``w`` belongs to a *physical* leg, so the swing leg's offset enters with the opposite
  sign to the printed one: ``r_HF = (l0 − c)(cos θ_F, sin θ_F) + w (sin θ_F, −cos θ_F)``;
* eq 80: the third unknown printed as ``\\dot{l}_C`` is ``l̈_C`` (extraction typo).

Eq 80 itself was re-derived from eqs 56, 70 and 71 (see ``test_equations.py``): with
``a = r_PH + m r_HC`` and ``b = m r_HF`` the three rows are the contact-point angular momentum
balance of the stance leg, the hip angular momentum balance of the swing leg and the axial
force balance (71); the printed matrix, the Ω² coefficients and the right-hand side are all
reproduced by that derivation, so it is implemented here as printed.  Eq 90 (landing impulse)
was likewise re-derived from eqs 88–89 and 69 and is implemented as printed.

Conventions (fig. 1): x along the surface normal (up), y along the ground (downhill, forward);
planar cross product ``a × b = a_x b_y − a_y b_x`` (Ω points into the page, which is +z for a
right-handed (x, y, z)); ``Ω × r = Ω (−r_y, r_x)``.  Units: m = l0 = g = 1.
"""
from __future__ import annotations

import numpy as np


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def omega_cross(om, r):
    """Ω × r for Ω along z."""
    return om * np.array([-r[1], r[0]])


class P:
    """Plain-float parameter record (same names as RunningParams)."""

    def __init__(self, **kw):
        d = dict(R=0.0, r_gyr=1 / 3, c=0.7, w=0.0, m_T=0.8, K_leg=20.0, K_hip=0.2, d_leg=0.0,
                 d_hip=0.0, l_theta=0.0, T_T=0.0, gamma=0.0)
        d.update(kw)
        self.__dict__.update({k: float(v) for k, v in d.items()})
        self.m = 0.5 * (1.0 - self.m_T)  # m_leg, normalised by the total mass

    def as_kwargs(self):
        return {k: v for k, v in self.__dict__.items() if k != "m"}


def g_vec(p):
    return np.array([-np.cos(p.gamma), np.sin(p.gamma)])  # eq 58


def r_hc(th_c, p):
    return (1.0 - p.c) * np.array([-np.cos(th_c), -np.sin(th_c)]) + p.w * np.array(
        [-np.sin(th_c), np.cos(th_c)])  # eq 59


def r_hf(th_f, p):
    # eq 60 with the w sign of the physical leg (README errata)
    return (1.0 - p.c) * np.array([np.cos(th_f), np.sin(th_f)]) + p.w * np.array(
        [np.sin(th_f), -np.cos(th_f)])


def r_ph(th_c, l_c, p):
    return np.array([p.R, 0.0]) + (l_c - p.R) * np.array([np.cos(th_c), np.sin(th_c)])  # eq 61


def t_hip(th_c, th_f, om_c, om_f, p):
    return p.K_hip * (th_f - th_c - np.pi) + p.d_hip * (om_f - om_c)  # eq 57 (errata)


def f_leg(th_c, l_c, ld_c, p):
    return p.K_leg * (1.0 + p.l_theta * th_c - l_c) - p.d_leg * ld_c  # eqs 31, 16


def flight_inertia(th_c, th_f, p):
    rc, rf = r_hc(th_c, p), r_hf(th_f, p)
    i_h = p.m * (p.r_gyr**2 + (1.0 - p.m) * rc @ rc)  # eq 54
    i_x = -p.m**2 * rc @ rf  # eq 55
    return np.array([[i_h, i_x], [i_x, i_h]])


def flight_accelerations(x, p):
    """Eqs 62–63: flight state (x_H, y_H, θ_C, θ_F, ẋ_H, ẏ_H, Ω_C, Ω_F) → (ẍ_H, ÿ_H, Ω̇_C, Ω̇_F).

    Eq 63 gives the leg angular accelerations; eq 62 (V̇_CM = g) with the mass centre
    r_CM = r_H + m (r_HC + r_HF) (eq 45) and eq 48's rigid-rotation kinematics then gives the
    hip acceleration: a_H = g − m Σ_legs (Ω̇ × r − Ω² r).
    """
    th_c, th_f, om_c, om_f = x[2], x[3], x[6], x[7]
    rc, rf = r_hc(th_c, p), r_hf(th_f, p)
    m = p.m
    A = flight_inertia(th_c, th_f, p)
    cor = np.array([m**2 * cross(rc, rf) * om_f**2, m**2 * cross(rf, rc) * om_c**2])
    th = t_hip(th_c, th_f, om_c, om_f, p)
    dom = np.linalg.solve(A, np.array([th, -th]) - cor)
    a_h = g_vec(p) - m * (omega_cross(dom[0], rc) - om_c**2 * rc
                          + omega_cross(dom[1], rf) - om_f**2 * rf)
    return np.concatenate([a_h, dom])


def stance_matrices(x, p):
    """Eq 80 pieces for the stance state (y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C)."""
    th_c, th_f, l_c = x[1], x[2], x[3]
    om_c, om_f, ld = x[5], x[6], x[7]
    m = p.m
    rc, rf, rp = r_hc(th_c, p), r_hf(th_f, p), r_ph(th_c, l_c, p)
    xc = np.array([np.cos(th_c), np.sin(th_c)])  # eq 68
    yc = np.array([-np.sin(th_c), np.cos(th_c)])
    xh, yh = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    a = rp + m * rc
    i_c = m * (p.r_gyr**2 + (rp + rc) @ (rp + rc)) + (1.0 - m) * rp @ rp  # eq 75
    i_f = m * (p.r_gyr**2 + rf @ rf)  # eq 76
    i_fc = m * rf @ rp  # eq 77
    i_lc = -(a @ yc)  # eq 78
    i_lf = -m * rf @ yc  # eq 79
    A = np.array([[i_c, i_fc, i_lc], [i_fc, i_f, i_lf], [i_lc, i_lf, 1.0]])
    C = np.array([
        [-p.R * a @ yh, m * cross(rf, rp)],
        [-m * (cross(rf, rp) + p.R * rf @ yh), 0.0],
        [-(a @ xc) + p.R * np.cos(th_c), -m * rf @ xc],
    ])
    g = g_vec(p)
    th = t_hip(th_c, th_f, om_c, om_f, p)
    rhs = (np.array([-(a @ xc), -m * rf @ xc, 0.0]) * 2.0 * ld * om_c
           + np.array([cross(a, g), m * cross(rf, g), xc @ g])
           + np.array([th + p.T_T, -th, f_leg(th_c, l_c, ld, p)]))
    return A, C, rhs, dict(a=a, rc=rc, rf=rf, rp=rp, xc=xc, yc=yc)


def stance_accelerations(x, p):
    """Eq 80 (no slip): → (ÿ_c, Ω̇_C, Ω̇_F, l̈_C) with ÿ_c = R Ω̇_C (rolling, eq 66)."""
    om_c, om_f = x[5], x[6]
    A, C, rhs, _ = stance_matrices(x, p)
    u = np.linalg.solve(A, rhs - C @ np.array([om_c**2, om_f**2]))
    return np.concatenate([[p.R * u[0]], u])


def stance_contact_force(x, p):
    """F_c = V̇_CM − g (eq 41) with V̇_CM from the no-slip kinematics (eq 70)."""
    om_c, om_f, ld = x[5], x[6], x[7]
    acc = stance_accelerations(x, p)
    dom_c, dom_f, ldd = acc[1], acc[2], acc[3]
    _, _, _, v = stance_matrices(x, p)
    a, rf, xc, yc = v["a"], v["rf"], v["xc"], v["yc"]
    xh = np.array([1.0, 0.0])
    vdot = (xc * ldd + yc * 2.0 * ld * om_c + omega_cross(dom_c, a) + omega_cross(dom_f, p.m * rf)
            - (a - p.R * xh) * om_c**2 - p.m * rf * om_f**2)  # eq 70
    return vdot - g_vec(p)


def stance_cm_velocity(th_c, th_f, l_c, om_c, om_f, ld, p):
    """Eq 69: V_CM = x̂_C l̇_C + Ω_C × (r_PH + m r_HC) + Ω_F × m r_HF."""
    rc, rf, rp = r_hc(th_c, p), r_hf(th_f, p), r_ph(th_c, l_c, p)
    xc = np.array([np.cos(th_c), np.sin(th_c)])
    return xc * ld + omega_cross(om_c, rp + p.m * rc) + omega_cross(om_f, p.m * rf)


def flight_cm_velocity(x, p):
    """V_CM in flight from the hip velocity (differentiated eq 45)."""
    rc, rf = r_hc(x[2], p), r_hf(x[3], p)
    return x[4:6] + p.m * (omega_cross(x[6], rc) + omega_cross(x[7], rf))


def landing_velocities(th_c, th_f, om_c_minus, om_f_minus, v_cm_minus, p):
    """Eq 90: post-impact (Ω_C⁺, Ω_F⁺, l̇_C⁺) of the new stance leg landing at l_C = l_zf.

    ``th_c``/``th_f`` and the pre-impact rates are already in the new roles (C = landing leg).
    """
    l_c = 1.0 + p.l_theta * th_c
    x = np.array([0.0, th_c, th_f, l_c, 0.0, 0.0, 0.0, 0.0])
    A, _, _, v = stance_matrices(x, p)
    a, rf, xc = v["a"], v["rf"], v["xc"]
    ih = flight_inertia(th_c, th_f, p)
    rhs = np.concatenate([ih @ np.array([om_c_minus, om_f_minus]), [0.0]]) + np.array(
        [cross(a, v_cm_minus), p.m * cross(rf, v_cm_minus), xc @ v_cm_minus])
    return np.linalg.solve(A, rhs)


# ------------------------------------------------------------------ energy (first principles)
def body_positions_velocities_flight(x, p):
    """Positions and velocities of (hip mass, stance-leg centre, swing-leg centre)."""
    rh, vh = x[0:2], x[4:6]
    rc, rf = r_hc(x[2], p), r_hf(x[3], p)
    pos = [rh, rh + rc, rh + rf]
    vel = [vh, vh + omega_cross(x[6], rc), vh + omega_cross(x[7], rf)]
    return pos, vel


def flight_energy(x, p):
    """½Σ m v² + ½ Σ I Ω² − Σ m r·g + ½ K_hip δ² (origin of the flight chart)."""
    pos, vel = body_positions_velocities_flight(x, p)
    masses = [p.m_T, p.m, p.m]
    g = g_vec(p)
    ke = sum(0.5 * mi * v @ v for mi, v in zip(masses, vel))
    ke += 0.5 * p.m * p.r_gyr**2 * (x[6] ** 2 + x[7] ** 2)
    pe = -sum(mi * r @ g for mi, r in zip(masses, pos))
    pe += 0.5 * p.K_hip * (x[3] - x[2] - np.pi) ** 2
    return ke + pe


def stance_to_flight_state(xs, p):
    """Stance chart → flight chart: r_H = (R, y_c) + (l_C − R) x̂_C and its derivative."""
    y_c, th, th_f, l = xs[0], xs[1], xs[2], xs[3]
    yd, om, om_f, ld = xs[4], xs[5], xs[6], xs[7]
    arm = l - p.R
    rh = np.array([p.R + arm * np.cos(th), y_c + arm * np.sin(th)])
    vh = np.array([-arm * np.sin(th) * om + ld * np.cos(th), yd + arm * np.cos(th) * om + ld * np.sin(th)])
    return np.array([rh[0], rh[1], th, th_f, vh[0], vh[1], om, om_f])


def stance_energy(xs, p):
    spring = 0.5 * p.K_leg * (xs[3] - (1.0 + p.l_theta * xs[1])) ** 2
    return flight_energy(stance_to_flight_state(xs, p), p) + spring


def kinetic_energy(x, p):
    """Kinetic energy of a flight-chart state (independent of the position)."""
    _, vel = body_positions_velocities_flight(x, p)
    ke = sum(0.5 * mi * v @ v for mi, v in zip([p.m_T, p.m, p.m], vel))
    return ke + 0.5 * p.m * p.r_gyr**2 * (x[6] ** 2 + x[7] ** 2)
