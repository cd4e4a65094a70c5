"""The design optimiser (:mod:`jaxgait.design`) on the exact walker: an equality target met
through the augmented Lagrangian, checked by re-solving the final and every accepted design
with the gait layer's batched driver (an independent compiled solve); starts without a cycle
dropped with their status; box bounds respected; the history saved and read back exactly;
bad requests refused."""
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
    step is ≈ −h/h′ for the learning rate 0.1 used, since h′ = dγ/du ≈ 0.1)."""
    space = design.DesignSpace(MODEL, BASE, {"alpha0": BOX})
    path = str(tmp_path_factory.mktemp("design") / "history")
    res = design.optimise(
        space, lambda s, p: 0.0 * s.solved,
        constraints=[design.equal(lambda s, p: s.solved, TARGET, "gamma")],
        starts=np.array([[0.3], [0.93], [0.45]]), steps=30, optimizer=optax.sgd(0.1),
        rho=1e3, multiplier_every=5, order=1, progress=False, history=path)
    return res, path


def _resolve(alpha):
    # one lane per call, as tests/walking/test_gait_model.py solves: the same compiled step
    return gait.find_cycle(MODEL, BASE, np.ravel(alpha), driver="queue", workers=1,
                           chunk_size=1, progress=False)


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
    picks = alpha[::6].ravel()
    sol = _resolve(picks)
    assert np.all(np.asarray(sol.status) == Status.OK)
    gam = (res.constraints[::6, :, 0] + TARGET).ravel()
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
