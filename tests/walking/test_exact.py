"""The exact nonlinear walker: Lagrangian cross-checks, linearisation error, energy, Garcia."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

import jaxgait.walking as W
from jaxgait import Status
from jaxgait.walking import _bodies

P_DEFAULT = W.WalkerParams()


def test_lagrangian_two_formulations():
    # M = Σ m JᵀJ + I and bias = Σ m Jᵀ r''[v, v] against Euler–Lagrange on L = T − V by
    # jax.hessian (an independent route through the same positions)
    p = W.WalkerParams(R=0.3, c=0.6, r_gyr=0.2, w=0.03, m_H=0.3, m_T=0.3, c_T=0.4)
    q = jnp.array([0.21, np.pi - 0.3, 0.1])
    v = jnp.array([0.4, -0.7, 0.2])

    def T(q, v):
        J = jax.jacfwd(lambda qq: _bodies.positions(p, qq))(q)
        vel = J @ v
        return 0.5 * jnp.sum(_bodies.masses(p) * jnp.sum(vel ** 2, axis=1)) + 0.5 * jnp.sum(
            _bodies.body_inertias(p) * v ** 2)

    M_el = jax.hessian(T, argnums=1)(q, v)
    bias_el = jax.jacfwd(jax.grad(T, argnums=1), argnums=0)(q, v) @ v - jax.grad(T, 0)(q, v)
    np.testing.assert_allclose(_bodies.mass_matrix(p, q), M_el, atol=1e-14)
    np.testing.assert_allclose(_bodies.bias_forces(p, q, v), bias_el, atol=1e-14)
    np.testing.assert_allclose(_bodies.gravity_forces(p, q, 0.05),
                               -jax.grad(_bodies.potential_energy, 1)(p, q, 0.05), atol=1e-14)


def test_energy_conserved_in_stance():
    from jaxgait.hybrid import PhaseOptions, integrate_phase

    p = P_DEFAULT
    x0 = jnp.array([-0.3, np.pi + 0.3, 0.3, 0.25])
    opts = PhaseOptions(dt=0.005, max_time=6.0, tableau="dopri8")
    sol = integrate_phase(W._exact.STANCE_PHASE, x0, (p, 0.01), opts)
    assert int(sol.status) == Status.OK and int(sol.event) == 0
    e0, e1 = W.mechanical_energy(p, x0, 0.01), W.mechanical_energy(p, sol.x, 0.01)
    assert abs(float(e1 - e0)) < 1e-11
    # heel strike: symmetric legs with the swing leg ahead (not the mid-stance scuff)
    assert abs(float(sol.x[0] + sol.x[1] - np.pi)) < 1e-12 and float(sol.x[0]) > 0.1


@pytest.fixture(scope="module")
def linear_vs_exact(linear_cycle, exact_cycle):
    out = {}
    for a in (0.02, 0.05, 0.1, 0.3):
        lin = linear_cycle(P_DEFAULT, a)
        ex = exact_cycle(P_DEFAULT, a, jnp.concatenate([lin.gamma[None], lin.omega]))
        out[a] = (lin, ex)
    return out


def test_linear_and_exact_agree_as_alpha_vanishes(linear_vs_exact):
    rel = {}
    for a, (lin, ex) in linear_vs_exact.items():
        assert int(lin.status) == Status.OK and int(ex.status) == Status.OK
        rel[a] = np.array([float(ex.tau0 / lin.tau0 - 1), float(ex.gamma / lin.gamma - 1),
                           float(ex.omega[0] / lin.omega[0] - 1)])
    # the linearisation error is O(α0²) relative: it vanishes as α0 → 0 ...
    assert np.all(np.abs(rel[0.02]) < 5e-4)
    ratio = np.abs(rel[0.05]) / np.abs(rel[0.1])
    assert np.all((ratio > 0.2) & (ratio < 0.3))  # (0.05/0.1)² = 0.25
    # ... and is measurable at α0 = 0.3 (τ0 ~5 %, γ ~4 %, Ω ~3 %)
    assert np.all(np.abs(rel[0.3]) > 0.02)
    assert abs(float(linear_vs_exact[0.3][1].max_abs_z
                     - linear_vs_exact[0.3][0].max_abs_z)) > 0.05


def test_energy_lost_at_transfer_equals_gravity_work(linear_vs_exact, exact_step):
    # passive exact cycle: energy lost at heel strike = sin γ × (distance the mass centre advances
    # in one step = footfall spacing 2Rα0 + 2(1−R) sin α0)
    p = P_DEFAULT
    for a in (0.1, 0.3):
        ex = linear_vs_exact[a][1]
        z0 = jnp.concatenate([ex.alpha0[None], ex.omega])
        step = exact_step(p, z0, ex.gamma)
        x_minus = step.x_minus
        q_minus = jnp.array([x_minus[0], x_minus[1], 0.0])
        ke_minus = _bodies.kinetic_energy(p, q_minus, jnp.array([x_minus[2], x_minus[3], 0.0]))
        q_plus = jnp.array([-a, np.pi + a, 0.0])
        ke_plus = _bodies.kinetic_energy(p, q_plus, jnp.array([ex.omega[0], ex.omega[1], 0.0]))
        loss = float(ke_minus - ke_plus)
        R = float(p.R)
        work = np.sin(float(ex.gamma)) * (2 * R * a + 2 * (1 - R) * np.sin(a))
        assert loss > 0
        assert abs(loss - work) < 1e-8 * max(1.0, abs(work) / 1e-4)


def test_torque_work_balances_loss(exact_cycle, linear_cycle, exact_step):
    # with stance and hip torques: loss = gravity work + T_C·2α0 + T_H·4α0 (exact walker)
    p = P_DEFAULT.replace(T_C=-0.004, T_H=0.002)
    a = 0.3
    lin = linear_cycle(p, a)
    ex = exact_cycle(p, a, jnp.concatenate([lin.gamma[None], lin.omega]))
    assert int(ex.status) == Status.OK
    z0 = jnp.concatenate([ex.alpha0[None], ex.omega])
    xm = exact_step(p, z0, ex.gamma).x_minus
    ke_m = _bodies.kinetic_energy(p, jnp.array([xm[0], xm[1], 0.0]),
                                  jnp.array([xm[2], xm[3], 0.0]))
    ke_p = _bodies.kinetic_energy(p, jnp.array([-a, np.pi + a, 0.0]),
                                  jnp.array([ex.omega[0], ex.omega[1], 0.0]))
    R = float(p.R)
    work = (np.sin(float(ex.gamma)) * (2 * R * a + 2 * (1 - R) * np.sin(a))
            - 0.004 * 2 * a + 0.002 * 4 * a)
    assert abs(float(ke_m - ke_p) - work) < 1e-8


def test_exact_jacobian_matches_finite_differences(linear_vs_exact, exact_step):
    """S of the exact walker (jacfwd through integrate_phase, event time by the IFT) against
    central differences of the integrated map.  Step 1e-5: the RK4 map is smooth in the
    initial state (fixed steps, event located to ~1e-15), truncation ~h² ≈ 1e-10, rounding
    ~1e-16/1e-5 ≈ 1e-11; tolerance 1e-7."""
    ex = linear_vs_exact[0.3][1]
    z0 = np.concatenate([[0.3], np.asarray(ex.omega)])
    f = lambda z: (lambda o: np.concatenate([o.state, o.tau[None]]))(
        exact_step(P_DEFAULT, z, ex.gamma))
    eps = 1e-5
    S_fd = np.stack([(f(z0 + eps * e) - f(z0 - eps * e)) / (2 * eps) for e in np.eye(3)], 1)
    np.testing.assert_allclose(ex.S, S_fd, atol=1e-7)


def _garcia_fixed_point(gamma, guess):
    """Independent simplest-walking-model solver (Garcia et al. 1998), scipy only."""

    def rhs(t, y):
        th, thd, ph, phd = y
        thdd = np.sin(th - gamma)
        return [thd, thdd, phd, thdd + thd ** 2 * np.sin(ph) - np.cos(th - gamma) * np.sin(ph)]

    def midstance(t, y):
        return y[0]

    def strike(t, y):
        return y[2] - 2 * y[0]

    midstance.terminal, midstance.direction = True, -1.0
    strike.terminal, strike.direction = True, 0.0
    kw = dict(rtol=1e-12, atol=1e-13, max_step=0.05)

    def step(z):
        th, thd = z
        y0 = [th, thd, 2 * th, (1 - np.cos(2 * th)) * thd]
        # stage 1 to mid-stance (θ = 0), so the legs-parallel scuff is never taken for a strike
        s1 = solve_ivp(rhs, [0, 10], y0, events=midstance, **kw)
        s2 = solve_ivp(rhs, [s1.t[-1], s1.t[-1] + 10], s1.y[:, -1], events=strike, **kw)
        ye, te = s2.y_events[0][0], s2.t_events[0][0]
        th_m, thd_m = ye[0], ye[1]
        return np.array([-th_m, np.cos(2 * th_m) * thd_m]), te

    z = fsolve(lambda z: step(z)[0] - z, guess, xtol=1e-13)
    return z, step(z)[1]


def test_reduces_to_simplest_walking_model(exact_cycle, linear_cycle):
    gamma = 0.009
    (theta, theta_dot), period = _garcia_fixed_point(gamma, [0.2, -0.2])
    assert abs(theta - 0.2003) < 2e-4 and abs(theta_dot + 0.1998) < 2e-4  # Garcia's values
    p = W.simplest_walker_params(beta=1e-5)
    lin = linear_cycle(p, theta)
    ex = exact_cycle(p, theta, jnp.concatenate([lin.gamma[None], lin.omega]))
    assert int(ex.status) == Status.OK
    # same gait: slope, period and stance speed (θ_Garcia = −θ_C)
    assert abs(float(ex.gamma) - gamma) < 1e-5
    assert abs(float(ex.tau0) - period) < 1e-4
    assert abs(float(ex.omega[0]) + theta_dot) < 1e-4
    # γ^(1/3) scaling of the step angle at small slope: γ ∝ α0³ (β = m/M = 1e-5; smaller
    # steps or smaller β make the linearised starting solve ill-conditioned)
    lin = linear_cycle(p, 0.1)
    gam_small = float(exact_cycle(p, 0.1, jnp.concatenate([lin.gamma[None], lin.omega])).gamma)
    slope = np.log(float(ex.gamma) / gam_small) / np.log(theta / 0.1)
    assert abs(slope - 3.0) < 0.1


def test_accelerations_match_bodies():
    """The stance accelerations use hand-written position derivatives; they must equal
    jax.jacfwd / nested jvp of _bodies.positions and M⁻¹(Q_g + T − bias) built from _bodies'
    AD functions (the same quantities by another route: agreement to rounding, 1e-13)."""
    rng = np.random.default_rng(3)
    for p in (P_DEFAULT, W.WalkerParams(R=0.3, c=0.6, r_gyr=0.2, w=0.03, m_H=0.3, m_T=0.3,
                                        c_T=0.4, theta_T=0.1, T_C=0.01, T_H=-0.02)):
        for _ in range(3):
            q = jnp.asarray(rng.normal([0.0, np.pi], 0.3))
            v = jnp.asarray(rng.normal(0.0, 0.5, 2))
            g = float(rng.uniform(-0.05, 0.05))
            q3 = jnp.stack([q[0], q[1], jnp.asarray(p.theta_T, float)])
            v3 = jnp.concatenate([v, jnp.zeros(1)])
            pos = lambda qq: _bodies.positions(p, qq)  # noqa: E731
            J, acc0 = W._exact._position_derivatives(p, q, v)
            np.testing.assert_allclose(J, jax.jacfwd(pos)(q3), rtol=0, atol=1e-14)
            acc_ad = jax.jvp(lambda qq: jax.jvp(pos, (qq,), (v3,))[1], (q3,), (v3,))[1]
            np.testing.assert_allclose(acc0, acc_ad, rtol=0, atol=1e-14)
            M = _bodies.mass_matrix(p, q3)
            rhs = (_bodies.gravity_forces(p, q3, g) + _bodies.applied_torques(p)
                   - _bodies.bias_forces(p, q3, v3))
            rows = _bodies.STABILISED_ROWS
            ref = np.linalg.solve(rows @ M[:, :2], rows @ rhs)
            np.testing.assert_allclose(W.exact_accelerations(p, q, v, g), ref, rtol=0,
                                       atol=1e-13)
