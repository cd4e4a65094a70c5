"""The exact walker as a gait-layer model (:class:`jaxgait.walking.ExactWalker`).

One small batch of step angles is solved once by each driver of :func:`jaxgait.gait.find_cycle`
(module fixtures) and checked against independent routes: the one-by-one
:func:`exact_steady_cycle` (its own compiled solve, with an implicit-function step), the
energy balance of the cycle (heel-strike loss = gravity work per step), ∇S and its
eigenvalues against (Richardson-extrapolated) central differences of :func:`exact_step`, and
the exact report of the command line.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait.walking as W
from jaxgait import Status, gait

P = W.WalkerParams()
ALPHAS = np.array([0.1, 0.2, 0.3])


@pytest.fixture(scope="module")
def model():
    return W.ExactWalker()


@pytest.fixture(scope="module")
def guesses(linear_cycle):
    """The linearised cycles (the model's default guess, from the session's compiled solve:
    passing them keeps the test from compiling the vmapped default guess again)."""
    lin = [linear_cycle(P, a) for a in ALPHAS]
    x0 = np.stack([np.concatenate([[a], np.asarray(c.omega)]) for a, c in zip(ALPHAS, lin)])
    return x0, np.array([float(c.gamma) for c in lin])


def _find(model, guesses, driver):
    # two lanes per call (workers=1, chunk_size=2 for the queue): the same compiled Newton
    # step as walking_cycle_report(exact=True), which solves one cycle (in the 2-lane bucket)
    x0, g0 = guesses
    kw = dict(workers=1, chunk_size=2) if driver == "queue" else {}
    return gait.find_cycle(model, W.ExactWalkerParams(walker=P), ALPHAS, guess=x0,
                           solved_guess=g0, driver=driver, progress=False, **kw)


@pytest.fixture(scope="module")
def queue(model, guesses):
    return _find(model, guesses, "queue")


@pytest.fixture(scope="module")
def while_(model, guesses):
    return _find(model, guesses, "while")


def _newton_matrix(jac, dsdg):
    """∂(S − x)/∂(Ω_C, Ω_F, γ) at a cycle (α0 pinned)."""
    return jnp.concatenate([(jac - jnp.eye(3))[:, 1:], dsdg[:, None]], axis=1)


def test_model_definition(model):
    assert model.state_names == ("alpha", "omega_c", "omega_f")
    assert (model.pinned, model.pinned_name, model.solved) == (0, "alpha0", "gamma")
    assert model.n_unknowns == 3 and model.neutral_modes == ()
    assert W.ExactWalkerAtSlope().free == (0, 1, 2)
    prm = W.ExactWalkerParams(walker=P, gamma=0.01)
    assert float(model.get_param(model.set_param(prm, "R", 0.3), "R")) == 0.3
    assert float(model.get_param(model.set_param(prm, "gamma", 0.02), "gamma")) == 0.02
    assert float(model.set_param(prm, "gamma", 0.02).walker.R) == float(P.R)
    with pytest.raises(ValueError, match="unknown"):
        model.get_param(prm, "theta_ct")
    with pytest.raises(ValueError, match="delta_l"):
        model.validate(W.WalkerParams(delta_l=0.05))
    assert isinstance(model.validate(P), W.ExactWalkerParams)  # a bare WalkerParams: γ = 0
    with pytest.raises(ValueError, match="alpha0"):
        gait.find_cycle(model, prm, 1.2)


def test_queue_matches_one_by_one(queue, guesses, exact_cycle):
    """The batch against the one-by-one exact_steady_cycle (from the same linearised guess).
    The batch converges to max|S(x) − x| < 1e-10 (the layer's default), the one-by-one solve
    to < 1e-12 and then one Newton (implicit-function) step; an error in the unknowns is at
    most ‖J⁻¹‖·residual with J the Newton matrix, so the bound is 10·‖J⁻¹‖·(residual of the
    batch) + 1e-13 (rounding of the stride).  τ0 and ∇S (smooth in the unknowns, derivatives
    O(1)) within 1e-8."""
    assert np.all(np.asarray(queue.status) == Status.OK)
    x0, g0 = guesses
    for i, a in enumerate(ALPHAS):
        one = exact_cycle(P, a, np.concatenate([[g0[i]], x0[i, 1:]]))
        assert int(one.status) == Status.OK and float(one.residual) < 1e-12
        J = _newton_matrix(queue.jacobian[i], queue.dS_dsolved[i])
        tol = 10 * np.linalg.norm(np.linalg.inv(J), 2) * float(queue.residual[i]) + 1e-13
        assert abs(float(queue.gamma[i] - one.gamma)) < tol
        np.testing.assert_allclose(queue.state[i], np.concatenate([[a], one.omega]), rtol=0,
                                   atol=tol)
        assert abs(float(queue.stride.tau[i] - one.tau0)) < 1e-8
        np.testing.assert_allclose(queue.jacobian[i], one.S[:3], rtol=0, atol=1e-8)


def test_while_matches_queue(queue, while_):
    """Same model, same Newton iteration, same guess: the drivers only schedule the trials
    differently, so the cycles agree to rounding (1e-12)."""
    assert np.all(np.asarray(while_.status) == Status.OK)
    for a, b in [(queue.state, while_.state), (queue.gamma, while_.gamma),
                 (queue.stride.tau, while_.stride.tau), (queue.jacobian, while_.jacobian),
                 (queue.modes.eigenvalues, while_.modes.eigenvalues)]:
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(queue.iterations, while_.iterations)


def test_energy_balance(queue):
    """Heel strike dissipates what gravity puts in per step (a passive steady cycle).  With
    E = mechanical_energy (each state in its own stance frame) and KE = E − E(speeds 0): the
    kinetic energy lost at heel strike, KE(x⁻) − KE(x⁺), equals sin γ · d, d = 2Rα0 +
    2(1 − R) sin α0 the footfall spacing (the machine's configuration repeats d further down
    the slope).  The remainder is E(x⁻) − E(x⁺): the energy drift of the fixed-step RK4
    stance (measured 4e-14 at dt = 0.01, 1e-15 at dt = 0.005) plus the effect of the cycle
    residual (< 1e-10 in the state, × |∂KE/∂Ω| < 0.5): tolerance 1e-10, against losses of
    8e-5 … 6e-3."""
    R = float(P.R)
    n = len(ALPHAS)
    g = np.asarray(queue.gamma)
    xm = np.asarray(queue.stride.x_minus)
    xp = np.concatenate([np.stack([-ALPHAS, np.pi + ALPHAS], 1), np.asarray(queue.state[:, 1:])],
                        axis=1)
    still = lambda x: np.concatenate([x[:, :2], np.zeros((n, 2))], axis=1)  # noqa: E731
    # one compiled evaluation of E for all states: pre, pre at rest, post, post at rest
    xs = np.concatenate([xm, still(xm), xp, still(xp)])
    E = np.asarray(jax.jit(jax.vmap(W.mechanical_energy, in_axes=(None, 0, 0)))(
        P, xs, np.tile(g, 4)))
    ke_minus, ke_plus = E[:n] - E[n:2 * n], E[2 * n:3 * n] - E[3 * n:]
    loss = ke_minus - ke_plus
    work = np.sin(g) * (2 * R * ALPHAS + 2 * (1 - R) * np.sin(ALPHAS))
    assert np.all(loss > 0) and np.all(work > 0)
    np.testing.assert_allclose(loss, work, rtol=0, atol=1e-10)
    # heel strike: symmetric legs, swing leg ahead, at the cycle's next step angle
    np.testing.assert_allclose(xm[:, 0] + xm[:, 1], np.pi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(xm[:, 0], ALPHAS, rtol=0, atol=1e-9)


def test_eigenvalues_against_finite_differences(queue, exact_step):
    """∇S of the layer (jacfwd through the event-located RK4 stance) against finite
    differences of exact_step.  Plain central differences err by −h²·S‴/6, and S‴ is large
    at small steps (∂³α⁺/∂α³ ≈ 1e4 at α0 = 0.1: the error is 2e-5 at h = 1e-4, 2e-7 at
    1e-5, falling as h²), so they are Richardson-extrapolated from h = 1e-4 and 5e-5: the h²
    terms cancel, leaving O(h⁴) ≲ 1e-10, and rounding ~1e-16/h ≈ 2e-12; we allow 1e-8 on
    entries.  Eigenvalues then agree within the Bauer–Fike bound κ(V)·‖ΔJ‖₂ (V the
    eigenvectors; ×10 margin).  The modes: no neutral one — a structural eigenvalue 1 would
    show to ~1e-9 (as the runner's speed mode does); here the nearest is 0.948 at α0 = 0.1,
    so none within 1e-3: cycles at a fixed slope are isolated — the speed mode a real
    eigenvalue, the complex pair swing."""
    for i in range(len(ALPHAS)):
        x0, g = np.asarray(queue.state[i]), float(queue.gamma[i])
        f = lambda x: np.asarray(exact_step(P, x, g).state)  # noqa: E731
        D = lambda h: np.stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h)  # noqa: E731
                                for e in np.eye(3)], axis=1)
        J_fd = (4 * D(5e-5) - D(1e-4)) / 3
        J = np.asarray(queue.jacobian[i])
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-8)
        z = np.asarray(queue.modes.eigenvalues[i])
        z_fd = np.linalg.eigvals(J_fd)
        V = np.asarray(queue.modes.eigenvectors[i])
        bound = np.linalg.cond(V) * np.linalg.norm(J - J_fd, 2) * 10 + 1e-12
        for zi in z:
            assert np.min(np.abs(z_fd - zi)) < bound
        labels = np.asarray(queue.modes.labels[i])
        assert not np.any(np.asarray(queue.modes.neutral[i]))
        assert np.min(np.abs(z - 1)) > 1e-3
        assert labels[0] == 0 and np.all(labels[1:] == 1) and z[0].imag == 0
        assert abs(z[1] - np.conj(z[2])) < 1e-14  # the swing pair (default biped)
        assert float(queue.modes.max_magnitude[i]) == pytest.approx(np.max(np.abs(z)))


def test_report_exact(queue):
    """walking_cycle_report(exact=True) goes through the model: the same cycle as the batch
    (same guess, same compiled step: to rounding), the linear report's keys, speed first."""
    rep = W.walking_cycle_report({"alpha0": 0.2}, exact=True)
    assert set(rep) == set(W.walking_cycle_report({"alpha0": 0.2}, exact=False))
    assert rep["status"] == "converged" and rep["model"] == "exact" and rep["omega_F"] is None
    i = 1  # ALPHAS[1] == 0.2
    assert rep["gamma"] == pytest.approx(float(queue.gamma[i]), rel=0, abs=1e-14)
    assert rep["tau0"] == pytest.approx(float(queue.stride.tau[i]), rel=0, abs=1e-13)
    np.testing.assert_allclose(rep["omega"], queue.state[i, 1:], rtol=0, atol=1e-14)
    eig = np.array([complex(*z) for z in rep["eigenvalues"]])
    np.testing.assert_allclose(eig, queue.modes.eigenvalues[i], rtol=0, atol=1e-12)
    assert eig[0].imag == 0 and rep["max_abs_z"] == pytest.approx(np.max(np.abs(eig)))
