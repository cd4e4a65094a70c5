"""vmap over a batch equals a Python loop over it (item 7).

Under ``vmap`` the phase loops run until the slowest lane is done, with finished lanes frozen,
and the Newton loop likewise; a lane must not be affected by the others (including failing
ones).  Tolerances: the same float64 operations in a different fusion order — agreement to a
few ulps of the integrated quantities (~1e-13) is expected; for the strides 1e-11 is used,
for the Newton solve (which amplifies such differences through the last, ill-conditioned
correction below its 1e-10 tolerance) 1e-9.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import jaxgait  # noqa: F401
from jaxgait import running as R
from jaxgait.running import _stride as st
from running_helpers import BATCH, stack_params

STATES = np.array([
    [0.45, 2.63587, 1.64802, -1.21773, 0.89712],
    [0.40, 2.70, 1.50, -1.00, 0.80],
    [0.45, np.pi - 0.45, 1.0, -1.0, 10.0],  # no landing within max_time
    [0.45, 2.63587, np.nan, -1.21773, 0.89712],  # non-finite
    [0.50, 2.55, 1.60, -1.10, 0.85],
    [0.45, np.pi - 0.40, 1.6, -1.2, 0.9],  # swing foot below ground at take-off
    [0.42, 2.68, 1.55, -1.10, 0.85],
    [0.48, 2.62, 1.75, -1.25, 1.00],
])
PARAMS = [{}, {"R": 0.1, "w": 0.05}, {}, {}, {"K_leg": 35.0, "d_leg": 0.3}, {},
          {"gamma": 0.1, "d_hip": 0.01, "T_T": 0.02}, {"K_hip": 0.4, "l_theta": 0.05}]


def test_vmapped_stride_equals_loop(stride_batch, stride_fn):
    assert STATES.shape[0] == BATCH
    params = stack_params(PARAMS)
    batch = stride_batch(jnp.asarray(STATES), params)
    status = np.asarray(batch.status)
    assert {2: 1, 3: 7, 5: 4}.items() <= dict(enumerate(status)).items(), status
    for i in range(BATCH):
        single = stride_fn(jnp.asarray(STATES[i]), params[i])
        flat_b = jax.tree.leaves(jax.tree.map(lambda a: np.asarray(a)[i], batch))
        flat_s = jax.tree.leaves(jax.tree.map(np.asarray, single))
        assert int(single.status) == status[i]
        for a, b in zip(flat_b, flat_s):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11, equal_nan=True,
                                       err_msg=f"lane {i}")


def test_vmapped_solve_equals_loop(conservative_cycles, solve_fn):
    """The batched find_cycle (vmapped solve_cycle) vs jit(solve_cycle) element by element,
    from find_cycle's documented default guess."""
    params, theta, sol = conservative_cycles
    for i in range(theta.shape[0]):
        guess = np.array([theta[i], np.pi - theta[i], R.DEFAULT_GUESS_SPEED,
                          -R.DEFAULT_GUESS_SPEED, R.DEFAULT_GUESS_LDOT])
        single = solve_fn(jnp.asarray(guess), 0.0, params[i])
        assert int(single.status) == int(sol.status[i])
        assert int(single.iterations) == int(sol.iterations[i])
        np.testing.assert_allclose(np.asarray(single.state), np.asarray(sol.state[i]), atol=1e-9)
        np.testing.assert_allclose(float(single.gamma), float(sol.gamma[i]), atol=1e-9)
        np.testing.assert_allclose(np.asarray(single.jacobian), np.asarray(sol.jacobian[i]),
                                   atol=1e-7)


def test_find_cycle_broadcasts_scalar_theta_and_batched_guess(conservative_cycles):
    """A (B,) batch of params with a scalar θ_CT broadcasts; element results match the cycle
    solved in the batch with explicit θ (same bucket size → no recompilation)."""
    params, theta, sol = conservative_cycles
    guess = np.asarray(sol.state)
    again = R.find_cycle(params, theta, guess=guess)  # start at the solution: converges at once
    assert np.all(np.asarray(again.status) == 0)
    np.testing.assert_allclose(np.asarray(again.state), guess, atol=1e-9)
    assert np.all(np.asarray(again.iterations) <= 2)


def test_paused_stride_equals_whole_stride():
    """A stride advanced a few RK steps per call (as the cycle queue runs a batch) ends as the
    whole stride does, under the same caps on the phase durations.  The caps are those of a
    Newton solve's first trial (infinite: the options' max_time applies).  Before the fix,
    each resumed call clipped the *remaining* infinite cap to the full max_time again, so a
    paused flight that never lands ran past max_time = 6 (and fell) instead of ending
    "no landing" at 6, as it does in one piece."""
    caps = (jnp.inf, jnp.inf)
    adv = jax.jit(lambda x, p, prog, b: st.advance_stride(x, p, st.DEFAULT_OPTIONS, prog,
                                                          max_time=caps, max_steps=b))
    whole = jax.jit(lambda x, p: R.stride(x, p, max_time=caps))
    p = R.default_params()
    for x in (STATES[0], STATES[2]):  # the cycle; shot upward (no landing within 6)
        ref = whole(jnp.asarray(x), p)
        prog = st.stride_start()
        for _ in range(200):
            prog, res = adv(jnp.asarray(x), p, prog, 16)
            if int(prog.stage) == 3:
                break
        assert int(res.status) == int(ref.status), (jaxgait.status_word(int(res.status)),
                                                     jaxgait.status_word(int(ref.status)))
        assert float(res.tau_b) <= st.DEFAULT_OPTIONS.flight.max_time
        np.testing.assert_allclose(float(res.tau_b), float(ref.tau_b), rtol=1e-12)
    assert int(ref.status) == R.RunningStatus.NO_LANDING
