"""The rimless wheel of ``rimless_wheel_example.py`` (the README's user-defined model) against
its closed form (item 11).

Derivation.  θ from the slope normal, hub height cos(θ + γ), θ̈ = sin(θ + γ).  Energy over a
stance from θ = −α to θ = +α: ½θ̇₋² = ½ω² + cos(γ − α) − cos(γ + α) = ½ω² + 2 sin α sin γ.
Impact (angular momentum about the new contact, point mass): θ̇₊ = cos(2α) θ̇₋.  So

    F(ω) = cos 2α · sqrt(ω² + 4 sin α sin γ),
    ω*  = sqrt(4 sin α sin γ) / tan 2α,
    F'(ω) = cos 2α · ω / sqrt(ω² + 4 sin α sin γ),   F'(ω*) = cos²(2α),
    ∂F/∂γ = cos 2α · 2 sin α cos γ / ω₋,   ∂F/∂α = −2 sin 2α · ω₋ + cos 2α · 2 cos α sin γ / ω₋.

The ∂/∂α derivative runs through the guard (θ = α) and the initial state (θ = −α), so it
checks the event sensitivities with respect to ``args`` as well as to the state.

Tolerances: dopri8 at dt = 0.05 on this smooth pendulum has a global error ~1e-13 over a
stance of ~2 time units; derivatives of the discrete map differ from the exact ones by the
same order.  1e-10 (values) and 1e-9 (derivatives) leave margin.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
from jaxgait import Status
from rimless_wheel_example import fixed_point, rimless_wheel_map, rimless_wheel_step

CASES = [(np.pi / 8, 0.1), (0.3, 0.05), (0.2, 0.15)]


def closed_form(omega, alpha, gamma):
    e = 4 * np.sin(alpha) * np.sin(gamma)
    w_minus = np.sqrt(omega**2 + e)
    c2 = np.cos(2 * alpha)
    F = c2 * w_minus
    dF = np.array([c2 * omega / w_minus,
                   -2 * np.sin(2 * alpha) * w_minus + c2 * 2 * np.cos(alpha) * np.sin(gamma) / w_minus,
                   c2 * 2 * np.sin(alpha) * np.cos(gamma) / w_minus])
    return F, dF


def omega_star(alpha, gamma):
    return np.sqrt(4 * np.sin(alpha) * np.sin(gamma)) / np.tan(2 * alpha)


@pytest.fixture(scope="module")
def fns():
    f = jax.jit(rimless_wheel_map)
    jac = jax.jit(jax.jacfwd(rimless_wheel_map, argnums=(0, 1, 2)))
    step = jax.jit(rimless_wheel_step)
    return f, jac, step


@pytest.mark.parametrize("alpha, gamma", CASES)
def test_map_and_derivatives_match_closed_form(fns, alpha, gamma):
    f, jac, step = fns
    ws = omega_star(alpha, gamma)
    for omega in (ws, 0.8 * ws + 0.2, 1.5):
        F, dF = closed_form(omega, alpha, gamma)
        np.testing.assert_allclose(float(f(omega, alpha, gamma)), F, rtol=1e-10)
        np.testing.assert_allclose(np.array([float(v) for v in jac(omega, alpha, gamma)]), dF,
                                   rtol=1e-9, atol=1e-10)
        _, sol = step(omega, alpha, gamma)
        assert int(sol.status) == Status.OK and int(sol.event) == 0
        assert abs(float(sol.x[0]) - alpha) < 1e-13  # event located on the guard


@pytest.mark.parametrize("alpha, gamma", CASES)
def test_fixed_point_and_eigenvalue(fns, alpha, gamma):
    f, jac, _ = fns
    w = float(fixed_point(alpha, gamma, omega=1.0))
    np.testing.assert_allclose(w, omega_star(alpha, gamma), rtol=1e-10)
    np.testing.assert_allclose(float(f(w, alpha, gamma)), w, rtol=1e-10)
    np.testing.assert_allclose(float(jac(w, alpha, gamma)[0]), np.cos(2 * alpha) ** 2, rtol=1e-9)


def test_vmap_equals_loop(fns):
    f, _, _ = fns
    omegas = jnp.linspace(0.4, 1.6, 6)
    batch = jax.jit(jax.vmap(rimless_wheel_map, in_axes=(0, None, None)))(omegas, np.pi / 8, 0.1)
    loop = [float(f(w, np.pi / 8, 0.1)) for w in omegas]
    np.testing.assert_allclose(np.asarray(batch), loop, rtol=1e-13)


def test_too_slow_to_vault_has_no_event(fns):
    """Below the energy needed to pass over the contact (½ω² < 1 − cos(α − γ)) the wheel rocks
    back and the next spoke never strikes: NO_EVENT after max_time."""
    _, _, step = fns
    alpha, gamma = np.pi / 8, 0.1
    w_min = np.sqrt(2 * (1 - np.cos(alpha - gamma)))
    _, sol = step(0.9 * w_min, alpha, gamma)
    assert int(sol.status) == Status.NO_EVENT and int(sol.event) == -1
    _, sol = step(1.1 * w_min, alpha, gamma)
    assert int(sol.status) == Status.OK
