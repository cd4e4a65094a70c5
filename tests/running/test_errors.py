"""Bad input and failure statuses (item 8).

Validation happens on the host (``RunningParams.create``, ``find_cycle``) and must raise a
``ValueError`` naming the offending parameter.  Inside jit nothing can raise, so each failure
mode of a stride has a documented :class:`jaxgait.Status` code.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait
from jaxgait import Status
from jaxgait._status import is_fatal
from jaxgait.running import RunningStatus
from jaxgait import running as R
from jaxgait.running import _stride as st
from running_helpers import BATCH, stack_params


# ------------------------------------------------------------------ host-side validation
@pytest.mark.parametrize("kw, name", [
    ({"K_leg": -1.0}, "K_leg"),
    ({"K_leg": 0.0}, "K_leg"),
    ({"K_hip": -0.1}, "K_hip"),
    ({"m_T": 1.0}, "m_T"),
    ({"c": 1.5}, "c"),
    ({"R": 1.0}, "R"),
    ({"w": 1.0}, "w"),
    ({"d_leg": -1e-3}, "d_leg"),
    ({"mu": 0.0}, "mu"),
    ({"gamma": math.pi / 2}, "gamma"),
    ({"gamma": -2.0}, "gamma"),
    ({"K_hip": float("nan")}, "K_hip"),
    ({"gamma": float("nan")}, "gamma"),
    ({"T_T": float("inf")}, "T_T"),
    ({"l_theta": 1.0}, "l_theta"),
    ({"K_leg": [20.0, -3.0]}, "K_leg"),  # one bad element of a batch
    ({"zeta": -0.1}, "zeta"),
])
def test_create_rejects_out_of_range(kw, name):
    with pytest.raises(ValueError, match=name):
        R.RunningParams.create(**kw)


def test_create_rejects_unknown_names():
    with pytest.raises(ValueError, match="K_knee"):
        R.RunningParams.create(K_knee=1.0)
    with pytest.raises(ValueError, match="zeta|d_leg"):
        R.RunningParams.create(zeta=0.1, d_leg=0.2)


@pytest.mark.parametrize("kw", [
    {"K_leg": [10.0, 20.0, 30.0], "K_hip": [0.1, 0.2]},  # lengths disagree
    {"K_leg": [[10.0, 20.0]]},  # 2-D
])
def test_create_rejects_bad_batch_shapes(kw):
    with pytest.raises(ValueError, match="shape"):
        R.RunningParams.create(**kw)


def test_create_accepts_edges_and_zeta():
    p = R.RunningParams.create(mu=np.inf, K_hip=0.0, R=0.0, c=1.0, zeta=0.06)
    assert float(p.d_leg) == pytest.approx(0.06 * math.sqrt(4 * 20.0))
    b = R.RunningParams.create(K_leg=[10.0, 20.0], K_hip=0.3)
    assert b.batch_shape == (2,) and np.all(np.asarray(b.K_hip) == 0.3)


@pytest.mark.parametrize("theta", [2.0, 0.0, -0.1, math.pi / 2, float("nan"), [0.4, 1.7]])
def test_find_cycle_rejects_bad_theta(theta):
    with pytest.raises(ValueError, match="theta_ct"):
        R.find_cycle(theta_ct=theta)


def test_find_cycle_rejects_disagreeing_batch_sizes():
    params = R.RunningParams.create(K_leg=[10.0, 20.0, 30.0])
    with pytest.raises(ValueError, match="batch"):
        R.find_cycle(params, theta_ct=[0.4, 0.45])
    with pytest.raises(ValueError, match="batch"):
        R.find_cycle(params, guess=np.zeros((2, 5)) + [0.45, 2.6, 1.6, -1.2, 0.9])


def test_find_cycle_rejects_non_finite_guess_and_bad_chunk():
    with pytest.raises(ValueError, match="guess"):
        R.find_cycle(guess=[0.45, np.nan, 1.6, -1.2, 0.9])
    with pytest.raises(ValueError, match="chunk_size"):
        R.find_cycle(chunk_size=0)


def test_find_cycle_rejects_wrong_guess_length():
    with pytest.raises(ValueError, match="guess"):
        R.find_cycle(guess=[0.45, 2.6, 1.6, -1.2])


@pytest.mark.parametrize("kw, name", [
    ({"K_leg": []}, "K_leg"),  # was accepted, then IndexError inside find_cycle
    ({"K_hip": None}, "K_hip"),  # was "K_hip must not be NaN"
    ({"m_T": "heavy"}, "m_T"),  # was numpy's "could not convert string to float"
])
def test_create_names_unusable_values(kw, name):
    with pytest.raises(ValueError, match=name) as err:
        R.RunningParams.create(**kw)
    assert "NaN" not in str(err.value)


def test_stride_refuses_batches_and_points_to_vmap():
    """``stride`` maps one state with one parameter set; a batch is refused up front (before
    tracing the phases) with the way to do it, under jit too."""
    x = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
    batch = R.RunningParams.create(K_leg=[10.0, 20.0])
    with pytest.raises(ValueError, match="vmap"):
        R.stride(x, batch)
    with pytest.raises(ValueError, match="vmap"):
        jax.jit(R.stride)(x, batch)
    with pytest.raises(ValueError, match="vmap"):
        R.stride(jnp.stack([x, x]), R.default_params())


@pytest.mark.parametrize("kw, name", [
    ({"gamma_guess": float("nan")}, "gamma_guess"),
    ({"gamma_guess": [0.0, float("nan")]}, "gamma_guess"),
    ({"speed_guess": float("nan")}, "speed_guess"),
    ({"ldot_guess": float("inf")}, "ldot_guess"),
])
def test_find_cycle_refuses_non_finite_guesses(kw, name):
    with pytest.raises(ValueError, match=name):
        R.find_cycle(**kw)


def test_find_cycle_takes_numpy_integer_chunk_size():
    """``chunk_size=np.int64(64)`` is an integer: it passes validation (the error raised is
    the later one, about the guess), while a float or a bool is refused."""
    with pytest.raises(ValueError, match="guess must be finite"):
        R.find_cycle(chunk_size=np.int64(64), guess=[0.45, np.nan, 1.6, -1.2, 0.9])
    for bad in (64.0, True, np.float64(64)):
        with pytest.raises(ValueError, match="chunk_size"):
            R.find_cycle(chunk_size=bad)


def test_replace_validates_concrete_values():
    with pytest.raises(ValueError, match="K_leg"):
        R.default_params().replace(K_leg=-1.0)


def test_foot_mass_enters_only_the_ledger(stride_fn):
    """m_f is documented as an estimate (eq 10) not fed back into the dynamics."""
    x = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
    a = stride_fn(x, R.default_params())
    b = stride_fn(x, R.RunningParams.create(m_f=0.5))
    np.testing.assert_array_equal(np.asarray(a.state), np.asarray(b.state))
    assert float(b.energy["foot_mass"]) == pytest.approx(-0.5 * 0.5 * 0.89712**2, rel=1e-12)


# ------------------------------------------------------------------ failure statuses
FAIL_STATES = np.array([
    [0.45, 2.63587, 1.64802, -1.21773, 0.89712],  # OK (the cycle)
    [0.45, np.pi - 0.45, 1.0, -1.0, 10.0],  # shot upward: no landing within max_time = 6
    [0.45, 1.0, 0.0, 0.0, -3.0],  # swing foot above the hip, falling: the hip lands first
    # θ_F > π − θ_C: swing foot 0.02 below ground at take-off, stride otherwise complete
    # (at θ_F = π − θ_C + 0.2 the hip then reaches the ground: that stride fails, 'fell')
    [0.45, np.pi - 0.45 + 0.05, 1.6, -1.2, 0.9],
    [0.45, 2.63587, 1.64802, -1.21773, 0.89712],  # + hip damping: lands with forward speed
    [0.45, 2.63587, 1.64802, np.nan, 0.89712],  # NaN
    [0.45, 2.63587, 1.64802, -1.21773, np.inf],  # inf
    [0.10, np.pi - 0.10, 0.05, -0.05, 0.05],  # creeps onto a very soft leg: collapses
])
FAIL_PARAMS = [{}, {}, {}, {}, {"d_hip": 0.02}, {}, {}, {"K_leg": 0.5}]
EXPECTED = [Status.OK, RunningStatus.NO_LANDING, RunningStatus.FELL, RunningStatus.SWING_CLEARANCE,
            RunningStatus.NEGATIVE_IMPULSE, Status.NONFINITE, Status.NONFINITE, RunningStatus.FELL]


def test_stride_failure_statuses(stride_batch):
    res = stride_batch(jnp.asarray(FAIL_STATES), stack_params(FAIL_PARAMS))
    got = [int(s) for s in np.asarray(res.status)]
    assert got == EXPECTED, [jaxgait.status_word(s) for s in got]
    # a negative impulse is a flag: the numbers are still valid and the impulse really is < 0
    assert float(res.impulse[4]) < st.NEGATIVE_IMPULSE_TOL
    assert np.all(np.isfinite(np.asarray(res.state[4])))
    for s in got:
        assert isinstance(jaxgait.status_word(s), str) and jaxgait.status_message(s)


def _stride_outputs(res):
    """Every float output of a batch of strides, as (B, k) NumPy columns."""
    leaves = [res.state, res.tau0, res.tau_c, res.tau_b, res.s, res.speed, res.impulse,
              res.impulse_loss, res.energy_change, res.gravity_work, res.landing_state,
              *res.energy.values()]
    return np.concatenate([np.asarray(a).reshape(len(np.asarray(res.status)), -1)
                           for a in leaves], axis=1)


def test_exploded_strides_fail(stride_batch):
    """Item 2: a stride whose numbers left a sane region — any output non-finite or beyond
    1e6 (a cycle's entries are O(1)) — carries a fatal status, never a flag or OK.  Random
    take-off states far from any cycle (|Ω|, |l̇| up to 20 on the Table 1 biped) drive the
    fixed-step stance into blow-ups of 1e3 … 1e21 within a stride; before the fix, 2 of
    these 256 came back "swing foot touches down" or "converged"."""
    rng = np.random.default_rng(1)
    n = 256
    x = np.stack([rng.uniform(0.01, 1.56, n), rng.uniform(-10, 10, n),
                  rng.uniform(-20, 20, n), rng.uniform(-20, 20, n),
                  rng.uniform(-20, 20, n)], axis=1)
    params = stack_params([{}] * BATCH)
    outs, codes = [], []
    for i in range(0, n, BATCH):
        res = stride_batch(jnp.asarray(x[i:i + BATCH]), params)
        outs.append(_stride_outputs(res))
        codes.append(np.asarray(res.status))
    out, code = np.concatenate(outs), np.concatenate(codes)
    insane = ~np.all(np.isfinite(out), axis=1) | np.any(np.abs(out) > 1e6, axis=1)
    fatal = np.asarray(is_fatal(code))
    assert insane.sum() >= 5, "the sample should contain blown-up strides"
    bad = np.flatnonzero(insane & ~fatal)
    assert bad.size == 0, [(int(i), jaxgait.status_word(code[i])) for i in bad]
    # and the converse: what is not fatal is finite and inside the bound
    assert np.all(np.isfinite(out[~fatal])) and np.all(np.abs(out[~fatal]) <= 1e6)
    # non-finite numbers without a phase failure are NONFINITE, finite blow-ups DIVERGED
    nonfinite = ~np.all(np.isfinite(out), axis=1)
    phase_ok = ~np.isin(code, [RunningStatus.NO_LANDING, RunningStatus.NO_TAKEOFF,
                               RunningStatus.FELL])
    assert np.all(code[insane & nonfinite & phase_ok] == Status.NONFINITE)
    assert np.all(code[insane & ~nonfinite & phase_ok] == Status.DIVERGED)
    assert np.any(code == Status.DIVERGED)


def _clearance(x, p):
    """The swing foot's height at take-off (leg lengths), from the model's own geometry."""
    from jaxgait.running import _dynamics as dyn
    xf = st.stance_to_flight(st.takeoff_to_stance(jnp.asarray(x, jnp.float64), p), p)
    return float(dyn.swing_foot_height(xf, p))


def test_swing_clearance_has_a_tolerance(stride_batch):
    """Item 5: the hop in place of the Table 1 biped (γ = −θ_CT = −0.45, legs along one line
    θ_F = θ_C + π, no rotation; a fixed point for every l̇_C) has its swing foot exactly on
    the ground at take-off.  Legs a rounding off parallel (|δ| ≤ 1e-11, as Newton leaves
    them) put it ±1e-12 off; that must not decide the status.  Below −1e-9 leg lengths
    (δ = −1e-6: −4e-7) it is the flag, as before."""
    p = R.default_params().replace(gamma=-0.45)
    deltas = np.array([-1e-3, -1e-6, -1e-11, -1e-13, 0.0, 1e-13, 1e-11, 1e-6])
    x = np.array([[0.45, 0.45 + np.pi + d, 0.0, 0.0, 0.8] for d in deltas])
    heights = np.array([_clearance(xi, p) for xi in x])
    assert np.any((heights < 0) & (np.abs(deltas) <= 1e-11)), heights  # old code: flag
    res = stride_batch(jnp.asarray(x), stack_params([{"gamma": -0.45}] * BATCH))
    code = np.asarray(res.status)
    expected = np.where(heights < -1e-9, RunningStatus.SWING_CLEARANCE, Status.OK)
    np.testing.assert_array_equal(code, expected, [jaxgait.status_word(c) for c in code])
    assert list(expected[:2]) == [RunningStatus.SWING_CLEARANCE] * 2
    # the near-parallel hops are fixed points (independent of the status)
    near = np.abs(deltas) <= 1e-11
    assert np.max(np.abs(np.asarray(res.state)[near] - x[near])) < 1e-10


def _solve(state0, gamma0, params):
    """One cycle solve through the front door (``find_cycle``: the work queue's Newton, the
    same iteration as ``gait.solve_cycle``): one problem runs in the queue's 2-lane programs
    of the default model, which the session's ``conservative_cycles`` (4 problems, 2 lanes a
    worker) compiles anyway — a jitted ``solve_cycle`` of its own cost this file ~40 s."""
    return R.find_cycle(params, guess=np.asarray(state0, np.float64),
                        gamma_guess=float(gamma0), progress=False)


def test_hop_in_place_converges_unflagged(conservative_cycles):
    """Item 5 at the solver: Newton from near the hop converges to it (a rounding off
    parallel legs) and reports it converged, not "swing foot touches down"."""
    p = R.default_params()
    sol = _solve([0.45, 0.45 + np.pi + 0.01, 0.01, -0.01, 0.8], -0.44, p)
    x = np.asarray(sol.state)
    # it is the hop: γ = −θ_CT, legs parallel, no rotation (checked from the state)
    assert abs(float(sol.gamma) + 0.45) < 1e-9
    assert abs(x[1] - x[0] - np.pi) < 1e-9 and np.all(np.abs(x[2:4]) < 1e-9)
    assert abs(_clearance(x, p.replace(gamma=float(sol.gamma)))) < 1e-9
    assert int(sol.status) == Status.OK, jaxgait.status_word(int(sol.status))
    assert R.RunningModel.gait_names[int(sol.gait)] == "hopping in place"


def test_negative_impulse_sign_convention():
    """Directly: the impulse that stops the landing foot is normal to the new stance leg, so
    it is ∓|P| ŷ_C with ŷ_C = (−sin θ_C, cos θ_C) (up-and-forward for a leg ahead of the hip).
    A foot arriving with velocity along +ŷ_C (excess forward speed, §7.3) must be stopped by a
    pull (impulse < 0); along −ŷ_C it is pushed (impulse > 0).  Built at the landing instant
    with the new stance leg at θ_C = −0.4, the hip at rest, only the landing leg rotating."""
    p = R.default_params()
    th_new = -0.4
    y_c = np.array([-np.sin(th_new), np.cos(th_new)])
    for om_land in (+1.0, -1.0, +0.3, -2.0):
        th_f_old = th_new + np.pi  # old labels: the landing leg is the swing leg F
        xf = jnp.array([np.cos(th_new), 0.0, 0.3, th_f_old, 0.0, 0.0, 0.0, om_land])
        # foot point (R = 0) at hip + l_zf (cos θ_F, sin θ_F): velocity Ω_F × r (hip at rest)
        r_foot = np.array([np.cos(th_f_old), np.sin(th_f_old)])
        v_foot = om_land * np.array([-r_foot[1], r_foot[0]])
        v_normal = v_foot @ y_c
        _, impulse, loss, _ = st.landing(xf, p)
        assert np.sign(float(impulse)) == -np.sign(v_normal), (om_land, float(impulse))
        assert float(loss) > 0


def test_cycle_statuses(conservative_cycles):
    p = R.default_params()
    # a guess whose first stride already fails reports that stride's failure (documented)
    bad = _solve([0.45, np.pi - 0.45, 1.6, -1.6, 10.0], 0.0, p)
    assert int(bad.status) == RunningStatus.NO_LANDING
    # hip damping without offset trips the passive cycle (§7.3, fig. 11): no OK cycle
    for d_hip in (0.005, 0.02):
        s = _solve([0.45, np.pi - 0.45, 1.6, -1.6, 0.8], 0.0, p.replace(d_hip=d_hip))
        assert int(s.status) != Status.OK or float(s.stride.impulse) >= st.NEGATIVE_IMPULSE_TOL


def test_converged_slope_is_admissible(default_cycle):
    """Newton started at the default cycle with γ0 = 2π (the same physical slope) converges at
    once and is reported OK with γ = 2π — a value RunningParams.create would reject.  (The
    fuzz found the same thing from a random guess: γ = 38.5 ≡ 0.85 mod 2π.)"""
    sol = _solve(default_cycle.state, 2 * math.pi, R.default_params())
    if int(sol.status) == Status.OK:
        assert abs(float(sol.gamma)) < math.pi / 2, float(sol.gamma)


def test_newton_options_are_validated():
    with pytest.raises(ValueError, match="coarse_tol"):
        R.NewtonOptions(tol=1e-6, coarse_tol=1e-7)
    with pytest.raises(ValueError, match="coarse_dt_scale"):
        R.StrideOptions(coarse_dt_scale=0.5)
