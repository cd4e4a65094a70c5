"""Equations of motion vs McGeer 1989 appendices A–C and F (item 1 of the test plan).

The reference is :mod:`mcgeer_appendix`: the printed equations (eq 63 flight, eq 80 no-slip
stance with eqs 54–55, 59–61, 75–79, eq 90 landing) in plain NumPy, with the seeds-README
errata.  The library derives its equations differently (projected Lagrange equations in
generalised coordinates, :mod:`jaxgait.running._dynamics`), so agreement at random states and
parameter sets is a real check of both.

Derivation note for eq 80 (checked here numerically as well as by hand): write
``a = r_PH + m r_HC``, ``b = m r_HF`` and the no-slip acceleration (eq 70)
``V̇ = x̂_C l̈ + 2 ŷ_C l̇ Ω_C + Ω̇_C × a + Ω̇_F × b − Ω_C²(a − R x̂) − Ω_F² b``.  Substituting in
eq 56 with the planar identities ``r × (Ω × s) = Ω r·s``, ``r × ŷ_C = r·x̂_C`` and
``r × x̂_C = −r·ŷ_C`` gives row 1: ``(I_H + |a|²) = I_C``, ``(I_X + a·b) = I_FC``,
``a × x̂_C = I_LC``, Ω_F² coefficient ``m² r_HC×r_HF − a×b = m r_HF × r_PH``, Ω_C² coefficient
``R a × x̂ = −R a·ŷ``; row 2 likewise (``I_H + |b|² = I_F``); row 3 is eq 71 with eq 70 dotted
with x̂_C.  Every entry matches the printed eq 80, whose only defect is the typo ``\\dot{l}_C``
for ``l̈_C`` in the unknowns.  ``test_eq80_rederived_from_eq56_eq70_eq71`` repeats this
derivation numerically.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
import mcgeer_appendix as ap
from jaxgait import running as R
from jaxgait.running import _dynamics as dyn
from jaxgait.running import _stride as st

#: parameter sets: the Table 1 biped and two far from it (R > 0, w ≠ 0, γ ≠ 0, damping,
#: thrust ramp and torso torque on), so that every term of eqs 57–61 and 80 is exercised.
PARAM_SETS = [
    ap.P(),
    ap.P(R=0.3, w=0.1, gamma=0.2, d_hip=0.1, d_leg=0.5, K_hip=0.5, m_T=0.5, r_gyr=0.2, c=0.4,
         l_theta=0.1, T_T=0.05),
    ap.P(R=0.05, w=-0.15, gamma=-0.3, d_hip=0.02, K_leg=35.0, K_hip=0.05, m_T=0.9, r_gyr=0.5,
         c=0.9, l_theta=-0.2, T_T=-0.2),
]
N_STATES = 16

#: Both sides evaluate algebraically identical expressions in float64 and solve SPD systems
#: with condition numbers < 1e4 at these states, so agreement to ~1e-13 relative is expected;
#: 1e-10 (relative to 1 + |value|) leaves a wide margin yet would catch any wrong term (the
#: smallest terms, e.g. w·Ω² or d_hip Ω, are ≥ 1e-3 here).
TOL = 1e-10


def lib_params(p):
    return R.RunningParams.create(**p.as_kwargs())


def random_flight_states(rng, n):
    th_c = rng.uniform(-0.8, 0.8, n)
    return np.stack([rng.uniform(0.5, 1.5, n), rng.uniform(-1, 1, n), th_c,
                     th_c + np.pi + rng.uniform(-1.0, 1.0, n), rng.uniform(-2, 2, n),
                     rng.uniform(-1, 3, n), rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)], axis=1)


def random_stance_states(rng, n, p):
    th_c = rng.uniform(-0.8, 0.8, n)
    om_c = rng.uniform(-3, 3, n)
    return np.stack([p.R * th_c + rng.uniform(-0.1, 0.1, n), th_c,
                     th_c + np.pi + rng.uniform(-1.0, 1.0, n), rng.uniform(0.6, 1.1, n),
                     p.R * om_c,  # rolling: ẏ_c = R Ω_C
                     om_c, rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)], axis=1)


@pytest.fixture(scope="module")
def lib_fns():
    return dict(
        flight=jax.jit(jax.vmap(dyn.flight_vector_field, in_axes=(0, None))),
        stance=jax.jit(jax.vmap(dyn.stance_vector_field, in_axes=(0, None))),
        force=jax.jit(jax.vmap(dyn.contact_force, in_axes=(0, None))),
        e_flight=jax.jit(jax.vmap(dyn.flight_energy, in_axes=(0, None))),
        e_stance=jax.jit(jax.vmap(dyn.stance_energy, in_axes=(0, None))),
        landing=jax.jit(jax.vmap(st.landing, in_axes=(0, None))),
    )


def assert_close(lib, ref, tol=TOL, what=""):
    lib, ref = np.asarray(lib), np.asarray(ref)
    err = np.max(np.abs(lib - ref) / (1.0 + np.abs(ref)))
    assert err < tol, f"{what}: max relative error {err:.3e}\nlib={lib}\nref={ref}"


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_flight_accelerations_match_eq63(lib_fns, k):
    p = PARAM_SETS[k]
    xs = random_flight_states(np.random.default_rng(k), N_STATES)
    lib = np.asarray(lib_fns["flight"](jnp.asarray(xs), lib_params(p)))
    ref = np.array([ap.flight_accelerations(x, p) for x in xs])
    assert_close(lib[:, :4], xs[:, 4:], what="flight: ẋ = velocities")
    assert_close(lib[:, 4:], ref, what=f"flight accelerations, params {k}")


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_stance_accelerations_match_eq80(lib_fns, k):
    p = PARAM_SETS[k]
    xs = random_stance_states(np.random.default_rng(10 + k), N_STATES, p)
    lib = np.asarray(lib_fns["stance"](jnp.asarray(xs), lib_params(p)))
    ref = np.array([ap.stance_accelerations(x, p) for x in xs])
    assert_close(lib[:, :4], xs[:, 4:], what="stance: ẋ = velocities")
    assert_close(lib[:, 4:], ref, what=f"stance accelerations, params {k}")


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_contact_force_matches_eq41_eq70(lib_fns, k):
    p = PARAM_SETS[k]
    xs = random_stance_states(np.random.default_rng(20 + k), N_STATES, p)
    lib = np.asarray(lib_fns["force"](jnp.asarray(xs), lib_params(p)))
    ref = np.array([ap.stance_contact_force(x, p) for x in xs])
    assert_close(lib, ref, what=f"contact force, params {k}")
    # and its axial component is the leg spring force (eq 71)
    for x, f in zip(xs, lib):
        fl = ap.f_leg(x[1], x[3], x[7], p)
        axial = f @ np.array([np.cos(x[1]), np.sin(x[1])])
        assert abs(axial - fl) < TOL * (1 + abs(fl))


def test_eq80_rederived_from_eq56_eq70_eq71():
    """Eq 80 as printed equals the elimination of V̇_CM between eqs 56, 70 and 71.

    Independently of eq 80: guess-free, solve the 3 linear equations (56 row 1, 56 row 2, 71)
    for (Ω̇_C, Ω̇_F, l̈_C) by evaluating them as affine functions of the unknowns.
    """
    for k, p in enumerate(PARAM_SETS):
        xs = random_stance_states(np.random.default_rng(30 + k), 8, p)
        for x in xs:
            th_c, th_f, l_c, om_c, om_f, ld = x[1], x[2], x[3], x[5], x[6], x[7]
            rc, rf, rp = ap.r_hc(th_c, p), ap.r_hf(th_f, p), ap.r_ph(th_c, l_c, p)
            xc = np.array([np.cos(th_c), np.sin(th_c)])
            yc = np.array([-np.sin(th_c), np.cos(th_c)])
            a, b = rp + p.m * rc, p.m * rf
            g = ap.g_vec(p)
            ih = ap.flight_inertia(th_c, th_f, p)
            th = ap.t_hip(th_c, th_f, om_c, om_f, p)

            def residual(u):
                dom_c, dom_f, ldd = u
                vdot = (xc * ldd + 2 * yc * ld * om_c + ap.omega_cross(dom_c, a)
                        + ap.omega_cross(dom_f, b) - (a - np.array([p.R, 0.0])) * om_c**2
                        - b * om_f**2)  # eq 70
                lhs = ih @ np.array([dom_c, dom_f]) + np.array(
                    [p.m**2 * ap.cross(rc, rf) * om_f**2, p.m**2 * ap.cross(rf, rc) * om_c**2])
                rhs = np.array([ap.cross(a, g - vdot) + th + p.T_T, ap.cross(b, g - vdot) - th])
                return np.concatenate([lhs - rhs,  # eq 56 (T_T on the stance leg, §8.1)
                                       [vdot @ xc - g @ xc - ap.f_leg(th_c, l_c, ld, p)]])  # 71

            r0 = residual(np.zeros(3))
            J = np.stack([residual(e) - r0 for e in np.eye(3)], axis=1)  # affine in u
            u = np.linalg.solve(J, -r0)
            assert_close(ap.stance_accelerations(x, p)[1:], u, 1e-11, "eq 80 vs eqs 56+70+71")


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_energy_functions_match_first_principles(lib_fns, k):
    p = PARAM_SETS[k]
    rng = np.random.default_rng(40 + k)
    xf = random_flight_states(rng, N_STATES)
    xs = random_stance_states(rng, N_STATES, p)
    pl = lib_params(p)
    assert_close(lib_fns["e_flight"](jnp.asarray(xf), pl), [ap.flight_energy(x, p) for x in xf],
                 what="flight energy")
    assert_close(lib_fns["e_stance"](jnp.asarray(xs), pl), [ap.stance_energy(x, p) for x in xs],
                 what="stance energy")


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_landing_impulse_matches_eq90(lib_fns, k):
    """Post-impact rates (eq 90), the impulse (normal to the new stance leg, eq 88; signed by its
    surface-normal component) and the kinetic-energy loss, from the appendix-F formulas."""
    p = PARAM_SETS[k]
    xf = random_flight_states(np.random.default_rng(50 + k), N_STATES)
    xs_plus, impulse, loss, landing_state = (np.asarray(a) for a in
                                             lib_fns["landing"](jnp.asarray(xf), lib_params(p)))
    for i, x in enumerate(xf):
        # relabel: the landing (old swing) leg becomes C
        th_c, th_f = x[3] - np.pi, x[2] + np.pi
        v_minus = ap.flight_cm_velocity(x, p)
        om_c, om_f, ld = ap.landing_velocities(th_c, th_f, x[7], x[6], v_minus, p)
        assert_close(xs_plus[i, [1, 2]], [th_c, th_f], what="landing angles")
        assert_close(xs_plus[i, 3], 1.0 + p.l_theta * th_c, what="lands at l_zf (eq 16)")
        assert_close(xs_plus[i, 5:8], [om_c, om_f, ld], what=f"eq 90, params {k}")
        assert_close(xs_plus[i, 4], p.R * om_c, what="rolling after landing")
        l_c = 1.0 + p.l_theta * th_c
        v_plus = ap.stance_cm_velocity(th_c, th_f, l_c, om_c, om_f, ld, p)
        P = v_plus - v_minus
        xc = np.array([np.cos(th_c), np.sin(th_c)])
        assert abs(P @ xc) < TOL * (1 + np.linalg.norm(P)), "impulse must be normal to the leg"
        assert_close(impulse[i], np.linalg.norm(P) * np.sign(P[0]), what="signed impulse")
        # loss = KE⁻ − KE⁺ (the configuration does not change during the impulse)
        ke_plus = ap.kinetic_energy(ap.stance_to_flight_state(xs_plus[i], p), p)
        assert_close(loss[i], ap.kinetic_energy(x, p) - ke_plus, what="impulse loss")
        assert loss[i] > -1e-12, "an inelastic impact cannot add energy"
        # pre-impact state in stance variables: the old rates relabelled, and l̇_C from the
        # contact condition ẋ_H = −(l_C − R) sin θ_C Ω_C + l̇_C cos θ_C (cf. eq 84)
        ld_minus = (x[4] + (l_c - p.R) * np.sin(th_c) * x[7]) / np.cos(th_c)
        assert_close(landing_state[i], [th_c, th_f, x[7], x[6], ld_minus], what="landing_state")


@pytest.mark.parametrize("k", range(len(PARAM_SETS)))
def test_closed_form_terms_match_lagrangian_reference(k):
    """flight_terms / stance_terms (hot path) vs LagrangianReference (autodiff of the body
    positions) — M, b and the generalised forces, in both charts."""
    p = PARAM_SETS[k]
    pl = lib_params(p)
    rng = np.random.default_rng(60 + k)

    def flight_pair(x):
        q, qd = x[:4], x[4:]
        ref = dyn.LagrangianReference(dyn.chart_flight, q, qd, pl)
        M, b, Q = dyn.flight_terms(q, qd, pl)
        return (M, b, Q), (ref.M, ref.b, ref.forces(stance=False))

    def stance_pair(x):
        q, qd = x[:4], x[4:]
        ref = dyn.LagrangianReference(dyn.chart_stance, q, qd, pl)
        M, b, Q, f_leg = dyn.stance_terms(q, qd, pl)
        q_ref = ref.forces(stance=True) + jnp.array([0.0, 0.0, 0.0, 1.0]) * f_leg
        return (M, b, Q), (ref.M, ref.b, q_ref)

    for pair, xs in ((flight_pair, random_flight_states(rng, 4)),
                     (stance_pair, random_stance_states(rng, 4, p))):
        lib, ref = jax.jit(jax.vmap(pair))(jnp.asarray(xs))
        for name, a, b in zip(("M", "b", "Q"), lib, ref):
            assert_close(a, b, 1e-12, f"{pair.__name__} {name}")
