"""The work queue's pool and its warm-start policy on a toy model (``tests/toy_models.py``
``Bent``: a contraction, one fixed point, 5–6 Newton trials from the origin; no
integration, so it compiles in seconds).

Independent yardstick: each problem solved alone by :func:`~jaxgait.gait.find_cycle` from
its own guess.  Every pool here runs 2 lanes (``chunk_size=2``), the lanes of a single
``find_cycle``, so one compiled Newton step serves them all.
"""
from __future__ import annotations

import numpy as np
import pytest

from jaxgait import Status
from jaxgait.gait import (NewtonOptions, QueueOptions, WarmStart, default_guesses, find_cycle,
                          solve_pool, solve_queue)
from toy_models import B, Bent

A = np.array([0.1, -0.2, 0.3, 0.25, -0.35, 0.05])
BB = np.array([1.0, 0.5, -0.7, 0.2, 0.9, -1.2])
OPTIONS = QueueOptions(chunk_size=2, workers=1)


@pytest.fixture(scope="module")
def alone():
    """Each of the six problems solved alone from the default guess."""
    return [find_cycle(Bent(), B(a=A[i], b=BB[i]), progress=False) for i in range(6)]


def _warm_guesses(alone):
    """Warm starts: 0, 1 at their own cycles (converge at once); 2 and 4 non-finite (the
    warm solve fails); 3 far away (not converged after the trials); 5 none.  4 is not
    solved again (``no_retry``)."""
    xw = np.stack([np.asarray(c.state) for c in alone])
    xw[2] = xw[4] = np.nan
    xw[3] = [50.0, -80.0]
    use = np.array([True, True, True, True, True, False])
    no_retry = np.array([False, False, False, False, True, False])
    return (xw, np.zeros(6), use), no_retry


@pytest.mark.parametrize("trials", [1, 2])
def test_warm_starts_and_their_fallbacks_match_solving_alone(alone, trials):
    model, params = Bent(), B(a=A, b=BB)
    x0, s0 = default_guesses(model, params)
    guess, no_retry = _warm_guesses(alone)
    res = solve_pool(model, x0, s0, params, NewtonOptions(), OPTIONS,
                     WarmStart(guess=guess, trials=trials, no_retry=no_retry))
    sol = res.solution
    status, its = np.asarray(sol.status), np.asarray(sol.iterations)
    cold_its = np.array([int(c.iterations) for c in alone])
    assert np.all([int(c.status) == Status.OK for c in alone])
    np.testing.assert_array_equal(res.done, True)
    np.testing.assert_array_equal(res.warm_started, guess[2])
    # fell back: 2 (failed: one trial at a non-finite point) and 3 (not converged in time)
    np.testing.assert_array_equal(res.restarted, [False, False, True, True, False, False])
    np.testing.assert_array_equal(res.abandoned_trials, [0, 0, 1, trials, 0, 0])
    np.testing.assert_array_equal(res.warm_end[3], [-1, -1, trials])
    assert res.warm_end[2, 2] == 1 and res.warm_end[2, 1] == Status.OK  # no stride status
    np.testing.assert_array_equal(res.warm_end[[0, 1, 4, 5]], -1)
    # the fallbacks and the cold problem are the problems' own solves; their iterations
    # count the abandoned warm trials too
    for i in (2, 3, 5):
        assert status[i] == Status.OK
        np.testing.assert_allclose(np.asarray(sol.state[i]), np.asarray(alone[i].state),
                                   rtol=0, atol=1e-13)
        assert its[i] == cold_its[i] + res.abandoned_trials[i]
    # a warm start at the cycle: the same cycle in one trial
    for i in (0, 1):
        assert status[i] == Status.OK and its[i] == 1 < cold_its[i]
        np.testing.assert_allclose(np.asarray(sol.state[i]), np.asarray(alone[i].state),
                                   rtol=0, atol=1e-10)
    # no_retry: the failed warm start ends there, with no cycle
    assert status[4] == Status.NONFINITE and np.all(np.isnan(np.asarray(sol.state[4])))


def test_neighbour_warm_starts_match_solving_alone(alone):
    """40 sets, one worker of 2 lanes: the pool holds 32, so the last 8 join after others
    converged and start from their nearest neighbour's cycle, in fewer trials."""
    a, b = np.linspace(-0.3, 0.3, 40), np.linspace(0.5, 1.0, 40)
    model, params = Bent(), B(a=a, b=b)
    x0, s0 = default_guesses(model, params)
    res = solve_pool(model, x0, s0, params, NewtonOptions(), OPTIONS,
                     WarmStart(neighbours=True))
    np.testing.assert_array_equal(res.warm_started, np.arange(40) >= 32)
    assert not res.restarted.any()
    front = find_cycle(model, params, chunk_size=2, workers=1, warm_start=True, progress=False)
    np.testing.assert_array_equal(np.asarray(front.state), res.solution.state)
    for i in (0, 20, 32, 39):
        one = find_cycle(model, B(a=a[i], b=b[i]), progress=False)
        np.testing.assert_allclose(res.solution.state[i], np.asarray(one.state), rtol=0,
                                   atol=1e-13 if i < 32 else 1e-10)
        if i >= 32:
            assert res.solution.iterations[i] < int(one.iterations)


def test_deprecated_solve_queue_is_the_pool(alone):
    model, params = Bent(), B(a=A, b=BB)
    x0, s0 = default_guesses(model, params)
    guess, no_retry = _warm_guesses(alone)
    res = solve_pool(model, x0, s0, params, NewtonOptions(), OPTIONS,
                     WarmStart(guess=guess, trials=2, no_retry=no_retry))
    info = {}
    with pytest.warns(DeprecationWarning, match="solve_pool"):
        sol, done = solve_queue(model, x0, s0, params, NewtonOptions(), chunk_size=2,
                                workers=1, warm_guess=guess, warm_trials=2, info=info,
                                no_retry=no_retry)
    np.testing.assert_array_equal(done, res.done)
    np.testing.assert_array_equal(info["restarted"], res.restarted)
    np.testing.assert_array_equal(info["warm_end"], res.warm_end)
    for x, y in ((sol.state, res.solution.state), (sol.iterations, res.solution.iterations),
                 (sol.status, res.solution.status)):
        np.testing.assert_array_equal(x, y)


def test_options_are_checked():
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        QueueOptions(workers=0)
    with pytest.raises(ValueError, match="chunk_size must be a positive integer"):
        QueueOptions(chunk_size=1.5)
    with pytest.raises(ValueError, match="trials must be a positive integer"):
        WarmStart(trials=0)
    with pytest.raises(ValueError, match="guess must be"):
        WarmStart(guess=(np.zeros((2, 2)), np.zeros(2)))
