"""Energy input and control: toe-off pulsing, leg length, torso, stepping stones, CLI hooks."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait.walking as W
from jaxgait.walking._params import as_float_params
from jaxgait import Status

P_DEFAULT = W.WalkerParams()


@pytest.fixture(scope="module")
def slope_independent():
    f = jax.jit(lambda p, g: W.slope_independent_impulse(p, 0.3, g)[0])
    return lambda g: f(as_float_params(P_DEFAULT),
                       jnp.asarray(g, float))


def test_eq42_impulse_makes_step_period_slope_independent(slope_independent, linear_step):
    taus, eps = [], []
    for g in (0.0, -0.02, -0.05):
        c = slope_independent(g)
        assert int(c.status) == Status.OK
        z0 = jnp.concatenate([c.alpha0[None], c.omega])
        # the nonlinear S-to-S map with that impulse reproduces the cycle on every slope
        out = linear_step(P_DEFAULT, z0, g, c.impulse)
        np.testing.assert_allclose(out.state, z0, atol=1e-12)
        taus.append(float(out.tau))
        eps.append(float(c.epsilon))
        assert float(c.energy) > 0 and float(c.impulse[0]) > 0  # a push, uphill
    assert np.ptp(taus) < 1e-12
    assert np.ptp(eps) < 1e-12  # the direction of P0 is independent of γ too (§14)
    # the general solve of eq 41 for P0 gives the same impulse
    c = slope_independent(-0.05)
    P = W.impulse_for_cycle(P_DEFAULT, 0.3, c.tau0, -0.05)
    np.testing.assert_allclose(P, c.impulse, atol=1e-12)


def test_constant_energy_pulsing_fixed_point(slope_independent):
    # S_e of appendix F: the constant-(E, ε) map has the same fixed point; B = ∂/∂(E, ε)
    c = slope_independent(-0.025)
    z0 = jnp.concatenate([c.alpha0[None], c.omega])
    out = W.step_to_step(P_DEFAULT, z0, -0.025, energy=c.energy, epsilon=c.epsilon)
    np.testing.assert_allclose(out.state, z0, atol=1e-12)
    np.testing.assert_allclose(out.impulse, c.impulse, atol=1e-12)
    assert c.control.shape == (4, 2) and float(c.control[3, 0]) != 0.0
    # appendix G: the stance foot stays loaded if the push lasts longer than τ_P
    tau_P, P_C = W.minimum_impulse_time(P_DEFAULT, c.impulse, 0.3, -0.025)
    assert 0 < float(tau_P) < 0.1 * float(c.tau0)  # "< 0.1 τ0" (§13)


def test_leg_length_change_powers_uphill_walking(linear_cycle):
    c0 = linear_cycle(P_DEFAULT, 0.3)
    c1 = linear_cycle(P_DEFAULT.replace(delta_l=-0.01), 0.3)
    assert int(c1.status) == Status.OK
    assert float(c1.gamma) < float(c0.gamma)  # shortening the swing leg adds energy
    # §12's energy estimate Δl ≈ −2 α0 (γ_P − γ), to the accuracy of that estimate
    est = float(W.length_change_estimate(0.3, c1.gamma, c0.gamma))
    assert 0.5 < est / -0.01 < 1.2


#: the torso biped of §18's example (c_T = 0.3; studies/walking_figures.py's TORSO)
TORSO = W.WalkerParams(m_H=0.2, m_T=0.5, c_T=0.3, r_gyr_T=0.3)


@pytest.fixture(scope="module")
def sway_cycle():
    f = jax.jit(lambda q: W.linear_steady_cycle(q, 0.3, torso="swaying"))
    return lambda p: f(as_float_params(p))


@pytest.fixture(scope="module")
def sway_impulse():
    f = jax.jit(lambda p, a, t, g: W.swaying_impulse_for_cycle(p, a, t, g, stability=False))
    return lambda p, t, g: f(as_float_params(p), jnp.asarray(0.3, float),
                             jnp.asarray(t, float), jnp.asarray(g, float))


def test_torso_stiff_sway_approaches_stabilised(linear_cycle, sway_cycle):
    p = TORSO.replace(omega_T=30.0)
    fixed = linear_cycle(p, 0.3)
    sway = sway_cycle(p)
    assert int(fixed.status) == Status.OK and int(sway.status) == Status.OK
    assert sway.S.shape == (6, 5)
    assert abs(float(sway.tau0 / fixed.tau0) - 1) < 5e-3
    assert abs(float(sway.gamma / fixed.gamma) - 1) < 2e-2
    assert abs(float(sway.theta_T0)) < 1e-3
    # eq 52 at the cycle's slope: the steady torso angle under gravity
    th, T = W.torso_steady_state(p, sway.gamma)
    assert abs(float(th)) < 1e-3 and float(T) != 0.0
    # leaning the torso back (θ_T < 0) needs a steeper descent (figure 18)
    back = linear_cycle(p.replace(theta_T=-0.1), 0.3)
    assert float(back.gamma) > float(fixed.gamma)


def test_swaying_impulse_is_zero_on_the_passive_sway_cycle_and_solves_eq67(sway_cycle,
                                                                           sway_impulse):
    """A second formulation: on the passive swaying cycle (``linear_steady_cycle`` solves eq 67
    for ``(τ0, γ, θ_T0)`` with ``P0 = 0``) the impulse for ``(α0, τ0, γ)`` is zero and the
    torso starts where that cycle's does; uphill at the same ``τ0`` the solved ``(P0, θ_T0)``
    zero eq 67 as ``cycle_residual`` evaluates it, and the trailing foot pushes."""
    passive = sway_cycle(TORSO)  # the soft torso, ω_T = 3
    assert int(passive.status) == Status.OK
    c = sway_impulse(TORSO, passive.tau0, passive.gamma)
    assert int(c.status) == Status.OK
    np.testing.assert_allclose(c.impulse, 0.0, atol=1e-9)
    np.testing.assert_allclose(c.theta_T0, passive.theta_T0, atol=1e-9)
    np.testing.assert_allclose(c.omega, passive.omega, atol=1e-9)
    up = sway_impulse(TORSO, passive.tau0, -0.05)
    assert int(up.status) == Status.OK
    np.testing.assert_allclose([up.tau0, up.gamma], [passive.tau0, -0.05], rtol=0, atol=0)
    r, omega0 = W.cycle_residual(TORSO, 0.3, up.tau0, up.gamma, up.impulse,
                                 theta_T0=up.theta_T0, torso="swaying")
    assert float(jnp.max(jnp.abs(r))) < 1e-10
    np.testing.assert_allclose(omega0, up.omega, atol=1e-12)
    assert float(up.impulse[0]) > 0 and float(up.energy) > 0  # a push that adds energy


def test_swaying_impulse_stiff_torso_approaches_stabilised(sway_impulse, linear_cycle):
    """The limit of a stiff, fast torso controller: ``P0`` tends to :func:`impulse_for_cycle`'s
    (the torso held at ``θ_T*``) and ``θ_T0`` to ``θ_T*`` (eq 52's sag ∝ 1/ω_T²).  As in
    ``test_torso_stiff_sway_approaches_stabilised``, the models keep a gap no gain removes:
    at support transfer and toe-off the held torso takes an impulsive torque (eqs 102–103)
    the swaying one does not (eq 100), which leaves ~1.5 % in ``P0`` from ω_T ≈ 30 on."""
    g = -0.05
    errors = []
    for omega_T in (3.0, 30.0):
        p = TORSO.replace(omega_T=omega_T)
        tau0 = linear_cycle(p, 0.3).tau0
        held = np.asarray(W.impulse_for_cycle(p, 0.3, tau0, g))
        c = sway_impulse(p, tau0, g)
        assert int(c.status) == Status.OK
        errors.append(np.linalg.norm(np.asarray(c.impulse) - held) / np.linalg.norm(held))
        theta_err = abs(float(c.theta_T0) - float(p.theta_T))
    assert errors[1] < 2e-2 and errors[1] < 0.5 * errors[0]
    assert theta_err < 1e-3  # at ω_T = 30


def test_swaying_impulse_refuses_bad_input():
    for kwargs, name in (({"tau0": 0.0}, "tau0"), ({"tau0": np.nan}, "tau0"),
                         ({"alpha0": 1.2}, "alpha0"), ({"gamma": np.inf}, "gamma"),
                         ({"theta_T0": 2.0}, "theta_T0"), ({"pulse": "push"}, "pulse"),
                         ({"iterations": 0}, "iterations")):
        args = {"alpha0": 0.3, "tau0": 3.0, "gamma": -0.05, **kwargs}
        with pytest.raises(ValueError, match=name):
            W.swaying_impulse_for_cycle(TORSO, **args)


@pytest.fixture(scope="module")
def stones_runner():
    def run(p, stones, plant, gain):
        return W.stepping_stone_walk(p, 0.25, stones, plant=plant, control=gain)
    lin = jax.jit(lambda p, s, g: run(p, s, "linear", g))
    ex = jax.jit(lambda p, s, g: run(p, s, "exact", g))
    # the trim jitted (one program) rather than eager: eagerly its scan, expm and solves
    # compiled ~60 small programs
    trim = jax.jit(lambda p: W.level_walking_torque(p, 0.25))
    return {"linear": lin, "exact": ex, "trim": trim}


def test_stepping_stones(stones_runner, linear_cycle, linear_step, exact_step):
    # figure 12: trim w and T_C for level walking at α0 = 0.25, then cross random stones
    p = W.WalkerParams(w=-0.01)
    T_C, tau0, found = stones_runner["trim"](
        as_float_params(p))
    assert bool(found)
    p = p.replace(T_C=float(T_C))
    stones = W.random_stones(p, 0.25, num_steps=10, spread=0.03, seed=1)
    pa = as_float_params(p)
    lin = stones_runner["linear"](pa, stones, 1.0)
    assert np.all(np.asarray(lin.status) == Status.OK)
    # a perfect model: exact placement at the fixed step period (§11)
    assert np.max(np.abs(lin.placement_error)) < 1e-10
    np.testing.assert_allclose(lin.tau, tau0, atol=1e-10)
    assert np.max(np.abs(lin.delta_T_C)) < 0.02  # "quite modest control variations"
    # on the exact walker the placement is limited by the linearisation: compare with the
    # one-step discrepancy between the linearised and exact maps from the nominal state
    c = linear_cycle(p, 0.25)
    z0 = jnp.concatenate([c.alpha0[None], c.omega])
    one_step = abs(float(exact_step(p, z0, c.gamma).state[0] - linear_step(p, z0, c.gamma).state[0]))
    ex = stones_runner["exact"](pa, stones, 1.0)
    free = stones_runner["exact"](pa, stones, 0.0)
    assert np.all(np.asarray(ex.status) == Status.OK)
    err = np.max(np.abs(np.asarray(ex.alpha - ex.alpha_target)))
    err_free = np.max(np.abs(np.asarray(free.alpha - free.alpha_target)))
    assert err < 1.5 * one_step and err < 0.5 * err_free


def test_report_and_locus_hooks():
    names = W.walking_parameter_names()
    assert "alpha0" in names and "R" in names and "gamma" not in names
    rep = W.walking_cycle_report({"alpha0": 0.3}, exact=False)
    assert rep["status"] == "converged"
    assert set(rep) >= {"status", "alpha0", "tau0", "omega", "gamma", "eigenvalues", "params"}
    assert len(rep["omega"]) == 2 and len(rep["eigenvalues"]) == 3
    import json

    json.dumps(rep)
    with pytest.raises(ValueError, match="unknown"):
        W.walking_cycle_report({"foot_size": 1.0}, exact=False)
    with pytest.raises(ValueError, match="R"):
        W.walking_cycle_report({"R": -1.0}, exact=False)
    with pytest.raises(ValueError, match="alpha0"):
        W.walking_cycle_report({"alpha0": 2.0}, exact=False)
    bad = W.walking_cycle_report({"T_C": 0.05}, exact=False)
    assert bad["status"] == "no cycle exists for these parameters" and bad["tau0"] is None
    F, u0, p0 = W.walking_locus_problem("gamma")
    assert np.max(np.abs(F(u0, p0))) < 1e-12
    J = jax.jacfwd(F, argnums=(0, 1))(u0, p0)
    eps = 1e-6
    fd = (F(u0, p0 + eps) - F(u0, p0 - eps)) / (2 * eps)
    np.testing.assert_allclose(J[1], fd, atol=1e-8)
    F2, u2, p2 = W.walking_locus_problem("T_C", {"alpha0": 0.3})
    assert np.max(np.abs(F2(u2, p2))) < 1e-12


def test_fixed_angle_impulse_is_eq42_at_its_angle_and_a_fixed_point_at_zero(
        slope_independent, linear_step):
    """Figure 17's cycle (the toe-off impulse at a held angle ε to the trailing leg): with ε
    set to eq 42's angle the solve of eq 41 for (τ0, |P|) returns eq 42's impulse and the
    passive τ0 (a second formulation); with ε = 0 the nonlinear S-to-S map with that impulse
    reproduces the cycle, and τ0 now moves with the slope.

    The jitted function is ``notebooks/walking.py``'s own (the same program: the notebook, run
    after this file, loads it from the persistent compile cache)."""
    fixed = jax.jit(lambda p, a, g, e: W.fixed_angle_impulse(p, a, g, e))
    f = lambda g, e: fixed(as_float_params(P_DEFAULT), jnp.asarray(0.3, float),
                           jnp.asarray(g, float), jnp.asarray(e, float))
    c42 = slope_independent(-0.05)
    c = f(-0.05, c42.epsilon)
    assert int(c.status) == Status.OK
    np.testing.assert_allclose(c.tau0, c42.tau0, rtol=1e-7)
    np.testing.assert_allclose(c.impulse, c42.impulse, rtol=1e-6)
    # the same cycle, the same constant-energy stability (S_e of appendix F)
    np.testing.assert_allclose(c.max_abs_z, c42.max_abs_z, rtol=1e-5)
    taus = []
    for g in (-0.02, -0.05):
        c = f(g, 0.0)
        assert int(c.status) == Status.OK and float(c.epsilon) == 0.0
        P = np.asarray(c.impulse)
        # along the trailing leg (α_F = α0 with matched legs), a push
        np.testing.assert_allclose(np.arctan2(P[1], P[0]), 0.3, atol=1e-12)
        assert P[0] > 0
        z0 = jnp.concatenate([c.alpha0[None], c.omega])
        out = linear_step(P_DEFAULT, z0, g, c.impulse)
        np.testing.assert_allclose(out.state, z0, atol=1e-9)
        np.testing.assert_allclose(out.tau, c.tau0, atol=1e-9)
        taus.append(float(c.tau0))
    assert abs(taus[0] - taus[1]) > 1e-3  # ε = 0 is not eq 42's: τ0 depends on γ
    with pytest.raises(ValueError, match="epsilon"):
        W.fixed_angle_impulse(P_DEFAULT, 0.3, -0.05, 2.0)


def test_step_length_against_the_walkers_geometry():
    """``step_length`` against the exact body geometry (``_bodies.key_points``, the rolling
    stance foot): from the stance foot's centre at the start of a steady step to the landing
    foot's centre at its end (both at height R, so their spacing is the contact points')."""
    from jaxgait.walking import _bodies, _transfer

    for dl in (0.0, -0.03, 0.02):
        p = P_DEFAULT.replace(delta_l=dl)
        a = 0.27
        q_start = _transfer.start_configuration(p, a)
        q_end = _transfer.end_configuration(p, a)
        stance_start, _, _ = _bodies.key_points(p, q_start, (1.0 + dl, 1.0))
        _, _, landing_end = _bodies.key_points(p, q_end, (1.0, 1.0 + dl))
        np.testing.assert_allclose(landing_end[1], p.R, atol=1e-12)
        np.testing.assert_allclose(W.step_length(p, a), landing_end[0] - stance_start[0],
                                   atol=1e-12)
        # the inverse: α0 for that length
        np.testing.assert_allclose(W.alpha_for_step_length(p, W.step_length(p, a), 0.3), a,
                                   atol=1e-12)
    np.testing.assert_allclose(W.step_length(P_DEFAULT, 0.3), W.stone_gap(P_DEFAULT, 0.3, 0.3),
                               atol=1e-14)
    with pytest.raises(ValueError, match="length"):
        W.alpha_for_step_length(P_DEFAULT, -1.0)
