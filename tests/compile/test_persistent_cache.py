"""A second-order program reloaded from JAX's persistent compilation cache gives the result of
the process that compiled it.

Design runs and the identification evaluator used to keep the cache off because an ``order=2``
executable once crashed when reloaded (jax/jaxlib 0.10.2, CPU).  The cause is XLA:CPU's
loader: with XLA's fusion emitters on, every kernel is its own object file, and LLVM's JIT
links those that call libm recursively on a 2 MiB thread stack, which ~1,000 of them overflow
(``benchmarks/upstream/jax-persistent-cache-orc-recursion.md``, with a jax-only reproducer).
The library compiles its programs with the emitters off (``jaxgait._compile``), which keeps
the libm calls in a few dozen object files; those runs now use the cache.  This test keeps
that honest: two fresh processes share a cache in a temporary directory; the first compiles
``jax.value_and_grad`` of :func:`jaxgait.design.soft_spectral_radius` through
:func:`jaxgait.gait.steady_cycle` ``(order=2)`` — the constructs of the design loss: the Newton
``while_loop`` under a ``custom_jvp``, an event-located integration, forward-over-forward
tangents of the stride — with the library's compiler options (``jaxgait._compile.jit``, and
``enable_fast_compile`` as the command line sets it) and writes it; the second must *load* it
(a cache hit, counted by JAX's monitoring events) and return the same value and gradient bit
for bit.  The model is McGeer's rimless wheel (``tests/rimless_wheel_example.py``, RK4 steps:
the smallest order-2 program of the hybrid layer); the gradient is also checked against
central differences of the value, so a reloaded executable that ran but computed something
else would fail too.  (The program is far too small to overflow the loader's stack itself:
the reproducer's sizes cost minutes to compile.)
"""
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
TESTS = os.path.dirname(HERE)
ROOT = os.path.dirname(TESTS)

WORKER = r"""
import json, sys
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

import jaxgait
from jaxgait import _compile, design, gait
from jaxgait.hybrid import PhaseOptions
from rimless_wheel_example import rimless_wheel_step

assert jaxgait.enable_compile_cache(sys.argv[1], min_compile_time_secs=0.0)
jaxgait.enable_fast_compile()
events = []
jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
OPTIONS = PhaseOptions(dt=0.05, max_time=20.0, tableau="rk4", event_iterations=3)


class Wheel(eqx.Module):
    alpha: jax.Array
    gamma: jax.Array


class RimlessWheel(gait.GaitModel):
    state_names: ClassVar[tuple] = ("omega",)
    param_names: ClassVar[tuple] = ("alpha", "gamma")

    def stride(self, x, params):
        w, sol = rimless_wheel_step(x[0], params.alpha, params.gamma, OPTIONS)
        return w[None], {"omega_minus": sol.x[1]}, sol.status

    def default_guess(self, params, pinned_value=None):
        return jnp.ones(1), jnp.zeros(())


def loss(alpha, gamma):
    sol = gait.steady_cycle(RimlessWheel(), Wheel(alpha, gamma), order=2)
    return design.soft_spectral_radius(sol, k=4) + sol.state[0]


args = (jnp.asarray(0.3), jnp.asarray(0.05))
low = _compile.jit(jax.value_and_grad(loss, argnums=(0, 1))).lower(*args)
hits = events.count("/jax/compilation_cache/cache_hits")
exe = low.compile()
hit = events.count("/jax/compilation_cache/cache_hits") - hits
value, grad = exe(*args)
h = 1e-5  # central differences of the value (the compiled value of the same program)
value_only = _compile.jit(loss)
fd = [(float(value_only(*(a + h * (i == j) for j, a in enumerate(args))))
       - float(value_only(*(a - h * (i == j) for j, a in enumerate(args))))) / (2 * h)
      for i in range(2)]
print(json.dumps({"hit": hit, "value": float(value).hex(),
                  "grad": [float(g).hex() for g in grad], "fd": fd}))
"""


def _run(cache):
    env = {k: v for k, v in os.environ.items()
           if k not in ("JAXGAIT_NO_COMPILE_CACHE", "JAXGAIT_COMPILE_CACHE", "XLA_FLAGS")}
    env.update(PYTHONPATH=os.pathsep.join([ROOT, TESTS]), JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, "-c", WORKER, cache], env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, (r.returncode, r.stderr[-3000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_an_order_2_executable_reloaded_from_the_cache_gives_the_same_result(tmp_path):
    cache = str(tmp_path / "xla")
    first = _run(cache)
    assert first["hit"] == 0  # compiled here, and written
    assert any(name.startswith("jit_value_and_grad") or "loss" in name
               for name in os.listdir(cache)), os.listdir(cache)
    second = _run(cache)
    assert second["hit"] == 1  # loaded from the cache, not compiled again
    assert second["value"] == first["value"] and second["grad"] == first["grad"]
    grad = [float.fromhex(g) for g in second["grad"]]
    np.testing.assert_allclose(grad, second["fd"], rtol=1e-6, atol=1e-8)
