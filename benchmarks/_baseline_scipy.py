"""Baseline a Python user would write: SciPy ``solve_ivp`` + events, finite differences, Newton.

Written independently of :mod:`jaxgait` from McGeer 1989 appendix A–C, F (eqs 57–63, 80, 88–90,
with the seeds-README errata: hip spring on the scissor angle ``θ_F − θ_C − π``; ``w`` belongs
to each physical leg).  The equations of motion are derived here by the projected
Newton–Euler method: for body ``i`` with position ``p_i(u)``, ``J_i = ∂p_i/∂u`` and the bias
``h_i = J̇_i u̇`` written out by hand,

    (Σ m_i J_iᵀJ_i + I Σ J_θᵀJ_θ) ü = Σ J_iᵀ m_i (g − h_i) + Q_torques + Q_leg.

Flight: ``u = (x_H, y_H, θ_C, θ_F)`` (eqs 62–63).  Stance, zero slip: with rolling the contact
coordinate is holonomic, ``y_c = R θ_C + const``, so the independent coordinates are
``u = (θ_C, θ_F, l_C)`` and the hip is at ``(R + (l_C − R) cos θ_C, R θ_C + (l_C − R) sin θ_C)``
(eqs 61, 80).  The landing (eqs 88–90) conserves the generalised momentum of the stance
coordinates (the contact point does not move under them, and the spring takes no impulse):
``(ΦᵀMΦ) u̇⁺ = ΦᵀM q̇⁻`` with ``Φ = ∂(x_H, y_H, θ_C, θ_F)/∂(θ_C, θ_F, l_C)``.

Two right-hand sides: :func:`flight_rhs`/:func:`stance_rhs` in NumPy, and jitted JAX versions
of the library's closed forms (``rhs="jax"``) for comparison.  The stride, a forward-difference
Jacobian and a Newton solve on ``z = (θ_F, Ω_C, Ω_F, l̇_C, γ)`` with θ_C pinned complete the
baseline.  Everything is plain Python, one parameter set at a time.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import solve_ivp


@dataclasses.dataclass
class Biped:
    """Table 1 parameters (dimensionless) — the subset the default passive model needs."""

    R: float = 0.0
    r_gyr: float = 1.0 / 3.0
    c: float = 0.7
    w: float = 0.0
    m_T: float = 0.8
    K_leg: float = 20.0
    K_hip: float = 0.2
    d_leg: float = 0.0
    d_hip: float = 0.0
    l_theta: float = 0.0
    T_T: float = 0.0
    gamma: float = 0.0

    @property
    def m_leg(self):
        return 0.5 * (1.0 - self.m_T)

    @property
    def inertia(self):
        return self.m_leg * self.r_gyr**2

    def g(self):
        return np.array([-math.cos(self.gamma), math.sin(self.gamma)])  # eq 58

    def replace(self, **kw):
        return dataclasses.replace(self, **kw)


def _rot(v):
    return np.array([-v[1], v[0]])


def r_hc(th, b: Biped):
    """Eq 59: hip → stance-leg mass centre."""
    return (1.0 - b.c) * np.array([-math.cos(th), -math.sin(th)]) + b.w * np.array(
        [-math.sin(th), math.cos(th)])


def r_hf(th, b: Biped):
    """Eq 60 with w per physical leg (sign opposite to the printed one)."""
    return (1.0 - b.c) * np.array([math.cos(th), math.sin(th)]) - b.w * np.array(
        [-math.sin(th), math.cos(th)])


def l_free(th_c, b):
    return 1.0 + b.l_theta * th_c  # eq 16


def t_hip(th_c, th_f, om_c, om_f, b):
    return b.K_hip * (th_f - th_c - math.pi) + b.d_hip * (om_f - om_c)  # eq 57 (erratum)


def _assemble(JH, hH, th_c, th_f, om_c, om_f, col_c, col_f, n, b: Biped):
    """Mass matrix and right-hand side from the bodies (hip, leg C, leg F)."""
    rc, rf = r_hc(th_c, b), r_hf(th_f, b)
    JC = JH.copy()
    JC[:, col_c] += _rot(rc)
    JF = JH.copy()
    JF[:, col_f] += _rot(rf)
    hC = hH - rc * om_c**2
    hF = hH - rf * om_f**2
    g = b.g()
    m = b.m_leg
    M = b.m_T * JH.T @ JH + m * (JC.T @ JC + JF.T @ JF)
    M[col_c, col_c] += b.inertia
    M[col_f, col_f] += b.inertia
    f = b.m_T * JH.T @ (g - hH) + m * (JC.T @ (g - hC) + JF.T @ (g - hF))
    th = t_hip(th_c, th_f, om_c, om_f, b)
    f[col_c] += th
    f[col_f] -= th
    return M, f


def flight_rhs(t, y, b: Biped):
    """Eqs 62–63: y = (x_H, y_H, θ_C, θ_F, ẋ_H, ẏ_H, Ω_C, Ω_F)."""
    JH = np.zeros((2, 4))
    JH[0, 0] = JH[1, 1] = 1.0
    M, f = _assemble(JH, np.zeros(2), y[2], y[3], y[6], y[7], 2, 3, 4, b)
    return np.concatenate([y[4:], np.linalg.solve(M, f)])


def _stance_hip(th, l, om, ld, b):
    a = l - b.R
    c, s = math.cos(th), math.sin(th)
    JH = np.array([[-a * s, 0.0, c], [b.R + a * c, 0.0, s]])
    hH = np.array([-2.0 * ld * om * s - a * c * om**2, 2.0 * ld * om * c - a * s * om**2])
    return JH, hH


def leg_force(th_c, l, ld, b):
    return b.K_leg * (l_free(th_c, b) - l) - b.d_leg * ld  # eq 31


def stance_rhs(t, y, b: Biped):
    """Eq 80 (zero slip): y = (θ_C, θ_F, l_C, Ω_C, Ω_F, l̇_C)."""
    th_c, th_f, l, om_c, om_f, ld = y
    JH, hH = _stance_hip(th_c, l, om_c, ld, b)
    M, f = _assemble(JH, hH, th_c, th_f, om_c, om_f, 0, 1, 3, b)
    f[0] += b.T_T
    f[2] += leg_force(th_c, l, ld, b)
    return np.concatenate([y[3:], np.linalg.solve(M, f)])


def flight_mass(q, b):
    JH = np.zeros((2, 4))
    JH[0, 0] = JH[1, 1] = 1.0
    M, _ = _assemble(JH, np.zeros(2), q[2], q[3], 0.0, 0.0, 2, 3, 4, b)
    return M


# ------------------------------------------------------------------ guards (Table 7)
def swing_height(t, y, b):
    """Flight → stance: lowest point of the swing foot at its landing length."""
    l_land = l_free(y[3] - math.pi, b)
    return y[0] + (l_land - b.R) * math.cos(y[3]) - b.R


def hip_down(t, y, b):
    return y[0]


def takeoff(t, y, b):
    """Stance → flight: F_leg falls through zero."""
    return leg_force(y[0], y[2], y[5], b)


def stance_hip_height(t, y, b):
    return b.R + (y[2] - b.R) * math.cos(y[0])


for _ev in (swing_height, hip_down, takeoff, stance_hip_height):
    _ev.terminal = True
    _ev.direction = -1


# ------------------------------------------------------------------ jitted JAX right-hand sides
_JAX_RHS = {}


def _jax_rhs():
    """The library's closed-form vector fields under ``jax.jit``, wrapped for solve_ivp."""
    if _JAX_RHS:
        return _JAX_RHS
    import jax
    import jax.numpy as jnp

    from jaxgait.running import RunningParams
    from jaxgait.running import dynamics as dyn

    fl = jax.jit(dyn.flight_vector_field)
    st8 = jax.jit(dyn.stance_vector_field)

    def params(b):
        key = (b.R, b.r_gyr, b.c, b.w, b.m_T, b.K_leg, b.K_hip, b.d_leg, b.d_hip, b.l_theta,
               b.T_T, b.gamma)
        p = _JAX_RHS.get(("p", key))
        if p is None:
            p = RunningParams.create(R=b.R, r_gyr=b.r_gyr, c=b.c, w=b.w, m_T=b.m_T,
                                     K_leg=b.K_leg, K_hip=b.K_hip, d_leg=b.d_leg,
                                     d_hip=b.d_hip, l_theta=b.l_theta, T_T=b.T_T, gamma=b.gamma)
            if len(_JAX_RHS) > 64:
                for k in [k for k in _JAX_RHS if isinstance(k, tuple)]:
                    del _JAX_RHS[k]
            _JAX_RHS[("p", key)] = p
        return p

    def flight(t, y, b):
        return np.asarray(fl(jnp.asarray(y), params(b)))

    def stance(t, y, b):
        # library stance state (y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C); y_c does not enter
        y8 = np.array([0.0, y[0], y[1], y[2], b.R * y[3], y[3], y[4], y[5]])
        d = np.asarray(st8(jnp.asarray(y8), params(b)))
        return np.array([d[1], d[2], d[3], d[5], d[6], d[7]])

    _JAX_RHS.update(flight=flight, stance=stance)
    return _JAX_RHS


# ------------------------------------------------------------------ stride
@dataclasses.dataclass
class Counter:
    strides: int = 0
    rhs_evals: int = 0


COUNTER = Counter()


def stride(x, b: Biped, *, method="DOP853", rtol=1e-11, atol=1e-11, rhs="numpy",
           full=False):
    """Take-off state ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)`` → next take-off state (eq 1).

    Returns the next state (NaN if a phase failed), or with ``full`` a dict with the flight and
    stance times too.
    """
    if rhs == "numpy":
        f_fl, f_st = flight_rhs, stance_rhs
    else:
        j = _jax_rhs()
        f_fl, f_st = j["flight"], j["stance"]
    th_c, th_f, om_c, om_f, ld = x
    # take-off: F_leg = 0 fixes l_C (eq 31); hip from eq 61 with y_c = R θ_C
    l = l_free(th_c, b) - b.d_leg * ld / b.K_leg
    JH, _ = _stance_hip(th_c, l, om_c, ld, b)
    r_h = np.array([b.R + (l - b.R) * math.cos(th_c), b.R * th_c + (l - b.R) * math.sin(th_c)])
    v_h = JH @ np.array([om_c, om_f, ld])
    y0 = np.concatenate([r_h, [th_c, th_f], v_h, [om_c, om_f]])
    fl = solve_ivp(f_fl, (0.0, 6.0), y0, method=method, rtol=rtol, atol=atol,
                   events=(swing_height, hip_down), args=(b,))
    COUNTER.rhs_evals += fl.nfev
    nan = np.full(5, np.nan)
    if fl.status != 1 or len(fl.t_events[0]) == 0:
        return {"state": nan} if full else nan
    tau_b = fl.t_events[0][0]
    yf = fl.y_events[0][0]
    # landing: relabel (new C = old F), then eq 90 as momentum conservation on (θ_C, θ_F, l_C)
    q = np.array([yf[0], yf[1], yf[3] - math.pi, yf[2] + math.pi])
    qd = np.array([yf[4], yf[5], yf[7], yf[6]])
    thc, thf = q[2], q[3]
    l = l_free(thc, b)
    JH, _ = _stance_hip(thc, l, 0.0, 0.0, b)
    phi = np.zeros((4, 3))
    phi[:2] = JH
    phi[2, 0] = phi[3, 1] = 1.0
    Mf = flight_mass(q, b)
    u_plus = np.linalg.solve(phi.T @ Mf @ phi, phi.T @ Mf @ qd)
    ys0 = np.array([thc, thf, l, *u_plus])
    st = solve_ivp(f_st, (0.0, 4.0), ys0, method=method, rtol=rtol, atol=atol,
                   events=(takeoff, stance_hip_height), args=(b,))
    COUNTER.rhs_evals += st.nfev
    COUNTER.strides += 1
    if st.status != 1 or len(st.t_events[0]) == 0:
        return {"state": nan} if full else nan
    ys = st.y_events[0][0]
    nxt = np.array([ys[0], ys[1], ys[3], ys[4], ys[5]])
    if full:
        return {"state": nxt, "tau_b": tau_b, "tau_c": st.t_events[0][0],
                "nfev": fl.nfev + st.nfev}
    return nxt


def fd_jacobian(fun, z, h=1e-6):
    """Forward differences: ``len(z) + 1`` evaluations."""
    f0 = fun(z)
    J = np.empty((f0.size, z.size))
    for k in range(z.size):
        zk = z.copy()
        step = h * max(1.0, abs(z[k]))
        zk[k] += step
        J[:, k] = (fun(zk) - f0) / step
    return f0, J


def find_cycle(theta_ct, b: Biped, guess, gamma=0.0, *, tol=1e-9, max_iter=25, max_halvings=6,
               h=1e-6, **stride_kw):
    """Newton on ``S(x; γ) − x = 0`` in ``z = (θ_F, Ω_C, Ω_F, l̇_C, γ)`` with θ_C pinned, FD
    Jacobian (6 strides), the step halved while the trial stride fails or the residual does
    not fall (as the library does); then ∇S (5×5, FD) and its eigenvalues.  Returns a dict."""

    def resid(z):
        x = np.concatenate([[theta_ct], z[:4]])
        return stride(x, b.replace(gamma=z[4]), **stride_kw) - x

    z = np.concatenate([np.asarray(guess, float)[1:5], [gamma]])
    it, ok = 0, False
    r, J = fd_jacobian(resid, z, h)
    for it in range(1, max_iter + 1):
        if not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
            break
        if np.max(np.abs(r)) < tol:
            ok = True
            break
        try:
            dz = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            break
        # damped step: halve while the stride fails or the residual does not decrease
        lam, norm0 = 1.0, np.max(np.abs(r))
        for _ in range(max_halvings + 1):
            r_try = resid(z + lam * dz)
            if np.all(np.isfinite(r_try)) and np.max(np.abs(r_try)) < norm0:
                break
            lam *= 0.5
        else:
            break
        z = z + lam * dz
        r, J = fd_jacobian(resid, z, h)
    x = np.concatenate([[theta_ct], z[:4]])
    bg = b.replace(gamma=z[4])
    jac = np.full((5, 5), np.nan)
    eig = np.full(5, np.nan + 0j)
    if ok:
        _, jac = fd_jacobian(lambda v: stride(v, bg, **stride_kw), x, h)
        if np.all(np.isfinite(jac)):
            eig = np.linalg.eigvals(jac)
    return {"state": x, "gamma": z[4], "converged": ok, "iterations": it,
            "residual": float(np.max(np.abs(r))), "jacobian": jac, "eigenvalues": eig}
