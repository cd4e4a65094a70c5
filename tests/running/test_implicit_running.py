"""Implicit derivatives of the running biped's steady cycle (issue 14), first order: the
take-off state, the slope γ and the speed V as functions of all 12 design parameters (the 11
float parameters R … T_T of Table 1 and the pinned θ_CT), by ``jax.jacfwd`` through
:func:`jaxgait.gait.steady_cycle` under ``vmap`` (one lane per biped), against central
differences of cycles re-solved by Newton (the session's ``solve_fn``, warm from each biped's
cycle: an independent computation — no derivative of the cycle enters it), at the Table 1
biped and at two random bipeds with damping (γ ≠ 0: dissipative cycles).

(Order 2 — ∇S and eigenvalues — compiles for ~8 min on the runner: it is checked by
benchmarks/bench_gradient.py --order2 and, on the walker, by tests/gait/test_implicit.py.)
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, gait
from jaxgait import running as R

NAMES = ("R", "r_gyr", "c", "w", "m_T", "K_leg", "K_hip", "d_leg", "d_hip", "l_theta", "T_T")
BASE = R.default_params()
MODEL = R.running_model(BASE)


def _bipeds():
    """Table 1 (θ_CT = 0.45) and two random bipeds near it with small damping and thrust."""
    rng = np.random.default_rng(14)
    t1 = np.array([float(getattr(BASE, n)) for n in NAMES] + [0.45])
    out = [t1]
    for _ in range(2):
        t = t1.copy()
        for j, n in enumerate(NAMES):
            if n in ("R", "r_gyr", "c", "m_T", "K_leg", "K_hip"):
                t[j] *= rng.uniform(0.92, 1.08)
        t[NAMES.index("w")] = rng.uniform(-0.02, 0.02)
        t[NAMES.index("d_leg")] = rng.uniform(0.0, 0.03)
        t[NAMES.index("d_hip")] = rng.uniform(0.0, 0.01)
        t[NAMES.index("l_theta")] = rng.uniform(0.0, 0.01)
        t[NAMES.index("T_T")] = rng.uniform(-0.005, 0.005)
        t[-1] = rng.uniform(0.42, 0.48)
        out.append(t)
    return np.array(out)


def _params(theta):
    p = BASE
    for j, n in enumerate(NAMES):
        p = MODEL.set_param(p, n, theta[j])
    return p


def _cycle(theta):
    s = gait.steady_cycle(MODEL, _params(theta), theta[-1], order=1)
    q = jnp.concatenate([s.state, s.solved[None], s.stride.speed[None]])
    return q, (q, s.status)


def test_cycle_derivatives_equal_central_differences_of_resolved_cycles(solve_fn):
    """d(state, γ, V)/dθ for every θ: |implicit − FD| ≤ 2e-6 · max(1, |FD|).

    Step h = 1e-4 · max(1, |θ_j|): the truncation error h²·|q'''|/6 is ≲ 1e-7 (q''' of these
    O(1) cycle quantities is O(10) at most: K_leg ≈ 10 enters as √K_leg, with h = 1e-3
    there), and the rounding error — the re-solved cycles are converged to a residual
    ~1e-13 (Newton's quadratic last step below its 1e-10 tolerance) and amplified by
    |(∇S − I)⁻¹| ~ 10 — is ~1e-12 / h ≈ 1e-8; so 2e-6 is ≥ 10× the FD error and far below
    the size of any wrong term (the derivatives are O(0.01–1))."""
    thetas = _bipeds()
    jac, (sols, status) = jax.jit(jax.vmap(jax.jacfwd(_cycle, has_aux=True)))(
        jnp.asarray(thetas))
    jac, sols, status = np.asarray(jac), np.asarray(sols), np.asarray(status)
    assert np.all(status == Status.OK)
    for b, theta in enumerate(thetas):
        x_star, g_star = sols[b, :5], sols[b, 5]
        fd = np.empty((7, theta.size))
        for j in range(theta.size):
            h = 1e-4 * max(1.0, abs(theta[j]))
            q = []
            for sgn in (1.0, -1.0):
                t = theta.copy()
                t[j] += sgn * h
                x0 = x_star.copy()
                x0[0] = t[-1]
                p = R.RunningParams.create(**{n: float(t[k]) for k, n in enumerate(NAMES)})
                s = solve_fn(x0, g_star, p)
                assert int(s.status) == Status.OK
                q.append(np.concatenate([np.asarray(s.state), [float(s.solved)],
                                         [float(s.stride.speed)]]))
            fd[:, j] = (q[0] - q[1]) / (2 * h)
        np.testing.assert_allclose(jac[b], fd, rtol=0, atol=2e-6 * max(1.0, np.abs(fd).max()),
                                   err_msg=f"biped {b}")
        # the pinned entry: dθ_C/dθ_CT = 1, nothing else moves it
        assert jac[b, 0, -1] == pytest.approx(1.0, abs=1e-12)
