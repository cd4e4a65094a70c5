"""The design optimiser (:mod:`jaxgait.design`) on the exact walker: an equality target met
through the augmented Lagrangian, checked by re-solving the final and every accepted design
with the gait layer's batched driver (an independent compiled solve); starts without a cycle
dropped with their status; box bounds respected; the history saved and read back exactly;
bad requests refused; and design.verify on the running biped, whose neutral speed mode the
verification must leave out."""
import dataclasses

import numpy as np
import optax
import pytest

import jaxgait.walking as W
from jaxgait import Status, design, gait

MODEL = W.ExactWalker()
BASE = W.ExactWalkerParams(walker=W.WalkerParams())
TARGET = 0.1
BOX = (0.05, 0.95)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Find the step angle α0 whose passive cycle needs the slope γ = 0.1 (a step angle of
    about 0.6 for the default walker), from three starts; α0 = 0.93 falls from the default
    guess.  Plain gradient steps on the augmented Lagrangian (ρ = 1e3: the Gauss–Newton
    step is ≈ −h/h′ for the learning rate 0.1 used, since h′ = dγ/du ≈ 0.1).

    The objective is γ itself, constant (= TARGET) on the feasible set, so the equality alone
    decides the design: the penalty leaves h ≈ −(1 + λ)/ρ, and the multiplier updates drive λ
    to −1 and h to 0 — the target is met through the multipliers, not the penalty alone.
    This is the problem of ``FLAGS`` in tests/cli/test_optimise.py (the same model, box,
    objective, constraint, ρ, order and 3 lanes: the same compiled loss-and-gradient program,
    which the suite's persistent compilation cache then serves to the command line)."""
    space = design.DesignSpace(MODEL, BASE, {"alpha0": BOX})
    path = str(tmp_path_factory.mktemp("design") / "history")
    res = design.optimise(
        space, lambda s, p: s.solved,
        constraints=[design.equal(lambda s, p: s.solved, TARGET, "gamma")],
        starts=np.array([[0.3], [0.93], [0.45]]), steps=30, optimizer=optax.sgd(0.1),
        rho=1e3, multiplier_every=5, order=1, progress=False, history=path)
    return res, path


def _resolve(alpha):
    # two lanes per call, as a single cycle is solved (walking_cycle_report, verify) and as
    # tests/walking/test_gait_model.py solves: the same compiled step
    return gait.find_cycle(MODEL, BASE, np.ravel(alpha), driver="queue", workers=1,
                           chunk_size=2, progress=False)


def test_equality_target_is_met_and_confirmed_independently(run):
    res, _ = run
    assert res.theta.shape[1] == 2  # the falling start is dropped
    assert res.meta["dropped_starts"][0]["status"] == "fell"
    assert np.all(res.status == Status.OK)
    assert np.all(np.abs(res.constraints[-1, :, 0]) < 1e-6)
    sol = _resolve(res.theta[-1, :, 0])
    assert np.all(np.asarray(sol.status) == Status.OK)
    np.testing.assert_allclose(np.asarray(sol.solved), TARGET, atol=1e-6)
    assert res.best() in (0, 1)


def test_accepted_designs_have_cycles_and_stay_in_the_box(run):
    """Every recorded design (accepted steps only) lies strictly inside the box and re-solves
    to a clean cycle with the γ the optimiser recorded (its cycle was that design's)."""
    res, _ = run
    alpha = res.theta[:, :, 0]
    assert np.all((alpha > BOX[0]) & (alpha < BOX[1]))
    # every 8th record of each start (steps 0, 8, 16, 24; the last is the first test's): 8
    # problems, the default guesses' 8-lane bucket, which the optimiser's 3 starts compiled
    # (12 problems took the 64-lane bucket: a program of its own, ~20 s)
    picks = alpha[::8].ravel()
    sol = _resolve(picks)
    assert picks.size == 8 and np.all(np.asarray(sol.status) == Status.OK)
    gam = (res.constraints[::8, :, 0] + TARGET).ravel()
    np.testing.assert_allclose(np.asarray(sol.solved), gam, atol=1e-9)


def test_history_round_trip(run):
    res, path = run
    back = design.DesignResult.load(path)
    for k in ("theta", "objective", "constraints", "loss", "accepted", "status", "state"):
        np.testing.assert_array_equal(getattr(back, k), getattr(res, k))
    assert back.names == res.names and back.meta["seed"] == res.meta["seed"]


def test_bad_requests_are_refused():
    with pytest.raises(ValueError, match="unknown design variable 'K_leg'"):
        design.DesignSpace(MODEL, BASE, {"K_leg": (1, 2)})
    with pytest.raises(ValueError, match="solved for by the cycle"):
        design.DesignSpace(MODEL, BASE, {"gamma": (0, 0.1)})
    with pytest.raises(ValueError, match="lo < hi"):
        design.DesignSpace(MODEL, BASE, {"m_H": (0.9, 0.1)})
    space = design.DesignSpace(MODEL, BASE, {"m_H": (0.1, 0.9)})
    with pytest.raises(ValueError, match="strictly inside"):
        space.unconstrained(np.array([[0.95]]))
    with pytest.raises(ValueError, match="power of 2"):
        design.soft_spectral_radius(None, k=3)
    with pytest.raises(ValueError, match="steps"):
        design.optimise(space, lambda s, p: s.solved, steps=-1)
    with pytest.raises(ValueError, match="guess must have shape"):
        design.optimise(space, lambda s, p: s.solved, starts=np.array([[0.5]]),
                        guess=np.zeros((2, MODEL.state_size)), progress=False)


# ------------------------------------------------------------------ independent verification
# The rate fitted to a 200-stride nonlinear simulation is an independent measurement of the
# largest |z| of ∇S: 1e-3 relative is ~100× the fit's own error where the fit window spans
# ≥ 8 strides (measured ~1e-5: the quadratic terms are ~amplitude·|z − 1| = 1e-6 relative and
# the faster modes have died out by the window's later half), and ~1/3 of it for a mode that
# grows by |z| ≈ 3 a stride (it crosses the window in 4–5 strides: 3e-3 measured, so 1e-2).
STABLE_TOL, FAST_TOL = 1e-3, 1e-2


def _check_rates(v, tol):
    """Every trajectory (all modes together, then each mode alone) decays or grows at the
    |z| of the mode(s) it was started along."""
    np.testing.assert_allclose(v.observed, v.predicted, rtol=tol, atol=tol)
    assert v.rate_agrees and v.decays == (v.predicted_rate < 1)


def test_verify_confirms_the_optimiser_designs(run):
    """Each final design of the optimiser: re-solved from the default guess (not warm) to the
    cycle the optimiser recorded, with its recorded max |z|; the simulation grows or decays at
    that rate (these γ = 0.1 walkers at α0 ≈ 0.6 are unstable: max |z| ≈ 6)."""
    res, _ = run
    for i in range(res.theta.shape[1]):
        v = res.verify(i)
        assert v.resolve_status == Status.OK and v.same_cycle and v.cycle_difference < 1e-8
        assert abs(v.predicted_rate - res.max_abs_z[-1, i]) < 1e-8
        _check_rates(v, FAST_TOL)
        assert v.passed and v.summary()["observed"] == ("decays" if v.claimed_stable
                                                        else "grows")


def test_verify_stable_walker_decays_at_the_predicted_rate():
    """The default walker at α0 = 0.3 (max |z| = 0.52, a real speed mode, and a complex swing
    pair at |z| = 0.15): each deviation decays at its mode's |z|."""
    v = design.verify(MODEL, BASE, 0.3)
    assert v.claimed_stable and v.decays and v.passed
    assert v.window[0, 1] - v.window[0, 0] >= 8
    _check_rates(v, STABLE_TOL)
    assert v.summary()["observed"] == "decays"


def test_verify_reports_an_unstable_design_as_growing_and_a_false_claim_as_failed():
    """A light-hipped walker (m_H = 0.1, α0 = 0.3) has a real mode at |z| ≈ 3: the simulated
    deviation grows at that rate, and the design is reported unstable.  Claiming for it a
    stable max |z|, or another cycle, fails the verification."""
    p = W.ExactWalkerParams(walker=W.WalkerParams(m_H=0.1))
    v = design.verify(MODEL, p, 0.3)
    assert v.predicted_rate > 2 and not v.claimed_stable and not v.decays
    _check_rates(v, FAST_TOL)
    assert v.passed and v.summary()["observed"] == "grows"
    bad = dataclasses.replace(v, claimed_rate=0.5)
    assert not bad.recorded_agrees and not bad.passed
    # a claimed state that is not this cycle (Newton from it falls): reported, the re-solved
    # cycle simulated instead
    other = design.verify(MODEL, p, 0.3, claimed_state=v.state + np.array([0.0, 0.05, 0.0]),
                          claimed_solved=v.solved)
    assert not other.same_cycle and not other.passed and other.cycle_difference > 0.04
    assert "not a cycle" in other.simulated and other.rate_agrees


# ------------------------------------------------------- the runner: the neutral speed mode
# A stable zero-slip runner of the stable-runner study (studies/design_studies.py, start 2
# of studies/results/design_stable-runner.json, its final design; V = 2.011): a dissipative
# cycle (w < 0, γ = 0.0031) whose speed eigenvalue, 1.00058, is not 1 and lies above every
# counting mode (totter pair at |z| = 0.939, swing pair at 0.148).  The model labels it
# neutral, so verify must measure the deviation without it: x_k − x* would show the speed
# mode's 1.0006 (the study's first verify, which used |x_k − x*|, fitted 0.9967).
STABLE_RUNNER = {"K_leg": 19.613118938893663, "K_hip": 0.18907279550623307,
                 "m_T": 0.7849377721155755, "r_gyr": 0.1741366717088722,
                 "c": 0.8045739392965133, "w": -0.02006880584543594, "R": 0.04412830549965788}
STABLE_RUNNER_THETA_CT = 0.4338097880257582
#: |−1.04813 ± 0.01916j|: the Table 1 runner's totter pair as quoted for this project
#: (tests/running/test_stability.py::test_default_cycle_eigenvalues), an independent value
TABLE1_TOTTER = float(np.hypot(1.04813, 0.01916))


@pytest.fixture(scope="module")
def runner_model():
    from jaxgait import running
    return running.running_model()


def test_verify_stable_runner_decays_at_the_counting_modes_rate_not_the_speed_modes(
        runner_model):
    """The stable runner above: re-solved from the default guess, its one neutral mode is the
    speed mode (|z| > 1), the rest decay; the simulated deviation decays at the largest
    *counting* |z| (0.939, within STABLE_TOL), not at the speed mode's 1.0006 — it would
    neither decay nor agree if the neutral mode were counted or left in the deviation."""
    from jaxgait import running

    p = running.RunningParams.create(**STABLE_RUNNER)
    v = design.verify(runner_model, p, STABLE_RUNNER_THETA_CT)
    assert v.resolve_status == Status.OK
    z, neutral = np.abs(v.eigenvalues), v.neutral
    assert neutral.sum() == 1 and z[neutral][0] > 1.0 > v.predicted_rate
    assert v.predicted_rate == pytest.approx(np.max(z[~neutral]))
    assert v.claimed_stable and v.decays and v.passed
    # the window spans ≥ 8 strides (STABLE_TOL's premise), and no stride failed
    assert v.window[0, 1] - v.window[0, 0] >= 8 and np.all(v.failed_at < 0)
    np.testing.assert_allclose(v.observed[0], v.predicted_rate, rtol=STABLE_TOL)
    # decisively away from the speed mode's rate (the pair's |z| is 0.06 below it)
    assert abs(v.observed[0] - z[neutral][0]) > 0.05


def test_verify_table1_runner_grows_at_the_quoted_totter_rate(runner_model, default_cycle):
    """The Table 1 runner (conservative: speed eigenvalue 1, neutral, along the family;
    totter pair |z| ≈ 1.048): claimed with the suite's cycle and the *quoted* totter |z|, it
    re-solves from the default guess to that cycle, and the simulated deviation grows at the
    quoted rate (STABLE_TOL: the pair grows slowly, ~150 strides across the fit window)."""
    from jaxgait import running

    v = design.verify(runner_model, running.default_params(), 0.45,
                      claimed_state=np.asarray(default_cycle.state),
                      claimed_solved=float(default_cycle.solved), claimed_rate=TABLE1_TOTTER)
    assert v.resolve_status == Status.OK and v.same_cycle
    z = v.eigenvalues
    assert v.neutral.sum() == 1 and abs(z[v.neutral][0] - 1.0) < 1e-6
    assert not v.claimed_stable and not v.decays
    np.testing.assert_allclose(v.observed[0], TABLE1_TOTTER, rtol=STABLE_TOL)
    assert v.recorded_agrees and v.rate_agrees and v.passed
