"""Implicit derivatives of the running biped's steady cycle (issue 14), first order: the
take-off state, the slope γ and the speed V as functions of all 12 design parameters (the 11
float parameters R … T_T of Table 1 and the pinned θ_CT), by ``jax.jacfwd`` through
:func:`jaxgait.gait.steady_cycle` under ``vmap`` (one lane per biped), against central
differences of cycles re-solved by Newton (``find_cycle``'s work queue, warm from each biped's
cycle: an independent computation — no derivative of the cycle enters it), at the Table 1
biped and at two random bipeds around it (see ``_bipeds``), all in one batched call.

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
from jaxgait._compile import jit as _jit

NAMES = ("R", "r_gyr", "c", "w", "m_T", "K_leg", "K_hip", "d_leg", "d_hip", "l_theta", "T_T")
BASE = R.default_params()
#: lower ends of the allowed ranges (RunningParams): a difference must not step outside
#: (negative damping is not the model's, and its cycles can lie near a fold)
D_HIP = 8  # NAMES.index("d_hip")
LOWER = {"d_leg": 0.0, "d_hip": 0.0, "K_hip": 0.0, "R": 0.0, "m_T": 0.0}
MODEL = R.running_model(BASE)


#: the random bipeds' draw (numpy default_rng): seeds 0–7 were tried, two draws each, solved
#: warm from the Table 1 cycle with the default NewtonOptions (as this test's steady_cycle
#: solves them); 11 of 16 converged (the others: max iterations, negative impulse, swing
#: foot touching down early); seed 7 is the first whose two draws both converge clean, with
#: every damping coefficient ≥ 2e-5 (so central differences fit inside the allowed range)
SEED = 7
#: parameters at 0 in Table 1 (a relative perturbation would leave them there): drawn
#: additively from these ranges instead.  Small damping, thrust and torque, and w ≤ 0: larger
#: ones lost the cycle from the Table 1 guess (d_leg, d_hip ~ 0.01: all 16 draws of an
#: earlier try ended "max iterations"; w > 0 lands with a negative impulse)
ADDITIVE = {"R": (0.0, 0.02), "w": (-0.005, 0.0), "d_leg": (0.0, 1e-4), "d_hip": (0.0, 1e-4),
            "l_theta": (-1e-3, 1e-3), "T_T": (-1e-3, 1e-3)}


def random_bipeds(n=2, seed=SEED):
    """``n`` random bipeds (θ (n, 12): NAMES and θ_CT) around Table 1 (θ_CT = 0.45): each
    non-zero parameter and θ_CT ×(1 + 0.1·U(−1, 1)), the zero ones from :data:`ADDITIVE`."""
    U = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, len(NAMES) + 1))
    table1 = np.array([float(getattr(BASE, k)) for k in NAMES] + [0.45])
    theta = table1 * (1.0 + 0.1 * U)
    for k, (lo, hi) in ADDITIVE.items():
        j = NAMES.index(k)
        theta[:, j] = lo + (hi - lo) * (U[:, j] + 1.0) / 2.0
    return theta


def _bipeds(conservative_cycles):
    """Table 1 (θ_CT = 0.45, its cycle from the session's batched solve as the guess) and two
    random bipeds (:func:`random_bipeds`: slightly dissipative, γ ≈ 7e-4, V 1.66 and 1.76),
    guessed from the Table 1 cycle (the guess does not enter the derivatives; the model's
    default guess rarely finds their cycles, warm from Table 1 they converge).  Three lanes,
    as before: one compiled program, the same shapes."""
    _, theta_ct, sol = conservative_cycles
    thetas = [[float(getattr(BASE, n)) for n in NAMES] + [theta_ct[0]]]
    thetas = np.concatenate([np.array(thetas), random_bipeds()])
    x1 = np.asarray(sol.state)[0]
    return thetas, np.tile(x1, (3, 1)), np.full(3, float(np.asarray(sol.solved)[0]))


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


def test_cycle_derivatives_equal_central_differences_of_resolved_cycles(conservative_cycles):
    """d(state, γ, V)/dθ for every θ: |implicit − FD| ≤ 2e-6 · max(1, |FD|).  Central
    differences, one-sided (second order, −3q(0) + 4q(h) − q(2h)) at the lower end of a
    parameter's allowed range (the damping coefficients are 0 in Table 1).

    Step h = 1e-6 · max(1, |θ_j|) (one-sided: 1e-4): at h = 1e-4 the truncation error for w (at the symmetric
    w = 0) was 3e-5 relative (central differences of V at h = 1e-4, 1e-5, 1e-6, 1e-7:
    2.9142600, 2.9141755, 2.91417469, 2.91417468 against the implicit 2.91417469); at 1e-6 it
    is ~1e-8.  The rounding error — the re-solved cycles are converged to a residual ~1e-13
    (Newton's quadratic last step below its 1e-10 tolerance), amplified by |(∇S − I)⁻¹| ~ 10
    — is ~1e-12 / h ≈ 1e-6 at worst (measured ~1e-9); so 2e-6 · max(1, |FD|) is above both
    and far below the size of any wrong term (the derivatives are O(0.1–100)).

    Except d_hip (0 in Table 1, ≤ 1e-4 in the random bipeds): the cycle's dependence on it is strongly curved (dV/dd_hip
    ≈ 87, and the one-sided differences of the Table 1 biped's V at h = 1e-4, 1e-5, 1e-6, 1e-7
    are 71.0, 87.009, 87.0531, 87.0540 against the implicit 87.0537: truncation ~5e5·h², then
    rounding ~1e-11/h), so h = 3e-7 there and 1e-5 · max(1, |column|) (the measured FD error at
    that step is ≲ 3e-6 relative)."""
    thetas, guesses, solved = _bipeds(conservative_cycles)
    # one lane per biped, compiled as the library compiles its programs of ≤ 8 lanes (without
    # LLVM optimisation: ~40 % less compile time, the same derivatives to rounding)
    jac, (sols, status) = _jit(jax.vmap(jax.jacfwd(_cycle, has_aux=True)), lanes=3)(
        jnp.asarray(thetas), jnp.asarray(guesses), jnp.asarray(solved))
    jac, sols, status = np.asarray(jac), np.asarray(sols), np.asarray(status)
    # every lane converged (the random draws too: see SEED), so no lane is skipped
    assert np.all(status == Status.OK), status
    plans = [_differences(theta) for theta in thetas]
    resolved = _resolved([t for plan in plans for (_, _, _, pts) in plan for t in pts],
                         [sols[b] for b, plan in enumerate(plans) for (_, _, _, pts) in plan
                          for _ in pts])
    err, at = [], 0
    for b, theta in enumerate(thetas):
        fd = np.empty((7, theta.size))
        for j, h, central, pts in plans[b]:
            q = resolved[at:at + len(pts)]
            at += len(pts)
            if central:
                fd[:, j] = (q[0] - q[1]) / (2 * h)
            else:  # at the edge of the allowed range (zero damping): one-sided, 2nd order
                fd[:, j] = (-3 * sols[b] + 4 * q[0] - q[1]) / (2 * h)
        others = [j for j in range(theta.size) if j != D_HIP]
        err.append((np.abs(jac[b][:, others] - fd[:, others]).max()
                    / max(1.0, np.abs(fd[:, others]).max()),
                    np.abs(jac[b][:, D_HIP] - fd[:, D_HIP]).max()
                    / max(1.0, np.abs(fd[:, D_HIP]).max())))
        print(f"biped {b}: relative |implicit − FD| {err[-1][0]:.1e} (d_hip {err[-1][1]:.1e})")
        np.testing.assert_allclose(jac[b][:, others], fd[:, others], rtol=0,
                                   atol=2e-6 * max(1.0, np.abs(fd[:, others]).max()),
                                   err_msg=f"biped {b}")
        np.testing.assert_allclose(jac[b][:, D_HIP], fd[:, D_HIP], rtol=0,
                                   atol=1e-5 * max(1.0, np.abs(fd[:, D_HIP]).max()),
                                   err_msg=f"biped {b}, d_hip")
        # the pinned entry: dθ_C/dθ_CT = 1, nothing else moves it
        assert jac[b, 0, -1] == pytest.approx(1.0, abs=1e-12)


def _differences(theta):
    """For each parameter j: ``(j, h, central, points)``, the step, whether the difference is
    central (else one-sided, second order, at the lower end of j's allowed range) and the
    two parameter points whose cycles it needs (central: θ ± h e_j; one-sided: θ + h e_j,
    θ + 2h e_j)."""
    plan = []
    for j in range(theta.size):
        lo = LOWER.get(NAMES[j] if j < len(NAMES) else "theta_ct", -np.inf)
        central = theta[j] - 1e-6 * max(1.0, abs(theta[j])) >= lo
        # one-sided: its q(0) comes from the other solve (steady_cycle's), so its
        # rounding (~1e-11 × 8/(2h)) needs the larger step
        h = 3e-7 if j == D_HIP else (1e-6 if central else 1e-4) * max(1.0, abs(theta[j]))
        step = np.zeros(theta.size)
        step[j] = h
        plan.append((j, h, central, [theta + step, theta - step] if central
                     else [theta + step, theta + 2 * step]))
    return plan


def _resolved(points, cycles):
    """(state, γ, V) of the cycles at the parameter ``points`` (NAMES and θ_CT), each
    re-solved by Newton warm from ``cycles`` (the implicit solve's (state, γ, V) at its
    biped), all in one ``find_cycle`` call in the queue's 2-lane calls (``chunk_size=2``):
    the default model's programs that the session's ``conservative_cycles`` compiles anyway
    (a jitted ``solve_cycle`` of its own cost ~40 s of compilation).  Converged to residual
    ~1e-13 each, like the one-by-one solves they replace (the same Newton iteration)."""
    pts, cyc = np.array(points), np.array(cycles)
    params = R.RunningParams.create(**{n: pts[:, k] for k, n in enumerate(NAMES)})
    x0 = cyc[:, :5].copy()
    x0[:, 0] = pts[:, -1]
    s = R.find_cycle(params, pts[:, -1], guess=x0, gamma_guess=cyc[:, 5], chunk_size=2,
                     progress=False)
    # converged cycles, possibly flagged: a conservative cycle lands with zero impulse, so
    # half of its neighbours land with a (tiny) negative one
    st = np.asarray(s.status)
    assert np.all((st == Status.OK) | np.asarray(is_flag(st))), st
    return np.concatenate([np.asarray(s.state), np.asarray(s.solved)[:, None],
                           np.asarray(s.stride.speed)[:, None]], axis=1)
