"""Implicit derivatives of the steady cycle (:func:`jaxgait.gait.steady_cycle`) and the design
measures built on them.

The models are McGeer's rimless wheel (``tests/rimless_wheel_example.py``: one stance phase
ended by an event, then an impact), written as two gait models on the same stride: the speed
``ω`` unknown on a given slope, and ``ω`` pinned with the slope ``γ`` solved (the structure of
the running biped: θ_CT pinned, γ solved).  Closed forms (derivation in
``tests/hybrid/test_rimless_wheel.py``): the stride ``F(ω) = cos 2α·√(ω² + 4 sin α sin γ)``,

    ω* = √(4 sin α sin γ) / tan 2α,     sin γ* = ω² tan² 2α / (4 sin α),
    ω₋ = ω*/cos 2α (before the impact),   ∇S = F′(ω*) = cos² 2α,

so every derivative of the cycle, of an output and of the eigenvalue has an exact reference
(here by ``jax.grad`` of these formulas, which share no code with the stride).  dλ/dα =
−2 sin 4α needs the second derivatives of the stride through the event.  Tolerance: dopri8 at
dt = 0.05 differs from the exact flow by ~1e-13; derivatives of the discrete map likewise;
1e-9 leaves margin.
"""
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, design, gait
from rimless_wheel_example import rimless_wheel_step


class Wheel(eqx.Module):
    alpha: jax.Array
    gamma: jax.Array


class RimlessWheel(gait.GaitModel):
    """ω unknown, slope given."""

    state_names: ClassVar[tuple] = ("omega",)
    param_names: ClassVar[tuple] = ("alpha", "gamma")

    def stride(self, x, params):
        w, sol = rimless_wheel_step(x[0], params.alpha, params.gamma)
        return w[None], {"omega_minus": sol.x[1]}, sol.status

    def default_guess(self, params, pinned_value=None):
        return jnp.ones(1), jnp.zeros(())


class RimlessWheelAtSpeed(RimlessWheel):
    """ω pinned, slope solved."""

    pinned: ClassVar[int] = 0
    pinned_name: ClassVar[str] = "omega"
    pinned_range: ClassVar[tuple] = (0.0, np.inf)
    default_pinned: ClassVar[float] = 1.0
    solved: ClassVar[str] = "gamma"
    param_names: ClassVar[tuple] = ("alpha",)

    def default_guess(self, params, pinned_value=None):
        return jnp.ones(1), jnp.asarray(0.1)


def _omega_star(alpha, gamma):
    return jnp.sqrt(4 * jnp.sin(alpha) * jnp.sin(gamma)) / jnp.tan(2 * alpha)


def _gamma_star(alpha, omega):
    return jnp.arcsin(omega**2 * jnp.tan(2 * alpha) ** 2 / (4 * jnp.sin(alpha)))


def _wheel(alpha, gamma, guess):
    sol = gait.steady_cycle(RimlessWheel(), Wheel(alpha, gamma), guess=guess)
    q = jnp.stack([sol.state[0], sol.stride["omega_minus"], jnp.real(sol.modes.eigenvalues[0]),
                   sol.jacobian[0, 0]])
    return q, sol.status


def _at_speed(alpha, omega):
    sol = gait.steady_cycle(RimlessWheelAtSpeed(), Wheel(alpha, jnp.zeros(())), omega)
    q = jnp.stack([sol.solved, sol.stride["omega_minus"], jnp.real(sol.modes.eigenvalues[0]),
                   sol.dS_dsolved[0]])
    return q, sol.status


@pytest.fixture(scope="module")
def wheel():
    """Values, forward Jacobian w.r.t. (α, γ) and the reverse-mode gradient of the
    eigenvalue, in one compiled function (the guess is an argument)."""

    def f(alpha, gamma, guess):
        q, st = _wheel(alpha, gamma, guess)
        jac = jax.jacfwd(lambda a, g: _wheel(a, g, guess)[0], argnums=(0, 1))(alpha, gamma)
        grad = jax.grad(lambda a, g: _wheel(a, g, guess)[0][2], argnums=(0, 1))(alpha, gamma)
        return q, st, jnp.stack(jac, axis=1), jnp.stack(grad)

    return jax.jit(f)


CASES = [(np.pi / 8, 0.1), (0.3, 0.05), (0.5, 0.2)]


@pytest.mark.parametrize("alpha, gamma", CASES)
def test_cycle_output_and_eigenvalue_derivatives_match_the_closed_form(wheel, alpha, gamma):
    q, st, jac, grad = wheel(alpha, gamma, jnp.ones(1))
    assert int(st) == Status.OK
    a, g = jnp.asarray(alpha), jnp.asarray(gamma)
    ref = lambda a, g: jnp.stack([_omega_star(a, g), _omega_star(a, g) / jnp.cos(2 * a),  # noqa: E731
                                  jnp.cos(2 * a) ** 2, jnp.cos(2 * a) ** 2])
    np.testing.assert_allclose(np.asarray(q), np.asarray(ref(a, g)), atol=1e-10)
    ref_jac = np.stack([np.asarray(d) for d in jax.jacfwd(ref, argnums=(0, 1))(a, g)], axis=1)
    np.testing.assert_allclose(np.asarray(jac), ref_jac, atol=1e-9)
    np.testing.assert_allclose(float(jac[2, 0]), -2 * np.sin(4 * alpha), atol=1e-9)
    # reverse mode (the transposed tangent map) equals forward mode to rounding: rtol 1e-12,
    # and atol 1e-13 for the derivative w.r.t. γ, analytically 0, which both modes obtain as a
    # sum of O(1) terms (each mode's rounding measured at ~1e-13)
    np.testing.assert_allclose(np.asarray(grad), np.asarray(jac)[2], rtol=1e-12, atol=1e-13)


def test_pinned_coordinate_and_solved_slope_derivatives_match_the_closed_form():
    """ω pinned, γ solved: dγ*/d(α, ω), d ω₋, dλ and d(∂S/∂γ) against the closed forms
    (∂S/∂γ = cos 2α·2 sin α cos γ/ω₋)."""
    alpha, omega = 0.35, 0.8

    def ref(a, w):
        gs = _gamma_star(a, w)
        wm = w / jnp.cos(2 * a)
        return jnp.stack([gs, wm, jnp.cos(2 * a) ** 2,
                          jnp.cos(2 * a) * 2 * jnp.sin(a) * jnp.cos(gs) / wm])

    f = jax.jit(lambda a, w: (_at_speed(a, w),
                              jax.jacfwd(lambda a, w: _at_speed(a, w)[0], argnums=(0, 1))(a, w)))
    (q, st), jac = f(alpha, omega)
    assert int(st) == Status.OK
    a, w = jnp.asarray(alpha), jnp.asarray(omega)
    np.testing.assert_allclose(np.asarray(q), np.asarray(ref(a, w)), atol=1e-10)
    ref_jac = np.stack([np.asarray(d) for d in jax.jacfwd(ref, argnums=(0, 1))(a, w)], axis=1)
    np.testing.assert_allclose(np.stack([np.asarray(j) for j in jac], axis=1), ref_jac,
                               atol=1e-9)


def test_failed_cycle_has_nan_derivatives(wheel):
    """A guess rolling backwards never reaches the next spoke (no event): the status says
    so and every derivative is NaN rather than a number."""
    _, st, jac, grad = wheel(np.pi / 8, 0.1, -jnp.ones(1))
    assert int(st) != Status.OK
    assert np.all(np.isnan(np.asarray(jac))) and np.all(np.isnan(np.asarray(grad)))


def test_soft_spectral_radius_bounds_and_tends_to_the_radius(default_cycle):
    """On the default runner's cycle (neutral speed mode, eigenvalue 1): the deflated ∇S has
    the eigenvalues of ∇S (NumPy) with exactly the neutral one replaced by 0; ρ_k (k = 2,
    8, 32, 1024) is ≥ the true max |z| of the other modes (Gelfand), decreases towards it
    and is within 1 % at k = 1024 (the bound's excess ~ cond(V)^(1/k))."""
    sol = default_cycle
    lam = np.linalg.eigvals(np.asarray(sol.jacobian))
    neutral = np.asarray(sol.modes.neutral)
    assert neutral.sum() == 1
    z_n = np.asarray(sol.modes.eigenvalues)[neutral][0]
    lam_d = np.linalg.eigvals(np.asarray(design.deflated_jacobian(sol)))
    expected = np.sort_complex(np.where(np.isclose(lam, z_n, atol=1e-9), 0.0, lam))
    np.testing.assert_allclose(np.sort_complex(lam_d), expected, atol=1e-9)
    rho = float(np.max(np.abs(lam[~np.isclose(lam, z_n, atol=1e-9)])))
    np.testing.assert_allclose(rho, float(design.max_abs_z(sol)), rtol=1e-12)
    soft = [float(design.soft_spectral_radius(sol, k)) for k in (2, 8, 32, 1024)]
    assert all(s >= rho * (1 - 1e-12) for s in soft)
    assert soft == sorted(soft, reverse=True)
    assert soft[-1] < 1.01 * rho


def test_python_float_inputs_are_differentiated_not_dropped():
    """``jax.jvp``/``jax.grad`` given Python floats (not arrays) as primals and tangents: the
    derivative must still be the implicit one, not a silent zero (the rule once filtered the
    Python floats out).  Closed forms of the affine toy maps (``tests/toy_models.py``): the
    cycle x0* = b0/(1 − a), so dx0*/da = b0/(1 − a)²; with x0 pinned and b0 solved,
    b0* = (1 − a)·x0, so ∂b0*/∂x0 = 1 − a and ∂b0*/∂a = −x0.  Exact algebra: 1e-12."""
    from toy_models import Affine, P, PinnedAffine

    p = P(a=0.5, q=0.2, b0=1.0, b1=2.0)
    x0 = lambda a: gait.steady_cycle(Affine(), p._replace(a=a), order=1).state[0]  # noqa: E731
    ref = p.b0 / (1 - p.a) ** 2
    np.testing.assert_allclose(float(jax.jvp(x0, (0.5,), (1.0,))[1]), ref, rtol=1e-12)
    np.testing.assert_allclose(float(jax.grad(x0)(0.5)), ref, rtol=1e-12)
    tree = lambda q: gait.steady_cycle(Affine(), q, order=1).state[0]  # noqa: E731
    dp = P(a=1.0, q=0.0, b0=0.0, b1=0.0)
    np.testing.assert_allclose(float(jax.jvp(tree, (p,), (dp,))[1]), ref, rtol=1e-12)

    b0 = lambda a, x: gait.steady_cycle(PinnedAffine(), P(a, 0.2, 0.0, 2.0), x,  # noqa: E731
                                        order=1).solved
    d_a, d_x = jax.grad(b0, argnums=(0, 1))(0.5, 0.3)
    np.testing.assert_allclose([float(d_a), float(d_x)], [-0.3, 0.5], rtol=1e-12)
    np.testing.assert_allclose(float(jax.jvp(lambda x: b0(0.5, x), (0.3,), (1.0,))[1]), 0.5,
                               rtol=1e-12)
