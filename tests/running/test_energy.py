"""Energy bookkeeping of the stride (item 2 of the test plan).

With d_leg = d_hip = l_theta = T_T = 0 the only loss is the landing impulse (§7.2), so

* within each phase the mechanical energy is constant (checked by integrating each phase
  with the hybrid layer and evaluating the energy with the first-principles formula of
  :mod:`mcgeer_appendix`, independent of the library's energy functions);
* over a stride, ``energy_change + impulse_loss = 0`` on level ground; on a slope the energies
  are measured in each take-off's own frame, which moves downhill by Δ between the two
  take-offs, so ``energy_change − Δ sin γ + impulse_loss = 0``;
* with damping, ``energy_change + impulse_loss < 0``.

Tolerance: the library's default integrator (fixed-step dopri8) has a per-stride state error
of ~2e-10 (``StrideOptions`` docstring); an energy drift of that order is expected, and 1e-8 is
used — two orders of magnitude of margin, yet 1e4 times smaller than the impulse losses
(1e-5 … 1e-2) that the test must resolve.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
import mcgeer_appendix as ap
from jaxgait import running as R
from jaxgait.hybrid import integrate_phase
from jaxgait.running import _dynamics as dyn
from jaxgait.running import _stride as st
from running_helpers import stack_params

ENERGY_TOL = 1e-8

#: generic take-off states near the default cycle (not cycles: landing impulses ≠ 0)
GENERIC_STATES = np.array([
    [0.40, 2.70, 1.50, -1.00, 0.80],
    [0.45, 2.60, 1.70, -1.40, 0.95],
    [0.50, 2.55, 1.60, -1.10, 0.85],
    [0.42, 2.70, 1.55, -1.30, 0.70],
    [0.45, 2.63587, 1.64802, -1.21773, 0.89712],  # ≈ the default cycle
    [0.35, 2.75, 1.40, -0.90, 0.75],
    [0.48, 2.62, 1.75, -1.25, 1.00],
    [0.44, 2.66, 1.62, -1.18, 0.88],
])
CONSERVATIVE_PARAMS = [{}, {}, {"R": 0.1}, {"R": 0.2, "c": 0.5}, {}, {"w": 0.05},
                       {"K_hip": 0.3, "m_T": 0.6}, {"w": -0.05, "R": 0.05}]


def own_frame_hip_y(x, p):
    """Hip position along the ground relative to the stance's midstance contact point:
    y_c = R θ_C (eq 66) plus (l_C − R) sin θ_C, with l_C = l_zf = 1 at take-off (d_leg = 0)."""
    return p.R * x[0] + (1.0 - p.R) * np.sin(x[0])


def test_default_cycle_has_no_loss(default_cycle):
    r = default_cycle.stride
    # the cycle is conservative: zero impulse (§3), zero loss, zero energy change, γ = 0
    assert abs(float(r.impulse)) < 1e-8
    assert abs(float(r.impulse_loss)) < ENERGY_TOL
    assert abs(float(r.energy_change)) < ENERGY_TOL
    assert abs(float(default_cycle.gamma)) < 1e-8


def test_level_ground_loss_is_the_impulse(stride_batch):
    params = stack_params(CONSERVATIVE_PARAMS)
    res = stride_batch(jnp.asarray(GENERIC_STATES), params)
    # OK, or flagged NEGATIVE_IMPULSE (a flag: the numbers are valid)
    assert np.all(np.isin(np.asarray(res.status), [0, 5])), res.status
    loss = np.asarray(res.impulse_loss)
    de = np.asarray(res.energy_change)
    # non-vacuous: most of these strides do lose energy in the impulse
    assert np.sum(loss > 1e-6) >= 5, loss
    assert np.all(loss > -1e-12)
    np.testing.assert_allclose(de + loss, 0.0, atol=ENERGY_TOL)
    # and energy_change agrees with the first-principles energy of the two take-off states
    for i, (x, x1) in enumerate(zip(GENERIC_STATES, np.asarray(res.state))):
        p = ap.P(**{k: float(np.asarray(getattr(params, k))[i]) for k in ap.P().as_kwargs()})

        def e(x):
            xs = np.array([p.R * x[0], x[0], x[1], 1.0, p.R * x[2], x[2], x[3], x[4]])
            return ap.stance_energy(xs, p)

        assert abs((e(x1) - e(x)) - de[i]) < 1e-10


def test_slope_energy_balance(stride_batch):
    """On a slope the frame moves Δ = s − (y_rel(x1) − y_rel(x0)) downhill: gravity work Δ sin γ."""
    gammas = [0.1, -0.1, 0.2, 0.05, -0.2, 0.15, 0.3, -0.05]
    params = stack_params([dict(d, gamma=g) for d, g in zip(CONSERVATIVE_PARAMS, gammas)])
    res = stride_batch(jnp.asarray(GENERIC_STATES), params)
    ok = np.isin(np.asarray(res.status), [0, 5])  # a negative impulse is a flag; numbers valid
    assert ok.sum() >= 6
    for i in np.flatnonzero(ok):
        p = ap.P(**{k: float(np.asarray(getattr(params, k))[i]) for k in ap.P().as_kwargs()})
        x0, x1 = GENERIC_STATES[i], np.asarray(res.state)[i]
        delta = float(res.s[i]) - (own_frame_hip_y(x1, p) - own_frame_hip_y(x0, p))
        balance = float(res.energy_change[i]) - delta * np.sin(p.gamma) + float(res.impulse_loss[i])
        assert abs(balance) < ENERGY_TOL, (i, balance)
        # the library's gravity_work is D sin γ, D the distance between successive midstance
        # contact points (= Δ here, = s on a cycle)
        assert abs(float(res.gravity_work[i]) - delta * np.sin(p.gamma)) < 1e-10


def test_damping_dissipates(stride_batch):
    # zeta = 0.06 (the paper's Raibert-hopper damping ratio, §7.3) is d_leg = 0.06 sqrt(4 K_leg)
    extra = [{"d_leg": 0.3}, {"d_leg": 1.0}, {"d_hip": 0.01}, {"d_hip": 0.05},
             {"d_leg": 0.5, "d_hip": 0.02}, {"d_leg": 0.06 * np.sqrt(4 * 20.0)}, {"d_leg": 0.1},
             {"d_hip": 0.002}]
    params = stack_params([dict(d, **e) for d, e in zip(CONSERVATIVE_PARAMS, extra)])
    res = stride_batch(jnp.asarray(GENERIC_STATES), params)
    ok = np.isin(np.asarray(res.status), [0, 5])
    assert ok.sum() >= 6
    net = np.asarray(res.energy_change + res.impulse_loss)[ok]
    assert np.all(net < -1e-6), net


LEDGER_CASES = [
    {"d_leg": 0.3}, {"d_hip": 0.02}, {"l_theta": 0.1}, {"l_theta": -0.1, "w": -0.05},
    {"T_T": 0.05}, {"T_T": -0.05, "gamma": 0.1}, {"d_leg": 0.5, "d_hip": 0.01, "R": 0.1},
    {"d_leg": 0.2, "d_hip": 0.01, "l_theta": 0.05, "T_T": 0.02, "gamma": -0.1, "R": 0.2,
     "w": 0.05},
]


def test_energy_ledger_closes(stride_batch):
    """The per-stride ledger (powers integrated alongside the motion) accounts for the energy
    change computed from the two take-off states: closure ≈ 0; dampers only remove energy;
    terms whose parameter is zero vanish."""
    params = stack_params(LEDGER_CASES)
    res = stride_batch(jnp.asarray(GENERIC_STATES), params)
    ok = np.isin(np.asarray(res.status), [0, 5])
    assert ok.sum() >= 6, res.status
    led = {k: np.asarray(v) for k, v in res.energy.items()}
    np.testing.assert_allclose(led["closure"][ok], 0.0, atol=ENERGY_TOL)
    assert np.all(led["hip_damping"] <= 0) and np.all(led["leg_damping"] <= 0)
    np.testing.assert_allclose(led["landing_impulse"], -np.asarray(res.impulse_loss), atol=0)
    for name, field in (("hip_damping", "d_hip"), ("leg_damping", "d_leg"),
                        ("thrust", "l_theta"), ("torso_torque", "T_T")):
        zero = np.asarray(getattr(params, field)) == 0
        np.testing.assert_array_equal(led[name][zero], 0.0)
        assert np.all(np.abs(led[name][~zero & ok]) > 1e-7), name


@pytest.fixture(scope="module")
def phase_fns():
    opts = R.StrideOptions()
    fl = jax.jit(lambda x, p: integrate_phase(st.FLIGHT, x, p, opts.flight))
    stc = jax.jit(lambda x, p: integrate_phase(st.STANCE, x, p, opts.stance))
    prep = jax.jit(lambda x, p: st.stance_to_flight(st.takeoff_to_stance(x, p), p))
    land = jax.jit(lambda x, p: st.landing(x, p)[0])
    return fl, stc, prep, land


@pytest.mark.parametrize("kw", [{}, {"R": 0.2, "w": 0.08, "gamma": 0.15},
                                {"gamma": -0.25, "K_hip": 0.4, "c": 0.3, "r_gyr": 0.1}])
def test_energy_conserved_within_phases(phase_fns, kw):
    fl, stc, prep, land = phase_fns
    p = R.RunningParams.create(**kw)
    pa = ap.P(**kw)
    x0 = jnp.asarray(GENERIC_STATES[0])
    xf0 = prep(x0, p)
    f = fl(xf0, p)
    assert int(f.status) == 0 and int(f.event) == 0, "flight must end at foot strike"
    xf0n, xf1n = np.asarray(xf0), np.asarray(f.x)
    assert abs(ap.flight_energy(xf1n, pa) - ap.flight_energy(xf0n, pa)) < ENERGY_TOL
    assert abs(float(dyn.flight_energy(f.x, p) - dyn.flight_energy(xf0, p))) < ENERGY_TOL
    # the event is located on the guard: swing foot exactly on the ground (Newton to ~1e-15)
    assert abs(float(dyn.swing_foot_height(f.x, p))) < 1e-11
    xs0 = land(f.x, p)
    s = stc(xs0, p)
    assert int(s.status) == 0 and int(s.event) == 0, "stance must end at take-off"
    xs0n, xs1n = np.asarray(xs0), np.asarray(s.x)
    assert abs(ap.stance_energy(xs1n, pa) - ap.stance_energy(xs0n, pa)) < ENERGY_TOL
    assert abs(float(dyn.stance_energy(s.x, p) - dyn.stance_energy(xs0, p))) < ENERGY_TOL
    assert abs(ap.f_leg(xs1n[1], xs1n[3], xs1n[7], pa)) < 1e-10  # take-off: F_leg = 0
    # rolling constraint preserved by the integrator: y_c − R θ_C constant
    assert abs((xs1n[0] - pa.R * xs1n[1]) - (xs0n[0] - pa.R * xs0n[1])) < 1e-10
