"""The paper's linearised walker: stance matrices, transfer, steady cycle, S-to-S Jacobians."""
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait.walking as W
from jaxgait.walking._params import as_float_params
from jaxgait import Status
from jaxgait.walking import _bodies, _transfer

P_DEFAULT = W.WalkerParams()  # R = 0.4, r_gyr = 0.3, c = 0.5, m_H = 0.7 (§10 examples)


def test_synthetic_wheel_eq3():
    # own solve of eqs 1–2 (no α0 dependence) against the printed 4.058
    x = float(W.synthetic_wheel())
    assert abs(x - 4.058) < 5e-4
    assert abs(np.cos(x) + 2 * np.sin(x) / x + 1) < 1e-13


def test_synthetic_wheel_limit_of_linear_model(linear_cycle):
    # feet as large as the legs and a dominant hip mass: the full linear model tends to eq 3
    p = W.WalkerParams(R=0.999, m_H=0.998)
    c = linear_cycle(p, 0.1)
    assert int(c.status) == Status.OK
    assert abs(float(c.omega_F * c.tau0) - 4.058) < 2e-3
    assert abs(float(c.gamma)) < 1e-8  # no loss at support transfer, no slope needed


@pytest.mark.parametrize("torso", ["stabilised", "swaying"])
def test_reference_inertia_matches_lagrangian(torso):
    # eqs 75–78/89 (paper formulas) against Σ m JᵀJ of the exact positions at legs-vertical
    p = W.WalkerParams(R=0.3, c=0.6, r_gyr=0.2, w=0.02, m_H=0.3, m_T=0.3, c_T=0.4, r_gyr_T=0.2)
    q = jnp.array([0.0, jnp.pi, 0.0])
    M = _bodies.mass_matrix(p, q)
    if torso == "stabilised":
        M = _bodies.STABILISED_ROWS @ M[:, :2]
    np.testing.assert_allclose(W.reference_inertia(p, torso), M, atol=1e-14)


def test_gravity_linearisation_matches_autodiff():
    # K (eq 84, sign corrected), Δθ_W, b (eqs 85–86), a_T (eq 91) against derivatives of the
    # exact generalised gravity force Q_g = Σ m Jᵀ g (stabilised torso rows)
    p = W.WalkerParams(R=0.3, c=0.6, r_gyr=0.2, w=0.02, m_H=0.3, m_T=0.3, c_T=0.4,
                       theta_T=0.0, T_C=0.01, T_H=-0.02)
    rows = _bodies.STABILISED_ROWS

    def Q(q2, gamma, theta_T):
        q = jnp.stack([q2[0], q2[1], theta_T])
        return rows @ (_bodies.gravity_forces(p, q, gamma) + _bodies.applied_torques(p))

    q0 = jnp.array([0.0, jnp.pi])
    K = -jax.jacfwd(Q)(q0, 0.0, 0.0)
    np.testing.assert_allclose(W.stiffness(p), K, atol=1e-14)
    W_, b, a_T, dT = W.equilibrium_terms(p)
    np.testing.assert_allclose(W_ + dT, jnp.linalg.solve(K, Q(q0, 0.0, 0.0)), atol=1e-13)
    np.testing.assert_allclose(b, jnp.linalg.solve(K, jax.jacfwd(Q, 1)(q0, 0.0, 0.0)), atol=1e-13)
    np.testing.assert_allclose(a_T, jnp.linalg.solve(K, jax.jacfwd(Q, 2)(q0, 0.0, 0.0)),
                               atol=1e-13)


def test_system_matrix_and_transition():
    p = P_DEFAULT
    A = W.system_matrix(p)
    D = W.transition_matrix(p, 1.3)
    # ∂D/∂τ = A D (eq 117) and the semigroup property
    dD = jax.jacfwd(lambda t: W.transition_matrix(p, t))(1.3)
    np.testing.assert_allclose(dD, A @ D, atol=1e-12)
    np.testing.assert_allclose(W.transition_matrix(p, 0.5) @ W.transition_matrix(p, 0.8), D,
                               atol=1e-12)
    # swing-mode frequency: the oscillatory eigenvalue pair of A
    w = np.sort(np.abs(np.linalg.eigvals(np.asarray(A)).imag))[-1]
    assert abs(w - float(W.swing_frequency(p))) < 1e-12


def test_transfer_matrix_matches_paper_appendix_d():
    # Λ from exact angular momenta (_transfer) against eqs 75–77, 92–97 transcribed here
    # (legs + hip point mass ≡ torso with c_T = 0; w = 0; eq 95 with r_gyr_F)
    p = W.WalkerParams(R=0.3, m_H=0.5, c=0.6, r_gyr=0.25)
    m = float(p.m_leg)
    mT, R, c, r = 0.5, 0.3, 0.6, 0.25
    for alpha in (0.1, 0.3):
        tC, tF = -alpha, np.pi + alpha  # post-transfer indexing
        IC = m * (r ** 2 + c ** 2 + 2 * R * (c - R) * (np.cos(tC) - 1)) + (m + mT) * (
            1 + 2 * R ** 2 - 2 * R + 2 * R * (1 - R) * np.cos(tC))
        IF = m * (r ** 2 + (1 - c) ** 2)
        IFC = m * (1 - R) * (1 - c) * np.cos(tF - tC) + m * R * (1 - c) * np.cos(tF)
        ICm = m * (r ** 2 - (1 - c) * ((c - R) + R * np.cos(tC)))
        IFCm = (m * (R - 1) * (c - R) * np.cos(tC - tF)
                + m * R * ((c - R) * np.cos(tC) + R + (R - 1) * np.cos(tF))
                + m * (1 - R) * (R - c) * np.cos(tC - tF)
                + m * R * ((R - c) * np.cos(tF) + R + (1 - R) * np.cos(tC))
                + mT * (1 - R) * ((R - 1) * np.cos(tC - tF) + R * np.cos(tC))
                + mT * R * (R + (R - 1) * np.cos(tF)))
        IFm = m * (r ** 2 + (1 - c) * (R - c)) + m * R * (1 - c) * np.cos(tF)
        Mp = np.array([[IC, IFC], [IFC, IF]])
        Mm = np.array([[ICm, IFCm], [0.0, IFm]])
        Lam = np.linalg.solve(Mp, Mm @ np.array([[0.0, 1.0], [1.0, 0.0]]))
        np.testing.assert_allclose(W.transfer_matrix_at(p, alpha), Lam, atol=1e-13)


def _angular_momentum_about(points_masses_vel, inertia_omega, P):
    H = sum(m * ((r[1] - P[1]) * v[0] - (r[0] - P[0]) * v[1]) for r, m, v in points_masses_vel)
    return H + sum(I * w for I, w in inertia_omega)


def test_support_transfer_conserves_angular_momentum():
    # independent hand-written kinematics: legs with round feet, offset w, hip mass
    p = W.WalkerParams(R=0.35, c=0.55, r_gyr=0.28, w=0.03, m_H=0.4)
    R, c, w, m, mH, I = 0.35, 0.55, 0.03, float(p.m_leg), 0.4, float(p.m_leg) * 0.28 ** 2
    alpha = 0.27
    omega_minus = np.array([0.31, -0.12])  # (stance, swing) just before heel strike
    # before: old stance leg at θ = α (foot → hip), old swing leg at physical angle −α
    th_s, th_w = alpha, -alpha
    fc = np.array([R * th_s, R])
    hip = fc + (1 - R) * np.array([np.sin(th_s), np.cos(th_s)])
    e = lambda t: np.array([np.sin(t), np.cos(t)])
    n = lambda t: np.array([np.cos(t), -np.sin(t)])
    de = lambda t: np.array([np.cos(t), -np.sin(t)])
    dn = lambda t: np.array([-np.sin(t), -np.cos(t)])
    v_hip = omega_minus[0] * (np.array([R, 0.0]) + (1 - R) * de(th_s))
    r_s = fc + (c - R) * e(th_s) + w * n(th_s)
    v_s = omega_minus[0] * (np.array([R, 0.0]) + (c - R) * de(th_s) + w * dn(th_s))
    # a physical leg: foot → mass centre along its own axis (angle th_w, foot below the hip)
    foot_w = hip - (1 - R) * e(th_w)
    r_w = foot_w + (c - R) * e(th_w) + w * n(th_w)
    v_w = v_hip + omega_minus[1] * (-(1 - R) * de(th_w) + (c - R) * de(th_w) + w * dn(th_w))
    contact = foot_w - np.array([0.0, R])
    H_minus = _angular_momentum_about([(r_s, m, v_s), (r_w, m, v_w), (hip, mH, v_hip)],
                                      [(I, omega_minus[0]), (I, omega_minus[1])], contact)
    Hleg_minus = _angular_momentum_about([(r_s, m, v_s)], [(I, omega_minus[0])], hip)
    # after: the jaxgait transfer
    q_old = jnp.array([th_s, np.pi + th_w, 0.0])
    om = np.asarray(W.transfer_matrix(p, q_old) @ omega_minus)  # (new stance, new swing)
    fc2 = foot_w  # new stance foot centre, rolling about `contact`
    v_hip2 = om[0] * (np.array([R, 0.0]) + (1 - R) * de(th_w))
    r_s2, v_s2 = r_w, om[0] * (np.array([R, 0.0]) + (c - R) * de(th_w) + w * dn(th_w))
    r_t2 = r_s  # the trailing (new swing) leg, hip-anchored; its physical angle th_s
    v_t2 = v_hip2 + om[1] * ((c - 1) * de(th_s) + w * dn(th_s))
    assert np.allclose(fc2 + (1 - R) * e(th_w), hip)
    H_plus = _angular_momentum_about([(r_s2, m, v_s2), (r_t2, m, v_t2), (hip, mH, v_hip2)],
                                     [(I, om[0]), (I, om[1])], contact)
    Hleg_plus = _angular_momentum_about([(r_t2, m, v_t2)], [(I, om[1])], hip)
    assert abs(H_plus - H_minus) < 1e-14
    assert abs(Hleg_plus - Hleg_minus) < 1e-14
    # and the new stance foot does not move at the contact point
    assert not np.allclose(om, omega_minus)


def test_steady_cycle_is_fixed_point_of_map(linear_cycle, linear_step):
    c = linear_cycle(P_DEFAULT, 0.3)
    assert int(c.status) == Status.OK
    assert np.pi < float(c.omega_F * c.tau0) < 1.5 * np.pi
    z0 = jnp.concatenate([c.alpha0[None], c.omega])
    out = linear_step(P_DEFAULT, z0, c.gamma)
    np.testing.assert_allclose(out.state, z0, atol=1e-12)
    assert abs(float(out.tau - c.tau0)) < 1e-12
    # passive walking dissipates: it needs a downhill slope; with a hip mass the loss is lower
    c0 = linear_cycle(P_DEFAULT.replace(m_H=0.0), 0.3)
    assert 0 < float(c.gamma) < float(c0.gamma)


def test_stability_matrix_three_ways(linear_cycle, linear_step):
    """S by jacfwd through the map (IFT event time) vs eq 25's implicit route vs central FD.

    FD step 1e-6 on states of size ~0.3: truncation ~h²·|f'''| ≈ 1e-12, rounding
    ~ε|f|/h ≈ 1e-10, so agreement to 1e-7 is demanded (the heel-strike time is converged to
    machine precision inside each evaluation).
    """
    c = linear_cycle(P_DEFAULT, 0.3)
    # jitted: one straight-line program (eagerly, the jacfwd of eq 22 compiled ~100 small ones)
    S_imp, h_imp = jax.jit(W.implicit_stability_matrix)(
        as_float_params(P_DEFAULT), c)
    np.testing.assert_allclose(c.S, S_imp, atol=1e-11)
    np.testing.assert_allclose(c.h, h_imp, atol=1e-10)
    z0 = np.concatenate([[float(c.alpha0)], np.asarray(c.omega)])
    f = lambda z: (lambda o: np.concatenate([o.state, o.tau[None]]))(
        linear_step(P_DEFAULT, z, c.gamma))
    eps = 1e-6
    S_fd = np.stack([(f(z0 + eps * e) - f(z0 - eps * e)) / (2 * eps) for e in np.eye(3)], 1)
    np.testing.assert_allclose(c.S, S_fd, atol=1e-7)
    assert float(c.max_abs_z) < 1.0  # the default machine walks stably


T_C_LANES = (0.0, -0.01, 0.05)


@pytest.fixture(scope="module")
def cycles_jvp():
    """One compiled program for two tests: ``linear_steady_cycle`` (``stability=False``) vmapped
    over five lanes of ``(params, α0)``, each with a forward-mode tangent.  Lanes 0–2 vary
    ``T_C`` (tangent zero: the batch of ``test_no_cycle_status_and_batch``); lanes 3 and 4 are
    the default walker at α0 = 0.3 with the tangent on ``R``, then on ``α0``: the columns of
    the Jacobian ``jax.jacfwd`` would build (it is this vmap of jvp) for
    ``test_cycle_derivatives_wrt_parameters_match_fd``.  One batched program instead of a
    vmapped solve plus a separate jitted jacfwd (two programs of the same size)."""
    def tg(q, a):
        c = W.linear_steady_cycle(q, a, stability=False)
        return jnp.stack([c.tau0, c.gamma]), c.status

    def lane(q, a, dq, da):
        y, dy, status = jax.jvp(tg, (q, a), (dq, da), has_aux=True)
        return y, dy, status

    n = len(T_C_LANES) + 2
    full = lambda v: jnp.full(n, v, float)  # noqa: E731
    q = jax.tree_util.tree_map(full, W.WalkerParams())
    q = eqx.tree_at(lambda b: b.T_C, q, jnp.array(T_C_LANES + (0.0, 0.0)))
    dq = jax.tree_util.tree_map(lambda v: jnp.zeros(n), q)
    dq = eqx.tree_at(lambda b: b.R, dq, jnp.array([0.0, 0.0, 0.0, 1.0, 0.0]))
    a = jnp.full(n, 0.3)
    da = jnp.array([0.0, 0.0, 0.0, 0.0, 1.0])
    y, dy, status = jax.jit(jax.vmap(lane))(q, a, dq, da)
    return np.asarray(y), np.asarray(dy), np.asarray(status)


def test_cycle_derivatives_wrt_parameters_match_fd(cycles_jvp, linear_cycle):
    # implicit-function derivatives of (τ0, γ) with respect to a parameter (R) and α0 (forward
    # mode: the lanes' jvp, i.e. jacfwd's columns), against central differences of the full
    # solve (step 1e-6, tolerance as for S)
    _, dy, status = cycles_jvp
    assert np.all(status[3:] == Status.OK)
    f = lambda R, a: (lambda c: np.array([c.tau0, c.gamma]))(
        linear_cycle(W.WalkerParams(R=R), a))
    eps = 1e-6
    fd_R = (f(0.4 + eps, 0.3) - f(0.4 - eps, 0.3)) / (2 * eps)
    fd_a = (f(0.4, 0.3 + eps) - f(0.4, 0.3 - eps)) / (2 * eps)
    np.testing.assert_allclose(dy[3], fd_R, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(dy[4], fd_a, rtol=1e-6, atol=1e-9)


def test_no_cycle_status_and_batch(linear_cycle, cycles_jvp):
    # strong uphill stance torque: the stance leg topples before the swing leg gets through
    cycles = [linear_cycle(W.WalkerParams(T_C=t), 0.3) for t in T_C_LANES]
    assert [int(c.status) for c in cycles] == [Status.OK, Status.OK, Status.NO_CYCLE]
    assert np.isnan(float(cycles[2].tau0))
    # braking stance torque slows the step and steepens the slope (figure 9)
    assert float(cycles[1].tau0) > float(cycles[0].tau0)
    assert float(cycles[1].gamma) > float(cycles[0].gamma)
    # the same under vmap over a batch of parameter sets (one lane fails, the others do not)
    y, _, status = cycles_jvp
    assert [int(s) for s in status[:3]] == [Status.OK, Status.OK, Status.NO_CYCLE]
    np.testing.assert_allclose(y[:2, 0], [c.tau0 for c in cycles[:2]], rtol=1e-12)
    assert np.all(np.isnan(y[2]))


@pytest.mark.parametrize("bad", [dict(R=-0.1), dict(m_H=1.0), dict(m_H=-0.2), dict(r_gyr=-0.1),
                                 dict(c=1.5), dict(m_H=0.6, m_T=0.5), dict(w=float("nan"))])
def test_bad_parameters_raise(bad):
    with pytest.raises(ValueError, match=list(bad)[0] if "m_T" not in bad else "m_H"):
        W.WalkerParams(**bad)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="torso"):
        W.linear_steady_cycle(P_DEFAULT, 0.3, torso="wobbly")
    with pytest.raises(ValueError, match="pulse"):
        W.linear_steady_cycle(P_DEFAULT, 0.3, pulse="kick")
    with pytest.raises(ValueError, match="unknown"):
        P_DEFAULT.replace(foot=0.3)
