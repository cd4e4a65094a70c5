"""Process-wide settings that the library leaves to its caller (importing jaxgait sets only
``jax_enable_x64``)."""
from __future__ import annotations

import os

#: where :func:`enable_compile_cache` puts the cache unless told otherwise
DEFAULT_COMPILE_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "jaxgait", "xla")


def enable_compile_cache(path=None) -> str | None:
    """Turn on JAX's persistent compilation cache, so that later processes reuse compilations.

    jaxgait's stride, Newton and continuation functions take tens of seconds to compile; with
    the cache a second process loads them from disk instead.  Importing :mod:`jaxgait` does
    *not* do this (it changes no JAX setting but ``jax_enable_x64``); the ``jaxgait`` command
    line calls this function when it starts, and a script or notebook may do the same::

        import jaxgait
        jaxgait.enable_compile_cache()              # ~/.cache/jaxgait/xla

    **Arguments:** ``path``: the cache directory (created by JAX when first written).  Default:
    the environment variable ``JAXGAIT_COMPILE_CACHE`` if set and non-empty, else
    ``~/.cache/jaxgait/xla``.

    **Environment:** ``JAXGAIT_NO_COMPILE_CACHE`` set to any non-empty value disables the cache:
    the function then changes nothing and returns ``None``, whatever ``path`` is (benchmarks
    use it to measure cold compile times).

    **Effect:** sets the JAX options ``jax_compilation_cache_dir`` to the directory and
    ``jax_persistent_cache_min_compile_time_secs`` to 1 s (only compilations slower than that
    are stored).  These are process-wide.  JAX decides whether to use the cache at the first
    compilation of the process, so call this before anything is compiled; a later call has no
    effect on that process.  Calling it again with the same directory is harmless.

    **Returns:** the absolute cache directory, or ``None`` when disabled.

    Caveat (jax/jaxlib 0.10.2, CPU): executables built with unrolled RK stages
    (``PhaseOptions(scan_stages=False)``) can crash the process when reloaded from the cache;
    the library defaults do not use them (see :class:`jaxgait.hybrid.PhaseOptions`).
    """
    if os.environ.get("JAXGAIT_NO_COMPILE_CACHE"):
        return None
    if path is None:
        path = os.environ.get("JAXGAIT_COMPILE_CACHE") or DEFAULT_COMPILE_CACHE
    path = os.path.abspath(os.path.expanduser(os.fspath(path)))
    import jax

    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path
