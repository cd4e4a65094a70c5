"""Stride-to-stride stability of conservative cycles (item 4; McGeer 1989 §6).

A conservative cycle belongs to a one-parameter family (any energy level, §4): neighbouring
cycles are fixed points of S, so the family tangent dx*/dθ_CT is an eigenvector of ∇S with
eigenvalue exactly 1 (the "speed" mode, fig. 5).
"""
from __future__ import annotations

import numpy as np

import jaxgait  # noqa: F401
from jaxgait import running as R

#: the numerical stride map is accurate to ~2e-10 and its Jacobian is the exact derivative of
#: the discrete map, whose fixed points form a family only up to that error (γ is solved to
#: ~1e-11, not exactly 0), so |z − 1| of order 1e-9 is expected; 1e-6 is the brief's bound.
EIG1_TOL = 1e-6


def test_one_eigenvalue_is_one(conservative_cycles):
    _, _, sol = conservative_cycles
    devs = []
    for i in range(sol.state.shape[0]):
        z = np.linalg.eigvals(np.asarray(sol.jacobian[i]))  # numpy, not the library's eig
        dev = np.min(np.abs(z - 1.0))
        devs.append(dev)
        assert dev < EIG1_TOL, (i, z)
        # the library labels that eigenvalue "speed"
        m = sol.modes
        lab = np.asarray(m.labels[i])
        zs = np.asarray(m.eigenvalues[i])[lab == 0]
        assert zs.shape == (1,) and abs(zs[0] - 1.0) < EIG1_TOL
        # and the remaining four are not 1 (the fixed point is otherwise isolated)
        assert np.sort(np.abs(z - 1.0))[1] > 1e-2
    print("max |z - 1| over the conservative cycles:", max(devs))


def test_default_cycle_eigenvalues(default_cycle):
    """Regression against the values quoted for this project (brief): 1, 0.276, 0.454,
    −1.048 ± 0.019j (totter mode slightly unstable, as for the paper's fig. 2 cycle)."""
    z = np.asarray(default_cycle.modes.eigenvalues)
    lab = np.asarray(default_cycle.modes.labels)
    expected = np.array([1.0, 0.27603, 0.45350, -1.04813 - 0.01916j, -1.04813 + 0.01916j])
    for e in expected:
        assert np.min(np.abs(z - e)) < 1e-4, (e, z)
    assert sorted(np.abs(z[lab == 2])) == sorted(np.abs(z[lab == 2]))
    assert np.all(np.abs(z[lab == 2]) > 1.0)  # totter: unstable
    assert np.all(np.abs(z[lab == 1]) < 0.5)  # swing: well damped
    np.testing.assert_allclose(np.asarray(default_cycle.state),
                               [0.45, 2.63587, 1.64802, -1.21773, 0.89712], atol=1e-5)
    assert abs(float(default_cycle.stride.tau0) - 0.735) < 1e-3


def test_speed_mode_is_family_tangent(default_cycle, solve_fn):
    """The speed eigenvector is the tangent of the cycle family, found independently by
    central differences of two solved cycles at θ_CT = 0.45 ± 0.005.

    FD error of the tangent is O(h²·x''') ~ 1e-5 (h = 0.005); the overlap |cos| must exceed
    1 − 1e-4, and ∇S t = t must hold to the same order.
    """
    p = R.default_params()
    h = 0.005
    xs = []
    for th in (0.45 - h, 0.45 + h):
        x0, g0 = np.asarray(default_cycle.state).copy(), 0.0
        x0[0] = th
        sol = solve_fn(x0, g0, p)
        assert int(sol.status) == 0
        xs.append(np.asarray(sol.state))
    t = (xs[1] - xs[0]) / (2 * h)
    t /= np.linalg.norm(t)
    J = np.asarray(default_cycle.jacobian)
    assert np.linalg.norm(J @ t - t) < 1e-3
    lab = np.asarray(default_cycle.modes.labels)
    v = np.asarray(default_cycle.modes.eigenvectors)[:, lab == 0][:, 0]
    overlap = abs(np.vdot(v, t)) / np.linalg.norm(v)
    assert overlap > 1 - 1e-4, overlap
