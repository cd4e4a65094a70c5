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


@pytest.fixture(scope="module")
def branch():
    return cont.trace(bratu, jnp.zeros(N), 0.0, ds=0.2, max_steps=60, p_min=-1.0, p_max=4.0,
                      ds_max=1.0)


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
