"""1-D Bratu problem u'' + lam e^u = 0, u(0) = u(1) = 0, N = 20 interior points.

The fold is checked against an independent scipy solve of the extended system
[F = 0, F_u v = 0, mean(v) = 1] with a hand-written numpy Jacobian-free residual.  At N = 20
(h = 1/21) the discrete fold is lam = 3.50968..., below the continuum value 3.51383 by the
O(h^2) discretisation error (about 4.2e-3 here; 1.1e-3 at N = 40).
"""
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize

import continuation as cont

N = 20
H = 1.0 / (N + 1)
LAMBDA_CONTINUUM = 3.513830719


def bratu(u, lam):
    up = jnp.concatenate([u[1:], jnp.zeros(1)])
    um = jnp.concatenate([jnp.zeros(1), u[:-1]])
    return (up - 2.0 * u + um) / H**2 + lam * jnp.exp(u)


def reference_fold():
    x = np.linspace(H, 1 - H, N)
    off = np.ones(N - 1)
    a = (np.diag(-2.0 * np.ones(N)) + np.diag(off, 1) + np.diag(off, -1)) / H**2

    def extended(z):
        u, v, lam = z[:N], z[N:2 * N], z[-1]
        fu = a + lam * np.diag(np.exp(u))
        return np.concatenate([a @ u + lam * np.exp(u), fu @ v, [v.mean() - 1.0]])

    z0 = np.concatenate([1.19 * 4 * x * (1 - x), np.sin(np.pi * x), [3.5]])
    sol = scipy.optimize.root(extended, z0, method="hybr", tol=1e-14)
    assert np.max(np.abs(extended(sol.x))) < 1e-9
    return sol.x[-1], sol.x[:N]


OPTIONS = cont.ContinuationOptions(ds=0.2, max_steps=60, ds_max=1.0)


@pytest.fixture(scope="module")
def branch():
    """The branch traced with the keywords of before :class:`ContinuationOptions` (still
    accepted for one release, with a deprecation warning)."""
    with pytest.warns(DeprecationWarning, match="ContinuationOptions"):
        return cont.trace(bratu, jnp.zeros(N), 0.0, ds=0.2, max_steps=60, p_min=-1.0,
                          p_max=4.0, ds_max=1.0)


def test_bratu_fold(branch):
    lam_ref, u_ref = reference_fold()
    folds = branch.special("fold")
    assert len(folds) == 1
    sp = folds[0]
    assert abs(sp.p - lam_ref) < 1e-8
    np.testing.assert_allclose(sp.u, u_ref, atol=1e-5)  # u is only O(sqrt) determined at a fold
    assert abs(sp.p - LAMBDA_CONTINUUM) < 6e-3  # discretisation error at N = 20
    assert np.max(branch.p) <= lam_ref + 1e-10  # no point beyond the fold
    assert branch.u[-1].max() > 2.0  # continued onto the upper branch


def test_bratu_points_solve(branch):
    res = [np.max(np.abs(np.asarray(bratu(jnp.asarray(u), p)))) for u, p in zip(branch.u, branch.p)]
    assert max(res) < 1e-8


def _same_branch(a, b):
    for name in ("u", "p", "tangents", "ds", "newton_iterations"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.test_values.keys() == b.test_values.keys()
    for k in a.test_values:
        np.testing.assert_array_equal(a.test_values[k], b.test_values[k])
    assert [(sp.kind, sp.p, sp.index) for sp in a.special_points] == \
        [(sp.kind, sp.p, sp.index) for sp in b.special_points]
    assert a.stop_reason == b.stop_reason


def test_options_give_the_branch_of_the_keywords(branch, recwarn):
    """``options=ContinuationOptions(...)`` traces the same branch, bit for bit, as the
    deprecated keywords (no warning then); keywords merged into options too."""
    by_options = cont.trace(bratu, jnp.zeros(N), 0.0, p_min=-1.0, p_max=4.0, options=OPTIONS)
    assert not [w for w in recwarn if issubclass(w.category, DeprecationWarning)]
    _same_branch(by_options, branch)
    with pytest.warns(DeprecationWarning, match=r"trace\(ds_max=\.\.\.\)"):
        merged = cont.trace(bratu, jnp.zeros(N), 0.0, p_min=-1.0, p_max=4.0, ds_max=1.0,
                            options=cont.ContinuationOptions(ds=0.2, max_steps=60))
    _same_branch(merged, branch)


def test_trace_batch_options_give_the_branches_of_the_keywords():
    """Two Bratu branches batched, by options and by the deprecated keywords: the same
    branches bit for bit, and each equal to rounding to its one-at-a-time trace."""
    u0s, p0s = np.zeros((2, N)), np.array([0.0, 1.0])
    short = cont.ContinuationOptions(ds=0.2, max_steps=4, ds_max=1.0)
    kw = dict(p_min=-1.0, p_max=4.0)
    by_options = cont.trace_batch(bratu, u0s, p0s, options=short, **kw)
    with pytest.warns(DeprecationWarning, match="trace_batch"):
        by_keywords = cont.trace_batch(bratu, u0s, p0s, ds=0.2, max_steps=4, ds_max=1.0, **kw)
    for a, b in zip(by_options, by_keywords):
        _same_branch(a, b)
    one = cont.trace(bratu, jnp.zeros(N), 1.0, options=short, **kw)
    np.testing.assert_allclose(by_options[1].p, one.p, rtol=0, atol=1e-12)


@pytest.mark.parametrize("field, value", [
    ("ds", 0.0), ("ds", float("nan")), ("max_steps", 0), ("max_steps", 2.5),
    ("ds_min", 0.5), ("ds_min", -1.0), ("ds_max", 0.1), ("newton_tol", 0.0),
    ("max_newton", 0), ("locate_tol", -1e-3), ("progress", "yes")])
def test_bad_option_fields_are_refused_by_name(field, value):
    fields = dict(ds=0.2, max_steps=10)
    fields[field] = value
    with pytest.raises(ValueError, match=field):
        cont.ContinuationOptions(**fields)


def test_a_field_given_twice_or_not_at_all_is_refused():
    kw = dict(p_min=-1.0, p_max=4.0)
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="ds given both"):
        cont.trace(bratu, jnp.zeros(N), 0.0, options=OPTIONS, ds=0.1, **kw)
    with pytest.warns(DeprecationWarning), \
            pytest.raises(ValueError, match="ds_max given both"):
        cont.trace_batch(bratu, np.zeros((1, N)), np.zeros(1), options=OPTIONS, ds_max=2.0,
                         **kw)
    with pytest.raises(ValueError, match="ContinuationOptions"):
        cont.trace(bratu, jnp.zeros(N), 0.0, **kw)  # neither ds nor max_steps
    with pytest.raises(ValueError, match="options must be"):
        cont.trace(bratu, jnp.zeros(N), 0.0, options=dict(ds=0.2, max_steps=3), **kw)
    with pytest.raises(TypeError, match="stepsize"):
        cont.trace(bratu, jnp.zeros(N), 0.0, options=OPTIONS, stepsize=0.1, **kw)
