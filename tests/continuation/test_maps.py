"""Fixed points of maps: flip, branch point, fold and Neimark-Sacker detection."""
import jax.numpy as jnp
import numpy as np
import pytest

import continuation as cont


def logistic(u, r):
    return r * u * (1.0 - u)


def quadratic(u, p):
    """u -> u + p - u^2: fixed points u = +-sqrt(p) (fold at p = 0), multiplier 1 - 2u
    (flip at u = 1, p = 1)."""
    return u + p - u**2


def delayed_logistic(u, r):
    """(x, y) -> (r x (1 - y), x): fixed point x = y = 1 - 1/r, Jacobian det = r - 1, so a
    Neimark-Sacker bifurcation at r = 2 with multipliers exp(+-i pi/3)."""
    return jnp.array([r * u[0] * (1.0 - u[1]), u[0]])


def saddle_like(u, p):
    """Fixed point 0 with real multipliers 2 and p: their product crosses 1 at p = 1/2
    (a neutral saddle, not a Neimark-Sacker point)."""
    return jnp.array([2.0 * u[0], p * u[1]])


LOG = cont.fixed_point_problem(logistic)


def _trace(g, u0, p0, **kw):
    f, extras_fn, tests = cont.fixed_point_problem(g)
    return cont.trace(f, jnp.asarray(u0), p0, extras_fn=extras_fn, test_functions=tests, **kw)


def test_logistic_flip():
    b = _trace(logistic, [1 - 1 / 1.5], 1.5, p_min=0.5, p_max=3.5,
               options=cont.ContinuationOptions(ds=0.05, max_steps=200))
    assert b.stop_reason == "p_max"
    kinds = [sp.kind for sp in b.special_points]
    assert kinds == ["flip"]
    sp = b.special_points[0]
    assert abs(sp.p - 3.0) < 1e-9
    np.testing.assert_allclose(sp.u, [2.0 / 3.0], atol=1e-9)
    np.testing.assert_allclose(sp.extras["multipliers"], [-1.0], atol=1e-8)
    # extras along the branch: the multiplier of x* = 1 - 1/r is 2 - r
    np.testing.assert_allclose(b.extras["multipliers"].real[:, 0], 2.0 - b.p, atol=1e-9)


def test_logistic_branch_point():
    b = _trace(logistic, [1 - 1 / 1.5], 1.5, p_min=0.5, p_max=3.5, direction=-1,
               options=cont.ContinuationOptions(ds=0.05, max_steps=200))
    assert [sp.kind for sp in b.special_points] == ["branch_point"]
    sp = b.special_points[0]
    # transcritical crossing with x = 0 at r = 1: singular bordered Jacobian, so the location is
    # only ~sqrt(newton_tol) accurate
    assert abs(sp.p - 1.0) < 1e-5 and abs(sp.u[0]) < 1e-5
    assert b.u[-1, 0] < 0  # went straight through onto x* = 1 - 1/r < 0


def test_map_fold_is_not_branch_point():
    b = _trace(quadratic, [0.5], 0.25, p_min=-1.0, p_max=1.5, direction=-1,
               options=cont.ContinuationOptions(ds=0.05, max_steps=300))
    # det(g_u - I) changes sign at the fold too, but it is reported once, as a fold; on the
    # lower branch u = -sqrt(p) the multiplier 1 + 2 sqrt(p) never reaches -1 (no flip)
    assert np.any(np.diff(np.sign(b.test_values["branch_point"])) != 0)
    assert [sp.kind for sp in b.special_points] == ["fold"]
    fold = b.special_points[0]
    assert abs(fold.p) < 1e-10 and abs(fold.extras["multipliers"][0] - 1.0) < 1e-8
    assert b.stop_reason == "p_max" and b.u[-1, 0] < 0


def test_map_flip_upper_branch():
    b = _trace(quadratic, [0.5], 0.25, p_min=-1.0, p_max=1.5,
               options=cont.ContinuationOptions(ds=0.05, max_steps=300))
    assert [sp.kind for sp in b.special_points] == ["flip"]
    sp = b.special_points[0]
    assert abs(sp.p - 1.0) < 1e-9 and abs(sp.u[0] - 1.0) < 1e-9


def test_delayed_logistic_neimark_sacker():
    b = _trace(delayed_logistic, [0.3, 0.3], 1.5, p_min=1.1, p_max=2.5,
               options=cont.ContinuationOptions(ds=0.05, max_steps=200))
    assert [sp.kind for sp in b.special_points] == ["neimark_sacker"]
    sp = b.special_points[0]
    assert abs(sp.p - 2.0) < 1e-9
    lam = np.asarray(sp.extras["multipliers"])
    np.testing.assert_allclose(np.abs(lam), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.abs(np.angle(lam))), [np.pi / 3] * 2, atol=1e-8)


def test_real_reciprocal_pair_is_not_neimark_sacker():
    b = _trace(saddle_like, [0.0, 0.0], 0.2, p_min=0.1, p_max=0.8,
               options=cont.ContinuationOptions(ds=0.05, max_steps=100))
    assert b.stop_reason == "p_max"
    # the test function did change sign ...
    assert np.any(np.diff(np.sign(b.test_values["neimark_sacker"])) != 0)
    assert b.special_points == []  # ... but the crossing was rejected (real pair)


def test_multipliers_extras_match_direct_evaluation():
    f, extras_fn, tests = LOG
    b = cont.trace(f, jnp.array([0.5]), 2.0, p_min=1.5, p_max=3.5, extras_fn=extras_fn,
                   test_functions=tests, options=cont.ContinuationOptions(ds=0.1, max_steps=5))
    for u, p, lam in zip(b.u, b.p, b.extras["multipliers"]):
        direct = np.asarray(extras_fn(jnp.asarray(u), p)["multipliers"])  # differentiates g
        np.testing.assert_allclose(lam, direct, atol=1e-12)
    np.testing.assert_allclose(np.asarray(f(jnp.asarray(b.u[-1]), b.p[-1])), 0.0, atol=1e-10)
