"""Two-parameter continuation of fold, flip and Neimark-Sacker points against analytic curves."""
import jax.numpy as jnp
import numpy as np
import pytest

import continuation as cont


def shifted(u, p, q):
    """u^2 + q u - p = 0: F_u = 2u + q = 0 gives the fold curve u = -q/2, p = -q^2/4."""
    return u**2 + q * u - p


def quad_map(u, p, q):
    """u -> p - u^2 + q u.  Fixed point u^2 + (1 - q) u - p = 0, multiplier q - 2u = -1 at
    u = (1 + q)/2, hence the flip curve p = (1 + q)(3 - q)/4 (p = 3/4 at q = 0)."""
    return p - u**2 + q * u


def forced_delayed_logistic(u, r, q):
    """(x, y) -> (r x (1 - y) + q, x).  Fixed point x = y, r x^2 + (1 - r) x - q = 0; Jacobian
    det = r x, so |lambda| = 1 at x = 1/r, i.e. the NS curve r = 2/(1 + q), x = (1 + q)/2
    (complex pair since trace^2 = (r - 1)^2 < 4 det = 4 there)."""
    return jnp.array([r * u[0] * (1.0 - u[1]) + q, u[0]])


def test_fold_curve():
    b1 = cont.trace(shifted, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0, direction=-1,
                    args=(0.0,), options=cont.ContinuationOptions(ds=0.1, max_steps=100))
    (fold,) = b1.special("fold")
    b = cont.trace_fold(shifted, fold, 0.0, ds=0.1, max_steps=100, q_min=-2.0, q_max=2.0)
    assert b.stop_reason == "p_max" and b.p[-1] == 2.0
    q, u, p = b.p, b.u[:, 0], b.u[:, 1]
    np.testing.assert_allclose(u, -q / 2, atol=1e-9)
    np.testing.assert_allclose(p, -(q**2) / 4, atol=1e-9)
    back = cont.trace_fold(shifted, fold, 0.0, ds=0.1, max_steps=100, q_min=-2.0, q_max=2.0,
                           direction=-1)
    assert back.stop_reason == "p_min" and back.p[-1] == -2.0
    np.testing.assert_allclose(back.u[-1], [1.0, -1.0], atol=1e-9)


def test_flip_curve():
    f, extras_fn, tests = cont.fixed_point_problem(quad_map)
    b1 = cont.trace(f, jnp.array([0.5]), 0.5, p_min=0.0, p_max=1.5, extras_fn=extras_fn,
                    test_functions=tests, args=(0.0,),
                    options=cont.ContinuationOptions(ds=0.05, max_steps=100))
    (flip,) = b1.special("flip")
    assert abs(flip.p - 0.75) < 1e-9
    b = cont.trace_flip(quad_map, flip, 0.0, ds=0.1, max_steps=100, q_min=-0.5, q_max=0.8)
    assert b.stop_reason == "p_max" and len(b) > 3
    q, u, p = b.p, b.u[:, 0], b.u[:, 1]
    np.testing.assert_allclose(u, (1 + q) / 2, atol=1e-9)
    np.testing.assert_allclose(p, (1 + q) * (3 - q) / 4, atol=1e-9)


def test_neimark_sacker_curve():
    f, extras_fn, tests = cont.fixed_point_problem(forced_delayed_logistic)
    b1 = cont.trace(f, jnp.array([0.3, 0.3]), 1.5, p_min=1.1, p_max=2.5, extras_fn=extras_fn,
                    test_functions=tests, args=(0.0,),
                    options=cont.ContinuationOptions(ds=0.05, max_steps=100))
    (ns,) = b1.special("neimark_sacker")
    b = cont.trace_neimark_sacker(forced_delayed_logistic, ns, 0.0, ds=0.05, max_steps=100,
                                  q_min=-0.3, q_max=0.3,
                                  extras_fn=lambda u, r, q: extras_fn(u, r, q))
    assert b.stop_reason == "p_max" and len(b) > 3
    q, x, r = b.p, b.u[:, 0], b.u[:, 2]
    np.testing.assert_allclose(r, 2 / (1 + q), atol=1e-9)
    np.testing.assert_allclose(x, (1 + q) / 2, atol=1e-9)
    np.testing.assert_allclose(np.abs(b.extras["multipliers"]), 1.0, atol=1e-9)


def test_codim1_bad_input():
    with pytest.raises(ValueError, match="kind must be one of"):
        cont.trace_codim1("hopf", shifted, (np.array([0.0]), 0.0), 0.0, ds=0.1, max_steps=5,
                          q_min=-1, q_max=1)
    with pytest.raises(ValueError, match="n >= 2"):
        cont.trace_neimark_sacker(quad_map, (np.array([0.0]), 0.0), 0.0, ds=0.1, max_steps=5,
                                  q_min=-1, q_max=1)
    with pytest.raises(ValueError, match="q0 must be"):
        cont.trace_fold(shifted, (np.array([0.0]), 0.0), np.nan, ds=0.1, max_steps=5,
                        q_min=-1, q_max=1)
