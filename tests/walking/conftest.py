"""Shared jitted functions for the walking tests (compiled once per session; parameters are
arguments, so new values do not recompile)."""
import jax
import jax.numpy as jnp
import pytest

import jaxgait.walking as W
from jaxgait.walking._params import as_float_params as as_arrays  # every field float64


@pytest.fixture(scope="session")
def linear_cycle():
    from jaxgait.walking._report import _jit_linear as f  # shared with walking_cycle_report

    return lambda p, a: f(as_arrays(p), jnp.asarray(a, float))


@pytest.fixture(scope="session")
def exact_cycle():
    f = jax.jit(lambda p, a, g: W.exact_steady_cycle(p, a, guess=g))
    return lambda p, a, g: f(as_arrays(p), jnp.asarray(a, float), jnp.asarray(g, float))


@pytest.fixture(scope="session")
def linear_step():
    f = jax.jit(lambda p, z, g, P: W.step_to_step(p, z, g, impulse=P))
    return lambda p, z, g, P=jnp.zeros(2): f(as_arrays(p), jnp.asarray(z, float),
                                             jnp.asarray(g, float), jnp.asarray(P, float))


@pytest.fixture(scope="session")
def exact_step():
    f = jax.jit(lambda p, z, g: W.exact_step(p, z, g))
    return lambda p, z, g: f(as_arrays(p), jnp.asarray(z, float), jnp.asarray(g, float))
