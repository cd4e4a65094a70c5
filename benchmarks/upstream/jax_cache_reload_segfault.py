"""jax/jaxlib 0.10.2, CPU: an executable with many kernels that call libm segfaults when it is
*reloaded* from the persistent compilation cache (jax only; see
``jax-persistent-cache-orc-recursion.md`` next to this file).

    python jax_cache_reload_segfault.py [N] [--fusion-emitters-off]

runs two fresh processes on one temporary cache directory: the first compiles a chain of N
``sin`` kernels (kept apart by small matrix products, so they do not fuse) and writes it to
the cache; the second loads it.  Expected: both print the same number.  Actual (N = 1500,
XLA's defaults): the first prints it, the second dies with SIGSEGV (exit -11) in
``llvm::orc::...MaterializationTask::run`` while deserializing.  With
``--fusion-emitters-off`` (``xla_cpu_use_fusion_emitters=False``) both succeed.
"""
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import sys
import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
n, off = int(sys.argv[2]), sys.argv[3] == "1"
M = jnp.eye(7) * 0.5


def f(x):
    for i in range(n):
        x = M @ jnp.sin(x + i)  # one fusion (a libm call) per step; the dot keeps them apart
    return x


opts = {"xla_cpu_use_fusion_emitters": False} if off else None
x = jnp.linspace(0.0, 1.0, 7)
print(float(jax.jit(f, compiler_options=opts)(x).sum()), flush=True)
"""


def main():
    n = int(next((a for a in sys.argv[1:] if not a.startswith("-")), 1500))
    off = "1" if "--fusion-emitters-off" in sys.argv else "0"
    with tempfile.TemporaryDirectory() as cache:
        for label in ("compile + write", "reload"):
            r = subprocess.run([sys.executable, "-c", CHILD, cache, str(n), off],
                               capture_output=True, text=True)
            print(f"{label}: exit {r.returncode}, output {r.stdout.strip()!r}")
            if r.returncode:
                print(r.stderr[-1500:])


if __name__ == "__main__":
    main()
