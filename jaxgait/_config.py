"""Process-wide settings that the library leaves to its caller (importing jaxgait sets only
``jax_enable_x64``)."""
from __future__ import annotations

import os

#: where :func:`enable_compile_cache` puts the cache unless told otherwise
DEFAULT_COMPILE_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "jaxgait", "xla")


def enable_compile_cache(path=None, min_compile_time_secs: float = 1.0) -> str | None:
    """Turn on JAX's persistent compilation cache, so that later processes reuse compilations.

    jaxgait's stride, Newton and continuation functions take tens of seconds to compile; with
    the cache a second process loads them from disk instead.  Importing :mod:`jaxgait` does
    *not* do this (it changes no JAX setting but ``jax_enable_x64``); the ``jaxgait`` command
    line calls this function when it starts, and a script or notebook may do the same::

        import jaxgait
        jaxgait.enable_compile_cache()              # ~/.cache/jaxgait/xla

    **Arguments:** ``path``: the cache directory (created by JAX when first written).  Default:
    the environment variable ``JAXGAIT_COMPILE_CACHE`` if set and non-empty, else
    ``~/.cache/jaxgait/xla``.  ``min_compile_time_secs``: only compilations slower than this
    are stored (JAX's default, 1 s, skips the many small programs that eager operations
    compile; the test suite stores them all, since its processes — two workers, notebook
    kernels, command-line subprocesses — each compile the same ones).

    **Environment:** ``JAXGAIT_NO_COMPILE_CACHE`` set to any non-empty value disables the cache:
    the function then changes nothing and returns ``None``, whatever ``path`` is (benchmarks
    use it to measure cold compile times).

    **Effect:** sets the JAX options ``jax_compilation_cache_dir`` to the directory and
    ``jax_persistent_cache_min_compile_time_secs`` to ``min_compile_time_secs`` (a process
    reads every program it compiles from the cache if stored there, whatever its own
    threshold).  These are process-wide.  JAX decides whether to use the cache at the first
    compilation of the process, so call this before anything is compiled; a later call has no
    effect on that process.  Calling it again with the same directory is harmless.

    **Returns:** the absolute cache directory, or ``None`` when disabled.

    **Warm start:** with the cache on, the programs of the cycle solver (the work queue's
    Newton pieces and the ``"while"`` driver, for jaxgait's own models) are also kept *lowered*
    (:mod:`jax.export` StableHLO, in ``<path>/jaxgait-exports``), so that a later process skips
    tracing and lowering them too, not only XLA's compilation (see ``jaxgait._exported``: keyed
    on the model, options, shapes and a digest of the library's source; checksummed when read;
    a damaged file is reported and traced again).  ``JAXGAIT_NO_EXPORT_CACHE`` set to any
    non-empty value turns this part off.  A program that patches the library's functions at run
    time (a test double inside a stride) should turn it off, since the key sees the source
    files, not the patch.

    Caveat (jax/jaxlib 0.10.2, CPU): an executable compiled with XLA's CPU fusion emitters *on*
    (XLA's default) that has many kernels calling the C math library (``sin``, ``cos``, …:
    about a thousand or more, e.g. ``jax.jit(gait.solve_cycle)`` of the runner with unrolled RK
    stages)
    crashes the process (segfault, stack overflow) when *reloaded* from the cache: LLVM's JIT
    links the kernels' object files recursively, one level per file, on a 2 MiB thread stack
    (``benchmarks/upstream/jax-persistent-cache-orc-recursion.md``, with a jax-only
    reproducer).  With the emitters off, the math calls sit in a few dozen object files
    (XLA's parallel-codegen split), not one per kernel: the walker's and the runner's
    second-order design losses (678 and 854 object files, 32 and 34 with math calls) reload
    and run.  Every program the library compiles itself is compiled so (``jaxgait._compile``;
    ``tests/compile/test_persistent_cache.py`` reloads an order-2 one), and
    :func:`enable_fast_compile` does it for programs the caller composes: with the cache on,
    call it too (as the command line does) and leave ``JAXGAIT_NO_FAST_COMPILE`` unset.

    Caveat (jax 0.10.2): the cache keys depend on the directory's *path* (JAX writes the path
    of its GPU autotuning cache, a subdirectory, into the compile options it hashes, on CPU
    too), so a cache copied or moved to another path is never hit; processes share
    compilations only when they name the same directory (CI's notebooks reuse the test
    suite's because both use the default).  Found comparing the keys of one program in two
    processes (``jax._src.cache_key`` at debug level: only the compile options differed);
    ``jax.config.update("jax_persistent_cache_enable_xla_caches", "none")`` (before the first
    compilation) makes the keys independent of the path, at the cost of the GPU autotuning
    cache — left to the caller, since on a GPU that cache saves compile time.
    """
    if os.environ.get("JAXGAIT_NO_COMPILE_CACHE"):
        return None
    if path is None:
        path = os.environ.get("JAXGAIT_COMPILE_CACHE") or DEFAULT_COMPILE_CACHE
    path = os.path.abspath(os.path.expanduser(os.fspath(path)))
    if not min_compile_time_secs >= 0:
        raise ValueError(f"min_compile_time_secs must be >= 0, got {min_compile_time_secs!r}")
    import jax

    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_time_secs))
    return path


#: the XLA option :func:`enable_fast_compile` adds (XLA's CPU fusion emitters off)
FAST_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"


def enable_fast_compile() -> bool:
    """Compile with XLA's CPU fusion emitters off: less compile time, the same results.

    The stride maps are long programs of small operations (RK stages inside event loops, their
    forward-mode tangents); compiling them is most of a cold start.  With jax/jaxlib 0.10.2 on
    CPU, XLA's MLIR fusion emitters (``xla_cpu_use_fusion_emitters``, on by default) spend a
    large share of that time for no gain here: measured on the idle 2-core machine in process
    CPU time (``benchmarks/bench_compile.py``, ``results/compile.json``),
    ``jit(stride_and_jacobian)`` compiles in 9.1 s instead of 22.5 s (0.40×) and the first
    ``find_cycle`` of 8 bipeds (tracing, Newton programs, eigenvalues) takes 60 s instead of
    77 s (0.78×), while the compiled stride runs no slower (4.5 against 4.8 ms) and the cycle
    agrees to rounding (9e-15).

    The programs the library compiles itself (the cycle solvers' Newton and finishing
    programs, continuation correctors, sweeps, control linearisations, the optimiser's and the
    identification's evaluators) get this option without this function, per program
    (``jaxgait._compile``; small programs also compile without LLVM optimisation).  This
    function sets it for everything else in the process — programs the caller composes, such
    as ``jax.jit(jax.grad(loss))`` around :func:`jaxgait.gait.steady_cycle`, and eager calls.

    The option is the environment variable ``XLA_FLAGS``, which XLA reads once, when JAX first
    creates its backend: call this before anything is computed.  The ``jaxgait`` command line
    and the test suite call it; importing :mod:`jaxgait` does not (an import that changed
    every later program of the process, the caller's own included, would be a surprise).  An ``XLA_FLAGS`` that
    already sets ``xla_cpu_use_fusion_emitters`` is left as it is, and
    ``JAXGAIT_NO_FAST_COMPILE`` set to any non-empty value disables the function.

    **Returns:** whether the option is in effect for this process (``False`` when disabled, when
    the caller chose the option otherwise, or when the backend was already created).
    """
    if os.environ.get("JAXGAIT_NO_FAST_COMPILE"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" in flags:
        return FAST_COMPILE_FLAG in flags.split()
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():  # XLA has read its flags already
        return False
    os.environ["XLA_FLAGS"] = (flags + " " + FAST_COMPILE_FLAG).strip()
    return True
