"""Finite friction (McGeer 1989 §11, appendices D–E): stick/slip stance, 6-state stride map.

One batched cycle solve (μ = 0.3, 0.6, ∞ and the range 0.25 … 1000 in the Coulomb contact
model, plus one lane whose Jacobian is checked) and one jitted stride are compiled once per
module and shared by the tests.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status
from jaxgait.running import (FRICTION_OPTIONS, Coulomb, RunningParams, StrideOptions, ZeroSlip,
                             find_cycle, slip_sequence_string, stride)
from jaxgait.running._contact import landing
from jaxgait._compile import jit as _jit

#: lanes 0–2: the original μ = 0.3, 0.6, ∞; lanes 3–: the range test (RANGE)
RANGE = np.array([0.25, 1.0, 2.05, 3.0, 10.0, 1000.0])
MUS = np.concatenate([[0.3, 0.6, np.inf], RANGE])
#: at F_leg = 0 (landing and take-off) the sticking force is normal to the leg (the massless
#: leg carries no axial force), so |F_y/F_x| = |cot θ_C|: the zero-slip cycle (θ_CT = 0.45)
#: is a Coulomb cycle exactly when μ ≥ cot 0.45 ≈ 2.07
MU_STICK = 1.0 / np.tan(0.45)


@pytest.fixture(scope="module")
def friction_stride():
    """``jit(stride)`` with the friction options, params traced (compiled once, for one lane
    as the library compiles its small programs: without LLVM optimisation; the same map to
    rounding, far below the tolerances of the checks that use it; the saving measured small,
    the test that first compiles it took 20.6 s before, 20.8 s after, on an idle machine)."""
    return _jit(lambda x, p: stride(x, p, FRICTION_OPTIONS), lanes=1)


#: an extra lane of the batched solve, used only for its Jacobian (see
#: test_jacobian_matches_finite_differences_with_switching): μ = 0.3 with stance thrust
#: l_θ = 0.02, a cycle (up a slope, γ ≈ −0.021) whose foot lands sliding forward clearly
SWITCHING = dict(mu=0.3, l_theta=0.02)


@pytest.fixture(scope="module")
def friction_solve():
    """The batched solve: lanes 0 … len(MUS) − 1 the cycles tested here, the last lane the
    SWITCHING set (one compiled program serves the cycles and the Jacobian check).

    Through the front door, ``find_cycle``'s ``"while"`` driver (each chunk one vmapped
    ``gait.solve_cycle`` of ``RunningModel(FRICTION_OPTIONS)``, the same iteration as a
    jitted one of its own) in chunks of 8 lanes: two calls of one program compiled, as the
    library compiles its programs of ≤ 8 lanes, without LLVM optimisation (this fixture
    ~100 s of CPU against ~150 s for the bespoke 10-lane ``jit(vmap(solve_cycle))`` it
    replaces, measured on a loaded 2-core machine; the cycles agree with the work queue's
    to 2e-14)."""
    l_theta = np.zeros(len(MUS) + 1)
    l_theta[-1] = SWITCHING["l_theta"]
    params = RunningParams.create(mu=np.append(MUS, SWITCHING["mu"]), l_theta=l_theta)
    guess = np.array([0.45, 2.6359, 1.648, -1.2177, 0.8971, 0.0])
    sol = find_cycle(params, 0.45, guess=guess, gamma_guess=0.0,
                     stride_options=FRICTION_OPTIONS, driver="while", chunk_size=8,
                     progress=False)
    return params, sol


@pytest.fixture(scope="module")
def friction_cycles(friction_solve):
    params, sol = friction_solve
    return jax.tree.map(lambda a: a[:len(MUS)], (params, sol))


def test_cycles_converge_with_slip(friction_cycles):
    _, sol = friction_cycles
    assert np.all(np.asarray(sol.status) == Status.OK), np.asarray(sol.status)
    seqs = [slip_sequence_string(s) for s in np.asarray(sol.stride.slip_sequence)]
    # finite μ: the foot slides after landing (no impulse is possible), then sticks
    assert "S" in seqs[0] and ("F" in seqs[0] or "B" in seqs[0])
    # μ = ∞ inside the friction model: the foot sticks; it lands (to Newton tolerance) at
    # rest, either with an impulse (landing speed < 0) or after a forward slip of a few
    # nanoseconds (landing speed > 0, no impulse: the ground cannot pull)
    assert seqs[2] in ("S", "F S"), seqs[2]


def test_mu_to_infinity_recovers_zero_slip(friction_cycles, default_cycle):
    """As μ grows the finite-friction cycle approaches the zero-slip one; at μ = ∞ the
    friction model *is* the zero-slip model (to Newton tolerance, 1e-9)."""
    _, sol = friction_cycles
    ref = np.asarray(default_cycle.state)
    d = np.abs(np.asarray(sol.state)[:3, :5] - ref).max(axis=1)
    assert d[0] > d[1] > d[2]
    assert d[2] < 1e-9
    assert abs(float(np.asarray(sol.state)[2, 5])) < 1e-12  # no slip at take-off


def test_energy_ledger_closes_with_friction(friction_cycles):
    """Σ ledger = ΔE to integration tolerance (1e-8: the slip phases are short and stiff,
    and the fixed 0.01 step with 12 event iterations gives ~1e-10 here); friction work ≤ 0
    and, on a cycle, balances the gravity work (γ > 0 sustains the frictional loss)."""
    _, sol = friction_cycles
    e = sol.stride.energy
    assert np.all(np.abs(np.asarray(e["closure"])) < 1e-8)
    fr = np.asarray(e["friction"])
    # μ = ∞: no slip but possibly a landing slip of ~1e-9 s at ~1e-10 speed (work ~1e-25)
    assert np.all(fr[:2] < 0) and abs(fr[2]) < 1e-15
    np.testing.assert_allclose(np.asarray(e["gravity"])[:2], -fr[:2], rtol=1e-3, atol=1e-9)
    assert np.all(np.asarray(sol.gamma)[:2] > 0)


def test_slip_mode_labelled(friction_cycles):
    _, sol = friction_cycles
    labels = np.asarray(sol.modes.labels)
    assert np.all(np.sum(labels == 3, axis=1) == 1)  # exactly one slip mode
    assert np.all(np.sum(labels == 0, axis=1) == 1)  # and one speed mode


def test_jacobian_matches_finite_differences_with_switching(friction_solve, friction_stride):
    """∇S (6×6) through stick/slip switches vs central differences, away from grazing.

    The Jacobian is the solver's ∇S at the SWITCHING lane's cycle (μ = 0.3, stance thrust
    l_θ = 0.02: forward-mode autodiff through the friction stride, event times and stick/slip
    switches included, evaluated by the batched solve itself — no program of its own).  There
    the foot lands sliding forward clearly (v_foot ≈ 0.22) and the sequence F S F is
    unchanged under ±1e-4 perturbations of every take-off variable (checked below), so S is
    smooth there.  (At a nearly conservative cycle the foot lands almost at rest — a grazing
    switch, where S has a kink.)  Central differences of the separately jitted stride are
    the independent estimate; h = 1e-6: truncation ~h² ≈ 1e-12, rounding ~1e-16/h ≈ 1e-10 ×
    the stride's amplification (measured |AD − FD| ~1e-8), and the solver's Jacobian is at
    its last iterate, within Newton's tolerance (1e-10) of the cycle.
    """
    params, sol = friction_solve
    assert int(sol.status[-1]) == Status.OK, int(sol.status[-1])
    p = jax.tree.map(lambda a: a[-1], params).replace(gamma=float(sol.gamma[-1]))
    x = sol.state[-1]
    jac = np.asarray(sol.jacobian[-1])
    full = friction_stride
    r = full(x, p)
    seq = slip_sequence_string(r.slip_sequence)
    assert seq == "F S F" and float(r.landing_state[5]) > 0.1, (seq, r.landing_state[5])
    for e in np.eye(6):
        for step in (1e-4, -1e-4):
            assert slip_sequence_string(full(x + step * e, p).slip_sequence) == seq
    h = 1e-6
    fd = np.stack([(np.asarray(full(x + h * e, p).state) - np.asarray(full(x - h * e, p).state))
                   / (2 * h) for e in np.eye(6)], axis=1)
    assert jac.shape == (6, 6)
    np.testing.assert_allclose(jac, fd, atol=2e-6, rtol=1e-5)


def test_bad_friction_input():
    with pytest.raises(ValueError, match="mu"):
        RunningParams.create(mu=0.0)
    with pytest.raises(ValueError, match="mu"):
        RunningParams.create(mu=-0.5)
    with pytest.raises(ValueError, match="m_f"):
        RunningParams.create(m_f=-0.1)
    with pytest.raises(ValueError, match="d_leg"):
        RunningParams.create(d_leg=-0.1)
    with pytest.raises(ValueError, match="6 entries"):
        stride(jnp.zeros(5), RunningParams.create(mu=0.5), FRICTION_OPTIONS)
    # the zero-slip contact model refuses a finite μ
    with pytest.raises(ValueError, match="mu is finite"):
        stride(jnp.zeros(5), RunningParams.create(mu=0.5), StrideOptions(contact=ZeroSlip()))
    with pytest.raises(ValueError, match="contact"):
        StrideOptions(contact="coulomb")
    with pytest.raises(ValueError, match="max_switches"):
        Coulomb(max_switches=0)


def test_contact_options():
    """The contact model is the strategy; the old flags read through it."""
    assert StrideOptions().contact == ZeroSlip() and not StrideOptions().friction
    assert StrideOptions().state_size == 5 and FRICTION_OPTIONS.state_size == 6
    assert FRICTION_OPTIONS.contact == Coulomb() and FRICTION_OPTIONS.friction
    assert Coulomb().state_names[-1] == "v_foot" and len(ZeroSlip().state_names) == 5
    assert hash(StrideOptions(contact=Coulomb())) == hash(StrideOptions(contact=Coulomb()))


# ----------------------------------------------------------------------- the whole μ range
def test_cycles_across_mu_range(friction_cycles, default_cycle):
    """Steady cycles for μ = 0.25 … 1000 (one batched solve from the zero-slip cycle's
    take-off state): converged (residual < 1e-10, the Newton tolerance), the slip sequence
    reported, the take-off state approaching the zero-slip cycle's as μ grows, and the
    energy ledger closing.

    Independent reference: the zero-slip model (another stance integrator and landing).  For
    μ ≥ cot θ_CT the zero-slip cycle is itself a Coulomb cycle (MU_STICK), so the distance
    is then only the two models' discretisation error (zero-slip dt = 0.05: ~2e-10) plus
    Newton tolerance, far below the required 1e-6; below MU_STICK the foot must slip just
    before take-off (the sticking force leaves the cone), so the sequence ends in "F" and
    the distance (3e-2 at μ = 0.25, ~1e-4 at 2.05, where both ends of the stance slip next
    to a friction jam) decreases with μ.
    """
    _, sol = friction_cycles
    r = slice(3, 3 + len(RANGE))
    assert np.all(np.asarray(sol.status)[r] == Status.OK), np.asarray(sol.status)[r]
    assert np.all(np.asarray(sol.residual)[r] < 1e-10)
    seqs = [slip_sequence_string(s) for s in np.asarray(sol.stride.slip_sequence)[r]]
    ref = np.asarray(default_cycle.state)
    d = np.abs(np.asarray(sol.state)[r, :5] - ref).max(axis=1)
    slips = RANGE < MU_STICK
    for mu, seq, di in zip(RANGE, seqs, d):
        assert seq and set(seq.split()) <= {"F", "B", "S"}, (mu, seq)
        if mu < MU_STICK:
            assert seq.endswith("S F") and di > 1e-6, (mu, seq, di)
        else:
            assert seq.split()[-1] == "S" and di < 1e-8, (mu, seq, di)
    assert np.all(np.diff(d[slips]) < 0) and d[slips][-1] > d[~slips].max()
    assert d[-1] < 1e-6
    # take-off foot speed: slipping below MU_STICK, at rest above (1e-12: rounding of a
    # stick phase, whose rolling constraint keeps v_foot at its start value)
    v_to = np.abs(np.asarray(sol.state)[r, 5])
    assert np.all(v_to[slips] > 1e-6) and np.all(v_to[~slips] < 1e-12)
    # the ledger closes (1e-8: see test_energy_ledger_closes_with_friction); friction only
    # dissipates, and on a cycle the slope's gravity work pays for it (γ ≥ 0); sticking
    # cycles are conservative (γ within Newton tolerance of 0)
    e = sol.stride.energy
    assert np.all(np.abs(np.asarray(e["closure"])[r]) < 1e-8)
    fr = np.asarray(e["friction"])[r]
    assert np.all(fr[slips] < 0) and np.all(np.abs(fr[~slips]) < 1e-12)
    gamma = np.asarray(sol.gamma)[r]
    # (on a cycle ΔE = 0 and the only other terms are 0 here (no damping, no impulse), so
    # gravity = −friction − closure: atol 1e-12 covers closure ~5e-14 and γ's Newton error
    # where the friction work itself is small, 6e-10 at μ = 2.05)
    np.testing.assert_allclose(np.asarray(e["gravity"])[r][slips], -fr[slips], rtol=1e-3,
                               atol=1e-12)
    assert np.all(gamma[slips] > 0) and np.all(np.abs(gamma[~slips]) < 1e-9)


def test_slip_reversing_within_one_step_is_found(friction_stride, default_cycle):
    """At μ = 1 near the zero-slip cycle (Ω_F raised by 1e-4) the foot lands at 6.6e-5
    forward speed: a forward slip of ~1e-5, then (sticking force outside the cone,
    |F_y/F_x| = cot θ ≈ 2.07 > μ) a backward slip that starts at rest and stops again
    after ~0.005, inside the first RK step (0.01).  That stop must be found (before the fix
    it was missed: "F B", the foot "slipping backward" while moving forward until take-off,
    friction work +0.16).  Independent checks: Coulomb friction does no positive work
    (through the ledger, which closes to 1e-8), and the stride is continuous across the
    landing speed's sign (Ω_F lowered by 1e-4 instead: lands backward, "B S F"; states
    within 1e-3 of each other, the size of the ±1e-4 perturbation's own effect)."""
    p = RunningParams.create(mu=1.0)
    x = jnp.concatenate([default_cycle.state, jnp.zeros(1)])
    e = jnp.zeros(6).at[3].set(1e-4)
    up, down = friction_stride(x + e, p), friction_stride(x - e, p)
    assert int(up.status) == Status.OK and int(down.status) == Status.OK
    assert float(up.landing_state[5]) > 0 > float(down.landing_state[5])
    assert slip_sequence_string(up.slip_sequence) == "F B S F"
    assert slip_sequence_string(down.slip_sequence) == "B S F"
    for r in (up, down):
        assert float(r.energy["friction"]) < 0 and abs(float(r.energy["closure"])) < 1e-8
    np.testing.assert_allclose(np.asarray(up.state), np.asarray(down.state), atol=1e-3)


def test_slips_next_to_a_jam(friction_stride, default_cycle):
    """Just below MU_STICK = cot θ_CT both ends of the stance slip with the normal-force
    denominator cos θ ∓ μ sin θ near zero (the jam angles ∓atan(1/μ) lie just outside
    ±θ_CT): the normal force F_leg/denominator changes on a time scale ≪ the RK step.
    From the zero-slip cycle's take-off state the stride must stay physical — friction
    dissipates, the ledger closes (1e-8) — and continuous in μ: S(x) − x shrinks to 0 as μ
    rises to MU_STICK (above it the zero-slip cycle is a Coulomb cycle, S(x) = x; measured
    |S(x) − x| 1.1e-4, 1.3e-5, ~1e-13 for the three μ below, and before the fix garbage
    strides with friction work of either sign at 2.065 … 2.0701, ledger closure up to 5e2
    at 2.05)."""
    x = jnp.concatenate([default_cycle.state, jnp.zeros(1)])
    gaps = []
    for mu in (2.05, 2.068, MU_STICK - 1e-5):
        r = friction_stride(x, RunningParams.create(mu=mu))
        assert int(r.status) == Status.OK, mu
        assert float(r.energy["friction"]) <= 0 and abs(float(r.energy["closure"])) < 1e-8
        gaps.append(float(np.abs(np.asarray(r.state) - np.asarray(x)).max()))
    assert gaps[0] > gaps[1] > gaps[2] and gaps[0] < 1e-3 and gaps[2] < 1e-8, gaps


def test_landing_against_a_jammed_slip_is_impulsive():
    """The Coulomb landing: a foot landing backward (v_foot < 0) with the leg ahead of the
    hip (θ_C < 0) slides with normal force F_leg/(cos θ + μ sin θ), which has no solution
    for μ ≥ |cot θ|: the foot then stops with the zero-slip impulse (appendix F, normal to
    the leg: |P_y/P_x| = |cot θ| ≤ μ, inside the cone).  Below |cot θ|, and for a foot
    landing forward at any μ (its stopping impulse would pull), there is no impulse.
    Checked against the zero-slip landing (an independent formula: the bordered momentum
    balance) and against the impulse's direction (normal to the leg, pushing)."""
    th = -0.45  # new stance leg at strike (θ_C); old swing leg θ_F = θ_C + π before relabel
    xf = lambda om: jnp.array([np.cos(th), 0.0, 0.3, th + np.pi, 0.0, 0.0, 0.0, om])  # noqa
    cot = 1 / np.tan(-th)
    # both landings jitted (one small program each; the zero-slip one run eagerly compiled
    # dozens of one-operation programs), compiled apart: the comparison stays independent
    land = _jit(lambda x, p: Coulomb().land(x, p), lanes=1)
    land_i = _jit(landing, lanes=1)
    for om in (+0.5, -0.5):  # the new stance foot moves backward (om > 0) / forward
        _, ls = land(xf(om), RunningParams.create(mu=1.0))[::3]
        v0 = float(ls[5])
        assert np.sign(v0) == -np.sign(om)
        for mu in (0.5 * cot, 1.01 * cot, np.inf):
            xs, imp, loss, _ = land(xf(om), RunningParams.create(mu=mu))
            xs_i, imp_i, loss_i, _ = land_i(xf(om), RunningParams.create())
            if v0 < 0 and mu > cot:
                np.testing.assert_allclose(np.asarray(xs), np.asarray(xs_i), rtol=0, atol=1e-14)
                # (same formula, compiled apart: rounding only)
                np.testing.assert_allclose([float(imp), float(loss)],
                                           [float(imp_i), float(loss_i)], rtol=1e-13)
                assert float(imp) > 0 and float(loss) > 0
                assert abs(float(xs[4])) < 1e-14  # the foot stopped (R = 0: v_foot = ẏ_c)
            else:
                assert float(imp) == 0.0 and float(loss) == 0.0
                assert abs(float(xs[4]) - v0) < 1e-14  # velocities carried over


# The continuation in μ across the slip-sequence changes (the change to 'F S' located at
# μ = cot θ_CT) is a long study (~5 min of compilation and tracing on 2 cores):
# studies/friction_family.py runs and checks it.
