"""Strict test configuration (float64 everywhere, rank promotion raises) and the session
fixtures shared by every test folder.

Compilation dominates the cost of the tests (one jit of the vmapped Newton solve takes ~20 s on
a 2-core CPU, a stride ~5 s, a stride plus its Jacobian ~15 s), so every jitted function is
built once per session here and reused with *traced* parameters (new parameter values never
recompile; only new shapes or static options do).
"""
import os

os.environ.setdefault("JAX_ENABLE_X64", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import jaxgait  # noqa: E402

# importing jaxgait no longer turns the persistent compilation cache on; the suite asks for it
# (JAXGAIT_NO_COMPILE_CACHE=1 still disables it, JAXGAIT_COMPILE_CACHE=DIR moves it), storing
# every program, the small ones too: the two workers, the notebooks' kernels and the command
# line's subprocesses otherwise each compile the same ~2,000 small programs (eager operations)
jaxgait.enable_compile_cache(min_compile_time_secs=0.0)
# and compiles with XLA's CPU fusion emitters off (a third less compile time, results equal to
# rounding; JAXGAIT_NO_FAST_COMPILE=1 tests XLA's default instead)
jaxgait.enable_fast_compile()

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import jaxgait  # noqa: E402
from jaxgait import running as R  # noqa: E402
from jaxgait.gait import solve_cycle  # noqa: E402

from running_helpers import BATCH, CONSERVATIVE_CASES, stack_params  # noqa: E402


@pytest.fixture
def sigterm_self(monkeypatch):
    """``send()``: a SIGTERM to this process, as ``kill`` sends it, for the command line run
    in-process (``jaxgait.cli.main``: its compilations are the test file's).  The test is
    skipped outside the main thread (where the command installs no handler); the command's
    watchdog is given minutes, not seconds (its forced exit would end pytest); a SIGTERM
    outside the command is recorded here instead of ending the process."""
    import signal
    import threading

    from jaxgait.cli import _interrupt

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers need the main thread")
    monkeypatch.setattr(_interrupt, "GRACE_S", 600.0)
    stray = []
    previous = signal.signal(signal.SIGTERM, lambda *_: stray.append(True))
    try:
        yield lambda: os.kill(os.getpid(), signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert not stray, "a SIGTERM arrived outside the command's handling"


@pytest.fixture(scope="session")
def conservative_cycles():
    """``(params (4,), theta (4,), CycleSolution (4,))`` from one batched ``find_cycle``."""
    theta = np.array([c[0] for c in CONSERVATIVE_CASES])
    params = stack_params([c[1] for c in CONSERVATIVE_CASES])
    sol = R.find_cycle(params, theta)
    assert np.all(np.asarray(sol.status) == 0), [jaxgait.status_word(s) for s in sol.status]
    return params, theta, sol


@pytest.fixture(scope="session")
def default_cycle(conservative_cycles):
    """The default biped's cycle (element 0 of :func:`conservative_cycles`)."""
    _, _, sol = conservative_cycles
    return jax.tree.map(lambda a: a[0], sol)


@pytest.fixture(scope="session")
def stride_fn():
    """``jit(stride)`` with the default options (params traced)."""
    return jax.jit(R.stride)


@pytest.fixture(scope="session")
def stride_batch():
    """``jit(vmap(stride))`` over (state, params) for batches of exactly :data:`BATCH`."""
    f = jax.jit(jax.vmap(R.stride))

    def call(x, params):
        assert x.shape[0] == BATCH, "use pad_batch: one batch size, one compilation"
        return f(jnp.asarray(x, jnp.float64), params)

    return call


@pytest.fixture(scope="session")
def stride_jac_fn():
    """``jit(stride_and_jacobian)``."""
    return jax.jit(R.stride_and_jacobian)


def _strong(tree):
    """Every leaf as a strongly typed array (floats float64): a Python float (weakly typed)
    and a float64 array are different argument types to ``jit``, so without this each test
    that passes ``0.0`` where another passes an array compiled its own program."""
    def leaf(a):
        dtype = jnp.float64 if jnp.issubdtype(jnp.result_type(a), jnp.floating) else None
        return jnp.array(a, dtype=dtype or jnp.result_type(a))

    return jax.tree.map(leaf, tree)


@pytest.fixture(scope="session")
def solve_fn():
    """``jit(gait.solve_cycle)`` on the running model for one parameter set (no vmap),
    arguments made strongly typed (one compiled program for every caller)."""
    model = R.RunningModel()
    f = jax.jit(lambda x, g, p: solve_cycle(model, x, g, p))

    def call(state0, gamma0, params):
        return f(*_strong((state0, gamma0, params)))

    return call


#: the files that take longest (seconds of one worker, measured on the idle 2-core machine with
#: empty compile caches), run first: with ``--no-loadscope-reorder`` (pyproject's addopts)
#: pytest-xdist (``--dist loadfile``) hands files to its two workers in collection order (by
#: default it orders them by their number of tests, and a long file with few tests, the fuzz,
#: ran alone for minutes after the other worker had finished).
SLOW_FIRST = (
    "running/test_friction.py",         # 181 s
    "gait/test_design.py",              # 180 s
    "cli/test_cli.py",                  # 152 s
    "running/test_fuzz.py",             # 138 s
    "running/test_family.py",           # 127 s
    "walking/test_control.py",          # 126 s
    "running/test_errors.py",           # 120 s
    "cli/test_optimise.py",             # 99 s
    "running/test_implicit_running.py", # 95 s
    "sweep/test_sweep.py",              # 83 s
    # the two notebooks that compute (``testpaths`` holds ``notebooks``, ``addopts``
    # ``--nbmake``: each runs in a kernel of its own while its worker waits), after the slow
    # files so that they reuse the compilations those left in the persistent cache, before
    # the many short files that even out the two workers' ends
    "notebooks/root_loci.ipynb",        # ~100 s
    "notebooks/walking.ipynb",          # ~75 s
)


def pytest_collection_modifyitems(config, items):
    def rank(item):
        path = item.nodeid.split("::")[0]
        for i, name in enumerate(SLOW_FIRST):
            if path.endswith(name):
                return i
        return len(SLOW_FIRST)

    items[:] = sorted(items, key=rank)  # stable: the order within a file is kept
