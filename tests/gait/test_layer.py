"""The gait layer on toy models whose cycles, multipliers and bifurcations are known in closed
form: an affine map ``x⁺ = A(p) x + b`` has the one fixed point ``x* = (I − A)⁻¹ b`` and
multipliers ``eig A``; with ``A = [[a, 0], [0, q]]`` a multiplier crosses −1 (a flip) exactly
at ``a = −1``.  No integration, so everything compiles in a second.
"""
from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait
from jaxgait import Status
from jaxgait.gait import GaitFamily, GaitModel, find_cycle, trace_family
from toy_models import Affine, P, PinnedAffine


BASE = P(a=0.3, q=0.5, b0=1.0, b1=-2.0)


def fixed_point(p):
    return np.array([p.b0 / (1 - p.a), p.b1 / (1 - p.q)])


@pytest.mark.parametrize("driver", ["queue", "while"])
def test_cycles_and_multipliers_of_an_affine_map(driver):
    sets = P(a=np.array([0.3, -0.5, 0.8]), q=np.array([0.5, 0.2, -0.9]), b0=1.0, b1=-2.0)
    sol = find_cycle(Affine(), sets, driver=driver, chunk_size=4)
    assert np.all(np.asarray(sol.status) == Status.OK)
    for i in range(3):
        pi = P(*(np.asarray(f)[i] if np.ndim(f) else f for f in sets))
        np.testing.assert_allclose(np.asarray(sol.state[i]), fixed_point(pi), atol=1e-12)
        np.testing.assert_allclose(np.sort_complex(np.asarray(sol.modes.eigenvalues[i])),
                                   np.sort_complex(np.array([pi.a, pi.q], complex)), atol=1e-14)
    # a model without a solved parameter reports NaN for it; the default gait label is 0
    assert np.all(np.isnan(np.asarray(sol.solved)))
    assert np.all(np.asarray(sol.gait) == 0)


def test_queue_progress_shows_the_finishing_stage(capsys):
    """Issue 13 item 11: the bar says when it compiles, counts cycles solved, then says it is
    finishing (the eigenvalues and outputs of each solved lane, compiled at its first call)
    and counts the cycles finished, so a bar at 100 % "solved" does not sit silently.  (Newton
    options of its own: the queue's executables are cached per options, and this test needs
    its compilations to happen here.)"""
    from jaxgait.gait import NewtonOptions

    n = 6
    sets = P(a=np.full(n, 0.5), q=np.linspace(0.1, 0.6, n), b0=np.ones(n), b1=np.ones(n))
    sol = find_cycle(Affine(), sets, driver="queue", chunk_size=2, workers=1, progress=True,
                     newton=NewtonOptions(max_iterations=17))
    assert np.all(np.asarray(sol.status) == Status.OK)
    err = capsys.readouterr().err
    assert "compiling the Newton step" in err
    assert "(finishing)" in err and f"finished {n}/{n}" in err, err[-400:]


def test_pinned_coordinate_and_solved_parameter():
    """With x0 pinned at 0.5 and b0 solved: b0 = (1 − a)·0.5, x1 = b1/(1 − q)."""
    sol = find_cycle(PinnedAffine(), P(a=0.3, q=0.5, b0=0.0, b1=-2.0), 0.5)
    assert int(sol.status) == Status.OK
    np.testing.assert_allclose(float(sol.solved), 0.7 * 0.5, atol=1e-12)
    np.testing.assert_allclose(np.asarray(sol.state), [0.5, -4.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(sol.dS_dsolved), [1.0, 0.0], atol=1e-14)


def test_failures_carry_their_status_and_throw_raises():
    bad = BASE._replace(q=1.5)
    sol = find_cycle(Affine(), bad)
    assert int(sol.status) == Status.NO_EVENT
    with pytest.raises(jaxgait.SolveError, match="no event"):
        find_cycle(Affine(), bad, throw=True)


@pytest.mark.parametrize("door", ["solve_cycle", "steady_cycle"])
def test_throw_on_the_single_cycle_doors(door):
    """``throw=`` on ``gait.solve_cycle`` and ``gait.steady_cycle`` (issue 29): a failed
    cycle raises naming its status in words, a converged one does not; under ``jit`` the
    status is traced, so ``throw=True`` is refused there (``throw=False`` compiles as
    before)."""
    import jax

    from jaxgait.gait import solve_cycle, steady_cycle

    def call(p, throw):
        if door == "solve_cycle":
            return solve_cycle(Affine(), jnp.zeros(2), 0.0, p, throw=throw)
        return steady_cycle(Affine(), p, order=1, throw=throw)

    ok = call(BASE, True)
    assert int(ok.status) == Status.OK
    np.testing.assert_allclose(np.asarray(ok.state), fixed_point(BASE), atol=1e-12)
    with pytest.raises(jaxgait.SolveError, match=r"failed for 1 of 1 element\(s\) \(no event\)"):
        call(BASE._replace(q=1.5), True)
    assert int(call(BASE._replace(q=1.5), False).status) == Status.NO_EVENT
    with pytest.raises(ValueError, match="throw=True needs concrete results"):
        jax.jit(lambda q: call(BASE._replace(q=q), True))(0.5)


class TwoGaits(Affine):
    """Affine, its cycles labelled by the sign of x1 (b1/(1 − q))."""

    gait_names: ClassVar[tuple] = ("down", "up")

    def classify(self, x, solved, outputs):
        return (x[1] > 0).astype(jnp.int32)


@pytest.mark.parametrize("driver", ["queue", "while"])
def test_only_converged_elements_carry_results(driver):
    """Issue 28: a batch of a converged set, a failed one (q ≥ 1: the map's stride fails,
    NO_EVENT) and a flagged one (converged to the gait not asked for).  The failure's results
    are NaN, its last iterate (the default guess, the origin: no trial was ever accepted)
    kept apart; the converged and flagged sets carry their closed-form cycles and
    multipliers, as each solved alone."""
    sets = P(a=np.array([0.3, 0.3, 0.3]), q=np.array([0.5, 1.5, 0.5]), b0=1.0,
             b1=np.array([-2.0, -2.0, 2.0]))
    sol = find_cycle(TwoGaits(), sets, driver=driver, chunk_size=4, gaits=("down",))
    np.testing.assert_array_equal(np.asarray(sol.status),
                                  [Status.OK, Status.NO_EVENT, Status.OTHER_GAIT])
    for name, a in [("state", sol.state), ("jacobian", sol.jacobian),
                    ("dS_dsolved", sol.dS_dsolved), ("norm", sol.stride["norm"]),
                    ("eigenvalues", sol.modes.eigenvalues),
                    ("eigenvectors", sol.modes.eigenvectors),
                    ("max_magnitude", sol.modes.max_magnitude)]:
        a = np.asarray(a).reshape(3, -1)
        assert np.all(np.isnan(a[1])), name
        assert np.all(np.isfinite(a[[0, 2]])), name
    np.testing.assert_array_equal(np.asarray(sol.last_iterate[1]), [0.0, 0.0])
    # kept: a failed stride scores +inf, and the trial was counted
    assert float(sol.residual[1]) == np.inf and int(sol.iterations[1]) >= 1
    assert int(sol.gait[1]) == -1 and int(sol.gait[2]) == 1
    for i in (0, 2):
        pi = P(0.3, float(sets.q[i]), 1.0, float(sets.b1[i]))
        np.testing.assert_allclose(np.asarray(sol.state[i]), fixed_point(pi), atol=1e-12)
        np.testing.assert_array_equal(np.asarray(sol.last_iterate[i]), np.asarray(sol.state[i]))
        np.testing.assert_allclose(np.sort(np.asarray(sol.modes.eigenvalues[i]).real),
                                   [0.3, 0.5], atol=1e-14)
        np.testing.assert_allclose(float(sol.modes.max_magnitude[i]), 0.5, atol=1e-14)
    with pytest.raises(jaxgait.SolveError, match="no event"):
        find_cycle(TwoGaits(), sets, driver=driver, chunk_size=4, throw=True)


def test_steady_cycle_of_a_failure_is_nan_and_differentiates_to_nan():
    """The differentiable door follows the rule: NaN values and derivatives for a failed
    cycle (its JVP evaluated at the last iterate, a finite point), exact ones where it
    converged (x0* = b0/(1 − a): ∂x0*/∂b0 = 1/(1 − a)); the last iterate of a converged
    cycle differentiates as its state."""
    import jax

    from jaxgait.gait import steady_cycle

    def x0_and_last(b0, q):
        sol = steady_cycle(Affine(), BASE._replace(b0=b0, q=q), order=1)
        return sol.state[0], sol.last_iterate[0], sol.status

    one = jnp.float64(1.0)  # arrays: a weakly typed Python float's tangent is dropped
    f = jax.jit(lambda b0, q: jax.jvp(lambda b: x0_and_last(b, q)[:2], (b0,), (one,)))
    (x, last), (dx, dlast) = f(one, jnp.float64(0.5))
    assert abs(float(x) - 1.0 / 0.7) < 1e-12 and float(last) == float(x)
    assert abs(float(dx) - 1.0 / 0.7) < 1e-10 and float(dlast) == float(dx)
    (x, last), (dx, dlast) = f(one, jnp.float64(1.5))
    assert np.isnan(float(x)) and float(last) == 0.0
    assert np.isnan(float(dx)) and np.isnan(float(dlast))


def test_a_batch_branch_whose_start_fails_has_no_numbers():
    """family_from_branch on continuation.trace_batch's branches: a start whose stride fails
    (q = 1.5: the corrector converges on S(x) − x, the status rejects it) keeps its single
    point, NaN; the other branch is the closed-form family x0 = b0/(1 − a)."""
    from jaxgait.gait import family_from_branch

    model = Affine()
    brs = _affine_batch_in_q(model, np.array([[BASE.b0 / 0.7, -4.0], [BASE.b0 / 0.7, 4.0]]),
                             np.array([0.5, 1.5]))
    good, bad = (family_from_branch(model, "q", br) for br in brs)
    assert len(bad.p) == 1 and np.all(np.isnan(bad.states)) and np.isnan(bad.solved).all()
    assert np.all(np.isnan(bad.eigenvalues)) and np.all(np.isnan(bad.max_magnitude))
    assert np.all(np.isnan(bad.outputs["norm"]))
    assert len(good.p) >= 2 and np.all(np.isfinite(good.eigenvalues))
    np.testing.assert_allclose(good.states[:, 1], BASE.b1 / (1 - good.p), atol=1e-10)


def _affine_batch_in_q(model, u0s, q0s):
    """Two Affine branches in ``q`` by ``continuation.trace_batch`` (two lanes: the tests
    that call it share the pool's compiled programs)."""
    import continuation
    from jaxgait.gait import FamilyExtras, family_problem

    prob, args = family_problem(model, "q", BASE)
    return continuation.trace_batch(
        prob, u0s, q0s, p_min=0.0, p_max=2.0,
        options=continuation.ContinuationOptions(ds=0.05, max_steps=4),
        extras_fn=FamilyExtras(prob), args=args,
        status_fn=lambda u, p, ex: int(np.asarray(ex["status"])) == Status.OK)


def test_a_batch_branch_whose_start_cannot_converge_is_an_empty_family(tmp_path):
    """At q = 1 the Affine cycle equation (q − 1)·x1 + b1 = 0 has no root (b1 ≠ 0): the
    start's Newton fails, trace_batch gives that branch ``"initial_correction_failed"`` and
    no extras, and family_from_branch an empty family that says why, beside a good one (the
    closed-form x1 = b1/(1 − q)); the empty family saves and loads."""
    from jaxgait.gait import GaitFamily, family_from_branch

    model = Affine()
    brs = _affine_batch_in_q(model, np.array([[BASE.b0 / 0.7, -4.0], [BASE.b0 / 0.7, 4.0]]),
                             np.array([0.5, 1.0]))
    assert brs[1].stop_reason == "initial_correction_failed" and brs[1].extras is None
    good, empty = (family_from_branch(model, "q", br) for br in brs)
    np.testing.assert_allclose(good.states[:, 1], BASE.b1 / (1 - good.p), atol=1e-10)
    assert empty.stop_reason == "initial_correction_failed"
    assert "could not be corrected" in empty.end and "p0=1.0" in empty.end
    n = model.state_size
    assert empty.p.shape == (0,) and empty.states.shape == (0, n) and empty.outputs == {}
    assert empty.eigenvalues.shape == (0, n) and empty.max_magnitude.shape == (0,)
    back = GaitFamily.load(empty.save(str(tmp_path / "empty")))
    assert back.stop_reason == empty.stop_reason and back.p.shape == (0,)


def test_bad_requests_are_refused_at_the_front_door():
    with pytest.raises(ValueError, match="guess must have shape"):
        find_cycle(Affine(), BASE, guess=np.zeros(3))
    with pytest.raises(ValueError, match="driver"):
        find_cycle(Affine(), BASE, driver="threads")
    with pytest.raises(ValueError, match="chunk_size"):
        find_cycle(Affine(), BASE, chunk_size=0)
    with pytest.raises(ValueError, match="no pinned coordinate"):
        find_cycle(Affine(), BASE, 0.3)
    with pytest.raises(ValueError, match="x0 must lie"):
        find_cycle(PinnedAffine(), BASE, np.nan)
    # chunk sizes from numpy are integers too
    assert int(find_cycle(Affine(), BASE, chunk_size=np.int64(2)).status) == Status.OK


def test_a_model_must_be_well_posed():
    class Under(GaitModel):
        state_names: ClassVar[tuple] = ("x0", "x1")
        pinned: ClassVar[int] = 0  # one unknown for two equations

        def stride(self, x, p):
            return x, {}, jnp.int32(0)

        def default_guess(self, p, pinned_value=None):
            return jnp.zeros(2), jnp.zeros(())

    with pytest.raises(ValueError, match="1 unknowns .* for 2 cycle equations"):
        Under()


def test_family_locates_the_flip_and_round_trips(tmp_path):
    """Continuing in a from 0 to −1.5: the multiplier a crosses −1 at a = −1 exactly."""
    fam = trace_family(Affine(), "a", 0.0, -1.5, BASE, ds=0.1, max_steps=100)
    flips = [sp for sp in fam.branch.special_points if sp.kind == "flip"]
    assert len(flips) == 1 and abs(flips[0].p + 1.0) < 1e-9
    boundary = [sp for sp in fam.branch.special_points if sp.kind == "stability_boundary"]
    assert len(boundary) == 1 and abs(boundary[0].p + 1.0) < 1e-9
    np.testing.assert_allclose(fam.states[:, 0], BASE.b0 / (1 - fam.p), atol=1e-12)
    # each tracked curve is one multiplier: the first is a itself, the second q throughout
    col_q = int(np.argmin(np.abs(np.abs(fam.eigenvalues[0]) - BASE.q)))
    np.testing.assert_allclose(fam.eigenvalues[:, col_q], BASE.q, atol=1e-14)
    np.testing.assert_allclose(fam.eigenvalues[:, 1 - col_q], fam.p, atol=1e-14)
    np.testing.assert_allclose(fam.outputs["norm"],
                               np.linalg.norm(np.stack([BASE.b0 / (1 - fam.p),
                                                        np.full_like(fam.p, -4.0)], 1), axis=1),
                               atol=1e-12)
    back = GaitFamily.load(fam.save(str(tmp_path / "fam")))
    for name in ("p", "states", "solved", "eigenvalues", "labels", "neutral"):
        np.testing.assert_array_equal(getattr(back, name), getattr(fam, name))
    assert back.end == fam.end and back.mode_names == fam.mode_names
    assert [sp.kind for sp in back.branch.special_points] == [
        sp.kind for sp in fam.branch.special_points]


# The status table a user reads is generated from the registry into the documentation site
# (docs/reference/statuses.md); tests/test_docs.py checks the built page holds every registered
# code, word and kind, and nothing else.


def test_max_magnitude_is_nan_where_an_eigenvalue_is_nan_in_a_large_batch():
    """max_magnitude of a failure is NaN, never a number below 1, in a batch of any size:
    against NumPy's max (which propagates NaN).  XLA:CPU's own max over the last axis of
    4096 rows returned −inf for a row holding NaN (and −inf < 1 reads as stable)."""
    from jaxgait.gait import Modes

    n = 4096
    rng = np.random.default_rng(0)
    z = rng.normal(size=(n, 5)) + 1j * rng.normal(size=(n, 5))
    z[::3] = np.nan
    z[1::3, 2] = np.nan
    neutral = np.zeros((n, 5), bool)
    neutral[:, 0] = True
    m = Modes(eigenvalues=jnp.asarray(z), eigenvectors=jnp.zeros((n, 5, 5), complex),
              labels=jnp.zeros((n, 5), jnp.int32), neutral=jnp.asarray(neutral))
    got = np.asarray(m.max_magnitude)
    np.testing.assert_array_equal(got, np.abs(z)[:, 1:].max(axis=1))
    assert np.isnan(got[::3]).all() and np.isnan(got[1::3]).all()
    assert np.isfinite(got[2::3]).all()


def test_family_residual_states_its_shape_as_tracing_finds_it():
    """``FamilyProblem.output_shape`` (the continuation layer's shape check without a trace)
    against ``jax.eval_shape`` of the residual itself, for a free, a pinned and the running
    model's family (tracing only, nothing compiled)."""
    import jax

    from jaxgait.gait import family_problem
    from jaxgait.running import RunningModel, default_params

    cases = [(Affine(), "a", BASE, None),
             (PinnedAffine(), "a", P(a=0.3, q=0.5, b0=0.0, b1=-2.0), 0.5),
             (RunningModel(), "K_hip", default_params(), 0.45)]
    for model, param, params, pinned in cases:
        F, args = family_problem(model, param, params, pinned)
        n = model.state_size if model.pinned is None else len(model.free) + 1
        u, p = jnp.zeros(n), jnp.asarray(0.2)
        traced = jax.eval_shape(lambda u, p: F(u, p, *args), u, p)
        stated = F.output_shape(u, p, *args)
        assert (stated.shape, stated.dtype) == (traced.shape, traced.dtype) == ((n,), jnp.float64)
