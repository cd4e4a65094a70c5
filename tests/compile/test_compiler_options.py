"""The compiler options the library passes to its own programs (``jaxgait._compile``).

They must be options this jaxlib knows (XLA rejects an unknown name when compiling), change
no result beyond rounding, and switch off as documented.  A jitted RK4 loop of a pendulum (a
``while_loop`` with transcendental functions: the constructs of the stride maps) is compiled
with XLA's defaults and with each option set, and the results compared: LLVM's optimisation
level and XLA's fusion emitters reorder floating-point operations at most, so the states agree
to a few ulps of the O(1) values (tolerance 1e-13).
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import _compile


def _pendulum(x0):
    def body(carry):
        k, x = carry
        f = lambda y: jnp.stack([y[1], -jnp.sin(y[0]) - 0.1 * y[1]])  # noqa: E731
        h = 0.01
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        return k + 1, x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    return jax.lax.while_loop(lambda c: c[0] < 500, body, (0, x0))[1]


@pytest.mark.parametrize("lanes", [None, 1, 2, _compile.FAST_COMPILE_LANES + 1, 64])
def test_options_are_accepted_and_change_results_only_by_rounding(lanes):
    x0 = jnp.array([[1.0, 0.0], [2.5, -0.3], [0.1, 1.0]])
    f = jax.vmap(_pendulum)
    ref = jax.jit(f).lower(x0).compile()(x0)
    options = _compile.compiler_options(lanes)
    assert options is not None and options["xla_cpu_use_fusion_emitters"] is False
    small = lanes is not None and lanes <= _compile.FAST_COMPILE_LANES
    assert ("xla_backend_optimization_level" in options) == small
    got = _compile.compile_lowered(jax.jit(f).lower(x0), lanes)(x0)
    np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.asarray(_compile.jit(f, lanes=lanes)(x0)), np.asarray(ref),
                               rtol=0, atol=1e-13)


def test_environment_switches(monkeypatch):
    monkeypatch.setenv("JAXGAIT_FULL_OPTIMISATION", "1")
    assert "xla_backend_optimization_level" not in _compile.compiler_options(1)
    monkeypatch.setenv("JAXGAIT_NO_FAST_COMPILE", "1")
    assert _compile.compiler_options(1) is None
