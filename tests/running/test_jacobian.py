"""Autodiff Jacobians of the stride map vs central finite differences (item 5).

``stride_and_jacobian`` differentiates the *discrete* map (fixed-step RK + located events) in
forward mode, event-time sensitivities included (hybrid layer's IFT correction).  Central
differences of the same map are an independent estimate.

Step and tolerance: the FD error is truncation C h² plus rounding ~ε|S|/h (ε = 2.2e-16,
|S| ≈ 3) plus the map's own noise (event Newton iterations converged to ~1e-15) / h.  Measured
on these cases, C ≈ 500 for state directions (error 4.8e-4, 4.8e-6, 4.9e-8 at h = 1e-3, 1e-4,
1e-5: clean h² scaling) and up to ≈ 4000 for d_hip; at h = 1e-5 that is ≤ 4e-7, and rounding
is ~1e-10.  The tolerance is 1e-6 (1 + max|∂S|) — a wrong event-time sensitivity (which shifts
columns by O(1)·ẋ·∂τ) would be off by far more than that.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
from jaxgait import running as R

H = 1e-5
REL_TOL = 1e-6

CASES = [
    # generic: rolling foot, offset, hip and leg damping, slope — every term in play
    (np.array([0.42, 2.68, 1.55, -1.10, 0.85]),
     dict(R=0.1, w=0.03, d_hip=0.005, d_leg=0.2, gamma=0.05, K_hip=0.25)),
    # the Table 1 biped near its cycle
    (np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712]), {}),
    # stiffer leg, thrust ramp and torso torque, heavier legs
    (np.array([0.50, 2.60, 1.70, -1.30, 1.00]),
     dict(K_leg=35.0, l_theta=0.05, T_T=0.02, m_T=0.6, c=0.5, r_gyr=0.25)),
]
PARAM_DIRECTIONS = ["K_hip", "K_leg", "gamma", "R", "w", "d_hip", "d_leg", "c", "r_gyr", "m_T",
                    "l_theta", "T_T"]


def outputs(r):
    return (r.state, r.tau0, r.tau_b, r.s, r.impulse)


@pytest.fixture(scope="module")
def jvp_fn():
    return jax.jit(lambda x, p, dx, dp: jax.jvp(lambda x_, p_: outputs(R.stride(x_, p_)),
                                                (x, p), (dx, dp)))


def check(ad, fd, what):
    ad, fd = np.asarray(ad), np.asarray(fd)
    err = np.max(np.abs(ad - fd))
    scale = 1.0 + np.max(np.abs(ad))
    assert err < REL_TOL * scale, f"{what}: |AD − FD| = {err:.2e} (scale {scale:.2f})"
    return err / scale


@pytest.mark.parametrize("k", range(len(CASES)))
def test_state_jacobian_vs_central_differences(stride_fn, stride_jac_fn, k):
    x, kw = CASES[k]
    p = R.RunningParams.create(**kw)
    res, J = stride_jac_fn(jnp.asarray(x), p)
    assert int(res.status) in (0, 5), jaxgait.status_word(res.status)
    np.testing.assert_allclose(np.asarray(res.state), np.asarray(stride_fn(x, p).state),
                               atol=1e-13)

    def S(x_):
        r = stride_fn(jnp.asarray(x_), p)
        assert int(r.status) in (0, 5)
        return np.asarray(r.state)

    J_fd = np.stack([(S(x + H * e) - S(x - H * e)) / (2 * H) for e in np.eye(5)], axis=1)
    rel = check(J, J_fd, f"∇S case {k}")
    print(f"case {k}: max|∇S_AD − ∇S_FD| / (1 + max|∇S|) = {rel:.1e}")


@pytest.mark.parametrize("k", [0, 2])
def test_parameter_and_event_time_derivatives_vs_central_differences(stride_fn, jvp_fn, k):
    """∂(state, τ0, τ_b, s, impulse)/∂(parameter) and ∂(τ0, τ_b, s, impulse)/∂x — the event
    times' own sensitivities — by forward-mode jvp vs central differences."""
    x, kw = CASES[k]
    p = R.RunningParams.create(**kw)
    zero_p = jax.tree.map(jnp.zeros_like, p)
    worst = 0.0
    for name in PARAM_DIRECTIONS:
        v = float(getattr(p, name))
        # a tangent pytree is not a physical parameter set: set the field without validation
        t_p = eqx.tree_at(lambda q: getattr(q, name), zero_p, jnp.asarray(1.0))
        _, tan = jvp_fn(jnp.asarray(x), p, jnp.zeros(5), t_p)
        plus = outputs(stride_fn(jnp.asarray(x), p.replace(**{name: v + H})))
        if name in ("R", "d_hip", "d_leg") and v - H < 0:
            # at the lower bound 0 of a non-negative parameter: second-order one-sided
            # difference (−3f(v) + 4f(v+H) − f(v+2H))/2H, same O(H²) truncation
            base = outputs(stride_fn(jnp.asarray(x), p))
            plus2 = outputs(stride_fn(jnp.asarray(x), p.replace(**{name: v + 2 * H})))
            fds = [(-3 * np.asarray(c0) + 4 * np.asarray(a) - np.asarray(b2)) / (2 * H)
                   for c0, a, b2 in zip(base, plus, plus2)]
        else:
            minus = outputs(stride_fn(jnp.asarray(x), p.replace(**{name: v - H})))
            fds = [(np.asarray(a) - np.asarray(b)) / (2 * H) for a, b in zip(plus, minus)]
        for i, (t, fd) in enumerate(zip(tan, fds)):
            worst = max(worst, check(t, fd,
                                     f"d{['S', 'tau0', 'tau_b', 's', 'impulse'][i]}/d{name}"))
    for j, e in enumerate(np.eye(5)):
        _, tan = jvp_fn(jnp.asarray(x), p, jnp.asarray(e), zero_p)
        plus = outputs(stride_fn(jnp.asarray(x + H * e), p))
        minus = outputs(stride_fn(jnp.asarray(x - H * e), p))
        for i, (t, a, b) in enumerate(zip(tan[1:], plus[1:], minus[1:])):
            worst = max(worst, check(t, (np.asarray(a) - np.asarray(b)) / (2 * H),
                                     f"d{['tau0', 'tau_b', 's', 'impulse'][i]}/dx{j}"))
    print(f"case {k}: worst parameter/event-time derivative error (relative) {worst:.1e}")


def test_cycle_jacobian_consistent(default_cycle, stride_jac_fn, stride_fn):
    """∇S and ∂S/∂γ stored with the cycle (from the Newton solve's jacfwd) vs a fresh
    stride_and_jacobian, and ∂S/∂γ vs central differences in γ."""
    p = R.default_params().replace(gamma=float(default_cycle.gamma))
    x = default_cycle.state
    _, J = stride_jac_fn(x, p)
    np.testing.assert_allclose(np.asarray(default_cycle.jacobian), np.asarray(J), atol=1e-9)
    g = float(default_cycle.gamma)
    fd = (np.asarray(stride_fn(x, p.replace(gamma=g + H)).state)
          - np.asarray(stride_fn(x, p.replace(gamma=g - H)).state)) / (2 * H)
    check(default_cycle.dS_dgamma, fd, "∂S/∂γ at the cycle")
