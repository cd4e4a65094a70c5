"""Compiler options of the programs the library compiles itself.

A first call of jaxgait is mostly XLA compiling long programs of small operations (RK stages
inside event loops and their forward-mode tangents).  Two XLA:CPU options cut that cost, and
the library passes them per program (``jax.jit(..., compiler_options=...)``), so a Python
user gets them without setting ``XLA_FLAGS`` before JAX starts:

- ``xla_cpu_use_fusion_emitters=False`` for every program the library compiles: a third less
  compile time, run time no worse, results equal to rounding (see
  :func:`jaxgait.enable_fast_compile`, which sets the same option process-wide for programs
  the caller composes, e.g. ``jax.jit(jax.grad(loss))`` around ``steady_cycle``);
- ``xla_backend_optimization_level=0`` (LLVM's optimisation off) for programs of at most
  :data:`FAST_COMPILE_LANES` lanes: one cycle, a handful of bipeds, a continuation corrector —
  calls whose run time is milliseconds while their compile time is seconds.  The work queue
  decides by the lanes of the *solve* (its main calls), not of each call, so the small calls
  of a large solve compile like its main ones: a problem's result never depends, even by
  rounding, on which call the pool's timing put it in (a chunked or distributed sweep equals
  the single-process store bit for bit).  Measured on the
  2-core CPU (``benchmarks/bench_xla_flags.py``, ``benchmarks/README.md``): those programs
  compile in ~0.6× the time and run ~1.5× slower per call; large batches (sweeps, 64 lanes and
  more) keep the full optimisation, where run time matters.

On other backends nothing is passed.  ``JAXGAIT_NO_FAST_COMPILE`` set to any non-empty value
turns both options off (XLA's defaults), ``JAXGAIT_FULL_OPTIMISATION`` the second only.
"""
from __future__ import annotations

import os

import jax

#: programs of at most this many lanes compile without LLVM optimisation (see the module text)
FAST_COMPILE_LANES = 8


def compiler_options(lanes: int | None = None) -> dict | None:
    """The options for a program of ``lanes`` lanes (``None``: not a batch of cycles, e.g. a
    scalar program), or ``None`` for XLA's defaults.  Call it when compiling (it asks JAX for
    its default backend, which starts the backend)."""
    if os.environ.get("JAXGAIT_NO_FAST_COMPILE") or jax.default_backend() != "cpu":
        return None
    opts = {"xla_cpu_use_fusion_emitters": False}
    if (lanes is not None and lanes <= FAST_COMPILE_LANES
            and not os.environ.get("JAXGAIT_FULL_OPTIMISATION")):
        opts["xla_backend_optimization_level"] = 0
    return opts


def jit(fun, *, lanes: int | None = None, **kwargs):
    """``jax.jit(fun, **kwargs)`` with :func:`compiler_options` ``(lanes)``; build it where the
    program is about to be compiled (inside a function), not at import."""
    return jax.jit(fun, compiler_options=compiler_options(lanes), **kwargs)


def compile_lowered(lowered, lanes: int | None = None):
    """``lowered.compile()`` with :func:`compiler_options` ``(lanes)``."""
    return lowered.compile(compiler_options=compiler_options(lanes))
