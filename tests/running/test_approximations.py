"""Closed-form estimates of McGeer 1989 (§7, §8.1–8.2, §12.1) against exact running cycles.

Every exact cycle these tests need comes from ONE batched ``find_cycle`` call (17 parameter
sets, padded to the 32-bucket that test_table5.py also uses, so the compiled Newton solve is
shared).  Reference cycles:

- ``A``: the Table 1 biped at θ_CT = 0.45 (conservative: γ_P = 0 at every speed);
- ``B``: a damped biped (ζ = 0.05, K_hip = 0.3) at θ_CT = 0.45 (γ_P ≈ 0.069, landing
  impulse > 0), used where positive thrust/torque must keep the cycle physical.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
from jaxgait import Status
from jaxgait.running import RunningStatus
from jaxgait import running as R
from jaxgait.running import _approximations as ap
from jaxgait.running import _dynamics as dyn

THETA = 0.45
D_LEG_B = 0.05 * math.sqrt(4 * 20.0)  # ζ = 0.05
A = {}
B = {"d_leg": D_LEG_B, "K_hip": 0.3}
GUESS_A = [THETA, 2.63587, 1.64802, -1.21773, 0.89712]
GUESS_B = [THETA, 2.46554, 2.70410, -2.24600, 1.32514]

RADII = [0.0, 0.05, 0.1, 0.15, 0.2]  # the cycle vanishes between R = 0.2 and 0.25 at θ_CT = 0.45
L_THETA_A = [-0.01, -0.005, 0.005, 0.01]
T_T_A = [-0.01, -0.005, -0.002]
T_T_B = [-0.005, 0.005]

CASES = ([("R", dict(A, R=r), GUESS_A) for r in RADII]
         + [("lA", dict(A, l_theta=v), GUESS_A) for v in L_THETA_A]
         + [("tA", dict(A, T_T=v), GUESS_A) for v in T_T_A]
         + [("tB", dict(B, T_T=v), GUESS_B) for v in T_T_B]
         + [("B", dict(B), GUESS_B)]
         + [("lB", dict(B, l_theta=v), GUESS_B) for v in (0.005, 0.01)]
         + [("lA", dict(A, l_theta=-0.02), GUESS_A)])  # 17 sets -> bucket of 32


@pytest.fixture(scope="module")
def cycles():
    base = R.default_params()
    keys = sorted({k for _, d, _ in CASES for k in d})
    kw = {k: np.array([d.get(k, float(getattr(base, k))) for _, d, _ in CASES]) for k in keys}
    params = R.RunningParams.create(**kw)
    # chunk_size=2: the lane count of the session's conservative_cycles, so the compiled
    # queue executables are shared
    sol = R.find_cycle(params, THETA, guess=np.array([g for *_, g in CASES]), chunk_size=2)
    out = {}
    for i, (tag, d, _) in enumerate(CASES):
        out.setdefault(tag, []).append((d, params[i], jax.tree.map(lambda a: a[i], sol)))
    return out


def _ok(sol, allow=()):
    s = int(sol.status)
    assert s == Status.OK or s in allow, jaxgait.status_word(s)


# ------------------------------------------------------------------------------ §12.1 stance
def test_eq35_is_the_exact_stance_equation_with_legs_vertical():
    """Eqs 33–35 vs the library's exact stance dynamics (eq 80, derived independently by
    autodiff of the Lagrangian).  With θ_C = 0, θ_F = π, w = 0 the couplings I_LC, I_LF of eq 80
    vanish and the axial equation is exactly eq 33: l̈_C = −ω'_l² (Δl_C − Δl_eq).  So at
    l_C = 1 + Δl_eq, l̇_C = 0 the exact l̈_C must be 0, and 0.01 above it −0.01 ω'_l²."""
    for kw in ({}, dict(R=0.2, m_T=0.6, c=0.5, r_gyr=0.25, K_hip=0.4, K_leg=30.0)):
        p = R.RunningParams.create(**kw)
        for om in (0.5, 1.6, 2.5):
            dl = float(ap.equilibrium_extension(p, om))
            w2 = float(ap.stance_frequency(p, om)) ** 2
            for off in (0.0, 0.01, -0.02):
                x = jnp.array([0.0, 0.0, math.pi, 1.0 + dl + off, float(p.R) * om, om, -om, 0.0])
                lddot = float(dyn.stance_vector_field(x, p)[7])
                assert lddot == pytest.approx(-w2 * off, abs=1e-12)


@pytest.mark.parametrize("omega_c", [0.3, 1.2, 1.6, 3.0])  # v_O in (-1,0), < -1, > 1, (0,1)
def test_eq36_solves_eq33_and_its_first_zero_is_the_stance_time(omega_c):
    """Eq 36 satisfies eq 33 (second derivative by autodiff) with Δl_C(0) = 0,
    l̇_C(0) = −l̇_CT; the stance time (37–40) is its first positive zero.  The four Ω_C cover
    every branch of the root selection (signs and sizes of v_O)."""
    p = R.RunningParams.create(K_leg=12.0)
    ld = 0.8 if omega_c != 3.0 else 3.0
    w = float(ap.stance_frequency(p, omega_c))
    dl = float(ap.equilibrium_extension(p, omega_c))
    f = lambda t: ap.stance_equation_solution(t, p, ld, omega_c)  # noqa: E731
    d2f = jax.grad(jax.grad(f))
    for t in np.linspace(0.0, 1.5, 7):
        assert float(d2f(t) + w**2 * f(t)) == pytest.approx(w**2 * dl, abs=1e-12)
    assert float(f(0.0)) == 0.0
    assert float(jax.grad(f)(0.0)) == pytest.approx(-ld, abs=1e-14)
    tc = float(ap.stance_time_approximation(p, ld, omega_c))
    assert abs(float(f(tc))) < 1e-13
    ts = np.linspace(0.0, tc, 2001)[1:-1]
    assert np.all(np.asarray(jax.vmap(f)(ts)) < 0.0), "Δl_C must stay < 0 until take-off"
    # the printed arcsin form (38) with the corrected root selection is the same function
    assert float(ap.stance_time_arcsin(p, ld, omega_c)) == pytest.approx(tc, rel=1e-12)
    v = float(ap.stance_rebound_parameter(p, ld, omega_c))
    assert math.tan(w * tc / 2) == pytest.approx(v, rel=1e-10)  # eq 37, corrected sign


def test_stance_approximation_vs_exact_cycles_over_foot_radius(cycles):
    """Figure 20: eq 38 evaluated with l̇_CT and Ω_CT of the exact cycle, R = 0 … 0.2.

    The paper: the approximation "certainly isn't perfect, but close enough to demonstrate" that
    the centrifugal effect is how R lengthens stance.  Measured: the approximation is high by
    19.2, 18.1, 16.6, 15.2, 13.7 % (R = 0, 0.05, …, 0.2) and its increase from R = 0 to 0.2
    is 0.90 of the exact increase.  Required: both increase monotonically with R, each value
    within 25 % of the exact one, and the increase within ±30 % of the exact increase."""
    rows = cycles["R"]
    for _, _, sol in rows:
        _ok(sol)
    exact = np.array([float(sol.stride.tau_c) for *_, sol in rows])
    approx = np.array([float(ap.stance_time_approximation(p, sol.state[4], sol.state[2]))
                       for _, p, sol in rows])
    assert np.all(np.diff(exact) > 0) and np.all(np.diff(approx) > 0)
    assert np.all(np.abs(approx / exact - 1) < 0.25), approx / exact
    ratio = (approx[-1] - approx[0]) / (exact[-1] - exact[0])
    assert 0.7 < ratio < 1.3, ratio
    # normal running: π/2 < ω'_l τ_c < π (the paper's "normally")
    for (_, p, sol), tc in zip(rows, approx):
        x = float(ap.stance_frequency(p, sol.state[2])) * tc
        assert math.pi / 2 < x < math.pi


# ------------------------------------------------------------------------- §8 energy supply
def test_eq21_thrust_vs_exact_conservative_cycles(cycles):
    """Eq 21 (γ_P − γ ≈ l_θ) on the Table 1 biped, where γ_P = 0 at every speed.

    The paper: exact l_θ is "about one-third again more powerful" than eq 21.  Measured
    k = (γ_P − γ)/l_θ = 1.074, 1.070, 1.059, 1.052 at l_θ = −0.01, −0.005, 0.005, 0.01: more
    powerful than eq 21, but by ≈ 6 %, not 33 %, for this biped.  Required: 1 < k < 2 at
    every small l_θ (the paper's 4/3 lies inside).
    Eq 18 without the approximation (19), evaluated with the base cycle's τ_c and V
    (2θ_CT/τ_c = 1.896 vs V = 1.847; the paper's "Ω_CT > V" does not hold here, Ω_CT = 1.648),
    explains part of the excess: required closer to the exact l_θ than eq 21 at every l_θ
    (measured errors 2.5–4.6 % against eq 21's 5.2–7.4 %).  Thrust also lowers the landing
    impulse (§8.2): for l_θ > 0 the ground would have to pull (NEGATIVE_IMPULSE; the numbers
    remain valid) — so those are checked for a negative impulse.
    """
    base = cycles["R"][0][2]
    for d, p, sol in cycles["lA"]:
        lt = d["l_theta"]
        _ok(sol, allow=(RunningStatus.NEGATIVE_IMPULSE,) if lt > 0 else ())
        g = float(sol.gamma)
        k = (0.0 - g) / lt
        if abs(lt) <= 0.01:
            assert 1.0 < k < 2.0, (lt, k)
        est = float(ap.thrust_estimate(0.0, g))
        assert est / lt == pytest.approx(k)  # eq 21 under-predicts the exact effect by k
        refined = float(ap.thrust_estimate_refined(0.0, g, THETA, base.stride.tau_c,
                                                   base.stride.speed))
        assert abs(refined / lt - 1.0) < abs(k - 1.0), (lt, refined)
        assert (float(sol.stride.impulse) < 0) == (lt > 0)


def test_eq13_torso_torque_vs_exact_cycles(cycles):
    """Eq 13, T_T ≈ s(γ_P − γ)/(2θ_CT), with the exact cycles' s and γ.

    Conservative biped (γ_P = 0, T_T < 0 so the impulse stays ≥ 0): measured within 0.1 %;
    required 1 %.  Damped biped B (γ_P = γ of B at T_T = 0; the speed moves by < 0.1 %):
    measured 7.7 % high, mostly because the damped cycle is asymmetric and the stance leg sweeps
    θ_CT − θ_C,landing = 0.957 rad rather than 2θ_CT = 0.9 (eq 12 assumes symmetry); required
    15 %, and the energy balance (12) with the exact sweep within 2 % (measured 1.3 %)."""
    base_a = cycles["R"][0][2]
    assert abs(float(base_a.gamma)) < 1e-9
    for d, p, sol in cycles["tA"]:
        _ok(sol)
        est = float(ap.torso_torque_estimate(sol.stride.s, THETA, 0.0, sol.gamma))
        assert est == pytest.approx(d["T_T"], rel=0.01)
    (_, _, base_b), = cycles["B"]
    _ok(base_b)
    gp = float(base_b.gamma)
    for d, p, sol in cycles["tB"]:
        _ok(sol)
        assert float(sol.stride.speed) == pytest.approx(float(base_b.stride.speed), rel=1e-3)
        est = float(ap.torso_torque_estimate(sol.stride.s, THETA, gp, sol.gamma))
        assert est == pytest.approx(d["T_T"], rel=0.15)
        sweep = THETA - float(sol.stride.landing_state[0])
        est12 = float(ap.torso_torque_estimate(sol.stride.s, sweep / 2, gp, sol.gamma))
        assert est12 == pytest.approx(d["T_T"], rel=0.02)


def test_torso_lean_angle_inverts_eq14_and_eq15():
    gam = 0.05
    th = ap.torso_lean_angle(ap.torso_torque(0.3, 0.8, 0.3, gam), 0.8, 0.3, gam)
    assert float(th) == pytest.approx(0.3, abs=1e-14)
    # eq 15 small-angle ratio θ_T/Δγ = s/(2 m_T c_T θ_CT) (§8.1 quotes ≈ 9 for its figure 12)
    s = 1.3576
    lean = ap.torso_lean_for_slope(s, THETA, 1e-5, 0.0, 0.8, 0.3)
    assert float(lean) / 1e-5 == pytest.approx(s / (2 * 0.8 * 0.3 * THETA), rel=1e-6)
    with pytest.raises(ValueError, match="m_T c_T"):
        ap.torso_lean_angle(0.3, 0.8, 0.3)
    with pytest.raises(ValueError):
        ap.torso_lean_angle(0.01, 0.8, -0.3)
    # under jit the check is skipped and the impossible lean is NaN
    assert math.isnan(float(jax.jit(ap.torso_lean_angle)(0.3, 0.8, 0.3, 0.0)))


# ---------------------------------------------------------------------------- §7 energetics
def test_aerodynamic_resistance_matches_the_papers_figures():
    """§7.1 / Table 3: ≈ 0.01 jogging (V ≈ 1.4), 0.06 sprinting (V = 3.5); quadratic in V,
    linear in the air-mass ratio and C_D."""
    assert float(ap.aerodynamic_resistance(1.4)) == pytest.approx(0.01, rel=0.03)
    assert float(ap.aerodynamic_resistance(3.5)) == pytest.approx(0.06, rel=0.03)
    v = jnp.linspace(0.0, 3.0, 4)
    assert np.allclose(jax.vmap(ap.aerodynamic_resistance)(v), 0.005 * v**2)
    assert float(ap.aerodynamic_resistance(2.0, 0.02, 0.5)) == pytest.approx(0.02)
    for bad in ((-1.0,), (1.0, -0.01), (1.0, 0.01, -1.0), (float("nan"),)):
        with pytest.raises(ValueError):
            ap.aerodynamic_resistance(*bad)


def test_foot_mass_loss_and_specific_resistance(cycles):
    """Eqs 10–11 at the Table 1 cycle: l̇_CT²/(2s) < 1 (the paper: "even in a sprint"), so the
    SR contribution is below m_f; eq 7: SR = sin γ equals the library's gravity work per unit
    stride length (s along the surface) on a damped cycle."""
    (_, _, sol), = [r for r in cycles["R"] if r[0]["R"] == 0.0]
    ld, s = float(sol.state[4]), float(sol.stride.s)
    loss = ap.foot_mass_loss(0.01, ld, s)
    assert float(loss.energy) == pytest.approx(0.5 * 0.01 * ld**2)
    assert float(loss.specific_resistance) == pytest.approx(0.01 * ld**2 / (2 * s))
    assert float(loss.specific_resistance) < 0.01 * 0.5  # "half that or less" at this speed
    (_, _, b), = cycles["B"]
    sr = float(ap.specific_resistance(b.gamma))
    assert sr == pytest.approx(float(b.stride.gravity_work / b.stride.s), rel=1e-12)
    assert abs(sr - float(b.gamma)) < float(b.gamma) ** 3 / 6 * 1.01
    for bad in ((-0.1, 1.0, 1.0), (0.01, 1.0, 0.0), (1.0, 1.0, 1.0)):
        with pytest.raises(ValueError):
            ap.foot_mass_loss(*bad)
    with pytest.raises(ValueError):
        ap.specific_resistance(2.0)


def test_bad_inputs_raise():
    p = R.default_params()
    with pytest.raises(ValueError, match="ldot_ct"):
        ap.stance_time_approximation(p, -0.5, 1.6)
    with pytest.raises(ValueError, match="omega_c"):
        ap.stance_time_approximation(p, 0.9, float("inf"))
    with pytest.raises(ValueError, match="s must"):
        ap.torso_torque_estimate(-1.0, 0.45, 0.0, 0.0)
    with pytest.raises(ValueError, match="theta_ct"):
        ap.torso_torque_estimate(1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="speed"):
        ap.thrust_estimate_refined(0.0, 0.0, 0.45, 0.5, -1.0)
    # Ω_C² ≥ K_leg: no oscillatory rebound -> NaN, not an exception
    assert math.isnan(float(ap.stance_time_approximation(p, 0.9, 5.0)))
    # vmappable over parameter batches
    pb = R.RunningParams.create(R=np.array([0.0, 0.1]))
    tc = jax.vmap(ap.stance_time_approximation)(pb, jnp.array([0.9, 0.8]), jnp.array([1.6, 1.5]))
    assert tc.shape == (2,) and np.all(np.isfinite(tc))
