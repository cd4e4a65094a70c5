"""Implicit derivatives of the running biped's steady cycle (issue 14), first order: the
take-off state, the slope γ and the speed V as functions of all 12 design parameters (the 11
float parameters R … T_T of Table 1 and the pinned θ_CT), by ``jax.jacfwd`` through
:func:`jaxgait.gait.steady_cycle` under ``vmap`` (one lane per biped), against central
differences of cycles re-solved by Newton (the session's ``solve_fn``, warm from each biped's
cycle: an independent computation — no derivative of the cycle enters it), at the Table 1
biped and at two other bipeds (see ``_bipeds``).

(Order 2 — ∇S and eigenvalues — compiles for ~8 min on the runner: it is checked by
benchmarks/bench_gradient.py --order2 and, on the walker, by tests/gait/test_implicit.py.)
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, gait
from jaxgait._status import is_flag
from jaxgait import running as R
from running_helpers import CONSERVATIVE_CASES

NAMES = ("R", "r_gyr", "c", "w", "m_T", "K_leg", "K_hip", "d_leg", "d_hip", "l_theta", "T_T")
BASE = R.default_params()
#: lower ends of the allowed ranges (RunningParams): a difference must not step outside
#: (negative damping is not the model's, and its cycles can lie near a fold)
D_HIP = 8  # NAMES.index("d_hip")
LOWER = {"d_leg": 0.0, "d_hip": 0.0, "K_hip": 0.0, "R": 0.0, "m_T": 0.0}
MODEL = R.running_model(BASE)


def _bipeds(conservative_cycles):
    """Table 1 (θ_CT = 0.45) and two other bipeds of the suite's conservative set
    (running_helpers.CONSERVATIVE_CASES 1 and 3: K_leg 15, K_hip 0.15 at θ_CT 0.5; R 0.1,
    m_T 0.6, c 0.5 at 0.45), with their cycles from the session's batched solve as guesses
    (the guess does not enter the derivatives).  (Random draws ±5–8 % around Table 1 with
    small damping mostly ended "max iterations" from the model's default guess: a Newton
    question, not a derivative one; a cold compile of this test costs ~14 min on the loaded
    2-core machine, so the conservative set, known to converge, is used.)"""
    _, theta_ct, sol = conservative_cycles
    idx = [0, 1, 3]
    thetas = []
    for i in idx:
        over = CONSERVATIVE_CASES[i][1]
        thetas.append([float(over.get(n, getattr(BASE, n))) for n in NAMES] + [theta_ct[i]])
    return (np.array(thetas), np.asarray(sol.state)[idx],
            np.asarray(sol.solved, np.float64)[idx])


def _params(theta):
    p = BASE
    for j, n in enumerate(NAMES):
        p = MODEL.set_param(p, n, theta[j])
    return p


def _cycle(theta, guess, solved_guess):
    s = gait.steady_cycle(MODEL, _params(theta), theta[-1], guess=guess,
                          solved_guess=solved_guess, order=1)
    q = jnp.concatenate([s.state, s.solved[None], s.stride.speed[None]])
    return q, (q, s.status)


def test_cycle_derivatives_equal_central_differences_of_resolved_cycles(conservative_cycles,
                                                                      solve_fn):
    """d(state, γ, V)/dθ for every θ: |implicit − FD| ≤ 2e-6 · max(1, |FD|).  Central
    differences, one-sided (second order, −3q(0) + 4q(h) − q(2h)) at the lower end of a
    parameter's allowed range (the damping coefficients are 0 in these bipeds).

    Step h = 1e-6 · max(1, |θ_j|) (one-sided: 1e-4): at h = 1e-4 the truncation error for w (at the symmetric
    w = 0) was 3e-5 relative (central differences of V at h = 1e-4, 1e-5, 1e-6, 1e-7:
    2.9142600, 2.9141755, 2.91417469, 2.91417468 against the implicit 2.91417469); at 1e-6 it
    is ~1e-8.  The rounding error — the re-solved cycles are converged to a residual ~1e-13
    (Newton's quadratic last step below its 1e-10 tolerance), amplified by |(∇S − I)⁻¹| ~ 10
    — is ~1e-12 / h ≈ 1e-6 at worst (measured ~1e-9); so 2e-6 · max(1, |FD|) is above both
    and far below the size of any wrong term (the derivatives are O(0.1–100)).

    Except d_hip, at 0 in these bipeds: the cycle's dependence on it is strongly curved (dV/dd_hip
    ≈ 87, and the one-sided differences of the Table 1 biped's V at h = 1e-4, 1e-5, 1e-6, 1e-7
    are 71.0, 87.009, 87.0531, 87.0540 against the implicit 87.0537: truncation ~5e5·h², then
    rounding ~1e-11/h), so h = 3e-7 there and 1e-5 · max(1, |column|) (the measured FD error at
    that step is ≲ 3e-6 relative)."""
    thetas, guesses, solved = _bipeds(conservative_cycles)
    jac, (sols, status) = jax.jit(jax.vmap(jax.jacfwd(_cycle, has_aux=True)))(
        jnp.asarray(thetas), jnp.asarray(guesses), jnp.asarray(solved))
    jac, sols, status = np.asarray(jac), np.asarray(sols), np.asarray(status)
    assert np.all(status == Status.OK)
    for b, theta in enumerate(thetas):
        x_star, g_star = sols[b, :5], sols[b, 5]

        def resolved(t):
            x0 = x_star.copy()
            x0[0] = t[-1]
            p = R.RunningParams.create(**{n: float(t[k]) for k, n in enumerate(NAMES)})
            s = solve_fn(x0, g_star, p)
            # a converged cycle, possibly flagged: a conservative cycle lands with zero
            # impulse, so half of its neighbours land with a (tiny) negative one
            assert int(s.status) == Status.OK or bool(is_flag(s.status)), int(s.status)
            return np.concatenate([np.asarray(s.state), [float(s.solved)],
                                   [float(s.stride.speed)]])

        fd = np.empty((7, theta.size))
        for j in range(theta.size):
            lo = LOWER.get(NAMES[j] if j < len(NAMES) else "theta_ct", -np.inf)
            central = theta[j] - 1e-6 * max(1.0, abs(theta[j])) >= lo
            # one-sided: its q(0) comes from the other solve (steady_cycle's), so its
            # rounding (~1e-11 × 8/(2h)) needs the larger step
            h = 3e-7 if j == D_HIP else (1e-6 if central else 1e-4) * max(1.0, abs(theta[j]))
            step = np.zeros(theta.size)
            step[j] = h
            if central:
                fd[:, j] = (resolved(theta + step) - resolved(theta - step)) / (2 * h)
            else:  # at the edge of the allowed range (zero damping): one-sided, 2nd order
                fd[:, j] = (-3 * sols[b] + 4 * resolved(theta + step)
                            - resolved(theta + 2 * step)) / (2 * h)
        others = [j for j in range(theta.size) if j != D_HIP]
        np.testing.assert_allclose(jac[b][:, others], fd[:, others], rtol=0,
                                   atol=2e-6 * max(1.0, np.abs(fd[:, others]).max()),
                                   err_msg=f"biped {b}")
        np.testing.assert_allclose(jac[b][:, D_HIP], fd[:, D_HIP], rtol=0,
                                   atol=1e-5 * max(1.0, np.abs(fd[:, D_HIP]).max()),
                                   err_msg=f"biped {b}, d_hip")
        # the pinned entry: dθ_C/dθ_CT = 1, nothing else moves it
        assert jac[b, 0, -1] == pytest.approx(1.0, abs=1e-12)
